//! One writer at a time: `run.lock` in a run directory, held with the
//! operating system's exclusive file lock for as long as a process writes
//! the run, and holding that process's id, host and start time so a second
//! writer is told who is there. The OS drops the lock when its holder dies,
//! so a lock file with a holder written in it but no lock on it was left by
//! a killed process: it is stale and is taken over.

use super::event::LockHolder;
use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// The lock's file name inside a run.
pub const LOCK_FILE: &str = "run.lock";

/// A held lock; released (and emptied) when dropped.
#[derive(Debug)]
pub struct RunLock {
    file: File,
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

fn read_holder(file: &mut File) -> Option<LockHolder> {
    let mut text = String::new();
    file.seek(SeekFrom::Start(0)).ok()?;
    // A holder line is short; more than this is not one of ours.
    file.take(4096).read_to_string(&mut text).ok()?;
    serde_json::from_str(text.trim()).ok()
}

impl RunLock {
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
                let holder = read_holder(&mut file).unwrap_or(LockHolder {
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
        let taken_over = read_holder(&mut file);
        let me = LockHolder {
            pid: std::process::id(),
            host: host_name(),
            since_utc: crate::store::utc_iso(std::time::SystemTime::now()),
        };
        file.set_len(0).map_err(io)?;
        file.seek(SeekFrom::Start(0)).map_err(io)?;
        writeln!(
            file,
            "{}",
            serde_json::to_string(&me).expect("holder serialises")
        )
        .map_err(io)?;
        file.sync_data().map_err(io)?;
        Ok(RunLock { file, taken_over })
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        // An empty lock file means "released cleanly"; the file itself stays,
        // so nobody can lock a new inode while another holds the old one.
        let _ = self.file.set_len(0);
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
