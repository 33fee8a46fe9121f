//! The lease loop, written once: what every kind of job checks between two batches of its work
//! (cancellation, a graceful stop, the wall-clock limit, the lease's renewal), and how its run
//! ended.

use crate::config::Config;
use crate::store::{Heartbeat, JobRow, JobStatus, Store};
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};
use tokio::sync::watch;

/// How often a running job renews its lease (and stores its progress).
pub(crate) const HEARTBEAT_EVERY: Duration = Duration::from_millis(300);
/// Steps between looks at cancellation, frames and the clock.
pub(crate) const BATCH_STEPS: u64 = 1000;

/// What a running job has published so far.
#[derive(Clone, Copy, Debug)]
pub struct Published {
    pub status: JobStatus,
    pub hb: Heartbeat,
}

/// How a job's run ended.
#[derive(Debug)]
pub(crate) struct Outcome {
    pub end: End,
    /// The last heartbeat (progress, step, frames) the run reached.
    pub hb: Heartbeat,
    /// The summary (JSON) and curves (CSV) of a run that reached its end.
    pub summary: Option<String>,
    pub curves: Option<String>,
}

#[derive(Debug, PartialEq)]
pub(crate) enum End {
    /// Done, failed or cancelled: recorded in the store under the job's lease.
    Finished {
        status: JobStatus,
        error: Option<String>,
    },
    /// Given back to the queue by a graceful stop (`queued` again, to be run from its start).
    GivenBack,
    /// The lease ran out and another runner may hold the job now: nothing is recorded.
    LeaseLost,
}

impl Outcome {
    pub fn finished(status: JobStatus, hb: Heartbeat, error: Option<String>) -> Outcome {
        Outcome {
            end: End::Finished { status, error },
            hb,
            summary: None,
            curves: None,
        }
    }
}

/// Why a job stopped between two batches, before its work ended.
#[derive(Debug)]
pub(crate) enum Interrupt {
    Cancelled,
    GivenBack,
    LeaseLost,
    /// Over one of the server's limits; the message says which and what to change.
    Failed(String),
}

impl Interrupt {
    pub fn into_outcome(self, hb: Heartbeat) -> Outcome {
        let end = match self {
            Interrupt::Cancelled => End::Finished {
                status: JobStatus::Cancelled,
                error: Some("cancelled".into()),
            },
            Interrupt::GivenBack => End::GivenBack,
            Interrupt::LeaseLost => End::LeaseLost,
            Interrupt::Failed(e) => End::Finished {
                status: JobStatus::Failed,
                error: Some(e),
            },
        };
        Outcome {
            end,
            hb,
            summary: None,
            curves: None,
        }
    }
}

/// One job's hold on its lease, on the job's own (non-runtime) thread.
pub(crate) struct Lease<'a> {
    pub store: &'a Store,
    pub config: &'a Config,
    /// The runner's graceful stop.
    pub stopping: &'a AtomicBool,
    pub job: &'a JobRow,
    pub rt: &'a tokio::runtime::Handle,
    pub tx: &'a watch::Sender<Published>,
    /// Set by `DELETE` in this process (another process's cancel arrives with a heartbeat).
    pub cancel: &'a AtomicBool,
    pub started: Instant,
    last_beat: Cell<Option<Instant>>,
}

impl<'a> Lease<'a> {
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        store: &'a Store,
        config: &'a Config,
        stopping: &'a AtomicBool,
        job: &'a JobRow,
        rt: &'a tokio::runtime::Handle,
        tx: &'a watch::Sender<Published>,
        cancel: &'a AtomicBool,
    ) -> Lease<'a> {
        Lease {
            store,
            config,
            stopping,
            job,
            rt,
            tx,
            cancel,
            started: Instant::now(),
            last_beat: Cell::new(None),
        }
    }

    fn owner(&self) -> &str {
        self.job.lease_owner.as_deref().unwrap_or_default()
    }

    pub fn elapsed_s(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }

    /// Tell this process's subscribers (never waits for them).
    pub fn publish(&self, hb: Heartbeat) {
        self.tx.send_replace(Published {
            status: JobStatus::Running,
            hb,
        });
    }

    /// Between two batches: publish the heartbeat, then look at cancellation, a graceful stop
    /// (the job goes back to the queue), the server's limits (`over_limit(elapsed_s)`: why this
    /// kind of job is over one, if it is) and, every [`HEARTBEAT_EVERY`], renew the lease.
    pub fn between(
        &self,
        hb: Heartbeat,
        over_limit: impl FnOnce(f64) -> Option<String>,
    ) -> Option<Interrupt> {
        self.publish(hb);
        if self.cancel.load(Ordering::Relaxed) {
            return Some(Interrupt::Cancelled);
        }
        if self.stopping.load(Ordering::SeqCst) {
            match self
                .rt
                .block_on(self.store.release(&self.job.id, self.owner()))
            {
                Ok(true) => tracing::info!("job {}: given back to the queue", self.job.id),
                Ok(false) => {}
                // Still `running` under a lease that runs out: taken again after it.
                Err(e) => tracing::warn!("job {}: giving it back failed: {e}", self.job.id),
            }
            return Some(Interrupt::GivenBack);
        }
        if let Some(why) = over_limit(self.elapsed_s()) {
            return Some(Interrupt::Failed(why));
        }
        let due = self
            .last_beat
            .get()
            .is_none_or(|t| t.elapsed() >= HEARTBEAT_EVERY);
        if due {
            self.last_beat.set(Some(Instant::now()));
            let r = self.rt.block_on(self.store.heartbeat(
                &self.job.id,
                self.owner(),
                self.config.lease,
                &hb,
            ));
            return self.answer(r);
        }
        None
    }

    /// Store a calibration's trials so far with its heartbeat (which renews the lease too).
    pub fn record_trials(&self, hb: Heartbeat, trials_json: &str) -> Option<Interrupt> {
        self.publish(hb);
        self.last_beat.set(Some(Instant::now()));
        let r = self.rt.block_on(self.store.record_trials(
            &self.job.id,
            self.owner(),
            self.config.lease,
            &hb,
            trials_json,
        ));
        self.answer(r)
    }

    /// What the store's answer to a renewal means: cancelled (by any process), kept, or lost.
    fn answer(&self, r: Result<Option<bool>, sqlx::Error>) -> Option<Interrupt> {
        match r {
            Ok(Some(true)) => Some(Interrupt::Cancelled),
            Ok(Some(false)) => None,
            Ok(None) => {
                tracing::warn!("job {}: lease lost; leaving it", self.job.id);
                Some(Interrupt::LeaseLost)
            }
            Err(e) => {
                // A store hiccup: keep running, the lease has slack.
                tracing::warn!("job {}: heartbeat failed: {e}", self.job.id);
                None
            }
        }
    }
}
