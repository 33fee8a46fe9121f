//! The lattice reproduces the input elastic constants (docs/equations.md: corrected Eqs. 27–31).
mod common;
use serde_json::json;

fn uniaxial(plane: &str, nu: f64, mode: &str) -> dlsm::Summary {
    common::run(json!({
        "scenario": {"kind": "uniaxial", "width_mm": 100, "height_mm": 200, "mode": mode, "load_velocity_mm_s": 5},
        "material": {"grade": "C20", "elastic": true, "nu": nu},
        "particle_size_mm": 2.5,
        "plane": plane,
        "loading": {"control": "constant"}
    }))
    .summary()
}

fn assert_close(what: &str, got: f64, want: f64, rel: f64) {
    assert!(
        ((got - want) / want).abs() < rel,
        "{what}: got {got}, want {want} within {}%",
        rel * 100.0
    );
}

#[test]
fn uniaxial_tension_recovers_e_and_nu_in_plane_stress() {
    let s = uniaxial("stress", 0.2, "tension");
    assert_close("E", s.E_GPa.unwrap(), 29.9, 0.01);
    assert_close("nu", s.nu.unwrap(), 0.2, 0.01);
}

#[test]
fn uniaxial_tension_recovers_e_and_nu_in_plane_strain() {
    let s = uniaxial("strain", 0.2, "tension");
    assert_close("E", s.E_GPa.unwrap(), 29.9, 0.01);
    assert_close("nu", s.nu.unwrap(), 0.2, 0.01);
}

#[test]
fn uniaxial_compression_recovers_e_and_nu_at_a_low_poisson_ratio() {
    let s = uniaxial("stress", 0.1, "compression");
    assert_close("E", s.E_GPa.unwrap(), 29.9, 0.01);
    assert_close("nu", s.nu.unwrap(), 0.1, 0.01);
}

#[test]
fn without_shear_springs_the_elastic_energy_balance_closes() {
    // ν = 1/3 in plane stress makes k_s = 0: then the lattice is a plain spring network and its
    // energy is exactly conserved by the integrator up to O(dt²).
    let s = uniaxial("stress", 1.0 / 3.0, "tension");
    assert!(s.energy_balance_error < 1e-3, "{}", s.energy_balance_error);
}

/// The summary's E and ν of a block that cracks come from its elastic part, whatever the stop: the
/// default uniaxial test (C20, the quasi-brittle law, run past its peak to the load drop) gives
/// the elastic block's E and ν. A window scaled by the run's largest strain (past the peak) took
/// points of the softening branch: E 1.5 % low.
#[test]
fn a_cracking_block_reports_the_elastic_blocks_e_and_nu() {
    let block = |elastic: bool, stop: serde_json::Value| {
        common::run(json!({
            "scenario": {"kind": "uniaxial"},
            "material": {"grade": "C20", "elastic": elastic},
            "particle_size_mm": 5,
            "stop": stop
        }))
        .summary()
    };
    let cracked = block(false, json!({}));
    let elastic = block(true, json!({"strain": 0.0002}));
    assert!(
        cracked.stop_reason.contains("load fell"),
        "{}",
        cracked.stop_reason
    );
    assert!(cracked.broken_bonds > 0, "the block cracked");
    assert_close("E", cracked.E_GPa.unwrap(), elastic.E_GPa.unwrap(), 0.003);
    assert_close("nu", cracked.nu.unwrap(), elastic.nu.unwrap(), 0.01);
}
