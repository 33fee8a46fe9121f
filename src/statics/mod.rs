//! Quasi-static loading (`"loading": {"control": "static"}`): every load increment is solved to
//! equilibrium instead of being stepped through in time.
//!
//! The explicit step needs Δt below a bond's vibration period, so the paper's beam takes millions
//! of steps, and at fine lattices its local damping drags the boundary (docs/performance.md).
//! Here there is no time, mass or damping: the state is the equilibrium of the same energy
//!
//!   Φ = Σ_b ½ (1 − D_b) (k_n u_n² + k_s |u_s|²),
//!
//! with u_n the bond's stretch (second-order kinematics as in the step) and u_s = l (ε̄ n − (nᵀ ε̄
//! n) n) from the cluster strains of its two ends (the variational shear spring of the step,
//! `solver.shear_force = "variational"`; the paper's pair force has no energy). At fixed damage and
//! cluster weights the shear part is linear in the displacements: u_s = Σ_q G_bq u_q over the
//! particles q of both ends' clusters, which is what the stiffness is assembled from.
//!
//! One increment: the load parameter s (the time the scenario's boundary velocities would take
//! to move the boundary that far, so curves read as an explicit run's at the same velocity) is
//! advanced and the boundary moved with it, the free particles predicted from the last
//! increment; then, until damage and forces settle, (1) the bonds' damage is grown from their
//! deformation (never below the last converged increment's: the law's irreversibility), (2) the
//! free displacements are corrected by the secant stiffness K(D) (a Cholesky factor, refreshed
//! when the damage has moved it too far for a few preconditioned CG iterations to absorb; in
//! the damage zone below, by the factor made when the zone was drawn), the corrections mixed
//! over the last two (Anderson acceleration). The first increments are elastic
//! (planned from the load at which the elastic response first takes a bond to its peak), later
//! ones stride longer while few iterations are needed; an increment that does not settle is
//! retried at half the size.
//!
//! A beam cracks in a narrow band: once the first increment is planned, only a slab across the
//! long axis around the bonds that will crack first is iterated (src/statics/zone.rs, "the
//! damage zone"), the elastic rest eliminated exactly through factors of the undamaged
//! stiffness, and the slab widened whenever a bond outside it would change. On a specimen that
//! would damage most of its bonds (a uniform block, a very heterogeneous beam) every dof is
//! iterated with one factor.
//!
//! Tolerances (`FORCE_TOL`, `DAMAGE_TOL`) were chosen on the C20 beam against the explicit run
//! at 1 mm/s (docs/performance.md, "Static loading"): ten times tighter cost 4× the iterations
//! and moved the peak by 0.05%; three times looser moved the CMOD at the (flat) peak by 10%.
//!
//! The files: this one the solver's state and its increment (plan, predict, iterate, accept or
//! cut back); `bonds` the bonds' deformation, gradient and secant stiffness; `solve` the factor,
//! CG and the Anderson-mixed iterations over every dof; `zone` the damage zone; `skyline` the
//! profile Cholesky factor.

mod assembled;
mod bonds;
mod elastic_start;
pub mod skyline;
mod solve;
mod zone;

use crate::cluster::{Fade, Weights};
use crate::kernel::{bond_energy, kernel_classes, BondEvent, KClass};
use crate::model::{Dof, Model, State, NO_BC};
pub use elastic_start::ElasticStart;
use skyline::{lane_dot, Skyline};
use solve::Anderson;
use zone::Zone;

const NONE: u32 = u32::MAX;

