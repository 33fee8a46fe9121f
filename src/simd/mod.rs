//! SIMD levels: which builds of the hot code this CPU runs, detected at run time, and the macro
//! that compiles a function twice (as written and for AVX2).
//!
//! Only the lane width changes between builds, never the arithmetic (no FMA), so every build
//! gives the same bits. The explicit step's passes have three builds (`kernel/wide.rs`:
//! portable, AVX2, AVX-512, dispatched by `wide!` on a [`Simd`]); the static solver's profile
//! Cholesky has two ([`two_builds!`], `statics/skyline.rs`). On the WASM build the portable
//! build is simd128 (`.cargo/config.toml`), and there is no run-time choice.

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
            if has_avx2() {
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

/// Whether this CPU has AVX2. Detected once, cached by the standard library.
#[cfg(target_arch = "x86_64")]
#[inline]
pub fn has_avx2() -> bool {
    std::is_x86_feature_detected!("avx2")
}

/// `fn $name(args)` calling `$body(args)`, compiled twice: as written and for AVX2, the second
/// chosen at run time where the CPU has it.
macro_rules! two_builds {
    ($(#[$m:meta])* $vis:vis fn $name:ident($($a:ident: $t:ty),*) $(-> $r:ty)? = $body:ident) => {
        $(#[$m])*
        $vis fn $name($($a: $t),*) $(-> $r)? {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2")]
                unsafe fn avx2($($a: $t),*) $(-> $r)? {
                    $body($($a),*)
                }
                if $crate::simd::has_avx2() {
                    // SAFETY: the CPU has AVX2 (checked just now).
                    return unsafe { avx2($($a),*) };
                }
            }
            $body($($a),*)
        }
    };
}
pub(crate) use two_builds;
