//! The run store: `runs/<campaign>-<UTC time>-<id>/`, holding copies of
//! every input (see `record::inputs`), an append-only journal of typed,
//! checksummed and chained events (`record`), each on disk before the run
//! moves on, and the data files, each of which appears complete or not at
//! all (written aside, then renamed, then the folder synced) with its hash
//! journaled. The files of trials run in parallel are made durable in
//! groups (`parallel`): placed, then synced together, before any entry
//! names them. One process writes a run at a time (`record::lock`).
//! A run that can be taken again exactly (a sweep's cell, in virtual time)
//! may instead be written without syncs and made durable once, as a whole,
//! at its end ([`Durability::AtEnd`], [`sync_run`]).

use crate::record::chain::encode;
use crate::record::lock::{LockError, RunLock};
use crate::record::{
    Event, FileWritten, JOURNAL, Journal, LockHolder, RecordError, TornLine, sha256_hex,
};
use std::collections::BTreeSet;
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

/// The environment variable that makes a run die (abort, like SIGKILL:
/// nothing is cleaned up and no stop is sent) right after it has journaled
/// this many events, or, as `N:torn`, half-way through writing the next one.
/// It is fault injection for crash-and-resume tests, honoured only on a
/// virtual-time (all-emulated) station.
pub const CRASH_AFTER_EVENTS: &str = "RIG_CRASH_AFTER_EVENTS";

/// When a run's journal lines and data files reach the disk.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Durability {
    /// Each journal line, and each file before the line that names it, is
    /// on disk before the run moves on: a run on hardware cannot be taken
    /// again, so nothing it took may be lost to a power cut.
    #[default]
    EachStep,
    /// Written in order but not synced while the run goes; the caller makes
    /// the run durable as a whole at its end ([`sync_run`]). Only for runs
    /// that can be taken again exactly (a sweep's cells: emulated, virtual
    /// time, seeded). A killed process loses nothing this way (the kernel
    /// holds what was written); a power cut or a kernel crash can lose or
    /// damage the run in progress, which must then be run again.
    AtEnd,
}

/// An open run directory, locked for this process.
pub struct RunStore {
    dir: PathBuf,
    journal: File,
    seq: u64,
    prev: String,
    lock: RunLock,
    crash: Option<(u64, bool)>,
    written_here: u64,
    /// The journal's length after its last whole line.
    good_len: u64,
    /// Set when a failed append could not be cut back: nothing more is
    /// appended, so the damage stays a torn last line.
    poisoned: bool,
    /// Whether one `syncfs` makes a group of files durable here.
    syncfs: bool,
    durability: Durability,
}

/// A run directory that cannot be written.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// What failed.
        source: std::io::Error,
    },
    /// Another process writes the run.
    #[error(transparent)]
    Lock(#[from] LockError),
    /// The journal is damaged.
    #[error(transparent)]
    Record(#[from] RecordError),
}

fn io_at(path: &Path) -> impl Fn(std::io::Error) -> StoreError + '_ {
    move |source| StoreError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Civil date and time (UTC) of `t`: (year, month, day, hour, minute, second).
fn civil(t: SystemTime) -> (i64, u32, u32, u32, u32, u32) {
    let secs = t.duration_since(UNIX_EPOCH).map_or(0, |d| d.as_secs()) as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Howard Hinnant's days-to-civil.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let month = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let year = yoe + era * 400 + i64::from(month <= 2);
    (
        year,
        month,
        day,
        (rem / 3600) as u32,
        (rem % 3600 / 60) as u32,
        (rem % 60) as u32,
    )
}

/// `20261213T101500Z`: sortable, safe in a folder name.
pub fn utc_stamp(t: SystemTime) -> String {
    let (y, mo, d, h, mi, s) = civil(t);
    format!("{y:04}{mo:02}{d:02}T{h:02}{mi:02}{s:02}Z")
}

/// `2026-12-13T10:15:00Z`.
pub fn utc_iso(t: SystemTime) -> String {
    let (y, mo, d, h, mi, s) = civil(t);
    format!("{y:04}-{mo:02}-{d:02}T{h:02}:{mi:02}:{s:02}Z")
}

/// Flush a folder's entries (a rename inside it) to disk.
fn sync_dir(dir: &Path) -> std::io::Result<()> {
    // Folders cannot be opened for syncing on every platform; where they
    // can (Linux, macOS) this makes the rename durable.
    match File::open(dir) {
        Ok(f) => f.sync_all().or(Ok(())),
        Err(_) => Ok(()),
    }
}

fn aside_of(target: &Path) -> PathBuf {
    let mut aside = target.as_os_str().to_owned();
    aside.push(".partial");
    PathBuf::from(aside)
}

fn create_aside(aside: &Path) -> std::io::Result<File> {
    // A stale aside (a crash mid-write) is replaced; create_new never
    // follows a link planted in its place.
    match std::fs::remove_file(aside) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(e),
        _ => {}
    }
    OpenOptions::new().write(true).create_new(true).open(aside)
}

