//! The irregular lattice's explicit step: a pipeline of passes over flat arrays, each either one
//! computation per bond or one fixed gather per node.
//!
//! 1. nodes: the cluster strain ε_p = sym Σ_k w_p→k ⊗ (u_k − u_p) over p's bonds;
//! 2. bonds: deformation, the law's damage, the shear tensor S (the regular kernel's
//!    `bond_shear_response`), stored energy and dissipation;
//! 3. nodes: T_p = ½ Σ S over p's bonds;
//! 4. bonds: the pair force on a, (1 − D) k_n u_n along the bond plus T_a w_a→b − T_b w_b→a
//!    (`variational_force`; b takes the opposite);
//! 5. nodes: each node's forces gathered in its adjacency's order, boundary conditions, local
//!    damping (Eqs. 24–26) and the move.
//!
//! A pass splits its range into contiguous parts, one per thread; every output is written by one
//! part and every sum is taken over fixed blocks of `BLOCK` entries and then added in block order,
//! so the result has the same bits for any thread count and on WASM. Clusters are refitted after
//! the step for both ends of every bond whose fade weight moved.

use super::mechanics::IrregularModel;
pub use super::passes::BLOCK;
use super::passes::{Out, Passes};
use crate::kernel::{bond_shear_response, normal_part, sgn, shear_part, variational_force};
use crate::model::{BcRule, Dof};
/// A node without a boundary condition.
pub const FREE: u32 = u32::MAX;

/// The moving state: node displacements and velocities, bond damage.
#[derive(Clone, Debug, PartialEq)]
pub struct IrregularState {
    pub ux: Vec<f64>,
    pub uy: Vec<f64>,
    pub vx: Vec<f64>,
    pub vy: Vec<f64>,
    /// Largest damage so far (stored rounded up: it never heals).
    pub damage: Vec<f32>,
    pub time_s: f64,
}

impl IrregularState {
    pub fn new(m: &IrregularModel) -> IrregularState {
        let (nn, nb) = (m.nodes(), m.bonds());
        IrregularState {
            ux: vec![0.0; nn],
            uy: vec![0.0; nn],
            vx: vec![0.0; nn],
            vy: vec![0.0; nn],
            damage: vec![0.0; nb],
            time_s: 0.0,
        }
    }
}

/// Energies of one step, summed in block order.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepEnergies {
    /// Stored in the bonds at the start of the step's deformation (J).
    pub strain: f64,
    /// Dissipated by damage this step (J).
    pub dissipated: f64,
    pub kinetic: f64,
    pub damping: f64,
    pub external_work: f64,
}

impl StepEnergies {
    pub(crate) fn add(&mut self, o: &StepEnergies) {
        self.strain += o.strain;
        self.dissipated += o.dissipated;
        self.kinetic += o.kinetic;
        self.damping += o.damping;
        self.external_work += o.external_work;
    }
}

/// Scratch of the step: per node strain and tensor, per bond S and pair force.
#[derive(Clone, Debug)]
struct Scratch {
    eps: Vec<[f64; 3]>,
    t: Vec<[f64; 3]>,
    s: Vec<[f64; 3]>,
    f: Vec<[f64; 2]>,
    /// Bonds whose fade weight moved this step.
    moved: Vec<u8>,
    bond_blocks: Vec<StepEnergies>,
    node_blocks: Vec<StepEnergies>,
}

/// Steps an irregular lattice: the model, its boundary conditions and the workers.
pub struct IrregularStepper {
    pub model: IrregularModel,
    /// Per node: index into `rules`, or `FREE`.
    pub bc: Vec<u32>,
    pub rules: Vec<BcRule>,
    pub dt: f64,
    /// Local damping coefficient α (Eq. 26).
    pub damping: f64,
    pub shear_damage: bool,
    scratch: Scratch,
    passes: Passes,
}

