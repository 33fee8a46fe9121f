//! The nine studies: each turns its runs into plots, CSV files, text and checks.

use super::plot::{self, Chart, Series};
use super::{Check, RunResult, StudyOut};
use anyhow::Result;
use dlsm::params::{micro_params, QuasiBrittleFactors, BETA};
use dlsm::sim::col;
use dlsm::spec::{LawSpec, ScenarioSpec};
use std::collections::BTreeMap;
use std::fmt::Write as _;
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
];

// ---------------------------------------------------------------------------------------------
// Helpers

fn column(r: &RunResult, name: &str) -> Vec<f64> {
    r.curve.column(name).unwrap_or_default()
}

fn xy(r: &RunResult, x: &str, y: &str) -> Vec<(f64, f64)> {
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
    let load = column(r, col::LOAD);
    let cmod = column(r, col::CMOD);
    let broken = column(r, col::BROKEN);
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
    dlsm::calibrate::peak_of(&column(r, col::LOAD), &column(r, col::CMOD))
        .unwrap_or((f64::NAN, f64::NAN))
}

fn beam_load_cmod(runs: &Runs, label: impl Fn(&RunResult) -> String) -> Vec<Series> {
    runs.values()
        .map(|r| Series::line(label(r), xy(r, col::CMOD, col::LOAD)))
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

fn elasticity(ctx: &Ctx, runs: &Runs) -> Result<StudyOut> {
    let mut so = run_study(ctx, runs, "Elasticity: E and ν recovered, P-wave speed")?;
    let mut curves = Vec::new();
    let mut nu_stress = Vec::new();
    let mut nu_strain = Vec::new();
    for r in runs.values().filter(|r| r.name.starts_with("uniaxial")) {
        let m = r.spec.material.resolve();
        let (e0, nu0) = (m.youngs_modulus_pa / 1e9, m.poisson_ratio);
        let e = r.summary.E_GPa.unwrap_or(f64::NAN);
        let nu = r.summary.nu.unwrap_or(f64::NAN);
        let plane = format!("{:?}", r.spec.plane()).to_lowercase();
        let re = (e - e0) / e0;
        so.checks.push(Check::new(
            format!("{}: E (plane {plane}, ν = {nu0:.3})", r.name),
            format!("{e0:.2} GPa"),
            format!("{e:.3} GPa ({:+.2}%)", 100.0 * re),
            "1%",
            re.abs() <= 0.01,
        ));
        let (ok, tol) = if nu0 > 0.0 {
            (((nu - nu0) / nu0).abs() <= 0.01, "1%".to_string())
        } else {
            ((nu - nu0).abs() <= 0.002, "±0.002 (ν = 0)".to_string())
        };
        so.checks.push(Check::new(
            format!("{}: ν", r.name),
            format!("{nu0:.4}"),
            format!("{nu:.4}"),
            tol,
            ok,
        ));
        if plane == "stress" {
            nu_stress.push((nu0, nu));
        } else {
            nu_strain.push((nu0, nu));
        }
        let ax = column(r, col::AXIAL);
        let st = column(r, col::STRESS);
        curves.push(Series::line(
            r.name.trim_start_matches("uniaxial_").to_string(),
            ax.iter()
                .map(|a| a.abs())
                .zip(st.iter().map(|s| s.abs()))
                .collect(),
        ));
    }
    draw(
        ctx,
        &mut so,
        "stress_strain",
        &Chart {
            title: "Uniaxial elastic blocks: stress vs axial strain".into(),
            x_label: "|axial strain|".into(),
            y_label: "|stress| (MPa)".into(),
            series: curves,
        },
    )?;
    let diag: Vec<(f64, f64)> = vec![(0.0, 0.0), (0.34, 0.34)];
    draw(
        ctx,
        &mut so,
        "poisson",
        &Chart {
            title: "Poisson's ratio: recovered vs input".into(),
            x_label: "input ν".into(),
            y_label: "recovered ν".into(),
            series: vec![
                Series::line("exact", diag),
                Series::points("plane stress", nu_stress),
                Series::points("plane strain", nu_strain),
            ],
        },
    )?;
    // P-wave speed: arrival of the front at the supported end in two bars of different length.
    let waves: Vec<&RunResult> = runs
        .values()
        .filter(|r| r.name.starts_with("pwave"))
        .collect();
    if waves.len() >= 2 {
        let mut arrivals = Vec::new();
        let mut series = Vec::new();
        let mut marks = Vec::new();
        let mut c_exp = f64::NAN;
        for r in &waves {
            let ScenarioSpec::Uniaxial(u) = &r.spec.scenario else {
                continue;
            };
            let m = r.spec.material.resolve();
            let (e, nu, rho) = (m.youngs_modulus_pa, m.poisson_ratio, m.density_kg_m3);
            c_exp = (e / (rho * (1.0 - nu * nu))).sqrt();
            let d = r.spec.particle_size_mm;
            let h = 3f64.sqrt() / 2.0 * d;
            let rows = (u.height_mm / h).round();
            let length_mm = (rows - 1.0) * h;
            // Half the stress behind a plane front, ρ c v, over the lattice's cross-section.
            let area = (u.width_mm - 0.5 * d) * 1e-3 * u.thickness_mm * 1e-3;
            let front_kn = rho * c_exp * u.load_velocity_mm_s * 1e-3 * area / 1e3;
            let t = column(r, col::TIME);
            let l = column(r, col::LOAD);
            let ta = t
                .iter()
                .zip(&l)
                .find(|(_, f)| f.abs() >= 0.5 * front_kn)
                .map(|(t, _)| *t)
                .unwrap_or(f64::NAN);
            arrivals.push((length_mm, ta));
            marks.push((ta * 1e3, 0.5 * front_kn));
            series.push(Series::line(
                format!("bar {length_mm:.0} mm"),
                t.iter()
                    .map(|x| x * 1e3)
                    .zip(l.iter().map(|f| f.abs()))
                    .collect(),
            ));
        }
        series.push(Series::points("arrival (half the front's load)", marks));
        draw(
            ctx,
            &mut so,
            "pwave",
            &Chart {
                title: "Elastic bars, sudden end velocity: reaction at the far end".into(),
                x_label: "time (ms)".into(),
                y_label: "|reaction| (kN)".into(),
                series,
            },
        )?;
        arrivals.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (l1, t1) = arrivals[0];
        let (l2, t2) = arrivals[arrivals.len() - 1];
        let c = (l2 - l1) * 1e-3 / (t2 - t1);
        let m = waves[0].spec.material.resolve();
        let c_bar = (m.youngs_modulus_pa / m.density_kg_m3).sqrt();
        let rel_plate = (c - c_exp) / c_exp;
        let rel_bar = (c - c_bar) / c_bar;
        so.text.push(format!(
            "P-wave speed from the arrival times of the front at the far end of two bars, 100 mm \
             wide, free sides ({l1:.0} and {l2:.0} mm between end rows; arrival = the reaction \
             reaching half the load ρ c v A of a plane front): c = {c:.0} m/s. A plate wave (sides \
             held) would travel at √(E/(ρ(1−ν²))) = {c_exp:.0} m/s in plane stress; a bar with \
             free sides, long against its width, carries the bar wave √(E/ρ) = {c_bar:.0} m/s, \
             {:.1}% slower at ν = 0.2. The lattice's wave is {:+.2}% off the bar speed and \
             {:+.2}% off the plate speed: it is the bar wave, as it should be for free sides \
             (the issue asked for the plate formula; the scenario has no side rollers to test it).",
            100.0 * (1.0 - c_bar / c_exp),
            100.0 * rel_bar,
            100.0 * rel_plate,
        ));
        so.checks.push(Check::new(
            "P-wave speed in a long bar with free sides: √(E/ρ)",
            format!("{c_bar:.0} m/s"),
            format!("{c:.0} m/s ({:+.2}%)", 100.0 * rel_bar),
            "2%",
            rel_bar.abs() <= 0.02,
        ));
        so.checks.push(Check::reported(
            "P-wave speed against the plate formula √(E/(ρ(1−ν²))) (plane stress)",
            format!("{c_exp:.0} m/s (sides held)"),
            format!(
                "{c:.0} m/s ({:+.2}%): the free-sided bar carries the bar wave instead",
                100.0 * rel_plate
            ),
        ));
    }
    so.text.insert(
        0,
        "Elastic blocks (100 × 200 mm, never failing) pulled or pushed at constant speed; E and ν \
         from the linear part of the stress–strain and lateral–axial strain curves (plane strain \
         converted back to 3D E, ν). ν goes from 0 to the limit where k_s = 0 (1/3 in plane \
         stress, 1/4 in plane strain)."
            .into(),
    );
    Ok(so)
}

// ---------------------------------------------------------------------------------------------
// 2. Bond law (Fig. 3)

fn bond_law(ctx: &Ctx, _: &Runs) -> Result<StudyOut> {
    let mut so = StudyOut {
        title: "The bond law (Fig. 3): loading, unloading, reloading".into(),
        ..Default::default()
    };
    let rows = [(1.0, 1.0), (1.0, 0.5), (1.5, 0.5)];
    let c20 = dlsm::material::Grade::C20.properties();
    let mut series = Vec::new();
    let mut csv = String::from("row,theta,xi,u_mm,u_over_uu,force_over_peak,damage\n");
    for (i, &(theta, xi)) in rows.iter().enumerate() {
        let p = micro_params(
            &c20,
            1e-3,
            &QuasiBrittleFactors {
                gamma: 0.8,
                theta,
                xi,
            },
        );
        let (uu, d1, d2) = (p.u_ultimate_m, p.delta1, p.delta2);
        let peak = d1 * uu; // force per unit stiffness at the peak
                            // Path in fractions of u': load into the softening, unload, reload past the turning
                            // point, unload, load to failure.
        let a1 = d1 + 0.5 * (d2 - d1);
        let a2 = d2 + 0.4 * (1.0 - d2);
        let path = [0.0, a1, 0.0, a2, 0.0, 1.05];
        let mut dmax = 0.0f64;
        let mut pts = Vec::new();
        let mut monotone = true;
        let mut unload_linear = true;
        let mut last_unload_start: Option<(f64, f64)> = None;
        for w in path.windows(2) {
            let n = 400;
            for k in 0..=n {
                let u = (w[0] + (w[1] - w[0]) * k as f64 / n as f64) * uu;
                let d = dlsm::law::damage(u, uu, d1, d2);
                let dn = dmax.max(d);
                if dn < dmax {
                    monotone = false;
                }
                dmax = dn;
                let f = (1.0 - dmax) * u;
                if w[1] < w[0] {
                    // Unloading: on the secant through the origin.
                    if k == 0 {
                        last_unload_start = Some((u, f));
                    } else if let Some((u0, f0)) = last_unload_start {
                        if (f - f0 * u / u0).abs() > 1e-9 * peak {
                            unload_linear = false;
                        }
                    }
                }
                pts.push((u / uu, f / peak));
                csv.push_str(&format!(
                    "{},{theta},{xi},{},{},{},{}\n",
                    i + 1,
                    u * 1e3,
                    u / uu,
                    f / peak,
                    dmax
                ));
            }
        }
        let env = |u: f64| (1.0 - dlsm::law::damage(u, uu, d1, d2)) * u;
        let name = format!("row {} (ϑ = {theta}, ξ = {xi})", i + 1);
        so.checks.push(Check::new(
            format!("{name}: force at δ1 u' is the peak k δ1 u'"),
            "1",
            format!("{:.9}", env(d1 * uu) / peak),
            "1e-9",
            (env(d1 * uu) / peak - 1.0).abs() < 1e-9,
        ));
        so.checks.push(Check::new(
            format!("{name}: force at δ2 u' is β of the peak"),
            format!("{BETA}"),
            format!("{:.9}", env(d2 * uu) / peak),
            "1e-9",
            (env(d2 * uu) / peak - BETA).abs() < 1e-9,
        ));
        so.checks.push(Check::new(
            format!("{name}: no force at u'"),
            "0",
            format!("{:.3e}", env(uu) / peak),
            "0",
            env(uu) == 0.0,
        ));
        so.checks.push(Check::new(
            format!(
                "{name}: unloading and reloading on the damaged secant, damage never decreases"
            ),
            "linear to the origin, monotone damage",
            format!(
                "{}, {}",
                if unload_linear {
                    "linear"
                } else {
                    "not linear"
                },
                if monotone { "monotone" } else { "decreased" }
            ),
            "1e-9 of the peak",
            unload_linear && monotone,
        ));
        so.text.push(format!(
            "Row {}: u' = {:.4} mm, δ1 = {:.4}, δ2 = {:.4} (D = 1 mm, C20 of Table 1).",
            i + 1,
            uu * 1e3,
            d1,
            d2
        ));
        series.push(Series::line(name, pts));
    }
    so.text.insert(
        0,
        "One bond driven along a prescribed normal deformation (load into the softening branch, \
         unload to zero, reload past the turning point, unload, load to failure) with the law the \
         simulator uses (`dlsm::law::damage`, largest damage kept). Force in units of the peak \
         force k δ1 u', deformation in units of u'. δ1 is tiny at D = 1 mm, so the rising branch \
         hugs the vertical axis."
            .into(),
    );
    let rel = format!("{}/bond_law.csv", ctx.slug);
    fs::write(ctx.out.join(&rel), csv)?;
    so.csvs.push(rel);
    draw(
        ctx,
        &mut so,
        "bond_law",
        &Chart {
            title: "Quasi-brittle bond law, C20 Table 2 rows".into(),
            x_label: "u / u'".into(),
            y_label: "force / peak force".into(),
            series,
        },
    )?;
    Ok(so)
}

// ---------------------------------------------------------------------------------------------
// 3. Tables 2–4

fn tables(ctx: &Ctx, _: &Runs) -> Result<StudyOut> {
    use dlsm::material::Grade;
    let mut so = StudyOut {
        title: "Micro-parameters: Tables 2–4 recomputed".into(),
        ..Default::default()
    };
    // (table, grade, D mm, ϑ, ξ, printed u', δ1, δ2)
    type Row = (&'static str, Grade, f64, f64, f64, f64, f64, f64);
    let rows: [Row; 9] = [
        ("2", Grade::C20, 1.0, 1.0, 1.0, 0.2019, 0.0004, 0.1075),
        ("2", Grade::C20, 1.0, 1.0, 0.5, 0.1154, 0.0007, 0.3754),
        ("2", Grade::C20, 1.0, 1.5, 0.5, 0.0770, 0.0016, 0.3760),
        ("3", Grade::C40, 1.0, 1.5, 0.5, 0.0639, 0.0021, 0.3763),
        ("3", Grade::C60, 1.0, 1.5, 0.5, 0.0655, 0.0023, 0.3764),
        ("3", Grade::C80, 1.0, 1.5, 0.5, 0.0473, 0.0033, 0.3771),
        ("3", Grade::C100, 1.0, 1.5, 0.5, 0.0469, 0.0035, 0.3772),
        ("4", Grade::C60, 50.0, 1.5, 0.5, 0.0664, 0.1122, 0.4451),
        ("4", Grade::C100, 50.0, 1.5, 0.5, 0.0598, 0.1384, 0.4615),
    ];
    let tol = 1e-4 + 1e-12;
    let mut table = String::from(
        "| table | grade | D (mm) | ϑ | ξ | u' printed | u' (Table 1 G_F) | δ1 printed / computed | δ2 printed / computed | G_F that gives the printed u' (N/m) | Table 1 G_F |\n|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut pts = Vec::new();
    let mut csv = String::from(
        "table,grade,D_mm,theta,xi,u_printed_mm,u_table1_mm,delta1_printed,delta1,delta2_printed,delta2,G_F_implied_N_m,G_F_table1_N_m\n",
    );
    for (t, g, d, theta, xi, u_p, d1_p, d2_p) in rows {
        let m = g.properties();
        let f = QuasiBrittleFactors {
            gamma: 0.8,
            theta,
            xi,
        };
        let p = micro_params(&m, d * 1e-3, &f);
        let u_mm = p.u_ultimate_m * 1e3;
        // u' = u_n* + (8 − 2.4/ξ) G_F / s is linear in G_F: the G_F that gives the printed u'.
        let s = theta * m.tensile_strength_pa;
        let gf = (u_p * 1e-3 - p.u_peak_m) * s / (8.0 - 2.4 / xi);
        let mut m2 = m;
        m2.fracture_energy_n_m = gf;
        let p2 = micro_params(&m2, d * 1e-3, &f);
        // Table 4 is computed with Table 1's G_F; Tables 2–3 with the G_F their u' implies.
        let (d1, d2) = if t == "4" {
            (p.delta1, p.delta2)
        } else {
            (p2.delta1, p2.delta2)
        };
        let name = format!("Table {t} {} (D = {d} mm, ϑ = {theta}, ξ = {xi})", g.name());
        if t == "4" {
            so.checks.push(Check::new(
                format!("{name}: u'"),
                format!("{u_p:.4} mm"),
                format!("{u_mm:.5} mm"),
                "±1e-4 (printed digits)",
                (u_mm - u_p).abs() <= tol,
            ));
        } else {
            so.checks.push(Check::reported(
                format!("{name}: u' with Table 1's G_F = {} N/m", m.fracture_energy_n_m),
                format!("{u_p:.4} mm"),
                format!(
                    "{u_mm:.4} mm: not reproduced ({:+.1}%); the printed u' needs G_F = {gf:.1} N/m",
                    100.0 * (u_mm / u_p - 1.0)
                ),
            ));
        }
        let which = if t == "4" {
            "Table 1 G_F"
        } else {
            "the G_F of the printed u'"
        };
        so.checks.push(Check::new(
            format!("{name}: δ1 ({which})"),
            format!("{d1_p:.4}"),
            format!("{d1:.5}"),
            "±1e-4",
            (d1 - d1_p).abs() <= tol,
        ));
        so.checks.push(Check::new(
            format!("{name}: δ2 ({which})"),
            format!("{d2_p:.4}"),
            format!("{d2:.5}"),
            "±1e-4",
            (d2 - d2_p).abs() <= tol,
        ));
        table.push_str(&format!(
            "| {t} | {} | {d} | {theta} | {xi} | {u_p:.4} | {u_mm:.4} | {d1_p:.4} / {d1:.4} | {d2_p:.4} / {d2:.4} | {gf:.1} | {} |\n",
            g.name(),
            m.fracture_energy_n_m
        ));
        csv.push_str(&format!(
            "{t},{},{d},{theta},{xi},{u_p},{u_mm},{d1_p},{d1},{d2_p},{d2},{gf},{}\n",
            g.name(),
            m.fracture_energy_n_m
        ));
        pts.push((u_p, u_mm));
    }
    so.text.push(
        "Corrected Eqs. 33–35 (docs/equations.md). Table 4 (D = 50 mm) is computed from Table 1 as printed. \
         Tables 2 and 3 reproduce their δ1 and δ2 only with the fracture energy that their printed \
         u' implies, not with Table 1's G_F: the paper must have used other inputs there. The \
         formulas were not tuned to them; the table lists the G_F each printed u' needs (Table 3 \
         is taken as D = 1 mm, ϑ = 1.5, ξ = 0.5 like the last row of Table 2)."
            .into(),
    );
    so.text.push(table);
    let rel = format!("{}/tables.csv", ctx.slug);
    fs::write(ctx.out.join(&rel), csv)?;
    so.csvs.push(rel);
    draw(
        ctx,
        &mut so,
        "tables",
        &Chart {
            title: "u': computed with Table 1's G_F vs printed".into(),
            x_label: "printed u' (mm)".into(),
            y_label: "computed u' (mm)".into(),
            series: vec![
                Series::line("equal", vec![(0.04, 0.04), (0.21, 0.21)]),
                Series::points("Tables 2-4", pts),
            ],
        },
    )?;
    Ok(so)
}

// ---------------------------------------------------------------------------------------------
// 4. Brittle law (Fig. 7)

fn brittle(ctx: &Ctx, runs: &Runs) -> Result<StudyOut> {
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
                .map(|r| Series::line(label(r), xy(r, col::CMOD, col::LOAD)))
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
                .map(|r| Series::line(label(r), xy(r, col::GAUGE, col::LOAD)))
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

// ---------------------------------------------------------------------------------------------
// 5. Aggregates (Fig. 9)

fn aggregate_d(r: &RunResult) -> Option<f64> {
    r.spec
        .heterogeneity
        .aggregates
        .as_ref()
        .map(|a| a.diameter_mm)
}

fn aggregates(ctx: &Ctx, runs: &Runs) -> Result<StudyOut> {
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

// ---------------------------------------------------------------------------------------------
// 6. Weibull (Fig. 11)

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

fn weibull(ctx: &Ctx, runs: &Runs) -> Result<StudyOut> {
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
            ("load_cmod", col::CMOD, "CMOD (mm)", "load vs CMOD"),
            (
                "load_strain",
                col::GAUGE,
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
                        .map(|r| Series::line(label(r), xy(r, x, col::LOAD)))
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

// ---------------------------------------------------------------------------------------------
// 7. Grades (Figs. 12–13)

fn grades(ctx: &Ctx, runs: &Runs) -> Result<StudyOut> {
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
                .map(|r| Series::line(grade(r), xy(r, col::CMOD, col::LOAD)))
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
                .map(|r| Series::line(grade(r), xy(r, col::GAUGE, col::LOAD)))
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
        let gauge = column(r, col::GAUGE);
        let load = column(r, col::LOAD);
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

// ---------------------------------------------------------------------------------------------
// 8. Particle size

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

fn particle_size(ctx: &Ctx, runs: &Runs) -> Result<StudyOut> {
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
                        xy(r, col::CMOD, col::LOAD),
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
        let last = column(r, col::LOAD).last().copied().unwrap_or(f64::NAN);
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

// ---------------------------------------------------------------------------------------------
// 9. Linings (Figs. 15–17)

fn sequence(r: &RunResult) -> Vec<(String, f64)> {
    let mut seen = Vec::new();
    for e in r.summary.crack_sequence.iter().flatten() {
        let n = e.location.name().to_string();
        if !seen.iter().any(|(s, _)| *s == n) {
            seen.push((n, e.stress_MPa));
        }
    }
    seen
}

fn linings(ctx: &Ctx, runs: &Runs) -> Result<StudyOut> {
    let mut so = run_study(
        ctx,
        runs,
        "Linings (Figs. 15–17): load test and lining in granite",
    )?;
    let tests: Vec<&RunResult> = runs
        .values()
        .filter(|r| r.name.starts_with("lining_test"))
        .collect();
    let rocks: Vec<&RunResult> = runs
        .values()
        .filter(|r| r.name.starts_with("rock"))
        .collect();
    let grade = |r: &RunResult| {
        r.spec
            .material
            .grade
            .map(|g| g.name().to_string())
            .unwrap_or_default()
    };
    let mut table = String::from(
        "| run | D (mm) | loading | first crack (MPa) | failure (MPa) | crack sequence (stress MPa) | broken bonds |\n|---|---|---|---|---|---|---|\n",
    );
    for r in runs.values() {
        let seq = sequence(r);
        table.push_str(&format!(
            "| {} | {} | {:?} | {} | {} | {} | {} |\n",
            r.name,
            r.spec.particle_size_mm,
            r.spec.loading_control(),
            r.summary
                .first_crack_stress_MPa
                .map(|v| format!("{v:.2}"))
                .unwrap_or("—".into()),
            r.summary
                .failure_stress_MPa
                .map(|v| format!("{v:.2}"))
                .unwrap_or("—".into()),
            seq.iter()
                .map(|(n, s)| format!("{n} ({s:.1})"))
                .collect::<Vec<_>>()
                .join(" → "),
            r.summary.broken_bonds
        ));
    }
    // The load test.
    for r in &tests {
        let seq: Vec<String> = sequence(r).into_iter().map(|s| s.0).collect();
        let ok = seq.len() == 4
            && seq[0] == "top"
            && seq[1..3].contains(&"left".to_string())
            && seq[1..3].contains(&"right".to_string())
            && seq[3] == "bottom";
        so.checks.push(Check::new(
            format!("{}: first crack at the crown, under the pad", r.name),
            "top",
            seq.first().cloned().unwrap_or("no crack".into()),
            "exact",
            seq.first().is_some_and(|s| s == "top"),
        ));
        // Asserted by the full run only: the ring is symmetric left–right (and nearly top–bottom),
        // so which sector cracks after the crown is decided by rounding (see the text).
        so.checks.push(
            Check::new(
                format!("{}: crack sequence", r.name),
                "top → sides (left, right) → bottom",
                if seq.is_empty() {
                    "no crack".into()
                } else if ok {
                    seq.join(" → ")
                } else {
                    format!("{}: not reproduced", seq.join(" → "))
                },
                "exact order",
                ok,
            )
            .full_only(),
        );
        // Pad stress vs load-point displacement, crack events marked.
        let disp = column(r, col::LOAD_POINT);
        let stress = column(r, col::STRESS);
        let steps = column(r, col::STEP);
        let mut series = vec![Series::line(
            "pad stress",
            disp.iter()
                .map(|d| d.abs())
                .zip(stress.iter().copied())
                .collect(),
        )];
        for loc in ["top", "left", "right", "bottom"] {
            let pts: Vec<(f64, f64)> = r
                .summary
                .crack_sequence
                .iter()
                .flatten()
                .filter(|e| e.location.name() == loc)
                .take(1)
                .map(|e| {
                    let i = steps
                        .iter()
                        .position(|&s| s >= e.step as f64)
                        .unwrap_or(steps.len().saturating_sub(1));
                    (
                        disp.get(i).map(|d| d.abs()).unwrap_or(f64::NAN),
                        e.stress_MPa,
                    )
                })
                .collect();
            series.push(Series::points(format!("first crack {loc}"), pts));
        }
        draw(
            ctx,
            &mut so,
            &format!("{}_stress", r.name),
            &Chart {
                title: format!(
                    "Lining load test {}: pad stress, first crack per sector",
                    grade(r)
                ),
                x_label: "load-point displacement (mm)".into(),
                y_label: "pad stress (MPa)".into(),
                series,
            },
        )?;
    }
    if !rocks.is_empty() {
        draw(
            ctx,
            &mut so,
            "rock_stress",
            &Chart {
                title: "Lining in granite: in-situ stress vs boundary displacement".into(),
                x_label: "boundary displacement (mm)".into(),
                y_label: "in-situ stress (MPa)".into(),
                series: rocks
                    .iter()
                    .map(|r| {
                        let d = column(r, col::LOAD_POINT);
                        let s = column(r, col::STRESS);
                        Series::line(
                            r.name.trim_start_matches("rock_").to_string(),
                            d.iter().map(|x| x.abs()).zip(s).collect(),
                        )
                    })
                    .collect(),
            },
        )?;
    }
    let paper = |lam: f64| -> f64 {
        if (lam - 0.5).abs() < 1e-9 {
            51.0
        } else if (lam - 2.0).abs() < 1e-9 {
            40.0
        } else {
            56.0
        }
    };
    for r in &rocks {
        let ScenarioSpec::LiningInRock(l) = &r.spec.scenario else {
            continue;
        };
        let g = grade(r);
        let fc = r.summary.first_crack_stress_MPa;
        let fs = r.summary.failure_stress_MPa;
        let fmt = |v: Option<f64>| v.map(|v| format!("{v:.1} MPa")).unwrap_or("none".into());
        if g == "C60" {
            so.checks.push(Check::reported(
                format!("{}: first crack (in-situ stress)", r.name),
                "≈ 30 MPa (paper)",
                format!("{}: not reproduced", fmt(fc)),
            ));
            so.checks.push(Check::reported(
                format!(
                    "{}: complete failure (four through-thickness cracks)",
                    r.name
                ),
                format!("{} MPa (paper, λ = {})", paper(l.lambda), l.lambda),
                format!(
                    "{}{}",
                    fmt(fs),
                    if fs.is_none() {
                        " before the 60 MPa stop"
                    } else {
                        ": not reproduced"
                    }
                ),
            ));
        } else {
            so.checks.push(Check::reported(
                format!("{}: first crack / failure", r.name),
                "C100: cracks at about C60's stress, far less cracking (paper)",
                format!(
                    "first crack {}, failure {}, {} broken bonds",
                    fmt(fc),
                    fmt(fs),
                    r.summary.broken_bonds
                ),
            ));
        }
    }
    // Final damage pictures.
    for r in runs.values() {
        if let Some(d) = &r.damage {
            let rel = format!("{}/{}_damage", ctx.slug, r.name);
            plot::draw_damage(d, &ctx.out.join(&rel))?;
            so.plots.push(rel);
        }
    }
    so.text.push(
        "The lining load test: a C60 ring (inner radius 2.7 m, 0.3 m thick, 1 m long; the paper's \
         dimensions were in a missing figure), the crown pad driven down at a constant 5 mm/s, the \
         invert held. A sector cracks when it holds max(2, 0.3 × thickness/D) broken bonds. The \
         lining in granite: the ring in a 15 m elastic granite block whose face particles move as \
         the infinite rock around the elastic lined opening would (the far-field boundary, \
         src/closed_form.rs) under σ_v and σ_h = λ σ_v; in-situ stress = σ_v, the far field the top \
         face's reaction carries, up to 60 MPa in the larger of the two; complete failure = four \
         through-thickness cracks (hinges). The crack order after the \
         crown is not a robust result of this model: the ring and its loads are symmetric left–right \
         and nearly top–bottom (an elastic ring under two opposite loads has its largest moments \
         under both loads, then at the sides), so the next sector is decided by rounding-level \
         differences. With the paper's shear force this spec gave top → bottom → right (peak \
         208.457 kN); with the variational one (the default) top → bottom → right → left (peak \
         106 kN). The invert support's width decides it (`scenario.support_half_angle_deg`: 20° \
         and 30° give top → bottom, 45° and 60° top → right → left with no bottom crack before \
         the load falls to 20%); the paper's width is in its missing Fig. 14b. \
         --quick therefore asserts the first crack at the crown only and shows the full order \
         check; the full run asserts the order. The lining in rock fails at lower stresses than the paper's ~30 / 56 MPa; \
         nothing was tuned to it (docs/model.md)."
            .into(),
    );
    so.text.push(table);
    Ok(so)
}
