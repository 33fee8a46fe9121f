//! A run: a scenario's model stepped under a loading control, measured by its probes, stopped by
//! its criteria, with curves, damage frames and a summary. No clocks and no I/O here, so the same
//! code runs natively, on the server's worker threads and in the browser.
//!
//! Here the run itself (building, stepping or incrementing, events, frames); beside it
//! `control` (the peak, the adaptive control, λ held, the stop criteria and progress),
//! `measure` (what the probes read), `curve` (the columns and rows) and `summary`.

use crate::bond_graph::BondGraph;
use crate::frame::Snapshot;
use crate::kernel::{StepParams, StepReport, Stepper};
use crate::model::{Model, State};
use crate::scenario::{build, Built, Setup};
use crate::spec::{Limits, LoadingControl, ScenarioSpec, Spec, SpecError};
use crate::statics::{StaticSolver, StaticStats};
use std::collections::VecDeque;

mod control;
mod curve;
mod engine;
mod measure;
mod summary;

pub use engine::{Engine, Irregular, Regular};

use control::{LoadControl, Stopping};
use curve::{columns_for, Record};
pub use curve::{sums_state_energies, Column, Curve, CHECK_EVERY, DEFAULT_CURVE_EVERY};
use measure::EnergyBook;
pub use summary::{CrackEvent, Status, Summary};

/// Checks (every [`CHECK_EVERY`] steps) over which the reaction's median gives the peak.
const PEAK_WINDOW_CHECKS: usize = 51;

/// A run: its spec and model, the state stepped, and the run's parts, each kept by the module
/// that changes it: the loading control and the stop criteria (`control`), the energy book
/// (`measure`), the cracks, the recorded curve and frames (`curve`).
pub struct Simulation {
    pub spec: Spec,
    /// The scenario's probes, materials and loading speed, whichever lattice.
    pub setup: Setup,
    engine: Engine,
    report: StepReport,
    pub dt: f64,
    control: LoadControl,
    stopping: Stopping,
    energy: EnergyBook,
    cracking: Cracking,
    record: Record,
    status: Status,
    stop_reason: String,
    error: Option<String>,
}

/// Broken bonds and, for the linings, where and at what stress the ring cracked.
#[derive(Debug, Default)]
struct Cracking {
    broken: usize,
    cracks: Vec<CrackEvent>,
    /// Linings: the ring's through-thickness cracks (`RingWatch::hinges`) after the last break.
    hinges: usize,
    /// Lining in rock: σ_v (MPa) at which the ring had four through-cracks.
    failure_stress: Option<f64>,
    /// Lining in rock: σ_v (MPa) at which the ring had four cracks through half its thickness
    /// (`HINGE_DEPTH_SHARE`).
    hinge_stress: Option<f64>,
}

/// The share of the lining's thickness a crack must cross to count as one of the ring's four
/// hinges in `summary.hinge_stress_MPa`. Four half-depth cracks form at 17.3–18.8 MPa σ_v from
/// D = 50 to 100 mm where the four through-cracks of the failure stress scatter over 18.2–25.8 MPa
/// (C60, λ = 1); neither is converged at D = 25 mm (docs/model.md, "Lining in rock").
pub const HINGE_DEPTH_SHARE: f64 = 0.5;

/// Largest stiffness profile the static solver factors (8 bytes an entry: 1.6 GB).
const MAX_PROFILE_ENTRIES: usize = 200_000_000;

impl Simulation {
    /// Validate and build; `threads` = 0 uses every core (the answer does not depend on it).
    pub fn new(spec: &Spec, limits: &Limits, threads: usize) -> Result<Simulation, SpecError> {
        Self::with_chunks(spec, limits, threads, None)
    }

