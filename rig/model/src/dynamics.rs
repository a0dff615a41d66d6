//! The tail–body equations of motion (paper eq. 1–8, 11) and their fixed-step
//! integrator: the heart of the model crate, used by the studies beside it and
//! by the emulator's firmware twin.
//!
//! # Geometry and the derivation of eq. 7
//! The body's centre of mass sits a distance `b` ahead of the pin; the tail's
//! point mass `m_t` sits a distance `l` behind the pin. With body yaw `θ`,
//! tail yaw `φ` (both absolute) and `ψ = θ − φ` (eq. 1), the vector from the
//! tail mass to the body's centre of mass is `d = b·e(θ) + l·e(φ)`. Friction
//! acts as a pure moment (no net force), so the system's centre of mass does
//! not accelerate and the body and tail sit at `+m_t/M·d` and `−m_b/M·d` from
//! it. The kinetic energy is then
//!
//! ```text
//! T = ½ (I_b + k b²) θ̇² + ½ k l² φ̇² + k b l cos ψ θ̇ φ̇,   k = m_b m_t / M  (eq. 8)
//! ```
//!
//! and Lagrange's equations with the motor torque `T` acting on the tail and
//! `−T` on the body give
//!
//! ```text
//! [ I_b + k b²   k b l cos ψ ] [θ̈]   [ −T + M_f − k b l sin ψ φ̇² ]
//! [ k b l cos ψ  k l²        ] [φ̈] = [  T       + k b l sin ψ θ̇² ]
//! ```
//!
//! The mass matrix is the paper's. **The first row's velocity term is printed
//! in the paper with a plus sign; the derivation gives a minus.** The two
//! rows must be mirror images under swapping body and tail (which flips the
//! sign of ψ), and only the minus conserves angular momentum in free fall: the
//! test `printed_sign_of_eq7_breaks_conservation` shows the drift the printed
//! sign causes. This module uses the derived sign.
//!
//! # Contacts
//! Two switches change the system between steps, never inside one:
//! - the body against the ground sticks (`θ̇ = 0` held by static friction up
//!   to `μ_s (m_b + m_t) g r_eff`) or slides (kinetic friction, eq. 11);
//! - the tail swings free or rests against one of its two housing stops. A
//!   free tail reaching a stop is an impact that conserves the system's
//!   angular momentum and reverses the relative speed times the restitution.
//!
//! Within a step the contact state is fixed and the smooth equations are
//! integrated by classical Runge–Kutta (RK4) at the step size handed in
//! ([`Simulator::step`], the reference), or by the adaptive Dormand–Prince
//! pair with every switch located as an event ([`Simulator::advance`], in
//! `adaptive`, what the twin and the studies use).

use crate::params::{GRAVITY, RobotParams};

/// Default integration step, s. At 10 µs the free-fall results agree with a
/// step of half the size to better than 1e-7 relative, and 1 ms of firmware
/// time is a whole number of steps.
pub const DEFAULT_STEP: f64 = 1e-5;

/// Below this relative tail speed after an impact (rad/s) the tail is taken
/// to rest against the stop instead of bouncing on.
const REST_SPEED: f64 = 1e-2;

/// The ground under the legs, as effective Coulomb friction coefficients.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ground {
    /// Kinetic (sliding) coefficient, the paper's `μ_d`.
    pub mu_kinetic: f64,
    /// Static coefficient: how much moment the stuck body can resist before
    /// it breaks free.
    pub mu_static: f64,
    /// Speed at which the feet already slide over the ground before any
    /// yaw, m/s; 0 for the paper's eq. 11.
    ///
    /// A running robot's feet slip fore and aft with every stride. Coulomb
    /// friction opposes a foot's whole slip velocity, so a yaw rate `θ̇`
    /// adds a sideways slip `θ̇ r` to the slip `v` already there and only the
    /// sideways share of the friction force resists the turn:
    /// `M_f = −μ N r · θ̇ r / √((θ̇ r)² + v²)`. It tends to eq. 11 when the
    /// turn is fast beside the slip and is linear in `θ̇` (no stiction at
    /// all) when it is slow. The emulator's twin uses this; the model's
    /// predictions keep eq. 11.
    pub slip_speed: f64,
    /// Yaw rate the legs' differential drive turns the body at when
    /// nothing else acts on it, rad/s (0 with both sides at one frequency);
    /// only feet that slide (`slip_speed > 0`) carry it. The feet's
    /// friction opposes their slip over the ground, so with the legs
    /// steering it drags the body towards this rate rather than towards
    /// rest: `M_f = −μ N r · u / √(u² + v²)`, `u = (θ̇ − legs_yaw_rate) r`.
    /// See [`Ground::legs_yaw_rate`] for where the rate comes from.
    pub legs_yaw_rate: f64,
}

