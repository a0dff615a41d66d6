//! `rig compare RUN_A RUN_B` (issue 17): two finished runs' results side by
//! side, per protocol and condition, with the statistics the lab report
//! uses: the difference of the means (B − A) and its 95 % Welch interval,
//! Welch's t-test, Hedges' g as the effect size, and Holm's correction
//! across every condition compared, so that "is the new controller better,
//! or is it noise?" has the same answer whoever asks. A dyno sweep's fitted
//! motor values are compared with their fits' 95 % intervals (a z-test).
//!
//! Each run's provenance (campaign and fixture hashes, seed, git commit,
//! version) is set beside the other's, with a warning when they differ in
//! more than one of those: a difference then cannot be put down to one
//! change. Written as `compare.md`, `compare.html` and `compare.csv`. Reads
//! the runs' journals and sweep readings, never writes into them.

use crate::doc::{self, Block};
use crate::limits::{fitted_motor, four_digits};
use crate::{Artifact, ReportError, journal};
use rig_analysis::stats::{describe, holm, t_quantile, welch_t, z_quantile, z_two_sided};
use rig_campaign::limits::condition_words;
use rig_campaign::record::Journal;
use std::path::{Path, PathBuf};

/// The significance level of the comparison, after Holm's correction.
pub const ALPHA: f64 = 0.05;

/// Which way is better for a statistic, where there is one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Better {
    /// Smaller is better (a heading error's size, a settling time).
    Lower,
    /// Neither way: the statistic measures the robot, not a goal.
    Neither,
}

/// What the comparison found for one condition.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Finding {
    /// No significant difference after Holm's correction.
    NoDifference,
    /// Significantly different, better in run B.
    Better,
    /// Significantly different, worse in run B: a regression.
    Worse,
    /// Significantly different, with no better way.
    Differs,
    /// Too few trials on one side to test (fewer than two).
    NotTested,
}

impl Finding {
    /// Its word in tables.
    pub fn name(self) -> &'static str {
        match self {
            Finding::NoDifference => "no significant difference",
            Finding::Better => "better in B",
            Finding::Worse => "WORSE in B",
            Finding::Differs => "differs",
            Finding::NotTested => "not tested",
        }
    }
}

/// One side of a row: how many, mean, sd.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Side {
    /// Trials that gave a number (1 for a fitted value).
    pub n: usize,
    /// Their mean (the fitted value).
    pub mean: f64,
    /// Their sample sd (for a fitted value: its standard error).
    pub sd: f64,
}

/// One condition of one protocol, compared.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// The protocol.
    pub protocol: String,
    /// The condition, in words.
    pub condition: String,
    /// What is compared (`|heading error|`, `yaw rate`, `plateau torque`).
    pub statistic: String,
    /// Its unit.
    pub unit: String,
    /// Run A.
    pub a: Side,
    /// Run B.
    pub b: Side,
    /// Mean of B less mean of A.
    pub difference: f64,
    /// The 95 % interval of the difference.
    pub interval: Option<(f64, f64)>,
    /// Welch's t (or z for a fitted value), B − A over its standard error.
    pub t: f64,
    /// Its degrees of freedom (infinite for a z-test).
    pub df: f64,
    /// Two-sided p-value.
    pub p: f64,
    /// After Holm's correction over every row tested.
    pub p_holm: f64,
    /// Hedges' g (the difference over the pooled sd, small-sample
    /// corrected); NaN where the pooled sd is zero or for a fitted value.
    pub effect: f64,
    /// Which way is better.
    pub better: Better,
    /// What the comparison found.
    pub finding: Finding,
}

/// One line of provenance: the same item for both runs.
#[derive(Debug, Clone, PartialEq)]
pub struct Provenance {
    /// What it is (`seed`, `campaign`, `robot`, …).
    pub item: String,
    /// Its group: what a difference in it means (`seed`, `campaign`,
    /// `fixtures`, `code`, `station`).
    pub group: &'static str,
    /// Run A's.
    pub a: String,
    /// Run B's.
    pub b: String,
}

impl Provenance {
    /// Whether the two runs agree on it.
    pub fn same(&self) -> bool {
        self.a == self.b
    }
}

