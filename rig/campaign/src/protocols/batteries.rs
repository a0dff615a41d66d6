//! The paper's trial batteries (sections IV and V) as protocols that plan
//! robot trials: `open-loop-battery` (IV-B, Fig. 10), `closed-loop-battery`
//! (V-B, Table I, Fig. 13), `free-fall` (IV-A, Fig. 9) and `tail-step`
//! (V-A), and `turn-path` (V-C, Figs. 14-15: run, turn 90° by the legs, the
//! tail open-loop or the tail under gyro control, run on, with the tracker
//! following the path). Every trial that turns with the tail first parks it
//! at the right end of its range, as the paper says a large turn must.

use super::{
    Condition, Gains, Measure, RobotTrial, TELEMETRY_HZ, TurnMethod, count, gains, leg_frequencies,
    list_within_limit, reset_angle, run_segment, seconds, trials_within_limit,
};
use crate::fixtures::{Checker, FixtureError};
use rig_wire::commands::TailSegment;
use serde::Deserialize;
use std::time::Duration;
use toml::Spanned;

/// The paper's leg frequencies for the open-loop battery and the slope, Hz.
pub const PAPER_LEG_HZ: [f64; 8] = [0.0, 3.3, 5.0, 6.7, 8.3, 10.0, 11.7, 13.3];

/// A target the position loop cannot reach inside the range: holding it is
/// full effort until the actuation ends.
const FULL_EFFORT_TARGET_DEG: f32 = -400.0;
/// Time the position loop gets to park the tail before a trial.
const RESET_TIME: Duration = Duration::from_millis(800);

/// Parameters every robot battery may set.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawBattery {
    #[allow(dead_code)]
    kind: String,
    name: Option<String>,
    leg_hz: Option<Spanned<Vec<f64>>>,
    trials: Option<Spanned<i64>>,
    run_s: Option<Spanned<f64>>,
    actuation_s: Option<Spanned<f64>>,
    control_s: Option<Spanned<f64>>,
    commands_deg: Option<Spanned<Vec<f64>>>,
    tail_reset_deg: Option<Spanned<f64>>,
    step_from_deg: Option<Spanned<f64>>,
    step_deg: Option<Spanned<f64>>,
    hold_s: Option<Spanned<f64>>,
    ttest: Option<Spanned<bool>>,
    leg_gains: Option<Spanned<Vec<i64>>>,
    steering_gains: Option<Spanned<Vec<i64>>>,
    tail_gains: Option<Spanned<Vec<i64>>>,
    max_rms_error_deg: Option<Spanned<f64>>,
    methods: Option<Spanned<Vec<String>>>,
    turn_deg: Option<Spanned<f64>>,
    after_s: Option<Spanned<f64>>,
    legs_rate_deg_s: Option<Spanned<f64>>,
    legs_after_s: Option<Spanned<f64>>,
}

/// Which battery.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BatteryKind {
    /// Run straight, then full tail effort open-loop.
    OpenLoop,
    /// Run straight, then a gyro-controlled turn.
    ClosedLoop,
    /// Held in the air, full tail effort.
    FreeFall,
    /// A step of the tail position loop.
    TailStep,
    /// Run, turn by each method, run on; the tracker follows the path.
    TurnPath,
}

impl BatteryKind {
    /// The kind's name in campaign files.
    pub fn name(self) -> &'static str {
        match self {
            BatteryKind::OpenLoop => "open-loop-battery",
            BatteryKind::ClosedLoop => "closed-loop-battery",
            BatteryKind::FreeFall => "free-fall",
            BatteryKind::TailStep => "tail-step",
            BatteryKind::TurnPath => "turn-path",
        }
    }

    /// The parameters of this kind beside `name`, `trials` and the gains.
    pub fn parameters(self) -> &'static [&'static str] {
        match self {
            BatteryKind::OpenLoop => &["leg_hz", "run_s", "actuation_s", "tail_reset_deg", "ttest"],
            BatteryKind::FreeFall => &["actuation_s", "tail_reset_deg"],
            BatteryKind::ClosedLoop => &[
                "leg_hz",
                "run_s",
                "control_s",
                "commands_deg",
                "tail_reset_deg",
                "max_rms_error_deg",
            ],
            BatteryKind::TailStep => &["step_from_deg", "step_deg", "hold_s"],
            BatteryKind::TurnPath => &[
                "methods",
                "leg_hz",
                "run_s",
                "turn_deg",
                "control_s",
                "actuation_s",
                "after_s",
                "legs_rate_deg_s",
                "legs_after_s",
                "tail_reset_deg",
            ],
        }
    }

    /// The kind of a name.
    pub fn from_name(name: &str) -> Option<Self> {
        [
            Self::OpenLoop,
            Self::ClosedLoop,
            Self::FreeFall,
            Self::TailStep,
            Self::TurnPath,
        ]
        .into_iter()
        .find(|k| k.name() == name)
    }
}

