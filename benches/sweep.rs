//! Benchmark of sweeps (issue 20): the wall time of a 16-cell sweep
//! (`benches/sweeps/throughput.toml`) run here as one shard and as two
//! shards side by side (`rig sweep run`, each shard one trial at a time),
//! against the strongest one-process alternative (one shard whose runs
//! use both cores for their trials, `--jobs 2`); and, where a Slurm
//! cluster answers (`scripts/slurm/setup.sh`), the overhead per task of
//! the same sweep as an 8-task array against 8 shards run here, two at a
//! time. Beside them, what the machine itself gives: CPU-bound arithmetic
//! on two threads against one, and two whole copies of the one-shard sweep
//! run at once against one alone (the ceiling for two shards of this
//! work: nothing shared but the machine), and the merge's share of the wall
//! time (done once, whatever the shards).
//! Medians of interleaved repeats; the machine's load is printed.
//! `cargo bench --bench sweep`; `cargo test --benches` runs it once.

use std::path::Path;
use std::process::Command;
use std::time::Instant;

const SWEEP: &str = "benches/sweeps/throughput.toml";

fn median(v: &[f64]) -> f64 {
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// "fastest-slowest" of the repeats, to print beside a median.
fn spread(v: &[f64]) -> String {
    let low = v.iter().copied().fold(f64::INFINITY, f64::min);
    let high = v.iter().copied().fold(0.0, f64::max);
    format!("{low:.2}-{high:.2}")
}

fn timed(args: &[&str], out: &Path) -> f64 {
    let _ = std::fs::remove_dir_all(out);
    let start = Instant::now();
    let result = Command::new(env!("CARGO_BIN_EXE_rig"))
        .args(args)
        .arg("--out")
        .arg(out)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("rig runs");
    let wall = start.elapsed().as_secs_f64();
    assert!(
        result.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&result.stderr)
    );
    wall
}

/// Seconds for two copies of the same whole one-shard sweep run at once,
/// each in its own folder: what this workload itself gets from two cores
/// with nothing shared between the processes but the machine.
fn two_copies(out: &Path) -> f64 {
    let _ = std::fs::remove_dir_all(out);
    let start = Instant::now();
    let children: Vec<_> = ["a", "b"]
        .iter()
        .map(|copy| {
            Command::new(env!("CARGO_BIN_EXE_rig"))
                .args(["run", "--shard", "1/1", SWEEP, "--jobs", "1", "--out"])
                .arg(out.join(copy))
                .current_dir(env!("CARGO_MANIFEST_DIR"))
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::null())
                .spawn()
                .expect("rig runs")
        })
        .collect();
    for mut child in children {
        assert!(child.wait().expect("rig runs").success());
    }
    start.elapsed().as_secs_f64()
}

/// Seconds for `threads` threads each to do the same fixed CPU-bound work
/// (a chain of floating-point steps nothing can skip).
fn cpu_bound(threads: usize, steps: u64) -> f64 {
    let start = Instant::now();
    std::thread::scope(|s| {
        for t in 0..threads {
            s.spawn(move || {
                let mut x = 0.5 + t as f64 * 1e-3;
                for _ in 0..steps {
                    x = 3.9 * x * (1.0 - x);
                }
                std::hint::black_box(x)
            });
        }
    });
    start.elapsed().as_secs_f64()
}

