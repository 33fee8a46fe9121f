//! The vectorisable passes, compiled twice: for the target's baseline and for AVX2 (4 lanes of
//! f64), chosen at run time so that a binary built for any x86-64 uses the wide one. Only the lane
//! width changes, never the arithmetic (no FMA), so both give the same bits. Outputs are `&mut`
//! arguments of these functions so that the compiler knows they alias nothing and vectorises.

macro_rules! passes {
    ($(#[$attr:meta])*) => {
        use crate::kernel::{views::BondRun, views::Gather, bond::KClass, StepParams, rows::bond_pass, strain::full_cluster_strain, integrate::integrate_free, views::lane_sum};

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
        pub fn shear_pass_wide<C: crate::kernel::bond::ClassAt>(
            shear: bool,
            energies: bool,
            c: C,
            rot: f64,
            r: &BondRun,
            dk: &[f32],
            sxx: &mut [f64],
            syy: &mut [f64],
            sxy: &mut [f64],
            energy: &mut [f64],
            flag: &mut [u64],
        ) -> u64 {
            use super::super::variational::shear_pass;
            // The outputs as arguments of their own, each `&mut` (so `noalias`): inside an array
            // they alias as far as the compiler knows, and the vector loop checked every output
            // against every input at run time on each call.
            let s = [sxx, syy, sxy];
            match (shear, energies) {
                (true, true) => shear_pass::<true, true, C>(c, rot, r, dk, s, energy, flag),
                (true, false) => shear_pass::<true, false, C>(c, rot, r, dk, s, energy, flag),
                (false, true) => shear_pass::<false, true, C>(c, rot, r, dk, s, energy, flag),
                (false, false) => shear_pass::<false, false, C>(c, rot, r, dk, s, energy, flag),
            }
        }

        /// With the full clusters' constant weights or each bond's own (`BondWeights`).
        $(#[$attr])*
        #[allow(clippy::too_many_arguments)]
        pub fn force_pass_wide<W: super::super::variational::BondWeights, C: crate::kernel::bond::ClassAt>(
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
            super::super::variational::force_pass(c, rot, n, wi, wj, us, ut, dk, ti, tj, fx, fy)
        }

        /// `modes::mode_sums` in this build's lanes.
        $(#[$attr])*
        pub fn exterior_mode_sums_wide(w: [&[f64]; 2], t: [&[f64]; 2], uc: &mut [f64], vc: &mut [f64], us: &mut [f64], vs: &mut [f64]) {
            super::super::modes::mode_sums(w, t, [uc, vc, us, vs])
        }

        /// `modes::mode_tractions` in this build's lanes.
        $(#[$attr])*
        pub fn exterior_mode_tractions_wide(k: [f64; 4], t: [&[f64]; 2], tr: &mut [f64], tt: &mut [f64]) {
            super::super::modes::mode_tractions(k, t, [tr, tt])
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
            let nbx: [&[f64]; 6] = crate::kernel::views::cut(*nbx, 0, n);
            let nby: [&[f64]; 6] = crate::kernel::views::cut(*nby, 0, n);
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
            vx: &mut [f64],
            vy: &mut [f64],
            ux: &mut [f64],
            uy: &mut [f64],
            kin: &mut [f64],
            damp: &mut [f64],
        ) {
            let (v, u) = ([vx, vy], [ux, uy]);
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
