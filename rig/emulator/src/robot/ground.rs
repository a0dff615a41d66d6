//! The ground under the twin's legs: an effective friction coefficient that
//! falls with leg frequency and levels off (paper IV-B: stick-slip at low
//! frequency, sliding at high), drawn afresh for every trial, and the hip
//! flexures' compliance that lets a standing body turn without its feet
//! moving (the paper's explanation of its 0 Hz result).

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Below this leg frequency (Hz) the robot counts as standing.
pub const STANDING_HZ: f64 = 0.5;

/// How the ground behaves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundModel {
    /// Effective friction coefficient standing still (0 Hz).
    pub mu_standing: f64,
    /// The level it falls to at high leg frequency.
    pub mu_running: f64,
    /// Leg frequency over which it falls by 1/e, Hz.
    pub decay_hz: f64,
    /// Trial-to-trial spread of the coefficient, relative standard deviation.
    pub trial_spread: f64,
    /// How far the feet slide fore and aft over the ground in one leg
    /// cycle while running, m: with the leg frequency it sets the slip
    /// speed of `rig_model::Ground::sliding_feet`.
    pub slip_per_cycle_m: f64,
    /// Yaw stiffness of the hip flexures while standing, N·m/rad.
    pub flexure_stiffness: f64,
    /// Yaw damping of the hip flexures while standing, N·m·s/rad.
    pub flexure_damping: f64,
    /// Random yaw moment of the gait while running, N·m (standard deviation
    /// of a fresh draw every millisecond).
    pub gait_moment_noise: f64,
}

impl Default for GroundModel {
    /// What a robot file without a `[twin.ground]` table gets: plausible
    /// floor tile for a small hexapod. The shipped TAYLRoACH file sets its
    /// own, calibrated values (`rig calibrate`).
    fn default() -> Self {
        GroundModel {
            mu_standing: 0.30,
            mu_running: 0.09,
            decay_hz: 2.3,
            trial_spread: 0.08,
            slip_per_cycle_m: 0.01,
            flexure_stiffness: 0.02,
            flexure_damping: 2e-4,
            gait_moment_noise: 2e-4,
        }
    }
}

impl GroundModel {
    /// The mean effective coefficient at `leg_hz`.
    pub fn mu(&self, leg_hz: f64) -> f64 {
        self.mu_running
            + (self.mu_standing - self.mu_running) * (-leg_hz.max(0.0) / self.decay_hz).exp()
    }

    /// Speed at which running feet already slide at `leg_hz`, m/s.
    pub fn slip_speed(&self, leg_hz: f64) -> f64 {
        self.slip_per_cycle_m.max(0.0) * leg_hz.max(0.0)
    }

    /// A trial's multiplier on the coefficient: log-normal-ish, never below
    /// a fifth of the mean.
    pub fn draw_trial(&self, rng: &mut ChaCha8Rng) -> f64 {
        let n = Normal::new(1.0, self.trial_spread.max(0.0)).expect("finite spread");
        n.sample(rng).max(0.2)
    }

    /// One millisecond's random gait moment.
    pub fn draw_gait_moment(&self, rng: &mut ChaCha8Rng) -> f64 {
        if self.gait_moment_noise <= 0.0 {
            return 0.0;
        }
        let u: f64 = rng.random_range(-1.0..1.0);
        u * self.gait_moment_noise * 3f64.sqrt()
    }
}

/// Where a standing robot's feet are: the anchor of its hip flexures
/// (`rig_model::Tether`, whose moment is a spring to this yaw, capped by
/// the feet's friction).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Flexure {
    /// Yaw of the feet, rad.
    pub anchor: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn friction_falls_with_leg_frequency_and_levels_off() {
        let g = GroundModel::default();
        assert!((g.mu(0.0) - 0.30).abs() < 1e-12);
        assert!(g.mu(3.3) < g.mu(0.0) && g.mu(10.0) < g.mu(3.3));
        assert!((g.mu(10.0) - g.mu(13.3)).abs() < 0.005, "levels off");
    }
}
