//! The dynamometer twin: the tail's 7 mm brushed DC motor at full effort
//! behind its 0.5 A H-bridge, coupled to a hysteresis brake whose controller
//! closes its own speed and torque loops (which take time to settle), read
//! with realistic noise and resolution, with alarm limits. It answers the
//! Magtrol command subset line for line, like the real controller.

use crate::shared::ticks_due;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rig_model::motor::DcMotor;
use rig_wire::magtrol::{Direction, DynoCommand, LineSplitter, Reading, TorqueUnit};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt};

const RPM: f64 = std::f64::consts::PI / 30.0;

/// Everything that makes one dynamometer twin.
#[derive(Debug, Clone, PartialEq)]
pub struct DynoTwinConfig {
    /// The motor on the test stand.
    pub motor: DcMotor,
    /// What `*IDN?` answers.
    pub identity: String,
    /// Seed of the reading noise.
    pub seed: u64,
    /// Inertia of brake rotor, coupling and motor, kg·m².
    pub inertia: f64,
    /// Most torque the brake gives, N·m.
    pub brake_max_torque: f64,
    /// Brake torque's time constant to a new current, s.
    pub brake_lag_s: f64,
    /// How fast the speed loop moves its set point, rpm/s.
    pub ramp_rpm_s: f64,
    /// Speed reading noise, rpm (standard deviation).
    pub speed_noise_rpm: f64,
    /// Torque reading noise, N·m (standard deviation).
    pub torque_noise: f64,
    /// Alarm above this speed, rpm.
    pub alarm_speed_rpm: f64,
    /// Alarm above this brake power, W.
    pub alarm_power_w: f64,
}

impl DynoTwinConfig {
    /// A bench for `motor` with a small hysteresis brake's defaults.
    pub fn new(motor: DcMotor) -> Self {
        DynoTwinConfig {
            motor,
            identity: "rig-emulator,DSP6001 twin,1.0".into(),
            seed: 1,
            inertia: 5e-8,
            brake_max_torque: 5e-3,
            brake_lag_s: 0.02,
            ramp_rpm_s: 10_000.0,
            speed_noise_rpm: 3.0,
            torque_noise: 3e-6,
            alarm_speed_rpm: 40_000.0,
            alarm_power_w: 1.0,
        }
    }
}

/// Fault knobs of the dynamometer twin.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DynoFaults {
    /// Flag an alarm this long after start (an overheating brake, say).
    pub alarm_after: Option<Duration>,
    /// Stop answering this long after start.
    pub silent_after: Option<Duration>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Mode {
    /// Brake off.
    Free,
    /// Speed loop to a target, set point ramping towards it, rad/s.
    Speed {
        target: f64,
        setpoint: f64,
        integral: f64,
    },
    /// Torque loop to a target, N·m.
    Torque { target: f64 },
    /// Open-loop brake command, 0..1.
    Current(f64),
}

/// The dynamometer twin.
pub struct DynoTwin {
    config: DynoTwinConfig,
    rng: ChaCha8Rng,
    clock_ms: u64,
    speed: f64,
    brake_torque: f64,
    brake_command: f64,
    mode: Mode,
    unit: TorqueUnit,
    alarm: bool,
}

impl DynoTwin {
    /// A twin at rest, brake off, readout in oz.in.
    pub fn new(config: DynoTwinConfig) -> Self {
        DynoTwin {
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            config,
            clock_ms: 0,
            speed: 0.0,
            brake_torque: 0.0,
            brake_command: 0.0,
            mode: Mode::Free,
            unit: TorqueUnit::OzIn,
            alarm: false,
        }
    }

    /// Time since start, ms.
    pub fn clock_ms(&self) -> u64 {
        self.clock_ms
    }

    /// Shaft speed, rpm.
    pub fn speed_rpm(&self) -> f64 {
        self.speed / RPM
    }

    /// Whether the brake is commanded on.
    pub fn brake_on(&self) -> bool {
        self.mode != Mode::Free && self.brake_command > 0.0
    }

    /// Whether an alarm is latched.
    pub fn alarmed(&self) -> bool {
        self.alarm
    }

    /// Latch an alarm: the controller drops the brake and flags it.
    pub fn raise_alarm(&mut self) {
        self.alarm = true;
        self.mode = Mode::Free;
    }

    /// Torque decimals of the `OD` field: the instrument places the decimal
    /// point for its torque range (the brake's most) in the readout unit,
    /// four digits in all.
    fn decimals(&self) -> usize {
        let full_scale = self.config.brake_max_torque / self.unit.newton_metres();
        let integer_digits = if full_scale >= 1.0 {
            full_scale.log10().floor() as usize + 1
        } else {
            1
        };
        (rig_wire::magtrol::TORQUE_CHARS - 1).saturating_sub(integer_digits)
    }

