//! The tracker's file format (docs/tracker-format.md): one row per video or
//! motion-capture frame, with time, planar position, optionally heading, and
//! a mark on the frame of the sync event the protocol creates. Video-tracking
//! tools export such CSV files; the tracker device (`rig_devices::tracker`)
//! imports them and the emulated tracker writes them, so a twin run exported
//! and re-imported is measured the same. Pure text in, typed frames out.
//!
//! Units come from the column names (`x_mm`, `time_ms`, `heading_rad`, …);
//! every error names the line and the column and says what would be valid.

use std::fmt::Write as _;

/// One tracked frame, in SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackFrame {
    /// Time on the tracker's clock, s.
    pub t: f64,
    /// Position, m.
    pub x: f64,
    /// Position, m.
    pub y: f64,
    /// Heading, degrees, if the tool gives one.
    pub heading_deg: Option<f64>,
}

/// A tracked trial: its frames, and which one carries the sync mark.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    /// Frames in increasing time.
    pub frames: Vec<TrackFrame>,
    /// Index of the frame marked as the sync event.
    pub sync: usize,
}

impl Track {
    /// The frames with time measured from the sync frame, s.
    pub fn aligned(&self) -> Vec<TrackFrame> {
        let t0 = self.frames[self.sync].t;
        self.frames
            .iter()
            .map(|f| TrackFrame { t: f.t - t0, ..*f })
            .collect()
    }
}

/// Largest coordinate a lab floor has, m.
pub const MAX_COORDINATE_M: f64 = 100.0;
/// Longest track, s (a day).
pub const MAX_TIME_S: f64 = 86_400.0;
/// Most frames a track may hold: 500 frames/s for an hour.
pub const MAX_FRAMES: usize = 1_800_000;

/// Why a tracker file cannot be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrackError {
    /// The header lacks a column or names one twice or unknown.
    #[error("line {line}: {message}")]
    Header {
        /// Line of the header.
        line: u64,
        /// What is wrong and what would be valid.
        message: String,
    },
    /// A value that is not a number or out of range.
    #[error("line {line}, column {column}: {message}")]
    Value {
        /// Line in the file.
        line: u64,
        /// Column name.
        column: String,
        /// What is wrong and what would be valid.
        message: String,
    },
    /// No frame carries the sync mark.
    #[error(
        "no sync mark: no row has a value in the `sync` column; mark the frame of the sync event (1) so the track can be aligned with the telemetry"
    )]
    NoSync,
    /// More than one frame carries it.
    #[error("lines {0} and {1} both carry the sync mark: mark one frame")]
    TwoSyncs(u64, u64),
    /// Too few frames, or too many.
    #[error("{0}")]
    Size(String),
}

const TIME_COLUMNS: &str = "time_s or time_ms";
const POSITION_UNITS: &str = "_m, _cm or _mm";

/// A column's meaning and the factor to SI.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Column {
    Time(f64),
    X(f64),
    Y(f64),
    Heading(f64),
    Sync,
}

fn column(name: &str) -> Option<Column> {
    let unit = |suffix: &str| match suffix {
        "m" => Some(1.0),
        "cm" => Some(0.01),
        "mm" => Some(0.001),
        _ => None,
    };
    let name = name.trim().to_ascii_lowercase();
    match name.as_str() {
        "time_s" => Some(Column::Time(1.0)),
        "time_ms" => Some(Column::Time(0.001)),
        "heading_deg" => Some(Column::Heading(1.0)),
        "heading_rad" => Some(Column::Heading(180.0 / std::f64::consts::PI)),
        "sync" => Some(Column::Sync),
        _ => {
            let (axis, suffix) = name.split_once('_')?;
            let factor = unit(suffix)?;
            match axis {
                "x" => Some(Column::X(factor)),
                "y" => Some(Column::Y(factor)),
                _ => None,
            }
        }
    }
}

