//! Closed-form inverse kinematics of 6R arms with a spherical wrist: axes 4, 5 and 6 meet in
//! one point, the wrist centre `c`. The classic industrial arm (ABB, KUKA, Fanuc, Stäubli,
//! the PUMA 560).
//!
//! In product-of-exponentials form from the zero configuration (unit axes `h_i` through
//! points `p_i`, tip zero pose `M`), the wrist turns about `c`, so the wrist centre depends on
//! q1..q3 alone. Following Elias & Wen (IK-Geo), with `w = c_target − p_1`,
//! `u(q1) = R_1ᵀ·w − p_12` and `x(q3) = p_23 + R_3·p_3c`, the position equation is
//! `u(q1) = R_2·x(q3)`; it holds for some q2 exactly when `h_2ᵀ·u = h_2ᵀ·x` and
//! `‖u‖ = ‖x‖`. How it is solved depends on the arm's first three axes:
//!
//! - [`Position::TwoParallel`] (axes 2 ∥ 3; the ortho-parallel "OPW" arms): `h_2ᵀ·x` does
//!   not depend on q3, so q1 comes from subproblem 4 (shoulder branch), q3 from subproblem 3
//!   (elbow branch) and q2 from subproblem 1.
//! - [`Position::TwoIntersecting`] (axes 1 and 2 meet): `‖u‖ = ‖w‖`, so q3 comes from
//!   subproblem 3 (elbow branch) and (q1, q2) from subproblem 2 (shoulder branch).
//! - [`Position::General`]: both conditions are linear in `(cos, sin)` of q1 and of q3;
//!   eliminating q3 leaves a trigonometric polynomial of degree 2 in q1, a quartic with up
//!   to four real roots (IK-Geo's subproblem 5), each giving one q3 and one q2.
//!
//! The wrist then solves `R_4·R_5·R_6 = R_3ᵀ·R_2ᵀ·R_1ᵀ·R_0T·M_Rᵀ`: q5 by subproblem 4
//! (the wrist branch, exact at the singularity), q4 and q6 by subproblem 1. Where axes 4
//! and 6 align only `q4 ± q6` is fixed; it is split as near to the seed as possible
//! (`q4 = 0` without one).

use std::fmt;

use nalgebra::{IsometryMatrix3, Matrix2, Matrix3, Vector2, Vector3};

use super::branches::{self, index_of_labels, label_table, Choices, Fixed4, LabelTable, RawSolution, Singularity};
use super::subproblems::{
    sp1, sp1_angle, sp2, sp4_angle, Angle, AngleRoots, CosSinRoots, Sp2Roots, Sp3, Sp4Unit, TrigQuadratic,
};
use super::three_parallel::{DetectTolerances, SolveTolerances};
use super::{BranchLabels, ZeroAxes};
use crate::kinematics::geometry::{closest_points, line_angle, perpendicular_part, rodrigues as rotation, wrap};

/// Family name when axes 2 and 3 are parallel (the OPW arms).
pub const FAMILY_TWO_PARALLEL: &str = "spherical_wrist_two_parallel";
/// Family name when axes 1 and 2 intersect.
pub const FAMILY_TWO_INTERSECTING: &str = "spherical_wrist_two_intersecting";
/// Family name of the general case.
pub const FAMILY_GENERAL: &str = "spherical_wrist";

/// The eight branches' labels, in the canonical order: shoulder front before back, then
/// elbow up before down, then wrist no-flip before flip.
pub static BRANCH_LABELS: LabelTable = label_table([
    ("shoulder", "front", "back"),
    ("elbow", "up", "down"),
    ("wrist", "no_flip", "flip"),
]);

/// The branch of a solution.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Branch {
    /// The wrist centre lies, in the arm's own frame (turned back by q1), on the side of the
    /// plane through axis 1 and axis 2's direction that it lies on at q = 0.
    pub shoulder_front: bool,
    /// `sin(q3 − q3_straight)` has the sign it has at q = 0 (positive when the arm is
    /// straight at q = 0); `q3_straight` is where the upper arm and forearm are aligned.
    pub elbow_up: bool,
    /// `sin(q5 − q5_singular) ≥ 0`, with `q5_singular` the q5 nearest 0 that aligns axes 4
    /// and 6.
    pub wrist_no_flip: bool,
}