    /// As [`Simulation::new`], splitting the rows into `chunks` pieces instead of choosing by size
    /// (on the irregular lattice: its passes on `chunks` threads); tests use it to show that
    /// neither threads nor chunks change the result.
    pub fn with_chunks(
        spec: &Spec,
        limits: &Limits,
        threads: usize,
        chunks: Option<usize>,
    ) -> Result<Simulation, SpecError> {
        spec.validate(limits)?;
        let defaulted = spec.loading.control.is_none();
        let mut spec = spec.filled();
        let columns = columns_for(&spec.scenario);
        let stop = spec.stop.clone();
        let (engine, setup, dt, settle_s) = if spec.lattice.is_irregular() {
            let built = crate::scenario::irregular::build(&spec, limits.max_sites as usize)?;
            let (run, setup) = Irregular::new(built, threads, chunks);
            let dt = spec
                .solver
                .time_step_s
                .unwrap_or_else(|| spec.solver.time_step_safety * run.critical_time_step());
            let (w, h) = spec.extent_mm();
            let mat = spec.material.resolve();
            let settle_s =
                10.0 * w.max(h) * 1e-3 / (mat.youngs_modulus_pa / mat.density_kg_m3).sqrt();
            (Engine::Irregular(Box::new(run)), setup, dt, settle_s)
        } else {
            let built = build(&spec)?;
            let dt = spec
                .solver
                .time_step_s
                .unwrap_or_else(|| spec.solver.time_step_safety * critical_time_step(&built));
            let (model, setup) = built.into_parts();
            let state = State::new(&model);
            let stepper = match chunks {
                Some(n) => Stepper::with_chunks(&model, n, threads),
                None => Stepper::new(&model, threads),
            };
            let settle_s = {
                let mat = spec.material.resolve();
                let lat = &model.lattice;
                let box_m = (lat.nx as f64).max(lat.ny as f64 * 3f64.sqrt() / 2.0) * lat.d;
                10.0 * box_m / (mat.youngs_modulus_pa / mat.density_kg_m3).sqrt()
            };
            let statics = if spec.loading_control() == LoadingControl::Static {
                // The boundary displacement is the control, as the explicit run's velocity is: a
                // curve that snaps back in it is followed by neither.
                match StaticSolver::new(&model, MAX_PROFILE_ENTRIES) {
                    Ok(solver) => Some(Box::new(solver.with_threads(threads))),
                    // A lattice too large to factor runs explicitly when the spec did not ask
                    // for the static path; the saved spec says so.
                    Err(_) if defaulted => {
                        spec.loading.control = Some(LoadingControl::Adaptive);
                        None
                    }
                    Err(e) => return Err(SpecError::single("loading.control", e)),
                }
            } else {
                None
            };
            let run = Regular {
                model,
                state,
                stepper,
                statics,
            };
            (Engine::Regular(Box::new(run)), setup, dt, settle_s)
        };
        let n_bc = engine.boundary_slots();
        let built_q = setup.probes.stress_ratio.map_or(1.0, |r| r.feed_forward);
        let ramp_steps = spec.loading.ramp_steps;
        let sim = Simulation {
            record: Record {
                curve: Curve {
                    columns: columns.iter().map(|c| c.name().to_string()).collect(),
                    rows: Vec::new(),
                },
                columns,
                curve_every: spec.output.curve_every_steps.unwrap_or(DEFAULT_CURVE_EVERY),
                points: 0,
                last_point_step: None,
                frames: VecDeque::new(),
                last_snapshot_step: None,
            },
            spec,
            setup,
            engine,
            report: StepReport {
                bc_force: vec![[0.0; 2]; n_bc],
                ..StepReport::default()
            },
            dt,
            control: LoadControl {
                speedup: 1.0,
                measure_filtered: 0.0,
                last_check_energies: (0.0, 0.0),
                rate: 0.0,
                stress_ratio_q: built_q,
                loaded_s: 0.0,
                elastic_start_pa: None,
                ramp_steps,
            },
            stopping: Stopping {
                criteria: stop,
                peak: (0.0, 0.0, 0.0),
                recent: VecDeque::with_capacity(PEAK_WINDOW_CHECKS + 1),
                settle_s,
                progress: 0.0,
            },
            energy: EnergyBook::default(),
            cracking: Cracking::default(),
            status: Status::Running,
            stop_reason: String::new(),
            error: None,
        };
        Ok(sim)
    }

