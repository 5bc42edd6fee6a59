//! Kinematics on a validated [`Robot`]: chains, forward and inverse kinematics.
//!
//! Notation: `q` is a joint configuration (rad for rotational joints, m for prismatic
//! ones) ordered from base to tip along a [`Chain`]; `T_a_b` is the pose of frame `b` in
//! frame `a` as an [`nalgebra::IsometryMatrix3`].
//!
//! A [`Chain`] is geometry and the mass each joint carries ([`bodies`]). A [`PreparedChain`]
//! adds what is detected from it once (the IK solver); [`RobotKinematics`] keeps a robot's
//! default chain, and every other chain lives in the one byte-bounded [`ChainCache`].

pub mod bodies;
pub mod cache;
pub mod chain;
#[cfg(test)]
mod fixtures_tests;
pub mod fk;
pub mod geometry;
pub mod ik;
pub mod jacobian;
pub mod prepared;
#[cfg(test)]
pub(crate) mod testing;

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use thiserror::Error;

pub use cache::ChainCache;
pub use chain::Chain;
pub use prepared::PreparedChain;

use crate::model::{JointKind, LinkId, Robot};

/// Why a kinematic request cannot be answered for this robot.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum KinematicsError {
    /// No link of that name for the chain's `end` (`base` or `tip`); `candidates` are links
    /// the client may have meant.
    #[error("{end}: no link named '{name}'{}", candidates_hint(candidates))]
    UnknownLink {
        end: &'static str,
        name: String,
        candidates: Vec<String>,
    },
    /// The base is below the tip's path by a moving joint.
    #[error(
        "link '{base}' is not above '{tip}': the path from '{base}' to '{tip}' goes up through moving joint '{joint}'"
    )]
    BaseNotAbove { base: String, tip: String, joint: String },
    /// The chain crosses a joint with more than one degree of freedom.
    #[error("the chain crosses {kind} joint '{joint}', which is not supported in a chain")]
    UnsupportedJoint { joint: String, kind: &'static str },
    /// The links are not connected (never happens for a validated tree).
    #[error("the links are not connected")]
    Disconnected,
    /// `q` has the wrong length.
    #[error("expected {}, got {got}", joint_values(*expected))]
    DimensionMismatch { expected: usize, got: usize },
    /// `q` (or a seed) has a non-finite entry.
    #[error("joint value {index} is not a finite number")]
    NonFinite { index: usize },
    /// The seed has the wrong length.
    #[error("the seed must have {}, got {got}", joint_values(*expected))]
    SeedMismatch { expected: usize, got: usize },
    /// The target pose is not a rigid transform.
    #[error("invalid target: {0}")]
    InvalidTarget(String),
    /// No closed-form solver applies to this chain; `alternatives` are tips of the same robot
    /// whose chains have one.
    #[error(
        "no analytic IK solver applies to this chain: {reason}{}",
        alternatives_hint(alternatives)
    )]
    NoAnalyticSolver { reason: String, alternatives: Vec<String> },
}

/// "1 joint value", "6 joint values".
fn joint_values(n: usize) -> String {
    format!("{n} joint value{}", if n == 1 { "" } else { "s" })
}

/// Links a client probably meant, and the standard places to look for the rest.
fn candidates_hint(candidates: &[String]) -> String {
    if candidates.is_empty() {
        String::new()
    } else {
        format!("; candidates: {}", candidates.join(", "))
    }
}

fn alternatives_hint(alternatives: &[String]) -> String {
    if alternatives.is_empty() {
        String::new()
    } else {
        format!(
            "; these tips of the same robot have a closed form: {} (send \"tip\")",
            alternatives.join(", ")
        )
    }
}

/// Names of REP 199 tool frames, most preferred first; `*_tcp` and `tcp` come after them.
const TOOL_FRAMES: [&str; 2] = ["tool0", "flange"];

/// Source of [`RobotKinematics::key`].
static NEXT_KEY: AtomicU64 = AtomicU64::new(1);

