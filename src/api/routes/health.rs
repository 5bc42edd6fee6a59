use axum::extract::State;
use axum::Json;

use crate::api::dto::Health;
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
