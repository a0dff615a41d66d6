//! Runs a campaign on a station: connects each device role (an emulated twin
//! over an in-process pipe, or a serial port), runs the protocols in order,
//! and keeps everything in the run store. A protocol that fails stops the
//! campaign, after its data so far is written and the hardware released.

use crate::plan::{Campaign, ProtocolSpec};
use crate::protocols::dyno_sweep::{self, DynoSweep, SweepReading};
use crate::station::{DynoLocation, Station};
use crate::store::RunStore;
use rig_devices::transport::{BoxedStream, TransportError, open_serial};
use rig_devices::{Dsp6001, DynoLink};
use rig_emulator::{DynoTwin, DynoTwinConfig, serve_dyno};
use serde_json::json;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::SystemTime;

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
}

fn store_error(dir: &std::path::Path) -> impl Fn(std::io::Error) -> RunError + '_ {
    move |source| RunError::Store {
        dir: dir.to_path_buf(),
        source,
    }
}

/// Connect the station's dynamometer.
async fn connect_dyno(station: &Station, seed: u64) -> Result<Dsp6001<BoxedStream>, RunError> {
    let role = station.dynamometer.as_ref().ok_or_else(|| {
        RunError::Station(format!(
            "station {} ({}) has no [dynamometer], which a dyno-sweep needs",
            station.name,
            station.source.display()
        ))
    })?;
    let stream: BoxedStream = match &role.location {
        DynoLocation::Emulated {
            seed: own,
            faults,
            motor,
        } => {
            let physics = motor.electrical.expect("checked when the station loaded");
            let mut config = DynoTwinConfig::new(physics);
            config.seed = own ^ seed.rotate_left(32);
            let twin = Arc::new(Mutex::new(DynoTwin::new(config)));
            let (host, bench) = tokio::io::duplex(4096);
            tokio::spawn(serve_dyno(bench, twin, *faults));
            Box::new(host)
        }
        DynoLocation::Serial(port) => Box::new(open_serial(&port.port, port.baud)?),
    };
    Ok(Dsp6001::new(stream, DynoLink::default()))
}

/// The readings of a sweep as CSV, units in the header.
pub fn readings_csv(sweep: &DynoSweep, readings: &[SweepReading]) -> Vec<u8> {
    let unit = sweep.unit.name();
    let mut w = csv::Writer::from_writer(Vec::new());
    let setpoint = format!("setpoint (rpm or {unit})");
    let torque_unit = format!("torque_{unit}");
    let _ = w.write_record([
        "point",
        "mode",
        setpoint.as_str(),
        "reading",
        "time_s",
        "speed_rpm",
        "torque_N_m",
        torque_unit.as_str(),
        "direction",
        "ramp_rate_rpm_s",
    ]);
    for r in readings {
        let _ = w.write_record([
            r.point.to_string(),
            r.mode.name().to_string(),
            r.setpoint.to_string(),
            r.reading.to_string(),
            format!("{:.3}", r.time_s),
            r.speed_rpm.to_string(),
            format!("{:.6e}", r.torque),
            format!("{:.6}", r.torque / sweep.unit.newton_metres()),
            format!("{:?}", r.direction),
            sweep.ramp_rate_rpm_s.to_string(),
        ]);
    }
    w.into_inner().unwrap_or_default()
}

/// Put readings in the journal, one event per point.
fn journal_readings(
    store: &mut RunStore,
    protocol: &str,
    readings: &[SweepReading],
) -> std::io::Result<()> {
    let mut start = 0;
    while start < readings.len() {
        let point = readings[start].point;
        let end = readings[start..]
            .iter()
            .position(|r| r.point != point)
            .map_or(readings.len(), |n| start + n);
        let rows: Vec<_> = readings[start..end]
            .iter()
            .map(|r| {
                json!([
                    r.reading,
                    r.time_s,
                    r.speed_rpm,
                    r.torque,
                    format!("{:?}", r.direction)
                ])
            })
            .collect();
        store.record(
            "dyno_point",
            json!({"protocol": protocol, "point": point, "mode": readings[start].mode.name(),
                   "setpoint": readings[start].setpoint, "readings": rows,
                   "columns": ["reading", "time_s", "speed_rpm", "torque_N_m", "direction"]}),
        )?;
        start = end;
    }
    Ok(())
}

/// The file a dyno sweep's readings go to, inside the run.
pub fn readings_file(protocol: &str) -> String {
    format!("{protocol}/dyno-readings.csv")
}

