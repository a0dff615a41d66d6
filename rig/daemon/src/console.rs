//! The web console: one page, its script and its style, embedded in the
//! binary (nothing is fetched from anywhere at run time), and the routes
//! only the console needs: the campaign and station files a submission may
//! name, the devices and who holds them, a job's live view, and answering
//! an operator prompt. The page reaches the API like any client, with the
//! token as a header; the API's Origin and content-type rules keep other
//! sites' pages from using it.

use crate::api::{App, error, find, unknown_id};
use axum::Json;
use axum::extract::{Path as UrlPath, Request, State as AppState};
use axum::http::{StatusCode, header};
use axum::response::{IntoResponse, Response};
use serde::Deserialize;
use serde_json::json;
use std::path::Path;

const PAGE: &str = include_str!("console/index.html");
const SCRIPT: &str = include_str!("console/console.js");
const STYLE: &str = include_str!("console/console.css");

/// What the page may load and talk to: itself only. Inline styles are
/// allowed for the report, which is shown in a sandboxed frame with no
/// scripts; no inline script runs anywhere.
const POLICY: &str = "default-src 'none'; script-src 'self'; style-src 'self' 'unsafe-inline'; img-src 'self' data:; connect-src 'self'; frame-src 'self'; base-uri 'none'; form-action 'none'; frame-ancestors 'none'";

fn asset(kind: &'static str, body: &'static str) -> Response {
    (
        [
            (header::CONTENT_TYPE, kind),
            (header::CONTENT_SECURITY_POLICY, POLICY),
            (header::X_CONTENT_TYPE_OPTIONS, "nosniff"),
            (header::REFERRER_POLICY, "no-referrer"),
            (header::CACHE_CONTROL, "no-cache"),
        ],
        body,
    )
        .into_response()
}

/// `GET /`: the console.
pub(crate) async fn page() -> Response {
    asset("text/html; charset=utf-8", PAGE)
}

/// `GET /console.js`.
pub(crate) async fn script() -> Response {
    asset("text/javascript; charset=utf-8", SCRIPT)
}

/// `GET /console.css`.
pub(crate) async fn style() -> Response {
    asset("text/css; charset=utf-8", STYLE)
}

/// How far the file list looks: folders deep, folders read and files
/// looked at, at most; a listing must stay quick whatever `--allow` names.
const FILE_DEPTH: usize = 3;
const MAX_FOLDERS: usize = 200;
const MAX_FILES: usize = 500;

/// `GET /files`: the campaign and station files inside the allowed folders
/// (not the runs folder, whose every run keeps copies), as paths a
/// submission may give.
pub(crate) async fn files(AppState(app): AppState<App>) -> Response {
    let listed = tokio::task::spawn_blocking(move || list_files(&app)).await;
    match listed {
        Ok(v) => Json(v).into_response(),
        Err(_) => error(
            StatusCode::INTERNAL_SERVER_ERROR,
            "the files could not be listed",
        ),
    }
}

fn list_files(app: &App) -> serde_json::Value {
    let mut campaigns = Vec::new();
    let mut stations = Vec::new();
    let (mut folders, mut files) = (0, 0);
    let mut truncated = false;
    'walk: for root in app.allowed.iter() {
        if root.starts_with(app.runs.as_ref()) {
            continue;
        }
        let mut stack = vec![(root.clone(), 0)];
        while let Some((dir, depth)) = stack.pop() {
            folders += 1;
            if folders > MAX_FOLDERS {
                truncated = true;
                break 'walk;
            }
            let Ok(entries) = std::fs::read_dir(&dir) else {
                continue;
            };
            let mut entries: Vec<std::fs::DirEntry> = entries.filter_map(Result::ok).collect();
            entries.sort_by_key(|e| e.file_name());
            for entry in entries {
                let path = entry.path();
                let name = entry.file_name();
                let name = name.to_str().unwrap_or("");
                if name.starts_with('.') || name == "target" || path.starts_with(app.runs.as_ref())
                {
                    continue;
                }
                // The entry itself, not what a link points at: a link to a
                // folder is not walked (no loops), a link to a file is
                // offered only if it resolves inside an allowed folder.
                let Ok(kind) = entry.file_type() else {
                    continue;
                };
                if kind.is_dir() {
                    if depth + 1 < FILE_DEPTH {
                        stack.push((path, depth + 1));
                    }
                    continue;
                }
                if !name.ends_with(".toml") {
                    continue;
                }
                files += 1;
                if files > MAX_FILES {
                    truncated = true;
                    break 'walk;
                }
                let Ok(real) = app.confine(&path) else {
                    continue;
                };
                // A look at the tables is enough to offer the file; the
                // submission checks it in full. Read as every fixture is:
                // a regular file only, and capped.
                let Ok(text) = rig_campaign::fixtures::read(&real) else {
                    continue;
                };
                let shown = shown_path(app, &path);
                if text.contains("[[protocol]]") {
                    campaigns.push(shown);
                } else if text.contains("[robot]") || text.contains("[dynamometer]") {
                    stations.push(shown);
                }
            }
        }
    }
    campaigns.sort();
    stations.sort();
    json!({
        "campaigns": campaigns,
        "stations": stations,
        "default_station": rig_campaign::station::DEFAULT_STATION,
        "truncated": truncated,
    })
}

