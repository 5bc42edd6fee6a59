//! The one place where errors become HTTP: RFC 9457 `application/problem+json`.

use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use serde::Serialize;
use utoipa::ToSchema;

use crate::api::unread::Refusal;
use crate::kinematics::KinematicsError;
use crate::model::UrdfError;
use crate::store::StoreError;

/// The media type of every error body.
pub const PROBLEM_JSON: &str = "application/problem+json";

/// Every value a client sent is clipped before it is echoed.
pub use crate::model::clip;

/// Longest `detail` sent.
const MAX_DETAIL: usize = 1200;

/// One bad field or element of a request.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct InvalidParam {
    /// The request field (e.g. `q`) or URDF element (e.g. `joint 'elbow'`) at fault.
    pub name: String,
    pub reason: String,
}

/// An RFC 9457 problem document.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[schema(example = json!({
    "type": "/problems/dimension_mismatch",
    "title": "Wrong number of joint values",
    "status": 422,
    "detail": "expected 6 joint values, got 5",
    "code": "dimension_mismatch"
}))]
pub struct Problem {
    /// A URI reference naming the problem type: `/problems/{code}`.
    #[serde(rename = "type")]
    pub problem_type: String,
    /// Short summary of the problem type.
    pub title: String,
    /// The HTTP status code.
    pub status: u16,
    /// What went wrong in this request.
    pub detail: String,
    /// Stable machine-readable code (see the README's table).
    pub code: String,
    /// For validation errors: the fields or elements at fault.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub errors: Vec<InvalidParam>,
}

/// Everything a handler can fail with.
#[derive(Debug, thiserror::Error)]
pub enum ApiError {
    #[error(transparent)]
    Urdf(#[from] UrdfError),
    #[error(transparent)]
    Kinematics(#[from] KinematicsError),
    /// A kinematics error about one request field; `hint` says what the field should hold.
    #[error("{source}")]
    InField {
        field: String,
        hint: String,
        source: KinematicsError,
    },
    /// `named`: ids of robots whose *name* is the id asked for, or the id itself without the
    /// white space around it, when that is a robot's.
    #[error(
        "no robot with id '{}'{}; GET /robots lists every robot's id and name",
        clip(id, 80),
        named_hint(id, named)
    )]
    RobotNotFound { id: String, named: Vec<String> },
    /// The request body is empty.
    #[error("{0}")]
    EmptyBody(String),
    /// The answer would be larger than the configured response limit.
    #[error("{field}: {detail}")]
    ResponseTooLarge { field: &'static str, detail: String },
    /// A loaded robot would exceed its memory budget.
    #[error("{0}")]
    RobotTooLarge(String),
    #[error("{0}")]
    MalformedJson(String),
    /// The JSON body has `NaN`, `Infinity` or a number beyond the range of f64; `field` is
    /// where, when it is known (a number beyond f64 is read in its place).
    #[error("numbers must be finite: {detail}")]
    NonFiniteNumber { field: Option<String>, detail: String },
    #[error("{field}: {message}")]
    InvalidRequest { field: String, message: String },
    #[error("the request body exceeds the limit of {limit} bytes")]
    BodyTooLarge { limit: usize },
    #[error("{0}")]
    UnsupportedMediaType(String),
    #[error("{0}")]
    BadBody(String),
    #[error("no route for {0}")]
    NoRoute(String),
    #[error("method {0} is not allowed here")]
    MethodNotAllowed(String),
    #[error("the request took longer than this server allows (--request-timeout-secs); split a large batch into smaller ones")]
    Timeout,
    /// Every permit of a pool is taken and its queue is full.
    #[error("the server's {pool} pool is busy with other requests: try again in a second")]
    Busy { pool: &'static str },
    /// A client over its rate limit.
    #[error("{0}")]
    RateLimited(String),
    /// An answer beyond the bytes the server holds for clients that have not read them.
    #[error("{0}")]
    UnreadAnswers(Refusal),
    /// The body did not arrive within the body timeout (seconds).
    #[error("the request body did not arrive within {0} s of its headers; send it whole, at once")]
    BodyTimeout(u64),
    /// No credentials, or wrong ones, for an action that needs a token; `invalid` when a
    /// token was sent and is not one the server knows.
    #[error("{detail}")]
    Unauthorized { detail: String, invalid: bool },
    /// An action this server does not allow at all (no token configured for it).
    #[error("{0}")]
    Forbidden(String),
    /// A valid token that does not allow the action (an upload token on a deletion).
    #[error("{0}")]
    InsufficientScope(String),
    /// A built-in or preloaded robot cannot be changed.
    #[error("{0}")]
    Reserved(String),
    /// The store is full (a quota, or the disk).
    #[error("{0}")]
    InsufficientStorage(String),
    /// The store's database cannot be reached; the cause is logged, never sent.
    #[error(
        "the robot store cannot be reached right now: try again in a few seconds (repeating an upload or a \
         deletion is safe: the same bytes are the same robot)"
    )]
    StorageUnavailable(String),
    /// The server is not ready (its store cannot be written).
    #[error("{0}")]
    NotReady(String),
    /// Forward dynamics at a singular mass matrix, first singular at joint `index` of `q`.
    #[error(
        "the joint-space inertia matrix is singular at joint '{}' (q[{index}]), so no torque determines its \
         acceleration: {}",
        clip(joint, 80),
        singular_cause(*cause)
    )]
    SingularMassMatrix {
        joint: String,
        index: usize,
        cause: SingularCause,
    },
    /// The request would need more computation than one request may ask for.
    #[error("{field}: {detail}")]
    TooMuchWork { field: &'static str, detail: String },
    /// A server-side failure; the cause is logged once, never sent.
    #[error("internal error")]
    Internal(String),
}

