//! The sweep on a real Slurm (issue 20): `rig sweep submit --slurm` cuts
//! `tests/sweeps/small.toml` into 8 shards, submits them as one job array
//! to the cluster `scripts/slurm/setup.sh` starts on this machine, follows
//! it and merges; the merged files are byte for byte those of the same
//! sweep run in one process and merged, though one task is killed part-way
//! through its cell (as a node failure would) and submitted once more.
//! Skips, and says why, when no
//! cluster answers; fails then under `RIG_REQUIRE_SLURM=1`, which `.ci/run`
//! sets after starting one.

mod common;
use common::*;

use std::process::Command;

#[test]
fn a_sweep_sharded_over_slurm_merges_to_the_bytes_of_one_process() {
    let up = Command::new("sinfo")
        .args(["-h", "-o", "%T"])
        .output()
        .is_ok_and(|o| {
            o.status.success()
                && String::from_utf8_lossy(&o.stdout)
                    .lines()
                    .any(|l| matches!(l.trim(), "idle" | "mixed" | "allocated"))
        });
    if !up {
        skip_or_fail_unless(
            "RIG_REQUIRE_SLURM",
            "slurm",
            "no Slurm cluster answers here (scripts/slurm/setup.sh starts a one-node one)",
        );
        return;
    }
    let dir = scratch("slurm");
    let cluster_out = dir.join("cluster");
    let killer = {
        let out = cluster_out.clone();
        std::thread::spawn(move || {
            let cell = out.join("small/cells/cell-00003");
            kill_shard_in_cell("3/8", &out, &cell, std::time::Duration::from_secs(300));
        })
    };
    let (code, _, err) = rig(&[
        "sweep",
        "submit",
        "tests/sweeps/small.toml",
        "--slurm",
        "--shards",
        "8",
        "--max-running",
        "4",
        "--out",
        cluster_out.to_str().unwrap(),
    ]);
    killer.join().expect("task 3 was killed in its cell");
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("shards [3] did not finish: submitting them once more"),
        "the killed task is submitted again: {err}"
    );
    let submitted = err.clone();
    assert!(
        err.contains("shared filesystem"),
        "it says what it assumes: {err}"
    );
    assert!(err.contains("submitted job array"), "{err}");
    let logs = std::fs::read_dir(dir.join("cluster/small/slurm"))
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .is_ok_and(|e| e.file_name().to_string_lossy().ends_with("-of-8.log"))
        })
        .count();
    assert_eq!(logs, 8, "one task per shard, each with its log");
    let log = std::fs::read_to_string(dir.join("cluster/small/slurm/shard-3-of-8.log")).unwrap();
    assert_eq!(
        log.matches("shard 3/8: 1 cell\n").count(),
        2,
        "the killed task's log keeps both goes: {log}"
    );

    let (code, _, err) = rig(&[
        "run",
        "--shard",
        "1/1",
        "tests/sweeps/small.toml",
        "--out",
        dir.join("local").to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let (code, _, err) = rig(&[
        "merge",
        dir.join("local").to_str().unwrap(),
        "--out",
        dir.join("local-merged").to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let cluster = files_under(&dir.join("cluster/small/merged"));
    let local = files_under(&dir.join("local-merged"));
    assert_eq!(
        cluster.keys().collect::<Vec<_>>(),
        local.keys().collect::<Vec<_>>()
    );
    for (name, bytes) in &local {
        assert!(cluster[name] == *bytes, "{} differs", name.display());
    }
    // What the overhead per task was, for the log (not asserted).
    if let Some(line) = submitted.lines().find(|l| l.contains("a task on average")) {
        eprintln!("{line}");
    }
    std::fs::remove_dir_all(dir).ok();
}
