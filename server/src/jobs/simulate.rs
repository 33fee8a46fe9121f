//! A run job: the spec run in batches on the job's lease, with its frames and message log on
//! disk as it goes.

use super::lease::{Interrupt, Lease, Outcome, BATCH_STEPS};
use crate::files::{FrameWriter, JobFiles, LogWriter};
use crate::store::{Heartbeat, JobStatus};
use dlsm::{Simulation, Spec};
use serde_json::json;

/// One run of the job's spec, with its frames and message log.
pub(crate) fn run(lease: &Lease) -> Result<Outcome, String> {
    let cfg = lease.config;
    let job = lease.job;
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
        dlsm::frame::encode_lattice(&sim.bond_graph()),
    )
    .map_err(io)?;
    let mut frames = FrameWriter::create(&files).map_err(io)?;
    let mut log = LogWriter::create(&files).map_err(io)?;
    log.append(&json!({"type": "columns", "columns": sim.curve().columns}))
        .map_err(io)?;
    let tracks_cracks = sim.summary().crack_sequence.is_some();
    let mut rows_logged = 0usize;
    let mut cracks_logged = 0usize;
    let mut hb: Heartbeat;
    let mut interrupted: Option<Interrupt> = None;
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
        let elapsed = lease.elapsed_s();
        let progress = sim.progress();
        hb = Heartbeat {
            step: sim.step(),
            progress,
            eta_s: (progress > 1e-6).then(|| elapsed * (1.0 - progress) / progress),
            frames: frames.count,
            log_bytes: log.bytes,
        };
        if !sim.is_running() {
            break;
        }
        let step = sim.step();
        interrupted = lease.between(hb, |elapsed| {
            let limits = &cfg.limits;
            if step >= limits.max_steps {
                // A spec without `stop.max_steps` gets the core's default, which may be more.
                Some(format!(
                    "stopped at step {step}: the server's limit is {} steps; set stop.max_steps \
                     (or an earlier stop criterion) within it",
                    limits.max_steps
                ))
            } else if elapsed > limits.max_wall_seconds {
                Some(format!(
                    "stopped after {elapsed:.0} s: the server's limit is {} s; use a coarser \
                     lattice (particle_size_mm) or an earlier stop criterion",
                    limits.max_wall_seconds
                ))
            } else {
                None
            }
        });
        if interrupted.is_some() {
            break;
        }
    }
    // Given back or lost, the job is not ours to finish: its files stay as they are.
    if let Some(i @ (Interrupt::GivenBack | Interrupt::LeaseLost)) = interrupted {
        return Ok(i.into_outcome(hb));
    }
    // The final state is always the last frame.
    if frames.last_step() != Some(sim.step()) {
        frames.append(sim.snapshot()).map_err(io)?;
        frames.sync().map_err(io)?;
        hb.frames = frames.count;
    }
    if let Some(i) = interrupted {
        return Ok(i.into_outcome(hb));
    }
    let mut summary = sim.summary();
    summary.wall_seconds = lease.elapsed_s();
    let status = match summary.status {
        dlsm::sim::Status::Done => JobStatus::Done,
        _ => JobStatus::Failed,
    };
    let error = summary.error.clone();
    let summary_json = serde_json::to_string_pretty(&summary).map_err(|e| e.to_string())?;
    Ok(Outcome {
        summary: Some(summary_json),
        curves: Some(sim.curve().to_csv()),
        ..Outcome::finished(status, hb, error)
    })
}
