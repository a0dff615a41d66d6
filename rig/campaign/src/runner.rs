//! Runs a campaign on a station: connects each device role (an emulated twin
//! over an in-process pipe, or a serial port), runs the protocols in order,
//! and keeps everything in the run store. A protocol that fails stops the
//! campaign, after its data so far is written and the hardware released.
//! The robot protocols' loops are in `robot_run`, the sweep's in
//! `sweep_run`, and what a resume checks in `resume`.

use crate::limits::{Breach, Judge, breaches, has_limits};
use crate::plan::{Campaign, Protocol, ProtocolSpec};
use crate::protocols::Evaluator;
use crate::record::inputs::{self, snapshot};
use crate::record::lock::LockError;
use crate::record::{
    Event, Journal, PlannedProtocol, RecordError, RunFailed, RunFinished, RunResumed, RunStarted,
    Standing, sha256_hex,
};
use crate::station::Station;
use crate::store::{Durability, RunStore, StoreError};
use crate::trials::Bench;
use rig_devices::transport::TransportError;
use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::time::SystemTime;
use tokio::sync::watch;

/// The rig's version, for provenance.
pub const RIG_VERSION: &str = env!("CARGO_PKG_VERSION");
/// The git commit it was built from.
pub const RIG_COMMIT: &str = env!("RIG_GIT_COMMIT");

/// What a run reports as it goes (progress bars, logs, the daemon's stream).
pub trait Observer: Send {
    /// A protocol begins, with this many steps.
    fn protocol_started(&mut self, name: &str, kind: &str, steps: usize);
    /// Step `index` of `total` begins.
    fn step(&mut self, name: &str, index: usize, total: usize, what: &str);
    /// A protocol ended.
    fn protocol_finished(&mut self, name: &str, ok: bool);
    /// The run's directory exists (first thing a run does).
    fn run_dir(&mut self, _dir: &Path) {}
    /// A trial finished with this result.
    fn trial_done(&mut self, _protocol: &str, _trial: usize, _result: f64, _unit: &str) {}
    /// A trial's event went into the journal (its result, a failed
    /// attempt, an operator's answer), once it is there.
    fn journaled(&mut self, _event: &crate::record::Event) {}
    /// A trial's telemetry came back from the robot.
    fn telemetry(
        &mut self,
        _protocol: &str,
        _trial: usize,
        _layout: &rig_wire::Layout,
        _samples: &[rig_wire::Sample],
    ) {
    }
}

/// An observer that ignores everything.
pub struct Quiet;

impl Observer for Quiet {
    fn protocol_started(&mut self, _: &str, _: &str, _: usize) {}
    fn step(&mut self, _: &str, _: usize, _: usize, _: &str) {}
    fn protocol_finished(&mut self, _: &str, _: bool) {}
}

/// Where and how to run.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Folder that run directories go in.
    pub out_root: PathBuf,
    /// Seed instead of the campaign's (a resume keeps the run's own).
    pub seed: Option<u64>,
    /// Continue this run directory instead of starting a new one; the
    /// campaign and station must be the run's own copies ([`load_run`]).
    pub resume: Option<PathBuf>,
    /// The claims file's text, kept in the run for its report.
    pub claims: Option<String>,
    /// Record every byte of the serial robot link to this capture file.
    pub capture: Option<PathBuf>,
    /// Play this capture to the driver instead of opening the serial
    /// robot's port (`rig replay`).
    pub replay: Option<std::sync::Arc<rig_devices::capture::Capture>>,
    /// What checks the campaign's limits after its last protocol; a
    /// campaign that states limits is refused without one.
    pub judge: Option<std::sync::Arc<dyn Judge>>,
    /// Trials to run at once on an emulated station in virtual time (always
    /// one at a time on any other); 0, the default, is one per core. The
    /// journal and every file are the same for any number.
    pub jobs: usize,
    /// Where a person is asked an operator step (the terminal when unset;
    /// the daemon adds its web console).
    pub desks: Option<Vec<std::sync::Arc<dyn crate::operator::Desk>>>,
    /// When the journal and files reach the disk; [`Durability::AtEnd`] is
    /// taken only on a virtual-time station (a run on hardware is always
    /// synced step by step), and the caller then makes the run durable with
    /// [`crate::store::sync_run`].
    pub durability: Durability,
}

/// One protocol's result.
#[derive(Debug, Clone, PartialEq)]
pub struct ProtocolResult {
    /// The protocol's name.
    pub name: String,
    /// Its kind.
    pub kind: String,
    /// A line for the summary table.
    pub summary: String,
}

