//! The step: one fused pass over the rows of the lattice.
//!
//! For row j the pass computes the cluster strain of row j+1, the forces of the bonds that row j
//! owns (E, NE, NW) with their damage, then gathers each particle's six bond forces, applies the
//! boundary conditions and local damping (Eqs. 24–26) and moves the row. Strains and bond forces
//! live only in two-row ring buffers. Displacements are moved in place, a row after the last read of
//! its old values (`Disp`), so the state holds one buffer of them; rows can be split into chunks
//! that run on different threads, each reading its neighbours' rows next to it from copies taken
//! before the step and recomputing the one row of bonds below it that it needs (a halo) instead of
//! waiting for its neighbour. Every particle
//! gathers its own forces in one fixed order, and every sum is taken per row and then reduced in
//! row order, so the result is bit-identical for any number of threads or chunks.

use crate::cluster::{CustomCursor, CustomWeights, Fade};
use crate::lattice::{Lattice, ABSENT, DIRS};
use crate::law::damage;
use crate::model::{Dof, Model, State};
use crate::spec::{BondKinematics, ShearForce};

/// Calls `$f` in the build for the stepper's SIMD level.
macro_rules! wide {
    ($simd:expr, $f:ident($($a:expr),* $(,)?)) => {{
        #[cfg(target_arch = "x86_64")]
        {
            // SAFETY: a stepper holds a level only where the CPU reported it at run time.
            match $simd {
                Simd::Avx512 => unsafe { wide::avx512::$f($($a),*) },
                Simd::Avx2 => unsafe { wide::avx2::$f($($a),*) },
                Simd::Portable => wide::plain::$f($($a),*),
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let _ = $simd;
            wide::plain::$f($($a),*)
        }
    }};
}

// After `wide!`, which it uses.
mod runs;
mod spans;
mod variational;
use runs::{KeyRuns, Keys, Run};
pub use spans::RowSpans;
use variational::{run_chunk_variational, VarRows};

/// The cluster mask of a particle with all six neighbours.
const FULL_CLUSTER: u8 = 63;

/// Per-row energy increments and totals, reduced in row order after the step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RowSums {
    pub kinetic: f64,
    pub strain: f64,
    /// Work done by the prescribed-velocity boundaries in this step.
    pub external_work: f64,
    /// Energy removed by local damping in this step.
    pub damping: f64,
    /// Energy released by damage growth in this step.
    pub damage: f64,
}

impl RowSums {
    fn add(&mut self, o: &RowSums) {
        self.kinetic += o.kinetic;
        self.strain += o.strain;
        self.external_work += o.external_work;
        self.damping += o.damping;
        self.damage += o.damage;
    }
}

/// A bond that broke or left the strain clusters during a step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BondEvent {
    /// Bond index `dir · sites + owner`.
    pub bond: u32,
    pub broke: bool,
    /// The bond's weight in its ends' clusters changed (it faded or left).
    pub cluster_changed: bool,
}

/// Bond class constants in the form the loop uses.
#[derive(Clone, Copy, Debug)]
pub struct KClass {
    pub kn: f64,
    pub ks: f64,
    pub uu: f64,
    pub d1: f64,
    pub d2: f64,
    pub suu: f64,
    pub sd1: f64,
    pub sd2: f64,
    /// 1/(2l) with second-order bond kinematics, 0 with linear ones: u_n = Δu·n + rot (Δu·t)².
    pub rot: f64,
    /// Crack closure (`model::Contact`): a damaged bond in compression keeps its normal stiffness.
    pub closure: bool,
    /// μ: a broken bond in compression carries shear up to μ |F_n|.
    pub friction: f64,
}

pub fn kernel_classes(model: &Model) -> Vec<KClass> {
    model
        .classes
        .iter()
        .map(|c| KClass {
            kn: c.kn,
            ks: c.ks,
            uu: c.normal.u_ultimate_m,
            d1: c.normal.delta1,
            d2: c.normal.delta2,
            suu: c.shear.u_ultimate_m,
            sd1: c.shear.delta1,
            sd2: c.shear.delta2,
            rot: match model.bond_kinematics {
                BondKinematics::SecondOrder => 0.5 / model.lattice.d,
                BondKinematics::Linear => 0.0,
            },
            // The void class of missing bonds has nothing to close.
            closure: model.contact.closure && c.kn > 0.0,
            friction: model.contact.friction,
        })
        .collect()
}

/// Smallest f32 not below x: stored damage never rounds down, so it never heals.
#[inline(always)]
pub fn f32_up(x: f64) -> f32 {
    let y = x as f32;
    if (y as f64) < x {
        y.next_up()
    } else {
        y
    }
}

/// A bond's normal deformation u_n and the direction of its normal force ∂u_n/∂Δu. With `rot` =
/// 1/(2l), u_n = Δu·n + (Δu·t)²/(2l) (t = n turned by 90°) is the stretch |l n + Δu| − l to second
/// order: a rigid rotation θ reads l(cos θ − 1) + l sin²θ / 2 = O(l θ⁴) instead of the linear
/// −l θ²/2, and the force k_n u_n (n + (Δu·t / l) t) derives from ½ k_n u_n². With `rot` = 0 every
/// added term is an exact zero: the linear bits.
#[inline(always)]
pub(crate) fn normal_part(n: [f64; 2], du: [f64; 2], rot: f64) -> (f64, [f64; 2]) {
    let dut = du[1] * n[0] - du[0] * n[1];
    let un = (du[0] * n[0] + du[1] * n[1]) + rot * (dut * dut);
    let q = (2.0 * rot) * dut;
    (un, [n[0] - q * n[1], n[1] + q * n[0]])
}

/// Shear deformation u_s = l (ε n − (nᵀ ε n) n) of a bond (Eq. 21 with the length) and |u_s|²,
/// from `es` = ε_i + ε_j, the sum of its ends' cluster strains (the bond strain is es / 2).
///
/// For a unit n, u_s is a fixed linear map of the strain with four coefficients per direction
/// (`shear_map`): u_s,x = a (ε_xx − ε_yy) + b ε_xy and u_s,y = c ε_xy − d (ε_xx − ε_yy). The
/// loops hoist the coefficients, so a bond costs one difference, four products and two sums here
/// instead of the direct formula's ten products, five sums and the bond strain's three halvings.
#[inline(always)]
pub fn shear_part(n: [f64; 2], es: [f64; 3], len: f64) -> ([f64; 2], f64) {
    shear_by_map(shear_map(n, len), es)
}

/// `shear_part` with the coefficients already taken (`shear_map`).
#[inline(always)]
fn shear_by_map([a, b, c, d]: [f64; 4], es: [f64; 3]) -> ([f64; 2], f64) {
    let dev = es[0] - es[1];
    let usx = a * dev + b * es[2];
    let usy = c * es[2] - d * dev;
    ([usx, usy], usx * usx + usy * usy)
}

/// The coefficients of `shear_part` with the bond strain's ½ in them. With n_x² + n_y² = 1,
/// l (ε n − (nᵀ ε n) n) = l (n_x n_y² (ε_xx − ε_yy) + n_y (n_y² − n_x²) ε_xy,
/// n_x (n_x² − n_y²) ε_xy − n_y n_x² (ε_xx − ε_yy)).
#[inline(always)]
pub fn shear_map(n: [f64; 2], len: f64) -> [f64; 4] {
    let h = 0.5 * len;
    let (x, y) = (n[0], n[1]);
    let (xx, yy) = (x * x, y * y);
    [
        h * (x * yy),
        h * (y * (yy - xx)),
        h * (x * (xx - yy)),
        h * (y * xx),
    ]
}

/// u_n, u_s, |u_s|² and the normal force direction of a bond.
#[inline(always)]
fn deformation(
    n: [f64; 2],
    du: [f64; 2],
    es: [f64; 3],
    len: f64,
    rot: f64,
) -> (f64, [f64; 2], f64, [f64; 2]) {
    let (un, dir) = normal_part(n, du, rot);
    let (us, us2) = shear_part(n, es, len);
    (un, us, us2, dir)
}

/// `deformation` with linear kinematics (`rot` = 0) without the terms that are zero then: the
/// same bits wherever (Δu·t)² is finite. With rot = 0, `normal_part` adds 0 · (Δu·t)² = +0 to
/// Δu·n (kept here as `+ 0.0`, which turns a −0 into +0 just as it does), and its direction
/// n − q t with q = 0 · (Δu·t) is n itself: each component of q t is ±0, which leaves a nonzero
/// component as it is and E's +0 y component +0.
#[inline(always)]
fn deformation_linear(
    n: [f64; 2],
    du: [f64; 2],
    es: [f64; 3],
    len: f64,
) -> (f64, [f64; 2], f64, [f64; 2]) {
    let un = (du[0] * n[0] + du[1] * n[1]) + 0.0;
    let (us, us2) = shear_part(n, es, len);
    (un, us, us2, n)
}

/// The bond's damage after this step's deformation (never below the stored one).
#[inline(always)]
pub(crate) fn grown_damage(
    c: &KClass,
    zeta: f64,
    d_old: f32,
    un: f64,
    us2: f64,
    shear_damage: bool,
) -> f32 {
    let mut dnew = damage(un, zeta * c.uu, c.d1, c.d2);
    if shear_damage {
        let ds = damage(us2.sqrt(), zeta * c.suu, c.sd1, c.sd2);
        if ds > dnew {
            dnew = ds;
        }
    }
    if dnew > d_old as f64 {
        f32_up(dnew)
    } else {
        d_old
    }
}

/// The fractions of the intact normal and shear stiffness that a damaged bond in compression
/// keeps under crack closure, or `None` where the bond is not closed (intact, in tension, or
/// closure off): then both are 1 − D.
///
/// Damage softens a bond in tension only: closed, its faces are in contact and carry the intact
/// k_n u_n. Its shear spring keeps 1 − D of k_s, or more where friction holds the faces together:
/// the shear force may reach μ |F_n| = μ k_n |u_n| (capped there, so a broken bond's shear is
/// friction's alone). Both are continuous at u_n = 0 and at D → 1, so the force has no jump for
/// the explicit step to ring with.
#[inline(always)]
pub fn closed_keeps(c: &KClass, keep: f64, un: f64, us2: f64) -> Option<(f64, f64)> {
    if !(c.closure && un < 0.0 && keep < 1.0) {
        return None;
    }
    let cap = c.friction * (c.kn * -un);
    let fs = c.ks * us2.sqrt();
    let friction = if fs <= cap { 1.0 } else { cap / fs };
    Some((1.0, if friction > keep { friction } else { keep }))
}

/// A bond's stored energy ½ (κ_n k_n u_n² + κ_s k_s |u_s|²) with the kept fractions κ of
/// `closed_keeps` (both 1 − D where the bond is not closed), and the measure that a damage
/// increment dissipates a half of: the parts that damage softens (`damage_grew`).
#[inline(always)]
pub fn bond_energy(c: &KClass, keep: f64, un: f64, us2: f64) -> (f64, f64) {
    let e = c.kn * un * un + c.ks * us2;
    match closed_keeps(c, keep, un, us2) {
        None => (0.5 * keep * e, e),
        Some((kn_keep, ks_keep)) => (
            0.5 * (kn_keep * (c.kn * un * un) + ks_keep * (c.ks * us2)),
            // Closed, the normal spring is whole whatever D: only a shear spring that softens
            // with D (not held by friction) gives up energy as D grows.
            if ks_keep == keep { c.ks * us2 } else { 0.0 },
        ),
    }
}

