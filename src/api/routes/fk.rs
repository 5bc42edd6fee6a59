use axum::extract::State;

use std::future::Future;
use std::sync::Arc;

use crate::api::batch::{
    after_lookup, check_batch_len, check_response_bytes, in_parts, one_or_batch, per_item_serialized, serialized_with,
    threads_for, Answer, Entries, NamesChain, OneOrBatch, Reply, SerializedItems,
};
use crate::api::dto::fk::{FkItem, FkPose, FkRequest, FkResponse, LinkFrame};
use crate::api::dto::input::{JointRows, JointValues};
use crate::api::dto::{read, write, AngleUnit, Pose};
use crate::api::error::{ApiError, Problem};
use crate::api::extract::{in_element_of, parse_json, ApiJson, RequestHints};
use crate::api::routes::{BodyProblems, BusyProblems};
use crate::api::AppState;
use crate::kinematics::{fk, Chain, PreparedChain};
use crate::model::Robot;
use crate::store::StoredRobot;

impl RequestHints for FkRequest {
    fn unknown_field_hint(field: &str) -> Option<&'static str> {
        matches!(field, "target" | "targets" | "seed" | "limits")
            .then_some("did you mean POST /ik? (/fk takes q or qs, joint values)")
    }

    fn wrong_type_hint(path: &str, found: &str) -> Option<&'static str> {
        (found == "an array" && in_element_of(path, &["q"]))
            .then_some("q is one configuration; send several as \"qs\": [[…], …]")
    }

    const BATCH_ENTRIES: Option<&'static str> = Some("qs");

    fn set_batch_entries(&mut self, entries: Entries) {
        self.qs = Some(JointRows::Unread(entries));
    }

    /// `{"q": […]}`, with or without `"robot": "…"`.
    fn read_plain(body: &[u8]) -> Option<Self> {
        let [q, robot] = read::flat_object(std::str::from_utf8(body).ok()?, ["q", "robot"])?;
        let Some(read::FlatValue::Numbers(q)) = q else {
            return None;
        };
        Some(FkRequest {
            robot: read::optional_string(robot)?,
            q: Some(JointValues(q)),
            qs: None,
            base: None,
            tip: None,
            frames: false,
            angle_unit: AngleUnit::default(),
        })
    }
}

/// Rows per thread below which reading them is not worth a thread of its own (a few hundred
/// nanoseconds each).
const ROWS_PER_READER: usize = 1024;

/// The configurations of `qs` for a chain of `dof` joints, read on up to `width` threads
/// when the structural split left them as text. The split reads only brackets, so a row
/// this reader does not take (a number out of range, a string, a body that is not JSON)
/// sends the body back to serde, read whole: the answer a body without the split gets.
fn batch_rows(qs: JointRows, dof: usize, width: usize) -> Result<Vec<Vec<f64>>, ApiError> {
    let entries = match qs.into_rows(dof) {
        Ok(rows) => return Ok(rows),
        Err(entries) => entries,
    };
    let threads = threads_for(width, entries.len(), ROWS_PER_READER);
    let rows = in_parts(entries.spans(), threads, |_, part| {
        part.iter()
            .map(|span| read::numbers(entries.text(span), dof))
            .collect::<Vec<_>>()
    });
    if let Some(rows) = rows.into_iter().collect::<Option<Vec<_>>>() {
        return Ok(rows);
    }
    let whole = parse_json::<FkRequest>(entries.body().unwrap_or_default().as_bytes())?;
    Ok(whole.qs.and_then(|qs| qs.into_rows(dof).ok()).unwrap_or_default())
}

/// Most limit warnings in one answer.
pub(crate) const MAX_WARNINGS: usize = 20;
/// Bytes of one pose in JSON (16 + 3 + 4 + 3 numbers at full precision), roughly.
const POSE_JSON_BYTES: usize = 640;

