//! The paper's published numbers (`fixtures/paper.toml`, built in) and the
//! verdict on each: reproduced, not reproduced, or not measured.

use serde::Deserialize;

/// The shipped list of the paper's numbers.
pub const PAPER: &str = include_str!("../../../fixtures/paper.toml");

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
    /// The paper's value.
    pub value: f64,
    /// Its unit.
    pub unit: String,
    /// Relative tolerance.
    pub tolerance: Option<f64>,
    /// Absolute tolerance, in the unit.
    pub tolerance_abs: Option<f64>,
    /// What the report computes to compare (see the file's header).
    pub measure: String,
}

#[derive(Debug, Deserialize)]
struct Paper {
    claim: Vec<Claim>,
    #[allow(dead_code)]
    reference: Vec<toml::Table>,
}

/// The claims, in the file's order.
pub fn claims() -> Vec<Claim> {
    let paper: Paper = toml::from_str(PAPER).expect("fixtures/paper.toml is valid (a test checks)");
    paper.claim
}

/// A verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Within the tolerance.
    Reproduced,
    /// Outside it.
    NotReproduced,
    /// The run did not measure it.
    NotMeasured,
}

impl Verdict {
    /// As the table writes it.
    pub fn name(self) -> &'static str {
        match self {
            Verdict::Reproduced => "reproduced",
            Verdict::NotReproduced => "not reproduced",
            Verdict::NotMeasured => "not measured",
        }
    }
}

impl Claim {
    /// The tolerance as an absolute amount, and how to write it.
    pub fn tolerance(&self) -> (f64, String) {
        match (self.tolerance_abs, self.tolerance) {
            (Some(a), _) => (a, format!("± {a} {}", self.unit).trim_end().to_string()),
            (None, Some(r)) => (r * self.value.abs(), format!("± {:.0} %", r * 100.0)),
            (None, None) => (0.0, "exact".into()),
        }
    }

    /// The verdict on `measured`.
    pub fn judge(&self, measured: Option<f64>) -> Verdict {
        match measured {
            None => Verdict::NotMeasured,
            Some(m) if (m - self.value).abs() <= self.tolerance().0 + 1e-12 => Verdict::Reproduced,
            Some(_) => Verdict::NotReproduced,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
        ] {
            assert!(c.iter().any(|x| x.id == id), "{id}");
        }
    }

    #[test]
    fn verdicts_follow_the_tolerance() {
        let c = claims().into_iter().find(|c| c.id == "fig10-10hz").unwrap();
        assert_eq!(c.judge(Some(401.0 * 1.14)), Verdict::Reproduced);
        assert_eq!(c.judge(Some(401.0 * 1.16)), Verdict::NotReproduced);
        assert_eq!(c.judge(None), Verdict::NotMeasured);
    }
}