/// A grounding spring on every free degree of freedom, as a fraction of k_n: a piece that the
/// cracks cut off entirely would otherwise make the stiffness singular. Its force is ~1e-9 of a
/// bond's for the same displacement.
const GROUND: f64 = 1e-9;
/// Damage change (per bond, per iteration) below which the damage counts as settled.
const DAMAGE_TOL: f64 = 1e-2;
/// Largest free-particle force left, as a fraction of the largest boundary force.
const FORCE_TOL: f64 = 1e-3;
/// Iterations before an increment is retried at half the size.
const MAX_ITERATIONS: usize = 60;
/// Halvings of an increment before it is accepted as it is (and counted as unconverged).
const MAX_CUTS: u32 = 6;
/// Iterations a running crack gets to arrest at a fixed boundary.
const SNAP_ITERATIONS: usize = 2000;
/// CG iterations on the stale factor beyond which the next solve refactors.
const REFACTOR_AFTER: usize = 6;
/// Largest increment, in multiples of the one planned at the first crack.
const MAX_STRIDE: f64 = 8.0;
/// Largest damage change of a bond in one increment before the next one is halved.
const MAX_DAMAGE_JUMP: f64 = 0.2;
/// The stride grows after an increment that settled in at most this many iterations. The same
/// for the damage zone, whose steps take more iterations: on the D = 2 mm beam 8 gave it the
/// whole-specimen solver's resolution (368 increments against 364), 15 took 248 increments and
/// 20% less time but moved the Weibull (m = 2.5) D = 10 mm beam's curve by 0.5% before its
/// peak (tests/statics_zone.rs).
const GROW_ITERATIONS: u64 = 8;
/// Steps the damage iteration mixes.
const ANDERSON_DEPTH: usize = 2;
/// Relative residual at which CG stops: the outer iteration re-evaluates the forces anyway, so a
/// correction need not be exact (an inexact Newton step).
const CG_TOL: f64 = 1e-4;

#[derive(Clone, Copy, Debug)]
struct SBond {
    i: u32,
    j: u32,
    k: u8,
    class: u32,
    zeta: f64,
    /// The bond's index in the model's arrays (`dir · sites + owner site`).
    index: u32,
}

/// Counters of the solver's work, for the summary and the benchmark.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StaticStats {
    pub increments: u64,
    pub iterations: u64,
    pub factorizations: u64,
    pub cg_iterations: u64,
    /// Increments retried at half the size.
    pub cut_backs: u64,
    /// Increments at which a crack ran at a fixed boundary displacement (no smaller increment
    /// settled), iterated until it arrested.
    pub snap_throughs: u64,
    /// Increments accepted without settling even then.
    pub unconverged: u64,
    /// Entries of the stiffness profile (its factor takes 8 bytes each).
    pub profile_entries: u64,
    /// Free dofs in the damage zone at the end (0: every dof was iterated).
    #[serde(default)]
    pub zone_dofs: u64,
    /// Times the zone was widened over a bond that changed outside it.
    #[serde(default)]
    pub zone_widenings: u64,
    /// Evaluations of every bond once the zone had settled, and solves of everything they
    /// needed (for the outside's residual).
    #[serde(default)]
    pub full_checks: u64,
    #[serde(default)]
    pub outside_solves: u64,
}

