//! `rig calibrate`: system identification on the twin itself. A robot file
//! declares unknowns with bounds (`[[unknown]]`); the targets are measured
//! means (from run directories, or the paper's calibration claims). The twin
//! runs the campaign's own trials for each target in virtual time
//! (`campaign::simulate`), and Levenberg–Marquardt on the normalised
//! residuals fits the unknowns. Each fitted value gets a 95 % interval from
//! the Jacobian; every residual is reported; the new robot file keeps the
//! old one's comments and records where each value came from.
//!
//! The interval is Student's t (on the fewest trials behind any σ, less one)
//! times the standard error from the Jacobian. The residual of a target is
//! `(twin mean − target) / σ` with
//! `σ² = se_target² + sd_twin² / n_twin`: the target's own standard error
//! (given, or for a published mean of `n` trials the twin's trial spread over
//! `√n`) and the twin's Monte Carlo error. The twin's trials keep their seeds
//! from one evaluation to the next (common random numbers), so the fit sees
//! the parameters' effect, not fresh noise.

use crate::trials::PaperTrials;
use nalgebra::{DMatrix, DVector};
use rig_campaign::fixtures::{FixtureError, Robot, Unknown, parse_robot};
use rig_campaign::plan::{Campaign, ProtocolSpec};
use rig_campaign::protocols::batteries::BatteryKind;
use rig_campaign::simulate::{PlannedTrial, simulate_trials};
use rig_campaign::station::Station;
use std::path::Path;

/// What a target measures: a mean over the campaign's trials of one kind.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TargetMeasure {
    /// Mean yaw rate of the free-fall trials, °/s.
    FreeFallMean,
    /// Mean yaw rate of the open-loop trials at a leg frequency (Hz), °/s.
    OpenLoopMean(f64),
}

impl TargetMeasure {
    /// From a claim's `measure` (`free_fall_mean`, `open_loop_mean@10`).
    pub fn parse(text: &str) -> Option<Self> {
        match text.split_once('@') {
            None if text == "free_fall_mean" => Some(TargetMeasure::FreeFallMean),
            Some(("open_loop_mean", hz)) => hz.parse().ok().map(TargetMeasure::OpenLoopMean),
            _ => None,
        }
    }

    /// As a claim names it.
    pub fn name(&self) -> String {
        match self {
            TargetMeasure::FreeFallMean => "free_fall_mean".into(),
            TargetMeasure::OpenLoopMean(hz) => format!("open_loop_mean@{hz}"),
        }
    }
}

/// One measured number the twin should reproduce.
#[derive(Debug, Clone, PartialEq)]
pub struct Target {
    /// Where it comes from (a claim id, or a run and condition).
    pub label: String,
    /// What it measures.
    pub measure: TargetMeasure,
    /// The measured mean.
    pub value: f64,
    /// Its standard error when known (a run's own); `None` for a published
    /// mean, whose spread the twin's own is taken for.
    pub se: Option<f64>,
    /// Trials behind the mean.
    pub n: usize,
}

/// A calibration to run.
pub struct Problem<'a> {
    /// The robot file as text, and its path (its motor path is relative).
    pub robot_path: &'a Path,
    /// Its text.
    pub robot_text: &'a str,
    /// The emulated station whose robot role the candidates replace.
    pub station: &'a Station,
    /// The campaign whose protocols the targets were measured with.
    pub campaign: &'a Campaign,
    /// The targets.
    pub targets: Vec<Target>,
    /// Twin trials per target.
    pub trials: usize,
    /// Seed of the twin's trials (not the data's).
    pub seed: u64,
    /// Most Levenberg–Marquardt iterations.
    pub max_iterations: usize,
    /// Spread starting points tried besides the file's values.
    pub starts: usize,
    /// Told at the start of every iteration (a fit takes minutes).
    pub progress: Option<&'a (dyn Fn(&Progress) + Sync)>,
}

