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

use crate::path::{Pose, turn_metrics};
use rig_campaign::protocols::{
    Evaluator, GYRO_DEADBAND_DEG, Measure, RobotTrial, TrialResult, TurnMethod,
};
use rig_model::RobotParams;
use rig_wire::tracker::TrackFrame;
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

/// The firmware's control period, s (its loops run at 1 kHz): a sample
/// stamped `t` shows the command that acted over the tick `(t − 1 ms, t]`.
const CONTROL_PERIOD_S: f64 = 1e-3;

/// Time the command starts to hold past `threshold` (% effort, sign given).
///
/// The first sample that shows it, stamped `t_i`, says the command acted
/// over the tick ending at `t_i` at the latest; the sample before, `t_{i−1}`,
/// that it had not yet. So it started somewhere in `[t_{i−1}, t_i − 1 ms]`,
/// and the middle of that is the estimate with no bias.
fn onset(times: &[f64], command: &[f64], threshold: f64) -> Option<f64> {
    let i = onset_index(command, threshold)?;
    if i == 0 {
        return Some(times[0] - CONTROL_PERIOD_S);
    }
    Some(0.5 * (times[i - 1] + times[i] - CONTROL_PERIOD_S))
}

/// The earliest and latest the command can have started, as [`onset`]
/// reasons: `[t_{i−1}, t_i − 1 ms]` (one control tick before the first
/// sample when that shows it already).
fn onset_bracket(times: &[f64], command: &[f64], threshold: f64) -> Option<(f64, f64)> {
    let i = onset_index(command, threshold)?;
    if i == 0 {
        let t = times[0] - CONTROL_PERIOD_S;
        return Some((t, t));
    }
    Some((times[i - 1], times[i] - CONTROL_PERIOD_S))
}

/// The first sample from which the command holds past `threshold` (two in a
/// row: one is not a held effort).
fn onset_index(command: &[f64], threshold: f64) -> Option<usize> {
    let past = |v: f64| {
        if threshold < 0.0 {
            v <= threshold
        } else {
            v >= threshold
        }
    };
    (0..command.len().saturating_sub(1)).find(|&i| past(command[i]) && past(command[i + 1]))
}

/// The lag of a free-fall flick that started at `start` (`crate::lag`):
/// the fitted lag from `start`, and the earliest and latest it can be given
/// where in its sample interval the command began, s. `None` when the
/// telemetry has no yaw rate or the fit fails.
fn flick_lag(
    layout: &Layout,
    samples: &[Sample],
    times: &[f64],
    tail: &[f64],
    command: &[f64],
    start: f64,
    params: &RobotParams,
) -> Option<(f64, f64, f64)> {
    let rate = series(layout, samples, "gyroZ").ok()?;
    // The encoder reads φ − θ = −ψ.
    let psi = -at(times, tail, start)?.to_radians();
    let response = crate::lag::free_fall_response(params, psi, 0.15);
    let fit = crate::lag::fit_lag(times, &rate, start, &response).ok()?;
    let torque = start + fit.lag_s;
    let margin = crate::lag::fit_margin(&fit);
    let (earliest, latest) = onset_bracket(times, command, -50.0)?;
    Some((
        fit.lag_s,
        torque - latest - margin,
        torque - earliest + margin,
    ))
}

