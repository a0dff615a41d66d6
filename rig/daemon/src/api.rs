//! The daemon's HTTP+JSON API (axum on tokio): submit a campaign (a path or
//! a TOML body, with an optional station), list and show campaigns, cancel
//! one, fetch its report, and follow its progress as server-sent events.
//! Loopback by default; any other address needs a token that every request
//! must carry. Bodies are size-limited, submitted paths must stay inside the
//! allowed directories, and every bad request gets a 4xx JSON error.

use crate::jobs::{self, Inner, Job, Shared, State};
use axum::extract::{DefaultBodyLimit, Path as UrlPath, Query, Request, State as AppState};
use axum::http::{HeaderMap, StatusCode, header};
use axum::middleware::{self, Next};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use rig_campaign::plan::shown;
use rig_campaign::store::utc_iso;
use rig_campaign::{load_campaign, load_station};
use serde::Deserialize;
use serde_json::json;
use std::collections::HashMap;
use std::io::Write;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, SystemTime};

/// Largest request body, bytes.
pub const BODY_LIMIT: usize = 256 * 1024;

/// How long a submission's body may take to arrive.
pub const BODY_TIMEOUT: Duration = Duration::from_secs(10);

/// How to run the daemon.
#[derive(Debug, Clone)]
pub struct DaemonConfig {
    /// Address to listen on.
    pub listen: SocketAddr,
    /// Runs directory (the queue lives in `daemon/` inside it).
    pub runs: PathBuf,
    /// Token every request must carry (`Authorization: Bearer …`).
    pub token: Option<String>,
    /// Directories submitted paths must stay inside.
    pub allowed: Vec<PathBuf>,
    /// What relative paths (and the default station) are relative to.
    pub base: PathBuf,
    /// How long a client has to send a request's headers
    /// ([`crate::listen::HEADER_TIMEOUT`] by default).
    pub header_timeout: Duration,
}

#[derive(Clone)]
pub(crate) struct App {
    pub(crate) shared: Shared,
    pub(crate) token: Option<Arc<str>>,
    pub(crate) allowed: Arc<Vec<PathBuf>>,
    pub(crate) base: Arc<PathBuf>,
    pub(crate) runs: Arc<PathBuf>,
}

pub(crate) fn error(status: StatusCode, message: impl Into<String>) -> Response {
    (status, Json(json!({"error": message.into()}))).into_response()
}

async fn auth(AppState(app): AppState<App>, request: Request, next: Next) -> Response {
    if let Some(token) = &app.token {
        let given = request
            .headers()
            .get(header::AUTHORIZATION)
            .and_then(|v| v.to_str().ok())
            .and_then(|v| v.strip_prefix("Bearer "));
        if given != Some(token.as_ref()) {
            return error(
                StatusCode::UNAUTHORIZED,
                "this daemon needs a token: send Authorization: Bearer <token>",
            );
        }
    }
    next.run(request).await
}

