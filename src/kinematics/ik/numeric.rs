//! Numeric inverse kinematics for any chain: damped least squares (Levenberg–Marquardt) on
//! the geometric Jacobian, with deterministic restarts.
//!
//! The error is the tip's position error and the rotation vector `log(R_target·Rᵀ)`, both in
//! the base frame, so that `e ≈ J·Δq`; the position rows are weighted by the inverse of the
//! chain's size (see [`POSITION_SCALE`]). Each step solves `(JᵀJ + λI)·Δq = Jᵀe` in the form
//! `Δq = Jᵀ(JJᵀ + λI)⁻¹e` when there are at least as many joints as error rows, so the system
//! is never larger than 6×6 and is solved by a fixed-size Cholesky factorisation, whatever
//! the number of joints. The damping is `λ = μ·‖e‖² + bias` (Sugihara's rule), with `μ`
//! adapted by Nielsen's gain-ratio rule and the step retried with more damping when it does
//! not lower the error; close to a solution the bias goes and the steps are Gauss–Newton's,
//! so the last ones converge quadratically to the tolerance. A joint that a step would take
//! past a limit is held at the limit while the other joints are solved again for the rest
//! of the error. One sweep down the chain gives the pose and the Jacobian; the buffers of a
//! solve are reused by all its steps, which allocate nothing.
//!
//! The first attempt starts from the seed (default: the middle of the limits); a descent
//! that stops making progress is abandoned early for the next attempt, from a configuration
//! drawn within the limits by a generator seeded from the target and the seed, so the same
//! request always gives the same answer, bit for bit.

use std::time::{Duration, Instant};

use nalgebra::{IsometryMatrix3, Matrix3, Vector3};

use super::{IkAnswer, IkSolution, Residual, SmallVec};
use crate::kinematics::chain::Chain;
use crate::kinematics::geometry::{rotation_distance, wrap};
use crate::kinematics::jacobian::tip_pose_and_jacobian;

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
    /// What of the target's orientation counts.
    pub orientation: Orientation,
    /// Weights of the position error (per m) and the rotation error (per rad) in the least
    /// squares of a target no configuration meets: they choose and refine the closest
    /// configuration (`None`: rotation 1, position 3 over the chain's length, see
    /// [`POSITION_SCALE`]). The search for exact solutions always uses the default weights.
    pub weights: Option<(f64, f64)>,
}

/// What of the target's orientation a numeric solve must meet.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Orientation {
    /// All of it: a full pose (6 conditions).
    Full,
    /// None: a position alone (3 conditions; any chain with at least 3 joints can meet one).
    Free,
    /// A tool axis: the unit vector `tool` of the tip frame must point along the unit vector
    /// `direction` of the base frame, the rotation about it free (5 conditions, as IKFast's
    /// TranslationDirection5D).
    Axis {
        tool: Vector3<f64>,
        direction: Vector3<f64>,
    },
}

impl Orientation {
    /// How many conditions a target of this kind sets.
    pub fn conditions(&self) -> usize {
        match self {
            Orientation::Full => 6,
            Orientation::Free => 3,
            Orientation::Axis { .. } => 5,
        }
    }

    /// The rotation error of `rotation` (rad): the angle to the target's orientation, 0
    /// when free, the angle between the tool axis and the direction.
    pub fn error(&self, rotation: &nalgebra::Rotation3<f64>, target: &nalgebra::Rotation3<f64>) -> f64 {
        match self {
            Orientation::Full => rotation_distance(rotation, target),
            Orientation::Free => 0.0,
            Orientation::Axis { tool, direction } => {
                let u = rotation * tool;
                u.cross(direction).norm().atan2(u.dot(direction))
            }
        }
    }
}

impl Default for NumericOptions {
    fn default() -> Self {
        NumericOptions {
            tolerance: 1e-10,
            max_iterations: 200,
            attempts: 64,
            max_solutions: 8,
            time_budget: Duration::from_millis(20),
            orientation: Orientation::Full,
            weights: None,
        }
    }
}

