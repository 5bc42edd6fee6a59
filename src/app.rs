//! Configuration, the router with its layers, and `serve`.

use std::future::Future;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use axum::extract::Request;
use axum::http::{header, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::{Extension, Router};
use clap::Parser;
use tokio::net::TcpListener;
use tower::ServiceBuilder;
use tower_http::catch_panic::CatchPanicLayer;
use tower_http::request_id::{MakeRequestId, PropagateRequestIdLayer, RequestId, SetRequestIdLayer};
use tower_http::timeout::TimeoutLayer;
use utoipa_swagger_ui::SwaggerUi;

use crate::api::auth::{TokenSources, Tokens};
use crate::api::extract::BodyRules;
use crate::api::observe::{ObserveLayer, REQUEST_ID};
use crate::api::pools::Pools;
use crate::api::rate::RateLimits;
use crate::api::{openapi, ApiError, ApiLimits, AppState, Shared};
use crate::kinematics::ChainCache;
use crate::model::ScanLimits;
use crate::store::{Store, StoreError, StoreLimits};

/// Service configuration: command-line flags, each with an environment fallback.
#[derive(Debug, Clone, Parser)]
#[command(
    name = "urdfkin",
    version,
    about = "Forward and inverse kinematics and dynamics for any URDF robot over HTTP/JSON, with an OpenAPI contract and a dashboard",
    long_about = "Forward and inverse kinematics and dynamics for any URDF robot over HTTP/JSON.\n\n\
        Serves the built-in course robot (id `cobot`) and every robot uploaded with POST /robots; \
        POST /fk answers poses, POST /jacobian Jacobians, POST /ik every closed-form solution \
        (or numeric ones for chains without a closed form), POST /id, /gravity, /mass-matrix, /nle \
        and /fd the chain's dynamics from the URDF's inertials. The dashboard is at /, \
        Swagger UI at /docs, the OpenAPI document at /openapi.json."
)]
pub struct Config {
    /// Address to listen on.
    #[arg(long, env = "URDFKIN_ADDR", default_value = "127.0.0.1:8080")]
    pub addr: SocketAddr,
    /// Directory where uploaded robots are stored (unused with `--database-url`).
    #[arg(long, env = "URDFKIN_DATA_DIR", default_value = "./data")]
    pub data_dir: PathBuf,
    /// PostgreSQL database holding uploaded robots instead of the data directory, shared by
    /// every replica: `postgres://USER:PASSWORD@HOST:PORT/DATABASE` (no TLS: keep it on
    /// loopback or a private network). Prefer the environment variable, which `ps` does not
    /// show.
    #[arg(long, env = "URDFKIN_DATABASE_URL", hide_env_values = true)]
    pub database_url: Option<String>,
    /// Milliseconds between polls of the database for other replicas' uploads and deletions:
    /// a robot deleted through one replica is gone from the others within about this long.
    #[arg(long, env = "URDFKIN_SYNC_INTERVAL_MS", default_value_t = 1000)]
    pub sync_interval_ms: u64,
    /// Memory for parsed uploaded robots, in bytes; the least used are evicted and parsed
    /// again when asked for (at least twice `--max-robot-bytes`).
    #[arg(long, env = "URDFKIN_ROBOT_CACHE_BYTES", default_value_t = 256 << 20)]
    pub robot_cache_bytes: u64,
    /// Largest URDF accepted, in bytes.
    #[arg(long, env = "URDFKIN_MAX_URDF_BYTES", default_value_t = 1 << 20)]
    pub max_urdf_bytes: usize,
    /// Largest JSON request body accepted, in bytes.
    #[arg(long, env = "URDFKIN_MAX_JSON_BYTES", default_value_t = 8 << 20)]
    pub max_json_bytes: usize,
    /// Most configurations in one batch request.
    #[arg(long, env = "URDFKIN_MAX_BATCH", default_value_t = 10_000)]
    pub max_batch: usize,
    /// Seconds before a request is abandoned with 503.
    #[arg(long, env = "URDFKIN_REQUEST_TIMEOUT_SECS", default_value_t = 30)]
    pub request_timeout_secs: u64,
    /// Deepest XML nesting accepted in a URDF.
    #[arg(long, env = "URDFKIN_MAX_XML_DEPTH", default_value_t = 32)]
    pub max_xml_depth: usize,
    /// Most XML elements accepted in a URDF.
    #[arg(long, env = "URDFKIN_MAX_XML_ELEMENTS", default_value_t = 50_000)]
    pub max_xml_elements: usize,
    /// Longest XML start tag accepted, in bytes.
    #[arg(long, env = "URDFKIN_MAX_XML_TAG_BYTES", default_value_t = 4096)]
    pub max_xml_tag_bytes: usize,
    /// Most attributes accepted on one XML element.
    #[arg(long, env = "URDFKIN_MAX_XML_ATTRIBUTES", default_value_t = 32)]
    pub max_xml_attributes: usize,
    /// Most links (and, separately, joints) in one URDF.
    #[arg(long, env = "URDFKIN_MAX_LINKS", default_value_t = 1000)]
    pub max_links: usize,
    /// Most memory one loaded robot may hold (model and default chain), in bytes; checked
    /// at upload and at start.
    #[arg(long, env = "URDFKIN_MAX_ROBOT_BYTES", default_value_t = 16 << 20)]
    pub max_robot_bytes: usize,
    /// Memory for chains other than robots' default ones, all robots together, in bytes
    /// (least used ones are evicted).
    #[arg(long, env = "URDFKIN_CHAIN_CACHE_BYTES", default_value_t = 64 << 20)]
    pub chain_cache_bytes: usize,
    /// Largest answer one request may cause, in bytes (estimated before the work starts).
    #[arg(long, env = "URDFKIN_MAX_RESPONSE_BYTES", default_value_t = 64 << 20)]
    pub max_response_bytes: usize,
    /// Time budget of one numeric IK target, in milliseconds: no restart starts after it.
    #[arg(long, env = "URDFKIN_IK_TIME_BUDGET_MS", default_value_t = 20)]
    pub ik_time_budget_ms: u64,
    /// Largest numeric IK time budget a request may ask for (`numeric.time_budget_ms`), in
    /// milliseconds (never below `--ik-time-budget-ms`).
    #[arg(long, env = "URDFKIN_IK_MAX_TIME_BUDGET_MS", default_value_t = 1000)]
    pub ik_max_time_budget_ms: u64,
    /// Directory of robots the administrator preloads: each `NAME.urdf` is served as the
    /// robot `NAME` (like `cobot`), a name no upload can take; they cannot be deleted.
    #[arg(long, env = "URDFKIN_ROBOTS_DIR")]
    pub robots_dir: Option<PathBuf>,
    /// Most uploaded robots stored; beyond it uploads get 507.
    #[arg(long, env = "URDFKIN_MAX_ROBOTS", default_value_t = 10_000)]
    pub max_robots: usize,
    /// Most bytes of uploaded URDFs stored, all together; beyond it uploads get 507.
    #[arg(long, env = "URDFKIN_MAX_STORE_BYTES", default_value_t = 1 << 30)]
    pub max_store_bytes: u64,
    /// File holding the token uploads need (`Authorization: Bearer …`); without it (or
    /// `URDFKIN_UPLOAD_TOKEN`), uploading is open.
    #[arg(long, env = "URDFKIN_UPLOAD_TOKEN_FILE")]
    pub upload_token_file: Option<PathBuf>,
    /// File holding the grader token (or `URDFKIN_GRADER_TOKEN`): exercise answers, deleting
    /// robots, uploads.
    #[arg(long, env = "URDFKIN_GRADER_TOKEN_FILE")]
    pub grader_token_file: Option<PathBuf>,
    /// File holding the admin token (or `URDFKIN_ADMIN_TOKEN`): everything a grader may.
    #[arg(long, env = "URDFKIN_ADMIN_TOKEN_FILE")]
    pub admin_token_file: Option<PathBuf>,
    /// Seconds a client has to send a request's headers; also how long an idle keep-alive
    /// connection stays open.
    #[arg(long, env = "URDFKIN_HEADER_TIMEOUT_SECS", default_value_t = 10)]
    pub header_timeout_secs: u64,
    /// Seconds a response waits for the kernel to take more of it; beyond, the connection is
    /// closed (a client that asks for a large answer and never reads it holds its memory).
    /// The kernel takes more once about a third of the socket's send buffer (twice
    /// `--send-buffer-bytes`) has drained, so a client reading slower than that per timeout
    /// is cut off too.
    #[arg(long, env = "URDFKIN_SEND_TIMEOUT_SECS", default_value_t = 60)]
    pub send_timeout_secs: u64,
    /// Each connection's socket send buffer, in bytes (the kernel doubles it); 0 leaves the
    /// kernel's autotuning, which grows it to 4 MB on Linux. What a client does not read
    /// waits there, uncounted by `--max-unread-bytes`: 900 connections of 4 MB are more than
    /// many hosts let all TCP sockets together hold. The default still allows about 10 MB/s
    /// (half a megabyte per round trip) to a client 50 ms away.
    #[arg(long, env = "URDFKIN_SEND_BUFFER_BYTES", default_value_t = 512 << 10)]
    pub send_buffer_bytes: usize,
    /// Most bytes of answers the server holds for clients that have not read them yet, all
    /// clients together (each answer of 64 KiB or more counts whole until its last byte is
    /// written to the socket); an answer beyond gets 503 with `Retry-After`. 0: no limit.
    #[arg(long, env = "URDFKIN_MAX_UNREAD_BYTES", default_value_t = 1 << 30)]
    pub max_unread_bytes: u64,
    /// The same, for the answers of one client address; an answer beyond gets 429 (a client
    /// with nothing unread gets its answer, however large). 0: no limit.
    #[arg(long, env = "URDFKIN_MAX_UNREAD_BYTES_PER_CLIENT", default_value_t = 256 << 20)]
    pub max_unread_bytes_per_client: u64,
    /// Seconds a client has to send a request's body once its headers are in; beyond, 408.
    #[arg(long, env = "URDFKIN_BODY_TIMEOUT_SECS", default_value_t = 20)]
    pub body_timeout_secs: u64,
    /// Most open connections, all clients together; beyond it new ones are closed at once.
    /// Keep it well under the process's file-descriptor limit (`ulimit -n`).
    #[arg(long, env = "URDFKIN_MAX_CONNECTIONS", default_value_t = 900)]
    pub max_connections: usize,
    /// Most open connections from one client address.
    #[arg(long, env = "URDFKIN_MAX_CONNECTIONS_PER_CLIENT", default_value_t = 64)]
    pub max_connections_per_client: usize,
    /// Seconds in-flight requests get to finish after SIGTERM before the server exits.
    #[arg(long, env = "URDFKIN_SHUTDOWN_GRACE_SECS", default_value_t = 10)]
    pub shutdown_grace_secs: u64,
    /// Uploads one client may make per minute (a quarter of them in a burst); 0 for no limit.
    #[arg(long, env = "URDFKIN_UPLOADS_PER_MINUTE", default_value_t = 60)]
    pub uploads_per_minute: u32,
    /// Requests with bodies over 64 KiB (batches) one client may make per minute; 0 for no
    /// limit.
    #[arg(long, env = "URDFKIN_BATCHES_PER_MINUTE", default_value_t = 240)]
    pub batches_per_minute: u32,
    /// Take the client's address from `X-Forwarded-For` (only behind a proxy that sets it).
    #[arg(long, env = "URDFKIN_TRUST_PROXY")]
    pub trust_proxy: bool,
    /// Most heavy requests (batches, numeric IK, uploads being parsed) waiting for a core;
    /// beyond, 503 with `Retry-After` at once.
    #[arg(long, env = "URDFKIN_MAX_QUEUED", default_value_t = 64)]
    pub max_queued: usize,
    /// Log lines as `text` or `json` (one object per line, for a log collector).
    #[arg(long, env = "URDFKIN_LOG_FORMAT", value_enum, default_value = "text")]
    pub log_format: LogFormat,
    /// Print the OpenAPI document and exit.
    #[arg(long)]
    pub print_openapi: bool,
}

