//! The imageproc firmware twin of TAYLRoACH: the firmware's behaviour from
//! the reference (1 kHz control loop, 150 Hz telemetry to flash, move and
//! tail queues, gyro and encoder as the firmware sees them) on the tail–body
//! model. It is a pure state machine, a millisecond per [`RobotTwin::tick`]
//! and a payload per [`RobotTwin::handle`]; `serve` gives it a byte stream
//! and a clock.

mod ground;
mod legs;
mod physics;
mod tail;

pub use ground::{Flexure, GroundModel, STANDING_HZ};
pub use legs::{LEG_TOP_HZ, Legs};
pub use physics::{DeadTime, TwinPhysics};
pub use tail::{DEADBAND_DEG, EncoderLimits, TailController};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rig_model::params::GRAVITY;
use rig_model::{Ground, Inputs, Integration, RobotParams, Simulator, State, Tether};
use rig_wire::commands::{self, HostCommand, SetPidGains};
use rig_wire::payload::Payload;
use rig_wire::telemetry::Layout;
use std::collections::VecDeque;

/// Gyro counts per °/s (ITG-3200 class).
pub const GYRO_COUNTS_PER_DEG_S: f64 = 14.375;
/// Encoder counts per turn (14-bit AS5048B).
pub const ENCODER_COUNTS: f64 = 16384.0;
/// Flash sector size, bytes; erase takes [`TwinConfig::erase_s_per_sector`]
/// for each.
pub const SECTOR_BYTES: usize = 65536;

/// Commands that may wait for a busy main loop (the radio's buffer).
pub const WAITING_COMMANDS: usize = 64;

/// Everything that makes one twin.
#[derive(Debug, Clone, PartialEq)]
pub struct TwinConfig {
    /// The robot's physics.
    pub params: RobotParams,
    /// Its radio address.
    pub address: u16,
    /// What WHO_AM_I answers.
    pub version: String,
    /// Its telemetry layout.
    pub layout: Layout,
    /// Seed of every random draw (noise, friction, faults).
    pub seed: u64,
    /// Leg set point counts per Hz.
    pub thrust_counts_per_hz: f64,
    /// The ground, the drive's lag, the sensors, the trial-to-trial spread.
    pub physics: TwinPhysics,
    /// Seconds to erase one flash sector.
    pub erase_s_per_sector: f64,
    /// Samples the flash holds.
    pub flash_samples: u32,
    /// Where gyro control cuts the tail.
    pub encoder_limits: EncoderLimits,
    /// How the model is integrated over each 1 ms tick: adaptively (the
    /// default), or by fixed steps that must divide 1 ms (the reference).
    pub integration: Integration,
}

impl TwinConfig {
    /// A twin of `params` and `physics` with the firmware's defaults and
    /// `layout`.
    pub fn new(params: RobotParams, physics: TwinPhysics, layout: Layout) -> Self {
        TwinConfig {
            params,
            address: 0x2052,
            version: "imageproc twin (rig-emulator) TAYLRoACH".into(),
            layout,
            seed: 1,
            thrust_counts_per_hz: 100.0,
            physics,
            erase_s_per_sector: 0.05,
            flash_samples: 100_000,
            encoder_limits: EncoderLimits::default(),
            integration: Integration::default(),
        }
    }
}

/// What the operator does to the robot that no radio command does.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Environment {
    /// Held off the ground: no friction at all.
    pub airborne: bool,
    /// The slope stage's angle, degrees (the robot faces uphill).
    pub slope_deg: f64,
}

/// Width of the band of friction coefficient around tan(slope) in which a
/// running robot's climb speed goes from full uphill to full downhill.
const SLOPE_BAND: f64 = 0.01;

#[derive(Debug, Clone, Copy)]
struct Recording {
    remaining: u32,
    phase: u32,
}

/// The body's pose on the floor at a moment of the twin's clock.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyPose {
    /// The twin's clock, s.
    pub t: f64,
    /// Position of the body's centre, m.
    pub x: f64,
    /// Position of the body's centre, m.
    pub y: f64,
    /// Heading, degrees, continuous (not wrapped).
    pub heading_deg: f64,
}

