//! The benchmark case of `dlsm bench` and of the WASM build's bench: one definition, so the two
//! time exactly the same work. Timing is the caller's (no clock here: wasm32 has none in std).

use crate::kernel::{StepParams, StepReport, Stepper};
use crate::model::State;
use crate::scenario::{build, Built};
use crate::spec::{BondKinematics, Limits, ShearForce, Spec};

/// A square quasi-brittle C40 block (D = 1 mm) with Weibull bonds (m = 6) of about `bonds`
/// bonds, in a strained, moving state: a homogeneous stretch, a shear ripple and a velocity field.
pub struct BenchCase {
    pub built: Built,
    pub state: State,
    pub stepper: Stepper,
    pub params: StepParams,
    pub report: StepReport,
}

impl BenchCase {
    pub fn new(bonds: usize, threads: usize) -> Result<BenchCase, String> {
        let fade = crate::spec::SolverSpec::default().cluster_fade_width;
        Self::with_solver(
            bonds,
            threads,
            ShearForce::default(),
            BondKinematics::default(),
            fade,
        )
    }

    /// As [`BenchCase::new`] with the given shear-spring force (the published one is one fused
    /// sweep per step, the variational one two), bond kinematics (linear ones are the paper's
    /// Eq. 13 and skip the second-order terms) and cluster fade width (a fading member costs a
    /// cluster fit per step at both its ends).
    pub fn with_solver(
        bonds: usize,
        threads: usize,
        shear_force: ShearForce,
        bond_kinematics: BondKinematics,
        cluster_fade_width: f64,
    ) -> Result<BenchCase, String> {
        let d_mm = 1.0;
        let h = d_mm * 3f64.sqrt() / 2.0;
        let side = ((bonds as f64 / 3.0) * d_mm * h).sqrt().max(10.0);
        let spec: Spec = serde_json::from_value(serde_json::json!({
            "scenario": {"kind": "uniaxial", "width_mm": side, "height_mm": side, "load_velocity_mm_s": 1000.0},
            "material": {"grade": "C40"},
            "particle_size_mm": d_mm,
            "heterogeneity": {"weibull_m": 6.0},
            "loading": {"control": "constant", "ramp_steps": 1},
            "solver": {"shear_force": shear_force, "bond_kinematics": bond_kinematics, "cluster_fade_width": cluster_fade_width},
        }))
        .map_err(|e| e.to_string())?;
        spec.validate(&Limits {
            max_sites: 100_000_000,
            ..Limits::default()
        })
        .map_err(|e| e.to_string())?;
        let built = build(&spec.filled()).map_err(|e| e.to_string())?;
        let model = &built.model;
        let mut state = State::new(model);
        let lat = &model.lattice;
        for s in lat.particles() {
            let p = lat.position(s);
            state.ux[s] = -0.2e-4 * p[0] + 1e-9 * libm::sin(p[1] * 300.0);
            state.uy[s] = 1e-4 * p[1];
            state.vx[s] = 1e-4 * libm::cos(p[1] * 100.0);
            state.vy[s] = 1e-4 * libm::sin(p[0] * 100.0);
        }
        let stepper = Stepper::new(model, threads);
        let params = StepParams {
            dt: 0.5 * crate::sim::critical_time_step(&built),
            rate: 1.0,
            alpha: 0.6,
            state_energies: true,
        };
        Ok(BenchCase {
            built,
            state,
            stepper,
            params,
            report: StepReport::default(),
        })
    }

    /// `steps` steps as a run takes them (`sim::sums_state_energies`, a run's default curve
    /// interval): the state energies summed on the checked steps only, the rest in full.
    pub fn run(&mut self, steps: u64) {
        let model = &self.built.model;
        for _ in 0..steps {
            let params = StepParams {
                state_energies: crate::sim::sums_state_energies(
                    self.state.step + 1,
                    crate::sim::DEFAULT_CURVE_EVERY,
                ),
                ..self.params
            };
            self.stepper
                .step(model, &mut self.state, params, &mut self.report);
        }
    }

    pub fn bonds(&self) -> usize {
        self.built.model.lattice.count_bonds()
    }
}
