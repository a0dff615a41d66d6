//! One writer at a time: `run.lock` in a run directory, held with the
//! operating system's exclusive file lock for as long as a process writes
//! the run, and holding that process's id, host and start time so a second
//! writer is told who is there. The OS drops the lock when its holder dies,
//! so a lock file with a holder written in it but no lock on it was left by
//! a killed process: it is stale and is taken over.
//!
//! The file also keeps the journal's tip (the last line written and its
//! sum), rewritten after every append, so lines cut from the journal's end
//! are noticed: a journal shorter than its tip, or whose line at the tip is
//! another, is refused.

use super::event::LockHolder;
use serde::{Deserialize, Serialize};
use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// The lock's file name inside a run.
pub const LOCK_FILE: &str = "run.lock";

/// The journal's last line as its writer saw it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Tip {
    /// Its line number.
    pub seq: u64,
    /// Its sum.
    pub sum: String,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct LockState {
    holder: Option<LockHolder>,
    tip: Option<Tip>,
}

/// A held lock; released (its holder cleared, its tip kept) when dropped.
#[derive(Debug)]
pub struct RunLock {
    file: File,
    state: LockState,
    /// What to put back on release instead (a reader leaves a stale holder
    /// for the next writer to take over and journal).
    restore: Option<Vec<u8>>,
    /// The holder this lock replaced, when it was stale.
    pub taken_over: Option<LockHolder>,
}

/// Why a run directory could not be locked.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    /// Another process writes the run.
    #[error(
        "{}: the run is being written by process {} on {} since {}; wait for it to end (or stop it), then try again",
        dir.display(), holder.pid, holder.host, holder.since_utc
    )]
    Held {
        /// The run directory.
        dir: PathBuf,
        /// Who holds it.
        holder: LockHolder,
    },
    /// The lock file could not be used.
    #[error("{}: {source}", path.display())]
    Io {
        /// The lock file.
        path: PathBuf,
        /// What failed.
        source: std::io::Error,
    },
}

/// This machine's name, for the lock file.
fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .or_else(|_| std::fs::read_to_string("/etc/hostname"))
        .map(|s| s.trim().to_string())
        .ok()
        .filter(|s| !s.is_empty())
        .or_else(|| std::env::var("HOSTNAME").ok())
        .unwrap_or_else(|| "unknown host".into())
}

fn read_text(file: &mut File) -> String {
    let mut text = String::new();
    if file.seek(SeekFrom::Start(0)).is_ok() {
        // The state is short; more than this is not one of ours.
        let _ = file.take(4096).read_to_string(&mut text);
    }
    text
}

fn parse_state(text: &str) -> LockState {
    serde_json::from_str(text.trim())
        .or_else(|_| {
            serde_json::from_str::<LockHolder>(text.trim()).map(|h| LockState {
                holder: Some(h),
                tip: None,
            })
        })
        .unwrap_or_default()
}

fn write_state(file: &mut File, state: &LockState) -> std::io::Result<()> {
    let text = serde_json::to_string(state).expect("lock state serialises") + "\n";
    file.seek(SeekFrom::Start(0))?;
    file.write_all(text.as_bytes())?;
    file.set_len(text.len() as u64)
}

/// The journal tip a run directory's lock file records, if any.
pub fn recorded_tip(dir: &Path) -> Option<Tip> {
    let text = std::fs::read_to_string(dir.join(LOCK_FILE)).ok()?;
    parse_state(&text).tip
}

impl RunLock {
    /// Lock `dir` to read it whole (a report): writers are kept out, and
    /// on release the file is left as it was found.
    pub fn acquire_to_read(dir: &Path) -> Result<RunLock, LockError> {
        let mut lock = Self::acquire(dir)?;
        let found = LockState {
            holder: lock.taken_over.clone(),
            tip: lock.state.tip.clone(),
        };
        lock.restore = Some(
            (serde_json::to_string(&found).expect("lock state serialises") + "\n").into_bytes(),
        );
        Ok(lock)
    }

    /// Lock `dir` for this process, or say who has it.
    pub fn acquire(dir: &Path) -> Result<RunLock, LockError> {
        let path = dir.join(LOCK_FILE);
        let io = |source| LockError::Io {
            path: path.clone(),
            source,
        };
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(io)?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                let holder = parse_state(&read_text(&mut file))
                    .holder
                    .unwrap_or(LockHolder {
                        pid: 0,
                        host: "an unknown host".into(),
                        since_utc: "an unknown time".into(),
                    });
                return Err(LockError::Held {
                    dir: dir.to_path_buf(),
                    holder,
                });
            }
            Err(TryLockError::Error(e)) => return Err(io(e)),
        }
        let found = parse_state(&read_text(&mut file));
        let state = LockState {
            holder: Some(LockHolder {
                pid: std::process::id(),
                host: host_name(),
                since_utc: crate::store::utc_iso(std::time::SystemTime::now()),
            }),
            tip: found.tip,
        };
        write_state(&mut file, &state).map_err(io)?;
        file.sync_data().map_err(io)?;
        Ok(RunLock {
            file,
            state,
            restore: None,
            taken_over: found.holder,
        })
    }

    /// Note the journal's new last line. Not synced: the line itself was,
    /// so after a crash the tip on disk is never ahead of the journal.
    pub fn note_tip(&mut self, seq: u64, sum: &str) {
        self.state.tip = Some(Tip {
            seq,
            sum: sum.to_string(),
        });
        let _ = write_state(&mut self.file, &self.state);
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        // No holder means "released cleanly"; the file itself stays, so
        // nobody can lock a new inode while another holds the old one.
        match self.restore.take() {
            Some(bytes) => {
                let _ = self.file.seek(SeekFrom::Start(0));
                let _ = self.file.write_all(&bytes);
                let _ = self.file.set_len(bytes.len() as u64);
            }
            None => {
                self.state.holder = None;
                let _ = write_state(&mut self.file, &self.state);
            }
        }
        let _ = self.file.sync_data();
        let _ = self.file.unlock();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("rig-lock-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn a_second_writer_is_refused_with_the_holder_named() {
        let dir = scratch("second");
        let first = RunLock::acquire(&dir).unwrap();
        assert!(first.taken_over.is_none());
        let e = RunLock::acquire(&dir).unwrap_err().to_string();
        assert!(
            e.contains(&format!("process {}", std::process::id())),
            "{e}"
        );
        drop(first);
        let again = RunLock::acquire(&dir).unwrap();
        assert!(again.taken_over.is_none(), "a clean release is not stale");
        drop(again);
        std::fs::remove_dir_all(dir).ok();
    }

    #[test]
    fn a_lock_left_by_a_dead_process_is_taken_over() {
        let dir = scratch("stale");
        let dead = LockHolder {
            pid: 4_000_000,
            host: "bench-pc".into(),
            since_utc: "2026-12-01T09:00:00Z".into(),
        };
        std::fs::write(
            dir.join(LOCK_FILE),
            serde_json::to_string(&dead).unwrap() + "\n",
        )
        .unwrap();
        let lock = RunLock::acquire(&dir).unwrap();
        assert_eq!(lock.taken_over, Some(dead));
        drop(lock);
        std::fs::remove_dir_all(dir).ok();
    }
}
