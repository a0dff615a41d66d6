//! The paper's published numbers (`fixtures/paper.toml`, built in) and the
//! rules that judge a run against each: a claim's role (it calibrated the
//! twin, or it is held out as a prediction), its kind (a measurement, or a
//! statement about the model), and its rule (a stated value inside the run's
//! 95 % interval widened by the paper's printing precision, a one-sided
//! bound, a significance test). `lab` gathers the run's evidence for each.

use rig_analysis::stats::holm;
use serde::Deserialize;

/// The shipped list of the paper's numbers.
pub const PAPER: &str = include_str!("../../../fixtures/paper.toml");

/// What a claim did in making the twin.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    /// Used to fit the robot file (`rig calibrate`): shown, never counted.
    Calibration,
    /// A robot file value was set from it directly (the motor's lag, the
    /// stride): shown, never counted, and no target for `rig calibrate`.
    Setting,
    /// Held out: what the twin predicts.
    Prediction,
}

/// Whether a claim is about the robot or about the paper's model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Kind {
    /// A measurement on the robot.
    Measured,
    /// A number the paper's model gives (Figs. 6–9).
    Model,
}

/// How a claim is judged.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Rule {
    /// The stated value lies inside the run's 95 % interval widened by
    /// `margin` on each side.
    Value,
    /// The quantity is below `value`: refused only when the run's one-sided
    /// 95 % lower limit is at or above it.
    Below,
    /// The quantity is above `value`: refused only when the run's one-sided
    /// 95 % upper limit is at or below it.
    Above,
    /// Every test of the claim finds a difference at p < 0.05, each on its
    /// own, as the paper's wording tests them.
    Significant,
    /// No test of the family finds a difference after Holm's correction
    /// over the family (a claim of no difference across several pairs must
    /// not fail by the chance of any one).
    NoneSignificant,
}

/// One published number.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Claim {
    /// Short id.
    pub id: String,
    /// Where the paper prints it.
    pub source: String,
    /// What it is.
    pub what: String,
    /// The paper's value (the bound, for `below` / `above`; 1 for tests).
    pub value: f64,
    /// Its unit.
    pub unit: String,
    /// Calibration or prediction.
    pub role: Role,
    /// Measured or model.
    pub kind: Kind,
    /// How it is judged.
    pub rule: Rule,
    /// Widening of the interval for the paper's printing precision, in the
    /// unit (for `value`; 0 when absent).
    pub margin: Option<f64>,
    /// Why this rule and margin: one line.
    pub rationale: String,
    /// What the report computes (see the file's header).
    pub measure: String,
    /// Trials behind the paper's number, where it says.
    pub trials: Option<usize>,
    /// A known reason the twin may miss it, shown when it does.
    pub note: Option<String>,
}

#[derive(Debug, Deserialize)]
struct Paper {
    claim: Vec<Claim>,
    #[allow(dead_code)]
    reference: Vec<toml::Table>,
}

/// The claims of a claims file's text, in its order.
pub fn parse_claims(text: &str) -> Result<Vec<Claim>, toml::de::Error> {
    let paper: Paper = toml::from_str(text)?;
    Ok(paper.claim)
}

/// The shipped claims, in the file's order.
pub fn claims() -> Vec<Claim> {
    parse_claims(PAPER).expect("fixtures/paper.toml is valid (a test checks)")
}

/// What a run says about a claim's measure.
#[derive(Debug, Clone, PartialEq)]
pub enum Evidence {
    /// Nothing: the run has no protocol that measures it.
    None,
    /// An estimate with its two-sided 95 % interval and one-sided 95 %
    /// limits.
    Estimate {
        /// The estimate.
        value: f64,
        /// Two-sided 95 % interval.
        low: f64,
        /// Two-sided 95 % interval.
        high: f64,
        /// One-sided 95 % lower limit.
        lower: f64,
        /// One-sided 95 % upper limit.
        upper: f64,
    },
    /// A number without noise (a model figure, a count).
    Exact(f64),
    /// p-values of the claim's tests.
    Tests(Vec<f64>),
}

impl Evidence {
    /// The headline number.
    pub fn value(&self) -> Option<f64> {
        match self {
            Evidence::Estimate { value, .. } | Evidence::Exact(value) => Some(*value),
            Evidence::Tests(p) => p.iter().cloned().reduce(f64::max),
            Evidence::None => None,
        }
    }

