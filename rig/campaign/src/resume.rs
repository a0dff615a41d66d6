//! What a run directory holds to be gone on with, reported or re-run: its
//! own campaign, station and claims (the copies it made when it started),
//! verified against the hashes its start document recorded, and the seed it
//! ran with. `rig run --resume`, `rig report` and the daemon all come
//! through [`load_run`], from any folder and on a copied run directory.

use crate::plan::{Campaign, load_campaign};
use crate::record::Journal;
use crate::record::inputs::{self, CAMPAIGN, STATION};
use crate::runner::RunError;
use crate::station::{Station, load_station};
use std::path::Path;

/// A run directory's own inputs.
#[derive(Debug, Clone)]
pub struct RecordedRun {
    /// The campaign, from the run's copy.
    pub campaign: Campaign,
    /// The station, from the run's copy (its fixture paths point inside).
    pub station: Station,
    /// The seed the run started with.
    pub seed: u64,
    /// The claims the run kept, for its report.
    pub claims: Option<String>,
    /// The journal as it stood when read.
    pub journal: Journal,
}

/// Load and check a run directory's own campaign and station.
pub fn load_run(dir: &Path) -> Result<RecordedRun, RunError> {
    let journal = Journal::read(dir)?;
    let start = journal.require_start(dir)?;
    let refuse = |message: String| RunError::Resume {
        dir: dir.to_path_buf(),
        message,
    };
    inputs::verify(dir, &start.inputs).map_err(refuse)?;
    let campaign = load_campaign(&dir.join(CAMPAIGN))
        .map_err(|e| refuse(format!("the run's campaign copy: {e}")))?;
    let station = load_station(&dir.join(STATION))
        .map_err(|e| refuse(format!("the run's station copy: {e}")))?;
    Ok(RecordedRun {
        seed: start.seed,
        claims: inputs::claims_text(dir, &start.inputs),
        campaign,
        station,
        journal,
    })
}
