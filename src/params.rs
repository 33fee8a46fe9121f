//! Micro-parameters of the lattice from macroscopic ones: spring stiffness (MODEL.md's corrected
//! Eqs. 27–31) and the quasi-brittle bond law (corrected Eqs. 4–7, 32–35).

use crate::material::{MacroMaterial, Plane};
use serde::{Deserialize, Serialize};

/// β of the bilinear cohesive law (Wittmann et al. 1988): the force at the turning point is β of the peak.
pub const BETA: f64 = 0.25;

/// Geometric coefficient α = Σ l² / (A Δ) of the regular triangular lattice (Eq. 31):
/// per particle 3 bonds of length D over an area (√3/2) D², so α = 2√3 / Δ.
pub fn geometric_coefficient(thickness_m: f64) -> f64 {
    2.0 * 3f64.sqrt() / thickness_m
}

/// Half of a bond's stiffness contributed by one particle's material: the bond between particles of
/// materials i and j has k = half(i) + half(j) (the sum-of-halves form of Eqs. 27–30).
pub fn stiffness_half(e: f64, nu: f64, plane: Plane, thickness_m: f64) -> (f64, f64) {
    let alpha = geometric_coefficient(thickness_m);
    match plane {
        Plane::Stress => (
            e / (alpha * (1.0 - nu)),
            (1.0 - 3.0 * nu) * e / (alpha * (1.0 - nu * nu)),
        ),
        Plane::Strain => {
            let den = alpha * (1.0 + nu) * (1.0 - 2.0 * nu);
            (e / den, (1.0 - 4.0 * nu) * e / den)
        }
    }
}

/// Normal and shear spring stiffness (N/m) of a bond inside one material.
pub fn spring_stiffness(m: &MacroMaterial, plane: Plane, thickness_m: f64) -> (f64, f64) {
    let (kn, ks) = stiffness_half(m.youngs_modulus_pa, m.poisson_ratio, plane, thickness_m);
    (2.0 * kn, 2.0 * ks)
}

/// Inputs of the micro-parameter calculator.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct QuasiBrittleFactors {
    /// γ of Eq. 4 (≈ 0.8 for the non-linear law).
    pub gamma: f64,
    /// ϑ: micro tensile strength = ϑ σ_t.
    pub theta: f64,
    /// ξ: G_F = 2.5 ξ G_f (Eq. 32); must exceed 0.375 for the bilinear law to exist.
    pub xi: f64,
}

impl Default for QuasiBrittleFactors {
    fn default() -> Self {
        QuasiBrittleFactors {
            gamma: 0.8,
            theta: 1.5,
            xi: 0.5,
        }
    }
}

/// The quasi-brittle bond law's micro-parameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MicroParams {
    /// Ultimate deformation u' (m): the force is zero beyond it.
    pub u_ultimate_m: f64,
    /// Peak deformation as a fraction of u'.
    pub delta1: f64,
    /// Turning-point deformation as a fraction of u'.
    pub delta2: f64,
    /// Peak deformation u_n* = δ1 u' (m).
    pub u_peak_m: f64,
    /// CZM final opening u_f (m), independent of the particle size.
    pub u_final_opening_m: f64,
}

/// Smallest ξ for which the bilinear law exists (u_f > (1 − β) u_1).
pub const XI_MIN: f64 = 0.375;

/// Corrected Eqs. 33–35 (MODEL.md): with s = ϑ σ_t,
/// u_n* = γ D s / E, u_f = (8 − 2.4/ξ) G_F / s, u' = u_n* + u_f, δ1 = u_n*/u',
/// δ2 = (u_n* + 0.6 G_F / (ξ s)) / u'.
pub fn micro_params(
    m: &MacroMaterial,
    particle_size_m: f64,
    f: &QuasiBrittleFactors,
) -> MicroParams {
    let s = f.theta * m.tensile_strength_pa;
    let g = m.fracture_energy_n_m;
    let u_peak = f.gamma * particle_size_m * s / m.youngs_modulus_pa;
    let u_f = (8.0 - 2.4 / f.xi) * g / s;
    let u_ult = u_peak + u_f;
    // (1 − β) u_1 with u_1 = 2 G_f / s and G_f = G_F / (2.5 ξ): 0.75 · 2 · G_F / (2.5 ξ s) = 0.6 G_F/(ξ s).
    let turn = u_peak + 0.6 * g / (f.xi * s);
    MicroParams {
        u_ultimate_m: u_ult,
        delta1: u_peak / u_ult,
        delta2: turn / u_ult,
        u_peak_m: u_peak,
        u_final_opening_m: u_f,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::Grade;

    #[test]
    fn stiffness_sum_of_halves_equals_whole() {
        let m = Grade::C20.properties();
        let (kn, ks) = spring_stiffness(&m, Plane::Strain, 0.1);
        let (hn, hs) = stiffness_half(m.youngs_modulus_pa, m.poisson_ratio, Plane::Strain, 0.1);
        assert_eq!(kn, 2.0 * hn);
        assert_eq!(ks, 2.0 * hs);
    }

    #[test]
    fn table4_c60_and_c100() {
        let f = QuasiBrittleFactors {
            gamma: 0.8,
            theta: 1.5,
            xi: 0.5,
        };
        let c60 = micro_params(&Grade::C60.properties(), 0.05, &f);
        assert!((c60.u_ultimate_m * 1e3 - 0.0664).abs() < 1e-4);
        assert!((c60.delta1 - 0.1122).abs() < 1e-4);
        assert!((c60.delta2 - 0.4451).abs() < 1e-4);
        let c100 = micro_params(&Grade::C100.properties(), 0.05, &f);
        assert!((c100.u_ultimate_m * 1e3 - 0.0598).abs() < 1e-4);
        assert!((c100.delta1 - 0.1384).abs() < 1e-4);
        assert!((c100.delta2 - 0.4615).abs() < 1e-4);
    }
}
