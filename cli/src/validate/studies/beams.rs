//! The beam studies: brittle against quasi-brittle, aggregates, Weibull m, the grades of Fig. 12
//! and the particle size.

use super::{
    beam_load_cmod, brittle_u, column, draw, fit_line, peak_cmod, run_study, secant_ratio, xy, Ctx,
    Runs,
};
use crate::validate::plot::{Chart, Series};
use crate::validate::{Check, RunResult, StudyOut};
use anyhow::Result;
use dlsm::sim::Column;
use dlsm::spec::ScenarioSpec;
use std::fmt::Write as _;

pub(super) fn brittle(ctx: &Ctx, runs: &Runs) -> Result<StudyOut> {
    let mut so = run_study(
        ctx,
        runs,
        "Brittle law (Fig. 7): C20 beam, u'_n = 4–10 × 1e-4 mm",
    )?;
    let mut rs: Vec<&RunResult> = runs.values().collect();
    rs.sort_by(|a, b| brittle_u(a).total_cmp(&brittle_u(b)));
    let label = |r: &RunResult| format!("u'n = {:.0}e-4 mm", brittle_u(r) * 1e4);
    draw(
        ctx,
        &mut so,
        "load_cmod",
        &Chart {
            title: "Brittle law: load vs CMOD".into(),
            x_label: "CMOD (mm)".into(),
            y_label: "load (kN)".into(),
            series: rs
                .iter()
                .map(|r| Series::line(label(r), xy(r, Column::Cmod, Column::Load)))
                .collect(),
        },
    )?;
    draw(
        ctx,
        &mut so,
        "load_strain",
        &Chart {
            title: "Brittle law: load vs gauge strain".into(),
            x_label: "strain at the gauge above the notch tip".into(),
            y_label: "load (kN)".into(),
            series: rs
                .iter()
                .map(|r| Series::line(label(r), xy(r, Column::Gauge, Column::Load)))
                .collect(),
        },
    )?;
    let x: Vec<f64> = rs.iter().map(|r| brittle_u(r) * 1e4).collect();
    let y: Vec<f64> = rs.iter().map(|r| r.summary.peak_load_kN).collect();
    let (a, b, r2) = fit_line(&x, &y);
    let (x0, x1) = (x[0], x[x.len() - 1]);
    draw(
        ctx,
        &mut so,
        "peak_vs_u",
        &Chart {
            title: format!("Peak load vs u'n: P = {a:.3} + {b:.3} u'n[1e-4 mm], R² = {r2:.4}"),
            x_label: "u'n (1e-4 mm)".into(),
            y_label: "peak load (kN)".into(),
            series: vec![
                Series::points("runs", x.iter().copied().zip(y.iter().copied()).collect()),
                Series::line("linear fit", vec![(x0, a + b * x0), (x1, a + b * x1)]),
            ],
        },
    )?;
    let mut table = String::from(
        "| u'n (mm) | peak (kN) | CMOD at peak (mm) | secant ratio to the first broken bond |\n|---|---|---|---|\n",
    );
    for r in &rs {
        let sr = secant_ratio(r, true);
        table.push_str(&format!(
            "| {:.0e} | {:.4} | {:.5} | {} |\n",
            brittle_u(r),
            r.summary.peak_load_kN,
            r.summary.cmod_at_peak_mm.unwrap_or(f64::NAN),
            sr.map(|v| format!("{v:.3}")).unwrap_or("—".into())
        ));
        so.checks.push(Check::new(
            format!(
                "{}: pre-peak straight up to the first broken bond",
                label(r)
            ),
            "secant/initial stiffness ≈ 1",
            sr.map(|v| format!("{v:.3}"))
                .unwrap_or("no broken bond".into()),
            "> 0.95",
            sr.is_some_and(|v| v > 0.95),
        ));
    }
    so.text.push(format!(
        "C20 beam (500 × 100 × 100 mm, span 400 mm, notch 40 mm), D = {} mm, brittle bonds, \
         constant 1 mm/s. Linear fit of peak load against u'n: P = {a:.4} + {b:.4} × u'n \
         [1e-4 mm] kN, R² = {r2:.4}. (Measured before at D = 10 mm: 0.744 kN at 4e-4, 1.462 kN at \
         8e-4.) The brittle lattice gains load after its first broken bond (docs/model.md), so \
         straightness is checked up to that bond.",
        rs.first()
            .map(|r| r.spec.particle_size_mm)
            .unwrap_or(f64::NAN)
    ));
    so.text.push(table);
    so.checks.push(Check::new(
        "peak load linear in u'n",
        "R² of the linear fit ≈ 1",
        format!("R² = {r2:.4}, slope {b:.4} kN per 1e-4 mm"),
        "R² ≥ 0.98",
        r2 >= 0.98,
    ));
    so.checks.push(Check::new(
        "peak load rises with u'n",
        "increasing",
        format!("{y:.3?} kN"),
        "strictly increasing",
        y.windows(2).all(|w| w[1] > w[0]),
    ));
    Ok(so)
}

