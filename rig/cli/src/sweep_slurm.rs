//! `rig sweep submit --slurm`: a sweep's shards as one Slurm job array, one
//! task per shard (`rig run --shard K/N`), a limit on how many run at once.
//! It writes the sbatch script beside the sweep's cells, submits it with
//! `sbatch`, follows it with `squeue` (and `sacct`, where the cluster keeps
//! accounting), submits the shards that did not finish once more, and
//! merges when all have. A shard counts as done when every one of its cells
//! has a finished run on disk, whatever the scheduler says, so a cluster
//! without accounting is followed as well as one with. The run folders must
//! be on a filesystem every node sees at the same path.

use anyhow::{Context, Result, bail};
use rig_sweep::plan::{ShardOf, cell_dir, cells, sweep_dir};
use rig_sweep::shard::finished_run;
use std::path::Path;
use std::process::{Command, ExitCode};
use std::time::{Duration, Instant};

/// How often the queue is looked at.
const POLL: Duration = Duration::from_millis(500);

/// Submit the sweep in `file` to Slurm and follow it to its merge.
pub fn submit(
    file: &Path,
    shards: Option<u32>,
    max_running: Option<u32>,
    out: &Path,
    partition: Option<&str>,
) -> Result<ExitCode> {
    let sweep = rig_sweep::load_sweep(file)?;
    eprintln!("{}", sweep.describe());
    let n = shards
        .map_or(8, |s| s as usize)
        .min(sweep.cell_count())
        .max(1);
    let at_once = max_running.map_or(4, |m| m as usize).max(1);
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let out = out
        .canonicalize()
        .with_context(|| format!("resolving {}", out.display()))?;
    let file = file
        .canonicalize()
        .with_context(|| format!("resolving {}", file.display()))?;
    let exe = std::env::current_exe().context("finding rig's own program")?;
    let root = sweep_dir(&out, &sweep);
    let slurm_dir = root.join("slurm");
    std::fs::create_dir_all(&slurm_dir)
        .with_context(|| format!("creating {}", slurm_dir.display()))?;
    eprintln!(
        "rig sweep: the cells go in {}: every node must see this folder at this path (a shared filesystem), and run {}",
        root.display(),
        exe.display()
    );
    let script = slurm_dir.join("sweep.sbatch");
    std::fs::write(
        &script,
        sbatch_script(&sweep.name, &exe, &file, &out, &slurm_dir, n)?,
    )
    .with_context(|| format!("writing {}", script.display()))?;
    let started = Instant::now();
    let all: Vec<usize> = (1..=n).collect();
    let job = sbatch(&script, &all, at_once, partition)?;
    eprintln!(
        "rig sweep: submitted job array {job} ({n} tasks, at most {at_once} at once): {}",
        script.display()
    );
    follow(&job)?;
    let mut left = unfinished(&sweep, &root, n);
    if !left.is_empty() {
        eprintln!("rig sweep: shards {left:?} did not finish: submitting them once more");
        let again = sbatch(&script, &left, at_once, partition)?;
        follow(&again)?;
        left = unfinished(&sweep, &root, n);
    }
    eprintln!(
        "rig sweep: the array ran in {:.1} s ({:.2} s a task on average, queueing included)",
        started.elapsed().as_secs_f64(),
        started.elapsed().as_secs_f64() / n as f64
    );
    if !left.is_empty() {
        eprintln!(
            "rig sweep: shards {left:?} did not finish after a second submission; their logs are in {}; the other shards' cells are kept",
            slurm_dir.display()
        );
        return Ok(ExitCode::from(2));
    }
    crate::sweep_cmd::merge_into(std::slice::from_ref(&out), &root.join("merged"))
}

/// A path inside single quotes for the shell, or a refusal.
fn quoted(path: &Path) -> Result<String> {
    let s = path.display().to_string();
    if s.contains('\'') || s.contains('\n') {
        bail!("{s}: a path with a quote or a line break cannot go in an sbatch script");
    }
    Ok(format!("'{s}'"))
}

