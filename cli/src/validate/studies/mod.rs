//! The ten studies: each turns its runs into plots, CSV files, text and checks.

mod beams;
mod elastic;
mod lattices;
mod linings;

use super::plot::{self, Chart, Series};
use super::{Check, RunResult, StudyOut};
use anyhow::Result;
use beams::{aggregates, brittle, grades, particle_size, weibull};
use dlsm::sim::Column;
use dlsm::spec::LawSpec;
use elastic::{bond_law, elasticity, tables};
use lattices::lattices;
use linings::linings;
use std::collections::BTreeMap;
use std::fs;
use std::path::Path;

pub struct Ctx<'a> {
    pub out: &'a Path,
    pub slug: String,
    pub quick: bool,
}

type Runs = BTreeMap<String, RunResult>;

pub struct Study {
    pub number: u32,
    pub name: &'static str,
    /// Spec folder under validation/{quick,full}/ ("" for studies without runs).
    pub dir: &'static str,
    pub run: fn(&Ctx, &Runs) -> Result<StudyOut>,
}

impl Study {
    pub fn slug(&self) -> String {
        if self.dir.is_empty() {
            match self.number {
                2 => "2-bond-law".into(),
                _ => "3-parameters".into(),
            }
        } else {
            self.dir.into()
        }
    }
}

pub const STUDIES: &[Study] = &[
    Study {
        number: 1,
        name: "elasticity",
        dir: "1-elasticity",
        run: elasticity,
    },
    Study {
        number: 2,
        name: "bond law (Fig. 3)",
        dir: "",
        run: bond_law,
    },
    Study {
        number: 3,
        name: "micro-parameters (Tables 2-4)",
        dir: "",
        run: tables,
    },
    Study {
        number: 4,
        name: "brittle law (Fig. 7)",
        dir: "4-brittle",
        run: brittle,
    },
    Study {
        number: 5,
        name: "aggregates (Fig. 9)",
        dir: "5-aggregates",
        run: aggregates,
    },
    Study {
        number: 6,
        name: "Weibull heterogeneity (Fig. 11)",
        dir: "6-weibull",
        run: weibull,
    },
    Study {
        number: 7,
        name: "quasi-brittle grades (Figs. 12-13)",
        dir: "7-grades",
        run: grades,
    },
    Study {
        number: 8,
        name: "particle-size objectivity",
        dir: "8-particle-size",
        run: particle_size,
    },
    Study {
        number: 9,
        name: "linings (Figs. 15-17)",
        dir: "9-linings",
        run: linings,
    },
    Study {
        number: 10,
        name: "regular and irregular lattices",
        dir: "10-lattices",
        run: lattices,
    },
];

// ---------------------------------------------------------------------------------------------
// Helpers

fn column(r: &RunResult, c: Column) -> Vec<f64> {
    r.curve.column(c).unwrap_or_default()
}

fn xy(r: &RunResult, x: Column, y: Column) -> Vec<(f64, f64)> {
    column(r, x).into_iter().zip(column(r, y)).collect()
}

/// Writes every run's curve as `<slug>/<case>.csv`; returns the paths relative to the report.
/// The opening of every study that has runs: its title, the runs' curves as CSV, and a line for
/// each run that failed.
fn run_study(ctx: &Ctx, runs: &Runs, title: &str) -> Result<StudyOut> {
    let mut so = StudyOut {
        title: title.into(),
        ..Default::default()
    };
    so.csvs = write_csvs(ctx, runs)?;
    failed_runs(runs, &mut so);
    Ok(so)
}

fn write_csvs(ctx: &Ctx, runs: &Runs) -> Result<Vec<String>> {
    let mut out = Vec::new();
    for r in runs.values() {
        let rel = format!("{}/{}.csv", ctx.slug, r.name);
        fs::write(ctx.out.join(&rel), r.curve.to_csv())?;
        out.push(rel);
    }
    Ok(out)
}

