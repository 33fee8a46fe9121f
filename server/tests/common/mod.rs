//! Shared test helpers: an in-process server, a minimal HTTP/1.1 client, the `dlsm` binary.
#![allow(dead_code)]

use dlsm_server::{AppState, Config};
use serde_json::Value;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use tokio::io::{AsyncReadExt, AsyncWriteExt};

/// A three-point bending beam at D = 10 mm stopped at CMOD 0.05 mm, explicit (a job that runs
/// for a while: ~60k steps, ~3 s; the beam's default, static increments, takes ~0.1 s).
pub const BEAM_SPEC: &str = r#"{"scenario": {"kind": "three_point_bending"}, "material": {"grade": "C20"},
  "particle_size_mm": 10, "stop": {"cmod_mm": 0.05}, "loading": {"control": "adaptive"}}"#;
/// A uniaxial tension block at D = 10 mm: well under a second.
pub const UNIAXIAL_SPEC: &str =
    r#"{"scenario": {"kind": "uniaxial"}, "material": {"grade": "C20"}, "particle_size_mm": 10}"#;

pub struct TestServer {
    pub addr: SocketAddr,
    pub state: AppState,
    pub dir: tempfile::TempDir,
}

/// Start the app on a free loopback port; `running` jobs at once (0: nothing runs).
pub async fn start(running: usize, tune: impl FnOnce(&mut Config)) -> TestServer {
    let dir = tempfile::tempdir().unwrap();
    let mut config = Config::new(dir.path().join("data"));
    config.max_running_jobs = running;
    config.web_dir = dir.path().join("web");
    tune(&mut config);
    let state = dlsm_server::open(config).await.unwrap();
    dlsm_server::start_runner(&state).await.unwrap();
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let app = dlsm_server::app(state.clone());
    // The same accept loop as `dlsm serve` (header timeout included).
    let (stop, header_timeout) = (state.shutdown.clone(), state.config.limits.header_timeout);
    tokio::spawn(dlsm_server::listen::serve(
        listener,
        app,
        header_timeout,
        stop,
        Duration::from_secs(5),
    ));
    TestServer { addr, state, dir }
}

pub struct Answer {
    pub status: u16,
    pub headers: Vec<(String, String)>,
    pub body: Vec<u8>,
}

impl Answer {
    pub fn json(&self) -> Value {
        serde_json::from_slice(&self.body).unwrap_or_else(|e| {
            panic!(
                "not JSON ({e}): {:?}",
                String::from_utf8_lossy(&self.body[..self.body.len().min(300)])
            )
        })
    }
    pub fn text(&self) -> String {
        String::from_utf8(self.body.clone()).unwrap()
    }
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(k, _)| k.eq_ignore_ascii_case(name))
            .map(|(_, v)| v.as_str())
    }
}

/// One request over a fresh connection (`Connection: close`).
pub async fn http(addr: SocketAddr, method: &str, path: &str, body: Option<&[u8]>) -> Answer {
    http_with(addr, method, path, body, &[]).await
}

/// [`http`] with extra header lines, e.g. `("Authorization", "Bearer …")`.
pub async fn http_with(
    addr: SocketAddr,
    method: &str,
    path: &str,
    body: Option<&[u8]>,
    headers: &[(&str, &str)],
) -> Answer {
    let mut s = tokio::net::TcpStream::connect(addr).await.unwrap();
    let body = body.unwrap_or(&[]);
    let extra: String = headers
        .iter()
        .map(|(k, v)| format!("{k}: {v}\r\n"))
        .collect();
    let head = format!(
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n{extra}\
         Content-Type: application/json\r\nContent-Length: {}\r\n\r\n",
        body.len()
    );
    s.write_all(head.as_bytes()).await.unwrap();
    // A server may answer (413) before reading a large body; a failed write is fine then.
    let _ = s.write_all(body).await;
    let mut raw = Vec::new();
    let _ = s.read_to_end(&mut raw).await;
    parse(&raw)
}

fn parse(raw: &[u8]) -> Answer {
    let end = raw
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .expect("an HTTP head");
    let head = String::from_utf8_lossy(&raw[..end]).to_string();
    let mut lines = head.split("\r\n");
    let status: u16 = lines
        .next()
        .unwrap()
        .split(' ')
        .nth(1)
        .unwrap()
        .parse()
        .unwrap();
    let headers: Vec<(String, String)> = lines
        .filter_map(|l| l.split_once(':'))
        .map(|(k, v)| (k.trim().to_string(), v.trim().to_string()))
        .collect();
    let mut body = raw[end + 4..].to_vec();
    let chunked = headers.iter().any(|(k, v)| {
        k.eq_ignore_ascii_case("transfer-encoding") && v.eq_ignore_ascii_case("chunked")
    });
    if chunked {
        let mut out = Vec::new();
        let mut at = 0;
        loop {
            let nl = at + body[at..].windows(2).position(|w| w == b"\r\n").unwrap();
            let n = usize::from_str_radix(std::str::from_utf8(&body[at..nl]).unwrap().trim(), 16)
                .unwrap();
            if n == 0 {
                break;
            }
            out.extend_from_slice(&body[nl + 2..nl + 2 + n]);
            at = nl + 2 + n + 2;
        }
        body = out;
    }
    Answer {
        status,
        headers,
        body,
    }
}

