//! Per-item answers of batches: each item answers its result or its own problem.

use serde::Serialize;
use utoipa::ToSchema;

use crate::api::error::Problem;

/// A batch item that failed: its index in the request and its problem (the same document
/// a single request would have answered, without failing the others).
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct ItemError {
    /// Position of the item in the request's list, from 0.
    pub index: usize,
    pub error: Problem,
}