/// Where a fit stands at the start of an iteration.
#[derive(Debug, Clone, PartialEq)]
pub struct Progress {
    /// The iteration, from 1.
    pub iteration: usize,
    /// The sum of squared normalised residuals.
    pub cost: f64,
    /// The unknowns' values, in the robot file's order.
    pub values: Vec<f64>,
    /// Twin evaluations so far.
    pub evaluations: usize,
}

/// A fitted unknown.
#[derive(Debug, Clone, PartialEq)]
pub struct Fitted {
    /// Its key.
    pub key: String,
    /// Where it started.
    pub start: f64,
    /// The fitted value.
    pub value: f64,
    /// Half-width of its 95 % interval (infinite when the targets do not
    /// determine it).
    pub ci95: f64,
    /// Its bounds.
    pub bounds: [f64; 2],
}

impl Fitted {
    /// Whether the fit ended on a bound (the interval then means little).
    pub fn at_bound(&self) -> bool {
        let span = self.bounds[1] - self.bounds[0];
        (self.value - self.bounds[0]).abs() < 1e-6 * span
            || (self.value - self.bounds[1]).abs() < 1e-6 * span
    }
}

/// A target after the fit.
#[derive(Debug, Clone, PartialEq)]
pub struct Residual {
    /// The target.
    pub target: Target,
    /// The twin's mean at the fitted values.
    pub twin: f64,
    /// The σ the residual is divided by.
    pub sigma: f64,
}

impl Residual {
    /// (twin − target) / σ.
    pub fn normalised(&self) -> f64 {
        (self.twin - self.target.value) / self.sigma
    }
}

/// What a calibration found.
#[derive(Debug, Clone)]
pub struct Calibration {
    /// Each unknown.
    pub fitted: Vec<Fitted>,
    /// Each target.
    pub residuals: Vec<Residual>,
    /// Iterations taken.
    pub iterations: usize,
    /// Twin evaluations (each `trials` × targets trials).
    pub evaluations: usize,
    /// The robot file with the fitted values written in.
    pub robot_text: String,
    /// Covariance of the fitted values, in their own units (row and column
    /// per unknown, in `fitted`'s order); `None` when not determined.
    pub covariance: Option<Vec<Vec<f64>>>,
}

/// Why a calibration could not run.
#[derive(Debug, thiserror::Error)]
pub enum CalibrateError {
    /// The robot file declares nothing to fit.
    #[error(
        "{0}: declares no [[unknown]] to fit: add e.g. [[unknown]] key = \"drivetrain.efficiency\" bounds = [0.1, 0.6]"
    )]
    NoUnknowns(String),
    /// No targets.
    #[error(
        "no targets to fit: give run directories with free-fall or open-loop trials, or claims with role = \"calibration\""
    )]
    NoTargets,
    /// A target the campaign has no trials for.
    #[error("target {0}: campaign {1} has no trials that measure it")]
    NoTrials(String, String),
    /// A candidate robot file did not validate.
    #[error(transparent)]
    Fixture(#[from] FixtureError),
    /// The twin could not run.
    #[error("{0}")]
    Run(String),
    /// A twin trial gave no result.
    #[error("twin trial for {0}: {1}")]
    Trial(String, String),
}

/// The robot file `text` with dotted `key` set to `value`.
pub fn set_value(text: &str, key: &str, value: f64) -> Result<String, String> {
    let mut doc: toml_edit::DocumentMut = text.parse().map_err(|e| format!("{e}"))?;
    let mut parts: Vec<&str> = key.split('.').collect();
    let last = parts.pop().ok_or("empty key")?;
    let mut table = doc.as_table_mut() as &mut dyn toml_edit::TableLike;
    for part in parts {
        table = table
            .get_mut(part)
            .and_then(|i| i.as_table_like_mut())
            .ok_or_else(|| format!("{key}: no table {part}"))?;
    }
    let item = table
        .get_mut(last)
        .ok_or_else(|| format!("{key}: no such key"))?;
    let decor = item.as_value().map(|v| v.decor().clone());
    let mut new = toml_edit::Value::from(value);
    if let Some(d) = decor {
        *new.decor_mut() = d;
    }
    *item = toml_edit::Item::Value(new);
    Ok(doc.to_string())
}

