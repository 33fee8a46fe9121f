//! A candidate mechanics for the irregular lattice (docs/model.md, "A candidate for the irregular
//! lattice: vector springs and a Voronoi volumetric term"): per bond a vector spring
//! ½ k |Δu|² with k = 2μ t f / l, per node ½ Λ_p (tr ε_p)² with Λ_p = λ A_p t and tr ε_p from the
//! Voronoi (Green) weights g_pk = f_pk n_pk / (2 A_p). Its affine fields are equilibria for any ν,
//! so E and ν are the material's without calibration and bond stretches do not scatter.
//!
//! Damage: the bond's law (the irregular lattice's envelope from its own length) on its opening
//! √(⟨u_n⟩² + α |u_t|²), α = ⟨u_n⟩ / u_n* up to 1, softening the whole vector spring; crack
//! closure keeps the normal part in compression, friction caps the tangential part of a broken
//! bond. The node term softens in
//! tension with the largest damage of its bonds (an open crack must not carry tension through it)
//! and stays whole in compression.
//!
//! The step: three passes in a fixed order (node traces, bond forces, node gathers and moves), one
//! thread. A measurement tool beside `step.rs`, not yet a run's kernel.

use super::mechanics::{adjacency, bond_envelope, node_masses, NodeMaterial};
use super::step::{dof_velocity, gather_adjacency, StepEnergies, FREE};
use super::{Bonds, Nodes};
use crate::kernel::{closed_keeps, grown_damage, KClass};
use crate::material::Plane;
use crate::model::{BcRule, Dof};

/// The share of G_F × facet × Δ a regularised bond dissipates as it breaks, so that a crack
/// dissipates G_F per unit of its projected area: 1 / 1.29, what a share of 1 gave per ligament
/// area on notched C20 squares (1.269–1.292 G_F at D = 5 mm, 1.271–1.315 at 2.5 mm, seeds 1–2,
/// pulled along x and y; tests/irregular_fracture.rs, with the law on √(⟨u_n⟩² + |u_t|²)): the
/// crack's zig-zag along the facets, and the node terms beside it (0.13 G_F). With it and the
/// law below the same squares dissipate 0.987–1.023 G_F at D = 5 mm and 0.988–1.025 at 2.5 mm.
pub const FACET_ENERGY_SHARE: f64 = 1.0 / 1.29;

/// Options of the model besides its geometry and materials.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VolumetricOptions {
    pub plane: Plane,
    pub thickness_m: f64,
    /// Each bond's softening stretched about its peak so that the crack dissipates G_F per area
    /// (`FACET_ENERGY_SHARE`).
    pub energy_regularised: bool,
    pub closure: bool,
    pub friction: f64,
}

/// The model: nodes and bonds as structures of arrays.
#[derive(Clone, Debug)]
pub struct VolumetricModel {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub mass: Vec<f64>,
    pub on_face: Vec<bool>,
    pub a: Vec<u32>,
    pub b: Vec<u32>,
    pub n: Vec<[f64; 2]>,
    pub len: Vec<f64>,
    /// Vector spring stiffness (N/m).
    pub k: Vec<f64>,
    /// (u′, δ1, δ2) of the normal stretch; u′ = ∞ for a bond that never fails.
    pub envelope: Vec<[f64; 3]>,
    /// Λ_p = λ A_p t (N·m).
    pub lam: Vec<f64>,
    /// Green weight of b in a's trace and of a in b's (1/m).
    pub g_ab: Vec<[f64; 2]>,
    pub g_ba: Vec<[f64; 2]>,
    /// Node p's bonds: `adj[adj_start[p]..adj_start[p + 1]]`, each `bond << 1 | (p is b)`.
    pub adj_start: Vec<u32>,
    pub adj: Vec<u32>,
    pub closure: bool,
    pub friction: f64,
}

