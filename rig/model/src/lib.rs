//! `rig-model`: the physics of a tailed legged robot, at the bottom of the
//! flow (`wire` sits beside it; `emulator` and `analysis` stand on it).
//!
//! The planar tail–body model of the TAYLRoACH paper (section III): a rigid
//! body with a point-mass tail on a massless rod, driven through a worm gear
//! by a current-limited DC motor (piecewise-linear torque–speed curve, Fig. 5),
//! Coulomb friction on the body with stick and slip (eq. 11), the tail's range
//! stops with the impact when it hits one, and the theoretical legged-turning
//! limit (eq. 13). Everything here is a pure function of its inputs: no I/O,
//! no clock, no randomness; the integrator's step or tolerance is a documented
//! parameter.

pub mod adaptive;
pub mod dynamics;
pub mod kinematics;
pub mod legs;
pub mod motor;
pub mod ode;
pub mod params;
pub mod studies;

pub use adaptive::Integration;
pub use dynamics::{BodyContact, Ground, Inputs, Simulator, State, TailContact, Tether};
pub use motor::{DcMotor, MotorCurve};
pub use params::{ParamError, RobotParams, TailParams};