/// Joint values outside the URDF limits, in the request's unit, with a hint when a value
/// looks like degrees sent as radians.
pub(crate) fn limit_warnings(
    robot: &Robot,
    chain: &Chain,
    q: &[f64],
    unit: AngleUnit,
    field: impl std::fmt::Display,
    out: &mut Vec<String>,
) {
    for (i, value, (lower, upper)) in chain.outside_limits(q) {
        if out.len() >= MAX_WARNINGS {
            if out.len() == MAX_WARNINGS {
                out.push(format!(
                    "… and more values outside the limits (only the first {MAX_WARNINGS} are listed)"
                ));
            }
            return;
        }
        let joint = &robot.joints[chain.joints[i]];
        let rotational = chain.rotational[i];
        let (shown, lower, upper, unit_name) = if rotational {
            (
                unit.from_rad(value),
                unit.from_rad(lower),
                unit.from_rad(upper),
                unit.as_str(),
            )
        } else {
            (value, lower, upper, "m")
        };
        let shown = if shown.abs() < 1e6 {
            format!("{shown:.6}")
        } else {
            format!("{shown:.3e}")
        };
        let mut warning = format!(
            "{field}[{i}] = {shown} {unit_name} is outside joint '{}' limits [{lower:.4}, {upper:.4}] {unit_name}",
            crate::api::error::clip(&joint.name, 80)
        );
        if rotational && unit == AngleUnit::Rad && value.abs() > std::f64::consts::TAU {
            warning.push_str("; is it in degrees? send \"angle_unit\": \"deg\"");
        }
        out.push(warning);
    }
}

/// The tip pose, and with `frames` every link's pose, at `q` (radians); errors name the field
/// `field()` (written only then: batches have thousands of rows).
fn evaluate(
    robot: &Robot,
    chain: &Chain,
    (field, q): (impl Fn() -> String, &[f64]),
    frames: bool,
    unit: AngleUnit,
) -> Result<FkPose, ApiError> {
    chain
        .check_q(q)
        .map_err(|e| ApiError::joint_values(field(), robot, chain, e))?;
    let pose = Pose::new(&chain.tip_pose(q), unit);
    // Finite inputs can still overflow (a prismatic joint at 1e308 m): the client's doing.
    if !pose.is_finite() {
        return Err(ApiError::invalid(
            field(),
            "the joint values are so large that the pose overflows",
        ));
    }
    let frames = frames.then(|| {
        fk::link_frames(robot, chain, q)
            .iter()
            .zip(&robot.links)
            .map(|(t, link)| LinkFrame {
                link: link.name.clone(),
                pose: Pose::new(t, unit),
            })
            .collect()
    });
    Ok(FkPose { pose, frames })
}

/// Every configuration's pose or problem, written as JSON on up to `width` threads (each
/// pose takes about `bytes_per_pose`), and the limit warnings of all of them (in row order,
/// after the poses: a cheap pass, and one list to cap).
fn batch_poses(
    robot: &Robot,
    chain: &Chain,
    qs: JointRows,
    (frames, unit): (bool, AngleUnit),
    width: usize,
    bytes_per_pose: usize,
) -> Result<(SerializedItems, Vec<String>), ApiError> {
    let rows = batch_rows(qs, chain.dof(), width)?;
    let in_rad = |row: &[f64]| -> Option<Vec<f64>> {
        (unit != AngleUnit::Rad).then(|| {
            let mut q = row.to_vec();
            unit.q_to_rad(chain, &mut q);
            q
        })
    };
    let poses = per_item_serialized::<_, _, FkItem>(&rows, width, bytes_per_pose, |i, row| {
        let converted = in_rad(row);
        let q = converted.as_deref().unwrap_or(row);
        evaluate(robot, chain, (|| format!("qs[{i}]"), q), frames, unit)
    })?;
    let mut warnings = Vec::new();
    for (i, (row, &succeeded)) in rows.iter().zip(&poses.succeeded).enumerate() {
        if warnings.len() > MAX_WARNINGS {
            break;
        }
        if succeeded {
            let converted = in_rad(row);
            let q = converted.as_deref().unwrap_or(row);
            limit_warnings(robot, chain, q, unit, format_args!("qs[{i}]"), &mut warnings);
        }
    }
    Ok((poses, warnings))
}

