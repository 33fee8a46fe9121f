//! The column windows of each row that the step sweeps.
//!
//! A lattice is the bounding box of its specimen, and a lining fills only ~15% of its box (the
//! hole and the corners are empty sites). Sweeping whole rows made a lining step cost its box, not
//! its bonds. Each row is swept over the windows that hold particles instead, widened by a halo
//! so that everything a present particle's force reads is computed in the same step.
//!
//! Why this changes no bit: a site outside every window is absent, and so are its bonds (stored
//! fully broken). What a present particle's motion reads is (a) the forces of its six bonds and
//! (b) through them the cluster tensors, shear tensors and strains of present particles only. A
//! missing bond's force must be computed (to a zero) rather than left stale, and it is owned by
//! the particle itself or by a neighbour one row or column away: hence a halo of one site. Every
//! other value computed for an absent site or a missing bond (a strain, a shear tensor, a cluster
//! tensor) meets a present particle only multiplied by a zero (the bond's 1 − D, or the zero
//! cluster weight of a missing member), so a stale but finite value left in a row buffer by another
//! row is harmless. `tests/determinism.rs` checks the lining load test against the reference step
//! bit for bit with this halo, and fails with none. A fully occupied row is one window over all
//! its real sites, so a rectangular specimen is swept exactly as before.

use crate::lattice::{Lattice, ABSENT};

/// Sites around a particle that are swept with it, in rows and columns (see above).
const HALO: usize = 1;
/// Windows closer than this are merged: a short gap costs less than the loop set-up of another
/// window and keeps the vector loops long.
const MERGE_GAP: usize = 16;

/// Per row, the windows `[a, b)` to sweep, as indices into the row's real sites (column − 1).
#[derive(Clone, Debug, Default)]
pub struct RowSpans {
    start: Vec<u32>,
    spans: Vec<(u32, u32)>,
}

impl RowSpans {
    pub fn new(lat: &Lattice) -> RowSpans {
        let (nx, ny) = (lat.nx, lat.ny);
        // Occupied columns of each row, then widened over ±HALO rows and columns.
        let occupied: Vec<Vec<bool>> = (0..ny)
            .map(|j| {
                (0..nx)
                    .map(|i| lat.site_material[j * nx + i] != ABSENT)
                    .collect()
            })
            .collect();
        let mut start = Vec::with_capacity(ny + 1);
        let mut spans = Vec::new();
        for j in 0..ny {
            start.push(spans.len() as u32);
            if j == 0 || j + 1 >= ny || nx < 3 {
                continue;
            }
            let rows = j.saturating_sub(HALO)..(j + HALO + 1).min(ny);
            let mut near = vec![false; nx];
            for row in &occupied[rows] {
                for (i, &o) in row.iter().enumerate() {
                    if o {
                        let lo = i.saturating_sub(HALO);
                        let hi = (i + HALO + 1).min(nx);
                        near[lo..hi].iter_mut().for_each(|x| *x = true);
                    }
                }
            }
            // Runs of active real columns 1..nx-1, as indices i = column - 1.
            let mut row_spans: Vec<(u32, u32)> = Vec::new();
            let mut c = 1;
            while c < nx - 1 {
                if !near[c] {
                    c += 1;
                    continue;
                }
                let a = c;
                while c < nx - 1 && near[c] {
                    c += 1;
                }
                let (a, b) = ((a - 1) as u32, (c - 1) as u32);
                match row_spans.last_mut() {
                    Some(last) if (a - last.1) as usize <= MERGE_GAP => last.1 = b,
                    _ => row_spans.push((a, b)),
                }
            }
            spans.extend(row_spans);
        }
        start.push(spans.len() as u32);
        RowSpans { start, spans }
    }