/// Two runs compared.
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    /// Run A's directory.
    pub a: PathBuf,
    /// Run B's directory.
    pub b: PathBuf,
    /// Each condition both ran.
    pub rows: Vec<Row>,
    /// Conditions only one of them ran, in words.
    pub unmatched: Vec<String>,
    /// Their provenance, side by side.
    pub provenance: Vec<Provenance>,
    /// What a reader must know before trusting a difference.
    pub warnings: Vec<String>,
}

impl Comparison {
    /// Rows significantly worse in B.
    pub fn regressions(&self) -> Vec<&Row> {
        self.rows
            .iter()
            .filter(|r| r.finding == Finding::Worse)
            .collect()
    }

    /// Rows that differ significantly, either way.
    pub fn significant(&self) -> Vec<&Row> {
        self.rows
            .iter()
            .filter(|r| {
                matches!(
                    r.finding,
                    Finding::Better | Finding::Worse | Finding::Differs
                )
            })
            .collect()
    }
}

/// What a protocol kind's results are compared as: the statistic's name,
/// the value taken of each result, and which way is better.
fn measure_of(kind: &str) -> (&'static str, fn(f64) -> f64, Better) {
    match kind {
        // A heading error of −5° is as far off as +5°: the size counts.
        "closed-loop-battery" => ("heading error size", f64::abs, Better::Lower),
        "tail-step" => ("5 % settling time", |v| v, Better::Lower),
        "turn-path" => ("turn time", |v| v, Better::Lower),
        "slope-friction" => ("friction coefficient", |v| v, Better::Neither),
        _ => ("yaw rate", |v| v, Better::Neither),
    }
}

/// Each (protocol, condition) of a run with its kind, unit and values, in
/// the order the run gave them.
fn conditions(journal: &Journal) -> Vec<(String, String, String, String, Vec<f64>)> {
    let mut out: Vec<(String, String, String, String, Vec<f64>)> = Vec::new();
    for t in journal.trials() {
        let condition = condition_words(t.leg_hz, t.command_deg, t.method.as_deref());
        let at = out
            .iter()
            .position(|c| c.0 == t.protocol && c.1 == condition);
        let at = at.unwrap_or_else(|| {
            out.push((
                t.protocol.clone(),
                condition,
                t.kind.clone(),
                t.unit.clone(),
                Vec::new(),
            ));
            out.len() - 1
        });
        if let Some(v) = t.result.filter(|v| v.is_finite()) {
            out[at].4.push(measure_of(&t.kind).1(v));
        }
    }
    out
}

/// A row of trial results: Welch's test, interval, Hedges' g.
fn trial_row(
    (protocol, condition, kind, unit): (&str, &str, &str, &str),
    a: &[f64],
    b: &[f64],
) -> Row {
    let (statistic, _, better) = measure_of(kind);
    let side = |x: &[f64]| {
        if x.is_empty() {
            Side {
                n: 0,
                mean: f64::NAN,
                sd: f64::NAN,
            }
        } else {
            let d = describe(x);
            Side {
                n: d.n,
                mean: d.mean,
                sd: d.sd,
            }
        }
    };
    let (sa, sb) = (side(a), side(b));
    let difference = sb.mean - sa.mean;
    let mut row = Row {
        protocol: protocol.into(),
        condition: condition.into(),
        statistic: statistic.into(),
        unit: unit.into(),
        a: sa,
        b: sb,
        difference,
        interval: None,
        t: f64::NAN,
        df: f64::NAN,
        p: f64::NAN,
        p_holm: f64::NAN,
        effect: f64::NAN,
        better,
        finding: Finding::NotTested,
    };
    if sa.n < 2 || sb.n < 2 {
        return row;
    }
    let se = (sa.sd * sa.sd / sa.n as f64 + sb.sd * sb.sd / sb.n as f64).sqrt();
    // Results too large to square (a damaged or absurd run) leave no test.
    if !(difference.is_finite() && se.is_finite()) {
        return row;
    }
    if se == 0.0 {
        // Both runs gave one value every time: identical or certainly not.
        row.p = if difference == 0.0 { 1.0 } else { 0.0 };
        row.interval = Some((difference, difference));
        return row;
    }
    // welch_t is of a − b; the comparison reads B against A. A p-value of
    // NaN (no distribution for its degrees of freedom) is no test.
    let test = welch_t(b, a);
    if test.p.is_nan() {
        return row;
    }
    let half = t_quantile(0.975, test.df) * se;
    let pooled = (((sa.n - 1) as f64 * sa.sd * sa.sd + (sb.n - 1) as f64 * sb.sd * sb.sd)
        / (sa.n + sb.n - 2) as f64)
        .sqrt();
    let correction = 1.0 - 3.0 / (4.0 * (sa.n + sb.n) as f64 - 9.0);
    row.t = test.t;
    row.df = test.df;
    row.p = test.p;
    row.interval = Some((difference - half, difference + half));
    row.effect = if pooled > 0.0 {
        difference / pooled * correction
    } else {
        f64::NAN
    };
    row
}

