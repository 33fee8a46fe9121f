//! `dlsm calibrate`: find ϑ and ξ so that a beam spec hits a target peak load and CMOD at peak.
//! The search is `dlsm::calibrate`; this writes its trials and result and shows progress.

use anyhow::{bail, Context, Result};
use clap::Args;
use dlsm::calibrate::{calibrate as search, Calibration, Options, Targets, Trial};
use dlsm::Limits;
use std::fs;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Args)]
#[allow(non_snake_case)]
pub struct CalibrateArgs {
    /// A three_point_bending spec with the quasi-brittle law (its ϑ, ξ are the search's unknowns).
    pub spec: PathBuf,
    /// Target peak load (kN).
    #[arg(long = "target-peak-kN")]
    pub target_peak_kN: f64,
    /// Target CMOD at the peak (mm).
    #[arg(long = "target-cmod-at-peak-mm")]
    pub target_cmod_at_peak_mm: f64,
    /// Output directory: trials.csv, result.json, spec.json (the spec with the found ϑ, ξ).
    #[arg(long, default_value = "out/calibrate")]
    pub out: PathBuf,
    /// Starting ϑ.
    #[arg(long, default_value_t = 1.5)]
    pub start_theta: f64,
    /// Starting ξ.
    #[arg(long, default_value_t = 0.5)]
    pub start_xi: f64,
    /// Converged when both targets are met within this relative error.
    #[arg(long, default_value_t = 0.002)]
    pub tolerance: f64,
    /// Largest number of runs.
    #[arg(long, default_value_t = 40)]
    pub max_trials: usize,
    /// Worker threads per run (0 = all cores).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
}

pub fn trials_csv(trials: &[Trial]) -> String {
    let mut s = String::from("trial,purpose,theta,xi,peak_load_kN,cmod_at_peak_mm,error,failed\n");
    for t in trials {
        s.push_str(&format!(
            "{},{},{},{},{},{},{},{}\n",
            t.index,
            t.purpose,
            t.theta,
            t.xi,
            t.peak_load_kN,
            t.cmod_at_peak_mm,
            t.error,
            t.failed.as_deref().unwrap_or("").replace([',', '\n'], ";")
        ));
    }
    s
}

fn write(out: &Path, c: &Calibration, spec: &dlsm::Spec) -> Result<()> {
    fs::write(out.join("trials.csv"), trials_csv(&c.trials))?;
    fs::write(out.join("result.json"), serde_json::to_string_pretty(c)?)?;
    if c.theta.is_finite() {
        let s = dlsm::calibrate::with_factors(spec, c.theta, c.xi)
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        fs::write(out.join("spec.json"), serde_json::to_string_pretty(&s)?)?;
    }
    Ok(())
}

pub fn calibrate(a: CalibrateArgs) -> Result<()> {
    let spec = crate::read_spec(&a.spec)?;
    let targets = Targets {
        peak_load_kN: a.target_peak_kN,
        cmod_at_peak_mm: a.target_cmod_at_peak_mm,
    };
    let options = Options {
        start: (a.start_theta, a.start_xi),
        tolerance: a.tolerance,
        max_trials: a.max_trials,
        ..Options::default()
    };
    fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create the output directory {}", a.out.display()))?;
    let start = Instant::now();
    eprintln!(
        "calibrating ϑ, ξ of {} to peak {} kN, CMOD at peak {} mm",
        a.spec.display(),
        targets.peak_load_kN,
        targets.cmod_at_peak_mm
    );
    let mut show = |t: &Trial| {
        match &t.failed {
            None => eprintln!(
                "trial {:>2} {:<9} ϑ = {:.5} ξ = {:.5}: peak {:.4} kN, CMOD {:.5} mm, error {:.3}% [{:.0} s]",
                t.index,
                t.purpose,
                t.theta,
                t.xi,
                t.peak_load_kN,
                t.cmod_at_peak_mm,
                100.0 * t.error,
                start.elapsed().as_secs_f64()
            ),
            Some(e) => eprintln!(
                "trial {:>2} {:<9} ϑ = {:.5} ξ = {:.5}: failed: {e}",
                t.index, t.purpose, t.theta, t.xi
            ),
        }
    };
    let c = search(
        &spec,
        &Limits::default(),
        targets,
        &options,
        a.threads,
        &mut show,
    )
    .map_err(|e| anyhow::anyhow!("cannot calibrate this spec:\n{e}"))?;
    write(&a.out, &c, &spec)?;
    eprintln!(
        "{}: ϑ = {:.4}, ξ = {:.4} (peak {:.4} kN, CMOD at peak {:.5} mm, error {:.3}%) after {} trials in {:.1} s -> {}",
        c.message,
        c.theta,
        c.xi,
        c.peak_load_kN,
        c.cmod_at_peak_mm,
        100.0 * c.error,
        c.trials.len(),
        start.elapsed().as_secs_f64(),
        a.out.display()
    );
    println!(
        "{}",
        serde_json::json!({"theta": c.theta, "xi": c.xi, "converged": c.converged,
            "peak_load_kN": c.peak_load_kN, "cmod_at_peak_mm": c.cmod_at_peak_mm,
            "error": c.error, "trials": c.trials.len()})
    );
    if !c.converged {
        bail!("not converged: {}", c.message);
    }
    Ok(())
}
