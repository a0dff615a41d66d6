//! The bench a campaign runs on, and one trial on it: connecting the robot
//! (a fresh firmware twin per trial on the emulated station, so a trial is
//! the same whenever it runs; the lab's radio once for the whole run),
//! the operator's hands (the twin's environment, or a person at the console),
//! and the command sequence of a robot trial and of a slope bisection.

use crate::operator::{Desk, Person, Terminal};
use crate::protocols::slope::{Bisection, Outcome, SlopeFriction};
use crate::protocols::{Gains, RobotTrial};
use crate::runner::RunError;
use crate::station::{RobotLocation, RobotRole, SerialPort, Station};
use rig_devices::capture::{Capture, CaptureHeader, CaptureWriter, ReplayStream, Tap};
use rig_devices::transport::{BoxedStream, open_serial};
use rig_devices::{ImageprocRobot, ReadbackProgress, Robot, RobotError, RobotLink};
use rig_emulator::serve::SharedTwin;
use rig_emulator::{Environment, RobotTwin, ServeOptions, TwinConfig, serve_robot};
use rig_wire::commands::{SetPidGains, SetSteeringGains, TailSegment};
use rig_wire::{Layout, Sample};
use std::sync::Arc;
use std::time::Duration;

/// A robot driver over whatever stream the station gives.
pub type StationRobot = ImageprocRobot<BoxedStream>;

/// The robot for one trial, and the twin behind it when emulated.
pub struct TrialRobot {
    /// The driver.
    pub robot: StationRobot,
    /// The twin, on the emulated station.
    pub twin: Option<SharedTwin>,
}

/// A step of the operator's, as the protocols need them.
pub enum Hands {
    /// The twin's environment stands in for the operator.
    Twin(SharedTwin),
    /// A person does the steps and answers; on the emulated station (a
    /// rehearsal) the twin's environment still follows the protocol.
    Person {
        /// Who is asked.
        person: Person,
        /// The twin, when the robot is emulated.
        twin: Option<SharedTwin>,
    },
}

