//! `GET /api/jobs/{id}/stream`: the websocket (contract: docs/stream.md).
//!
//! Each subscriber reads the job's files at its own pace, bounded by what the runner has
//! published. The runner never waits for a subscriber: a slow one simply finds a newer frame
//! the next time it can send and skips to it (a keyframe or a delta against what it last got),
//! so memory per subscriber is one snapshot, whatever the job's length.

use super::error::{ApiError, ApiResult};
use super::extract::{Id, JobId};
use super::jobs::JobView;
use crate::files::{read_log, FrameReader, JobFiles, KEYFRAME_EVERY};
use crate::jobs::Published;
use crate::store::{Heartbeat, JobRow, JobStatus};
use crate::AppState;
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::State;
use axum::response::Response;
use dlsm::frame::Snapshot;
use futures_util::stream::{SplitSink, SplitStream};
use futures_util::{SinkExt, StreamExt};
use serde_json::json;
use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::watch;
use tokio_util::sync::CancellationToken;

/// Where a job is not running in this process, its row is polled this often.
const POLL_EVERY: Duration = Duration::from_millis(250);
const STATUS_EVERY: Duration = Duration::from_millis(500);

/// Subscribers per job, to enforce the limit.
#[derive(Clone, Default)]
pub struct Subscribers(Arc<Mutex<HashMap<String, usize>>>);

pub struct SubscriberGuard {
    subs: Subscribers,
    id: String,
}

impl Subscribers {
    /// Subscribers connected now, over all jobs.
    pub fn count(&self) -> usize {
        self.0.lock().unwrap().values().sum()
    }

    fn join(&self, id: &str, max: usize) -> Option<SubscriberGuard> {
        let mut m = self.0.lock().unwrap();
        let n = m.entry(id.to_string()).or_insert(0);
        if *n >= max {
            return None;
        }
        *n += 1;
        Some(SubscriberGuard {
            subs: self.clone(),
            id: id.to_string(),
        })
    }
}

impl Drop for SubscriberGuard {
    fn drop(&mut self) {
        let mut m = self.subs.0.lock().unwrap();
        if let Some(n) = m.get_mut(&self.id) {
            *n -= 1;
            if *n == 0 {
                m.remove(&self.id);
            }
        }
    }
}

/// Live job stream: state first, then frames, curve points, crack events and status.
#[utoipa::path(get, path = "/api/jobs/{id}/stream", tag = "jobs", params(("id" = String, Path)),
    responses((status = 101, description = "Websocket; messages as in docs/stream.md"),
        (status = 404, body = super::error::ErrorBody),
        (status = 429, description = "Too many subscribers", body = super::error::ErrorBody)))]
pub async fn job_stream(
    State(state): State<AppState>,
    Id(id, _): JobId,
    ws: WebSocketUpgrade,
) -> ApiResult<Response> {
    let job = super::jobs::job_row(&state, &id).await?;
    super::jobs::one_run(&job, "stream")?;
    let max = state.config.limits.max_subscribers_per_job;
    let guard = state
        .subscribers
        .join(&id, max)
        .ok_or_else(|| ApiError::TooMany(format!("job {id} already has {max} subscribers")))?;
    let limits = state.config.limits;
    let ws = ws
        .max_message_size(limits.ws_max_message_bytes)
        .max_frame_size(limits.ws_max_message_bytes);
    Ok(ws.on_upgrade(move |socket| async move {
        let _guard = guard;
        let (sink, stream) = socket.split();
        let peer = Arc::new(Peer::default());
        let reader = tokio::spawn(read_peer(stream, peer.clone()));
        let mut out = Out {
            sink,
            send_timeout: limits.ws_send_timeout,
        };
        let r = Session::new(state, job, peer.clone()).run(&mut out).await;
        // Keep the socket a moment after the close frame: the client answers it with its own
        // (the reader sees it), and a socket closed with unread input (the rest of an
        // oversized message) is reset, which can make the client lose the close frame.
        let linger = Duration::from_secs(1);
        if peer.refusal.lock().unwrap().is_some() {
            tokio::time::sleep(linger).await;
        } else {
            let _ = tokio::time::timeout(linger, peer.gone.cancelled()).await;
        }
        reader.abort();
        if let Err(e) = r {
            tracing::debug!("stream ended: {e}");
        }
    }))
}

