//! The run's tidy data files, from the journal: `results.csv` (one row per
//! trial) and the naming rule every data file's columns follow (snake_case,
//! the unit last: `yaw_rate_deg_s`), with the data dictionary entries that
//! say what each column holds. Numbers are written at full precision (the
//! shortest text that reads back as the same `f64`).

use crate::plan::Campaign;
use crate::record::{Journal, TrialDone};
use std::collections::BTreeSet;

/// A unit as a column-name suffix: `deg/s` → `deg_s`, `%` → `pct`,
/// `N·m` → `n_m`, `mN·m` → `mn_m`.
pub fn unit_suffix(unit: &str) -> String {
    let unit = unit.replace('%', "pct").replace('°', "deg");
    let mut out = String::new();
    for c in unit.chars() {
        if c.is_ascii_alphanumeric() {
            out.push(c.to_ascii_lowercase());
        } else if !out.ends_with('_') && !out.is_empty() {
            out.push('_');
        }
    }
    out.trim_end_matches('_').to_string()
}

/// A field name (`yawRate`, `tail angle`) and unit as a column name:
/// `yaw_rate_deg_s`.
pub fn column_name(name: &str, unit: &str) -> String {
    let mut out = String::new();
    let mut prev_lower = false;
    for c in name.chars() {
        if c.is_ascii_uppercase() {
            if prev_lower {
                out.push('_');
            }
            out.push(c.to_ascii_lowercase());
            prev_lower = false;
        } else if c.is_ascii_alphanumeric() {
            out.push(c);
            prev_lower = c.is_ascii_lowercase() || c.is_ascii_digit();
        } else {
            if !out.ends_with('_') && !out.is_empty() {
                out.push('_');
            }
            prev_lower = false;
        }
    }
    let suffix = unit_suffix(unit);
    let out = out.trim_end_matches('_').to_string();
    if suffix.is_empty() || out.ends_with(&format!("_{suffix}")) {
        out
    } else {
        format!("{out}_{suffix}")
    }
}

/// The fixed columns of `results.csv`: (name, unit, meaning).
pub const RESULTS_COLUMNS: &[(&str, &str, &str)] = &[
    ("protocol", "", "the protocol's name in the campaign"),
    (
        "kind",
        "",
        "the protocol's kind: free-fall, tail-step, open-loop-battery, closed-loop-battery, slope-friction, turn-path",
    ),
    ("trial", "", "the trial's index in its protocol, from 0"),
    (
        "leg_hz",
        "Hz",
        "leg frequency set, where the protocol sets one",
    ),
    (
        "command_deg",
        "deg",
        "commanded turn, where the protocol sets one",
    ),
    ("repeat", "", "repeat number within its condition, from 0"),
    (
        "result",
        "see unit",
        "the trial's headline number: yaw rate (free fall, open loop), heading error (closed loop), 5 % settling time (tail step), friction coefficient mu = tan(slope angle) (slope friction); empty when the telemetry gave none",
    ),
    ("unit", "", "the unit of result"),
    (
        "hit_stop",
        "",
        "true when the tail reached its mechanical stop during the turn; empty where not measured",
    ),
    (
        "seed",
        "",
        "the trial's own seed (mixed from the run's seed, the protocol's position and the trial's index)",
    ),
];

/// What the extra columns of `results.csv` mean, by name.
pub fn extra_meaning(name: &str) -> &'static str {
    match name {
        "angle_deg" => "the slope angle the bisection ended at (mu = tan of it)",
        "reach_time_s" => "time from the command until the heading first reached it",
        "half_time_s" => "time from the command until the heading reached half of it",
        "peak_time_s" => "time from the command until the heading's peak",
        "done_time_s" => {
            "time from the command until the heading was back inside the deadband after its peak (the overshoot corrected)"
        }
        "turned_deg" => "the heading change the turn made",
        "lag_ms" => {
            "delay from the tail command (the middle of its sample interval) to torque, fitted to the free-fall yaw rate's rise"
        }
        "lag_low_ms" => {
            "the least the lag can be: torque less the latest the command can have started"
        }
        "lag_high_ms" => {
            "the most the lag can be: torque less the earliest the command can have started"
        }
        "method" => "how a turn-path trial turned: legs, tail-open-loop or tail-closed-loop",
        "turn_deg" => {
            "the heading change from before the turn to the end of the run after it (turn path)"
        }
        "heading_error_deg" => "the turn less its target (turn path)",
        "radius_cm" => "radius of the circle fitted to the path over 10-90 % of the turn",
        "radius_body_lengths" => "that radius in body lengths",
        "speed_before_m_s" => "path speed over the 0.2 s before the turn command",
        "speed_during_m_s" => "path speed over 10-90 % of the turn",
        "speed_after_m_s" => "path speed over the last 0.2 s of the run after the turn",
        "slowdown_pct" => "how much slower the turn ran than before it, % of the speed before",
        "path_length_m" => "length of the tracked path over the whole trial",
        "body_lengths_per_s" => "speed before the turn in body lengths per second",
        "turn_start_s" => "time from the turn command until the heading reached 10 % of the turn",
        "command_s" => "when the turn was commanded, on the track's clock (from its sync mark)",
        "steady_state_error_deg" => "the tail's distance from its set point once settled",
        _ => "a number the trial's evaluation gave, its unit last in its name",
    }
}

