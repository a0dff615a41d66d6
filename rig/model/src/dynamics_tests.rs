//! Unit tests of the tail–body dynamics: conservation laws checked against
//! the independent Cartesian formulas in `kinematics`, the friction stick and
//! slip switch, the range stops, and determinism.

use super::*;
use crate::kinematics;
use crate::motor::MotorCurve;
use crate::params::{GRAVITY, TailParams};
use std::f64::consts::PI;

const DEG: f64 = PI / 180.0;

/// A robot of TAYLRoACH's size (the fixture's values, written out so these
/// tests do not depend on a file).
pub(crate) fn robot() -> RobotParams {
    let rpm = 2.0 * PI / 60.0;
    RobotParams {
        body_mass: 0.04254,
        body_yaw_inertia: 4.5e-5,
        body_half_length: 0.05,
        body_half_width: 0.0185,
        tail: TailParams {
            length: 0.102,
            end_mass: 0.004,
            spar_mass: 0.00046,
            stop_min: -132.5 * DEG,
            stop_max: 132.5 * DEG,
            stop_restitution: 0.3,
        },
        gear_ratio: 60.0,
        drivetrain_efficiency: 0.25,
        back_drivable: true,
        motor: MotorCurve {
            plateau_torque: 0.70e-3,
            knee_speed: 3800.0 * rpm,
            no_load_speed: 21000.0 * rpm,
        },
    }
}

fn total_momentum(p: &RobotParams, s: &State) -> f64 {
    kinematics::body_angular_momentum(p, s) + kinematics::tail_angular_momentum(p, s)
}

const FULL_EFFORT: Inputs = Inputs {
    tail_effort: 1.0,
    body_moment: 0.0,
};

#[test]
fn free_fall_conserves_angular_momentum() {
    let p = robot();
    let mut sim = Simulator::new(p, State::at_rest(&p, 0.0, p.tail.stop_max), DEFAULT_STEP);
    let (mut peak_body, mut drift) = (0.0_f64, 0.0_f64);
    for _ in 0..15_000 {
        sim.step(&FULL_EFFORT, &Ground::FREE_FALL);
        let s = sim.state();
        peak_body = peak_body.max(kinematics::body_angular_momentum(&p, s).abs());
        drift = drift.max(total_momentum(&p, s).abs());
    }
    assert!(peak_body > 1e-4, "the body should have turned: {peak_body}");
    assert!(
        drift / peak_body < 1e-9,
        "drift {drift:e} of peak {peak_body:e}"
    );
    // The generalized momentum the integrator uses agrees with eq. 2–3.
    let s = sim.state();
    assert!((sim.angular_momentum(s) - total_momentum(&p, s)).abs() < 1e-15);
}

#[test]
fn motor_work_becomes_kinetic_energy_in_free_fall() {
    let p = robot();
    let mut sim = Simulator::new(p, State::at_rest(&p, 0.0, p.tail.stop_max), DEFAULT_STEP);
    for _ in 0..15_000 {
        sim.step(&FULL_EFFORT, &Ground::FREE_FALL);
    }
    let s = sim.state();
    assert_eq!(s.stop_impacts, 0, "an impact would dissipate energy");
    let energy = kinematics::kinetic_energy(&p, s);
    assert!(energy > 1e-3, "energy {energy}");
    let error = (s.motor_work - energy).abs() / energy;
    assert!(error < 1e-9, "work {} J, energy {energy} J", s.motor_work);
}

