//! Bounded pools for CPU-heavy work, one per kind of work, so that one kind cannot starve
//! another: an upload is parsed on its own threads however many batches are running.
//!
//! Each pool owns its threads and as many permits as threads. A request takes a permit
//! (waiting in a bounded queue; past it, 503 `busy` at once), then runs on a pool thread.
//! The batch pool's threads run at a lower scheduling priority (a higher `nice`), so the
//! async runtime's threads, which answer `/healthz` and single FK/IK inline, are scheduled
//! first whenever they have work.
//!
//! A request whose future is dropped (its timeout passed, or its client went away) marks its
//! work cancelled; batch loops check [`cancelled`] between items and stop, so a request that
//! has had its 503 does not keep a core busy.

use std::cell::RefCell;
use std::panic::AssertUnwindSafe;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{mpsc, Arc, Mutex};

use tokio::sync::{oneshot, OwnedSemaphorePermit, Semaphore};

use super::ApiError;

type Task = Box<dyn FnOnce() + Send>;

/// The kinds of heavy work, each with its own pool.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PoolKind {
    /// Parsing and validating uploads, deleting robots.
    Uploads,
    /// Single requests that take milliseconds: numeric IK, a long chain's mass matrix.
    Singles,
    /// Batches: parsing their bodies, computing, serialising their answers.
    Batches,
}

impl PoolKind {
    /// Every kind, in the order metrics list them.
    pub const ALL: [PoolKind; 3] = [PoolKind::Uploads, PoolKind::Singles, PoolKind::Batches];

    /// The name in metrics and messages.
    pub fn name(self) -> &'static str {
        match self {
            PoolKind::Uploads => "uploads",
            PoolKind::Singles => "singles",
            PoolKind::Batches => "batches",
        }
    }

    /// The `nice` increment of this pool's threads (Linux; ignored elsewhere).
    fn nice(self) -> i32 {
        match self {
            PoolKind::Uploads | PoolKind::Singles => 0,
            PoolKind::Batches => 10,
        }
    }
}

/// One pool: its threads, its permits and its queue.
#[derive(Debug)]
pub struct Pool {
    kind: PoolKind,
    permits: Arc<Semaphore>,
    threads: usize,
    queued: AtomicUsize,
    max_queued: usize,
    tasks: Mutex<mpsc::Sender<Task>>,
}

/// The three pools.
#[derive(Debug)]
pub struct Pools {
    pub uploads: Pool,
    pub singles: Pool,
    pub batches: Pool,
}

impl Pools {
    /// Pools of `threads` threads each, with up to `max_queued` requests waiting in each.
    pub fn new(threads: usize, max_queued: usize) -> Pools {
        Pools {
            uploads: Pool::new(PoolKind::Uploads, threads, max_queued),
            singles: Pool::new(PoolKind::Singles, threads, max_queued),
            batches: Pool::new(PoolKind::Batches, threads, max_queued),
        }
    }

    /// The pool for `kind`.
    pub fn get(&self, kind: PoolKind) -> &Pool {
        match kind {
            PoolKind::Uploads => &self.uploads,
            PoolKind::Singles => &self.singles,
            PoolKind::Batches => &self.batches,
        }
    }
}

/// Counts one request as queued until dropped.
struct Queued<'a>(&'a AtomicUsize);

impl Drop for Queued<'_> {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::Relaxed);
    }
}

/// Marks the work cancelled when the request's future is dropped before the work ends.
struct CancelOnDrop(Arc<AtomicBool>);

impl Drop for CancelOnDrop {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Relaxed);
    }
}

thread_local! {
    /// The cancellation flag of the work running on this pool thread.
    static CURRENT: RefCell<Option<Arc<AtomicBool>>> = const { RefCell::new(None) };
}

/// Whether the request whose work runs on this thread is gone (timed out, or its client
/// left). Always false off the pools.
pub fn cancelled() -> bool {
    CURRENT.with(|c| c.borrow().as_ref().is_some_and(|flag| flag.load(Ordering::Relaxed)))
}

/// The current work's cancellation flag, for threads the work spawns itself.
pub fn cancel_flag() -> Option<Arc<AtomicBool>> {
    CURRENT.with(|c| c.borrow().clone())
}

/// Runs `work` on this thread with `flag` (from [`cancel_flag`]) as its cancellation flag:
/// for the threads a pool task spawns, so that [`cancelled`] answers there too.
pub fn with_cancel_flag<T>(flag: Option<Arc<AtomicBool>>, work: impl FnOnce() -> T) -> T {
    let previous = CURRENT.with(|c| c.replace(flag));
    let out = work();
    CURRENT.with(|c| *c.borrow_mut() = previous);
    out
}

