//! A symmetric positive definite matrix in skyline (profile) storage and its Cholesky factor.
//!
//! Why a profile solver and not a general sparse one: the lattice is a strip, and numbering its
//! particles along the strip's long axis gives every row a contiguous profile of about three
//! particle columns (the reach of a bond's shear spring: both ends' clusters). The factor is then
//! a sequence of dense dot products, which vectorise, and every sum has a fixed order written
//! here (four interleaved lanes), so the factor has the same bits on every target and thread
//! count, as the explicit step does. A general sparse Cholesky with a fill-reducing order would
//! do fewer flops on square specimens; its library kernels choose their SIMD width at run time,
//! which would break that promise.

/// Lower triangle of a symmetric matrix: row `r` holds columns `first[r]..=r` contiguously.
pub struct Skyline {
    first: Vec<usize>,
    start: Vec<usize>,
    val: Vec<f64>,
}

/// Σ a_k b_k in four interleaved lanes combined as (l0 + l1) + (l2 + l3), then the tail: a fixed
/// order on every target.
#[inline]
pub fn lane_dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut l = [0.0f64; 4];
    let chunks = n / 4;
    for c in 0..chunks {
        let i = 4 * c;
        l[0] += a[i] * b[i];
        l[1] += a[i + 1] * b[i + 1];
        l[2] += a[i + 2] * b[i + 2];
        l[3] += a[i + 3] * b[i + 3];
    }
    let mut s = (l[0] + l[1]) + (l[2] + l[3]);
    for i in 4 * chunks..n {
        s += a[i] * b[i];
    }
    s
}

impl Skyline {
    /// An all-zero matrix whose row `r` reaches down to column `first[r]` (≤ r).
    pub fn new(first: Vec<usize>) -> Skyline {
        let mut start = Vec::with_capacity(first.len() + 1);
        let mut off = 0usize;
        for (r, &f) in first.iter().enumerate() {
            debug_assert!(f <= r);
            start.push(off);
            off += r - f + 1;
        }
        start.push(off);
        Skyline {
            first,
            start,
            val: vec![0.0; off],
        }
    }

    pub fn dim(&self) -> usize {
        self.first.len()
    }

    /// Entries stored for a profile, without allocating it (to refuse one that is too large).
    pub fn entries_of(first: &[usize]) -> usize {
        first.iter().enumerate().map(|(r, &f)| r - f + 1).sum()
    }

    pub fn clear(&mut self) {
        self.val.iter_mut().for_each(|v| *v = 0.0);
    }

    /// Adds `v` at (r, c) of the lower triangle (r ≥ c ≥ first[r]).
    #[inline]
    pub fn add(&mut self, r: usize, c: usize, v: f64) {
        debug_assert!(c <= r && c >= self.first[r]);
        self.val[self.start[r] + (c - self.first[r])] += v;
    }

    fn row(&self, r: usize) -> &[f64] {
        &self.val[self.start[r]..self.start[r + 1]]
    }

    /// In place L Lᵀ = A, row by row. Returns the row of a pivot that is not positive (the
    /// matrix is singular there: a part of the specimen that nothing holds).
    pub fn factor(&mut self) -> Result<(), usize> {
        let n = self.dim();
        for r in 0..n {
            let fr = self.first[r];
            let (sr, er) = (self.start[r], self.start[r + 1]);
            for c in fr..r {
                let fc = self.first[c];
                let k0 = fr.max(fc);
                // L[r][k] for k in k0..c and L[c][k] for the same k.
                let (before, row_r) = self.val.split_at_mut(sr);
                let lc = &before[self.start[c]..self.start[c + 1]];
                let dot = lane_dot(&row_r[k0 - fr..c - fr], &lc[k0 - fc..c - fc]);
                let diag = lc[c - fc];
                row_r[c - fr] = (row_r[c - fr] - dot) / diag;
            }
            let row_r = &mut self.val[sr..er];
            let dot = lane_dot(&row_r[..r - fr], &row_r[..r - fr]);
            let d = row_r[r - fr] - dot;
            if d <= 0.0 || d.is_nan() {
                return Err(r);
            }
            row_r[r - fr] = d.sqrt();
        }
        Ok(())
    }

    /// x = (L Lᵀ)⁻¹ b in place, with the factor from [`Skyline::factor`].
    pub fn solve(&self, b: &mut [f64]) {
        let n = self.dim();
        for r in 0..n {
            let fr = self.first[r];
            let row = self.row(r);
            let dot = lane_dot(&row[..r - fr], &b[fr..r]);
            b[r] = (b[r] - dot) / row[r - fr];
        }
        for r in (0..n).rev() {
            let fr = self.first[r];
            let row = self.row(r);
            let x = b[r] / row[r - fr];
            b[r] = x;
            for (bk, &l) in b[fr..r].iter_mut().zip(&row[..r - fr]) {
                *bk -= l * x;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    #[allow(clippy::needless_range_loop)]
    fn a_banded_spd_system_is_solved_to_rounding() {
        // The 1D Laplacian with a wider band: diagonally dominant, so SPD.
        let n = 57;
        let first: Vec<usize> = (0..n).map(|r: usize| r.saturating_sub(5)).collect();
        let mut a = Skyline::new(first.clone());
        let mut dense = vec![vec![0.0; n]; n];
        for r in 0..n {
            for c in first[r]..=r {
                let v = if r == c {
                    12.0 + r as f64 * 0.01
                } else {
                    -1.0 / (1 + r - c) as f64
                };
                a.add(r, c, v);
                dense[r][c] = v;
                dense[c][r] = v;
            }
        }
        let x_true: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
        let mut b: Vec<f64> = (0..n)
            .map(|r| (0..n).map(|c| dense[r][c] * x_true[c]).sum())
            .collect();
        a.factor().unwrap();
        a.solve(&mut b);
        for (x, t) in b.iter().zip(&x_true) {
            assert!((x - t).abs() < 1e-12, "{x} vs {t}");
        }
    }

    #[test]
    fn a_singular_matrix_names_the_row_it_breaks_down_at() {
        let mut a = Skyline::new(vec![0, 0, 1]);
        a.add(0, 0, 1.0);
        a.add(1, 0, 1.0);
        a.add(1, 1, 1.0); // row 1 = row 0: singular
        a.add(2, 2, 1.0);
        assert_eq!(a.factor(), Err(1));
    }
}