    /// Its two-sided 95 % interval (a point for an exact number).
    pub fn interval(&self) -> Option<(f64, f64)> {
        match self {
            Evidence::Estimate { low, high, .. } => Some((*low, *high)),
            Evidence::Exact(v) => Some((*v, *v)),
            _ => None,
        }
    }
}

/// A verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// The run's data are consistent with the claim.
    Consistent,
    /// They are not.
    Inconsistent,
    /// The run did not measure it.
    NotMeasured,
}

impl Verdict {
    /// As the tables write it.
    pub fn name(self) -> &'static str {
        match self {
            Verdict::Consistent => "consistent",
            Verdict::Inconsistent => "inconsistent",
            Verdict::NotMeasured => "not measured",
        }
    }
}

/// Significance level of every test.
pub const ALPHA: f64 = 0.05;

impl Claim {
    /// The margin, 0 when the file gives none.
    pub fn margin(&self) -> f64 {
        self.margin.unwrap_or(0.0)
    }

    /// The verdict on `evidence`.
    pub fn judge(&self, evidence: &Evidence) -> Verdict {
        use Verdict::{Consistent, Inconsistent, NotMeasured};
        let yes = |b: bool| if b { Consistent } else { Inconsistent };
        let v = self.value;
        let m = self.margin();
        match (self.rule, evidence) {
            (_, Evidence::None) => NotMeasured,
            (Rule::Value, Evidence::Estimate { low, high, .. }) => {
                yes(low - m <= v && v <= high + m)
            }
            (Rule::Value, Evidence::Exact(x)) => yes((x - v).abs() <= m + 1e-12),
            (Rule::Below, Evidence::Estimate { lower, .. }) => yes(*lower < v),
            (Rule::Below, Evidence::Exact(x)) => yes(*x < v),
            (Rule::Above, Evidence::Estimate { upper, .. }) => yes(*upper > v),
            (Rule::Above, Evidence::Exact(x)) => yes(*x > v),
            (Rule::Significant, Evidence::Tests(p)) => {
                yes(!p.is_empty() && p.iter().all(|p| *p < ALPHA))
            }
            (Rule::NoneSignificant, Evidence::Tests(p)) => {
                yes(!p.is_empty() && holm(p).iter().all(|p| *p >= ALPHA))
            }
            // A rule that does not fit its evidence is a fault of the claims
            // file; `the_shipped_rules_fit_their_measures` keeps it out.
            _ => NotMeasured,
        }
    }

