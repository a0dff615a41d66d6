//! Benchmark of the daemon's API (issue 7): latency of status requests
//! (GET /campaigns/{id}, one after another from one client) while the paper
//! campaign runs on the emulated station, and with the daemon idle.
//! `cargo bench --bench daemon`; a plain `cargo test --benches` runs it
//! briefly as a smoke test.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn report(label: &str, mut ms: Vec<f64>, seconds: f64) {
    ms.sort_by(f64::total_cmp);
    println!(
        "{label:<28} {:>6} requests  {:>7.0}/s  median {:.3} ms  p90 {:.3}  p99 {:.3}  max {:.3}",
        ms.len(),
        ms.len() as f64 / seconds,
        percentile(&ms, 0.5),
        percentile(&ms, 0.9),
        percentile(&ms, 0.99),
        ms[ms.len() - 1]
    );
}

fn main() {
    let full = std::env::args().any(|a| a == "--bench");
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let runs = std::env::temp_dir().join(format!("rig-bench-daemon-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&runs);
    let mut child = Command::new(env!("CARGO_BIN_EXE_rig"))
        .args(["daemon", "--listen", "127.0.0.1:0", "--runs"])
        .arg(&runs)
        .current_dir(root)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("rig runs");
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let url = line.trim().rsplit(' ').next().unwrap().to_string();
    let agent: ureq::Agent = ureq::Agent::config_builder()
        .http_status_as_error(false)
        .build()
        .into();
    let campaign = if full {
        "protocols/paper.toml"
    } else {
        "protocols/dyno-sweep.toml"
    };
    let mut r = agent
        .post(format!("{url}/campaigns"))
        .header("Content-Type", "application/json")
        .send(format!("{{\"campaign\": \"{campaign}\"}}"))
        .unwrap();
    let job: serde_json::Value =
        serde_json::from_str(&r.body_mut().read_to_string().unwrap()).unwrap();
    let id = job["id"].as_str().unwrap().to_string();
    let status_url = format!("{url}/campaigns/{id}");
    let mut busy = Vec::new();
    let start = Instant::now();
    let mut state = String::new();
    while state != "finished" && start.elapsed() < Duration::from_secs(120) {
        let t = Instant::now();
        let mut r = agent.get(&status_url).call().unwrap();
        let text = r.body_mut().read_to_string().unwrap();
        busy.push(t.elapsed().as_secs_f64() * 1e3);
        state = serde_json::from_str::<serde_json::Value>(&text).unwrap()["state"]
            .as_str()
            .unwrap_or("")
            .to_string();
    }
    let busy_s = start.elapsed().as_secs_f64();
    let mut idle = Vec::new();
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(if full { 3 } else { 1 }) {
        let t = Instant::now();
        let mut r = agent.get(&status_url).call().unwrap();
        let _ = r.body_mut().read_to_string();
        idle.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let idle_s = start.elapsed().as_secs_f64();
    let _ = child.kill();
    let _ = child.wait();
    let _ = std::fs::remove_dir_all(&runs);
    println!(
        "daemon status latency, one client, sequential GET /campaigns/{{id}} on loopback ({campaign})"
    );
    let mut sorted = busy.clone();
    sorted.sort_by(f64::total_cmp);
    let busy_median = percentile(&sorted, 0.5);
    report("while the campaign runs", busy, busy_s);
    report("idle", idle, idle_s);
    println!("SUMMARY daemon_status_median_ms={busy_median:.3}");
    if !full {
        println!("(a short run: a smoke test; `cargo bench --bench daemon` measures)");
    }
}
