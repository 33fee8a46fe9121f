//! The lining in rock's elastic answer against the closed form of a lined circular opening in an
//! infinite plane (src/closed_form.rs): the lattice's hoop strain along the lining's inner face
//! at the crown and the springline, and the far-field boundary's face stresses.
mod common;
use dlsm::closed_form::{LinedOpening, LinedSolution, PlaneElastic};
use dlsm::material::Plane;
use dlsm::sim::Column;
use dlsm::{Limits, Simulation};
use serde_json::json;

const RI: f64 = 2.7;
const RO: f64 = 3.0;
const D_MM: f64 = 50.0;
const BLOCK_MM: f64 = 12000.0;

fn elastic_lining(lambda: f64, d_mm: f64, block_mm: f64) -> Simulation {
    let spec = common::spec(json!({
        "scenario": {"kind": "lining_in_rock", "boundary": "far_field", "lambda": lambda, "block_size_mm": block_mm},
        "material": {"grade": "C60", "elastic": true},
        "particle_size_mm": d_mm,
        "loading": {"control": "static"},
        "stop": {"stress_MPa": 10.0}
    }));
    let mut sim = Simulation::new(&spec, &Limits::default(), 1).expect("valid spec");
    sim.run();
    assert!(sim.summary().error.is_none(), "{:?}", sim.summary().error);
    sim
}

/// The closed form for unit p_v at this λ (C60 in granite, plane strain).
fn unit_solution(lambda: f64) -> LinedSolution {
    LinedOpening {
        inner_radius_m: RI,
        outer_radius_m: RO,
        lining: PlaneElastic::new(35.7e9, 0.2, Plane::Strain),
        rock: PlaneElastic::new(80e9, 0.2, Plane::Strain),
    }
    .solve(1.0, lambda)
}

struct Face {
    /// Lattice and closed-form hoop strain of the inner particle layer over ±0.1 rad about θ.
    lattice: f64,
    closed: f64,
}

/// The chord strain between the two inner-layer particles nearest θ ± 0.1 rad, in the run and
/// in the closed form scaled to the far field the boundary imposes.
fn hoop_strain(sim: &Simulation, sol: &LinedSolution, theta: f64) -> (Face, f64) {
    let lat = &sim.regular().expect("the regular lattice").model.lattice;
    let st = &sim.regular().expect("the regular lattice").state;
    let ys = lat
        .particles()
        .map(|s| lat.position(s)[1])
        .fold(0.0f64, f64::max);
    // The block is centred on the opening: the box's centre.
    let c = [
        0.5 * (lat.x0 + lat.x0 + (lat.nx - 1) as f64 * lat.d),
        0.5 * (lat.y0 + lat.y0 + (lat.ny - 1) as f64 * lat.h),
    ];
    let polar = |s: usize| {
        let p = lat.position(s);
        let (dx, dy) = (p[0] - c[0], p[1] - c[1]);
        ((dx * dx + dy * dy).sqrt(), dy.atan2(dx))
    };
    let inner: Vec<usize> = lat
        .particles()
        .filter(|&s| lat.site_material[s] == 0 && polar(s).0 < RI + lat.d)
        .collect();
    let nearest = |t: f64| {
        *inner
            .iter()
            .min_by(|&&a, &&b| {
                let da = (polar(a).1 - t).abs();
                let db = (polar(b).1 - t).abs();
                da.total_cmp(&db)
            })
            .unwrap()
    };
    let (a, b) = (nearest(theta - 0.1), nearest(theta + 0.1));
    // The far field: the top face's particle nearest the middle moved as p_v times the unit field.
    let top = lat
        .particles()
        .filter(|&s| s / lat.nx == lat.ny - 1 || lat.position(s)[1] > ys - 0.5 * lat.h)
        .min_by(|&a, &b| {
            (lat.position(a)[0] - c[0])
                .abs()
                .total_cmp(&(lat.position(b)[0] - c[0]).abs())
        })
        .unwrap();
    let pt = lat.position(top);
    let p_v = st.uy[top] / sol.displacement_xy(pt[0] - c[0], pt[1] - c[1])[1];
    let chord = |pa: [f64; 2], pb: [f64; 2], ua: [f64; 2], ub: [f64; 2]| {
        let e = [pb[0] - pa[0], pb[1] - pa[1]];
        let l = (e[0] * e[0] + e[1] * e[1]).sqrt();
        ((ub[0] - ua[0]) * e[0] + (ub[1] - ua[1]) * e[1]) / (l * l)
    };
    let (pa, pb) = (lat.position(a), lat.position(b));
    let lattice = chord(pa, pb, [st.ux[a], st.uy[a]], [st.ux[b], st.uy[b]]);
    let ua = sol.displacement_xy(pa[0] - c[0], pa[1] - c[1]);
    let ub = sol.displacement_xy(pb[0] - c[0], pb[1] - c[1]);
    let closed = p_v * chord(pa, pb, ua, ub);
    (Face { lattice, closed }, p_v)
}