impl Ground {
    /// No ground contact: the robot in free fall.
    pub const FREE_FALL: Ground = Ground {
        mu_kinetic: 0.0,
        mu_static: 0.0,
        slip_speed: 0.0,
        legs_yaw_rate: 0.0,
    };

    /// One effective coefficient for sticking and sliding alike, as the
    /// paper's model uses.
    pub fn coulomb(mu: f64) -> Self {
        Ground {
            mu_kinetic: mu,
            mu_static: mu,
            slip_speed: 0.0,
            legs_yaw_rate: 0.0,
        }
    }

    /// Feet that already slide at `slip_speed` (m/s) on ground of
    /// coefficient `mu`: see [`Ground::slip_speed`].
    pub fn sliding_feet(mu: f64, slip_speed: f64) -> Self {
        Ground {
            mu_kinetic: mu,
            mu_static: mu,
            slip_speed: slip_speed.max(0.0),
            legs_yaw_rate: 0.0,
        }
    }

    /// The same feet with the two sides' legs driving them at `left` and
    /// `right` m/s (skid steering, paper I and II-A), on a body of
    /// `params`' size.
    ///
    /// Where the rate comes from: lump each side's feet at the body's
    /// corners, (±b, ±a) from the centre of mass, the friction radius
    /// `r = √(a² + b²)` of eq. 11. Turning at `θ̇` slides a foot sideways
    /// at `θ̇ b` and fore and aft at `θ̇ a`, while the legs push each side's
    /// feet back at its own speed, so a side's feet slip fore and aft
    /// by `±((right − left)/2 − θ̇ a)` more than on a straight run. While
    /// the slip is slow beside the stride's own slip `v`, every foot's
    /// friction is that slip times `μ N / v` (the linear end of the
    /// formula above), and the moments about the centre of mass sum to
    /// `(μ N / v) · (a (right − left)/2 − θ̇ r²)`. It vanishes at
    /// `θ̇ = (right − left) a / (2 r²)`: the kinematic rate of a
    /// differential drive, `(right − left) / 2a`, cut by `(a / r)²` for the
    /// fore and aft feet scrubbing sideways. A long, narrow body turns
    /// on its legs far slower than its kinematics say.
    ///
    /// Assumed: friction the same in every direction of slip (the stride's
    /// own slip is fore and aft, so a steering slip along it meets a little
    /// less than this), and the feet at the corners, as eq. 11's friction
    /// radius has them; three feet a side at −b, 0 and +b would give
    /// `a² / (a² + ⅔ b²)` instead, about 40 % more for this body. The rate
    /// is where the formula's moment vanishes whatever the slip, so a
    /// differential past the linear range (flat out at 10 Hz it equals `v`)
    /// changes how fast the body gets there, not where.
    pub fn legs_yaw_rate(self, params: &RobotParams, left: f64, right: f64) -> Self {
        let a = params.body_half_width;
        let r = params.friction_radius();
        Ground {
            legs_yaw_rate: (right - left) * a / (2.0 * r * r),
            ..self
        }
    }

    /// Whether the feet slide before any yaw (no stiction).
    pub(crate) fn feet_sliding(&self) -> bool {
        self.slip_speed > 0.0
    }
}

