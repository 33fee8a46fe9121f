//! The static solver's equilibrium iterations: the factor of the secant stiffness (refreshed
//! when damage moved it too far), preconditioned CG, damage grown from the deformation, and the
//! Anderson-mixed fixed point over the whole specimen.

use super::skyline::{lane_dot, Skyline};
use super::{StaticSolver, ANDERSON_DEPTH, CG_TOL, DAMAGE_TOL, FORCE_TOL, NONE, REFACTOR_AFTER};
use crate::kernel::grown_damage;

impl StaticSolver {
    /// The message for a stiffness that is singular at free dof `row`.
    pub(super) fn singular(&self, row: usize) -> String {
        let p = self.free_dofs[row] as usize / 2;
        format!(
            "the static solver found no equilibrium: the stiffness is singular at the particle of site {} (is part of the specimen held by nothing?)",
            self.site[p]
        )
    }

    /// The lower triangle of K_ff(D) into the profile, then its factor.
    pub(super) fn refactor(&mut self) -> Result<(), String> {
        let mut sky = std::mem::replace(&mut self.sky, Skyline::new(Vec::new()));
        sky.clear();
        let mut dofs: Vec<u32> = Vec::with_capacity(28);
        let mut gcol: Vec<[f64; 2]> = Vec::with_capacity(28);
        for b in 0..self.bonds.len() {
            self.bond_stiffness(b, &mut dofs, &mut gcol, |r, c, v| sky.add(r, c, v));
        }
        for fi in 0..self.free_dofs.len() {
            sky.add(fi, fi, self.ground);
        }
        let res = sky.factor();
        self.sky = sky;
        self.stats.factorizations += 1;
        self.factored_at = Some(self.version);
        res.map_err(|row| self.singular(row))
    }

    pub(super) fn k_ff(&self, x_f: &[f64], full: &mut [f64], out: &mut [f64]) {
        full.iter_mut().for_each(|v| *v = 0.0);
        for (fi, &d) in self.free_dofs.iter().enumerate() {
            full[d as usize] = x_f[fi];
        }
        let mut y = vec![0.0; full.len()];
        self.apply(full, &mut y);
        for (fi, &d) in self.free_dofs.iter().enumerate() {
            out[fi] = y[d as usize];
        }
    }

    /// K_ff(D) x = rhs: direct with a current factor, else CG preconditioned by the last one.
    pub(super) fn solve(&mut self, rhs: &[f64]) -> Result<Vec<f64>, String> {
        if self.factored_at.is_none() {
            self.refactor()?;
        }
        let mut x = rhs.to_vec();
        self.sky.solve(&mut x);
        if self.factored_at == Some(self.version) {
            return Ok(x);
        }
        let mut full = vec![0.0; self.u.len()];
        let this = &*self;
        let cg = pcg(
            rhs,
            &mut x,
            CG_TOL,
            4 * REFACTOR_AFTER,
            |v, out| this.k_ff(v, &mut full, out),
            |z| this.sky.solve(z),
        );
        match cg {
            Ok(it) => {
                self.stats.cg_iterations += it as u64;
                if it > REFACTOR_AFTER {
                    // Next solve refactors.
                    self.factored_at = None;
                }
                Ok(x)
            }
            Err(it) => {
                // The factor is too stale to precondition: refresh it and solve directly.
                self.stats.cg_iterations += it as u64;
                self.refactor()?;
                let mut x = rhs.to_vec();
                self.sky.solve(&mut x);
                Ok(x)
            }
        }
    }

    /// The free displacements' response to a unit load parameter at the current damage.
    pub(super) fn load_response(&mut self) -> Result<Vec<f64>, String> {
        let mut y = vec![0.0; self.u.len()];
        self.apply(&self.v_presc.clone(), &mut y);
        let rhs: Vec<f64> = self.free_dofs.iter().map(|&d| -y[d as usize]).collect();
        self.solve(&rhs)
    }

    /// Grows the trial damage from the current deformation; returns the largest change. From
    /// the last converged damage (the law's return mapping), or with `ratchet` from the trial
    /// damage itself, so that it can only grow.
    pub(super) fn grow_damage(&mut self, ratchet: bool) -> f64 {
        self.deform();
        self.grow_damage_of(None, ratchet, &mut Vec::new())
    }

