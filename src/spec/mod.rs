//! The JSON spec: one format for the command line, the server and the browser.
//!
//! Users write millimetres, kilonewtons, megapascals and N/m; the spec converts to SI when a
//! simulation is built. Every field has a default (see `README.md`); unknown fields are refused.
//! [`Spec::validate`] checks every field before any work and names the field in its errors.
//!
//! One file per section: [`scenario`] (the specimen), [`material`] (the concrete and its
//! heterogeneity), [`law`] (the bond law), [`loading`] (the boundary's drive and the stop),
//! [`solver`] (the explicit step's settings and the output); each section checks its own fields
//! into the one `check::Checker`, and [`Spec::validate`] adds what spans sections.

mod check;
pub mod law;
pub mod loading;
pub mod material;
pub mod scenario;
pub mod solver;

pub use crate::error::{FieldError, SpecError};

pub use law::{BrittleSpec, LawSpec, QuasiBrittleSpec, DEFAULT_FRICTION};
pub use loading::{default_stop, LoadingControl, LoadingSpec, StopSpec, ELASTIC_START_SHARE};
pub use material::{AggregateSpec, HeterogeneitySpec, MaterialSpec};
pub use scenario::{
    BeamSpec, InSituBoundary, LiningInRockSpec, LiningTestSpec, ScenarioSpec, UniaxialMode,
    UniaxialSpec,
};
pub use solver::{BondKinematics, OutputSpec, ShearForce, SolverSpec};

use crate::material::Plane;
use check::{check_material, shown, Checker};
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Spec {
    pub scenario: ScenarioSpec,
    #[serde(default)]
    pub material: MaterialSpec,
    /// Lattice spacing D = particle diameter (mm).
    #[serde(default = "default_particle_size")]
    pub particle_size_mm: f64,
    #[serde(default)]
    pub law: LawSpec,
    #[serde(default)]
    pub heterogeneity: HeterogeneitySpec,
    /// Plane stress or plane strain; default: stress for the beam and the uniaxial test, strain for
    /// the linings.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plane: Option<Plane>,
    #[serde(default = "default_seed")]
    pub seed: u64,
    #[serde(default)]
    pub stop: StopSpec,
    #[serde(default)]
    pub loading: LoadingSpec,
    #[serde(default)]
    pub solver: SolverSpec,
    #[serde(default)]
    pub output: OutputSpec,
    #[serde(default)]
    pub lattice: LatticeSpec,
}

/// The lattice: which one, and how it lies against the specimen.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LatticeSpec {
    /// The regular triangular lattice (the paper's), or nodes at random with a minimum distance,
    /// bonded by a Delaunay triangulation (`crate::irregular`).
    pub kind: LatticeKind,
    /// Irregular: no two nodes closer than this × D, in (0.3, 0.95].
    pub min_distance_ratio: f64,
    /// Irregular: the node placement's seed (default: the spec's `seed`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// The lattice's rows turned by this angle (degrees, [0, 60)) against the specimen's x axis.
    /// The lining in rock with the far-field boundary only: there the far field, the crack
    /// sectors and the in-situ stresses turn instead of the lattice (same thing, other frame).
    pub orientation_deg: f64,
}

impl Default for LatticeSpec {
    fn default() -> Self {
        LatticeSpec {
            kind: LatticeKind::Regular,
            min_distance_ratio: 0.8,
            seed: None,
            orientation_deg: 0.0,
        }
    }
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LatticeKind {
    #[default]
    Regular,
    Irregular,
}

impl LatticeSpec {
    pub fn is_irregular(&self) -> bool {
        self.kind == LatticeKind::Irregular
    }
}

/// `lattice.min_distance_ratio` must lie in (0.3, 0.95]: below, nodes may crowd to a third of D
/// apart and bonds' lengths spread widely; above, random addition jams far below the target density.
pub const MIN_DISTANCE_RATIO_RANGE: (f64, f64) = (0.3, 0.95);

fn default_particle_size() -> f64 {
    5.0
}
fn default_seed() -> u64 {
    1
}

/// Resource limits a spec must fit (the server narrows them).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Limits {
    /// Largest number of lattice sites (≈ particles) in the bounding grid.
    pub max_sites: u64,
    pub max_steps: u64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_sites: 8_000_000,
            max_steps: 2_000_000_000,
        }
    }
}

