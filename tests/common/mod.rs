#![allow(dead_code)]
use dlsm::sim::Column;
use dlsm::{Limits, Simulation, Spec};

pub fn spec(v: serde_json::Value) -> Spec {
    serde_json::from_value(v).expect("test spec parses")
}

pub fn run(v: serde_json::Value) -> Simulation {
    let mut sim = Simulation::new(&spec(v), &Limits::default(), 1).expect("valid spec");
    sim.run();
    assert!(
        sim.summary().error.is_none(),
        "run failed: {:?}",
        sim.summary().error
    );
    sim
}

/// A run's load–CMOD curve as (CMOD mm, load kN).
pub fn cmod_load(sim: &Simulation) -> Vec<(f64, f64)> {
    let c = sim.curve();
    c.column(Column::Cmod)
        .expect("the curve has a CMOD")
        .into_iter()
        .zip(c.column(Column::Load).expect("the curve has a load"))
        .collect()
}

/// The load at a CMOD, interpolated on a curve of (CMOD, load) rising in CMOD.
pub fn load_at(curve: &[(f64, f64)], cmod: f64) -> f64 {
    let i = curve
        .iter()
        .position(|p| p.0 >= cmod)
        .expect("the curve reaches it");
    let (a, b) = (curve[i - 1], curve[i]);
    a.1 + (b.1 - a.1) * (cmod - a.0) / (b.0 - a.0)
}

/// Equilibrium K u = 0 of the free dofs by Jacobi-preconditioned conjugate gradients, from `u`
/// (which holds the constrained values): `mul` gives K x, `diag` K's diagonal, `project` zeroes a
/// vector's constrained parts (fixed dofs, the constrained direction of a roller), so the search
/// stays in the free subspace. Converged at a residual of 1e-12 of the first; panics otherwise.
pub fn projected_cg(
    mul: impl Fn(&[f64], &mut [f64]),
    diag: &[f64],
    project: impl Fn(&mut [f64]),
    u: &mut [f64],
) {
    let nd = u.len();
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let precondition = |r: &[f64]| {
        let mut z: Vec<f64> = r.iter().zip(diag).map(|(a, d)| a / d).collect();
        project(&mut z);
        z
    };
    let mut r = vec![0.0; nd];
    mul(u, &mut r);
    r.iter_mut().for_each(|v| *v = -*v);
    project(&mut r);
    let mut z = precondition(&r);
    let mut p = z.clone();
    let mut rz = dot(&r, &z);
    let r0 = rz.abs().sqrt();
    let mut q = vec![0.0; nd];
    for _ in 0..20_000 {
        mul(&p, &mut q);
        project(&mut q);
        let alpha = rz / dot(&p, &q);
        for d in 0..nd {
            u[d] += alpha * p[d];
            r[d] -= alpha * q[d];
        }
        z = precondition(&r);
        let rz1 = dot(&r, &z);
        if rz1.abs().sqrt() < 1e-12 * r0 {
            return;
        }
        for d in 0..nd {
            p[d] = z[d] + rz1 / rz * p[d];
        }
        rz = rz1;
    }
    panic!("CG did not converge");
}
