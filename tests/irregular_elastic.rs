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
