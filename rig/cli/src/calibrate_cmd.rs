//! `rig calibrate`: fit a robot file's declared unknowns on the twin to run
//! directories and/or the paper's calibration claims, print each fitted
//! value with its 95 % interval and every residual, and write a new robot
//! file that says where its values came from. The fitting itself is
//! `rig_analysis::calibrate`; this gathers the targets and prints.

use crate::table::Table;
use anyhow::{Context, Result, bail};
use clap::Args;
use rig_analysis::calibrate::{
    Calibration, Problem, Progress, Target, TargetMeasure, calibrate, predict, with_provenance,
    with_unknowns,
};
use rig_analysis::stats::describe;
use rig_campaign::record::Journal;
use rig_campaign::{load_campaign, load_station};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Options of `rig calibrate`.
#[derive(Debug, Args)]
pub struct CalibrateArgs {
    /// Run directories whose free-fall and open-loop means are targets.
    runs: Vec<PathBuf>,
    /// The robot file whose [[unknown]]s are fitted (their values there are
    /// where the fit starts).
    #[arg(long, default_value = "fixtures/robots/taylroach-prior.toml")]
    robot: PathBuf,
    /// A claims file whose claims with role = "calibration" are targets
    /// (the paper's: fixtures/paper.toml).
    #[arg(long)]
    claims: Option<PathBuf>,
    /// Only these claims of the claims file (ids, comma-separated).
    #[arg(long, value_delimiter = ',')]
    only: Vec<String>,
    /// The campaign whose protocols the twin runs for each target (default:
    /// the first run's own campaign.toml, else protocols/paper.toml).
    #[arg(long)]
    campaign: Option<PathBuf>,
    /// Station whose robot role the candidates replace (must be emulated;
    /// default: the first run's station, else the emulated one).
    #[arg(long)]
    station: Option<PathBuf>,
    /// Twin trials per target and evaluation (2 to 1000).
    #[arg(long, default_value_t = 30, value_parser = clap::value_parser!(u16).range(2..=1000))]
    trials: u16,
    /// Seed of the twin's trials.
    #[arg(long, default_value_t = 7)]
    seed: u64,
    /// Most Levenberg–Marquardt iterations (0 to 200; 0 only evaluates).
    #[arg(long, default_value_t = 12, value_parser = clap::value_parser!(u16).range(0..=200))]
    iterations: u16,
    /// Spread starting points (a Halton sequence over the bounds) tried
    /// besides the file's values; the best starts the local fit.
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u16).range(0..=1000))]
    starts: u16,
    /// A split test first: fit on these targets only (claim ids, or run
    /// measures as the residual table names them), predict the others with
    /// that fit, and record the outcome.
    #[arg(long, value_delimiter = ',')]
    split: Vec<String>,
    /// The unknowns the split's first half fits (keys, comma-separated;
    /// default: all); the others keep the robot file's values.
    #[arg(long, value_delimiter = ',', requires = "split")]
    split_unknowns: Vec<String>,
    /// Where to write the calibrated robot file (default: print only).
    #[arg(long, short)]
    out: Option<PathBuf>,
}

/// A run's free-fall and open-loop means, each with its standard error.
fn targets_of_run(dir: &Path) -> Result<Vec<Target>> {
    let journal = Journal::read(dir)?;
    let mut groups: Vec<(TargetMeasure, Vec<f64>)> = Vec::new();
    for e in journal.trials() {
        let measure = match e.kind.as_str() {
            "free-fall" => TargetMeasure::FreeFallMean,
            "open-loop-battery" => match e.leg_hz {
                Some(hz) => TargetMeasure::OpenLoopMean(hz),
                None => continue,
            },
            _ => continue,
        };
        let Some(value) = e.result else {
            continue;
        };
        match groups.iter_mut().find(|g| g.0 == measure) {
            Some(g) => g.1.push(value),
            None => groups.push((measure, vec![value])),
        }
    }
    Ok(groups
        .into_iter()
        .filter(|g| g.1.len() >= 2)
        .map(|(measure, values)| {
            let d = describe(&values);
            Target {
                label: format!("{} {}", dir.display(), measure.name()),
                measure,
                value: d.mean,
                se: Some(d.se),
                n: d.n,
            }
        })
        .collect())
}

/// The station a run was made on: the run's own copy.
fn station_of_run(dir: &Path) -> Result<PathBuf> {
    let journal = Journal::read(dir)?;
    journal.require_start(dir)?;
    Ok(dir.join(rig_campaign::record::inputs::STATION))
}

