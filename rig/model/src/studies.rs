//! The model studies of the paper's section III: a tail flick from rest
//! (free fall, Fig. 9), tail against legs over friction (Fig. 8), and the
//! sensitivity to tail mass and tail length (Figs. 6 and 7). `rig model …`
//! prints them; the analysis crate uses [`tail_flick`] for its predictions.

use crate::adaptive::Integration;
use crate::dynamics::{Ground, Inputs, Simulator, State};
use crate::kinematics;
use crate::legs;
use crate::params::RobotParams;

/// How a tail flick is run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Flick {
    /// Actuation time, s (the paper's 150 ms).
    pub duration: f64,
    /// Relative tail angle ψ at the start, rad. The paper resets the tail to
    /// the end of its range before a turn.
    pub start_psi: f64,
    /// How the equations are integrated.
    pub integration: Integration,
}

impl Flick {
    /// The paper's flick: 150 ms of full effort from the tail's upper stop,
    /// integrated adaptively at the default tolerance.
    pub fn paper(params: &RobotParams) -> Self {
        Flick {
            duration: 0.150,
            start_psi: params.tail.stop_max,
            integration: Integration::default(),
        }
    }
}

/// What a tail flick did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlickOutcome {
    /// Mean body yaw rate over the actuation in the direction of the turn,
    /// rad/s: the body's turn divided by the duration, as the gyro trials
    /// measure it.
    pub mean_yaw_rate: f64,
    /// Body yaw rate at the end of the actuation, rad/s, in the direction of
    /// the turn.
    pub final_yaw_rate: f64,
    /// Largest distance the tail travelled from its start, rad.
    pub tail_travel: f64,
    /// Largest change of the system's angular momentum (computed from the
    /// Cartesian eq. 2–3, after every adaptive step or every 8th fixed one)
    /// over the flick, relative to the
    /// largest angular momentum of the body alone. Only meaningful without
    /// friction.
    pub angular_momentum_drift: f64,
    /// Work the motor did, J.
    pub motor_work: f64,
    /// Kinetic energy at the end, J.
    pub kinetic_energy: f64,
    /// Times the tail hit a stop.
    pub stop_impacts: u32,
}

/// Full tail effort for `flick.duration` from rest on `ground`, driving the
/// tail away from its start towards the far stop.
pub fn tail_flick(params: &RobotParams, ground: &Ground, flick: &Flick) -> FlickOutcome {
    let start = State::at_rest(params, 0.0, flick.start_psi);
    let mut sim = Simulator::with_integration(*params, start, flick.integration);
    // ψ = θ − φ; positive effort raises φ − θ, so from the upper stop the
    // tail is driven with positive effort and the body turns negatively.
    let midpoint = 0.5 * (params.tail.stop_min + params.tail.stop_max);
    let effort = if flick.start_psi >= midpoint {
        1.0
    } else {
        -1.0
    };
    let inputs = Inputs {
        tail_effort: effort,
        body_moment: 0.0,
    };
    let h0 = kinematics::body_angular_momentum(params, &start)
        + kinematics::tail_angular_momentum(params, &start);
    let (mut peak_body, mut drift, mut travel) = (0.0_f64, 0.0_f64, 0.0_f64);
    let mut look = |s: &State, momentum: bool| {
        travel = travel.max((s.psi() - flick.start_psi).abs());
        if momentum {
            let body = kinematics::body_angular_momentum(params, s);
            let total = body + kinematics::tail_angular_momentum(params, s);
            peak_body = peak_body.max(body.abs());
            drift = drift.max((total - h0).abs());
        }
    };
    match flick.integration {
        Integration::Fixed(step) => {
            let steps = (flick.duration / step).round() as u64;
            // The momentum check is a diagnostic: every 8th step (and the
            // last) is plenty to see a drift, at a fraction of the cost.
            for i in 0..steps {
                sim.step(&inputs, ground);
                look(sim.state(), i % 8 == 7 || i + 1 == steps);
            }
        }
        Integration::Adaptive(_) => {
            sim.advance_observed(flick.duration, &inputs, ground, &mut |s| look(s, true));
        }
    }
    let end = *sim.state();
    let turn_sign = -effort;
    FlickOutcome {
        mean_yaw_rate: turn_sign * (end.theta - start.theta) / end.time,
        final_yaw_rate: turn_sign * end.theta_dot,
        tail_travel: travel,
        angular_momentum_drift: if peak_body > 0.0 {
            drift / peak_body
        } else {
            0.0
        },
        motor_work: end.motor_work,
        kinetic_energy: kinematics::kinetic_energy(params, &end),
        stop_impacts: end.stop_impacts,
    }
}

