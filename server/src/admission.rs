//! Admission of stages to the CPU: at most `--stage-workers` stages run at
//! once across all meshes (default: one per core), since each is CPU-bound
//! and more would only slow every one of them down. A call waits for a
//! worker in arrival order, says so in its progress, and stops waiting when
//! it is cancelled. A stage also runs for at most `--max-stage-s` seconds.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Duration;

use polycube_pipeline::{Progress, StageError};
use tokio::sync::{OwnedSemaphorePermit, Semaphore};
use tonic::Status;

use crate::status::stage_status;

/// How often a queued call looks at its cancel flag.
const CANCEL_POLL: Duration = Duration::from_millis(50);

/// The stage workers.
pub struct Workers {
    permits: Arc<Semaphore>,
    size: usize,
    /// The longest a stage may run, if limited.
    pub max_stage: Option<Duration>,
    running: AtomicUsize,
    peak: AtomicUsize,
    queued: AtomicUsize,
}

/// A worker held by one stage; dropping it frees the worker.
pub struct Worker {
    _permit: OwnedSemaphorePermit,
}

/// Counts a stage as running while it lives.
pub struct Running<'a> {
    workers: &'a Workers,
    /// Stages running, this one included, when it started.
    pub busy: usize,
    /// The most stages running at once so far.
    pub peak: usize,
}

impl Workers {
    /// `size` workers (at least one); stages limited to `max_stage`.
    pub fn new(size: usize, max_stage: Option<Duration>) -> Self {
        let size = size.max(1);
        Workers {
            permits: Arc::new(Semaphore::new(size)),
            size,
            max_stage,
            running: AtomicUsize::new(0),
            peak: AtomicUsize::new(0),
            queued: AtomicUsize::new(0),
        }
    }

    /// The number of workers.
    pub fn size(&self) -> usize {
        self.size
    }

    /// The most stages that ran at once so far.
    pub fn peak(&self) -> usize {
        self.peak.load(Ordering::SeqCst)
    }

    /// Waits for a free worker, reporting the wait through `progress`;
    /// CANCELLED once `cancel` is set while waiting.
    pub async fn acquire(
        &self,
        cancel: &AtomicBool,
        progress: Option<&(dyn Fn(Progress) + Send + Sync)>,
    ) -> Result<Worker, Status> {
        if let Ok(p) = self.permits.clone().try_acquire_owned() {
            return Ok(Worker { _permit: p });
        }
        let queued = self.queued.fetch_add(1, Ordering::SeqCst) + 1;
        let _leave = Dequeue(&self.queued);
        if let Some(p) = progress {
            p(Progress {
                fraction: None,
                message: format!(
                    "waiting for a worker: all {} busy, {queued} calls waiting",
                    self.size
                ),
            });
        }
        let acquire = self.permits.clone().acquire_owned();
        tokio::pin!(acquire);
        loop {
            tokio::select! {
                permit = &mut acquire => {
                    let permit = permit.map_err(|_| Status::unavailable("the daemon is shutting down"))?;
                    return Ok(Worker { _permit: permit });
                }
                _ = tokio::time::sleep(CANCEL_POLL) => {
                    if cancel.load(Ordering::SeqCst) {
                        return Err(stage_status(StageError::Cancelled));
                    }
                }
            }
        }
    }

    /// Marks a stage as running (on its thread) until the guard drops.
    pub fn running(&self) -> Running<'_> {
        let busy = self.running.fetch_add(1, Ordering::SeqCst) + 1;
        let peak = self.peak.fetch_max(busy, Ordering::SeqCst).max(busy);
        Running {
            workers: self,
            busy,
            peak,
        }
    }
}

impl Drop for Running<'_> {
    fn drop(&mut self) {
        self.workers.running.fetch_sub(1, Ordering::SeqCst);
    }
}

struct Dequeue<'a>(&'a AtomicUsize);

impl Drop for Dequeue<'_> {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::SeqCst);
    }
}

/// The status of a stage stopped by `--max-stage-s`.
pub fn overran(stage: &str, limit: Duration) -> Status {
    Status::deadline_exceeded(format!(
        "stage {stage} ran longer than the daemon allows ({} s, --max-stage-s) and was stopped; \
         the mesh's state is unchanged",
        limit.as_secs_f64()
    ))
}

#[cfg(test)]
mod tests {
    use std::sync::Mutex;

    use super::*;

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn at_most_size_workers_are_handed_out_and_the_wait_is_reported() {
        let workers = Arc::new(Workers::new(2, None));
        let never = AtomicBool::new(false);
        let a = workers.acquire(&never, None).await.unwrap();
        let _b = workers.acquire(&never, None).await.unwrap();
        let said = Arc::new(Mutex::new(Vec::new()));
        let w = workers.clone();
        let s = said.clone();
        let third = tokio::spawn(async move {
            let sink = move |p: Progress| s.lock().unwrap().push(p.message);
            let flag = AtomicBool::new(false);
            w.acquire(&flag, Some(&sink)).await.map(|_| ())
        });
        tokio::time::sleep(Duration::from_millis(100)).await;
        assert!(!third.is_finished(), "a third worker was handed out");
        drop(a);
        third.await.unwrap().unwrap();
        let said = said.lock().unwrap();
        assert!(said[0].contains("waiting for a worker"), "{said:?}");
    }

    #[tokio::test]
    async fn a_cancelled_call_stops_waiting() {
        let workers = Workers::new(1, None);
        let never = AtomicBool::new(false);
        let _held = workers.acquire(&never, None).await.unwrap();
        let cancelled = AtomicBool::new(true);
        let e = workers.acquire(&cancelled, None).await.err().unwrap();
        assert_eq!(e.code(), tonic::Code::Cancelled);
    }

    #[test]
    fn the_peak_counts_stages_running_together() {
        let workers = Workers::new(4, None);
        let a = workers.running();
        let b = workers.running();
        drop(a);
        let _c = workers.running();
        drop(b);
        assert_eq!(workers.peak(), 2);
    }
}
