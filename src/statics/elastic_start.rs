//! The lining in exterior rock's elastic start: the lattice's own elastic equilibrium under the
//! exterior rock (src/exterior.rs) at a unit far field, solved once by conjugate gradients, so
//! that an explicit run can begin at a far field just below its first bond's elastic limit
//! instead of climbing there step by step (about two thirds of an adaptive run's steps).
//!
//! The operator is the undamaged lattice's stiffness (the static solver's linear map, assembled
//! once: `assembled.rs`) plus the exterior's, K_ext x = −forces(0, x); the right-hand side is the
//! exterior's forces at p_v = 1 Pa on the undisplaced lattice (the far field's traction and the
//! stiffness acting on its displacement). The rigid translation, which neither resists, is held
//! by the solver's grounding spring (10⁻⁹ k_n). Sums run in the solver's fixed order: the same
//! bits on every thread count and target.

use super::assembled::BlockRows;
use super::solve::pcg;
use super::{StaticSolver, NONE};
use crate::exterior::ExteriorRock;
use crate::model::Model;

/// The unit response and what the run needs from it.
#[derive(Clone, Debug)]
pub struct ElasticStart {
    /// (site, displacement per Pa of p_v) of every particle.
    pub u_per_pa: Vec<(usize, [f64; 2])>,
    /// p_v (Pa) at which the first bond reaches the end of its elastic range (δ₁): infinite
    /// where nothing can crack.
    pub first_limit_pa: f64,
    /// The lattice's strain energy at the unit response, per Pa² of p_v², ½ uᵀ K u: the work the
    /// exterior's forces (its far field and its stiffness together, as the run books them) do
    /// along the elastic path.
    pub work_per_pa2: f64,
    pub iterations: usize,
}

/// Relative residual at which the unit response is taken as converged.
const TOLERANCE: f64 = 1e-9;

impl StaticSolver {
    pub fn exterior_elastic_start(m: &Model, ext: &ExteriorRock) -> Result<ElasticStart, String> {
        let mut s = StaticSolver::build(m, 0, false)?;
        let n = s.site.len();
        let sites = m.lattice.sites();
        let mut p_of = vec![NONE; sites];
        for (p, &site) in s.site.iter().enumerate() {
            p_of[site] = p as u32;
        }
        let ring: Vec<usize> = ext
            .sites
            .iter()
            .map(|&q| p_of[q as usize] as usize)
            .collect();
        if ring.contains(&(NONE as usize)) {
            return Err("the exterior's particles are not the lattice's".into());
        }
        let (mut ux, mut uy) = (vec![0.0; sites], vec![0.0; sites]);
        let mut f = vec![[0.0; 2]; ring.len()];
        let mut rhs = vec![0.0; 2 * n];
        ext.forces(1.0, &ux, &uy, &mut f);
        for (k, &p) in ring.iter().enumerate() {
            rhs[2 * p] = f[k][0];
            rhs[2 * p + 1] = f[k][1];
        }
        // The lattice's stiffness assembled once (the CG multiplies by it some hundred times),
        // Jacobi-preconditioned by its diagonal.
        let stiffness = BlockRows::assemble(&s);
        let diag: Vec<f64> = stiffness
            .diagonal()
            .into_iter()
            .map(|d| if d > 0.0 { d } else { 1.0 })
            .collect();
        let mut x = vec![0.0; 2 * n];
        let ring_sites: Vec<usize> = ext.sites.iter().map(|&q| q as usize).collect();
        let apply = |v: &[f64], y: &mut [f64]| {
            stiffness.apply(v, y);
            for (k, &p) in ring.iter().enumerate() {
                ux[ring_sites[k]] = v[2 * p];
                uy[ring_sites[k]] = v[2 * p + 1];
            }
            ext.forces(0.0, &ux, &uy, &mut f);
            for (k, &p) in ring.iter().enumerate() {
                y[2 * p] -= f[k][0];
                y[2 * p + 1] -= f[k][1];
            }
        };
        let iterations = pcg(&rhs, &mut x, TOLERANCE, 20 * n + 100, apply, |z| {
            for (zi, di) in z.iter_mut().zip(&diag) {
                *zi /= di;
            }
        })
        .map_err(|it| format!("the elastic start did not converge in {it} iterations"))?;
        let mut kx = vec![0.0; 2 * n];
        s.apply(&x, &mut kx);
        let work_per_pa2 = 0.5 * x.iter().zip(&kx).map(|(a, b)| a * b).sum::<f64>();
        s.u.copy_from_slice(&x);
        s.deform();
        let mut first = f64::INFINITY;
        for (b, bd) in s.bonds.iter().enumerate() {
            let c = &s.classes[bd.class as usize];
            if s.un[b] > 0.0 {
                first = first.min(c.d1 * bd.zeta * c.uu / s.un[b]);
            }
            if s.shear_damage && s.us2[b] > 0.0 {
                first = first.min(c.sd1 * bd.zeta * c.suu / s.us2[b].sqrt());
            }
        }
        Ok(ElasticStart {
            u_per_pa: (0..n)
                .map(|p| (s.site[p], [x[2 * p], x[2 * p + 1]]))
                .collect(),
            first_limit_pa: first,
            work_per_pa2,
            iterations,
        })
    }
}
