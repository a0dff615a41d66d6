//! Running a shard: each of its cells is an ordinary campaign run in the
//! cell's folder, on the cell's station, with the cell's seed, in virtual
//! time. A cell whose run finished is left as it is; one whose run stopped
//! (killed, cancelled) is resumed from its journal; so a shard run again,
//! after a crash or on another node, does only what is left.
//!
//! A cell can be run again exactly, so it is the unit of durability: its
//! run is written without a sync per journal line and file
//! ([`Durability::AtEnd`]), then made durable as a whole, and only then is
//! the cell marked done (`done.json`, naming the run). A killed shard loses
//! nothing; after a power cut a cell without its mark is checked, and run
//! again when what it left is damaged (the damaged run kept, set aside).

use crate::file::Sweep;
use crate::plan::{Cell, ShardOf, cell_dir, cells, sweep_dir, write_cell};
use crate::{SweepError, io};
use rig_campaign::record::{Journal, Standing};
use rig_campaign::runner::{Quiet, RunError, RunOptions};
use rig_campaign::store::{Durability, sync_run, write_atomic};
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

/// The name prefix of a run folder set aside because what it left cannot
/// be gone on with (a power cut before the run was made durable).
const DAMAGED: &str = "damaged-";

/// The cell's mark that its run finished and is durable, naming the run.
pub const DONE: &str = "done.json";

/// The file a process holds locked while it works on a cell.
const CELL_LOCK: &str = "cell.lock";

#[derive(serde::Serialize, serde::Deserialize)]
struct DoneMark {
    run: String,
}

/// Whether the run's journal began: it holds anything at all (a journal
/// that holds something unreadable is damaged, not unbegun).
fn began(run: &Path) -> bool {
    std::fs::metadata(run.join(rig_campaign::record::JOURNAL)).is_ok_and(|m| m.len() > 0)
}

/// The run folders inside a cell's folder: every folder with a journal
/// (not one set aside).
pub fn cell_runs(dir: &Path) -> Vec<PathBuf> {
    let mut runs: Vec<PathBuf> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .filter_map(Result::ok)
        // A folder, not a link to one elsewhere.
        .filter(|e| e.file_type().is_ok_and(|t| t.is_dir()))
        .map(|e| e.path())
        .filter(|p| p.join(rig_campaign::record::JOURNAL).is_file())
        .filter(|p| {
            !p.file_name().is_some_and(|n| {
                let n = n.to_string_lossy();
                n.starts_with(ABANDONED) || n.starts_with(DAMAGED)
            })
        })
        .collect();
    runs.sort();
    runs
}

/// The cell's finished run, if it is marked done.
pub fn finished_run(dir: &Path) -> Option<PathBuf> {
    let text = rig_campaign::fixtures::read(&dir.join(DONE)).ok()?;
    let mark: DoneMark = serde_json::from_str(&text).ok()?;
    // The mark names one of this cell's own runs (a folder in it, not a
    // link, not one set aside), and that run finished.
    let run = rig_campaign::store::inside(dir, &mark.run).ok()?;
    let own = cell_runs(dir).contains(&run);
    (own && Journal::read(&run).is_ok_and(|j| j.standing() == Standing::Finished)).then_some(run)
}

/// Make the cell's finished `run` durable, then mark the cell done.
fn mark_done(dir: &Path, run: &Path) -> Result<(), SweepError> {
    sync_run(run).map_err(io(run))?;
    let mark = DoneMark {
        run: run
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default(),
    };
    let path = dir.join(DONE);
    let text = serde_json::to_string_pretty(&mark).unwrap_or_default() + "\n";
    write_atomic(&path, text.as_bytes()).map_err(io(&path))
}

/// Hold the cell for this process while it works on it (released when
/// the file is dropped, or the process dies): a second process on the same
/// cell, such as the same shard started twice, is refused rather than let
/// it take a run the first is still writing for one to set aside.
fn hold_cell(cell: &Cell, dir: &Path) -> Result<std::fs::File, SweepError> {
    let path = dir.join(CELL_LOCK);
    let file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .map_err(io(&path))?;
    match file.try_lock() {
        Ok(()) => Ok(file),
        Err(std::fs::TryLockError::WouldBlock) => Err(SweepError::Run {
            cell: cell.id.clone(),
            error: format!(
                "another process is working on this cell ({} is locked): is the same shard running twice? Let it finish, or stop it and run the shard again",
                path.display()
            ),
        }),
        Err(std::fs::TryLockError::Error(e)) => Err(io(&path)(e)),
    }
}

