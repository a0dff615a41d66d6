//! Runs a campaign on a station: connects each device role (an emulated twin
//! over an in-process pipe, or a serial port), runs the protocols in order,
//! and keeps everything in the run store. A protocol that fails stops the
//! campaign, after its data so far is written and the hardware released.

use crate::plan::{Campaign, Protocol, ProtocolSpec};
use crate::protocols::Evaluator;
use crate::protocols::batteries::Battery;
use crate::protocols::slope::SlopeFriction;
use crate::station::Station;
use crate::store::RunStore;
use crate::trials::{Bench, TrialRobot, robot_trial, slope_trial, telemetry_csv, trial_seed};
use rig_devices::Robot;
use rig_devices::transport::TransportError;
use serde_json::{Value, json};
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
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Folder that run directories go in.
    pub out_root: PathBuf,
    /// Seed instead of the campaign's.
    pub seed: Option<u64>,
    /// Continue this run directory instead of starting a new one.
    pub resume: Option<PathBuf>,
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

pub(crate) fn store_error(dir: &std::path::Path) -> impl Fn(std::io::Error) -> RunError + '_ {
    move |source| RunError::Store {
        dir: dir.to_path_buf(),
        source,
    }
}

pub use crate::sweep_run::{readings_csv, readings_file};

/// What the journal says is already done, for `--resume`.
#[derive(Debug, Default)]
pub(crate) struct Done {
    protocols: HashSet<String>,
    trials: HashSet<(String, usize)>,
}

fn done_from_journal(events: &[Value]) -> Done {
    let mut done = Done::default();
    for e in events {
        let protocol = e["protocol"].as_str().unwrap_or_default().to_string();
        match e["event"].as_str() {
            Some("protocol_done") => {
                done.protocols.insert(protocol);
            }
            Some("trial_done") => {
                if let Some(t) = e["trial"].as_u64() {
                    done.trials.insert((protocol, t as usize));
                }
            }
            _ => {}
        }
    }
    done
}

/// The journal's events (a line cut short by a crash is skipped).
pub fn read_journal(dir: &Path) -> std::io::Result<Vec<Value>> {
    let text = std::fs::read_to_string(dir.join(crate::store::JOURNAL))?;
    Ok(text
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect())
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
}

impl Context<'_, '_> {
    pub(crate) fn dir(&self) -> PathBuf {
        self.store.dir().to_path_buf()
    }

    pub(crate) fn record(&mut self, event: &str, fields: Value) -> Result<(), RunError> {
        let dir = self.dir();
        self.store.record(event, fields).map_err(store_error(&dir))
    }

    /// Record the robot's identification once per run, for provenance.
    async fn identify(&mut self, robot: &mut TrialRobot, protocol: &str) -> Result<(), RunError> {
        if self.identified {
            return Ok(());
        }
        let id = robot
            .robot
            .who_am_i()
            .await
            .map_err(|e| trial_failed(protocol, "identifying the robot", e, self.dir()))?;
        self.identified = true;
        self.record(
            "device",
            json!({"role": "robot", "address": robot.robot.address(), "id": id}),
        )
    }

    /// Stop the robot after an interruption and say what happened.
    async fn interrupted(&mut self, robot: &mut TrialRobot, during: String) -> RunError {
        let stopped = robot.robot.stop().await;
        let motors_off = robot
            .twin
            .as_ref()
            .map(|t| t.lock().expect("twin lock").motors_off());
        let safety = match (&stopped, motors_off) {
            (Ok(()), Some(true)) => format!(
                "sent stop to robot 0x{:04X}; its motors are off",
                robot.robot.address()
            ),
            (Ok(()), _) => format!("sent stop to robot 0x{:04X}", robot.robot.address()),
            (Err(e), _) => format!("stop to the robot FAILED ({e}): switch it off by hand"),
        };
        let _ = self.record(
            "interrupted",
            json!({"during": during, "robot_stopped": stopped.is_ok(), "motors_off": motors_off}),
        );
        RunError::Interrupted {
            during,
            safety,
            dir: self.dir(),
        }
    }
}

fn trial_failed(protocol: &str, what: &str, e: impl std::fmt::Display, dir: PathBuf) -> RunError {
    RunError::Protocol {
        protocol: protocol.to_string(),
        message: format!("{what}: {e}"),
        dir,
    }
}

