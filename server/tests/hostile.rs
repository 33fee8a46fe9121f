//! Hostile specs, generated: thousands of specs with huge, tiny, negative, non-finite (as JSON
//! can carry them: strings, `1e400`), deeply nested, unknown, wrongly typed and overflowing
//! values, thrown at the spec validation and at `POST /api/jobs`. Every one is refused with a
//! 4xx JSON error naming a field, or accepted (then cancelled); nothing panics or hangs, and the
//! server still answers afterwards. Prints the figures that docs/reliability.md quotes.

mod common;

use axum::body::Body;
use axum::http::{Request, StatusCode};
use dlsm::Spec;
use http_body_util::BodyExt;
use proptest::prelude::*;
use proptest::strategy::ValueTree;
use proptest::test_runner::{Config as PtConfig, RngAlgorithm, TestRng, TestRunner};
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::time::{Duration, Instant};
use tower::ServiceExt;

/// Fields a mutation may hit (dotted paths into a uniaxial or beam spec), and made-up ones.
const PATHS: &[&str] = &[
    "particle_size_mm",
    "seed",
    "plane",
    "scenario",
    "scenario.kind",
    "scenario.width_mm",
    "scenario.height_mm",
    "scenario.thickness_mm",
    "scenario.mode",
    "scenario.load_velocity_mm_s",
    "scenario.length_mm",
    "scenario.depth_mm",
    "scenario.span_mm",
    "scenario.notch_depth_mm",
    "scenario.notch_width_mm",
    "material",
    "material.grade",
    "material.E_GPa",
    "material.nu",
    "material.density_kg_m3",
    "material.tensile_strength_MPa",
    "material.fracture_energy_N_m",
    "material.elastic",
    "law",
    "law.kind",
    "law.theta",
    "law.xi",
    "law.gamma",
    "heterogeneity",
    "stop",
    "stop.cmod_mm",
    "stop.strain",
    "stop.load_drop_fraction",
    "stop.max_steps",
    "loading.control",
    "loading.max_load_gap",
    "loading.max_speedup",
    "loading.min_speedup",
    "loading.max_dissipation_share",
    "loading.ramp_steps",
    "solver.damping",
    "solver.time_step_s",
    "solver.time_step_safety",
    "solver.cluster_exit_damage",
    "solver.cluster_fade_width",
    "output.curve_every_steps",
    "output.frame_every_points",
    "output.frame_displacements",
    "not_a_field",
    "scenario.not_a_field",
    "solver.not_a_field",
];

/// A hostile value as raw JSON text (so that `1e400` and `-0` can be written).
fn hostile_value() -> impl Strategy<Value = String> {
    let fixed = prop::sample::select(vec![
        "1e400",
        "-1e400",
        "1e308",
        "-1e308",
        "5e-324",
        "1e-320",
        "0",
        "-0",
        "-1",
        "-0.000001",
        "18446744073709551615",
        "18446744073709551616",
        "99999999999999999999999999999999",
        "-9223372036854775809",
        "\"NaN\"",
        "\"nan\"",
        "\"inf\"",
        "\"-Infinity\"",
        "\"1e400\"",
        "\"\"",
        "\"C20\"",
        "\"uniaxial\"",
        "\"\\u0000\"",
        "null",
        "true",
        "false",
        "[]",
        "{}",
        "[1, 2, 3]",
        "{\"kind\": \"brittle\"}",
        "{\"kind\": \"no_such_kind\"}",
        "{\"x\": 1}",
    ])
    .prop_map(str::to_string);
    let finite = any::<f64>()
        .prop_filter("finite", |x| x.is_finite())
        .prop_map(|x| format!("{x:e}"));
    let small = (-1000.0f64..1000.0).prop_map(|x| format!("{x}"));
    let int = any::<i64>().prop_map(|x| x.to_string());
    let long_string = (1usize..5000).prop_map(|n| format!("\"{}\"", "x".repeat(n)));
    let nested = (1usize..200).prop_map(|n| format!("{}1{}", "[".repeat(n), "]".repeat(n)));
    let nested_obj =
        (1usize..200).prop_map(|n| format!("{}1{}", "{\"a\":".repeat(n), "}".repeat(n)));
    prop_oneof![
        4 => fixed,
        2 => finite,
        2 => small,
        1 => int,
        1 => long_string,
        1 => nested,
        1 => nested_obj,
    ]
}

