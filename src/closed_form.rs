//! Closed-form elastic answers for the linings: a thick ring (Lamé) and a circular lining
//! bonded in an infinite elastic plane under a biaxial far field.
//!
//! Both are Michell solutions in polar coordinates (r, θ from the x axis): an Airy function
//!
//!   φ = a₀ ln r + c₀ r² + (a₂ r² + b₂ r⁴ + c₂ r⁻² + d₂) cos 2θ
//!
//! per material region, whose stresses and displacements are linear in the six coefficients
//! (J. R. Barber, *Elasticity*, 3rd ed., §8.3 and Table 8.1). A biaxial far field (σ_xx = −p_h,
//! σ_yy = −p_v, compression positive in p) is the axisymmetric mode P = (p_v + p_h)/2 plus the
//! cos 2θ mode Q = (p_v − p_h)/2. The rock (r ≥ b) has its far field in c₀ and a₂ and decaying
//! terms a₀, c₂, d₂; the ring (a ≤ r ≤ b) all six. The inner face is traction-free, and at the
//! interface tractions and displacements are continuous (a bonded, "no-slip" lining loaded
//! together with the rock, as the lattice has it): 3 unknowns for mode 0, 6 for mode 2, each a
//! small linear system (nalgebra). This is the composite-ring problem of Einstein & Schwartz
//! (1979, J. Geotech. Eng. Div. 105(4)) for the no-slip case, loaded from zero.
//!
//! The lining in rock uses the rock's displacement field as its outer boundary's motion
//! (`scenario`, `boundary: "far_field"`): a finite block then answers as the infinite rock
//! would, as long as the lining is elastic.

use crate::material::Plane;
use nalgebra::{DMatrix, DVector};

/// An isotropic elastic material as plane problems use it: shear modulus μ and Kolosov's
/// κ = 3 − 4ν (plane strain) or (3 − ν)/(1 + ν) (plane stress).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlaneElastic {
    pub mu: f64,
    pub kappa: f64,
}

impl PlaneElastic {
    pub fn new(e: f64, nu: f64, plane: Plane) -> PlaneElastic {
        PlaneElastic {
            mu: e / (2.0 * (1.0 + nu)),
            kappa: match plane {
                Plane::Strain => 3.0 - 4.0 * nu,
                Plane::Stress => (3.0 - nu) / (1.0 + nu),
            },
        }
    }

    /// ε_θθ at a traction-free face from σ_θθ: [(κ + 1) σ_θθ + (κ − 3) σ_rr] / 8μ with σ_rr = 0.
    pub fn face_hoop_strain(&self, sigma_tt: f64) -> f64 {
        (self.kappa + 1.0) * sigma_tt / (8.0 * self.mu)
    }
}

/// The six coefficients of a region's Airy function (see the module's doc).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Airy {
    pub a0: f64,
    pub c0: f64,
    pub a2: f64,
    pub b2: f64,
    pub c2: f64,
    pub d2: f64,
}

impl Airy {
    fn from_array(v: [f64; 6]) -> Airy {
        Airy {
            a0: v[0],
            c0: v[1],
            a2: v[2],
            b2: v[3],
            c2: v[4],
            d2: v[5],
        }
    }

    /// (σ_rr, σ_θθ, σ_rθ) at (r, θ), tension positive.
    pub fn stress(&self, r: f64, th: f64) -> [f64; 3] {
        let (c, s) = (libm::cos(2.0 * th), libm::sin(2.0 * th));
        let (r2, rm2, rm4) = (r * r, 1.0 / (r * r), 1.0 / (r * r * r * r));
        [
            self.a0 * rm2 + 2.0 * self.c0
                - (2.0 * self.a2 + 6.0 * self.c2 * rm4 + 4.0 * self.d2 * rm2) * c,
            -self.a0 * rm2
                + 2.0 * self.c0
                + (2.0 * self.a2 + 12.0 * self.b2 * r2 + 6.0 * self.c2 * rm4) * c,
            (2.0 * self.a2 + 6.0 * self.b2 * r2 - 6.0 * self.c2 * rm4 - 2.0 * self.d2 * rm2) * s,
        ]
    }

