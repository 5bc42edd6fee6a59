//! JSON written directly for what the service answers most: the items batches answer by the
//! ten thousand (an FK pose, an IK result) and the single `/fk` and `/ik` answers. The bytes
//! are those of the derived `Serialize`, which stays the definition (the tests compare the
//! two on every shape), at about half the cost: field names are written as literals instead
//! of being escaped one byte at a time, and the structure has no serde state machine behind
//! it.

use std::convert::Infallible;
use std::sync::{Arc, LazyLock};

use serde_json::ser::{CompactFormatter, Formatter};

use super::fk::{FkPose, FkResponse};
use super::ik::{BranchDto, IkOutcome, IkResponse, IkWireForm, LeastSquaresDto, NumericRun, ResidualDto};
use super::{AngleUnit, Pose, Quaternion};
use crate::kinematics::ik::{BranchLabels, IkSolution, MissingBranch, FAMILY_BRANCH_LABELS};
use crate::kinematics::prepared::ChainNames;
use crate::kinematics::PreparedChain;

/// A number as serde_json writes it: shortest round trip, `null` when not finite.
#[inline]
fn number(out: &mut Vec<u8>, v: f64) {
    if v.is_finite() {
        // Writing to a Vec cannot fail.
        let _ = CompactFormatter.write_f64(out, v);
    } else {
        out.extend_from_slice(b"null");
    }
}

/// `[a,b,…]`, each item written by `item`; `E` is `Infallible` for writers that cannot fail.
#[inline]
fn array<T, E>(
    out: &mut Vec<u8>,
    items: &[T],
    mut item: impl FnMut(&mut Vec<u8>, &T) -> Result<(), E>,
) -> Result<(), E> {
    out.push(b'[');
    for (i, x) in items.iter().enumerate() {
        if i > 0 {
            out.push(b',');
        }
        item(out, x)?;
    }
    out.push(b']');
    Ok(())
}

fn numbers(out: &mut Vec<u8>, values: &[f64]) {
    let Ok(()) = array::<_, Infallible>(out, values, |out, &v| {
        number(out, v);
        Ok(())
    });
}

/// Whether `s` has a byte serde_json escapes: a quote, a backslash or a control character.
/// Eight bytes at a time: IK answers carry sentences (`missing` branches' reasons).
fn needs_escape(s: &[u8]) -> bool {
    crate::api::word::first_json_escape(s).is_some()
}

/// A string as serde_json writes it: as is unless it has a quote, a backslash or a control
/// character, which serde_json escapes.
fn string(out: &mut Vec<u8>, s: &str) -> serde_json::Result<()> {
    if !needs_escape(s.as_bytes()) {
        out.push(b'"');
        out.extend_from_slice(s.as_bytes());
        out.push(b'"');
        Ok(())
    } else {
        serde_json::to_writer(out, s)
    }
}

fn string_or_null(out: &mut Vec<u8>, s: Option<&str>) -> serde_json::Result<()> {
    match s {
        Some(s) => string(out, s),
        None => {
            out.extend_from_slice(b"null");
            Ok(())
        }
    }
}

fn strings<S: AsRef<str>>(out: &mut Vec<u8>, values: &[S]) -> serde_json::Result<()> {
    array(out, values, |out, s| string(out, s.as_ref()))
}

fn boolean(out: &mut Vec<u8>, b: bool) {
    out.extend_from_slice(if b { b"true" } else { b"false" });
}

/// Where a number was written in `out`: its bits, and its digits' place.
type WrittenNumber = (u64, usize, usize);

/// The bits of a pose's last row, `[0, 0, 0, 1]`.
const HOMOGENEOUS_ROW: [u64; 4] = [0, 0, 0, 0x3ff0_0000_0000_0000];

/// A 4×4 matrix; returns where the first three rows' last numbers (a pose's translation)
/// were written, for [`translation`]. A row `[0, 0, 0, 1]` (a pose's last) is a literal.
fn matrix(out: &mut Vec<u8>, rows: &[[f64; 4]; 4]) -> [WrittenNumber; 3] {
    let mut last = [(0, 0, 0); 3];
    out.push(b'[');
    for (i, row) in rows.iter().enumerate() {
        if i > 0 {
            out.push(b',');
        }
        let start;
        if row.map(f64::to_bits) == HOMOGENEOUS_ROW {
            out.extend_from_slice(b"[0.0,0.0,0.0,");
            start = out.len();
            out.extend_from_slice(b"1.0");
        } else {
            out.push(b'[');
            for v in &row[..3] {
                number(out, *v);
                out.push(b',');
            }
            start = out.len();
            number(out, row[3]);
        }
        if let Some(last) = last.get_mut(i) {
            *last = (row[3].to_bits(), start, out.len());
        }
        out.push(b']');
    }
    out.push(b']');
    last
}

