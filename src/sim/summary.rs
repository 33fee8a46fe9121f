//! The run's summary: what `summary.json` says, from the curves, the probes and the events.

use super::curve::Column;
use super::Simulation;
use crate::probe::Location;
use crate::spec::ScenarioSpec;
use crate::statics::StaticStats;
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[allow(non_snake_case)]
pub struct CrackEvent {
    pub location: Location,
    /// The scenario's stress (`stress_MPa`): the pad stress, or the lining in rock's σ_v.
    pub stress_MPa: f64,
    /// Lining in rock: both boundary stresses at the event.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma_v_MPa: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma_h_MPa: Option<f64>,
    pub step: u64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    Running,
    Done,
    Failed,
}

/// `summary.json` of a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[allow(non_snake_case)]
pub struct Summary {
    pub scenario: String,
    pub status: Status,
    pub stop_reason: String,
    pub particles: usize,
    pub bonds: usize,
    pub steps: u64,
    pub time_step_s: f64,
    pub simulated_time_s: f64,
    /// Filled in by the caller that owns a clock.
    pub wall_seconds: f64,
    /// Peak of the reported load, the support reaction's median over 510 steps (kN).
    pub peak_load_kN: f64,
    pub cmod_at_peak_mm: Option<f64>,
    pub load_point_displacement_at_peak_mm: f64,
    pub broken_bonds: usize,
    /// Energy released by bond damage (J).
    pub dissipated_energy_J: f64,
    pub damping_energy_J: f64,
    pub external_work_J: f64,
    /// Strain and kinetic energy at the last check (every 10th step) or curve point: the steps in
    /// between do not sum them. A finished run's are its last step's.
    pub strain_energy_J: f64,
    pub kinetic_energy_J: f64,
    /// Elastic energy that refitting strain clusters put in (negative: took out) when damaged
    /// bonds faded out of them (J): no force does that work; the balance counts it beside W_ext.
    #[serde(default)]
    pub cluster_refit_energy_J: f64,
    /// |W_ext + refit − (strain + kinetic + damage + damping)| / W_ext at the end of the run.
    pub energy_balance_error: f64,
    /// The largest such error over the run's points after the first 5% of the external work.
    pub energy_balance_error_max: f64,
    /// Largest |applied − reaction| / reaction over the curve's points after the start-up ramp
    /// with the reaction above half the run's peak (0 where the load is put in and reacted at the
    /// same particles).
    pub load_gap_max: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dissipated_energy_per_ligament_area_N_m: Option<f64>,
    /// Beam: the ligament the lattice carries, from its notch tip (halfway between the highest
    /// cut and the lowest intact bond across the notch's mid-line) to its top face (top row + h/2);
    /// the drawn one is depth − notch depth, and the peak load goes roughly with its square.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lattice_ligament_mm: Option<f64>,
    /// `loading.control = "static"`: the solver's increments (the `steps` above), equilibrium
    /// iterations, factorisations and CG iterations.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub static_solver: Option<StaticStats>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub E_GPa: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub nu: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tensile_strength_MPa: Option<f64>,
    /// Uniaxial compression: the peak stress of a block that cracked (MPa).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub compressive_strength_MPa: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub first_crack_stress_MPa: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub failure_stress_MPa: Option<f64>,
    /// Lining in rock: σ_v (MPa) at which four cracks had crossed half the lining's thickness,
    /// the ring's hinges. It moves less with the particle size than the failure stress (four
    /// cracks through all of it), though it is not converged either (docs/model.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hinge_stress_MPa: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub crack_sequence: Option<Vec<CrackEvent>>,
    /// Linings: what `stress_MPa`, the first-crack and the failure stresses are.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stress_measure: Option<String>,
    /// Lining in exterior rock: the σ_v (MPa) the run began at from its elastic equilibrium
    /// (`loading.elastic_start`); the curve's first row is the unloaded origin.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub elastic_start_MPa: Option<f64>,
    pub error: Option<String>,
}