    /// (u_r, u_θ) at (r, θ) in material `m`.
    pub fn displacement(&self, m: &PlaneElastic, r: f64, th: f64) -> [f64; 2] {
        let (c, s) = (libm::cos(2.0 * th), libm::sin(2.0 * th));
        let k = m.kappa;
        let (r3, rm1, rm3) = (r * r * r, 1.0 / r, 1.0 / (r * r * r));
        let ur = -self.a0 * rm1
            + (k - 1.0) * self.c0 * r
            + (-2.0 * self.a2 * r
                + (k - 3.0) * self.b2 * r3
                + 2.0 * self.c2 * rm3
                + (k + 1.0) * self.d2 * rm1)
                * c;
        let ut = (2.0 * self.a2 * r + (k + 3.0) * self.b2 * r3 + 2.0 * self.c2 * rm3
            - (k - 1.0) * self.d2 * rm1)
            * s;
        [ur / (2.0 * m.mu), ut / (2.0 * m.mu)]
    }

    /// (u_x, u_y) at the Cartesian offset (x, y) from the centre.
    pub fn displacement_xy(&self, m: &PlaneElastic, x: f64, y: f64) -> [f64; 2] {
        let (r, th) = ((x * x + y * y).sqrt(), libm::atan2(y, x));
        let [ur, ut] = self.displacement(m, r, th);
        let (c, s) = (libm::cos(th), libm::sin(th));
        [ur * c - ut * s, ur * s + ut * c]
    }
}

/// A circular lining (inner radius a, outer b) bonded in an infinite elastic plane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinedOpening {
    pub inner_radius_m: f64,
    pub outer_radius_m: f64,
    pub lining: PlaneElastic,
    pub rock: PlaneElastic,
}

/// The solved fields: each region's Airy coefficients.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinedSolution {
    pub lining: Airy,
    pub rock: Airy,
    pub opening: LinedOpening,
}

impl LinedOpening {
    /// The fields under far-field stresses p_v (vertical) and p_h (horizontal), Pa,
    /// compression positive.
    pub fn solve(&self, p_v: f64, p_h: f64) -> LinedSolution {
        let (a, b) = (self.inner_radius_m, self.outer_radius_m);
        let (lin, rock) = (self.lining, self.rock);
        let big_p = 0.5 * (p_v + p_h);
        let big_q = 0.5 * (p_v - p_h);
        // The residuals of the boundary and interface conditions for unknowns x (mode 0: ring
        // a0, c0, rock a0; mode 2: ring a2, b2, c2, d2, rock c2, d2), evaluated where each
        // mode's cos 2θ (normal terms) or sin 2θ (shear terms) is 1.
        let (t_c, t_s) = (0.0, std::f64::consts::FRAC_PI_4);
        let mode0 = |x: &[f64; 3]| -> [f64; 3] {
            let ring = Airy {
                a0: x[0],
                c0: x[1],
                ..Airy::default()
            };
            let outer = Airy {
                a0: x[2],
                c0: -0.5 * big_p,
                ..Airy::default()
            };
            [
                ring.stress(a, t_c)[0],
                ring.stress(b, t_c)[0] - outer.stress(b, t_c)[0],
                ring.displacement(&lin, b, t_c)[0] - outer.displacement(&rock, b, t_c)[0],
            ]
        };
        let mode2 = |x: &[f64; 6]| -> [f64; 6] {
            let ring = Airy {
                a2: x[0],
                b2: x[1],
                c2: x[2],
                d2: x[3],
                ..Airy::default()
            };
            let outer = Airy {
                a2: -0.5 * big_q,
                c2: x[4],
                d2: x[5],
                ..Airy::default()
            };
            [
                ring.stress(a, t_c)[0],
                ring.stress(a, t_s)[2],
                ring.stress(b, t_c)[0] - outer.stress(b, t_c)[0],
                ring.stress(b, t_s)[2] - outer.stress(b, t_s)[2],
                ring.displacement(&lin, b, t_c)[0] - outer.displacement(&rock, b, t_c)[0],
                ring.displacement(&lin, b, t_s)[1] - outer.displacement(&rock, b, t_s)[1],
            ]
        };
        let x0 = solve_linear::<3>(mode0);
        let x2 = solve_linear::<6>(mode2);
        LinedSolution {
            lining: Airy::from_array([x0[0], x0[1], x2[0], x2[1], x2[2], x2[3]]),
            rock: Airy::from_array([x0[2], -0.5 * big_p, -0.5 * big_q, 0.0, x2[4], x2[5]]),
            opening: *self,
        }
    }
}

