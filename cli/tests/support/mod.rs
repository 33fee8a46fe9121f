//! Helpers for the fault and load tests: the real `dlsm serve` process, a blocking HTTP/1.1
//! client and a blocking websocket reader (loopback only), the server's memory.
#![allow(dead_code)]

use serde_json::Value;
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// A `dlsm serve` child process, killed when dropped however the test ends.
pub struct Serve {
    pub child: Child,
    pub addr: SocketAddr,
    /// Everything it wrote to stderr so far.
    pub log: Arc<Mutex<Vec<String>>>,
}

impl Serve {
    /// Start `dlsm serve` on a free loopback port (it binds port 0 and says which it got).
    pub fn start(data: &Path, extra: &[&str]) -> Serve {
        Self::start_with(data, extra, None)
    }

    /// With a shell prefix (e.g. `ulimit -f 64;`) run by `bash -c` before `exec dlsm`.
    pub fn start_with(data: &Path, extra: &[&str], shell_prefix: Option<&str>) -> Serve {
        let bin = env!("CARGO_BIN_EXE_dlsm");
        let mut args: Vec<String> = vec![
            "serve".into(),
            "--addr".into(),
            "127.0.0.1:0".into(),
            "--data-dir".into(),
            data.display().to_string(),
            "--web-dir".into(),
            data.join("web").display().to_string(),
        ];
        args.extend(extra.iter().map(|s| s.to_string()));
        let mut cmd = match shell_prefix {
            None => {
                let mut c = Command::new(bin);
                c.args(&args);
                c
            }
            Some(prefix) => {
                let quoted: Vec<String> = args.iter().map(|a| format!("'{a}'")).collect();
                let mut c = Command::new("bash");
                c.arg("-c")
                    .arg(format!("{prefix} exec '{bin}' {}", quoted.join(" ")));
                c
            }
        };
        let mut child = cmd
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start dlsm serve");
        let stderr = child.stderr.take().unwrap();
        let log = Arc::new(Mutex::new(Vec::new()));
        let (tx, rx) = mpsc::channel();
        {
            let log = log.clone();
            std::thread::spawn(move || {
                for line in BufReader::new(stderr).lines() {
                    let Ok(line) = line else { break };
                    if let Some(rest) = line.split("listening on http://").nth(1) {
                        let addr = rest.split_whitespace().next().unwrap_or_default();
                        let _ = tx.send(addr.parse::<SocketAddr>().unwrap());
                    }
                    log.lock().unwrap().push(line);
                }
            });
        }
        let addr = match rx.recv_timeout(Duration::from_secs(60)) {
            Ok(a) => a,
            Err(_) => {
                let _ = child.kill();
                panic!(
                    "dlsm serve did not start: {:?}",
                    log.lock().unwrap().join("\n")
                );
            }
        };
        Serve { child, addr, log }
    }

    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// SIGKILL: no chance to clean up.
    pub fn kill(mut self) {
        self.child.kill().unwrap();
        self.child.wait().unwrap();
    }

    /// SIGTERM, then wait for the exit (bounded); returns the exit status' success.
    pub fn terminate(mut self, timeout: Duration) -> bool {
        let ok = Command::new("kill")
            .args(["-TERM", &self.pid().to_string()])
            .status()
            .unwrap()
            .success();
        assert!(ok, "kill -TERM");
        let t0 = Instant::now();
        loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                return s.success();
            }
            assert!(
                t0.elapsed() < timeout,
                "dlsm serve did not stop within {timeout:?} of SIGTERM"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    pub fn log_text(&self) -> String {
        self.log.lock().unwrap().join("\n")
    }

    /// Resident memory (VmRSS) of the process, in KiB.
    pub fn rss_kib(&self) -> u64 {
        rss_kib(self.pid())
    }
}

impl Drop for Serve {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

pub fn rss_kib(pid: u32) -> u64 {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    s.lines()
        .find(|l| l.starts_with("VmRSS:"))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|n| n.parse().ok())
        .unwrap_or(0)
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
                "{}: not JSON ({e}): {:?}",
                self.status,
                String::from_utf8_lossy(&self.body[..self.body.len().min(300)])
            )
        })
    }
    pub fn text(&self) -> String {
        String::from_utf8_lossy(&self.body).into_owned()
    }
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(k, _)| k.eq_ignore_ascii_case(name))
            .map(|(_, v)| v.as_str())
    }
}

/// One request over a fresh connection; `Err` when the server is not there (killed).
pub fn try_http(
    addr: SocketAddr,
    method: &str,
    path: &str,
    body: Option<&str>,
) -> std::io::Result<Answer> {
    let mut s = TcpStream::connect_timeout(&addr, Duration::from_secs(10))?;
    s.set_read_timeout(Some(Duration::from_secs(60)))?;
    s.set_nodelay(true)?;
    let body = body.unwrap_or("");
    let head = format!(
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\
         Content-Type: application/json\r\nContent-Length: {}\r\n\r\n{body}",
        body.len()
    );
    s.write_all(head.as_bytes())?;
    let mut raw = Vec::new();
    s.read_to_end(&mut raw)?;
    parse(&raw).ok_or_else(|| std::io::Error::other("no HTTP answer"))
}

pub fn http(addr: SocketAddr, method: &str, path: &str, body: Option<&str>) -> Answer {
    try_http(addr, method, path, body).unwrap_or_else(|e| panic!("{method} {path} on {addr}: {e}"))
}