/// A compliant link between the body and the ground: a standing robot's
/// hip flexures. A torsional spring and damper pull the body towards the
/// anchor (the feet's yaw); the moment is capped by what the feet's friction
/// holds, and past the cap the feet slide, the anchor going with them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tether {
    /// Yaw stiffness, N·m/rad.
    pub stiffness: f64,
    /// Yaw damping, N·m·s/rad.
    pub damping: f64,
    /// The most moment the feet's friction holds, N·m.
    pub limit: f64,
    /// Yaw of the feet, rad.
    pub anchor: f64,
}

impl Tether {
    /// The spring and damper's moment on the body at yaw `theta` and rate
    /// `theta_dot`, before the cap.
    pub(crate) fn spring(&self, theta: f64, theta_dot: f64) -> f64 {
        -self.stiffness * (theta - self.anchor) - self.damping * theta_dot
    }

    /// Where the anchor is while the feet slide with the moment at `moment`.
    pub(crate) fn sliding_anchor(&self, moment: f64, theta: f64, theta_dot: f64) -> f64 {
        theta + (moment + self.damping * theta_dot) / self.stiffness
    }

    /// The moment on the body (N·m) at `theta` and `theta_dot`, the anchor
    /// moved if the feet slip: the rule a fixed step applies at its start.
    pub fn moment(&mut self, theta: f64, theta_dot: f64) -> f64 {
        let spring = self.spring(theta, theta_dot);
        if spring.abs() <= self.limit {
            return spring;
        }
        let m = self.limit.copysign(spring);
        self.anchor = self.sliding_anchor(m, theta, theta_dot);
        m
    }
}

/// What drives the system during a step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Inputs {
    /// Tail motor effort in `-1..=1` (PWM duty with sign). Positive drives
    /// the tail towards larger `φ − θ`, which yaws the body negatively.
    pub tail_effort: f64,
    /// Any other moment on the body about the vertical, N·m (legged
    /// steering, for the emulator). Positive yaws the body positively.
    pub body_moment: f64,
}

/// The body's contact with the ground.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BodyContact {
    /// Held by static friction; `θ̇ = 0`.
    Stuck,
    /// Sliding with positive yaw rate; friction acts negatively.
    SlidingPositive,
    /// Sliding with negative yaw rate; friction acts positively.
    SlidingNegative,
}

/// The tail's contact with its housing stops.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TailContact {
    /// Swinging freely between the stops.
    Free,
    /// Resting against the stop at `ψ = stop_min`.
    AtMinStop,
    /// Resting against the stop at `ψ = stop_max`.
    AtMaxStop,
    /// Held where it is by a drive that cannot be back-driven (a
    /// self-locking worm gear) while the motor has no effort.
    Held,
}

/// The full state of the tail–body system.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State {
    /// Time since the start, s.
    pub time: f64,
    /// Body yaw θ, rad.
    pub theta: f64,
    /// Tail yaw φ, rad.
    pub phi: f64,
    /// Body yaw rate θ̇, rad/s.
    pub theta_dot: f64,
    /// Tail yaw rate φ̇, rad/s.
    pub phi_dot: f64,
    /// Work the motor has done on the system since the start, J.
    pub motor_work: f64,
    /// Body–ground contact.
    pub body: BodyContact,
    /// Tail–stop contact.
    pub tail: TailContact,
    /// Number of tail impacts on a stop since the start.
    pub stop_impacts: u32,
}

impl State {
    /// At rest at time zero: body yaw `theta`, tail at relative angle `psi`,
    /// the body stuck, the tail free (or resting on a stop if `psi` is one).
    pub fn at_rest(params: &RobotParams, theta: f64, psi: f64) -> Self {
        let tail = if psi <= params.tail.stop_min {
            TailContact::AtMinStop
        } else if psi >= params.tail.stop_max {
            TailContact::AtMaxStop
        } else {
            TailContact::Free
        };
        let psi = psi.clamp(params.tail.stop_min, params.tail.stop_max);
        State {
            time: 0.0,
            theta,
            phi: theta - psi,
            theta_dot: 0.0,
            phi_dot: 0.0,
            motor_work: 0.0,
            body: BodyContact::Stuck,
            tail,
            stop_impacts: 0,
        }
    }

    /// Relative tail angle ψ = θ − φ (eq. 1), rad.
    pub fn psi(&self) -> f64 {
        self.theta - self.phi
    }