/// A numeric answer and how many attempts it took.
#[derive(Debug, Clone, PartialEq)]
pub struct NumericAnswer {
    pub answer: IkAnswer,
    /// When no configuration meets the target: the closest one found (the least-squares
    /// best of the weighted errors, within the limits), with its residual. It is not a
    /// solution and is never among `answer.solutions`.
    pub closest: Option<IkSolution>,
    pub attempts: usize,
    /// Whether the time budget stopped the attempts early.
    pub budget_exhausted: bool,
}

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

/// Bounds a joint is clamped to (infinite for an unlimited one).
fn bounds(chain: &Chain, i: usize) -> (f64, f64) {
    chain.limits[i].unwrap_or((f64::NEG_INFINITY, f64::INFINITY))
}

/// The weight of the position error, in rad per m: `POSITION_SCALE / L` with `L` the sum
/// of the chain's constant offsets (a bound on its reach), so that an error across the arm
/// counts about as much as a turn of the tool whatever the robot's size. The weight only
/// shapes the descent; convergence is tested on the unweighted errors.
const POSITION_SCALE: f64 = 3.0;

/// A descent whose squared (weighted) error has not dropped below `STALL_FACTOR` times what
/// it was `STALL_WINDOW` steps before is stuck (against a limit, in a local minimum): a
/// fresh start is cheaper. A descent near a solution converges quadratically and passes
/// easily; one near a singular solution converges linearly but still steadily.
const STALL_WINDOW: usize = 4;
const STALL_FACTOR: f64 = 0.75;

/// Damping `λ = μ·‖e‖² + BIAS` (Sugihara's rule, with the LM factor `μ` adapted by
/// Nielsen's gain-ratio rule) while `‖e‖² > POLISH`; below, the bias goes and the steps
/// are Gauss–Newton's (damped by `μ·‖e‖²` only), converging quadratically to the tolerance.
const BIAS: f64 = 1e-6;
const POLISH: f64 = 1e-8;
/// The damping floor: keeps the normal equations positive definite at a singularity.
const FLOOR: f64 = 1e-12;
/// `μ` at the start of every attempt, and its floor.
const MU_START: f64 = 0.1;
const MU_MIN: f64 = 1e-6;
/// Steps retried with more damping before an attempt gives up.
const RETRIES: usize = 8;

/// A configuration with what a step needs there: the weighted error `[w·e_p; e_r]`
/// (`e_r = 0` when the orientation is free), the unweighted norms, and the base-frame
/// Jacobian's columns with their linear rows weighted alike.
struct Point {
    q: Vec<f64>,
    columns: Vec<[f64; 6]>,
    e: [f64; 6],
    /// `‖e‖²` of the weighted error.
    squared: f64,
    position: f64,
    rotation: f64,
}

impl Point {
    fn new(n: usize) -> Point {
        Point {
            q: vec![0.0; n],
            columns: vec![[0.0; 6]; n],
            e: [0.0; 6],
            squared: 0.0,
            position: 0.0,
            rotation: 0.0,
        }
    }
}

/// What a descent aims at.
struct Goal<'a> {
    chain: &'a Chain,
    target: &'a IsometryMatrix3<f64>,
    options: &'a NumericOptions,
    /// The position error's weight (see [`POSITION_SCALE`]) and the rotation error's.
    weight: f64,
    rotation_weight: f64,
}

impl Goal<'_> {
    /// Fills `point`'s error and Jacobian from its `q`: one sweep down the chain.
    fn evaluate(&self, point: &mut Point) {
        let pose = tip_pose_and_jacobian(self.chain, &point.q, &mut point.columns);
        let ep = self.target.translation.vector - pose.translation.vector;
        let (w, wr) = (self.weight, self.rotation_weight);
        let (er, rotation) = match &self.options.orientation {
            Orientation::Full => {
                let er = rotation_vector(&(self.target.rotation.matrix() * pose.rotation.matrix().transpose()));
                (er, er.norm())
            }
            Orientation::Free => (Vector3::zeros(), 0.0),
            Orientation::Axis { tool, direction } => {
                // The error is `d − u` with `u = R·tool`; a joint turning at ω moves u at ω × u.
                let u = pose.rotation * tool;
                for c in point.columns.iter_mut() {
                    let turned = Vector3::new(c[3], c[4], c[5]).cross(&u);
                    c[3..].copy_from_slice(turned.as_slice());
                }
                (direction - u, u.cross(direction).norm().atan2(u.dot(direction)))
            }
        };
        point.e = [w * ep.x, w * ep.y, w * ep.z, wr * er.x, wr * er.y, wr * er.z];
        for c in point.columns.iter_mut() {
            for v in &mut c[..3] {
                *v *= w;
            }
            for v in &mut c[3..] {
                *v *= wr;
            }
        }
        point.position = ep.norm();
        point.rotation = rotation;
        point.squared = point.e.iter().map(|v| v * v).sum();
    }

    fn converged(&self, point: &Point) -> bool {
        point.position <= self.options.tolerance && point.rotation <= self.options.tolerance
    }
}

