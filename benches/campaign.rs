//! Benchmark of the paper campaign on the emulated station in virtual time
//! (issues 5 and 18): wall seconds for `rig run protocols/paper.toml`,
//! trials per wall second, and robot-seconds (the run's virtual clock, from
//! its journal) per wall second, with the default jobs (one per core) and
//! with one; then how wall time grows with a battery's size, to 1000
//! trials. The machine's load average is printed before and after.
//! `cargo bench --bench campaign`; a plain `cargo test --benches` runs it
//! once as a smoke test.

use std::path::Path;
use std::process::Command;
use std::time::Instant;

fn main() {
    let full = std::env::args().any(|a| a == "--bench");
    let repeats = if full { 5 } else { 1 };
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = std::env::temp_dir().join(format!("rig-bench-campaign-{}", std::process::id()));
    let load = || {
        std::fs::read_to_string("/proc/loadavg")
            .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
            .unwrap_or_default()
    };
    let load_before = load();
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut walls = Vec::new();
    let mut walls_one = Vec::new();
    let (mut trials, mut robot_s) = (0usize, 0.0f64);
    // Interleaved: the default jobs, then one job, each round.
    for round in 0..2 * repeats {
        let one_job = round % 2 == 1;
        let _ = std::fs::remove_dir_all(&out);
        let start = Instant::now();
        let jobs = if one_job {
            "1".to_string()
        } else {
            cores.to_string()
        };
        let status = Command::new(env!("CARGO_BIN_EXE_rig"))
            .args([
                "run",
                "protocols/paper.toml",
                "--quiet",
                "--jobs",
                &jobs,
                "--out",
            ])
            .arg(&out)
            .current_dir(root)
            .output()
            .expect("rig runs");
        if one_job {
            walls_one.push(start.elapsed().as_secs_f64());
        } else {
            walls.push(start.elapsed().as_secs_f64());
        }
        assert!(
            status.status.success(),
            "{}",
            String::from_utf8_lossy(&status.stderr)
        );
        let dir = std::fs::read_dir(&out)
            .unwrap()
            .next()
            .unwrap()
            .unwrap()
            .path();
        let journal = rig_campaign::record::Journal::read(&dir).unwrap();
        trials = journal.trials().len();
        robot_s = journal
            .events()
            .find_map(|e| match e {
                rig_campaign::record::Event::RunFinished(f) => Some(f.elapsed_s),
                _ => None,
            })
            .unwrap_or(0.0);
    }
    walls.sort_by(f64::total_cmp);
    walls_one.sort_by(f64::total_cmp);
    let median = walls[walls.len() / 2];
    let median_one = walls_one[walls_one.len() / 2];
    println!(
        "paper campaign on the emulated station, virtual time ({} runs of the release binary with {cores} jobs, one per core, and {} with one, interleaved)",
        walls.len(),
        walls_one.len()
    );
    println!(
        "wall time: median {median:.2} s (fastest {:.2}, slowest {:.2}); target under 60 s",
        walls[0],
        walls[walls.len() - 1]
    );
    println!(
        "{trials} trials and a 200-reading dyno sweep: {:.1} trials per wall second",
        trials as f64 / median
    );
    println!(
        "{robot_s:.0} robot-seconds: {:.0} robot-seconds per wall second with {cores} jobs (target 750); {:.0} with one (median {median_one:.2} s, {:.2}-{:.2})",
        robot_s / median,
        robot_s / median_one,
        walls_one[0],
        walls_one[walls_one.len() - 1]
    );
    // How wall time grows with the size of a battery (open loop at 10 Hz).
    println!("open-loop battery at 10 Hz, by trials per battery (one run each):");
    println!("trials   wall s   trials/s   ms per trial   (jobs: one per core)");
    let mut battery_1000 = f64::NAN;
    for trials in if full { vec![10, 100, 1000] } else { vec![10] } {
        let dir = out.join(format!("scale-{trials}"));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("battery.toml");
        std::fs::write(&file, format!("name = \"scale\"\n[[protocol]]\nkind = \"open-loop-battery\"\nleg_hz = [10]\ntrials = {trials}\n")).unwrap();
        let start = Instant::now();
        let status = Command::new(env!("CARGO_BIN_EXE_rig"))
            .args([
                "run",
                file.to_str().unwrap(),
                "--quiet",
                "--out",
                dir.join("runs").to_str().unwrap(),
            ])
            .current_dir(root)
            .output()
            .expect("rig runs");
        let wall = start.elapsed().as_secs_f64();
        assert!(
            status.status.success(),
            "{}",
            String::from_utf8_lossy(&status.stderr)
        );
        if trials == 1000 {
            battery_1000 = wall;
        }
        println!(
            "{trials:<8} {wall:>6.2}   {:>8.1}   {:>12.2}",
            trials as f64 / wall,
            wall / trials as f64 * 1e3
        );
    }
    let _ = std::fs::remove_dir_all(&out);
    println!(
        "load average (1, 5, 15 min) before: {load_before}; after: {}",
        load()
    );
    println!(
        "SUMMARY paper_campaign_wall_s={median:.2} robot_s_per_wall_s={:.0} battery_1000_wall_s={battery_1000:.2}",
        robot_s / median
    );
    if !full {
        println!("(one run: a smoke test; `cargo bench --bench campaign` measures)");
    }
}
