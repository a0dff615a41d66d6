//! A campaign's limits judged on its journal, and the exit status that
//! follows, in one place for `rig run` and the daemon: 0 when every limit
//! holds, 1 when the campaign ran but something fell outside a limit (the
//! errors that give 2 never reach here).

use crate::plan::{Campaign, ProtocolSpec};
use crate::record::Journal;

/// A limit a run fell outside.
#[derive(Debug, Clone, PartialEq)]
pub struct Breach {
    /// The protocol.
    pub protocol: String,
    /// The condition, in words (`60°`).
    pub condition: String,
    /// What was measured against what was allowed.
    pub message: String,
}

impl std::fmt::Display for Breach {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} at {}: {}",
            self.protocol, self.condition, self.message
        )
    }
}

/// Every limit of `campaign` that the trials in `journal` fall outside.
/// A closed-loop battery's `max_rms_error_deg` applies to each commanded
/// angle: the root mean square of its trials' heading errors.
pub fn breaches(campaign: &Campaign, journal: &Journal) -> Vec<Breach> {
    let trials = journal.trials();
    let mut out = Vec::new();
    for protocol in &campaign.protocols {
        let ProtocolSpec::Battery(battery) = &protocol.spec else {
            continue;
        };
        let Some(limit) = battery.max_rms_error_deg else {
            continue;
        };
        let mut commands: Vec<f64> = Vec::new();
        for t in trials.iter().filter(|t| t.protocol == protocol.name) {
            let c = t.command_deg.unwrap_or(f64::NAN);
            if !commands.iter().any(|x| x.total_cmp(&c).is_eq()) {
                commands.push(c);
            }
        }
        for command in commands {
            let errors: Vec<f64> = trials
                .iter()
                .filter(|t| {
                    t.protocol == protocol.name
                        && t.command_deg
                            .unwrap_or(f64::NAN)
                            .total_cmp(&command)
                            .is_eq()
                })
                .map(|t| t.result.unwrap_or(f64::NAN))
                .collect();
            let rms = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
            // A trial without a number is outside any limit: a NaN RMS is
            // caught here, not let through.
            if rms.is_nan() || rms > limit {
                out.push(Breach {
                    protocol: protocol.name.clone(),
                    condition: format!("{command}°"),
                    message: format!(
                        "RMS heading error {rms:.2}° over the limit of {limit}° ({} trials)",
                        errors.len()
                    ),
                });
            }
        }
    }
    out
}
