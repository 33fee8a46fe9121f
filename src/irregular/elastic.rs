//! The irregular lattice's elastic response at rest: the static equilibrium of its undamaged
//! springs under prescribed face displacements, solved by Jacobi-preconditioned conjugate
//! gradients on the step's own forces, and the E and ν a uniaxial block reads from it. This is
//! how the micro–macro relations are checked (docs/model.md, "The irregular lattice's stiffness").

use super::step::{IrregularState, IrregularStepper};

/// What a uniaxial block gives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ElasticReading {
    pub youngs_modulus_pa: f64,
    pub poisson_ratio: f64,
    pub cg_iterations: usize,
}

/// Relative residual at which the equilibrium counts as found.
const TOLERANCE: f64 = 1e-10;

/// Solves for the free displacements with `fixed[dof]` = Some(value) prescribed (dof 2p + d),
/// leaving the state at equilibrium; returns the CG iterations. Linear kinematics are assumed
/// (the model's `rot` 0): the forces are then linear in the displacements.
pub fn equilibrium(
    stepper: &mut IrregularStepper,
    state: &mut IrregularState,
    fixed: &[Option<f64>],
) -> Result<usize, String> {
    let nn = stepper.model.nodes();
    let mut f = vec![[0.0; 2]; nn];
    let set = |st: &mut IrregularState, x: &[f64], with_fixed: bool| {
        for p in 0..nn {
            for d in 0..2 {
                let v = match fixed[2 * p + d] {
                    Some(u) if with_fixed => u,
                    Some(_) => 0.0,
                    None => x[2 * p + d],
                };
                if d == 0 {
                    st.ux[p] = v;
                } else {
                    st.uy[p] = v;
                }
            }
        }
    };
    let zeros = vec![0.0; 2 * nn];
    set(state, &zeros, true);
    stepper.forces(state, &mut f);
    // K_ff u_f = F_f(u_c): the forces the prescribed displacements put on the free dofs.
    let mut r: Vec<f64> = (0..2 * nn)
        .map(|i| {
            if fixed[i].is_none() {
                f[i / 2][i % 2]
            } else {
                0.0
            }
        })
        .collect();
    // Jacobi: each dof's springs along its axis (an upper estimate of K's diagonal).
    let mut diag = vec![0.0; 2 * nn];
    for p in 0..nn {
        for (k, _, _) in stepper.model.neighbours(p) {
            let n = stepper.model.n[k];
            for d in 0..2 {
                diag[2 * p + d] +=
                    stepper.model.kn[k] * n[d] * n[d] + stepper.model.ks[k] * (1.0 - n[d] * n[d]);
            }
        }
    }
    let mut x = vec![0.0; 2 * nn];
    let mut g = vec![[0.0; 2]; nn];
    let mut apply =
        |stepper: &mut IrregularStepper, st: &mut IrregularState, v: &[f64], y: &mut [f64]| {
            set(st, v, false);
            stepper.forces(st, &mut g);
            for i in 0..2 * nn {
                y[i] = if fixed[i].is_none() {
                    -g[i / 2][i % 2]
                } else {
                    0.0
                };
            }
        };
    let precondition = |r: &[f64], z: &mut [f64]| {
        for i in 0..2 * nn {
            z[i] = if fixed[i].is_none() && diag[i] > 0.0 {
                r[i] / diag[i]
            } else {
                0.0
            };
        }
    };
    let norm0 = r.iter().map(|v| v * v).sum::<f64>().sqrt();
    let mut z = vec![0.0; 2 * nn];
    precondition(&r, &mut z);
    let mut p = z.clone();
    let mut rz: f64 = r.iter().zip(&z).map(|(a, b)| a * b).sum();
    let mut ap = vec![0.0; 2 * nn];
    let max_iterations = 20 * nn + 200;
    let mut it = 0;
    while it < max_iterations {
        let rnorm = r.iter().map(|v| v * v).sum::<f64>().sqrt();
        if rnorm <= TOLERANCE * norm0 || norm0 == 0.0 {
            break;
        }
        apply(stepper, state, &p, &mut ap);
        let pap: f64 = p.iter().zip(&ap).map(|(a, b)| a * b).sum();
        if pap.is_nan() || pap <= 0.0 {
            return Err(format!(
                "the stiffness is not positive definite (pᵀKp = {pap:e})"
            ));
        }
        let alpha = rz / pap;
        for i in 0..2 * nn {
            x[i] += alpha * p[i];
            r[i] -= alpha * ap[i];
        }
        precondition(&r, &mut z);
        let rz_new: f64 = r.iter().zip(&z).map(|(a, b)| a * b).sum();
        let beta = rz_new / rz;
        rz = rz_new;
        for i in 0..2 * nn {
            p[i] = z[i] + beta * p[i];
        }
        it += 1;
    }
    if it >= max_iterations {
        return Err(format!("no equilibrium in {it} iterations"));
    }
    set(state, &x, true);
    Ok(it)
}

