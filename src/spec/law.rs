//! The bond law: brittle, or the paper's bilinear quasi-brittle law, and closed cracks' contact.

use super::check::{shown, Checker};
use crate::params::XI_MIN;
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum LawSpec {
    Brittle(BrittleSpec),
    QuasiBrittle(QuasiBrittleSpec),
}

impl Default for LawSpec {
    fn default() -> Self {
        LawSpec::QuasiBrittle(QuasiBrittleSpec::default())
    }
}

/// The original DLSM law: linear until u_n ≥ u', then broken for good.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BrittleSpec {
    /// Ultimate normal deformation u'_n (mm).
    pub u_ultimate_mm: f64,
    /// Ultimate shear deformation u_s* (mm); none by default (only the normal spring fails).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub u_shear_ultimate_mm: Option<f64>,
    /// A damaged or broken bond in compression carries the intact k_n u_n (docs/model.md).
    pub crack_closure: bool,
    /// Friction coefficient μ across a broken bond in compression (with `crack_closure`).
    pub friction: f64,
}

impl Default for BrittleSpec {
    fn default() -> Self {
        BrittleSpec {
            u_ultimate_mm: 6e-4,
            u_shear_ultimate_mm: None,
            crack_closure: true,
            friction: DEFAULT_FRICTION,
        }
    }
}

/// μ of a closed crack's faces: concrete on concrete, rough (0.6 is the usual design value for
/// a cast joint, e.g. Eurocode 2's "rough" interface).
pub const DEFAULT_FRICTION: f64 = 0.6;

/// The paper's quasi-brittle law with the micro-parameters computed from the material.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct QuasiBrittleSpec {
    /// ϑ: tensile-strength factor.
    pub theta: f64,
    /// ξ: fracture-energy factor (> 0.375).
    pub xi: f64,
    /// γ of Eq. 4.
    pub gamma: f64,
    /// Shear damage with the same function of |u_s| (Eq. 10).
    pub shear_damage: bool,
    /// Rescale the softening so that a straight crack dissipates exactly G_F.
    pub energy_regularised: bool,
    /// A damaged or broken bond in compression carries the intact k_n u_n (docs/model.md).
    pub crack_closure: bool,
    /// Friction coefficient μ across a broken bond in compression (with `crack_closure`).
    pub friction: f64,
}

impl Default for QuasiBrittleSpec {
    fn default() -> Self {
        QuasiBrittleSpec {
            theta: 1.5,
            xi: 0.5,
            gamma: 0.8,
            shear_damage: false,
            energy_regularised: false,
            crack_closure: true,
            friction: DEFAULT_FRICTION,
        }
    }
}

impl LawSpec {
    /// Crack closure and its friction coefficient: `(crack_closure, friction)`.
    pub fn contact(&self) -> (bool, f64) {
        match self {
            LawSpec::Brittle(b) => (b.crack_closure, b.friction),
            LawSpec::QuasiBrittle(q) => (q.crack_closure, q.friction),
        }
    }
}

impl LawSpec {
    pub(super) fn check(&self, c: &mut Checker) {
        match self {
            LawSpec::Brittle(b) => {
                c.range("law.u_ultimate_mm", b.u_ultimate_mm, 0.0, 1e3, false, "mm");
                if let Some(us) = b.u_shear_ultimate_mm {
                    c.range("law.u_shear_ultimate_mm", us, 0.0, 1e3, false, "mm");
                }
            }
            LawSpec::QuasiBrittle(q) => {
                c.range("law.theta", q.theta, 0.0, 100.0, false, "");
                if !(q.xi.is_finite() && q.xi > XI_MIN && q.xi <= 100.0) {
                    c.err(
                    "law.xi",
                    format!(
                        "must be in ({XI_MIN}, 100]: the bilinear law needs u_f > (1 − β) u_1, i.e. ξ > 0.375; got {}",
                        shown(q.xi)
                    ),
                );
                }
                c.range("law.gamma", q.gamma, 0.0, 100.0, false, "");
            }
        }
        c.range(
            "law.friction",
            self.contact().1,
            0.0,
            2.0,
            true,
            "(friction coefficient μ of a closed crack)",
        );
    }
}