/// Requests that change something must come from rig's own clients, not
/// from a web page the operator happens to visit: a foreign `Origin` (or a
/// browser's cross-site `Sec-Fetch-Site`) is refused, and a body must be
/// `application/json`, which no page can send across origins without the
/// daemon's consent (it gives none: there are no CORS headers).
async fn browser_guard(AppState(app): AppState<App>, request: Request, next: Next) -> Response {
    let method = request.method().clone();
    // Without a token the daemon is for this machine only, and answers
    // only requests addressed to a loopback name: a page whose own name
    // was re-pointed at 127.0.0.1 (DNS rebinding) is not one of them.
    if app.token.is_none() {
        let host = request
            .headers()
            .get(header::HOST)
            .and_then(|v| v.to_str().ok())
            .unwrap_or("");
        let name = match host.strip_prefix('[') {
            Some(v6) => v6.split(']').next().unwrap_or(""),
            None => host.rsplit_once(':').map_or(host, |(n, _)| n),
        };
        if !matches!(name, "127.0.0.1" | "localhost" | "::1") {
            return error(
                StatusCode::FORBIDDEN,
                format!(
                    "Host {:?} is not this machine's loopback: a daemon without a token answers only requests to 127.0.0.1, localhost or [::1]",
                    shown(host)
                ),
            );
        }
    }
    // A body announced over the limit is refused before a byte of it is
    // waited for.
    let announced = request
        .headers()
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.trim().parse::<u64>().ok());
    if announced.is_some_and(|n| n > BODY_LIMIT as u64) {
        return error(
            StatusCode::PAYLOAD_TOO_LARGE,
            format!(
                "the body announces {} bytes: at most {BODY_LIMIT}",
                announced.unwrap_or(0)
            ),
        );
    }
    if matches!(
        method,
        axum::http::Method::GET | axum::http::Method::HEAD | axum::http::Method::OPTIONS
    ) {
        return next.run(request).await;
    }
    let headers = request.headers();
    let text = |name: header::HeaderName| {
        headers
            .get(name)
            .map(|v| v.to_str().unwrap_or("(not text)").to_string())
    };
    if let Some(origin) = text(header::ORIGIN) {
        // The page's own origin, over plain HTTP or through a proxy that
        // adds TLS in front of the daemon.
        let host = text(header::HOST).unwrap_or_default();
        let own = origin
            .strip_prefix("http://")
            .or_else(|| origin.strip_prefix("https://"))
            .is_some_and(|h| !host.is_empty() && h == host);
        if !own {
            return error(
                StatusCode::FORBIDDEN,
                format!(
                    "{method} from a web page of another origin ({origin}) is refused: this daemon takes commands from rig's clients (rig submit, rig cancel) or scripts that send no Origin"
                ),
            );
        }
    }
    if let Some(site) = text(header::HeaderName::from_static("sec-fetch-site"))
        && site != "same-origin"
        && site != "none"
    {
        return error(
            StatusCode::FORBIDDEN,
            format!("{method} from a {site} web page is refused"),
        );
    }
    let has_body = text(header::TRANSFER_ENCODING).is_some()
        || text(header::CONTENT_LENGTH).is_some_and(|n| n.trim() != "0");
    let json = text(header::CONTENT_TYPE).is_some_and(|t| {
        t.split(';')
            .next()
            .is_some_and(|m| m.trim().eq_ignore_ascii_case("application/json"))
    });
    if has_body && !json {
        return error(
            StatusCode::UNSUPPORTED_MEDIA_TYPE,
            "send the body as Content-Type: application/json",
        );
    }
    next.run(request).await
}

/// Every error the routes give is a JSON error: a refusal axum writes
/// itself (a path or query that cannot be decoded, say) as plain text is
/// rewrapped as `{"error": "<its text>"}`.
async fn errors_as_json(request: Request, next: Next) -> Response {
    let response = next.run(request).await;
    let status = response.status();
    let is_json = response
        .headers()
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|t| t.starts_with("application/json") || t.starts_with("text/event-stream"));
    if !(status.is_client_error() || status.is_server_error()) || is_json {
        return response;
    }
    let text = axum::body::to_bytes(response.into_body(), 64 * 1024)
        .await
        .map(|b| String::from_utf8_lossy(&b).trim().to_string())
        .unwrap_or_default();
    let reason = status
        .canonical_reason()
        .unwrap_or("refused")
        .to_lowercase();
    error(
        status,
        if text.is_empty() {
            reason
        } else {
            format!("{reason}: {text}")
        },
    )
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Submit {
    campaign: Option<String>,
    campaign_toml: Option<String>,
    station: Option<String>,
}

impl App {
    /// `path` resolved (symlinks too) and checked to be inside an allowed
    /// directory; the message never quotes the file.
    pub(crate) fn confine(&self, path: &Path) -> Result<PathBuf, (StatusCode, String)> {
        let joined = if path.is_absolute() {
            path.to_path_buf()
        } else {
            self.base.join(path)
        };
        let outside = || {
            (
                StatusCode::FORBIDDEN,
                format!(
                    "{}: outside the directories this daemon may read (--allow)",
                    shown(&path.display().to_string())
                ),
            )
        };
        let inside = |p: &Path| self.allowed.iter().any(|root| p.starts_with(root));
        match joined.canonicalize() {
            Ok(real) if inside(&real) => Ok(real),
            Ok(_) => Err(outside()),
            // Whether a file outside exists is not told either: only a
            // path that would lie inside is reported as missing.
            Err(e) => {
                let lexical = rig_campaign::fixtures::relative_to(&joined.join("x"), Path::new(""));
                if inside(&lexical) {
                    Err((
                        StatusCode::BAD_REQUEST,
                        format!(
                            "{}: {}",
                            shown(&path.display().to_string()),
                            e.to_string().to_lowercase()
                        ),
                    ))
                } else {
                    Err(outside())
                }
            }
        }
    }

    /// `path` confined, as an answer when it is not.
    fn allowed_path(&self, path: &str) -> Result<PathBuf, Response> {
        self.confine(Path::new(path))
            .map_err(|(status, message)| error(status, message))
    }