/// Close codes (RFC 6455) the server ends a stream with, besides the normal 1000.
pub const CLOSE_GOING_AWAY: u16 = 1001;
pub const CLOSE_POLICY: u16 = 1008;
pub const CLOSE_TOO_BIG: u16 = 1009;

/// What the client side of a stream has done: the stream needs nothing from it but its
/// answers to pings (or any message) and, at the end, its close.
#[derive(Default)]
struct Peer {
    last_heard: Mutex<Option<Instant>>,
    /// Set once the client closed, vanished or broke a limit.
    gone: CancellationToken,
    /// Why, when the server should say it in a close frame.
    refusal: Mutex<Option<(u16, String)>>,
}

/// Reads what the client sends: the socket must be read for its pongs and close to be seen,
/// and for the size limit to apply.
async fn read_peer(mut stream: SplitStream<WebSocket>, peer: Arc<Peer>) {
    while let Some(msg) = stream.next().await {
        match msg {
            Ok(Message::Close(_)) => break,
            Ok(_) => *peer.last_heard.lock().unwrap() = Some(Instant::now()),
            Err(e) => {
                let text = e.to_string();
                let code = if text.contains("too long") || text.contains("Space limit") {
                    CLOSE_TOO_BIG
                } else {
                    CLOSE_POLICY
                };
                *peer.refusal.lock().unwrap() = Some((code, text));
                break;
            }
        }
    }
    peer.gone.cancel();
}

/// The sending half; a client that does not take a message in `send_timeout` is dropped.
struct Out {
    sink: SplitSink<WebSocket, Message>,
    send_timeout: Duration,
}

impl Out {
    async fn send(&mut self, m: Message) -> SessionResult {
        match tokio::time::timeout(self.send_timeout, self.sink.send(m)).await {
            Ok(r) => r.map_err(|e| e.to_string()),
            Err(_) => Err(format!(
                "the client took no message for {} s",
                self.send_timeout.as_secs_f64()
            )),
        }
    }

    async fn close(&mut self, code: u16, reason: &str) {
        // The reason of a close frame is at most 123 bytes.
        let mut reason = reason.to_string();
        while reason.len() > 120 {
            reason.pop();
        }
        let frame = axum::extract::ws::CloseFrame {
            code,
            reason: reason.into(),
        };
        let _ = self.send(Message::Close(Some(frame))).await;
    }
}

struct Session {
    state: AppState,
    job: JobRow,
    files: JobFiles,
    live: Option<watch::Receiver<Published>>,
    /// Joined after the end: every frame in order, not only the newest.
    replay: bool,
    lattice_sent: bool,
    reader: Option<FrameReader>,
    sent_frame: Option<u64>,
    have: Option<Snapshot>,
    since_keyframe: u64,
    log_offset: u64,
    last_status: Option<(Instant, JobStatus, i64)>,
    peer: Arc<Peer>,
    started: Instant,
    last_ping: Instant,
}

type SessionResult = Result<(), String>;

impl Session {
    fn new(state: AppState, job: JobRow, peer: Arc<Peer>) -> Session {
        let files = JobFiles::new(&state.config.jobs_dir(), &job.id);
        let live = state.runner.live.subscribe(&job.id);
        Session {
            replay: job.status.is_finished(),
            state,
            job,
            files,
            live,
            lattice_sent: false,
            reader: None,
            sent_frame: None,
            have: None,
            since_keyframe: 0,
            log_offset: 0,
            last_status: None,
            peer,
            started: Instant::now(),
            last_ping: Instant::now(),
        }
    }

