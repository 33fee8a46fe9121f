//! The irregular lattice's fracture energy: a notched block pulled apart dissipates G_F per unit
//! of ligament area with `energy_regularised`, whichever way the crack runs (docs/model.md, "The
//! irregular lattice's fracture energy").

use dlsm::cluster::Fade;
use dlsm::geometry::{Geometry, Region, Shape};
use dlsm::irregular::mechanics::{IrregularModel, MechanicsOptions, NodeMaterial, StiffnessRule};
use dlsm::irregular::step::{IrregularState, IrregularStepper};
use dlsm::irregular::volumetric::{
    VolumetricModel, VolumetricOptions, VolumetricState, VolumetricStepper,
};
use dlsm::irregular::{place_nodes, triangulate};
use dlsm::material::{Grade, Plane};
use dlsm::model::{BcRule, Dof};
use dlsm::params::QuasiBrittleFactors;

const SIDE_M: f64 = 0.1;
const NOTCH_M: f64 = 0.015;
const THICKNESS_M: f64 = 0.1;

/// Options of the lattice against its defaults, for the measurement below.
#[derive(Debug)]
struct Variant {
    /// C20 with this ν and uncalibrated springs (the facet rule's own constants).
    uncalibrated_nu: Option<f64>,
    shear_damage: bool,
    closure: bool,
    /// The candidate mechanics of src/irregular/volumetric.rs instead of the DLSM springs.
    volumetric: bool,
}

impl Variant {
    const DEFAULTS: Variant = Variant {
        uncalibrated_nu: None,
        shear_damage: false,
        closure: true,
        volumetric: false,
    };

    /// `DLSM_NU` (uncalibrated ν), `DLSM_SHEAR_DAMAGE=1`, `DLSM_CLOSURE=0`, `DLSM_VOLUMETRIC=1`.
    fn from_env() -> Variant {
        let var = |k: &str| std::env::var(k).ok();
        Variant {
            uncalibrated_nu: var("DLSM_NU").and_then(|v| v.parse().ok()),
            shear_damage: var("DLSM_SHEAR_DAMAGE").is_some_and(|v| v == "1"),
            closure: var("DLSM_CLOSURE").is_none_or(|v| v != "0"),
            volumetric: var("DLSM_VOLUMETRIC").is_some_and(|v| v == "1"),
        }
    }
}

/// Either mechanics with its state, as the pull drives them (one per run: their sizes may differ).
#[allow(clippy::large_enum_variant)]
enum Pulled {
    Dlsm(IrregularStepper, IrregularState),
    Volumetric(VolumetricStepper, VolumetricState),
}

impl Pulled {
    fn bc(&mut self) -> &mut Vec<u32> {
        match self {
            Pulled::Dlsm(s, _) => &mut s.bc,
            Pulled::Volumetric(s, _) => &mut s.bc,
        }
    }
    fn rules(&mut self) -> &mut Vec<BcRule> {
        match self {
            Pulled::Dlsm(s, _) => &mut s.rules,
            Pulled::Volumetric(s, _) => &mut s.rules,
        }
    }
    /// One step; its dissipation.
    fn step(&mut self, rate: f64) -> f64 {
        match self {
            Pulled::Dlsm(s, st) => s.step(st, rate, false).dissipated,
            Pulled::Volumetric(s, st) => s.step(st, rate).dissipated,
        }
    }
    fn node_force(&self, p: usize) -> [f64; 2] {
        match self {
            Pulled::Dlsm(s, _) => s.node_force(p),
            Pulled::Volumetric(s, _) => s.node_force(p),
        }
    }
    fn time_s(&self) -> f64 {
        match self {
            Pulled::Dlsm(_, st) => st.time_s,
            Pulled::Volumetric(_, st) => st.time_s,
        }
    }
    fn damage(&self) -> &[f32] {
        match self {
            Pulled::Dlsm(_, st) => &st.damage,
            Pulled::Volumetric(_, st) => &st.damage,
        }
    }
}

/// What a pulled notched block gave.
#[derive(Debug)]
struct Fracture {
    peak_n: f64,
    dissipated_j: f64,
    ligament_m: f64,
    steps: usize,
    /// Bonds broken within 2 D of the notches' line, and elsewhere; and those past half damage.
    broken_near: usize,
    broken_far: usize,
    opened_near: usize,
    opened_far: usize,
    /// The last load over the peak.
    last_share: f64,
}

