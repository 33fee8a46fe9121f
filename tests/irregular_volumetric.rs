//! The irregular lattice's candidate mechanics (src/irregular/volumetric.rs): its step conserves
//! energy (its forces are its energy's gradient) and its damage only grows.

use dlsm::irregular::calibration::square_lattice;
use dlsm::irregular::mechanics::NodeMaterial;
use dlsm::irregular::volumetric::{
    VolumetricModel, VolumetricOptions, VolumetricState, VolumetricStepper,
};
use dlsm::material::{Grade, Plane};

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
/// is not the energy's gradient would drift instead. Measured: 1.44 / 0.37 / 0.09% at time-step
/// safety 0.5 / 0.25 / 0.125 (the node terms of the faces' small cells ring at the top of the
/// spectrum, where the DLSM springs' step wobbles by 0.02%).
#[test]
fn an_undamped_elastic_volumetric_block_keeps_a_shadow_energy() {
    let (coarse, fine) = (energy_wander(0.25), energy_wander(0.125));
    println!(
        "energy wandered {:.4}% / {:.4}% at safety 0.25 / 0.125",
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
