//! The robot protocols inside a run: a battery of trials (free fall, tail
//! step, open- and closed-loop turns) and the slope-friction bisections, each
//! trial on its own connection (a fresh twin per trial on the emulated
//! station, so a trial's randomness is its own whenever it runs), its
//! telemetry file and its result journaled in the trials' order (run one at
//! a time, or several at once by `parallel` on the emulated station), and the
//! robot stopped on any interruption. A trial whose link fails is stopped,
//! journaled as a failed attempt and run again, as the station's retry
//! policy allows; it is journaled done once. Called by `runner`.

use crate::parallel::{TrialEnv, TrialSink, each_trial};
use crate::protocols::batteries::Battery;
use crate::protocols::slope::SlopeFriction;
use crate::protocols::{Measure, RobotTrial};
use crate::record::{
    Device, Event, Interrupted, ProtocolDone, ReadbackStats, SlopeStep, TrialAttemptFailed,
    TrialDone,
};
use crate::runner::{Context, ProtocolResult, RunError, cancelled, trial_failed};
use crate::trials::{
    Bench, TrialError, TrialRobot, robot_trial, slope_trial, telemetry_csv, trial_seed,
};
use rig_devices::{Robot, RobotError};

impl Context<'_, '_> {
    /// Record the robot's identification once per process, for provenance.
    /// It runs on a connection of its own, so no trial's exchanges (and on
    /// the twin, no trial's randomness) depend on whether it ran first.
    async fn identify(&mut self, protocol: &str) -> Result<(), RunError> {
        if self.identified {
            return Ok(());
        }
        // A link that loses the answer is given the trials' retry policy.
        let policy = self.trial_env().retry_policy();
        let mut attempt = 1;
        let (address, id) = loop {
            match self.bench.identify(attempt).await? {
                Ok(found) => break found,
                Err(RobotError::NotConfirmed { .. }) if attempt < policy.attempts => {
                    tokio::time::sleep(policy.wait_after(attempt)).await;
                    attempt += 1;
                }
                Err(e) => {
                    return Err(trial_failed(
                        protocol,
                        "identifying the robot",
                        format!("{e} (attempt {attempt} of {})", policy.attempts),
                        self.dir(),
                    ));
                }
            }
        };
        self.identified = true;
        self.record(Event::Device(Device {
            role: "robot".into(),
            address: Some(address),
            id,
        }))
    }

    fn finish(&mut self, protocol: &str, kind: &str, steps: usize) -> Result<(), RunError> {
        self.record(Event::ProtocolDone(ProtocolDone {
            protocol: protocol.into(),
            kind: kind.into(),
            steps,
            device: None,
            file: None,
            readings: None,
        }))?;
        self.observer.protocol_finished(protocol, true);
        Ok(())
    }
}

/// Stop the robot after an interruption and say what happened.
async fn interrupted(
    env: &TrialEnv<'_>,
    sink: &mut dyn TrialSink,
    robot: &mut TrialRobot,
    during: String,
) -> RunError {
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
    let _ = sink.record(Event::Interrupted(Interrupted {
        during: during.clone(),
        robot_stopped: Some(stopped.is_ok()),
        motors_off,
        brake_released: None,
    }));
    RunError::Interrupted {
        during,
        safety,
        dir: env.dir.clone(),
    }
}

