//! A run on the irregular lattice (`lattice.kind: "irregular"`): the uniaxial block built from
//! nodes on its faces and the notches' flanks, stepped by the vector-spring and volumetric
//! mechanics, measured, stopped, framed and exported by the same run as the regular lattice's.

use dlsm::frame::encode_lattice;
use dlsm::{Limits, Simulation, Spec};
use serde_json::json;

fn spec(v: serde_json::Value) -> Spec {
    Spec::from_json(&v.to_string()).expect("a valid spec")
}

/// The page's uniaxial test (C20, 100 × 200 mm, two 10 mm notches at mid-height) on the
/// irregular lattice.
fn notched_block(d_mm: f64, seed: u64) -> Spec {
    spec(json!({
        "scenario": {"kind": "uniaxial", "notch_depth_mm": 10},
        "particle_size_mm": d_mm,
        "lattice": {"kind": "irregular", "seed": seed},
    }))
}

/// Within two D of the notches' line: the share of the bonds' damage, and the share of the bonds
/// past half damage (the crack); and how many bonds are past half.
fn damage_near_notch_line(sim: &Simulation, half_height_m: f64, d_m: f64) -> (f64, f64, usize) {
    let g = sim.bond_graph();
    let snap = sim.snapshot();
    let (mut near, mut all, mut open, mut open_near) = (0.0, 0.0, 0, 0);
    for e in 0..g.bonds() {
        let q = snap.damage[e] as f64 / 255.0;
        let y = 0.5 * (g.y[g.a[e] as usize] + g.y[g.b[e] as usize]);
        let on_line = (y - half_height_m).abs() < 2.0 * d_m;
        all += q;
        if on_line {
            near += q;
        }
        open += (q > 0.5) as usize;
        open_near += (q > 0.5 && on_line) as usize;
    }
    (
        near / all.max(1e-30),
        open_near as f64 / open.max(1) as f64,
        open,
    )
}

/// The notched block on the irregular lattice cracks across its ligament, at the bond law's
/// strength, with the energy balanced. Measured (D = 5 mm, seeds 1–2, 2026-12-22): strength 3.92 /
/// 3.99 MPa over the drawn ligament, 0.86–0.87 ϑσ_t (the regular lattice's 4.55 MPa is 0.99: its
/// notch is cut between rows, the irregular one's is a line with a node at its tip), balance
/// error under 0.1 %, 10 960–11 110 steps; 0.98–1.00 of the bonds past half damage within 2 D
/// of the notches' line, 0.70–0.80 of all damage (the rest is light damage, under 0.3 a bond,
/// in the ligament's stress cone as the peak nears: the bond stretches' 1.1% scatter).
#[test]
fn an_irregular_notched_block_cracks_across_its_ligament_with_the_energy_balanced() {
    let theta_sigma_t = 1.5 * dlsm::material::Grade::C20.properties().tensile_strength_pa / 1e6;
    for seed in [1, 2] {
        let mut sim = Simulation::new(&notched_block(5.0, seed), &Limits::default(), 1).unwrap();
        sim.run();
        let s = sim.summary();
        assert!(s.error.is_none(), "{:?}", s.error);
        let strength = s.tensile_strength_MPa.expect("a strength past the peak");
        eprintln!(
            "seed {seed}: {} nodes, {} bonds, {} steps, strength {strength:.3} MPa ({:.3} ϑσt), \
             balance {:.2e}, {:.1} N/m per ligament area",
            s.particles,
            s.bonds,
            s.steps,
            strength / theta_sigma_t,
            s.energy_balance_error_max,
            s.dissipated_energy_per_ligament_area_N_m
                .unwrap_or(f64::NAN)
        );
        assert!(
            (0.8..1.05).contains(&(strength / theta_sigma_t)),
            "strength {strength} MPa against ϑσt {theta_sigma_t}"
        );
        assert!(s.energy_balance_error_max < 0.02);
        let (near, open_near, open) = damage_near_notch_line(&sim, 0.1, 5e-3);
        eprintln!(
            "  {near:.3} of the damage and {open_near:.3} of the {open} bonds past half damage within 2 D of the notches' line"
        );
        assert!(open > 10, "the crack opened {open} bonds past half damage");
        assert!(
            open_near > 0.9,
            "{open_near} of the bonds past half damage near the notches' line"
        );
        // The load fell from its peak: the ligament cracked through.
        let last = sim.curve().rows.last().unwrap();
        let col = |name: &str| sim.curve().columns.iter().position(|c| c == name).unwrap();
        assert!(last[col("load_kN")] < 0.35 * s.peak_load_kN);
    }
}

