use axum::extract::State;
use axum::Json;

use crate::api::dto::{Health, Ready};
use crate::api::error::{ApiError, Problem};
use crate::api::AppState;

/// Liveness and a count of loaded robots.
#[utoipa::path(get, path = "/healthz", operation_id = "get_health", tag = "service",
    responses((status = 200, description = "The service is up", body = Health)))]
pub async fn get_health(State(state): State<AppState>) -> Json<Health> {
    Json(Health {
        status: "ok",
        robots: state.store.len(),
        version: env!("CARGO_PKG_VERSION"),
    })
}

/// Readiness: the store is loaded (the server binds only after it is) and its directory, or
/// its database, takes a write now. A full or read-only disk, or a database that cannot be
/// reached or is read-only, answers 503, so a load balancer sends uploads elsewhere.
#[utoipa::path(get, path = "/readyz", operation_id = "get_ready", tag = "service",
    responses(
        (status = 200, description = "Ready: robots loaded, the store writable", body = Ready),
        (status = 503, description = "Not ready: the store cannot be written", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn get_ready(State(state): State<AppState>) -> Result<Json<Ready>, ApiError> {
    let store = state.store.clone();
    // Not behind the CPU permits: readiness must answer while batches run.
    tokio::task::spawn_blocking(move || store.check_writable())
        .await
        .map_err(|e| ApiError::Internal(format!("readiness probe failed: {e}")))?
        .map_err(|e| ApiError::NotReady(format!("the robot store cannot be written: {e}")))?;
    Ok(Json(Ready {
        status: "ready",
        robots: state.store.len(),
    }))
}
