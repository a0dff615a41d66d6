//! [`Simulator::advance`]: the tail–body equations of `dynamics` integrated
//! by the adaptive Dormand–Prince pair of `ode`, with every switch of the
//! model located as an event instead of waiting for the end of a fixed step.
//! The twin's control loop and the model's studies run on this; the fixed
//! step stays beside it as the reference it is checked against.
//!
//! Between events the right-hand side is smooth: each switch holds one
//! branch of its law until its event function (positive while the branch
//! holds) falls through zero.
//! - The motor curve (`motor`) sits on its plateau, its falling line or at
//!   zero; the kinks between them are events (knee, no-load point).
//! - A stuck body holds until the friction moment it needs reaches the
//!   static limit; a sliding body on Coulomb friction slides until its yaw
//!   rate reaches zero. Feet that already slide have smooth friction and no
//!   switch at all.
//! - A free tail swings until it reaches a stop (the impact is applied at
//!   the event); a tail resting on a stop stays until the stop's reaction
//!   changes sign.
//! - A tether (the flexures of a standing robot) holds its anchor until its
//!   spring reaches what the feet's friction holds, then slides with it
//!   until the spring would slacken.
//!
//! At an event the integrator stands at the switch's time; the switch is
//! taken in the direction the crossing says (not re-judged from a state that
//! sits on the switch to rounding), its consequences are settled by the same
//! contact rules the fixed step uses, and the integration restarts.

use crate::dynamics::{BodyContact, Ground, Inputs, Simulator, Smooth, State, TailContact};
use crate::ode::{Dopri5, Stop, Tolerance};

/// Local error tolerance of the twin and the studies. At 1e-9 relative the
/// paper campaign's trial results agree with a run at 1e-11 to 1e-10 or
/// better in every value; fixed steps come closer to them as they shrink,
/// but take each switch at a step's end (`benches/accuracy`).
pub const DEFAULT_TOLERANCE: Tolerance = Tolerance {
    rtol: 1e-9,
    atol: 1e-12,
};

/// How the equations are integrated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Integration {
    /// Adaptive steps to this local tolerance, every switch an event.
    Adaptive(Tolerance),
    /// Fixed RK4 steps of this size, s, switches taken at step ends: the
    /// reference the adaptive integration is checked against.
    Fixed(f64),
}

impl Default for Integration {
    fn default() -> Self {
        Integration::Adaptive(DEFAULT_TOLERANCE)
    }
}

impl std::fmt::Display for Integration {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Integration::Adaptive(t) => {
                write!(f, "adaptive (Dormand–Prince 5(4), rtol {:e})", t.rtol)
            }
            Integration::Fixed(h) => write!(f, "fixed RK4 steps of {} µs", h * 1e6),
        }
    }
}

/// A rebound the drive cancels within this time is too short to matter:
/// the tail rests on the stop instead of bouncing ever smaller. Both
/// integrations apply it (it was the fixed step's four 10 µs steps).
pub const BOUNCE_REST_TIME: f64 = 4.0e-5;

/// More events than this within one call means the switches chatter (a
/// contact on the edge of holding): the rest of the call is taken by fixed
/// steps, whose contact rules settle it, and the fact is counted.
const MOST_EVENTS_PER_CALL: u32 = 1000;

/// Which piece of the motor's torque–speed curve it is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum MotorPiece {
    /// No effort: no torque.
    Off,
    /// The current-limited plateau.
    Plateau,
    /// The falling line between knee and no-load point.
    Line,
    /// Past the no-load point: the bridge does not brake.
    Zero,
}

/// The switches, one per event function the integrator watches.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Switch {
    /// The motor passed its knee (plateau ↔ line).
    MotorKnee,
    /// The motor passed its no-load point (line ↔ zero).
    MotorNoLoad,
    /// A stuck body broke free, or a sliding body came to rest.
    BodyContact,
    /// A free tail reached a stop, or a resting one left it.
    TailStop,
    /// A tether's feet started or stopped sliding.
    Tether,
}

