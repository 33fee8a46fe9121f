//! The elastic and micro-parameter studies: E and ν recovered, one bond through the law
//! (Fig. 3), and the paper's Tables 2–4.

use super::{column, draw, run_study, Ctx, Runs};
use crate::validate::plot::{Chart, Series};
use crate::validate::{Check, RunResult, StudyOut};
use anyhow::Result;
use dlsm::params::{micro_params, QuasiBrittleFactors, BETA};
use dlsm::sim::Column;
use dlsm::spec::ScenarioSpec;
use std::fs;

pub(super) fn elasticity(ctx: &Ctx, runs: &Runs) -> Result<StudyOut> {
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
        let ax = column(r, Column::AxialStrain);
        let st = column(r, Column::Stress);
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
            let t = column(r, Column::Time);
            let l = column(r, Column::Load);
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

pub(super) fn bond_law(ctx: &Ctx, _: &Runs) -> Result<StudyOut> {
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

pub(super) fn tables(ctx: &Ctx, _: &Runs) -> Result<StudyOut> {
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
