//! The HTTP layer: converts requests into core calls and core errors into problem documents.
//!
//! Handlers are thin: parse, call the store or the kinematics core, shape the response.
//! CPU-heavy work (parsing an upload, batches) runs on the blocking pool, bounded by
//! [`AppState::cpu`].

pub mod dto;
pub mod error;
pub mod extract;
pub mod openapi;
pub mod routes;

use std::sync::Arc;

use tokio::sync::Semaphore;

pub use error::{ApiError, Problem};

use crate::kinematics::Chain;
use crate::store::{Store, StoredRobot, COBOT_ID};

/// Request-size limits the handlers enforce.
#[derive(Debug, Clone, Copy)]
pub struct ApiLimits {
    /// Largest URDF document accepted, in bytes.
    pub max_urdf_bytes: usize,
    /// Largest JSON body accepted, in bytes.
    pub max_json_bytes: usize,
    /// Most configurations in one batch.
    pub max_batch: usize,
    /// Most link poses in one response (batch size × links with `frames: true`).
    pub max_frames: usize,
}

/// What every handler shares. Cloning is cheap (reference counts).
#[derive(Debug, Clone)]
pub struct AppState {
    pub store: Arc<Store>,
    pub limits: ApiLimits,
    /// Permits for CPU-heavy work on the blocking pool.
    pub cpu: Arc<Semaphore>,
}

impl AppState {
    /// The robot named by a request (default `cobot`) and its chain between `base` and `tip`
    /// (defaults: the root and the default chain's tip).
    pub fn robot_chain(
        &self,
        robot: Option<&str>,
        base: Option<&str>,
        tip: Option<&str>,
    ) -> Result<(Arc<StoredRobot>, Arc<Chain>), ApiError> {
        let id = robot.unwrap_or(COBOT_ID);
        let stored = self
            .store
            .get(id)
            .ok_or_else(|| ApiError::RobotNotFound(id.to_string()))?;
        let chain = stored.chain(base, tip)?;
        Ok((stored, chain))
    }

    /// Runs `work` on the blocking pool once a CPU permit is free.
    pub async fn run_blocking<T, F>(&self, work: F) -> Result<T, ApiError>
    where
        F: FnOnce() -> T + Send + 'static,
        T: Send + 'static,
    {
        let _permit = self
            .cpu
            .clone()
            .acquire_owned()
            .await
            .map_err(|e| ApiError::Internal(e.to_string()))?;
        tokio::task::spawn_blocking(work)
            .await
            .map_err(|e| ApiError::Internal(format!("blocking task failed: {e}")))
    }
}