    /// Relative tail speed ψ̇, rad/s.
    pub fn psi_dot(&self) -> f64 {
        self.theta_dot - self.phi_dot
    }
}

/// The continuous part of the state that RK4 integrates.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Smooth {
    pub(crate) theta: f64,
    pub(crate) phi: f64,
    pub(crate) theta_dot: f64,
    pub(crate) phi_dot: f64,
    pub(crate) motor_work: f64,
}

impl Smooth {
    pub(crate) fn of(s: &State) -> Self {
        Smooth {
            theta: s.theta,
            phi: s.phi,
            theta_dot: s.theta_dot,
            phi_dot: s.phi_dot,
            motor_work: s.motor_work,
        }
    }

    fn axpy(&self, h: f64, d: &Smooth) -> Smooth {
        Smooth {
            theta: self.theta + h * d.theta,
            phi: self.phi + h * d.phi,
            theta_dot: self.theta_dot + h * d.theta_dot,
            phi_dot: self.phi_dot + h * d.phi_dot,
            motor_work: self.motor_work + h * d.motor_work,
        }
    }
}

/// Mass matrix entries at one relative angle.
#[derive(Debug, Clone, Copy)]
pub(crate) struct MassMatrix {
    pub(crate) m11: f64,
    pub(crate) m12: f64,
    pub(crate) m22: f64,
    /// `k b l sin ψ`, the coefficient of the velocity terms.
    pub(crate) coupling_sin: f64,
}

impl MassMatrix {
    pub(crate) fn sum(&self) -> f64 {
        self.m11 + 2.0 * self.m12 + self.m22
    }
}

/// Integrates the tail–body system: by fixed steps ([`Simulator::step`]) or
/// adaptively with events ([`Simulator::advance`]).
#[derive(Debug, Clone)]
pub struct Simulator {
    pub(crate) params: RobotParams,
    pub(crate) step: f64,
    pub(crate) state: State,
    pub(crate) normal_moment_arm: f64,
    /// The friction radius of eq. 11, m.
    friction_radius: f64,
    /// `I_b + k b²`, `k l²` and `k b l`: the mass matrix's constant parts.
    pub(crate) inertia_terms: (f64, f64, f64),
    pub(crate) tether: Option<Tether>,
    pub(crate) adaptive: crate::adaptive::AdaptiveState,
}

impl Simulator {
    /// A simulator of `params` from `initial`, integrating with step `step`
    /// (s; see [`DEFAULT_STEP`]).
    pub fn new(params: RobotParams, initial: State, step: f64) -> Self {
        Simulator {
            normal_moment_arm: params.total_mass() * GRAVITY * params.friction_radius(),
            friction_radius: params.friction_radius(),
            inertia_terms: {
                let (k, b, l) = (
                    params.reduced_mass(),
                    params.body_half_length,
                    params.tail.length,
                );
                (params.body_yaw_inertia + k * b * b, k * l * l, k * b * l)
            },
            params,
            step,
            state: initial,
            tether: None,
            adaptive: crate::adaptive::AdaptiveState::new(step),
        }
    }

    /// The current state.
    pub fn state(&self) -> &State {
        &self.state
    }

    /// The parameters being simulated.
    pub fn params(&self) -> &RobotParams {
        &self.params
    }

    /// Set body and tail turning together at `rate` (rad/s), as a hand
    /// that lets the robot go might.
    pub fn spin(&mut self, rate: f64) {
        self.state.theta_dot = rate;
        self.state.phi_dot = rate;
    }

    /// Go on from the current state with other parameters (a trial's
    /// battery voltage, say).
    pub fn set_params(&mut self, params: RobotParams) {
        let (tether, adaptive) = (self.tether, self.adaptive.clone());
        *self = Simulator::new(params, self.state, self.step);
        self.tether = tether;
        self.adaptive = adaptive;
    }

    /// Link the body to the ground by `tether` (a standing robot's
    /// flexures), or free it with `None`.
    pub fn set_tether(&mut self, tether: Option<Tether>) {
        self.tether = tether;
        self.adaptive.tether_slip = None;
    }

