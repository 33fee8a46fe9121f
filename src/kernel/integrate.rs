//! The integrator: each particle's force sum, boundary conditions, local damping (Eqs. 24–26) and
//! the move, per degree of freedom, per run of free particles and per row.

use super::bond::sgn;
use super::runs::{Keys, Run};
use super::views::{cut, window, ChunkMut, Gather, Shared};
use super::{RowSums, StepParams};
use crate::lattice::ABSENT;
use crate::model::Dof;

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
        Dof::Force(f_ext) => {
            let f = f + f_ext;
            let damp = alpha * f.abs() * sgn(v_old);
            let v = v_old + (f - damp) * (dt / mass);
            let v_mid = 0.5 * (v_old + v);
            sums.damping += damp * v_mid * dt;
            sums.external_work += f_ext * v_mid * dt;
            v
        }
        Dof::Velocity(v_ref) => {
            let v = v_ref * rate;
            // The boundary supplies the inertia change and balances the internal force.
            sums.external_work += (mass * (v - v_old) - f * dt) * (0.5 * (v_old + v));
            v
        }
    }
}

/// Free particles of one material: force sum, local damping, new velocity and position; kinetic
/// energy (with `KIN`) and damping work over ½ Δt per particle.
#[inline(always)]
pub(super) fn integrate_free<const KIN: bool>(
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
    let g = Gather { f: cut(g.f, 0, n) };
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

/// Sum the six bond forces of each particle of row j, apply boundary conditions, damping, move.
#[inline(always)]
pub(super) fn integrate_row(
    sh: &Shared,
    j: usize,
    f_cur: &[f64],
    f_prev: &[f64],
    c: &mut ChunkMut,
) {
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
            let (vx, vy) = (&mut vxs[a..b], &mut vys[a..b]);
            let (x, y) = (&mut ux[a..b], &mut uy[a..b]);
            let (k, d) = (&mut kin[a..b], &mut damp[a..b]);
            wide!(
                sh.simd,
                integrate_free_wide(p.state_energies, mass, &p, &g, vx, vy, x, y, k, d)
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
