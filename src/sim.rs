//! A run: a scenario's model stepped under a loading control, measured by its probes, stopped by
//! its criteria, with curves, damage frames and a summary. No clocks and no I/O here, so the same
//! code runs natively, on the server's worker threads and in the browser.

use crate::frame::{quantise, Snapshot};
use crate::kernel::{StepParams, StepReport, Stepper};
use crate::model::State;
use crate::probe::Location;
use crate::scenario::{build, Built};
use crate::spec::{Limits, LoadingControl, ScenarioSpec, Spec, SpecError, StopSpec};
use crate::statics::{StaticSolver, StaticStats};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Checks (every [`CHECK_EVERY`] steps) over which the reaction's median gives the peak.
const PEAK_WINDOW_CHECKS: usize = 51;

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

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[allow(non_snake_case)]
pub struct CrackEvent {
    pub location: Location,
    /// The scenario's stress (`stress_MPa`): the pad stress, or the lining in rock's σ_v.
    pub stress_MPa: f64,
    /// Lining in rock: both boundary stresses at the event.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma_v_MPa: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma_h_MPa: Option<f64>,
    pub step: u64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    Running,
    Done,
    Failed,
}

/// `summary.json` of a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[allow(non_snake_case)]
pub struct Summary {
    pub scenario: String,
    pub status: Status,
    pub stop_reason: String,
    pub particles: usize,
    pub bonds: usize,
    pub steps: u64,
    pub time_step_s: f64,
    pub simulated_time_s: f64,
    /// Filled in by the caller that owns a clock.
    pub wall_seconds: f64,
    /// Peak of the reported load, the support reaction's median over 510 steps (kN).
    pub peak_load_kN: f64,
    pub cmod_at_peak_mm: Option<f64>,
    pub load_point_displacement_at_peak_mm: f64,
    pub broken_bonds: usize,
    /// Energy released by bond damage (J).
    pub dissipated_energy_J: f64,
    pub damping_energy_J: f64,
    pub external_work_J: f64,
    /// Strain and kinetic energy at the last check (every 10th step) or curve point: the steps in
    /// between do not sum them. A finished run's are its last step's.
    pub strain_energy_J: f64,
    pub kinetic_energy_J: f64,
    /// Elastic energy that refitting strain clusters put in (negative: took out) when damaged
    /// bonds faded out of them (J): no force does that work; the balance counts it beside W_ext.
    #[serde(default)]
    pub cluster_refit_energy_J: f64,
    /// |W_ext + refit − (strain + kinetic + damage + damping)| / W_ext at the end of the run.
    pub energy_balance_error: f64,
    /// The largest such error over the run's points after the first 5% of the external work.
    pub energy_balance_error_max: f64,
    /// Largest |applied − reaction| / reaction over the curve's points after the start-up ramp
    /// with the reaction above half the run's peak (0 where the load is put in and reacted at the
    /// same particles).
    pub load_gap_max: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dissipated_energy_per_ligament_area_N_m: Option<f64>,
    /// Beam: the ligament the lattice carries, from its notch tip (halfway between the highest
    /// cut and the lowest intact bond across the notch's mid-line) to its top face (top row + h/2);
    /// the drawn one is depth − notch depth, and the peak load goes roughly with its square.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lattice_ligament_mm: Option<f64>,
    /// `loading.control = "static"`: the solver's increments (the `steps` above), equilibrium
    /// iterations, factorisations and CG iterations.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub static_solver: Option<StaticStats>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub E_GPa: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub nu: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tensile_strength_MPa: Option<f64>,
    /// Uniaxial compression: the peak stress of a block that cracked (MPa).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub compressive_strength_MPa: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub first_crack_stress_MPa: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub failure_stress_MPa: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub crack_sequence: Option<Vec<CrackEvent>>,
    /// Linings: what `stress_MPa`, the first-crack and the failure stresses are.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stress_measure: Option<String>,
    pub error: Option<String>,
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

#[derive(Clone, Debug, Default)]
struct Energies {
    external: f64,
    damping: f64,
    damage: f64,
    refit: f64,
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

pub struct Simulation {
    pub spec: Spec,
    pub built: Built,
    pub state: State,
    stepper: Stepper,
    report: StepReport,
    pub dt: f64,
    stop: StopSpec,
    /// Adaptive speed-up factor over the scenario's velocity.
    speedup: f64,
    measure_filtered: f64,
    /// External work and damage dissipation at the previous check (for their rates).
    last_check_energies: (f64, f64),
    rate: f64,
    energies: Energies,
    /// Strain and kinetic energy at the last step that summed them (every check and curve point).
    last_strain: f64,
    last_kinetic: f64,
    broken: usize,
    curve: Curve,
    columns: Vec<&'static str>,
    curve_every: u64,
    points: u64,
    peak: (f64, f64, f64),
    balance_max: f64,
    cracks: Vec<CrackEvent>,
    failure_stress: Option<f64>,
    status: Status,
    stop_reason: String,
    error: Option<String>,
    frames: VecDeque<Snapshot>,
    /// (reaction, peak abscissa, external work) at the last [`PEAK_WINDOW_CHECKS`] checks.
    recent: VecDeque<(f64, f64, f64)>,
    last_snapshot_step: Option<u64>,
    /// The step of the curve's last row: a step is recorded once, however it ends.
    last_point_step: Option<u64>,
    progress: f64,
    /// Simulated time before which a load drop is not a failure: ten P-wave transits of the
    /// lattice's box, the start-up transient in which the reaction still rings around a small
    /// value (a very weak bond, e.g. of a Weibull m = 1.5, can break in it).
    settle_s: f64,
    /// The quasi-static solver of `loading.control = "static"` (None: explicit steps).
    statics: Option<Box<StaticSolver>>,
    /// Lining in rock: the minor faces' velocity over the major's (`StressRatio`).
    stress_ratio_q: f64,
}

/// Largest stiffness profile the static solver factors (8 bytes an entry: 1.6 GB).
const MAX_PROFILE_ENTRIES: usize = 200_000_000;

impl Simulation {
    /// Validate and build; `threads` = 0 uses every core (the answer does not depend on it).
    pub fn new(spec: &Spec, limits: &Limits, threads: usize) -> Result<Simulation, SpecError> {
        Self::with_chunks(spec, limits, threads, None)
    }

