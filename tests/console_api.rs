//! The web console's routes without a browser (issue 19): the page and its
//! script are served to anyone who may reach the daemon, with a policy that
//! lets them load nothing from elsewhere, while the data behind them keeps
//! the token; an operator prompt is answered over HTTP, a wrong or stale
//! answer is refused with what would do, and the journal says where each
//! answer came from; the file list offers only what a submission may name.

mod common;
use common::daemon::*;
use common::*;

use serde_json::{Value, json};
use std::path::PathBuf;
use std::time::Duration;

fn get_with(url: &str, token: Option<&str>) -> (u16, String, Option<String>) {
    let mut request = agent().get(url);
    if let Some(t) = token {
        request = request.header("Authorization", &format!("Bearer {t}"));
    }
    let mut r = request.call().unwrap();
    let policy = r
        .headers()
        .get("content-security-policy")
        .map(|v| v.to_str().unwrap().to_string());
    (
        r.status().as_u16(),
        r.body_mut().read_to_string().unwrap(),
        policy,
    )
}

#[test]
fn the_page_is_public_its_data_keeps_the_token_and_it_loads_nothing_from_elsewhere() {
    let dir = scratch("console-token");
    let d = daemon(&dir.join("runs"), &["--token", "s3cret"]);
    for path in ["/", "/console.js", "/console.css"] {
        let (status, body, policy) = get_with(&format!("{}{path}", d.url), None);
        assert_eq!(status, 200, "{path}");
        assert!(!body.contains("s3cret"));
        let policy = policy.unwrap_or_else(|| panic!("{path} has no Content-Security-Policy"));
        assert!(policy.contains("default-src 'none'"), "{policy}");
        assert!(policy.contains("script-src 'self'"), "{policy}");
        assert!(policy.contains("connect-src 'self'"), "{policy}");
    }
    let (_, page, _) = get_with(&format!("{}/", d.url), None);
    // Everything the page loads is the daemon's own: no address elsewhere.
    for reference in ["http://", "https://", "//cdn", "<script>"] {
        assert!(
            !page.contains(reference),
            "the page refers to {reference:?}"
        );
    }
    for path in ["/files", "/devices", "/campaigns/c0001/live"] {
        let (status, body, _) = get_with(&format!("{}{path}", d.url), None);
        assert_eq!(status, 401, "{path} without the token: {body}");
    }
    let (status, body, _) = get_with(&format!("{}/files", d.url), Some("s3cret"));
    assert_eq!(status, 200, "{body}");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn the_file_list_offers_campaigns_and_stations_inside_allow_and_not_the_runs() {
    let dir = scratch("console-files");
    let d = daemon(&dir.join("runs"), &["--allow", "tests/console"]);
    // A run's own copy of its campaign is no file to offer.
    let (status, job) = post(
        &format!("{}/campaigns", d.url),
        json!({"campaign": "protocols/ci.toml"}),
    );
    assert_eq!(status, 403, "protocols/ is outside --allow: {job}");
    let (status, files) = get(&format!("{}/files", d.url));
    assert_eq!(status, 200, "{files}");
    let names = |key: &str| -> Vec<String> {
        files[key]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_str().unwrap().to_string())
            .collect()
    };
    assert_eq!(names("campaigns"), ["tests/console/console.toml"]);
    assert_eq!(
        names("stations"),
        [
            "tests/console/person-hurried.toml",
            "tests/console/person.toml"
        ]
    );
    std::fs::remove_dir_all(dir).ok();
}

/// What an allowed folder may hold that no listing may hang on, read whole
/// or walk forever: a pipe, a link to an endless device, links to folders
/// above (a loop), a link to a file outside.
#[test]
fn the_file_list_skips_pipes_devices_loops_and_links_outside() {
    use std::os::unix::fs::symlink;
    let dir = scratch("console-files-hostile");
    let allowed = dir.join("allowed");
    std::fs::create_dir_all(allowed.join("deep/er/still/more")).unwrap();
    std::fs::write(
        allowed.join("good.toml"),
        "name = \"good\"\n[[protocol]]\nkind = \"free-fall\"\n",
    )
    .unwrap();
    std::fs::write(
        allowed.join("deep/er/still/more/too-deep.toml"),
        "[[protocol]]\n",
    )
    .unwrap();
    let fifo = allowed.join("stuck.toml");
    assert!(
        std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success()
    );
    symlink("/dev/zero", allowed.join("zero.toml")).unwrap();
    for i in 0..40 {
        symlink(&allowed, allowed.join(format!("loop{i}"))).unwrap();
    }
    std::fs::write(dir.join("outside.toml"), "[[protocol]]\n").unwrap();
    symlink(dir.join("outside.toml"), allowed.join("outside-link.toml")).unwrap();
    let d = daemon(&dir.join("runs"), &["--allow", allowed.to_str().unwrap()]);
    let (status, files) = get(&format!("{}/files", d.url));
    assert_eq!(status, 200, "{files}");
    let shown = allowed.canonicalize().unwrap().join("good.toml");
    assert_eq!(
        files["campaigns"],
        json!([shown.to_str().unwrap()]),
        "{files}"
    );
    assert_eq!(files["stations"], json!([]));
    // The daemon still answers, and stops when told (no thread stuck on
    // the pipe holds it).
    assert_eq!(get(&format!("{}/health", d.url)).0, 200);
    let mut d = d;
    let pid = d.child.id().to_string();
    std::process::Command::new("kill")
        .args(["-TERM", &pid])
        .status()
        .unwrap();
    let mut stopped = false;
    wait_for("the daemon to stop", Duration::from_secs(20), || {
        stopped = d.child.try_wait().unwrap().is_some();
        stopped
    });
    std::fs::remove_dir_all(dir).ok();
}

