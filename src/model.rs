//! The assembled lattice model: static data (lattice, bond and particle classes, boundary
//! conditions, heterogeneity) and the dynamic state, all as flat arrays.

use crate::cluster::{
    cluster_weights, ClusterTable, CustomCursor, CustomWeights, Fade, Weights, CUSTOM,
};
use crate::lattice::{Lattice, ABSENT, DIRS};
use crate::law::Envelope;
use serde::{Deserialize, Serialize};

/// Stiffness and failure law shared by many bonds (one per pair of materials).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BondClass {
    pub kn: f64,
    pub ks: f64,
    pub normal: Envelope,
    /// Damage from |u_s| (Eq. 10); `Envelope::ELASTIC` when shear does not damage.
    pub shear: Envelope,
}

/// One degree of freedom's boundary condition.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Dof {
    Free,
    Fixed,
    /// Prescribed velocity (m/s) at loading rate 1; the loading control scales it.
    Velocity(f64),
    /// Free, with an external force (N) besides the bonds': the run sets it before each step
    /// (the exterior rock of `src/exterior.rs`), and its work is external work.
    Force(f64),
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BcRule {
    pub x: Dof,
    pub y: Dof,
}

/// Marks a site without boundary condition in `bc_slot`.
pub const NO_BC: u32 = u32::MAX;

#[derive(Clone, Debug)]
pub struct Model {
    pub lattice: Lattice,
    pub thickness_m: f64,
    pub classes: Vec<BondClass>,
    /// Class per bond, layout `dir · sites + owner`.
    pub bond_class: Vec<u8>,
    /// Weibull factor ζ per bond (1 when homogeneous).
    pub zeta: Vec<f32>,
    /// Particle mass per material.
    pub mass: Vec<f64>,
    pub bc_rules: Vec<BcRule>,
    /// Per site: index into `bc_sites`, or `NO_BC`. Slots are in site order.
    pub bc_slot: Vec<u32>,
    /// Sites with a boundary condition, in site order, with their rule.
    pub bc_sites: Vec<(u32, u16)>,
    pub table: ClusterTable,
    /// How a damaged bond's weight in its ends' strain clusters fades.
    pub fade: Fade,
    pub bond_kinematics: BondKinematics,
    pub shear_force: ShearForce,
    /// What a damaged bond carries in compression (`law.crack_closure`, `law.friction`).
    pub contact: Contact,
}

/// Crack closure: a damaged or broken bond whose normal deformation is compressive carries the
/// intact normal force k_n u_n, and a broken one in compression carries shear up to μ |F_n|.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    pub closure: bool,
    pub friction: f64,
}

impl Model {
    pub fn sites(&self) -> usize {
        self.lattice.sites()
    }

    /// First bc slot of row j (slots are sorted by site, so a row's slots are contiguous).
    pub fn row_slot_start(&self) -> Vec<usize> {
        let nx = self.lattice.nx;
        let mut starts = vec![0usize; self.lattice.ny + 1];
        let mut k = 0;
        for (j, st) in starts.iter_mut().enumerate() {
            while k < self.bc_sites.len() && (self.bc_sites[k].0 as usize) < j * nx {
                k += 1;
            }
            *st = k;
        }
        starts
    }

    /// Assign boundary conditions: `pick(site) -> Option<rule index>`.
    pub fn set_bcs(&mut self, rules: Vec<BcRule>, mut pick: impl FnMut(usize) -> Option<u16>) {
        self.bc_rules = rules;
        self.bc_sites.clear();
        self.bc_slot = vec![NO_BC; self.sites()];
        for s in 0..self.sites() {
            if self.lattice.site_material[s] == ABSENT {
                continue;
            }
            if let Some(r) = pick(s) {
                self.bc_slot[s] = self.bc_sites.len() as u32;
                self.bc_sites.push((s as u32, r));
            }
        }
    }

