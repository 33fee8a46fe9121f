//! The lining in exterior rock on the irregular lattice, measured (docs/model.md, "The irregular
//! lattice in the lining"): the ring's inner and outer faces are circles of nodes, not the
//! regular lattice's staircase, and no bond direction is preferred. The regular lattice's ring
//! cracks first at 15.2 MPa (λ = 1, D = 100 mm) where the continuum's Poisson split at a smooth
//! inner face puts the onset near 23 MPa, and its λ = 0.5 and λ = 2 (mirror images) fail a factor
//! two apart.
//!
//! The run: C60 lining (2.7 / 3.0 m) and 1 m of elastic granite, the infinite rock beyond as
//! src/exterior.rs's forces on the disc's outermost nodes, the far field raised at a constant
//! rate from rest; each quarter of the ring "cracks" when it holds max(2, 0.3 t / D) broken bonds
//! (the regular lattice's rule). A measurement, not yet a check:
//! `cargo test --release --test irregular_lining -- --ignored --nocapture`
//! (`DLSM_LAMBDA=0.5,1,2`, `DLSM_D_MM=100`, `DLSM_SEEDS=1`; `DLSM_STRETCH_AT_MPA=5` also lists
//! the lining's most stretched bonds at that σ_v; `DLSM_VOLUMETRIC=1` the candidate mechanics of
//! src/irregular/volumetric.rs, `DLSM_REGULARISED=1` with its bonds regularised).

use dlsm::closed_form::PlaneElastic;
use dlsm::cluster::Fade;
use dlsm::exterior::ExteriorRock;
use dlsm::geometry::{Region, Shape};
use dlsm::irregular::mechanics::{IrregularModel, MechanicsOptions, NodeMaterial, StiffnessRule};
use dlsm::irregular::step::{IrregularState, IrregularStepper};
use dlsm::irregular::volumetric::{
    VolumetricModel, VolumetricOptions, VolumetricState, VolumetricStepper,
};
use dlsm::irregular::{place_nodes, triangulate, Bonds, Nodes};
use dlsm::material::{Grade, Plane};
use dlsm::model::{BcRule, Dof};

const R_IN_M: f64 = 2.7;
const R_OUT_M: f64 = 3.0;
const ROCK_M: f64 = 1.0;
/// σ_v per second from rest: twice the regular lattice's 5 mm/s on its 15 m block (35 MPa/s),
/// whose adaptive runs load faster still within 2%.
const PA_PER_S: f64 = 70e6;

/// σ_v (MPa) at each quarter's crack, by top, left, bottom, right, and at the first broken bond.
#[derive(Debug)]
struct Cracking {
    /// σ_v at the first damage in the lining, and that bond's midpoint radius (m), angle from
    /// the crown (°) and angle to the radial direction (°).
    onset_mpa: f64,
    onset_at: [f64; 3],
    first_broken_mpa: f64,
    quarters_mpa: [Option<f64>; 4],
    nodes: usize,
    bonds: usize,
    steps: usize,
}

/// `DLSM_VOLUMETRIC=1`: the candidate mechanics (src/irregular/volumetric.rs) instead of the
/// DLSM springs.
fn volumetric() -> bool {
    std::env::var("DLSM_VOLUMETRIC").is_ok_and(|v| v == "1")
}

/// `DLSM_REGULARISED=1`: the candidate's bonds regularised to G_F per crack area (the paper's
/// law, unregularised, otherwise).
fn regularised() -> bool {
    std::env::var("DLSM_REGULARISED").is_ok_and(|v| v == "1")
}

/// The lattice's geometry as both mechanics share it, with each bond's peak stretch.
struct Geometry {
    x: Vec<f64>,
    y: Vec<f64>,
    on_face: Vec<bool>,
    a: Vec<u32>,
    b: Vec<u32>,
    n: Vec<[f64; 2]>,
    len: Vec<f64>,
    peak: Vec<f64>,
}

impl Geometry {
    fn of(nodes: &Nodes, bonds: &Bonds, peak: Vec<f64>) -> Geometry {
        let n = (0..bonds.a.len())
            .map(|k| {
                let (i, j) = (bonds.a[k] as usize, bonds.b[k] as usize);
                let l = bonds.length_m[k];
                [(nodes.x[j] - nodes.x[i]) / l, (nodes.y[j] - nodes.y[i]) / l]
            })
            .collect();
        Geometry {
            x: nodes.x.clone(),
            y: nodes.y.clone(),
            on_face: nodes.on_face.clone(),
            a: bonds.a.clone(),
            b: bonds.b.clone(),
            n,
            len: bonds.length_m.clone(),
            peak,
        }
    }
}

