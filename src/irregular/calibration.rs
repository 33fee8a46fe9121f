//! The irregular lattice's elastic calibration: the spring constants that give the asked E and ν
//! once the lattice has relaxed.
//!
//! Strain-energy equivalence with each bond's own share of the area (k = κ Δ f / l, `Facet`) is
//! exact for a homogeneous strain held affinely, but an irregular lattice does not stay affine: a
//! node whose bonds are not centrosymmetric is pushed off the affine position, and the relaxed
//! block is softer and more contractile than the springs' κ say (C20's ν = 0.2 in plane stress
//! reads E 9% low and ν 0.27). The relaxed constants are a property of the node statistics alone
//! (the lattice is scale-free, and the response is homogeneous of degree one in κ_n, κ_s), so they
//! are measured once on a block per minimum-distance ratio and input ν and tabulated here; a
//! spec's E and ν are turned into the input E and ν that give them (`input_constants`).
//!
//! The table is the plane-stress parametrisation of the in-plane response: plane strain (E, ν)
//! is the in-plane E / (1 − ν²), ν / (1 − ν), and its springs are plane stress's for those.
//! `measure_point` rebuilds any entry (tests/irregular_elastic.rs compares the table with fresh
//! blocks of other seeds).

use super::elastic::uniaxial_reading;
use super::mechanics::{IrregularModel, MechanicsOptions, NodeMaterial, StiffnessRule};
use super::step::IrregularStepper;
use super::{place_nodes, triangulate, Bonds, Nodes};
use crate::cluster::Fade;
use crate::geometry::{Geometry, Region, Shape};
use crate::material::{MacroMaterial, Plane};

/// Block of the measurement, in particle sizes, and the seeds averaged.
pub const BLOCK_D: f64 = 48.0;
pub const SEEDS: [u64; 2] = [101, 102];
/// The grid: minimum-distance ratios and input ν (plane stress).
pub const RATIOS: [f64; 13] = [
    0.35, 0.4, 0.45, 0.5, 0.55, 0.6, 0.65, 0.7, 0.75, 0.8, 0.85, 0.9, 0.95,
];
pub const NU_IN: [f64; 12] = [
    -0.2, -0.15, -0.1, -0.05, 0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.325,
];

/// An irregular square block of `BLOCK_D` particle sizes with one elastic material, its springs
/// uncalibrated (what the table measures).
pub fn block(
    d_m: f64,
    ratio: f64,
    seed: u64,
    material: MacroMaterial,
    plane: Plane,
) -> Result<IrregularModel, String> {
    elastic_square(BLOCK_D * d_m, d_m, ratio, seed, material, plane, 1.0, false)
}

/// An irregular elastic square of side `side_m` at particle size `d_m` and thickness
/// `thickness_m`, its springs `calibrated` or not (linear kinematics: for elastic solutions).
#[allow(clippy::too_many_arguments)]
pub fn elastic_square(
    side_m: f64,
    d_m: f64,
    ratio: f64,
    seed: u64,
    material: MacroMaterial,
    plane: Plane,
    thickness_m: f64,
    calibrated: bool,
) -> Result<IrregularModel, String> {
    let (nodes, bonds) = square_lattice(side_m, d_m, ratio, seed)?;
    IrregularModel::new(
        &nodes,
        &bonds,
        &[NodeMaterial {
            macro_: material,
            law: None,
        }],
        MechanicsOptions {
            plane,
            thickness_m,
            rule: StiffnessRule::Facet,
            second_order: false,
            fade: Fade::new(0.5, 0.3),
            closure: true,
            friction: 0.6,
            energy_regularised: false,
            calibrated,
        },
    )
}

/// The nodes and bonds of a square of side `side_m` with its corner at the origin.
pub fn square_lattice(
    side_m: f64,
    d_m: f64,
    ratio: f64,
    seed: u64,
) -> Result<(Nodes, Bonds), String> {
    let w = side_m;
    let geom = Geometry {
        regions: vec![Region::solid(
            Shape::Rect {
                x0: 0.0,
                y0: 0.0,
                x1: w,
                y1: w,
            },
            0,
        )],
    };
    let nodes =
        place_nodes(&geom, [0.0, 0.0, w, w], d_m, ratio, seed).map_err(|e| e.to_string())?;
    let bonds = triangulate(&nodes, &geom).map_err(|e| e.to_string())?;
    Ok((nodes, bonds))
}

