//! The quasi-static solver (`loading.control = "static"`): its energy gradient is the explicit
//! step's force, and its answers are the explicit run's at a quasi-static rate.
mod common;
use dlsm::kernel::StepParams;
use dlsm::reference::ReferenceSim;
use dlsm::scenario::build;
use dlsm::statics::StaticSolver;
use serde_json::json;

/// Forces of the reference step: from rest, without damping, one step gives v = f Δt / m.
fn reference_forces(r: &mut ReferenceSim, u: &[[f64; 2]], damage: &[f32]) -> Vec<[f64; 2]> {
    r.u = u.to_vec();
    r.v = vec![[0.0; 2]; u.len()];
    r.damage = damage.to_vec();
    let dt = 1e-9;
    r.step(StepParams {
        dt,
        rate: 0.0,
        alpha: 0.0,
        state_energies: true,
    });
    r.v.iter()
        .zip(&r.mass)
        .map(|(v, &m)| [v[0] * m / dt, v[1] * m / dt])
        .collect()
}

#[test]
fn the_static_energy_gradient_is_the_explicit_steps_force_with_fading_and_broken_bonds() {
    let spec = common::spec(json!({
        "scenario": {"kind": "three_point_bending", "length_mm": 200, "span_mm": 160, "depth_mm": 60, "notch_depth_mm": 20},
        "particle_size_mm": 5,
        "heterogeneity": {"weibull_m": 4.0},
        "solver": {"cluster_fade_width": 0.3},
        // The static solver leaves crack closure out (src/statics/): the same law on both sides.
        "law": {"kind": "quasi_brittle", "crack_closure": false},
        "seed": 3
    }))
    .filled();
    let built = build(&spec).unwrap();
    let m = &built.model;
    let mut reference = ReferenceSim::from_model(m);
    let mut solver = StaticSolver::new(m, usize::MAX).unwrap();
    // Small displacements (no bond reaches its peak), a rotation-like field among them, and a
    // damage pattern with bonds below, inside and past the fade band and broken.
    let n = reference.pos.len();
    let u: Vec<[f64; 2]> = (0..n)
        .map(|p| {
            let [x, y] = reference.pos[p];
            [
                1e-7 * (37.0 * x + 11.0 * y).sin() + 2e-6 * y,
                1e-7 * (23.0 * y - 5.0 * x).cos() - 2e-6 * x,
            ]
        })
        .collect();
    let damage: Vec<f32> = (0..reference.bonds.len())
        .map(|b| match b % 11 {
            3 => 0.5,
            5 => 0.62,
            7 => 1.0,
            9 => 0.2,
            _ => 0.0,
        })
        .collect();
    let f_ref = reference_forces(&mut reference, &u, &damage);
    assert_eq!(
        reference.damage, damage,
        "the displacements must not grow damage"
    );
    solver.set_damage(&damage);
    solver.set_grounding(0.0);
    let grad = solver.gradient_at(&u);
    let scale = f_ref
        .iter()
        .flat_map(|f| f.iter().map(|v| v.abs()))
        .fold(0.0, f64::max);
    let mut compared = 0;
    for p in 0..n {
        for a in 0..2 {
            if !solver.is_free(p, a) {
                continue;
            }
            compared += 1;
            let (fs, fr) = (-grad[p][a], f_ref[p][a]);
            assert!(
                (fs - fr).abs() <= 1e-9 * scale,
                "particle {p} axis {a}: static {fs:e}, step {fr:e} (scale {scale:e})"
            );
        }
    }
    assert!(compared > 1000);
}

fn c20_beam(particle_size_mm: f64, control: &str) -> serde_json::Value {
    json!({
        "scenario": {"kind": "three_point_bending", "load_velocity_mm_s": 1.0},
        "material": {"grade": "C20"},
        "particle_size_mm": particle_size_mm,
        "law": {"kind": "quasi_brittle", "theta": 1.5, "xi": 0.5},
        "loading": {"control": control},
        "stop": {"cmod_mm": 0.3},
        "seed": 1
    })
}

fn run(spec: serde_json::Value) -> (dlsm::Summary, Vec<(f64, f64)>) {
    let sim = common::run(spec);
    (sim.summary(), common::cmod_load(&sim))
}

