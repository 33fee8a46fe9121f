//! The JSON spec: one format for the command line, the server and the browser.
//!
//! Users write millimetres, kilonewtons, megapascals and N/m; the spec converts to SI when a
//! simulation is built. Every field has a default (see `README.md`); unknown fields are refused.
//! [`Spec::validate`] checks every field before any work and names the field in its errors.

pub use crate::error::{FieldError, SpecError};
use crate::material::{Grade, MacroMaterial, Plane};
pub use crate::model::{BondKinematics, ShearForce};
use crate::params::XI_MIN;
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

/// The lattice against the specimen.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LatticeSpec {
    /// The lattice's rows turned by this angle (degrees, [0, 60)) against the specimen's x axis.
    /// The lining in rock with the far-field boundary only: there the far field, the crack
    /// sectors and the in-situ stresses turn instead of the lattice (same thing, other frame).
    pub orientation_deg: f64,
}

fn default_particle_size() -> f64 {
    5.0
}
fn default_seed() -> u64 {
    1
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ScenarioSpec {
    Uniaxial(UniaxialSpec),
    ThreePointBending(BeamSpec),
    LiningTest(LiningTestSpec),
    LiningInRock(LiningInRockSpec),
}

impl ScenarioSpec {
    pub fn kind(&self) -> &'static str {
        match self {
            ScenarioSpec::Uniaxial(_) => "uniaxial",
            ScenarioSpec::ThreePointBending(_) => "three_point_bending",
            ScenarioSpec::LiningTest(_) => "lining_test",
            ScenarioSpec::LiningInRock(_) => "lining_in_rock",
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum UniaxialMode {
    #[default]
    Tension,
    Compression,
}

/// A virtual lab test on a rectangular block: the bottom face on rollers, the top face pulled or pushed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct UniaxialSpec {
    pub width_mm: f64,
    pub height_mm: f64,
    pub thickness_mm: f64,
    pub mode: UniaxialMode,
    pub load_velocity_mm_s: f64,
    /// Depth of two line notches cut into the side faces between the two rows of particles
    /// nearest to mid-height (mm); 0 = none. They make the crack of a tension test run straight
    /// across the ligament between their tips (the reference for `energy_regularised`).
    pub notch_depth_mm: f64,
    /// The pulled face is held horizontally too (glued platens) instead of on rollers: after a
    /// crack has formed the two halves cannot slide past each other.
    pub clamped: bool,
}

impl Default for UniaxialSpec {
    fn default() -> Self {
        UniaxialSpec {
            width_mm: 100.0,
            height_mm: 200.0,
            thickness_mm: 100.0,
            mode: UniaxialMode::Tension,
            load_velocity_mm_s: 10.0,
            notch_depth_mm: 0.0,
            clamped: false,
        }
    }
}

/// The paper's notched beam (Dong et al. 2016 geometry, docs/equations.md defaults).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BeamSpec {
    pub length_mm: f64,
    pub depth_mm: f64,
    pub span_mm: f64,
    pub notch_depth_mm: f64,
    pub notch_width_mm: f64,
    pub thickness_mm: f64,
    pub load_velocity_mm_s: f64,
    /// Strain gauge centre above the notch tip (mm).
    pub gauge_offset_mm: f64,
    /// Strain gauge base length (mm).
    pub gauge_length_mm: f64,
    /// Radius of the elastic zones around the supports and the load pad (mm), standing for the
    /// steel bearing plates of a lab test so that the beam does not crush locally; default 1.5 D.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bearing_radius_mm: Option<f64>,
}

impl Default for BeamSpec {
    fn default() -> Self {
        BeamSpec {
            length_mm: 500.0,
            depth_mm: 100.0,
            span_mm: 400.0,
            notch_depth_mm: 40.0,
            notch_width_mm: 2.0,
            thickness_mm: 100.0,
            load_velocity_mm_s: 1.0,
            gauge_offset_mm: 10.0,
            gauge_length_mm: 20.0,
            bearing_radius_mm: None,
        }
    }
}

/// A concrete ring loaded from the top, bottom fixed (the paper's Section 4, Fig. 14b).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LiningTestSpec {
    pub inner_radius_mm: f64,
    pub lining_thickness_mm: f64,
    /// Out-of-plane length of the lining segment (mm).
    pub thickness_mm: f64,
    pub load_velocity_mm_s: f64,
    /// Half-angle of the loading pad at the crown (degrees).
    pub pad_half_angle_deg: f64,
    /// Half-angle of the support at the invert (degrees); default: the pad's.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub support_half_angle_deg: Option<f64>,
}

