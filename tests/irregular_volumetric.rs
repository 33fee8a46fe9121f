//! The irregular lattice's candidate mechanics (src/irregular/volumetric.rs): its step conserves
//! energy (its forces are its energy's gradient) and its damage only grows.

use dlsm::irregular::calibration::square_lattice;
use dlsm::irregular::mechanics::NodeMaterial;
use dlsm::irregular::volumetric::{
    VolumetricModel, VolumetricOptions, VolumetricState, VolumetricStepper,
};
use dlsm::material::{Grade, Plane};

mod common;

/// A 100 mm C20 square at D = 5 mm, elastic (no law) or with the paper's law.
fn block(cracking: bool, time_step_safety: f64) -> (VolumetricStepper, VolumetricState) {
    square(0.1, cracking, time_step_safety)
}

/// A C20 square of `side_m` at D = 5 mm.
fn square(
    side_m: f64,
    cracking: bool,
    time_step_safety: f64,
) -> (VolumetricStepper, VolumetricState) {
    let (nodes, bonds) = square_lattice(side_m, 5e-3, 0.8, 1).expect("lattice");
    let c20 = Grade::C20.properties();
    let s = 1.5 * c20.tensile_strength_pa;
    let g_f = c20.fracture_energy_n_m;
    let law = [
        0.8 * s / c20.youngs_modulus_pa,
        3.2 * g_f / s,
        1.2 * g_f / s,
    ];
    let model = VolumetricModel::new(
        &nodes,
        &bonds,
        &[NodeMaterial {
            macro_: c20,
            law: cracking.then_some(law),
        }],
        VolumetricOptions {
            plane: Plane::Stress,
            thickness_m: 0.1,
            energy_regularised: true,
            closure: true,
            friction: 0.6,
        },
    );
    let stepper = VolumetricStepper::new(model, time_step_safety);
    let state = VolumetricState::new(&stepper.model);
    (stepper, state)
}

/// How far strain + kinetic energy wanders over 1 450 undamped elastic steps (share of its start).
fn energy_wander(time_step_safety: f64) -> f64 {
    let (mut s, mut st) = block(false, time_step_safety);
    s.damping = 0.0;
    let m = &s.model;
    for p in 0..m.nodes() {
        st.ux[p] = 1e-7 * (m.y[p] * 200.0).sin();
        st.uy[p] = 1e-7 * (m.x[p] * 150.0).cos();
    }
    // Strain at u_n (the step's own reading) plus kinetic at v_n = (v_n−½ + v_n+½) / 2.
    let mut energies = Vec::new();
    for _ in 0..1500 {
        let (vx0, vy0) = (st.vx.clone(), st.vy.clone());
        let strain = s.step(&mut st, 1.0).strain;
        let kinetic: f64 = (0..st.vx.len())
            .map(|p| {
                let vx = 0.5 * (vx0[p] + st.vx[p]);
                let vy = 0.5 * (vy0[p] + st.vy[p]);
                0.5 * s.model.mass[p] * (vx * vx + vy * vy)
            })
            .sum();
        energies.push(strain + kinetic);
    }
    let energies = &energies[50..];
    let lo = energies.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = energies.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    (hi - lo) / energies[0]
}

/// Central differences conserve a shadow energy: the plain sum wobbles by O(Δt²) and a force that
/// is not the energy's gradient would drift instead. Measured (2026-12-22): 0.58 / 0.15% at
/// time-step safety 0.5 / 0.25 (3.9×: Δt²; with a step 0.78 as long, 1.34 / 0.35 / 0.087 / 0.017 /
/// 0.005% at 1 / 0.5 / 0.25 / 0.125 / 0.0625, the finest over too few periods of 1 450 steps to
/// be clean, so the test takes 0.5 and 0.25). The node terms of the faces' small cells ring at the
/// top of the spectrum.
#[test]
fn an_undamped_elastic_volumetric_block_keeps_a_shadow_energy() {
    let (coarse, fine) = (energy_wander(0.5), energy_wander(0.25));
    println!(
        "energy wandered {:.4}% / {:.4}% at safety 0.5 / 0.25",
        100.0 * coarse,
        100.0 * fine
    );
    assert!(fine < 2e-3, "energy wandered {:.3}%", 100.0 * fine);
    let ratio = coarse / fine;
    assert!(
        (3.0..5.0).contains(&ratio),
        "the wobble does not shrink as Δt²: {ratio:.2}"
    );
}

