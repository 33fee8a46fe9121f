//! The irregular lattice's mechanics: each bond's springs and law from its own geometry, each
//! node's mass from its Voronoi cell, each node's strain cluster from its own neighbours, and the
//! adjacency the step gathers over (docs/model.md, "The irregular lattice's stiffness").
//!
//! Everything is a flat array: bonds in the triangulation's Morton order, nodes in theirs, and a
//! compressed adjacency (`adj_start`, `adj`) listing each node's bonds in bond order, so that every
//! pass of the step either computes one thing per bond or gathers a fixed list per node: no
//! scatter, no atomics, the same sums in the same order on any thread count and target.

use super::{Bonds, Nodes};
use crate::cluster::Fade;
use crate::kernel::KClass;
use crate::law::Envelope;
use crate::material::{MacroMaterial, Plane};
use crate::params::stiffness_half;
use nalgebra::{Matrix2, Vector2};

/// How each bond's spring stiffness follows from the lattice's geometry (derivation and figures:
/// docs/model.md, "The irregular lattice's stiffness").
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StiffnessRule {
    /// k = κ Δ f / l (f the bond's Voronoi facet): strain-energy equivalence over each bond's own
    /// share ½ l f of the area. The regular lattice's k at f / l = 1/√3.
    Facet,
    /// One k for all bonds of a material, from the global Σ l² / A (Eq. 31 with the lattice's
    /// own sum).
    Global,
    /// k from each end node's own Σ ½ l² over its cell, sum of halves.
    PerNode,
}

/// A material as the irregular lattice needs it: elastic constants, density and (for concrete) the
/// micro-strength ϑ σ_t, γ and the CZM opening from which each bond's envelope follows its length.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NodeMaterial {
    pub macro_: MacroMaterial,
    /// (γ ϑ σ_t / E, u_f, 0.6 G_F / (ξ ϑ σ_t)): a bond of length l peaks at u_n* = γ l ϑσ_t/E, its
    /// u′ = u_n* + u_f and δ2 u′ = u_n* + the third; `None` for a material that never fails.
    pub law: Option<[f64; 3]>,
}

impl NodeMaterial {
    /// Concrete with the quasi-brittle law's factors: s = ϑ σ_t, (γ s / E, (8 − 2.4/ξ) G_F / s,
    /// 0.6 G_F / (ξ s)), the regular lattice's micro-parameters per unit length (src/params.rs).
    pub fn concrete(macro_: MacroMaterial, f: &crate::params::QuasiBrittleFactors) -> NodeMaterial {
        let s = f.theta * macro_.tensile_strength_pa;
        let g_f = macro_.fracture_energy_n_m;
        NodeMaterial {
            macro_,
            law: Some([
                f.gamma * s / macro_.youngs_modulus_pa,
                (8.0 - 2.4 / f.xi) * g_f / s,
                0.6 * g_f / (f.xi * s),
            ]),
        }
    }

    /// The bond law of a bond of length `l` in this material (docs/equations.md's micro-parameters
    /// with l for D).
    pub fn envelope(&self, l: f64) -> Envelope {
        match self.law {
            None => Envelope::ELASTIC,
            Some([peak_per_l, u_f, turn]) => {
                let un_star = peak_per_l * l;
                let uu = un_star + u_f;
                Envelope::quasi_brittle(uu, un_star / uu, (un_star + turn) / uu)
            }
        }
    }
}

/// The irregular lattice with its springs: nodes and bonds as structures of arrays.
#[derive(Clone, Debug)]
pub struct IrregularModel {
    /// Node positions (m).
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub mass: Vec<f64>,
    pub on_face: Vec<bool>,
    /// Bond ends, a < b.
    pub a: Vec<u32>,
    pub b: Vec<u32>,
    /// Unit vector from a to b, length, and the second-order kinematics' 1/(2l) (0 for linear).
    pub n: Vec<[f64; 2]>,
    pub len: Vec<f64>,
    pub rot: Vec<f64>,
    /// k_n, k_s (N/m).
    pub kn: Vec<f64>,
    pub ks: Vec<f64>,
    /// The normal envelope (u′, δ1, δ2); u′ = ∞ for a bond that never fails.
    pub envelope: Vec<[f64; 3]>,
    /// Weibull factor ζ of u′ (1 when homogeneous); set through `set_zeta`.
    pub zeta: Vec<f64>,
    /// δ1 ζ u′: the stretch at which the bond's damage starts (∞ for one that never fails).
    pub peak: Vec<f64>,
    /// Node p's bonds are the entries `adj_start[p]..adj_start[p + 1]` of the adjacency, in bond
    /// order: each `bond << 1 | (p is b)` (`adj`, whose bit gives the sign of the bond's pair
    /// force on p), the other node and its weight in p's cluster, so that the step's gathers run
    /// without a branch.
    pub adj_start: Vec<u32>,
    pub adj: Vec<u32>,
    pub adj_other: Vec<u32>,
    pub adj_w: Vec<[f64; 2]>,
    /// Weight of b in a's strain cluster, and of a in b's (1/m).
    pub w_ab: Vec<[f64; 2]>,
    pub w_ba: Vec<[f64; 2]>,
    pub thickness_m: f64,
    pub fade: Fade,
    pub closure: bool,
    pub friction: f64,
}