fn write_atomic_via(
    target: &Path,
    bytes: &[u8],
    open_aside: impl FnOnce(&Path) -> std::io::Result<File>,
) -> std::io::Result<()> {
    let parent = place_atomic_via(target, bytes, open_aside, true)?;
    sync_dir(&parent)
}

/// [`write_atomic_via`] up to the rename: the file is whole on disk under
/// its name (its bytes synced when `sync_bytes`), but the rename is durable
/// only once the returned folder is synced.
fn place_atomic_via(
    target: &Path,
    bytes: &[u8],
    open_aside: impl FnOnce(&Path) -> std::io::Result<File>,
    sync_bytes: bool,
) -> std::io::Result<PathBuf> {
    let parent = target.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(parent)?;
    let aside = aside_of(target);
    let written = open_aside(&aside).and_then(|mut f| {
        f.write_all(bytes)?;
        if sync_bytes { f.sync_all() } else { Ok(()) }
    });
    let renamed = written.and_then(|()| std::fs::rename(&aside, target));
    if let Err(e) = renamed {
        // A full disk or a failed rename leaves nothing half-written behind.
        let _ = std::fs::remove_file(&aside);
        return Err(e);
    }
    Ok(parent.to_path_buf())
}

/// Write `bytes` to `target`: aside first, then renamed into place and the
/// folder synced, so the file is whole or absent, and no `.partial` is left
/// when anything fails.
pub fn write_atomic(target: &Path, bytes: &[u8]) -> std::io::Result<()> {
    write_atomic_via(target, bytes, create_aside)
}

/// [`write_atomic`] with `durability`: under [`Durability::AtEnd`] the file
/// is whole under its name (written aside, then renamed) but not synced;
/// the run's [`sync_run`] makes it durable.
pub fn write_whole(target: &Path, bytes: &[u8], durability: Durability) -> std::io::Result<()> {
    match durability {
        Durability::EachStep => write_atomic(target, bytes),
        Durability::AtEnd => place_atomic_via(target, bytes, create_aside, false).map(|_| ()),
    }
}

/// `relative` under `dir`, or an error when it could leave it: every file a
/// run writes comes through here, so no name (a protocol's, a file's) can
/// put a file outside the run directory, whatever checked it before.
pub fn inside(dir: &Path, relative: &str) -> std::io::Result<PathBuf> {
    use std::path::Component;
    let path = Path::new(relative);
    let confined = !relative.is_empty()
        && path.components().all(|c| match c {
            Component::Normal(part) => part
                .to_str()
                .is_some_and(|p| !p.starts_with('.') && !p.chars().any(char::is_control)),
            _ => false,
        });
    if confined {
        Ok(dir.join(path))
    } else {
        Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!(
                "{relative:?} is not a plain path inside the run directory {}",
                dir.display()
            ),
        ))
    }
}

/// Remove `.partial` files a killed process left in `dir` (and below).
fn sweep_partials(dir: &Path) -> std::io::Result<()> {
    for entry in std::fs::read_dir(dir)? {
        let entry = entry?;
        let kind = entry.file_type()?;
        let path = entry.path();
        if kind.is_dir() {
            sweep_partials(&path)?;
        } else if path.extension().is_some_and(|e| e == "partial") {
            std::fs::remove_file(&path)?;
        }
    }
    Ok(())
}

