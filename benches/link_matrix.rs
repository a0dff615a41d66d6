//! The link under faults (issue 14), as a benchmark and not a timed test:
//! API modes 1 and 2 × 57600 and 230400 baud × six fault settings, each cell
//! a separate `rig emulate robot --pty --pace` process serving five
//! campaigns of a small open-loop battery (`tests/campaigns/capture/`) run
//! one after another by `rig run` on a serial station naming the PTY. Cells
//! run side by side (they wait on the line, not the CPU).
//!
//! Per cell it checks that every campaign finished with every sample, that
//! no trial was counted twice, and that every trial's telemetry equals,
//! value for value, one recording the twin saved (its `--sent-log`), so a
//! damaged sample that got through is counted; and it reports the
//! read-back's fill of the line (the journal's `readback.line_fill`).
//! Targets: fill ≥ 0.9 without faults, ≥ 0.6 with 2 % of frames dropped.
//!
//! `cargo bench --bench link_matrix` (about 5 minutes); `RIG_MATRIX_RUNS=N`
//! changes the campaigns per cell.

use rig_campaign::record::{Event, Journal};
use rig_wire::Layout;
use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::Instant;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");
const CAMPAIGN: &str = "tests/campaigns/capture/campaign.toml";

/// One fault setting: its name and the emulator's options for it.
const FAULTS: &[(&str, &[&str])] = &[
    ("no faults", &[]),
    ("drop 2 %", &["--drop", "0.02"]),
    ("corrupt 0.5 %", &["--corrupt", "0.005"]),
    ("delay 20 ms", &["--delay-ms", "20"]),
    (
        "all three",
        &["--drop", "0.02", "--corrupt", "0.005", "--delay-ms", "20"],
    ),
    ("length bit flips 2 %", &["--flip-length", "0.02"]),
];

struct Cell {
    mode: u8,
    baud: u32,
    faults: usize,
}

#[derive(Default)]
struct Outcome {
    finished: usize,
    campaigns: usize,
    trials: usize,
    counted_twice: usize,
    samples: usize,
    corrupt_accepted: usize,
    unmatched_trials: usize,
    retried: usize,
    fills: Vec<f64>,
    seconds: f64,
    failures: Vec<String>,
}

struct Emulator(Child);
impl Drop for Emulator {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn emulator(cell: &Cell, seed: usize, sent_log: &Path) -> (Emulator, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_rig"))
        .args(["emulate", "robot", "--pty", "--pace"])
        .args(["--api-mode", &cell.mode.to_string()])
        .args(["--baud", &cell.baud.to_string()])
        .args(["--seed", &seed.to_string()])
        .args(["--sent-log", sent_log.to_str().unwrap()])
        .args(FAULTS[cell.faults].1)
        .current_dir(ROOT)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("rig emulate runs");
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    (Emulator(child), line.trim().to_string())
}

/// Every recording in a sent log, as telemetry CSV rows (the values
/// formatted as `rig run` writes them).
fn sent_rows(log: &Path, layout: &Layout) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(log).unwrap_or_default();
    text.lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .map(|v| {
            v["samples"]
                .as_array()
                .unwrap()
                .iter()
                .map(|hex| {
                    let hex = hex.as_str().unwrap();
                    let bytes: Vec<u8> = (0..hex.len())
                        .step_by(2)
                        .map(|i| u8::from_str_radix(&hex[i..i + 2], 16).unwrap())
                        .collect();
                    let s = layout.decode(&bytes).unwrap();
                    s.values
                        .iter()
                        .map(|v| format!("{v}"))
                        .collect::<Vec<_>>()
                        .join(",")
                })
                .collect()
        })
        .collect()
}

fn run_cell(cell: &Cell, index: usize, runs: usize, scratch: &Path) -> Outcome {
    let dir = scratch.join(format!("cell-{index}"));
    std::fs::create_dir_all(&dir).unwrap();
    let sent_log = dir.join("sent.jsonl");
    let (_emu, pty) = emulator(cell, 100 + index, &sent_log);
    let station = dir.join("station.toml");
    std::fs::write(
        &station,
        format!(
            "name = \"matrix\"\n\n[robot]\nkind = \"serial\"\nport = \"{pty}\"\nbaud = {}\napi_mode = {}\nrobot = \"{ROOT}/fixtures/robots/taylroach.toml\"\nlayout = \"taylroach-v1\"\n",
            cell.baud, cell.mode
        ),
    )
    .unwrap();
    let layout = Layout::builtin("taylroach-v1").unwrap();
    let mut out = Outcome::default();
    let started = Instant::now();
    for run in 0..runs {
        out.campaigns += 1;
        let runs_dir = dir.join(format!("run-{run}"));
        let status = Command::new(env!("CARGO_BIN_EXE_rig"))
            .args(["run", CAMPAIGN, "-q", "--station"])
            .arg(&station)
            .arg("--out")
            .arg(&runs_dir)
            .current_dir(ROOT)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .output()
            .unwrap();
        if !status.status.success() {
            let err = String::from_utf8_lossy(&status.stderr);
            out.failures.push(format!(
                "run {run}: {}",
                err.lines().last().unwrap_or("").trim()
            ));
            continue;
        }
        out.finished += 1;
        let run_dir = std::fs::read_dir(&runs_dir)
            .unwrap()
            .next()
            .unwrap()
            .unwrap()
            .path();
        let journal = Journal::read(&run_dir).unwrap();
        let mut per_trial: BTreeMap<usize, usize> = BTreeMap::new();
        // The twin logs a recording once it is whole: give the logger a beat.
        std::thread::sleep(std::time::Duration::from_millis(200));
        let sent = sent_rows(&sent_log, &layout);
        for e in journal.events() {
            match e {
                Event::TrialAttemptFailed(_) => out.retried += 1,
                Event::TrialDone(t) => {
                    *per_trial.entry(t.trial).or_default() += 1;
                    out.trials += 1;
                    if let Some(fill) = t.readback.as_ref().and_then(|r| r.line_fill) {
                        out.fills.push(fill);
                    }
                    let csv =
                        std::fs::read_to_string(run_dir.join(t.file.as_ref().unwrap())).unwrap();
                    let rows: Vec<&str> = csv.lines().skip(1).collect();
                    out.samples += rows.len();
                    // The recording of the same length that differs least.
                    let differing = sent
                        .iter()
                        .filter(|r| r.len() == rows.len())
                        .map(|r| r.iter().zip(&rows).filter(|(a, b)| a != b).count())
                        .min();
                    match differing {
                        Some(0) => {}
                        Some(n) => out.corrupt_accepted += n,
                        None => out.unmatched_trials += 1,
                    }
                }
                _ => {}
            }
        }
        out.counted_twice += per_trial.values().filter(|&&n| n > 1).count();
    }
    out.seconds = started.elapsed().as_secs_f64();
    out
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    if s.is_empty() {
        return f64::NAN;
    }
    s[s.len() / 2]
}

