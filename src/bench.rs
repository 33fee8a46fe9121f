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

/// The irregular benchmark's block: a C40 square at D = 1 mm with nodes at a minimum distance of
/// 0.8 D (seed 1), about `bonds` bonds, with the quasi-brittle law (ϑ, ξ, γ the defaults').
fn bench_block(
    bonds: usize,
) -> Result<
    (
        crate::irregular::Nodes,
        crate::irregular::Bonds,
        [crate::irregular::mechanics::NodeMaterial; 1],
    ),
    String,
> {
    let d = 1e-3;
    // 2.86 bonds per node (5.72 bond ends) at the regular lattice's density.
    let nodes_wanted = bonds as f64 / 2.86;
    let side = (nodes_wanted / crate::irregular::regular_density(d))
        .sqrt()
        .max(10.0 * d);
    let geom = crate::geometry::Geometry {
        regions: vec![crate::geometry::Region::solid(
            crate::geometry::Shape::Rect {
                x0: 0.0,
                y0: 0.0,
                x1: side,
                y1: side,
            },
            0,
        )],
    };
    let nodes = crate::irregular::place_nodes(&geom, [0.0, 0.0, side, side], d, 0.8, 1)
        .map_err(|e| e.to_string())?;
    let tri = crate::irregular::triangulate(&nodes, &geom).map_err(|e| e.to_string())?;
    let materials = [crate::irregular::mechanics::NodeMaterial::concrete(
        crate::material::Grade::C40.properties(),
        &crate::params::QuasiBrittleFactors::default(),
    )];
    Ok((nodes, tri, materials))
}

/// The benchmarks' strained, moving state (the regular block's): u = (−0.2e-4 x, 1e-4 y) with a
/// ripple, velocities of 1e-4 m/s.
fn strain_and_move(x: &[f64], y: &[f64], [ux, uy, vx, vy]: [&mut Vec<f64>; 4]) {
    for p in 0..x.len() {
        ux[p] = -0.2e-4 * x[p] + 1e-9 * libm::sin(y[p] * 300.0);
        uy[p] = 1e-4 * y[p];
        vx[p] = 1e-4 * libm::cos(y[p] * 100.0);
        vy[p] = 1e-4 * libm::sin(x[p] * 100.0);
    }
}

/// Every displacement's, velocity's and damage's bits folded into one number (FNV-1a over them in
/// order), with the count of damaged bonds (the first damage array's).
fn state_fingerprint(motion: [&[f64]; 4], damage: &[&[f32]]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |bits: u64| {
        h ^= bits;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    };
    for v in motion {
        for x in v.iter() {
            eat(x.to_bits());
        }
    }
    for d in damage.iter().flat_map(|d| d.iter()) {
        eat(d.to_bits() as u64);
    }
    let damaged = damage[0].iter().filter(|&&d| d > 0.0).count();
    format!("{h:016x} {damaged}")
}

/// The irregular lattice's benchmark case with the candidate mechanics (vector springs and the
/// Voronoi volumetric term, src/irregular/volumetric.rs): the same block and state as
/// [`IrregularBenchCase`]'s.
pub struct VolumetricBenchCase {
    pub stepper: crate::irregular::volumetric::VolumetricStepper,
    pub state: crate::irregular::volumetric::VolumetricState,
}

impl VolumetricBenchCase {
    pub fn new(bonds: usize, threads: usize) -> Result<VolumetricBenchCase, String> {
        use crate::irregular::volumetric::{
            VolumetricModel, VolumetricOptions, VolumetricState, VolumetricStepper,
        };
        let (nodes, tri, materials) = bench_block(bonds)?;
        let model = VolumetricModel::new(
            &nodes,
            &tri,
            &materials,
            VolumetricOptions {
                plane: crate::material::Plane::Stress,
                thickness_m: 0.1,
                energy_regularised: true,
                closure: true,
                friction: 0.6,
            },
        );
        let mut state = VolumetricState::new(&model);
        strain_and_move(
            &model.x,
            &model.y,
            [&mut state.ux, &mut state.uy, &mut state.vx, &mut state.vy],
        );
        let stepper = VolumetricStepper::new(model, 0.5).with_threads(threads);
        Ok(VolumetricBenchCase { stepper, state })
    }

    /// The case stretched past its bonds' peak, as [`IrregularBenchCase::cracking`]: what the
    /// determinism checks compare.
    pub fn cracking(bonds: usize, threads: usize) -> Result<VolumetricBenchCase, String> {
        let mut case = VolumetricBenchCase::new(bonds, threads)?;
        let m = &case.stepper.model;
        for p in 0..m.nodes() {
            case.state.uy[p] = 4e-4 * m.y[p] + 2e-6 * libm::sin(m.x[p] * 400.0);
        }
        Ok(case)
    }

    pub fn run(&mut self, steps: u64) {
        for _ in 0..steps {
            self.stepper.step(&mut self.state, 1.0);
        }
    }