    /// Why the stream must end now, as a close frame (code, reason), if it must.
    fn must_close(&self) -> Option<(u16, String)> {
        if self.state.shutdown.is_cancelled() {
            return Some((CLOSE_GOING_AWAY, "the server is shutting down".into()));
        }
        if self.peer.gone.is_cancelled() {
            return Some(
                self.peer
                    .refusal
                    .lock()
                    .unwrap()
                    .clone()
                    .unwrap_or((1000, String::new())),
            );
        }
        let idle = self.state.config.limits.ws_idle_timeout;
        let heard = self.peer.last_heard.lock().unwrap().unwrap_or(self.started);
        if heard.elapsed() > idle {
            return Some((
                CLOSE_POLICY,
                format!("no answer to pings for {} s", idle.as_secs_f64()),
            ));
        }
        None
    }

    /// The job's published state: from this process's runner, else from the store.
    async fn published(&mut self) -> Result<Published, String> {
        if let Some(rx) = &self.live {
            let p = *rx.borrow();
            if !p.status.is_finished() {
                return Ok(p);
            }
        }
        let row = self
            .state
            .store
            .job(&self.job.id)
            .await
            .map_err(|e| e.to_string())?
            .ok_or("the job was removed")?;
        if self.live.is_none() && row.status == JobStatus::Running {
            // It may have started here since the subscriber joined.
            self.live = self.state.runner.live.subscribe(&row.id);
        }
        let p = Published {
            status: row.status,
            hb: Heartbeat {
                step: row.step.max(0) as u64,
                progress: row.progress,
                eta_s: row.eta_s,
                frames: row.frames.max(0) as u64,
                log_bytes: row.log_bytes.max(0) as u64,
            },
        };
        self.job = row;
        Ok(p)
    }

    async fn wait_for_change(&mut self) {
        let shutdown = self.state.shutdown.clone();
        let gone = self.peer.gone.clone();
        let wait = async {
            match &mut self.live {
                Some(rx) => {
                    let changed = tokio::time::timeout(Duration::from_secs(1), rx.changed()).await;
                    if let Ok(Err(_)) = changed {
                        // The job ended here: from now on the store is the source.
                        self.live = None;
                    }
                }
                None => tokio::time::sleep(POLL_EVERY).await,
            }
        };
        tokio::select! {
            _ = wait => {}
            _ = shutdown.cancelled() => {}
            _ = gone.cancelled() => {}
        }
    }

    async fn run(mut self, socket: &mut Out) -> SessionResult {
        let view = JobView::from(&self.job);
        send_text(socket, json!({"type": "state", "job": view})).await?;
        loop {
            if let Some((code, reason)) = self.must_close() {
                socket.close(code, &reason).await;
                return Ok(());
            }
            let ping_every = self.state.config.limits.ws_idle_timeout / 3;
            if self.last_ping.elapsed() >= ping_every {
                self.last_ping = Instant::now();
                socket.send(Message::Ping(Default::default())).await?;
            }
            let p = self.published().await?;
            let mut sent_any = false;
            if p.hb.frames > 0 {
                sent_any |= self.send_log(socket, p.hb.log_bytes).await?;
                sent_any |= self.send_frame(socket, &p).await?;
            }
            self.send_status(socket, &p, false).await?;
            let all_sent = self.log_offset >= p.hb.log_bytes
                && (p.hb.frames == 0 || self.sent_frame == Some(p.hb.frames - 1));
            if p.status.is_finished() && all_sent {
                self.send_status(socket, &p, true).await?;
                let _ = socket.send(Message::Close(None)).await;
                return Ok(());
            }
            if !sent_any {
                self.wait_for_change().await;
            }
        }
    }

