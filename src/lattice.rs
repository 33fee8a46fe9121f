//! The regular triangular lattice, stored as a padded row-major grid.
//!
//! Site (i, j) sits at x = x0 + i·D + (j odd)·D/2, y = y0 + j·h with h = (√3/2) D. A one-site ghost
//! border (never present) lets the step read neighbours without bounds checks. Every site owns its
//! three "forward" bonds E (0°), NE (60°), NW (120°); the other three directions are owned by the
//! neighbour. A regular lattice has only these directions, so no bond geometry is stored.

use crate::geometry::Geometry;

/// Unit vectors of the six neighbour directions: E, NE, NW, W, SW, SE.
pub const DIRS: [[f64; 2]; 6] = [
    [1.0, 0.0],
    [0.5, 0.866_025_403_784_438_6],
    [-0.5, 0.866_025_403_784_438_6],
    [-1.0, 0.0],
    [-0.5, -0.866_025_403_784_438_6],
    [0.5, -0.866_025_403_784_438_6],
];

/// Marks an absent site in `site_material`.
pub const ABSENT: u8 = u8::MAX;

#[derive(Clone, Debug)]
pub struct Lattice {
    /// Particle size D (m).
    pub d: f64,
    /// Row spacing (√3/2) D (m).
    pub h: f64,
    /// Padded grid width and height (sites).
    pub nx: usize,
    pub ny: usize,
    /// Position of padded site (0, 0) (m).
    pub x0: f64,
    pub y0: f64,
    /// Material index per site, `ABSENT` where there is no particle.
    pub site_material: Vec<u8>,
    /// Bits 0..3: the site's E, NE, NW bond exists.
    pub bond_present: Vec<u8>,
}

impl Lattice {
    /// Fill the bounding box [xmin, xmax] × [ymin, ymax] with a lattice, keeping sites inside the
    /// geometry's solids and bonds that do not cross a cut-out. The grid is centred in the box.
    pub fn build(geom: &Geometry, d: f64, bbox: [f64; 4]) -> Lattice {
        let h = d * 3f64.sqrt() / 2.0;
        let [xmin, ymin, xmax, ymax] = bbox;
        // Real sites: each particle stands for a D × h cell, so the box holds about W/D × H/h of them.
        let ncols = (((xmax - xmin) / d).round() as usize).max(1);
        let nrows = (((ymax - ymin) / h).round() as usize).max(1);
        let nx = ncols + 2;
        let ny = nrows + 2;
        // Centre the real sites: even rows span [first, first + (ncols-1) d], odd rows shifted by D/2.
        let span_x = (ncols as f64 - 1.0) * d + d / 2.0;
        let first_x = xmin + ((xmax - xmin) - span_x) / 2.0;
        let span_y = (nrows as f64 - 1.0) * h;
        let first_y = ymin + ((ymax - ymin) - span_y) / 2.0;
        // Even padded rows start at `first_x` (site 1); odd rows sit D/2 further right.
        let x0 = first_x - d;
        let y0 = first_y - h;
        let mut lat = Lattice {
            d,
            h,
            nx,
            ny,
            x0,
            y0,
            site_material: vec![ABSENT; nx * ny],
            bond_present: vec![0; nx * ny],
        };
        for j in 1..ny - 1 {
            for i in 1..nx - 1 {
                let [x, y] = lat.position(j * nx + i);
                if let Some(m) = geom.material_at(x, y) {
                    lat.site_material[j * nx + i] = m;
                }
            }
        }
        for s in 0..nx * ny {
            if lat.site_material[s] == ABSENT {
                continue;
            }
            let a = lat.position(s);
            let mut bits = 0u8;
            for k in 0..3 {
                let t = lat.neighbour(s, k);
                if lat.site_material[t] == ABSENT {
                    continue;
                }
                if !geom.bond_cut(a, lat.position(t)) {
                    bits |= 1 << k;
                }
            }
            lat.bond_present[s] = bits;
        }
        lat
    }

    pub fn sites(&self) -> usize {
        self.nx * self.ny
    }

    pub fn is_present(&self, s: usize) -> bool {
        self.site_material[s] != ABSENT
    }

    /// Reference position (m) of site s.
    pub fn position(&self, s: usize) -> [f64; 2] {
        let (i, j) = (s % self.nx, s / self.nx);
        [
            self.x0 + i as f64 * self.d + if j % 2 == 1 { self.d / 2.0 } else { 0.0 },
            self.y0 + j as f64 * self.h,
        ]
    }

