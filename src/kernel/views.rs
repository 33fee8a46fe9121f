//! What a chunk of rows sees during a step: the shared read-only model and parameters, its own
//! scratch rows and halo copies, the in-place displacement view, the force gathers and bond runs,
//! and the lane sums that keep every total in the same order on every build.

use super::bond::KClass;
use super::runs::KeyRuns;
use super::spans::RowSpans;
use super::variational::VarRows;
use super::{BondEvent, RowSums, Simd, StepParams};
use crate::cluster::CustomWeights;
use crate::model::Model;

pub(super) struct Scratch {
    pub(super) s_cur: Vec<f64>,
    pub(super) s_next: Vec<f64>,
    pub(super) f_prev: Vec<f64>,
    pub(super) f_cur: Vec<f64>,
    /// The row buffers of the variational step (empty for the published one).
    pub(super) var: VarRows,
    pub(super) halo: Vec<f32>,
    pub(super) events: Vec<BondEvent>,
    pub(super) tmp: RowTmp,
    /// Time this chunk has taken since the stepper last re-cut the chunks (threaded steps only).
    #[cfg(feature = "parallel")]
    pub(super) busy: std::time::Duration,
}

/// Per-row values of one pass (energies, flags), summed or scanned right after it.
pub(super) struct RowTmp {
    pub(super) a: Vec<f64>,
    pub(super) b: Vec<f64>,
    pub(super) flag: Vec<u64>,
    /// The flagged bonds of a row window (`grow_flagged`), `nx` long.
    pub(super) idx: Vec<u32>,
    /// Velocity and displacement (x, y, x, y) of a row's boundary-condition particles.
    pub(super) bc_v: Vec<[f64; 4]>,
}

impl Scratch {
    pub(super) fn new(nx: usize, variational: bool) -> Scratch {
        Scratch {
            var: VarRows::new(if variational { nx } else { 0 }),
            s_cur: vec![0.0; 3 * nx],
            s_next: vec![0.0; 3 * nx],
            f_prev: vec![0.0; 6 * nx],
            f_cur: vec![0.0; 6 * nx],
            halo: vec![0.0; 3 * nx],
            events: Vec::new(),
            tmp: RowTmp {
                a: vec![0.0; nx],
                b: vec![0.0; nx],
                flag: vec![0; nx],
                idx: vec![0; nx],
                bc_v: Vec::new(),
            },
            #[cfg(feature = "parallel")]
            busy: std::time::Duration::ZERO,
        }
    }
}

/// Read-only inputs of a step shared by all chunks.
pub(super) struct Shared<'a> {
    pub(super) model: &'a Model,
    pub(super) classes: &'a [KClass],
    pub(super) mask: &'a [u8],
    pub(super) custom: &'a CustomWeights,
    pub(super) p: StepParams,
    pub(super) shear_damage: bool,
    /// First boundary-condition slot of each row (`Model::row_slot_start`).
    pub(super) row_slot: &'a [usize],
    /// Which build of the passes runs.
    pub(super) simd: Simd,
    /// The windows of each row that hold particles (`spans.rs`).
    pub(super) spans: &'a RowSpans,
    /// The runs of one bond class or site material inside those windows (`runs.rs`).
    pub(super) runs: &'a KeyRuns,
}

