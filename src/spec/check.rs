//! The one checker every section of a spec reports to: ranges with units, refused values shown
//! as a person reads them, the material's properties.

pub use crate::error::FieldError;
use crate::material::{MacroMaterial, Plane};

/// Collects field errors while a spec is checked.
pub struct Checker {
    pub errors: Vec<FieldError>,
}

impl Checker {
    pub fn err(&mut self, field: &str, message: String) {
        self.errors.push(FieldError {
            field: field.to_string(),
            message,
        });
    }

    /// `lo < v ≤ hi` (or `lo ≤ v` when `inclusive_lo`), finite.
    pub fn range(&mut self, field: &str, v: f64, lo: f64, hi: f64, inclusive_lo: bool, unit: &str) {
        let ok = v.is_finite() && (if inclusive_lo { v >= lo } else { v > lo }) && v <= hi;
        if !ok {
            let open = if inclusive_lo { "[" } else { "(" };
            self.err(
                field,
                format!(
                    "must be a number in {open}{lo}, {hi}] {unit}; got {}",
                    shown(v)
                )
                .trim_end()
                .to_string(),
            );
        }
    }
}

// The lower bounds are far below any real concrete, rock or mortar (E 1 MPa, ρ 1 kg/m³, σ_t 1 kPa,
// G_F 1e-3 N/m) but keep the derived time step and micro-parameters finite: a value like 1e-320
// would otherwise pass here and fail at run time with a misleading message.
pub fn check_material(c: &mut Checker, prefix: &str, m: &MacroMaterial, plane: Plane) {
    c.range(
        &format!("{prefix}.E_GPa"),
        m.youngs_modulus_pa / 1e9,
        1e-3,
        1e4,
        true,
        "GPa",
    );
    let nu_max = plane.max_poisson_ratio();
    let nu = m.poisson_ratio;
    if !(nu.is_finite() && (0.0..=nu_max).contains(&nu)) {
        c.err(
            &format!("{prefix}.nu"),
            format!(
                "must be in [0, {nu_max:.4}] in plane {}: beyond it the shear spring stiffness k_s is negative; got {}",
                match plane {
                    Plane::Stress => "stress",
                    Plane::Strain => "strain",
                },
                shown(nu)
            ),
        );
    }
    c.range(
        &format!("{prefix}.density_kg_m3"),
        m.density_kg_m3,
        1.0,
        1e5,
        true,
        "kg/m³",
    );
    c.range(
        &format!("{prefix}.tensile_strength_MPa"),
        m.tensile_strength_pa / 1e6,
        1e-3,
        1e4,
        true,
        "MPa",
    );
    c.range(
        &format!("{prefix}.fracture_energy_N_m"),
        m.fracture_energy_n_m,
        1e-3,
        1e6,
        true,
        "N/m",
    );
}

/// A refused number as a person reads it: `1e-320`, not 320 zeros.
pub fn shown(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-4..1e9).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}
