//! The irregular lattice's elastic constants: E and ν of a uniaxial block from the calibrated
//! micro–macro relations (docs/model.md, "The irregular lattice's stiffness").

use dlsm::irregular::calibration::{self, measure_point, NU_IN, RATIOS, SEEDS, TABLE};

/// Prints the calibration table (`src/irregular/calibration_table.in`):
/// `cargo test --release --test irregular_elastic calibration_table -- --ignored --nocapture`.
#[test]
#[ignore]
fn calibration_table() {
    let mut out = String::from("[\n");
    for &ratio in &RATIOS {
        let row: Vec<String> = NU_IN
            .iter()
            .map(|&nu| {
                let (e, n) = measure_point(ratio, nu, &SEEDS).expect("block");
                format!("({e:.5}, {n:.5})")
            })
            .collect();
        out += &format!("    [{}],\n", row.join(", "));
        eprintln!("ratio {ratio} done");
    }
    out += "]\n";
    println!("{out}");
}

#[test]
fn a_poisson_ratio_out_of_the_tables_reach_is_refused_with_the_range() {
    let e = calibration::input_constants(0.8, 30e9, 0.49, Plane::Stress).unwrap_err();
    assert!(e.contains("reaches an in-plane ν of"), "{e}");
}

use dlsm::irregular::calibration::elastic_square;
use dlsm::irregular::elastic::uniaxial_reading;
use dlsm::irregular::mechanics::IrregularModel;
use dlsm::irregular::step::IrregularStepper;
use dlsm::material::{Grade, MacroMaterial, Plane};

mod common;

fn square(
    side_mm: f64,
    d_mm: f64,
    ratio: f64,
    seed: u64,
    material: MacroMaterial,
    plane: Plane,
    calibrated: bool,
) -> IrregularModel {
    elastic_square(
        side_mm * 1e-3,
        d_mm * 1e-3,
        ratio,
        seed,
        material,
        plane,
        0.1,
        calibrated,
    )
    .expect("model")
}

/// Mean (E, ν) over `seeds` of pulls along x and along y, each.
fn readings(
    seeds: std::ops::RangeInclusive<u64>,
    ratio: f64,
    material: MacroMaterial,
    plane: Plane,
    calibrated: bool,
) -> [(f64, f64); 2] {
    let mut out = [(0.0, 0.0); 2];
    let n = seeds.clone().count() as f64;
    for seed in seeds {
        let m = square(200.0, 5.0, ratio, seed, material, plane, calibrated);
        let mut s = IrregularStepper::new(m, 1, 0.5);
        for (axis, o) in out.iter_mut().enumerate() {
            let r = uniaxial_reading(&mut s, axis).expect("equilibrium");
            o.0 += r.youngs_modulus_pa / n;
            o.1 += r.poisson_ratio / n;
        }
    }
    out
}

fn assert_within(what: &str, found: f64, expected: f64, tol: f64) {
    eprintln!("{what}: {:+.2}%", 100.0 * (found / expected - 1.0));
    let err = (found / expected - 1.0).abs();
    assert!(
        err <= tol,
        "{what}: {found:.5e} against {expected:.5e} ({:+.2}%, allowed {:.1}%)",
        100.0 * (found / expected - 1.0),
        100.0 * tol
    );
}

#[test]
fn the_uncalibrated_facet_springs_relax_softer_and_more_contractile() {
    // Why the calibration exists: affine strain-energy equivalence is not the relaxed response.
    let c20 = Grade::C20.properties();
    let [x, y] = readings(1..=2, 0.8, c20, Plane::Stress, false);
    for (e, nu) in [x, y] {
        assert!(e < 0.93 * c20.youngs_modulus_pa, "E {e:.4e}");
        assert!(nu > 0.25, "ν {nu:.4}");
    }
}