fn open_journal(path: &Path) -> Result<File, StoreError> {
    OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(io_at(path))
}

/// The crash point asked for in the environment, if any.
fn crash_point() -> Option<(u64, bool)> {
    let text = std::env::var(CRASH_AFTER_EVENTS).ok()?;
    let (n, torn) = match text.split_once(':') {
        Some((n, "torn")) => (n, true),
        _ => (text.as_str(), false),
    };
    n.trim().parse().ok().map(|n| (n, torn))
}

/// Whether one `syncfs` of the filesystem holding `dir` makes the files
/// written there durable and reports a failure if it did not: Linux 5.8 or
/// later (earlier kernels return success whatever the writeback did), and
/// not a FUSE mount (which may ignore the call).
#[cfg(target_os = "linux")]
fn syncfs_is_sound(dir: &Path) -> bool {
    use nix::sys::statfs::{FUSE_SUPER_MAGIC, statfs};
    let release = std::fs::read_to_string("/proc/sys/kernel/osrelease").unwrap_or_default();
    let mut numbers = release
        .trim()
        .split(['.', '-'])
        .map(|p| p.parse::<u32>().unwrap_or(0));
    let version = (numbers.next().unwrap_or(0), numbers.next().unwrap_or(0));
    let fuse = statfs(dir).map_or(true, |s| s.filesystem_type() == FUSE_SUPER_MAGIC);
    version >= (5, 8) && !fuse
}

#[cfg(not(target_os = "linux"))]
fn syncfs_is_sound(_: &Path) -> bool {
    false
}

/// The journal entry of a data file written to `relative` with `bytes`.
pub(crate) fn file_written(relative: &str, bytes: &[u8]) -> Event {
    Event::FileWritten(FileWritten {
        path: relative.to_string(),
        sha256: sha256_hex(bytes),
        bytes: bytes.len() as u64,
    })
}

impl RunStore {
    /// A new run directory under `root` for `campaign`, created now and
    /// locked.
    pub fn create(root: &Path, campaign: &str, now: SystemTime) -> Result<RunStore, StoreError> {
        if root.exists() && !root.is_dir() {
            // create_dir_all would say only "File exists".
            return Err(io_at(root)(std::io::Error::new(
                std::io::ErrorKind::AlreadyExists,
                "is not a folder: runs go in a folder (give --out a folder, or a path that does not exist yet)",
            )));
        }
        std::fs::create_dir_all(root).map_err(io_at(root))?;
        let nanos = now
            .duration_since(UNIX_EPOCH)
            .map_or(0, |d| d.subsec_nanos());
        let id = (nanos ^ std::process::id().rotate_left(16)) & 0xFFFF;
        let dir = root.join(format!("{campaign}-{}-{id:04x}", utc_stamp(now)));
        std::fs::create_dir(&dir).map_err(io_at(&dir))?;
        let lock = RunLock::acquire(&dir)?;
        let path = dir.join(JOURNAL);
        let journal = open_journal(&path)?;
        sync_dir(root).map_err(io_at(root))?;
        Ok(RunStore {
            syncfs: syncfs_is_sound(&dir),
            durability: Durability::EachStep,
            dir,
            journal,
            seq: 0,
            prev: String::new(),
            lock,
            crash: None,
            written_here: 0,
            good_len: 0,
            poisoned: false,
        })
    }

