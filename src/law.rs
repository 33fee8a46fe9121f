//! Bond laws: brittle (Eqs. 1–2), quasi-brittle damage (Eqs. 8–12, corrected) and elastic.
//!
//! All three are one piecewise-linear force–deformation envelope, so the hot loop has a single,
//! branch-light form: the force per unit stiffness g(u) rises as u up to δ1 u', falls linearly to
//! β δ1 u' at δ2 u' and to zero at u'. Brittle is δ1 = δ2 = 1 (the force drops to zero at u');
//! elastic is u' = ∞. Damage is D(u) = 1 − g(u)/u and never decreases.

use serde::{Deserialize, Serialize};

/// β of the bilinear cohesive law (Wittmann et al. 1988): the force at the turning point is β of the peak.
pub const BETA: f64 = 0.25;

/// The failure envelope of one bond class; the per-bond Weibull factor ζ scales `u_ultimate_m`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Envelope {
    /// u' (m); `f64::INFINITY` for a bond that never fails.
    pub u_ultimate_m: f64,
    pub delta1: f64,
    pub delta2: f64,
}

impl Envelope {
    pub const ELASTIC: Envelope = Envelope {
        u_ultimate_m: f64::INFINITY,
        delta1: 1.0,
        delta2: 1.0,
    };

    pub fn brittle(u_ultimate_m: f64) -> Envelope {
        Envelope {
            u_ultimate_m,
            delta1: 1.0,
            delta2: 1.0,
        }
    }

    pub fn quasi_brittle(u_ultimate_m: f64, delta1: f64, delta2: f64) -> Envelope {
        Envelope {
            u_ultimate_m,
            delta1,
            delta2,
        }
    }

    pub fn is_elastic(&self) -> bool {
        self.u_ultimate_m.is_infinite()
    }

    /// Peak deformation δ1 u'.
    pub fn u_peak(&self) -> f64 {
        self.delta1 * self.u_ultimate_m
    }

    /// Damage at deformation `u` for a bond whose ultimate deformation is `zeta · u'`.
    #[inline(always)]
    pub fn damage(&self, u: f64, zeta: f64) -> f64 {
        damage(u, zeta * self.u_ultimate_m, self.delta1, self.delta2)
    }

    /// Peak force per unit stiffness, for comparing which of two materials is weaker.
    pub fn peak_deformation(&self) -> f64 {
        self.u_peak()
    }
}

/// D(u) of docs/equations.md for an ultimate deformation `uu` (already scaled by ζ).
///
/// Written with comparisons in a fixed order so that every target gives the same bits.
#[inline(always)]
pub fn damage(u: f64, uu: f64, d1: f64, d2: f64) -> f64 {
    let u1 = d1 * uu;
    // `u >= u1` is false for NaN too: NaN input stays undamaged here.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    let below_peak = !(u >= u1);
    if below_peak {
        // Includes compression and the elastic (u' = ∞) case; NaN input stays undamaged here and is
        // caught by the solver's own NaN check.
        return 0.0;
    }
    if u >= uu {
        return 1.0;
    }
    let u2 = d2 * uu;
    let g = if u < u2 {
        // Linear from the peak (u1, u1) to the turning point (u2, β u1).
        u1 - (u - u1) * ((1.0 - BETA) * u1) / (u2 - u1)
    } else {
        // Linear from (u2, β u1) to (u', 0).
        BETA * u1 * (uu - u) / (uu - u2)
    };
    1.0 - g / u
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn force_is_the_bilinear_envelope() {
        let e = Envelope::quasi_brittle(1.0, 0.1, 0.4);
        let f = |u: f64| (1.0 - e.damage(u, 1.0)) * u;
        assert_eq!(e.damage(0.05, 1.0), 0.0);
        assert!((f(0.1) - 0.1).abs() < 1e-15);
        assert!((f(0.4) - 0.025).abs() < 1e-15);
        assert!((f(0.25) - (0.1 + 0.025) / 2.0).abs() < 1e-15);
        assert!((f(0.7) - 0.0125).abs() < 1e-15);
        assert_eq!(e.damage(1.0, 1.0), 1.0);
        assert_eq!(e.damage(-1.0, 1.0), 0.0);
    }

    #[test]
    fn brittle_drops_at_ultimate() {
        let e = Envelope::brittle(2.0);
        assert_eq!(e.damage(1.999, 1.0), 0.0);
        assert_eq!(e.damage(2.0, 1.0), 1.0);
        assert_eq!(e.damage(2.5, 1.5), 0.0);
    }

    #[test]
    fn elastic_never_damages() {
        assert_eq!(Envelope::ELASTIC.damage(1e30, 1.0), 0.0);
    }
}
