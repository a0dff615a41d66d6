//! The run record: the one typed description of what a run journals
//! ([`event`]), the journal's checksummed line chain ([`chain`]), the lock
//! that keeps one writer per run ([`lock`]), the inputs a run keeps copies of
//! ([`inputs`]) and the data files it vouches for ([`files`]). Everything
//! that reads `journal.jsonl` (resume, the report, calibration, the daemon)
//! reads it through [`Journal`]; `schema/journal.schema.json` is generated
//! from these types. `docs/run-directory.md` describes every file of a run.

pub mod chain;
pub mod event;
pub mod files;
pub mod inputs;
pub mod lock;

pub use chain::{Entry, SCHEMA_VERSION, sha256_hex};
pub use event::*;

use chain::decode;
use std::path::{Path, PathBuf};

/// The journal's file name inside a run.
pub const JOURNAL: &str = "journal.jsonl";

/// A journal that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// Not a run directory.
    #[error("{}: not a run directory (no {JOURNAL}); give a folder that rig run made", .0.display())]
    NotARun(PathBuf),
    /// The journal could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What failed.
        source: std::io::Error,
    },
    /// A line other than a torn last one is damaged.
    #[error("{}: line {line} is damaged: {fault}; the journal is refused rather than read around the damage (restore it from a backup, or start a new run)", path.display())]
    Damaged {
        /// The journal.
        path: PathBuf,
        /// The line, from 1.
        line: u64,
        /// What is wrong.
        fault: chain::LineFault,
    },
    /// Lines were cut from the journal's end.
    #[error("{}: the journal ends at line {lines}, but line {tip} was written (run.lock records it): lines were removed from its end; the journal is refused (restore it from a backup, or start a new run)", path.display())]
    Truncated {
        /// The journal.
        path: PathBuf,
        /// Its whole lines now.
        lines: u64,
        /// The last line its writer wrote.
        tip: u64,
    },
    /// The journal has no start document.
    #[error("{}: the journal does not begin with run_started (the run died before it began); start a new run", .0.display())]
    NoStart(PathBuf),
}

/// A last line cut short by a crash.
#[derive(Debug, Clone, PartialEq)]
pub struct Torn {
    /// Its line number.
    pub line: u64,
    /// Its bytes.
    pub bytes: Vec<u8>,
    /// Where the good lines end, in bytes.
    pub good_len: u64,
}

/// A verified journal.
#[derive(Debug, Clone)]
pub struct Journal {
    /// Its lines, in order.
    pub entries: Vec<Entry>,
    /// A torn last line, set aside (not in `entries`).
    pub torn: Option<Torn>,
}

/// How a run stands, from its journal.
#[derive(Debug, Clone, PartialEq)]
pub enum Standing {
    /// Every protocol ran.
    Finished,
    /// Stopped by an error.
    Failed(String),
    /// Interrupted (the hardware was made safe).
    Interrupted(String),
    /// Neither finished nor stopped: the process died (killed, crashed, the
    /// machine lost power) or is still running.
    Incomplete,
}

/// What part of a planned protocol is in the journal.
#[derive(Debug, Clone, PartialEq)]
pub struct Progress {
    /// The protocol as planned.
    pub planned: PlannedProtocol,
    /// Steps in the journal (distinct trials; sweep points).
    pub done: usize,
    /// Whether it ran to its end.
    pub finished: bool,
}

impl Journal {
    /// Read and verify `dir/journal.jsonl`.
    pub fn read(dir: &Path) -> Result<Journal, RecordError> {
        let path = dir.join(JOURNAL);
        if !path.is_file() {
            return Err(RecordError::NotARun(dir.to_path_buf()));
        }
        // The tip first: a writer appends a line before it moves the tip,
        // so a tip read before the journal is never ahead of it, even while
        // a run is being written.
        let tip = lock::recorded_tip(dir);
        let bytes = std::fs::read(&path).map_err(|source| RecordError::Io {
            path: path.clone(),
            source,
        })?;
        let journal = Self::parse(&path, &bytes)?;
        // Lines cut from the end leave a journal shorter than the tip its
        // writers recorded in the lock file.
        if let Some(tip) = tip.filter(|t| t.seq > 0) {
            match usize::try_from(tip.seq - 1)
                .ok()
                .and_then(|i| journal.entries.get(i))
            {
                None => {
                    return Err(RecordError::Truncated {
                        path,
                        lines: journal.entries.len() as u64,
                        tip: tip.seq,
                    });
                }
                Some(e) if e.sum != tip.sum => {
                    return Err(RecordError::Damaged {
                        path,
                        line: tip.seq,
                        fault: chain::LineFault::Tip,
                    });
                }
                Some(_) => {}
            }
        }
        Ok(journal)
    }

