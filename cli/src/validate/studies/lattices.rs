//! Study 10: the regular lattice against the irregular one, the same notched block and beam on
//! both, side by side (their curves, their final damage, what each reads). The lining test is
//! refused on the irregular lattice (docs/model.md), the lining in rock not built on it yet.

use super::{draw, run_study, xy, Ctx, Runs};
use crate::validate::plot::{self, Chart, Series};
use crate::validate::{Check, RunResult, StudyOut};
use anyhow::Result;
use dlsm::sim::Column;
use dlsm::spec::ScenarioSpec;
use std::fmt::Write as _;

/// The lattice a run is on, as the report names it.
fn lattice(r: &RunResult) -> &'static str {
    if r.spec.lattice.is_irregular() {
        "irregular"
    } else {
        "regular"
    }
}

/// The scenario's short name: the case names' stem (`block_regular` → "block").
fn scenario(r: &RunResult) -> &str {
    r.name.split('_').next().unwrap_or(&r.name)
}

/// ϑ σ_t of a run's material (MPa): the quasi-brittle law's peak stress.
fn theta_sigma_t(r: &RunResult) -> f64 {
    let theta = match &r.spec.law {
        dlsm::spec::LawSpec::QuasiBrittle(q) => q.theta,
        _ => f64::NAN,
    };
    theta * r.spec.material.resolve().tensile_strength_pa / 1e6
}

pub(super) fn lattices(ctx: &Ctx, runs: &Runs) -> Result<StudyOut> {
    let mut so = run_study(
        ctx,
        runs,
        "The regular and the irregular lattice side by side",
    )?;
    let mut table = String::from(
        "| case | lattice | particles | bonds | peak load (kN) | what it reads | steps | wall (s) | energy balance |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut rs: Vec<&RunResult> = runs.values().collect();
    rs.sort_by(|a, b| a.name.cmp(&b.name));
    for r in &rs {
        let s = &r.summary;
        let reads = match &r.spec.scenario {
            ScenarioSpec::Uniaxial(_) => format!(
                "ligament strength {:.3} MPa ({:.3} ϑσ_t)",
                s.tensile_strength_MPa.unwrap_or(f64::NAN),
                s.tensile_strength_MPa.unwrap_or(f64::NAN) / theta_sigma_t(r)
            ),
            ScenarioSpec::ThreePointBending(_) => format!(
                "CMOD at peak {:.4} mm",
                s.cmod_at_peak_mm.unwrap_or(f64::NAN)
            ),
            _ => String::new(),
        };
        writeln!(
            table,
            "| {} | {} | {} | {} | {:.3} | {reads} | {} | {:.1} | {:.2e} |",
            r.name,
            lattice(r),
            s.particles,
            s.bonds,
            s.peak_load_kN,
            s.steps,
            r.wall_s,
            s.energy_balance_error_max
        )?;
        so.checks.push(Check::new(
            format!("{}: the energy balance closes", r.name),
            "work = stored + dissipated + kinetic",
            format!("largest error {:.2e}", s.energy_balance_error_max),
            "≤ 2%",
            s.energy_balance_error_max <= 0.02,
        ));
    }
    so.text.push(table);
    // One chart per specimen: both lattices' load against the loaded face's travel.
    let mut specimens: Vec<&str> = rs.iter().map(|r| scenario(r)).collect();
    specimens.dedup();
    for sp in specimens {
        let pair: Vec<&&RunResult> = rs.iter().filter(|r| scenario(r) == sp).collect();
        draw(
            ctx,
            &mut so,
            &format!("{sp}_load"),
            &Chart {
                title: format!("{sp}: load against the loaded face's travel, both lattices"),
                x_label: "load-point displacement (mm)".into(),
                y_label: "load (kN)".into(),
                series: pair
                    .iter()
                    .map(|r| Series::line(lattice(r), xy(r, Column::LoadPoint, Column::Load)))
                    .collect(),
            },
        )?;
    }
    for r in &rs {
        if let Some(d) = &r.damage {
            let rel = format!("{}/{}_damage", ctx.slug, r.name);
            plot::draw_damage(d, &ctx.out.join(&rel))?;
            so.plots.push(rel);
        }
    }
    let find = |name: &str| rs.iter().find(|r| r.name == name);
    if let Some(block) = find("block_irregular") {
        let ratio = block.summary.tensile_strength_MPa.unwrap_or(f64::NAN) / theta_sigma_t(block);
        so.checks.push(Check::new(
            "irregular block: the ligament breaks at the bond law's strength",
            "ligament strength near ϑσ_t (the notch's tip concentrates the strain)",
            format!("{ratio:.3} ϑσ_t"),
            "0.8–1.05",
            (0.8..1.05).contains(&ratio),
        ));
    }
    if let (Some(a), Some(b)) = (find("beam_regular"), find("beam_irregular")) {
        so.checks.push(Check::reported(
            "beam: the irregular lattice's peak over the regular one's (D = 10 mm)",
            "the same within the lattices' own errors",
            format!(
                "{:.3} / {:.3} kN = {:.3} (at D = 10 mm the irregular beam is ten nodes deep and about 26% stiffer than at 2.5 mm; docs/model.md)",
                b.summary.peak_load_kN,
                a.summary.peak_load_kN,
                b.summary.peak_load_kN / a.summary.peak_load_kN
            ),
        ));
    }
    so.text.push(
        "The same specimens on the paper's triangular lattice and on the irregular one (nodes at \
         random, at least 0.8 D apart, on the faces and the notches' flanks; Delaunay bonds; \
         rotation-free vector springs and a Voronoi volumetric term; docs/model.md, \"Irregular \
         lattice\"): the page's notched C20 prism at D = 5 mm and the notched C20 beam at \
         D = 10 mm to a CMOD of 0.3 mm. The regular beam runs the static increments, the \
         irregular one explicit steps (the irregular lattice has no static solver). The lining \
         test is refused on the irregular lattice: on its 300 mm wall, three to six nodes thick \
         at D = 100–50 mm, the crown cracks at about twice the thin-ring load and 2.3 times the \
         regular lattice's, not explained yet (docs/model.md, \"The irregular lattice as a \
         run\")."
            .into(),
    );
    Ok(so)
}