/// A finished run.
#[derive(Debug, Clone)]
pub struct RunOutcome {
    /// The run directory.
    pub dir: PathBuf,
    /// Each protocol's result.
    pub results: Vec<ProtocolResult>,
    /// The campaign's limits its data falls outside.
    pub breaches: Vec<Breach>,
}

impl RunOutcome {
    /// The exit status: 0 when every limit holds, 1 when one does not.
    pub fn exit_code(&self) -> u8 {
        if self.breaches.is_empty() { 0 } else { 1 }
    }
}

/// A run that could not finish.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The run store failed.
    #[error("run store {}: {source}", dir.display())]
    Store {
        /// The directory.
        dir: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// Another process writes the run.
    #[error(transparent)]
    Lock(#[from] LockError),
    /// The journal is damaged or missing.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// The station cannot run the campaign.
    #[error("{0}")]
    Station(String),
    /// A device could not be reached.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// A protocol failed part-way.
    #[error("protocol {protocol}: {message}; the data taken so far is in {}", dir.display())]
    Protocol {
        /// The protocol.
        protocol: String,
        /// What happened, naming the step.
        message: String,
        /// The run directory.
        dir: PathBuf,
    },
    /// Interrupted (Ctrl-C, SIGTERM); the hardware was made safe first.
    #[error("interrupted during {during}: {safety}; resume with: rig run --resume {}", dir.display())]
    Interrupted {
        /// What was running.
        during: String,
        /// What was done to make the hardware safe.
        safety: String,
        /// The run directory.
        dir: PathBuf,
    },
    /// A run directory to resume that does not fit.
    #[error("{}: {message}", dir.display())]
    Resume {
        /// The directory.
        dir: PathBuf,
        /// What is wrong.
        message: String,
    },
}

impl RunError {
    /// The run directory the error leaves data in, if it got that far.
    pub fn run_dir(&self) -> Option<&Path> {
        match self {
            RunError::Protocol { dir, .. } | RunError::Interrupted { dir, .. } => Some(dir),
            _ => None,
        }
    }
}

impl From<StoreError> for RunError {
    fn from(e: StoreError) -> Self {
        match e {
            StoreError::Io { path, source } => RunError::Store { dir: path, source },
            StoreError::Lock(l) => RunError::Lock(l),
            StoreError::Record(r) => RunError::Record(r),
        }
    }
}

pub(crate) fn store_error(dir: &std::path::Path) -> impl Fn(std::io::Error) -> RunError + '_ {
    move |source| RunError::Store {
        dir: dir.to_path_buf(),
        source,
    }
}

pub use crate::results::results_csv;
pub use crate::resume::{RecordedRun, load_run};
pub use crate::sweep_run::{readings_csv, readings_file};

/// What the journal says is already done, for `--resume`.
#[derive(Debug, Default)]
pub(crate) struct Done {
    pub(crate) protocols: HashSet<String>,
    pub(crate) trials: HashSet<(String, usize)>,
}

fn done_from_journal(journal: &Journal) -> Done {
    let mut done = Done::default();
    for e in journal.events() {
        match e {
            Event::ProtocolDone(p) => {
                done.protocols.insert(p.protocol.clone());
            }
            Event::TrialDone(t) => {
                done.trials.insert((t.protocol.clone(), t.trial));
            }
            _ => {}
        }
    }
    done
}

/// Resolves when the run is cancelled.
pub(crate) async fn cancelled(cancel: &mut watch::Receiver<bool>) {
    while !*cancel.borrow() {
        if cancel.changed().await.is_err() {
            // Nobody can cancel any more: never resolve.
            std::future::pending::<()>().await;
        }
    }
}

/// Everything a protocol runner needs.
pub(crate) struct Context<'a, 'b> {
    pub(crate) store: &'a mut RunStore,
    pub(crate) bench: &'a mut Bench<'b>,
    pub(crate) station: &'b Station,
    pub(crate) observer: &'a mut dyn Observer,
    pub(crate) evaluator: &'a dyn Evaluator,
    pub(crate) cancel: watch::Receiver<bool>,
    pub(crate) seed: u64,
    pub(crate) done: Done,
    pub(crate) identified: bool,
    pub(crate) jobs: usize,
}

impl<'a> Context<'a, '_> {
    /// What a trial needs of the run, for `parallel`.
    pub(crate) fn trial_env(&self) -> crate::parallel::TrialEnv<'a> {
        crate::parallel::TrialEnv {
            station: self.station,
            evaluator: self.evaluator,
            cancel: self.cancel.clone(),
            seed: self.seed,
            dir: self.dir(),
        }
    }

    pub(crate) fn dir(&self) -> PathBuf {
        self.store.dir().to_path_buf()
    }

    pub(crate) fn record(&mut self, event: Event) -> Result<(), RunError> {
        let dir = self.dir();
        self.store.record(event).map_err(store_error(&dir))
    }

    pub(crate) fn write_data(&mut self, file: &str, bytes: &[u8]) -> Result<PathBuf, RunError> {
        let dir = self.dir();
        self.store
            .write_data(file, bytes)
            .map_err(store_error(&dir))
    }
}

