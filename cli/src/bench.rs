//! `dlsm bench`: figures for docs/performance.md.

use anyhow::Result;
use clap::Args;
use dlsm::bench::BenchCase;
use dlsm::kernel::Simd;
use dlsm::{Limits, Simulation, Spec};
use std::time::Instant;

#[derive(Args)]
pub struct BenchArgs {
    /// Approximate number of bonds of the rectangular lattice.
    #[arg(long, default_value_t = 1_000_000)]
    bonds: usize,
    /// Timed steps (after a warm-up of a quarter as many).
    #[arg(long, default_value_t = 200)]
    steps: u64,
    /// Time this many rounds of `--steps` steps one after another and report their median (and
    /// each round): on a shared machine one round can be off by a third.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=1000))]
    rounds: u32,
    /// Worker threads (0 = all cores).
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// Print JSON.
    #[arg(long)]
    json: bool,
    /// Build of the vectorised passes to time: portable, avx2 or avx512 (default: the widest
    /// this CPU has; a wider one than it has falls back).
    #[arg(long, value_parser = ["portable", "avx2", "avx512"])]
    simd: Option<String>,
    /// Shear-spring force: variational (the default, two sweeps per step) or published (the
    /// paper's, one fused sweep).
    #[arg(long, default_value = "variational", value_parser = ["variational", "published"])]
    shear_force: String,
    /// Bond kinematics: second-order (the default) or linear (the paper's Eq. 13). With
    /// `--shear-force published --bond-kinematics linear --cluster-fade-width 0` the step is
    /// exactly the model of docs/equations.md.
    #[arg(long, default_value = "second-order", value_parser = ["second-order", "linear"])]
    bond_kinematics: String,
    /// Width of the damage band over which a bond fades out of its ends' clusters (0 = a sharp
    /// exit).
    #[arg(long, default_value_t = dlsm::spec::SolverSpec::default().cluster_fade_width)]
    cluster_fade_width: f64,
    /// Time a spec's own run instead (`--steps` steps at most, with its probes, loading and
    /// stops), e.g. a lining: `--spec validation/quick/9-linings/lining_test_C60.json --steps
    /// 30000`.
    #[arg(long, value_name = "SPEC.json", conflicts_with = "beam")]
    spec: Option<std::path::PathBuf>,
    /// Time the C20 beam (D = 2 mm, ϑ = 1.5, ξ = 0.5) to CMOD = 0.3 mm end to end instead.
    #[arg(long)]
    beam: bool,
    /// Beam mode: loading control (adaptive, constant or static).
    #[arg(long, default_value = "adaptive")]
    control: String,
    /// Beam mode: particle size (mm).
    #[arg(long, default_value_t = 2.0)]
    particle_size_mm: f64,
    /// Lattice of the block: regular (the row kernel) or irregular (random nodes, Delaunay
    /// bonds, the bond-list kernel of src/irregular/step.rs).
    #[arg(long, default_value = "regular", value_parser = ["regular", "irregular"], conflicts_with_all = ["spec", "beam"])]
    lattice: String,
    /// Irregular lattice: the DLSM's springs and multi-body shear (dlsm, src/irregular/step.rs)
    /// or the candidate mechanics, vector springs and a Voronoi volumetric term (volumetric,
    /// src/irregular/volumetric.rs).
    #[arg(long, default_value = "dlsm", value_parser = ["dlsm", "volumetric"])]
    mechanics: String,
}

