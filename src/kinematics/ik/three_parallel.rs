//! Closed-form inverse kinematics of 6R arms whose axes 2, 3 and 4 are parallel and whose
//! axes 5 and 6 intersect: the Universal Robots family and the course cobot.
//!
//! The chain is written in product-of-exponentials form from its zero configuration: unit
//! axes `h_i` and points `p_i` on them (base frame), and the tip's zero pose `M`. With the
//! wrist centre `c` (where axes 5 and 6 meet) as the point of both axes 5 and 6,
//!
//! ```text
//! p_0T = p_1 + R_01·p_12 + R_02·p_23 + R_03·p_34 + R_04·p_4c + R_06·p_cT,   R_0T = R_06·M_R
//! ```
//!
//! with `R_0i = rot(h_1, q_1)···rot(h_i, q_i)`. Following Elias & Wen (IK-Geo), the joints
//! come out of subproblems, each with up to two roots:
//!
//! 1. `q1`: since `R_234` turns about `h = h_2`, `hᵀ·R_1ᵀ·w = hᵀ·(c − p_1)` with
//!    `w = p_0T − p_1 − R_06·p_cT` (subproblem 4): the shoulder branch.
//! 2. `q5`: `hᵀ·rot(h_5, q5)·h_6 = hᵀ·R_1ᵀ·R_06·h_6` (subproblem 4): the wrist branch.
//! 3. `q6`: `rot(h_6, q6)·(R_06ᵀ·R_1·h) = rot(h_5, q5)ᵀ·h` (subproblem 1); free at the wrist
//!    singularity.
//! 4. `q2 + q3 + q4` from `R_234 = R_1ᵀ·R_06·R_6ᵀ·R_5ᵀ` (subproblem 1).
//! 5. `q3`: `‖p_23 + rot(h_3, q3)·p_34‖ = ‖v‖`, `v = R_1ᵀ·w − p_12 − R_234·p_4c`
//!    (subproblem 3): the elbow branch; then `q2` (subproblem 1) and `q4`.
//!
//! The course's closed-form equations are the special case of this for its own frames.

use std::fmt;

use nalgebra::{IsometryMatrix3, Matrix3, Vector3};

pub use super::branches::Singularity;
use super::branches::{self, index_of_labels, label_table, Choices, Fixed4, LabelTable, RawSolution};
use super::subproblems::{sp1, sp1_angle, sp4_angle, Angle, AngleRoots, RootTolerances, Sp3, Sp4Unit};
use super::BranchLabels;
use crate::kinematics::geometry::{closest_points, line_angle, perpendicular_part};

/// The branch of a solution of a UR-style arm, as the course defines it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Branch {
    /// The wrist centre lies on the side the upper arm points to at q = 0.
    pub shoulder_front: bool,
    /// `sin(q5 − q5_singular) ≥ 0` (`sin q5 ≥ 0` for the course's frames).
    pub wrist_positive: bool,
    /// `sin(q3 − q3_straight) ≥ 0` (`sin q3 ≥ 0` for the course's frames).
    pub elbow_positive: bool,
}

/// The eight branches' labels, in the canonical order (see [`Branch::index`]).
pub static BRANCH_LABELS: LabelTable = label_table([
    ("shoulder", "front", "back"),
    ("wrist", "positive", "negative"),
    ("elbow", "positive", "negative"),
]);

impl Branch {
    fn choices(self) -> Choices {
        Choices([self.shoulder_front, self.wrist_positive, self.elbow_positive])
    }

    /// Position in the canonical order: shoulder front before back, then wrist positive
    /// before negative, then elbow positive before negative (the course's order).
    pub fn index(self) -> usize {
        self.choices().index()
    }

    /// The branch at `index` of the canonical order.
    pub fn from_index(index: usize) -> Branch {
        let Choices([shoulder_front, wrist_positive, elbow_positive]) = Choices::from_index(index);
        Branch {
            shoulder_front,
            wrist_positive,
            elbow_positive,
        }
    }

    /// The wire labels: `shoulder` front/back, `wrist` and `elbow` positive/negative.
    pub fn labels(self) -> BranchLabels {
        &BRANCH_LABELS[self.index()]
    }

    /// The canonical index of labels made by [`Branch::labels`] (8 for others).
    pub fn index_of_labels(labels: BranchLabels) -> usize {
        index_of_labels(&BRANCH_LABELS, labels)
    }
}

