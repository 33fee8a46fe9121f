//! The step with variational shear springs (`ShearForce::Variational`), fused into one sweep.
//!
//! The shear energy Φ_s = Σ_b ½ (1 − D) k_s |u_s|² depends on the displacements through the
//! cluster strains, so its force −∂Φ_s/∂u reaches every member of both ends' clusters. Written per
//! neighbour pair it is still one antisymmetric force per bond (`variational_force`), but it needs
//! the tensor T = ½ Σ S of the particles at both ends, and T of a row needs the bonds of the row
//! below. So the pipeline of the published step gets one more row of lead: to move row j, the
//! sweep takes the strain of row j + 2, the bond law, damage and S of row j + 1, T of row j + 1,
//! then the forces of row j's bonds from T of rows j and j + 1. Only row buffers are kept. A chunk
//! recomputes the two rows below it and the one above it as halos, from copies of their damage
//! taken before the step (their owners update the originals meanwhile).

use super::bond::{
    bond_shear_response, deformation, may_grow_at, shear_tensor, variational_force, ClassAt,
};
use super::flagged::{damage_grew, flagged_indices_best};
use super::integrate::integrate_row;
use super::rows::{bond_run, clear_row_out};
use super::runs::{Keys, Run};
use super::strain::{for_bits, partial_clusters, strain_row};
use super::views::{cut, window, BondRun, ChunkMut, Disp, RowTmp, Shared};
use super::{BondEvent, RowSums, FULL_CLUSTER};
use crate::lattice::{Lattice, DIRS};

/// Row buffers of the variational sweep (each `Scratch` has one).
pub(super) struct VarRows {
    /// Strain of two rows, S of two rows (layout [dir][comp][i], 9 nx), T of two rows (3 nx).
    s_a: Vec<f64>,
    s_b: Vec<f64>,
    sh_prev: Vec<f64>,
    sh_cur: Vec<f64>,
    t_cur: Vec<f64>,
    t_next: Vec<f64>,
    /// Damage copies of rows r0 − 2, r0 − 1 (below) and r1 (above), 3 nx each.
    pub(super) below2: Vec<f32>,
    pub(super) below1: Vec<f32>,
    pub(super) above: Vec<f32>,
    /// The bonds of a row window with a partial cluster at either end, and every bond's weights
    /// where a window has many of them (`force_row`).
    partial: Vec<u32>,
    wi: [Vec<f64>; 2],
    wj: [Vec<f64>; 2],
}

impl VarRows {
    pub(super) fn new(nx: usize) -> VarRows {
        VarRows {
            s_a: vec![0.0; 3 * nx],
            s_b: vec![0.0; 3 * nx],
            sh_prev: vec![0.0; 9 * nx],
            sh_cur: vec![0.0; 9 * nx],
            t_cur: vec![0.0; 3 * nx],
            t_next: vec![0.0; 3 * nx],
            below2: vec![0.0; 3 * nx],
            below1: vec![0.0; 3 * nx],
            above: vec![0.0; 3 * nx],
            partial: Vec::with_capacity(nx),
            wi: [vec![0.0; nx], vec![0.0; nx]],
            wj: [vec![0.0; nx], vec![0.0; nx]],
        }
    }

    pub(super) fn bytes(&self) -> usize {
        (self.s_a.len() * 2 + self.sh_cur.len() * 2 + self.t_cur.len() * 2 + self.wi[0].len() * 4)
            * 8
            + (self.below2.len() * 3) * 4
            + self.partial.capacity() * 4
    }
}

fn split3<T>(v: &mut [T], nx: usize) -> [&mut [T]; 3] {
    let (a, rest) = v.split_at_mut(nx);
    let (b, c) = rest.split_at_mut(nx);
    [a, b, &mut c[..nx]]
}

fn view3<T>(v: &[T], nx: usize) -> [&[T]; 3] {
    [&v[..nx], &v[nx..2 * nx], &v[2 * nx..3 * nx]]
}

