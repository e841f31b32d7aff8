//! The HTTP service: axum on tokio over the store (SQLite or PostgreSQL).
//!
//! [`app`] builds the router from the one route table in [`routes`], so tests can drive it
//! with `oneshot` or serve it on 127.0.0.1:0 with [`serve`]; [`run`] is `quadid serve`.
//! Handlers parse, call the core, persist in one transaction, and respond; CPU-bound work
//! (parsing large logs, fits, long simulations) runs on the blocking pool behind a semaphore.
//! An instance keeps nothing another needs: logs, models, jobs and their leases are all in the
//! database, so several instances may serve one PostgreSQL database behind any load balancer.

mod analysis;
mod cache;
mod compare;
mod dashboard;
pub mod error;
pub mod extract;
mod fits;
mod guard;
mod health;
mod jobs;
mod logs;
mod middleware;
mod models;
pub mod openapi;
mod page;
pub mod respond;
pub mod routes;
mod server;
mod simulate;
mod upload;
mod validate;

pub use error::{AppError, AppResult};

use crate::identify::budget::{self, Budget, Spent};
use crate::store::Db;
use axum::extract::DefaultBodyLimit;
use axum::middleware::from_fn_with_state;
use axum::Router;
use std::future::Future;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;
use tokio::net::TcpListener;
use tokio::sync::{watch, Notify, Semaphore};
use tower_http::catch_panic::CatchPanicLayer;
use tower_http::trace::{DefaultMakeSpan, DefaultOnResponse, TraceLayer};
use tracing::Level;

/// The default request body limit: a long MAT log is a few MiB.
pub const DEFAULT_BODY_LIMIT: usize = 16 * 1024 * 1024;

/// How the service behaves, apart from where it listens and stores.
#[derive(Debug, Clone)]
pub struct Config {
    /// When set, writes need `Authorization: Bearer <token>`.
    pub token: Option<String>,
    /// Largest request body in bytes; larger ones get 413 (on their Content-Length, at once).
    pub body_limit: usize,
    /// How many fits and other heavy computations run at once.
    pub workers: usize,
    /// How many job workers this instance runs (0: it only accepts jobs).
    pub job_workers: usize,
    /// How long a claimed job stays an instance's without its renewing the lease; a job whose
    /// instance died is taken up by another after this.
    pub job_lease: Duration,
    /// How often idle job workers look for work queued by other instances.
    pub job_poll: Duration,
    /// Test-only: how long a worker holds a claimed job before running its fit
    /// (`QUADID_JOB_HOLD_MS`), so tests can kill an instance mid-job. Zero in service.
    pub job_hold: Duration,
    /// The longest a computation (a fit, parsing an upload, a long simulation) may wait for a
    /// worker and run; past it the request is answered 503 and nothing is stored.
    pub compute_timeout: Duration,
    /// How long one fit may run once it has a worker; past it the fit stops within one
    /// optimiser iteration, with status `time_limit` and its best estimate so far (stored, as
    /// any fit's result is).
    pub fit_time_limit: Duration,
    /// The time a client has to send a request's headers, and the longest a kept-alive
    /// connection may wait idle for its next request.
    pub header_timeout: Duration,
    /// The time a request's whole body has to arrive in.
    pub body_timeout: Duration,
    /// Open connections at most; one more is answered 503 and closed.
    pub max_connections: usize,
    /// Host names (without ports) the server answers to; `None` checks none. [`serve`] fills
    /// in the loopback names when it is bound to loopback and this is `None`.
    pub allowed_hosts: Option<Vec<String>>,
    /// Origins besides the server's own whose pages may write (`http://host:port`).
    pub allowed_origins: Vec<String>,
    /// Origins whose pages may call the API from a browser (CORS: they are answered with
    /// `Access-Control-Allow-Origin`, and may write as `allowed_origins` may). Empty: CORS off.
    pub cors_origins: Vec<String>,
    /// The most bytes of stored models' representations kept (0: none; SQLite only).
    pub model_cache_bytes: usize,
    /// The most bytes of parsed logs kept (0: none).
    pub log_cache_bytes: usize,
    /// The async runtime's threads, which answer requests (`quadid serve` only): two per CPU
    /// by default. Beside CPU-bound fits, uploads and a busy database on the same cores, a
    /// runtime with a thread per CPU has no thread waiting for the next request when every one
    /// is busy, and a short request (`/healthz`) waits for the scheduler to hand one back;
    /// with spare threads one is usually parked on the sockets (README: Hardening, the soak).
    pub runtime_threads: usize,
}