/// E and ν of a rectangular block pulled along `axis` (0: x, 1: y): the faces normal to it on
/// rollers, one moved by a strain of 1e-4, the other held, one corner node held across; the
/// stress from the moved face's reaction over the block's width, the strains from a least-squares
/// linear fit of the displacements of the nodes in the block's middle half both ways (away from
/// the faces' own layer).
pub fn uniaxial_reading(
    stepper: &mut IrregularStepper,
    axis: usize,
) -> Result<ElasticReading, String> {
    let m = &stepper.model;
    let nn = m.nodes();
    let coord = |p: usize, d: usize| if d == 0 { m.x[p] } else { m.y[p] };
    let lo = |d: usize| (0..nn).map(|p| coord(p, d)).fold(f64::INFINITY, f64::min);
    let hi = |d: usize| {
        (0..nn)
            .map(|p| coord(p, d))
            .fold(f64::NEG_INFINITY, f64::max)
    };
    let (x0, x1, y0, y1) = (lo(0), hi(0), lo(1), hi(1));
    let (len, width) = if axis == 0 {
        (x1 - x0, y1 - y0)
    } else {
        (y1 - y0, x1 - x0)
    };
    let (a0, a1) = if axis == 0 { (x0, x1) } else { (y0, y1) };
    let eps = 1e-9 * len;
    let strain = 1e-4;
    let other = 1 - axis;
    let mut fixed = vec![None; 2 * nn];
    let mut moved = Vec::new();
    let mut anchor = None;
    for p in 0..nn {
        let c = coord(p, axis);
        if c <= a0 + eps {
            fixed[2 * p + axis] = Some(0.0);
            if anchor.is_none_or(|q: usize| coord(p, other) < coord(q, other)) {
                anchor = Some(p);
            }
        } else if c >= a1 - eps {
            fixed[2 * p + axis] = Some(strain * len);
            moved.push(p);
        }
    }
    let anchor = anchor.ok_or("no node on the held face")?;
    fixed[2 * anchor + other] = Some(0.0);
    let mut state = IrregularState::new(&stepper.model);
    let iterations = equilibrium(stepper, &mut state, &fixed)?;
    let mut f = vec![[0.0; 2]; nn];
    stepper.forces(&mut state, &mut f);
    let reaction: f64 = -moved.iter().map(|&p| f[p][axis]).sum::<f64>();
    let stress = reaction / (width * stepper.model.thickness_m);
    // Least-squares u = c0 + c1 x + c2 y over the middle half, per component.
    let m = &stepper.model;
    let (xm0, xm1) = (x0 + 0.25 * (x1 - x0), x0 + 0.75 * (x1 - x0));
    let (ym0, ym1) = (y0 + 0.25 * (y1 - y0), y0 + 0.75 * (y1 - y0));
    let mut a = nalgebra::Matrix3::<f64>::zeros();
    let mut bx = nalgebra::Vector3::<f64>::zeros();
    let mut by = nalgebra::Vector3::<f64>::zeros();
    for p in 0..nn {
        if m.x[p] < xm0 || m.x[p] > xm1 || m.y[p] < ym0 || m.y[p] > ym1 {
            continue;
        }
        let r = nalgebra::Vector3::new(1.0, m.x[p] - x0, m.y[p] - y0);
        a += r * r.transpose();
        bx += r * state.ux[p];
        by += r * state.uy[p];
    }
    let inv = a.try_inverse().ok_or("too few nodes in the gauge")?;
    let (cx, cy) = (inv * bx, inv * by);
    let (exx, eyy) = (cx[1], cy[2]);
    let (along, across) = if axis == 0 { (exx, eyy) } else { (eyy, exx) };
    Ok(ElasticReading {
        youngs_modulus_pa: stress / along,
        poisson_ratio: -across / along,
        cg_iterations: iterations,
    })
}