/// The rows of one chunk through the fused variational pipeline.
pub(super) fn run_chunk_variational(sh: &Shared, c: &mut ChunkMut) {
    let nx = sh.model.lattice.nx;
    let (r0, r1) = (c.r0, c.r1);
    let mut sc = std::mem::replace(&mut c.scratch.var, VarRows::new(0));
    let u = Disp::new(nx, (r0, r1), &c.u, c.u_halo);
    // Prologue: S of rows r0 − 2 (NE, NW: they reach row r0 − 1) and r0 − 1, T of rows r0 − 1
    // and r0, and the forces of row r0 − 1's NE and NW bonds pulling on row r0.
    if r0 >= 2 {
        strain_row(sh, &u, r0 - 2, &mut sc.s_a);
        strain_row(sh, &u, r0 - 1, &mut sc.s_b);
        shear_row(
            sh,
            &u,
            r0 - 2,
            1,
            &sc.s_a,
            &sc.s_b,
            split3(&mut sc.below2, nx),
            &mut sc.sh_prev,
            &mut c.scratch.tmp,
            None,
        );
    } else {
        strain_row(sh, &u, r0 - 1, &mut sc.s_b);
        sc.sh_prev.fill(0.0);
    }
    strain_row(sh, &u, r0, &mut sc.s_a);
    shear_row(
        sh,
        &u,
        r0 - 1,
        0,
        &sc.s_b,
        &sc.s_a,
        split3(&mut sc.below1, nx),
        &mut sc.sh_cur,
        &mut c.scratch.tmp,
        None,
    );
    tensor_row(sh, r0 - 1, &sc.sh_cur, &sc.sh_prev, &mut sc.t_cur);
    std::mem::swap(&mut sc.sh_prev, &mut sc.sh_cur);
    // Now s_a = strain of row r0, sh_prev = S of row r0 − 1, t_cur = T of row r0 − 1.
    strain_row(sh, &u, r0 + 1, &mut sc.s_b);
    {
        let l0 = 0;
        let [d0, d1, d2] = &mut c.dmg;
        shear_row(
            sh,
            &u,
            r0,
            0,
            &sc.s_a,
            &sc.s_b,
            [
                &mut d0[l0..l0 + nx],
                &mut d1[l0..l0 + nx],
                &mut d2[l0..l0 + nx],
            ],
            &mut sc.sh_cur,
            &mut c.scratch.tmp,
            Some((&mut c.rows[0], &mut c.scratch.events)),
        );
    }
    tensor_row(sh, r0, &sc.sh_cur, &sc.sh_prev, &mut sc.t_next);
    force_row(
        sh,
        &u,
        r0 - 1,
        1,
        view3(&sc.below1, nx),
        &sc.t_cur,
        &sc.t_next,
        (&mut sc.partial, &mut sc.wi, &mut sc.wj),
        &mut c.scratch.f_prev,
    );
    std::mem::swap(&mut sc.sh_prev, &mut sc.sh_cur);
    std::mem::swap(&mut sc.t_cur, &mut sc.t_next);
    // s_b = strain of row r0 + 1 (the next row's "current"), sh_prev = S of row r0, t_cur = T of
    // row r0.
    std::mem::swap(&mut sc.s_a, &mut sc.s_b);
    for j in r0..r1 {
        let u = Disp::new(nx, (r0, r1), &c.u, c.u_halo);
        // s_a: strain of row j + 1; the bond law of row j + 1 needs row j + 2's too.
        strain_row(sh, &u, j + 2, &mut sc.s_b);
        if j + 1 < r1 {
            let l1 = (j + 1 - r0) * nx;
            let [d0, d1, d2] = &mut c.dmg;
            shear_row(
                sh,
                &u,
                j + 1,
                0,
                &sc.s_a,
                &sc.s_b,
                [
                    &mut d0[l1..l1 + nx],
                    &mut d1[l1..l1 + nx],
                    &mut d2[l1..l1 + nx],
                ],
                &mut sc.sh_cur,
                &mut c.scratch.tmp,
                Some((&mut c.rows[j + 1 - r0], &mut c.scratch.events)),
            );
        } else {
            shear_row(
                sh,
                &u,
                j + 1,
                0,
                &sc.s_a,
                &sc.s_b,
                split3(&mut sc.above, nx),
                &mut sc.sh_cur,
                &mut c.scratch.tmp,
                None,
            );
        }
        tensor_row(sh, j + 1, &sc.sh_cur, &sc.sh_prev, &mut sc.t_next);
        let l0 = (j - r0) * nx;
        {
            let [d0, d1, d2] = &c.dmg;
            let dm = [&d0[l0..l0 + nx], &d1[l0..l0 + nx], &d2[l0..l0 + nx]];
            force_row(
                sh,
                &u,
                j,
                0,
                dm,
                &sc.t_cur,
                &sc.t_next,
                (&mut sc.partial, &mut sc.wi, &mut sc.wj),
                &mut c.scratch.f_cur,
            );
        }
        let (f_cur, f_prev) = (
            std::mem::take(&mut c.scratch.f_cur),
            std::mem::take(&mut c.scratch.f_prev),
        );
        integrate_row(sh, j, &f_cur, &f_prev, c);
        c.scratch.f_prev = f_cur;
        c.scratch.f_cur = f_prev;
        std::mem::swap(&mut sc.sh_prev, &mut sc.sh_cur);
        std::mem::swap(&mut sc.t_cur, &mut sc.t_next);
        std::mem::swap(&mut sc.s_a, &mut sc.s_b);
    }
    c.scratch.var = sc;
}

