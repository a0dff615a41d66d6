//! Acceptance limits (issue 17): what a campaign says its results must
//! hold. `[[protocol.limit]]` tables put a bound on a statistic of each
//! condition of a protocol (or of one condition); the campaign's own
//! `[[limit]]` tables ask for the report's claims to be consistent. This
//! module parses and validates them (stage two of the campaign file, spans
//! kept) and defines the [`Judge`] that checks them on a finished run: the
//! runner calls it after the last protocol and journals each check
//! (`limit_checked`), the same for `rig run` and the daemon, and a check
//! that fails makes the exit status 1. The statistics themselves are worked
//! out above this crate (rig-report's judge, with rig-analysis's numbers).

use crate::fixtures::{Checker, FixtureError};
use crate::location::LineColumn;
use crate::plan::{Campaign, ProtocolSpec};
use crate::record::{Journal, LimitChecked};
use serde::Deserialize;
use std::path::Path;
use toml::Spanned;

/// Limits one protocol or campaign may state.
pub const MAX_LIMITS: usize = 64;

/// What a limit bounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Statistic {
    /// The mean of the condition's results.
    Mean,
    /// The 95 % t-interval of that mean: it must lie inside the bounds, or
    /// contain the given value.
    Interval,
    /// The sample standard deviation.
    Sd,
    /// The root mean square (the RMS heading error of closed-loop turns).
    Rms,
    /// Trials whose tail hit its stop.
    StopHits,
    /// Trials that gave a number.
    Trials,
    /// The share of the condition's planned trials that gave a number (1
    /// when every one was read back and worked out).
    Complete,
    /// A dyno sweep's fitted plateau (stall) torque, mN·m.
    PlateauTorque,
    /// Its fitted knee speed, rpm.
    KneeSpeed,
    /// Its fitted no-load speed, rpm.
    NoLoadSpeed,
    /// The fit's RMS residual, mN·m.
    FitResidual,
}

/// Statistics of protocols made of trials, with their names in campaign files.
const TRIAL_STATISTICS: &[(&str, Statistic)] = &[
    ("mean", Statistic::Mean),
    ("interval", Statistic::Interval),
    ("sd", Statistic::Sd),
    ("rms", Statistic::Rms),
    ("stop_hits", Statistic::StopHits),
    ("trials", Statistic::Trials),
    ("complete", Statistic::Complete),
];

/// Statistics of a dyno sweep's fitted motor curve.
const SWEEP_STATISTICS: &[(&str, Statistic)] = &[
    ("plateau_torque_mn_m", Statistic::PlateauTorque),
    ("knee_speed_rpm", Statistic::KneeSpeed),
    ("no_load_speed_rpm", Statistic::NoLoadSpeed),
    ("fit_residual_mn_m", Statistic::FitResidual),
];

impl Statistic {
    /// Its name in campaign files.
    pub fn name(self) -> &'static str {
        TRIAL_STATISTICS
            .iter()
            .chain(SWEEP_STATISTICS)
            .find(|(_, s)| *s == self)
            .map_or("?", |(n, _)| n)
    }

    /// Whether it bounds a count or a share, which takes no `field`.
    pub fn counts(self) -> bool {
        matches!(
            self,
            Statistic::StopHits | Statistic::Trials | Statistic::Complete
        )
    }
}

/// Which conditions of a protocol a limit applies to: every one unless a
/// key names one.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ConditionFilter {
    /// Leg frequency, Hz.
    pub leg_hz: Option<f64>,
    /// Commanded turn, degrees.
    pub command_deg: Option<f64>,
    /// Way of turning (turn-path).
    pub method: Option<String>,
}

impl ConditionFilter {
    /// Whether a condition with these keys is one the filter takes.
    pub fn takes(
        &self,
        leg_hz: Option<f64>,
        command_deg: Option<f64>,
        method: Option<&str>,
    ) -> bool {
        let same = |want: Option<f64>, have: Option<f64>| {
            want.is_none_or(|w| have.is_some_and(|h| (w - h).abs() < 1e-9))
        };
        same(self.leg_hz, leg_hz)
            && same(self.command_deg, command_deg)
            && self.method.as_deref().is_none_or(|m| method == Some(m))
    }
}

