//! `dlsm validate [--quick] --out DIR`: reruns the paper's studies from the specs in
//! `validation/{quick,full}/<study>/*.json`, draws a plot per study (PNG and SVG), writes the
//! curves as CSV and a `report.md` with every check's expected value, measured value, tolerance
//! and verdict. Exits non-zero when a check fails.

use anyhow::{bail, Context, Result};
use clap::Args;
use dlsm::frame::Snapshot;
use dlsm::sim::{Curve, Summary};
use dlsm::{Limits, Simulation, Spec};
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

pub mod plot;
mod studies;

#[derive(Args)]
pub struct ValidateArgs {
    /// Run the reduced studies (coarser lattices, fewer cases): a few minutes on two cores.
    #[arg(long)]
    pub quick: bool,
    /// Output directory: report.md, one folder per study with plots (PNG, SVG) and curves (CSV).
    #[arg(long, default_value = "out/validate")]
    pub out: PathBuf,
    /// The folder holding `quick/` and `full/` spec folders (default: `validation` in the current
    /// directory, else the repository's own).
    #[arg(long)]
    pub specs: Option<PathBuf>,
    /// Only these studies (comma-separated numbers, e.g. `1,4,9`).
    #[arg(long)]
    pub only: Option<String>,
    /// Parallel runs (0 = all cores). Each run is single-threaded, so results do not depend on it.
    #[arg(long, default_value_t = 0)]
    pub jobs: usize,
}

/// The verdict of one check.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    Pass,
    Fail,
    /// Measured and reported, not asserted (e.g. a paper value the model does not reproduce).
    Reported,
}

#[derive(Clone, Debug)]
pub struct Check {
    pub name: String,
    pub expected: String,
    pub measured: String,
    pub tolerance: String,
    pub verdict: Verdict,
    /// Asserted by `--quick` too (the qualitative results); otherwise a failure there is
    /// shown as "FAIL (not asserted in --quick)" and does not change the exit code.
    pub in_quick: bool,
}

impl Check {
    pub fn new(
        name: impl Into<String>,
        expected: impl Into<String>,
        measured: impl Into<String>,
        tolerance: impl Into<String>,
        pass: bool,
    ) -> Check {
        Check {
            name: name.into(),
            expected: expected.into(),
            measured: measured.into(),
            tolerance: tolerance.into(),
            verdict: if pass { Verdict::Pass } else { Verdict::Fail },
            in_quick: true,
        }
    }
    /// Asserted by the full run only (a coarse quick lattice is not expected to meet it).
    pub fn full_only(mut self) -> Check {
        self.in_quick = false;
        self
    }
    pub fn reported(
        name: impl Into<String>,
        expected: impl Into<String>,
        measured: impl Into<String>,
    ) -> Check {
        Check {
            name: name.into(),
            expected: expected.into(),
            measured: measured.into(),
            tolerance: "—".into(),
            verdict: Verdict::Reported,
            in_quick: true,
        }
    }
}

/// What a study hands to the report.
#[derive(Default)]
pub struct StudyOut {
    pub title: String,
    /// Markdown paragraphs and tables.
    pub text: Vec<String>,
    /// Plot stems relative to the output directory (each has .png and .svg).
    pub plots: Vec<String>,
    pub csvs: Vec<String>,
    pub checks: Vec<Check>,
}

/// One finished run of a spec.
pub struct RunResult {
    pub name: String,
    pub spec: Spec,
    pub summary: Summary,
    pub curve: Curve,
    pub wall_s: f64,
    /// Final damage picture (linings only).
    pub damage: Option<plot::Damage>,
}

/// A study's specs, by case name (sorted).
pub type Cases = BTreeMap<String, Spec>;

fn specs_root(arg: &Option<PathBuf>) -> PathBuf {
    if let Some(p) = arg {
        return p.clone();
    }
    let here = PathBuf::from("validation");
    if here.join("quick").is_dir() {
        return here;
    }
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../validation")
}

