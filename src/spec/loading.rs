//! How the boundary is driven (explicit at a rate, or in equilibrium increments) and when a run
//! ends.

use super::check::Checker;
use super::scenario::{ScenarioSpec, UniaxialMode};
use super::{Limits, Spec};
use serde::{Deserialize, Serialize};

/// When a run ends (whichever comes first). Unset fields get scenario defaults.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
#[allow(non_snake_case)]
pub struct StopSpec {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cmod_mm: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub load_point_displacement_mm: Option<f64>,
    /// Stop once the load has fallen below this fraction of its peak after the peak.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub load_drop_fraction: Option<f64>,
    /// Linings: stop at this in-situ (or pad) stress (MPa).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stress_MPa: Option<f64>,
    /// Uniaxial: stop at this strain.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub strain: Option<f64>,
    /// Lining in rock: stop once the ring has failed (four through-thickness cracks) and σ_v has
    /// risen this share beyond the failure stress. What follows a mechanism is the rock holding
    /// the pieces, not the lining: at D = 50 mm it doubled the run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub past_failure_share: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_steps: Option<u64>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum LoadingControl {
    /// Drive the boundary as fast as the response stays quasi-static.
    #[default]
    Adaptive,
    /// The paper's fixed loading rate.
    Constant,
    /// No time stepping: each load increment solved to equilibrium (src/statics/). The beam is
    /// driven by its CMOD, other scenarios by the boundary displacement; time in the curves is
    /// the time the scenario's velocity would take to get there. Needs the variational shear
    /// force (`solver.shear_force`), which has an energy.
    Static,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LoadingSpec {
    /// How the boundary is driven. Absent: the scenario's default (`Spec::default_control`), the
    /// fastest control whose answer stays within 2 % of the constant-rate run's.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub control: Option<LoadingControl>,
    /// Adaptive: largest tolerated gap between applied load and support reaction, as a fraction.
    pub max_load_gap: f64,
    /// Adaptive, where no separate support measures a gap (the uniaxial block, the lining in
    /// rock): the largest kinetic energy as a share of the strain energy. Absent: 0.1 ×
    /// `max_load_gap`, except the lining in exterior rock's 1e-4 (`Spec::max_kinetic_share`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_kinetic_share: Option<f64>,
    /// Adaptive: the boundary speed never exceeds this multiple of the scenario's velocity.
    pub max_speedup: f64,
    /// Adaptive: once damage has begun, the boundary may slow down to this multiple of the
    /// scenario's velocity to hold the load gap (1 = never slower than the scenario's velocity;
    /// fine lattices need less: 0.1 at D = 2.5 mm, docs/model.md).
    pub min_speedup: f64,
    /// Velocity ramp at the start (steps); avoids the impact of a sudden start.
    pub ramp_steps: u64,
    /// Adaptive: the boundary also slows down as the damage dissipation approaches this share of
    /// the work put in, so that it has braked before a crack runs. Off by default: with fading
    /// cluster members it no longer lowers the largest load gap (docs/model.md).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_dissipation_share: Option<f64>,
    /// Lining in rock with the exterior boundary, explicit controls: begin at
    /// [`ELASTIC_START_SHARE`] of the far field at which the first bond leaves its elastic range,
    /// from the lattice's elastic equilibrium there (solved once, src/statics/elastic_start.rs),
    /// instead of loading up to it step by step. `false`: from zero.
    pub elastic_start: bool,
}

/// Where the elastic start begins, as a share of the first bond's elastic limit (and at most
/// half the stop stress).
pub const ELASTIC_START_SHARE: f64 = 0.97;

impl Default for LoadingSpec {
    fn default() -> Self {
        LoadingSpec {
            control: None,
            max_load_gap: 0.005,
            max_kinetic_share: None,
            max_speedup: 1000.0,
            min_speedup: 0.1,
            ramp_steps: 2000,
            max_dissipation_share: None,
            elastic_start: true,
        }
    }
}

impl StopSpec {
    pub(super) fn check(&self, c: &mut Checker, limits: &Limits) {
        let st = self;
        for (name, v) in [
            ("stop.cmod_mm", st.cmod_mm),
            (
                "stop.load_point_displacement_mm",
                st.load_point_displacement_mm,
            ),
            ("stop.stress_MPa", st.stress_MPa),
            ("stop.strain", st.strain),
        ] {
            if let Some(v) = v {
                c.range(name, v, 0.0, 1e6, false, "");
            }
        }
        if let Some(f) = st.load_drop_fraction {
            c.range("stop.load_drop_fraction", f, 0.0, 1.0, false, "");
        }
        if let Some(f) = st.past_failure_share {
            c.range("stop.past_failure_share", f, 0.0, 10.0, true, "");
        }
        if let Some(n) = st.max_steps {
            if n == 0 || n > limits.max_steps {
                c.err(
                    "stop.max_steps",
                    format!("must be in [1, {}]; got {n}", limits.max_steps),
                );
            }
        }
    }
}

impl LoadingSpec {
    pub(super) fn check(&self, c: &mut Checker) {
        let l = self;
        c.range("loading.max_load_gap", l.max_load_gap, 0.0, 0.5, false, "");
        if let Some(k) = l.max_kinetic_share {
            c.range("loading.max_kinetic_share", k, 0.0, 0.5, false, "");
        }
        c.range("loading.max_speedup", l.max_speedup, 1.0, 1e6, true, "");
        c.range("loading.min_speedup", l.min_speedup, 0.0, 1.0, false, "");
        if let Some(share) = l.max_dissipation_share {
            c.range("loading.max_dissipation_share", share, 0.0, 1.0, false, "");
        }
        if l.ramp_steps > 10_000_000 {
            c.err(
                "loading.ramp_steps",
                format!("must be at most 10000000; got {}", l.ramp_steps),
            );
        }
    }
}

/// The stop criteria a scenario uses when the spec leaves them out.
pub fn default_stop(spec: &Spec) -> StopSpec {
    let s = &spec.stop;
    let mut out = s.clone();
    match &spec.scenario {
        ScenarioSpec::ThreePointBending(_) => {
            if s.cmod_mm.is_none()
                && s.load_point_displacement_mm.is_none()
                && s.load_drop_fraction.is_none()
            {
                out.cmod_mm = Some(0.3);
            }
        }
        ScenarioSpec::Uniaxial(u) => {
            if s.strain.is_none() {
                let m = spec.material.resolve();
                let eps_peak = m.tensile_strength_pa / m.youngs_modulus_pa;
                out.strain = Some(match u.mode {
                    _ if m.elastic => 1e-4,
                    UniaxialMode::Tension => 4.0 * eps_peak,
                    // Without shear damage the lattice crushes near 125 MPa for C20 (strain
                    // ~4e-3, docs/model.md "Compression"): 20 ε_t stopped it before its peak.
                    UniaxialMode::Compression => 60.0 * eps_peak,
                });
            }
            if s.load_drop_fraction.is_none() && !spec.material.resolve().elastic {
                out.load_drop_fraction = Some(0.3);
            }
        }
        ScenarioSpec::LiningTest(_) => {
            if s.load_drop_fraction.is_none() {
                out.load_drop_fraction = Some(0.5);
            }
            if s.stress_MPa.is_none() {
                out.stress_MPa = Some(200.0);
            }
        }
        ScenarioSpec::LiningInRock(_) => {
            if s.stress_MPa.is_none() {
                out.stress_MPa = Some(60.0);
            }
            // Nothing the summary reports changes after the fourth through-crack; 3% more shows
            // the mechanism's hinges opening (10% had been a fifth of the default run).
            if s.past_failure_share.is_none() {
                out.past_failure_share = Some(0.03);
            }
        }
    }
    if out.max_steps.is_none() {
        out.max_steps = Some(50_000_000);
    }
    out
}
