//! Same spec and seed: bit-identical curves and damage whatever the threads or row chunks, and the
//! fast kernel agrees bit for bit with the straightforward reference step.
mod common;
use dlsm::kernel::{RowSums, Simd, StepParams, StepReport, Stepper};
use dlsm::model::State;
use dlsm::reference::ReferenceSim;
use dlsm::scenario::build;
use dlsm::{Limits, Simulation};
use serde_json::json;

/// The regular lattice's state of a run (every run here is on it).
fn state(sim: &Simulation) -> &State {
    &sim.regular().expect("the regular lattice").state
}

fn beam() -> serde_json::Value {
    json!({
        "scenario": {"kind": "three_point_bending", "load_velocity_mm_s": 20},
        "particle_size_mm": 5,
        "heterogeneity": {"weibull_m": 4.0},
        "stop": {"cmod_mm": 0.15},
        "seed": 7,
        "loading": {"control": "adaptive"}
    })
}

fn run_with(threads: usize, chunks: usize) -> Simulation {
    let mut sim = Simulation::with_chunks(
        &common::spec(beam()),
        &Limits::default(),
        threads,
        Some(chunks),
    )
    .unwrap();
    sim.run();
    sim
}

#[test]
fn one_and_two_threads_give_bit_identical_curves_and_damage() {
    let a = run_with(1, 1);
    let b = run_with(2, 2);
    let c = run_with(2, 5);
    assert_eq!(b.threads_chunks(), 2);
    assert!(
        a.regular()
            .expect("the regular lattice")
            .state
            .damage
            .iter()
            .filter(|&&d| d > 0.0 && d < 1.0)
            .count()
            > 10,
        "the test must damage the beam"
    );
    for other in [&b, &c] {
        assert_eq!(state(&a).step, state(other).step);
        assert_eq!(a.curve().rows.len(), other.curve().rows.len());
        for (ra, rb) in a.curve().rows.iter().zip(&other.curve().rows) {
            for (x, y) in ra.iter().zip(rb) {
                assert!(
                    x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()),
                    "curves differ: {x} vs {y}"
                );
            }
        }
        assert!(state(&a).damage == state(other).damage, "damage differs");
        assert!(
            state(&a).ux == state(other).ux && state(&a).uy == state(other).uy,
            "displacements differ"
        );
    }
}

#[test]
fn static_loading_gives_bit_identical_results_on_one_and_two_threads() {
    // The static solver runs the two sides of its damage zone on two threads.
    let mut spec = beam();
    spec["loading"] = json!({"control": "static"});
    let run = |threads| {
        let mut sim =
            Simulation::new(&common::spec(spec.clone()), &Limits::default(), threads).unwrap();
        sim.run();
        sim
    };
    let (a, b) = (run(1), run(2));
    let stats = a.summary().static_solver.expect("a static run");
    assert!(stats.zone_dofs > 0, "the run must iterate a damage zone");
    assert!(stats.full_checks > 0 && stats.increments > 20);
    assert_eq!(stats, b.summary().static_solver.unwrap());
    assert!(
        a.curve().rows.iter().flatten().map(|x| x.to_bits()).eq(b
            .curve()
            .rows
            .iter()
            .flatten()
            .map(|x| x.to_bits())),
        "curves differ"
    );
    assert!(state(&a).damage == state(&b).damage, "damage differs");
    assert!(state(&a).ux == state(&b).ux && state(&a).uy == state(&b).uy);
}

#[test]
fn the_same_seed_repeats_and_another_seed_differs() {
    let a = common::run(beam());
    let b = common::run(beam());
    assert_eq!(a.curve(), b.curve());
    let mut other = beam();
    other["seed"] = json!(8);
    let c = common::run(other);
    assert_ne!(state(&a).damage, state(&c).damage);
}

/// Drive the fast kernel (each of its builds that this CPU runs: AVX-512, AVX2, portable) and the
/// reference with the same model for `steps` steps. Returns the most sites seen at once with a
/// fractional cluster member (a bond whose damage is inside the fade band).
fn compare_with_reference(spec: serde_json::Value, steps: usize, chunks: usize) -> Seen {
    [Simd::Avx512, Simd::Avx2, Simd::Portable]
        .into_iter()
        .map(|simd| compare_build_with_reference(spec.clone(), steps, chunks, simd, Recut::Never))
        .fold(
            Seen {
                fading: 0,
                closed: 0,
            },
            |a, b| Seen {
                fading: a.fading.max(b.fading),
                closed: a.closed.max(b.closed),
            },
        )
}

