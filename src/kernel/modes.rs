//! The exterior rock's Fourier sums (src/exterior.rs) as plain loops, compiled in each SIMD
//! build by `wide` like the step's passes: the kernel owns what its builds compile, so the
//! exterior calls down into it and nothing here knows the exterior.

/// The modes' quadratures over the ring's particles in order (`[wr, wt]`: the weighted
/// perturbation; `[cos, sin]` particle-major, `cos_in`): per mode n, Σ_i wr_i cos nθ_i,
/// Σ wt_i sin nθ_i, Σ wr_i sin nθ_i and −Σ wt_i cos nθ_i into `out`, each a chain of adds in the
/// particles' order, the modes side by side in the vector lanes (the same bits in every build).
#[inline(always)]
pub(crate) fn mode_sums(w: [&[f64]; 2], t: [&[f64]; 2], out: [&mut [f64]; 4]) {
    let [uc, vc, us, vs] = out;
    let modes = uc.len();
    let (vc, us, vs) = (&mut vc[..modes], &mut us[..modes], &mut vs[..modes]);
    let n = w[0].len();
    let (wr, wt) = (&w[0][..n], &w[1][..n]);
    for i in 0..n {
        let (a, b) = (wr[i], wt[i]);
        let cs = &t[0][i * modes..(i + 1) * modes];
        let sn = &t[1][i * modes..(i + 1) * modes];
        for m in 0..modes {
            uc[m] += a * cs[m];
            vc[m] += b * sn[m];
            us[m] += a * sn[m];
            vs[m] -= b * cs[m];
        }
    }
}

/// One mode's tractions added to the particles' (`tr`, `tt`), from its coefficients
/// `[rc, rs, qc, qs]` and its `[cos nθ_i, sin nθ_i]`.
#[inline(always)]
pub(crate) fn mode_tractions(k: [f64; 4], t: [&[f64]; 2], out: [&mut [f64]; 2]) {
    let [tr, tt] = out;
    let n = tr.len();
    let (tt, cs, sn) = (&mut tt[..n], &t[0][..n], &t[1][..n]);
    let [rc, rs, qc, qs] = k;
    for i in 0..n {
        tr[i] -= rc * cs[i] + rs * sn[i];
        tt[i] -= qc * sn[i] - qs * cs[i];
    }
}