async fn run_battery(
    cx: &mut Context<'_, '_>,
    position: usize,
    battery: &Battery,
) -> Result<ProtocolResult, RunError> {
    let total = battery.trials.len();
    cx.observer
        .protocol_started(&battery.name, battery.kind.name(), total);
    let mut ran = 0;
    for trial in &battery.trials {
        if cx
            .done
            .trials
            .contains(&(battery.name.clone(), trial.index))
        {
            continue;
        }
        let what = describe_trial(trial, total);
        cx.observer.step(&battery.name, trial.index, total, &what);
        let seed = trial_seed(cx.seed, position, trial.index);
        let mut robot = cx.bench.robot(seed).await?;
        cx.identify(&mut robot, &battery.name).await?;
        let mut hands = cx.bench.hands(&robot);
        let mut cancel = cx.cancel.clone();
        let mut no_progress = |_| {};
        let outcome = tokio::select! {
            biased;
            _ = cancelled(&mut cancel) => None,
            r = robot_trial(&mut robot.robot, &mut hands, &battery.gains, trial, &mut no_progress) => Some(r),
        };
        let samples = match outcome {
            None => {
                return Err(cx
                    .interrupted(&mut robot, format!("{} {what}", battery.name))
                    .await);
            }
            Some(Err(e)) => {
                let _ = robot.robot.stop().await;
                return Err(trial_failed(&battery.name, &what, e, cx.dir()));
            }
            Some(Ok(samples)) => samples,
        };
        let role = cx.station.robot.as_ref().expect("the bench had a robot");
        cx.observer
            .telemetry(&battery.name, trial.index, &role.layout, &samples);
        let result = cx
            .evaluator
            .evaluate(trial, &role.layout, &samples, &role.robot.params);
        let file = format!("{}/trial-{:04}.csv", battery.name, trial.index);
        let dir = cx.dir();
        cx.store
            .write_atomic(&file, &telemetry_csv(&role.layout, &samples))
            .map_err(store_error(&dir))?;
        let result = result.map_err(|e| trial_failed(&battery.name, &what, e, dir.clone()))?;
        let extra: serde_json::Map<String, Value> = result
            .extra
            .iter()
            .map(|(k, v)| (k.clone(), json!(v)))
            .collect();
        cx.record(
            "trial_done",
            json!({"protocol": battery.name, "kind": battery.kind.name(), "trial": trial.index,
                   "leg_hz": trial.condition.leg_hz, "command_deg": trial.condition.command_deg,
                   "repeat": trial.condition.repeat, "result": result.value, "unit": result.unit,
                   "hit_stop": result.hit_stop, "extra": extra, "seed": seed, "file": file,
                   "samples": samples.len()}),
        )?;
        cx.observer
            .trial_done(&battery.name, trial.index, result.value, &result.unit);
        cx.bench.give_back(robot);
        ran += 1;
    }
    cx.record(
        "protocol_done",
        json!({"protocol": battery.name, "kind": battery.kind.name(), "trials": total}),
    )?;
    cx.observer.protocol_finished(&battery.name, true);
    Ok(ProtocolResult {
        name: battery.name.clone(),
        kind: battery.kind.name().into(),
        summary: format!("{total} trials ({ran} run now)"),
    })
}

fn describe_trial(trial: &crate::protocols::RobotTrial, total: usize) -> String {
    let mut parts = vec![format!("trial {} of {total}", trial.index + 1)];
    if let Some(f) = trial.condition.leg_hz {
        parts.push(format!("{f} Hz"));
    }
    if let Some(c) = trial.condition.command_deg {
        parts.push(format!("{c}°"));
    }
    parts.join(", ")
}

async fn run_slope(
    cx: &mut Context<'_, '_>,
    position: usize,
    slope: &SlopeFriction,
) -> Result<ProtocolResult, RunError> {
    let plan = slope.trials();
    let total = plan.len();
    cx.observer
        .protocol_started(&slope.name, "slope-friction", total);
    for (index, &(leg_hz, repeat)) in plan.iter().enumerate() {
        if cx.done.trials.contains(&(slope.name.clone(), index)) {
            continue;
        }
        let what = format!("trial {} of {total}, {leg_hz} Hz", index + 1);
        cx.observer.step(&slope.name, index, total, &what);
        let seed = trial_seed(cx.seed, position, index);
        let mut robot = cx.bench.robot(seed).await?;
        cx.identify(&mut robot, &slope.name).await?;
        let mut hands = cx.bench.hands(&robot);
        let mut cancel = cx.cancel.clone();
        let outcome = tokio::select! {
            biased;
            _ = cancelled(&mut cancel) => None,
            r = slope_trial(&mut robot.robot, &mut hands, slope, leg_hz) => Some(r),
        };
        let bisection = match outcome {
            None => {
                return Err(cx
                    .interrupted(&mut robot, format!("{} {what}", slope.name))
                    .await);
            }
            Some(Err(e)) => {
                let _ = robot.robot.stop().await;
                return Err(trial_failed(&slope.name, &what, e, cx.dir()));
            }
            Some(Ok(b)) => b,
        };
        let steps: Vec<Value> = bisection
            .steps
            .iter()
            .map(|(a, o)| json!([a, o.name()]))
            .collect();
        cx.record(
            "trial_done",
            json!({"protocol": slope.name, "kind": "slope-friction", "trial": index, "leg_hz": leg_hz,
                   "repeat": repeat, "result": bisection.mu(), "unit": "", "hit_stop": null,
                   "extra": {"angle_deg": bisection.angle()}, "steps": steps, "seed": seed}),
        )?;
        cx.bench.give_back(robot);
    }
    cx.record(
        "protocol_done",
        json!({"protocol": slope.name, "kind": "slope-friction", "trials": total}),
    )?;
    cx.observer.protocol_finished(&slope.name, true);
    Ok(ProtocolResult {
        name: slope.name.clone(),
        kind: "slope-friction".into(),
        summary: format!("{total} bisections"),
    })
}

