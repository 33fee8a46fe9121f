//! The step: one fused pass over the rows of the lattice.
//!
//! For row j the pass computes the cluster strain of row j+1, the forces of the bonds that row j
//! owns (E, NE, NW) with their damage, then gathers each particle's six bond forces, applies the
//! boundary conditions and local damping (Eqs. 24–26) and moves the row. Strains and bond forces
//! live only in two-row ring buffers. Displacements are moved in place, a row after the last read of
//! its old values (`Disp`), so the state holds one buffer of them; rows can be split into chunks
//! that run on different threads, each reading its neighbours' rows next to it from copies taken
//! before the step and recomputing the one row of bonds below it that it needs (a halo) instead of
//! waiting for its neighbour. Every particle
//! gathers its own forces in one fixed order, and every sum is taken per row and then reduced in
//! row order, so the result is bit-identical for any number of threads or chunks.

use crate::model::{Model, State};
pub use crate::simd::Simd;
use crate::spec::ShearForce;

/// Calls `$f` in the build for the stepper's SIMD level.
macro_rules! wide {
    ($simd:expr, $f:ident($($a:expr),* $(,)?)) => {{
        #[cfg(target_arch = "x86_64")]
        {
            // SAFETY: a stepper holds a level only where the CPU reported it at run time.
            match $simd {
                $crate::simd::Simd::Avx512 => unsafe { $crate::kernel::wide::avx512::$f($($a),*) },
                $crate::simd::Simd::Avx2 => unsafe { $crate::kernel::wide::avx2::$f($($a),*) },
                $crate::simd::Simd::Portable => $crate::kernel::wide::plain::$f($($a),*),
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let _ = $simd;
            $crate::kernel::wide::plain::$f($($a),*)
        }
    }};
}

// After `wide!`, which they use.
mod bond;
mod chunks;
mod flagged;
mod integrate;
mod modes;
mod refit;
mod rows;
mod runs;
mod spans;
mod strain;
mod variational;
mod views;
mod wide;
pub use bond::{
    bond_energy, bond_response, bond_shear_response, closed_keeps, f32_up, kernel_classes,
    shear_map, shear_part, variational_force, KClass, Response, ShearResponse,
};
pub(crate) use bond::{grown_damage, normal_part, sgn};
use chunks::{chunk_work, run_chunks, Parts};
pub use integrate::integrate_dof;
pub use refit::update_clusters;
use rows::run_chunk;
use runs::KeyRuns;
pub use spans::RowSpans;
use variational::run_chunk_variational;
pub use views::lane_sum;
use views::{Scratch, Shared, HALO_ROWS};

/// `modes::mode_sums` in the build `simd` (the exterior rock's forces run between steps, in
/// the widest build the CPU has: the same bits in every build).
pub(crate) fn exterior_mode_sums(simd: Simd, w: [&[f64]; 2], t: [&[f64]; 2], out: [&mut [f64]; 4]) {
    let [uc, vc, us, vs] = out;
    wide!(simd, exterior_mode_sums_wide(w, t, uc, vc, us, vs))
}

/// `modes::mode_tractions` in the build `simd`.
pub(crate) fn exterior_mode_tractions(
    simd: Simd,
    k: [f64; 4],
    t: [&[f64]; 2],
    out: [&mut [f64]; 2],
) {
    let [tr, tt] = out;
    wide!(simd, exterior_mode_tractions_wide(k, t, tr, tt))
}

/// The cluster mask of a particle with all six neighbours.
const FULL_CLUSTER: u8 = 63;

/// Per-row energy increments and totals, reduced in row order after the step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RowSums {
    pub kinetic: f64,
    pub strain: f64,
    /// Work done by the prescribed-velocity boundaries in this step.
    pub external_work: f64,
    /// Energy removed by local damping in this step.
    pub damping: f64,
    /// Energy released by damage growth in this step.
    pub damage: f64,
}

impl RowSums {
    fn add(&mut self, o: &RowSums) {
        self.kinetic += o.kinetic;
        self.strain += o.strain;
        self.external_work += o.external_work;
        self.damping += o.damping;
        self.damage += o.damage;
    }
}

/// A bond that broke or left the strain clusters during a step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BondEvent {
    /// Bond index `dir · sites + owner`.
    pub bond: u32,
    pub broke: bool,
    /// The bond's weight in its ends' clusters changed (it faded or left).
    pub cluster_changed: bool,
}

/// What the step needs besides the state.
#[derive(Clone, Copy, Debug)]
pub struct StepParams {
    pub dt: f64,
    /// Loading-rate factor applied to every prescribed velocity.
    pub rate: f64,
    /// Local damping coefficient α.
    pub alpha: f64,
    /// Sum the state energies (strain and kinetic) of this step. They are readings of the state,
    /// not of its history, so a run takes them only on the steps it checks or records (one in
    /// `sim::CHECK_EVERY`): the rest skip a product and a store per bond and per particle. The
    /// energy fluxes (external work, damping, damage) are integrals over the steps and are summed
    /// on every step; nothing the state evolves by changes.
    pub state_energies: bool,
}

