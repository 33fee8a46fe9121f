//! Least-squares strain of a particle cluster (Eqs. 14–19).
//!
//! The cluster of particle i is i itself and the neighbours joined to it by a bond still in the
//! cluster. A linear field u = c + G x fitted over the cluster has gradient G = Σ_k w_k ⊗ (u_k − u_i),
//! with w_k = M⁻¹ (r_k − x̄), M = Σ (p − x̄)(p − x̄)ᵀ over the members and x̄ their centroid. On a
//! regular lattice the r_k are the six directions, so the weights depend only on which neighbours
//! are members: a 6-bit mask. All 64 weight sets are computed once (with nalgebra) and looked up.
//! A cluster too small to fit a plane (fewer than two non-collinear neighbours), or with two
//! members or fewer, has zero strain; between three members' weight and two it fades out.

use crate::lattice::DIRS;
use nalgebra::{Matrix2, Vector2};

/// Per mask, per direction: the weight vector (w_x, w_y) for a unit lattice spacing.
#[derive(Clone, Debug)]
pub struct ClusterTable {
    pub w: [[[f64; 2]; 6]; 64],
}

/// Mask bit of a site whose cluster has a member of fractional weight: its weights are not the
/// table's but computed for it and kept in [`CustomWeights`].
pub const CUSTOM: u8 = 1 << 6;

/// The weights of one cluster, per direction.
pub type Weights = [[f64; 2]; 6];

/// How much a bond still counts in its ends' clusters, by its damage: 1 below `lo`, 0 from `hi` on,
/// linear between. `lo == hi` is a sharp exit at that damage.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fade {
    pub lo: f64,
    pub hi: f64,
}

impl Fade {
    /// The band of width `width` centred on `exit`, cut to [0, 1] so that a fully broken bond is
    /// never a member (sharp for `width` = 0).
    pub fn new(exit: f64, width: f64) -> Fade {
        Fade {
            lo: (exit - 0.5 * width).max(0.0),
            hi: (exit + 0.5 * width).min(1.0),
        }
    }

    /// Continuous in the damage: a weight that moved in steps (tried: 1/32 and 1/256 of the
    /// exit) made each step a small impact, and the adaptive loading braked on their noise (the
    /// D = 10 mm beam took 2.5× the steps and its largest load gap rose 0.8% → 2%). So every
    /// damage increase inside the band refits both ends' clusters.
    #[inline]
    pub fn weight(&self, damage: f32) -> f64 {
        let d = damage as f64;
        if d < self.lo {
            1.0
        } else if d >= self.hi {
            0.0
        } else {
            (self.hi - d) / (self.hi - self.lo)
        }
    }
}

/// The weights of a cluster whose neighbour k counts with `c[k]` (0 = not a member) and the
/// particle itself with 1, for lattice spacing `d`: the weighted least-squares fit of a linear
/// field, scaled by min(1, Σc − 2) (see below). Zero when the members cannot fit a plane or weigh
/// two or less.
pub fn cluster_weights(c: &[f64; 6], d: f64) -> Weights {
    let mut w = [[0.0; 2]; 6];
    let members = || (0..6).filter(|&k| c[k] > 0.0);
    let mut n = 1.0;
    let mut centre = Vector2::zeros();
    for k in members() {
        n += c[k];
        centre += c[k] * Vector2::new(DIRS[k][0], DIRS[k][1]);
    }
    centre /= n;
    // The particle itself contributes (0 − c)(0 − c)ᵀ.
    let mut m = centre * centre.transpose();
    for k in members() {
        let r = Vector2::new(DIRS[k][0], DIRS[k][1]) - centre;
        m += c[k] * (r * r.transpose());
    }
    // Collinear or too few members: M is (nearly) singular, no strain can be fitted.
    if m.determinant().abs() < 1e-9 {
        return w;
    }
    // A particle held by two bonds or fewer is barely part of the solid: the exact fit of its
    // three-particle triangle reads the hinge it sits in as a large strain, and the shear springs
    // of its intact bonds took it up. Traced in the lining test (D = 100 mm): as a crack isolated
    // a particle, the refits of its cluster raised the shear energy of one intact bond 43 → 196 J
    // in a step, created 2.9 kJ in all (46% of the work put in) and set off the reaction spikes
    // that read as the run's peak. So the fit counts in full from three members' weight on and
    // fades out linearly as that weight falls to two.
    let embed = (n - 3.0).clamp(0.0, 1.0);
    if embed == 0.0 {
        return w;
    }
    let minv: Matrix2<f64> = m.try_inverse().expect("non-singular");
    for k in members() {
        let r = Vector2::new(DIRS[k][0], DIRS[k][1]) - centre;
        let wk = (embed * c[k]) * (minv * r) / d;
        w[k] = [wk[0], wk[1]];
    }
    w
}