/// The firmware twin.
pub struct RobotTwin {
    config: TwinConfig,
    sim: Simulator,
    rng: ChaCha8Rng,
    clock_ms: u64,
    legs: Legs,
    tail: TailController,
    applied_effort: f64,
    commanded_effort: f64,
    dead_time: DeadTime,
    trial_factor: f64,
    battery: f64,
    trial_drawn: bool,
    slope_progress: f64,
    standing: bool,
    flexure: Flexure,
    gyro_bias: f64,
    gyro_offset: f64,
    gyro_counts: i16,
    yaw_estimate_deg: f64,
    encoder_deg: f64,
    position: [f64; 2],
    leg_cycles: f64,
    recording: Option<Recording>,
    flash: Vec<Vec<u8>>,
    readback: Option<(usize, usize)>,
    erase_done: Option<(u64, u32)>,
    /// Commands that came during an erase: the firmware's main loop is busy
    /// erasing, so they wait for it, in order.
    waiting: VecDeque<Payload>,
    leg_cycles_sides: [f64; 2],
    sent_log: Option<Vec<Vec<Vec<u8>>>>,
    pose_log: Option<Vec<BodyPose>>,
    recording_started_ms: Option<u64>,
    replies: VecDeque<Payload>,
    pid_gains: SetPidGains,
    environment: Environment,
    stops_received: u32,
}

impl RobotTwin {
    /// A twin, powered up at rest with its tail straight back.
    pub fn new(config: TwinConfig) -> Self {
        let params = config.params;
        let mut twin = RobotTwin {
            sim: Simulator::with_integration(
                params,
                State::at_rest(&params, 0.0, 0.0),
                config.integration,
            ),
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            clock_ms: 0,
            legs: Legs::default(),
            tail: TailController::new(config.encoder_limits),
            applied_effort: 0.0,
            commanded_effort: 0.0,
            dead_time: DeadTime::new(config.physics.command_lag_s),
            trial_factor: 1.0,
            battery: 1.0,
            trial_drawn: false,
            slope_progress: 0.0,
            standing: true,
            flexure: Flexure::default(),
            gyro_bias: 0.0,
            gyro_offset: 0.0,
            gyro_counts: 0,
            yaw_estimate_deg: 0.0,
            encoder_deg: 0.0,
            position: [0.0; 2],
            leg_cycles: 0.0,
            recording: None,
            flash: Vec::new(),
            readback: None,
            erase_done: None,
            waiting: VecDeque::new(),
            leg_cycles_sides: [0.0; 2],
            sent_log: None,
            pose_log: None,
            recording_started_ms: None,
            replies: VecDeque::new(),
            pid_gains: SetPidGains::default(),
            environment: Environment::default(),
            stops_received: 0,
            config,
        };
        twin.boot();
        twin
    }

    /// Power-up: queues empty, motors off, gyro calibrated against a fresh
    /// bias, yaw estimate zeroed. The flash keeps its samples.
    fn boot(&mut self) {
        self.legs.clear();
        self.tail.clear();
        self.applied_effort = 0.0;
        self.commanded_effort = 0.0;
        self.dead_time.flush();
        self.recording = None;
        self.readback = None;
        self.erase_done = None;
        self.waiting.clear();
        let bias = Normal::new(0.0, self.config.physics.gyro_bias_deg_s.max(0.0)).expect("finite");
        self.gyro_bias = bias.sample(&mut self.rng) * GYRO_COUNTS_PER_DEG_S;
        // The firmware averages the gyro at rest: its offset is the bias to
        // within the noise of that average.
        let residual = Normal::new(0.0, 0.02).expect("finite");
        self.gyro_offset = self.gyro_bias + residual.sample(&mut self.rng) * GYRO_COUNTS_PER_DEG_S;
        self.yaw_estimate_deg = 0.0;
    }

    /// A reset by itself (brownout, watchdog): no reply, state lost.
    pub fn power_cycle(&mut self) {
        self.boot();
    }

    /// The configuration.
    pub fn config(&self) -> &TwinConfig {
        &self.config
    }

    /// The earliest clock reading (ms) at which the twin has something for
    /// its radio without a new command: replies waiting or a read-back under
    /// way (now), an erase finishing. `None`: nothing until a command comes.
    pub fn next_due_ms(&self) -> Option<u64> {
        if !self.replies.is_empty() || self.readback.is_some() {
            return Some(self.clock_ms);
        }
        self.erase_done.map(|(at, _)| at)
    }

    /// Robot time since power-up, ms.
    pub fn clock_ms(&self) -> u64 {
        self.clock_ms
    }

    /// The physical state of body and tail.
    pub fn physics(&self) -> &State {
        self.sim.state()
    }

    /// The planar position of the robot's centre of mass (body and tail),
    /// m: where the legs carry it.
    pub fn position(&self) -> [f64; 2] {
        self.position
    }