    /// The tether, with its anchor where the integration left it.
    pub fn tether(&self) -> Option<Tether> {
        self.tether
    }

    /// The integration step, s.
    pub fn step_size(&self) -> f64 {
        self.step
    }

    pub(crate) fn mass_matrix(&self, psi: f64) -> MassMatrix {
        let (sin, cos) = psi.sin_cos();
        self.mass_matrix_of(sin, cos)
    }

    /// The mass matrix from `sin ψ` and `cos ψ`.
    pub(crate) fn mass_matrix_of(&self, sin: f64, cos: f64) -> MassMatrix {
        let (m11, m22, kbl) = self.inertia_terms;
        MassMatrix {
            m11,
            m12: kbl * cos,
            m22,
            coupling_sin: kbl * sin,
        }
    }

    /// Tail torque (N·m, acting on the tail, its reaction on the body) for
    /// the given relative rate `phi_dot - theta_dot` and effort.
    pub fn tail_torque(&self, tail_rate_relative: f64, effort: f64) -> f64 {
        let effort = effort.clamp(-1.0, 1.0);
        if effort == 0.0 {
            return 0.0;
        }
        let drive = effort.signum();
        let motor_speed = drive * self.params.gear_ratio * tail_rate_relative;
        drive * self.params.torque_gain() * self.params.motor.torque(motor_speed, effort.abs())
    }

    /// Total angular momentum of body and tail about the system's centre of
    /// mass, kg·m²/s (the sum of eq. 2 and eq. 3).
    pub fn angular_momentum(&self, s: &State) -> f64 {
        let m = self.mass_matrix(s.psi());
        (m.m11 + m.m12) * s.theta_dot + (m.m12 + m.m22) * s.phi_dot
    }

    /// Kinetic energy of body and tail, J.
    pub fn kinetic_energy(&self, s: &State) -> f64 {
        let m = self.mass_matrix(s.psi());
        0.5 * (m.m11 * s.theta_dot * s.theta_dot
            + 2.0 * m.m12 * s.theta_dot * s.phi_dot
            + m.m22 * s.phi_dot * s.phi_dot)
    }

    /// Forces on the two rows without ground friction: `(f1, f2)`.
    fn free_forces(&self, x: &Smooth, m: &MassMatrix, inputs: &Inputs) -> (f64, f64) {
        let torque = self.tail_torque(x.phi_dot - x.theta_dot, inputs.tail_effort);
        Self::forces_with(torque, x, m, inputs)
    }

    /// The rows' forces given the tail torque.
    pub(crate) fn forces_with(
        torque: f64,
        x: &Smooth,
        m: &MassMatrix,
        inputs: &Inputs,
    ) -> (f64, f64) {
        let f1 = -torque + inputs.body_moment - m.coupling_sin * x.phi_dot * x.phi_dot;
        let f2 = torque + m.coupling_sin * x.theta_dot * x.theta_dot;
        (f1, f2)
    }

    /// The ground's moment on the body at yaw rate `theta_dot` under
    /// contact `body`, N·m.
    pub(crate) fn friction_moment(
        &self,
        body: BodyContact,
        theta_dot: f64,
        ground: &Ground,
    ) -> f64 {
        let limit = ground.mu_kinetic * self.normal_moment_arm;
        if ground.feet_sliding() {
            let sideways = (theta_dot - ground.legs_yaw_rate) * self.friction_radius;
            // √(u² + v²) rather than `hypot`: speeds of metres a second
            // neither overflow nor underflow, and this runs at every
            // evaluation of a running robot's right-hand side.
            let slip = (sideways * sideways + ground.slip_speed * ground.slip_speed).sqrt();
            return -limit * sideways / slip;
        }
        match body {
            BodyContact::Stuck => 0.0,
            BodyContact::SlidingPositive => -limit,
            BodyContact::SlidingNegative => limit,
        }
    }

    /// Time derivative of the smooth state under fixed contacts.
    fn derivative(
        &self,
        x: &Smooth,
        body: BodyContact,
        tail: TailContact,
        inputs: &Inputs,
        ground: &Ground,
    ) -> Smooth {
        let torque = self.tail_torque(x.phi_dot - x.theta_dot, inputs.tail_effort);
        let m = self.mass_matrix(x.theta - x.phi);
        self.derivative_with(torque, x, &m, (body, tail), inputs, ground)
    }