/// What `POST /ik` does for the chain to a candidate tip (see [`RobotKinematics::ik_method_to`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TipIk {
    /// `"analytic"`, `"numeric"`, or `None` for a chain without joints.
    pub method: Option<&'static str>,
    /// The closed form's family, when one applies.
    pub family: Option<&'static str>,
    /// Why no closed form applies, when none does.
    pub reason: Option<String>,
}

/// A robot with what every request on it needs: its default chain (built at load), the
/// degrees of freedom from the root to each link, and a key for the shared [`ChainCache`].
/// Immutable; costs O(links) memory whatever the tree's shape.
#[derive(Debug)]
pub struct RobotKinematics {
    robot: Arc<Robot>,
    key: u64,
    default_tip: LinkId,
    default_chain: Result<Arc<PreparedChain>, KinematicsError>,
    /// Number of independent moving joints from the root to each link.
    depth_dof: Vec<usize>,
}

impl RobotKinematics {
    /// Prepares `robot`: its default tip (see [`default_tip`]) and chain.
    pub fn new(robot: Robot) -> Self {
        let robot = Arc::new(robot);
        let mut depth_dof = vec![0usize; robot.links.len()];
        for &j in robot.joints_top_down() {
            let joint = &robot.joints[j];
            depth_dof[joint.child] = depth_dof[joint.parent] + usize::from(independent(joint));
        }
        let default_tip = default_tip(&robot, &depth_dof);
        let default_chain =
            Chain::between(&robot, robot.root, default_tip).map(|c| Arc::new(PreparedChain::new(c, &robot)));
        RobotKinematics {
            robot,
            key: NEXT_KEY.fetch_add(1, Ordering::Relaxed),
            default_tip,
            default_chain,
            depth_dof,
        }
    }

    /// The validated robot.
    pub fn robot(&self) -> &Arc<Robot> {
        &self.robot
    }

    /// A key unique to this robot in this process, for [`ChainCache`].
    pub fn key(&self) -> u64 {
        self.key
    }

    /// The default chain (root → [`default_tip`]), or why it cannot be built.
    pub fn default_chain(&self) -> Result<&Arc<PreparedChain>, &KinematicsError> {
        self.default_chain.as_ref()
    }

    /// The default tip link.
    pub fn default_tip(&self) -> LinkId {
        self.default_tip
    }

    /// Candidate tips with the independent moving joints from the root to each: the default
    /// tip first, then every leaf in document order.
    pub fn candidate_tips(&self) -> Vec<(LinkId, usize)> {
        std::iter::once(self.default_tip)
            .chain(self.robot.leaves().filter(|&l| l != self.default_tip))
            .map(|l| (l, self.depth_dof[l]))
            .collect()
    }

    fn find(&self, end: &'static str, name: &str) -> Result<LinkId, KinematicsError> {
        self.robot.link_id(name).ok_or_else(|| KinematicsError::UnknownLink {
            end,
            name: name.to_string(),
            candidates: self.similar_links(end, name),
        })
    }

    /// Up to 12 link names for an unknown one: those that match it ignoring case or contain
    /// it (or are contained in it), then the root (for a base) or the candidate tips.
    fn similar_links(&self, end: &str, name: &str) -> Vec<String> {
        let wanted = name.to_lowercase();
        let mut out: Vec<String> = Vec::new();
        let mut push = |n: &str| {
            if out.len() < 12 && !out.iter().any(|o| o == n) {
                out.push(n.to_string());
            }
        };
        if !wanted.is_empty() {
            for link in &self.robot.links {
                let lower = link.name.to_lowercase();
                if lower.contains(&wanted) || wanted.contains(&lower) {
                    push(&link.name);
                }
            }
        }
        if end == "base" {
            push(&self.robot.links[self.robot.root].name);
        } else {
            for (l, _) in self.candidate_tips() {
                push(&self.robot.links[l].name);
            }
        }
        out
    }