/// The robot file's text with only the `[[unknown]]` tables whose key is in
/// `keep`: the others become known, at the file's values.
pub fn with_unknowns(text: &str, keep: &[String]) -> Result<String, String> {
    let mut doc: toml_edit::DocumentMut = text.parse().map_err(|e| format!("{e}"))?;
    let Some(unknowns) = doc
        .get_mut("unknown")
        .and_then(|u| u.as_array_of_tables_mut())
    else {
        return Err("the robot file declares no [[unknown]]".into());
    };
    unknowns.retain(|t| {
        t.get("key")
            .and_then(|k| k.as_str())
            .is_some_and(|k| keep.iter().any(|w| w == k))
    });
    if unknowns.len() != keep.len() {
        return Err(format!(
            "the robot file does not declare all of {} unknown",
            keep.join(", ")
        ));
    }
    Ok(doc.to_string())
}

/// `n` trials that measure `measure`: the campaign's own, repeated with
/// other trial numbers (so other seeds) when it plans fewer.
fn trials_for(campaign: &Campaign, measure: TargetMeasure, n: usize) -> Vec<PlannedTrial> {
    let own = campaign_trials_for(campaign, measure);
    if own.is_empty() {
        return own;
    }
    (0..n)
        .map(|k| {
            let mut planned = own[k % own.len()].clone();
            planned.trial.index += 100_000 * (k / own.len());
            planned
        })
        .collect()
}

/// The campaign's trials that measure `measure`.
fn campaign_trials_for(campaign: &Campaign, measure: TargetMeasure) -> Vec<PlannedTrial> {
    for (position, protocol) in campaign.protocols.iter().enumerate() {
        let ProtocolSpec::Battery(battery) = &protocol.spec else {
            continue;
        };
        let wanted: Vec<PlannedTrial> = battery
            .trials
            .iter()
            .filter(|t| match measure {
                TargetMeasure::FreeFallMean => battery.kind == BatteryKind::FreeFall,
                TargetMeasure::OpenLoopMean(hz) => {
                    battery.kind == BatteryKind::OpenLoop
                        && t.condition.leg_hz.is_some_and(|f| (f - hz).abs() < 1e-9)
                }
            })
            .map(|t| PlannedTrial {
                gains: battery.gains,
                trial: t.clone(),
                protocol: position,
            })
            .collect();
        if !wanted.is_empty() {
            return wanted;
        }
    }
    Vec::new()
}

/// The twin's mean and standard deviation for each target at `robot`.
struct Evaluation {
    means: Vec<f64>,
    sds: Vec<f64>,
    ns: Vec<usize>,
}

struct Runner<'a> {
    problem: &'a Problem<'a>,
    plans: Vec<Vec<PlannedTrial>>,
    evaluations: usize,
}

impl<'a> Runner<'a> {
    /// The twin's trials for every target of `problem`.
    fn new(problem: &'a Problem<'a>) -> Result<Self, CalibrateError> {
        let mut plans = Vec::new();
        for t in &problem.targets {
            let plan = trials_for(problem.campaign, t.measure, problem.trials.max(2));
            if plan.is_empty() {
                return Err(CalibrateError::NoTrials(
                    t.label.clone(),
                    problem.campaign.name.clone(),
                ));
            }
            plans.push(plan);
        }
        Ok(Runner {
            problem,
            plans,
            evaluations: 0,
        })
    }

    fn robot(
        &self,
        values: &[f64],
        unknowns: &[Unknown],
    ) -> Result<(String, Robot), CalibrateError> {
        let mut text = self.problem.robot_text.to_string();
        for (u, v) in unknowns.iter().zip(values) {
            text = set_value(&text, &u.key, *v).map_err(CalibrateError::Run)?;
        }
        let robot = parse_robot(self.problem.robot_path, &text, None)?;
        Ok((text, robot))
    }

