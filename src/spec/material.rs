//! The concrete (a grade of Table 1, overridden or custom) and its heterogeneity.

use super::check::Checker;
use crate::material::{Grade, MacroMaterial};
use serde::{Deserialize, Serialize};

/// A grade of Table 1 (default C20), optionally with any property overridden, or a custom material.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(non_snake_case)]
pub struct MaterialSpec {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grade: Option<Grade>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub E_GPa: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nu: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub density_kg_m3: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tensile_strength_MPa: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fracture_energy_N_m: Option<f64>,
    /// Never fails (default: true for granite, false otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub elastic: Option<bool>,
}

impl MaterialSpec {
    pub const fn empty() -> Self {
        MaterialSpec {
            grade: None,
            E_GPa: None,
            nu: None,
            density_kg_m3: None,
            tensile_strength_MPa: None,
            fracture_energy_N_m: None,
            elastic: None,
        }
    }

    /// The SI material: the grade's values (C20 when no grade is named) with overrides applied.
    pub fn resolve(&self) -> MacroMaterial {
        let mut m = self.grade.unwrap_or(Grade::C20).properties();
        if let Some(v) = self.E_GPa {
            m.youngs_modulus_pa = v * 1e9;
        }
        if let Some(v) = self.nu {
            m.poisson_ratio = v;
        }
        if let Some(v) = self.density_kg_m3 {
            m.density_kg_m3 = v;
        }
        if let Some(v) = self.tensile_strength_MPa {
            m.tensile_strength_pa = v * 1e6;
        }
        if let Some(v) = self.fracture_energy_N_m {
            m.fracture_energy_n_m = v;
        }
        if let Some(v) = self.elastic {
            m.elastic = v;
        }
        m
    }

    /// The same material written out in full (what `spec.json` records).
    pub fn filled(&self) -> MaterialSpec {
        let m = self.resolve();
        MaterialSpec {
            grade: self.grade.or(Some(Grade::C20)),
            E_GPa: Some(m.youngs_modulus_pa / 1e9),
            nu: Some(m.poisson_ratio),
            density_kg_m3: Some(m.density_kg_m3),
            tensile_strength_MPa: Some(m.tensile_strength_pa / 1e6),
            fracture_energy_N_m: Some(m.fracture_energy_n_m),
            elastic: Some(m.elastic),
        }
    }
}

impl Default for MaterialSpec {
    fn default() -> Self {
        MaterialSpec {
            grade: Some(Grade::C20),
            ..MaterialSpec::empty()
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct HeterogeneitySpec {
    /// Weibull shape m of the per-bond factor ζ (Eqs. 36–37); none = homogeneous.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub weibull_m: Option<f64>,
    /// Random circular aggregates in mortar (Section 3.2).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub aggregates: Option<AggregateSpec>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AggregateSpec {
    pub diameter_mm: f64,
    /// Fraction of the specimen's area covered by aggregates.
    pub area_fraction: f64,
    /// Aggregate bond strength over mortar bond strength (the paper: u' 10e-4 vs 6e-4 mm).
    pub strength_ratio: f64,
}

impl Default for AggregateSpec {
    fn default() -> Self {
        AggregateSpec {
            diameter_mm: 6.0,
            area_fraction: 0.4,
            strength_ratio: 10.0 / 6.0,
        }
    }
}

impl HeterogeneitySpec {
    /// `d` is the particle size (mm): an aggregate must span particles.
    pub(super) fn check(&self, c: &mut Checker, d: f64) {
        if let Some(m) = self.weibull_m {
            c.range("heterogeneity.weibull_m", m, 0.5, 1000.0, true, "");
        }
        if let Some(a) = &self.aggregates {
            c.range(
                "heterogeneity.aggregates.diameter_mm",
                a.diameter_mm,
                0.0,
                1e5,
                false,
                "mm",
            );
            c.range(
                "heterogeneity.aggregates.area_fraction",
                a.area_fraction,
                0.0,
                0.6,
                true,
                "(random packing cannot exceed 0.6)",
            );
            c.range(
                "heterogeneity.aggregates.strength_ratio",
                a.strength_ratio,
                0.0,
                1e3,
                false,
                "",
            );
            if d.is_finite() && a.diameter_mm.is_finite() && a.diameter_mm < 2.0 * d {
                c.err(
                    "heterogeneity.aggregates.diameter_mm",
                    format!(
                        "an aggregate must span at least 2 particles: diameter_mm ≥ {}",
                        2.0 * d
                    ),
                );
            }
        }
    }
}
