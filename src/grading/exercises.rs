//! Reproducible exercise sets: the same robot, kind, seed and categories give the same
//! exercises, bit for bit, on every machine (a SplitMix64 stream and IEEE arithmetic only;
//! no platform functions decide a value).
//!
//! Categories:
//! - `generic`: joint values uniform within the limits (±π where unlimited, ±1 m for
//!   unlimited prismatic joints), kept 10% away from each limit;
//! - `boundary`: generic, with one joint exactly at one of its limits;
//! - `singular`: generic, with the wrist joint (the fifth of a 6-joint chain) at 0, where
//!   the axes of joints 4 and 6 line up on the usual industrial and UR-style arms;
//! - `near_singular`: the same joint at ±1e-3 rad;
//! - `unreachable` (IK only): a generic pose moved to twice the chain's reach.

use nalgebra::IsometryMatrix3;

use crate::kinematics::Chain;

/// An exercise category.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Category {
    Generic,
    NearSingular,
    Singular,
    Unreachable,
    Boundary,
}

impl Category {
    /// The wire name.
    pub fn as_str(self) -> &'static str {
        match self {
            Category::Generic => "generic",
            Category::NearSingular => "near_singular",
            Category::Singular => "singular",
            Category::Unreachable => "unreachable",
            Category::Boundary => "boundary",
        }
    }

    /// The category a wire name names.
    pub fn parse(name: &str) -> Option<Category> {
        [
            Category::Generic,
            Category::NearSingular,
            Category::Singular,
            Category::Unreachable,
            Category::Boundary,
        ]
        .into_iter()
        .find(|c| c.as_str() == name)
    }
}

/// SplitMix64 (Steele, Lea, Flood 2014): a fixed, portable stream.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1), 53 bits.
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// One exercise's question.
#[derive(Debug, Clone, PartialEq)]
pub struct Question {
    /// Its stable id: the kind, the seed and its position in the set.
    pub id: String,
    pub category: Category,
    /// Joint values (rad or m).
    pub q: Vec<f64>,
    /// Joint velocities and accelerations (for dynamics exercises).
    pub qd: Vec<f64>,
    pub qdd: Vec<f64>,
    /// The IK target (for IK exercises): the pose of `q`, or a pose out of reach.
    pub target: Option<IsometryMatrix3<f64>>,
}

/// An upper bound on the chain's reach from the base (m): the lengths of its constant
/// transforms and the prismatic travel.
fn reach(chain: &Chain) -> f64 {
    let lengths: f64 =
        chain.steps.iter().map(|s| s.pre.translation.vector.norm()).sum::<f64>() + chain.tail.translation.vector.norm();
    let travel: f64 = chain
        .limits
        .iter()
        .zip(&chain.rotational)
        .filter(|(_, &r)| !r)
        .map(|(l, _)| l.map_or(1.0, |(lo, hi)| lo.abs().max(hi.abs())))
        .sum();
    lengths + travel
}

/// `count` questions for `kind` (`"fk"`, `"ik"` or `"id"`) from `seed`, cycling through
/// `categories` in order.
pub fn generate(chain: &Chain, kind: &str, seed: u64, count: usize, categories: &[Category]) -> Vec<Question> {
    let n = chain.dof();
    // One stream per (kind, seed): the same set whatever else the server serves.
    let salt = kind
        .bytes()
        .fold(0u64, |h, b| h.wrapping_mul(131).wrapping_add(u64::from(b)));
    let mut rng = SplitMix64(seed ^ salt.rotate_left(17));
    let range = |i: usize| match chain.limits[i] {
        Some(limits) => limits,
        None if chain.rotational[i] => (-std::f64::consts::PI, std::f64::consts::PI),
        None => (-1.0, 1.0),
    };
    (0..count)
        .map(|index| {
            let category = categories[index % categories.len()];
            let mut q: Vec<f64> = (0..n)
                .map(|i| {
                    let (lo, hi) = range(i);
                    let t = 0.1 + 0.8 * rng.unit();
                    if (hi - lo).is_finite() {
                        lo + (hi - lo) * t
                    } else {
                        // Limits beyond ±f64::MAX / 2: their span overflows, each term does not.
                        lo * (1.0 - t) + hi * t
                    }
                })
                .collect();
            let pick = rng.unit();
            let wrist = (n == 6 && chain.rotational[4]).then_some(4);
            match category {
                Category::Boundary if n > 0 => {
                    let i = ((pick * n as f64) as usize).min(n - 1);
                    let (lo, hi) = range(i);
                    q[i] = if (pick * n as f64 - i as f64) < 0.5 { lo } else { hi };
                }
                Category::Singular => {
                    if let Some(w) = wrist {
                        q[w] = 0.0;
                    }
                }
                Category::NearSingular => {
                    if let Some(w) = wrist {
                        q[w] = if pick < 0.5 { -1e-3 } else { 1e-3 };
                    }
                }
                _ => {}
            }
            let qd: Vec<f64> = (0..n).map(|_| 4.0 * rng.unit() - 2.0).collect();
            let qdd: Vec<f64> = (0..n).map(|_| 10.0 * rng.unit() - 5.0).collect();
            let target = (kind == "ik").then(|| {
                let mut pose = chain.tip_pose(&q);
                if category == Category::Unreachable {
                    let p = pose.translation.vector;
                    let norm = p.norm();
                    let direction = if norm > 1e-9 { p / norm } else { nalgebra::Vector3::x() };
                    pose.translation.vector = direction * (2.0 * reach(chain));
                }
                pose
            });
            Question {
                id: format!("{kind}-{seed}-{index:04}"),
                category,
                q,
                qd,
                qdd,
                target,
            }
        })
        .collect()
}
