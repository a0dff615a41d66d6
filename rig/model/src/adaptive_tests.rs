//! Tests of the adaptive integration: each switch kind located against a
//! hand-solved case, and whole runs against the fixed step at 1 µs.

use super::*;
use crate::dynamics::Tether;
use crate::dynamics::tests::robot;
use crate::ode::Tolerance;
use crate::params::GRAVITY;
use std::f64::consts::PI;

const FULL: Inputs = Inputs {
    tail_effort: 1.0,
    body_moment: 0.0,
};

/// The largest difference of the smooth state, each relative to the
/// larger of the two values or its unit's floor (1 rad, 1 rad/s, 1 mJ), so
/// an angle passing through zero is not judged by its own size.
fn scaled_gap(a: &State, b: &State) -> f64 {
    let pairs = [
        (a.theta, b.theta, 1.0),
        (a.phi, b.phi, 1.0),
        (a.theta_dot, b.theta_dot, 1.0),
        (a.phi_dot, b.phi_dot, 1.0),
        (a.motor_work, b.motor_work, 1e-3),
    ];
    pairs
        .iter()
        .map(|(x, y, floor)| (x - y).abs() / x.abs().max(y.abs()).max(*floor))
        .fold(0.0, f64::max)
}

fn relative_gap(a: &State, b: &State) -> f64 {
    let pairs = [
        (a.theta, b.theta),
        (a.phi, b.phi),
        (a.theta_dot, b.theta_dot),
        (a.phi_dot, b.phi_dot),
        (a.motor_work, b.motor_work),
    ];
    pairs
        .iter()
        .map(|(x, y)| (x - y).abs() / x.abs().max(y.abs()).max(1e-9))
        .fold(0.0, f64::max)
}

#[test]
fn paper_flicks_agree_with_a_microsecond_fixed_step() {
    let p = robot();
    for ground in [
        Ground::FREE_FALL,
        Ground::coulomb(0.12),
        Ground::sliding_feet(0.1, 0.05),
    ] {
        let start = State::at_rest(&p, 0.0, p.tail.stop_max);
        let mut fixed = Simulator::new(p, start, 1e-6);
        for _ in 0..150_000 {
            fixed.step(&FULL, &ground);
        }
        let mut adaptive = Simulator::new(p, start, 1e-5);
        adaptive.advance(0.150, &FULL, &ground);
        let (f, a) = (fixed.state(), adaptive.state());
        let gap = relative_gap(f, a);
        assert!(gap < 1e-4, "{ground:?}: {gap}");
    }
}

/// Run `duration` under `inputs`, returning every time observed (step ends
/// and events) with the state there.
fn observed(sim: &mut Simulator, duration: f64, inputs: &Inputs, ground: &Ground) -> Vec<State> {
    let mut seen = Vec::new();
    sim.advance_observed(duration, inputs, ground, &mut |s| seen.push(*s));
    seen
}

/// The observed state nearest `t`, and how far from it.
fn nearest(seen: &[State], t: f64) -> (State, f64) {
    let s = *seen
        .iter()
        .min_by(|a, b| (a.time - t).abs().total_cmp(&(b.time - t).abs()))
        .unwrap();
    (s, (s.time - t).abs())
}

/// The root of `f` in `[a, b]` (a sign change) by bisection.
fn bisect(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64) -> f64 {
    assert!(f(a) * f(b) < 0.0, "no sign change in [{a}, {b}]");
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if (f(m) < 0.0) == (f(a) < 0.0) {
            a = m;
        } else {
            b = m;
        }
    }
    0.5 * (a + b)
}

/// A body held by friction it never exceeds, the tail driven on the
/// plateau: φ̈ = T / (k l²) exactly, so the motor reaches its knee at
/// t = ω_knee k l² / (G T).
#[test]
fn motor_knee_is_located_where_the_plateau_ends() {
    let p = robot();
    let plateau = p.torque_gain() * p.motor.plateau_torque;
    let alpha = plateau / (p.reduced_mass() * p.tail.length.powi(2));
    let t_knee = p.motor.knee_speed / (p.gear_ratio * alpha);
    let mut sim = Simulator::new(p, State::at_rest(&p, 0.0, p.tail.stop_max), 1e-5);
    let seen = observed(&mut sim, 2.0 * t_knee, &FULL, &Ground::coulomb(50.0));
    let (at, gap) = nearest(&seen, t_knee);
    assert!(gap < 1e-9, "knee at {} s, hand-solved {t_knee} s", at.time);
    assert_eq!(sim.switch_counts().motor_knee, 1);
    assert_eq!(at.body, BodyContact::Stuck);
    assert!((at.phi_dot - alpha * t_knee).abs() < 1e-9 * alpha * t_knee);
}

