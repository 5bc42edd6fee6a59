//! Numeric inverse kinematics for any chain: damped least squares (Levenberg–Marquardt) on
//! the geometric Jacobian, with deterministic restarts.
//!
//! The error is the tip's position error and the rotation vector `log(R_target·Rᵀ)`, both in
//! the base frame, so that `e ≈ J·Δq`. Each step solves `(JᵀJ + λI)·Δq = Jᵀe` with
//! `λ = μ·‖e‖² + λ_min` (the damping of Sugihara's rule, with `μ` adapted as in
//! Levenberg–Marquardt: halved after a step that lowers the error, quadrupled and retried
//! after one that does not). Joint values are clamped to their limits after every step.
//!
//! The first attempt starts from the seed (default: the middle of the limits); the others
//! from configurations drawn within the limits by a generator seeded from the target and the
//! seed, so the same request always gives the same answer, bit for bit.

use std::time::{Duration, Instant};

use nalgebra::{DMatrix, DVector, IsometryMatrix3, Matrix3, Vector3};

use super::{IkAnswer, IkSolution, Residual};
use crate::kinematics::chain::Chain;
use crate::kinematics::geometry::{rotation_distance, wrap};
use crate::kinematics::jacobian::{geometric_jacobian, JacobianFrame};

/// Name of the method in answers.
pub const METHOD: &str = "numeric";

/// Tolerances and budgets of [`solve`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NumericOptions {
    /// Convergence: position error (m) and rotation error (rad) both at most this.
    pub tolerance: f64,
    /// Steps per attempt.
    pub max_iterations: usize,
    /// Attempts (the seed, then restarts).
    pub attempts: usize,
    /// Stop after this many distinct solutions.
    pub max_solutions: usize,
    /// No new attempt starts after this much time (the answer says so). The only source
    /// of non-determinism, and only when it runs out.
    pub time_budget: Duration,
    /// Whether the target's orientation counts; `false` for a position-only target (any
    /// chain with at least 3 joints can meet one).
    pub orientation: bool,
}

impl Default for NumericOptions {
    fn default() -> Self {
        NumericOptions {
            tolerance: 1e-10,
            max_iterations: 200,
            attempts: 64,
            max_solutions: 8,
            time_budget: Duration::from_millis(20),
            orientation: true,
        }
    }
}

/// A numeric answer and how many attempts it took.
#[derive(Debug, Clone, PartialEq)]
pub struct NumericAnswer {
    pub answer: IkAnswer,
    pub attempts: usize,
    /// Whether the time budget stopped the attempts early.
    pub budget_exhausted: bool,
}

/// Steps over which a descent must at least halve its squared error to go on.
const STALL_WINDOW: usize = 20;

/// Two solutions are the same when every joint agrees within this (modulo 2π on rotational
/// joints).
const SAME_SOLUTION: f64 = 1e-6;

/// The range a joint's value is drawn from and clamped to.
fn range(chain: &Chain, i: usize) -> (f64, f64) {
    match chain.limits[i] {
        Some(limits) => limits,
        None if chain.rotational[i] => (-std::f64::consts::PI, std::f64::consts::PI),
        None => (-1.0, 1.0),
    }
}

/// The middle of every joint's range.
pub fn mid_limits(chain: &Chain) -> Vec<f64> {
    (0..chain.dof())
        .map(|i| {
            let (lower, upper) = range(chain, i);
            0.5 * (lower + upper)
        })
        .collect()
}

/// SplitMix64: small, fast and fully determined by its seed.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// The rotation vector of `r` (axis times angle), accurate for tiny angles and near π.
fn rotation_vector(r: &Matrix3<f64>) -> Vector3<f64> {
    let v = Vector3::new(r[(2, 1)] - r[(1, 2)], r[(0, 2)] - r[(2, 0)], r[(1, 0)] - r[(0, 1)]) * 0.5;
    let (sin, cos) = (v.norm(), 0.5 * (r.trace() - 1.0));
    let angle = sin.atan2(cos);
    if cos > 0.0 || sin > 1e-4 {
        if sin > 0.0 {
            v * (angle / sin)
        } else {
            v
        }
    } else {
        // Near π the skew part loses the axis to rounding: it is the dominant column of
        // R + I (≈ 2·a·aᵀ), with the sign of the skew part.
        let s = r + Matrix3::identity();
        let column = (0..3)
            .max_by(|&a, &b| s.column(a).norm().total_cmp(&s.column(b).norm()))
            .unwrap_or(0);
        let axis = s.column(column).normalize();
        let sign = if axis.dot(&v) < 0.0 { -1.0 } else { 1.0 };
        axis * (sign * angle)
    }
}