/// The array script: task K runs shard K of N.
fn sbatch_script(
    name: &str,
    exe: &Path,
    file: &Path,
    out: &Path,
    logs: &Path,
    n: usize,
) -> Result<String> {
    let log = logs.join(format!("shard-%a-of-{n}.log"));
    Ok(format!(
        "#!/bin/sh\n\
         # rig sweep submit: one task per shard of sweep {name}. The cells are\n\
         # written under {out}, which every node must see (a shared filesystem).\n\
         #SBATCH --job-name=rig-{name}\n\
         #SBATCH --ntasks=1\n\
         #SBATCH --cpus-per-task=1\n\
         #SBATCH --output={log}\n\
         #SBATCH --open-mode=append\n\
         exec {} run --shard \"$SLURM_ARRAY_TASK_ID/{n}\" {} --out {} --jobs 1\n",
        quoted(exe)?,
        quoted(file)?,
        quoted(out)?,
        out = out.display(),
        log = log.display(),
    ))
}

/// Submit `tasks` of the array script; the job's id.
fn sbatch(
    script: &Path,
    tasks: &[usize],
    at_once: usize,
    partition: Option<&str>,
) -> Result<String> {
    let list = tasks
        .iter()
        .map(usize::to_string)
        .collect::<Vec<_>>()
        .join(",");
    let mut cmd = Command::new("sbatch");
    cmd.arg("--parsable")
        .arg(format!("--array={list}%{at_once}"));
    if let Some(p) = partition {
        cmd.arg(format!("--partition={p}"));
    }
    let output = cmd.arg(script).output().map_err(|e| {
        anyhow::anyhow!("sbatch: {e} (is Slurm installed here? rig sweep run runs the shards on this machine instead)")
    })?;
    if !output.status.success() {
        bail!(
            "sbatch refused the array: {}",
            String::from_utf8_lossy(&output.stderr).trim()
        );
    }
    let text = String::from_utf8_lossy(&output.stdout);
    let id = text.trim().split(';').next().unwrap_or("").to_string();
    if id.is_empty() || !id.chars().all(|c| c.is_ascii_digit()) {
        bail!("sbatch gave no job id: {:?}", text.trim());
    }
    Ok(id)
}

/// Wait until job `id` has left the queue, saying how its tasks stand
/// whenever that changes.
fn follow(id: &str) -> Result<()> {
    let mut said = String::new();
    loop {
        let output = Command::new("squeue")
            .args(["-h", "-r", "-j", id, "-o", "%T"])
            .output()
            .context("squeue")?;
        let text = String::from_utf8_lossy(&output.stdout);
        // squeue forgets a finished job after a while and then refuses its
        // id: both mean it is no longer queued.
        let mut states: std::collections::BTreeMap<String, usize> = Default::default();
        for state in text.lines().map(str::trim).filter(|l| !l.is_empty()) {
            *states.entry(state.to_lowercase()).or_default() += 1;
        }
        if states.is_empty() {
            break;
        }
        let now = states
            .iter()
            .map(|(s, n)| format!("{n} {s}"))
            .collect::<Vec<_>>()
            .join(", ");
        if now != said {
            eprintln!("rig sweep: job {id}: {now}");
            said = now;
        }
        std::thread::sleep(POLL);
    }
    // Where the cluster keeps accounting, what each task came to.
    if let Ok(output) = Command::new("sacct")
        .args(["-n", "-P", "-X", "-j", id, "-o", "JobID,State,ExitCode"])
        .output()
        && output.status.success()
    {
        let text = String::from_utf8_lossy(&output.stdout);
        let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
        if !lines.is_empty() {
            eprintln!("rig sweep: job {id} (sacct): {}", lines.join("; "));
        }
    }
    Ok(())
}

/// The shards of `n` with a cell not finished on disk.
fn unfinished(sweep: &rig_sweep::Sweep, root: &Path, n: usize) -> Vec<usize> {
    let all = cells(sweep);
    (1..=n)
        .filter(|&k| {
            let of = ShardOf { k, n };
            all.iter()
                .filter(|c| of.has(c))
                .any(|c| finished_run(&cell_dir(root, c)).is_none())
        })
        .collect()
}