#[test]
fn the_elastic_lining_in_rock_has_the_closed_form_hoop_strain_at_crown_and_springline() {
    let runs: Vec<(f64, Simulation)> = std::thread::scope(|s| {
        let h: Vec<_> = [0.5, 1.0, 2.0]
            .into_iter()
            .map(|l| s.spawn(move || (l, elastic_lining(l, D_MM, BLOCK_MM))))
            .collect();
        h.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (lambda, sim) in &runs {
        let sol = unit_solution(*lambda);
        for (name, theta) in [("springline", 0.0), ("crown", std::f64::consts::FRAC_PI_2)] {
            let (f, p_v) = hoop_strain(sim, &sol, theta);
            let hoop = sol.inner_hoop_stress(theta) * p_v / 1e6;
            println!(
                "λ = {lambda} {name}: hoop strain lattice {:.4e}, closed form {:.4e} (ratio {:.4}); inner-face hoop stress {hoop:.2} MPa at p_v = {:.2} MPa",
                f.lattice,
                f.closed,
                f.lattice / f.closed,
                p_v / 1e6
            );
            assert!(
                (f.lattice / f.closed - 1.0).abs() < 0.05,
                "λ = {lambda} {name}: hoop strain {:.4e} against the closed form's {:.4e}",
                f.lattice,
                f.closed
            );
        }
        // The faces' reactions, read as the far field they carry, are the far field the
        // boundary imposes.
        let c = sim.curve();
        let sv = *c.column(Column::SigmaV).unwrap().last().unwrap();
        let sh = *c.column(Column::SigmaH).unwrap().last().unwrap();
        let (_, p_v) = hoop_strain(sim, &sol, 0.0);
        println!(
            "λ = {lambda}: σ_v {sv:.3}, σ_h {sh:.3} MPa from the faces; far field p_v {:.3}, p_h {:.3} MPa",
            p_v / 1e6,
            lambda * p_v / 1e6
        );
        assert!(
            (sv / (p_v / 1e6) - 1.0).abs() < 0.02,
            "σ_v {sv} against p_v {}",
            p_v / 1e6
        );
        assert!(
            (sh / sv / lambda - 1.0).abs() < 0.02,
            "σ_h/σ_v = {}",
            sh / sv
        );
    }
}

/// A lattice turned against the specimen (`lattice.orientation_deg`): the far field turns
/// against the lattice instead, and the faces' reactions, turned back into the specimen's axes,
/// still read σ_v and σ_h = λ σ_v.
#[test]
fn a_turned_lattice_reads_the_same_in_situ_stresses_in_the_specimens_axes() {
    for phi in [15.0, 30.0] {
        let spec = common::spec(json!({
            "scenario": {"kind": "lining_in_rock", "boundary": "far_field", "lambda": 0.5, "block_size_mm": 12000},
            "material": {"grade": "C60", "elastic": true},
            "particle_size_mm": 100,
            "lattice": {"orientation_deg": phi},
            "loading": {"control": "static"},
            "stop": {"stress_MPa": 10.0}
        }));
        let mut sim = Simulation::new(&spec, &Limits::default(), 1).expect("valid spec");
        sim.run();
        let c = sim.curve();
        let sv = *c.column(Column::SigmaV).unwrap().last().unwrap();
        let sh = *c.column(Column::SigmaH).unwrap().last().unwrap();
        println!("φ = {phi}°: σ_v {sv:.3}, σ_h {sh:.3} MPa");
        // The stop reads the larger stress, σ_v here, past 10 MPa by at most an increment's step.
        assert!(
            (10.0..10.6).contains(&sv),
            "φ = {phi}°: σ_v {sv} at the 10 MPa stop"
        );
        assert!(
            (sh / sv / 0.5 - 1.0).abs() < 0.02,
            "φ = {phi}°: σ_h/σ_v = {}",
            sh / sv
        );
    }
}
