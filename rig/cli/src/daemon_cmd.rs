//! `rig daemon` and its clients: `rig submit`, `rig status`, `rig cancel`,
//! `rig watch`. The clients talk to the daemon at `--daemon URL` or
//! `RIG_DAEMON` (default http://127.0.0.1:7878), with `--token` or
//! `RIG_DAEMON_TOKEN` when it needs one.

use crate::signals::shutdown_signal;
use crate::table::Table;
use anyhow::{Context, Result, bail};
use clap::Args;
use rig_daemon::DaemonConfig;
use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

/// Options of `rig daemon`.
#[derive(Debug, Args)]
pub struct DaemonArgs {
    /// Address to listen on (loopback unless a token is given).
    #[arg(long, default_value = "127.0.0.1:7878")]
    listen: SocketAddr,
    /// Runs directory; the queue lives in its daemon/ folder.
    #[arg(long, default_value = "runs")]
    runs: PathBuf,
    /// Token every request must carry.
    #[arg(long, env = "RIG_DAEMON_TOKEN")]
    token: Option<String>,
    /// Directories submitted paths may be in (default: the current one).
    #[arg(long)]
    allow: Vec<PathBuf>,
    /// Seconds a client has to send a request's headers after it connects
    /// or after its last answer (slow or idle connections are closed).
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..=3600))]
    header_timeout_s: u64,
}

/// Where the daemon is.
#[derive(Debug, Args)]
pub struct Client {
    /// The daemon's URL.
    #[arg(long, env = "RIG_DAEMON", default_value = "http://127.0.0.1:7878")]
    daemon: String,
    /// Its token, if it needs one.
    #[arg(long, env = "RIG_DAEMON_TOKEN")]
    token: Option<String>,
}

/// Options of `rig submit`.
#[derive(Debug, Args)]
pub struct SubmitArgs {
    /// Campaign file.
    file: PathBuf,
    /// Station file (default: the campaign's, else the emulated one).
    #[arg(long)]
    station: Option<PathBuf>,
    #[command(flatten)]
    client: Client,
}

/// Options of `rig status`.
#[derive(Debug, Args)]
pub struct JobArgs {
    /// The campaign's id (all of them when left out).
    id: Option<String>,
    #[command(flatten)]
    client: Client,
}

/// Options of `rig cancel` and `rig watch`.
#[derive(Debug, Args)]
pub struct OneJobArgs {
    /// The campaign's id, as `rig submit` or `rig status` shows it.
    id: String,
    #[command(flatten)]
    client: Client,
}

/// Run the daemon until Ctrl-C or SIGTERM.
pub fn daemon(args: DaemonArgs) -> Result<ExitCode> {
    let allowed = if args.allow.is_empty() {
        vec![std::env::current_dir()?]
    } else {
        args.allow.clone()
    };
    std::fs::create_dir_all(&args.runs)
        .with_context(|| format!("creating {}", args.runs.display()))?;
    let mut allowed = allowed;
    allowed.push(args.runs.clone());
    let config = DaemonConfig {
        listen: args.listen,
        runs: args.runs.canonicalize()?,
        token: args.token,
        allowed,
        base: std::env::current_dir()?,
        header_timeout: std::time::Duration::from_secs(args.header_timeout_s),
    };
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    runtime.block_on(rig_daemon::serve(config, shutdown_signal()))?;
    eprintln!("rig daemon: stopped");
    Ok(ExitCode::SUCCESS)
}

impl Client {
    fn agent(&self) -> ureq::Agent {
        ureq::Agent::config_builder()
            .http_status_as_error(false)
            .timeout_global(Some(Duration::from_secs(30)))
            .build()
            .into()
    }

    fn url(&self, path: &str) -> String {
        format!("{}{path}", self.daemon.trim_end_matches('/'))
    }

    fn auth(&self) -> Option<String> {
        self.token.as_ref().map(|t| format!("Bearer {t}"))
    }

    fn no_daemon(&self, e: ureq::Error) -> anyhow::Error {
        anyhow::anyhow!(
            "no daemon answers at {} ({e}); start one with: rig daemon",
            self.daemon
        )
    }

    /// GET or POST `path`; the JSON answer, or its error message.
    fn call(&self, method: &str, path: &str, body: Option<Value>) -> Result<Value> {
        let agent = self.agent();
        let url = self.url(path);
        let response = match (method, body) {
            ("POST", Some(b)) => {
                let mut r = agent.post(&url).header("Content-Type", "application/json");
                if let Some(a) = self.auth() {
                    r = r.header("Authorization", &a);
                }
                r.send(b.to_string())
            }
            ("POST", None) => {
                let mut r = agent.post(&url);
                if let Some(a) = self.auth() {
                    r = r.header("Authorization", &a);
                }
                r.send_empty()
            }
            _ => {
                let mut r = agent.get(&url);
                if let Some(a) = self.auth() {
                    r = r.header("Authorization", &a);
                }
                r.call()
            }
        };
        let mut response = response.map_err(|e| self.no_daemon(e))?;
        let status = response.status();
        let text = response.body_mut().read_to_string().unwrap_or_default();
        let value: Value = serde_json::from_str(&text).unwrap_or(Value::String(text));
        if !status.is_success() {
            bail!(
                "daemon: {}",
                value["error"].as_str().unwrap_or(&value.to_string())
            );
        }
        Ok(value)
    }
}

fn job_row(j: &Value) -> Vec<String> {
    let progress = j["progress"]
        .as_object()
        .map(|p| {
            format!(
                "{}: {}",
                p["protocol"].as_str().unwrap_or(""),
                p["what"].as_str().unwrap_or("")
            )
        })
        .unwrap_or_default();
    vec![
        j["id"].as_str().unwrap_or("").into(),
        j["campaign"].as_str().unwrap_or("").into(),
        j["state"].as_str().unwrap_or("").into(),
        progress,
        j["run_dir"].as_str().unwrap_or("").into(),
    ]
}