    /// A station a submission names, and every file it would read, each
    /// confined before anything reads it.
    fn allowed_station(&self, path: &Path) -> Result<PathBuf, Response> {
        let station = self
            .confine(path)
            .map_err(|(status, message)| error(status, message))?;
        let mut refused = None;
        let gated = rig_campaign::station::gate_station_files(&station, &mut |file| {
            self.confine(file).map(|_| ()).map_err(|(status, message)| {
                refused = Some(status);
                message
            })
        });
        if let Err(message) = gated {
            return Err(error(
                refused.unwrap_or(StatusCode::UNPROCESSABLE_ENTITY),
                message,
            ));
        }
        let ports = rig_campaign::station::serial_ports(&station)
            .map_err(|m| error(StatusCode::UNPROCESSABLE_ENTITY, m))?;
        for (key, port) in ports {
            self.allowed_port(&port).map_err(|why| {
                error(
                    StatusCode::FORBIDDEN,
                    format!("{key} = {:?}: {why}", shown(&port)),
                )
            })?;
        }
        Ok(station)
    }

    /// A serial port a submission may have the daemon open: a character
    /// device that is a serial adapter's (`/dev/ttyUSB*`, `/dev/ttyACM*`,
    /// `/dev/ttyS*`, `/dev/serial/…`), or one inside an `--allow` folder
    /// (give `--allow /dev/pts` for the emulator's pseudo-terminals). Never a
    /// terminal someone is typing at, and never a plain file.
    fn allowed_port(&self, port: &str) -> Result<(), String> {
        use std::os::unix::fs::FileTypeExt;
        let real = Path::new(port)
            .canonicalize()
            .map_err(|_| "no such serial port on this machine".to_string())?;
        let is_char = std::fs::metadata(&real).is_ok_and(|m| m.file_type().is_char_device());
        if !is_char {
            return Err("not a serial device (a character device)".into());
        }
        let name = real.display().to_string();
        let adapter = [
            "/dev/ttyUSB",
            "/dev/ttyACM",
            "/dev/ttyS",
            "/dev/ttyAMA",
            "/dev/serial/",
        ]
        .iter()
        .any(|prefix| name.starts_with(prefix))
            || Path::new(port).starts_with("/dev/serial");
        if adapter || self.allowed.iter().any(|root| real.starts_with(root)) {
            Ok(())
        } else {
            Err(format!(
                "{name} is no serial adapter this daemon may open (give --allow with its folder, e.g. --allow /dev/pts for a pseudo-terminal)"
            ))
        }
    }
}

/// A request's body, whole, of at most `limit` bytes, and within its
/// deadline: a client that announces a body and sends it a byte at a time
/// is cut off.
pub(crate) async fn body_of(request: Request, limit: usize) -> Result<axum::body::Bytes, Response> {
    let read = axum::body::to_bytes(request.into_body(), limit);
    match tokio::time::timeout(BODY_TIMEOUT, read).await {
        Ok(Ok(b)) => Ok(b),
        Ok(Err(e)) => Err(error(
            StatusCode::PAYLOAD_TOO_LARGE,
            format!("request body: {e} (at most {limit} bytes)"),
        )),
        Err(_) => Err(error(
            StatusCode::REQUEST_TIMEOUT,
            format!(
                "request body: not all there within {} s",
                BODY_TIMEOUT.as_secs()
            ),
        )),
    }
}

async fn submit(AppState(app): AppState<App>, request: Request) -> Response {
    let body = match body_of(request, BODY_LIMIT).await {
        Ok(b) => b,
        Err(r) => return r,
    };
    // Parsing and checking files is work for a blocking thread: a big
    // submission must not stall the routes that answer everyone else.
    match tokio::task::spawn_blocking(move || accept(&app, &body)).await {
        Ok(response) => response,
        Err(_) => error(
            StatusCode::INTERNAL_SERVER_ERROR,
            "the submission could not be checked",
        ),
    }
}