impl ApiError {
    /// An invalid request field.
    pub fn invalid(field: impl Into<String>, message: impl Into<String>) -> Self {
        ApiError::InvalidRequest {
            field: field.into(),
            message: message.into(),
        }
    }

    /// Status, stable code and title.
    fn classify(&self) -> (StatusCode, &'static str, &'static str) {
        use StatusCode as S;
        match self {
            ApiError::Urdf(e) => match e {
                UrdfError::NotUtf8 { .. } | UrdfError::Xml { .. } => (S::BAD_REQUEST, "malformed_xml", "Malformed XML"),
                UrdfError::Forbidden { .. } => (
                    S::UNPROCESSABLE_ENTITY,
                    "urdf_forbidden",
                    "Construct not accepted in a URDF",
                ),
                UrdfError::LimitExceeded { .. } => (
                    S::UNPROCESSABLE_ENTITY,
                    "urdf_too_complex",
                    "URDF exceeds a structural limit",
                ),
                UrdfError::BadNumber { .. } | UrdfError::Invalid { .. } => {
                    (S::UNPROCESSABLE_ENTITY, "invalid_urdf", "Invalid URDF")
                }
            },
            ApiError::Kinematics(e) | ApiError::InField { source: e, .. } => match e {
                KinematicsError::UnknownLink { .. } => (S::NOT_FOUND, "link_not_found", "Unknown link"),
                KinematicsError::BaseNotAbove { .. } | KinematicsError::Disconnected => {
                    (S::UNPROCESSABLE_ENTITY, "invalid_chain", "Invalid chain")
                }
                KinematicsError::UnsupportedJoint { .. } => (
                    S::UNPROCESSABLE_ENTITY,
                    "unsupported_joint",
                    "Unsupported joint in chain",
                ),
                KinematicsError::DimensionMismatch { .. } => (
                    S::UNPROCESSABLE_ENTITY,
                    "dimension_mismatch",
                    "Wrong number of joint values",
                ),
                KinematicsError::NonFinite { .. } => (S::UNPROCESSABLE_ENTITY, "non_finite", "Non-finite number"),
                KinematicsError::SeedMismatch { .. } => (
                    S::UNPROCESSABLE_ENTITY,
                    "dimension_mismatch",
                    "Wrong number of joint values",
                ),
                KinematicsError::InvalidTarget(_) => (S::UNPROCESSABLE_ENTITY, "invalid_target", "Invalid target pose"),
                KinematicsError::NoAnalyticSolver { .. } => (
                    S::UNPROCESSABLE_ENTITY,
                    "no_analytic_solver",
                    "No analytic IK solver for this chain",
                ),
            },
            ApiError::RobotNotFound { .. } => (S::NOT_FOUND, "robot_not_found", "Unknown robot"),
            ApiError::EmptyBody(_) => (S::BAD_REQUEST, "empty_body", "Empty request body"),
            ApiError::ResponseTooLarge { .. } => (
                S::UNPROCESSABLE_ENTITY,
                "response_too_large",
                "The answer would be too large",
            ),
            ApiError::RobotTooLarge(_) => (
                S::UNPROCESSABLE_ENTITY,
                "urdf_too_complex",
                "URDF exceeds a structural limit",
            ),
            ApiError::MalformedJson(_) => (S::BAD_REQUEST, "malformed_json", "Malformed JSON"),
            ApiError::InvalidRequest { .. } => (S::UNPROCESSABLE_ENTITY, "invalid_request", "Invalid request"),
            ApiError::NonFiniteNumber { .. } => (S::UNPROCESSABLE_ENTITY, "non_finite", "Non-finite number"),
            ApiError::BodyTooLarge { .. } => (S::PAYLOAD_TOO_LARGE, "body_too_large", "Request body too large"),
            ApiError::UnsupportedMediaType(_) => (
                S::UNSUPPORTED_MEDIA_TYPE,
                "unsupported_media_type",
                "Unsupported media type",
            ),
            ApiError::BadBody(_) => (S::BAD_REQUEST, "bad_body", "Unreadable request body"),
            ApiError::NoRoute(_) => (S::NOT_FOUND, "not_found", "Not found"),
            ApiError::MethodNotAllowed(_) => (S::METHOD_NOT_ALLOWED, "method_not_allowed", "Method not allowed"),
            ApiError::Timeout => (S::SERVICE_UNAVAILABLE, "timeout", "Request timed out"),
            ApiError::Busy { .. } => (S::SERVICE_UNAVAILABLE, "busy", "Server busy"),
            ApiError::RateLimited(_) => (S::TOO_MANY_REQUESTS, "rate_limited", "Too many requests"),
            ApiError::UnreadAnswers(Refusal::Client { .. }) => {
                (S::TOO_MANY_REQUESTS, "unread_answers", "Earlier answers not read yet")
            }
            ApiError::UnreadAnswers(Refusal::Server { .. }) => (
                S::SERVICE_UNAVAILABLE,
                "unread_answers",
                "Server holding too many unread answers",
            ),
            ApiError::BodyTimeout(_) => (S::REQUEST_TIMEOUT, "request_timeout", "Request body too slow"),
            ApiError::Unauthorized { .. } => (S::UNAUTHORIZED, "unauthorized", "Authentication required"),
            ApiError::Forbidden(_) => (S::FORBIDDEN, "forbidden", "Not allowed on this server"),
            ApiError::InsufficientScope(_) => (S::FORBIDDEN, "insufficient_scope", "Token not allowed this action"),
            ApiError::Reserved(_) => (S::CONFLICT, "reserved_robot", "Reserved robot"),
            ApiError::InsufficientStorage(_) => (S::INSUFFICIENT_STORAGE, "insufficient_storage", "Store full"),
            ApiError::NotReady(_) => (S::SERVICE_UNAVAILABLE, "not_ready", "Not ready"),
            ApiError::StorageUnavailable(_) => (S::SERVICE_UNAVAILABLE, "storage_unavailable", "Storage unavailable"),
            ApiError::SingularMassMatrix { .. } => {
                (S::UNPROCESSABLE_ENTITY, "singular_mass_matrix", "Singular mass matrix")
            }
            ApiError::TooMuchWork { .. } => (
                S::UNPROCESSABLE_ENTITY,
                "too_much_work",
                "The request would take too long",
            ),
            ApiError::Internal(_) => (S::INTERNAL_SERVER_ERROR, "internal", "Internal error"),
        }
    }