impl Default for LiningTestSpec {
    fn default() -> Self {
        LiningTestSpec {
            inner_radius_mm: 2700.0,
            lining_thickness_mm: 300.0,
            thickness_mm: 1000.0,
            load_velocity_mm_s: 5.0,
            pad_half_angle_deg: 8.0,
            support_half_angle_deg: None,
        }
    }
}

/// A concrete ring in an elastic rock block, outer boundaries driven inward (Section 4, Fig. 14c).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LiningInRockSpec {
    pub inner_radius_mm: f64,
    pub lining_thickness_mm: f64,
    /// Side of the square rock block (mm).
    pub block_size_mm: f64,
    pub thickness_mm: f64,
    /// λ = σ_h / σ_v, the ratio of the horizontal to the vertical in-situ stress.
    pub lambda: f64,
    /// Velocity of the faces of the major in-situ stress (mm/s); with `far_field`, of the top
    /// face's middle.
    pub load_velocity_mm_s: f64,
    pub rock: MaterialSpec,
    /// How the block's faces are driven (docs/model.md, "Lining in rock").
    pub boundary: InSituBoundary,
}

/// The lining in rock's outer boundary.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum InSituBoundary {
    /// Every face particle moves as the infinite rock around the elastic lined opening would
    /// under far-field stresses p_v and λ p_v (`closed_form`): the block answers as an infinite
    /// one while the lining is elastic, whatever its size.
    #[default]
    FarField,
    /// Each face moves as a whole, inward on rollers, the minor faces' speed adjusted from the
    /// reactions to hold σ_h / σ_v at λ (the paper's velocity boundary): the hole softens a
    /// finite block, so the lining feels more than the faces' stress (1.8× at 15 m).
    Uniform,
}

impl Default for LiningInRockSpec {
    fn default() -> Self {
        LiningInRockSpec {
            inner_radius_mm: 2700.0,
            lining_thickness_mm: 300.0,
            block_size_mm: 15000.0,
            thickness_mm: 1000.0,
            lambda: 1.0,
            load_velocity_mm_s: 5.0,
            rock: MaterialSpec {
                grade: Some(Grade::Granite),
                ..MaterialSpec::empty()
            },
            boundary: InSituBoundary::FarField,
        }
    }
}

/// A grade of Table 1 (default C20), optionally with any property overridden, or a custom material.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(non_snake_case)]
pub struct MaterialSpec {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grade: Option<Grade>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub E_GPa: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nu: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub density_kg_m3: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tensile_strength_MPa: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fracture_energy_N_m: Option<f64>,
    /// Never fails (default: true for granite, false otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub elastic: Option<bool>,
}

impl MaterialSpec {
    pub const fn empty() -> Self {
        MaterialSpec {
            grade: None,
            E_GPa: None,
            nu: None,
            density_kg_m3: None,
            tensile_strength_MPa: None,
            fracture_energy_N_m: None,
            elastic: None,
        }
    }

    /// The SI material: the grade's values (C20 when no grade is named) with overrides applied.
    pub fn resolve(&self) -> MacroMaterial {
        let mut m = self.grade.unwrap_or(Grade::C20).properties();
        if let Some(v) = self.E_GPa {
            m.youngs_modulus_pa = v * 1e9;
        }
        if let Some(v) = self.nu {
            m.poisson_ratio = v;
        }
        if let Some(v) = self.density_kg_m3 {
            m.density_kg_m3 = v;
        }
        if let Some(v) = self.tensile_strength_MPa {
            m.tensile_strength_pa = v * 1e6;
        }
        if let Some(v) = self.fracture_energy_N_m {
            m.fracture_energy_n_m = v;
        }
        if let Some(v) = self.elastic {
            m.elastic = v;
        }
        m
    }

