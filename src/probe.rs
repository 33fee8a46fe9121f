//! Probes: what a lab would measure on the specimen — support reactions, load-point displacement,
//! CMOD (Eq. 38), strain gauges, boundary stresses — and where the lining cracks.

use crate::lattice::Lattice;

/// A pair of particles whose relative displacement along `axis` over their distance is a strain
/// (or, with `base_m` = 1, an opening such as the CMOD).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pair {
    pub a: usize,
    pub b: usize,
    pub axis: usize,
    pub base_m: f64,
}

impl Pair {
    /// From the particles' displacements (either lattice's, indexed as `a` and `b` are).
    pub fn value(&self, ux: &[f64], uy: &[f64]) -> f64 {
        let u = if self.axis == 0 { ux } else { uy };
        (u[self.b] - u[self.a]) / self.base_m
    }
}

/// A set of boundary-condition slots whose summed internal force along `axis`, times `sign`, is a
/// positive load.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SlotSet {
    pub slots: Vec<usize>,
    pub axis: usize,
    pub sign: f64,
}

impl SlotSet {
    pub fn force(&self, bc_force: &[[f64; 2]]) -> f64 {
        let mut f = 0.0;
        for &s in &self.slots {
            f += bc_force[s][self.axis];
        }
        self.sign * f
    }

    /// Mean displacement of the set's particles along its axis, times the sign; `particle`
    /// gives a slot's particle.
    pub fn displacement(&self, particle: impl Fn(usize) -> usize, ux: &[f64], uy: &[f64]) -> f64 {
        if self.slots.is_empty() {
            return 0.0;
        }
        let u = if self.axis == 0 { ux } else { uy };
        let sum: f64 = self.slots.iter().map(|&k| u[particle(k)]).sum();
        -self.sign * sum / self.slots.len() as f64
    }
}

/// Where cracks in a ring are: four sectors around the centre.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Location {
    Top,
    Left,
    Bottom,
    Right,
}

impl Location {
    pub fn of_angle(deg: f64) -> Location {
        let a = deg.rem_euclid(360.0);
        if (45.0..135.0).contains(&a) {
            Location::Top
        } else if (135.0..225.0).contains(&a) {
            Location::Left
        } else if (225.0..315.0).contains(&a) {
            Location::Bottom
        } else {
            Location::Right
        }
    }
    pub fn index(self) -> usize {
        self as usize
    }
    pub fn name(self) -> &'static str {
        match self {
            Location::Top => "top",
            Location::Left => "left",
            Location::Bottom => "bottom",
            Location::Right => "right",
        }
    }
}

/// Tracks broken lining bonds by sector and by (angular bin, radial layer), for crack events and
/// through-thickness cracks (hinges).
#[derive(Clone, Debug)]
pub struct RingWatch {
    pub centre: [f64; 2],
    pub r_in: f64,
    pub r_out: f64,
    /// Material index of the lining.
    pub material: u8,
    pub sector_broken: [usize; 4],
    /// A crack event fires when a sector has this many broken bonds.
    pub threshold: usize,
    pub bins: usize,
    pub layers: usize,
    pub hit: Vec<u64>,
    /// The specimen's x axis against the lattice's (rad): angles are read in the specimen's frame.
    pub orientation_rad: f64,
}

impl RingWatch {
    pub fn new(centre: [f64; 2], r_in: f64, r_out: f64, material: u8, d: f64) -> RingWatch {
        let thick = r_out - r_in;
        let layers = ((thick / d).round() as usize).clamp(1, 64);
        let r_mid = 0.5 * (r_in + r_out);
        let bins = ((2.0 * std::f64::consts::PI * r_mid / (2.0 * d)) as usize).max(8);
        RingWatch {
            centre,
            r_in,
            r_out,
            material,
            sector_broken: [0; 4],
            threshold: ((0.3 * thick / d).round() as usize).max(2),
            bins,
            layers,
            hit: vec![0; bins],
            orientation_rad: 0.0,
        }
    }

    /// Record a broken bond between sites s and t; returns the sector if this bond made the
    /// sector reach the crack threshold.
    pub fn record(&mut self, lat: &Lattice, s: usize, t: usize) -> Option<Location> {
        let lining = [lat.site_material[s], lat.site_material[t]].contains(&self.material);
        self.record_between(lat.position(s), lat.position(t), lining)
    }