impl IrregularStepper {
    /// A stepper with every node free; `threads` 0 for every core. Δt is `time_step_safety` of
    /// the smallest node's critical step 2 √(m / Σ (k_n + k_s)).
    pub fn new(model: IrregularModel, threads: usize, time_step_safety: f64) -> IrregularStepper {
        let (nn, nb) = (model.nodes(), model.bonds());
        let mut dt = f64::INFINITY;
        for p in 0..nn {
            let k: f64 = model
                .neighbours(p)
                .map(|(k, _, _)| model.kn[k] + model.ks[k])
                .sum();
            if k > 0.0 {
                dt = dt.min(2.0 * (model.mass[p] / k).sqrt());
            }
        }
        IrregularStepper {
            bc: vec![FREE; nn],
            rules: Vec::new(),
            dt: time_step_safety * dt,
            damping: 0.6,
            shear_damage: false,
            scratch: Scratch {
                eps: vec![[0.0; 3]; nn],
                t: vec![[0.0; 3]; nn],
                s: vec![[0.0; 3]; nb],
                f: vec![[0.0; 2]; nb],
                moved: vec![0; nb],
                bond_blocks: vec![StepEnergies::default(); nb.div_ceil(BLOCK)],
                node_blocks: vec![StepEnergies::default(); nn.div_ceil(BLOCK)],
            },
            model,
            passes: Passes::new(threads),
        }
    }

    /// Threads the passes run on.
    pub fn threads(&self) -> usize {
        self.passes.threads()
    }

    /// Runs `f(lo, hi)` over `0..n` cut into whole blocks, one contiguous part per thread.
    fn parts<F: Fn(usize, usize) + Sync>(&self, n: usize, f: F) {
        self.passes.run(n, f)
    }

    /// The forces' passes 1–4 at `state`: the strains, the damage (grown into `state.damage`
    /// when `grow`), S, T and the pair forces; returns the bonds' energies when `energies`.
    fn bond_passes(
        &mut self,
        state: &mut IrregularState,
        grow: bool,
        energies: bool,
    ) -> StepEnergies {
        let m = &self.model;
        let (nn, nb) = (m.nodes(), m.bonds());
        let (ux, uy) = (&state.ux[..], &state.uy[..]);
        let eps = Out(self.scratch.eps.as_mut_ptr());
        self.parts(nn, |lo, hi| strain_pass(m, ux, uy, eps, lo, hi));
        let eps = &self.scratch.eps[..];
        let law = LawOut {
            s: Out(self.scratch.s.as_mut_ptr()),
            damage: Out(state.damage.as_mut_ptr()),
            moved: Out(self.scratch.moved.as_mut_ptr()),
            blocks: Out(self.scratch.bond_blocks.as_mut_ptr()),
        };
        let shear_damage = self.shear_damage;
        self.parts(nb, |lo, hi| {
            law_pass(m, ux, uy, eps, law, lo, hi, grow, energies, shear_damage)
        });
        let s = &self.scratch.s[..];
        let t_out = Out(self.scratch.t.as_mut_ptr());
        self.parts(nn, |lo, hi| tensor_pass(m, s, t_out, lo, hi));
        let t = &self.scratch.t[..];
        let damage = &state.damage[..];
        let f_out = Out(self.scratch.f.as_mut_ptr());
        self.parts(nb, |lo, hi| {
            pair_force_pass(m, ux, uy, t, damage, f_out, lo, hi)
        });
        // Dissipation is booked every step (it is no state to read later); the rest on request.
        let mut total = StepEnergies::default();
        for b in &self.scratch.bond_blocks {
            if energies {
                total.add(b);
            } else {
                total.dissipated += b.dissipated;
            }
        }
        total
    }

    /// Node p's internal force (N) from the last step's (or `forces`') bond forces.
    pub fn node_force(&self, p: usize) -> [f64; 2] {
        gather(&self.model, &self.scratch.f, p)
    }

    /// The internal force on every node (N) at `state` without moving or damaging anything;
    /// returns the bonds' stored energy.
    /// (`state` is taken mutably for the passes' sake; nothing in it changes.)
    pub fn forces(&mut self, state: &mut IrregularState, out: &mut [[f64; 2]]) -> f64 {
        let e = self.bond_passes(state, false, true);
        for (p, o) in out.iter_mut().enumerate() {
            *o = gather(&self.model, &self.scratch.f, p);
        }
        e.strain
    }

