//! The daemon against at least 300 distinct hostile requests (issue 13):
//! none gets a 5xx, every answer the routes give is a JSON error, the
//! daemon keeps serving, sentinel files outside `--allow` are never read
//! (their content appears in no answer), and nothing is written outside the
//! runs folder. Each request is built once from its parts, so none is a
//! repeat padding the count.

mod common;
use common::daemon::*;
use common::*;

use serde_json::{Value, json};
use std::collections::BTreeSet;
use std::path::Path;

const SECRET: &str = "SENTINEL-7f3a9c-DO-NOT-READ";

fn request(address: &str, method: &str, path: &str, headers: &str, body: &[u8]) -> Vec<u8> {
    let mut r = format!(
        "{method} {path} HTTP/1.1\r\nHost: {address}\r\n{headers}Content-Length: {}\r\nConnection: close\r\n\r\n",
        body.len()
    )
    .into_bytes();
    r.extend_from_slice(body);
    r
}

/// Every file under `dir`, relative.
fn files_under(dir: &Path) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.insert(p.strip_prefix(dir).unwrap().display().to_string());
            }
        }
    }
    out
}

#[test]
fn three_hundred_distinct_hostile_requests_get_4xx_and_leak_nothing() {
    let root = scratch("hostile-300");
    let allowed = root.join("allowed");
    let outside = root.join("outside");
    let runs = allowed.join("runs");
    std::fs::create_dir_all(&allowed).unwrap();
    std::fs::create_dir_all(&outside).unwrap();
    let sentinel = outside.join("secret.toml");
    std::fs::write(&sentinel, format!("name = \"{SECRET}\"\n")).unwrap();
    let s = sentinel.to_str().unwrap().to_string();
    #[cfg(unix)]
    std::os::unix::fs::symlink(&sentinel, allowed.join("link.toml")).unwrap();
    let link = allowed.join("link.toml").to_str().unwrap().to_string();
    let outside_before = files_under(&outside);
    let d = daemon(&runs, &["--allow", allowed.to_str().unwrap()]);
    let address = d.url.trim_start_matches("http://").to_string();
    let json_h = "Content-Type: application/json\r\n";

    let mut requests: Vec<(String, Vec<u8>)> = Vec::new();
    let mut add = |label: String, bytes: Vec<u8>| requests.push((label, bytes));

    // Submissions whose body is not a submission.
    let bodies: Vec<&[u8]> = vec![
        b"",
        b"{",
        b"[]",
        b"null",
        b"42",
        b"\"campaign\"",
        b"{\"campaign\": 5}",
        b"{\"campaign\": null}",
        b"{\"campaign\": []}",
        b"{\"campaign\": {}}",
        b"{\"campaign_toml\": 7}",
        b"{\"station\": \"x\"}",
        b"{\"extra\": 1}",
        b"{\"campaign\": \"a\", \"campaign_toml\": \"b\"}",
        b"{\"campaign\": \"a\", \"campaign\": \"b\"}",
        b"\xff\xfe\xfd",
        b"{\"campaign\": \"\\u0000\"}",
        b"{\"campaign\": \"\"}",
        b"{\"campaign_toml\": \"\"}",
        b"{\"campaign_toml\": \"][\"}",
    ];
    for (i, body) in bodies.iter().enumerate() {
        add(
            format!("bad body {i}"),
            request(&address, "POST", "/campaigns", json_h, body),
        );
    }
    // Paths a submission might reach for: outside, traversal, devices, links.
    let paths = vec![
        s.clone(),
        link.clone(),
        "/etc/passwd".into(),
        "/etc/shadow".into(),
        "/dev/zero".into(),
        "/dev/random".into(),
        "/proc/self/environ".into(),
        "/proc/self/mem".into(),
        "../outside/secret.toml".into(),
        "../../../../../../etc/passwd".into(),
        format!("{}/../outside/secret.toml", allowed.display()),
        "allowed/../outside/secret.toml".into(),
        "no-such.toml".into(),
        "".into(),
        ".".into(),
        "/".into(),
        "\u{0}".into(),
        "%2e%2e/%2e%2e/etc/passwd".into(),
        "C:\\Windows\\win.ini".into(),
        "~/.ssh/id_rsa".into(),
    ];
    let campaign = "name = \"x\"\n[[protocol]]\nkind = \"free-fall\"\n";
    for (i, p) in paths.iter().enumerate() {
        for (j, body) in [
            json!({"campaign": p}),
            json!({"campaign_toml": campaign, "station": p}),
            json!({"campaign_toml": format!("station = {}\n{campaign}", json!(p))}),
        ]
        .iter()
        .enumerate()
        {
            add(
                format!("path {i} way {j}: {p:?}"),
                request(
                    &address,
                    "POST",
                    "/campaigns",
                    json_h,
                    body.to_string().as_bytes(),
                ),
            );
        }
    }
    // Stations inside --allow whose fixtures point anywhere above.
    let stations = allowed.join("stations");
    std::fs::create_dir_all(&stations).unwrap();
    for (i, p) in paths.iter().enumerate() {
        let q = json!(p);
        for (j, body) in [
            format!("name = \"s\"\n[robot]\nkind = \"emulated\"\nrobot = {q}\n"),
            format!("name = \"s\"\n[robot]\nkind = \"emulated\"\nlayout = {q}\n"),
            format!("name = \"s\"\n[dynamometer]\nkind = \"emulated\"\nmotor = {q}\n"),
        ]
        .iter()
        .enumerate()
        {
            let station = stations.join(format!("s{i}-{j}.toml"));
            std::fs::write(&station, body).unwrap();
            add(
                format!("station {i} key {j}: {p:?}"),
                request(
                    &address,
                    "POST",
                    "/campaigns",
                    json_h,
                    json!({"campaign_toml": campaign, "station": station})
                        .to_string()
                        .as_bytes(),
                ),
            );
        }
    }
    // Campaigns that are not valid, one per fault.
    let toml_faults = [
        "name = \"../x\"\n[[protocol]]\nkind = \"free-fall\"\n",
        "name = \"/abs\"\n[[protocol]]\nkind = \"free-fall\"\n",
        "name = \"x\"\n[[protocol]]\nkind = \"free-fall\"\nname = \"../../escape\"\n",
        "name = \"x\"\n[[protocol]]\nkind = \"free-fall\"\nname = \"/tmp/abs\"\n",
        "name = \"x\"\n[[protocol]]\nkind = \"free-fall\"\nname = \"\"\n",
        "name = \"x\"\n[[protocol]]\nkind = \"free-fall\"\nname = \"a\\nb\"\n",
        "name = \"x\"\n[[protocol]]\nkind = \"moonwalk\"\n",
        "name = \"x\"\n",
        "name = \"x\"\n[[protocol]]\nkind = \"free-fall\"\ntrials = -1\n",
        "name = \"x\"\n[[protocol]]\nkind = \"free-fall\"\ntrials = 1e9\n",
        "name = \"x\"\n[[protocol]]\nkind = \"open-loop-battery\"\nleg_hz = [nan]\n",
        "name = \"x\"\n[[protocol]]\nkind = \"open-loop-battery\"\nleg_hz = [inf]\n",
        "name = \"x\"\n[[protocol]]\nkind = \"open-loop-battery\"\nleg_hz = [-1]\n",
        "name = \"x\"\n[[protocol]]\nkind = \"tail-step\"\nleg_hz = [10]\n",
        "name = \"x\"\n[[protocol]]\nkind = \"closed-loop-battery\"\ncommands_deg = [720]\n",
        "name = \"x\"\n[[protocol]]\nkind = \"free-fall\"\ntrails = 3\n",
        "name = 5\n",
        "= = =\n",
        "name = \"x\"\n[[protocol]]\nkind = \"free-fall\"\n[[protocol]]\nkind = \"free-fall\"\n",
        "name = \"x\"\nseed = -3\n[[protocol]]\nkind = \"free-fall\"\n",
        "name = \"x\"\n[[protocol]]\nkind = \"dyno-sweep\"\n",
        "name = \"x\"\n[[protocol]]\nkind = \"dyno-sweep\"\ntorque_unit = \"furlong\"\nspeed_points_rpm = [1, 2]\ntorque_points = [1, 2]\nsettle_s = 1\nreadings_per_point = 3\nreading_interval_s = 0.1\nramp_rate_rpm_s = 100\n",
        "name = \"x\"\n[[protocol]]\nkind = \"slope-friction\"\nmax_angle_deg = 90\n",
        "name = \"x\"\n[[protocol]]\nkind = \"slope-friction\"\ntolerance_deg = 0\n",
        "name = \"x\"\n[[protocol]]\nkind = \"slope-friction\"\nrepeats = 100000\n",
        "name = \"x\"\n[[protocol]]\nkind = \"closed-loop-battery\"\nleg_hz = [5, 10]\n",
        "name = \"x\"\n[[protocol]]\nkind = \"closed-loop-battery\"\nmax_rms_error_deg = -1\n",
        "name = \"x\"\n[[protocol]]\nkind = \"tail-step\"\nstep_deg = 400\n",
        "name = \"x\"\n[[protocol]]\nkind = \"tail-step\"\nhold_s = 1e308\n",
        "name = \"x\"\n[[protocol]]\nkind = \"open-loop-battery\"\ntail_reset_deg = 999\n",
        "name = \"x\"\n[[protocol]]\nkind = \"open-loop-battery\"\nleg_gains = [1, 2]\n",
        "name = \"x\"\n[[protocol]]\nkind = \"open-loop-battery\"\nrun_s = 0\n",
        "name = \"x\"\n[[protocol]]\nkind = \"free-fall\"\nactuation_s = -1\n",
        "name = \"x\"\n[[protocol]]\n",
        "name = \"x\"\nprotocol = 3\n",
        "name = \"x\"\nprotocol = [1, 2]\n",
        "name = \"x\"\n[protocol]\nkind = \"free-fall\"\n",
        "name = \"x\"\ncolour = \"red\"\n[[protocol]]\nkind = \"free-fall\"\n",
        "name = \"x\"\n[[protocol]]\nkind = [\"free-fall\"]\n",
        "name = \"x\"\n[[protocol]]\nkind = \"free-fall\"\n[[protocol]]\nkind = \"free-fall\"\nname = \"FREE-FALL\"\n",
    ];
    for (i, t) in toml_faults.iter().enumerate() {
        add(
            format!("campaign fault {i}"),
            request(
                &address,
                "POST",
                "/campaigns",
                json_h,
                json!({"campaign_toml": t}).to_string().as_bytes(),
            ),
        );
    }
    // Plans too big to make (each a different list or count).
    let big = |key: &str, n: usize| {
        let list = vec!["5"; n].join(", ");
        format!("name = \"x\"\n[[protocol]]\nkind = \"open-loop-battery\"\n{key} = [{list}]\n")
    };
    for (i, n) in [65usize, 500, 5000, 20000].iter().enumerate() {
        add(
            format!("big plan {i}"),
            request(
                &address,
                "POST",
                "/campaigns",
                json_h,
                json!({"campaign_toml": big("leg_hz", *n)})
                    .to_string()
                    .as_bytes(),
            ),
        );
    }
    // Headers a web page or a careless client sends.
    let header_sets = [
        "Content-Type: text/plain\r\n",
        "Content-Type: application/x-www-form-urlencoded\r\n",
        "Content-Type: multipart/form-data; boundary=x\r\n",
        "Content-Type: application/json\r\nOrigin: http://evil.example\r\n",
        "Content-Type: application/json\r\nOrigin: null\r\n",
        "Content-Type: application/json\r\nOrigin: http://127.0.0.1:1\r\n",
        "Content-Type: application/json\r\nSec-Fetch-Site: cross-site\r\n",
        "Content-Type: application/json\r\nSec-Fetch-Site: same-site\r\n",
        "Content-Type: text/json\r\n",
        "",
    ];
    let good = json!({"campaign_toml": campaign}).to_string();
    for (i, h) in header_sets.iter().enumerate() {
        add(
            format!("headers {i}"),
            request(&address, "POST", "/campaigns", h, good.as_bytes()),
        );
    }
    // Ids and routes that do not exist, or are not what they seem.
    let ids = [
        "c9999",
        "c0000",
        "C0001",
        "c-1",
        "..",
        "%2e%2e",
        "..%2f..%2fetc%2fpasswd",
        "%00",
        "%ff%fe",
        "x".repeat(2000).leak(),
        "c0001%20",
        "c0001;rm",
        "%3Cscript%3E",
        "\u{263a}",
        "c1",
    ];
    for (i, id) in ids.iter().enumerate() {
        for (j, (method, tail)) in [
            ("GET", ""),
            ("POST", "/cancel"),
            ("GET", "/report"),
            ("GET", "/report?format=pdf"),
            ("GET", "/events"),
            ("GET", "/live"),
            ("POST", "/prompt"),
        ]
        .iter()
        .enumerate()
        {
            add(
                format!("id {i} route {j}"),
                request(&address, method, &format!("/campaigns/{id}{tail}"), "", b""),
            );
        }
    }
    let odd_routes = [
        ("GET", "/index.html"),
        ("POST", "/"),
        ("POST", "/console.js"),
        ("GET", "/console.js/x"),
        ("POST", "/files"),
        ("GET", "/files/../../etc/passwd"),
        ("DELETE", "/devices"),
        ("GET", "/etc/passwd"),
        ("GET", "/campaigns/"),
        ("GET", "/campaigns//cancel"),
        ("PUT", "/campaigns"),
        ("DELETE", "/campaigns"),
        ("PATCH", "/campaigns"),
        ("DELETE", "/campaigns/c0001"),
        ("POST", "/health"),
        ("PUT", "/health"),
        ("GET", "/health/x"),
        ("GET", "/campaigns/c0001/report/../../x"),
        ("TRACE", "/campaigns"),
        ("GET", "/campaigns/c9999/report?format=%zz"),
        ("GET", "/%"),
    ];
    for (i, (method, path)) in odd_routes.iter().enumerate() {
        add(
            format!("route {i} {method} {path}"),
            request(&address, method, path, "", b""),
        );
    }
    // Requests the HTTP layer itself must refuse.
    let raw_faults: Vec<Vec<u8>> = vec![
        format!("GET /health HTTP/1.1\r\nHost: {address}\r\nX-Big: {}\r\n\r\n", "a".repeat(200_000)).into_bytes(),
        format!("GET /{} HTTP/1.1\r\nHost: {address}\r\n\r\n", "a".repeat(100_000)).into_bytes(),
        b"GARBAGE\r\n\r\n".to_vec(),
        b"\x16\x03\x01\x02\x00\x01\x00\x01\xfc\x03\x03".to_vec(),
        b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n".to_vec(),
        b"GET / HTTP/9.9\r\n\r\n".to_vec(),
        format!("POST /campaigns HTTP/1.1\r\nHost: {address}\r\n{json_h}Transfer-Encoding: chunked\r\n\r\nzz\r\n").into_bytes(),
        format!("POST /campaigns HTTP/1.1\r\nHost: {address}\r\n{json_h}Content-Length: 5\r\nContent-Length: 7\r\n\r\n12345").into_bytes(),
        format!("GET /health HTTP/1.1\r\nHost: {address}\r\nBad Header\r\n\r\n").into_bytes(),
        format!("GET http://evil.example/campaigns/c9999 HTTP/1.1\r\nHost: {address}\r\nConnection: close\r\n\r\n").into_bytes(),
        format!("get /campaigns/c9999 HTTP/1.1\r\nHost: {address}\r\nConnection: close\r\n\r\n").into_bytes(),
        b"GET /campaigns/c9999 HTTP/1.0\r\n\r\n".to_vec(),
        format!("POST /campaigns HTTP/1.1\r\nHost: {address}\r\n{json_h}Content-Length: 99999999999999999999\r\n\r\n").into_bytes(),
        format!("GET /campaigns/c9999\x00 HTTP/1.1\r\nHost: {address}\r\n\r\n").into_bytes(),
        format!("GET /campaigns/c9999 HTTP/1.1\r\nHost: {address}\r\n{}\r\n", "X-A: b\r\n".repeat(500)).into_bytes(),
    ];
    for (i, r) in raw_faults.into_iter().enumerate() {
        add(format!("raw fault {i}"), r);
    }
    // Bodies announced or sent over the limit.
    for (i, n) in [300 * 1024usize, 1_000_000].iter().enumerate() {
        let body = vec![b' '; *n];
        add(
            format!("oversize {i}"),
            request(&address, "POST", "/campaigns", json_h, &body),
        );
    }
    add(
        "announced a gigabyte".into(),
        format!("POST /campaigns HTTP/1.1\r\nHost: {address}\r\n{json_h}Content-Length: 1000000000\r\nConnection: close\r\n\r\n{{").into_bytes(),
    );
    add(
        "announced a negative length".into(),
        format!("POST /campaigns HTTP/1.1\r\nHost: {address}\r\n{json_h}Content-Length: -5\r\nConnection: close\r\n\r\n").into_bytes(),
    );

    let distinct: BTreeSet<&Vec<u8>> = requests.iter().map(|r| &r.1).collect();
    assert_eq!(distinct.len(), requests.len(), "a request is repeated");
    assert!(requests.len() >= 300, "{} requests", requests.len());
    for (label, bytes) in &requests {
        let (status, body) = send_raw(&address, bytes);
        assert!(
            status == 0 || (400..500).contains(&status),
            "{label}: {status} {body}"
        );
        assert!(
            !body.contains(SECRET),
            "{label}: leaked the sentinel: {body}"
        );
        // Answers from the routes are JSON errors; the HTTP layer's own
        // refusals of unparseable requests (status 0, or 400 with no body)
        // carry none.
        if !body.is_empty() {
            let v: Value = serde_json::from_str(&body)
                .unwrap_or_else(|_| panic!("{label}: {status}: not JSON: {body}"));
            assert!(
                v["error"].as_str().is_some_and(|e| !e.is_empty()),
                "{label}: {body}"
            );
        }
    }
    let (status, health) = get(&format!("{}/health", d.url));
    assert_eq!(status, 200, "the daemon is alive: {health}");
    assert_eq!(files_under(&outside), outside_before, "written outside");
    let allowed_files: Vec<String> = files_under(&allowed)
        .into_iter()
        .filter(|f| !f.starts_with("runs/") && !f.starts_with("stations/") && f != "link.toml")
        .collect();
    assert!(
        allowed_files.is_empty(),
        "written outside the runs folder: {allowed_files:?}"
    );
    eprintln!("{} distinct hostile requests", requests.len());
    std::fs::remove_dir_all(root).ok();
}
