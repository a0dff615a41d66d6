//! The legs as the firmware runs them: the move queue and the closed-loop
//! thrust command set each side's leg frequency (left and right are
//! separate loops, as in the firmware), which the leg motors follow with a
//! lag; the body runs at their mean. The legged steering loop holds the
//! heading (or turns at a set rate) by differential drive: it slows one
//! side and speeds up the other, and the ground turns the body
//! (`rig_model::Ground::legs_yaw_rate`).
//!
//! Units of the twin's steering loop: output = kp·e − kd·(ė − ṙ) thrust
//! counts, e the heading error in degrees, ė the yaw rate and ṙ the
//! reference's rate in °/s; the output is added to the right side's set
//! point and taken from the left's (positive yaw turns left), at most as
//! much as stops the slower side (legs run forward only); each side
//! saturates on its own at the motors' top ([`LEG_TOP_HZ`]), so at the top
//! the steering turns by slowing one side alone.

use rig_wire::commands::{MoveKind, MoveSegment, PidGains, SetThrustClosedLoop};
use std::collections::VecDeque;

/// The fastest the leg motors run, Hz: steering speeds a side up no further
/// (the protocols refuse leg frequencies above it,
/// `rig_campaign::protocols::MAX_LEG_HZ`).
pub const LEG_TOP_HZ: f64 = 15.0;

#[derive(Debug, Clone, Copy)]
struct Running {
    segment: MoveSegment,
    elapsed_ms: u32,
    start_hz: [f64; 2],
}

