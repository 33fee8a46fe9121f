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
//! The step: four passes in a fixed order (bond stretches, node traces, bond forces, node gathers
//! and moves) over fixed blocks, on any number of threads with the same bits. The irregular
//! lattice's run steps it (`crate::sim::Engine::Irregular`); `step.rs` is the bond-list DLSM step
//! it was measured against.

use super::mechanics::{adjacency, bond_envelope, node_masses, NodeMaterial};
use super::passes::{Out, Passes, BLOCK};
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

/// The model: nodes and bonds as structures of arrays. Per bond 100 bytes with the step's scratch
/// (ends, normal, ½ facet, stiffness, envelope, damage, pair force, trace term, two adjacency
/// entries); per node the node term's Λ_p and 1/A_p besides position, mass and state.
#[derive(Clone, Debug)]
pub struct VolumetricModel {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub mass: Vec<f64>,
    pub on_face: Vec<bool>,
    pub a: Vec<u32>,
    pub b: Vec<u32>,
    pub n: Vec<[f64; 2]>,
    /// Half the bond's Voronoi facet, f/2 (m): its Green weight in a's trace is (f/2) n / A_a and
    /// in b's −(f/2) n / A_b.
    pub half_facet: Vec<f64>,
    /// Bond length l (m): the tangential part's rotation is l ω̄.
    pub length: Vec<f64>,
    /// Vector spring stiffness (N/m).
    pub k: Vec<f64>,
    /// (u′, δ1, δ2) of the normal stretch; u′ = ∞ for a bond that never fails.
    pub envelope: Vec<[f64; 3]>,
    /// Λ_p = λ A_p t (N·m).
    pub lam: Vec<f64>,
    /// 1 / A_p, the node's Voronoi area (1/m²).
    pub inv_area: Vec<f64>,
    /// 1 / Σ k l² over the node's bonds (1/(N·m)): the weight of its rotation
    /// ω_p = Σ k l t̂·Δu / Σ k l², the turn that its bonds' halves of the shear, ¼ k |Δu − ω l t̂|²
    /// each, store least energy at; θ for a rigid rotation by θ, and in one material the curl's
    /// half by the Voronoi (Green) weights f/4 over Σ ¼ l f. The step weighs each bond by its
    /// intactness 1 − D as well (a crack's far side does not turn the node); this is the intact
    /// lattice's.
    pub inv_turn_area: Vec<f64>,
    /// k l per bond (N): its weight on t̂·Δu in both ends' rotations.
    pub kl: Vec<f64>,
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
        }
        let half_facet = bonds.facet_m.iter().map(|f| 0.5 * f).collect();
        let inv_area = bonds.node_area_m2.iter().map(|a| 1.0 / a).collect();
        let kl: Vec<f64> = (0..nb).map(|e| k[e] * bonds.length_m[e]).collect();
        let mut turn_area = vec![0.0; nn];
        for e in 0..nb {
            let w = kl[e] * bonds.length_m[e];
            turn_area[bonds.a[e] as usize] += w;
            turn_area[bonds.b[e] as usize] += w;
        }
        // A node whose bonds have no facet (none in a triangulation of the solid) turns with
        // nothing: weight 0 rather than ∞.
        let inv_turn_area = turn_area
            .iter()
            .map(|&a| if a > 0.0 { 1.0 / a } else { 0.0 })
            .collect();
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
            half_facet,
            length: bonds.length_m.clone(),
            k,
            envelope,
            lam,
            inv_area,
            inv_turn_area,
            kl,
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

/// What one block of a pass adds to the step's sums.
#[derive(Clone, Copy, Debug, Default)]
struct Book {
    e: StepEnergies,
    /// Dissipation by the bonds' normal parts, their tangential parts, the node terms (J).
    split: [f64; 3],
    /// Bonds that broke (damage reached 1).
    broke: u32,
}