/// The relaxed in-plane (E / E_in, ν) of blocks at `ratio` whose springs take (E_in, ν_in) in
/// plane stress, averaged over `seeds` and over pulls along x and y.
pub fn measure_point(ratio: f64, nu_in: f64, seeds: &[u64]) -> Result<(f64, f64), String> {
    let e_in = 30e9;
    let material = MacroMaterial {
        youngs_modulus_pa: e_in,
        poisson_ratio: nu_in,
        density_kg_m3: 2450.0,
        tensile_strength_pa: 3e6,
        fracture_energy_n_m: 100.0,
        elastic: true,
    };
    let (mut e, mut nu) = (0.0, 0.0);
    for &seed in seeds {
        let m = block(0.01, ratio, seed, material, Plane::Stress)?;
        let mut s = IrregularStepper::new(m, 1, 0.5);
        for axis in 0..2 {
            let r = uniaxial_reading(&mut s, axis)?;
            e += r.youngs_modulus_pa / e_in;
            nu += r.poisson_ratio;
        }
    }
    let n = 2.0 * seeds.len() as f64;
    Ok((e / n, nu / n))
}

/// The spring constants' (E_in, ν_in) for the asked (E, ν) in `plane` at `ratio`: the plane
/// they are to be used in is the same (`stiffness_half` with `plane`). Errors where ν is out of
/// the table's reach.
pub fn input_constants(ratio: f64, e_pa: f64, nu: f64, plane: Plane) -> Result<(f64, f64), String> {
    // The in-plane (plane-stress form) target.
    let (e2, nu2) = match plane {
        Plane::Stress => (e_pa, nu),
        Plane::Strain => (e_pa / (1.0 - nu * nu), nu / (1.0 - nu)),
    };
    // Interpolate the table's rows at this ratio.
    let r = ratio.clamp(RATIOS[0], RATIOS[RATIOS.len() - 1]);
    let i = RATIOS
        .iter()
        .position(|&x| x >= r)
        .unwrap_or(RATIOS.len() - 1)
        .max(1);
    let t = (r - RATIOS[i - 1]) / (RATIOS[i] - RATIOS[i - 1]);
    let row: Vec<(f64, f64)> = (0..NU_IN.len())
        .map(|k| {
            let (a, b) = (TABLE[i - 1][k], TABLE[i][k]);
            (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1))
        })
        .collect();
    // ν_eff rises with ν_in: invert it piecewise linearly.
    let k = (1..row.len())
        .find(|&k| row[k].1 >= nu2)
        .filter(|&k| row[k - 1].1 <= nu2)
        .ok_or_else(|| {
            format!(
                "an irregular lattice at min_distance_ratio {ratio} reaches an in-plane ν of {:.3} to {:.3}, not {nu2:.3}",
                row[0].1,
                row[row.len() - 1].1
            )
        })?;
    let s = (nu2 - row[k - 1].1) / (row[k].1 - row[k - 1].1);
    let nu_in2 = NU_IN[k - 1] + s * (NU_IN[k] - NU_IN[k - 1]);
    let e_ratio = row[k - 1].0 + s * (row[k].0 - row[k - 1].0);
    let e_in2 = e2 / e_ratio;
    // Back to `plane`'s parametrisation.
    Ok(match plane {
        Plane::Stress => (e_in2, nu_in2),
        Plane::Strain => {
            let nu_in = nu_in2 / (1.0 + nu_in2);
            (e_in2 * (1.0 - nu_in * nu_in), nu_in)
        }
    })
}

/// (E / E_in, ν) per ratio (rows, `RATIOS`) and input ν (columns, `NU_IN`), from `measure_point`
/// with `SEEDS` (tests/irregular_elastic.rs, `calibration_table`, prints it).
#[rustfmt::skip]
pub const TABLE: [[(f64, f64); 12]; 13] = include!("calibration_table.in");