/// Mix a campaign seed with a protocol and trial number (SplitMix64), so
/// every trial has its own reproducible seed.
pub fn trial_seed(seed: u64, protocol: usize, trial: usize) -> u64 {
    let mut z =
        seed ^ ((protocol as u64) << 40) ^ (trial as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The station's devices for the run.
pub struct Bench<'a> {
    station: &'a Station,
    serial_robot: Option<StationRobot>,
    /// Capture the serial robot's link to this file.
    pub capture: Option<std::path::PathBuf>,
    /// Play this capture instead of opening the serial robot's port.
    pub replay: Option<Arc<Capture>>,
    /// Where a person is asked (the terminal unless set).
    pub desks: Option<Vec<Arc<dyn Desk>>>,
}

fn link(role: &RobotRole) -> RobotLink {
    let mut link = RobotLink::new(role.address, role.layout.clone());
    link.api_mode = role.api_mode;
    if let RobotLocation::Serial(port) = &role.location {
        link.line_baud = Some(port.baud);
    }
    link
}

impl<'a> Bench<'a> {
    /// The devices of `station`, not yet connected.
    pub fn new(station: &'a Station) -> Self {
        Bench {
            station,
            serial_robot: None,
            capture: None,
            replay: None,
            desks: None,
        }
    }

    fn role(&self) -> Result<&'a RobotRole, RunError> {
        self.station.robot.as_ref().ok_or_else(|| {
            RunError::Station(format!(
                "station {} ({}) has no [robot], which this protocol needs",
                self.station.name,
                self.station.source.display()
            ))
        })
    }

    /// The robot for attempt `attempt` (from 1) at a trial with seed `seed`.
    /// On the emulated station every attempt is the same robot (the same
    /// twin seed, so a retried trial's physics is the one it would have had)
    /// on a link whose faults draw afresh.
    pub async fn robot(&mut self, seed: u64, attempt: u32) -> Result<TrialRobot, RunError> {
        let role = self.role()?;
        match &role.location {
            RobotLocation::Emulated {
                seed: own,
                faults,
                integration,
            } => {
                let mut config =
                    TwinConfig::new(role.robot.params, role.robot.twin, role.layout.clone());
                config.address = role.address;
                config.integration = *integration;
                config.seed = own ^ seed;
                let twin = SharedTwin::new(RobotTwin::new(config));
                let (host, radio) = tokio::io::duplex(1 << 16);
                let options = ServeOptions {
                    api_mode: role.api_mode,
                    faults: *faults,
                    fault_seed: (attempt > 1)
                        .then(|| trial_seed(own ^ seed, usize::MAX, attempt as usize)),
                    ..ServeOptions::default()
                };
                tokio::spawn(serve_robot(radio, twin.clone(), options));
                Ok(TrialRobot {
                    robot: ImageprocRobot::new(Box::new(host), link(role)),
                    twin: Some(twin),
                })
            }
            RobotLocation::Serial(port) => {
                let robot = match self.serial_robot.take() {
                    Some(r) => r,
                    None => ImageprocRobot::new(self.serial_stream(role, port)?, link(role)),
                };
                Ok(TrialRobot { robot, twin: None })
            }
        }
    }

    /// The serial robot's stream: its port (or a capture played back), with
    /// a tap writing a capture when asked.
    fn serial_stream(&self, role: &RobotRole, port: &SerialPort) -> Result<BoxedStream, RunError> {
        let stream: BoxedStream = match &self.replay {
            Some(capture) => Box::new(ReplayStream::new(capture)),
            None => Box::new(
                open_serial(&port.port, port.baud)
                    .map_err(|e| RunError::Station(format!("the robot's radio: {e}")))?,
            ),
        };
        let Some(path) = &self.capture else {
            return Ok(stream);
        };
        let header = CaptureHeader::robot(
            &port.port,
            port.baud,
            role.api_mode.number(),
            role.address,
            crate::store::utc_iso(std::time::SystemTime::now()),
        );
        let writer = CaptureWriter::create(path, &header).map_err(|e| {
            RunError::Station(format!(
                "capture {}: {} (give a file that does not exist yet)",
                path.display(),
                e.to_string().to_lowercase()
            ))
        })?;
        Ok(Box::new(Tap::host(stream, writer)))
    }

    /// Ask the robot who it is, on a connection no trial uses: its own twin
    /// on the emulated station (so the exchange shifts no trial's
    /// randomness), the radio on the lab's. Returns its address and answer.
    pub async fn identify(
        &mut self,
        attempt: u32,
    ) -> Result<Result<(u16, String), RobotError>, RunError> {
        let role = self.role()?;
        // The seed only flavours the twin's noise, which who-am-I never sees.
        let mut robot = self.robot(0, attempt).await?;
        let answer = robot.robot.who_am_i().await;
        self.give_back(robot);
        Ok(answer.map(|id| (role.address, id)))
    }

    /// Hand a serial robot back for the next trial.
    pub fn give_back(&mut self, robot: TrialRobot) {
        if robot.twin.is_none() {
            self.serial_robot = Some(robot.robot);
        }
    }

    /// The hands for a trial on `robot`: the twin's, unless the station
    /// has a person do the operator's part.
    pub fn hands(&self, robot: &TrialRobot) -> Hands {
        let operator = self.station.operator;
        match &robot.twin {
            Some(t) if !operator.person => Hands::Twin(t.clone()),
            twin => {
                let desks = self
                    .desks
                    .clone()
                    .unwrap_or_else(|| vec![Arc::new(Terminal::shared()) as Arc<dyn Desk>]);
                Hands::Person {
                    person: Person::new(desks, operator.timeout),
                    twin: twin.clone(),
                }
            }
        }
    }
}