/// (μ, λ) of a material in the plane.
fn lame(e: f64, nu: f64, plane: Plane) -> (f64, f64) {
    let mu = e / (2.0 * (1.0 + nu));
    let lambda = match plane {
        Plane::Stress => e * nu / (1.0 - nu * nu),
        Plane::Strain => e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu)),
    };
    (mu, lambda)
}

impl VolumetricModel {
    pub fn new(
        nodes: &Nodes,
        bonds: &Bonds,
        materials: &[NodeMaterial],
        opt: VolumetricOptions,
    ) -> VolumetricModel {
        let VolumetricOptions {
            plane,
            thickness_m,
            energy_regularised,
            closure,
            friction,
        } = opt;
        let (nn, nb) = (nodes.x.len(), bonds.a.len());
        let lame_of = |p: usize| {
            let m = &materials[nodes.material[p] as usize].macro_;
            lame(m.youngs_modulus_pa, m.poisson_ratio, plane)
        };
        let mut n = Vec::with_capacity(nb);
        let mut k = Vec::with_capacity(nb);
        let mut envelope = Vec::with_capacity(nb);
        let mut g_ab = Vec::with_capacity(nb);
        let mut g_ba = Vec::with_capacity(nb);
        for e in 0..nb {
            let (i, j) = (bonds.a[e] as usize, bonds.b[e] as usize);
            let (l, f) = (bonds.length_m[e], bonds.facet_m[e]);
            let nv = [(nodes.x[j] - nodes.x[i]) / l, (nodes.y[j] - nodes.y[i]) / l];
            n.push(nv);
            // Each end's half: μ t f / l.
            let ke = (lame_of(i).0 + lame_of(j).0) * thickness_m * f / l;
            k.push(ke);
            let (mi, mj) = (
                &materials[nodes.material[i] as usize],
                &materials[nodes.material[j] as usize],
            );
            let share = energy_regularised.then_some(FACET_ENERGY_SHARE);
            let env = bond_envelope(mi, mj, l, f * thickness_m, ke, share);
            envelope.push([env.u_ultimate_m, env.delta1, env.delta2]);
            let (ai, aj) = (bonds.node_area_m2[i], bonds.node_area_m2[j]);
            g_ab.push([0.5 * f * nv[0] / ai, 0.5 * f * nv[1] / ai]);
            g_ba.push([-0.5 * f * nv[0] / aj, -0.5 * f * nv[1] / aj]);
        }
        let lam = (0..nn)
            .map(|p| lame_of(p).1 * bonds.node_area_m2[p] * thickness_m)
            .collect();
        let mass = node_masses(nodes, bonds, materials, thickness_m);
        let (adj_start, adj) = adjacency(nn, &bonds.a, &bonds.b);
        VolumetricModel {
            x: nodes.x.clone(),
            y: nodes.y.clone(),
            mass,
            on_face: nodes.on_face.clone(),
            a: bonds.a.clone(),
            b: bonds.b.clone(),
            n,
            len: bonds.length_m.clone(),
            k,
            envelope,
            lam,
            g_ab,
            g_ba,
            adj_start,
            adj,
            closure,
            friction,
        }
    }

    pub fn nodes(&self) -> usize {
        self.x.len()
    }
    pub fn bonds(&self) -> usize {
        self.a.len()
    }

    /// The law's constants of bond e as the kernel's bond functions take them.
    fn class(&self, e: usize) -> KClass {
        let [uu, d1, d2] = self.envelope[e];
        KClass {
            kn: self.k[e],
            ks: self.k[e],
            uu,
            d1,
            d2,
            suu: f64::INFINITY,
            sd1: 1.0,
            sd2: 1.0,
            rot: 0.0,
            closure: self.closure,
            friction: self.friction,
        }
    }
}

/// Moving state: displacements, velocities, bond damage.
#[derive(Clone, Debug, PartialEq)]
pub struct VolumetricState {
    pub ux: Vec<f64>,
    pub uy: Vec<f64>,
    pub vx: Vec<f64>,
    pub vy: Vec<f64>,
    pub damage: Vec<f32>,
    /// Each node term's softening in tension so far (the largest damage of its bonds).
    pub node_damage: Vec<f32>,
    pub time_s: f64,
}