/// A limit on one statistic of a protocol's conditions.
#[derive(Debug, Clone, PartialEq)]
pub struct Limit {
    /// What is bounded.
    pub statistic: Statistic,
    /// A number each trial gives beside its result (`radius_cm`), bounded
    /// instead of the headline result.
    pub field: Option<String>,
    /// Which conditions.
    pub only: ConditionFilter,
    /// Lowest allowed value (inclusive).
    pub min: Option<f64>,
    /// Highest allowed value (inclusive).
    pub max: Option<f64>,
    /// For an interval: a value it must contain.
    pub contains: Option<f64>,
    /// The campaign's reason, shown with the check.
    pub why: Option<String>,
    /// Where the campaign file states it.
    pub at: LineColumn,
}

impl Limit {
    /// The limit in one line: `rms <= 6`, `interval of radius_cm within [2, 9]`.
    pub fn describe(&self) -> String {
        let what = match &self.field {
            Some(f) => format!("{} of {f}", self.statistic.name()),
            None => self.statistic.name().to_string(),
        };
        if let Some(c) = self.contains {
            let within = match (self.min, self.max) {
                (Some(lo), Some(hi)) => format!(" within [{lo}, {hi}]"),
                (Some(lo), None) => format!(" at least {lo}"),
                (None, Some(hi)) => format!(" at most {hi}"),
                (None, None) => String::new(),
            };
            return match self.statistic {
                Statistic::Interval => format!("{what} contains {c}{within}"),
                _ => format!("95 % interval of {what} contains {c}{within}"),
            };
        }
        match (self.min, self.max) {
            (Some(lo), Some(hi)) if self.statistic == Statistic::Interval => {
                format!("{what} within [{lo}, {hi}]")
            }
            (Some(lo), Some(hi)) => format!("{lo} <= {what} <= {hi}"),
            (Some(lo), None) => format!("{what} >= {lo}"),
            (None, Some(hi)) => format!("{what} <= {hi}"),
            (None, None) => what,
        }
    }

    /// Whether `value` holds the bounds.
    pub fn holds(&self, value: f64) -> bool {
        !value.is_nan()
            && self.min.is_none_or(|lo| value >= lo)
            && self.max.is_none_or(|hi| value <= hi)
    }

    /// Whether the interval `[low, high]` holds the limit: inside the
    /// bounds, and around `contains`.
    pub fn holds_interval(&self, low: f64, high: f64) -> bool {
        self.holds(low) && self.holds(high) && self.contains.is_none_or(|c| low <= c && c <= high)
    }
}

/// Which claims a campaign-level limit asks to be consistent.
#[derive(Debug, Clone, PartialEq)]
pub enum ClaimSet {
    /// Every held-out prediction of the claims file: measured and
    /// consistent.
    Predictions,
    /// These claims, by id: each measured and consistent.
    Ids(Vec<String>),
}

/// A limit on the report's claims.
#[derive(Debug, Clone, PartialEq)]
pub struct ClaimLimit {
    /// Which claims.
    pub claims: ClaimSet,
    /// The campaign's reason.
    pub why: Option<String>,
    /// Where the campaign file states it.
    pub at: LineColumn,
}

/// A `[[protocol.limit]]` table as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawLimit {
    statistic: Spanned<String>,
    field: Option<Spanned<String>>,
    leg_hz: Option<Spanned<f64>>,
    command_deg: Option<Spanned<f64>>,
    method: Option<Spanned<String>>,
    min: Option<Spanned<f64>>,
    max: Option<Spanned<f64>>,
    contains: Option<Spanned<f64>>,
    why: Option<Spanned<String>>,
}

/// A campaign's `[[limit]]` table as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawClaimLimit {
    claims: Spanned<toml::Value>,
    why: Option<Spanned<String>>,
}

