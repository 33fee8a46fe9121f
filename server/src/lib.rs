//! # dlsm-server — the DLSM Lab job server
//!
//! REST jobs over the core's JSON spec, a job store (SQLite in WAL mode by default, PostgreSQL
//! for scale-out), runners on their own OS threads, live websocket streams of frames and curves,
//! parameter sweeps, and the web UI served from `web/`. `dlsm serve` and `dlsm worker` start it.
//!
//! - [`store`]: jobs and sweeps in the database, leases for runners;
//! - [`jobs`]: the runner that claims and runs jobs, the lease loop, runs and calibrations;
//! - [`files`]: a job's frames and message log on disk; [`vtk`]: their ParaView export;
//! - [`http`]: the handlers, extractors, error type, access control and websocket stream;
//! - [`config`], [`listen`]: the server's settings and its HTTP/1 listener.
//!
//! The modules depend one way: `http` → `jobs` → `store`, `files`; none reaches back.

pub mod config;
pub mod files;
pub mod http;
pub mod jobs;
pub mod listen;
pub mod store;
pub mod vtk;

pub use config::{Config, JobLimits};

use axum::extract::DefaultBodyLimit;
use axum::routing::any;
use axum::{Extension, Json, Router};
use http::{access, calibrations, error, jobs as api, reference, stream, sweeps};
use jobs::Runner;
use std::net::SocketAddr;
use std::sync::Arc;
use store::{Backend, Store};
use stream::Subscribers;
use tokio_util::sync::CancellationToken;
use tower_http::services::ServeDir;
use utoipa::OpenApi;
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

/// What every handler gets: passed explicitly, no globals.
#[derive(Clone)]
pub struct AppState {
    pub store: Store,
    pub config: Arc<Config>,
    pub runner: Runner,
    pub subscribers: Subscribers,
    /// Cancelled when a graceful shutdown begins: new work is refused (503) and websocket
    /// streams close with a close frame.
    pub shutdown: CancellationToken,
}

#[derive(OpenApi)]
#[openapi(
    info(
        title = "DLSM Lab job server",
        description = "Crack propagation jobs (distinct lattice spring model): submit specs, \
            follow them live over a websocket (docs/stream.md), fetch results."
    ),
    tags(
        (name = "jobs"), (name = "results"), (name = "sweeps"), (name = "calibrations"),
        (name = "reference")
    )
)]
struct ApiDoc;

type OpenApiDoc = Arc<utoipa::openapi::OpenApi>;

/// The OpenAPI document of this API, generated from the handlers.
#[utoipa::path(get, path = "/api/openapi.json", tag = "reference",
    responses((status = 200, description = "OpenAPI 3.1 document", body = Object)))]
async fn openapi_json(Extension(doc): Extension<OpenApiDoc>) -> Json<utoipa::openapi::OpenApi> {
    Json(doc.as_ref().clone())
}

/// The API router and its OpenAPI document, from the same route list.
pub fn api_router() -> (Router<AppState>, utoipa::openapi::OpenApi) {
    OpenApiRouter::with_openapi(ApiDoc::openapi())
        .routes(routes!(api::create_job, api::list_jobs))
        .routes(routes!(api::get_job, api::cancel_job))
        .routes(routes!(api::job_summary))
        .routes(routes!(api::job_curves))
        .routes(routes!(api::job_frame))
        .routes(routes!(api::job_vtk))
        .routes(routes!(stream::job_stream))
        .routes(routes!(sweeps::create_sweep))
        .routes(routes!(sweeps::get_sweep))
        .routes(routes!(
            calibrations::create_calibration,
            calibrations::list_calibrations
        ))
        .routes(routes!(
            calibrations::get_calibration,
            calibrations::cancel_calibration
        ))
        .routes(routes!(reference::presets))
        .routes(routes!(reference::params))
        .routes(routes!(reference::health))
        .routes(routes!(openapi_json))
        .split_for_parts()
}

/// The whole application: `/api`, and the web UI at `/`.
pub fn app(state: AppState) -> Router {
    let (api, doc) = api_router();
    let web = ServeDir::new(&state.config.web_dir);
    let body_limit = state.config.limits.max_body_bytes;
    let router = api
        .route("/api/{*rest}", any(reference::api_not_found))
        .route("/api", any(reference::api_not_found))
        .layer(Extension(Arc::new(doc)))
        .layer(DefaultBodyLimit::max(body_limit))
        .fallback_service(web)
        .layer(axum::middleware::from_fn_with_state(
            state.clone(),
            access::check_token,
        ))
        .layer(axum::middleware::from_fn_with_state(
            state.clone(),
            time_limit,
        ))
        .with_state(state);
    access::security_headers(router)
}

/// Every request is answered within `request_timeout` (a slow body or a stuck store included):
/// 503 with `Retry-After` past it. An upgraded websocket is not a request any more.
async fn time_limit(
    axum::extract::State(state): axum::extract::State<AppState>,
    req: axum::extract::Request,
    next: axum::middleware::Next,
) -> axum::response::Response {
    use axum::response::IntoResponse;
    let limit = state.config.limits.request_timeout;
    match tokio::time::timeout(limit, next.run(req)).await {
        Ok(r) => r,
        Err(_) => error::ApiError::Unavailable(format!(
            "the request was not answered within the server's limit of {} s (a body sent too \
             slowly, or the server is overloaded)",
            limit.as_secs_f64()
        ))
        .into_response(),
    }
}

