//! `dlsm`: run a spec, print micro-parameters, benchmark the step.

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand, ValueEnum};
use dlsm::params::ParamsQuery;
use dlsm::{Limits, Simulation, Spec};
use indicatif::{ProgressBar, ProgressStyle};
use std::fs;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

mod bench;
mod calibrate;
mod serve;
mod validate;

#[derive(Parser)]
#[command(
    name = "dlsm",
    version,
    about = "DLSM Lab: quasi-brittle crack propagation in concrete with the distinct lattice spring model"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run a spec and write summary.json, curves.csv, spec.json (and a ParaView series with --vtk).
    Run {
        /// The JSON spec (see README.md); `-` reads standard input.
        spec: PathBuf,
        /// Output directory (created if missing).
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Write a ParaView series (.vtp per frame and a .pvd).
        #[arg(long)]
        vtk: bool,
        /// Worker threads (0 = all cores); the results do not depend on it.
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// No progress bar.
        #[arg(long, short)]
        quiet: bool,
    },
    /// Check a spec and print it with every default filled in.
    Check { spec: PathBuf },
    /// Print an example spec for a scenario.
    Example {
        #[arg(value_enum)]
        scenario: ScenarioName,
    },
    /// Micro-parameters of the quasi-brittle law and spring stiffness (corrected Eqs. 27–35).
    Params {
        #[arg(long, default_value = "C20")]
        grade: String,
        #[arg(long, default_value_t = 10.0)]
        particle_size_mm: f64,
        #[arg(long, default_value_t = 1.5)]
        theta: f64,
        #[arg(long, default_value_t = 0.5)]
        xi: f64,
        #[arg(long, default_value_t = 0.8)]
        gamma: f64,
        #[arg(long, value_enum, default_value_t = PlaneArg::Stress)]
        plane: PlaneArg,
        /// Out-of-plane thickness Δ for k_n, k_s (mm).
        #[arg(long, default_value_t = 100.0)]
        thickness_mm: f64,
        #[arg(long)]
        json: bool,
    },
    /// Time the full step (bond-steps per second), or the C20 beam end to end with --beam.
    Bench(bench::BenchArgs),
    /// Run the job server: the HTTP API, websocket streams and the web UI.
    Serve(serve::ServeArgs),
    /// Take jobs from a shared PostgreSQL job store (scale-out for `dlsm serve --db postgres://…`).
    Worker(serve::WorkerArgs),
    /// Rerun the paper's studies (validation/): plots, curves and report.md; non-zero exit if a check fails.
    Validate(validate::ValidateArgs),
    /// Find ϑ and ξ so that a beam spec hits a target peak load and CMOD at peak.
    Calibrate(calibrate::CalibrateArgs),
}

#[derive(Clone, Copy, ValueEnum)]
enum PlaneArg {
    Stress,
    Strain,
}

#[derive(Clone, Copy, ValueEnum)]
enum ScenarioName {
    Uniaxial,
    ThreePointBending,
    LiningTest,
    LiningInRock,
}

fn main() {
    let cli = Cli::parse();
    let r = match cli.cmd {
        Cmd::Run {
            spec,
            out,
            vtk,
            threads,
            quiet,
        } => run(&spec, &out, vtk, threads, quiet),
        Cmd::Check { spec } => check(&spec),
        Cmd::Example { scenario } => {
            println!("{}", example(scenario));
            Ok(())
        }
        Cmd::Params {
            grade,
            particle_size_mm,
            theta,
            xi,
            gamma,
            plane,
            thickness_mm,
            json,
        } => params(
            &grade,
            particle_size_mm,
            theta,
            xi,
            gamma,
            plane,
            thickness_mm,
            json,
        ),
        Cmd::Bench(a) => bench::bench(a),
        Cmd::Serve(a) => serve::serve(a),
        Cmd::Worker(a) => serve::worker(a),
        Cmd::Validate(a) => validate::validate(a),
        Cmd::Calibrate(a) => calibrate::calibrate(a),
    };
    if let Err(e) = r {
        eprintln!("error: {e:#}");
        std::process::exit(2);
    }
}

pub fn read_spec(path: &Path) -> Result<Spec> {
    let text = if path.as_os_str() == "-" {
        let mut s = String::new();
        std::io::Read::read_to_string(&mut std::io::stdin(), &mut s)?;
        s
    } else {
        fs::read_to_string(path)
            .with_context(|| format!("cannot read the spec file {}", path.display()))?
    };
    Spec::from_json(&text).map_err(|e| anyhow::anyhow!("invalid spec {}:\n{e}", path.display()))
}

fn check(path: &Path) -> Result<()> {
    let spec = read_spec(path)?;
    spec.validate(&Limits::default())
        .map_err(|e| anyhow::anyhow!("invalid spec:\n{e}"))?;
    println!("{}", serde_json::to_string_pretty(&spec.filled())?);
    Ok(())
}