/// Read a tracker CSV file's text. Lines starting with `#` are comments.
pub fn parse_track(text: &str) -> Result<Track, TrackError> {
    let mut reader = csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .trim(csv::Trim::All)
        .flexible(false)
        .from_reader(text.as_bytes());
    let headers = reader
        .headers()
        .map_err(|e| TrackError::Header {
            line: e.position().map_or(1, |p| p.line()),
            message: format!("the header cannot be read: {e}"),
        })?
        .clone();
    // The first line that is neither a comment nor blank.
    let header_line = text
        .lines()
        .position(|l| !l.trim().is_empty() && !l.starts_with('#'))
        .map_or(1, |i| i as u64 + 1);
    let header_err = |message: String| TrackError::Header {
        line: header_line,
        message,
    };
    let mut columns = Vec::new();
    for name in headers.iter() {
        let c = column(name).ok_or_else(|| {
            header_err(format!(
                "unknown column {name:?}: give {TIME_COLUMNS}; x and y with a unit ({POSITION_UNITS}); optionally heading_deg or heading_rad and sync"
            ))
        })?;
        if columns
            .iter()
            .any(|k: &Column| std::mem::discriminant(k) == std::mem::discriminant(&c))
        {
            return Err(header_err(format!(
                "column {name:?} given twice (in some unit)"
            )));
        }
        columns.push(c);
    }
    let find = |want: fn(&Column) -> bool, what: &str| {
        columns
            .iter()
            .position(want)
            .ok_or_else(|| header_err(format!("missing column: {what}")))
    };
    let time = find(|c| matches!(c, Column::Time(_)), TIME_COLUMNS)?;
    let x = find(
        |c| matches!(c, Column::X(_)),
        &format!("x ({POSITION_UNITS})"),
    )?;
    let y = find(
        |c| matches!(c, Column::Y(_)),
        &format!("y ({POSITION_UNITS})"),
    )?;
    let heading = columns.iter().position(|c| matches!(c, Column::Heading(_)));
    let sync = columns.iter().position(|c| matches!(c, Column::Sync));
    let factor = |i: usize| match columns[i] {
        Column::Time(f) | Column::X(f) | Column::Y(f) | Column::Heading(f) => f,
        Column::Sync => 1.0,
    };

    let mut frames: Vec<TrackFrame> = Vec::new();
    let mut sync_at: Option<(usize, u64)> = None;
    for record in reader.records() {
        let record = record.map_err(|e| {
            let line = e.position().map_or(0, |p| p.line());
            TrackError::Value {
                line,
                column: "(row)".into(),
                message: format!("{e}: every row has the header's {} columns", columns.len()),
            }
        })?;
        let line = record.position().map_or(0, |p| p.line());
        if frames.len() >= MAX_FRAMES {
            return Err(TrackError::Size(format!(
                "more than {MAX_FRAMES} frames (500 frames/s for an hour): split the track"
            )));
        }
        let number = |i: usize, limit: f64, what: &str| -> Result<f64, TrackError> {
            let raw = &record[i];
            let value: f64 = raw.parse().map_err(|_| TrackError::Value {
                line,
                column: headers[i].to_string(),
                message: format!("{raw:?} is not a number"),
            })?;
            let si = value * factor(i);
            if !si.is_finite() || si.abs() > limit {
                return Err(TrackError::Value {
                    line,
                    column: headers[i].to_string(),
                    message: format!("{raw} is out of range: {what}"),
                });
            }
            Ok(si)
        };
        let t = number(
            time,
            MAX_TIME_S,
            "give 0 to 86400 s (check the column's unit)",
        )?;
        if t < 0.0 {
            return Err(TrackError::Value {
                line,
                column: headers[time].to_string(),
                message: format!("{} is negative: times start at 0 or later", &record[time]),
            });
        }
        if let Some(last) = frames.last()
            && t <= last.t
        {
            return Err(TrackError::Value {
                line,
                column: headers[time].to_string(),
                message: format!(
                    "{} does not come after the row before ({} s): frames in increasing time",
                    &record[time], last.t
                ),
            });
        }
        let floor = "a lab floor is within ±100 m (check the column's unit)";
        let frame = TrackFrame {
            t,
            x: number(x, MAX_COORDINATE_M, floor)?,
            y: number(y, MAX_COORDINATE_M, floor)?,
            heading_deg: match heading {
                Some(h) if !record[h].is_empty() => {
                    Some(number(h, 1e5, "give an unwrapped heading within ±100000°")?)
                }
                _ => None,
            },
        };
        if let Some(s) = sync {
            let mark = record[s].to_ascii_lowercase();
            if !matches!(mark.as_str(), "" | "0" | "false" | "no") {
                if let Some((_, first)) = sync_at {
                    return Err(TrackError::TwoSyncs(first, line));
                }
                sync_at = Some((frames.len(), line));
            }
        }
        frames.push(frame);
    }
    if frames.len() < 3 {
        return Err(TrackError::Size(format!(
            "{} frames: a track needs at least 3",
            frames.len()
        )));
    }
    let (sync, _) = sync_at.ok_or(TrackError::NoSync)?;
    Ok(Track { frames, sync })
}