/// When a gyro turn of `command` degrees got where: the first time it came
/// within the deadband (`reach_time_s`), the first time it passed half the
/// command (`half_time_s`), the time of its largest turn inside the
/// control window (`peak_time_s`), and the first time from that peak on
/// that it was inside the deadband (`done_time_s`: the overshoot
/// corrected), each from the actuation's start `start`,
/// interpolated between samples. A turn that never got there has no entry.
fn turn_timing(
    times: &[f64],
    yaw: &[f64],
    start: f64,
    window: f64,
    y0: f64,
    command: f64,
) -> Vec<(String, f64)> {
    let inside: Vec<(f64, f64)> = times
        .iter()
        .zip(yaw)
        .filter(|(t, _)| **t >= start && **t <= start + window)
        .map(|(t, y)| (*t - start, (*y - y0) * command.signum()))
        .collect();
    let first_past = |level: f64| {
        let mut last = (0.0, 0.0);
        for &(t, turned) in &inside {
            if turned >= level {
                let f = if turned > last.1 {
                    (level - last.1) / (turned - last.1)
                } else {
                    1.0
                };
                return Some(last.0 + f.clamp(0.0, 1.0) * (t - last.0));
            }
            last = (t, turned);
        }
        None
    };
    let mut out = Vec::new();
    if let Some(t) = first_past(command.abs() - GYRO_DEADBAND_DEG) {
        out.push(("reach_time_s".into(), t));
    }
    if let Some(t) = first_past(command.abs() / 2.0) {
        out.push(("half_time_s".into(), t));
    }
    let peak = inside
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.1.total_cmp(&b.1.1));
    if let Some((i, &(t, turned))) = peak {
        out.push(("peak_time_s".into(), t));
        // Done (Fig. 16 d): back inside the deadband after the overshoot;
        // a peak already inside it needs no correcting.
        let (low, high) = (
            command.abs() - GYRO_DEADBAND_DEG,
            command.abs() + GYRO_DEADBAND_DEG,
        );
        if turned >= low {
            let done = if turned <= high {
                Some(t)
            } else {
                inside[i..].windows(2).find_map(|w| {
                    let ((t0, y0), (t1, y1)) = (w[0], w[1]);
                    (y1 <= high).then(|| t0 + (y0 - high) / (y0 - y1) * (t1 - t0))
                })
            };
            if let Some(t) = done {
                out.push(("done_time_s".into(), t));
            }
        }
    }
    out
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
                    let mut extra = vec![
                        ("turned_deg".into(), turned),
                        ("actuation_start_s".into(), start - times[0]),
                    ];
                    // In the air nothing but the tail moves the body: the
                    // rate's rise dates the torque (IV-A's lag).
                    if trial.airborne
                        && let Some((lag, low, high)) =
                            flick_lag(layout, samples, &times, &tail, &command, start, params)
                    {
                        extra.push(("lag_ms".into(), lag * 1e3));
                        extra.push(("lag_low_ms".into(), low * 1e3));
                        extra.push(("lag_high_ms".into(), high * 1e3));
                    }
                    return Ok(TrialResult {
                        value: turned / w,
                        unit: "deg/s".into(),
                        hit_stop: None,
                        extra,
                    });
                }
                let stop = -params.tail.stop_max.to_degrees();
                let lowest = times
                    .iter()
                    .zip(&tail)
                    // Only the control window counts: what the tail does
                    // after the firmware lets go is no part of the turn.
                    .filter(|(t, _)| **t >= start && **t <= start + w)
                    .map(|(_, a)| *a)
                    .fold(f64::INFINITY, f64::min);
                let command_deg = trial.condition.command_deg.unwrap_or(0.0);
                let mut extra = vec![
                    ("turned_deg".into(), turned),
                    ("lowest_tail_deg".into(), lowest),
                ];
                extra.extend(turn_timing(&times, &yaw, start, w, y0, command_deg));
                Ok(TrialResult {
                    value: turned - command_deg,
                    unit: "deg".into(),
                    hit_stop: Some(lowest <= stop + 1.5),
                    extra,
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
            Measure::TurnPath => Err("a turn-path trial is measured from its track".into()),
        }
    }

    /// A turn-path trial: the turn's command found in the telemetry (the
    /// tail's full effort, or for the legs the leg queue's start plus its
    /// straight run), then the path metrics of [`crate::path`] on the track.
    /// A track without headings takes the gyro's (`yawAngle`) at each frame.
    fn evaluate_path(
        &self,
        trial: &RobotTrial,
        layout: &Layout,
        samples: &[Sample],
        params: &RobotParams,
        track: &[TrackFrame],
    ) -> Result<TrialResult, String> {
        if samples.len() < 4 {
            return Err(format!("only {} telemetry samples", samples.len()));
        }
        let times = series(layout, samples, &layout.fields[layout.time_field].name)?;
        let yaw = series(layout, samples, "yawAngle")?;
        let command_at = match trial.condition.method {
            Some(TurnMethod::Legs) => {
                let input = series(layout, samples, "inputL")?;
                let lead = trial
                    .moves
                    .first()
                    .map_or(0.0, |m| f64::from(m.duration_ms) * 1e-3);
                let started = input
                    .iter()
                    .position(|v| *v > 0.0)
                    .ok_or("the telemetry shows the legs never started (inputL stays 0)")?;
                times[started] + lead
            }
            _ => {
                let command = series(layout, samples, "tailCmd")?;
                onset(&times, &command, -50.0).ok_or(
                    "the telemetry shows no tail actuation (tailCmd never held at -50 % or below)",
                )?
            }
        };
        // Telemetry time from its first sample, which the firmware takes one
        // tick after the recording starts: the track's time from the sync.
        let to_track = |t: f64| t - times[0] + CONTROL_PERIOD_S;
        let yaw0 = yaw[0];
        let poses: Vec<Pose> = track
            .iter()
            .map(|f| {
                let heading = f.heading_deg.or_else(|| {
                    at(&times, &yaw, f.t + times[0] - CONTROL_PERIOD_S).map(|y| y - yaw0)
                });
                heading.map(|h| Pose {
                    t: f.t,
                    x: f.x,
                    y: f.y,
                    heading_deg: h,
                })
            })
            .collect::<Option<Vec<_>>>()
            .ok_or("a track frame has no heading and the telemetry none at its time")?;
        let target = trial.condition.command_deg.unwrap_or(90.0);
        // The straight run after the turn ends where the plan's queues do:
        // the trial's duration after its lead.
        let lead = match trial.condition.method {
            Some(TurnMethod::Legs) => trial.moves.first().map(|m| m.duration_ms),
            _ => trial.tail.first().map(|t| t.duration_ms),
        }
        .map_or(0.0, |ms| f64::from(ms) * 1e-3);
        let end = to_track(command_at) + trial.duration.as_secs_f64() - lead;
        let m = turn_metrics(&poses, to_track(command_at), end, target, 0.2)
            .map_err(|e| format!("the track: {e}"))?;
        let body_length = 2.0 * params.body_half_length;
        let mut extra = vec![
            ("turn_deg".to_string(), m.turn_deg),
            ("heading_error_deg".to_string(), m.heading_error_deg),
            ("speed_before_m_s".to_string(), m.speed_before),
            ("speed_during_m_s".to_string(), m.speed_during),
            ("speed_after_m_s".to_string(), m.speed_after),
            ("slowdown_pct".to_string(), m.slowdown_pct()),
            ("path_length_m".to_string(), m.path_length_m),
            (
                "body_lengths_per_s".to_string(),
                m.speed_before / body_length,
            ),
            (
                "turn_start_s".to_string(),
                m.turn_span_s.0 - to_track(command_at),
            ),
            ("command_s".to_string(), to_track(command_at)),
        ];
        if m.radius_m.is_finite() {
            extra.push(("radius_cm".to_string(), m.radius_m * 100.0));
            extra.push((
                "radius_body_lengths".to_string(),
                m.radius_body_lengths(body_length),
            ));
        }
        Ok(TrialResult {
            value: m.turn_time_s,
            unit: "s".into(),
            hit_stop: None,
            extra,
        })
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
        assert!((onset(&times, &cmd, -50.0).unwrap() - 0.2495).abs() < 1e-12);
    }

    /// The first flick-onset estimate took the first sample at full effort
    /// less half a sample period and landed late by about half a control
    /// tick on average, and by up to a whole sample: every flick rate was
    /// measured over a window that missed the slow start.
    #[test]
    fn flick_onset_is_unbiased_over_every_phase_of_the_sampling() {
        // The firmware: 1 kHz ticks, a sample every 1000/150 ms stamped with
        // its tick; a command that starts acting at the start of tick k
        // (time k − 1 ms) shows in the first sample stamped k or later.
        let mut errors = Vec::new();
        for k in 200..207u32 {
            let mut times = Vec::new();
            let mut command = Vec::new();
            let mut phase = 1000u32;
            for tick in 1..400u32 {
                phase += 150;
                if phase >= 1000 {
                    phase -= 1000;
                    times.push(f64::from(tick) * 1e-3);
                    command.push(if tick >= k { -100.0 } else { 0.0 });
                }
            }
            let truth = f64::from(k - 1) * 1e-3;
            errors.push(onset(&times, &command, -50.0).unwrap() - truth);
        }
        let mean = errors.iter().sum::<f64>() / errors.len() as f64;
        assert!(mean.abs() < 0.3e-3, "mean bias {mean} s: {errors:?}");
        assert!(
            errors.iter().all(|e| e.abs() <= 3.5e-3),
            "within half the longest gap between samples: {errors:?}"
        );
    }
}