/// How often each switch was taken, and what the integrator did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SwitchCounts {
    /// Motor knee crossings.
    pub motor_knee: u64,
    /// Motor no-load crossings.
    pub motor_no_load: u64,
    /// Body stick and slide switches.
    pub body_contact: u64,
    /// Tail stop impacts and releases.
    pub tail_stop: u64,
    /// Tether slip and hold switches.
    pub tether: u64,
    /// Calls that chattered and finished by fixed steps.
    pub chattering: u64,
    /// Calls the adaptive integrator could not finish (a step size fallen
    /// to nothing, a state no longer finite), finished by fixed steps.
    pub fallbacks: u64,
    /// Right-hand side evaluations.
    pub evaluations: u64,
    /// Accepted steps.
    pub steps: u64,
}

/// What the adaptive integration keeps between calls.
#[derive(Debug, Clone)]
pub(crate) struct AdaptiveState {
    /// Step size to try first, s: the last call's, so a quiet stretch does
    /// not start small every millisecond.
    next_step: f64,
    pub(crate) tolerance: Tolerance,
    /// What [`Simulator::integrate`] does.
    pub(crate) integration: Integration,
    /// The direction a sliding tether's moment acts in, while it slides.
    pub(crate) tether_slip: Option<f64>,
    pub(crate) counts: SwitchCounts,
}

impl AdaptiveState {
    pub(crate) fn new(first_step: f64) -> Self {
        AdaptiveState {
            // Chosen from the right-hand side on the first call.
            next_step: 0.0,
            tolerance: DEFAULT_TOLERANCE,
            integration: Integration::Fixed(first_step),
            tether_slip: None,
            counts: SwitchCounts::default(),
        }
    }
}

const EVENTS: usize = 8;
/// Event functions, in this order: motor knee, motor no-load, body (two),
/// tail (two), tether (two).
const SWITCH_OF_EVENT: [Switch; EVENTS] = [
    Switch::MotorKnee,
    Switch::MotorNoLoad,
    Switch::BodyContact,
    Switch::BodyContact,
    Switch::TailStop,
    Switch::TailStop,
    Switch::Tether,
    Switch::Tether,
];

/// Everything the right-hand side holds fixed between two events.
#[derive(Debug, Clone, Copy)]
struct Modes {
    body: BodyContact,
    tail: TailContact,
    motor: MotorPiece,
    /// The motor's curve at the call's effort.
    curve: MotorAtEffort,
    /// `Some(sign)` while a tether's feet slide.
    tether_slip: Option<f64>,
}

/// The integrated state: the smooth state, then `cos ψ` and `sin ψ`.
/// Carrying the two (ċ = −s ψ̇, ṡ = c ψ̇) spares the right-hand side its
/// trigonometry, most of its cost; they are set exactly from ψ at every
/// (re)start, so they drift by no more than the tolerance over one call.
const N: usize = 7;

fn to_array(x: &Smooth) -> [f64; N] {
    let (sin, cos) = (x.theta - x.phi).sin_cos();
    [
        x.theta,
        x.phi,
        x.theta_dot,
        x.phi_dot,
        x.motor_work,
        cos,
        sin,
    ]
}

fn from_array(y: &[f64; N]) -> Smooth {
    Smooth {
        theta: y[0],
        phi: y[1],
        theta_dot: y[2],
        phi_dot: y[3],
        motor_work: y[4],
    }
}

/// What the integrator needs of the motor at one effort, worked out once
/// a call rather than at every evaluation: the falling line of its curve
/// at the shaft (unclamped) as a function of the relative tail rate, the
/// plateau, and the gain from shaft to tail.
#[derive(Debug, Clone, Copy)]
struct MotorAtEffort {
    slope: f64,
    /// `|effort| · ω₀`: where the line reaches zero, in motor speed.
    reach: f64,
    /// Motor speed per unit of relative tail rate, in the drive's sense.
    speed_per_rate: f64,
    plateau: f64,
    /// Tail torque per shaft torque, in the drive's sense.
    drive: f64,
}

