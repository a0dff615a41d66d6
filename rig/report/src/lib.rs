//! `rig-report`: what a finished run leaves behind for the researcher, at
//! the top of the flow under the command line. It reads the run directory,
//! asks `analysis` for the numbers, and writes the results beside the data.
//!
//! - [`motor`]: a dyno sweep's fitted motor file and its Fig. 5 data.
//! - [`lab`]: the lab report (Markdown, HTML, SVG figures, CSV tables).
//! - [`paper`]: the paper's published numbers and the rules that judge them.
//! - [`stability`]: each claim's verdicts over a sweep of seeds.

pub mod doc;
mod evidence;
pub mod lab;
pub mod motor;
pub mod paper;
mod sections;
pub mod stability;
pub mod svg;
mod verdicts;

use std::path::{Path, PathBuf};

/// A report that could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// Not a run directory.
    #[error("{}: not a run directory (no journal.jsonl); give a folder that rig run made", .0.display())]
    NotARun(PathBuf),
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

/// The journal's events, in order.
pub fn journal(dir: &Path) -> Result<Vec<serde_json::Value>, ReportError> {
    let path = dir.join(rig_campaign::store::JOURNAL);
    if !path.is_file() {
        return Err(ReportError::NotARun(dir.to_path_buf()));
    }
    rig_campaign::runner::read_journal(dir).map_err(|e| ReportError::File {
        path,
        message: e.to_string(),
    })
}

/// Write everything a run's data supports; returns what was written.
pub fn finish_run(dir: &Path) -> Result<Vec<Artifact>, ReportError> {
    let events = journal(dir)?;
    let mut artifacts = Vec::new();
    for e in &events {
        if e["event"] == "protocol_done" && e["kind"] == "dyno-sweep" {
            let protocol = e["protocol"].as_str().unwrap_or("dyno-sweep");
            let device = e["device"].as_str().unwrap_or("");
            artifacts.extend(motor::write_fit(dir, protocol, device)?);
        }
    }
    artifacts.extend(lab::write_report(dir)?);
    Ok(artifacts)
}