/// A validated battery.
#[derive(Debug, Clone, PartialEq)]
pub struct Battery {
    /// Which.
    pub kind: BatteryKind,
    /// The protocol's name.
    pub name: String,
    /// Gains to set first.
    pub gains: Gains,
    /// The planned trials.
    pub trials: Vec<RobotTrial>,
    /// Whether the report should compare conditions with t-tests.
    pub ttest: bool,
    /// A limit on each command's RMS heading error (closed loop), degrees.
    pub max_rms_error_deg: Option<f64>,
}

impl Battery {
    /// Validate protocol number `index` of kind `kind`.
    pub fn validate(
        check: &Checker,
        index: usize,
        kind: BatteryKind,
        raw: RawBattery,
    ) -> Result<Self, FixtureError> {
        let key = |k: &str| format!("protocol[{index}].{k}");
        // A key of another kind is an error, not silently ignored.
        let given: [(&str, Option<std::ops::Range<usize>>); 16] = [
            ("leg_hz", raw.leg_hz.as_ref().map(Spanned::span)),
            ("run_s", raw.run_s.as_ref().map(Spanned::span)),
            ("actuation_s", raw.actuation_s.as_ref().map(Spanned::span)),
            ("control_s", raw.control_s.as_ref().map(Spanned::span)),
            ("commands_deg", raw.commands_deg.as_ref().map(Spanned::span)),
            (
                "tail_reset_deg",
                raw.tail_reset_deg.as_ref().map(Spanned::span),
            ),
            (
                "step_from_deg",
                raw.step_from_deg.as_ref().map(Spanned::span),
            ),
            ("step_deg", raw.step_deg.as_ref().map(Spanned::span)),
            ("hold_s", raw.hold_s.as_ref().map(Spanned::span)),
            ("ttest", raw.ttest.as_ref().map(Spanned::span)),
            (
                "max_rms_error_deg",
                raw.max_rms_error_deg.as_ref().map(Spanned::span),
            ),
            ("methods", raw.methods.as_ref().map(Spanned::span)),
            ("turn_deg", raw.turn_deg.as_ref().map(Spanned::span)),
            ("after_s", raw.after_s.as_ref().map(Spanned::span)),
            (
                "legs_rate_deg_s",
                raw.legs_rate_deg_s.as_ref().map(Spanned::span),
            ),
            ("legs_after_s", raw.legs_after_s.as_ref().map(Spanned::span)),
        ];
        let takes = kind.parameters();
        for (k, span) in given {
            if let Some(span) = span
                && !takes.contains(&k)
            {
                return Err(check.invalid(
                    span,
                    format!(
                        "{} is not a parameter of {} protocols: they take {} (and name, trials and the gains)",
                        key(k),
                        kind.name(),
                        takes.join(", ")
                    ),
                ));
            }
        }
        let not_for = |k: &str, span: Option<std::ops::Range<usize>>| -> Result<(), FixtureError> {
            match span {
                Some(span) => Err(check.invalid(
                    span,
                    format!("{} is not a parameter of {} protocols", key(k), kind.name()),
                )),
                None => Ok(()),
            }
        };
        let defaults = Gains::default();
        let gains = Gains {
            legs: gains(check, &key("leg_gains"), &raw.leg_gains, defaults.legs)?,
            steering: gains(
                check,
                &key("steering_gains"),
                &raw.steering_gains,
                defaults.steering,
            )?,
            tail: gains(check, &key("tail_gains"), &raw.tail_gains, defaults.tail)?,
        };
        let ttest = raw
            .ttest
            .as_ref()
            .map_or(kind == BatteryKind::OpenLoop, |t| *t.get_ref());
        let min_trials = if ttest { 2 } else { 1 };
        let why = if ttest {
            " (a t-test needs at least 2 trials per condition)"
        } else {
            ""
        };
        let trials = count(check, &key("trials"), &raw.trials, 10, min_trials, why)?;
        let reset = reset_angle(check, &key("tail_reset_deg"), &raw.tail_reset_deg)?;
        let run_s = seconds(check, &key("run_s"), &raw.run_s, 1.0, 30.0)?;
        let mut plan = Vec::new();
        let mut push = |condition: Condition, mut trial: RobotTrial| {
            trial.index = plan.len();
            trial.condition = condition;
            plan.push(trial);
        };
        match kind {
            BatteryKind::OpenLoop | BatteryKind::FreeFall => {
                not_for("commands_deg", raw.commands_deg.as_ref().map(Spanned::span))?;
                not_for("control_s", raw.control_s.as_ref().map(Spanned::span))?;
                let actuation = seconds(check, &key("actuation_s"), &raw.actuation_s, 0.15, 2.0)?;
                let frequencies = if kind == BatteryKind::FreeFall {
                    not_for("leg_hz", raw.leg_hz.as_ref().map(Spanned::span))?;
                    vec![0.0]
                } else {
                    leg_frequencies(check, &key("leg_hz"), &raw.leg_hz, &PAPER_LEG_HZ)?
                };
                let lead = if kind == BatteryKind::FreeFall {
                    0.2
                } else {
                    run_s
                };
                trials_within_limit(
                    check,
                    &key("trials"),
                    raw.trials.as_ref().map_or(0..0, Spanned::span),
                    frequencies.len(),
                    trials,
                )?;
                for &f in &frequencies {
                    for r in 0..trials {
                        let condition = Condition {
                            leg_hz: (kind == BatteryKind::OpenLoop).then_some(f),
                            command_deg: None,
                            repeat: r,
                            method: None,
                        };
                        push(
                            condition,
                            flick_trial(kind == BatteryKind::FreeFall, f, lead, actuation, reset),
                        );
                    }
                }
            }
            BatteryKind::ClosedLoop => {
                not_for("actuation_s", raw.actuation_s.as_ref().map(Spanned::span))?;
                let control = seconds(check, &key("control_s"), &raw.control_s, 0.33, 5.0)?;
                let f = one_leg_frequency(check, &key("leg_hz"), &raw.leg_hz)?;
                let commands = match &raw.commands_deg {
                    None => vec![30.0, 60.0, 90.0],
                    Some(v) => {
                        list_within_limit(
                            check,
                            &key("commands_deg"),
                            v.span(),
                            v.get_ref().len(),
                        )?;
                        if v.get_ref().is_empty()
                            || v.get_ref().iter().any(|c| !(*c > 0.0 && *c <= 180.0))
                        {
                            return Err(check.invalid(
                                v.span(),
                                format!("{} needs at least one turn, each above 0 and at most 180 degrees", key("commands_deg")),
                            ));
                        }
                        v.get_ref().clone()
                    }
                };
                trials_within_limit(
                    check,
                    &key("trials"),
                    raw.trials.as_ref().map_or(0..0, Spanned::span),
                    commands.len(),
                    trials,
                )?;
                for &c in &commands {
                    for r in 0..trials {
                        let condition = Condition {
                            leg_hz: Some(f),
                            command_deg: Some(c),
                            repeat: r,
                            method: None,
                        };
                        push(condition, turn_trial(f, run_s, control, c, reset));
                    }
                }
            }
            BatteryKind::TailStep => {
                let from = raw.step_from_deg.as_ref().map_or(Ok(0.0), |v| {
                    check.range(&key("step_from_deg"), v, -130.0, true, 130.0)
                })?;
                let step = raw.step_deg.as_ref().map_or(Ok(90.0), |v| {
                    check.range(&key("step_deg"), v, -260.0, true, 260.0)
                })?;
                if !(-130.0..=130.0).contains(&(from + step)) || step == 0.0 {
                    let span = raw.step_deg.as_ref().map_or(0..0, |v| v.span());
                    return Err(check.invalid(
                        span,
                        format!("{}: a step of {step}° from {from}° leaves the tail's range (-130 to 130°)", key("step_deg")),
                    ));
                }
                let hold = seconds(check, &key("hold_s"), &raw.hold_s, 1.5, 30.0)?;
                for r in 0..trials {
                    let condition = Condition {
                        leg_hz: None,
                        command_deg: Some(step),
                        repeat: r,
                        method: None,
                    };
                    push(condition, step_trial(from, step, hold));
                }
            }
            BatteryKind::TurnPath => {
                let f = one_leg_frequency(check, &key("leg_hz"), &raw.leg_hz)?;
                if f < 1.0 {
                    let span = raw.leg_hz.as_ref().map_or(0..0, |v| v.span());
                    return Err(check.invalid(
                        span,
                        format!(
                            "{}: a path needs the robot running: give at least 1 Hz",
                            key("leg_hz")
                        ),
                    ));
                }
                let methods = match &raw.methods {
                    None => TurnMethod::ALL.to_vec(),
                    Some(v) => {
                        let names: Vec<&str> = TurnMethod::ALL.iter().map(|m| m.name()).collect();
                        let mut methods = Vec::new();
                        for name in v.get_ref() {
                            let m = TurnMethod::from_name(name).ok_or_else(|| {
                                check.invalid(
                                    v.span(),
                                    format!(
                                        "{}: {name:?} is not a way to turn: give {}",
                                        key("methods"),
                                        names.join(", ")
                                    ),
                                )
                            })?;
                            if methods.contains(&m) {
                                return Err(check.invalid(
                                    v.span(),
                                    format!("{}: {name:?} is given twice", key("methods")),
                                ));
                            }
                            methods.push(m);
                        }
                        if methods.is_empty() {
                            return Err(check.invalid(
                                v.span(),
                                format!(
                                    "{} needs at least one of {}",
                                    key("methods"),
                                    names.join(", ")
                                ),
                            ));
                        }
                        methods
                    }
                };
                let turn = raw.turn_deg.as_ref().map_or(Ok(90.0), |v| {
                    check.range(&key("turn_deg"), v, 10.0, true, 180.0)
                })?;
                let control = seconds(check, &key("control_s"), &raw.control_s, 0.33, 5.0)?;
                let actuation = seconds(check, &key("actuation_s"), &raw.actuation_s, 0.2, 2.0)?;
                let after = seconds(check, &key("after_s"), &raw.after_s, 1.0, 30.0)?;
                // The legs turn for longer. First chosen from V-C (the
                // legged turn about three times the tail's 1/3 s); the
                // twin's legs, steering flat out by differential drive,
                // finish 90° in about 1.5 s, and their 10–90 % time moves by
                // 0.1 % between 3 and 5 s of run (fixtures/paper.toml).
                let legs_after =
                    seconds(check, &key("legs_after_s"), &raw.legs_after_s, 3.0, 30.0)?;
                let rate = raw.legs_rate_deg_s.as_ref().map_or(Ok(360.0), |v| {
                    check.range(&key("legs_rate_deg_s"), v, 10.0, true, 2000.0)
                })?;
                trials_within_limit(
                    check,
                    &key("trials"),
                    raw.trials.as_ref().map_or(0..0, Spanned::span),
                    methods.len(),
                    trials,
                )?;
                let path = PathPlan {
                    hz: f,
                    run_s,
                    turn_deg: turn,
                    control_s: control,
                    actuation_s: actuation,
                    after_s: after,
                    legs_after_s: legs_after,
                    legs_rate_deg_s: rate,
                    reset,
                };
                for &m in &methods {
                    for r in 0..trials {
                        let condition = Condition {
                            leg_hz: Some(f),
                            command_deg: Some(turn),
                            repeat: r,
                            method: Some(m),
                        };
                        push(condition, path.trial(m));
                    }
                }
            }
        }
        let max_rms_error_deg = match (&raw.max_rms_error_deg, kind) {
            (None, _) => None,
            (Some(v), BatteryKind::ClosedLoop) => {
                Some(check.positive(&key("max_rms_error_deg"), v)?)
            }
            (Some(v), _) => not_for("max_rms_error_deg", Some(v.span())).map(|_| None)?,
        };
        Ok(Battery {
            kind,
            name: raw.name.unwrap_or_else(|| kind.name().to_string()),
            gains,
            trials: plan,
            ttest,
            max_rms_error_deg,
        })
    }
}

