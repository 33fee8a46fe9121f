//! Calibration of the quasi-brittle factors ϑ and ξ against a measured beam: find the pair whose
//! run gives a target peak load and a target CMOD at the peak.
//!
//! The paper found ϑ = 1.5, ξ = 0.5 "through a number of trials"; this does the trials itself. The
//! search is a damped Newton iteration on the log-residuals
//! r = (ln(P/P*), ln(C/C*)) in log-parameters (ln ϑ, ln ξ), with a finite-difference Jacobian,
//! Broyden updates between fresh Jacobians, backtracking when a step does not reduce |r|, and
//! bounds on both factors (ξ above the bilinear law's limit 0.375). Each trial is a full run.
//!
//! Pure computation: no I/O; a callback sees every trial (for progress and a trials table), so the
//! command line and the server can both wrap it.

use crate::sim::Column;
use crate::spec::{LawSpec, Limits, ScenarioSpec, Spec, SpecError};
use crate::Simulation;
use serde::{Deserialize, Serialize};

/// What the run must hit.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[allow(non_snake_case)]
pub struct Targets {
    pub peak_load_kN: f64,
    pub cmod_at_peak_mm: f64,
}

/// Search settings; the defaults suit the paper's beam.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Options {
    /// Starting ϑ, ξ (default: the paper's 1.5, 0.5).
    pub start: (f64, f64),
    pub theta_bounds: (f64, f64),
    pub xi_bounds: (f64, f64),
    /// Converged when both |ln(P/P*)| and |ln(C/C*)| are below this (default 0.002 ≈ 0.2%).
    pub tolerance: f64,
    /// Largest number of runs.
    pub max_trials: usize,
    /// Finite-difference step in ln ϑ and ln ξ.
    pub fd_step: f64,
    /// Largest Newton step in ln ϑ, ln ξ.
    pub max_step: f64,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            start: (1.5, 0.5),
            theta_bounds: (0.3, 5.0),
            xi_bounds: (0.4, 5.0),
            tolerance: 0.002,
            max_trials: 40,
            fd_step: 0.04,
            max_step: 0.5,
        }
    }
}

/// One run of the search.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[allow(non_snake_case)]
pub struct Trial {
    pub index: usize,
    /// Why it was run: `start`, `jacobian`, `step`, `backtrack`.
    pub purpose: String,
    pub theta: f64,
    pub xi: f64,
    pub peak_load_kN: f64,
    pub cmod_at_peak_mm: f64,
    /// max(|ln(P/P*)|, |ln(C/C*)|); infinite for a failed run.
    pub error: f64,
    pub failed: Option<String>,
}

/// The search's answer: the best trial and all of them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[allow(non_snake_case)]
pub struct Calibration {
    pub theta: f64,
    pub xi: f64,
    pub peak_load_kN: f64,
    pub cmod_at_peak_mm: f64,
    pub targets: Targets,
    pub error: f64,
    pub converged: bool,
    pub message: String,
    pub trials: Vec<Trial>,
}

/// Share of the peak above which the curve counts as "at the peak" for [`peak_of`].
pub const PEAK_BAND: f64 = 0.95;

/// Peak load and the CMOD at the peak of a load–CMOD curve.
///
/// The CMOD at the peak is the centroid, along the curve, of the part above 95% of the peak,
/// weighted by the height above that level: ∫ w c |dc| / ∫ w |dc| with w = max(0, load − 0.95
/// peak). The top of a quasi-brittle curve of a coarse lattice is flat with several humps of
/// nearly the same height, and the CMOD of the single highest point jumps from one hump to
/// another when ϑ or ξ change a little; the centroid moves continuously. For a smooth,
/// symmetric top it is the CMOD of the maximum.
pub fn peak_of(load: &[f64], cmod: &[f64]) -> Option<(f64, f64)> {
    let n = load.len().min(cmod.len());
    if n == 0 {
        return None;
    }
    let peak = load[..n].iter().cloned().fold(f64::MIN, f64::max);
    if peak.is_nan() || peak <= 0.0 {
        return None;
    }
    let lim = PEAK_BAND * peak;
    let (mut sw, mut swc) = (0.0, 0.0);
    for i in 1..n {
        let w = 0.5 * ((load[i - 1] - lim).max(0.0) + (load[i] - lim).max(0.0));
        let dc = (cmod[i] - cmod[i - 1]).abs();
        sw += w * dc;
        swc += w * dc * 0.5 * (cmod[i] + cmod[i - 1]);
    }
    if sw > 0.0 {
        Some((peak, swc / sw))
    } else {
        let i = (0..n).find(|&i| load[i] == peak).unwrap_or(0);
        Some((peak, cmod[i]))
    }
}

