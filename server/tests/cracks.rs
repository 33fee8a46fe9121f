//! A lining's crack events reach websocket subscribers as `crack` messages, the same as the
//! summary's `crack_sequence`.

mod common;

use common::*;
use futures_util::StreamExt;
use serde_json::Value;
use std::time::Duration;
use tokio_tungstenite::tungstenite::Message;

/// The lining test at D = 100 mm: ~600 particles, ~10 s.
const LINING_SPEC: &str = r#"{"scenario": {"kind": "lining_test"}, "material": {"grade": "C60"},
  "particle_size_mm": 100}"#;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn crack_events_are_streamed() {
    let s = start(1, |_| {}).await;
    let a = s.addr;
    let id = submit(a, LINING_SPEC).await;
    let (mut ws, _) = tokio_tungstenite::connect_async(format!("ws://{a}/api/jobs/{id}/stream"))
        .await
        .unwrap();
    let mut cracks = Vec::new();
    while let Some(m) = tokio::time::timeout(Duration::from_secs(180), ws.next())
        .await
        .expect("the stream stalls")
    {
        match m.unwrap() {
            Message::Text(t) => {
                let mut v: Value = serde_json::from_str(&t).unwrap();
                if v["type"] == "crack" {
                    v.as_object_mut().unwrap().remove("type");
                    cracks.push(v);
                }
            }
            Message::Close(_) => break,
            _ => {}
        }
    }
    let view = wait_finished(a, &id, Duration::from_secs(30)).await;
    assert_eq!(view["status"], "done", "{view}");
    let summary = get(a, &format!("/api/jobs/{id}/summary")).await.json();
    let sequence = summary["crack_sequence"]
        .as_array()
        .expect("a crack sequence");
    assert!(!sequence.is_empty(), "the lining cracked");
    assert_eq!(&cracks, sequence);
}
