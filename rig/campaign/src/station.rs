//! Station files (`fixtures/stations/*.toml`): which device plays each role
//! of an experiment and how to reach it. A role is emulated (a twin in this
//! process, with a seed and optional faults) or on a serial port (the lab's
//! radio or controller). The emulated station is the default, so campaigns
//! run on a fresh machine with nothing attached.

use crate::fixtures::{
    Checker, FixtureError, Motor, Robot, load_layout, load_motor, load_robot, parse, read,
    relative_to,
};
use crate::location::LineColumn;
use rig_emulator::{DynoFaults, FaultConfig};
use rig_model::Integration;
use rig_wire::{ApiMode, Layout};
use serde::Deserialize;
use std::path::{Path, PathBuf};
use std::time::Duration;
use toml::Spanned;

/// The station every command uses unless told otherwise.
pub const DEFAULT_STATION: &str = "fixtures/stations/emulated.toml";

/// The station a campaign runs on when neither it nor the command line
/// names one: the shipped emulated station of the clone the campaign is in
/// (`fixtures/stations/emulated.toml` in the nearest folder above the
/// campaign file that has one), else the one under the current folder.
pub fn default_station(campaign_file: &Path) -> PathBuf {
    let start = std::path::absolute(campaign_file).unwrap_or_else(|_| campaign_file.to_path_buf());
    start
        .ancestors()
        .skip(1)
        .map(|dir| dir.join(DEFAULT_STATION))
        .find(|p| p.is_file())
        .unwrap_or_else(|| PathBuf::from(DEFAULT_STATION))
}

/// A validated station.
#[derive(Debug, Clone)]
pub struct Station {
    /// Its name.
    pub name: String,
    /// The file it came from.
    pub source: PathBuf,
    /// The file's text, kept for the run store.
    pub text: String,
    /// The robot, if the station has one.
    pub robot: Option<RobotRole>,
    /// The dynamometer, if the station has one.
    pub dynamometer: Option<DynoRole>,
    /// The tracker (position on the floor), if the station has one: an
    /// emulated robot gets an emulated camera unless the file says
    /// otherwise.
    pub tracker: Option<crate::tracker_role::TrackerRole>,
    /// Run on the wall clock even when every device is emulated (a demo, or
    /// a test that must interrupt a run part-way).
    pub wall_clock: bool,
    /// Who does the operator's part of a trial.
    pub operator: OperatorRole,
}

/// Who does the operator's steps (hold the robot up, set the slope, say
/// what it did), and how long a person has to answer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OperatorRole {
    /// A person answers (always on a real robot; on the emulated station
    /// when `[operator] who = "person"`, to rehearse the prompts: the twin's
    /// environment still follows the protocol, and the person's answer is
    /// the one used and journaled).
    pub person: bool,
    /// How long a prompt waits for its answer before the trial fails and
    /// the run stops with the robot stopped (`operator.timeout_s`).
    pub timeout: Duration,
}

/// How long a prompt waits for a person by default: time to walk to the
/// bench, set a slope stage and come back.
pub const DEFAULT_OPERATOR_TIMEOUT: Duration = Duration::from_secs(600);

/// How to reach a serial device.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SerialPort {
    /// Port path.
    pub port: String,
    /// Baud rate.
    pub baud: u32,
}

/// Where the robot is.
#[derive(Debug, Clone)]
pub enum RobotLocation {
    /// The firmware twin, in process.
    Emulated {
        /// Seed of its noise and friction (the campaign's seed is mixed in).
        seed: u64,
        /// Faults to inject.
        faults: FaultConfig,
        /// How its physics is integrated (`robot.fixed_step_us` for the
        /// fixed-step reference; adaptive otherwise).
        integration: Integration,
    },
    /// Through the lab's radio.
    Serial(SerialPort),
}