/// The shear-spring tensor S = (1 − D) k_s l sym(u_s ⊗ n) (layout xx, yy, xy): the shear energy
/// ½ (1 − D) k_s |u_s|² changes by S : δε_b with the bond strain ε_b. It is the same seen from
/// either end (reversing n reverses u_s).
#[inline(always)]
fn shear_tensor(keep: f64, ks_len: f64, us: [f64; 2], n: [f64; 2]) -> [f64; 3] {
    let a = keep * ks_len;
    [
        a * (us[0] * n[0]),
        a * (us[1] * n[1]),
        a * (0.5 * (us[0] * n[1] + us[1] * n[0])),
    ]
}

/// What the bond law gives a bond in one step with variational shear.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShearResponse {
    /// The new stored damage.
    pub damage: f32,
    /// The shear tensor S with the kept shear stiffness.
    pub s: [f64; 3],
    /// Stored energy and dissipation measure (`bond_energy`).
    pub energy: f64,
    pub dissipation: f64,
}

/// With variational shear: a bond's new damage, its shear tensor S and its energies.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn bond_shear_response(
    c: &KClass,
    zeta: f64,
    d_old: f32,
    n: [f64; 2],
    du: [f64; 2],
    es: [f64; 3],
    len: f64,
    shear_damage: bool,
) -> ShearResponse {
    let (un, us, us2, _) = deformation(n, du, es, len, c.rot);
    let d32 = grown_damage(c, zeta, d_old, un, us2, shear_damage);
    let keep = 1.0 - d32 as f64;
    let ks_keep = closed_keeps(c, keep, un, us2).map_or(keep, |k| k.1);
    let (energy, dissipation) = bond_energy(c, keep, un, us2);
    ShearResponse {
        damage: d32,
        s: shear_tensor(ks_keep, c.ks * len, us, n),
        energy,
        dissipation,
    }
}

/// T w: the force a cluster's tensor T (xx, yy, xy) exerts through a member's weight w.
#[inline(always)]
fn t_dot_w(t: [f64; 3], w: [f64; 2]) -> [f64; 2] {
    [t[0] * w[0] + t[2] * w[1], t[2] * w[0] + t[1] * w[1]]
}

/// With variational shear: the force on a bond's owner i (the other end j gets the opposite) with
/// stored damage. Normal part (1 − D) k_n u_n along the bond (k_n u_n when closed: `closure` and
/// u_n < 0, `closed_keeps`), shear part T_i w_i→j − T_j w_j→i:
/// the shear energy is Σ_i T_i : ε_i with T_i = ½ Σ S over i's bonds, and ε_i = sym Σ_k w_k ⊗
/// (u_k − u_i), so −∂Φ_s/∂u summed per neighbour pair gives exactly this antisymmetric pair force.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn variational_force(
    kn: f64,
    rot: f64,
    closure: bool,
    keep: f64,
    n: [f64; 2],
    du: [f64; 2],
    ti: [f64; 3],
    wi: [f64; 2],
    tj: [f64; 3],
    wj: [f64; 2],
) -> [f64; 2] {
    let (un, dir) = normal_part(n, du, rot);
    // An intact bond keeps 1 either way, so closure moves no bit of it.
    let keep = if closure & (un < 0.0) { 1.0 } else { keep };
    let qi = t_dot_w(ti, wi);
    let qj = t_dot_w(tj, wj);
    [
        keep * (kn * un * dir[0]) + (qi[0] - qj[0]),
        keep * (kn * un * dir[1]) + (qi[1] - qj[1]),
    ]
}

/// Whether a bond needs the full law (`bond_response`) rather than the branch-free pass: it is
/// at or past its peak (normal, or shear where shear damages) and not yet broken, so its damage
/// may grow; or it is damaged and in compression under crack closure (`closed_keeps`).
#[inline(always)]
fn may_grow<const SHEAR: bool>(c: &KClass, zeta: f64, keep: f64, un: f64, us2: f64) -> bool {
    let mut grows = un >= c.d1 * (zeta * c.uu);
    if SHEAR {
        grows |= us2.sqrt() >= c.sd1 * (zeta * c.suu);
    }
    // Not yet broken: 1 − D > 0 is D < 1 (both exact for a stored damage in [0, 1]), tested on
    // the f64 lanes the other comparisons use, so the mask needs no repacking from f32 lanes.
    (grows & (keep > 0.0)) | (c.closure & (un < 0.0) & (keep < 1.0))
}

/// What the bond law gives a bond in one step with the published shear force.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Response {
    /// Force on the bond's owner (the other end gets the opposite).
    pub f: [f64; 2],
    /// The new stored damage.
    pub damage: f32,
    /// Stored energy and dissipation measure (`bond_energy`).
    pub energy: f64,
    pub dissipation: f64,
}

/// The response of one bond: force on its owner, its new stored damage and its energies.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn bond_response(
    c: &KClass,
    zeta: f64,
    d_old: f32,
    n: [f64; 2],
    du: [f64; 2],
    es: [f64; 3],
    len: f64,
    shear_damage: bool,
) -> Response {
    let (un, dir) = normal_part(n, du, c.rot);
    response_of(
        c,
        zeta,
        d_old,
        un,
        dir,
        shear_part(n, es, len),
        shear_damage,
    )
}

/// `bond_response` from the bond's deformation (u_n, the normal force direction, u_s and |u_s|²).
#[inline(always)]
fn response_of(
    c: &KClass,
    zeta: f64,
    d_old: f32,
    un: f64,
    dir: [f64; 2],
    ([usx, usy], us2): ([f64; 2], f64),
    shear_damage: bool,
) -> Response {
    let d32 = grown_damage(c, zeta, d_old, un, us2, shear_damage);
    let keep = 1.0 - d32 as f64;
    let f = match closed_keeps(c, keep, un, us2) {
        None => [
            keep * (c.kn * un * dir[0] + c.ks * usx),
            keep * (c.kn * un * dir[1] + c.ks * usy),
        ],
        Some((kn_keep, ks_keep)) => [
            kn_keep * (c.kn * un * dir[0]) + ks_keep * (c.ks * usx),
            kn_keep * (c.kn * un * dir[1]) + ks_keep * (c.ks * usy),
        ],
    };
    let (energy, dissipation) = bond_energy(c, keep, un, us2);
    Response {
        f,
        damage: d32,
        energy,
        dissipation,
    }
}

#[inline(always)]
fn sgn(v: f64) -> f64 {
    if v > 0.0 {
        1.0
    } else if v < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// One degree of freedom through the integrator: returns the new velocity and adds to the sums.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn integrate_dof(
    dof: Dof,
    f: f64,
    v_old: f64,
    mass: f64,
    dt: f64,
    rate: f64,
    alpha: f64,
    sums: &mut RowSums,
) -> f64 {
    match dof {
        Dof::Free => {
            let damp = alpha * f.abs() * sgn(v_old);
            let v = v_old + (f - damp) * (dt / mass);
            sums.damping += damp * (0.5 * (v_old + v)) * dt;
            v
        }
        Dof::Fixed => 0.0,
        Dof::Velocity(v_ref) => {
            let v = v_ref * rate;
            // The boundary supplies the inertia change and balances the internal force.
            sums.external_work += (mass * (v - v_old) - f * dt) * (0.5 * (v_old + v));
            v
        }
    }
}

/// What the step needs besides the state.
#[derive(Clone, Copy, Debug)]
pub struct StepParams {
    pub dt: f64,
    /// Loading-rate factor applied to every prescribed velocity.
    pub rate: f64,
    /// Local damping coefficient α.
    pub alpha: f64,
    /// Sum the state energies (strain and kinetic) of this step. They are readings of the state,
    /// not of its history, so a run takes them only on the steps it checks or records (one in
    /// `sim::CHECK_EVERY`): the rest skip a product and a store per bond and per particle. The
    /// energy fluxes (external work, damping, damage) are integrals over the steps and are summed
    /// on every step; nothing the state evolves by changes.
    pub state_energies: bool,
}

/// Everything a step produces besides the new state.
#[derive(Clone, Debug, Default)]
pub struct StepReport {
    /// `strain` and `kinetic` are this step's only if `state_energies` is set (else 0).
    pub sums: RowSums,
    /// Whether this step summed the state energies (`StepParams::state_energies`).
    pub state_energies: bool,
    /// Internal (bond) force on each boundary-condition particle, per bc slot.
    pub bc_force: Vec<[f64; 2]>,
    pub events: Vec<BondEvent>,
    /// Change of the elastic energy when this step's refits gave sites new cluster weights (at the
    /// step's end displacements): no force does that work, so the energy balance books it apart.
    pub refit_energy: f64,
}

struct Scratch {
    s_cur: Vec<f64>,
    s_next: Vec<f64>,
    f_prev: Vec<f64>,
    f_cur: Vec<f64>,
    /// The row buffers of the variational step (empty for the published one).
    var: VarRows,
    halo: Vec<f32>,
    events: Vec<BondEvent>,
    tmp: RowTmp,
    /// Time this chunk has taken since the stepper last re-cut the chunks (threaded steps only).
    #[cfg(feature = "parallel")]
    busy: std::time::Duration,
}

/// Per-row values of one pass (energies, flags), summed or scanned right after it.
struct RowTmp {
    a: Vec<f64>,
    b: Vec<f64>,
    flag: Vec<u64>,
    /// The flagged bonds of a row window (`grow_flagged`), `nx` long.
    idx: Vec<u32>,
    /// Velocity and displacement (x, y, x, y) of a row's boundary-condition particles.
    bc_v: Vec<[f64; 4]>,
}

impl Scratch {
    fn new(nx: usize, variational: bool) -> Scratch {
        Scratch {
            var: VarRows::new(if variational { nx } else { 0 }),
            s_cur: vec![0.0; 3 * nx],
            s_next: vec![0.0; 3 * nx],
            f_prev: vec![0.0; 6 * nx],
            f_cur: vec![0.0; 6 * nx],
            halo: vec![0.0; 3 * nx],
            events: Vec::new(),
            tmp: RowTmp {
                a: vec![0.0; nx],
                b: vec![0.0; nx],
                flag: vec![0; nx],
                idx: vec![0; nx],
                bc_v: Vec::new(),
            },
            #[cfg(feature = "parallel")]
            busy: std::time::Duration::ZERO,
        }
    }
}

/// Read-only inputs of a step shared by all chunks.
struct Shared<'a> {
    model: &'a Model,
    classes: &'a [KClass],
    mask: &'a [u8],
    custom: &'a CustomWeights,
    p: StepParams,
    shear_damage: bool,
    /// First boundary-condition slot of each row (`Model::row_slot_start`).
    row_slot: &'a [usize],
    /// Which build of the passes runs.
    simd: Simd,
    /// The windows of each row that hold particles (`spans.rs`).
    spans: &'a RowSpans,
    /// The runs of one bond class or site material inside those windows (`runs.rs`).
    runs: &'a KeyRuns,
}