pub fn bench(a: BenchArgs) -> Result<()> {
    if a.beam {
        return beam(&a);
    }
    if let Some(path) = &a.spec {
        return spec_run(&a, path);
    }
    if a.lattice == "irregular" {
        return irregular(&a);
    }
    let shear_force = match a.shear_force.as_str() {
        "published" => dlsm::spec::ShearForce::Published,
        _ => dlsm::spec::ShearForce::Variational,
    };
    let bond_kinematics = match a.bond_kinematics.as_str() {
        "linear" => dlsm::spec::BondKinematics::Linear,
        _ => dlsm::spec::BondKinematics::SecondOrder,
    };
    let mut case = BenchCase::with_solver(
        a.bonds,
        a.threads,
        shear_force,
        bond_kinematics,
        a.cluster_fade_width,
    )
    .map_err(|e| anyhow::anyhow!(e))?;
    case.stepper.set_simd(match a.simd.as_deref() {
        Some("portable") => Simd::Portable,
        Some("avx2") => Simd::Avx2,
        _ => Simd::Avx512,
    });
    let bonds = case.bonds();
    let (secs, rates) = timed_rounds(&a, bonds, |steps| case.run(steps));
    let rate_of = |secs: f64| bonds as f64 * a.steps as f64 / secs;
    let (model, st, stepper, rep) = (&case.built.model, &case.state, &case.stepper, &case.report);
    let lat = &model.lattice;
    let particles = lat.count_particles();
    let (ss, sb) = st.bytes();
    let (ms, mb) = model.static_bytes();
    let sites = lat.sites();
    let bytes_per_bond = (sb + mb) as f64 / bonds as f64;
    let bytes_per_particle = (ss + ms + stepper.bytes()) as f64 / particles as f64;
    let rate = rate_of(secs);
    let threads = dlsm::workers::resolve_threads(a.threads);
    let out = serde_json::json!({
        "bond_steps_per_s": rate, "bonds": bonds, "particles": particles, "sites": sites,
        "threads": threads, "chunks": stepper.chunks(), "simd": stepper.simd().name(), "steps": a.steps, "seconds": secs,
        "rounds": a.rounds, "round_bond_steps_per_s": rates,
        "bytes_per_bond": bytes_per_bond, "bytes_per_particle": bytes_per_particle,
        "bonds_broken_last_step": rep.events.iter().filter(|e| e.broke).count(),
        "fading_sites": st.custom.len(),
        "shear_force": a.shear_force, "bond_kinematics": a.bond_kinematics,
        "cluster_fade_width": a.cluster_fade_width,
    });
    if a.json {
        println!("{out}");
    } else {
        println!("bond_steps_per_s   {rate:.3e}");
        println!("bonds              {bonds}");
        println!("particles          {particles}");
        println!("threads            {threads} ({} chunks)", stepper.chunks());
        println!("simd               {}", stepper.simd().name());
        println!(
            "model              {} shear force, {} kinematics, cluster fade width {}",
            a.shear_force, a.bond_kinematics, a.cluster_fade_width
        );
        println!("bytes_per_bond     {bytes_per_bond:.1}");
        println!("bytes_per_particle {bytes_per_particle:.1}");
        println!("seconds            {secs:.3} for {} steps", a.steps);
        if a.rounds > 1 {
            let each: Vec<String> = rates.iter().map(|r| format!("{r:.3e}")).collect();
            println!(
                "rounds             {} (median above): {}",
                a.rounds,
                each.join(" ")
            );
        }
        println!("fading_sites       {}", st.custom.len());
    }
    Ok(())
}

/// A warm-up of a quarter of `--steps`, then `--rounds` timed rounds of `--steps`: the median
/// round's seconds (the lower middle one of an even count: the faster) and each round's
/// bond-steps per second.
fn timed_rounds(a: &BenchArgs, bonds: usize, mut run: impl FnMut(u64)) -> (f64, Vec<f64>) {
    run((a.steps / 4).max(1));
    let mut round_secs = Vec::with_capacity(a.rounds as usize);
    for _ in 0..a.rounds {
        let t0 = Instant::now();
        run(a.steps);
        round_secs.push(t0.elapsed().as_secs_f64());
    }
    let rates = round_secs
        .iter()
        .map(|&s| bonds as f64 * a.steps as f64 / s)
        .collect();
    let mut sorted = round_secs;
    sorted.sort_by(f64::total_cmp);
    (sorted[(sorted.len() - 1) / 2], rates)
}

/// What the irregular benchmark reports of its case besides the rate.
struct IrregularFigures {
    nodes: usize,
    threads: usize,
    bytes_per_bond: f64,
}