impl MotorAtEffort {
    fn of(sim: &Simulator, effort: f64) -> Self {
        let curve = sim.params.motor;
        MotorAtEffort {
            slope: curve.plateau_torque / (curve.no_load_speed - curve.knee_speed),
            reach: effort.abs() * curve.no_load_speed,
            speed_per_rate: effort.signum() * sim.params.gear_ratio,
            plateau: curve.plateau_torque,
            drive: effort.signum() * sim.params.torque_gain(),
        }
    }

    /// The falling line's shaft torque at relative tail rate `rate`.
    fn line(&self, rate: f64) -> f64 {
        self.slope * (self.reach - self.speed_per_rate * rate)
    }
}

impl Simulator {
    /// A simulator of `params` from `initial` integrated by `integration`
    /// (what [`Self::integrate`] does; [`Self::step`] and
    /// [`Self::advance`] stay available either way).
    pub fn with_integration(
        params: crate::RobotParams,
        initial: State,
        integration: Integration,
    ) -> Self {
        let mut sim = match integration {
            Integration::Fixed(h) => Simulator::new(params, initial, h),
            Integration::Adaptive(_) => {
                Simulator::new(params, initial, crate::dynamics::DEFAULT_STEP)
            }
        };
        if let Integration::Adaptive(tolerance) = integration {
            sim.adaptive.tolerance = tolerance;
        }
        sim.adaptive.integration = integration;
        sim
    }

    /// Integrate `duration` (s) more by the simulator's integration: whole
    /// fixed steps, or adaptively to the end time.
    pub fn integrate(&mut self, duration: f64, inputs: &Inputs, ground: &Ground) {
        match self.adaptive.integration {
            Integration::Fixed(_) => self.run_for(duration, inputs, ground),
            Integration::Adaptive(_) => self.advance(duration, inputs, ground),
        }
    }

    /// Integrate `duration` (s) more under `inputs` on `ground`, adaptively,
    /// every switch located as an event. Lands exactly on the end time.
    /// What the adaptive integrator cannot finish (see
    /// [`SwitchCounts::fallbacks`]) is finished by fixed steps.
    pub fn advance(&mut self, duration: f64, inputs: &Inputs, ground: &Ground) {
        self.advance_observed(duration, inputs, ground, &mut |_| {})
    }

    /// [`Self::advance`], calling `observe` with the state after every
    /// accepted step and every event.
    pub fn advance_observed(
        &mut self,
        duration: f64,
        inputs: &Inputs,
        ground: &Ground,
        observe: &mut dyn FnMut(&State),
    ) {
        let t_end = self.state.time + duration;
        // An effort past full is full, as the fixed step's torque has it.
        let clamped = Inputs {
            tail_effort: inputs.tail_effort.clamp(-1.0, 1.0),
            ..*inputs
        };
        let inputs = &clamped;
        // The fixed step's own checks first: a tail past a stop goes back
        // on it, a slide labelled against its rate comes to rest. Never so
        // after a switch taken as it should be; a safety net if one was
        // missed, so it cannot carry on.
        self.recover_missed_switches(ground);
        self.settle(inputs, ground, None);
        let mut modes = self.modes(inputs);
        let mut ode = Dopri5::new(
            self.state.time,
            to_array(&Smooth::of(&self.state)),
            self.adaptive.next_step,
            duration.max(f64::MIN_POSITIVE),
            self.adaptive.tolerance,
        );
        let mut events = 0;
        loop {
            let stop = {
                let this = &*self;
                let mut f = |_t: f64, y: &[f64; N], out: &mut [f64; N]| {
                    let x = from_array(y);
                    let d = this.rhs(&x, y[5], y[6], &modes, inputs, ground);
                    let psi_dot = x.theta_dot - x.phi_dot;
                    *out = [
                        d.theta,
                        d.phi,
                        d.theta_dot,
                        d.phi_dot,
                        d.motor_work,
                        -y[6] * psi_dot,
                        y[5] * psi_dot,
                    ];
                };
                let mut g = |_t: f64, y: &[f64; N]| this.event_functions(y, &modes, inputs, ground);
                let mut on_step = |t: f64, y: &[f64; N]| observe(&this.state_at(t, y));
                ode.advance_observed(t_end, &mut f, &mut g, &mut on_step)
            };
            let index = match stop {
                Err(_) => {
                    self.adaptive.counts.fallbacks += 1;
                    self.state = self.state_at(ode.t(), ode.y());
                    self.finish_by_fixed_steps(t_end, inputs, ground);
                    observe(&self.state);
                    break;
                }
                Ok(Stop::Reached) => {
                    self.state = self.state_at(ode.t(), ode.y());
                    break;
                }
                Ok(Stop::Event { index, .. }) => index,
            };
            self.state = self.state_at(ode.t(), ode.y());
            events += 1;
            self.switch(index, &modes, inputs, ground);
            if events > MOST_EVENTS_PER_CALL {
                self.adaptive.counts.chattering += 1;
                self.finish_by_fixed_steps(t_end, inputs, ground);
                observe(&self.state);
                break;
            }
            observe(&self.state);
            let before = modes.motor;
            modes = self.modes(inputs);
            if index < 2 {
                // Past the kink the crossing names, whatever a state on the
                // kink reads as to rounding.
                modes.motor = match (before, index) {
                    (MotorPiece::Plateau, 0) | (MotorPiece::Zero, 1) => MotorPiece::Line,
                    (MotorPiece::Line, 0) => MotorPiece::Plateau,
                    (MotorPiece::Line, 1) => MotorPiece::Zero,
                    (piece, _) => piece,
                };
            }
            ode.restart(to_array(&Smooth::of(&self.state)));
        }
        let counts = ode.counts();
        self.adaptive.counts.evaluations += counts.evaluations;
        self.adaptive.counts.steps += counts.accepted;
        self.adaptive.next_step = ode.step_size();
        if let Some(sign) = self.adaptive.tether_slip {
            self.follow_sliding_anchor(sign);
        }
        self.label_frictionless_slide(ground);
    }