/// Energy sums are taken in another order by the kernel (in lanes, so that they vectorise): they
/// agree with the reference's to rounding, while every force and displacement agrees bit for bit.
/// The state energies (kinetic, strain) only where the step summed them, as a run asks for them
/// on its check steps only; the fluxes on every step.
fn assert_sums_close(fast: &StepReport, reference: &RowSums, step: usize) {
    let f = &fast.sums;
    let mut pairs = vec![
        ("external work", f.external_work, reference.external_work),
        ("damping", f.damping, reference.damping),
        ("damage", f.damage, reference.damage),
    ];
    if fast.state_energies {
        pairs.push(("kinetic", f.kinetic, reference.kinetic));
        pairs.push(("strain", f.strain, reference.strain));
    } else {
        assert_eq!(
            (f.kinetic, f.strain),
            (0.0, 0.0),
            "a step told not to sum the state energies reports none (step {step})"
        );
    }
    for (name, a, b) in pairs {
        let scale = a.abs().max(b.abs()).max(1e-300);
        assert!(
            (a - b).abs() <= 1e-12 * scale,
            "{name} energy at step {step}: kernel {a:e}, reference {b:e}"
        );
    }
}

/// Whether the chunks keep their rows through a comparison.
#[derive(Clone, Copy, PartialEq)]
enum Recut {
    Never,
    /// Two threads, the chunks re-cut after every step from made-up times.
    EveryStep,
}

fn compare_build_with_reference(
    spec: serde_json::Value,
    steps: usize,
    chunks: usize,
    simd: Simd,
    recut: Recut,
) -> Seen {
    let spec = common::spec(spec).filled();
    let built = build(&spec).unwrap();
    let m = &built.model;
    let mut st = State::new(m);
    let threads = if recut == Recut::EveryStep { 2 } else { 1 };
    let mut fast = Stepper::with_chunks(m, chunks, threads);
    fast.set_simd(simd);
    let mut moves = 0;
    let mut reference = ReferenceSim::from_model(m);
    let dt = 0.5 * dlsm::sim::critical_time_step(&built);
    let mut rep = StepReport::default();
    let mut damaged = false;
    let mut fading = 0;
    let mut closed = 0;
    for n in 0..steps {
        // A fast ramp so that bonds soften and break within the comparison.
        let p = StepParams {
            dt,
            rate: 200.0 * (n as f64 / steps as f64),
            alpha: 0.6,
            // Skipping the state energies on most steps, as a run does, must not move a bit.
            state_energies: n % 3 == 0,
        };
        fast.step(m, &mut st, p, &mut rep);
        let sums = reference.step(p);
        assert_sums_close(&rep, &sums, n);
        fading = fading.max(st.custom.len());
        closed = closed.max(closed_bonds(&reference));
        if recut == Recut::EveryStep {
            // Times that single out a different chunk as the slow one from step to step.
            let busy: Vec<f64> = (0..chunks)
                .map(|c| 1.0 + ((7 * n + 3 * c * c) % 11) as f64)
                .collect();
            let before = fast.chunk_rows().to_vec();
            fast.recut(&busy);
            assert_eq!(fast.chunks(), chunks);
            moves += usize::from(fast.chunk_rows() != before);
        }
    }
    if recut == Recut::EveryStep {
        assert!(
            moves > steps / 4,
            "the rows moved between chunks {moves} times"
        );
    }
    for (k, &s) in reference.site.iter().enumerate() {
        assert_eq!(
            st.ux[s].to_bits(),
            reference.u[k][0].to_bits(),
            "ux of particle {k}"
        );
        assert_eq!(
            st.uy[s].to_bits(),
            reference.u[k][1].to_bits(),
            "uy of particle {k}"
        );
        assert_eq!(
            st.vx[s].to_bits(),
            reference.v[k][0].to_bits(),
            "vx of particle {k}"
        );
    }
    let lat = &m.lattice;
    for (b, &(i, j, k)) in reference.bonds.iter().enumerate() {
        let _ = j;
        let s = reference.site[i];
        assert_eq!(
            st.damage[lat.bond_index(s, k)],
            reference.damage[b],
            "damage of bond {b}"
        );
        damaged |= reference.damage[b] > 0.0;
    }
    assert!(damaged, "the comparison should include damage");
    Seen { fading, closed }
}

/// What a comparison went through: the most sites with fading cluster members, and the most
/// damaged bonds in compression (crack closure's contact), at any step.
struct Seen {
    fading: usize,
    closed: usize,
}

/// Damaged bonds of the reference whose normal deformation is compressive: with crack closure
/// (the default) they carry the intact normal force, on the full law's path of the kernel.
fn closed_bonds(r: &ReferenceSim) -> usize {
    r.bonds
        .iter()
        .enumerate()
        .filter(|&(b, &(i, j, k))| {
            let n = dlsm::lattice::DIRS[k];
            let du = [r.u[j][0] - r.u[i][0], r.u[j][1] - r.u[i][1]];
            r.damage[b] > 0.0 && du[0] * n[0] + du[1] * n[1] < 0.0
        })
        .count()
}

#[test]
fn fast_kernel_matches_the_reference_step_on_a_weibull_beam() {
    let fading = compare_with_reference(
        json!({"scenario": {"kind": "three_point_bending", "length_mm": 200, "span_mm": 160, "depth_mm": 60, "notch_depth_mm": 20},
               "particle_size_mm": 4, "heterogeneity": {"weibull_m": 3.0}}),
        3000,
        3,
    )
    .fading;
    // The kept weights of fading clusters are what the reference recomputes every step.
    assert!(
        fading > 0,
        "the comparison should include fading cluster members"
    );
}

