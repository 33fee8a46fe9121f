//! The infinite elastic rock beyond the lining in rock's modelled annulus (`boundary:
//! "exterior"`): its far-field stress and its stiffness, as forces on the annulus's outermost
//! particles, so that the lattice need hold only the lining and a few lining thicknesses of rock.
//!
//! Outside a circle of radius R the rock's field is the homogeneous far field (stress σ∞,
//! displacement u∞ = ε∞·x) plus a perturbation u′ that dies away. Across the circle the rock
//! outside pulls on the particles inside with the traction
//!
//!   t = σ∞·e_r − K u′,
//!
//! where K, the rock's exterior (Dirichlet-to-Neumann) stiffness, is diagonal in the Fourier
//! modes of u′ on the circle. With u′_r = U cos nθ, u′_θ = V sin nθ (and the same for the sine
//! family, u′_r = U sin nθ, u′_θ = −V cos nθ), the decaying Navier solutions r^(−n−1), r^(−n+1)
//! give, for shear modulus μ and Kolosov's κ (derived with sympy from the polar Navier equations;
//! the n = 1 case is Barber's, *Elasticity* §13):
//!
//!   K_n = μ / (R κ) · [ κ(n+1) + (n−1)   κ(n+1) − (n−1) ]
//!                     [ κ(n+1) − (n−1)   κ(n+1) + (n−1) ]       n ≥ 1,
//!
//! and 2μ/R for both the radial and the torsional mode n = 0. K_n is symmetric and positive
//! semi-definite; its null vector at n = 1, (U, V) = (1, −1), is the rigid translation, which the
//! exterior does not resist (in 2-D a net force would move the far field by a logarithm: the
//! lattice inside is in equilibrium, so there is none). The zero modes' K vanishes for no other n.
//!
//! On the lattice the circle is its outermost ring of particles i at angles θ_i with arc-length
//! shares w_i. The Fourier coefficients are quadratures over them, U_n = (1/πR) Σ w_i u′_r,i
//! cos nθ_i (½ of that for n = 0), and particle i receives thickness · w_i · t(θ_i): a force that
//! is a symmetric, positive semi-definite matrix times the displacements (an elastic spring bed,
//! energy-conserving in the explicit step) plus the far field's load. Modes above
//! [`ExteriorRock::MODES_PER_PARTICLE`] of the ring's particle count are left out: their K grows
//! with n, and above a wavelength of a few particles the continuum's stiffness is not the
//! lattice's; what they miss is local to the ring of particles and dies out within a wavelength.

use crate::closed_form::{Airy, PlaneElastic};
use crate::model::{BcRule, Dof};

/// The exterior rock as the run applies it between steps.
#[derive(Clone, Debug, PartialEq)]
pub struct ExteriorRock {
    /// The ring's particles (lattice sites), in the order of their boundary rules `0..n`.
    pub sites: Vec<u32>,
    /// cos θ_i, sin θ_i of each particle's angle around the opening's centre.
    cos_t: Vec<f64>,
    sin_t: Vec<f64>,
    /// Arc-length share w_i (m) times the specimen's thickness (m).
    area_m2: Vec<f64>,
    /// cos nθ_i and sin nθ_i, mode-major: `[n * len + i]`, n = 0..=modes.
    cos_nt: Vec<f64>,
    sin_nt: Vec<f64>,
    /// The same, particle-major: `[i * (modes + 1) + n]`. The modes' quadratures take the
    /// particles in order, every mode at once: each sum is the same chain of adds as one mode's
    /// loop over the particles, and the modes fill the vector lanes.
    cos_in: Vec<f64>,
    sin_in: Vec<f64>,
    /// Σ area_m2 / (2π R), the specimen's thickness as the weights carry it.
    thickness_m: f64,
    /// Per mode (K11, K12, K22) in Pa/m; mode 0 holds the radial and torsional stiffness.
    k_n: Vec<[f64; 3]>,
    /// Mean radius of the ring of particles (m).
    pub radius_m: f64,
    /// Far-field stress per unit p_v in the lattice's frame, (σ_xx, σ_yy, σ_xy), tension positive.
    sigma_unit: [f64; 3],
    /// The far field's displacement per unit p_v at each particle (m/Pa), lattice frame.
    u_unit: Vec<[f64; 2]>,
    /// λ = σ_h / σ_v.
    pub lambda: f64,
    /// p_v per second of loading at rate 1 (Pa/s).
    pub pa_per_s: f64,
}

