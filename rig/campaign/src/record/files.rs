//! The data files a run vouches for: each one's SHA-256 is journaled when it
//! is written (`file_written`), and before a run is resumed or reported each
//! is checked. One that is missing or changed is rebuilt from the journal
//! where the journal holds its data (`results.csv`, a sweep's readings),
//! and refused otherwise (a trial's telemetry lives only in its file).

use super::{Journal, sha256_hex};
use crate::plan::{Campaign, ProtocolSpec};
use crate::results::results_csv;
use crate::store::write_atomic;
use crate::sweep_run::{readings_csv, readings_file, readings_of};
use std::path::Path;

/// The bytes the journal can rebuild `path` from, if it can.
fn rebuild(path: &str, journal: &Journal, campaign: &Campaign) -> Option<Vec<u8>> {
    if path == "results.csv" {
        return Some(results_csv(campaign, journal));
    }
    campaign.protocols.iter().find_map(|p| match &p.spec {
        ProtocolSpec::DynoSweep(sweep) if readings_file(&p.name) == path => {
            let points = journal.dyno_points(&p.name);
            readings_of(&points).map(|r| readings_csv(sweep, &r))
        }
        _ => None,
    })
}

/// A data file's bytes, or what is wrong with it: only a regular file is
/// read (a FIFO or a device put in its place would block or never end).
fn read_data(path: &Path) -> Result<Vec<u8>, &'static str> {
    match std::fs::metadata(path) {
        Ok(m) if m.is_file() => std::fs::read(path).map_err(|_| "cannot be read"),
        Ok(_) => Err("is not a regular file"),
        Err(_) => Err("is missing"),
    }
}

/// Check every data file of the run in `dir` against its journaled hash
/// without changing anything (for readers such as `rig compare`): says
/// which are missing or changed.
pub fn verify(dir: &Path, journal: &Journal) -> Result<(), String> {
    let mut wrong = Vec::new();
    for (line, file) in journal.files() {
        let state = match read_data(&dir.join(&file.path)) {
            Ok(bytes) if sha256_hex(&bytes) == file.sha256 => continue,
            Ok(_) => "has changed since it was written",
            Err(state) => state,
        };
        wrong.push(format!("{} {state} (journal line {line})", file.path));
    }
    if wrong.is_empty() {
        Ok(())
    } else {
        Err(wrong.join("; "))
    }
}

/// Check every data file of the run in `dir`; returns a note for each one
/// rebuilt, or says which cannot be and why.
pub fn check(dir: &Path, journal: &Journal, campaign: &Campaign) -> Result<Vec<String>, String> {
    let mut notes = Vec::new();
    let mut refused = Vec::new();
    for (line, file) in journal.files() {
        let path = dir.join(&file.path);
        let state = match read_data(&path) {
            Ok(bytes) if sha256_hex(&bytes) == file.sha256 => continue,
            Ok(_) => "has changed since it was written",
            Err(state) => state,
        };
        match rebuild(&file.path, journal, campaign) {
            Some(bytes) if sha256_hex(&bytes) == file.sha256 => {
                write_atomic(&path, &bytes).map_err(|e| format!("{}: {e}", path.display()))?;
                notes.push(format!(
                    "{} {state}; it was rebuilt from the journal, byte for byte as recorded",
                    file.path
                ));
            }
            Some(_) => refused.push(format!(
                "{} {state} (journal line {line} recorded SHA-256 {}…), and what the journal holds does not rebuild it exactly",
                file.path,
                &file.sha256[..12]
            )),
            None => refused.push(format!(
                "{} {state} (journal line {line} recorded SHA-256 {}…); its data is kept only in that file, so it cannot be rebuilt: restore it from a backup, or start a new run",
                file.path,
                &file.sha256[..12]
            )),
        }
    }
    if refused.is_empty() {
        Ok(notes)
    } else {
        Err(refused.join("; "))
    }
}