fn load_cases(dir: &Path) -> Result<Cases> {
    let mut out = Cases::new();
    if !dir.is_dir() {
        return Ok(out);
    }
    let mut entries: Vec<PathBuf> = fs::read_dir(dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    entries.sort();
    for p in entries {
        let name = p.file_stem().unwrap().to_string_lossy().to_string();
        let spec = crate::read_spec(&p)?;
        spec.validate(&Limits::default())
            .map_err(|e| anyhow::anyhow!("invalid spec {}:\n{e}", p.display()))?;
        out.insert(name, spec);
    }
    Ok(out)
}

fn damage_picture(sim: &Simulation, name: &str) -> plot::Damage {
    let g = sim.bond_graph();
    let snap: Snapshot = sim.snapshot();
    let mm = |p: usize| (g.x[p] * 1e3, g.y[p] * 1e3);
    // The lining is material 0 in both lining scenarios; the rock (if any) is not drawn.
    let outline: Vec<(f64, f64)> = (0..g.particles())
        .filter(|&p| g.material[p] == 0)
        .map(mm)
        .collect();
    let mut bonds = Vec::new();
    for e in 0..g.bonds() {
        let q = snap.damage.get(e).copied().unwrap_or(0);
        if q >= 128 {
            let (a, b) = (g.a[e] as usize, g.b[e] as usize);
            bonds.push((mm(a), mm(b), q as f64 / 255.0));
        }
    }
    plot::Damage {
        title: format!("{name}: bonds with damage ≥ 0.5 at the end"),
        outline,
        bonds,
    }
}

fn run_one(name: &str, spec: &Spec, picture: bool) -> Result<RunResult> {
    let start = Instant::now();
    let mut sim = Simulation::new(spec, &Limits::default(), 1)
        .map_err(|e| anyhow::anyhow!("invalid spec {name}:\n{e}"))?;
    while sim.is_running() {
        sim.advance(20_000);
        sim.take_frames();
    }
    let mut summary = sim.summary();
    summary.wall_seconds = start.elapsed().as_secs_f64();
    let damage = picture.then(|| damage_picture(&sim, name));
    Ok(RunResult {
        name: name.into(),
        spec: sim.spec.clone(),
        summary,
        curve: sim.curve().clone(),
        wall_s: start.elapsed().as_secs_f64(),
        damage,
    })
}

/// Runs every (study, case) in parallel, longest-looking first; progress on stderr.
fn run_all(
    jobs: &[(String, String, Spec)],
    threads: usize,
) -> Result<BTreeMap<String, BTreeMap<String, RunResult>>> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .context("thread pool")?;
    let mut order: Vec<usize> = (0..jobs.len()).collect();
    // Linings and fine lattices first, so the long runs do not end up alone at the end.
    let cost = |s: &Spec| -> f64 {
        let lining = matches!(
            s.scenario,
            dlsm::spec::ScenarioSpec::LiningTest(_) | dlsm::spec::ScenarioSpec::LiningInRock(_)
        );
        s.estimated_sites() / s.particle_size_mm * if lining { 50.0 } else { 1.0 }
    };
    order.sort_by(|&a, &b| cost(&jobs[b].2).total_cmp(&cost(&jobs[a].2)));
    let done = AtomicUsize::new(0);
    let n = jobs.len();
    let t0 = Instant::now();
    let results: Vec<Result<(usize, RunResult)>> = pool.install(|| {
        order
            .par_iter()
            .with_max_len(1)
            .map(|&i| {
                let (study, case, spec) = &jobs[i];
                eprintln!(
                    "[{:>6.1} s] start  {study}/{case} (D = {} mm)",
                    t0.elapsed().as_secs_f64(),
                    spec.particle_size_mm
                );
                let picture = study.starts_with("9-") || study.starts_with("10-");
                let r = run_one(case, spec, picture)?;
                let k = done.fetch_add(1, Ordering::SeqCst) + 1;
                eprintln!(
                    "[{:>6.1} s] done   {study}/{case} ({k}/{n}): {} after {} steps in {:.1} s, peak {:.4} kN",
                    t0.elapsed().as_secs_f64(),
                    r.summary.stop_reason,
                    r.summary.steps,
                    r.wall_s,
                    r.summary.peak_load_kN
                );
                Ok((i, r))
            })
            .collect()
    });
    let mut out: BTreeMap<String, BTreeMap<String, RunResult>> = BTreeMap::new();
    for r in results {
        let (i, r) = r?;
        out.entry(jobs[i].0.clone())
            .or_default()
            .insert(jobs[i].1.clone(), r);
    }
    Ok(out)
}

fn verdict_word(v: Verdict) -> &'static str {
    match v {
        Verdict::Pass => "PASS",
        Verdict::Fail => "FAIL",
        Verdict::Reported => "reported",
    }
}

/// What a check counts as in this mode.
fn effective(c: &Check, quick: bool) -> (Verdict, &'static str) {
    match c.verdict {
        Verdict::Fail if quick && !c.in_quick => {
            (Verdict::Reported, "FAIL (not asserted in --quick)")
        }
        v => (v, verdict_word(v)),
    }
}

fn cell(s: &str) -> String {
    s.replace('|', "\\|").replace('\n', " ")
}

