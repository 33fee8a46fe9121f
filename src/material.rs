//! Macroscopic materials: the concrete grades of the paper's Table 1, granite, and custom ones.
//!
//! Everything here is SI (Pa, kg/m³, N/m). The spec layer converts from the user's units.

use serde::{Deserialize, Serialize};

/// A concrete grade of Table 1 (Dong et al. 2016), or the paper's granite.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Hash)]
pub enum Grade {
    C20,
    C40,
    C60,
    C80,
    C100,
    #[serde(rename = "granite")]
    Granite,
}

impl Grade {
    pub const CONCRETES: [Grade; 5] = [Grade::C20, Grade::C40, Grade::C60, Grade::C80, Grade::C100];
    pub const ALL: [Grade; 6] = [
        Grade::C20,
        Grade::C40,
        Grade::C60,
        Grade::C80,
        Grade::C100,
        Grade::Granite,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Grade::C20 => "C20",
            Grade::C40 => "C40",
            Grade::C60 => "C60",
            Grade::C80 => "C80",
            Grade::C100 => "C100",
            Grade::Granite => "granite",
        }
    }

    pub fn parse(s: &str) -> Option<Grade> {
        Grade::ALL
            .into_iter()
            .find(|g| g.name().eq_ignore_ascii_case(s))
    }

    /// Table 1 of the paper (ν and ρ are the paper's "classical values"); granite from Section 4.
    pub fn properties(self) -> MacroMaterial {
        let (e_gpa, sigma_t_mpa, g_f) = match self {
            Grade::C20 => (29.9, 3.05, 127.9),
            Grade::C40 => (32.2, 3.74, 130.6),
            Grade::C60 => (35.7, 4.43, 122.4),
            Grade::C80 => (38.1, 5.01, 141.0),
            Grade::C100 => (41.4, 5.71, 138.0),
            // The paper keeps the rock mass elastic; strength values are typical granite ones,
            // used only if a user makes the rock breakable.
            Grade::Granite => (80.0, 10.0, 150.0),
        };
        MacroMaterial {
            youngs_modulus_pa: e_gpa * 1e9,
            poisson_ratio: 0.2,
            density_kg_m3: 2450.0,
            tensile_strength_pa: sigma_t_mpa * 1e6,
            fracture_energy_n_m: g_f,
            elastic: self == Grade::Granite,
        }
    }
}

/// Macroscopic parameters of one material, SI units.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MacroMaterial {
    pub youngs_modulus_pa: f64,
    pub poisson_ratio: f64,
    pub density_kg_m3: f64,
    pub tensile_strength_pa: f64,
    pub fracture_energy_n_m: f64,
    /// Never fails (the paper's granite around the lining).
    pub elastic: bool,
}

/// Plane stress (thin specimens such as the beam) or plane strain (long structures such as a lining).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Plane {
    #[default]
    Stress,
    Strain,
}

impl Plane {
    /// Largest Poisson's ratio for which the shear spring stiffness stays non-negative.
    pub fn max_poisson_ratio(self) -> f64 {
        match self {
            Plane::Stress => 1.0 / 3.0,
            Plane::Strain => 0.25,
        }
    }
}