impl Spec {
    /// Parse a spec from JSON text, with a clear error for malformed JSON or wrong fields.
    pub fn from_json(text: &str) -> Result<Spec, SpecError> {
        crate::error::from_json_named(text, "spec", &["scenario", "law"])
    }

    /// The loading control the run uses: the spec's, or the scenario's default.
    pub fn loading_control(&self) -> LoadingControl {
        self.loading
            .control
            .unwrap_or_else(|| self.default_control())
    }

    /// The adaptive control's largest kinetic over strain energy where it has no load gap to hold.
    /// The lining in exterior rock's is 1e-4: cracking goes on through its ring while σ_v rises, and the
    /// crack growth lags a fast far field. Its failure stress at D = 50 mm (C60, λ = 1) came
    /// +4.7 % over the constant 5 mm/s run's at 5e-4, +2.4 % at 2e-4, +1.3 % at 1e-4
    /// (docs/performance.md, "Linings").
    pub fn max_kinetic_share(&self) -> f64 {
        self.loading
            .max_kinetic_share
            .unwrap_or(match &self.scenario {
                ScenarioSpec::LiningInRock(r) if r.boundary == InSituBoundary::Exterior => 1e-4,
                _ => 0.1 * self.loading.max_load_gap,
            })
    }

    /// The fastest control whose answer stays within 2 % of the constant-rate run's
    /// (docs/performance.md, "Which control a spec gets"): the equilibrium increments for the
    /// quasi-brittle beam and lining test (3.4 s instead of 142 s for the default beam, 12 s
    /// instead of ~19 min for the default lining test, the peaks within 0.5 %); the adaptive
    /// explicit run where the static path is slower or answers differently: the block in
    /// compression, the lining in rock (its
    /// whole block is iterated), the brittle law (an equilibrium path has no stress waves: the
    /// brittle beam peaks 9 % higher), Weibull m below 6 (scattered bonds that break one by one:
    /// the D = 5 mm beam's static peak is 3.3 % under the adaptive run's at m = 4, 0.3 % at m = 6;
    /// at m = 2.5 static takes 95 s against ~40 s explicit), aggregates (not measured) and the
    /// paper's pair shear force (no energy to minimise), and a spec that sets `solver.time_step_s`;
    /// the constant rate for the block in tension.
    pub fn default_control(&self) -> LoadingControl {
        let scenario_has_it = matches!(
            self.scenario,
            ScenarioSpec::ThreePointBending(_) | ScenarioSpec::LiningTest(_)
        );
        // The tension block's 10 mm/s is quasi-static already: the adaptive control slows under it
        // around the peak and took 3× the constant run's steps (notched C20 block, D = 5 mm).
        if matches!(&self.scenario, ScenarioSpec::Uniaxial(u) if u.mode == UniaxialMode::Tension) {
            return LoadingControl::Constant;
        }
        if scenario_has_it
            // The static solver is the regular lattice's.
            && !self.lattice.is_irregular()
            && matches!(self.law, LawSpec::QuasiBrittle(_))
            && self.heterogeneity.weibull_m.is_none_or(|m| m >= 6.0)
            && self.heterogeneity.aggregates.is_none()
            && self.solver.shear_force == ShearForce::Variational
            // A spec that sets the time step asks for time steps.
            && self.solver.time_step_s.is_none()
        {
            LoadingControl::Static
        } else {
            LoadingControl::Adaptive
        }
    }

    pub fn plane(&self) -> Plane {
        self.plane.unwrap_or(match self.scenario {
            ScenarioSpec::Uniaxial(_) | ScenarioSpec::ThreePointBending(_) => Plane::Stress,
            ScenarioSpec::LiningTest(_) | ScenarioSpec::LiningInRock(_) => Plane::Strain,
        })
    }

    /// The out-of-plane thickness Δ (m).
    pub fn thickness_m(&self) -> f64 {
        1e-3 * match &self.scenario {
            ScenarioSpec::Uniaxial(s) => s.thickness_mm,
            ScenarioSpec::ThreePointBending(s) => s.thickness_mm,
            ScenarioSpec::LiningTest(s) => s.thickness_mm,
            ScenarioSpec::LiningInRock(s) => s.thickness_mm,
        }
    }

