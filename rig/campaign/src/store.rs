//! The run store: `runs/<campaign>-<UTC time>-<id>/`, holding the campaign
//! and station as they were, an append-only journal (one JSON line per
//! event, on disk before the run moves on), and the data files, each of which
//! appears complete or not at all (written aside, then renamed).

use serde_json::{Value, json};
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

/// The journal's file name inside a run.
pub const JOURNAL: &str = "journal.jsonl";

/// An open run directory.
pub struct RunStore {
    dir: PathBuf,
    journal: File,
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

/// Write `bytes` to `target`: aside first, then renamed into place, so the
/// file is whole or absent.
pub fn write_atomic(target: &Path, bytes: &[u8]) -> std::io::Result<()> {
    if let Some(parent) = target.parent() {
        std::fs::create_dir_all(parent)?;
    }
    let mut aside = target.as_os_str().to_owned();
    aside.push(".partial");
    let aside = PathBuf::from(aside);
    {
        let mut f = File::create(&aside)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(&aside, target)
}

impl RunStore {
    /// A new run directory under `root` for `campaign`, created now.
    pub fn create(root: &Path, campaign: &str, now: SystemTime) -> std::io::Result<RunStore> {
        std::fs::create_dir_all(root)?;
        let nanos = now
            .duration_since(UNIX_EPOCH)
            .map_or(0, |d| d.subsec_nanos());
        let id = (nanos ^ std::process::id().rotate_left(16)) & 0xFFFF;
        let dir = root.join(format!("{campaign}-{}-{id:04x}", utc_stamp(now)));
        std::fs::create_dir(&dir)?;
        let journal = OpenOptions::new()
            .create(true)
            .append(true)
            .open(dir.join(JOURNAL))?;
        Ok(RunStore { dir, journal })
    }

    /// An existing run directory, to go on with.
    pub fn open(dir: &Path) -> std::io::Result<RunStore> {
        let path = dir.join(JOURNAL);
        if !path.is_file() {
            return Err(std::io::Error::new(
                std::io::ErrorKind::NotFound,
                "not a run directory (no journal.jsonl)",
            ));
        }
        let journal = OpenOptions::new().append(true).open(path)?;
        Ok(RunStore {
            dir: dir.to_path_buf(),
            journal,
        })
    }

    /// The run's directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Append one event to the journal and wait until it is on disk.
    pub fn record(&mut self, event: &str, mut fields: Value) -> std::io::Result<()> {
        let mut line = json!({ "utc": utc_iso(SystemTime::now()), "event": event });
        if let (Some(line), Some(extra)) = (line.as_object_mut(), fields.as_object_mut()) {
            line.append(extra);
        }
        writeln!(self.journal, "{line}")?;
        self.journal.flush()?;
        self.journal.sync_data()
    }

    /// Write `bytes` to `relative` inside the run, whole or not at all.
    pub fn write_atomic(&self, relative: &str, bytes: &[u8]) -> std::io::Result<PathBuf> {
        let target = self.dir.join(relative);
        write_atomic(&target, bytes)?;
        Ok(target)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn utc_formatting_is_civil_time() {
        let t = UNIX_EPOCH + Duration::from_secs(1_796_897_700); // 2026-12-10T10:15:00Z
        assert_eq!(utc_iso(t), "2026-12-10T10:15:00Z");
        assert_eq!(utc_stamp(t), "20261210T101500Z");
        assert_eq!(utc_iso(UNIX_EPOCH), "1970-01-01T00:00:00Z");
        let leap = UNIX_EPOCH + Duration::from_secs(951_782_400); // 2000-02-29
        assert_eq!(&utc_iso(leap)[..10], "2000-02-29");
    }

    #[test]
    fn journal_lines_and_atomic_files() {
        let root = std::env::temp_dir().join(format!("rig-store-{}", std::process::id()));
        let mut store = RunStore::create(&root, "test", SystemTime::now()).unwrap();
        store.record("start", json!({"seed": 3})).unwrap();
        store.record("done", json!({})).unwrap();
        let text = std::fs::read_to_string(store.dir().join(JOURNAL)).unwrap();
        let lines: Vec<Value> = text
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        assert_eq!(lines[0]["event"], "start");
        assert_eq!(lines[0]["seed"], 3);
        assert_eq!(lines[1]["event"], "done");
        let path = store.write_atomic("a/b.csv", b"x,y\n").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"x,y\n");
        assert!(!store.dir().join("a/b.csv.partial").exists());
        std::fs::remove_dir_all(root).ok();
    }
}