/// How log lines are written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LogFormat {
    Text,
    Json,
}

/// Why the server could not start.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    /// The store could not be opened (or a preloaded robot not loaded).
    #[error(transparent)]
    Store(#[from] StoreError),
    /// A setting is not usable (a token file, for instance).
    #[error("{0}")]
    Config(String),
    /// Serving failed.
    #[error(transparent)]
    Io(#[from] std::io::Error),
}

impl Config {
    /// The defaults, with `data_dir` set (environment variables still apply).
    pub fn with_data_dir(data_dir: impl Into<PathBuf>) -> Config {
        let mut config = Config::parse_from(["urdfkin"]);
        config.data_dir = data_dir.into();
        config
    }

    /// The URDF pre-scan limits.
    pub fn scan_limits(&self) -> ScanLimits {
        ScanLimits {
            max_depth: self.max_xml_depth,
            max_elements: self.max_xml_elements,
            max_tag_bytes: self.max_xml_tag_bytes,
            max_attributes: self.max_xml_attributes,
            max_links: self.max_links,
        }
    }

    /// How connections are bounded.
    pub fn connection_limits(&self) -> crate::connections::ConnectionLimits {
        crate::connections::ConnectionLimits {
            max_connections: self.max_connections.max(1),
            max_per_client: self.max_connections_per_client.max(1),
            header_timeout: Duration::from_secs(self.header_timeout_secs.max(1)),
            send_timeout: Duration::from_secs(self.send_timeout_secs.max(1)),
            shutdown_grace: Duration::from_secs(self.shutdown_grace_secs),
            send_buffer_bytes: self.send_buffer_bytes,
        }
    }

    /// What the store accepts.
    pub fn store_limits(&self) -> StoreLimits {
        StoreLimits {
            scan: self.scan_limits(),
            max_robot_bytes: self.max_robot_bytes,
            max_robots: self.max_robots,
            max_total_bytes: self.max_store_bytes,
            cache_bytes: self.robot_cache_bytes.max(2 * self.max_robot_bytes as u64),
        }
    }
}

async fn method_not_allowed(request: Request) -> ApiError {
    ApiError::MethodNotAllowed(request.method().to_string())
}

/// Gives the timeout layer's empty 503 a problem body like every other error.
fn problem_for_timeout(response: Response) -> Response {
    if response.status() == StatusCode::SERVICE_UNAVAILABLE && response.headers().get("content-type").is_none() {
        return ApiError::Timeout.into_response();
    }
    response
}

/// Headers on every response: `nosniff` always, and a sandboxing CSP on whatever did not set
/// its own (API answers, stored URDFs): a document the browser renders from this origin then
/// runs no script. The dashboard's assets set a strict CSP of their own; Swagger UI gets one
/// that allows its own scripts and styles ([`docs_policy`]).
fn security_headers(mut response: Response) -> Response {
    let headers = response.headers_mut();
    headers.insert(header::X_CONTENT_TYPE_OPTIONS, HeaderValue::from_static("nosniff"));
    if !headers.contains_key(header::CONTENT_SECURITY_POLICY) {
        headers.insert(
            header::CONTENT_SECURITY_POLICY,
            HeaderValue::from_static("sandbox; default-src 'none'; frame-ancestors 'none'"),
        );
    }
    response
}

/// Swagger UI's policy: its own scripts and styles (inline styles included) may run. Only on
/// its pages (`/docs…`), not on the document it serves beside them (`/openapi.json`).
async fn docs_policy(request: Request, next: axum::middleware::Next) -> Response {
    let docs = request.uri().path().starts_with("/docs");
    let route = docs.then(|| {
        format!(
            "{} {}",
            request.method(),
            crate::api::error::clip(request.uri().path(), 200)
        )
    });
    let mut response = next.run(request).await;
    // Swagger UI's file server answers an unknown file with an empty 404: a problem document
    // like every other.
    if let Some(route) = route.filter(|_| {
        response.status() == StatusCode::NOT_FOUND && !response.headers().contains_key(header::CONTENT_TYPE)
    }) {
        return crate::api::ApiError::NoRoute(format!("{route} (Swagger UI is at /docs/)")).into_response();
    }
    if docs {
        // Its files are the binary's own bytes, not a copy per answer.
        response.extensions_mut().insert(crate::api::unread::SharedBytes);
        response.headers_mut().insert(
            header::CONTENT_SECURITY_POLICY,
            HeaderValue::from_static(
                "default-src 'self'; img-src 'self' data:; style-src 'self' 'unsafe-inline'; object-src 'none'; \
                 base-uri 'none'; frame-ancestors 'none'",
            ),
        );
    }
    response
}

/// The application: the dashboard at `/`, API routes, `/openapi.json`, Swagger UI at `/docs`,
/// and every layer.
pub fn build_app(state: AppState, config: &Config) -> Router {
    let (api, doc) = openapi::router().split_for_parts();
    with_layers(api.with_state(state), doc, config)
}

/// A request id for a request without one (a client's unsafe one was removed before): the
/// next of this process's (its start time and a counter, so ids from restarts differ).
#[derive(Debug, Clone)]
struct NextRequestId {
    prefix: u32,
    counter: Arc<std::sync::atomic::AtomicU64>,
}

impl MakeRequestId for NextRequestId {
    fn make_request_id<B>(&mut self, _request: &axum::http::Request<B>) -> Option<RequestId> {
        let n = self.counter.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        HeaderValue::from_maybe_shared(axum::body::Bytes::from(request_id_text(self.prefix, n)))
            .ok()
            .map(RequestId::new)
    }
}

/// `{prefix:08x}-{n:x}` in a buffer of exactly its length, which the header then keeps
/// as it is (a `format!` and `HeaderValue::from_str` allocated and copied it twice).
fn request_id_text(prefix: u32, n: u64) -> Vec<u8> {
    const HEX: &[u8; 16] = b"0123456789abcdef";
    let digits = (64 - n.leading_zeros()).div_ceil(4).max(1) as usize;
    let mut text = Vec::with_capacity(9 + digits);
    text.extend((0..8).rev().map(|i| HEX[(prefix >> (4 * i)) as usize & 0xf]));
    text.push(b'-');
    text.extend((0..digits).rev().map(|i| HEX[(n >> (4 * i)) as usize & 0xf]));
    text
}

/// A panic in a handler: logged once with its request's span, answered as a 500 problem;
/// the connection and the server go on.
fn panic_response(panic: Box<dyn std::any::Any + Send + 'static>) -> Response {
    let message = panic
        .downcast_ref::<String>()
        .map(String::as_str)
        .or_else(|| panic.downcast_ref::<&str>().copied())
        .unwrap_or("a panic without a message");
    tracing::error!(panic = %crate::model::clip(message, 300), "handler panicked");
    ApiError::Internal("the server hit a bug answering this request; it is logged".into()).into_response()
}

/// Every layer, around `routes` (the API, or a test's routes).
fn with_layers(routes: Router, doc: utoipa::openapi::OpenApi, config: &Config) -> Router {
    let ids = NextRequestId {
        prefix: std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs() as u32),
        counter: Arc::new(std::sync::atomic::AtomicU64::new(1)),
    };
    // One stack, applied once: `Router::layer` per layer boxes every route once per layer, and
    // each `from_fn` layer clones the boxes beneath it on every request (130 allocations per
    // request with these 14 layers); the stack is boxed once per route. Outermost first.
    let layers = ServiceBuilder::new()
        .map_request(drop_unsafe_request_id)
        .layer(SetRequestIdLayer::new(REQUEST_ID.clone(), ids))
        .layer(PropagateRequestIdLayer::new(REQUEST_ID.clone()))
        // The access log and metrics: outside everything else but the request id, so that
        // every answer is logged and counted, with the id it goes out with.
        .layer(ObserveLayer {
            trust_proxy: config.trust_proxy,
        })
        // Outside everything that may answer before reading the body.
        .layer(axum::middleware::from_fn_with_state(
            crate::api::linger::Linger {
                // A body somewhat over the limit is read to its end, so its client sees the
                // 413; one far over it is cut off.
                max_bytes: config.max_json_bytes.max(config.max_urdf_bytes).saturating_mul(4),
                within: Duration::from_secs(config.body_timeout_secs.clamp(1, 5)),
            },
            crate::api::linger::linger,
        ))
        .layer(CatchPanicLayer::custom(panic_response))
        .map_response(security_headers)
        // Inside the log, which shows its refusals, and the security headers, which they get.
        .layer(crate::api::unread::UnreadLayer {
            answers: crate::api::unread::UnreadAnswers::new(
                config.max_unread_bytes,
                config.max_unread_bytes_per_client,
            ),
            trust_proxy: config.trust_proxy,
        })
        .layer(axum::middleware::from_fn_with_state(
            RateLimits::new(config.uploads_per_minute, config.batches_per_minute, config.trust_proxy),
            crate::api::rate::limit,
        ))
        // Outside the timeout layer, so that its empty 503 gets a problem body.
        .map_response(problem_for_timeout)
        .layer(TimeoutLayer::with_status_code(
            StatusCode::SERVICE_UNAVAILABLE,
            Duration::from_secs(config.request_timeout_secs),
        ))
        .layer(Extension(BodyRules {
            limit: config.max_json_bytes,
            timeout: Some(Duration::from_secs(config.body_timeout_secs.max(1))),
        }));
    routes
        .merge(
            Router::from(SwaggerUi::new("/docs").url("/openapi.json", doc))
                .layer(axum::middleware::from_fn(docs_policy)),
        )
        .fallback(crate::web::serve_asset)
        .method_not_allowed_fallback(method_not_allowed)
        .layer(layers)
}