/// The Fig. 8 sweep's friction coefficients: 0 to 0.6 in steps of 0.02.
pub fn friction_grid() -> Vec<f64> {
    (0..=30).map(|i| f64::from(i) * 0.02).collect()
}

/// The Fig. 6 sweep's end masses, kg: 0.5 g to 20 g in steps of 0.5 g.
pub fn end_mass_grid() -> Vec<f64> {
    (1..=40).map(|i| f64::from(i) * 0.5e-3).collect()
}

/// The Fig. 7 sweep's tail lengths, m: every 2 cm to 40 cm, then coarser out
/// to 2 m, since a long tail's optimum on a torque-limited motor lies far out.
pub fn length_grid() -> Vec<f64> {
    let mut grid: Vec<f64> = (1..=20).map(|i| f64::from(i) * 0.02).collect();
    grid.extend([0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.25, 1.5, 1.75, 2.0]);
    grid
}

/// One friction coefficient of the Fig. 8 sweep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrictionPoint {
    /// Effective friction coefficient.
    pub mu: f64,
    /// Mean body yaw rate of a tail flick, rad/s.
    pub tail: f64,
    /// Yaw rate the legs reach at their limit over the same time, rad/s.
    pub legs: f64,
}

/// Tail against legs at each friction coefficient in `mus` (Fig. 8).
pub fn friction_sweep(params: &RobotParams, mus: &[f64], flick: &Flick) -> Vec<FrictionPoint> {
    mus.iter()
        .map(|&mu| FrictionPoint {
            mu,
            tail: tail_flick(params, &Ground::coulomb(mu), flick).mean_yaw_rate,
            legs: legs::legged_yaw_rate(params, mu, flick.duration, flick.start_psi),
        })
        .collect()
}

/// Where the tail and legs curves cross: `(mu, yaw rate)` by linear
/// interpolation between the first pair of points that bracket it.
pub fn crossover(points: &[FrictionPoint]) -> Option<(f64, f64)> {
    points.windows(2).find_map(|w| {
        let (a, b) = (w[0], w[1]);
        let (da, db) = (a.tail - a.legs, b.tail - b.legs);
        if da >= 0.0 && db < 0.0 {
            let f = da / (da - db);
            Some((a.mu + f * (b.mu - a.mu), a.tail + f * (b.tail - a.tail)))
        } else {
            None
        }
    })
}

/// One design point of a sensitivity sweep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensitivityPoint {
    /// The design variable's value (kg for mass, m for length).
    pub value: f64,
    /// Mean yaw rate of a tail flick, rad/s.
    pub yaw_rate: f64,
    /// Yaw rate over the best of the sweep (the optimum found by refinement).
    pub normalized: f64,
}

/// A sensitivity sweep: the points, and the optimum found by refining the
/// best grid point with a golden-section search.
#[derive(Debug, Clone, PartialEq)]
pub struct Sensitivity {
    /// The grid, normalized to the optimum.
    pub points: Vec<SensitivityPoint>,
    /// The design variable at the optimum.
    pub optimum: f64,
    /// The yaw rate at the optimum, rad/s.
    pub optimum_yaw_rate: f64,
}

impl Sensitivity {
    /// A yaw rate as a fraction of the optimum's.
    pub fn fraction_of_optimum(&self, yaw_rate: f64) -> f64 {
        yaw_rate / self.optimum_yaw_rate
    }
}

