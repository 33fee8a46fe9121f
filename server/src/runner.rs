//! Runs jobs: a bounded number at once, each on its own OS thread (never on the async runtime),
//! claimed from the store under a renewed lease. Progress goes to the store (for other processes
//! and restarts) and to an in-process `watch` channel (for this process's websocket subscribers);
//! neither ever waits for a subscriber.

use crate::config::Config;
use crate::files::{FrameWriter, JobFiles, LogWriter};
use crate::store::{Heartbeat, JobKind, JobRow, JobStatus, Store};
use dlsm::{Simulation, Spec};
use serde_json::json;
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::{watch, Notify, Semaphore};

pub(crate) const HEARTBEAT_EVERY: Duration = Duration::from_millis(300);
/// Steps between looks at cancellation, frames and the clock.
pub(crate) const BATCH_STEPS: u64 = 1000;
/// How often an idle dispatcher looks for jobs queued by other processes.
const POLL_EVERY: Duration = Duration::from_millis(400);

/// How a job's run ended: `(status, last heartbeat, summary, curves, error)`; status `Running`
/// means the lease was lost and the job is someone else's now, `Queued` that it was given back
/// to the queue by a graceful stop.
pub(crate) type Outcome = (
    JobStatus,
    Heartbeat,
    Option<String>,
    Option<String>,
    Option<String>,
);

/// What a running job has published so far.
#[derive(Clone, Copy, Debug)]
pub struct Published {
    pub status: JobStatus,
    pub hb: Heartbeat,
}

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
    /// How a calibration job runs (`calibration::run`, on top of this runner's lease loop): given
    /// by whoever builds the runner, so that the runner does not reach up into calibrations.
    calibrate: JobFn,
}

/// A kind of job's run on the runner's lease, heartbeat and cancel machinery.
pub type JobFn = fn(
    &Runner,
    &JobRow,
    &tokio::runtime::Handle,
    &watch::Sender<Published>,
    &AtomicBool,
) -> Result<Outcome, String>;