/// Check a submission's body and queue it, or say why not.
fn accept(app: &App, body: &[u8]) -> Response {
    let request: Submit = match serde_json::from_slice(body) {
        Ok(r) => r,
        Err(e) => {
            return error(
                StatusCode::BAD_REQUEST,
                format!(
                    "request body is not a submission ({e}): send {{\"campaign\": \"protocols/x.toml\"}} or {{\"campaign_toml\": \"...\"}}, with an optional \"station\""
                ),
            );
        }
    };
    // The id is taken only once the submission is accepted, so a refused
    // one leaves nothing behind and uses up no id.
    let next_dir = app.shared.lock().expect("daemon lock").peek_dir();
    let (campaign_file, parsed) = match (&request.campaign, &request.campaign_toml) {
        (Some(path), None) => match app.allowed_path(path) {
            Ok(p) => {
                let parsed = load_campaign(&p);
                (p, parsed)
            }
            Err(r) => return r,
        },
        (None, Some(text)) => {
            let path = next_dir.join("campaign.toml");
            let parsed = rig_campaign::plan::parse_campaign(&path, text);
            (path, parsed)
        }
        _ => {
            return error(
                StatusCode::BAD_REQUEST,
                "give exactly one of \"campaign\" (a path) and \"campaign_toml\" (the file's text)",
            );
        }
    };
    let campaign = match parsed {
        Ok(c) => c,
        Err(e) => return error(StatusCode::UNPROCESSABLE_ENTITY, e.to_string()),
    };
    // A station the submission names (in the request or in the campaign)
    // is confined with everything it reads; the daemon's own default is
    // trusted.
    let station_file = match (&request.station, &campaign.station) {
        (Some(path), _) => match app.allowed_station(Path::new(path)) {
            Ok(p) => p,
            Err(r) => return r,
        },
        (None, Some(own)) => match app.allowed_station(own) {
            Ok(p) => p,
            Err(r) => return r,
        },
        (None, None) => app.base.join(rig_campaign::station::DEFAULT_STATION),
    };
    let station = match load_station(&station_file) {
        Ok(s) => s,
        Err(e) => return error(StatusCode::UNPROCESSABLE_ENTITY, e.to_string()),
    };
    if let Err(message) = campaign.check_station(&station) {
        return error(StatusCode::UNPROCESSABLE_ENTITY, message);
    }
    let (id, seq, dir) = app.shared.lock().expect("daemon lock").new_id();
    let campaign_file = match &request.campaign_toml {
        Some(text) => {
            let path = dir.join("campaign.toml");
            if let Err(e) = rig_campaign::store::write_atomic(&path, text.as_bytes()) {
                return error(
                    StatusCode::INSUFFICIENT_STORAGE,
                    format!("{}: {e}", path.display()),
                );
            }
            path
        }
        None => campaign_file,
    };
    let job = Job {
        id,
        seq,
        state: State::Queued,
        campaign_file,
        station_file,
        campaign: campaign.name.clone(),
        devices: jobs::devices(&station, &campaign),
        submitted_utc: utc_iso(SystemTime::now()),
        started_utc: None,
        finished_utc: None,
        run_dir: None,
        progress: None,
        message: None,
        exit_code: None,
        campaign_sha256: Some(rig_campaign::record::sha256_hex(campaign.text.as_bytes())),
        plan: jobs::plan(&campaign),
        prompt: None,
    };
    let job = jobs::submit(&app.shared, job);
    (StatusCode::CREATED, Json(job)).into_response()
}

async fn list(AppState(app): AppState<App>) -> Response {
    let s = app.shared.lock().expect("daemon lock");
    let mut jobs: Vec<&Job> = s.jobs.values().collect();
    jobs.sort_by_key(|j| j.seq);
    Json(json!({"campaigns": jobs})).into_response()
}

pub(crate) fn find(app: &App, id: &str) -> Result<Job, Response> {
    app.shared
        .lock()
        .expect("daemon lock")
        .jobs
        .get(id)
        .cloned()
        .ok_or_else(|| unknown_id(id))
}

/// The one answer for an id the daemon does not know, on every route.
pub(crate) fn unknown_id(id: &str) -> Response {
    error(
        StatusCode::NOT_FOUND,
        format!("no campaign {id:?}: GET /campaigns (or rig status) lists them"),
    )
}

async fn show(AppState(app): AppState<App>, UrlPath(id): UrlPath<String>) -> Response {
    match find(&app, &id) {
        Ok(job) => Json(job).into_response(),
        Err(r) => r,
    }
}

