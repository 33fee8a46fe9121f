//! The API answers good and bad input as documented; the OpenAPI document matches the routes.

mod common;

use common::*;
use serde_json::Value;
use std::time::Duration;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_input_gets_json_errors_with_the_right_status() {
    // Nothing runs: jobs stay queued, so cancel and "not done yet" answers are predictable.
    let s = start(0, |c| c.limits.max_body_bytes = 4096).await;
    let a = s.addr;

    let r = post_json(a, "/api/jobs", "{\"scenario\": ").await;
    assert_eq!(r.status, 400, "{}", r.text());
    assert!(r.json()["error"]
        .as_str()
        .unwrap()
        .contains("malformed JSON"));

    let r = post_json(
        a,
        "/api/jobs",
        r#"{"scenario": {"kind": "uniaxial"}, "colour": 1}"#,
    )
    .await;
    assert_eq!(r.status, 422, "{}", r.text());
    assert_eq!(r.json()["fields"][0]["field"], "colour");

    let r = post_json(
        a,
        "/api/jobs",
        r#"{"scenario": {"kind": "uniaxial"}, "particle_size_mm": -3}"#,
    )
    .await;
    assert_eq!(r.status, 422);
    let v = r.json();
    assert_eq!(v["fields"][0]["field"], "particle_size_mm");
    // The allowed range is in the message.
    assert!(
        v["fields"][0]["message"].as_str().unwrap().contains("(0,"),
        "{v}"
    );
    assert!(v["error"].is_string());

    let r = post_json(
        a,
        "/api/jobs",
        r#"{"scenario": {"kind": "uniaxial", "width_mm": "wide"}}"#,
    )
    .await;
    assert_eq!(r.status, 422, "{}", r.text());
    let msg = r.json()["fields"][0]["message"]
        .as_str()
        .unwrap()
        .to_string();
    assert!(msg.contains("invalid type"), "{msg}");

    // Over the server's lattice limit.
    let r = post_json(
        a,
        "/api/jobs",
        r#"{"scenario": {"kind": "uniaxial"}, "particle_size_mm": 0.01}"#,
    )
    .await;
    assert_eq!(r.status, 422, "{}", r.text());

    let big = format!(
        r#"{{"scenario": {{"kind": "uniaxial"}}, "pad": "{}"}}"#,
        "x".repeat(10_000)
    );
    let r = post_json(a, "/api/jobs", &big).await;
    assert_eq!(r.status, 413, "{}", r.text());
    assert!(r.json()["error"].as_str().unwrap().contains("4096"));

    for path in [
        "/api/jobs/not-a-uuid",
        "/api/jobs/2b0c8d2e-9a45-4f2e-8d1b-2f4bde0e0c11",
        "/api/jobs/2b0c8d2e-9a45-4f2e-8d1b-2f4bde0e0c11/summary",
        "/api/sweeps/2b0c8d2e-9a45-4f2e-8d1b-2f4bde0e0c11",
        "/api/no-such-route",
    ] {
        let r = get(a, path).await;
        assert_eq!(r.status, 404, "{path}: {}", r.text());
        assert!(r.json()["error"].is_string(), "{path}");
    }

    let r = post_json(a, "/api/params", r#"{"grade": "C60", "xi": 0.2}"#).await;
    assert_eq!(r.status, 422);
    assert_eq!(r.json()["fields"][0]["field"], "xi");
    let r = post_json(a, "/api/params", r#"{"grade": "C7"}"#).await;
    assert_eq!(r.status, 422);
    assert_eq!(r.json()["fields"][0]["field"], "grade");

    let r = post_json(
        a,
        "/api/sweeps",
        r#"{"spec": {"scenario": {"kind": "uniaxial"}}, "vary": {"seed": 3}}"#,
    )
    .await;
    assert_eq!(r.status, 422, "{}", r.text());
    assert_eq!(r.json()["fields"][0]["field"], "vary.seed");
    let r = post_json(
        a,
        "/api/sweeps",
        r#"{"spec": {"scenario": {"kind": "uniaxial"}}, "vary": {"particle_size_mm": [10, -1]}}"#,
    )
    .await;
    assert_eq!(r.status, 422, "{}", r.text());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn jobs_are_accepted_listed_and_cancelled() {
    let s = start(0, |_| {}).await;
    let a = s.addr;
    let r = post_json(a, "/api/jobs", UNIAXIAL_SPEC).await;
    assert_eq!(r.status, 201);
    let id = r.json()["id"].as_str().unwrap().to_string();
    assert_eq!(r.json()["status"], "queued");
    assert_eq!(
        r.header("location"),
        Some(format!("/api/jobs/{id}").as_str())
    );
    assert!(uuid::Uuid::parse_str(&id).is_ok());
    let id2 = submit(a, UNIAXIAL_SPEC).await;
    assert_ne!(id, id2);

    let v = get(a, &format!("/api/jobs/{id}")).await.json();
    assert_eq!(v["status"], "queued");
    assert_eq!(v["progress"], 0.0);

    let list = get(a, "/api/jobs?limit=1").await.json();
    assert_eq!(list["total"], 2);
    assert_eq!(list["jobs"].as_array().unwrap().len(), 1);
    assert_eq!(list["jobs"][0]["id"], id2.as_str(), "newest first");
    let page2 = get(a, "/api/jobs?limit=1&offset=1").await.json();
    assert_eq!(page2["jobs"][0]["id"], id.as_str());

    let r = get(a, &format!("/api/jobs/{id}/summary")).await;
    assert_eq!(r.status, 409, "no summary before the job is done");

    let r = http(a, "DELETE", &format!("/api/jobs/{id}"), None).await;
    assert_eq!(r.status, 200);
    assert_eq!(r.json()["status"], "cancelled");
    let r = http(a, "DELETE", &format!("/api/jobs/{id}"), None).await;
    assert_eq!(r.status, 409);

    let p = get(a, "/api/presets").await.json();
    let kinds: Vec<&str> = p["scenarios"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["kind"].as_str().unwrap())
        .collect();
    assert_eq!(
        kinds,
        [
            "uniaxial",
            "three_point_bending",
            "lining_test",
            "lining_in_rock"
        ]
    );
    let c60 = p["grades"]
        .as_array()
        .unwrap()
        .iter()
        .find(|g| g["name"] == "C60")
        .expect("C60 is a preset");
    // The properties are named as the spec names them, and read back as a spec's material.
    let props = &c60["properties"];
    for field in ["E_GPa", "nu", "tensile_strength_MPa", "fracture_energy_N_m"] {
        assert!(props[field].as_f64().unwrap() > 0.0, "{field}: {props}");
    }
    assert!(props.get("youngs_modulus_pa").is_none(), "{props}");
    let as_spec = format!(r#"{{"scenario": {{"kind": "uniaxial"}}, "material": {props}}}"#);
    assert_eq!(
        post_json(a, "/api/jobs", &as_spec).await.status,
        201,
        "{as_spec}"
    );
    // A preset spec is itself a valid job.
    let spec = p["scenarios"][0]["spec"].to_string();
    assert_eq!(post_json(a, "/api/jobs", &spec).await.status, 201);

    let v = post_json(
        a,
        "/api/params",
        r#"{"grade": "C60", "particle_size_mm": 50}"#,
    )
    .await
    .json();
    // Table 4 of the paper (corrected), as the core's own test.
    assert!((v["u_ultimate_mm"].as_f64().unwrap() - 0.0664).abs() < 1e-4);
    assert!((v["delta1"].as_f64().unwrap() - 0.1122).abs() < 1e-4);
    // Every field of the command line's `dlsm params --json` (the core's report), not a subset.
    let core = dlsm::params::ParamsQuery {
        grade: "C60",
        particle_size_mm: 50.0,
        theta: 1.5,
        xi: 0.5,
        gamma: 0.8,
        plane: "stress",
        thickness_mm: 100.0,
    }
    .report()
    .unwrap();
    assert_eq!(v, serde_json::to_value(core).unwrap());

    let h = get(a, "/api/health").await.json();
    assert_eq!(h["status"], "ok");
    assert_eq!(h["store"], "sqlite");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sweeps_make_one_job_per_combination() {
    let s = start(0, |_| {}).await;
    let a = s.addr;
    let r = post_json(
        a,
        "/api/sweeps",
        r#"{"spec": {"scenario": {"kind": "lining_in_rock"}, "material": {"grade": "C60"}, "particle_size_mm": 100},
            "vary": {"lambda": [0.5, 1, 2], "material.grade": ["C60", "C100"]}}"#,
    )
    .await;
    assert_eq!(r.status, 201, "{}", r.text());
    let sweep = r.json();
    assert_eq!(sweep["jobs"].as_array().unwrap().len(), 6);
    let v = get(a, &format!("/api/sweeps/{}", sweep["id"].as_str().unwrap()))
        .await
        .json();
    assert_eq!(v["total"], 6);
    assert_eq!(v["status"], "queued");
    let cols: Vec<&str> = v["table"]["columns"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_str().unwrap())
        .collect();
    assert!(cols.contains(&"lambda") && cols.contains(&"material.grade"));
    assert!(cols.contains(&"failure_stress_MPa"));
    let combos: Vec<(f64, String)> = v["jobs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| {
            (
                j["values"]["lambda"].as_f64().unwrap(),
                j["values"]["material.grade"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    assert_eq!(combos.len(), 6);
    assert_eq!(combos[0], (0.5, "C60".to_string()));
    assert_eq!(combos[5], (2.0, "C100".to_string()));
    // The job's stored spec really carries the combination.
    let id = v["jobs"][5]["job"]["id"].as_str().unwrap();
    let row = s.state.store.job(id).await.unwrap().unwrap();
    let spec: Value = serde_json::from_str(&row.spec).unwrap();
    assert_eq!(spec["scenario"]["lambda"], 2);
    assert_eq!(spec["material"]["grade"], "C100");
}

/// `GET /api/jobs/{id}` gives the spec the job was submitted with, as submitted (no default filled
/// in), queued and once done; a sweep's job gives its combination; the list leaves specs out.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_job_answers_with_its_spec() {
    let s = start(1, |_| {}).await;
    let a = s.addr;
    let text = r#"{"scenario": {"kind": "uniaxial", "height_mm": 150}, "material": {"grade": "C40"},
        "particle_size_mm": 12.5, "seed": 7, "stop": {"max_steps": 400}}"#;
    let submitted: Value = serde_json::from_str(text).unwrap();
    let id = submit(a, text).await;
    let v = get(a, &format!("/api/jobs/{id}")).await.json();
    assert_eq!(v["id"], id.as_str());
    assert_eq!(v["spec"], submitted, "the spec as submitted: {v}");
    assert!(
        v["spec"].get("law").is_none(),
        "no default filled in: {}",
        v["spec"]
    );
    wait_finished(a, &id, Duration::from_secs(60)).await;
    let v = get(a, &format!("/api/jobs/{id}")).await.json();
    assert_eq!(v["status"], "done");
    assert_eq!(v["spec"], submitted);

    let list = get(a, "/api/jobs").await.json();
    assert_eq!(list["jobs"][0]["id"], id.as_str());
    assert!(list["jobs"][0].get("spec").is_none(), "{list}");

    let r = post_json(
        a,
        "/api/sweeps",
        r#"{"spec": {"scenario": {"kind": "uniaxial"}, "particle_size_mm": 10, "stop": {"max_steps": 10}},
            "vary": {"seed": [3, 4]}}"#,
    )
    .await;
    assert_eq!(r.status, 201, "{}", r.text());
    let second = r.json()["jobs"][1].as_str().unwrap().to_string();
    let v = get(a, &format!("/api/jobs/{second}")).await.json();
    assert_eq!(v["spec"]["seed"], 4, "{v}");
    assert_eq!(v["spec"]["scenario"]["kind"], "uniaxial");
}

/// A calibration of one short trial.
const CALIBRATION_BODY: &str = r#"{"spec": {"scenario": {"kind": "three_point_bending"},
    "particle_size_mm": 10, "stop": {"cmod_mm": 0.02}}, "target_peak_load_kN": 2,
    "target_cmod_at_peak_mm": 0.03, "max_trials": 1}"#;

/// Every documented path and method is routed (not 404-for-no-route, not 405), and every API
/// route is documented.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn openapi_document_matches_the_routes() {
    let s = start(1, |_| {}).await;
    let a = s.addr;
    let id = submit(a, UNIAXIAL_SPEC).await;
    wait_finished(a, &id, Duration::from_secs(60)).await;
    let sweep = post_json(
        a,
        "/api/sweeps",
        r#"{"spec": {"scenario": {"kind": "uniaxial"}, "particle_size_mm": 10}, "vary": {"seed": [1]}}"#,
    )
    .await
    .json();
    let sweep_id = sweep["id"].as_str().unwrap();
    let calibration = post_json(a, "/api/calibrations", CALIBRATION_BODY).await;
    assert_eq!(calibration.status, 201, "{}", calibration.text());
    let calibration_id = calibration.json()["id"].as_str().unwrap().to_string();

    let doc = get(a, "/api/openapi.json").await;
    assert_eq!(doc.status, 200);
    let doc = doc.json();
    assert!(doc["openapi"].as_str().unwrap().starts_with("3."));
    let paths = doc["paths"].as_object().unwrap();
    let mut documented: Vec<String> = Vec::new();
    for (path, item) in paths {
        for method in item.as_object().unwrap().keys() {
            documented.push(format!("{} {path}", method.to_uppercase()));
        }
    }
    documented.sort();
    let mut expected: Vec<String> = [
        "GET /api/health",
        "GET /api/jobs",
        "POST /api/jobs",
        "GET /api/jobs/{id}",
        "DELETE /api/jobs/{id}",
        "GET /api/jobs/{id}/summary",
        "GET /api/jobs/{id}/curves.csv",
        "GET /api/jobs/{id}/frames/{n}",
        "GET /api/jobs/{id}/vtk.zip",
        "GET /api/jobs/{id}/stream",
        "GET /api/presets",
        "POST /api/params",
        "GET /api/openapi.json",
        "POST /api/sweeps",
        "GET /api/sweeps/{id}",
        "POST /api/calibrations",
        "GET /api/calibrations",
        "GET /api/calibrations/{id}",
        "DELETE /api/calibrations/{id}",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    expected.sort();
    assert_eq!(documented, expected);

    for route in &documented {
        let (method, path) = route.split_once(' ').unwrap();
        let path = path.replace("{n}", "0").replace(
            "{id}",
            if path.starts_with("/api/sweeps") {
                sweep_id
            } else if path.starts_with("/api/calibrations") {
                &calibration_id
            } else {
                &id
            },
        );
        let body: &[u8] = match route.as_str() {
            "POST /api/jobs" => UNIAXIAL_SPEC.as_bytes(),
            "POST /api/params" => b"{}",
            "POST /api/sweeps" => {
                br#"{"spec": {"scenario": {"kind": "uniaxial"}}, "vary": {"seed": [1, 2]}}"#
            }
            "POST /api/calibrations" => CALIBRATION_BODY.as_bytes(),
            _ => b"",
        };
        let r = http(a, method, &path, Some(body)).await;
        assert_ne!(r.status, 405, "{route}");
        if r.status == 404 {
            panic!("{route} is documented but not routed: {}", r.text());
        }
        // The websocket route answers a plain GET with an upgrade error, not a JSON body.
        // DELETE of the finished job is a routed 409.
        if !path.ends_with("/stream") && method != "DELETE" {
            assert!(r.status < 400, "{route}: {} {}", r.status, r.text());
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_running_job_reports_progress_and_can_be_cancelled() {
    let s = start(1, |_| {}).await;
    let a = s.addr;
    let id = submit(a, BEAM_SPEC).await;
    let t0 = std::time::Instant::now();
    let v = loop {
        let v = get(a, &format!("/api/jobs/{id}")).await.json();
        if v["status"] == "running" && v["progress"].as_f64().unwrap() > 0.05 {
            break v;
        }
        assert_ne!(v["status"], "done", "finished before it could be cancelled");
        assert!(t0.elapsed() < Duration::from_secs(60));
        tokio::time::sleep(Duration::from_millis(20)).await;
    };
    assert!(v["step"].as_u64().unwrap() > 0);
    assert!(v["eta_s"].as_f64().unwrap() > 0.0, "{v}");
    assert!(v["elapsed_s"].as_f64().unwrap() > 0.0);
    let r = http(a, "DELETE", &format!("/api/jobs/{id}"), None).await;
    assert_eq!(r.status, 200);
    let v = wait_finished(a, &id, Duration::from_secs(30)).await;
    assert_eq!(v["status"], "cancelled", "{v}");
    assert_eq!(get(a, &format!("/api/jobs/{id}/summary")).await.status, 409);
}