/// The calibration claims of a claims file.
fn targets_of_claims(path: &Path, only: &[String]) -> Result<Vec<Target>> {
    let text = rig_campaign::fixtures::read(path)?;
    let claims =
        rig_report::paper::parse_claims(&text).with_context(|| format!("{}", path.display()))?;
    let mut targets = Vec::new();
    for c in claims
        .iter()
        .filter(|c| c.role == rig_report::paper::Role::Calibration)
    {
        // Only role = "calibration" claims are targets: the ones the twin
        // is set from directly have role = "setting".
        if c.measure == "none" || (!only.is_empty() && !only.contains(&c.id)) {
            continue;
        }
        let Some(measure) = TargetMeasure::parse(&c.measure) else {
            bail!(
                "{}: claim {} has role = \"calibration\" but measure = \"{}\", which calibration cannot fit (free_fall_mean or open_loop_mean@HZ)",
                path.display(),
                c.id,
                c.measure
            );
        };
        let Some(n) = c.trials.filter(|n| *n >= 2) else {
            bail!(
                "{}: calibration claim {} needs trials = N (at least 2): how many trials the paper's mean stands on sets its standard error",
                path.display(),
                c.id
            );
        };
        targets.push(Target {
            label: c.id.clone(),
            measure,
            value: c.value,
            se: None,
            n,
        });
    }
    for id in only {
        if !targets.iter().any(|t| &t.label == id) {
            bail!("{}: no calibration claim with id {id}", path.display());
        }
    }
    Ok(targets)
}

/// Print a fit's unknowns and residuals.
fn print_fit(result: &Calibration) {
    let mut fitted = Table::new(&["unknown", "start", "fitted", "95 % interval", "bounds"]);
    for f in &result.fitted {
        fitted.row(vec![
            f.key.clone(),
            format!("{:.4}", f.start),
            format!("{:.4}", f.value),
            if f.ci95.is_finite() {
                format!("± {:.4}", f.ci95)
            } else {
                "not determined".into()
            },
            format!(
                "[{}, {}]{}",
                f.bounds[0],
                f.bounds[1],
                if f.at_bound() { " (at a bound)" } else { "" }
            ),
        ]);
    }
    println!("{}", fitted.render());
    let mut residuals = Table::new(&["target", "measure", "value", "twin", "σ", "residual (σ)"]);
    for r in &result.residuals {
        residuals.row(vec![
            r.target.label.clone(),
            r.target.measure.name(),
            format!("{:.2}", r.target.value),
            format!("{:.2}", r.twin),
            format!("{:.2}", r.sigma),
            format!("{:+.2}", r.normalised()),
        ]);
    }
    println!("{}", residuals.render());
    println!(
        "{} iterations, {} twin evaluations",
        result.iterations, result.evaluations
    );
}

