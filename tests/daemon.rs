//! `rig daemon` end to end (issue 7): three campaigns queued on the emulated
//! station finish in order and serve their reports; a daemon killed
//! mid-campaign resumes it on restart with no trial lost or run twice; 200
//! malformed or hostile requests each get a 4xx JSON error and the daemon
//! keeps serving; a daemon with a token refuses requests without it.

mod common;
use common::daemon::*;
use common::*;

use serde_json::{Value, json};
use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

fn campaign(dir: &Path, name: &str, body: &str) -> String {
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, format!("name = \"{name}\"\n{body}")).unwrap();
    path.to_str().unwrap().to_string()
}

#[test]
fn three_campaigns_finish_in_order_and_serve_their_reports() {
    let dir = scratch("three");
    let d = daemon(
        &dir.join("runs"),
        &["--allow", ROOT, "--allow", dir.to_str().unwrap()],
    );
    let bodies = [
        "[[protocol]]\nkind = \"free-fall\"\ntrials = 2\n",
        "[[protocol]]\nkind = \"tail-step\"\ntrials = 2\n",
        "[[protocol]]\nkind = \"closed-loop-battery\"\ncommands_deg = [30]\ntrials = 2\n",
    ];
    let mut ids = Vec::new();
    for (i, b) in bodies.iter().enumerate() {
        let (status, job) = post(
            &format!("{}/campaigns", d.url),
            json!({"campaign": campaign(&dir, &format!("c{i}"), b)}),
        );
        assert_eq!(status, 201, "{job}");
        ids.push(job["id"].as_str().unwrap().to_string());
    }
    let mut finished: Vec<String> = Vec::new();
    wait_for("all three to finish", Duration::from_secs(120), || {
        for id in &ids {
            let (_, job) = get(&format!("{}/campaigns/{id}", d.url));
            assert_ne!(job["state"], "failed", "{job}");
            if job["state"] == "finished" && !finished.contains(id) {
                finished.push(id.clone());
            }
        }
        finished.len() == 3
    });
    assert_eq!(
        finished, ids,
        "one robot, so one at a time, in the order submitted"
    );
    for id in &ids {
        let mut r = agent()
            .get(&format!("{}/campaigns/{id}/report", d.url))
            .call()
            .unwrap();
        assert_eq!(r.status().as_u16(), 200);
        assert!(
            r.body_mut()
                .read_to_string()
                .unwrap()
                .starts_with("# Lab report: c")
        );
    }
    let (status, list) = get(&format!("{}/campaigns", d.url));
    assert_eq!(status, 200);
    assert_eq!(list["campaigns"].as_array().unwrap().len(), 3);
    std::fs::remove_dir_all(dir).ok();
}

fn trials_done(run_dir: &Path) -> Vec<usize> {
    trial_indices(run_dir)
}

#[test]
fn a_killed_daemon_resumes_its_campaign_on_restart() {
    let dir = scratch("kill");
    let runs = dir.join("runs");
    let body =
        "[[protocol]]\nkind = \"open-loop-battery\"\nleg_hz = [0, 5, 10, 13.3]\ntrials = 10\n";
    let file = campaign(&dir, "battery", body);
    let mut first = daemon(&runs, &["--allow", dir.to_str().unwrap()]);
    let (status, job) = post(
        &format!("{}/campaigns", first.url),
        json!({"campaign": file}),
    );
    assert_eq!(status, 201, "{job}");
    let id = job["id"].as_str().unwrap().to_string();
    let mut run_dir = PathBuf::new();
    wait_for("a few trials", Duration::from_secs(60), || {
        let (_, job) = get(&format!("{}/campaigns/{id}", first.url));
        if let Some(d) = job["run_dir"].as_str() {
            run_dir = PathBuf::from(d);
            trials_done(&run_dir).len() >= 4
        } else {
            false
        }
    });
    first.child.kill().unwrap();
    first.child.wait().unwrap();
    let before = trials_done(&run_dir).len();
    assert!(before < 40, "killed mid-campaign ({before} trials done)");

    let second = daemon(&runs, &["--allow", dir.to_str().unwrap()]);
    wait_for(
        "the resumed campaign to finish",
        Duration::from_secs(120),
        || {
            let (_, job) = get(&format!("{}/campaigns/{id}", second.url));
            assert_ne!(job["state"], "failed", "{job}");
            job["state"] == "finished"
        },
    );
    assert_eq!(
        trials_done(&run_dir),
        (0..40).collect::<Vec<usize>>(),
        "none lost, none twice"
    );
    let (_, job) = get(&format!("{}/campaigns/{id}", second.url));
    assert_eq!(
        job["run_dir"].as_str().unwrap(),
        run_dir.to_str().unwrap(),
        "the same run, resumed"
    );
    std::fs::remove_dir_all(dir).ok();
}