/// Forward kinematics: the pose of `tip` in the `base` frame.
///
/// Give `q` for one configuration or `qs` for a batch (each configuration answered on its
/// own, one of the wrong length with its own problem; a row that is not an array of numbers
/// fails the request). `q` lists the chain's moving, non-mimic joints from
/// base to tip (the answer's `joints` names them); mimic joints follow their leaders. With
/// `frames: true` the answer also has every link's pose in the base frame (joints off the
/// chain at zero, or at the limit nearest zero). With `angle_unit: "deg"`, joint values and
/// RPY are in degrees. Values outside the URDF limits are answered, with `warnings`.
#[utoipa::path(post, path = "/fk", operation_id = "compute_fk", tag = "kinematics",
    request_body(content = FkRequest, content_type = "application/json"),
    responses(
        (status = 200, description = "The pose (for `q`) or poses (for `qs`)", body = FkResponse,
            example = json!({"robot": "cobot", "base": "base_link", "tip": "link_6",
                "joints": ["joint_0", "joint_1", "joint_2", "joint_3", "joint_4", "joint_5"], "angle_unit": "rad",
                "pose": [[0.26741, -0.59702, 0.75635, 1.05553], [0.51232, -0.57671, -0.63635, 0.37418], [0.8161, 0.55766, 0.15165, 0.75784], [0.0, 0.0, 0.0, 1.0]],
                "position": [1.05553, 0.37418, 0.75784],
                "quaternion": {"w": 0.4589, "x": 0.65047, "y": -0.03255, "z": 0.60435},
                "rpy": [1.30528, -0.95463, 1.08974]})),
        (status = 400, description = "Malformed JSON or an empty body", body = Problem, content_type = "application/problem+json"),
        (status = 404, description = "Unknown robot or link", body = Problem, content_type = "application/problem+json"),
        (status = 413, description = "Body larger than the configured limit", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "Not JSON", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "A field of the wrong shape (named by its path, down to a batch row's entry: `qs[3][2]`), both or neither of `q` and `qs`, wrong number of joint values, non-finite numbers, a base that is not above the tip, or an answer over the size limit",
            body = Problem, content_type = "application/problem+json"),
        BodyProblems,
        BusyProblems,
    ))]
pub fn compute_fk(
    State(state): State<AppState>,
    ApiJson(request): ApiJson<FkRequest>,
) -> impl Future<Output = Result<Reply<FkResponse>, ApiError>> {
    // Not an `async fn`: the router boxes this future for every request (see [`Answer`]).
    after_lookup(state, request, answer_fk)
}

impl NamesChain for FkRequest {
    fn chain_names(&self) -> (Option<&str>, Option<&str>, Option<&str>) {
        (self.robot.as_deref(), self.base.as_deref(), self.tip.as_deref())
    }
}