/// Run `rig calibrate`.
pub fn run(args: CalibrateArgs) -> Result<ExitCode> {
    let mut targets = Vec::new();
    let mut sources = Vec::new();
    for dir in &args.runs {
        let t = targets_of_run(dir)?;
        if t.is_empty() {
            bail!(
                "{}: the run has no free-fall or open-loop trials to calibrate on",
                dir.display()
            );
        }
        sources.push(format!("run {}", dir.display()));
        targets.extend(t);
    }
    if let Some(claims) = &args.claims {
        let t = targets_of_claims(claims, &args.only)?;
        sources.push(format!(
            "claims {} ({})",
            claims.display(),
            t.iter()
                .map(|t| t.label.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        ));
        targets.extend(t);
    }
    if targets.is_empty() {
        bail!("nothing to calibrate on: give run directories, or --claims fixtures/paper.toml");
    }
    sources.insert(0, format!("starting values from {}", args.robot.display()));
    let campaign_path = match (&args.campaign, args.runs.first()) {
        (Some(p), _) => p.clone(),
        (None, Some(run)) => run.join("campaign.toml"),
        (None, None) => PathBuf::from("protocols/paper.toml"),
    };
    let campaign = load_campaign(&campaign_path)?;
    let station_path = match (&args.station, args.runs.first()) {
        (Some(p), _) => p.clone(),
        (None, Some(run)) => station_of_run(run)?,
        (None, None) => rig_campaign::station::default_station(&campaign_path),
    };
    sources.push(format!(
        "twin: campaign {}, station {}, {} trials per target, seed {}",
        campaign_path.display(),
        station_path.display(),
        args.trials,
        args.seed
    ));
    let station = load_station(&station_path)?;
    let robot_text = rig_campaign::fixtures::read(&args.robot)?;
    eprintln!(
        "calibrating {} on {} target(s) with the twin ({} trials each per evaluation)...",
        args.robot.display(),
        targets.len(),
        args.trials
    );
    let problem = Problem {
        robot_path: &args.robot,
        robot_text: &robot_text,
        station: &station,
        campaign: &campaign,
        targets: targets.clone(),
        trials: usize::from(args.trials),
        seed: args.seed,
        max_iterations: usize::from(args.iterations),
        starts: usize::from(args.starts),
        progress: Some(&|p: &Progress| {
            eprintln!(
                "  iteration {}: cost {:.3} after {} twin evaluations, at {}",
                p.iteration,
                p.cost,
                p.evaluations,
                p.values
                    .iter()
                    .map(|v| format!("{v:.4}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        }),
    };
    let mut split_lines = Vec::new();
    let problem = &problem;
    if !args.split.is_empty() {
        let (fit_on, held_out): (Vec<Target>, Vec<Target>) = targets
            .iter()
            .cloned()
            .partition(|t| args.split.contains(&t.label) || args.split.contains(&t.measure.name()));
        if fit_on.is_empty() || held_out.is_empty() {
            bail!("--split must name some of the targets, not none or all of them");
        }
        let names = |ts: &[Target]| {
            ts.iter()
                .map(|t| t.label.clone())
                .collect::<Vec<_>>()
                .join(", ")
        };
        println!("split test: fitting on {} only", names(&fit_on));
        let half_text = if args.split_unknowns.is_empty() {
            robot_text.clone()
        } else {
            with_unknowns(&robot_text, &args.split_unknowns).map_err(anyhow::Error::msg)?
        };
        let half = calibrate(&Problem {
            robot_text: &half_text,
            targets: fit_on.clone(),
            ..*problem
        })?;
        print_fit(&half);
        let predicted = predict(
            &Problem {
                robot_text: &half.robot_text,
                targets: held_out,
                ..*problem
            },
            &half,
        )?;
        split_lines.push(format!(
            "fitted on {}: {}",
            names(&fit_on),
            half.fitted
                .iter()
                .map(|f| if f.ci95.is_finite() {
                    format!("{} = {:.4} ± {:.4}", f.key, f.value, f.ci95)
                } else {
                    format!(
                        "{} = {:.4} (not determined by these targets)",
                        f.key, f.value
                    )
                })
                .collect::<Vec<_>>()
                .join(", ")
        ));
        let mut table = Table::new(&["held out", "value", "twin", "σ", "residual (σ)", "verdict"]);
        for r in &predicted {
            let z = r.normalised();
            // Consistent when the twin's mean is within 1.96 σ of the target.
            let verdict = if z.abs() <= 1.96 {
                "consistent"
            } else {
                "inconsistent"
            };
            table.row(vec![
                r.target.label.clone(),
                format!("{:.2}", r.target.value),
                format!("{:.2}", r.twin),
                format!("{:.2}", r.sigma),
                format!("{z:+.2}"),
                verdict.into(),
            ]);
            split_lines.push(format!(
                "predicted {}: target {:.2}, twin {:.2} (σ {:.2}), residual {:+.2} σ, {verdict}",
                r.target.label, r.target.value, r.twin, r.sigma, z
            ));
        }
        println!("{}", table.render());
        println!("full calibration on every target:");
    }
    let result = calibrate(problem)?;
    print_fit(&result);
    let text = with_provenance(&result, &sources, &split_lines).map_err(anyhow::Error::msg)?;
    if let Some(out) = &args.out {
        rig_campaign::store::write_atomic(out, text.as_bytes())
            .with_context(|| format!("writing {}", out.display()))?;
        println!("calibrated robot file: {}", out.display());
    }
    let loose: Vec<&str> = result
        .fitted
        .iter()
        .filter(|f| f.at_bound() || !f.ci95.is_finite())
        .map(|f| f.key.as_str())
        .collect();
    if loose.is_empty() {
        Ok(ExitCode::SUCCESS)
    } else {
        eprintln!(
            "rig calibrate: not determined or at a bound: {} (widen the bounds, or add targets that measure them)",
            loose.join(", ")
        );
        Ok(ExitCode::from(1))
    }
}