    /// A free tail moving on past a stop goes back on it, with the impact;
    /// a Coulomb slide labelled against its yaw rate comes to rest. Neither
    /// happens after switches taken as they should be (the stop's own
    /// rounding, a nanoradian, is let be).
    fn recover_missed_switches(&mut self, ground: &Ground) {
        let (s, stops) = (self.state, self.params.tail);
        if s.tail == TailContact::Free {
            let past_max = s.psi() > stops.stop_max + 1e-9 && s.psi_dot() > 0.0;
            let past_min = s.psi() < stops.stop_min - 1e-9 && s.psi_dot() < 0.0;
            if past_max || past_min {
                self.hit_stops(0.0);
            }
        }
        self.stop_sliding_body_that_reversed(ground);
    }

    /// Counts of switches and work since the simulator was made.
    pub fn switch_counts(&self) -> SwitchCounts {
        self.adaptive.counts
    }

    /// Set the local error tolerance of [`Self::advance`].
    pub fn set_tolerance(&mut self, tolerance: Tolerance) {
        self.adaptive.tolerance = tolerance;
    }

    /// The tether, to change its cap or stiffness in place (its anchor and
    /// whether its feet slide carry on).
    pub fn tether_mut(&mut self) -> Option<&mut crate::dynamics::Tether> {
        self.tether.as_mut()
    }

    /// The present contacts and counts with time `t` and smooth state `y`.
    fn state_at(&self, t: f64, y: &[f64; N]) -> State {
        State {
            time: t,
            theta: y[0],
            phi: y[1],
            theta_dot: y[2],
            phi_dot: y[3],
            motor_work: y[4],
            ..self.state
        }
    }

    /// The body moment of the inputs plus the tether's at `x`.
    fn inputs_at(&self, x: &Smooth, modes: &Modes, inputs: &Inputs) -> Inputs {
        let tether = match (self.tether, modes.tether_slip) {
            (None, _) => 0.0,
            (Some(t), None) => t.spring(x.theta, x.theta_dot),
            (Some(t), Some(sign)) => sign * t.limit,
        };
        Inputs {
            tail_effort: inputs.tail_effort,
            body_moment: inputs.body_moment + tether,
        }
    }