pub struct StaticSolver {
    /// Site of each particle (particles in the model's order).
    site: Vec<usize>,
    nb: Vec<[u32; 6]>,
    bond_of: Vec<[u32; 6]>,
    bonds: Vec<SBond>,
    classes: Vec<KClass>,
    len: f64,
    fade: Fade,
    shear_damage: bool,
    ground: f64,
    /// Free-dof index of each dof (2p + axis), NONE where prescribed.
    free_of: Vec<u32>,
    free_dofs: Vec<u32>,
    /// Prescribed displacement per unit load parameter, per dof (0 where fixed or free).
    v_presc: Vec<f64>,
    /// Boundary slot of each particle (NONE if it has none).
    slot_of: Vec<u32>,
    weights: Vec<Weights>,
    /// The particles of a bond's two clusters (fixed at the start: membership only shrinks).
    g_start: Vec<u32>,
    g_part: Vec<u32>,
    /// Row-major 2 × 2 block G_bq per entry of `g_part`.
    g_blk: Vec<[f64; 4]>,
    sky: Skyline,
    /// Damage version the factor was made at (None: none yet, or too stale: refactor next).
    factored_at: Option<u64>,
    version: u64,
    // The state.
    pub u: Vec<f64>,
    pub s: f64,
    /// Damage of the last converged increment, per bond.
    committed: Vec<f32>,
    /// Each bond's k_n u_n² + k_s |u_s|² at the last converged increment.
    e_committed: Vec<f64>,
    trial: Vec<f32>,
    un: Vec<f64>,
    us2: Vec<f64>,
    /// ∂Φ/∂u per dof at the last evaluation.
    grad: Vec<f64>,
    /// Load parameter at the last converged increment, and the planned increment.
    tau: f64,
    dtau_base: f64,
    dtau: f64,
    /// Iterations the last converged increment took.
    last_iterations: u64,
    /// The last increment's change of the load parameter and of the free displacements.
    last_step: Option<(f64, Vec<f64>)>,
    /// Elastic increments still to take before the first crack.
    elastic_left: u32,
    pub stats: StaticStats,
    /// Boundary force change work, for the energy balance: Σ ½(f₀ + f₁)·Δu over prescribed dofs.
    pub external_work: f64,
    pub damage_energy: f64,
    /// `DLSM_STATIC_TRACE` set: every iteration's damage change and residuals on stderr.
    trace: bool,
    /// Each particle's coordinate along the long axis, along which the dofs are numbered.
    xpos: Vec<f64>,
    /// The damage zone (src/statics/zone.rs): None where every dof is iterated.
    zone: Option<Box<Zone>>,
    /// The bonds of the zone, kept apart from it so that loops over them can borrow the solver.
    zone_bonds: Vec<u32>,
    /// The undamaged stiffness factored in the reversed order (the zone's far side).
    rev: Option<Skyline>,
    /// The largest boundary force at the last evaluation of every bond.
    r_presc_last: f64,
    /// Profile entries allowed in all (the damage zone's reversed factor takes as many again).
    max_profile_entries: usize,
    /// A second thread for the two sides of the damage zone (none: one after the other).
    side_worker: SideWorker,
}

/// Smallest profile for which the zone's two sides are worth a second thread: on the D = 10 mm
/// beam (84 k entries) the hand-over per iteration took more than it saved (0.27 s on one thread,
/// 0.32 s on two); on the D = 5 mm beam (626 k) two took 0.61 s against 0.75 s.
#[cfg(feature = "parallel")]
const SIDE_THREAD_ENTRIES: u64 = 250_000;

#[cfg(feature = "parallel")]
type SideWorker = Option<crate::workers::Workers>;
#[cfg(not(feature = "parallel"))]
type SideWorker = Option<()>;

/// Runs `left` and `right`, which share nothing they write, on the calling thread and the side
/// worker where there is one, else one after the other: the same arithmetic either way, so the
/// results do not depend on the thread count.
fn both<A: Send, B: Send>(
    worker: &SideWorker,
    left: impl FnOnce() -> A + Send,
    right: impl FnOnce() -> B + Send,
) -> (A, B) {
    #[cfg(feature = "parallel")]
    if let Some(w) = worker {
        use std::sync::{Mutex, MutexGuard};
        // Each lock is taken once, by one thread: it only makes the hand-over safe to write.
        fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
            m.lock().unwrap_or_else(|e| e.into_inner())
        }
        let (left, right) = (Mutex::new(Some(left)), Mutex::new(Some(right)));
        let (a, b) = (Mutex::new(None), Mutex::new(None));
        w.run(|t| {
            if t == 0 {
                let f = lock(&left).take();
                *lock(&a) = f.map(|f| f());
            } else {
                let f = lock(&right).take();
                *lock(&b) = f.map(|f| f());
            }
        });
        let (a, b) = (lock(&a).take(), lock(&b).take());
        return (a.expect("left ran"), b.expect("right ran"));
    }
    let _ = worker;
    (left(), right())
}