    /// The lining in exterior rock's elastic start (`loading.elastic_start`): the state jumps to
    /// the lattice's elastic equilibrium at a far field below its first bond's elastic limit,
    /// with the work the far field did to get there, and the curve keeps the unloaded origin.
    /// Part of the run (its first `advance`), not of building it: a spec is checked and built
    /// without the solve.
    fn start_elastic(&mut self) -> Result<(), String> {
        let Some(ext) = &self.setup.probes.exterior else {
            return Ok(());
        };
        let Engine::Regular(run) = &mut self.engine else {
            return Ok(());
        };
        let run = &mut **run;
        if !self.spec.loading.elastic_start || run.statics.is_some() {
            return Ok(());
        }
        let start = StaticSolver::exterior_elastic_start(&run.model, ext)
            .map_err(|e| format!("loading.elastic_start: {e}; set it false to load from zero"))?;
        let stop_pa = self.stopping.criteria.stress_MPa.unwrap_or(f64::INFINITY) * 1e6;
        // σ_v stops the run where it is the larger stress; a λ > 1 stops on σ_h = λ σ_v.
        let stop_v = stop_pa / ext.lambda.max(1.0);
        let p0 = (crate::spec::ELASTIC_START_SHARE * start.first_limit_pa).min(0.5 * stop_v);
        if !(p0.is_finite() && p0 > 0.0) || ext.pa_per_s <= 0.0 {
            return Ok(());
        }
        self.record
            .curve
            .rows
            .push(vec![0.0; self.record.columns.len()]);
        for &(site, u) in &start.u_per_pa {
            run.state.ux[site] = p0 * u[0];
            run.state.uy[site] = p0 * u[1];
        }
        self.control.loaded_s = p0 / ext.pa_per_s;
        run.state.time_s = self.control.loaded_s;
        // At an equilibrium both are the lattice's strain energy.
        self.energy.external = start.work_per_pa2 * p0 * p0;
        self.energy.strain = self.energy.external;
        self.control.elastic_start_pa = Some(p0);
        let lat = &run.model.lattice;
        let mass = |site: usize| run.model.mass[lat.site_material[site] as usize];
        let m_u2: f64 = start
            .u_per_pa
            .iter()
            .map(|&(site, u)| mass(site) * (u[0] * u[0] + u[1] * u[1]))
            .sum();
        // The adaptive control's speed-up where its own criterion would have it: the quasi-static
        // motion v = ṗ u₁ has kinetic energy ½ ṗ² Σ m |u₁|² against the strain energy w p₀², and
        // the control grows the speed while that ratio is under half its threshold.
        if self.spec.loading_control() == LoadingControl::Adaptive {
            let ratio = 0.5 * self.spec.max_kinetic_share();
            let p_dot = p0 * (2.0 * start.work_per_pa2 * ratio / m_u2).sqrt();
            let l = &self.spec.loading;
            self.control.speedup = (p_dot / ext.pa_per_s).clamp(1.0, l.max_speedup);
        }
        // The run begins in that quasi-static motion, v = ṗ u₁ at full speed, instead of at rest
        // with a start-up ramp: from rest the far field's pull would be an impact, and the ramp
        // (2 000 steps at half speed on average) was an eighth of the default run. The motion's
        // kinetic energy is work put in, booked as such.
        let p_dot = ext.pa_per_s * self.control.speedup;
        for &(site, u) in &start.u_per_pa {
            run.state.vx[site] = p_dot * u[0];
            run.state.vy[site] = p_dot * u[1];
        }
        let kinetic = 0.5 * p_dot * p_dot * m_u2;
        self.energy.external += kinetic;
        self.energy.kinetic = kinetic;
        self.control.ramp_steps = 0;
        Ok(())
    }

    pub fn columns(&self) -> &[Column] {
        &self.record.columns
    }
    pub fn curve(&self) -> &Curve {
        &self.record.curve
    }
    pub fn is_running(&self) -> bool {
        self.status == Status::Running
    }
    pub fn status(&self) -> &Status {
        &self.status
    }
    /// The regular lattice's step splits its rows into this many chunks; the irregular one's
    /// passes run on this many threads.
    pub fn threads_chunks(&self) -> usize {
        match &self.engine {
            Engine::Regular(r) => r.stepper.chunks(),
            Engine::Irregular(i) => i.stepper.threads(),
        }
    }

    /// How many lattice sites a step sweeps (the rows' occupied windows; the irregular lattice's
    /// nodes).
    pub fn swept_sites(&self) -> usize {
        match &self.engine {
            Engine::Regular(r) => r.stepper.swept_sites(),
            Engine::Irregular(i) => i.stepper.model.nodes(),
        }
    }