    /// Handle one line from the host; returns the answer, if it has one.
    pub fn handle_line(&mut self, line: &str) -> Option<String> {
        let command = DynoCommand::parse(line).ok()?;
        match command {
            DynoCommand::Identify => return Some(format!("{}\r\n", self.config.identity)),
            DynoCommand::OutputData => return Some(self.reading().encode(self.decimals())),
            DynoCommand::ReadoutUnit(u) => self.unit = u,
            DynoCommand::Reset => {
                self.mode = Mode::Free;
                self.alarm = false;
            }
            _ if self.alarm => {}
            DynoCommand::TorquePoint(v) => {
                self.mode = Mode::Torque {
                    target: (v * self.unit.newton_metres())
                        .clamp(0.0, self.config.brake_max_torque),
                }
            }
            DynoCommand::SpeedPoint(rpm) => {
                self.mode = Mode::Speed {
                    target: rpm.max(0.0) * RPM,
                    setpoint: self.speed,
                    integral: self.brake_command,
                }
            }
            DynoCommand::BrakeCurrent(pct) => {
                self.mode = Mode::Current((pct / 100.0).clamp(0.0, 1.0))
            }
            DynoCommand::TorqueOff | DynoCommand::SpeedOff | DynoCommand::BrakeOff => {
                self.mode = Mode::Free
            }
        }
        None
    }

    fn reading(&mut self) -> Reading {
        if self.alarm {
            return Reading {
                speed_rpm: self.speed_rpm(),
                torque: 0.0,
                direction: Direction::Alarm,
            };
        }
        let speed_noise = Normal::new(0.0, self.config.speed_noise_rpm).expect("finite");
        let torque_noise = Normal::new(0.0, self.config.torque_noise).expect("finite");
        let torque = self.brake_torque + torque_noise.sample(&mut self.rng);
        Reading {
            speed_rpm: (self.speed_rpm() + speed_noise.sample(&mut self.rng)).max(0.0),
            torque: torque / self.unit.newton_metres(),
            direction: if self.speed >= 0.0 {
                Direction::Clockwise
            } else {
                Direction::CounterClockwise
            },
        }
    }

    /// One millisecond: controller, brake and shaft.
    pub fn tick(&mut self) {
        self.clock_ms += 1;
        let c = self.config.clone();
        let dt = 1e-3;
        // The brake controller's loops, at 1 kHz.
        self.brake_command = match &mut self.mode {
            Mode::Free => 0.0,
            Mode::Current(u) => *u,
            Mode::Torque { target } => {
                let error = (*target - self.brake_torque) / c.brake_max_torque;
                (self.brake_command + 30.0 * error * dt).clamp(0.0, 1.0)
            }
            Mode::Speed {
                target,
                setpoint,
                integral,
            } => {
                let step = c.ramp_rpm_s * RPM * dt;
                *setpoint += (*target - *setpoint).clamp(-step, step);
                // Too fast means more brake: PI on the speed error, per rad/s.
                let error = self.speed - *setpoint;
                *integral = (*integral + 1e-3 * error * dt).clamp(0.0, 1.0);
                (2e-4 * error + *integral).clamp(0.0, 1.0)
            }
        };
        // Brake torque follows its command; the shaft follows the torques.
        let substeps = 10;
        let h = dt / f64::from(substeps);
        for _ in 0..substeps {
            self.brake_torque +=
                (self.brake_command * c.brake_max_torque - self.brake_torque) * h / c.brake_lag_s;
            let net = c.motor.shaft_torque(self.speed)
                - if self.speed > 0.0 {
                    self.brake_torque
                } else {
                    0.0
                };
            self.speed += net / c.inertia * h;
            if self.speed <= 0.0 {
                // A stopped shaft: the brake holds it, nothing turns it back.
                let drive = c.motor.shaft_torque(0.0);
                self.speed = if drive > self.brake_torque { 1e-6 } else { 0.0 };
            }
        }
        if self.speed_rpm() > c.alarm_speed_rpm || self.brake_torque * self.speed > c.alarm_power_w
        {
            self.raise_alarm();
        }
    }
}

