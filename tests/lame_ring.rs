//! Lamé's thick ring: an elastic lattice ring whose outer particle layer is moved radially
//! inward, solved to equilibrium (the static solver), against the closed form for a ring with a
//! free inner face and a prescribed outer displacement (src/closed_form.rs).
mod common;
use dlsm::closed_form::{Airy, PlaneElastic};
use dlsm::material::Plane;
use dlsm::model::{BcRule, Dof, State};
use dlsm::scenario::build;
use dlsm::statics::StaticSolver;
use serde_json::json;

const RI: f64 = 2.7;
const RO: f64 = 3.0;

/// The mode-0 field of a ring (a, b) with σ_rr(a) = 0 and u_r(b) = u (inward negative).
fn ring_with_outer_displacement(m: &PlaneElastic, a: f64, b: f64, u: f64) -> Airy {
    // σ_rr(a) = a0/a² + 2 c0 = 0 → a0 = −2 c0 a²; 2μ u_r(b) = −a0/b + (κ − 1) c0 b.
    let per_c0 = (2.0 * a * a / b + (m.kappa - 1.0) * b) / (2.0 * m.mu);
    let c0 = u / per_c0;
    Airy {
        a0: -2.0 * c0 * a * a,
        c0,
        ..Airy::default()
    }
}

struct Ring {
    /// Radius of every particle and its radial displacement.
    radial: Vec<(f64, f64)>,
    /// The prescribed layer's radii.
    outer: Vec<f64>,
    d: f64,
}

fn pressed_ring(d_mm: f64) -> Ring {
    let spec = common::spec(json!({
        "scenario": {"kind": "lining_test"},
        "material": {"grade": "C60", "elastic": true},
        "particle_size_mm": d_mm,
        "plane": "strain"
    }))
    .filled();
    let mut built = build(&spec).expect("a ring");
    let lat = built.model.lattice.clone();
    let d = lat.d;
    let c = [RO, RO];
    let polar = |s: usize| {
        let p = lat.position(s);
        let (x, y) = (p[0] - c[0], p[1] - c[1]);
        ((x * x + y * y).sqrt(), x, y)
    };
    // The outer layer, each particle moved straight inward at unit speed (its own rule).
    let outer: Vec<usize> = lat.particles().filter(|&s| polar(s).0 > RO - d).collect();
    let rules: Vec<BcRule> = outer
        .iter()
        .map(|&s| {
            let (r, x, y) = polar(s);
            BcRule {
                x: Dof::Velocity(-x / r),
                y: Dof::Velocity(-y / r),
            }
        })
        .collect();
    built.model.set_bcs(rules, |s| {
        outer.iter().position(|&o| o == s).map(|k| k as u16)
    });
    let model = &built.model;
    let mut solver = StaticSolver::new(model, 200_000_000).expect("a profile that fits");
    let mut state = State::new(model);
    let mut bc_force = vec![[0.0; 2]; model.bc_sites.len()];
    let mut events = Vec::new();
    solver
        .increment(&mut state, &mut bc_force, &mut events)
        .expect("an elastic increment");
    let radial = lat
        .particles()
        .map(|s| {
            let (r, x, y) = polar(s);
            (r, (state.ux[s] * x + state.uy[s] * y) / r)
        })
        .collect();
    Ring {
        radial,
        outer: outer.iter().map(|&s| polar(s).0).collect(),
        d,
    }
}

/// Every particle's radial displacement over the prescribed one, against the closed form with
/// the free face at the ring's inner radius and the displacement prescribed at the outer layer's
/// mean radius; and the hoop strain u_r / r of the inner layer (σ_θθ = 8μ ε_θθ / (κ + 1) there).
#[test]
fn a_lattice_ring_pressed_from_outside_has_lames_displacements_and_inner_hoop_strain() {
    let m = PlaneElastic::new(35.7e9, 0.2, Plane::Strain);
    for d_mm in [50.0, 25.0] {
        let ring = pressed_ring(d_mm);
        let b = ring.outer.iter().sum::<f64>() / ring.outer.len() as f64;
        // The prescribed displacement: the same for every outer particle.
        let u_b = ring
            .radial
            .iter()
            .filter(|(r, _)| *r > RO - ring.d)
            .map(|p| p.1)
            .next()
            .unwrap();
        let lame = ring_with_outer_displacement(&m, RI, b, u_b);
        let inner: Vec<(f64, f64)> = ring
            .radial
            .iter()
            .copied()
            .filter(|(r, _)| *r < RI + 0.5 * ring.d)
            .collect();
        assert!(
            inner.len() > 50,
            "an inner layer: {} particles",
            inner.len()
        );
        let mean = |v: &[(f64, f64)], f: &dyn Fn(f64, f64) -> f64| {
            v.iter().map(|&(r, u)| f(r, u)).sum::<f64>() / v.len() as f64
        };
        let lattice_hoop = mean(&inner, &|r, u| u / r);
        let closed_hoop = mean(&inner, &|r, _| lame.displacement(&m, r, 0.0)[0] / r);
        let face = lame.stress(RI, 0.0)[1];
        println!(
            "D = {d_mm} mm: inner-layer hoop strain {lattice_hoop:.4e} against Lamé's {closed_hoop:.4e} (ratio {:.4}); inner-face hoop stress {:.2} MPa per mm of outer displacement",
            lattice_hoop / closed_hoop,
            face / 1e6 / (u_b.abs() * 1e3)
        );
        assert!(
            (lattice_hoop / closed_hoop - 1.0).abs() < 0.03,
            "D = {d_mm} mm: hoop strain {lattice_hoop:.4e} against {closed_hoop:.4e}"
        );
        // Through the thickness: every free particle's radial displacement.
        let worst = ring
            .radial
            .iter()
            .filter(|(r, _)| *r <= RO - ring.d)
            .map(|&(r, u)| (u / lame.displacement(&m, r, 0.0)[0] - 1.0).abs())
            .fold(0.0, f64::max);
        println!("D = {d_mm} mm: largest radial-displacement error {worst:.4}");
        assert!(
            worst < 0.03,
            "D = {d_mm} mm: radial displacement off by {worst:.4}"
        );
    }
}