/// A generated case: a valid base spec with 1–3 fields replaced, or raw garbage.
#[derive(Clone, Debug)]
struct Case {
    text: String,
    /// The mutated paths (empty for garbage).
    paths: Vec<String>,
}

fn base(kind: u8) -> Value {
    match kind {
        0 => json!({"scenario": {"kind": "uniaxial"}, "material": {"grade": "C20"},
                    "particle_size_mm": 10, "stop": {"max_steps": 20000}}),
        1 => json!({"scenario": {"kind": "three_point_bending"}, "material": {"grade": "C40"},
                    "particle_size_mm": 10, "stop": {"cmod_mm": 0.05}}),
        _ => json!({"scenario": {"kind": "uniaxial", "mode": "compression"},
                    "particle_size_mm": 20, "law": {"kind": "brittle"}}),
    }
}

/// Put a placeholder at `path` (creating objects on the way), to be replaced by raw text.
fn set_path(v: &mut Value, path: &str, marker: &str) {
    let mut cur = v;
    let parts: Vec<&str> = path.split('.').collect();
    for (i, p) in parts.iter().enumerate() {
        if !cur.is_object() {
            *cur = json!({});
        }
        let obj = cur.as_object_mut().unwrap();
        if i + 1 == parts.len() {
            obj.insert(p.to_string(), Value::String(marker.to_string()));
            return;
        }
        cur = obj.entry(p.to_string()).or_insert_with(|| json!({}));
    }
}

fn case() -> impl Strategy<Value = Case> {
    let mutated = (
        0u8..3,
        prop::collection::vec((prop::sample::select(PATHS), hostile_value()), 1..4),
    )
        .prop_map(|(kind, muts)| {
            let mut v = base(kind);
            for (i, (path, _)) in muts.iter().enumerate() {
                set_path(&mut v, path, &format!("@@{i}@@"));
            }
            let mut text = v.to_string();
            for (i, (_, raw)) in muts.iter().enumerate() {
                text = text.replace(&format!("\"@@{i}@@\""), raw);
            }
            Case {
                text,
                paths: muts.iter().map(|(p, _)| p.to_string()).collect(),
            }
        });
    let garbage = prop_oneof![
        hostile_value(),
        prop::collection::vec(any::<u8>(), 0..200)
            .prop_map(|b| String::from_utf8_lossy(&b).into_owned()),
        Just("{\"scenario\": {\"kind\": \"uniaxial\"}".to_string()),
        Just("{\"scenario\": {\"kind\": \"uniaxial\"}} trailing".to_string()),
        Just(String::new()),
    ]
    .prop_map(|text| Case {
        text,
        paths: vec![],
    });
    prop_oneof![9 => mutated, 1 => garbage]
}

fn runner(seed: u8) -> TestRunner {
    let config = PtConfig {
        failure_persistence: None,
        ..PtConfig::default()
    };
    TestRunner::new_with_rng(
        config,
        TestRng::from_seed(RngAlgorithm::ChaCha, &[seed; 32]),
    )
}

/// `n` cases from a fixed seed: the same every run.
fn cases(seed: u8, n: usize) -> Vec<Case> {
    let mut r = runner(seed);
    let s = case();
    (0..n)
        .map(|_| s.new_tree(&mut r).unwrap().current())
        .collect()
}

fn server_limits() -> dlsm::Limits {
    dlsm_server::JobLimits::default().core()
}

/// Does an error name one of the mutated fields, or a field of the same section (setting
/// `law.xi` on a spec without a `law` makes a `law` without its required `kind`)?
fn names_a_mutated_field(field: &str, paths: &[String]) -> bool {
    let section = |p: &str| p.split('.').next().unwrap().to_string();
    paths.iter().any(|p| {
        p.starts_with(field) || field.starts_with(p.as_str()) || section(p) == section(field) || {
            let last = p.rsplit('.').next().unwrap();
            field.ends_with(last)
        }
    })
}