/// `[x,y,z]`, each copied from where the matrix before wrote it when it is the same number
/// (the position is the pose's last column).
fn translation(out: &mut Vec<u8>, position: &[f64; 3], written: &[WrittenNumber; 3]) {
    out.push(b'[');
    for (i, (&v, &(bits, start, end))) in position.iter().zip(written).enumerate() {
        if i > 0 {
            out.push(b',');
        }
        if v.to_bits() == bits {
            out.extend_from_within(start..end);
        } else {
            number(out, v);
        }
    }
    out.push(b']');
}

fn quaternion(out: &mut Vec<u8>, q: &Quaternion) {
    out.extend_from_slice(b"{\"w\":");
    number(out, q.w);
    out.extend_from_slice(b",\"x\":");
    number(out, q.x);
    out.extend_from_slice(b",\"y\":");
    number(out, q.y);
    out.extend_from_slice(b",\"z\":");
    number(out, q.z);
    out.push(b'}');
}

/// The fields an answer opens with (the robot's id, the chain and its joints), without the
/// opening brace.
fn chain_fields(out: &mut Vec<u8>, robot: &str, base: &str, tip: &str, joints: &[Arc<str>]) -> serde_json::Result<()> {
    out.extend_from_slice(b"\"robot\":");
    string(out, robot)?;
    out.extend_from_slice(b",\"base\":");
    string(out, base)?;
    out.extend_from_slice(b",\"tip\":");
    string(out, tip)?;
    out.extend_from_slice(b",\"joints\":");
    strings(out, joints)
}

/// The fields every answer on a chain opens with, `"robot":…,"base":…,"tip":…,"joints":[…]`,
/// written once per chain and kept with it ([`PreparedChain::memo`]): the same bytes in
/// every answer, where writing them checks every name for characters to escape.
#[derive(Debug)]
pub struct ChainHead {
    robot: String,
    json: Box<[u8]>,
}

impl ChainHead {
    /// The head of answers on the chain named `names` of the robot `robot`.
    pub fn new(robot: &str, names: &ChainNames) -> Option<ChainHead> {
        let mut json = Vec::new();
        chain_fields(&mut json, robot, &names.base, &names.tip, &names.joints).ok()?;
        Some(ChainHead {
            robot: robot.to_string(),
            json: json.into(),
        })
    }
}

/// The [`ChainHead`] of `robot`'s `chain` (written on the first call); `None` for a chain
/// whose kept head is another robot id's (one robot's chains are its own, so not expected).
pub fn chain_head(robot: &str, chain: &PreparedChain) -> Option<Arc<ChainHead>> {
    let head = chain.memo(|chain| ChainHead::new(robot, chain.names()).map(Arc::new))?;
    head.as_ref().filter(|head| head.robot == robot).cloned()
}

/// The chain fields of an answer: its kept head, or written now.
fn head_fields(
    out: &mut Vec<u8>,
    head: Option<&ChainHead>,
    (robot, base, tip, joints): (&str, &str, &str, &[Arc<str>]),
) -> serde_json::Result<()> {
    match head {
        Some(head) => {
            out.extend_from_slice(&head.json);
            Ok(())
        }
        None => chain_fields(out, robot, base, tip, joints),
    }
}

fn angle_unit_field(out: &mut Vec<u8>, unit: AngleUnit) {
    out.extend_from_slice(match unit {
        AngleUnit::Rad => b",\"angle_unit\":\"rad\"",
        AngleUnit::Deg => b",\"angle_unit\":\"deg\"",
    });
}

/// `,"warnings":[…]` unless there are none.
fn warnings_field(out: &mut Vec<u8>, warnings: &[String]) -> serde_json::Result<()> {
    if !warnings.is_empty() {
        out.extend_from_slice(b",\"warnings\":");
        strings(out, warnings)?;
    }
    Ok(())
}

/// The fields of a pose without the braces (it is flattened into its owners).
fn pose_fields(out: &mut Vec<u8>, pose: &Pose) {
    out.extend_from_slice(b"\"pose\":");
    let written = matrix(out, &pose.pose);
    out.extend_from_slice(b",\"position\":");
    translation(out, &pose.position, &written);
    out.extend_from_slice(b",\"quaternion\":");
    quaternion(out, &pose.quaternion);
    out.extend_from_slice(b",\"rpy\":");
    numbers(out, &pose.rpy);
}

/// `,"frames":[…]`.
fn frames_field(out: &mut Vec<u8>, frames: &[super::fk::LinkFrame]) -> serde_json::Result<()> {
    out.extend_from_slice(b",\"frames\":");
    array(out, frames, |out, frame| {
        out.extend_from_slice(b"{\"link\":");
        string(out, &frame.link)?;
        out.push(b',');
        pose_fields(out, &frame.pose);
        out.push(b'}');
        Ok(())
    })
}

