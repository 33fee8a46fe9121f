//! Flagged bonds: the few per row at or past their peak (or in contact), found by a branch-free
//! scan and taken through the full law after the vector pass.

use super::bond::{normal_part, response_of, shear_by_map, shear_map};
use super::strain::for_bits;
use super::views::{BondRun, Shared};
#[cfg(target_arch = "x86_64")]
use super::wide;
use super::{BondEvent, Simd};
use crate::cluster::Fade;

/// The per-bond outputs of a row window that `grow_flagged` rewrites, and the bonds' classes.
pub(super) struct Flagged<'a> {
    pub(super) cls: &'a [u8],
    pub(super) dk: &'a mut [f32],
    pub(super) fx: &'a mut [f64],
    pub(super) fy: &'a mut [f64],
    pub(super) energy: &'a mut [f64],
}

/// The flagged bonds `idx` of a row window (`r`, `out`: the window's inputs and outputs, bond
/// `b0` first) through the full law: damage growth, force, energy and events; returns the damage
/// dissipated. `bond_response`'s arithmetic, with the shear map taken once per window, the
/// second-order terms only where the class has them (`deformation_linear` otherwise, as in
/// `bond_pass`) and the bounds checked once per bond: a bond here cost ~230 instructions,
/// most of them recomputing constants and checking eleven slices.
#[inline(never)]
pub(super) fn grow_flagged(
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
pub(super) fn flagged_indices(flag: &[u64], growing: u64, idx: &mut [u32]) -> usize {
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
pub(super) fn flagged_indices_best(
    simd: Simd,
    flag: &[u64],
    growing: u64,
    idx: &mut [u32],
) -> usize {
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
pub(super) fn damage_grew(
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