/// Either mechanics with its state (one per run: their sizes may differ).
#[allow(clippy::large_enum_variant)]
enum Ring {
    Dlsm(IrregularStepper, IrregularState),
    Volumetric(VolumetricStepper, VolumetricState),
}

impl Ring {
    fn peaks(&self) -> Vec<f64> {
        match self {
            Ring::Dlsm(s, _) => s.model.peak.clone(),
            Ring::Volumetric(s, _) => s.model.envelope.iter().map(|e| e[1] * e[0]).collect(),
        }
    }
    fn rules(&mut self) -> &mut Vec<BcRule> {
        match self {
            Ring::Dlsm(s, _) => &mut s.rules,
            Ring::Volumetric(s, _) => &mut s.rules,
        }
    }
    fn bc(&mut self) -> &mut Vec<u32> {
        match self {
            Ring::Dlsm(s, _) => &mut s.bc,
            Ring::Volumetric(s, _) => &mut s.bc,
        }
    }
    /// One step under the exterior's forces at σ_v = `p_v`; its Δt.
    fn step(&mut self, ext: &ExteriorRock, p_v: f64) -> f64 {
        match self {
            Ring::Dlsm(s, st) => {
                ext.apply(p_v, &st.ux, &st.uy, &mut s.rules);
                s.step(st, 0.0, false);
                s.dt
            }
            Ring::Volumetric(s, st) => {
                ext.apply(p_v, &st.ux, &st.uy, &mut s.rules);
                s.step(st, 0.0);
                s.dt
            }
        }
    }
    fn state(&self) -> (&[f64], &[f64], &[f32]) {
        match self {
            Ring::Dlsm(_, st) => (&st.ux, &st.uy, &st.damage),
            Ring::Volumetric(_, st) => (&st.ux, &st.uy, &st.damage),
        }
    }
}