/// `pose` as its `Serialize` writes it.
pub fn fk_pose(out: &mut Vec<u8>, pose: &FkPose) -> serde_json::Result<()> {
    out.push(b'{');
    pose_fields(out, &pose.pose);
    if let Some(frames) = &pose.frames {
        frames_field(out, frames)?;
    }
    out.push(b'}');
    Ok(())
}

/// `response` as its `Serialize` writes it (a batch's `poses`, which batches send in parts,
/// by serde).
pub fn fk_response(out: &mut Vec<u8>, r: &FkResponse) -> serde_json::Result<()> {
    out.push(b'{');
    head_fields(out, r.head.as_deref(), (&r.robot, &r.base, &r.tip, &r.joints))?;
    angle_unit_field(out, r.angle_unit);
    let mut written = None;
    if let Some(pose) = &r.pose {
        out.extend_from_slice(b",\"pose\":");
        written = Some(matrix(out, pose));
    }
    if let Some(position) = &r.position {
        out.extend_from_slice(b",\"position\":");
        match &written {
            Some(written) => translation(out, position, written),
            None => numbers(out, position),
        }
    }
    if let Some(q) = &r.quaternion {
        out.extend_from_slice(b",\"quaternion\":");
        quaternion(out, q);
    }
    if let Some(rpy) = &r.rpy {
        out.extend_from_slice(b",\"rpy\":");
        numbers(out, rpy);
    }
    if let Some(frames) = &r.frames {
        frames_field(out, frames)?;
    }
    if let Some(poses) = &r.poses {
        out.extend_from_slice(b",\"poses\":");
        serde_json::to_writer(&mut *out, poses)?;
    }
    warnings_field(out, &r.warnings)?;
    out.push(b'}');
    Ok(())
}

/// Every closed-form family's branches as serde writes them, written once: an answer's
/// branch is then one copy rather than six strings checked for escapes (an IK answer has
/// eight, a batch eight per target).
static WRITTEN_BRANCHES: LazyLock<Vec<(BranchLabels, Box<[u8]>)>> = LazyLock::new(|| {
    FAMILY_BRANCH_LABELS
        .iter()
        .flat_map(|table| table.iter())
        .map(|labels| {
            let labels: BranchLabels = labels;
            let mut json = Vec::new();
            // A map of strings into memory cannot fail; an empty entry would only be unused.
            let _ = serde_json::to_writer(&mut json, &BranchDto(labels));
            (labels, json.into_boxed_slice())
        })
        .filter(|(_, json)| !json.is_empty())
        .collect()
});

fn branch(out: &mut Vec<u8>, dto: &BranchDto) -> serde_json::Result<()> {
    let BranchDto(labels) = dto;
    // By address: the families' labels are statics, and any other labels are written below.
    if let Some((_, json)) = WRITTEN_BRANCHES.iter().find(|(known, _)| std::ptr::eq(*known, *labels)) {
        out.extend_from_slice(json);
        return Ok(());
    }
    out.push(b'{');
    for (i, (label, value)) in labels.iter().enumerate() {
        if i > 0 {
            out.push(b',');
        }
        string(out, label)?;
        out.push(b':');
        string(out, value)?;
    }
    out.push(b'}');
    Ok(())
}

fn residual(out: &mut Vec<u8>, r: &ResidualDto) {
    out.extend_from_slice(b"{\"position_m\":");
    number(out, r.position_m);
    out.extend_from_slice(b",\"rotation_rad\":");
    number(out, r.rotation_rad);
    out.push(b'}');
}

/// A solution's [`IkDetail`](super::ik::IkDetail), as its `Serialize` writes it.
fn detail(out: &mut Vec<u8>, s: &IkSolution, form: IkWireForm<'_>) -> serde_json::Result<()> {
    out.push(b'{');
    if let Some(labels) = s.branch {
        out.extend_from_slice(b"\"branch\":");
        branch(out, &BranchDto(labels))?;
        out.push(b',');
    }
    out.extend_from_slice(b"\"within_limits\":");
    boolean(out, s.within_limits);
    if !s.within_limits {
        let outside = form.outside_limits(&s.q);
        if !outside.is_empty() {
            out.extend_from_slice(b",\"outside_limits\":");
            strings(out, &outside)?;
        }
    }
    out.extend_from_slice(b",\"singular\":");
    string_or_null(out, s.singular)?;
    out.extend_from_slice(b",\"residual\":");
    residual(out, &s.residual.map_or(ResidualDto::ZERO, ResidualDto::from));
    out.push(b'}');
    Ok(())
}

/// Columns of a solution table whose numbers are remembered for [`solutions`].
const SEEN_COLUMNS: usize = 8;

