//! The dyno-sweep protocol inside a run: the dynamometer connected (twin or
//! serial port), each point's readings journaled as the next begins, the
//! readings file written whole at the end, and the brake released on an
//! interruption. Split from `runner`, which calls [`run_sweep`].

use crate::protocols::dyno_sweep::{self, DynoSweep, SweepReading};
use crate::record::{DynoPoint, DynoReading, Event, Interrupted, ProtocolDone, ProtocolFailed};
use crate::runner::{Context, ProtocolResult, RunError, cancelled, store_error};
use crate::station::{DynoLocation, Station};
use crate::store::RunStore;
use rig_devices::transport::{BoxedStream, open_serial};
use rig_devices::{Dsp6001, Dynamometer, DynoLink};
use rig_emulator::{DynoTwin, DynoTwinConfig, serve_dyno};
use rig_wire::magtrol::Direction;
use std::sync::{Arc, Mutex};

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
        DynoLocation::Serial(port) => Box::new(
            open_serial(&port.port, port.baud)
                .map_err(|e| RunError::Station(format!("the dynamometer controller: {e}")))?,
        ),
    };
    Ok(Dsp6001::new(stream, DynoLink::default()))
}

/// The readings of a sweep as CSV: one row per reading, snake_case headers
/// that carry their units, numbers at full precision.
pub fn readings_csv(sweep: &DynoSweep, readings: &[SweepReading]) -> Vec<u8> {
    let unit = sweep.unit.name();
    let mut w = csv::Writer::from_writer(Vec::new());
    let torque_unit = format!("torque_{}", crate::results::unit_suffix(unit));
    let _ = w.write_record([
        "point",
        "mode",
        "setpoint",
        "setpoint_unit",
        "reading",
        "time_s",
        "speed_rpm",
        "torque_n_m",
        torque_unit.as_str(),
        "direction",
        "ramp_rate_rpm_s",
    ]);
    for r in readings {
        let _ = w.write_record([
            r.point.to_string(),
            r.mode.name().to_string(),
            r.setpoint.to_string(),
            match r.mode {
                dyno_sweep::Mode::Speed => "rpm".to_string(),
                dyno_sweep::Mode::Torque => unit.to_string(),
            },
            r.reading.to_string(),
            r.time_s.to_string(),
            r.speed_rpm.to_string(),
            r.torque.to_string(),
            (r.torque / sweep.unit.newton_metres()).to_string(),
            format!("{:?}", r.direction),
            sweep.ramp_rate_rpm_s.to_string(),
        ]);
    }
    w.into_inner().unwrap_or_default()
}

/// The readings a journal's dyno points hold, as the sweep took them.
pub fn readings_of(points: &[&DynoPoint]) -> Option<Vec<SweepReading>> {
    let mut out = Vec::new();
    for p in points {
        let mode = match p.mode.as_str() {
            "speed" => dyno_sweep::Mode::Speed,
            "torque" => dyno_sweep::Mode::Torque,
            _ => return None,
        };
        for r in &p.readings {
            out.push(SweepReading {
                point: p.point,
                mode,
                setpoint: p.setpoint,
                reading: u32::try_from(r.reading).ok()?,
                time_s: r.time_s,
                speed_rpm: r.speed_rpm,
                torque: r.torque_n_m,
                direction: match r.direction.as_str() {
                    "Clockwise" => Direction::Clockwise,
                    "CounterClockwise" => Direction::CounterClockwise,
                    "Alarm" => Direction::Alarm,
                    _ => return None,
                },
            });
        }
    }
    Some(out)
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
        store.record(Event::DynoPoint(DynoPoint {
            protocol: protocol.into(),
            point,
            mode: readings[start].mode.name().into(),
            setpoint: readings[start].setpoint,
            readings: readings[start..end]
                .iter()
                .map(|r| DynoReading {
                    reading: r.reading as usize,
                    time_s: r.time_s,
                    speed_rpm: r.speed_rpm,
                    torque_n_m: r.torque,
                    direction: format!("{:?}", r.direction),
                })
                .collect(),
        }))?;
        start = end;
    }
    Ok(())
}