impl Branch {
    fn choices(self) -> Choices {
        Choices([self.shoulder_front, self.elbow_up, self.wrist_no_flip])
    }

    /// The branch at `index` of the canonical order.
    pub fn from_index(index: usize) -> Branch {
        let Choices([shoulder_front, elbow_up, wrist_no_flip]) = Choices::from_index(index);
        Branch {
            shoulder_front,
            elbow_up,
            wrist_no_flip,
        }
    }

    /// The wire labels.
    pub fn labels(self) -> BranchLabels {
        &BRANCH_LABELS[self.choices().index()]
    }

    /// The canonical index of labels made by [`Branch::labels`] (8 for others).
    pub fn index_of_labels(labels: BranchLabels) -> usize {
        index_of_labels(&BRANCH_LABELS, labels)
    }
}

/// How the arm's first three axes are laid out, and what the position equation needs.
#[derive(Debug, Clone, PartialEq)]
pub enum Position {
    /// Axes 2 ∥ 3: `d = h_2ᵀ·(c − p_1)`.
    TwoParallel { d: f64 },
    /// Axes 1 and 2 meet (at `p_1`, so `p_12 = 0`).
    TwoIntersecting,
    /// Neither: `g(q3) = (h_2ᵀ·x, ‖x‖²) = g0 + G·(cos q3, sin q3)`, with `G` invertible.
    General { g0: Vector2<f64>, g_inverse: Matrix2<f64> },
}

/// How close the URDF is to the ideal geometry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WristChecks {
    /// Distance between axes 4 and 5 (m).
    pub distance_4_5_m: f64,
    /// Distance from the wrist centre (where axes 4 and 5 meet) to axis 6 (m).
    pub distance_c_6_m: f64,
}

/// The precomputed solver of one chain.
#[derive(Debug, Clone)]
pub struct SphericalWrist {
    position: Position,
    h: [Vector3<f64>; 6],
    p1: Vector3<f64>,
    p12: Vector3<f64>,
    p23: Vector3<f64>,
    p3c: Vector3<f64>,
    /// From the wrist centre to the tip at q = 0.
    pc_t: Vector3<f64>,
    /// Transpose of the tip's zero-configuration rotation.
    m_rotation_t: Matrix3<f64>,
    /// A unit vector normal to axis 6, for reading q6.
    n6: Vector3<f64>,
    /// The wrist centre lies toward `front` (normal to axes 1 and 2) on the front branch.
    front: Vector3<f64>,
    q3_straight: Angle,
    /// The sign of `sin(q3 − q3_straight)` on the elbow-up branch.
    elbow_sign: f64,
    q5_singular: Angle,
    /// Axis 5 is normal to axis 4 and axis 6 lies along it at q = 0 (exactly, to 1e-12), so
    /// the other wrist solution of an arm is `(q4 + π, −q5, q6 + π)`: R4(π)·R5(−q5) =
    /// R5(q5)·R4(π), and R4(π)·R6(π) = I.
    wrist_half_turn: bool,
    /// `Some(σ)` when h3 = σ·h2 exactly (to 1e-15): then R_2·R_3 is one rotation.
    axis_3_along_2: Option<f64>,
    /// Least and greatest `‖x(q3)‖`: the distance from the point on axis 2 to the wrist centre.
    reach: (f64, f64),
    /// The elbow's subproblem, `‖p23 + rot(h3, q3)·p3c‖ = ‖u‖`, and the wrist's, `q5` from
    /// `h4ᵀ·rot(h5, q5)·h6`, prepared: only `u` and the orientation change per solve.
    elbow: Sp3,
    wrist: Sp4Unit,
    /// How close the URDF is to a spherical wrist.
    pub checks: WristChecks,
}

/// Why a branch is absent from a solve, with the numbers behind it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Absence {
    /// The wrist centre is nearer to axis 1 than the arm's offset along axis 2: no q1.
    ShoulderOutOfReach { distance_m: f64, offset_m: f64 },
    /// No shoulder angles (q1, q2) put the wrist centre where it must be.
    ShoulderUnreachable,
    /// The two shoulder branches coincide (shoulder singularity).
    ShoulderCoincides,
    /// The wrist centre is too far from (or too near to) the shoulder for the arm.
    ElbowOutOfReach { distance_m: f64, min_m: f64, max_m: f64 },
    /// The two elbow branches coincide (full stretch or full fold).
    ElbowCoincides,
    /// The two wrist branches coincide (wrist singularity: axes 4 and 6 are aligned).
    WristCoincides,
    /// No wrist angles give the orientation with this arm (the wrist's axes 4 and 6 are at
    /// different angles from axis 5, so some orientations are out of its reach).
    WristUnreachable,
    /// The general position equation has fewer real roots than branches here.
    PositionRoots { found: usize },
}