/// The joint vectors of `rows`, in `form`'s unit. A closed form's branches share values,
/// and in branch order the solutions that share one are next to each other (q1 in fours,
/// the wrist's and the elbow's angles in pairs up to their sign): a magnitude equal to the
/// one in the row above is copied from where it was written instead of formatted again
/// (shortest round-trip digits depend on the value alone, and a negative number is its
/// magnitude's digits after a `-`).
fn solutions(out: &mut Vec<u8>, rows: &[IkSolution], form: IkWireForm<'_>) {
    // Per column, the magnitude in the row above: its bits (a NaN's, never a finite
    // magnitude's, before the first row), and its digits' place in `out`.
    let mut above = [(u64::MAX, 0usize, 0usize); SEEN_COLUMNS];
    let Ok(()) = array::<_, Infallible>(out, rows, |out, row| {
        out.push(b'[');
        let converted;
        let q = match form.unit {
            AngleUnit::Rad => &row.q,
            AngleUnit::Deg => {
                converted = form.q(&row.q);
                &converted
            }
        };
        for (j, &v) in q.iter().enumerate() {
            if j > 0 {
                out.push(b',');
            }
            if !v.is_finite() || j >= SEEN_COLUMNS {
                number(out, v);
                continue;
            }
            if v.is_sign_negative() {
                out.push(b'-');
            }
            let magnitude = v.abs();
            let bits = magnitude.to_bits();
            let (above_bits, start, end) = above[j];
            if bits == above_bits {
                out.extend_from_within(start..end);
            } else {
                let start = out.len();
                number(out, magnitude);
                above[j] = (bits, start, out.len());
            }
        }
        out.push(b']');
        Ok(())
    });
}

/// `,"details":[…]`: each solution's.
fn details_field(out: &mut Vec<u8>, rows: &[IkSolution], form: IkWireForm<'_>) -> serde_json::Result<()> {
    out.extend_from_slice(b",\"details\":");
    array(out, rows, |out, s| detail(out, s, form))
}

/// `,"missing":[…]`.
fn missing_field(out: &mut Vec<u8>, missing: &[MissingBranch], form: IkWireForm<'_>) -> serde_json::Result<()> {
    out.extend_from_slice(b",\"missing\":");
    array(out, missing, |out, m| {
        out.extend_from_slice(b"{\"branch\":");
        branch(out, &BranchDto(m.branch))?;
        out.extend_from_slice(b",\"reason\":");
        string(out, &form.missing_reason(m))?;
        out.push(b'}');
        Ok(())
    })
}

/// `,"least_squares":{…}`.
fn least_squares_field(out: &mut Vec<u8>, least: &LeastSquaresDto) {
    out.extend_from_slice(b",\"least_squares\":{\"q\":");
    numbers(out, &least.q);
    out.extend_from_slice(b",\"residual\":");
    residual(out, &least.residual);
    out.push(b'}');
}

/// `,"reason":"…"`.
fn reason_field(out: &mut Vec<u8>, reason: &str) -> serde_json::Result<()> {
    out.extend_from_slice(b",\"reason\":");
    string(out, reason)
}

/// `outcome` in `form` as [`IkResult`]'s `Serialize` writes it.
///
/// [`IkResult`]: super::ik::IkResult
pub fn ik_outcome(out: &mut Vec<u8>, outcome: &IkOutcome, form: IkWireForm<'_>) -> serde_json::Result<()> {
    out.extend_from_slice(b"{\"method\":");
    string(out, outcome.method)?;
    out.push(b',');
    if let Some(numeric) = &outcome.numeric {
        numeric_run_fields(out, numeric)?;
        out.push(b',');
    }
    answer_fields(out, outcome, form, false)?;
    out.push(b'}');
    Ok(())
}

/// `"solutions":…` and the fields after it, of `outcome` in `form`: `missing` when it is
/// empty too if `missing_always` (a single target's answer has it always, a batch item only
/// when some branch is missing). Inlined: a batch writes one per target.
#[inline(always)]
fn answer_fields(
    out: &mut Vec<u8>,
    outcome: &IkOutcome,
    form: IkWireForm<'_>,
    missing_always: bool,
) -> serde_json::Result<()> {
    let answer = &outcome.answer;
    out.extend_from_slice(b"\"solutions\":");
    solutions(out, &answer.solutions, form);
    if form.details {
        details_field(out, &answer.solutions, form)?;
    }
    if let Some(reason) = &answer.reason {
        reason_field(out, reason)?;
    }
    if missing_always || !answer.missing.is_empty() {
        missing_field(out, &answer.missing, form)?;
    }
    if let Some(least) = outcome
        .numeric
        .as_ref()
        .and_then(|n| form.least_squares(n.closest.as_ref()))
    {
        least_squares_field(out, &least);
    }
    Ok(())
}

/// `"attempts":…,"budget_exhausted":…`.
fn numeric_run_fields(out: &mut Vec<u8>, numeric: &NumericRun) -> serde_json::Result<()> {
    out.extend_from_slice(b"\"attempts\":");
    serde_json::to_writer(&mut *out, &numeric.attempts)?;
    out.extend_from_slice(b",\"budget_exhausted\":");
    boolean(out, numeric.budget_exhausted);
    Ok(())
}