/// Everything a step produces besides the new state.
#[derive(Clone, Debug, Default)]
pub struct StepReport {
    /// `strain` and `kinetic` are this step's only if `state_energies` is set (else 0).
    pub sums: RowSums,
    /// Whether this step summed the state energies (`StepParams::state_energies`).
    pub state_energies: bool,
    /// Internal (bond) force on each boundary-condition particle, per bc slot.
    pub bc_force: Vec<[f64; 2]>,
    pub events: Vec<BondEvent>,
    /// Change of the elastic energy when this step's refits gave sites new cluster weights (at the
    /// step's end displacements): no force does that work, so the energy balance books it apart.
    pub refit_energy: f64,
}

/// Runs steps on a model; owns the per-chunk scratch and halo copies.
pub struct Stepper {
    classes: Vec<KClass>,
    shear_damage: bool,
    chunks: Vec<(usize, usize)>,
    scratch: Vec<Scratch>,
    /// Per chunk, the displacements of the rows next to it (`Disp`), copied before each step.
    u_halo: Vec<Vec<f64>>,
    rows: Vec<RowSums>,
    row_slot: Vec<usize>,
    /// The build of the passes that runs: the widest the CPU has unless told otherwise.
    simd: Simd,
    /// Variational shear springs (`ShearForce::Variational`): the fused pipeline of
    /// `variational.rs` instead of `run_chunk`.
    variational: bool,
    spans: RowSpans,
    runs: KeyRuns,
    /// Steps since the chunks were last re-cut from their times (`rebalance`).
    #[cfg(feature = "parallel")]
    steps_timed: u32,
    #[cfg(feature = "parallel")]
    workers: Option<crate::workers::Workers>,
}

/// Below this many swept sites (`RowSpans`) a step is too short to share between threads.
pub const MIN_SITES_PER_CHUNK: usize = 5_000;

/// The chunks are re-cut from their times (`Stepper::rebalance`) after at least this many steps
/// and this much time in the slowest chunk, where the slowest took more than `1 +
/// REBALANCE_SPREAD` times the mean.
#[cfg(feature = "parallel")]
const REBALANCE_MIN_STEPS: u32 = 4;
#[cfg(feature = "parallel")]
const REBALANCE_MIN_SECONDS: f64 = 5e-3;
#[cfg(feature = "parallel")]
const REBALANCE_SPREAD: f64 = 0.02;

impl Stepper {
    /// `threads` = 0 uses all cores. The chunking never changes the result.
    pub fn new(model: &Model, threads: usize) -> Stepper {
        let lat = &model.lattice;
        #[cfg(feature = "parallel")]
        let threads = crate::workers::resolve_threads(threads);
        #[cfg(not(feature = "parallel"))]
        let threads = {
            let _ = threads;
            1
        };
        let real_rows = lat.ny - 2;
        let spans = RowSpans::new(lat);
        // The sites a step sweeps, not the box: a ring in a large box is a small step.
        let by_size = (spans.swept_sites() / MIN_SITES_PER_CHUNK).max(1);
        let n = threads.min(by_size).min((real_rows / 2).max(1)).max(1);
        Self::with_spans(model, spans, n, threads)
    }

    /// Explicit chunk count (tests use it to show the chunking does not change the answer).
    pub fn with_chunks(model: &Model, chunks: usize, threads: usize) -> Stepper {
        Self::with_spans(model, RowSpans::new(&model.lattice), chunks, threads)
    }

    fn with_spans(model: &Model, spans: RowSpans, chunks: usize, threads: usize) -> Stepper {
        let lat = &model.lattice;
        // At most one chunk per real row (`balanced_chunks` clamps).
        let bounds = spans.balanced_chunks(chunks);
        #[cfg(feature = "parallel")]
        let workers = if threads > 1 && bounds.len() > 1 {
            // The stepping thread runs chunks itself, so it needs one thread fewer. Without
            // threads (none could be started) the steps run on the calling thread alone.
            crate::workers::Workers::new(threads.min(bounds.len()) - 1).ok()
        } else {
            None
        };
        #[cfg(not(feature = "parallel"))]
        let _ = threads;
        let variational = model.shear_force == ShearForce::Variational;
        let classes = kernel_classes(model);
        Stepper {
            runs: KeyRuns::new(model, &classes, &spans),
            classes,
            shear_damage: model.classes.iter().any(|c| !c.shear.is_elastic()),
            scratch: bounds
                .iter()
                .map(|_| Scratch::new(lat.nx, variational))
                .collect(),
            variational,
            spans,
            u_halo: vec![vec![0.0; 2 * 2 * HALO_ROWS * lat.nx]; bounds.len()],
            chunks: bounds,
            rows: vec![RowSums::default(); lat.ny],
            row_slot: model.row_slot_start(),
            simd: Simd::best(),
            #[cfg(feature = "parallel")]
            steps_timed: 0,
            #[cfg(feature = "parallel")]
            workers,
        }
    }

