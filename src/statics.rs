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

pub mod skyline;
mod zone;

use crate::cluster::{cluster_weights, Fade, Weights};
use crate::kernel::{
    bond_energy, closed_keeps, grown_damage, kernel_classes, normal_part, BondEvent, KClass,
};
use crate::lattice::DIRS;
use crate::model::{Dof, Model, State, NO_BC};
use skyline::{lane_dot, Skyline};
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
        let r = crate::reference::ReferenceSim::from_model(m);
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
                    Dof::Free => {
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
        if entries > max_profile_entries {
            return Err(format!(
                "loading.control \"static\": the stiffness profile of this lattice has {entries} entries ({} MB), over the limit of {max_profile_entries}; use a coarser lattice (larger particle_size_mm) or \"adaptive\"",
                entries * 8 / 1_000_000
            ));
        }
        let nbonds = bonds.len();
        let xpos: Vec<f64> = r.pos.iter().map(|p| p[long]).collect();
        let kn_max = r.class.iter().map(|c| c.kn).fold(0.0, f64::max);
        let mut s = StaticSolver {
            site: r.site.clone(),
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
            len: r.d,
            fade: m.fade,
            shear_damage: r.shear_damage,
            ground: GROUND * kn_max,
            free_of,
            free_dofs,
            v_presc,
            slot_of,
            weights: vec![[[0.0; 2]; 6]; n],
            g_blk: vec![[0.0; 4]; g_part.len()],
            g_start,
            g_part,
            sky: Skyline::new(first),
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

    fn refit(&mut self, p: usize) {
        let c: [f64; 6] = std::array::from_fn(|k| {
            let b = self.bond_of[p][k];
            if b == NONE {
                0.0
            } else {
                self.fade.weight(self.trial[b as usize])
            }
        });
        self.weights[p] = cluster_weights(&c, self.len);
    }

    /// G_bq of bond b from its ends' current weights.
    #[allow(clippy::needless_range_loop)] // k indexes three parallel per-direction arrays
    fn shear_map(&mut self, b: usize) {
        let bd = self.bonds[b];
        let n = DIRS[bd.k as usize];
        let l = self.len;
        // R = l (I − n nᵀ) M(n), M(n) ε = ε n with ε = (xx, yy, xy).
        let pm = [
            [1.0 - n[0] * n[0], -n[0] * n[1]],
            [-n[1] * n[0], 1.0 - n[1] * n[1]],
        ];
        let mm = [[n[0], 0.0, n[1]], [0.0, n[1], n[0]]];
        let mut rr = [[0.0; 3]; 2];
        for (r, row) in rr.iter_mut().enumerate() {
            for (c, v) in row.iter_mut().enumerate() {
                *v = 0.5 * l * (pm[r][0] * mm[0][c] + pm[r][1] * mm[1][c]);
            }
        }
        let (s0, s1) = (self.g_start[b] as usize, self.g_start[b + 1] as usize);
        for e in s0..s1 {
            let q = self.g_part[e];
            // E_iq + E_jq (3 × 2): ε̄ = ½(ε_i + ε_j), the ½ is in R.
            let mut eq = [[0.0f64; 2]; 3];
            for end in [bd.i, bd.j] {
                let w = &self.weights[end as usize];
                for k in 0..6 {
                    let member = self.nb[end as usize][k];
                    if member == NONE || self.bond_of[end as usize][k] == NONE {
                        continue;
                    }
                    let blk = e_block(w[k]);
                    let sign = if member == q {
                        1.0
                    } else if end == q {
                        -1.0
                    } else {
                        continue;
                    };
                    for r in 0..3 {
                        for c in 0..2 {
                            eq[r][c] += sign * blk[r][c];
                        }
                    }
                }
            }
            let mut g = [0.0; 4];
            for r in 0..2 {
                for c in 0..2 {
                    g[2 * r + c] = rr[r][0] * eq[0][c] + rr[r][1] * eq[1][c] + rr[r][2] * eq[2][c];
                }
            }
            self.g_blk[e] = g;
        }
    }

    #[inline]
    fn us_of(&self, b: usize, x: &[f64]) -> [f64; 2] {
        let (s0, s1) = (self.g_start[b] as usize, self.g_start[b + 1] as usize);
        let mut us = [0.0; 2];
        for e in s0..s1 {
            let q = self.g_part[e] as usize;
            let g = &self.g_blk[e];
            us[0] += g[0] * x[2 * q] + g[1] * x[2 * q + 1];
            us[1] += g[2] * x[2 * q] + g[3] * x[2 * q + 1];
        }
        us
    }

    #[inline]
    fn scatter_shear(&self, b: usize, t: [f64; 2], y: &mut [f64]) {
        let (s0, s1) = (self.g_start[b] as usize, self.g_start[b + 1] as usize);
        for e in s0..s1 {
            let q = self.g_part[e] as usize;
            let g = &self.g_blk[e];
            y[2 * q] += g[0] * t[0] + g[2] * t[1];
            y[2 * q + 1] += g[1] * t[0] + g[3] * t[1];
        }
    }

    /// y = K(D) x over all dofs (the linear stiffness: first-order normal term, grounding on free
    /// dofs).
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        y.iter_mut().for_each(|v| *v = 0.0);
        for b in 0..self.bonds.len() {
            self.apply_bond(b, x, y);
        }
        for (d, &fi) in self.free_of.iter().enumerate() {
            if fi != NONE {
                y[d] += self.ground * x[d];
            }
        }
    }

    /// The fractions of k_n and k_s that bond b keeps at its last evaluated deformation: 1 − D,
    /// or crack closure's (`kernel::closed_keeps`) where it is damaged and in compression.
    #[inline]
    fn keeps(&self, b: usize, c: &KClass) -> (f64, f64) {
        let keep = 1.0 - self.trial[b] as f64;
        closed_keeps(c, keep, self.un[b], self.us2[b]).unwrap_or((keep, keep))
    }

    /// y += K_b(D) x for bond b (first-order normal term).
    #[inline]
    fn apply_bond(&self, b: usize, x: &[f64], y: &mut [f64]) {
        let bd = &self.bonds[b];
        let c = &self.classes[bd.class as usize];
        let (kn_keep, ks_keep) = self.keeps(b, c);
        if kn_keep == 0.0 && ks_keep == 0.0 {
            return;
        }
        let n = DIRS[bd.k as usize];
        let (i, j) = (bd.i as usize, bd.j as usize);
        let dn = n[0] * (x[2 * j] - x[2 * i]) + n[1] * (x[2 * j + 1] - x[2 * i + 1]);
        let f = kn_keep * c.kn * dn;
        y[2 * j] += f * n[0];
        y[2 * j + 1] += f * n[1];
        y[2 * i] -= f * n[0];
        y[2 * i + 1] -= f * n[1];
        let us = self.us_of(b, x);
        let a = ks_keep * c.ks;
        self.scatter_shear(b, [a * us[0], a * us[1]], y);
    }

    /// Bond b's deformation (u_n, |u_s|²) at the current displacements.
    #[inline]
    fn deform_bond(&mut self, b: usize) {
        let bd = &self.bonds[b];
        let c = &self.classes[bd.class as usize];
        let (i, j) = (bd.i as usize, bd.j as usize);
        let du = [
            self.u[2 * j] - self.u[2 * i],
            self.u[2 * j + 1] - self.u[2 * i + 1],
        ];
        let (un, _) = normal_part(DIRS[bd.k as usize], du, c.rot);
        let us = self.us_of(b, &self.u);
        self.un[b] = un;
        self.us2[b] = us[0] * us[0] + us[1] * us[1];
    }

    /// Bond deformations (u_n, |u_s|²) at the current displacements.
    fn deform(&mut self) {
        for b in 0..self.bonds.len() {
            self.deform_bond(b);
        }
    }

    /// Bond b's part of ∂Φ/∂u into g (its deformation stored on the way); returns its energy.
    #[inline]
    fn gradient_bond(&mut self, b: usize, g: &mut [f64]) -> f64 {
        let bd = self.bonds[b];
        let keep = 1.0 - self.trial[b] as f64;
        let c = &self.classes[bd.class as usize];
        let (i, j) = (bd.i as usize, bd.j as usize);
        let du = [
            self.u[2 * j] - self.u[2 * i],
            self.u[2 * j + 1] - self.u[2 * i + 1],
        ];
        let (un, dir) = normal_part(DIRS[bd.k as usize], du, c.rot);
        let us = self.us_of(b, &self.u);
        let us2 = us[0] * us[0] + us[1] * us[1];
        self.un[b] = un;
        self.us2[b] = us2;
        let (kn_keep, ks_keep) = closed_keeps(c, keep, un, us2).unwrap_or((keep, keep));
        if kn_keep == 0.0 && ks_keep == 0.0 {
            return 0.0;
        }
        let f = kn_keep * c.kn * un;
        g[2 * j] += f * dir[0];
        g[2 * j + 1] += f * dir[1];
        g[2 * i] -= f * dir[0];
        g[2 * i + 1] -= f * dir[1];
        let a = ks_keep * c.ks;
        self.scatter_shear(b, [a * us[0], a * us[1]], g);
        bond_energy(c, keep, un, us2).0
    }

    /// ∂Φ/∂u at the current displacements and trial damage (exact second-order normal term);
    /// returns the elastic energy Φ.
    fn gradient(&mut self) -> f64 {
        let mut g = std::mem::take(&mut self.grad);
        g.iter_mut().for_each(|v| *v = 0.0);
        let mut energy = 0.0;
        for b in 0..self.bonds.len() {
            energy += self.gradient_bond(b, &mut g);
        }
        for (d, &fi) in self.free_of.iter().enumerate() {
            if fi != NONE {
                g[d] += self.ground * self.u[d];
            }
        }
        self.grad = g;
        energy
    }

    /// Bond b's secant stiffness K_b(D) by free-dof index: `add(row, column, value)` for every
    /// entry of its lower triangle (row ≥ column).
    fn bond_stiffness(
        &self,
        b: usize,
        dofs: &mut Vec<u32>,
        gcol: &mut Vec<[f64; 2]>,
        mut add: impl FnMut(usize, usize, f64),
    ) {
        let bd = &self.bonds[b];
        let c = &self.classes[bd.class as usize];
        let (kn_keep, ks_keep) = self.keeps(b, c);
        if kn_keep == 0.0 && ks_keep == 0.0 {
            return;
        }
        let (s0, s1) = (self.g_start[b] as usize, self.g_start[b + 1] as usize);
        dofs.clear();
        gcol.clear();
        // Column of G per dof: (G_q[0][a], G_q[1][a]).
        for e in s0..s1 {
            let q = self.g_part[e] as usize;
            let g = &self.g_blk[e];
            for a in 0..2 {
                dofs.push(self.free_of[2 * q + a]);
                gcol.push([g[a], g[2 + a]]);
            }
        }
        // The normal spring on the ends, which are the set's first two particles.
        let n = DIRS[bd.k as usize];
        let nvec = [-n[0], -n[1], n[0], n[1]];
        let kn = kn_keep * c.kn;
        let ks = ks_keep * c.ks;
        for x in 0..dofs.len() {
            let rx = dofs[x];
            if rx == NONE {
                continue;
            }
            for y in 0..dofs.len() {
                let ry = dofs[y];
                if ry == NONE || ry > rx {
                    continue;
                }
                let mut v = ks * (gcol[x][0] * gcol[y][0] + gcol[x][1] * gcol[y][1]);
                if x < 4 && y < 4 {
                    v += kn * nvec[x] * nvec[y];
                }
                add(rx as usize, ry as usize, v);
            }
        }
    }

    /// The message for a stiffness that is singular at free dof `row`.
    fn singular(&self, row: usize) -> String {
        let p = self.free_dofs[row] as usize / 2;
        format!(
            "the static solver found no equilibrium: the stiffness is singular at the particle of site {} (is part of the specimen held by nothing?)",
            self.site[p]
        )
    }

    /// The lower triangle of K_ff(D) into the profile, then its factor.
    fn refactor(&mut self) -> Result<(), String> {
        let mut sky = std::mem::replace(&mut self.sky, Skyline::new(Vec::new()));
        sky.clear();
        let mut dofs: Vec<u32> = Vec::with_capacity(28);
        let mut gcol: Vec<[f64; 2]> = Vec::with_capacity(28);
        for b in 0..self.bonds.len() {
            self.bond_stiffness(b, &mut dofs, &mut gcol, |r, c, v| sky.add(r, c, v));
        }
        for fi in 0..self.free_dofs.len() {
            sky.add(fi, fi, self.ground);
        }
        let res = sky.factor();
        self.sky = sky;
        self.stats.factorizations += 1;
        self.factored_at = Some(self.version);
        res.map_err(|row| self.singular(row))
    }

    fn k_ff(&self, x_f: &[f64], full: &mut [f64], out: &mut [f64]) {
        full.iter_mut().for_each(|v| *v = 0.0);
        for (fi, &d) in self.free_dofs.iter().enumerate() {
            full[d as usize] = x_f[fi];
        }
        let mut y = vec![0.0; full.len()];
        self.apply(full, &mut y);
        for (fi, &d) in self.free_dofs.iter().enumerate() {
            out[fi] = y[d as usize];
        }
    }

    /// K_ff(D) x = rhs: direct with a current factor, else CG preconditioned by the last one.
    fn solve(&mut self, rhs: &[f64]) -> Result<Vec<f64>, String> {
        if self.factored_at.is_none() {
            self.refactor()?;
        }
        let mut x = rhs.to_vec();
        self.sky.solve(&mut x);
        if self.factored_at == Some(self.version) {
            return Ok(x);
        }
        let mut full = vec![0.0; self.u.len()];
        let this = &*self;
        let cg = pcg(
            rhs,
            &mut x,
            CG_TOL,
            4 * REFACTOR_AFTER,
            |v, out| this.k_ff(v, &mut full, out),
            |z| this.sky.solve(z),
        );
        match cg {
            Ok(it) => {
                self.stats.cg_iterations += it as u64;
                if it > REFACTOR_AFTER {
                    // Next solve refactors.
                    self.factored_at = None;
                }
                Ok(x)
            }
            Err(it) => {
                // The factor is too stale to precondition: refresh it and solve directly.
                self.stats.cg_iterations += it as u64;
                self.refactor()?;
                let mut x = rhs.to_vec();
                self.sky.solve(&mut x);
                Ok(x)
            }
        }
    }

    /// The free displacements' response to a unit load parameter at the current damage.
    fn load_response(&mut self) -> Result<Vec<f64>, String> {
        let mut y = vec![0.0; self.u.len()];
        self.apply(&self.v_presc.clone(), &mut y);
        let rhs: Vec<f64> = self.free_dofs.iter().map(|&d| -y[d as usize]).collect();
        self.solve(&rhs)
    }

    /// Grows the trial damage from the current deformation; returns the largest change. From
    /// the last converged damage (the law's return mapping), or with `ratchet` from the trial
    /// damage itself, so that it can only grow.
    fn grow_damage(&mut self, ratchet: bool) -> f64 {
        self.deform();
        self.grow_damage_of(None, ratchet, &mut Vec::new())
    }

    /// [`Self::grow_damage`] over the bonds `only` (all if None) from the deformations stored
    /// for them; the bonds that changed but lie partly outside the damage zone into `escaped`.
    fn grow_damage_of(
        &mut self,
        only: Option<&[u32]>,
        ratchet: bool,
        escaped: &mut Vec<u32>,
    ) -> f64 {
        let mut largest = 0.0f64;
        let mut refit: Vec<u32> = Vec::new();
        let count = only.map_or(self.bonds.len(), |l| l.len());
        for idx in 0..count {
            let b = only.map_or(idx, |l| l[idx] as usize);
            let bd = &self.bonds[b];
            let c = &self.classes[bd.class as usize];
            let d = grown_damage(
                c,
                bd.zeta,
                if ratchet {
                    self.trial[b]
                } else {
                    self.committed[b]
                },
                self.un[b],
                self.us2[b],
                self.shear_damage,
            );
            if d != self.trial[b] {
                if let Some(z) = &self.zone {
                    if !z.inside[b] {
                        escaped.push(b as u32);
                    }
                }
                largest = largest.max((d as f64 - self.trial[b] as f64).abs());
                if self.fade.weight(d) != self.fade.weight(self.trial[b]) {
                    refit.push(bd.i);
                    refit.push(bd.j);
                }
                self.trial[b] = d;
            }
        }
        if largest > 0.0 {
            self.version += 1;
        }
        refit.sort_unstable();
        refit.dedup();
        for &p in &refit {
            self.refit(p as usize);
        }
        // Bonds with an end refitted get new shear maps.
        let mut maps: Vec<u32> = Vec::new();
        for &p in &refit {
            for k in 0..6 {
                let b = self.bond_of[p as usize][k];
                if b != NONE {
                    maps.push(b);
                }
            }
        }
        maps.sort_unstable();
        maps.dedup();
        for &b in &maps {
            self.shear_map(b as usize);
        }
        largest
    }

    /// Largest |∂Φ/∂u| over free and over prescribed dofs.
    fn residuals(&self) -> (f64, f64) {
        let (mut free, mut presc) = (0.0f64, 0.0f64);
        for (d, &g) in self.grad.iter().enumerate() {
            if self.free_of[d] != NONE {
                free = free.max(g.abs());
            } else {
                presc = presc.max(g.abs());
            }
        }
        (free, presc)
    }

    /// Equilibrium at load parameter `tau`, from the current state. Ok(true) if it settled.
    fn equilibrate(
        &mut self,
        tau: f64,
        max_iterations: usize,
        ratchet: bool,
    ) -> Result<bool, String> {
        if self.zone.is_some() {
            return self.equilibrate_zone(tau, max_iterations, ratchet);
        }
        // Move the boundary to the target, and the free particles as in the last increment (a
        // predictor: the first correction is then only the change of the response).
        let ds = tau - self.s;
        for (d, &v) in self.v_presc.iter().enumerate() {
            if v != 0.0 {
                self.u[d] += ds * v;
            }
        }
        if let Some((ds_prev, du)) = &self.last_step {
            let f = ds / ds_prev;
            for (fi, &d) in self.free_dofs.iter().enumerate() {
                self.u[d as usize] += f * du[fi];
            }
        }
        self.s = tau;
        self.iterate_all(0, max_iterations, ratchet)
    }

    /// The damage iteration over every dof, from iteration `first` on (the boundary moved).
    fn iterate_all(
        &mut self,
        first: usize,
        max_iterations: usize,
        ratchet: bool,
    ) -> Result<bool, String> {
        let mut mix = Anderson::new(ANDERSON_DEPTH);
        let start = self.stats.iterations;
        for it in first..max_iterations {
            self.stats.iterations += 1;
            let change = if it == 0 {
                0.0
            } else {
                self.grow_damage(ratchet)
            };
            self.gradient();
            let (r_free, r_presc) = self.residuals();
            if self.trace {
                eprintln!(
                    "  it {it} change {change:.3e} r_free {r_free:.3e} r_presc {r_presc:.3e}"
                );
            }
            if it > 0 && change <= DAMAGE_TOL && r_free <= FORCE_TOL * r_presc {
                self.last_iterations = self.stats.iterations - start;
                return Ok(true);
            }
            let rhs: Vec<f64> = self
                .free_dofs
                .iter()
                .map(|&d| -self.grad[d as usize])
                .collect();
            let step = self.solve(&rhs)?;
            // The damage iteration is a fixed point x → K(D(x))⁻¹ (…) of the free displacements
            // x; alone it converges linearly (a ratio of ~0.7 per iteration on a softening
            // beam), so the steps are mixed over the last few (Anderson acceleration).
            let x: Vec<f64> = self.free_dofs.iter().map(|&d| self.u[d as usize]).collect();
            let next = mix.next(&x, &step);
            for (fi, &d) in self.free_dofs.iter().enumerate() {
                self.u[d as usize] = next[fi];
            }
        }
        Ok(false)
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

/// CG for A x = rhs preconditioned by M, from x = M⁻¹ rhs, until the residual is below `tol` of
/// the right-hand side: Ok(iterations), or Err(iterations) once `max_iterations` did not do (the
/// preconditioner is too stale: the caller renews it). Sums in the fixed lane order of
/// [`lane_dot`].
fn pcg(
    rhs: &[f64],
    x: &mut [f64],
    tol: f64,
    max_iterations: usize,
    mut apply: impl FnMut(&[f64], &mut [f64]),
    precondition: impl Fn(&mut [f64]),
) -> Result<usize, usize> {
    let n = rhs.len();
    let bnorm = lane_dot(rhs, rhs).sqrt();
    if bnorm == 0.0 {
        x.iter_mut().for_each(|v| *v = 0.0);
        return Ok(0);
    }
    let mut q = vec![0.0; n];
    apply(x, &mut q);
    let mut r: Vec<f64> = rhs.iter().zip(&q).map(|(b, q)| b - q).collect();
    let mut z = r.clone();
    precondition(&mut z);
    let mut p = z.clone();
    let mut rz = lane_dot(&r, &z);
    let mut it = 0;
    while lane_dot(&r, &r).sqrt() > tol * bnorm {
        if it >= max_iterations {
            return Err(it);
        }
        apply(&p, &mut q);
        let alpha = rz / lane_dot(&p, &q);
        for i in 0..n {
            x[i] += alpha * p[i];
            r[i] -= alpha * q[i];
        }
        z.copy_from_slice(&r);
        precondition(&mut z);
        let rz1 = lane_dot(&r, &z);
        let beta = rz1 / rz;
        rz = rz1;
        for i in 0..n {
            p[i] = z[i] + beta * p[i];
        }
        it += 1;
    }
    Ok(it)
}

/// Anderson acceleration (type II) of a fixed-point iteration x ← x + f(x): the next iterate
/// combines the last `depth` steps so that their residual combination is least in the 2-norm.
/// Sums run in the fixed lane order of [`lane_dot`]: the same bits on every target.
struct Anderson {
    depth: usize,
    last: Option<(Vec<f64>, Vec<f64>)>,
    dx: std::collections::VecDeque<Vec<f64>>,
    df: std::collections::VecDeque<Vec<f64>>,
}

impl Anderson {
    fn new(depth: usize) -> Anderson {
        Anderson {
            depth,
            last: None,
            dx: Default::default(),
            df: Default::default(),
        }
    }

    fn next(&mut self, x: &[f64], f: &[f64]) -> Vec<f64> {
        if let Some((x0, f0)) = self.last.take() {
            self.dx
                .push_back(x.iter().zip(&x0).map(|(a, b)| a - b).collect());
            self.df
                .push_back(f.iter().zip(&f0).map(|(a, b)| a - b).collect());
            if self.dx.len() > self.depth {
                self.dx.pop_front();
                self.df.pop_front();
            }
        }
        self.last = Some((x.to_vec(), f.to_vec()));
        let m = self.df.len();
        let mut out: Vec<f64> = x.iter().zip(f).map(|(a, b)| a + b).collect();
        if m == 0 {
            return out;
        }
        // Normal equations of min ‖f − ΔF γ‖, lightly regularised.
        let mut a = nalgebra::DMatrix::<f64>::zeros(m, m);
        let mut rhs = nalgebra::DVector::<f64>::zeros(m);
        for i in 0..m {
            for j in 0..=i {
                let v = lane_dot(&self.df[i], &self.df[j]);
                a[(i, j)] = v;
                a[(j, i)] = v;
            }
            rhs[i] = lane_dot(&self.df[i], f);
        }
        let trace: f64 = (0..m).map(|i| a[(i, i)]).sum();
        for i in 0..m {
            a[(i, i)] += 1e-10 * trace;
        }
        let Some(gamma) = a.cholesky().map(|c| c.solve(&rhs)) else {
            return out;
        };
        for i in 0..m {
            let g = gamma[i];
            for ((o, dx), df) in out.iter_mut().zip(&self.dx[i]).zip(&self.df[i]) {
                *o -= g * (dx + df);
            }
        }
        out
    }
}