fn run(lambda: f64, d_m: f64, seed: u64, stop_mpa: f64) -> Cracking {
    let rb = R_OUT_M + ROCK_M;
    let geom = dlsm::geometry::Geometry {
        regions: vec![
            Region::solid(
                Shape::Circle {
                    cx: 0.0,
                    cy: 0.0,
                    r: rb,
                },
                0,
            ),
            Region::solid(
                Shape::Circle {
                    cx: 0.0,
                    cy: 0.0,
                    r: R_OUT_M,
                },
                1,
            ),
            Region::cut(Shape::Circle {
                cx: 0.0,
                cy: 0.0,
                r: R_IN_M,
            }),
        ],
    };
    let nodes = place_nodes(&geom, [-rb, -rb, rb, rb], d_m, 0.8, seed).expect("nodes");
    let bonds = triangulate(&nodes, &geom).expect("bonds");
    let (granite, c60) = (Grade::Granite.properties(), Grade::C60.properties());
    let materials = [
        NodeMaterial {
            macro_: granite,
            law: None,
        },
        NodeMaterial::concrete(c60, &dlsm::params::QuasiBrittleFactors::default()),
    ];
    let mut lattice = if volumetric() {
        let model = VolumetricModel::new(
            &nodes,
            &bonds,
            &materials,
            VolumetricOptions {
                plane: Plane::Strain,
                thickness_m: 1.0,
                energy_regularised: regularised(),
                closure: true,
                friction: 0.6,
            },
        );
        let stepper = VolumetricStepper::new(model, 0.5);
        let state = VolumetricState::new(&stepper.model);
        Ring::Volumetric(stepper, state)
    } else {
        let model = IrregularModel::new(
            &nodes,
            &bonds,
            &materials,
            MechanicsOptions {
                plane: Plane::Strain,
                thickness_m: 1.0,
                rule: StiffnessRule::Facet,
                second_order: true,
                fade: Fade::new(0.5, 0.3),
                closure: true,
                friction: 0.6,
                energy_regularised: false,
                calibrated: true,
            },
        )
        .expect("model");
        let stepper = IrregularStepper::new(model, 2, 0.5);
        let state = IrregularState::new(&stepper.model);
        Ring::Dlsm(stepper, state)
    };
    let g = Geometry::of(&nodes, &bonds, lattice.peaks());
    let ring: Vec<(u32, f64, f64)> = (0..g.x.len())
        .filter(|&p| g.on_face[p] && libm::hypot(g.x[p], g.y[p]) > rb - 1e-6)
        .map(|p| (p as u32, g.x[p], g.y[p]))
        .collect();
    let rock = PlaneElastic::new(
        granite.youngs_modulus_pa,
        granite.poisson_ratio,
        Plane::Strain,
    );
    let ext = ExteriorRock::new(&ring, rock, lambda, 0.0, 1.0, PA_PER_S);
    *lattice.rules() = vec![
        BcRule {
            x: Dof::Force(0.0),
            y: Dof::Force(0.0)
        };
        ring.len()
    ];
    for (k, &(p, _, _)) in ring.iter().enumerate() {
        lattice.bc()[p as usize] = k as u32;
    }
    // The lining's bonds by quarter of the midpoint's angle from the crown.
    let quarter: Vec<Option<usize>> = (0..g.a.len())
        .map(|k| {
            let (i, j) = (g.a[k] as usize, g.b[k] as usize);
            if nodes.material[i] != 1 && nodes.material[j] != 1 {
                return None;
            }
            let (x, y) = (0.5 * (g.x[i] + g.x[j]), 0.5 * (g.y[i] + g.y[j]));
            let deg = libm::atan2(y, x).to_degrees().rem_euclid(360.0);
            Some(match deg {
                d if (45.0..135.0).contains(&d) => 0,
                d if (135.0..225.0).contains(&d) => 1,
                d if (225.0..315.0).contains(&d) => 2,
                _ => 3,
            })
        })
        .collect();
    let needed = (0.3 * (R_OUT_M - R_IN_M) / d_m).max(2.0) as usize;
    let ramp = 2000.0;
    let (mut loaded_s, mut steps) = (0.0, 0);
    let mut reported = false;
    let mut out = Cracking {
        onset_mpa: f64::NAN,
        onset_at: [f64::NAN; 3],
        first_broken_mpa: f64::NAN,
        quarters_mpa: [None; 4],
        nodes: g.x.len(),
        bonds: g.a.len(),
        steps: 0,
    };
    loop {
        steps += 1;
        let rate = (steps as f64 / ramp).min(1.0);
        let p_v = PA_PER_S * loaded_s;
        loaded_s += rate * lattice.step(&ext, p_v);
        if steps % 50 != 0 {
            continue;
        }
        let (ux, uy, damage) = lattice.state();
        let mut counts = [0usize; 4];
        for (k, q) in quarter.iter().enumerate() {
            if let Some(q) = q {
                if damage[k] >= 0.999 {
                    counts[*q] += 1;
                }
            }
        }
        let mpa = p_v / 1e6;
        if std::env::var("DLSM_STRETCH_AT_MPA")
            .is_ok_and(|v| v.parse().is_ok_and(|at: f64| !reported && mpa >= at))
        {
            reported = true;
            report_stretches(&g, ux, uy, &quarter, mpa, d_m);
        }
        if out.onset_mpa.is_nan() {
            if let Some(k) = (0..g.a.len()).find(|&k| quarter[k].is_some() && damage[k] > 0.0) {
                let (i, j) = (g.a[k] as usize, g.b[k] as usize);
                let (x, y) = (0.5 * (g.x[i] + g.x[j]), 0.5 * (g.y[i] + g.y[j]));
                let r = libm::hypot(x, y);
                let cos_radial = ((g.n[k][0] * x + g.n[k][1] * y) / r).abs().min(1.0);
                out.onset_mpa = mpa;
                out.onset_at = [
                    r,
                    (90.0 - libm::atan2(y, x).to_degrees()).rem_euclid(360.0),
                    libm::acos(cos_radial).to_degrees(),
                ];
            }
        }
        if out.first_broken_mpa.is_nan() && counts.iter().sum::<usize>() > 0 {
            out.first_broken_mpa = mpa;
        }
        for (at, &n) in out.quarters_mpa.iter_mut().zip(&counts) {
            if at.is_none() && n >= needed {
                *at = Some(mpa);
            }
        }
        if out.quarters_mpa.iter().all(Option::is_some) || mpa > stop_mpa {
            break;
        }
    }
    out.steps = steps;
    out
}

