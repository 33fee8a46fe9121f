//! The bonds' side of the static solver: their deformation at given displacements, the energy's
//! gradient, the secant stiffness's action and blocks, and the shear spring's linear map from
//! the cluster strains (refitted as damage takes bonds out of clusters).

use super::{e_block, StaticSolver, NONE};
use crate::cluster::cluster_weights;
use crate::kernel::{bond_energy, closed_keeps, normal_part, KClass};
use crate::lattice::DIRS;

impl StaticSolver {
    pub(super) fn refit(&mut self, p: usize) {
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
    pub(super) fn shear_map(&mut self, b: usize) {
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
    pub(super) fn us_of(&self, b: usize, x: &[f64]) -> [f64; 2] {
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
    pub(super) fn scatter_shear(&self, b: usize, t: [f64; 2], y: &mut [f64]) {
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
    pub(super) fn apply(&self, x: &[f64], y: &mut [f64]) {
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
    pub(super) fn keeps(&self, b: usize, c: &KClass) -> (f64, f64) {
        let keep = 1.0 - self.trial[b] as f64;
        closed_keeps(c, keep, self.un[b], self.us2[b]).unwrap_or((keep, keep))
    }

    /// y += K_b(D) x for bond b (first-order normal term).
    #[inline]
    pub(super) fn apply_bond(&self, b: usize, x: &[f64], y: &mut [f64]) {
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
    pub(super) fn deform_bond(&mut self, b: usize) {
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
    pub(super) fn deform(&mut self) {
        for b in 0..self.bonds.len() {
            self.deform_bond(b);
        }
    }

    /// Bond b's part of ∂Φ/∂u into g (its deformation stored on the way); returns its energy.
    #[inline]
    pub(super) fn gradient_bond(&mut self, b: usize, g: &mut [f64]) -> f64 {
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
    pub(super) fn gradient(&mut self) -> f64 {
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
    pub(super) fn bond_stiffness(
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
}