/// Attempt `at.attempt` of a trial failed with `error`: stop the robot
/// and, for a failure of the link (a command never confirmed, samples
/// that never came, telemetry that missed the actuation after resends)
/// with attempts left, journal it (with the attempt's telemetry `file`,
/// if kept) and wait out the backoff (`Ok`: go again). Anything else (a
/// broken stream, a bad argument, the operator) fails the run at once.
async fn attempt_failed(
    env: &TrialEnv<'_>,
    sink: &mut dyn TrialSink,
    robot: &mut TrialRobot,
    at: &Attempt<'_>,
    error: TrialError,
    file: Option<String>,
) -> Result<(), RunError> {
    let stopped = robot.robot.stop().await.is_ok();
    let policy = env.retry_policy();
    let link_failed = matches!(
        error,
        TrialError::Robot(RobotError::NotConfirmed { .. } | RobotError::MissingSamples { .. })
            | TrialError::LateActuation { .. }
    );
    if !link_failed {
        return Err(trial_failed(at.protocol, at.what, error, env.dir.clone()));
    }
    let last = at.attempt >= policy.attempts;
    let wait = policy.wait_after(at.attempt);
    sink.record(Event::TrialAttemptFailed(TrialAttemptFailed {
        protocol: at.protocol.into(),
        trial: at.trial,
        attempt: at.attempt,
        attempts: policy.attempts,
        error: error.to_string(),
        robot_stopped: stopped,
        retry_after_s: (!last).then_some(wait.as_secs_f64()),
        file,
    }))?;
    if last {
        let stop = if stopped {
            "the robot is stopped"
        } else {
            "the stop was NOT confirmed: switch the robot off by hand"
        };
        return Err(trial_failed(
            at.protocol,
            at.what,
            format!(
                "{error} (attempt {} of {}; {stop})",
                at.attempt, policy.attempts
            ),
            env.dir.clone(),
        ));
    }
    sink.step(
        at.protocol,
        at.trial,
        0,
        &format!(
            "{}: attempt {} failed ({error}); again in {wait:?}",
            at.what, at.attempt
        ),
    );
    let mut cancel = env.cancel.clone();
    tokio::select! {
        biased;
        _ = cancelled(&mut cancel) => {
            let during = format!("{} {} (waiting to try again)", at.protocol, at.what);
            Err(interrupted(env, sink, robot, during).await)
        }
        _ = tokio::time::sleep(wait) => Ok(()),
    }
}

/// How the trial's read-back went, for its journal entry.
fn readback_stats(robot: &TrialRobot) -> Option<ReadbackStats> {
    let r = robot.robot.last_readback()?;
    Some(ReadbackStats {
        requests: r.requests,
        delivered: r.delivered,
        packets: r.packets,
        discarded: r.out_of_range + r.implausible,
        conflicting: r.conflicting,
        damaged_frames: r.damaged_frames,
        skipped_bytes: r.skipped_bytes,
        confirmed_by_copies: r.confirmed_by_copies,
        bytes: r.bytes,
        seconds: r.elapsed.as_secs_f64(),
        line_fill: robot.robot.link().line_baud.map(|b| r.line_fill(b)),
    })
}

/// Which attempt at which trial, for [`Context::attempt_failed`].
/// Journal what a person was asked during an attempt (protocol, trial,
/// attempt), and their answers, before the attempt's own outcome. After an
/// attempt that did not end well (a failure, a cancel) the robot is sent
/// its stop first: nothing is written while it may still run.
async fn journal_answers(
    sink: &mut dyn TrialSink,
    robot: &mut TrialRobot,
    (protocol, trial, attempt): (&str, usize, u32),
    hands: &mut crate::trials::Hands,
    ended_well: bool,
) -> Result<(), RunError> {
    let answers = hands.take_answers();
    if answers.is_empty() {
        return Ok(());
    }
    if !ended_well {
        let _ = robot.robot.stop().await;
    }
    for mut answered in answers {
        answered.protocol = protocol.to_string();
        answered.trial = trial;
        answered.attempt = attempt;
        sink.record(Event::OperatorAnswered(answered))?;
    }
    Ok(())
}

struct Attempt<'a> {
    protocol: &'a str,
    trial: usize,
    attempt: u32,
    what: &'a str,
}

fn describe_trial(trial: &RobotTrial, total: usize) -> String {
    let mut parts = vec![format!("trial {} of {total}", trial.index + 1)];
    if let Some(f) = trial.condition.leg_hz {
        parts.push(format!("{f} Hz"));
    }
    if let Some(c) = trial.condition.command_deg {
        parts.push(format!("{c}°"));
    }
    if let Some(m) = trial.condition.method {
        parts.push(m.name().to_string());
    }
    parts.join(", ")
}

