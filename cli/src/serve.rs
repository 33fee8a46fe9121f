//! `dlsm serve` and `dlsm worker`: the job server and its scale-out workers (crate dlsm-server).

use anyhow::{anyhow, Result};
use clap::Args;
use dlsm_server::{Config, JobLimits};
use std::net::SocketAddr;
use std::path::PathBuf;

/// Limits and runner settings shared by `serve` and `worker`.
#[derive(Args, Clone)]
pub struct RunnerArgs {
    /// Data directory: the SQLite store, frames and VTK archives.
    #[arg(long, default_value = "data")]
    pub data_dir: PathBuf,
    /// Jobs run at once by this process (0: the API server only queues, workers run).
    #[arg(long, default_value_t = 2)]
    pub jobs: usize,
    /// Threads per job (0 = all cores); the results do not depend on it.
    #[arg(long, default_value_t = 1)]
    pub threads_per_job: usize,
    /// Largest lattice (sites of its bounding grid, ≈ particles).
    #[arg(long, default_value_t = JobLimits::default().max_sites)]
    pub max_sites: u64,
    /// Longest run in steps.
    #[arg(long, default_value_t = JobLimits::default().max_steps)]
    pub max_steps: u64,
    /// Longest run in wall-clock seconds; a job running longer is stopped as failed.
    #[arg(long, default_value_t = JobLimits::default().max_wall_seconds)]
    pub max_wall_seconds: f64,
    /// Seconds a running job's lease lasts without a heartbeat; a dead worker's job is taken
    /// again after it.
    #[arg(long, default_value_t = 15.0)]
    pub lease_seconds: f64,
}

#[derive(Args)]
pub struct ServeArgs {
    /// Address to listen on.
    #[arg(long, default_value = "127.0.0.1:8080")]
    pub addr: SocketAddr,
    /// Job store: `postgres://user:pass@host/db` (shared with workers); default SQLite in the data dir.
    #[arg(long)]
    pub db: Option<String>,
    /// The web UI directory served at `/`.
    #[arg(long, default_value = "web")]
    pub web_dir: PathBuf,
    #[command(flatten)]
    pub runner: RunnerArgs,
    /// Most queued jobs.
    #[arg(long, default_value_t = JobLimits::default().max_queued_jobs)]
    pub max_queued_jobs: u64,
    /// Most websocket subscribers per job.
    #[arg(long, default_value_t = JobLimits::default().max_subscribers_per_job)]
    pub max_subscribers: usize,
    /// Largest request body (bytes).
    #[arg(long, default_value_t = JobLimits::default().max_body_bytes)]
    pub max_body_bytes: usize,
    /// Most jobs one sweep may create.
    #[arg(long, default_value_t = JobLimits::default().max_sweep_jobs)]
    pub max_sweep_jobs: usize,
    /// Token that requests creating, cancelling or deleting work must send as
    /// `Authorization: Bearer <token>` (default: the environment variable DLSM_TOKEN). Required
    /// when the address is not loopback.
    #[arg(long)]
    pub token: Option<String>,
    /// Require the token for reads (GET /api/…) too.
    #[arg(long)]
    pub private_reads: bool,
}

#[derive(Args)]
pub struct WorkerArgs {
    /// The shared PostgreSQL job store of the API server.
    #[arg(long)]
    pub db: String,
    /// Must be the API server's data directory (shared storage) so that it serves the frames.
    #[command(flatten)]
    pub runner: RunnerArgs,
}

fn config(runner: &RunnerArgs, db: Option<String>) -> Config {
    let mut c = Config::new(&runner.data_dir);
    c.db_url = db;
    c.max_running_jobs = runner.jobs;
    c.threads_per_job = runner.threads_per_job;
    c.limits.max_sites = runner.max_sites;
    c.limits.max_steps = runner.max_steps;
    c.limits.max_wall_seconds = runner.max_wall_seconds;
    c.lease = std::time::Duration::from_secs_f64(runner.lease_seconds.max(1.0));
    c
}

fn runtime() -> Result<tokio::runtime::Runtime> {
    Ok(tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?)
}

pub fn serve(a: ServeArgs) -> Result<()> {
    let mut c = config(&a.runner, a.db);
    c.web_dir = a.web_dir;
    c.limits.max_queued_jobs = a.max_queued_jobs;
    c.limits.max_subscribers_per_job = a.max_subscribers;
    c.limits.max_body_bytes = a.max_body_bytes;
    c.limits.max_sweep_jobs = a.max_sweep_jobs;
    c.token = a.token.or_else(|| std::env::var("DLSM_TOKEN").ok());
    c.private_reads = a.private_reads;
    // Refuse before anything is opened (dlsm_server::serve checks again).
    c.secure_for(a.addr).map_err(|e| anyhow!(e))?;
    runtime()?
        .block_on(dlsm_server::serve(c, a.addr))
        .map_err(|e| anyhow!("{e}"))
}

pub fn worker(a: WorkerArgs) -> Result<()> {
    if a.runner.jobs == 0 {
        anyhow::bail!("--jobs must be at least 1 for a worker");
    }
    let c = config(&a.runner, Some(a.db));
    runtime()?
        .block_on(dlsm_server::work(c))
        .map_err(|e| anyhow!("{e}"))
}
