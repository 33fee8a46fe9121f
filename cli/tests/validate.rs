//! `dlsm validate --quick`: the reduced studies run, pass, and leave a report with plots and curves.
use std::fs;
use std::path::Path;
use std::process::Command;

fn files(dir: &Path, ext: &str, out: &mut Vec<std::path::PathBuf>) {
    for e in fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            files(&p, ext, out);
        } else if p.extension().is_some_and(|x| x == ext) {
            out.push(p);
        }
    }
}

#[test]
fn validate_quick_passes_and_writes_the_report_plots_and_curves() {
    let out = std::env::temp_dir().join(format!("dlsm-validate-quick-{}", std::process::id()));
    let _ = fs::remove_dir_all(&out);
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../validation");
    let run = Command::new(env!("CARGO_BIN_EXE_dlsm"))
        .args(["validate", "--quick", "--out"])
        .arg(&out)
        .arg("--specs")
        .arg(&root)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "validate --quick failed:\n{stderr}");
    // Progress names the studies and the runs.
    assert!(stderr.contains("study 9"), "{stderr}");
    assert!(stderr.contains("9-linings/lining_test_C60"), "{stderr}");

    let report = fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains(" 0 failed"), "{report}");
    for study in 1..=10 {
        assert!(
            report.contains(&format!("\n## {study}. ")),
            "study {study} missing"
        );
    }
    // The qualitative results the issue asks --quick to assert, each as a passing check.
    for (what, line) in [
        ("E within 1%", "uniaxial_stress_nu0.200: E"),
        ("nu within 1%", "uniaxial_strain_nu0.250: ν"),
        ("linear peak vs u'n", "peak load linear in u'n"),
        (
            "quasi-brittle pre-peak curved",
            "C20: curved (non-linear) pre-peak",
        ),
        (
            "brittle pre-peak straight",
            "u'n = 6e-4 mm: pre-peak straight",
        ),
        (
            "mean peak rising with m",
            "quasi-brittle law: mean peak load rises with m",
        ),
        (
            "peak scatter falling with m",
            "quasi-brittle law: the scatter of the peak load falls as m rises",
        ),
        (
            "lining first crack at the crown",
            "lining_test_C60: first crack at the crown",
        ),
        (
            "the irregular block's strength",
            "irregular block: the ligament breaks at the bond law's strength",
        ),
    ] {
        let row = report
            .lines()
            .find(|l| l.starts_with(&format!("| {line}")))
            .unwrap_or_else(|| panic!("{what}: no check line '{line}' in\n{report}"));
        assert!(row.ends_with("**PASS** |"), "{what}: {row}");
    }
    assert!(report.contains("R² = "), "the linear fit's R² is reported");
    assert!(report.contains("top → "), "the crack sequence is reported");
    assert!(
        report.contains("| lining_test_C60: crack sequence | top → sides (left, right) → bottom |"),
        "the crack sequence check is in the report"
    );

    let (mut png, mut svg, mut csv) = (Vec::new(), Vec::new(), Vec::new());
    files(&out, "png", &mut png);
    files(&out, "svg", &mut svg);
    files(&out, "csv", &mut csv);
    assert!(png.len() >= 9 && png.len() == svg.len(), "{png:?} {svg:?}");
    for p in &png {
        let b = fs::read(p).unwrap();
        assert!(b.len() > 1000, "{} is {} bytes", p.display(), b.len());
        assert_eq!(&b[..8], b"\x89PNG\r\n\x1a\n", "{} is no PNG", p.display());
        let rel = p.strip_prefix(&out).unwrap().with_extension("");
        let rel = rel.to_string_lossy();
        assert!(
            report.contains(&format!("({rel}.png)")),
            "{rel}.png not in the report"
        );
    }
    for p in &svg {
        let t = fs::read_to_string(p).unwrap();
        assert!(
            t.starts_with("<svg") || t.starts_with("<?xml"),
            "{}",
            p.display()
        );
        assert!(t.trim_end().ends_with("</svg>"), "{}", p.display());
    }
    assert!(csv.len() >= 20, "{csv:?}");
    for p in &csv {
        let t = fs::read_to_string(p).unwrap();
        let mut lines = t.lines();
        let head = lines.next().unwrap_or("");
        assert!(head.contains(','), "{}: header {head}", p.display());
        assert!(lines.next().is_some(), "{} has no rows", p.display());
    }
    let _ = fs::remove_dir_all(&out);
}

#[test]
fn calibrate_writes_its_trials_and_result() {
    // Three trials only (the start and a finite-difference Jacobian: not converged, exit code 2),
    // to check the files and the messages.
    let out = std::env::temp_dir().join(format!("dlsm-calibrate-{}", std::process::id()));
    let _ = fs::remove_dir_all(&out);
    fs::create_dir_all(&out).unwrap();
    let spec = out.join("beam.json");
    fs::write(
        &spec,
        r#"{"scenario": {"kind": "three_point_bending", "load_velocity_mm_s": 5},
            "particle_size_mm": 20, "loading": {"control": "constant"},
            "stop": {"load_drop_fraction": 0.85}}"#,
    )
    .unwrap();
    let run = Command::new(env!("CARGO_BIN_EXE_dlsm"))
        .arg("calibrate")
        .arg(&spec)
        .args([
            "--target-peak-kN",
            "4",
            "--target-cmod-at-peak-mm",
            "0.05",
            "--max-trials",
            "3",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success(), "3 trials cannot converge:\n{stderr}");
    assert!(stderr.contains("trial  0 start"), "{stderr}");
    let trials = fs::read_to_string(out.join("trials.csv")).unwrap();
    assert_eq!(trials.lines().count(), 4, "{trials}");
    let result: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join("result.json")).unwrap()).unwrap();
    assert_eq!(result["converged"], false);
    assert_eq!(result["trials"].as_array().unwrap().len(), 3);
    assert!(stderr.contains("stopped after 3 trials"), "{stderr}");
    assert!(result["theta"].as_f64().unwrap() > 0.0);
    let _ = fs::remove_dir_all(&out);
}