/// Name of the family in summaries and answers.
pub const FAMILY: &str = "three_parallel_two_intersecting";

/// Geometric tolerances of family detection, on the URDF's own numbers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectTolerances {
    /// Largest angle (rad) between axes that count as parallel.
    pub parallel_rad: f64,
    /// Largest distance (m) between axes that count as intersecting.
    pub intersect_m: f64,
}

impl Default for DetectTolerances {
    fn default() -> Self {
        DetectTolerances {
            parallel_rad: 1e-9,
            intersect_m: 1e-9,
        }
    }
}

/// How far the chain is from the ideal family geometry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FamilyChecks {
    /// Angle between axes 2 and 3 (rad, modulo direction).
    pub parallel_2_3_rad: f64,
    /// Angle between axes 2 and 4 (rad, modulo direction).
    pub parallel_2_4_rad: f64,
    /// Distance between axes 5 and 6 (m).
    pub distance_5_6_m: f64,
}

/// The course's parameters (metres), where the arm has the UR layout (axis 1 normal to
/// axes 2–4, axis 5 normal to both): `d1` shoulder height along axis 1, `a2` and `a3` the
/// upper-arm and forearm lengths, `d4` the offset along axes 2–4 from axis 1 to the wrist
/// centre, `d5` the wrist offset along axis 5, `d6` the tool offset along axis 6.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CourseParameters {
    pub d1: f64,
    pub a2: f64,
    pub a3: f64,
    pub d4: f64,
    pub d5: f64,
    pub d6: f64,
}

/// The precomputed solver of one chain.
#[derive(Debug, Clone)]
pub struct ThreeParallel {
    h1: Vector3<f64>,
    /// Direction of axes 2, 3, 4 (axis 2's).
    h: Vector3<f64>,
    /// Axes 3 and 4 as ±h; `s3`, `s4` their signs.
    h3: Vector3<f64>,
    s3: f64,
    s4: f64,
    h5: Vector3<f64>,
    h6: Vector3<f64>,
    p1: Vector3<f64>,
    p12: Vector3<f64>,
    p23: Vector3<f64>,
    p34: Vector3<f64>,
    p4c: Vector3<f64>,
    pc_t: Vector3<f64>,
    /// Transpose of the tip's zero-configuration rotation.
    m_rotation_t: Matrix3<f64>,
    /// `hᵀ·(c − p_1)`.
    d: f64,
    /// In the frame turned back by q1, the wrist centre lies toward `front` on the front branch.
    front: Vector3<f64>,
    /// A unit vector normal to `h`, for reading angles about `h`.
    normal: Vector3<f64>,
    /// q3 at full stretch and q5 at the wrist singularity: the branch boundaries (with
    /// their cosines and sines, for the branch signs).
    q3_straight: Angle,
    q5_singular: Angle,
    /// Least and greatest distance between axes 2 and 4 the elbow can make, normal to them (m).
    reach: (f64, f64),
    /// The elbow's subproblem, `‖p23 + rot(h3, q3)·p34‖ = ‖v‖`, and the wrist's, `q5` from
    /// `hᵀ·rot(h5, q5)·h6`, prepared: only `v` and the orientation change per solve.
    elbow: Sp3,
    wrist: Sp4Unit,
    /// How close the URDF is to the ideal geometry.
    pub checks: FamilyChecks,
    /// The course's d1…d6, when the layout is UR's.
    pub course: Option<CourseParameters>,
}

/// Numerical tolerances of a solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveTolerances {
    /// Of the shoulder and elbow subproblems.
    pub roots: RootTolerances,
    /// Wrist roots closer than this (rad) merge into the singular double root.
    pub wrist_snap: f64,
    /// Below this (a sine) the wrist is singular and q6 is free.
    pub singular: f64,
}

/// Why a branch is absent from a solve, with the numbers behind it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Absence {
    /// The wrist centre is nearer to axis 1 than the arm's offset along axes 2–4: no q1.
    ShoulderOutOfReach { distance_m: f64, offset_m: f64 },
    /// The two shoulder branches coincide (shoulder singularity).
    ShoulderCoincides,
    /// No wrist angle gives the orientation on this shoulder branch.
    WristUnreachable,
    /// The two wrist branches coincide (wrist singularity).
    WristCoincides,
    /// The wrist is too far from (or too near to) the shoulder for the upper arm and forearm.
    ElbowOutOfReach { distance_m: f64, min_m: f64, max_m: f64 },
    /// The two elbow branches coincide (full stretch or full fold).
    ElbowCoincides,
}

