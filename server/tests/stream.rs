//! Websocket subscribers: a fast and a slow one both end with the full curve and the final frame,
//! the slow one does not hold the job back, and joining a finished job replays it.

mod common;

use common::*;
use dlsm::frame::{decode, Snapshot, KIND_DELTA, KIND_KEYFRAME, KIND_LATTICE};
use futures_util::StreamExt;
use serde_json::Value;
use std::net::SocketAddr;
use std::time::Duration;
use tokio_tungstenite::tungstenite::Message;

#[derive(Default, Debug)]
struct Received {
    lattice: bool,
    columns: Vec<String>,
    rows: Vec<Vec<f64>>,
    frame: Option<Snapshot>,
    frames: usize,
    keyframes: usize,
    final_status: Option<Value>,
    first_text: Option<Value>,
}

/// Follow a job's stream to its end, checking the message order of docs/stream.md.
async fn follow(addr: SocketAddr, id: &str, delay: Duration) -> Received {
    let url = format!("ws://{addr}/api/jobs/{id}/stream");
    let (mut ws, _) = tokio_tungstenite::connect_async(url).await.unwrap();
    let mut got = Received::default();
    while let Some(msg) = ws.next().await {
        match msg.unwrap() {
            Message::Text(t) => {
                let v: Value = serde_json::from_str(&t).unwrap();
                if got.first_text.is_none() {
                    assert_eq!(v["type"], "state", "the job's state comes first");
                    got.first_text = Some(v.clone());
                }
                match v["type"].as_str().unwrap() {
                    "columns" => {
                        got.columns = serde_json::from_value(v["columns"].clone()).unwrap()
                    }
                    "points" => {
                        assert_eq!(v["from"].as_u64().unwrap() as usize, got.rows.len());
                        for r in v["rows"].as_array().unwrap() {
                            got.rows.push(
                                r.as_array()
                                    .unwrap()
                                    .iter()
                                    .map(|x| x.as_f64().unwrap_or(f64::NAN))
                                    .collect(),
                            );
                        }
                    }
                    "status" if v["final"] == true => got.final_status = Some(v),
                    _ => {}
                }
            }
            Message::Binary(b) => {
                assert_eq!(&b[..4], b"DLSM");
                match b[5] {
                    KIND_LATTICE => {
                        assert!(!got.lattice && got.frame.is_none(), "lattice once, first");
                        got.lattice = true;
                    }
                    k @ (KIND_KEYFRAME | KIND_DELTA) => {
                        assert!(got.lattice, "the lattice comes before frames");
                        if got.frame.is_none() {
                            assert_eq!(k, KIND_KEYFRAME, "the first frame is a keyframe");
                        }
                        got.keyframes += usize::from(k == KIND_KEYFRAME);
                        got.frame = Some(decode(&b, got.frame.as_ref()).unwrap());
                        got.frames += 1;
                    }
                    k => panic!("unknown frame kind {k}"),
                }
            }
            Message::Close(_) => break,
            _ => {}
        }
        if !delay.is_zero() {
            tokio::time::sleep(delay).await;
        }
    }
    got
}

fn parse_csv(csv: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut lines = csv.lines();
    let cols = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(|x| x.parse::<f64>().unwrap()).collect())
        .collect();
    (cols, rows)
}

/// Equal rows; to the last bit but one, since serde_json's default float parser (used by this
/// test to read the messages) may round the last bit differently from the CSV's.
fn same_rows(a: &[Vec<f64>], b: &[Vec<f64>]) -> bool {
    a.len() == b.len()
        && a.iter().zip(b).all(|(x, y)| {
            x.len() == y.len()
                && x.iter().zip(y).all(|(p, q)| {
                    p == q || (p.is_nan() && q.is_nan()) || (p - q).abs() <= 4e-16 * q.abs()
                })
        })
}

