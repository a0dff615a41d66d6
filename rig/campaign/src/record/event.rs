//! The kinds of event a run journals, as Rust types: the one definition that
//! the runner writes and every reader (resume, report, calibration, the
//! daemon) reads. `schema/journal.schema.json` is generated from these types
//! and a test keeps it current. Like Bluesky's event model, a run opens with
//! a start document naming everything it depends on, then one document per
//! thing that happened, and closes with a stop document (finished, failed or
//! interrupted).

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// One thing that happened in a run.
// Events are made one at a time and written straight to the journal; a
// trial's being the largest costs nothing worth a Box in every match.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum Event {
    /// The run began: what it runs, on what, with which seed and software,
    /// and the content hash of every input kept in the run directory.
    RunStarted(RunStarted),
    /// A process took the run up again after an interruption or a crash.
    RunResumed(RunResumed),
    /// The run directory's lock was left by a process that is gone (it was
    /// killed or crashed); this process took it over.
    StaleLockTakenOver(LockHolder),
    /// The journal's last line was cut short by a crash mid-write; its bytes
    /// were moved to `file` and the journal goes on from the line before.
    TornLineSetAside(TornLine),
    /// A device answered who it is.
    Device(Device),
    /// A protocol began (again, after a resume, if it had not finished).
    ProtocolStarted(ProtocolStarted),
    /// A trial finished and its result was worked out.
    TrialDone(TrialDone),
    /// One attempt at a trial failed on the link; the robot was stopped and
    /// the trial runs again (or, with no attempt left, the run stops). A
    /// trial is done only by its `trial_done`.
    TrialAttemptFailed(TrialAttemptFailed),
    /// The readings of one dyno-sweep point.
    DynoPoint(DynoPoint),
    /// A data file was written whole inside the run directory.
    FileWritten(FileWritten),
    /// The operator was asked something during a trial: what, the answer,
    /// where the answer came from and when (or that none came in time).
    OperatorAnswered(OperatorAnswered),
    /// A protocol ran to its end.
    ProtocolDone(ProtocolDone),
    /// A protocol stopped on an error.
    ProtocolFailed(ProtocolFailed),
    /// The run was interrupted (Ctrl-C, SIGTERM, a cancelled job) and the
    /// hardware made safe.
    Interrupted(Interrupted),
    /// The run stopped on an error.
    RunFailed(RunFailed),
    /// One acceptance limit of the campaign was checked on the run's
    /// results, after its last protocol (`rig/campaign/src/limits.rs`).
    LimitChecked(LimitChecked),
    /// Every protocol ran.
    RunFinished(RunFinished),
}

impl Event {
    /// The event's `type` as written in the journal.
    pub fn name(&self) -> &'static str {
        match self {
            Event::RunStarted(_) => "run_started",
            Event::RunResumed(_) => "run_resumed",
            Event::StaleLockTakenOver(_) => "stale_lock_taken_over",
            Event::TornLineSetAside(_) => "torn_line_set_aside",
            Event::Device(_) => "device",
            Event::ProtocolStarted(_) => "protocol_started",
            Event::TrialDone(_) => "trial_done",
            Event::TrialAttemptFailed(_) => "trial_attempt_failed",
            Event::DynoPoint(_) => "dyno_point",
            Event::FileWritten(_) => "file_written",
            Event::OperatorAnswered(_) => "operator_answered",
            Event::ProtocolDone(_) => "protocol_done",
            Event::ProtocolFailed(_) => "protocol_failed",
            Event::Interrupted(_) => "interrupted",
            Event::RunFailed(_) => "run_failed",
            Event::LimitChecked(_) => "limit_checked",
            Event::RunFinished(_) => "run_finished",
        }
    }
}

/// The start document.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RunStarted {
    /// The campaign's name.
    pub campaign: String,
    /// The station's name.
    pub station: String,
    /// The seed of everything random on an emulated station.
    pub seed: u64,
    /// Whether the run's clock is virtual (every device emulated).
    pub virtual_time: bool,
    /// The rig's version.
    pub rig_version: String,
    /// The git commit the rig was built from ("unknown" outside a checkout).
    pub git_commit: String,
    /// Every input the run keeps a copy of, with its hash.
    pub inputs: Vec<InputFile>,
    /// The protocols planned, in order, with their steps.
    pub planned: Vec<PlannedProtocol>,
}

/// An input file kept in the run directory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct InputFile {
    /// What it is: `campaign`, `station`, `robot`, `robot_motor`, `layout`,
    /// `dyno_motor` or `claims`.
    pub role: String,
    /// Where it was read from when the run started (absolute where known).
    pub source: String,
    /// Its copy, relative to the run directory.
    pub file: String,
    /// SHA-256 (hex) of the copy's bytes. A copy whose file paths were
    /// rewritten to point inside the run hashes differently from its source.
    pub sha256: String,
    /// SHA-256 (hex) of the source's bytes as read.
    pub source_sha256: String,
}