#[cfg(test)]
mod window_tests {
    use super::*;
    use rig_campaign::protocols::Condition;
    use std::path::Path;

    fn robot() -> RobotParams {
        let path =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/robots/taylroach.toml");
        rig_campaign::load_robot(&path, None).unwrap().params
    }

    /// A 60° turn's telemetry: gyro control from 0.3 s for 0.33 s, the tail
    /// swinging down from 125° at 800 °/s until it reaches `lowest`, then
    /// held; the body turning 60° over the window.
    fn turn(lowest: f64) -> (Layout, Vec<Sample>) {
        let layout = Layout::builtin("taylroach-v1").unwrap();
        let samples = (0..225)
            .map(|i| {
                let t = f64::from(i) / 150.0;
                let mut values = vec![0.0; layout.fields.len()];
                let mut set = |name: &str, v: f64| values[layout.position(name).unwrap()] = v;
                let since = (t - 0.3).max(0.0);
                set("timestamp", t);
                set(
                    "tailCmd",
                    if (0.3..0.63).contains(&t) {
                        -100.0
                    } else {
                        0.0
                    },
                );
                set("tailAngle", (125.0 - 800.0 * since).max(lowest));
                set("yawAngle", (since / 0.33).min(1.0) * 60.0);
                Sample { values }
            })
            .collect();
        (layout, samples)
    }

