//! Adaptive loading (issues 3 and 8): the peak does not depend on the loading rate, and the applied
//! load stays within 1% of the support reaction.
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
    let fast = beam(1.0, json!({"control": "adaptive"}));
    let slow = beam(0.5, json!({"control": "adaptive"}));
    let change = (slow.peak_load_kN / fast.peak_load_kN - 1.0).abs();
    assert!(
        change < 0.02,
        "peak {} kN at 1 mm/s, {} kN at 0.5 mm/s",
        fast.peak_load_kN,
        slow.peak_load_kN
    );
}

/// With the defaults (fading cluster members, a 0.5% target) the applied load stays within 1% of
/// the support reaction at every curve point past half the peak: D = 10 mm measured 0.8%.
#[test]
fn adaptive_loading_keeps_the_load_gap_under_one_percent_at_every_point() {
    let s = beam(1.0, json!({"control": "adaptive"}));
    assert!(
        s.load_gap_max < 0.01,
        "largest load gap {} (peak {} kN)",
        s.load_gap_max,
        s.peak_load_kN
    );
}

/// The cause of the gap spikes that the loading rate cannot remove: a bond leaving both its ends'
/// clusters at once. Even slowed to a fifth of the speed, the sharp exit spikes the gap (5.6%
/// measured), the fading one does not.
#[test]
fn a_sharp_cluster_exit_spikes_the_load_gap_and_a_fading_one_does_not() {
    let run = |width: f64| {
        common::run(json!({
            "scenario": {"kind": "three_point_bending", "load_velocity_mm_s": 1.0},
            "particle_size_mm": 10,
            "law": {"kind": "quasi_brittle", "theta": 1.5, "xi": 0.5},
            "loading": {"control": "adaptive", "min_speedup": 0.2, "max_dissipation_share": 0.1},
            "solver": {"cluster_fade_width": width},
            "stop": {"cmod_mm": 0.15}
        }))
        .summary()
    };
    let sharp = run(0.0);
    let fading = run(0.3);
    assert!(
        sharp.load_gap_max > 0.02,
        "sharp exit: largest gap {}",
        sharp.load_gap_max
    );
    assert!(
        fading.load_gap_max < 0.01,
        "fading: largest gap {}",
        fading.load_gap_max
    );
    assert!((fading.peak_load_kN / sharp.peak_load_kN - 1.0).abs() < 0.02);
}