/// The passes split over threads give the same bits as on one (the run's own thread cap
/// bypassed with `with_chunks`, which sets the irregular lattice's threads).
#[test]
fn an_irregular_run_has_the_same_bits_on_one_two_and_three_threads() {
    let spec = notched_block(5.0, 3);
    let run = |threads: usize| {
        let mut sim = Simulation::with_chunks(&spec, &Limits::default(), threads, Some(threads))
            .expect("valid");
        assert_eq!(sim.threads_chunks(), threads);
        sim.advance(7_000);
        sim
    };
    let one = run(1);
    let bits = |sim: &Simulation| {
        let rows: Vec<u64> = sim
            .curve()
            .rows
            .iter()
            .flatten()
            .map(|x| x.to_bits())
            .collect();
        (rows, sim.snapshot().damage, sim.summary().broken_bonds)
    };
    let reference = bits(&one);
    assert!(
        reference.1.iter().any(|&q| q > 0),
        "the block must be damaged"
    );
    for t in [2, 3] {
        assert!(bits(&run(t)) == reference, "{t} threads differ from one");
    }
}

/// The same spec and seed give the same lattice and run; another `lattice.seed` other nodes.
#[test]
fn the_lattice_seed_picks_the_nodes_and_repeats() {
    let graph = |seed| {
        Simulation::new(&notched_block(10.0, seed), &Limits::default(), 1)
            .unwrap()
            .bond_graph()
    };
    assert_eq!(graph(4), graph(4));
    assert_ne!(graph(4).x, graph(5).x);
}

/// The frames carry the irregular lattice's own nodes and bonds: the notches' flanks and the
/// faces have nodes on them, the damage is one byte a bond, and the lattice message is the
/// regular one's format with these counts.
#[test]
fn an_irregular_run_draws_its_own_nodes_and_bonds() {
    let sim = Simulation::new(&notched_block(5.0, 1), &Limits::default(), 1).unwrap();
    let g = sim.bond_graph();
    let s = sim.summary();
    assert_eq!((g.particles(), g.bonds()), (s.particles, s.bonds));
    let msg = encode_lattice(&g);
    assert_eq!(msg.len(), 20 + 9 * g.particles() + 8 * g.bonds());
    assert_eq!(sim.snapshot().damage.len(), g.bonds());
    let on = |p: usize, y: f64| (g.y[p] - y).abs() < 1e-9;
    // A line notch's nodes stand on its two flanks, half the minimum distance (0.8 D) off it.
    let flank = (0..g.particles())
        .filter(|&p| {
            (on(p, 0.1 - 2e-3) || on(p, 0.1 + 2e-3))
                && (g.x[p] <= 0.01 + 1e-12 || g.x[p] >= 0.09 - 1e-12)
        })
        .count();
    assert!(flank >= 4, "{flank} nodes on the notches' flanks");
    let top = (0..g.particles()).filter(|&p| on(p, 0.2)).count();
    assert!(
        top >= 15,
        "{top} nodes on the top face (100 mm at D = 5 mm)"
    );
    // No bond crosses a notch: none joins a node above the line to one below it within it.
    for e in 0..g.bonds() {
        let (a, b) = (g.a[e] as usize, g.b[e] as usize);
        let (lo, hi) = (g.y[a].min(g.y[b]), g.y[a].max(g.y[b]));
        if lo < 0.1 - 1e-12 && hi > 0.1 + 1e-12 {
            let t = (0.1 - g.y[a]) / (g.y[b] - g.y[a]);
            let x = g.x[a] + t * (g.x[b] - g.x[a]);
            assert!(
                (0.01 + 1e-9..0.09 - 1e-9).contains(&x),
                "bond {e} crosses the notch at x = {x}"
            );
        }
    }
}

/// What the irregular lattice does not run yet is refused by name, with what to do instead.
#[test]
fn bad_irregular_specs_name_their_field() {
    let refused = |v: serde_json::Value, field: &str| {
        let spec = spec(v);
        let e = spec.validate(&Limits::default()).expect_err("refused");
        assert!(
            e.errors.iter().any(|f| f.field == field),
            "{field} not named in {e}"
        );
    };
    let irregular = |extra: serde_json::Value| {
        let mut v = json!({
            "scenario": {"kind": "uniaxial"},
            "lattice": {"kind": "irregular"},
        });
        for (k, x) in extra.as_object().unwrap() {
            v[k] = x.clone();
        }
        v
    };
    for r in [0.3, 0.96, -1.0] {
        let mut v = irregular(json!({}));
        v["lattice"]["min_distance_ratio"] = json!(r);
        refused(v, "lattice.min_distance_ratio");
    }
    refused(
        irregular(json!({"scenario": {"kind": "lining_in_rock"}})),
        "lattice.kind",
    );
    refused(
        irregular(json!({"loading": {"control": "static"}})),
        "loading.control",
    );
    refused(irregular(json!({"law": {"kind": "brittle"}})), "law.kind");
    refused(
        irregular(json!({"heterogeneity": {"weibull_m": 6}})),
        "heterogeneity",
    );
    let unknown = json!({"scenario": {"kind": "uniaxial"}, "lattice": {"kind": "hexagonal"}});
    let e = Spec::from_json(&unknown.to_string()).expect_err("an unknown lattice");
    assert!(e.to_string().contains("lattice"), "{e}");
}