#[test]
fn volumetric_damage_grows_never_heals_and_is_booked() {
    let (mut s, mut st) = block(true, 0.5);
    let m = &s.model;
    for p in 0..m.nodes() {
        st.uy[p] = 4e-4 * m.y[p] + 2e-6 * (m.x[p] * 400.0).sin();
    }
    let mut last = st.damage.clone();
    let mut dissipated = 0.0;
    for _ in 0..60 {
        dissipated += s.step(&mut st, 1.0).dissipated;
        for (k, (&d, &before)) in st.damage.iter().zip(&last).enumerate() {
            assert!(d >= before, "bond {k} healed: {before} → {d}");
        }
        last.clone_from(&st.damage);
    }
    let damaged = st.damage.iter().filter(|&&d| d > 0.0).count();
    assert!(damaged > 50, "only {damaged} bonds damaged");
    assert!(dissipated > 0.0, "damage grew but nothing was dissipated");
}

/// The passes split nodes and bonds into whole blocks per thread and add the blocks' sums in block
/// order: a cracking block (12 k bonds, several blocks per pass) steps to the same bits on one, two
/// and three threads, energies included.
#[test]
fn a_cracking_volumetric_block_has_the_same_bits_on_one_two_and_three_threads() {
    let run = |threads: usize| {
        let (s, mut st) = square(0.3, true, 0.5);
        let mut s = s.with_threads(threads);
        let m = &s.model;
        for p in 0..m.nodes() {
            st.uy[p] = 4e-4 * m.y[p] + 2e-6 * (m.x[p] * 400.0).sin();
        }
        let mut energies = Vec::new();
        for _ in 0..40 {
            let e = s.step(&mut st, 1.0);
            energies.push([e.strain, e.dissipated, e.kinetic, e.damping].map(f64::to_bits));
        }
        assert!(
            m_bonds(&s) > 3 * 2048,
            "too few bonds to split: {}",
            m_bonds(&s)
        );
        (
            st,
            energies,
            s.dissipated_split.map(f64::to_bits),
            s.threads(),
        )
    };
    let (one, e1, split1, _) = run(1);
    assert!(
        one.damage.iter().filter(|&&d| d > 0.0).count() > 100,
        "too little damage to test"
    );
    for threads in [2, 3] {
        let (other, e, split, used) = run(threads);
        println!("{used} threads");
        assert_eq!(one, other, "the state differs on {threads} threads");
        assert_eq!(e1, e, "the energies differ on {threads} threads");
        assert_eq!(
            split1, split,
            "the dissipation's split differs on {threads} threads"
        );
    }
}

fn m_bonds(s: &VolumetricStepper) -> usize {
    s.model.bonds()
}

/// The candidate's stiffness matrix assembled from its model's own arrays (per unit thickness),
/// and a conjugate-gradient equilibrium with rollers along any direction.
mod statics {
    use dlsm::irregular::volumetric::VolumetricModel;
    use std::collections::BTreeMap;

    pub struct Stiffness {
        rows: Vec<Vec<(usize, f64)>>,
    }

