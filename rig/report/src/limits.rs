//! The judge of a campaign's acceptance limits (`rig_campaign::limits`):
//! each limit checked on each condition it names, with the statistics the
//! report prints (rig-analysis's mean, sd, RMS and Student-t interval, the
//! dyno sweep's fitted curve) and, for limits on claims, the report's own
//! verdicts. The runner calls it after the last protocol and journals what
//! it returns, for `rig run` and the daemon alike.

use crate::lab::Lab;
use crate::paper::{Claim, Kind, Role, Verdict};
use rig_analysis::motor_fit::{MotorFit, fit_motor};
use rig_analysis::stats::{describe, mean_interval, rms};
use rig_campaign::limits::{
    ClaimLimit, ClaimSet, Judge, Limit, PlannedCondition, Statistic, condition_words,
    planned_conditions,
};
use rig_campaign::plan::{Campaign, Protocol};
use rig_campaign::record::{Journal, LimitChecked, TrialDone};
use std::path::Path;

const RPM: f64 = 2.0 * std::f64::consts::PI / 60.0;

/// Checks limits on a run the way its report reads it.
#[derive(Debug, Default)]
pub struct LabJudge;

impl Judge for LabJudge {
    fn refuse(&self, campaign: &Campaign) -> Result<(), String> {
        let claims = crate::paper::parse_claims(crate::paper::PAPER).map_err(|e| e.to_string())?;
        for limit in &campaign.claim_limits {
            if let ClaimSet::Ids(ids) = &limit.claims {
                for id in ids {
                    if !claims.iter().any(|c| &c.id == id) {
                        let mut known: Vec<&str> = claims.iter().map(|c| c.id.as_str()).collect();
                        known.sort_unstable();
                        return Err(format!(
                            "{}:{}: limit claims {:?}: no such claim in the paper's claims; they are {}",
                            campaign.source.display(),
                            limit.at,
                            rig_campaign::plan::shown(id),
                            known.join(", ")
                        ));
                    }
                }
            }
        }
        Ok(())
    }

    fn check(&self, dir: &Path, campaign: &Campaign, journal: &Journal) -> Vec<LimitChecked> {
        let mut out = Vec::new();
        for protocol in &campaign.protocols {
            for limit in &protocol.limits {
                if protocol.spec.kind() == "dyno-sweep" {
                    out.push(check_sweep(dir, protocol, limit));
                } else {
                    out.extend(check_trials(journal, protocol, limit));
                }
            }
        }
        if !campaign.claim_limits.is_empty() {
            out.extend(check_claims(dir, journal, &campaign.claim_limits));
        }
        out
    }
}

/// A condition in words: `10 Hz, 60°, legs`, or `every trial`.
fn same(a: Option<f64>, b: Option<f64>) -> bool {
    match (a, b) {
        (Some(a), Some(b)) => (a - b).abs() < 1e-9,
        (None, None) => true,
        _ => false,
    }
}

/// A number as checks print it: whole numbers (counts) as they are, the
/// rest to four significant digits.
pub fn four_digits(v: f64) -> String {
    if !v.is_finite() || (v.fract() == 0.0 && v.abs() < 1e6) {
        return format!("{v}");
    }
    let digits = (3 - v.abs().log10().floor() as i32).clamp(0, 9) as usize;
    format!("{v:.digits$}")
}

/// A check's measured value (or interval) with its unit, as the summary
/// and the report show it: `4.917 deg`, `431.2 to 462.9 deg/s`, `–`.
pub fn measured(c: &LimitChecked) -> String {
    let shown = match (c.value, c.interval) {
        (_, Some([lo, hi])) => format!("{} to {}", four_digits(lo), four_digits(hi)),
        (Some(v), None) => four_digits(v),
        (None, None) => return "–".into(),
    };
    match c.unit.as_str() {
        "" | "dimensionless" => shown,
        unit => format!("{shown} {unit}"),
    }
}

fn with_unit(v: f64, unit: &str) -> String {
    match unit {
        "" | "dimensionless" => four_digits(v),
        u => format!("{} {u}", four_digits(v)),
    }
}

/// What the bounds allow, in words, after whether the run holds them:
/// `within the limit: at most 5 deg`.
fn allowed(limit: &Limit, unit: &str, passed: bool) -> String {
    let b = |v: f64| match unit {
        "" | "dimensionless" => format!("{v}"),
        u => format!("{v} {u}"),
    };
    let mut parts = Vec::new();
    match (limit.min, limit.max) {
        (Some(lo), Some(hi)) => parts.push(format!("from {} to {}", b(lo), b(hi))),
        (Some(lo), None) => parts.push(format!("at least {}", b(lo))),
        (None, Some(hi)) => parts.push(format!("at most {}", b(hi))),
        (None, None) => {}
    }
    if let Some(c) = limit.contains {
        parts.push(format!("containing {}", b(c)));
    }
    format!(
        "{} the limit: {}",
        if passed { "within" } else { "outside" },
        parts.join(" and ")
    )
}

