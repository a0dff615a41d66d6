//! The tail motor's torque–speed curve (paper eq. 9–10 and Fig. 5): the model
//! half of what the dynamometer sweep measures and fits.
//!
//! The H-bridge limits the current to 0.5 A, so at low speed the torque is a
//! flat plateau; above the knee speed the back-EMF takes over and the torque
//! falls linearly to zero at the no-load speed. Pulse-width modulation scales
//! the supply voltage, which moves the no-load point and leaves the slope of
//! the falling line (set by the winding resistance) and the plateau (set by
//! the current limit) where they are. The bridge neither brakes nor
//! recirculates current, so the curve never goes negative.

use serde::{Deserialize, Serialize};

/// A piecewise-linear torque–speed curve at the motor shaft.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MotorCurve {
    /// Torque of the current-limited plateau, N·m at the motor shaft.
    pub plateau_torque: f64,
    /// Speed where the plateau meets the falling line, rad/s.
    pub knee_speed: f64,
    /// Speed at which the torque reaches zero at full effort, rad/s.
    pub no_load_speed: f64,
}

impl MotorCurve {
    /// Torque (N·m, at the shaft, ≥ 0) the motor gives at `speed` (rad/s,
    /// positive in the direction it is being driven) under `effort` in
    /// `0..=1` (the PWM duty). A motor turned backwards against its drive is
    /// held at the current limit.
    pub fn torque(&self, speed: f64, effort: f64) -> f64 {
        let effort = effort.clamp(0.0, 1.0);
        if effort == 0.0 {
            return 0.0;
        }
        let slope = self.plateau_torque / (self.no_load_speed - self.knee_speed);
        let line = slope * (effort * self.no_load_speed - speed);
        line.clamp(0.0, self.plateau_torque)
    }

    /// The curve at `ratio` times the supply voltage it was measured at: the
    /// falling line keeps its slope (winding resistance and torque constant)
    /// and moves with the no-load speed, which scales with the voltage; the
    /// plateau is the driver's current limit and stays.
    pub fn at_voltage(&self, ratio: f64) -> MotorCurve {
        let no_load_speed = self.no_load_speed * ratio;
        let span = self.no_load_speed - self.knee_speed;
        MotorCurve {
            plateau_torque: self.plateau_torque,
            knee_speed: (no_load_speed - span).max(0.0),
            no_load_speed,
        }
    }

    /// Stall torque the falling line would reach without the current limit,
    /// N·m: where the line crosses zero speed.
    pub fn unlimited_stall_torque(&self) -> f64 {
        self.plateau_torque * self.no_load_speed / (self.no_load_speed - self.knee_speed)
    }

    /// Whether the curve is physically meaningful: positive plateau, and a
    /// knee strictly between zero and the no-load speed.
    pub fn is_valid(&self) -> bool {
        self.plateau_torque > 0.0
            && self.knee_speed >= 0.0
            && self.no_load_speed > self.knee_speed
            && self.plateau_torque.is_finite()
            && self.no_load_speed.is_finite()
    }
}

/// A brushed DC motor behind a current-limited H-bridge at full effort, SI
/// units: the physics a dynamometer measures and the piecewise-linear curve
/// approximates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DcMotor {
    /// Supply voltage at full effort, V.
    pub supply_voltage: f64,
    /// Winding resistance, Ω.
    pub winding_resistance: f64,
    /// Torque constant, N·m/A (= back-EMF constant, V·s/rad).
    pub torque_constant: f64,
    /// The H-bridge's current limit, A.
    pub current_limit: f64,
    /// Coulomb friction of brushes and bearings, N·m.
    pub coulomb_friction: f64,
    /// Viscous friction, N·m·s/rad.
    pub viscous_friction: f64,
}

