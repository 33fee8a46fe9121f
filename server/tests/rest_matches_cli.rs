//! A job submitted over REST gives the same summary.json (but the wall clock), curves and final
//! frame as running the spec directly, as `dlsm run` does.

mod common;

use common::*;
use dlsm::{Limits, Simulation, Spec};
use std::time::Duration;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn rest_job_equals_a_direct_run() {
    rest_equals_direct(BEAM_SPEC).await;
}

/// The notched block on the irregular lattice (its VTK series rebuilt from the spec's nodes).
const IRREGULAR_SPEC: &str = r#"{"scenario": {"kind": "uniaxial", "notch_depth_mm": 10},
    "particle_size_mm": 10, "lattice": {"kind": "irregular", "seed": 2}, "stop": {"strain": 0.001}}"#;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_rest_job_on_the_irregular_lattice_equals_a_direct_run() {
    rest_equals_direct(IRREGULAR_SPEC).await;
}

/// Submit `spec`, run it directly as `dlsm run` does, and compare the summaries, curves, frames;
/// the job's VTK series is there.
async fn rest_equals_direct(spec_json: &'static str) {
    let s = start(1, |_| {}).await;
    let a = s.addr;
    let id = submit(a, spec_json).await;

    // The same steps as `dlsm run` (cli/src/main.rs), on another thread count.
    let direct = tokio::task::spawn_blocking(move || {
        let spec = Spec::from_json(spec_json).unwrap();
        let mut sim = Simulation::new(&spec, &Limits::default(), 0).unwrap();
        while sim.is_running() {
            sim.advance(2_000);
            sim.take_frames();
        }
        // Through text, as the server's summary is: both sides then go through the same
        // float parser (serde_json's default one may round a last bit either way).
        let text = serde_json::to_string_pretty(&sim.summary()).unwrap();
        let summary: serde_json::Value = serde_json::from_str(&text).unwrap();
        (
            summary,
            sim.curve().to_csv(),
            sim.snapshot().encode_keyframe(),
        )
    });

    let view = wait_finished(a, &id, Duration::from_secs(120)).await;
    assert_eq!(view["status"], "done", "{view}");
    assert_eq!(view["progress"], 1.0);
    let (summary, csv, last_frame) = direct.await.unwrap();

    let r = get(a, &format!("/api/jobs/{id}/summary")).await;
    assert_eq!(r.status, 200);
    let rest = r.json();
    assert!(rest["wall_seconds"].as_f64().unwrap() > 0.0);
    assert_eq!(without_wall_clock(rest), without_wall_clock(summary));

    let r = get(a, &format!("/api/jobs/{id}/curves.csv")).await;
    assert_eq!(r.header("content-type"), Some("text/csv"));
    assert_eq!(r.text(), csv);

    let frames = view["frames"].as_u64().unwrap();
    assert!(frames > 2);
    let r = get(a, &format!("/api/jobs/{id}/frames/{}", frames - 1)).await;
    assert_eq!(r.status, 200);
    assert_eq!(r.body, last_frame, "the last frame is the final state");
    let first = get(a, &format!("/api/jobs/{id}/frames/0")).await;
    let f0 = dlsm::frame::decode(&first.body, None).unwrap();
    assert_eq!(f0.step, 0);
    assert_eq!(
        get(a, &format!("/api/jobs/{id}/frames/{frames}"))
            .await
            .status,
        404
    );

    let r = get(a, &format!("/api/jobs/{id}/vtk.zip")).await;
    assert_eq!(r.status, 200);
    assert!(r.body.starts_with(b"PK"));
    let text = String::from_utf8_lossy(&r.body);
    assert!(text.contains("frames.pvd"));
    assert!(text.contains(&format!("vtk/frame_{:06}.vtp", frames - 1)));
}