impl Pool {
    fn new(kind: PoolKind, threads: usize, max_queued: usize) -> Pool {
        let threads = threads.max(1);
        let (sender, receiver) = mpsc::channel::<Task>();
        let receiver = Arc::new(Mutex::new(receiver));
        for i in 0..threads {
            let receiver = receiver.clone();
            std::thread::Builder::new()
                .name(format!("urdfkin-{}-{i}", kind.name()))
                .spawn(move || {
                    lower_priority(kind.nice());
                    loop {
                        // The lock is held only while waiting for the next task.
                        let task = match receiver.lock() {
                            Ok(receiver) => receiver.recv(),
                            Err(_) => return,
                        };
                        match task {
                            // A panic is the task's alone: its caller hears of it through the
                            // dropped reply, and the thread serves the next task.
                            Ok(task) => {
                                let _ = std::panic::catch_unwind(AssertUnwindSafe(task));
                            }
                            Err(_) => return,
                        }
                    }
                })
                .expect("spawn a pool thread");
        }
        Pool {
            kind,
            permits: Arc::new(Semaphore::new(threads)),
            threads,
            queued: AtomicUsize::new(0),
            max_queued,
            tasks: Mutex::new(sender),
        }
    }

    /// This pool's kind.
    pub fn kind(&self) -> PoolKind {
        self.kind
    }

    /// Permits free now.
    pub fn free(&self) -> usize {
        self.permits.available_permits()
    }

    /// Threads in this pool.
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// Requests waiting for a permit now.
    pub fn queued(&self) -> usize {
        self.queued.load(Ordering::Relaxed)
    }

    /// Whether a request arriving now would run or wait rather than hear `busy` (a hint:
    /// the answer may change before the request asks).
    pub fn has_room(&self) -> bool {
        self.free() > 0 || self.queued() < self.max_queued
    }

    async fn first_permit(&self) -> Result<OwnedSemaphorePermit, ApiError> {
        if let Ok(permit) = self.permits.clone().try_acquire_owned() {
            return Ok(permit);
        }
        // The queue is bounded: past it a client hears at once that the server is busy,
        // rather than waiting behind work it cannot see.
        let queued = Queued(&self.queued);
        if queued.0.fetch_add(1, Ordering::Relaxed) >= self.max_queued {
            return Err(ApiError::Busy { pool: self.kind.name() });
        }
        self.permits
            .clone()
            .acquire_owned()
            .await
            .map_err(|e| ApiError::Internal(e.to_string()))
    }

    /// [`Pool::run_wide`] as wide as the pool (one thread per core): a batch on an idle
    /// server uses every core.
    pub async fn run_on_free_threads<T, F>(&self, work: F) -> Result<T, ApiError>
    where
        F: FnOnce(usize) -> T + Send + 'static,
        T: Send + 'static,
    {
        self.run_wide(self.threads, work).await
    }

    /// Runs `work(width)` on this pool once a permit is free, with up to `max_width - 1` more
    /// permits taken if they are free now (never waited for): `width` threads `work` may use
    /// (spawning the others itself), so an idle server spreads a batch over its cores and a
    /// busy one does not oversubscribe them.
    pub async fn run_wide<T, F>(&self, max_width: usize, work: F) -> Result<T, ApiError>
    where
        F: FnOnce(usize) -> T + Send + 'static,
        T: Send + 'static,
    {
        let mut permits = vec![self.first_permit().await?];
        while permits.len() < max_width {
            match self.permits.clone().try_acquire_owned() {
                Ok(permit) => permits.push(permit),
                Err(_) => break,
            }
        }
        let width = permits.len();
        let cancel = Arc::new(AtomicBool::new(false));
        let _cancel_on_drop = CancelOnDrop(cancel.clone());
        let (reply, answer) = oneshot::channel();
        let task: Task = Box::new(move || {
            CURRENT.with(|c| *c.borrow_mut() = Some(cancel));
            let result = std::panic::catch_unwind(AssertUnwindSafe(|| work(width)));
            CURRENT.with(|c| *c.borrow_mut() = None);
            // The permits are released once the work is over, not when the request goes:
            // a cancelled task still holds its thread until it notices.
            drop(permits);
            if let Ok(result) = result {
                let _ = reply.send(result);
            }
        });
        self.tasks
            .lock()
            .map_err(|_| ApiError::Internal(format!("the {} pool is gone", self.kind.name())))?
            .send(task)
            .map_err(|_| ApiError::Internal(format!("the {} pool is gone", self.kind.name())))?;
        answer
            .await
            .map_err(|_| ApiError::Internal(format!("a task on the {} pool panicked", self.kind.name())))
    }