pub(crate) fn trial_failed(
    protocol: &str,
    what: &str,
    e: impl std::fmt::Display,
    dir: PathBuf,
) -> RunError {
    RunError::Protocol {
        protocol: protocol.to_string(),
        message: format!("{what}: {e}"),
        dir,
    }
}

async fn run_protocol(
    cx: &mut Context<'_, '_>,
    position: usize,
    protocol: &Protocol,
) -> Result<ProtocolResult, RunError> {
    if cx.done.protocols.contains(&protocol.name) {
        return Ok(ProtocolResult {
            name: protocol.name.clone(),
            kind: protocol.spec.kind().into(),
            summary: "done before the resume".into(),
        });
    }
    cx.record(Event::ProtocolStarted(crate::record::ProtocolStarted {
        protocol: protocol.name.clone(),
        kind: protocol.spec.kind().into(),
        steps: protocol.spec.steps(),
    }))?;
    match &protocol.spec {
        ProtocolSpec::DynoSweep(sweep) => crate::sweep_run::run_sweep(cx, sweep).await,
        ProtocolSpec::Slope(slope) => crate::robot_run::run_slope(cx, position, slope).await,
        ProtocolSpec::Battery(battery) => {
            crate::robot_run::run_battery(cx, position, battery).await
        }
    }
}

/// The protocols of `campaign` as the start document plans them.
fn planned(campaign: &Campaign) -> Vec<PlannedProtocol> {
    campaign
        .protocols
        .iter()
        .map(|p| PlannedProtocol {
            protocol: p.name.clone(),
            kind: p.spec.kind().into(),
            steps: p.spec.steps(),
        })
        .collect()
}

/// Open `dir` to go on with it: locked, the journal verified, the campaign
/// and station checked to be the run's own, its data files checked (and
/// rebuilt from the journal where they can be).
fn reopen(
    dir: &Path,
    campaign: &Campaign,
    station: &Station,
) -> Result<(RunStore, Journal, u64, Vec<String>), RunError> {
    let (store, journal) = RunStore::open(dir)?;
    let start = journal.require_start(dir)?.clone();
    let refuse = |message: String| RunError::Resume {
        dir: dir.to_path_buf(),
        message,
    };
    if journal.standing() == Standing::Finished {
        return Err(refuse(
            "the run finished: there is nothing to resume (rig report DIR writes its report again)"
                .into(),
        ));
    }
    inputs::verify(dir, &start.inputs).map_err(refuse)?;
    for (role, text) in [("campaign", &campaign.text), ("station", &station.text)] {
        let recorded = start.inputs.iter().find(|i| i.role == role);
        if recorded.is_none_or(|i| i.sha256 != sha256_hex(text.as_bytes())) {
            return Err(refuse(format!(
                "the {role} given is not the run's own {role} copy; resume with the run's own files (rig run --resume loads them)"
            )));
        }
    }
    let mut notes = crate::record::files::check(dir, &journal, campaign).map_err(refuse)?;
    notes.extend(inputs::sources_changed(&start.inputs));
    Ok((store, journal, start.seed, notes))
}

/// The durability asked for, where the station allows it: a run that is
/// not in virtual time cannot be taken again exactly, so it is synced step
/// by step whatever was asked.
fn durability(options: &RunOptions, station: &Station) -> Durability {
    if station.virtual_time() {
        options.durability
    } else {
        Durability::EachStep
    }
}

