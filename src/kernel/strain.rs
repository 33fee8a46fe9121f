//! The cluster strain: the least-squares strain of each particle's cluster, full clusters by
//! their constant weights (as bit masks over a row window), partial ones by their own.

use super::views::{cut, Disp, Shared};
use super::FULL_CLUSTER;
use crate::lattice::{Lattice, ABSENT};

#[inline(always)]
pub(super) fn cluster_strain(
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
pub(super) fn partial_clusters(mask: &[u8]) -> u64 {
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
pub(super) fn full_cluster_bits(m: &[u8; 64]) -> u64 {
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
pub(super) fn for_bits(mut bits: u64, base: usize, mut f: impl FnMut(usize)) {
    while bits != 0 {
        f(base + bits.trailing_zeros() as usize);
        bits &= bits - 1;
    }
}

/// Cluster strain (εxx, εyy, εxy) of every site of row j into `out` (layout [comp][i]).
#[inline(always)]
pub(super) fn strain_row(sh: &Shared, u: &Disp, j: usize, out: &mut [f64]) {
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
        let nbx_ab: [&[f64]; 6] = cut(nbx, a, b);
        let nby_ab: [&[f64]; 6] = cut(nby, a, b);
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