/// Submit a campaign.
pub fn submit(args: SubmitArgs) -> Result<ExitCode> {
    let file = args
        .file
        .canonicalize()
        .with_context(|| format!("{}: cannot read", args.file.display()))?;
    let mut body = serde_json::json!({"campaign": file});
    if let Some(s) = &args.station {
        body["station"] = serde_json::json!(
            s.canonicalize()
                .with_context(|| format!("{}: cannot read", s.display()))?
        );
    }
    let job = args.client.call("POST", "/campaigns", Some(body))?;
    println!(
        "{} {}",
        job["id"].as_str().unwrap_or(""),
        job["state"].as_str().unwrap_or("")
    );
    Ok(ExitCode::SUCCESS)
}

/// Show one campaign, or all.
pub fn status(args: JobArgs) -> Result<ExitCode> {
    let mut t = Table::new(&["id", "campaign", "state", "doing", "run directory"]);
    match &args.id {
        Some(id) => {
            let j = args.client.call("GET", &format!("/campaigns/{id}"), None)?;
            t.row(job_row(&j));
            print!("{}", t.render());
            if let Some(m) = j["message"].as_str() {
                println!("{m}");
            }
        }
        None => {
            let all = args.client.call("GET", "/campaigns", None)?;
            for j in all["campaigns"].as_array().into_iter().flatten() {
                t.row(job_row(j));
            }
            print!("{}", t.render());
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// Cancel a campaign.
pub fn cancel(args: OneJobArgs) -> Result<ExitCode> {
    let id = args.id.clone();
    let r = args
        .client
        .call("POST", &format!("/campaigns/{id}/cancel"), None)?;
    println!("{id} {}", r["state"].as_str().unwrap_or(""));
    Ok(ExitCode::SUCCESS)
}

/// Print a line of `rig watch`; a reader that went away (`| head`) ends
/// the watch quietly instead of a panic.
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        if writeln!(std::io::stdout(), $($arg)*).is_err() {
            return Ok(ExitCode::SUCCESS);
        }
    }};
}

/// Follow a campaign's progress until it ends.
pub fn watch(args: OneJobArgs) -> Result<ExitCode> {
    let id = args.id.clone();
    let agent: ureq::Agent = ureq::Agent::config_builder()
        .http_status_as_error(false)
        .build()
        .into();
    let mut request = agent.get(args.client.url(&format!("/campaigns/{id}/events")));
    if let Some(a) = args.client.auth() {
        request = request.header("Authorization", &a);
    }
    let mut response = request.call().map_err(|e| args.client.no_daemon(e))?;
    if !response.status().is_success() {
        // The daemon's own words, as rig status and rig cancel give them.
        let text = response.body_mut().read_to_string().unwrap_or_default();
        let value: Value = serde_json::from_str(&text).unwrap_or_default();
        bail!(
            "daemon: {}",
            value["error"]
                .as_str()
                .map_or_else(|| response.status().to_string(), String::from)
        );
    }
    let mut last = String::new();
    for line in BufReader::new(response.into_body().into_reader()).lines() {
        let line = line?;
        let Some(data) = line.strip_prefix("data:") else {
            continue;
        };
        let event: Value = serde_json::from_str(data.trim()).unwrap_or_default();
        match event["event"].as_str() {
            Some("state") => {
                last = event["job"]["state"].as_str().unwrap_or("").to_string();
                say!("{id}: {last}");
                if matches!(last.as_str(), "finished" | "failed" | "cancelled") {
                    if let Some(m) = event["job"]["message"].as_str() {
                        say!("{m}");
                    }
                    break;
                }
            }
            Some("step") => say!(
                "  {}: {}",
                event["progress"]["protocol"].as_str().unwrap_or(""),
                event["progress"]["what"].as_str().unwrap_or("")
            ),
            Some("trial") => say!(
                "    trial {} -> {:.2} {}",
                event["trial"],
                event["result"].as_f64().unwrap_or(f64::NAN),
                event["unit"].as_str().unwrap_or("")
            ),
            Some("telemetry") => {
                let yaw = event["yaw_deg"]
                    .as_array()
                    .map(|a| a.iter().filter_map(Value::as_f64).collect::<Vec<_>>())
                    .unwrap_or_default();
                let (lo, hi) = yaw
                    .iter()
                    .fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(*v), b.max(*v)));
                if !yaw.is_empty() {
                    say!(
                        "    telemetry: {} samples, yaw {lo:.1} to {hi:.1}°",
                        event["samples"]
                    );
                }
            }
            Some("prompt") => say!(
                "  operator: {} [{}] (answer in the console at {}/, or at the daemon's terminal)",
                event["prompt"]["text"].as_str().unwrap_or(""),
                event["prompt"]["choices"]
                    .as_array()
                    .map(|c| c
                        .iter()
                        .filter_map(Value::as_str)
                        .collect::<Vec<_>>()
                        .join("/"))
                    .unwrap_or_default(),
                args.client.daemon.trim_end_matches('/')
            ),
            Some("prompt_closed") => say!(
                "  operator: {}{}",
                event["how"].as_str().unwrap_or(""),
                event["answer"]
                    .as_str()
                    .map(|a| format!(
                        " {a} (from the {})",
                        event["source"].as_str().unwrap_or("?")
                    ))
                    .unwrap_or_default()
            ),
            Some("end") => break,
            _ => {}
        }
    }
    Ok(if last == "finished" {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