/// Whether a client's `x-request-id` may be kept (it is logged and echoed): 1 to 64 letters,
/// digits, `-`, `_` or `.`.
fn is_safe_request_id(value: &HeaderValue) -> bool {
    let bytes = value.as_bytes();
    (1..=64).contains(&bytes.len())
        && bytes
            .iter()
            .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'-' | b'_' | b'.'))
}

/// Removes a client's `x-request-id` that is not safe to log and echo; the server makes one.
fn drop_unsafe_request_id(mut request: Request) -> Request {
    if request
        .headers()
        .get(&REQUEST_ID)
        .is_some_and(|v| !is_safe_request_id(v))
    {
        request.headers_mut().remove(&REQUEST_ID);
    }
    request
}

/// Opens the store and builds the shared state.
pub fn build_state(config: &Config) -> Result<AppState, StartError> {
    crate::api::metrics::handle();
    let tokens = Tokens::read(&TokenSources {
        upload_file: config.upload_token_file.as_deref(),
        grader_file: config.grader_token_file.as_deref(),
        admin_file: config.admin_token_file.as_deref(),
    })
    .map_err(StartError::Config)?;
    tracing::info!(access = %tokens.summary(), "tokens");
    let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
    let store = Arc::new(open_store(config, cores)?);
    let chains = Arc::new(ChainCache::new(config.chain_cache_bytes));
    if store.shared() {
        follow_other_replicas(&store, &chains, Duration::from_millis(config.sync_interval_ms.max(50)));
    }
    Ok(AppState::new(Shared {
        store,
        limits: ApiLimits {
            max_urdf_bytes: config.max_urdf_bytes,
            max_json_bytes: config.max_json_bytes,
            max_batch: config.max_batch,
            max_response_bytes: config.max_response_bytes,
            ik_time_budget: Duration::from_millis(config.ik_time_budget_ms),
            ik_max_time_budget: Duration::from_millis(config.ik_max_time_budget_ms.max(config.ik_time_budget_ms)),
            request_timeout: Duration::from_secs(config.request_timeout_secs),
            max_queued: config.max_queued,
        },
        chains,
        pools: Arc::new(Pools::new(cores, config.max_queued)),
        tokens: Arc::new(tokens),
    }))
}

