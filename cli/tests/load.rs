//! Load, bounded in count and time, on loopback only, against one real `dlsm serve`: 20 clients
//! submit jobs at once while 50 websocket subscribers watch them and 10 pollers read
//! `GET /api/jobs/{id}`; two rounds, to see the memory come back. No answer may be an error
//! other than the limits' own (503 or 429, each with `Retry-After`). Prints the figures that
//! docs/reliability.md quotes.

mod support;

use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use support::*;

const CLIENTS: usize = 20;
const JOBS_PER_CLIENT: usize = 3;
const SUBSCRIBERS: usize = 50;
const POLLERS: usize = 10;
/// Queued jobs the server takes: fewer than the 60 submitted at once, so the limit is hit.
const MAX_QUEUED: usize = 20;

#[derive(Default)]
struct Tally {
    requests: AtomicU64,
    limited: AtomicU64,
    errors: Mutex<Vec<String>>,
    get_job_ms: Mutex<Vec<f64>>,
}

impl Tally {
    /// Count one answer; anything but success or a limit with `Retry-After` is an error.
    fn answer(&self, what: &str, r: std::io::Result<Answer>) -> Option<Answer> {
        self.requests.fetch_add(1, Ordering::Relaxed);
        match r {
            Ok(a) if a.status < 300 => Some(a),
            Ok(a) if (a.status == 503 || a.status == 429) && a.header("retry-after").is_some() => {
                self.limited.fetch_add(1, Ordering::Relaxed);
                Some(a)
            }
            Ok(a) => {
                self.errors
                    .lock()
                    .unwrap()
                    .push(format!("{what}: {} {}", a.status, a.text()));
                None
            }
            Err(e) => {
                self.errors.lock().unwrap().push(format!("{what}: {e}"));
                None
            }
        }
    }
}

