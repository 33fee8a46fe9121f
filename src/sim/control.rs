//! Every few steps: the peak, the adaptive loading control, λ held on the lining in rock, and the
//! stop criteria with the run's progress toward them.

use super::{Simulation, PEAK_WINDOW_CHECKS};
use crate::spec::{LoadingControl, StopSpec};
use std::collections::VecDeque;

/// How fast the boundary is driven: the adaptive speed-up, λ held, the exterior's far field.
#[derive(Debug)]
pub(super) struct LoadControl {
    /// Adaptive speed-up factor over the scenario's velocity.
    pub speedup: f64,
    pub measure_filtered: f64,
    /// External work and damage dissipation at the previous check (for their rates).
    pub last_check_energies: (f64, f64),
    /// The loading rate of the last step, over the scenario's velocity.
    pub rate: f64,
    /// Lining in rock: the minor faces' velocity over the major's (`StressRatio`).
    pub stress_ratio_q: f64,
    /// Time at loading rate 1 so far (s): the exterior rock's far field is its rate times this.
    pub loaded_s: f64,
    /// The far field p_v (Pa) an elastic start began at.
    pub elastic_start_pa: Option<f64>,
    /// Steps of the start-up velocity ramp: `loading.ramp_steps`, or none where the run began
    /// already moving (an elastic start in its quasi-static motion).
    pub ramp_steps: u64,
}

/// The stop criteria and what they read: the peak, the reaction's recent window, progress.
#[derive(Debug)]
pub(super) struct Stopping {
    pub criteria: StopSpec,
    /// (load, its abscissa, external work) at the peak of the reaction's median.
    pub peak: (f64, f64, f64),
    /// (reaction, peak abscissa, external work) at the last [`PEAK_WINDOW_CHECKS`] checks.
    pub recent: VecDeque<(f64, f64, f64)>,
    /// Simulated time before which a load drop is not a failure: ten P-wave transits of the
    /// lattice's box, the start-up transient in which the reaction still rings around a small
    /// value (a very weak bond, e.g. of a Weibull m = 1.5, can break in it).
    pub settle_s: f64,
    pub progress: f64,
}

impl Simulation {
    /// Controller and stop criteria.
    pub(super) fn check(&mut self) {
        let load = self.load_kn();
        let applied = self.applied_kn();
        let (lpd, cmod, axial, separate_supports) = {
            let (ux, uy) = self.engine.displacements();
            let p = &self.setup.probes;
            (
                p.load_point
                    .displacement(|k| self.engine.slot_particle(k), ux, uy)
                    * 1e3,
                p.cmod.map(|q| q.value(ux, uy) * 1e3),
                p.axial.map(|q| q.value(ux, uy).abs()),
                p.applied.slots != p.reaction.slots,
            )
        };
        // The peak reads the median of the reaction over the last 510 steps
        // (a load cell's filter): a brittle crack event rings the specimen, and as the lining's
        // crown cracked under quasi-static loading its support reaction spiked from 114 kN to
        // 282 kN for a few hundred steps (a 100-step mean still read 147 kN). The median drops
        // such spikes and follows a slow curve; the peak's abscissa is the window's middle sample,
        // so it does not lag. For the beam the abscissa is the CMOD, else the load-point travel.
        self.stopping
            .recent
            .push_back((load, cmod.unwrap_or(lpd), self.energy.external));
        // Equilibria do not ring: the static solver's peak is the largest load itself.
        if self.engine.statics().is_some() && self.stopping.recent.len() > 1 {
            self.stopping.recent.pop_front();
        }
        if self.stopping.recent.len() > PEAK_WINDOW_CHECKS {
            self.stopping.recent.pop_front();
        }
        // On the stack: this runs every 10 steps.
        let mut window = [0.0f64; PEAK_WINDOW_CHECKS];
        let loads = &mut window[..self.stopping.recent.len()];
        for (l, r) in loads.iter_mut().zip(&self.stopping.recent) {
            *l = r.0;
        }
        loads.sort_unstable_by(f64::total_cmp);
        let load_median = loads[loads.len() / 2];
        if load_median > self.stopping.peak.0 {
            let middle = self.stopping.recent[self.stopping.recent.len() / 2];
            self.stopping.peak = (load_median, middle.1, middle.2);
        }
        let gap = if separate_supports && self.stopping.peak.0 > 0.0 {
            (applied - load).abs() / load.abs().max(0.5 * self.stopping.peak.0)
        } else {
            0.0
        };
        if self.spec.loading_control() == LoadingControl::Adaptive {
            self.adapt(gap, separate_supports);
        }
        self.hold_stress_ratio();
        // Stop criteria.
        let stop = self.stopping.criteria.clone();
        let mut prog: f64 = 0.0;
        if let (Some(lim), Some(c)) = (stop.cmod_mm, cmod) {
            prog = prog.max(c / lim);
            if c >= lim {
                return self.finish(format!("CMOD reached {lim} mm"));
            }
        }
        if let Some(lim) = stop.load_point_displacement_mm {
            prog = prog.max(lpd / lim);
            if lpd >= lim {
                return self.finish(format!("load-point displacement reached {lim} mm"));
            }
        }
        if let Some(f) = stop.load_drop_fraction {
            // Past the first broken bond, the load's fall from its peak toward the stop.
            if self.stopping.peak.0 > 0.0 && self.cracking.broken > 0 && f < 1.0 {
                let fall =
                    (self.stopping.peak.0 - load_median) / ((1.0 - f) * self.stopping.peak.0);
                prog = prog.max(fall.clamp(0.0, 1.0));
            }
            // The median, as the peak: a raw dip in a crack's ringing is not a failure.
            if self.stopping.peak.0 > 0.0
                && load_median < f * self.stopping.peak.0
                && self.cracking.broken > 0
                && self.time_s() >= self.stopping.settle_s
            {
                return self.finish(format!("load fell below {f} of its peak"));
            }
        }
        if let Some(lim) = stop.stress_MPa {
            let s = self.stop_stress_mpa();
            if s.is_finite() {
                prog = prog.max(s / lim);
                if s >= lim {
                    return self.finish(format!("stress reached {lim} MPa"));
                }
            }
        }
        if let Some(share) = stop.past_failure_share {
            // Toward the ring's failure by its through-cracks (each a quarter of 0.9), then the
            // stress past it.
            prog = prog.max(0.9 * self.cracking.hinges.min(4) as f64 / 4.0);
            if let Some(f) = self.cracking.failure_stress {
                let s = self.stress_mpa();
                prog = prog.max(0.9 + 0.1 * ((s - f) / (share * f).max(1e-12)).clamp(0.0, 1.0));
                if s >= f * (1.0 + share) {
                    return self.finish(format!(
                        "the lining failed (four through-cracks) at {f:.2} MPa and σ_v rose {share} beyond it"
                    ));
                }
            }
        }
        if let (Some(lim), Some(e)) = (stop.strain, axial) {
            prog = prog.max(e / lim);
            if e >= lim {
                return self.finish(format!("strain reached {lim}"));
            }
        }
        if let Some(n) = stop.max_steps {
            prog = prog.max(self.step() as f64 / n as f64);
            if self.step() >= n {
                return self.finish(format!("max_steps {n} reached"));
            }
        }
        // Never back: a load that recovers after a crack is not the run going backwards.
        self.stopping.progress = self.stopping.progress.max(prog);
    }

