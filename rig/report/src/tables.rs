//! The columns of every data table a report writes (`tables/*.csv`, a
//! sweep's `torque-speed.csv`), named in snake_case with their unit last,
//! and the run's data dictionary (`data-dictionary.csv`: file, column, unit,
//! meaning) over those and the run's own data files. Numbers in these files
//! are at full precision; significance is a column of its own, never text
//! glued to a p-value.

use rig_campaign::record::Journal;
use rig_campaign::results::{RESULTS_COLUMNS, column_name, extra_columns, extra_meaning};
use rig_wire::Layout;

/// A column: name, unit ("" for counts, names and flags), meaning.
pub(crate) type Column = (&'static str, &'static str, &'static str);

pub(crate) const SLOPE_FRICTION: &[Column] = &[
    ("leg_hz", "Hz", "leg frequency"),
    ("n", "", "bisections at this frequency"),
    (
        "mu_mean",
        "dimensionless",
        "mean friction coefficient, mu = tan(slope angle)",
    ),
    ("mu_sd", "dimensionless", "sample standard deviation of mu"),
    (
        "slope_angle_deg",
        "deg",
        "the slope angle of the mean mu, atan(mu_mean)",
    ),
];

pub(crate) const OPEN_LOOP: &[Column] = &[
    ("leg_hz", "Hz", "leg frequency"),
    ("n", "", "trials"),
    (
        "yaw_rate_mean_deg_s",
        "deg/s",
        "mean body yaw rate over the flick",
    ),
    ("yaw_rate_sd_deg_s", "deg/s", "sample standard deviation"),
    ("yaw_rate_se_deg_s", "deg/s", "standard error of the mean"),
    (
        "yaw_rate_ci95_half_deg_s",
        "deg/s",
        "half-width of the mean's 95 % Student-t interval",
    ),
    (
        "model_yaw_rate_deg_s",
        "deg/s",
        "the model's prediction at this frequency's measured mean mu; empty without one",
    ),
    (
        "model_error_pct",
        "%",
        "(model - measured) / measured x 100",
    ),
];

pub(crate) const TTEST: &[Column] = &[
    ("leg_hz_a", "Hz", "the first leg frequency of the pair"),
    ("leg_hz_b", "Hz", "the second leg frequency of the pair"),
    (
        "p_value",
        "dimensionless",
        "two-sided p-value of Student's two-sample t-test (pooled variance)",
    ),
    (
        "p_holm",
        "dimensionless",
        "the p-value after Holm's correction over all pairs",
    ),
    ("significant_p05", "", "true when p_value < 0.05"),
    ("significant_holm_p05", "", "true when p_holm < 0.05"),
];

pub(crate) const LIMITS: &[Column] = &[
    (
        "protocol",
        "",
        "the protocol the limit is on; empty for a claims limit",
    ),
    (
        "condition",
        "",
        "the condition checked, in words, or the claim's id",
    ),
    (
        "limit",
        "",
        "the limit as the campaign states it (rms <= 5)",
    ),
    (
        "value",
        "unit",
        "the measured statistic (the mean, for an interval); empty when none could be worked out",
    ),
    (
        "interval_low",
        "unit",
        "the 95 % interval's low end, for an interval or a fitted value",
    ),
    ("interval_high", "unit", "its high end"),
    ("unit", "", "the unit of value and the interval"),
    ("passed", "", "true when the run held the limit"),
    ("why", "", "the campaign's reason for the limit"),
    ("message", "", "what was measured against what was allowed"),
];

pub(crate) const TABLE1: &[Column] = &[
    ("command_deg", "deg", "commanded turn"),
    ("n", "", "trials"),
    ("rms_error_deg", "deg", "root mean square heading error"),
    (
        "mean_error_deg",
        "deg",
        "mean heading error (negative: short of the command)",
    ),
    (
        "sd_error_deg",
        "deg",
        "sample standard deviation of the heading error",
    ),
    (
        "stop_hits",
        "",
        "trials whose tail reached its mechanical stop",
    ),
    (
        "paper_rms_error_deg",
        "deg",
        "Table I of the paper, from the run's claims",
    ),
];

pub(crate) const PAPER_COMPARISON: &[Column] = &[
    (
        "claim_id",
        "",
        "the claim's id in the claims file (claims.toml)",
    ),
    ("source", "", "where the paper gives it"),
    (
        "role",
        "",
        "prediction or calibration (a number the twin was fitted or set on, never counted)",
    ),
    (
        "kind",
        "",
        "measured (on the robot) or model (the paper's model)",
    ),
    (
        "rule",
        "",
        "how the claim is judged: value, upper_bound, lower_bound",
    ),
    ("unit", "", "the unit of paper_value, run_value and the gap"),
    ("paper_value", "see unit", "the paper's number"),
    (
        "margin",
        "see unit",
        "the paper's printing precision, by which the interval is widened",
    ),
    (
        "run_value",
        "see unit",
        "this run's number; empty when not measured",
    ),
    (
        "run_low_95",
        "see unit",
        "low end of the run's 95 % interval",
    ),
    (
        "run_high_95",
        "see unit",
        "high end of the run's 95 % interval",
    ),
    ("gap", "see unit", "run_value - paper_value"),
    (
        "gap_low_95",
        "see unit",
        "low end of the gap's 95 % interval",
    ),
    (
        "gap_high_95",
        "see unit",
        "high end of the gap's 95 % interval",
    ),
    ("verdict", "", "consistent, inconsistent or not_measured"),
    ("reason", "", "why, in words"),
];

pub(crate) const TORQUE_SPEED: &[Column] = &[
    ("point", "", "sweep point, from 0"),
    ("mode", "", "speed or torque: what the controller held"),
    (
        "speed_rpm",
        "rpm",
        "mean shaft speed of the point's readings",
    ),
    ("torque_mn_m", "mN·m", "mean shaft torque"),
    (
        "torque_sd_mn_m",
        "mN·m",
        "sample standard deviation of the torque",
    ),
    ("readings", "", "readings averaged"),
    (
        "fitted_torque_mn_m",
        "mN·m",
        "the fitted piecewise-linear curve at speed_rpm",
    ),
    ("residual_mn_m", "mN·m", "torque_mn_m - fitted_torque_mn_m"),
];

const DYNO_READINGS: &[Column] = &[
    ("point", "", "sweep point, from 0"),
    ("mode", "", "speed or torque: what the controller held"),
    ("setpoint", "see setpoint_unit", "the point's set point"),
    (
        "setpoint_unit",
        "",
        "rpm in speed mode, the sweep's torque unit in torque mode",
    ),
    ("reading", "", "reading number at the point, from 0"),
    ("time_s", "s", "time since the sweep began"),
    ("speed_rpm", "rpm", "shaft speed"),
    ("torque_n_m", "N·m", "shaft torque"),
    (
        "torque_<unit>",
        "the sweep's torque unit",
        "the same torque in the unit the campaign's torque_unit names",
    ),
    (
        "direction",
        "",
        "Clockwise, CounterClockwise or Alarm, as the controller reported",
    ),
    ("ramp_rate_rpm_s", "rpm/s", "the sweep's speed ramp rate"),
];

/// `data-dictionary.csv`: every column of every data file of the run.
pub(crate) fn dictionary(journal: &Journal, layout: Option<&Layout>) -> String {
    let mut rows: Vec<Vec<String>> = Vec::new();
    fn add(rows: &mut Vec<Vec<String>>, file: &str, columns: &[Column]) {
        for c in columns {
            rows.push(vec![file.into(), c.0.into(), c.1.into(), c.2.into()]);
        }
    }
    add(&mut rows, "results.csv", RESULTS_COLUMNS);
    let trials = journal.trials();
    for extra in extra_columns(&trials) {
        let unit = extra.rsplit('_').next().unwrap_or("");
        rows.push(vec![
            "results.csv".into(),
            extra.clone(),
            unit.into(),
            extra_meaning(&extra).into(),
        ]);
    }
    if let Some(layout) = layout {
        for f in &layout.fields {
            rows.push(vec![
                "<protocol>/trial-NNNN.csv".into(),
                column_name(&f.name, &f.unit),
                f.unit.clone(),
                format!(
                    "telemetry field {} of layout {}{}",
                    f.name,
                    layout.name,
                    if f.note.is_empty() {
                        String::new()
                    } else {
                        format!(": {}", f.note)
                    }
                ),
            ]);
        }
    }
    if !journal.sweeps_done().is_empty() {
        add(&mut rows, "<sweep>/dyno-readings.csv", DYNO_READINGS);
        add(&mut rows, "<sweep>/torque-speed.csv", TORQUE_SPEED);
    }
    add(&mut rows, "tables/paper-comparison.csv", PAPER_COMPARISON);
    add(&mut rows, "tables/slope-friction.csv", SLOPE_FRICTION);
    add(&mut rows, "tables/open-loop.csv", OPEN_LOOP);
    add(&mut rows, "tables/ttest.csv", TTEST);
    add(&mut rows, "tables/table1.csv", TABLE1);
    if !journal.limit_checks().is_empty() {
        add(&mut rows, "tables/limits.csv", LIMITS);
    }
    let head: Vec<String> = ["file", "column", "unit", "meaning"]
        .map(String::from)
        .to_vec();
    crate::doc::csv(&head, &rows)
}
