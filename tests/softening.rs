//! Softening to the end (issue 8): the notched beam is driven until its load is below 5% of the peak
//! without blowing up, and the energy balance stays bounded.
mod common;
use dlsm::sim::col;
use serde_json::json;

fn to_the_end(theta: f64, xi: f64, drop: f64) -> dlsm::Simulation {
    common::run(json!({
        "scenario": {"kind": "three_point_bending", "load_velocity_mm_s": 5},
        "particle_size_mm": 10,
        "law": {"kind": "quasi_brittle", "theta": theta, "xi": xi},
        "loading": {"control": "constant"},
        "stop": {"load_drop_fraction": drop, "cmod_mm": 3.0}
    }))
}

fn check(sim: &dlsm::Simulation, drop: f64) {
    let s = sim.summary();
    assert_eq!(
        s.stop_reason,
        format!("load fell below {drop} of its peak"),
        "{s:?}"
    );
    let c = sim.curve();
    for name in [col::LOAD, col::CMOD, col::KINETIC, col::STRAIN_E] {
        assert!(
            c.column(name).unwrap().iter().all(|v| v.is_finite()),
            "{name} has NaN"
        );
    }
    // No particle speed beyond a physical bound: the kinetic energy stays a small part of the work
    // put in (a blow-up makes it exceed the work).
    let ke = c.column(col::KINETIC).unwrap();
    let w = c.column(col::EXT_WORK).unwrap();
    let w_end = *w.last().unwrap();
    for (k, w) in ke.iter().zip(&w) {
        assert!(
            *k <= 0.05 * w + 1e-3 * w_end,
            "kinetic {k} J against work {w} J"
        );
    }
    // The softening curve is continuous: no load jump bigger than a fifth of the peak between points.
    let load = c.column(col::LOAD).unwrap();
    for p in load.windows(2) {
        assert!(
            (p[1] - p[0]).abs() < 0.2 * s.peak_load_kN,
            "load jumps {} -> {}",
            p[0],
            p[1]
        );
    }
    // Cluster exit keeps the books bounded (without it this beam reached an 87% error).
    assert!(
        s.energy_balance_error < 0.25,
        "energy balance error {}",
        s.energy_balance_error
    );
    let g = s.dissipated_energy_per_ligament_area_N_m.unwrap();
    assert!(
        g > 100.0 && g < 300.0,
        "dissipated {g} N/m against G_F = 127.9 N/m"
    );
}

#[test]
fn calibrated_beam_softens_to_five_percent_of_its_peak_without_blowing_up() {
    check(&to_the_end(1.5, 0.5, 0.05), 0.05);
}

/// ϑ = ξ = 1 has the longest tail (u′ ≈ 0.24 mm); by the time its last bonds let go the halves have
/// turned by ~0.02 rad, and the linear bond kinematics of Eq. 13 read a rigid rotation θ as a
/// compression θ²/2 — a spurious force of ~6% of the peak that keeps the load from reaching 5%
/// (docs/model.md). Until the kinematics change, this pins the tail below 10%.
#[test]
fn uncalibrated_beam_softens_below_ten_percent_of_its_peak_without_blowing_up() {
    check(&to_the_end(1.0, 1.0, 0.1), 0.1);
}
