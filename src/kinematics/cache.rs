//! One cache of prepared chains for all robots, bounded by bytes, with eviction.
//!
//! Chains other than a robot's default one are built on request. Keeping every one built
//! would let a client grow memory without bound (one chain per distinct tip of a long
//! robot), so they live here, weighted by their size, and the least useful are evicted
//! when the total passes the budget. Lookups are concurrent (sharded, no global lock).

use std::sync::Arc;

use quick_cache::sync::Cache;
use quick_cache::Weighter;

use super::prepared::PreparedChain;
use super::KinematicsError;
use crate::model::LinkId;

/// Key: the robot's [`super::RobotKinematics::key`] and the chain's base and tip.
pub type ChainKey = (u64, LinkId, LinkId);

#[derive(Debug, Clone, Copy)]
struct ByBytes;

impl Weighter<ChainKey, Arc<PreparedChain>> for ByBytes {
    fn weight(&self, _key: &ChainKey, chain: &Arc<PreparedChain>) -> u64 {
        chain.size_bytes() as u64
    }
}

/// A byte-bounded cache of prepared chains.
pub struct ChainCache {
    cache: Cache<ChainKey, Arc<PreparedChain>, ByBytes>,
}

impl std::fmt::Debug for ChainCache {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ChainCache")
            .field("bytes", &self.cache.weight())
            .field("chains", &self.cache.len())
            .finish()
    }
}

/// Rough size of a small chain, to size the cache's index.
const TYPICAL_CHAIN_BYTES: usize = 2048;

impl ChainCache {
    /// A cache holding at most about `budget` bytes of chains.
    pub fn new(budget: usize) -> Self {
        let items = (budget / TYPICAL_CHAIN_BYTES).clamp(16, 1 << 16);
        ChainCache {
            cache: Cache::with_weighter(items, budget as u64, ByBytes),
        }
    }

    /// The cached chain for `key`, or the one `build` makes (then cached).
    pub fn get_or_build(
        &self,
        key: ChainKey,
        build: impl FnOnce() -> Result<PreparedChain, KinematicsError>,
    ) -> Result<Arc<PreparedChain>, KinematicsError> {
        self.cache.get_or_insert_with(&key, || build().map(Arc::new))
    }
}
