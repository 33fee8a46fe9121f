//! A bond's law in the step's form: class constants, the normal and shear deformations, the
//! damage update, crack closure, the shear spring's force and the energy of a bond.

use crate::law::damage;
use crate::model::Model;
use crate::spec::BondKinematics;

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
pub(super) fn shear_by_map([a, b, c, d]: [f64; 4], es: [f64; 3]) -> ([f64; 2], f64) {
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
pub(super) fn deformation(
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
pub(super) fn deformation_linear(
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
pub(super) fn shear_tensor(keep: f64, ks_len: f64, us: [f64; 2], n: [f64; 2]) -> [f64; 3] {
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
pub(super) fn t_dot_w(t: [f64; 3], w: [f64; 2]) -> [f64; 2] {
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
pub(super) fn may_grow<const SHEAR: bool>(
    c: &KClass,
    zeta: f64,
    keep: f64,
    un: f64,
    us2: f64,
) -> bool {
    may_grow_at::<SHEAR, _>(&c, 0, zeta, keep, un, us2)
}

/// `may_grow` with the constants of bond `i` of a pass (`ClassAt`).
#[inline(always)]
pub(super) fn may_grow_at<const SHEAR: bool, C: ClassAt>(
    c: &C,
    i: usize,
    zeta: f64,
    keep: f64,
    un: f64,
    us2: f64,
) -> bool {
    let mut grows = un >= c.d1(i) * (zeta * c.uu(i));
    if SHEAR {
        grows |= us2.sqrt() >= c.sd1(i) * (zeta * c.suu(i));
    }
    // Not yet broken: 1 − D > 0 is D < 1 (both exact for a stored damage in [0, 1]), tested on
    // the f64 lanes the other comparisons use, so the mask needs no repacking from f32 lanes.
    (grows & (keep > 0.0)) | (c.closure(i) & (un < 0.0) & (keep < 1.0))
}

/// The class constants a bond pass reads for its bond `i`: one class's for a run of it
/// (`&KClass`), or each bond's own where a window holds several classes in short runs
/// (`runs::ClassLanes`). The same values either way, so the same bits.
pub(crate) trait ClassAt: Copy {
    /// The first `m` bonds.
    fn cut(self, m: usize) -> Self;
    fn kn(&self, i: usize) -> f64;
    fn ks(&self, i: usize) -> f64;
    fn d1(&self, i: usize) -> f64;
    fn uu(&self, i: usize) -> f64;
    fn sd1(&self, i: usize) -> f64;
    fn suu(&self, i: usize) -> f64;
    fn closure(&self, i: usize) -> bool;
}

impl ClassAt for &KClass {
    #[inline(always)]
    fn cut(self, _: usize) -> Self {
        self
    }
    #[inline(always)]
    fn kn(&self, _: usize) -> f64 {
        self.kn
    }
    #[inline(always)]
    fn ks(&self, _: usize) -> f64 {
        self.ks
    }
    #[inline(always)]
    fn d1(&self, _: usize) -> f64 {
        self.d1
    }
    #[inline(always)]
    fn uu(&self, _: usize) -> f64 {
        self.uu
    }
    #[inline(always)]
    fn sd1(&self, _: usize) -> f64 {
        self.sd1
    }
    #[inline(always)]
    fn suu(&self, _: usize) -> f64 {
        self.suu
    }
    #[inline(always)]
    fn closure(&self, _: usize) -> bool {
        self.closure
    }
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
pub(super) fn response_of(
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

/// sign(v) with sgn(0) = 0 (Eq. 26's local damping).
#[inline(always)]
pub(crate) fn sgn(v: f64) -> f64 {
    if v > 0.0 {
        1.0
    } else if v < 0.0 {
        -1.0
    } else {
        0.0
    }
}