    fn evaluate(
        &mut self,
        values: &[f64],
        unknowns: &[Unknown],
    ) -> Result<Evaluation, CalibrateError> {
        let (_, robot) = self.robot(values, unknowns)?;
        let mut station = self.problem.station.clone();
        if let Some(role) = station.robot.as_mut() {
            role.robot = robot;
        }
        let all: Vec<PlannedTrial> = self.plans.iter().flatten().cloned().collect();
        let results = simulate_trials(&station, &all, self.problem.seed, &PaperTrials)
            .map_err(|e| CalibrateError::Run(e.to_string()))?;
        self.evaluations += 1;
        let mut at = 0;
        let mut e = Evaluation {
            means: Vec::new(),
            sds: Vec::new(),
            ns: Vec::new(),
        };
        for (target, plan) in self.problem.targets.iter().zip(&self.plans) {
            let mut values = Vec::with_capacity(plan.len());
            for r in &results[at..at + plan.len()] {
                match r {
                    Ok(r) => values.push(r.value),
                    Err(why) => {
                        return Err(CalibrateError::Trial(target.label.clone(), why.clone()));
                    }
                }
            }
            at += plan.len();
            let d = crate::stats::describe(&values);
            e.means.push(d.mean);
            e.sds.push(d.sd);
            e.ns.push(d.n);
        }
        Ok(e)
    }
}

fn sigmas(targets: &[Target], e: &Evaluation) -> Vec<f64> {
    targets
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let sim = e.sds[i] / (e.ns[i] as f64).sqrt();
            let target = t.se.unwrap_or(e.sds[i] / (t.n.max(1) as f64).sqrt());
            // A floor of 0.1 % of the value keeps a noiseless target finite.
            (sim * sim + target * target)
                .sqrt()
                .max(1e-3 * t.value.abs())
                .max(1e-9)
        })
        .collect()
}

fn residual_vector(targets: &[Target], e: &Evaluation, sigma: &[f64]) -> DVector<f64> {
    DVector::from_iterator(
        targets.len(),
        targets
            .iter()
            .enumerate()
            .map(|(i, t)| (e.means[i] - t.value) / sigma[i]),
    )
}

/// What `fit` predicts for the problem's targets (ones it was not fitted
/// on): the twin's means with the fitted robot file (`problem.robot_text`
/// must be `fit.robot_text`), each σ holding the fitted values' own
/// uncertainty too, `J C Jᵀ` with the means' derivatives `J` taken by
/// central differences over ±10 % of each value.
pub fn predict(problem: &Problem, fit: &Calibration) -> Result<Vec<Residual>, CalibrateError> {
    let robot = parse_robot(problem.robot_path, problem.robot_text, None)?;
    let unknowns: Vec<Unknown> = fit
        .fitted
        .iter()
        .filter_map(|f| robot.unknowns.iter().find(|u| u.key == f.key).cloned())
        .collect();
    let mut runner = Runner::new(problem)?;
    let values: Vec<f64> = unknowns.iter().map(|u| u.value).collect();
    let e = runner.evaluate(&values, &unknowns)?;
    let mut sigma = sigmas(&problem.targets, &e);
    if let Some(c) = fit
        .covariance
        .as_ref()
        .filter(|_| unknowns.len() == fit.fitted.len())
    {
        let mut jacobian = vec![vec![0.0; unknowns.len()]; problem.targets.len()];
        for (j, u) in unknowns.iter().enumerate() {
            let h = (0.1 * u.value.abs()).max(1e-3 * (u.bounds[1] - u.bounds[0]));
            let (mut up, mut down) = (values.clone(), values.clone());
            up[j] = (up[j] + h).min(u.bounds[1]);
            down[j] = (down[j] - h).max(u.bounds[0]);
            let e_up = runner.evaluate(&up, &unknowns)?;
            let e_down = runner.evaluate(&down, &unknowns)?;
            for (i, row) in jacobian.iter_mut().enumerate() {
                row[j] = (e_up.means[i] - e_down.means[i]) / (up[j] - down[j]);
            }
        }
        for (i, row) in jacobian.iter().enumerate() {
            let mut var = 0.0;
            for (j, a) in row.iter().enumerate() {
                for (k, b) in row.iter().enumerate() {
                    var += a * c[j][k] * b;
                }
            }
            sigma[i] = (sigma[i] * sigma[i] + var.max(0.0)).sqrt();
        }
    }
    Ok(problem
        .targets
        .iter()
        .enumerate()
        .map(|(i, t)| Residual {
            target: t.clone(),
            twin: e.means[i],
            sigma: sigma[i],
        })
        .collect())
}

