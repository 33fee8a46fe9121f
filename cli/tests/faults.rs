//! Faults, against the real `dlsm serve` process: SIGKILL at seeded random moments during a
//! sweep, ten times in a row; a graceful SIGTERM; a full disk and an unwritable data directory.
//! (A `dlsm worker` killed mid-job is server/tests/postgres.rs: it needs PostgreSQL.)
//! Prints the figures that docs/reliability.md quotes.

mod support;

use dlsm::{Simulation, Spec};
use dlsm_server::store::{JobStatus, Store};
use serde_json::Value;
use std::collections::HashMap;
use std::path::Path;
use std::time::{Duration, Instant};
use support::*;

/// A uniaxial block at D = 5 mm: about 17 000 steps, about a second on one core.
fn spec(seed: u64) -> String {
    format!(r#"{{"scenario": {{"kind": "uniaxial"}}, "particle_size_mm": 5, "seed": {seed}}}"#)
}

/// The summary of a run that was never interrupted, in this process.
fn reference(text: &str) -> Value {
    let spec = Spec::from_json(text).unwrap();
    let limits = dlsm_server::JobLimits::default().core();
    let mut sim = Simulation::new(&spec, &limits, 1).unwrap();
    sim.run();
    without_wall_clock(serde_json::to_value(sim.summary()).unwrap())
}

fn store_of(data: &Path) -> (tokio::runtime::Runtime, Store) {
    let rt = tokio::runtime::Runtime::new().unwrap();
    let store = rt.block_on(Store::open(None, data)).unwrap();
    (rt, store)
}

/// A small deterministic generator for the kill moments.
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        self.0 >> 33
    }
}

fn running_jobs(addr: std::net::SocketAddr) -> usize {
    let v = get(addr, "/api/jobs?limit=500").json();
    v["jobs"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|j| j["status"] == "running")
        .count()
}

#[test]
fn sigkill_ten_times_during_a_sweep_loses_nothing_and_runs_each_job_once() {
    let t_all = Instant::now();
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let seeds = [1u64, 2, 3, 4];
    let refs: HashMap<u64, Value> = seeds.iter().map(|&s| (s, reference(&spec(s)))).collect();
    let mut rng = Lcg(0x5eed_cafe);
    // (job id, seed) of every job the server answered 201 for.
    let mut accepted: Vec<(String, u64)> = Vec::new();
    let mut interrupted_rounds = 0;
    let mut delays = Vec::new();
    for round in 0..10 {
        let server = Serve::start(&data, &["--jobs", "2"]);
        if round == 0 {
            let body = format!(
                r#"{{"spec": {}, "vary": {{"seed": [1, 2, 3, 4]}}}}"#,
                spec(1)
            );
            let a = http(server.addr, "POST", "/api/sweeps", Some(&body));
            assert_eq!(a.status, 201, "{}", a.text());
            for (id, seed) in a.json()["jobs"].as_array().unwrap().iter().zip(seeds) {
                accepted.push((id.as_str().unwrap().to_string(), seed));
            }
        } else {
            let seed = seeds[round % seeds.len()];
            accepted.push((submit(server.addr, &spec(seed)), seed));
        }
        // A seeded random moment once something runs (jobs restart from their start).
        wait_until("a job runs", Duration::from_secs(60), || {
            running_jobs(server.addr) > 0
        });
        let delay = Duration::from_millis(rng.next() % 900);
        delays.push(delay.as_millis());
        std::thread::sleep(delay);
        if running_jobs(server.addr) > 0 {
            interrupted_rounds += 1;
        }
        server.kill();
    }
    // An 11th start runs everything to the end.
    let server = Serve::start(&data, &["--jobs", "2"]);
    let t_finish = Instant::now();
    for (id, seed) in &accepted {
        let v = wait_finished(server.addr, id, Duration::from_secs(180));
        assert_eq!(v["status"], "done", "{v}");
        let s = get(server.addr, &format!("/api/jobs/{id}/summary")).json();
        assert_eq!(
            without_wall_clock(s),
            refs[seed],
            "job {id} (seed {seed}) equals a never-interrupted run"
        );
        // Its stored frames and curves are whole.
        let frames = v["frames"].as_u64().unwrap();
        assert!(frames > 0);
        let last = get(
            server.addr,
            &format!("/api/jobs/{id}/frames/{}", frames - 1),
        );
        assert_eq!(last.status, 200);
        assert!(!last.body.is_empty());
        assert_eq!(
            get(server.addr, &format!("/api/jobs/{id}/curves.csv")).status,
            200
        );
    }
    let finish_s = t_finish.elapsed().as_secs_f64();
    let total = get(server.addr, "/api/jobs").json()["total"]
        .as_u64()
        .unwrap();
    assert_eq!(total as usize, accepted.len(), "no job lost, none added");
    assert!(
        server.terminate(Duration::from_secs(60)),
        "a clean exit on SIGTERM"
    );
    let (rt, store) = store_of(&data);
    let mut reruns = 0;
    for (id, _) in &accepted {
        let row = rt.block_on(store.job(id)).unwrap().unwrap();
        assert_eq!(row.status, JobStatus::Done);
        assert_eq!(row.completions, 1, "job {id} completed exactly once");
        assert!(row.attempts >= 1);
        reruns += row.attempts - 1;
    }
    let integrity = rt.block_on(store.integrity_check()).unwrap();
    assert_eq!(integrity, "ok");
    assert!(
        interrupted_rounds >= 5,
        "most kills land on a running job: {interrupted_rounds}/10"
    );
    eprintln!(
        "FIGURE SIGKILL x10: {} jobs accepted (a sweep of 4, then 1 per restart), kills {delays:?} ms \
         after a job started, {interrupted_rounds}/10 kills with a job running, {reruns} runs \
         restarted from the start; after the 11th start all done in {finish_s:.1} s, each \
         summary equal to a never-interrupted run, completions = 1 each, integrity_check = {integrity}; \
         test {:.1} s",
        accepted.len(),
        t_all.elapsed().as_secs_f64()
    );
}