fn main() {
    let full = std::env::args().any(|a| a == "--bench");
    let repeats = if full { 5 } else { 1 };
    let steps = if full { 300_000_000 } else { 3_000_000 };
    let out = std::env::temp_dir().join(format!("rig-bench-sweep-{}", std::process::id()));
    let load = || {
        std::fs::read_to_string("/proc/loadavg")
            .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
            .unwrap_or_default()
    };
    println!("load average before: {}", load());
    let cells = 16.0;
    let (mut one, mut two, mut jobs2) = (Vec::new(), Vec::new(), Vec::new());
    let (mut merge, mut ceiling) = (Vec::new(), Vec::new());
    let (mut alone, mut copies) = (Vec::new(), Vec::new());
    for _ in 0..repeats {
        one.push(timed(
            &["sweep", "run", SWEEP, "--shards", "1", "--max-running", "1"],
            &out,
        ));
        let start = Instant::now();
        let merged = Command::new(env!("CARGO_BIN_EXE_rig"))
            .arg("merge")
            .arg(out.join("throughput"))
            .arg("--out")
            .arg(out.join("merged-again"))
            .output()
            .expect("rig runs");
        assert!(merged.status.success(), "{merged:?}");
        merge.push(start.elapsed().as_secs_f64());
        // Two threads doing one thread's work each: 2 when the two cores
        // are whole, less when they share what is under them.
        ceiling.push(2.0 * cpu_bound(1, steps) / cpu_bound(2, steps));
        alone.push(timed(
            &["run", "--shard", "1/1", SWEEP, "--jobs", "1"],
            &out,
        ));
        copies.push(two_copies(&out));
        two.push(timed(
            &["sweep", "run", SWEEP, "--shards", "2", "--max-running", "2"],
            &out,
        ));
        jobs2.push(timed(
            &["run", "--shard", "1/1", SWEEP, "--jobs", "2"],
            &out,
        ));
    }
    let spreads = [spread(&one), spread(&two), spread(&jobs2)];
    let (one, two, jobs2) = (median(&one), median(&two), median(&jobs2));
    let (merge, ceiling) = (median(&merge), median(&ceiling));
    let (alone, copies) = (median(&alone), median(&copies));
    let workload_ceiling = 2.0 * alone / copies;
    println!("16-cell sweep, {repeats} interleaved repeats, medians (fastest-slowest):");
    println!(
        "  1 shard  (1 trial at a time):       {one:.2} s ({}), {:.2} cells/s",
        spreads[0],
        cells / one
    );
    println!(
        "  2 shards side by side (1 each):     {two:.2} s ({}), {:.2} cells/s",
        spreads[1],
        cells / two
    );
    println!(
        "  1 shard, trials 2 at a time (--jobs 2): {jobs2:.2} s ({}), {:.2} cells/s",
        spreads[2],
        cells / jobs2
    );
    println!(
        "  2 shards: {:.2}x one shard, {:.2}x the one-process --jobs 2 run",
        one / two,
        jobs2 / two
    );
    println!(
        "  the merge, done once in both: {merge:.2} s; without it 2 shards are {:.2}x one",
        (one - merge) / (two - merge)
    );
    println!(
        "  this machine's ceiling: CPU-bound arithmetic on 2 threads ran {ceiling:.2}x the work of 1 in the same time"
    );
    println!(
        "  this workload's ceiling: the whole sweep as one shard took {alone:.2} s alone, two copies of it at once {copies:.2} s: {workload_ceiling:.2}x the work"
    );
    let slurm_up = Command::new("sinfo")
        .args(["-h", "-o", "%T"])
        .output()
        .is_ok_and(|o| o.status.success() && String::from_utf8_lossy(&o.stdout).contains("idle"));
    let overhead = if slurm_up {
        let (mut cluster, mut here) = (Vec::new(), Vec::new());
        for _ in 0..repeats {
            cluster.push(timed(
                &[
                    "sweep",
                    "submit",
                    SWEEP,
                    "--slurm",
                    "--shards",
                    "8",
                    "--max-running",
                    "2",
                ],
                &out,
            ));
            here.push(timed(
                &["sweep", "run", SWEEP, "--shards", "8", "--max-running", "2"],
                &out,
            ));
        }
        let (cluster, here) = (median(&cluster), median(&here));
        let per_task = (cluster - here) / 8.0;
        println!(
            "  Slurm (one node, 8 tasks, 2 at a time): {cluster:.2} s against {here:.2} s here: {per_task:.2} s overhead per task"
        );
        format!("{per_task:.2}")
    } else {
        println!("  Slurm: not run (no cluster answers; scripts/slurm/setup.sh starts one)");
        "not run".into()
    };
    println!("load average after: {}", load());
    println!(
        "SUMMARY sweep_two_shards_speedup={:.2} sweep_two_shards_vs_jobs2={:.2} machine_two_thread_ceiling={ceiling:.2} sweep_two_copies_ceiling={workload_ceiling:.2} slurm_overhead_per_task_s={}",
        one / two,
        jobs2 / two,
        overhead.replace(' ', "_")
    );
    let _ = std::fs::remove_dir_all(&out);
}