/// The rows [r0, r1) a chunk owns, as mutable slices of the state.
pub(super) struct ChunkMut<'a> {
    pub(super) r0: usize,
    pub(super) r1: usize,
    /// Displacements (x, y), moved in place (`Disp`).
    pub(super) u: [&'a mut [f64]; 2],
    /// Copies of the rows next to the chunk (`Disp::halo`).
    pub(super) u_halo: &'a [f64],
    pub(super) vx: &'a mut [f64],
    pub(super) vy: &'a mut [f64],
    pub(super) dmg: [&'a mut [f32]; 3],
    pub(super) bcf: &'a mut [[f64; 2]],
    pub(super) slot0: usize,
    pub(super) rows: &'a mut [RowSums],
    pub(super) scratch: &'a mut Scratch,
}

/// Calls `f(start, end, key)` for each run of equal keys: within a run the material or bond class
/// is one set of constants in locals, which is what lets the loops below vectorise (the stepper
/// finds the runs once, `runs.rs`).
#[inline(always)]
pub(super) fn for_runs(keys: &[u8], mut f: impl FnMut(usize, usize, u8)) {
    let n = keys.len();
    let mut i = 0;
    while i < n {
        let k = keys[i];
        let mut e = i + 1;
        // Eight keys at a time through the long runs of a homogeneous region.
        let all_k = u64::from_ne_bytes([k; 8]);
        while e + 8 <= n && u64::from_ne_bytes(keys[e..e + 8].try_into().unwrap()) == all_k {
            e += 8;
        }
        while e < n && keys[e] == k {
            e += 1;
        }
        f(i, e, k);
        i = e;
    }
}

/// A sum in sixteen interleaved lanes, then combined pairwise: a fixed order (so the same on
/// every target and thread count) that vectorises, unlike a strict left-to-right `+=`. Sixteen
/// lanes, not four: each lane is a chain of dependent adds, and with four of them a row's sum
/// waited on the add latency (one cycle per value, five sums per particle); sixteen lanes are
/// two independent chains in AVX-512's eight-wide registers, four in AVX2's, eight in SSE2's and
/// WASM's.
#[inline(always)]
pub fn lane_sum(v: &[f64]) -> f64 {
    const LANES: usize = 16;
    let mut acc = [0.0f64; LANES];
    let chunks = v.chunks_exact(LANES);
    let rest = chunks.remainder();
    for c in chunks {
        for l in 0..LANES {
            acc[l] += c[l];
        }
    }
    let mut width = LANES;
    while width > 1 {
        width /= 2;
        for l in 0..width {
            acc[l] += acc[l + width];
        }
    }
    let mut s = acc[0];
    for x in rest {
        s += x;
    }
    s
}

/// Each of `v` cut to `[a, b)`. A loop the compiler always inlines: `map` and `from_fn` over
/// arrays of slices were left as calls (`try_map`, `from_fn`: ~5% of the lining in rock's step).
#[inline(always)]
pub(crate) fn cut<T, const N: usize>(v: [&[T]; N], a: usize, b: usize) -> [&[T]; N] {
    let mut out = v;
    for k in 0..N {
        out[k] = &v[k][a..b];
    }
    out
}

/// `n` values of `v` from `start`: the loops below index only such windows, so the bounds are
/// checked once per row instead of once per access.
#[inline(always)]
pub(super) fn window(v: &[f64], start: usize, n: usize) -> &[f64] {
    &v[start..start + n]
}

/// Rows of displacements copied on each side of a chunk before a step: the variational sweep
/// reads three rows past its own (the strain of row r0 − 2 needs row r0 − 3), the published one two.
pub(super) const HALO_ROWS: usize = 3;

/// The displacements a chunk reads during a step (x, then y).
///
/// A chunk moves its own rows in place: row j moves after the strain of row j + 1 (and, in the
/// variational sweep, the bond law of row j + 1) has read its old values, and nothing of the step
/// reads them later (the bonds between rows j and j + 1 are row j's, done before it moves). So
/// the state needs one buffer of displacements, and the step reads and writes each line of it
/// once, where a second buffer cost a read for ownership of every line it wrote. The rows next
/// to the chunk belong to other chunks, which move them meanwhile: those are read from copies
/// taken before the step (`HALO_ROWS` below and above).
#[derive(Clone, Copy)]
pub(super) struct Disp<'a> {
    pub(super) nx: usize,
    pub(super) r0: usize,
    pub(super) r1: usize,
    /// The chunk's rows [r0, r1).
    pub(super) own: [&'a [f64]; 2],
    /// Rows r0 − `HALO_ROWS`.. r0, then r1 .. r1 + `HALO_ROWS`, per component (`Stepper::step`).
    pub(super) halo: &'a [f64],
}

impl<'a> Disp<'a> {
    pub(super) fn new(
        nx: usize,
        (r0, r1): (usize, usize),
        own: &'a [&mut [f64]; 2],
        halo: &'a [f64],
    ) -> Self {
        Disp {
            nx,
            r0,
            r1,
            own: [&*own[0], &*own[1]],
            halo,
        }
    }

    /// Component `c` of row `j`, whole.
    #[inline(always)]
    pub(super) fn row(&self, c: usize, j: usize) -> &'a [f64] {
        let nx = self.nx;
        if (self.r0..self.r1).contains(&j) {
            let a = (j - self.r0) * nx;
            &self.own[c][a..a + nx]
        } else {
            let slot = if j < self.r0 {
                j + HALO_ROWS - self.r0
            } else {
                HALO_ROWS + j - self.r1
            };
            let a = (c * 2 * HALO_ROWS + slot) * nx;
            &self.halo[a..a + nx]
        }
    }

    /// `n` values of component `c` from the site `off` (a neighbour offset, `Lattice::offsets`)
    /// away from the first real site of row `j`: they lie in one row.
    #[inline(always)]
    pub(super) fn window(&self, c: usize, j: usize, off: isize, n: usize) -> &'a [f64] {
        let (dy, col) = self.split(off);
        &self.row(c, (j as isize + dy) as usize)[col..col + n]
    }

    /// A neighbour offset off = dy nx + dx (dy, dx in {-1, 0, 1}, nx > 2) as its row step dy and
    /// the column 1 + dx its window starts at.
    #[inline(always)]
    pub(super) fn split(&self, off: isize) -> (isize, usize) {
        let dy = if off > 1 {
            1
        } else if off < -1 {
            -1
        } else {
            0
        };
        (dy, (1 + off - dy * self.nx as isize) as usize)
    }

    /// `window` for the six neighbour offsets of row `j`, with each of the three rows looked up once.
    #[inline(always)]
    pub(super) fn windows6(
        &self,
        c: usize,
        j: usize,
        off: &[isize; 6],
        n: usize,
    ) -> [&'a [f64]; 6] {
        let rows = [self.row(c, j - 1), self.row(c, j), self.row(c, j + 1)];
        let at = |o: isize| {
            let (dy, col) = self.split(o);
            &rows[(1 + dy) as usize][col..col + n]
        };
        [
            at(off[0]),
            at(off[1]),
            at(off[2]),
            at(off[3]),
            at(off[4]),
            at(off[5]),
        ]
    }
}

