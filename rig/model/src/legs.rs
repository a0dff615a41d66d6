//! The theoretical limit of legged turning (paper eq. 13), the yardstick the
//! tail is measured against in Fig. 8 and the friction study.
//!
//! The best legs can do is drive the outside legs forward and the inside ones
//! back, each sliding at the friction limit: a moment `μ m g a` about the
//! vertical, with `a` half the body width. The worm gear cannot be
//! back-driven, so the tail turns with the body as one rigid piece and the
//! moment acts on the whole robot's yaw inertia.

use crate::params::{GRAVITY, RobotParams};

/// Largest yaw moment sliding legs can apply, N·m (eq. 13).
pub fn max_leg_moment(params: &RobotParams, mu: f64) -> f64 {
    mu * params.total_mass() * GRAVITY * params.body_half_width
}

/// Yaw rate (rad/s) the legs reach after applying their largest moment for
/// `duration` (s) from rest, with the tail held at relative angle `psi`.
pub fn legged_yaw_rate(params: &RobotParams, mu: f64, duration: f64, psi: f64) -> f64 {
    max_leg_moment(params, mu) * duration / params.locked_yaw_inertia(psi)
}