    /// The same material written out in full (what `spec.json` records).
    pub fn filled(&self) -> MaterialSpec {
        let m = self.resolve();
        MaterialSpec {
            grade: self.grade.or(Some(Grade::C20)),
            E_GPa: Some(m.youngs_modulus_pa / 1e9),
            nu: Some(m.poisson_ratio),
            density_kg_m3: Some(m.density_kg_m3),
            tensile_strength_MPa: Some(m.tensile_strength_pa / 1e6),
            fracture_energy_N_m: Some(m.fracture_energy_n_m),
            elastic: Some(m.elastic),
        }
    }
}

impl Default for MaterialSpec {
    fn default() -> Self {
        MaterialSpec {
            grade: Some(Grade::C20),
            ..MaterialSpec::empty()
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum LawSpec {
    Brittle(BrittleSpec),
    QuasiBrittle(QuasiBrittleSpec),
}

impl Default for LawSpec {
    fn default() -> Self {
        LawSpec::QuasiBrittle(QuasiBrittleSpec::default())
    }
}

/// The original DLSM law: linear until u_n ≥ u', then broken for good.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BrittleSpec {
    /// Ultimate normal deformation u'_n (mm).
    pub u_ultimate_mm: f64,
    /// Ultimate shear deformation u_s* (mm); none by default (only the normal spring fails).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub u_shear_ultimate_mm: Option<f64>,
    /// A damaged or broken bond in compression carries the intact k_n u_n (docs/model.md).
    pub crack_closure: bool,
    /// Friction coefficient μ across a broken bond in compression (with `crack_closure`).
    pub friction: f64,
}

impl Default for BrittleSpec {
    fn default() -> Self {
        BrittleSpec {
            u_ultimate_mm: 6e-4,
            u_shear_ultimate_mm: None,
            crack_closure: true,
            friction: DEFAULT_FRICTION,
        }
    }
}

/// μ of a closed crack's faces: concrete on concrete, rough (0.6 is the usual design value for
/// a cast joint, e.g. Eurocode 2's "rough" interface).
pub const DEFAULT_FRICTION: f64 = 0.6;

/// The paper's quasi-brittle law with the micro-parameters computed from the material.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct QuasiBrittleSpec {
    /// ϑ: tensile-strength factor.
    pub theta: f64,
    /// ξ: fracture-energy factor (> 0.375).
    pub xi: f64,
    /// γ of Eq. 4.
    pub gamma: f64,
    /// Shear damage with the same function of |u_s| (Eq. 10).
    pub shear_damage: bool,
    /// Rescale the softening so that a straight crack dissipates exactly G_F.
    pub energy_regularised: bool,
    /// A damaged or broken bond in compression carries the intact k_n u_n (docs/model.md).
    pub crack_closure: bool,
    /// Friction coefficient μ across a broken bond in compression (with `crack_closure`).
    pub friction: f64,
}

impl Default for QuasiBrittleSpec {
    fn default() -> Self {
        QuasiBrittleSpec {
            theta: 1.5,
            xi: 0.5,
            gamma: 0.8,
            shear_damage: false,
            energy_regularised: false,
            crack_closure: true,
            friction: DEFAULT_FRICTION,
        }
    }
}

impl LawSpec {
    /// Crack closure and its friction coefficient: `(crack_closure, friction)`.
    pub fn contact(&self) -> (bool, f64) {
        match self {
            LawSpec::Brittle(b) => (b.crack_closure, b.friction),
            LawSpec::QuasiBrittle(q) => (q.crack_closure, q.friction),
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct HeterogeneitySpec {
    /// Weibull shape m of the per-bond factor ζ (Eqs. 36–37); none = homogeneous.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub weibull_m: Option<f64>,
    /// Random circular aggregates in mortar (Section 3.2).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub aggregates: Option<AggregateSpec>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AggregateSpec {
    pub diameter_mm: f64,
    /// Fraction of the specimen's area covered by aggregates.
    pub area_fraction: f64,
    /// Aggregate bond strength over mortar bond strength (the paper: u' 10e-4 vs 6e-4 mm).
    pub strength_ratio: f64,
}

impl Default for AggregateSpec {
    fn default() -> Self {
        AggregateSpec {
            diameter_mm: 6.0,
            area_fraction: 0.4,
            strength_ratio: 10.0 / 6.0,
        }
    }
}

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
    /// No time stepping: each load increment solved to equilibrium (src/statics.rs). The beam is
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
}

impl Default for LoadingSpec {
    fn default() -> Self {
        LoadingSpec {
            control: None,
            max_load_gap: 0.005,
            max_speedup: 1000.0,
            min_speedup: 0.1,
            ramp_steps: 2000,
            max_dissipation_share: None,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SolverSpec {
    /// Local damping coefficient α (Eq. 24).
    pub damping: f64,
    /// Time step (s); default: computed from the lattice.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub time_step_s: Option<f64>,
    /// Fraction of the estimated critical time step used when `time_step_s` is not given.
    pub time_step_safety: f64,
    /// A bond leaves the strain clusters of its particles once its damage reaches this value
    /// (1 = only when fully broken, docs/equations.md; lower values keep the softening tail stable).
    pub cluster_exit_damage: f64,
    /// Width of the damage band, centred on `cluster_exit_damage` and cut to [0, 1], over which a
    /// bond's weight in its ends' clusters fades linearly from 1 to 0 (0 = a sharp exit). A sharp exit changes the
    /// strain of both clusters at once, and that jump sends a stress wave through the specimen
    /// (a 5% load-gap spike on the D = 10 mm beam; docs/model.md).
    pub cluster_fade_width: f64,
    /// How a bond's normal deformation is read from its ends' displacements.
    pub bond_kinematics: BondKinematics,
    /// How the multi-body shear springs act on the particles.
    pub shear_force: ShearForce,
}

impl Default for SolverSpec {
    fn default() -> Self {
        SolverSpec {
            damping: 0.6,
            time_step_s: None,
            time_step_safety: 0.5,
            cluster_exit_damage: 0.5,
            cluster_fade_width: 0.3,
            bond_kinematics: BondKinematics::SecondOrder,
            shear_force: ShearForce::Variational,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputSpec {
    /// Record a curve point every this many steps (default: about 2000 points over the run).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub curve_every_steps: Option<u64>,
    /// Take a damage frame every this many curve points.
    pub frame_every_points: u64,
    /// Frames carry particle displacements too.
    pub frame_displacements: bool,
}

impl Default for OutputSpec {
    fn default() -> Self {
        OutputSpec {
            curve_every_steps: None,
            frame_every_points: 20,
            frame_displacements: true,
        }
    }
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

/// Collects field errors while a spec is checked.
struct Checker {
    errors: Vec<FieldError>,
}

impl Checker {
    fn err(&mut self, field: &str, message: String) {
        self.errors.push(FieldError {
            field: field.to_string(),
            message,
        });
    }

    /// `lo < v ≤ hi` (or `lo ≤ v` when `inclusive_lo`), finite.
    fn range(&mut self, field: &str, v: f64, lo: f64, hi: f64, inclusive_lo: bool, unit: &str) {
        let ok = v.is_finite() && (if inclusive_lo { v >= lo } else { v > lo }) && v <= hi;
        if !ok {
            let open = if inclusive_lo { "[" } else { "(" };
            self.err(
                field,
                format!(
                    "must be a number in {open}{lo}, {hi}] {unit}; got {}",
                    shown(v)
                )
                .trim_end()
                .to_string(),
            );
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

    /// The fastest control whose answer stays within 2 % of the constant-rate run's
    /// (docs/performance.md, "Which control a spec gets"): the equilibrium increments for the
    /// quasi-brittle beam and lining test (3.4 s instead of 142 s for the default beam, 12 s
    /// instead of ~19 min for the default lining test, the peaks within 0.5 %); the adaptive
    /// explicit run where the static path is slower or answers differently: the uniaxial block
    /// (no damage zone: 3.9 s static against 2.7 s adaptive at D = 5 mm), the lining in rock (its
    /// whole block is iterated), the brittle law (an equilibrium path has no stress waves: the
    /// brittle beam peaks 9 % higher), Weibull m below 6 (scattered bonds that break one by one:
    /// the D = 5 mm beam's static peak is 3.3 % under the adaptive run's at m = 4, 0.3 % at m = 6;
    /// at m = 2.5 static takes 95 s against ~40 s explicit), aggregates (not measured) and the
    /// paper's pair shear force (no energy to minimise), and a spec that sets `solver.time_step_s`.
    pub fn default_control(&self) -> LoadingControl {
        let scenario_has_it = matches!(
            self.scenario,
            ScenarioSpec::ThreePointBending(_) | ScenarioSpec::LiningTest(_)
        );
        if scenario_has_it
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
        s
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
        match &self.scenario {
            ScenarioSpec::Uniaxial(s) => {
                c.range("scenario.width_mm", s.width_mm, 0.0, 1e6, false, "mm");
                c.range("scenario.height_mm", s.height_mm, 0.0, 1e6, false, "mm");
                c.range(
                    "scenario.thickness_mm",
                    s.thickness_mm,
                    0.0,
                    1e6,
                    false,
                    "mm",
                );
                c.range(
                    "scenario.load_velocity_mm_s",
                    s.load_velocity_mm_s,
                    0.0,
                    1e4,
                    false,
                    "mm/s",
                );
                c.range(
                    "scenario.notch_depth_mm",
                    s.notch_depth_mm,
                    0.0,
                    0.4 * s.width_mm.max(0.0),
                    true,
                    "mm (each side; at most 0.4 × width_mm)",
                );
                if d.is_finite() && d > 0.0 && (s.width_mm < 4.0 * d || s.height_mm < 4.0 * d) {
                    c.err(
                        "particle_size_mm",
                        format!("the block must be at least 4 particles wide and high: particle_size_mm ≤ {}", s.width_mm.min(s.height_mm) / 4.0),
                    );
                }
            }
            ScenarioSpec::ThreePointBending(s) => {
                c.range("scenario.length_mm", s.length_mm, 0.0, 1e6, false, "mm");
                c.range("scenario.depth_mm", s.depth_mm, 0.0, 1e6, false, "mm");
                c.range(
                    "scenario.span_mm",
                    s.span_mm,
                    0.0,
                    s.length_mm.max(0.0),
                    false,
                    "mm (at most length_mm)",
                );
                c.range(
                    "scenario.notch_depth_mm",
                    s.notch_depth_mm,
                    0.0,
                    0.9 * s.depth_mm.max(0.0),
                    true,
                    "mm (at most 0.9 × depth_mm)",
                );
                c.range(
                    "scenario.notch_width_mm",
                    s.notch_width_mm,
                    0.0,
                    0.2 * s.span_mm.max(0.0),
                    true,
                    "mm (at most 0.2 × span_mm)",
                );
                c.range(
                    "scenario.thickness_mm",
                    s.thickness_mm,
                    0.0,
                    1e6,
                    false,
                    "mm",
                );
                c.range(
                    "scenario.load_velocity_mm_s",
                    s.load_velocity_mm_s,
                    0.0,
                    1e4,
                    false,
                    "mm/s",
                );
                c.range(
                    "scenario.gauge_offset_mm",
                    s.gauge_offset_mm,
                    0.0,
                    (s.depth_mm - s.notch_depth_mm).max(0.0),
                    true,
                    "mm (inside the ligament)",
                );
                c.range(
                    "scenario.gauge_length_mm",
                    s.gauge_length_mm,
                    0.0,
                    s.span_mm.max(0.0),
                    false,
                    "mm",
                );
                if d.is_finite() && d > 0.0 && s.depth_mm - s.notch_depth_mm < 3.0 * d {
                    c.err(
                        "particle_size_mm",
                        format!(
                            "the ligament above the notch must hold at least 3 particles: particle_size_mm ≤ {:.3}",
                            (s.depth_mm - s.notch_depth_mm) / 3.0
                        ),
                    );
                }
            }
            ScenarioSpec::LiningTest(s) => {
                c.range(
                    "scenario.inner_radius_mm",
                    s.inner_radius_mm,
                    0.0,
                    1e6,
                    false,
                    "mm",
                );
                c.range(
                    "scenario.lining_thickness_mm",
                    s.lining_thickness_mm,
                    0.0,
                    1e6,
                    false,
                    "mm",
                );
                c.range(
                    "scenario.thickness_mm",
                    s.thickness_mm,
                    0.0,
                    1e6,
                    false,
                    "mm",
                );
                c.range(
                    "scenario.load_velocity_mm_s",
                    s.load_velocity_mm_s,
                    0.0,
                    1e4,
                    false,
                    "mm/s",
                );
                c.range(
                    "scenario.pad_half_angle_deg",
                    s.pad_half_angle_deg,
                    0.0,
                    45.0,
                    false,
                    "degrees",
                );
                if let Some(a) = s.support_half_angle_deg {
                    c.range(
                        "scenario.support_half_angle_deg",
                        a,
                        0.0,
                        90.0,
                        false,
                        "degrees",
                    );
                }
                if d.is_finite() && d > 0.0 && s.lining_thickness_mm < 3.0 * d {
                    c.err(
                        "particle_size_mm",
                        format!("the lining must be at least 3 particles thick: particle_size_mm ≤ {:.3}", s.lining_thickness_mm / 3.0),
                    );
                }
            }
            ScenarioSpec::LiningInRock(s) => {
                c.range(
                    "scenario.inner_radius_mm",
                    s.inner_radius_mm,
                    0.0,
                    1e6,
                    false,
                    "mm",
                );
                c.range(
                    "scenario.lining_thickness_mm",
                    s.lining_thickness_mm,
                    0.0,
                    1e6,
                    false,
                    "mm",
                );
                let outer = s.inner_radius_mm + s.lining_thickness_mm;
                // The rock must reach at least one lining radius past the lining on every side:
                // closer, the boundary's own stress field is what the lining feels.
                let margin = 4.0 * outer;
                c.range(
                    "scenario.block_size_mm",
                    s.block_size_mm,
                    margin,
                    1e7,
                    true,
                    &format!("mm (twice the lining's outer diameter, {margin} mm, leaves one lining radius of rock on each side)"),
                );
                c.range(
                    "scenario.thickness_mm",
                    s.thickness_mm,
                    0.0,
                    1e6,
                    false,
                    "mm",
                );
                c.range("scenario.lambda", s.lambda, 0.0, 10.0, false, "");
                c.range(
                    "scenario.load_velocity_mm_s",
                    s.load_velocity_mm_s,
                    0.0,
                    1e4,
                    false,
                    "mm/s",
                );
                check_material(&mut c, "scenario.rock", &s.rock.resolve(), plane);
                if d.is_finite() && d > 0.0 && s.lining_thickness_mm < 3.0 * d {
                    c.err(
                        "particle_size_mm",
                        format!("the lining must be at least 3 particles thick: particle_size_mm ≤ {:.3}", s.lining_thickness_mm / 3.0),
                    );
                }
            }
        }
        match &self.law {
            LawSpec::Brittle(b) => {
                c.range("law.u_ultimate_mm", b.u_ultimate_mm, 0.0, 1e3, false, "mm");
                if let Some(us) = b.u_shear_ultimate_mm {
                    c.range("law.u_shear_ultimate_mm", us, 0.0, 1e3, false, "mm");
                }
            }
            LawSpec::QuasiBrittle(q) => {
                c.range("law.theta", q.theta, 0.0, 100.0, false, "");
                if !(q.xi.is_finite() && q.xi > XI_MIN && q.xi <= 100.0) {
                    c.err(
                        "law.xi",
                        format!(
                            "must be in ({XI_MIN}, 100]: the bilinear law needs u_f > (1 − β) u_1, i.e. ξ > 0.375; got {}",
                            shown(q.xi)
                        ),
                    );
                }
                c.range("law.gamma", q.gamma, 0.0, 100.0, false, "");
            }
        }
        c.range(
            "law.friction",
            self.law.contact().1,
            0.0,
            2.0,
            true,
            "(friction coefficient μ of a closed crack)",
        );
        if let Some(m) = self.heterogeneity.weibull_m {
            c.range("heterogeneity.weibull_m", m, 0.5, 1000.0, true, "");
        }
        if let Some(a) = &self.heterogeneity.aggregates {
            c.range(
                "heterogeneity.aggregates.diameter_mm",
                a.diameter_mm,
                0.0,
                1e5,
                false,
                "mm",
            );
            c.range(
                "heterogeneity.aggregates.area_fraction",
                a.area_fraction,
                0.0,
                0.6,
                true,
                "(random packing cannot exceed 0.6)",
            );
            c.range(
                "heterogeneity.aggregates.strength_ratio",
                a.strength_ratio,
                0.0,
                1e3,
                false,
                "",
            );
            if d.is_finite() && a.diameter_mm.is_finite() && a.diameter_mm < 2.0 * d {
                c.err(
                    "heterogeneity.aggregates.diameter_mm",
                    format!(
                        "an aggregate must span at least 2 particles: diameter_mm ≥ {}",
                        2.0 * d
                    ),
                );
            }
        }
        let st = &self.stop;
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
        if let Some(n) = st.max_steps {
            if n == 0 || n > limits.max_steps {
                c.err(
                    "stop.max_steps",
                    format!("must be in [1, {}]; got {n}", limits.max_steps),
                );
            }
        }
        let l = &self.loading;
        c.range("loading.max_load_gap", l.max_load_gap, 0.0, 0.5, false, "");
        c.range("loading.max_speedup", l.max_speedup, 1.0, 1e6, true, "");
        c.range("loading.min_speedup", l.min_speedup, 0.0, 1.0, false, "");
        if let Some(share) = l.max_dissipation_share {
            c.range("loading.max_dissipation_share", share, 0.0, 1.0, false, "");
        }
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
            && !matches!(&self.scenario, ScenarioSpec::LiningInRock(r) if r.boundary == InSituBoundary::FarField)
        {
            c.err(
                "lattice.orientation_deg",
                "a turned lattice is for the lining in rock with the far-field boundary (scenario.kind \"lining_in_rock\", boundary \"far_field\"), where the far field turns instead; the other specimens' faces lie along the lattice rows".to_string(),
            );
        }
        if let ScenarioSpec::LiningInRock(r) = &self.scenario {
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
        if l.ramp_steps > 10_000_000 {
            c.err(
                "loading.ramp_steps",
                format!("must be at most 10000000; got {}", l.ramp_steps),
            );
        }
        let s = &self.solver;
        c.range("solver.damping", s.damping, 0.0, 0.99, true, "");
        if let Some(dt) = s.time_step_s {
            c.range("solver.time_step_s", dt, 0.0, 1.0, false, "s");
        }
        c.range(
            "solver.time_step_safety",
            s.time_step_safety,
            0.0,
            1.0,
            false,
            "",
        );
        c.range(
            "solver.cluster_exit_damage",
            s.cluster_exit_damage,
            0.0,
            1.0,
            false,
            "",
        );
        c.range(
            "solver.cluster_fade_width",
            s.cluster_fade_width,
            0.0,
            1.0,
            true,
            "",
        );
        if let Some(n) = self.output.curve_every_steps {
            if n == 0 {
                c.err("output.curve_every_steps", "must be at least 1".into());
            }
        }
        if self.output.frame_every_points == 0 {
            c.err("output.frame_every_points", "must be at least 1".into());
        }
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

// The lower bounds are far below any real concrete, rock or mortar (E 1 MPa, ρ 1 kg/m³, σ_t 1 kPa,
// G_F 1e-3 N/m) but keep the derived time step and micro-parameters finite: a value like 1e-320
// would otherwise pass here and fail at run time with a misleading message.
fn check_material(c: &mut Checker, prefix: &str, m: &MacroMaterial, plane: Plane) {
    c.range(
        &format!("{prefix}.E_GPa"),
        m.youngs_modulus_pa / 1e9,
        1e-3,
        1e4,
        true,
        "GPa",
    );
    let nu_max = plane.max_poisson_ratio();
    let nu = m.poisson_ratio;
    if !(nu.is_finite() && (0.0..=nu_max).contains(&nu)) {
        c.err(
            &format!("{prefix}.nu"),
            format!(
                "must be in [0, {nu_max:.4}] in plane {}: beyond it the shear spring stiffness k_s is negative; got {}",
                match plane {
                    Plane::Stress => "stress",
                    Plane::Strain => "strain",
                },
                shown(nu)
            ),
        );
    }
    c.range(
        &format!("{prefix}.density_kg_m3"),
        m.density_kg_m3,
        1.0,
        1e5,
        true,
        "kg/m³",
    );
    c.range(
        &format!("{prefix}.tensile_strength_MPa"),
        m.tensile_strength_pa / 1e6,
        1e-3,
        1e4,
        true,
        "MPa",
    );
    c.range(
        &format!("{prefix}.fracture_energy_N_m"),
        m.fracture_energy_n_m,
        1e-3,
        1e6,
        true,
        "N/m",
    );
}

/// A refused number as a person reads it: `1e-320`, not 320 zeros.
fn shown(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-4..1e9).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// Best-effort field name for a serde_json error ("unknown field `x`", "missing field `y`").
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
        }
    }
    if out.max_steps.is_none() {
        out.max_steps = Some(50_000_000);
    }
    out
}
