//! The linings (Section 4): what the lining in granite first cracks by, and the lining load test's
//! crack sequence.
mod common;
use serde_json::json;

fn first_crack_mpa(nu: f64) -> f64 {
    let sim = common::run(json!({
        "scenario": {"kind": "lining_in_rock", "lambda": 1.0},
        "material": {"grade": "C60", "nu": nu},
        "particle_size_mm": 100,
        "law": {"kind": "quasi_brittle", "theta": 1.5, "xi": 0.5, "gamma": 0.8}
    }));
    sim.summary()
        .first_crack_stress_MPa
        .expect("the lining cracks before 60 MPa")
}

/// Under equal in-situ stresses the ring is in hoop compression; its inner face is free, so the
/// radius stretches by Poisson's effect (ε_r = −ν σ_θ / E) and the radial bonds there break on
/// that elongation. The first crack's stress therefore goes as 1/ν: measured 25.61 and 12.81 MPa
/// at ν = 0.1 and 0.2 (docs/model.md, "Why the lining in rock cracks so early").
#[test]
fn the_lining_in_rock_first_cracks_by_poisson_extension_at_a_stress_inverse_to_nu() {
    let (low, high) = std::thread::scope(|s| {
        let low = s.spawn(|| first_crack_mpa(0.1));
        let high = first_crack_mpa(0.2);
        (low.join().unwrap(), high)
    });
    let ratio = (0.1 * low) / (0.2 * high);
    assert!(
        (ratio - 1.0).abs() < 0.08,
        "ν × first-crack stress: {:.3} at ν = 0.1, {:.3} at ν = 0.2",
        0.1 * low,
        0.2 * high
    );
}

/// The lining load test's crack sequence does not hang on the pad's exact width: with the pad's
/// (and so the bed's) half-angle at 5.5°, 8° and 10.5° (the width ±5°), the crown and the invert
/// crack first, the springlines after them. Within a pair the order is the lattice's (the two
/// are mirror images): measured at D = 100 mm, static, to a load drop of 0.2: top/bottom at
/// increments 16/16, 17/29, 16/16, left/right at 45–89.
#[test]
fn the_lining_tests_crack_sequence_is_the_same_for_a_pad_five_degrees_wider_or_narrower() {
    let sequence = |pad_half_angle_deg: f64| {
        let sim = common::run(json!({
            "scenario": {"kind": "lining_test", "pad_half_angle_deg": pad_half_angle_deg},
            "material": {"grade": "C60"},
            "particle_size_mm": 100,
            "stop": {"load_drop_fraction": 0.2}
        }));
        let s = sim.summary();
        assert!(s.static_solver.is_some(), "the default control is static");
        s.crack_sequence
            .expect("a lining has a crack sequence")
            .iter()
            .map(|c| (format!("{:?}", c.location).to_lowercase(), c.step))
            .collect::<Vec<_>>()
    };
    for pad in [5.5, 8.0, 10.5] {
        let seq = sequence(pad);
        let names: Vec<&str> = seq.iter().map(|(l, _)| l.as_str()).collect();
        assert_eq!(names.len(), 4, "pad {pad}°: {seq:?}");
        let mut first: Vec<&str> = names[..2].to_vec();
        let mut then: Vec<&str> = names[2..].to_vec();
        first.sort_unstable();
        then.sort_unstable();
        assert_eq!(first, ["bottom", "top"], "pad {pad}°: {seq:?}");
        assert_eq!(then, ["left", "right"], "pad {pad}°: {seq:?}");
        assert!(seq[1].1 < seq[2].1, "pad {pad}°: {seq:?}");
    }
}