    /// [`Self::derivative`] with the tail torque and the mass matrix given
    /// (the adaptive integrator holds the motor curve on one of its pieces,
    /// and carries `cos ψ` and `sin ψ` in its state).
    pub(crate) fn derivative_with(
        &self,
        torque: f64,
        x: &Smooth,
        m: &MassMatrix,
        (body, tail): (BodyContact, TailContact),
        inputs: &Inputs,
        ground: &Ground,
    ) -> Smooth {
        let m = *m;
        let (f1, f2) = Self::forces_with(torque, x, &m, inputs);
        let friction = self.friction_moment(body, x.theta_dot, ground);
        let (theta_dd, phi_dd) = match (body, tail) {
            (BodyContact::Stuck, TailContact::Free) => (0.0, f2 / m.m22),
            (BodyContact::Stuck, _) => (0.0, 0.0),
            (_, TailContact::Free) => {
                let f1 = f1 + friction;
                let det = m.m11 * m.m22 - m.m12 * m.m12;
                (
                    (m.m22 * f1 - m.m12 * f2) / det,
                    (m.m11 * f2 - m.m12 * f1) / det,
                )
            }
            (_, _) => {
                // Tail locked to the body: one rigid body, the motor torque
                // and the stop's reaction are internal and cancel.
                let alpha = (f1 + friction + f2) / m.sum();
                (alpha, alpha)
            }
        };
        Smooth {
            theta: x.theta_dot,
            phi: x.phi_dot,
            theta_dot: theta_dd,
            phi_dot: phi_dd,
            motor_work: torque * (x.phi_dot - x.theta_dot),
        }
    }

    /// Settle which contacts hold at the start of a step: a stuck body whose
    /// holding moment exceeds static friction breaks free, a tail resting on
    /// a stop that would have to be pulled back leaves it.
    pub(crate) fn resolve_contacts(&mut self, inputs: &Inputs, ground: &Ground) {
        self.hold_or_release_worm(inputs);
        let x = Smooth::of(&self.state);
        let m = self.mass_matrix(self.state.psi());
        let (f1, f2) = self.free_forces(&x, &m, inputs);
        if ground.feet_sliding() {
            // Feet that already slide have no stiction: the body is never
            // stuck, and its friction is smooth in the yaw rate.
            self.state.body = if self.state.theta_dot >= 0.0 {
                BodyContact::SlidingPositive
            } else {
                BodyContact::SlidingNegative
            };
        }
        // Two passes: releasing one contact can change what the other needs.
        for _ in 0..2 {
            let friction = self.friction_moment(self.state.body, x.theta_dot, ground);
            let s = &mut self.state;
            if s.tail != TailContact::Free {
                // Stop reaction on the tail (its reaction on the body is the
                // opposite) needed to keep ψ̈ = 0.
                let alpha = match s.body {
                    BodyContact::Stuck => 0.0,
                    _ => (f1 + f2 + friction) / m.sum(),
                };
                let reaction = (m.m12 + m.m22) * alpha - f2;
                let holds = match s.tail {
                    TailContact::AtMaxStop => reaction >= 0.0,
                    TailContact::AtMinStop => reaction <= 0.0,
                    TailContact::Free | TailContact::Held => true,
                };
                if !holds {
                    s.tail = TailContact::Free;
                }
            }
            if s.body == BodyContact::Stuck {
                // Friction moment needed to keep θ̈ = 0 under the current
                // tail contact.
                let needed = match s.tail {
                    TailContact::Free => m.m12 * (f2 / m.m22) - f1,
                    _ => -(f1 + f2),
                };
                if needed.abs() > ground.mu_static * self.normal_moment_arm {
                    // Friction opposes the motion, so the body starts to
                    // slide against the sign of the moment it needed.
                    s.body = if needed < 0.0 {
                        BodyContact::SlidingPositive
                    } else {
                        BodyContact::SlidingNegative
                    };
                }
            }
        }
    }

