//! Micro-parameters of the lattice from macroscopic ones: spring stiffness (docs/equations.md's corrected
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

/// Corrected Eqs. 33–35 (docs/equations.md): with s = ϑ σ_t,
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

/// A request to the micro-parameter calculator, as the command line, the server and the browser
/// ask it: grade by name, user units.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamsQuery<'a> {
    pub grade: &'a str,
    pub particle_size_mm: f64,
    pub theta: f64,
    pub xi: f64,
    pub gamma: f64,
    /// `"stress"` or `"strain"`.
    pub plane: &'a str,
    /// Out-of-plane thickness Δ for k_n, k_s (mm).
    pub thickness_mm: f64,
}

/// The calculator's answer, in user units.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[allow(non_snake_case)]
pub struct ParamsReport {
    pub grade: String,
    pub particle_size_mm: f64,
    pub theta: f64,
    pub xi: f64,
    pub gamma: f64,
    pub u_ultimate_mm: f64,
    pub delta1: f64,
    pub delta2: f64,
    pub u_peak_mm: f64,
    pub u_final_opening_mm: f64,
    pub beta: f64,
    pub k_n_N_m: f64,
    pub k_s_N_m: f64,
    pub E_GPa: f64,
    pub nu: f64,
    pub tensile_strength_MPa: f64,
    pub fracture_energy_N_m: f64,
}

impl ParamsQuery<'_> {
    /// Check every argument (all problems at once, each naming its field), then compute.
    pub fn report(&self) -> Result<ParamsReport, crate::error::SpecError> {
        use crate::error::{FieldError, SpecError};
        use crate::material::Grade;
        let mut errors = Vec::new();
        let mut err = |field: &str, message: String| {
            errors.push(FieldError {
                field: field.into(),
                message,
            })
        };
        let grade = Grade::parse(self.grade);
        if grade.is_none() {
            err(
                "grade",
                format!(
                    "unknown grade {:?}; use one of C20, C40, C60, C80, C100, granite",
                    self.grade
                ),
            );
        }
        for (field, v) in [
            ("particle_size_mm", self.particle_size_mm),
            ("theta", self.theta),
            ("gamma", self.gamma),
            ("thickness_mm", self.thickness_mm),
        ] {
            if !(v.is_finite() && v > 0.0) {
                err(field, format!("must be a positive number; got {v}"));
            }
        }
        if !(self.xi.is_finite() && self.xi > XI_MIN) {
            err(
                "xi",
                format!(
                    "must exceed {XI_MIN} (the bilinear law needs u_f > (1 − β) u_1); got {}",
                    self.xi
                ),
            );
        }
        let plane = match self.plane {
            "stress" => Some(Plane::Stress),
            "strain" => Some(Plane::Strain),
            other => {
                err(
                    "plane",
                    format!("must be \"stress\" or \"strain\"; got {other:?}"),
                );
                None
            }
        };
        let (Some(g), Some(plane), true) = (grade, plane, errors.is_empty()) else {
            return Err(SpecError { errors });
        };
        let m = g.properties();
        let f = QuasiBrittleFactors {
            gamma: self.gamma,
            theta: self.theta,
            xi: self.xi,
        };
        let p = micro_params(&m, self.particle_size_mm * 1e-3, &f);
        let (kn, ks) = spring_stiffness(&m, plane, self.thickness_mm * 1e-3);
        Ok(ParamsReport {
            grade: g.name().into(),
            particle_size_mm: self.particle_size_mm,
            theta: self.theta,
            xi: self.xi,
            gamma: self.gamma,
            u_ultimate_mm: p.u_ultimate_m * 1e3,
            delta1: p.delta1,
            delta2: p.delta2,
            u_peak_mm: p.u_peak_m * 1e3,
            u_final_opening_mm: p.u_final_opening_m * 1e3,
            beta: BETA,
            k_n_N_m: kn,
            k_s_N_m: ks,
            E_GPa: m.youngs_modulus_pa / 1e9,
            nu: m.poisson_ratio,
            tensile_strength_MPa: m.tensile_strength_pa / 1e6,
            fracture_energy_N_m: m.fracture_energy_n_m,
        })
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
    fn the_calculator_names_every_bad_argument_at_once() {
        let q = ParamsQuery {
            grade: "C25",
            particle_size_mm: -1.0,
            theta: 1.5,
            xi: 0.3,
            gamma: 0.8,
            plane: "flat",
            thickness_mm: 100.0,
        };
        let fields: Vec<String> = q
            .report()
            .unwrap_err()
            .errors
            .into_iter()
            .map(|e| e.field)
            .collect();
        assert_eq!(fields, ["grade", "particle_size_mm", "xi", "plane"]);
        let ok = ParamsQuery {
            grade: "c60",
            particle_size_mm: 50.0,
            xi: 0.5,
            plane: "stress",
            ..q
        };
        let r = ok.report().unwrap();
        assert_eq!(r.grade, "C60");
        assert!((r.u_ultimate_mm - 0.0664).abs() < 1e-4);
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
