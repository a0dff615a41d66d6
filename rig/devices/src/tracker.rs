//! The `Tracker` trait (position on the floor) and its file backend.
//!
//! A tracker gives each trial's path: frames of time, position and heading,
//! aligned with the robot's telemetry by a sync event the protocol creates
//! (the telemetry start; on a real bench an LED the operator films, or a
//! clap) and that the tracker's frames mark. Backends:
//! - [`FileTracker`]: a lab's video-tracking exports, one file per trial in
//!   the format of docs/tracker-format.md (`rig_wire::tracker`);
//! - the emulated camera over the twin (`rig_emulator::tracker`, joined to
//!   this trait by `campaign`);
//! - a live motion-capture stream (OptiTrack NatNet, Vicon DataStream) is
//!   the extension point: no well-kept Rust crate speaks either today, so a
//!   lab with one implements this trait over its SDK's stream, marking the
//!   frame nearest `mark_sync`'s call.

use rig_wire::tracker::{Track, TrackError, parse_track};
use std::future::Future;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Largest tracker file read, bytes: 500 frames/s for an hour at ~40 bytes
/// a row is 72 MB; a trial is seconds.
pub const MAX_TRACK_BYTES: u64 = 64 << 20;

/// A tracker that failed.
#[derive(Debug, Error)]
pub enum TrackerError {
    /// A trial's file is not there, or not a file.
    #[error("tracker: {path}: {message}")]
    File {
        /// The file.
        path: PathBuf,
        /// What is wrong, and what would do.
        message: String,
    },
    /// A trial's file is there but not a track.
    #[error("tracker: {path}: {source}")]
    Format {
        /// The file.
        path: PathBuf,
        /// Why.
        source: TrackError,
    },
    /// The tracker has no track for the trial (an emulated camera that saw
    /// nothing, a stream that dropped).
    #[error("tracker: trial {trial}: {message}")]
    NoTrack {
        /// The trial.
        trial: usize,
        /// Why.
        message: String,
    },
}

/// Something that sees where the robot is on the floor.
pub trait Tracker {
    /// What it is, for messages and the journal.
    fn describe(&self) -> String;
    /// The sync event happens now: the protocol calls this as it starts the
    /// robot's telemetry. A file backend has it marked in the file already.
    fn mark_sync(&mut self, trial: usize) -> impl Future<Output = Result<(), TrackerError>> + Send;
    /// The trial's track, once the trial has ended.
    fn take_track(
        &mut self,
        trial: usize,
    ) -> impl Future<Output = Result<Track, TrackerError>> + Send;
}

/// A lab's exports: `DIR/trial-NNNN.csv` for trial NNNN (from 0, four
/// digits), each with its sync frame marked.
#[derive(Debug, Clone)]
pub struct FileTracker {
    dir: PathBuf,
}

impl FileTracker {
    /// Exports in `dir`.
    pub fn new(dir: impl Into<PathBuf>) -> Self {
        FileTracker { dir: dir.into() }
    }

    /// The file of `trial`.
    pub fn path_of(&self, trial: usize) -> PathBuf {
        self.dir.join(format!("trial-{trial:04}.csv"))
    }
}

/// Read a tracker file: a regular file of at most [`MAX_TRACK_BYTES`],
/// parsed as docs/tracker-format.md says.
pub fn read_track_file(path: &Path) -> Result<Track, TrackerError> {
    let fail = |message: String| TrackerError::File {
        path: path.to_path_buf(),
        message,
    };
    let meta = std::fs::metadata(path).map_err(|e| fail(e.to_string()))?;
    if !meta.is_file() {
        return Err(fail("not a regular file".into()));
    }
    if meta.len() > MAX_TRACK_BYTES {
        return Err(fail(format!(
            "{} bytes, over the limit of {MAX_TRACK_BYTES}: split the track",
            meta.len()
        )));
    }
    let mut text = String::new();
    std::io::Read::read_to_string(
        &mut std::io::Read::take(
            std::fs::File::open(path).map_err(|e| fail(e.to_string()))?,
            MAX_TRACK_BYTES + 1,
        ),
        &mut text,
    )
    .map_err(|e| fail(format!("not UTF-8 text: {e}")))?;
    if text.len() as u64 > MAX_TRACK_BYTES {
        return Err(fail(format!(
            "grew over the limit of {MAX_TRACK_BYTES} bytes while it was read"
        )));
    }
    parse_track(&text).map_err(|source| TrackerError::Format {
        path: path.to_path_buf(),
        source,
    })
}

impl Tracker for FileTracker {
    fn describe(&self) -> String {
        format!("tracker files in {}", self.dir.display())
    }

    async fn mark_sync(&mut self, _trial: usize) -> Result<(), TrackerError> {
        Ok(())
    }

    async fn take_track(&mut self, trial: usize) -> Result<Track, TrackerError> {
        read_track_file(&self.path_of(trial))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn a_trials_file_is_read_and_a_missing_or_odd_one_named() {
        let dir = std::env::temp_dir().join(format!("rig-tracker-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(
            dir.join("trial-0000.csv"),
            "time_s,x_m,y_m,sync\n0,0,0,1\n0.01,0.003,0,\n0.02,0.006,0,\n",
        )
        .unwrap();
        std::fs::write(
            dir.join("trial-0001.csv"),
            "time_s,x_m,y_m\n0,0,0\n1,0,0\n2,0,0\n",
        )
        .unwrap();
        std::fs::create_dir_all(dir.join("trial-0002.csv")).unwrap();
        let mut tracker = FileTracker::new(&dir);
        assert_eq!(tracker.take_track(0).await.unwrap().frames.len(), 3);
        let e = tracker.take_track(1).await.unwrap_err().to_string();
        assert!(e.contains("trial-0001.csv: no sync mark"), "{e}");
        let e = tracker.take_track(2).await.unwrap_err().to_string();
        assert!(e.ends_with("not a regular file"), "{e}");
        let e = tracker.take_track(3).await.unwrap_err().to_string();
        assert!(e.contains("trial-0003.csv"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
