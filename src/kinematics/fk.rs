//! Forward kinematics: the pose of the tip, and of every link, in the chain's base frame.

use nalgebra::{IsometryMatrix3, Matrix3, Rotation3, Translation3, Vector3};

use super::chain::{Chain, Motion, Step};
use crate::model::{JointKind, Robot};

/// Post-multiplies `t` by `Rz(angle)`: only the first two rotation columns change.
///
/// For one step at a time (dynamics) the standard library's `sin_cos` stays:
/// [`super::geometry::sin_cos`] inlined into those loops made RNEA and CRBA 7–26% slower
/// in alternated bench runs; it pays where many are computed together ([`apply_steps`], and
/// the Jacobian's sweep, which computes them in lanes first as FK does).
#[inline(always)]
pub(crate) fn rotate_z(t: &mut IsometryMatrix3<f64>, angle: f64) {
    let (s, c) = angle.sin_cos();
    rotate_z_cos_sin(t, c, s);
}

/// How many steps' sines and cosines [`Chain::tip_pose`] computes before their products.
pub(crate) const SIN_COS_AHEAD: usize = 8;

/// An f64's sign bit.
const SIGN_BIT: u64 = 1 << 63;

/// Post-multiplies `t` by `steps` (at most [`SIN_COS_AHEAD`]), the first one's fixed
/// transform left out when `t` already is it. Every rotation's sine and cosine come first:
/// they depend on nothing but `q`, so computed together they overlap one another instead of
/// each waiting on the product before it (README, Performance, gives the FK bench's figures).
#[inline(always)]
fn apply_steps(t: &mut IsometryMatrix3<f64>, steps: &[Step], q: &[f64], starts_at_first_pre: bool) {
    let (sin, cos) = steps_sin_cos(steps, q);
    for (i, ((step, &s), &c)) in steps.iter().zip(&sin).zip(&cos).enumerate() {
        if i > 0 || !starts_at_first_pre {
            step.pre.post_multiply(t);
        }
        match step.motion {
            Motion::Rotation => rotate_z_cos_sin(t, c, s),
            Motion::Translation => translate_z(t, step.source.value(q)),
        }
    }
}

/// The sines and cosines of `steps`' rotations at `q` (at most [`SIN_COS_AHEAD`] steps; a
/// translation's entry is of no meaning), computed together in lanes: FK's and the Jacobian
/// sweep's, so that both poses are the same doubles.
#[inline(always)]
pub(crate) fn steps_sin_cos(steps: &[Step], q: &[f64]) -> ([f64; SIN_COS_AHEAD], [f64; SIN_COS_AHEAD]) {
    let mut angles = [0.0; SIN_COS_AHEAD];
    for (angle, step) in angles.iter_mut().zip(steps) {
        if step.motion == Motion::Rotation {
            *angle = step.source.value(q);
        }
    }
    super::geometry::sin_cos_first(&angles, steps.len())
}

/// [`rotate_z`] from the angle's cosine and sine.
#[inline(always)]
pub(crate) fn rotate_z_cos_sin(t: &mut IsometryMatrix3<f64>, c: f64, s: f64) {
    let m = t.rotation.matrix_mut_unchecked();
    for row in 0..3 {
        let x = m[(row, 0)];
        let y = m[(row, 1)];
        m[(row, 0)] = c * x + s * y;
        m[(row, 1)] = c * y - s * x;
    }
}

/// Post-multiplies `t` by `Tz(distance)`.
#[inline(always)]
pub(crate) fn translate_z(t: &mut IsometryMatrix3<f64>, distance: f64) {
    let z = t.rotation.matrix().column(2).into_owned();
    t.translation.vector += z * distance;
}