    /// Bounding box of the specimen (mm): width, height.
    pub fn extent_mm(&self) -> (f64, f64) {
        match &self.scenario {
            ScenarioSpec::Uniaxial(s) => (s.width_mm, s.height_mm),
            ScenarioSpec::ThreePointBending(s) => (s.length_mm, s.depth_mm),
            ScenarioSpec::LiningTest(s) => {
                let r = 2.0 * (s.inner_radius_mm + s.lining_thickness_mm);
                (r, r)
            }
            ScenarioSpec::LiningInRock(s) if s.boundary == InSituBoundary::Exterior => {
                let r = 2.0 * (s.inner_radius_mm + s.lining_thickness_mm + s.rock_annulus_mm);
                (r, r)
            }
            ScenarioSpec::LiningInRock(s) => (s.block_size_mm, s.block_size_mm),
        }
    }

    /// Number of sites of the lattice's bounding grid: the memory the run needs is proportional.
    pub fn estimated_sites(&self) -> f64 {
        let (w, h) = self.extent_mm();
        let d = self.particle_size_mm;
        (w / d + 3.0) * (h / (d * 3f64.sqrt() / 2.0) + 3.0)
    }

    /// The spec with every default written out (what `dlsm run` saves as `spec.json`).
    pub fn filled(&self) -> Spec {
        let mut s = self.clone();
        s.plane = Some(self.plane());
        s.material = self.material.filled();
        if let ScenarioSpec::LiningInRock(r) = &mut s.scenario {
            r.rock = r.rock.filled();
        }
        s.stop = default_stop(self);
        s.loading.control = Some(self.loading_control());
        s.loading.max_kinetic_share = Some(self.max_kinetic_share());
        s
    }

    /// What the irregular lattice runs so far: the uniaxial block and the beam with the quasi-brittle law on
    /// explicit steps (its mechanics: docs/model.md, "The irregular lattice's mechanics"). The rest
    /// is refused by name rather than run on a model that has not been checked for it.
    fn check_irregular(&self, c: &mut Checker) {
        let (lo, hi) = MIN_DISTANCE_RATIO_RANGE;
        let r = self.lattice.min_distance_ratio;
        if !(r.is_finite() && r > lo && r <= hi) {
            c.err(
                "lattice.min_distance_ratio",
                format!("must lie in ({lo}, {hi}]; got {}", shown(r)),
            );
        }
        match self.scenario {
            ScenarioSpec::LiningTest(_) => {
                // Measured (docs/model.md, "The irregular lattice as a run"): on a 300 mm wall
                // three to six nodes thick the crown cracks at 1.9–2.1 times the thin-ring load,
                // the regular lattice at 0.78–0.82; which is nearer the ring is not known yet.
                c.err(
                    "lattice.kind",
                    "the lining test on the irregular lattice cracks at about twice the thin-ring load at D = 50–100 mm, and at 2.3 times the regular lattice's, which is not explained yet; use \"regular\" for it (docs/model.md, \"The irregular lattice as a run\")".to_string(),
                );
            }
            ScenarioSpec::LiningInRock(_) => {
                c.err(
                    "lattice.kind",
                    "the irregular lattice runs the uniaxial block and the beam so far, not \"lining_in_rock\" (its exterior rock and elastic start are the regular lattice's); use \"regular\" for it".to_string(),
                );
            }
            _ => {}
        }
        if !matches!(self.law, LawSpec::QuasiBrittle(_)) {
            c.err(
                "law.kind",
                "the irregular lattice takes the quasi-brittle law (law.kind \"quasi_brittle\"), its envelope per bond from the bond's own length".to_string(),
            );
        } else if let LawSpec::QuasiBrittle(q) = &self.law {
            if q.shear_damage {
                c.err(
                    "law.shear_damage",
                    "the irregular lattice's law reads each bond's whole opening (normal and tangential together); a separate shear damage does not apply: leave it false".to_string(),
                );
            }
        }
        if self.heterogeneity.weibull_m.is_some() || self.heterogeneity.aggregates.is_some() {
            c.err(
                "heterogeneity",
                "the irregular lattice takes a homogeneous material so far (no weibull_m, no aggregates); its nodes' randomness is lattice.seed's".to_string(),
            );
        }
        if self.loading.control == Some(LoadingControl::Static) {
            c.err(
                "loading.control",
                "\"static\" is the regular lattice's equilibrium solver; the irregular lattice runs \"constant\" or \"adaptive\" explicit steps".to_string(),
            );
        }
        if self.lattice.orientation_deg != 0.0 {
            c.err(
                "lattice.orientation_deg",
                "an irregular lattice has no rows to turn; leave it 0".to_string(),
            );
        }
    }