/// `results.csv`: one row per trial, from the journal, in campaign order.
pub fn results_csv(campaign: &Campaign, events: &[Value]) -> Vec<u8> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let _ = w.write_record([
        "protocol",
        "kind",
        "trial",
        "leg_hz",
        "command_deg",
        "repeat",
        "result",
        "unit",
        "hit_stop",
        "extra",
        "seed",
    ]);
    let cell = |v: &Value| match v {
        Value::Null => String::new(),
        Value::String(s) => s.clone(),
        other => other.to_string(),
    };
    for protocol in &campaign.protocols {
        let mut rows: Vec<&Value> = events
            .iter()
            .filter(|e| e["event"] == "trial_done" && e["protocol"] == protocol.name.as_str())
            .collect();
        rows.sort_by_key(|e| e["trial"].as_u64());
        rows.dedup_by_key(|e| e["trial"].as_u64());
        for e in rows {
            let extra = e["extra"]
                .as_object()
                .map(|m| {
                    m.iter()
                        .map(|(k, v)| format!("{k}={}", cell(v)))
                        .collect::<Vec<_>>()
                        .join("; ")
                })
                .unwrap_or_default();
            let _ = w.write_record([
                protocol.name.clone(),
                cell(&e["kind"]),
                cell(&e["trial"]),
                cell(&e["leg_hz"]),
                cell(&e["command_deg"]),
                cell(&e["repeat"]),
                cell(&e["result"]),
                cell(&e["unit"]),
                cell(&e["hit_stop"]),
                extra,
                cell(&e["seed"]),
            ]);
        }
    }
    w.into_inner().unwrap_or_default()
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
    match &protocol.spec {
        ProtocolSpec::DynoSweep(sweep) => crate::sweep_run::run_sweep(cx, sweep).await,
        ProtocolSpec::Slope(slope) => run_slope(cx, position, slope).await,
        ProtocolSpec::Battery(battery) => run_battery(cx, position, battery).await,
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
    let seed = options.seed.unwrap_or(campaign.seed);
    let (mut store, done) = match &options.resume {
        None => {
            let store = RunStore::create(&options.out_root, &campaign.name, SystemTime::now())
                .map_err(|source| RunError::Store {
                    dir: options.out_root.clone(),
                    source,
                })?;
            (store, Done::default())
        }
        Some(dir) => {
            let events = read_journal(dir).map_err(store_error(dir))?;
            let store = RunStore::open(dir).map_err(store_error(dir))?;
            (store, done_from_journal(&events))
        }
    };
    let dir = store.dir().to_path_buf();
    observer.run_dir(&dir);
    if options.resume.is_none() {
        store
            .write_atomic("campaign.toml", campaign.text.as_bytes())
            .map_err(store_error(&dir))?;
        store
            .write_atomic("station.toml", station.text.as_bytes())
            .map_err(store_error(&dir))?;
    }
    store
        .record(
            if options.resume.is_none() { "run_started" } else { "run_resumed" },
            json!({"campaign": campaign.name, "campaign_file": campaign.source, "station": station.name,
                   "station_file": station.source, "seed": seed, "rig_version": RIG_VERSION,
                   "git_commit": RIG_COMMIT, "virtual_time": station.virtual_time(),
                   "trials_done_before": done.trials.len()}),
        )
        .map_err(store_error(&dir))?;
    let mut bench = Bench::new(station);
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
    };
    let started = tokio::time::Instant::now();
    let mut results = Vec::new();
    for (position, protocol) in campaign.protocols.iter().enumerate() {
        match run_protocol(&mut cx, position, protocol).await {
            Ok(r) => results.push(r),
            Err(e) => {
                let _ = cx.record("run_failed", json!({"error": e.to_string()}));
                write_results(cx.store, campaign)?;
                return Err(e);
            }
        }
    }
    write_results(cx.store, campaign)?;
    // On the emulated station this clock is virtual: robot time.
    let elapsed = started.elapsed().as_secs_f64();
    cx.record(
        "run_finished",
        json!({"protocols": results.len(), "elapsed_s": elapsed}),
    )?;
    Ok(RunOutcome { dir, results })
}

fn write_results(store: &RunStore, campaign: &Campaign) -> Result<(), RunError> {
    let dir = store.dir().to_path_buf();
    let events = read_journal(&dir).map_err(store_error(&dir))?;
    store
        .write_atomic("results.csv", &results_csv(campaign, &events))
        .map_err(store_error(&dir))?;
    Ok(())
}