/// The same stuck body: the friction it needs grows as the tail swings
/// (eq. 7's first row with θ̈ = 0, in closed form), and it breaks free
/// where the need reaches μ_s N r.
#[test]
fn stuck_body_breaks_free_where_its_need_reaches_static_friction() {
    let p = robot();
    let torque = p.torque_gain() * p.motor.plateau_torque;
    let (k, b, l) = (p.reduced_mass(), p.body_half_length, p.tail.length);
    let alpha = torque / (k * l * l);
    let psi0 = p.tail.stop_max;
    // φ = −ψ0 + ½αt², θ = 0, so ψ = ψ0 − ½αt².
    let need = |t: f64| {
        let psi = psi0 - 0.5 * alpha * t * t;
        let phi_dot = alpha * t;
        k * b * l * psi.cos() * torque / (k * l * l)
            + torque
            + k * b * l * psi.sin() * phi_dot.powi(2)
    };
    let t_free = 0.02;
    let arm = p.total_mass() * GRAVITY * p.friction_radius();
    let mu = need(t_free) / arm;
    assert!(need(0.0) < need(t_free), "the need must grow to the limit");
    let mut sim = Simulator::new(p, State::at_rest(&p, 0.0, psi0), 1e-5);
    let seen = observed(&mut sim, 0.025, &FULL, &Ground::coulomb(mu));
    let (at, gap) = nearest(&seen, t_free);
    assert!(
        gap < 1e-9,
        "broke free at {} s, hand-solved {t_free} s",
        at.time
    );
    assert_eq!(at.body, BodyContact::SlidingNegative);
    assert_eq!(sim.switch_counts().body_contact, 1);
    assert!(sim.state().theta_dot < 0.0);
}

/// A tail locked to the body (a worm gear at rest) spinning on Coulomb
/// friction: one rigid body decelerating at μ N r / I, at rest at
/// t = ω₀ I / (μ N r) and θ = ω₀² I / (2 μ N r), and stuck after.
#[test]
fn sliding_body_comes_to_rest_when_friction_has_taken_its_spin() {
    let mut p = robot();
    p.back_drivable = false;
    let mu = 0.12;
    let inertia = p.locked_yaw_inertia(0.0);
    let moment = mu * p.total_mass() * GRAVITY * p.friction_radius();
    let omega0 = 3.0;
    let t_rest = omega0 * inertia / moment;
    let mut sim = Simulator::new(p, State::at_rest(&p, 0.0, 0.0), 1e-5);
    sim.spin(omega0);
    let seen = observed(
        &mut sim,
        2.0 * t_rest,
        &Inputs::default(),
        &Ground::coulomb(mu),
    );
    let (at, gap) = nearest(&seen, t_rest);
    assert!(
        gap < 1e-9,
        "at rest at {} s, hand-solved {t_rest} s",
        at.time
    );
    assert_eq!(at.tail, TailContact::Held);
    let end = sim.state();
    assert_eq!(end.body, BodyContact::Stuck);
    assert_eq!(end.theta_dot, 0.0);
    let turned = omega0 * omega0 * inertia / (2.0 * moment);
    assert!(
        (end.theta - turned).abs() < 1e-9 * turned,
        "{} vs {turned}",
        end.theta
    );
}