    impl Stiffness {
        /// ½ k (u_n² + r_t²) + k l² (ω_a − ω_b)² / 8 per bond, r_t = t̂·Δu − l (ω_a + ω_b)/2 with
        /// ω_p = Σ k l t̂·Δu / Σ k l² over p's bonds, and ½ Λ_p (tr ε_p)² per node,
        /// tr ε_p = (1/A_p) Σ (f/2) n·(u_b − u_a) over p's bonds (docs/model.md), both divided by
        /// the thickness.
        #[allow(clippy::needless_range_loop)]
        pub fn of(m: &VolumetricModel, thickness_m: f64) -> Stiffness {
            let n = m.nodes();
            let mut k: Vec<BTreeMap<usize, f64>> = vec![BTreeMap::new(); 2 * n];
            let mut add = |r: usize, c: usize, v: f64| *k[r].entry(c).or_insert(0.0) += v;
            let tangent = |b: usize| [-m.n[b][1], m.n[b][0]];
            let bonds_of = |p: usize| {
                m.adj[m.adj_start[p] as usize..m.adj_start[p + 1] as usize]
                    .iter()
                    .map(|&entry| (entry >> 1) as usize)
            };
            for b in 0..m.bonds() {
                let (i, j) = (m.a[b] as usize, m.b[b] as usize);
                let kv = m.k[b] / thickness_m;
                let (nb, tb) = (m.n[b], tangent(b));
                let mut gn: BTreeMap<usize, f64> = BTreeMap::new();
                let mut gt: BTreeMap<usize, f64> = BTreeMap::new();
                for a in 0..2 {
                    *gn.entry(2 * j + a).or_insert(0.0) += nb[a];
                    *gn.entry(2 * i + a).or_insert(0.0) -= nb[a];
                    *gt.entry(2 * j + a).or_insert(0.0) += tb[a];
                    *gt.entry(2 * i + a).or_insert(0.0) -= tb[a];
                }
                for p in [i, j] {
                    let w = 0.5 * m.length[b] * m.inv_turn_area[p];
                    for o in bonds_of(p) {
                        let c = w * m.k[o] * m.length[o];
                        let (oi, oj, to) = (m.a[o] as usize, m.b[o] as usize, tangent(o));
                        for a in 0..2 {
                            *gt.entry(2 * oj + a).or_insert(0.0) -= c * to[a];
                            *gt.entry(2 * oi + a).or_insert(0.0) += c * to[a];
                        }
                    }
                }
                for g in [&gn, &gt] {
                    for (&r, &gr) in g {
                        for (&s, &gs) in g {
                            add(r, s, kv * gr * gs);
                        }
                    }
                }
                {
                    // k l² (ω_a − ω_b)² / 8: Hessian (k l²/4) g gᵀ, g = ∂(ω_a − ω_b)/∂u.
                    let mut gw: BTreeMap<usize, f64> = BTreeMap::new();
                    for (p, sign) in [(i, 1.0), (j, -1.0)] {
                        let w = sign * m.inv_turn_area[p];
                        for o in bonds_of(p) {
                            let c = w * m.k[o] * m.length[o];
                            let (oi, oj, to) = (m.a[o] as usize, m.b[o] as usize, tangent(o));
                            for a in 0..2 {
                                *gw.entry(2 * oj + a).or_insert(0.0) += c * to[a];
                                *gw.entry(2 * oi + a).or_insert(0.0) -= c * to[a];
                            }
                        }
                    }
                    let c = 0.25 * kv * m.length[b] * m.length[b];
                    for (&r, &gr) in &gw {
                        for (&s, &gs) in &gw {
                            add(r, s, c * gr * gs);
                        }
                    }
                }
            }
            for p in 0..n {
                let mut g: BTreeMap<usize, f64> = BTreeMap::new();
                for &entry in &m.adj[m.adj_start[p] as usize..m.adj_start[p + 1] as usize] {
                    let b = (entry >> 1) as usize;
                    let (i, j) = (m.a[b] as usize, m.b[b] as usize);
                    let w = m.half_facet[b] * m.inv_area[p];
                    for a in 0..2 {
                        *g.entry(2 * j + a).or_insert(0.0) += w * m.n[b][a];
                        *g.entry(2 * i + a).or_insert(0.0) -= w * m.n[b][a];
                    }
                }
                let c = m.lam[p] / thickness_m;
                for (&r, &gr) in &g {
                    for (&s, &gs) in &g {
                        add(r, s, c * gr * gs);
                    }
                }
            }
            Stiffness {
                rows: k.into_iter().map(|r| r.into_iter().collect()).collect(),
            }
        }

        /// (K u)_d.
        pub fn force(&self, u: &[f64], d: usize) -> f64 {
            self.rows[d].iter().map(|&(c, v)| v * u[c]).sum()
        }

        /// Equilibrium from `u`, which holds the constrained values: the nodes of `rollers` keep
        /// their displacement along their direction (unit) and are free across it, the dofs of
        /// `fixed` keep theirs. Projected Jacobi CG.
        pub fn solve(&self, rollers: &[(usize, [f64; 2])], fixed: &[usize], u: &mut [f64]) {
            let nd = u.len();
            let project = |v: &mut [f64]| {
                for &(p, e) in rollers {
                    let along = v[2 * p] * e[0] + v[2 * p + 1] * e[1];
                    v[2 * p] -= along * e[0];
                    v[2 * p + 1] -= along * e[1];
                }
                for &d in fixed {
                    v[d] = 0.0;
                }
            };
            let diag: Vec<f64> = (0..nd)
                .map(|d| self.rows[d].iter().find(|&&(c, _)| c == d).unwrap().1)
                .collect();
            let mul = |x: &[f64], y: &mut [f64]| {
                for (d, yd) in y.iter_mut().enumerate() {
                    *yd = self.force(x, d);
                }
            };
            super::common::projected_cg(mul, &diag, project, u);
        }
    }
}