    fn trial() -> RobotTrial {
        RobotTrial {
            index: 0,
            condition: Condition {
                leg_hz: Some(10.0),
                command_deg: Some(60.0),
                repeat: 0,
                method: None,
            },
            airborne: false,
            reset_tail: None,
            moves: Vec::new(),
            tail: Vec::new(),
            samples: 225,
            duration: std::time::Duration::from_millis(1500),
            measure: Measure::TurnError,
            window_s: 0.33,
        }
    }

    /// The first stop-hit detector looked 50 ms past the 0.33 s control
    /// window, and counted a tail that coasted to its stop after the
    /// firmware let go as a turn that ran out of range.
    #[test]
    fn a_stop_reached_after_the_control_window_is_not_a_hit() {
        let p = robot();
        let stop = -p.tail.stop_max.to_degrees();
        // The tail passes 125 − 800 × 0.33 = −139 only after the window
        // when it is allowed that far; held at `stop` it gets there at
        // (125 − stop) / 800 s after the start.
        let reach = (125.0 - stop) / 800.0;
        assert!(reach < 0.33, "this tail reaches the stop inside the window");
        let (layout, inside) = turn(stop);
        let r = PaperTrials
            .evaluate(&trial(), &layout, &inside, &p)
            .unwrap();
        assert_eq!(r.hit_stop, Some(true));
        // A tail that stops 10° short inside the window and only creeps to
        // the stop afterwards.
        let (layout, mut late) = turn(stop + 10.0);
        for s in late.iter_mut() {
            let t = s.values[layout.position("timestamp").unwrap()];
            if t > 0.3 + 0.33 + 0.01 {
                s.values[layout.position("tailAngle").unwrap()] = stop;
            }
        }
        let r = PaperTrials.evaluate(&trial(), &layout, &late, &p).unwrap();
        assert_eq!(r.hit_stop, Some(false));
    }

    #[test]
    fn a_turn_is_done_when_it_is_back_inside_the_deadband_after_its_peak() {
        // 0 → 100° by 0.2 s, back to 90° by 0.3 s, sampled at 150 Hz from
        // the command: the overshoot is corrected when it falls through
        // 95°, at 0.25 s.
        let times: Vec<f64> = (0..=50).map(|i| f64::from(i) / 150.0).collect();
        let profile = |peak: f64| -> Vec<f64> {
            times
                .iter()
                .map(|&t| {
                    if t <= 0.2 {
                        peak * t / 0.2
                    } else {
                        peak - (peak - 90.0) * ((t - 0.2) / 0.1).min(1.0)
                    }
                })
                .collect()
        };
        let get = |yaw: &[f64], k: &str| {
            turn_timing(&times, yaw, 0.0, 0.33, 0.0, 90.0)
                .into_iter()
                .find(|e| e.0 == k)
                .map(|e| e.1)
        };
        let over = profile(100.0);
        let peak = get(&over, "peak_time_s").unwrap();
        assert!((peak - 0.2).abs() < 0.004, "{peak}");
        let done = get(&over, "done_time_s").unwrap();
        assert!((done - 0.25).abs() < 1e-9, "{done}");
        // A peak inside the deadband needs no correcting: done at the peak.
        let inside = profile(93.0);
        assert_eq!(get(&inside, "done_time_s"), get(&inside, "peak_time_s"));
        // A turn that never got within the deadband is never done.
        let short: Vec<f64> = times.iter().map(|t| 80.0 * (t / 0.2).min(1.0)).collect();
        assert_eq!(get(&short, "done_time_s"), None);
        // Mirrored, a −90° turn times the same.
        let mirrored: Vec<f64> = over.iter().map(|y| -y).collect();
        let back = turn_timing(&times, &mirrored, 0.0, 0.33, 0.0, -90.0);
        assert!(
            back.iter()
                .any(|e| e.0 == "done_time_s" && (e.1 - 0.25).abs() < 1e-9)
        );
    }

    #[test]
    fn turn_timings_are_measured_from_the_start_of_control() {
        let p = robot();
        let (layout, samples) = turn(-100.0);
        let r = PaperTrials
            .evaluate(&trial(), &layout, &samples, &p)
            .unwrap();
        let get = |k: &str| r.extra.iter().find(|e| e.0 == k).map(|e| e.1);
        // 60° over 0.33 s, linear: half at 0.165 s, within 5° at 0.3025 s,
        // give or take the onset's half-sample uncertainty (3.3 ms; here the
        // turn starts on a sample, so the onset lands 3.8 ms early).
        assert!((get("half_time_s").unwrap() - 0.165).abs() < 0.005, "{r:?}");
        assert!(
            (get("reach_time_s").unwrap() - 0.3025).abs() < 0.005,
            "{r:?}"
        );
        assert!(r.value.abs() < 1.0, "{r:?}");
    }
}