/// The spec with the quasi-brittle factors set to ϑ, ξ.
pub fn with_factors(spec: &Spec, theta: f64, xi: f64) -> Result<Spec, SpecError> {
    let mut s = spec.clone();
    match &mut s.law {
        LawSpec::QuasiBrittle(q) => {
            q.theta = theta;
            q.xi = xi;
        }
        LawSpec::Brittle(_) => return Err(SpecError::single(
            "law.kind",
            "calibration adjusts ϑ and ξ of the quasi-brittle law; the spec uses the brittle law",
        )),
    }
    Ok(s)
}

/// Checks that a spec can be calibrated: a valid three-point bending beam with the quasi-brittle law.
pub fn check_spec(spec: &Spec, limits: &Limits) -> Result<(), SpecError> {
    if !matches!(spec.scenario, ScenarioSpec::ThreePointBending(_)) {
        return Err(SpecError::single(
            "scenario.kind",
            "calibration needs a three_point_bending spec (peak load and CMOD at peak)",
        ));
    }
    with_factors(spec, 1.0, 1.0)?;
    spec.validate(limits)
}

/// One full run of the beam with ϑ, ξ: (peak load kN, CMOD at peak mm).
pub fn measure(
    spec: &Spec,
    limits: &Limits,
    theta: f64,
    xi: f64,
    threads: usize,
) -> Result<(f64, f64), String> {
    let s = with_factors(spec, theta, xi).map_err(|e| e.to_string())?;
    let mut sim = Simulation::new(&s, limits, threads).map_err(|e| e.to_string())?;
    sim.run();
    if let Some(e) = sim.summary().error {
        return Err(e);
    }
    let load = sim.curve().column(Column::Load).ok_or("no load column")?;
    let cmod = sim.curve().column(Column::Cmod).ok_or("no CMOD column")?;
    peak_of(&load, &cmod).ok_or_else(|| "the run recorded no positive load".to_string())
}

/// Calibrate ϑ and ξ of a beam spec: each trial is a full run (`threads` as for [`Simulation::new`]).
pub fn calibrate(
    spec: &Spec,
    limits: &Limits,
    targets: Targets,
    options: &Options,
    threads: usize,
    progress: &mut dyn FnMut(&Trial),
) -> Result<Calibration, SpecError> {
    check_spec(spec, limits)?;
    let positive = |v: f64| v.is_finite() && v > 0.0;
    if !positive(targets.peak_load_kN) || !positive(targets.cmod_at_peak_mm) {
        return Err(SpecError::single(
            "targets",
            "the target peak load and CMOD at peak must be positive",
        ));
    }
    let mut eval = |t: f64, x: f64| measure(spec, limits, t, x, threads);
    Ok(search(&mut eval, targets, options, progress))
}