/// The rows [r0, r1) a chunk owns, as mutable slices of the state.
struct ChunkMut<'a> {
    r0: usize,
    r1: usize,
    /// Displacements (x, y), moved in place (`Disp`).
    u: [&'a mut [f64]; 2],
    /// Copies of the rows next to the chunk (`Disp::halo`).
    u_halo: &'a [f64],
    vx: &'a mut [f64],
    vy: &'a mut [f64],
    dmg: [&'a mut [f32]; 3],
    bcf: &'a mut [[f64; 2]],
    slot0: usize,
    rows: &'a mut [RowSums],
    scratch: &'a mut Scratch,
}

/// Calls `f(start, end, key)` for each run of equal keys: within a run the material or bond class
/// is one set of constants in locals, which is what lets the loops below vectorise (the stepper
/// finds the runs once, `runs.rs`).
#[inline(always)]
fn for_runs(keys: &[u8], mut f: impl FnMut(usize, usize, u8)) {
    let n = keys.len();
    let mut i = 0;
    while i < n {
        let k = keys[i];
        let mut e = i + 1;
        // Eight keys at a time through the long runs of a homogeneous region.
        let all_k = u64::from_ne_bytes([k; 8]);
        while e + 8 <= n && u64::from_ne_bytes(keys[e..e + 8].try_into().unwrap()) == all_k {
            e += 8;
        }
        while e < n && keys[e] == k {
            e += 1;
        }
        f(i, e, k);
        i = e;
    }
}

/// A sum in sixteen interleaved lanes, then combined pairwise: a fixed order (so the same on
/// every target and thread count) that vectorises, unlike a strict left-to-right `+=`. Sixteen
/// lanes, not four: each lane is a chain of dependent adds, and with four of them a row's sum
/// waited on the add latency (one cycle per value, five sums per particle); sixteen lanes are
/// two independent chains in AVX-512's eight-wide registers, four in AVX2's, eight in SSE2's and
/// WASM's.
#[inline(always)]
pub fn lane_sum(v: &[f64]) -> f64 {
    const LANES: usize = 16;
    let mut acc = [0.0f64; LANES];
    let chunks = v.chunks_exact(LANES);
    let rest = chunks.remainder();
    for c in chunks {
        for l in 0..LANES {
            acc[l] += c[l];
        }
    }
    let mut width = LANES;
    while width > 1 {
        width /= 2;
        for l in 0..width {
            acc[l] += acc[l + width];
        }
    }
    let mut s = acc[0];
    for x in rest {
        s += x;
    }
    s
}

/// `n` values of `v` from `start`: the loops below index only such windows, so the bounds are
/// checked once per row instead of once per access.
#[inline(always)]
fn window(v: &[f64], start: usize, n: usize) -> &[f64] {
    &v[start..start + n]
}

/// Rows of displacements copied on each side of a chunk before a step: the variational sweep
/// reads three rows past its own (the strain of row r0 − 2 needs row r0 − 3), the published one two.
const HALO_ROWS: usize = 3;

/// The displacements a chunk reads during a step (x, then y).
///
/// A chunk moves its own rows in place: row j moves after the strain of row j + 1 (and, in the
/// variational sweep, the bond law of row j + 1) has read its old values, and nothing of the step
/// reads them later (the bonds between rows j and j + 1 are row j's, done before it moves). So
/// the state needs one buffer of displacements, and the step reads and writes each line of it
/// once, where a second buffer cost a read for ownership of every line it wrote. The rows next
/// to the chunk belong to other chunks, which move them meanwhile: those are read from copies
/// taken before the step (`HALO_ROWS` below and above).
#[derive(Clone, Copy)]
struct Disp<'a> {
    nx: usize,
    r0: usize,
    r1: usize,
    /// The chunk's rows [r0, r1).
    own: [&'a [f64]; 2],
    /// Rows r0 − `HALO_ROWS`.. r0, then r1 .. r1 + `HALO_ROWS`, per component (`Stepper::step`).
    halo: &'a [f64],
}

impl<'a> Disp<'a> {
    fn new(nx: usize, (r0, r1): (usize, usize), own: &'a [&mut [f64]; 2], halo: &'a [f64]) -> Self {
        Disp {
            nx,
            r0,
            r1,
            own: [&*own[0], &*own[1]],
            halo,
        }
    }

    /// Component `c` of row `j`, whole.
    #[inline(always)]
    fn row(&self, c: usize, j: usize) -> &'a [f64] {
        let nx = self.nx;
        if (self.r0..self.r1).contains(&j) {
            let a = (j - self.r0) * nx;
            &self.own[c][a..a + nx]
        } else {
            let slot = if j < self.r0 {
                j + HALO_ROWS - self.r0
            } else {
                HALO_ROWS + j - self.r1
            };
            let a = (c * 2 * HALO_ROWS + slot) * nx;
            &self.halo[a..a + nx]
        }
    }

    /// `n` values of component `c` from the site `off` (a neighbour offset, `Lattice::offsets`)
    /// away from the first real site of row `j`: they lie in one row.
    #[inline(always)]
    fn window(&self, c: usize, j: usize, off: isize, n: usize) -> &'a [f64] {
        let (dy, col) = self.split(off);
        &self.row(c, (j as isize + dy) as usize)[col..col + n]
    }

    /// A neighbour offset off = dy nx + dx (dy, dx in {-1, 0, 1}, nx > 2) as its row step dy and
    /// the column 1 + dx its window starts at.
    #[inline(always)]
    fn split(&self, off: isize) -> (isize, usize) {
        let dy = if off > 1 {
            1
        } else if off < -1 {
            -1
        } else {
            0
        };
        (dy, (1 + off - dy * self.nx as isize) as usize)
    }

    /// `window` for the six neighbour offsets of row `j`, with each of the three rows looked up once.
    #[inline(always)]
    fn windows6(&self, c: usize, j: usize, off: &[isize; 6], n: usize) -> [&'a [f64]; 6] {
        let rows = [self.row(c, j - 1), self.row(c, j), self.row(c, j + 1)];
        let at = |o: isize| {
            let (dy, col) = self.split(o);
            &rows[(1 + dy) as usize][col..col + n]
        };
        [
            at(off[0]),
            at(off[1]),
            at(off[2]),
            at(off[3]),
            at(off[4]),
            at(off[5]),
        ]
    }
}

#[inline(always)]
fn cluster_strain(
    wm: &[[f64; 2]; 6],
    nbx: &[&[f64]; 6],
    nby: &[&[f64]; 6],
    u0: f64,
    v0: f64,
    i: usize,
) -> [f64; 3] {
    let (mut gxx, mut gxy, mut gyx, mut gyy) = (0.0, 0.0, 0.0, 0.0);
    for k in 0..6 {
        let dx = nbx[k][i] - u0;
        let dy = nby[k][i] - v0;
        gxx += wm[k][0] * dx;
        gxy += wm[k][1] * dx;
        gyx += wm[k][0] * dy;
        gyy += wm[k][1] * dy;
    }
    [gxx, gyy, 0.5 * (gxy + gyx)]
}

/// The cluster strain of a particle with all six neighbours at full weight. They lie in opposite
/// pairs (k, k + 3) about it, and the least-squares weights of such a cluster are opposite too
/// (w_k = n_k / 3d: M = Σ n nᵀ = 3 I, the centroid is the particle), so Σ_k w_k ⊗ (u_k − u_0) =
/// Σ_{k<3} w_k ⊗ (u_k − u_{k+3}): the particle's own displacement drops out and half the
/// products go. This is the model's strain of a full cluster, in the reference step too.
#[inline(always)]
pub(crate) fn full_cluster_strain(
    wm: &[[f64; 2]; 6],
    nbx: &[&[f64]; 6],
    nby: &[&[f64]; 6],
    i: usize,
) -> [f64; 3] {
    let (mut gxx, mut gxy, mut gyx, mut gyy) = (0.0, 0.0, 0.0, 0.0);
    for k in 0..3 {
        let dx = nbx[k][i] - nbx[k + 3][i];
        let dy = nby[k][i] - nby[k + 3][i];
        gxx += wm[k][0] * dx;
        gxy += wm[k][1] * dx;
        gyx += wm[k][0] * dy;
        gyy += wm[k][1] * dy;
    }
    [gxx, gyy, 0.5 * (gxy + gyx)]
}

/// Bit k set where site k of a row window (at most 64 sites) has not the full cluster.
#[inline(always)]
fn partial_clusters(mask: &[u8]) -> u64 {
    debug_assert!(mask.len() <= 64);
    if let Ok(m) = <&[u8; 64]>::try_from(mask) {
        return !full_cluster_bits(m);
    }
    // A row's last window (and every window of a row shorter than 64 sites): padded with full
    // clusters, so that it takes the same compares.
    let mut m = [FULL_CLUSTER; 64];
    m[..mask.len()].copy_from_slice(mask);
    !full_cluster_bits(&m)
}

/// Bit k set where site k has the full cluster: sixteen sites per byte compare and mask, in SSE2
/// (which every x86_64 has) or simd128; a branch per site (or per eight) mispredicted about once
/// per site without the full cluster.
#[inline(always)]
fn full_cluster_bits(m: &[u8; 64]) -> u64 {
    let mut full = 0u64;
    for (q, c) in m.chunks_exact(16).enumerate() {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `c` is sixteen bytes; SSE2 is part of x86_64.
        let eq = unsafe {
            use std::arch::x86_64::*;
            let v = _mm_loadu_si128(c.as_ptr().cast());
            _mm_movemask_epi8(_mm_cmpeq_epi8(v, _mm_set1_epi8(FULL_CLUSTER as i8))) as u16
        };
        #[cfg(all(target_arch = "wasm32", target_feature = "simd128"))]
        // SAFETY: `c` is sixteen bytes (v128_load has no alignment requirement).
        let eq = unsafe {
            use std::arch::wasm32::*;
            let v = v128_load(c.as_ptr().cast());
            u8x16_bitmask(u8x16_eq(v, u8x16_splat(FULL_CLUSTER)))
        };
        #[cfg(not(any(
            target_arch = "x86_64",
            all(target_arch = "wasm32", target_feature = "simd128")
        )))]
        let eq = c
            .iter()
            .enumerate()
            .fold(0u16, |a, (k, &x)| a | ((x == FULL_CLUSTER) as u16) << k);
        full |= (eq as u64) << (16 * q);
    }
    full
}

/// Calls `f(base + k)` for each set bit k of `bits`, lowest first.
#[inline(always)]
fn for_bits(mut bits: u64, base: usize, mut f: impl FnMut(usize)) {
    while bits != 0 {
        f(base + bits.trailing_zeros() as usize);
        bits &= bits - 1;
    }
}