/// The explicit step with local damping, as the irregular lattice's: four passes (bond stretches,
/// node traces, bond forces, node gathers and moves) over fixed blocks, on `threads` threads with the same bits
/// as on one (src/irregular/passes.rs).
pub struct VolumetricStepper {
    pub model: VolumetricModel,
    pub bc: Vec<u32>,
    pub rules: Vec<BcRule>,
    pub dt: f64,
    pub damping: f64,
    /// Dissipation so far by where it went: bonds' normal parts, their tangential parts, the
    /// node terms (J).
    pub dissipated_split: [f64; 3],
    /// Bonds broken so far (damage 1).
    pub broken: usize,
    /// Per node π_p = (1 − D_p) Λ_p tr ε_p / A_p: the node term's force on a bond end is π_p times
    /// the bond's ½ f n.
    pressure: Vec<f64>,
    /// Per bond the pair force on a.
    f: Vec<[f64; 2]>,
    /// Per bond (f/2) n·(u_b − u_a), its term in both ends' traces.
    stretch: Vec<f64>,
    /// Per bond k l t̂·(u_b − u_a), its term in both ends' rotations.
    turn: Vec<f64>,
    /// Per node its rotation ω_p (rad).
    omega: Vec<f64>,
    node_books: Vec<Book>,
    bond_books: Vec<Book>,
    passes: Passes,
}

impl VolumetricStepper {
    /// Δt is `time_step_safety` of the smallest node's 2 √(m / K), K the node's diagonal
    /// stiffness with every neighbour's term (a bound of its row's sum). One thread;
    /// `with_threads` for more.
    pub fn new(model: VolumetricModel, time_step_safety: f64) -> VolumetricStepper {
        let (nn, nb) = (model.nodes(), model.bonds());
        // The rotation-free shear stores no more than the plain vector spring's tangential part:
        // each node's halves ¼ k (t̂·Δu − l ω_p)² are least at its ω_p, so at most their value at
        // ω = 0. The stiffness is below the vector springs', and their row sums bound it.
        let mut kdiag = vec![0.0; nn];
        for e in 0..nb {
            let (i, j) = (model.a[e] as usize, model.b[e] as usize);
            let h2 = model.half_facet[e] * model.half_facet[e];
            let (ga2, gb2) = (
                h2 * model.inv_area[i] * model.inv_area[i],
                h2 * model.inv_area[j] * model.inv_area[j],
            );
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
            broken: 0,
            pressure: vec![0.0; nn],
            f: vec![[0.0; 2]; nb],
            stretch: vec![0.0; nb],
            turn: vec![0.0; nb],
            omega: vec![0.0; nn],
            node_books: vec![Book::default(); nn.div_ceil(BLOCK)],
            bond_books: vec![Book::default(); nb.div_ceil(BLOCK)],
            passes: Passes::new(1),
            model,
        }
    }

    /// The passes on `threads` threads (0: every core); the results do not depend on it.
    pub fn with_threads(mut self, threads: usize) -> VolumetricStepper {
        self.passes = Passes::new(threads);
        self
    }

    pub fn threads(&self) -> usize {
        self.passes.threads()
    }

    /// Bytes the step keeps per bond, the nodes' arrays shared out over the bonds.
    pub fn bytes_per_bond(&self) -> f64 {
        let (nn, nb) = (self.model.nodes() as f64, self.model.bonds() as f64);
        // a, b, n, ½ f, l, k, k l, envelope, damage, f, the trace and rotation terms, two
        // adjacency entries.
        let per_bond = 8.0 + 16.0 + 8.0 + 8.0 + 8.0 + 8.0 + 24.0 + 4.0 + 16.0 + 16.0 + 8.0;
        // x, y, mass, Λ, 1/A, 1/Σ k l², adjacency start, bc, u, v, node damage, π, ω, on_face.
        let per_node = 8.0 * 6.0 + 4.0 + 4.0 + 32.0 + 4.0 + 8.0 + 8.0 + 1.0;
        per_bond + per_node * nn / nb
    }

    /// Node p's internal force from the last step's bond forces.
    pub fn node_force(&self, p: usize) -> [f64; 2] {
        gather_adjacency(&self.model.adj_start, &self.model.adj, &self.f, p)
    }