    /// An existing run directory, to go on with: locked, its journal
    /// verified (a torn last line set aside and journaled), and `.partial`
    /// files a crash left behind removed. Returns the journal as it stands.
    pub fn open(dir: &Path) -> Result<(RunStore, Journal), StoreError> {
        let path = dir.join(JOURNAL);
        if !path.is_file() {
            return Err(RecordError::NotARun(dir.to_path_buf()).into());
        }
        let lock = RunLock::acquire(dir)?;
        let mut journal = Journal::read(dir)?;
        journal.require_start(dir)?;
        sweep_partials(dir).map_err(io_at(dir))?;
        let torn = journal.torn.take();
        if let Some(t) = &torn {
            let aside = format!("journal.torn-line-{}.txt", t.line);
            write_atomic(&dir.join(&aside), &t.bytes).map_err(io_at(dir))?;
            let f = OpenOptions::new()
                .write(true)
                .open(&path)
                .map_err(io_at(&path))?;
            f.set_len(t.good_len).map_err(io_at(&path))?;
            f.sync_all().map_err(io_at(&path))?;
        }
        if torn.is_none() && !journal.entries.is_empty() {
            // A whole last line whose newline was lost gets it back before
            // anything is appended after it.
            let bytes = std::fs::read(&path).map_err(io_at(&path))?;
            if bytes.last() != Some(&b'\n') {
                let mut f = OpenOptions::new()
                    .append(true)
                    .open(&path)
                    .map_err(io_at(&path))?;
                f.write_all(b"\n").map_err(io_at(&path))?;
                f.sync_all().map_err(io_at(&path))?;
            }
        }
        let last = journal.entries.last();
        let good_len = std::fs::metadata(&path).map_err(io_at(&path))?.len();
        let mut store = RunStore {
            dir: dir.to_path_buf(),
            journal: open_journal(&path)?,
            seq: last.map_or(0, |e| e.seq),
            prev: last.map_or(String::new(), |e| e.sum.clone()),
            lock,
            crash: None,
            written_here: 0,
            good_len,
            poisoned: false,
            syncfs: syncfs_is_sound(dir),
            durability: Durability::EachStep,
        };
        if let Some(t) = torn {
            let event = Event::TornLineSetAside(TornLine {
                line: t.line,
                bytes: t.bytes.len(),
                file: format!("journal.torn-line-{}.txt", t.line),
            });
            store.record(event.clone()).map_err(io_at(&path))?;
        }
        let journal = Journal::read(dir)?;
        Ok((store, journal))
    }

    /// Die at the point `RIG_CRASH_AFTER_EVENTS` names (crash tests on a
    /// virtual-time station only).
    pub fn arm_crash_from_env(&mut self) {
        self.crash = crash_point();
    }

    /// The holder of a stale lock this store took over, once.
    pub fn take_stale_lock(&mut self) -> Option<LockHolder> {
        self.lock.taken_over.take()
    }

    /// The run's directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Write what follows with `durability` (the default is
    /// [`Durability::EachStep`]).
    pub fn set_durability(&mut self, durability: Durability) {
        self.durability = durability;
    }

    fn each_step(&self) -> bool {
        self.durability == Durability::EachStep
    }

    fn sync_journal(&self) -> std::io::Result<()> {
        if self.each_step() {
            self.journal.sync_data()
        } else {
            Ok(())
        }
    }

    /// Append one event to the journal and wait until it is on disk (with
    /// [`Durability::EachStep`]; with `AtEnd` only written). A
    /// failed append is cut back to the last whole line (so a later append
    /// cannot glue onto half a line); if even that fails, the journal takes
    /// no more lines and the next open sets the torn one aside.
    pub fn record(&mut self, event: Event) -> std::io::Result<()> {
        if self.poisoned {
            return Err(std::io::Error::other(
                "the journal's last append failed and could not be undone; resume the run to go on",
            ));
        }
        let (line, sum) = encode(
            self.seq + 1,
            &utc_iso(SystemTime::now()),
            &self.prev,
            &event,
        );
        if let Some((after, torn)) = self.crash
            && self.written_here == after
            && torn
        {
            self.journal.write_all(&line.as_bytes()[..line.len() / 2])?;
            self.journal.sync_data()?;
            std::process::abort();
        }
        let appended = self
            .journal
            .write_all(line.as_bytes())
            .and_then(|()| self.sync_journal());
        if let Err(e) = appended {
            let undone = self
                .journal
                .set_len(self.good_len)
                .and_then(|()| self.sync_journal());
            self.poisoned = undone.is_err();
            return Err(e);
        }
        self.good_len += line.len() as u64;
        self.lock.note_tip(self.seq + 1, &sum);
        self.seq += 1;
        self.prev = sum;
        self.written_here += 1;
        if let Some((after, false)) = self.crash
            && self.written_here == after
        {
            std::process::abort();
        }
        Ok(())
    }