/// Serve `twin` on `stream` until the host closes it. The controller's
/// loop runs a millisecond a tick of tokio time, but the twin says nothing
/// unasked: the loop waits for the host's bytes and runs the ticks owed up
/// to that moment (this millisecond's included) before it answers, so
/// nothing wakes it every millisecond in between.
pub async fn serve_dyno<S>(
    stream: S,
    twin: Arc<Mutex<DynoTwin>>,
    faults: DynoFaults,
) -> std::io::Result<()>
where
    S: AsyncRead + AsyncWrite + Send,
{
    let (mut reader, mut writer) = tokio::io::split(stream);
    let mut lines = LineSplitter::default();
    let mut buf = [0u8; 512];
    let mut alarm_done = false;
    let epoch = tokio::time::Instant::now();
    let mut ticks = 0u64;
    loop {
        let n = reader.read(&mut buf).await?;
        if n == 0 {
            return Ok(());
        }
        let answers: Vec<String> = {
            let mut t = twin.lock().expect("twin lock");
            let due = ticks_due(epoch, tokio::time::Instant::now());
            while ticks < due {
                ticks += 1;
                t.tick();
                if let Some(after) = faults.alarm_after
                    && !alarm_done
                    && t.clock_ms() >= after.as_millis() as u64
                {
                    alarm_done = true;
                    t.raise_alarm();
                }
            }
            let silent = faults
                .silent_after
                .is_some_and(|after| t.clock_ms() >= after.as_millis() as u64);
            lines
                .feed(&buf[..n])
                .into_iter()
                .flatten()
                .filter_map(|line| t.handle_line(&line))
                .filter(|_| !silent)
                .collect()
        };
        for answer in answers {
            writer.write_all(answer.as_bytes()).await?;
        }
        writer.flush().await?;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The tail motor as the shipped fixture's [electrical] section gives it.
    fn tail_motor() -> DcMotor {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../fixtures/motors/didel-superslicks-7mm.toml");
        rig_campaign::load_motor(&path)
            .expect("the fixture loads")
            .electrical
            .expect("the fixture has [electrical]")
    }

    fn settle(twin: &mut DynoTwin, ms: u32) {
        for _ in 0..ms {
            twin.tick();
        }
    }

    fn read(twin: &mut DynoTwin) -> Reading {
        Reading::parse(twin.handle_line("OD").unwrap().trim_end()).unwrap()
    }

    #[test]
    fn free_run_reaches_no_load_and_speed_mode_holds_a_point_on_the_plateau() {
        let mut twin = DynoTwin::new(DynoTwinConfig::new(tail_motor()));
        twin.handle_line("UR6");
        settle(&mut twin, 2000);
        let c = tail_motor().true_curve();
        assert!(
            (twin.speed_rpm() - c.no_load_speed / RPM).abs() < 50.0,
            "{}",
            twin.speed_rpm()
        );
        twin.handle_line("N2000");
        settle(&mut twin, 4000);
        let r = read(&mut twin);
        assert!((r.speed_rpm - 2000.0).abs() < 15.0, "{r:?}");
        let expected = tail_motor().shaft_torque(2000.0 * RPM) / 1e-3;
        assert!(
            (r.torque - expected).abs() < 0.02,
            "{r:?} vs {expected} N.mm"
        );
    }

    #[test]
    fn torque_mode_settles_on_the_falling_line() {
        let mut twin = DynoTwin::new(DynoTwinConfig::new(tail_motor()));
        twin.handle_line("UR6");
        settle(&mut twin, 1000);
        twin.handle_line("Q0.4");
        settle(&mut twin, 3000);
        let r = read(&mut twin);
        assert!((r.torque - 0.4).abs() < 0.02, "{r:?}");
        // The speed where the motor gives 0.4 mN·m.
        let m = tail_motor();
        let w = (m.supply_voltage / m.winding_resistance * m.torque_constant
            - m.coulomb_friction
            - 0.4e-3)
            / (m.torque_constant * m.torque_constant / m.winding_resistance + m.viscous_friction);
        assert!(
            (r.speed_rpm - w / RPM).abs() < 100.0,
            "{r:?} vs {} rpm",
            w / RPM
        );
    }

    #[test]
    fn alarm_latches_drops_the_brake_until_reset() {
        let mut twin = DynoTwin::new(DynoTwinConfig::new(tail_motor()));
        twin.handle_line("N1000");
        settle(&mut twin, 100);
        twin.raise_alarm();
        assert_eq!(read(&mut twin).direction, Direction::Alarm);
        assert!(!twin.brake_on());
        twin.handle_line("N1000");
        assert!(!twin.brake_on(), "no loading a motor in alarm");
        twin.handle_line("R");
        assert_eq!(read(&mut twin).direction, Direction::Clockwise);
        assert!(
            twin.handle_line("BOGUS").is_none(),
            "unknown commands get no answer"
        );
    }
}