/// The robot role.
#[derive(Debug, Clone)]
pub struct RobotRole {
    /// Where it is.
    pub location: RobotLocation,
    /// Its description (physics, for the twin and for model predictions).
    pub robot: Robot,
    /// Its telemetry layout.
    pub layout: Layout,
    /// Where the layout came from: a shipped layout's name, or its file.
    pub layout_source: LayoutSource,
    /// Its radio address.
    pub address: u16,
    /// The radios' API mode.
    pub api_mode: ApiMode,
    /// How often a trial whose link failed is tried, and the wait between.
    pub retry: RetryPolicy,
}

/// How a trial whose link failed is run again.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RetryPolicy {
    /// Attempts at one trial, the first included (`robot.trial_attempts`).
    pub attempts: u32,
    /// Wait after a failed attempt (`robot.retry_backoff_s`); doubled after
    /// each further failure of the same trial.
    pub backoff: Duration,
}

impl RetryPolicy {
    /// The wait after failed attempt `attempt` (from 1): the backoff,
    /// doubled for each failure before it (at most 64 times the backoff).
    pub fn wait_after(&self, attempt: u32) -> Duration {
        self.backoff * 2u32.saturating_pow(attempt.saturating_sub(1)).min(64)
    }
}

impl Default for RetryPolicy {
    /// Three attempts, 1 s apart, then 2 s.
    fn default() -> Self {
        RetryPolicy {
            attempts: 3,
            backoff: Duration::from_secs(1),
        }
    }
}

/// Most attempts a station may give one trial.
pub const MAX_TRIAL_ATTEMPTS: i64 = 20;

/// Where a telemetry layout came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LayoutSource {
    /// A layout shipped with the rig, by name.
    Builtin(String),
    /// A descriptor file.
    File(PathBuf),
}

/// Where the dynamometer is.
#[derive(Debug, Clone)]
pub enum DynoLocation {
    /// The dynamometer twin, in process.
    Emulated {
        /// Seed of its reading noise.
        seed: u64,
        /// Faults to inject.
        faults: DynoFaults,
        /// The motor on its stand (with its electrical constants).
        motor: Motor,
    },
    /// A DSP6001-compatible controller on a serial port.
    Serial(SerialPort),
}

/// The dynamometer role.
#[derive(Debug, Clone)]
pub struct DynoRole {
    /// Where it is.
    pub location: DynoLocation,
}

impl Station {
    /// Whether every device is emulated, so the run can use virtual time.
    pub fn all_emulated(&self) -> bool {
        let robot = self
            .robot
            .as_ref()
            .is_none_or(|r| matches!(r.location, RobotLocation::Emulated { .. }));
        let dyno = self
            .dynamometer
            .as_ref()
            .is_none_or(|d| matches!(d.location, DynoLocation::Emulated { .. }));
        robot && dyno
    }