/// A condition a protocol plans and how many trials it plans of it.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedCondition {
    /// Leg frequency, Hz.
    pub leg_hz: Option<f64>,
    /// Commanded turn, degrees.
    pub command_deg: Option<f64>,
    /// Way of turning (turn-path).
    pub method: Option<String>,
    /// Trials (or bisections) planned of it.
    pub trials: usize,
}

/// The conditions a protocol plans, in order of first appearance (a dyno
/// sweep has one).
pub fn planned_conditions(spec: &ProtocolSpec) -> Vec<PlannedCondition> {
    let mut out: Vec<PlannedCondition> = Vec::new();
    let mut add = |leg_hz: Option<f64>, command_deg: Option<f64>, method: Option<String>, n| {
        let same = |c: &&mut PlannedCondition| {
            c.leg_hz == leg_hz && c.command_deg == command_deg && c.method == method
        };
        match out.iter_mut().find(same) {
            Some(c) => c.trials += n,
            None => out.push(PlannedCondition {
                leg_hz,
                command_deg,
                method,
                trials: n,
            }),
        }
    };
    match spec {
        ProtocolSpec::Battery(b) => {
            for t in &b.trials {
                let c = &t.condition;
                let method = c.method.map(|m| m.name().to_string());
                add(c.leg_hz, c.command_deg, method, 1);
            }
        }
        ProtocolSpec::Slope(s) => {
            for hz in &s.leg_hz {
                add(Some(*hz), None, None, s.repeats as usize);
            }
        }
        ProtocolSpec::DynoSweep(_) => add(None, None, None, 1),
    }
    out
}

/// Values as a list, each once, in order of first appearance.
fn listed(values: impl Iterator<Item = String>) -> String {
    let mut v: Vec<String> = Vec::new();
    for x in values {
        if !v.contains(&x) {
            v.push(x);
        }
    }
    if v.is_empty() {
        "none".into()
    } else {
        v.join(", ")
    }
}

