//! The geometric Jacobian of a chain's tip, and the measures read off it.
//!
//! `J(q)` maps joint velocities to the tip's spatial velocity `[v; ω]` (rows vx vy vz wx wy
//! wz), with `v` the velocity of the tip frame's origin. Column `i` belongs to `q[i]`; a
//! mimic joint adds its multiplier times its own axis column to its leader's.

use nalgebra::{DMatrix, IsometryMatrix3, Vector3};

use super::chain::{Chain, Motion, Source};
use super::fk::{rotate_z_cos_sin, steps_sin_cos, translate_z, without_negative_zeros, SIN_COS_AHEAD};

/// The frame a Jacobian's rows are expressed in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum JacobianFrame {
    /// The chain's base frame.
    #[default]
    Base,
    /// The tip frame (same reference point, the tip's origin; rows rotated by `R_base_tipᵀ`).
    Tip,
}

/// The tip pose at `q` and the base-frame Jacobian, in one sweep down the chain: `columns`
/// (one `[vx vy vz wx wy wz]` per entry of `q`, so dim [`Chain::dof`]) is overwritten, and
/// the pose is [`Chain::tip_pose`]'s, bit for bit. Allocates nothing: the numeric IK solver
/// calls it at every step.
///
/// A rotational step with axis `z` through `p` adds `[z × (p_tip − p); z]` to its column. As
/// `p_tip` is only known at the end, the sweep adds `[−z × p; z]` and the end adds
/// `ω × p_tip` to each column (`ω` its angular part), which sums to the same.
pub fn tip_pose_and_jacobian(chain: &Chain, q: &[f64], columns: &mut [[f64; 6]]) -> IsometryMatrix3<f64> {
    columns.fill([0.0; 6]);
    let mut t = IsometryMatrix3::identity();
    for chunk in chain.steps.chunks(SIN_COS_AHEAD) {
        // The sines and cosines first, as FK computes them (the same doubles).
        let (sin, cos) = steps_sin_cos(chunk, q);
        for (k, step) in chunk.iter().enumerate() {
            step.pre.post_multiply(&mut t);
            let (column, factor) = match step.source {
                Source::Independent(i) => (i, 1.0),
                Source::Mimic { index, multiplier, .. } => (index, multiplier),
            };
            let m = t.rotation.matrix();
            let z = Vector3::new(m[(0, 2)], m[(1, 2)], m[(2, 2)]);
            let column = &mut columns[column];
            match step.motion {
                Motion::Rotation => {
                    let moment = z.cross(&t.translation.vector);
                    for r in 0..3 {
                        column[r] -= factor * moment[r];
                        column[r + 3] += factor * z[r];
                    }
                    rotate_z_cos_sin(&mut t, cos[k], sin[k]);
                }
                Motion::Translation => {
                    for r in 0..3 {
                        column[r] += factor * z[r];
                    }
                    translate_z(&mut t, step.source.value(q));
                }
            }
        }
    }
    chain.tail.post_multiply(&mut t);
    without_negative_zeros(&mut t);
    let p = t.translation.vector;
    for c in columns.iter_mut() {
        c[0] += c[4] * p[2] - c[5] * p[1];
        c[1] += c[5] * p[0] - c[3] * p[2];
        c[2] += c[3] * p[1] - c[4] * p[0];
    }
    t
}

/// The tip pose and the 6×dof geometric Jacobian at `q` (checked by the caller with
/// [`Chain::check_q`]).
pub fn geometric_jacobian(chain: &Chain, q: &[f64], frame: JacobianFrame) -> (IsometryMatrix3<f64>, DMatrix<f64>) {
    let mut columns = vec![[0.0; 6]; chain.dof()];
    let tip = tip_pose_and_jacobian(chain, q, &mut columns);
    let mut j = DMatrix::from_fn(6, chain.dof(), |r, c| columns[c][r]);
    if frame == JacobianFrame::Tip {
        let rt = tip.rotation.inverse();
        for c in 0..chain.dof() {
            let linear = rt * Vector3::new(j[(0, c)], j[(1, c)], j[(2, c)]);
            let angular = rt * Vector3::new(j[(3, c)], j[(4, c)], j[(5, c)]);
            for r in 0..3 {
                j[(r, c)] = linear[r];
                j[(r + 3, c)] = angular[r];
            }
        }
    }
    (tip, j)
}