    /// Write `bytes` to `relative` inside the run, whole or not at all, and
    /// journal its hash.
    pub fn write_data(&mut self, relative: &str, bytes: &[u8]) -> std::io::Result<PathBuf> {
        let target = self.write_atomic(relative, bytes)?;
        self.record(file_written(relative, bytes))?;
        Ok(target)
    }

    /// The first half of [`Self::write_data`] for a group of files: the file
    /// whole under its name; returns its folder, for [`Self::make_durable`].
    /// Its journal entry ([`file_written`]) must wait for that.
    pub(crate) fn place_data(&self, relative: &str, bytes: &[u8]) -> std::io::Result<PathBuf> {
        let target = inside(&self.dir, relative)?;
        // Where the whole filesystem can be synced at once, the bytes wait
        // for that one sync; elsewhere each file is synced.
        place_atomic_via(
            &target,
            bytes,
            create_aside,
            self.each_step() && !self.syncfs,
        )
    }

    /// Make the files placed by [`Self::place_data`] in `folders` durable,
    /// bytes and names: one `syncfs` of the run's filesystem where that is
    /// sound (the whole group at the cost of about one file's sync),
    /// elsewhere a sync of each folder (each file was synced when placed).
    pub(crate) fn make_durable(&self, folders: &BTreeSet<PathBuf>) -> std::io::Result<()> {
        if !self.each_step() {
            return Ok(());
        }
        #[cfg(target_os = "linux")]
        if self.syncfs {
            let dir = File::open(&self.dir)?;
            return nix::unistd::syncfs(&dir).map_err(std::io::Error::from);
        }
        folders.iter().try_for_each(|f| sync_dir(f))
    }

    /// Write `bytes` to `relative` inside the run, whole or not at all.
    pub fn write_atomic(&self, relative: &str, bytes: &[u8]) -> std::io::Result<PathBuf> {
        let target = inside(&self.dir, relative)?;
        write_whole(&target, bytes, self.durability)?;
        Ok(target)
    }
}

