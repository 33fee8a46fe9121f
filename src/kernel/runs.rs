//! The runs of one bond class (per row and bond direction) and of one site material (per row)
//! inside the swept windows.
//!
//! Within a run the class's or material's constants sit in locals, which is what lets the bond
//! and integration passes vectorise. A model's classes and materials never change during a run,
//! so the runs are found once per stepper: scanning the keys on every step cost a compare per
//! eight bonds, ~2% of the step.

use super::bond::{ClassAt, KClass};
use super::views::for_runs;
use super::RowSpans;
use crate::model::Model;

/// A window whose bonds of one direction are in runs shorter than this on average takes each
/// bond's class constants from a row of them (`ClassLanes`) in one vector pass, instead of a pass
/// per run. A ring's windows are a few dozen sites of rock, interface, lining and missing bonds:
/// 5.4 bonds per run on average in the lining in rock at D = 100 mm, where a pass's set-up and its
/// scalar remainder cost more than its bonds; a rectangle's rows are one long run and stay as
/// they are.
const MIXED_RUN: usize = 16;

/// A mixed window's pass runs on to a whole number of this many bonds (the widest build's f64
/// lanes, AVX-512's eight; the row's end permitting), so that none of its bonds falls to the
/// vector loop's scalar remainder. The bonds past the window are not the window's: they lie in
/// the gap before the next window (`spans.rs` merges windows closer than 16 sites) and are
/// missing bonds, so what the pass writes there is finite and read by no particle (`spans.rs`).
pub(crate) const PAD: usize = 8;

/// `[a, b)` (indices of the row's real sites, column − 1) of one key.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Run {
    pub a: u32,
    pub b: u32,
    pub key: u8,
}

/// The end of a padded pass over window `[s0, s1)` (`PAD`) in a row of `n_real` sites.
#[inline(always)]
pub(crate) fn padded_end(s0: usize, s1: usize, n_real: usize) -> usize {
    (s0 + (s1 - s0).div_ceil(PAD) * PAD).min(n_real)
}

/// Which keys a list of runs is of.
#[derive(Clone, Copy, Debug)]
pub enum Keys {
    /// The classes of the bonds row j owns in direction k (E, NE, NW).
    Bonds(usize),
    /// The materials of the sites of row j.
    Sites,
}

/// Per row, the runs of the four key lists (three bond directions, then the sites), in window
/// order.
#[derive(Clone, Debug, Default)]
pub struct KeyRuns {
    /// First run of (row j, list l) at `start[4 j + l]`.
    start: Vec<u32>,
    runs: Vec<Run>,
    /// Per window (in `RowSpans` order) and bond direction, where its bonds' constants start in
    /// `lanes`, or `NOT_MIXED` where the window's runs are long enough to take a pass each.
    mixed: Vec<u32>,
    lanes: ClassLanes,
    /// Real sites per row (nx − 2): where a padded pass (`PAD`) stops at the latest.
    n_real: usize,
}

const NOT_MIXED: u32 = u32::MAX;

/// The class constants of each bond of the mixed windows (`MIXED_RUN`), one row per constant.
#[derive(Clone, Debug, Default)]
struct ClassLanes {
    kn: Vec<f64>,
    ks: Vec<f64>,
    d1: Vec<f64>,
    uu: Vec<f64>,
    sd1: Vec<f64>,
    suu: Vec<f64>,
    closure: Vec<bool>,
}

impl ClassLanes {
    fn push(&mut self, c: &KClass) {
        self.kn.push(c.kn);
        self.ks.push(c.ks);
        self.d1.push(c.d1);
        self.uu.push(c.uu);
        self.sd1.push(c.sd1);
        self.suu.push(c.suu);
        self.closure.push(c.closure);
    }

    fn len(&self) -> usize {
        self.kn.len()
    }
}

/// The constants of a mixed window's bonds, from its first.
#[derive(Clone, Copy)]
pub(crate) struct LaneView<'a> {
    kn: &'a [f64],
    ks: &'a [f64],
    d1: &'a [f64],
    uu: &'a [f64],
    sd1: &'a [f64],
    suu: &'a [f64],
    closure: &'a [bool],
}

impl<'a> LaneView<'a> {
    /// Bonds `[a, b)` of the window.
    #[inline(always)]
    pub(crate) fn slice(self, a: usize, b: usize) -> LaneView<'a> {
        LaneView {
            kn: &self.kn[a..b],
            ks: &self.ks[a..b],
            d1: &self.d1[a..b],
            uu: &self.uu[a..b],
            sd1: &self.sd1[a..b],
            suu: &self.suu[a..b],
            closure: &self.closure[a..b],
        }
    }
}

