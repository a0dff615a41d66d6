//! Every protocol varies from trial to trial on the twin, as on a robot
//! (issue 11): free fall (battery charge, the hand that lets go, the gyro)
//! and the tail step (battery, where the worm caught the tail at the reset)
//! have no friction draw, yet their trials must differ, or their standard
//! deviations and intervals mean nothing.

use rig_analysis::stats::describe;
use rig_analysis::trials::PaperTrials;
use rig_campaign::load_station;
use rig_campaign::plan::{ProtocolSpec, load_campaign};
use rig_campaign::simulate::{PlannedTrial, simulate_trials};
use std::path::Path;

fn spread_of(kind: &str, extra: Option<&str>) -> (f64, f64) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let campaign = load_campaign(&root.join("protocols/paper.toml")).unwrap();
    let station = load_station(&root.join("fixtures/stations/emulated.toml")).unwrap();
    let (position, battery) = campaign
        .protocols
        .iter()
        .enumerate()
        .find_map(|(i, p)| match &p.spec {
            ProtocolSpec::Battery(b) if b.kind.name() == kind => Some((i, b)),
            _ => None,
        })
        .unwrap();
    let planned: Vec<PlannedTrial> = battery
        .trials
        .iter()
        .take(6)
        .map(|t| PlannedTrial {
            gains: battery.gains,
            trial: t.clone(),
            protocol: position,
        })
        .collect();
    let results = simulate_trials(&station, &planned, campaign.seed, &PaperTrials).unwrap();
    let values: Vec<f64> = results
        .iter()
        .map(|r| {
            let r = r.as_ref().unwrap();
            match extra {
                None => r.value,
                Some(k) => r.extra.iter().find(|e| e.0 == k).unwrap().1,
            }
        })
        .collect();
    let d = describe(&values);
    (d.mean, d.sd)
}

#[test]
fn free_fall_trials_differ() {
    let (mean, sd) = spread_of("free-fall", None);
    assert!(sd > 0.001 * mean, "free fall {mean} °/s, sd {sd}");
}

#[test]
fn tail_step_trials_differ() {
    let (mean, sd) = spread_of("tail-step", None);
    assert!(sd > 0.0, "settling {mean} s, sd {sd}");
    let (mean, sd) = spread_of("tail-step", Some("steady_state_error_deg"));
    assert!(sd > 0.0, "steady-state error {mean}°, sd {sd}");
}