#[test]
fn sigterm_refuses_new_jobs_closes_streams_and_gives_running_jobs_back() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let server = Serve::start(&data, &["--jobs", "1"]);
    let addr = server.addr;
    // A beam run of a few seconds, and one queued behind it.
    let beam = r#"{"scenario": {"kind": "three_point_bending"}, "particle_size_mm": 10, "stop": {"cmod_mm": 0.1},
        "loading": {"control": "adaptive"}}"#;
    let running = submit(addr, beam);
    let queued = submit(addr, &spec(1));
    wait_until("the beam runs", Duration::from_secs(60), || {
        let v = get(addr, &format!("/api/jobs/{running}")).json();
        v["status"] == "running" && v["step"].as_u64().unwrap() > 2000
    });
    let mut ws_running = Ws::connect(addr, &format!("/api/jobs/{running}/stream")).unwrap();
    let mut ws_queued = Ws::connect(addr, &format!("/api/jobs/{queued}/stream")).unwrap();
    for ws in [&mut ws_running, &mut ws_queued] {
        let first = ws.next().unwrap();
        assert_eq!(first.opcode, 1, "the state message");
    }
    let t0 = Instant::now();
    let log = server.log.clone();
    let term = std::thread::spawn(move || server.terminate(Duration::from_secs(60)));
    // Both subscribers get a close frame (1001, going away).
    for ws in [&mut ws_running, &mut ws_queued] {
        let close = loop {
            let f = ws.next().expect("a close frame before the socket ends");
            if let Some(c) = f.close() {
                break c;
            }
        };
        assert_eq!(close.0, 1001, "{close:?}");
        assert!(close.1.contains("shutting down"), "{close:?}");
    }
    let closed_s = t0.elapsed().as_secs_f64();
    // No new job is accepted from now on: refused (503) or not connected at all.
    let mut refused = 0;
    for _ in 0..20 {
        match try_http(addr, "POST", "/api/jobs", Some(&spec(2))) {
            Ok(a) => {
                assert_ne!(a.status, 201, "a job accepted while shutting down");
                assert_eq!(a.status, 503, "{}", a.text());
                refused += 1;
            }
            Err(_) => refused += 1,
        }
    }
    assert_eq!(refused, 20);
    assert!(term.join().unwrap(), "exit status 0 after SIGTERM");
    let log = log.lock().unwrap().join("\n");
    assert!(log.contains("SIGTERM: shutting down"), "{log}");
    assert!(log.contains("1 running jobs given back"), "{log}");
    let stop_s = t0.elapsed().as_secs_f64();
    let (rt, store) = store_of(&data);
    let row = rt.block_on(store.job(&running)).unwrap().unwrap();
    assert_eq!(row.status, JobStatus::Queued, "given back to the queue");
    assert_eq!(row.lease_owner, None);
    assert_eq!(row.attempts, 1);
    let q = rt.block_on(store.job(&queued)).unwrap().unwrap();
    assert_eq!(q.status, JobStatus::Queued);
    assert_eq!(
        rt.block_on(store.count_jobs(None)).unwrap(),
        2,
        "nothing added"
    );
    drop(store);
    drop(rt);
    // The next start runs both.
    let server = Serve::start(&data, &["--jobs", "1"]);
    for id in [&running, &queued] {
        let v = wait_finished(server.addr, id, Duration::from_secs(120));
        assert_eq!(v["status"], "done", "{v}");
    }
    let v = get(server.addr, &format!("/api/jobs/{running}")).json();
    assert_eq!(v["attempts"], 2, "{v}");
    eprintln!(
        "FIGURE SIGTERM: close frames (1001) to 2 subscribers {closed_s:.2} s after the signal, \
         20/20 submissions refused, exit 0 after {stop_s:.2} s; the running job was queued again \
         and the next start ran both to done"
    );
}