/// The store the configuration names: the database, or else the data directory.
fn open_store(config: &Config, cores: usize) -> Result<Store, StoreError> {
    let preload = config.robots_dir.as_deref();
    let Some(url) = config.database_url.as_deref() else {
        return Store::open_with(&config.data_dir, preload, config.store_limits());
    };
    // The database client blocks, and may not run inside the async runtime that calls this.
    let connections = (cores + 4) as u32;
    std::thread::scope(|scope| {
        scope
            .spawn(|| Store::open_database(url, connections, preload, config.store_limits()))
            .join()
            .unwrap_or_else(|_| Err(StoreError::Unavailable("opening the database panicked".into())))
    })
}

/// Polls the shared store for other replicas' changes every `interval`, on a thread of its
/// own, for as long as the store is in use; what a deletion drops from memory goes from the
/// chain cache too. A database that cannot be reached is logged once per outage, and the
/// replica goes on serving the robots it has.
fn follow_other_replicas(store: &Arc<Store>, chains: &Arc<ChainCache>, interval: Duration) {
    let (store, chains) = (Arc::downgrade(store), chains.clone());
    let spawned = std::thread::Builder::new().name("store-sync".into()).spawn(move || {
        let mut failing = false;
        loop {
            std::thread::sleep(interval);
            let Some(store) = store.upgrade() else { return };
            match store.sync() {
                Ok(dropped) => {
                    if failing {
                        tracing::info!("store reachable again; following other replicas' changes");
                        failing = false;
                    }
                    for robot in dropped {
                        chains.forget(robot.kinematics.key());
                    }
                }
                Err(e) if !failing => {
                    tracing::warn!(error = %e, "cannot follow other replicas' changes; retrying");
                    failing = true;
                }
                Err(_) => {}
            }
        }
    });
    if let Err(e) = spawned {
        tracing::error!(error = %e, "cannot start the store's sync thread; other replicas' deletions will not be seen");
    }
}