    /// Run a narrower build of the passes than the widest the CPU has (tests compare them, the
    /// bench times them); a wider one than the CPU has is not taken.
    pub fn set_simd(&mut self, level: Simd) {
        self.simd = level.min(Simd::best());
    }

    /// The build of the passes that steps run.
    pub fn simd(&self) -> Simd {
        self.simd
    }

    pub fn chunks(&self) -> usize {
        self.chunks.len()
    }

    /// How many sites a step sweeps (the occupied windows of the rows, `spans.rs`).
    pub fn swept_sites(&self) -> usize {
        self.spans.swept_sites()
    }

    /// Bytes of scratch state this stepper holds besides the model and state.
    pub fn bytes(&self) -> usize {
        self.u_halo.iter().map(|h| h.len() * 8).sum::<usize>()
            + self.runs.bytes()
            + self
                .scratch
                .iter()
                .map(|s| {
                    (s.s_cur.len() * 2 + s.f_cur.len() * 2) * 8 + s.halo.len() * 4 + s.var.bytes()
                })
                .sum::<usize>()
    }

    /// Re-cuts the chunks from the time each took over the last few steps, so that no thread
    /// waits long for another at the end of a step. Which rows a chunk holds never changes a
    /// bit of the result (tests/determinism.rs re-cuts after every step).
    #[cfg(feature = "parallel")]
    fn rebalance(&mut self) {
        self.steps_timed += 1;
        let slowest = self
            .scratch
            .iter()
            .map(|s| s.busy)
            .max()
            .unwrap_or_default();
        // Enough steps and time that a timer tick or an interrupt is small beside it.
        if self.steps_timed < REBALANCE_MIN_STEPS || slowest.as_secs_f64() < REBALANCE_MIN_SECONDS {
            return;
        }
        self.steps_timed = 0;
        let busy: Vec<f64> = self.scratch.iter().map(|s| s.busy.as_secs_f64()).collect();
        let slowest = slowest.as_secs_f64();
        for s in &mut self.scratch {
            s.busy = std::time::Duration::ZERO;
        }
        let mean = busy.iter().sum::<f64>() / busy.len() as f64;
        if slowest > (1.0 + REBALANCE_SPREAD) * mean {
            self.recut(&busy);
        }
    }

    /// Re-cuts the chunks as if each had taken `busy` (any unit, one value > 0 per chunk):
    /// `rebalance` passes measured times, tests made-up ones. Other values are ignored.
    pub fn recut(&mut self, busy: &[f64]) {
        if busy.len() == self.chunks.len() && busy.iter().all(|t| t.is_finite() && *t > 0.0) {
            self.chunks = self.spans.rebalanced_chunks(&self.chunks, busy);
        }
    }

    /// The row ranges of the chunks, bottom up.
    pub fn chunk_rows(&self) -> &[(usize, usize)] {
        &self.chunks
    }