/// A single target's answer: `response` with `outcome`, as `response`'s `Serialize` writes it
/// once [`IkResponse::set_single`] has given it `outcome`'s [`IkResult`]. (`response`'s own
/// fields for a single target, and `results`, are not read; a batch's answer is written in
/// parts.)
///
/// [`IkResult`]: super::ik::IkResult
pub fn ik_response(
    out: &mut Vec<u8>,
    r: &IkResponse,
    outcome: &IkOutcome,
    form: IkWireForm<'_>,
) -> serde_json::Result<()> {
    out.push(b'{');
    head_fields(out, r.head.as_deref(), (&r.robot, &r.base, &r.tip, &r.joints))?;
    out.extend_from_slice(b",\"method\":");
    string(out, r.method)?;
    out.extend_from_slice(b",\"family\":");
    string_or_null(out, r.family)?;
    if let Some(numeric) = &outcome.numeric {
        out.push(b',');
        numeric_run_fields(out, numeric)?;
    }
    angle_unit_field(out, r.angle_unit);
    out.push(b',');
    answer_fields(out, outcome, form, true)?;
    warnings_field(out, &r.warnings)?;
    out.push(b'}');
    Ok(())
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::super::batch::ItemError;
    use super::super::fk::{FkItem, LinkFrame};
    use super::super::ik::{IkBatchItem, IkItem, IkResult};
    use super::*;
    use crate::api::batch::BatchItem;
    use crate::kinematics::ik::three_parallel;
    use crate::kinematics::ik::{IkAnswer, JointVector, OutsideLimits};
    use crate::kinematics::prepared::ChainNames;

    /// Numbers of every class serde_json writes differently: non-finite (`null`), zeros of
    /// both signs, subnormal, huge, integral, ordinary.
    fn a_number() -> impl Strategy<Value = f64> {
        prop_oneof![
            -4.0f64..4.0,
            any::<f64>(),
            prop::sample::select(vec![
                f64::NAN,
                f64::INFINITY,
                f64::NEG_INFINITY,
                0.0,
                -0.0,
                5e-324,
                1e300,
                -1.0,
                3.0,
                1e16
            ]),
        ]
    }

    /// Strings that need no escape and strings that do (quotes, backslashes, control
    /// characters), and any Unicode.
    fn a_string() -> impl Strategy<Value = String> {
        prop_oneof![
            "[a-z_ ]{0,12}",
            any::<String>(),
            prop::sample::select(vec![
                "a\"b",
                "back\\slash",
                "tab\there",
                "\u{1}\u{1f}",
                "é ∑ 🤖",
                "</script>"
            ])
            .prop_map(String::from),
        ]
    }

    /// Branch labels, `'static` as the solvers' are: plain, and with characters to escape.
    const LABELS: [BranchLabels; 3] = [
        &[("shoulder", "front"), ("wrist", "positive"), ("elbow", "negative")],
        &[("shoulder", "back"), ("elbow", "up"), ("wrist", "no_flip")],
        &[("sh\"oulder", "fr\\ont"), ("\u{7}", "é")],
    ];

    #[test]
    fn every_family_branch_is_written_from_memory_as_serde_writes_it() {
        let mut count = 0;
        for table in FAMILY_BRANCH_LABELS {
            for labels in table.iter() {
                let dto = BranchDto(labels);
                let before = WRITTEN_BRANCHES
                    .iter()
                    .filter(|(known, _)| std::ptr::eq(*known, dto.0))
                    .count();
                assert_eq!(before, 1, "{labels:?} is not remembered once");
                assert_eq!(written(|out| branch(out, &dto)), serde_json::to_string(&dto).unwrap());
                count += 1;
            }
        }
        assert_eq!(WRITTEN_BRANCHES.len(), count);
        // Labels that are not a family's (a copy elsewhere in memory) take the general path.
        let copy: BranchLabels = Box::leak(Box::new(three_parallel::BRANCH_LABELS[2]));
        assert_eq!(
            written(|out| branch(out, &BranchDto(copy))),
            serde_json::to_string(&BranchDto(copy)).unwrap()
        );
    }

    /// Labels of the test's own, and every closed-form family's (written from memory).
    fn a_branch() -> impl Strategy<Value = BranchDto> {
        let family = FAMILY_BRANCH_LABELS
            .iter()
            .flat_map(|table| table.iter().map(|l| -> BranchLabels { l }));
        prop::sample::select(LABELS.iter().copied().chain(family).collect::<Vec<_>>()).prop_map(BranchDto)
    }

    fn a_residual() -> impl Strategy<Value = ResidualDto> {
        (a_number(), a_number()).prop_map(|(position_m, rotation_rad)| ResidualDto {
            position_m,
            rotation_rad,
        })
    }

    /// Joint vectors of any numbers, or of a few values and their negatives, as closed forms
    /// repeat them, in tables wider and longer than the writer remembers.
    fn a_solution_table() -> impl Strategy<Value = Vec<Vec<f64>>> {
        prop_oneof![
            prop::collection::vec(prop::collection::vec(a_number(), 0..8), 0..9),
            (
                prop::collection::vec(a_number(), 1..4),
                prop::collection::vec(prop::collection::vec((0..4usize, any::<bool>()), 0..11), 0..13),
            )
                .prop_map(|(pool, rows)| {
                    rows.into_iter()
                        .map(|row| {
                            row.into_iter()
                                .map(|(k, negate)| {
                                    let v = pool[k % pool.len()];
                                    if negate {
                                        -v
                                    } else {
                                        v
                                    }
                                })
                                .collect()
                        })
                        .collect()
                }),
        ]
    }

    /// A solution of any joint values, branch, flags and residual.
    fn a_solution(q: Vec<f64>) -> impl Strategy<Value = IkSolution> {
        (
            prop::option::of(a_branch()),
            any::<bool>(),
            prop::option::of(prop::sample::select(vec!["wrist", "shoulder", "elbow"])),
            prop::option::of(a_residual()),
        )
            .prop_map(move |(branch, within_limits, singular, residual)| IkSolution {
                q: JointVector::from_slice(&q),
                branch: branch.map(|b| b.0),
                within_limits,
                singular,
                residual: residual.map(|r| crate::kinematics::ik::Residual {
                    position_m: r.position_m,
                    rotation_rad: r.rotation_rad,
                }),
            })
    }

    fn a_missing_branch() -> impl Strategy<Value = MissingBranch> {
        (
            a_branch(),
            a_string(),
            prop::option::of((0..6usize, a_number(), a_number(), a_number())),
        )
            .prop_map(|(branch, reason, outside)| MissingBranch {
                branch: branch.0,
                reason,
                outside_limits: outside.map(|(index, value, lower, upper)| OutsideLimits {
                    index,
                    value,
                    lower,
                    upper,
                }),
            })
    }

    /// Outcomes of every shape, for [`FORM_ROBOT`]'s chain (six joints).
    fn an_ik_outcome() -> BoxedStrategy<IkOutcome> {
        (
            prop::sample::select(vec!["analytic", "numeric"]),
            a_solution_table().prop_flat_map(|rows| rows.into_iter().map(a_solution).collect::<Vec<_>>()),
            prop::option::of(a_string()),
            prop::collection::vec(a_missing_branch(), 0..4),
            prop::option::of((
                any::<usize>(),
                any::<bool>(),
                prop::option::of(prop::collection::vec(a_number(), 0..8).prop_flat_map(a_solution)),
            )),
        )
            .prop_map(|(method, solutions, reason, missing, numeric)| IkOutcome {
                method,
                answer: IkAnswer {
                    solutions: solutions.into_iter().collect(),
                    reason,
                    missing,
                },
                numeric: numeric.map(|(attempts, budget_exhausted, closest)| NumericRun {
                    attempts,
                    budget_exhausted,
                    closest,
                }),
            })
            .boxed()
    }

    /// A robot whose joints are revolute, continuous and prismatic, named with characters
    /// JSON escapes and one name longer than a reason quotes.
    static FORM_ROBOT: LazyLock<crate::kinematics::RobotKinematics> = LazyLock::new(|| {
        let joint = |i: usize, name: &str, kind: &str, limit: &str| {
            format!(
                r#"<joint name="{name}" type="{kind}"><parent link="l{i}"/><child link="l{}"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>{limit}</joint>"#,
                i + 1
            )
        };
        let limit =
            |lower: f64, upper: f64| format!(r#"<limit lower="{lower}" upper="{upper}" effort="1" velocity="1"/>"#);
        let long = format!("x{}", "é".repeat(45));
        let joints = [
            joint(0, "j&quot;1", "revolute", &limit(-1.0, 1.0)),
            joint(1, "tab&#9;\\", "continuous", ""),
            joint(2, "slide", "prismatic", &limit(0.0, 0.5)),
            joint(3, &long, "revolute", &limit(-3.0, 3.0)),
            joint(4, "&lt;script&gt;", "revolute", &limit(-2.0, 2.0)),
            joint(5, "j6", "revolute", &limit(-3.1, 3.1)),
        ];
        let links: String = (0..7).map(|i| format!(r#"<link name="l{i}"/>"#)).collect();
        let text = format!(r#"<robot name="form">{links}{}</robot>"#, joints.concat());
        crate::kinematics::RobotKinematics::new(
            crate::model::urdf::parse(text.as_bytes(), &crate::model::ScanLimits::default()).unwrap(),
        )
    });

    fn a_form() -> impl Strategy<Value = IkWireForm<'static>> {
        (a_unit(), any::<bool>()).prop_map(|(unit, details)| IkWireForm {
            robot: FORM_ROBOT.robot(),
            chain: FORM_ROBOT.default_chain().unwrap(),
            unit,
            details,
        })
    }

    /// Poses of any numbers, and poses as FK gives them: the position is the last column
    /// (or one of its numbers differs), the last row `[0, 0, 0, 1]` (or nearly).
    fn a_pose() -> BoxedStrategy<Pose> {
        (
            prop::array::uniform4(prop::array::uniform4(a_number())),
            prop::array::uniform3(a_number()),
            prop::array::uniform4(a_number()),
            prop::array::uniform3(a_number()),
            (any::<bool>(), 0..4usize),
            prop::sample::select(vec![
                None,
                Some([0.0, 0.0, 0.0, 1.0]),
                Some([0.0, -0.0, 0.0, 1.0]),
                Some([0.0, 0.0, 0.0, 1.0000000000000002]),
            ]),
        )
            .prop_map(
                |(mut pose, mut position, [w, x, y, z], rpy, (from_pose, keep), last_row)| {
                    if from_pose {
                        for (i, p) in position.iter_mut().enumerate() {
                            if i != keep {
                                *p = pose[i][3];
                            }
                        }
                    }
                    if let Some(row) = last_row {
                        pose[3] = row;
                    }
                    Pose {
                        pose,
                        position,
                        quaternion: Quaternion { w, x, y, z },
                        rpy,
                    }
                },
            )
            .boxed()
    }

    fn an_fk_pose() -> BoxedStrategy<FkPose> {
        (
            a_pose(),
            prop::option::of(prop::collection::vec(
                (a_string(), a_pose()).prop_map(|(link, pose)| LinkFrame { link, pose }),
                0..3,
            )),
        )
            .prop_map(|(pose, frames)| FkPose { pose, frames })
            .boxed()
    }

    fn item_error(index: usize, message: String) -> ItemError {
        ItemError {
            index,
            error: crate::api::error::ApiError::invalid("q", message).problem(),
        }
    }

    /// The fields an answer opens with: ids, link and joint names, any string.
    fn chain_names() -> impl Strategy<Value = (String, ChainNames)> {
        (
            a_string(),
            a_string(),
            a_string(),
            prop::collection::vec(a_string(), 0..7),
        )
            .prop_map(|(robot, base, tip, joints)| {
                let joints = joints.into_iter().map(Into::into).collect();
                (
                    robot,
                    ChainNames {
                        base: base.into(),
                        tip: tip.into(),
                        joints,
                    },
                )
            })
    }

    fn a_unit() -> impl Strategy<Value = AngleUnit> {
        prop::sample::select(vec![AngleUnit::Rad, AngleUnit::Deg])
    }

    /// An answer's fields before its single target's (a batch's `results` are written in
    /// parts, not by [`ik_response`]).
    fn an_ik_response() -> impl Strategy<Value = IkResponse> {
        (
            (
                chain_names(),
                prop::sample::select(vec!["analytic", "numeric"]),
                prop::option::of(prop::sample::select(vec![
                    "three_parallel_two_intersecting",
                    "spherical_wrist",
                ])),
                a_unit(),
            ),
            prop::collection::vec(a_string(), 0..3),
        )
            .prop_map(|(((robot, names), method, family, angle_unit), warnings)| IkResponse {
                warnings,
                ..IkResponse::named(robot, names, (method, family), angle_unit, None)
            })
    }

    fn an_fk_response() -> impl Strategy<Value = FkResponse> {
        (
            (chain_names(), a_unit()),
            (prop::option::of(an_fk_pose()), any::<u8>()),
            prop::option::of(prop::collection::vec(
                prop_oneof![
                    an_fk_pose().prop_map(FkItem::Pose),
                    (any::<usize>(), a_string()).prop_map(|(index, message)| FkItem::Error(item_error(index, message))),
                ],
                0..3,
            )),
            prop::collection::vec(a_string(), 0..3),
        )
            .prop_map(
                |(((robot, ChainNames { base, tip, joints }), angle_unit), (single, absent), poses, warnings)| {
                    let mut response = FkResponse {
                        robot,
                        base,
                        tip,
                        joints,
                        angle_unit,
                        pose: None,
                        position: None,
                        quaternion: None,
                        rpy: None,
                        frames: None,
                        poses,
                        warnings,
                        head: None,
                    };
                    if let Some(pose) = single {
                        response.set_single(pose);
                        // Each optional field alone absent too.
                        match absent % 5 {
                            0 => response.pose = None,
                            1 => response.position = None,
                            2 => response.quaternion = None,
                            3 => response.rpy = None,
                            _ => {}
                        }
                    }
                    response
                },
            )
    }

    fn head_of(robot: &str, base: &Arc<str>, tip: &Arc<str>, joints: &Arc<[Arc<str>]>) -> Option<Arc<ChainHead>> {
        let names = ChainNames {
            base: base.clone(),
            tip: tip.clone(),
            joints: joints.clone(),
        };
        Some(Arc::new(ChainHead::new(robot, &names).expect("names are written")))
    }

    fn needs_escape_bytewise(s: &[u8]) -> bool {
        s.iter().any(|&b| b < 0x20 || b == b'"' || b == b'\\')
    }

    /// Every byte value at every place of strings up to three words long, among plain
    /// letters or UTF-8's high bytes: the word-at-a-time test is the byte-by-byte one.
    #[test]
    fn a_string_needs_escaping_exactly_when_one_of_its_bytes_does() {
        for filler in [b'a', 0xC3, 0x7F, 0x20] {
            for len in 1..25 {
                for at in 0..len {
                    for b in 0..=255u8 {
                        let mut s = vec![filler; len];
                        s[at] = b;
                        assert_eq!(needs_escape(&s), needs_escape_bytewise(&s), "{s:?}");
                    }
                }
            }
        }
    }

    /// A chain's kept head is its robot's: asked for with another id, there is none (the
    /// answer's fields are then written as they are).
    #[test]
    fn a_chain_head_is_kept_for_its_robot_only() {
        // Names with characters JSON escapes: a quote, a tab, a backslash.
        let text = r#"<robot name="r"><link name="a&quot;&lt;script&gt;"/><link name="b&#9;\"/>
            <joint name="j&quot;1" type="revolute"><parent link="a&quot;&lt;script&gt;"/><child link="b&#9;\"/>
            <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>"#;
        let kinematics = crate::kinematics::RobotKinematics::new(
            crate::model::urdf::parse(text.as_bytes(), &crate::model::ScanLimits::default()).unwrap(),
        );
        let chain = kinematics.default_chain().unwrap();
        let head = chain_head("cobot", chain).unwrap();
        assert!(std::str::from_utf8(&head.json)
            .unwrap()
            .contains(r#""base":"a\"<script>""#));
        assert!(
            Arc::ptr_eq(&head, &chain_head("cobot", chain).unwrap()),
            "kept, not written again"
        );
        let mut fresh = Vec::new();
        let names = chain.names();
        chain_fields(&mut fresh, "cobot", &names.base, &names.tip, &names.joints).unwrap();
        assert_eq!(&*head.json, &fresh[..]);
        assert!(chain_head("another", chain).is_none());
    }

    fn written(write: impl FnOnce(&mut Vec<u8>) -> serde_json::Result<()>) -> String {
        let mut out = Vec::new();
        write(&mut out).unwrap();
        String::from_utf8(out).unwrap()
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2_000))]

        /// The writer is the derived `Serialize` of the outcome's [`IkResult`], byte for
        /// byte, on every combination of optional fields, numbers, strings, units and
        /// joints outside their limits; and so is a batch item.
        #[test]
        fn ik_outcomes_are_written_as_serde_writes_their_results(outcome in an_ik_outcome(), form in a_form()) {
            let result = IkResult::new(&outcome, form);
            let expected = serde_json::to_string(&result).unwrap();
            prop_assert_eq!(written(|out| ik_outcome(out, &outcome, form)), expected.clone());
            let item = IkBatchItem::Result(outcome, form);
            prop_assert_eq!(written(|out| item.write_json(out)), expected.clone());
            prop_assert_eq!(serde_json::to_string(&IkItem::Result(result)).unwrap(), expected);
        }

        #[test]
        fn any_bytes_need_escaping_as_serde_escapes_them(s in prop::collection::vec(any::<u8>(), 0..40)) {
            prop_assert_eq!(needs_escape(&s), needs_escape_bytewise(&s));
        }

        #[test]
        fn fk_poses_are_written_as_serde_writes_them(pose in an_fk_pose()) {
            prop_assert_eq!(written(|out| fk_pose(out, &pose)), serde_json::to_string(&pose).unwrap());
        }

        /// With the chain's names written now, and from a kept [`ChainHead`].
        #[test]
        fn ik_answers_are_written_as_serde_writes_them(
            mut response in an_ik_response(),
            kept in any::<bool>(),
            outcome in an_ik_outcome(),
            form in a_form(),
        ) {
            if kept {
                response.head = head_of(&response.robot, &response.base, &response.tip, &response.joints);
            }
            let mut answered = response.clone();
            answered.set_single(IkResult::new(&outcome, form));
            prop_assert_eq!(
                written(|out| ik_response(out, &response, &outcome, form)),
                serde_json::to_string(&answered).unwrap()
            );
        }

        #[test]
        fn fk_answers_are_written_as_serde_writes_them(mut response in an_fk_response(), kept in any::<bool>()) {
            if kept {
                response.head = head_of(&response.robot, &response.base, &response.tip, &response.joints);
            }
            prop_assert_eq!(written(|out| fk_response(out, &response)), serde_json::to_string(&response).unwrap());
        }
    }
}