impl Chain {
    /// `T_base_tip(q)`: pose of the tip link frame in the base link frame.
    ///
    /// `q`: joint values (rad or m), dim [`Chain::dof`], base to tip; the caller has checked
    /// it with [`Chain::check_q`] (a short `q` panics).
    pub fn tip_pose(&self, q: &[f64]) -> IsometryMatrix3<f64> {
        let mut chunks = self.steps.chunks(SIN_COS_AHEAD);
        let Some(first) = chunks.next() else {
            // A chain of fixed joints (or none: base = tip).
            let mut t = *self.tail;
            without_negative_zeros(&mut t);
            return t;
        };
        // The first step starts from its own fixed transform rather than the identity times it.
        let mut t = *first[0].pre;
        apply_steps(&mut t, first, q, true);
        for chunk in chunks {
            apply_steps(&mut t, chunk, q, false);
        }
        self.tail.post_multiply(&mut t);
        without_negative_zeros(&mut t);
        t
    }
}

/// What [`Chain::tip_pose_sharing`] keeps of the configuration it posed last: each step's
/// value, and the sine and cosine of it. For one chain of at most [`SIN_COS_AHEAD`] steps;
/// start each series of configurations with a new one.
#[derive(Debug, Clone)]
pub(crate) struct SharedSteps {
    /// Steps recorded (0 before the first configuration).
    len: usize,
    values: [f64; SIN_COS_AHEAD],
    sin_cos: [(f64, f64); SIN_COS_AHEAD],
}

impl SharedSteps {
    pub(crate) fn new() -> Self {
        SharedSteps {
            len: 0,
            values: [0.0; SIN_COS_AHEAD],
            sin_cos: [(0.0, 1.0); SIN_COS_AHEAD],
        }
    }
}

impl Chain {
    /// [`Chain::tip_pose`], the same doubles, with the sines and cosines this `q` shares
    /// with the one `shared` saw last computed once: a step whose value is the same double
    /// reuses them, and one whose value is that double negated reuses them with the sine's sign
    /// turned (within [`SIN_COS_ODD`]). Closed-form IK checks its solutions in branch order,
    /// where neighbours share joints: a UR-type arm's eight share q1 by fours, q6 by pairs, q5
    /// by fours up to its sign and q3 by pairs up to its sign, 20 of their 48 sines and
    /// cosines. (Reusing the products before the first step that differs too cost more in
    /// stores than the few it saved.) `shared` must have seen this chain only; chains of more
    /// steps than it holds take [`Chain::tip_pose`].
    ///
    /// [`SIN_COS_ODD`]: super::geometry::SIN_COS_ODD
    pub(crate) fn tip_pose_sharing(&self, q: &[f64], shared: &mut SharedSteps) -> IsometryMatrix3<f64> {
        let steps = &self.steps[..];
        if steps.is_empty() || steps.len() > SIN_COS_AHEAD {
            return self.tip_pose(q);
        }
        let seen = shared.len == steps.len();
        for (k, step) in steps.iter().enumerate() {
            let value = step.source.value(q);
            if step.motion == Motion::Rotation {
                let flipped = value.to_bits() ^ shared.values[k].to_bits();
                if !seen || flipped & !SIGN_BIT != 0 {
                    shared.sin_cos[k] = super::geometry::sin_cos(value);
                } else if flipped == SIGN_BIT {
                    // The value before, negated (IK's wrist and elbow pairs).
                    shared.sin_cos[k] = if super::geometry::SIN_COS_ODD.contains(&value) {
                        (-shared.sin_cos[k].0, shared.sin_cos[k].1)
                    } else {
                        super::geometry::sin_cos(value)
                    };
                }
            }
            shared.values[k] = value;
        }
        shared.len = steps.len();
        // As `apply_steps`, from the sines and cosines kept. (One loop for both, taking the
        // sines and cosines as a slice, made the IK bench's checks slower,
        // by up to 11% in alternated runs.)
        let mut t = *steps[0].pre;
        for (k, (step, &(s, c))) in steps.iter().zip(&shared.sin_cos).enumerate() {
            if k > 0 {
                step.pre.post_multiply(&mut t);
            }
            match step.motion {
                Motion::Rotation => rotate_z_cos_sin(&mut t, c, s),
                Motion::Translation => translate_z(&mut t, shared.values[k]),
            }
        }
        self.tail.post_multiply(&mut t);
        without_negative_zeros(&mut t);
        t
    }
}