/// The subscriber of `--log-format json`: one object per line, an event's fields at its top
/// level and, for what is logged while a request is answered, the request's id under `span`.
pub fn json_log_subscriber<W>(
    filter: tracing_subscriber::EnvFilter,
    writer: W,
) -> impl tracing::Subscriber + Send + Sync
where
    W: for<'w> tracing_subscriber::fmt::MakeWriter<'w> + Send + Sync + 'static,
{
    // The lines of `.json().flatten_event(true).with_current_span(true).with_span_list(false)`,
    // written directly (see `log_format`).
    tracing_subscriber::fmt()
        .fmt_fields(crate::log_format::JsonSpanFields)
        .event_format(crate::log_format::JsonLine::<crate::log_format::UtcMicros>::default())
        .with_env_filter(filter)
        .with_writer(writer)
        .finish()
}

/// Serves on an already-bound listener until `shutdown` completes, then drains open
/// requests.
pub async fn serve(
    listener: TcpListener,
    config: Config,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> Result<(), StartError> {
    let state = build_state(&config)?;
    serve_state(listener, state, config, shutdown).await
}

/// [`serve`] with the state already built (the binary opens the store before it binds, so
/// that no client waits on a port whose server is still loading).
pub async fn serve_state(
    listener: TcpListener,
    state: AppState,
    config: Config,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> Result<(), StartError> {
    let app = build_app(state, &config);
    tracing::info!(addr = %listener.local_addr()?, "urdfkin listening");
    crate::connections::serve(listener, app, &config.connection_limits(), shutdown).await?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use axum::body::Body;
    use axum::routing::get;
    use tower::ServiceExt;

    use super::*;

    #[test]
    fn a_request_id_is_the_prefix_and_counter_in_hex_in_a_buffer_of_its_length() {
        for prefix in [0, 1, 0xabc, 0x6578_9abc, u32::MAX] {
            for n in [0, 1, 9, 0xf, 0x10, 0xff, 0x100, 123_456_789, 1 << 63, u64::MAX] {
                let text = request_id_text(prefix, n);
                assert_eq!(String::from_utf8(text.clone()).unwrap(), format!("{prefix:08x}-{n:x}"));
                assert_eq!(text.len(), text.capacity(), "{prefix} {n}");
            }
        }
    }

    /// The fault hook: a route that panics, compiled only into tests.
    fn faulty_app() -> Router {
        let routes = Router::new()
            .route("/fault/panic", get(|| async { panic!("fault hook") as &'static str }))
            .route("/fault/hang", get(std::future::pending::<&'static str>))
            .route("/ok", get(|| async { "ok" }));
        let config = Config::with_data_dir(std::env::temp_dir());
        with_layers(routes, utoipa::openapi::OpenApi::default(), &config)
    }

    async fn call(app: &Router, path: &str, id: Option<&str>) -> Response {
        let mut request = axum::http::Request::get(path);
        if let Some(id) = id {
            request = request.header("x-request-id", id);
        }
        app.clone().oneshot(request.body(Body::empty()).unwrap()).await.unwrap()
    }

    #[tokio::test]
    async fn a_panic_is_a_500_problem_and_the_next_request_is_served() {
        let app = faulty_app();
        let response = call(&app, "/fault/panic", None).await;
        assert_eq!(response.status(), StatusCode::INTERNAL_SERVER_ERROR);
        assert_eq!(response.headers()["content-type"], "application/problem+json");
        assert!(response.headers().contains_key("x-request-id"));
        let body = axum::body::to_bytes(response.into_body(), 4096).await.unwrap();
        let problem: serde_json::Value = serde_json::from_slice(&body).unwrap();
        assert_eq!(problem["code"], "internal");
        assert!(
            !problem["detail"].as_str().unwrap().contains("fault hook"),
            "the panic stays in the log"
        );
        let response = call(&app, "/ok", None).await;
        assert_eq!(response.status(), StatusCode::OK);
    }

    /// This thread's JSON log, captured at `info` while it lives.
    struct CapturedLog {
        log: crate::log_format::Captured,
        _default: tracing::subscriber::DefaultGuard,
        _second: tracing::Dispatch,
    }

    fn capture_log() -> CapturedLog {
        let log = crate::log_format::Captured::default();
        let writer = log.clone();
        let subscriber = json_log_subscriber(tracing_subscriber::EnvFilter::new("info"), move || writer.clone());
        // While one dispatcher exists, tracing-core takes a callsite's interest from the
        // registering thread's own subscriber alone: a test on another thread, without one,
        // that panics first would register `panic_response`'s event as never wanted, and a
        // test here would miss its line. With a second dispatcher alive it asks every live one
        // (and the one set here makes it ask again about callsites registered before).
        let second = tracing::Dispatch::new(tracing_subscriber::registry());
        CapturedLog {
            log,
            _default: tracing::subscriber::set_default(subscriber),
            _second: second,
        }
    }

    #[tokio::test]
    async fn every_answer_is_logged_once_as_one_flat_line_and_a_panic_names_its_request() {
        let captured = capture_log();
        let log = &captured.log;
        let app = faulty_app();
        let sent = [
            ("/ok", "lb-1", 200),
            ("/fault/panic", "lb-2", 500),
            ("/nowhere", "lb-3", 404),
            ("/ok", "<script>", 200),
        ];
        let mut ids = Vec::new();
        for (path, id, status) in sent {
            let response = call(&app, path, Some(id)).await;
            assert_eq!(response.status().as_u16(), status, "{path}");
            ids.push(response.headers()["x-request-id"].to_str().unwrap().to_string());
        }
        let text = log.text();
        let lines: Vec<serde_json::Value> = text.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
        let answered: Vec<_> = lines.iter().filter(|l| l["message"] == "answered").collect();
        assert_eq!(answered.len(), sent.len(), "{text}");
        for (((path, _, status), id), line) in sent.iter().zip(&ids).zip(&answered) {
            assert_eq!(line["target"], "urdfkin::access", "{line}");
            assert_eq!(line["method"], "GET", "{line}");
            assert_eq!(line["path"], *path, "{line}");
            assert_eq!(line["status"], *status, "{line}");
            assert_eq!(
                line["request_id"],
                id.as_str(),
                "the id the answer went out with: {line}"
            );
            assert_eq!(line["client"], "-", "no connection, no address: {line}");
            assert!(line["latency_us"].is_u64(), "{line}");
            assert!(line.get("span").is_none(), "the line is flat: {line}");
        }
        assert_ne!(ids[3], "<script>", "an unsafe id is replaced before it is logged");
        let panics: Vec<_> = lines.iter().filter(|l| l["message"] == "handler panicked").collect();
        assert_eq!(panics.len(), 1, "{text}");
        assert_eq!(panics[0]["span"]["request_id"], "lb-2", "{}", panics[0]);
    }

    /// A request dropped before its answer (the client went away) is logged once, as
    /// abandoned with status 499, its id and its latency; one answered is not.
    #[tokio::test]
    async fn a_request_whose_client_went_away_is_logged_as_abandoned() {
        let captured = capture_log();
        let log = &captured.log;
        let app = faulty_app();
        let hang = axum::http::Request::get("/fault/hang").header("x-request-id", "gone-1");
        let pending = app.clone().oneshot(hang.body(Body::empty()).unwrap());
        let waited = tokio::time::timeout(std::time::Duration::from_millis(20), pending).await;
        assert!(waited.is_err(), "the route never answers");
        assert_eq!(call(&app, "/ok", Some("here-1")).await.status(), StatusCode::OK);
        let text = log.text();
        let lines: Vec<serde_json::Value> = text.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
        let access: Vec<_> = lines.iter().filter(|l| l["target"] == "urdfkin::access").collect();
        assert_eq!(access.len(), 2, "{text}");
        let (gone, answered) = (access[0], access[1]);
        assert_eq!(
            gone["message"], "abandoned: the client went away before the answer",
            "{gone}"
        );
        assert_eq!(gone["status"], 499, "{gone}");
        assert_eq!(gone["path"], "/fault/hang", "{gone}");
        assert_eq!(gone["request_id"], "gone-1", "{gone}");
        assert!(gone["latency_us"].as_u64().unwrap() >= 20_000, "{gone}");
        assert_eq!(answered["message"], "answered", "{answered}");
        assert_eq!(answered["request_id"], "here-1", "{answered}");
    }

    #[tokio::test]
    async fn request_ids_are_made_or_echoed_when_sane() {
        let app = faulty_app();
        let a = call(&app, "/ok", None).await.headers()["x-request-id"].clone();
        let b = call(&app, "/ok", None).await.headers()["x-request-id"].clone();
        assert_ne!(a, b);
        let echoed = call(&app, "/ok", Some("lb-1234.abc")).await;
        assert_eq!(echoed.headers()["x-request-id"], "lb-1234.abc");
        let replaced = call(&app, "/ok", Some("<script>")).await;
        assert_ne!(replaced.headers()["x-request-id"], "<script>");
    }
}