    /// The problem document for this error.
    pub fn problem(&self) -> Problem {
        let (status, code, title) = self.classify();
        let errors = match self {
            ApiError::Urdf(e) => {
                let reason = match e {
                    UrdfError::Invalid { message, .. } => message.clone(),
                    _ => e.to_string(),
                };
                e.element()
                    .map(|name| vec![InvalidParam { name, reason }])
                    .unwrap_or_default()
            }
            ApiError::NonFiniteNumber {
                field: Some(field),
                detail,
            } => vec![InvalidParam {
                name: clip(field, 200),
                reason: clip(detail, 600),
            }],
            ApiError::InvalidRequest { field, message } => {
                vec![InvalidParam {
                    name: clip(field, 200),
                    reason: clip(message, 600),
                }]
            }
            ApiError::InField { field, hint, source } => vec![InvalidParam {
                name: clip(field, 200),
                reason: clip(
                    &if hint.is_empty() {
                        source.to_string()
                    } else {
                        format!("{source}; {hint}")
                    },
                    600,
                ),
            }],
            ApiError::ResponseTooLarge { field, detail } | ApiError::TooMuchWork { field, detail } => {
                vec![InvalidParam {
                    name: field.to_string(),
                    reason: detail.clone(),
                }]
            }
            _ => Vec::new(),
        };
        Problem {
            problem_type: format!("/problems/{code}"),
            title: title.to_string(),
            status: status.as_u16(),
            detail: clip(&self.to_string(), MAX_DETAIL),
            code: code.to_string(),
            errors,
        }
    }
}