impl ExteriorRock {
    /// The highest mode kept, as a share of the ring's particles (a mode n has 2n wiggles).
    pub const MODES_PER_PARTICLE: f64 = 0.125;

    /// `ring` lists the outermost particles as (site, x, y) with (x, y) their offset (m) from
    /// the opening's centre in the lattice's frame; `phi` turns the specimen's axes (where σ_v
    /// is vertical) against the lattice's.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        ring: &[(u32, f64, f64)],
        rock: PlaneElastic,
        lambda: f64,
        phi: f64,
        thickness_m: f64,
        pa_per_s: f64,
    ) -> ExteriorRock {
        let n = ring.len();
        let theta: Vec<f64> = ring.iter().map(|&(_, x, y)| libm::atan2(y, x)).collect();
        let radius_m = ring.iter().map(|&(_, x, y)| libm::hypot(x, y)).sum::<f64>() / n as f64;
        // Arc shares: half the angular gap to each angular neighbour.
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| theta[a].total_cmp(&theta[b]).then(a.cmp(&b)));
        let tau = std::f64::consts::TAU;
        let mut area_m2 = vec![0.0; n];
        for (k, &i) in order.iter().enumerate() {
            let prev = theta[order[(k + n - 1) % n]];
            let next = theta[order[(k + 1) % n]];
            let gap = (next - prev).rem_euclid(tau);
            let gap = if n == 1 { tau } else { gap };
            area_m2[i] = 0.5 * gap * radius_m * thickness_m;
        }
        let modes = ((n as f64 * Self::MODES_PER_PARTICLE) as usize).max(2);
        let mut cos_nt = vec![0.0; (modes + 1) * n];
        let mut sin_nt = vec![0.0; (modes + 1) * n];
        for m in 0..=modes {
            for i in 0..n {
                let a = m as f64 * theta[i];
                cos_nt[m * n + i] = libm::cos(a);
                sin_nt[m * n + i] = libm::sin(a);
            }
        }
        let per_particle = |t: &[f64]| -> Vec<f64> {
            (0..n)
                .flat_map(|i| (0..=modes).map(move |m| (i, m)))
                .map(|(i, m)| t[m * n + i])
                .collect()
        };
        let (cos_in, sin_in) = (per_particle(&cos_nt), per_particle(&sin_nt));
        let thickness_m = area_m2.iter().sum::<f64>() / (std::f64::consts::TAU * radius_m);
        let (mu, kappa) = (rock.mu, rock.kappa);
        let r = radius_m;
        let k_n = (0..=modes)
            .map(|m| {
                if m == 0 {
                    let k0 = 2.0 * mu / r;
                    [k0, 0.0, k0]
                } else {
                    let nf = m as f64;
                    let c = mu / (r * kappa);
                    let diag = c * (kappa * (nf + 1.0) + (nf - 1.0));
                    let off = c * (kappa * (nf + 1.0) - (nf - 1.0));
                    [diag, off, diag]
                }
            })
            .collect();
        // The far field per unit p_v: the rock's Airy function with only its far-field terms
        // (σ_yy = −1, σ_xx = −λ in the specimen's axes), turned into the lattice's frame.
        let (big_p, big_q) = (0.5 * (1.0 + lambda), 0.5 * (1.0 - lambda));
        let far = Airy {
            c0: -0.5 * big_p,
            a2: -0.5 * big_q,
            ..Airy::default()
        };
        let (c, s) = (libm::cos(phi), libm::sin(phi));
        // A point of the lattice's frame in the specimen's, and a vector back.
        let to_spec = |x: f64, y: f64| (c * x + s * y, c * y - s * x);
        let to_lat = |u: [f64; 2]| [c * u[0] - s * u[1], s * u[0] + c * u[1]];
        let u_unit = ring
            .iter()
            .map(|&(_, x, y)| {
                let (xs, ys) = to_spec(x, y);
                to_lat(far.displacement_xy(&rock, xs, ys))
            })
            .collect();
        // σ in the lattice's frame: R diag(−λ, −1) Rᵀ.
        let sigma_unit = [
            -(lambda * c * c + s * s),
            -(lambda * s * s + c * c),
            -(lambda - 1.0) * c * s,
        ];
        ExteriorRock {
            sites: ring.iter().map(|r| r.0).collect(),
            cos_t: theta.iter().map(|&t| libm::cos(t)).collect(),
            sin_t: theta.iter().map(|&t| libm::sin(t)).collect(),
            area_m2,
            cos_nt,
            sin_nt,
            cos_in,
            sin_in,
            thickness_m,
            k_n,
            radius_m,
            sigma_unit,
            u_unit,
            lambda,
            pa_per_s,
        }
    }

    /// Particles on the ring.
    pub fn len(&self) -> usize {
        self.sites.len()
    }

    pub fn is_empty(&self) -> bool {
        self.sites.is_empty()
    }

    /// Modes kept (n = 0 ..= this).
    pub fn modes(&self) -> usize {
        self.k_n.len() - 1
    }

    /// Boundary rules `0..len()` for the ring's particles: free, no force yet.
    pub fn rules(&self) -> Vec<BcRule> {
        vec![
            BcRule {
                x: Dof::Force(0.0),
                y: Dof::Force(0.0),
            };
            self.len()
        ]
    }

    /// The forces (N, lattice frame) on the ring's particles at far-field stress `p_v_pa`
    /// (compression positive) and displacements `u` (indexed by site), written into `out`.
    pub fn forces(&self, p_v_pa: f64, ux: &[f64], uy: &[f64], out: &mut [[f64; 2]]) {
        let n = self.len();
        // The perturbation u′ = u − u∞ in polar components, weighted for the quadratures.
        let mut wr = vec![0.0; n];
        let mut wt = vec![0.0; n];
        for i in 0..n {
            let s = self.sites[i] as usize;
            let [hx, hy] = self.u_unit[i];
            let (dx, dy) = (ux[s] - p_v_pa * hx, uy[s] - p_v_pa * hy);
            let (c, sn) = (self.cos_t[i], self.sin_t[i]);
            wr[i] = self.area_m2[i] * (c * dx + sn * dy);
            wt[i] = self.area_m2[i] * (-sn * dx + c * dy);
        }
        // Thickness cancels: the weights carry it, the quadrature's normaliser divides it out.
        let norm = 1.0 / (std::f64::consts::PI * self.radius_m * self.thickness_m);
        // Per mode, the cosine family (u_r cos, u_θ sin) and the sine family (u_r sin, u_θ −cos):
        // each a sum over the particles in their order.
        let modes = self.k_n.len();
        let (mut uc, mut vc) = (vec![0.0; modes], vec![0.0; modes]);
        let (mut us, mut vs) = (vec![0.0; modes], vec![0.0; modes]);
        let simd = crate::simd::Simd::best();
        crate::kernel::exterior_mode_sums(
            simd,
            [&wr, &wt],
            [&self.cos_in, &self.sin_in],
            [&mut uc, &mut vc, &mut us, &mut vs],
        );
        let mut tr = vec![0.0; n];
        let mut tt = vec![0.0; n];
        for (m, k) in self.k_n.iter().enumerate() {
            let (cs, sn) = (
                &self.cos_nt[m * n..(m + 1) * n],
                &self.sin_nt[m * n..(m + 1) * n],
            );
            let scale = if m == 0 { 0.5 * norm } else { norm };
            let (uc, vc, us, vs) = (uc[m] * scale, vc[m] * scale, us[m] * scale, vs[m] * scale);
            let (rc, qc) = (k[0] * uc + k[1] * vc, k[1] * uc + k[2] * vc);
            let (rs, qs) = (k[0] * us + k[1] * vs, k[1] * us + k[2] * vs);
            crate::kernel::exterior_mode_tractions(
                simd,
                [rc, rs, qc, qs],
                [cs, sn],
                [&mut tr, &mut tt],
            );
        }
        let [sxx, syy, sxy] = self.sigma_unit.map(|v| v * p_v_pa);
        for i in 0..n {
            let (c, sn) = (self.cos_t[i], self.sin_t[i]);
            let a = self.area_m2[i];
            let far = [sxx * c + sxy * sn, sxy * c + syy * sn];
            out[i] = [
                a * (far[0] + tr[i] * c - tt[i] * sn),
                a * (far[1] + tr[i] * sn + tt[i] * c),
            ];
        }
    }

    /// Writes the forces of [`ExteriorRock::forces`] into the ring's boundary rules.
    pub fn apply(&self, p_v_pa: f64, ux: &[f64], uy: &[f64], rules: &mut [BcRule]) {
        let mut f = vec![[0.0; 2]; self.len()];
        self.forces(p_v_pa, ux, uy, &mut f);
        for (r, f) in rules.iter_mut().zip(f) {
            *r = BcRule {
                x: Dof::Force(f[0]),
                y: Dof::Force(f[1]),
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::Plane;

    fn circle(n: usize, r: f64) -> Vec<(u32, f64, f64)> {
        (0..n)
            .map(|i| {
                let t = std::f64::consts::TAU * i as f64 / n as f64 + 0.1;
                (i as u32, r * libm::cos(t), r * libm::sin(t))
            })
            .collect()
    }

    #[test]
    fn exterior_stiffness_matches_the_decaying_radial_field() {
        // u_r = A/r outside: at r = R, σ_rr = −2μ u_r / R, so a uniform outward push of U
        // meets a traction of −2μU/R.
        let rock = PlaneElastic::new(80e9, 0.2, Plane::Strain);
        let ring = circle(400, 3.0);
        let ext = ExteriorRock::new(&ring, rock, 1.0, 0.0, 1.0, 0.0);
        let u = 1e-4;
        let ux: Vec<f64> = ring
            .iter()
            .map(|&(_, x, y)| u * x / libm::hypot(x, y))
            .collect();
        let uy: Vec<f64> = ring
            .iter()
            .map(|&(_, x, y)| u * y / libm::hypot(x, y))
            .collect();
        let mut f = vec![[0.0; 2]; ring.len()];
        ext.forces(0.0, &ux, &uy, &mut f);
        let expect = -2.0 * rock.mu * u / 3.0 * (std::f64::consts::TAU * 3.0 / 400.0);
        for (i, &(_, x, y)) in ring.iter().enumerate() {
            let fr = (f[i][0] * x + f[i][1] * y) / 3.0;
            assert!((fr / expect - 1.0).abs() < 1e-9, "{fr} vs {expect}");
        }
    }

    #[test]
    fn exterior_translation_costs_nothing_and_the_far_field_balances() {
        let rock = PlaneElastic::new(80e9, 0.2, Plane::Strain);
        let ring = circle(300, 3.0);
        let ext = ExteriorRock::new(&ring, rock, 0.5, 0.0, 1.0, 0.0);
        let mut f = vec![[0.0; 2]; ring.len()];
        ext.forces(0.0, &vec![1e-3; 300], &vec![-2e-3; 300], &mut f);
        let big = f
            .iter()
            .map(|v| v[0].abs().max(v[1].abs()))
            .fold(0.0, f64::max);
        assert!(big < 1e-3, "a rigid translation met a force of {big} N");
        // The far field alone, on the ring of its own displacement: no net force.
        let p = 1e7;
        let (ux, uy): (Vec<f64>, Vec<f64>) =
            ext.u_unit.iter().map(|u| (p * u[0], p * u[1])).unzip();
        ext.forces(p, &ux, &uy, &mut f);
        let net = f.iter().fold([0.0, 0.0], |a, v| [a[0] + v[0], a[1] + v[1]]);
        assert!(
            net[0].abs() < 1e-3 * p && net[1].abs() < 1e-3 * p,
            "{net:?}"
        );
        // and the vertical force through the top half is σ_v times the ring's width.
        let top: f64 = ring
            .iter()
            .zip(&f)
            .filter(|((_, _, y), _)| *y > 0.0)
            .map(|(_, v)| v[1])
            .sum();
        assert!((top / (-p * 6.0) - 1.0).abs() < 1e-3, "{top}");
    }

    /// `n` particles around a 3 m circle, unevenly spaced and off the radius by up to 2 cm, as a
    /// staircase ring has them.
    fn uneven_ring(n: usize) -> Vec<(u32, f64, f64)> {
        (0..n)
            .map(|i| {
                let t = std::f64::consts::TAU * (i as f64 + 0.3 * libm::sin(i as f64)) / n as f64;
                let r = 3.0 + 0.02 * libm::cos(7.0 * i as f64);
                (i as u32, r * libm::cos(t), r * libm::sin(t))
            })
            .collect()
    }

    /// The forces mode by mode, each quadrature a loop over the particles: the modes side by side
    /// in the vector lanes (`kernel::modes::mode_sums`) and the widest build give the same bits.
    #[test]
    fn exterior_forces_match_the_mode_by_mode_sums_bit_for_bit() {
        let rock = PlaneElastic::new(80e9, 0.2, Plane::Strain);
        let ring = uneven_ring(137);
        let ext = ExteriorRock::new(&ring, rock, 0.7, 0.3, 1.0, 0.0);
        let n = ring.len();
        let ux: Vec<f64> = (0..n).map(|i| 1e-4 * libm::sin(0.37 * i as f64)).collect();
        let uy: Vec<f64> = (0..n).map(|i| 1e-4 * libm::cos(0.11 * i as f64)).collect();
        let p = 3e6;
        let mut f = vec![[0.0; 2]; n];
        ext.forces(p, &ux, &uy, &mut f);
        // The quadratures one mode at a time, as a plain loop over the particles.
        let (mut wr, mut wt) = (vec![0.0; n], vec![0.0; n]);
        for i in 0..n {
            let [hx, hy] = ext.u_unit[i];
            let (dx, dy) = (ux[i] - p * hx, uy[i] - p * hy);
            let (c, sn) = (ext.cos_t[i], ext.sin_t[i]);
            wr[i] = ext.area_m2[i] * (c * dx + sn * dy);
            wt[i] = ext.area_m2[i] * (-sn * dx + c * dy);
        }
        let thickness = ext.area_m2.iter().sum::<f64>() / (std::f64::consts::TAU * ext.radius_m);
        let norm = 1.0 / (std::f64::consts::PI * ext.radius_m * thickness);
        let (mut tr, mut tt) = (vec![0.0; n], vec![0.0; n]);
        for (m, k) in ext.k_n.iter().enumerate() {
            let cs = &ext.cos_nt[m * n..(m + 1) * n];
            let sn = &ext.sin_nt[m * n..(m + 1) * n];
            let (mut uc, mut vc, mut us, mut vs) = (0.0, 0.0, 0.0, 0.0);
            for i in 0..n {
                uc += wr[i] * cs[i];
                vc += wt[i] * sn[i];
                us += wr[i] * sn[i];
                vs -= wt[i] * cs[i];
            }
            let scale = if m == 0 { 0.5 * norm } else { norm };
            let (uc, vc, us, vs) = (uc * scale, vc * scale, us * scale, vs * scale);
            let (rc, qc) = (k[0] * uc + k[1] * vc, k[1] * uc + k[2] * vc);
            let (rs, qs) = (k[0] * us + k[1] * vs, k[1] * us + k[2] * vs);
            for i in 0..n {
                tr[i] -= rc * cs[i] + rs * sn[i];
                tt[i] -= qc * sn[i] - qs * cs[i];
            }
        }
        let [sxx, syy, sxy] = ext.sigma_unit.map(|v| v * p);
        for i in 0..n {
            let (c, sn) = (ext.cos_t[i], ext.sin_t[i]);
            let a = ext.area_m2[i];
            let far = [sxx * c + sxy * sn, sxy * c + syy * sn];
            let want = [
                a * (far[0] + tr[i] * c - tt[i] * sn),
                a * (far[1] + tr[i] * sn + tt[i] * c),
            ];
            assert_eq!(f[i][0].to_bits(), want[0].to_bits(), "fx of particle {i}");
            assert_eq!(f[i][1].to_bits(), want[1].to_bits(), "fy of particle {i}");
        }
    }

    #[test]
    fn exterior_operator_is_symmetric() {
        let rock = PlaneElastic::new(80e9, 0.2, Plane::Strain);
        let ring = uneven_ring(120);
        let ext = ExteriorRock::new(&ring, rock, 1.0, 0.0, 1.0, 0.0);
        let n = ring.len();
        let column = |j: usize, axis: usize| {
            let (mut ux, mut uy) = (vec![0.0; n], vec![0.0; n]);
            if axis == 0 {
                ux[j] = 1.0
            } else {
                uy[j] = 1.0
            };
            let mut f = vec![[0.0; 2]; n];
            ext.forces(0.0, &ux, &uy, &mut f);
            f
        };
        for (a, b) in [(3, 40), (7, 8), (100, 15)] {
            let fa = column(a, 0);
            let fb = column(b, 1);
            let (kba, kab) = (fa[b][1], fb[a][0]);
            assert!(
                (kba - kab).abs() <= 1e-9 * kba.abs().max(kab.abs()),
                "{kba} {kab}"
            );
            assert!(column(a, 0)[a][0] < 0.0, "a push outward is pushed back");
        }
    }
}

#[cfg(test)]
mod closed_form_tests {
    use super::*;
    use crate::closed_form::LinedOpening;
    use crate::material::Plane;

    /// On a ring moved as the lined opening's closed form moves it, the exterior's traction is the
    /// closed form's traction there: the far field and the perturbation's modes 0 and 2 together.
    #[test]
    fn exterior_traction_on_the_closed_form_field_is_its_stress() {
        let rock = PlaneElastic::new(80e9, 0.2, Plane::Strain);
        let sol = LinedOpening {
            inner_radius_m: 2.7,
            outer_radius_m: 3.0,
            lining: PlaneElastic::new(35.7e9, 0.2, Plane::Strain),
            rock,
        };
        for lambda in [0.5, 1.0, 2.0] {
            let un = sol.solve(1.0, lambda);
            let r = 4.0;
            let n = 400;
            let ring: Vec<(u32, f64, f64)> = (0..n)
                .map(|i| {
                    let t = std::f64::consts::TAU * (i as f64 + 0.37) / n as f64;
                    (i as u32, r * libm::cos(t), r * libm::sin(t))
                })
                .collect();
            let ext = ExteriorRock::new(&ring, rock, lambda, 0.0, 1.0, 0.0);
            let p = 1e7;
            let (ux, uy): (Vec<f64>, Vec<f64>) = ring
                .iter()
                .map(|&(_, x, y)| {
                    let u = un.displacement_xy(x, y);
                    (p * u[0], p * u[1])
                })
                .unzip();
            let mut f = vec![[0.0; 2]; n];
            ext.forces(p, &ux, &uy, &mut f);
            let w = std::f64::consts::TAU * r / n as f64;
            let mut worst: f64 = 0.0;
            for (i, &(_, x, y)) in ring.iter().enumerate() {
                let [sxx, syy, sxy] = un.stress_xy(x, y).map(|v| v * p);
                let (c, s) = (x / r, y / r);
                let t = [sxx * c + sxy * s, sxy * c + syy * s];
                let err = ((f[i][0] / w - t[0]).powi(2) + (f[i][1] / w - t[1]).powi(2)).sqrt();
                worst = worst.max(err / p);
            }
            assert!(worst < 1e-6, "λ = {lambda}: traction off by {worst} of p");
        }
    }
}