impl Runner {
    pub fn new(store: Store, config: Arc<Config>, calibrate: JobFn) -> Runner {
        Runner {
            store,
            config,
            live: LiveJobs::default(),
            wake: Arc::new(Notify::new()),
            stopping: Arc::new(AtomicBool::new(false)),
            calibrate,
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
        // A panic in a run fails that job; it must not leave it running to be retried forever.
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| match job.kind {
            JobKind::Run => self.simulate(&job, rt, &tx, &cancel),
            JobKind::Calibration => (self.calibrate)(self, &job, rt, &tx, &cancel),
        }))
        .unwrap_or_else(|p| {
            let what = p
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            Err(format!("the simulation panicked: {what}"))
        });
        let (status, hb, summary, curves, error) = match outcome {
            Ok(o) => o,
            Err(e) => (JobStatus::Failed, Heartbeat::default(), None, None, Some(e)),
        };
        if status.is_finished() {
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
        }
        // Subscribers see the final state after it is in the store.
        tx.send_replace(Published {
            status: match status {
                JobStatus::Running => JobStatus::Failed,
                s => s,
            },
            hb,
        });
        self.live.0.lock().unwrap().remove(&id);
    }

    /// One run of the job's spec, with its frames and message log.
    fn simulate(
        &self,
        job: &JobRow,
        rt: &tokio::runtime::Handle,
        tx: &watch::Sender<Published>,
        cancel: &AtomicBool,
    ) -> Result<Outcome, String> {
        let cfg = &self.config;
        let lease = job.lease_owner.as_deref().unwrap_or_default();
        let started = Instant::now();
        let spec = Spec::from_json(&job.spec).map_err(|e| e.to_string())?;
        let mut sim = Simulation::new(&spec, &cfg.limits.core(), cfg.threads_per_job)
            .map_err(|e| e.to_string())?;
        let files = JobFiles::new(&cfg.jobs_dir(), &job.id);
        let data_dir = cfg.data_dir.display().to_string();
        let io = |e: std::io::Error| {
            format!(
                "writing the job's files failed: {e}; the server's data directory ({data_dir}) \
                 must be writable and have free space"
            )
        };
        files.reset().map_err(io)?;
        std::fs::write(
            files.lattice(),
            dlsm::frame::encode_lattice(&sim.built.model.lattice),
        )
        .map_err(io)?;
        let mut frames = FrameWriter::create(&files).map_err(io)?;
        let mut log = LogWriter::create(&files).map_err(io)?;
        log.append(&json!({"type": "columns", "columns": sim.curve().columns}))
            .map_err(io)?;
        let tracks_cracks = sim.summary().crack_sequence.is_some();
        let mut rows_logged = 0usize;
        let mut cracks_logged = 0usize;
        let mut last_beat = Instant::now() - HEARTBEAT_EVERY;
        let mut hb: Heartbeat;
        let mut outcome: Option<(JobStatus, Option<String>)> = None;
        loop {
            sim.advance(BATCH_STEPS);
            for snap in sim.take_frames() {
                frames.append(snap).map_err(io)?;
            }
            let rows = &sim.curve().rows;
            if rows.len() > rows_logged {
                log.append(
                    &json!({"type": "points", "from": rows_logged, "rows": rows[rows_logged..]}),
                )
                .map_err(io)?;
                rows_logged = rows.len();
            }
            if tracks_cracks {
                if let Some(seq) = sim.summary().crack_sequence {
                    for ev in &seq[cracks_logged.min(seq.len())..] {
                        let mut m = serde_json::to_value(ev).map_err(|e| e.to_string())?;
                        m["type"] = json!("crack");
                        log.append(&m).map_err(io)?;
                    }
                    cracks_logged = seq.len();
                }
            }
            frames.sync().map_err(io)?;
            let elapsed = started.elapsed().as_secs_f64();
            let progress = sim.progress();
            hb = Heartbeat {
                step: sim.state.step,
                progress,
                eta_s: (progress > 1e-6).then(|| elapsed * (1.0 - progress) / progress),
                frames: frames.count,
                log_bytes: log.bytes,
            };
            if !sim.is_running() {
                break;
            }
            tx.send_replace(Published {
                status: JobStatus::Running,
                hb,
            });
            if cancel.load(Ordering::Relaxed) {
                outcome = Some((JobStatus::Cancelled, Some("cancelled".into())));
                break;
            }
            if self.is_stopping() {
                match rt.block_on(self.store.release(&job.id, lease)) {
                    Ok(true) => tracing::info!("job {}: given back to the queue", job.id),
                    Ok(false) => {}
                    // Still `running` under a lease that runs out: taken again after it.
                    Err(e) => tracing::warn!("job {}: giving it back failed: {e}", job.id),
                }
                return Ok((JobStatus::Queued, hb, None, None, None));
            }
            if sim.state.step >= cfg.limits.max_steps {
                // A spec without `stop.max_steps` gets the core's default, which may be more.
                outcome = Some((
                    JobStatus::Failed,
                    Some(format!(
                        "stopped at step {}: the server's limit is {} steps; set stop.max_steps \
                         (or an earlier stop criterion) within it",
                        sim.state.step, cfg.limits.max_steps
                    )),
                ));
                break;
            }
            if elapsed > cfg.limits.max_wall_seconds {
                outcome = Some((
                    JobStatus::Failed,
                    Some(format!(
                        "stopped after {elapsed:.0} s: the server's limit is {} s; use a coarser \
                         lattice (particle_size_mm) or an earlier stop criterion",
                        cfg.limits.max_wall_seconds
                    )),
                ));
                break;
            }
            if last_beat.elapsed() >= HEARTBEAT_EVERY {
                last_beat = Instant::now();
                match rt.block_on(self.store.heartbeat(&job.id, lease, cfg.lease, &hb)) {
                    Ok(Some(true)) => {
                        outcome = Some((JobStatus::Cancelled, Some("cancelled".into())));
                        break;
                    }
                    Ok(Some(false)) => {}
                    Ok(None) => {
                        tracing::warn!("job {}: lease lost; leaving it", job.id);
                        return Ok((JobStatus::Running, hb, None, None, None));
                    }
                    // A store hiccup: keep running, the lease has slack.
                    Err(e) => tracing::warn!("job {}: heartbeat failed: {e}", job.id),
                }
            }
        }
        // The final state is always the last frame.
        if frames.last_step() != Some(sim.state.step) {
            frames.append(sim.snapshot()).map_err(io)?;
            frames.sync().map_err(io)?;
            hb.frames = frames.count;
        }
        if let Some((status, error)) = outcome {
            return Ok((status, hb, None, None, error));
        }
        let mut summary = sim.summary();
        summary.wall_seconds = started.elapsed().as_secs_f64();
        let status = match summary.status {
            dlsm::sim::Status::Done => JobStatus::Done,
            _ => JobStatus::Failed,
        };
        let error = summary.error.clone();
        let summary_json = serde_json::to_string_pretty(&summary).map_err(|e| e.to_string())?;
        Ok((
            status,
            hb,
            Some(summary_json),
            Some(sim.curve().to_csv()),
            error,
        ))
    }
}