/// A protocol as planned.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct PlannedProtocol {
    /// Its name.
    pub protocol: String,
    /// Its kind.
    pub kind: String,
    /// Trials (or sweep points) it plans.
    pub steps: usize,
}

/// A resume.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RunResumed {
    /// Trials already in the journal.
    pub trials_done_before: usize,
    /// The resuming rig's version.
    pub rig_version: String,
    /// The resuming rig's git commit.
    pub git_commit: String,
    /// Things the resume noticed and went on despite (a source file edited
    /// since the run started: the run keeps to its own copy).
    pub notes: Vec<String>,
}

/// Who held (or holds) a run directory's lock.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct LockHolder {
    /// Process id.
    pub pid: u32,
    /// Host name.
    pub host: String,
    /// When it took the lock (UTC).
    pub since_utc: String,
}

/// A torn journal line, set aside.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TornLine {
    /// Its line number in the journal.
    pub line: u64,
    /// How many bytes of it were written.
    pub bytes: usize,
    /// Where they were moved, relative to the run directory.
    pub file: String,
}

/// A device's identification.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Device {
    /// Its role: `robot` or `dynamometer`.
    pub role: String,
    /// Its radio address, for a robot.
    pub address: Option<u16>,
    /// What it answered.
    pub id: String,
}

/// A protocol beginning.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ProtocolStarted {
    /// The protocol.
    pub protocol: String,
    /// Its kind.
    pub kind: String,
    /// Its steps.
    pub steps: usize,
}

/// One step of a slope bisection: the angle tried and what the robot did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SlopeStep {
    /// Slope angle, degrees.
    pub angle_deg: f64,
    /// `climbed`, `held` or `slid`.
    pub outcome: String,
}

/// A finished trial.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TrialDone {
    /// The protocol.
    pub protocol: String,
    /// Its kind (`free-fall`, `tail-step`, `open-loop-battery`,
    /// `closed-loop-battery`, `slope-friction`, `turn-path`).
    pub kind: String,
    /// The trial's index in the protocol, from 0.
    pub trial: usize,
    /// Leg frequency, Hz, where the protocol sets one.
    pub leg_hz: Option<f64>,
    /// Commanded turn, degrees, where the protocol sets one.
    pub command_deg: Option<f64>,
    /// Repeat number within its condition, from 0.
    pub repeat: Option<u32>,
    /// The headline number (null when the telemetry gave none).
    pub result: Option<f64>,
    /// Its unit (`deg/s`, `deg`, `s`, `dimensionless`).
    pub unit: String,
    /// Whether the tail hit its stop, where that is measured.
    pub hit_stop: Option<bool>,
    /// Other numbers, each named with its unit (`reach_time_s`); a number
    /// the trial could not give is left out.
    pub extra: BTreeMap<String, f64>,
    /// The trial's own seed (mixed from the run's, the protocol's position
    /// and the trial's index).
    pub seed: u64,
    /// The telemetry file, relative to the run directory, for robot trials.
    pub file: Option<String>,
    /// Telemetry samples read back.
    pub samples: Option<usize>,
    /// Every step of a slope bisection.
    pub steps: Option<Vec<SlopeStep>>,
    /// How the telemetry read-back went on the link, for robot trials.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub readback: Option<ReadbackStats>,
    /// How a turn-path trial turned (`legs`, `tail-open-loop`,
    /// `tail-closed-loop`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub method: Option<String>,
    /// The tracker's file of a turn-path trial, relative to the run
    /// directory (docs/tracker-format.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub track_file: Option<String>,
}

/// How one trial's telemetry read-back went (the driver's rule is in
/// `rig/devices/src/readback.rs`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ReadbackStats {
    /// FLASH_READBACK requests sent, resends included.
    pub requests: u32,
    /// Requests the radio reported delivered.
    pub delivered: u32,
    /// Telemetry packets received.
    pub packets: u64,
    /// Packets discarded: an index outside the request, or a value that
    /// cannot be.
    pub discarded: u64,
    /// Indices that came with differing copies.
    pub conflicting: u32,
    /// Frames the decoder found damaged meanwhile.
    pub damaged_frames: u64,
    /// Bytes it skipped outside any frame meanwhile.
    #[serde(default)]
    pub skipped_bytes: u64,
    /// Whether every sample needed two agreeing copies.
    pub confirmed_by_copies: bool,
    /// Bytes received during the read-back.
    pub bytes: u64,
    /// How long it took, s (on the run's clock).
    pub seconds: f64,
    /// Share of the serial line's capacity the incoming bytes filled, on a
    /// serial station.
    pub line_fill: Option<f64>,
}