    /// Check every field; all problems are reported at once.
    pub fn validate(&self, limits: &Limits) -> Result<(), SpecError> {
        let mut c = Checker { errors: Vec::new() };
        let plane = self.plane();
        c.range(
            "particle_size_mm",
            self.particle_size_mm,
            0.0,
            1e5,
            false,
            "mm",
        );
        let mat = self.material.resolve();
        check_material(&mut c, "material", &mat, plane);
        let d = self.particle_size_mm;
        self.scenario.check(&mut c, d, plane);
        self.law.check(&mut c);
        self.heterogeneity.check(&mut c, d);
        self.stop.check(&mut c, limits);
        self.loading.check(&mut c);
        let l = &self.loading;
        let phi = self.lattice.orientation_deg;
        if !(phi.is_finite() && (0.0..60.0).contains(&phi)) {
            c.err(
                "lattice.orientation_deg",
                format!(
                    "must be a number in [0, 60) degrees (the lattice repeats every 60°); got {}",
                    shown(phi)
                ),
            );
        } else if phi != 0.0
            && !matches!(&self.scenario, ScenarioSpec::LiningInRock(r) if r.boundary != InSituBoundary::Uniform)
        {
            c.err(
                "lattice.orientation_deg",
                "a turned lattice is for the lining in rock with the far-field or exterior boundary (scenario.kind \"lining_in_rock\", boundary \"far_field\" or \"exterior\"), where the far field turns instead; the other specimens' faces lie along the lattice rows".to_string(),
            );
        }
        if self.lattice.is_irregular() {
            self.check_irregular(&mut c);
        }
        if self.stop.past_failure_share.is_some()
            && !matches!(&self.scenario, ScenarioSpec::LiningInRock(_))
        {
            c.err(
                "stop.past_failure_share",
                "only the lining in rock records a failure stress (four through-cracks in its ring); use stop.load_drop_fraction or stop.stress_MPa".to_string(),
            );
        }
        if let ScenarioSpec::LiningInRock(r) = &self.scenario {
            if l.control == Some(LoadingControl::Static) && r.boundary == InSituBoundary::Exterior {
                c.err(
                    "loading.control",
                    "\"static\" needs the lining in rock's far-field boundary (scenario.boundary \"far_field\"): the exterior rock's forces follow the displacements, which the static solver does not take; use \"adaptive\"".to_string(),
                );
            }
            if l.control == Some(LoadingControl::Static) && r.boundary == InSituBoundary::Uniform {
                c.err(
                    "loading.control",
                    "\"static\" needs the lining in rock's far-field boundary (scenario.boundary \"far_field\"): the uniform one holds σ_h / σ_v at λ by adjusting its velocities from the reactions as the run goes, which an equilibrium increment cannot".to_string(),
                );
            }
        }
        if l.control == Some(LoadingControl::Static)
            && self.solver.shear_force != ShearForce::Variational
        {
            c.err(
                "loading.control",
                "\"static\" solves for the minimum of the bond energy and needs solver.shear_force \"variational\" (the paper's pair force has no energy): set it, or use \"adaptive\" or \"constant\"".to_string(),
            );
        }
        self.solver.check(&mut c);
        self.output.check(&mut c);
        if c.errors.iter().all(|e| e.field != "particle_size_mm") {
            let sites = self.estimated_sites();
            if sites.is_nan() || sites > limits.max_sites as f64 {
                c.err(
                    "particle_size_mm",
                    format!(
                        "the lattice would have about {sites:.0} sites, over the limit of {}; use a particle size of at least {:.3} mm",
                        limits.max_sites,
                        self.particle_size_mm * (sites / limits.max_sites as f64).sqrt() * 1.01
                    ),
                );
            }
        }
        if c.errors.is_empty() {
            Ok(())
        } else {
            Err(SpecError { errors: c.errors })
        }
    }
}
