//! One bond driven through the quasi-brittle law (corrected Eqs. 8–12).
use dlsm::kernel::{bond_response, KClass};
use dlsm::material::Grade;
use dlsm::params::{micro_params, QuasiBrittleFactors, BETA};

fn class() -> (KClass, f64, f64, f64) {
    let p = micro_params(
        &Grade::C20.properties(),
        0.01,
        &QuasiBrittleFactors {
            gamma: 0.8,
            theta: 1.5,
            xi: 0.5,
        },
    );
    let k = KClass {
        kn: 1e9,
        ks: 3e8,
        uu: p.u_ultimate_m,
        d1: p.delta1,
        d2: p.delta2,
        suu: f64::INFINITY,
        sd1: 1.0,
        sd2: 1.0,
    };
    (k, p.u_ultimate_m, p.delta1, p.delta2)
}

/// Normal force of a bond at normal deformation u, with stored damage d.
fn force(c: &KClass, u: f64, d: f32) -> (f64, f32) {
    let (f, dn, _) = bond_response(c, 1.0, d, [1.0, 0.0], [u, 0.0], [0.0; 3], 0.01, false);
    (f[0], dn)
}

#[test]
fn envelope_peaks_at_k_delta1_u_and_passes_the_beta_point_to_zero_at_u_ultimate() {
    let (c, uu, d1, d2) = class();
    let (fp, _) = force(&c, d1 * uu, 0.0);
    assert!((fp - c.kn * d1 * uu).abs() / fp < 1e-6, "peak {fp}");
    let (fb, _) = force(&c, d2 * uu, 0.0);
    // Damage is stored as f32 rounded up, so the force may sit up to one f32 step of the undamaged
    // force k·u below the envelope.
    let f32_step = c.kn * d2 * uu * f32::EPSILON as f64;
    assert!(
        (fb - BETA * c.kn * d1 * uu).abs() <= f32_step + 1e-9 * fp,
        "beta point {fb}"
    );
    let (f0, d) = force(&c, uu, 0.0);
    assert_eq!(f0, 0.0);
    assert_eq!(d, 1.0);
}

#[test]
fn force_is_continuous_along_the_envelope() {
    let (c, uu, _, _) = class();
    let n = 20_000;
    let mut prev = 0.0;
    let peak = c.kn * c.d1 * uu;
    for i in 1..=n {
        let u = 1.1 * uu * i as f64 / n as f64;
        let (f, _) = force(&c, u, 0.0);
        // Largest jump between neighbouring points: the steepest slope (k) times the spacing.
        assert!(
            (f - prev).abs() <= c.kn * 1.1 * uu / n as f64 * 1.0001 + 1e-9 * peak,
            "jump at u = {u}"
        );
        prev = f;
    }
}

#[test]
fn unloading_follows_the_damaged_secant_and_damage_never_heals() {
    let (c, uu, d1, d2) = class();
    // Load into softening, then unload to half the deformation, then reload.
    let u_max = 0.5 * (d1 + d2) * uu;
    let mut d = 0.0f32;
    for i in 0..=100 {
        d = force(&c, u_max * i as f64 / 100.0, d).1;
    }
    let (f_at_max, _) = force(&c, u_max, d);
    let secant = f_at_max / u_max;
    for frac in [0.75, 0.5, 0.25, -0.25] {
        let u = u_max * frac;
        let (f, dn) = force(&c, u, d);
        assert_eq!(dn, d, "damage changed while unloading");
        assert!(
            (f - secant * u).abs() <= 1e-9 * f_at_max,
            "off the secant at {frac}"
        );
    }
    // Reloading to u_max ends where it left off; beyond it the envelope resumes.
    let (f_back, _) = force(&c, u_max, d);
    assert!((f_back - f_at_max).abs() <= 1e-9 * f_at_max);
    let (f_beyond, d2b) = force(&c, 1.1 * u_max, d);
    assert!(d2b > d && f_beyond < f_at_max);
    // Compression creates no damage.
    let (_, dc) = force(&c, -10.0 * uu, 0.0);
    assert_eq!(dc, 0.0);
}
