//! Experiment protocols: each plans its trials and runs them through the
//! device traits only, handing every measurement to the run store as it is
//! taken. What a trial's telemetry means (a yaw rate, a heading error) is
//! worked out by an [`Evaluator`] the caller hands in, since that is the
//! analysis crate's job, not this one's.

pub mod batteries;
pub mod dyno_sweep;
pub mod slope;

use crate::fixtures::{Checker, FixtureError};
use rig_model::RobotParams;
use rig_wire::commands::{MoveKind, MoveSegment, PidGains, TailSegment};
use rig_wire::{Layout, Sample};
use std::time::Duration;
use toml::Spanned;

/// Highest leg frequency the robot's legs can be driven at, Hz: the twin's
/// leg motors' top.
pub const MAX_LEG_HZ: f64 = rig_emulator::robot::LEG_TOP_HZ;
/// Gyro control's encoder limits (the firmware cuts the tail outside them).
pub const GYRO_LIMITS_DEG: (f64, f64) = (-115.0, 130.0);
/// Gyro control's deadband, degrees (paper V-B: no torque within 5° of the
/// goal).
pub const GYRO_DEADBAND_DEG: f64 = 5.0;
/// Telemetry rate, Hz.
pub const TELEMETRY_HZ: f64 = 150.0;

/// What a trial measures, for its evaluator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Measure {
    /// Mean body yaw rate over the tail's actuation (open loop, free fall).
    ActuationYawRate,
    /// Heading error at the end of gyro control, and whether the tail hit
    /// its stop.
    TurnError,
    /// 5 % settling time and steady-state error of a tail step.
    TailStep,
    /// A turn's path on the floor, from the tracker: turn time, radius,
    /// speeds, heading error.
    TurnPath,
}

/// How a turn-path trial turns (paper V-C, Fig. 14).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum TurnMethod {
    /// The legs' differential drive, the steering loop's heading reference
    /// stepped by the turn.
    Legs,
    /// Full tail effort for a fixed time, no feedback.
    TailOpenLoop,
    /// The tail under gyro control.
    TailClosedLoop,
}

impl TurnMethod {
    /// Every method, in the paper's order.
    pub const ALL: [TurnMethod; 3] = [
        TurnMethod::Legs,
        TurnMethod::TailOpenLoop,
        TurnMethod::TailClosedLoop,
    ];

    /// The name in campaign files, journals and reports.
    pub fn name(self) -> &'static str {
        match self {
            TurnMethod::Legs => "legs",
            TurnMethod::TailOpenLoop => "tail-open-loop",
            TurnMethod::TailClosedLoop => "tail-closed-loop",
        }
    }

    /// The method of a name.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.name() == name)
    }
}

/// The condition a trial runs under.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Condition {
    /// Leg frequency, Hz.
    pub leg_hz: Option<f64>,
    /// Commanded turn or step, degrees.
    pub command_deg: Option<f64>,
    /// Repetition number at this condition, from 0.
    pub repeat: u32,
    /// How a turn-path trial turns.
    pub method: Option<TurnMethod>,
}

/// One planned robot trial: what to queue, what to record, what to measure.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotTrial {
    /// Number within its protocol, from 0.
    pub index: usize,
    /// Its condition.
    pub condition: Condition,
    /// Held off the ground (the operator holds it).
    pub airborne: bool,
    /// Tail angle to reset to before the trial, degrees, and how long to
    /// give the position loop.
    pub reset_tail: Option<(f64, Duration)>,
    /// Leg motion queue.
    pub moves: Vec<MoveSegment>,
    /// Tail queue.
    pub tail: Vec<TailSegment>,
    /// Telemetry samples to record from the start of the queues.
    pub samples: u32,
    /// How long the queues run.
    pub duration: Duration,
    /// What to make of the telemetry.
    pub measure: Measure,
    /// Length of the measured window (actuation or control), s.
    pub window_s: f64,
}