/// Cluster strain (εxx, εyy, εxy) of every site of row j into `out` (layout [comp][i]).
#[inline(always)]
fn strain_row(sh: &Shared, u: &Disp, j: usize, out: &mut [f64]) {
    let lat = &sh.model.lattice;
    let nx = lat.nx;
    if j == 0 || j + 1 >= lat.ny {
        out.fill(0.0);
        return;
    }
    // The padding columns: every other value is written below.
    for c in 0..3 {
        out[c * nx] = 0.0;
        out[c * nx + nx - 1] = 0.0;
    }
    let off = Lattice::offsets(nx, j % 2 == 1);
    let w = &sh.model.table.w;
    // Every slice below covers the row's real sites (columns 1..nx-1), shifted by a neighbour
    // offset; cutting them to one length up front lets the loop run without bounds checks.
    let n = nx - 2;
    let r0 = j * nx + 1;
    let (ux0, uy0) = (u.window(0, j, 0, n), u.window(1, j, 0, n));
    let nbx = u.windows6(0, j, &off, n);
    let nby = u.windows6(1, j, &off, n);
    let mask = &sh.mask[r0..r0 + n];
    let mat = &lat.site_material[r0..r0 + n];
    let (exx, rest) = out.split_at_mut(nx);
    let (eyy, exy) = rest.split_at_mut(nx);
    let (exx, eyy, exy) = (&mut exx[1..1 + n], &mut eyy[1..1 + n], &mut exy[1..1 + n]);
    // Most sites have the full cluster: all of them with its constant weights first (a loop with
    // no branch and no table lookup), then the few others (faces, notch, cracks) again.
    let full = &w[FULL_CLUSTER as usize];
    let mut custom = sh.custom.cursor(r0);
    for (a, b) in sh.spans.of(j) {
        let nbx_ab: [&[f64]; 6] = std::array::from_fn(|k| &nbx[k][a..b]);
        let nby_ab: [&[f64]; 6] = std::array::from_fn(|k| &nby[k][a..b]);
        wide!(
            sh.simd,
            strain_full(
                full,
                &nbx_ab,
                &nby_ab,
                &mut exx[a..b],
                &mut eyy[a..b],
                &mut exy[a..b]
            )
        );
        // The sites without the full cluster, 64 at a time as a bit mask: a branch per site (or
        // per eight) mispredicted about once per such site, and a crack puts several in a word.
        let mut i = a;
        while i < b {
            let w = (b - i).min(64);
            for_bits(partial_clusters(&mask[i..i + w]), i, |s| {
                let e = if mat[s] == ABSENT {
                    [0.0; 3]
                } else {
                    let ws = sh.model.weights(&mut custom, r0 + s, mask[s]);
                    cluster_strain(ws, &nbx, &nby, ux0[s], uy0[s], s)
                };
                exx[s] = e[0];
                eyy[s] = e[1];
                exy[s] = e[2];
            });
            i += w;
        }
    }
}

/// The forces on the particles of a row window (own E, west E, own NE, own NW, NE and NW of the
/// row below; x then y).
struct Gather<'a> {
    f: [&'a [f64]; 12],
}

impl Gather<'_> {
    /// The sum of the six bond forces on particle i (the order fixes its rounding).
    #[inline(always)]
    fn force(&self, i: usize) -> [f64; 2] {
        let f = &self.f;
        [
            f[0][i] - f[1][i] + f[2][i] + f[3][i] - f[4][i] - f[5][i],
            f[6][i] - f[7][i] + f[8][i] + f[9][i] - f[10][i] - f[11][i],
        ]
    }

    #[inline(always)]
    fn slice(&self, a: usize, b: usize) -> Gather<'_> {
        Gather {
            f: self.f.map(|f| &f[a..b]),
        }
    }
}