/// Pose error `[e_p; e_r]` of the chain at `q` (`e_r = 0` when the orientation is free),
/// and its position and rotation norms.
fn error(chain: &Chain, target: &IsometryMatrix3<f64>, q: &[f64], orientation: bool) -> (DVector<f64>, f64, f64) {
    let pose = chain.tip_pose(q);
    let ep = target.translation.vector - pose.translation.vector;
    let er = if orientation {
        rotation_vector(&(target.rotation.matrix() * pose.rotation.matrix().transpose()))
    } else {
        Vector3::zeros()
    };
    let e = DVector::from_iterator(6, ep.iter().chain(er.iter()).copied());
    (e, ep.norm(), er.norm())
}

/// One damped-least-squares descent from `q`; the converged configuration, if it converged.
fn descend(
    chain: &Chain,
    target: &IsometryMatrix3<f64>,
    mut q: Vec<f64>,
    options: &NumericOptions,
) -> (Vec<f64>, bool) {
    let n = chain.dof();
    let clamp = |q: &mut [f64]| {
        for (i, v) in q.iter_mut().enumerate() {
            if chain.limits[i].is_some() {
                let (lower, upper) = range(chain, i);
                *v = v.clamp(lower, upper);
            }
        }
    };
    clamp(&mut q);
    let (mut e, mut ep, mut er) = error(chain, target, &q, options.orientation);
    let mut mu = 1.0;
    let mut checkpoint = e.norm_squared();
    for iteration in 0..options.max_iterations {
        if ep <= options.tolerance && er <= options.tolerance {
            return (q, true);
        }
        // A descent that has not halved its error in the last STALL_WINDOW steps is stuck
        // (against a limit, in a local minimum): a fresh start is cheaper.
        if iteration > 0 && iteration % STALL_WINDOW == 0 {
            if e.norm_squared() > 0.25 * checkpoint {
                break;
            }
            checkpoint = e.norm_squared();
        }
        let (_, mut j) = geometric_jacobian(chain, &q, JacobianFrame::Base);
        if !options.orientation {
            j.rows_mut(3, 3).fill(0.0);
        }
        let jt = j.transpose();
        let g = &jt * &e;
        let jtj = &jt * &j;
        let mut improved = false;
        for _ in 0..8 {
            let damping = mu * e.norm_squared() + 1e-12;
            let a = &jtj + DMatrix::identity(n, n) * damping;
            let Some(cholesky) = a.cholesky() else {
                mu *= 4.0;
                continue;
            };
            let dq = cholesky.solve(&g);
            let mut next: Vec<f64> = q.iter().zip(dq.iter()).map(|(a, b)| a + b).collect();
            clamp(&mut next);
            let (e2, ep2, er2) = error(chain, target, &next, options.orientation);
            if e2.norm_squared() < e.norm_squared() {
                (q, e, ep, er) = (next, e2, ep2, er2);
                mu = (mu * 0.5).max(1e-6);
                improved = true;
                break;
            }
            mu *= 4.0;
        }
        if !improved {
            break;
        }
    }
    let converged = ep <= options.tolerance && er <= options.tolerance;
    (q, converged)
}

/// A seed for the restart generator from the target and the seed's bits.
fn generator_seed(target: &IsometryMatrix3<f64>, seed: &[f64]) -> u64 {
    let h = target.to_homogeneous();
    h.iter().chain(seed).fold(0xCBF2_9CE4_8422_2325u64, |acc, v| {
        (acc ^ v.to_bits()).wrapping_mul(0x0000_0100_0000_01B3)
    })
}

fn same(chain: &Chain, a: &[f64], b: &[f64]) -> bool {
    a.iter().zip(b).enumerate().all(|(i, (x, y))| {
        let d = if chain.rotational[i] { wrap(x - y) } else { x - y };
        d.abs() <= SAME_SOLUTION
    })
}