    /// As [`Simulation::new`], splitting the rows into `chunks` pieces instead of choosing by size
    /// (tests use it to show that neither threads nor chunks change the result).
    pub fn with_chunks(
        spec: &Spec,
        limits: &Limits,
        threads: usize,
        chunks: Option<usize>,
    ) -> Result<Simulation, SpecError> {
        spec.validate(limits)?;
        let defaulted = spec.loading.control.is_none();
        let mut spec = spec.filled();
        let built = build(&spec)?;
        let model = &built.model;
        let dt = spec
            .solver
            .time_step_s
            .unwrap_or_else(|| spec.solver.time_step_safety * critical_time_step(&built));
        let state = State::new(model);
        let stepper = match chunks {
            Some(n) => Stepper::with_chunks(model, n, threads),
            None => Stepper::new(model, threads),
        };
        let columns = columns_for(&spec.scenario);
        let stop = spec.stop.clone();
        let settle_s = {
            let mat = spec.material.resolve();
            let lat = &model.lattice;
            let box_m = (lat.nx as f64).max(lat.ny as f64 * 3f64.sqrt() / 2.0) * lat.d;
            10.0 * box_m / (mat.youngs_modulus_pa / mat.density_kg_m3).sqrt()
        };
        let n_bc = model.bc_sites.len();
        let built_q = built.probes.stress_ratio.map_or(1.0, |r| r.feed_forward);
        let statics = if spec.loading_control() == LoadingControl::Static {
            // The boundary displacement is the control, as the explicit run's velocity is: a
            // curve that snaps back in it is followed by neither.
            match StaticSolver::new(model, MAX_PROFILE_ENTRIES) {
                Ok(solver) => Some(Box::new(solver.with_threads(threads))),
                // A lattice too large to factor runs explicitly when the spec did not ask for
                // the static path; the saved spec says so.
                Err(_) if defaulted => {
                    spec.loading.control = Some(LoadingControl::Adaptive);
                    None
                }
                Err(e) => return Err(SpecError::single("loading.control", e)),
            }
        } else {
            None
        };
        Ok(Simulation {
            curve: Curve {
                columns: columns.iter().map(|c| c.to_string()).collect(),
                rows: Vec::new(),
            },
            columns,
            curve_every: spec.output.curve_every_steps.unwrap_or(DEFAULT_CURVE_EVERY),
            spec,
            built,
            state,
            stepper,
            report: StepReport {
                bc_force: vec![[0.0; 2]; n_bc],
                ..StepReport::default()
            },
            dt,
            stop,
            speedup: 1.0,
            measure_filtered: 0.0,
            last_check_energies: (0.0, 0.0),
            rate: 0.0,
            energies: Energies::default(),
            last_strain: 0.0,
            last_kinetic: 0.0,
            broken: 0,
            points: 0,
            peak: (0.0, 0.0, 0.0),
            balance_max: 0.0,
            cracks: Vec::new(),
            failure_stress: None,
            status: Status::Running,
            stop_reason: String::new(),
            error: None,
            frames: VecDeque::new(),
            recent: VecDeque::with_capacity(PEAK_WINDOW_CHECKS + 1),
            last_snapshot_step: None,
            last_point_step: None,
            progress: 0.0,
            settle_s,
            stress_ratio_q: built_q,
            statics,
        })
    }

