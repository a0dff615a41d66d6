//! The robot's physical parameters in SI units: the validated domain type
//! that the fixture files (`fixtures/robots/*.toml`, read by `campaign`)
//! become, and that every simulation in this crate takes as its first input.

use crate::motor::MotorCurve;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Standard gravity, m/s².
pub const GRAVITY: f64 = 9.80665;

/// The tail: a spar pinned at the rear of the body with a mass at its end.
///
/// The model (Fig. 4) wants a point mass on a massless rod. The end mass
/// goes in whole; the spar, a uniform rod, enters with a third of its mass at
/// the rod's end (which gives it its true inertia about the pin) and the
/// other two thirds on the body.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TailParams {
    /// Length from the pin to the end mass, m (`l` in eq. 7).
    pub length: f64,
    /// The mass at the tail's end, kg.
    pub end_mass: f64,
    /// The spar's own mass, kg.
    pub spar_mass: f64,
    /// Relative angle ψ = θ − φ at the lower mechanical stop, rad.
    pub stop_min: f64,
    /// Relative angle ψ at the upper mechanical stop, rad. The paper's tail
    /// has 265° between the two.
    pub stop_max: f64,
    /// Coefficient of restitution of the tail against the housing stop:
    /// 0 is a dead stop, 1 a perfect bounce.
    pub stop_restitution: f64,
}

/// Everything the tail–body model needs to know about one robot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RobotParams {
    /// Mass of the robot without the tail's spar and end mass, kg. The tail
    /// motor, gearbox and housing ride on the body and count here.
    pub body_mass: f64,
    /// Body yaw inertia about its own centre of mass, kg·m² (`I_b`).
    pub body_yaw_inertia: f64,
    /// Half the body length, m (`b`): body centre of mass to the tail pin.
    pub body_half_length: f64,
    /// Half the body width, m (`a`): the legs' lever arm in eq. 13.
    pub body_half_width: f64,
    /// The tail.
    pub tail: TailParams,
    /// Gear ratio of the tail transmission (`η`, motor turns per tail turn).
    pub gear_ratio: f64,
    /// Mechanical efficiency of the drivetrain (`α`, 0 to 1).
    pub drivetrain_efficiency: f64,
    /// Whether the tail can turn the motor (a spur train) or not (a
    /// self-locking worm gear, which holds the tail where it is while the
    /// motor has no effort).
    pub back_drivable: bool,
    /// The tail motor's torque–speed curve at its shaft.
    pub motor: MotorCurve,
}

/// A parameter outside its physical range; `field` is the dotted path of
/// the parameter so a file loader can point at the line that set it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {message}")]
pub struct ParamError {
    /// Dotted path of the offending field, e.g. `tail.length`.
    pub field: String,
    /// What is wrong and what would be valid.
    pub message: String,
}

impl ParamError {
    fn new(field: &str, message: impl Into<String>) -> Self {
        Self {
            field: field.to_string(),
            message: message.into(),
        }
    }
}

impl TailParams {
    /// The model's point mass `m_t`, kg: the end mass and a third of the spar.
    pub fn point_mass(&self) -> f64 {
        self.end_mass + self.spar_mass / 3.0
    }
}

impl RobotParams {
    /// Total mass resting on the legs, kg (`m_b + m_t`).
    pub fn total_mass(&self) -> f64 {
        self.body_mass + self.tail.end_mass + self.tail.spar_mass
    }

    /// The model's body mass `m_b`, kg: the body and two thirds of the spar.
    pub fn model_body_mass(&self) -> f64 {
        self.body_mass + self.tail.spar_mass * 2.0 / 3.0
    }

    /// Reduced mass of body and tail, kg (`k`, eq. 8).
    pub fn reduced_mass(&self) -> f64 {
        self.model_body_mass() * self.tail.point_mass() / self.total_mass()
    }

    /// Effective radius of the friction moment, m: half the body's diagonal
    /// (the paper's `r_eff` in eq. 11).
    pub fn friction_radius(&self) -> f64 {
        self.body_half_length.hypot(self.body_half_width)
    }

    /// Yaw inertia of the whole robot about its centre of mass with the
    /// tail held at relative angle `psi` (rad), kg·m².
    pub fn locked_yaw_inertia(&self, psi: f64) -> f64 {
        let (b, l) = (self.body_half_length, self.tail.length);
        self.body_yaw_inertia + self.reduced_mass() * (b * b + l * l + 2.0 * b * l * psi.cos())
    }

    /// Output torque at the tail (N·m) per unit motor torque (N·m): `η α`
    /// from eq. 10.
    pub fn torque_gain(&self) -> f64 {
        self.gear_ratio * self.drivetrain_efficiency
    }

    /// Check every parameter against its physical range.
    pub fn validate(&self) -> Result<(), ParamError> {
        fn positive(field: &str, value: f64) -> Result<(), ParamError> {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(ParamError::new(
                    field,
                    format!("must be a positive number, got {value}"),
                ))
            }
        }
        positive("body.mass", self.body_mass)?;
        positive("body.yaw_inertia", self.body_yaw_inertia)?;
        positive("body.half_length", self.body_half_length)?;
        positive("body.half_width", self.body_half_width)?;
        positive("tail.length", self.tail.length)?;
        positive("tail.end_mass", self.tail.end_mass)?;
        if !(self.tail.spar_mass.is_finite() && self.tail.spar_mass >= 0.0) {
            return Err(ParamError::new(
                "tail.spar_mass",
                format!("must be zero or positive, got {}", self.tail.spar_mass),
            ));
        }
        positive("drivetrain.gear_ratio", self.gear_ratio)?;
        if !(self.drivetrain_efficiency > 0.0 && self.drivetrain_efficiency <= 1.0) {
            return Err(ParamError::new(
                "drivetrain.efficiency",
                format!("must be in (0, 1], got {}", self.drivetrain_efficiency),
            ));
        }
        let t = &self.tail;
        if !(t.stop_min < 0.0 && t.stop_max > 0.0 && t.stop_max - t.stop_min < 2.0 * PI) {
            return Err(ParamError::new(
                "tail.range",
                "stops must straddle the straight-back position (min < 0 < max) and span less than a full turn",
            ));
        }
        if !(0.0..=1.0).contains(&t.stop_restitution) {
            return Err(ParamError::new(
                "tail.stop_restitution",
                format!("must be in [0, 1], got {}", t.stop_restitution),
            ));
        }
        if !self.motor.is_valid() {
            return Err(ParamError::new(
                "motor",
                "curve needs a positive plateau torque and 0 <= knee speed < no-load speed",
            ));
        }
        Ok(())
    }
}