/// A battery's trials, each journaled with its telemetry file.
pub(crate) async fn run_battery(
    cx: &mut Context<'_, '_>,
    position: usize,
    battery: &Battery,
) -> Result<ProtocolResult, RunError> {
    let total = battery.trials.len();
    let kind = battery.kind.name();
    if battery.kind == crate::protocols::batteries::BatteryKind::TurnPath
        && cx.station.tracker.is_none()
    {
        return Err(RunError::Station(format!(
            "station {} ({}) has no [tracker], which a turn-path protocol needs: add one (kind = \"files\" with the exports' folder, docs/tracker-format.md)",
            cx.station.name,
            cx.station.source.display()
        )));
    }
    cx.observer.protocol_started(&battery.name, kind, total);
    let todo: Vec<usize> = (0..total)
        .filter(|&i| {
            !cx.done
                .trials
                .contains(&(battery.name.clone(), battery.trials[i].index))
        })
        .collect();
    if !todo.is_empty() {
        cx.identify(&battery.name).await?;
    }
    let retried = each_trial(cx, &todo, async |env, bench, sink, i| {
        battery_trial(env, bench, sink, battery, position, &battery.trials[i]).await
    })
    .await?;
    let (ran, retried) = (todo.len(), retried.iter().filter(|&&r| r).count());
    cx.finish(&battery.name, kind, total)?;
    Ok(ProtocolResult {
        name: battery.name.clone(),
        kind: kind.into(),
        summary: if retried > 0 {
            format!("{total} trials ({ran} run now, {retried} retried)")
        } else {
            format!("{total} trials ({ran} run now)")
        },
    })
}

/// Resends a longer recording makes room for at most: a link that resent
/// more commands than this in one attempt is failing, not slow, and the
/// attempts left end the trial rather than a recording of minutes.
const MAX_LATE_RESENDS: u64 = 10;

/// The samples to record, in place of `samples`, after an attempt whose
/// actuation `resends` commands sent again moved past its recording: room
/// for that many more reply timeouts (the protocol's own margin covers
/// one resend of each queue), up to [`MAX_LATE_RESENDS`].
fn longer_recording(samples: u32, resends: u64, reply_timeout: std::time::Duration) -> u32 {
    let resends = resends.min(MAX_LATE_RESENDS) as f64;
    let extra = reply_timeout.as_secs_f64() * resends * crate::protocols::TELEMETRY_HZ;
    samples.saturating_add(extra.ceil().min(f64::from(u32::MAX)) as u32)
}

