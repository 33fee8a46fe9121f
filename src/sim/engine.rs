//! What a run steps: the regular lattice (its model, state, fused step and static solver) or the
//! irregular one (its bond-list model, state and step). The rest of the run (control, probes,
//! curves, frames) reads both through the same few questions: the particles' displacements, a
//! boundary slot's particle, the step count and time, the bonds' damage.

use crate::bond_graph::BondGraph;
use crate::frame::quantise;
use crate::irregular::volumetric::{VolumetricState, VolumetricStepper};
use crate::kernel::{RowSums, StepReport, Stepper};
use crate::model::{BcRule, Model, State};
use crate::scenario::irregular::IrregularBuilt;
use crate::statics::StaticSolver;

/// Bonds per thread below which the irregular step adds no thread: the regular step's
/// `MIN_SITES_PER_CHUNK` (5 000 sites, three bonds each) in bonds.
const MIN_BONDS_PER_THREAD: usize = 15_000;

/// The regular triangular lattice's run.
pub struct Regular {
    pub model: Model,
    pub state: State,
    pub(super) stepper: Stepper,
    /// The quasi-static solver of `loading.control = "static"` (None: explicit steps).
    pub(super) statics: Option<Box<StaticSolver>>,
}

/// The irregular lattice's run.
pub struct Irregular {
    pub stepper: VolumetricStepper,
    pub state: VolumetricState,
    /// Boundary slot → node, in node order.
    pub bc_nodes: Vec<u32>,
    pub graph: BondGraph,
    pub steps: u64,
    /// Bonds whose break has been reported (`take_new_breaks`), and how many the step had counted.
    reported: Vec<bool>,
    reported_count: usize,
}

pub enum Engine {
    Regular(Box<Regular>),
    Irregular(Box<Irregular>),
}

impl Irregular {
    /// `parts`: that many threads whatever the size (tests show the bits do not change).
    pub(super) fn new(
        b: IrregularBuilt,
        threads: usize,
        parts: Option<usize>,
    ) -> (Irregular, crate::scenario::Setup) {
        let IrregularBuilt {
            model,
            bc,
            rules,
            bc_nodes,
            graph,
            setup,
        } = b;
        // A small lattice's passes are over before a second thread has woken: four hand-offs a
        // step cost more than they share out (the results are the same bits on any count).
        let by_size = (model.bonds() / MIN_BONDS_PER_THREAD).max(1);
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let threads =
            parts.unwrap_or_else(|| if threads == 0 { cores } else { threads }.min(by_size));
        let mut stepper = VolumetricStepper::new(model, 1.0).with_threads(threads);
        stepper.bc = bc;
        stepper.rules = rules;
        let state = VolumetricState::new(&stepper.model);
        (
            Irregular {
                stepper,
                state,
                bc_nodes,
                graph,
                steps: 0,
                reported: Vec::new(),
                reported_count: 0,
            },
            setup,
        )
    }

    /// The bonds broken since the last call, in bond order. The step counts its breaks; only a
    /// step that broke one pays for the scan.
    pub(super) fn take_new_breaks(&mut self, out: &mut Vec<u32>) {
        out.clear();
        if self.stepper.broken == self.reported_count {
            return;
        }
        self.reported_count = self.stepper.broken;
        self.reported.resize(self.state.damage.len(), false);
        for (e, (&d, seen)) in self.state.damage.iter().zip(&mut self.reported).enumerate() {
            if d >= 1.0 && !*seen {
                *seen = true;
                out.push(e as u32);
            }
        }
    }

    /// The stable time step 2 √(m / K) of the smallest node, K its row's bound
    /// (`VolumetricStepper::new`).
    pub(super) fn critical_time_step(&self) -> f64 {
        self.stepper.dt
    }

    /// One explicit step at loading rate `rate`; the report's sums (the state energies every
    /// step: the bond pass has them at no cost) and the boundary slots' internal forces.
    pub(super) fn step(&mut self, dt: f64, damping: f64, rate: f64, report: &mut StepReport) {
        self.stepper.dt = dt;
        self.stepper.damping = damping;
        let e = self.stepper.step(&mut self.state, rate);
        self.steps += 1;
        report.sums = RowSums {
            kinetic: e.kinetic,
            strain: e.strain,
            external_work: e.external_work,
            damping: e.damping,
            damage: e.dissipated,
        };
        report.state_energies = true;
        report.refit_energy = 0.0;
        report.events.clear();
        for (slot, &p) in report.bc_force.iter_mut().zip(&self.bc_nodes) {
            *slot = self.stepper.node_force(p as usize);
        }
    }
}

