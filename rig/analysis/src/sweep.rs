//! A dynamometer sweep as the run store keeps it (`<protocol>/dyno-readings.csv`),
//! reduced to one steady-state point per set point: the input of the motor
//! fit, and the dots of the Fig. 5 plot.

use crate::motor_fit::TorqueSpeedPoint;
use std::path::Path;

/// One set point's readings, averaged.
#[derive(Debug, Clone, PartialEq)]
pub struct PointMean {
    /// Point number in the sweep.
    pub point: usize,
    /// "speed" or "torque".
    pub mode: String,
    /// Mean speed, rpm.
    pub speed_rpm: f64,
    /// Mean torque, N·m.
    pub torque: f64,
    /// Standard deviation of the torque readings, N·m.
    pub torque_sd: f64,
    /// Readings averaged.
    pub readings: usize,
}

/// A sweep read back from a run.
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    /// Every point, in sweep order.
    pub points: Vec<PointMean>,
    /// Readings in all.
    pub readings: usize,
    /// The controller's ramp rate recorded with the data, rpm/s.
    pub ramp_rate_rpm_s: f64,
}

impl Sweep {
    /// The points as fit input (rad/s, N·m).
    pub fn fit_points(&self) -> Vec<TorqueSpeedPoint> {
        self.points
            .iter()
            .map(|p| TorqueSpeedPoint {
                speed: p.speed_rpm * std::f64::consts::PI / 30.0,
                torque: p.torque,
            })
            .collect()
    }
}

/// A readings file that cannot be read.
#[derive(Debug, thiserror::Error)]
#[error("{}: {message}", path.display())]
pub struct SweepFileError {
    /// The file.
    pub path: std::path::PathBuf,
    /// What is wrong.
    pub message: String,
}

/// Read a sweep's readings file and average each point.
pub fn load_sweep(path: &Path) -> Result<Sweep, SweepFileError> {
    let err = |message: String| SweepFileError {
        path: path.to_path_buf(),
        message,
    };
    let mut reader = csv::Reader::from_path(path).map_err(|e| err(e.to_string()))?;
    let headers = reader.headers().map_err(|e| err(e.to_string()))?.clone();
    let column = |name: &str| {
        headers
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| err(format!("no column {name:?}")))
    };
    let (c_point, c_mode, c_speed, c_torque, c_ramp) = (
        column("point")?,
        column("mode")?,
        column("speed_rpm")?,
        column("torque_n_m")?,
        column("ramp_rate_rpm_s")?,
    );
    let mut rows: Vec<(usize, String, f64, f64)> = Vec::new();
    let mut ramp = 0.0;
    for (line, record) in reader.records().enumerate() {
        let record = record.map_err(|e| err(e.to_string()))?;
        let num = |c: usize| -> Result<f64, SweepFileError> {
            record
                .get(c)
                .and_then(|v| v.parse::<f64>().ok())
                .ok_or_else(|| {
                    err(format!(
                        "row {}: column {} is not a number",
                        line + 2,
                        headers.get(c).unwrap_or("?")
                    ))
                })
        };
        rows.push((
            num(c_point)? as usize,
            record.get(c_mode).unwrap_or("").to_string(),
            num(c_speed)?,
            num(c_torque)?,
        ));
        ramp = num(c_ramp)?;
    }
    let mut points: Vec<PointMean> = Vec::new();
    for (point, mode, _, _) in &rows {
        if points.iter().any(|p| p.point == *point) {
            continue;
        }
        let at: Vec<&(usize, String, f64, f64)> = rows.iter().filter(|r| r.0 == *point).collect();
        let n = at.len() as f64;
        let speed = at.iter().map(|r| r.2).sum::<f64>() / n;
        let torque = at.iter().map(|r| r.3).sum::<f64>() / n;
        let sd = if at.len() > 1 {
            (at.iter().map(|r| (r.3 - torque).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
        } else {
            0.0
        };
        points.push(PointMean {
            point: *point,
            mode: mode.clone(),
            speed_rpm: speed,
            torque,
            torque_sd: sd,
            readings: at.len(),
        });
    }
    Ok(Sweep {
        points,
        readings: rows.len(),
        ramp_rate_rpm_s: ramp,
    })
}