/// The bonds of one class over a row window (or of several, each with its own constants:
/// `ClassAt`), branch-free, as if no damage grew: shear tensor S with the stored damage and half
/// the elastic energy; flags the bonds that may grow. Term for term `bond_shear_response`'s
/// arithmetic.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn shear_pass<const SHEAR: bool, const ENERGY: bool, C: ClassAt>(
    c: C,
    rot: f64,
    r: &BondRun,
    dk: &[f32],
    s: [&mut [f64]; 3],
    energy: &mut [f64],
    flag: &mut [u64],
) -> u64 {
    let m = energy.len();
    let [sxx, syy, sxy] = s;
    let (dk, flag) = (&dk[..m], &mut flag[..m]);
    let (sxx, syy, sxy) = (&mut sxx[..m], &mut syy[..m], &mut sxy[..m]);
    let r = r.slice(0, m);
    let c = c.cut(m);
    let mut growing = 0u64;
    for i in 0..m {
        let (un, us, us2, _) = deformation(r.n, r.du(i), r.strain_sum(i), r.len, rot);
        let keep = 1.0 - dk[i] as f64;
        let g = may_grow_at::<SHEAR, C>(&c, i, r.zeta[i] as f64, keep, un, us2) as u64;
        flag[i] = g;
        growing += g;
        let (kn, ks) = (c.kn(i), c.ks(i));
        let t = shear_tensor(keep, ks * r.len, us, r.n);
        sxx[i] = t[0];
        syy[i] = t[1];
        sxy[i] = t[2];
        if ENERGY {
            energy[i] = 0.5 * keep * (kn * un * un + ks * us2);
        }
    }
    growing
}