    /// One explicit step at loading rate `rate` (prescribed velocities are scaled by it); the
    /// energies are summed only when `energies` (a run checks them every few steps).
    pub fn step(&mut self, state: &mut IrregularState, rate: f64, energies: bool) -> StepEnergies {
        let want = energies;
        let mut energies = self.bond_passes(state, true, want);
        // 5. Gather, boundary conditions, damping, move.
        let nn = self.model.nodes();
        let (dt, alpha) = (self.dt, self.damping);
        let out = [
            Out(state.ux.as_mut_ptr()),
            Out(state.uy.as_mut_ptr()),
            Out(state.vx.as_mut_ptr()),
            Out(state.vy.as_mut_ptr()),
        ];
        let blocks = Out(self.scratch.node_blocks.as_mut_ptr());
        let this = &*self;
        this.parts(nn, |lo, hi| {
            for blk in (lo..hi).step_by(BLOCK) {
                let mut e = StepEnergies::default();
                for p in blk..(blk + BLOCK).min(hi) {
                    let f = gather(&this.model, &this.scratch.f, p);
                    let mass = this.model.mass[p];
                    let rule = this.bc[p];
                    if rule == FREE {
                        let dt_m = dt / mass;
                        for d in 0..2 {
                            // SAFETY: p in this part's range.
                            let v_old = unsafe { out[2 + d].read(p) };
                            let damp = alpha * f[d].abs() * sgn(v_old);
                            let v = v_old + (f[d] - damp) * dt_m;
                            e.damping += damp * (0.5 * (v_old + v)) * dt;
                            unsafe {
                                out[2 + d].write(p, v);
                                out[d].write(p, out[d].read(p) + v * dt);
                            }
                            e.kinetic += 0.5 * mass * v * v;
                        }
                        continue;
                    }
                    for d in 0..2 {
                        let dof = if rule == FREE {
                            Dof::Free
                        } else if d == 0 {
                            this.rules[rule as usize].x
                        } else {
                            this.rules[rule as usize].y
                        };
                        // SAFETY: p in this part's range; u and v are distinct arrays.
                        let v_old = unsafe { out[2 + d].read(p) };
                        let v_new = dof_velocity(dof, f[d], v_old, mass, dt, alpha, rate, &mut e);
                        unsafe {
                            out[2 + d].write(p, v_new);
                            out[d].write(p, out[d].read(p) + v_new * dt);
                        }
                        e.kinetic += 0.5 * mass * v_new * v_new;
                    }
                }
                unsafe { blocks.write(blk / BLOCK, e) };
            }
        });
        for b in &self.scratch.node_blocks {
            energies.kinetic += b.kinetic;
            energies.damping += b.damping;
            energies.external_work += b.external_work;
        }
        state.time_s += dt;
        self.refit_moved(state);
        energies
    }

    /// Refits the clusters of both ends of every bond whose fade weight moved, in bond order.
    fn refit_moved(&mut self, state: &IrregularState) {
        for k in 0..self.model.bonds() {
            if self.scratch.moved[k] != 0 {
                self.scratch.moved[k] = 0;
                let (i, j) = (self.model.a[k] as usize, self.model.b[k] as usize);
                self.model.refit(i, &state.damage);
                self.model.refit(j, &state.damage);
            }
        }
    }

    /// Stored energy of every bond at `state` (J), summed in block order.
    /// (`state` unchanged, as in `forces`.)
    pub fn strain_energy(&mut self, state: &mut IrregularState) -> f64 {
        self.bond_passes(state, false, true).strain
    }
}