    /// Steps (or static increments) taken.
    pub fn step(&self) -> u64 {
        self.engine.step_count()
    }

    /// Simulated time (s).
    pub fn time_s(&self) -> f64 {
        self.engine.time_s()
    }

    /// What steps the run: the regular or the irregular lattice.
    pub fn engine(&self) -> &Engine {
        &self.engine
    }

    /// The regular lattice's model and state (None on the irregular lattice).
    pub fn regular(&self) -> Option<&Regular> {
        match &self.engine {
            Engine::Regular(r) => Some(r),
            Engine::Irregular(_) => None,
        }
    }

    /// The regular lattice's model and state to change before the run (a test's pre-cut crack).
    pub fn regular_mut(&mut self) -> Option<&mut Regular> {
        match &mut self.engine {
            Engine::Regular(r) => Some(r),
            Engine::Irregular(_) => None,
        }
    }

    /// The lattice as frames and exports draw it.
    pub fn bond_graph(&self) -> BondGraph {
        self.engine.graph()
    }

    /// Particles and bonds of the lattice.
    pub fn particles(&self) -> usize {
        self.engine.particles()
    }
    pub fn bonds(&self) -> usize {
        self.engine.bonds()
    }
    /// Fraction of the way to the nearest stop criterion, 0–1.
    pub fn progress(&self) -> f64 {
        if self.status == Status::Running {
            self.stopping.progress.clamp(0.0, 0.999)
        } else {
            1.0
        }
    }

    /// Snapshots taken since the last call, oldest first.
    pub fn take_frames(&mut self) -> Vec<Snapshot> {
        self.record.frames.drain(..).collect()
    }

    /// The current damage (and displacement) snapshot.
    pub fn snapshot(&self) -> Snapshot {
        Snapshot {
            step: self.step(),
            time_s: self.time_s(),
            damage: self.engine.damage_bytes(),
            displacement_mm: self
                .spec
                .output
                .frame_displacements
                .then(|| self.engine.displacement_mm()),
        }
    }

    /// Step until the run ends or `max_steps` more steps have been taken; returns steps taken.
    pub fn advance(&mut self, max_steps: u64) -> u64 {
        let mut taken = 0;
        if self.step() == 0 && self.record.last_point_step.is_none() {
            if let Err(e) = self.start_elastic() {
                self.fail(e);
                return 0;
            }
            self.record_point();
            self.push_snapshot();
        }
        let quasi_static = self.engine.statics().is_some();
        while taken < max_steps && self.status == Status::Running {
            if quasi_static {
                self.one_increment();
            } else {
                self.one_step();
            }
            taken += 1;
            if self.status != Status::Running {
                break;
            }
            let step = self.step();
            // An increment is an equilibrium: every one is checked and recorded.
            if quasi_static || step.is_multiple_of(CHECK_EVERY) {
                self.check();
            }
            if self.status == Status::Running
                && (quasi_static || step.is_multiple_of(self.record.curve_every))
            {
                self.record_point();
                if self
                    .record
                    .points
                    .is_multiple_of(self.spec.output.frame_every_points)
                {
                    self.push_snapshot();
                }
            }
        }
        taken
    }

    /// Run to the end.
    pub fn run(&mut self) {
        while self.is_running() {
            self.advance(u64::MAX);
        }
    }

