//! The `dlsm` command line, run as a user would.
use std::process::Command;

fn dlsm() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dlsm"))
}

/// The JSON a successful `dlsm` command prints.
fn json_of(args: &[&str]) -> serde_json::Value {
    let out = dlsm().args(args).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn params(grade: &str) -> serde_json::Value {
    json_of(&[
        "params",
        "--grade",
        grade,
        "--particle-size-mm",
        "50",
        "--theta",
        "1.5",
        "--xi",
        "0.5",
        "--json",
    ])
}

#[test]
fn params_reproduces_table_4_to_the_last_printed_digit() {
    // Table 4 of the paper: D = 50 mm, ϑ = 1.5, ξ = 0.5.
    for (grade, u, d1, d2) in [
        ("C60", 0.0664, 0.1122, 0.4451),
        ("C100", 0.0598, 0.1384, 0.4615),
    ] {
        let p = params(grade);
        let within = |got: f64, want: f64| (got - want).abs() <= 1e-4 + 1e-12;
        assert!(
            within(p["u_ultimate_mm"].as_f64().unwrap(), u),
            "{grade} u' {}",
            p["u_ultimate_mm"]
        );
        assert!(
            within(p["delta1"].as_f64().unwrap(), d1),
            "{grade} δ1 {}",
            p["delta1"]
        );
        assert!(
            within(p["delta2"].as_f64().unwrap(), d2),
            "{grade} δ2 {}",
            p["delta2"]
        );
        assert!(p["k_n_N_m"].as_f64().unwrap() > p["k_s_N_m"].as_f64().unwrap());
    }
}

#[test]
fn params_text_output_names_every_parameter() {
    let out = dlsm()
        .args(["params", "--grade", "C60", "--particle-size-mm", "50"])
        .output()
        .unwrap();
    let text = String::from_utf8(out.stdout).unwrap();
    for key in ["u_ultimate_mm", "delta1", "delta2", "k_n_N_m", "k_s_N_m"] {
        assert!(text.contains(key), "{key} missing in\n{text}");
    }
}

#[test]
fn params_refuses_bad_arguments_with_a_message() {
    let out = dlsm().args(["params", "--grade", "C25"]).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--grade"));
    let out = dlsm().args(["params", "--xi", "0.3"]).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--xi"));
}

#[test]
fn run_writes_summary_curves_spec_and_a_vtk_series() {
    let dir = std::env::temp_dir().join(format!("dlsm-cli-run-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let spec = dir.join("spec_in.json");
    std::fs::write(
        &spec,
        r#"{"scenario": {"kind": "three_point_bending", "load_velocity_mm_s": 5}, "particle_size_mm": 10, "stop": {"cmod_mm": 0.12}}"#,
    )
    .unwrap();
    let out_dir = dir.join("out");
    let out = dlsm()
        .arg("run")
        .arg(&spec)
        .arg("--out")
        .arg(&out_dir)
        .args(["--vtk", "--quiet"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("summary.json")).unwrap())
            .unwrap();
    for key in [
        "particles",
        "bonds",
        "steps",
        "time_step_s",
        "wall_seconds",
        "peak_load_kN",
        "cmod_at_peak_mm",
        "broken_bonds",
        "dissipated_energy_J",
    ] {
        assert!(summary.get(key).is_some(), "summary lacks {key}");
    }
    assert!(summary["peak_load_kN"].as_f64().unwrap() > 1.0);
    let csv = std::fs::read_to_string(out_dir.join("curves.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    assert!(header.starts_with("time_s,load_point_displacement_mm,load_kN,cmod_mm,gauge_strain,broken_bonds,kinetic_energy_J,strain_energy_J"), "{header}");
    assert!(csv.lines().count() > 50);
    let filled: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("spec.json")).unwrap()).unwrap();
    assert_eq!(filled["plane"], "stress");
    assert_eq!(filled["material"]["E_GPa"], 29.9);
    let pvd = std::fs::read_to_string(out_dir.join("frames.pvd")).unwrap();
    assert!(pvd.matches("<DataSet").count() >= 2);
    assert!(out_dir.join("vtk/frame_000000.vtp").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn run_refuses_a_bad_spec_naming_the_field() {
    let dir = std::env::temp_dir().join(format!("dlsm-cli-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let spec = dir.join("bad.json");
    std::fs::write(
        &spec,
        r#"{"scenario": {"kind": "three_point_bending", "notch_depth_mm": 150}}"#,
    )
    .unwrap();
    let out = dlsm()
        .arg("run")
        .arg(&spec)
        .arg("--out")
        .arg(dir.join("o"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("scenario.notch_depth_mm"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bench_reports_the_model_it_timed_and_the_memory_per_bond() {
    let j = json_of(&[
        "bench",
        "--bonds",
        "12000",
        "--steps",
        "8",
        "--shear-force",
        "published",
        "--bond-kinematics",
        "linear",
        "--cluster-fade-width",
        "0",
        "--json",
    ]);
    assert_eq!(j["shear_force"], "published", "{j}");
    assert_eq!(j["bond_kinematics"], "linear", "{j}");
    assert_eq!(j["cluster_fade_width"], 0.0, "{j}");
    assert_eq!(j["steps"], 8, "{j}");
    let bonds = j["bonds"].as_f64().unwrap();
    assert!((bonds - 12_000.0).abs() < 0.2 * 12_000.0, "{j}");
    assert!(j["bond_steps_per_s"].as_f64().unwrap() > 0.0, "{j}");
    // The "Speed" issue's memory budget.
    assert!(j["bytes_per_bond"].as_f64().unwrap() <= 32.0, "{j}");
    assert!(j["bytes_per_particle"].as_f64().unwrap() <= 80.0, "{j}");
}

#[test]
fn bench_rounds_report_each_round_and_their_median() {
    let j = json_of(&[
        "bench", "--bonds", "12000", "--steps", "6", "--rounds", "3", "--json",
    ]);
    let rounds: Vec<f64> = j["round_bond_steps_per_s"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r.as_f64().unwrap())
        .collect();
    assert_eq!(rounds.len(), 3, "{j}");
    let mut sorted = rounds.clone();
    sorted.sort_by(f64::total_cmp);
    let median = j["bond_steps_per_s"].as_f64().unwrap();
    assert!((median / sorted[1] - 1.0).abs() < 1e-9, "{j}");
    let out = dlsm()
        .args(["bench", "--bonds", "1000", "--rounds", "0"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--rounds"));
}

#[test]
fn bench_refuses_an_unknown_bond_kinematics_naming_the_choices() {
    let out = dlsm()
        .args(["bench", "--bonds", "1000", "--bond-kinematics", "cubic"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--bond-kinematics") && err.contains("second-order") && err.contains("linear"),
        "{err}"
    );
}