    /// One step at loading rate `rate`.
    pub fn step(&mut self, st: &mut VolumetricState, rate: f64) -> StepEnergies {
        let (nn, nb) = (self.model.nodes(), self.model.bonds());
        let m = &self.model;
        // 1. Node traces, pressures and rotations, from each bond's terms in them.
        {
            let (ux, uy, damage) = (&st.ux[..], &st.uy[..], &st.damage[..]);
            let out = [Out::of(&mut self.stretch), Out::of(&mut self.turn)];
            self.passes
                .run(nb, |lo, hi| stretch_pass(m, [ux, uy], out, lo, hi));
            let terms = [&self.stretch[..], &self.turn[..]];
            let node_damage = Out::of(&mut st.node_damage);
            let pressure = Out::of(&mut self.pressure);
            let omega = Out::of(&mut self.omega);
            let books = Out::of(&mut self.node_books);
            self.passes.run(nn, |lo, hi| {
                trace_pass(
                    m,
                    terms,
                    damage,
                    node_damage,
                    [pressure, omega],
                    books,
                    lo,
                    hi,
                )
            });
        }
        // 2. Bond forces (on a; b takes the opposite), the law first.
        {
            let (ux, uy) = (&st.ux[..], &st.uy[..]);
            let (pressure, omega) = (&self.pressure[..], &self.omega[..]);
            let damage = Out::of(&mut st.damage);
            let f = Out::of(&mut self.f);
            let books = Out::of(&mut self.bond_books);
            self.passes.run(nb, |lo, hi| {
                bond_pass(m, [ux, uy], [pressure, omega], damage, f, books, lo, hi)
            });
        }
        // 3. Gather, boundary conditions, damping, move.
        {
            let mover = Mover {
                m,
                f: &self.f,
                bc: &self.bc,
                rules: &self.rules,
                dt: self.dt,
                damping: self.damping,
                rate,
            };
            let out = [
                Out::of(&mut st.ux),
                Out::of(&mut st.uy),
                Out::of(&mut st.vx),
                Out::of(&mut st.vy),
            ];
            let books = Out::of(&mut self.node_books);
            self.passes
                .run(nn, |lo, hi| mover.move_pass(out, books, lo, hi));
        }
        let mut e = StepEnergies::default();
        for book in self.node_books.iter().chain(&self.bond_books) {
            e.add(&book.e);
            for (s, d) in self.dissipated_split.iter_mut().zip(book.split) {
                *s += d;
            }
            self.broken += book.broke as usize;
        }
        st.time_s += self.dt;
        e
    }
}

/// The tangential unit vector t̂ = (−n_y, n_x) of a bond's normal n.
#[inline(always)]
fn tangent(n: [f64; 2]) -> [f64; 2] {
    [-n[1], n[0]]
}

/// Pass 0: each bond's (f/2) n·Δu and k l t̂·Δu, Δu = u_b − u_a, its terms in both ends' traces
/// and rotations (seen from b, n, t̂ and Δu all turn round: the same products).
#[inline(never)]
fn stretch_pass(
    m: &VolumetricModel,
    [ux, uy]: [&[f64]; 2],
    out: [Out<f64>; 2],
    lo: usize,
    hi: usize,
) {
    for b in lo..hi {
        let (i, j) = (m.a[b] as usize, m.b[b] as usize);
        let n = m.n[b];
        let du = [ux[j] - ux[i], uy[j] - uy[i]];
        let un = du[0] * n[0] + du[1] * n[1];
        let ut = du[1] * n[0] - du[0] * n[1];
        // SAFETY: b in this part's range.
        unsafe {
            out[0].write(b, m.half_facet[b] * un);
            out[1].write(b, m.kl[b] * ut);
        }
    }
}