pub async fn post_json(addr: SocketAddr, path: &str, body: &str) -> Answer {
    http(addr, "POST", path, Some(body.as_bytes())).await
}

pub async fn get(addr: SocketAddr, path: &str) -> Answer {
    http(addr, "GET", path, None).await
}

/// Submit a spec; returns the job id.
pub async fn submit(addr: SocketAddr, spec: &str) -> String {
    let a = post_json(addr, "/api/jobs", spec).await;
    assert_eq!(a.status, 201, "{}", a.text());
    a.json()["id"].as_str().unwrap().to_string()
}

/// Poll a job until it is finished; returns its view.
pub async fn wait_finished(addr: SocketAddr, id: &str, timeout: Duration) -> Value {
    let t0 = Instant::now();
    loop {
        let a = get(addr, &format!("/api/jobs/{id}")).await;
        if a.status == 200 {
            let v = a.json();
            let s = v["status"].as_str().unwrap().to_string();
            if s == "done" || s == "failed" || s == "cancelled" {
                return v;
            }
        }
        assert!(
            t0.elapsed() < timeout,
            "job {id} did not finish in {timeout:?}"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

/// Summaries are equal but for the wall clock.
pub fn without_wall_clock(mut v: Value) -> Value {
    v.as_object_mut().unwrap().remove("wall_seconds");
    v
}

/// The `dlsm` binary of this build (`cargo test --workspace` builds it next to the tests).
pub fn dlsm_bin() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let dir = exe.parent().unwrap().parent().unwrap();
    let bin = dir.join(format!("dlsm{}", std::env::consts::EXE_SUFFIX));
    assert!(
        bin.exists(),
        "{} is missing: run `cargo test --workspace` (or `cargo build -p dlsm-cli` with the same profile)",
        bin.display()
    );
    bin
}

pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Wait until a server answers `/api/health`.
pub async fn wait_healthy(addr: SocketAddr, timeout: Duration) {
    let t0 = Instant::now();
    loop {
        if let Ok(Ok(mut s)) =
            tokio::time::timeout(Duration::from_secs(1), tokio::net::TcpStream::connect(addr)).await
        {
            let req =
                format!("GET /api/health HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n");
            if s.write_all(req.as_bytes()).await.is_ok() {
                let mut raw = Vec::new();
                let _ = s.read_to_end(&mut raw).await;
                if raw.starts_with(b"HTTP/1.1 200") {
                    return;
                }
            }
        }
        assert!(
            t0.elapsed() < timeout,
            "server at {addr} never became healthy"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

pub fn data_dir(p: &Path) -> PathBuf {
    p.join("data")
}

/// Jobs created within one millisecond keep the order they were inserted in: the listing shows
/// the newest first and the queue hands out the oldest first. `raw` is a second connection to
/// the store's database, used to give every job the same `created_ms`.
pub async fn assert_insertion_order_breaks_millisecond_ties(
    store: &dlsm_server::store::Store,
    raw: &sqlx::AnyPool,
) {
    use dlsm_server::store::NewJob;
    use sqlx::Executor;
    let ids: Vec<String> = (0..6).map(|_| uuid::Uuid::new_v4().to_string()).collect();
    for id in &ids {
        let job = NewJob::run(id.clone(), UNIAXIAL_SPEC.to_string());
        store.insert_jobs(&[job]).await.unwrap();
    }
    // Random ids: ordered by id, six jobs come out in insertion order once in 720.
    raw.execute("UPDATE jobs SET created_ms = 1000")
        .await
        .unwrap();

    assert_eq!(
        listed_ids(store).await,
        newest_first(&ids),
        "the listing, newest first"
    );

    let mut claimed = Vec::new();
    while let Some(job) = store.claim("test", Duration::from_secs(60)).await.unwrap() {
        claimed.push(job.id);
    }
    assert_eq!(claimed, ids, "the queue, first in first out");
}

/// The ids of the store's listing, in its order.
pub async fn listed_ids(store: &dlsm_server::store::Store) -> Vec<String> {
    let rows = store.list_jobs(None, 1000, 0).await.unwrap();
    rows.into_iter().map(|j| j.id).collect()
}

/// `ids`, inserted oldest first, as a newest-first listing shows them.
pub fn newest_first(ids: &[String]) -> Vec<String> {
    ids.iter().rev().cloned().collect()
}
