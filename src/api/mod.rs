//! The HTTP layer: converts requests into core calls and core errors into problem documents.
//!
//! Handlers are thin: parse, call the store or the kinematics core, shape the response.
//! CPU-heavy work (parsing an upload, numeric IK, batches) runs on bounded pools, one per
//! kind of work ([`pools`]), never on the async runtime's threads.

pub mod auth;
pub mod batch;
pub mod dto;
pub mod error;
pub mod extract;
pub mod grade_csv;
pub mod grade_formats;
pub mod linger;
pub mod metrics;
pub mod observe;
pub mod openapi;
pub mod pools;
pub mod rate;
pub mod routes;
pub mod split;
pub mod unread;
pub mod word;

use std::sync::Arc;

pub use error::{ApiError, Problem};

use crate::kinematics::{ChainCache, KinematicsError, PreparedChain};
use crate::store::{Store, StoredRobot, COBOT_ID};

/// Request-size limits the handlers enforce.
#[derive(Debug, Clone, Copy)]
pub struct ApiLimits {
    /// Largest URDF document accepted, in bytes.
    pub max_urdf_bytes: usize,
    /// Largest JSON body accepted, in bytes.
    pub max_json_bytes: usize,
    /// Most entries in one batch.
    pub max_batch: usize,
    /// Largest answer a request may cause, in bytes (estimated before the work starts).
    pub max_response_bytes: usize,
    /// Time budget of one numeric IK target.
    pub ik_time_budget: std::time::Duration,
    /// Largest time budget a request may ask for.
    pub ik_max_time_budget: std::time::Duration,
    /// The request timeout: blocking work of a request stops starting new items after it.
    pub request_timeout: std::time::Duration,
    /// Most requests waiting in each pool's queue; beyond, 503 with `Retry-After` at once.
    pub max_queued: usize,
}

/// The IK method a request asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum IkMethod {
    /// The closed form where one applies, else numeric.
    #[default]
    Auto,
    /// The closed form only.
    Analytic,
    /// The numeric solver, even where a closed form applies (to cross-check it).
    Numeric,
}

/// The method chosen for a request.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IkMethodChoice {
    Analytic { family: &'static str },
    Numeric,
}

impl IkMethodChoice {
    /// The wire names: the method, and the family of a closed form.
    pub fn names(self) -> (&'static str, Option<&'static str>) {
        match self {
            IkMethodChoice::Analytic { family } => ("analytic", Some(family)),
            IkMethodChoice::Numeric => (crate::kinematics::ik::numeric::METHOD, None),
        }
    }
}

/// What every handler shares, behind one reference count: extractors and layers clone the
/// state for every request, and one atomic increment is all a clone costs. Its fields are
/// [`Shared`]'s, reached through `Deref`.
#[derive(Debug, Clone)]
pub struct AppState(Arc<Shared>);

impl AppState {
    /// The state around `shared`.
    pub fn new(shared: Shared) -> Self {
        AppState(Arc::new(shared))
    }
}

impl std::ops::Deref for AppState {
    type Target = Shared;

    fn deref(&self) -> &Shared {
        &self.0
    }
}

/// The contents of [`AppState`].
#[derive(Debug)]
pub struct Shared {
    pub store: Arc<Store>,
    /// Chains other than robots' default ones, for all robots, bounded by bytes.
    pub chains: Arc<ChainCache>,
    pub limits: ApiLimits,
    /// The pools CPU-heavy work runs on, one per kind of work.
    pub pools: Arc<pools::Pools>,
    /// Who may upload, delete and see answers.
    pub tokens: Arc<auth::Tokens>,
}

impl AppState {
    /// The robot with this id, or a 404 that suggests ids when `id` is a robot's name.
    ///
    /// A robot in memory is answered at once; one that must be read from the backend and
    /// parsed (evicted, or stored through another replica) is fetched on the uploads pool.
    pub async fn robot(&self, id: &str) -> Result<Arc<StoredRobot>, ApiError> {
        let found = match self.store.cached(id) {
            Some(robot) => Some(robot),
            None if self.store.might_hold(id) => {
                let (store, key) = (self.store.clone(), id.to_string());
                // Boxed: the wait is rare, and left inline it would make the future of every
                // handler that looks a robot up larger (see `batch::Answer`).
                Box::pin(self.pools.uploads.run(move || store.get(&key))).await??
            }
            None => None,
        };
        found.ok_or_else(|| self.not_found(id))
    }

    /// [`AppState::robot`] on a pool thread, where blocking is allowed.
    pub fn robot_blocking(&self, id: &str) -> Result<Arc<StoredRobot>, ApiError> {
        self.store.get(id)?.ok_or_else(|| self.not_found(id))
    }

    fn not_found(&self, id: &str) -> ApiError {
        let trimmed = id.trim();
        let named = if trimmed != id && !trimmed.is_empty() && self.store.cached(trimmed).is_some() {
            vec![trimmed.to_string()]
        } else {
            self.store.ids_named(id)
        };
        ApiError::RobotNotFound {
            id: id.to_string(),
            named,
        }
    }

    /// The robot named by a request (default `cobot`) and its chain between `base` and `tip`
    /// (defaults: the root and the default tip).
    pub async fn robot_chain(
        &self,
        robot: Option<&str>,
        base: Option<&str>,
        tip: Option<&str>,
    ) -> Result<(Arc<StoredRobot>, Arc<PreparedChain>), ApiError> {
        let stored = self.robot(robot.unwrap_or(COBOT_ID)).await?;
        let chain = stored.kinematics.chain_in(&self.chains, base, tip)?;
        Ok((stored, chain))
    }

    /// The IK method for `requested` on this chain: the closed form where one applies (for
    /// `auto` and `analytic`), else the numeric solver (for `auto` and `numeric`). An explicit
    /// `analytic` on a chain without a closed form is a 422 naming the robot's tips that have
    /// one.
    pub fn ik_method(
        &self,
        stored: &StoredRobot,
        chain: &PreparedChain,
        requested: IkMethod,
    ) -> Result<IkMethodChoice, ApiError> {
        match (requested, chain.ik().method_and_family()) {
            (IkMethod::Numeric, _) | (IkMethod::Auto, Err(_)) => Ok(IkMethodChoice::Numeric),
            (_, Ok((_, family))) => Ok(IkMethodChoice::Analytic { family }),
            (IkMethod::Analytic, Err(e)) => Err(match e {
                KinematicsError::NoAnalyticSolver { reason, .. } => KinematicsError::NoAnalyticSolver {
                    reason,
                    alternatives: stored.kinematics.closed_form_tips(chain.base, chain.tip, &self.chains),
                }
                .into(),
                other => other.into(),
            }),
        }
    }
}