/// Turns every −0 entry of `t` into 0 (adding 0 changes no other double). The full product
/// of two transforms adds its zero terms, and so seldom leaves a −0; [`FixedTransform`]'s
/// skips them, and FK answers would otherwise show `-0.0` where they showed `0.0`.
///
/// [`FixedTransform`]: super::chain::FixedTransform
#[inline(always)]
pub(crate) fn without_negative_zeros(t: &mut IsometryMatrix3<f64>) {
    // Whole-matrix sums: an iterator over the entries compiled to a loop of 12 rounds.
    *t.rotation.matrix_mut_unchecked() += Matrix3::zeros();
    t.translation.vector += Vector3::zeros();
}

/// The value of every joint of the robot when the chain is at `q`: chain joints from `q`,
/// mimic joints from their leaders, every other joint at zero (or the limit nearest zero).
pub fn joint_values(robot: &Robot, chain: &Chain, q: &[f64]) -> Vec<f64> {
    let mut values: Vec<f64> = robot
        .joints
        .iter()
        .map(|j| match j.limits.and_then(|l| l.position) {
            Some((lower, upper)) => 0.0f64.clamp(lower, upper),
            None => 0.0,
        })
        .collect();
    for (&j, &v) in chain.joints.iter().zip(q) {
        values[j] = v;
    }
    for j in 0..robot.joints.len() {
        if robot.joints[j].mimic.is_some() {
            let (leader, multiplier, offset) = robot.mimic_source(j);
            values[j] = multiplier * values[leader] + offset;
        }
    }
    values
}

/// Pose of every link (indexed by `LinkId`) in the chain's base frame at `q`, each from the
/// URDF's joints one product at a time (`origin · motion`): the reference the chain's
/// folded products are tested against.
pub fn link_poses(robot: &Robot, chain: &Chain, q: &[f64]) -> Vec<IsometryMatrix3<f64>> {
    link_poses_at(robot, chain, &joint_values(robot, chain, q))
}

/// [`link_poses`] from every joint's value ([`joint_values`]).
fn link_poses_at(robot: &Robot, chain: &Chain, values: &[f64]) -> Vec<IsometryMatrix3<f64>> {
    let mut root_poses = vec![IsometryMatrix3::identity(); robot.links.len()];
    for &j in robot.joints_top_down() {
        let joint = &robot.joints[j];
        root_poses[joint.child] = root_poses[joint.parent] * joint.origin.transform * joint_motion(joint, values[j]);
    }
    let base_inv = root_poses[chain.base].inverse();
    root_poses.iter().map(|p| base_inv * p).collect()
}

/// Every link's pose in the chain's base frame at `q`, as `/fk` answers its frames: those of
/// [`link_poses`], but the base's is the identity, the tip's is [`Chain::tip_pose`]'s (the
/// answer's `pose`, the same doubles) and the links below the tip are posed from it.
pub fn link_frames(robot: &Robot, chain: &Chain, q: &[f64]) -> Vec<IsometryMatrix3<f64>> {
    let values = joint_values(robot, chain, q);
    let mut poses = link_poses_at(robot, chain, &values);
    // The base's own frame is the identity exactly (`base⁻¹ · base` is within rounding of it).
    poses[chain.base] = IsometryMatrix3::identity();
    poses[chain.tip] = chain.tip_pose(q);
    let mut below_tip = vec![false; robot.links.len()];
    below_tip[chain.tip] = true;
    for &j in robot.joints_top_down() {
        let joint = &robot.joints[j];
        if below_tip[joint.parent] {
            below_tip[joint.child] = true;
            poses[joint.child] = poses[joint.parent] * joint.origin.transform * joint_motion(joint, values[j]);
        }
    }
    poses
}