#[test]
fn a_calibrated_c20_block_has_its_e_and_nu_within_2_percent_both_ways() {
    let c20 = Grade::C20.properties();
    let [x, y] = readings(1..=5, 0.8, c20, Plane::Stress, true);
    for (axis, (e, nu)) in [("x", x), ("y", y)] {
        assert_within(&format!("E along {axis}"), e, c20.youngs_modulus_pa, 0.02);
        assert_within(&format!("ν along {axis}"), nu, c20.poisson_ratio, 0.02);
    }
    assert_within("E along x over along y", x.0, y.0, 0.02);
}

#[test]
fn a_calibrated_c60_block_in_plane_strain_at_ratio_0_6_has_its_in_plane_constants() {
    let c60 = Grade::C60.properties();
    let nu = c60.poisson_ratio;
    let [x, y] = readings(1..=5, 0.6, c60, Plane::Strain, true);
    let e_in_plane = c60.youngs_modulus_pa / (1.0 - nu * nu);
    let nu_in_plane = nu / (1.0 - nu);
    for (axis, (e, n)) in [("x", x), ("y", y)] {
        assert_within(&format!("E' along {axis}"), e, e_in_plane, 0.02);
        assert_within(&format!("ν' along {axis}"), n, nu_in_plane, 0.02);
    }
}

#[test]
fn the_table_is_what_fresh_blocks_measure() {
    let k = NU_IN.iter().position(|&v| v == 0.15).unwrap();
    let r = RATIOS.iter().position(|&v| v == 0.8).unwrap();
    let (e, nu) = measure_point(0.8, 0.15, &[7, 8]).expect("blocks");
    assert_within("E / E_in", e, TABLE[r][k].0, 0.01);
    assert_within("ν", nu, TABLE[r][k].1, 0.03);
}

/// How far single bonds' stretches stray from the affine n·ε·n under a uniform pull, the cause
/// of the diffuse damage of docs/model.md: `cargo test --release --test irregular_elastic
/// bond_strain_scatter -- --ignored --nocapture`.
#[test]
#[ignore]
fn bond_strain_scatter() {
    use dlsm::irregular::elastic::equilibrium;
    use dlsm::irregular::step::IrregularState;
    let c20 = Grade::C20.properties();
    let m = square(200.0, 5.0, 0.8, 1, c20, Plane::Stress, true);
    let mut s = IrregularStepper::new(m, 1, 0.5);
    let nn = s.model.nodes();
    let mut fixed = vec![None; 2 * nn];
    let strain = 1e-4;
    for p in 0..nn {
        // Every face node moved affinely as the uniaxial continuum (ε_yy, −ν ε_yy).
        if s.model.on_face[p] {
            fixed[2 * p] = Some(-c20.poisson_ratio * strain * s.model.x[p]);
            fixed[2 * p + 1] = Some(strain * s.model.y[p]);
        }
    }
    let mut st = IrregularState::new(&s.model);
    equilibrium(&mut s, &mut st, &fixed).expect("equilibrium");
    let m = &s.model;
    let mut ratios = Vec::new();
    for k in 0..m.bonds() {
        let (i, j) = (m.a[k] as usize, m.b[k] as usize);
        if m.on_face[i] || m.on_face[j] || m.n[k][1].abs() < 0.9 {
            continue;
        }
        let n = m.n[k];
        let affine = strain * (n[1] * n[1] - c20.poisson_ratio * n[0] * n[0]);
        let un = (st.ux[j] - st.ux[i]) * n[0] + (st.uy[j] - st.uy[i]) * n[1];
        ratios.push(un / m.len[k] / affine);
    }
    ratios.sort_by(f64::total_cmp);
    let mean = ratios.iter().sum::<f64>() / ratios.len() as f64;
    let sd = (ratios.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / ratios.len() as f64).sqrt();
    let pct = |q: f64| ratios[((ratios.len() - 1) as f64 * q) as usize];
    eprintln!(
        "{} bonds within 26° of the pull: stretch over affine mean {mean:.3}, sd {sd:.3}, 5% {:.3}, 95% {:.3}, max {:.3}",
        ratios.len(),
        pct(0.05),
        pct(0.95),
        ratios[ratios.len() - 1]
    );
}