async fn final_frame(addr: SocketAddr, id: &str, frames: u64) -> Snapshot {
    let r = get(addr, &format!("/api/jobs/{id}/frames/{}", frames - 1)).await;
    decode(&r.body, None).unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn fast_and_slow_subscribers_get_everything_without_slowing_the_job() {
    let s = start(1, |_| {}).await;
    let a = s.addr;

    // Baseline: the same job with nobody watching.
    let base = submit(a, BEAM_SPEC).await;
    let watched = submit(a, BEAM_SPEC).await;
    // Both subscribe while the job is still queued, so they follow it live from its start.
    let fast = tokio::spawn({
        let id = watched.clone();
        async move { follow(a, &id, Duration::ZERO).await }
    });
    let slow = tokio::spawn({
        let id = watched.clone();
        async move { follow(a, &id, Duration::from_millis(40)).await }
    });
    let fast = fast.await.unwrap();
    let slow = slow.await.unwrap();
    let view = wait_finished(a, &watched, Duration::from_secs(120)).await;
    assert_eq!(view["status"], "done");
    let frames = view["frames"].as_u64().unwrap();

    let (cols, rows) = parse_csv(
        &get(a, &format!("/api/jobs/{watched}/curves.csv"))
            .await
            .text(),
    );
    let last = final_frame(a, &watched, frames).await;
    for (who, got) in [("fast", &fast), ("slow", &slow)] {
        assert_eq!(got.columns, cols, "{who}");
        assert!(
            same_rows(&got.rows, &rows),
            "{who}: {} of {} rows",
            got.rows.len(),
            rows.len()
        );
        assert_eq!(
            got.frame.as_ref(),
            Some(&last),
            "{who} ends with the final frame"
        );
        let fin = got.final_status.as_ref().expect("a final status message");
        assert_eq!(fin["status"], "done", "{who}");
        assert!(got.keyframes >= 1);
    }
    // The slow subscriber skipped frames instead of queueing them.
    assert!(
        slow.frames <= fast.frames,
        "slow {} fast {}",
        slow.frames,
        fast.frames
    );

    let wall = |id: &str| {
        let id = id.to_string();
        async move {
            get(a, &format!("/api/jobs/{id}/summary")).await.json()["wall_seconds"]
                .as_f64()
                .unwrap()
        }
    };
    let (t_base, t_watched) = (wall(&base).await, wall(&watched).await);
    eprintln!("wall seconds: unwatched {t_base:.3}, watched by a fast and a slow subscriber {t_watched:.3}");
    // Allow for the noise of a shared 2-core machine.
    assert!(
        t_watched <= t_base * 1.15 + 0.3,
        "watched {t_watched:.3} s vs unwatched {t_base:.3} s"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn joining_a_finished_job_replays_it() {
    let s = start(1, |_| {}).await;
    let a = s.addr;
    let id = submit(a, BEAM_SPEC).await;
    let view = wait_finished(a, &id, Duration::from_secs(120)).await;
    let frames = view["frames"].as_u64().unwrap();
    let got = follow(a, &id, Duration::ZERO).await;
    assert_eq!(got.frames as u64, frames, "a replay sends every frame");
    let (_, rows) = parse_csv(&get(a, &format!("/api/jobs/{id}/curves.csv")).await.text());
    assert!(same_rows(&got.rows, &rows));
    assert_eq!(got.frame, Some(final_frame(a, &id, frames).await));
    assert_eq!(got.first_text.unwrap()["job"]["status"], "done");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn subscribers_per_job_are_limited() {
    let s = start(0, |c| c.limits.max_subscribers_per_job = 1).await;
    let a = s.addr;
    let id = submit(a, UNIAXIAL_SPEC).await;
    let url = format!("ws://{a}/api/jobs/{id}/stream");
    let (_first, _) = tokio_tungstenite::connect_async(url.clone()).await.unwrap();
    let second = tokio_tungstenite::connect_async(url).await;
    match second {
        Err(tokio_tungstenite::tungstenite::Error::Http(r)) => assert_eq!(r.status(), 429),
        other => panic!("expected 429, got {other:?}"),
    }
}
