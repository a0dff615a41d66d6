//! The `dyno-sweep` protocol: the tail motor's torque–speed curve on a
//! dynamometer (paper III-B, Fig. 5). Speed mode holds points across the
//! current-limited plateau (torque mode cannot hold a flat curve), torque
//! mode covers the falling part; each point settles before it is read, and
//! the controller's ramp rate goes with the data, since a dynamometer's
//! inertia correction holds only for its ramp rate.

use crate::fixtures::{Checker, FixtureError};
use rig_devices::{Dynamometer, DynoError};
use rig_wire::magtrol::{Direction, TorqueUnit};
use serde::Deserialize;
use std::time::Duration;
use toml::Spanned;

/// The protocol's parameters, as a campaign file writes them.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawDynoSweep {
    #[allow(dead_code)]
    kind: String,
    name: Option<String>,
    torque_unit: Spanned<String>,
    speed_points_rpm: Spanned<Vec<f64>>,
    torque_points: Spanned<Vec<f64>>,
    settle_s: Spanned<f64>,
    readings_per_point: Spanned<i64>,
    reading_interval_s: Spanned<f64>,
    ramp_rate_rpm_s: Spanned<f64>,
}

/// A validated sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct DynoSweep {
    /// The protocol's name.
    pub name: String,
    /// Readout unit for readings and torque points.
    pub unit: TorqueUnit,
    /// Speed-mode points, rpm.
    pub speed_points_rpm: Vec<f64>,
    /// Torque-mode points, in `unit`.
    pub torque_points: Vec<f64>,
    /// Wait at each point before reading.
    pub settle: Duration,
    /// Readings taken at each point.
    pub readings_per_point: u32,
    /// Time between readings.
    pub reading_interval: Duration,
    /// The controller's set-point ramp rate, rpm/s (recorded, not set: the
    /// command subset has no ramp command).
    pub ramp_rate_rpm_s: f64,
}

impl DynoSweep {
    /// Validate protocol number `index` of a campaign.
    pub fn validate(
        check: &Checker,
        index: usize,
        raw: RawDynoSweep,
    ) -> Result<Self, FixtureError> {
        let key = |k: &str| format!("protocol[{index}].{k}");
        let unit = TorqueUnit::from_name(raw.torque_unit.get_ref()).ok_or_else(|| {
            check.invalid(
                raw.torque_unit.span(),
                format!(
                    "{} = \"{}\" is not a readout unit: give one of {}",
                    key("torque_unit"),
                    raw.torque_unit.get_ref(),
                    TorqueUnit::names().join(", ")
                ),
            )
        })?;
        let points = |k: &str, v: &Spanned<Vec<f64>>, max: f64| -> Result<Vec<f64>, FixtureError> {
            let list = v.get_ref();
            super::list_within_limit(check, &key(k), v.span(), list.len())?;
            // Three of each: the fit of plateau, knee and no-load speed needs
            // two readings on each side of the knee, and a point may land on
            // the knee itself.
            let mut distinct = list.clone();
            distinct.sort_by(f64::total_cmp);
            distinct.dedup();
            if distinct.len() < 3
                || list
                    .iter()
                    .any(|p| !(p.is_finite() && *p > 0.0 && *p <= max))
            {
                return Err(check.invalid(
                    v.span(),
                    format!(
                        "{} needs at least 3 different points (the fit needs 2 on each side of the knee, and one may fall on it), each above 0 and at most {max}",
                        key(k)
                    ),
                ));
            }
            Ok(list.clone())
        };
        let speed_points_rpm = points("speed_points_rpm", &raw.speed_points_rpm, 100_000.0)?;
        let torque_points = points("torque_points", &raw.torque_points, 1e6)?;
        let settle = check.range(&key("settle_s"), &raw.settle_s, 0.0, false, 600.0)?;
        let interval = check.range(
            &key("reading_interval_s"),
            &raw.reading_interval_s,
            0.0,
            true,
            60.0,
        )?;
        let ramp = check.positive(&key("ramp_rate_rpm_s"), &raw.ramp_rate_rpm_s)?;
        let readings = *raw.readings_per_point.get_ref();
        // At most 1000: with the longest point lists that keeps a sweep's
        // readings (held in memory and journaled) near 128 000.
        if !(1..=1000).contains(&readings) {
            return Err(check.invalid(
                raw.readings_per_point.span(),
                format!(
                    "{} = {readings} is out of range: give 1 to 1000",
                    key("readings_per_point")
                ),
            ));
        }
        Ok(DynoSweep {
            name: raw.name.unwrap_or_else(|| "dyno-sweep".into()),
            unit,
            speed_points_rpm,
            torque_points,
            settle: Duration::from_secs_f64(settle),
            readings_per_point: readings as u32,
            reading_interval: Duration::from_secs_f64(interval),
            ramp_rate_rpm_s: ramp,
        })
    }