    /// The cluster of site `s` from the bonds' damage: its mask (with [`CUSTOM`] set when a member
    /// has a fractional weight) and, then, its weights.
    pub fn site_cluster(&self, damage: &[f32], s: usize) -> (u8, Option<Weights>) {
        let lat = &self.lattice;
        if !lat.is_present(s) {
            return (0, None);
        }
        let mut c = [0.0; 6];
        let mut mask = 0u8;
        let mut partial = false;
        for (k, ck) in c.iter_mut().enumerate() {
            if lat.has_bond(s, k) {
                *ck = self.fade.weight(damage[lat.bond_index(s, k)]);
                if *ck > 0.0 {
                    mask |= 1 << k;
                    partial |= *ck < 1.0;
                }
            }
        }
        if partial {
            (mask | CUSTOM, Some(cluster_weights(&c, lat.d)))
        } else {
            (mask, None)
        }
    }

    /// Cluster masks and custom weights of every site.
    pub fn clusters(&self, damage: &[f32]) -> (Vec<u8>, CustomWeights) {
        let mut masks = vec![0u8; self.sites()];
        let mut custom = CustomWeights::default();
        for (s, m) in masks.iter_mut().enumerate() {
            let (mask, w) = self.site_cluster(damage, s);
            *m = mask;
            custom.set(s, w);
        }
        (masks, custom)
    }

    /// The weights of site `s` with mask `mask`; `custom` walks the kept weights of fading sites
    /// (the sites asked for must not decrease).
    #[inline]
    pub fn weights<'a>(&'a self, custom: &mut CustomCursor<'a>, s: usize, mask: u8) -> &'a Weights {
        if mask & CUSTOM != 0 {
            custom.get(s)
        } else {
            &self.table.w[mask as usize]
        }
    }

    /// Bytes of static per-particle and per-bond data (for the benchmark's memory figures).
    pub fn static_bytes(&self) -> (usize, usize) {
        let ns = self.sites();
        let per_site = ns * (1 /*material*/ + 1 /*bond_present*/ + 4/*bc_slot*/);
        let per_bond = 3 * ns * (1 /*class*/ + 4/*zeta*/);
        (per_site, per_bond)
    }
}

/// The dynamic state of a run.
#[derive(Clone, Debug)]
pub struct State {
    pub ux: Vec<f64>,
    pub uy: Vec<f64>,
    pub vx: Vec<f64>,
    pub vy: Vec<f64>,
    /// Largest damage so far per bond (rounded up to f32 so it never decreases).
    pub damage: Vec<f32>,
    /// Cluster membership per site (6 bits, and [`CUSTOM`] for a fractional member).
    pub mask: Vec<u8>,
    /// The weights of the sites flagged [`CUSTOM`].
    pub custom: CustomWeights,
    pub step: u64,
    pub time_s: f64,
}

impl State {
    pub fn new(model: &Model) -> State {
        let ns = model.sites();
        let mut damage = vec![0f32; 3 * ns];
        // Missing bonds are "broken" so that they carry nothing and stay out of every cluster.
        for s in 0..ns {
            for k in 0..3 {
                if model.lattice.bond_present[s] & (1 << k) == 0 {
                    damage[k * ns + s] = 1.0;
                }
            }
        }
        let (mask, custom) = model.clusters(&damage);
        State {
            ux: vec![0.0; ns],
            uy: vec![0.0; ns],
            vx: vec![0.0; ns],
            vy: vec![0.0; ns],
            damage,
            mask,
            custom,
            step: 0,
            time_s: 0.0,
        }
    }

    /// Bytes of dynamic per-site and per-bond state: displacement and velocity (the step moves
    /// the displacements in place, so there is no second buffer), cluster mask, damage.
    pub fn bytes(&self) -> (usize, usize) {
        let ns = self.ux.len();
        (ns * (4 * 8 + 1), self.damage.len() * 4)
    }
}

/// The force of the shear springs, whose deformation u_s = l (ε n − (nᵀ ε n) n) comes from the
/// least-squares strains ε of both ends' clusters.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ShearForce {
    /// −∂Φ_s/∂u of the shear energy Φ_s = Σ ½ (1 − D) k_s |u_s|², spread over the clusters that
    /// define it: conservative, so the energy balance closes (docs/model.md).
    #[default]
    Variational,
    /// The paper's: (1 − D) k_s u_s on the bond's two ends only. It derives from no potential and
    /// creates or absorbs energy (docs/equations.md, "Known numerical pitfalls").
    Published,
}