impl ClusterTable {
    /// Weights for lattice spacing `d` (they scale as 1/d).
    pub fn new(d: f64) -> ClusterTable {
        let mut w = [[[0.0; 2]; 6]; 64];
        for (mask, wm) in w.iter_mut().enumerate() {
            let c: [f64; 6] = std::array::from_fn(|k| ((mask >> k) & 1) as f64);
            *wm = cluster_weights(&c, d);
        }
        ClusterTable { w }
    }
}

/// Walks [`CustomWeights`] forward; the sites asked for must not decrease.
pub struct CustomCursor<'a> {
    sites: &'a [u32],
    w: &'a [Weights],
    pos: usize,
}

impl<'a> CustomCursor<'a> {
    pub fn get(&mut self, site: usize) -> &'a Weights {
        while (self.sites[self.pos] as usize) < site {
            self.pos += 1;
        }
        debug_assert_eq!(self.sites[self.pos] as usize, site, "site flagged CUSTOM");
        &self.w[self.pos]
    }
}

/// The weights of the sites flagged [`CUSTOM`], sorted by site.
#[derive(Clone, Debug, Default)]
pub struct CustomWeights {
    sites: Vec<u32>,
    w: Vec<Weights>,
}

impl CustomWeights {
    pub fn set(&mut self, site: usize, w: Option<Weights>) {
        let s = site as u32;
        match (self.sites.binary_search(&s), w) {
            (Ok(i), Some(w)) => self.w[i] = w,
            (Ok(i), None) => {
                self.sites.remove(i);
                self.w.remove(i);
            }
            (Err(i), Some(w)) => {
                self.sites.insert(i, s);
                self.w.insert(i, w);
            }
            (Err(_), None) => {}
        }
    }