impl ApiError {
    /// A `q`-like field of the wrong length or with a non-finite entry, with the chain's joint
    /// names as the hint.
    pub fn joint_values(
        field: impl Into<String>,
        robot: &crate::model::Robot,
        chain: &crate::kinematics::Chain,
        source: KinematicsError,
    ) -> Self {
        let names: Vec<&str> = chain.joints.iter().map(|&j| robot.joints[j].name.as_str()).collect();
        let hint = if names.is_empty() {
            "this chain has no moving joints: send []".to_string()
        } else {
            format!(
                "one value per joint of the chain, base to tip: {}",
                clip(&names.join(", "), 400)
            )
        };
        ApiError::InField {
            field: field.into(),
            hint,
            source,
        }
    }

    /// A kinematics error about `field` (e.g. a target), named in the problem's `errors`.
    pub fn in_field(field: impl Into<String>, source: KinematicsError) -> Self {
        ApiError::InField {
            field: field.into(),
            hint: String::new(),
            source,
        }
    }
}

impl From<StoreError> for ApiError {
    fn from(e: StoreError) -> Self {
        match e {
            StoreError::Urdf(e) => ApiError::Urdf(e),
            e @ StoreError::OverBudget { .. } => ApiError::RobotTooLarge(format!(
                "{e} (the server's --max-robot-bytes); real robots need far less: is the tree generated?"
            )),
            StoreError::Io(e) => ApiError::Internal(format!("store: {e}")),
            StoreError::Full(detail) => ApiError::InsufficientStorage(detail),
            e @ StoreError::Reserved(_) => ApiError::Reserved(e.to_string()),
            StoreError::NotFound(id) => ApiError::RobotNotFound { id, named: Vec::new() },
            StoreError::Preload(detail) => ApiError::Internal(detail),
            StoreError::Unavailable(cause) => ApiError::StorageUnavailable(cause),
        }
    }
}

/// Why a mass matrix is singular, as far as the service can tell.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SingularCause {
    /// No link the chain moves has mass (nor the payload).
    ChainMovesNoMass,
    /// The joint itself moves no mass, or none beside the rest of the chain (13 orders of
    /// magnitude less).
    JointMovesNoMass,
    /// The joint moves mass, but only as the joints before it can at this configuration.
    Configuration,
}