impl Default for Config {
    fn default() -> Self {
        let cpus = std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(2);
        Self {
            token: None,
            body_limit: DEFAULT_BODY_LIMIT,
            workers: cpus,
            job_workers: 2,
            job_lease: Duration::from_secs(30),
            job_poll: Duration::from_secs(1),
            job_hold: Duration::ZERO,
            compute_timeout: Duration::from_secs(30),
            fit_time_limit: Duration::from_secs(20),
            header_timeout: Duration::from_secs(10),
            body_timeout: Duration::from_secs(60),
            max_connections: 512,
            allowed_hosts: None,
            allowed_origins: Vec::new(),
            cors_origins: Vec::new(),
            model_cache_bytes: cache::BUDGET_BYTES,
            log_cache_bytes: cache::LOG_BUDGET_BYTES,
            runtime_threads: 2 * cpus,
        }
    }
}

impl Config {
    /// The defaults, overridden by `QUADID_TOKEN` (empty means none), `QUADID_BODY_LIMIT`
    /// (bytes), `QUADID_WORKERS`, `QUADID_JOB_WORKERS`, `QUADID_JOB_LEASE_MS`,
    /// `QUADID_JOB_POLL_MS`, the test-only `QUADID_JOB_HOLD_MS`, `QUADID_COMPUTE_TIMEOUT`,
    /// `QUADID_FIT_TIME_LIMIT`, `QUADID_HEADER_TIMEOUT`, `QUADID_BODY_TIMEOUT` (seconds),
    /// `QUADID_MAX_CONNECTIONS`, `QUADID_RUNTIME_THREADS`, `QUADID_MODEL_CACHE_MB` and
    /// `QUADID_LOG_CACHE_MB` (MiB, 0 for none), and the comma-separated
    /// `QUADID_ALLOWED_HOSTS`, `QUADID_ALLOWED_ORIGINS` and `QUADID_CORS_ORIGINS`; a value
    /// that does not parse is an error, not ignored.
    pub fn from_env() -> Result<Self, String> {
        Self::from_vars(|name| std::env::var(name).ok())
    }