/// [`compute_fk`] once the robot is found: a single pose at once, a batch as work for the
/// batch pool. (Outside the handler, so that its locals are not part of the handler's
/// future, which the router boxes for every request: see [`Answer`].)
fn answer_fk<'a>(
    state: &'a AppState,
    stored: &StoredRobot,
    chain: Arc<PreparedChain>,
    request: FkRequest,
) -> Result<Answer<'a, FkResponse>, ApiError> {
    let robot = stored.kinematics.robot().clone();
    let (unit, frames) = (request.angle_unit, request.frames);
    let mut response = FkResponse::new(&stored.id, &chain, unit);
    let per_pose = POSE_JSON_BYTES
        + if frames {
            robot.links.iter().map(|l| l.name.len() + POSE_JSON_BYTES + 16).sum()
        } else {
            0
        };
    match one_or_batch(request.q, request.qs, ("q", "qs"), "an array of joint values")? {
        OneOrBatch::One(JointValues(mut q)) => {
            unit.q_to_rad(&chain, &mut q);
            response.set_single(evaluate(&robot, &chain, (|| "q".into(), &q), frames, unit)?);
            limit_warnings(&robot, &chain, &q, unit, "q", &mut response.warnings);
            // The names come on top of the pose: 1 KiB in all without frames, within the
            // allocator's per-thread cache (answers with longer names grow it).
            Reply::written(per_pose + 384, |out| write::fk_response(out, &response)).map(Answer::Ready)
        }
        OneOrBatch::Batch(qs) => {
            check_batch_len(state, "qs", qs.len())?;
            let what = if frames { "this batch with frames" } else { "this batch" };
            let estimate = qs.rows(chain.dof()).saturating_mul(per_pose);
            check_response_bytes(state.limits.max_response_bytes, "qs", estimate, what)?;
            // Computed and serialised in one task on the pool, on as many of its threads as
            // are free.
            Ok(Answer::OnPool(Box::pin(async move {
                state
                    .pools
                    .batches
                    .run_on_free_threads(move |width| {
                        let (poses, warnings) = batch_poses(&robot, &chain, qs, (frames, unit), width, per_pose)?;
                        response.warnings = warnings;
                        serialized_with(&response, "poses", poses)
                    })
                    .await?
            })))
        }
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    /// What serde reads: the robot and `q` (bits), when every other field is its default.
    fn by_serde(body: &str) -> Option<(Option<String>, Vec<u64>)> {
        let request: FkRequest = serde_json::from_str(body).ok()?;
        let plain = request.qs.is_none()
            && request.base.is_none()
            && request.tip.is_none()
            && !request.frames
            && request.angle_unit == AngleUnit::default();
        plain.then(|| {
            let q = request
                .q
                .map_or_else(Vec::new, |q| q.0.iter().map(|v| v.to_bits()).collect());
            (request.robot, q)
        })
    }

    fn by_plain_reader(body: &str) -> Option<(Option<String>, Vec<u64>)> {
        let request = FkRequest::read_plain(body.as_bytes())?;
        assert!(request.qs.is_none() && request.base.is_none() && request.tip.is_none() && !request.frames);
        assert_eq!(request.angle_unit, AngleUnit::default());
        Some((request.robot, request.q?.0.iter().map(|v| v.to_bits()).collect()))
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(4_096))]

        /// The plain reader of `/fk` bodies takes `{"q": […]}` with or without a robot, in
        /// either order, in any JSON whitespace, and reads what serde reads, to the bit; with
        /// one byte replaced, whatever it still takes is what serde reads too.
        #[test]
        fn the_plain_reader_reads_what_serde_reads(
            numbers in proptest::collection::vec(
                prop_oneof![
                    any::<f64>().prop_filter_map("finite", |v| v.is_finite().then(|| serde_json::to_string(&v).unwrap())),
                    "-?(0|[1-9][0-9]{0,3})(\\.[0-9]{1,18})?([eE][+-]?[0-9]{1,3})?",
                ],
                0..8,
            ),
            robot in prop_oneof![Just(None), "[a-z0-9_-]{0,12}".prop_map(Some), "[^\"]{0,6}".prop_map(Some)],
            robot_first in any::<bool>(),
            extra in prop_oneof![Just(""), Just(r#""tip": "x""#), Just(r#""q": []"#), Just(r#""angle_unit": "rad""#)],
            space in proptest::collection::vec("[ \t\n\r]{0,2}", 12),
            replace in (any::<prop::sample::Index>(), prop::sample::select(
                b"\"\\,:[]{} e-0.\tx\x01\xc3".to_vec()
            )),
        ) {
            let s = |i: usize| space[i].as_str();
            let q = format!(r#""q"{}:{}[{}{}]"#, s(0), s(1), s(2), numbers.join(&format!("{},{}", s(3), s(4))));
            let mut members = vec![q];
            if let Some(robot) = &robot {
                let robot = format!(r#""robot"{}:{}"{robot}""#, s(5), s(6));
                if robot_first { members.insert(0, robot) } else { members.push(robot) }
            }
            if !extra.is_empty() {
                members.push(extra.to_string());
            }
            let body = format!("{}{{{}{}{}}}{}", s(7), s(8), members.join(&format!("{},{}", s(9), s(10))), s(11), s(0));
            let serde = by_serde(&body);
            match by_plain_reader(&body) {
                Some(plain) => prop_assert_eq!(Some(plain), serde.clone(), "{}", body),
                // The plain shape (a robot id of plain characters, no other field) is taken
                // whenever serde takes it.
                None => prop_assert!(
                    serde.is_none() || !extra.is_empty() || robot.as_deref().is_some_and(|r| r.contains(|c: char| c == '\\' || c < ' ')),
                    "not taken: {}", body
                ),
            }
            let mut bytes = body.clone().into_bytes();
            bytes[replace.0.index(body.len())] = replace.1;
            if let Ok(mutated) = std::str::from_utf8(&bytes) {
                if let Some(plain) = by_plain_reader(mutated) {
                    prop_assert_eq!(Some(plain), by_serde(mutated), "{}", mutated);
                }
            }
        }
    }

    #[test]
    fn only_the_plain_shape_is_taken() {
        for body in [
            r#"{"q": [0.5, 1]}"#,
            r#" {"robot":"ur5-1a2b","q":[]} "#,
            r#"{"q":[1e2],"robot":"é"}"#,
        ] {
            assert!(FkRequest::read_plain(body.as_bytes()).is_some(), "{body}");
            assert_eq!(by_plain_reader(body), by_serde(body), "{body}");
        }
        for body in [
            r#"{}"#,
            r#"{"q": 0.5}"#,
            r#"{"q": null}"#,
            r#"{"q": [0.5], "q": [1]}"#,
            r#"{"robot": "a\"b", "q": [1]}"#,
            r#"{"robot": "a\\b", "q": [1]}"#,
            "{\"robot\": \"a\tb\", \"q\": [1]}",
            r#"{"\u0071": [1]}"#,
            r#"{"q": [1,]}"#,
            r#"{"q": [01]}"#,
            r#"{"q": [1e400]}"#,
            r#"{"q": [1]} x"#,
            r#"{"q": [[1]]}"#,
            r#"{"robot": ["a"], "q": [1]}"#,
            r#"{"q": "1"}"#,
            "\u{feff}{\"q\": [1]}",
        ] {
            assert!(FkRequest::read_plain(body.as_bytes()).is_none(), "{body}");
        }
    }
}