#[inline]
fn e_block(w: [f64; 2]) -> [[f64; 2]; 3] {
    // ε (xx, yy, xy) from Δu of a member with weight w: xx = w0 Δx, yy = w1 Δy, xy = ½(w1 Δx + w0 Δy).
    [[w[0], 0.0], [0.0, w[1]], [0.5 * w[1], 0.5 * w[0]]]
}

impl StaticSolver {
    /// The solver for a model at rest. Fails with a message when the profile of the stiffness
    /// would take more than `max_profile_entries` (8 bytes each).
    pub fn new(m: &Model, max_profile_entries: usize) -> Result<StaticSolver, String> {
        if m.bc_rules
            .iter()
            .any(|b| matches!(b.x, Dof::Force(_)) || matches!(b.y, Dof::Force(_)))
        {
            return Err("the static solver takes displacements and supports, not forces that follow the displacement (the exterior rock): use \"adaptive\"".to_string());
        }
        Self::build(m, max_profile_entries, true)
    }

    /// The solver's set-up; `Force` dofs are free (for the elastic start, `elastic_start.rs`,
    /// which adds their forces itself and needs no factor: `factor` false makes none).
    fn build(m: &Model, max_profile_entries: usize, factor: bool) -> Result<StaticSolver, String> {
        let r = m.particle_graph();
        let n = r.pos.len();
        let nb: Vec<[u32; 6]> =
            r.nb.iter()
                .map(|a| a.map(|o| o.map(|j| j as u32).unwrap_or(NONE)))
                .collect();
        let bond_of: Vec<[u32; 6]> = r
            .bond_of
            .iter()
            .map(|a| a.map(|o| o.map(|j| j as u32).unwrap_or(NONE)))
            .collect();
        let ns = m.lattice.sites();
        let bonds: Vec<SBond> = r
            .bonds
            .iter()
            .enumerate()
            .map(|(b, &(i, j, k))| SBond {
                i: i as u32,
                j: j as u32,
                k: k as u8,
                class: r.bond_class[b] as u32,
                zeta: r.zeta[b],
                index: (k * ns + r.site[i]) as u32,
            })
            .collect();
        // Degrees of freedom: the specimen's long axis first, so that each row's profile spans a
        // few particle columns.
        let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
        for p in &r.pos {
            for a in 0..2 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
        let long = if hi[0] - lo[0] >= hi[1] - lo[1] { 0 } else { 1 };
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| {
            let (pa, pb) = (r.pos[a], r.pos[b]);
            pa[long]
                .total_cmp(&pb[long])
                .then(pa[1 - long].total_cmp(&pb[1 - long]))
        });
        let mut free_of = vec![NONE; 2 * n];
        let mut free_dofs = Vec::new();
        let mut v_presc = vec![0.0; 2 * n];
        for &p in &order {
            let rule = r.rule[p];
            for (a, dof) in [rule.x, rule.y].into_iter().enumerate() {
                match dof {
                    Dof::Free | Dof::Force(_) => {
                        free_of[2 * p + a] = free_dofs.len() as u32;
                        free_dofs.push((2 * p + a) as u32);
                    }
                    Dof::Fixed => {}
                    Dof::Velocity(v) => v_presc[2 * p + a] = v,
                }
            }
        }
        let mut slot_of = vec![NONE; n];
        for (p, &s) in r.site.iter().enumerate() {
            if m.bc_slot[s] != NO_BC {
                slot_of[p] = m.bc_slot[s];
            }
        }
        // Each bond's particle set: its ends and their bonded neighbours.
        let mut g_start = vec![0u32];
        let mut g_part: Vec<u32> = Vec::new();
        for bd in &bonds {
            let mut set: Vec<u32> = vec![bd.i, bd.j];
            for e in [bd.i, bd.j] {
                for k in 0..6 {
                    if bond_of[e as usize][k] != NONE {
                        let q = nb[e as usize][k];
                        if !set.contains(&q) {
                            set.push(q);
                        }
                    }
                }
            }
            g_part.extend_from_slice(&set);
            g_start.push(g_part.len() as u32);
        }
        // Profile: the lowest free index any particle sharing a bond's set reaches.
        let low_of = |p: u32| -> usize {
            let (a, b) = (free_of[2 * p as usize], free_of[2 * p as usize + 1]);
            a.min(b) as usize
        };
        let mut reach = vec![usize::MAX; n];
        for b in 0..bonds.len() {
            let set = &g_part[g_start[b] as usize..g_start[b + 1] as usize];
            let lowest = set.iter().map(|&q| low_of(q)).min().unwrap_or(usize::MAX);
            for &q in set {
                reach[q as usize] = reach[q as usize].min(lowest);
            }
        }
        let first: Vec<usize> = free_dofs
            .iter()
            .enumerate()
            .map(|(fi, &g)| reach[g as usize / 2].min(fi))
            .collect();
        let entries = Skyline::entries_of(&first);
        if factor && entries > max_profile_entries {
            return Err(format!(
                "loading.control \"static\": the stiffness profile of this lattice has {entries} entries ({} MB), over the limit of {max_profile_entries}; use a coarser lattice (larger particle_size_mm) or \"adaptive\"",
                entries * 8 / 1_000_000
            ));
        }
        let nbonds = bonds.len();
        let xpos: Vec<f64> = r.pos.iter().map(|p| p[long]).collect();
        let kn_max = kernel_classes(m).iter().map(|c| c.kn).fold(0.0, f64::max);
        let mut s = StaticSolver {
            site: r.site,
            nb,
            bond_of,
            bonds,
            // Without crack closure: a crack whose faces touch and part from one iteration to the
            // next makes the secant iteration cycle (the brittle D = 10 mm beam to CMOD 0.1 mm
            // took over 120 s with closure where it takes 0.08 s without), so an equilibrium
            // increment treats damaged bonds in compression as the paper's law does. Contact
            // under static loading needs an active-set iteration of its own.
            classes: kernel_classes(m)
                .into_iter()
                .map(|c| KClass {
                    closure: false,
                    ..c
                })
                .collect(),
            len: m.lattice.d,
            fade: m.fade,
            shear_damage: m.classes.iter().any(|c| !c.shear.is_elastic()),
            ground: GROUND * kn_max,
            free_of,
            free_dofs,
            v_presc,
            slot_of,
            weights: vec![[[0.0; 2]; 6]; n],
            g_blk: vec![[0.0; 4]; g_part.len()],
            g_start,
            g_part,
            sky: Skyline::new(if factor { first } else { Vec::new() }),
            factored_at: None,
            version: 0,
            u: vec![0.0; 2 * n],
            s: 0.0,
            committed: vec![0.0; nbonds],
            e_committed: vec![0.0; nbonds],
            trial: vec![0.0; nbonds],
            un: vec![0.0; nbonds],
            us2: vec![0.0; nbonds],
            grad: vec![0.0; 2 * n],
            tau: 0.0,
            dtau_base: 0.0,
            dtau: 0.0,
            last_iterations: 0,
            last_step: None,
            elastic_left: 0,
            stats: StaticStats {
                profile_entries: entries as u64,
                ..StaticStats::default()
            },
            external_work: 0.0,
            damage_energy: 0.0,
            trace: cfg!(not(target_arch = "wasm32"))
                && std::env::var_os("DLSM_STATIC_TRACE").is_some(),
            xpos,
            zone: None,
            zone_bonds: Vec::new(),
            rev: None,
            r_presc_last: 0.0,
            max_profile_entries,
            side_worker: None,
        };
        for p in 0..n {
            s.refit(p);
        }
        for b in 0..nbonds {
            s.shear_map(b);
        }
        Ok(s)
    }