    /// [`Self::grow_damage`] over the bonds `only` (all if None) from the deformations stored
    /// for them; the bonds that changed but lie partly outside the damage zone into `escaped`.
    pub(super) fn grow_damage_of(
        &mut self,
        only: Option<&[u32]>,
        ratchet: bool,
        escaped: &mut Vec<u32>,
    ) -> f64 {
        let mut largest = 0.0f64;
        let mut refit: Vec<u32> = Vec::new();
        let count = only.map_or(self.bonds.len(), |l| l.len());
        for idx in 0..count {
            let b = only.map_or(idx, |l| l[idx] as usize);
            let bd = &self.bonds[b];
            let c = &self.classes[bd.class as usize];
            let d = grown_damage(
                c,
                bd.zeta,
                if ratchet {
                    self.trial[b]
                } else {
                    self.committed[b]
                },
                self.un[b],
                self.us2[b],
                self.shear_damage,
            );
            if d != self.trial[b] {
                if let Some(z) = &self.zone {
                    if !z.inside[b] {
                        escaped.push(b as u32);
                    }
                }
                largest = largest.max((d as f64 - self.trial[b] as f64).abs());
                if self.fade.weight(d) != self.fade.weight(self.trial[b]) {
                    refit.push(bd.i);
                    refit.push(bd.j);
                }
                self.trial[b] = d;
            }
        }
        if largest > 0.0 {
            self.version += 1;
        }
        refit.sort_unstable();
        refit.dedup();
        for &p in &refit {
            self.refit(p as usize);
        }
        // Bonds with an end refitted get new shear maps.
        let mut maps: Vec<u32> = Vec::new();
        for &p in &refit {
            for k in 0..6 {
                let b = self.bond_of[p as usize][k];
                if b != NONE {
                    maps.push(b);
                }
            }
        }
        maps.sort_unstable();
        maps.dedup();
        for &b in &maps {
            self.shear_map(b as usize);
        }
        largest
    }

    /// Largest |∂Φ/∂u| over free and over prescribed dofs.
    pub(super) fn residuals(&self) -> (f64, f64) {
        let (mut free, mut presc) = (0.0f64, 0.0f64);
        for (d, &g) in self.grad.iter().enumerate() {
            if self.free_of[d] != NONE {
                free = free.max(g.abs());
            } else {
                presc = presc.max(g.abs());
            }
        }
        (free, presc)
    }

    /// Equilibrium at load parameter `tau`, from the current state. Ok(true) if it settled.
    pub(super) fn equilibrate(
        &mut self,
        tau: f64,
        max_iterations: usize,
        ratchet: bool,
    ) -> Result<bool, String> {
        if self.zone.is_some() {
            return self.equilibrate_zone(tau, max_iterations, ratchet);
        }
        // Move the boundary to the target, and the free particles as in the last increment (a
        // predictor: the first correction is then only the change of the response).
        let ds = tau - self.s;
        for (d, &v) in self.v_presc.iter().enumerate() {
            if v != 0.0 {
                self.u[d] += ds * v;
            }
        }
        if let Some((ds_prev, du)) = &self.last_step {
            let f = ds / ds_prev;
            for (fi, &d) in self.free_dofs.iter().enumerate() {
                self.u[d as usize] += f * du[fi];
            }
        }
        self.s = tau;
        self.iterate_all(0, max_iterations, ratchet)
    }

    /// The damage iteration over every dof, from iteration `first` on (the boundary moved).
    pub(super) fn iterate_all(
        &mut self,
        first: usize,
        max_iterations: usize,
        ratchet: bool,
    ) -> Result<bool, String> {
        let mut mix = Anderson::new(ANDERSON_DEPTH);
        let start = self.stats.iterations;
        for it in first..max_iterations {
            self.stats.iterations += 1;
            let change = if it == 0 {
                0.0
            } else {
                self.grow_damage(ratchet)
            };
            self.gradient();
            let (r_free, r_presc) = self.residuals();
            if self.trace {
                eprintln!(
                    "  it {it} change {change:.3e} r_free {r_free:.3e} r_presc {r_presc:.3e}"
                );
            }
            if it > 0 && change <= DAMAGE_TOL && r_free <= FORCE_TOL * r_presc {
                self.last_iterations = self.stats.iterations - start;
                return Ok(true);
            }
            let rhs: Vec<f64> = self
                .free_dofs
                .iter()
                .map(|&d| -self.grad[d as usize])
                .collect();
            let step = self.solve(&rhs)?;
            // The damage iteration is a fixed point x → K(D(x))⁻¹ (…) of the free displacements
            // x; alone it converges linearly (a ratio of ~0.7 per iteration on a softening
            // beam), so the steps are mixed over the last few (Anderson acceleration).
            let x: Vec<f64> = self.free_dofs.iter().map(|&d| self.u[d as usize]).collect();
            let next = mix.next(&x, &step);
            for (fi, &d) in self.free_dofs.iter().enumerate() {
                self.u[d as usize] = next[fi];
            }
        }
        Ok(false)
    }
}

