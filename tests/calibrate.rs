//! `dlsm::calibrate` recovers known quasi-brittle factors from targets the model itself produced.
use dlsm::calibrate::{calibrate, measure, Options, Targets};
use dlsm::{Limits, Spec};
use serde_json::json;
use std::time::Instant;

/// A coarse C20 beam (D = 10 mm), constant loading at 5 mm/s, stopped just after the peak.
fn coarse_beam() -> Spec {
    serde_json::from_value(json!({
        "scenario": {"kind": "three_point_bending", "load_velocity_mm_s": 5},
        "material": {"grade": "C20"},
        "particle_size_mm": 10,
        "law": {"kind": "quasi_brittle", "theta": 1.5, "xi": 0.5},
        "loading": {"control": "constant"},
        "output": {"curve_every_steps": 20},
        "stop": {"load_drop_fraction": 0.85}
    }))
    .unwrap()
}

#[test]
fn calibration_recovers_theta_1_3_and_xi_0_7_within_3_percent() {
    let spec = coarse_beam();
    let limits = Limits::default();
    let t0 = Instant::now();
    let (p, c) = measure(&spec, &limits, 1.3, 0.7, 1).unwrap();
    eprintln!(
        "target run: peak {p} kN, CMOD at peak {c} mm ({:.1} s)",
        t0.elapsed().as_secs_f64()
    );
    let targets = Targets {
        peak_load_kN: p,
        cmod_at_peak_mm: c,
    };
    let mut trials = 0;
    let cal = calibrate(&spec, &limits, targets, &Options::default(), 1, &mut |t| {
        trials += 1;
        eprintln!(
            "trial {} {}: theta {:.5} xi {:.5} -> peak {:.4} cmod {:.5} error {:.4}",
            t.index, t.purpose, t.theta, t.xi, t.peak_load_kN, t.cmod_at_peak_mm, t.error
        );
    })
    .unwrap();
    eprintln!("{cal:?} in {:.1} s", t0.elapsed().as_secs_f64());
    assert!(cal.converged, "{}", cal.message);
    assert_eq!(trials, cal.trials.len());
    assert!((cal.theta / 1.3 - 1.0).abs() < 0.03, "theta {}", cal.theta);
    assert!((cal.xi / 0.7 - 1.0).abs() < 0.03, "xi {}", cal.xi);
}

#[test]
fn calibration_refuses_a_brittle_or_non_beam_spec() {
    let mut spec = coarse_beam();
    spec.law = dlsm::spec::LawSpec::Brittle(Default::default());
    let t = Targets {
        peak_load_kN: 1.0,
        cmod_at_peak_mm: 0.05,
    };
    let e = calibrate(
        &spec,
        &Limits::default(),
        t,
        &Options::default(),
        1,
        &mut |_| {},
    )
    .unwrap_err();
    assert!(e.to_string().contains("law"), "{e}");
    let lining: Spec = serde_json::from_value(
        json!({"scenario": {"kind": "lining_test"}, "particle_size_mm": 50}),
    )
    .unwrap();
    let e = calibrate(
        &lining,
        &Limits::default(),
        t,
        &Options::default(),
        1,
        &mut |_| {},
    )
    .unwrap_err();
    assert!(e.to_string().contains("three_point_bending"), "{e}");
}