/// How far a Voronoi (Green) gradient, ε_p = sym Σ_k (u_k − u_p) ⊗ f_pk n_pk / (2 A_p), reads an
/// affine field: ε_p = sym(ε M_p) with M_p = Σ_k f l n⊗n / (2 A_p), exactly I where every facet's
/// centroid lies on its bond (docs/model.md, "The irregular lattice's fracture energy"). Prints
/// the spread of M_p − I over the interior nodes:
/// `cargo test --release --test irregular_elastic -- --ignored --nocapture green_strain_bias`.
#[test]
#[ignore]
fn green_strain_bias() {
    let side = 0.2;
    for ratio in [0.6, 0.8] {
        let (nodes, bonds) = calibration::square_lattice(side, 5e-3, ratio, 1).expect("lattice");
        let n = nodes.x.len();
        let mut m = vec![[0.0f64; 3]; n];
        let mut sum_fn = vec![[0.0f64; 2]; n];
        for k in 0..bonds.a.len() {
            let (i, j) = (bonds.a[k] as usize, bonds.b[k] as usize);
            let (l, f) = (bonds.length_m[k], bonds.facet_m[k]);
            let nx = (nodes.x[j] - nodes.x[i]) / l;
            let ny = (nodes.y[j] - nodes.y[i]) / l;
            for (p, s) in [(i, 1.0), (j, -1.0)] {
                m[p][0] += f * l * nx * nx;
                m[p][1] += f * l * ny * ny;
                m[p][2] += f * l * nx * ny;
                sum_fn[p][0] += s * f * nx;
                sum_fn[p][1] += s * f * ny;
            }
        }
        // Interior nodes: a closed cell (Σ f n = 0), more than 2 D from every face.
        let mut dev = Vec::new();
        for p in 0..n {
            let (x, y) = (nodes.x[p], nodes.y[p]);
            let inner = x > 0.01 && x < side - 0.01 && y > 0.01 && y < side - 0.01;
            let closed = libm::hypot(sum_fn[p][0], sum_fn[p][1]) < 1e-9;
            if !inner || !closed || nodes.on_face[p] {
                continue;
            }
            let a2 = 2.0 * bonds.node_area_m2[p];
            let (mxx, myy, mxy) = (m[p][0] / a2 - 1.0, m[p][1] / a2 - 1.0, m[p][2] / a2);
            // The largest eigenvalue's size of the symmetric M − I.
            let mean = 0.5 * (mxx + myy);
            let rad = (0.25 * (mxx - myy) * (mxx - myy) + mxy * mxy).sqrt();
            dev.push(mean.abs() + rad);
        }
        dev.sort_by(f64::total_cmp);
        let q = |s: f64| dev[((dev.len() - 1) as f64 * s) as usize];
        let mean = dev.iter().sum::<f64>() / dev.len() as f64;
        eprintln!(
            "ratio {ratio}: {} interior nodes; |M − I| mean {mean:.3}, median {:.3}, 95% {:.3}, largest {:.3}",
            dev.len(),
            q(0.5),
            q(0.95),
            q(1.0)
        );
    }
}

/// A candidate energy for the irregular lattice, built only as a stiffness to see its elastic
/// response (docs/model.md, "The irregular lattice's fracture energy"): a vector spring per bond,
/// ½ (2μ f / l) |Δu|², plus a node term ½ A_p λ (tr ε_p)², ε_p the Voronoi (Green) gradient over
/// p's bonds. With λ = 0 an affine field is exactly its equilibrium; with λ > 0 it is one as far
/// as the Green gradient reads it.
mod green_volumetric {
    use dlsm::irregular::calibration::square_lattice;
    use dlsm::irregular::{Bonds, Nodes};
    use std::collections::BTreeMap;

    pub const SIDE_M: f64 = 0.2;

    pub struct Block {
        pub nodes: Nodes,
        pub bonds: Bonds,
        /// Rows of K (2 dofs per node).
        k: Vec<BTreeMap<usize, f64>>,
    }