fn spec(client: usize, k: usize, round: usize) -> String {
    // The first job of each client is a finer block (about a second), the others quick.
    let d = if k == 0 { 5 } else { 10 };
    let seed = 1 + round * 1000 + client * 10 + k;
    format!(r#"{{"scenario": {{"kind": "uniaxial"}}, "particle_size_mm": {d}, "seed": {seed}}}"#)
}

struct Round {
    seconds: f64,
    requests: u64,
    limited: u64,
    accepted: usize,
    get_p50_ms: f64,
    get_p99_ms: f64,
    get_count: usize,
    frames: Vec<u64>,
    rss_peak_kib: u64,
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[i]
}

fn round(addr: SocketAddr, pid: u32, round: usize) -> Round {
    let tally = Arc::new(Tally::default());
    let accepted: Arc<Mutex<Vec<String>>> = Arc::default();
    let done = Arc::new(AtomicBool::new(false));
    let rss_peak = Arc::new(AtomicU64::new(0));
    let t0 = Instant::now();
    let deadline = Duration::from_secs(120);

    let monitor = {
        let (done, rss_peak) = (done.clone(), rss_peak.clone());
        std::thread::spawn(move || {
            while !done.load(Ordering::Relaxed) {
                rss_peak.fetch_max(rss_kib(pid), Ordering::Relaxed);
                std::thread::sleep(Duration::from_millis(50));
            }
        })
    };
    // All clients start at the same moment.
    let start = Arc::new(std::sync::Barrier::new(CLIENTS));
    let clients: Vec<_> = (0..CLIENTS)
        .map(|c| {
            let (tally, accepted, start) = (tally.clone(), accepted.clone(), start.clone());
            std::thread::spawn(move || {
                start.wait();
                for k in 0..JOBS_PER_CLIENT {
                    let body = spec(c, k, round);
                    // Bounded retries, waiting as long as `Retry-After` says.
                    for _attempt in 0..20 {
                        let r = try_http(addr, "POST", "/api/jobs", Some(&body));
                        let Some(a) = tally.answer("POST /api/jobs", r) else {
                            break;
                        };
                        if a.status == 201 {
                            accepted
                                .lock()
                                .unwrap()
                                .push(a.json()["id"].as_str().unwrap().to_string());
                            break;
                        }
                        let wait: u64 = a.header("retry-after").unwrap().parse().unwrap();
                        std::thread::sleep(Duration::from_secs(wait));
                    }
                }
            })
        })
        .collect();
    let subscribers: Vec<_> = (0..SUBSCRIBERS)
        .map(|s| {
            let (tally, accepted) = (tally.clone(), accepted.clone());
            std::thread::spawn(move || -> u64 {
                // Subscriber s watches the (s mod 25)-th accepted job: two per job.
                let want = s % 25;
                let id = loop {
                    if let Some(id) = accepted.lock().unwrap().get(want) {
                        break id.clone();
                    }
                    assert!(t0.elapsed() < deadline, "no job {want} accepted");
                    std::thread::sleep(Duration::from_millis(10));
                };
                tally.requests.fetch_add(1, Ordering::Relaxed);
                let mut ws = match Ws::connect(addr, &format!("/api/jobs/{id}/stream")) {
                    Ok(ws) => ws,
                    Err(e) => {
                        tally.errors.lock().unwrap().push(format!("ws {id}: {e}"));
                        return 0;
                    }
                };
                let (mut binary, mut last) = (0u64, false);
                loop {
                    match ws.next() {
                        Ok(f) if f.opcode == 2 => binary += 1,
                        Ok(f) if f.opcode == 1 => {
                            let v: serde_json::Value = serde_json::from_slice(&f.payload).unwrap();
                            if v["final"] == true {
                                last = true;
                            }
                        }
                        Ok(f) if f.opcode == 8 => break,
                        Ok(_) => {}
                        Err(e) => {
                            tally.errors.lock().unwrap().push(format!("ws {id}: {e}"));
                            break;
                        }
                    }
                }
                if !last {
                    tally
                        .errors
                        .lock()
                        .unwrap()
                        .push(format!("ws {id}: no final status"));
                }
                // The first binary message is the lattice.
                binary.saturating_sub(1)
            })
        })
        .collect();
    let pollers: Vec<_> = (0..POLLERS)
        .map(|p| {
            let (tally, accepted, done) = (tally.clone(), accepted.clone(), done.clone());
            std::thread::spawn(move || {
                let mut i = p;
                while !done.load(Ordering::Relaxed) {
                    let id = {
                        let a = accepted.lock().unwrap();
                        (!a.is_empty()).then(|| a[i % a.len()].clone())
                    };
                    i += 7;
                    if let Some(id) = id {
                        let t = Instant::now();
                        let r = try_http(addr, "GET", &format!("/api/jobs/{id}"), None);
                        let ms = t.elapsed().as_secs_f64() * 1e3;
                        if tally.answer("GET /api/jobs/{id}", r).is_some() {
                            tally.get_job_ms.lock().unwrap().push(ms);
                        }
                        if i % 10 == 0 {
                            let r = try_http(addr, "GET", "/api/jobs?limit=20", None);
                            tally.answer("GET /api/jobs", r);
                        }
                    }
                    std::thread::sleep(Duration::from_millis(20));
                }
            })
        })
        .collect();
    for c in clients {
        c.join().unwrap();
    }
    let frames: Vec<u64> = subscribers.into_iter().map(|s| s.join().unwrap()).collect();
    // Every accepted job ends.
    let ids = accepted.lock().unwrap().clone();
    for id in &ids {
        let v = wait_finished(addr, id, deadline.saturating_sub(t0.elapsed()));
        assert_eq!(v["status"], "done", "{v}");
    }
    done.store(true, Ordering::Relaxed);
    for p in pollers {
        p.join().unwrap();
    }
    monitor.join().unwrap();
    let errors = tally.errors.lock().unwrap().clone();
    assert!(
        errors.is_empty(),
        "{} errors: {:?}",
        errors.len(),
        &errors[..errors.len().min(10)]
    );
    assert_eq!(
        ids.len(),
        CLIENTS * JOBS_PER_CLIENT,
        "every submission was accepted in the end"
    );
    let mut ms = tally.get_job_ms.lock().unwrap().clone();
    ms.sort_by(f64::total_cmp);
    Round {
        seconds: t0.elapsed().as_secs_f64(),
        requests: tally.requests.load(Ordering::Relaxed),
        limited: tally.limited.load(Ordering::Relaxed),
        accepted: ids.len(),
        get_p50_ms: percentile(&ms, 0.5),
        get_p99_ms: percentile(&ms, 0.99),
        get_count: ms.len(),
        frames,
        rss_peak_kib: rss_peak.load(Ordering::Relaxed),
    }
}

fn rounds_ids(addr: SocketAddr) -> Vec<String> {
    get(addr, "/api/jobs?limit=100").json()["jobs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| j["id"].as_str().unwrap().to_string())
        .collect()
}

/// As many `GET /api/jobs/{id}` as 8 threads get answered in 3 s, one connection each (at most
/// 8 000: each leaves a port in TIME_WAIT on the client's side).
fn burst(addr: SocketAddr, ids: &[String]) -> (f64, f64, f64) {
    let ids = Arc::new(ids.to_vec());
    let t0 = Instant::now();
    let span = Duration::from_secs(3);
    let sent = Arc::new(AtomicU64::new(0));
    let threads: Vec<_> = (0..8)
        .map(|t| {
            let (ids, sent) = (ids.clone(), sent.clone());
            std::thread::spawn(move || {
                let mut ms = Vec::new();
                let mut i = t;
                while t0.elapsed() < span && sent.fetch_add(1, Ordering::Relaxed) < 8_000 {
                    let id = &ids[i % ids.len()];
                    i += 1;
                    let q = Instant::now();
                    let a = http(addr, "GET", &format!("/api/jobs/{id}"), None);
                    assert_eq!(a.status, 200);
                    ms.push(q.elapsed().as_secs_f64() * 1e3);
                }
                ms
            })
        })
        .collect();
    let mut ms: Vec<f64> = threads
        .into_iter()
        .flat_map(|t| t.join().unwrap())
        .collect();
    let secs = t0.elapsed().as_secs_f64();
    ms.sort_by(f64::total_cmp);
    (
        ms.len() as f64 / secs,
        percentile(&ms, 0.5),
        percentile(&ms, 0.99),
    )
}

/// RSS once the server is idle again (sampled until it stops falling, bounded).
fn settled_rss(server: &Serve) -> u64 {
    let mut last = server.rss_kib();
    for _ in 0..20 {
        std::thread::sleep(Duration::from_millis(100));
        let now = server.rss_kib();
        if now >= last {
            return now;
        }
        last = now;
    }
    last
}

#[test]
fn twenty_clients_fifty_subscribers_and_pollers_get_no_errors_and_memory_comes_back() {
    let t_all = Instant::now();
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let max_queued = MAX_QUEUED.to_string();
    let server = Serve::start(&data, &["--jobs", "2", "--max-queued-jobs", &max_queued]);
    let addr = server.addr;
    assert_eq!(get(addr, "/api/health").status, 200);
    let baseline = settled_rss(&server);
    let mut rounds = Vec::new();
    let mut after = Vec::new();
    for r in 0..2 {
        rounds.push(round(addr, server.pid(), r));
        after.push(settled_rss(&server));
    }
    println!();
    println!("FIGURE load test against one dlsm serve (--jobs 2, --max-queued-jobs {MAX_QUEUED}), loopback:");
    println!(
        "| round | s | requests | req/s | 503 (Retry-After) | jobs | GET /api/jobs/{{id}} n | p50 ms | p99 ms | frames/subscriber min–median–max | RSS peak MiB | RSS after MiB |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    for (i, (r, a)) in rounds.iter().zip(&after).enumerate() {
        let mut f = r.frames.clone();
        f.sort();
        println!(
            "| {} | {:.1} | {} | {:.0} | {} | {} | {} | {:.2} | {:.2} | {}–{}–{} | {:.1} | {:.1} |",
            i + 1,
            r.seconds,
            r.requests,
            r.requests as f64 / r.seconds,
            r.limited,
            r.accepted,
            r.get_count,
            r.get_p50_ms,
            r.get_p99_ms,
            f[0],
            f[f.len() / 2],
            f[f.len() - 1],
            r.rss_peak_kib as f64 / 1024.0,
            *a as f64 / 1024.0
        );
    }
    let (burst_rps, burst_p50, burst_p99) = burst(addr, &rounds_ids(addr));
    println!(
        "FIGURE unthrottled GET /api/jobs/{{id}} from 8 threads (3 s or 8000 requests), server idle: {burst_rps:.0} requests/s, \
         p50 {burst_p50:.2} ms, p99 {burst_p99:.2} ms"
    );
    println!(
        "RSS baseline {:.1} MiB; test {:.1} s",
        baseline as f64 / 1024.0,
        t_all.elapsed().as_secs_f64()
    );
    for r in &rounds {
        assert!(r.limited > 0, "the queue limit was reached");
        assert!(
            r.frames.iter().all(|&f| f > 0),
            "every subscriber got frames"
        );
    }
    // No leak: the second round's load leaves the memory where the first left it (a margin
    // for the allocator's caches), and both near the baseline.
    assert!(
        after[1] <= after[0] + 16 * 1024,
        "RSS after round 2 {} KiB vs after round 1 {} KiB",
        after[1],
        after[0]
    );
    assert!(
        after[1] <= baseline + 96 * 1024,
        "RSS after {} KiB vs baseline {baseline} KiB",
        after[1]
    );
    assert_eq!(get(addr, "/api/health").status, 200);
}