    pub fn columns(&self) -> &[&'static str] {
        &self.columns
    }
    pub fn curve(&self) -> &Curve {
        &self.curve
    }
    pub fn is_running(&self) -> bool {
        self.status == Status::Running
    }
    pub fn status(&self) -> &Status {
        &self.status
    }
    pub fn threads_chunks(&self) -> usize {
        self.stepper.chunks()
    }

    /// How many lattice sites a step sweeps (the rows' occupied windows).
    pub fn swept_sites(&self) -> usize {
        self.stepper.swept_sites()
    }
    /// Fraction of the way to the nearest stop criterion, 0–1.
    pub fn progress(&self) -> f64 {
        if self.status == Status::Running {
            self.progress.clamp(0.0, 0.999)
        } else {
            1.0
        }
    }

    /// Snapshots taken since the last call, oldest first.
    pub fn take_frames(&mut self) -> Vec<Snapshot> {
        self.frames.drain(..).collect()
    }

    /// The current damage (and displacement) snapshot.
    pub fn snapshot(&self) -> Snapshot {
        let lat = &self.built.model.lattice;
        let damage = lat
            .bonds()
            .iter()
            .map(|&(b, _, _)| quantise(self.state.damage[b]))
            .collect();
        let displacement_mm = self.spec.output.frame_displacements.then(|| {
            lat.particles()
                .map(|s| {
                    [
                        (self.state.ux[s] * 1e3) as f32,
                        (self.state.uy[s] * 1e3) as f32,
                    ]
                })
                .collect()
        });
        Snapshot {
            step: self.state.step,
            time_s: self.state.time_s,
            damage,
            displacement_mm,
        }
    }