    /// Points in the order they are run: speed mode, then torque mode.
    pub fn points(&self) -> Vec<SweepPoint> {
        let speed = self.speed_points_rpm.iter().map(|&v| SweepPoint {
            mode: Mode::Speed,
            setpoint: v,
        });
        let torque = self.torque_points.iter().map(|&v| SweepPoint {
            mode: Mode::Torque,
            setpoint: v,
        });
        speed.chain(torque).collect()
    }
}

/// How a point is held.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Closed-loop speed control.
    Speed,
    /// Closed-loop torque control.
    Torque,
}

impl Mode {
    /// As written in the readings file.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Speed => "speed",
            Mode::Torque => "torque",
        }
    }
}

/// One point of the sweep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepPoint {
    /// How it is held.
    pub mode: Mode,
    /// rpm for speed mode, the readout unit for torque mode.
    pub setpoint: f64,
}

impl SweepPoint {
    /// "speed point 3 of 12 (1500 rpm)" and the like, for messages.
    pub fn describe(&self, index: usize, total: usize, unit: TorqueUnit) -> String {
        let value = match self.mode {
            Mode::Speed => format!("{} rpm", self.setpoint),
            Mode::Torque => format!("{} {}", self.setpoint, unit.name()),
        };
        format!(
            "{} point {} of {total} ({value})",
            self.mode.name(),
            index + 1
        )
    }
}

/// One reading of the sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepReading {
    /// Point number, from 0.
    pub point: usize,
    /// How the point was held.
    pub mode: Mode,
    /// Its set point (rpm, or the readout unit).
    pub setpoint: f64,
    /// Reading number at the point, from 0.
    pub reading: u32,
    /// Seconds since the sweep began.
    pub time_s: f64,
    /// Shaft speed, rpm.
    pub speed_rpm: f64,
    /// Torque, N·m.
    pub torque: f64,
    /// Direction.
    pub direction: Direction,
}

/// A sweep that stopped early.
#[derive(Debug, thiserror::Error)]
#[error("{point}: {source}")]
pub struct SweepError {
    /// Where it stopped.
    pub point: String,
    /// Why.
    #[source]
    pub source: DynoError,
}

/// Run `sweep` on `dyno`; every reading goes to `on_reading` as it is taken,
/// and `on_point` hears of each point as it starts. The brake is released at
/// the end and on every error.
pub async fn run<D: Dynamometer + Send>(
    dyno: &mut D,
    sweep: &DynoSweep,
    on_point: &mut (dyn FnMut(usize, usize, &str) + Send),
    on_reading: &mut (dyn FnMut(&SweepReading) + Send),
) -> Result<String, SweepError> {
    let start = tokio::time::Instant::now();
    let at_start = |source| SweepError {
        point: "before the first point".into(),
        source,
    };
    let identity = dyno.identify().await.map_err(at_start)?;
    dyno.set_torque_unit(sweep.unit).await.map_err(at_start)?;
    dyno.release().await.map_err(at_start)?;
    let points = sweep.points();
    let total = points.len();
    for (i, point) in points.iter().enumerate() {
        let name = point.describe(i, total, sweep.unit);
        on_point(i, total, &name);
        let result = take_point(dyno, sweep, i, point, start, on_reading).await;
        if let Err(source) = result {
            // Release whatever the error; an alarm reading already has.
            let _ = dyno.release().await;
            return Err(SweepError {
                point: name,
                source,
            });
        }
    }
    dyno.release().await.map_err(|source| SweepError {
        point: "after the last point".into(),
        source,
    })?;
    Ok(identity)
}

async fn take_point<D: Dynamometer + Send>(
    dyno: &mut D,
    sweep: &DynoSweep,
    index: usize,
    point: &SweepPoint,
    start: tokio::time::Instant,
    on_reading: &mut (dyn FnMut(&SweepReading) + Send),
) -> Result<(), DynoError> {
    match point.mode {
        Mode::Speed => dyno.speed_point(point.setpoint).await?,
        Mode::Torque => {
            dyno.torque_point(point.setpoint * sweep.unit.newton_metres())
                .await?
        }
    }
    tokio::time::sleep(sweep.settle).await;
    for reading in 0..sweep.readings_per_point {
        if reading > 0 {
            tokio::time::sleep(sweep.reading_interval).await;
        }
        let r = dyno.read().await?;
        on_reading(&SweepReading {
            point: index,
            mode: point.mode,
            setpoint: point.setpoint,
            reading,
            time_s: start.elapsed().as_secs_f64(),
            speed_rpm: r.speed_rpm,
            torque: r.torque,
            direction: r.direction,
        });
    }
    Ok(())
}
