//! What the twin's robot is like beyond the paper's model (section III):
//! the ground under running feet, the tail drive's command lag and dead
//! zone, the sensors' noise, and how one trial differs from the next. A
//! robot fixture's `[twin]` table becomes this (`campaign::fixtures`); the
//! firmware twin in `robot` runs on it. The defaults are what a robot file
//! without a `[twin]` table gets; `fixtures/robots/taylroach.toml` gives
//! each value with its source.

use crate::robot::GroundModel;

/// The twin's physical truth that the tail–body model does not carry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwinPhysics {
    /// The ground.
    pub ground: GroundModel,
    /// Dead time from a tail command to torque at the tail, s (paper IV-A:
    /// "a lag of 5 milliseconds").
    pub command_lag_s: f64,
    /// Tail efforts below this fraction do not turn the worm.
    pub tail_deadzone: f64,
    /// Gyro noise, °/s (standard deviation per sample).
    pub gyro_noise_deg_s: f64,
    /// Spread of the gyro's power-up bias, °/s.
    pub gyro_bias_deg_s: f64,
    /// Trial-to-trial spread of the battery voltage, relative standard
    /// deviation; the motor's speeds scale with it (its current-limited
    /// torque does not).
    pub battery_spread: f64,
    /// Spread of the yaw rate a hand-held robot has when it is let go
    /// (free fall), °/s.
    pub held_rate_deg_s: f64,
    /// Leg motors' time constant to a new frequency, s.
    pub leg_lag_s: f64,
    /// Distance run per leg cycle, m.
    pub stride_m: f64,
}

impl Default for TwinPhysics {
    fn default() -> Self {
        TwinPhysics {
            ground: GroundModel::default(),
            command_lag_s: 0.005,
            tail_deadzone: 0.05,
            gyro_noise_deg_s: 0.3,
            gyro_bias_deg_s: 2.0,
            battery_spread: 0.015,
            held_rate_deg_s: 2.0,
            leg_lag_s: 0.08,
            stride_m: 0.032,
        }
    }
}

/// A fixed dead time on the tail command, a millisecond per slot.
#[derive(Debug, Clone, Default)]
pub struct DeadTime {
    slots: std::collections::VecDeque<f64>,
}

impl DeadTime {
    /// A line of `lag_s` seconds (rounded to whole milliseconds), idle.
    pub fn new(lag_s: f64) -> Self {
        let n = (lag_s.max(0.0) * 1e3).round() as usize;
        DeadTime {
            slots: std::iter::repeat_n(0.0, n).collect(),
        }
    }

    /// Put this millisecond's command in, take the one from `lag` ago.
    pub fn pass(&mut self, command: f64) -> f64 {
        if self.slots.is_empty() {
            return command;
        }
        self.slots.push_back(command);
        self.slots.pop_front().unwrap_or(0.0)
    }

    /// Forget what is in the line (a reset, the host's stop).
    pub fn flush(&mut self) {
        self.slots.iter_mut().for_each(|s| *s = 0.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dead_time_delays_by_whole_milliseconds() {
        let mut d = DeadTime::new(0.003);
        let out: Vec<f64> = [1.0, 1.0, 1.0, 1.0, 0.0]
            .into_iter()
            .map(|c| d.pass(c))
            .collect();
        assert_eq!(out, [0.0, 0.0, 0.0, 1.0, 1.0]);
        let mut none = DeadTime::new(0.0);
        assert_eq!(none.pass(0.7), 0.7);
    }
}