    /// Verify journal bytes; `path` names them in errors.
    pub fn parse(path: &Path, bytes: &[u8]) -> Result<Journal, RecordError> {
        let mut entries: Vec<Entry> = Vec::new();
        let mut torn = None;
        let mut start = 0usize;
        let mut prev = String::new();
        while start < bytes.len() {
            let seq = entries.len() as u64 + 1;
            let Some(len) = bytes[start..].iter().position(|&b| b == b'\n') else {
                // No newline: the write of the last line was cut short. A
                // cut can only shorten a line, so bytes that make a whole
                // line with its sum are one whose newline was lost (kept),
                // and a whole line whose sum is wrong was edited (refused).
                let rest = &bytes[start..];
                if rest.ends_with(b"\"}") {
                    match decode(rest, seq, &prev) {
                        Ok(entry) => {
                            entries.push(entry);
                            break;
                        }
                        Err(chain::LineFault::Unreadable(_)) => {}
                        Err(fault) => {
                            return Err(RecordError::Damaged {
                                path: path.to_path_buf(),
                                line: seq,
                                fault,
                            });
                        }
                    }
                }
                torn = Some(Torn {
                    line: seq,
                    bytes: bytes[start..].to_vec(),
                    good_len: start as u64,
                });
                break;
            };
            let line = &bytes[start..start + len];
            let entry = decode(line, seq, &prev).map_err(|fault| RecordError::Damaged {
                path: path.to_path_buf(),
                line: seq,
                fault,
            })?;
            prev = entry.sum.clone();
            entries.push(entry);
            start += len + 1;
        }
        Ok(Journal { entries, torn })
    }

    /// The events, in order.
    pub fn events(&self) -> impl Iterator<Item = &Event> {
        self.entries.iter().map(|e| &e.event)
    }

    /// The start document.
    pub fn started(&self) -> Option<&RunStarted> {
        self.events().find_map(|e| match e {
            Event::RunStarted(s) => Some(s),
            _ => None,
        })
    }

    /// The start document, or an error naming the run.
    pub fn require_start(&self, dir: &Path) -> Result<&RunStarted, RecordError> {
        self.started()
            .ok_or_else(|| RecordError::NoStart(dir.to_path_buf()))
    }

    /// Every finished trial, a trial journaled twice (never, with the lock)
    /// counted once: the first record stands.
    pub fn trials(&self) -> Vec<&TrialDone> {
        let mut seen = std::collections::HashSet::new();
        self.events()
            .filter_map(|e| match e {
                Event::TrialDone(t) => Some(t),
                _ => None,
            })
            .filter(|t| seen.insert((t.protocol.clone(), t.trial)))
            .collect()
    }

    /// The limits checked by the process that finished the run: the checks
    /// after its last start or resume (a crash between checking and
    /// finishing leaves an earlier set, which the resume checks again).
    pub fn limit_checks(&self) -> Vec<&LimitChecked> {
        let from = self
            .entries
            .iter()
            .rposition(|e| matches!(e.event, Event::RunStarted(_) | Event::RunResumed(_)))
            .unwrap_or(0);
        self.entries[from..]
            .iter()
            .filter_map(|e| match &e.event {
                Event::LimitChecked(c) => Some(c),
                _ => None,
            })
            .collect()
    }

    /// Finished trials of one kind, in journal order.
    pub fn trials_of(&self, kind: &str) -> Vec<&TrialDone> {
        self.trials()
            .into_iter()
            .filter(|t| t.kind == kind)
            .collect()
    }

    /// Whether `protocol` ran to its end.
    pub fn protocol_done(&self, protocol: &str) -> Option<&ProtocolDone> {
        self.events().find_map(|e| match e {
            Event::ProtocolDone(p) if p.protocol == protocol => Some(p),
            _ => None,
        })
    }

    /// Finished dyno sweeps.
    pub fn sweeps_done(&self) -> Vec<&ProtocolDone> {
        self.events()
            .filter_map(|e| match e {
                Event::ProtocolDone(p) if p.kind == "dyno-sweep" => Some(p),
                _ => None,
            })
            .collect()
    }

    /// The readings of `protocol`'s latest attempt (a sweep interrupted and
    /// resumed starts again from its first point).
    pub fn dyno_points(&self, protocol: &str) -> Vec<&DynoPoint> {
        let mut points = Vec::new();
        for e in self.events() {
            match e {
                Event::ProtocolStarted(s) if s.protocol == protocol => points.clear(),
                Event::DynoPoint(p) if p.protocol == protocol => points.push(p),
                _ => {}
            }
        }
        points
    }

