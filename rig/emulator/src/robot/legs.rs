//! The legs as the firmware runs them: the move queue and the closed-loop
//! thrust command set a leg frequency, which the leg motors follow with a
//! lag; the legged steering loop holds the heading (or turns at a set rate)
//! with a yaw moment the legs can only push so hard.
//!
//! Units of the twin's steering loop: moment = (kp·e − kd·ė)·10⁻⁵ N·m, e the
//! heading error in degrees and ė the yaw rate in °/s, capped by what the
//! legs can do (a fraction of eq. 13's limit).

use rig_wire::commands::{MoveKind, MoveSegment, PidGains, SetThrustClosedLoop};
use std::collections::VecDeque;

/// Share of the legs' theoretical moment (eq. 13) the steering loop gets
/// from differential drive while running straight.
pub const STEERING_SHARE: f64 = 0.3;

#[derive(Debug, Clone, Copy)]
struct Running {
    segment: MoveSegment,
    elapsed_ms: u32,
    start_hz: f64,
}

/// The legs' queue, set point and steering state.
#[derive(Debug, Clone, Default)]
pub struct Legs {
    queue: VecDeque<MoveSegment>,
    running: Option<Running>,
    thrust: Option<(f64, u32)>,
    /// Leg frequency the motors have reached, Hz.
    pub frequency: f64,
    setpoint: f64,
    steering_gains: PidGains,
    heading_ref: Option<f64>,
    /// Steering moment last applied, N·m.
    pub steering_moment: f64,
    /// Heading error last seen by the steering loop, degrees.
    pub steering_error: f64,
}

impl Legs {
    /// Set the steering loop's gains.
    pub fn set_steering_gains(&mut self, gains: PidGains) {
        self.steering_gains = gains;
    }

    /// Append move segments; a flush segment clears the queue at once.
    pub fn push(&mut self, segments: &[MoveSegment]) {
        for s in segments {
            if s.kind == MoveKind::QueueFlush {
                self.queue.clear();
                self.running = None;
                if self.thrust.is_none() {
                    self.setpoint = 0.0;
                }
            } else {
                self.queue.push_back(*s);
            }
        }
    }

    /// Run both sides at a set point for a time (counts → Hz by `per_hz`).
    pub fn thrust(&mut self, c: &SetThrustClosedLoop, per_hz: f64) {
        let hz = f64::from(c.left.max(c.right)) / per_hz;
        let ms = u32::from(c.left_ms.max(c.right_ms));
        self.thrust = (ms > 0 && hz > 0.0).then_some((hz, ms));
        if self.thrust.is_none() && self.running.is_none() {
            // Zero thrust with nothing queued: the set point drops at once.
            self.setpoint = 0.0;
        }
    }

    /// Stop at once: queue, thrust, set point.
    pub fn clear(&mut self) {
        self.queue.clear();
        self.running = None;
        self.thrust = None;
        self.setpoint = 0.0;
        self.heading_ref = None;
    }

    /// Whether anything is commanded.
    pub fn busy(&self) -> bool {
        self.running.is_some() || !self.queue.is_empty() || self.thrust.is_some()
    }

    /// The current set point, Hz.
    pub fn setpoint(&self) -> f64 {
        self.setpoint
    }

