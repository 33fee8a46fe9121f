//! The irregular lattice's bond-list step (src/irregular/step.rs): the same bits on any thread
//! count, energy conserved by the elastic step, and damage that grows and never heals.

use dlsm::bench::IrregularBenchCase;

/// The bench block stretched past its bonds' peak, so that damage grows and clusters refit.
fn cracking_block(threads: usize) -> IrregularBenchCase {
    let mut case = IrregularBenchCase::new(30_000, threads).expect("block");
    let m = &case.stepper.model;
    for p in 0..m.nodes() {
        case.state.uy[p] = 4e-4 * m.y[p] + 2e-6 * (m.x[p] * 400.0).sin();
    }
    case
}

#[test]
fn the_irregular_step_gives_the_same_bits_on_one_and_two_threads() {
    let mut one = cracking_block(1);
    let mut two = cracking_block(2);
    assert_eq!(one.stepper.threads(), 1);
    assert!(two.stepper.threads() >= 2, "no second thread here");
    let mut energies = Vec::new();
    for step in 0..60 {
        let e1 = one.stepper.step(&mut one.state, 1.0, true);
        let e2 = two.stepper.step(&mut two.state, 1.0, true);
        assert_eq!(e1, e2, "energies part at step {step}");
        energies.push(e1);
    }
    let damaged = one.state.damage.iter().filter(|&&d| d > 0.0).count();
    let fading = one.state.damage.iter().filter(|&&d| d > 0.35).count();
    assert!(
        damaged > 100,
        "only {damaged} bonds damaged: the check needs damage"
    );
    assert!(fading > 0, "no bond in the fade band: refits untested");
    for (name, a, b) in [
        ("ux", &one.state.ux, &two.state.ux),
        ("uy", &one.state.uy, &two.state.uy),
        ("vx", &one.state.vx, &two.state.vx),
        ("vy", &one.state.vy, &two.state.vy),
    ] {
        let differ = a
            .iter()
            .zip(b.iter())
            .filter(|(x, y)| x.to_bits() != y.to_bits())
            .count();
        assert_eq!(differ, 0, "{name}: {differ} nodes differ");
    }
    let differ = one
        .state
        .damage
        .iter()
        .zip(&two.state.damage)
        .filter(|(x, y)| x.to_bits() != y.to_bits())
        .count();
    assert_eq!(differ, 0, "damage: {differ} bonds differ");
    assert_eq!(one.stepper.model.w_ab, two.stepper.model.w_ab);
}

#[test]
fn damage_grows_and_never_heals() {
    let mut case = cracking_block(1);
    let mut last = case.state.damage.clone();
    let mut dissipated = 0.0;
    for _ in 0..40 {
        dissipated += case.stepper.step(&mut case.state, 1.0, true).dissipated;
        for (k, (&d, &before)) in case.state.damage.iter().zip(&last).enumerate() {
            assert!(d >= before, "bond {k} healed: {before} → {d}");
        }
        last.clone_from(&case.state.damage);
    }
    assert!(dissipated > 0.0, "damage grew but nothing was dissipated");
}

#[test]
fn an_undamped_elastic_irregular_block_keeps_its_energy() {
    // Small, sub-peak motion: strain + kinetic energy stays constant without damping.
    let mut case = IrregularBenchCase::new(20_000, 1).expect("block");
    case.stepper.damping = 0.0;
    let m = &case.stepper.model;
    for p in 0..m.nodes() {
        case.state.ux[p] = 1e-7 * (m.y[p] * 200.0).sin();
        case.state.uy[p] = 1e-7 * (m.x[p] * 150.0).cos();
        case.state.vx[p] = 0.0;
        case.state.vy[p] = 0.0;
    }
    // The energy at step n: strain at u_n, kinetic at v_n = (v_n−½ + v_n+½) / 2.
    let mut energies = Vec::new();
    for _ in 0..1500 {
        let mut st = case.state.clone();
        let strain = case.stepper.strain_energy(&mut st);
        case.stepper.step(&mut case.state, 1.0, false);
        let mass = &case.stepper.model.mass;
        let kinetic: f64 = (0..mass.len())
            .map(|p| {
                let vx = 0.5 * (st.vx[p] + case.state.vx[p]);
                let vy = 0.5 * (st.vy[p] + case.state.vy[p]);
                0.5 * mass[p] * (vx * vx + vy * vy)
            })
            .sum();
        energies.push(strain + kinetic);
    }
    // The first steps read the start's v_−½ = 0, which is no state of the motion.
    let energies = &energies[50..];
    let e0 = energies[0];
    let lo = energies.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = energies.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    assert!(
        case.state.damage.iter().all(|&d| d == 0.0),
        "the motion damaged bonds"
    );
    // Central differences conserve a shadow energy: the plain sum wobbles by O(Δt²), and a
    // force that is not the energy's gradient would drift (measured: ±0.02% over 1 450 steps).
    assert!(
        (hi - lo) / e0 < 1e-3,
        "energy wandered {:.3}% (from {e0:.4e} J: {lo:.4e} to {hi:.4e})",
        100.0 * (hi - lo) / e0
    );
}

/// `shear_damage` on the irregular lattice: a block squeezed along y (no bond stretched, shear
/// deformations up to half the strain) damages its bonds on their shear only when it is on
/// (the shear envelope is the normal one, as on the regular lattice with `law.shear_damage`).
#[test]
fn shear_damage_breaks_sheared_bonds_only_when_asked() {
    let sheared = |shear_damage: bool| {
        let mut case = IrregularBenchCase::new(20_000, 1).expect("block");
        case.stepper.shear_damage = shear_damage;
        let m = &case.stepper.model;
        // ε_yy = −4e-4: every bond shortens (by 4e-4 sin²θ), the shear deformation per length
        // reaches 2e-4 at 45°, past the peak stretch.
        for p in 0..m.nodes() {
            case.state.uy[p] = -4e-4 * m.y[p];
        }
        let peak_stretch = (0..m.bonds())
            .map(|k| m.peak[k] / m.len[k])
            .fold(f64::INFINITY, f64::min);
        case.stepper.step(&mut case.state, 1.0, false);
        let damaged = case.state.damage.iter().filter(|&&d| d > 0.0).count();
        (damaged, peak_stretch)
    };
    let ((off, peak), (on, _)) = (sheared(false), sheared(true));
    println!(
        "damaged bonds: {off} without shear damage, {on} with; smallest peak stretch {peak:.2e}"
    );
    assert!(peak < 2e-4, "the shear does not reach the peak: {peak:.2e}");
    assert_eq!(off, 0, "{off} bonds damaged on their normal stretch alone");
    assert!(on > 100, "only {on} bonds damaged in shear");
}
