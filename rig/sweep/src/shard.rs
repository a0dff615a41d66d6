//! Running a shard: each of its cells is an ordinary campaign run in the
//! cell's folder, on the cell's station, with the cell's seed, in virtual
//! time. A cell whose run finished is left as it is; one whose run stopped
//! (killed, cancelled) is resumed from its journal; so a shard run again,
//! after a crash or on another node, does only what is left.

use crate::file::Sweep;
use crate::plan::{Cell, ShardOf, cell_dir, cells, sweep_dir, write_cell};
use crate::{SweepError, io};
use rig_campaign::record::{Journal, Standing};
use rig_campaign::runner::{Quiet, RunOptions};
use rig_campaign::{load_run, load_station, run_campaign};
use std::path::{Path, PathBuf};
use tokio::sync::watch;

/// What became of one cell.
#[derive(Debug, Clone, PartialEq)]
pub enum CellDone {
    /// It ran now (or was resumed) to its end.
    Ran(PathBuf),
    /// It had finished before.
    Before(PathBuf),
}

/// The name prefix of a run folder set aside because it died before its
/// journal began.
const ABANDONED: &str = "abandoned-";

/// Whether the run's journal began (its first event starts the run).
fn began(run: &Path) -> bool {
    Journal::read(run).is_ok_and(|j| {
        matches!(
            j.events().next(),
            Some(rig_campaign::record::Event::RunStarted(_))
        )
    })
}

/// The run folders inside a cell's folder: every folder with a journal
/// (not one set aside).
pub fn cell_runs(dir: &Path) -> Vec<PathBuf> {
    let mut runs: Vec<PathBuf> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.join(rig_campaign::record::JOURNAL).is_file())
        .filter(|p| {
            !p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with(ABANDONED))
        })
        .collect();
    runs.sort();
    runs
}

/// The cell's finished run, if it has one.
pub fn finished_run(dir: &Path) -> Option<PathBuf> {
    cell_runs(dir)
        .into_iter()
        .find(|r| Journal::read(r).is_ok_and(|j| j.standing() == Standing::Finished))
}

/// Run every cell of shard `of` under `out`, telling `progress` about each;
/// `jobs` trials at once inside a cell (1 when shards share the machine).
/// Stops at the first cell that fails, after making its hardware (the
/// twin) safe, as any run does; what ran before stays.
pub fn run_shard(
    sweep: &Sweep,
    of: ShardOf,
    out: &Path,
    jobs: usize,
    cancel: watch::Receiver<bool>,
    progress: &mut dyn FnMut(&Cell, &CellDone),
) -> Result<Vec<CellDone>, SweepError> {
    let root = sweep_dir(out, sweep);
    std::fs::create_dir_all(&root).map_err(io(&root))?;
    keep_sweep_file(&root.join("sweep.toml"), &sweep.text)?;
    let mut done = Vec::new();
    for cell in cells(sweep).iter().filter(|c| of.has(c)) {
        let dir = cell_dir(&root, cell);
        let outcome = run_cell(sweep, cell, &dir, jobs, cancel.clone())?;
        progress(cell, &outcome);
        done.push(outcome);
    }
    Ok(done)
}

/// Keep the sweep file's text in its folder. Shards running side by side
/// share the folder, so the copy is written under a name of this process's
/// own, then renamed, and only when it is not there already.
fn keep_sweep_file(path: &Path, text: &str) -> Result<(), SweepError> {
    if std::fs::read_to_string(path).is_ok_and(|t| t == text) {
        return Ok(());
    }
    let aside = path.with_extension(format!("toml.{}.part", std::process::id()));
    std::fs::write(&aside, text).map_err(io(&aside))?;
    std::fs::rename(&aside, path).map_err(io(path))
}

fn run_cell(
    sweep: &Sweep,
    cell: &Cell,
    dir: &Path,
    jobs: usize,
    cancel: watch::Receiver<bool>,
) -> Result<CellDone, SweepError> {
    let failed = |error: String| SweepError::Run {
        cell: cell.id.clone(),
        error,
    };
    if let Some(run) = finished_run(dir) {
        return Ok(CellDone::Before(run));
    }
    let station_file = write_cell(sweep, cell, dir)?;
    // A run that stopped part-way goes on from its journal, from its own
    // copies of the campaign and station.
    let unfinished = match cell_runs(dir).into_iter().last() {
        // Killed before its journal began: nothing to go on from. Kept,
        // set aside under a name no later look takes for a run.
        Some(run) if !began(&run) => {
            let name = run
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            let aside = dir.join(format!("{ABANDONED}{name}"));
            std::fs::rename(&run, &aside).map_err(io(&run))?;
            None
        }
        other => other,
    };
    let (campaign, station, resume) = match &unfinished {
        Some(run) => {
            let recorded = load_run(run).map_err(|e| failed(e.to_string()))?;
            (recorded.campaign, recorded.station, Some(run.clone()))
        }
        None => (
            sweep.campaign.clone(),
            load_station(&station_file).map_err(|e| failed(e.to_string()))?,
            None,
        ),
    };
    let options = RunOptions {
        out_root: dir.to_path_buf(),
        seed: Some(cell.seed),
        resume,
        claims: Some(rig_report::paper::PAPER.to_string()),
        judge: Some(std::sync::Arc::new(rig_report::limits::LabJudge)),
        jobs,
        ..RunOptions::default()
    };
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .start_paused(true)
        .build()
        .map_err(|e| failed(format!("starting the async runtime: {e}")))?;
    let outcome = runtime
        .block_on(run_campaign(
            &campaign,
            &station,
            &options,
            &mut Quiet,
            &rig_analysis::trials::PaperTrials,
            cancel,
        ))
        .map_err(|e| failed(e.to_string()))?;
    rig_report::finish_run(&outcome.dir).map_err(|e| failed(e.to_string()))?;
    Ok(CellDone::Ran(outcome.dir))
}