    /// One millisecond: advance the queue, follow the set point with time
    /// constant `lag_s`, and return the steering moment given the firmware's
    /// yaw estimate (deg), its rate (°/s), and the most the legs can push
    /// (N·m).
    pub fn tick(
        &mut self,
        per_hz: f64,
        lag_s: f64,
        yaw_deg: f64,
        rate_deg_s: f64,
        max_moment: f64,
    ) -> f64 {
        if self.running.is_none()
            && let Some(segment) = self.queue.pop_front()
        {
            self.running = Some(Running {
                segment,
                elapsed_ms: 0,
                start_hz: self.setpoint,
            });
        }
        let mut steering = None;
        if let Some(mut run) = self.running {
            let s = run.segment;
            let target = f64::from(s.input_left.max(s.input_right)) / per_hz;
            self.setpoint = match s.kind {
                MoveKind::Idle => 0.0,
                MoveKind::Ramp => {
                    let f = (f64::from(run.elapsed_ms) / f64::from(s.duration_ms.max(1))).min(1.0);
                    run.start_hz + (target - run.start_hz) * f
                }
                _ => target,
            };
            if s.steering_type != 0 {
                steering = Some(f64::from(s.steering_rate) / 14.375);
            }
            run.elapsed_ms += 1;
            self.running = (run.elapsed_ms < s.duration_ms).then_some(run);
        } else if let Some((hz, ms)) = self.thrust {
            self.setpoint = hz;
            self.thrust = (ms > 1).then_some((hz, ms - 1));
        } else {
            self.setpoint = 0.0;
        }
        self.frequency += (self.setpoint - self.frequency) * (1e-3 / lag_s).min(1.0);
        self.steering_moment = match steering {
            None => {
                self.heading_ref = None;
                self.steering_error = 0.0;
                0.0
            }
            Some(rate) => {
                let reference = self.heading_ref.get_or_insert(yaw_deg);
                *reference += rate * 1e-3;
                self.steering_error = *reference - yaw_deg;
                let g = self.steering_gains;
                let m = (f64::from(g.kp) * self.steering_error
                    - f64::from(g.kd) * (rate_deg_s - rate))
                    * 1e-5;
                if self.frequency < 0.5 {
                    0.0
                } else {
                    m.clamp(-max_moment, max_moment)
                }
            }
        };
        self.steering_moment
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(hz: f64, ms: u32, steering: bool) -> MoveSegment {
        MoveSegment {
            input_left: (hz * 100.0) as i16,
            input_right: (hz * 100.0) as i16,
            duration_ms: ms,
            kind: MoveKind::Constant,
            params: [0; 3],
            steering_type: u16::from(steering),
            steering_rate: 0,
        }
    }

    #[test]
    fn legs_follow_the_queue_then_stop() {
        let mut legs = Legs::default();
        legs.push(&[run(10.0, 100, false)]);
        for _ in 0..100 {
            legs.tick(100.0, 0.02, 0.0, 0.0, 1.0);
        }
        assert!((legs.frequency - 10.0).abs() < 0.1, "{}", legs.frequency);
        legs.tick(100.0, 0.02, 0.0, 0.0, 1.0);
        assert_eq!(legs.setpoint(), 0.0);
        assert!(!legs.busy());
    }

    #[test]
    fn steering_pushes_back_towards_the_heading_within_its_limit() {
        let mut legs = Legs::default();
        legs.set_steering_gains(PidGains {
            kp: 50,
            ..PidGains::default()
        });
        legs.push(&[run(10.0, 1000, true)]);
        for _ in 0..200 {
            legs.tick(100.0, 0.02, 0.0, 0.0, 1e-3);
        }
        // Heading held at 0; the body drifted to +2°: push negative.
        let m = legs.tick(100.0, 0.02, 2.0, 0.0, 1e-3);
        assert!(
            (m + 1e-3).abs() < 1e-12,
            "50 x -2 x 1e-5 = -1e-3, at the cap: {m}"
        );
        let m = legs.tick(100.0, 0.02, 0.5, 0.0, 1e-3);
        assert!((m + 2.5e-4).abs() < 1e-12, "{m}");
    }

    #[test]
    fn flush_clears_the_queue() {
        let mut legs = Legs::default();
        legs.push(&[run(10.0, 1000, false), run(5.0, 1000, false)]);
        legs.tick(100.0, 0.02, 0.0, 0.0, 1.0);
        let mut flush = run(0.0, 0, false);
        flush.kind = MoveKind::QueueFlush;
        legs.push(&[flush]);
        assert!(!legs.busy());
    }
}