fn irregular(a: &BenchArgs) -> Result<()> {
    let t0 = Instant::now();
    let err = |e: String| anyhow::anyhow!(e);
    let (bonds, (secs, rates), build_secs, fig) = if a.mechanics == "volumetric" {
        let mut case = dlsm::bench::VolumetricBenchCase::new(a.bonds, a.threads).map_err(err)?;
        let build_secs = t0.elapsed().as_secs_f64();
        let bonds = case.bonds();
        let fig = IrregularFigures {
            nodes: case.stepper.model.nodes(),
            threads: case.stepper.threads(),
            bytes_per_bond: case.stepper.bytes_per_bond(),
        };
        let timed = timed_rounds(a, bonds, |steps| case.run(steps));
        (bonds, timed, build_secs, fig)
    } else {
        let mut case = dlsm::bench::IrregularBenchCase::new(a.bonds, a.threads).map_err(err)?;
        let build_secs = t0.elapsed().as_secs_f64();
        let bonds = case.bonds();
        let fig = IrregularFigures {
            nodes: case.stepper.model.nodes(),
            threads: case.stepper.threads(),
            bytes_per_bond: case.stepper.model.bytes_per_bond(),
        };
        let timed = timed_rounds(a, bonds, |steps| case.run(steps));
        (bonds, timed, build_secs, fig)
    };
    let rate = bonds as f64 * a.steps as f64 / secs;
    let out = serde_json::json!({
        "lattice": "irregular", "mechanics": a.mechanics, "bond_steps_per_s": rate,
        "bonds": bonds, "nodes": fig.nodes,
        "threads": fig.threads, "steps": a.steps, "seconds": secs,
        "rounds": a.rounds, "round_bond_steps_per_s": rates,
        "bytes_per_bond": fig.bytes_per_bond, "build_seconds": build_secs,
    });
    if a.json {
        println!("{out}");
    } else {
        let what = if a.mechanics == "volumetric" {
            "vector springs and a volumetric node term"
        } else {
            "the DLSM's springs"
        };
        println!("lattice            irregular (bond list, {what})");
        println!("bond_steps_per_s   {rate:.3e}");
        println!("bonds              {bonds}");
        println!("nodes              {}", fig.nodes);
        println!("threads            {}", fig.threads);
        println!("bytes_per_bond     {:.1}", fig.bytes_per_bond);
        println!("seconds            {secs:.3} for {} steps", a.steps);
        println!("build_seconds      {build_secs:.2} (nodes, triangulation, springs, clusters)");
        if a.rounds > 1 {
            let each: Vec<String> = rates.iter().map(|r| format!("{r:.3e}")).collect();
            println!(
                "rounds             {} (median above): {}",
                a.rounds,
                each.join(" ")
            );
        }
    }
    Ok(())
}

fn beam(a: &BenchArgs) -> Result<()> {
    let spec: Spec = serde_json::from_value(serde_json::json!({
        "scenario": {"kind": "three_point_bending"},
        "material": {"grade": "C20"},
        "particle_size_mm": a.particle_size_mm,
        "law": {"kind": "quasi_brittle", "theta": 1.5, "xi": 0.5},
        "loading": {"control": a.control},
        "stop": {"cmod_mm": 0.3},
    }))?;
    let t0 = Instant::now();
    let mut sim = Simulation::new(&spec, &Limits::default(), a.threads)
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    sim.run();
    let secs = t0.elapsed().as_secs_f64();
    let s = sim.summary();
    let out = serde_json::json!({
        "control": a.control, "particle_size_mm": a.particle_size_mm, "threads": a.threads,
        "wall_seconds": secs, "steps": s.steps, "bonds": s.bonds,
        "peak_load_kN": s.peak_load_kN, "cmod_at_peak_mm": s.cmod_at_peak_mm,
        // Increments are not steps: a static run has no step rate.
        "bond_steps_per_s": s.static_solver.is_none().then(|| s.bonds as f64 * s.steps as f64 / secs),
        "load_gap_max": s.load_gap_max, "energy_balance_error": s.energy_balance_error,
        "stop_reason": s.stop_reason, "static_solver": s.static_solver,
    });
    if a.json {
        println!("{out}");
    } else {
        println!("{}", serde_json::to_string_pretty(&out)?);
    }
    Ok(())
}

fn spec_run(a: &BenchArgs, path: &std::path::Path) -> Result<()> {
    let spec = crate::read_spec(path)?;
    let mut sim = Simulation::new(&spec, &Limits::default(), a.threads)
        .map_err(|e| anyhow::anyhow!("invalid spec {}:\n{e}", path.display()))?;
    let t0 = Instant::now();
    let mut steps = 0;
    while sim.is_running() && steps < a.steps {
        steps += sim.advance((a.steps - steps).min(20_000));
        sim.take_frames();
    }
    let secs = t0.elapsed().as_secs_f64();
    let s = sim.summary();
    let out = serde_json::json!({
        "spec": path.display().to_string(), "threads": a.threads, "steps": steps,
        "seconds": secs, "bonds": s.bonds, "particles": s.particles, "sites": sim.regular().map_or(s.particles, |r| r.model.lattice.sites()),
        "swept_sites": sim.swept_sites(),
        "bond_steps_per_s": s.bonds as f64 * steps as f64 / secs,
        "steps_per_s": steps as f64 / secs,
    });
    if a.json {
        println!("{out}");
    } else {
        println!("{}", serde_json::to_string_pretty(&out)?);
    }
    Ok(())
}
