//! Seeded heterogeneity: Weibull-distributed bond strength (Eqs. 36–37) and random aggregates.
//!
//! Random numbers come from ChaCha8 (a portable stream) turned into doubles by bit arithmetic, and
//! the Weibull inverse uses libm's pure-Rust log/pow, so native and WASM builds draw the same values.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A reproducible stream of uniform doubles in [0, 1).
pub struct Uniform {
    rng: ChaCha8Rng,
}

impl Uniform {
    /// Independent streams for the same seed are told apart by `stream`.
    pub fn new(seed: u64, stream: u64) -> Uniform {
        let mut key = [0u8; 32];
        key[..8].copy_from_slice(&seed.to_le_bytes());
        key[8..16].copy_from_slice(&stream.to_le_bytes());
        key[16..24].copy_from_slice(b"dlsm-lab");
        Uniform {
            rng: ChaCha8Rng::from_seed(key),
        }
    }

    pub fn next_f64(&mut self) -> f64 {
        (self.rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// ζ of the one-parameter Weibull distribution f(ζ) = m ζ^(m−1) exp(−ζ^m) by inversion.
pub fn weibull(u: f64, m: f64) -> f64 {
    let z = libm::pow(-libm::log(1.0 - u), 1.0 / m);
    z.max(1e-6)
}

/// Non-overlapping circles of diameter `diameter` placed at random inside `inside` until the
/// covered area reaches `fraction` of `area` (random sequential addition, bounded attempts).
pub fn place_aggregates(
    seed: u64,
    bbox: [f64; 4],
    area: f64,
    diameter: f64,
    fraction: f64,
    inside: impl Fn(f64, f64, f64) -> bool,
) -> Vec<[f64; 2]> {
    let mut u = Uniform::new(seed, 2);
    let r = diameter / 2.0;
    let target = fraction * area;
    let one = std::f64::consts::PI * r * r;
    let mut centres: Vec<[f64; 2]> = Vec::new();
    let mut attempts = 0usize;
    let max_attempts = 200 * ((target / one) as usize + 10);
    // A coarse grid of cells of the diameter's size makes the overlap check local.
    let cell = diameter;
    let ncx = (((bbox[2] - bbox[0]) / cell).ceil() as usize).max(1);
    let ncy = (((bbox[3] - bbox[1]) / cell).ceil() as usize).max(1);
    let mut grid: Vec<Vec<usize>> = vec![Vec::new(); ncx * ncy];
    while (centres.len() as f64) * one < target && attempts < max_attempts {
        attempts += 1;
        let x = bbox[0] + r + u.next_f64() * (bbox[2] - bbox[0] - 2.0 * r);
        let y = bbox[1] + r + u.next_f64() * (bbox[3] - bbox[1] - 2.0 * r);
        if !inside(x, y, r) {
            continue;
        }
        let cx = (((x - bbox[0]) / cell) as usize).min(ncx - 1);
        let cy = (((y - bbox[1]) / cell) as usize).min(ncy - 1);
        let mut ok = true;
        'search: for gy in cy.saturating_sub(1)..(cy + 2).min(ncy) {
            for gx in cx.saturating_sub(1)..(cx + 2).min(ncx) {
                for &k in &grid[gy * ncx + gx] {
                    let c = centres[k];
                    if (c[0] - x).powi(2) + (c[1] - y).powi(2) < diameter * diameter {
                        ok = false;
                        break 'search;
                    }
                }
            }
        }
        if ok {
            grid[cy * ncx + cx].push(centres.len());
            centres.push([x, y]);
        }
    }
    centres
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_stream() {
        let a: Vec<f64> = (0..5)
            .map({
                let mut u = Uniform::new(7, 1);
                move |_| u.next_f64()
            })
            .collect();
        let b: Vec<f64> = (0..5)
            .map({
                let mut u = Uniform::new(7, 1);
                move |_| u.next_f64()
            })
            .collect();
        assert_eq!(a, b);
        let mut c = Uniform::new(8, 1);
        assert_ne!(a[0], c.next_f64());
    }

    #[test]
    fn weibull_median_matches_the_distribution() {
        // Median of Weibull(m, 1) is (ln 2)^(1/m).
        let m = 6.0;
        let mut u = Uniform::new(1, 1);
        let mut v: Vec<f64> = (0..20001).map(|_| weibull(u.next_f64(), m)).collect();
        v.sort_by(|a, b| a.partial_cmp(b).unwrap());
        let median = v[10000];
        assert!((median - 2f64.ln().powf(1.0 / m)).abs() < 0.01, "{median}");
    }
}