/// Validate protocol `index`'s limits against what it plans.
pub fn validate_limits(
    check: &Checker,
    index: usize,
    spec: &ProtocolSpec,
    raw: Vec<RawLimit>,
    at: std::ops::Range<usize>,
) -> Result<Vec<Limit>, FixtureError> {
    if raw.len() > MAX_LIMITS {
        return Err(check.invalid(
            at,
            format!(
                "protocol[{index}] states {} limits: at most {MAX_LIMITS}",
                raw.len()
            ),
        ));
    }
    let planned = planned_conditions(spec);
    let sweep = matches!(spec, ProtocolSpec::DynoSweep(_));
    let allowed = if sweep {
        SWEEP_STATISTICS
    } else {
        TRIAL_STATISTICS
    };
    let mut out = Vec::new();
    for (j, r) in raw.into_iter().enumerate() {
        let key = |k: &str| format!("protocol[{index}].limit[{j}].{k}");
        let name = r.statistic.get_ref().as_str();
        let statistic = allowed
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, s)| *s)
            .ok_or_else(|| {
                check.invalid(
                    r.statistic.span(),
                    format!(
                        "{} = {:?} is not a statistic of {} protocols: give one of {}",
                        key("statistic"),
                        crate::plan::shown(name),
                        spec.kind(),
                        listed(allowed.iter().map(|(n, _)| n.to_string()))
                    ),
                )
            })?;
        let number = |k: &str, v: &Option<Spanned<f64>>| -> Result<Option<f64>, FixtureError> {
            match v {
                Some(v) if !v.get_ref().is_finite() => {
                    Err(check.invalid(v.span(), format!("{} must be a finite number", key(k))))
                }
                Some(v) => Ok(Some(*v.get_ref())),
                None => Ok(None),
            }
        };
        let min = number("min", &r.min)?;
        let max = number("max", &r.max)?;
        let contains = number("contains", &r.contains)?;
        let whole = r.statistic.span();
        if min.is_none() && max.is_none() && contains.is_none() {
            return Err(check.invalid(
                whole,
                format!(
                    "{} states no bound: give min, max or both{}",
                    format_args!("protocol[{index}].limit[{j}]"),
                    if statistic == Statistic::Interval || sweep {
                        ", or contains"
                    } else {
                        ""
                    }
                ),
            ));
        }
        if let (Some(lo), Some(hi), Some(span)) = (min, max, r.max.as_ref().map(Spanned::span))
            && lo > hi
        {
            return Err(check.invalid(
                span,
                format!(
                    "{} = {hi} is below min = {lo}: no value could hold it",
                    key("max")
                ),
            ));
        }
        // An interval contains a value: the mean's, or a fitted value's.
        let has_interval =
            statistic == Statistic::Interval || (sweep && statistic != Statistic::FitResidual);
        if let Some(c) = &r.contains
            && !has_interval
        {
            return Err(check.invalid(
                c.span(),
                format!(
                    "{} is for statistics with a 95 % interval (interval, and a dyno sweep's fitted values but fit_residual_mn_m): a {} is a single number, give min and max",
                    key("contains"),
                    statistic.name()
                ),
            ));
        }
        let field = match &r.field {
            Some(f) if sweep || statistic.counts() => {
                return Err(check.invalid(
                    f.span(),
                    format!(
                        "{} is for mean, interval, sd and rms on trials: {} takes no field",
                        key("field"),
                        statistic.name()
                    ),
                ));
            }
            Some(f) => {
                let name = f.get_ref();
                let fields = crate::results::extra_fields(spec.kind());
                if !fields.contains(&name.as_str()) {
                    return Err(check.invalid(
                        f.span(),
                        format!(
                            "{} = {:?} is not a number {} trials give beside their result: give one of {}",
                            key("field"),
                            crate::plan::shown(name),
                            spec.kind(),
                            listed(fields.iter().map(|f| f.to_string()))
                        ),
                    ));
                }
                Some(name.clone())
            }
            None => None,
        };
        let only = ConditionFilter {
            leg_hz: number("leg_hz", &r.leg_hz)?,
            command_deg: number("command_deg", &r.command_deg)?,
            method: r.method.as_ref().map(|m| m.get_ref().clone()),
        };
        // A condition the protocol never runs would leave the limit
        // unchecked: refused here rather than passed quietly.
        let unplanned = |k: &str, span: std::ops::Range<usize>, runs: Vec<String>| {
            check.invalid(
                span,
                format!(
                    "{} names a condition protocol[{index}] does not run: it runs {}",
                    key(k),
                    listed(runs.into_iter())
                ),
            )
        };
        if let Some(v) = &r.leg_hz {
            let w = *v.get_ref();
            if !planned
                .iter()
                .any(|c| c.leg_hz.is_some_and(|h| (h - w).abs() < 1e-9))
            {
                let runs = planned
                    .iter()
                    .filter_map(|c| c.leg_hz.map(|h| format!("{h} Hz")));
                return Err(unplanned("leg_hz", v.span(), runs.collect()));
            }
        }
        if let Some(v) = &r.command_deg {
            let w = *v.get_ref();
            if !planned
                .iter()
                .any(|c| c.command_deg.is_some_and(|d| (d - w).abs() < 1e-9))
            {
                let runs = planned
                    .iter()
                    .filter_map(|c| c.command_deg.map(|d| format!("{d}°")));
                return Err(unplanned("command_deg", v.span(), runs.collect()));
            }
        }
        if let Some(v) = &r.method
            && !planned
                .iter()
                .any(|c| c.method.as_deref() == Some(v.get_ref().as_str()))
        {
            let runs = planned.iter().filter_map(|c| c.method.clone());
            return Err(unplanned("method", v.span(), runs.collect()));
        }
        let only_ref = &only;
        let matched: Vec<&PlannedCondition> = planned
            .iter()
            .filter(|c| only_ref.takes(c.leg_hz, c.command_deg, c.method.as_deref()))
            .collect();
        let bound_span = r
            .max
            .as_ref()
            .or(r.min.as_ref())
            .or(r.contains.as_ref())
            .map_or(whole.clone(), Spanned::span);
        let cannot = |why: String| {
            check.invalid(
                bound_span.clone(),
                format!("protocol[{index}].limit[{j}] ({}) {why}", statistic.name()),
            )
        };
        // Limits no run could hold, or that no run of this plan could
        // check, are refused here rather than failed after the run.
        if let (Some(c), true) = (
            contains,
            min.is_some_and(|lo| contains < Some(lo)) || max.is_some_and(|hi| Some(hi) < contains),
        ) {
            return Err(cannot(format!(
                "asks the interval to contain {c} and to lie inside its min and max, which leave {c} out: no interval could hold it"
            )));
        }
        let nonnegative = matches!(
            statistic,
            Statistic::Sd
                | Statistic::Rms
                | Statistic::StopHits
                | Statistic::Trials
                | Statistic::Complete
                | Statistic::FitResidual
        );
        if nonnegative && max.is_some_and(|hi| hi < 0.0) {
            return Err(cannot(
                "is never negative: a max below 0 no run could hold".into(),
            ));
        }
        if statistic == Statistic::Complete && min.is_some_and(|lo| lo > 1.0) {
            return Err(cannot(
                "is the share of planned trials that gave a number, from 0 to 1: a min above 1 no run could hold".into(),
            ));
        }
        let most = matched.iter().map(|c| c.trials).max().unwrap_or(0);
        if matches!(statistic, Statistic::Trials | Statistic::StopHits)
            && min.is_some_and(|lo| lo > most as f64)
        {
            return Err(cannot(format!(
                "asks for at least {} but the protocol plans at most {most} trials of a condition",
                min.unwrap_or_default()
            )));
        }
        if matches!(statistic, Statistic::Sd | Statistic::Interval)
            && let Some(c) = matched.iter().find(|c| c.trials < 2)
        {
            return Err(cannot(format!(
                "needs two trials or more of each condition, and the protocol plans {} of {}",
                c.trials,
                condition_words(c.leg_hz, c.command_deg, c.method.as_deref())
            )));
        }
        if statistic == Statistic::StopHits && spec.kind() != "closed-loop-battery" {
            return Err(cannot(format!(
                "is measured only by closed-loop batteries: {} trials do not record whether the tail hit its stop",
                spec.kind()
            )));
        }
        out.push(Limit {
            statistic,
            field,
            only,
            min,
            max,
            contains,
            why: checked_why(check, &key("why"), r.why)?,
            at: LineColumn::of_span(check.text, &whole),
        });
    }
    Ok(out)
}