    /// A drive that cannot be back-driven locks the tail to the body the
    /// moment its motor has no effort, and lets go when effort returns. The
    /// lock is an internal impulse: the system's angular momentum is kept
    /// and the relative speed goes to zero.
    pub(crate) fn hold_or_release_worm(&mut self, inputs: &Inputs) {
        if self.params.back_drivable {
            return;
        }
        let s = self.state;
        let idle = inputs.tail_effort == 0.0;
        match (s.tail, idle) {
            (TailContact::Held, false) => self.state.tail = TailContact::Free,
            (TailContact::Free, true) => {
                let m = self.mass_matrix(s.psi());
                let rate = self.angular_momentum(&s) / m.sum();
                let s = &mut self.state;
                s.theta_dot = rate;
                s.phi_dot = rate;
                s.tail = TailContact::Held;
                if s.body == BodyContact::Stuck && rate != 0.0 {
                    s.body = if rate > 0.0 {
                        BodyContact::SlidingPositive
                    } else {
                        BodyContact::SlidingNegative
                    };
                }
            }
            _ => {}
        }
    }

    /// Advance one step under `inputs` on `ground`. A tether's moment is
    /// taken at the step's start and held through it.
    pub fn step(&mut self, inputs: &Inputs, ground: &Ground) {
        let tethered;
        let inputs = match &mut self.tether {
            None => inputs,
            Some(t) => {
                tethered = Inputs {
                    body_moment: inputs.body_moment
                        + t.moment(self.state.theta, self.state.theta_dot),
                    ..*inputs
                };
                &tethered
            }
        };
        self.resolve_contacts(inputs, ground);
        let (body, tail) = (self.state.body, self.state.tail);
        let h = self.step;
        let x0 = Smooth::of(&self.state);
        let psi_dot_before = self.state.psi_dot();
        let k1 = self.derivative(&x0, body, tail, inputs, ground);
        let k2 = self.derivative(&x0.axpy(h / 2.0, &k1), body, tail, inputs, ground);
        let k3 = self.derivative(&x0.axpy(h / 2.0, &k2), body, tail, inputs, ground);
        let k4 = self.derivative(&x0.axpy(h, &k3), body, tail, inputs, ground);
        let x = Smooth {
            theta: x0.theta + h / 6.0 * (k1.theta + 2.0 * k2.theta + 2.0 * k3.theta + k4.theta),
            phi: x0.phi + h / 6.0 * (k1.phi + 2.0 * k2.phi + 2.0 * k3.phi + k4.phi),
            theta_dot: x0.theta_dot
                + h / 6.0 * (k1.theta_dot + 2.0 * k2.theta_dot + 2.0 * k3.theta_dot + k4.theta_dot),
            phi_dot: x0.phi_dot
                + h / 6.0 * (k1.phi_dot + 2.0 * k2.phi_dot + 2.0 * k3.phi_dot + k4.phi_dot),
            motor_work: x0.motor_work
                + h / 6.0
                    * (k1.motor_work + 2.0 * k2.motor_work + 2.0 * k3.motor_work + k4.motor_work),
        };
        let s = &mut self.state;
        s.time += h;
        s.theta = x.theta;
        s.phi = x.phi;
        s.theta_dot = x.theta_dot;
        s.phi_dot = x.phi_dot;
        s.motor_work = x.motor_work;
        self.stop_sliding_body_that_reversed(ground);
        let psi_dot_gain = (self.state.psi_dot() - psi_dot_before).abs();
        // A rebound the drive cancels within the rest time ends at rest on
        // the stop (the same rule, as a time, the adaptive integration
        // applies; at 10 µs it is four steps).
        self.hit_stops(psi_dot_gain / h * crate::adaptive::BOUNCE_REST_TIME);
    }

    /// Advance by whole steps until `duration` (s) more has passed.
    pub fn run_for(&mut self, duration: f64, inputs: &Inputs, ground: &Ground) {
        let steps = (duration / self.step).round() as u64;
        for _ in 0..steps {
            self.step(inputs, ground);
        }
    }