    /// A cursor for lookups in increasing site order from `from` on: a walk instead of a search.
    pub fn cursor(&self, from: usize) -> CustomCursor<'_> {
        CustomCursor {
            sites: &self.sites,
            w: &self.w,
            pos: self.sites.partition_point(|&s| (s as usize) < from),
        }
    }

    pub fn len(&self) -> usize {
        self.sites.len()
    }

    pub fn is_empty(&self) -> bool {
        self.sites.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The weights `w` fit the homogeneous gradient below exactly from the six neighbours.
    fn assert_recovers(w: &Weights, d: f64, what: &str) {
        let g = [[1e-3, -2e-4], [3e-4, -5e-4]]; // du_a/dx_b
        let mut fit = [[0.0; 2]; 2];
        for k in 0..6 {
            let r = [DIRS[k][0] * d, DIRS[k][1] * d];
            for a in 0..2 {
                let du = g[a][0] * r[0] + g[a][1] * r[1];
                fit[a][0] += w[k][0] * du;
                fit[a][1] += w[k][1] * du;
            }
        }
        for a in 0..2 {
            for b in 0..2 {
                assert!((fit[a][b] - g[a][b]).abs() < 1e-12, "{what}");
            }
        }
    }

    /// Any cluster of three members or more that can fit a plane recovers a homogeneous strain
    /// exactly; one of two members has none.
    #[test]
    fn homogeneous_gradient_is_recovered_by_every_fittable_cluster_of_three_or_more() {
        let d = 0.01;
        let t = ClusterTable::new(d);
        let mut fitted = 0;
        for mask in 0..64usize {
            let wm = &t.w[mask];
            let zero = wm.iter().all(|w| w[0] == 0.0 && w[1] == 0.0);
            if mask.count_ones() <= 2 {
                assert!(zero, "mask {mask:06b} has two members or fewer");
                continue;
            }
            if zero {
                // Three or more on one line cannot be: a line holds only two neighbours.
                panic!("mask {mask:06b} cannot fit");
            }
            assert_recovers(wm, d, &format!("mask {mask:06b}"));
            fitted += 1;
        }
        assert_eq!(fitted, 64 - 1 - 6 - 15);
        // The full hexagon: w_k = n_k / (3 D).
        let full = &t.w[63];
        assert!((full[1][0] - 0.5 / (3.0 * d)).abs() < 1e-9);
    }

    /// A fractional member still leaves a fit that is exact for a homogeneous gradient, and its
    /// weights go continuously from the cluster with it to the cluster without it.
    #[test]
    fn fading_member_moves_the_weights_continuously_between_the_two_clusters() {
        let d = 0.01;
        let t = ClusterTable::new(d);
        // Full hexagon losing neighbour 1; a face site (mask 0b001111) losing neighbour 2.
        for (mask, k) in [(63usize, 1usize), (0b001111, 2), (0b110111, 4)] {
            for c_k in [0.999, 0.7, 0.3, 1e-3] {
                let mut c: [f64; 6] = std::array::from_fn(|m| ((mask >> m) & 1) as f64);
                c[k] = c_k;
                let w = cluster_weights(&c, d);
                assert_recovers(&w, d, &format!("mask {mask:06b} c {c_k}"));
            }
            let near = |c_k: f64, other: &Weights| {
                let mut c: [f64; 6] = std::array::from_fn(|m| ((mask >> m) & 1) as f64);
                c[k] = c_k;
                let w = cluster_weights(&c, d);
                (0..6)
                    .flat_map(|m| (0..2).map(move |a| (m, a)))
                    .map(|(m, a)| (w[m][a] - other[m][a]).abs())
                    .fold(0.0, f64::max)
            };
            let with = &t.w[mask];
            let without = &t.w[mask & !(1 << k)];
            let scale = 1.0 / d;
            assert!(near(1.0, with) == 0.0, "c = 1 is the table's cluster");
            assert!(near(1.0 - 1e-6, with) < 1e-5 * scale);
            assert!(near(1e-6, without) < 1e-5 * scale, "mask {mask:06b}");
        }
    }

    /// A particle losing its third member (two adjacent ones stay) loses its strain with it,
    /// continuously: exact fits while the members weigh three or more, then scaled by Σc − 2.
    #[test]
    fn a_particle_left_with_two_members_fades_its_strain_out_continuously() {
        let d = 0.01;
        let size = |c2: f64| {
            let w = cluster_weights(&[1.0, 1.0, c2, 0.0, 0.0, 0.0], d);
            w.iter()
                .flatten()
                .map(|v| (v * d).abs())
                .fold(0.0, f64::max)
        };
        let full = size(1.0);
        assert_recovers(
            &cluster_weights(&[1.0, 1.0, 1.0, 0.0, 0.0, 0.0], d),
            d,
            "three",
        );
        let mut last = full;
        for c2 in [0.8, 0.5, 0.2, 1e-2, 1e-4] {
            let s = size(c2);
            assert!(s < last, "c = {c2}: {s} after {last}");
            last = s;
        }
        assert!(
            last < 1e-3 * full,
            "c = 1e-4 still weighs {last} against {full}"
        );
        assert_eq!(size(0.0), 0.0);
    }

    #[test]
    fn fade_weight_is_one_below_the_band_zero_above_and_linear_inside() {
        let f = Fade::new(0.5, 0.3);
        assert_eq!(f.weight(0.0), 1.0);
        assert_eq!(f.weight(0.3), 1.0);
        assert!((f.weight(0.5) - 0.5).abs() < 1e-6);
        assert!(f.weight(0.6499) > 0.0 && f.weight(0.6499) < 1e-3);
        assert!(f.weight(0.3501) < 1.0);
        // Monotone in the damage.
        let mut last = 1.0;
        for i in 0..=1000 {
            let w = f.weight(i as f32 / 1000.0);
            assert!(w <= last);
            last = w;
        }
        assert_eq!(f.weight(0.7), 0.0);
        assert_eq!(f.weight(1.0), 0.0);
        let sharp = Fade::new(0.5, 0.0);
        assert_eq!(sharp.weight(0.499), 1.0);
        assert_eq!(sharp.weight(0.5), 0.0);
    }
}
