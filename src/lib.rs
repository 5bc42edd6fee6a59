//! # urdfkin
//!
//! An HTTP/JSON service (and a library) that loads URDF robots and answers forward
//! kinematics, Jacobians, inverse kinematics (closed-form and numeric) and rigid-body dynamics,
//! with an OpenAPI contract.
//!
//! ## Layout
//! - [`model`]: the validated, immutable robot tree, and the URDF adapter that builds it
//!   (streaming pre-scan, urdf-rs, semantic checks). Pure data and math.
//! - [`kinematics`]: chains between links with constant transforms folded, forward
//!   kinematics, inverse kinematics by geometric subproblems. Pure math on nalgebra types.
//! - [`dynamics`]: inverse and forward dynamics, gravity torques and the mass matrix of a
//!   chain (RNEA, CRBA), from the inertias its joints carry. Pure math on nalgebra types.
//! - [`grading`]: verdicts on students' FK, IK and dynamics answers against the cores'.
//! - [`store`]: robots on disk (atomic writes, reload at start) and in memory.
//! - [`api`]: HTTP handlers, wire types, RFC 9457 errors and the OpenAPI document.
//! - [`web`]: the dashboard's static files, embedded in the binary.
//! - [`app`]: configuration, the router with its layers, and `serve`.
//! - [`log_writer`] and [`log_format`]: the log's batched writer and its JSON lines.
//!
//! Dependencies point inward: `app → api, web → store, grading → dynamics → kinematics → model`.

pub mod api;
pub mod app;
pub mod connections;
pub mod dynamics;
pub mod grading;
pub mod kinematics;
pub mod log_format;
pub mod log_writer;
pub mod model;
pub mod store;
pub mod web;