/// A Cholesky factorisation `a = L·Lᵀ` of a symmetric positive definite `K×K` matrix (the
/// leading block of a 6×6 array), with the reciprocals of `L`'s diagonal.
struct Cholesky<const K: usize> {
    l: [[f64; 6]; 6],
    inverse_diagonal: [f64; K],
}

impl<const K: usize> Cholesky<K> {
    /// Factors the leading `K×K` block of `a` (only its lower triangle is read); `None` when
    /// it is not numerically positive definite.
    fn new(a: &[[f64; 6]; 6]) -> Option<Self> {
        let mut l = *a;
        let mut inverse_diagonal = [0.0; K];
        for j in 0..K {
            let mut d = l[j][j];
            for v in &l[j][..j] {
                d -= v * v;
            }
            // Not positive (or NaN): not positive definite.
            if d.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
                return None;
            }
            let inverse = 1.0 / d.sqrt();
            inverse_diagonal[j] = inverse;
            for i in j + 1..K {
                let mut s = l[i][j];
                for (a, b) in l[i][..j].iter().zip(&l[j][..j]) {
                    s -= a * b;
                }
                l[i][j] = s * inverse;
            }
        }
        Some(Cholesky { l, inverse_diagonal })
    }

    /// Solves `L·Lᵀ·x = b` in place.
    fn solve(&self, b: &mut [f64; 6]) {
        let l = &self.l;
        for i in 0..K {
            let mut s = b[i];
            for p in 0..i {
                s -= l[i][p] * b[p];
            }
            b[i] = s * self.inverse_diagonal[i];
        }
        for i in (0..K).rev() {
            let mut s = b[i];
            for p in i + 1..K {
                s -= l[p][i] * b[p];
            }
            b[i] = s * self.inverse_diagonal[i];
        }
    }
}

/// Solves `a·x = b` for the symmetric positive definite leading `k×k` block of `a` (lower
/// triangle read), `k ≤ 6`, by a Cholesky factorisation of that fixed size; `b` becomes `x`.
/// `false` when the block is not numerically positive definite.
fn solve_spd(a: &[[f64; 6]; 6], k: usize, b: &mut [f64; 6]) -> bool {
    fn solve<const K: usize>(a: &[[f64; 6]; 6], b: &mut [f64; 6]) -> bool {
        Cholesky::<K>::new(a).map(|c| c.solve(b)).is_some()
    }
    match k {
        0 => true,
        1 => solve::<1>(a, b),
        2 => solve::<2>(a, b),
        3 => solve::<3>(a, b),
        4 => solve::<4>(a, b),
        5 => solve::<5>(a, b),
        6 => solve::<6>(a, b),
        _ => unreachable!("the normal equations are at most 6×6"),
    }
}

/// One solve's problem and buffers, reused by every step of every attempt: a step allocates
/// nothing.
struct Descent<'a> {
    goal: Goal<'a>,
    /// Error rows that count: 6, or 3 when the orientation is free.
    rows: usize,
    /// Whether a descent that stops making progress is abandoned (for a fresh start); off
    /// when polishing the closest configuration to a target no configuration meets.
    give_up_on_stall: bool,
    lower: Vec<f64>,
    upper: Vec<f64>,
    /// The current configuration, and the one a step tries.
    at: Point,
    trial: Point,
    dq: Vec<f64>,
    /// The joints a step moves freely (the others are held at a limit).
    free: Vec<bool>,
}