    /// Lets the solver use up to `threads` threads (0: every core; it uses two at most, for the
    /// two sides of the damage zone). The results do not depend on it.
    pub fn with_threads(self, threads: usize) -> StaticSolver {
        #[cfg(feature = "parallel")]
        {
            let threads = crate::workers::resolve_threads(threads);
            let mut s = self;
            // Without a thread (none could be started) both sides run on the calling thread.
            s.side_worker = if threads > 1 && s.stats.profile_entries >= SIDE_THREAD_ENTRIES {
                crate::workers::Workers::new(1).ok()
            } else {
                None
            };
            s
        }
        #[cfg(not(feature = "parallel"))]
        {
            let _ = threads;
            self
        }
    }

    /// The first increment's size: the control value at which the elastic response first takes
    /// a bond to its peak.
    fn plan(&mut self) -> Result<(), String> {
        let a = self.load_response()?;
        let saved = self.u.clone();
        for (fi, &d) in self.free_dofs.iter().enumerate() {
            self.u[d as usize] = a[fi];
        }
        for (d, &v) in self.v_presc.iter().enumerate() {
            if v != 0.0 {
                self.u[d] = v;
            }
        }
        self.deform();
        // Stretch decides where damage begins; a specimen that is only compressed (a uniaxial
        // compression test) is planned on the same scale of |u_n|.
        let mut s_first = f64::INFINITY;
        let mut s_scale = f64::INFINITY;
        for (b, bd) in self.bonds.iter().enumerate() {
            let c = &self.classes[bd.class as usize];
            let limit = c.d1 * bd.zeta * c.uu;
            if self.un[b] > 0.0 {
                s_first = s_first.min(limit / self.un[b]);
            }
            if self.un[b] != 0.0 {
                s_scale = s_scale.min(limit / self.un[b].abs());
            }
            if self.shear_damage && self.us2[b] > 0.0 {
                s_first = s_first.min(c.sd1 * bd.zeta * c.suu / self.us2[b].sqrt());
            }
        }
        // Where the first cracks will be, while the unit response is at hand.
        let zone_range = if s_first.is_finite() {
            self.first_zone(s_first)
        } else {
            None
        };
        if !s_first.is_finite() {
            s_first = s_scale;
        }
        if !s_first.is_finite() {
            // An elastic material has no peak: plan on a bond strain of 1e-4, concrete's
            // cracking strain.
            let largest = self.un.iter().fold(0.0f64, |m, u| m.max(u.abs()));
            s_first = 1e-4 * self.len / largest;
        }
        self.u = saved;
        self.deform();
        if !s_first.is_finite() {
            return Err("the static solver found nothing that the load stretches".into());
        }
        if let Some((lo, hi)) = zone_range {
            if std::env::var_os("DLSM_STATIC_NO_ZONE").is_none() || cfg!(target_arch = "wasm32") {
                self.make_zone(lo, hi)?;
            }
        }
        let tau_first = s_first;
        self.dtau_base = tau_first / 40.0;
        self.elastic_left = 10;
        self.dtau = tau_first * 0.95 / 10.0;
        Ok(())
    }