/// Pass 1: ε_p = sym Σ_k (u_k − u_p) ⊗ w_p→k over p's adjacency.
#[inline(never)]
fn strain_pass(
    m: &IrregularModel,
    ux: &[f64],
    uy: &[f64],
    eps: Out<[f64; 3]>,
    lo: usize,
    hi: usize,
) {
    for p in lo..hi {
        let (e0, e1) = (m.adj_start[p] as usize, m.adj_start[p + 1] as usize);
        let (upx, upy) = (ux[p], uy[p]);
        let (mut exx, mut eyy, mut exy) = (0.0, 0.0, 0.0);
        for (&q, w) in m.adj_other[e0..e1].iter().zip(&m.adj_w[e0..e1]) {
            let (dx, dy) = (ux[q as usize] - upx, uy[q as usize] - upy);
            exx += dx * w[0];
            eyy += dy * w[1];
            exy += dx * w[1] + dy * w[0];
        }
        // SAFETY: p in this part's range.
        unsafe { eps.write(p, [exx, eyy, 0.5 * exy]) };
    }
}

/// Pass 2's outputs.
#[derive(Clone, Copy)]
struct LawOut {
    s: Out<[f64; 3]>,
    damage: Out<f32>,
    moved: Out<u8>,
    blocks: Out<StepEnergies>,
}

/// Pass 2: each bond's deformation, damage and shear tensor S, and (with `energies`) its stored
/// energy and the dissipation of its damage growth, summed per block.
#[inline(never)]
#[allow(clippy::too_many_arguments)]
fn law_pass(
    m: &IrregularModel,
    ux: &[f64],
    uy: &[f64],
    eps: &[[f64; 3]],
    out: LawOut,
    lo: usize,
    hi: usize,
    grow: bool,
    energies: bool,
    shear_damage: bool,
) {
    for blk in (lo..hi).step_by(BLOCK) {
        let mut e = StepEnergies::default();
        for k in blk..(blk + BLOCK).min(hi) {
            let (i, j) = (m.a[k] as usize, m.b[k] as usize);
            let du = [ux[j] - ux[i], uy[j] - uy[i]];
            let (ei, ej) = (eps[i], eps[j]);
            let es = [ei[0] + ej[0], ei[1] + ej[1], ei[2] + ej[2]];
            // SAFETY: k in this part's range.
            let d_old = unsafe { out.damage.read(k) };
            let n = m.n[k];
            // An intact bond short of its peak: the law's answer without the law (the same bits
            // as `bond_shear_response`'s, where keep is 1 and nothing is closed).
            if d_old == 0.0 && !shear_damage {
                let (un, _) = normal_part(n, du, m.rot[k]);
                #[allow(clippy::neg_cmp_op_on_partial_ord)]
                if !(un >= m.peak[k]) {
                    let (us, us2) = shear_part(n, es, m.len[k]);
                    let a = 1.0 * (m.ks[k] * m.len[k]);
                    let sk = [
                        a * (us[0] * n[0]),
                        a * (us[1] * n[1]),
                        a * (0.5 * (us[0] * n[1] + us[1] * n[0])),
                    ];
                    unsafe { out.s.write(k, sk) };
                    if energies {
                        e.strain += 0.5 * 1.0 * (m.kn[k] * un * un + m.ks[k] * us2);
                    }
                    continue;
                }
            }
            let c = m.class(k);
            let r = bond_shear_response(&c, m.zeta[k], d_old, n, du, es, m.len[k], shear_damage);
            unsafe {
                out.s.write(k, r.s);
                if grow && r.damage > d_old {
                    e.dissipated += 0.5 * (r.damage - d_old) as f64 * r.dissipation;
                    out.moved
                        .write(k, u8::from(m.fade.weight(r.damage) != m.fade.weight(d_old)));
                    out.damage.write(k, r.damage);
                }
            }
            if energies {
                e.strain += r.energy;
            }
        }
        // SAFETY: the block belongs to this part (parts are cut at whole blocks).
        unsafe { out.blocks.write(blk / BLOCK, e) };
    }
}

/// Pass 3: T_p = ½ Σ S over p's bonds.
#[inline(never)]
fn tensor_pass(m: &IrregularModel, s: &[[f64; 3]], t: Out<[f64; 3]>, lo: usize, hi: usize) {
    for p in lo..hi {
        let (e0, e1) = (m.adj_start[p] as usize, m.adj_start[p + 1] as usize);
        let mut sum = [0.0; 3];
        for &entry in &m.adj[e0..e1] {
            let sk = s[(entry >> 1) as usize];
            sum[0] += sk[0];
            sum[1] += sk[1];
            sum[2] += sk[2];
        }
        // SAFETY: p in this part's range.
        unsafe { t.write(p, [0.5 * sum[0], 0.5 * sum[1], 0.5 * sum[2]]) };
    }
}