impl fmt::Display for Absence {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Absence::ShoulderOutOfReach { distance_m, offset_m } => write!(
                f,
                "the target is out of reach of the shoulder: the wrist centre is {distance_m} m from axis 1, \
                 closer to axis 1 than the arm's offset of {offset_m} m along axes 2-4",
                distance_m = Fixed4(distance_m),
                offset_m = Fixed4(offset_m)
            ),
            Absence::ShoulderCoincides => write!(
                f,
                "coincides with the other shoulder branch (shoulder singularity: the wrist centre is on the boundary \
                 of the shoulder's reach or on axis 1)"
            ),
            Absence::WristUnreachable => write!(f, "the target orientation cannot be reached at this position"),
            Absence::WristCoincides => write!(
                f,
                "coincides with the other wrist branch (wrist singularity: axes 4 and 6 are aligned)"
            ),
            Absence::ElbowOutOfReach {
                distance_m,
                min_m,
                max_m,
            } => {
                if distance_m > max_m {
                    write!(
                        f,
                        "the target is out of reach: the elbow cannot reach, the wrist centre is \
                         {distance_m} m from the shoulder, beyond a2 + a3 = {max_m} m",
                        distance_m = Fixed4(distance_m),
                        max_m = Fixed4(max_m)
                    )
                } else {
                    write!(
                        f,
                        "the target is out of reach: the elbow cannot fold that far, the wrist centre is \
                         {distance_m} m from the shoulder, nearer than |a2 - a3| = {min_m} m",
                        distance_m = Fixed4(distance_m),
                        min_m = Fixed4(min_m)
                    )
                }
            }
            Absence::ElbowCoincides => write!(
                f,
                "coincides with the other elbow branch (elbow singularity: the arm is fully stretched or folded)"
            ),
        }
    }
}

/// Up to eight solutions in branch order, and why the others are absent.
pub type Solutions = branches::Solutions<Absence>;

pub use crate::kinematics::geometry::wrap;

impl ThreeParallel {
    /// Checks the family's geometry on the zero-configuration axes `(h_i, p_i)` and tip pose
    /// `m`, and precomputes the solver. The error says which test failed and by how much.
    pub fn detect(
        axes: &[(Vector3<f64>, Vector3<f64>); 6],
        m: &IsometryMatrix3<f64>,
        tol: &DetectTolerances,
    ) -> Result<Self, String> {
        let [(h1, p1), (h2, p2), (h3, p3), (h4, p4), (h5, p5), (h6, _)] = *axes;
        let parallel_2_3 = line_angle(&h2, &h3);
        let parallel_2_4 = line_angle(&h2, &h4);
        if parallel_2_3 > tol.parallel_rad {
            return Err(format!(
                "axes 2 and 3 are not parallel (they differ by {parallel_2_3:.3e} rad; tolerance {:.0e})",
                tol.parallel_rad
            ));
        }
        if parallel_2_4 > tol.parallel_rad {
            return Err(format!(
                "axes 2 and 4 are not parallel (they differ by {parallel_2_4:.3e} rad; tolerance {:.0e})",
                tol.parallel_rad
            ));
        }
        let h = h2;
        if line_angle(&h1, &h) < 1e-6 {
            return Err("axis 1 is parallel to axes 2-4".into());
        }
        if line_angle(&h5, &h) < 1e-6 {
            return Err("axis 5 is parallel to axes 2-4".into());
        }
        let (c, distance_5_6) = super::meeting_point(axes, 5, 6, tol.intersect_m)?;
        let (s3, s4) = (h3.dot(&h).signum(), h4.dot(&h).signum());
        let (p12, p23, p34, p4c) = (p2 - p1, p3 - p2, p4 - p3, c - p4);
        let (upper, fore) = (perpendicular_part(&p23, &h), perpendicular_part(&p34, &h));
        if upper.norm() < 1e-9 || fore.norm() < 1e-9 {
            return Err("axes 2, 3 and 4 do not form a planar arm with non-zero link lengths".into());
        }

        // Front: the side the upper arm points to at q = 0, seen in the plane normal to axis 1
        // (falling back on the forearm, then on h1 × h, when the arm points along axis 1).
        let front = [upper, fore, h1.cross(&h)]
            .iter()
            .map(|v| perpendicular_part(v, &h1))
            .map(|v| perpendicular_part(&v, &h))
            .find(|v| v.norm() > 1e-9)
            .map_or_else(|| h1.cross(&h).normalize(), |v| v.normalize());
        let normal = upper.normalize();
        let q3_straight = sp1(&(h3 * s3), &p34, &p23, 1e-12).unwrap_or(0.0);
        let q5_singular = [h, -h]
            .iter()
            .filter_map(|target| sp1(&h5, &h6, target, 1e-12))
            .min_by(|a, b| a.abs().total_cmp(&b.abs()))
            .unwrap_or(0.0);

        let course = (h1.dot(&h).abs() < 1e-6 && h5.dot(&h).abs() < 1e-6 && h5.dot(&h6).abs() < 1e-6).then(|| {
            let (foot1, _) = closest_points(&p1, &h1, &p2, &h);
            let (_, foot5) = closest_points(&p4, &h, &p5, &h5);
            CourseParameters {
                d1: h1.dot(&foot1),
                a2: upper.norm(),
                a3: fore.norm(),
                d4: h.dot(&(c - p1)).abs(),
                d5: h5.dot(&(c - foot5)).abs(),
                d6: h6.dot(&(m.translation.vector - c)).abs(),
            }
        });
        // In the plane normal to h the elbow spans distances |a2 − a3| ..= a2 + a3 between
        // axes 2 and 4 (along h the distance is fixed by q1's subproblem).
        let reach = ((upper.norm() - fore.norm()).abs(), upper.norm() + fore.norm());
        Ok(ThreeParallel {
            reach,
            elbow: Sp3::new(&(h * s3), &p34, &(-p23)),
            wrist: Sp4Unit::new(&h, &h5, &h6),
            h1,
            h,
            h3: h * s3,
            s3,
            s4,
            h5,
            h6,
            p1,
            p12,
            p23,
            p34,
            p4c,
            pc_t: m.translation.vector - c,
            m_rotation_t: m.rotation.matrix().transpose(),
            d: h.dot(&(c - p1)),
            front,
            normal,
            q3_straight: Angle::new(q3_straight),
            q5_singular: Angle::new(q5_singular),
            checks: FamilyChecks {
                parallel_2_3_rad: parallel_2_3,
                parallel_2_4_rad: parallel_2_4,
                distance_5_6_m: distance_5_6,
            },
            course,
        })
    }

