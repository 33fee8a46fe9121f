//! The notched beam: the quasi-brittle law gives a curved pre-peak load–CMOD curve, the brittle
//! law a straight one (the paper's Figs. 7 and 12).
mod common;
use dlsm::sim::Column;
use serde_json::json;

fn beam(law: serde_json::Value) -> dlsm::Simulation {
    common::run(json!({
        "scenario": {"kind": "three_point_bending", "load_velocity_mm_s": 1},
        "particle_size_mm": 10,
        "law": law,
        "loading": {"control": "constant"},
        "stop": {"load_drop_fraction": 0.7}
    }))
}

/// Secant stiffness (load / CMOD) at 90% of the peak before the peak, over the initial stiffness.
/// With `to_first_break`, "peak" means the load at which the first bond broke.
fn secant_ratio(sim: &dlsm::Simulation, to_first_break: bool) -> f64 {
    let load = sim.curve().column(Column::Load).unwrap();
    let cmod = sim.curve().column(Column::Cmod).unwrap();
    let broken = sim.curve().column(Column::BrokenBonds).unwrap();
    let (mut ipk, mut peak) =
        load.iter()
            .enumerate()
            .fold((0, 0.0), |a, (i, &l)| if l > a.1 { (i, l) } else { a });
    if to_first_break {
        ipk = broken.iter().position(|&b| b > 0.0).unwrap();
        peak = load[ipk];
    }
    // Initial stiffness: a least-squares slope over 15–40% of the peak on the way up.
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for i in 0..ipk {
        if load[i] > 0.15 * peak && load[i] < 0.4 * peak {
            sxy += load[i] * cmod[i];
            sxx += cmod[i] * cmod[i];
        }
    }
    let k0 = sxy / sxx;
    let i90 = (0..ipk).find(|&i| load[i] >= 0.9 * peak).unwrap();
    (load[i90] / cmod[i90]) / k0
}

#[test]
fn quasi_brittle_pre_peak_is_curved_and_brittle_is_straight_until_it_cracks() {
    let qb = beam(json!({"kind": "quasi_brittle", "theta": 1.5, "xi": 0.5}));
    let br = beam(json!({"kind": "brittle", "u_ultimate_mm": 6e-4}));
    // The brittle lattice is linear up to its first broken bond; after it, the beam still gains
    // ~10% load while the crack grows from the notch (see docs/model.md).
    let (rq, rb) = (secant_ratio(&qb, false), secant_ratio(&br, true));
    assert!(rq < 0.9, "quasi-brittle secant ratio {rq}");
    assert!(rb > 0.95, "brittle secant ratio {rb}");
    for s in [&qb, &br] {
        let sum = s.summary();
        assert!(sum.peak_load_kN > 0.5, "peak {}", sum.peak_load_kN);
        assert!(sum.broken_bonds > 0);
        assert!(sum.cmod_at_peak_mm.unwrap() > 0.0);
    }
}

#[test]
fn brittle_peak_load_is_proportional_to_the_ultimate_deformation() {
    let peaks: Vec<f64> = [4e-4, 8e-4]
        .iter()
        .map(|u| {
            beam(json!({"kind": "brittle", "u_ultimate_mm": u}))
                .summary()
                .peak_load_kN
        })
        .collect();
    let ratio = peaks[1] / peaks[0];
    assert!((ratio - 2.0).abs() < 0.2, "{peaks:?}");
}

/// A Weibull m of 1.5 gives some bonds a tiny ultimate deformation; this seed breaks one in the
/// first few hundred steps, while the support reaction still rings around almost nothing. A dip of
/// that ringing once ended the run there ("load fell below 0.7 of its peak", peak 0.0000 kN):
/// the load-drop stop now waits out the start-up transient (ten P-wave transits of the box).
#[test]
fn load_drop_stop_ignores_the_start_up_transient_of_a_beam_with_very_weak_bonds() {
    let sim = common::run(json!({
        "scenario": {"kind": "three_point_bending", "length_mm": 500, "depth_mm": 100,
                     "span_mm": 400, "notch_depth_mm": 40, "thickness_mm": 100,
                     "load_velocity_mm_s": 1.0},
        "material": {"grade": "C20"}, "particle_size_mm": 5,
        "law": {"kind": "brittle", "u_ultimate_mm": 6e-4},
        "plane": "stress", "seed": 5, "loading": {"control": "constant"},
        "stop": {"load_drop_fraction": 0.7},
        "heterogeneity": {"weibull_m": 1.5}
    }));
    let s = sim.summary();
    assert!(
        s.stop_reason.contains("below 0.7 of its peak"),
        "{}",
        s.stop_reason
    );
    // The homogeneous beam peaks at 1.64 kN; a real failure of this one is of that order.
    assert!(
        s.peak_load_kN > 0.8,
        "peak {} kN after {} steps: stopped in the start-up transient",
        s.peak_load_kN,
        s.steps
    );
    assert!(s.broken_bonds > 10, "{} broken bonds", s.broken_bonds);
}

/// The lattice can only cut the notch where its bonds cross the notch's mid-line, ~h/2 apart: at
/// D = 10 mm every drawn depth from 40 to 43 mm cuts the same bonds, and 38 mm cuts one level
/// fewer, so the ligament the lattice carries grows by exactly that level spacing (the peak load
/// went from 4.02 to 4.62 kN with it, docs/model.md).
#[test]
fn the_lattice_ligament_moves_by_whole_bond_levels_as_the_drawn_notch_moves() {
    let ligament = |notch_mm: f64| {
        let spec = common::spec(json!({
            "scenario": {"kind": "three_point_bending", "notch_depth_mm": notch_mm},
            "particle_size_mm": 10,
        }));
        let sim = dlsm::Simulation::new(&spec, &dlsm::Limits::default(), 1).unwrap();
        sim.summary().lattice_ligament_mm.unwrap()
    };
    let h_mm = 10.0 * 3f64.sqrt() / 2.0;
    let at_40 = ligament(40.0);
    for notch_mm in [41.0, 42.0, 43.0] {
        assert_eq!(ligament(notch_mm), at_40, "notch {notch_mm} mm");
    }
    let step = ligament(38.0) - at_40;
    assert!((step - h_mm / 2.0).abs() < 1e-9, "one level: {step} mm");
    // The drawn ligament is 60 mm; the lattice's is within a row spacing of it.
    assert!((at_40 - 60.0).abs() < h_mm, "{at_40} mm");
}
