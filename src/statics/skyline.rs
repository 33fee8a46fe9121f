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

/// The body of [`lane_dot`], inlined into the kernels below so that it takes their SIMD width.
/// Each lane is its own chain of adds, so a wider vector (one AVX2 register for the four lanes
/// instead of two SSE2 ones) computes the same sums in the same order: the same bits.
#[inline(always)]
fn dot4(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (ca, cb) = (a[..n].chunks_exact(4), b[..n].chunks_exact(4));
    let (ta, tb) = (ca.remainder(), cb.remainder());
    let mut l = [0.0f64; 4];
    for (x, y) in ca.zip(cb) {
        l[0] += x[0] * y[0];
        l[1] += x[1] * y[1];
        l[2] += x[2] * y[2];
        l[3] += x[3] * y[3];
    }
    let mut s = (l[0] + l[1]) + (l[2] + l[3]);
    for (x, y) in ta.iter().zip(tb) {
        s += x * y;
    }
    s
}

use crate::simd::two_builds;

two_builds!(
    /// Σ a_k b_k in four interleaved lanes combined as (l0 + l1) + (l2 + l3), then the tail: a
    /// fixed order on every target.
    pub fn lane_dot(a: &[f64], b: &[f64]) -> f64 = dot4
);
two_builds!(fn factor_wide(s: &mut Skyline, end: usize) -> Result<(), usize> = factor_body);
two_builds!(fn forward_wide(s: &Skyline, b: &mut [f64], end: usize) = forward_body);
two_builds!(fn backward_wide(s: &Skyline, b: &mut [f64], end: usize, stop: usize) = backward_body);
two_builds!(fn mul_sym_wide(s: &Skyline, x: &[f64], y: &mut [f64]) = mul_sym_body);

#[inline(always)]
fn factor_body(s: &mut Skyline, end: usize) -> Result<(), usize> {
    let n = s.dim();
    for r in 0..n {
        let fr = s.first[r];
        if r >= end && fr >= end {
            continue;
        }
        let (sr, er) = (s.start[r], s.start[r + 1]);
        for c in fr..r.min(end) {
            let fc = s.first[c];
            let k0 = fr.max(fc);
            // L[r][k] for k in k0..c and L[c][k] for the same k.
            let (before, row_r) = s.val.split_at_mut(sr);
            let lc = &before[s.start[c]..s.start[c + 1]];
            let dot = dot4(&row_r[k0 - fr..c - fr], &lc[k0 - fc..c - fc]);
            let diag = lc[c - fc];
            row_r[c - fr] = (row_r[c - fr] - dot) / diag;
        }
        if r >= end {
            continue;
        }
        let row_r = &mut s.val[sr..er];
        let dot = dot4(&row_r[..r - fr], &row_r[..r - fr]);
        let d = row_r[r - fr] - dot;
        if d <= 0.0 || d.is_nan() {
            return Err(r);
        }
        row_r[r - fr] = d.sqrt();
    }
    Ok(())
}

#[inline(always)]
fn forward_body(s: &Skyline, b: &mut [f64], end: usize) {
    for r in 0..end {
        let fr = s.first[r];
        let row = s.row(r);
        let dot = dot4(&row[..r - fr], &b[fr..r]);
        b[r] = (b[r] - dot) / row[r - fr];
    }
}

#[inline(always)]
fn backward_body(s: &Skyline, b: &mut [f64], end: usize, stop: usize) {
    for r in (stop..end).rev() {
        let fr = s.first[r];
        let row = s.row(r);
        let x = b[r] / row[r - fr];
        b[r] = x;
        for (bk, &l) in b[fr..r].iter_mut().zip(&row[..r - fr]) {
            *bk -= l * x;
        }
    }
}