/// The inputs of the bonds of one direction over a row window, cut to one length.
struct BondRun<'a> {
    n: [f64; 2],
    len: f64,
    cs: [&'a [f64]; 3],
    ns: [&'a [f64]; 3],
    us: [&'a [f64]; 2],
    ut: [&'a [f64]; 2],
    zeta: &'a [f32],
}

impl BondRun<'_> {
    /// The sum of the two ends' strains (twice the bond strain, `shear_part`).
    #[inline(always)]
    fn strain_sum(&self, i: usize) -> [f64; 3] {
        [
            self.cs[0][i] + self.ns[0][i],
            self.cs[1][i] + self.ns[1][i],
            self.cs[2][i] + self.ns[2][i],
        ]
    }

    #[inline(always)]
    fn du(&self, i: usize) -> [f64; 2] {
        [self.ut[0][i] - self.us[0][i], self.ut[1][i] - self.us[1][i]]
    }

    #[inline(always)]
    fn slice(&self, a: usize, b: usize) -> BondRun<'_> {
        BondRun {
            n: self.n,
            len: self.len,
            cs: self.cs.map(|s| &s[a..b]),
            ns: self.ns.map(|s| &s[a..b]),
            us: self.us.map(|s| &s[a..b]),
            ut: self.ut.map(|s| &s[a..b]),
            zeta: &self.zeta[a..b],
        }
    }
}

/// The vectorisable passes, compiled twice: for the target's baseline and for AVX2 (4 lanes of
/// f64), chosen at run time so that a binary built for any x86-64 uses the wide one. Only the lane
/// width changes, never the arithmetic (no FMA), so both give the same bits. Outputs are `&mut`
/// arguments of these functions so that the compiler knows they alias nothing and vectorises.
mod wide {
    macro_rules! passes {
        ($(#[$attr:meta])*) => {
            use crate::kernel::*;

            $(#[$attr])*
            #[allow(clippy::too_many_arguments)]
            pub fn bond_pass_wide(
                shear: bool,
                energies: bool,
                c: &KClass,
                r: &BondRun,
                dk: &[f32],
                fx: &mut [f64],
                fy: &mut [f64],
                energy: &mut [f64],
                flag: &mut [u64],
            ) -> u64 {
                macro_rules! pass {
                    ($s:literal, $r:literal) => {
                        if energies {
                            bond_pass::<$s, $r, true>(c, r, dk, fx, fy, energy, flag)
                        } else {
                            bond_pass::<$s, $r, false>(c, r, dk, fx, fy, energy, flag)
                        }
                    };
                }
                match (shear, c.rot != 0.0) {
                    (true, true) => pass!(true, true),
                    (true, false) => pass!(true, false),
                    (false, true) => pass!(false, true),
                    (false, false) => pass!(false, false),
                }
            }

            $(#[$attr])*
            #[allow(clippy::too_many_arguments)]
            pub fn shear_pass_wide(
                shear: bool,
                energies: bool,
                c: &KClass,
                r: &BondRun,
                dk: &[f32],
                s: [&mut [f64]; 3],
                energy: &mut [f64],
                flag: &mut [u64],
            ) -> u64 {
                use super::super::variational::shear_pass;
                match (shear, energies) {
                    (true, true) => shear_pass::<true, true>(c, r, dk, s, energy, flag),
                    (true, false) => shear_pass::<true, false>(c, r, dk, s, energy, flag),
                    (false, true) => shear_pass::<false, true>(c, r, dk, s, energy, flag),
                    (false, false) => shear_pass::<false, false>(c, r, dk, s, energy, flag),
                }
            }

            /// With the full clusters' constant weights or each bond's own (`BondWeights`).
            $(#[$attr])*
            #[allow(clippy::too_many_arguments)]
            pub fn force_pass_wide<W: super::super::variational::BondWeights>(
                c: &KClass,
                n: [f64; 2],
                wi: W,
                wj: W,
                us: [&[f64]; 2],
                ut: [&[f64]; 2],
                dk: &[f32],
                ti: [&[f64]; 3],
                tj: [&[f64]; 3],
                fx: &mut [f64],
                fy: &mut [f64],
            ) {
                super::super::variational::force_pass(c, n, wi, wj, us, ut, dk, ti, tj, fx, fy)
            }

            /// `lane_sum` in this build's lanes (the same bits in every build).
            $(#[$attr])*
            pub fn lane_sum_wide(v: &[f64]) -> f64 {
                lane_sum(v)
            }

            $(#[$attr])*
            pub fn tensor_sum_wide(s: [&[f64]; 6], t: &mut [f64]) {
                super::super::variational::tensor_sum(s, t)
            }

            /// Cluster strain of a row window with the full cluster's weights.
            $(#[$attr])*
            #[allow(clippy::too_many_arguments)]
            pub fn strain_full(
                w: &[[f64; 2]; 6],
                nbx: &[&[f64]; 6],
                nby: &[&[f64]; 6],
                exx: &mut [f64],
                eyy: &mut [f64],
                exy: &mut [f64],
            ) {
                let n = exx.len();
                let (eyy, exy) = (&mut eyy[..n], &mut exy[..n]);
                let nbx: [&[f64]; 6] = std::array::from_fn(|k| &nbx[k][..n]);
                let nby: [&[f64]; 6] = std::array::from_fn(|k| &nby[k][..n]);
                for i in 0..n {
                    let e = full_cluster_strain(w, &nbx, &nby, i);
                    exx[i] = e[0];
                    eyy[i] = e[1];
                    exy[i] = e[2];
                }
            }

            /// Free particles of one material: force sum, local damping, new velocity and
            /// position; damping work (over ½ Δt) and, with `energies`, kinetic energy per particle.
            $(#[$attr])*
            #[allow(clippy::too_many_arguments)]
            pub fn integrate_free_wide(
                energies: bool,
                mass: f64,
                p: &StepParams,
                g: &Gather,
                v: [&mut [f64]; 2],
                u: [&mut [f64]; 2],
                kin: &mut [f64],
                damp: &mut [f64],
            ) {
                if energies {
                    integrate_free::<true>(mass, p, g, v, u, kin, damp)
                } else {
                    integrate_free::<false>(mass, p, g, v, u, kin, damp)
                }
            }
        };
    }

    pub mod plain {
        passes!(#[inline(never)]);
    }

    #[cfg(target_arch = "x86_64")]
    pub mod avx2 {
        passes!(#[target_feature(enable = "avx2")]);
    }

    #[cfg(target_arch = "x86_64")]
    pub mod avx512 {
        passes!(#[target_feature(enable = "avx512f")]);

        /// `flagged_indices` sixteen flags at a time: their nonzero lanes' indices packed by
        /// `vpcompressd` and stored whole, the count advanced by the mask's population. The
        /// scalar scan's branch on each group of eight mispredicted about once per flagged bond
        /// (a flagged bond is rare and unpredictable): ~3% of the step at 4M bonds (perf).
        #[target_feature(enable = "avx512f,popcnt")]
        pub fn flagged_indices_wide(flag: &[u64], growing: u64, idx: &mut [u32]) -> usize {
            use std::arch::x86_64::*;
            let m = flag.len();
            let idx = &mut idx[..m];
            let growing = growing as usize;
            let mut n = 0;
            let mut i = 0;
            let mut lanes = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
            let sixteen = _mm512_set1_epi32(16);
            while i + 16 <= m && n < growing {
                // SAFETY: flag[i..i + 16] is in bounds (i + 16 <= m), and so is idx[n..n + 16]:
                // n counts the flags before i, so n <= i.
                unsafe {
                    let a = _mm512_loadu_si512(flag.as_ptr().add(i).cast());
                    let b = _mm512_loadu_si512(flag.as_ptr().add(i + 8).cast());
                    let k = _mm512_test_epi64_mask(a, a) as u16
                        | (_mm512_test_epi64_mask(b, b) as u16) << 8;
                    let packed = _mm512_maskz_compress_epi32(k, lanes);
                    _mm512_storeu_si512(idx.as_mut_ptr().add(n).cast(), packed);
                    n += k.count_ones() as usize;
                }
                lanes = _mm512_add_epi32(lanes, sixteen);
                i += 16;
            }
            if n < growing {
                for (k, &x) in flag.iter().enumerate().skip(i) {
                    if x != 0 {
                        idx[n] = k as u32;
                        n += 1;
                    }
                }
            }
            n
        }
    }
}

/// Free particles of one material: force sum, local damping, new velocity and position; kinetic
/// energy (with `KIN`) and damping work over ½ Δt per particle.
#[inline(always)]
fn integrate_free<const KIN: bool>(
    mass: f64,
    p: &StepParams,
    g: &Gather,
    v: [&mut [f64]; 2],
    u: [&mut [f64]; 2],
    kin: &mut [f64],
    damp: &mut [f64],
) {
    let n = kin.len();
    let [vxs, vys] = v;
    let [ux, uy] = u;
    let (vxs, vys, ux, uy, damp) = (
        &mut vxs[..n],
        &mut vys[..n],
        &mut ux[..n],
        &mut uy[..n],
        &mut damp[..n],
    );
    // Cut to one length here, so that the loop runs without bounds checks.
    let g = Gather {
        f: std::array::from_fn(|k| &g.f[k][..n]),
    };
    let (dt, alpha) = (p.dt, p.alpha);
    let dt_m = dt / mass;
    for i in 0..n {
        let [fx, fy] = g.force(i);
        let (vxo, vyo) = (vxs[i], vys[i]);
        let dampx = alpha * fx.abs() * sgn(vxo);
        let vx = vxo + (fx - dampx) * dt_m;
        let dampy = alpha * fy.abs() * sgn(vyo);
        let vy = vyo + (fy - dampy) * dt_m;
        // The work's factor ½ Δt is taken once per row (`integrate_row`).
        damp[i] = dampx * (vxo + vx) + dampy * (vyo + vy);
        vxs[i] = vx;
        vys[i] = vy;
        ux[i] += vx * dt;
        uy[i] += vy * dt;
        if KIN {
            kin[i] = 0.5 * mass * (vx * vx + vy * vy);
        }
    }
}

/// The bonds of one class over a row window, branch-free, as if no damage grew: force with the
/// stored damage and half the elastic energy. Returns how many bonds may grow (`may_grow`); the
/// caller redoes those with `bond_response`. The arithmetic is `bond_response`'s, term for term,
/// so a bond gets the same bits on either path.
#[inline(always)]
fn bond_pass<const SHEAR: bool, const ROT: bool, const ENERGY: bool>(
    c: &KClass,
    r: &BondRun,
    dk: &[f32],
    fx: &mut [f64],
    fy: &mut [f64],
    energy: &mut [f64],
    flag: &mut [u64],
) -> u64 {
    let m = fx.len();
    let (dk, fy, energy, flag) = (&dk[..m], &mut fy[..m], &mut energy[..m], &mut flag[..m]);
    let r = r.slice(0, m);
    let (kn, ks, rot) = (c.kn, c.ks, c.rot);
    let mut growing = 0u64;
    for i in 0..m {
        let (un, [usx, usy], us2, [n0, n1]) = if ROT {
            deformation(r.n, r.du(i), r.strain_sum(i), r.len, rot)
        } else {
            deformation_linear(r.n, r.du(i), r.strain_sum(i), r.len)
        };
        let keep = 1.0 - dk[i] as f64;
        // A 64-bit flag per bond: a lane of the comparison's own width, so storing it is cheap.
        let g = may_grow::<SHEAR>(c, r.zeta[i] as f64, keep, un, us2) as u64;
        flag[i] = g;
        growing += g;
        fx[i] = keep * (kn * un * n0 + ks * usx);
        fy[i] = keep * (kn * un * n1 + ks * usy);
        if ENERGY {
            energy[i] = 0.5 * keep * (kn * un * un + ks * us2);
        }
    }
    growing
}

/// Prepares a row's per-bond output (`comps` values per direction, layout [dir][comp][i]): a
/// padding row is all zero (returns false); otherwise the padding columns and the directions
/// below `k0` (a halo row needs only NE and NW) are zeroed, and every other value is the
/// caller's to write.
#[inline(always)]
fn clear_row_out(lat: &Lattice, j: usize, k0: usize, comps: usize, out: &mut [f64]) -> bool {
    let nx = lat.nx;
    if j == 0 || j + 1 >= lat.ny {
        out.fill(0.0);
        return false;
    }
    out[..comps * k0 * nx].fill(0.0);
    for c in comps * k0..3 * comps {
        out[c * nx] = 0.0;
        out[c * nx + nx - 1] = 0.0;
    }
    true
}

/// The bonds of row j in direction k over the row's real sites, and the index of the first. The
/// neighbour's strain is in the same row for E, the next row for NE/NW.
#[inline(always)]
fn bond_run<'a>(
    sh: &Shared<'a>,
    u: &Disp<'a>,
    j: usize,
    k: usize,
    s_cur: &'a [f64],
    s_next: &'a [f64],
) -> (BondRun<'a>, usize) {
    let m = sh.model;
    let lat = &m.lattice;
    let nx = lat.nx;
    let n_real = nx - 2;
    let r0 = j * nx + 1;
    let off = Lattice::offsets(nx, j % 2 == 1);
    let (nb_strain, shift) = if k == 0 {
        (s_cur, 1isize)
    } else {
        (s_next, off[k] - nx as isize)
    };
    let nb0 = (1 + shift) as usize;
    let b0 = k * lat.sites() + r0;
    let run = BondRun {
        n: DIRS[k],
        len: lat.d,
        cs: std::array::from_fn(|c| window(s_cur, c * nx + 1, n_real)),
        ns: std::array::from_fn(|c| window(nb_strain, c * nx + nb0, n_real)),
        us: [u.window(0, j, 0, n_real), u.window(1, j, 0, n_real)],
        ut: [
            u.window(0, j, off[k], n_real),
            u.window(1, j, off[k], n_real),
        ],
        zeta: &m.zeta[b0..b0 + n_real],
    };
    (run, b0)
}

/// The per-bond outputs of a row window that `grow_flagged` rewrites, and the bonds' classes.
struct Flagged<'a> {
    cls: &'a [u8],
    dk: &'a mut [f32],
    fx: &'a mut [f64],
    fy: &'a mut [f64],
    energy: &'a mut [f64],
}

/// The flagged bonds `idx` of a row window (`r`, `out`: the window's inputs and outputs, bond
/// `b0` first) through the full law: damage growth, force, energy and events; returns the damage
/// dissipated. `bond_response`'s arithmetic, with the shear map taken once per window, the
/// second-order terms only where the class has them (`deformation_linear` otherwise, as in
/// `bond_pass`) and the bounds checked once per bond: a bond here cost ~230 instructions,
/// most of them recomputing constants and checking eleven slices.
#[inline(never)]
fn grow_flagged(
    sh: &Shared,
    r: &BondRun,
    idx: &[u32],
    out: Flagged,
    b0: u32,
    events: &mut Vec<BondEvent>,
) -> f64 {
    let m = out.fx.len();
    let r = r.slice(0, m);
    let Flagged {
        cls,
        dk,
        fx,
        fy,
        energy,
    } = out;
    let (cls, dk, fy, energy) = (&cls[..m], &mut dk[..m], &mut fy[..m], &mut energy[..m]);
    let map = shear_map(r.n, r.len);
    let fade = sh.model.fade;
    let mut dd = 0.0;
    for &i in idx {
        let i = i as usize;
        assert!(i < m);
        let c = &sh.classes[cls[i] as usize];
        let d_old = dk[i];
        let du = r.du(i);
        let (un, dir) = if c.rot != 0.0 {
            normal_part(r.n, du, c.rot)
        } else {
            ((du[0] * r.n[0] + du[1] * r.n[1]) + 0.0, r.n)
        };
        let us = shear_by_map(map, r.strain_sum(i));
        let rsp = response_of(c, r.zeta[i] as f64, d_old, un, dir, us, sh.shear_damage);
        dk[i] = rsp.damage;
        fx[i] = rsp.f[0];
        fy[i] = rsp.f[1];
        energy[i] = rsp.energy;
        dd += damage_grew(
            d_old,
            rsp.damage,
            rsp.dissipation,
            fade,
            b0 + i as u32,
            events,
        );
    }
    dd
}

/// Writes the indices of a row window's flagged bonds into `idx` (at least `flag.len()` long) in
/// order and returns how many, skipping eight clear flags at a time (one cache line, OR-ed in
/// vector registers) and stopping once the `growing` flagged bonds have been seen. The AVX-512
/// build packs them without a branch instead (`wide::avx512::flagged_indices_wide`).
#[inline(always)]
fn flagged_indices(flag: &[u64], growing: u64, idx: &mut [u32]) -> usize {
    let idx = &mut idx[..flag.len()];
    let growing = growing as usize;
    let mut n = 0;
    let mut groups = flag.chunks_exact(8);
    let mut i = 0;
    for g in groups.by_ref() {
        if n == growing {
            return n;
        }
        if g.iter().fold(0, |a, &b| a | b) != 0 {
            // The group's flags as bits, walked: a branch per flag mispredicted about once
            // per group (a group has one flagged bond, at no telling where).
            let bits = g
                .iter()
                .enumerate()
                .fold(0u64, |a, (k, &x)| a | ((x != 0) as u64) << k);
            for_bits(bits, i, |b| {
                idx[n] = b as u32;
                n += 1;
            });
        }
        i += 8;
    }
    for (k, &x) in groups.remainder().iter().enumerate() {
        if x != 0 {
            idx[n] = (i + k) as u32;
            n += 1;
        }
    }
    n
}

/// `flagged_indices` in the widest build this CPU has: the same indices in the same order.
#[inline(always)]
fn flagged_indices_best(simd: Simd, flag: &[u64], growing: u64, idx: &mut [u32]) -> usize {
    #[cfg(target_arch = "x86_64")]
    if simd == Simd::Avx512 {
        // SAFETY: a stepper holds a level only where the CPU reported it at run time.
        return unsafe { wide::avx512::flagged_indices_wide(flag, growing, idx) };
    }
    let _ = simd;
    flagged_indices(flag, growing, idx)
}

/// The damage dissipated by a bond whose damage went from `d_old` to `d_new` at the elastic
/// energy measure `e`, recording its event if it broke or left the clusters.
#[inline(always)]
fn damage_grew(
    d_old: f32,
    d_new: f32,
    e: f64,
    fade: Fade,
    bond: u32,
    events: &mut Vec<BondEvent>,
) -> f64 {
    if d_new <= d_old {
        return 0.0;
    }
    let broke = d_new >= 1.0;
    let changed = fade.weight(d_new) != fade.weight(d_old);
    if broke || changed {
        events.push(BondEvent {
            bond,
            broke,
            cluster_changed: changed,
        });
    }
    0.5 * (d_new as f64 - d_old as f64) * e
}

/// Forces of the bonds owned by row j (directions `k0..3`) into `out` (layout [dir][comp][i]).
/// `dmg` holds the row's stored damage per direction and is updated; sums and events are recorded
/// only when `own` is set (a halo row belongs to another chunk).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn bond_row(
    sh: &Shared,
    u: &Disp,
    j: usize,
    k0: usize,
    s_cur: &[f64],
    s_next: &[f64],
    dmg: [&mut [f32]; 3],
    out: &mut [f64],
    tmp: &mut RowTmp,
    own: Option<(&mut RowSums, &mut Vec<BondEvent>)>,
) {
    let m = sh.model;
    let nx = m.lattice.nx;
    if !clear_row_out(&m.lattice, j, k0, 2, out) {
        return;
    }
    let energies = sh.p.state_energies;
    let mut se = 0.0;
    let mut dd = 0.0;
    let mut events = Vec::new();
    let [d0, d1, d2] = dmg;
    let mut dmg_dirs = [d0, d1, d2];
    let n_real = nx - 2;
    for (k, dk) in dmg_dirs.iter_mut().enumerate().skip(k0) {
        let (fx_out, fy_out) = out[2 * k * nx..2 * (k + 1) * nx].split_at_mut(nx);
        let (fx_out, fy_out) = (&mut fx_out[1..1 + n_real], &mut fy_out[1..1 + n_real]);
        let (run, b0) = bond_run(sh, u, j, k, s_cur, s_next);
        let cls = &m.bond_class[b0..b0 + n_real];
        let dk = &mut dk[1..1 + n_real];
        let (energy, flag) = (&mut tmp.a[..n_real], &mut tmp.flag[..n_real]);
        // Missing bonds are stored fully broken, so they need no test here: their force is zero,
        // they add no energy and raise no event.
        for (s0, s1) in sh.spans.of(j) {
            let mut growing = 0;
            for &Run { a, b, key } in sh.runs.within(j, Keys::Bonds(k), s0, s1) {
                let (a, b) = (a as usize, b as usize);
                let c = &sh.classes[key as usize];
                let r = run.slice(a, b);
                let (fx, fy, e, fl) = (
                    &mut fx_out[a..b],
                    &mut fy_out[a..b],
                    &mut energy[a..b],
                    &mut flag[a..b],
                );
                growing += wide!(
                    sh.simd,
                    bond_pass_wide(sh.shear_damage, energies, c, &r, &dk[a..b], fx, fy, e, fl)
                );
            }
            // The bonds at or past their peak (none in most rows): the full law, damage growth,
            // energy and events.
            if growing > 0 {
                let n = flagged_indices_best(sh.simd, &flag[s0..s1], growing, &mut tmp.idx);
                dd += grow_flagged(
                    sh,
                    &run.slice(s0, s1),
                    &tmp.idx[..n],
                    Flagged {
                        cls: &cls[s0..s1],
                        dk: &mut dk[s0..s1],
                        fx: &mut fx_out[s0..s1],
                        fy: &mut fy_out[s0..s1],
                        energy: &mut energy[s0..s1],
                    },
                    (b0 + s0) as u32,
                    &mut events,
                );
            }
            if energies {
                se += wide!(sh.simd, lane_sum_wide(&energy[s0..s1]));
            }
        }
    }
    if let Some((sums, ev)) = own {
        sums.strain += se;
        sums.damage += dd;
        ev.extend_from_slice(&events);
    }
}

/// Sum the six bond forces of each particle of row j, apply boundary conditions, damping, move.
#[inline(always)]
fn integrate_row(sh: &Shared, j: usize, f_cur: &[f64], f_prev: &[f64], c: &mut ChunkMut) {
    let m = sh.model;
    let lat = &m.lattice;
    let nx = lat.nx;
    let odd = j % 2 == 1;
    let p = sh.p;
    let base = c.r0 * nx;
    let sums = &mut c.rows[j - c.r0];
    // Row j-1 neighbours: SW owns the NE bond into this site, SE owns the NW bond.
    let (sw, se) = if odd { (1usize, 2usize) } else { (0, 1) };
    let n = nx - 2;
    let r0 = j * nx + 1;
    // Slices of the row's real sites: own bonds at column i, the west neighbour's E bond at i-1,
    // the SW/SE neighbours' NE/NW bonds in the row below.
    let col = |buf, comp: usize, from: usize| window(buf, comp * nx + from, n);
    let (fex, fey) = (col(f_cur, 0, 1), col(f_cur, 1, 1));
    let (fwx, fwy) = (col(f_cur, 0, 0), col(f_cur, 1, 0));
    let (fnex, fney) = (col(f_cur, 2, 1), col(f_cur, 3, 1));
    let (fnwx, fnwy) = (col(f_cur, 4, 1), col(f_cur, 5, 1));
    let (pnex, pney) = (col(f_prev, 2, sw), col(f_prev, 3, sw));
    let (pnwx, pnwy) = (col(f_prev, 4, se), col(f_prev, 5, se));
    let mat = &lat.site_material[r0..r0 + n];
    let bc = &m.bc_slot[r0..r0 + n];
    let row = Gather {
        f: [
            fex, fwx, fnex, fnwx, pnex, pnwx, fey, fwy, fney, fnwy, pney, pnwy,
        ],
    };
    let l0 = r0 - base;
    let (vxs, vys) = (&mut c.vx[l0..l0 + n], &mut c.vy[l0..l0 + n]);
    let [cux, cuy] = &mut c.u;
    let (ux, uy) = (&mut cux[l0..l0 + n], &mut cuy[l0..l0 + n]);
    let tmp = &mut c.scratch.tmp;
    let (kin, damp) = (&mut tmp.a[..n], &mut tmp.b[..n]);
    // The boundary-condition particles of this row (slots are numbered in site order), with the
    // velocities and displacements they start the step with: the free pass below overwrites those.
    let slots = sh.row_slot[j]..sh.row_slot[j + 1];
    tmp.bc_v.clear();
    tmp.bc_v.extend(slots.clone().map(|slot| {
        let i = m.bc_sites[slot].0 as usize - r0;
        [vxs[i], vys[i], ux[i], uy[i]]
    }));
    // Every particle of a run of one material as a free particle, branch-free; the few with a
    // boundary condition are redone below.
    for (s0, s1) in sh.spans.of(j) {
        for &Run { a, b, key: mt } in sh.runs.within(j, Keys::Sites, s0, s1) {
            let (a, b) = (a as usize, b as usize);
            if mt == ABSENT {
                kin[a..b].fill(0.0);
                damp[a..b].fill(0.0);
                continue;
            }
            let g = row.slice(a, b);
            let mass = m.mass[mt as usize];
            let (v, u) = (
                [&mut vxs[a..b], &mut vys[a..b]],
                [&mut ux[a..b], &mut uy[a..b]],
            );
            let (k, d) = (&mut kin[a..b], &mut damp[a..b]);
            wide!(
                sh.simd,
                integrate_free_wide(p.state_energies, mass, &p, &g, v, u, k, d)
            );
        }
    }
    for (slot, &[vxo, vyo, uxo, uyo]) in slots.zip(&tmp.bc_v) {
        let i = m.bc_sites[slot].0 as usize - r0;
        debug_assert_eq!(bc[i] as usize, slot);
        if mat[i] == ABSENT {
            continue;
        }
        let [fx, fy] = row.force(i);
        let mass = m.mass[mat[i] as usize];
        c.bcf[slot - c.slot0] = [fx, fy];
        let rule = m.bc_rules[m.bc_sites[slot].1 as usize];
        let mut own = RowSums::default();
        let vx = integrate_dof(rule.x, fx, vxo, mass, p.dt, p.rate, p.alpha, &mut own);
        let vy = integrate_dof(rule.y, fy, vyo, mass, p.dt, p.rate, p.alpha, &mut own);
        sums.external_work += own.external_work;
        // Its damping work apart from the row's free particles' (which are in other units).
        sums.damping += own.damping;
        damp[i] = 0.0;
        vxs[i] = vx;
        vys[i] = vy;
        ux[i] = uxo + vx * p.dt;
        uy[i] = uyo + vy * p.dt;
        kin[i] = 0.5 * mass * (vx * vx + vy * vy);
    }
    for (s0, s1) in sh.spans.of(j) {
        if p.state_energies {
            sums.kinetic += wide!(sh.simd, lane_sum_wide(&kin[s0..s1]));
        }
        sums.damping += (0.5 * p.dt) * wide!(sh.simd, lane_sum_wide(&damp[s0..s1]));
    }
}

fn run_chunk(sh: &Shared, c: &mut ChunkMut) {
    let nx = sh.model.lattice.nx;
    let r0 = c.r0;
    // Halo: the bonds of row r0-1 (owned by the chunk below) pulling on row r0.
    {
        let u = Disp::new(nx, (c.r0, c.r1), &c.u, c.u_halo);
        let sc = &mut *c.scratch;
        strain_row(sh, &u, r0 - 1, &mut sc.s_next);
        strain_row(sh, &u, r0, &mut sc.s_cur);
        let (h0, rest) = sc.halo.split_at_mut(nx);
        let (h1, h2) = rest.split_at_mut(nx);
        bond_row(
            sh,
            &u,
            r0 - 1,
            1,
            &sc.s_next,
            &sc.s_cur,
            [h0, h1, h2],
            &mut sc.f_prev,
            &mut sc.tmp,
            None,
        );
    }
    for j in r0..c.r1 {
        let l0 = (j - r0) * nx;
        {
            let u = Disp::new(nx, (c.r0, c.r1), &c.u, c.u_halo);
            let sc = &mut *c.scratch;
            strain_row(sh, &u, j + 1, &mut sc.s_next);
            let [d0, d1, d2] = &mut c.dmg;
            let dm = [
                &mut d0[l0..l0 + nx],
                &mut d1[l0..l0 + nx],
                &mut d2[l0..l0 + nx],
            ];
            let sums = &mut c.rows[j - r0];
            bond_row(
                sh,
                &u,
                j,
                0,
                &sc.s_cur,
                &sc.s_next,
                dm,
                &mut sc.f_cur,
                &mut sc.tmp,
                Some((sums, &mut sc.events)),
            );
        }
        let (f_cur, f_prev) = {
            let sc = &mut *c.scratch;
            (
                std::mem::take(&mut sc.f_cur),
                std::mem::take(&mut sc.f_prev),
            )
        };
        integrate_row(sh, j, &f_cur, &f_prev, c);
        let sc = &mut *c.scratch;
        // The current row's bonds become the next row's "below" bonds.
        sc.f_prev = f_cur;
        sc.f_cur = f_prev;
        std::mem::swap(&mut sc.s_cur, &mut sc.s_next);
    }
}

fn split_rows<'a, T>(mut v: &'a mut [T], bounds: &[(usize, usize)], nx: usize) -> Vec<&'a mut [T]> {
    let mut out = Vec::with_capacity(bounds.len());
    let mut at = 0;
    for &(r0, r1) in bounds {
        let (_, rest) = v.split_at_mut(r0 * nx - at);
        let (mine, rest) = rest.split_at_mut((r1 - r0) * nx);
        out.push(mine);
        v = rest;
        at = r1 * nx;
    }
    out
}

/// The arrays a step hands out to its chunks by rows; an empty one is not used by the sweep.
struct Parts<'a> {
    ux: &'a mut [f64],
    uy: &'a mut [f64],
    u_halo: &'a [Vec<f64>],
    vx: &'a mut [f64],
    vy: &'a mut [f64],
    dmg: [&'a mut [f32]; 3],
    rows: &'a mut [RowSums],
    bcf: &'a mut [[f64; 2]],
    scratch: &'a mut [Scratch],
}

/// Row slices of an array for the chunks, or empty ones where the array is empty.
fn rows_or_empty<'a, T>(v: &'a mut [T], bounds: &[(usize, usize)], nx: usize) -> Vec<&'a mut [T]> {
    if v.is_empty() {
        bounds.iter().map(|_| <&mut [T]>::default()).collect()
    } else {
        split_rows(v, bounds, nx)
    }
}

fn chunk_work<'a>(
    bounds: &[(usize, usize)],
    nx: usize,
    slot_bounds: &[(usize, usize)],
    p: Parts<'a>,
) -> Vec<ChunkMut<'a>> {
    let mut ux = rows_or_empty(p.ux, bounds, nx).into_iter();
    let mut uy = rows_or_empty(p.uy, bounds, nx).into_iter();
    let mut vx = rows_or_empty(p.vx, bounds, nx).into_iter();
    let mut vy = rows_or_empty(p.vy, bounds, nx).into_iter();
    let [d0, d1, d2] = p.dmg;
    let mut d0 = rows_or_empty(d0, bounds, nx).into_iter();
    let mut d1 = rows_or_empty(d1, bounds, nx).into_iter();
    let mut d2 = rows_or_empty(d2, bounds, nx).into_iter();
    let mut rows = split_rows(p.rows, bounds, 1).into_iter();
    let mut bcf = rows_or_empty(p.bcf, slot_bounds, 1).into_iter();
    let mut scratch = p.scratch.iter_mut();
    bounds
        .iter()
        .enumerate()
        .map(|(c, &(r0, r1))| ChunkMut {
            r0,
            r1,
            u: [ux.next().unwrap(), uy.next().unwrap()],
            u_halo: &p.u_halo[c],
            vx: vx.next().unwrap(),
            vy: vy.next().unwrap(),
            dmg: [d0.next().unwrap(), d1.next().unwrap(), d2.next().unwrap()],
            bcf: bcf.next().unwrap(),
            slot0: slot_bounds[c].0,
            rows: rows.next().unwrap(),
            scratch: scratch.next().unwrap(),
        })
        .collect()
}

#[cfg(feature = "parallel")]
type WorkersRef<'a> = Option<&'a crate::workers::Workers>;
#[cfg(not(feature = "parallel"))]
type WorkersRef<'a> = Option<&'a ()>;

/// Runs `f` on every chunk: thread t takes chunks t, t + T, …; the chunks touch disjoint rows,
/// and each lock is taken by one thread only (it only makes the hand-over safe to write). Each
/// chunk's time is kept for `Stepper::rebalance`.
fn run_chunks(workers: WorkersRef, work: &mut [ChunkMut], f: impl Fn(&mut ChunkMut) + Sync) {
    #[cfg(feature = "parallel")]
    if let Some(w) = workers {
        let cells: Vec<std::sync::Mutex<&mut ChunkMut>> =
            work.iter_mut().map(std::sync::Mutex::new).collect();
        let t_all = w.len() + 1;
        w.run(|t| {
            for cell in cells.iter().skip(t).step_by(t_all) {
                let mut c = cell.lock().unwrap_or_else(|e| e.into_inner());
                let t0 = std::time::Instant::now();
                f(&mut c);
                c.scratch.busy += t0.elapsed();
            }
        });
        return;
    }
    let _ = workers;
    work.iter_mut().for_each(f);
}

/// Runs steps on a model; owns the per-chunk scratch and halo copies.
pub struct Stepper {
    classes: Vec<KClass>,
    shear_damage: bool,
    chunks: Vec<(usize, usize)>,
    scratch: Vec<Scratch>,
    /// Per chunk, the displacements of the rows next to it (`Disp`), copied before each step.
    u_halo: Vec<Vec<f64>>,
    rows: Vec<RowSums>,
    row_slot: Vec<usize>,
    /// The build of the passes that runs: the widest the CPU has unless told otherwise.
    simd: Simd,
    /// Variational shear springs (`ShearForce::Variational`): the fused pipeline of
    /// `variational.rs` instead of `run_chunk`.
    variational: bool,
    spans: RowSpans,
    runs: KeyRuns,
    /// Steps since the chunks were last re-cut from their times (`rebalance`).
    #[cfg(feature = "parallel")]
    steps_timed: u32,
    #[cfg(feature = "parallel")]
    workers: Option<crate::workers::Workers>,
}

/// The builds of the vectorised passes. Each gives the same bits; only the speed differs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Simd {
    /// The target's baseline (SSE2 on x86-64, simd128 on the WASM build).
    Portable,
    /// 4 lanes of f64.
    Avx2,
    /// 8 lanes of f64.
    Avx512,
}

impl Simd {
    /// The widest build this CPU runs.
    pub fn best() -> Simd {
        #[cfg(target_arch = "x86_64")]
        {
            // Every AVX-512 CPU has POPCNT; the flag scan's build asks for both.
            if std::is_x86_feature_detected!("avx512f") && std::is_x86_feature_detected!("popcnt") {
                return Simd::Avx512;
            }
            if std::is_x86_feature_detected!("avx2") {
                return Simd::Avx2;
            }
        }
        Simd::Portable
    }

    pub fn name(self) -> &'static str {
        match self {
            Simd::Portable => "portable",
            Simd::Avx2 => "avx2",
            Simd::Avx512 => "avx512",
        }
    }
}

/// Below this many swept sites (`RowSpans`) a step is too short to share between threads.
pub const MIN_SITES_PER_CHUNK: usize = 5_000;

/// The chunks are re-cut from their times (`Stepper::rebalance`) after at least this many steps
/// and this much time in the slowest chunk, where the slowest took more than `1 +
/// REBALANCE_SPREAD` times the mean.
#[cfg(feature = "parallel")]
const REBALANCE_MIN_STEPS: u32 = 4;
#[cfg(feature = "parallel")]
const REBALANCE_MIN_SECONDS: f64 = 5e-3;
#[cfg(feature = "parallel")]
const REBALANCE_SPREAD: f64 = 0.02;

impl Stepper {
    /// `threads` = 0 uses all cores. The chunking never changes the result.
    pub fn new(model: &Model, threads: usize) -> Stepper {
        let lat = &model.lattice;
        #[cfg(feature = "parallel")]
        let threads = crate::workers::resolve_threads(threads);
        #[cfg(not(feature = "parallel"))]
        let threads = {
            let _ = threads;
            1
        };
        let real_rows = lat.ny - 2;
        let spans = RowSpans::new(lat);
        // The sites a step sweeps, not the box: a ring in a large box is a small step.
        let by_size = (spans.swept_sites() / MIN_SITES_PER_CHUNK).max(1);
        let n = threads.min(by_size).min((real_rows / 2).max(1)).max(1);
        Self::with_spans(model, spans, n, threads)
    }

    /// Explicit chunk count (tests use it to show the chunking does not change the answer).
    pub fn with_chunks(model: &Model, chunks: usize, threads: usize) -> Stepper {
        Self::with_spans(model, RowSpans::new(&model.lattice), chunks, threads)
    }

    fn with_spans(model: &Model, spans: RowSpans, chunks: usize, threads: usize) -> Stepper {
        let lat = &model.lattice;
        // At most one chunk per real row (`balanced_chunks` clamps).
        let bounds = spans.balanced_chunks(chunks);
        #[cfg(feature = "parallel")]
        let workers = if threads > 1 && bounds.len() > 1 {
            // The stepping thread runs chunks itself, so it needs one thread fewer. Without
            // threads (none could be started) the steps run on the calling thread alone.
            crate::workers::Workers::new(threads.min(bounds.len()) - 1).ok()
        } else {
            None
        };
        #[cfg(not(feature = "parallel"))]
        let _ = threads;
        let variational = model.shear_force == ShearForce::Variational;
        Stepper {
            classes: kernel_classes(model),
            shear_damage: model.classes.iter().any(|c| !c.shear.is_elastic()),
            scratch: bounds
                .iter()
                .map(|_| Scratch::new(lat.nx, variational))
                .collect(),
            variational,
            runs: KeyRuns::new(model, &spans),
            spans,
            u_halo: vec![vec![0.0; 2 * 2 * HALO_ROWS * lat.nx]; bounds.len()],
            chunks: bounds,
            rows: vec![RowSums::default(); lat.ny],
            row_slot: model.row_slot_start(),
            simd: Simd::best(),
            #[cfg(feature = "parallel")]
            steps_timed: 0,
            #[cfg(feature = "parallel")]
            workers,
        }
    }

    /// Run a narrower build of the passes than the widest the CPU has (tests compare them, the
    /// bench times them); a wider one than the CPU has is not taken.
    pub fn set_simd(&mut self, level: Simd) {
        self.simd = level.min(Simd::best());
    }

    /// The build of the passes that steps run.
    pub fn simd(&self) -> Simd {
        self.simd
    }

    pub fn chunks(&self) -> usize {
        self.chunks.len()
    }

    /// How many sites a step sweeps (the occupied windows of the rows, `spans.rs`).
    pub fn swept_sites(&self) -> usize {
        self.spans.swept_sites()
    }

    /// Bytes of scratch state this stepper holds besides the model and state.
    pub fn bytes(&self) -> usize {
        self.u_halo.iter().map(|h| h.len() * 8).sum::<usize>()
            + self.runs.bytes()
            + self
                .scratch
                .iter()
                .map(|s| {
                    (s.s_cur.len() * 2 + s.f_cur.len() * 2) * 8 + s.halo.len() * 4 + s.var.bytes()
                })
                .sum::<usize>()
    }

    /// Re-cuts the chunks from the time each took over the last few steps, so that no thread
    /// waits long for another at the end of a step. Which rows a chunk holds never changes a
    /// bit of the result (tests/determinism.rs re-cuts after every step).
    #[cfg(feature = "parallel")]
    fn rebalance(&mut self) {
        self.steps_timed += 1;
        let slowest = self
            .scratch
            .iter()
            .map(|s| s.busy)
            .max()
            .unwrap_or_default();
        // Enough steps and time that a timer tick or an interrupt is small beside it.
        if self.steps_timed < REBALANCE_MIN_STEPS || slowest.as_secs_f64() < REBALANCE_MIN_SECONDS {
            return;
        }
        self.steps_timed = 0;
        let busy: Vec<f64> = self.scratch.iter().map(|s| s.busy.as_secs_f64()).collect();
        let slowest = slowest.as_secs_f64();
        for s in &mut self.scratch {
            s.busy = std::time::Duration::ZERO;
        }
        let mean = busy.iter().sum::<f64>() / busy.len() as f64;
        if slowest > (1.0 + REBALANCE_SPREAD) * mean {
            self.recut(&busy);
        }
    }

    /// Re-cuts the chunks as if each had taken `busy` (any unit, one value > 0 per chunk):
    /// `rebalance` passes measured times, tests made-up ones. Other values are ignored.
    pub fn recut(&mut self, busy: &[f64]) {
        if busy.len() == self.chunks.len() && busy.iter().all(|t| t.is_finite() && *t > 0.0) {
            self.chunks = self.spans.rebalanced_chunks(&self.chunks, busy);
        }
    }

    /// The row ranges of the chunks, bottom up.
    pub fn chunk_rows(&self) -> &[(usize, usize)] {
        &self.chunks
    }

    /// Advance the state by one time step.
    pub fn step(&mut self, model: &Model, st: &mut State, p: StepParams, report: &mut StepReport) {
        let lat = &model.lattice;
        let nx = lat.nx;
        let ns = lat.sites();
        report.bc_force.resize(model.bc_sites.len(), [0.0; 2]);
        for r in self.rows.iter_mut() {
            *r = RowSums::default();
        }
        // Halo copies of the damage of each chunk's row below, taken before anyone writes.
        let copy_row = |h: &mut [f32], row: usize| {
            for k in 0..3 {
                let a = k * ns + row * nx;
                h[k * nx..(k + 1) * nx].copy_from_slice(&st.damage[a..a + nx]);
            }
        };
        for (c, &(r0, r1)) in self.chunks.iter().enumerate() {
            // The displacements of the rows next to the chunk, before their owners move them;
            // rows past the lattice's edge are never read.
            let h = &mut self.u_halo[c];
            let rows = (r0.saturating_sub(HALO_ROWS)..r0).chain(r1..(r1 + HALO_ROWS).min(lat.ny));
            for row in rows {
                let slot = if row < r0 {
                    row + HALO_ROWS - r0
                } else {
                    HALO_ROWS + row - r1
                };
                for (comp, u) in [&st.ux, &st.uy].into_iter().enumerate() {
                    let a = (comp * 2 * HALO_ROWS + slot) * nx;
                    h[a..a + nx].copy_from_slice(&u[row * nx..(row + 1) * nx]);
                }
            }
            let sc = &mut self.scratch[c];
            if self.variational {
                // The variational pipeline also recomputes row r0 − 2 and the row above.
                if r0 >= 2 {
                    copy_row(&mut sc.var.below2, r0 - 2);
                }
                copy_row(&mut sc.var.below1, r0 - 1);
                copy_row(&mut sc.var.above, r1);
            } else {
                copy_row(&mut sc.halo, r0 - 1);
            }
            sc.events.clear();
        }
        let sh = Shared {
            model,
            classes: &self.classes,
            mask: &st.mask,
            custom: &st.custom,
            p,
            shear_damage: self.shear_damage,
            row_slot: &self.row_slot,
            simd: self.simd,
            spans: &self.spans,
            runs: &self.runs,
        };
        let bounds = &self.chunks;
        let slot_bounds: Vec<(usize, usize)> = bounds
            .iter()
            .map(|&(a, b)| (self.row_slot[a], self.row_slot[b]))
            .collect();
        #[cfg(feature = "parallel")]
        let workers = self.workers.as_ref();
        #[cfg(not(feature = "parallel"))]
        let workers = None;
        let (dm0, rest) = st.damage.split_at_mut(ns);
        let (dm1, dm2) = rest.split_at_mut(ns);
        let dmg = [dm0, dm1, dm2];
        let mut work = chunk_work(
            bounds,
            nx,
            &slot_bounds,
            Parts {
                ux: &mut st.ux,
                uy: &mut st.uy,
                u_halo: &self.u_halo,
                vx: &mut st.vx,
                vy: &mut st.vy,
                dmg,
                rows: &mut self.rows,
                bcf: &mut report.bc_force,
                scratch: &mut self.scratch,
            },
        );
        if self.variational {
            run_chunks(workers, &mut work, |c| run_chunk_variational(&sh, c));
        } else {
            run_chunks(workers, &mut work, |c| run_chunk(&sh, c));
        }
        drop(work);
        #[cfg(feature = "parallel")]
        if self.workers.is_some() {
            self.rebalance();
        }
        let mut total = RowSums::default();
        for r in &self.rows {
            total.add(r);
        }
        report.sums = total;
        report.state_energies = p.state_energies;
        report.events.clear();
        for sc in &self.scratch {
            report.events.extend_from_slice(&sc.events);
        }
        report.refit_energy = update_clusters(model, &self.classes, st, &report.events);
        st.step += 1;
        st.time_s += p.dt;
    }
}

/// A bond whose cluster weight changed gives both its ends new clusters (from the damage at the end
/// of the step, so that the next step's strain and forces use one set of weights). Returns the
/// change of the elastic energy of the bonds touching the refitted sites.
pub fn update_clusters(
    model: &Model,
    classes: &[KClass],
    st: &mut State,
    events: &[BondEvent],
) -> f64 {
    let lat = &model.lattice;
    let ns = lat.sites();
    // A site with several fading bonds is fitted once.
    let mut sites: Vec<usize> = events
        .iter()
        .filter(|e| e.cluster_changed)
        .flat_map(|e| {
            let b = e.bond as usize;
            let (k, s) = (b / ns, b % ns);
            [s, lat.neighbour(s, k)]
        })
        .collect();
    if sites.is_empty() {
        return 0.0;
    }
    sites.sort_unstable();
    sites.dedup();
    let bonds = bonds_of_sites(model, &sites);
    let before = bonds_energy(model, classes, st, &bonds);
    for &site in &sites {
        let (mask, w) = model.site_cluster(&st.damage, site);
        st.mask[site] = mask;
        st.custom.set(site, w);
    }
    let after = bonds_energy(model, classes, st, &bonds);
    after - before
}

/// The bonds with an end at one of `sites` (sorted), each once.
fn bonds_of_sites(model: &Model, sites: &[usize]) -> Vec<usize> {
    let lat = &model.lattice;
    let mut bonds: Vec<usize> = sites
        .iter()
        .flat_map(|&s| {
            (0..6)
                .filter(move |&k| lat.has_bond(s, k))
                .map(move |k| lat.bond_index(s, k))
        })
        .collect();
    bonds.sort_unstable();
    bonds.dedup();
    bonds
}

/// The cluster strain of site `s` from the state's displacements, masks and weights (`custom`
/// walks forward: sites asked for must not decrease).
fn site_strain<'a>(
    model: &'a Model,
    st: &'a State,
    custom: &mut CustomCursor<'a>,
    s: usize,
) -> [f64; 3] {
    let lat = &model.lattice;
    if !lat.is_present(s) {
        return [0.0; 3];
    }
    let w = model.weights(custom, s, st.mask[s]);
    if st.mask[s] == FULL_CLUSTER {
        let ux: [&[f64]; 6] = std::array::from_fn(|k| &st.ux[lat.neighbour(s, k)..][..1]);
        let uy: [&[f64]; 6] = std::array::from_fn(|k| &st.uy[lat.neighbour(s, k)..][..1]);
        return full_cluster_strain(w, &ux, &uy, 0);
    }
    let (mut gxx, mut gxy, mut gyx, mut gyy) = (0.0, 0.0, 0.0, 0.0);
    for (k, wk) in w.iter().enumerate() {
        let j = lat.neighbour(s, k);
        let (dx, dy) = (st.ux[j] - st.ux[s], st.uy[j] - st.uy[s]);
        gxx += wk[0] * dx;
        gxy += wk[1] * dx;
        gyx += wk[0] * dy;
        gyy += wk[1] * dy;
    }
    [gxx, gyy, 0.5 * (gxy + gyx)]
}

