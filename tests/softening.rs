//! Softening to the end (issue 8): the notched beam is driven until its load is below 5% of the peak
//! without blowing up, and the energy balance closes through the peak and the tail.
mod common;
use dlsm::sim::Column;
use serde_json::json;

fn to_the_end(d_mm: f64, theta: f64, xi: f64, solver: serde_json::Value) -> dlsm::Simulation {
    common::run(json!({
        "scenario": {"kind": "three_point_bending", "load_velocity_mm_s": 5},
        "particle_size_mm": d_mm,
        "law": {"kind": "quasi_brittle", "theta": theta, "xi": xi},
        "loading": {"control": "constant"},
        "solver": solver,
        "stop": {"load_drop_fraction": 0.05, "cmod_mm": 3.0}
    }))
}

/// Every named column finite, and no particle speed beyond a physical bound: the kinetic energy
/// stays a small part of the work put in (a blow-up makes it exceed the work).
fn finite_and_bounded(sim: &dlsm::Simulation, columns: &[Column]) {
    let c = sim.curve();
    for &name in columns {
        assert!(
            c.column(name).unwrap().iter().all(|v| v.is_finite()),
            "{} has NaN",
            name.name()
        );
    }
    let ke = c.column(Column::KineticEnergy).unwrap();
    let w = c.column(Column::ExternalWork).unwrap();
    let w_end = *w.last().unwrap();
    for (k, w) in ke.iter().zip(&w) {
        assert!(
            *k <= 0.05 * w + 1e-3 * w_end,
            "kinetic {k} J against work {w} J"
        );
    }
}

fn check(sim: &dlsm::Simulation, drop: f64) {
    let s = sim.summary();
    assert_eq!(
        s.stop_reason,
        format!("load fell below {drop} of its peak"),
        "{s:?}"
    );
    finite_and_bounded(
        sim,
        &[
            Column::Load,
            Column::Cmod,
            Column::KineticEnergy,
            Column::StrainEnergy,
        ],
    );
    let c = sim.curve();
    // The softening curve is continuous: no load jump bigger than a fifth of the peak between points.
    let load = c.column(Column::Load).unwrap();
    for p in load.windows(2) {
        assert!(
            (p[1] - p[0]).abs() < 0.2 * s.peak_load_kN,
            "load jumps {} -> {}",
            p[0],
            p[1]
        );
    }
    // External work = strain + kinetic + damage + damping, within 2% at every curve point after
    // the start-up ramp (variational shear springs; the published ones miss by 20%, see below).
    assert!(
        s.energy_balance_error_max < 0.02,
        "energy balance error up to {}",
        s.energy_balance_error_max
    );
    let g = s.dissipated_energy_per_ligament_area_N_m.unwrap();
    assert!(
        g > 100.0 && g < 300.0,
        "dissipated {g} N/m against G_F = 127.9 N/m"
    );
}

#[test]
fn calibrated_beam_softens_to_five_percent_of_its_peak_at_10_mm() {
    check(&to_the_end(10.0, 1.5, 0.5, json!({})), 0.05);
}

#[test]
fn calibrated_beam_softens_to_five_percent_of_its_peak_at_5_mm() {
    check(&to_the_end(5.0, 1.5, 0.5, json!({})), 0.05);
}

/// ϑ = ξ = 1 has the longest tail (u′ ≈ 0.24 mm).
#[test]
fn uncalibrated_beam_softens_to_five_percent_of_its_peak_at_10_mm() {
    check(&to_the_end(10.0, 1.0, 1.0, json!({})), 0.05);
}

#[test]
fn uncalibrated_beam_softens_to_five_percent_of_its_peak_at_5_mm() {
    check(&to_the_end(5.0, 1.0, 1.0, json!({})), 0.05);
}

/// Why the shear springs are variational by default: with the paper's pair force the same beam
/// loses a fifth of the work put in to no account by CMOD = 3 mm, and the load climbs back from
/// 0.18 to 0.24 kN in the tail instead of falling below 5% of the peak (docs/model.md).
#[test]
fn published_shear_springs_do_not_close_the_energy_balance_in_the_tail() {
    let sim = to_the_end(
        10.0,
        1.0,
        1.0,
        json!({"shear_force": "published", "bond_kinematics": "linear"}),
    );
    let s = sim.summary();
    assert_eq!(s.stop_reason, "CMOD reached 3 mm", "{s:?}");
    assert!(s.energy_balance_error > 0.1, "{}", s.energy_balance_error);
    let load = sim.curve().column(Column::Load).unwrap();
    assert!(*load.last().unwrap() > 0.05 * s.peak_load_kN);
}

/// The lining load test through complete failure at the coarsest lattice the ring allows (three
/// particles through its thickness): all four sectors crack, crown first; the run stays finite
/// and bounded and its energy balance closes at every point.
/// Pushed on, the broken ring jams and carries 15–35% of the peak (up to 3.5M steps), so the
/// run ends at 650k steps, 300k after the fourth sector cracked.
#[test]
fn lining_load_test_through_complete_failure_stays_bounded_and_balanced() {
    let sim = common::run(json!({
        "scenario": {"kind": "lining_test", "load_velocity_mm_s": 5},
        "material": {"grade": "C60"},
        "particle_size_mm": 100,
        "law": {"kind": "quasi_brittle", "theta": 1.5, "xi": 0.5, "gamma": 0.8},
        "loading": {"control": "constant"},
        "stop": {"max_steps": 650000, "load_drop_fraction": 0.05}
    }));
    let s = sim.summary();
    assert_eq!(s.stop_reason, "max_steps 650000 reached", "{s:?}");
    finite_and_bounded(
        &sim,
        &[
            Column::Load,
            Column::KineticEnergy,
            Column::StrainEnergy,
            Column::ExternalWork,
        ],
    );
    let seq = s.crack_sequence.as_ref().expect("a crack sequence");
    assert_eq!(seq.len(), 4, "every sector cracks: {seq:?}");
    assert_eq!(seq[0].location, dlsm::probe::Location::Top, "{seq:?}");
    assert!(
        s.energy_balance_error_max < 0.02,
        "energy balance error up to {}",
        s.energy_balance_error_max
    );
    // The refits take energy out as members fade (the damage's doing), never put it in beyond
    // rounding: before the embedding rule they created 46% of the work.
    let refit = sim.curve().column(Column::RefitEnergy).unwrap();
    let w = sim.curve().column(Column::ExternalWork).unwrap();
    for (r, w) in refit.iter().zip(w) {
        assert!(*r <= 0.01 * w, "refits put in {r} J of {w} J");
    }
    // After the fourth crack the mechanism carries well under the peak.
    let last_crack = seq.last().unwrap().step as f64;
    let steps = sim.curve().column(Column::Step).unwrap();
    let load = sim.curve().column(Column::Load).unwrap();
    let after: Vec<f64> = steps
        .iter()
        .zip(&load)
        .filter(|(st, _)| **st > last_crack + 100_000.0)
        .map(|(_, l)| *l)
        .collect();
    let mean = after.iter().sum::<f64>() / after.len() as f64;
    assert!(
        mean < 0.5 * s.peak_load_kN,
        "after the fourth crack the ring carries {mean} kN of a {} kN peak",
        s.peak_load_kN
    );
}