/// A condition in words, as checks, comparisons and messages name it:
/// `10 Hz, 60°`, `10 Hz, 90°, tail-closed-loop`, `every trial`.
pub fn condition_words(
    leg_hz: Option<f64>,
    command_deg: Option<f64>,
    method: Option<&str>,
) -> String {
    let mut parts = Vec::new();
    if let Some(hz) = leg_hz {
        parts.push(format!("{hz} Hz"));
    }
    if let Some(deg) = command_deg {
        parts.push(format!("{deg}°"));
    }
    if let Some(m) = method {
        parts.push(m.to_string());
    }
    if parts.is_empty() {
        "every trial".into()
    } else {
        parts.join(", ")
    }
}

/// Longest `why` a limit may give: it is shown in one table cell.
const MAX_WHY: usize = 200;

/// A limit's reason, checked: one line of plain text, shown in tables and
/// the report.
fn checked_why(
    check: &Checker,
    key: &str,
    why: Option<Spanned<String>>,
) -> Result<Option<String>, FixtureError> {
    let Some(why) = why else { return Ok(None) };
    let text = why.get_ref();
    if text.chars().count() > MAX_WHY || text.chars().any(char::is_control) {
        return Err(check.invalid(
            why.span(),
            format!(
                "{key} must be one line of at most {MAX_WHY} characters, without control characters"
            ),
        ));
    }
    Ok(Some(text.clone()))
}