/// The search itself, on any model `eval(ϑ, ξ) → (peak, cmod at peak)`.
pub fn search(
    eval: &mut dyn FnMut(f64, f64) -> Result<(f64, f64), String>,
    targets: Targets,
    o: &Options,
    progress: &mut dyn FnMut(&Trial),
) -> Calibration {
    let lo = [o.theta_bounds.0.ln(), o.xi_bounds.0.ln()];
    let hi = [o.theta_bounds.1.ln(), o.xi_bounds.1.ln()];
    let clamp = |p: [f64; 2]| [p[0].clamp(lo[0], hi[0]), p[1].clamp(lo[1], hi[1])];
    let mut trials: Vec<Trial> = Vec::new();
    // Runs one trial; returns its log-residuals (None for a failed run).
    let mut run = |p: [f64; 2], purpose: &str, trials: &mut Vec<Trial>| -> Option<[f64; 2]> {
        let (theta, xi) = (p[0].exp(), p[1].exp());
        let r = eval(theta, xi);
        let (peak, cmod, res, failed) = match r {
            Ok((pk, c)) if pk > 0.0 && c > 0.0 => {
                let res = [
                    (pk / targets.peak_load_kN).ln(),
                    (c / targets.cmod_at_peak_mm).ln(),
                ];
                (pk, c, Some(res), None)
            }
            Ok((pk, c)) => (pk, c, None, Some(format!("peak {pk} kN, CMOD {c} mm"))),
            Err(e) => (f64::NAN, f64::NAN, None, Some(e)),
        };
        let t = Trial {
            index: trials.len(),
            purpose: purpose.into(),
            theta,
            xi,
            peak_load_kN: peak,
            cmod_at_peak_mm: cmod,
            error: res.map(norm).unwrap_or(f64::INFINITY),
            failed,
        };
        progress(&t);
        trials.push(t);
        res
    };

    let mut p = clamp([o.start.0.ln(), o.start.1.ln()]);
    let message: String;
    let mut converged = false;
    let Some(mut r) = run(p, "start", &mut trials) else {
        return finish(trials, targets, false, "the starting run failed".into());
    };
    let mut jac: Option<[[f64; 2]; 2]> = None;
    let mut fresh = false;
    loop {
        if norm(r) < o.tolerance {
            converged = true;
            message = format!("converged: both targets within {:.2}%", 100.0 * o.tolerance);
            break;
        }
        if trials.len() >= o.max_trials {
            message = format!("stopped after {} trials", trials.len());
            break;
        }
        if jac.is_none() && trials.len() + 2 > o.max_trials {
            message = format!("stopped after {} trials", trials.len());
            break;
        }
        if jac.is_none() {
            // Forward differences, away from a bound.
            let mut j = [[0.0; 2]; 2];
            let mut ok = true;
            for k in 0..2 {
                let mut h = o.fd_step;
                if p[k] + h > hi[k] {
                    h = -h;
                }
                let mut q = p;
                q[k] += h;
                match run(q, "jacobian", &mut trials) {
                    Some(rq) => {
                        j[0][k] = (rq[0] - r[0]) / h;
                        j[1][k] = (rq[1] - r[1]) / h;
                    }
                    None => ok = false,
                }
            }
            if !ok {
                message = "a finite-difference run failed".into();
                break;
            }
            jac = Some(j);
            fresh = true;
        }
        let j = jac.unwrap();
        let mut dx = newton_step(&j, r);
        let big = dx[0].abs().max(dx[1].abs());
        if big > o.max_step {
            dx = [dx[0] * o.max_step / big, dx[1] * o.max_step / big];
        }
        // Backtracking: halve the step until |r| decreases.
        let mut accepted = None;
        let mut scale = 1.0;
        for attempt in 0..4 {
            if trials.len() >= o.max_trials {
                break;
            }
            let q = clamp([p[0] + scale * dx[0], p[1] + scale * dx[1]]);
            if (q[0] - p[0]).abs() < 1e-9 && (q[1] - p[1]).abs() < 1e-9 {
                break;
            }
            let purpose = if attempt == 0 { "step" } else { "backtrack" };
            if let Some(rq) = run(q, purpose, &mut trials) {
                if norm(rq) < norm(r) {
                    accepted = Some((q, rq));
                    break;
                }
            }
            scale *= 0.5;
        }
        match accepted {
            Some((q, rq)) => {
                // Broyden's update of the Jacobian along the step taken.
                let s = [q[0] - p[0], q[1] - p[1]];
                let y = [rq[0] - r[0], rq[1] - r[1]];
                let ss = s[0] * s[0] + s[1] * s[1];
                let mut j = j;
                for a in 0..2 {
                    let js = j[a][0] * s[0] + j[a][1] * s[1];
                    for b in 0..2 {
                        j[a][b] += (y[a] - js) * s[b] / ss;
                    }
                }
                jac = Some(j);
                fresh = false;
                p = q;
                r = rq;
            }
            None => {
                if trials.len() >= o.max_trials {
                    message = format!("stopped after {} trials", trials.len());
                    break;
                }
                if fresh {
                    message =
                        "no step reduces the error (at a bound, or the runs are too noisy)".into();
                    break;
                }
                // A stale Broyden Jacobian: take a fresh one here.
                jac = None;
            }
        }
    }
    finish(trials, targets, converged, message)
}