    /// Runs `work` on this pool once a permit is free.
    pub async fn run<T, F>(&self, work: F) -> Result<T, ApiError>
    where
        F: FnOnce() -> T + Send + 'static,
        T: Send + 'static,
    {
        self.run_wide(1, move |_| work()).await
    }
}

/// Raises this thread's `nice` by `increment` (a lower priority); a no-op where threads have
/// no priority of their own or for an increment of 0.
fn lower_priority(increment: i32) {
    // On Linux the nice value is a thread's own (nice(2)), inherited by threads it spawns.
    // Failing to lower it (never expected) leaves the thread as it was.
    #[cfg(target_os = "linux")]
    if increment > 0 {
        let _ = rustix::process::nice(increment);
    }
    #[cfg(not(target_os = "linux"))]
    let _ = increment;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn work_runs_on_the_pool_and_returns_its_value() {
        let pools = Pools::new(2, 4);
        let name = pools
            .batches
            .run(|| std::thread::current().name().map(str::to_string))
            .await
            .unwrap();
        assert!(name.unwrap().starts_with("urdfkin-batches-"));
        assert_eq!(pools.batches.free(), 2);
    }

    #[tokio::test]
    async fn a_wide_task_gets_the_free_permits() {
        let pools = Pools::new(3, 4);
        assert_eq!(pools.singles.run_wide(8, |width| width).await.unwrap(), 3);
        assert_eq!(pools.singles.run_wide(2, |width| width).await.unwrap(), 2);
    }

    #[tokio::test]
    async fn a_panicking_task_is_an_error_and_the_pool_goes_on() {
        let pools = Pools::new(1, 4);
        let failed = pools.uploads.run(|| -> u32 { panic!("in a task") }).await;
        assert!(matches!(failed, Err(ApiError::Internal(_))), "{failed:?}");
        assert_eq!(pools.uploads.run(|| 7).await.unwrap(), 7);
        assert_eq!(pools.uploads.free(), 1);
    }

    #[tokio::test]
    async fn past_the_queue_a_request_is_busy_at_once() {
        let pools = Arc::new(Pools::new(1, 1));
        let (release, wait) = std::sync::mpsc::channel::<()>();
        let wait = Arc::new(Mutex::new(wait));
        // One running, one queued: the third hears "busy".
        let running = {
            let (pools, wait) = (pools.clone(), wait.clone());
            tokio::spawn(async move { pools.batches.run(move || wait.lock().unwrap().recv().is_ok()).await })
        };
        while pools.batches.free() > 0 {
            tokio::task::yield_now().await;
        }
        let queued = {
            let pools = pools.clone();
            tokio::spawn(async move { pools.batches.run(|| true).await })
        };
        while pools.batches.queued() == 0 {
            tokio::task::yield_now().await;
        }
        let third = pools.batches.run(|| true).await;
        assert!(matches!(third, Err(ApiError::Busy { pool: "batches" })), "{third:?}");
        // Another pool is not affected.
        assert!(pools.uploads.run(|| true).await.unwrap());
        release.send(()).unwrap();
        assert!(running.await.unwrap().unwrap());
        assert!(queued.await.unwrap().unwrap());
    }

    #[tokio::test]
    async fn dropping_the_request_cancels_its_work() {
        let pools = Arc::new(Pools::new(1, 4));
        let (started, is_started) = std::sync::mpsc::channel::<()>();
        let request = {
            let pools = pools.clone();
            tokio::spawn(async move {
                pools
                    .batches
                    .run(move || {
                        started.send(()).unwrap();
                        let begun = std::time::Instant::now();
                        while !cancelled() {
                            assert!(begun.elapsed() < std::time::Duration::from_secs(10), "never cancelled");
                            std::thread::yield_now();
                        }
                    })
                    .await
            })
        };
        tokio::task::spawn_blocking(move || is_started.recv().unwrap())
            .await
            .unwrap();
        request.abort();
        // The permit comes back once the work has noticed.
        let begun = std::time::Instant::now();
        while pools.batches.free() == 0 {
            assert!(
                begun.elapsed() < std::time::Duration::from_secs(10),
                "the work kept its permit"
            );
            tokio::time::sleep(std::time::Duration::from_millis(1)).await;
        }
        assert!(!cancelled(), "off the pools nothing is cancelled");
    }
}