/// One reading of a dyno-sweep point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct DynoReading {
    /// Reading number at the point, from 0.
    pub reading: usize,
    /// Time since the sweep began, s.
    pub time_s: f64,
    /// Shaft speed, rpm.
    pub speed_rpm: f64,
    /// Shaft torque, N·m.
    pub torque_n_m: f64,
    /// `Clockwise`, `CounterClockwise` or `Alarm`.
    pub direction: String,
}

/// The readings of one sweep point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct DynoPoint {
    /// The protocol.
    pub protocol: String,
    /// Point number, from 0.
    pub point: usize,
    /// `speed` or `torque` (what the controller held).
    pub mode: String,
    /// Its set point: rpm in speed mode, the sweep's torque unit in torque
    /// mode.
    pub setpoint: f64,
    /// The readings.
    pub readings: Vec<DynoReading>,
}

/// A data file written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct FileWritten {
    /// Relative to the run directory.
    pub path: String,
    /// SHA-256 (hex) of its bytes.
    pub sha256: String,
    /// Its length in bytes.
    pub bytes: u64,
}

/// A protocol that ran to its end.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ProtocolDone {
    /// The protocol.
    pub protocol: String,
    /// Its kind.
    pub kind: String,
    /// Trials or points it ran (in all, across resumes).
    pub steps: usize,
    /// For a dyno sweep: the controller's identification.
    pub device: Option<String>,
    /// For a dyno sweep: its readings file.
    pub file: Option<String>,
    /// For a dyno sweep: how many readings.
    pub readings: Option<usize>,
}

/// A protocol stopped by an error.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ProtocolFailed {
    /// The protocol.
    pub protocol: String,
    /// Its kind.
    pub kind: String,
    /// What went wrong.
    pub error: String,
}

/// An interruption, and what was done to make the hardware safe.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Interrupted {
    /// What was running.
    pub during: String,
    /// Whether the robot acknowledged the stop, where a robot ran.
    pub robot_stopped: Option<bool>,
    /// Whether the twin's motors are off, on an emulated station.
    pub motors_off: Option<bool>,
    /// Whether the dynamometer released its brake, where a sweep ran.
    pub brake_released: Option<bool>,
}

/// One prompt to the operator during a trial attempt, and its answer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct OperatorAnswered {
    /// The protocol's name.
    pub protocol: String,
    /// The trial's index in its protocol.
    pub trial: usize,
    /// The attempt at the trial, from 1.
    pub attempt: u32,
    /// The prompt as the operator saw it.
    pub prompt: String,
    /// The answers it allowed (`done` for an instruction).
    pub choices: Vec<String>,
    /// The answer given; none when nobody answered in time.
    pub answer: Option<String>,
    /// Where the answer came from (`browser`, `terminal`, `http client`);
    /// for a prompt with no answer, why (`none: timed out`, `none:
    /// withdrawn (the run stopped)`).
    pub source: Option<String>,
    /// When the prompt was shown (UTC).
    pub asked_utc: String,
    /// When it was answered, or given up on (UTC).
    pub closed_utc: String,
}

/// A failed attempt at a trial.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TrialAttemptFailed {
    /// The protocol's name.
    pub protocol: String,
    /// The trial's index in its protocol.
    pub trial: usize,
    /// Which attempt failed, from 1.
    pub attempt: u32,
    /// Attempts the station's policy allows.
    pub attempts: u32,
    /// What failed.
    pub error: String,
    /// Whether the robot acknowledged the stop sent after the failure.
    pub robot_stopped: bool,
    /// Seconds waited before the next attempt (none after the last).
    pub retry_after_s: Option<f64>,
    /// The attempt's telemetry, kept, when it read any back.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub file: Option<String>,
}

/// A run stopped by an error.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RunFailed {
    /// What went wrong.
    pub error: String,
}

/// One acceptance limit checked on one condition (or on the claims).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct LimitChecked {
    /// The protocol, or none for a limit on the report's claims.
    pub protocol: Option<String>,
    /// The condition judged, in words (`10 Hz, 60°`), or the claim's id.
    pub condition: String,
    /// The limit as the campaign states it (`rms <= 6 deg`).
    pub limit: String,
    /// The measured value, where there is one number.
    pub value: Option<f64>,
    /// The measured 95 % interval, for a limit on an interval.
    pub interval: Option<[f64; 2]>,
    /// The value's unit.
    pub unit: String,
    /// Whether the run holds the limit.
    pub passed: bool,
    /// What was measured against what was allowed, in one sentence.
    pub message: String,
    /// The campaign's reason for the limit, where it gives one.
    pub why: Option<String>,
}

/// The stop document of a run that finished.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RunFinished {
    /// Protocols run.
    pub protocols: usize,
    /// Seconds the run's clock advanced in the process that finished it
    /// (robot time on a virtual-time station; since its resume, if resumed).
    pub elapsed_s: f64,
}