impl ClassAt for LaneView<'_> {
    #[inline(always)]
    fn cut(self, m: usize) -> Self {
        self.slice(0, m)
    }
    #[inline(always)]
    fn kn(&self, i: usize) -> f64 {
        self.kn[i]
    }
    #[inline(always)]
    fn ks(&self, i: usize) -> f64 {
        self.ks[i]
    }
    #[inline(always)]
    fn d1(&self, i: usize) -> f64 {
        self.d1[i]
    }
    #[inline(always)]
    fn uu(&self, i: usize) -> f64 {
        self.uu[i]
    }
    #[inline(always)]
    fn sd1(&self, i: usize) -> f64 {
        self.sd1[i]
    }
    #[inline(always)]
    fn suu(&self, i: usize) -> f64 {
        self.suu[i]
    }
    #[inline(always)]
    fn closure(&self, i: usize) -> bool {
        self.closure[i]
    }
}

impl KeyRuns {
    pub fn new(model: &Model, classes: &[KClass], spans: &RowSpans) -> KeyRuns {
        let lat = &model.lattice;
        let (nx, ny, ns) = (lat.nx, lat.ny, lat.sites());
        let mut start = Vec::with_capacity(4 * ny + 1);
        let mut runs = Vec::new();
        let mut mixed = vec![NOT_MIXED; 3 * spans.windows()];
        let mut lanes = ClassLanes::default();
        for j in 0..ny {
            let r0 = j * nx + 1;
            for l in 0..4 {
                start.push(runs.len() as u32);
                let keys = if l < 3 {
                    &model.bond_class[l * ns + r0..]
                } else {
                    &lat.site_material[r0..]
                };
                for (w, (s0, s1)) in spans.of(j).enumerate() {
                    let first = runs.len();
                    for_runs(&keys[s0..s1], |a, b, key| {
                        runs.push(Run {
                            a: (s0 + a) as u32,
                            b: (s0 + b) as u32,
                            key,
                        })
                    });
                    let n_runs = runs.len() - first;
                    if l < 3 && n_runs > 1 && s1 - s0 < MIXED_RUN * n_runs {
                        mixed[3 * (spans.first(j) + w) + l] = lanes.len() as u32;
                        for &key in &keys[s0..padded_end(s0, s1, nx - 2)] {
                            lanes.push(&classes[key as usize]);
                        }
                    }
                }
            }
        }
        start.push(runs.len() as u32);
        KeyRuns {
            start,
            runs,
            mixed,
            lanes,
            n_real: nx.saturating_sub(2),
        }
    }

    /// Where window `[s0, s1)` (its index `w` in `RowSpans` order) takes one pass for the bonds
    /// of direction `k` (its runs are short, `MIXED_RUN`): the end of that pass (`PAD`) and the
    /// constants of each of its bonds from s0. `None` where the window takes a pass per run.
    #[inline(always)]
    pub(crate) fn mixed(
        &self,
        w: usize,
        k: usize,
        s0: usize,
        s1: usize,
    ) -> Option<(usize, LaneView<'_>)> {
        let at = self.mixed[3 * w + k];
        if at == NOT_MIXED {
            return None;
        }
        let e = padded_end(s0, s1, self.n_real);
        let l = &self.lanes;
        let (a, b) = (at as usize, at as usize + (e - s0));
        Some((
            e,
            LaneView {
                kn: &l.kn[a..b],
                ks: &l.ks[a..b],
                d1: &l.d1[a..b],
                uu: &l.uu[a..b],
                sd1: &l.sd1[a..b],
                suu: &l.suu[a..b],
                closure: &l.closure[a..b],
            },
        ))
    }

    /// The runs of row j's list inside the window `[s0, s1)` (one of the row's spans).
    #[inline(always)]
    pub fn within(&self, j: usize, keys: Keys, s0: usize, s1: usize) -> &[Run] {
        let l = match keys {
            Keys::Bonds(k) => k,
            Keys::Sites => 3,
        };
        let all = &self.runs[self.start[4 * j + l] as usize..self.start[4 * j + l + 1] as usize];
        // A row has one window or a few: runs before s0 and from s1 on are a short skip.
        let lo = all.partition_point(|r| (r.b as usize) <= s0);
        let hi = all.partition_point(|r| (r.a as usize) < s1);
        &all[lo..hi]
    }

    pub fn bytes(&self) -> usize {
        self.start.len() * 4
            + self.runs.len() * std::mem::size_of::<Run>()
            + self.mixed.len() * 4
            + self.lanes.len() * (6 * 8 + 1)
    }
}