/// The one leg frequency a turning battery runs at (10 Hz unless given).
fn one_leg_frequency(
    check: &Checker,
    key: &str,
    raw: &Option<Spanned<Vec<f64>>>,
) -> Result<f64, FixtureError> {
    match raw {
        None => Ok(10.0),
        Some(v) if v.get_ref().len() == 1 => Ok(leg_frequencies(check, key, raw, &[])?[0]),
        Some(v) => Err(check.invalid(
            v.span(),
            format!("{key} takes one leg frequency, e.g. [10]"),
        )),
    }
}

/// Telemetry recorded past the protocol's own duration, s: the recording
/// starts before the move and tail queues are sent, so it must cover one
/// resend of each (the driver's 300 ms reply timeout, twice), plus 100 ms.
/// A link slower than that fails the trial's window, and the trial is
/// tried again with room for as many resends as that attempt saw
/// (`robot_run::longer_recording`).
pub const TELEMETRY_MARGIN_S: f64 = 0.7;

/// Samples for a trial of `duration`, with [`TELEMETRY_MARGIN_S`].
fn samples_for(duration: Duration) -> u32 {
    ((duration.as_secs_f64() + TELEMETRY_MARGIN_S) * TELEMETRY_HZ).ceil() as u32
}

/// Leg running past the protocol's end: the tail queue is sent after the
/// legs', so a resend of it moves the flick later by up to this much, ms.
const LEG_MARGIN_MS: u32 = 600;

