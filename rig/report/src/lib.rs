//! `rig-report`: what a finished run leaves behind for the researcher, at
//! the top of the flow under the command line. It reads the run directory,
//! asks `analysis` for the numbers, and writes the results beside the data.
//!
//! - [`motor`]: a dyno sweep's fitted motor file and its Fig. 5 data.
//! - [`lab`]: the lab report (Markdown, HTML, SVG figures, CSV tables).
//! - [`paper`]: the paper's published numbers and the rules that judge them.
//! - [`stability`]: each claim's verdicts over a sweep of seeds.
//! - [`limits`]: the judge of a campaign's acceptance limits.
//! - [`junit`]: the limits and claims as JUnit XML for CI systems.

pub mod compare;
pub mod doc;
mod evidence;
pub mod junit;
pub mod lab;
pub mod limits;
pub mod motor;
pub mod paper;
mod paths;
mod sections;
pub mod stability;
pub mod svg;
mod tables;
mod verdicts;

use rig_campaign::record::Journal;
use rig_campaign::record::lock::RunLock;
use rig_campaign::store::Durability;
use std::path::{Path, PathBuf};

/// A report that could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// Not a run directory.
    #[error("{}: not a run directory (no journal.jsonl); give a folder that rig run made", .0.display())]
    NotARun(PathBuf),
    /// The run cannot be reported (damaged, locked, inputs changed).
    #[error("{0}")]
    Run(String),
    /// A file of the run could not be read or written.
    #[error("{}: {message}", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

/// One file written, and a line to say what it holds.
#[derive(Debug, Clone, PartialEq)]
pub struct Artifact {
    /// The file.
    pub path: PathBuf,
    /// What it holds, for the summary.
    pub summary: String,
}

/// The journal of the run in `dir`, verified.
pub fn journal(dir: &Path) -> Result<Journal, ReportError> {
    Journal::read(dir).map_err(|e| ReportError::Run(e.to_string()))
}

/// Write everything a run's data supports; returns what was written. The
/// run is read from its own copies (campaign, station, claims), its data
/// files are checked against their journaled hashes (rebuilt from the
/// journal where it can, refused where it cannot), and nothing here depends
/// on the time it runs, so reporting twice writes the same files.
pub fn finish_run(dir: &Path) -> Result<Vec<Artifact>, ReportError> {
    finish_run_with(dir, Durability::EachStep)
}

/// [`finish_run`], the report's files written with `durability` (a sweep's
/// cell syncs its run once, report included, with `AtEnd`).
pub fn finish_run_with(dir: &Path, durability: Durability) -> Result<Vec<Artifact>, ReportError> {
    if !dir.join(rig_campaign::record::JOURNAL).is_file() {
        return Err(ReportError::NotARun(dir.to_path_buf()));
    }
    // Writers are kept out while the report reads; a stale lock is left for
    // the next writer to take over and journal.
    let _lock = RunLock::acquire_to_read(dir).map_err(|e| ReportError::Run(e.to_string()))?;
    let run = rig_campaign::load_run(dir).map_err(|e| ReportError::Run(e.to_string()))?;
    let mut artifacts = Vec::new();
    let rebuilt = rig_campaign::record::files::check(dir, &run.journal, &run.campaign)
        .map_err(|e| ReportError::Run(format!("{}: {e}", dir.display())))?;
    for note in rebuilt {
        artifacts.push(Artifact {
            path: dir.to_path_buf(),
            summary: note,
        });
    }
    let claims = match &run.claims {
        Some(text) => paper::parse_claims(text).map_err(|e| ReportError::File {
            path: dir.join(rig_campaign::record::inputs::CLAIMS),
            message: e.to_string(),
        })?,
        None => paper::claims(),
    };
    for sweep in run.journal.sweeps_done() {
        artifacts.extend(motor::write_fit(
            dir,
            &sweep.protocol,
            sweep.device.as_deref().unwrap_or(""),
        )?);
    }
    artifacts.extend(lab::write_report(dir, run.journal, &claims, durability)?);
    Ok(artifacts)
}

/// Failing test cases of a JUnit file, by suite.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct JunitFailures {
    /// Limit checks that failed, and a run that did not finish: these set
    /// the exit status.
    pub limits: usize,
    /// Held-out predictions inconsistent with the paper.
    pub claims: usize,
}

/// Write the JUnit XML of the run in `dir` to `path` (limits as journaled,
/// claims as its report judges them); returns how many cases failed.
pub fn write_junit(dir: &Path, path: &Path) -> Result<JunitFailures, ReportError> {
    if !dir.join(rig_campaign::record::JOURNAL).is_file() {
        return Err(ReportError::NotARun(dir.to_path_buf()));
    }
    if compare::inside(path, dir) {
        return Err(ReportError::File {
            path: path.to_path_buf(),
            message: format!(
                "inside the run directory {}, whose files it could overwrite; give a file outside it",
                dir.display()
            ),
        });
    }
    let journal = journal(dir)?;
    let claims = limits::run_claims(dir).map_err(ReportError::Run)?;
    let text = junit::junit_xml(dir, &journal, &claims);
    let failing = |suite: &str| {
        let body = text
            .split("<testsuite ")
            .find(|s| s.contains(&format!(": {suite}\"")))
            .unwrap_or("");
        body.matches("<failure ").count() + body.matches("<error ").count()
    };
    let failed = JunitFailures {
        limits: failing("limits"),
        claims: failing("claims"),
    };
    std::fs::write(path, text).map_err(|e| ReportError::File {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    Ok(failed)
}