/// The legs' queue, set point and steering state.
#[derive(Debug, Clone, Default)]
pub struct Legs {
    queue: VecDeque<MoveSegment>,
    running: Option<Running>,
    /// Closed-loop thrust per side: set point (Hz) and time left (ms).
    thrust: [Option<(f64, u32)>; 2],
    /// Mean leg frequency of the two sides, Hz: what the body runs at.
    pub frequency: f64,
    /// Leg frequency each side's motor has reached, Hz (left, right),
    /// steering included.
    pub sides: [f64; 2],
    setpoint: f64,
    side_setpoints: [f64; 2],
    steering_gains: PidGains,
    heading_ref: Option<f64>,
    /// Steering output last applied, thrust counts (right side up, left
    /// side down).
    pub steering_output: f64,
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
                if self.thrust == [None, None] {
                    self.set_sides([0.0; 2]);
                }
            } else {
                self.queue.push_back(*s);
            }
        }
    }

    /// Run each side at its set point for its time (counts → Hz by
    /// `per_hz`).
    pub fn thrust(&mut self, c: &SetThrustClosedLoop, per_hz: f64) {
        let side = |counts: i16, ms: u16| {
            let hz = f64::from(counts) / per_hz;
            (ms > 0 && hz > 0.0).then_some((hz, u32::from(ms)))
        };
        self.thrust = [side(c.left, c.left_ms), side(c.right, c.right_ms)];
        if self.thrust == [None, None] && self.running.is_none() {
            // Zero thrust with nothing queued: the set point drops at once.
            self.set_sides([0.0; 2]);
        }
    }

    fn set_sides(&mut self, hz: [f64; 2]) {
        self.side_setpoints = hz;
        self.setpoint = 0.5 * (hz[0] + hz[1]);
    }

    /// Each side's set point, Hz (left, right).
    pub fn side_setpoints(&self) -> [f64; 2] {
        self.side_setpoints
    }

    /// Stop at once: queue, thrust, set point.
    pub fn clear(&mut self) {
        self.queue.clear();
        self.running = None;
        self.thrust = [None, None];
        self.set_sides([0.0; 2]);
        self.heading_ref = None;
    }

    /// Whether anything is commanded.
    pub fn busy(&self) -> bool {
        self.running.is_some() || !self.queue.is_empty() || self.thrust != [None, None]
    }

    /// The current set point, Hz.
    pub fn setpoint(&self) -> f64 {
        self.setpoint
    }

    /// One millisecond: advance the queue, steer by the firmware's yaw
    /// estimate (deg) and its rate (°/s), and follow the steered set points
    /// with time constant `lag_s`.
    pub fn tick(&mut self, per_hz: f64, lag_s: f64, yaw_deg: f64, rate_deg_s: f64) {
        if self.running.is_none()
            && let Some(segment) = self.queue.pop_front()
        {
            self.running = Some(Running {
                segment,
                elapsed_ms: 0,
                start_hz: self.side_setpoints,
            });
        }
        let mut steering = None;
        if let Some(mut run) = self.running {
            let s = run.segment;
            let f = (f64::from(run.elapsed_ms) / f64::from(s.duration_ms.max(1))).min(1.0);
            let side = |input: i16, start: f64| {
                let target = f64::from(input) / per_hz;
                match s.kind {
                    MoveKind::Idle => 0.0,
                    MoveKind::Ramp => start + (target - start) * f,
                    _ => target,
                }
            };
            self.set_sides([
                side(s.input_left, run.start_hz[0]),
                side(s.input_right, run.start_hz[1]),
            ]);
            if s.steering_type != 0 {
                steering = Some(f64::from(s.steering_rate) / 14.375);
            }
            run.elapsed_ms += 1;
            self.running = (run.elapsed_ms < s.duration_ms).then_some(run);
        } else {
            let mut hz = [0.0; 2];
            for (side, thrust) in self.thrust.iter_mut().enumerate() {
                if let Some((f, ms)) = *thrust {
                    hz[side] = f;
                    *thrust = (ms > 1).then_some((f, ms - 1));
                }
            }
            self.set_sides(hz);
        }
        let [left, right] = self.side_setpoints;
        self.steering_output = match steering {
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
                let out =
                    f64::from(g.kp) * self.steering_error - f64::from(g.kd) * (rate_deg_s - rate);
                if self.frequency < 0.5 {
                    0.0
                } else {
                    // No more than can stop a side: legs run forward only.
                    out.clamp(-right.max(0.0) * per_hz, left.max(0.0) * per_hz)
                }
            }
        };
        // Each side saturates on its own at the motors' top, as a motor's
        // drive does: at the top, steering turns by slowing one side alone.
        let steer_hz = self.steering_output / per_hz;
        // (Unsteered, `hz` is `set` and the clamp leaves it as it is.)
        let side = |hz: f64, set: f64| hz.clamp(set.min(0.0), LEG_TOP_HZ.max(set));
        let targets = [side(left - steer_hz, left), side(right + steer_hz, right)];
        let follow = (1e-3 / lag_s).min(1.0);
        for (f, target) in self.sides.iter_mut().zip(targets) {
            *f += (target - *f) * follow;
        }
        self.frequency = 0.5 * (self.sides[0] + self.sides[1]);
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
            legs.tick(100.0, 0.02, 0.0, 0.0);
        }
        assert!((legs.frequency - 10.0).abs() < 0.1, "{}", legs.frequency);
        legs.tick(100.0, 0.02, 0.0, 0.0);
        assert_eq!(legs.setpoint(), 0.0);
        assert!(!legs.busy());
    }

    #[test]
    fn steering_speeds_up_one_side_and_slows_the_other_within_its_limit() {
        let mut legs = Legs::default();
        legs.set_steering_gains(PidGains {
            kp: 50,
            ..PidGains::default()
        });
        legs.push(&[run(10.0, 1000, true)]);
        for _ in 0..200 {
            legs.tick(100.0, 0.02, 0.0, 0.0);
        }
        // Heading held at 0; the body drifted to +2°: turn right, the left
        // side faster by 50 x 2 = 100 counts = 1 Hz.
        legs.tick(100.0, 0.02, 2.0, 0.0);
        assert_eq!(legs.steering_output, -100.0);
        for _ in 0..200 {
            legs.tick(100.0, 0.02, 2.0, 0.0);
        }
        assert!((legs.sides[0] - 11.0).abs() < 1e-3, "{:?}", legs.sides);
        assert!((legs.sides[1] - 9.0).abs() < 1e-3, "{:?}", legs.sides);
        assert!((legs.frequency - 10.0).abs() < 1e-3, "the mean runs on");
        // 90° off: at most the whole 10 Hz, which stops the right side;
        // the left saturates at the motors' top.
        legs.tick(100.0, 0.02, 90.0, 0.0);
        assert_eq!(legs.steering_output, -1000.0);
        for _ in 0..300 {
            legs.tick(100.0, 0.02, 90.0, 0.0);
        }
        assert!(
            (legs.sides[0] - LEG_TOP_HZ).abs() < 1e-3,
            "{:?}",
            legs.sides
        );
        assert!(legs.sides[1].abs() < 1e-3, "{:?}", legs.sides);
        // At the top itself, steering slows one side alone.
        let mut top = Legs::default();
        top.set_steering_gains(legs.steering_gains);
        top.push(&[run(LEG_TOP_HZ, 1000, true)]);
        for _ in 0..300 {
            top.tick(100.0, 0.02, 0.0, 0.0);
        }
        for _ in 0..300 {
            top.tick(100.0, 0.02, 4.0, 0.0);
        }
        assert!((top.sides[0] - LEG_TOP_HZ).abs() < 1e-3, "{:?}", top.sides);
        assert!(
            (top.sides[1] - (LEG_TOP_HZ - 2.0)).abs() < 1e-3,
            "{:?}",
            top.sides
        );
        // Slow running: stopping the slower side is the limit.
        let mut slow = Legs::default();
        slow.set_steering_gains(legs.steering_gains);
        slow.push(&[run(4.0, 1000, true)]);
        for _ in 0..200 {
            slow.tick(100.0, 0.02, 0.0, 0.0);
        }
        slow.tick(100.0, 0.02, -90.0, 0.0);
        assert_eq!(slow.steering_output, 400.0);
        // Set points a client sent outside 0..top (one side backwards, both
        // past the top) steer within what is left, or not at all; no panic.
        for (l, r) in [(-300, 800), (2000, 2000), (-3000, -3000)] {
            let mut odd = Legs::default();
            odd.set_steering_gains(legs.steering_gains);
            let mut segment = run(0.0, 1000, true);
            (segment.input_left, segment.input_right) = (l, r);
            odd.push(&[segment]);
            for _ in 0..100 {
                odd.tick(100.0, 0.02, 5.0, 0.0);
            }
            assert!(odd.steering_output.is_finite());
        }
    }

    #[test]
    fn left_and_right_are_separate_loops() {
        // Regression: L = 800, R = 200 counts ran (and read back) as 800, 800.
        let mut legs = Legs::default();
        legs.thrust(
            &SetThrustClosedLoop {
                left: 800,
                left_ms: 500,
                right: 200,
                right_ms: 200,
                telemetry_samples: 0,
            },
            100.0,
        );
        legs.tick(100.0, 0.02, 0.0, 0.0);
        assert_eq!(legs.side_setpoints(), [8.0, 2.0]);
        for _ in 0..200 {
            legs.tick(100.0, 0.02, 0.0, 0.0);
        }
        assert_eq!(
            legs.side_setpoints(),
            [8.0, 0.0],
            "the right side's 200 ms are up"
        );
        let mut seg = run(0.0, 100, false);
        seg.input_left = 300;
        seg.input_right = 900;
        legs.push(&[seg]);
        for _ in 0..100 {
            legs.tick(100.0, 0.02, 0.0, 0.0);
        }
        assert_eq!(legs.side_setpoints(), [3.0, 9.0]);
        assert!(
            legs.sides[1] > 8.5 && legs.sides[0] < 3.5,
            "{:?}",
            legs.sides
        );
        assert!((legs.frequency - 0.5 * (legs.sides[0] + legs.sides[1])).abs() < 1e-12);
    }

    #[test]
    fn flush_clears_the_queue() {
        let mut legs = Legs::default();
        legs.push(&[run(10.0, 1000, false), run(5.0, 1000, false)]);
        legs.tick(100.0, 0.02, 0.0, 0.0);
        let mut flush = run(0.0, 0, false);
        flush.kind = MoveKind::QueueFlush;
        legs.push(&[flush]);
        assert!(!legs.busy());
    }
}
