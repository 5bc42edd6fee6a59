use axum::extract::rejection::{PathRejection, QueryRejection};
use axum::extract::RawQuery;
use axum::extract::{FromRequest, Path, Query, Request, State};
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;

use crate::api::auth::Action;
use crate::api::dto::robots::{RobotList, RobotListItem, RobotPage, RobotSummary, UploadRobot};
use crate::api::error::{clip, ApiError, Problem};
use crate::api::extract::{media_type, parse_json, BodyRules, RawBody, RequestHints};
use crate::api::routes::{BodyProblems, BusyProblems, UnreadProblems};
use crate::api::AppState;

impl RequestHints for UploadRobot {}

/// The robot id of a path, or a problem (not axum's plain-text 400) when it is not UTF-8.
fn robot_id(id: Result<Path<String>, PathRejection>) -> Result<String, ApiError> {
    id.map(|Path(id)| id)
        .map_err(|e| ApiError::invalid("id", clip(&e.body_text(), 200)))
}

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
        (status = 400, description = "Malformed XML or JSON, or a blank body", body = Problem, content_type = "application/problem+json"),
        (status = 413, description = "Body larger than the configured limit", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "Content type other than XML or JSON", body = Problem, content_type = "application/problem+json"),
        (status = 401, description = "The server requires an upload token, and none or a wrong one was sent", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Invalid URDF: the problem names the element", body = Problem, content_type = "application/problem+json"),
        (status = 507, description = "The store is full: its robot or byte quota, or the disk", body = Problem, content_type = "application/problem+json"),
        BodyProblems,
        BusyProblems,
    ),
    security((), ("bearer" = [])))]
pub async fn create_robot(State(state): State<AppState>, mut request: Request) -> Result<Response, ApiError> {
    // Who may upload and what was sent are checked before the body is read: a client
    // without a token hears so at once, not after sending a megabyte.
    state.tokens.authorize(request.headers(), Action::Upload)?;
    let json = match media_type(request.headers()).as_deref() {
        Some("application/xml" | "text/xml") => false,
        Some("application/json") => true,
        other => {
            return Err(ApiError::UnsupportedMediaType(format!(
                "send the URDF as application/xml or text/xml, or as application/json {{\"urdf\": \"...\"}} (got {})",
                other.map_or("no content type".to_string(), |t| format!("'{}'", clip(t, 80)))
            )))
        }
    };
    let limit = state.limits.max_urdf_bytes;
    if !json {
        // A URDF sent as XML is held to the URDF limit from its first byte, and the 413
        // names that limit, not the larger one of JSON bodies.
        let rules = request.extensions().get::<BodyRules>().copied().unwrap_or_default();
        request.extensions_mut().insert(BodyRules { limit, ..rules });
    }
    let RawBody(body) = RawBody::from_request(request, &state).await?;
    // The other type's body under this type's header: said so, with the header to send.
    let first = body
        .iter()
        .copied()
        .find(|b| !b.is_ascii_whitespace() && !b"\xEF\xBB\xBF".contains(b));
    match (json, first) {
        (true, Some(b'<')) => {
            return Err(ApiError::MalformedJson(
                "the body is XML (a URDF itself?) but was sent as application/json: send it with \
                 content-type: application/xml (curl -H 'content-type: application/xml' --data-binary @robot.urdf), \
                 or as JSON {\"urdf\": \"<robot …>\"}"
                    .into(),
            ))
        }
        (false, Some(b'{')) => {
            return Err(ApiError::invalid(
                "urdf",
                "the body is JSON but was sent as XML: send {\"urdf\": \"…\"} with content-type: application/json, \
                 or the URDF itself as application/xml",
            ))
        }
        _ => {}
    }
    let urdf: Vec<u8> = if json {
        parse_json::<UploadRobot>(&body)?.urdf.into_bytes()
    } else {
        body.into()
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
    let (stored, created) = state.pools.uploads.run(move || store.insert(&urdf)).await??;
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

/// The problem of a query `GET /robots` cannot read: a `limit` that is no whole number is
/// named, with its range and the text sent (the extractor's message names the type instead).
fn page_problem(query: Option<&str>, e: &QueryRejection) -> ApiError {
    let message = e.body_text();
    let sent = query
        .unwrap_or("")
        .split('&')
        .find_map(|pair| pair.strip_prefix("limit="));
    match sent {
        Some(sent) if message.contains("limit") => ApiError::invalid(
            "limit",
            format!(
                "a whole number of robots per page, from 1 to {MAX_PAGE}; got '{}'",
                clip(sent, 40)
            ),
        ),
        _ => ApiError::invalid("query", clip(&message, 200)),
    }
}

/// List the stored robots, a page at a time.
#[utoipa::path(get, path = "/robots", operation_id = "list_robots", tag = "robots",
    params(RobotPage),
    responses(
        (status = 200, description = "A page of robots, the built-in and preloaded ones first; `next` links the next page", body = RobotList),
        (status = 422, description = "A limit out of range or not a number, or an `after` that is no robot", body = Problem, content_type = "application/problem+json"),
        UnreadProblems,
        BusyProblems,
    ))]
