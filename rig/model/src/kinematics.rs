//! Positions, velocities, momentum and energy of the body and the tail mass
//! in Cartesian terms, straight from eq. 2–3: an independent check on the
//! generalized-coordinate equations in `dynamics`, used by its tests and by
//! the free-fall study to report how well angular momentum is conserved.

use crate::dynamics::State;
use crate::params::RobotParams;

/// A planar vector, m or m/s.
type Vec2 = [f64; 2];

fn cross(a: Vec2, b: Vec2) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

/// Body centre and tail mass relative to the system's centre of mass:
/// `(r_b, v_b, r_t, v_t)`.
pub fn positions_and_velocities(p: &RobotParams, s: &State) -> (Vec2, Vec2, Vec2, Vec2) {
    let (m_b, m_t) = (p.model_body_mass(), p.tail.point_mass());
    let total = m_b + m_t;
    let (b, l) = (p.body_half_length, p.tail.length);
    let (st, ct) = s.theta.sin_cos();
    let (sp, cp) = s.phi.sin_cos();
    // d points from the tail mass to the body's centre of mass.
    let d = [b * ct + l * cp, b * st + l * sp];
    let d_dot = [
        -b * st * s.theta_dot - l * sp * s.phi_dot,
        b * ct * s.theta_dot + l * cp * s.phi_dot,
    ];
    let scale_b = m_t / total;
    let scale_t = -m_b / total;
    (
        [scale_b * d[0], scale_b * d[1]],
        [scale_b * d_dot[0], scale_b * d_dot[1]],
        [scale_t * d[0], scale_t * d[1]],
        [scale_t * d_dot[0], scale_t * d_dot[1]],
    )
}

/// Angular momentum of the body about the system's centre of mass (eq. 2),
/// kg·m²/s.
pub fn body_angular_momentum(p: &RobotParams, s: &State) -> f64 {
    let (r_b, v_b, _, _) = positions_and_velocities(p, s);
    p.body_yaw_inertia * s.theta_dot + p.model_body_mass() * cross(r_b, v_b)
}

/// Angular momentum of the tail mass about the system's centre of mass
/// (eq. 3), kg·m²/s.
pub fn tail_angular_momentum(p: &RobotParams, s: &State) -> f64 {
    let (_, _, r_t, v_t) = positions_and_velocities(p, s);
    p.tail.point_mass() * cross(r_t, v_t)
}

/// Kinetic energy of body and tail, J.
pub fn kinetic_energy(p: &RobotParams, s: &State) -> f64 {
    let (_, v_b, _, v_t) = positions_and_velocities(p, s);
    0.5 * p.body_yaw_inertia * s.theta_dot * s.theta_dot
        + 0.5 * p.model_body_mass() * (v_b[0] * v_b[0] + v_b[1] * v_b[1])
        + 0.5 * p.tail.point_mass() * (v_t[0] * v_t[0] + v_t[1] * v_t[1])
}
