use axum::extract::State;
use axum::Json;
use nalgebra::{IsometryMatrix3, Matrix4, Rotation3, Translation3, UnitQuaternion};
use serde_json::Value;

use crate::api::dto::{chain_names, IkRequest, IkResponse, IkResult, LimitsModeDto};
use crate::api::error::{ApiError, Problem};
use crate::api::extract::ApiJson;
use crate::api::AppState;
use crate::kinematics::ik::{self, IkOptions, LimitsMode};
use crate::kinematics::KinematicsError;

const TARGET_SHAPES: &str = "a 4×4 matrix (array of 4 rows), {\"position\", \"quaternion\"} or {\"position\", \"rpy\"}";

fn numbers<const N: usize>(value: &Value, field: &str) -> Result<[f64; N], ApiError> {
    let invalid = || ApiError::invalid(field, format!("must be an array of {N} numbers"));
    let items = value.as_array().filter(|a| a.len() == N).ok_or_else(invalid)?;
    let mut out = [0.0; N];
    for (o, v) in out.iter_mut().zip(items) {
        *o = v.as_f64().ok_or_else(invalid)?;
    }
    Ok(out)
}

/// Reads a target in any of its three forms into a rigid transform.
fn parse_target(value: &Value, field: &str) -> Result<IsometryMatrix3<f64>, ApiError> {
    match value {
        Value::Array(rows) => {
            if rows.len() != 4 {
                return Err(ApiError::invalid(
                    field,
                    format!("a 4×4 matrix needs 4 rows, got {}", rows.len()),
                ));
            }
            let mut m = Matrix4::zeros();
            for (r, row) in rows.iter().enumerate() {
                let row = numbers::<4>(row, &format!("{field}[{r}]"))?;
                for (c, v) in row.iter().enumerate() {
                    m[(r, c)] = *v;
                }
            }
            Ok(ik::target_from_matrix(&m)?)
        }
        Value::Object(map) => {
            if let Some(unknown) = map
                .keys()
                .find(|k| !matches!(k.as_str(), "position" | "quaternion" | "rpy"))
            {
                return Err(ApiError::invalid(
                    field,
                    format!("unknown field '{unknown}'; a target is {TARGET_SHAPES}"),
                ));
            }
            let position = numbers::<3>(
                map.get("position")
                    .ok_or_else(|| ApiError::invalid(field, "missing 'position'"))?,
                &format!("{field}.position"),
            )?;
            let rotation = match (map.get("quaternion"), map.get("rpy")) {
                (Some(q), None) => {
                    let get = |k: &str| {
                        q.get(k).and_then(Value::as_f64).ok_or_else(|| {
                            ApiError::invalid(
                                format!("{field}.quaternion"),
                                "must be an object {\"w\", \"x\", \"y\", \"z\"} of numbers",
                            )
                        })
                    };
                    let quaternion = nalgebra::Quaternion::new(get("w")?, get("x")?, get("y")?, get("z")?);
                    let norm = quaternion.norm();
                    if (norm - 1.0).abs() > ik::ORTHONORMAL_TOLERANCE {
                        return Err(ApiError::Kinematics(KinematicsError::InvalidTarget(format!(
                            "the quaternion's norm is {norm:.6}, not 1 (tolerance {:.0e})",
                            ik::ORTHONORMAL_TOLERANCE
                        ))));
                    }
                    UnitQuaternion::new_normalize(quaternion).to_rotation_matrix()
                }
                (None, Some(rpy)) => {
                    let [roll, pitch, yaw] = numbers::<3>(rpy, &format!("{field}.rpy"))?;
                    Rotation3::from_euler_angles(roll, pitch, yaw)
                }
                (Some(_), Some(_)) => {
                    return Err(ApiError::invalid(field, "give either 'quaternion' or 'rpy', not both"))
                }
                (None, None) => return Err(ApiError::invalid(field, "missing 'quaternion' or 'rpy'")),
            };
            Ok(IsometryMatrix3::from_parts(
                Translation3::new(position[0], position[1], position[2]),
                rotation,
            ))
        }
        _ => Err(ApiError::invalid(field, format!("a target is {TARGET_SHAPES}"))),
    }
}

