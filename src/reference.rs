//! The straightforward step the fast kernel replaces, kept as the reference in tests.
//!
//! Particles are numbered compactly, neighbours are found by position, bonds are an explicit list,
//! and the step runs in three plain passes (strains, bond forces, integration). It adds forces in
//! the same order as the kernel, so the two agree bit for bit.

use crate::cluster::{cluster_weights, Fade, Weights};
use crate::kernel::{
    bond_response, bond_shear_response, integrate_dof, kernel_classes, variational_force, KClass,
    RowSums, StepParams,
};
use crate::lattice::DIRS;
use crate::model::{BcRule, Model, ParticleGraph};

pub struct ReferenceSim {
    pub pos: Vec<[f64; 2]>,
    /// Neighbour particle per direction, if it exists.
    pub nb: Vec<[Option<usize>; 6]>,
    /// Bonds: (i, j, direction from i), canonical order.
    pub bonds: Vec<(usize, usize, usize)>,
    /// Bond index per particle per direction.
    pub bond_of: Vec<[Option<usize>; 6]>,
    pub class: Vec<KClass>,
    pub bond_class: Vec<usize>,
    pub zeta: Vec<f64>,
    pub mass: Vec<f64>,
    pub rule: Vec<BcRule>,
    pub u: Vec<[f64; 2]>,
    pub v: Vec<[f64; 2]>,
    pub damage: Vec<f32>,
    pub d: f64,
    pub fade: Fade,
    pub shear_damage: bool,
    /// Shear springs by −∂Φ_s/∂u (`ShearForce::Variational`) instead of the paper's pair force.
    pub variational: bool,
    /// Sites of the fast model, for comparing.
    pub site: Vec<usize>,
}

impl ReferenceSim {
    pub fn from_model(m: &Model) -> ReferenceSim {
        let lat = &m.lattice;
        let ParticleGraph {
            site,
            pos,
            nb,
            bonds,
            bond_of,
            bond_class,
            zeta,
            rule,
        } = m.particle_graph();
        ReferenceSim {
            mass: site
                .iter()
                .map(|&s| m.mass[lat.site_material[s] as usize])
                .collect(),
            u: vec![[0.0; 2]; pos.len()],
            v: vec![[0.0; 2]; pos.len()],
            damage: vec![0.0; bonds.len()],
            pos,
            nb,
            bonds,
            bond_of,
            class: kernel_classes(m),
            bond_class,
            zeta,
            rule,
            d: lat.d,
            fade: m.fade,
            shear_damage: m.classes.iter().any(|c| !c.shear.is_elastic()),
            variational: m.shear_force == crate::spec::ShearForce::Variational,
            site,
        }
    }