#[test]
fn a_full_disk_or_an_unwritable_data_directory_fails_jobs_and_the_server_keeps_serving() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    // A full disk, as a per-file size limit (RLIMIT_FSIZE, 8 MiB): a write past it fails with
    // EFBIG ("File too large"), as one past a full disk fails with ENOSPC. SIGXFSZ is ignored
    // so that the write fails instead of the process being killed. (A tiny tmpfs would need
    // mount rights; this needs none.)
    let server = Serve::start_with(
        &data,
        &["--jobs", "1"],
        Some("ulimit -f 8192 && trap '' XFSZ &&"),
    );
    let addr = server.addr;
    let small = r#"{"scenario": {"kind": "uniaxial"}, "particle_size_mm": 10}"#;
    let first = submit(addr, small);
    let v = wait_finished(addr, &first, Duration::from_secs(60));
    assert_eq!(v["status"], "done", "{v}");
    // A frame at every curve point of a fine explicit beam (a point every 100 steps): far more
    // than 8 MiB of frames.
    let big = r#"{"scenario": {"kind": "three_point_bending"}, "particle_size_mm": 4,
        "stop": {"cmod_mm": 0.05}, "output": {"frame_every_points": 1},
        "loading": {"control": "adaptive"}}"#;
    let t0 = Instant::now();
    let id = submit(addr, big);
    let v = wait_finished(addr, &id, Duration::from_secs(120));
    let full_s = t0.elapsed().as_secs_f64();
    assert_eq!(v["status"], "failed", "{v}");
    let e = v["error"].as_str().unwrap().to_string();
    assert!(e.contains("File too large"), "{e}");
    assert!(e.contains("writable and have free space"), "{e}");
    // The server still serves what it has, and runs what fits.
    assert_eq!(get(addr, "/api/health").status, 200);
    assert_eq!(get(addr, &format!("/api/jobs/{first}/summary")).status, 200);
    assert_eq!(
        get(addr, &format!("/api/jobs/{first}/frames/0")).status,
        200
    );
    let after = submit(addr, small);
    assert_eq!(
        wait_finished(addr, &after, Duration::from_secs(60))["status"],
        "done"
    );

    // An unwritable data directory: as root no permission keeps a process out, so the jobs
    // folder is moved away and a file put in its place; no job folder can be made in it.
    let jobs = data.join("jobs");
    let saved = data.join("jobs.saved");
    std::fs::rename(&jobs, &saved).unwrap();
    std::fs::write(&jobs, b"not a directory").unwrap();
    let id2 = submit(addr, small);
    let v = wait_finished(addr, &id2, Duration::from_secs(60));
    assert_eq!(v["status"], "failed", "{v}");
    let e2 = v["error"].as_str().unwrap().to_string();
    assert!(
        e2.contains("Not a directory") || e2.contains("File exists"),
        "{e2}"
    );
    assert_eq!(get(addr, "/api/health").status, 200);
    assert_eq!(get(addr, "/api/jobs").json()["total"], 4);
    assert_eq!(
        get(addr, &format!("/api/jobs/{first}/summary")).status,
        200,
        "results in the store are still served"
    );
    // Once the directory is back, jobs run again (no restart needed).
    std::fs::remove_file(&jobs).unwrap();
    std::fs::rename(&saved, &jobs).unwrap();
    let id3 = submit(addr, small);
    assert_eq!(
        wait_finished(addr, &id3, Duration::from_secs(60))["status"],
        "done"
    );
    assert_eq!(
        get(addr, &format!("/api/jobs/{first}/frames/0")).status,
        200
    );
    eprintln!(
        "FIGURE full disk (8 MiB file limit): the job failed after {full_s:.1} s with \"{e}\"; \
         unwritable jobs folder: \"{e2}\"; health, results and new small jobs served throughout"
    );
    drop(server);
}
