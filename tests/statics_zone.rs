//! The static solver's damage zone (src/statics/zone.rs) is an exact elimination of the elastic
//! outside: a run with it follows the same equilibrium path as one that iterates every dof.
//!
//! One test in its own binary: it switches the zone off with `DLSM_STATIC_NO_ZONE`, which is
//! read by every solver of the process.
mod common;
use serde_json::json;

fn run(spec: serde_json::Value) -> (dlsm::Summary, Vec<(f64, f64)>) {
    let sim = common::run(spec);
    (sim.summary(), common::cmod_load(&sim))
}

fn beam(weibull_m: Option<f64>) -> serde_json::Value {
    let mut spec = json!({
        "scenario": {"kind": "three_point_bending", "load_velocity_mm_s": 1.0},
        "material": {"grade": "C20"},
        "particle_size_mm": 10,
        "law": {"kind": "quasi_brittle", "theta": 1.5, "xi": 0.5},
        "loading": {"control": "static"},
        "stop": {"cmod_mm": 0.3},
        "seed": 5
    });
    if let Some(m) = weibull_m {
        spec["heterogeneity"] = json!({"weibull_m": m});
    }
    spec
}

/// Same peak, and the same load–CMOD curve from CMOD 0.02 mm to `cmod_max`.
fn assert_same_path(
    name: &str,
    zone: &(dlsm::Summary, Vec<(f64, f64)>),
    all: &(dlsm::Summary, Vec<(f64, f64)>),
    cmod_max: f64,
) {
    let (sz, cz) = zone;
    let (sa, ca) = all;
    let peak = sz.peak_load_kN / sa.peak_load_kN - 1.0;
    assert!(
        peak.abs() < 0.005,
        "{name}: peak {} kN with the zone, {} kN without",
        sz.peak_load_kN,
        sa.peak_load_kN
    );
    for k in 2..=(cmod_max * 100.0).round() as usize {
        let cmod = 0.01 * k as f64;
        let (lz, la) = (common::load_at(cz, cmod), common::load_at(ca, cmod));
        assert!(
            (lz / la - 1.0).abs() < 0.005,
            "{name}: at CMOD {cmod:.2} mm the load is {lz} kN with the zone, {la} kN without"
        );
    }
    for s in [sz, sa] {
        assert_eq!(s.static_solver.unwrap().unconverged, 0, "{name}");
    }
}

#[test]
fn the_damage_zone_follows_the_path_of_iterating_every_dof() {
    // The C20 beam cracks above its notch: a zone of about a quarter of the D = 10 mm lattice
    // (the margins are wide at this size) that never needs widening. A Weibull (m = 2.5) beam
    // damages bonds away from the notch: the zone widens over them, then gives way to
    // iterating everything once it would hold most of the beam.
    let homogeneous = run(beam(None));
    let weibull = run(beam(Some(2.5)));
    let h = homogeneous.0.static_solver.unwrap();
    assert!(h.zone_dofs > 0, "{h:?}");
    assert_eq!(h.zone_widenings, 0, "{h:?}");
    assert!(h.full_checks >= h.increments, "{h:?}");
    let w = weibull.0.static_solver.unwrap();
    assert!(w.zone_widenings >= 1, "{w:?}");
    assert_eq!(w.zone_dofs, 0, "{w:?}");

    // SAFETY: the only test of this binary, and no other thread is running.
    unsafe { std::env::set_var("DLSM_STATIC_NO_ZONE", "1") };
    let homogeneous_all = run(beam(None));
    let weibull_all = run(beam(Some(2.5)));
    assert_eq!(homogeneous_all.0.static_solver.unwrap().zone_dofs, 0);
    assert_eq!(weibull_all.0.static_solver.unwrap().full_checks, 0);

    assert_same_path("homogeneous beam", &homogeneous, &homogeneous_all, 0.28);
    // Past its peak the Weibull beam cracks in snap-throughs, whose outcome depends on the
    // iterates (docs/performance.md): the paths are compared up to the peak.
    let cmod_peak = weibull_all.0.cmod_at_peak_mm.unwrap();
    assert_same_path("Weibull m = 2.5 beam", &weibull, &weibull_all, cmod_peak);
    // The homogeneous beam's energy balance closes as tightly either way (the Weibull beam's
    // snap-through is booked as a whole, docs/performance.md).
    for s in [&homogeneous.0, &homogeneous_all.0] {
        assert!(s.energy_balance_error < 0.005, "{}", s.energy_balance_error);
    }
}