/// E and ν of a 200 mm C20 square (plane stress, D = 5 mm, ratio 0.8) on rollers, pulled along
/// e = (−sin θ, cos θ) by a strain of 1e-4 with its other two faces free, the square turned by θ
/// (its faces placed on the turned outline): the load over the section and the lateral faces'
/// contraction.
fn pulled_constants(theta_deg: f64, seed: u64) -> (f64, f64) {
    use dlsm::geometry::{Geometry, Region, Shape};
    use dlsm::irregular::{place_nodes, triangulate};
    const SIDE_M: f64 = 0.2;
    let (s, c) = theta_deg.to_radians().sin_cos();
    let e = [-s, c];
    let e_perp = [c, s];
    let centre = [0.5 * SIDE_M, 0.5 * SIDE_M];
    let corner = |a: f64, b: f64| {
        [
            centre[0] + 0.5 * SIDE_M * (a * e_perp[0] + b * e[0]),
            centre[1] + 0.5 * SIDE_M * (a * e_perp[1] + b * e[1]),
        ]
    };
    let points = vec![
        corner(-1.0, -1.0),
        corner(1.0, -1.0),
        corner(1.0, 1.0),
        corner(-1.0, 1.0),
    ];
    let reach = 0.5 * SIDE_M * 2f64.sqrt();
    let bbox = [
        centre[0] - reach,
        centre[1] - reach,
        centre[0] + reach,
        centre[1] + reach,
    ];
    let geom = Geometry {
        regions: vec![Region::solid(Shape::Polygon { points }, 0)],
    };
    let nodes = place_nodes(&geom, bbox, 5e-3, 0.8, seed).expect("nodes");
    let bonds = triangulate(&nodes, &geom).expect("bonds");
    let c20 = Grade::C20.properties();
    let thickness_m = 0.1;
    let model = VolumetricModel::new(
        &nodes,
        &bonds,
        &[NodeMaterial {
            macro_: c20,
            law: None,
        }],
        VolumetricOptions {
            plane: Plane::Stress,
            thickness_m,
            energy_regularised: false,
            closure: true,
            friction: 0.6,
        },
    );
    let k = statics::Stiffness::of(&model, thickness_m);
    let n = model.nodes();
    // Coordinates in the square's own frame: along the pull and across it, from the centre.
    let along = |p: usize| (model.x[p] - centre[0]) * e[0] + (model.y[p] - centre[1]) * e[1];
    let across =
        |p: usize| (model.x[p] - centre[0]) * e_perp[0] + (model.y[p] - centre[1]) * e_perp[1];
    let tol = 1e-6 * SIDE_M;
    let face =
        |p: usize, f: &dyn Fn(usize) -> f64, at: f64| model.on_face[p] && (f(p) - at).abs() < tol;
    let bottom: Vec<usize> = (0..n).filter(|&p| face(p, &along, -0.5 * SIDE_M)).collect();
    let top: Vec<usize> = (0..n).filter(|&p| face(p, &along, 0.5 * SIDE_M)).collect();
    assert!(
        bottom.len() > 20 && top.len() > 20,
        "faces: {} / {}",
        bottom.len(),
        top.len()
    );
    let strain = 1e-4;
    let mut u = vec![0.0; 2 * n];
    let mut rollers = Vec::new();
    for &p in &bottom {
        rollers.push((p, e));
    }
    for &p in &top {
        rollers.push((p, e));
        u[2 * p] = strain * SIDE_M * e[0];
        u[2 * p + 1] = strain * SIDE_M * e[1];
    }
    // One bottom node held across the pull too (no rigid slide).
    let anchor = *bottom
        .iter()
        .min_by(|&&a, &&b| across(a).total_cmp(&across(b)))
        .unwrap();
    k.solve(&rollers, &[2 * anchor, 2 * anchor + 1], &mut u);
    let load: f64 = top
        .iter()
        .map(|&p| k.force(&u, 2 * p) * e[0] + k.force(&u, 2 * p + 1) * e[1])
        .sum();
    let e_measured = load / SIDE_M / strain;
    let side_mean = |at: f64| {
        let s: Vec<usize> = (0..n)
            .filter(|&p| face(p, &across, at) && along(p).abs() < 0.25 * SIDE_M)
            .collect();
        assert!(s.len() > 5, "a lateral face has {} nodes", s.len());
        s.iter()
            .map(|&p| u[2 * p] * e_perp[0] + u[2 * p + 1] * e_perp[1])
            .sum::<f64>()
            / s.len() as f64
    };
    let nu_measured = -(side_mean(0.5 * SIDE_M) - side_mean(-0.5 * SIDE_M)) / SIDE_M / strain;
    if std::env::var("DLSM_SCATTER").is_ok() {
        let tangent = |b: usize| [-model.n[b][1], model.n[b][0]];
        let mut omega = vec![0.0; n];
        for b in 0..model.bonds() {
            let (i, j) = (model.a[b] as usize, model.b[b] as usize);
            let t = tangent(b);
            let du = [u[2 * j] - u[2 * i], u[2 * j + 1] - u[2 * i + 1]];
            let w = model.k[b] * model.length[b] * (t[0] * du[0] + t[1] * du[1]);
            omega[i] += w * model.inv_turn_area[i];
            omega[j] += w * model.inv_turn_area[j];
        }
        let (mut ratios, mut shears) = (Vec::new(), Vec::new());
        for b in 0..model.bonds() {
            let (i, j) = (model.a[b] as usize, model.b[b] as usize);
            if model.on_face[i] || model.on_face[j] {
                continue;
            }
            let nb = model.n[b];
            let c = (nb[0] * e[0] + nb[1] * e[1]).abs();
            if c < 26f64.to_radians().cos() {
                continue;
            }
            let l = model.length[b];
            let du = [u[2 * j] - u[2 * i], u[2 * j + 1] - u[2 * i + 1]];
            let un = du[0] * nb[0] + du[1] * nb[1];
            let t = tangent(b);
            let rt = t[0] * du[0] + t[1] * du[1] - 0.5 * l * (omega[i] + omega[j]);
            let affine = l * strain * (c * c - c20.poisson_ratio * (1.0 - c * c));
            ratios.push(un / affine);
            shears.push((rt / (l * strain)).abs());
        }
        let stats = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            let m = v.iter().sum::<f64>() / v.len() as f64;
            let sd = (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / v.len() as f64).sqrt();
            let q = |f: f64| v[((v.len() - 1) as f64 * f) as usize];
            format!(
                "mean {m:.3} sd {sd:.3} 5% {:.3} 95% {:.3} max {:.3}",
                q(0.05),
                q(0.95),
                v[v.len() - 1]
            )
        };
        eprintln!(
            "θ {theta_deg} seed {seed}: stretch/affine {}; |r_t|/(l ε) {}",
            stats(&mut ratios),
            stats(&mut shears)
        );
    }
    (
        e_measured / c20.youngs_modulus_pa,
        nu_measured / c20.poisson_ratio,
    )
}