/// A prompt nobody answers: the trial fails at its timeout, the robot is
/// stopped, the journal says no answer came, and the report of the failed
/// run can be read.
#[test]
fn an_unanswered_prompt_fails_the_run_at_its_timeout_with_its_report() {
    let dir = scratch("console-timeout");
    let d = daemon(&dir.join("runs"), &[]);
    let (status, job) = post(
        &format!("{}/campaigns", d.url),
        json!({"campaign": "tests/console/console.toml", "station": "tests/console/person-hurried.toml"}),
    );
    assert_eq!(status, 201, "{job}");
    let job_url = format!("{}/campaigns/{}", d.url, job["id"].as_str().unwrap());
    let mut last = Value::Null;
    wait_for("the run to fail", Duration::from_secs(30), || {
        last = get(&job_url).1;
        last["state"] == "failed"
    });
    let message = last["message"].as_str().unwrap();
    assert!(message.contains("no answer in 1 s"), "{message}");
    assert!(last["prompt"].is_null(), "{last}");
    let run = PathBuf::from(last["run_dir"].as_str().unwrap());
    let journal = std::fs::read_to_string(run.join("journal.jsonl")).unwrap();
    let events: Vec<Value> = journal
        .lines()
        .map(|l| serde_json::from_str::<Value>(l).unwrap()["event"].clone())
        .collect();
    let asked = events
        .iter()
        .find(|e| e["type"] == "operator_answered")
        .expect("the unanswered prompt is journaled");
    assert_eq!(asked["answer"], Value::Null);
    assert_eq!(asked["source"], "none: timed out");
    assert!(events.iter().any(|e| e["type"] == "run_failed"));
    let mut r = agent().get(&format!("{job_url}/report")).call().unwrap();
    assert_eq!(r.status().as_u16(), 200);
    assert!(r.body_mut().read_to_string().unwrap().contains("free-fall"));
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn a_prompt_answer_that_never_arrives_is_cut_off_and_an_https_origin_of_the_same_host_is_the_page_s_own()
 {
    let dir = scratch("console-slow-answer");
    let d = daemon(&dir.join("runs"), &[]);
    let address = d.url.trim_start_matches("http://").to_string();
    let (status, body) = send_raw(
        &address,
        format!("POST /campaigns/c0001/prompt HTTP/1.1\r\nHost: {address}\r\nContent-Type: application/json\r\nContent-Length: 100\r\n\r\n{{").as_bytes(),
    );
    assert_eq!(status, 408, "{body}");
    // Behind a proxy that adds TLS the page's origin is https://host.
    let (status, body) = send_raw(
        &address,
        format!("POST /campaigns/c0999/prompt HTTP/1.1\r\nHost: {address}\r\nOrigin: https://{address}\r\nContent-Type: application/json\r\nContent-Length: 28\r\nConnection: close\r\n\r\n{{\"prompt\": 1, \"answer\": \"x\"}}").as_bytes(),
    );
    assert_eq!(status, 404, "{body}");
    let (status, body) = send_raw(
        &address,
        format!("POST /campaigns/c0999/prompt HTTP/1.1\r\nHost: {address}\r\nOrigin: https://evil.example\r\nContent-Type: application/json\r\nContent-Length: 28\r\nConnection: close\r\n\r\n{{\"prompt\": 1, \"answer\": \"x\"}}").as_bytes(),
    );
    assert_eq!(status, 403, "{body}");
    std::fs::remove_dir_all(dir).ok();
}

/// The job, polled until `done` holds of it.
fn job_until(url: &str, what: &str, done: impl Fn(&Value) -> bool) -> Value {
    let mut last = Value::Null;
    wait_for(what, Duration::from_secs(60), || {
        last = get(url).1;
        done(&last) || last["state"] == "failed"
    });
    assert_ne!(last["state"], "failed", "{last}");
    last
}

#[test]
fn prompts_are_answered_over_http_refused_when_wrong_and_journaled_with_their_source() {
    let dir = scratch("console-prompts");
    let d = daemon(&dir.join("runs"), &[]);
    let (status, job) = post(
        &format!("{}/campaigns", d.url),
        json!({"campaign": "tests/console/console.toml"}),
    );
    assert_eq!(status, 201, "{job}");
    let job_url = format!("{}/campaigns/{}", d.url, job["id"].as_str().unwrap());
    let prompt_url = format!("{job_url}/prompt");
    let first = job_until(&job_url, "the first prompt", |j| j["prompt"].is_object());
    let prompt = &first["prompt"];
    assert_eq!(prompt["kind"], "instruct");
    assert_eq!(prompt["choices"], json!(["done"]));
    assert_eq!(prompt["timeout_s"], 30.0);
    assert!(
        prompt["on_timeout"]
            .as_str()
            .unwrap()
            .contains("robot is stopped"),
        "{prompt}"
    );
    let id = prompt["id"].as_u64().unwrap();
    // The devices it holds show as busy while it waits.
    let (_, devices) = get(&format!("{}/devices", d.url));
    assert_eq!(devices["devices"][0]["busy"], true, "{devices}");

    let (status, answer) = post(&prompt_url, json!({"prompt": id, "answer": "held"}));
    assert_eq!(status, 422, "{answer}");
    assert!(
        answer["error"]
            .as_str()
            .unwrap()
            .contains("give one of done"),
        "{answer}"
    );
    let (status, answer) = post(&prompt_url, json!({"prompt": id + 1000, "answer": "done"}));
    assert_eq!(status, 409, "{answer}");
    assert!(
        answer["error"]
            .as_str()
            .unwrap()
            .contains(&format!("the one waiting is {id}")),
        "{answer}"
    );
    let (status, answer) = post(&prompt_url, json!({"prompt": id}));
    assert_eq!(status, 400, "{answer}");
    let (status, answer) = post(
        &format!("{}/campaigns/c0999/prompt", d.url),
        json!({"prompt": id, "answer": "done"}),
    );
    assert_eq!(status, 404, "{answer}");

    // Answer everything as a script would: "done", or what the twin did.
    let mut answered = 0;
    let mut last_id = 0;
    let finished = loop {
        let (_, now) = get(&job_url);
        if now["state"] == "finished" {
            break now;
        }
        assert!(
            now["state"] == "running" || now["state"] == "queued",
            "{now}"
        );
        let Some(p) = now["prompt"]
            .as_object()
            .filter(|p| p["id"].as_u64() != Some(last_id))
        else {
            std::thread::sleep(Duration::from_millis(10));
            continue;
        };
        let choice = if p["kind"] == "instruct" {
            "done".to_string()
        } else {
            let hint = p["hint"].as_str().unwrap();
            ["climbed", "held", "slid"]
                .into_iter()
                .find(|c| hint.contains(&format!("it {c} ")))
                .unwrap()
                .to_string()
        };
        last_id = p["id"].as_u64().unwrap();
        let (status, reply) = post(&prompt_url, json!({"prompt": last_id, "answer": choice}));
        assert_eq!(status, 200, "{reply}");
        assert_eq!(reply["source"], "http client");
        answered += 1;
        // A prompt is answered once.
        let (status, again) = post(&prompt_url, json!({"prompt": last_id, "answer": choice}));
        assert_eq!(status, 409, "{again}");
    };
    let (_, live) = get(&format!("{job_url}/live"));
    let rows = live["rows"].as_array().unwrap();
    assert!(
        rows.iter()
            .any(|r| r["protocol"] == "closed-loop" && r["n"] == 2 && r["low"].is_number()),
        "{live}"
    );
    assert!(
        live["plot"]["figures"]
            .as_array()
            .is_some_and(|f| f.len() == 5),
        "the heading too"
    );
    let run = PathBuf::from(finished["run_dir"].as_str().unwrap());
    let journal = std::fs::read_to_string(run.join("journal.jsonl")).unwrap();
    let sources: Vec<Value> = journal
        .lines()
        .map(|l| serde_json::from_str::<Value>(l).unwrap())
        .filter(|e| e["event"]["type"] == "operator_answered")
        .map(|e| e["event"]["source"].clone())
        .collect();
    assert_eq!(sources.len(), answered);
    assert!(sources.iter().all(|s| s == "http client"), "{sources:?}");
    std::fs::remove_dir_all(dir).ok();
}
