//! Chunks: the rows split into contiguous pieces, one per thread, and run on the workers.

use super::views::{ChunkMut, Scratch};
use super::RowSums;

pub(super) fn split_rows<'a, T>(
    mut v: &'a mut [T],
    bounds: &[(usize, usize)],
    nx: usize,
) -> Vec<&'a mut [T]> {
    let mut out = Vec::with_capacity(bounds.len());
    let mut at = 0;
    for &(r0, r1) in bounds {
        let (_, rest) = v.split_at_mut(r0 * nx - at);
        let (mine, rest) = rest.split_at_mut((r1 - r0) * nx);
        out.push(mine);
        v = rest;
        at = r1 * nx;
    }
    out
}

/// The arrays a step hands out to its chunks by rows; an empty one is not used by the sweep.
pub(super) struct Parts<'a> {
    pub(super) ux: &'a mut [f64],
    pub(super) uy: &'a mut [f64],
    pub(super) u_halo: &'a [Vec<f64>],
    pub(super) vx: &'a mut [f64],
    pub(super) vy: &'a mut [f64],
    pub(super) dmg: [&'a mut [f32]; 3],
    pub(super) rows: &'a mut [RowSums],
    pub(super) bcf: &'a mut [[f64; 2]],
    pub(super) scratch: &'a mut [Scratch],
}

/// Row slices of an array for the chunks, or empty ones where the array is empty.
pub(super) fn rows_or_empty<'a, T>(
    v: &'a mut [T],
    bounds: &[(usize, usize)],
    nx: usize,
) -> Vec<&'a mut [T]> {
    if v.is_empty() {
        bounds.iter().map(|_| <&mut [T]>::default()).collect()
    } else {
        split_rows(v, bounds, nx)
    }
}

pub(super) fn chunk_work<'a>(
    bounds: &[(usize, usize)],
    nx: usize,
    slot_bounds: &[(usize, usize)],
    p: Parts<'a>,
) -> Vec<ChunkMut<'a>> {
    let mut ux = rows_or_empty(p.ux, bounds, nx).into_iter();
    let mut uy = rows_or_empty(p.uy, bounds, nx).into_iter();
    let mut vx = rows_or_empty(p.vx, bounds, nx).into_iter();
    let mut vy = rows_or_empty(p.vy, bounds, nx).into_iter();
    let [d0, d1, d2] = p.dmg;
    let mut d0 = rows_or_empty(d0, bounds, nx).into_iter();
    let mut d1 = rows_or_empty(d1, bounds, nx).into_iter();
    let mut d2 = rows_or_empty(d2, bounds, nx).into_iter();
    let mut rows = split_rows(p.rows, bounds, 1).into_iter();
    let mut bcf = rows_or_empty(p.bcf, slot_bounds, 1).into_iter();
    let mut scratch = p.scratch.iter_mut();
    bounds
        .iter()
        .enumerate()
        .map(|(c, &(r0, r1))| ChunkMut {
            r0,
            r1,
            u: [ux.next().unwrap(), uy.next().unwrap()],
            u_halo: &p.u_halo[c],
            vx: vx.next().unwrap(),
            vy: vy.next().unwrap(),
            dmg: [d0.next().unwrap(), d1.next().unwrap(), d2.next().unwrap()],
            bcf: bcf.next().unwrap(),
            slot0: slot_bounds[c].0,
            rows: rows.next().unwrap(),
            scratch: scratch.next().unwrap(),
        })
        .collect()
}

#[cfg(feature = "parallel")]
pub(super) type WorkersRef<'a> = Option<&'a crate::workers::Workers>;

#[cfg(not(feature = "parallel"))]
pub(super) type WorkersRef<'a> = Option<&'a ()>;

/// Runs `f` on every chunk: thread t takes chunks t, t + T, …; the chunks touch disjoint rows,
/// and each lock is taken by one thread only (it only makes the hand-over safe to write). Each
/// chunk's time is kept for `Stepper::rebalance`.
pub(super) fn run_chunks(
    workers: WorkersRef,
    work: &mut [ChunkMut],
    f: impl Fn(&mut ChunkMut) + Sync,
) {
    #[cfg(feature = "parallel")]
    if let Some(w) = workers {
        let cells: Vec<std::sync::Mutex<&mut ChunkMut>> =
            work.iter_mut().map(std::sync::Mutex::new).collect();
        let t_all = w.len() + 1;
        w.run(|t| {
            for cell in cells.iter().skip(t).step_by(t_all) {
                let mut c = cell.lock().unwrap_or_else(|e| e.into_inner());
                let t0 = std::time::Instant::now();
                f(&mut c);
                c.scratch.busy += t0.elapsed();
            }
        });
        return;
    }
    let _ = workers;
    work.iter_mut().for_each(f);
}