    /// One converged (or, after every halving, accepted) increment; writes the state, the
    /// boundary forces and the events into the model's arrays.
    pub fn increment(
        &mut self,
        state: &mut State,
        bc_force: &mut [[f64; 2]],
        events: &mut Vec<BondEvent>,
    ) -> Result<(), String> {
        if self.dtau_base == 0.0 {
            self.plan()?;
        }
        let (u0, s0, trial0, ver0) = (self.u.clone(), self.s, self.trial.clone(), self.version);
        let g0 = self.grad.clone();
        let (w0, e0) = (self.external_work, self.strain_energy());
        let mut cuts = 0;
        let mut snap = false;
        let floor = self.dtau_base / 64.0;
        loop {
            let tau = if snap { self.s } else { self.tau + self.dtau };
            let cap = if snap {
                SNAP_ITERATIONS
            } else {
                MAX_ITERATIONS
            };
            if self.equilibrate(tau, cap, snap)? {
                self.tau = tau;
                break;
            }
            if snap {
                // Even a running crack did not settle: go on from where it got to.
                self.stats.unconverged += 1;
                self.tau = tau;
                break;
            }
            if cuts >= MAX_CUTS || self.dtau <= floor {
                // Smaller increments do not help: at this boundary displacement the crack runs
                // (a snap-through, which the explicit run crosses dynamically) and the damage
                // iteration chatters between states. Let it run at the boundary reached, the
                // damage only growing (as in the dynamic run, from the states it passes), until
                // it arrests.
                snap = true;
                self.stats.snap_throughs += 1;
                continue;
            }
            cuts += 1;
            self.stats.cut_backs += 1;
            self.u.clone_from(&u0);
            self.zone_reset();
            self.s = s0;
            if self.trial != trial0 {
                self.trial.clone_from(&trial0);
                self.version = ver0.max(self.version) + 1;
                for p in 0..self.weights.len() {
                    self.refit(p);
                }
                for b in 0..self.bonds.len() {
                    self.shear_map(b);
                }
            }
            self.dtau = (self.dtau * 0.5).max(floor);
        }
        self.stats.increments += 1;
        if self.trace {
            // The force along the prescribed velocities (the applied load, per unit velocity).
            let vmax = self.v_presc.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let applied: f64 = (self.grad.iter().zip(&self.v_presc))
                .map(|(g, v)| g * v / vmax)
                .sum();
            eprintln!(
                "inc {} s {:.6e} applied {:.6e} dtau {:.3e} cuts {} stats {:?}",
                self.stats.increments, self.s, applied, self.dtau, cuts, self.stats
            );
        }
        // Plan the next one.
        if self.elastic_left > 0 {
            self.elastic_left -= 1;
            if self.elastic_left == 0 {
                self.dtau = self.dtau_base;
            }
        } else if cuts == 0 {
            // A bond whose damage jumped within one increment is integrated coarsely (the
            // dissipation ½ e dD by the trapezoid): resolve it more finely. Few iterations:
            // nothing is cracking, take longer strides; many: a crack is growing.
            let jump = self
                .trial
                .iter()
                .zip(&self.committed)
                .map(|(t, c)| t - c)
                .fold(0.0f32, f32::max);
            if jump as f64 > MAX_DAMAGE_JUMP {
                self.dtau = (self.dtau * 0.5).max(self.dtau_base / 64.0);
            } else if self.last_iterations <= GROW_ITERATIONS {
                self.dtau = (self.dtau * 1.5).min(MAX_STRIDE * self.dtau_base);
            } else if self.last_iterations > 30 {
                self.dtau = (self.dtau * 0.7).max(self.dtau_base / 64.0);
            }
        }
        let du: Vec<f64> = self
            .free_dofs
            .iter()
            .map(|&d| self.u[d as usize] - u0[d as usize])
            .collect();
        self.last_step = Some((self.s - s0, du));
        // Work of the boundary (trapezoid) and the damage dissipation, as the step books them.
        for d in 0..self.u.len() {
            if self.free_of[d] == NONE {
                self.external_work += 0.5 * (g0[d] + self.grad[d]) * (self.u[d] - u0[d]);
            }
        }
        for (b, bd) in self.bonds.iter().enumerate() {
            let (d_old, d_new) = (self.committed[b], self.trial[b]);
            if d_new > d_old {
                let c = &self.classes[bd.class as usize];
                let mut e = bond_energy(c, 1.0 - d_new as f64, self.un[b], self.us2[b]).1;
                // A bond that broke within the increment broke at its ultimate stretch, not at
                // the stretch it reached after it (which carries no force): its energy there.
                let ultimate = bd.zeta * c.uu;
                if d_new >= 1.0 && self.un[b] > ultimate {
                    e *= (ultimate / self.un[b]).powi(2);
                }
                // ½ e dD integrated by the trapezoid over the increment, as the work is.
                let e_mid = 0.5 * (self.e_committed[b] + e);
                if !snap {
                    self.damage_energy += 0.5 * (d_new as f64 - d_old as f64) * e_mid;
                }
                events.push(BondEvent {
                    bond: bd.index,
                    broke: d_new >= 1.0 && d_old < 1.0,
                    cluster_changed: self.fade.weight(d_new) != self.fade.weight(d_old),
                });
                state.damage[bd.index as usize] = d_new;
            }
        }
        self.committed.clone_from(&self.trial);
        for (b, bd) in self.bonds.iter().enumerate() {
            let c = &self.classes[bd.class as usize];
            let keep = 1.0 - self.committed[b] as f64;
            self.e_committed[b] = bond_energy(c, keep, self.un[b], self.us2[b]).1;
        }
        if snap {
            // Along a snap-through there is no equilibrium path to integrate ½ e dD on (the
            // iterates are not states the specimen passes; booking at them gave 98% too much on
            // the D = 2 mm beam): the energy the snap releases is booked as its dissipation, as
            // the explicit run's damage and damping together would take it.
            self.damage_energy += (self.external_work - w0) - (self.strain_energy() - e0);
        }
        for (p, &s) in self.site.iter().enumerate() {
            state.ux[s] = self.u[2 * p];
            state.uy[s] = self.u[2 * p + 1];
            state.vx[s] = 0.0;
            state.vy[s] = 0.0;
            if self.slot_of[p] != NONE {
                // The bonds' force on the particle, which the boundary balances.
                bc_force[self.slot_of[p] as usize] = [-self.grad[2 * p], -self.grad[2 * p + 1]];
            }
        }
        Ok(())
    }