async fn cancel(AppState(app): AppState<App>, UrlPath(id): UrlPath<String>) -> Response {
    let was_queued = app
        .shared
        .lock()
        .expect("daemon lock")
        .jobs
        .get(&id)
        .is_some_and(|j| j.state == State::Queued);
    let state = app.shared.lock().expect("daemon lock").cancel(&id);
    match state {
        None => unknown_id(&id),
        Some(State::Running) => (StatusCode::ACCEPTED, Json(json!({"id": id, "state": "cancelling", "note": "the robot is stopped and the brake released before it reports cancelled"}))).into_response(),
        Some(State::Cancelled) if was_queued => Json(json!({"id": id, "state": "cancelled"})).into_response(),
        Some(state) => error(
            StatusCode::CONFLICT,
            format!("campaign {id} has already ended ({}): there is nothing to cancel", serde_json::to_value(state).ok().and_then(|v| v.as_str().map(String::from)).unwrap_or_default()),
        ),
    }
}

async fn report(
    AppState(app): AppState<App>,
    UrlPath(id): UrlPath<String>,
    Query(q): Query<HashMap<String, String>>,
) -> Response {
    let job = match find(&app, &id) {
        Ok(j) => j,
        Err(r) => return r,
    };
    let (file, kind) = match q.get("format").map(String::as_str) {
        None | Some("md") | Some("markdown") => ("report.md", "text/markdown; charset=utf-8"),
        Some("html") => ("report.html", "text/html; charset=utf-8"),
        Some(other) => {
            return error(
                StatusCode::BAD_REQUEST,
                format!("format={other} is unknown: give md or html"),
            );
        }
    };
    // A failed or cancelled run has a report too, which says in its first
    // lines that the run is incomplete.
    let ended = matches!(
        job.state,
        State::Finished | State::Failed | State::Cancelled
    );
    match job
        .run_dir
        .map(|d| d.join(file))
        .and_then(|p| std::fs::read_to_string(p).ok())
    {
        Some(text) if ended => (
            [
                (header::CONTENT_TYPE, kind),
                // A report is a document: it runs nothing and loads nothing
                // from elsewhere, and no other site's page frames it.
                (
                    header::CONTENT_SECURITY_POLICY,
                    "default-src 'none'; style-src 'unsafe-inline'; img-src data:; frame-ancestors 'none'",
                ),
                (header::X_CONTENT_TYPE_OPTIONS, "nosniff"),
            ],
            text,
        )
            .into_response(),
        _ => error(
            StatusCode::NOT_FOUND,
            format!("campaign {id} has no report yet (it is {:?})", job.state).to_lowercase(),
        ),
    }
}

async fn events(AppState(app): AppState<App>, UrlPath(id): UrlPath<String>) -> Response {
    let job = match find(&app, &id) {
        Ok(j) => j,
        Err(r) => return r,
    };
    let receiver = {
        let mut s = app.shared.lock().expect("daemon lock");
        s.streams
            .entry(id.clone())
            .or_insert_with(|| tokio::sync::broadcast::channel(256).0)
            .subscribe()
    };
    let first = json!({"event": "state", "job": job}).to_string();
    let ended = matches!(
        job.state,
        State::Finished | State::Failed | State::Cancelled
    );
    let stream = futures_util::stream::unfold(
        (Some(first), receiver, ended),
        |(first, mut rx, done)| async move {
            if let Some(f) = first {
                return Some((
                    Ok::<_, std::convert::Infallible>(Event::default().data(f)),
                    (None, rx, done),
                ));
            }
            if done {
                return None;
            }
            loop {
                match rx.recv().await {
                    Ok(data) => {
                        let end = data.contains("\"event\":\"end\"");
                        return Some((Ok(Event::default().data(data)), (None, rx, end)));
                    }
                    Err(tokio::sync::broadcast::error::RecvError::Lagged(_)) => continue,
                    Err(_) => return None,
                }
            }
        },
    );
    Sse::new(stream)
        .keep_alive(KeepAlive::new().interval(Duration::from_secs(10)))
        .into_response()
}

async fn not_found() -> Response {
    error(
        StatusCode::NOT_FOUND,
        "no such endpoint: see GET / (the console), GET /campaigns, POST /campaigns, /campaigns/{id}[/cancel|/report|/events|/live|/prompt], GET /files, GET /devices",
    )
}

async fn wrong_method() -> Response {
    error(
        StatusCode::METHOD_NOT_ALLOWED,
        "that method is not allowed here",
    )
}

async fn health(_: HeaderMap) -> Response {
    Json(json!({"ok": true, "version": env!("CARGO_PKG_VERSION")})).into_response()
}