/// The normal deformation of a bond of length l whose far end moved by Δu relative to its owner.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum BondKinematics {
    /// u_n = Δu·n + (Δu·t)²/(2l): the stretch to second order, so that a rigid rotation reads no
    /// deformation (to O(θ⁴)); the normal force follows the turned bond. Small strains are
    /// unchanged to first order (docs/model.md).
    #[default]
    SecondOrder,
    /// u_n = Δu·n, the paper's Eq. 13: a rotation θ reads a compression l θ²/2.
    Linear,
}

/// The model's particles numbered compactly, with their neighbours and an explicit bond list:
/// the plain view of the lattice that the reference step and the static solver work on (the
/// fast kernel works on the lattice's sites directly).
pub struct ParticleGraph {
    /// Site of each particle, in lattice order.
    pub site: Vec<usize>,
    pub pos: Vec<[f64; 2]>,
    /// Neighbour particle per direction, if it exists.
    pub nb: Vec<[Option<usize>; 6]>,
    /// Bonds: (i, j, direction from i), in the kernel's order (by site, then direction).
    pub bonds: Vec<(usize, usize, usize)>,
    /// Bond index per particle per direction.
    pub bond_of: Vec<[Option<usize>; 6]>,
    pub bond_class: Vec<usize>,
    pub zeta: Vec<f64>,
    /// Each particle's boundary rule (free where it has none).
    pub rule: Vec<BcRule>,
}

impl Model {
    pub fn particle_graph(&self) -> ParticleGraph {
        let lat = &self.lattice;
        let site: Vec<usize> = lat.particles().collect();
        let pos: Vec<[f64; 2]> = site.iter().map(|&s| lat.position(s)).collect();
        let key = |p: [f64; 2]| {
            (
                ((p[0] - lat.x0) / lat.d * 2.0).round() as i64,
                ((p[1] - lat.y0) / lat.h).round() as i64,
            )
        };
        let index: std::collections::HashMap<(i64, i64), usize> =
            pos.iter().enumerate().map(|(i, &p)| (key(p), i)).collect();
        let nb: Vec<[Option<usize>; 6]> = pos
            .iter()
            .map(|p| {
                let mut a = [None; 6];
                for (k, dir) in DIRS.iter().enumerate() {
                    let q = [p[0] + dir[0] * lat.d, p[1] + dir[1] * lat.d];
                    a[k] = index.get(&key(q)).copied();
                }
                a
            })
            .collect();
        let ns = lat.sites();
        let mut bonds = Vec::new();
        let mut bond_of = vec![[None; 6]; pos.len()];
        let mut bond_class = Vec::new();
        let mut zeta = Vec::new();
        for (i, &s) in site.iter().enumerate() {
            for k in 0..3 {
                if lat.bond_present[s] & (1 << k) != 0 {
                    let j = nb[i][k].unwrap_or_else(|| {
                        panic!(
                            "bonded neighbour of site {s} dir {k} at {:?} not found",
                            pos[i]
                        )
                    });
                    bond_of[i][k] = Some(bonds.len());
                    bond_of[j][k + 3] = Some(bonds.len());
                    bonds.push((i, j, k));
                    bond_class.push(self.bond_class[k * ns + s] as usize);
                    zeta.push(self.zeta[k * ns + s] as f64);
                }
            }
        }
        let rule = site
            .iter()
            .map(|&s| {
                if self.bc_slot[s] == NO_BC {
                    BcRule {
                        x: Dof::Free,
                        y: Dof::Free,
                    }
                } else {
                    self.bc_rules[self.bc_sites[self.bc_slot[s] as usize].1 as usize]
                }
            })
            .collect();
        ParticleGraph {
            site,
            pos,
            nb,
            bonds,
            bond_of,
            bond_class,
            zeta,
            rule,
        }
    }
}