    /// Record a broken bond from `a` to `b` (either lattice), `lining` if one of its ends is the
    /// lining's material; as `record`.
    pub fn record_between(&mut self, a: [f64; 2], b: [f64; 2], lining: bool) -> Option<Location> {
        if !lining {
            return None;
        }
        let m = [
            (a[0] + b[0]) / 2.0 - self.centre[0],
            (a[1] + b[1]) / 2.0 - self.centre[1],
        ];
        let r = (m[0] * m[0] + m[1] * m[1]).sqrt();
        let ang = (libm::atan2(m[1], m[0]) - self.orientation_rad).to_degrees();
        let loc = Location::of_angle(ang);
        let bin =
            (((ang.rem_euclid(360.0)) / 360.0 * self.bins as f64) as usize).min(self.bins - 1);
        let layer = (((r - self.r_in) / (self.r_out - self.r_in) * self.layers as f64)
            .floor()
            .max(0.0) as usize)
            .min(self.layers - 1);
        self.hit[bin] |= 1 << layer;
        self.sector_broken[loc.index()] += 1;
        (self.sector_broken[loc.index()] == self.threshold).then_some(loc)
    }

    /// Number of through-thickness cracks: runs of neighbouring angular bins that together have a
    /// broken bond in every radial layer. A ring with four of them is a mechanism.
    pub fn hinges(&self) -> usize {
        self.cracks_through(self.layers)
    }

    /// Number of cracks through at least `share` of the thickness: runs of neighbouring angular
    /// bins that together have broken bonds in at least ⌈share × layers⌉ radial layers (any of
    /// them: a crack may start from either face).
    pub fn cracks_deeper_than(&self, share: f64) -> usize {
        let need = ((share * self.layers as f64 - 1e-9).ceil() as usize).clamp(1, self.layers);
        self.cracks_through(need)
    }

    fn cracks_through(&self, need: usize) -> usize {
        let full = if self.layers >= 64 {
            u64::MAX
        } else {
            (1u64 << self.layers) - 1
        };
        let n = self.bins;
        // A crack may zig-zag: take each bin together with its two neighbours.
        let through: Vec<bool> = (0..n)
            .map(|i| {
                let w = (self.hit[(i + n - 1) % n] | self.hit[i] | self.hit[(i + 1) % n]) & full;
                w.count_ones() as usize >= need && self.hit[i] != 0
            })
            .collect();
        if through.iter().all(|&t| t) {
            return 4;
        }
        let mut runs = 0;
        for i in 0..n {
            if through[i] && !through[(i + n - 1) % n] {
                runs += 1;
            }
        }
        runs
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A ring of 6 layers and 40 bins with `cracks` given as (bin, layers hit from the inner face).
    fn ring_with(cracks: &[(usize, usize)]) -> RingWatch {
        let mut r = RingWatch::new([0.0, 0.0], 2.7, 3.0, 0, 0.05);
        assert_eq!(r.layers, 6);
        r.bins = 40;
        r.hit = vec![0; 40];
        for &(bin, depth) in cracks {
            r.hit[bin] = (1u64 << depth) - 1;
        }
        r
    }

    #[test]
    fn a_crack_counts_as_a_hinge_at_half_depth_and_through_only_when_it_crosses_every_layer() {
        let r = ring_with(&[(0, 6), (10, 3), (20, 2), (30, 5)]);
        assert_eq!(r.hinges(), 1);
        assert_eq!(r.cracks_deeper_than(0.5), 3);
        assert_eq!(r.cracks_deeper_than(1.0), 1);
        assert_eq!(r.cracks_deeper_than(0.3), 4);
    }

    #[test]
    fn a_crack_zig_zagging_over_neighbouring_bins_counts_once() {
        // Layers 0–2 in bin 5, 3–5 in bin 6: together through, one crack.
        let mut r = ring_with(&[]);
        r.hit[5] = 0b000111;
        r.hit[6] = 0b111000;
        assert_eq!(r.hinges(), 1);
        assert_eq!(r.cracks_deeper_than(0.5), 1);
    }
}