/// Distinct solutions of `chain` for `target`, nearest to the seed first.
///
/// `seed` (dim [`Chain::dof`], checked by the caller) is the first start and the point
/// solutions are sorted by distance to; it defaults to the middle of the limits. Every
/// returned solution is within the limits and reproduces the target within
/// `options.tolerance` (its residual, from FK, is reported).
pub fn solve(
    chain: &Chain,
    target: &IsometryMatrix3<f64>,
    seed: Option<&[f64]>,
    options: &NumericOptions,
) -> NumericAnswer {
    let seed = seed.map_or_else(|| mid_limits(chain), <[f64]>::to_vec);
    let mut rng = SplitMix64(generator_seed(target, &seed));
    let mut found: Vec<Vec<f64>> = Vec::new();
    let mut attempts = 0;
    let started = Instant::now();
    let mut budget_exhausted = false;
    while attempts < options.attempts && found.len() < options.max_solutions {
        if attempts > 0 && started.elapsed() > options.time_budget {
            budget_exhausted = true;
            break;
        }
        let start = if attempts == 0 {
            seed.clone()
        } else {
            (0..chain.dof())
                .map(|i| {
                    let (lower, upper) = range(chain, i);
                    lower + (upper - lower) * rng.next_f64()
                })
                .collect()
        };
        attempts += 1;
        let (mut q, converged) = descend(chain, target, start, options);
        if !converged {
            continue;
        }
        for (i, v) in q.iter_mut().enumerate() {
            if chain.rotational[i] && chain.limits[i].is_none() {
                *v = wrap(*v);
            }
        }
        if !found.iter().any(|f| same(chain, f, &q)) {
            found.push(q);
        }
    }
    let distance = |q: &[f64]| -> f64 { q.iter().zip(&seed).map(|(a, b)| (a - b) * (a - b)).sum() };
    found.sort_by(|a, b| distance(a).total_cmp(&distance(b)));
    let solutions: Vec<IkSolution> = found
        .into_iter()
        .map(|q| {
            let pose = chain.tip_pose(&q);
            let residual = Residual {
                position_m: (pose.translation.vector - target.translation.vector).norm(),
                rotation_rad: if options.orientation {
                    rotation_distance(&pose.rotation, &target.rotation)
                } else {
                    0.0
                },
            };
            IkSolution {
                q,
                branch: None,
                within_limits: true,
                singular: None,
                residual: Some(residual),
            }
        })
        .collect();
    let reason = solutions.is_empty().then(|| {
        let budget = if budget_exhausted {
            format!(
                ", when the time budget of {} ms ran out",
                options.time_budget.as_millis()
            )
        } else {
            String::new()
        };
        format!(
            "no configuration within the joint limits reached the target in {attempts} attempts{budget} \
             (tolerance {:.0e} m and rad): it may be out of reach",
            options.tolerance
        )
    });
    NumericAnswer {
        answer: IkAnswer {
            solutions,
            reason,
            missing: Vec::new(),
        },
        attempts,
        budget_exhausted,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::testing::load;

    /// Deterministic configurations within the limits.
    fn random_q(chain: &Chain, rng: &mut SplitMix64) -> Vec<f64> {
        (0..chain.dof())
            .map(|i| {
                let (lower, upper) = range(chain, i);
                lower + (upper - lower) * rng.next_f64()
            })
            .collect()
    }

    #[test]
    fn rotation_vectors_are_exact_small_and_near_pi() {
        for angle in [1e-12, 1e-6, 0.5, 3.0, std::f64::consts::PI - 1e-9] {
            let axis = Vector3::new(0.3, -0.5, 0.8).normalize();
            let r = nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle);
            let v = rotation_vector(r.matrix());
            assert!((v - axis * angle).norm() < 1e-9 * angle.max(1e-3), "{angle}: {v}");
        }
    }

    #[test]
    fn panda_round_trips_from_random_configurations() {
        let kin = load("tests/fixtures/panda.urdf");
        let chain = kin.chain(Some("panda_link0"), Some("panda_hand_tcp")).unwrap();
        let mut rng = SplitMix64(7);
        let options = NumericOptions {
            max_solutions: 1,
            time_budget: Duration::from_secs(60),
            ..NumericOptions::default()
        };
        let trials = 200;
        let mut solved = 0;
        for _ in 0..trials {
            let q = random_q(&chain, &mut rng);
            let target = chain.tip_pose(&q);
            let answer = solve(&chain, &target, None, &options).answer;
            for s in &answer.solutions {
                let r = s.residual.unwrap();
                assert!(r.position_m <= 1e-9 && r.rotation_rad <= 1e-9, "{r:?}");
                for (i, v) in s.q.iter().enumerate() {
                    let (lower, upper) = range(&chain, i);
                    assert!(lower <= *v && *v <= upper, "joint {i} = {v} outside the limits");
                }
            }
            solved += usize::from(!answer.solutions.is_empty());
        }
        // Reachable by construction: every target must be solved.
        assert_eq!(solved, trials, "solved {solved} of {trials}");
    }

    #[test]
    fn the_same_request_gives_the_same_answer_and_finds_the_closed_form_set() {
        let kin = load("tests/fixtures/ur5_robot.urdf");
        let chain = kin.chain(Some("base_link"), Some("tool0")).unwrap();
        let q = [0.3, -0.9, 1.2, -0.6, 0.8, 0.4];
        let target = chain.tip_pose(&q);
        let options = NumericOptions {
            time_budget: Duration::from_secs(60),
            ..NumericOptions::default()
        };
        let a = solve(&chain, &target, None, &options);
        let b = solve(&chain, &target, None, &options);
        assert_eq!(a, b, "not deterministic");
        // Every numeric solution is one of the closed-form ones, modulo 2π.
        let closed = chain
            .solve_ik(
                &target,
                None,
                super::super::LimitsMode::Flag,
                &super::super::IkOptions::default(),
            )
            .unwrap();
        assert_eq!(closed.solutions.len(), 8);
        for s in &a.answer.solutions {
            assert!(
                closed.solutions.iter().any(|c| same(&chain, &c.q, &s.q)),
                "{:?} is not a closed-form solution",
                s.q
            );
        }
        assert!(a.answer.solutions.len() >= 6, "found {} of 8", a.answer.solutions.len());
    }

    #[test]
    fn position_only_targets_are_met_by_a_five_joint_arm() {
        let kin = load("tests/fixtures/example-robot-data/robots/so_arm_description/urdf/so100.urdf");
        let chain = kin.chain(None, Some("gripper")).unwrap();
        assert_eq!(chain.dof(), 5);
        let options = NumericOptions {
            orientation: false,
            max_solutions: 1,
            time_budget: Duration::from_secs(60),
            ..NumericOptions::default()
        };
        let mut rng = SplitMix64(11);
        for _ in 0..50 {
            let q = random_q(&chain, &mut rng);
            let position = chain.tip_pose(&q).translation;
            let target = IsometryMatrix3::from_parts(position, nalgebra::Rotation3::identity());
            let answer = solve(&chain, &target, None, &options).answer;
            assert_eq!(answer.solutions.len(), 1, "{q:?}");
            let s = &answer.solutions[0];
            let reached = chain.tip_pose(&s.q).translation.vector;
            assert!((reached - position.vector).norm() <= 1e-9);
            assert_eq!(s.residual.unwrap().rotation_rad, 0.0);
        }
    }

    #[test]
    fn an_unreachable_target_is_an_empty_answer_with_a_reason() {
        let kin = load("tests/fixtures/panda.urdf");
        let chain = kin.default_chain().unwrap();
        let far = IsometryMatrix3::translation(5.0, 0.0, 0.0);
        let generous = NumericOptions {
            time_budget: Duration::from_secs(60),
            ..NumericOptions::default()
        };
        let answer = solve(chain, &far, None, &generous);
        assert!(answer.answer.solutions.is_empty());
        assert_eq!(answer.attempts, generous.attempts);
        assert!(!answer.budget_exhausted);
        assert!(answer.answer.reason.unwrap().contains("out of reach"));
        // A tiny budget stops the restarts and says so.
        let tight = NumericOptions {
            time_budget: Duration::ZERO,
            ..NumericOptions::default()
        };
        let answer = solve(chain, &far, None, &tight);
        assert!(answer.budget_exhausted && answer.attempts == 1);
        assert!(answer.answer.reason.unwrap().contains("time budget"));
    }
}