impl fmt::Display for Absence {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Absence::ShoulderOutOfReach { distance_m, offset_m } => write!(
                f,
                "the target is out of reach of the shoulder: the wrist centre is {distance_m} m from axis 1, \
                 closer to axis 1 than the arm's offset of {offset_m} m along axis 2",
                distance_m = Fixed4(distance_m),
                offset_m = Fixed4(offset_m)
            ),
            Absence::ShoulderUnreachable => write!(
                f,
                "the target is out of reach of the shoulder: no angles of joints 1 and 2 place the wrist centre"
            ),
            Absence::ShoulderCoincides => write!(
                f,
                "coincides with the other shoulder branch (shoulder singularity: the wrist centre is on the boundary \
                 of the shoulder's reach or on axis 1)"
            ),
            Absence::ElbowOutOfReach {
                distance_m,
                min_m,
                max_m,
            } => {
                if distance_m > max_m {
                    write!(
                        f,
                        "the target is out of reach: the wrist centre is {distance_m} m from the shoulder, \
                         beyond the arm's reach of {max_m} m",
                        distance_m = Fixed4(distance_m),
                        max_m = Fixed4(max_m)
                    )
                } else {
                    write!(
                        f,
                        "the target is out of reach: the elbow cannot fold that far, the wrist centre is \
                         {distance_m} m from the shoulder, nearer than {min_m} m",
                        distance_m = Fixed4(distance_m),
                        min_m = Fixed4(min_m)
                    )
                }
            }
            Absence::ElbowCoincides => write!(
                f,
                "coincides with the other elbow branch (elbow singularity: the arm is fully stretched or folded)"
            ),
            Absence::WristCoincides => write!(
                f,
                "coincides with the other wrist branch (wrist singularity: axes 4 and 6 are aligned)"
            ),
            Absence::WristUnreachable => write!(
                f,
                "the target orientation cannot be reached with this arm configuration: the wrist's axes 4 and 6 \
                 are at different angles from axis 5, so it does not reach every orientation"
            ),
            Absence::PositionRoots { found } => write!(
                f,
                "the target is out of reach of this branch: the arm's position equation has {found} real \
                 solution(s) here, not 4"
            ),
        }
    }
}

/// Below this (the sine of the angle between the axes that a singularity aligns) an angle is
/// free rather than read from the geometry.
pub const FREE_ANGLE: f64 = 1e-14;

/// Up to eight solutions in branch order, and why the others are absent.
pub type Solutions = branches::Solutions<Absence>;

/// One position solution: joints 1–3 and the shoulder and elbow choices.
#[derive(Debug, Clone, Copy)]
struct Arm {
    q: [Angle; 3],
    shoulder_front: bool,
    elbow_up: bool,
    singular: Option<Singularity>,
}

