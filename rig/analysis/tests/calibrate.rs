//! `rig calibrate` recovers known parameters (issue 11): a twin with every
//! declared unknown of the prior robot file moved to a known value runs the
//! free-fall and open-loop trials; the calibration, started from the prior
//! file and run with other seeds than the data, must put each true value
//! inside its interval. Two data seeds of four unknowns are eight claims:
//! each is judged at the family-wise 95 % level (Bonferroni, each interval
//! at 1 − 0.05/8), since eight 95 % intervals all hold only two times in
//! three. The twin runs in virtual time through the whole driver.

use rig_analysis::calibrate::{Problem, Target, TargetMeasure, calibrate, set_value};
use rig_analysis::stats::{describe, t_quantile};
use rig_analysis::trials::PaperTrials;
use rig_campaign::fixtures::parse_robot;
use rig_campaign::load_station;
use rig_campaign::plan::{ProtocolSpec, parse_campaign};
use rig_campaign::simulate::{PlannedTrial, simulate_trials};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

const CAMPAIGN: &str = r#"
name = "recovery"
seed = 1
[[protocol]]
kind = "free-fall"
trials = 8
[[protocol]]
kind = "open-loop-battery"
leg_hz = [0, 3.3, 10]
trials = 8
ttest = false
"#;

/// Interval claims the two tests make: four unknowns, two data seeds.
const CLAIMS: f64 = 8.0;

fn recovers(data_seed: u64) {
    let robot_path = root().join("fixtures/robots/taylroach-prior.toml");
    let prior = std::fs::read_to_string(&robot_path).unwrap();
    let start = parse_robot(&robot_path, &prior, None).unwrap();
    assert_eq!(start.unknowns.len(), 4, "every unknown of the prior file");
    // The truth: each unknown moved well away from where the fit starts,
    // near where the paper's own numbers put them; the running friction to
    // 0.55 of its start (0.7 left the start inside its family-wise interval
    // on seed 11, where the test would prove nothing).
    let truth_values: Vec<f64> = start
        .unknowns
        .iter()
        .map(|u| {
            u.value
                * match u.key.as_str() {
                    "drivetrain.efficiency" => 0.75,
                    "twin.ground.decay_hz" => 0.65,
                    "twin.ground.mu_running" => 0.55,
                    _ => 1.3,
                }
        })
        .collect();
    let mut truth = prior.clone();
    for (u, v) in start.unknowns.iter().zip(&truth_values) {
        truth = set_value(&truth, &u.key, *v).unwrap();
    }
    let campaign = parse_campaign(Path::new("recovery.toml"), CAMPAIGN).unwrap();
    let station = load_station(&root().join("fixtures/stations/emulated.toml")).unwrap();
    let mut truth_station = station.clone();
    truth_station.robot.as_mut().unwrap().robot = parse_robot(&robot_path, &truth, None).unwrap();

    // The data: every trial of the campaign on the true twin.
    let mut planned = Vec::new();
    for (position, p) in campaign.protocols.iter().enumerate() {
        let ProtocolSpec::Battery(b) = &p.spec else {
            continue;
        };
        for t in &b.trials {
            planned.push(PlannedTrial {
                gains: b.gains,
                trial: t.clone(),
                protocol: position,
            });
        }
    }
    let results = simulate_trials(&truth_station, &planned, data_seed, &PaperTrials).unwrap();
    let measures = [
        TargetMeasure::FreeFallMean,
        TargetMeasure::OpenLoopMean(0.0),
        TargetMeasure::OpenLoopMean(3.3),
        TargetMeasure::OpenLoopMean(10.0),
    ];
    let targets: Vec<Target> = measures
        .iter()
        .map(|m| {
            let values: Vec<f64> = planned
                .iter()
                .zip(&results)
                .filter(|(p, _)| match m {
                    TargetMeasure::FreeFallMean => p.trial.condition.leg_hz.is_none(),
                    TargetMeasure::OpenLoopMean(hz) => p.trial.condition.leg_hz == Some(*hz),
                })
                .map(|(_, r)| r.as_ref().unwrap().value)
                .collect();
            let d = describe(&values);
            Target {
                label: m.name(),
                measure: *m,
                value: d.mean,
                se: Some(d.se),
                n: d.n,
            }
        })
        .collect();

    let problem = Problem {
        robot_path: &robot_path,
        robot_text: &prior,
        station: &station,
        campaign: &campaign,
        targets,
        trials: 8,
        seed: data_seed + 1000,
        max_iterations: 12,
        starts: 0,
        progress: None,
    };
    let fit = calibrate(&problem).unwrap();
    // The fit's 95 % half-widths are t(0.975, n − 1) standard errors, n the
    // trials of a target; the family's are t(1 − 0.025/8, n − 1).
    let df = (problem.trials - 1) as f64;
    let family = t_quantile(1.0 - 0.025 / CLAIMS, df) / t_quantile(0.975, df);
    for (f, truth) in fit.fitted.iter().zip(&truth_values) {
        let half_width = f.ci95 * family;
        assert!(
            (f.value - truth).abs() <= half_width,
            "seed {data_seed}: {} fitted {} ± {half_width} (family-wise 95 %) does not hold the true {truth} (started at {})",
            f.key,
            f.value,
            f.start
        );
        assert!(
            (f.start - truth).abs() > half_width,
            "seed {data_seed}: {} started inside its own interval: the test would prove nothing",
            f.key
        );
    }
}

#[test]
fn calibration_recovers_known_parameters_from_seed_11() {
    recovers(11);
}

#[test]
fn calibration_recovers_known_parameters_from_seed_12() {
    recovers(12);
}