/// Fit the robot file's unknowns to the targets on the twin.
pub fn calibrate(problem: &Problem) -> Result<Calibration, CalibrateError> {
    let robot = parse_robot(problem.robot_path, problem.robot_text, None)?;
    let unknowns = robot.unknowns.clone();
    if unknowns.is_empty() {
        return Err(CalibrateError::NoUnknowns(
            problem.robot_path.display().to_string(),
        ));
    }
    if problem.targets.is_empty() {
        return Err(CalibrateError::NoTargets);
    }
    let mut runner = Runner::new(problem)?;
    let p = unknowns.len();
    let lo: Vec<f64> = unknowns.iter().map(|u| u.bounds[0]).collect();
    let span: Vec<f64> = unknowns.iter().map(|u| u.bounds[1] - u.bounds[0]).collect();
    let to_value =
        |u: &DVector<f64>| -> Vec<f64> { (0..p).map(|i| lo[i] + u[i] * span[i]).collect() };
    // Start from the best of the file's values and a few points spread over
    // the bounds (a Halton sequence): the twin's response is not smooth
    // everywhere (a flexure that starts to slip, a tail that meets a stop),
    // so a local method needs a start in the right basin.
    let mut u = DVector::from_iterator(
        p,
        unknowns
            .iter()
            .enumerate()
            .map(|(i, k)| (k.value - lo[i]) / span[i]),
    );
    let mut at = runner.evaluate(&to_value(&u), &unknowns)?;
    let sigma = sigmas(&problem.targets, &at);
    let mut r = residual_vector(&problem.targets, &at, &sigma);
    for n in 1..=problem.starts {
        let candidate =
            DVector::from_iterator(p, (0..p).map(|i| halton(n, PRIMES[i % PRIMES.len()])));
        let e = runner.evaluate(&to_value(&candidate), &unknowns)?;
        let rc = residual_vector(&problem.targets, &e, &sigma);
        if rc.norm_squared() < r.norm_squared() {
            u = candidate;
            r = rc;
            at = e;
        }
    }
    let mut lambda = 1e-2;
    let mut iterations = 0;
    // Forward differences over 2 % of each value; a step that finds no
    // descent (the twin's response is rough at fine scales: a tail that locks
    // a tick earlier) is retried with the differences widened.
    let mut step = 0.02;
    let mut jacobian = DMatrix::zeros(problem.targets.len(), p);
    for _ in 0..problem.max_iterations {
        iterations += 1;
        let values = to_value(&u);
        for j in 0..p {
            // The step is a share of the value itself (a stiffness near the
            // bottom of a wide range wants a small one), at least 0.2 % of
            // the range.
            let h = (step * values[j].abs() / span[j]).max(0.002);
            let h = if u[j] + h <= 1.0 { h } else { -h };
            let mut shifted = u.clone();
            shifted[j] += h;
            let e = runner.evaluate(&to_value(&shifted), &unknowns)?;
            let rj = residual_vector(&problem.targets, &e, &sigma);
            jacobian.set_column(j, &((rj - &r) / h));
        }
        let jtj = jacobian.transpose() * &jacobian;
        let gradient = jacobian.transpose() * &r;
        let cost = r.norm_squared();
        if let Some(report) = problem.progress {
            report(&Progress {
                iteration: iterations,
                cost,
                values: to_value(&u),
                evaluations: runner.evaluations,
            });
        }
        let mut improved = false;
        for _ in 0..6 {
            let mut damped = jtj.clone();
            for i in 0..p {
                damped[(i, i)] += lambda * jtj[(i, i)].max(1e-9);
            }
            let Some(delta) = damped.lu().solve(&(-&gradient)) else {
                lambda *= 10.0;
                continue;
            };
            let candidate = (&u + &delta).map(|x| x.clamp(0.0, 1.0));
            let e = runner.evaluate(&to_value(&candidate), &unknowns)?;
            let rc = residual_vector(&problem.targets, &e, &sigma);
            if rc.norm_squared() < cost {
                let moved = (&candidate - &u).amax();
                u = candidate;
                at = e;
                r = rc;
                lambda = (lambda / 3.0).max(1e-6);
                improved = moved > 1e-4;
                break;
            }
            lambda *= 4.0;
        }
        if !improved {
            if step >= 0.08 {
                break;
            }
            step *= 2.0;
            lambda = lambda.max(1e-2);
        }
    }
    // σ stays as the file's values gave it while searching: a σ taken anew
    // at each candidate would reward candidates whose trials scatter more.
    // The interval uses σ at the fit and a Jacobian taken anew there by
    // central differences (the search's last one is from the start of its
    // last step): cov(u) = (JᵀJ)⁻¹ with unit residual variance. The
    // differences span ±10 % of each value: with the trials' seeds held, a
    // small step can straddle one trial's discrete event (a tail that locks
    // a tick earlier) and report a slope far steeper than the mean's, which
    // would make the interval too narrow.
    let sigma = sigmas(&problem.targets, &at);
    let values = to_value(&u);
    for j in 0..p {
        let h = (0.1 * values[j].abs() / span[j]).max(0.01);
        let (mut up, mut down) = (u.clone(), u.clone());
        up[j] = (up[j] + h).min(1.0);
        down[j] = (down[j] - h).max(0.0);
        let width = up[j] - down[j];
        let e_up = runner.evaluate(&to_value(&up), &unknowns)?;
        let e_down = runner.evaluate(&to_value(&down), &unknowns)?;
        let column = (residual_vector(&problem.targets, &e_up, &sigma)
            - residual_vector(&problem.targets, &e_down, &sigma))
            / width;
        jacobian.set_column(j, &column);
    }
    let jtj = jacobian.transpose() * &jacobian;
    let covariance = jtj.clone().try_inverse();
    // Each σ is itself estimated from a few trials (the target's and the
    // twin's), so the interval takes Student's t on the fewest of them
    // less one, not the normal 1.96.
    let fewest = problem
        .targets
        .iter()
        .zip(&at.ns)
        .map(|(t, n)| t.n.min(*n))
        .min()
        .unwrap_or(2)
        .max(2);
    let quantile = crate::stats::t_quantile(0.975, (fewest - 1) as f64);
    let fitted = unknowns
        .iter()
        .enumerate()
        .map(|(i, k)| {
            let var = covariance.as_ref().map_or(f64::INFINITY, |c| c[(i, i)]);
            let ci95 = if var.is_finite() && var >= 0.0 {
                quantile * var.sqrt() * span[i]
            } else {
                f64::INFINITY
            };
            Fitted {
                key: k.key.clone(),
                start: k.value,
                value: values[i],
                ci95,
                bounds: k.bounds,
            }
        })
        .collect();
    let residuals = problem
        .targets
        .iter()
        .enumerate()
        .map(|(i, t)| Residual {
            target: t.clone(),
            twin: at.means[i],
            sigma: sigma[i],
        })
        .collect();
    // Six significant figures are far inside every interval.
    let rounded: Vec<f64> = values.iter().map(|v| round6(*v)).collect();
    let (robot_text, _) = runner.robot(&rounded, &unknowns)?;
    let covariance = covariance.map(|c| {
        (0..p)
            .map(|i| (0..p).map(|j| c[(i, j)] * span[i] * span[j]).collect())
            .collect()
    });
    Ok(Calibration {
        fitted,
        residuals,
        iterations,
        evaluations: runner.evaluations,
        robot_text,
        covariance,
    })
}

