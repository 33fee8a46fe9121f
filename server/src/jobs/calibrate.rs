//! A calibration job: the search of [`dlsm::calibrate`] for ϑ and ξ, each trial a full run of
//! the spec done in batches on the job's lease, the trials so far stored after each one.

use super::lease::{Interrupt, Lease, Outcome, BATCH_STEPS};
use crate::store::{Heartbeat, JobStatus};
use dlsm::calibrate::{peak_of, search, with_factors, Calibration, Options, Targets, Trial};
use dlsm::sim::Column;
use dlsm::{Simulation, Spec};
use serde::{Deserialize, Serialize};
use std::cell::{Cell, RefCell};

/// What a calibration job stores besides its spec: targets and the search's options.
#[derive(Serialize, Deserialize)]
pub struct Request {
    pub targets: Targets,
    pub options: Options,
}

/// Run a calibration job on the calling (non-runtime) thread: the search of
/// [`dlsm::calibrate::calibrate`] with each trial run in batches, so that the lease is renewed,
/// cancellation and a graceful stop are seen, and the server's step and wall-clock limits hold
/// while a trial runs. A trial's numbers are those of [`dlsm::calibrate::measure`].
pub(crate) fn run(lease: &Lease) -> Result<Outcome, String> {
    let cfg = lease.config;
    let job = lease.job;
    let spec = Spec::from_json(&job.spec).map_err(|e| e.to_string())?;
    let request: Request = serde_json::from_str(job.request.as_deref().unwrap_or(""))
        .map_err(|e| format!("the stored calibration request is unreadable: {e}"))?;
    let limits = cfg.limits.core();
    dlsm::calibrate::check_spec(&spec, &limits).map_err(|e| e.to_string())?;
    let max_trials = request.options.max_trials.max(1);

    let stop: RefCell<Option<Interrupt>> = RefCell::new(None);
    let trials: RefCell<Vec<Trial>> = RefCell::new(Vec::new());
    let hb = Cell::new(Heartbeat::default());
    // One trial: `dlsm::calibrate::measure`, in batches.
    let mut eval = |theta: f64, xi: f64| -> Result<(f64, f64), String> {
        if stop.borrow().is_some() {
            return Err("the calibration was stopped".into());
        }
        let s = with_factors(&spec, theta, xi).map_err(|e| e.to_string())?;
        let mut sim =
            Simulation::new(&s, &limits, cfg.threads_per_job).map_err(|e| e.to_string())?;
        let done = trials.borrow().len() as f64;
        loop {
            sim.advance(BATCH_STEPS);
            if !sim.is_running() {
                break;
            }
            let h = Heartbeat {
                step: sim.step(),
                progress: ((done + sim.progress()) / max_trials as f64).min(0.999),
                ..Heartbeat::default()
            };
            hb.set(h);
            let step = sim.step();
            let why = lease.between(h, |elapsed| {
                if step >= cfg.limits.max_steps {
                    Some(format!(
                        "trial {done} (ϑ = {theta}, ξ = {xi}) stopped at step {step}: the \
                         server's limit is {} steps per run; set stop.max_steps (or an earlier \
                         stop criterion) within it",
                        cfg.limits.max_steps
                    ))
                } else if elapsed > cfg.limits.max_wall_seconds {
                    Some(format!(
                        "stopped after {elapsed:.0} s in trial {done}: the server's limit is {} s \
                         for the whole calibration; use a coarser lattice (particle_size_mm), an \
                         earlier stop criterion or fewer trials (max_trials)",
                        cfg.limits.max_wall_seconds
                    ))
                } else {
                    None
                }
            });
            if let Some(why) = why {
                *stop.borrow_mut() = Some(why);
                return Err("the calibration was stopped".into());
            }
        }
        if let Some(e) = sim.summary().error {
            return Err(e);
        }
        let load = sim.curve().column(Column::Load).ok_or("no load column")?;
        let cmod = sim.curve().column(Column::Cmod).ok_or("no CMOD column")?;
        peak_of(&load, &cmod).ok_or_else(|| "the run recorded no positive load".to_string())
    };
    // After each trial: the trials so far into the store (which renews the lease too).
    let mut progress = |t: &Trial| {
        trials.borrow_mut().push(t.clone());
        if stop.borrow().is_some() {
            return;
        }
        let h = Heartbeat {
            step: hb.get().step,
            progress: (trials.borrow().len() as f64 / max_trials as f64).min(0.999),
            ..Heartbeat::default()
        };
        hb.set(h);
        let text = serde_json::to_string(&*trials.borrow()).unwrap_or_else(|_| "[]".into());
        if let Some(why) = lease.record_trials(h, &text) {
            *stop.borrow_mut() = Some(why);
        }
    };
    let cal: Calibration = search(&mut eval, request.targets, &request.options, &mut progress);
    let mut h = hb.get();
    if let Some(why) = stop.into_inner() {
        return Ok(why.into_outcome(h));
    }
    h.progress = 1.0;
    let summary = serde_json::to_string_pretty(&cal).map_err(|e| e.to_string())?;
    // Without one successful trial there is no answer: the job failed (its trials say why).
    let (status, error) = if cal.theta.is_finite() {
        (JobStatus::Done, None)
    } else {
        let why = cal
            .trials
            .iter()
            .find_map(|t| t.failed.clone())
            .unwrap_or_default();
        (JobStatus::Failed, Some(format!("{}: {why}", cal.message)))
    };
    Ok(Outcome {
        summary: Some(summary),
        ..Outcome::finished(status, h, error)
    })
}