/// The stuck body's tail driven into its lower stop from δ away: it
/// arrives at t = √(2δ/α) with ψ̇ = −αt and leaves with ψ̇ = e α t.
#[test]
fn tail_meets_its_stop_on_time_and_rebounds_by_the_restitution() {
    let p = robot();
    let alpha =
        p.torque_gain() * p.motor.plateau_torque / (p.reduced_mass() * p.tail.length.powi(2));
    let delta = 0.05;
    let t_hit = (2.0 * delta / alpha).sqrt();
    assert!(
        alpha * t_hit * p.gear_ratio < p.motor.knee_speed,
        "on the plateau"
    );
    let start = State::at_rest(&p, 0.0, p.tail.stop_min + delta);
    let mut sim = Simulator::new(p, start, 1e-5);
    let seen = observed(&mut sim, 1.2 * t_hit, &FULL, &Ground::coulomb(50.0));
    let (at, gap) = nearest(&seen, t_hit);
    assert!(gap < 1e-9, "hit at {} s, hand-solved {t_hit} s", at.time);
    assert_eq!(at.stop_impacts, 1);
    assert!((at.psi() - p.tail.stop_min).abs() < 1e-12);
    let rebound = p.tail.stop_restitution * alpha * t_hit;
    assert!(
        (at.psi_dot() - rebound).abs() < 1e-8 * rebound,
        "{} vs {rebound}",
        at.psi_dot()
    );
}

/// A tail resting on its lower stop while a moment spins the body up
/// without friction: the stop pushes on the tail with
/// (m12 + m22) α − k b l sin ψ θ̇², which changes sign, and the tail leaves,
/// at t = √((m12 + m22) / (|k b l sin ψ| |α|)), α = M / I_locked.
#[test]
fn resting_tail_leaves_its_stop_when_the_spin_flings_it_off() {
    let p = robot();
    let psi = p.tail.stop_min;
    let (k, b, l) = (p.reduced_mass(), p.body_half_length, p.tail.length);
    let m12_m22 = k * b * l * psi.cos() + k * l * l;
    let coupling = (k * b * l * psi.sin()).abs();
    let moment = -1e-3;
    let alpha = moment / p.locked_yaw_inertia(psi);
    let t_off = (m12_m22 / (coupling * alpha.abs())).sqrt();
    let mut sim = Simulator::new(p, State::at_rest(&p, 0.0, psi), 1e-5);
    let inputs = Inputs {
        tail_effort: 0.0,
        body_moment: moment,
    };
    let seen = observed(&mut sim, 1.5 * t_off, &inputs, &Ground::FREE_FALL);
    assert_eq!(seen[0].tail, TailContact::AtMinStop);
    let (at, gap) = nearest(&seen, t_off);
    assert!(gap < 1e-9, "left at {} s, hand-solved {t_off} s", at.time);
    assert_eq!(at.tail, TailContact::Free);
    assert!((at.theta_dot - alpha * t_off).abs() < 1e-9 * (alpha * t_off).abs());
}

/// A rigid body (tail held) on a tether, let go spinning: a damped
/// oscillator in closed form until the spring reaches the cap, then a
/// constant moment of the cap until the spring would slacken, at
/// θ̇ = c·cap / (I k).
#[test]
fn tether_slips_at_its_cap_and_holds_again_when_the_spring_slackens() {
    let mut p = robot();
    p.back_drivable = false;
    let inertia = p.locked_yaw_inertia(0.0);
    let (k, c, omega0) = (0.02, 2e-4, 2.0);
    let (wn, zeta) = ((k / inertia).sqrt(), c / (2.0 * (k * inertia).sqrt()));
    let wd = wn * (1.0 - zeta * zeta).sqrt();
    let theta = |t: f64| (-zeta * wn * t).exp() * omega0 / wd * (wd * t).sin();
    let theta_dot = |t: f64| {
        (-zeta * wn * t).exp() * omega0 * ((wd * t).cos() - zeta * wn / wd * (wd * t).sin())
    };
    let spring = |t: f64| -k * theta(t) - c * theta_dot(t);
    let cap = 0.002;
    let t_slip = bisect(|t| spring(t) + cap, 0.0, 0.5 * PI / wd);
    let rate_at_slip = theta_dot(t_slip);
    let t_hold = t_slip + (rate_at_slip - c * cap / (inertia * k)) * inertia / cap;
    let mut sim = Simulator::new(p, State::at_rest(&p, 0.0, 0.0), 1e-5);
    sim.set_tether(Some(Tether {
        stiffness: k,
        damping: c,
        limit: cap,
        anchor: 0.0,
    }));
    sim.spin(omega0);
    let seen = observed(
        &mut sim,
        t_hold + 0.01,
        &Inputs::default(),
        &Ground::FREE_FALL,
    );
    let (at, gap) = nearest(&seen, t_slip);
    assert!(
        gap < 1e-9,
        "slipped at {} s, hand-solved {t_slip} s",
        at.time
    );
    let (at, gap) = nearest(&seen, t_hold);
    assert!(gap < 1e-8, "held at {} s, hand-solved {t_hold} s", at.time);
    assert_eq!(sim.switch_counts().tether, 2);
    let anchor = sim.tether().unwrap().anchor;
    let expected = at.theta + (-cap + c * at.theta_dot) / k;
    assert!(
        (anchor - expected).abs() < 1e-9,
        "anchor {anchor} vs {expected}"
    );
}