pub fn validate(a: ValidateArgs) -> Result<()> {
    let t0 = Instant::now();
    let root = specs_root(&a.specs);
    let mode = if a.quick { "quick" } else { "full" };
    let only: Option<Vec<u32>> = a
        .only
        .as_ref()
        .map(|s| s.split(',').filter_map(|x| x.trim().parse().ok()).collect());
    let wanted = |n: u32| only.as_ref().is_none_or(|o| o.contains(&n));
    fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create the output directory {}", a.out.display()))?;
    eprintln!(
        "dlsm validate ({mode}): specs from {}, results in {}",
        root.join(mode).display(),
        a.out.display()
    );
    // Load every study's cases.
    let mut jobs: Vec<(String, String, Spec)> = Vec::new();
    for st in studies::STUDIES {
        if !wanted(st.number) || st.dir.is_empty() {
            continue;
        }
        let cases = load_cases(&root.join(mode).join(st.dir))?;
        if cases.is_empty() {
            bail!(
                "no specs for study {} in {}",
                st.number,
                root.join(mode).join(st.dir).display()
            );
        }
        for (name, spec) in cases {
            jobs.push((st.dir.to_string(), name, spec));
        }
    }
    eprintln!("{} runs to do", jobs.len());
    let mut results = run_all(&jobs, a.jobs)?;
    let runs_wall = t0.elapsed().as_secs_f64();

    // Analyse, plot and report.
    let mut report = String::new();
    let mut all: Vec<(u32, Check, &'static str)> = Vec::new();
    let mut sections = String::new();
    for st in studies::STUDIES {
        if !wanted(st.number) {
            continue;
        }
        eprintln!("study {}: {}", st.number, st.name);
        let dir = a.out.join(st.slug());
        fs::create_dir_all(&dir)?;
        let runs = results.remove(st.dir).unwrap_or_default();
        let ctx = studies::Ctx {
            out: &a.out,
            slug: st.slug(),
            quick: a.quick,
        };
        let so = (st.run)(&ctx, &runs)?;
        let _ = writeln!(sections, "\n## {}. {}\n", st.number, so.title);
        for t in &so.text {
            let _ = writeln!(sections, "{t}\n");
        }
        for p in &so.plots {
            let _ = writeln!(sections, "![{p}]({p}.png)\n\n([SVG]({p}.svg))\n");
        }
        if !so.csvs.is_empty() {
            let links: Vec<String> = so.csvs.iter().map(|c| format!("[{c}]({c})")).collect();
            let _ = writeln!(sections, "Curves: {}\n", links.join(", "));
        }
        if !runs.is_empty() {
            let _ = writeln!(
                sections,
                "| run | particles | steps | stop | wall (s) |\n|---|---|---|---|---|"
            );
            for r in runs.values() {
                let _ = writeln!(
                    sections,
                    "| {} | {} | {} | {} | {:.1} |",
                    r.name, r.summary.particles, r.summary.steps, r.summary.stop_reason, r.wall_s
                );
            }
            sections.push('\n');
        }
        let _ = writeln!(
            sections,
            "| check | expected | measured | tolerance | result |\n|---|---|---|---|---|"
        );
        for c in &so.checks {
            let (v, word) = effective(c, a.quick);
            let _ = writeln!(
                sections,
                "| {} | {} | {} | {} | **{word}** |",
                cell(&c.name),
                cell(&c.expected),
                cell(&c.measured),
                cell(&c.tolerance),
            );
            let mut c = c.clone();
            c.verdict = v;
            all.push((st.number, c, word));
        }
    }
    let pass = all.iter().filter(|c| c.1.verdict == Verdict::Pass).count();
    let fail = all.iter().filter(|c| c.1.verdict == Verdict::Fail).count();
    let reported = all.len() - pass - fail;
    let _ = writeln!(
        report,
        "# DLSM Lab validation report ({mode})\n\n\
         Generated by `dlsm validate{}` from the specs in `validation/{mode}/` \
         (each runnable with `dlsm run`). Paper: Li, Zhao & Lian; corrected equations: docs/equations.md; \
         modelling decisions: docs/model.md. Every load is the support reaction.\n\n\
         **{pass} passed, {fail} failed**, {reported} reported but not asserted (paper values the \
         model is compared with but not asserted to match{}). {} runs in {:.0} s wall, \
         report in {:.0} s total.\n",
        if a.quick { " --quick" } else { "" },
        if a.quick {
            ", and checks that only the full run asserts"
        } else {
            ""
        },
        jobs.len(),
        runs_wall,
        t0.elapsed().as_secs_f64()
    );
    let _ = writeln!(report, "| study | check | result |\n|---|---|---|");
    for (n, c, word) in &all {
        let _ = writeln!(report, "| {n} | {} | {word} |", cell(&c.name));
    }
    report.push_str(&sections);
    fs::write(a.out.join("report.md"), &report)?;
    eprintln!(
        "{pass} passed, {fail} failed, {reported} reported; {:.0} s -> {}",
        t0.elapsed().as_secs_f64(),
        a.out.join("report.md").display()
    );
    for (n, c, _) in &all {
        if c.verdict == Verdict::Fail {
            eprintln!(
                "FAIL study {n}: {}: expected {}, measured {} ({})",
                c.name, c.expected, c.measured, c.tolerance
            );
        }
    }
    if fail > 0 {
        bail!(
            "{fail} validation checks failed (see {})",
            a.out.join("report.md").display()
        );
    }
    Ok(())
}