/// The numbers a protocol kind's trials give beside their result (a
/// trial's `extra`, columns of results.csv), by the protocol's kind.
/// rig-analysis works most of them out; `tests/limits.rs` checks that every
/// one a run gives is listed here, so a limit's `field` is checked when the
/// campaign is read, not after the run.
pub fn extra_fields(kind: &str) -> &'static [&'static str] {
    match kind {
        "free-fall" => &[
            "turned_deg",
            "actuation_start_s",
            "lag_ms",
            "lag_low_ms",
            "lag_high_ms",
        ],
        "open-loop-battery" => &["turned_deg", "actuation_start_s"],
        "closed-loop-battery" => &[
            "turned_deg",
            "lowest_tail_deg",
            "reach_time_s",
            "half_time_s",
            "peak_time_s",
            "done_time_s",
        ],
        "tail-step" => &["steady_state_error_deg"],
        "slope-friction" => &["angle_deg"],
        "turn-path" => &[
            "turn_deg",
            "heading_error_deg",
            "speed_before_m_s",
            "speed_during_m_s",
            "speed_after_m_s",
            "slowdown_pct",
            "path_length_m",
            "body_lengths_per_s",
            "turn_start_s",
            "command_s",
            "radius_cm",
            "radius_body_lengths",
        ],
        _ => &[],
    }
}

/// The extra columns the journal's trials carry, sorted.
pub fn extra_columns(trials: &[&TrialDone]) -> Vec<String> {
    let names: BTreeSet<&String> = trials.iter().flat_map(|t| t.extra.keys()).collect();
    names.into_iter().cloned().collect()
}

fn number(v: Option<f64>) -> String {
    v.map_or(String::new(), |v| v.to_string())
}

/// `results.csv`: one row per trial, from the journal, in campaign order.
pub fn results_csv(campaign: &Campaign, journal: &Journal) -> Vec<u8> {
    let trials = journal.trials();
    let extras = extra_columns(&trials);
    // Only a run with turn-path trials has a method column, so every other
    // run's file stays as it was.
    let methods = trials.iter().any(|t| t.method.is_some());
    let mut w = csv::Writer::from_writer(Vec::new());
    let header: Vec<&str> = RESULTS_COLUMNS
        .iter()
        .map(|c| c.0)
        .chain(methods.then_some("method"))
        .chain(extras.iter().map(String::as_str))
        .collect();
    let _ = w.write_record(&header);
    for protocol in &campaign.protocols {
        let mut rows: Vec<&&TrialDone> = trials
            .iter()
            .filter(|t| t.protocol == protocol.name)
            .collect();
        rows.sort_by_key(|t| t.trial);
        for t in rows {
            let mut record = vec![
                t.protocol.clone(),
                t.kind.clone(),
                t.trial.to_string(),
                number(t.leg_hz),
                number(t.command_deg),
                t.repeat.map_or(String::new(), |r| r.to_string()),
                number(t.result),
                t.unit.clone(),
                t.hit_stop.map_or(String::new(), |h| h.to_string()),
                t.seed.to_string(),
            ];
            if methods {
                record.push(t.method.clone().unwrap_or_default());
            }
            record.extend(extras.iter().map(|k| number(t.extra.get(k).copied())));
            let _ = w.write_record(&record);
        }
    }
    w.into_inner().unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_are_snake_case_with_the_unit_last() {
        assert_eq!(column_name("yawRate", "deg/s"), "yaw_rate_deg_s");
        assert_eq!(column_name("timestamp", "s"), "timestamp_s");
        assert_eq!(column_name("sampleIndex", ""), "sample_index");
        assert_eq!(column_name("duty", "%"), "duty_pct");
        assert_eq!(column_name("torque", "mN·m"), "torque_mn_m");
        assert_eq!(column_name("BEMF", "V"), "bemf_v");
        assert_eq!(unit_suffix("oz·in"), "oz_in");
    }
}
