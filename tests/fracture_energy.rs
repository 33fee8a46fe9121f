//! Fracture energy of a straight crack (issue 8): a tension block with two side notches and glued
//! platens cracks along one lattice row between the notch tips; the damage it dissipates per
//! ligament area is the lattice's own prediction, and with `energy_regularised` it is G_F.
mod common;
use dlsm::material::{Grade, Plane};
use dlsm::params::{micro_params, stiffness_half, QuasiBrittleFactors, BETA};
use serde_json::json;

/// Dissipated energy per ligament area (N/m) and broken bonds of the notched C-grade block.
fn straight_crack(grade: &str, d_mm: f64, theta: f64, xi: f64, regularised: bool) -> (f64, usize) {
    // 20 particles wide, notches of 4 particles each side: a 12-particle ligament.
    let w = 20.0 * d_mm;
    let s = common::run(json!({
        "scenario": {"kind": "uniaxial", "width_mm": w, "height_mm": w, "load_velocity_mm_s": 5,
                     "notch_depth_mm": 4.0 * d_mm, "clamped": true},
        "material": {"grade": grade},
        "particle_size_mm": d_mm,
        "law": {"kind": "quasi_brittle", "theta": theta, "xi": xi, "energy_regularised": regularised},
        "loading": {"control": "constant"},
        "stop": {"load_drop_fraction": 0.002, "strain": 0.01}
    }))
    .summary();
    assert!(
        s.energy_balance_error_max < 0.02,
        "energy balance {}",
        s.energy_balance_error_max
    );
    (
        s.dissipated_energy_per_ligament_area_N_m.unwrap(),
        s.broken_bonds,
    )
}

/// 2 bonds per D of crack, each through its whole envelope: 2 k_n A / (D t).
fn lattice_prediction(grade: Grade, d_mm: f64, theta: f64, xi: f64) -> f64 {
    let m = grade.properties();
    let (d, t) = (d_mm * 1e-3, 0.1);
    let p = micro_params(
        &m,
        d,
        &QuasiBrittleFactors {
            gamma: 0.8,
            theta,
            xi,
        },
    );
    let (u1, u2, uu) = (p.u_peak_m, p.delta2 * p.u_ultimate_m, p.u_ultimate_m);
    let area = 0.5 * u1 * u1 + 0.5 * (1.0 + BETA) * u1 * (u2 - u1) + 0.5 * BETA * u1 * (uu - u2);
    let kn = 2.0 * stiffness_half(m.youngs_modulus_pa, m.poisson_ratio, Plane::Stress, t).0;
    2.0 * kn * area / (d * t)
}

#[test]
fn a_straight_crack_breaks_every_ligament_bond_and_dissipates_the_lattice_prediction() {
    let (g, broken) = straight_crack("C20", 5.0, 1.5, 0.5, false);
    assert_eq!(broken, 24, "every NE and NW bond of the ligament row");
    let expected = lattice_prediction(Grade::C20, 5.0, 1.5, 0.5);
    assert!(
        (g / expected - 1.0).abs() < 0.02,
        "dissipated {g} N/m against 2 k_n A/(D t) = {expected} N/m"
    );
    // The published law over-dissipates: 1.17 G_F here (docs/equations.md's estimate says 1.33).
    assert!(g > 1.1 * 127.9, "{g}");
}

#[test]
fn energy_regularised_straight_cracks_dissipate_g_f_within_five_percent() {
    for (grade, g_f, d, theta, xi) in [
        ("C20", 127.9, 5.0, 1.5, 0.5),
        ("C20", 127.9, 10.0, 1.5, 0.5),
        ("C20", 127.9, 5.0, 1.0, 1.0),
        ("C60", 122.4, 5.0, 1.5, 0.5),
    ] {
        let (g, _) = straight_crack(grade, d, theta, xi, true);
        assert!(
            (g / g_f - 1.0).abs() < 0.05,
            "{grade} D = {d} mm ϑ = {theta} ξ = {xi}: {g} N/m against G_F = {g_f}"
        );
    }
}