    /// Where the body is on the floor, as a tracker sees a marker at its
    /// centre: the centre of mass plus the body's offset from it, which
    /// swings as the tail does (the body's translation during the tail's
    /// impulse), and the body's heading, the same angle the gyro's rate
    /// integrates.
    pub fn body_pose(&self) -> BodyPose {
        let s = self.sim.state();
        let (r_body, ..) = rig_model::kinematics::positions_and_velocities(&self.config.params, s);
        BodyPose {
            t: self.clock_ms as f64 * 1e-3,
            x: self.position[0] + r_body[0],
            y: self.position[1] + r_body[1],
            heading_deg: s.theta.to_degrees(),
        }
    }

    /// Keep the body's pose at every firmware tick from now on (an emulated
    /// tracker's ground truth), until taken.
    pub fn keep_pose_log(&mut self) {
        self.pose_log.get_or_insert_with(Vec::new);
    }

    /// The poses kept since the last take (empty if none are kept).
    pub fn take_pose_log(&mut self) -> Vec<BodyPose> {
        self.pose_log
            .as_mut()
            .map(std::mem::take)
            .unwrap_or_default()
    }

    /// Leg frequency the motors are at, Hz.
    pub fn leg_frequency(&self) -> f64 {
        self.legs.frequency
    }

    /// The firmware's yaw estimate, degrees.
    pub fn yaw_estimate_deg(&self) -> f64 {
        self.yaw_estimate_deg
    }

    /// The tail encoder's reading, degrees.
    pub fn encoder_deg(&self) -> f64 {
        self.encoder_deg
    }

    /// Tail effort reaching the motor (after the lag), −1..1.
    pub fn tail_effort(&self) -> f64 {
        self.applied_effort
    }

    /// Whether every motor is commanded off: no leg set point, nothing
    /// queued, no tail effort commanded.
    pub fn motors_off(&self) -> bool {
        self.legs.setpoint() == 0.0
            && !self.legs.busy()
            && !self.tail.busy()
            && self.commanded_effort == 0.0
    }

    /// How many zero-thrust commands (the host's stop) have arrived.
    pub fn stops_received(&self) -> u32 {
        self.stops_received
    }

    /// Samples in flash.
    pub fn flash_len(&self) -> usize {
        self.flash.len()
    }

    /// Put the robot somewhere (held in the air, on the ground, on a slope).
    /// Placing it anew zeroes its progress along the slope.
    pub fn set_environment(&mut self, environment: Environment) {
        self.environment = environment;
        self.slope_progress = 0.0;
    }

    /// The environment it is in.
    pub fn environment(&self) -> Environment {
        self.environment
    }

    /// Distance moved up the slope since it was placed, m (negative: slid).
    pub fn slope_progress(&self) -> f64 {
        self.slope_progress
    }

    /// This robot's friction coefficient at `leg_hz`, with its trial's draw.
    pub fn effective_mu(&self, leg_hz: f64) -> f64 {
        self.config.physics.ground.mu(leg_hz) * self.trial_factor
    }

    /// This trial's battery voltage relative to the nominal one.
    pub fn battery(&self) -> f64 {
        self.battery
    }

    /// The leg gains last set.
    pub fn pid_gains(&self) -> SetPidGains {
        self.pid_gains
    }

    /// Replies waiting for the radio.
    pub fn take_replies(&mut self) -> Vec<Payload> {
        self.replies.drain(..).collect()
    }

    /// The next read-back packet, if a read-back is running.
    pub fn next_readback_packet(&mut self) -> Option<Payload> {
        let (next, end) = self.readback?;
        let Some(sample) = self.flash.get(next).filter(|_| next < end) else {
            self.readback = None;
            return None;
        };
        let packet = Payload::new(commands::TELEMETRY_PACKET, sample.clone());
        // Done with the last one: the main loop takes commands again.
        self.readback = (next + 1 < end).then_some((next + 1, end));
        if self.readback.is_none() {
            self.handle_waiting();
        }
        Some(packet)
    }