    /// Advance the state by one time step.
    pub fn step(&mut self, model: &Model, st: &mut State, p: StepParams, report: &mut StepReport) {
        let lat = &model.lattice;
        let nx = lat.nx;
        let ns = lat.sites();
        report.bc_force.resize(model.bc_sites.len(), [0.0; 2]);
        for r in self.rows.iter_mut() {
            *r = RowSums::default();
        }
        // Halo copies of the damage of each chunk's row below, taken before anyone writes.
        let copy_row = |h: &mut [f32], row: usize| {
            for k in 0..3 {
                let a = k * ns + row * nx;
                h[k * nx..(k + 1) * nx].copy_from_slice(&st.damage[a..a + nx]);
            }
        };
        for (c, &(r0, r1)) in self.chunks.iter().enumerate() {
            // The displacements of the rows next to the chunk, before their owners move them;
            // rows past the lattice's edge are never read.
            let h = &mut self.u_halo[c];
            let rows = (r0.saturating_sub(HALO_ROWS)..r0).chain(r1..(r1 + HALO_ROWS).min(lat.ny));
            for row in rows {
                let slot = if row < r0 {
                    row + HALO_ROWS - r0
                } else {
                    HALO_ROWS + row - r1
                };
                for (comp, u) in [&st.ux, &st.uy].into_iter().enumerate() {
                    let a = (comp * 2 * HALO_ROWS + slot) * nx;
                    h[a..a + nx].copy_from_slice(&u[row * nx..(row + 1) * nx]);
                }
            }
            let sc = &mut self.scratch[c];
            if self.variational {
                // The variational pipeline also recomputes row r0 − 2 and the row above.
                if r0 >= 2 {
                    copy_row(&mut sc.var.below2, r0 - 2);
                }
                copy_row(&mut sc.var.below1, r0 - 1);
                copy_row(&mut sc.var.above, r1);
            } else {
                copy_row(&mut sc.halo, r0 - 1);
            }
            sc.events.clear();
        }
        let sh = Shared {
            model,
            classes: &self.classes,
            mask: &st.mask,
            custom: &st.custom,
            p,
            shear_damage: self.shear_damage,
            row_slot: &self.row_slot,
            simd: self.simd,
            spans: &self.spans,
            runs: &self.runs,
        };
        let bounds = &self.chunks;
        let slot_bounds: Vec<(usize, usize)> = bounds
            .iter()
            .map(|&(a, b)| (self.row_slot[a], self.row_slot[b]))
            .collect();
        #[cfg(feature = "parallel")]
        let workers = self.workers.as_ref();
        #[cfg(not(feature = "parallel"))]
        let workers = None;
        let (dm0, rest) = st.damage.split_at_mut(ns);
        let (dm1, dm2) = rest.split_at_mut(ns);
        let dmg = [dm0, dm1, dm2];
        let mut work = chunk_work(
            bounds,
            nx,
            &slot_bounds,
            Parts {
                ux: &mut st.ux,
                uy: &mut st.uy,
                u_halo: &self.u_halo,
                vx: &mut st.vx,
                vy: &mut st.vy,
                dmg,
                rows: &mut self.rows,
                bcf: &mut report.bc_force,
                scratch: &mut self.scratch,
            },
        );
        if self.variational {
            run_chunks(workers, &mut work, |c| run_chunk_variational(&sh, c));
        } else {
            run_chunks(workers, &mut work, |c| run_chunk(&sh, c));
        }
        drop(work);
        #[cfg(feature = "parallel")]
        if self.workers.is_some() {
            self.rebalance();
        }
        let mut total = RowSums::default();
        for r in &self.rows {
            total.add(r);
        }
        report.sums = total;
        report.state_energies = p.state_energies;
        report.events.clear();
        for sc in &self.scratch {
            report.events.extend_from_slice(&sc.events);
        }
        report.refit_energy = update_clusters(model, &self.classes, st, &report.events);
        st.step += 1;
        st.time_s += p.dt;
    }
}

#[cfg(test)]
mod tests {
    use super::flagged::flagged_indices_best;
    use super::strain::partial_clusters;
    use super::*;

    /// The SSE2 mask of partial clusters against a site-by-site test, in full and short windows.
    #[test]
    fn partial_cluster_bits_mark_exactly_the_sites_without_a_full_cluster() {
        let mut x = 12345u32;
        for len in [0usize, 1, 15, 16, 17, 63, 64] {
            for density in [0u32, 3, 30, 100] {
                let mask: Vec<u8> = (0..len)
                    .map(|_| {
                        x = x.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                        if (x >> 8) % 100 < density {
                            (x >> 24) as u8 & 62
                        } else {
                            FULL_CLUSTER
                        }
                    })
                    .collect();
                let want = (0..len).fold(0u64, |a, k| a | ((mask[k] != FULL_CLUSTER) as u64) << k);
                assert_eq!(
                    partial_clusters(&mask),
                    want,
                    "len {len}, density {density}%"
                );
            }
        }
    }

    /// Every build's flag scan against the plain list of nonzero flags, for windows shorter and
    /// longer than a vector, flags packed and sparse, and `growing` both exact and short of the
    /// count (the scan may stop at the `growing`-th flagged bond, not before).
    #[test]
    fn flag_scans_list_the_flagged_bonds_in_order_in_every_build() {
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        let levels = [Simd::Portable, Simd::Avx2, Simd::Avx512];
        for len in [0usize, 1, 7, 8, 15, 16, 17, 31, 64, 100, 537, 1075] {
            for density in [0u64, 1, 8, 50, 100] {
                let flag: Vec<u64> = (0..len).map(|_| (next() % 100 < density) as u64).collect();
                let want: Vec<u32> = (0..len as u32).filter(|&i| flag[i as usize] != 0).collect();
                for growing in [want.len(), want.len() / 2] {
                    for &level in &levels {
                        let level = level.min(Simd::best());
                        let mut idx = vec![u32::MAX; len];
                        let n = flagged_indices_best(level, &flag, growing as u64, &mut idx);
                        assert!(n >= growing && n <= want.len(), "{len} {density} {level:?}");
                        assert_eq!(
                            idx[..n],
                            want[..n],
                            "len {len}, density {density}%, {level:?}"
                        );
                    }
                }
            }
        }
    }
}