/// The gains a protocol sets before its trials.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    /// Leg motor loops (both sides).
    pub legs: PidGains,
    /// Legged steering loop.
    pub steering: PidGains,
    /// Tail position loop.
    pub tail: PidGains,
}

impl Default for Gains {
    fn default() -> Self {
        Gains {
            legs: PidGains {
                kp: 100,
                ki: 5,
                kd: 0,
                kaw: 0,
                kff: 0,
            },
            // The steering loop's output is thrust counts of differential
            // drive: kp 50 slows one side and speeds up the other by 0.5 Hz
            // per degree off heading. kd 8 (counts per °/s) is chosen for
            // the loop's damping, not for any result: on the twin a body
            // let go spinning at 160 °/s (the tail's reset before a run)
            // is back under 5 °/s within the 1 s straight run that precedes
            // every measured turn, where kd 2 left 12 °/s.
            steering: PidGains {
                kp: 50,
                ki: 0,
                kd: 8,
                kaw: 0,
                kff: 0,
            },
            tail: PidGains {
                kp: 200,
                ki: 0,
                kd: 8,
                kaw: 0,
                kff: 0,
            },
        }
    }
}

/// A trial's result.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialResult {
    /// The headline number (yaw rate, heading error, settling time).
    pub value: f64,
    /// Its unit.
    pub unit: String,
    /// Whether the tail hit its stop, where that is measured.
    pub hit_stop: Option<bool>,
    /// Other numbers, named with their units.
    pub extra: Vec<(String, f64)>,
}

/// Works out a trial's result from its telemetry.
pub trait Evaluator: Send + Sync {
    /// The result of `trial`, from its `samples` under `layout`, for the
    /// robot `params`; an error says why the telemetry cannot give one.
    fn evaluate(
        &self,
        trial: &RobotTrial,
        layout: &Layout,
        samples: &[Sample],
        params: &RobotParams,
    ) -> Result<TrialResult, String>;

    /// The result of a trial that measures a path ([`Measure::TurnPath`]),
    /// from its telemetry and the tracker's `track` (aligned on the sync
    /// event: time 0 is the telemetry's start).
    fn evaluate_path(
        &self,
        trial: &RobotTrial,
        layout: &Layout,
        samples: &[Sample],
        params: &RobotParams,
        track: &[rig_wire::tracker::TrackFrame],
    ) -> Result<TrialResult, String> {
        let _ = (trial, layout, samples, params, track);
        Err("this evaluator does not measure paths".into())
    }
}

/// A constant-set-point leg segment at `hz` (100 counts per Hz) for `ms`.
pub fn run_segment(hz: f64, ms: u32, steering: bool) -> MoveSegment {
    let counts = (hz * 100.0).round() as i16;
    MoveSegment {
        input_left: counts,
        input_right: counts,
        duration_ms: ms,
        kind: if hz > 0.0 {
            MoveKind::Constant
        } else {
            MoveKind::Idle
        },
        params: [0; 3],
        steering_type: u16::from(steering),
        steering_rate: 0,
    }
}

/// Parse optional `[kp, ki, kd, kaw, kff]` gains.
pub fn gains(
    check: &Checker,
    key: &str,
    v: &Option<Spanned<Vec<i64>>>,
    default: PidGains,
) -> Result<PidGains, FixtureError> {
    let Some(v) = v else { return Ok(default) };
    let g = v.get_ref();
    let ok = g.len() == 5 && g.iter().all(|x| i16::try_from(*x).is_ok());
    if !ok {
        return Err(check.invalid(
            v.span(),
            format!(
                "{key} must be five integers [kp, ki, kd, kaw, kff], each from -32768 to 32767"
            ),
        ));
    }
    Ok(PidGains {
        kp: g[0] as i16,
        ki: g[1] as i16,
        kd: g[2] as i16,
        kaw: g[3] as i16,
        kff: g[4] as i16,
    })
}

