//! A dyno sweep's results: the fitted piecewise-linear motor, written as a
//! motor file in the same format as `fixtures/motors/*.toml` (so
//! `rig model … --motor FILE` uses the measured motor), and the torque–speed
//! data of Fig. 5: each point's mean reading beside the fitted curve.

use crate::{Artifact, ReportError};
use rig_analysis::motor_fit::{MotorFit, fit_motor};
use rig_analysis::sweep::{Sweep, load_sweep};
use rig_campaign::store::write_atomic;
use std::fmt::Write;
use std::path::Path;

const RPM: f64 = std::f64::consts::PI / 30.0;

/// The motor file of a fit.
pub fn motor_toml(name: &str, fit: &MotorFit, sweep: &Sweep, source: &str, device: &str) -> String {
    let c = &fit.curve;
    let mut s = String::new();
    let _ = writeln!(s, "# Fitted by rig from a dynamometer sweep ({source}).");
    let _ = writeln!(
        s,
        "# The piecewise-linear model of the paper's Fig. 5: plateau, knee, no-load;"
    );
    let _ = writeln!(s, "# use it with `rig model ... --motor <this file>`.\n");
    let _ = writeln!(s, "name = {:?}\n", format!("{name} (fitted)"));
    let _ = writeln!(s, "[curve]");
    let _ = writeln!(s, "plateau_torque_mNm = {:.5}", c.plateau_torque * 1e3);
    let _ = writeln!(s, "knee_speed_rpm = {:.1}", c.knee_speed / RPM);
    let _ = writeln!(s, "no_load_speed_rpm = {:.1}\n", c.no_load_speed / RPM);
    let _ = writeln!(
        s,
        "# How the fit went: 95 % intervals are half-widths (Student's t)."
    );
    let _ = writeln!(s, "[fit]");
    let _ = writeln!(s, "source = {source:?}");
    let _ = writeln!(s, "device = {device:?}");
    let _ = writeln!(s, "readings = {}", sweep.readings);
    let _ = writeln!(s, "points = {}", fit.readings);
    let _ = writeln!(s, "residual_rms_mNm = {:.6}", fit.residual_rms * 1e3);
    let _ = writeln!(s, "plateau_torque_ci95_mNm = {:.6}", fit.ci95[0] * 1e3);
    let _ = writeln!(s, "knee_speed_ci95_rpm = {:.2}", fit.ci95[1] / RPM);
    let _ = writeln!(s, "no_load_speed_ci95_rpm = {:.2}", fit.ci95[2] / RPM);
    let _ = writeln!(s, "ramp_rate_rpm_s = {}", sweep.ramp_rate_rpm_s);
    s
}

/// The Fig. 5 data: measured points and the fitted curve at their speeds.
pub fn torque_speed_csv(fit: &MotorFit, sweep: &Sweep) -> String {
    let head: Vec<&str> = crate::tables::TORQUE_SPEED.iter().map(|c| c.0).collect();
    let mut s = head.join(",") + "\n";
    for (p, r) in sweep.points.iter().zip(&fit.residuals) {
        let fitted = fit.curve.torque(p.speed_rpm * RPM, 1.0);
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{}",
            p.point,
            p.mode,
            p.speed_rpm,
            p.torque * 1e3,
            p.torque_sd * 1e3,
            p.readings,
            fitted * 1e3,
            r * 1e3
        );
    }
    s
}

/// Fit protocol `protocol` of the run in `dir` and write its motor file and
/// Fig. 5 data.
pub fn write_fit(dir: &Path, protocol: &str, device: &str) -> Result<Vec<Artifact>, ReportError> {
    let readings = dir.join(rig_campaign::runner::readings_file(protocol));
    let sweep = load_sweep(&readings).map_err(|e| ReportError::File {
        path: readings.clone(),
        message: e.message,
    })?;
    let fit = fit_motor(&sweep.fit_points()).map_err(|e| ReportError::File {
        path: readings.clone(),
        message: e.to_string(),
    })?;
    let source = readings
        .strip_prefix(dir)
        .unwrap_or(&readings)
        .display()
        .to_string();
    let motor_path = dir.join(protocol).join("fitted-motor.toml");
    let data_path = dir.join(protocol).join("torque-speed.csv");
    let write = |path: &Path, text: String| {
        write_atomic(path, text.as_bytes()).map_err(|e| ReportError::File {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
    };
    write(
        &motor_path,
        motor_toml(protocol, &fit, &sweep, &source, device),
    )?;
    write(&data_path, torque_speed_csv(&fit, &sweep))?;
    let c = &fit.curve;
    Ok(vec![
        Artifact {
            path: motor_path,
            summary: format!(
                "fitted motor: plateau {:.4} ± {:.4} mN·m, knee {:.0} ± {:.0} rpm, no-load {:.0} ± {:.0} rpm (95 %), residual rms {:.4} mN·m",
                c.plateau_torque * 1e3,
                fit.ci95[0] * 1e3,
                c.knee_speed / RPM,
                fit.ci95[1] / RPM,
                c.no_load_speed / RPM,
                fit.ci95[2] / RPM,
                fit.residual_rms * 1e3
            ),
        },
        Artifact {
            path: data_path,
            summary: format!(
                "torque-speed data (Fig. 5): {} points and the fitted curve",
                sweep.points.len()
            ),
        },
    ])
}