    /// Run minus paper, with its 95 % interval, where a difference means
    /// something (not for tests).
    pub fn gap(&self, evidence: &Evidence) -> Option<(f64, f64, f64)> {
        let (low, high) = evidence.interval()?;
        let x = evidence.value()?;
        Some((x - self.value, low - self.value, high - self.value))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn claim(rule: Rule, value: f64, margin: Option<f64>) -> Claim {
        Claim {
            id: "c".into(),
            source: "s".into(),
            what: "w".into(),
            value,
            unit: "deg".into(),
            role: Role::Prediction,
            kind: Kind::Measured,
            rule,
            margin,
            rationale: "r".into(),
            measure: "m".into(),
            trials: None,
            note: None,
        }
    }

    fn estimate(value: f64, half: f64, one_sided: f64) -> Evidence {
        Evidence::Estimate {
            value,
            low: value - half,
            high: value + half,
            lower: value - one_sided,
            upper: value + one_sided,
        }
    }

    #[test]
    fn the_shipped_list_parses_and_covers_the_paper() {
        let c = claims();
        assert!(c.len() >= 30);
        for id in [
            "table1-30",
            "table1-90",
            "fig10-10hz",
            "free-fall-measured",
            "fig8-crossover-mu",
            "tail-step-settling",
            "ttest-high",
            "turn-radius",
            "fig13-stop-hits",
            "ttest-3.3-8.3",
            "fig15-no-slowdown",
            "fig16-done",
            "table2-taylroach-speed",
        ] {
            assert!(c.iter().any(|x| x.id == id), "{id}");
        }
        // Every published number is measured by some protocol, the ones
        // the twin is set from included.
        let unmeasured: Vec<&str> = c
            .iter()
            .filter(|c| c.measure == "none")
            .map(|c| c.id.as_str())
            .collect();
        assert!(unmeasured.is_empty(), "not measured: {unmeasured:?}");
        assert!(c.iter().any(|c| c.role == Role::Setting));
        let mut ids: Vec<&str> = c.iter().map(|c| c.id.as_str()).collect();
        ids.sort();
        ids.dedup();
        assert_eq!(ids.len(), c.len(), "ids are unique");
        assert!(c.iter().all(|c| !c.rationale.trim().is_empty()));
    }

    #[test]
    fn a_stated_value_just_inside_or_just_outside_the_interval() {
        let c = claim(Rule::Value, 10.0, Some(0.5));
        // Interval 12 ± 1.4 = [10.6, 13.4]; widened by 0.5: [10.1, 13.9].
        assert_eq!(c.judge(&estimate(12.0, 1.4, 1.2)), Verdict::Inconsistent);
        // [10.4, 13.6] widened: [9.9, 14.1] holds 10.
        assert_eq!(c.judge(&estimate(12.0, 1.6, 1.3)), Verdict::Consistent);
        // Below the value works the same way.
        assert_eq!(c.judge(&estimate(8.0, 1.4, 1.2)), Verdict::Inconsistent);
        assert_eq!(c.judge(&estimate(8.0, 1.6, 1.2)), Verdict::Consistent);
        assert_eq!(c.judge(&Evidence::None), Verdict::NotMeasured);
    }

    #[test]
    fn an_exact_number_is_judged_by_the_margin_alone() {
        let c = claim(Rule::Value, 530.0, Some(5.0));
        assert_eq!(c.judge(&Evidence::Exact(534.9)), Verdict::Consistent);
        assert_eq!(c.judge(&Evidence::Exact(535.1)), Verdict::Inconsistent);
        assert_eq!(c.judge(&Evidence::Exact(524.9)), Verdict::Inconsistent);
    }

    #[test]
    fn a_bound_is_judged_one_sided() {
        let below = claim(Rule::Below, 5.0, None);
        // Estimate 5.3 but its lower limit 4.8 < 5: not shown to exceed it.
        assert_eq!(below.judge(&estimate(5.3, 0.6, 0.5)), Verdict::Consistent);
        // Lower limit 5.1: the run shows it above the bound.
        assert_eq!(below.judge(&estimate(5.6, 0.6, 0.5)), Verdict::Inconsistent);
        // Far below the bound is consistent, however wide.
        assert_eq!(below.judge(&estimate(1.0, 0.6, 0.5)), Verdict::Consistent);
        assert_eq!(below.judge(&Evidence::Exact(4.99)), Verdict::Consistent);
        assert_eq!(below.judge(&Evidence::Exact(5.0)), Verdict::Inconsistent);
        let above = claim(Rule::Above, 300.0, None);
        assert_eq!(
            above.judge(&estimate(290.0, 15.0, 12.0)),
            Verdict::Consistent
        );
        assert_eq!(
            above.judge(&estimate(280.0, 15.0, 12.0)),
            Verdict::Inconsistent
        );
    }

    #[test]
    fn significance_each_on_its_own_and_no_difference_over_the_family() {
        let sig = claim(Rule::Significant, 1.0, None);
        assert_eq!(
            sig.judge(&Evidence::Tests(vec![0.049])),
            Verdict::Consistent
        );
        assert_eq!(
            sig.judge(&Evidence::Tests(vec![0.051])),
            Verdict::Inconsistent
        );
        let none = claim(Rule::NoneSignificant, 1.0, None);
        // 0.03 alone would be a difference; Holm over three pairs makes it
        // 0.09: no difference in the family.
        assert_eq!(
            none.judge(&Evidence::Tests(vec![0.03, 0.4, 0.7])),
            Verdict::Consistent
        );
        assert_eq!(
            none.judge(&Evidence::Tests(vec![0.01, 0.4, 0.7])),
            Verdict::Inconsistent
        );
        assert_eq!(none.judge(&Evidence::Tests(vec![])), Verdict::Inconsistent);
    }

    #[test]
    fn the_gap_is_run_minus_paper_with_its_interval() {
        let c = claim(Rule::Value, 10.0, None);
        assert_eq!(c.gap(&estimate(12.0, 1.0, 0.8)), Some((2.0, 1.0, 3.0)));
        assert_eq!(c.gap(&Evidence::Exact(9.0)), Some((-1.0, -1.0, -1.0)));
        assert_eq!(c.gap(&Evidence::Tests(vec![0.1])), None);
    }
}