impl VolumetricState {
    pub fn new(m: &VolumetricModel) -> VolumetricState {
        let (nn, nb) = (m.nodes(), m.bonds());
        VolumetricState {
            ux: vec![0.0; nn],
            uy: vec![0.0; nn],
            vx: vec![0.0; nn],
            vy: vec![0.0; nn],
            damage: vec![0.0; nb],
            node_damage: vec![0.0; nn],
            time_s: 0.0,
        }
    }
}

/// The explicit step with local damping, as the irregular lattice's.
pub struct VolumetricStepper {
    pub model: VolumetricModel,
    pub bc: Vec<u32>,
    pub rules: Vec<BcRule>,
    pub dt: f64,
    pub damping: f64,
    /// Dissipation so far by where it went: bonds' normal parts, their tangential parts, the
    /// node terms (J).
    pub dissipated_split: [f64; 3],
    /// Per node P_p = Λ_p (1 − D_p) tr ε_p; per bond the pair force on a.
    p: Vec<f64>,
    f: Vec<[f64; 2]>,
}

impl VolumetricStepper {
    /// Δt is `time_step_safety` of the smallest node's 2 √(m / K), K the node's diagonal
    /// stiffness with every neighbour's term (a bound of its row's sum).
    pub fn new(model: VolumetricModel, time_step_safety: f64) -> VolumetricStepper {
        let nn = model.nodes();
        let mut kdiag = vec![0.0; nn];
        for e in 0..model.bonds() {
            let (i, j) = (model.a[e] as usize, model.b[e] as usize);
            let (ga, gb) = (model.g_ab[e], model.g_ba[e]);
            let ga2 = ga[0] * ga[0] + ga[1] * ga[1];
            let gb2 = gb[0] * gb[0] + gb[1] * gb[1];
            // The spring, and each end's node term through this bond (both ends' weights).
            let s = 2.0 * model.k[e] + 2.0 * (model.lam[i] * ga2 + model.lam[j] * gb2);
            kdiag[i] += s;
            kdiag[j] += s;
        }
        let dt = (0..nn)
            .filter(|&p| kdiag[p] > 0.0)
            .map(|p| 2.0 * (model.mass[p] / kdiag[p]).sqrt())
            .fold(f64::INFINITY, f64::min);
        VolumetricStepper {
            bc: vec![FREE; nn],
            rules: Vec::new(),
            dt: time_step_safety * dt,
            damping: 0.6,
            dissipated_split: [0.0; 3],
            p: vec![0.0; nn],
            f: vec![[0.0; 2]; model.bonds()],
            model,
        }
    }

    /// Node p's internal force from the last step's bond forces.
    pub fn node_force(&self, p: usize) -> [f64; 2] {
        gather_adjacency(&self.model.adj_start, &self.model.adj, &self.f, p)
    }