/// One trial of a battery, to its journal entry; `Ok(true)` if it took
/// more than one attempt.
async fn battery_trial(
    env: &TrialEnv<'_>,
    bench: &mut Bench<'_>,
    sink: &mut dyn TrialSink,
    battery: &Battery,
    position: usize,
    trial: &RobotTrial,
) -> Result<bool, RunError> {
    let total = battery.trials.len();
    let kind = battery.kind.name();
    let what = describe_trial(trial, total);
    sink.step(&battery.name, trial.index, total, &what);
    let seed = trial_seed(env.seed, position, trial.index);
    let role = env.station.robot.as_ref().expect("the bench had a robot");
    let mut attempt = 1;
    // The trial as this attempt runs it: after an attempt whose actuation
    // came too late for its recording, the next ones record longer.
    let mut this = trial.clone();
    let (robot, samples, result) = loop {
        let mut robot = bench.robot(seed, attempt).await?;
        if trial.measure == Measure::TurnPath
            && let Some(twin) = &robot.twin
        {
            let mut twin = twin.lock().expect("twin lock");
            twin.keep_pose_log();
            twin.take_pose_log();
        }
        let resends_before = robot.robot.resends();
        let mut hands = bench.hands(&robot);
        let mut cancel = env.cancel.clone();
        let mut no_progress = |_| {};
        let outcome = tokio::select! {
            biased;
            _ = cancelled(&mut cancel) => None,
            r = robot_trial(&mut robot.robot, &mut hands, &battery.gains, &this, &mut no_progress) => Some(r),
        };
        journal_answers(
            sink,
            &mut robot,
            (&battery.name, trial.index, attempt),
            &mut hands,
            matches!(outcome, Some(Ok(_))),
        )
        .await?;
        match outcome {
            None => {
                let during = format!("{} {what}", battery.name);
                return Err(interrupted(env, sink, &mut robot, during).await);
            }
            Some(Err(e)) => {
                let at = Attempt {
                    protocol: &battery.name,
                    trial: trial.index,
                    attempt,
                    what: &what,
                };
                attempt_failed(env, sink, &mut robot, &at, e, None).await?;
                bench.give_back(robot);
                attempt += 1;
            }
            Some(Ok(samples)) => {
                let result = if trial.measure == Measure::TurnPath {
                    trial_track(env, &battery.name, trial, &robot, seed).and_then(|track| {
                        let aligned = track.aligned();
                        sink.write_data(
                            &format!("{}/trial-{:04}-track.csv", battery.name, trial.index),
                            rig_wire::tracker::write_track(&track).as_bytes(),
                        )
                        .map_err(|e| e.to_string())?;
                        env.evaluator.evaluate_path(
                            trial,
                            &role.layout,
                            &samples,
                            &role.robot.params,
                            &aligned,
                        )
                    })
                } else {
                    env.evaluator
                        .evaluate(trial, &role.layout, &samples, &role.robot.params)
                };
                let resends = robot.robot.resends() - resends_before;
                match result {
                    Ok(result) => break (robot, samples, result),
                    // Resends moved the actuation out of the recording:
                    // the link failed this attempt, not the protocol.
                    // Its telemetry is kept beside the trial's.
                    Err(why) if resends > 0 && attempt < env.retry_policy().attempts => {
                        let file = format!(
                            "{}/trial-{:04}-attempt-{attempt}.csv",
                            battery.name, trial.index
                        );
                        sink.write_data(&file, &telemetry_csv(&role.layout, &samples))?;
                        // Each resend moved the flick later by up to a
                        // reply timeout: the next attempt records that much
                        // longer, so as many resends again still fit.
                        this.samples = this.samples.max(longer_recording(
                            trial.samples,
                            resends,
                            robot.robot.link().reply_timeout,
                        ));
                        let e = TrialError::LateActuation { resends, why };
                        let at = Attempt {
                            protocol: &battery.name,
                            trial: trial.index,
                            attempt,
                            what: &what,
                        };
                        attempt_failed(env, sink, &mut robot, &at, e, Some(file)).await?;
                        bench.give_back(robot);
                        attempt += 1;
                    }
                    Err(why) => {
                        let file = format!("{}/trial-{:04}.csv", battery.name, trial.index);
                        sink.write_data(&file, &telemetry_csv(&role.layout, &samples))?;
                        let _ = robot.robot.stop().await;
                        let why = if attempt > 1 {
                            format!(
                                "{why} (attempt {attempt} of {})",
                                env.retry_policy().attempts
                            )
                        } else {
                            why
                        };
                        return Err(trial_failed(&battery.name, &what, why, env.dir.clone()));
                    }
                }
            }
        }
    };
    sink.telemetry(&battery.name, trial.index, &role.layout, &samples);
    let file = format!("{}/trial-{:04}.csv", battery.name, trial.index);
    sink.write_data(&file, &telemetry_csv(&role.layout, &samples))?;
    let value = result.value.is_finite().then_some(result.value);
    sink.record(Event::TrialDone(TrialDone {
        protocol: battery.name.clone(),
        kind: kind.into(),
        trial: trial.index,
        leg_hz: trial.condition.leg_hz,
        command_deg: trial.condition.command_deg,
        repeat: Some(trial.condition.repeat),
        result: value,
        unit: result.unit.clone(),
        hit_stop: result.hit_stop,
        extra: result
            .extra
            .iter()
            .filter(|(_, v)| v.is_finite())
            .cloned()
            .collect(),
        seed,
        file: Some(file),
        samples: Some(samples.len()),
        steps: None,
        readback: readback_stats(&robot),
        method: trial.condition.method.map(|m| m.name().to_string()),
        track_file: (trial.measure == Measure::TurnPath)
            .then(|| format!("{}/trial-{:04}-track.csv", battery.name, trial.index)),
    }))?;
    sink.trial_done(&battery.name, trial.index, result.value, &result.unit);
    bench.give_back(robot);
    Ok(attempt > 1)
}

/// The tracker's track of a turn-path trial: the emulated camera films the
/// twin's pose log from the recording's start; a real bench's files are
/// read. An error says why there is none.
fn trial_track(
    env: &TrialEnv<'_>,
    protocol: &str,
    trial: &RobotTrial,
    robot: &TrialRobot,
    seed: u64,
) -> Result<rig_wire::tracker::Track, String> {
    let tracker = env.station.tracker.as_ref().ok_or_else(|| {
        "the station has no tracker: add a [tracker] table (docs/tracker-format.md)".to_string()
    })?;
    let (poses, sync_t) = match &robot.twin {
        Some(twin) => {
            let mut twin = twin.lock().expect("twin lock");
            (twin.take_pose_log(), twin.recording_started_s())
        }
        None => (Vec::new(), None),
    };
    tracker
        .track(protocol, trial.index, &poses, sync_t, seed)
        .map_err(|e| e.to_string())
}