#[inline(always)]
fn mul_sym_body(s: &Skyline, x: &[f64], y: &mut [f64]) {
    let n = s.dim();
    y[..n].iter_mut().for_each(|v| *v = 0.0);
    for r in 0..n {
        let fr = s.first[r];
        let row = s.row(r);
        y[r] += dot4(&row[..r - fr], &x[fr..r]) + row[r - fr] * x[r];
        let xr = x[r];
        for (yk, &a) in y[fr..r].iter_mut().zip(&row[..r - fr]) {
            *yk += a * xr;
        }
    }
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
        self.factor_leading(self.dim())
    }

    /// The factor of the leading block (rows and columns `< end`) in place, and of every later
    /// row its border: L[r][c] for c < end, i.e. the rows of A[r][..end] L⁻ᵀ. Rows and columns
    /// from `end` on are left as they are. Because row r of the factor depends only on rows ≤ r,
    /// the leading part is the same whatever `end` is, and a later call with a smaller `end`
    /// needs no work.
    pub fn factor_leading(&mut self, end: usize) -> Result<(), usize> {
        factor_wide(self, end)
    }

    /// b ← L⁻¹ b over the leading rows `< end` (a factor from [`Skyline::factor_leading`]).
    pub fn forward_leading(&self, b: &mut [f64], end: usize) {
        forward_wide(self, b, end)
    }

    /// b ← L⁻ᵀ b over the leading rows `< end`, but only rows `stop..end` are finished: the
    /// rows below `stop` are left with partial sums (a caller that needs only the last rows of
    /// the solution stops early).
    pub fn backward_leading(&self, b: &mut [f64], end: usize, stop: usize) {
        backward_wide(self, b, end, stop)
    }

    /// Row r's border below column `end`: its first column and L[r][first..end] (empty where
    /// the row does not reach below `end`).
    pub fn border(&self, r: usize, end: usize) -> (usize, &[f64]) {
        let fr = self.first[r];
        if fr >= end {
            return (end, &[]);
        }
        (fr, &self.row(r)[..end.min(r + 1) - fr])
    }

    /// The lowest column row r reaches.
    pub fn first_of(&self, r: usize) -> usize {
        self.first[r]
    }

    /// y = A x for the symmetric matrix stored (not factored): lower triangle and its mirror.
    pub fn mul_sym(&self, x: &[f64], y: &mut [f64]) {
        mul_sym_wide(self, x, y)
    }

    /// x = (L Lᵀ)⁻¹ b in place, with the factor from [`Skyline::factor`].
    pub fn solve(&self, b: &mut [f64]) {
        let n = self.dim();
        forward_wide(self, b, n);
        backward_wide(self, b, n, 0);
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

    /// The block elimination the static solver's damage zone relies on: the leading factor and
    /// the borders of a partial factorisation, with the trailing Schur complement factored on
    /// its own, solve the whole system as the full factor does.
    #[test]
    #[allow(clippy::needless_range_loop)]
    fn a_partial_factor_and_its_schur_complement_solve_the_whole_system() {
        let n = 40;
        let end = 23;
        let first: Vec<usize> = (0..n).map(|r: usize| r.saturating_sub(4)).collect();
        let value = |r: usize, c: usize| {
            if r == c {
                9.0 + (r as f64 * 0.3).cos()
            } else {
                -1.0 / (1 + r - c) as f64
            }
        };
        let mut full = Skyline::new(first.clone());
        let mut part = Skyline::new(first.clone());
        for r in 0..n {
            for c in first[r]..=r {
                full.add(r, c, value(r, c));
                part.add(r, c, value(r, c));
            }
        }
        full.factor().unwrap();
        part.factor_leading(end).unwrap();
        // The leading rows are the full factor's, bit for bit.
        assert_eq!(full.val[..part.start[end]], part.val[..part.start[end]]);
        // S = A_tt − B Bᵀ with B the borders.
        let sfirst: Vec<usize> = (end..n).map(|r| first[r].max(end) - end).collect();
        let mut s = Skyline::new(sfirst.clone());
        for r in end..n {
            let (fr, br) = part.border(r, end);
            for c in end + sfirst[r - end]..=r {
                let (fc, bc) = part.border(c, end);
                let k0 = fr.max(fc);
                let mut dot = 0.0;
                for k in k0..end {
                    dot += br[k - fr] * bc[k - fc];
                }
                s.add(r - end, c - end, value(r, c) - dot);
            }
        }
        s.factor().unwrap();
        let b0: Vec<f64> = (0..n).map(|i| (i as f64 * 0.71).sin()).collect();
        let mut x_full = b0.clone();
        full.solve(&mut x_full);
        // Forward on the leading block, the trailing right-hand side reduced by the borders,
        // the Schur solve, then back through the leading block.
        let mut y = b0.clone();
        part.forward_leading(&mut y, end);
        let mut t: Vec<f64> = (end..n)
            .map(|r| {
                let (fr, br) = part.border(r, end);
                b0[r] - (fr..end).map(|k| br[k - fr] * y[k]).sum::<f64>()
            })
            .collect();
        s.solve(&mut t);
        for r in end..n {
            let (fr, br) = part.border(r, end);
            for k in fr..end {
                y[k] -= br[k - fr] * t[r - end];
            }
        }
        part.backward_leading(&mut y, end, 0);
        for i in 0..n {
            let x = if i < end { y[i] } else { t[i - end] };
            assert!((x - x_full[i]).abs() < 1e-12, "{i}: {x} vs {}", x_full[i]);
        }
        // mul_sym is the matrix.
        let mut a = Skyline::new(first.clone());
        for r in 0..n {
            for c in first[r]..=r {
                a.add(r, c, value(r, c));
            }
        }
        let mut y = vec![0.0; n];
        a.mul_sym(&b0, &mut y);
        for r in 0..n {
            let want: f64 = (0..n)
                .filter(|&c| c.max(r) - c.min(r) <= 4)
                .map(|c| value(r.max(c), r.min(c)) * b0[c])
                .sum();
            assert!((y[r] - want).abs() < 1e-12);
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