impl LinedSolution {
    /// Cartesian stress (σ_xx, σ_yy, σ_xy) at the offset (x, y) from the centre, tension positive.
    pub fn stress_xy(&self, x: f64, y: f64) -> [f64; 3] {
        let (r, th) = ((x * x + y * y).sqrt(), libm::atan2(y, x));
        let f = if r <= self.opening.outer_radius_m {
            &self.lining
        } else {
            &self.rock
        };
        let [srr, stt, srt] = f.stress(r, th);
        let (c, s) = (libm::cos(th), libm::sin(th));
        [
            srr * c * c + stt * s * s - 2.0 * srt * s * c,
            srr * s * s + stt * c * c + 2.0 * srt * s * c,
            (srr - stt) * s * c + srt * (c * c - s * s),
        ]
    }

    /// The Cartesian stress at (x, y) of a frame turned by `phi` against this solution's (the
    /// lattice's frame, when the specimen's axes are turned by φ against the lattice's rows).
    pub fn stress_turned(&self, x: f64, y: f64, phi: f64) -> [f64; 3] {
        let (c, s) = (libm::cos(phi), libm::sin(phi));
        let [sxx, syy, sxy] = self.stress_xy(c * x + s * y, c * y - s * x);
        // R σ Rᵀ with R the turn by φ.
        [
            c * c * sxx + s * s * syy - 2.0 * c * s * sxy,
            s * s * sxx + c * c * syy + 2.0 * c * s * sxy,
            c * s * (sxx - syy) + (c * c - s * s) * sxy,
        ]
    }

    /// The displacement at (x, y) of a frame turned by `phi` against this solution's, in that
    /// frame's axes.
    pub fn displacement_turned(&self, x: f64, y: f64, phi: f64) -> [f64; 2] {
        let (c, s) = (libm::cos(phi), libm::sin(phi));
        let u = self.displacement_xy(c * x + s * y, c * y - s * x);
        [c * u[0] - s * u[1], s * u[0] + c * u[1]]
    }

    /// The mean compressive stress on the top face (σ_yy along y = `top_m`, |x| ≤ `half_m`),
    /// on the right face (σ_xx along x = `right_m`, |y| ≤ `half_m`) and the top face's mean
    /// shear (−σ_xy) of a block around the opening whose axes are turned by `phi` against the
    /// solution's: below the far field, by what the opening's perturbation puts beyond the faces.
    pub fn face_means(&self, half_m: f64, top_m: f64, right_m: f64, phi: f64) -> [f64; 3] {
        // Simpson's rule on a fine grid: the integrands are smooth there.
        let n = 400;
        let h = 2.0 * half_m / n as f64;
        let mut sums = [0.0; 3];
        for i in 0..=n {
            let t = -half_m + i as f64 * h;
            let w = if i == 0 || i == n {
                1.0
            } else if i % 2 == 1 {
                4.0
            } else {
                2.0
            };
            let top = self.stress_turned(t, top_m, phi);
            sums[0] -= w * top[1];
            sums[1] -= w * self.stress_turned(right_m, t, phi)[0];
            sums[2] -= w * top[2];
        }
        sums.map(|s| s * h / 3.0 / (2.0 * half_m))
    }