impl DcMotor {
    /// Shaft torque at `speed` (rad/s, ≥ 0) and full effort. The bridge
    /// limits the current and neither brakes nor recirculates, so the
    /// winding current is never negative.
    pub fn shaft_torque(&self, speed: f64) -> f64 {
        let current = ((self.supply_voltage - self.torque_constant * speed)
            / self.winding_resistance)
            .clamp(0.0, self.current_limit);
        let losses = if speed > 0.0 {
            self.coulomb_friction + self.viscous_friction * speed
        } else {
            0.0
        };
        self.torque_constant * current - losses
    }

    /// The piecewise-linear curve this motor truly has: the current-limited
    /// torque at stall, the speed where the current leaves the limit, and
    /// the speed where the shaft torque reaches zero.
    pub fn true_curve(&self) -> MotorCurve {
        let (v, r, k) = (
            self.supply_voltage,
            self.winding_resistance,
            self.torque_constant,
        );
        MotorCurve {
            plateau_torque: k * self.current_limit - self.coulomb_friction,
            knee_speed: (v - self.current_limit * r) / k,
            no_load_speed: (k * v / r - self.coulomb_friction)
                / (k * k / r + self.viscous_friction),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const RPM: f64 = std::f64::consts::PI / 30.0;

    fn tail_motor() -> DcMotor {
        DcMotor {
            supply_voltage: 3.857,
            winding_resistance: 6.586,
            torque_constant: 1.56e-3,
            current_limit: 0.5,
            coulomb_friction: 1.2e-5,
            viscous_friction: 0.0005e-3 / (1000.0 * RPM),
        }
    }

    #[test]
    fn true_curve_is_where_the_physics_says() {
        let m = tail_motor();
        let c = m.true_curve();
        assert!((m.shaft_torque(1e-9) - c.plateau_torque).abs() < 1e-9);
        assert!(m.shaft_torque(c.no_load_speed).abs() < 1e-12);
        // On the plateau the current is at the limit; past the knee it is not.
        let at = |w: f64| (m.supply_voltage - m.torque_constant * w) / m.winding_resistance;
        assert!((at(c.knee_speed) - 0.5).abs() < 1e-12);
    }

    fn curve() -> MotorCurve {
        MotorCurve {
            plateau_torque: 0.5e-3,
            knee_speed: 1000.0,
            no_load_speed: 3000.0,
        }
    }

    #[test]
    fn plateau_holds_from_stall_to_the_knee() {
        let c = curve();
        for speed in [-500.0, 0.0, 250.0, 999.0, 1000.0] {
            assert_eq!(c.torque(speed, 1.0), 0.5e-3, "at {speed} rad/s");
        }
    }

    #[test]
    fn falling_line_runs_from_knee_to_no_load() {
        let c = curve();
        // Halfway between knee and no-load the torque is half the plateau.
        assert!((c.torque(2000.0, 1.0) - 0.25e-3).abs() < 1e-15);
        assert_eq!(c.torque(3000.0, 1.0), 0.0);
        // Beyond no-load the bridge does not brake: zero, never negative.
        assert_eq!(c.torque(5000.0, 1.0), 0.0);
    }

    #[test]
    fn partial_effort_moves_no_load_point_and_keeps_plateau() {
        let c = curve();
        // Half duty: no-load at 1500 rad/s, same slope. Its stall torque
        // (0.375 mN·m) is under the current limit, so it sees no plateau.
        let slope = 0.5e-3 / 2000.0;
        assert_eq!(c.torque(1500.0, 0.5), 0.0);
        assert!((c.torque(0.0, 0.5) - slope * 1500.0).abs() < 1e-15);
        assert!((c.torque(1000.0, 0.5) - slope * 500.0).abs() < 1e-15);
        // Near full duty the current limit still caps it.
        assert_eq!(c.torque(0.0, 0.9), 0.5e-3);
        assert_eq!(c.torque(0.0, 0.0), 0.0);
    }

    #[test]
    fn stall_torque_extrapolates_the_line() {
        assert!((curve().unlimited_stall_torque() - 0.75e-3).abs() < 1e-15);
    }
}