    async fn send_log(&mut self, socket: &mut Out, published: u64) -> Result<bool, String> {
        if self.log_offset >= published {
            return Ok(false);
        }
        let (lines, next) = read_log(&self.files, self.log_offset, published)
            .map_err(|e| format!("reading the log: {e}"))?;
        self.log_offset = next;
        for line in lines {
            socket.send(Message::Text(line.into())).await?;
        }
        Ok(true)
    }

    async fn send_frame(&mut self, socket: &mut Out, p: &Published) -> Result<bool, String> {
        let newest = p.hb.frames - 1;
        let target = match self.sent_frame {
            Some(s) if s >= newest => return Ok(false),
            Some(s) if self.replay => s + 1,
            None if self.replay => 0,
            _ => newest,
        };
        if !self.lattice_sent {
            let lattice = tokio::fs::read(self.files.lattice())
                .await
                .map_err(|e| format!("reading the lattice: {e}"))?;
            socket.send(Message::Binary(lattice.into())).await?;
            self.lattice_sent = true;
        }
        let reader = match self.reader.take() {
            Some(r) => r,
            None => FrameReader::open(&self.files).map_err(|e| e.to_string())?,
        };
        let have = self.have.take();
        let next_in_order = self.sent_frame.map(|s| s + 1) == Some(target);
        let keyframe_due = have.is_none() || self.since_keyframe + 1 >= KEYFRAME_EVERY;
        // File reads and decoding off the async threads.
        let (reader, snap, bytes, is_key) = tokio::task::spawn_blocking(move || {
            let mut reader = reader;
            let r = (|| -> std::io::Result<(Snapshot, Vec<u8>, bool)> {
                if next_in_order {
                    let (kind, raw) = reader.raw(target)?;
                    let snap = dlsm::frame::decode(&raw, have.as_ref()).map_err(|e| {
                        std::io::Error::new(std::io::ErrorKind::InvalidData, e.to_string())
                    })?;
                    let is_key = kind == dlsm::frame::KIND_KEYFRAME;
                    // Stored bytes apply to exactly what this subscriber has.
                    if is_key || !keyframe_due {
                        return Ok((snap, raw, is_key));
                    }
                    let key = snap.encode_keyframe();
                    return Ok((snap, key, true));
                }
                let snap = reader.snapshot(target)?;
                let (bytes, is_key) = match (&have, keyframe_due) {
                    (Some(base), false) => (snap.encode_delta(base), false),
                    _ => (snap.encode_keyframe(), true),
                };
                Ok((snap, bytes, is_key))
            })();
            r.map(|(s, b, k)| (reader, s, b, k))
        })
        .await
        .map_err(|e| e.to_string())?
        .map_err(|e| format!("reading frame {target}: {e}"))?;
        self.reader = Some(reader);
        socket.send(Message::Binary(bytes.into())).await?;
        self.since_keyframe = if is_key { 0 } else { self.since_keyframe + 1 };
        self.have = Some(snap);
        self.sent_frame = Some(target);
        Ok(true)
    }

    async fn send_status(&mut self, socket: &mut Out, p: &Published, last: bool) -> SessionResult {
        let due = match self.last_status {
            None => true,
            Some((at, status, step)) => {
                status != p.status
                    || (step != p.hb.step as i64 && at.elapsed() >= STATUS_EVERY)
                    || last
            }
        };
        if !due {
            return Ok(());
        }
        self.last_status = Some((Instant::now(), p.status, p.hb.step as i64));
        let mut msg = json!({
            "type": "status",
            "status": p.status,
            "progress": if p.status == JobStatus::Done { 1.0 } else { p.hb.progress },
            "step": p.hb.step,
            "eta_s": p.hb.eta_s,
            "frames": p.hb.frames,
        });
        if last {
            msg["final"] = json!(true);
            msg["error"] = json!(self.job.error);
        }
        send_text(socket, msg).await
    }
}

async fn send_text(socket: &mut Out, v: serde_json::Value) -> SessionResult {
    socket.send(Message::Text(v.to_string().into())).await
}