/// The forces on the particles of a row window (own E, west E, own NE, own NW, NE and NW of the
/// row below; x then y).
pub(super) struct Gather<'a> {
    pub(super) f: [&'a [f64]; 12],
}

impl Gather<'_> {
    /// The sum of the six bond forces on particle i (the order fixes its rounding).
    #[inline(always)]
    pub(super) fn force(&self, i: usize) -> [f64; 2] {
        let f = &self.f;
        [
            f[0][i] - f[1][i] + f[2][i] + f[3][i] - f[4][i] - f[5][i],
            f[6][i] - f[7][i] + f[8][i] + f[9][i] - f[10][i] - f[11][i],
        ]
    }

    #[inline(always)]
    pub(super) fn slice(&self, a: usize, b: usize) -> Gather<'_> {
        Gather {
            f: cut(self.f, a, b),
        }
    }
}

/// The inputs of the bonds of one direction over a row window, cut to one length.
pub(super) struct BondRun<'a> {
    pub(super) n: [f64; 2],
    pub(super) len: f64,
    pub(super) cs: [&'a [f64]; 3],
    pub(super) ns: [&'a [f64]; 3],
    pub(super) us: [&'a [f64]; 2],
    pub(super) ut: [&'a [f64]; 2],
    pub(super) zeta: &'a [f32],
}

impl BondRun<'_> {
    /// The sum of the two ends' strains (twice the bond strain, `shear_part`).
    #[inline(always)]
    pub(super) fn strain_sum(&self, i: usize) -> [f64; 3] {
        [
            self.cs[0][i] + self.ns[0][i],
            self.cs[1][i] + self.ns[1][i],
            self.cs[2][i] + self.ns[2][i],
        ]
    }

    #[inline(always)]
    pub(super) fn du(&self, i: usize) -> [f64; 2] {
        [self.ut[0][i] - self.us[0][i], self.ut[1][i] - self.us[1][i]]
    }

    #[inline(always)]
    pub(super) fn slice(&self, a: usize, b: usize) -> BondRun<'_> {
        BondRun {
            n: self.n,
            len: self.len,
            cs: cut(self.cs, a, b),
            ns: cut(self.ns, a, b),
            us: cut(self.us, a, b),
            ut: cut(self.ut, a, b),
            zeta: &self.zeta[a..b],
        }
    }
}