fn main() {
    if std::env::args().any(|a| a == "--test" || a == "--list") {
        // `cargo test --benches`: nothing small enough to smoke-test here.
        return;
    }
    let runs: usize = std::env::var("RIG_MATRIX_RUNS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(5);
    let scratch = std::env::temp_dir().join(format!("rig-link-matrix-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&scratch);
    let mut cells = Vec::new();
    for mode in [1u8, 2] {
        for baud in [57_600u32, 230_400] {
            for faults in 0..FAULTS.len() {
                cells.push(Cell { mode, baud, faults });
            }
        }
    }
    let total = Instant::now();
    let results: Arc<Mutex<Vec<Option<Outcome>>>> =
        Arc::new(Mutex::new((0..cells.len()).map(|_| None).collect()));
    let next = Arc::new(Mutex::new(0usize));
    let cells = Arc::new(cells);
    let workers: Vec<_> = (0..8)
        .map(|_| {
            let (results, next, cells, scratch) = (
                results.clone(),
                next.clone(),
                cells.clone(),
                scratch.clone(),
            );
            std::thread::spawn(move || {
                loop {
                    let i = {
                        let mut n = next.lock().unwrap();
                        let i = *n;
                        *n += 1;
                        i
                    };
                    let Some(cell) = cells.get(i) else { return };
                    let outcome = run_cell(cell, i, runs, &scratch);
                    eprintln!(
                        "link_matrix: cell {} of {} done ({} of {} finished)",
                        i + 1,
                        cells.len(),
                        outcome.finished,
                        outcome.campaigns
                    );
                    results.lock().unwrap()[i] = Some(outcome);
                }
            })
        })
        .collect();
    for w in workers {
        w.join().unwrap();
    }
    let results = results.lock().unwrap();
    println!(
        "Link matrix: {runs} campaigns per cell of `{CAMPAIGN}` (2 open-loop trials, {} samples each), each cell a separate `rig emulate robot --pty --pace` on a real PTY; {:.0} s in all, 8 cells at a time.",
        results
            .iter()
            .flatten()
            .find(|o| o.trials > 0)
            .map_or(0, |o| o.samples / o.trials),
        total.elapsed().as_secs_f64()
    );
    println!();
    println!(
        "| API mode | baud | faults | campaigns finished | trials (retried attempts) | counted twice | samples | corrupt samples accepted | read-back line fill, median (min) | target | s |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    let (mut all_ok, mut worst_clean, mut worst_drop) = (true, f64::INFINITY, f64::INFINITY);
    for (cell, o) in cells.iter().zip(results.iter()) {
        let o = o.as_ref().unwrap();
        let min = o.fills.iter().copied().fold(f64::INFINITY, f64::min);
        let target = match cell.faults {
            0 => {
                worst_clean = worst_clean.min(min);
                Some(0.9)
            }
            1 => {
                worst_drop = worst_drop.min(min);
                Some(0.6)
            }
            _ => None,
        };
        let ok = o.finished == o.campaigns
            && o.counted_twice == 0
            && o.corrupt_accepted == 0
            && o.unmatched_trials == 0
            && target.is_none_or(|t| min >= t);
        all_ok &= ok;
        println!(
            "| {} | {} | {} | {} of {} | {} ({}) | {} | {} | {}{} | {:.2} ({:.2}) | {} | {:.0} |",
            cell.mode,
            cell.baud,
            FAULTS[cell.faults].0,
            o.finished,
            o.campaigns,
            o.trials,
            o.retried,
            o.counted_twice,
            o.samples,
            o.corrupt_accepted,
            if o.unmatched_trials > 0 {
                format!(", {} trials matching no recording", o.unmatched_trials)
            } else {
                String::new()
            },
            median(&o.fills),
            min,
            target.map_or("-".to_string(), |t| format!("≥ {t}")),
            o.seconds
        );
    }
    for (cell, o) in cells.iter().zip(results.iter()) {
        for f in &o.as_ref().unwrap().failures {
            println!(
                "\nfailed (mode {}, {} baud, {}): {f}",
                cell.mode, cell.baud, FAULTS[cell.faults].0
            );
        }
    }
    println!();
    println!(
        "SUMMARY link_matrix_all_cells_pass={} link_matrix_min_fill_clean={worst_clean:.3} link_matrix_min_fill_drop={worst_drop:.3}",
        u8::from(all_ok)
    );
    let _ = std::fs::remove_dir_all(&scratch);
}
