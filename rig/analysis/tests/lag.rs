//! The motor-lag estimate against the twin's truth (issue 16, item 4): a
//! free-fall battery of 10 flicks per seed, on twins whose command lag is
//! 5 ms (IV-A's) and 12 ms; the battery's bounds (`lag::battery_lag`) must
//! contain the true lag in at least 9 of 10 seeds at each. (The first
//! estimate, the mean of the per-flick lags from the middle of each
//! command's sample interval with its t interval, said 2.0 ± 0.1 ms for a
//! 5 ms lag in every seed: the twin's link puts the command at the same
//! phase of the sampling every time, so the middle was always 2.8 ms late.)

use rig_analysis::lag::battery_lag;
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
        // A flick whose rate does not rise as the model's (its best lag at
        // the end of the search) gives no bounds, and is left out.
        let bounds: Vec<(f64, f64)> = results
            .iter()
            .filter_map(|r| {
                let extra = &r.as_ref().unwrap().extra;
                let get = |k: &str| Some(extra.iter().find(|e| e.0 == k)?.1 * 1e-3);
                Some((get("lag_low_ms")?, get("lag_high_ms")?))
            })
            .collect();
        assert!(
            bounds.len() >= 8,
            "seed {seed}: {} of 10 flicks gave a lag",
            bounds.len()
        );
        let (mid, low, high) = battery_lag(&bounds).unwrap();
        covered += usize::from(low <= lag_s && lag_s <= high);
        intervals.push((mid * 1e3, low * 1e3, high * 1e3));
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
