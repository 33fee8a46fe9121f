//! The WebAssembly build gives the same numbers as the native core (`dlsm run` uses the same
//! `Simulation`): same spec and seed, same peak load, broken bonds and steps, to the bit.
//!
//! The wasm side runs under Node.js from `web/pkg-node/` (built by `scripts/build-web.sh`, which
//! `scripts/test-web.sh` runs first and then sets `DLSM_REQUIRE_WASM=1`). Without that variable
//! (or `DLSM_WASM_NODE_PKG`) the comparison is skipped: a wasm build left over from older core
//! sources would compare stale numbers.

use std::path::PathBuf;
use std::process::Command;

/// A brittle notched beam with Weibull bonds: cracks within a few seconds and breaks bonds.
const SPEC: &str = r#"{"scenario":{"kind":"three_point_bending"},"particle_size_mm":10,
    "law":{"kind":"brittle"},"heterogeneity":{"weibull_m":6},"seed":7,
    "loading":{"ramp_steps":1},"stop":{"cmod_mm":0.08}}"#;

const SPEC_DEFAULT_RAMP: &str = r#"{"scenario":{"kind":"three_point_bending"},"particle_size_mm":10,
    "law":{"kind":"brittle"},"seed":3,"stop":{"cmod_mm":0.06}}"#;

/// The static solver (profile Cholesky, CG, Anderson mixing): its sums have a fixed order too.
const SPEC_STATIC: &str = r#"{"scenario":{"kind":"three_point_bending"},"particle_size_mm":10,
    "heterogeneity":{"weibull_m":6},"seed":5,"loading":{"control":"static"},
    "stop":{"cmod_mm":0.3}}"#;

/// A lining in rock past its first cracks, with crack closure (the default): damaged bonds in
/// compression take the full law's path in both builds, and the far-field boundary's velocities
/// come from the closed form (`libm`'s trigonometry on both targets).
const SPEC_LINING: &str = r#"{"scenario":{"kind":"lining_in_rock","boundary":"far_field","lambda":0.5,"block_size_mm":9000,
    "inner_radius_mm":1950},"material":{"grade":"C60"},"particle_size_mm":100,
    "law":{"kind":"quasi_brittle","shear_damage":true},"stop":{"stress_MPa":16}}"#;

/// A lining in exterior rock (the default boundary) past its first cracks: the elastic start's
/// conjugate-gradient solve and the exterior's Fourier sums run in a fixed order on both targets.
const SPEC_EXTERIOR: &str = r#"{"scenario":{"kind":"lining_in_rock","lambda":0.5},
    "material":{"grade":"C60"},"particle_size_mm":100,"stop":{"stress_MPa":14}}"#;

/// The notched block on the irregular lattice past its peak: node placement (ChaCha8, the
/// Morton sort), the triangulation, the model and the four passes in the same order on both
/// targets.
const SPEC_IRREGULAR: &str = r#"{"scenario":{"kind":"uniaxial","notch_depth_mm":10},
    "particle_size_mm":10,"lattice":{"kind":"irregular","seed":3},"stop":{"strain":0.001}}"#;

fn web_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../web")
}

#[test]
fn wasm_and_native_agree() {
    compare(SPEC);
}

/// The default start-up ramp: it uses `libm::cos` (the platform's cos differed from WASM's in the
/// last bit: native 1.97876 kN / 55270 steps against WASM 2.03802 kN / 55240 steps).
#[test]
fn default_ramp_agrees() {
    compare(SPEC_DEFAULT_RAMP);
}

#[test]
fn static_loading_agrees() {
    compare(SPEC_STATIC);
}

#[test]
fn a_cracking_lining_in_rock_with_crack_closure_agrees() {
    compare(SPEC_LINING);
}

#[test]
fn a_cracking_lining_in_exterior_rock_agrees() {
    compare(SPEC_EXTERIOR);
}

#[test]
fn a_cracking_block_on_the_irregular_lattice_agrees() {
    compare(SPEC_IRREGULAR);
}

/// The irregular lattice's bond-list step: nodes, triangulation, calibrated springs and a cracking
/// block stepped 200 times, every bit of the state compared through its fingerprint.
#[test]
fn a_cracking_irregular_block_agrees() {
    let Some(pkg) = wasm_pkg() else { return };
    let (bonds, steps) = (20_000, 200);
    let mut case = dlsm::bench::IrregularBenchCase::cracking(bonds, 1).expect("block");
    case.run(steps);
    let native = case.fingerprint();
    let out = node(
        &pkg,
        "test/irregular-node.mjs",
        &[&bonds.to_string(), &steps.to_string()],
    );
    let wasm = String::from_utf8_lossy(&out).trim().to_string();
    eprintln!("native {native}, wasm {wasm}");
    let damaged: usize = native.split(' ').nth(1).unwrap().parse().unwrap();
    assert!(damaged > 100, "the block should crack: {native}");
    assert_eq!(wasm, native);
}