impl SphericalWrist {
    /// Checks the family's geometry on the zero-configuration axes `(h_i, p_i)` and tip pose
    /// `m`, and precomputes the solver. The error says which test failed and by how much.
    pub fn detect(axes: &ZeroAxes, m: &IsometryMatrix3<f64>, tol: &DetectTolerances) -> Result<Self, String> {
        let [(h1, p1), (h2, p2), (h3, p3), (h4, _), (h5, _), (h6, p6)] = *axes;
        if line_angle(&h5, &h6) < 1e-6 {
            return Err("axes 5 and 6 are parallel, so the wrist is not spherical".into());
        }
        let (c, distance_4_5) = super::meeting_point(axes, 4, 5, tol.intersect_m)
            .map_err(|e| format!("{e}; the wrist is not spherical"))?;
        let distance_c_6 = perpendicular_part(&(c - p6), &h6).norm();
        if distance_c_6 > tol.intersect_m {
            return Err(format!(
                "axis 6 misses the point where axes 4 and 5 meet by {distance_c_6:.3e} m (tolerance {:.0e} m), so the \
                 wrist is not spherical",
                tol.intersect_m
            ));
        }
        if line_angle(&h1, &h2) < 1e-6 {
            return Err("axes 1 and 2 are parallel".into());
        }
        // Axes 2 ∥ 3 first (the OPW arms), then axes 1 and 2 meeting (solved from their
        // common point, so p_12 = 0), else the general case.
        let (foot1, foot2) = closest_points(&p1, &h1, &p2, &h2);
        let (two_parallel, two_intersecting) = (
            line_angle(&h2, &h3) <= tol.parallel_rad,
            (foot1 - foot2).norm() <= tol.intersect_m,
        );
        let (p1, p2) = if !two_parallel && two_intersecting {
            let meet = (foot1 + foot2) * 0.5;
            (meet, meet)
        } else {
            (p1, p2)
        };
        let (p12, p23, p3c) = (p2 - p1, p3 - p2, c - p3);
        // ‖x(q3)‖ = ‖p23 + R3·p3c‖ must depend on q3, or the elbow does not move the wrist centre.
        let (p23_perp, p3c_perp) = (perpendicular_part(&p23, &h3), perpendicular_part(&p3c, &h3));
        if p3c_perp.norm() < 1e-9 {
            return Err("the wrist centre is on axis 3, so joint 3 does not move it".into());
        }
        if (two_parallel || two_intersecting) && p23_perp.norm() < 1e-9 {
            return Err("axes 2 and 3 are too close for an elbow (no upper arm)".into());
        }
        let position = if two_parallel {
            Position::TwoParallel { d: h2.dot(&(c - p1)) }
        } else if two_intersecting {
            Position::TwoIntersecting
        } else {
            // g(q3) = (h2ᵀx, ‖x‖²) = g0 + G·(cos q3, sin q3).
            let h3_x_p3c = h3.cross(&p3c);
            let along = h3.dot(&p3c);
            let g0 = Vector2::new(
                h2.dot(&p23) + h2.dot(&h3) * along,
                p23.norm_squared() + p3c.norm_squared() + 2.0 * p23.dot(&h3) * along,
            );
            let g = Matrix2::new(
                h2.dot(&p3c_perp),
                h2.dot(&h3_x_p3c),
                2.0 * p23.dot(&p3c_perp),
                2.0 * p23.dot(&h3_x_p3c),
            );
            let scale = g.abs().max().max(1e-300);
            let g_inverse = g
                .try_inverse()
                .filter(|_| g.determinant().abs() >= 1e-9 * scale * scale);
            let Some(g_inverse) = g_inverse else {
                return Err(
                    "the elbow's geometry is degenerate (axis 2's direction and the upper arm look alike from axis 3), \
                     and axes 2 and 3 are neither parallel nor is axis 2 met by axis 1"
                        .into(),
                );
            };
            Position::General { g0, g_inverse }
        };

        let q3_straight = sp1(&h3, &p3c, &p23, 1e-12).unwrap_or(0.0);
        let elbow_at_zero = (-q3_straight).sin();
        let elbow_sign = if elbow_at_zero.abs() > 1e-9 {
            elbow_at_zero.signum()
        } else {
            1.0
        };
        let extreme = |q3: f64| (p23 + rotation(&h3, q3) * p3c).norm();
        let reach = (extreme(q3_straight + std::f64::consts::PI), extreme(q3_straight));
        // The two shoulder solutions mirror each other through the plane of axis 1 and axis
        // 2's direction (exactly so when axes 2 ∥ 3 or axes 1 and 2 meet), so the side of
        // that plane names the branch; front is the side the wrist centre is on at q = 0.
        let normal = h1.cross(&h2).normalize();
        let side = [c - p1, p23, p3c]
            .iter()
            .map(|v| normal.dot(v))
            .find(|s| s.abs() > 1e-9)
            .map_or(1.0, f64::signum);
        let front = normal * side;
        let q5_singular = [h4, -h4]
            .iter()
            .filter_map(|target| {
                let q5 = sp1(&h5, &h6, target, 1e-12)?;
                ((rotation(&h5, q5) * h6 - target).norm() < 1e-9).then_some(q5)
            })
            .min_by(|a, b| a.abs().total_cmp(&b.abs()))
            .unwrap_or(0.0);
        let n6 = perpendicular_part(&h4.cross(&h6), &h6)
            .try_normalize(1e-9)
            .or_else(|| perpendicular_part(&Vector3::x(), &h6).try_normalize(1e-9))
            .unwrap_or_else(|| perpendicular_part(&Vector3::y(), &h6).normalize());
        let wrist_half_turn = h4.dot(&h5).abs() < 1e-12 && h4.cross(&h6).norm() < 1e-12;
        let axis_3_along_2 = [1.0, -1.0].into_iter().find(|&sigma| (h3 * sigma - h2).norm() <= 1e-15);
        Ok(SphericalWrist {
            position,
            h: [h1, h2, h3, h4, h5, h6],
            p1,
            p12,
            p23,
            p3c,
            pc_t: m.translation.vector - c,
            m_rotation_t: m.rotation.matrix().transpose(),
            n6,
            front,
            q3_straight: Angle::new(q3_straight),
            elbow_sign,
            q5_singular: Angle::new(q5_singular),
            wrist_half_turn,
            axis_3_along_2,
            reach,
            elbow: Sp3::new(&h3, &p3c, &(-p23)),
            wrist: Sp4Unit::new(&h4, &h5, &h6),
            checks: WristChecks {
                distance_4_5_m: distance_4_5,
                distance_c_6_m: distance_c_6,
            },
        })
    }