/// The lining's bonds' stretch over their peak at σ_v = `mpa`: the largest, and the mean of the
/// near-radial ones (within 20° of the radius) by radial layer, against the continuum's radial
/// strain at a free inner face, ν(1 + ν)|σ_θ| / E with σ_θ = −0.955 σ_v (the closed form at λ = 1).
fn report_stretches(
    m: &Geometry,
    ux: &[f64],
    uy: &[f64],
    quarter: &[Option<usize>],
    mpa: f64,
    d_m: f64,
) {
    let c60 = Grade::C60.properties();
    let nu = c60.poisson_ratio;
    let continuum = nu * (1.0 + nu) * 0.955 * mpa * 1e6 / c60.youngs_modulus_pa;
    let mut rows = Vec::new();
    let layers = ((R_OUT_M - R_IN_M) / (0.5 * d_m)).ceil() as usize;
    let mut by_layer = vec![(0.0, 0usize); layers];
    for (k, _) in quarter.iter().enumerate().filter(|(_, q)| q.is_some()) {
        let (i, j) = (m.a[k] as usize, m.b[k] as usize);
        let un = (ux[j] - ux[i]) * m.n[k][0] + (uy[j] - uy[i]) * m.n[k][1];
        let ratio = un / m.peak[k];
        let (x, y) = (0.5 * (m.x[i] + m.x[j]), 0.5 * (m.y[i] + m.y[j]));
        let r = libm::hypot(x, y);
        let off = libm::acos(((m.n[k][0] * x + m.n[k][1] * y) / r).abs().min(1.0)).to_degrees();
        let strain = un / m.len[k];
        rows.push((ratio, r, off, strain, m.on_face[i] || m.on_face[j]));
        if off < 20.0 && r < R_OUT_M {
            let l = (((r - R_IN_M) / (0.5 * d_m)) as usize).min(layers - 1);
            by_layer[l].0 += strain;
            by_layer[l].1 += 1;
        }
    }
    rows.sort_by(|a, b| b.0.total_cmp(&a.0));
    eprintln!("σ_v {mpa:.2} MPa: continuum radial strain at the inner face {continuum:.2e}; largest stretch / peak:");
    for (ratio, r, off, strain, face) in rows.iter().take(8) {
        eprintln!(
            "  {ratio:.3} at r {r:.3} m, {off:.0}° off radial, strain {strain:.2e}{}",
            if *face { ", a face node's" } else { "" }
        );
    }
    let means: Vec<String> = by_layer
        .iter()
        .enumerate()
        .map(|(l, &(s, n))| {
            format!(
                "{:.2}–{:.2} m: {:.2e} ({n})",
                R_IN_M + 0.5 * d_m * l as f64,
                R_IN_M + 0.5 * d_m * (l + 1) as f64,
                if n > 0 { s / n as f64 } else { f64::NAN }
            )
        })
        .collect();
    eprintln!(
        "  near-radial bonds' mean strain by layer: {}",
        means.join("; ")
    );
}

fn env_list(name: &str, default: &[f64]) -> Vec<f64> {
    std::env::var(name)
        .ok()
        .map(|v| v.split(',').filter_map(|x| x.parse().ok()).collect())
        .unwrap_or_else(|| default.to_vec())
}

#[test]
#[ignore]
fn irregular_lining_in_exterior_rock_first_cracks() {
    for d_mm in env_list("DLSM_D_MM", &[100.0]) {
        for seed in env_list("DLSM_SEEDS", &[1.0]) {
            for lambda in env_list("DLSM_LAMBDA", &[1.0, 0.5, 2.0]) {
                let t = std::time::Instant::now();
                let c = run(lambda, d_mm * 1e-3, seed as u64, 45.0);
                let major = |v: f64| v * lambda.max(1.0);
                let q = c
                    .quarters_mpa
                    .map(|v| v.map_or("—".to_string(), |v| format!("{v:.2}")));
                let first_quarter = c
                    .quarters_mpa
                    .iter()
                    .flatten()
                    .fold(f64::INFINITY, |a, &b| a.min(b));
                let last_quarter = c
                    .quarters_mpa
                    .iter()
                    .flatten()
                    .fold(0.0f64, |a, &b| a.max(b));
                eprintln!(
                    "D {d_mm} mm, seed {seed}, λ {lambda}: {} nodes, {} bonds; first damage at σ_v {:.2} MPa (r {:.3} m, {:.0}° from the crown, {:.0}° off radial); first broken bond at σ_v {:.2} MPa; quarters cracked (top, left, bottom, right) at σ_v {q:?}; first / last quarter in the major stress {:.2} / {:.2} MPa; {} steps, {:.0} s",
                    c.nodes,
                    c.bonds,
                    c.onset_mpa,
                    c.onset_at[0],
                    c.onset_at[1],
                    c.onset_at[2],
                    c.first_broken_mpa,
                    major(first_quarter),
                    major(last_quarter),
                    c.steps,
                    t.elapsed().as_secs_f64()
                );
            }
        }
    }
}