/// Pass 1: each node's trace tr ε_p = (1/A_p) Σ (f/2) n·Δu over its bonds, its softening (the
/// largest damage of its bonds, in tension only), its pressure π_p and stored energy; and its
/// rotation ω_p = Σ (1 − D) k l t̂·Δu / Σ (1 − D) k l² over its bonds (θ for a rigid turn by θ; a
/// crack's far side does not turn it), the precomputed weight where none of its bonds is damaged.
#[inline(never)]
#[allow(clippy::too_many_arguments)]
fn trace_pass(
    m: &VolumetricModel,
    [stretch, turn]: [&[f64]; 2],
    damage: &[f32],
    node_damage: Out<f32>,
    [pressure, omega]: [Out<f64>; 2],
    books: Out<Book>,
    lo: usize,
    hi: usize,
) {
    for blk in (lo..hi).step_by(BLOCK) {
        let mut book = Book::default();
        for p in blk..(blk + BLOCK).min(hi) {
            let (s0, s1) = (m.adj_start[p] as usize, m.adj_start[p + 1] as usize);
            let (mut sum, mut curl) = (0.0, 0.0);
            // SAFETY: p in this part's range.
            let d_old = unsafe { node_damage.read(p) };
            let mut dmax = d_old;
            for &entry in &m.adj[s0..s1] {
                let b = (entry >> 1) as usize;
                sum += stretch[b];
                curl += turn[b];
                if damage[b] > dmax {
                    dmax = damage[b];
                }
            }
            let tr = sum * m.inv_area[p];
            let lam = m.lam[p];
            let keep = if tr > 0.0 { 1.0 - dmax as f64 } else { 1.0 };
            if dmax > d_old {
                if tr > 0.0 {
                    let d = 0.5 * (dmax - d_old) as f64 * lam * tr * tr;
                    book.e.dissipated += d;
                    book.split[2] += d;
                }
                unsafe { node_damage.write(p, dmax) };
            }
            book.e.strain += 0.5 * keep * lam * tr * tr;
            // Damage never heals: a node none of whose bonds was ever damaged has its weight.
            let w = if dmax == 0.0 {
                curl * m.inv_turn_area[p]
            } else {
                let (mut curl, mut area) = (0.0, 0.0);
                for &entry in &m.adj[s0..s1] {
                    let b = (entry >> 1) as usize;
                    let keep = 1.0 - damage[b] as f64;
                    curl += keep * turn[b];
                    area += keep * m.kl[b] * m.length[b];
                }
                // A node whose bonds are all broken turns with nothing.
                if area > 0.0 {
                    curl / area
                } else {
                    0.0
                }
            };
            unsafe {
                pressure.write(p, keep * lam * tr * m.inv_area[p]);
                omega.write(p, w);
            }
        }
        // SAFETY: the block is this part's.
        unsafe { books.write(blk / BLOCK, book) };
    }
}

/// Pass 2: each bond's law, damage and pair force on a (the spring on u_n and the rotation-free
/// shear r_t = t̂·Δu − l ω̄, and both ends' node terms), its stored energy and the dissipation of
/// its damage growth.
#[inline(never)]
#[allow(clippy::too_many_arguments)]
fn bond_pass(
    m: &VolumetricModel,
    [ux, uy]: [&[f64]; 2],
    [pressure, omega]: [&[f64]; 2],
    damage: Out<f32>,
    f: Out<[f64; 2]>,
    books: Out<Book>,
    lo: usize,
    hi: usize,
) {
    for blk in (lo..hi).step_by(BLOCK) {
        let mut book = Book::default();
        for b in blk..(blk + BLOCK).min(hi) {
            let (i, j) = (m.a[b] as usize, m.b[b] as usize);
            let du = [ux[j] - ux[i], uy[j] - uy[i]];
            let n = m.n[b];
            let un = du[0] * n[0] + du[1] * n[1];
            // The shear less the ends' mean rotation: a rigid turn shears nothing.
            let l = m.length[b];
            let ut = (du[1] * n[0] - du[0] * n[1]) - 0.5 * l * (omega[i] + omega[j]);
            let ut2 = ut * ut;
            // Each end's half of the shear reads its own rotation: besides the mean's, the
            // halves store k l² (ω_a − ω_b)² / 8.
            let dw = omega[i] - omega[j];
            let turn_energy = 0.125 * m.k[b] * l * l * dw * dw;
            // SAFETY: b in this part's range.
            let d_old = unsafe { damage.read(b) };
            let k = m.k[b];
            let [uu, d1, _] = m.envelope[b];
            let u_peak = d1 * uu;
            let open = un.max(0.0);
            let alpha = (open / u_peak).min(1.0);
            let opening = (open * open + alpha * ut2).sqrt();
            let hp = m.half_facet[b] * (pressure[i] + pressure[j]);
            // An intact bond short of its peak, most of them: the law's answer without the law
            // (`damage` is 0 below the peak, and nothing is kept less than whole).
            #[allow(clippy::neg_cmp_op_on_partial_ord)]
            let (fn_, ft) = if d_old == 0.0 && !(opening >= u_peak) {
                book.e.strain += 0.5 * k * (un * un + ut2) + turn_energy;
                (k * un, k * ut)
            } else {
                let c = m.class(b);
                // The law reads the spring's opening √(⟨u_n⟩² + α r_t²), α = ⟨u_n⟩ / u_n* up to
                // 1: where a crack opens it is the whole relative motion, so its fracture energy
                // is the envelope's whatever the mode (on u_n alone, the tangential part's
                // release as D grew had added 0.7–1.2 G_F per crack area); where the bond is
                // closed or barely open, shear does not damage it (with α = 1 everywhere, the
                // lining in rock's hoop compression broke bonds at 45° to it from 9 MPa).
                let d = grown_damage(&c, 1.0, d_old, opening, 0.0, false);
                let keep = 1.0 - d as f64;
                let (kn_keep, kt_keep) = closed_keeps(&c, keep, un, ut2).unwrap_or((keep, keep));
                if d > d_old {
                    // The parts that soften with D give up half their energy per unit of ΔD (the
                    // rotations' weights soften with 1 − D: their term goes with them).
                    let grown = (d - d_old) as f64;
                    let half = 0.5 * grown * m.k[b];
                    let dn = if kn_keep == keep { half * un * un } else { 0.0 };
                    let dtn = if kt_keep == keep { half * ut2 } else { 0.0 };
                    let dtn = dtn + grown * turn_energy;
                    book.e.dissipated += dn + dtn;
                    book.split[0] += dn;
                    book.split[1] += dtn;
                    book.broke += (d >= 1.0 && d_old < 1.0) as u32;
                    unsafe { damage.write(b, d) };
                }
                book.e.strain += 0.5 * k * (kn_keep * un * un + kt_keep * ut2) + keep * turn_energy;
                (k * kn_keep * un, k * kt_keep * ut)
            };
            // Both ends' node terms push along the bond: (f/2) n times their pressures.
            let t = tangent(n);
            unsafe {
                f.write(
                    b,
                    [
                        fn_ * n[0] + ft * t[0] + hp * n[0],
                        fn_ * n[1] + ft * t[1] + hp * n[1],
                    ],
                );
            }
        }
        unsafe { books.write(blk / BLOCK, book) };
    }
}