    fn one_step(&mut self) {
        let ramp = self.control.ramp_steps.max(1);
        let t = ((self.step() + 1) as f64 / ramp as f64).min(1.0);
        // Smooth start: a sudden velocity is an impact.
        // libm, not the platform's cos: the WASM build must take the same steps bit for bit.
        let ramp_f = 0.5 * (1.0 - libm::cos(std::f64::consts::PI * t));
        self.control.rate = ramp_f * self.control.speedup;
        // The strain and kinetic energies are read only where this step is checked or recorded
        // (`advance`), and the run-away tests below need no more: a blown-up state stays so.
        let state_energies = sums_state_energies(self.step() + 1, self.record.curve_every);
        let p = StepParams {
            dt: self.dt,
            rate: self.control.rate,
            alpha: self.spec.solver.damping,
            state_energies,
        };
        match &mut self.engine {
            Engine::Regular(run) => {
                let run = &mut **run;
                // The exterior rock's forces at the step's start, as the bonds' are.
                if let Some(ext) = &self.setup.probes.exterior {
                    let p_v = ext.pa_per_s * self.control.loaded_s;
                    let (u, rules) = (&run.state, &mut run.model.bc_rules);
                    ext.apply(p_v, &u.ux, &u.uy, rules);
                }
                run.stepper
                    .step(&run.model, &mut run.state, p, &mut self.report);
            }
            Engine::Irregular(run) => {
                run.step(p.dt, p.alpha, p.rate, &mut self.report);
                self.cracking.broken = run.stepper.broken;
            }
        }
        self.control.loaded_s += self.control.rate * self.dt;
        let s = &self.report.sums;
        self.energy.external += s.external_work;
        self.energy.damping += s.damping;
        self.energy.damage += s.damage;
        self.energy.refit += self.report.refit_energy;
        if !self.report.state_energies {
            self.book_events();
            return;
        }
        self.energy.strain = s.strain;
        self.energy.kinetic = s.kinetic;
        if !s.kinetic.is_finite() || !s.strain.is_finite() {
            self.fail(format!(
                "the run became unstable at step {} (kinetic energy {}): the time step {:.3e} s is too large for this lattice; leave solver.time_step_s unset or lower solver.time_step_safety",
                self.step(), s.kinetic, self.dt
            ));
            return;
        }
        // Energy can only come in through the boundaries: much more motion than work done means
        // the explicit integration is running away.
        let budget = self.energy.external.abs() + self.energy.strain;
        if s.kinetic > 10.0 * budget + 1e-9 && self.step() > 100 {
            self.fail(format!(
                "the run blew up at step {}: kinetic energy {:.3e} J exceeds ten times the work put in ({:.3e} J); reduce solver.time_step_s (now {:.3e} s) or the loading rate",
                self.step(), s.kinetic, budget, self.dt
            ));
            return;
        }
        self.book_events();
    }

    /// Broken bonds of the last step or increment: counts, and the lining's crack record.
    fn book_events(&mut self) {
        let mut broke_ring = false;
        let step = self.step();
        for e in &self.report.events {
            if !e.broke {
                continue;
            }
            self.cracking.broken += 1;
            if let (Some(ring), Engine::Regular(run)) =
                (self.setup.probes.ring.as_mut(), &self.engine)
            {
                let lat = &run.model.lattice;
                let ns = lat.sites();
                let (k, s) = (e.bond as usize / ns, e.bond as usize % ns);
                let t = lat.neighbour(s, k);
                if let Some(loc) = ring.record(lat, s, t) {
                    self.cracking.cracks.push(CrackEvent {
                        location: loc,
                        stress_MPa: 0.0,
                        sigma_v_MPa: None,
                        sigma_h_MPa: None,
                        step,
                    });
                }
                broke_ring = true;
            }
        }
        if let (Some(ring), Engine::Irregular(run)) =
            (self.setup.probes.ring.as_mut(), &mut self.engine)
        {
            let mut breaks = Vec::new();
            run.take_new_breaks(&mut breaks);
            let g = &run.graph;
            for &e in &breaks {
                let (a, b) = (g.a[e as usize] as usize, g.b[e as usize] as usize);
                let lining = [g.material[a], g.material[b]].contains(&ring.material);
                if let Some(loc) = ring.record_between([g.x[a], g.y[a]], [g.x[b], g.y[b]], lining) {
                    self.cracking.cracks.push(CrackEvent {
                        location: loc,
                        stress_MPa: 0.0,
                        sigma_v_MPa: None,
                        sigma_h_MPa: None,
                        step,
                    });
                }
                broke_ring = true;
            }
        }
        if broke_ring {
            let stress = self.stress_mpa();
            let in_situ = self.in_situ_mpa();
            for c in self.cracking.cracks.iter_mut().filter(|c| c.step == step) {
                c.stress_MPa = stress;
                c.sigma_v_MPa = in_situ.map(|s| s.0);
                c.sigma_h_MPa = in_situ.map(|s| s.1);
            }
            // Through-cracks change only when a ring bond breaks: counted here, read every check.
            let Some(ring) = &self.setup.probes.ring else {
                return;
            };
            self.cracking.hinges = ring.hinges();
            if matches!(self.spec.scenario, ScenarioSpec::LiningInRock(_)) {
                if self.cracking.failure_stress.is_none() && self.cracking.hinges >= 4 {
                    self.cracking.failure_stress = Some(stress);
                }
                if self.cracking.hinge_stress.is_none()
                    && ring.cracks_deeper_than(HINGE_DEPTH_SHARE) >= 4
                {
                    self.cracking.hinge_stress = Some(stress);
                }
            }
        }
    }