    /// [`from_env`](Self::from_env) with the variables looked up by `lookup`.
    pub fn from_vars(lookup: impl Fn(&str) -> Option<String>) -> Result<Self, String> {
        let var = |name: &str| lookup(name).filter(|v| !v.trim().is_empty());
        let number = |name: &str, default: usize| {
            setting(name, var(name), default, "a positive integer", |v| {
                v.parse::<usize>().ok().filter(|n| *n > 0)
            })
        };
        let seconds = |name: &str, default: Duration| {
            setting(
                name,
                var(name),
                default,
                "a positive number of seconds",
                |v| {
                    v.parse::<f64>()
                        .ok()
                        .filter(|s| s.is_finite() && *s > 0.0 && *s < 1e9)
                        .map(Duration::from_secs_f64)
                },
            )
        };
        let list = |name: &str| {
            var(name).map(|v| {
                v.split(',')
                    .map(|h| h.trim().to_ascii_lowercase())
                    .filter(|h| !h.is_empty())
                    .collect::<Vec<_>>()
            })
        };
        let mebibytes = |name: &str, default: usize| {
            setting(
                name,
                var(name),
                default,
                "a number of MiB (0 to 1048576)",
                |v| {
                    v.parse::<usize>()
                        .ok()
                        .filter(|n| *n <= 1 << 20)
                        .map(|n| n << 20)
                },
            )
        };
        let defaults = Self::default();
        let ms = |name: &str, default: Duration| {
            number(name, default.as_millis() as usize).map(|n| Duration::from_millis(n as u64))
        };
        let job_workers = match var("QUADID_JOB_WORKERS").as_deref().map(str::trim) {
            Some("0") => 0,
            _ => number("QUADID_JOB_WORKERS", defaults.job_workers)?,
        };
        let cors_origins = list("QUADID_CORS_ORIGINS").unwrap_or_default();
        if let Some(bad) = cors_origins.iter().find(|o| !is_origin(o)) {
            return Err(format!(
                "QUADID_CORS_ORIGINS: {bad:?} is not an origin (scheme://host[:port], no path)"
            ));
        }
        Ok(Self {
            token: var("QUADID_TOKEN"),
            body_limit: number("QUADID_BODY_LIMIT", defaults.body_limit)?,
            workers: number("QUADID_WORKERS", defaults.workers)?,
            job_workers,
            job_lease: ms("QUADID_JOB_LEASE_MS", defaults.job_lease)?,
            job_poll: ms("QUADID_JOB_POLL_MS", defaults.job_poll)?,
            job_hold: match var("QUADID_JOB_HOLD_MS") {
                None => Duration::ZERO,
                Some(_) => ms("QUADID_JOB_HOLD_MS", Duration::ZERO)?,
            },
            compute_timeout: seconds("QUADID_COMPUTE_TIMEOUT", defaults.compute_timeout)?,
            fit_time_limit: seconds("QUADID_FIT_TIME_LIMIT", defaults.fit_time_limit)?,
            header_timeout: seconds("QUADID_HEADER_TIMEOUT", defaults.header_timeout)?,
            body_timeout: seconds("QUADID_BODY_TIMEOUT", defaults.body_timeout)?,
            max_connections: number("QUADID_MAX_CONNECTIONS", defaults.max_connections)?,
            allowed_hosts: list("QUADID_ALLOWED_HOSTS"),
            allowed_origins: list("QUADID_ALLOWED_ORIGINS").unwrap_or_default(),
            cors_origins,
            model_cache_bytes: mebibytes("QUADID_MODEL_CACHE_MB", defaults.model_cache_bytes)?,
            log_cache_bytes: mebibytes("QUADID_LOG_CACHE_MB", defaults.log_cache_bytes)?,
            runtime_threads: number("QUADID_RUNTIME_THREADS", defaults.runtime_threads)?,
        })
    }
}

/// Variable `name`'s `value` read by `read` (trimmed), `default` when unset, or an error that
/// names the variable, the value and `what` it must be.
fn setting<T>(
    name: &str,
    value: Option<String>,
    default: T,
    what: &str,
    read: impl Fn(&str) -> Option<T>,
) -> Result<T, String> {
    match value {
        None => Ok(default),
        Some(v) => read(v.trim()).ok_or(format!("{name}={v:?} is not {what}")),
    }
}

/// Whether `text` is a web origin as browsers send it: `http://` or `https://`, a host, an
/// optional port, and nothing after.
fn is_origin(text: &str) -> bool {
    let rest = text
        .strip_prefix("http://")
        .or_else(|| text.strip_prefix("https://"));
    rest.is_some_and(|r| {
        !r.is_empty()
            && r.bytes()
                .all(|b| b.is_ascii_alphanumeric() || b"-.:[]".contains(&b))
    })
}

/// What every handler can reach. One shared allocation: every middleware layer and handler
/// clones the state per request, so a clone is one reference count, not one per field.
#[derive(Clone)]
pub struct AppState(Arc<Shared>);

/// The fields behind an [`AppState`].
pub struct Shared {
    pub db: Db,
    pub config: Config,
    /// Stored models' representations as last read (see [`cache`]).
    models: Arc<cache::ModelCache>,
    /// Stored logs as parsed (see [`cache::LogCache`]).
    logs: Arc<cache::LogCache>,
    compute: Arc<Semaphore>,
    /// Wakes this instance's idle job workers when a job is queued here.
    jobs_wake: Arc<Notify>,
}

impl std::ops::Deref for AppState {
    type Target = Shared;
    fn deref(&self) -> &Shared {
        &self.0
    }
}

impl AppState {
    /// Compute workers: how many there are, and how many are running work now.
    pub fn workers(&self) -> (usize, usize) {
        let all = self.config.workers.max(1);
        (all, all - self.compute.available_permits().min(all))
    }

    pub fn new(db: impl Into<Db>, config: Config) -> Self {
        let compute = Arc::new(Semaphore::new(config.workers.max(1)));
        let db = db.into();
        Self(Arc::new(Shared {
            models: Arc::new(cache::ModelCache::for_db(&db, config.model_cache_bytes)),
            logs: Arc::new(cache::LogCache::with_budget(config.log_cache_bytes)),
            db,
            config,
            compute,
            jobs_wake: Arc::new(Notify::new()),
        }))
    }

