//! `rig sweep plan`, `rig run --shard K/N` and `rig merge`: a campaign run
//! over seeds and a grid of robot parameters (rig-sweep), in shards that
//! any machine, or a scheduler's task, can run, merged into one table and
//! one stability report per design point.

use anyhow::{Context, Result};
use clap::Args;
use rig_sweep::plan::{ShardOf, cells, shard_spec, sweep_dir};
use rig_sweep::shard::{CellDone, run_shard};
use std::path::PathBuf;
use std::process::ExitCode;

/// Options of `rig sweep plan`.
#[derive(Debug, Args)]
pub struct PlanArgs {
    /// Sweep file (sweeps/*.toml).
    file: PathBuf,
    /// Shards to cut it into.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=100_000))]
    shards: u32,
    /// Folder the sweep's folder goes in (the shards' specifications go in
    /// its shards/ folder).
    #[arg(long, default_value = "runs")]
    out: PathBuf,
}

/// Options of `rig sweep run` and `rig sweep submit`.
#[derive(Debug, Args)]
pub struct RunShardsArgs {
    /// Sweep file (sweeps/*.toml).
    file: PathBuf,
    /// Shards to cut it into (default: one per core here; 8 on Slurm).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=100_000))]
    shards: Option<u32>,
    /// Shards running at once (default: one per core here; 4 on Slurm).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=10_000))]
    max_running: Option<u32>,
    /// Folder the sweep's folder goes in: on Slurm, one every node sees at
    /// the same path (a shared filesystem).
    #[arg(long, default_value = "runs")]
    out: PathBuf,
    /// Submit the shards to Slurm as an sbatch array instead of running
    /// them here.
    #[arg(long)]
    slurm: bool,
    /// Slurm partition to submit to (default: the cluster's default).
    #[arg(long, requires = "slurm")]
    partition: Option<String>,
}

/// `rig sweep`'s commands.
#[derive(Debug, clap::Subcommand)]
pub enum SweepCommand {
    /// Check a sweep, state its size and write its shards' specifications.
    Plan(PlanArgs),
    /// Run every shard on this machine's cores, then merge.
    Run(RunShardsArgs),
    /// Run every shard through a scheduler (`--slurm`), then merge.
    Submit(RunShardsArgs),
}

/// Run `rig sweep …`.
pub fn run(cmd: SweepCommand) -> Result<ExitCode> {
    match cmd {
        SweepCommand::Plan(args) => plan(args),
        SweepCommand::Run(args) if !args.slurm => {
            crate::sweep_local::run_local(&args.file, args.shards, args.max_running, &args.out)
        }
        SweepCommand::Run(args) | SweepCommand::Submit(args) => {
            if !args.slurm {
                anyhow::bail!(
                    "rig sweep submit needs a scheduler: give --slurm (or run the shards here with rig sweep run)"
                );
            }
            crate::sweep_slurm::submit(
                &args.file,
                args.shards,
                args.max_running,
                &args.out,
                args.partition.as_deref(),
            )
        }
    }
}

fn plan(args: PlanArgs) -> Result<ExitCode> {
    let sweep = rig_sweep::load_sweep(&args.file)?;
    eprintln!("{}", sweep.describe());
    let dir = sweep_dir(&args.out, &sweep).join("shards");
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let n = args.shards as usize;
    for k in 1..=n {
        let of = ShardOf { k, n };
        let path = dir.join(format!("shard-{k}-of-{n}.json"));
        let spec = serde_json::to_string_pretty(&shard_spec(&sweep, of))? + "\n";
        rig_campaign::store::write_atomic(&path, spec.as_bytes())
            .with_context(|| format!("writing {}", path.display()))?;
    }
    println!(
        "{}: {n} shard specifications ({} cells in all; shard K runs with `rig run --shard K/{n} {}`)",
        dir.display(),
        cells(&sweep).len(),
        args.file.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// `rig run --shard K/N FILE`: run one shard of a sweep.
pub fn run_one_shard(
    file: &std::path::Path,
    of: ShardOf,
    out: &std::path::Path,
    jobs: Option<u16>,
) -> Result<ExitCode> {
    let sweep = rig_sweep::load_sweep(file)?;
    eprintln!("{}", sweep.describe());
    let total = cells(&sweep).iter().filter(|c| of.has(c)).count();
    let cells_word = |n: usize| {
        if n == 1 {
            "1 cell".to_string()
        } else {
            format!("{n} cells")
        }
    };
    eprintln!("shard {of}: {}", cells_word(total));
    let mut seen = 0;
    let done = run_shard(
        &sweep,
        of,
        out,
        jobs.map_or(1, usize::from),
        crate::signals::cancel_on_shutdown(),
        &mut |cell, how| {
            seen += 1;
            let (what, dir) = match how {
                CellDone::Ran(d) => ("ran", d),
                CellDone::Before(d) => ("finished before", d),
            };
            eprintln!(
                "shard {of}: {} ({seen} of {total}) {what}: {}",
                cell.id,
                dir.display()
            );
        },
    );
    match done {
        Ok(done) => {
            println!(
                "shard {of}: {} finished in {}",
                cells_word(done.len()),
                sweep_dir(out, &sweep).display()
            );
            Ok(ExitCode::SUCCESS)
        }
        Err(e) => {
            eprintln!(
                "rig run: shard {of}: {e}; what ran before stays, and running the shard again goes on from there"
            );
            Ok(ExitCode::from(2))
        }
    }
}

/// Options of `rig merge`.
#[derive(Debug, Args)]
pub struct MergeArgs {
    /// The folders the shards ran in (their --out), or the sweep folders.
    #[arg(required = true)]
    dirs: Vec<PathBuf>,
    /// Folder for the merged table and reports.
    #[arg(long)]
    out: PathBuf,
}

/// `rig merge DIR… --out DIR`.
pub fn merge(args: MergeArgs) -> Result<ExitCode> {
    merge_into(&args.dirs, &args.out)
}

/// Merge the cells under `dirs` into `out`, saying what was written.
pub fn merge_into(dirs: &[PathBuf], out: &std::path::Path) -> Result<ExitCode> {
    let merged = rig_sweep::merge::merge(dirs, out)?;
    for (path, what) in &merged.files {
        println!("{}: {what}", path.display());
    }
    if merged.missing.is_empty() {
        Ok(ExitCode::SUCCESS)
    } else {
        eprintln!(
            "rig merge: {} cells not finished in the folders given (first {}): run their shards again",
            merged.missing.len(),
            merged.missing[0]
        );
        Ok(ExitCode::from(2))
    }
}