/// The slope-friction bisections, one journaled trial per bisection.
pub(crate) async fn run_slope(
    cx: &mut Context<'_, '_>,
    position: usize,
    slope: &SlopeFriction,
) -> Result<ProtocolResult, RunError> {
    let plan = slope.trials();
    let total = plan.len();
    cx.observer
        .protocol_started(&slope.name, "slope-friction", total);
    let todo: Vec<usize> = (0..total)
        .filter(|&index| !cx.done.trials.contains(&(slope.name.clone(), index)))
        .collect();
    if !todo.is_empty() {
        cx.identify(&slope.name).await?;
    }
    each_trial(cx, &todo, async |env, bench, sink, index| {
        slope_bisection(env, bench, sink, slope, position, index, plan[index]).await
    })
    .await?;
    cx.finish(&slope.name, "slope-friction", total)?;
    Ok(ProtocolResult {
        name: slope.name.clone(),
        kind: "slope-friction".into(),
        summary: format!("{total} bisections"),
    })
}

/// One bisection of the slope protocol, to its journal entry.
async fn slope_bisection(
    env: &TrialEnv<'_>,
    bench: &mut Bench<'_>,
    sink: &mut dyn TrialSink,
    slope: &SlopeFriction,
    position: usize,
    index: usize,
    (leg_hz, repeat): (f64, u32),
) -> Result<(), RunError> {
    let total = slope.trials().len();
    let what = format!("trial {} of {total}, {leg_hz} Hz", index + 1);
    sink.step(&slope.name, index, total, &what);
    let seed = trial_seed(env.seed, position, index);
    let mut attempt = 1;
    let (robot, bisection) = loop {
        let mut robot = bench.robot(seed, attempt).await?;
        let mut hands = bench.hands(&robot);
        let mut cancel = env.cancel.clone();
        let outcome = tokio::select! {
            biased;
            _ = cancelled(&mut cancel) => None,
            r = slope_trial(&mut robot.robot, &mut hands, slope, leg_hz) => Some(r),
        };
        journal_answers(
            sink,
            &mut robot,
            (&slope.name, index, attempt),
            &mut hands,
            matches!(outcome, Some(Ok(_))),
        )
        .await?;
        match outcome {
            None => {
                let during = format!("{} {what}", slope.name);
                return Err(interrupted(env, sink, &mut robot, during).await);
            }
            Some(Err(e)) => {
                let at = Attempt {
                    protocol: &slope.name,
                    trial: index,
                    attempt,
                    what: &what,
                };
                attempt_failed(env, sink, &mut robot, &at, e, None).await?;
                bench.give_back(robot);
                attempt += 1;
            }
            Some(Ok(b)) => break (robot, b),
        }
    };
    let mu = bisection.mu();
    sink.record(Event::TrialDone(TrialDone {
        protocol: slope.name.clone(),
        kind: "slope-friction".into(),
        trial: index,
        leg_hz: Some(leg_hz),
        command_deg: None,
        repeat: Some(repeat),
        result: mu.is_finite().then_some(mu),
        unit: "dimensionless".into(),
        hit_stop: None,
        extra: [("angle_deg".to_string(), bisection.angle())]
            .into_iter()
            .filter(|(_, v)| v.is_finite())
            .collect(),
        seed,
        file: None,
        samples: None,
        steps: Some(
            bisection
                .steps
                .iter()
                .map(|(a, o)| SlopeStep {
                    angle_deg: *a,
                    outcome: o.name().into(),
                })
                .collect(),
        ),
        readback: None,
        method: None,
        track_file: None,
    }))?;
    sink.trial_done(&slope.name, index, mu, "dimensionless");
    bench.give_back(robot);
    Ok(())
}

#[cfg(test)]
mod late_tests {
    use super::longer_recording;
    use std::time::Duration;

    #[test]
    fn a_late_actuation_buys_a_reply_timeout_of_recording_per_resend() {
        let reply = Duration::from_millis(300);
        // 300 ms at 150 Hz is 45 samples a resend.
        assert_eq!(longer_recording(300, 1, reply), 345);
        assert_eq!(longer_recording(300, 3, reply), 435);
        // Bounded: a failing link does not ask for minutes of flash.
        assert_eq!(longer_recording(300, 1_000_000, reply), 750);
    }
}
