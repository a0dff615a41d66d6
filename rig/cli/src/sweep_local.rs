//! `rig sweep run`: every shard of a sweep as its own `rig run --shard K/N`
//! process on this machine, as many at once as it has cores, each with one
//! trial at a time (the cores are the shards'); a shard that fails is run
//! once more by itself; then the merge. The same processes a scheduler's
//! tasks would be, so a local sweep and a cluster's agree file for file.

use anyhow::{Context, Result};
use rig_sweep::plan::sweep_dir;
use std::path::Path;
use std::process::{Child, Command, ExitCode, Stdio};

/// Run the shards of the sweep in `file` here, then merge them into
/// `<out>/<sweep>/merged`.
pub fn run_local(
    file: &Path,
    shards: Option<u32>,
    max_running: Option<u32>,
    out: &Path,
) -> Result<ExitCode> {
    let sweep = rig_sweep::load_sweep(file)?;
    eprintln!("{}", sweep.describe());
    let cores = rig_campaign::default_jobs();
    let n = shards
        .map_or(cores, |s| s as usize)
        .min(sweep.cell_count())
        .max(1);
    let at_once = max_running.map_or(cores, |m| m as usize).max(1);
    let exe = std::env::current_exe().context("finding rig's own program")?;
    let logs = sweep_dir(out, &sweep).join("logs");
    std::fs::create_dir_all(&logs).with_context(|| format!("creating {}", logs.display()))?;
    // Each go of a shard writes after what the ones before said (a shard
    // run once more, or the same sweep run again into the same folder).
    let again = std::cell::Cell::new(false);
    let start = |k: usize| -> Result<Child> {
        let path = logs.join(format!("shard-{k}-of-{n}.log"));
        let mut log = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .with_context(|| format!("opening {}", path.display()))?;
        {
            use std::io::Write;
            if again.get() {
                writeln!(
                    log,
                    "\nrig sweep: shard {k} of {n} failed; running it once more"
                )?;
            } else if log.metadata().is_ok_and(|m| m.len() > 0) {
                writeln!(log, "\nrig sweep: shard {k} of {n} run again")?;
            }
        }
        Ok(Command::new(&exe)
            .args(["run", "--shard", &format!("{k}/{n}")])
            .arg(file)
            .arg("--out")
            .arg(out)
            .args(["--jobs", "1"])
            .stdout(Stdio::null())
            .stderr(log)
            .spawn()?)
    };
    let started = std::time::Instant::now();
    let mut failed = run_all(&(1..=n).collect::<Vec<_>>(), at_once, &start)?;
    if !failed.is_empty() {
        eprintln!("rig sweep: shards {failed:?} failed: running them once more");
        again.set(true);
        failed = run_all(&failed, at_once, &start)?;
    }
    eprintln!(
        "rig sweep: {n} shards, {at_once} at a time, in {:.1} s (logs in {})",
        started.elapsed().as_secs_f64(),
        logs.display()
    );
    if !failed.is_empty() {
        eprintln!(
            "rig sweep: shards {failed:?} failed twice; see their logs; the other shards' cells are kept"
        );
        return Ok(ExitCode::from(2));
    }
    let merged_dir = sweep_dir(out, &sweep).join("merged");
    crate::sweep_cmd::merge_into(&[out.to_path_buf()], &merged_dir)
}

/// Run shards `ks`, at most `at_once` at a time; the ones that failed.
fn run_all(
    ks: &[usize],
    at_once: usize,
    start: &dyn Fn(usize) -> Result<Child>,
) -> Result<Vec<usize>> {
    let mut waiting: Vec<usize> = ks.iter().rev().copied().collect();
    let mut running: Vec<(usize, Child)> = Vec::new();
    let mut failed = Vec::new();
    while !waiting.is_empty() || !running.is_empty() {
        while running.len() < at_once
            && let Some(k) = waiting.pop()
        {
            running.push((k, start(k)?));
        }
        let mut still = Vec::new();
        for (k, mut child) in running {
            match child.try_wait()? {
                Some(status) if status.success() => eprintln!("rig sweep: shard {k} done"),
                Some(_) => failed.push(k),
                None => still.push((k, child)),
            }
        }
        running = still;
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    failed.sort_unstable();
    Ok(failed)
}
