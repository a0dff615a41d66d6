//! The capture format of a device link (`docs/capture-format.md`): JSON
//! lines, a header `{"rig_capture":1,"device":"robot",…}` then one record per
//! read or write `{"t":0.012345,"d":"h2d","x":"7e0007…"}`: `t` seconds since
//! the capture began, `d` the direction (`h2d` host to device, `d2h` device
//! to host), `x` the bytes in hex. Pure text in and out; `devices` taps
//! streams into it and replays it.

use serde::{Deserialize, Serialize};

/// Longest capture, s (115 days): a later `t` is damage, not time.
pub const MAX_CAPTURE_SECONDS: f64 = 1e7;

/// The capture format's version.
pub const CAPTURE_VERSION: u32 = 1;

/// The first line of a capture.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaptureHeader {
    /// Format version, [`CAPTURE_VERSION`].
    pub rig_capture: u32,
    /// Which device's link: `robot`.
    pub device: String,
    /// Where it was captured: a port path, or `emulator`.
    pub port: String,
    /// The line's baud rate.
    pub baud: u32,
    /// The XBee API mode.
    pub api_mode: u8,
    /// The robot's address.
    pub address: u16,
    /// When the capture began, UTC.
    pub started_utc: String,
}

impl CaptureHeader {
    /// The header of a capture of a robot link on `port`, begun at
    /// `started_utc`.
    pub fn robot(port: &str, baud: u32, api_mode: u8, address: u16, started_utc: String) -> Self {
        CaptureHeader {
            rig_capture: CAPTURE_VERSION,
            device: "robot".into(),
            port: port.into(),
            baud,
            api_mode,
            address,
            started_utc,
        }
    }
}

/// Which way bytes went.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Direction {
    /// Host to device.
    #[serde(rename = "h2d")]
    HostToDevice,
    /// Device to host.
    #[serde(rename = "d2h")]
    DeviceToHost,
}

/// One read or write.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRecord {
    t: f64,
    d: Direction,
    x: String,
}

/// One read or write, decoded.
#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    /// Seconds since the capture began.
    pub t: f64,
    /// Which way.
    pub direction: Direction,
    /// The bytes.
    pub bytes: Vec<u8>,
}

/// A whole capture.
#[derive(Debug, Clone, PartialEq)]
pub struct Capture {
    /// Its header.
    pub header: CaptureHeader,
    /// Its records, in order.
    pub records: Vec<Record>,
}

/// Bytes as lower-case hex.
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn unhex(text: &str) -> Option<Vec<u8>> {
    if !text.len().is_multiple_of(2) {
        return None;
    }
    (0..text.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(text.get(i..i + 2)?, 16).ok())
        .collect()
}

impl Capture {
    /// Parse a capture's text.
    pub fn parse(text: &str) -> Result<Capture, String> {
        let mut lines = text.lines().enumerate();
        let (_, first) = lines.next().ok_or("empty: no header line")?;
        let header: CaptureHeader = serde_json::from_str(first)
            .map_err(|e| format!("line 1: not a capture header: {e}"))?;
        if header.rig_capture != CAPTURE_VERSION {
            return Err(format!(
                "line 1: rig_capture = {} is not a version this rig reads (give {CAPTURE_VERSION})",
                header.rig_capture
            ));
        }
        let mut records = Vec::new();
        let mut last_t = 0.0;
        for (i, line) in lines {
            if line.trim().is_empty() {
                continue;
            }
            let raw: RawRecord = serde_json::from_str(line)
                .map_err(|e| format!("line {}: not a record: {e}", i + 1))?;
            if !(raw.t.is_finite() && raw.t <= MAX_CAPTURE_SECONDS) {
                return Err(format!(
                    "line {}: t = {:e} is not a time within {MAX_CAPTURE_SECONDS} s of the start",
                    i + 1,
                    raw.t
                ));
            }
            if raw.t < last_t {
                return Err(format!(
                    "line {}: t = {} goes back in time (the line before was {last_t})",
                    i + 1,
                    raw.t
                ));
            }
            last_t = raw.t;
            let bytes = unhex(&raw.x)
                .ok_or_else(|| format!("line {}: x is not an even number of hex digits", i + 1))?;
            records.push(Record {
                t: raw.t,
                direction: raw.d,
                bytes,
            });
        }
        Ok(Capture { header, records })
    }

    /// The header as its line (no newline).
    pub fn header_line(header: &CaptureHeader) -> String {
        serde_json::to_string(header).expect("a header serialises")
    }

    /// A record as its line (no newline).
    pub fn record_line(t: f64, direction: Direction, bytes: &[u8]) -> String {
        serde_json::to_string(&RawRecord {
            t,
            d: direction,
            x: hex(bytes),
        })
        .expect("a record serialises")
    }

    /// The bytes one way, all of them in order.
    pub fn bytes(&self, direction: Direction) -> Vec<u8> {
        self.records
            .iter()
            .filter(|r| r.direction == direction)
            .flat_map(|r| r.bytes.iter().copied())
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_round_trip_and_bad_ones_are_named() {
        let header = CaptureHeader {
            rig_capture: CAPTURE_VERSION,
            device: "robot".into(),
            port: "/dev/ttyUSB0".into(),
            baud: 57600,
            api_mode: 1,
            address: 0x2052,
            started_utc: "2026-12-15T07:00:00Z".into(),
        };
        let text = [
            Capture::header_line(&header),
            Capture::record_line(0.5, Direction::HostToDevice, &[0x7E, 0x00]),
            Capture::record_line(0.75, Direction::DeviceToHost, &[0xAB]),
        ]
        .join("\n");
        let c = Capture::parse(&text).unwrap();
        assert_eq!(c.header, header);
        assert_eq!(c.records.len(), 2);
        assert_eq!(c.bytes(Direction::HostToDevice), vec![0x7E, 0x00]);
        let back = text.replace("0.75", "0.25");
        assert!(
            Capture::parse(&back)
                .unwrap_err()
                .starts_with("line 3: t = 0.25 goes back")
        );
        let odd = text.replace("\"ab\"", "\"abc\"");
        assert!(
            Capture::parse(&odd)
                .unwrap_err()
                .contains("line 3: x is not")
        );
        assert!(Capture::parse("").is_err());
    }
}
