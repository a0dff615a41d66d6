//! Robot trials on an emulated station with no run directory: the twin runs
//! each trial through the same driver, radio bytes and firmware as `rig run`,
//! in virtual time, and only the evaluated results come back. Calibration
//! (`rig-analysis`'s `calibrate`) runs the twin this way many times over.

use crate::protocols::{Evaluator, Gains, RobotTrial, TrialResult};
use crate::runner::RunError;
use crate::station::Station;
use crate::trials::{Bench, robot_trial, trial_seed};

/// One trial to simulate: the protocol's gains, the trial, and where it sits
/// in its campaign (for its seed).
#[derive(Debug, Clone)]
pub struct PlannedTrial {
    /// Gains the protocol sets.
    pub gains: Gains,
    /// The trial.
    pub trial: RobotTrial,
    /// The protocol's position in its campaign.
    pub protocol: usize,
}

/// Run `trials` on the emulated `station` with campaign seed `seed`, each
/// evaluated by `evaluator`; results in the order given. A station with a
/// real robot is refused: calibration never drives hardware.
pub fn simulate_trials(
    station: &Station,
    trials: &[PlannedTrial],
    seed: u64,
    evaluator: &dyn Evaluator,
) -> Result<Vec<Result<TrialResult, String>>, RunError> {
    if !station.virtual_time() {
        return Err(RunError::Station(format!(
            "station {} ({}) is not all emulated in virtual time: trials are only simulated on the twin",
            station.name,
            station.source.display()
        )));
    }
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .start_paused(true)
        .build()
        .map_err(|e| RunError::Station(format!("starting the async runtime: {e}")))?;
    runtime.block_on(async {
        let mut bench = Bench::new(station);
        let role = station
            .robot
            .as_ref()
            .ok_or_else(|| RunError::Station(format!("station {} has no [robot]", station.name)))?;
        let mut results = Vec::with_capacity(trials.len());
        for planned in trials {
            let seed = trial_seed(seed, planned.protocol, planned.trial.index);
            let mut robot = bench.robot(seed, 1).await?;
            let mut hands = bench.hands(&robot);
            let mut no_progress = |_| {};
            let outcome = robot_trial(
                &mut robot.robot,
                &mut hands,
                &planned.gains,
                &planned.trial,
                &mut no_progress,
            )
            .await;
            results.push(match outcome {
                Ok(samples) => {
                    evaluator.evaluate(&planned.trial, &role.layout, &samples, &role.robot.params)
                }
                Err(e) => Err(e.to_string()),
            });
        }
        Ok(results)
    })
}