/// S of the bonds owned by row j (directions `k0..3`) into `out` (layout [dir][comp][i], 9 nx),
/// with damage growth, energy and events as `bond_row` has them.
#[allow(clippy::too_many_arguments)]
fn shear_row(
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
    if !clear_row_out(&m.lattice, j, k0, 3, out) {
        return;
    }
    let fade = m.fade;
    let energies = sh.p.state_energies;
    let mut se = 0.0;
    let mut dd = 0.0;
    let mut events = Vec::new();
    let [d0, d1, d2] = dmg;
    let mut dmg_dirs = [d0, d1, d2];
    let n_real = nx - 2;
    let w0 = sh.spans.first(j);
    // Every class has the model's bond kinematics.
    let rot = sh.classes.first().map_or(0.0, |c| c.rot);
    for (k, dk) in dmg_dirs.iter_mut().enumerate().skip(k0) {
        let (sxx, rest) = out[3 * k * nx..3 * (k + 1) * nx].split_at_mut(nx);
        let (syy, sxy) = rest.split_at_mut(nx);
        let (sxx, syy, sxy) = (
            &mut sxx[1..1 + n_real],
            &mut syy[1..1 + n_real],
            &mut sxy[1..1 + n_real],
        );
        let (run, b0) = bond_run(sh, u, j, k, s_cur, s_next);
        let cls = &m.bond_class[b0..b0 + n_real];
        let dk = &mut dk[1..1 + n_real];
        let (energy, flag) = (&mut tmp.a[..n_real], &mut tmp.flag[..n_real]);
        for (w, (s0, s1)) in sh.spans.of(j).enumerate() {
            let mut growing = 0;
            // The bonds [a, b) of the window with the constants `c`.
            macro_rules! pass {
                ($c:expr, $a:expr, $b:expr) => {{
                    let (a, b) = ($a, $b);
                    let (x, y, xy) = (&mut sxx[a..b], &mut syy[a..b], &mut sxy[a..b]);
                    let (r, d, e, fl) = (
                        run.slice(a, b),
                        &dk[a..b],
                        &mut energy[a..b],
                        &mut flag[a..b],
                    );
                    wide!(
                        sh.simd,
                        shear_pass_wide(sh.shear_damage, energies, $c, rot, &r, d, x, y, xy, e, fl)
                    )
                }};
            }
            if let Some((e, c)) = sh.runs.mixed(w0 + w, k, s0, s1) {
                // The padding's flags are not the window's (`runs::PAD`).
                growing += pass!(c, s0, e) - flag[s1..e].iter().sum::<u64>();
            } else {
                for &Run { a, b, key } in sh.runs.within(j, Keys::Bonds(k), s0, s1) {
                    growing += pass!(&sh.classes[key as usize], a as usize, b as usize);
                }
            }
            let n = flagged_indices_best(sh.simd, &flag[s0..s1], growing, &mut tmp.idx);
            for &i in &tmp.idx[..n] {
                let i = s0 + i as usize;
                let c = &sh.classes[cls[i] as usize];
                let d_old = dk[i];
                let rsp = bond_shear_response(
                    c,
                    run.zeta[i] as f64,
                    d_old,
                    run.n,
                    run.du(i),
                    run.strain_sum(i),
                    run.len,
                    sh.shear_damage,
                );
                let (d_new, t) = (rsp.damage, rsp.s);
                dk[i] = d_new;
                sxx[i] = t[0];
                syy[i] = t[1];
                sxy[i] = t[2];
                energy[i] = rsp.energy;
                dd += damage_grew(
                    d_old,
                    d_new,
                    rsp.dissipation,
                    fade,
                    (b0 + i) as u32,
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

/// T = ½ ΣS over the six bonds of each particle of row j into `t` (layout [comp][i], 3 nx), in
/// the gather order of `integrate_row` (E, W's E, NE, NW, SW's NE, SE's NW). `s_cur` holds S of
/// row j's bonds, `s_prev` of row j − 1's. The padding columns stay zero.
fn tensor_row(sh: &Shared, j: usize, s_cur: &[f64], s_prev: &[f64], t: &mut [f64]) {
    let lat = &sh.model.lattice;
    let nx = lat.nx;
    if j == 0 || j + 1 >= lat.ny {
        t.fill(0.0);
        return;
    }
    let (sw, se) = if j % 2 == 1 { (1usize, 2usize) } else { (0, 1) };
    let n = nx - 2;
    for (c, tc) in t.chunks_exact_mut(nx).enumerate() {
        let e = window(s_cur, c * nx + 1, n);
        let w = window(s_cur, c * nx, n);
        let ne = window(s_cur, (3 + c) * nx + 1, n);
        let nw = window(s_cur, (6 + c) * nx + 1, n);
        let pne = window(s_prev, (3 + c) * nx + sw, n);
        let pnw = window(s_prev, (6 + c) * nx + se, n);
        let tc = &mut tc[1..1 + n];
        for (a, b) in sh.spans.of(j) {
            let s = cut([e, w, ne, nw, pne, pnw], a, b);
            wide!(sh.simd, tensor_sum_wide(s, &mut tc[a..b]));
        }
    }
}

/// T = ½ (((((S_E + S_W) + S_NE) + S_NW) + S_SW) + S_SE) of one component over a row.
#[inline(always)]
pub(crate) fn tensor_sum(s: [&[f64]; 6], t: &mut [f64]) {
    let n = t.len();
    let [e, w, ne, nw, pne, pnw] = cut(s, 0, n);
    for i in 0..n {
        t[i] = 0.5 * (((((e[i] + w[i]) + ne[i]) + nw[i]) + pne[i]) + pnw[i]);
    }
}

/// The weights through which a bond's ends' T pull (`variational_force`): one pair for a window
/// of full clusters, or one per bond.
pub(crate) trait BondWeights: Copy {
    fn cut(self, m: usize) -> Self;
    fn at(&self, i: usize) -> [f64; 2];
}

impl BondWeights for [f64; 2] {
    #[inline(always)]
    fn cut(self, _: usize) -> Self {
        self
    }
    #[inline(always)]
    fn at(&self, _: usize) -> [f64; 2] {
        *self
    }
}

impl BondWeights for [&[f64]; 2] {
    #[inline(always)]
    fn cut(self, m: usize) -> Self {
        [&self[0][..m], &self[1][..m]]
    }
    #[inline(always)]
    fn at(&self, i: usize) -> [f64; 2] {
        [self[0][i], self[1][i]]
    }
}

/// The forces of one class's bonds over a row window, with the ends' weights `wi`, `wj` (the
/// full clusters' constants, or the window's per bond).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn force_pass<W: BondWeights, C: ClassAt>(
    c: C,
    rot: f64,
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
    let m = fx.len();
    let (fy, dk) = (&mut fy[..m], &dk[..m]);
    let (us, ut) = (cut(us, 0, m), cut(ut, 0, m));
    let (ti, tj) = (cut(ti, 0, m), cut(tj, 0, m));
    let (wi, wj) = (wi.cut(m), wj.cut(m));
    let c = c.cut(m);
    for i in 0..m {
        let du = [ut[0][i] - us[0][i], ut[1][i] - us[1][i]];
        let f = variational_force(
            c.kn(i),
            rot,
            c.closure(i),
            1.0 - dk[i] as f64,
            n,
            du,
            [ti[0][i], ti[1][i], ti[2][i]],
            wi.at(i),
            [tj[0][i], tj[1][i], tj[2][i]],
            wj.at(i),
        );
        fx[i] = f[0];
        fy[i] = f[1];
    }
}

/// A window whose bonds with a partial cluster at either end are more than one in this many takes
/// per-bond weights in the vector pass (`force_row`).
const PARTIAL_DENSE: usize = 8;

/// Forces of the bonds owned by row j (directions `k0..3`) into `out` (layout [dir][comp][i]),
/// from the row's updated damage `dmg` (per direction, nx each) and T of rows j and j + 1.
#[allow(clippy::too_many_arguments)]
fn force_row(
    sh: &Shared,
    u: &Disp,
    j: usize,
    k0: usize,
    dmg: [&[f32]; 3],
    t_row: &[f64],
    t_next: &[f64],
    (partial, wi_row, wj_row): (&mut Vec<u32>, &mut [Vec<f64>; 2], &mut [Vec<f64>; 2]),
    out: &mut [f64],
) {
    let m = sh.model;
    let lat = &m.lattice;
    let nx = lat.nx;
    let ns = lat.sites();
    if !clear_row_out(lat, j, k0, 2, out) {
        return;
    }
    let off = Lattice::offsets(nx, j % 2 == 1);
    let w = &m.table.w;
    let full = &w[FULL_CLUSTER as usize];
    let n_real = nx - 2;
    let r0 = j * nx + 1;
    let w0 = sh.spans.first(j);
    let rot = sh.classes.first().map_or(0.0, |c| c.rot);
    for k in k0..3 {
        let (fx_out, fy_out) = out[2 * k * nx..2 * (k + 1) * nx].split_at_mut(nx);
        let (fx_out, fy_out) = (&mut fx_out[1..1 + n_real], &mut fy_out[1..1 + n_real]);
        let t0 = (r0 as isize + off[k]) as usize;
        let b0 = k * ns + r0;
        let us = [u.window(0, j, 0, n_real), u.window(1, j, 0, n_real)];
        let ut = [
            u.window(0, j, off[k], n_real),
            u.window(1, j, off[k], n_real),
        ];
        // The far end's T: the same row one column on for E, the next row for NE and NW.
        let (t_far, col) = if k == 0 {
            (t_row, 2usize)
        } else {
            (t_next, (1 + off[k] - nx as isize) as usize)
        };
        let ti: [&[f64]; 3] = std::array::from_fn(|c| window(t_row, c * nx + 1, n_real));
        let tj: [&[f64]; 3] = std::array::from_fn(|c| window(t_far, c * nx + col, n_real));
        let dk = &dmg[k][1..1 + n_real];
        let cls = &m.bond_class[b0..b0 + n_real];
        let n = DIRS[k];
        let mi = &sh.mask[r0..r0 + n_real];
        let mj = &sh.mask[t0..t0 + n_real];
        let (mut ci, mut cj) = (sh.custom.cursor(r0), sh.custom.cursor(t0));
        for (w, (s0, s1)) in sh.spans.of(j).enumerate() {
            // The bonds with another cluster at either end: faces, notch, cracks, missing bonds.
            partial.clear();
            let mut i = s0;
            while i < s1 {
                let w = (s1 - i).min(64);
                let bits = partial_clusters(&mi[i..i + w]) | partial_clusters(&mj[i..i + w]);
                for_bits(bits, i, |b| partial.push(b as u32));
                i += w;
            }
            // Where they are many (a face along the row), every bond of the window takes its
            // weights from a row of them in the vector pass; where they are few, the full
            // clusters' constants do and the few are redone one by one. The same arithmetic
            // either way, so the same bits.
            let by_bond = partial.len() * PARTIAL_DENSE > s1 - s0;
            if by_bond {
                for q in 0..2 {
                    wi_row[q][s0..s1].fill(full[k][q]);
                    wj_row[q][s0..s1].fill(full[k + 3][q]);
                }
                for &i in partial.iter() {
                    let i = i as usize;
                    let wi = m.weights(&mut ci, r0 + i, mi[i])[k];
                    let wj = m.weights(&mut cj, t0 + i, mj[i])[k + 3];
                    for q in 0..2 {
                        wi_row[q][i] = wi[q];
                        wj_row[q][i] = wj[q];
                    }
                }
            }
            // The bonds [a, b) of the window with the constants `c`.
            macro_rules! pass {
                ($c:expr, $a:expr, $b:expr) => {{
                    let (c, a, b) = ($c, $a, $b);
                    let (fx, fy) = (&mut fx_out[a..b], &mut fy_out[a..b]);
                    let (us, ut) = (cut(us, a, b), cut(ut, a, b));
                    let (ti, tj) = (cut(ti, a, b), cut(tj, a, b));
                    let d = &dk[a..b];
                    if by_bond {
                        let wi = [&wi_row[0][a..b], &wi_row[1][a..b]];
                        let wj = [&wj_row[0][a..b], &wj_row[1][a..b]];
                        wide!(
                            sh.simd,
                            force_pass_wide(c, rot, n, wi, wj, us, ut, d, ti, tj, fx, fy)
                        );
                    } else {
                        let (wi, wj) = (full[k], full[k + 3]);
                        wide!(
                            sh.simd,
                            force_pass_wide(c, rot, n, wi, wj, us, ut, d, ti, tj, fx, fy)
                        );
                    }
                }};
            }
            if let Some((e, c)) = sh.runs.mixed(w0 + w, k, s0, s1) {
                pass!(c, s0, e);
            } else {
                for &Run { a, b, key } in sh.runs.within(j, Keys::Bonds(k), s0, s1) {
                    pass!(&sh.classes[key as usize], a as usize, b as usize);
                }
            }
            if by_bond {
                continue;
            }
            for &i in partial.iter() {
                let i = i as usize;
                let c = &sh.classes[cls[i] as usize];
                let f = variational_force(
                    c.kn,
                    c.rot,
                    c.closure,
                    1.0 - dk[i] as f64,
                    n,
                    [ut[0][i] - us[0][i], ut[1][i] - us[1][i]],
                    [ti[0][i], ti[1][i], ti[2][i]],
                    m.weights(&mut ci, r0 + i, mi[i])[k],
                    [tj[0][i], tj[1][i], tj[2][i]],
                    m.weights(&mut cj, t0 + i, mj[i])[k + 3],
                );
                fx_out[i] = f[0];
                fy_out[i] = f[1];
            }
        }
    }
}
