//! Least-squares strain of a particle cluster (Eqs. 14–19).
//!
//! The cluster of particle i is i itself and the neighbours joined to it by a bond still in the
//! cluster. A linear field u = c + G x fitted over the cluster has gradient G = Σ_k w_k ⊗ (u_k − u_i),
//! with w_k = M⁻¹ (r_k − x̄), M = Σ (p − x̄)(p − x̄)ᵀ over the members and x̄ their centroid. On a
//! regular lattice the r_k are the six directions, so the weights depend only on which neighbours
//! are members: a 6-bit mask. All 64 weight sets are computed once (with nalgebra) and looked up.
//! A cluster too small to fit a plane (fewer than two non-collinear neighbours) has zero strain.

use crate::lattice::DIRS;
use nalgebra::{Matrix2, Vector2};

/// Per mask, per direction: the weight vector (w_x, w_y) for a unit lattice spacing.
#[derive(Clone, Debug)]
pub struct ClusterTable {
    pub w: [[[f64; 2]; 6]; 64],
}

impl ClusterTable {
    /// Weights for lattice spacing `d` (they scale as 1/d).
    pub fn new(d: f64) -> ClusterTable {
        let mut w = [[[0.0; 2]; 6]; 64];
        for (mask, wm) in w.iter_mut().enumerate() {
            let members: Vec<usize> = (0..6).filter(|k| mask & (1 << k) != 0).collect();
            let n = members.len() as f64 + 1.0;
            let mut c = Vector2::zeros();
            for &k in &members {
                c += Vector2::new(DIRS[k][0], DIRS[k][1]);
            }
            c /= n;
            // The particle itself contributes (0 − c)(0 − c)ᵀ.
            let mut m = c * c.transpose();
            for &k in &members {
                let r = Vector2::new(DIRS[k][0], DIRS[k][1]) - c;
                m += r * r.transpose();
            }
            // Collinear or too few members: M is (nearly) singular, no strain can be fitted.
            if m.determinant().abs() < 1e-9 {
                continue;
            }
            let minv: Matrix2<f64> = m.try_inverse().expect("non-singular");
            for &k in &members {
                let r = Vector2::new(DIRS[k][0], DIRS[k][1]) - c;
                let wk = minv * r / d;
                wm[k] = [wk[0], wk[1]];
            }
        }
        ClusterTable { w }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Any cluster that can fit a plane recovers a homogeneous strain exactly.
    #[test]
    fn homogeneous_gradient_is_recovered_by_every_fittable_cluster() {
        let d = 0.01;
        let t = ClusterTable::new(d);
        let g = [[1e-3, -2e-4], [3e-4, -5e-4]]; // du_a/dx_b
        for mask in 0..64usize {
            let wm = &t.w[mask];
            if wm.iter().all(|w| w[0] == 0.0 && w[1] == 0.0) {
                continue;
            }
            let mut fit = [[0.0; 2]; 2];
            for k in 0..6 {
                let r = [DIRS[k][0] * d, DIRS[k][1] * d];
                for a in 0..2 {
                    let du = g[a][0] * r[0] + g[a][1] * r[1];
                    fit[a][0] += wm[k][0] * du;
                    fit[a][1] += wm[k][1] * du;
                }
            }
            for a in 0..2 {
                for b in 0..2 {
                    assert!((fit[a][b] - g[a][b]).abs() < 1e-12, "mask {mask:06b}");
                }
            }
        }
        // The full hexagon: w_k = n_k / (3 D).
        let full = &t.w[63];
        assert!((full[1][0] - 0.5 / (3.0 * d)).abs() < 1e-9);
    }
}