fn checked(
    protocol: &str,
    condition: String,
    limit: &Limit,
    unit: &str,
    (value, interval): (Option<f64>, Option<[f64; 2]>),
    passed: bool,
    message: String,
) -> LimitChecked {
    LimitChecked {
        protocol: Some(protocol.to_string()),
        condition,
        limit: limit.describe(),
        value,
        interval,
        unit: unit.to_string(),
        passed,
        message,
        why: limit.why.clone(),
    }
}

/// One check per condition the limit names, on the protocol's trials.
fn check_trials(journal: &Journal, protocol: &Protocol, limit: &Limit) -> Vec<LimitChecked> {
    let trials: Vec<&TrialDone> = journal
        .trials()
        .into_iter()
        .filter(|t| t.protocol == protocol.name)
        .collect();
    let mut out = Vec::new();
    for PlannedCondition {
        leg_hz,
        command_deg,
        method,
        trials: planned,
    } in planned_conditions(&protocol.spec)
    {
        if !limit.only.takes(leg_hz, command_deg, method.as_deref()) {
            continue;
        }
        let here: Vec<&TrialDone> = trials
            .iter()
            .copied()
            .filter(|t| {
                same(t.leg_hz, leg_hz)
                    && same(t.command_deg, command_deg)
                    && t.method.as_deref() == method.as_deref()
            })
            .collect();
        let condition = condition_words(leg_hz, command_deg, method.as_deref());
        let unit = match &limit.field {
            Some(_) => String::new(),
            None => here.first().map(|t| t.unit.clone()).unwrap_or_default(),
        };
        let values: Vec<f64> = here
            .iter()
            .filter_map(|t| match &limit.field {
                Some(f) => t.extra.get(f).copied(),
                None => t.result,
            })
            .filter(|v| v.is_finite())
            .collect();
        let what = match &limit.field {
            Some(f) => format!("{} of {f}", limit.statistic.name()),
            None => limit.statistic.name().to_string(),
        };
        let n = values.len();
        let of_n = format!("{n} of {planned} planned trials");
        let single = |value: f64, unit: &str| {
            let passed = limit.holds(value);
            let message = format!(
                "{what} {} ({of_n}), {}",
                with_unit(value, unit),
                allowed(limit, unit, passed)
            );
            checked(
                &protocol.name,
                condition.clone(),
                limit,
                unit,
                (Some(value), None),
                passed,
                message,
            )
        };
        let check = match limit.statistic {
            Statistic::Trials => single(n as f64, ""),
            Statistic::Complete => single(n as f64 / planned.max(1) as f64, ""),
            Statistic::StopHits => {
                let measured: Vec<bool> = here.iter().filter_map(|t| t.hit_stop).collect();
                if measured.is_empty() {
                    checked(
                        &protocol.name,
                        condition.clone(),
                        limit,
                        "",
                        (None, None),
                        false,
                        format!(
                            "stop_hits cannot be checked: no trial of this condition measured whether the tail hit its stop ({of_n})"
                        ),
                    )
                } else {
                    single(measured.iter().filter(|h| **h).count() as f64, "")
                }
            }
            _ if n == 0 => checked(
                &protocol.name,
                condition.clone(),
                limit,
                &unit,
                (None, None),
                false,
                format!(
                    "{what} cannot be checked: no trial gave {} ({of_n})",
                    limit.field.as_deref().unwrap_or("a result")
                ),
            ),
            Statistic::Mean => single(describe(&values).mean, &unit),
            Statistic::Sd if n < 2 => checked(
                &protocol.name,
                condition.clone(),
                limit,
                &unit,
                (None, None),
                false,
                format!("sd needs two trials or more ({of_n})"),
            ),
            Statistic::Sd => single(describe(&values).sd, &unit),
            Statistic::Rms => single(rms(&values), &unit),
            Statistic::Interval => match mean_interval(&values) {
                Some(i) => {
                    let passed = limit.holds_interval(i.low, i.high);
                    let message = format!(
                        "the 95 % interval of the mean{} is {} to {} ({of_n}), {}",
                        limit
                            .field
                            .as_ref()
                            .map(|f| format!(" of {f}"))
                            .unwrap_or_default(),
                        four_digits(i.low),
                        with_unit(i.high, &unit),
                        allowed(limit, &unit, passed)
                    );
                    checked(
                        &protocol.name,
                        condition.clone(),
                        limit,
                        &unit,
                        (Some(i.value), Some([i.low, i.high])),
                        passed,
                        message,
                    )
                }
                None => checked(
                    &protocol.name,
                    condition.clone(),
                    limit,
                    &unit,
                    (None, None),
                    false,
                    format!("an interval needs two trials or more ({of_n})"),
                ),
            },
            // Sweep statistics are refused on trial protocols when the
            // campaign is read.
            _ => continue,
        };
        out.push(check);
    }
    out
}

