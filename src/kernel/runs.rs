//! The runs of one bond class (per row and bond direction) and of one site material (per row)
//! inside the swept windows.
//!
//! Within a run the class's or material's constants sit in locals, which is what lets the bond
//! and integration passes vectorise. A model's classes and materials never change during a run,
//! so the runs are found once per stepper: scanning the keys on every step cost a compare per
//! eight bonds, ~2% of the step.

use super::views::for_runs;
use super::RowSpans;
use crate::model::Model;

/// `[a, b)` (indices of the row's real sites, column − 1) of one key.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Run {
    pub a: u32,
    pub b: u32,
    pub key: u8,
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
}

impl KeyRuns {
    pub fn new(model: &Model, spans: &RowSpans) -> KeyRuns {
        let lat = &model.lattice;
        let (nx, ny, ns) = (lat.nx, lat.ny, lat.sites());
        let mut start = Vec::with_capacity(4 * ny + 1);
        let mut runs = Vec::new();
        for j in 0..ny {
            let r0 = j * nx + 1;
            for l in 0..4 {
                start.push(runs.len() as u32);
                let keys = if l < 3 {
                    &model.bond_class[l * ns + r0..]
                } else {
                    &lat.site_material[r0..]
                };
                for (s0, s1) in spans.of(j) {
                    for_runs(&keys[s0..s1], |a, b, key| {
                        runs.push(Run {
                            a: (s0 + a) as u32,
                            b: (s0 + b) as u32,
                            key,
                        })
                    });
                }
            }
        }
        start.push(runs.len() as u32);
        KeyRuns { start, runs }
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
        self.start.len() * 4 + self.runs.len() * std::mem::size_of::<Run>()
    }
}