impl Simulation {
    pub fn summary(&self) -> Summary {
        let is_beam = matches!(self.spec.scenario, ScenarioSpec::ThreePointBending(_));
        let is_lining = matches!(
            self.spec.scenario,
            ScenarioSpec::LiningTest(_) | ScenarioSpec::LiningInRock(_)
        );
        let mut s = Summary {
            scenario: self.spec.scenario.kind().into(),
            status: self.status.clone(),
            stop_reason: self.stop_reason.clone(),
            particles: self.particles(),
            bonds: self.bonds(),
            steps: self.step(),
            time_step_s: self.dt,
            simulated_time_s: self.time_s(),
            wall_seconds: 0.0,
            peak_load_kN: self.stopping.peak.0,
            cmod_at_peak_mm: if is_beam { Some(self.stopping.peak.1) } else { None },
            load_point_displacement_at_peak_mm: if is_beam { f64::NAN } else { self.stopping.peak.1 },
            broken_bonds: self.cracking.broken,
            dissipated_energy_J: self.energy.damage,
            damping_energy_J: self.energy.damping,
            external_work_J: self.energy.external,
            strain_energy_J: self.energy.strain,
            kinetic_energy_J: self.energy.kinetic,
            cluster_refit_energy_J: self.energy.refit,
            energy_balance_error: self.energy_error(),
            energy_balance_error_max: self.energy.balance_max,
            load_gap_max: self.load_gap_max(),
            dissipated_energy_per_ligament_area_N_m: None,
            lattice_ligament_mm: self
                .setup
                .probes
                .lattice_ligament
                .map(|g| g.depth_m() * 1e3),
            static_solver: self.static_stats(),
            E_GPa: None,
            nu: None,
            tensile_strength_MPa: None,
            compressive_strength_MPa: None,
            first_crack_stress_MPa: None,
            failure_stress_MPa: None,
            hinge_stress_MPa: None,
            crack_sequence: None,
            stress_measure: match &self.spec.scenario {
                ScenarioSpec::LiningTest(_) => Some(
                    "the pad stress: the invert's reaction over the pad's chord × thickness".into(),
                ),
                ScenarioSpec::LiningInRock(r) => Some(match r.boundary {
                    crate::spec::InSituBoundary::FarField => "sigma_v_MPa, the vertical in-situ stress (the paper's hρg): the far field the top face's reaction carries; sigma_h_MPa beside it".into(),
                    crate::spec::InSituBoundary::Uniform => "sigma_v_MPa, the vertical in-situ stress (the paper's hρg): the top face's reaction over its area; sigma_h_MPa beside it".into(),
                    crate::spec::InSituBoundary::Exterior => "sigma_v_MPa, the vertical in-situ stress (the paper's hρg): the far field of the infinite rock beyond the modelled disc, as driven; sigma_h_MPa = λ sigma_v beside it".into(),
                }),
                _ => None,
            },
            error: self.error.clone(),
            elastic_start_MPa: self.control.elastic_start_pa.map(|p| p / 1e6),
        };
        if is_beam {
            if let ScenarioSpec::ThreePointBending(b) = &self.spec.scenario {
                let lig = (b.depth_mm - b.notch_depth_mm) * 1e-3 * self.spec.thickness_m();
                s.dissipated_energy_per_ligament_area_N_m = Some(self.energy.damage / lig);
            }
            // Load-point displacement at peak is not tracked separately for the beam.
            s.load_point_displacement_at_peak_mm = self.value_at_peak(Column::LoadPoint);
        }
        if let ScenarioSpec::Uniaxial(u) = &self.spec.scenario {
            // Per area of the cross-section between the notch tips (the whole width without).
            let lig = (u.width_mm - 2.0 * u.notch_depth_mm) * 1e-3 * self.spec.thickness_m();
            s.dissipated_energy_per_ligament_area_N_m = Some(self.energy.damage / lig);
            let (e2, nu2, peak) = self.fit_elastic();
            let (e, nu) = match self.spec.plane() {
                crate::material::Plane::Stress => (e2, nu2),
                crate::material::Plane::Strain => {
                    let nu = nu2 / (1.0 + nu2);
                    (e2 * (1.0 - nu * nu), nu)
                }
            };
            // A notched block has no gauge the notches do not disturb: at 10 mm notches in the
            // 100 × 200 mm block, gauges in its lower fifth gave E 1.5 % low and ν 5 % high, in
            // its middle half 4 % and 14 % (elastic C20, D = 2.5 mm). Its E and ν are the
            // un-notched block's, so it reports none.
            if u.notch_depth_mm == 0.0 {
                s.E_GPa = Some(e / 1e9);
                s.nu = Some(nu);
            }
            // Only a block that cracked has shown its strength: a bond broke, or the load fell past
            // its peak (a notched block's crack opens on softening bonds, none broken yet).
            let load = self.record.curve.column(Column::Load).unwrap_or_default();
            let peak_load = load.iter().fold(0.0f64, |a, b| a.max(b.abs()));
            let fell = load
                .last()
                .is_some_and(|l| self.energy.damage > 0.0 && l.abs() < 0.8 * peak_load);
            let strength = (self.cracking.broken > 0 || fell).then_some(peak);
            match &self.spec.scenario {
                ScenarioSpec::Uniaxial(u) if u.mode == crate::spec::UniaxialMode::Compression => {
                    s.compressive_strength_MPa = strength
                }
                _ => s.tensile_strength_MPa = strength,
            }
        }
        if is_lining {
            s.first_crack_stress_MPa = self.cracking.cracks.first().map(|c| c.stress_MPa);
            s.failure_stress_MPa = match &self.spec.scenario {
                ScenarioSpec::LiningTest(_) => self
                    .record
                    .curve
                    .column(Column::Stress)
                    .map(|v| v.into_iter().fold(0.0, f64::max)),
                _ => self.cracking.failure_stress,
            };
            s.hinge_stress_MPa = self.cracking.hinge_stress;
            s.crack_sequence = Some(self.cracking.cracks.clone());
        }
        s
    }