#[test]
fn generated_specs_are_refused_with_a_named_field_or_valid() {
    let n = 20_000;
    let all = cases(7, n);
    let limits = server_limits();
    let t0 = Instant::now();
    let (mut parse_err, mut invalid, mut valid, mut named, mut refused_mutated) = (0, 0, 0, 0, 0);
    let mut by_field: BTreeMap<String, usize> = BTreeMap::new();
    let mut unnamed = Vec::new();
    for c in &all {
        // A panic here fails the test with the case in the message.
        let r = std::panic::catch_unwind(|| {
            Spec::from_json(&c.text).and_then(|s| s.validate(&limits).map(|_| s))
        })
        .unwrap_or_else(|_| panic!("validation panicked on {:?}", c.text));
        match r {
            Ok(spec) => {
                valid += 1;
                // What passed is inside the limits.
                assert!(spec.estimated_sites() <= limits.max_sites as f64);
                assert!(spec.particle_size_mm.is_finite() && spec.particle_size_mm > 0.0);
            }
            Err(e) => {
                if c.text.contains("1e400") || serde_json::from_str::<Value>(&c.text).is_err() {
                    parse_err += 1;
                } else {
                    invalid += 1;
                }
                assert!(
                    !e.errors.is_empty(),
                    "an error without fields: {:?}",
                    c.text
                );
                for f in &e.errors {
                    assert!(
                        !f.field.is_empty(),
                        "an unnamed field for {:?}: {e}",
                        c.text
                    );
                    assert!(!f.message.is_empty(), "an empty message for {:?}", c.text);
                    *by_field.entry(f.field.clone()).or_default() += 1;
                }
                if !c.paths.is_empty() {
                    refused_mutated += 1;
                    if e.errors
                        .iter()
                        .any(|f| names_a_mutated_field(&f.field, &c.paths))
                    {
                        named += 1;
                    } else if unnamed.len() < 10 {
                        unnamed.push(format!("{:?} -> {e}", c.paths));
                    }
                }
            }
        }
    }
    let dt = t0.elapsed().as_secs_f64();
    eprintln!(
        "FIGURE spec validation: {n} generated specs in {dt:.2} s ({:.0}/s): {parse_err} refused \
         while parsing, {invalid} refused by validate, {valid} valid; {named}/{refused_mutated} \
         refusals of a mutated spec name a mutated field ({:.1} %); {} distinct fields named",
        n as f64 / dt,
        100.0 * named as f64 / refused_mutated.max(1) as f64,
        by_field.len()
    );
    for u in &unnamed {
        eprintln!("  refused for another field: {u}");
    }
    assert!(
        valid > 100,
        "the generator also makes valid specs ({valid})"
    );
    assert!(parse_err > 1000 && invalid > 1000);
    // Cross-field refusals (a huge width refused as too many sites for the particle size)
    // name another field; they are rare.
    assert!(
        named as f64 >= 0.97 * refused_mutated as f64,
        "{named}/{refused_mutated}"
    );
}

async fn call(app: &axum::Router, req: Request<Body>) -> (StatusCode, Value) {
    let fut = app.clone().oneshot(req);
    let resp = tokio::time::timeout(Duration::from_secs(20), fut)
        .await
        .expect("an answer within 20 s")
        .unwrap();
    let status = resp.status();
    let bytes = resp.into_body().collect().await.unwrap().to_bytes();
    let v = serde_json::from_slice(&bytes).unwrap_or_else(|e| {
        panic!(
            "{status}: not JSON ({e}): {:?}",
            String::from_utf8_lossy(&bytes)
        )
    });
    (status, v)
}