fn singular_cause(cause: SingularCause) -> &'static str {
    match cause {
        SingularCause::ChainMovesNoMass => {
            "no link this chain moves has an <inertial>; add them to the URDF, or a \"payload\""
        }
        SingularCause::JointMovesNoMass => {
            "it moves no mass (nor rotational inertia), or next to none beside the rest of the chain (its own entry \
             of M is at most 1e-13 of the largest: masses or inertias 13 orders of magnitude apart); add <inertial> \
             elements to the links it moves, or a \"payload\""
        }
        SingularCause::Configuration => {
            "what it moves, it moves only as the joints before it can at this configuration (axes aligned around \
             links without mass, as a massless wrist at a singularity), or the inertias differ by more than 13 orders \
             of magnitude; move away from this configuration, or give the links their <inertial>"
        }
    }
}

fn named_hint(id: &str, named: &[String]) -> String {
    match named {
        [] => String::new(),
        [one] if one != id && one == id.trim() => {
            format!("; without the white space around it, '{one}' is a robot's id")
        }
        [one] => format!("; a robot with that name has id '{one}': send that as \"robot\""),
        many => format!(
            "; robots with that name have ids {}: send one of them as \"robot\"",
            many.iter().map(|id| format!("'{id}'")).collect::<Vec<_>>().join(", ")
        ),
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        if let ApiError::Internal(cause) = &self {
            tracing::error!(%cause, "internal error");
        }
        // Each such answer is in the access log and counted; the cause (a database that
        // cannot be reached) is logged as a warning where it is met, at most every 30 s.
        if let ApiError::StorageUnavailable(cause) = &self {
            tracing::debug!(%cause, "store unavailable");
        }
        let reason = match &self {
            ApiError::Busy { .. } => Some("busy"),
            ApiError::RateLimited(_) => Some("rate_limited"),
            ApiError::UnreadAnswers(_) => Some("unread_answers"),
            ApiError::Unauthorized { .. } => Some("unauthorized"),
            ApiError::Forbidden(_) => Some("forbidden"),
            ApiError::InsufficientScope(_) => Some("insufficient_scope"),
            ApiError::InsufficientStorage(_) => Some("store_full"),
            ApiError::BodyTooLarge { .. } => Some("body_too_large"),
            ApiError::BodyTimeout(_) => Some("body_timeout"),
            ApiError::Timeout => Some("timeout"),
            ApiError::StorageUnavailable(_) => Some("storage_unavailable"),
            ApiError::TooMuchWork { .. } | ApiError::ResponseTooLarge { .. } => Some("too_much_work"),
            _ => None,
        };
        if let Some(reason) = reason {
            crate::api::metrics::rejected(reason);
        }
        let problem = self.problem();
        let status = StatusCode::from_u16(problem.status).unwrap_or(StatusCode::INTERNAL_SERVER_ERROR);
        let body = serde_json::to_vec(&problem).unwrap_or_else(|_| b"{\"title\":\"Internal error\"}".to_vec());
        let mut response = (status, [(header::CONTENT_TYPE, PROBLEM_JSON)], body).into_response();
        let retry_after = match &self {
            ApiError::Busy { .. } | ApiError::UnreadAnswers(_) => Some("1"),
            ApiError::StorageUnavailable(_) => Some("2"),
            _ => None,
        };
        if let Some(seconds) = retry_after {
            response
                .headers_mut()
                .insert(header::RETRY_AFTER, header::HeaderValue::from_static(seconds));
        }
        // RFC 6750: the scheme, and why a token that was sent is refused.
        let challenge = match &self {
            ApiError::Unauthorized { invalid: true, .. } => Some("Bearer realm=\"urdfkin\", error=\"invalid_token\""),
            ApiError::Unauthorized { invalid: false, .. } => Some("Bearer realm=\"urdfkin\""),
            ApiError::InsufficientScope(_) => Some("Bearer realm=\"urdfkin\", error=\"insufficient_scope\""),
            _ => None,
        };
        if let Some(challenge) = challenge {
            response
                .headers_mut()
                .insert(header::WWW_AUTHENTICATE, header::HeaderValue::from_static(challenge));
        }
        response
    }
}