/// The file text of `track` in the documented format (`time_s`, `x_m`,
/// `y_m`, `heading_deg`, `sync`); numbers printed exactly (shortest
/// round-trip), so a track written and read back is the same.
pub fn write_track(track: &Track) -> String {
    let mut out = String::from("time_s,x_m,y_m,heading_deg,sync\n");
    for (i, f) in track.frames.iter().enumerate() {
        let heading = f.heading_deg.map(|h| h.to_string()).unwrap_or_default();
        let mark = if i == track.sync { "1" } else { "" };
        let _ = writeln!(out, "{},{},{},{},{}", f.t, f.x, f.y, heading, mark);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_track_in_other_units_reads_in_si_and_aligns_on_its_sync() {
        let text = "# from a video tool\ntime_ms,x_mm,y_cm,heading_rad,sync\n\
                    10,0,0,0,\n15,1.6,0.1,0.01,1\n20,3.2,0.2,0.02,\n";
        let track = parse_track(text).unwrap();
        assert_eq!(track.sync, 1);
        let f = track.frames[2];
        assert!((f.t - 0.020).abs() < 1e-15 && (f.x - 0.0032).abs() < 1e-15);
        assert!((f.y - 0.002).abs() < 1e-15);
        assert!((f.heading_deg.unwrap() - 0.02_f64.to_degrees()).abs() < 1e-12);
        let aligned = track.aligned();
        assert!(aligned[1].t.abs() < 1e-15 && (aligned[0].t + 0.005).abs() < 1e-15);
    }

    #[test]
    fn a_written_track_reads_back_the_same() {
        let track = Track {
            frames: (0..50)
                .map(|i| TrackFrame {
                    t: 0.1 + f64::from(i) / 300.0,
                    x: f64::from(i).sin() * 0.0123456789,
                    y: f64::from(i) * 1e-3 / 3.0,
                    heading_deg: (i % 7 != 0).then(|| f64::from(i) * 1.1),
                })
                .collect(),
            sync: 7,
        };
        assert_eq!(parse_track(&write_track(&track)).unwrap(), track);
    }

    #[test]
    fn bad_files_are_refused_naming_the_line_and_column() {
        let err = |text: &str| parse_track(text).unwrap_err().to_string();
        assert_eq!(
            err("time_s,x_m,sync\n0,0,1\n"),
            "line 1: missing column: y (_m, _cm or _mm)"
        );
        assert!(err("t,x_m,y_m\n").contains("unknown column \"t\""));
        assert!(err("time_s,x_m,x_mm,y_m\n").contains("given twice"));
        let e = err("time_s,x_m,y_m,sync\n0,0,0,1\n0.01,250,0,\n0.02,0,0,\n");
        assert!(
            e.starts_with("line 3, column x_m: 250 is out of range"),
            "{e}"
        );
        let e = err("time_s,x_m,y_m,sync\n0,0,0,1\n0.01,abc,0,\n0.02,0,0,\n");
        assert!(
            e.starts_with("line 3, column x_m: \"abc\" is not a number"),
            "{e}"
        );
        let e = err("time_s,x_m,y_m,sync\n0,0,0,1\n0.01,0,0,\n0.01,0,0,\n");
        assert!(
            e.starts_with("line 4, column time_s") && e.contains("increasing"),
            "{e}"
        );
        assert!(err("time_s,x_m,y_m\n0,0,0\n1,0,0\n2,0,0\n").starts_with("no sync mark"));
        assert!(err("time_s,x_m,y_m,sync\n0,0,0,\n1,0,0,\n2,0,0,\n").starts_with("no sync mark"));
        assert_eq!(
            err("time_s,x_m,y_m,sync\n0,0,0,1\n1,0,0,yes\n2,0,0,\n"),
            "lines 2 and 3 both carry the sync mark: mark one frame"
        );
        assert!(err("time_s,x_m,y_m,sync\n0,0,0,1\n1,0\n").starts_with("line 3"));
        assert!(err("time_s,x_m,y_m,sync\n0,0,0,1\n").contains("at least 3"));
        assert!(err("time_s,x_m,y_m,sync\n-1,0,0,1\n0,0,0,\n1,0,0,\n").contains("negative"));
        assert!(err("time_s,x_m,y_m,sync\nNaN,0,0,1\n0,0,0,\n1,0,0,\n").contains("out of range"));
    }
}