/// The candidate's energy is the material's for any affine strain and ν, so a block pulled with
/// free sides has the material's E and ν without calibration, whichever way the square is turned
/// against the placement's grid: over seeds 1–5, E and ν within 2% pulled along y, along x
/// (θ = 90°) and at θ = 30°, and the three within 2% of each other. Measured (2026-12-22): E
/// 0.9978 and ν 1.008 of the material's (means of 5 seeds, the same to 4 digits in every
/// direction). An affine field is not quite an equilibrium: a node's rotation ω_p by the Voronoi
/// weights reads a small turn in a pure strain where its cell is not isotropic, and the
/// relaxation scatters the stretch of bonds within 26° of the pull by a standard deviation of
/// 1.1% (`DLSM_SCATTER=1` prints it; 0.5% before the shear was made rotation-free).
#[test]
fn a_candidate_block_has_the_materials_e_and_nu_along_x_along_y_and_turned_30_degrees() {
    let mut means = Vec::new();
    for theta in [0.0, 90.0, 30.0] {
        let (mut e_sum, mut nu_sum) = (0.0, 0.0);
        for seed in 1..=5 {
            let (e, nu) = pulled_constants(theta, seed);
            println!("θ {theta}°, seed {seed}: E {e:.4}, ν {nu:.4} of the material's");
            e_sum += e;
            nu_sum += nu;
        }
        let (e, nu) = (e_sum / 5.0, nu_sum / 5.0);
        println!("θ {theta}°: mean E {e:.4}, ν {nu:.4} of the material's");
        assert!(
            (e - 1.0).abs() < 0.02,
            "θ {theta}°: E {e:.4} of the material's"
        );
        assert!(
            (nu - 1.0).abs() < 0.02,
            "θ {theta}°: ν {nu:.4} of the material's"
        );
        means.push((e, nu));
    }
    for &(e, nu) in &means[1..] {
        assert!(
            (e / means[0].0 - 1.0).abs() < 0.02,
            "E differs by direction: {means:?}"
        );
        assert!(
            (nu / means[0].1 - 1.0).abs() < 0.02,
            "ν differs by direction: {means:?}"
        );
    }
}