/// The robot file with the calibration's provenance recorded in a
/// `[calibration]` table (replacing an older one); `split` lines, when
/// given, record a split test.
pub fn with_provenance(
    calibration: &Calibration,
    sources: &[String],
    split: &[String],
) -> Result<String, String> {
    let mut doc: toml_edit::DocumentMut =
        calibration.robot_text.parse().map_err(|e| format!("{e}"))?;
    let mut table = toml_edit::Table::new();
    table.decor_mut().set_prefix(
        "\n# Written by `rig calibrate`: what each calibrated value was fitted on,\n# its 95 % interval, and how close the twin then came to each target.\n",
    );
    let list = |items: Vec<String>| {
        let mut a = toml_edit::Array::new();
        for i in items {
            a.push(i);
        }
        toml_edit::value(a)
    };
    table["rig_version"] = toml_edit::value(env!("CARGO_PKG_VERSION"));
    table["sources"] = list(sources.to_vec());
    table["targets"] = list(
        calibration
            .residuals
            .iter()
            .map(|r| {
                format!(
                    "{} ({}): target {:.2}, twin {:.2}, residual {:+.2} σ (σ = {:.2})",
                    r.target.label,
                    r.target.measure.name(),
                    r.target.value,
                    r.twin,
                    r.normalised(),
                    r.sigma
                )
            })
            .collect(),
    );
    let mut fitted = toml_edit::Table::new();
    for f in &calibration.fitted {
        let mut entry = toml_edit::InlineTable::new();
        entry.insert("value", round6(f.value).into());
        entry.insert(
            "ci95",
            if f.ci95.is_finite() {
                round6(f.ci95).into()
            } else {
                "not determined".into()
            },
        );
        entry.insert("start", round6(f.start).into());
        entry.insert("at_bound", f.at_bound().into());
        fitted.insert(&f.key, toml_edit::Item::Value(entry.into()));
    }
    if !split.is_empty() {
        table["split"] = list(split.to_vec());
    }
    table.insert("fitted", toml_edit::Item::Table(fitted));
    doc.remove("calibration");
    doc.insert("calibration", toml_edit::Item::Table(table));
    Ok(doc.to_string())
}