    /// Resolves link names to the ends of a chain; an omitted base is the root, an omitted
    /// tip the default tip.
    pub fn ends(&self, base: Option<&str>, tip: Option<&str>) -> Result<(LinkId, LinkId), KinematicsError> {
        let base = match base {
            Some(name) => self.find("base", name)?,
            None => self.robot.root,
        };
        let tip = match tip {
            Some(name) => self.find("tip", name)?,
            None => self.default_tip,
        };
        Ok((base, tip))
    }

    /// The chain between two named links (see [`RobotKinematics::ends`]), built now and not
    /// cached: for library use and tests. Requests go through [`RobotKinematics::chain_in`].
    pub fn chain(&self, base: Option<&str>, tip: Option<&str>) -> Result<Arc<PreparedChain>, KinematicsError> {
        let (base, tip) = self.ends(base, tip)?;
        self.chain_between(base, tip, None)
    }

    /// The chain between two named links: the default chain, or one from `cache` (built
    /// and cached on a miss).
    pub fn chain_in(
        &self,
        cache: &ChainCache,
        base: Option<&str>,
        tip: Option<&str>,
    ) -> Result<Arc<PreparedChain>, KinematicsError> {
        let (base, tip) = self.ends(base, tip)?;
        self.chain_between(base, tip, Some(cache))
    }

    /// The chain between two links, from the default chain, `cache` or built now.
    pub fn chain_between(
        &self,
        base: LinkId,
        tip: LinkId,
        cache: Option<&ChainCache>,
    ) -> Result<Arc<PreparedChain>, KinematicsError> {
        if base == self.robot.root && tip == self.default_tip {
            return self.default_chain.clone();
        }
        let build = || Chain::between(&self.robot, base, tip).map(|c| PreparedChain::new(c, &self.robot));
        match cache {
            Some(cache) => cache.get_or_build((self.key, base, tip), build),
            None => build().map(Arc::new),
        }
    }

    /// The IK method `auto` picks for the chain from the root to `link` (`analytic` where a
    /// closed form applies, else `numeric`; `None` for a chain without joints), and why: the
    /// closed form's family, or why no closed form applies. Only 6-DOF chains can have a
    /// closed form, so others are not even built.
    pub fn ik_method_to(&self, link: LinkId, cache: &ChainCache) -> TipIk {
        let numeric = |reason: String| TipIk {
            method: Some(ik::numeric::METHOD),
            family: None,
            reason: Some(reason),
        };
        match self.depth_dof[link] {
            0 => TipIk {
                method: None,
                family: None,
                reason: Some("the chain has no moving joints".into()),
            },
            6 => match self.chain_between(self.robot.root, link, Some(cache)) {
                Ok(chain) => match chain.ik() {
                    ik::Solver::None { reason } => numeric(reason.clone()),
                    solver => TipIk {
                        method: solver.method(),
                        family: solver.family(),
                        reason: None,
                    },
                },
                Err(e) => TipIk {
                    method: None,
                    family: None,
                    reason: Some(e.to_string()),
                },
            },
            dof => numeric(format!(
                "the chain has {}; the closed forms need 6 revolute joints",
                ik::degrees_of_freedom(dof)
            )),
        }
    }

    /// Links that end a chain from `base` with a closed-form solver: the candidate tips that
    /// have one, and the last 6-DOF link on the way to `tip` (e.g. the flange before a
    /// gripper joint). At most 8 names.
    pub fn closed_form_tips(&self, base: LinkId, tip: LinkId, cache: &ChainCache) -> Vec<String> {
        let mut links: Vec<LinkId> = self.candidate_tips().into_iter().map(|(l, _)| l).collect();
        let mut link = tip;
        while let Some(j) = self.robot.links[link].parent_joint {
            if self.depth_dof[link] == 6 {
                links.push(link);
                break;
            }
            link = self.robot.joints[j].parent;
        }
        let mut out = Vec::new();
        for l in links {
            let name = &self.robot.links[l].name;
            if out.len() >= 8 || l == tip || out.contains(name) {
                continue;
            }
            let Ok(chain) = self.chain_between(base, l, Some(cache)) else {
                continue;
            };
            if chain.dof() == 6 && chain.ik().method().is_some() {
                out.push(name.clone());
            }
        }
        out
    }