    /// Handle one payload from the host. During an erase or a read-back it
    /// waits until that is done, as the firmware's busy main loop makes it
    /// (at most [`WAITING_COMMANDS`] wait; more are lost, as in a full radio
    /// buffer).
    pub fn handle(&mut self, payload: &Payload) {
        if self.erase_done.is_some() || self.readback.is_some() {
            if self.waiting.len() < WAITING_COMMANDS {
                self.waiting.push_back(payload.clone());
            }
            return;
        }
        let Ok(command) = HostCommand::decode(payload) else {
            // The firmware ignores what it does not understand.
            return;
        };
        let echo = |me: &mut Self| me.replies.push_back(payload.clone());
        match command {
            HostCommand::Echo(_) | HostCommand::SetCtrldTurnRate(_) => echo(self),
            HostCommand::SetThrustClosedLoop(c) => {
                if c.left == 0 && c.right == 0 {
                    self.stops_received += 1;
                }
                self.legs.thrust(&c, self.config.thrust_counts_per_hz);
                if c.telemetry_samples > 0 {
                    self.start_recording(u32::from(c.telemetry_samples));
                }
            }
            HostCommand::SetPidGains(g) => {
                self.pid_gains = g;
                echo(self);
            }
            HostCommand::SetMoveQueue(q) => self.legs.push(&q.0),
            HostCommand::SetSteeringGains(g) => {
                self.legs.set_steering_gains(g.gains);
                echo(self);
            }
            HostCommand::SoftwareReset(_) => {
                self.replies
                    .push_back(Payload::new(payload.command, b"RESET".to_vec()));
                self.boot();
            }
            HostCommand::StartTelemetry(n) => self.start_recording(n.0),
            HostCommand::EraseSectors(n) => {
                // The firmware erases no more than its flash holds.
                let samples = n.0.min(self.config.flash_samples);
                let bytes = samples as usize * self.config.layout.size();
                let sectors = bytes.div_ceil(SECTOR_BYTES).max(1);
                let ms = (sectors as f64 * self.config.erase_s_per_sector * 1e3).ceil() as u64;
                self.erase_done = Some((self.clock_ms + ms, n.0));
            }
            HostCommand::FlashReadback(n) => {
                let end = (n.0 as usize).min(self.flash.len());
                self.readback = (end > 0).then_some((0, end));
            }
            HostCommand::WhoAmI(_) => {
                let mut text = self.config.version.clone().into_bytes();
                text.truncate(rig_wire::payload::MAX_DATA);
                self.replies.push_back(Payload::new(payload.command, text));
            }
            HostCommand::SetTailQueue(q) => {
                self.tail.push(&q.0);
                if !self.tail.busy() {
                    // A flush idles the tail motor at once.
                    self.commanded_effort = 0.0;
                }
            }
            HostCommand::SetTailGains(g) => {
                self.tail.set_gains(g.0);
                echo(self);
            }
        }
    }

    /// Commands that waited for an erase or a read-back, in order, while
    /// nothing busies the main loop again.
    fn handle_waiting(&mut self) {
        while self.erase_done.is_none()
            && self.readback.is_none()
            && let Some(next) = self.waiting.pop_front()
        {
            self.handle(&next);
        }
    }

    /// A twin is one trial: the floor under the feet, the battery's charge
    /// and the hand that lets it go are never quite the same twice, so they
    /// are drawn when the robot first moves.
    fn draw_trial(&mut self) {
        let physics = self.config.physics;
        self.trial_factor = physics.ground.draw_trial(&mut self.rng);
        let battery = Normal::new(1.0, physics.battery_spread.max(0.0)).expect("finite");
        self.battery = battery.sample(&mut self.rng).clamp(0.8, 1.2);
        let mut params = self.config.params;
        params.motor = params.motor.at_voltage(self.battery);
        self.sim.set_params(params);
        if self.environment.airborne && !self.trial_drawn {
            let hand = Normal::new(0.0, physics.held_rate_deg_s.max(0.0)).expect("finite");
            self.sim.spin(hand.sample(&mut self.rng).to_radians());
        }
        self.trial_drawn = true;
    }

    fn start_recording(&mut self, samples: u32) {
        if self.recording.is_some() {
            // Cut short by a new start: what it saved could still be read.
            self.log_recording();
        }
        self.flash.clear();
        self.recording = Some(Recording {
            remaining: samples.min(self.config.flash_samples),
            phase: 1000,
        });
        self.recording_started_ms = Some(self.clock_ms);
    }

    /// When the last telemetry recording was started, on the twin's clock,
    /// s: the sync event a tracker marks.
    pub fn recording_started_s(&self) -> Option<f64> {
        self.recording_started_ms.map(|ms| ms as f64 * 1e-3)
    }