/// Run `campaign` on `station` (or go on with `options.resume`), handing
/// trial telemetry to `evaluator`; a `true` on `cancel` stops it safely.
pub async fn run_campaign(
    campaign: &Campaign,
    station: &Station,
    options: &RunOptions,
    observer: &mut dyn Observer,
    evaluator: &dyn Evaluator,
    cancel: watch::Receiver<bool>,
) -> Result<RunOutcome, RunError> {
    if has_limits(campaign) && options.judge.is_none() {
        return Err(RunError::Station(format!(
            "campaign {} states limits, and this command has nothing to check them with",
            campaign.name
        )));
    }
    if let Some(judge) = options.judge.as_ref().filter(|_| has_limits(campaign)) {
        judge.refuse(campaign).map_err(RunError::Station)?;
    }
    let (mut store, done, seed) = match &options.resume {
        None => {
            let seed = options.seed.unwrap_or(campaign.seed);
            let snap = snapshot(campaign, station, options.claims.as_deref())
                .map_err(RunError::Station)?;
            let mut store = RunStore::create(&options.out_root, &campaign.name, SystemTime::now())?;
            store.set_durability(durability(options, station));
            let dir = store.dir().to_path_buf();
            for (file, bytes) in &snap.files {
                store.write_atomic(file, bytes).map_err(store_error(&dir))?;
            }
            if station.virtual_time() {
                store.arm_crash_from_env();
            }
            store
                .record(Event::RunStarted(RunStarted {
                    campaign: campaign.name.clone(),
                    station: station.name.clone(),
                    seed,
                    virtual_time: station.virtual_time(),
                    rig_version: RIG_VERSION.into(),
                    git_commit: RIG_COMMIT.into(),
                    inputs: snap.inputs,
                    planned: planned(campaign),
                }))
                .map_err(store_error(&dir))?;
            (store, Done::default(), seed)
        }
        Some(dir) => {
            let (mut store, journal, seed, notes) = reopen(dir, campaign, station)?;
            store.set_durability(durability(options, station));
            if station.virtual_time() {
                store.arm_crash_from_env();
            }
            let done = done_from_journal(&journal);
            store
                .record(Event::RunResumed(RunResumed {
                    trials_done_before: done.trials.len(),
                    rig_version: RIG_VERSION.into(),
                    git_commit: RIG_COMMIT.into(),
                    notes,
                }))
                .map_err(store_error(dir))?;
            (store, done, seed)
        }
    };
    let dir = store.dir().to_path_buf();
    if let Some(holder) = store.take_stale_lock() {
        store
            .record(Event::StaleLockTakenOver(holder))
            .map_err(store_error(&dir))?;
    }
    observer.run_dir(&dir);
    let mut bench = Bench::new(station);
    bench.capture = options.capture.clone();
    bench.replay = options.replay.clone();
    bench.desks = options.desks.clone();
    let mut cx = Context {
        store: &mut store,
        bench: &mut bench,
        station,
        observer,
        evaluator,
        cancel,
        seed,
        done,
        identified: false,
        jobs: match options.jobs {
            0 => crate::parallel::default_jobs(),
            n => n,
        },
    };
    let started = tokio::time::Instant::now();
    let mut results = Vec::new();
    for (position, protocol) in campaign.protocols.iter().enumerate() {
        match run_protocol(&mut cx, position, protocol).await {
            Ok(r) => results.push(r),
            Err(e) => {
                // An interruption journals its own stop document.
                if !matches!(e, RunError::Interrupted { .. }) {
                    let _ = cx.record(Event::RunFailed(RunFailed {
                        error: e.to_string(),
                    }));
                }
                write_results(cx.store, campaign)?;
                return Err(e);
            }
        }
    }
    write_results(cx.store, campaign)?;
    if let Some(judge) = options.judge.as_ref().filter(|_| has_limits(campaign)) {
        let journal = Journal::read(&dir)?;
        for check in judge.check(&dir, campaign, &journal) {
            cx.record(Event::LimitChecked(check))?;
        }
    }
    cx.record(Event::RunFinished(RunFinished {
        protocols: results.len(),
        elapsed_s: started.elapsed().as_secs_f64(),
    }))?;
    let journal = Journal::read(&dir)?;
    debug_assert_eq!(journal.standing(), Standing::Finished);
    Ok(RunOutcome {
        breaches: breaches(&journal),
        dir,
        results,
    })
}

fn write_results(store: &mut RunStore, campaign: &Campaign) -> Result<(), RunError> {
    let dir = store.dir().to_path_buf();
    let journal = Journal::read(&dir)?;
    store
        .write_data("results.csv", &results_csv(campaign, &journal))
        .map_err(store_error(&dir))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn station(name: &str) -> Station {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../fixtures/stations")
            .join(name);
        crate::load_station(&path).unwrap()
    }

    #[test]
    fn only_a_virtual_time_run_is_ever_left_unsynced() {
        let at_end = RunOptions {
            durability: Durability::AtEnd,
            ..RunOptions::default()
        };
        assert_eq!(
            durability(&at_end, &station("emulated.toml")),
            Durability::AtEnd
        );
        // A run on hardware cannot be taken again: synced step by step
        // whatever was asked.
        assert_eq!(
            durability(&at_end, &station("lab-serial.toml")),
            Durability::EachStep
        );
        assert_eq!(
            durability(&RunOptions::default(), &station("emulated.toml")),
            Durability::EachStep
        );
    }
}