    /// The windows of row j (none for the padding rows).
    #[inline(always)]
    pub fn of(&self, j: usize) -> impl Iterator<Item = (usize, usize)> + '_ {
        self.spans[self.start[j] as usize..self.start[j + 1] as usize]
            .iter()
            .map(|&(a, b)| (a as usize, b as usize))
    }

    /// How many windows the rows have in all.
    pub fn windows(&self) -> usize {
        self.spans.len()
    }

    /// The index of row j's first window among all rows' (its windows follow it).
    #[inline(always)]
    pub fn first(&self, j: usize) -> usize {
        self.start[j] as usize
    }

    /// How many sites the sweep visits (for the benchmark and the tests).
    pub fn swept_sites(&self) -> usize {
        self.spans.iter().map(|&(a, b)| (b - a) as usize).sum()
    }

    /// Row ranges of `n` chunks (at most one per real row) with about the same number of swept
    /// sites each: a ring's rows through its hole are light, its crown and invert heavy.
    pub fn balanced_chunks(&self, n: usize) -> Vec<(usize, usize)> {
        self.chunks_by_cost(n, |j| self.row_weight(j) as f64)
    }

    /// `bounds` re-cut so that the chunks take more nearly the same time, from the time `busy`
    /// each took (all > 0). A crack, a loaded face or a damage zone makes some rows slower than
    /// their sites say, which the first cut cannot know. The rows of a chunk are taken to cost
    /// its time per unit of `row_weight`, and each cut moves halfway to where that makes the
    /// chunks level: the slow rows may be a band inside the chunk, and a full move would
    /// overshoot and swing. A few re-cuts bring the threads level to about a row.
    pub fn rebalanced_chunks(
        &self,
        bounds: &[(usize, usize)],
        busy: &[f64],
    ) -> Vec<(usize, usize)> {
        let mut per_unit = vec![0.0; self.start.len() - 1];
        for (&(r0, r1), &t) in bounds.iter().zip(busy) {
            let units: usize = (r0..r1).map(|j| self.row_weight(j)).sum();
            per_unit[r0..r1].fill(t / units as f64);
        }
        let level = self.chunks_by_cost(bounds.len(), |j| per_unit[j] * self.row_weight(j) as f64);
        if level.len() != bounds.len() {
            return level;
        }
        // Halfway, rounded down: the cuts of two increasing sequences stay increasing, so every
        // chunk keeps a row.
        let mut r0 = bounds[0].0;
        bounds
            .iter()
            .zip(&level)
            .map(|(a, b)| {
                let r1 = (a.1 + b.1) / 2;
                let c = (r0, r1);
                r0 = r1;
                c
            })
            .collect()
    }

    /// One unit per row on top of its sites, so that empty rows are shared out too.
    fn row_weight(&self, j: usize) -> usize {
        1 + self.of(j).map(|(a, b)| b - a).sum::<usize>()
    }

    /// Row ranges of `n` chunks (at most one per real row) of about equal total `cost`.
    fn chunks_by_cost(&self, n: usize, cost: impl Fn(usize) -> f64) -> Vec<(usize, usize)> {
        let ny = self.start.len() - 1;
        let real_rows = ny.saturating_sub(2);
        let n = n.clamp(1, real_rows.max(1));
        let total: f64 = (1..ny - 1).map(&cost).sum();
        let mut bounds = Vec::with_capacity(n);
        let (mut r0, mut acc) = (1, 0.0);
        for j in 1..ny - 1 {
            acc += cost(j);
            let c = bounds.len();
            // Close chunk c once it holds its share, leaving a row for each chunk still to come
            // (and at the latest when only those rows are left).
            let rows_left = ny - 1 - (j + 1);
            let needed = n - c - 1;
            // (Relative slack for the rounding of a sum of measured costs; whole-number costs
            // of up to ~1e8 units cut exactly where an exact sum would.)
            let full = acc * n as f64 >= (c + 1) as f64 * total * (1.0 - 1e-9);
            if c + 1 < n && ((full && rows_left >= needed) || rows_left == needed) {
                bounds.push((r0, j + 1));
                r0 = j + 1;
            }
        }
        if r0 < ny - 1 {
            bounds.push((r0, ny - 1));
        }
        bounds
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spans(rows: &[&[(u32, u32)]]) -> RowSpans {
        // Padding rows first and last, as a lattice has them.
        let mut start = vec![0, 0];
        let mut all = Vec::new();
        for r in rows {
            all.extend_from_slice(r);
            start.push(all.len() as u32);
        }
        start.push(all.len() as u32);
        RowSpans { start, spans: all }
    }

    #[test]
    fn chunks_cover_every_real_row_once_with_similar_swept_sites() {
        // A ring-like profile: heavy rows at both ends, light ones between.
        let heavy: &[(u32, u32)] = &[(0, 100)];
        let light: &[(u32, u32)] = &[(0, 10), (90, 100)];
        let rows: Vec<&[(u32, u32)]> = (0..40)
            .map(|j| if !(8..32).contains(&j) { heavy } else { light })
            .collect();
        let s = spans(&rows);
        for n in 1..=6 {
            let b = s.balanced_chunks(n);
            assert_eq!(b.len(), n);
            assert_eq!(b[0].0, 1);
            assert_eq!(b[n - 1].1, 41);
            assert!(b.windows(2).all(|w| w[0].1 == w[1].0 && w[0].0 < w[0].1));
            let load = |&(a, c): &(usize, usize)| -> usize {
                (a..c)
                    .map(|j| 1 + s.of(j).map(|(x, y)| y - x).sum::<usize>())
                    .sum()
            };
            let loads: Vec<usize> = b.iter().map(load).collect();
            let (lo, hi) = (loads.iter().min().unwrap(), loads.iter().max().unwrap());
            // Rows are whole: a chunk is off its share by at most one heavy row.
            assert!(hi - lo <= 2 * 101, "{n} chunks: {loads:?}");
        }
        // More chunks than rows: one row each.
        assert_eq!(s.balanced_chunks(100).len(), 40);
    }

    #[test]
    fn rebalanced_chunks_move_rows_from_the_chunk_that_took_longer() {
        let row: &[(u32, u32)] = &[(0, 99)];
        let s = spans(&vec![row; 40]);
        let b = s.balanced_chunks(2);
        assert_eq!(b, vec![(1, 21), (21, 41)]);
        // The top chunk took three times as long per row: both are expected to take 2 of the 4
        // time units with the cut at row 28 (rows 21..28 to the bottom chunk); it moves halfway.
        assert_eq!(
            s.rebalanced_chunks(&b, &[1.0, 3.0]),
            vec![(1, 24), (24, 41)]
        );
        assert_eq!(s.rebalanced_chunks(&b, &[2.0, 2.0]), b);
    }

    #[test]
    fn rebalancing_from_measured_times_levels_chunks_with_a_slow_band_of_rows() {
        // Rows 30..36 (a damage band, say) cost six times the others; the first cut, by sites,
        // cannot know it.
        let row: &[(u32, u32)] = &[(0, 99)];
        let s = spans(&vec![row; 60]);
        let true_cost = |j: usize| if (30..36).contains(&j) { 6.0 } else { 1.0 };
        let busy = |b: &[(usize, usize)]| -> Vec<f64> {
            b.iter()
                .map(|&(r0, r1)| (r0..r1).map(true_cost).sum())
                .collect()
        };
        let spread = |t: &[f64]| {
            let max = t.iter().cloned().fold(0.0, f64::max);
            max / (t.iter().sum::<f64>() / t.len() as f64) - 1.0
        };
        for n in [2, 3, 4] {
            let mut b = s.balanced_chunks(n);
            let first = spread(&busy(&b));
            for _ in 0..6 {
                b = s.rebalanced_chunks(&b, &busy(&b));
            }
            let after = spread(&busy(&b));
            assert!(first > 0.2, "{n} chunks: {first}");
            // Whole rows: a chunk can be off its share by about one slow row.
            let slow_row = 6.0 / (90.0 / n as f64);
            assert!(after <= slow_row, "{n} chunks: {first} -> {after}, {b:?}");
        }
    }
}
