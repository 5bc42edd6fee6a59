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

    /// Drops every chain of the robot whose [`super::RobotKinematics::key`] is `robot` (once
    /// it is deleted: nothing would ask for them, and they would hold the budget until
    /// evicted). Linear in the cache's size; deletions are rare.
    pub fn forget(&self, robot: u64) {
        self.cache.retain(|key, _| key.0 != robot);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::RobotKinematics;
    use crate::model::{urdf, ScanLimits};

    fn robot(name: &str) -> RobotKinematics {
        let text = format!(
            r#"<robot name="{name}"><link name="a"/><link name="b"/><link name="c"/>
            <joint name="j1" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
            <joint name="j2" type="revolute"><parent link="b"/><child link="c"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>"#
        );
        RobotKinematics::new(urdf::parse(text.as_bytes(), &ScanLimits::default()).unwrap())
    }

    #[test]
    fn forgetting_a_robot_drops_its_chains_and_only_them() {
        let cache = ChainCache::new(1 << 20);
        let (one, two) = (robot("one"), robot("two"));
        for r in [&one, &two] {
            r.chain_in(&cache, Some("b"), Some("c")).unwrap();
            r.chain_in(&cache, Some("a"), Some("b")).unwrap();
        }
        assert_eq!(cache.cache.len(), 4);
        cache.forget(one.key());
        assert_eq!(cache.cache.len(), 2);
        assert!(cache.cache.iter().all(|(key, _)| key.0 == two.key()));
    }
}
