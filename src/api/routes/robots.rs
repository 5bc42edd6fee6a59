use axum::extract::{Path, State};
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;

use crate::api::dto::robots::{RobotList, RobotListItem, RobotSummary, UploadRobot};
use crate::api::error::{clip, ApiError, Problem};
use crate::api::extract::{media_type, parse_json, RawBody, RequestHints};
use crate::api::AppState;

impl RequestHints for UploadRobot {}

/// Upload a URDF robot.
///
/// The body is the URDF itself (`application/xml` or `text/xml`) or JSON `{"urdf": "..."}`.
/// The robot's id is the first 16 hex digits of the SHA-256 of the URDF bytes, so uploading
/// the same bytes again answers `200` with the stored robot instead of `201`.
#[utoipa::path(post, path = "/robots", operation_id = "create_robot", tag = "robots",
    request_body(description = "A URDF document, as XML or wrapped in JSON",
        content(
            (String = "application/xml", example = "<robot name=\"one\"><link name=\"base\"/></robot>"),
            (String = "text/xml"),
            (UploadRobot = "application/json"),
        )),
    responses(
        (status = 201, description = "Stored; `Location` names the new robot", body = RobotSummary,
            headers(("location" = String, description = "/robots/{id}"))),
        (status = 200, description = "The same bytes were stored before", body = RobotSummary),
        (status = 400, description = "Malformed XML or JSON", body = Problem, content_type = "application/problem+json"),
        (status = 413, description = "Body larger than the configured limit", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "Content type other than XML or JSON", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Invalid URDF: the problem names the element", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn create_robot(
    State(state): State<AppState>,
    headers: HeaderMap,
    RawBody(body): RawBody,
) -> Result<Response, ApiError> {
    let limit = state.limits.max_urdf_bytes;
    let urdf: Vec<u8> = match media_type(&headers).as_deref() {
        Some("application/xml" | "text/xml") => body.into(),
        Some("application/json") => parse_json::<UploadRobot>(&body)?.urdf.into_bytes(),
        other => {
            return Err(ApiError::UnsupportedMediaType(format!(
                "send the URDF as application/xml or text/xml, or as application/json {{\"urdf\": \"...\"}} (got {})",
                other.map_or("no content type".to_string(), |t| format!("'{}'", clip(t, 80)))
            )))
        }
    };
    if urdf.iter().all(u8::is_ascii_whitespace) {
        return Err(ApiError::EmptyBody(
            "the request body is empty: no URDF was sent (with curl --data-binary @FILE, check that FILE exists \
             and the path is right)"
                .into(),
        ));
    }
    if urdf.len() > limit {
        return Err(ApiError::BodyTooLarge { limit });
    }
    let text = String::from_utf8_lossy(&urdf[..urdf.len().min(512)]);
    if !text.contains('<') && (text.ends_with(".urdf") || text.ends_with(".xml") || text.contains('/')) {
        return Err(ApiError::invalid(
            "urdf",
            format!(
                "'{}' looks like a file path, not the URDF itself: send the file's contents \
                 (curl --data-binary @FILE, or read the file into \"urdf\")",
                clip(text.trim(), 80)
            ),
        ));
    }
    let store = state.store.clone();
    let (stored, created) = state.run_blocking(move || store.insert(&urdf)).await??;
    let summary = RobotSummary::new(&stored, &state.chains);
    let mut response = Json(summary).into_response();
    if created {
        *response.status_mut() = StatusCode::CREATED;
        if let Ok(location) = HeaderValue::from_str(&format!("/robots/{}", stored.id)) {
            response.headers_mut().insert(header::LOCATION, location);
        }
    }
    Ok(response)
}

/// List the stored robots.
#[utoipa::path(get, path = "/robots", operation_id = "list_robots", tag = "robots",
    responses((status = 200, description = "Every robot, the built-in one first", body = RobotList)))]
pub async fn list_robots(State(state): State<AppState>) -> Json<RobotList> {
    Json(RobotList {
        robots: state.store.list().iter().map(|r| RobotListItem::from(&**r)).collect(),
    })
}

/// A robot's kinematic summary.
///
/// Links (with visuals for drawing), joints (type, parent, child, origin, axis, limits,
/// mimic), the default chain and the candidate tips.
#[utoipa::path(get, path = "/robots/{id}", operation_id = "get_robot", tag = "robots",
    params(("id" = String, Path, description = "Robot id (`cobot` for the built-in robot)", example = "cobot")),
    responses(
        (status = 200, description = "The robot", body = RobotSummary),
        (status = 404, description = "No such robot", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn get_robot(State(state): State<AppState>, Path(id): Path<String>) -> Result<Json<RobotSummary>, ApiError> {
    let stored = state.robot(&id)?;
    Ok(Json(RobotSummary::new(&stored, &state.chains)))
}

/// A robot's URDF, as uploaded.
///
/// Served as `text/plain` (with `nosniff` and a sandboxing CSP), never as XML a browser
/// would render: a URDF may carry foreign elements, script among them.
#[utoipa::path(get, path = "/robots/{id}/urdf", operation_id = "get_robot_urdf", tag = "robots",
    params(("id" = String, Path, description = "Robot id", example = "cobot")),
    responses(
        (status = 200, description = "The URDF bytes", body = String, content_type = "text/plain"),
        (status = 404, description = "No such robot", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn get_robot_urdf(State(state): State<AppState>, Path(id): Path<String>) -> Result<Response, ApiError> {
    let stored = state.robot(&id)?;
    let disposition = format!("inline; filename=\"{}.urdf\"", stored.id);
    let mut response = (
        [(header::CONTENT_TYPE, "text/plain; charset=utf-8")],
        stored.urdf.to_vec(),
    )
        .into_response();
    if let Ok(value) = HeaderValue::from_str(&disposition) {
        response.headers_mut().insert(header::CONTENT_DISPOSITION, value);
    }
    Ok(response)
}
