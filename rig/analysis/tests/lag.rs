//! The motor-lag estimate against the twin's truth (issue 16, item 4): a
//! free-fall battery of 10 flicks per seed, on twins whose command lag is
//! 5 ms (IV-A's) and 12 ms; the 95 % interval of the mean estimate must
//! contain the true lag in at least 9 of 10 seeds at each. With a correct
//! interval the chance of 2 or more misses in 10 is 8.6 %; an estimator off
//! by a sample period, or an interval too narrow, misses far more often.

use rig_analysis::stats::mean_interval;
use rig_analysis::trials::PaperTrials;
use rig_campaign::load_station;
use rig_campaign::plan::{ProtocolSpec, parse_campaign};
use rig_campaign::simulate::{PlannedTrial, simulate_trials};
use std::path::Path;

const CAMPAIGN: &str = r#"
name = "lag"
seed = 1
[[protocol]]
kind = "free-fall"
trials = 10
"#;

fn coverage(lag_s: f64) -> (usize, Vec<(f64, f64, f64)>) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut station = load_station(&root.join("fixtures/stations/emulated.toml")).unwrap();
    station.robot.as_mut().unwrap().robot.twin.command_lag_s = lag_s;
    let campaign = parse_campaign(Path::new("lag.toml"), CAMPAIGN).unwrap();
    let ProtocolSpec::Battery(b) = &campaign.protocols[0].spec else {
        panic!("a battery");
    };
    let planned: Vec<PlannedTrial> = b
        .trials
        .iter()
        .map(|t| PlannedTrial {
            gains: b.gains,
            trial: t.clone(),
            protocol: 0,
        })
        .collect();
    let mut covered = 0;
    let mut intervals = Vec::new();
    for seed in 0..10 {
        let results = simulate_trials(&station, &planned, 100 + seed, &PaperTrials).unwrap();
        let lags: Vec<f64> = results
            .iter()
            .map(|r| {
                r.as_ref()
                    .unwrap()
                    .extra
                    .iter()
                    .find(|e| e.0 == "lag_ms")
                    .unwrap()
                    .1
            })
            .collect();
        let i = mean_interval(&lags).unwrap();
        let truth = lag_s * 1e3;
        covered += usize::from(i.low <= truth && truth <= i.high);
        intervals.push((i.value, i.low, i.high));
    }
    (covered, intervals)
}

#[test]
fn the_lag_interval_holds_the_twins_lag_at_5_and_12_ms() {
    for lag in [0.005, 0.012] {
        let (covered, intervals) = coverage(lag);
        println!(
            "true lag {} ms: {covered} of 10 seeds covered; {intervals:.2?}",
            lag * 1e3
        );
        assert!(
            covered >= 9,
            "true lag {} ms: {covered} of 10: {intervals:.2?}",
            lag * 1e3
        );
    }
}