/// The routes over `shared`: the API behind the token, and the console's
/// page and script, which hold no data and are served to anyone who may
/// reach the daemon (the page asks for the token and sends it as a header).
fn router(app: App) -> Router {
    let api = Router::new()
        .route("/health", get(health))
        .route("/campaigns", get(list).post(submit))
        .route("/campaigns/{id}", get(show))
        .route("/campaigns/{id}/cancel", post(cancel))
        .route("/campaigns/{id}/report", get(report))
        .route("/campaigns/{id}/events", get(events))
        .route("/campaigns/{id}/live", get(crate::console::live))
        .route("/campaigns/{id}/prompt", post(crate::console::answer))
        .route("/files", get(crate::console::files))
        .route("/devices", get(crate::console::devices))
        .fallback(not_found)
        .method_not_allowed_fallback(wrong_method)
        .layer(DefaultBodyLimit::max(BODY_LIMIT))
        .layer(middleware::from_fn_with_state(app.clone(), auth));
    Router::new()
        .route("/", get(crate::console::page))
        .route("/console.js", get(crate::console::script))
        .route("/console.css", get(crate::console::style))
        .merge(api)
        .layer(middleware::from_fn_with_state(app.clone(), browser_guard))
        .layer(middleware::from_fn(errors_as_json))
        .with_state(app)
}

/// A daemon that could not start or failed.
#[derive(Debug, thiserror::Error)]
pub enum DaemonError {
    /// Not on loopback without a token.
    #[error(
        "listening on {0} is not loopback: give --token (or RIG_DAEMON_TOKEN) that every request must carry"
    )]
    NeedsToken(SocketAddr),
    /// An `--allow` folder that is not there.
    #[error("--allow {}: {reason}: give a folder that exists", path.display())]
    Allow {
        /// The folder given.
        path: PathBuf,
        /// Why it cannot be used.
        reason: String,
    },
    /// An empty token, which nobody could be refused by.
    #[error(
        "the token is empty: give --token (or RIG_DAEMON_TOKEN) a secret of at least one character"
    )]
    EmptyToken,
    /// I/O.
    #[error("{0}")]
    Io(#[from] std::io::Error),
}

/// Run the daemon until `shutdown` resolves; then stop running campaigns
/// safely (resumable) and return.
pub async fn serve(
    config: DaemonConfig,
    shutdown: impl std::future::Future<Output = ()> + Send + 'static,
) -> Result<(), DaemonError> {
    if config.token.as_deref().is_some_and(|t| t.trim().is_empty()) {
        return Err(DaemonError::EmptyToken);
    }
    if !config.listen.ip().is_loopback() && config.token.is_none() {
        return Err(DaemonError::NeedsToken(config.listen));
    }
    let allowed: Vec<PathBuf> = config
        .allowed
        .iter()
        .map(|p| {
            p.canonicalize().map_err(|e| DaemonError::Allow {
                path: p.clone(),
                reason: e.to_string().to_lowercase(),
            })
        })
        .collect::<Result<_, _>>()?;
    let shared: Shared = Arc::new(Mutex::new(Inner::load(&config.runs)?));
    let recovered = jobs::recover(&shared);
    let listener = tokio::net::TcpListener::bind(config.listen).await?;
    let address = listener.local_addr()?;
    // Written so that a closed stdout or stderr never panics the daemon
    // (which would skip the safe shutdown below).
    let _ = writeln!(
        std::io::stdout(),
        "rig daemon: listening on http://{address}\nrig daemon: console at http://{address}/{}",
        if config.token.is_some() {
            " (it asks for the token)"
        } else {
            ""
        }
    )
    .and_then(|()| std::io::stdout().flush());
    let _ = writeln!(
        std::io::stderr(),
        "rig daemon: runs in {}; {} campaigns known{}",
        config.runs.display(),
        shared.lock().expect("daemon lock").jobs.len(),
        if recovered > 0 {
            format!(", {recovered} to resume")
        } else {
            String::new()
        }
    );

    let app = App {
        shared: shared.clone(),
        token: config.token.map(Into::into),
        allowed: Arc::new(allowed),
        base: Arc::new(config.base.clone()),
        runs: Arc::new(config.runs.clone()),
    };
    jobs::schedule(&shared);
    let stopping = shared.clone();
    crate::listen::serve(listener, router(app), config.header_timeout, async move {
        shutdown.await;
        stopping.lock().expect("daemon lock").shut_down();
        let _ = writeln!(
            std::io::stderr(),
            "rig daemon: stopping: running campaigns stop safely and resume on restart"
        );
        while stopping.lock().expect("daemon lock").running > 0 {
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    })
    .await?;
    Ok(())
}
