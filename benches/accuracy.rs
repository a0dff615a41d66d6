//! Benchmark (issue 18): how far the adaptive integration's trial results
//! lie from fixed-step runs of the same campaign, and from itself at a
//! tighter tolerance. `protocols/paper.toml` is run on the emulated station
//! six ways (adaptive at rtol 1e-9, the default, and at 1e-11; fixed RK4
//! steps of 2 µs, 1 µs and 0.5 µs), every trial result and extra of `results.csv`
//! is compared between pairs, and the share within 1e-4 (relative, of the
//! larger of the two) is printed per protocol with the median and largest
//! difference.
//!
//! A fixed step takes every switch (a stop, a kink, stick or slip) at the end
//! of the step it falls in, an error of the order of the step; the
//! firmware's controllers then act on sensor counts rounded to whole
//! numbers, so a difference in the physics can flip a count and a closed-
//! loop trial's course. The pairs separate the two: the fixed steps against
//! each other and against the adaptive runs show the fixed step's own
//! error, the two tolerances the rounding flips alone.
//!
//! `cargo bench --bench accuracy` (about 20 minutes: the 0.5 µs run is ten
//! of them); a plain `cargo test --benches` runs only the two adaptive
//! runs, as a smoke test.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

/// One run's results: (protocol, trial, column) → value.
type Results = BTreeMap<(String, String, String), f64>;

fn run(root: &Path, scratch: &Path, name: &str, setting: &str) -> Results {
    let station = std::fs::read_to_string(root.join("fixtures/stations/emulated.toml"))
        .expect("the emulated station");
    let fixtures = root.join("fixtures").to_string_lossy().into_owned();
    let station = station
        .replace("\"../", &format!("\"{fixtures}/"))
        .replacen("seed = 1\n", &format!("seed = 1\n{setting}\n"), 1);
    let file = scratch.join(format!("{name}.toml"));
    std::fs::write(&file, station).unwrap();
    let out = scratch.join(name);
    let status = Command::new(env!("CARGO_BIN_EXE_rig"))
        .args(["run", "protocols/paper.toml", "--quiet", "--station"])
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .current_dir(root)
        .output()
        .expect("rig runs");
    assert!(
        status.status.success(),
        "{name}: {}",
        String::from_utf8_lossy(&status.stderr)
    );
    let dir: PathBuf = std::fs::read_dir(&out)
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let mut reader = csv::Reader::from_path(dir.join("results.csv")).unwrap();
    let head = reader.headers().unwrap().clone();
    let skip = [
        "protocol",
        "kind",
        "trial",
        "unit",
        "seed",
        "method",
        "leg_hz",
        "command_deg",
        "repeat",
        "hit_stop",
    ];
    let mut results = Results::new();
    for record in reader.records() {
        let record = record.unwrap();
        for (column, value) in head.iter().zip(record.iter()) {
            if skip.contains(&column) {
                continue;
            }
            if let Ok(v) = value.parse::<f64>() {
                results.insert(
                    (record[0].to_string(), record[2].to_string(), column.into()),
                    v,
                );
            }
        }
    }
    results
}

/// Per protocol: values compared, share within 1e-4, median and largest
/// relative difference.
fn compare(a: &Results, b: &Results) -> BTreeMap<String, (usize, f64, f64, f64)> {
    let mut by_protocol: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for (key, x) in a {
        let Some(y) = b.get(key) else { continue };
        let scale = x.abs().max(y.abs());
        let d = if scale == 0.0 {
            0.0
        } else {
            (x - y).abs() / scale
        };
        by_protocol.entry(key.0.clone()).or_default().push(d);
    }
    by_protocol
        .into_iter()
        .map(|(p, mut d)| {
            d.sort_by(f64::total_cmp);
            let within = d.iter().filter(|&&v| v <= 1e-4).count() as f64 / d.len() as f64;
            (p, (d.len(), within, d[d.len() / 2], d[d.len() - 1]))
        })
        .collect()
}

fn main() {
    let full = std::env::args().any(|a| a == "--bench");
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let scratch = std::env::temp_dir().join(format!("rig-bench-accuracy-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&scratch);
    std::fs::create_dir_all(&scratch).unwrap();
    let mut runs = vec![
        ("adaptive 1e-9", "integration_rtol = 1e-9"),
        ("adaptive 1e-11", "integration_rtol = 1e-11"),
    ];
    if full {
        runs.push(("fixed 1 µs", "fixed_step_us = 1"));
        runs.push(("fixed 2 µs", "fixed_step_us = 2"));
        runs.push(("fixed 0.5 µs", "fixed_step_us = 0.5"));
    }
    let results: Vec<(&str, Results)> = runs
        .iter()
        .enumerate()
        .map(|(i, (name, setting))| (*name, run(root, &scratch, &format!("run{i}"), setting)))
        .collect();
    println!(
        "protocols/paper.toml, trial results and extras compared between integrations (relative difference, of the larger value)"
    );
    let mut pairs = vec![(0, 1)];
    if full {
        pairs.extend([(2, 0), (2, 1), (3, 2), (3, 1), (4, 1), (4, 2)]);
    }
    let mut all = (0usize, 0.0f64);
    // The fixed steps' share within 1e-4 of the tighter adaptive run, by
    // step: whether the fixed step converges on the adaptive answer.
    let mut towards_adaptive = Vec::new();
    for (i, j) in pairs {
        println!();
        println!("{} against {}", results[i].0, results[j].0);
        println!("protocol          values   within 1e-4   median diff   largest diff");
        let mut total = (0usize, 0.0f64);
        for (protocol, (n, within, median, largest)) in compare(&results[i].1, &results[j].1) {
            println!(
                "{protocol:<16} {n:>7}   {:>10.1} %   {median:>11.1e}   {largest:>12.1e}",
                within * 100.0
            );
            total.0 += n;
            total.1 += within * n as f64;
        }
        let share = total.1 / total.0 as f64;
        println!(
            "all              {:>7}   {:>10.1} %",
            total.0,
            share * 100.0
        );
        if (i, j) == (2, 0) {
            all = (total.0, share);
        }
        if j == 1 && i >= 2 {
            towards_adaptive.push((i, results[i].0, share));
        }
    }
    if full {
        println!();
        println!("fixed steps against adaptive 1e-11, share of values within 1e-4, by step:");
        // Runs 3, 2, 4: steps of 2, 1 and 0.5 µs.
        towards_adaptive.sort_by_key(|&(i, ..)| [3, 2, 4].iter().position(|&r| r == i));
        for (_, name, share) in &towards_adaptive {
            println!("{name:<14} {:>6.1} %", share * 100.0);
        }
        let shares: Vec<String> = towards_adaptive
            .iter()
            .map(|(_, name, share)| format!("{share:.3}@{}", name.replace(' ', "_")))
            .collect();
        println!(
            "SUMMARY accuracy_share_within_1e-4_of_1us={:.3} values={} fixed_vs_adaptive_1e-11={}",
            all.1,
            all.0,
            shares.join(",")
        );
    } else {
        println!(
            "(two adaptive runs: a smoke test; `cargo bench --bench accuracy` adds the fixed steps)"
        );
    }
    let _ = std::fs::remove_dir_all(&scratch);
}
