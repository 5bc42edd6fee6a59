//! End-to-end tests: the real server on 127.0.0.1:0 with a temporary data directory,
//! talked to over HTTP with reqwest, as a user would.

mod cli;
mod dynamics;
mod errors;
mod fk;
mod grade;
mod guidance;
mod helpers;
mod hostile;
mod hostile_corpus;
mod ik;
mod jacobian;
mod numeric;
mod openapi;
mod reference;
mod robots;
mod security;
mod shared;
