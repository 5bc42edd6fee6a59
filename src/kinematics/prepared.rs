//! A chain with what requests on it need beside its geometry, each computed once, on first
//! use: its IK solver. (What dynamics needs, the inertia each joint carries, is part of the
//! chain itself, computed when it is built: see [`super::bodies`].)
//!
//! [`Chain`] is geometry and mass and knows no solver; [`ik::Solver::detect`] chooses one from
//! that geometry. Keeping the choice here, beside the chain, means FK never pays for IK
//! detection and a new solver family never edits the chain.

use std::ops::Deref;
use std::sync::OnceLock;

use super::chain::Chain;
use super::ik::{self, three_parallel::DetectTolerances, Solver};

/// A chain and its lazily detected IK solver. Derefs to the [`Chain`].
#[derive(Debug)]
pub struct PreparedChain {
    chain: Chain,
    solver: OnceLock<Solver>,
}

impl PreparedChain {
    /// Wraps a chain; nothing is detected until it is asked for.
    pub fn new(chain: Chain) -> Self {
        PreparedChain {
            chain,
            solver: OnceLock::new(),
        }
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

    /// Approximate size in bytes (the chain and a detected solver), for cache weights.
    pub fn size_bytes(&self) -> usize {
        std::mem::size_of::<Self>() + self.chain.size_bytes() + Solver::MAX_SIZE_BYTES
    }
}

impl Deref for PreparedChain {
    type Target = Chain;

    fn deref(&self) -> &Chain {
        &self.chain
    }
}