/// Free fall integrated straight from eq. 7 with a chosen sign of the first
/// row's velocity term: `-1` is the derivation, `+1` the paper as printed.
fn eq7_free_fall_drift(p: &RobotParams, first_row_sign: f64) -> f64 {
    let k = p.reduced_mass();
    let (b, l, ib) = (p.body_half_length, p.tail.length, p.body_yaw_inertia);
    let torque = 0.5 * p.torque_gain() * p.motor.plateau_torque;
    let accel = |x: [f64; 4]| {
        let psi = x[0] - x[1];
        let (m11, m12, m22) = (ib + k * b * b, b * l * k * psi.cos(), l * l * k);
        let f1 = -torque + first_row_sign * b * l * k * psi.sin() * x[3] * x[3];
        let f2 = torque + b * l * k * psi.sin() * x[2] * x[2];
        let det = m11 * m22 - m12 * m12;
        [
            x[2],
            x[3],
            (m22 * f1 - m12 * f2) / det,
            (m11 * f2 - m12 * f1) / det,
        ]
    };
    let h = 1e-5;
    let mut x = [0.0, -100.0 * DEG, 0.0, 0.0];
    let (mut peak, mut drift) = (0.0_f64, 0.0_f64);
    for _ in 0..15_000 {
        let k1 = accel(x);
        let k2 = accel(std::array::from_fn(|i| x[i] + h / 2.0 * k1[i]));
        let k3 = accel(std::array::from_fn(|i| x[i] + h / 2.0 * k2[i]));
        let k4 = accel(std::array::from_fn(|i| x[i] + h * k3[i]));
        x = std::array::from_fn(|i| x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
        let s = State {
            theta: x[0],
            phi: x[1],
            theta_dot: x[2],
            phi_dot: x[3],
            ..State::at_rest(p, 0.0, 0.0)
        };
        peak = peak.max(kinematics::body_angular_momentum(p, &s).abs());
        drift = drift.max(total_momentum(p, &s).abs());
    }
    drift / peak
}

#[test]
fn printed_sign_of_eq7_breaks_conservation() {
    let p = robot();
    let derived = eq7_free_fall_drift(&p, -1.0);
    let printed = eq7_free_fall_drift(&p, 1.0);
    assert!(derived < 1e-9, "derived sign drifts {derived:e}");
    assert!(printed > 1e-2, "printed sign drifts only {printed:e}");
}

#[test]
fn body_stays_stuck_while_static_friction_holds() {
    let p = robot();
    let mut sim = Simulator::new(p, State::at_rest(&p, 0.3, 0.0), DEFAULT_STEP);
    let gentle = Inputs {
        tail_effort: 0.05,
        body_moment: 0.0,
    };
    for _ in 0..2_000 {
        sim.step(&gentle, &Ground::coulomb(0.6));
    }
    let s = sim.state();
    assert_eq!(s.body, BodyContact::Stuck);
    assert_eq!(s.theta, 0.3, "a stuck body does not move at all");
    assert!(s.phi_dot.abs() > 0.0, "the tail itself moved");
}

#[test]
fn full_effort_breaks_the_body_free() {
    let p = robot();
    let mut sim = Simulator::new(p, State::at_rest(&p, 0.0, p.tail.stop_max), DEFAULT_STEP);
    sim.run_for(0.05, &FULL_EFFORT, &Ground::coulomb(0.15));
    let s = sim.state();
    assert_eq!(s.body, BodyContact::SlidingNegative);
    assert!(s.theta < -DEG, "theta {}", s.theta);
}

/// The robot spinning as one rigid piece: the tail on its upper stop, the
/// motor pressing it there (negative effort raises ψ), the body sliding.
fn spinning_rigid_robot(p: &RobotParams, rate: f64) -> Simulator {
    let mut start = State::at_rest(p, 0.0, p.tail.stop_max);
    start.theta_dot = rate;
    start.phi_dot = rate;
    start.body = BodyContact::SlidingPositive;
    Simulator::new(*p, start, DEFAULT_STEP)
}

const PRESS_ON_UPPER_STOP: Inputs = Inputs {
    tail_effort: -1.0,
    body_moment: 0.0,
};

#[test]
fn kinetic_friction_slows_the_slide_at_the_coulomb_rate() {
    // Decelerates at μ m g r_eff / I_locked, whatever the speed.
    let p = robot();
    let mut sim = spinning_rigid_robot(&p, 5.0);
    let mu = 0.2;
    sim.run_for(0.01, &PRESS_ON_UPPER_STOP, &Ground::coulomb(mu));
    assert_eq!(sim.state().tail, TailContact::AtMaxStop);
    let expected = mu * p.total_mass() * crate::params::GRAVITY * p.friction_radius()
        / p.locked_yaw_inertia(p.tail.stop_max);
    let measured = (5.0 - sim.state().theta_dot) / 0.01;
    assert!(
        (measured - expected).abs() / expected < 1e-6,
        "{measured} vs {expected}"
    );
}

#[test]
fn sliding_body_comes_to_rest_and_sticks() {
    let p = robot();
    let mut sim = spinning_rigid_robot(&p, 5.0);
    let ground = Ground::coulomb(0.2);
    sim.run_for(0.3, &PRESS_ON_UPPER_STOP, &ground);
    let stopped = *sim.state();
    assert_eq!(
        stopped.body,
        BodyContact::Stuck,
        "friction stops a 5 rad/s spin in 0.1 s"
    );
    assert_eq!(stopped.theta_dot, 0.0);
    assert!(stopped.theta > 0.1);
    // Static friction then holds it: nothing moves any more.
    sim.run_for(0.1, &PRESS_ON_UPPER_STOP, &ground);
    assert_eq!(sim.state().theta, stopped.theta);
    assert_eq!(sim.state().phi, stopped.phi);
}

#[test]
fn centrifugal_pull_lifts_an_unpressed_tail_off_its_stop() {
    // A spinning body flings the tail towards trailing straight back, away
    // from the stop, when the motor does not hold it there.
    let p = robot();
    let mut sim = spinning_rigid_robot(&p, 5.0);
    sim.step(&Inputs::default(), &Ground::coulomb(0.2));
    assert_eq!(sim.state().tail, TailContact::Free);
    assert!(sim.state().psi() < p.tail.stop_max);
}

#[test]
fn tail_never_passes_its_stops() {
    let p = robot();
    let mut sim = Simulator::new(p, State::at_rest(&p, 0.0, p.tail.stop_max), DEFAULT_STEP);
    for _ in 0..40_000 {
        sim.step(&FULL_EFFORT, &Ground::FREE_FALL);
        let psi = sim.state().psi();
        assert!(psi >= p.tail.stop_min - 1e-12 && psi <= p.tail.stop_max + 1e-12);
    }
    let s = sim.state();
    assert!(
        s.stop_impacts >= 1,
        "0.4 s of full effort reaches the far stop"
    );
    assert_eq!(
        s.tail,
        TailContact::AtMinStop,
        "the motor holds it on the stop"
    );
}

#[test]
fn impact_on_the_stop_conserves_momentum_and_stops_the_turn() {
    // In free fall with a dead stop, the tail hitting the housing leaves the
    // whole robot with the momentum it had: zero. The body stops turning.
    let mut p = robot();
    p.tail.stop_restitution = 0.0;
    let mut sim = Simulator::new(p, State::at_rest(&p, 0.0, p.tail.stop_max), DEFAULT_STEP);
    let mut turning_before = 0.0;
    while sim.state().stop_impacts == 0 {
        turning_before = sim.state().theta_dot;
        sim.step(&FULL_EFFORT, &Ground::FREE_FALL);
    }
    let s = sim.state();
    assert!(
        turning_before.abs() > 1.0,
        "the body was turning: {turning_before}"
    );
    assert!(
        s.theta_dot.abs() < 1e-9,
        "after the dead stop: {}",
        s.theta_dot
    );
    assert!(total_momentum(&p, s).abs() < 1e-12);
}

#[test]
fn impact_while_stuck_kicks_the_body_loose() {
    // On high friction the body holds while the tail swings; the impact on
    // the stop is an impulse no finite friction can hold.
    let p = robot();
    let mut sim = Simulator::new(p, State::at_rest(&p, 0.0, 0.0), DEFAULT_STEP);
    let ground = Ground::coulomb(2.0);
    while sim.state().stop_impacts == 0 {
        sim.step(&FULL_EFFORT, &ground);
        assert!(sim.state().time < 1.0, "the tail never reached the stop");
    }
    // The impulse turns the body the way the tail was swinging, away from
    // the turn the motor's reaction was making.
    assert_eq!(sim.state().body, BodyContact::SlidingPositive);
    assert!(sim.state().theta_dot > 0.0);
}

#[test]
fn two_runs_are_bit_identical() {
    let p = robot();
    let run = || {
        let mut sim = Simulator::new(p, State::at_rest(&p, 0.0, p.tail.stop_max), DEFAULT_STEP);
        let mut trace = Vec::new();
        for i in 0..30_000 {
            let effort = if i < 15_000 { 1.0 } else { -0.5 };
            let inputs = Inputs {
                tail_effort: effort,
                body_moment: 1e-4,
            };
            sim.step(&inputs, &Ground::coulomb(0.12));
            let s = sim.state();
            trace.push([s.theta.to_bits(), s.phi.to_bits(), s.theta_dot.to_bits()]);
        }
        trace
    };
    assert_eq!(run(), run());
}

/// Yaw turned by a 150 ms full-effort flick from the stop on `ground`.
fn flick_turn(p: &RobotParams, ground: &Ground) -> f64 {
    let mut sim = Simulator::new(*p, State::at_rest(p, 0.0, p.tail.stop_max), DEFAULT_STEP);
    sim.run_for(0.15, &FULL_EFFORT, ground);
    sim.state().theta
}

#[test]
fn sliding_feet_resist_a_turn_less_than_coulomb_and_tend_to_it() {
    let p = robot();
    let mu = 0.12;
    let coulomb = flick_turn(&p, &Ground::coulomb(mu)).abs();
    let air = flick_turn(&p, &Ground::FREE_FALL).abs();
    let slow_slip = flick_turn(&p, &Ground::sliding_feet(mu, 1e-4)).abs();
    let fast_slip = flick_turn(&p, &Ground::sliding_feet(mu, 0.3)).abs();
    assert!(coulomb < slow_slip && slow_slip < fast_slip && fast_slip < air);
    assert!(
        (slow_slip - coulomb) / coulomb < 0.01,
        "a slip far below the turn's own speed is Coulomb: {slow_slip} vs {coulomb}"
    );
}

#[test]
fn sliding_feet_have_no_stiction() {
    // A moment far below mu N r turns a body whose feet already slide, and
    // the rate it settles at is where the linear friction balances it.
    let p = robot();
    let (mu, slip) = (0.1, 0.2);
    let moment = 1e-5;
    let mut sim = Simulator::new(p, State::at_rest(&p, 0.0, 0.0), DEFAULT_STEP);
    let inputs = Inputs {
        tail_effort: 0.0,
        body_moment: moment,
    };
    sim.run_for(3.0, &inputs, &Ground::sliding_feet(mu, slip));
    let r = p.friction_radius();
    let damping = mu * p.total_mass() * GRAVITY * r * r / slip;
    let rate = sim.state().theta_dot;
    assert!(
        (rate - moment / damping).abs() / (moment / damping) < 0.01,
        "{rate} vs {}",
        moment / damping
    );
    let mut stuck = Simulator::new(p, State::at_rest(&p, 0.0, 0.0), DEFAULT_STEP);
    stuck.run_for(1.0, &inputs, &Ground::coulomb(mu));
    assert_eq!(stuck.state().theta_dot, 0.0, "Coulomb feet hold it");
}

#[test]
fn legs_steering_turns_the_body_at_the_scrubbed_kinematic_rate() {
    // Right side 0.4 m/s, left 0.2 m/s: a differential drive of half-width
    // a turns at (0.4 − 0.2) / 2a kinematically; the fore and aft feet's
    // sideways scrub leaves (a / r)² of it.
    let p = robot();
    let (left, right) = (0.2, 0.4);
    let ground = Ground::sliding_feet(0.1, 0.1).legs_yaw_rate(&p, left, right);
    let a = p.body_half_width;
    let r = p.friction_radius();
    let kinematic = (right - left) / (2.0 * a);
    let expected = kinematic * (a / r).powi(2);
    assert!((ground.legs_yaw_rate - expected).abs() < 1e-12);
    assert!(
        expected < 0.2 * kinematic,
        "a 10 x 3.7 cm body scrubs most of it"
    );
    let mut sim = Simulator::new(p, State::at_rest(&p, 0.0, 0.0), DEFAULT_STEP);
    sim.run_for(2.0, &Inputs::default(), &ground);
    let rate = sim.state().theta_dot;
    assert!(
        (rate - expected).abs() / expected < 1e-3,
        "{rate} vs {expected}"
    );
    // Equal sides: no turn, the ground of a straight run exactly.
    let straight = Ground::sliding_feet(0.1, 0.1).legs_yaw_rate(&p, 0.3, 0.3);
    assert_eq!(straight, Ground::sliding_feet(0.1, 0.1));
    // The left side faster turns the other way, as fast.
    let mirrored = Ground::sliding_feet(0.1, 0.1).legs_yaw_rate(&p, right, left);
    assert_eq!(mirrored.legs_yaw_rate, -ground.legs_yaw_rate);
}

#[test]
fn a_self_locking_worm_holds_the_tail_at_zero_effort() {
    let mut p = robot();
    p.back_drivable = false;
    let mut sim = Simulator::new(p, State::at_rest(&p, 0.0, 0.0), DEFAULT_STEP);
    sim.run_for(0.03, &FULL_EFFORT, &Ground::FREE_FALL);
    let before = total_momentum(&p, sim.state());
    let psi = sim.state().psi();
    assert!(sim.state().psi_dot().abs() > 1.0, "the tail swings");
    sim.run_for(0.2, &Inputs::default(), &Ground::FREE_FALL);
    let s = sim.state();
    assert_eq!(s.tail, TailContact::Held);
    assert!(
        (s.psi() - psi).abs() < 1e-9,
        "held where the effort stopped"
    );
    assert!((total_momentum(&p, s) - before).abs() < 1e-12);
    // Effort again lets it go.
    sim.run_for(0.01, &FULL_EFFORT, &Ground::FREE_FALL);
    assert_eq!(sim.state().tail, TailContact::Free);
    // A back-drivable tail coasts on instead.
    let mut coasting = robot();
    coasting.back_drivable = true;
    let mut sim = Simulator::new(coasting, State::at_rest(&coasting, 0.0, 0.0), DEFAULT_STEP);
    sim.run_for(0.03, &FULL_EFFORT, &Ground::FREE_FALL);
    let psi = sim.state().psi();
    sim.run_for(0.01, &Inputs::default(), &Ground::FREE_FALL);
    assert!((sim.state().psi() - psi).abs() > 0.01);
}

#[test]
fn tether_holds_then_slips_at_its_cap() {
    let mut t = Tether {
        stiffness: 0.02,
        damping: 2e-4,
        limit: 1.0,
        anchor: 0.0,
    };
    let small = t.moment(0.01, 0.0);
    assert!((small + 0.02 * 0.01).abs() < 1e-15);
    assert_eq!(t.anchor, 0.0);
    t.limit = 0.005;
    let capped = t.moment(1.0, 0.0);
    assert_eq!(capped, -0.005);
    assert!((t.anchor - (1.0 - 0.005 / 0.02)).abs() < 1e-12);
}