/// Make everything under the run directory `dir` durable, bytes and names,
/// and its own entry in its folder: one `syncfs` where that is sound,
/// elsewhere a sync of every file and folder in it. The end of a run
/// written with [`Durability::AtEnd`].
pub fn sync_run(dir: &Path) -> std::io::Result<()> {
    #[cfg(target_os = "linux")]
    if syncfs_is_sound(dir) {
        return nix::unistd::syncfs(&File::open(dir)?).map_err(std::io::Error::from);
    }
    fn sync_tree(dir: &Path) -> std::io::Result<()> {
        for entry in std::fs::read_dir(dir)? {
            let entry = entry?;
            let kind = entry.file_type()?;
            if kind.is_dir() {
                sync_tree(&entry.path())?;
            } else if kind.is_file() {
                File::open(entry.path())?.sync_all()?;
            }
        }
        sync_dir(dir)
    }
    sync_tree(dir)?;
    sync_dir(dir.parent().unwrap_or(Path::new(".")))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::RunFailed;
    use std::time::Duration;

    fn failed(text: &str) -> Event {
        Event::RunFailed(RunFailed { error: text.into() })
    }

    #[test]
    fn utc_formatting_is_civil_time() {
        let t = UNIX_EPOCH + Duration::from_secs(1_796_897_700); // 2026-12-10T10:15:00Z
        assert_eq!(utc_iso(t), "2026-12-10T10:15:00Z");
        assert_eq!(utc_stamp(t), "20261210T101500Z");
        assert_eq!(utc_iso(UNIX_EPOCH), "1970-01-01T00:00:00Z");
        let leap = UNIX_EPOCH + Duration::from_secs(951_782_400); // 2000-02-29
        assert_eq!(&utc_iso(leap)[..10], "2000-02-29");
    }

    fn scratch(name: &str) -> PathBuf {
        let root = std::env::temp_dir().join(format!("rig-store-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        root
    }

    #[test]
    fn journal_lines_chain_and_data_files_are_hashed() {
        let root = scratch("chain");
        let mut store = RunStore::create(&root, "test", SystemTime::now()).unwrap();
        store.record(failed("one")).unwrap();
        let path = store.write_data("a/b.csv", b"x,y\n").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"x,y\n");
        assert!(!store.dir().join("a/b.csv.partial").exists());
        let journal = Journal::read(store.dir()).unwrap();
        assert_eq!(journal.entries.len(), 2);
        assert_eq!(journal.entries[1].prev, journal.entries[0].sum);
        let files = journal.files();
        assert_eq!(files[0].1.path, "a/b.csv");
        assert_eq!(files[0].1.sha256, sha256_hex(b"x,y\n"));
        std::fs::remove_dir_all(root).ok();
    }

    #[test]
    fn a_run_written_to_be_synced_at_its_end_reads_back_whole_and_syncs() {
        let root = scratch("at-end");
        let mut store = RunStore::create(&root, "test", SystemTime::now()).unwrap();
        store.set_durability(Durability::AtEnd);
        store.record(failed("one")).unwrap();
        store.write_data("a/b.csv", b"x,y\n").unwrap();
        store.write_atomic("c.toml", b"k = 1\n").unwrap();
        assert!(!store.dir().join("a/b.csv.partial").exists());
        assert!(!store.dir().join("c.toml.partial").exists());
        let dir = store.dir().to_path_buf();
        drop(store);
        sync_run(&dir).unwrap();
        let journal = Journal::read(&dir).unwrap();
        assert_eq!(journal.entries.len(), 2, "every line written, in order");
        assert_eq!(journal.files()[0].1.sha256, sha256_hex(b"x,y\n"));
        assert_eq!(std::fs::read(dir.join("c.toml")).unwrap(), b"k = 1\n");
        std::fs::remove_dir_all(root).ok();
    }

    #[test]
    fn a_runs_root_that_is_a_file_is_refused_by_name() {
        let root = scratch("a-file");
        std::fs::create_dir_all(root.parent().unwrap()).unwrap();
        std::fs::write(&root, b"x").unwrap();
        let e = RunStore::create(&root, "test", SystemTime::now())
            .err()
            .expect("a file is no runs folder");
        let text = e.to_string();
        assert!(
            text.contains(&*root.to_string_lossy()) && text.contains("is not a folder"),
            "{text}"
        );
        std::fs::remove_file(root).ok();
    }

    #[test]
    fn nothing_is_written_outside_the_run_directory() {
        let dir = Path::new("/runs/r");
        assert_eq!(
            inside(dir, "a/trial-0000.csv").unwrap(),
            dir.join("a/trial-0000.csv")
        );
        for bad in [
            "",
            "../x",
            "a/../../x",
            "/etc/x",
            "./x",
            ".hidden/x",
            "a/\n/x",
        ] {
            assert!(inside(dir, bad).is_err(), "{bad:?} was let through");
        }
    }

    #[test]
    fn disk_full_leaves_no_partial_file() {
        let root = scratch("full");
        std::fs::create_dir_all(&root).unwrap();
        let target = root.join("results.csv");
        // The aside is created where it belongs, but its bytes go to
        // /dev/full, which fails every write with ENOSPC as a full disk does.
        let e = write_atomic_via(&target, b"a,b\n1,2\n", |aside| {
            File::create(aside)?;
            OpenOptions::new().write(true).open("/dev/full")
        })
        .unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::StorageFull, "{e}");
        assert!(!aside_of(&target).exists(), "the .partial file survived");
        assert!(!target.exists());
        std::fs::remove_dir_all(root).ok();
    }

    #[test]
    fn a_stale_partial_is_replaced_not_followed() {
        let root = scratch("stale-partial");
        std::fs::create_dir_all(&root).unwrap();
        let target = root.join("x.csv");
        let decoy = root.join("decoy");
        std::fs::write(&decoy, b"keep").unwrap();
        #[cfg(unix)]
        std::os::unix::fs::symlink(&decoy, aside_of(&target)).unwrap();
        write_atomic(&target, b"new").unwrap();
        assert_eq!(std::fs::read(&decoy).unwrap(), b"keep");
        assert_eq!(std::fs::read(&target).unwrap(), b"new");
        std::fs::remove_dir_all(root).ok();
    }
}