#[test]
fn static_loading_follows_the_constant_rate_beams_load_cmod_curve_and_peak() {
    // The C20 beam at D = 10 mm: the explicit run at the paper's 1 mm/s (288 670 steps)
    // against the equilibrium path (about a hundred increments).
    let ((explicit, e_curve), (statics, s_curve)) = std::thread::scope(|s| {
        let e = s.spawn(|| run(c20_beam(10.0, "constant")));
        let q = s.spawn(|| run(c20_beam(10.0, "static")));
        (e.join().unwrap(), q.join().unwrap())
    });
    let stats = statics
        .static_solver
        .expect("a static run reports its solver");
    assert_eq!(stats.unconverged, 0, "{stats:?}");
    assert!(stats.increments < 1000, "{stats:?}");
    assert_eq!(statics.stop_reason, "CMOD reached 0.3 mm");
    let peak = statics.peak_load_kN / explicit.peak_load_kN - 1.0;
    assert!(
        peak.abs() < 0.005,
        "peak {:.4} kN static against {:.4} kN explicit",
        statics.peak_load_kN,
        explicit.peak_load_kN
    );
    // The peak is flat: the explicit load stays within 0.5% of it from CMOD 0.0757 to 0.0816
    // mm, so where exactly it peaks is a matter of 0.1% of load. The static peak must lie on that
    // plateau, and the two curves must agree before and after it.
    let plateau: Vec<f64> = e_curve
        .iter()
        .filter(|p| p.1 >= 0.995 * explicit.peak_load_kN)
        .map(|p| p.0)
        .collect();
    let (lo, hi) = (plateau[0], *plateau.last().unwrap());
    let cmod_s = statics.cmod_at_peak_mm.unwrap();
    assert!(
        (lo..=hi).contains(&cmod_s),
        "CMOD at the static peak {cmod_s:.5} mm, explicit plateau {lo:.5}–{hi:.5} mm"
    );
    for cmod in [0.02, 0.04, 0.06, 0.1, 0.15, 0.2, 0.28] {
        let (ls, le) = (
            common::load_at(&s_curve, cmod),
            common::load_at(&e_curve, cmod),
        );
        assert!(
            (ls / le - 1.0).abs() < 0.02,
            "load at CMOD {cmod} mm: static {ls:.4} kN, explicit {le:.4} kN"
        );
    }
    // No mass, no damping: the boundary's work is the bonds' energy and the damage's.
    assert_eq!(statics.damping_energy_J, 0.0);
    assert!(
        statics.energy_balance_error < 0.005,
        "energy balance {:.4}",
        statics.energy_balance_error
    );
    assert!(statics.broken_bonds > 0);
}

/// The one refused field of a spec that must not build, with `hint` in its message.
#[test]
fn static_loading_settles_when_the_first_cracks_lie_away_from_the_load_point() {
    // This Weibull beam's weakest bonds lie 30–70 mm from mid-span (seed 5): its first damage
    // zone does not hold the load point, whose force scales the force tolerance. That force was
    // once taken from the zone's bonds alone, 0 here, and no increment could settle (each ran
    // into the snap-through's 2 000 iterations: minutes for this run; now under a second).
    let mut spec = c20_beam(5.0, "static");
    spec["heterogeneity"] = json!({"weibull_m": 2.5});
    spec["seed"] = json!(5);
    spec["stop"] = json!({"cmod_mm": 0.03});
    let (summary, curve) = run(spec);
    let st = summary.static_solver.unwrap();
    assert!(st.zone_dofs > 0, "{st:?}");
    assert_eq!((st.snap_throughs, st.unconverged), (0, 0), "{st:?}");
    assert!(st.iterations < 20 * st.increments, "{st:?}");
    assert!(summary.peak_load_kN > 2.0, "{}", summary.peak_load_kN);
    assert!(curve.last().unwrap().0 >= 0.03);
}

fn assert_refused(spec: serde_json::Value, field: &str, hint: &str) {
    let err = match dlsm::Simulation::new(&common::spec(spec), &dlsm::Limits::default(), 1) {
        Ok(_) => panic!("the spec should be refused at {field}"),
        Err(e) => e,
    };
    assert_eq!(err.errors[0].field, field, "{err}");
    assert!(err.errors[0].message.contains(hint), "{err}");
}

#[test]
fn static_loading_with_the_papers_pair_shear_force_is_refused_naming_loading_control() {
    // The paper's pair force has no energy to minimise.
    let mut spec = c20_beam(10.0, "static");
    spec["solver"] = json!({"shear_force": "published"});
    assert_refused(spec, "loading.control", "variational");
}

/// The linings take equilibrium increments too: the lining load test's pad load at its first
/// (crown and invert) cracks is the constant-rate run's, in a few increments.
#[test]
fn static_loading_of_the_lining_test_peaks_where_the_constant_rate_run_does() {
    let run = |control: &str| {
        run_plain(
            json!({"scenario": {"kind": "lining_test"}, "material": {"grade": "C60"},
            "particle_size_mm": 100, "loading": {"control": control}}),
        )
    };
    let (stat, explicit) = std::thread::scope(|s| {
        let h = s.spawn(|| run("static"));
        (h.join().unwrap(), run("constant"))
    });
    println!(
        "static {:.3} kN in {} increments; constant rate {:.3} kN in {} steps",
        stat.peak_load_kN, stat.steps, explicit.peak_load_kN, explicit.steps
    );
    assert!(stat.error.is_none() && explicit.error.is_none());
    assert!(
        (stat.peak_load_kN / explicit.peak_load_kN - 1.0).abs() < 0.02,
        "static peak {} kN against the constant-rate {} kN",
        stat.peak_load_kN,
        explicit.peak_load_kN
    );
    assert!(stat.steps < 100, "{} increments", stat.steps);
}

