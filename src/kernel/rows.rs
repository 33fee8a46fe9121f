//! The row passes: a row's bonds (normal and shear, with damage) in runs of one class, the flagged
//! bonds' full law, and one chunk's fused sweep over its rows.

use super::bond::{deformation, deformation_linear, may_grow, KClass};
use super::flagged::{flagged_indices_best, grow_flagged, Flagged};
use super::integrate::integrate_row;
use super::runs::{Keys, Run};
use super::strain::strain_row;
use super::views::{window, BondRun, ChunkMut, Disp, RowTmp, Shared};
use super::{BondEvent, RowSums};
use crate::lattice::{Lattice, DIRS};

/// The bonds of one class over a row window, branch-free, as if no damage grew: force with the
/// stored damage and half the elastic energy. Returns how many bonds may grow (`may_grow`); the
/// caller redoes those with `bond_response`. The arithmetic is `bond_response`'s, term for term,
/// so a bond gets the same bits on either path.
#[inline(always)]
pub(super) fn bond_pass<const SHEAR: bool, const ROT: bool, const ENERGY: bool>(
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
pub(super) fn clear_row_out(
    lat: &Lattice,
    j: usize,
    k0: usize,
    comps: usize,
    out: &mut [f64],
) -> bool {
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
pub(super) fn bond_run<'a>(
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

/// Forces of the bonds owned by row j (directions `k0..3`) into `out` (layout [dir][comp][i]).
/// `dmg` holds the row's stored damage per direction and is updated; sums and events are recorded
/// only when `own` is set (a halo row belongs to another chunk).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn bond_row(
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

pub(super) fn run_chunk(sh: &Shared, c: &mut ChunkMut) {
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
