//! The journal's line format and its integrity chain. Each line of
//! `journal.jsonl` is one JSON object:
//!
//! ```text
//! {"v":1,"seq":7,"utc":"2026-12-15T04:00:00Z","prev":"<sum of line 6>","event":{"type":"trial_done",…},"sum":"<hex>"}
//! ```
//!
//! `sum` is the SHA-256 (lower-case hex) of the line's bytes before
//! `,"sum":"`, and `prev` is the `sum` of the line before (empty on the
//! first line), so a changed, dropped or reordered line breaks the chain
//! where it happened. A last line with no newline is a write cut short by a
//! crash (torn), told apart from damage anywhere else.

use super::event::Event;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

/// The version of the journal's schema this rig writes and reads.
pub const SCHEMA_VERSION: u32 = 1;

const SUM_KEY: &str = ",\"sum\":\"";

/// One journal line, as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Entry {
    /// Schema version.
    pub v: u32,
    /// Line number, from 1.
    pub seq: u64,
    /// When it was written (UTC, to the second).
    pub utc: String,
    /// The `sum` of the line before; empty on the first line.
    pub prev: String,
    /// What happened.
    pub event: Event,
    /// SHA-256 (hex) of this line's bytes before `,"sum":"`.
    pub sum: String,
}

#[derive(Serialize)]
struct Body<'a> {
    v: u32,
    seq: u64,
    utc: &'a str,
    prev: &'a str,
    event: &'a Event,
}

/// SHA-256 of `bytes`, lower-case hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// The line (with its newline) for `event` after a line whose sum is
/// `prev`; returns it and its own sum.
pub fn encode(seq: u64, utc: &str, prev: &str, event: &Event) -> (String, String) {
    let body = serde_json::to_string(&Body {
        v: SCHEMA_VERSION,
        seq,
        utc,
        prev,
        event,
    })
    .expect("events serialise");
    let open = &body[..body.len() - 1];
    let sum = sha256_hex(open.as_bytes());
    (format!("{open}{SUM_KEY}{sum}\"}}\n"), sum)
}

/// What is wrong with one line.
#[derive(Debug, Clone, PartialEq)]
pub enum LineFault {
    /// Not UTF-8, not JSON, or not a journal entry of this schema.
    Unreadable(String),
    /// Its checksum does not match its bytes.
    Checksum,
    /// Its `prev` is not the sum of the line before.
    Chain,
    /// Its `seq` is not its line number.
    Sequence(u64),
    /// A schema version this rig does not read.
    Version(u32),
    /// Not the line its writer recorded as the journal's last.
    Tip,
}

impl std::fmt::Display for LineFault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LineFault::Unreadable(e) => {
                write!(f, "not a journal entry of schema {SCHEMA_VERSION} ({e})")
            }
            LineFault::Checksum => write!(
                f,
                "its checksum does not match its text: the line was changed after it was written"
            ),
            LineFault::Tip => write!(
                f,
                "it is not the line the run's writer recorded there (run.lock): the journal's end was changed"
            ),
            LineFault::Chain => write!(
                f,
                "it does not follow the line before (prev is not that line's sum): a line was removed, added or reordered"
            ),
            LineFault::Sequence(seq) => write!(
                f,
                "it says it is line {seq}: a line was removed or added before it"
            ),
            LineFault::Version(v) => write!(
                f,
                "it is of schema version {v}, and this rig reads version {SCHEMA_VERSION}"
            ),
        }
    }
}

/// Check one line (without its newline) as line `seq` after a line whose
/// sum is `prev`.
pub fn decode(line: &[u8], seq: u64, prev: &str) -> Result<Entry, LineFault> {
    let text = std::str::from_utf8(line).map_err(|e| LineFault::Unreadable(e.to_string()))?;
    let cut = text
        .rfind(SUM_KEY)
        .ok_or_else(|| LineFault::Unreadable("it has no sum".into()))?;
    let entry: Entry =
        serde_json::from_str(text).map_err(|e| LineFault::Unreadable(e.to_string()))?;
    if entry.v != SCHEMA_VERSION {
        return Err(LineFault::Version(entry.v));
    }
    if sha256_hex(&line[..cut]) != entry.sum {
        return Err(LineFault::Checksum);
    }
    if entry.seq != seq {
        return Err(LineFault::Sequence(entry.seq));
    }
    if entry.prev != prev {
        return Err(LineFault::Chain);
    }
    Ok(entry)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::event::RunFailed;

    fn event(text: &str) -> Event {
        Event::RunFailed(RunFailed { error: text.into() })
    }

    #[test]
    fn a_line_decodes_to_what_was_encoded_and_chains() {
        let (first, sum1) = encode(1, "2026-12-15T00:00:00Z", "", &event("a"));
        let (second, sum2) = encode(2, "2026-12-15T00:00:01Z", &sum1, &event("b \"quoted\""));
        let one = decode(first.trim_end().as_bytes(), 1, "").unwrap();
        assert_eq!(one.event, event("a"));
        assert_eq!(one.sum, sum1);
        let two = decode(second.trim_end().as_bytes(), 2, &sum1).unwrap();
        assert_eq!(two.sum, sum2);
        assert_eq!(two.event, event("b \"quoted\""));
    }

    #[test]
    fn a_changed_byte_breaks_the_checksum_and_a_dropped_line_the_chain() {
        let (first, sum1) = encode(1, "2026-12-15T00:00:00Z", "", &event("abc"));
        let changed = first.trim_end().replace("abc", "abd");
        assert_eq!(decode(changed.as_bytes(), 1, ""), Err(LineFault::Checksum));
        let (second, _) = encode(2, "2026-12-15T00:00:01Z", &sum1, &event("x"));
        assert_eq!(
            decode(second.trim_end().as_bytes(), 2, "other"),
            Err(LineFault::Chain)
        );
        assert_eq!(
            decode(second.trim_end().as_bytes(), 3, &sum1),
            Err(LineFault::Sequence(2))
        );
        assert!(matches!(
            decode(b"{\"event\":\"trial_done\"}", 1, ""),
            Err(LineFault::Unreadable(_))
        ));
    }
}