const PRIMES: [u32; 8] = [2, 3, 5, 7, 11, 13, 17, 19];

/// The `n`th point of the van der Corput sequence in `base`, in (0, 1).
fn halton(n: usize, base: u32) -> f64 {
    let (mut n, base) = (n as u64, u64::from(base));
    let (mut value, mut scale) = (0.0, 1.0);
    while n > 0 {
        scale /= base as f64;
        value += scale * (n % base) as f64;
        n /= base;
    }
    value
}

fn round6(v: f64) -> f64 {
    if v == 0.0 || !v.is_finite() {
        return v;
    }
    let digits = 6 - v.abs().log10().ceil() as i32;
    let scale = 10f64.powi(digits.clamp(0, 12));
    (v * scale).round() / scale
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn set_value_keeps_comments_and_changes_only_the_key() {
        let text = "# head\n[drivetrain]\n# why\nefficiency = 0.25 # tail note\nratio = 60\n";
        let out = set_value(text, "drivetrain.efficiency", 0.3125).unwrap();
        assert!(
            out.contains("# why\nefficiency = 0.3125 # tail note\nratio = 60"),
            "{out}"
        );
        assert!(set_value(text, "drivetrain.nothing", 1.0).is_err());
    }

    #[test]
    fn measures_parse_as_claims_name_them() {
        assert_eq!(
            TargetMeasure::parse("free_fall_mean"),
            Some(TargetMeasure::FreeFallMean)
        );
        assert_eq!(
            TargetMeasure::parse("open_loop_mean@3.3"),
            Some(TargetMeasure::OpenLoopMean(3.3))
        );
        assert_eq!(TargetMeasure::parse("closed_loop_rms@30"), None);
    }
}