/// Rows of a dyno sweep's fitted values, or why there are none.
fn sweep_rows(a: &Path, b: &Path, protocol: &str) -> Result<Vec<Row>, String> {
    let (fa, fb) = (fitted_motor(a, protocol)?, fitted_motor(b, protocol)?);
    let rpm = std::f64::consts::PI / 30.0;
    let values = |f: &rig_analysis::motor_fit::MotorFit| {
        [
            (f.curve.plateau_torque * 1e3, f.ci95[0] * 1e3),
            (f.curve.knee_speed / rpm, f.ci95[1] / rpm),
            (f.curve.no_load_speed / rpm, f.ci95[2] / rpm),
        ]
    };
    let names = [
        ("plateau torque", "mN·m"),
        ("knee speed", "rpm"),
        ("no-load speed", "rpm"),
    ];
    let z975 = z_quantile(0.975);
    let mut rows = Vec::new();
    for ((name, unit), ((va, ha), (vb, hb))) in
        names.iter().zip(values(&fa).into_iter().zip(values(&fb)))
    {
        // The fit's 95 % half-width over 1.96 is its standard error.
        let (ea, eb) = (ha / z975, hb / z975);
        let se = (ea * ea + eb * eb).sqrt();
        let difference = vb - va;
        let t = difference / se;
        rows.push(Row {
            protocol: protocol.into(),
            condition: "the fitted curve".into(),
            statistic: (*name).into(),
            unit: (*unit).into(),
            a: Side {
                n: 1,
                mean: va,
                sd: ea,
            },
            b: Side {
                n: 1,
                mean: vb,
                sd: eb,
            },
            difference,
            interval: se
                .is_finite()
                .then_some((difference - z975 * se, difference + z975 * se)),
            t,
            df: f64::INFINITY,
            p: if se.is_finite() && se > 0.0 {
                z_two_sided(t)
            } else {
                f64::NAN
            },
            p_holm: f64::NAN,
            effect: f64::NAN,
            better: Better::Neither,
            finding: Finding::NotTested,
        });
    }
    Ok(rows)
}

/// Each run's provenance, item by item.
fn provenance(a: &Journal, b: &Journal) -> Vec<Provenance> {
    let (Some(sa), Some(sb)) = (a.started(), b.started()) else {
        return Vec::new();
    };
    let mut out = vec![
        Provenance {
            item: "seed".into(),
            group: "seed",
            a: sa.seed.to_string(),
            b: sb.seed.to_string(),
        },
        Provenance {
            item: "campaign name".into(),
            group: "campaign",
            a: sa.campaign.clone(),
            b: sb.campaign.clone(),
        },
        Provenance {
            item: "station".into(),
            group: "station",
            a: sa.station.clone(),
            b: sb.station.clone(),
        },
        Provenance {
            item: "git commit".into(),
            group: "code",
            a: sa.git_commit.clone(),
            b: sb.git_commit.clone(),
        },
        Provenance {
            item: "rig version".into(),
            group: "code",
            a: sa.rig_version.clone(),
            b: sb.rig_version.clone(),
        },
    ];
    let mut roles: Vec<&str> = sa.inputs.iter().map(|i| i.role.as_str()).collect();
    for i in &sb.inputs {
        if !roles.contains(&i.role.as_str()) {
            roles.push(&i.role);
        }
    }
    for role in roles {
        let hash = |s: &rig_campaign::record::RunStarted| {
            s.inputs.iter().find(|i| i.role == role).map_or_else(
                || "none".into(),
                |i| i.source_sha256.chars().take(12).collect(),
            )
        };
        out.push(Provenance {
            item: format!("{role} file (sha256)"),
            group: match role {
                "campaign" => "campaign",
                "station" => "station",
                _ => "fixtures",
            },
            a: hash(sa),
            b: hash(sb),
        });
    }
    out
}