fn draw(ctx: &Ctx, so: &mut StudyOut, name: &str, chart: &Chart) -> Result<()> {
    let rel = format!("{}/{}", ctx.slug, name);
    plot::draw(chart, &ctx.out.join(&rel))?;
    so.plots.push(rel);
    Ok(())
}

/// Least-squares line y = a + b x and its R².
fn fit_line(x: &[f64], y: &[f64]) -> (f64, f64, f64) {
    let n = x.len() as f64;
    let mx = x.iter().sum::<f64>() / n;
    let my = y.iter().sum::<f64>() / n;
    let sxx: f64 = x.iter().map(|v| (v - mx).powi(2)).sum();
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let syy: f64 = y.iter().map(|v| (v - my).powi(2)).sum();
    let b = sxy / sxx;
    let a = my - b * mx;
    let r2 = if syy > 0.0 {
        sxy * sxy / (sxx * syy)
    } else {
        1.0
    };
    (a, b, r2)
}

/// Secant stiffness (load / CMOD) at 90% of the peak on the way up over the initial stiffness
/// (least squares over 15–40% of the peak). With `to_first_break`, "peak" is the load at which
/// the first bond broke. < 1 means a curved pre-peak part.
fn secant_ratio(r: &RunResult, to_first_break: bool) -> Option<f64> {
    let load = column(r, Column::Load);
    let cmod = column(r, Column::Cmod);
    let broken = column(r, Column::BrokenBonds);
    let (mut ipk, mut peak) =
        load.iter()
            .enumerate()
            .fold((0, 0.0), |a, (i, &l)| if l > a.1 { (i, l) } else { a });
    if to_first_break {
        ipk = broken.iter().position(|&b| b > 0.0)?;
        peak = load[ipk];
    }
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for i in 0..ipk {
        if load[i] > 0.15 * peak && load[i] < 0.4 * peak {
            sxy += load[i] * cmod[i];
            sxx += cmod[i] * cmod[i];
        }
    }
    if sxx == 0.0 {
        return None;
    }
    let k0 = sxy / sxx;
    let i90 = (0..ipk).find(|&i| load[i] >= 0.9 * peak)?;
    Some((load[i90] / cmod[i90]) / k0)
}

fn peak_cmod(r: &RunResult) -> (f64, f64) {
    dlsm::calibrate::peak_of(&column(r, Column::Load), &column(r, Column::Cmod))
        .unwrap_or((f64::NAN, f64::NAN))
}

fn beam_load_cmod(runs: &Runs, label: impl Fn(&RunResult) -> String) -> Vec<Series> {
    runs.values()
        .map(|r| Series::line(label(r), xy(r, Column::Cmod, Column::Load)))
        .collect()
}

fn brittle_u(r: &RunResult) -> f64 {
    match &r.spec.law {
        LawSpec::Brittle(b) => b.u_ultimate_mm,
        _ => f64::NAN,
    }
}

fn failed_runs(runs: &Runs, so: &mut StudyOut) {
    for r in runs.values() {
        if let Some(e) = &r.summary.error {
            so.checks.push(Check::new(
                format!("{} runs to its end", r.name),
                "no error",
                e.clone(),
                "—",
                false,
            ));
        }
    }
}

// ---------------------------------------------------------------------------------------------
// 1. Elasticity

// ---------------------------------------------------------------------------------------------
// 2. Bond law (Fig. 3)

// ---------------------------------------------------------------------------------------------
// 3. Tables 2–4

// ---------------------------------------------------------------------------------------------
// 4. Brittle law (Fig. 7)

// ---------------------------------------------------------------------------------------------
// 5. Aggregates (Fig. 9)

// ---------------------------------------------------------------------------------------------
// 6. Weibull (Fig. 11)

// ---------------------------------------------------------------------------------------------
// 7. Grades (Figs. 12–13)

// ---------------------------------------------------------------------------------------------
// 8. Particle size

// ---------------------------------------------------------------------------------------------
// 9. Linings (Figs. 15–17)