    /// The family's name.
    pub fn family(&self) -> &'static str {
        match self.position {
            Position::TwoParallel { .. } => FAMILY_TWO_PARALLEL,
            Position::TwoIntersecting => FAMILY_TWO_INTERSECTING,
            Position::General { .. } => FAMILY_GENERAL,
        }
    }

    /// The q5 of the wrist singularity (axes 4 and 6 aligned) nearest to zero.
    pub fn wrist_singular_q5(&self) -> f64 {
        self.q5_singular.theta
    }

    /// The q3 at which the upper arm and forearm are aligned.
    pub fn elbow_straight_q3(&self) -> f64 {
        self.q3_straight.theta
    }

    /// `x(q3) = p_23 + R_3·p_3c`.
    fn x(&self, q3: &Angle) -> Vector3<f64> {
        self.p23 + q3.rotate(&self.h[2], &self.p3c)
    }

    fn elbow_up(&self, q3: &Angle) -> bool {
        self.elbow_sign * q3.sin_minus(&self.q3_straight) >= 0.0
    }

    /// `r1t_w = R_1ᵀ·w`.
    fn shoulder_front(&self, r1t_w: &Vector3<f64>) -> bool {
        self.front.dot(r1t_w) >= 0.0
    }

    fn elbow_out_of_reach(&self, distance_m: f64) -> Absence {
        Absence::ElbowOutOfReach {
            distance_m,
            min_m: self.reach.0,
            max_m: self.reach.1,
        }
    }

    /// The arm of `(q1, q2, q3)`.
    fn arm(&self, q1: Angle, q2: Angle, q3: Angle, front: bool, singular: Option<Singularity>) -> Arm {
        Arm {
            q: [q1, q2, q3],
            shoulder_front: front,
            elbow_up: self.elbow_up(&q3),
            singular,
        }
    }

    /// The position solutions (joints 1–3) that put the wrist centre at `p_1 + w`.
    fn arms(&self, w: &Vector3<f64>, free_q1: f64, tol: &SolveTolerances, out: &mut Solutions) -> ([Arm; 4], usize) {
        let mut arms = [Arm {
            q: [Angle::new(0.0); 3],
            shoulder_front: true,
            elbow_up: true,
            singular: None,
        }; 4];
        let mut n = 0;
        let mut push = |arm: Arm| {
            if n < 4 {
                arms[n] = arm;
                n += 1;
            }
        };
        let zero = Angle::new(0.0);
        let [h1, h2, ..] = &self.h;
        match &self.position {
            Position::TwoParallel { d } => {
                let (q1_roots, count) = match sp4_angle(w, h1, h2, *d, &tol.roots) {
                    AngleRoots::Two(a, b) => ([a, b], 2),
                    AngleRoots::Double(a) => ([a, a], 1),
                    AngleRoots::Any => ([Angle::new(free_q1); 2], 1),
                    AngleRoots::None => {
                        let h_off_axis1 = perpendicular_part(h2, h1).norm();
                        let along = h2.dot(h1) * h1.dot(w);
                        out.mark_absent(
                            [None; 3],
                            Absence::ShoulderOutOfReach {
                                distance_m: perpendicular_part(w, h1).norm(),
                                offset_m: (d - along).abs() / h_off_axis1,
                            },
                        );
                        return (arms, 0);
                    }
                };
                let mut fronts = [false; 2];
                for &q1 in &q1_roots[..count] {
                    let r1t_w = (-q1).rotate(h1, w);
                    let front = self.shoulder_front(&r1t_w);
                    fronts[usize::from(front)] = true;
                    let u = r1t_w - self.p12;
                    let (q3_roots, n3) = match self.elbow.solve(u.norm_squared(), &tol.roots) {
                        AngleRoots::Two(a, b) => ([a, b], 2),
                        AngleRoots::Double(a) => ([a, a], 1),
                        AngleRoots::Any | AngleRoots::None => {
                            out.mark_absent([Some(front), None, None], self.elbow_out_of_reach(u.norm()));
                            continue;
                        }
                    };
                    for &q3 in &q3_roots[..n3] {
                        if n3 == 1 {
                            out.mark_absent([Some(front), Some(!self.elbow_up(&q3)), None], Absence::ElbowCoincides);
                        }
                        let q2 = sp1_angle(h2, &self.x(&q3), &u, 1e-12).unwrap_or(zero);
                        let singular = if count == 1 {
                            Some(Singularity::Shoulder)
                        } else {
                            (n3 == 1).then_some(Singularity::Elbow)
                        };
                        push(self.arm(q1, q2, q3, front, singular));
                    }
                }
                if count == 1 {
                    for front in [true, false] {
                        if !fronts[usize::from(front)] {
                            out.mark_absent([Some(front), None, None], Absence::ShoulderCoincides);
                        }
                    }
                }
            }
            Position::TwoIntersecting => {
                let (q3_roots, n3) = match self.elbow.solve(w.norm_squared(), &tol.roots) {
                    AngleRoots::Two(a, b) => ([a, b], 2),
                    AngleRoots::Double(a) => ([a, a], 1),
                    AngleRoots::Any | AngleRoots::None => {
                        out.mark_absent([None; 3], self.elbow_out_of_reach(w.norm()));
                        return (arms, 0);
                    }
                };
                for &q3 in &q3_roots[..n3] {
                    let up = self.elbow_up(&q3);
                    if n3 == 1 {
                        out.mark_absent([None, Some(!up), None], Absence::ElbowCoincides);
                    }
                    let x = self.x(&q3);
                    // rot(h2, q2)·x = rot(h1, −q1)·w.
                    let (pairs, count) = match sp2(h1, w, h2, &x, &tol.roots) {
                        Sp2Roots::Two(a, b) => ([a, b], 2),
                        Sp2Roots::Double(a) => ([a, a], 1),
                        Sp2Roots::None => {
                            out.mark_absent([None, Some(up), None], Absence::ShoulderUnreachable);
                            continue;
                        }
                    };
                    let mut fronts = [false; 2];
                    for &(minus_q1, q2) in &pairs[..count] {
                        let q1 = minus_q1.map_or(Angle::new(free_q1), |a| -a);
                        let front = self.shoulder_front(&(-q1).rotate(h1, w));
                        fronts[usize::from(front)] = true;
                        let singular = if count == 1 || minus_q1.is_none() {
                            Some(Singularity::Shoulder)
                        } else {
                            (n3 == 1).then_some(Singularity::Elbow)
                        };
                        push(self.arm(q1, q2.unwrap_or(zero), q3, front, singular));
                    }
                    if count == 1 {
                        for front in [true, false] {
                            if !fronts[usize::from(front)] {
                                out.mark_absent([Some(front), Some(up), None], Absence::ShoulderCoincides);
                            }
                        }
                    }
                }
            }
            Position::General { g0, g_inverse } => {
                // f(q1) = (h2ᵀu, ‖u‖²) = f0 + fc·cos q1 + fs·sin q1, and
                // (cos q3, sin q3) = G⁻¹·(f(q1) − g0) = a + b·cos q1 + c·sin q1 must be a unit vector.
                let (h12, w1, p12_1) = (h1.dot(h2), w.dot(h1), self.p12.dot(h1));
                let f0 = Vector2::new(
                    w1 * h12 - h2.dot(&self.p12),
                    w.norm_squared() + self.p12.norm_squared() - 2.0 * w1 * p12_1,
                );
                let fc = Vector2::new(w.dot(&(h2 - h1 * h12)), -2.0 * w.dot(&(self.p12 - h1 * p12_1)));
                let fs = Vector2::new(w.dot(&h1.cross(h2)), -2.0 * w.dot(&h1.cross(&self.p12)));
                let a = g_inverse * (f0 - g0);
                let b = g_inverse * fc;
                let c = g_inverse * fs;
                let polynomial = TrigQuadratic {
                    c0: a.norm_squared() + 0.5 * (b.norm_squared() + c.norm_squared()) - 1.0,
                    c1: 2.0 * a.dot(&b),
                    s1: 2.0 * a.dot(&c),
                    c2: 0.5 * (b.norm_squared() - c.norm_squared()),
                    s2: b.dot(&c),
                };
                let (roots, count) = polynomial.roots(1e-9);
                for &q1 in &roots[..count] {
                    let q1 = Angle::new(q1);
                    let unit = a + b * q1.cos + c * q1.sin;
                    let q3 = Angle::from_cos_sin(unit.x, unit.y);
                    let r1t_w = (-q1).rotate(h1, w);
                    let u = r1t_w - self.p12;
                    let q2 = sp1_angle(h2, &self.x(&q3), &u, 1e-12).unwrap_or(zero);
                    push(self.arm(q1, q2, q3, self.shoulder_front(&r1t_w), None));
                }
                if count < 4 {
                    out.mark_absent([None; 3], Absence::PositionRoots { found: count });
                }
            }
        }
        (arms, n)
    }

    /// Every solution for the tip pose `target` (base frame), in branch order. Free joints at
    /// a singularity take their values from `seed` (q1 at the shoulder; the split of q4 ± q6
    /// nearest to the seed at the wrist, q4 = 0 without a seed).
    pub fn solve(&self, target: &IsometryMatrix3<f64>, seed: Option<&[f64]>, tol: &SolveTolerances) -> Solutions {
        let mut out = Solutions::default();
        let h6 = &self.h[5];
        let r06 = target.rotation.matrix() * self.m_rotation_t;
        let w = target.translation.vector - self.p1 - r06 * self.pc_t;
        let free_q1 = seed.map_or(0.0, |s| wrap(s[0]));
        let (arms, count) = self.arms(&w, free_q1, tol, &mut out);
        // The wrist's rotation W = R_3ᵀ·R_2ᵀ·R_1ᵀ·R_06 is needed only on h6 and n6; arms
        // come in pairs sharing q1, so R_1ᵀ is applied once per pair.
        let (r06_h6, r06_n6) = (r06 * h6, r06 * self.n6);
        let mut shoulder: Option<(f64, Vector3<f64>, Vector3<f64>)> = None;
        for arm in &arms[..count] {
            let [q1, q2, q3] = arm.q;
            let (r1t_h6, r1t_n6) = match shoulder {
                Some((theta, a, b)) if theta == q1.theta => (a, b),
                _ => {
                    let turned = ((-q1).rotate(&self.h[0], &r06_h6), (-q1).rotate(&self.h[0], &r06_n6));
                    shoulder = Some((q1.theta, turned.0, turned.1));
                    turned
                }
            };
            let (y, wn6) = match self.axis_3_along_2 {
                // R_2·R_3 = rot(h2, q2 + σ·q3).
                Some(sigma) => {
                    let q23 = -q2.plus(&(if sigma > 0.0 { q3 } else { -q3 }));
                    (q23.rotate(&self.h[1], &r1t_h6), q23.rotate(&self.h[1], &r1t_n6))
                }
                None => {
                    let to_wrist = |v: &Vector3<f64>| (-q3).rotate(&self.h[2], &(-q2).rotate(&self.h[1], v));
                    (to_wrist(&r1t_h6), to_wrist(&r1t_n6))
                }
            };
            let (q5_roots, n5) = match self.wrist.solve(&y, tol.roots.clamp, tol.wrist_snap) {
                CosSinRoots::Two(a, b) => ([a, b], 2),
                CosSinRoots::Double(a) => ([a, a], 1),
                // A wrist whose axes 4 and 6 are at different angles from axis 5 cannot reach
                // every orientation.
                CosSinRoots::None => {
                    out.mark_absent(
                        [Some(arm.shoulder_front), Some(arm.elbow_up), None],
                        Absence::WristUnreachable,
                    );
                    continue;
                }
            };
            // The first root's wrist, when its q4 was read from the geometry.
            let mut first: Option<(Angle, Wrist)> = None;
            for &root in &q5_roots[..n5] {
                let (q5, wrist) = match first {
                    Some((q5, w)) if self.wrist_half_turn => (
                        -q5,
                        Wrist {
                            q4: wrap(w.q4 + std::f64::consts::PI),
                            q6: wrap(w.q6 + std::f64::consts::PI),
                            ..w
                        },
                    ),
                    _ => {
                        let q5 = root.angle();
                        (q5, self.wrist(&q5, &y, &wn6, seed, tol))
                    }
                };
                if first.is_none() && wrist.from_geometry {
                    first = Some((q5, wrist));
                }
                let Wrist {
                    q4,
                    q6,
                    singular: wrist_singular,
                    ..
                } = wrist;
                let no_flip = q5.sin_minus(&self.q5_singular) >= 0.0;
                if n5 == 1 {
                    out.mark_absent(
                        [Some(arm.shoulder_front), Some(arm.elbow_up), Some(!no_flip)],
                        Absence::WristCoincides,
                    );
                }
                let singular = arm
                    .singular
                    .or((wrist_singular || n5 == 1).then_some(Singularity::Wrist));
                let branch = Branch {
                    shoulder_front: arm.shoulder_front,
                    elbow_up: arm.elbow_up,
                    wrist_no_flip: no_flip,
                };
                out.push(RawSolution {
                    q: [
                        wrap(q1.theta),
                        wrap(q2.theta),
                        wrap(q3.theta),
                        wrap(q4),
                        wrap(q5.theta),
                        wrap(q6),
                    ],
                    branch: branch.choices(),
                    singular,
                });
            }
        }
        out.sort();
        out
    }

    /// q4 and q6 for one q5 root, given `y = W·h6` and `W·n6`. Free joints at the wrist
    /// singularity take their values from `seed` (q4 = 0 without one).
    fn wrist(
        &self,
        q5: &Angle,
        y: &Vector3<f64>,
        wn6: &Vector3<f64>,
        seed: Option<&[f64]>,
        tol: &SolveTolerances,
    ) -> Wrist {
        let [_, _, _, h4, h5, h6] = &self.h;
        let v5 = q5.rotate(h5, h6);
        // R_6·n6 = R_5ᵀ·R_4ᵀ·W·n6.
        let q6_for = |q4: &Angle| {
            let turned = (-*q5).rotate(h5, &(-*q4).rotate(h4, wn6));
            sp1_angle(h6, &self.n6, &turned, 1e-12).map_or(0.0, |a| a.theta)
        };
        // Flagged singular within `tol.singular` of alignment, but q4 is read from the
        // geometry down to rounding (a near-singular pose keeps its exact solution).
        let off_axis = (v5 - h4 * h4.dot(&v5)).norm();
        if let Some(q4) = sp1_angle(h4, &v5, y, FREE_ANGLE) {
            return Wrist {
                q4: q4.theta,
                q6: q6_for(&q4),
                singular: off_axis < tol.singular,
                from_geometry: true,
            };
        }
        // Axes 4 and 6 aligned: only q4 + σ·q6 is fixed (σ = ±1 as they point the same way
        // or not); move both equally toward the seed.
        let q4_seed = seed.map_or(0.0, |s| s[3]);
        let q6 = q6_for(&Angle::new(q4_seed));
        let (q4, q6) = match seed {
            Some(s) => {
                let sigma = h4.dot(&v5).signum();
                let e = wrap(q6 - s[5]);
                (q4_seed + sigma * e * 0.5, q6 - e * 0.5)
            }
            None => (q4_seed, q6),
        };
        Wrist {
            q4,
            q6,
            singular: true,
            from_geometry: false,
        }
    }
}

/// q4 and q6 of one wrist solution, whether it is singular, and whether q4 was read from the
/// geometry (rather than chosen, at the singularity).
#[derive(Debug, Clone, Copy)]
struct Wrist {
    q4: f64,
    q6: f64,
    singular: bool,
    from_geometry: bool,
}

#[cfg(test)]
mod tests;