/// Compare run B against run A.
pub fn compare(a: &Path, b: &Path) -> Result<Comparison, ReportError> {
    let (ja, jb) = (journal(a)?, journal(b)?);
    for (dir, j) in [(a, &ja), (b, &jb)] {
        rig_campaign::record::files::verify(dir, j).map_err(|why| {
            ReportError::Run(format!(
                "{}: {why}; `rig report {}` rebuilds from the journal what it can",
                dir.display(),
                dir.display()
            ))
        })?;
    }
    let (ca, cb) = (conditions(&ja), conditions(&jb));
    let mut rows = Vec::new();
    let mut unmatched = Vec::new();
    for (protocol, condition, kind, unit, va) in &ca {
        match cb.iter().find(|c| &c.0 == protocol && &c.1 == condition) {
            Some((_, _, kind_b, _, vb)) if kind_b == kind => {
                rows.push(trial_row((protocol, condition, kind, unit), va, vb));
            }
            Some((_, _, kind_b, _, _)) => unmatched.push(format!(
                "{protocol} at {condition}: a {kind} protocol in A, {kind_b} in B"
            )),
            None => unmatched.push(format!("{protocol} at {condition}: only in A")),
        }
    }
    for (protocol, condition, ..) in &cb {
        if !ca.iter().any(|c| &c.0 == protocol && &c.1 == condition) {
            unmatched.push(format!("{protocol} at {condition}: only in B"));
        }
    }
    let mut warnings = Vec::new();
    for sweep in ja.sweeps_done() {
        if jb
            .sweeps_done()
            .iter()
            .any(|s| s.protocol == sweep.protocol)
        {
            match sweep_rows(a, b, &sweep.protocol) {
                Ok(r) => rows.extend(r),
                Err(why) => warnings.push(format!(
                    "the dyno sweep {} is not compared: {why}",
                    sweep.protocol
                )),
            }
        } else {
            unmatched.push(format!("{}: a dyno sweep only in A", sweep.protocol));
        }
    }
    for sweep in jb.sweeps_done() {
        if !ja
            .sweeps_done()
            .iter()
            .any(|s| s.protocol == sweep.protocol)
        {
            unmatched.push(format!("{}: a dyno sweep only in B", sweep.protocol));
        }
    }
    if rows.is_empty() {
        return Err(ReportError::Run(format!(
            "{} and {}: no protocol and condition is in both runs, so there is nothing to compare{}",
            a.display(),
            b.display(),
            if unmatched.is_empty() {
                String::new()
            } else {
                format!(" ({})", unmatched.join("; "))
            }
        )));
    }
    for r in rows.iter().filter(|r| r.p.is_nan()) {
        warnings.push(format!(
            "{} at {} ({}) is not tested: {} results in A and {} in B to compare (each run needs two or more finite values)",
            r.protocol, r.condition, r.statistic, r.a.n, r.b.n
        ));
    }
    if !unmatched.is_empty() {
        warnings.push(format!("not in both runs: {}", unmatched.join("; ")));
    }
    let same_dir = match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    };
    if same_dir {
        warnings.push("run A and run B are the same directory".into());
    }
    // Holm over every row with a p-value: the family is the comparison.
    let tested: Vec<usize> = (0..rows.len()).filter(|&i| !rows[i].p.is_nan()).collect();
    let adjusted = holm(&tested.iter().map(|&i| rows[i].p).collect::<Vec<_>>());
    for (&i, p) in tested.iter().zip(adjusted) {
        let r = &mut rows[i];
        r.p_holm = p;
        r.finding = if p >= ALPHA {
            Finding::NoDifference
        } else {
            match r.better {
                Better::Neither => Finding::Differs,
                Better::Lower if r.difference < 0.0 => Finding::Better,
                Better::Lower => Finding::Worse,
            }
        };
    }
    let provenance = provenance(&ja, &jb);
    let mut differing: Vec<&str> = Vec::new();
    for p in provenance.iter().filter(|p| !p.same()) {
        if !differing.contains(&p.group) {
            differing.push(p.group);
        }
    }
    // A campaign's name alone is not a change to what ran.
    if differing.len() > 1 {
        warnings.push(format!(
            "the runs differ in more than one thing ({}): a difference below cannot be put down to one of them",
            differing.join(", ")
        ));
    }
    for (name, j) in [("A", &ja), ("B", &jb)] {
        if j.started().is_some_and(|s| s.git_commit == "unknown") {
            warnings.push(format!(
                "run {name} does not know the git commit it was built from"
            ));
        }
        let standing = j.standing();
        if standing != rig_campaign::record::Standing::Finished {
            warnings.push(format!(
                "run {name} did not finish: it is compared on the trials it has"
            ));
        }
    }
    Ok(Comparison {
        a: a.to_path_buf(),
        b: b.to_path_buf(),
        rows,
        unmatched,
        provenance,
        warnings,
    })
}