/// The strain energy of the elastic square (100 mm, D = 5 mm) displaced by `field` (m), as the
/// step reads it before it moves anything.
fn strain_energy_of(field: impl Fn(f64, f64) -> [f64; 2]) -> f64 {
    let (mut stepper, mut state) = block(false, 0.5);
    for p in 0..stepper.model.nodes() {
        let u = field(stepper.model.x[p], stepper.model.y[p]);
        state.ux[p] = u[0];
        state.uy[p] = u[1];
    }
    stepper.step(&mut state, 0.0).strain
}

/// A rigid rotation stores no energy in a solid. Plain vector springs ½ k |u_b − u_a|² store
/// ½ k θ² l² each: a turn of 1e-4 rad had stored 1.60 times the energy of a uniaxial strain of
/// 1e-4 (0.249 against 0.156 J), and an elastic notched beam (C20, D = 10 mm) had been 16× too
/// stiff. The shear is now the bond's relative motion less l times its ends' mean rotation, and
/// each node's rotation ω_p = Σ k l t̂·Δu / Σ k l² is θ for a rigid turn by θ. Measured
/// (2026-12-22): 1.0e-31 J against 0.156 J.
#[test]
fn a_rigid_rotation_of_a_candidate_block_stores_no_energy() {
    let (theta, eps) = (1e-4, 1e-4);
    let turned = strain_energy_of(|x, y| [-theta * (y - 0.05), theta * (x - 0.05)]);
    let stretched = strain_energy_of(|x, _| [eps * x, 0.0]);
    eprintln!("rotation {theta} rad: {turned:.4e} J; uniaxial strain {eps}: {stretched:.4e} J");
    assert!(
        turned < 1e-9 * stretched,
        "a rigid rotation stores {:.3} of a like strain's energy",
        turned / stretched
    );
}

/// The step's Δt (2 √(m / K) of the lightest node, K the vector springs' row sums) stays below
/// the stable limit 2 / √λ_max of the rotation-free mechanics, λ_max of M⁻¹K by power
/// iteration on the assembled stiffness (it converges from below, so its limit is if anything
/// too long): the rotation-free shear stores no more than the plain spring, so the plain
/// spring's bound holds. Measured (2026-12-22): Δt 8.77e-7 s against the limit 1.087e-6 s
/// (1.24×).
#[test]
fn the_time_step_is_below_the_stable_limit() {
    let (stepper, _) = block(false, 1.0);
    let m = &stepper.model;
    let k = statics::Stiffness::of(m, 0.1);
    let n = m.nodes();
    let mut v: Vec<f64> = (0..2 * n)
        .map(|i| ((i * 7919) % 101) as f64 / 101.0 - 0.5)
        .collect();
    let mut lambda = 0.0;
    for _ in 0..3000 {
        let w: Vec<f64> = (0..2 * n)
            .map(|d| k.force(&v, d) * 0.1 / m.mass[d / 2])
            .collect();
        let norm = w.iter().map(|x| x * x).sum::<f64>().sqrt();
        let before = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        lambda = norm / before;
        v = w.iter().map(|x| x / norm).collect();
    }
    let limit = 2.0 / lambda.sqrt();
    println!(
        "Δt {:.4e} s, stable limit {limit:.4e} s ({:.3}×)",
        stepper.dt,
        limit / stepper.dt
    );
    assert!(
        stepper.dt < 0.95 * limit,
        "Δt {:.4e} s against the stable limit {limit:.4e} s",
        stepper.dt
    );
}