async fn run_sweep(
    store: &mut RunStore,
    station: &Station,
    seed: u64,
    sweep: &DynoSweep,
    observer: &mut dyn Observer,
) -> Result<ProtocolResult, RunError> {
    let dir = store.dir().to_path_buf();
    let mut dyno = connect_dyno(station, seed).await?;
    let points = sweep.points().len();
    observer.protocol_started(&sweep.name, "dyno-sweep", points);
    let readings = Arc::new(Mutex::new(Vec::<SweepReading>::new()));
    let collected = readings.clone();
    let mut on_reading =
        move |r: &SweepReading| collected.lock().expect("readings").push(r.clone());
    let name = sweep.name.clone();
    // Each point's readings reach the journal as the next point begins, so a
    // crash loses at most the point in hand.
    let journaled = readings.clone();
    let mut written = 0usize;
    let mut journal_error = None;
    let mut on_point = |i: usize, total: usize, what: &str| {
        observer.step(&name, i, total, what);
        let all = journaled.lock().expect("readings");
        if let Err(e) = journal_readings(store, &name, &all[written..]) {
            journal_error.get_or_insert(e);
        }
        written = all.len();
    };
    let result = dyno_sweep::run(&mut dyno, sweep, &mut on_point, &mut on_reading).await;
    if let Some(e) = journal_error {
        return Err(store_error(&dir)(e));
    }
    let taken = readings.lock().expect("readings").clone();
    journal_readings(store, &sweep.name, &taken[written..]).map_err(store_error(&dir))?;
    let path = store
        .write_atomic(&readings_file(&sweep.name), &readings_csv(sweep, &taken))
        .map_err(store_error(&dir))?;
    match result {
        Ok(identity) => {
            store
                .record(
                    "protocol_done",
                    json!({"protocol": sweep.name, "kind": "dyno-sweep", "device": identity,
                           "readings": taken.len(), "file": path.strip_prefix(&dir).unwrap_or(&path),
                           "ramp_rate_rpm_s": sweep.ramp_rate_rpm_s, "torque_unit": sweep.unit.name()}),
                )
                .map_err(store_error(&dir))?;
            observer.protocol_finished(&sweep.name, true);
            Ok(ProtocolResult {
                name: sweep.name.clone(),
                kind: "dyno-sweep".into(),
                summary: format!("{} readings at {points} points", taken.len()),
            })
        }
        Err(e) => {
            store
                .record(
                    "protocol_failed",
                    json!({"protocol": sweep.name, "kind": "dyno-sweep", "error": e.to_string(), "readings": taken.len()}),
                )
                .map_err(store_error(&dir))?;
            observer.protocol_finished(&sweep.name, false);
            Err(RunError::Protocol {
                protocol: sweep.name.clone(),
                message: format!("stopped at {e}; {} readings kept", taken.len()),
                dir,
            })
        }
    }
}

/// Run `campaign` on `station`.
pub async fn run_campaign(
    campaign: &Campaign,
    station: &Station,
    options: &RunOptions,
    observer: &mut dyn Observer,
) -> Result<RunOutcome, RunError> {
    let seed = options.seed.unwrap_or(campaign.seed);
    let mut store = RunStore::create(&options.out_root, &campaign.name, SystemTime::now())
        .map_err(|source| RunError::Store {
            dir: options.out_root.clone(),
            source,
        })?;
    let dir = store.dir().to_path_buf();
    store
        .write_atomic("campaign.toml", campaign.text.as_bytes())
        .map_err(store_error(&dir))?;
    store
        .write_atomic("station.toml", station.text.as_bytes())
        .map_err(store_error(&dir))?;
    store
        .record(
            "run_started",
            json!({"campaign": campaign.name, "campaign_file": campaign.source, "station": station.name,
                   "station_file": station.source, "seed": seed, "rig_version": RIG_VERSION,
                   "git_commit": RIG_COMMIT, "virtual_time": station.all_emulated()}),
        )
        .map_err(store_error(&dir))?;
    let mut results = Vec::new();
    for protocol in &campaign.protocols {
        let result = match &protocol.spec {
            ProtocolSpec::DynoSweep(sweep) => {
                run_sweep(&mut store, station, seed, sweep, observer).await
            }
        };
        match result {
            Ok(r) => results.push(r),
            Err(e) => {
                store
                    .record("run_failed", json!({"error": e.to_string()}))
                    .map_err(store_error(&dir))?;
                return Err(e);
            }
        }
    }
    store
        .record("run_finished", json!({"protocols": results.len()}))
        .map_err(store_error(&dir))?;
    Ok(RunOutcome { dir, results })
}