/// A closed-loop battery's `max_rms_error_deg`: the RMS heading error of
/// each commanded angle at most `rms` degrees.
pub fn max_rms_limit(rms: f64, at: LineColumn) -> Limit {
    Limit {
        statistic: Statistic::Rms,
        field: None,
        only: ConditionFilter::default(),
        min: None,
        max: Some(rms),
        contains: None,
        why: Some("max_rms_error_deg".into()),
        at,
    }
}

/// Validate the campaign's `[[limit]]` tables on claims.
pub fn validate_claim_limits(
    check: &Checker,
    raw: Vec<RawClaimLimit>,
) -> Result<Vec<ClaimLimit>, FixtureError> {
    if let Some(past) = raw.get(MAX_LIMITS) {
        return Err(check.invalid(
            past.claims.span(),
            format!(
                "the campaign states {} [[limit]] tables: at most {MAX_LIMITS}",
                raw.len()
            ),
        ));
    }
    let mut out = Vec::new();
    for (j, r) in raw.into_iter().enumerate() {
        let span = r.claims.span();
        let bad = || {
            check.invalid(
                span.clone(),
                format!(
                    "limit[{j}].claims: give \"predictions\" (every held-out prediction of the claims file consistent) or a list of claim ids"
                ),
            )
        };
        let claims = match r.claims.get_ref() {
            toml::Value::String(s) if s == "predictions" => ClaimSet::Predictions,
            toml::Value::Array(ids) if !ids.is_empty() && ids.len() <= 256 => {
                let ids: Option<Vec<String>> =
                    ids.iter().map(|v| v.as_str().map(str::to_string)).collect();
                let ids = ids.ok_or_else(bad)?;
                if ids.iter().any(|id| id.is_empty() || id.len() > 64) {
                    return Err(bad());
                }
                ClaimSet::Ids(ids)
            }
            _ => return Err(bad()),
        };
        out.push(ClaimLimit {
            claims,
            why: checked_why(check, &format!("limit[{j}].why"), r.why)?,
            at: LineColumn::of_span(check.text, &span),
        });
    }
    Ok(out)
}

/// Whether the campaign states any limit.
pub fn has_limits(campaign: &Campaign) -> bool {
    !campaign.claim_limits.is_empty() || campaign.protocols.iter().any(|p| !p.limits.is_empty())
}

/// Checks a campaign's limits on a run. rig-report's judge works out each
/// statistic with rig-analysis and the report's verdicts; the runner journals
/// what it returns.
pub trait Judge: Send + Sync + std::fmt::Debug {
    /// Check every limit of `campaign` on the run in `dir`, whose journal
    /// (not yet finished) is `journal`: one check per limit and condition.
    fn check(&self, dir: &Path, campaign: &Campaign, journal: &Journal) -> Vec<LimitChecked>;

    /// Why the campaign's limits could not be checked by this judge (a
    /// claim id it does not know), before anything runs; `Ok` when they can.
    fn refuse(&self, campaign: &Campaign) -> Result<(), String> {
        let _ = campaign;
        Ok(())
    }
}

/// A limit a run fell outside.
#[derive(Debug, Clone, PartialEq)]
pub struct Breach {
    /// The protocol (none for the claims).
    pub protocol: Option<String>,
    /// The condition, in words, or the claim.
    pub condition: String,
    /// What was measured against what was allowed.
    pub message: String,
}

impl std::fmt::Display for Breach {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.protocol {
            Some(p) => write!(f, "{p} at {}: {}", self.condition, self.message),
            None => write!(f, "claims, {}: {}", self.condition, self.message),
        }
    }
}

/// The checks of `journal` that failed.
pub fn breaches(journal: &Journal) -> Vec<Breach> {
    journal
        .limit_checks()
        .into_iter()
        .filter(|c| !c.passed)
        .map(|c| Breach {
            protocol: c.protocol.clone(),
            condition: c.condition.clone(),
            message: c.message.clone(),
        })
        .collect()
}
