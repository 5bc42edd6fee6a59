use axum::extract::State;
use axum::Json;

use crate::api::dto::{chain_names, FkPose, FkRequest, FkResponse, LinkFrame, Pose};
use crate::api::error::{ApiError, Problem};
use crate::api::extract::ApiJson;
use crate::api::AppState;
use crate::kinematics::{fk, Chain};
use crate::model::Robot;

/// The tip pose, and with `frames` every link's pose, at `q`.
fn evaluate(robot: &Robot, chain: &Chain, q: &[f64], frames: bool) -> Result<FkPose, ApiError> {
    let pose = Pose::from(&chain.tip_pose(q));
    // Finite inputs can still overflow (a prismatic joint at 1e308 m): the client's doing.
    if !pose.is_finite() {
        return Err(ApiError::invalid(
            "q",
            "the joint values are so large that the pose overflows",
        ));
    }
    let frames = frames.then(|| {
        fk::link_poses(robot, chain, q)
            .iter()
            .zip(&robot.links)
            .map(|(t, link)| LinkFrame {
                link: link.name.clone(),
                pose: Pose::from(t),
            })
            .collect()
    });
    Ok(FkPose { pose, frames })
}

/// Forward kinematics: the pose of `tip` in the `base` frame.
///
/// Give `q` for one configuration or `qs` for a batch. `q` lists the chain's moving,
/// non-mimic joints from base to tip (the answer's `joints` names them); mimic joints
/// follow their leaders. With `frames: true` the answer also has every link's pose in the
/// base frame (joints off the chain at zero, or at the limit nearest zero).
#[utoipa::path(post, path = "/fk", operation_id = "compute_fk", tag = "kinematics",
    request_body(content = FkRequest, content_type = "application/json"),
    responses(
        (status = 200, description = "The pose (for `q`) or poses (for `qs`)", body = FkResponse,
            example = json!({"robot": "cobot", "base": "base_link", "tip": "link_6",
                "joints": ["joint_0", "joint_1", "joint_2", "joint_3", "joint_4", "joint_5"],
                "pose": [[0.26741, -0.59702, 0.75635, 1.05553], [0.51232, -0.57671, -0.63635, 0.37418], [0.8161, 0.55766, 0.15165, 0.75784], [0.0, 0.0, 0.0, 1.0]],
                "position": [1.05553, 0.37418, 0.75784],
                "quaternion": {"w": 0.4589, "x": 0.65047, "y": -0.03255, "z": 0.60435},
                "rpy": [1.30528, -0.95463, 1.08974]})),
        (status = 400, description = "Malformed JSON", body = Problem, content_type = "application/problem+json"),
        (status = 404, description = "Unknown robot or link", body = Problem, content_type = "application/problem+json"),
        (status = 413, description = "Body larger than the configured limit", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "Not JSON", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Wrong number of joint values, non-finite numbers, or a base that is not above the tip",
            body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn compute_fk(
    State(state): State<AppState>,
    ApiJson(request): ApiJson<FkRequest>,
) -> Result<Json<FkResponse>, ApiError> {
    let (stored, chain) = state.robot_chain(
        request.robot.as_deref(),
        request.base.as_deref(),
        request.tip.as_deref(),
    )?;
    let robot = stored.kinematics.robot().clone();
    let (single, poses) = match (request.q, request.qs) {
        (Some(q), None) => {
            chain.check_q(&q)?;
            (Some(evaluate(&robot, &chain, &q, request.frames)?), None)
        }
        (None, Some(qs)) => {
            let limits = state.limits;
            if qs.len() > limits.max_batch {
                return Err(ApiError::invalid(
                    "qs",
                    format!(
                        "at most {} configurations per request, got {}",
                        limits.max_batch,
                        qs.len()
                    ),
                ));
            }
            if request.frames && qs.len().saturating_mul(robot.links.len()) > limits.max_frames {
                return Err(ApiError::invalid(
                    "frames",
                    format!(
                        "frames for {} configurations × {} links exceed the limit of {} poses",
                        qs.len(),
                        robot.links.len(),
                        limits.max_frames
                    ),
                ));
            }
            for (index, q) in qs.iter().enumerate() {
                chain.check_q(q).map_err(|source| ApiError::InBatch {
                    field: "qs",
                    index,
                    source,
                })?;
            }
            let (chain, robot, frames) = (chain.clone(), robot.clone(), request.frames);
            let poses = state
                .run_blocking(move || {
                    qs.iter()
                        .map(|q| evaluate(&robot, &chain, q, frames))
                        .collect::<Result<Vec<_>, _>>()
                })
                .await??;
            (None, Some(poses))
        }
        (Some(_), Some(_)) => {
            return Err(ApiError::invalid(
                "q",
                "give either q (one configuration) or qs (a batch), not both",
            ))
        }
        (None, None) => {
            return Err(ApiError::invalid(
                "q",
                "give q (one configuration) or qs (a batch of configurations)",
            ))
        }
    };
    let (pose, frames) = match single {
        Some(FkPose { pose, frames }) => (Some(pose), frames),
        None => (None, None),
    };
    let (base, tip, joints) = chain_names(&robot, &chain);
    Ok(Json(FkResponse {
        robot: stored.id.clone(),
        base,
        tip,
        joints,
        pose: pose.as_ref().map(|p| p.pose),
        position: pose.as_ref().map(|p| p.position),
        quaternion: pose.as_ref().map(|p| p.quaternion),
        rpy: pose.as_ref().map(|p| p.rpy),
        frames,
        poses,
    }))
}