fn parse(raw: &[u8]) -> Option<Answer> {
    let end = raw.windows(4).position(|w| w == b"\r\n\r\n")?;
    let head = String::from_utf8_lossy(&raw[..end]).to_string();
    let mut lines = head.split("\r\n");
    let status: u16 = lines.next()?.split(' ').nth(1)?.parse().ok()?;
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
            let nl = at + body[at..].windows(2).position(|w| w == b"\r\n")?;
            let n =
                usize::from_str_radix(std::str::from_utf8(&body[at..nl]).ok()?.trim(), 16).ok()?;
            if n == 0 {
                break;
            }
            out.extend_from_slice(&body[nl + 2..nl + 2 + n]);
            at = nl + 2 + n + 2;
        }
        body = out;
    }
    Some(Answer {
        status,
        headers,
        body,
    })
}

pub fn get(addr: SocketAddr, path: &str) -> Answer {
    http(addr, "GET", path, None)
}

pub fn submit(addr: SocketAddr, spec: &str) -> String {
    let a = http(addr, "POST", "/api/jobs", Some(spec));
    assert_eq!(a.status, 201, "{}", a.text());
    a.json()["id"].as_str().unwrap().to_string()
}

/// Poll a job until it has ended; returns its view.
pub fn wait_finished(addr: SocketAddr, id: &str, timeout: Duration) -> Value {
    let t0 = Instant::now();
    loop {
        let a = get(addr, &format!("/api/jobs/{id}"));
        if a.status == 200 {
            let v = a.json();
            if matches!(v["status"].as_str(), Some("done" | "failed" | "cancelled")) {
                return v;
            }
        }
        assert!(
            t0.elapsed() < timeout,
            "job {id} did not end in {timeout:?}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Poll until `f` holds (bounded).
pub fn wait_until(what: &str, timeout: Duration, mut f: impl FnMut() -> bool) {
    let t0 = Instant::now();
    while !f() {
        assert!(t0.elapsed() < timeout, "{what}: not within {timeout:?}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Summaries are equal but for the wall clock.
pub fn without_wall_clock(mut v: Value) -> Value {
    v.as_object_mut().unwrap().remove("wall_seconds");
    v
}

/// A blocking websocket client that only reads (and answers pings), as the web page does.
pub struct Ws {
    s: TcpStream,
    buf: Vec<u8>,
}

pub struct Frame {
    pub opcode: u8,
    pub payload: Vec<u8>,
}

impl Frame {
    /// `(code, reason)` of a close frame.
    pub fn close(&self) -> Option<(u16, String)> {
        (self.opcode == 8).then(|| {
            if self.payload.len() < 2 {
                (1005, String::new())
            } else {
                (
                    u16::from_be_bytes([self.payload[0], self.payload[1]]),
                    String::from_utf8_lossy(&self.payload[2..]).into_owned(),
                )
            }
        })
    }
}

impl Ws {
    pub fn connect(addr: SocketAddr, path: &str) -> std::io::Result<Ws> {
        let mut s = TcpStream::connect_timeout(&addr, Duration::from_secs(10))?;
        s.set_read_timeout(Some(Duration::from_secs(60)))?;
        let req = format!(
            "GET {path} HTTP/1.1\r\nHost: {addr}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\
             Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n"
        );
        s.write_all(req.as_bytes())?;
        let mut buf = Vec::new();
        let mut chunk = [0u8; 4096];
        let end = loop {
            if let Some(p) = buf.windows(4).position(|w| w == b"\r\n\r\n") {
                break p;
            }
            let n = s.read(&mut chunk)?;
            if n == 0 {
                return Err(std::io::Error::other("closed before the handshake"));
            }
            buf.extend_from_slice(&chunk[..n]);
        };
        let head = String::from_utf8_lossy(&buf[..end]).to_string();
        if !head.starts_with("HTTP/1.1 101") {
            return Err(std::io::Error::other(format!("no upgrade: {head}")));
        }
        buf.drain(..end + 4);
        Ok(Ws { s, buf })
    }

    fn fill(&mut self, n: usize) -> std::io::Result<()> {
        let mut chunk = [0u8; 16384];
        while self.buf.len() < n {
            let k = self.s.read(&mut chunk)?;
            if k == 0 {
                return Err(std::io::ErrorKind::UnexpectedEof.into());
            }
            self.buf.extend_from_slice(&chunk[..k]);
        }
        Ok(())
    }

    /// The next frame; pings are answered on the way.
    pub fn next(&mut self) -> std::io::Result<Frame> {
        loop {
            self.fill(2)?;
            let opcode = self.buf[0] & 0x0f;
            let mut len = (self.buf[1] & 0x7f) as usize;
            let mut at = 2;
            if len == 126 {
                self.fill(4)?;
                len = u16::from_be_bytes([self.buf[2], self.buf[3]]) as usize;
                at = 4;
            } else if len == 127 {
                self.fill(10)?;
                len = u64::from_be_bytes(self.buf[2..10].try_into().unwrap()) as usize;
                at = 10;
            }
            self.fill(at + len)?;
            let payload = self.buf[at..at + len].to_vec();
            self.buf.drain(..at + len);
            if opcode == 9 {
                self.send(10, &payload)?;
                continue;
            }
            return Ok(Frame { opcode, payload });
        }
    }

    /// A masked frame from the client.
    pub fn send(&mut self, opcode: u8, payload: &[u8]) -> std::io::Result<()> {
        assert!(payload.len() < 126);
        let mask = [0x12u8, 0x34, 0x56, 0x78];
        let mut f = vec![0x80 | opcode, 0x80 | payload.len() as u8];
        f.extend_from_slice(&mask);
        f.extend(payload.iter().enumerate().map(|(i, b)| b ^ mask[i % 4]));
        self.s.write_all(&f)
    }
}