/// Leg frequencies, each within what the robot can do.
pub fn leg_frequencies(
    check: &Checker,
    key: &str,
    v: &Option<Spanned<Vec<f64>>>,
    default: &[f64],
) -> Result<Vec<f64>, FixtureError> {
    let Some(v) = v else {
        return Ok(default.to_vec());
    };
    let list = v.get_ref();
    list_within_limit(check, key, v.span(), list.len())?;
    if list.is_empty()
        || list
            .iter()
            .any(|f| !(f.is_finite() && (0.0..=MAX_LEG_HZ).contains(f)))
    {
        return Err(check.invalid(
            v.span(),
            format!("{key} needs at least one leg frequency, each from 0 to {MAX_LEG_HZ} Hz (what the legs can do)"),
        ));
    }
    Ok(list.clone())
}

/// The most entries a list of conditions (leg frequencies, turns, sweep
/// points) may hold: checked before anything is planned from it, so no file
/// can make the plan outgrow memory.
pub const MAX_LIST: usize = 64;

/// The most trials one protocol may plan (conditions times trials).
pub const MAX_TRIALS_PER_PROTOCOL: usize = 10_000;

/// An error unless a list of `len` entries at `span` is within [`MAX_LIST`].
pub fn list_within_limit(
    check: &Checker,
    key: &str,
    span: std::ops::Range<usize>,
    len: usize,
) -> Result<(), FixtureError> {
    if len > MAX_LIST {
        return Err(check.invalid(
            span,
            format!("{key} lists {len} entries: at most {MAX_LIST} (split the campaign)"),
        ));
    }
    Ok(())
}

/// An error unless `conditions` x `trials` is within
/// [`MAX_TRIALS_PER_PROTOCOL`]; `span` is the trials key (or the table).
pub fn trials_within_limit(
    check: &Checker,
    key: &str,
    span: std::ops::Range<usize>,
    conditions: usize,
    trials: u32,
) -> Result<(), FixtureError> {
    let planned = conditions.saturating_mul(trials as usize);
    if planned > MAX_TRIALS_PER_PROTOCOL {
        return Err(check.invalid(
            span,
            format!(
                "{key} plans {conditions} conditions x {trials} trials = {planned} trials: at most {MAX_TRIALS_PER_PROTOCOL} per protocol"
            ),
        ));
    }
    Ok(())
}

/// A whole number of trials in `min..=max`.
pub fn count(
    check: &Checker,
    key: &str,
    v: &Option<Spanned<i64>>,
    default: u32,
    min: u32,
    why: &str,
) -> Result<u32, FixtureError> {
    let Some(v) = v else { return Ok(default) };
    let n = *v.get_ref();
    if n < i64::from(min) || n > 1000 {
        return Err(check.invalid(
            v.span(),
            format!("{key} = {n} is out of range: give {min} to 1000{why}"),
        ));
    }
    Ok(n as u32)
}

/// The tail's reset angle: inside gyro control's encoder limits.
pub fn reset_angle(
    check: &Checker,
    key: &str,
    v: &Option<Spanned<f64>>,
) -> Result<f64, FixtureError> {
    let Some(v) = v else { return Ok(125.0) };
    let a = *v.get_ref();
    let (lo, hi) = GYRO_LIMITS_DEG;
    if !(a > lo && a < hi) {
        return Err(check.invalid(
            v.span(),
            format!("{key} = {a} is outside the tail's reach under control: give an angle between {lo} and {hi} degrees"),
        ));
    }
    Ok(a)
}

/// Seconds within `(0, max]`.
pub fn seconds(
    check: &Checker,
    key: &str,
    v: &Option<Spanned<f64>>,
    default: f64,
    max: f64,
) -> Result<f64, FixtureError> {
    match v {
        None => Ok(default),
        Some(v) => check.range(key, v, 0.0, false, max),
    }
}