pub async fn list_robots(
    State(state): State<AppState>,
    RawQuery(query): RawQuery,
    page: Result<Query<RobotPage>, QueryRejection>,
) -> Result<Json<RobotList>, ApiError> {
    let Query(page) = page.map_err(|e| page_problem(query.as_deref(), &e))?;
    let limit = page.limit.unwrap_or(DEFAULT_PAGE);
    if !(1..=MAX_PAGE).contains(&limit) {
        return Err(ApiError::invalid(
            "limit",
            format!("from 1 to {MAX_PAGE} robots per page, got {limit}"),
        ));
    }
    let all = state.store.entries();
    let start = match page.after.as_deref() {
        None => 0,
        Some(after) => match all.iter().position(|r| r.id == after) {
            Some(i) => i + 1,
            None => {
                return Err(ApiError::invalid(
                    "after",
                    format!(
                        "no robot '{}' (deleted since the last page?): list again from the start",
                        clip(after, 40)
                    ),
                ))
            }
        },
    };
    let robots: Vec<RobotListItem> = all
        .iter()
        .skip(start)
        .take(limit)
        .map(|e| RobotListItem::from(&**e))
        .collect();
    let next = (start + robots.len() < all.len())
        .then(|| {
            robots
                .last()
                .map(|last| format!("/robots?after={}&limit={limit}", last.id))
        })
        .flatten();
    Ok(Json(RobotList {
        robots,
        total: all.len(),
        next,
    }))
}

/// Robots per page of `GET /robots` by default, and at most.
const DEFAULT_PAGE: usize = 100;
const MAX_PAGE: usize = 1000;

/// Delete an uploaded robot.
///
/// Needs a grader or admin token. The built-in robot and those the administrator preloaded
/// cannot be deleted (409).
#[utoipa::path(delete, path = "/robots/{id}", operation_id = "delete_robot", tag = "robots",
    params(("id" = String, Path, description = "Robot id")),
    responses(
        (status = 204, description = "Deleted"),
        (status = 401, description = "No token, or a wrong one", body = Problem, content_type = "application/problem+json"),
        (status = 403, description = "`forbidden`: this server has no grader or admin token, deleting is off; or `insufficient_scope`: the upload token does not allow deleting", body = Problem, content_type = "application/problem+json"),
        (status = 404, description = "No such robot", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "A built-in or preloaded robot", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "An id that is not UTF-8", body = Problem, content_type = "application/problem+json"),
        BusyProblems,
    ),
    security(("bearer" = [])))]
pub async fn delete_robot(
    State(state): State<AppState>,
    headers: HeaderMap,
    id: Result<Path<String>, PathRejection>,
) -> Result<StatusCode, ApiError> {
    let id = robot_id(id)?;
    state.tokens.authorize(&headers, Action::Delete)?;
    let (store, key) = (state.store.clone(), id.clone());
    // Its parsed copy, if this replica had one: the chains built from it go too.
    if let Some(robot) = state.pools.uploads.run(move || store.remove(&key)).await?? {
        state.chains.forget(robot.kinematics.key());
    }
    tracing::info!(robot = %id, "robot deleted");
    Ok(StatusCode::NO_CONTENT)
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
        (status = 422, description = "An id that is not UTF-8", body = Problem, content_type = "application/problem+json"),
        UnreadProblems,
        BusyProblems,
    ))]
pub async fn get_robot(
    State(state): State<AppState>,
    id: Result<Path<String>, PathRejection>,
) -> Result<Json<RobotSummary>, ApiError> {
    let id = robot_id(id)?;
    let stored = state.robot(&id).await?;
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
        (status = 422, description = "An id that is not UTF-8", body = Problem, content_type = "application/problem+json"),
        UnreadProblems,
        BusyProblems,
    ))]
pub async fn get_robot_urdf(
    State(state): State<AppState>,
    id: Result<Path<String>, PathRejection>,
) -> Result<Response, ApiError> {
    let id = robot_id(id)?;
    let stored = state.robot(&id).await?;
    let disposition = format!("inline; filename=\"{}.urdf\"", stored.id);
    let mut response = (
        [(header::CONTENT_TYPE, "text/plain; charset=utf-8")],
        // The stored bytes themselves, not a copy (still counted as unread while sent: they
        // may be a robot no longer in the cache, kept alive only by this answer).
        axum::body::Bytes::from_owner(stored.urdf.clone()),
    )
        .into_response();
    if let Ok(value) = HeaderValue::from_str(&disposition) {
        response.headers_mut().insert(header::CONTENT_DISPOSITION, value);
    }
    Ok(response)
}