/// A run with every switch in it (efforts that reverse, stick and slip,
/// impacts on both stops). A fixed step takes each switch at the end of the
/// step it happened in, an error of the order of the step: at a quarter of
/// the step the fixed run must come at least twice as close to the adaptive
/// one (first order gives four times), and at 1 µs within 1e-4.
#[test]
fn a_run_with_every_switch_is_where_the_fixed_step_converges() {
    let p = robot();
    let ground = Ground::coulomb(0.3);
    let start = State::at_rest(&p, 0.0, 0.0);
    let effort = |ms: u32| {
        if (ms / 150).is_multiple_of(2) {
            1.0
        } else {
            -0.7
        }
    };
    let run_fixed = |h: f64| {
        let mut fixed = Simulator::new(p, start, h);
        let per_ms = (1e-3 / h).round() as u32;
        for ms in 0..900 {
            let inputs = Inputs {
                tail_effort: effort(ms),
                body_moment: 0.0,
            };
            for _ in 0..per_ms {
                fixed.step(&inputs, &ground);
            }
        }
        *fixed.state()
    };
    let mut adaptive = Simulator::new(p, start, 1e-5);
    for ms in 0..900 {
        let inputs = Inputs {
            tail_effort: effort(ms),
            body_moment: 0.0,
        };
        adaptive.advance(1e-3, &inputs, &ground);
    }
    let counts = adaptive.switch_counts();
    assert!(
        counts.tail_stop >= 3 && counts.body_contact >= 4 && counts.motor_knee >= 3,
        "{counts:?}"
    );
    let coarse = scaled_gap(&run_fixed(1e-6), adaptive.state());
    let fine = scaled_gap(&run_fixed(2.5e-7), adaptive.state());
    assert!(coarse < 1e-4, "{coarse}");
    assert!(fine < coarse / 2.0, "1 µs: {coarse:e}, 0.25 µs: {fine:e}");
}

/// The paper's flick, free and on friction, at tolerances from 1e-4 to
/// 1e-9: the error of the body's turn against rtol 1e-12 stays below the
/// local tolerance asked for (DOPRI5 on this smooth, non-stiff motion keeps
/// its global error at about a tenth of it; an event taken the wrong way
/// would cost a tenth of the turn or more).
#[test]
fn the_flick_is_as_accurate_as_the_tolerance_asks() {
    let p = robot();
    for mu in [0.0, 0.1] {
        let run = |rtol: f64| {
            let start = State::at_rest(&p, 0.0, p.tail.stop_max);
            let tolerance = Tolerance {
                rtol,
                atol: rtol * 1e-3,
            };
            let mut sim = Simulator::with_integration(p, start, Integration::Adaptive(tolerance));
            sim.advance(0.150, &FULL, &Ground::coulomb(mu));
            sim.state().theta
        };
        let reference = run(1e-12);
        for rtol in [
            1e-4, 3e-5, 1e-5, 5e-6, 3e-6, 2e-6, 1e-6, 5e-7, 1e-7, 1e-8, 1e-9,
        ] {
            let error = ((run(rtol) - reference) / reference).abs();
            assert!(error < rtol, "mu {mu}, rtol {rtol:e}: error {error:e}");
        }
    }
}