/// A C20 square with two line notches at mid-length across `axis`, pulled along `axis` at
/// `v_m_s` until the load falls below `stop_share` of its peak (or the pulled face has travelled
/// 0.4 mm).
fn pull(
    d_m: f64,
    seed: u64,
    axis: usize,
    v_m_s: f64,
    stop_share: f64,
    variant: &Variant,
) -> Fracture {
    let mid = 0.5 * SIDE_M;
    let notch = |from_low: bool| {
        // Zero-width cuts across the pulled axis, from a face inward.
        let (a0, a1) = if from_low {
            (-d_m, NOTCH_M)
        } else {
            (SIDE_M - NOTCH_M, SIDE_M + d_m)
        };
        if axis == 1 {
            Shape::Rect {
                x0: a0,
                y0: mid,
                x1: a1,
                y1: mid,
            }
        } else {
            Shape::Rect {
                x0: mid,
                y0: a0,
                x1: mid,
                y1: a1,
            }
        }
    };
    let geom = Geometry {
        regions: vec![
            Region::solid(
                Shape::Rect {
                    x0: 0.0,
                    y0: 0.0,
                    x1: SIDE_M,
                    y1: SIDE_M,
                },
                0,
            ),
            Region::cut(notch(true)),
            Region::cut(notch(false)),
        ],
    };
    let nodes = place_nodes(&geom, [0.0, 0.0, SIDE_M, SIDE_M], d_m, 0.8, seed).expect("nodes");
    let bonds = triangulate(&nodes, &geom).expect("bonds");
    let mut c20 = Grade::C20.properties();
    if let Some(nu) = variant.uncalibrated_nu {
        c20.poisson_ratio = nu;
    }
    // The paper's law with ϑ = 1.5, ξ = 0.5, γ = 0.8.
    let material = NodeMaterial::concrete(c20, &QuasiBrittleFactors::default());
    let (xs, ys) = (nodes.x.clone(), nodes.y.clone());
    let mut run = if variant.volumetric {
        let model = VolumetricModel::new(
            &nodes,
            &bonds,
            &[material],
            VolumetricOptions {
                plane: Plane::Stress,
                thickness_m: THICKNESS_M,
                energy_regularised: true,
                closure: variant.closure,
                friction: 0.6,
            },
        );
        let stepper = VolumetricStepper::new(model, 0.5);
        let state = VolumetricState::new(&stepper.model);
        Pulled::Volumetric(stepper, state)
    } else {
        let model = IrregularModel::new(
            &nodes,
            &bonds,
            &[material],
            MechanicsOptions {
                plane: Plane::Stress,
                thickness_m: THICKNESS_M,
                rule: StiffnessRule::Facet,
                second_order: true,
                fade: Fade::new(0.5, 0.3),
                closure: variant.closure,
                friction: 0.6,
                energy_regularised: true,
                calibrated: variant.uncalibrated_nu.is_none(),
            },
        )
        .expect("model");
        let mut stepper = IrregularStepper::new(model, 1, 0.5);
        stepper.shear_damage = variant.shear_damage;
        let state = IrregularState::new(&stepper.model);
        Pulled::Dlsm(stepper, state)
    };
    let coord = |p: usize| if axis == 0 { xs[p] } else { ys[p] };
    let across = |p: usize| if axis == 0 { ys[p] } else { xs[p] };
    let eps = 1e-9;
    let dof = |along: Dof, other: Dof| {
        if axis == 0 {
            BcRule { x: along, y: other }
        } else {
            BcRule { x: other, y: along }
        }
    };
    *run.rules() = vec![
        dof(Dof::Fixed, Dof::Free),
        dof(Dof::Fixed, Dof::Fixed),
        dof(Dof::Velocity(v_m_s), Dof::Free),
    ];
    let nn = xs.len();
    let mut held = Vec::new();
    let mut pulled = Vec::new();
    for p in 0..nn {
        if coord(p) <= eps {
            held.push(p);
            run.bc()[p] = 0;
        } else if coord(p) >= SIDE_M - eps {
            pulled.push(p);
            run.bc()[p] = 2;
        }
    }
    let anchor = *held
        .iter()
        .min_by(|&&a, &&b| across(a).total_cmp(&across(b)))
        .expect("held face");
    run.bc()[anchor] = 1;
    let ramp = 2000.0;
    let (mut peak, mut dissipated) = (0.0f64, 0.0);
    let mut steps = 0;
    let load = |run: &Pulled| -pulled.iter().map(|&p| run.node_force(p)[axis]).sum::<f64>();
    loop {
        steps += 1;
        let rate = (steps as f64 / ramp).min(1.0);
        dissipated += run.step(rate);
        let now = load(&run);
        peak = peak.max(now);
        let travel = v_m_s * run.time_s();
        if (peak > 0.0 && now < stop_share * peak && travel > 2e-5) || travel > 4e-4 {
            break;
        }
    }
    let line = |k: usize| {
        let (i, j) = (bonds.a[k] as usize, bonds.b[k] as usize);
        let c = if axis == 0 {
            0.5 * (xs[i] + xs[j])
        } else {
            0.5 * (ys[i] + ys[j])
        };
        (c - mid).abs() < 2.0 * d_m
    };
    let damage = run.damage();
    let nb = damage.len();
    let count = |near: bool, past: fn(f32) -> bool| {
        (0..nb)
            .filter(|&k| line(k) == near && past(damage[k]))
            .count()
    };
    let broken: fn(f32) -> bool = |d| d >= 0.999;
    let opened: fn(f32) -> bool = |d| d > 0.5;
    let (broken_near, broken_far) = (count(true, broken), count(false, broken));
    let (opened_near, opened_far) = (count(true, opened), count(false, opened));
    let last = load(&run);
    if let Pulled::Volumetric(s, _) = &run {
        let [n, t, node] = s.dissipated_split;
        eprintln!(
            "  dissipated: bonds' normal parts {n:.3} J, tangential {t:.3} J, node terms {node:.3} J"
        );
    }
    Fracture {
        broken_near,
        broken_far,
        opened_near,
        opened_far,
        last_share: last / peak,
        peak_n: peak,
        dissipated_j: dissipated,
        ligament_m: SIDE_M - 2.0 * NOTCH_M,
        steps,
    }
}

