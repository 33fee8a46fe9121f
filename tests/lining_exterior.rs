//! The lining in rock with the exterior boundary (`boundary: "exterior"`, src/exterior.rs): a
//! disc of lining and rock whose outermost particles feel the infinite rock's far field and
//! stiffness. Elastic, it must give the closed form of the lined opening in an infinite plane
//! (src/closed_form.rs), which a block needs 12–15 m of lattice for, from a disc 1 m of rock
//! wider than the lining.
mod common;
use dlsm::closed_form::{LinedOpening, PlaneElastic};
use dlsm::material::Plane;
use dlsm::sim::Column;
use dlsm::{Limits, Simulation};
use serde_json::json;

const RI: f64 = 2.7;
const D_MM: f64 = 100.0;

fn exterior_run(lambda: f64, d_mm: f64, elastic: bool, extra: serde_json::Value) -> Simulation {
    let mut v = json!({
        "scenario": {"kind": "lining_in_rock", "boundary": "exterior", "lambda": lambda},
        "material": {"grade": "C60", "elastic": elastic},
        "particle_size_mm": d_mm,
        "stop": {"stress_MPa": 10.0}
    });
    if let (Some(o), Some(e)) = (v.as_object_mut(), extra.as_object()) {
        for (k, x) in e {
            o.insert(k.clone(), x.clone());
        }
    }
    let spec = common::spec(v);
    let mut sim = Simulation::new(&spec, &Limits::default(), 1).expect("valid spec");
    sim.run();
    assert!(sim.summary().error.is_none(), "{:?}", sim.summary().error);
    sim
}