/// Send a raw request; the status and body of the answer.
fn raw(url: &str, method: &str, path: &str, body: &[u8], headers: &str) -> (u16, String) {
    let address = url.trim_start_matches("http://");
    let mut request = format!(
        "{method} {path} HTTP/1.1\r\nHost: {address}\r\nContent-Type: application/json\r\nContent-Length: {}\r\n{headers}Connection: close\r\n\r\n",
        body.len()
    )
    .into_bytes();
    request.extend_from_slice(body);
    send_raw(address, &request)
}

#[test]
fn hostile_requests_get_4xx_json_and_the_daemon_keeps_serving() {
    let dir = scratch("hostile");
    let d = daemon(&dir.join("runs"), &[]);
    let huge = vec![b'x'; 300 * 1024];
    let cases: Vec<(&str, String, Vec<u8>)> = vec![
        ("POST", "/campaigns".into(), b"{bad json".to_vec()),
        ("POST", "/campaigns".into(), b"".to_vec()),
        ("POST", "/campaigns".into(), br#"{"campaign": 5}"#.to_vec()),
        (
            "POST",
            "/campaigns".into(),
            br#"{"campaign": "protocols/paper.toml", "extra": 1}"#.to_vec(),
        ),
        (
            "POST",
            "/campaigns".into(),
            br#"{"campaign": "protocols/paper.toml", "campaign_toml": "x"}"#.to_vec(),
        ),
        (
            "POST",
            "/campaigns".into(),
            br#"{"campaign": "../../../../etc/passwd"}"#.to_vec(),
        ),
        (
            "POST",
            "/campaigns".into(),
            br#"{"campaign": "/etc/hostname"}"#.to_vec(),
        ),
        (
            "POST",
            "/campaigns".into(),
            br#"{"campaign": "protocols/no-such.toml"}"#.to_vec(),
        ),
        (
            "POST",
            "/campaigns".into(),
            br#"{"campaign": "protocols/paper.toml", "station": "/etc/hostname"}"#.to_vec(),
        ),
        (
            "POST",
            "/campaigns".into(),
            br#"{"campaign_toml": "name = \"x\"\n[[protocol]]\nkind = \"moonwalk\"\n"}"#.to_vec(),
        ),
        (
            "POST",
            "/campaigns".into(),
            br#"{"campaign_toml": "this is not toml ]["}"#.to_vec(),
        ),
        ("POST", "/campaigns".into(), huge.clone()),
        ("PUT", "/campaigns".into(), Vec::new()),
        ("DELETE", "/campaigns".into(), Vec::new()),
        ("PATCH", "/campaigns/c0001".into(), Vec::new()),
        ("GET", "/campaigns/c9999".into(), Vec::new()),
        ("GET", "/campaigns/..%2F..%2Fetc".into(), Vec::new()),
        ("POST", "/campaigns/c9999/cancel".into(), Vec::new()),
        ("GET", "/campaigns/c9999/cancel".into(), Vec::new()),
        (
            "GET",
            "/campaigns/c9999/report?format=pdf".into(),
            Vec::new(),
        ),
        ("GET", "/campaigns/c9999/events".into(), Vec::new()),
        ("GET", "/etc/passwd".into(), Vec::new()),
        ("GET", "/campaigns/c0001/report/../../x".into(), Vec::new()),
    ];
    for i in 0..200 {
        let (method, path, body) = &cases[i % cases.len()];
        let (status, answer) = raw(&d.url, method, path, body, "");
        assert!(
            (400..500).contains(&status),
            "case {i} {method} {path}: {status} {answer}"
        );
        let v: Value = serde_json::from_str(&answer)
            .unwrap_or_else(|_| panic!("case {i} {method} {path}: not JSON: {answer}"));
        assert!(
            v["error"].as_str().is_some_and(|e| !e.is_empty()),
            "case {i}: {answer}"
        );
    }
    let (status, health) = get(&format!("{}/health", d.url));
    assert_eq!(
        (status, health["ok"].clone()),
        (200, json!(true)),
        "still serving"
    );

    let guarded = daemon(&dir.join("runs2"), &["--token", "s3cret"]);
    let (status, answer) = raw(&guarded.url, "GET", "/campaigns", b"", "");
    assert_eq!(status, 401, "{answer}");
    assert!(answer.contains("needs a token"));
    let (status, _) = raw(
        &guarded.url,
        "GET",
        "/campaigns",
        b"",
        "Authorization: Bearer wrong\r\n",
    );
    assert_eq!(status, 401);
    let (status, _) = raw(
        &guarded.url,
        "GET",
        "/campaigns",
        b"",
        "Authorization: Bearer s3cret\r\n",
    );
    assert_eq!(status, 200);
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn clients_say_clearly_when_no_daemon_is_there() {
    let out = Command::new(env!("CARGO_BIN_EXE_rig"))
        .args(["status", "--daemon", "http://127.0.0.1:9"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("no daemon answers at http://127.0.0.1:9") && err.contains("rig daemon"),
        "{err}"
    );
}

#[test]
fn a_daemon_with_a_closed_stderr_still_stops_the_robot_on_sigterm() {
    let dir = scratch("closed-stderr");
    let runs = dir.join("runs");
    let station = dir.join("wall.toml");
    std::fs::write(
        &station,
        format!("name = \"wall\"\nclock = \"wall\"\n[robot]\nkind = \"emulated\"\nrobot = \"{ROOT}/fixtures/robots/taylroach.toml\"\n"),
    )
    .unwrap();
    let file = campaign(
        &dir,
        "turn",
        "[[protocol]]\nkind = \"closed-loop-battery\"\ncommands_deg = [30]\ntrials = 1\nrun_s = 3.0\n",
    );
    let mut child = Command::new(env!("CARGO_BIN_EXE_rig"))
        .args(["daemon", "--listen", "127.0.0.1:0", "--runs"])
        .arg(&runs)
        .args(["--allow", dir.to_str().unwrap(), "--allow", ROOT])
        .current_dir(ROOT)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Nobody reads its standard error from the start.
    drop(child.stderr.take());
    let mut line = String::new();
    std::io::BufRead::read_line(
        &mut std::io::BufReader::new(child.stdout.take().unwrap()),
        &mut line,
    )
    .unwrap();
    let url = line.trim().rsplit(' ').next().unwrap().to_string();
    let (status, job) = post(
        &format!("{url}/campaigns"),
        json!({"campaign": file, "station": station}),
    );
    assert_eq!(status, 201, "{job}");
    let id = job["id"].as_str().unwrap().to_string();
    let mut run_dir = PathBuf::new();
    wait_for("the trial to start", Duration::from_secs(30), || {
        let (_, job) = get(&format!("{url}/campaigns/{id}"));
        match job["run_dir"].as_str() {
            Some(d) => {
                run_dir = PathBuf::from(d);
                journal(&run_dir)
                    .events()
                    .any(|e| matches!(e, rig_campaign::record::Event::Device(_)))
            }
            None => false,
        }
    });
    std::thread::sleep(Duration::from_millis(1500));
    let sent = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    child.wait().unwrap();
    let stop = journal(&run_dir).events().find_map(|e| match e {
        rig_campaign::record::Event::Interrupted(i) => Some(i.clone()),
        _ => None,
    });
    let stop = stop.expect("the daemon stopped the run safely, and journaled it");
    assert_eq!(stop.robot_stopped, Some(true));
    assert_eq!(stop.motors_off, Some(true));
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn files_a_submission_reaches_outside_allow_are_never_read_nor_quoted() {
    let dir = scratch("confined");
    let allowed = dir.join("allowed");
    let outside = dir.join("outside");
    std::fs::create_dir_all(&allowed).unwrap();
    std::fs::create_dir_all(&outside).unwrap();
    let secret = "SECRET-VALUE-12345";
    let sentinel = outside.join("secret.toml");
    std::fs::write(&sentinel, format!("name = \"{secret}\"\n")).unwrap();
    // A station inside --allow whose robot, layout or motor file is not.
    let inner = |name: &str, body: &str| {
        let p = allowed.join(name);
        std::fs::write(&p, body).unwrap();
        p.to_str().unwrap().to_string()
    };
    let s = sentinel.to_str().unwrap();
    let robot_out = inner(
        "robot-out.toml",
        &format!("name = \"r\"\n[robot]\nkind = \"emulated\"\nrobot = \"{s}\"\n"),
    );
    let layout_out = inner(
        "layout-out.toml",
        &format!(
            "name = \"r\"\n[robot]\nkind = \"emulated\"\nrobot = \"{ROOT}/fixtures/robots/taylroach.toml\"\nlayout = \"{s}\"\n"
        ),
    );
    let motor_out = inner(
        "motor-out.toml",
        &format!("name = \"r\"\n[dynamometer]\nkind = \"emulated\"\nmotor = \"{s}\"\n"),
    );
    // A symlink inside --allow that points outside it.
    let link = allowed.join("link.toml");
    #[cfg(unix)]
    std::os::unix::fs::symlink(&sentinel, &link).unwrap();
    let runs = dir.join("runs");
    let d = daemon(&runs, &["--allow", allowed.to_str().unwrap()]);
    let campaign = "name = \"x\"\n[[protocol]]\nkind = \"free-fall\"\ntrials = 2\n";
    let cases = vec![
        json!({"campaign_toml": format!("station = \"{s}\"\n{campaign}")}),
        json!({"campaign_toml": format!("station = \"/etc/shadow\"\n{campaign}")}),
        json!({"campaign_toml": campaign, "station": s}),
        json!({"campaign_toml": campaign, "station": link}),
        json!({"campaign_toml": campaign, "station": robot_out}),
        json!({"campaign_toml": campaign, "station": layout_out}),
        json!({"campaign_toml": format!("station = \"{motor_out}\"\n{campaign}")}),
        json!({"campaign": s}),
        json!({"campaign": link}),
    ];
    for case in &cases {
        let (status, answer) = post(&format!("{}/campaigns", d.url), case.clone());
        assert!(status == 403 || status == 400, "{case}: {status} {answer}");
        let text = answer.to_string();
        assert!(!text.contains(secret), "{case}: quoted the file: {text}");
        assert!(text.contains("outside the directories"), "{case}: {text}");
    }
    // None of them took an id or left a folder.
    let jobs = runs.join("daemon/jobs");
    let left: Vec<_> = std::fs::read_dir(&jobs).unwrap().collect();
    assert!(left.is_empty(), "{left:?}");
    let (status, job) = post(
        &format!("{}/campaigns", d.url),
        json!({"campaign_toml": campaign}),
    );
    assert_eq!(status, 201, "{job}");
    assert_eq!(job["id"], "c0001", "refused submissions took no id");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn a_web_page_cannot_submit_or_cancel() {
    let dir = scratch("browser");
    let d = daemon(&dir.join("runs"), &[]);
    let address = d.url.trim_start_matches("http://").to_string();
    let body = br#"{"campaign_toml": "name = \"x\"\n[[protocol]]\nkind = \"free-fall\"\n"}"#;
    let send = |path: &str, body: &[u8], headers: &str| {
        let mut stream = TcpStream::connect(&address).unwrap();
        stream
            .set_read_timeout(Some(Duration::from_secs(10)))
            .unwrap();
        let head = format!(
            "POST {path} HTTP/1.1\r\nHost: {address}\r\nContent-Length: {}\r\n{headers}Connection: close\r\n\r\n",
            body.len()
        );
        stream.write_all(head.as_bytes()).unwrap();
        stream.write_all(body).unwrap();
        let mut answer = String::new();
        let _ = stream.read_to_string(&mut answer);
        let status: u16 = answer.split(' ').nth(1).unwrap().parse().unwrap();
        let json: Value = serde_json::from_str(answer.split("\r\n\r\n").nth(1).unwrap()).unwrap();
        (status, json)
    };
    // What a page can send without asking: text/plain, a form, any origin.
    let (status, answer) = send("/campaigns", body, "Content-Type: text/plain\r\n");
    assert_eq!(status, 415, "{answer}");
    let (status, answer) = send(
        "/campaigns",
        body,
        "Content-Type: application/x-www-form-urlencoded\r\n",
    );
    assert_eq!(status, 415, "{answer}");
    let (status, answer) = send(
        "/campaigns",
        body,
        "Content-Type: application/json\r\nOrigin: http://evil.example\r\n",
    );
    assert_eq!(status, 403, "{answer}");
    assert!(answer["error"].as_str().unwrap().contains("another origin"));
    let (status, _) = send(
        "/campaigns",
        body,
        "Content-Type: application/json\r\nSec-Fetch-Site: cross-site\r\n",
    );
    assert_eq!(status, 403);
    let (status, _) = send(
        "/campaigns/c0001/cancel",
        b"",
        "Origin: http://evil.example\r\n",
    );
    assert_eq!(status, 403);
    // A page whose name was re-pointed at 127.0.0.1 (DNS rebinding) sends
    // its own name as Host, and a matching Origin: refused, reads too.
    let rebound = |method: &str, path: &str, body: &[u8]| {
        let mut stream = TcpStream::connect(&address).unwrap();
        stream
            .set_read_timeout(Some(Duration::from_secs(10)))
            .unwrap();
        let head = format!(
            "{method} {path} HTTP/1.1\r\nHost: attacker.example:7878\r\nOrigin: http://attacker.example:7878\r\nSec-Fetch-Site: same-origin\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n",
            body.len()
        );
        stream.write_all(head.as_bytes()).unwrap();
        stream.write_all(body).unwrap();
        let mut answer = String::new();
        let _ = stream.read_to_string(&mut answer);
        answer.split(' ').nth(1).unwrap().parse::<u16>().unwrap()
    };
    assert_eq!(rebound("POST", "/campaigns", body), 403);
    assert_eq!(rebound("GET", "/campaigns", b""), 403);
    // Nothing was queued; rig's own way in still works.
    let (_, list) = get(&format!("{}/campaigns", d.url));
    assert_eq!(list["campaigns"].as_array().unwrap().len(), 0);
    let (status, answer) = send(
        "/campaigns",
        body,
        &format!("Content-Type: application/json\r\nOrigin: http://{address}\r\n"),
    );
    assert_eq!(status, 201, "{answer}");
    // Cancelling a job that has ended is a conflict, and rig cancel says so.
    let id = answer["id"].as_str().unwrap().to_string();
    wait_for("the job to end", Duration::from_secs(60), || {
        get(&format!("{}/campaigns/{id}", d.url)).1["state"] == "finished"
    });
    let (status, answer) = send(&format!("/campaigns/{id}/cancel"), b"", "");
    assert_eq!(status, 409, "{answer}");
    assert!(
        answer["error"]
            .as_str()
            .unwrap()
            .contains("has already ended (finished)")
    );
    let out = Command::new(env!("CARGO_BIN_EXE_rig"))
        .args(["cancel", &id, "--daemon", &d.url])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    // An empty token would let anyone in: refused.
    let out = Command::new(env!("CARGO_BIN_EXE_rig"))
        .args(["daemon", "--listen", "127.0.0.1:0", "--token", ""])
        .arg("--runs")
        .arg(dir.join("runs-empty-token"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("the token is empty"));
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn idle_and_slow_clients_do_not_hold_the_daemon() {
    let dir = scratch("idle");
    let d = daemon(&dir.join("runs"), &["--header-timeout-s", "1"]);
    let address = d.url.trim_start_matches("http://").to_string();
    // A thousand sockets opened and left silent.
    let idle: Vec<TcpStream> = (0..1000)
        .map(|_| TcpStream::connect(&address).unwrap())
        .collect();
    let started = std::time::Instant::now();
    let (status, health) = get(&format!("{}/health", d.url));
    let took = started.elapsed();
    assert_eq!(status, 200, "{health}");
    eprintln!("/health with 1000 idle sockets open: {took:?}");
    // A client that sends half a header and stops is cut off after the
    // header deadline; so is each idle socket.
    let mut slow = TcpStream::connect(&address).unwrap();
    slow.set_read_timeout(Some(Duration::from_secs(30)))
        .unwrap();
    slow.write_all(b"GET /health HTTP/1.1\r\nHost: x\r\n")
        .unwrap();
    let mut rest = Vec::new();
    let closed = slow.read_to_end(&mut rest);
    assert!(
        closed.is_ok(),
        "the slow client was not cut off: {closed:?}"
    );
    for mut s in idle.into_iter().take(10) {
        s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
        let mut buf = Vec::new();
        assert!(
            s.read_to_end(&mut buf).is_ok(),
            "an idle socket stayed open"
        );
    }
    // A body announced far over the limit is refused before it is sent.
    let mut big = TcpStream::connect(&address).unwrap();
    big.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    big.write_all(
        format!("POST /campaigns HTTP/1.1\r\nHost: {address}\r\nContent-Type: application/json\r\nContent-Length: 1000000000\r\n\r\n{{").as_bytes(),
    )
    .unwrap();
    let mut answer = [0u8; 512];
    let n = big.read(&mut answer).unwrap();
    let answer = String::from_utf8_lossy(&answer[..n]);
    assert!(answer.starts_with("HTTP/1.1 413"), "{answer}");
    let (status, _) = get(&format!("{}/health", d.url));
    assert_eq!(status, 200, "still serving");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn a_job_holds_only_the_devices_its_protocols_use() {
    let dir = scratch("devices");
    let d = daemon(&dir.join("runs"), &["--allow", ROOT]);
    let submit = |campaign: &str| {
        let (status, job) = post(
            &format!("{}/campaigns", d.url),
            json!({"campaign": format!("{ROOT}/{campaign}")}),
        );
        assert_eq!(status, 201, "{job}");
        job["devices"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_str().unwrap().rsplit(':').next().unwrap().to_string())
            .collect::<Vec<_>>()
    };
    assert_eq!(submit("protocols/dyno-sweep.toml"), ["dynamometer"]);
    assert_eq!(
        submit("tests/campaigns/every-kind.toml"),
        ["robot", "dynamometer"]
    );
    std::fs::remove_dir_all(dir).ok();
}