    /// The q5 of the wrist singularity (axes 4 and 6 aligned) nearest to zero.
    pub fn wrist_singular_q5(&self) -> f64 {
        self.q5_singular.theta
    }

    /// The q3 at which the arm is fully stretched.
    pub fn elbow_straight_q3(&self) -> f64 {
        self.q3_straight.theta
    }

    /// The wrist angles: every q5 with `rot(h5, q5)·h6` at the angle from `h` that `y` has.
    fn wrist_roots(&self, y: &Vector3<f64>, tol: &SolveTolerances) -> AngleRoots {
        self.wrist.solve(y, tol.roots.clamp, tol.wrist_snap).into()
    }

    /// q6 at the exact wrist singularity, where the rotation fixes only `q2 + q3 + q4 ± q6`.
    /// q6 still turns the wrist centre's offset `p4c` about axis 4, and so changes the distance
    /// the elbow must span: `free_q6` when the elbow reaches with it; otherwise the q6 nearest
    /// `free_q6` that puts the elbow mid-way in its reach (both elbow branches), when some q6
    /// reaches. `a = R1ᵀ·w − p12`, `r1t_r06 = R1ᵀ·R06` and `u = R5ᵀ·p4c`.
    fn free_wrist_q6(
        &self,
        r1t_r06: &Matrix3<f64>,
        u: &Vector3<f64>,
        a: &Vector3<f64>,
        free_q6: f64,
        tol: &SolveTolerances,
    ) -> Angle {
        let free = Angle::new(free_q6);
        // v = a − R1ᵀ·R06·rot(h6, −q6)·u with u = R5ᵀ·p4c, so
        // ‖v‖² = ‖a‖² + ‖u‖² − 2·gᵀ·rot(h6, −q6)·u with g = (R1ᵀ·R06)ᵀ·a.
        let u = *u;
        let g = r1t_r06.transpose() * a;
        let base = a.norm_squared() + u.norm_squared();
        // The elbow spans ‖p23 + rot(h3, q3)·p34‖² ∈ c ± 2·s.
        let c =
            self.p23.norm_squared() + self.p34.norm_squared() + 2.0 * self.p23.dot(&self.h3) * self.p34.dot(&self.h3);
        let s = perpendicular_part(&self.p23, &self.h3).norm() * perpendicular_part(&self.p34, &self.h3).norm();
        let reaches = |v_squared: f64| (v_squared - c).abs() <= 2.0 * s;
        let v_squared = |q6: &Angle| (a - r1t_r06 * (-*q6).rotate(&self.h6, &u)).norm_squared();
        if reaches(v_squared(&free)) {
            return free;
        }
        // gᵀ·rot(h6, θ)·u spans centre ± radius over θ; ‖v‖² spans base − 2·(centre ± radius).
        let centre = g.dot(&self.h6) * self.h6.dot(&u);
        let radius = perpendicular_part(&g, &self.h6).norm() * perpendicular_part(&u, &self.h6).norm();
        let wanted = c.clamp(base - 2.0 * (centre + radius), base - 2.0 * (centre - radius));
        if !reaches(wanted) {
            return free;
        }
        // The roots are θ = −q6.
        let distance = |q6: &Angle| wrap(q6.theta - free_q6).abs();
        match sp4_angle(&g, &self.h6, &u, 0.5 * (base - wanted), &tol.roots) {
            AngleRoots::Two(x, y) => {
                let (x, y) = (-x, -y);
                if distance(&x) <= distance(&y) {
                    x
                } else {
                    y
                }
            }
            AngleRoots::Double(x) => -x,
            AngleRoots::Any | AngleRoots::None => free,
        }
    }