/// Run straight `lead_s` with steering on (or wait, held in the air), then
/// full tail effort for `actuation_s` with steering off.
fn flick_trial(airborne: bool, hz: f64, lead_s: f64, actuation_s: f64, reset: f64) -> RobotTrial {
    let lead = (lead_s * 1e3).round() as u32;
    let act = (actuation_s * 1e3).round() as u32;
    let moves = if airborne || hz == 0.0 {
        Vec::new()
    } else {
        vec![
            run_segment(hz, lead, true),
            run_segment(hz, act + 100 + LEG_MARGIN_MS, false),
        ]
    };
    let tail = vec![
        TailSegment::hold(reset as f32, lead),
        TailSegment::hold(FULL_EFFORT_TARGET_DEG, act),
        TailSegment::idle(100),
    ];
    let duration = Duration::from_millis(u64::from(lead + act + 100));
    RobotTrial {
        index: 0,
        condition: Condition::default(),
        airborne,
        reset_tail: Some((reset, RESET_TIME)),
        moves,
        tail,
        samples: samples_for(duration),
        duration,
        measure: Measure::ActuationYawRate,
        window_s: actuation_s,
    }
}

/// Run straight, then turn `command_deg` under gyro control for `control_s`.
fn turn_trial(hz: f64, run_s: f64, control_s: f64, command_deg: f64, reset: f64) -> RobotTrial {
    let lead = (run_s * 1e3).round() as u32;
    let control = (control_s * 1e3).round() as u32;
    let duration = Duration::from_millis(u64::from(lead + control + 100));
    RobotTrial {
        index: 0,
        condition: Condition::default(),
        airborne: false,
        reset_tail: Some((reset, RESET_TIME)),
        moves: vec![
            run_segment(hz, lead, true),
            run_segment(hz, control + 100 + LEG_MARGIN_MS, false),
        ],
        tail: vec![
            TailSegment::hold(reset as f32, lead),
            TailSegment::gyro_turn(command_deg.round() as i16, control),
            TailSegment::idle(100),
        ],
        samples: samples_for(duration),
        duration,
        measure: Measure::TurnError,
        window_s: control_s,
    }
}