    fn torque_on_piece(x: &Smooth, modes: &Modes) -> f64 {
        let curve = &modes.curve;
        match modes.motor {
            MotorPiece::Off | MotorPiece::Zero => 0.0,
            MotorPiece::Plateau => curve.drive * curve.plateau,
            MotorPiece::Line => curve.drive * curve.line(x.phi_dot - x.theta_dot),
        }
    }

    /// The smooth state's derivative at `x`, with `cos ψ` and `sin ψ`.
    /// Inlined into the integrator's closure: a call and the state's copy
    /// in and out were 8 % of a flick's instructions (callgrind).
    #[inline(always)]
    fn rhs(
        &self,
        x: &Smooth,
        cos: f64,
        sin: f64,
        modes: &Modes,
        inputs: &Inputs,
        ground: &Ground,
    ) -> Smooth {
        let inputs = self.inputs_at(x, modes, inputs);
        let torque = Self::torque_on_piece(x, modes);
        let m = self.mass_matrix_of(sin, cos);
        self.derivative_with(torque, x, &m, (modes.body, modes.tail), &inputs, ground)
    }

    /// [`Self::rhs`] with `cos ψ` and `sin ψ` worked out from `x`.
    fn rhs_at(&self, x: &Smooth, modes: &Modes, inputs: &Inputs, ground: &Ground) -> Smooth {
        let (sin, cos) = (x.theta - x.phi).sin_cos();
        self.rhs(x, cos, sin, modes, inputs, ground)
    }

    /// The friction moment a stuck body needs to stay stuck, and the stop's
    /// reaction on a resting tail, at `x` (the quantities `resolve_contacts`
    /// judges).
    fn needs(
        &self,
        x: &Smooth,
        (cos, sin): (f64, f64),
        modes: &Modes,
        inputs: &Inputs,
        ground: &Ground,
    ) -> (f64, f64) {
        let inputs = self.inputs_at(x, modes, inputs);
        let torque = Self::torque_on_piece(x, modes);
        let m = self.mass_matrix_of(sin, cos);
        let (f1, f2) = Self::forces_with(torque, x, &m, &inputs);
        let needed = match modes.tail {
            TailContact::Free => m.m12 * (f2 / m.m22) - f1,
            _ => -(f1 + f2),
        };
        let friction = self.friction_moment(modes.body, x.theta_dot, ground);
        let alpha = match modes.body {
            BodyContact::Stuck => 0.0,
            _ => (f1 + f2 + friction) / m.sum(),
        };
        (needed, (m.m12 + m.m22) * alpha - f2)
    }

    /// The event functions at `y` under `modes`: each is positive while its
    /// switch holds and falls through zero where the switch is taken; an
    /// idle one is a constant 1.
    fn event_functions(
        &self,
        y: &[f64; N],
        modes: &Modes,
        inputs: &Inputs,
        ground: &Ground,
    ) -> [f64; EVENTS] {
        let x = from_array(y);
        let mut g = [1.0; EVENTS];
        if modes.motor != MotorPiece::Off {
            let (line, plateau) = (
                modes.curve.line(x.phi_dot - x.theta_dot),
                modes.curve.plateau,
            );
            match modes.motor {
                MotorPiece::Plateau => g[0] = line - plateau,
                MotorPiece::Line => {
                    g[0] = plateau - line;
                    g[1] = line;
                }
                MotorPiece::Zero => g[1] = -line,
                MotorPiece::Off => {}
            }
        }
        let coulomb = !ground.feet_sliding() && ground.mu_kinetic > 0.0;
        let stuck = modes.body == BodyContact::Stuck && !ground.feet_sliding();
        let resting = matches!(modes.tail, TailContact::AtMaxStop | TailContact::AtMinStop);
        // What a stuck body needs and a resting tail's stop pushes with cost
        // a mass matrix: only when one of them can switch.
        let (needed, reaction) = if stuck || resting {
            self.needs(&x, (y[5], y[6]), modes, inputs, ground)
        } else {
            (0.0, 0.0)
        };
        match modes.body {
            BodyContact::Stuck if stuck => {
                let limit = ground.mu_static * self.normal_moment_arm;
                g[2] = limit - needed;
                g[3] = limit + needed;
            }
            BodyContact::SlidingPositive if coulomb => g[2] = x.theta_dot,
            BodyContact::SlidingNegative if coulomb => g[2] = -x.theta_dot,
            _ => {}
        }
        let stops = self.params.tail;
        let psi = x.theta - x.phi;
        match modes.tail {
            TailContact::Free => {
                g[4] = stops.stop_max - psi;
                g[5] = psi - stops.stop_min;
            }
            TailContact::AtMaxStop => g[4] = reaction,
            TailContact::AtMinStop => g[4] = -reaction,
            TailContact::Held => {}
        }
        if let Some(t) = self.tether {
            match modes.tether_slip {
                None => {
                    let spring = t.spring(x.theta, x.theta_dot);
                    g[6] = t.limit - spring;
                    g[7] = t.limit + spring;
                }
                Some(sign) => {
                    // Sliding feet keep the spring at its cap while it would
                    // stretch further; they stop when it would slacken.
                    let d = self.rhs(&x, y[5], y[6], modes, inputs, ground);
                    g[6] = sign * (-t.stiffness * x.theta_dot - t.damping * d.theta_dot);
                }
            }
        }
        g
    }

