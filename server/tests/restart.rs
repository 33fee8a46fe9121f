//! `dlsm serve` killed with SIGKILL mid-run and started again: every job ends done, none is
//! lost, none is completed twice; the interrupted one was run again from the start.

mod common;

use common::*;
use std::net::SocketAddr;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// A child process that is killed when the test ends, however it ends.
struct Server(Child);

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn serve(data: &Path, port: u16) -> Server {
    let child = Command::new(dlsm_bin())
        .args([
            "serve",
            "--addr",
            &format!("127.0.0.1:{port}"),
            "--jobs",
            "1",
        ])
        .arg("--data-dir")
        .arg(data)
        .arg("--web-dir")
        .arg(data.join("web"))
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start dlsm serve");
    Server(child)
}

async fn status(addr: SocketAddr, id: &str) -> (String, u64) {
    let v = get(addr, &format!("/api/jobs/{id}")).await.json();
    (
        v["status"].as_str().unwrap().to_string(),
        v["step"].as_u64().unwrap(),
    )
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn jobs_survive_sigkill_of_the_server() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let port = free_port();
    let addr: SocketAddr = format!("127.0.0.1:{port}").parse().unwrap();

    let mut server = serve(&data, port);
    wait_healthy(addr, Duration::from_secs(30)).await;
    let mut ids = Vec::new();
    for _ in 0..3 {
        ids.push(submit(addr, BEAM_SPEC).await);
    }
    // Wait until the first job is well into its run.
    let t0 = Instant::now();
    loop {
        let (s, step) = status(addr, &ids[0]).await;
        assert_ne!(s, "done", "the job finished before it could be interrupted");
        if s == "running" && step > 5_000 {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(60));
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    assert_eq!(status(addr, &ids[2]).await.0, "queued");
    server.0.kill().unwrap(); // SIGKILL
    server.0.wait().unwrap();
    drop(server);

    let server = serve(&data, port);
    wait_healthy(addr, Duration::from_secs(30)).await;
    let list = get(addr, "/api/jobs").await.json();
    assert_eq!(list["total"], 3, "no accepted job is lost");
    let mut summaries = Vec::new();
    for id in &ids {
        let v = wait_finished(addr, id, Duration::from_secs(120)).await;
        assert_eq!(v["status"], "done", "{v}");
        let s = get(addr, &format!("/api/jobs/{id}/summary")).await.json();
        summaries.push(without_wall_clock(s));
    }
    // The interrupted run started again from the start and got the same answer.
    assert_eq!(summaries[0], summaries[1]);
    assert_eq!(summaries[1], summaries[2]);
    drop(server);

    let store = dlsm_server::store::Store::open(None, &data).await.unwrap();
    for (k, id) in ids.iter().enumerate() {
        let row = store.job(id).await.unwrap().unwrap();
        assert_eq!(row.completions, 1, "job {k} completed exactly once");
        let expected_attempts = if k == 0 { 2 } else { 1 };
        assert_eq!(row.attempts, expected_attempts, "job {k}");
    }
}