    /// The same state (database, compute workers, job wake-ups) under another configuration.
    pub fn with_config(&self, config: Config) -> Self {
        Self(Arc::new(Shared {
            db: self.db.clone(),
            config,
            models: self.models.clone(),
            logs: self.logs.clone(),
            compute: self.compute.clone(),
            jobs_wake: self.jobs_wake.clone(),
        }))
    }

    /// Runs CPU-bound work off the async runtime, at most `workers` at a time, so requests
    /// keep being answered while fits run. A panic in `work` becomes a 500, never a crash.
    /// Waiting for a worker and running count against the compute timeout: past it the request
    /// gets a 503 and the result is dropped unstored.
    pub async fn compute<T, F>(&self, work: F) -> AppResult<T>
    where
        T: Send + 'static,
        F: FnOnce() -> T + Send + 'static,
    {
        Ok(self.compute_within(work).await?.0)
    }

    /// [`compute`](Self::compute) under a fit's [`Budget`]: the fit time limit from when the
    /// work starts, and a stop flag raised as soon as this request is given up (its client
    /// disconnected and its handler was dropped, the compute timeout answered it, or a job's
    /// lease was lost). Fits look at the budget once per optimiser iteration, so a given-up
    /// fit frees its worker within one iteration instead of running on for nobody. Returns why
    /// the budget ran out, if it did, for the result to say so.
    pub async fn compute_within<T, F>(&self, work: F) -> AppResult<(T, Option<Spent>)>
    where
        T: Send + 'static,
        F: FnOnce() -> T + Send + 'static,
    {
        /// Raises the stop flag when the request's future ends, finished or dropped.
        struct StopOnDrop(Arc<AtomicBool>);
        impl Drop for StopOnDrop {
            fn drop(&mut self) {
                self.0.store(true, Ordering::Relaxed);
            }
        }
        let stop = Arc::new(AtomicBool::new(false));
        let _stop = StopOnDrop(stop.clone());
        let fit_limit = self.config.fit_time_limit;
        let limit = self.config.compute_timeout;
        let run = async {
            // The permit is taken before spawning, so queued work waits here and does not
            // occupy blocking threads.
            let permit = self
                .compute
                .clone()
                .acquire_owned()
                .await
                .map_err(|e| AppError::Internal(e.to_string()))?;
            let task = tokio::task::spawn_blocking(move || {
                let _permit = permit;
                budget::within(Budget::of(fit_limit).with_stop(stop), work)
            });
            task.await
                .map_err(|e| AppError::Internal(format!("computation failed: {e}")))?
                // Work is abandoned only after this future was dropped (the flag is raised on
                // drop), so this error reaches nobody.
                .map_err(|e| AppError::Internal(e.to_string()))
        };
        tokio::time::timeout(limit, run)
            .await
            .unwrap_or_else(|_| {
                Err(AppError::Unavailable {
                    code: "compute_timeout",
                    message: format!(
                        "the computation did not finish within the server's limit of {} s (QUADID_COMPUTE_TIMEOUT); nothing was stored",
                        limit.as_secs_f64()
                    ),
                })
            })
    }

    /// [`compute`](Self::compute) for work whose size is known before it starts: at most
    /// [`INLINE_WORK`] steps (a response on a grid of points, each step one state update or one
    /// frequency evaluated) runs on the request's own thread, since handing it to the compute
    /// pool and back costs more than the work; more goes to the pool. A panic is a 500 either
    /// way.
    pub async fn compute_sized<T, F>(&self, steps: usize, work: F) -> AppResult<T>
    where
        T: Send + 'static,
        F: FnOnce() -> T + Send + 'static,
    {
        if steps > INLINE_WORK {
            return self.compute(work).await;
        }
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(work))
            .map_err(|_| AppError::Internal("computation failed: it panicked".into()))
    }

    /// Runs short blocking work (parsing and hashing an upload) off the async runtime without
    /// queueing it behind the fits.
    pub async fn blocking<T, F>(&self, work: F) -> AppResult<T>
    where
        T: Send + 'static,
        F: FnOnce() -> T + Send + 'static,
    {
        tokio::task::spawn_blocking(work)
            .await
            .map_err(|e| AppError::Internal(format!("parsing failed: {e}")))
    }
}