    #[allow(clippy::needless_range_loop)]
    pub fn step(&mut self, p: StepParams) -> RowSums {
        let n = self.pos.len();
        let mut sums = RowSums::default();
        // 1. Cluster strains.
        let mut eps = vec![[0.0f64; 3]; n];
        let mut weights = vec![[[0.0f64; 2]; 6]; n];
        for i in 0..n {
            // Every cluster from its members' weights, every step (the kernel keeps them and
            // updates those whose bonds' weights changed).
            let c: [f64; 6] = std::array::from_fn(|k| {
                self.bond_of[i][k]
                    .map(|b| self.fade.weight(self.damage[b]))
                    .unwrap_or(0.0)
            });
            weights[i] = cluster_weights(&c, self.d);
            let w = &weights[i];
            let (mut gxx, mut gxy, mut gyx, mut gyy) = (0.0, 0.0, 0.0, 0.0);
            let uk = |k: usize| self.nb[i][k].map(|j| self.u[j]).unwrap_or([0.0, 0.0]);
            if c == [1.0; 6] {
                // A full cluster: its members and weights come in opposite pairs, and the fit
                // is Σ_{k<3} w_k ⊗ (u_k − u_{k+3}) (`kernel::full_cluster_strain`).
                for k in 0..3 {
                    let (a, b) = (uk(k), uk(k + 3));
                    let dx = a[0] - b[0];
                    let dy = a[1] - b[1];
                    gxx += w[k][0] * dx;
                    gxy += w[k][1] * dx;
                    gyx += w[k][0] * dy;
                    gyy += w[k][1] * dy;
                }
            } else {
                for k in 0..6 {
                    let u = uk(k);
                    let dx = u[0] - self.u[i][0];
                    let dy = u[1] - self.u[i][1];
                    gxx += w[k][0] * dx;
                    gxy += w[k][1] * dx;
                    gyx += w[k][0] * dy;
                    gyy += w[k][1] * dy;
                }
            }
            eps[i] = [gxx, gyy, 0.5 * (gxy + gyx)];
        }
        // 2. Bond forces (on the first particle; the second gets the opposite).
        let mut fb = vec![[0.0f64; 2]; self.bonds.len()];
        // With variational shear the bond law gives S per bond; the forces follow from T.
        let mut sb = vec![
            [0.0f64; 3];
            if self.variational {
                self.bonds.len()
            } else {
                0
            }
        ];
        for (b, &(i, j, k)) in self.bonds.iter().enumerate() {
            let es = strain_sum(&eps, i, j);
            let du = [self.u[j][0] - self.u[i][0], self.u[j][1] - self.u[i][1]];
            let d_old = self.damage[b];
            let c = &self.class[self.bond_class[b]];
            let (z, l, sd) = (self.zeta[b], self.d, self.shear_damage);
            let (d_new, energy, e) = if self.variational {
                let r = bond_shear_response(c, z, d_old, DIRS[k], du, es, l, sd);
                sb[b] = r.s;
                (r.damage, r.energy, r.dissipation)
            } else {
                let r = bond_response(c, z, d_old, DIRS[k], du, es, l, sd);
                fb[b] = r.f;
                (r.damage, r.energy, r.dissipation)
            };
            self.damage[b] = d_new;
            sums.strain += energy;
            if d_new > d_old {
                sums.damage += 0.5 * (d_new as f64 - d_old as f64) * e;
            }
        }
        if self.variational {
            self.variational_forces(&sb, &weights, &mut fb);
        }
        // 3. Gather in the kernel's order (E, −W's E, NE, NW, −SW's NE, −SE's NW) and integrate.
        let get = |i: usize, k: usize, c: usize| -> f64 {
            self.bond_of[i][k].map(|b| fb[b][c]).unwrap_or(0.0)
        };
        for i in 0..n {
            let mut f = [0.0; 2];
            for (c, fc) in f.iter_mut().enumerate() {
                *fc = get(i, 0, c) - get(i, 3, c) + get(i, 1, c) + get(i, 2, c)
                    - get(i, 4, c)
                    - get(i, 5, c);
            }
            let r = self.rule[i];
            let vx = integrate_dof(
                r.x,
                f[0],
                self.v[i][0],
                self.mass[i],
                p.dt,
                p.rate,
                p.alpha,
                &mut sums,
            );
            let vy = integrate_dof(
                r.y,
                f[1],
                self.v[i][1],
                self.mass[i],
                p.dt,
                p.rate,
                p.alpha,
                &mut sums,
            );
            self.v[i] = [vx, vy];
            self.u[i] = [self.u[i][0] + vx * p.dt, self.u[i][1] + vy * p.dt];
            sums.kinetic += 0.5 * self.mass[i] * (vx * vx + vy * vy);
        }
        sums
    }
}

/// The sum of a bond's ends' strains, twice its bond strain (`kernel::shear_part`).
fn strain_sum(eps: &[[f64; 3]], i: usize, j: usize) -> [f64; 3] {
    [
        eps[i][0] + eps[j][0],
        eps[i][1] + eps[j][1],
        eps[i][2] + eps[j][2],
    ]
}

impl ReferenceSim {
    /// Cluster tensors T = ½ ΣS per particle from the bonds' S, then the pair forces: the order
    /// of every sum is the kernel's.
    fn variational_forces(&self, sb: &[[f64; 3]], weights: &[Weights], fb: &mut [[f64; 2]]) {
        // The kernel's order: E, W's E, NE, NW, SW's NE, SE's NW; a missing bond adds zero.
        let t: Vec<[f64; 3]> = (0..self.pos.len())
            .map(|i| {
                let s0 = |k: usize| self.bond_of[i][k].map(|b| sb[b]).unwrap_or([0.0; 3]);
                let mut acc = s0(0);
                for k in [3, 1, 2, 4, 5] {
                    let s = self.bond_of[i][k].map(|b| sb[b]).unwrap_or([0.0; 3]);
                    for c in 0..3 {
                        acc[c] += s[c];
                    }
                }
                acc.map(|a| 0.5 * a)
            })
            .collect();
        for (b, &(i, j, k)) in self.bonds.iter().enumerate() {
            let c = &self.class[self.bond_class[b]];
            let du = [self.u[j][0] - self.u[i][0], self.u[j][1] - self.u[i][1]];
            fb[b] = variational_force(
                c.kn,
                c.rot,
                c.closure,
                1.0 - self.damage[b] as f64,
                DIRS[k],
                du,
                t[i],
                weights[i][k],
                t[j],
                weights[j][k + 3],
            );
        }
    }
}