    /// The motor's piece at the present state, from the clamped curve.
    fn motor_piece(&self, effort: f64) -> MotorPiece {
        let effort = effort.clamp(-1.0, 1.0);
        if effort == 0.0 {
            return MotorPiece::Off;
        }
        let curve = MotorAtEffort::of(self, effort);
        let (line, plateau) = (
            curve.line(self.state.phi_dot - self.state.theta_dot),
            curve.plateau,
        );
        if line >= plateau {
            MotorPiece::Plateau
        } else if line <= 0.0 {
            MotorPiece::Zero
        } else {
            MotorPiece::Line
        }
    }

    fn modes(&self, inputs: &Inputs) -> Modes {
        Modes {
            body: self.state.body,
            tail: self.state.tail,
            motor: self.motor_piece(inputs.tail_effort),
            curve: MotorAtEffort::of(self, inputs.tail_effort.clamp(-1.0, 1.0)),
            tether_slip: self.adaptive.tether_slip,
        }
    }

    /// Settle the contacts at the present state as the fixed step does, and
    /// the tether's mode; `forced` is a tether switch just located.
    fn settle(&mut self, inputs: &Inputs, ground: &Ground, forced: Option<Option<f64>>) {
        match forced {
            Some(slip) => self.adaptive.tether_slip = slip,
            None => self.settle_tether(inputs, ground),
        }
        let with_tether = self.inputs_at(&Smooth::of(&self.state), &self.modes(inputs), inputs);
        self.resolve_contacts(&with_tether, ground);
    }

    /// A holding tether past its cap starts to slide; a sliding one whose
    /// spring would slacken holds again.
    fn settle_tether(&mut self, inputs: &Inputs, ground: &Ground) {
        let Some(t) = self.tether else {
            self.adaptive.tether_slip = None;
            return;
        };
        let s = self.state;
        match self.adaptive.tether_slip {
            None => {
                let spring = t.spring(s.theta, s.theta_dot);
                if spring.abs() > t.limit {
                    let sign = spring.signum();
                    self.start_tether_slide(sign);
                }
            }
            Some(sign) => {
                self.follow_sliding_anchor(sign);
                let modes = self.modes(inputs);
                let d = self.rhs_at(&Smooth::of(&s), &modes, inputs, ground);
                if sign * (-t.stiffness * s.theta_dot - t.damping * d.theta_dot) < 0.0 {
                    self.adaptive.tether_slip = None;
                }
            }
        }
    }

    fn start_tether_slide(&mut self, sign: f64) {
        if let Some(t) = &mut self.tether {
            let s = self.state;
            t.anchor = t.sliding_anchor(sign * t.limit, s.theta, s.theta_dot);
            self.adaptive.tether_slip = Some(sign);
        }
    }