/// The most steps of work [`AppState::compute_sized`] runs on a request's thread: about
/// 0.2 ms, the cost of a 10 000-point response of a 4th-order system. A 1 001-point step
/// response of a 2nd-order loop is about 9 000.
pub const INLINE_WORK: usize = 250_000;

/// The service's router with all its layers.
pub fn app(state: AppState) -> Router {
    let router = routes::table()
        .into_iter()
        .fold(Router::new(), |r, (route, handler)| {
            r.route(route.path, handler)
        });
    let trace = TraceLayer::new_for_http()
        .make_span_with(DefaultMakeSpan::new().level(Level::INFO))
        .on_response(DefaultOnResponse::new().level(Level::INFO));
    let router = router
        .fallback(middleware::no_route)
        .layer(DefaultBodyLimit::max(state.config.body_limit))
        .layer(from_fn_with_state(state.clone(), guard::checks));
    // CORS only when origins are named; outside the token and origin checks, so that a
    // browser's preflight (which carries no token) is answered, and errors carry its headers.
    let router = match guard::cors(&state.config.cors_origins) {
        Some(cors) => router.layer(cors),
        None => router,
    };
    router
        .layer(CatchPanicLayer::custom(middleware::panic_response))
        .layer(trace)
        .with_state(state)
}

/// Serves `app(state)` on `listener` and runs the job workers until `shutdown` resolves, lets
/// the requests in flight finish, gives back the jobs in hand, then closes the database (which
/// checkpoints SQLite's WAL). On a loopback address with no host list configured, only loopback
/// Host names are answered.
pub async fn serve<F>(listener: TcpListener, state: AppState, shutdown: F) -> std::io::Result<()>
where
    F: Future<Output = ()> + Send + 'static,
{
    let db = state.db.clone();
    let state = server::with_host_defaults(state, listener.local_addr()?);
    let config = state.config.clone();
    let (stop, stopped) = watch::channel(false);
    let stop = Arc::new(stop);
    let workers = jobs::start_workers(&state, stopped.clone());
    let watcher = tokio::spawn(cache::watch_commits(state.clone(), stopped.clone()));
    let checkpoints = tokio::spawn(checkpoint_periodically(db.clone(), stopped));
    let on_signal = stop.clone();
    let served = server::run(listener, app(state), &config, async move {
        shutdown.await;
        let _ = on_signal.send(true);
    })
    .await;
    // Also when serving failed: the workers stop either way.
    let _ = stop.send(true);
    for worker in workers {
        let _ = worker.await;
    }
    let _ = watcher.await;
    let _ = checkpoints.await;
    db.close().await;
    served
}

/// How often the server checkpoints SQLite's WAL (see [`crate::store::open`]).
pub const CHECKPOINT_EVERY: Duration = Duration::from_millis(500);

/// Until `stop`, copies SQLite's WAL into the database file every [`CHECKPOINT_EVERY`], off
/// the requests' path: the connections do not checkpoint when they commit. On PostgreSQL it
/// returns at once.
async fn checkpoint_periodically(db: Db, mut stop: watch::Receiver<bool>) {
    if !matches!(db, Db::Sqlite(_)) {
        return;
    }
    let mut tick = tokio::time::interval(CHECKPOINT_EVERY);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        tokio::select! {
            _ = tick.tick() => {}
            _ = stop.wait_for(|stopped| *stopped) => return,
        }
        if let Err(e) = crate::store::checkpoint(&db).await {
            tracing::warn!(error = %e, "checkpointing the WAL failed; it is tried again");
        }
    }
}

/// The database `quadid serve` uses: `--db`, else `DATABASE_URL`, else `quadid.db`.
pub fn database_url(arg: Option<String>) -> String {
    arg.or_else(|| {
        std::env::var("DATABASE_URL")
            .ok()
            .filter(|v| !v.trim().is_empty())
    })
    .unwrap_or_else(|| "quadid.db".into())
}