    /// Step until the run ends or `max_steps` more steps have been taken; returns steps taken.
    pub fn advance(&mut self, max_steps: u64) -> u64 {
        let mut taken = 0;
        if self.state.step == 0 && self.curve.rows.is_empty() {
            self.record_point();
            self.push_snapshot();
        }
        let quasi_static = self.statics.is_some();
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
            let step = self.state.step;
            // An increment is an equilibrium: every one is checked and recorded.
            if quasi_static || step.is_multiple_of(CHECK_EVERY) {
                self.check();
            }
            if self.status == Status::Running
                && (quasi_static || step.is_multiple_of(self.curve_every))
            {
                self.record_point();
                if self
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
        let ramp = self.spec.loading.ramp_steps.max(1);
        let t = ((self.state.step + 1) as f64 / ramp as f64).min(1.0);
        // Smooth start: a sudden velocity is an impact.
        // libm, not the platform's cos: the WASM build must take the same steps bit for bit.
        let ramp_f = 0.5 * (1.0 - libm::cos(std::f64::consts::PI * t));
        self.rate = ramp_f * self.speedup;
        // The strain and kinetic energies are read only where this step is checked or recorded
        // (`advance`), and the run-away tests below need no more: a blown-up state stays so.
        let state_energies = sums_state_energies(self.state.step + 1, self.curve_every);
        let p = StepParams {
            dt: self.dt,
            rate: self.rate,
            alpha: self.spec.solver.damping,
            state_energies,
        };
        self.stepper
            .step(&self.built.model, &mut self.state, p, &mut self.report);
        let s = &self.report.sums;
        self.energies.external += s.external_work;
        self.energies.damping += s.damping;
        self.energies.damage += s.damage;
        self.energies.refit += self.report.refit_energy;
        if !self.report.state_energies {
            self.book_events();
            return;
        }
        self.last_strain = s.strain;
        self.last_kinetic = s.kinetic;
        if !s.kinetic.is_finite() || !s.strain.is_finite() {
            self.fail(format!(
                "the run became unstable at step {} (kinetic energy {}): the time step {:.3e} s is too large for this lattice; leave solver.time_step_s unset or lower solver.time_step_safety",
                self.state.step, s.kinetic, self.dt
            ));
            return;
        }
        // Energy can only come in through the boundaries: much more motion than work done means
        // the explicit integration is running away.
        let budget = self.energies.external.abs() + self.last_strain;
        if s.kinetic > 10.0 * budget + 1e-9 && self.state.step > 100 {
            self.fail(format!(
                "the run blew up at step {}: kinetic energy {:.3e} J exceeds ten times the work put in ({:.3e} J); reduce solver.time_step_s (now {:.3e} s) or the loading rate",
                self.state.step, s.kinetic, budget, self.dt
            ));
            return;
        }
        self.book_events();
    }

    /// Broken bonds of the last step or increment: counts, and the lining's crack record.
    fn book_events(&mut self) {
        let mut broke_ring = false;
        for e in &self.report.events {
            if !e.broke {
                continue;
            }
            self.broken += 1;
            if let Some(ring) = self.built.probes.ring.as_mut() {
                let lat = &self.built.model.lattice;
                let ns = lat.sites();
                let (k, s) = (e.bond as usize / ns, e.bond as usize % ns);
                let t = lat.neighbour(s, k);
                if let Some(loc) = ring.record(lat, s, t) {
                    self.cracks.push(CrackEvent {
                        location: loc,
                        stress_MPa: 0.0,
                        sigma_v_MPa: None,
                        sigma_h_MPa: None,
                        step: self.state.step,
                    });
                }
                broke_ring = true;
            }
        }
        if broke_ring {
            let stress = self.stress_mpa();
            let in_situ = self.in_situ_mpa();
            for c in self.cracks.iter_mut().filter(|c| c.step == self.state.step) {
                c.stress_MPa = stress;
                c.sigma_v_MPa = in_situ.map(|s| s.0);
                c.sigma_h_MPa = in_situ.map(|s| s.1);
            }
            if self.failure_stress.is_none()
                && matches!(self.spec.scenario, ScenarioSpec::LiningInRock(_))
            {
                if let Some(ring) = &self.built.probes.ring {
                    if ring.hinges() >= 4 {
                        self.failure_stress = Some(stress);
                    }
                }
            }
        }
    }

    /// One load increment of the static solver, in place of a step.
    fn one_increment(&mut self) {
        let Some(solver) = self.statics.as_mut() else {
            return;
        };
        self.report.events.clear();
        let res = solver.increment(
            &mut self.state,
            &mut self.report.bc_force,
            &mut self.report.events,
        );
        if let Err(e) = res {
            return self.fail(e);
        }
        self.state.step += 1;
        self.state.time_s = solver.s;
        self.energies.external = solver.external_work;
        self.energies.damage = solver.damage_energy;
        self.last_strain = solver.strain_energy();
        self.last_kinetic = 0.0;
        self.rate = 0.0;
        self.book_events();
    }

    /// The static solver's work counters (None for an explicit run).
    pub fn static_stats(&self) -> Option<StaticStats> {
        self.statics.as_ref().map(|s| s.stats)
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
        if self.last_snapshot_step == Some(self.state.step) {
            return;
        }
        self.last_snapshot_step = Some(self.state.step);
        let snap = self.snapshot();
        self.frames.push_back(snap);
        // A caller that never drains frames keeps memory bounded.
        while self.frames.len() > 4096 {
            self.frames.pop_front();
        }
    }

    fn load_kn(&self) -> f64 {
        self.built.probes.reaction.force(&self.report.bc_force) / 1e3
    }
    fn applied_kn(&self) -> f64 {
        self.built.probes.applied.force(&self.report.bc_force) / 1e3
    }

    /// Scenario stress (MPa): axial stress of the block, pad stress of the lining test, the major
    /// in-situ stress of the lining in rock.
    fn stress_mpa(&self) -> f64 {
        let p = &self.built.probes;
        match &self.spec.scenario {
            ScenarioSpec::Uniaxial(_) => {
                p.reaction.force(&self.report.bc_force) / p.section_m2 / 1e6
            }
            ScenarioSpec::LiningTest(_) => {
                p.reaction.force(&self.report.bc_force) / p.stress_area_m2 / 1e6
            }
            ScenarioSpec::LiningInRock(_) => self.in_situ_mpa().map_or(f64::NAN, |s| s.0),
            ScenarioSpec::ThreePointBending(_) => f64::NAN,
        }
    }

    /// Lining in rock: the vertical and horizontal in-situ stresses (σ_v, σ_h), MPa, compression
    /// positive, from the reactions on the top and right faces over the faces' areas; with the
    /// far-field boundary, the far field those reactions carry (`Probes::far_field`).
    fn in_situ_mpa(&self) -> Option<(f64, f64)> {
        let p = &self.built.probes;
        let h = p.horizontal.as_ref()?;
        let bc = &self.report.bc_force;
        let to_mpa = |f: f64| f / p.stress_area_m2 / 1e6;
        let Some(ff) = p.far_field else {
            return Some((to_mpa(p.reaction.force(bc)), to_mpa(h.force(bc))));
        };
        let [kx, ky, kxy] = ff.per_face_mean;
        let (sxx, syy) = (kx * to_mpa(h.force(bc)), ky * to_mpa(p.reaction.force(bc)));
        if ff.orientation_rad == 0.0 {
            return Some((syy, sxx));
        }
        let sxy = kxy * p.top_shear.as_ref().map_or(0.0, |t| to_mpa(t.force(bc)));
        // Into the specimen's axes: e_v = (−sin φ, cos φ), e_h = (cos φ, sin φ).
        let (c, s) = (libm::cos(ff.orientation_rad), libm::sin(ff.orientation_rad));
        Some((
            s * s * sxx + c * c * syy - 2.0 * c * s * sxy,
            c * c * sxx + s * s * syy + 2.0 * c * s * sxy,
        ))
    }

    /// The stress the `stress_MPa` stop reads: the lining in rock's major in-situ stress (the
    /// paper's cap of 60 MPa is on the larger one), else the scenario's stress.
    fn stop_stress_mpa(&self) -> f64 {
        match self.in_situ_mpa() {
            Some((v, h)) => v.max(h),
            None => self.stress_mpa(),
        }
    }

    /// λ held as σ_h / σ_v: the minor faces' velocity from the measured stresses (every check).
    fn hold_stress_ratio(&mut self) {
        let (Some(ratio), Some((sv, sh))) = (self.built.probes.stress_ratio, self.in_situ_mpa())
        else {
            return;
        };
        // Until the ramp is over the faces' reactions are the start-up wave's, not stresses.
        if self.state.step <= self.spec.loading.ramp_steps {
            return;
        }
        let target = ratio.next_q(sv, sh);
        // Filtered: a reaction rings for a few transits after every crack.
        self.stress_ratio_q += 0.2 * (target - self.stress_ratio_q);
        let (vx, vy) = ratio.velocities(self.stress_ratio_q);
        self.built.model.bc_rules = crate::scenario::in_situ_rules(vx, vy);
    }

    fn energy_error(&self) -> f64 {
        let e = &self.energies;
        let stored = self.last_strain + self.last_kinetic + e.damage + e.damping;
        // The refits' energy is the model's own, put in (or taken out) without a force: counted
        // on the supply side, and reported on its own so it cannot hide a leak.
        if e.external.abs() > 0.0 {
            (e.external + e.refit - stored).abs() / e.external.abs()
        } else {
            0.0
        }
    }

    fn value(&self, c: &str) -> f64 {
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

    fn record_point(&mut self) {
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

    /// External work at the peak so far (for deciding when the balance is meaningful).
    fn peak_work_scale(&self) -> f64 {
        self.peak.2.max(1e-30)
    }

    /// Controller and stop criteria.
    fn check(&mut self) {
        let load = self.load_kn();
        let applied = self.applied_kn();
        let (lpd, cmod, axial, separate_supports) = {
            let st = &self.state;
            let p = &self.built.probes;
            (
                p.load_point.displacement(&self.built.model, st) * 1e3,
                p.cmod.map(|q| q.value(st) * 1e3),
                p.axial.map(|q| q.value(st).abs()),
                p.applied.slots != p.reaction.slots,
            )
        };
        // The peak reads the median of the reaction over the last 510 steps
        // (a load cell's filter): a brittle crack event rings the specimen, and as the lining's
        // crown cracked under quasi-static loading its support reaction spiked from 114 kN to
        // 282 kN for a few hundred steps (a 100-step mean still read 147 kN). The median drops
        // such spikes and follows a slow curve; the peak's abscissa is the window's middle sample,
        // so it does not lag. For the beam the abscissa is the CMOD, else the load-point travel.
        self.recent
            .push_back((load, cmod.unwrap_or(lpd), self.energies.external));
        // Equilibria do not ring: the static solver's peak is the largest load itself.
        if self.statics.is_some() && self.recent.len() > 1 {
            self.recent.pop_front();
        }
        if self.recent.len() > PEAK_WINDOW_CHECKS {
            self.recent.pop_front();
        }
        // On the stack: this runs every 10 steps.
        let mut window = [0.0f64; PEAK_WINDOW_CHECKS];
        let loads = &mut window[..self.recent.len()];
        for (l, r) in loads.iter_mut().zip(&self.recent) {
            *l = r.0;
        }
        loads.sort_unstable_by(f64::total_cmp);
        let load_median = loads[loads.len() / 2];
        if load_median > self.peak.0 {
            let middle = self.recent[self.recent.len() / 2];
            self.peak = (load_median, middle.1, middle.2);
        }
        let gap = if separate_supports && self.peak.0 > 0.0 {
            (applied - load).abs() / load.abs().max(0.5 * self.peak.0)
        } else {
            0.0
        };
        if self.spec.loading_control() == LoadingControl::Adaptive {
            self.adapt(gap, separate_supports);
        }
        self.hold_stress_ratio();
        // Stop criteria.
        let stop = self.stop.clone();
        let mut prog: f64 = 0.0;
        if let (Some(lim), Some(c)) = (stop.cmod_mm, cmod) {
            prog = prog.max(c / lim);
            if c >= lim {
                return self.finish(format!("CMOD reached {lim} mm"));
            }
        }
        if let Some(lim) = stop.load_point_displacement_mm {
            prog = prog.max(lpd / lim);
            if lpd >= lim {
                return self.finish(format!("load-point displacement reached {lim} mm"));
            }
        }
        if let Some(f) = stop.load_drop_fraction {
            // Past the first broken bond, the load's fall from its peak toward the stop.
            if self.peak.0 > 0.0 && self.broken > 0 && f < 1.0 {
                let fall = (self.peak.0 - load_median) / ((1.0 - f) * self.peak.0);
                prog = prog.max(fall.clamp(0.0, 1.0));
            }
            // The median, as the peak: a raw dip in a crack's ringing is not a failure.
            if self.peak.0 > 0.0
                && load_median < f * self.peak.0
                && self.broken > 0
                && self.state.time_s >= self.settle_s
            {
                return self.finish(format!("load fell below {f} of its peak"));
            }
        }
        if let Some(lim) = stop.stress_MPa {
            let s = self.stop_stress_mpa();
            if s.is_finite() {
                prog = prog.max(s / lim);
                if s >= lim {
                    return self.finish(format!("stress reached {lim} MPa"));
                }
            }
        }
        if let (Some(lim), Some(e)) = (stop.strain, axial) {
            prog = prog.max(e / lim);
            if e >= lim {
                return self.finish(format!("strain reached {lim}"));
            }
        }
        if let Some(n) = stop.max_steps {
            prog = prog.max(self.state.step as f64 / n as f64);
            if self.state.step >= n {
                return self.finish(format!("max_steps {n} reached"));
            }
        }
        self.progress = prog;
    }

    /// Drive as fast as the response stays quasi-static: the gap between the load put in and the
    /// support reaction (or, without separate supports, the kinetic over strain energy) is held
    /// under the spec's threshold.
    fn adapt(&mut self, gap: f64, separate_supports: bool) {
        let l = &self.spec.loading;
        let target = l.max_load_gap;
        let measure = if separate_supports && self.peak.0 > 0.0 {
            gap / target
        } else if self.last_strain > 0.0 {
            // Kinetic energy a small fraction of the strain energy.
            (self.last_kinetic / self.last_strain) / (0.1 * target)
        } else {
            0.0
        };
        // Damage dissipation as a share of the work put in since the last check: cracking begins
        // before the gap shows it, and braking late makes an inertial spike of its own.
        let (w0, d0) = self.last_check_energies;
        let (w1, d1) = (self.energies.external, self.energies.damage);
        self.last_check_energies = (w1, d1);
        let dissipation = if w1 - w0 > 0.0 {
            ((d1 - d0) / (w1 - w0)).max(0.0)
        } else {
            0.0
        };
        let measure = match l.max_dissipation_share {
            Some(share) => measure.max(dissipation / share),
            None => measure,
        };
        // A filtered measure: single crack events spike the gap for a few checks, and a controller
        // that jumps at every spike makes impacts of its own.
        self.measure_filtered += 0.1 * (measure - self.measure_filtered);
        if self.state.step < l.ramp_steps {
            return;
        }
        let m = self
            .measure_filtered
            .max(measure.min(4.0 * self.measure_filtered.max(0.25)));
        // Small multiplicative changes keep the boundary's acceleration (an inertial load) small.
        // Below the scenario's velocity only once damage has begun: the elastic response does not
        // depend on the rate, and early on the damping gap is large beside the still small load.
        let floor = if self.energies.damage > 0.0 {
            l.min_speedup
        } else {
            l.min_speedup.max(1.0)
        };
        if m > 1.0 {
            self.speedup = (self.speedup * 0.97).max(floor);
        } else if m < 0.5 {
            self.speedup = (self.speedup * 1.005).min(l.max_speedup);
        }
    }

    pub fn summary(&self) -> Summary {
        let m = &self.built.model;
        let lat = &m.lattice;
        let is_beam = matches!(self.spec.scenario, ScenarioSpec::ThreePointBending(_));
        let is_lining = matches!(
            self.spec.scenario,
            ScenarioSpec::LiningTest(_) | ScenarioSpec::LiningInRock(_)
        );
        let mut s = Summary {
            scenario: self.spec.scenario.kind().into(),
            status: self.status.clone(),
            stop_reason: self.stop_reason.clone(),
            particles: lat.count_particles(),
            bonds: lat.count_bonds(),
            steps: self.state.step,
            time_step_s: self.dt,
            simulated_time_s: self.state.time_s,
            wall_seconds: 0.0,
            peak_load_kN: self.peak.0,
            cmod_at_peak_mm: if is_beam { Some(self.peak.1) } else { None },
            load_point_displacement_at_peak_mm: if is_beam { f64::NAN } else { self.peak.1 },
            broken_bonds: self.broken,
            dissipated_energy_J: self.energies.damage,
            damping_energy_J: self.energies.damping,
            external_work_J: self.energies.external,
            strain_energy_J: self.last_strain,
            kinetic_energy_J: self.last_kinetic,
            cluster_refit_energy_J: self.energies.refit,
            energy_balance_error: self.energy_error(),
            energy_balance_error_max: self.balance_max,
            load_gap_max: self.load_gap_max(),
            dissipated_energy_per_ligament_area_N_m: None,
            lattice_ligament_mm: self
                .built
                .probes
                .lattice_ligament
                .map(|g| g.depth_m() * 1e3),
            static_solver: self.static_stats(),
            E_GPa: None,
            nu: None,
            tensile_strength_MPa: None,
            compressive_strength_MPa: None,
            first_crack_stress_MPa: None,
            failure_stress_MPa: None,
            crack_sequence: None,
            stress_measure: match &self.spec.scenario {
                ScenarioSpec::LiningTest(_) => Some(
                    "the pad stress: the invert's reaction over the pad's chord × thickness".into(),
                ),
                ScenarioSpec::LiningInRock(r) => Some(match r.boundary {
                    crate::spec::InSituBoundary::FarField => "sigma_v_MPa, the vertical in-situ stress (the paper's hρg): the far field the top face's reaction carries; sigma_h_MPa beside it".into(),
                    crate::spec::InSituBoundary::Uniform => "sigma_v_MPa, the vertical in-situ stress (the paper's hρg): the top face's reaction over its area; sigma_h_MPa beside it".into(),
                }),
                _ => None,
            },
            error: self.error.clone(),
        };
        if is_beam {
            if let ScenarioSpec::ThreePointBending(b) = &self.spec.scenario {
                let lig = (b.depth_mm - b.notch_depth_mm) * 1e-3 * self.spec.thickness_m();
                s.dissipated_energy_per_ligament_area_N_m = Some(self.energies.damage / lig);
            }
            // Load-point displacement at peak is not tracked separately for the beam.
            s.load_point_displacement_at_peak_mm = self.value_at_peak(col::LOAD_POINT);
        }
        if let ScenarioSpec::Uniaxial(u) = &self.spec.scenario {
            // Per area of the cross-section between the notch tips (the whole width without).
            let lig = (u.width_mm - 2.0 * u.notch_depth_mm) * 1e-3 * self.spec.thickness_m();
            s.dissipated_energy_per_ligament_area_N_m = Some(self.energies.damage / lig);
            let (e2, nu2, peak) = self.fit_elastic();
            let (e, nu) = match self.spec.plane() {
                crate::material::Plane::Stress => (e2, nu2),
                crate::material::Plane::Strain => {
                    let nu = nu2 / (1.0 + nu2);
                    (e2 * (1.0 - nu * nu), nu)
                }
            };
            s.E_GPa = Some(e / 1e9);
            s.nu = Some(nu);
            // Only a block that cracked has shown its strength.
            let strength = (self.broken > 0).then_some(peak);
            match &self.spec.scenario {
                ScenarioSpec::Uniaxial(u) if u.mode == crate::spec::UniaxialMode::Compression => {
                    s.compressive_strength_MPa = strength
                }
                _ => s.tensile_strength_MPa = strength,
            }
        }
        if is_lining {
            s.first_crack_stress_MPa = self.cracks.first().map(|c| c.stress_MPa);
            s.failure_stress_MPa = match &self.spec.scenario {
                ScenarioSpec::LiningTest(_) => self
                    .curve
                    .column(col::STRESS)
                    .map(|v| v.into_iter().fold(0.0, f64::max)),
                _ => self.failure_stress,
            };
            s.crack_sequence = Some(self.cracks.clone());
        }
        s
    }

    /// The gap is judged against the run's final peak: judged online, against the peak so far, the
    /// first points after the ramp count with loads a few per cent of the peak and noisy gaps.
    fn load_gap_max(&self) -> f64 {
        let p = &self.built.probes;
        let (Some(load), Some(applied), Some(step)) = (
            self.curve.column(col::LOAD),
            self.curve.column(col::APPLIED),
            self.curve.column(col::STEP),
        ) else {
            return 0.0;
        };
        let peak = self.peak.0;
        if p.applied.slots == p.reaction.slots || peak.is_nan() || peak <= 0.0 {
            return 0.0;
        }
        let ramp = self.spec.loading.ramp_steps as f64;
        load.iter()
            .zip(&applied)
            .zip(&step)
            .filter(|((l, _), s)| **l > 0.5 * peak && **s > ramp)
            .map(|((l, a), _)| (a - l).abs() / l)
            .fold(0.0, f64::max)
    }

    fn value_at_peak(&self, c: &str) -> f64 {
        let (Some(load), Some(v)) = (self.curve.column(col::LOAD), self.curve.column(c)) else {
            return f64::NAN;
        };
        let mut best = (f64::MIN, f64::NAN);
        for (l, x) in load.iter().zip(v) {
            if *l > best.0 {
                best = (*l, x);
            }
        }
        best.1
    }

    /// Uniaxial: 2D modulus and Poisson's ratio from the curve's linear part, peak stress (MPa).
    fn fit_elastic(&self) -> (f64, f64, f64) {
        let (Some(sig), Some(ax), Some(lat)) = (
            self.curve.column(col::STRESS),
            self.curve.column(col::AXIAL),
            self.curve.column(col::LATERAL),
        ) else {
            return (f64::NAN, f64::NAN, f64::NAN);
        };
        // The stress column is positive along the load (compressive in compression); E relates it
        // to the strain of the same sign.
        let along = match &self.spec.scenario {
            ScenarioSpec::Uniaxial(u) if u.mode == crate::spec::UniaxialMode::Compression => -1.0,
            _ => 1.0,
        };
        let sig: Vec<f64> = sig.iter().map(|s| along * s).collect();
        let peak = sig.iter().cloned().fold(f64::MIN, |a, b| a.max(b.abs()));
        // The elastic part: before the first damage (and the peak), from 20 % of the largest
        // strain reached before it (past the start-up), below half the peak. Scaled by the run's
        // largest strain instead (on the softening branch), the window took softened points and
        // gave C20's E 1.5 % low.
        let broken = self.curve.column(col::BROKEN).unwrap_or_default();
        let dissipated = self.curve.column(col::DAMAGE_E).unwrap_or_default();
        let n = sig.len();
        let i_peak = (0..n)
            .max_by(|&a, &b| sig[a].abs().total_cmp(&sig[b].abs()))
            .unwrap_or(0);
        let onset = (0..n)
            .find(|&i| {
                broken.get(i).is_some_and(|b| *b > 0.0)
                    || dissipated.get(i).is_some_and(|d| *d > 0.0)
            })
            .unwrap_or(n);
        let end = onset.min(i_peak + 1);
        let ax_scale = ax[..end].iter().fold(0.0, |a: f64, b| a.max(b.abs()));
        let (mut sxy, mut sxx, mut sly) = (0.0, 0.0, 0.0);
        for i in 0..end {
            if ax[i].abs() < 0.2 * ax_scale || sig[i].abs() > 0.5 * peak {
                continue;
            }
            let e = ax[i] * 1.0;
            sxx += e * e;
            sxy += e * sig[i] * 1e6;
            sly += e * lat[i];
        }
        if sxx == 0.0 {
            return (f64::NAN, f64::NAN, peak);
        }
        (sxy / sxx, -sly / sxx, peak)
    }
}

fn columns_for(s: &ScenarioSpec) -> Vec<&'static str> {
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

/// Critical time step 2/ω_max with ω_max² ≈ 6 (k_n + k_s) / m, the largest over bond classes and
/// particle masses (a triangular lattice's highest mode has ω² = 6 k_n / m for the normal springs).
pub fn critical_time_step(b: &Built) -> f64 {
    let m = &b.model;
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