/// ϑ σ_t of the C20 law above.
fn micro_strength_pa() -> f64 {
    1.5 * Grade::C20.properties().tensile_strength_pa
}

#[test]
fn a_notched_irregular_block_breaks_across_its_ligament_at_the_same_strength_either_way() {
    let mut strength = [0.0; 2];
    for (axis, s) in strength.iter_mut().enumerate() {
        let f = pull(5e-3, 1, axis, 0.01, 0.5, &Variant::DEFAULTS);
        *s = f.peak_n / (f.ligament_m * THICKNESS_M);
        assert!(
            f.last_share < 0.5,
            "axis {axis}: stopped at {:.2} of the peak",
            f.last_share
        );
        // Past the peak the crack opens on softening bonds between the notches. (Bonds away
        // from them soften too: docs/model.md, "The irregular lattice's fracture energy".)
        assert!(
            f.opened_near > 5,
            "axis {axis}: {} bonds past D = 0.5 between the notches",
            f.opened_near
        );
        // The net section peaks near the bond law's ϑ σ_t, as the regular lattice's (4.55 MPa).
        let share = *s / micro_strength_pa();
        assert!(
            (0.95..1.12).contains(&share),
            "axis {axis}: ligament strength {share:.3} ϑσt"
        );
    }
    let ratio = strength[0] / strength[1];
    assert!((ratio - 1.0).abs() < 0.03, "x over y: {ratio:.4}");
}

/// The candidate mechanics (src/irregular/volumetric.rs) dissipates G_F per ligament area with
/// `energy_regularised`, whichever way the crack runs: seed 3, which the share of
/// `volumetric::FACET_ENERGY_SHARE` was not measured on. Measured with the rotation-free shear
/// (2026-12-22): 1.020 G_F along x, one crack; along y 1.750 G_F, the two notches' cracks running
/// past each other and the strip between them breaking too (docs/model.md, "Fracture energy").
#[test]
#[ignore = "fails: along y the two notches' cracks overlap (1.75 G_F); docs/model.md, \"Fracture energy\""]
fn a_notched_volumetric_block_dissipates_g_f_per_ligament_area_along_x_and_y() {
    let g_f = Grade::C20.properties().fracture_energy_n_m;
    let variant = Variant {
        volumetric: true,
        ..Variant::DEFAULTS
    };
    let mut g = [0.0; 2];
    for (axis, g) in g.iter_mut().enumerate() {
        let f = pull(5e-3, 3, axis, 0.01, 0.01, &variant);
        *g = f.dissipated_j / (f.ligament_m * THICKNESS_M) / g_f;
        println!(
            "axis {axis}: G {:.3} G_F, ligament strength {:.3} ϑσt, broken {} / {} (near the line / away), last load {:.3} of the peak",
            *g,
            f.peak_n / (f.ligament_m * THICKNESS_M) / micro_strength_pa(),
            f.broken_near,
            f.broken_far,
            f.last_share
        );
        assert!(
            f.last_share < 0.02,
            "axis {axis}: the crack did not open through"
        );
        assert!((*g - 1.0).abs() < 0.05, "axis {axis}: G = {:.3} G_F", *g);
        assert!(
            f.broken_far <= 2,
            "axis {axis}: {} bonds broken away from the line",
            f.broken_far
        );
    }
    assert!(
        (g[0] / g[1] - 1.0).abs() < 0.05,
        "x against y: {:.3}",
        g[0] / g[1]
    );
}