    /// Elastic energy at the last evaluation.
    pub fn strain_energy(&self) -> f64 {
        let mut e = 0.0;
        for (b, bd) in self.bonds.iter().enumerate() {
            let keep = 1.0 - self.committed[b] as f64;
            let c = &self.classes[bd.class as usize];
            e += bond_energy(c, keep, self.un[b], self.us2[b]).0;
        }
        e
    }

    /// ∂Φ/∂u at displacements `u` (per particle, the model's particle order) and zero damage:
    /// for tests against the explicit step's forces.
    pub fn gradient_at(&mut self, u: &[[f64; 2]]) -> Vec<[f64; 2]> {
        for (p, v) in u.iter().enumerate() {
            self.u[2 * p] = v[0];
            self.u[2 * p + 1] = v[1];
        }
        self.gradient();
        (0..u.len())
            .map(|p| [self.grad[2 * p], self.grad[2 * p + 1]])
            .collect()
    }

    /// Sets the damage of every bond (the reference step's bond order) and refits the clusters:
    /// for tests against the explicit step's forces.
    pub fn set_damage(&mut self, d: &[f32]) {
        self.trial.copy_from_slice(d);
        self.committed.copy_from_slice(d);
        self.version += 1;
        for p in 0..self.weights.len() {
            self.refit(p);
        }
        for b in 0..self.bonds.len() {
            self.shear_map(b);
        }
    }

    /// The grounding spring as a fraction of the stiffest bond's k_n (default 1e-9; 0 leaves a
    /// detached piece singular): tests compare forces without it.
    pub fn set_grounding(&mut self, fraction_of_kn: f64) {
        let kn_max = self.classes.iter().map(|c| c.kn).fold(0.0, f64::max);
        self.ground = fraction_of_kn * kn_max;
        self.factored_at = None;
    }

    /// Whether a particle's degree of freedom is free (not prescribed).
    pub fn is_free(&self, p: usize, axis: usize) -> bool {
        self.free_of[2 * p + axis] != NONE
    }
}
