//! What a trial's telemetry measures, in the telemetry's own units: the mean
//! body yaw rate over the tail's actuation (open loop, free fall), the
//! heading error at the end of gyro control and whether the tail hit its
//! stop (closed loop), the 5 % settling time and steady-state error of a tail
//! step. The campaign runner calls this as its [`Evaluator`].
//!
//! The actuation is found in the data, as a researcher would find it: the
//! first sample from which the tail command stays at full negative effort
//! (or, for a step, jumps towards the target). Yaw comes from the firmware's
//! forward-Euler integral of the gyro (`yawAngle`), interpolated in time.

use rig_campaign::protocols::{Evaluator, Measure, RobotTrial, TrialResult};
use rig_model::RobotParams;
use rig_wire::{Layout, Sample};

/// The evaluator of the paper's trials.
pub struct PaperTrials;

/// The named field of every sample, or an error naming it.
fn series(layout: &Layout, samples: &[Sample], name: &str) -> Result<Vec<f64>, String> {
    let i = layout
        .position(name)
        .ok_or_else(|| format!("telemetry layout {} has no field {name}", layout.name))?;
    Ok(samples.iter().map(|s| s.values[i]).collect())
}

/// Linear interpolation of `values` over `times` at `t`.
fn at(times: &[f64], values: &[f64], t: f64) -> Option<f64> {
    let i = times.windows(2).position(|w| w[0] <= t && t <= w[1])?;
    let (t0, t1) = (times[i], times[i + 1]);
    let f = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
    Some(values[i] + f * (values[i + 1] - values[i]))
}

/// Time the command starts to hold past `threshold` (% effort, sign given),
/// half a sample before the first sample that shows it.
fn onset(times: &[f64], command: &[f64], threshold: f64) -> Option<f64> {
    let past = |v: f64| {
        if threshold < 0.0 {
            v <= threshold
        } else {
            v >= threshold
        }
    };
    let i =
        (0..command.len().saturating_sub(1)).find(|&i| past(command[i]) && past(command[i + 1]))?;
    let half = if i > 0 {
        0.5 * (times[i] - times[i - 1])
    } else {
        0.0
    };
    Some(times[i] - half)
}

impl Evaluator for PaperTrials {
    fn evaluate(
        &self,
        trial: &RobotTrial,
        layout: &Layout,
        samples: &[Sample],
        params: &RobotParams,
    ) -> Result<TrialResult, String> {
        if samples.len() < 4 {
            return Err(format!("only {} telemetry samples", samples.len()));
        }
        let times = series(layout, samples, &layout.fields[layout.time_field].name)?;
        let command = series(layout, samples, "tailCmd")?;
        let yaw = series(layout, samples, "yawAngle")?;
        let tail = series(layout, samples, "tailAngle")?;
        let w = trial.window_s;
        match trial.measure {
            Measure::ActuationYawRate | Measure::TurnError => {
                let start = onset(&times, &command, -50.0)
                    .ok_or("the telemetry shows no full tail effort (tailCmd never held at -50 % or below)")?;
                let (y0, y1) = match (at(&times, &yaw, start), at(&times, &yaw, start + w)) {
                    (Some(a), Some(b)) => (a, b),
                    _ => {
                        return Err(format!(
                            "the telemetry ends before the {w} s window after the actuation"
                        ));
                    }
                };
                let turned = y1 - y0;
                if trial.measure == Measure::ActuationYawRate {
                    return Ok(TrialResult {
                        value: turned / w,
                        unit: "deg/s".into(),
                        hit_stop: None,
                        extra: vec![
                            ("turned_deg".into(), turned),
                            ("actuation_start_s".into(), start - times[0]),
                        ],
                    });
                }
                let stop = -params.tail.stop_max.to_degrees();
                let lowest = times
                    .iter()
                    .zip(&tail)
                    .filter(|(t, _)| **t >= start && **t <= start + w + 0.05)
                    .map(|(_, a)| *a)
                    .fold(f64::INFINITY, f64::min);
                let command_deg = trial.condition.command_deg.unwrap_or(0.0);
                Ok(TrialResult {
                    value: turned - command_deg,
                    unit: "deg".into(),
                    hit_stop: Some(lowest <= stop + 1.5),
                    extra: vec![
                        ("turned_deg".into(), turned),
                        ("lowest_tail_deg".into(), lowest),
                    ],
                })
            }
            Measure::TailStep => {
                let from = trial.reset_tail.map_or(0.0, |(a, _)| a);
                let step = trial.condition.command_deg.unwrap_or(90.0);
                let target = from + step;
                // The tail rests at `from` first, with next to no command; the
                // step starts where the command first moves towards the target.
                let start = command
                    .iter()
                    .position(|c| c * step.signum() >= 10.0)
                    .map(|i| {
                        if i > 0 {
                            0.5 * (times[i] + times[i - 1])
                        } else {
                            times[0]
                        }
                    })
                    .ok_or(
                        "the telemetry shows no tail step (tailCmd never moved towards the target)",
                    )?;
                let band = 0.05 * step.abs();
                // Only the hold counts: after it the loop lets go.
                let end = (start + w).min(times[times.len() - 1]);
                let last_out = times
                    .iter()
                    .zip(&tail)
                    .filter(|(t, a)| **t >= start && **t <= end && (**a - target).abs() > band)
                    .map(|(t, _)| *t)
                    .fold(start, f64::max);
                let tail_end: Vec<f64> = times
                    .iter()
                    .zip(&tail)
                    .filter(|(t, _)| **t >= end - 0.3 && **t <= end)
                    .map(|(_, a)| *a)
                    .collect();
                let steady = tail_end.iter().sum::<f64>() / tail_end.len() as f64;
                Ok(TrialResult {
                    value: last_out - start,
                    unit: "s".into(),
                    hit_stop: None,
                    extra: vec![("steady_state_error_deg".into(), (steady - target).abs())],
                })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolation_and_onset() {
        let t = [0.0, 0.1, 0.2, 0.3];
        assert_eq!(at(&t, &[0.0, 10.0, 20.0, 30.0], 0.15), Some(15.0));
        assert_eq!(at(&t, &[0.0; 4], 0.5), None);
        let cmd = [0.0, -100.0, 0.0, -100.0, -100.0];
        let times = [0.0, 0.1, 0.2, 0.3, 0.4];
        // A single sample is not a held effort; two in a row are.
        assert!((onset(&times, &cmd, -50.0).unwrap() - 0.25).abs() < 1e-12);
    }
}