/// What the singular values of a Jacobian say about the configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct Manipulability {
    /// Singular values, largest first (min(6, dof) of them).
    pub singular_values: Vec<f64>,
    /// Yoshikawa's measure: the product of the singular values, `√det(J·Jᵀ)` for dof ≥ 6.
    pub measure: f64,
    /// `σ_max / σ_min`; `None` when `σ_min` is zero (a singular configuration).
    pub condition_number: Option<f64>,
}

/// The singular values of `j` and the measures built on them. Linear rows are in m/s per
/// unit joint velocity and angular rows in rad/s, so the values mix units, as is usual.
pub fn manipulability(j: &DMatrix<f64>) -> Manipulability {
    let mut singular_values: Vec<f64> = if j.ncols() == 0 {
        Vec::new()
    } else {
        j.clone().svd(false, false).singular_values.iter().copied().collect()
    };
    singular_values.sort_by(|a, b| b.total_cmp(a));
    let measure = if singular_values.is_empty() {
        0.0
    } else {
        singular_values.iter().product()
    };
    let condition_number = match (singular_values.first(), singular_values.last()) {
        (Some(&max), Some(&min)) if min > max * f64::EPSILON => Some(max / min),
        _ => None,
    };
    Manipulability {
        singular_values,
        measure,
        condition_number,
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::Rotation3;

    use super::*;
    use crate::kinematics::testing::load;

    #[test]
    fn the_sweeps_pose_is_fks_to_the_bit_at_any_q() {
        // Joint values drawn over several turns: FK's sines and cosines, not the standard
        // library's, which differ in the last place for some 6% of angles.
        let mut random = crate::kinematics::testing::XorShift(0x2545_f491_4f6c_dd1d);
        for (path, base, tip) in [
            ("tests/fixtures/ur5_robot.urdf", "base_link", "tool0"),
            ("tests/fixtures/panda.urdf", "panda_link0", "panda_rightfinger"),
        ] {
            let kin = load(path);
            let chain = kin.chain(Some(base), Some(tip)).unwrap();
            let mut columns = vec![[0.0; 6]; chain.dof()];
            for _ in 0..2_000 {
                let q: Vec<f64> = (0..chain.dof()).map(|_| (random.unit() - 0.5) * 12.0).collect();
                let sweep = tip_pose_and_jacobian(&chain, &q, &mut columns).to_homogeneous();
                let fk = chain.tip_pose(&q).to_homogeneous();
                let bits = |m: &nalgebra::Matrix4<f64>| m.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&sweep), bits(&fk), "{path} at {q:?}");
            }
        }
    }

    /// Central differences of FK: the linear part from positions, the angular part from
    /// the rotation between the two perturbed orientations.
    fn finite_differences(chain: &Chain, q: &[f64]) -> DMatrix<f64> {
        let h = 1e-6;
        let mut j = DMatrix::zeros(6, chain.dof());
        for c in 0..chain.dof() {
            let (mut plus, mut minus) = (q.to_vec(), q.to_vec());
            plus[c] += h;
            minus[c] -= h;
            let (a, b) = (chain.tip_pose(&plus), chain.tip_pose(&minus));
            let dp = (a.translation.vector - b.translation.vector) / (2.0 * h);
            // sin θ · axis from the skew part (exact to θ²/6, where an acos loses digits).
            let dr: Rotation3<f64> = a.rotation * b.rotation.inverse();
            let m = dr.matrix();
            let w = Vector3::new(m[(2, 1)] - m[(1, 2)], m[(0, 2)] - m[(2, 0)], m[(1, 0)] - m[(0, 1)]) / (4.0 * h);
            for r in 0..3 {
                j[(r, c)] = dp[r];
                j[(r + 3, c)] = w[r];
            }
        }
        j
    }

    #[test]
    fn matches_finite_differences_of_fk_on_real_chains() {
        type Case<'a> = (&'a str, Option<(&'a str, &'a str)>, Vec<f64>);
        let cases: [Case; 4] = [
            ("src/store/Cobot.urdf", None, vec![0.5, 1.0, -0.8, 0.2, -0.4, 0.6]),
            (
                "tests/fixtures/ur5_robot.urdf",
                Some(("base", "tool0")),
                vec![0.3, -0.9, 1.2, -0.6, 0.8, 0.4],
            ),
            (
                "tests/fixtures/irb120.urdf",
                Some(("base_link", "tool0")),
                vec![0.2, 0.4, -0.3, 0.9, -0.7, 0.5],
            ),
            // Panda's right finger: a prismatic joint that mimics the left one.
            (
                "tests/fixtures/panda.urdf",
                Some(("panda_link0", "panda_rightfinger")),
                vec![0.1, -0.2, 0.3, -1.5, 0.2, 1.8, 0.4, 0.02],
            ),
        ];
        for (path, ends, q) in cases {
            let kin = load(path);
            let chain = match ends {
                Some((base, tip)) => kin.chain(Some(base), Some(tip)).unwrap(),
                None => kin.default_chain().unwrap().clone(),
            };
            let (tip, j) = geometric_jacobian(&chain, &q, JacobianFrame::Base);
            assert_eq!(tip, chain.tip_pose(&q), "{path}: the sweep's pose is FK's, bit for bit");
            let fd = finite_differences(&chain, &q);
            let err = (&j - &fd).abs().max();
            assert!(
                err < 1e-8,
                "{path}: analytic vs finite differences differ by {err:e}\n{j}\n{fd}"
            );
            // In the tip frame the rows are the base rows rotated by R_base_tipᵀ.
            let (_, jt) = geometric_jacobian(&chain, &q, JacobianFrame::Tip);
            let r = tip.rotation.matrix();
            for c in 0..chain.dof() {
                let v = r * Vector3::new(jt[(0, c)], jt[(1, c)], jt[(2, c)]);
                let w = r * Vector3::new(jt[(3, c)], jt[(4, c)], jt[(5, c)]);
                for k in 0..3 {
                    assert!((v[k] - j[(k, c)]).abs() < 1e-14 && (w[k] - j[(k + 3, c)]).abs() < 1e-14);
                }
            }
        }
    }

    #[test]
    fn a_mimic_joint_adds_its_column_to_its_leader() {
        // j3 mimics j2 (×0.5, +0.1) on the same chain: two steps, one column.
        let urdf = r#"<robot name="mimic">
            <link name="base"/><link name="a"/><link name="b"/><link name="c"/><link name="tip"/>
            <joint name="j1" type="revolute"><parent link="base"/><child link="a"/>
                <origin xyz="0 0 0.3"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
            <joint name="j2" type="revolute"><parent link="a"/><child link="b"/>
                <origin xyz="0.1 0 0.2"/><axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
            <joint name="j3" type="revolute"><parent link="b"/><child link="c"/>
                <origin xyz="0.3 0 0"/><axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/>
                <mimic joint="j2" multiplier="0.5" offset="0.1"/></joint>
            <joint name="j4" type="prismatic"><parent link="c"/><child link="tip"/>
                <origin xyz="0.2 0 0" rpy="0.3 0 0"/><axis xyz="1 0 0"/><limit lower="0" upper="0.1" effort="1" velocity="1"/></joint>
        </robot>"#;
        let robot = crate::model::urdf::parse(urdf.as_bytes(), &crate::model::ScanLimits::default()).unwrap();
        let kin = crate::kinematics::RobotKinematics::new(robot);
        let chain = kin.chain(Some("base"), Some("tip")).unwrap();
        assert_eq!((chain.dof(), chain.steps.len()), (3, 4));
        let q = [0.4, -0.7, 0.05];
        let (tip, j) = geometric_jacobian(&chain, &q, JacobianFrame::Base);
        assert_eq!(tip, chain.tip_pose(&q));
        let err = (&j - finite_differences(&chain, &q)).abs().max();
        assert!(err < 1e-8, "analytic vs finite differences differ by {err:e}\n{j}");
    }

    #[test]
    fn manipulability_drops_to_zero_at_the_wrist_singularity() {
        let kin = load("src/store/Cobot.urdf");
        let chain = kin.default_chain().unwrap();
        let (_, j) = geometric_jacobian(chain, &[0.5, 1.0, -0.8, 0.2, -0.4, 0.6], JacobianFrame::Base);
        let m = manipulability(&j);
        assert_eq!(m.singular_values.len(), 6);
        assert!(m.singular_values.windows(2).all(|w| w[0] >= w[1]));
        let det = j.determinant().abs();
        assert!(
            (m.measure - det).abs() < 1e-12 * det.max(1.0),
            "{} vs |det J| {det}",
            m.measure
        );
        assert!(m.condition_number.unwrap() >= 1.0);
        // q5 = 0: axes 4 and 6 align, J loses rank.
        let (_, j) = geometric_jacobian(chain, &[0.5, 1.0, -0.8, 0.2, 0.0, 0.6], JacobianFrame::Base);
        let m = manipulability(&j);
        assert!(m.measure.abs() < 1e-12, "{}", m.measure);
        assert!(m.condition_number.is_none_or(|c| c > 1e10), "{:?}", m.condition_number);
    }
}