/// CG for A x = rhs preconditioned by M, from x = M⁻¹ rhs, until the residual is below `tol` of
/// the right-hand side: Ok(iterations), or Err(iterations) once `max_iterations` did not do (the
/// preconditioner is too stale: the caller renews it). Sums in the fixed lane order of
/// [`lane_dot`].
pub(super) fn pcg(
    rhs: &[f64],
    x: &mut [f64],
    tol: f64,
    max_iterations: usize,
    mut apply: impl FnMut(&[f64], &mut [f64]),
    precondition: impl Fn(&mut [f64]),
) -> Result<usize, usize> {
    let n = rhs.len();
    let bnorm = lane_dot(rhs, rhs).sqrt();
    if bnorm == 0.0 {
        x.iter_mut().for_each(|v| *v = 0.0);
        return Ok(0);
    }
    let mut q = vec![0.0; n];
    apply(x, &mut q);
    let mut r: Vec<f64> = rhs.iter().zip(&q).map(|(b, q)| b - q).collect();
    let mut z = r.clone();
    precondition(&mut z);
    let mut p = z.clone();
    let mut rz = lane_dot(&r, &z);
    let mut it = 0;
    while lane_dot(&r, &r).sqrt() > tol * bnorm {
        if it >= max_iterations {
            return Err(it);
        }
        apply(&p, &mut q);
        let alpha = rz / lane_dot(&p, &q);
        for i in 0..n {
            x[i] += alpha * p[i];
            r[i] -= alpha * q[i];
        }
        z.copy_from_slice(&r);
        precondition(&mut z);
        let rz1 = lane_dot(&r, &z);
        let beta = rz1 / rz;
        rz = rz1;
        for i in 0..n {
            p[i] = z[i] + beta * p[i];
        }
        it += 1;
    }
    Ok(it)
}

/// Anderson acceleration (type II) of a fixed-point iteration x ← x + f(x): the next iterate
/// combines the last `depth` steps so that their residual combination is least in the 2-norm.
/// Sums run in the fixed lane order of [`lane_dot`]: the same bits on every target.
pub(super) struct Anderson {
    depth: usize,
    last: Option<(Vec<f64>, Vec<f64>)>,
    dx: std::collections::VecDeque<Vec<f64>>,
    df: std::collections::VecDeque<Vec<f64>>,
}

impl Anderson {
    pub(super) fn new(depth: usize) -> Anderson {
        Anderson {
            depth,
            last: None,
            dx: Default::default(),
            df: Default::default(),
        }
    }

    pub(super) fn next(&mut self, x: &[f64], f: &[f64]) -> Vec<f64> {
        if let Some((x0, f0)) = self.last.take() {
            self.dx
                .push_back(x.iter().zip(&x0).map(|(a, b)| a - b).collect());
            self.df
                .push_back(f.iter().zip(&f0).map(|(a, b)| a - b).collect());
            if self.dx.len() > self.depth {
                self.dx.pop_front();
                self.df.pop_front();
            }
        }
        self.last = Some((x.to_vec(), f.to_vec()));
        let m = self.df.len();
        let mut out: Vec<f64> = x.iter().zip(f).map(|(a, b)| a + b).collect();
        if m == 0 {
            return out;
        }
        // Normal equations of min ‖f − ΔF γ‖, lightly regularised.
        let mut a = nalgebra::DMatrix::<f64>::zeros(m, m);
        let mut rhs = nalgebra::DVector::<f64>::zeros(m);
        for i in 0..m {
            for j in 0..=i {
                let v = lane_dot(&self.df[i], &self.df[j]);
                a[(i, j)] = v;
                a[(j, i)] = v;
            }
            rhs[i] = lane_dot(&self.df[i], f);
        }
        let trace: f64 = (0..m).map(|i| a[(i, i)]).sum();
        for i in 0..m {
            a[(i, i)] += 1e-10 * trace;
        }
        let Some(gamma) = a.cholesky().map(|c| c.solve(&rhs)) else {
            return out;
        };
        for i in 0..m {
            let g = gamma[i];
            for ((o, dx), df) in out.iter_mut().zip(&self.dx[i]).zip(&self.df[i]) {
                *o -= g * (dx + df);
            }
        }
        out
    }
}