/// The inner face's hoop strain at θ from a fit over the whole face: u_r = A + B cos 2θ and
/// u_θ = C sin 2θ by least squares over the innermost particles give ε_θθ = (u_r + ∂u_θ/∂θ) / r
/// = (A + (B + 2C) cos 2θ) / r. A chord between two particles reads the face's staircase (±5–12%
/// at D = 100 mm, docs/model.md); the fit reads the lining's modes 0 and 2, which the closed form
/// is. The lattice's displacements and the closed form's at the same particles go through the
/// same fit.
fn hoop_strains(sim: &Simulation, lambda: f64, theta: f64) -> (f64, f64) {
    let ring = sim.setup.probes.ring.as_ref().expect("a ring watch");
    let c = ring.centre;
    let lat = &sim.regular().expect("the regular lattice").model.lattice;
    let st = &sim.regular().expect("the regular lattice").state;
    let sol = LinedOpening {
        inner_radius_m: RI,
        outer_radius_m: 3.0,
        lining: PlaneElastic::new(35.7e9, 0.2, Plane::Strain),
        rock: PlaneElastic::new(80e9, 0.2, Plane::Strain),
    }
    .solve(1.0, lambda);
    let p_v = *sim.curve().column(Column::SigmaV).unwrap().last().unwrap() * 1e6;
    let (mut lattice, mut closed) = (Vec::new(), Vec::new());
    for s in lat.particles() {
        let q = lat.position(s);
        let (x, y) = (q[0] - c[0], q[1] - c[1]);
        let r = (x * x + y * y).sqrt();
        if lat.site_material[s] != 0 || r > RI + 0.5 * lat.d {
            continue;
        }
        let polar = |u: [f64; 2]| ((u[0] * x + u[1] * y) / r, (-u[0] * y + u[1] * x) / r);
        let t = y.atan2(x);
        lattice.push((r, t, polar([st.ux[s], st.uy[s]])));
        let u = sol.displacement_xy(x, y);
        closed.push((r, t, polar([p_v * u[0], p_v * u[1]])));
    }
    let fit = |pts: &[(f64, f64, (f64, f64))]| {
        // u_r on (1, cos 2θ): 2×2 normal equations; u_θ on sin 2θ: one coefficient.
        let (mut s11, mut s12, mut s22, mut b1, mut b2, mut ss, mut bs, mut rm) =
            (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        for &(r, t, (ur, ut)) in pts {
            let (c2, s2) = ((2.0 * t).cos(), (2.0 * t).sin());
            s11 += 1.0;
            s12 += c2;
            s22 += c2 * c2;
            b1 += ur;
            b2 += ur * c2;
            ss += s2 * s2;
            bs += ut * s2;
            rm += r;
        }
        let det = s11 * s22 - s12 * s12;
        let a = (b1 * s22 - b2 * s12) / det;
        let b = (s11 * b2 - s12 * b1) / det;
        let cc = bs / ss;
        let r = rm / pts.len() as f64;
        (a + (b + 2.0 * cc) * (2.0 * theta).cos()) / r
    };
    (fit(&lattice), fit(&closed))
}

#[test]
fn the_elastic_lining_in_exterior_rock_has_the_closed_form_hoop_strain() {
    let runs: Vec<(f64, Simulation)> = std::thread::scope(|s| {
        let h: Vec<_> = [0.5, 1.0, 2.0]
            .into_iter()
            .map(|l| s.spawn(move || (l, exterior_run(l, D_MM, true, json!({})))))
            .collect();
        h.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let mut faces = Vec::new();
    for (lambda, sim) in &runs {
        for (name, theta) in [("springline", 0.0), ("crown", std::f64::consts::FRAC_PI_2)] {
            let (lattice, closed) = hoop_strains(sim, *lambda, theta);
            println!(
                "λ = {lambda} {name}: hoop strain lattice {lattice:.4e}, closed form {closed:.4e} (ratio {:.4})",
                lattice / closed
            );
            faces.push((*lambda, name, lattice, closed));
        }
    }
    for (lambda, sim) in &runs {
        let face: Vec<_> = faces.iter().filter(|f| f.0 == *lambda).collect();
        // Within 5% of the face's larger hoop strain: where λ ≠ 1 puts one of the two near zero
        // (−5.7e-5 at λ = 2's springline against −3.2e-4 at its crown), that one is the small
        // difference of the face's two modes, and its own ratio shows more (0.93 at D = 100 mm).
        let scale = face.iter().map(|f| f.3.abs()).fold(0.0, f64::max);
        for &&(_, name, lattice, closed) in &face {
            assert!(
                (lattice - closed).abs() < 0.05 * scale,
                "λ = {lambda} {name}: hoop strain {lattice:.4e} against the closed form's {closed:.4e} (scale {scale:.4e})"
            );
        }
        // σ_h / σ_v is λ by construction: the far field is driven, not measured.
        let c = sim.curve();
        let sv = *c.column(Column::SigmaV).unwrap().last().unwrap();
        let sh = *c.column(Column::SigmaH).unwrap().last().unwrap();
        assert!(
            (sh / sv / lambda - 1.0).abs() < 1e-12,
            "σ_h/σ_v = {}",
            sh / sv
        );
        let s = sim.summary();
        assert!(
            s.energy_balance_error_max < 0.02,
            "energy balance {}",
            s.energy_balance_error_max
        );
    }
}

#[test]
fn the_exterior_boundary_refuses_static_and_a_thin_annulus() {
    let spec = common::spec(json!({
        "scenario": {"kind": "lining_in_rock", "boundary": "exterior", "rock_annulus_mm": 150},
        "particle_size_mm": 100,
        "loading": {"control": "static"}
    }));
    let err = Simulation::new(&spec, &Limits::default(), 1)
        .err()
        .expect("refused")
        .to_string();
    assert!(err.contains("scenario.rock_annulus_mm"), "{err}");
    assert!(err.contains("loading.control"), "{err}");
}

/// The default lining in rock runs until its ring is a mechanism and 3% past it
/// (`stop.past_failure_share`), not on to the stop stress, and its progress rises through the run
/// and never goes back.
#[test]
fn the_lining_in_rock_stops_just_past_its_failure_with_progress_that_only_rises() {
    let spec = common::spec(json!({
        "scenario": {"kind": "lining_in_rock"},
        "material": {"grade": "C60"},
        "particle_size_mm": 100
    }));
    let mut sim = Simulation::new(&spec, &Limits::default(), 2).expect("valid spec");
    let mut seen = vec![0.0];
    while sim.is_running() {
        sim.advance(500);
        seen.push(sim.progress());
    }
    let s = sim.summary();
    let failure = s.failure_stress_MPa.expect("the ring failed");
    let end = *sim.curve().column(Column::SigmaV).unwrap().last().unwrap();
    println!(
        "failure {failure:.2} MPa, stopped at {end:.2} MPa after {} steps: {}; progress {seen:.2?}",
        s.steps, s.stop_reason
    );
    assert!(s.stop_reason.contains("failed"), "{}", s.stop_reason);
    assert!(
        end >= 1.03 * failure && end < 1.05 * failure,
        "stopped at {end} MPa, failure {failure} MPa"
    );
    assert!(end < 60.0);
    // The ring's four half-depth cracks (its hinges) come between its first crack and failure.
    let (first, hinge) = (
        s.first_crack_stress_MPa.expect("a first crack"),
        s.hinge_stress_MPa.expect("four hinges"),
    );
    assert!(
        first <= hinge && hinge <= failure,
        "first crack {first:.2}, hinges {hinge:.2}, failure {failure:.2} MPa"
    );
    assert!(seen.windows(2).all(|w| w[1] >= w[0]), "{seen:?}");
    let mid = seen[seen.len() / 2];
    assert!(mid > 0.1 && mid < 0.99, "progress halfway {mid}");
}

/// The exterior's forces are summed in a fixed order outside the threaded step: one thread and
/// two give the same run, bit for bit, through the first cracks.
#[test]
fn a_lining_in_exterior_rock_cracks_alike_on_one_thread_and_two() {
    let spec = common::spec(json!({
        "scenario": {"kind": "lining_in_rock", "boundary": "exterior"},
        "material": {"grade": "C60"},
        "particle_size_mm": 100,
        "stop": {"stress_MPa": 16.5}
    }));
    let run = |threads: usize| {
        let mut sim = Simulation::with_chunks(&spec, &Limits::default(), threads, Some(threads))
            .expect("valid spec");
        sim.run();
        sim
    };
    let (one, two) = (run(1), run(2));
    let (a, b) = (one.summary(), two.summary());
    assert!(a.broken_bonds > 0, "no crack by 16.5 MPa");
    assert!(a.first_crack_stress_MPa.is_some());
    assert_eq!(a.broken_bonds, b.broken_bonds);
    assert_eq!(a.steps, b.steps);
    assert_eq!(
        one.regular().expect("the regular lattice").state.ux,
        two.regular().expect("the regular lattice").state.ux,
        "displacements differ"
    );
    assert_eq!(
        one.regular().expect("the regular lattice").state.damage,
        two.regular().expect("the regular lattice").state.damage,
        "damage differs"
    );
}

/// The elastic start (`loading.elastic_start`, on by default) begins the run at the lattice's own
/// equilibrium below its first crack, solved once: the kernel's first steps find no force out of
/// balance to speak of, the energy books the far field's work up to there, and the cracking that
/// follows is the run from zero's, in about half its steps.
#[test]
fn the_elastic_start_lands_on_the_equilibrium_and_cracks_as_the_run_from_zero() {
    let spec = |start: bool| {
        common::spec(json!({
            "scenario": {"kind": "lining_in_rock", "boundary": "exterior"},
            "material": {"grade": "C60"},
            "particle_size_mm": 100,
            "loading": {"elastic_start": start},
            "stop": {"stress_MPa": 25.0}
        }))
    };
    let mut started = Simulation::new(&spec(true), &Limits::default(), 1).expect("valid spec");
    started.advance(300);
    let c = started.curve();
    let col = |k: Column| c.column(k).unwrap();
    let (ke, se, rate) = (
        col(Column::KineticEnergy),
        col(Column::StrainEnergy),
        col(Column::LoadingRate),
    );
    let p0 = started
        .summary()
        .elastic_start_MPa
        .expect("an elastic start");
    // Rows: the unloaded origin, the start, then every 100 steps. The run starts in its
    // quasi-static motion at the adaptive control's speed (half its kinetic share, 1e-4): no
    // start-up ramp, and no transient, which would show as kinetic energy out of that proportion.
    let shares: Vec<f64> = ke.iter().zip(&se).skip(1).map(|(k, s)| k / s).collect();
    println!("start at {p0:.3} MPa; KE/SE {shares:?}; loading rate {rate:.3?}");
    assert!(p0 > 5.0 && p0 < 15.0, "began at {p0} MPa");
    assert!(
        shares.iter().all(|&r| r > 2e-5 && r < 1e-4),
        "the start is out of balance: KE/SE {shares:?}"
    );
    assert!(
        rate[2] > 1.0 && rate[2] >= 0.9 * rate[rate.len() - 1],
        "the first steps ramp up: loading rate {rate:?}"
    );
    started.run();
    let mut zero = Simulation::new(&spec(false), &Limits::default(), 1).expect("valid spec");
    zero.run();
    let (a, b) = (started.summary(), zero.summary());
    assert!(b.elastic_start_MPa.is_none());
    let (fa, fb) = (
        a.first_crack_stress_MPa.unwrap(),
        b.first_crack_stress_MPa.unwrap(),
    );
    let (ua, ub) = (a.failure_stress_MPa.unwrap(), b.failure_stress_MPa.unwrap());
    println!(
        "first crack {fa:.3} against {fb:.3} MPa, failure {ua:.3} against {ub:.3} MPa, {} against {} steps, balance {:.2e}",
        a.steps, b.steps, a.energy_balance_error_max
    );
    assert!(
        (fa / fb - 1.0).abs() < 0.02,
        "first crack {fa} against {fb}"
    );
    assert!((ua / ub - 1.0).abs() < 0.02, "failure {ua} against {ub}");
    assert!(
        a.steps * 10 < b.steps * 7,
        "{} steps against {}",
        a.steps,
        b.steps
    );
    assert!(a.energy_balance_error_max < 0.02);
}
