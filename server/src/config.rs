//! Server and worker settings, with safe defaults (smaller than the core's).

use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

#[derive(Clone, Debug)]
pub struct Config {
    /// Where the SQLite database, frames and VTK archives live.
    pub data_dir: PathBuf,
    /// `postgres://…` for the shared job store; `None` = SQLite under `data_dir`.
    pub db_url: Option<String>,
    /// The `web/` directory served at `/`.
    pub web_dir: PathBuf,
    pub limits: JobLimits,
    /// Jobs this process runs at once (0: the API server only queues).
    pub max_running_jobs: usize,
    /// Threads per job (0 = all cores); results do not depend on it.
    pub threads_per_job: usize,
    /// Identifies this process in job leases.
    pub worker_id: String,
    /// How long a running job's lease lasts without a heartbeat (renewed every 0.3 s): a dead
    /// worker's job is taken again after it.
    pub lease: Duration,
    /// The token (`Authorization: Bearer …`) that requests creating, cancelling or deleting
    /// work must carry when [`Config::require_token`] is on.
    pub token: Option<String>,
    /// Writes under `/api` (POST/DELETE, except the calculator `POST /api/params`) need the
    /// token. [`crate::serve`] turns it on for any address that is not loopback.
    pub require_token: bool,
    /// Reads under `/api` (GET, except `/api/health`) need the token too.
    pub private_reads: bool,
}

/// Limits a user can set; every one has a safe default.
#[derive(Clone, Copy, Debug)]
pub struct JobLimits {
    /// Largest lattice (sites of the bounding grid ≈ particles).
    pub max_sites: u64,
    pub max_steps: u64,
    /// A job running longer is stopped and marked failed.
    pub max_wall_seconds: f64,
    pub max_queued_jobs: u64,
    pub max_subscribers_per_job: usize,
    pub max_body_bytes: usize,
    /// Most jobs one sweep may create.
    pub max_sweep_jobs: usize,
    /// Most trials (full runs) one calibration may ask for (`max_trials`).
    pub max_calibration_trials: usize,
    /// A request whose answer is not ready within this time (a slow body, a stuck store) is
    /// answered 503 with `Retry-After`. Websockets, once upgraded, are not bound by it.
    pub request_timeout: Duration,
    /// A connection whose request line and headers are not all in within this time is closed
    /// (slow-header clients).
    pub header_timeout: Duration,
    /// Largest websocket message (or frame) a client may send; the stream needs none, so a
    /// larger one closes the socket (code 1009).
    pub ws_max_message_bytes: usize,
    /// A websocket client that answers nothing (not even the server's pings) for this long is
    /// closed (code 1001); pings go out every third of it.
    pub ws_idle_timeout: Duration,
    /// A websocket client that does not take a message within this time (it stopped reading)
    /// is dropped.
    pub ws_send_timeout: Duration,
}

impl Default for JobLimits {
    fn default() -> Self {
        JobLimits {
            max_sites: 1_000_000,
            max_steps: 50_000_000,
            max_wall_seconds: 6.0 * 3600.0,
            max_queued_jobs: 1000,
            max_subscribers_per_job: 32,
            max_body_bytes: 256 * 1024,
            max_sweep_jobs: 200,
            max_calibration_trials: 200,
            request_timeout: Duration::from_secs(30),
            header_timeout: Duration::from_secs(10),
            ws_max_message_bytes: 16 * 1024,
            ws_idle_timeout: Duration::from_secs(60),
            ws_send_timeout: Duration::from_secs(30),
        }
    }
}

impl JobLimits {
    pub fn core(&self) -> dlsm::Limits {
        dlsm::Limits {
            max_sites: self.max_sites,
            max_steps: self.max_steps,
        }
    }
}

impl Config {
    pub fn new(data_dir: impl Into<PathBuf>) -> Config {
        Config {
            data_dir: data_dir.into(),
            db_url: None,
            web_dir: PathBuf::from("web"),
            limits: JobLimits::default(),
            max_running_jobs: 2,
            threads_per_job: 1,
            worker_id: format!("{}-{}", std::process::id(), uuid::Uuid::new_v4().simple()),
            lease: Duration::from_secs(15),
            token: None,
            require_token: false,
            private_reads: false,
        }
    }

    /// Settle access for a server bound to `addr`: off loopback (or with a token given, or
    /// with private reads) the token is required; without one the server must not start.
    pub fn secure_for(&mut self, addr: SocketAddr) -> Result<(), String> {
        if self.token.as_deref().is_some_and(|t| t.trim().is_empty()) {
            self.token = None;
        }
        if !addr.ip().is_loopback() || self.token.is_some() || self.private_reads {
            self.require_token = true;
        }
        if self.require_token && self.token.is_none() {
            return Err(format!(
                "dlsm serve on {addr} needs a token: anyone who can reach a non-loopback \
                 address (or a server with --private-reads) could otherwise run and cancel jobs; \
                 pass --token <secret> or set DLSM_TOKEN (or bind to 127.0.0.1)"
            ));
        }
        Ok(())
    }

    pub fn jobs_dir(&self) -> PathBuf {
        self.data_dir.join("jobs")
    }
}