/// Options of the irregular model besides its geometry and materials.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MechanicsOptions {
    pub plane: Plane,
    pub thickness_m: f64,
    pub rule: StiffnessRule,
    pub second_order: bool,
    pub fade: Fade,
    pub closure: bool,
    pub friction: f64,
    /// Each bond's softening stretched about its peak so that breaking it dissipates
    /// G_F × facet × Δ × `FACET_ENERGY_SHARE` (docs/model.md, "The irregular lattice's
    /// fracture energy").
    pub energy_regularised: bool,
    /// Springs from the calibrated input constants (`calibration::input_constants`), so that the
    /// relaxed lattice has the materials' E and ν; off only for the calibration's own blocks.
    pub calibrated: bool,
}

impl IrregularModel {
    /// Springs, masses and clusters for `nodes` and `bonds`, with `materials[m]` the material of
    /// index m (`nodes.material`).
    pub fn new(
        nodes: &Nodes,
        bonds: &Bonds,
        materials: &[NodeMaterial],
        opt: MechanicsOptions,
    ) -> Result<IrregularModel, String> {
        let nn = nodes.len();
        let ratio = nodes.min_distance_m / nodes.d_m;
        // Each material's constants as the springs take them.
        let inputs: Vec<(f64, f64)> = materials
            .iter()
            .map(|m| {
                let (e, nu) = (m.macro_.youngs_modulus_pa, m.macro_.poisson_ratio);
                if opt.calibrated {
                    super::calibration::input_constants(ratio, e, nu, opt.plane)
                } else {
                    Ok((e, nu))
                }
            })
            .collect::<Result<_, _>>()?;
        let nb = bonds.len();
        let coeff = super::geometric_coefficient(nodes, bonds);
        // The regular lattice's Σ l² per area (per unit thickness): stiffness_half's α Δ.
        let alpha_regular = 2.0 * 3f64.sqrt();
        let mut normals = Vec::with_capacity(nb);
        let mut kn = Vec::with_capacity(nb);
        let mut ks = Vec::with_capacity(nb);
        let mut rot = Vec::with_capacity(nb);
        let mut envelope = Vec::with_capacity(nb);
        for k in 0..nb {
            let (i, j) = (bonds.a[k] as usize, bonds.b[k] as usize);
            let (dx, dy) = (nodes.x[j] - nodes.x[i], nodes.y[j] - nodes.y[i]);
            let l = bonds.length_m[k];
            normals.push([dx / l, dy / l]);
            let (mi, mj) = (
                &materials[nodes.material[i] as usize],
                &materials[nodes.material[j] as usize],
            );
            let half = |p: usize| {
                let (e, nu) = inputs[nodes.material[p] as usize];
                stiffness_half(e, nu, opt.plane, opt.thickness_m)
            };
            let (hi, hj) = (half(i), half(j));
            // Each end's half scaled from the regular lattice's geometry to this bond's.
            let (si, sj) = match opt.rule {
                StiffnessRule::Facet => {
                    let s = 3f64.sqrt() * bonds.facet_m[k] / l;
                    (s, s)
                }
                StiffnessRule::Global => {
                    let s = alpha_regular / coeff.global;
                    (s, s)
                }
                StiffnessRule::PerNode => {
                    let s = |p: usize| {
                        let a = coeff.per_node[p];
                        if a > 0.0 {
                            alpha_regular / a
                        } else {
                            1.0
                        }
                    };
                    (s(i), s(j))
                }
            };
            kn.push(hi.0 * si + hj.0 * sj);
            ks.push(hi.1 * si + hj.1 * sj);
            rot.push(if opt.second_order { 0.5 / l } else { 0.0 });
            let share = opt.energy_regularised.then_some(FACET_ENERGY_SHARE);
            let e = bond_envelope(mi, mj, l, bonds.facet_m[k] * opt.thickness_m, kn[k], share);
            envelope.push([e.u_ultimate_m, e.delta1, e.delta2]);
        }
        let mass = node_masses(nodes, bonds, materials, opt.thickness_m);
        let (adj_start, adj) = adjacency(nn, &bonds.a, &bonds.b);
        let adj_other = adj
            .iter()
            .map(|&e| {
                let k = (e >> 1) as usize;
                if e & 1 == 0 {
                    bonds.b[k]
                } else {
                    bonds.a[k]
                }
            })
            .collect();
        let adj_w = vec![[0.0; 2]; adj.len()];
        let mut model = IrregularModel {
            x: nodes.x.clone(),
            y: nodes.y.clone(),
            mass,
            on_face: nodes.on_face.clone(),
            a: bonds.a.clone(),
            b: bonds.b.clone(),
            n: normals,
            len: bonds.length_m.clone(),
            rot,
            kn,
            ks,
            envelope,
            zeta: vec![1.0; nb],
            peak: Vec::new(),
            adj_start,
            adj,
            adj_other,
            adj_w,
            w_ab: vec![[0.0; 2]; nb],
            w_ba: vec![[0.0; 2]; nb],
            thickness_m: opt.thickness_m,
            fade: opt.fade,
            closure: opt.closure,
            friction: opt.friction,
        };
        model.set_zeta(vec![1.0; nb]);
        let intact = vec![0.0f32; nb];
        for p in 0..nn {
            model.refit(p, &intact);
        }
        Ok(model)
    }