    /// One millisecond of firmware time.
    pub fn tick(&mut self) {
        self.clock_ms += 1;
        if let Some((at, samples)) = self.erase_done
            && self.clock_ms >= at
        {
            self.erase_done = None;
            self.flash.clear();
            let data = samples.to_le_bytes().to_vec();
            self.replies.push_back(Payload::new(
                <commands::EraseSectors as commands::Command>::ID,
                data,
            ));
            self.handle_waiting();
        }
        if !self.trial_drawn && (self.legs.busy() || self.tail.busy()) {
            self.draw_trial();
        }

        let mu = self.config.physics.ground.mu(self.legs.frequency) * self.trial_factor;
        let rate_estimate =
            (f64::from(self.gyro_counts) - self.gyro_offset) / GYRO_COUNTS_PER_DEG_S;
        self.legs.tick(
            self.config.thrust_counts_per_hz,
            self.config.physics.leg_lag_s,
            self.yaw_estimate_deg,
            rate_estimate,
        );
        self.commanded_effort = self.tail.tick(self.encoder_deg, self.yaw_estimate_deg);
        self.applied_effort = self.dead_time.pass(self.commanded_effort);
        let effort = if self.applied_effort.abs() < self.config.physics.tail_deadzone {
            0.0
        } else {
            self.applied_effort
        };

        let airborne = self.environment.airborne;
        let standing = self.legs.frequency < STANDING_HZ;
        if standing && !self.standing {
            self.flexure.anchor = self.sim.state().theta;
            self.sim.set_tether(None);
        }
        self.standing = standing;
        let gait = if standing || airborne {
            0.0
        } else {
            self.config.physics.ground.draw_gait_moment(&mut self.rng)
        };
        self.step_physics(effort, gait, mu, airborne, standing);
        self.read_sensors();
        self.record();
        if self.pose_log.is_some() {
            let pose = self.body_pose();
            if let Some(log) = &mut self.pose_log {
                log.push(pose);
            }
        }
    }

    fn step_physics(&mut self, effort: f64, moment: f64, mu: f64, airborne: bool, standing: bool) {
        let s = *self.sim.state();
        let at_rest = s.theta_dot == 0.0
            && s.phi_dot == 0.0
            && (!standing || airborne || (s.theta - self.flexure.anchor).abs() < 1e-12);
        if effort == 0.0 && moment == 0.0 && at_rest && self.legs.frequency < 1e-9 {
            self.climb(mu, airborne, standing);
            return;
        }
        let p = self.config.params;
        let g = &self.config.physics.ground;
        let friction_limit = mu * p.total_mass() * GRAVITY * p.friction_radius();
        if standing && !airborne {
            // The flexures hold the body to its feet; what they can carry
            // follows this trial's friction.
            match self.sim.tether_mut() {
                Some(t) => t.limit = friction_limit,
                None => self.sim.set_tether(Some(Tether {
                    stiffness: g.flexure_stiffness,
                    damping: g.flexure_damping,
                    limit: friction_limit,
                    anchor: self.flexure.anchor,
                })),
            }
        } else if self.sim.tether().is_some() {
            self.sim.set_tether(None);
        }
        let ground = if airborne || standing {
            Ground::FREE_FALL
        } else {
            let [left, right] = self.legs.sides.map(|f| f * self.config.physics.stride_m);
            Ground::sliding_feet(mu, g.slip_speed(self.legs.frequency))
                .legs_yaw_rate(&p, left, right)
        };
        let inputs = Inputs {
            tail_effort: effort,
            body_moment: moment,
        };
        self.sim.integrate(1e-3, &inputs, &ground);
        if let Some(t) = self.sim.tether() {
            self.flexure.anchor = t.anchor;
        }
        self.climb(mu, airborne, standing);
        let s = self.sim.state();
        let speed = if airborne {
            0.0
        } else {
            self.config.physics.stride_m * self.legs.frequency
        };
        self.position[0] += speed * s.theta.cos() * 1e-3;
        self.position[1] += speed * s.theta.sin() * 1e-3;
        self.leg_cycles += self.legs.frequency * 1e-3;
        for (cycles, f) in self.leg_cycles_sides.iter_mut().zip(self.legs.sides) {
            *cycles += f * 1e-3;
        }
    }

