//! Kinematics on a validated [`Robot`]: chains, forward kinematics.
//!
//! Notation: `q` is a joint configuration (rad for rotational joints, m for prismatic
//! ones) ordered from base to tip along a [`Chain`]; `T_a_b` is the pose of frame `b` in
//! frame `a` as an [`nalgebra::IsometryMatrix3`].

pub mod chain;
pub mod fk;
pub mod ik;

use std::collections::HashMap;
use std::sync::Arc;

use thiserror::Error;

pub use chain::Chain;

use crate::model::{LinkId, Robot};

/// Why a kinematic request cannot be answered for this robot.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum KinematicsError {
    /// No link of that name.
    #[error("no link named '{0}'")]
    UnknownLink(String),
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
    #[error("expected {expected} joint values, got {got}")]
    DimensionMismatch { expected: usize, got: usize },
    /// `q` (or a seed) has a non-finite entry.
    #[error("joint value {index} is not a finite number")]
    NonFinite { index: usize },
    /// The seed has the wrong length.
    #[error("the seed must have {expected} joint values, got {got}")]
    SeedMismatch { expected: usize, got: usize },
    /// The target pose is not a rigid transform.
    #[error("invalid target: {0}")]
    InvalidTarget(String),
    /// No closed-form solver applies to this chain.
    #[error("no analytic IK solver applies to this chain: {reason}")]
    NoAnalyticSolver { reason: String },
}

/// A robot with its precomputed chains: the default chain and one from the root to every
/// leaf. Immutable; other chains are built on request (callers may cache them).
#[derive(Debug)]
pub struct RobotKinematics {
    robot: Arc<Robot>,
    default_chain: Result<Arc<Chain>, KinematicsError>,
    /// Number of independent moving joints from the root to each link.
    depth_dof: Vec<usize>,
    chains: HashMap<(LinkId, LinkId), Arc<Chain>>,
}

impl RobotKinematics {
    /// Precomputes the chains of `robot`.
    pub fn new(robot: Robot) -> Self {
        let robot = Arc::new(robot);
        let mut depth_dof = vec![0usize; robot.links.len()];
        for &j in robot.joints_top_down() {
            let joint = &robot.joints[j];
            let moving = joint.kind.is_single_dof() && joint.mimic.is_none();
            depth_dof[joint.child] = depth_dof[joint.parent] + usize::from(moving);
        }
        let mut chains = HashMap::new();
        for leaf in robot.leaves() {
            if let Ok(chain) = Chain::between(&robot, robot.root, leaf) {
                chains.insert((robot.root, leaf), Arc::new(chain));
            }
        }
        let default_tip = default_tip(&robot, &depth_dof);
        let default_chain = match chains.get(&(robot.root, default_tip)) {
            Some(chain) => Ok(chain.clone()),
            None => Chain::between(&robot, robot.root, default_tip).map(Arc::new),
        };
        RobotKinematics {
            robot,
            default_chain,
            depth_dof,
            chains,
        }
    }

    /// The validated robot.
    pub fn robot(&self) -> &Arc<Robot> {
        &self.robot
    }

    /// The default chain: root → the leaf with the most moving joints (first in document
    /// order on ties), or why it cannot be built.
    pub fn default_chain(&self) -> Result<&Arc<Chain>, &KinematicsError> {
        self.default_chain.as_ref()
    }

    /// Leaves with the number of independent moving joints from the root, document order.
    pub fn candidate_tips(&self) -> Vec<(LinkId, usize)> {
        self.robot.leaves().map(|l| (l, self.depth_dof[l])).collect()
    }

    /// Resolves link names to the ends of a chain; an omitted base is the root, an omitted
    /// tip the default chain's tip.
    pub fn ends(&self, base: Option<&str>, tip: Option<&str>) -> Result<(LinkId, LinkId), KinematicsError> {
        let find = |name: &str| {
            self.robot
                .link_id(name)
                .ok_or_else(|| KinematicsError::UnknownLink(name.to_string()))
        };
        let base = match base {
            Some(name) => find(name)?,
            None => self.robot.root,
        };
        let tip = match tip {
            Some(name) => find(name)?,
            None => match &self.default_chain {
                Ok(chain) => chain.tip,
                Err(_) => default_tip(&self.robot, &self.depth_dof),
            },
        };
        Ok((base, tip))
    }

    /// The precomputed chain between these links, if there is one.
    pub fn precomputed(&self, base: LinkId, tip: LinkId) -> Option<&Arc<Chain>> {
        self.chains.get(&(base, tip))
    }

    /// The chain between two named links (see [`RobotKinematics::ends`]): precomputed, or
    /// built now.
    pub fn chain(&self, base: Option<&str>, tip: Option<&str>) -> Result<Arc<Chain>, KinematicsError> {
        let (base, tip) = self.ends(base, tip)?;
        match self.precomputed(base, tip) {
            Some(chain) => Ok(chain.clone()),
            None => Chain::between(&self.robot, base, tip).map(Arc::new),
        }
    }
}

fn default_tip(robot: &Robot, depth_dof: &[usize]) -> LinkId {
    let mut best = robot.root;
    let mut best_dof = None;
    for leaf in robot.leaves() {
        if best_dof.is_none_or(|d| depth_dof[leaf] > d) {
            best = leaf;
            best_dof = Some(depth_dof[leaf]);
        }
    }
    best
}