/// `quadid serve`: logs to stderr, opens (and migrates) the database, serves until SIGINT or
/// SIGTERM.
pub fn run(addr: SocketAddr, db: String) -> Result<(), Box<dyn std::error::Error>> {
    init_tracing();
    memory::cap_arenas();
    let config = Config::from_env()?;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(config.runtime_threads)
        .enable_all()
        .build()?;
    runtime.block_on(async move {
        tokio::spawn(memory::trim_periodically());
        let pool = Db::connect(&db, 8).await?;
        let listener = TcpListener::bind(addr).await?;
        let local = listener.local_addr()?;
        tracing::info!(db = %redacted(&db), engine = pool.engine(), auth = config.token.is_some(), "listening on http://{local}");
        serve(listener, AppState::new(pool, config), shutdown_signal()).await?;
        tracing::info!("stopped");
        Ok(())
    })
}

/// What glibc's allocator keeps. The `quadid` binary allocates through mimalloc (src/main.rs),
/// but SQLite's C code, and a program that embeds this server with the system allocator, go to
/// glibc's malloc. That gives each thread that allocates its own arena (up to 8 per core) and
/// returns freed memory to the system only from the top of each: a service whose requests
/// allocate and free megabytes (uploads, fits) on many blocking-pool threads keeps growing its
/// resident memory though nothing is live. Two arenas and a periodic trim halve that growth.
mod memory {
    /// At most two malloc arenas, and blocks of 256 KiB or more always mapped apart (glibc
    /// otherwise raises that threshold to each large block freed, up to 32 MiB, and serves the
    /// next ones from the arenas, where they fragment): set before the runtime starts its
    /// threads.
    pub fn cap_arenas() {
        #[cfg(all(target_os = "linux", target_env = "gnu"))]
        // SAFETY: mallopt only sets an allocator parameter; called before other threads exist.
        unsafe {
            libc::mallopt(libc::M_ARENA_MAX, 2);
            libc::mallopt(libc::M_MMAP_THRESHOLD, 256 << 10);
        }
    }

    /// Every 10 s, free pages held by the allocator go back to the system (on a blocking
    /// thread: a trim takes the arenas' locks and walks them). Elsewhere than glibc, nothing.
    pub async fn trim_periodically() {
        #[cfg(all(target_os = "linux", target_env = "gnu"))]
        {
            let mut tick = tokio::time::interval(std::time::Duration::from_secs(10));
            loop {
                tick.tick().await;
                // SAFETY: malloc_trim is thread-safe; it takes the arenas' locks itself.
                let _ = tokio::task::spawn_blocking(|| unsafe { libc::malloc_trim(0) }).await;
            }
        }
    }
}

/// A database URL without its password, for the log.
fn redacted(url: &str) -> String {
    match (url.find("://"), url.rfind('@')) {
        (Some(scheme), Some(at)) if at > scheme => {
            let user_end = url[scheme + 3..at]
                .find(':')
                .map(|i| scheme + 3 + i)
                .unwrap_or(at);
            format!("{}:***{}", &url[..user_end], &url[at..])
        }
        _ => url.to_string(),
    }
}

fn init_tracing() {
    use tracing_subscriber::EnvFilter;
    let filter = EnvFilter::try_from_default_env()
        // A formatted line per request is a large part of what a cheap request costs: request
        // lines come when asked (RUST_LOG=tower_http=info); 5xx are logged at error anyway.
        .unwrap_or_else(|_| EnvFilter::new("quadid=info,tower_http=warn"));
    use std::io::IsTerminal;
    let ansi = std::io::stderr().is_terminal();
    // try_init: a second call (tests, embedding) keeps the first subscriber.
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(ansi)
        .try_init();
}

/// Resolves on Ctrl-C (SIGINT) or, on Unix, SIGTERM.
pub async fn shutdown_signal() {
    let ctrl_c = async {
        if tokio::signal::ctrl_c().await.is_err() {
            std::future::pending::<()>().await;
        }
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        _ = ctrl_c => tracing::info!("SIGINT: shutting down"),
        _ = term => tracing::info!("SIGTERM: shutting down"),
    }
}

#[cfg(test)]
mod tests {
    use super::{cache, is_origin, redacted, Config};

