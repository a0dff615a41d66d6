//! Benchmark of CI against the twin (issue 17), with the release binary:
//!
//! 1. `rig run protocols/ci.toml`: wall seconds (median of 5, and the
//!    spread); the target is under a minute on the 2-core machine.
//! 2. `rig compare` on 20 pairs of runs of ci.toml that differ only in their
//!    seed: how many pairs show no significant difference on any condition
//!    (Holm across conditions, 5 %). With a true null that is 19 of 20 on
//!    average (a family-wise 5 %); the issue asks for at least 18.
//! 3. The same comparison where run B's closed-loop battery has a weaker
//!    tail gain (kp 1 instead of 200, whose turns stop about 13° short
//!    of 60° on the twin) on 5 seed pairs: how often the
//!    regression is found (a difference that is there must be seen).
//!
//! `cargo bench --bench ci`; a plain `cargo test --benches` runs one of
//! each as a smoke test.

use rig_report::compare::{Finding, compare};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// Run `campaign` with `seed` into `out`; the run directory. A run outside
/// one of ci.toml's limits exits 1 and is still a run to compare.
fn run(campaign: &Path, seed: u64, out: &Path) -> PathBuf {
    let _ = std::fs::remove_dir_all(out);
    let status = Command::new(env!("CARGO_BIN_EXE_rig"))
        .arg("run")
        .arg(campaign)
        .args(["--seed", &seed.to_string(), "--quiet", "--out"])
        .arg(out)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("rig runs");
    assert!(
        matches!(status.status.code(), Some(0 | 1)),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    std::fs::read_dir(out)
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path()
}

fn main() {
    let full = std::env::args().any(|a| a == "--bench");
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let scratch = std::env::temp_dir().join(format!("rig-bench-ci-{}", std::process::id()));
    std::fs::create_dir_all(&scratch).unwrap();
    let ci = root.join("protocols/ci.toml");

    let mut walls = Vec::new();
    for i in 0..if full { 5 } else { 1 } {
        let start = Instant::now();
        let status = Command::new(env!("CARGO_BIN_EXE_rig"))
            .args(["run", "protocols/ci.toml", "--quiet", "--out"])
            .arg(scratch.join(format!("wall-{i}")))
            .current_dir(root)
            .output()
            .expect("rig runs");
        walls.push(start.elapsed().as_secs_f64());
        assert!(
            status.status.success(),
            "protocols/ci.toml falls outside its limits: {}",
            String::from_utf8_lossy(&status.stderr)
        );
    }
    walls.sort_by(f64::total_cmp);
    let median = walls[walls.len() / 2];
    println!(
        "protocols/ci.toml on the emulated station, release binary, {} runs: median {median:.2} s (fastest {:.2}, slowest {:.2}); target under 60 s",
        walls.len(),
        walls[0],
        walls[walls.len() - 1]
    );
    println!("SUMMARY ci_campaign_wall_s={median:.2} target=60");

    let pairs = if full { 20 } else { 1 };
    let mut quiet = 0;
    println!("rig compare, two seeds of protocols/ci.toml ({pairs} pairs):");
    for k in 0..pairs {
        let (sa, sb) = (1000 + 2 * k, 1001 + 2 * k);
        let a = run(&ci, sa, &scratch.join("pair-a"));
        let b = run(&ci, sb, &scratch.join("pair-b"));
        let c = compare(&a, &b).expect("the runs compare");
        let significant: Vec<String> = c
            .significant()
            .iter()
            .map(|r| {
                format!(
                    "{} at {} ({}, p {:.4})",
                    r.protocol, r.condition, r.statistic, r.p_holm
                )
            })
            .collect();
        if significant.is_empty() {
            quiet += 1;
        }
        println!(
            "  seeds {sa} and {sb}: {} conditions, {}",
            c.rows.len(),
            if significant.is_empty() {
                "no significant difference".to_string()
            } else {
                format!("significant: {}", significant.join("; "))
            }
        );
    }
    println!(
        "{quiet} of {pairs} seed pairs show no significant difference (target: at least 18 of 20)"
    );
    println!("SUMMARY compare_seed_pairs_quiet={quiet} of={pairs} target=18");

    let text = std::fs::read_to_string(&ci).unwrap();
    let weak_text = text.replace(
        "kind = \"closed-loop-battery\"\n",
        "kind = \"closed-loop-battery\"\ntail_gains = [1, 0, 8, 0, 0]\n",
    );
    assert_ne!(text, weak_text, "ci.toml has a closed-loop battery");
    let weak = scratch.join("ci-weak-tail.toml");
    std::fs::write(
        &weak,
        weak_text.replace("name = \"ci\"", "name = \"ci-weak-tail\""),
    )
    .unwrap();
    let weak_pairs = if full { 5 } else { 1 };
    let mut found = 0;
    println!(
        "rig compare, ci.toml against its closed loop with tail kp 1 instead of 200 ({weak_pairs} pairs, same seed):"
    );
    for k in 0..weak_pairs {
        let seed = 2000 + k;
        let a = run(&ci, seed, &scratch.join("gain-a"));
        let b = run(&weak, seed, &scratch.join("gain-b"));
        let c = compare(&a, &b).expect("the runs compare");
        let worse: Vec<_> = c
            .rows
            .iter()
            .filter(|r| r.finding == Finding::Worse)
            .collect();
        if worse.iter().any(|r| r.protocol == "closed-loop") {
            found += 1;
        }
        for r in &c.rows {
            if r.protocol == "closed-loop" {
                println!(
                    "  seed {seed}: |heading error| {:.3} -> {:.3} deg, difference {:.3} ({:.3} to {:.3}), p {:.2e} after Holm: {}",
                    r.a.mean,
                    r.b.mean,
                    r.difference,
                    r.interval.map_or(f64::NAN, |i| i.0),
                    r.interval.map_or(f64::NAN, |i| i.1),
                    r.p_holm,
                    r.finding.name()
                );
            }
        }
    }
    println!("the weaker gain was found worse in {found} of {weak_pairs} pairs");
    println!("SUMMARY compare_gain_found={found} of={weak_pairs}");
    let _ = std::fs::remove_dir_all(&scratch);
}