    /// The state's bits (bond and node damage included) folded as [`IrregularBenchCase`]'s.
    pub fn fingerprint(&self) -> String {
        let st = &self.state;
        state_fingerprint(
            [&st.ux, &st.uy, &st.vx, &st.vy],
            &[&st.damage, &st.node_damage],
        )
    }

    pub fn bonds(&self) -> usize {
        self.stepper.model.bonds()
    }
}

/// The irregular lattice's benchmark case: a square quasi-brittle C40 block (D = 1 mm, minimum
/// distance 0.8 D, seed 1) of about `bonds` bonds in the same strained, moving state as
/// [`BenchCase`]'s, stepped by the bond-list kernel (src/irregular/step.rs).
pub struct IrregularBenchCase {
    pub stepper: crate::irregular::step::IrregularStepper,
    pub state: crate::irregular::step::IrregularState,
    steps: u64,
}

impl IrregularBenchCase {
    pub fn new(bonds: usize, threads: usize) -> Result<IrregularBenchCase, String> {
        use crate::irregular::mechanics::{IrregularModel, MechanicsOptions, StiffnessRule};
        use crate::irregular::step::{IrregularState, IrregularStepper};
        let (nodes, tri, materials) = bench_block(bonds)?;
        let model = IrregularModel::new(
            &nodes,
            &tri,
            &materials,
            MechanicsOptions {
                plane: crate::material::Plane::Stress,
                thickness_m: 0.1,
                rule: StiffnessRule::Facet,
                second_order: true,
                fade: crate::cluster::Fade::new(0.5, 0.3),
                closure: true,
                friction: 0.6,
                energy_regularised: false,
                calibrated: true,
            },
        )?;
        let mut state = IrregularState::new(&model);
        strain_and_move(
            &model.x,
            &model.y,
            [&mut state.ux, &mut state.uy, &mut state.vx, &mut state.vy],
        );
        let stepper = IrregularStepper::new(model, threads, 0.5);
        Ok(IrregularBenchCase {
            stepper,
            state,
            steps: 0,
        })
    }

    pub fn run(&mut self, steps: u64) {
        for _ in 0..steps {
            self.steps += 1;
            let energies =
                crate::sim::sums_state_energies(self.steps, crate::sim::DEFAULT_CURVE_EVERY);
            self.stepper.step(&mut self.state, 1.0, energies);
        }
    }

    pub fn bonds(&self) -> usize {
        self.stepper.model.bonds()
    }

    /// The case stretched past its bonds' peak (4e-4 along y with a ripple), so that damage grows
    /// and clusters refit as it steps: what the determinism checks compare.
    pub fn cracking(bonds: usize, threads: usize) -> Result<IrregularBenchCase, String> {
        let mut case = IrregularBenchCase::new(bonds, threads)?;
        let m = &case.stepper.model;
        for p in 0..m.nodes() {
            case.state.uy[p] = 4e-4 * m.y[p] + 2e-6 * libm::sin(m.x[p] * 400.0);
        }
        Ok(case)
    }

    /// Every displacement's, velocity's and damage's bits folded into one number (FNV-1a over
    /// them in order), with the count of damaged bonds: two builds that print the same stepped
    /// the same.
    pub fn fingerprint(&self) -> String {
        let st = &self.state;
        state_fingerprint([&st.ux, &st.uy, &st.vx, &st.vy], &[&st.damage])
    }

    /// The model's arrays folded the same way, one hash per array (positions, masses, stiffness,
    /// envelopes, cluster weights, Δt): where two builds' steps part, which input differs.
    pub fn model_fingerprint(&self) -> String {
        let m = &self.stepper.model;
        let hash = |bits: &mut dyn Iterator<Item = u64>| {
            let mut h: u64 = 0xcbf2_9ce4_8422_2325;
            for b in bits {
                h ^= b;
                h = h.wrapping_mul(0x0000_0100_0000_01b3);
            }
            format!("{:04x}", h >> 48)
        };
        let f = |v: &[f64]| hash(&mut v.iter().map(|x| x.to_bits()));
        let f2 =
            |v: &[[f64; 2]]| hash(&mut v.iter().flat_map(|x| [x[0].to_bits(), x[1].to_bits()]));
        let f3 = |v: &[[f64; 3]]| {
            hash(
                &mut v
                    .iter()
                    .flat_map(|x| [x[0].to_bits(), x[1].to_bits(), x[2].to_bits()]),
            )
        };
        format!(
            "x {} y {} mass {} n {} len {} kn {} ks {} envelope {} w_ab {} w_ba {} adj_w {} dt {:016x}",
            f(&m.x),
            f(&m.y),
            f(&m.mass),
            f2(&m.n),
            f(&m.len),
            f(&m.kn),
            f(&m.ks),
            f3(&m.envelope),
            f2(&m.w_ab),
            f2(&m.w_ba),
            f2(&m.adj_w),
            self.stepper.dt.to_bits()
        )
    }
}
