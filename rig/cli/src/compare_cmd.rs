//! `rig compare RUN_A RUN_B`: the command line of rig-report's run-against-
//! run comparison (issue 17). Prints the rows that matter as a table, the
//! warnings, and where the Markdown, HTML and CSV went; `--fail-if-worse`
//! makes a significant regression in run B exit 1, for a lab's CI.

use crate::table::Table;
use anyhow::{Context, Result};
use rig_report::compare::{Finding, compare, write_comparison};
use std::path::PathBuf;
use std::process::ExitCode;

/// Options of `rig compare`.
#[derive(Debug, clap::Args)]
pub struct CompareArgs {
    /// The run compared against (the reference).
    run_a: PathBuf,
    /// The run compared (the change).
    run_b: PathBuf,
    /// Where compare.md, compare.html and compare.csv go (default:
    /// compare-A-vs-B in the current folder, A and B the runs' folder
    /// names).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Exit 1 when run B is significantly worse than run A on any
    /// condition (after Holm's correction, at the 5 % level).
    #[arg(long)]
    fail_if_worse: bool,
}

/// Compare two runs.
pub fn run(args: CompareArgs) -> Result<ExitCode> {
    let c = compare(&args.run_a, &args.run_b)?;
    let folder = |p: &PathBuf| {
        p.file_name()
            .map_or_else(|| "run".into(), |n| n.to_string_lossy().into_owned())
    };
    let out = args.out.clone().unwrap_or_else(|| {
        PathBuf::from(format!(
            "compare-{}-vs-{}",
            folder(&args.run_a),
            folder(&args.run_b)
        ))
    });
    let mut t = Table::new(&[
        "protocol",
        "condition",
        "statistic",
        "A mean",
        "B mean",
        "B − A (95 %)",
        "p (Holm)",
        "finding",
    ]);
    let g = |v: f64| {
        if v.is_nan() {
            "–".to_string()
        } else {
            rig_report::limits::four_digits(v)
        }
    };
    for r in &c.rows {
        t.row(vec![
            r.protocol.clone(),
            r.condition.clone(),
            format!("{} ({})", r.statistic, r.unit),
            g(r.a.mean),
            g(r.b.mean),
            match r.interval {
                Some((lo, hi)) => format!("{} ({} to {})", g(r.difference), g(lo), g(hi)),
                None => g(r.difference),
            },
            if r.p_holm.is_nan() {
                "–".into()
            } else {
                format!("{:.4}", r.p_holm)
            },
            r.finding.name().into(),
        ]);
    }
    print!("{}", t.render());
    for w in &c.warnings {
        eprintln!("rig compare: warning: {w}");
    }
    let artifacts = write_comparison(&c, &out)
        .with_context(|| format!("writing the comparison into {}", out.display()))?;
    for a in &artifacts {
        println!("{}: {}", a.path.display(), a.summary);
    }
    let worse = c.regressions();
    if worse.is_empty() {
        return Ok(ExitCode::SUCCESS);
    }
    for r in &worse {
        eprintln!(
            "rig compare: worse in B: {} at {}: {} {} against {} {} (p {:.4} after Holm)",
            r.protocol,
            r.condition,
            r.statistic,
            g(r.b.mean),
            g(r.a.mean),
            r.unit,
            r.p_holm
        );
    }
    debug_assert!(worse.iter().all(|r| r.finding == Finding::Worse));
    Ok(ExitCode::from(u8::from(args.fail_if_worse)))
}