    /// Whether the run can use virtual time: every device emulated and the
    /// station does not ask for the wall clock.
    pub fn virtual_time(&self) -> bool {
        self.all_emulated() && !self.wall_clock
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawStation {
    name: String,
    #[serde(default)]
    #[allow(dead_code)]
    description: String,
    robot: Option<RawRobotRole>,
    dynamometer: Option<RawDynoRole>,
    tracker: Option<crate::tracker_role::RawTrackerRole>,
    clock: Option<Spanned<String>>,
    operator: Option<RawOperator>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawOperator {
    who: Option<Spanned<String>>,
    timeout_s: Option<Spanned<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRobotRole {
    kind: Spanned<String>,
    robot: Option<Spanned<String>>,
    layout: Option<Spanned<String>>,
    address: Option<Spanned<i64>>,
    api_mode: Option<Spanned<i64>>,
    seed: Option<u64>,
    port: Option<Spanned<String>>,
    baud: Option<Spanned<i64>>,
    faults: Option<RawRobotFaults>,
    trial_attempts: Option<Spanned<i64>>,
    retry_backoff_s: Option<Spanned<f64>>,
    fixed_step_us: Option<Spanned<f64>>,
    integration_rtol: Option<Spanned<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRobotFaults {
    drop_frames: Option<Spanned<f64>>,
    corrupt_bytes: Option<Spanned<f64>>,
    reply_delay_ms: Option<u64>,
    reset_after_s: Option<Spanned<f64>>,
    #[serde(default)]
    silent: bool,
    flip_length: Option<Spanned<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDynoRole {
    kind: Spanned<String>,
    motor: Option<Spanned<String>>,
    seed: Option<u64>,
    port: Option<Spanned<String>>,
    baud: Option<Spanned<i64>>,
    faults: Option<RawDynoFaults>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDynoFaults {
    alarm_after_s: Option<Spanned<f64>>,
    silent_after_s: Option<Spanned<f64>>,
}

const KINDS: &str = "\"emulated\" or \"serial\"";

fn seconds(
    check: &Checker,
    key: &str,
    v: &Option<Spanned<f64>>,
) -> Result<Option<Duration>, FixtureError> {
    v.as_ref()
        .map(|v| {
            check
                .range(key, v, 0.0, true, 1e6)
                .map(Duration::from_secs_f64)
        })
        .transpose()
}

/// The `[operator]` table: a real robot always has a person; the twin
/// plays the operator on the emulated station unless a person is asked for.
fn operator_role(
    check: &Checker,
    raw: Option<&RawOperator>,
    robot: Option<&RobotRole>,
) -> Result<OperatorRole, FixtureError> {
    let real = robot.is_some_and(|r| matches!(r.location, RobotLocation::Serial(_)));
    let person = match raw.and_then(|o| o.who.as_ref()) {
        None => real,
        Some(who) => match who.get_ref().as_str() {
            "person" => true,
            "twin" if real => {
                return Err(check.invalid(
                    who.span(),
                    "operator.who = \"twin\" needs an emulated robot: a robot on a serial port is handled by a person; give \"person\" or leave it out".to_string(),
                ));
            }
            "twin" => false,
            other => {
                return Err(check.invalid(
                    who.span(),
                    format!(
                        "operator.who = \"{}\" is unknown: give \"person\" (prompts in the console and the daemon's web page) or \"twin\" (the emulated robot's environment plays the operator)",
                        crate::plan::shown(other)
                    ),
                ));
            }
        },
    };
    let timeout = match raw.and_then(|o| o.timeout_s.as_ref()) {
        None => DEFAULT_OPERATOR_TIMEOUT,
        Some(t) => {
            Duration::from_secs_f64(check.range("operator.timeout_s", t, 1.0, true, 86_400.0)?)
        }
    };
    Ok(OperatorRole { person, timeout })
}

fn serial(
    check: &Checker,
    role: &str,
    kind: &Spanned<String>,
    port: &Option<Spanned<String>>,
    baud: &Option<Spanned<i64>>,
    default_baud: u32,
) -> Result<SerialPort, FixtureError> {
    let port = port.as_ref().ok_or_else(|| {
        check.invalid(
            kind.span(),
            format!("{role}.port is missing: a serial {role} needs the port it is on, e.g. port = \"/dev/ttyUSB0\""),
        )
    })?;
    let baud = match baud {
        None => default_baud,
        Some(b) => {
            let v = *b.get_ref();
            // Checked as given, before any narrowing: 4295024896 must not
            // wrap round to 57600.
            if !u32::try_from(v).is_ok_and(|b| rig_devices::transport::COMMON_BAUDS.contains(&b)) {
                return Err(check.invalid(
                    b.span(),
                    format!(
                        "{role}.baud = {v} is not a rate these devices use: give one of {:?}",
                        rig_devices::transport::COMMON_BAUDS
                    ),
                ));
            }
            v as u32
        }
    };
    Ok(SerialPort {
        port: port.get_ref().clone(),
        baud,
    })
}

/// Robot and motor files a station names are relative to it; left out, they
/// are the shipped ones beside `fixtures/stations/`.
const DEFAULT_ROBOT: &str = "../robots/taylroach.toml";
const DEFAULT_MOTOR: &str = "../motors/didel-superslicks-7mm.toml";

/// A file the station names that cannot be read, told at the key that
/// names it (or, for a default, at the role's table) so the station's own
/// line and key are in the message.
fn located(
    check: &Checker,
    e: FixtureError,
    key_span: Option<std::ops::Range<usize>>,
    table_span: std::ops::Range<usize>,
    key: &str,
) -> FixtureError {
    match e {
        FixtureError::Read { path, error } => match key_span {
            Some(span) => check.invalid(
                span,
                format!(
                    "{key}: {}: cannot read: {}{}",
                    path.display(),
                    crate::fixtures::reason(&error),
                    crate::fixtures::read_hint(&error)
                ),
            ),
            None => check.invalid(
                table_span,
                format!(
                    "{key} is not given, and its default {} cannot be read ({}): give {key} = \"path/to/file.toml\"",
                    path.display(),
                    crate::fixtures::reason(&error)
                ),
            ),
        },
        other => other,
    }
}

/// The twin's integration: adaptive (at `robot.integration_rtol`, default
/// 1e-9), or with `robot.fixed_step_us` the fixed-step reference (slow: for
/// checking the adaptive integration). The step must divide the firmware's
/// 1 ms tick.
fn integration(
    check: &Checker,
    step_us: Option<&Spanned<f64>>,
    rtol: Option<&Spanned<f64>>,
) -> Result<Integration, FixtureError> {
    match (step_us, rtol) {
        (Some(_), Some(rtol)) => Err(check.invalid(
            rtol.span(),
            "robot.integration_rtol is for the adaptive integration, and robot.fixed_step_us asks for fixed steps: give one of them".to_string(),
        )),
        (None, None) => Ok(Integration::default()),
        (None, Some(rtol)) => {
            let v = check.range("robot.integration_rtol", rtol, 1e-13, true, 1e-3)?;
            Ok(Integration::Adaptive(rig_model::ode::Tolerance {
                rtol: v,
                atol: v * 1e-3,
            }))
        }
        (Some(step), None) => {
            let v = check.range("robot.fixed_step_us", step, 0.1, true, 100.0)?;
            let per_tick = 1000.0 / v;
            if (per_tick - per_tick.round()).abs() > 1e-9 {
                return Err(check.invalid(
                    step.span(),
                    format!(
                        "robot.fixed_step_us = {v} does not divide the firmware's 1 ms tick: give 1000 µs over a whole number (1, 2, 5, 10, …)"
                    ),
                ));
            }
            Ok(Integration::Fixed(v * 1e-6))
        }
    }
}

fn robot_role(check: &Checker, path: &Path, raw: &RawRobotRole) -> Result<RobotRole, FixtureError> {
    let location = match raw.kind.get_ref().as_str() {
        "emulated" => {
            let f = raw.faults.as_ref();
            let fraction = |key: &str, v: Option<&Spanned<f64>>| {
                v.map_or(Ok(0.0), |v| check.range(key, v, 0.0, true, 1.0))
            };
            let faults = FaultConfig {
                drop_frames: fraction(
                    "robot.faults.drop_frames",
                    f.and_then(|f| f.drop_frames.as_ref()),
                )?,
                corrupt_bytes: fraction(
                    "robot.faults.corrupt_bytes",
                    f.and_then(|f| f.corrupt_bytes.as_ref()),
                )?,
                reply_delay: Duration::from_millis(f.and_then(|f| f.reply_delay_ms).unwrap_or(0)),
                reset_after: seconds(
                    check,
                    "robot.faults.reset_after_s",
                    &f.and_then(|f| f.reset_after_s.clone()),
                )?,
                silent: f.is_some_and(|f| f.silent),
                flip_length: fraction(
                    "robot.faults.flip_length",
                    f.and_then(|f| f.flip_length.as_ref()),
                )?,
            };
            RobotLocation::Emulated {
                seed: raw.seed.unwrap_or(1),
                faults,
                integration: integration(
                    check,
                    raw.fixed_step_us.as_ref(),
                    raw.integration_rtol.as_ref(),
                )?,
            }
        }
        "serial" => {
            if let Some(key) = raw.fixed_step_us.as_ref().or(raw.integration_rtol.as_ref()) {
                return Err(check.invalid(
                    key.span(),
                    "robot.fixed_step_us and robot.integration_rtol are for an emulated robot: a robot on a serial port has no integrator; remove them".to_string(),
                ));
            }
            RobotLocation::Serial(serial(
                check, "robot", &raw.kind, &raw.port, &raw.baud, 57600,
            )?)
        }
        other => {
            return Err(check.invalid(
                raw.kind.span(),
                format!("robot.kind = \"{other}\" is unknown: give {KINDS}"),
            ));
        }
    };
    let robot_file = relative_to(
        path,
        Path::new(raw.robot.as_ref().map_or(DEFAULT_ROBOT, |r| r.get_ref())),
    );
    let robot = load_robot(&robot_file, None).map_err(|e| {
        located(
            check,
            e,
            raw.robot.as_ref().map(|r| r.span()),
            raw.kind.span(),
            "robot.robot",
        )
    })?;
    let (layout, layout_source) = match &raw.layout {
        None => (
            Layout::builtin("taylroach-v1").expect("shipped"),
            LayoutSource::Builtin("taylroach-v1".into()),
        ),
        Some(l) => {
            let name = l.get_ref();
            if Layout::builtin(name).is_some() {
                (load_layout(name)?, LayoutSource::Builtin(name.clone()))
            } else if !name.ends_with(".toml") {
                return Err(check.invalid(
                    l.span(),
                    format!(
                        "robot.layout = {name:?} is no shipped layout: give one of {} or a descriptor file (.toml)",
                        Layout::builtin_names().join(", ")
                    ),
                ));
            } else {
                let file = relative_to(path, Path::new(name));
                (
                    load_layout(&file.display().to_string()).map_err(|e| {
                        located(check, e, Some(l.span()), raw.kind.span(), "robot.layout")
                    })?,
                    LayoutSource::File(file),
                )
            }
        }
    };
    let address = match &raw.address {
        None => 0x2052,
        Some(a) => {
            let v = *a.get_ref();
            u16::try_from(v).map_err(|_| {
                check.invalid(
                    a.span(),
                    format!("robot.address = {v} is not a 16-bit address: give 0 to 0xFFFF"),
                )
            })?
        }
    };
    let api_mode = match &raw.api_mode {
        None => ApiMode::Unescaped,
        Some(m) => u8::try_from(*m.get_ref())
            .ok()
            .and_then(ApiMode::from_number)
            .ok_or_else(|| {
                check.invalid(
                    m.span(),
                    format!("robot.api_mode = {} is invalid: give 1 or 2", m.get_ref()),
                )
            })?,
    };
    let mut retry = RetryPolicy::default();
    if let Some(a) = &raw.trial_attempts {
        let v = *a.get_ref();
        if !(1..=MAX_TRIAL_ATTEMPTS).contains(&v) {
            return Err(check.invalid(
                a.span(),
                format!(
                    "robot.trial_attempts = {v} is out of range: give 1 (no retry) to {MAX_TRIAL_ATTEMPTS}"
                ),
            ));
        }
        retry.attempts = v as u32;
    }
    if let Some(b) = &raw.retry_backoff_s {
        let v = check.range("robot.retry_backoff_s", b, 0.0, true, 600.0)?;
        retry.backoff = Duration::from_secs_f64(v);
    }
    Ok(RobotRole {
        location,
        robot,
        layout,
        layout_source,
        address,
        api_mode,
        retry,
    })
}

fn dyno_role(check: &Checker, path: &Path, raw: &RawDynoRole) -> Result<DynoRole, FixtureError> {
    let location = match raw.kind.get_ref().as_str() {
        "emulated" => {
            let motor_file = relative_to(
                path,
                Path::new(raw.motor.as_ref().map_or(DEFAULT_MOTOR, |m| m.get_ref())),
            );
            let motor = load_motor(&motor_file).map_err(|e| {
                located(
                    check,
                    e,
                    raw.motor.as_ref().map(|m| m.span()),
                    raw.kind.span(),
                    "dynamometer.motor",
                )
            })?;
            if motor.electrical.is_none() {
                let span = raw.motor.as_ref().map_or(raw.kind.span(), |m| m.span());
                return Err(check.invalid(
                    span,
                    format!(
                        "dynamometer.motor: {} has no [electrical] section, which the dynamometer twin needs",
                        motor_file.display()
                    ),
                ));
            }
            let f = raw.faults.as_ref();
            DynoLocation::Emulated {
                seed: raw.seed.unwrap_or(1),
                faults: DynoFaults {
                    alarm_after: seconds(
                        check,
                        "dynamometer.faults.alarm_after_s",
                        &f.and_then(|f| f.alarm_after_s.clone()),
                    )?,
                    silent_after: seconds(
                        check,
                        "dynamometer.faults.silent_after_s",
                        &f.and_then(|f| f.silent_after_s.clone()),
                    )?,
                },
                motor,
            }
        }
        "serial" => DynoLocation::Serial(serial(
            check,
            "dynamometer",
            &raw.kind,
            &raw.port,
            &raw.baud,
            19200,
        )?),
        other => {
            return Err(check.invalid(
                raw.kind.span(),
                format!("dynamometer.kind = \"{other}\" is unknown: give {KINDS}"),
            ));
        }
    };
    Ok(DynoRole { location })
}

/// Parse and validate a station from `text`; `path` names it and anchors
/// the relative paths inside it.
pub fn parse_station(path: &Path, text: &str) -> Result<Station, FixtureError> {
    let raw: RawStation = parse(path, text)?;
    let check = Checker { path, text };
    if raw.robot.is_none() && raw.dynamometer.is_none() {
        return Err(FixtureError::Invalid {
            path: path.to_path_buf(),
            at: LineColumn { line: 1, column: 1 },
            message: "the station has no devices: give a [robot] or a [dynamometer] table".into(),
        });
    }
    let wall_clock = match &raw.clock {
        None => false,
        Some(c) => match c.get_ref().as_str() {
            "virtual" => false,
            "wall" => true,
            other => {
                return Err(check.invalid(
                    c.span(),
                    format!("clock = \"{other}\" is unknown: give \"virtual\" or \"wall\""),
                ));
            }
        },
    };
    let robot = raw
        .robot
        .as_ref()
        .map(|r| robot_role(&check, path, r))
        .transpose()?;
    let operator = operator_role(&check, raw.operator.as_ref(), robot.as_ref())?;
    let tracker = match &raw.tracker {
        Some(t) => Some(crate::tracker_role::tracker_role(&check, path, t)?),
        None => robot
            .as_ref()
            .filter(|r| matches!(r.location, RobotLocation::Emulated { .. }))
            .map(|_| crate::tracker_role::TrackerRole::Emulated(Default::default())),
    };
    Ok(Station {
        wall_clock,
        operator,
        tracker,
        name: raw.name,
        source: path.to_path_buf(),
        text: text.to_string(),
        robot,
        dynamometer: raw
            .dynamometer
            .as_ref()
            .map(|d| dyno_role(&check, path, d))
            .transpose()?,
    })
}

/// Hand every file that loading the station at `path` reads to `gate`
/// before it is read: the station, its robot file, the motor that file
/// names, a layout file, the dynamometer's motor. The daemon confines each
/// to its allowed folders this way, so no file outside them is ever opened
/// (and none of its content can appear in an answer).
pub fn gate_station_files(
    path: &Path,
    gate: &mut dyn FnMut(&Path) -> Result<(), String>,
) -> Result<(), String> {
    let table = |file: &Path| -> Result<toml::Table, String> {
        let text = read(file).map_err(|e| e.to_string())?;
        toml::from_str(&text).map_err(|e| {
            format!(
                "{}: not a TOML table ({})",
                file.display(),
                e.message().trim()
            )
        })
    };
    let text_at =
        |t: &toml::Table, key: &str| t.get(key).and_then(|v| v.as_str()).map(String::from);
    gate(path)?;
    let station = table(path)?;
    if let Some(robot) = station.get("robot").and_then(|v| v.as_table()) {
        let robot_file = relative_to(
            path,
            Path::new(&text_at(robot, "robot").unwrap_or_else(|| DEFAULT_ROBOT.into())),
        );
        gate(&robot_file)?;
        if let Some(motor) = text_at(&table(&robot_file)?, "motor") {
            gate(&relative_to(&robot_file, Path::new(&motor)))?;
        }
        if let Some(layout) = text_at(robot, "layout")
            && Layout::builtin(&layout).is_none()
        {
            gate(&relative_to(path, Path::new(&layout)))?;
        }
    }
    if let Some(dyno) = station.get("dynamometer").and_then(|v| v.as_table())
        && text_at(dyno, "kind").as_deref() == Some("emulated")
    {
        let motor = text_at(dyno, "motor").unwrap_or_else(|| DEFAULT_MOTOR.into());
        gate(&relative_to(path, Path::new(&motor)))?;
    }
    Ok(())
}

/// The serial ports a station file names, as `(key, port)`, read from its
/// text without opening anything (the daemon vets them before a run).
pub fn serial_ports(path: &Path) -> Result<Vec<(String, String)>, String> {
    let text = read(path).map_err(|e| e.to_string())?;
    let station: toml::Table = toml::from_str(&text).map_err(|e| {
        format!(
            "{}: not a TOML table ({})",
            path.display(),
            e.message().trim()
        )
    })?;
    let mut ports = Vec::new();
    for role in ["robot", "dynamometer"] {
        if let Some(port) = station
            .get(role)
            .and_then(|r| r.as_table())
            .filter(|r| r.get("kind").and_then(|k| k.as_str()) == Some("serial"))
            .and_then(|r| r.get("port"))
            .and_then(|p| p.as_str())
        {
            ports.push((format!("{role}.port"), port.to_string()));
        }
    }
    Ok(ports)
}

/// Read a station file.
pub fn load_station(path: &Path) -> Result<Station, FixtureError> {
    parse_station(path, &read(path)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn root() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
    }

    #[test]
    fn the_shipped_emulated_station_loads() {
        let s = load_station(&root().join(DEFAULT_STATION)).unwrap();
        assert!(s.all_emulated());
        assert!(s.robot.is_some() && s.dynamometer.is_some());
    }

    fn station_error(text: &str) -> String {
        let path = root().join("fixtures/stations/test.toml");
        parse_station(&path, text).unwrap_err().to_string()
    }

    #[test]
    fn serial_roles_need_a_port_and_a_real_baud() {
        let e = station_error("name = \"x\"\n[dynamometer]\nkind = \"serial\"\n");
        assert!(
            e.contains("test.toml:3:8: dynamometer.port is missing"),
            "{e}"
        );
        let e = station_error(
            "name = \"x\"\n[robot]\nkind = \"serial\"\nport = \"/dev/x\"\nbaud = 1234\n",
        );
        assert!(
            e.contains("test.toml:5:8: robot.baud = 1234 is not a rate"),
            "{e}"
        );
    }

    #[test]
    fn wrong_types_and_kinds_name_their_key() {
        let e = station_error("name = \"x\"\n[dynamometer]\nkind = \"serial\"\nport = 3\n");
        assert!(
            e.contains("test.toml:4:8: dynamometer.port: invalid type"),
            "{e}"
        );
        let e = station_error("name = \"x\"\n[robot]\nkind = \"wireless\"\n");
        assert!(
            e.contains("robot.kind = \"wireless\" is unknown: give \"emulated\" or \"serial\""),
            "{e}"
        );
        let e = station_error("name = \"x\"\n");
        assert!(e.contains("no devices"), "{e}");
    }
}