    /// The gap is judged against the run's final peak: judged online, against the peak so far, the
    /// first points after the ramp count with loads a few per cent of the peak and noisy gaps.
    pub(super) fn load_gap_max(&self) -> f64 {
        let p = &self.setup.probes;
        let (Some(load), Some(applied), Some(step)) = (
            self.record.curve.column(Column::Load),
            self.record.curve.column(Column::AppliedLoad),
            self.record.curve.column(Column::Step),
        ) else {
            return 0.0;
        };
        let peak = self.stopping.peak.0;
        if p.applied.slots == p.reaction.slots || peak.is_nan() || peak <= 0.0 {
            return 0.0;
        }
        let ramp = self.control.ramp_steps as f64;
        load.iter()
            .zip(&applied)
            .zip(&step)
            .filter(|((l, _), s)| **l > 0.5 * peak && **s > ramp)
            .map(|((l, a), _)| (a - l).abs() / l)
            .fold(0.0, f64::max)
    }

    pub(super) fn value_at_peak(&self, c: Column) -> f64 {
        let (Some(load), Some(v)) = (
            self.record.curve.column(Column::Load),
            self.record.curve.column(c),
        ) else {
            return f64::NAN;
        };
        let mut best = (f64::MIN, f64::NAN);
        for (l, x) in load.iter().zip(v) {
            if *l > best.0 {
                best = (*l, x);
            }
        }
        best.1
    }

    /// Uniaxial: 2D modulus and Poisson's ratio from the curve's linear part, peak stress (MPa).
    pub(super) fn fit_elastic(&self) -> (f64, f64, f64) {
        let (Some(sig), Some(ax), Some(lat)) = (
            self.record.curve.column(Column::Stress),
            self.record.curve.column(Column::AxialStrain),
            self.record.curve.column(Column::LateralStrain),
        ) else {
            return (f64::NAN, f64::NAN, f64::NAN);
        };
        // The stress column is positive along the load (compressive in compression); E relates it
        // to the strain of the same sign.
        let along = match &self.spec.scenario {
            ScenarioSpec::Uniaxial(u) if u.mode == crate::spec::UniaxialMode::Compression => -1.0,
            _ => 1.0,
        };
        let sig: Vec<f64> = sig.iter().map(|s| along * s).collect();
        let peak = sig.iter().cloned().fold(f64::MIN, |a, b| a.max(b.abs()));
        // The elastic part: before the first damage (and the peak), from 20 % of the largest
        // strain reached before it (past the start-up), below half the peak. Scaled by the run's
        // largest strain instead (on the softening branch), the window took softened points and
        // gave C20's E 1.5 % low.
        let broken = self
            .record
            .curve
            .column(Column::BrokenBonds)
            .unwrap_or_default();
        let dissipated = self
            .record
            .curve
            .column(Column::DamageDissipation)
            .unwrap_or_default();
        let n = sig.len();
        let i_peak = (0..n)
            .max_by(|&a, &b| sig[a].abs().total_cmp(&sig[b].abs()))
            .unwrap_or(0);
        let onset = (0..n)
            .find(|&i| {
                broken.get(i).is_some_and(|b| *b > 0.0)
                    || dissipated.get(i).is_some_and(|d| *d > 0.0)
            })
            .unwrap_or(n);
        let end = onset.min(i_peak + 1);
        let ax_scale = ax[..end].iter().fold(0.0, |a: f64, b| a.max(b.abs()));
        let (mut sxy, mut sxx, mut sly) = (0.0, 0.0, 0.0);
        for i in 0..end {
            if ax[i].abs() < 0.2 * ax_scale || sig[i].abs() > 0.5 * peak {
                continue;
            }
            let e = ax[i];
            sxx += e * e;
            sxy += e * sig[i] * 1e6;
            sly += e * lat[i];
        }
        if sxx == 0.0 {
            return (f64::NAN, f64::NAN, peak);
        }
        (sxy / sxx, -sly / sxx, peak)
    }
}
