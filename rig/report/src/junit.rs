//! JUnit XML of a run (`rig run … --junit FILE`, `rig report … --junit
//! FILE`), for the test-result views of CI systems: one test case per
//! acceptance limit checked (as journaled) and one per claim of the report
//! (judged as the report judges it). The file follows the Jenkins JUnit
//! schema (junit-10.xsd) that GitHub Actions, GitLab and Jenkins read:
//! `testsuites` holding a `limits` and a `claims` suite.

use crate::lab::Lab;
use crate::paper::{Claim, Role, Verdict};
use rig_campaign::record::{Journal, LimitChecked, Standing};
use std::fmt::Write as _;
use std::path::Path;

/// Text safe in XML content and attributes: markup escaped, and the control
/// characters XML 1.0 cannot carry dropped.
fn xml(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\t' | '\n' | '\r' => out.push(c),
            c if (c as u32) < 0x20 || c == '\u{fffe}' || c == '\u{ffff}' => {}
            c => out.push(c),
        }
    }
    out
}

/// One test case: its class, name and outcome.
struct Case {
    class: String,
    name: String,
    outcome: Outcome,
    detail: String,
}

enum Outcome {
    Passed,
    Failed(String),
    Skipped(String),
    Error(String),
}

fn suite(out: &mut String, name: &str, cases: &[Case]) {
    let count = |f: fn(&Outcome) -> bool| cases.iter().filter(|c| f(&c.outcome)).count();
    let _ = writeln!(
        out,
        "  <testsuite name=\"{}\" tests=\"{}\" failures=\"{}\" errors=\"{}\" skipped=\"{}\" time=\"0\">",
        xml(name),
        cases.len(),
        count(|o| matches!(o, Outcome::Failed(_))),
        count(|o| matches!(o, Outcome::Error(_))),
        count(|o| matches!(o, Outcome::Skipped(_))),
    );
    for c in cases {
        let _ = write!(
            out,
            "    <testcase classname=\"{}\" name=\"{}\" time=\"0\">",
            xml(&c.class),
            xml(&c.name)
        );
        match &c.outcome {
            Outcome::Passed => {}
            Outcome::Failed(m) => {
                let _ = write!(
                    out,
                    "<failure type=\"outside\" message=\"{}\">{}</failure>",
                    xml(m),
                    xml(&c.detail)
                );
            }
            Outcome::Skipped(m) => {
                let _ = write!(out, "<skipped message=\"{}\"/>", xml(m));
            }
            Outcome::Error(m) => {
                let _ = write!(
                    out,
                    "<error type=\"run\" message=\"{}\">{}</error>",
                    xml(m),
                    xml(&c.detail)
                );
            }
        }
        if !c.detail.is_empty() && matches!(c.outcome, Outcome::Passed) {
            let _ = write!(out, "<system-out>{}</system-out>", xml(&c.detail));
        }
        out.push_str("</testcase>\n");
    }
    out.push_str("  </testsuite>\n");
}

fn limit_case(c: &LimitChecked) -> Case {
    let measured = match (c.value, c.interval) {
        (_, Some([lo, hi])) => format!("measured {lo} to {hi} {}", c.unit),
        (Some(v), None) => format!("measured {v} {}", c.unit),
        (None, None) => "nothing measured".to_string(),
    };
    let mut detail = format!("limit: {}\n{}\n{}", c.limit, measured.trim_end(), c.message);
    if let Some(why) = &c.why {
        let _ = write!(detail, "\nwhy: {why}");
    }
    Case {
        class: format!("rig.limits.{}", c.protocol.as_deref().unwrap_or("claims")),
        name: format!("{}: {}", c.condition, c.limit),
        outcome: if c.passed {
            Outcome::Passed
        } else {
            Outcome::Failed(c.message.clone())
        },
        detail,
    }
}

/// The JUnit XML of the run in `dir`, with its journal and claims.
pub fn junit_xml(dir: &Path, journal: &Journal, claims: &[Claim]) -> String {
    let campaign = journal
        .started()
        .map_or("rig", |s| s.campaign.as_str())
        .to_string();
    let mut limits: Vec<Case> = journal.limit_checks().into_iter().map(limit_case).collect();
    let standing = journal.standing();
    if standing != Standing::Finished {
        let missing = journal.missing();
        limits.push(Case {
            class: "rig.run".into(),
            name: "the run finished".into(),
            outcome: Outcome::Error(format!(
                "the run did not finish ({}); its limits were not checked",
                match standing {
                    Standing::Failed(why) => format!("failed: {why}"),
                    Standing::Interrupted(during) => format!("interrupted during {during}"),
                    _ => "incomplete".into(),
                }
            )),
            detail: format!("missing: {}", missing.join("; ")),
        });
    }
    let lab = Lab::gather(dir, journal.clone(), claims);
    let judged = crate::verdicts::judge(&lab, claims);
    let claim_cases: Vec<Case> = judged
        .iter()
        .map(|j| {
            let c = j.claim;
            let role = match c.role {
                Role::Prediction => "prediction",
                Role::Calibration => "calibration",
                Role::Setting => "setting",
            };
            let measured = match j.evidence.interval() {
                Some((lo, hi)) if lo != hi => format!(
                    "run {} ({lo} to {hi}) {}",
                    j.evidence.value().unwrap_or(f64::NAN),
                    c.unit
                ),
                _ => match j.evidence.value() {
                    Some(v) => format!("run {v} {}", c.unit),
                    None => "not measured".into(),
                },
            };
            let detail = format!(
                "{} ({}): paper {} {}; {}; rule {:?}",
                c.what, c.source, c.value, c.unit, measured, c.rule
            );
            let outcome = match (c.role, j.verdict) {
                (Role::Prediction, Verdict::Consistent) => Outcome::Passed,
                (Role::Prediction, Verdict::Inconsistent) => {
                    Outcome::Failed(crate::verdicts::reason(&lab, j))
                }
                (Role::Prediction, Verdict::NotMeasured) => {
                    Outcome::Skipped("the run does not measure it".into())
                }
                (_, v) => Outcome::Skipped(format!(
                    "a {role} claim: it set or calibrated the twin, so it is shown ({}) and never judged",
                    v.name()
                )),
            };
            Case {
                class: format!("rig.claims.{role}"),
                name: format!("{}: {}", c.id, c.what),
                outcome,
                detail,
            }
        })
        .collect();
    let total = limits.len() + claim_cases.len();
    let failures = limits
        .iter()
        .chain(&claim_cases)
        .filter(|c| matches!(c.outcome, Outcome::Failed(_)))
        .count();
    let errors = limits
        .iter()
        .filter(|c| matches!(c.outcome, Outcome::Error(_)))
        .count();
    let mut out = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let _ = writeln!(
        out,
        "<testsuites name=\"{}\" tests=\"{total}\" failures=\"{failures}\" errors=\"{errors}\" time=\"0\">",
        xml(&campaign)
    );
    suite(&mut out, &format!("{campaign}: limits"), &limits);
    suite(&mut out, &format!("{campaign}: claims"), &claim_cases);
    out.push_str("</testsuites>\n");
    out
}

#[cfg(test)]
mod tests {
    use super::xml;

    #[test]
    fn markup_and_control_characters_cannot_break_the_file() {
        assert_eq!(
            xml("a<b>&\"c'\u{1}\u{7}d\n"),
            "a&lt;b&gt;&amp;&quot;c&apos;d\n"
        );
    }
}