/// The default notched C20 beam on the irregular lattice.
fn irregular_beam(d_mm: f64, seed: u64, regularised: bool, stop: serde_json::Value) -> Spec {
    spec(json!({
        "scenario": {"kind": "three_point_bending"},
        "particle_size_mm": d_mm,
        "lattice": {"kind": "irregular", "seed": seed},
        "law": {"kind": "quasi_brittle", "energy_regularised": regularised},
        "stop": stop,
    }))
}

/// The beam's peak load on the irregular lattice against D (objectivity: the notch is drawn, so
/// there is no ligament scaling): `cargo test --release --test irregular_run -- --ignored
/// --nocapture`, with `DLSM_D_MM` (default 10,5), `DLSM_SEEDS` (default 5) and
/// `DLSM_REGULARISED=1` for the bonds' softening regularised by their facets. Each run stops once
/// the load has fallen to 0.7 of its peak.
#[test]
#[ignore]
fn irregular_beam_peaks() {
    let sizes: Vec<f64> = std::env::var("DLSM_D_MM")
        .ok()
        .map(|v| v.split(',').filter_map(|x| x.parse().ok()).collect())
        .unwrap_or_else(|| vec![10.0, 5.0]);
    let seeds: u64 = std::env::var("DLSM_SEEDS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(5);
    let regularised = std::env::var("DLSM_REGULARISED").is_ok_and(|v| v == "1");
    for d in sizes {
        let mut peaks = Vec::new();
        for seed in 1..=seeds {
            let t = std::time::Instant::now();
            let spec = irregular_beam(d, seed, regularised, json!({"load_drop_fraction": 0.7}));
            let mut sim = Simulation::new(&spec, &Limits::default(), 0).unwrap();
            sim.run();
            let s = sim.summary();
            eprintln!(
                "D {d} mm, seed {seed}: {} nodes, peak {:.3} kN, CMOD at peak {:.4} mm, {} steps, {:.0} s, balance {:.1e}, {}",
                s.particles,
                s.peak_load_kN,
                s.cmod_at_peak_mm.unwrap_or(f64::NAN),
                s.steps,
                t.elapsed().as_secs_f64(),
                s.energy_balance_error_max,
                s.stop_reason
            );
            peaks.push(s.peak_load_kN);
        }
        let mean = peaks.iter().sum::<f64>() / peaks.len() as f64;
        let (lo, hi) = peaks
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(a, b), &p| (a.min(p), b.max(p)));
        eprintln!("D {d} mm: mean peak {mean:.3} kN ({lo:.3}–{hi:.3}), regularised {regularised}");
    }
}

/// The lining test on the irregular lattice is built (its faces are its circles: every node in
/// the ring, each circle with its 2π r / D nodes; the pad's and the bed's nodes on the outer
/// circle) but refused by the spec: its wall bends too stiffly at the sizes that run in minutes.
/// Measured before the refusal (C20, D = 100 mm, seed 1, 2026-12-22): the crown cracked first, at
/// 146.7 kN of pad load, the invert next; 2.1 times the thin-ring load (docs/model.md).
#[test]
fn an_irregular_lining_test_has_round_faces_and_is_refused() {
    let v = json!({
        "scenario": {"kind": "lining_test"},
        "particle_size_mm": 100,
        "lattice": {"kind": "irregular", "seed": 1},
    });
    let spec = spec(v.clone());
    let e = spec.validate(&Limits::default()).expect_err("refused");
    assert!(
        e.errors
            .iter()
            .any(|f| f.field == "lattice.kind" && f.message.contains("thin-ring")),
        "{e}"
    );
    let built = dlsm::scenario::irregular::build(&spec, 1 << 20).expect("built");
    let g = &built.graph;
    let (ri, ro) = (2.7, 3.0);
    let mut on = [0, 0];
    for p in 0..g.x.len() {
        let r = ((g.x[p] - ro).powi(2) + (g.y[p] - ro).powi(2)).sqrt();
        assert!(
            r > ri - 1e-9 && r < ro + 1e-9,
            "node {p} at r = {r} m, outside the ring"
        );
        on[0] += ((r - ri).abs() < 1e-9) as usize;
        on[1] += ((r - ro).abs() < 1e-9) as usize;
    }
    assert!(on[0] >= 165 && on[1] >= 185, "nodes on the circles: {on:?}");
    let rules = |rule: u32| built.bc.iter().filter(|&&r| r == rule).count();
    // ±8° of a 3 m circle at D = 100 mm: 0.84 m of arc, about eight nodes each.
    assert!((6..=10).contains(&rules(0)), "pad nodes: {}", rules(0));
    assert!((5..=10).contains(&rules(1)), "bed nodes: {}", rules(1));
    assert_eq!(rules(2), 1, "the invert's node");
}