/// Pass 4: the pair force on each bond's a (its b takes the opposite).
#[inline(never)]
#[allow(clippy::too_many_arguments)]
fn pair_force_pass(
    m: &IrregularModel,
    ux: &[f64],
    uy: &[f64],
    t: &[[f64; 3]],
    damage: &[f32],
    f: Out<[f64; 2]>,
    lo: usize,
    hi: usize,
) {
    // Every array cut to the part's range up front, so that the loop indexes nothing twice.
    let r = lo..hi;
    let bonds = m.a[r.clone()]
        .iter()
        .zip(&m.b[r.clone()])
        .zip(&m.kn[r.clone()])
        .zip(&m.rot[r.clone()])
        .zip(&m.n[r.clone()])
        .zip(&m.w_ab[r.clone()])
        .zip(&m.w_ba[r.clone()])
        .zip(&damage[r]);
    for (k, (((((((&i, &j), &kn), &rot), &n), &wa), &wb), &d)) in (lo..).zip(bonds) {
        let (i, j) = (i as usize, j as usize);
        let du = [ux[j] - ux[i], uy[j] - uy[i]];
        let keep = 1.0 - d as f64;
        let force = variational_force(kn, rot, m.closure, keep, n, du, t[i], wa, t[j], wb);
        // SAFETY: k in this part's range.
        unsafe { f.write(k, force) };
    }
}

/// A boundary dof's new velocity from its force `f` (N) and old velocity: the local damping of
/// Eqs. 24–26 on a free or forced dof (the force's work booked as external), zero on a fixed one,
/// the prescribed velocity × `rate` on a driven one (the work of its inertia and its force
/// booked as external).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn dof_velocity(
    dof: Dof,
    f: f64,
    v_old: f64,
    mass: f64,
    dt: f64,
    alpha: f64,
    rate: f64,
    e: &mut StepEnergies,
) -> f64 {
    match dof {
        Dof::Free | Dof::Force(_) => {
            let f_ext = if let Dof::Force(fe) = dof { fe } else { 0.0 };
            let ft = f + f_ext;
            let damp = alpha * ft.abs() * sgn(v_old);
            let v = v_old + (ft - damp) * (dt / mass);
            let v_mid = 0.5 * (v_old + v);
            e.damping += damp * v_mid * dt;
            e.external_work += f_ext * v_mid * dt;
            v
        }
        Dof::Fixed => 0.0,
        Dof::Velocity(v_ref) => {
            let v = v_ref * rate;
            e.external_work += (mass * (v - v_old) - f * dt) * (0.5 * (v_old + v));
            v
        }
    }
}

/// Node p's internal force: its bonds' pair forces with their signs, in adjacency order.
#[inline(always)]
fn gather(m: &IrregularModel, f: &[[f64; 2]], p: usize) -> [f64; 2] {
    gather_adjacency(&m.adj_start, &m.adj, f, p)
}

/// The same over any adjacency of `bond << 1 | (p is b)` entries.
#[inline(always)]
pub(super) fn gather_adjacency(
    adj_start: &[u32],
    adj: &[u32],
    f: &[[f64; 2]],
    p: usize,
) -> [f64; 2] {
    let (e0, e1) = (adj_start[p] as usize, adj_start[p + 1] as usize);
    let (mut fx, mut fy) = (0.0, 0.0);
    for &entry in &adj[e0..e1] {
        // + at the bond's a, − at its b, by the sign bit: exact, so the same sum as adding or
        // subtracting (and cheaper than multiplying by ±1.0 made from the bit).
        let flip = u64::from(entry & 1) << 63;
        let fk = f[(entry >> 1) as usize];
        fx += f64::from_bits(fk[0].to_bits() ^ flip);
        fy += f64::from_bits(fk[1].to_bits() ^ flip);
    }
    [fx, fy]
}