/// The motor fitted to the readings of the dyno sweep `protocol` in the run
/// in `dir`, or why there is none.
pub(crate) fn fitted_motor(dir: &Path, protocol: &str) -> Result<MotorFit, String> {
    let readings = dir.join(rig_campaign::runner::readings_file(protocol));
    rig_analysis::sweep::load_sweep(&readings)
        .map_err(|e| e.message)
        .and_then(|s| fit_motor(&s.fit_points()).map_err(|e| e.to_string()))
}

/// A dyno sweep's fitted motor curve against one limit.
fn check_sweep(dir: &Path, protocol: &Protocol, limit: &Limit) -> LimitChecked {
    let fit = match fitted_motor(dir, &protocol.name) {
        Ok(fit) => fit,
        Err(why) => {
            return checked(
                &protocol.name,
                "the fitted curve".into(),
                limit,
                "",
                (None, None),
                false,
                format!("{} cannot be checked: {why}", limit.statistic.name()),
            );
        }
    };
    let c = &fit.curve;
    let (value, half, unit) = match limit.statistic {
        Statistic::PlateauTorque => (c.plateau_torque * 1e3, fit.ci95[0] * 1e3, "mN·m"),
        Statistic::KneeSpeed => (c.knee_speed / RPM, fit.ci95[1] / RPM, "rpm"),
        Statistic::NoLoadSpeed => (c.no_load_speed / RPM, fit.ci95[2] / RPM, "rpm"),
        _ => (fit.residual_rms * 1e3, f64::NAN, "mN·m"),
    };
    let interval = half.is_finite().then_some([value - half, value + half]);
    let passed = match (limit.contains, interval) {
        (Some(_), Some([lo, hi])) => limit.holds(value) && limit.holds_interval(lo, hi),
        (Some(_), None) => false,
        (None, _) => limit.holds(value),
    };
    let message = format!(
        "fitted {} {}{}, {}",
        limit.statistic.name(),
        with_unit(value, unit),
        interval
            .map(|[lo, hi]| format!(
                " (95 % interval {} to {})",
                four_digits(lo),
                four_digits(hi)
            ))
            .unwrap_or_default(),
        allowed(limit, unit, passed)
    );
    checked(
        &protocol.name,
        "the fitted curve".into(),
        limit,
        unit,
        (Some(value), interval),
        passed,
        message,
    )
}

/// The claims the run judges: its own copy of the claims file, or the
/// built-in paper claims.
pub(crate) fn run_claims(dir: &Path) -> Result<Vec<Claim>, String> {
    let path = dir.join(rig_campaign::record::inputs::CLAIMS);
    match std::fs::read_to_string(&path) {
        Ok(text) => {
            crate::paper::parse_claims(&text).map_err(|e| format!("{}: {e}", path.display()))
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(crate::paper::claims()),
        Err(e) => Err(format!("{}: {e}", path.display())),
    }
}

/// One check per claim a claims limit names.
fn check_claims(dir: &Path, journal: &Journal, limits: &[ClaimLimit]) -> Vec<LimitChecked> {
    let failed = |limit: &ClaimLimit, condition: String, message: String| LimitChecked {
        protocol: None,
        condition,
        limit: describe_claims(limit),
        value: None,
        interval: None,
        unit: String::new(),
        passed: false,
        message,
        why: limit.why.clone(),
    };
    let claims = match run_claims(dir) {
        Ok(c) => c,
        Err(why) => {
            return limits
                .iter()
                .map(|l| {
                    failed(
                        l,
                        "claims".into(),
                        format!("the claims cannot be read: {why}"),
                    )
                })
                .collect();
        }
    };
    let lab = Lab::gather(dir, journal.clone(), &claims);
    let judged = crate::verdicts::judge(&lab, &claims);
    let mut out = Vec::new();
    for limit in limits {
        let named: Vec<&crate::verdicts::Judged> = match &limit.claims {
            ClaimSet::Predictions => judged
                .iter()
                .filter(|j| j.claim.role == Role::Prediction && j.claim.kind == Kind::Measured)
                .collect(),
            ClaimSet::Ids(ids) => {
                let mut v = Vec::new();
                for id in ids {
                    match judged.iter().find(|j| &j.claim.id == id) {
                        Some(j) => v.push(j),
                        None => out.push(failed(
                            limit,
                            id.clone(),
                            format!("no claim {id:?} in the run's claims file"),
                        )),
                    }
                }
                v
            }
        };
        for j in named {
            let passed = j.verdict == Verdict::Consistent;
            let mut message = format!("{}: {}", j.claim.what, j.verdict.name());
            if !passed {
                message.push_str(&format!(" ({})", crate::verdicts::reason(&lab, j)));
            }
            out.push(LimitChecked {
                protocol: None,
                condition: j.claim.id.clone(),
                limit: describe_claims(limit),
                value: j.evidence.value(),
                interval: None,
                unit: j.claim.unit.clone(),
                passed,
                message,
                why: limit.why.clone(),
            });
        }
    }
    out
}

fn describe_claims(limit: &ClaimLimit) -> String {
    match &limit.claims {
        ClaimSet::Predictions => "every held-out prediction consistent".into(),
        ClaimSet::Ids(ids) => format!("claims {} consistent", ids.join(", ")),
    }
}