/// A number for the page: four significant digits, `–` for none.
fn shown(v: f64) -> String {
    if v.is_nan() {
        "–".into()
    } else {
        four_digits(v)
    }
}

/// A p-value for the page.
fn p_shown(p: f64) -> String {
    if p.is_nan() {
        "–".into()
    } else if p < 1e-4 {
        "< 0.0001".into()
    } else {
        format!("{p:.4}")
    }
}

/// The comparison as report blocks.
pub fn blocks(c: &Comparison) -> Vec<Block> {
    let name = |p: &Path| {
        p.file_name().map_or_else(
            || p.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        )
    };
    let (a, b) = (name(&c.a), name(&c.b));
    let mut out = vec![Block::Heading(1, format!("Comparison: {b} against {a}"))];
    let significant = c.significant().len();
    let tested = c.rows.iter().filter(|r| !r.p_holm.is_nan()).count();
    out.push(Block::Para(format!(
        "Run A is {}, run B is {}. {} conditions compared, {tested} tested; {significant} differ at the {} % level after Holm's correction across all of them{}. The difference is B − A with its 95 % Welch interval; p is Welch's two-sided t-test (a z-test on a dyno sweep's fitted values, from the fits' 95 % intervals); the effect size is Hedges' g. A closed-loop turn is compared on the size of its heading error, so lower is better; a tail step and a turn path on their times, lower is better; yaw rates, friction and the motor's values have no better way, so a difference there is only \"differs\".",
        c.a.display(),
        c.b.display(),
        c.rows.len(),
        ALPHA * 100.0,
        match c.regressions().len() {
            0 => String::new(),
            n => format!(", {n} of them worse in B"),
        }
    )));
    for w in &c.warnings {
        out.push(Block::Para(format!("Warning: {w}.")));
    }
    out.push(Block::Heading(2, "Results".into()));
    let head: Vec<String> = [
        "protocol",
        "condition",
        "statistic",
        "A n",
        "A mean",
        "A sd",
        "B n",
        "B mean",
        "B sd",
        "B − A",
        "95 % interval",
        "p",
        "p (Holm)",
        "Hedges' g",
        "finding",
    ]
    .map(String::from)
    .to_vec();
    let rows = c
        .rows
        .iter()
        .map(|r| {
            vec![
                r.protocol.clone(),
                r.condition.clone(),
                format!("{} ({})", r.statistic, r.unit),
                r.a.n.to_string(),
                shown(r.a.mean),
                shown(r.a.sd),
                r.b.n.to_string(),
                shown(r.b.mean),
                shown(r.b.sd),
                shown(r.difference),
                r.interval.map_or_else(
                    || "–".into(),
                    |(lo, hi)| format!("{} to {}", shown(lo), shown(hi)),
                ),
                p_shown(r.p),
                p_shown(r.p_holm),
                shown(r.effect),
                r.finding.name().into(),
            ]
        })
        .collect();
    out.push(Block::Table(head, rows));
    if !c.unmatched.is_empty() {
        out.push(Block::Heading(2, "Not compared".into()));
        out.push(Block::Para(format!(
            "Ran in one of the runs only: {}.",
            c.unmatched.join("; ")
        )));
    }
    out.push(Block::Heading(2, "Provenance".into()));
    let head: Vec<String> = ["", "run A", "run B", "same"].map(String::from).to_vec();
    let rows = c
        .provenance
        .iter()
        .map(|p| {
            vec![
                p.item.clone(),
                p.a.clone(),
                p.b.clone(),
                if p.same() { "yes" } else { "no" }.into(),
            ]
        })
        .collect();
    out.push(Block::Table(head, rows));
    out
}