#[test]
fn static_loading_recovers_the_elastic_constants_of_a_uniaxial_block() {
    // The elasticity check of the validation (C20, ν = 0.2, plane stress, elastic bonds) in a
    // few increments instead of ~10⁴ steps.
    let spec = json!({
        "scenario": {"kind": "uniaxial", "width_mm": 100, "height_mm": 200, "mode": "tension", "load_velocity_mm_s": 5},
        "material": {"grade": "C20", "elastic": true, "nu": 0.2},
        "particle_size_mm": 2.5, "plane": "stress",
        "loading": {"control": "static"}
    });
    let s = run_plain(spec);
    let e_target = dlsm::material::Grade::C20.properties().youngs_modulus_pa / 1e9;
    let (e, nu) = (s.E_GPa.unwrap(), s.nu.unwrap());
    assert!(
        (e / e_target - 1.0).abs() < 0.01,
        "E {e:.3} GPa, target {e_target}"
    );
    assert!((nu - 0.2).abs() < 0.005, "ν {nu:.4}");
    assert!(s.energy_balance_error < 1e-4, "{}", s.energy_balance_error);
    assert!(s.static_solver.unwrap().increments < 50);
}

fn run_plain(spec: serde_json::Value) -> dlsm::Summary {
    let mut sim = dlsm::Simulation::new(&common::spec(spec), &dlsm::Limits::default(), 1).unwrap();
    sim.run();
    sim.summary()
}

/// A spec that does not choose its loading gets the scenario's fastest control: static increments
/// for the quasi-brittle beam and lining test, the adaptive explicit run where static is slower or
/// answers otherwise (the brittle law, Weibull m below 6, the lining in rock, the block in
/// compression), the constant rate for the tension block (its rate is quasi-static already).
/// The saved spec names the control the run took; a spec that chooses keeps its choice.
#[test]
fn a_spec_without_a_loading_control_gets_the_scenarios_fastest_one() {
    use dlsm::spec::LoadingControl::{Adaptive, Constant, Static};
    let control = |v: serde_json::Value| {
        let sim = dlsm::Simulation::new(&common::spec(v), &dlsm::Limits::default(), 1).unwrap();
        (sim.spec.loading.control, sim.spec.loading_control())
    };
    let beam = json!({"scenario": {"kind": "three_point_bending"}, "particle_size_mm": 10});
    assert_eq!(control(beam.clone()), (Some(Static), Static));
    let ring = json!({"scenario": {"kind": "lining_test"}, "particle_size_mm": 100});
    assert_eq!(control(ring), (Some(Static), Static));
    let mut weibull = beam.clone();
    weibull["heterogeneity"] = json!({"weibull_m": 6.0});
    assert_eq!(control(weibull.clone()), (Some(Static), Static));
    weibull["heterogeneity"] = json!({"weibull_m": 4.0});
    assert_eq!(control(weibull), (Some(Adaptive), Adaptive));
    let mut brittle = beam.clone();
    brittle["law"] = json!({"kind": "brittle"});
    assert_eq!(control(brittle), (Some(Adaptive), Adaptive));
    let mut stepped = beam.clone();
    stepped["solver"] = json!({"time_step_s": 1e-7});
    assert_eq!(control(stepped), (Some(Adaptive), Adaptive));
    let block = json!({"scenario": {"kind": "uniaxial"}, "particle_size_mm": 10});
    assert_eq!(control(block), (Some(Constant), Constant));
    let pushed =
        json!({"scenario": {"kind": "uniaxial", "mode": "compression"}, "particle_size_mm": 10});
    assert_eq!(control(pushed), (Some(Adaptive), Adaptive));
    let rock = json!({"scenario": {"kind": "lining_in_rock"}, "particle_size_mm": 100});
    assert_eq!(control(rock), (Some(Adaptive), Adaptive));
    let mut chosen = beam;
    chosen["loading"] = json!({"control": "constant"});
    assert_eq!(control(chosen), (Some(Constant), Constant));
    // And the default beam runs as increments: far fewer than the explicit run's steps.
    let s = run_plain(
        json!({"scenario": {"kind": "three_point_bending"}, "particle_size_mm": 10,
        "stop": {"cmod_mm": 0.1}}),
    );
    let st = s
        .static_solver
        .expect("the default beam runs static increments");
    assert_eq!(st.increments, s.steps);
    assert!(s.steps < 1000, "{} increments", s.steps);
}