    /// Linear-index offset of the neighbour in direction k for a site in a row of parity `odd`.
    #[inline(always)]
    pub fn offsets(nx: usize, odd: bool) -> [isize; 6] {
        let n = nx as isize;
        if odd {
            [1, n + 1, n, -1, -n, -n + 1]
        } else {
            [1, n, n - 1, -1, -n - 1, -n]
        }
    }

    /// Neighbour site of s in direction k (valid for non-ghost sites).
    pub fn neighbour(&self, s: usize, k: usize) -> usize {
        let odd = (s / self.nx) % 2 == 1;
        (s as isize + Self::offsets(self.nx, odd)[k]) as usize
    }

    /// Does the bond of site s in direction k (0..6) exist?
    pub fn has_bond(&self, s: usize, k: usize) -> bool {
        if k < 3 {
            self.bond_present[s] & (1 << k) != 0
        } else {
            let t = self.neighbour(s, k);
            self.bond_present[t] & (1 << (k - 3)) != 0
        }
    }

    /// Index of the bond (owner site, direction 0..3) in the bond arrays: `dir · sites + owner`.
    pub fn bond_index(&self, s: usize, k: usize) -> usize {
        if k < 3 {
            k * self.sites() + s
        } else {
            (k - 3) * self.sites() + self.neighbour(s, k)
        }
    }

    /// Present sites in site order: the particles' compact numbering.
    pub fn particles(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.sites()).filter(|&s| self.is_present(s))
    }

    /// Existing bonds in canonical order (owner site, then direction E, NE, NW), as (bond index,
    /// owner, direction): the order of frames and exports.
    pub fn bonds(&self) -> Vec<(usize, usize, usize)> {
        let ns = self.sites();
        let mut v = Vec::new();
        for s in 0..ns {
            let bits = self.bond_present[s];
            for k in 0..3 {
                if bits & (1 << k) != 0 {
                    v.push((k * ns + s, s, k));
                }
            }
        }
        v
    }

    pub fn count_particles(&self) -> usize {
        self.site_material.iter().filter(|&&m| m != ABSENT).count()
    }

    pub fn count_bonds(&self) -> usize {
        self.bond_present
            .iter()
            .map(|b| b.count_ones() as usize)
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{Region, Shape};

    fn block(w: f64, h: f64) -> Geometry {
        Geometry {
            regions: vec![Region::solid(
                Shape::Rect {
                    x0: 0.0,
                    y0: 0.0,
                    x1: w,
                    y1: h,
                },
                0,
            )],
        }
    }

    #[test]
    fn neighbours_are_one_spacing_away_in_their_direction() {
        let lat = Lattice::build(&block(0.1, 0.1), 0.01, [0.0, 0.0, 0.1, 0.1]);
        for s in lat.particles() {
            let p = lat.position(s);
            for (k, dir) in DIRS.iter().enumerate() {
                let q = lat.position(lat.neighbour(s, k));
                assert!((q[0] - p[0] - dir[0] * lat.d).abs() < 1e-12);
                assert!((q[1] - p[1] - dir[1] * lat.d).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn interior_sites_have_six_bonds_and_all_sit_inside() {
        let lat = Lattice::build(&block(0.1, 0.1), 0.01, [0.0, 0.0, 0.1, 0.1]);
        let mut six = 0;
        for s in lat.particles() {
            let p = lat.position(s);
            assert!(p[0] > 0.0 && p[0] < 0.1 && p[1] > 0.0 && p[1] < 0.1);
            if (0..6).all(|k| lat.has_bond(s, k)) {
                six += 1;
            }
        }
        assert!(six > lat.count_particles() / 2);
        // 3 bonds per particle in the bulk, fewer on the faces.
        assert!(lat.count_bonds() < 3 * lat.count_particles());
    }

    #[test]
    fn a_line_notch_removes_the_bonds_through_it() {
        let mut g = block(0.1, 0.05);
        g.regions.push(Region::cut(Shape::Rect {
            x0: 0.05,
            y0: 0.0,
            x1: 0.05,
            y1: 0.02,
        }));
        let lat = Lattice::build(&g, 0.01, [0.0, 0.0, 0.1, 0.05]);
        for (_, s, k) in lat.bonds() {
            let a = lat.position(s);
            let b = lat.position(lat.neighbour(s, k));
            let crosses = (a[0] - 0.05) * (b[0] - 0.05) < 0.0 && a[1].min(b[1]) < 0.02;
            assert!(!crosses, "bond {a:?}-{b:?} crosses the notch");
        }
    }
}
