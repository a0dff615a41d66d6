//! `rig model …`: the model studies of the paper's section III on the
//! command line, each a readable table beside the paper's own numbers, or
//! JSON with `--json`. The physics is `rig_model::studies`; this file only
//! loads the robot, picks the sweep grids and formats.

use crate::table::Table;
use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use rig_campaign::fixtures::{Robot, load_robot};
use rig_model::Ground;
use rig_model::studies::{self, Flick, TailDesign};
use serde_json::json;
use std::f64::consts::PI;
use std::path::PathBuf;
use std::process::ExitCode;

const DEG: f64 = PI / 180.0;

/// The paper's statements about its model (section III, Figs. 6–9), as
/// `fixtures/paper.toml` records them, set beside the model's results.
mod paper {
    fn claim(id: &str) -> f64 {
        rig_report::paper::claims()
            .into_iter()
            .find(|c| c.id == id)
            .map(|c| c.value)
            .unwrap_or_else(|| {
                panic!("fixtures/paper.toml has claim {id} (the model_cli tests use each one)")
            })
    }
    /// Free fall, model: mean yaw rate over 150 ms, °/s (IV-A, Fig. 9).
    pub fn free_fall_model() -> f64 {
        claim("free-fall-model")
    }
    /// Free fall, measured on the robot, °/s (IV-A).
    pub fn free_fall_measured() -> f64 {
        claim("free-fall-measured")
    }
    /// Fig. 8: where tail and legs cross.
    pub fn crossover_mu() -> f64 {
        claim("fig8-crossover-mu")
    }
    /// Fig. 8: the yaw rate there, °/s.
    pub fn crossover_rate() -> f64 {
        claim("fig8-crossover-rate")
    }
    /// Fig. 8: the tail at μ = 0.5, °/s.
    pub fn tail_at_half() -> f64 {
        claim("fig8-tail-0.5")
    }
    /// Fig. 8: the legs at μ = 0.5, °/s.
    pub fn legs_at_half() -> f64 {
        claim("fig8-legs-0.5")
    }
    /// Fig. 6: best end mass, g.
    pub fn mass_optimum_g() -> f64 {
        claim("fig6-optimum")
    }
    /// Fig. 6: share of the best at the 4 g design, as a fraction.
    pub fn mass_fraction_at_design() -> f64 {
        claim("fig6-design") / 100.0
    }
    /// Fig. 7: share of the best at 10.2 cm, as a fraction.
    pub fn length_fraction_at_design() -> f64 {
        claim("fig7-design") / 100.0
    }
    /// Fig. 7: gain from doubling the length, as a fraction.
    pub fn length_gain_when_doubled() -> f64 {
        claim("fig7-doubled") / 100.0
    }
}

/// The model studies.
#[derive(Debug, Subcommand)]
pub enum ModelCommand {
    /// 150 ms of full tail effort from rest with no friction (Fig. 9).
    Freefall(StudyArgs),
    /// Tail against legged turning over friction coefficient (Fig. 8).
    Friction(StudyArgs),
    /// Normalized yaw rate over the tail's end mass (Fig. 6).
    TailMass(SensitivityArgs),
    /// Normalized yaw rate over the tail's length (Fig. 7).
    TailLength(SensitivityArgs),
}

