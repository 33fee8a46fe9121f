//! Adaptive loading (issues 3 and 8): the peak does not depend on the loading rate, and braking on
//! the damage dissipation keeps the applied load closer to the support reaction.
mod common;
use serde_json::json;

fn beam(velocity_mm_s: f64, loading: serde_json::Value) -> dlsm::Summary {
    common::run(json!({
        "scenario": {"kind": "three_point_bending", "load_velocity_mm_s": velocity_mm_s},
        "particle_size_mm": 10,
        "law": {"kind": "quasi_brittle", "theta": 1.5, "xi": 0.5},
        "loading": loading,
        "stop": {"cmod_mm": 0.3}
    }))
    .summary()
}

#[test]
fn halving_the_loading_rate_changes_the_adaptive_peak_by_less_than_two_percent() {
    let fast = beam(1.0, json!({}));
    let slow = beam(0.5, json!({}));
    let change = (slow.peak_load_kN / fast.peak_load_kN - 1.0).abs();
    assert!(
        change < 0.02,
        "peak {} kN at 1 mm/s, {} kN at 0.5 mm/s",
        fast.peak_load_kN,
        slow.peak_load_kN
    );
}

/// Without it the controller brakes only once the gap shows the crack, and that hard braking is
/// an inertial load of its own (12.5% gap at D = 10 mm against 4.6% with it).
#[test]
fn braking_on_dissipation_lowers_the_largest_load_gap() {
    let plain = beam(1.0, json!({}));
    let braking = beam(1.0, json!({"max_dissipation_share": 0.1}));
    assert!(
        braking.load_gap_max < 0.6 * plain.load_gap_max,
        "largest gap {} with braking on dissipation, {} without",
        braking.load_gap_max,
        plain.load_gap_max
    );
    assert!((braking.peak_load_kN / plain.peak_load_kN - 1.0).abs() < 0.02);
}