/// What every turn-path trial shares.
struct PathPlan {
    hz: f64,
    run_s: f64,
    turn_deg: f64,
    control_s: f64,
    actuation_s: f64,
    after_s: f64,
    legs_after_s: f64,
    legs_rate_deg_s: f64,
    reset: f64,
}

impl PathPlan {
    /// Run straight `run_s` with steering on; turn by `method`; run on
    /// `after_s` (the legs: `legs_after_s`) with steering on again (holding the heading it reached, or,
    /// for the legs, the heading reference they were turning to).
    ///
    /// The legs turn by a ramp of the steering loop's heading reference at
    /// `legs_rate_deg_s`; the default 360°/s is faster than the legs can
    /// follow, so the turn's time is the legs' own, not the ramp's.
    fn trial(&self, method: TurnMethod) -> RobotTrial {
        let ms = |s: f64| (s * 1e3).round() as u32;
        let lead = ms(self.run_s);
        let after = ms(if method == TurnMethod::Legs {
            self.legs_after_s
        } else {
            self.after_s
        });
        let (window_s, moves, tail, reset) = match method {
            TurnMethod::Legs => {
                let window_s = self.turn_deg / self.legs_rate_deg_s;
                let mut turning = run_segment(self.hz, ms(window_s), true);
                turning.steering_rate = (self.legs_rate_deg_s * 14.375).round() as i16;
                let moves = vec![
                    run_segment(self.hz, lead, true),
                    turning,
                    run_segment(self.hz, after + LEG_MARGIN_MS, true),
                ];
                let total = lead + ms(window_s) + after;
                // The tail straight back, as a legged robot runs.
                (window_s, moves, vec![TailSegment::hold(0.0, total)], 0.0)
            }
            TurnMethod::TailOpenLoop | TurnMethod::TailClosedLoop => {
                let (window_s, turning) = if method == TurnMethod::TailOpenLoop {
                    let act = ms(self.actuation_s);
                    (
                        self.actuation_s,
                        TailSegment::hold(FULL_EFFORT_TARGET_DEG, act),
                    )
                } else {
                    let control = ms(self.control_s);
                    (
                        self.control_s,
                        TailSegment::gyro_turn(self.turn_deg.round() as i16, control),
                    )
                };
                let window = ms(window_s);
                let moves = vec![
                    run_segment(self.hz, lead, true),
                    run_segment(self.hz, window, false),
                    run_segment(self.hz, after + LEG_MARGIN_MS, true),
                ];
                let tail = vec![
                    TailSegment::hold(self.reset as f32, lead),
                    turning,
                    TailSegment::idle(after),
                ];
                (window_s, moves, tail, self.reset)
            }
        };
        let duration = Duration::from_millis(u64::from(lead + ms(window_s) + after));
        RobotTrial {
            index: 0,
            condition: Condition::default(),
            airborne: false,
            reset_tail: Some((reset, RESET_TIME)),
            moves,
            tail,
            samples: samples_for(duration),
            duration,
            measure: Measure::TurnPath,
            window_s,
        }
    }
}

/// Hold the tail at `from`, then step it by `step` and hold.
fn step_trial(from: f64, step: f64, hold_s: f64) -> RobotTrial {
    let hold = (hold_s * 1e3).round() as u32;
    let duration = Duration::from_millis(u64::from(300 + hold));
    RobotTrial {
        index: 0,
        condition: Condition::default(),
        airborne: false,
        reset_tail: Some((from, RESET_TIME)),
        moves: Vec::new(),
        tail: vec![
            TailSegment::hold(from as f32, 300),
            TailSegment::hold((from + step) as f32, hold),
        ],
        samples: samples_for(duration),
        duration,
        measure: Measure::TailStep,
        window_s: hold_s,
    }
}
