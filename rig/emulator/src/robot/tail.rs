//! The firmware's tail queue and its two controllers: the position PID on
//! the 14-bit encoder (constant, ramp and waveform segments) and gyro control
//! (bang-bang on the body's yaw with a deadband, cut outside the encoder
//! limits), as the reference describes them.
//!
//! Units of the twin's PID, which the real firmware's fixed point need not
//! share: effort = (kp·e + ki·∫e dt + kd·ė + kff) / 1000, e in degrees, time
//! in seconds, effort clamped to ±1; `kaw` (when positive) bounds ∫e dt.

use rig_wire::commands::{PidGains, TailKind, TailSegment};
use std::collections::VecDeque;

/// Gyro control's deadband, degrees (paper V-B).
pub const DEADBAND_DEG: f64 = 5.0;

/// Encoder limits outside which gyro control cuts the tail, degrees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EncoderLimits {
    /// Lowest angle gyro control drives at.
    pub low_deg: f64,
    /// Highest.
    pub high_deg: f64,
}

impl Default for EncoderLimits {
    fn default() -> Self {
        EncoderLimits {
            low_deg: -115.0,
            high_deg: 130.0,
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct Running {
    segment: TailSegment,
    elapsed_ms: u32,
    start_angle_deg: f64,
    start_yaw_deg: f64,
}

/// The tail queue and its controllers.
#[derive(Debug, Clone, Default)]
pub struct TailController {
    queue: VecDeque<TailSegment>,
    running: Option<Running>,
    gains: PidGains,
    integral: f64,
    last_error: Option<f64>,
    limits: EncoderLimits,
}

impl TailController {
    /// An idle controller with `limits` for gyro control.
    pub fn new(limits: EncoderLimits) -> Self {
        TailController {
            limits,
            ..Default::default()
        }
    }

    /// Set the position loop's gains.
    pub fn set_gains(&mut self, gains: PidGains) {
        self.gains = gains;
    }

    /// Append segments. An idle segment of no duration flushes the queue and
    /// idles the tail at once (the host's stop).
    pub fn push(&mut self, segments: &[TailSegment]) {
        for s in segments {
            if s.kind == TailKind::Idle && s.duration_ms == 0 {
                self.queue.clear();
                self.running = None;
            } else {
                self.queue.push_back(*s);
            }
        }
    }

    /// Drop everything.
    pub fn clear(&mut self) {
        self.queue.clear();
        self.running = None;
    }

    /// Whether a segment is running or waiting.
    pub fn busy(&self) -> bool {
        self.running.is_some() || !self.queue.is_empty()
    }

    /// The kind of the running segment.
    pub fn running_kind(&self) -> Option<TailKind> {
        self.running.map(|r| r.segment.kind)
    }

    /// One millisecond: the effort (−1..1) for the tail motor given the
    /// encoder angle and the firmware's yaw estimate, both degrees.
    pub fn tick(&mut self, encoder_deg: f64, yaw_deg: f64) -> f64 {
        if self.running.is_none() {
            let Some(segment) = self.queue.pop_front() else {
                return 0.0;
            };
            self.running = Some(Running {
                segment,
                elapsed_ms: 0,
                start_angle_deg: encoder_deg,
                start_yaw_deg: yaw_deg,
            });
            self.integral = 0.0;
            self.last_error = None;
        }
        let Some(mut run) = self.running else {
            return 0.0;
        };
        let effort = self.effort(&run, encoder_deg, yaw_deg);
        run.elapsed_ms += 1;
        self.running = (run.elapsed_ms < run.segment.duration_ms).then_some(run);
        effort
    }

    fn effort(&mut self, run: &Running, encoder_deg: f64, yaw_deg: f64) -> f64 {
        let s = &run.segment;
        let t = f64::from(run.elapsed_ms);
        let angle = f64::from(s.angle_deg);
        let amplitude = f64::from(s.params[0]);
        let period = if s.params[1] > 0 {
            f64::from(s.params[1])
        } else {
            1000.0
        };
        let phase = (t / period).fract();
        let target = match s.kind {
            TailKind::Constant => angle,
            TailKind::Ramp => {
                let f = (t / f64::from(s.duration_ms.max(1))).min(1.0);
                run.start_angle_deg + (angle - run.start_angle_deg) * f
            }
            TailKind::Sin => angle + amplitude * (2.0 * std::f64::consts::PI * phase).sin(),
            TailKind::Tri => angle + amplitude * (1.0 - 4.0 * (phase - 0.5).abs()),
            TailKind::Saw => angle + amplitude * (2.0 * phase - 1.0),
            TailKind::GyroControl => return self.gyro_control(run, encoder_deg, yaw_deg),
            TailKind::Idle | TailKind::Other(_) => return 0.0,
        };
        self.pid(target - encoder_deg)
    }

    fn pid(&mut self, error: f64) -> f64 {
        let g = self.gains;
        let dt = 1e-3;
        self.integral += error * dt;
        if g.kaw > 0 {
            let bound = f64::from(g.kaw);
            self.integral = self.integral.clamp(-bound, bound);
        }
        let derivative = self.last_error.map_or(0.0, |last| (error - last) / dt);
        self.last_error = Some(error);
        let u = f64::from(g.kp) * error
            + f64::from(g.ki) * self.integral
            + f64::from(g.kd) * derivative
            + f64::from(g.kff);
        (u / 1000.0).clamp(-1.0, 1.0)
    }

    /// Full effort towards the reference outside the deadband, none inside;
    /// none at all once the encoder is past a limit. Positive effort swings
    /// the tail up the encoder and yaws the body negatively, so a body that
    /// must turn positively gets negative effort.
    fn gyro_control(&self, run: &Running, encoder_deg: f64, yaw_deg: f64) -> f64 {
        if encoder_deg > self.limits.high_deg || encoder_deg < self.limits.low_deg {
            return 0.0;
        }
        let reference = f64::from(run.segment.params[0]);
        let error = reference - (yaw_deg - run.start_yaw_deg);
        if error.abs() <= DEADBAND_DEG {
            0.0
        } else {
            -error.signum()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn segment(kind: TailKind, angle: f32, ms: u32, params: [i16; 3]) -> TailSegment {
        TailSegment {
            angle_deg: angle,
            duration_ms: ms,
            kind,
            params,
        }
    }

    #[test]
    fn segments_run_in_order_for_their_durations() {
        let mut t = TailController::new(EncoderLimits::default());
        t.set_gains(PidGains {
            kp: 100,
            ..PidGains::default()
        });
        t.push(&[
            segment(TailKind::Constant, 10.0, 2, [0; 3]),
            segment(TailKind::Idle, 0.0, 1, [0; 3]),
        ]);
        assert!(
            (t.tick(0.0, 0.0) - 1.0).abs() < 1e-12,
            "10° x 100 / 1000 = 1"
        );
        assert!((t.tick(5.0, 0.0) - 0.5).abs() < 1e-12);
        assert_eq!(t.tick(5.0, 0.0), 0.0, "idle");
        assert!(!t.busy());
    }

    #[test]
    fn gyro_control_is_bang_bang_with_a_deadband_and_encoder_cut() {
        let mut t = TailController::new(EncoderLimits::default());
        t.push(&[segment(TailKind::GyroControl, 0.0, 330, [90, 0, 0])]);
        assert_eq!(t.tick(120.0, 10.0), -1.0, "turn positive: negative effort");
        assert_eq!(t.tick(0.0, 10.0 + 86.0), 0.0, "inside the 5° deadband");
        assert_eq!(t.tick(0.0, 10.0 + 96.0), 1.0, "overshoot: reverse");
        assert_eq!(t.tick(-116.0, 10.0), 0.0, "past the low encoder limit");
        assert_eq!(t.tick(131.0, 10.0), 0.0, "past the high encoder limit");
    }

    #[test]
    fn zero_length_idle_flushes_and_stops_at_once() {
        let mut t = TailController::new(EncoderLimits::default());
        t.push(&[segment(TailKind::GyroControl, 0.0, 330, [90, 0, 0])]);
        assert_eq!(t.tick(0.0, 0.0), -1.0);
        t.push(&[segment(TailKind::Idle, 0.0, 0, [0; 3])]);
        assert!(!t.busy());
        assert_eq!(t.tick(0.0, 0.0), 0.0);
    }
}