    /// One load increment of the static solver, in place of a step.
    fn one_increment(&mut self) {
        let Engine::Regular(run) = &mut self.engine else {
            return;
        };
        let run = &mut **run;
        let Some(solver) = run.statics.as_mut() else {
            return;
        };
        self.report.events.clear();
        let res = solver.increment(
            &mut run.state,
            &mut self.report.bc_force,
            &mut self.report.events,
        );
        if let Err(e) = res {
            return self.fail(e);
        }
        run.state.step += 1;
        run.state.time_s = solver.s;
        self.energy.external = solver.external_work;
        self.energy.damage = solver.damage_energy;
        self.energy.strain = solver.strain_energy();
        self.energy.kinetic = 0.0;
        self.control.rate = 0.0;
        self.book_events();
    }

    /// The static solver's work counters (None for an explicit run).
    pub fn static_stats(&self) -> Option<StaticStats> {
        self.engine.statics().map(|s| s.stats)
    }

    fn fail(&mut self, msg: String) {
        self.status = Status::Failed;
        self.stop_reason = "failed".into();
        self.error = Some(msg);
        self.record_point();
        self.push_snapshot();
    }

    fn finish(&mut self, reason: String) {
        self.status = Status::Done;
        self.stop_reason = reason;
        self.record_point();
        self.push_snapshot();
    }

    fn push_snapshot(&mut self) {
        if self.record.last_snapshot_step == Some(self.step()) {
            return;
        }
        self.record.last_snapshot_step = Some(self.step());
        let snap = self.snapshot();
        self.record.frames.push_back(snap);
        // A caller that never drains frames keeps memory bounded.
        while self.record.frames.len() > 4096 {
            self.record.frames.pop_front();
        }
    }
}

/// The lattice `spec` builds, as frames draw it, without a run (the server's VTK export rebuilds
/// it so rather than store it twice).
pub fn bond_graph_of(spec: &Spec) -> Result<BondGraph, SpecError> {
    let spec = spec.filled();
    if spec.lattice.is_irregular() {
        let max_nodes = Limits::default().max_sites as usize;
        Ok(crate::scenario::irregular::build(&spec, max_nodes)?.graph)
    } else {
        Ok(BondGraph::of_lattice(&build(&spec)?.model.lattice))
    }
}

/// Critical time step 2/ω_max with ω_max² ≈ 6 (k_n + k_s) / m, the largest over bond classes and
/// particle masses (a triangular lattice's highest mode has ω² = 6 k_n / m for the normal springs).
pub fn critical_time_step(b: &Built) -> f64 {
    critical_time_step_of(&b.model)
}

fn critical_time_step_of(m: &Model) -> f64 {
    let kmax = m
        .classes
        .iter()
        .map(|c| c.kn + c.ks.max(0.0))
        .fold(0.0, f64::max);
    let mmin = m.mass.iter().cloned().fold(f64::INFINITY, f64::min);
    2.0 / (6.0 * kmax / mmin).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The run records a step where it ends (a stop, a failure) as well as on its cadence: the
    /// guard must see the step, not a column that only looks like one.
    #[test]
    fn a_step_recorded_twice_gives_one_curve_row() {
        let spec = Spec::from_json(
            r#"{"scenario": {"kind": "uniaxial"}, "particle_size_mm": 10,
                "loading": {"control": "constant"}}"#,
        )
        .unwrap();
        let mut sim = Simulation::new(&spec, &Limits::default(), 1).unwrap();
        sim.advance(250);
        let rows = sim.curve().rows.len();
        sim.record_point();
        sim.record_point();
        assert_eq!(sim.curve().rows.len(), rows + 1);
        sim.advance(1);
        sim.record_point();
        assert_eq!(sim.curve().rows.len(), rows + 2);
    }
}
