//! The paper against the run: every claim of `fixtures/paper.toml` judged on
//! the run's evidence, in three tables (held-out predictions measured on the
//! robot, the paper's model for this robot file, and the claims that
//! calibrated the twin, shown but never counted), each row with the run −
//! paper gap and its 95 % interval and, for a miss, the reason. The same
//! rows go to `tables/paper-comparison.csv`.

use crate::doc::{Block, csv};
use crate::lab::{Lab, f};
use crate::paper::{Claim, Evidence, Kind, Role, Rule, Verdict};
use rig_analysis::stats::holm;

/// One judged claim.
pub(crate) struct Judged<'a> {
    pub(crate) claim: &'a Claim,
    pub(crate) evidence: Evidence,
    pub(crate) verdict: Verdict,
}

/// A number as the tables print it: more decimals for small magnitudes.
fn num(v: f64) -> String {
    let decimals = if v.abs() < 1.0 {
        3
    } else if v.abs() < 100.0 {
        2
    } else {
        1
    };
    f(v, decimals)
}

fn with_unit(v: String, unit: &str) -> String {
    if unit.is_empty() {
        v
    } else {
        format!("{v} {unit}")
    }
}

/// Judge every claim on the run.
pub(crate) fn judge<'a>(lab: &Lab, claims: &'a [Claim]) -> Vec<Judged<'a>> {
    claims
        .iter()
        .map(|claim| {
            let evidence = if claim.measure == "none" {
                Evidence::None
            } else {
                lab.evidence(&claim.measure, claim.trials == Some(1))
            };
            let verdict = claim.judge(&evidence);
            Judged {
                claim,
                evidence,
                verdict,
            }
        })
        .collect()
}

/// Why a claim the run does not bear out is missed, in one line.
pub(crate) fn reason(lab: &Lab, j: &Judged) -> String {
    if j.verdict != Verdict::Inconsistent {
        return String::new();
    }
    let c = j.claim;
    let mut parts = Vec::new();
    if let Some(command) = c
        .measure
        .strip_prefix("closed_loop_")
        .and_then(|m| m.split_once('@'))
        .and_then(|(_, a)| a.parse::<f64>().ok())
    {
        let turns: Vec<_> = lab
            .turns
            .iter()
            .filter(|t| (t.command - command).abs() < 1e-9)
            .collect();
        let hits = turns.iter().filter(|t| t.hit_stop).count();
        if hits > 0 && !c.measure.starts_with("closed_loop_stop_hits") {
            parts.push(format!(
                "the tail hit its stop in {hits} of {} trials",
                turns.len()
            ));
        }
    }
    parts.push(match (&j.evidence, c.rule) {
        (Evidence::Estimate { low, high, .. }, Rule::Value) => format!(
            "the paper's {} lies outside the run's 95 % interval {} to {}",
            num(c.value),
            num(*low),
            num(*high)
        ),
        (Evidence::Estimate { lower, .. }, Rule::Below) => format!(
            "the run's one-sided 95 % lower limit {} is not below {}",
            num(*lower),
            num(c.value)
        ),
        (Evidence::Estimate { upper, .. }, Rule::Above) => format!(
            "the run's one-sided 95 % upper limit {} is not above {}",
            num(*upper),
            num(c.value)
        ),
        (Evidence::Exact(x), Rule::Value) => format!(
            "{} against the paper's {} ± {}",
            num(*x),
            num(c.value),
            num(c.margin())
        ),
        (Evidence::Exact(x), _) => format!("{} against the bound {}", num(*x), num(c.value)),
        (Evidence::Tests(p), Rule::NoneSignificant) => format!(
            "Holm-adjusted p = {}",
            holm(p)
                .iter()
                .map(|p| f(*p, 3))
                .collect::<Vec<_>>()
                .join(", ")
        ),
        (Evidence::Tests(p), _) => format!(
            "p = {}",
            p.iter().map(|p| f(*p, 3)).collect::<Vec<_>>().join(", ")
        ),
        _ => String::new(),
    });
    if let Some(note) = &c.note {
        parts.push(note.clone());
    }
    parts.retain(|p| !p.is_empty());
    parts.join("; ")
}

/// The run's value as a cell: estimate and interval, or the test's p.
fn run_cell(j: &Judged) -> String {
    let unit = &j.claim.unit;
    match &j.evidence {
        Evidence::None => "–".into(),
        Evidence::Estimate {
            value, low, high, ..
        } => with_unit(
            format!("{} ({} to {})", num(*value), num(*low), num(*high)),
            unit,
        ),
        Evidence::Exact(v) => with_unit(num(*v), unit),
        Evidence::Tests(p) => format!(
            "p = {}",
            p.iter().map(|p| f(*p, 3)).collect::<Vec<_>>().join(", ")
        ),
    }
}

fn paper_cell(c: &Claim) -> String {
    let v = num(c.value);
    match c.rule {
        Rule::Value => with_unit(v, &c.unit),
        Rule::Below => with_unit(format!("< {v}"), &c.unit),
        Rule::Above => with_unit(format!("> {v}"), &c.unit),
        Rule::Significant => "p < 0.05".into(),
        Rule::NoneSignificant => "none p < 0.05".into(),
    }
}

