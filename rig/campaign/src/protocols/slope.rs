//! The `slope-friction` protocol (paper III-C, eq. 12): at each leg
//! frequency, find by bisection the slope angle γ at which the running robot
//! neither climbs nor slides, repeated, and report μ = tan γ. The paper
//! prints arctan γ; the force balance on a slope, m g sin γ = μ m g cos γ,
//! gives tan. Against a real stage the operator sets each angle and reports
//! the outcome at a prompt; on the emulated station the twin answers.

use super::batteries::PAPER_LEG_HZ;
use super::{count, leg_frequencies, seconds, trials_within_limit};
use crate::fixtures::{Checker, FixtureError};
use serde::Deserialize;
use toml::Spanned;

/// The protocol's parameters, as a campaign file writes them.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSlope {
    #[allow(dead_code)]
    kind: String,
    name: Option<String>,
    leg_hz: Option<Spanned<Vec<f64>>>,
    repeats: Option<Spanned<i64>>,
    tolerance_deg: Option<Spanned<f64>>,
    max_angle_deg: Option<Spanned<f64>>,
    run_s: Option<Spanned<f64>>,
}

/// A validated slope protocol.
#[derive(Debug, Clone, PartialEq)]
pub struct SlopeFriction {
    /// The protocol's name.
    pub name: String,
    /// Leg frequencies, Hz.
    pub leg_hz: Vec<f64>,
    /// Bisections per frequency.
    pub repeats: u32,
    /// Stop bisecting when the bracket is this narrow, degrees.
    pub tolerance_deg: f64,
    /// The steepest the stage goes, degrees.
    pub max_angle_deg: f64,
    /// How long the robot runs at each angle, s.
    pub run_s: f64,
}

impl SlopeFriction {
    /// Validate protocol number `index`.
    pub fn validate(check: &Checker, index: usize, raw: RawSlope) -> Result<Self, FixtureError> {
        let key = |k: &str| format!("protocol[{index}].{k}");
        let tolerance_deg = match &raw.tolerance_deg {
            None => 0.25,
            Some(v) => check.range(&key("tolerance_deg"), v, 0.0, false, 10.0)?,
        };
        let max_angle_deg = match &raw.max_angle_deg {
            None => 40.0,
            Some(v) => check.range(&key("max_angle_deg"), v, 1.0, true, 80.0)?,
        };
        let leg_hz = leg_frequencies(check, &key("leg_hz"), &raw.leg_hz, &PAPER_LEG_HZ)?;
        let repeats = count(check, &key("repeats"), &raw.repeats, 3, 1, "")?;
        trials_within_limit(
            check,
            &key("repeats"),
            raw.repeats.as_ref().map_or(0..0, Spanned::span),
            leg_hz.len(),
            repeats,
        )?;
        Ok(SlopeFriction {
            name: raw.name.unwrap_or_else(|| "slope-friction".into()),
            leg_hz,
            repeats,
            tolerance_deg,
            max_angle_deg,
            run_s: seconds(check, &key("run_s"), &raw.run_s, 2.0, 60.0)?,
        })
    }

    /// Every (leg frequency, repeat) of the protocol, in order.
    pub fn trials(&self) -> Vec<(f64, u32)> {
        self.leg_hz
            .iter()
            .flat_map(|&f| (0..self.repeats).map(move |r| (f, r)))
            .collect()
    }
}

/// What the robot did on a slope.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Made its way up.
    Climbed,
    /// Neither climbed nor slid.
    Held,
    /// Slid down.
    Slid,
}

impl Outcome {
    /// The answers an operator may give.
    pub const ANSWERS: [&'static str; 3] = ["climbed", "held", "slid"];

    /// The outcome of an answer.
    pub fn from_answer(a: &str) -> Option<Self> {
        match a.trim().to_ascii_lowercase().as_str() {
            "climbed" | "c" => Some(Outcome::Climbed),
            "held" | "h" => Some(Outcome::Held),
            "slid" | "s" => Some(Outcome::Slid),
            _ => None,
        }
    }

    /// As written in the journal.
    pub fn name(self) -> &'static str {
        Self::ANSWERS[self as usize]
    }
}

/// Bisection on the slope angle for one leg frequency.
#[derive(Debug, Clone, PartialEq)]
pub struct Bisection {
    /// Highest angle known not to make it slide, degrees.
    pub low: f64,
    /// Lowest angle known to make it slide, degrees.
    pub high: f64,
    tolerance: f64,
    standing: bool,
    found: Option<f64>,
    /// Every (angle, outcome) tried.
    pub steps: Vec<(f64, Outcome)>,
}

impl Bisection {
    /// Start between level and `max` degrees. A standing robot (0 Hz) never
    /// climbs, so for it "held" just means "not yet sliding".
    pub fn new(max: f64, tolerance: f64, leg_hz: f64) -> Self {
        Bisection {
            low: 0.0,
            high: max,
            tolerance,
            standing: leg_hz == 0.0,
            found: None,
            steps: Vec::new(),
        }
    }

    /// The next angle to try, or `None` when done.
    pub fn next_angle(&self) -> Option<f64> {
        if self.found.is_some() || self.high - self.low <= self.tolerance {
            None
        } else {
            Some(0.5 * (self.low + self.high))
        }
    }

    /// Record what happened at `angle`.
    pub fn record(&mut self, angle: f64, outcome: Outcome) {
        self.steps.push((angle, outcome));
        match outcome {
            Outcome::Climbed => self.low = angle,
            Outcome::Held if self.standing => self.low = angle,
            Outcome::Held => self.found = Some(angle),
            Outcome::Slid => self.high = angle,
        }
    }

    /// The balance angle, degrees: where it held, or the bracket's middle.
    pub fn angle(&self) -> f64 {
        self.found.unwrap_or(0.5 * (self.low + self.high))
    }

    /// The friction coefficient, tan γ.
    pub fn mu(&self) -> f64 {
        self.angle().to_radians().tan()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bisection_closes_on_the_balance_angle() {
        let truth: f64 = 7.3;
        let mut b = Bisection::new(40.0, 0.25, 10.0);
        while let Some(a) = b.next_angle() {
            b.record(
                a,
                if a < truth {
                    Outcome::Climbed
                } else {
                    Outcome::Slid
                },
            );
        }
        assert!((b.angle() - truth).abs() <= 0.25, "{}", b.angle());
        assert!(b.steps.len() <= 8);
        assert!((b.mu() - truth.to_radians().tan()).abs() < 0.005);
    }

    #[test]
    fn held_ends_a_running_bisection_but_not_a_standing_one() {
        let mut b = Bisection::new(40.0, 0.25, 10.0);
        b.record(20.0, Outcome::Held);
        assert_eq!(b.next_angle(), None);
        assert_eq!(b.angle(), 20.0);
        let mut s = Bisection::new(40.0, 0.25, 0.0);
        s.record(20.0, Outcome::Held);
        assert_eq!(s.next_angle(), Some(30.0));
    }

    #[test]
    fn answers_are_strict() {
        assert_eq!(Outcome::from_answer(" Climbed\n"), Some(Outcome::Climbed));
        assert_eq!(Outcome::from_answer("s"), Some(Outcome::Slid));
        assert_eq!(Outcome::from_answer("maybe"), None);
    }
}
