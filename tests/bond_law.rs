//! One bond driven through the quasi-brittle law (corrected Eqs. 8–12).
use dlsm::kernel::{bond_response, shear_part, KClass};
use dlsm::lattice::DIRS;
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
        rot: 0.0,
        closure: false,
        friction: 0.0,
    };
    (k, p.u_ultimate_m, p.delta1, p.delta2)
}

/// Normal force of a bond at normal deformation u, with stored damage d.
fn force(c: &KClass, u: f64, d: f32) -> (f64, f32) {
    let r = bond_response(c, 1.0, d, [1.0, 0.0], [u, 0.0], [0.0; 3], 0.01, false);
    let (f, dn) = (r.f, r.damage);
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

/// A bond of length l turned rigidly by θ: the linear kinematics of Eq. 13 read a compression
/// l (cos θ − 1) ≈ −l θ²/2; the second-order ones (`rot` = 1/(2l)) read O(l θ⁴), and stretching
/// the turned bond gives a force along its new direction.
#[test]
fn second_order_kinematics_read_no_deformation_in_a_rigid_rotation() {
    let (mut c, uu, d1, _) = class();
    let l = 0.01;
    let theta: f64 = 0.02;
    let du = [l * (theta.cos() - 1.0), l * theta.sin()];
    let linear = bond_response(&c, 1.0, 0.0, [1.0, 0.0], du, [0.0; 3], l, false).f;
    assert!((linear[0] / c.kn - l * (theta.cos() - 1.0)).abs() < 1e-15);
    c.rot = 0.5 / l;
    let r = bond_response(&c, 1.0, 0.0, [1.0, 0.0], du, [0.0; 3], l, false);
    let (f, d, e) = (r.f, r.damage, r.dissipation);
    let un = (f[0] * f[0] + f[1] * f[1]).sqrt() / c.kn;
    assert!(un < 1e-3 * l * theta * theta / 2.0, "reads {un} m");
    assert!(un < 1e-3 * uu);
    assert_eq!(d, 0.0);
    assert!(e / c.kn < 1e-6 * (l * theta * theta / 2.0).powi(2));
    // Stretch the turned bond by s (half its peak): the force is k_n s along (cos θ, sin θ), up to
    // terms of order θ².
    let s = 0.5 * d1 * uu;
    let du = [du[0] + s * theta.cos(), du[1] + s * theta.sin()];
    let f = bond_response(&c, 1.0, 0.0, [1.0, 0.0], du, [0.0; 3], l, false).f;
    let mag = (f[0] * f[0] + f[1] * f[1]).sqrt();
    assert!(
        (mag / (c.kn * s) - 1.0).abs() < 1e-3,
        "force {mag} against {}",
        c.kn * s
    );
    assert!((f[1].atan2(f[0]) - theta).abs() < 1e-3 * theta);
}

/// The kernel's shear deformation (four hoisted coefficients per direction) is Eq. 21's
/// u_s = l (ε n − (nᵀ ε n) n) of the bond strain ε = (ε_i + ε_j) / 2, to rounding, for every bond
/// direction and strains of either sign, and it is perpendicular to the bond.
#[test]
fn shear_deformation_is_the_strain_across_the_bond_for_every_direction() {
    let l = 0.004;
    let strains = [
        [1e-4, 0.0, 0.0],
        [0.0, -2e-4, 0.0],
        [0.0, 0.0, 3e-4],
        [1.5e-4, -0.7e-4, 2.2e-4],
        [-3e-5, 8e-5, -6e-5],
    ];
    for n in DIRS {
        for es in strains {
            let e: [f64; 3] = std::array::from_fn(|c| 0.5 * es[c]);
            let t = [e[0] * n[0] + e[2] * n[1], e[2] * n[0] + e[1] * n[1]];
            let tn = t[0] * n[0] + t[1] * n[1];
            let direct = [l * (t[0] - tn * n[0]), l * (t[1] - tn * n[1])];
            let (us, us2) = shear_part(n, es, l);
            let scale = l * 3e-4;
            for c in 0..2 {
                assert!(
                    (us[c] - direct[c]).abs() <= 1e-14 * scale,
                    "n = {n:?}, strains {es:?}: u_s[{c}] {} against {}",
                    us[c],
                    direct[c]
                );
            }
            assert!((us2 - (direct[0].powi(2) + direct[1].powi(2))).abs() <= 1e-13 * scale * scale);
            assert!((us[0] * n[0] + us[1] * n[1]).abs() <= 1e-14 * scale);
        }
    }
}