    /// Sliding feet carry the anchor: put it where the spring is at its cap.
    fn follow_sliding_anchor(&mut self, sign: f64) {
        let s = self.state;
        if let Some(t) = &mut self.tether {
            t.anchor = t.sliding_anchor(sign * t.limit, s.theta, s.theta_dot);
        }
    }

    /// Take the switch of event `index`, located under `modes`, then settle
    /// what follows from it.
    fn switch(&mut self, index: usize, modes: &Modes, inputs: &Inputs, ground: &Ground) {
        let counts = &mut self.adaptive.counts;
        match SWITCH_OF_EVENT[index] {
            Switch::MotorKnee => counts.motor_knee += 1,
            Switch::MotorNoLoad => counts.motor_no_load += 1,
            Switch::BodyContact => counts.body_contact += 1,
            Switch::TailStop => counts.tail_stop += 1,
            Switch::Tether => counts.tether += 1,
        }
        let mut tether = None;
        match (index, modes.body, modes.tail) {
            // The motor's piece is re-read from the state by `modes`.
            (0 | 1, _, _) => {}
            (2 | 3, BodyContact::Stuck, _) => {
                // It needed more than static friction holds, in the
                // direction of the limit it reached; friction opposes the
                // motion that follows.
                self.state.body = if index == 2 {
                    BodyContact::SlidingNegative
                } else {
                    BodyContact::SlidingPositive
                };
            }
            (2, _, _) => self.bring_body_to_rest(),
            (4 | 5, _, TailContact::Free) => {
                let contact = if index == 4 {
                    TailContact::AtMaxStop
                } else {
                    TailContact::AtMinStop
                };
                let min_bounce =
                    self.drive_towards_stop(contact, inputs, ground) * BOUNCE_REST_TIME;
                self.impact(contact, min_bounce);
            }
            (4, _, _) => self.state.tail = TailContact::Free,
            (6 | 7, _, _) => match modes.tether_slip {
                None => {
                    // g6 = limit − spring, g7 = limit + spring.
                    let sign = if index == 6 { 1.0 } else { -1.0 };
                    self.start_tether_slide(sign);
                    tether = Some(Some(sign));
                }
                Some(sign) => {
                    self.follow_sliding_anchor(sign);
                    tether = Some(None);
                }
            },
            _ => {}
        }
        self.settle(inputs, ground, tether);
    }

    /// How fast the drive accelerates a free tail against the stop of
    /// `contact` at the present state, rad/s² (0 if it pulls away).
    fn drive_towards_stop(&self, contact: TailContact, inputs: &Inputs, ground: &Ground) -> f64 {
        let mut modes = self.modes(inputs);
        modes.tail = TailContact::Free;
        let d = self.rhs_at(&Smooth::of(&self.state), &modes, inputs, ground);
        let psi_dd = d.theta_dot - d.phi_dot;
        match contact {
            TailContact::AtMaxStop => psi_dd.max(0.0),
            _ => (-psi_dd).max(0.0),
        }
    }

    /// Finish a chattering call by fixed steps of the simulator's step size
    /// (the last one shortened to land on `t_end`).
    fn finish_by_fixed_steps(&mut self, t_end: f64, inputs: &Inputs, ground: &Ground) {
        self.adaptive.tether_slip = None;
        let h = self.step;
        while self.state.time < t_end {
            self.step = h.min(t_end - self.state.time);
            self.step(inputs, ground);
            if self.step < h * 1e-9 {
                break;
            }
        }
        self.step = h;
        self.state.time = t_end;
    }

    /// Without friction a body's slide has no direction that matters: name
    /// it after its rate, as the fixed step does.
    fn label_frictionless_slide(&mut self, ground: &Ground) {
        if ground.feet_sliding() || ground.mu_kinetic > 0.0 {
            return;
        }
        let s = &mut self.state;
        if s.body != BodyContact::Stuck {
            if s.theta_dot > 0.0 {
                s.body = BodyContact::SlidingPositive;
            } else if s.theta_dot < 0.0 {
                s.body = BodyContact::SlidingNegative;
            }
        }
    }
}

#[cfg(test)]
#[path = "adaptive_tests.rs"]
mod tests;
