//! One module per resource; each handler carries its `#[utoipa::path]`.

pub mod dynamics;
pub mod fk;
pub mod grade;
pub mod health;
pub mod ik;
pub mod jacobian;
pub mod robots;
