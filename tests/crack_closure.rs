//! Crack closure (`law.crack_closure`): a broken bond in compression carries the intact k_n u_n
//! (its faces are in contact), and in tension nothing.
mod common;
use dlsm::sim::Column;
use dlsm::{Limits, Simulation};
use serde_json::json;

/// A 50 × 100 mm block at D = 5 mm pushed or pulled from its top face, its bonds across the row
/// at mid-height broken first when `cracked` (a through crack): the summary's E (from the gauges
/// in the middle half) and the axial stress at the end.
fn block(mode: &str, cracked: bool, closure: bool) -> (f64, f64) {
    let spec = common::spec(json!({
        "scenario": {"kind": "uniaxial", "width_mm": 50, "height_mm": 100, "mode": mode,
                     "load_velocity_mm_s": 10},
        "material": {"grade": "C20", "elastic": true},
        "particle_size_mm": 5,
        "law": {"kind": "quasi_brittle", "crack_closure": closure},
        "loading": {"control": "constant"},
        "stop": {"strain": 1e-4}
    }));
    let mut sim = Simulation::new(&spec, &Limits::default(), 1).expect("valid spec");
    if cracked {
        let run = sim.regular_mut().expect("the regular lattice");
        let model = &run.model;
        let lat = &model.lattice;
        let mid = lat.ny / 2;
        let mut cut = 0;
        for s in lat.particles().filter(|s| s / lat.nx == mid) {
            // NE and NW: the bonds from row `mid` to the row above.
            for k in 1..3 {
                if lat.has_bond(s, k) {
                    run.state.damage[lat.bond_index(s, k)] = 1.0;
                    cut += 1;
                }
            }
        }
        assert!(cut >= 18, "the crack cuts the whole width: {cut} bonds");
        let (mask, custom) = model.clusters(&run.state.damage);
        run.state.mask = mask;
        run.state.custom = custom;
    }
    sim.run();
    let s = sim.summary();
    assert!(s.error.is_none(), "run failed: {:?}", s.error);
    let stress = sim.curve().column(Column::Stress).expect("a stress column");
    (s.E_GPa.expect("an E"), *stress.last().unwrap())
}

#[test]
fn a_closed_through_crack_pressed_across_recovers_the_intact_stiffness() {
    let ((intact, _), (closed, _)) = std::thread::scope(|s| {
        let intact = s.spawn(|| block("compression", false, true));
        (intact.join().unwrap(), block("compression", true, true))
    });
    assert!(
        (closed / intact - 1.0).abs() < 0.01,
        "E of the cracked block {closed:.3} GPa against the intact {intact:.3} GPa"
    );
}

#[test]
fn without_closure_a_pressed_through_crack_carries_nothing() {
    let (_, open) = block("compression", true, false);
    let (_, intact) = block("compression", false, false);
    // Pushed, the top half moves into the bottom one with nothing between them.
    assert!(
        open.abs() < 0.01 * intact.abs(),
        "stress across the open crack {open:.4} MPa against the intact {intact:.4} MPa"
    );
}

#[test]
fn a_through_crack_pulled_apart_carries_nothing_with_closure_on() {
    let (_, pulled) = block("tension", true, true);
    let (_, intact) = block("tension", false, true);
    assert!(
        pulled.abs() < 0.01 * intact.abs(),
        "stress across the pulled crack {pulled:.4} MPa against the intact {intact:.4} MPa"
    );
}

/// Uniaxial compression reports its strength as `compressive_strength_MPa` (not as a tensile
/// one). With shear damage, closed cracks carry their normal force and the block is stronger with
/// closure (14.5 against 9.9 MPa for C20 at D = 5 mm); with damage from the normal deformation
/// only, the block carries 6× C20's 20 MPa whatever closure does (docs/model.md, "Compression").
#[test]
fn compression_reports_its_strength_and_closure_raises_it_where_shear_damages() {
    let crush = |shear_damage: bool, closure: bool| {
        common::run(json!({
            "scenario": {"kind": "uniaxial", "mode": "compression"},
            "material": {"grade": "C20"},
            "particle_size_mm": 5,
            "law": {"kind": "quasi_brittle", "shear_damage": shear_damage, "crack_closure": closure}
        }))
        .summary()
    };
    let (closed, open, normal_only) = std::thread::scope(|s| {
        let closed = s.spawn(|| crush(true, true));
        let open = s.spawn(|| crush(true, false));
        (
            closed.join().unwrap(),
            open.join().unwrap(),
            crush(false, true),
        )
    });
    for s in [&closed, &open, &normal_only] {
        assert!(
            s.tensile_strength_MPa.is_none(),
            "{:?}",
            s.tensile_strength_MPa
        );
        assert!(s.broken_bonds > 0);
    }
    let fc = |s: &dlsm::Summary| s.compressive_strength_MPa.expect("a compressive strength");
    assert!(
        fc(&closed) > 1.2 * fc(&open),
        "with shear damage: {:.2} MPa with closure, {:.2} without",
        fc(&closed),
        fc(&open)
    );
    assert!(
        fc(&normal_only) > 80.0,
        "normal damage only: {:.1} MPa",
        fc(&normal_only)
    );
}