    /// Approximate memory held for this robot (the model and the default chain), in bytes.
    pub fn size_bytes(&self) -> usize {
        self.robot.size_bytes()
            + self.depth_dof.capacity() * std::mem::size_of::<usize>()
            + self.default_chain.as_ref().map_or(0, |c| c.size_bytes())
    }
}

/// Whether a joint is an entry of `q` in a chain through it.
fn independent(joint: &crate::model::Joint) -> bool {
    joint.kind.is_single_dof() && joint.mimic.is_none()
}

/// The default tip: the end of the arm, not a finger.
///
/// 1. The leaf with the most independent moving joints from the root (first in document
///    order on ties) gives the main path.
/// 2. If a gripper or hand ends that path, the arm ends where it is mounted: the deepest
///    link `L` on the path with at least 3 degrees of freedom above it and some below it,
///    where either 1 or 2 are below (a gripper's fingers) and `L` is attached by a fixed
///    joint (a gripper mount) or has two or more children that move (fingers branching), or
///    `L` has three or more children that move (a hand's palm).
/// 3. Among the links rigidly attached to that end (through fixed joints, up or down), a
///    REP 199 tool frame is preferred: `tool0`, then `flange`, then a `*_tcp` or `tcp`.
pub fn default_tip(robot: &Robot, depth_dof: &[usize]) -> LinkId {
    let mut leaf = robot.root;
    let mut best_dof = None;
    for l in robot.leaves() {
        if best_dof.is_none_or(|d| depth_dof[l] > d) {
            leaf = l;
            best_dof = Some(depth_dof[l]);
        }
    }
    let total = depth_dof[leaf];
    let mut end = leaf;
    let mut link = leaf;
    while let Some(j) = robot.links[link].parent_joint {
        let (above, below) = (depth_dof[link], total - depth_dof[link]);
        if below >= 1 && above >= 3 {
            let mounted = robot.joints[j].kind == JointKind::Fixed;
            let moving_children = robot.links[link]
                .child_joints
                .iter()
                .filter(|&&c| robot.joints[c].kind.is_single_dof())
                .count();
            let gripper = below <= 2 && (mounted || moving_children >= 2);
            let hand = moving_children >= 3;
            if gripper || hand {
                end = link;
                break;
            }
        }
        link = robot.joints[j].parent;
    }
    preferred_tool_frame(robot, end).unwrap_or(end)
}

/// The REP 199 tool frame rigidly attached to `link`, if there is one.
fn preferred_tool_frame(robot: &Robot, link: LinkId) -> Option<LinkId> {
    // Up to the top of the rigid group, then every link below it through fixed joints.
    let mut top = link;
    while let Some(j) = robot.links[top].parent_joint {
        if robot.joints[j].kind != JointKind::Fixed {
            break;
        }
        top = robot.joints[j].parent;
    }
    let mut group = vec![top];
    let mut i = 0;
    while i < group.len() {
        for &c in &robot.links[group[i]].child_joints {
            if robot.joints[c].kind == JointKind::Fixed {
                group.push(robot.joints[c].child);
            }
        }
        i += 1;
    }
    let rank = |l: &LinkId| {
        let name = robot.links[*l].name.to_ascii_lowercase();
        match TOOL_FRAMES.iter().position(|t| name == *t) {
            Some(i) => Some(i),
            None => (name == "tcp" || name.ends_with("_tcp")).then_some(TOOL_FRAMES.len()),
        }
    };
    group
        .iter()
        .filter_map(|l| rank(l).map(|r| (r, *l)))
        .min()
        .map(|(_, l)| l)
}