    /// The last record of each data file written, by path.
    pub fn files(&self) -> Vec<(u64, &FileWritten)> {
        let mut last: std::collections::BTreeMap<&str, (u64, &FileWritten)> = Default::default();
        for entry in &self.entries {
            if let Event::FileWritten(f) = &entry.event {
                last.insert(f.path.as_str(), (entry.seq, f));
            }
        }
        last.into_values().collect()
    }

    /// How the run stands: the last stop document since the last (re)start.
    pub fn standing(&self) -> Standing {
        let mut standing = Standing::Incomplete;
        for e in self.events() {
            standing = match e {
                Event::RunStarted(_) | Event::RunResumed(_) => Standing::Incomplete,
                Event::RunFinished(_) => Standing::Finished,
                Event::RunFailed(f) => Standing::Failed(f.error.clone()),
                Event::Interrupted(i) => Standing::Interrupted(i.during.clone()),
                _ => continue,
            };
        }
        standing
    }

    /// Each planned protocol and how much of it is in the journal.
    pub fn progress(&self) -> Vec<Progress> {
        let Some(start) = self.started() else {
            return Vec::new();
        };
        let trials = self.trials();
        start
            .planned
            .iter()
            .map(|p| {
                let finished = self.protocol_done(&p.protocol).is_some();
                let done = if p.kind == "dyno-sweep" {
                    if finished {
                        p.steps
                    } else {
                        self.dyno_points(&p.protocol).len()
                    }
                } else {
                    trials.iter().filter(|t| t.protocol == p.protocol).count()
                };
                Progress {
                    planned: p.clone(),
                    done,
                    finished,
                }
            })
            .collect()
    }

    /// What a run that did not finish lacks, in words ("slope (3 of 10
    /// trials); closed-loop (not started)"); empty when nothing is missing.
    pub fn missing(&self) -> Vec<String> {
        self.progress()
            .iter()
            .filter(|p| !p.finished)
            .map(|p| {
                let unit = if p.planned.kind == "dyno-sweep" {
                    "points"
                } else {
                    "trials"
                };
                if p.done == 0 {
                    format!("{} (not started)", p.planned.protocol)
                } else {
                    format!(
                        "{} ({} of {} {unit})",
                        p.planned.protocol, p.done, p.planned.steps
                    )
                }
            })
            .collect()
    }
}

/// The JSON Schema of a journal line, generated from the types.
pub fn journal_schema() -> String {
    let schema = schemars::schema_for!(Entry);
    serde_json::to_string_pretty(&schema).expect("schema serialises") + "\n"
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The committed schema is what the types generate; set
    /// `RIG_UPDATE_SCHEMA=1` to write it anew after changing an event.
    #[test]
    fn the_committed_json_schema_matches_the_types() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../schema/journal.schema.json");
        let generated = journal_schema();
        if std::env::var_os("RIG_UPDATE_SCHEMA").is_some() {
            std::fs::write(&path, &generated).unwrap();
        }
        let committed = std::fs::read_to_string(&path).unwrap_or_default();
        assert!(
            committed == generated,
            "{} is not what the event types generate: run RIG_UPDATE_SCHEMA=1 cargo test -p rig-campaign the_committed_json_schema, and commit it",
            path.display()
        );
    }

    #[test]
    fn a_torn_last_line_is_set_aside_and_damage_elsewhere_names_its_line() {
        use chain::encode;
        let fail = |e: &str| Event::RunFailed(RunFailed { error: e.into() });
        let (a, sa) = encode(1, "t", "", &fail("a"));
        let (b, sb) = encode(2, "t", &sa, &fail("b"));
        let (c, _) = encode(3, "t", &sb, &fail("c"));
        let path = Path::new("journal.jsonl");
        let torn = format!("{a}{b}{}", &c[..c.len() / 2]);
        let j = Journal::parse(path, torn.as_bytes()).unwrap();
        assert_eq!(j.entries.len(), 2);
        let t = j.torn.unwrap();
        assert_eq!((t.line, t.good_len), (3, (a.len() + b.len()) as u64));
        let damaged = format!("{a}{}{c}", b.replace("\"b\"", "\"B\""));
        let e = Journal::parse(path, damaged.as_bytes())
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 2 is damaged: its checksum"), "{e}");
        let dropped = format!("{a}{c}");
        let e = Journal::parse(path, dropped.as_bytes())
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 2 is damaged"), "{e}");
    }
}