/// The fracture energy per ligament area: not yet G_F (docs/model.md, "The irregular lattice's
/// fracture energy"): `cargo test --release --test irregular_fracture -- --ignored --nocapture`,
/// with `DLSM_D_MM` (sizes, default 5,2.5) and the variants of `Variant::from_env`.
#[test]
#[ignore]
fn fracture_energy_per_ligament_area() {
    let g_f = Grade::C20.properties().fracture_energy_n_m;
    let variant = Variant::from_env();
    eprintln!("{variant:?}");
    let sizes: Vec<f64> = std::env::var("DLSM_D_MM")
        .ok()
        .map(|v| v.split(',').filter_map(|x| x.parse().ok()).collect())
        .unwrap_or_else(|| vec![5.0, 2.5]);
    for d_mm in sizes {
        for (axis, seed) in [(1, 1), (0, 1), (1, 2), (0, 2)] {
            let f = pull(d_mm * 1e-3, seed, axis, 0.01, 0.01, &variant);
            let per_area = f.dissipated_j / (f.ligament_m * THICKNESS_M);
            eprintln!(
                "D {d_mm} mm, axis {axis}, seed {seed}: ligament strength {:.3} ϑσt, G {:.1} N/m = {:.3} G_F, last load {:.3} of the peak, broken {} / {}, past D = 0.5 {} / {} (near the notches' line / away), {} steps",
                f.peak_n / (f.ligament_m * THICKNESS_M) / micro_strength_pa(),
                per_area,
                per_area / g_f,
                f.last_share,
                f.broken_near,
                f.broken_far,
                f.opened_near,
                f.opened_far,
                f.steps,
            );
        }
    }
}