    /// Drive as fast as the response stays quasi-static: the gap between the load put in and the
    /// support reaction (or, without separate supports, the kinetic over strain energy) is held
    /// under the spec's threshold.
    pub(super) fn adapt(&mut self, gap: f64, separate_supports: bool) {
        let l = &self.spec.loading;
        let target = l.max_load_gap;
        let measure = if separate_supports && self.stopping.peak.0 > 0.0 {
            gap / target
        } else if self.energy.strain > 0.0 {
            // Kinetic energy a small fraction of the strain energy.
            (self.energy.kinetic / self.energy.strain) / self.spec.max_kinetic_share()
        } else {
            0.0
        };
        // Damage dissipation as a share of the work put in since the last check: cracking begins
        // before the gap shows it, and braking late makes an inertial spike of its own.
        let (w0, d0) = self.control.last_check_energies;
        let (w1, d1) = (self.energy.external, self.energy.damage);
        self.control.last_check_energies = (w1, d1);
        let dissipation = if w1 - w0 > 0.0 {
            ((d1 - d0) / (w1 - w0)).max(0.0)
        } else {
            0.0
        };
        let measure = match l.max_dissipation_share {
            Some(share) => measure.max(dissipation / share),
            None => measure,
        };
        // A filtered measure: single crack events spike the gap for a few checks, and a controller
        // that jumps at every spike makes impacts of its own.
        self.control.measure_filtered += 0.1 * (measure - self.control.measure_filtered);
        if self.step() < self.control.ramp_steps {
            return;
        }
        let m = self
            .control
            .measure_filtered
            .max(measure.min(4.0 * self.control.measure_filtered.max(0.25)));
        // Small multiplicative changes keep the boundary's acceleration (an inertial load) small.
        // Below the scenario's velocity only once damage has begun: the elastic response does not
        // depend on the rate, and early on the damping gap is large beside the still small load.
        let floor = if self.energy.damage > 0.0 {
            l.min_speedup
        } else {
            l.min_speedup.max(1.0)
        };
        if m > 1.0 {
            self.control.speedup = (self.control.speedup * 0.97).max(floor);
        } else if m < 0.5 {
            self.control.speedup = (self.control.speedup * 1.005).min(l.max_speedup);
        }
    }

    /// λ held as σ_h / σ_v: the minor faces' velocity from the measured stresses (every check).
    pub(super) fn hold_stress_ratio(&mut self) {
        let (Some(ratio), Some((sv, sh))) = (self.setup.probes.stress_ratio, self.in_situ_mpa())
        else {
            return;
        };
        // Until the ramp is over the faces' reactions are the start-up wave's, not stresses.
        if self.step() <= self.control.ramp_steps {
            return;
        }
        let target = ratio.next_q(sv, sh);
        // Filtered: a reaction rings for a few transits after every crack.
        self.control.stress_ratio_q += 0.2 * (target - self.control.stress_ratio_q);
        let (vx, vy) = ratio.velocities(self.control.stress_ratio_q);
        if let super::Engine::Regular(run) = &mut self.engine {
            run.model.bc_rules = crate::scenario::in_situ_rules(vx, vy);
        }
    }
}
