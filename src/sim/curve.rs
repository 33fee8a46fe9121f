//! The recorded curve: its columns (units in their names), which ones a scenario records, and a
//! row per point.

use super::Simulation;
use crate::frame::Snapshot;
use crate::spec::ScenarioSpec;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// A curve column. Its name, units in it, is what curves.csv, the stream and the browser carry;
/// which ones a scenario records: [`Simulation::columns`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Column {
    Time,
    Step,
    LoadPoint,
    Load,
    Cmod,
    Gauge,
    BrokenBonds,
    KineticEnergy,
    StrainEnergy,
    AppliedLoad,
    ExternalWork,
    DamageDissipation,
    DampingDissipation,
    RefitEnergy,
    EnergyBalanceError,
    LoadingRate,
    Stress,
    /// Lining in rock: the boundary stresses, compression positive; `stress_MPa` is σ_v.
    SigmaV,
    SigmaH,
    AxialStrain,
    LateralStrain,
}

impl Column {
    /// The column's name in curves.csv and on the wire.
    pub const fn name(self) -> &'static str {
        match self {
            Column::Time => "time_s",
            Column::Step => "step",
            Column::LoadPoint => "load_point_displacement_mm",
            Column::Load => "load_kN",
            Column::Cmod => "cmod_mm",
            Column::Gauge => "gauge_strain",
            Column::BrokenBonds => "broken_bonds",
            Column::KineticEnergy => "kinetic_energy_J",
            Column::StrainEnergy => "strain_energy_J",
            Column::AppliedLoad => "applied_load_kN",
            Column::ExternalWork => "external_work_J",
            Column::DamageDissipation => "damage_dissipation_J",
            Column::DampingDissipation => "damping_dissipation_J",
            Column::RefitEnergy => "cluster_refit_energy_J",
            Column::EnergyBalanceError => "energy_balance_error",
            Column::LoadingRate => "loading_rate",
            Column::Stress => "stress_MPa",
            Column::SigmaV => "sigma_v_MPa",
            Column::SigmaH => "sigma_h_MPa",
            Column::AxialStrain => "axial_strain",
            Column::LateralStrain => "lateral_strain",
        }
    }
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

/// What a run records: the curve, and the damage frames not yet taken.
#[derive(Debug)]
pub(super) struct Record {
    pub curve: Curve,
    pub columns: Vec<Column>,
    pub curve_every: u64,
    pub points: u64,
    /// The step of the curve's last row: a step is recorded once, however it ends.
    pub last_point_step: Option<u64>,
    pub frames: VecDeque<Snapshot>,
    pub last_snapshot_step: Option<u64>,
}

/// Recorded curve: a row per point, columns named with units.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Curve {
    pub columns: Vec<String>,
    pub rows: Vec<Vec<f64>>,
}

impl Curve {
    pub fn column(&self, column: Column) -> Option<Vec<f64>> {
        let i = self.columns.iter().position(|c| c == column.name())?;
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

pub(super) fn columns_for(s: &ScenarioSpec) -> Vec<Column> {
    use Column::*;
    let head = [Time, LoadPoint, Load];
    let tail = [
        BrokenBonds,
        KineticEnergy,
        StrainEnergy,
        AppliedLoad,
        ExternalWork,
        DamageDissipation,
        DampingDissipation,
        RefitEnergy,
        EnergyBalanceError,
        LoadingRate,
        Step,
    ];
    let mid: &[Column] = match s {
        ScenarioSpec::ThreePointBending(_) => &[Cmod, Gauge],
        ScenarioSpec::Uniaxial(_) => &[Stress, AxialStrain, LateralStrain],
        ScenarioSpec::LiningTest(_) => &[Stress],
        ScenarioSpec::LiningInRock(_) => &[Stress, SigmaV, SigmaH],
    };
    head.iter().chain(mid).chain(tail.iter()).copied().collect()
}

impl Simulation {
    pub(super) fn value(&self, c: Column) -> f64 {
        let p = &self.setup.probes;
        let (ux, uy) = self.engine.displacements();
        match c {
            Column::Time => self.time_s(),
            Column::Step => self.step() as f64,
            Column::LoadPoint => {
                p.load_point
                    .displacement(|k| self.engine.slot_particle(k), ux, uy)
                    * 1e3
            }
            Column::Load => self.load_kn(),
            Column::AppliedLoad => self.applied_kn(),
            Column::Cmod => p.cmod.map(|q| q.value(ux, uy) * 1e3).unwrap_or(f64::NAN),
            Column::Gauge => p.gauge.map(|q| q.value(ux, uy)).unwrap_or(f64::NAN),
            Column::BrokenBonds => self.cracking.broken as f64,
            Column::KineticEnergy => self.energy.kinetic,
            Column::StrainEnergy => self.energy.strain,
            Column::ExternalWork => self.energy.external,
            Column::DamageDissipation => self.energy.damage,
            Column::DampingDissipation => self.energy.damping,
            Column::RefitEnergy => self.energy.refit,
            Column::EnergyBalanceError => self.energy_error(),
            Column::LoadingRate => self.control.rate,
            Column::Stress => self.stress_mpa(),
            Column::SigmaV => self.in_situ_mpa().map_or(f64::NAN, |s| s.0),
            Column::SigmaH => self.in_situ_mpa().map_or(f64::NAN, |s| s.1),
            Column::AxialStrain => p.axial.map(|q| q.value(ux, uy)).unwrap_or(f64::NAN),
            Column::LateralStrain => p.lateral.map(|q| q.value(ux, uy)).unwrap_or(f64::NAN),
        }
    }

    pub(super) fn record_point(&mut self) {
        if self.record.last_point_step == Some(self.step()) {
            return;
        }
        self.record.last_point_step = Some(self.step());
        let row: Vec<f64> = self.record.columns.iter().map(|&c| self.value(c)).collect();
        self.record.curve.rows.push(row);
        self.record.points += 1;
        let e = &self.energy;
        if e.external > 0.0 {
            let err = self.energy_error();
            // During the start-up ramp the work is a few nJ and its bookkeeping is dominated by
            // the half-step offsets of the first wave front (2% at step 100, 0.05% at step 2000
            // on the D = 5 mm beam): judge the balance after it.
            if e.external > 0.05 * self.peak_work_scale()
                && (self.step() > self.control.ramp_steps || self.engine.statics().is_some())
            {
                self.energy.balance_max = self.energy.balance_max.max(err);
            }
        }
    }
}
