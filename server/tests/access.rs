//! Access: the token for writes (and reads with `private_reads`), static files kept inside
//! `web/`, security headers, unguessable job ids. Every server here listens on loopback; the
//! token is forced on through the config, as `dlsm serve` does for other addresses.

mod common;

use common::*;
use dlsm_server::Config;
use std::net::SocketAddr;

const TOKEN: &str = "correct-horse-battery-staple";

fn bearer(t: &str) -> String {
    format!("Bearer {t}")
}

async fn with_token(
    addr: SocketAddr,
    method: &str,
    path: &str,
    body: Option<&str>,
    token: Option<&str>,
) -> Answer {
    let auth = token.map(bearer);
    let headers: Vec<(&str, &str)> = auth
        .as_deref()
        .map(|a| vec![("Authorization", a)])
        .unwrap_or_default();
    http_with(addr, method, path, body.map(str::as_bytes), &headers).await
}

fn assert_401(a: &Answer, what: &str) {
    assert_eq!(
        a.status,
        401,
        "{what}: {}",
        String::from_utf8_lossy(&a.body)
    );
    assert!(
        a.json()["error"].as_str().is_some_and(|e| !e.is_empty()),
        "{what}: a JSON error"
    );
}

async fn total_jobs(addr: SocketAddr) -> i64 {
    let a = with_token(addr, "GET", "/api/jobs", None, Some(TOKEN)).await;
    assert_eq!(a.status, 200, "{}", a.text());
    a.json()["total"].as_i64().unwrap()
}

fn guarded(c: &mut Config, private_reads: bool) {
    c.require_token = true;
    c.token = Some(TOKEN.into());
    c.private_reads = private_reads;
}

#[tokio::test]
async fn loopback_needs_no_token() {
    let s = start(0, |_| {}).await;
    let id = submit(s.addr, UNIAXIAL_SPEC).await;
    let a = http(s.addr, "DELETE", &format!("/api/jobs/{id}"), None).await;
    assert_eq!(a.status, 200, "{}", a.text());
    assert_eq!(a.json()["status"], "cancelled");
}

#[test]
fn a_non_loopback_address_needs_a_token() {
    let lo: SocketAddr = "127.0.0.1:8080".parse().unwrap();
    let lo6: SocketAddr = "[::1]:8080".parse().unwrap();
    let any: SocketAddr = "0.0.0.0:8080".parse().unwrap();
    let lan: SocketAddr = "192.168.1.10:8080".parse().unwrap();

    for addr in [lo, lo6] {
        let mut c = Config::new("data");
        c.secure_for(addr).unwrap();
        assert!(!c.require_token, "{addr}: no set-up on loopback");
    }
    for addr in [any, lan] {
        let mut c = Config::new("data");
        let e = c.secure_for(addr).unwrap_err();
        assert!(e.contains("token") && e.contains("DLSM_TOKEN"), "{e}");
        let mut c = Config::new("data");
        c.token = Some("  ".into());
        assert!(c.secure_for(addr).is_err(), "a blank token is no token");
        let mut c = Config::new("data");
        c.token = Some(TOKEN.into());
        c.secure_for(addr).unwrap();
        assert!(c.require_token);
    }
    // A token given on loopback is used; private reads need one.
    let mut c = Config::new("data");
    c.token = Some(TOKEN.into());
    c.secure_for(lo).unwrap();
    assert!(c.require_token);
    let mut c = Config::new("data");
    c.private_reads = true;
    assert!(c.secure_for(lo).is_err());
}