/// The rows as CSV, numbers at full precision.
pub fn csv(c: &Comparison) -> String {
    let head: Vec<String> = [
        "protocol",
        "condition",
        "statistic",
        "unit",
        "n_a",
        "mean_a",
        "sd_a",
        "n_b",
        "mean_b",
        "sd_b",
        "difference",
        "difference_low",
        "difference_high",
        "t",
        "df",
        "p_value",
        "p_holm",
        "hedges_g",
        "finding",
    ]
    .map(String::from)
    .to_vec();
    let n = |v: f64| {
        if v.is_nan() {
            String::new()
        } else {
            v.to_string()
        }
    };
    let rows: Vec<Vec<String>> = c
        .rows
        .iter()
        .map(|r| {
            vec![
                r.protocol.clone(),
                r.condition.clone(),
                r.statistic.clone(),
                r.unit.clone(),
                r.a.n.to_string(),
                n(r.a.mean),
                n(r.a.sd),
                r.b.n.to_string(),
                n(r.b.mean),
                n(r.b.sd),
                n(r.difference),
                r.interval.map_or_else(String::new, |i| n(i.0)),
                r.interval.map_or_else(String::new, |i| n(i.1)),
                n(r.t),
                n(r.df),
                n(r.p),
                n(r.p_holm),
                n(r.effect),
                r.finding.name().to_lowercase(),
            ]
        })
        .collect();
    doc::csv(&head, &rows)
}

/// Whether `path` (which may not exist yet) is `dir` or inside it, by
/// their nearest existing ancestors' real paths.
pub fn inside(path: &Path, dir: &Path) -> bool {
    let Ok(dir) = dir.canonicalize() else {
        return false;
    };
    let absolute = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
    let mut probe = absolute.as_path();
    let mut rest = Vec::new();
    loop {
        if let Ok(real) = probe.canonicalize() {
            let mut full = real;
            full.extend(rest.iter().rev());
            return full.starts_with(&dir);
        }
        match (probe.parent(), probe.file_name()) {
            (Some(parent), Some(name)) => {
                rest.push(name.to_os_string());
                probe = parent;
            }
            _ => return false,
        }
    }
}