/// Options every study takes.
#[derive(Debug, Args)]
pub struct StudyArgs {
    /// Robot description file.
    #[arg(long, default_value = "fixtures/robots/taylroach.toml")]
    robot: PathBuf,
    /// Motor description file to use instead of the robot's own (for
    /// example one fitted from a dynamometer sweep).
    #[arg(long)]
    motor: Option<PathBuf>,
    /// Integrate by fixed RK4 steps of this size, in seconds (the reference
    /// the adaptive integration is checked against). Without it: adaptive
    /// Dormand–Prince steps, every switch located as an event.
    #[arg(long)]
    step: Option<f64>,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

/// Options of the tail-mass and tail-length studies.
#[derive(Debug, Args)]
pub struct SensitivityArgs {
    #[command(flatten)]
    study: StudyArgs,
    /// Effective friction coefficient under the legs during the flick. The
    /// default, 0, is the free-fall condition of the paper's model benchmark;
    /// the paper does not say which it used for Figs. 6–7.
    #[arg(long, default_value_t = 0.0)]
    mu: f64,
}

/// Run one model study.
pub fn run(cmd: ModelCommand) -> Result<ExitCode> {
    match cmd {
        ModelCommand::Freefall(args) => freefall(&args),
        ModelCommand::Friction(args) => friction(&args),
        ModelCommand::TailMass(args) => tail_mass(&args),
        ModelCommand::TailLength(args) => tail_length(&args),
    }?;
    Ok(ExitCode::SUCCESS)
}

fn load(args: &StudyArgs) -> Result<(Robot, Flick)> {
    if let Some(step) = args.step
        && !(step > 0.0 && step <= 1e-3)
    {
        anyhow::bail!(
            "--step {step} is out of range: give an integration step in seconds, above 0 and at most 0.001",
        );
    }
    let robot = load_robot(&args.robot, args.motor.as_deref()).context("loading the robot")?;
    let mut flick = Flick::paper(&robot.params);
    if let Some(step) = args.step {
        flick.integration = rig_model::Integration::Fixed(step);
    }
    Ok((robot, flick))
}

fn check_mu(mu: f64) -> Result<Ground> {
    if !(0.0..=2.0).contains(&mu) {
        anyhow::bail!("--mu {mu} is out of range: give a friction coefficient from 0 to 2");
    }
    Ok(Ground::coulomb(mu))
}

/// The heading every table opens with: what was simulated, on what.
fn preamble(title: &str, robot: &Robot, flick: &Flick, mu: &str) -> String {
    format!(
        "{title}\nrobot: {} ({}), motor: {} ({})\nflick: {:.0} ms of full tail effort from the tail's stop at {:.1}°, {}; friction: {mu}\n\n",
        robot.name,
        robot.source.display(),
        robot.motor.name,
        robot.motor.source.display(),
        flick.duration * 1e3,
        flick.start_psi / DEG,
        flick.integration,
    )
}

/// Relative difference of the model from the paper, as a signed percentage.
fn versus(model: f64, paper: f64) -> String {
    if paper == 0.0 {
        return format!("{:+.1} (absolute)", model - paper);
    }
    format!("{:+.1} %", (model - paper) / paper * 100.0)
}

fn print_json(value: serde_json::Value) -> Result<()> {
    println!("{}", serde_json::to_string_pretty(&value)?);
    Ok(())
}

fn freefall(args: &StudyArgs) -> Result<()> {
    let (robot, flick) = load(args)?;
    let out = studies::tail_flick(&robot.params, &Ground::FREE_FALL, &flick);
    if args.json {
        return print_json(json!({
            "duration_s": flick.duration,
            "mean_yaw_rate_deg_s": out.mean_yaw_rate / DEG,
            "tail_travel_deg": out.tail_travel / DEG,
            "angular_momentum_drift": out.angular_momentum_drift,
            "final_yaw_rate_deg_s": out.final_yaw_rate / DEG,
            "motor_work_J": out.motor_work,
            "kinetic_energy_J": out.kinetic_energy,
            "stop_impacts": out.stop_impacts,
        }));
    }
    let mut t = Table::new(&["quantity", "model", "paper", "model vs paper"]);
    t.row(vec![
        "mean body yaw rate (°/s)".into(),
        format!("{:.1}", out.mean_yaw_rate / DEG),
        format!("{:.0}", paper::free_fall_model()),
        versus(out.mean_yaw_rate / DEG, paper::free_fall_model()),
    ]);
    t.row(vec![
        "  (measured on the robot)".into(),
        String::new(),
        format!("{:.0}", paper::free_fall_measured()),
        versus(out.mean_yaw_rate / DEG, paper::free_fall_measured()),
    ]);
    t.row(vec![
        "body yaw rate at the end (°/s)".into(),
        format!("{:.1}", out.final_yaw_rate / DEG),
    ]);
    t.row(vec![
        "tail travel (°)".into(),
        format!("{:.1}", out.tail_travel / DEG),
    ]);
    t.row(vec![
        "tail stop impacts".into(),
        out.stop_impacts.to_string(),
    ]);
    t.row(vec![
        "angular momentum drift (of peak body momentum)".into(),
        // Rounding alone leaves a drift of order 1e-14, whose digits differ
        // from one CPU's maths library to another's: shown as a bound.
        if out.angular_momentum_drift.abs() < 1e-12 {
            "< 1e-12".into()
        } else {
            format!("{:.1e}", out.angular_momentum_drift)
        },
        "0".into(),
    ]);
    t.row(vec![
        "motor work (mJ)".into(),
        format!("{:.3}", out.motor_work * 1e3),
    ]);
    t.row(vec![
        "kinetic energy at the end (mJ)".into(),
        format!("{:.3}", out.kinetic_energy * 1e3),
    ]);
    print!(
        "{}{}",
        preamble("Free fall (Fig. 9)", &robot, &flick, "none (mu = 0)"),
        t.render()
    );
    Ok(())
}

fn friction(args: &StudyArgs) -> Result<()> {
    let (robot, flick) = load(args)?;
    let mus = studies::friction_grid();
    let points = studies::friction_sweep(&robot.params, &mus, &flick);
    let cross = studies::crossover(&points);
    if args.json {
        let pts: Vec<_> = points
            .iter()
            .map(|p| json!({"mu": p.mu, "tail_deg_s": p.tail / DEG, "legs_deg_s": p.legs / DEG}))
            .collect();
        let crossover = cross.map(|(mu, rate)| json!({"mu": mu, "yaw_rate_deg_s": rate / DEG}));
        return print_json(json!({"points": pts, "crossover": crossover}));
    }
    let mut t = Table::new(&["mu", "tail (°/s)", "legs (°/s)"]);
    for p in &points {
        t.row(vec![
            format!("{:.2}", p.mu),
            format!("{:.1}", p.tail / DEG),
            format!("{:.1}", p.legs / DEG),
        ]);
    }
    let at = |mu: f64| points.iter().find(|p| (p.mu - mu).abs() < 1e-9);
    let mut c = Table::new(&["paper's statement", "model", "paper", "model vs paper"]);
    match cross {
        Some((mu, rate)) => {
            c.row(vec![
                "crossover friction coefficient".into(),
                format!("{mu:.3}"),
                format!("{:.2}", paper::crossover_mu()),
                versus(mu, paper::crossover_mu()),
            ]);
            c.row(vec![
                "crossover yaw rate (°/s)".into(),
                format!("{:.1}", rate / DEG),
                format!("{:.0}", paper::crossover_rate()),
                versus(rate / DEG, paper::crossover_rate()),
            ]);
        }
        None => c.row(vec!["crossover".into(), "none in 0..0.6".into()]),
    }
    if let Some(p) = at(0.0) {
        c.row(vec![
            "tail at mu = 0 (°/s)".into(),
            format!("{:.1}", p.tail / DEG),
            format!("{:.0}", paper::free_fall_model()),
            versus(p.tail / DEG, paper::free_fall_model()),
        ]);
        c.row(vec![
            "legs at mu = 0 (°/s)".into(),
            format!("{:.1}", p.legs / DEG),
            "0".into(),
            versus(p.legs / DEG, 0.0),
        ]);
    }
    if let Some(p) = at(0.5) {
        c.row(vec![
            "tail at mu = 0.5 (°/s)".into(),
            format!("{:.1}", p.tail / DEG),
            format!("{:.0}", paper::tail_at_half()),
            versus(p.tail / DEG, paper::tail_at_half()),
        ]);
        c.row(vec![
            "legs at mu = 0.5 (°/s)".into(),
            format!("{:.1}", p.legs / DEG),
            format!("{:.0}", paper::legs_at_half()),
            versus(p.legs / DEG, paper::legs_at_half()),
        ]);
    }
    print!(
        "{}{}\n{}",
        preamble(
            "Tail against legs over friction (Fig. 8): tail = mean body yaw rate over the flick; legs = yaw rate reached after the same time at the limit of eq. 13",
            &robot,
            &flick,
            "swept, Coulomb, one coefficient for sticking and sliding",
        ),
        t.render(),
        c.render()
    );
    Ok(())
}

fn tail_mass(args: &SensitivityArgs) -> Result<()> {
    let (robot, flick) = load(&args.study)?;
    let ground = check_mu(args.mu)?;
    let grid = studies::end_mass_grid();
    let design = robot.params.tail.end_mass;
    let s = studies::sensitivity(&robot.params, TailDesign::EndMass, &grid, &ground, &flick);
    let at_design = s.fraction_of_optimum(studies::design_yaw_rate(
        &robot.params,
        TailDesign::EndMass,
        design,
        &ground,
        &flick,
    ));
    if args.study.json {
        let pts: Vec<_> = s
            .points
            .iter()
            .map(|p| json!({"tail_mass_g": p.value * 1e3, "normalized": p.normalized}))
            .collect();
        return print_json(json!({
            "points": pts,
            "optimum_g": s.optimum * 1e3,
            "fraction_at_design": at_design,
            "mu": args.mu,
        }));
    }
    let mut t = Table::new(&["end mass (g)", "yaw rate (°/s)", "normalized"]);
    for p in &s.points {
        t.row(vec![
            format!("{:.1}", p.value * 1e3),
            format!("{:.1}", p.yaw_rate / DEG),
            format!("{:.3}", p.normalized),
        ]);
    }
    let mut c = Table::new(&["paper's statement", "model", "paper", "model vs paper"]);
    c.row(vec![
        "optimum end mass (g)".into(),
        format!("{:.2}", s.optimum * 1e3),
        format!("{:.0}", paper::mass_optimum_g()),
        versus(s.optimum * 1e3, paper::mass_optimum_g()),
    ]);
    c.row(vec![
        format!("share of the optimum at {:.1} g", design * 1e3),
        format!("{:.1} %", at_design * 100.0),
        format!("{:.0} %", paper::mass_fraction_at_design() * 100.0),
        format!(
            "{:+.1} points",
            (at_design - paper::mass_fraction_at_design()) * 100.0
        ),
    ]);
    print!(
        "{}{}\noptimum: {:.1} °/s at {:.2} g\n\n{}",
        preamble(
            "Yaw rate over tail end mass (Fig. 6), normalized to the optimum",
            &robot,
            &flick,
            &format!("mu = {} (--mu)", args.mu),
        ),
        t.render(),
        s.optimum_yaw_rate / DEG,
        s.optimum * 1e3,
        c.render()
    );
    Ok(())
}

fn tail_length(args: &SensitivityArgs) -> Result<()> {
    let (robot, flick) = load(&args.study)?;
    let ground = check_mu(args.mu)?;
    let grid = studies::length_grid();
    let design = robot.params.tail.length;
    let s = studies::sensitivity(&robot.params, TailDesign::Length, &grid, &ground, &flick);
    let rate =
        |l: f64| studies::design_yaw_rate(&robot.params, TailDesign::Length, l, &ground, &flick);
    let (design_rate, doubled_rate) = (rate(design), rate(2.0 * design));
    let at_design = s.fraction_of_optimum(design_rate);
    let gain = doubled_rate / design_rate - 1.0;
    if args.study.json {
        let pts: Vec<_> = s
            .points
            .iter()
            .map(|p| json!({"tail_length_cm": p.value * 1e2, "normalized": p.normalized}))
            .collect();
        return print_json(json!({
            "points": pts,
            "optimum_cm": s.optimum * 1e2,
            "fraction_at_design": at_design,
            "gain_when_doubled": gain,
            "mu": args.mu,
        }));
    }
    let mut t = Table::new(&["length (cm)", "yaw rate (°/s)", "normalized"]);
    for p in &s.points {
        t.row(vec![
            format!("{:.0}", p.value * 1e2),
            format!("{:.1}", p.yaw_rate / DEG),
            format!("{:.3}", p.normalized),
        ]);
    }
    let mut c = Table::new(&["paper's statement", "model", "paper", "model vs paper"]);
    c.row(vec![
        format!("share of the optimum at {:.1} cm", design * 1e2),
        format!("{:.1} %", at_design * 100.0),
        format!("{:.0} %", paper::length_fraction_at_design() * 100.0),
        format!(
            "{:+.1} points",
            (at_design - paper::length_fraction_at_design()) * 100.0
        ),
    ]);
    c.row(vec![
        format!("gain from doubling to {:.1} cm", 2.0 * design * 1e2),
        format!("{:+.1} %", gain * 100.0),
        format!("{:+.0} %", paper::length_gain_when_doubled() * 100.0),
        format!(
            "{:+.1} points",
            (gain - paper::length_gain_when_doubled()) * 100.0
        ),
    ]);
    c.row(vec![
        "optimum length (cm)".into(),
        format!("{:.0}", s.optimum * 1e2),
        "not stated".into(),
    ]);
    print!(
        "{}{}\noptimum: {:.1} °/s at {:.0} cm (the spar's mass grows with its length)\n\n{}",
        preamble(
            "Yaw rate over tail length (Fig. 7), normalized to the optimum",
            &robot,
            &flick,
            &format!("mu = {} (--mu)", args.mu),
        ),
        t.render(),
        s.optimum_yaw_rate / DEG,
        s.optimum * 1e2,
        c.render()
    );
    Ok(())
}