#[test]
fn fast_kernel_matches_the_reference_step_with_aggregates_shear_damage_and_a_brittle_law() {
    compare_with_reference(
        json!({"scenario": {"kind": "three_point_bending", "length_mm": 200, "span_mm": 160, "depth_mm": 60, "notch_depth_mm": 20},
               "particle_size_mm": 2, "law": {"kind": "brittle", "u_ultimate_mm": 4e-4, "u_shear_ultimate_mm": 8e-4},
               "heterogeneity": {"aggregates": {"diameter_mm": 8, "area_fraction": 0.4}}}),
        1500,
        2,
    );
}

#[test]
fn fast_kernel_matches_the_reference_step_on_a_lining_in_rock() {
    let seen = compare_with_reference(
        json!({"scenario": {"kind": "lining_in_rock", "boundary": "far_field", "block_size_mm": 9000, "inner_radius_mm": 1950, "lambda": 0.5},
               "material": {"grade": "C60"}, "particle_size_mm": 150,
               "law": {"kind": "quasi_brittle", "shear_damage": true}}),
        2000,
        2,
    );
    assert!(
        seen.fading > 0,
        "the comparison should include fading cluster members"
    );
    assert!(
        seen.closed > 0,
        "the comparison should include closed cracks (damaged bonds in compression)"
    );
}

/// A ring fills a small part of its lattice's box: the step sweeps only the rows' windows that
/// hold particles (`kernel/spans.rs`), and gives the reference's bits all the same, with the
/// published shear force as with the variational one.
#[test]
fn fast_kernel_sweeping_only_the_ring_matches_the_reference_step_on_a_lining_load_test() {
    for shear_force in ["variational", "published"] {
        let spec = json!({"scenario": {"kind": "lining_test", "load_velocity_mm_s": 5.0},
                          "material": {"grade": "C60"}, "particle_size_mm": 100,
                          "heterogeneity": {"weibull_m": 4.0},
                          "solver": {"shear_force": shear_force}});
        let built = build(&common::spec(spec.clone()).filled()).unwrap();
        let swept = Stepper::new(&built.model, 1).swept_sites();
        let sites = built.model.lattice.sites();
        assert!(
            swept * 2 < sites,
            "the sweep should skip the hole and the corners: {swept} of {sites} sites"
        );
        compare_with_reference(spec, 3000, 3);
    }
}

/// The paper's published shear force and linear kinematics stay selectable, and their fast path
/// (one fused sweep) matches the reference too.
#[test]
fn fast_kernel_matches_the_reference_step_with_the_published_shear_force_and_linear_kinematics() {
    compare_with_reference(
        json!({"scenario": {"kind": "three_point_bending", "length_mm": 200, "span_mm": 160, "depth_mm": 60, "notch_depth_mm": 20},
               "particle_size_mm": 4, "heterogeneity": {"weibull_m": 3.0},
               "solver": {"shear_force": "published", "bond_kinematics": "linear"}}),
        3000,
        3,
    );
}

/// A shallow notched Weibull beam (40 mm deep at D = 4 mm: about a dozen rows, so that a chunk per
/// row and re-cut chunks are quick to compare with the reference).
fn shallow_beam(shear_force: &str) -> serde_json::Value {
    json!({"scenario": {"kind": "three_point_bending", "length_mm": 200, "span_mm": 160, "depth_mm": 40, "notch_depth_mm": 12},
           "particle_size_mm": 4, "heterogeneity": {"weibull_m": 3.0},
           "solver": {"shear_force": shear_force}})
}

/// Threads share out the rows by the time each chunk took (`Stepper::rebalance`): re-cutting the
/// chunks after every step, on two threads, still gives the reference's bits.
#[test]
fn re_cutting_the_chunks_between_steps_gives_the_reference_bits() {
    for shear_force in ["variational", "published"] {
        let spec = shallow_beam(shear_force);
        compare_build_with_reference(spec, 1500, 3, Simd::best(), Recut::EveryStep);
    }
}

/// Each chunk moves its rows in place and reads the rows next to it from copies taken before the
/// step: with a chunk per row, every row's neighbours are someone else's, and the displacements,
/// velocities and damage are still the reference's bits (the variational sweep reads three rows
/// past its own, the published two).
#[test]
fn moving_rows_in_place_gives_the_reference_bits_with_a_chunk_per_row() {
    for shear_force in ["variational", "published"] {
        let spec = shallow_beam(shear_force);
        let built = build(&common::spec(spec.clone()).filled()).unwrap();
        let real_rows = built.model.lattice.ny - 2;
        assert_eq!(
            Stepper::with_chunks(&built.model, real_rows, 1).chunks(),
            real_rows,
            "one chunk per row"
        );
        compare_with_reference(spec, 1500, real_rows);
    }
}