    /// Hoop stress of the lining's inner face at θ (Pa, tension positive).
    pub fn inner_hoop_stress(&self, th: f64) -> f64 {
        self.lining.stress(self.opening.inner_radius_m, th)[1]
    }

    /// Displacement (u_x, u_y) at the offset (x, y) from the opening's centre: the lining's
    /// field inside its outer radius, the rock's outside.
    pub fn displacement_xy(&self, x: f64, y: f64) -> [f64; 2] {
        if (x * x + y * y).sqrt() <= self.opening.outer_radius_m {
            self.lining.displacement_xy(&self.opening.lining, x, y)
        } else {
            self.rock.displacement_xy(&self.opening.rock, x, y)
        }
    }
}

/// Lamé's thick ring (inner radius a, outer b) under external pressure p (compression
/// positive), free inside: σ_θθ(r) = −p b² (1 + a²/r²) / (b² − a²).
pub fn lame_ring(a: f64, b: f64, p: f64) -> Airy {
    let k = p * b * b / (b * b - a * a);
    // σ_rr = a0/r² + 2 c0 = −k (1 − a²/r²)
    Airy {
        a0: k * a * a,
        c0: -0.5 * k,
        ..Airy::default()
    }
}

/// x solving the N conditions `f(x) = 0` that are linear in x.
fn solve_linear<const N: usize>(f: impl Fn(&[f64; N]) -> [f64; N]) -> [f64; N] {
    let zero = [0.0; N];
    let r0 = f(&zero);
    let mut m = DMatrix::<f64>::zeros(N, N);
    for j in 0..N {
        let mut e = zero;
        e[j] = 1.0;
        let rj = f(&e);
        for i in 0..N {
            m[(i, j)] = rj[i] - r0[i];
        }
    }
    // The conditions mix stresses (~p) and displacements (~p r/μ), the coefficients r⁴ and
    // r⁻⁴ terms: rows and columns scaled to unit size before the (fully pivoted) LU.
    let rows: Vec<f64> = (0..N).map(|i| m.row(i).amax().max(1e-300)).collect();
    for (i, r) in rows.iter().enumerate() {
        m.row_mut(i).scale_mut(1.0 / r);
    }
    let cols: Vec<f64> = (0..N).map(|j| m.column(j).amax().max(1e-300)).collect();
    for (j, c) in cols.iter().enumerate() {
        m.column_mut(j).scale_mut(1.0 / c);
    }
    let rhs = DVector::from_fn(N, |i, _| -r0[i] / rows[i]);
    let x = m
        .full_piv_lu()
        .solve(&rhs)
        .unwrap_or_else(|| DVector::zeros(N));
    std::array::from_fn(|i| x[i] / cols[i])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn granite() -> PlaneElastic {
        PlaneElastic::new(80e9, 0.2, Plane::Strain)
    }
    fn c60() -> PlaneElastic {
        PlaneElastic::new(35.7e9, 0.2, Plane::Strain)
    }

    /// Strains from the displacement formulas (central differences) against Hooke's law on the
    /// stress formulas, for every term: the two tables agree.
    #[test]
    fn displacements_and_stresses_of_every_term_satisfy_hookes_law() {
        let m = c60();
        for k in 0..6 {
            let mut v = [0.0; 6];
            v[k] = 1.0;
            let f = Airy::from_array(v);
            for &(r, th) in &[(1.3, 0.3), (2.0, 1.1), (0.7, -2.0)] {
                let h = 1e-5;
                let u = |r: f64, t: f64| f.displacement(&m, r, t);
                let err = (u(r + h, th)[0] - u(r - h, th)[0]) / (2.0 * h);
                let u_t = (u(r, th + h)[1] - u(r, th - h)[1]) / (2.0 * h);
                let ett = (u(r, th)[0] + u_t) / r;
                let ur_t = (u(r, th + h)[0] - u(r, th - h)[0]) / (2.0 * h);
                let ut_r = (u(r + h, th)[1] - u(r - h, th)[1]) / (2.0 * h);
                let grt = ut_r - u(r, th)[1] / r + ur_t / r;
                let [srr, stt, srt] = f.stress(r, th);
                let k1 = m.kappa + 1.0;
                let k3 = m.kappa - 3.0;
                let want = [
                    (k1 * srr + k3 * stt) / (8.0 * m.mu),
                    (k1 * stt + k3 * srr) / (8.0 * m.mu),
                    srt / m.mu,
                ];
                let scale = want.iter().fold(1e-30f64, |a, w| a.max(w.abs()));
                for (got, want) in [err, ett, grt].iter().zip(want) {
                    assert!(
                        (got - want).abs() < 1e-5 * scale,
                        "term {k} at r = {r}, θ = {th}: {got} against {want}"
                    );
                }
            }
        }
    }

    #[test]
    fn lame_ring_has_free_inner_face_and_the_pressure_outside() {
        let f = lame_ring(2.7, 3.0, 1e6);
        assert!(f.stress(2.7, 0.4)[0].abs() < 1e-6);
        assert!((f.stress(3.0, 0.4)[0] + 1e6).abs() < 1e-6);
        // σ_θθ(a) = −2 p b² / (b² − a²)
        let want = -2.0 * 9.0 / (9.0 - 2.7 * 2.7) * 1e6;
        assert!((f.stress(2.7, 0.0)[1] - want).abs() < 1e-6 * want.abs());
    }

    /// Rock and lining of one material: Kirsch's hole (the lining's inner face is the hole):
    /// σ_θθ = −(p_v + p_h) + 2 (p_v − p_h) cos 2θ at its face... in compression positive p:
    /// at the springline (θ = 0) −(3 p_v − p_h), at the crown −(3 p_h − p_v).
    #[test]
    fn one_material_gives_kirschs_hole() {
        let m = c60();
        let op = LinedOpening {
            inner_radius_m: 2.7,
            outer_radius_m: 3.0,
            lining: m,
            rock: m,
        };
        let (pv, ph) = (10e6, 4e6);
        let s = op.solve(pv, ph);
        let spring = s.inner_hoop_stress(0.0);
        let crown = s.inner_hoop_stress(std::f64::consts::FRAC_PI_2);
        assert!((spring + (3.0 * pv - ph)).abs() < 1e-6 * pv, "{spring}");
        assert!((crown + (3.0 * ph - pv)).abs() < 1e-6 * pv, "{crown}");
        // Far away, the far field.
        let far = s.rock.stress(300.0, 0.0);
        assert!((far[0] + ph).abs() < 1e-3 * pv && (far[1] + pv).abs() < 1e-3 * pv);
    }

    /// A stiffer rock takes load off a softer lining: its inner hoop stress under a hydrostatic
    /// far field is below Kirsch's 2p, and the interface is continuous.
    #[test]
    fn a_soft_lining_in_stiff_rock_carries_less_than_the_hole_face_and_is_continuous() {
        let op = LinedOpening {
            inner_radius_m: 2.7,
            outer_radius_m: 3.0,
            lining: c60(),
            rock: granite(),
        };
        let s = op.solve(10e6, 10e6);
        let hoop = s.inner_hoop_stress(0.3);
        assert!(hoop < 0.0 && -hoop < 20e6, "{hoop}");
        for th in [0.0, 0.4, 1.2] {
            let a = s.lining.stress(3.0, th);
            let b = s.rock.stress(3.0, th);
            assert!(
                (a[0] - b[0]).abs() < 1e-8 * 10e6 && (a[2] - b[2]).abs() < 1e-8 * 10e6,
                "tractions {a:?} against {b:?}"
            );
            let ua = s.lining.displacement(&op.lining, 3.0, th);
            let ub = s.rock.displacement(&op.rock, 3.0, th);
            let scale = ua[0].abs().max(ua[1].abs());
            assert!(
                (ua[0] - ub[0]).abs() < 1e-8 * scale && (ua[1] - ub[1]).abs() < 1e-8 * scale,
                "displacements {ua:?} against {ub:?}"
            );
        }
    }
}
