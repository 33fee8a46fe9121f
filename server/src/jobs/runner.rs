//! Runs jobs: a bounded number at once, each on its own OS thread (never on the async runtime),
//! claimed from the store under a renewed lease. Progress goes to the store (for other processes
//! and restarts) and to an in-process `watch` channel (for this process's websocket subscribers);
//! neither ever waits for a subscriber.

use super::lease::{End, Lease, Outcome, Published};
use super::{calibrate, simulate};
use crate::config::Config;
use crate::store::{Heartbeat, JobKind, JobRow, JobStatus, Store};
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::{watch, Notify, Semaphore};

/// How often an idle dispatcher looks for jobs queued by other processes.
const POLL_EVERY: Duration = Duration::from_millis(400);

struct LiveJob {
    tx: watch::Sender<Published>,
    cancel: Arc<AtomicBool>,
}

/// Jobs running in this process, by id.
#[derive(Clone, Default)]
pub struct LiveJobs(Arc<Mutex<HashMap<String, LiveJob>>>);

impl LiveJobs {
    pub fn subscribe(&self, id: &str) -> Option<watch::Receiver<Published>> {
        self.0.lock().unwrap().get(id).map(|j| j.tx.subscribe())
    }
    pub fn len(&self) -> usize {
        self.0.lock().unwrap().len()
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    pub fn cancel(&self, id: &str) -> bool {
        match self.0.lock().unwrap().get(id) {
            Some(j) => {
                j.cancel.store(true, Ordering::Relaxed);
                true
            }
            None => false,
        }
    }
}

#[derive(Clone)]
pub struct Runner {
    pub store: Store,
    pub config: Arc<Config>,
    pub live: LiveJobs,
    pub wake: Arc<Notify>,
    /// Set by [`Runner::stop`]: claim nothing more, give running jobs back to the queue.
    stopping: Arc<AtomicBool>,
}

impl Runner {
    pub fn new(store: Store, config: Arc<Config>) -> Runner {
        Runner {
            store,
            config,
            live: LiveJobs::default(),
            wake: Arc::new(Notify::new()),
            stopping: Arc::new(AtomicBool::new(false)),
        }
    }

    /// A graceful stop: no job is claimed any more, and each running job stops at the end of
    /// its current batch and goes back to the queue (status `queued`), so that the next start
    /// (or another worker) runs it again. [`Runner::wait_idle`] waits for them.
    pub fn stop(&self) {
        self.stopping.store(true, Ordering::SeqCst);
        self.wake.notify_waiters();
    }

    pub fn is_stopping(&self) -> bool {
        self.stopping.load(Ordering::SeqCst)
    }

    /// Wait until no job runs here (or `timeout` passes); true when none does.
    pub async fn wait_idle(&self, timeout: Duration) -> bool {
        let t0 = Instant::now();
        while !self.live.is_empty() {
            if t0.elapsed() >= timeout {
                return false;
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        true
    }

    /// Claim and start jobs forever, at most `max_running_jobs` at once.
    pub async fn dispatch(self) {
        let slots = Arc::new(Semaphore::new(self.config.max_running_jobs));
        loop {
            let permit = slots.clone().acquire_owned().await.expect("never closed");
            if self.is_stopping() {
                return;
            }
            match self
                .store
                .claim(&self.config.worker_id, self.config.lease)
                .await
            {
                Ok(Some(job)) if self.is_stopping() => {
                    let owner = job.lease_owner.as_deref().unwrap_or_default();
                    let _ = self.store.release(&job.id, owner).await;
                    return;
                }
                Ok(Some(job)) => {
                    let runner = self.clone();
                    let handle = tokio::runtime::Handle::current();
                    std::thread::Builder::new()
                        .name(format!("job-{}", &job.id[..8.min(job.id.len())]))
                        .spawn(move || {
                            let _permit = permit;
                            runner.run_job(job, &handle);
                        })
                        .expect("spawn a job thread");
                }
                Ok(None) => {
                    drop(permit);
                    let _ = tokio::time::timeout(POLL_EVERY, self.wake.notified()).await;
                }
                Err(e) => {
                    drop(permit);
                    tracing::warn!("claiming a job failed: {e}");
                    tokio::time::sleep(POLL_EVERY).await;
                }
            }
        }
    }

    /// One job, start to end, on the calling (non-runtime) thread.
    fn run_job(&self, job: JobRow, rt: &tokio::runtime::Handle) {
        let id = job.id.clone();
        let cancel = Arc::new(AtomicBool::new(false));
        let (tx, _) = watch::channel(Published {
            status: JobStatus::Running,
            hb: Heartbeat::default(),
        });
        self.live.0.lock().unwrap().insert(
            id.clone(),
            LiveJob {
                tx: tx.clone(),
                cancel: cancel.clone(),
            },
        );
        let lease = Lease::new(
            &self.store,
            &self.config,
            &self.stopping,
            &job,
            rt,
            &tx,
            &cancel,
        );
        // A panic in a run fails that job; it must not leave it running to be retried forever.
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| match job.kind {
            JobKind::Run => simulate::run(&lease),
            JobKind::Calibration => calibrate::run(&lease),
        }))
        .unwrap_or_else(|p| {
            let what = p
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            Err(format!("the simulation panicked: {what}"))
        });
        let outcome = outcome.unwrap_or_else(|e| {
            Outcome::finished(JobStatus::Failed, Heartbeat::default(), Some(e))
        });
        let Outcome {
            end,
            hb,
            summary,
            curves,
        } = outcome;
        let published = match end {
            End::Finished { status, error } => {
                let owner = job.lease_owner.as_deref().unwrap_or_default();
                let r = rt.block_on(self.store.finish(
                    &id,
                    owner,
                    status,
                    &hb,
                    summary.as_deref(),
                    curves.as_deref(),
                    error.as_deref(),
                ));
                if let Err(e) = r {
                    tracing::error!("job {id}: recording its end failed: {e}");
                }
                status
            }
            End::GivenBack => JobStatus::Queued,
            // Another runner's now: this process's subscribers see it end here.
            End::LeaseLost => JobStatus::Failed,
        };
        // Subscribers see the final state after it is in the store.
        tx.send_replace(Published {
            status: published,
            hb,
        });
        self.live.0.lock().unwrap().remove(&id);
    }
}