    /// Kinetic friction cannot reverse a slide: a body whose yaw rate crossed
    /// zero during the step comes to rest, through a friction impulse on the
    /// body row alone (so the tail's share of the momentum stays right); the
    /// next step's contact check decides whether it stays stuck.
    pub(crate) fn stop_sliding_body_that_reversed(&mut self, ground: &Ground) {
        if ground.feet_sliding() {
            // Smooth friction vanishes at zero rate: nothing to catch.
            return;
        }
        let s = self.state;
        let reversed = match s.body {
            BodyContact::Stuck => false,
            BodyContact::SlidingPositive => s.theta_dot <= 0.0,
            BodyContact::SlidingNegative => s.theta_dot >= 0.0,
        };
        if !reversed {
            return;
        }
        if ground.mu_kinetic == 0.0 {
            // Without friction nothing stops the body: it just turns back.
            self.state.body = if s.theta_dot > 0.0 {
                BodyContact::SlidingPositive
            } else {
                BodyContact::SlidingNegative
            };
            return;
        }
        self.bring_body_to_rest();
    }

    /// A friction impulse on the body row alone takes the body's yaw rate to
    /// zero (the tail's share of the momentum stays right), and the body
    /// sticks; the next contact check decides whether it stays stuck.
    pub(crate) fn bring_body_to_rest(&mut self) {
        let m = self.mass_matrix(self.state.psi());
        let s = &mut self.state;
        if s.tail == TailContact::Free {
            // Impulse J on the θ row only: Δv = M⁻¹ (J, 0), chosen so Δθ̇ = −θ̇.
            let det = m.m11 * m.m22 - m.m12 * m.m12;
            let impulse = -s.theta_dot * det / m.m22;
            s.phi_dot += -m.m12 / det * impulse;
        } else {
            s.phi_dot -= s.theta_dot;
        }
        s.theta_dot = 0.0;
        s.body = BodyContact::Stuck;
    }

    /// A free tail that passed a stop during the step is put back on the stop
    /// and the impact exchanges momentum: the system's angular momentum is
    /// conserved (the impulse is internal) and the relative speed reverses,
    /// scaled by the restitution.
    /// A rebound slower than `min_bounce` (rad/s) ends at rest on the stop.
    pub(crate) fn hit_stops(&mut self, min_bounce: f64) {
        let tail = self.params.tail;
        let s = self.state;
        if s.tail != TailContact::Free {
            return;
        }
        let psi = s.psi();
        if psi > tail.stop_max {
            self.impact(TailContact::AtMaxStop, min_bounce);
        } else if psi < tail.stop_min {
            self.impact(TailContact::AtMinStop, min_bounce);
        }
    }

    /// The tail meets the stop of `contact`: put it on the stop and exchange
    /// momentum (see [`Self::hit_stops`]).
    pub(crate) fn impact(&mut self, contact: TailContact, min_bounce: f64) {
        let tail = self.params.tail;
        let s = self.state;
        let stop = match contact {
            TailContact::AtMinStop => tail.stop_min,
            _ => tail.stop_max,
        };
        let momentum = self.angular_momentum(&s);
        let m = self.mass_matrix(stop);
        let rebound = -tail.stop_restitution * s.psi_dot();
        let rebound = if rebound.abs() < REST_SPEED.max(min_bounce) {
            0.0
        } else {
            rebound
        };
        // θ̇ − φ̇ = rebound and (m11+m12) θ̇ + (m12+m22) φ̇ = momentum.
        let theta_dot = (momentum + (m.m12 + m.m22) * rebound) / m.sum();
        let s = &mut self.state;
        s.phi = s.theta - stop;
        s.theta_dot = theta_dot;
        s.phi_dot = theta_dot - rebound;
        s.stop_impacts += 1;
        if rebound == 0.0 {
            s.tail = contact;
        }
        // An impulse overwhelms any finite static friction, and sets the
        // direction of any slide that follows.
        s.body = if theta_dot > 0.0 {
            BodyContact::SlidingPositive
        } else if theta_dot < 0.0 {
            BodyContact::SlidingNegative
        } else {
            BodyContact::Stuck
        };
    }
}

#[cfg(test)]
#[path = "dynamics_tests.rs"]
pub(crate) mod tests;