fn aggregate_d(r: &RunResult) -> Option<f64> {
    r.spec
        .heterogeneity
        .aggregates
        .as_ref()
        .map(|a| a.diameter_mm)
}

pub(super) fn aggregates(ctx: &Ctx, runs: &Runs) -> Result<StudyOut> {
    let mut so = run_study(
        ctx,
        runs,
        "Geometric non-uniformity (Fig. 9): aggregates in mortar",
    )?;
    draw(
        ctx,
        &mut so,
        "load_cmod",
        &Chart {
            title: "Aggregates: load vs CMOD".into(),
            x_label: "CMOD (mm)".into(),
            y_label: "load (kN)".into(),
            series: beam_load_cmod(runs, |r| r.name.replace('_', " ")),
        },
    )?;
    let pm = runs
        .get("homogeneous_mortar")
        .map(|r| r.summary.peak_load_kN);
    let pa = runs
        .get("homogeneous_aggregate")
        .map(|r| r.summary.peak_load_kN);
    let mut pts: Vec<(f64, f64)> = runs
        .values()
        .filter_map(|r| aggregate_d(r).map(|d| (d, r.summary.peak_load_kN)))
        .collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (x0, x1) = (
        pts.first().map(|p| p.0).unwrap_or(0.0),
        pts.last().map(|p| p.0).unwrap_or(1.0),
    );
    let mut series = vec![Series::line_points("aggregates in mortar", pts.clone())];
    if let Some(p) = pm {
        series.push(Series::line("homogeneous mortar", vec![(x0, p), (x1, p)]));
    }
    if let Some(p) = pa {
        series.push(Series::line(
            "homogeneous aggregate",
            vec![(x0, p), (x1, p)],
        ));
    }
    draw(
        ctx,
        &mut so,
        "peak_vs_size",
        &Chart {
            title: "Peak load vs aggregate diameter".into(),
            x_label: "aggregate diameter (mm)".into(),
            y_label: "peak load (kN)".into(),
            series,
        },
    )?;
    let d = runs
        .values()
        .next()
        .map(|r| r.spec.particle_size_mm)
        .unwrap_or(f64::NAN);
    let geom = runs
        .values()
        .next()
        .and_then(|r| match &r.spec.scenario {
            ScenarioSpec::ThreePointBending(b) => Some(format!(
                "{} × {} mm beam, span {} mm, notch {} mm",
                b.length_mm, b.depth_mm, b.span_mm, b.notch_depth_mm
            )),
            _ => None,
        })
        .unwrap_or_default();
    so.text.push(format!(
        "{geom}, D = {d} mm, brittle bonds: mortar u'n = 6e-4 mm, aggregates 10e-4 mm (40% of the \
         area, random non-overlapping circles, seed 1), constant 1 mm/s. The two homogeneous beams \
         bound the mixtures."
    ));
    let mut table = String::from("| case | peak (kN) | CMOD at peak (mm) |\n|---|---|---|\n");
    for r in runs.values() {
        table.push_str(&format!(
            "| {} | {:.4} | {:.5} |\n",
            r.name,
            r.summary.peak_load_kN,
            r.summary.cmod_at_peak_mm.unwrap_or(f64::NAN)
        ));
    }
    so.text.push(table);
    if let Some(pm) = pm {
        let same: Vec<String> = pts
            .iter()
            .filter(|(_, p)| (p - pm).abs() <= 1e-9 * pm)
            .map(|(d, _)| format!("{d} mm"))
            .collect();
        if !same.is_empty() {
            so.text.push(format!(
                "Doubtful: the beams with {} aggregates have exactly the homogeneous mortar beam's \
                 peak (to the last digit), so no bond that is not mortar-like ever failed there: the \
                 crack ran through mortar only, around or past the aggregates (interface bonds take \
                 the mortar's envelope, and aggregates have the mortar's stiffness). Not \
                 investigated further; a finer lattice or a weaker interface would tell.",
                same.join(", ")
            ));
        }
    }
    if let (Some(pm), Some(pa)) = (pm, pa) {
        for (dd, p) in &pts {
            so.checks.push(Check::new(
                format!("aggregates {dd} mm: peak between the homogeneous mortar and aggregate beams"),
                format!("{pm:.3}–{pa:.3} kN"),
                format!("{p:.3} kN"),
                "inside the bounds",
                *p >= pm && *p <= pa,
            )
            .full_only());
        }
    }
    Ok(so)
}

