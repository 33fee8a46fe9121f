//! The undamaged stiffness assembled once, in 2 × 2 blocks per particle pair (block compressed
//! rows), for solvers that multiply by it many times: the elastic start's conjugate gradients.
//! `StaticSolver::apply` recomputes every bond's shear map (about 14 particles per bond) on each
//! product; the assembled rows hold each particle's ~20 neighbours once, a fifth of the work.
//! Every row's product sums its blocks in column order: the same bits on every target.

use super::{StaticSolver, NONE};

pub(super) struct BlockRows {
    /// Row p's blocks are `start[p]..start[p + 1]`.
    start: Vec<u32>,
    col: Vec<u32>,
    /// Row-major [[K_xx, K_xy], [K_yx, K_yy]] of particle row p against particle `col`.
    blk: Vec<[f64; 4]>,
}

impl BlockRows {
    /// K(D) of `s` over all dofs (2p + axis) with the grounding spring on free dofs, as
    /// [`StaticSolver::apply`] multiplies by it.
    pub(super) fn assemble(s: &StaticSolver) -> BlockRows {
        let n = s.free_of.len() / 2;
        // Pattern: the particles that share a bond's shear map with each other.
        let mut cols: Vec<Vec<u32>> = vec![Vec::new(); n];
        for b in 0..s.bonds.len() {
            let set = &s.g_part[s.g_start[b] as usize..s.g_start[b + 1] as usize];
            for &p in set {
                cols[p as usize].extend_from_slice(set);
            }
        }
        let mut start = Vec::with_capacity(n + 1);
        let mut col = Vec::new();
        start.push(0u32);
        for c in &mut cols {
            c.sort_unstable();
            c.dedup();
            col.extend_from_slice(c);
            start.push(col.len() as u32);
        }
        drop(cols);
        let mut a = BlockRows {
            blk: vec![[0.0; 4]; col.len()],
            start,
            col,
        };
        let (mut dofs, mut gcol) = (Vec::new(), Vec::new());
        let dof_of = |fi: usize| s.free_dofs[fi] as usize;
        for b in 0..s.bonds.len() {
            s.bond_stiffness(b, &mut dofs, &mut gcol, |r, c, v| {
                let (dr, dc) = (dof_of(r), dof_of(c));
                a.add(dr, dc, v);
                if dr != dc {
                    a.add(dc, dr, v);
                }
            });
        }
        for (d, &fi) in s.free_of.iter().enumerate() {
            if fi != NONE {
                a.add(d, d, s.ground);
            }
        }
        a
    }

    fn add(&mut self, row: usize, col: usize, v: f64) {
        let (p, q) = (row / 2, col / 2);
        let r = self.start[p] as usize..self.start[p + 1] as usize;
        let e = r.start
            + self.col[r]
                .binary_search(&(q as u32))
                .expect("an entry outside the pattern");
        self.blk[e][2 * (row % 2) + col % 2] += v;
    }

    /// The diagonal.
    pub(super) fn diagonal(&self) -> Vec<f64> {
        let n = self.start.len() - 1;
        let mut d = vec![0.0; 2 * n];
        for p in 0..n {
            for e in self.start[p] as usize..self.start[p + 1] as usize {
                if self.col[e] as usize == p {
                    d[2 * p] = self.blk[e][0];
                    d[2 * p + 1] = self.blk[e][3];
                }
            }
        }
        d
    }

    /// y = K x.
    pub(super) fn apply(&self, x: &[f64], y: &mut [f64]) {
        // Pairs of dofs per particle: one bounds check per block instead of two.
        let (xs, _) = x.as_chunks::<2>();
        let (ys, _) = y.as_chunks_mut::<2>();
        for (w, yp) in self.start.windows(2).zip(ys) {
            let r = w[0] as usize..w[1] as usize;
            let (mut yx, mut yy) = (0.0, 0.0);
            for (&q, k) in self.col[r.clone()].iter().zip(&self.blk[r]) {
                let xq = xs[q as usize];
                yx += k[0] * xq[0] + k[1] * xq[1];
                yy += k[2] * xq[0] + k[3] * xq[1];
            }
            *yp = [yx, yy];
        }
    }
}