/// The elastic stiffness (load over load-point travel) of the default beam on the irregular
/// lattice, from the model's own arrays in equilibrium (the supports and the pad as the run holds
/// them: one node fixed, one on a roller, the pad's nodes moved down together).
fn beam_stiffness(d_mm: f64, notch_mm: f64) -> f64 {
    let v = serde_json::json!({
        "scenario": {"kind": "three_point_bending", "notch_depth_mm": notch_mm},
        "particle_size_mm": d_mm,
        "lattice": {"kind": "irregular", "seed": 1},
    });
    let spec = dlsm::Spec::from_json(&v.to_string()).unwrap();
    let built = dlsm::scenario::irregular::build(&spec, 1 << 22).unwrap();
    let m = &built.model;
    let thickness_m = spec.thickness_m();
    let k = statics::Stiffness::of(m, thickness_m);
    let n = m.nodes();
    let delta = 1e-5;
    let mut u = vec![0.0; 2 * n];
    let (mut held, mut pad) = (Vec::new(), Vec::new());
    for p in 0..n {
        match built.bc[p] {
            0 => held.extend([2 * p, 2 * p + 1]),
            1 => held.push(2 * p + 1),
            2 => {
                held.push(2 * p + 1);
                u[2 * p + 1] = -delta;
                pad.push(p);
            }
            _ => {}
        }
    }
    k.solve(&[], &held, &mut u);
    let load: f64 = pad.iter().map(|&p| -k.force(&u, 2 * p + 1)).sum::<f64>() * thickness_m;
    load / delta
}

/// Beam theory for the default beam (C20, 500 × 100 × 100 mm, span 400 mm, plane stress):
/// Timoshenko's bending and shear compliance, and with a notch of depth a the LEFM compliance
/// of an edge crack, (2 S² / (t W² E)) ∫ f(α)² dα with Tada's f for S/W = 4.
fn beam_theory(notch_mm: f64) -> f64 {
    let c20 = Grade::C20.properties();
    let (e, nu) = (c20.youngs_modulus_pa, c20.poisson_ratio);
    let (t, w, s) = (0.1, 0.1, 0.4);
    let f = |al: f64| {
        3.0 * al.sqrt() * (1.99 - al * (1.0 - al) * (2.15 - 3.93 * al + 2.7 * al * al))
            / (2.0 * (1.0 + 2.0 * al) * (1.0 - al).powf(1.5))
    };
    let alpha = notch_mm * 1e-3 / w;
    let n = 2000;
    let integral: f64 = (0..n)
        .map(|i| f(alpha * (i as f64 + 0.5) / n as f64).powi(2) * alpha / n as f64)
        .sum();
    let crack = 2.0 * s * s / (t * w * w * e) * integral;
    let bending = s.powi(3) / (48.0 * e * t * w.powi(3) / 12.0);
    let shear = s / (4.0 * (5.0 / 6.0) * e / (2.0 * (1.0 + nu)) * t * w);
    1.0 / (bending + shear + crack)
}

/// The rotation-free mechanics bends as a solid does: the default beam's elastic stiffness on
/// the irregular lattice within 5% of beam theory, without a notch at D = 10 mm and with the
/// 40 mm notch at D = 5 mm (the notch's singular field wants the finer lattice). Measured
/// (2026-12-22, seed 1): 1.539e8 against 1.584e8 N/m (−2.8%) un-notched; 7.67e7 against 7.68e7
/// (−0.1%) notched at D = 5 mm, 7.53e7 at 2.5 mm, 9.07e7 at 10 mm (+18%: a 60 mm ligament six
/// nodes deep); the plain vector springs had given 1.12e9 at 10 mm. Without the halves' rotation
/// gradient term k l² (ω_a − ω_b)² / 8 it would be 8.28e7 at 10 mm and 7.40e7 at 5 mm.
#[test]
fn an_irregular_beams_elastic_stiffness_is_beam_theorys() {
    for (d_mm, notch_mm) in [(10.0, 0.0), (5.0, 40.0)] {
        let (k, theory) = (beam_stiffness(d_mm, notch_mm), beam_theory(notch_mm));
        println!(
            "D {d_mm} mm, notch {notch_mm} mm: {k:.4e} N/m against beam theory's {theory:.4e} ({:+.1}%)",
            100.0 * (k / theory - 1.0)
        );
        assert!(
            (k / theory - 1.0).abs() < 0.05,
            "D {d_mm} mm, notch {notch_mm} mm: {k:.4e} against {theory:.4e} N/m"
        );
    }
}