/// Inverse kinematics: every closed-form solution for a tip pose.
///
/// For 6R arms whose axes 2, 3, 4 are parallel and whose axes 5 and 6 intersect (the course
/// cobot, the Universal Robots family), detected from the URDF's geometry. Solutions come in
/// branch order: shoulder `front` before `back`, then wrist `positive` before `negative`,
/// then elbow `positive` before `negative` (the course's order). Angles are in (−π, π],
/// moved by 2π toward `seed` where the limits allow. At the wrist singularity q6 is free and
/// taken from the seed (or 0), flagged `singular: "wrist"`; likewise q1 when the wrist centre
/// is on axis 1 (`"shoulder"`); at full stretch the elbow branches coincide (`"elbow"`).
/// Branches that coincide are returned once. Every solution reproduces the target: its
/// residual is reported. An unreachable target is a `200` with no solutions and a `reason`.
#[utoipa::path(post, path = "/ik", operation_id = "solve_ik", tag = "kinematics",
    request_body(content = IkRequest, content_type = "application/json"),
    responses(
        (status = 200, description = "Every solution (possibly none, with a `reason`)", body = IkResponse),
        (status = 400, description = "Malformed JSON", body = Problem, content_type = "application/problem+json"),
        (status = 404, description = "Unknown robot or link", body = Problem, content_type = "application/problem+json"),
        (status = 413, description = "Body larger than the configured limit", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "Not JSON", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Invalid target (bottom row, orthonormality, non-finite numbers), seed of the wrong length, or a chain outside every analytic family",
            body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn solve_ik(
    State(state): State<AppState>,
    ApiJson(request): ApiJson<IkRequest>,
) -> Result<Json<IkResponse>, ApiError> {
    let (stored, chain) = state.robot_chain(
        request.robot.as_deref(),
        request.base.as_deref(),
        request.tip.as_deref(),
    )?;
    // A chain outside every family is refused before any target is read.
    let (method, family) = chain.ik.method_and_family()?;
    let limits = match request.limits {
        LimitsModeDto::Flag => LimitsMode::Flag,
        LimitsModeDto::Enforce => LimitsMode::Enforce,
    };
    let seed = request.seed;
    let options = IkOptions::default();
    let (single, results) = match (request.target, request.targets) {
        (Some(target), None) => {
            let target = parse_target(&target, "target")?;
            let answer = ik::solve(&chain, &target, seed.as_deref(), limits, &options)?;
            (Some(IkResult::from(&answer)), None)
        }
        (None, Some(targets)) => {
            if targets.len() > state.limits.max_batch {
                return Err(ApiError::invalid(
                    "targets",
                    format!(
                        "at most {} targets per request, got {}",
                        state.limits.max_batch,
                        targets.len()
                    ),
                ));
            }
            let targets = targets
                .iter()
                .enumerate()
                .map(|(i, t)| parse_target(t, &format!("targets[{i}]")))
                .collect::<Result<Vec<_>, _>>()?;
            let chain = chain.clone();
            let results = state
                .run_blocking(move || {
                    targets
                        .iter()
                        .map(|t| ik::solve(&chain, t, seed.as_deref(), limits, &options).map(|a| IkResult::from(&a)))
                        .collect::<Result<Vec<_>, _>>()
                })
                .await??;
            (None, Some(results))
        }
        (Some(_), Some(_)) => {
            return Err(ApiError::invalid(
                "target",
                "give either target or targets (a batch), not both",
            ))
        }
        (None, None) => {
            return Err(ApiError::invalid(
                "target",
                format!("give target ({TARGET_SHAPES}) or targets (a batch)"),
            ))
        }
    };
    let (solutions, details, reason) = match single {
        Some(r) => (Some(r.solutions), Some(r.details), r.reason),
        None => (None, None, None),
    };
    let (base, tip, joints) = chain_names(stored.kinematics.robot(), &chain);
    Ok(Json(IkResponse {
        robot: stored.id.clone(),
        base,
        tip,
        joints,
        method,
        family,
        solutions,
        details,
        reason,
        results,
    }))
}