/// `path` relative to the daemon's base folder where it is inside it.
fn shown_path(app: &App, path: &Path) -> String {
    path.strip_prefix(app.base.as_ref())
        .unwrap_or(path)
        .display()
        .to_string()
}

/// `GET /devices`: every device a job names, and the running job holding it.
pub(crate) async fn devices(AppState(app): AppState<App>) -> Response {
    let devices = app.shared.lock().expect("daemon lock").devices();
    let rows: Vec<_> = devices
        .into_iter()
        .map(|(device, holder)| json!({"device": device, "busy": holder.is_some(), "job": holder}))
        .collect();
    Json(json!({"devices": rows})).into_response()
}

/// `GET /campaigns/{id}/live`: the results table so far, the last trial's
/// figures and the prompt waiting, for a page that opens mid-run.
pub(crate) async fn live(AppState(app): AppState<App>, UrlPath(id): UrlPath<String>) -> Response {
    let job = match find(&app, &id) {
        Ok(j) => j,
        Err(r) => return r,
    };
    let s = app.shared.lock().expect("daemon lock");
    let live = s.live.get(&id);
    Json(json!({
        "id": id,
        "rows": live.map(|l| l.rows()).unwrap_or_default(),
        "plot": live.and_then(|l| l.last_plot.clone()),
        "prompt": job.prompt,
    }))
    .into_response()
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Reply {
    prompt: u64,
    answer: String,
}

/// `POST /campaigns/{id}/prompt` with `{"prompt": <id>, "answer": "<choice>"}`:
/// answer the job's waiting operator prompt. A browser's answer is
/// journaled as from the browser, any other client's as from an HTTP client.
pub(crate) async fn answer(
    AppState(app): AppState<App>,
    UrlPath(id): UrlPath<String>,
    request: Request,
) -> Response {
    // Fetch metadata and an Origin come only from browsers.
    let headers = request.headers();
    let source = if headers.contains_key("sec-fetch-mode") || headers.contains_key(header::ORIGIN) {
        "browser"
    } else {
        "http client"
    };
    let body = match crate::api::body_of(request, 4096).await {
        Ok(b) => b,
        Err(r) => return r,
    };
    let reply: Reply = match serde_json::from_slice(&body) {
        Ok(r) => r,
        Err(e) => {
            return error(
                StatusCode::BAD_REQUEST,
                format!(
                    "request body is not an answer ({e}): send {{\"prompt\": <its id>, \"answer\": \"<one of its choices>\"}}"
                ),
            );
        }
    };
    let mut s = app.shared.lock().expect("daemon lock");
    if !s.jobs.contains_key(&id) {
        return unknown_id(&id);
    }
    let Some(open) = s.prompts.get(&reply.prompt).filter(|p| p.job == id) else {
        let waiting = s
            .jobs
            .get(&id)
            .and_then(|j| j.prompt.as_ref())
            .map(|p| p.id);
        return error(
            StatusCode::CONFLICT,
            match waiting {
                Some(w) => format!(
                    "prompt {} of campaign {id} is not waiting (it was answered, timed out or withdrawn); the one waiting is {w}",
                    reply.prompt
                ),
                None => format!("campaign {id} has no prompt waiting for an answer"),
            },
        );
    };
    if !open.prompt.choices.contains(&reply.answer) {
        return error(
            StatusCode::UNPROCESSABLE_ENTITY,
            format!(
                "{:?} is not an answer to prompt {}: give one of {}",
                rig_campaign::plan::shown(&reply.answer),
                reply.prompt,
                open.prompt.choices.join(", ")
            ),
        );
    }
    let sent = open.reply.send(rig_campaign::operator::Answer {
        choice: reply.answer.clone(),
        source: source.into(),
    });
    // The waiting trial takes it (or has just timed out, which its close
    // will say); either way this prompt is not answered twice, and the job
    // no longer shows it as waiting.
    s.prompts.remove(&reply.prompt);
    if let Some(j) = s.jobs.get_mut(&id)
        && j.prompt.as_ref().is_some_and(|p| p.id == reply.prompt)
    {
        j.prompt = None;
    }
    drop(s);
    match sent {
        Ok(()) => Json(
            json!({"id": id, "prompt": reply.prompt, "answer": reply.answer, "source": source}),
        )
        .into_response(),
        Err(_) => error(
            StatusCode::CONFLICT,
            format!("prompt {} is no longer waiting", reply.prompt),
        ),
    }
}