    /// Sets each bond's Weibull factor ζ (its u′ is ζ u′) and the peaks that follow.
    pub fn set_zeta(&mut self, zeta: Vec<f64>) {
        assert_eq!(zeta.len(), self.bonds(), "one ζ per bond");
        self.peak = self
            .envelope
            .iter()
            .zip(&zeta)
            .map(|(&[uu, d1, _], &z)| d1 * (z * uu))
            .collect();
        self.zeta = zeta;
    }

    pub fn nodes(&self) -> usize {
        self.x.len()
    }
    pub fn bonds(&self) -> usize {
        self.a.len()
    }

    /// Node p's bonds as (bond, other node, p is the bond's a).
    #[inline(always)]
    pub fn neighbours(&self, p: usize) -> impl Iterator<Item = (usize, usize, bool)> + '_ {
        let (s, e) = (self.adj_start[p] as usize, self.adj_start[p + 1] as usize);
        self.adj[s..e].iter().map(move |&entry| {
            let k = (entry >> 1) as usize;
            if entry & 1 == 0 {
                (k, self.b[k] as usize, true)
            } else {
                (k, self.a[k] as usize, false)
            }
        })
    }

    /// Recomputes node p's cluster weights from its bonds' damage: the weighted least-squares fit
    /// of a linear field over p (weight 1) and its neighbours (each its bond's fade weight), scaled
    /// by min(1, Σc − 2) as the regular lattice's (src/cluster.rs says why); zero where the
    /// members cannot fit a plane.
    pub fn refit(&mut self, p: usize, damage: &[f32]) {
        let first = self.adj_start[p] as usize;
        let members: Vec<(usize, bool, f64, Vector2<f64>)> = self
            .neighbours(p)
            .map(|(k, q, is_a)| {
                let c = self.fade.weight(damage[k]);
                let r = Vector2::new(self.x[q] - self.x[p], self.y[q] - self.y[p]);
                (k, is_a, c, r)
            })
            .collect();
        let mut total = 1.0;
        let mut centre = Vector2::zeros();
        for &(_, _, c, r) in &members {
            if c > 0.0 {
                total += c;
                centre += c * r;
            }
        }
        centre /= total;
        let mut m: Matrix2<f64> = centre * centre.transpose();
        for &(_, _, c, r) in &members {
            if c > 0.0 {
                let d = r - centre;
                m += c * (d * d.transpose());
            }
        }
        // Singular relative to the cluster's own size (det scales as length⁴).
        let scale = m.trace();
        let embed = (total - 3.0).clamp(0.0, 1.0);
        let inverse = if embed > 0.0 && m.determinant().abs() > 1e-9 * scale * scale {
            m.try_inverse()
        } else {
            None
        };
        for (e, &(k, is_a, c, r)) in members.iter().enumerate() {
            let w = match inverse {
                Some(minv) if c > 0.0 => {
                    let w = (embed * c) * (minv * (r - centre));
                    [w[0], w[1]]
                }
                _ => [0.0, 0.0],
            };
            self.adj_w[first + e] = w;
            if is_a {
                self.w_ab[k] = w;
            } else {
                self.w_ba[k] = w;
            }
        }
    }

    /// The law's constants of bond k in the form the regular kernel's bond functions take.
    #[inline(always)]
    pub fn class(&self, k: usize) -> KClass {
        let [uu, d1, d2] = self.envelope[k];
        KClass {
            kn: self.kn[k],
            ks: self.ks[k],
            uu,
            d1,
            d2,
            // The shear envelope is the normal one, as the regular lattice's with
            // `law.shear_damage` (read only when the step's `shear_damage` is on).
            suu: uu,
            sd1: d1,
            sd2: d2,
            rot: self.rot[k],
            closure: self.closure,
            friction: self.friction,
        }
    }

    /// Bytes the step keeps per bond (model and state arrays over the bond count).
    pub fn bytes_per_bond(&self) -> f64 {
        // Ends, n, l, rot, k_n, k_s, envelope, ζ, peak, the adjacency (two entries of 4 + 4 + 16
        // bytes), the cluster weights in bond order.
        let per_bond = 4 + 4 + 16 + 8 + 8 + 8 + 8 + 24 + 8 + 8 + 2 * 24 + 16 + 16;
        // State and scratch per bond: damage (4), the shear tensor S (24), the pair force (16).
        let scratch = 4 + 24 + 16;
        let per_node = 8 * 7 + 1 + 4 + 24 + 24;
        (self.bonds() * (per_bond + scratch) + self.nodes() * per_node) as f64
            / self.bonds().max(1) as f64
    }
}

