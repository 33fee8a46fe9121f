//! Websocket subscribers: a fast and a slow one both end with the full curve and the final frame,
//! the slow one does not hold the job back, joining a finished job replays it, and the number of
//! subscribers per job is limited.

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

async fn wall_seconds(a: SocketAddr, id: &str) -> f64 {
    get(a, &format!("/api/jobs/{id}/summary")).await.json()["wall_seconds"]
        .as_f64()
        .unwrap()
}

/// An unwatched job, the same job watched by a fast and a slow subscriber, the unwatched job
/// again: returns the watched job's id, what the subscribers got, and the three wall times.
async fn watched_between_unwatched(a: SocketAddr) -> (String, Received, Received, [f64; 3]) {
    let before = submit(a, BEAM_SPEC).await;
    let watched = submit(a, BEAM_SPEC).await;
    let after = submit(a, BEAM_SPEC).await;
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
    wait_finished(a, &after, Duration::from_secs(120)).await;
    let t = [
        wall_seconds(a, &before).await,
        wall_seconds(a, &watched).await,
        wall_seconds(a, &after).await,
    ];
    (watched, fast, slow, t)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn fast_and_slow_subscribers_get_everything_without_slowing_the_job() {
    let s = start(1, |_| {}).await;
    let a = s.addr;
    let (watched, fast, slow, mut t) = watched_between_unwatched(a).await;
    let view = wait_finished(a, &watched, Duration::from_secs(120)).await;
    assert_eq!(view["status"], "done");
    let frames = view["frames"].as_u64().unwrap();

    let csv = get(a, &format!("/api/jobs/{watched}/curves.csv"))
        .await
        .text();
    let (cols, rows) = parse_csv(&csv);
    let last = final_frame(a, &watched, frames).await;
    for (who, got) in [("fast", &fast), ("slow", &slow)] {
        assert_eq!(got.columns, cols, "{who}");
        let n = got.rows.len();
        assert!(
            same_rows(&got.rows, &rows),
            "{who}: {n} of {} rows",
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
    // A slow subscriber skips frames rather than queueing them (how many depends on the machine).
    eprintln!(
        "frames received: fast {}, slow {}, stored {frames}",
        fast.frames, slow.frames
    );

    // The watched job takes no longer than the unwatched ones around it, within the noise of a
    // shared machine; a noisy measurement is repeated (a real slow-down would repeat too).
    for attempt in 1.. {
        let unwatched = t[0].max(t[2]);
        eprintln!(
            "wall seconds: unwatched {:.3} and {:.3}, watched {:.3}",
            t[0], t[2], t[1]
        );
        if t[1] <= unwatched * 1.10 + 0.2 {
            break;
        }
        assert!(attempt < 3, "the watched job was slower: {t:?}");
        t = watched_between_unwatched(a).await.3;
    }

    // Joining the finished job replays it: every frame, the whole curve, the final frame.
    let replay = follow(a, &watched, Duration::ZERO).await;
    assert_eq!(replay.frames as u64, frames, "a replay sends every frame");
    assert!(same_rows(&replay.rows, &rows));
    assert_eq!(replay.frame.as_ref(), Some(&last));
    assert_eq!(replay.first_text.unwrap()["job"]["status"], "done");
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