fn gap_cell(j: &Judged) -> String {
    match (j.claim.rule, j.claim.gap(&j.evidence)) {
        (Rule::Value, Some((g, lo, hi))) if lo != hi => {
            format!("{} ({} to {})", num(g), num(lo), num(hi))
        }
        (Rule::Value, Some((g, _, _))) => num(g),
        _ => "–".into(),
    }
}

/// The three tables with their headline, and the CSV of every row.
pub(crate) fn blocks(lab: &Lab, judged: &[Judged]) -> (Vec<Block>, String) {
    let head: Vec<String> = [
        "claim",
        "source",
        "paper",
        "this run (95 % interval)",
        "run − paper (95 %)",
        "verdict",
        "why not",
    ]
    .map(String::from)
    .to_vec();
    let row = |j: &Judged| {
        vec![
            j.claim.what.clone(),
            j.claim.source.clone(),
            paper_cell(j.claim),
            run_cell(j),
            gap_cell(j),
            j.verdict.name().into(),
            reason(lab, j),
        ]
    };
    let select = |role: Role, kind: Kind| -> Vec<&Judged> {
        judged
            .iter()
            .filter(|j| j.claim.role == role && j.claim.kind == kind)
            .collect()
    };
    let count = |rows: &[&Judged], v: Verdict| rows.iter().filter(|j| j.verdict == v).count();
    let predicted = select(Role::Prediction, Kind::Measured);
    let model = select(Role::Prediction, Kind::Model);
    let calibration: Vec<&Judged> = judged
        .iter()
        .filter(|j| j.claim.role != Role::Prediction)
        .collect();
    let mut blocks = vec![
        Block::Heading(2, "The paper against this run".into()),
        Block::Para(format!(
            "Held-out predictions measured on the robot: {} of {} consistent, {} inconsistent, {} not measured. The paper's model for this robot file: {} of {} consistent. {} claims calibrated or set the twin ({} says which): they are shown below and never counted. A stated value is consistent when it lies inside the run's 95 % interval widened by the paper's printing precision; a bound is judged one-sided; see fixtures/paper.toml for every rule and its rationale.",
            count(&predicted, Verdict::Consistent),
            predicted.len(),
            count(&predicted, Verdict::Inconsistent),
            count(&predicted, Verdict::NotMeasured),
            count(&model, Verdict::Consistent),
            model.len(),
            calibration.len(),
            lab.robot_file
                .as_ref()
                .map_or("the robot file".into(), |p| p.display().to_string()),
        )),
        Block::Heading(3, "Predictions, measured on the robot".into()),
        Block::Table(head.clone(), predicted.iter().map(|j| row(j)).collect()),
        Block::Heading(
            3,
            "The paper's model (Figs. 6-9) for this robot file".into(),
        ),
        Block::Table(head.clone(), model.iter().map(|j| row(j)).collect()),
        Block::Heading(3, "Calibration: what the twin was fitted or set on".into()),
        Block::Table(head, calibration.iter().map(|j| row(j)).collect()),
    ];
    if let Some(note) = &lab.calibration_note {
        blocks.push(Block::Para(note.clone()));
    }
    let csv_head: Vec<String> = crate::tables::PAPER_COMPARISON
        .iter()
        .map(|c| c.0.to_string())
        .collect();
    let full = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v}"));
    let rows: Vec<Vec<String>> = judged
        .iter()
        .map(|j| {
            let c = j.claim;
            let gap = c.gap(&j.evidence);
            let interval = j.evidence.interval();
            vec![
                c.id.clone(),
                c.source.clone(),
                format!("{:?}", c.role).to_lowercase(),
                format!("{:?}", c.kind).to_lowercase(),
                format!("{:?}", c.rule).to_lowercase(),
                c.unit.clone(),
                format!("{}", c.value),
                format!("{}", c.margin()),
                full(j.evidence.value()),
                full(interval.map(|i| i.0)),
                full(interval.map(|i| i.1)),
                full(gap.map(|g| g.0)),
                full(gap.map(|g| g.1)),
                full(gap.map(|g| g.2)),
                j.verdict.name().replace(' ', "_"),
                reason(lab, j),
            ]
        })
        .collect();
    (blocks, csv(&csv_head, &rows))
}

/// The headline counts for the terminal: (consistent, of, not measured).
pub(crate) fn headline(judged: &[Judged]) -> (usize, usize, usize) {
    let predicted: Vec<&Judged> = judged
        .iter()
        .filter(|j| j.claim.role == Role::Prediction && j.claim.kind == Kind::Measured)
        .collect();
    (
        predicted
            .iter()
            .filter(|j| j.verdict == Verdict::Consistent)
            .count(),
        predicted.len(),
        predicted
            .iter()
            .filter(|j| j.verdict == Verdict::NotMeasured)
            .count(),
    )
}