    /// Every solution for the tip pose `target` (base frame), in branch order: shoulder
    /// front before back, then wrist positive before negative, then elbow positive before
    /// negative. Free joints at a singularity take `free_q1` and `free_q6`.
    pub fn solve(&self, target: &IsometryMatrix3<f64>, free_q1: f64, free_q6: f64, tol: &SolveTolerances) -> Solutions {
        let mut out = Solutions::default();
        let r06 = target.rotation.matrix() * self.m_rotation_t;
        let w = target.translation.vector - self.p1 - r06 * self.pc_t;

        // Angles carry their cosines and sines from the subproblems: each rotation below is
        // built from them, not from a sine and cosine computed again.
        let (q1_roots, shoulder_singular) = match sp4_angle(&w, &self.h1, &self.h, self.d, &tol.roots) {
            AngleRoots::Two(a, b) => ([a, b], 2),
            AngleRoots::Double(a) => ([a, a], 1),
            AngleRoots::Any => ([Angle::new(free_q1); 2], 1),
            AngleRoots::None => {
                let h_off_axis1 = perpendicular_part(&self.h, &self.h1).norm();
                let along = self.h.dot(&self.h1) * self.h1.dot(&w);
                let why = Absence::ShoulderOutOfReach {
                    distance_m: perpendicular_part(&w, &self.h1).norm(),
                    offset_m: (self.d - along).abs() / h_off_axis1,
                };
                out.mark_absent([None; 3], why);
                return out;
            }
        };
        // Each pair of roots is taken in branch order (front, positive first) where its two
        // differ, so that the solutions come out sorted and `sort` has nothing to move.
        let r1 = q1_roots.map(|q1| q1.rotation(&self.h1));
        let r1t_w = r1.map(|r1| r1.transpose() * w);
        let fronts = r1t_w.map(|r1t_w| self.front.dot(&r1t_w) >= 0.0);
        let mut fronts_seen = [false; 2];
        for &k in &in_branch_order(fronts, shoulder_singular)[..shoulder_singular] {
            let (q1, r1, r1t_w, front) = (&q1_roots[k], &r1[k], r1t_w[k], fronts[k]);
            fronts_seen[usize::from(front)] = true;
            let r1t_r06 = r1.transpose() * r06;
            let (q5_roots, n5) = match self.wrist_roots(&(r1t_r06 * self.h6), tol) {
                AngleRoots::Two(a, b) => ([a, b], 2),
                AngleRoots::Double(a) => ([a, a], 1),
                AngleRoots::Any | AngleRoots::None => {
                    out.mark_absent([Some(front), None, None], Absence::WristUnreachable);
                    continue;
                }
            };
            let r06t_r1_h = r1t_r06.transpose() * self.h;
            let positive = q5_roots.map(|q5| q5.sin_minus(&self.q5_singular) >= 0.0);
            for &k in &in_branch_order(positive, n5)[..n5] {
                let (q5, wrist_positive) = (&q5_roots[k], positive[k]);
                if n5 == 1 {
                    out.mark_absent([Some(front), Some(!wrist_positive), None], Absence::WristCoincides);
                }
                // R5ᵀ = rot(h5, −q5), applied to the three vectors that need it rather than
                // formed (and likewise R6ᵀ below): cheaper than two matrix products.
                let r5t = -*q5;
                let r5t_h = r5t.rotate(&self.h5, &self.h);
                let r5t_p4c = r5t.rotate(&self.h5, &self.p4c);
                // Flagged singular within `tol.singular` of alignment, but q6 is read from the
                // geometry down to rounding (a near-singular pose keeps its exact solution).
                let off_axis = (r5t_h - self.h6 * self.h6.dot(&r5t_h)).norm();
                let (q6, wrist_singular) =
                    match sp1_angle(&self.h6, &r06t_r1_h, &r5t_h, super::spherical_wrist::FREE_ANGLE) {
                        Some(q6) => (q6, off_axis < tol.singular),
                        None => (
                            self.free_wrist_q6(&r1t_r06, &r5t_p4c, &(r1t_w - self.p12), free_q6, tol),
                            true,
                        ),
                    };
                // R234 = R1ᵀ·R06·R6ᵀ·R5ᵀ, of which only R234·normal and R234·p4c are needed.
                let r6t = -q6;
                let r234_normal = r1t_r06 * r6t.rotate(&self.h6, &r5t.rotate(&self.h5, &self.normal));
                let theta234 = sp1(&self.h, &self.normal, &r234_normal, 1e-12).unwrap_or(0.0);
                let v = r1t_w - self.p12 - r1t_r06 * r6t.rotate(&self.h6, &r5t_p4c);
                let (q3_roots, n3) = match self.elbow.solve(v.norm_squared(), &tol.roots) {
                    AngleRoots::Two(a, b) => ([a, b], 2),
                    AngleRoots::Double(a) => ([a, a], 1),
                    AngleRoots::Any | AngleRoots::None => {
                        let why = Absence::ElbowOutOfReach {
                            distance_m: perpendicular_part(&v, &self.h).norm(),
                            min_m: self.reach.0,
                            max_m: self.reach.1,
                        };
                        out.mark_absent([Some(front), Some(wrist_positive), None], why);
                        continue;
                    }
                };
                let positive = q3_roots.map(|q3| q3.sin_minus(&self.q3_straight) >= 0.0);
                for &k in &in_branch_order(positive, n3)[..n3] {
                    let (q3, elbow_positive) = (&q3_roots[k], positive[k]);
                    if n3 == 1 {
                        out.mark_absent(
                            [Some(front), Some(wrist_positive), Some(!elbow_positive)],
                            Absence::ElbowCoincides,
                        );
                    }
                    let arm = self.p23 + q3.rotate(&self.h3, &self.p34);
                    let q2 = sp1(&self.h, &arm, &v, 1e-12).unwrap_or(0.0);
                    let q4 = self.s4 * (theta234 - q2 - self.s3 * q3.theta);
                    let singular = if shoulder_singular == 1 {
                        Some(Singularity::Shoulder)
                    } else if wrist_singular || n5 == 1 {
                        Some(Singularity::Wrist)
                    } else if n3 == 1 {
                        Some(Singularity::Elbow)
                    } else {
                        None
                    };
                    let q = [
                        wrap(q1.theta),
                        wrap(q2),
                        wrap(q3.theta),
                        wrap(q4),
                        wrap(q5.theta),
                        wrap(q6.theta),
                    ];
                    let branch = Branch {
                        shoulder_front: front,
                        wrist_positive,
                        elbow_positive,
                    };
                    out.push(RawSolution {
                        q,
                        branch: branch.choices(),
                        singular,
                    });
                }
            }
        }
        if shoulder_singular == 1 {
            for front in [true, false] {
                if !fronts_seen[usize::from(front)] {
                    out.mark_absent([Some(front), None, None], Absence::ShoulderCoincides);
                }
            }
        }
        out.sort();
        out
    }
}

/// The order in which to take two roots: the second first when only it is on the branch
/// that comes first (`first_branch` true: front, positive); one root (`n` 1) alone.
#[inline(always)]
fn in_branch_order(first_branch: [bool; 2], n: usize) -> [usize; 2] {
    if n == 2 && !first_branch[0] && first_branch[1] {
        [1, 0]
    } else {
        [0, 1]
    }
}