/// Set the run folder `run` aside under `prefix`, kept but no longer taken
/// for the cell's run.
fn set_aside(dir: &Path, run: &Path, prefix: &str) -> Result<(), SweepError> {
    let name = run
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let aside = dir.join(format!("{prefix}{name}"));
    std::fs::rename(run, &aside).map_err(io(run))
}

/// Whether a run's failure says what it left cannot be gone on with (its
/// journal or files damaged), rather than that the run itself failed.
fn is_damage(error: &RunError) -> bool {
    matches!(error, RunError::Record(_) | RunError::Resume { .. })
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
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let _held = hold_cell(cell, dir)?;
    // Another process may have finished the cell while this one waited.
    if let Some(run) = finished_run(dir) {
        return Ok(CellDone::Before(run));
    }
    let station_file = write_cell(sweep, cell, dir)?;
    let runs = cell_runs(dir);
    // Finished but not marked: the shard stopped (or the power went)
    // between the run's end and its mark. Whole (its journal, inputs and
    // every file as the journal recorded them), it is reported again, made
    // durable and marked; damaged, set aside and the cell run again.
    if let Some(run) = runs
        .iter()
        .rev()
        .find(|run| Journal::read(run).is_ok_and(|j| j.standing() == Standing::Finished))
    {
        let whole = load_run(run)
            .ok()
            .is_some_and(|r| rig_campaign::record::files::verify(run, &r.journal).is_ok());
        if whole {
            rig_report::finish_run_with(run, Durability::AtEnd)
                .map_err(|e| failed(e.to_string()))?;
            mark_done(dir, run)?;
            return Ok(CellDone::Before(run.clone()));
        }
        set_aside(dir, run, DAMAGED)?;
    }
    let mut last = cell_runs(dir).into_iter().last();
    // Killed before its journal began: nothing to go on from.
    if let Some(run) = last.take_if(|run| !began(run)) {
        set_aside(dir, &run, ABANDONED)?;
    }
    // Stopped part-way: it goes on from its journal, from its own copies of
    // the campaign and station, unless what it left is damaged.
    if let Some(run) = last.take() {
        match load_run(&run) {
            Ok(recorded) => match run_one(
                cell,
                dir,
                jobs,
                cancel.clone(),
                (&recorded.campaign, &recorded.station),
                Some(run.clone()),
            ) {
                Err(error) if is_damage(&error) => set_aside(dir, &run, DAMAGED)?,
                outcome => return finish(cell, dir, outcome.map_err(|e| failed(e.to_string()))?),
            },
            Err(_) => set_aside(dir, &run, DAMAGED)?,
        }
    }
    let station = load_station(&station_file).map_err(|e| failed(e.to_string()))?;
    let outcome = run_one(cell, dir, jobs, cancel, (&sweep.campaign, &station), None)
        .map_err(|e| failed(e.to_string()))?;
    finish(cell, dir, outcome)
}

/// The report of the cell's finished `run`, then its mark.
fn finish(cell: &Cell, dir: &Path, run: PathBuf) -> Result<CellDone, SweepError> {
    rig_report::finish_run_with(&run, Durability::AtEnd).map_err(|e| SweepError::Run {
        cell: cell.id.clone(),
        error: e.to_string(),
    })?;
    mark_done(dir, &run)?;
    Ok(CellDone::Ran(run))
}

/// Run (or, with `resume`, go on with) the cell's campaign on its station
/// in virtual time, written to be made durable at its end; the run's
/// folder.
fn run_one(
    cell: &Cell,
    dir: &Path,
    jobs: usize,
    cancel: watch::Receiver<bool>,
    (campaign, station): (&rig_campaign::Campaign, &rig_campaign::Station),
    resume: Option<PathBuf>,
) -> Result<PathBuf, RunError> {
    let options = RunOptions {
        out_root: dir.to_path_buf(),
        seed: Some(cell.seed),
        resume,
        claims: Some(rig_report::paper::PAPER.to_string()),
        judge: Some(std::sync::Arc::new(rig_report::limits::LabJudge)),
        jobs,
        durability: Durability::AtEnd,
        ..RunOptions::default()
    };
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .start_paused(true)
        .build()
        .map_err(|e| RunError::Station(format!("starting the async runtime: {e}")))?;
    let outcome = runtime.block_on(run_campaign(
        campaign,
        station,
        &options,
        &mut Quiet,
        &rig_analysis::trials::PaperTrials,
        cancel,
    ))?;
    Ok(outcome.dir)
}
