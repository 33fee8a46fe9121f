//! The uniaxial tension test as the lab offers it: a block with two side notches at mid-height.
//! Un-notched, the rows next to the loaded faces are the lattice's weakest and the crack forms
//! there; notched, it crosses the ligament between the notch tips, whose strength the summary
//! reports.
mod common;
use dlsm::sim::Column;
use serde_json::json;

fn block(notch_mm: f64) -> dlsm::Simulation {
    common::run(json!({
        "scenario": {"kind": "uniaxial", "notch_depth_mm": notch_mm},
        "material": {"grade": "C20"},
        "particle_size_mm": 5
    }))
}

/// The damage-weighted mean height of the damaged bonds (mm) and the share of the damage within
/// two rows of `y_mm`.
fn damage_height(sim: &dlsm::Simulation, y_mm: f64) -> (f64, f64) {
    let lat = &sim.regular().expect("the regular lattice").model.lattice;
    let (mut sum, mut sum_y, mut near) = (0.0, 0.0, 0.0);
    for (b, s, k) in lat.bonds() {
        let d = sim.regular().expect("the regular lattice").state.damage[b] as f64;
        let y = 0.5e3 * (lat.position(s)[1] + lat.position(lat.neighbour(s, k))[1]);
        sum += d;
        sum_y += d * y;
        if (y - y_mm).abs() < 2.0 * 5.0 * 3f64.sqrt() / 2.0 {
            near += d;
        }
    }
    (sum_y / sum, near / sum)
}

#[test]
fn a_notched_block_cracks_between_its_notches_and_not_at_a_loaded_face() {
    let (notched, plain) = std::thread::scope(|s| {
        let plain = s.spawn(|| block(0.0));
        (block(10.0), plain.join().unwrap())
    });
    let (y, share) = damage_height(&notched, 100.0);
    assert!(
        share > 0.9,
        "notched: {:.0} % of the damage within two rows of mid-height (mean height {y:.1} mm)",
        100.0 * share
    );
    // The un-notched block is what the notches are for: its damage sits at a face.
    let (y0, share0) = damage_height(&plain, 100.0);
    assert!(
        share0 < 0.2 && (y0 - 100.0).abs() > 30.0,
        "un-notched: {:.0} % of the damage at mid-height, mean height {y0:.1} mm",
        100.0 * share0
    );
    // The stop came on the softening branch: the load fell far past its peak.
    let load = notched.curve().column(Column::Load).unwrap();
    let peak = load.iter().cloned().fold(0.0, f64::max);
    assert!(
        *load.last().unwrap() < 0.3 * peak,
        "the run ended at {:.2} of its peak ({})",
        load.last().unwrap() / peak,
        notched.summary().stop_reason
    );
}

/// The strength is the ligament's: the same for 10 and 20 mm notches, and the bonds' ϑ σ_t
/// (C20: 1.5 × 3.05 MPa) within 5 %. A notched block's gauges all see the notches, so it reports
/// no E or ν (the un-notched block does).
#[test]
fn a_notched_blocks_strength_is_its_ligaments() {
    let (a, b) = std::thread::scope(|s| {
        let b = s.spawn(|| block(20.0).summary());
        (block(10.0).summary(), b.join().unwrap())
    });
    let (fa, fb) = (
        a.tensile_strength_MPa.expect("a strength at 10 mm notches"),
        b.tensile_strength_MPa.expect("a strength at 20 mm notches"),
    );
    assert!(
        (fa / fb - 1.0).abs() < 0.02,
        "ligament strength {fa:.3} MPa (10 mm notches) against {fb:.3} MPa (20 mm)"
    );
    let bonds = 1.5 * 3.05;
    assert!(
        (fa / bonds - 1.0).abs() < 0.05,
        "strength {fa:.3} MPa against ϑ σ_t = {bonds:.3} MPa"
    );
    assert!(
        a.E_GPa.is_none() && a.nu.is_none(),
        "{:?} {:?}",
        a.E_GPa,
        a.nu
    );
}