/// The peaks of one Weibull shape's seeds.
#[allow(non_snake_case)]
struct Ensemble {
    m: f64,
    peaks_kN: Vec<f64>,
}

impl Ensemble {
    fn mean(&self) -> f64 {
        self.peaks_kN.iter().sum::<f64>() / self.peaks_kN.len() as f64
    }
    /// Sample standard deviation (NaN for one seed).
    fn sd(&self) -> f64 {
        let n = self.peaks_kN.len() as f64;
        let mu = self.mean();
        (self.peaks_kN.iter().map(|p| (p - mu).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
    }
    /// Standard error of the mean.
    fn se(&self) -> f64 {
        self.sd() / (self.peaks_kN.len() as f64).sqrt()
    }
}

/// The runs of one law grouped by m, in increasing m.
fn ensembles(mine: &[&RunResult]) -> Vec<Ensemble> {
    let mut out: Vec<Ensemble> = Vec::new();
    for r in mine {
        let Some(m) = r.spec.heterogeneity.weibull_m else {
            continue;
        };
        match out.iter_mut().find(|e| e.m == m) {
            Some(e) => e.peaks_kN.push(r.summary.peak_load_kN),
            None => out.push(Ensemble {
                m,
                peaks_kN: vec![r.summary.peak_load_kN],
            }),
        }
    }
    out.sort_by(|a, b| a.m.total_cmp(&b.m));
    out
}

pub(super) fn weibull(ctx: &Ctx, runs: &Runs) -> Result<StudyOut> {
    let mut so = run_study(ctx, runs, "Weibull heterogeneity (Fig. 11)")?;
    let d = runs
        .values()
        .next()
        .map(|r| r.spec.particle_size_mm)
        .unwrap_or(f64::NAN);
    let first_seed = runs
        .values()
        .filter(|r| r.spec.heterogeneity.weibull_m.is_some())
        .map(|r| r.spec.seed)
        .min()
        .unwrap_or(1);
    so.text.push(format!(
        "C20 beam, D = {d} mm, constant 1 mm/s; each bond's ultimate deformation scaled by ζ from \
         a Weibull distribution of shape m (scale 1). Each m is an ensemble of seeds (one \
         heterogeneous beam per seed): a single realisation's peak scatters by 10–20% at small m, \
         as much as the trend itself, so the checks compare ensemble means and standard \
         deviations. Two laws: the brittle law (u'n = 6e-4 mm), as in the paper's Section 3.3, \
         and the calibrated quasi-brittle law (ϑ = 1.5, ξ = 0.5). The load curves show seed \
         {first_seed} of each m."
    ));
    for (prefix, law, trend_in_quick) in [
        ("quasi_brittle", "quasi-brittle law", true),
        ("brittle", "brittle law", false),
    ] {
        let mine: Vec<&RunResult> = runs
            .values()
            .filter(|r| r.name.starts_with(&format!("{prefix}_")))
            .collect();
        if mine.is_empty() {
            continue;
        }
        let shown: Vec<&RunResult> = mine
            .iter()
            .copied()
            .filter(|r| r.spec.heterogeneity.weibull_m.is_none() || r.spec.seed == first_seed)
            .collect();
        let label = |r: &RunResult| match r.spec.heterogeneity.weibull_m {
            Some(m) => format!("m = {m} (seed {})", r.spec.seed),
            None => "homogeneous".into(),
        };
        for (stem, x, x_label, what) in [
            ("load_cmod", Column::Cmod, "CMOD (mm)", "load vs CMOD"),
            (
                "load_strain",
                Column::Gauge,
                "gauge strain",
                "load vs gauge strain",
            ),
        ] {
            draw(
                ctx,
                &mut so,
                &format!("{prefix}_{stem}"),
                &Chart {
                    title: format!("Weibull heterogeneity, {law}: {what}"),
                    x_label: x_label.into(),
                    y_label: "load (kN)".into(),
                    series: shown
                        .iter()
                        .map(|r| Series::line(label(r), xy(r, x, Column::Load)))
                        .collect(),
                },
            )?;
        }
        let ph = mine
            .iter()
            .find(|r| r.spec.heterogeneity.weibull_m.is_none())
            .map(|r| r.summary.peak_load_kN);
        let ens = ensembles(&mine);
        let means: Vec<(f64, f64)> = ens.iter().map(|e| (e.m, e.mean())).collect();
        let mut series = vec![
            Series::line_points("ensemble mean", means.clone()),
            Series::line(
                "mean + sd",
                ens.iter().map(|e| (e.m, e.mean() + e.sd())).collect(),
            ),
            Series::line(
                "mean − sd",
                ens.iter().map(|e| (e.m, e.mean() - e.sd())).collect(),
            ),
            Series::points(
                "each seed",
                ens.iter()
                    .flat_map(|e| e.peaks_kN.iter().map(move |p| (e.m, *p)))
                    .collect(),
            ),
        ];
        if let (Some(p), Some(f), Some(l)) = (ph, ens.first(), ens.last()) {
            series.push(Series::line("homogeneous", vec![(f.m, p), (l.m, p)]));
        }
        draw(
            ctx,
            &mut so,
            &format!("{prefix}_peak_vs_m"),
            &Chart {
                title: format!("Peak load vs Weibull m, {law}"),
                x_label: "m".into(),
                y_label: "peak load (kN)".into(),
                series,
            },
        )?;
        let mut table = format!(
            "{law}, peak load by m ({} seeds each; homogeneous {}):\n\n\
             | m | mean (kN) | sd (kN) | standard error (kN) | lowest (kN) | highest (kN) |\n\
             |---:|---:|---:|---:|---:|---:|\n",
            ens.first().map_or(0, |e| e.peaks_kN.len()),
            ph.map(|p| format!("{p:.3} kN")).unwrap_or("—".into()),
        );
        for e in &ens {
            let lo = e.peaks_kN.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = e.peaks_kN.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let _ = writeln!(
                table,
                "| {} | {:.3} | {:.3} | {:.3} | {lo:.3} | {hi:.3} |",
                e.m,
                e.mean(),
                e.sd(),
                e.se()
            );
        }
        so.text.push(table);
        let listed = |f: &dyn Fn(&Ensemble) -> f64| {
            ens.iter()
                .map(|e| format!("m {}: {:.3} kN", e.m, f(e)))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let rising = means.windows(2).all(|w| w[1].1 > w[0].1);
        let below = ph.is_some_and(|h| means.iter().all(|p| p.1 <= h));
        let ok = rising && below;
        let mut c = Check::new(
            format!("{law}: mean peak load rises with m, below the homogeneous beam"),
            format!(
                "increasing with m, toward the homogeneous {}",
                ph.map(|p| format!("{p:.3} kN")).unwrap_or_default()
            ),
            format!(
                "means {}{}",
                listed(&|e: &Ensemble| e.mean()),
                if ok { "" } else { ": not reproduced" }
            ),
            "strictly increasing, none above the homogeneous peak",
            ok,
        );
        if !trend_in_quick {
            c = c.full_only();
        }
        so.checks.push(c);
        if let (Some(ph), Some(f), Some(l)) = (ph, ens.first(), ens.last()) {
            let (pf, pl) = (f.mean(), l.mean());
            let mut c = Check::new(
                format!("{law}: the largest m is the closest to the homogeneous beam"),
                format!("homogeneous {ph:.3} kN"),
                format!(
                    "mean at m {}: {pl:.3} kN ({:+.1}%), at m {}: {pf:.3} kN ({:+.1}%); \
                     difference of the two means {:.1} standard errors",
                    l.m,
                    100.0 * (pl / ph - 1.0),
                    f.m,
                    100.0 * (pf / ph - 1.0),
                    (pl - pf).abs() / (l.se().powi(2) + f.se().powi(2)).sqrt()
                ),
                "|P(m_max) − P_h| < |P(m_min) − P_h|",
                (pl - ph).abs() < (pf - ph).abs(),
            );
            if !trend_in_quick {
                c = c.full_only();
            }
            so.checks.push(c);
        }
        // Weibull's own signature, independent of how the lattice redistributes load: a narrower
        // distribution of bond strengths gives a narrower distribution of beam strengths.
        let sds: Vec<f64> = ens.iter().map(Ensemble::sd).collect();
        let narrowing = sds.len() >= 2 && sds.windows(2).all(|w| w[1] < w[0]);
        so.checks.push(Check::new(
            format!("{law}: the scatter of the peak load falls as m rises"),
            "standard deviation over the seeds decreasing with m",
            format!("sd {}", listed(&Ensemble::sd)),
            "strictly decreasing",
            narrowing,
        ));
    }
    so.text.push(
        "With the brittle law, a wide distribution (small m) also puts strong bonds across the \
         crack path that bridge it: the ensemble means stay within a few per cent of the \
         homogeneous beam, some above it, instead of rising toward it as in the paper's Fig. 11 \
         (the trend is asserted by the full run only and reported with its numbers here). With \
         the quasi-brittle law the mean peak rises with m toward the homogeneous beam, as in \
         Fig. 11; that is the trend --quick asserts. With both laws the scatter from seed to \
         seed shrinks as m grows."
            .into(),
    );
    Ok(so)
}

pub(super) fn grades(ctx: &Ctx, runs: &Runs) -> Result<StudyOut> {
    let mut so = run_study(
        ctx,
        runs,
        "Quasi-brittle law (Figs. 12–13): C20 calibrated, C40–C100 predicted",
    )?;
    let order = ["C20", "C40", "C60", "C80", "C100"];
    let mut rs: Vec<&RunResult> = runs.values().collect();
    let grade = |r: &RunResult| {
        r.spec
            .material
            .grade
            .map(|g| g.name().to_string())
            .unwrap_or_default()
    };
    rs.sort_by_key(|r| order.iter().position(|g| *g == grade(r)).unwrap_or(99));
    draw(
        ctx,
        &mut so,
        "load_cmod",
        &Chart {
            title: "Quasi-brittle law (ϑ = 1.5, ξ = 0.5): load vs CMOD".into(),
            x_label: "CMOD (mm)".into(),
            y_label: "load (kN)".into(),
            series: rs
                .iter()
                .map(|r| Series::line(grade(r), xy(r, Column::Cmod, Column::Load)))
                .collect(),
        },
    )?;
    draw(
        ctx,
        &mut so,
        "load_strain",
        &Chart {
            title: "Quasi-brittle law: load vs gauge strain".into(),
            x_label: "gauge strain (10 mm above the notch tip)".into(),
            y_label: "load (kN)".into(),
            series: rs
                .iter()
                .map(|r| Series::line(grade(r), xy(r, Column::Gauge, Column::Load)))
                .collect(),
        },
    )?;
    let mut table = String::from(
        "| grade | σt (MPa) | G_F (N/m) | peak (kN) | critical CMOD (mm) | secant ratio at 90% of the peak | gauge strain at peak | max gauge strain |\n|---|---|---|---|---|---|---|---|\n",
    );
    let mut peaks = Vec::new();
    for r in &rs {
        let m = r.spec.material.resolve();
        let (p, c) = peak_cmod(r);
        let sr = secant_ratio(r, false);
        let gauge = column(r, Column::Gauge);
        let load = column(r, Column::Load);
        let ipk = load
            .iter()
            .enumerate()
            .fold((0, f64::MIN), |a, (i, &l)| if l > a.1 { (i, l) } else { a })
            .0;
        let gmax = gauge.iter().cloned().fold(f64::MIN, f64::max);
        table.push_str(&format!(
            "| {} | {:.2} | {:.1} | {p:.4} | {c:.5} | {} | {:.3e} | {gmax:.3e} |\n",
            grade(r),
            m.tensile_strength_pa / 1e6,
            m.fracture_energy_n_m,
            sr.map(|v| format!("{v:.3}")).unwrap_or("—".into()),
            gauge.get(ipk).copied().unwrap_or(f64::NAN),
        ));
        so.checks.push(Check::new(
            format!("{}: curved (non-linear) pre-peak load–CMOD", grade(r)),
            "secant/initial stiffness at 90% of the peak < 1 (brittle: ≈ 1, study 4)",
            sr.map(|v| format!("{v:.3}")).unwrap_or("—".into()),
            "< 0.9",
            sr.is_some_and(|v| v < 0.9),
        ));
        peaks.push((grade(r), p, c));
    }
    so.text.push(format!(
        "C20–C100 beams (Table 1), D = {} mm, quasi-brittle law with the paper's calibrated ϑ = 1.5, \
         ξ = 0.5 for every grade, constant 1 mm/s, run until the load fell to 70% of its peak. \
         Critical CMOD = CMOD at the peak (vertex of a parabola through the top 3% of the curve). \
         The paper's experimental values (Dong et al. 2016) were in a missing figure, so they are \
         not compared here.",
        rs.first().map(|r| r.spec.particle_size_mm).unwrap_or(f64::NAN)
    ));
    so.text.push(table);
    so.checks.push(Check::reported(
        "peak load by grade",
        "rises with the tensile strength (the paper's Fig. 13 trend)",
        peaks
            .iter()
            .map(|(g, p, _)| format!("{g} {p:.3} kN"))
            .collect::<Vec<_>>()
            .join(", "),
    ));
    so.checks.push(Check::reported(
        "critical CMOD by grade",
        "—",
        peaks
            .iter()
            .map(|(g, _, c)| format!("{g} {c:.4} mm"))
            .collect::<Vec<_>>()
            .join(", "),
    ));
    Ok(so)
}

/// "D 20: 5.297 kN, D 10: … (spread x%)" and the spread (largest over smallest, minus one).
fn peaks_by_size(rs: &[&RunResult], peaks: &[f64]) -> (String, f64) {
    let pmax = peaks.iter().cloned().fold(f64::MIN, f64::max);
    let pmin = peaks.iter().cloned().fold(f64::MAX, f64::min);
    let spread = (pmax - pmin) / pmin;
    let listed = rs
        .iter()
        .zip(peaks)
        .map(|(r, p)| format!("D {}: {p:.3} kN", r.spec.particle_size_mm))
        .collect::<Vec<_>>()
        .join(", ");
    (format!("{listed} (spread {:.1}%)", 100.0 * spread), spread)
}

pub(super) fn particle_size(ctx: &Ctx, runs: &Runs) -> Result<StudyOut> {
    let mut so = run_study(
        ctx,
        runs,
        "Particle-size objectivity of the quasi-brittle beam",
    )?;
    let mut rs: Vec<&RunResult> = runs.values().collect();
    rs.sort_by(|a, b| b.spec.particle_size_mm.total_cmp(&a.spec.particle_size_mm));
    draw(
        ctx,
        &mut so,
        "load_cmod",
        &Chart {
            title: "C20, ϑ = 1.5, ξ = 0.5 at several particle sizes".into(),
            x_label: "CMOD (mm)".into(),
            y_label: "load (kN)".into(),
            series: rs
                .iter()
                .map(|r| {
                    Series::line(
                        format!("D = {} mm", r.spec.particle_size_mm),
                        xy(r, Column::Cmod, Column::Load),
                    )
                })
                .collect(),
        },
    )?;
    let gf = rs
        .first()
        .map(|r| r.spec.material.resolve().fracture_energy_n_m)
        .unwrap_or(f64::NAN);
    let mut table = String::from(
        "| D (mm) | peak (kN) | CMOD at peak (mm) | ligament in the lattice (mm) | peak × (drawn / lattice ligament)² (kN) | end of run | dissipated energy / ligament area (N/m) | / G_F |\n|---|---|---|---|---|---|---|---|\n",
    );
    let mut peaks = Vec::new();
    let mut scaled_peaks = Vec::new();
    for r in &rs {
        let (p, c) = peak_cmod(r);
        let drawn = match &r.spec.scenario {
            dlsm::spec::ScenarioSpec::ThreePointBending(b) => b.depth_mm - b.notch_depth_mm,
            _ => f64::NAN,
        };
        let lattice = r.summary.lattice_ligament_mm.unwrap_or(f64::NAN);
        // To first order a notched beam's peak goes with the square of its ligament.
        let scaled = p * (drawn / lattice).powi(2);
        scaled_peaks.push(scaled);
        let g = r
            .summary
            .dissipated_energy_per_ligament_area_N_m
            .unwrap_or(f64::NAN);
        let last = column(r, Column::Load).last().copied().unwrap_or(f64::NAN);
        table.push_str(&format!(
            "| {} | {p:.4} | {c:.5} | {lattice:.2} | {scaled:.3} | load {:.0}% of the peak | {g:.1} | {:.3} |\n",
            r.spec.particle_size_mm,
            100.0 * last / p,
            g / gf
        ));
        peaks.push(p);
        let end_frac = last / p;
        if end_frac <= 0.1 {
            // Run (nearly) to separation: compare with what the published law dissipates per
            // crack area, (4/3) γ/(1 − ν) G_F ≈ 1.33 G_F (docs/equations.md).
            let expect = 4.0 / 3.0 * 0.8 / (1.0 - 0.2) * gf;
            so.checks.push(
                Check::new(
                    format!(
                        "D = {} mm: dissipated energy per ligament area",
                        r.spec.particle_size_mm
                    ),
                    format!("(4/3)γ/(1−ν) G_F = {expect:.0} N/m (G_F = {gf} N/m)"),
                    format!("{g:.0} N/m ({:+.0}%)", 100.0 * (g / expect - 1.0)),
                    "±25%",
                    (g / expect - 1.0).abs() <= 0.25,
                )
                .full_only(),
            );
        } else {
            so.checks.push(Check::reported(
                format!(
                    "D = {} mm: dissipated energy per ligament area (run stopped at {:.0}% of the peak)",
                    r.spec.particle_size_mm,
                    100.0 * end_frac
                ),
                format!("at full separation ≈ 1.33 G_F = {:.0} N/m", 4.0 / 3.0 * gf),
                format!("{g:.0} N/m so far"),
            ));
        }
    }
    let (listed, spread) = peaks_by_size(&rs, &peaks);
    so.checks.push(
        Check::new(
            "peak load independent of the particle size",
            "same peak at every D",
            listed,
            "spread ≤ 15%",
            spread <= 0.15,
        )
        .full_only(),
    );
    // Reported, not judged: the lattice-ligament scaling was found after the check above had
    // failed, so it explains that result and must not be the test of it.
    so.checks.push(Check::reported(
        "peak scaled to the drawn ligament, P·(drawn/lattice ligament)²",
        "the notch's placement on the lattice accounted for",
        peaks_by_size(&rs, &scaled_peaks).0,
    ));
    if ctx.quick {
        so.text.push(
            "--quick uses coarse lattices (D = 20 and 10 mm: the 60 mm ligament is only 3–6 \
             particles deep) and stops at half the peak; the objectivity checks are asserted by \
             the full run only."
                .into(),
        );
    }
    so.text.push(format!(
        "The C20 beam with ϑ = 1.5, ξ = 0.5 at D = {}. u'_n, δ1, δ2 follow D (Eq. 33: the peak \
         deformation scales with D, the final opening does not), so the softening is meant to be \
         mesh-objective. The published law dissipates (4/3)γ/(1−ν) G_F ≈ 1.33 G_F per crack area \
         for a straight crack (docs/equations.md), not G_F. The lattice cuts the notch only where its \
         bonds cross the notch's mid-line (levels ~h/2 apart; a removed particle takes its bonds \
         up to h above it) and its top face is the top row's strip, so the ligament it carries \
         is not the drawn 60 mm: the table gives it, and the peak scaled by (drawn/lattice)², \
         since a notched beam's peak goes with the square of its ligament (docs/model.md).",
        rs.iter()
            .map(|r| format!("{} mm", r.spec.particle_size_mm))
            .collect::<Vec<_>>()
            .join(", ")
    ));
    so.text.push(table);
    Ok(so)
}
