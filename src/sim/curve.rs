//! The recorded curve: its columns (units in their names), which ones a scenario records, and a
//! row per point.

use super::Simulation;
use crate::spec::ScenarioSpec;
use serde::{Deserialize, Serialize};

/// The curve columns, with units in their names. Which ones a scenario records: [`Simulation::columns`].
pub mod col {
    pub const TIME: &str = "time_s";
    pub const STEP: &str = "step";
    pub const LOAD_POINT: &str = "load_point_displacement_mm";
    pub const LOAD: &str = "load_kN";
    pub const CMOD: &str = "cmod_mm";
    pub const GAUGE: &str = "gauge_strain";
    pub const BROKEN: &str = "broken_bonds";
    pub const KINETIC: &str = "kinetic_energy_J";
    pub const STRAIN_E: &str = "strain_energy_J";
    pub const APPLIED: &str = "applied_load_kN";
    pub const EXT_WORK: &str = "external_work_J";
    pub const DAMAGE_E: &str = "damage_dissipation_J";
    pub const DAMPING_E: &str = "damping_dissipation_J";
    pub const REFIT_E: &str = "cluster_refit_energy_J";
    pub const BALANCE: &str = "energy_balance_error";
    pub const RATE: &str = "loading_rate";
    pub const STRESS: &str = "stress_MPa";
    /// Lining in rock: the boundary stresses, compression positive; `stress_MPa` is σ_v.
    pub const SIGMA_V: &str = "sigma_v_MPa";
    pub const SIGMA_H: &str = "sigma_h_MPa";
    pub const AXIAL: &str = "axial_strain";
    pub const LATERAL: &str = "lateral_strain";
}

/// How often the controller and the stop criteria look at the probes (steps). The explicit steps
/// in between do not sum the state energies (`StepParams::state_energies`).
pub const CHECK_EVERY: u64 = 10;

/// Steps between curve points when the spec does not say (`output.curve_every_steps`).
pub const DEFAULT_CURVE_EVERY: u64 = 100;

/// Whether the step that ends at `step` sums the state energies: it is checked (`CHECK_EVERY`) or
/// recorded (every `curve_every` steps). The run and the benchmark take their steps by this rule.
pub fn sums_state_energies(step: u64, curve_every: u64) -> bool {
    step.is_multiple_of(CHECK_EVERY) || step.is_multiple_of(curve_every)
}

/// Recorded curve: a row per point, columns named with units.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Curve {
    pub columns: Vec<String>,
    pub rows: Vec<Vec<f64>>,
}

impl Curve {
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let i = self.columns.iter().position(|c| c == name)?;
        Some(self.rows.iter().map(|r| r[i]).collect())
    }

    pub fn to_csv(&self) -> String {
        let mut s = self.columns.join(",");
        s.push('\n');
        for r in &self.rows {
            let line: Vec<String> = r.iter().map(|v| format!("{v}")).collect();
            s.push_str(&line.join(","));
            s.push('\n');
        }
        s
    }
}

pub(super) fn columns_for(s: &ScenarioSpec) -> Vec<&'static str> {
    use col::*;
    let head = [TIME, LOAD_POINT, LOAD];
    let tail = [
        BROKEN, KINETIC, STRAIN_E, APPLIED, EXT_WORK, DAMAGE_E, DAMPING_E, REFIT_E, BALANCE, RATE,
        STEP,
    ];
    let mid: &[&'static str] = match s {
        ScenarioSpec::ThreePointBending(_) => &[CMOD, GAUGE],
        ScenarioSpec::Uniaxial(_) => &[STRESS, AXIAL, LATERAL],
        ScenarioSpec::LiningTest(_) => &[STRESS],
        ScenarioSpec::LiningInRock(_) => &[STRESS, SIGMA_V, SIGMA_H],
    };
    head.iter().chain(mid).chain(tail.iter()).copied().collect()
}

impl Simulation {
    pub(super) fn value(&self, c: &str) -> f64 {
        let p = &self.built.probes;
        let st = &self.state;
        let m = &self.built.model;
        match c {
            col::TIME => st.time_s,
            col::STEP => st.step as f64,
            col::LOAD_POINT => p.load_point.displacement(m, st) * 1e3,
            col::LOAD => self.load_kn(),
            col::APPLIED => self.applied_kn(),
            col::CMOD => p.cmod.map(|q| q.value(st) * 1e3).unwrap_or(f64::NAN),
            col::GAUGE => p.gauge.map(|q| q.value(st)).unwrap_or(f64::NAN),
            col::BROKEN => self.broken as f64,
            col::KINETIC => self.last_kinetic,
            col::STRAIN_E => self.last_strain,
            col::EXT_WORK => self.energies.external,
            col::DAMAGE_E => self.energies.damage,
            col::DAMPING_E => self.energies.damping,
            col::REFIT_E => self.energies.refit,
            col::BALANCE => self.energy_error(),
            col::RATE => self.rate,
            col::STRESS => self.stress_mpa(),
            col::SIGMA_V => self.in_situ_mpa().map_or(f64::NAN, |s| s.0),
            col::SIGMA_H => self.in_situ_mpa().map_or(f64::NAN, |s| s.1),
            col::AXIAL => p.axial.map(|q| q.value(st)).unwrap_or(f64::NAN),
            col::LATERAL => p.lateral.map(|q| q.value(st)).unwrap_or(f64::NAN),
            _ => f64::NAN,
        }
    }

    pub(super) fn record_point(&mut self) {
        if self.last_point_step == Some(self.state.step) {
            return;
        }
        self.last_point_step = Some(self.state.step);
        let row: Vec<f64> = self.columns.iter().map(|c| self.value(c)).collect();
        self.curve.rows.push(row);
        self.points += 1;
        let e = &self.energies;
        if e.external > 0.0 {
            let err = self.energy_error();
            // During the start-up ramp the work is a few nJ and its bookkeeping is dominated by
            // the half-step offsets of the first wave front (2% at step 100, 0.05% at step 2000
            // on the D = 5 mm beam): judge the balance after it.
            if e.external > 0.05 * self.peak_work_scale()
                && (self.state.step > self.spec.loading.ramp_steps || self.statics.is_some())
            {
                self.balance_max = self.balance_max.max(err);
            }
        }
    }
}