impl Engine {
    pub fn step_count(&self) -> u64 {
        match self {
            Engine::Regular(r) => r.state.step,
            Engine::Irregular(i) => i.steps,
        }
    }

    pub fn time_s(&self) -> f64 {
        match self {
            Engine::Regular(r) => r.state.time_s,
            Engine::Irregular(i) => i.state.time_s,
        }
    }

    /// The particles' displacements (m), indexed as the probes' pairs are.
    pub fn displacements(&self) -> (&[f64], &[f64]) {
        match self {
            Engine::Regular(r) => (&r.state.ux, &r.state.uy),
            Engine::Irregular(i) => (&i.state.ux, &i.state.uy),
        }
    }

    /// The particle of boundary slot `k`.
    pub fn slot_particle(&self, k: usize) -> usize {
        match self {
            Engine::Regular(r) => r.model.bc_sites[k].0 as usize,
            Engine::Irregular(i) => i.bc_nodes[k] as usize,
        }
    }

    pub fn boundary_slots(&self) -> usize {
        match self {
            Engine::Regular(r) => r.model.bc_sites.len(),
            Engine::Irregular(i) => i.bc_nodes.len(),
        }
    }

    /// Each boundary slot's particle and rule, in slot order.
    pub fn boundary(&self) -> Vec<(usize, BcRule)> {
        match self {
            Engine::Regular(r) => r
                .model
                .bc_sites
                .iter()
                .map(|&(s, rule)| (s as usize, r.model.bc_rules[rule as usize]))
                .collect(),
            Engine::Irregular(i) => i
                .bc_nodes
                .iter()
                .map(|&p| {
                    let p = p as usize;
                    (p, i.stepper.rules[i.stepper.bc[p] as usize])
                })
                .collect(),
        }
    }

    pub fn statics(&self) -> Option<&StaticSolver> {
        match self {
            Engine::Regular(r) => r.statics.as_deref(),
            Engine::Irregular(_) => None,
        }
    }

    /// Each bond's damage quantised, in the frames' bond order.
    pub fn damage_bytes(&self) -> Vec<u8> {
        match self {
            Engine::Regular(r) => r
                .model
                .lattice
                .bonds()
                .iter()
                .map(|&(b, _, _)| quantise(r.state.damage[b]))
                .collect(),
            Engine::Irregular(i) => i.state.damage.iter().map(|&d| quantise(d)).collect(),
        }
    }

    /// Each particle's displacement (mm), in the frames' particle order.
    pub fn displacement_mm(&self) -> Vec<[f32; 2]> {
        let mm = |ux: &[f64], uy: &[f64], p: usize| [(ux[p] * 1e3) as f32, (uy[p] * 1e3) as f32];
        match self {
            Engine::Regular(r) => {
                let st = &r.state;
                r.model
                    .lattice
                    .particles()
                    .map(|s| mm(&st.ux, &st.uy, s))
                    .collect()
            }
            Engine::Irregular(i) => {
                let st = &i.state;
                (0..st.ux.len()).map(|p| mm(&st.ux, &st.uy, p)).collect()
            }
        }
    }

    pub fn graph(&self) -> BondGraph {
        match self {
            Engine::Regular(r) => BondGraph::of_lattice(&r.model.lattice),
            Engine::Irregular(i) => i.graph.clone(),
        }
    }

    /// Each particle's index in the frames (`u32::MAX`: a regular site with no particle).
    pub fn frame_index(&self) -> Vec<u32> {
        match self {
            Engine::Regular(r) => {
                let lat = &r.model.lattice;
                let mut index = vec![u32::MAX; lat.sites()];
                for (k, s) in lat.particles().enumerate() {
                    index[s] = k as u32;
                }
                index
            }
            Engine::Irregular(i) => (0..i.stepper.model.nodes() as u32).collect(),
        }
    }

    pub fn particles(&self) -> usize {
        match self {
            Engine::Regular(r) => r.model.lattice.count_particles(),
            Engine::Irregular(i) => i.stepper.model.nodes(),
        }
    }

    pub fn bonds(&self) -> usize {
        match self {
            Engine::Regular(r) => r.model.lattice.count_bonds(),
            Engine::Irregular(i) => i.stepper.model.bonds(),
        }
    }
}