/// Errors of a trial, before the runner names the protocol.
#[derive(Debug, thiserror::Error)]
pub enum TrialError {
    /// The robot failed.
    #[error(transparent)]
    Robot(#[from] RobotError),
    /// The operator could not be asked.
    #[error("operator: {0}")]
    Operator(#[from] std::io::Error),
    /// The link resent commands, and the telemetry then missed what the
    /// analysis needs (the actuation came too late for the recording).
    #[error("{resends} commands were sent again on the link, and then {why}")]
    LateActuation {
        /// Commands resent during the attempt.
        resends: u64,
        /// What the analysis could not find.
        why: String,
    },
}

impl Hands {
    fn set_environment(&mut self, change: impl FnOnce(&mut Environment)) {
        if let Hands::Twin(t) | Hands::Person { twin: Some(t), .. } = self {
            let mut twin = t.lock().expect("twin lock");
            let mut env = twin.environment();
            change(&mut env);
            twin.set_environment(env);
        }
    }

    /// Every prompt put to a person since the last call, for the journal.
    pub fn take_answers(&mut self) -> Vec<crate::record::OperatorAnswered> {
        match self {
            Hands::Twin(_) => Vec::new(),
            Hands::Person { person, .. } => person.take_answers(),
        }
    }

    /// Hold the robot off the ground, or put it down.
    pub async fn hold_in_air(&mut self, airborne: bool) -> Result<(), TrialError> {
        self.set_environment(|e| e.airborne = airborne);
        if let Hands::Person { person, .. } = self {
            let action = if airborne {
                "Hold the robot in the air by its body, legs free, tail clear of your hand."
            } else {
                "Put the robot back on the floor."
            };
            person.instruct(action).await?;
        }
        Ok(())
    }

    /// Set the slope stage and place the robot on it, facing uphill.
    pub async fn set_slope(&mut self, degrees: f64) -> Result<(), TrialError> {
        self.set_environment(|e| e.slope_deg = degrees);
        if let Hands::Person { person, .. } = self {
            person
                .instruct(&format!(
                    "Set the slope to {degrees:.2}° and place the robot at the mark, facing uphill."
                ))
                .await?;
        }
        Ok(())
    }

    /// What the robot did on the slope.
    pub async fn slope_outcome(&mut self) -> Result<Outcome, TrialError> {
        // A centimetre either way is movement an operator would see.
        let seen = |t: &SharedTwin| {
            let progress = t.lock().expect("twin lock").slope_progress();
            let outcome = if progress > 0.01 {
                Outcome::Climbed
            } else if progress < -0.01 {
                Outcome::Slid
            } else {
                Outcome::Held
            };
            (outcome, progress)
        };
        match self {
            Hands::Twin(t) => Ok(seen(t).0),
            Hands::Person { person, twin } => {
                let hint = twin.as_ref().map(|t| {
                    let (outcome, progress) = seen(t);
                    format!(
                        "rehearsal on the emulated robot: it {} ({:+.1} cm along the slope)",
                        outcome.name(),
                        progress * 100.0
                    )
                });
                let answer = person
                    .ask(
                        "Did the robot climb, hold its place, or slide down?",
                        &Outcome::ANSWERS,
                        hint,
                    )
                    .await?;
                Outcome::from_answer(&answer).ok_or_else(|| {
                    TrialError::Operator(std::io::Error::other(format!(
                        "{answer:?} is not an outcome"
                    )))
                })
            }
        }
    }
}

/// Set every gain of `gains`.
async fn set_gains<R: Robot + Send>(robot: &mut R, gains: &Gains) -> Result<(), RobotError> {
    robot
        .set_pid_gains(SetPidGains {
            left: gains.legs,
            right: gains.legs,
        })
        .await?;
    robot
        .set_steering_gains(SetSteeringGains {
            gains: gains.steering,
            mode: 1,
        })
        .await?;
    robot.set_tail_gains(gains.tail).await
}

/// One robot trial: gains, the operator's part, the tail parked, flash
/// erased, telemetry and the queues started together, the run, the
/// read-back, and the robot stopped. Returns the telemetry.
pub async fn robot_trial<R: Robot + Send>(
    robot: &mut R,
    hands: &mut Hands,
    gains: &Gains,
    trial: &RobotTrial,
    progress: &mut (dyn FnMut(ReadbackProgress) + Send),
) -> Result<Vec<Sample>, TrialError> {
    set_gains(robot, gains).await?;
    if trial.airborne {
        hands.hold_in_air(true).await?;
    }
    if let Some((angle, time)) = trial.reset_tail {
        robot
            .set_tail_queue(&[TailSegment::hold(angle as f32, time.as_millis() as u32)])
            .await?;
        tokio::time::sleep(time).await;
    }
    robot.erase(trial.samples).await?;
    robot.start_telemetry(trial.samples).await?;
    // Legs first, then the tail: each queue starts when it arrives, and the
    // tail's first segment holds the angle it is already at, so a resend of
    // the tail queue only runs the legs longer before the flick (the
    // protocol's margins cover one resend each). The analysis finds the
    // actuation in the telemetry, not at a fixed time.
    if !trial.moves.is_empty() {
        robot.set_move_queue(&trial.moves).await?;
    }
    robot.set_tail_queue(&trial.tail).await?;
    // Telemetry runs past the queues by its own margin.
    let recording = Duration::from_secs_f64(f64::from(trial.samples) / 150.0);
    tokio::time::sleep(recording.max(trial.duration) + Duration::from_millis(50)).await;
    let samples = robot.read_back(trial.samples, progress).await?;
    robot.stop().await?;
    if trial.airborne {
        hands.hold_in_air(false).await?;
    }
    Ok(samples)
}

/// One bisection of the slope at `leg_hz`: returns it, with every step.
pub async fn slope_trial<R: Robot + Send>(
    robot: &mut R,
    hands: &mut Hands,
    protocol: &SlopeFriction,
    leg_hz: f64,
) -> Result<Bisection, TrialError> {
    let mut bisection = Bisection::new(protocol.max_angle_deg, protocol.tolerance_deg, leg_hz);
    let run = Duration::from_secs_f64(protocol.run_s);
    while let Some(angle) = bisection.next_angle() {
        hands.set_slope(angle).await?;
        if leg_hz > 0.0 {
            robot.set_thrust_closed_loop(leg_hz, run, 0).await?;
        }
        tokio::time::sleep(run + Duration::from_millis(200)).await;
        let outcome = hands.slope_outcome().await?;
        robot.stop().await?;
        bisection.record(angle, outcome);
    }
    hands.set_slope(0.0).await?;
    Ok(bisection)
}

/// Raw telemetry as CSV: a column per layout field, named in snake_case
/// with its unit (`yaw_rate_deg_s`), numbers at full precision.
pub fn telemetry_csv(layout: &Layout, samples: &[Sample]) -> Vec<u8> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let header: Vec<String> = layout
        .fields
        .iter()
        .map(|f| crate::results::column_name(&f.name, &f.unit))
        .collect();
    let _ = w.write_record(&header);
    let mut field = String::new();
    for s in samples {
        for v in &s.values {
            field.clear();
            write_value(&mut field, *v);
            let _ = w.write_field(&field);
        }
        let _ = w.write_record(None::<&[u8]>);
    }
    w.into_inner().unwrap_or_default()
}

/// `v` as `{v}` writes it, into `out`: most telemetry values are whole
/// counts, which take a far shorter path than a float's shortest digits.
fn write_value(out: &mut String, v: f64) {
    use std::fmt::Write;
    // Exactly representable whole numbers print as integers either way
    // (−0 keeps its sign, so it takes the float path).
    if v.fract() == 0.0 && v.abs() < 1e15 && !(v == 0.0 && v.is_sign_negative()) {
        let _ = write!(out, "{}", v as i64);
    } else {
        let _ = write!(out, "{v}");
    }
}

#[cfg(test)]
mod telemetry_tests {
    use super::write_value;

    /// The short path for whole numbers writes exactly what `{v}` does.
    #[test]
    fn values_are_written_as_display_writes_them() {
        for v in [
            0.0,
            -0.0,
            1.0,
            -1.0,
            123.0,
            -32768.0,
            1e14,
            9.99e14,
            1e15,
            1e16,
            0.5,
            -2.25,
            1e-7,
            3.3,
            f64::NAN,
            f64::INFINITY,
            -f64::INFINITY,
            14.375,
            0.1 + 0.2,
        ] {
            let mut out = String::new();
            write_value(&mut out, v);
            assert_eq!(out, format!("{v}"), "{v:?}");
        }
    }
}