fn example(s: ScenarioName) -> String {
    let text = match s {
        ScenarioName::Uniaxial => {
            // Notched: an un-notched block cracks along a loaded face (docs/model.md, "The uniaxial test").
            r#"{"scenario": {"kind": "uniaxial", "notch_depth_mm": 10}, "material": {"grade": "C20"}, "particle_size_mm": 5}"#
        }
        ScenarioName::ThreePointBending => {
            r#"{"scenario": {"kind": "three_point_bending", "length_mm": 500, "depth_mm": 100, "span_mm": 400, "notch_depth_mm": 40, "thickness_mm": 100, "load_velocity_mm_s": 1.0}, "material": {"grade": "C20"}, "particle_size_mm": 5.0, "law": {"kind": "quasi_brittle", "theta": 1.5, "xi": 0.5, "gamma": 0.8}, "heterogeneity": {"weibull_m": 6.0}, "plane": "stress", "seed": 1, "stop": {"cmod_mm": 0.3}}"#
        }
        ScenarioName::LiningTest => {
            r#"{"scenario": {"kind": "lining_test"}, "material": {"grade": "C60"}, "particle_size_mm": 50}"#
        }
        ScenarioName::LiningInRock => {
            r#"{"scenario": {"kind": "lining_in_rock", "lambda": 1.0}, "material": {"grade": "C60"}, "particle_size_mm": 100}"#
        }
    };
    let spec: Spec = serde_json::from_str(text).expect("example spec parses");
    serde_json::to_string_pretty(&spec).unwrap()
}

#[allow(clippy::too_many_arguments)]
fn params(
    grade: &str,
    d_mm: f64,
    theta: f64,
    xi: f64,
    gamma: f64,
    plane: PlaneArg,
    thickness_mm: f64,
    json: bool,
) -> Result<()> {
    let plane = match plane {
        PlaneArg::Stress => "stress",
        PlaneArg::Strain => "strain",
    };
    let q = ParamsQuery {
        grade,
        particle_size_mm: d_mm,
        theta,
        xi,
        gamma,
        plane,
        thickness_mm,
    };
    // The core names fields; here they are flags.
    let p = q.report().map_err(|e| {
        let lines: Vec<String> = e
            .errors
            .iter()
            .map(|f| format!("--{}: {}", f.field.replace('_', "-"), f.message))
            .collect();
        anyhow::anyhow!(lines.join("\n"))
    })?;
    if json {
        println!("{}", serde_json::to_string(&p)?);
    } else {
        println!("grade            {}", p.grade);
        println!("particle_size_mm {d_mm}");
        println!("u_ultimate_mm    {:.6}", p.u_ultimate_mm);
        println!("delta1           {:.6}", p.delta1);
        println!("delta2           {:.6}", p.delta2);
        println!("k_n_N_m          {:.6e}", p.k_n_N_m);
        println!("k_s_N_m          {:.6e}", p.k_s_N_m);
    }
    Ok(())
}

fn run(spec_path: &Path, out: &Path, vtk: bool, threads: usize, quiet: bool) -> Result<()> {
    let spec = read_spec(spec_path)?;
    let start = Instant::now();
    let mut sim = Simulation::new(&spec, &Limits::default(), threads)
        .map_err(|e| anyhow::anyhow!("invalid spec:\n{e}"))?;
    fs::create_dir_all(out)
        .with_context(|| format!("cannot create the output directory {}", out.display()))?;
    fs::write(
        out.join("spec.json"),
        serde_json::to_string_pretty(&sim.spec)?,
    )?;
    let vtk_dir = out.join("vtk");
    let graph = vtk.then(|| sim.bond_graph());
    if vtk {
        fs::create_dir_all(&vtk_dir)?;
    }
    let mut vtk_frames: Vec<(f64, String)> = Vec::new();
    let mut bar: Option<ProgressBar> = None;
    while sim.is_running() {
        sim.advance(2_000);
        if vtk {
            for snap in sim.take_frames() {
                let name = format!("frame_{:06}.vtp", vtk_frames.len());
                let mut w = BufWriter::new(fs::File::create(vtk_dir.join(&name))?);
                dlsm::export::write_vtp(&mut w, graph.as_ref().expect("built with vtk"), &snap)?;
                w.flush()?;
                vtk_frames.push((snap.time_s, name));
            }
        } else {
            sim.take_frames();
        }
        if !quiet && bar.is_none() && start.elapsed() > Duration::from_secs(1) {
            let b = ProgressBar::new(1000);
            b.set_style(
                ProgressStyle::with_template(
                    "{spinner} [{elapsed_precise}] {bar:40} {percent:>3}% eta {eta} {msg}",
                )
                .unwrap(),
            );
            bar = Some(b);
        }
        if let Some(b) = &bar {
            b.set_position((sim.progress() * 1000.0) as u64);
            b.set_message(format!("step {}", sim.step()));
        }
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    if vtk {
        let mut w = BufWriter::new(fs::File::create(out.join("frames.pvd"))?);
        let entries: Vec<(f64, String)> = vtk_frames
            .iter()
            .map(|(t, n)| (*t, format!("vtk/{n}")))
            .collect();
        dlsm::export::write_pvd(&mut w, &entries)?;
    }
    let mut summary = sim.summary();
    summary.wall_seconds = start.elapsed().as_secs_f64();
    fs::write(
        out.join("summary.json"),
        serde_json::to_string_pretty(&summary)?,
    )?;
    fs::write(out.join("curves.csv"), sim.curve().to_csv())?;
    if !quiet {
        eprintln!(
            "{}: {} after {} steps in {:.1} s; peak load {:.4} kN, {} broken bonds -> {}",
            summary.scenario,
            summary.stop_reason,
            summary.steps,
            summary.wall_seconds,
            summary.peak_load_kN,
            summary.broken_bonds,
            out.display()
        );
    }
    if let Some(e) = &summary.error {
        bail!("the run failed: {e}");
    }
    Ok(())
}
