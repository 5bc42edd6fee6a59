//! A chain with what requests on it need beside its geometry, each computed once: its names
//! (when it is built), its IK solver (on first use), and a memo its user keeps with it.
//! (What dynamics needs, the inertia each joint carries, is part of the chain itself,
//! computed when it is built: see [`super::bodies`].)
//!
//! [`Chain`] is geometry and mass and knows no solver; [`ik::Solver::detect`] chooses one from
//! that geometry. Keeping the choice here, beside the chain, means FK never pays for IK
//! detection and a new solver family never edits the chain.

use std::any::Any;
use std::ops::Deref;
use std::sync::{Arc, OnceLock};

use super::chain::Chain;
use super::ik::{self, three_parallel::DetectTolerances, Solver};
use crate::model::Robot;

/// The names of a chain's base and tip links and of its `q` joints (base to tip), shared:
/// every answer that reports them clones three reference counts, not a string per joint.
#[derive(Debug, Clone)]
pub struct ChainNames {
    /// The base link's name.
    pub base: Arc<str>,
    /// The tip link's name.
    pub tip: Arc<str>,
    /// The names of the joints of `q`, base to tip.
    pub joints: Arc<[Arc<str>]>,
}

impl ChainNames {
    /// The names of `chain`, a chain of `robot`.
    pub fn of(robot: &Robot, chain: &Chain) -> Self {
        ChainNames {
            base: robot.links[chain.base].name.as_str().into(),
            tip: robot.links[chain.tip].name.as_str().into(),
            joints: chain
                .joints
                .iter()
                .map(|&j| robot.joints[j].name.as_str().into())
                .collect(),
        }
    }

    /// The bytes of the names themselves.
    fn text_len(&self) -> usize {
        self.base.len() + self.tip.len() + self.joints.iter().map(|j| j.len()).sum::<usize>()
    }

    fn size_bytes(&self) -> usize {
        // Each `Arc<str>` holds two counts beside its bytes.
        let shared = |s: &str| 2 * std::mem::size_of::<usize>() + s.len();
        shared(&self.base)
            + shared(&self.tip)
            + 2 * std::mem::size_of::<usize>()
            + self
                .joints
                .iter()
                .map(|j| std::mem::size_of::<Arc<str>>() + shared(j))
                .sum::<usize>()
    }
}

/// A chain and its lazily detected IK solver. Derefs to the [`Chain`].
#[derive(Debug)]
pub struct PreparedChain {
    chain: Chain,
    names: ChainNames,
    solver: OnceLock<Solver>,
    memo: Memo,
}

/// What a memo is counted as in [`PreparedChain::size_bytes`]: an encoding of the chain's
/// names (a service's answer head) of up to six bytes per byte (JSON's `\u00XX`), and a few
/// hundred bytes more.
const MEMO_BYTES_PER_NAME_BYTE: usize = 6;
const MEMO_BYTES: usize = 256;

/// What the chain's user derives from it once (see [`PreparedChain::memo`]).
#[derive(Default)]
struct Memo(OnceLock<Box<dyn Any + Send + Sync>>);

impl std::fmt::Debug for Memo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(if self.0.get().is_some() {
            "Memo(kept)"
        } else {
            "Memo(empty)"
        })
    }
}

impl PreparedChain {
    /// Wraps `chain`, a chain of `robot`, with its names; no solver is detected until one is
    /// asked for.
    pub fn new(chain: Chain, robot: &Robot) -> Self {
        PreparedChain {
            names: ChainNames::of(robot, &chain),
            chain,
            solver: OnceLock::new(),
            memo: Memo::default(),
        }
    }

    /// The value `init` derives from this chain, made on the first call and kept with the
    /// chain: for what its user would otherwise recompute on every use (a service's encoding
    /// of the chain's names). One value per chain: `None` when another type was kept first.
    pub fn memo<T: Any + Send + Sync>(&self, init: impl FnOnce(&Self) -> T) -> Option<&T> {
        self.memo.0.get_or_init(|| Box::new(init(self))).downcast_ref()
    }

    /// The names of its ends and joints.
    pub fn names(&self) -> &ChainNames {
        &self.names
    }

    /// The chain's geometry.
    pub fn chain(&self) -> &Chain {
        &self.chain
    }

    /// The IK solver for this chain's geometry, detected on first call.
    pub fn ik(&self) -> &Solver {
        self.solver
            .get_or_init(|| Solver::detect(&self.chain, &DetectTolerances::default()))
    }

    /// Every IK solution for `target` (see [`ik::solve`]).
    pub fn solve_ik(
        &self,
        target: &nalgebra::IsometryMatrix3<f64>,
        seed: Option<&[f64]>,
        limits: ik::LimitsMode,
        options: &ik::IkOptions,
    ) -> Result<ik::IkAnswer, super::KinematicsError> {
        ik::solve(&self.chain, self.ik(), target, seed, limits, options)
    }

    /// Approximate size in bytes (the chain, its names, a detected solver and a kept memo,
    /// the last two counted before they are made), for cache weights.
    pub fn size_bytes(&self) -> usize {
        std::mem::size_of::<Self>()
            + self.chain.size_bytes()
            + self.names.size_bytes()
            + Solver::MAX_SIZE_BYTES
            + MEMO_BYTES_PER_NAME_BYTE * self.names.text_len()
            + MEMO_BYTES
    }
}

impl Deref for PreparedChain {
    type Target = Chain;

    fn deref(&self) -> &Chain {
        &self.chain
    }
}