fn post(path: &str, body: String) -> Request<Body> {
    Request::post(path)
        .header("content-type", "application/json")
        .body(Body::from(body))
        .unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn generated_specs_at_post_api_jobs() {
    // Nothing runs: an accepted job stays queued and is cancelled at once.
    let s = common::start(0, |c| c.limits.max_queued_jobs = 100_000).await;
    let app = dlsm_server::app(s.state.clone());
    let n = 10_000;
    let all = cases(11, n);
    let t0 = Instant::now();
    let mut counts: BTreeMap<u16, usize> = BTreeMap::new();
    for c in &all {
        let (status, v) = call(&app, post("/api/jobs", c.text.clone())).await;
        *counts.entry(status.as_u16()).or_default() += 1;
        match status.as_u16() {
            201 => {
                let id = v["id"].as_str().unwrap();
                let req = Request::delete(format!("/api/jobs/{id}"))
                    .body(Body::empty())
                    .unwrap();
                let (st, v) = call(&app, req).await;
                assert_eq!(st, 200, "{v}");
                assert_eq!(v["status"], "cancelled");
            }
            400 | 413 | 422 => {
                let msg = v["error"].as_str().unwrap_or_else(|| panic!("{v}"));
                assert!(!msg.is_empty());
                if status == 422 {
                    let fields = v["fields"].as_array().unwrap();
                    assert!(!fields.is_empty());
                    for f in fields {
                        assert!(!f["field"].as_str().unwrap().is_empty(), "{v}");
                    }
                }
            }
            _ => panic!("unexpected {status} for {:?}: {v}", c.text),
        }
    }
    let dt = t0.elapsed().as_secs_f64();
    eprintln!(
        "FIGURE POST /api/jobs: {n} generated bodies in {dt:.2} s ({:.0} requests/s, accepted ones \
         cancelled); answers by status: {counts:?}",
        n as f64 / dt
    );
    assert!(counts.get(&201).copied().unwrap_or(0) > 10);
    assert!(counts.get(&422).copied().unwrap_or(0) > 100);
    assert!(counts.get(&400).copied().unwrap_or(0) > 100);
    // Still up, and every accepted job was cancelled (none left to run).
    let (st, _) = call(
        &app,
        Request::get("/api/health").body(Body::empty()).unwrap(),
    )
    .await;
    assert_eq!(st, 200);
    assert_eq!(s.state.store.count_queued().await.unwrap(), 0);
    // The same over TCP, for the real stack.
    let a = common::get(s.addr, "/api/health").await;
    assert_eq!(a.status, 200);
}

/// Valid specs at the edge of what is allowed (from the same generator) run on a server with
/// small limits: each ends (done or failed, with a message) within the wall-clock limit; none
/// panics or runs on.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn accepted_generated_specs_run_to_an_end() {
    let limits = dlsm_server::JobLimits {
        max_sites: 2_000,
        max_steps: 20_000,
        max_wall_seconds: 10.0,
        ..Default::default()
    };
    let core = limits.core();
    let valid: Vec<String> = cases(23, 4000)
        .into_iter()
        .filter(|c| {
            // The server also refuses trailing text after the spec (the core's parser does not).
            serde_json::from_str::<Value>(&c.text).is_ok()
                && Spec::from_json(&c.text)
                    .and_then(|s| s.validate(&core))
                    .is_ok()
        })
        .map(|c| c.text)
        .take(12)
        .collect();
    assert!(valid.len() >= 6, "only {} valid specs", valid.len());
    let s = common::start(2, |c| c.limits = limits).await;
    let t0 = Instant::now();
    let mut ids = Vec::new();
    for text in &valid {
        ids.push(common::submit(s.addr, text).await);
    }
    let mut ends: BTreeMap<String, usize> = BTreeMap::new();
    for (id, text) in ids.iter().zip(&valid) {
        let v = common::wait_finished(s.addr, id, Duration::from_secs(180)).await;
        let status = v["status"].as_str().unwrap().to_string();
        assert!(status == "done" || status == "failed", "{v}");
        if status == "failed" {
            let e = v["error"].as_str().unwrap_or_default();
            assert!(!e.is_empty(), "a failed job says why: {v}");
            assert!(!e.contains("panicked"), "{text}: {e}");
            eprintln!("  failed: {}", e.chars().take(160).collect::<String>());
        }
        *ends.entry(status).or_default() += 1;
    }
    eprintln!(
        "FIGURE accepted edge specs: {} run to an end in {:.1} s: {ends:?}",
        valid.len(),
        t0.elapsed().as_secs_f64()
    );
}