/// The candidate mechanics' C20 square (seed `seed`, D = 5 mm) turned by `theta_deg`, with two
/// line notches from its lateral faces along the line across its middle (at θ to x), its ends
/// clamped and one pulled along the turned axis e = (−sin θ, cos θ) until the load falls to 1% of
/// its peak: the dissipated energy over G_F × ligament area, the last load over the peak, and the
/// bonds broken more than 2 D from the notches' line.
fn turned_pull(theta_deg: f64, seed: u64) -> (f64, f64, usize) {
    let d_m = 5e-3;
    let (s, c) = theta_deg.to_radians().sin_cos();
    let (e, across) = ([-s, c], [c, s]);
    let centre = [0.5 * SIDE_M, 0.5 * SIDE_M];
    let at = |a: f64, b: f64| {
        [
            centre[0] + a * across[0] + b * e[0],
            centre[1] + a * across[1] + b * e[1],
        ]
    };
    let h = 0.5 * SIDE_M;
    let reach = h * 2f64.sqrt() + d_m;
    let geom = Geometry {
        regions: vec![
            Region::solid(
                Shape::Polygon {
                    points: vec![at(-h, -h), at(h, -h), at(h, h), at(-h, h)],
                },
                0,
            ),
            // Line notches (polygons of two points), from beyond each lateral face inward.
            Region::cut(Shape::Polygon {
                points: vec![at(-h - d_m, 0.0), at(-h + NOTCH_M, 0.0)],
            }),
            Region::cut(Shape::Polygon {
                points: vec![at(h - NOTCH_M, 0.0), at(h + d_m, 0.0)],
            }),
        ],
    };
    let bbox = [
        centre[0] - reach,
        centre[1] - reach,
        centre[0] + reach,
        centre[1] + reach,
    ];
    let nodes = place_nodes(&geom, bbox, d_m, 0.8, seed).expect("nodes");
    let bonds = triangulate(&nodes, &geom).expect("bonds");
    let c20 = Grade::C20.properties();
    let g_f = c20.fracture_energy_n_m;
    let model = VolumetricModel::new(
        &nodes,
        &bonds,
        &[NodeMaterial::concrete(c20, &QuasiBrittleFactors::default())],
        VolumetricOptions {
            plane: Plane::Stress,
            thickness_m: THICKNESS_M,
            energy_regularised: true,
            closure: true,
            friction: 0.6,
        },
    );
    let mut stepper = VolumetricStepper::new(model, 0.5);
    let mut state = VolumetricState::new(&stepper.model);
    let v = 0.01;
    stepper.rules = vec![
        BcRule {
            x: Dof::Fixed,
            y: Dof::Fixed,
        },
        BcRule {
            x: Dof::Velocity(v * e[0]),
            y: Dof::Velocity(v * e[1]),
        },
    ];
    let along = |p: usize| (nodes.x[p] - centre[0]) * e[0] + (nodes.y[p] - centre[1]) * e[1];
    let tol = 1e-6 * SIDE_M;
    let mut pulled = Vec::new();
    let mut held = 0;
    for p in 0..nodes.len() {
        if !nodes.on_face[p] {
            continue;
        }
        if (along(p) + h).abs() < tol {
            stepper.bc[p] = 0;
            held += 1;
        } else if (along(p) - h).abs() < tol {
            stepper.bc[p] = 1;
            pulled.push(p);
        }
    }
    assert!(
        held > 10 && pulled.len() > 10,
        "faces: {held} / {}",
        pulled.len()
    );
    let load = |s: &VolumetricStepper| {
        -pulled
            .iter()
            .map(|&p| {
                let f = s.node_force(p);
                f[0] * e[0] + f[1] * e[1]
            })
            .sum::<f64>()
    };
    let (mut peak, mut dissipated, mut steps) = (0.0f64, 0.0, 0);
    let last = loop {
        steps += 1;
        let rate = (steps as f64 / 2000.0).min(1.0);
        dissipated += stepper.step(&mut state, rate).dissipated;
        let now = load(&stepper);
        peak = peak.max(now);
        let travel = v * state.time_s;
        if (peak > 0.0 && now < 0.01 * peak && travel > 2e-5) || travel > 4e-4 {
            break now;
        }
    };
    let far = (0..bonds.a.len())
        .filter(|&k| {
            let (i, j) = (bonds.a[k] as usize, bonds.b[k] as usize);
            let mid = 0.5 * (along(i) + along(j));
            state.damage[k] >= 0.999 && mid.abs() >= 2.0 * d_m
        })
        .count();
    let ligament = SIDE_M - 2.0 * NOTCH_M;
    (
        dissipated / (ligament * THICKNESS_M) / g_f,
        last / peak,
        far,
    )
}

/// The candidate's fracture energy with the crack at 0°, 30° and 90° to x (the notched square
/// turned, its faces' and notches' nodes on the turned outline, the ends clamped), seeds 1–5:
/// `cargo test --release --test irregular_fracture -- --ignored --nocapture turned`. Measured
/// (2026-12-21): at 0° seed 3 separates to 1% of the peak with G = 1.017 G_F (the rollers' test
/// above: 1.048 along y), but at 30° every seed stalls at 4.2–4.6% of its peak load however far
/// it is pulled (0.4 and 1.2 mm alike), with G 1.056–1.107 G_F at the stop. Not a bridge: the pair
/// forces across the notches' line sum to 37 N against the 1 347 N reaction (seed 1). It is local
/// damping's drag: the separated half drifts with the pulled face in both x and y, so neither
/// velocity component changes sign, α |F| sgn(v) on each vibrating node points against the drift
/// and adds up to a net force the pulled face must supply, and the vibration is not damped. At 0°
/// and 90° one component has no drift and damps (docs/model.md, the candidate's fracture energy).
#[test]
#[ignore]
fn turned_volumetric_blocks_fracture_energy() {
    for theta in [0.0, 30.0, 90.0] {
        for seed in 1..=5 {
            let (g, last, far) = turned_pull(theta, seed);
            eprintln!(
                "crack at {theta}° to x, seed {seed}: G {g:.3} G_F, last load {last:.3} of the peak, {far} bonds broken away from the line"
            );
        }
    }
}
