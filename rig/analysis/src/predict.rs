//! The model's predictions for a run: the open-loop yaw rate at each leg
//! frequency from the friction the slope protocol measured (and the motor
//! the dyno sweep fitted, when the run has one), and the model figures of
//! section III (Figs. 6–9) for the run's robot.

use rig_model::studies::{self, Flick, TailDesign};
use rig_model::{Ground, RobotParams};

const DEG: f64 = std::f64::consts::PI / 180.0;

/// Mean yaw rate (°/s) the model predicts for a full-effort flick on
/// friction `mu`, starting with the tail at encoder angle `start_deg`
/// (the protocols park it at the right end, e.g. 125°).
pub fn open_loop(params: &RobotParams, mu: f64, start_deg: f64, actuation_s: f64) -> f64 {
    let mut flick = Flick::paper(params);
    // Encoder angle is φ − θ = −ψ.
    flick.start_psi = -start_deg * DEG;
    flick.duration = actuation_s;
    studies::tail_flick(params, &Ground::coulomb(mu), &flick).mean_yaw_rate / DEG
}

/// The model's section III numbers for one robot.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelFigures {
    /// Free-fall mean yaw rate, °/s.
    pub free_fall: f64,
    /// Fig. 8 as `(mu, tail °/s, legs °/s)`.
    pub friction: Vec<(f64, f64, f64)>,
    /// Where tail and legs cross: `(mu, °/s)`.
    pub crossover: Option<(f64, f64)>,
    /// Best tail end mass, g, and the share of its yaw rate at the design.
    pub mass_optimum_g: f64,
    /// Share of the best at the design end mass, %.
    pub mass_fraction: f64,
    /// Share of the best at the design length, %.
    pub length_fraction: f64,
    /// Gain from doubling the length, %.
    pub length_gain: f64,
}

/// Compute the model figures (a second or so in a release build).
pub fn model_figures(params: &RobotParams) -> ModelFigures {
    let flick = Flick::paper(params);
    let free_fall = studies::tail_flick(params, &Ground::FREE_FALL, &flick).mean_yaw_rate / DEG;
    let mus = studies::friction_grid();
    let points = studies::friction_sweep(params, &mus, &flick);
    let crossover = studies::crossover(&points).map(|(m, r)| (m, r / DEG));
    let friction = points
        .iter()
        .map(|p| (p.mu, p.tail / DEG, p.legs / DEG))
        .collect();
    let ground = Ground::FREE_FALL;
    let masses = studies::end_mass_grid();
    let mass = studies::sensitivity(params, TailDesign::EndMass, &masses, &ground, &flick);
    let at_mass = studies::design_yaw_rate(
        params,
        TailDesign::EndMass,
        params.tail.end_mass,
        &ground,
        &flick,
    );
    let lengths = studies::length_grid();
    let length = studies::sensitivity(params, TailDesign::Length, &lengths, &ground, &flick);
    let l = params.tail.length;
    let at_l = studies::design_yaw_rate(params, TailDesign::Length, l, &ground, &flick);
    let at_2l = studies::design_yaw_rate(params, TailDesign::Length, 2.0 * l, &ground, &flick);
    ModelFigures {
        free_fall,
        friction,
        crossover,
        mass_optimum_g: mass.optimum * 1e3,
        mass_fraction: mass.fraction_of_optimum(at_mass) * 100.0,
        length_fraction: length.fraction_of_optimum(at_l) * 100.0,
        length_gain: (at_2l / at_l - 1.0) * 100.0,
    }
}