/// Open the store and make the state; runs nothing yet.
pub async fn open(config: Config) -> Result<AppState, sqlx::Error> {
    let store = Store::open(config.db_url.as_deref(), &config.data_dir).await?;
    std::fs::create_dir_all(config.jobs_dir()).map_err(sqlx::Error::Io)?;
    let config = Arc::new(config);
    let runner = Runner::new(store.clone(), config.clone());
    Ok(AppState {
        store,
        config,
        runner,
        subscribers: Subscribers::default(),
        shutdown: CancellationToken::new(),
    })
}

/// Recover after a restart and start running jobs in the background.
pub async fn start_runner(state: &AppState) -> Result<(), sqlx::Error> {
    if state.store.backend == Backend::Sqlite {
        // Only this process uses the SQLite store: whatever was running died with the last one.
        let n = state.store.requeue_orphans().await?;
        if n > 0 {
            tracing::info!("{n} interrupted jobs queued again");
        }
    }
    if state.config.max_running_jobs > 0 {
        tokio::spawn(state.runner.clone().dispatch());
    }
    Ok(())
}

/// `dlsm serve`: the API, the web UI and (unless `max_running_jobs` is 0) a runner.
/// Off loopback it refuses to start without a token ([`Config::secure_for`]).
pub async fn serve(mut config: Config, addr: SocketAddr) -> Result<(), Box<dyn std::error::Error>> {
    config.secure_for(addr)?;
    let state = open(config).await?;
    start_runner(&state).await?;
    let listener = tokio::net::TcpListener::bind(addr).await?;
    eprintln!(
        "dlsm serve: listening on http://{} (store: {}; {})",
        listener.local_addr()?,
        match state.store.backend {
            Backend::Sqlite => "sqlite",
            Backend::Postgres => "postgres",
        },
        match (state.config.require_token, state.config.private_reads) {
            (false, _) => "no token needed",
            (true, false) => "token required for writes",
            (true, true) => "token required for reads and writes",
        }
    );
    tokio::spawn({
        let state = state.clone();
        async move {
            let name = stop_signal().await;
            eprintln!("dlsm serve: {name}: shutting down (new jobs refused, running jobs given back to the queue)");
            begin_shutdown(&state);
        }
    });
    let limits = state.config.limits;
    listen::serve(
        listener,
        app(state.clone()),
        limits.header_timeout,
        state.shutdown.clone(),
        limits.request_timeout,
    )
    .await;
    finish_shutdown(&state).await;
    Ok(())
}

/// SIGINT (Ctrl-C) or SIGTERM; returns which.
pub async fn stop_signal() -> &'static str {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{signal, SignalKind};
        match signal(SignalKind::terminate()) {
            Ok(mut term) => tokio::select! {
                _ = tokio::signal::ctrl_c() => "SIGINT",
                _ = term.recv() => "SIGTERM",
            },
            Err(_) => {
                let _ = tokio::signal::ctrl_c().await;
                "SIGINT"
            }
        }
    }
    #[cfg(not(unix))]
    {
        let _ = tokio::signal::ctrl_c().await;
        "Ctrl-C"
    }
}

/// The first half of a graceful stop: refuse new work, close the streams, stop the runner.
pub fn begin_shutdown(state: &AppState) {
    state.shutdown.cancel();
    state.runner.stop();
}

/// The second half: wait (bounded) until running jobs are back in the queue and the websocket
/// clients have had their close frames.
pub async fn finish_shutdown(state: &AppState) {
    let jobs = state.runner.live.len();
    if !state
        .runner
        .wait_idle(std::time::Duration::from_secs(30))
        .await
    {
        eprintln!("dlsm: jobs still running after 30 s; their leases will run out");
    }
    let t0 = std::time::Instant::now();
    while state.subscribers.count() > 0 && t0.elapsed() < std::time::Duration::from_secs(5) {
        tokio::time::sleep(std::time::Duration::from_millis(20)).await;
    }
    eprintln!("dlsm: stopped; {jobs} running jobs given back to the queue");
}

/// `dlsm worker`: take jobs from the shared PostgreSQL store until stopped.
pub async fn work(config: Config) -> Result<(), Box<dyn std::error::Error>> {
    let state = open(config).await?;
    if state.store.backend != Backend::Postgres {
        return Err(
            "dlsm worker needs --db postgres://…: a SQLite store belongs to its server".into(),
        );
    }
    eprintln!(
        "dlsm worker {}: taking up to {} jobs at once",
        state.config.worker_id, state.config.max_running_jobs
    );
    tokio::select! {
        _ = state.runner.clone().dispatch() => {}
        name = stop_signal() => {
            eprintln!("dlsm worker: {name}: giving running jobs back to the queue");
            begin_shutdown(&state);
            finish_shutdown(&state).await;
        }
    }
    Ok(())
}