/// The candidate mechanics' step (vector springs, the Voronoi volumetric term, the law on the
/// opening, crack closure): a cracking block stepped 200 times, bond and node damage included.
#[test]
fn a_cracking_volumetric_block_agrees() {
    let Some(pkg) = wasm_pkg() else { return };
    let (bonds, steps) = (20_000, 200);
    let mut case = dlsm::bench::VolumetricBenchCase::cracking(bonds, 1).expect("block");
    case.run(steps);
    let native = case.fingerprint();
    let out = node(
        &pkg,
        "test/irregular-node.mjs",
        &[&bonds.to_string(), &steps.to_string(), "volumetric"],
    );
    let wasm = String::from_utf8_lossy(&out).trim().to_string();
    eprintln!("native {native}, wasm {wasm}");
    let damaged: usize = native.split(' ').nth(1).unwrap().parse().unwrap();
    assert!(damaged > 100, "the block should crack: {native}");
    assert_eq!(wasm, native);
}

/// Runs `script` (under web/) with the wasm package `pkg` under Node.js; its stdout.
fn node(pkg: &std::path::Path, script: &str, args: &[&str]) -> Vec<u8> {
    let out = Command::new("node")
        .arg(web_dir().join(script))
        .args(args)
        .env("DLSM_WASM_NODE_PKG", pkg)
        .output()
        .expect("node runs");
    assert!(
        out.status.success(),
        "node failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out.stdout
}

/// The node package to compare with, or None (skipped) where this run has none to trust.
fn wasm_pkg() -> Option<PathBuf> {
    let explicit = std::env::var("DLSM_WASM_NODE_PKG").ok().map(PathBuf::from);
    let required = std::env::var("DLSM_REQUIRE_WASM").is_ok_and(|v| v == "1");
    if explicit.is_none() && !required {
        eprintln!("skipped: scripts/test-web.sh builds the wasm and runs this comparison");
        return None;
    }
    let pkg = explicit.unwrap_or_else(|| web_dir().join("pkg-node/dlsm_wasm.js"));
    if !pkg.exists() {
        assert!(
            !required,
            "no wasm build at {}: run scripts/build-web.sh",
            pkg.display()
        );
        eprintln!(
            "skipped: no wasm build at {} (scripts/build-web.sh makes it)",
            pkg.display()
        );
        return None;
    }
    Some(pkg)
}

fn compare(spec: &str) {
    let Some(pkg) = wasm_pkg() else { return };

    let mut sim = dlsm_wasm::build_simulation(spec).expect("spec is valid");
    sim.run();
    let native = sim.summary();

    let out = node(&pkg, "test/run-node.mjs", &[spec]);
    let wasm: serde_json::Value = serde_json::from_slice(&out).expect("summary JSON");

    eprintln!(
        "native: peak {} kN, {} broken bonds, {} steps; wasm: peak {} kN, {} broken bonds, {} steps",
        native.peak_load_kN, native.broken_bonds, native.steps,
        wasm["peak_load_kN"], wasm["broken_bonds"], wasm["steps"]
    );
    assert!(native.broken_bonds > 0, "the specimen should crack");
    assert_eq!(wasm["peak_load_kN"].as_f64(), Some(native.peak_load_kN));
    assert_eq!(
        wasm["broken_bonds"].as_u64(),
        Some(native.broken_bonds as u64)
    );
    assert_eq!(wasm["steps"].as_u64(), Some(native.steps));
    assert_eq!(
        wasm["dissipated_energy_J"].as_f64(),
        Some(native.dissipated_energy_J)
    );
}

#[test]
fn bad_spec_names_the_field() {
    let e = dlsm_wasm::build_simulation(
        r#"{"scenario":{"kind":"three_point_bending"},"particle_size_mm":-1}"#,
    )
    .err()
    .expect("refused");
    assert!(
        e.errors.iter().any(|f| f.field == "particle_size_mm"),
        "{e}"
    );
    let chk: serde_json::Value = serde_json::from_str(&dlsm_wasm::check_spec_json(
        r#"{"scenario":{"kind":"uniaxial"},"particle_size_mm":0.05}"#,
    ))
    .unwrap();
    assert_eq!(chk["fits"], false);
}

#[test]
fn params_match_table4() {
    let p: serde_json::Value = serde_json::from_str(
        &dlsm_wasm::params_json("C60", 50.0, 1.5, 0.5, 0.8, "stress", 100.0).unwrap(),
    )
    .unwrap();
    assert!((p["u_ultimate_mm"].as_f64().unwrap() - 0.0664).abs() < 1e-4);
    assert!((p["delta1"].as_f64().unwrap() - 0.1122).abs() < 1e-4);
    assert!(dlsm_wasm::params_json("C7", 50.0, 1.5, 0.5, 0.8, "stress", 100.0).is_err());
}

#[test]
fn markers_mark_supports_loads_and_gauges() {
    let sim = dlsm_wasm::build_simulation(
        r#"{"scenario":{"kind":"three_point_bending"},"particle_size_mm":10}"#,
    )
    .unwrap();
    let m = dlsm_wasm::markers(&sim);
    assert!(!m.loads.is_empty());
    assert!(!m.fixed.is_empty() || !m.rollers.is_empty());
    assert!(m.gauges.iter().any(|g| g.0 == "CMOD"));
}