fn norm(r: [f64; 2]) -> f64 {
    r[0].abs().max(r[1].abs())
}

/// Solves J dx = −r; falls back to a gradient step when J is (nearly) singular.
fn newton_step(j: &[[f64; 2]; 2], r: [f64; 2]) -> [f64; 2] {
    let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
    let scale = j.iter().flatten().map(|v| v * v).sum::<f64>();
    if det.abs() > 1e-6 * scale && det.is_finite() {
        [
            -(j[1][1] * r[0] - j[0][1] * r[1]) / det,
            -(-j[1][0] * r[0] + j[0][0] * r[1]) / det,
        ]
    } else {
        let g = [
            j[0][0] * r[0] + j[1][0] * r[1],
            j[0][1] * r[0] + j[1][1] * r[1],
        ];
        let s = if scale > 0.0 { 1.0 / scale } else { 0.0 };
        [-g[0] * s, -g[1] * s]
    }
}

fn finish(trials: Vec<Trial>, targets: Targets, converged: bool, message: String) -> Calibration {
    let best = trials
        .iter()
        .filter(|t| t.failed.is_none())
        .min_by(|a, b| a.error.total_cmp(&b.error));
    match best {
        Some(b) => Calibration {
            theta: b.theta,
            xi: b.xi,
            peak_load_kN: b.peak_load_kN,
            cmod_at_peak_mm: b.cmod_at_peak_mm,
            targets,
            error: b.error,
            converged,
            message,
            trials: trials.clone(),
        },
        None => Calibration {
            theta: f64::NAN,
            xi: f64::NAN,
            peak_load_kN: f64::NAN,
            cmod_at_peak_mm: f64::NAN,
            targets,
            error: f64::INFINITY,
            converged: false,
            message,
            trials,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn search_recovers_the_factors_of_a_smooth_model() {
        // A made-up model with the beam's trends: peak grows with ϑ and ξ, CMOD with ξ.
        let model = |t: f64, x: f64| -> Result<(f64, f64), String> {
            Ok((
                2.0 * t.powf(0.8) * x.powf(0.3),
                0.03 * t.powf(0.2) * x.powf(0.9),
            ))
        };
        let targets = {
            let (p, c) = model(1.3, 0.7).unwrap();
            Targets {
                peak_load_kN: p,
                cmod_at_peak_mm: c,
            }
        };
        let mut eval = |t, x| model(t, x);
        let c = search(&mut eval, targets, &Options::default(), &mut |_| {});
        assert!(c.converged, "{}", c.message);
        assert!((c.theta / 1.3 - 1.0).abs() < 0.01, "{c:?}");
        assert!((c.xi / 0.7 - 1.0).abs() < 0.01, "{c:?}");
    }

    #[test]
    fn peak_of_a_parabola_finds_its_vertex_between_points() {
        let cmod: Vec<f64> = (0..100).map(|i| i as f64 * 0.01).collect();
        let load: Vec<f64> = cmod
            .iter()
            .map(|c| 5.0 - 20.0 * (c - 0.503f64).powi(2))
            .collect();
        let (p, c) = peak_of(&load, &cmod).unwrap();
        assert!((p - 5.0).abs() < 1e-3);
        assert!((c - 0.503).abs() < 1e-3, "{c}");
    }
}