impl<'a> Descent<'a> {
    fn new(chain: &'a Chain, target: &'a IsometryMatrix3<f64>, options: &'a NumericOptions) -> Descent<'a> {
        let n = chain.dof();
        let (lower, upper) = (0..n).map(|i| bounds(chain, i)).unzip();
        let length: f64 = chain.steps.iter().map(|s| s.pre.translation.vector.norm()).sum::<f64>()
            + chain.tail.translation.vector.norm();
        // The search uses the default weights, which its damping and stall tests are tuned
        // for; the request's weights only choose and refine the closest configuration.
        let (weight, rotation_weight) = if length > 1e-9 {
            (POSITION_SCALE / length, 1.0)
        } else {
            (1.0, 1.0)
        };
        Descent {
            goal: Goal {
                chain,
                target,
                options,
                weight,
                rotation_weight,
            },
            rows: if options.orientation == Orientation::Free { 3 } else { 6 },
            give_up_on_stall: true,
            lower,
            upper,
            at: Point::new(n),
            trial: Point::new(n),
            dq: vec![0.0; n],
            free: vec![true; n],
        }
    }

    /// The damped least-squares step at `self.at` for damping `lambda`, kept within the
    /// limits: a joint the step would take past a limit goes to the limit and is held there
    /// while the other joints are solved again for what it leaves of the error (so the step
    /// is not lost to clamping, as when a solution lies near a limit). `false` when the
    /// normal equations cannot be solved.
    fn step(&mut self, lambda: f64) -> bool {
        let n = self.dq.len();
        self.free.fill(true);
        let mut e = self.at.e;
        for _ in 0..=n {
            if !self.free_step(lambda, &e) {
                return false;
            }
            let mut held = false;
            for i in 0..n {
                if !self.free[i] {
                    continue;
                }
                let q = self.at.q[i];
                let next = (q + self.dq[i]).clamp(self.lower[i], self.upper[i]);
                if next != q + self.dq[i] {
                    self.dq[i] = next - q;
                    self.free[i] = false;
                    held = true;
                    let c = &self.at.columns[i];
                    for r in 0..self.rows {
                        e[r] -= c[r] * self.dq[i];
                    }
                }
            }
            if !held {
                break;
            }
        }
        self.dq.iter().all(|d| d.is_finite())
    }

    /// The damped least-squares step of the free joints toward `e`: `dq = Jᵀ(JJᵀ + λI)⁻¹e`,
    /// or `(JᵀJ + λI)⁻¹Jᵀe` when fewer joints are free than there are error rows, so the
    /// system solved is never larger than 6×6 whatever the number of joints.
    fn free_step(&mut self, lambda: f64, e: &[f64; 6]) -> bool {
        if self.rows == 6 {
            self.free_step_rows::<6>(lambda, e)
        } else {
            self.free_step_rows::<3>(lambda, e)
        }
    }

    /// [`Descent::free_step`] for `M` error rows.
    fn free_step_rows<const M: usize>(&mut self, lambda: f64, e: &[f64; 6]) -> bool {
        let columns = &self.at.columns;
        let mut a = [[0.0; 6]; 6];
        let mut b = [0.0; 6];
        let k = self.free.iter().filter(|f| **f).count();
        if k >= M {
            for (c, _) in columns.iter().zip(&self.free).filter(|(_, f)| **f) {
                for r in 0..M {
                    for s in 0..=r {
                        a[r][s] += c[r] * c[s];
                    }
                }
            }
            for (r, row) in a.iter_mut().enumerate().take(M) {
                row[r] += lambda;
            }
            b[..M].copy_from_slice(&e[..M]);
            if !solve_spd(&a, M, &mut b) {
                return false;
            }
            for ((d, c), f) in self.dq.iter_mut().zip(columns).zip(&self.free) {
                if *f {
                    let mut sum = 0.0;
                    for r in 0..M {
                        sum += c[r] * b[r];
                    }
                    *d = sum;
                }
            }
        } else {
            let mut free = [0usize; 6];
            for (slot, (i, _)) in free.iter_mut().zip(self.free.iter().enumerate().filter(|(_, f)| **f)) {
                *slot = i;
            }
            for (x, &i) in free[..k].iter().enumerate() {
                let ci = &columns[i];
                for (y, &j) in free[..=x].iter().enumerate() {
                    let cj = &columns[j];
                    let mut sum = 0.0;
                    for r in 0..M {
                        sum += ci[r] * cj[r];
                    }
                    a[x][y] = sum;
                }
                a[x][x] += lambda;
                let mut sum = 0.0;
                for r in 0..M {
                    sum += ci[r] * e[r];
                }
                b[x] = sum;
            }
            if !solve_spd(&a, k, &mut b) {
                return false;
            }
            for (x, &i) in free[..k].iter().enumerate() {
                self.dq[i] = b[x];
            }
        }
        true
    }

    /// `‖e‖²` that the linear model predicts the step `self.dq` removes: `‖e‖² − ‖e − J·dq‖²`.
    fn predicted_reduction(&self) -> f64 {
        let mut rest = self.at.e;
        for (c, d) in self.at.columns.iter().zip(&self.dq) {
            for r in 0..self.rows {
                rest[r] -= c[r] * d;
            }
        }
        self.at.squared - rest[..self.rows].iter().map(|v| v * v).sum::<f64>()
    }

    /// One damped-least-squares descent from `start`; whether it converged (to `self.at.q`).
    fn descend(&mut self, start: &[f64]) -> bool {
        for (i, (q, s)) in self.at.q.iter_mut().zip(start).enumerate() {
            *q = s.clamp(self.lower[i], self.upper[i]);
        }
        self.goal.evaluate(&mut self.at);
        let (mut mu, mut nu) = (MU_START, 2.0);
        // The squared error of the last STALL_WINDOW steps, by step number modulo the window.
        let mut history = [0.0; STALL_WINDOW];
        for iteration in 0..self.goal.options.max_iterations {
            if self.goal.converged(&self.at) {
                return true;
            }
            let past = &mut history[iteration % STALL_WINDOW];
            if self.give_up_on_stall && iteration >= STALL_WINDOW && self.at.squared > STALL_FACTOR * *past {
                return false;
            }
            *past = self.at.squared;
            let bias = if self.at.squared > POLISH { BIAS } else { 0.0 };
            let mut improved = false;
            for _ in 0..RETRIES {
                if self.step(mu * self.at.squared + bias + FLOOR) {
                    for i in 0..self.dq.len() {
                        self.trial.q[i] = (self.at.q[i] + self.dq[i]).clamp(self.lower[i], self.upper[i]);
                    }
                    self.goal.evaluate(&mut self.trial);
                    if self.trial.squared < self.at.squared {
                        // Nielsen's rule on the gain ratio ρ (actual over predicted reduction).
                        let predicted = self.predicted_reduction();
                        let rho = if predicted > 0.0 {
                            (self.at.squared - self.trial.squared) / predicted
                        } else {
                            1.0
                        };
                        let t = 2.0 * rho - 1.0;
                        mu = (mu * (1.0 - t * t * t).max(1.0 / 3.0)).max(MU_MIN);
                        nu = 2.0;
                        std::mem::swap(&mut self.at, &mut self.trial);
                        improved = true;
                        break;
                    }
                }
                mu *= nu;
                nu *= 2.0;
            }
            if !improved {
                break;
            }
        }
        self.goal.converged(&self.at)
    }
}

/// Why no configuration met the target, with the closest one's miss when there is one.
fn no_solution_reason(
    chain: &Chain,
    options: &NumericOptions,
    attempts: usize,
    budget_exhausted: bool,
    closest: Option<Residual>,
) -> String {
    let under_actuated = chain.dof() < options.orientation.conditions();
    let budget = if budget_exhausted {
        format!(
            ", when the time budget of {} ms ran out",
            options.time_budget.as_millis()
        )
    } else {
        String::new()
    };
    // Plain decimals for what a person reads, exponents for what is tiny.
    let amount = |v: f64, unit: &str| {
        if v == 0.0 || v >= 1e-3 {
            format!("{v:.4} {unit}")
        } else {
            format!("{v:.2e} {unit}")
        }
    };
    let closest = closest.map_or(String::new(), |r| {
        let miss = match options.orientation {
            Orientation::Free => amount(r.position_m, "m"),
            _ => format!("{} and {}", amount(r.position_m, "m"), amount(r.rotation_rad, "rad")),
        };
        format!("; the closest configuration found (`least_squares`) misses by {miss}")
    });
    if under_actuated {
        format!(
            "the chain has {}, fewer than the {} conditions of this target, so it cannot meet \
             every such target and no configuration within the joint limits met this one in {attempts} \
             attempts{budget}{closest}; a position alone (or a position and a tool axis, for 5 joints) can be met",
            super::degrees_of_freedom(chain.dof()),
            options.orientation.conditions()
        )
    } else {
        format!(
            "no configuration within the joint limits reached the target in {attempts} attempts{budget} \
             (tolerance {:.0e} m and rad): it may be out of reach, or reachable only outside the limits{closest}",
            options.tolerance
        )
    }
}

/// A seed for the restart generator from the target and the seed's bits.
fn generator_seed(target: &IsometryMatrix3<f64>, seed: &[f64]) -> u64 {
    let h = target.to_homogeneous();
    h.iter().chain(seed).fold(0xCBF2_9CE4_8422_2325u64, |acc, v| {
        (acc ^ v.to_bits()).wrapping_mul(0x0000_0100_0000_01B3)
    })
}

/// `q` with its unlimited rotational joints in (−π, π].
fn wrapped(chain: &Chain, mut q: Vec<f64>) -> Vec<f64> {
    for (i, v) in q.iter_mut().enumerate() {
        if chain.rotational[i] && chain.limits[i].is_none() {
            *v = wrap(*v);
        }
    }
    q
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
    let mut descent = Descent::new(chain, target, options);
    let mut start = seed.clone();
    // The lowest error (by the request's weights) of the attempts that did not converge, and where.
    let mut closest: Option<(f64, Vec<f64>)> = None;
    let user_weights = options
        .weights
        .unwrap_or((descent.goal.weight, descent.goal.rotation_weight));
    while attempts < options.attempts && found.len() < options.max_solutions {
        if attempts > 0 && started.elapsed() > options.time_budget {
            budget_exhausted = true;
            break;
        }
        if attempts > 0 {
            for (i, v) in start.iter_mut().enumerate() {
                let (lower, upper) = range(chain, i);
                *v = lower + (upper - lower) * rng.next_f64();
            }
        }
        attempts += 1;
        if !descent.descend(&start) {
            let (position, rotation) = (
                descent.at.position * user_weights.0,
                descent.at.rotation * user_weights.1,
            );
            let squared = position * position + rotation * rotation;
            if found.is_empty() && closest.as_ref().is_none_or(|(best, _)| squared < *best) {
                closest = Some((squared, descent.at.q.clone()));
            }
            continue;
        }
        let q = wrapped(chain, descent.at.q.clone());
        if !found.iter().any(|f| same(chain, f, &q)) {
            found.push(q);
        }
    }
    let distance = |q: &[f64]| -> f64 { q.iter().zip(&seed).map(|(a, b)| (a - b) * (a - b)).sum() };
    found.sort_by(|a, b| distance(a).total_cmp(&distance(b)));
    let residual_of = |q: &[f64]| {
        let pose = chain.tip_pose(q);
        Residual {
            position_m: (pose.translation.vector - target.translation.vector).norm(),
            rotation_rad: options.orientation.error(&pose.rotation, &target.rotation),
        }
    };
    let as_solution = |q: Vec<f64>| IkSolution {
        residual: Some(residual_of(&q)),
        q: q.into(),
        branch: None,
        within_limits: true,
        singular: None,
    };
    let mut solutions: SmallVec<[IkSolution; 8]> = found.into_iter().map(as_solution).collect();
    // No solution: descend from the closest end without giving up, to the least-squares
    // minimum near it (which may yet be a solution, when the descent had only slowed down).
    let closest = match closest {
        Some((_, q)) if solutions.is_empty() => {
            descent.give_up_on_stall = false;
            (descent.goal.weight, descent.goal.rotation_weight) = user_weights;
            let converged = descent.descend(&q);
            let q = wrapped(chain, descent.at.q.clone());
            if converged {
                solutions.push(as_solution(q));
                None
            } else {
                Some(as_solution(q))
            }
        }
        _ => None,
    };
    let reason = solutions.is_empty().then(|| {
        no_solution_reason(
            chain,
            options,
            attempts,
            budget_exhausted,
            closest.as_ref().and_then(|c| c.residual),
        )
    });
    NumericAnswer {
        answer: IkAnswer {
            solutions,
            reason,
            missing: Vec::new(),
        },
        closest,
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
    fn the_fixed_size_cholesky_solves_every_size_up_to_six() {
        let mut rng = SplitMix64(3);
        for k in 1..=6 {
            let m = nalgebra::DMatrix::from_fn(k, k + 2, |_, _| rng.next_f64() - 0.5);
            let spd = &m * m.transpose() + nalgebra::DMatrix::identity(k, k) * 1e-3;
            let rhs = nalgebra::DVector::from_fn(k, |_, _| rng.next_f64() - 0.5);
            let mut a = [[f64::NAN; 6]; 6];
            let mut b = [f64::NAN; 6];
            for r in 0..k {
                for c in 0..=r {
                    a[r][c] = spd[(r, c)];
                }
                b[r] = rhs[r];
            }
            assert!(solve_spd(&a, k, &mut b));
            let x = nalgebra::DVector::from_column_slice(&b[..k]);
            assert!((&spd * x - &rhs).norm() < 1e-12, "k = {k}");
        }
        let mut singular = [[0.0; 6]; 6];
        singular[0][0] = 1.0;
        assert!(!solve_spd(&singular, 2, &mut [1.0; 6]));
    }

    #[test]
    fn solutions_at_the_joint_limits_are_found() {
        // Every joint at a limit in turn (the others mid-range): clamping alone loses the
        // steps toward such a solution; holding the joint and solving the rest does not.
        let kin = load("tests/fixtures/panda.urdf");
        let chain = kin.chain(Some("panda_link0"), Some("panda_hand_tcp")).unwrap();
        let options = NumericOptions {
            max_solutions: 1,
            time_budget: Duration::from_secs(60),
            ..NumericOptions::default()
        };
        let mut rng = SplitMix64(5);
        for i in 0..chain.dof() {
            for end in [0, 1] {
                let mut q = random_q(&chain, &mut rng);
                let (lower, upper) = range(&chain, i);
                q[i] = if end == 0 { lower } else { upper };
                let target = chain.tip_pose(&q);
                let answer = solve(&chain, &target, None, &options).answer;
                assert_eq!(answer.solutions.len(), 1, "joint {i} at {}", q[i]);
                assert!(chain.outside_limits(&answer.solutions[0].q).next().is_none());
            }
        }
    }

    #[test]
    fn chains_of_more_than_seven_joints_are_solved() {
        // Talos from its base to the left wrist: 2 torso joints and a 7-joint arm.
        let kin = load("tests/fixtures/example-robot-data/robots/talos_data/robots/talos_reduced.urdf");
        let chain = kin.chain(Some("base_link"), Some("arm_left_7_link")).unwrap();
        assert_eq!(chain.dof(), 9);
        let options = NumericOptions {
            max_solutions: 1,
            time_budget: Duration::from_secs(60),
            ..NumericOptions::default()
        };
        let mut rng = SplitMix64(13);
        for _ in 0..50 {
            let q = random_q(&chain, &mut rng);
            let target = chain.tip_pose(&q);
            let answer = solve(&chain, &target, None, &options).answer;
            assert_eq!(answer.solutions.len(), 1, "{q:?}");
            let r = answer.solutions[0].residual.unwrap();
            assert!(r.position_m <= 1e-9 && r.rotation_rad <= 1e-9, "{r:?}");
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
            orientation: Orientation::Free,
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

    #[test]
    fn a_position_and_a_tool_axis_are_met_with_the_roll_free() {
        // SO-100 (5 joints) and UR5 (6): the tool's z axis along a direction reached at some q.
        for (file, tip) in [
            (
                "tests/fixtures/example-robot-data/robots/so_arm_description/urdf/so100.urdf",
                "gripper",
            ),
            ("tests/fixtures/ur5_robot.urdf", "tool0"),
        ] {
            let kin = load(file);
            let chain = kin.chain(None, Some(tip)).unwrap();
            let tool = Vector3::z();
            let mut rng = SplitMix64(5);
            for _ in 0..30 {
                let q = random_q(&chain, &mut rng);
                let pose = chain.tip_pose(&q);
                let direction = pose.rotation * tool;
                // A target orientation unrelated to the pose: only its position and the axis count.
                let target = IsometryMatrix3::from_parts(
                    pose.translation,
                    nalgebra::Rotation3::from_euler_angles(0.3, 1.0, -2.0),
                );
                let options = NumericOptions {
                    orientation: Orientation::Axis { tool, direction },
                    max_solutions: 3,
                    time_budget: Duration::from_secs(60),
                    ..NumericOptions::default()
                };
                let answer = solve(&chain, &target, None, &options);
                assert!(
                    !answer.answer.solutions.is_empty(),
                    "{file}: {q:?}: {:?}",
                    answer.answer.reason
                );
                for s in &answer.answer.solutions {
                    let reached = chain.tip_pose(&s.q);
                    assert!((reached.translation.vector - pose.translation.vector).norm() <= 1e-9);
                    let axis = reached.rotation * tool;
                    assert!(
                        axis.cross(&direction).norm() <= 1e-9 && axis.dot(&direction) > 0.0,
                        "{file}: {axis} vs {direction}"
                    );
                    assert!(s.residual.unwrap().rotation_rad <= 1e-9);
                }
            }
        }
    }

    #[test]
    fn a_full_pose_a_five_joint_arm_cannot_meet_gets_the_least_squares_best() {
        let kin = load("tests/fixtures/example-robot-data/robots/so_arm_description/urdf/so100.urdf");
        let chain = kin.chain(None, Some("gripper")).unwrap();
        let q = [0.3, -0.5, 0.8, 0.4, -0.2];
        let reached = chain.tip_pose(&q);
        // The reached pose, turned by 0.2 rad about its own x axis: a roll five joints lack.
        let target = reached * nalgebra::Rotation3::from_axis_angle(&Vector3::x_axis(), 0.2);
        let solve_with = |weights| {
            let options = NumericOptions {
                weights,
                time_budget: Duration::from_secs(60),
                ..NumericOptions::default()
            };
            solve(&chain, &target, None, &options)
        };
        let answer = solve_with(None);
        assert!(answer.answer.solutions.is_empty());
        let reason = answer.answer.reason.as_deref().unwrap();
        assert!(
            reason.contains("5 degrees of freedom") && reason.contains("least_squares"),
            "{reason}"
        );
        let closest = answer.closest.as_ref().expect("the least-squares best");
        let r = closest.residual.unwrap();
        assert!(r.position_m > 0.0 || r.rotation_rad > 0.0);
        // No worse, in the weighted sense, than q itself (position exact, rotation off by 0.2).
        assert!(r.rotation_rad <= 0.2 + 1e-9, "{r:?}");
        assert!(chain
            .tip_pose(&closest.q)
            .translation
            .vector
            .iter()
            .all(|v| v.is_finite()));
        // Weights trade position for rotation: heavy position weight, smaller position error.
        let position_first = solve_with(Some((1000.0, 1.0))).closest.unwrap().residual.unwrap();
        let rotation_first = solve_with(Some((1.0, 1000.0))).closest.unwrap().residual.unwrap();
        assert!(
            position_first.position_m < rotation_first.position_m,
            "{position_first:?} vs {rotation_first:?}"
        );
        assert!(
            position_first.rotation_rad > rotation_first.rotation_rad,
            "{position_first:?} vs {rotation_first:?}"
        );
        // Deterministic like every answer.
        assert_eq!(solve_with(None), answer);
    }
}