/// The share of G_F × facet × Δ a regularised bond dissipates as it breaks: the crack runs along
/// the Voronoi facets, a zig-zag longer than the straight crack (measured: docs/model.md).
pub const FACET_ENERGY_SHARE: f64 = 1.0;

/// The envelope of a bond of length `l` between materials `mi` and `mj`: the weaker one's (the
/// smaller peak), with `share` (energy regularised) its softening stretched so that breaking
/// it dissipates share × G_F × `facet_area_m2` at normal stiffness `k`.
pub(super) fn bond_envelope(
    mi: &NodeMaterial,
    mj: &NodeMaterial,
    l: f64,
    facet_area_m2: f64,
    k: f64,
    share: Option<f64>,
) -> Envelope {
    let (ei, ej) = (mi.envelope(l), mj.envelope(l));
    let (e, weaker) = if ej.u_peak() < ei.u_peak() {
        (ej, mj)
    } else {
        (ei, mi)
    };
    match share {
        Some(share) if !e.is_elastic() => stretched_to(
            e,
            share * weaker.macro_.fracture_energy_n_m * facet_area_m2 / k,
        ),
        _ => e,
    }
}

/// Each node's mass: its material's density over its Voronoi cell times the thickness.
pub(super) fn node_masses(
    nodes: &Nodes,
    bonds: &Bonds,
    materials: &[NodeMaterial],
    thickness_m: f64,
) -> Vec<f64> {
    (0..nodes.x.len())
        .map(|p| {
            let m = &materials[nodes.material[p] as usize];
            m.macro_.density_kg_m3 * bonds.node_area_m2[p] * thickness_m
        })
        .collect()
}

/// `env` with its post-peak deformations stretched (or shrunk) about the peak so that the area
/// under it per unit stiffness is `target` (m²): the regular lattice's regularisation
/// (`scenario::regularise`) with the bond's own target.
fn stretched_to(env: Envelope, target: f64) -> Envelope {
    let beta = crate::params::BETA;
    let u1 = env.delta1 * env.u_ultimate_m;
    let u2 = env.delta2 * env.u_ultimate_m;
    let uu = env.u_ultimate_m;
    let elastic = 0.5 * u1 * u1;
    let soft = 0.5 * (1.0 + beta) * u1 * (u2 - u1) + 0.5 * beta * u1 * (uu - u2);
    let c = ((target - elastic) / soft).max(1e-3);
    let u2n = u1 + c * (u2 - u1);
    let uun = u1 + c * (uu - u1);
    Envelope::quasi_brittle(uun, u1 / uun, u2n / uun)
}

/// Each node's bonds in bond order, as `bond << 1 | (node is b)`.
pub(super) fn adjacency(nn: usize, a: &[u32], b: &[u32]) -> (Vec<u32>, Vec<u32>) {
    let mut count = vec![0u32; nn + 1];
    for k in 0..a.len() {
        count[a[k] as usize + 1] += 1;
        count[b[k] as usize + 1] += 1;
    }
    for p in 0..nn {
        count[p + 1] += count[p];
    }
    let start = count.clone();
    let mut fill = count;
    let mut adj = vec![0u32; 2 * a.len()];
    for k in 0..a.len() {
        let (i, j) = (a[k] as usize, b[k] as usize);
        adj[fill[i] as usize] = (k as u32) << 1;
        fill[i] += 1;
        adj[fill[j] as usize] = ((k as u32) << 1) | 1;
        fill[j] += 1;
    }
    (start, adj)
}