    impl Block {
        pub fn new(ratio: f64, seed: u64, mu: f64, lambda: f64) -> Block {
            let (nodes, bonds) = square_lattice(SIDE_M, 5e-3, ratio, seed).expect("lattice");
            let n = nodes.x.len();
            // Each node's bonds: (other node, f n / (2 A_p)) with n from p to the other.
            let mut nb: Vec<Vec<(usize, [f64; 2])>> = vec![Vec::new(); n];
            let mut k: Vec<BTreeMap<usize, f64>> = vec![BTreeMap::new(); 2 * n];
            let mut add = |r: usize, c: usize, v: f64| *k[r].entry(c).or_insert(0.0) += v;
            for b in 0..bonds.a.len() {
                let (i, j) = (bonds.a[b] as usize, bonds.b[b] as usize);
                let (l, f) = (bonds.length_m[b], bonds.facet_m[b]);
                let nv = [(nodes.x[j] - nodes.x[i]) / l, (nodes.y[j] - nodes.y[i]) / l];
                let (wi, wj) = (
                    0.5 * f / bonds.node_area_m2[i],
                    0.5 * f / bonds.node_area_m2[j],
                );
                nb[i].push((j, [wi * nv[0], wi * nv[1]]));
                nb[j].push((i, [-wj * nv[0], -wj * nv[1]]));
                let kv = 2.0 * mu * f / l;
                for a in 0..2 {
                    add(2 * i + a, 2 * i + a, kv);
                    add(2 * j + a, 2 * j + a, kv);
                    add(2 * i + a, 2 * j + a, -kv);
                    add(2 * j + a, 2 * i + a, -kv);
                }
            }
            for (p, nbp) in nb.iter().enumerate() {
                // tr ε_p = Σ_k w_pk · (u_k − u_p): its gradient over the dofs.
                let mut g: Vec<(usize, f64)> = Vec::new();
                let mut own = [0.0; 2];
                for &(q, w) in nbp {
                    g.push((2 * q, w[0]));
                    g.push((2 * q + 1, w[1]));
                    own[0] -= w[0];
                    own[1] -= w[1];
                }
                g.push((2 * p, own[0]));
                g.push((2 * p + 1, own[1]));
                let c = bonds.node_area_m2[p] * lambda;
                for &(r, gr) in &g {
                    for &(s, gs) in &g {
                        add(r, s, c * gr * gs);
                    }
                }
            }
            Block { nodes, bonds, k }
        }

        /// (K u)_d.
        pub fn force(&self, u: &[f64], d: usize) -> f64 {
            self.k[d].iter().map(|(&c, &v)| v * u[c]).sum()
        }

        /// Equilibrium of the dofs not `fixed`, from `u` (which holds the fixed ones), by
        /// Jacobi CG.
        pub fn solve(&self, fixed: &[bool], u: &mut [f64]) {
            let nd = u.len();
            let mul = |x: &[f64], y: &mut [f64]| {
                for (d, yd) in y.iter_mut().enumerate() {
                    *yd = self.force(x, d);
                }
            };
            let diag: Vec<f64> = (0..nd).map(|d| self.k[d][&d]).collect();
            let project = |v: &mut [f64]| {
                for (vd, &f) in v.iter_mut().zip(fixed) {
                    if f {
                        *vd = 0.0;
                    }
                }
            };
            super::common::projected_cg(mul, &diag, project, u);
        }
    }
}