/// Which tail dimension a sensitivity study varies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TailDesign {
    /// The end mass, kg; the spar stays as it is.
    EndMass,
    /// The length, m; the spar's mass grows with it (same rod).
    Length,
}

impl TailDesign {
    /// The robot with this design variable set to `value`.
    pub fn apply(self, params: &RobotParams, value: f64) -> RobotParams {
        let mut p = *params;
        match self {
            TailDesign::EndMass => p.tail.end_mass = value,
            TailDesign::Length => {
                p.tail.spar_mass = params.tail.spar_mass * value / params.tail.length;
                p.tail.length = value;
            }
        }
        p
    }
}

/// Mean yaw rate of a flick with `design` set to `value`, rad/s.
pub fn design_yaw_rate(
    params: &RobotParams,
    design: TailDesign,
    value: f64,
    ground: &Ground,
    flick: &Flick,
) -> f64 {
    tail_flick(&design.apply(params, value), ground, flick).mean_yaw_rate
}

/// Mean flick yaw rate over `grid` values of `design`, refined to its optimum.
pub fn sensitivity(
    params: &RobotParams,
    design: TailDesign,
    grid: &[f64],
    ground: &Ground,
    flick: &Flick,
) -> Sensitivity {
    let rate = |v: f64| design_yaw_rate(params, design, v, ground, flick);
    let rates: Vec<f64> = grid.iter().map(|&v| rate(v)).collect();
    let best = (0..grid.len())
        .max_by(|&i, &j| rates[i].total_cmp(&rates[j]))
        .unwrap_or(0);
    let lo = grid[best.saturating_sub(1)];
    let hi = grid[(best + 1).min(grid.len() - 1)];
    let (optimum, optimum_rate) = golden_max(rate, lo, hi, 40);
    let (optimum, optimum_rate) = if optimum_rate >= rates[best] {
        (optimum, optimum_rate)
    } else {
        (grid[best], rates[best])
    };
    let points = grid
        .iter()
        .zip(&rates)
        .map(|(&value, &yaw_rate)| SensitivityPoint {
            value,
            yaw_rate,
            normalized: yaw_rate / optimum_rate,
        })
        .collect();
    Sensitivity {
        points,
        optimum,
        optimum_yaw_rate: optimum_rate,
    }
}

/// Golden-section search for the maximum of `f` on `[lo, hi]`.
fn golden_max(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64, iterations: u32) -> (f64, f64) {
    let ratio = (5.0_f64.sqrt() - 1.0) / 2.0;
    let mut x1 = hi - ratio * (hi - lo);
    let mut x2 = lo + ratio * (hi - lo);
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..iterations {
        if f1 < f2 {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + ratio * (hi - lo);
            f2 = f(x2);
        } else {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - ratio * (hi - lo);
            f1 = f(x1);
        }
    }
    if f1 > f2 { (x1, f1) } else { (x2, f2) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn golden_section_finds_a_parabola_peak() {
        let (x, y) = golden_max(|x| 3.0 - (x - 1.25) * (x - 1.25), 0.0, 4.0, 60);
        assert!((x - 1.25).abs() < 1e-6, "{x}");
        assert!((y - 3.0).abs() < 1e-9);
    }

    #[test]
    fn crossover_interpolates_between_bracketing_points() {
        let pts = [
            FrictionPoint {
                mu: 0.0,
                tail: 500.0,
                legs: 0.0,
            },
            FrictionPoint {
                mu: 0.2,
                tail: 300.0,
                legs: 200.0,
            },
            FrictionPoint {
                mu: 0.4,
                tail: 100.0,
                legs: 400.0,
            },
        ];
        let (mu, rate) = crossover(&pts).unwrap();
        // tail - legs goes 100 -> -300: a quarter of the way.
        assert!((mu - 0.25).abs() < 1e-12);
        assert!((rate - 250.0).abs() < 1e-9);
    }
}