/// Write `compare.md`, `compare.html` and `compare.csv` into `out`.
pub fn write_comparison(c: &Comparison, out: &Path) -> Result<Vec<Artifact>, ReportError> {
    // A comparison never writes into the runs it reads.
    if let Some(run) = [&c.a, &c.b].into_iter().find(|run| inside(out, run)) {
        return Err(ReportError::Run(format!(
            "{}: the comparison's folder is inside the run {}; give --out a folder outside both runs",
            out.display(),
            run.display()
        )));
    }
    std::fs::create_dir_all(out).map_err(|e| ReportError::File {
        path: out.to_path_buf(),
        message: e.to_string(),
    })?;
    let blocks = blocks(c);
    let title = match blocks.first() {
        Some(Block::Heading(_, t)) => t.clone(),
        _ => "Comparison".into(),
    };
    let summary = format!(
        "{} conditions, {} differ significantly, {} worse in B",
        c.rows.len(),
        c.significant().len(),
        c.regressions().len()
    );
    let files = [
        ("compare.md", doc::markdown(&blocks), summary.clone()),
        (
            "compare.html",
            doc::html(&title, &blocks),
            "the same as one page".to_string(),
        ),
        ("compare.csv", csv(c), "the rows as data".to_string()),
    ];
    let mut artifacts = Vec::new();
    for (file, text, summary) in files {
        let path = out.join(file);
        std::fs::write(&path, text).map_err(|e| ReportError::File {
            path: path.clone(),
            message: e.to_string(),
        })?;
        artifacts.push(Artifact { path, summary });
    }
    Ok(artifacts)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Welch's interval and Hedges' g on numbers worked by hand: A = 1, 2,
    /// 3 (mean 2, sd 1), B = 2, 4, 6 (mean 4, sd 2). Difference 2; se =
    /// sqrt(1/3 + 4/3) = 1.2910; Welch df = (5/3)^2 / ((1/3)^2/2 + (4/3)^2/2)
    /// = 2.9412; pooled sd = sqrt((2·1 + 2·4)/4) = 1.5811; g = 2/1.5811 ·
    /// (1 − 3/15) = 1.0119.
    #[test]
    fn a_row_has_welchs_interval_and_hedges_g() {
        let r = trial_row(
            ("p", "every trial", "tail-step", "s"),
            &[1.0, 2.0, 3.0],
            &[2.0, 4.0, 6.0],
        );
        assert!((r.difference - 2.0).abs() < 1e-12);
        assert!((r.df - 2.9412).abs() < 1e-4, "{}", r.df);
        let half = t_quantile(0.975, r.df) * (5.0f64 / 3.0).sqrt();
        let (lo, hi) = r.interval.unwrap();
        assert!((lo - (2.0 - half)).abs() < 1e-9 && (hi - (2.0 + half)).abs() < 1e-9);
        assert!((r.effect - 1.0119).abs() < 1e-4, "{}", r.effect);
        assert!(r.t > 0.0, "B is higher: t of B − A is positive");
        assert_eq!(r.better, Better::Lower);
    }

    /// A closed-loop error of −5° is as bad as +5°: the sizes are compared.
    #[test]
    fn closed_loop_errors_compare_by_size() {
        let (_, take, better) = measure_of("closed-loop-battery");
        assert_eq!(take(-5.0), 5.0);
        assert_eq!(better, Better::Lower);
    }

    /// Results too large to square leave no test, and no panic.
    #[test]
    fn absurd_results_are_not_tested() {
        let r = trial_row(
            ("p", "c", "free-fall", "deg/s"),
            &[1.7e308, -1.7e308, 1.7e308],
            &[1.0, 2.0, 3.0],
        );
        assert_eq!(r.finding, Finding::NotTested);
        assert!(r.p.is_nan());
    }

    /// A folder not made yet is inside a run when its nearest existing
    /// ancestor is.
    #[test]
    fn inside_follows_the_nearest_existing_ancestor() {
        let run = std::env::temp_dir().join(format!("rig-inside-{}", std::process::id()));
        std::fs::create_dir_all(run.join("tables")).unwrap();
        assert!(inside(&run.join("tables/new/x"), &run));
        assert!(inside(&run, &run));
        assert!(inside(&run.join("tables/../x.xml"), &run));
        assert!(!inside(&run.join("../elsewhere"), &run));
        std::fs::remove_dir_all(run).ok();
    }

    /// One trial a side is not a test; identical constant sides are p = 1.
    #[test]
    fn too_few_or_constant_samples_are_said_plainly() {
        let r = trial_row(("p", "c", "free-fall", "deg/s"), &[1.0], &[1.0, 2.0]);
        assert_eq!(r.finding, Finding::NotTested);
        assert!(r.p.is_nan());
        let r = trial_row(("p", "c", "free-fall", "deg/s"), &[3.0, 3.0], &[3.0, 3.0]);
        assert_eq!(r.p, 1.0);
    }
}