/// The joint's motion at `value`: a turn about its axis, a move along it, or none.
fn joint_motion(joint: &crate::model::Joint, value: f64) -> IsometryMatrix3<f64> {
    match joint.kind {
        JointKind::Revolute | JointKind::Continuous => {
            IsometryMatrix3::from_parts(Translation3::identity(), Rotation3::from_axis_angle(&joint.axis, value))
        }
        JointKind::Prismatic => IsometryMatrix3::from_parts(
            Translation3::from(joint.axis.into_inner() * value),
            Rotation3::identity(),
        ),
        JointKind::Fixed | JointKind::Floating | JointKind::Planar | JointKind::Spherical => {
            IsometryMatrix3::identity()
        }
    }
}

#[cfg(test)]
mod tests {
    use std::f64::consts::FRAC_PI_2;

    use nalgebra::{Matrix4, Vector3};

    use super::*;
    use crate::kinematics::RobotKinematics;
    use crate::model::{urdf, ScanLimits};

    const COBOT: &str = include_str!("../store/Cobot.urdf");
    const COURSE_Q: [f64; 6] = [0.5, 1.0, -0.8, 0.2, -0.4, 0.6];

    fn load(text: &str) -> RobotKinematics {
        RobotKinematics::new(urdf::parse(text.as_bytes(), &ScanLimits::default()).unwrap())
    }

    fn assert_matrix_near(got: &IsometryMatrix3<f64>, want: &Matrix4<f64>, tol: f64) {
        let got = got.to_homogeneous();
        let err = (got - want).abs().max();
        assert!(err <= tol, "error {err:e} > {tol:e}\ngot {got}\nwant {want}");
    }

    /// Unitree A1's leg turns about Y at the hip: a pose the shortcut products give −0 in
    /// (row 1, column 0), which answers would show as `-0.0`.
    #[test]
    fn poses_have_no_negative_zero() {
        let kin =
            crate::kinematics::testing::load("tests/fixtures/example-robot-data/robots/a1_description/urdf/a1.urdf");
        let chain = kin.chain(Some("base"), Some("FR_foot")).unwrap();
        for q in [[0.0, 0.0, -1.9951781559157886], [0.0; 3], [0.3, -0.0, 1.2]] {
            let pose = chain.tip_pose(&q);
            let mut columns = vec![[0.0; 6]; 3];
            let sweep = crate::kinematics::jacobian::tip_pose_and_jacobian(&chain, &q, &mut columns);
            for (name, pose) in [("FK", pose), ("the Jacobian's sweep", sweep)] {
                let entries = pose.to_homogeneous();
                assert!(
                    entries.iter().all(|v| v.to_bits() != (-0.0f64).to_bits()),
                    "{name} at {q:?} has a −0: {entries}"
                );
            }
        }
    }

    #[test]
    fn course_robot_matches_the_course_table_and_the_exact_product() {
        let kin = load(COBOT);
        let chain = kin.default_chain().unwrap();
        let names: Vec<&str> = chain
            .joints
            .iter()
            .map(|&j| kin.robot().joints[j].name.as_str())
            .collect();
        assert_eq!(
            names,
            ["joint_0", "joint_1", "joint_2", "joint_3", "joint_4", "joint_5"]
        );
        let pose = chain.tip_pose(&COURSE_Q);
        #[rustfmt::skip]
        let course = Matrix4::new(
            0.2674, -0.5970, 0.7563, 1.0555,
            0.5123, -0.5767, -0.6363, 0.3742,
            0.8161, 0.5577, 0.1516, 0.7578,
            0.0, 0.0, 0.0, 1.0,
        );
        assert_matrix_near(&pose, &course, 1e-4);
        // Π Trans(origin_i)·Rx(roll_i)·Rz(q_i) evaluated independently (plain float products).
        #[rustfmt::skip]
        let exact = Matrix4::new(
            0.2674099639954899, -0.5970150330873609, 0.756349761303346, 1.055526270073332,
            0.5123210166073315, -0.5767051600082507, -0.6363476521228693, 0.3741808984272504,
            0.8160999247018474, 0.5576595813644337, 0.15164664260735697, 0.7578362647425538,
            0.0, 0.0, 0.0, 1.0,
        );
        assert_matrix_near(&pose, &exact, 1e-12);
    }

