//! The lining studies: the lining test and the linings in rock, with their crack sequences.

use super::{column, draw, run_study, Ctx, Runs};
use crate::validate::plot::{self, Chart, Series};
use crate::validate::{Check, RunResult, StudyOut};
use anyhow::Result;
use dlsm::sim::Column;
use dlsm::spec::ScenarioSpec;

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

pub(super) fn linings(ctx: &Ctx, runs: &Runs) -> Result<StudyOut> {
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
        let disp = column(r, Column::LoadPoint);
        let stress = column(r, Column::Stress);
        let steps = column(r, Column::Step);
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
                        let d = column(r, Column::LoadPoint);
                        let s = column(r, Column::Stress);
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
    if let Some(t) = orientation_table(&rocks) {
        so.text.push(t);
    }
    if let Some(t) = particle_size_table(&rocks) {
        so.text.push(t);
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
         lining in granite: the ring and 1 m of elastic granite around it in a disc, the infinite \
         rock beyond as its far field and its stiffness on the disc's edge (the exterior boundary, \
         src/exterior.rs; the specs that name `far_field` use a 15 m block whose face particles \
         move as the infinite rock around the elastic lined opening would), begun from the \
         lattice's elastic equilibrium below the first crack; in-situ stress = σ_v, the far field \
         as driven, until σ_v is 10% past complete failure (four through-thickness cracks, \
         hinges) or 60 MPa in the larger of the two. The crack order after the \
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

/// (λ, orientation in degrees, first crack and failure σ_v in MPa) of one lining in rock.
type Turned = (f64, f64, Option<f64>, Option<f64>);

/// The C60 lining in rock's stresses by λ and lattice orientation, and the mirror pairs. Swapping
/// x and y turns λ into 1/λ (σ_v of λ = 0.5 is σ_h = 2σ_v of λ = 2) and a lattice turned by φ
/// into one turned by 30° − φ (its rows at 90° − φ, and the lattice repeats every 60°): λ = 0.5 at
/// φ and λ = 2 at 30° − φ are the same problem, mirrored, up to where the lattice's sites fall
/// against the opening's centre.
fn orientation_table(rocks: &[&RunResult]) -> Option<String> {
    let c60: Vec<Turned> = rocks
        .iter()
        .filter(|r| r.spec.material.grade.is_some_and(|g| g.name() == "C60"))
        .filter_map(|r| match &r.spec.scenario {
            ScenarioSpec::LiningInRock(l) => Some((
                l.lambda,
                r.spec.lattice.orientation_deg,
                r.summary.first_crack_stress_MPa,
                r.summary.failure_stress_MPa,
            )),
            _ => None,
        })
        .collect();
    let find = |lam: f64, phi: f64| {
        c60.iter()
            .find(|c| (c.0 - lam).abs() < 1e-9 && (c.1 - phi).abs() < 1e-9)
    };
    let turns = [0.0, 15.0, 30.0];
    if !turns.iter().any(|&p| p > 0.0 && find(1.0, p).is_some()) {
        return None;
    }
    let f = |v: Option<f64>| v.map_or("—".to_string(), |v| format!("{v:.2}"));
    let mut t = String::from(
        "C60 lining in granite by lattice orientation, first crack / failure σ_v (MPa):\n\n| λ | 0° | 15° | 30° | failure, largest over smallest |\n|---|---|---|---|---|\n",
    );
    for lam in [0.5, 1.0, 2.0] {
        let cells: Vec<Option<&Turned>> = turns.iter().map(|&p| find(lam, p)).collect();
        let fails: Vec<f64> = cells.iter().flatten().filter_map(|c| c.3).collect();
        let spread = if fails.len() > 1 {
            let (lo, hi) = fails.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &v| {
                (lo.min(v), hi.max(v))
            });
            format!("{:.2}", hi / lo)
        } else {
            "—".into()
        };
        t.push_str(&format!(
            "| {lam} | {} | {spread} |\n",
            cells
                .iter()
                .map(|c| c.map_or("—".into(), |c| format!("{} / {}", f(c.2), f(c.3))))
                .collect::<Vec<_>>()
                .join(" | ")
        ));
    }
    t.push_str(
        "\nMirror pairs: λ = 0.5 at φ against λ = 2 at 30° − φ, in the larger in-situ stress (σ_v of λ = 0.5, σ_h = 2σ_v of λ = 2):\n\n| λ = 0.5 at | λ = 2 at | first crack (MPa) | failure (MPa) | failure difference |\n|---|---|---|---|---|\n",
    );
    for phi in turns {
        let (Some(a), Some(b)) = (find(0.5, phi), find(2.0, 30.0 - phi)) else {
            continue;
        };
        let major = |v: Option<f64>| v.map(|v| 2.0 * v);
        let diff = match (a.3, major(b.3)) {
            (Some(x), Some(y)) => format!("{:+.1}%", 100.0 * (y / x - 1.0)),
            _ => "—".into(),
        };
        t.push_str(&format!(
            "| {phi}° | {}° | {} / {} | {} / {} | {diff} |\n",
            30.0 - phi,
            f(a.2),
            f(major(b.2)),
            f(a.3),
            f(major(b.3)),
        ));
    }
    t.push_str(
        "\nThe mirror pairs differ by what the lattice's placement against the opening changes; \
         the spread along a row of the first table is the regular lattice's anisotropy in where \
         and when its ring cracks through (a lattice direction radial at the crown or not): \
         the irregular lattice is the remedy.\n",
    );
    Some(t)
}

/// The C60 lining in rock at λ = 1 (the lattice unturned) by particle size: first crack, the
/// ring's four half-depth cracks (hinges) and its four through-cracks (failure).
fn particle_size_table(rocks: &[&RunResult]) -> Option<String> {
    let mut by_d: Vec<(f64, &RunResult)> = rocks
        .iter()
        .filter(|r| r.spec.material.grade.is_some_and(|g| g.name() == "C60"))
        .filter(|r| r.spec.lattice.orientation_deg == 0.0)
        .filter(|r| matches!(&r.spec.scenario, ScenarioSpec::LiningInRock(l) if l.lambda == 1.0))
        .map(|r| (r.spec.particle_size_mm, *r))
        .collect();
    if by_d.len() < 2 {
        return None;
    }
    by_d.sort_by(|a, b| b.0.total_cmp(&a.0));
    let f = |v: Option<f64>| v.map_or("—".to_string(), |v| format!("{v:.2}"));
    let mut t = String::from(
        "C60 lining in granite, λ = 1, by particle size (σ_v, MPa): the first crack, four cracks \
         through half the lining (`hinge_stress_MPa`) and four through it (failure):\n\n\
         | D (mm) | particles through the lining | first crack | four hinges | failure | steps |\n\
         |---|---|---|---|---|---|\n",
    );
    for (d, r) in &by_d {
        let s = &r.summary;
        t.push_str(&format!(
            "| {d} | {:.0} | {} | {} | {} | {} |\n",
            300.0 / d,
            f(s.first_crack_stress_MPa),
            f(s.hinge_stress_MPa),
            f(s.failure_stress_MPa),
            s.steps
        ));
    }
    t.push_str(
        "\nNone of the three is converged in D. The elastic onset is (the first bond at δ₁ within \
         4% at every D); what rises is the load to grow it into cracks: a finer ring has more \
         bonds to break per crack, and the default unregularised law's dissipation per crack \
         area moves with D (with `energy_regularised` the hinges move by 10% over D = 100–25 mm \
         instead of 32%; docs/model.md, \"Lining in rock\"). The through-crack is the least \
         stable: the last layers of the thickness are what the lattice decides.\n",
    );
    Some(t)
}