/// Σ ½ (1 − D)(k_n u_n² + k_s |u_s|²) (closed bonds: `bond_energy`) over `bonds`, at the state's displacements and clusters.
fn bonds_energy(model: &Model, classes: &[KClass], st: &State, bonds: &[usize]) -> f64 {
    let lat = &model.lattice;
    let ns = lat.sites();
    let ends_of = |b: usize| {
        let (k, s) = (b / ns, b % ns);
        (k, s, lat.neighbour(s, k))
    };
    // Each end's strain once (a site ends up to six of these bonds), in increasing site order
    // so that one cursor walks the fading sites' weights.
    let mut ends: Vec<usize> = bonds
        .iter()
        .flat_map(|&b| {
            let (_, s, j) = ends_of(b);
            [s, j]
        })
        .collect();
    ends.sort_unstable();
    ends.dedup();
    let mut custom = st.custom.cursor(ends.first().copied().unwrap_or(0));
    let strains: Vec<[f64; 3]> = ends
        .iter()
        .map(|&s| site_strain(model, st, &mut custom, s))
        .collect();
    let strain = |s: usize| strains[ends.binary_search(&s).expect("an end")];
    bonds
        .iter()
        .map(|&b| {
            let (k, s, j) = ends_of(b);
            let (ei, ej) = (strain(s), strain(j));
            let es = std::array::from_fn(|c| ei[c] + ej[c]);
            let du = [st.ux[j] - st.ux[s], st.uy[j] - st.uy[s]];
            let c = &classes[model.bond_class[b] as usize];
            let (un, _, us2, _) = deformation(DIRS[k], du, es, lat.d, c.rot);
            bond_energy(c, 1.0 - st.damage[b] as f64, un, us2).0
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The SSE2 mask of partial clusters against a site-by-site test, in full and short windows.
    #[test]
    fn partial_cluster_bits_mark_exactly_the_sites_without_a_full_cluster() {
        let mut x = 12345u32;
        for len in [0usize, 1, 15, 16, 17, 63, 64] {
            for density in [0u32, 3, 30, 100] {
                let mask: Vec<u8> = (0..len)
                    .map(|_| {
                        x = x.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                        if (x >> 8) % 100 < density {
                            (x >> 24) as u8 & 62
                        } else {
                            FULL_CLUSTER
                        }
                    })
                    .collect();
                let want = (0..len).fold(0u64, |a, k| a | ((mask[k] != FULL_CLUSTER) as u64) << k);
                assert_eq!(
                    partial_clusters(&mask),
                    want,
                    "len {len}, density {density}%"
                );
            }
        }
    }

    /// Every build's flag scan against the plain list of nonzero flags, for windows shorter and
    /// longer than a vector, flags packed and sparse, and `growing` both exact and short of the
    /// count (the scan may stop at the `growing`-th flagged bond, not before).
    #[test]
    fn flag_scans_list_the_flagged_bonds_in_order_in_every_build() {
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        let levels = [Simd::Portable, Simd::Avx2, Simd::Avx512];
        for len in [0usize, 1, 7, 8, 15, 16, 17, 31, 64, 100, 537, 1075] {
            for density in [0u64, 1, 8, 50, 100] {
                let flag: Vec<u64> = (0..len).map(|_| (next() % 100 < density) as u64).collect();
                let want: Vec<u32> = (0..len as u32).filter(|&i| flag[i as usize] != 0).collect();
                for growing in [want.len(), want.len() / 2] {
                    for &level in &levels {
                        let level = level.min(Simd::best());
                        let mut idx = vec![u32::MAX; len];
                        let n = flagged_indices_best(level, &flag, growing as u64, &mut idx);
                        assert!(n >= growing && n <= want.len(), "{len} {density} {level:?}");
                        assert_eq!(
                            idx[..n],
                            want[..n],
                            "len {len}, density {density}%, {level:?}"
                        );
                    }
                }
            }
        }
    }
}