#[tokio::test]
async fn a_missing_or_wrong_token_gets_401_and_changes_nothing() {
    let s = start(0, |c| guarded(c, false)).await;
    let sweep =
        format!(r#"{{"spec": {UNIAXIAL_SPEC}, "vary": {{"material.grade": ["C20", "C40"]}}}}"#);
    let wrong = [
        None,
        Some("wrong"),
        Some(""),
        Some("correct-horse-battery-stapl"),
        Some("correct-horse-battery-staplee"),
    ];
    for token in wrong {
        let a = with_token(s.addr, "POST", "/api/jobs", Some(UNIAXIAL_SPEC), token).await;
        assert_401(&a, &format!("POST /api/jobs with {token:?}"));
        let a = with_token(s.addr, "POST", "/api/sweeps", Some(&sweep), token).await;
        assert_401(&a, &format!("POST /api/sweeps with {token:?}"));
    }
    // Another scheme is no token.
    let basic = [("Authorization", "Basic Y29ycmVjdDpob3JzZQ==")];
    let a = http_with(
        s.addr,
        "POST",
        "/api/jobs",
        Some(UNIAXIAL_SPEC.as_bytes()),
        &basic,
    )
    .await;
    assert_401(&a, "Basic auth");
    assert_eq!(a.header("www-authenticate"), Some("Bearer realm=\"dlsm\""));
    assert_eq!(total_jobs(s.addr).await, 0, "no job was created");

    // Reads and the calculator stay open.
    assert_eq!(get(s.addr, "/api/jobs").await.status, 200);
    assert_eq!(post_json(s.addr, "/api/params", "{}").await.status, 200);

    // The right token creates.
    let a = with_token(
        s.addr,
        "POST",
        "/api/jobs",
        Some(UNIAXIAL_SPEC),
        Some(TOKEN),
    )
    .await;
    assert_eq!(a.status, 201, "{}", a.text());
    let id = a.json()["id"].as_str().unwrap().to_string();
    let a = with_token(s.addr, "POST", "/api/sweeps", Some(&sweep), Some(TOKEN)).await;
    assert_eq!(a.status, 201, "{}", a.text());
    assert_eq!(total_jobs(s.addr).await, 3);

    // Cancelling needs it too.
    let path = format!("/api/jobs/{id}");
    for token in wrong {
        let a = with_token(s.addr, "DELETE", &path, None, token).await;
        assert_401(&a, &format!("DELETE with {token:?}"));
    }
    assert_eq!(get(s.addr, &path).await.json()["status"], "queued");
    let a = with_token(s.addr, "DELETE", &path, None, Some(TOKEN)).await;
    assert_eq!(a.status, 200, "{}", a.text());
    assert_eq!(get(s.addr, &path).await.json()["status"], "cancelled");
}

#[tokio::test]
async fn private_reads_gate_gets() {
    let s = start(0, |c| guarded(c, true)).await;
    let a = with_token(
        s.addr,
        "POST",
        "/api/jobs",
        Some(UNIAXIAL_SPEC),
        Some(TOKEN),
    )
    .await;
    assert_eq!(a.status, 201, "{}", a.text());
    let id = a.json()["id"].as_str().unwrap().to_string();
    for path in [
        "/api/jobs".to_string(),
        format!("/api/jobs/{id}"),
        format!("/api/jobs/{id}/summary"),
        format!("/api/jobs/{id}/stream"),
        "/api/presets".to_string(),
        "/api/openapi.json".to_string(),
        "/api/nothing-here".to_string(),
    ] {
        for token in [None, Some("wrong")] {
            let a = with_token(s.addr, "GET", &path, None, token).await;
            assert_401(&a, &format!("GET {path} with {token:?}"));
        }
    }
    let a = with_token(s.addr, "GET", "/api/jobs", None, Some(TOKEN)).await;
    assert_eq!(a.status, 200);
    assert_eq!(a.json()["total"], 1);
    let a = with_token(s.addr, "GET", &format!("/api/jobs/{id}"), None, Some(TOKEN)).await;
    assert_eq!(a.status, 200);
    // The liveness probe stays open.
    assert_eq!(get(s.addr, "/api/health").await.status, 200);
}

const SECRET: &str = "SECRET-OUTSIDE-WEB-7f3a";

#[tokio::test]
async fn no_path_outside_web_can_be_read() {
    let s = start(0, |_| {}).await;
    let web = s.dir.path().join("web");
    std::fs::create_dir_all(&web).unwrap();
    std::fs::write(
        web.join("index.html"),
        "<!doctype html><title>DLSM page</title>",
    )
    .unwrap();
    std::fs::write(s.dir.path().join("Cargo.toml"), SECRET).unwrap();

    let page = get(s.addr, "/").await;
    assert_eq!(page.status, 200);
    assert!(page.text().contains("DLSM page"));

    for path in [
        "/../Cargo.toml",
        "/%2e%2e/Cargo.toml",
        "/%2E%2E/Cargo.toml",
        "/..%2fCargo.toml",
        "/..%5cCargo.toml",
        "/web/../../Cargo.toml",
        "/./../Cargo.toml",
        "//etc/passwd",
        "/%2fetc%2fpasswd",
        "/../../../../../../etc/passwd",
        "/%2e%2e/%2e%2e/%2e%2e/%2e%2e/%2e%2e/etc/passwd",
    ] {
        let a = get(s.addr, path).await;
        let body = String::from_utf8_lossy(&a.body);
        assert!(
            !body.contains(SECRET) && !body.contains("root:"),
            "{path} read a file outside web/ ({})",
            a.status
        );
        assert_ne!(a.status, 200, "{path}: {body}");
    }
}

#[tokio::test]
async fn security_headers_on_the_page_and_the_api() {
    let s = start(0, |c| guarded(c, false)).await;
    let web = s.dir.path().join("web");
    std::fs::create_dir_all(&web).unwrap();
    std::fs::write(web.join("index.html"), "<!doctype html><title>DLSM</title>").unwrap();

    let answers = [
        ("/", get(s.addr, "/").await),
        ("/api/health", get(s.addr, "/api/health").await),
        ("/api/nothing", get(s.addr, "/api/nothing").await),
        ("/missing.js", get(s.addr, "/missing.js").await),
        ("401", post_json(s.addr, "/api/jobs", UNIAXIAL_SPEC).await),
    ];
    assert_eq!(answers[0].1.status, 200);
    assert_eq!(answers[1].1.status, 200);
    assert_eq!(answers[4].1.status, 401);
    for (what, a) in &answers {
        let csp = a
            .header("content-security-policy")
            .unwrap_or_else(|| panic!("{what}: no CSP"));
        for part in [
            "default-src 'self'",
            "script-src 'self' 'wasm-unsafe-eval'",
            "worker-src 'self' blob:",
            "connect-src 'self' ws: wss:",
            "style-src 'self' 'unsafe-inline'",
            "frame-ancestors 'none'",
        ] {
            assert!(csp.contains(part), "{what}: CSP {csp:?} lacks {part:?}");
        }
        assert_eq!(
            a.header("x-content-type-options"),
            Some("nosniff"),
            "{what}"
        );
        assert_eq!(a.header("x-frame-options"), Some("DENY"), "{what}");
        assert_eq!(a.header("referrer-policy"), Some("no-referrer"), "{what}");
        // CORS stays closed: no layer answers for other origins.
        assert_eq!(a.header("access-control-allow-origin"), None, "{what}");
    }
    let preflight = http_with(
        s.addr,
        "OPTIONS",
        "/api/jobs",
        None,
        &[
            ("Origin", "https://evil.example"),
            ("Access-Control-Request-Method", "POST"),
        ],
    )
    .await;
    assert_eq!(preflight.header("access-control-allow-origin"), None);
}

#[tokio::test]
async fn job_ids_are_random() {
    let s = start(0, |_| {}).await;
    let mut ids = Vec::new();
    for _ in 0..3 {
        let id = submit(s.addr, UNIAXIAL_SPEC).await;
        let u = uuid::Uuid::parse_str(&id).unwrap();
        assert_eq!(u.get_version_num(), 4, "{id}: a random (v4) UUID");
        ids.push(u.as_u128());
    }
    for (i, a) in ids.iter().enumerate() {
        for b in &ids[i + 1..] {
            // Two random 122-bit ids this close would happen once in 2^58.
            assert!(
                a.abs_diff(*b) > 1u128 << 64,
                "{a:x} and {b:x} look sequential"
            );
        }
    }
}