/// The candidate's bonds under an affine field on every face (as `bond_strain_scatter`), and
/// its E and ν from a uniaxial pull with free sides, for C20 in plane stress:
/// `cargo test --release --test irregular_elastic -- --ignored --nocapture green_volumetric`.
#[test]
#[ignore]
fn green_volumetric_scatter_and_constants() {
    use green_volumetric::{Block, SIDE_M};
    let c20 = Grade::C20.properties();
    let (e, nu) = (c20.youngs_modulus_pa, c20.poisson_ratio);
    let mu = e / (2.0 * (1.0 + nu));
    let lambda_ps = e * nu / (1.0 - nu * nu);
    let strain = 1e-4;
    for (ratio, seed, lambda) in [
        (0.8, 1, 0.0),
        (0.8, 1, lambda_ps),
        (0.8, 2, lambda_ps),
        (0.6, 1, lambda_ps),
    ] {
        let b = Block::new(ratio, seed, mu, lambda);
        let (nodes, bonds) = (&b.nodes, &b.bonds);
        let n = nodes.x.len();
        // 1. Every face node affine (ε_yy, −ν ε_yy): the interior bonds' stretch over affine.
        let fixed: Vec<bool> = (0..2 * n).map(|d| nodes.on_face[d / 2]).collect();
        let mut u = vec![0.0; 2 * n];
        for p in (0..n).filter(|&p| nodes.on_face[p]) {
            u[2 * p] = -nu * strain * nodes.x[p];
            u[2 * p + 1] = strain * nodes.y[p];
        }
        b.solve(&fixed, &mut u);
        let mut ratios = Vec::new();
        for k in 0..bonds.a.len() {
            let (i, j) = (bonds.a[k] as usize, bonds.b[k] as usize);
            let l = bonds.length_m[k];
            let nv = [(nodes.x[j] - nodes.x[i]) / l, (nodes.y[j] - nodes.y[i]) / l];
            if nodes.on_face[i] || nodes.on_face[j] || nv[1].abs() < 0.9 {
                continue;
            }
            let aff = strain * (nv[1] * nv[1] - nu * nv[0] * nv[0]);
            let un = (u[2 * j] - u[2 * i]) * nv[0] + (u[2 * j + 1] - u[2 * i + 1]) * nv[1];
            ratios.push(un / l / aff);
        }
        ratios.sort_by(f64::total_cmp);
        let mean = ratios.iter().sum::<f64>() / ratios.len() as f64;
        let sd =
            (ratios.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / ratios.len() as f64).sqrt();
        let pct = |q: f64| ratios[((ratios.len() - 1) as f64 * q) as usize];
        // 2. Uniaxial: the bottom face held along y (its leftmost node along x too), the top face
        // moved by ε_yy × side, the sides free.
        let eps = 1e-9;
        let (bottom, top): (Vec<usize>, Vec<usize>) = (
            (0..n).filter(|&p| nodes.y[p] < eps).collect(),
            (0..n).filter(|&p| nodes.y[p] > SIDE_M - eps).collect(),
        );
        let anchor = *bottom
            .iter()
            .min_by(|&&a, &&c| nodes.x[a].total_cmp(&nodes.x[c]))
            .unwrap();
        let mut fixed = vec![false; 2 * n];
        let mut u = vec![0.0; 2 * n];
        for &p in &bottom {
            fixed[2 * p + 1] = true;
        }
        fixed[2 * anchor] = true;
        for &p in &top {
            fixed[2 * p + 1] = true;
            u[2 * p + 1] = strain * SIDE_M;
        }
        b.solve(&fixed, &mut u);
        let load: f64 = top.iter().map(|&p| b.force(&u, 2 * p + 1)).sum();
        let e_meas = load / SIDE_M / strain;
        let side_ux = |x: f64| {
            let s: Vec<usize> = (0..n)
                .filter(|&p| {
                    (nodes.x[p] - x).abs() < eps
                        && nodes.y[p] > 0.25 * SIDE_M
                        && nodes.y[p] < 0.75 * SIDE_M
                })
                .collect();
            s.iter().map(|&p| u[2 * p]).sum::<f64>() / s.len() as f64
        };
        let nu_meas = -(side_ux(SIDE_M) - side_ux(0.0)) / SIDE_M / strain;
        eprintln!(
            "ratio {ratio}, seed {seed}, λ {:.2} GPa: {} bonds within 26° of the pull: stretch over affine mean {mean:.3}, sd {sd:.3}, 5% {:.3}, 95% {:.3}, max {:.3}; uniaxial E {:.3} of the target, ν {nu_meas:.3} (target {:.3})",
            lambda / 1e9,
            ratios.len(),
            pct(0.05),
            pct(0.95),
            ratios[ratios.len() - 1],
            e_meas / if lambda > 0.0 { e } else { 2.0 * mu },
            if lambda > 0.0 { nu } else { 0.0 },
        );
    }
}
