//! The explicit solver's settings and what a run records.

use super::check::Checker;
pub use crate::model::{BondKinematics, ShearForce};
use serde::{Deserialize, Serialize};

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

impl SolverSpec {
    pub(super) fn check(&self, c: &mut Checker) {
        let s = self;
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
    }
}

impl OutputSpec {
    pub(super) fn check(&self, c: &mut Checker) {
        if let Some(n) = self.curve_every_steps {
            if n == 0 {
                c.err("output.curve_every_steps", "must be at least 1".into());
            }
        }
        if self.frame_every_points == 0 {
            c.err("output.frame_every_points", "must be at least 1".into());
        }
    }
}