/// Pass 3's inputs: the forces, the boundary conditions and the step's constants.
struct Mover<'a> {
    m: &'a VolumetricModel,
    f: &'a [[f64; 2]],
    bc: &'a [u32],
    rules: &'a [BcRule],
    dt: f64,
    damping: f64,
    rate: f64,
}

impl Mover<'_> {
    /// Pass 3: each node's force gathered in its adjacency's order, its boundary condition, local
    /// damping and the move; kinetic energy, damping and external work per block (added to the
    /// block's sums of pass 1).
    #[inline(never)]
    fn move_pass(&self, out: [Out<f64>; 4], books: Out<Book>, lo: usize, hi: usize) {
        let m = self.m;
        for blk in (lo..hi).step_by(BLOCK) {
            // SAFETY: the block is this part's.
            let mut book = unsafe { books.read(blk / BLOCK) };
            let e = &mut book.e;
            for p in blk..(blk + BLOCK).min(hi) {
                let f = gather_adjacency(&m.adj_start, &m.adj, self.f, p);
                let mass = m.mass[p];
                let rule = self.bc[p];
                if rule == FREE {
                    // Most nodes: `dof_velocity`'s free case inline, the same arithmetic.
                    let dt_m = self.dt / mass;
                    for (d, &fd) in f.iter().enumerate() {
                        let ft = fd + 0.0;
                        // SAFETY: p in this part's range; u and v are distinct arrays.
                        let v = unsafe { out[2 + d].read(p) };
                        // sgn(v) without a branch: a velocity's sign is a coin toss here.
                        let sign = (v > 0.0) as u8 as f64 - (v < 0.0) as u8 as f64;
                        let damp = self.damping * ft.abs() * sign;
                        let v_new = v + (ft - damp) * dt_m;
                        e.damping += damp * (0.5 * (v + v_new)) * self.dt;
                        unsafe {
                            out[2 + d].write(p, v_new);
                            out[d].write(p, out[d].read(p) + v_new * self.dt);
                        }
                        e.kinetic += 0.5 * mass * v_new * v_new;
                    }
                    continue;
                }
                for (d, &fd) in f.iter().enumerate() {
                    let dof = if rule == FREE {
                        Dof::Free
                    } else if d == 0 {
                        self.rules[rule as usize].x
                    } else {
                        self.rules[rule as usize].y
                    };
                    // SAFETY: p in this part's range; u and v are distinct arrays.
                    let v = unsafe { out[2 + d].read(p) };
                    let v_new = dof_velocity(dof, fd, v, mass, self.dt, self.damping, self.rate, e);
                    unsafe {
                        out[2 + d].write(p, v_new);
                        out[d].write(p, out[d].read(p) + v_new * self.dt);
                    }
                    e.kinetic += 0.5 * mass * v_new * v_new;
                }
            }
            unsafe { books.write(blk / BLOCK, book) };
        }
    }
}