    fn robot_with(joints: &str, links: &[&str]) -> RobotKinematics {
        let links: String = links.iter().map(|l| format!(r#"<link name="{l}"/>"#)).collect();
        load(&format!(r#"<robot name="t">{links}{joints}</robot>"#))
    }

    #[test]
    fn prismatic_joint_translates_along_its_axis() {
        let kin = robot_with(
            r#"<joint name="slide" type="prismatic"><parent link="a"/><child link="b"/>
               <origin xyz="1 0 0"/><axis xyz="0 1 0"/><limit lower="0" upper="1" effort="1" velocity="1"/></joint>"#,
            &["a", "b"],
        );
        let pose = kin.default_chain().unwrap().tip_pose(&[0.3]);
        assert!((pose.translation.vector - Vector3::new(1.0, 0.3, 0.0)).norm() < 1e-15);
        assert!((pose.rotation.matrix() - nalgebra::Matrix3::identity()).norm() < 1e-15);
    }

    #[test]
    fn revolute_about_x_rotates_the_child_frame() {
        let kin = robot_with(
            r#"<joint name="roll" type="revolute"><parent link="a"/><child link="b"/>
               <origin xyz="0 0 1"/><axis xyz="1 0 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
               <joint name="tool" type="fixed"><parent link="b"/><child link="c"/><origin xyz="0 1 0"/></joint>"#,
            &["a", "b", "c"],
        );
        let pose = kin.default_chain().unwrap().tip_pose(&[FRAC_PI_2]);
        assert!((pose.translation.vector - Vector3::new(0.0, 0.0, 2.0)).norm() < 1e-15);
        // y of the tip now points along base z.
        assert!((pose.rotation * Vector3::y() - Vector3::z()).norm() < 1e-15);
    }

    #[test]
    fn a_chain_of_fixed_joints_and_one_of_a_single_joint_match_the_link_poses() {
        let kin = robot_with(
            r#"<joint name="mount" type="fixed"><parent link="a"/><child link="b"/>
               <origin xyz="1 2 3" rpy="0.3 -0.2 0.1"/></joint>
               <joint name="spin" type="revolute"><parent link="b"/><child link="c"/><origin xyz="0 0.5 0" rpy="0.1 0.2 0.3"/>
               <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
               <joint name="tool" type="fixed"><parent link="c"/><child link="d"/><origin xyz="1 0 0" rpy="0 0 1"/></joint>"#,
            &["a", "b", "c", "d"],
        );
        let robot = kin.robot();
        let id = |name| robot.link_id(name).unwrap();
        // No joint moves between a and b: the pose is the fixed transform alone.
        let fixed = Chain::between(robot, id("a"), id("b")).unwrap();
        assert_eq!(fixed.dof(), 0);
        let want = link_poses(robot, &fixed, &[])[id("b")].to_homogeneous();
        assert_matrix_near(&fixed.tip_pose(&[]), &want, 1e-15);
        // One joint, first and last step at once.
        let single = Chain::between(robot, id("b"), id("d")).unwrap();
        let want = link_poses(robot, &single, &[0.7])[id("d")].to_homogeneous();
        assert_matrix_near(&single.tip_pose(&[0.7]), &want, 1e-15);
    }

    #[test]
    fn origin_with_pitch_and_yaw_composes_as_rz_ry_rx() {
        let kin = robot_with(
            r#"<joint name="mount" type="fixed"><parent link="a"/><child link="b"/>
               <origin xyz="1 2 3" rpy="0 1.5707963267948966 1.5707963267948966"/></joint>
               <joint name="spin" type="continuous"><parent link="b"/><child link="c"/><axis xyz="0 0 1"/></joint>
               <joint name="tool" type="fixed"><parent link="c"/><child link="d"/><origin xyz="1 0 0"/></joint>"#,
            &["a", "b", "c", "d"],
        );
        let chain = kin.default_chain().unwrap();
        #[rustfmt::skip]
        let want = Matrix4::new(
            0.0, -1.0, 0.0, 1.0,
            0.0, 0.0, 1.0, 2.0,
            -1.0, 0.0, 0.0, 2.0,
            0.0, 0.0, 0.0, 1.0,
        );
        assert_matrix_near(&chain.tip_pose(&[0.0]), &want, 1e-15);
        // Spinning about the mount's z (base y) by π/2 moves the tool from base -z to base -x.
        let pose = chain.tip_pose(&[FRAC_PI_2]);
        assert!((pose.translation.vector - Vector3::new(0.0, 2.0, 3.0)).norm() < 1e-15);
    }

    #[test]
    fn mimic_joint_follows_its_leader_and_is_not_in_q() {
        let kin = robot_with(
            r#"<joint name="j1" type="continuous"><parent link="a"/><child link="b"/></joint>
               <joint name="j2" type="continuous"><parent link="b"/><child link="c"/><origin xyz="1 0 0"/>
                 <mimic joint="j1" multiplier="2" offset="0.1"/></joint>
               <joint name="tool" type="fixed"><parent link="c"/><child link="d"/><origin xyz="1 0 0"/></joint>"#
                .replace("continuous\"><parent", "continuous\"><axis xyz=\"0 0 1\"/><parent")
                .as_str(),
            &["a", "b", "c", "d"],
        );
        let chain = kin.default_chain().unwrap();
        assert_eq!(chain.dof(), 1);
        let q = 0.2f64;
        let pose = chain.tip_pose(&[q]);
        let total = q + (2.0 * q + 0.1);
        let want = Vector3::new(q.cos() + total.cos(), q.sin() + total.sin(), 0.0);
        assert!((pose.translation.vector - want).norm() < 1e-15);
        assert!((pose.rotation.angle() - total).abs() < 1e-15);
    }

    #[test]
    fn continuous_joint_accepts_any_angle() {
        let kin = robot_with(
            r#"<joint name="spin" type="continuous"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/></joint>
               <joint name="tool" type="fixed"><parent link="b"/><child link="c"/><origin xyz="1 0 0"/></joint>"#,
            &["a", "b", "c"],
        );
        let pose = kin.default_chain().unwrap().tip_pose(&[7.0]);
        assert!((pose.translation.vector - Vector3::new(7f64.cos(), 7f64.sin(), 0.0)).norm() < 1e-15);
    }

    #[test]
    fn chains_longer_than_the_sines_computed_ahead_match_the_link_poses() {
        // 19 moving joints (revolute about tilted axes, prismatic, continuous) with a fixed one
        // among them: chains of every length from 1 to 19 cross the chunks of SIN_COS_AHEAD.
        let mut joints = String::new();
        let mut links = vec!["l0".to_string()];
        for i in 0..20 {
            let (kind, axis) = match i % 4 {
                0 => ("revolute", "0.3 -0.5 0.81"),
                1 => ("prismatic", "1 0 0"),
                2 if i == 10 => ("fixed", "0 0 1"),
                2 => ("continuous", "0 1 0"),
                _ => ("revolute", "0 0 -1"),
            };
            let f = f64::from(i);
            joints.push_str(&format!(
                r#"<joint name="j{i}" type="{kind}"><parent link="l{i}"/><child link="l{}"/>
                   <origin xyz="{} 0.1 {}" rpy="{} {} 0.2"/><axis xyz="{axis}"/>
                   <limit lower="-4" upper="4" effort="1" velocity="1"/></joint>"#,
                i + 1,
                0.05 * f,
                0.2 - 0.01 * f,
                0.1 * f,
                -0.07 * f
            ));
            links.push(format!("l{}", i + 1));
        }
        let names: Vec<&str> = links.iter().map(String::as_str).collect();
        let kin = robot_with(&joints, &names);
        let robot = kin.robot();
        for end in &links[1..] {
            let chain = Chain::between(robot, robot.link_id("l0").unwrap(), robot.link_id(end).unwrap()).unwrap();
            let q: Vec<f64> = (0..chain.dof()).map(|k| 2.9 * (0.7 * k as f64 + 0.3).sin()).collect();
            let want = link_poses(robot, &chain, &q)[chain.tip].to_homogeneous();
            assert_matrix_near(&chain.tip_pose(&q), &want, 1e-13);
        }
        assert_eq!(
            Chain::between(robot, robot.link_id("l0").unwrap(), robot.link_id("l20").unwrap())
                .unwrap()
                .dof(),
            19
        );
    }

    #[test]
    fn link_poses_agree_with_the_chain() {
        let ur5 =
            std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/ur5_robot.urdf")).unwrap();
        for text in [COBOT, ur5.as_str()] {
            let kin = load(text);
            let chain = kin.default_chain().unwrap().clone();
            let q = [0.3, -1.2, 0.7, 2.0, -0.4, 1.1];
            let poses = link_poses(kin.robot(), &chain, &q);
            let want = chain.tip_pose(&q).to_homogeneous();
            assert!((poses[chain.tip].to_homogeneous() - want).abs().max() < 1e-14);
        }
    }

    /// `/fk`'s frames give the tip the answer's pose to the bit, and every link, those below
    /// the tip included, the pose of the joint-by-joint products within rounding.
    #[test]
    fn link_frames_give_the_tip_its_pose_to_the_bit() {
        let mut random = crate::kinematics::testing::XorShift(0x6a09_e667_f3bc_c908);
        let mut children = 0;
        for (path, base, tip) in [
            ("tests/fixtures/ur5_robot.urdf", "base_link", "wrist_3_link"),
            ("tests/fixtures/panda.urdf", "panda_link0", "panda_link8"),
            // A base in the middle of the arm, whose inverse's product with itself is not
            // the identity to the bit.
            ("tests/fixtures/panda.urdf", "panda_link4", "panda_link8"),
            ("tests/fixtures/irb120_reframed.urdf", "", ""),
        ] {
            let kin = crate::kinematics::testing::load(path);
            let robot = kin.robot();
            let chain = if base.is_empty() {
                kin.default_chain().unwrap().clone()
            } else {
                kin.chain(Some(base), Some(tip)).unwrap()
            };
            let mut differed = 0;
            for _ in 0..500 {
                let q: Vec<f64> = (0..chain.dof()).map(|_| 6.0 * random.unit() - 3.0).collect();
                let frames = link_frames(robot, &chain, &q);
                let reference = link_poses(robot, &chain, &q);
                let bits = |t: &IsometryMatrix3<f64>| t.to_homogeneous().map(f64::to_bits);
                assert_eq!(bits(&frames[chain.tip]), bits(&chain.tip_pose(&q)), "{path} at {q:?}");
                assert_eq!(bits(&frames[chain.base]), bits(&IsometryMatrix3::identity()), "{path}");
                differed += usize::from(bits(&reference[chain.tip]) != bits(&chain.tip_pose(&q)));
                for (frame, want) in frames.iter().zip(&reference) {
                    assert!((frame.to_homogeneous() - want.to_homogeneous()).abs().max() < 1e-14);
                }
                // A link fixed to the tip is posed from the tip's frame.
                for joint in robot.joints.iter().filter(|j| j.parent == chain.tip) {
                    let want = frames[chain.tip] * joint.origin.transform * IsometryMatrix3::identity();
                    assert_eq!(bits(&frames[joint.child]), bits(&want), "{path}: {}", joint.name);
                    children += 1;
                }
            }
            // The two formulas do differ in the last place (so the tip's pose is not theirs by luck).
            assert!(differed > 0, "{path}");
        }
        assert!(children >= 1000, "{children}");
        // A chain of no joint at all (base = tip) answers the identity, without −0 entries.
        let kin = crate::kinematics::testing::load("tests/fixtures/panda.urdf");
        let chain = kin.chain(Some("panda_link3"), Some("panda_link3")).unwrap();
        let pose = chain.tip_pose(&[]).to_homogeneous();
        assert!(pose.iter().all(|v| !(*v == 0.0 && v.is_sign_negative())), "{pose}");
        assert_eq!(pose, nalgebra::Matrix4::identity());
    }

    #[test]
    fn base_may_hang_off_by_fixed_joints_but_not_by_moving_ones() {
        let ur5 =
            std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/ur5_robot.urdf")).unwrap();
        let kin = load(&ur5);
        let from_base = kin.chain(Some("base"), Some("tool0")).unwrap();
        let from_base_link = kin.chain(Some("base_link"), Some("tool0")).unwrap();
        let q = [0.1, -0.5, 0.9, -1.0, 0.4, 0.2];
        // `base` is `base_link` turned by π about z.
        let turn = IsometryMatrix3::from_parts(
            Translation3::identity(),
            Rotation3::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI),
        );
        let want = turn.inverse() * from_base_link.tip_pose(&q);
        assert!(
            (from_base.tip_pose(&q).to_homogeneous() - want.to_homogeneous())
                .abs()
                .max()
                < 1e-12
        );
        assert!(matches!(
            kin.chain(Some("tool0"), Some("base_link")),
            Err(crate::kinematics::KinematicsError::BaseNotAbove { .. })
        ));
        assert!(matches!(
            kin.chain(Some("nope"), None),
            Err(crate::kinematics::KinematicsError::UnknownLink { .. })
        ));
    }

    /// Sharing the sines and cosines of the configuration before gives the doubles [`Chain::tip_pose`]
    /// gives, whatever neighbours share: runs of configurations that copy some of the one
    /// before's values (a prefix, or joints here and there, as IK's branches do), on arms
    /// with rotations only, with a prismatic mimic of a mimic, with 7 joints; 0 and −0 differ.
    #[test]
    fn sharing_steps_gives_the_doubles_of_a_whole_product() {
        let chains = [
            (load(COBOT), None, None),
            (
                crate::kinematics::testing::load("tests/fixtures/ur5_robot.urdf"),
                Some("base"),
                Some("tool0"),
            ),
            (
                crate::kinematics::testing::load("tests/fixtures/panda.urdf"),
                None,
                None,
            ),
            (
                crate::kinematics::testing::load("tests/fixtures/dynamics/mimic_arm.urdf"),
                None,
                None,
            ),
        ];
        let mut random = crate::kinematics::testing::XorShift(0x9e37_79b9_7f4a_7c15);
        let mut shared_prefixes = 0;
        for (kin, base, tip) in &chains {
            let chain = kin.chain(*base, *tip).unwrap();
            assert!((1..=SIN_COS_AHEAD).contains(&chain.steps.len()));
            for _ in 0..300 {
                let mut shared = SharedSteps::new();
                let mut q: Vec<f64> = (0..chain.dof()).map(|_| 6.0 * random.unit() - 3.0).collect();
                for _ in 0..8 {
                    let prefix = (random.unit() * (chain.dof() + 1) as f64) as usize;
                    for (i, v) in q.iter_mut().enumerate() {
                        let draw = random.unit();
                        if i >= prefix && draw < 0.5 {
                            *v = match (draw * 16.0) as u32 {
                                0 => -*v,
                                1 => 0.0,
                                2 => -0.0,
                                _ => 6.0 * random.unit() - 3.0,
                            };
                        }
                    }
                    shared_prefixes += usize::from(prefix > 0);
                    let want = chain.tip_pose(&q).to_homogeneous();
                    let got = chain.tip_pose_sharing(&q, &mut shared).to_homogeneous();
                    let bits = |m: &Matrix4<f64>| m.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                    assert_eq!(bits(&got), bits(&want), "at {q:?}:\ngot {got}want {want}");
                }
            }
        }
        assert!(shared_prefixes > 4000, "{shared_prefixes}");
    }
}