    /// A commit no longer checkpoints: an 8 MB row (2 000 pages, twice SQLite's automatic
    /// threshold) stays in the WAL, the file unchanged, until the server's task copies it in
    /// (within a few of its periods; the test allows 10 s for a loaded machine).
    #[tokio::test]
    async fn the_wal_is_checkpointed_by_the_servers_task_not_by_the_commit() {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("q.db");
        let db = crate::store::Db::connect(&path.display().to_string(), 2)
            .await
            .expect("open");
        let crate::store::Db::Sqlite(pool) = &db else {
            unreachable!("a path is SQLite")
        };
        let file = || std::fs::metadata(&path).expect("the file").len();
        let before = file();
        let blob = vec![7u8; 8 << 20];
        sqlx::query(
            "INSERT INTO logs (name, sha256, format, size, bytes, time_column, columns, samples, \
             sample_time, duration) VALUES ('l.csv', 'ab', 'csv', 1, $1, 't', '[]', 1, 0.1, 0.1)",
        )
        .bind(&blob)
        .execute(pool)
        .await
        .expect("insert");
        assert_eq!(file(), before, "the commit copied the WAL into the file");

        let (stop, stopped) = tokio::sync::watch::channel(false);
        let task = tokio::spawn(super::checkpoint_periodically(db.clone(), stopped));
        let started = std::time::Instant::now();
        while file() < before + blob.len() as u64 {
            assert!(
                started.elapsed() < std::time::Duration::from_secs(10),
                "not checkpointed after 10 s: {} bytes",
                file()
            );
            tokio::time::sleep(super::CHECKPOINT_EVERY / 5).await;
        }
        let _ = stop.send(true);
        task.await.expect("the task stops");
        let (frames, copied) = crate::store::checkpoint(&db)
            .await
            .expect("checkpoint")
            .expect("SQLite");
        assert_eq!(frames, copied, "everything in the WAL is in the file");
        db.close().await;
    }

    #[test]
    fn origins_are_scheme_host_and_port_only() {
        for good in [
            "http://lab.example:3000",
            "https://lab.example",
            "http://[::1]:8080",
        ] {
            assert!(is_origin(good), "{good}");
        }
        for bad in [
            "lab.example",
            "http://",
            "http://lab.example/",
            "ftp://x",
            "http://a b",
            "*",
        ] {
            assert!(!is_origin(bad), "{bad}");
        }
    }

    #[test]
    fn a_logged_database_url_hides_its_password() {
        assert_eq!(
            redacted("postgres://quadid:s3cret@db:5432/quadid"),
            "postgres://quadid:***@db:5432/quadid"
        );
        assert_eq!(redacted("postgres://db/quadid"), "postgres://db/quadid");
        assert_eq!(redacted("quadid.db"), "quadid.db");
    }

    fn config_of(vars: &[(&str, &str)]) -> Result<Config, String> {
        Config::from_vars(|name| {
            vars.iter()
                .find(|(n, _)| *n == name)
                .map(|(_, v)| v.to_string())
        })
    }

    #[test]
    fn the_configuration_takes_its_settings_and_names_a_bad_one() {
        let defaults = config_of(&[]).expect("defaults");
        assert_eq!(defaults.model_cache_bytes, cache::BUDGET_BYTES);
        assert_eq!(defaults.log_cache_bytes, cache::LOG_BUDGET_BYTES);
        assert_eq!(defaults.runtime_threads, 2 * defaults.workers);
        let set = config_of(&[
            ("QUADID_LOG_CACHE_MB", "0"),
            ("QUADID_MODEL_CACHE_MB", " 8 "),
            ("QUADID_RUNTIME_THREADS", "5"),
            ("QUADID_WORKERS", "3"),
            ("QUADID_TOKEN", ""),
        ])
        .expect("valid");
        assert_eq!(set.log_cache_bytes, 0);
        assert_eq!(set.model_cache_bytes, 8 << 20);
        assert_eq!(set.runtime_threads, 5);
        assert_eq!(set.workers, 3);
        assert_eq!(set.token, None, "an empty token is none");
        for (name, bad) in [
            ("QUADID_LOG_CACHE_MB", "-1"),
            ("QUADID_MODEL_CACHE_MB", "2000000"),
            ("QUADID_RUNTIME_THREADS", "0"),
            ("QUADID_WORKERS", "two"),
            ("QUADID_COMPUTE_TIMEOUT", "inf"),
        ] {
            let e = config_of(&[(name, bad)]).expect_err(name);
            assert!(e.contains(name) && e.contains(bad), "{e}");
        }
    }
}
