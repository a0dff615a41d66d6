//! `rig-sweep`: a campaign run many times, over seeds and over a grid of
//! robot parameters, above the campaign runner and the report. A sweep file
//! ([`file`]) names the campaign, the station, the seeds and the grid; its
//! cells ([`plan`]) are ordinary runs on the emulated station, each in its
//! own folder with its own robot and station files; a shard is every N-th
//! cell, run and resumed like any run ([`shard`]); [`merge`] gathers the
//! finished cells of any shards, in any order, into one table and one
//! stability report per design point, the same bytes whatever the sharding.
//! A scheduler (Slurm) is an adapter that runs shards; nothing here knows it.

pub mod design;
pub mod file;
pub mod merge;
pub mod plan;
pub mod shard;

pub use file::{Sweep, load_sweep};
pub use plan::{Cell, cells};

/// An error of a sweep, with the file, cell or folder it concerns.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// The sweep file, or a file it names, is invalid.
    #[error(transparent)]
    Fixture(#[from] rig_campaign::FixtureError),
    /// A cell's files could not be made.
    #[error("cell {cell}: {message}")]
    Cell {
        /// The cell.
        cell: String,
        /// What went wrong.
        message: String,
    },
    /// A run failed.
    #[error("cell {cell}: {error}")]
    Run {
        /// The cell.
        cell: String,
        /// The run's error.
        error: String,
    },
    /// Reading or writing a file.
    #[error("{path}: {error}")]
    Io {
        /// The file or folder.
        path: std::path::PathBuf,
        /// What went wrong.
        error: std::io::Error,
    },
    /// Anything else, said in words.
    #[error("{0}")]
    Other(String),
}

/// `Io` for `path`.
pub(crate) fn io(path: &std::path::Path) -> impl Fn(std::io::Error) -> SweepError + '_ {
    move |error| SweepError::Io {
        path: path.to_path_buf(),
        error,
    }
}