    /// One step at loading rate `rate`.
    pub fn step(&mut self, st: &mut VolumetricState, rate: f64) -> StepEnergies {
        let m = &self.model;
        let mut e = StepEnergies::default();
        // 1. Node traces and their pressures.
        for p in 0..m.nodes() {
            let (s0, s1) = (m.adj_start[p] as usize, m.adj_start[p + 1] as usize);
            let mut tr = 0.0;
            let mut dmax = st.node_damage[p];
            for &entry in &m.adj[s0..s1] {
                let b = (entry >> 1) as usize;
                let (q, g) = if entry & 1 == 0 {
                    (m.b[b] as usize, m.g_ab[b])
                } else {
                    (m.a[b] as usize, m.g_ba[b])
                };
                tr += g[0] * (st.ux[q] - st.ux[p]) + g[1] * (st.uy[q] - st.uy[p]);
                if st.damage[b] > dmax {
                    dmax = st.damage[b];
                }
            }
            let lam = m.lam[p];
            let keep = if tr > 0.0 { 1.0 - dmax as f64 } else { 1.0 };
            if dmax > st.node_damage[p] {
                if tr > 0.0 {
                    let d = 0.5 * (dmax - st.node_damage[p]) as f64 * lam * tr * tr;
                    e.dissipated += d;
                    self.dissipated_split[2] += d;
                }
                st.node_damage[p] = dmax;
            }
            e.strain += 0.5 * keep * lam * tr * tr;
            self.p[p] = keep * lam * tr;
        }
        // 2. Bond forces (on a; b takes the opposite), the law first.
        for b in 0..m.bonds() {
            let (i, j) = (m.a[b] as usize, m.b[b] as usize);
            let du = [st.ux[j] - st.ux[i], st.uy[j] - st.uy[i]];
            let n = m.n[b];
            let un = du[0] * n[0] + du[1] * n[1];
            let ut = [du[0] - un * n[0], du[1] - un * n[1]];
            let ut2 = ut[0] * ut[0] + ut[1] * ut[1];
            let c = m.class(b);
            let d_old = st.damage[b];
            // The law reads the spring's opening √(⟨u_n⟩² + α |u_t|²), α = ⟨u_n⟩ / u_n* up to 1:
            // where a crack opens it is the whole relative motion, so its fracture energy is the
            // envelope's whatever the mode (on u_n alone, the tangential part's release as D grew
            // had added 0.7–1.2 G_F per crack area); where the bond is closed or barely open,
            // shear does not damage it (with α = 1 everywhere, the lining in rock's hoop
            // compression broke bonds at 45° to it from 9 MPa).
            let u_peak = c.d1 * c.uu;
            let open = un.max(0.0);
            let alpha = (open / u_peak).min(1.0);
            let opening = (open * open + alpha * ut2).sqrt();
            let d = grown_damage(&c, 1.0, d_old, opening, 0.0, false);
            let keep = 1.0 - d as f64;
            let (kn_keep, kt_keep) = closed_keeps(&c, keep, un, ut2).unwrap_or((keep, keep));
            if d > d_old {
                // The parts that soften with D give up half their energy per unit of ΔD.
                let half = 0.5 * (d - d_old) as f64 * m.k[b];
                let dn = if kn_keep == keep { half * un * un } else { 0.0 };
                let dtn = if kt_keep == keep { half * ut2 } else { 0.0 };
                e.dissipated += dn + dtn;
                self.dissipated_split[0] += dn;
                self.dissipated_split[1] += dtn;
                st.damage[b] = d;
            }
            e.strain += 0.5 * m.k[b] * (kn_keep * un * un + kt_keep * ut2);
            let k = m.k[b];
            let (pa, pb) = (self.p[i], self.p[j]);
            let (ga, gb) = (m.g_ab[b], m.g_ba[b]);
            self.f[b] = [
                k * (kn_keep * un * n[0] + kt_keep * ut[0]) + pa * ga[0] - pb * gb[0],
                k * (kn_keep * un * n[1] + kt_keep * ut[1]) + pa * ga[1] - pb * gb[1],
            ];
        }
        // 3. Gather, boundary conditions, damping, move.
        let (dt, alpha) = (self.dt, self.damping);
        for p in 0..m.nodes() {
            let f = self.node_force(p);
            let mass = self.model.mass[p];
            let rule = self.bc[p];
            for (d, &fd) in f.iter().enumerate() {
                let dof = if rule == FREE {
                    Dof::Free
                } else if d == 0 {
                    self.rules[rule as usize].x
                } else {
                    self.rules[rule as usize].y
                };
                let (v, u) = if d == 0 {
                    (&mut st.vx[p], &mut st.ux[p])
                } else {
                    (&mut st.vy[p], &mut st.uy[p])
                };
                let v_new = dof_velocity(dof, fd, *v, mass, dt, alpha, rate, &mut e);
                *v = v_new;
                *u += v_new * dt;
                e.kinetic += 0.5 * mass * v_new * v_new;
            }
        }
        st.time_s += dt;
        e
    }
}