/// The file a dyno sweep's readings go to, inside the run.
pub fn readings_file(protocol: &str) -> String {
    format!("{protocol}/dyno-readings.csv")
}

/// Run a dyno sweep: readings to the journal point by point and to the
/// readings file at the end, the brake released on any stop.
pub(crate) async fn run_sweep(
    cx: &mut Context<'_, '_>,
    sweep: &DynoSweep,
) -> Result<ProtocolResult, RunError> {
    let dir = cx.dir();
    let mut dyno = connect_dyno(cx.station, cx.seed).await?;
    let points = sweep.points().len();
    cx.observer
        .protocol_started(&sweep.name, "dyno-sweep", points);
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
    // A journal that cannot be written stops the sweep at once: driving the
    // dynamometer on with nothing recorded helps nobody.
    let record_failed = Arc::new(tokio::sync::Notify::new());
    let stop_sweep = record_failed.clone();
    let store = &mut *cx.store;
    let observer = &mut *cx.observer;
    let mut on_point = |i: usize, total: usize, what: &str| {
        observer.step(&name, i, total, what);
        let all = journaled.lock().expect("readings");
        if journal_error.is_none()
            && let Err(e) = journal_readings(store, &name, &all[written..])
        {
            journal_error = Some(e);
            stop_sweep.notify_one();
        }
        written = all.len();
    };
    let mut cancel = cx.cancel.clone();
    let result = tokio::select! {
        biased;
        _ = cancelled(&mut cancel) => None,
        _ = record_failed.notified() => None,
        r = dyno_sweep::run(&mut dyno, sweep, &mut on_point, &mut on_reading) => Some(r),
    };
    // The hardware is made safe before anything else can fail.
    let released = match result {
        None => Some(dyno.release().await.is_ok()),
        Some(_) => None,
    };
    if let Some(e) = journal_error {
        return Err(store_error(&dir)(e));
    }
    let taken = readings.lock().expect("readings").clone();
    journal_readings(cx.store, &sweep.name, &taken[written..]).map_err(store_error(&dir))?;
    let file = readings_file(&sweep.name);
    cx.write_data(&file, &readings_csv(sweep, &taken))?;
    let Some(result) = result else {
        let released = released.unwrap_or(false);
        let safety = if released {
            "released the dynamometer brake"
        } else {
            "brake release FAILED: release it by hand"
        };
        cx.record(Event::Interrupted(Interrupted {
            during: sweep.name.clone(),
            robot_stopped: None,
            motors_off: None,
            brake_released: Some(released),
        }))?;
        return Err(RunError::Interrupted {
            during: format!("{} (dyno sweep)", sweep.name),
            safety: safety.into(),
            dir,
        });
    };
    match result {
        Ok(identity) => {
            cx.record(Event::ProtocolDone(ProtocolDone {
                protocol: sweep.name.clone(),
                kind: "dyno-sweep".into(),
                steps: points,
                device: Some(identity),
                file: Some(file),
                readings: Some(taken.len()),
            }))?;
            cx.observer.protocol_finished(&sweep.name, true);
            Ok(ProtocolResult {
                name: sweep.name.clone(),
                kind: "dyno-sweep".into(),
                summary: format!("{} readings at {points} points", taken.len()),
            })
        }
        Err(e) => {
            cx.record(Event::ProtocolFailed(ProtocolFailed {
                protocol: sweep.name.clone(),
                kind: "dyno-sweep".into(),
                error: e.to_string(),
            }))?;
            cx.observer.protocol_finished(&sweep.name, false);
            Err(RunError::Protocol {
                protocol: sweep.name.clone(),
                message: format!("stopped at {e}; {} readings kept", taken.len()),
                dir,
            })
        }
    }
}
