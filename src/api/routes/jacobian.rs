use axum::extract::State;
use axum::Json;

use crate::api::dto::input::JointValues;
use crate::api::dto::jacobian::{FrameDto, JacobianRequest, JacobianResponse};
use crate::api::error::{ApiError, Problem};
use crate::api::extract::{in_element_of, ApiJson, RequestHints};
use crate::api::routes::fk::limit_warnings;
use crate::api::routes::{BodyProblems, BusyProblems};
use crate::api::AppState;
use crate::kinematics::jacobian::{geometric_jacobian, manipulability, JacobianFrame};
use crate::kinematics::prepared::ChainNames;

impl RequestHints for JacobianRequest {
    fn wrong_type_hint(path: &str, found: &str) -> Option<&'static str> {
        (found == "an array" && in_element_of(path, &["q"]))
            .then_some("/jacobian takes one configuration, q: [joint values]; send one request per configuration")
    }
}

/// The geometric Jacobian of the tip at `q`, with its singular values, manipulability and
/// condition number.
///
/// Rows are vx, vy, vz, wx, wy, wz of the tip frame's origin, in the base frame (default) or
/// the tip frame; columns follow `joints`. A mimic joint adds its multiplier times its own
/// axis to its leader's column.
#[utoipa::path(post, path = "/jacobian", operation_id = "compute_jacobian", tag = "kinematics",
    request_body(content = JacobianRequest, content_type = "application/json"),
    responses(
        (status = 200, description = "The Jacobian and the measures read off it", body = JacobianResponse),
        (status = 400, description = "Malformed JSON or an empty body", body = Problem, content_type = "application/problem+json"),
        (status = 404, description = "Unknown robot or link", body = Problem, content_type = "application/problem+json"),
        (status = 413, description = "Body larger than the configured limit", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "Not JSON", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "A field of the wrong shape, wrong number of joint values, or a base that is not above the tip",
            body = Problem, content_type = "application/problem+json"),
        BodyProblems,
        BusyProblems,
    ))]
pub async fn compute_jacobian(
    State(state): State<AppState>,
    ApiJson(request): ApiJson<JacobianRequest>,
) -> Result<Json<JacobianResponse>, ApiError> {
    let (stored, chain) = state
        .robot_chain(
            request.robot.as_deref(),
            request.base.as_deref(),
            request.tip.as_deref(),
        )
        .await?;
    let robot = stored.kinematics.robot();
    let JointValues(mut q) = request.q;
    request.angle_unit.q_to_rad(&chain, &mut q);
    chain
        .check_q(&q)
        .map_err(|e| ApiError::joint_values("q", robot, &chain, e))?;
    let frame = match request.frame {
        FrameDto::Base => JacobianFrame::Base,
        FrameDto::Tip => JacobianFrame::Tip,
    };
    let (_, j) = geometric_jacobian(&chain, &q, frame);
    if j.iter().any(|v| !v.is_finite()) {
        return Err(ApiError::invalid(
            "q",
            "the joint values are so large that the Jacobian overflows",
        ));
    }
    let measures = manipulability(&j);
    let mut warnings = Vec::new();
    limit_warnings(robot, &chain, &q, request.angle_unit, "q", &mut warnings);
    let ChainNames { base, tip, joints } = chain.names().clone();
    Ok(Json(JacobianResponse {
        robot: stored.id.clone(),
        base,
        tip,
        joints,
        frame: request.frame,
        jacobian: j.row_iter().map(|row| row.iter().copied().collect()).collect(),
        singular_values: measures.singular_values,
        manipulability: measures.measure,
        condition_number: measures.condition_number,
        warnings,
    }))
}