    /// Progress along the slope: a running robot climbs while its friction
    /// beats the slope (tan γ < μ), slides back when it does not; a
    /// standing one holds until the slope beats its standing friction.
    fn climb(&mut self, mu: f64, airborne: bool, standing: bool) {
        let slope = self.environment.slope_deg;
        if airborne || slope == 0.0 {
            return;
        }
        let tan = slope.to_radians().tan();
        let run = self.config.physics.stride_m * self.legs.frequency;
        let velocity = if standing {
            let holds = tan <= self.config.physics.ground.mu_standing * self.trial_factor;
            if holds { 0.0 } else { -0.05 }
        } else {
            run * ((mu - tan) / SLOPE_BAND).clamp(-1.0, 1.0)
        };
        self.slope_progress += velocity * 1e-3;
    }

    /// The gyro and encoder as the firmware reads them, and its forward-Euler
    /// yaw integral.
    fn read_sensors(&mut self) {
        let s = *self.sim.state();
        let noise =
            Normal::new(0.0, self.config.physics.gyro_noise_deg_s.max(0.0)).expect("finite");
        let rate_deg_s = s.theta_dot.to_degrees() + noise.sample(&mut self.rng);
        let counts = rate_deg_s * GYRO_COUNTS_PER_DEG_S + self.gyro_bias;
        self.gyro_counts = counts.round().clamp(-32768.0, 32767.0) as i16;
        self.yaw_estimate_deg +=
            (f64::from(self.gyro_counts) - self.gyro_offset) / GYRO_COUNTS_PER_DEG_S * 1e-3;
        // Encoder: the tail relative to the body, φ − θ, on 14 bits.
        let counts = ((s.phi - s.theta).to_degrees() / 360.0 * ENCODER_COUNTS).round();
        self.encoder_deg = counts * 360.0 / ENCODER_COUNTS;
    }

    /// Save a sample at 150 Hz while recording.
    fn record(&mut self) {
        let Some(mut rec) = self.recording else {
            return;
        };
        rec.phase += 150;
        if rec.phase >= 1000 {
            rec.phase -= 1000;
            let sample = self.sample(self.flash.len() as u32);
            self.flash.push(sample);
            rec.remaining -= 1;
        }
        self.recording = (rec.remaining > 0).then_some(rec);
        if self.recording.is_none() {
            self.log_recording();
        }
    }

    fn log_recording(&mut self) {
        if let Some(log) = &mut self.sent_log {
            log.push(self.flash.clone());
        }
    }

    /// Keep a copy of every recording the twin saves (complete, or cut short
    /// by a new start), so a test can check read-back against what the
    /// twin could send.
    pub fn keep_sent_log(&mut self) {
        self.sent_log.get_or_insert_with(Vec::new);
    }

    /// The recordings saved since the last call, each its samples' bytes.
    pub fn take_sent_log(&mut self) -> Vec<Vec<Vec<u8>>> {
        self.sent_log
            .as_mut()
            .map(std::mem::take)
            .unwrap_or_default()
    }

    fn sample(&self, index: u32) -> Vec<u8> {
        let layout = &self.config.layout;
        let per_hz = self.config.thrust_counts_per_hz;
        let gyro_z = f64::from(self.gyro_counts) / GYRO_COUNTS_PER_DEG_S;
        let mut values = vec![0.0; layout.fields.len()];
        let mut set = |name: &str, v: f64| {
            if let Some(i) = layout.position(name) {
                values[i] = v;
            }
        };
        set("sampleIndex", f64::from(index));
        set("timestamp", self.clock_ms as f64 * 1e-3);
        let [set_l, set_r] = self.legs.side_setpoints();
        let [f_l, f_r] = self.legs.sides;
        set("inputL", set_l * per_hz);
        set("inputR", set_r * per_hz);
        set("dcL", (f_l / 20.0 * 4000.0).min(4000.0));
        set("dcR", (f_r / 20.0 * 4000.0).min(4000.0));
        set("gyroZ", gyro_z);
        set("gyroAvg", self.gyro_offset / GYRO_COUNTS_PER_DEG_S);
        set("accelZ", if self.environment.airborne { 0.0 } else { 1.0 });
        set("bemfL", f_l * 50.0);
        set("bemfR", f_r * 50.0);
        set("steerIn", self.legs.steering_error);
        set("steerOut", self.legs.steering_output);
        set("Vbatt", 3.7 * self.battery);
        set("motorCountL", self.leg_cycles_sides[0].floor());
        set("motorCountR", self.leg_cycles_sides[1].floor());
        set("yawAngle", self.yaw_estimate_deg);
        set("tailAngle", self.encoder_deg);
        set("tailCmd", self.commanded_effort * 100.0);
        layout.encode(&values)
    }
}

#[cfg(test)]
#[path = "twin_tests.rs"]
mod tests;
