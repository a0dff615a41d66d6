//! The dynamometer controller's ASCII lines (a Magtrol DSP6001 / DSP7000
//! command subset, shared reference: dynamometer-link.md): commands out, the
//! `OD` answer `S<rpm>T<torque><R|L|A>` in, torque readout units, and a line
//! splitter that bounds what it buffers. Garbage is an error, never a panic.

use thiserror::Error;

/// Longest line either side sends; anything longer is garbage.
pub const MAX_LINE: usize = 80;

/// Torque readout units of `UR#`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TorqueUnit {
    /// 0: ounce-inch.
    OzIn,
    /// 1: ounce-foot.
    OzFt,
    /// 2: pound-inch.
    LbIn,
    /// 3: pound-foot.
    LbFt,
    /// 4: gram-centimetre.
    GCm,
    /// 5: kilogram-centimetre.
    KgCm,
    /// 6: newton-millimetre.
    NMm,
    /// 7: newton-centimetre.
    NCm,
    /// 8: newton-metre.
    NM,
}

const UNITS: [(TorqueUnit, &str, f64); 9] = [
    (TorqueUnit::OzIn, "oz.in", 7.061_551_814e-3),
    (TorqueUnit::OzFt, "oz.ft", 8.473_862_177e-2),
    (TorqueUnit::LbIn, "lb.in", 0.112_984_829),
    (TorqueUnit::LbFt, "lb.ft", 1.355_817_948),
    (TorqueUnit::GCm, "g.cm", 9.806_65e-5),
    (TorqueUnit::KgCm, "kg.cm", 9.806_65e-2),
    (TorqueUnit::NMm, "N.mm", 1e-3),
    (TorqueUnit::NCm, "N.cm", 1e-2),
    (TorqueUnit::NM, "N.m", 1.0),
];

impl TorqueUnit {
    /// The `UR#` code.
    pub fn code(self) -> u8 {
        UNITS.iter().position(|(u, _, _)| *u == self).unwrap_or(0) as u8
    }

    /// The unit of a `UR#` code.
    pub fn from_code(code: u8) -> Option<Self> {
        UNITS.get(usize::from(code)).map(|(u, _, _)| *u)
    }

    /// Its name as the front panel writes it (`N.mm`, `oz.in`, …).
    pub fn name(self) -> &'static str {
        UNITS[usize::from(self.code())].1
    }

    /// The unit called `name` (case-insensitive).
    pub fn from_name(name: &str) -> Option<Self> {
        UNITS
            .iter()
            .find(|(_, n, _)| n.eq_ignore_ascii_case(name))
            .map(|(u, _, _)| *u)
    }

    /// Every unit's name, for messages.
    pub fn names() -> Vec<&'static str> {
        UNITS.iter().map(|(_, n, _)| *n).collect()
    }

    /// Newton-metres in one of this unit.
    pub fn newton_metres(self) -> f64 {
        UNITS[usize::from(self.code())].2
    }
}

/// A command to the controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DynoCommand {
    /// `*IDN?`: identify.
    Identify,
    /// `OD`: output one reading.
    OutputData,
    /// `Q#`: closed-loop torque control to # (readout unit), brake on.
    TorquePoint(f64),
    /// `Q`: torque mode off, brake off.
    TorqueOff,
    /// `N#`: closed-loop speed control to # rpm, brake on.
    SpeedPoint(f64),
    /// `N`: speed mode off, brake off.
    SpeedOff,
    /// `I#`: open-loop brake current, percent (0 to 99.99).
    BrakeCurrent(f64),
    /// `I`: brake current to 0 %.
    BrakeOff,
    /// `UR#`: torque readout unit.
    ReadoutUnit(TorqueUnit),
    /// `R`: reset to manual control, brake off.
    Reset,
}

/// A line that is not what it should be.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum LineError {
    /// Not a command of the subset.
    #[error("unknown command {0:?}")]
    UnknownCommand(String),
    /// A number that does not parse.
    #[error("{what} {text:?} is not a decimal number")]
    BadNumber {
        /// Which number.
        what: &'static str,
        /// The text.
        text: String,
    },
    /// A reading not in the fixed-length `SxxxxxTxxxxxR` format.
    #[error(
        "reading {line:?} is not the DSP6001's SxxxxxTxxxxxR (S, 5 characters of speed, T, 5 of torque with a decimal point, R, L or A): {why}"
    )]
    BadReading {
        /// The line.
        line: String,
        /// What is wrong with it.
        why: String,
    },
    /// A line over [`MAX_LINE`] characters.
    #[error("line of more than {MAX_LINE} characters")]
    TooLong,
}

/// Write `v` with at most 4 decimals, no exponent, no trailing zeros.
fn number(v: f64) -> String {
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s.is_empty() || s == "-" {
        "0".into()
    } else {
        s.to_string()
    }
}

fn parse_number(what: &'static str, text: &str) -> Result<f64, LineError> {
    let t = text.trim();
    let ok = !t.is_empty()
        && t.chars()
            .all(|c| c.is_ascii_digit() || c == '.' || c == '-' || c == '+');
    match t.parse::<f64>() {
        Ok(v) if ok && v.is_finite() => Ok(v),
        _ => Err(LineError::BadNumber {
            what,
            text: text.to_string(),
        }),
    }
}

impl DynoCommand {
    /// The command's line, CR LF included.
    pub fn encode(&self) -> String {
        let body = match self {
            DynoCommand::Identify => "*IDN?".to_string(),
            DynoCommand::OutputData => "OD".to_string(),
            DynoCommand::TorquePoint(v) => format!("Q{}", number(*v)),
            DynoCommand::TorqueOff => "Q".to_string(),
            DynoCommand::SpeedPoint(v) => format!("N{}", number(*v)),
            DynoCommand::SpeedOff => "N".to_string(),
            DynoCommand::BrakeCurrent(v) => format!("I{}", number(*v)),
            DynoCommand::BrakeOff => "I".to_string(),
            DynoCommand::ReadoutUnit(u) => format!("UR{}", u.code()),
            DynoCommand::Reset => "R".to_string(),
        };
        body + "\r\n"
    }

    /// Parse a line as the controller would (without its CR LF).
    pub fn parse(line: &str) -> Result<DynoCommand, LineError> {
        let line = line.trim();
        let unknown = || LineError::UnknownCommand(line.to_string());
        match line {
            "*IDN?" => return Ok(DynoCommand::Identify),
            "OD" => return Ok(DynoCommand::OutputData),
            "Q" => return Ok(DynoCommand::TorqueOff),
            "N" => return Ok(DynoCommand::SpeedOff),
            "I" => return Ok(DynoCommand::BrakeOff),
            "R" => return Ok(DynoCommand::Reset),
            _ => {}
        }
        if let Some(code) = line.strip_prefix("UR") {
            let code: u8 = code.trim().parse().map_err(|_| unknown())?;
            return TorqueUnit::from_code(code)
                .map(DynoCommand::ReadoutUnit)
                .ok_or_else(unknown);
        }
        let (head, rest) = line.split_at(line.chars().next().map_or(0, char::len_utf8));
        match head {
            "Q" => Ok(DynoCommand::TorquePoint(parse_number(
                "torque point",
                rest,
            )?)),
            "N" => Ok(DynoCommand::SpeedPoint(parse_number("speed point", rest)?)),
            "I" => Ok(DynoCommand::BrakeCurrent(parse_number(
                "brake current",
                rest,
            )?)),
            _ => Err(unknown()),
        }
    }
}

/// Shaft direction in a reading, or the alarm flag.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// `R`: clockwise.
    Clockwise,
    /// `L`: counter-clockwise.
    CounterClockwise,
    /// `A`: alarm.
    Alarm,
}

/// One `OD` answer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reading {
    /// Shaft speed, rpm.
    pub speed_rpm: f64,
    /// Torque in the readout unit.
    pub torque: f64,
    /// Direction, or alarm.
    pub direction: Direction,
}

impl Reading {
    /// Parse an `OD` answer (without CR LF) in the DSP6001's fixed-length
    /// format `SxxxxxTxxxxxR`: `S`, the speed in 5 characters (rpm, no
    /// leading zeros: padded on the left with spaces; the DSP7000 prints 6),
    /// `T`, the torque in 5 characters always holding a decimal point
    /// (padded on the left, a minus sign first when negative), then `R`, `L`
    /// or `A`. Anything else is refused, saying what would be valid.
    pub fn parse(line: &str) -> Result<Reading, LineError> {
        let bad = |why: &str| LineError::BadReading {
            line: line.to_string(),
            why: why.to_string(),
        };
        if !line.is_ascii() {
            return Err(bad("it is not ASCII"));
        }
        let speed_width = match line.len() {
            13 => SPEED_CHARS,
            14 => SPEED_CHARS + 1,
            n => {
                return Err(bad(&format!(
                    "it has {n} characters; the format has 13 (14 with a 6-digit speed)"
                )));
            }
        };
        let b = line.as_bytes();
        if b[0] != b'S' {
            return Err(bad("it does not start with S"));
        }
        let t_at = 1 + speed_width;
        if b[t_at] != b'T' {
            return Err(bad(&format!("character {} is not T", t_at + 1)));
        }
        let speed = &line[1..t_at];
        let torque = &line[t_at + 1..t_at + 1 + TORQUE_CHARS];
        let direction = match b[line.len() - 1] {
            b'R' => Direction::Clockwise,
            b'L' => Direction::CounterClockwise,
            b'A' => Direction::Alarm,
            _ => return Err(bad("it does not end with R, L or A")),
        };
        let digits = speed.trim_start_matches(' ');
        if digits.is_empty() || !digits.bytes().all(|c| c.is_ascii_digit()) {
            return Err(bad(
                "the speed is not digits padded on the left with spaces",
            ));
        }
        let value = torque.trim_start_matches(' ');
        let unsigned = value.strip_prefix('-').unwrap_or(value);
        let points = unsigned.bytes().filter(|&c| c == b'.').count();
        if points != 1
            || unsigned.len() < 2
            || !unsigned.bytes().all(|c| c.is_ascii_digit() || c == b'.')
        {
            return Err(bad(
                "the torque is not 5 characters of digits with one decimal point",
            ));
        }
        Ok(Reading {
            speed_rpm: parse_number("speed", digits)?,
            torque: parse_number("torque", value)?,
            direction,
        })
    }

    /// The answer's line in the fixed-length format, CR LF included: the
    /// speed's magnitude in 5 characters (at most 99999), the torque with
    /// `decimals` decimals in 5 characters (one decimal fewer when negative,
    /// so the sign fits; a reading past what the field holds shows its
    /// largest value).
    pub fn encode(&self, decimals: usize) -> String {
        let dir = match self.direction {
            Direction::Clockwise => 'R',
            Direction::CounterClockwise => 'L',
            Direction::Alarm => 'A',
        };
        let speed = self.speed_rpm.abs().round().min(99_999.0);
        format!(
            "S{speed:>SPEED_CHARS$.0}T{}{dir}\r\n",
            torque_field(self.torque, decimals)
        )
    }
}

/// Characters of the speed field (DSP6001).
pub const SPEED_CHARS: usize = 5;
/// Characters of the torque field, the decimal point included.
pub const TORQUE_CHARS: usize = 5;

/// `v` in [`TORQUE_CHARS`] characters with a decimal point: `decimals`
/// decimals where it fits, fewer where it does not, the field's largest
/// value past that.
fn torque_field(v: f64, decimals: usize) -> String {
    let decimals = decimals.min(TORQUE_CHARS - 2);
    // A negative reading that the sign's lost decimal would show as zero is
    // zero, at full resolution.
    let shown = 10f64.powi(decimals as i32 - 1);
    let v = if v < 0.0 && (v * shown).round() == 0.0 {
        0.0
    } else {
        v
    };
    for d in (0..=decimals).rev() {
        let mut s = format!("{v:.d$}");
        if d == 0 {
            s.push('.');
        }
        if s == "-0." || s.starts_with("-0") && s.trim_start_matches(['-', '0', '.']).is_empty() {
            // A reading that rounds to zero is zero, not minus zero.
            s = s.trim_start_matches('-').to_string();
        }
        if s.len() <= TORQUE_CHARS {
            return format!("{s:>TORQUE_CHARS$}");
        }
    }
    if v < 0.0 {
        "-999.".into()
    } else {
        "9999.".into()
    }
}

/// Splits a byte stream into lines at LF (a CR before it is dropped).
/// Lines over [`MAX_LINE`] are reported once and skipped; bytes that are not
/// ASCII make the line an error too.
#[derive(Debug, Default, Clone)]
pub struct LineSplitter {
    current: Vec<u8>,
    overlong: bool,
}

impl LineSplitter {
    /// Feed bytes; returns the complete lines (or errors) they finish.
    pub fn feed(&mut self, bytes: &[u8]) -> Vec<Result<String, LineError>> {
        let mut out = Vec::new();
        for &b in bytes {
            if b == b'\n' {
                if self.overlong {
                    out.push(Err(LineError::TooLong));
                } else {
                    let text: String = self.current.iter().map(|&c| c as char).collect();
                    let text = text.trim_end_matches('\r').to_string();
                    if self.current.iter().any(|c| !c.is_ascii()) {
                        out.push(Err(LineError::BadReading {
                            line: text,
                            why: "it is not ASCII".into(),
                        }));
                    } else {
                        out.push(Ok(text));
                    }
                }
                self.current.clear();
                self.overlong = false;
            } else if self.current.len() >= MAX_LINE {
                self.overlong = true;
            } else {
                self.current.push(b);
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn commands_encode_as_the_reference_writes_them() {
        assert_eq!(DynoCommand::Identify.encode(), "*IDN?\r\n");
        assert_eq!(DynoCommand::OutputData.encode(), "OD\r\n");
        assert_eq!(DynoCommand::SpeedPoint(1500.0).encode(), "N1500\r\n");
        assert_eq!(DynoCommand::TorquePoint(0.35).encode(), "Q0.35\r\n");
        assert_eq!(DynoCommand::BrakeCurrent(12.5).encode(), "I12.5\r\n");
        assert_eq!(
            DynoCommand::ReadoutUnit(TorqueUnit::NMm).encode(),
            "UR6\r\n"
        );
        for c in ["Q", "N", "I", "R"] {
            assert_eq!(DynoCommand::parse(c).unwrap().encode(), format!("{c}\r\n"));
        }
    }

    #[test]
    fn every_command_round_trips() {
        let all = [
            DynoCommand::Identify,
            DynoCommand::OutputData,
            DynoCommand::TorquePoint(0.7),
            DynoCommand::TorqueOff,
            DynoCommand::SpeedPoint(3000.0),
            DynoCommand::SpeedOff,
            DynoCommand::BrakeCurrent(99.99),
            DynoCommand::BrakeOff,
            DynoCommand::ReadoutUnit(TorqueUnit::OzIn),
            DynoCommand::Reset,
        ];
        for c in all {
            let line = c.encode();
            assert_eq!(DynoCommand::parse(line.trim_end()).unwrap(), c, "{line:?}");
        }
    }

    fn reading(speed_rpm: f64, torque: f64, direction: Direction) -> Reading {
        Reading {
            speed_rpm,
            torque,
            direction,
        }
    }

    /// The manual's format, `SxxxxxTxxxxxR` (DSP6001, computer-controlled
    /// operation, command set) and the DSP7000's six speed digits, filled in
    /// as the instrument fills them: no leading zeros, a decimal point always.
    #[test]
    fn readings_in_the_manuals_fixed_format_parse() {
        let r = Reading::parse("S 3450T.7663R").unwrap();
        assert_eq!(
            r,
            Reading {
                speed_rpm: 3450.0,
                torque: 0.7663,
                direction: Direction::Clockwise
            }
        );
        let r = Reading::parse("S 1200T0.120L").unwrap();
        assert_eq!((r.speed_rpm, r.torque), (1200.0, 0.12));
        assert_eq!(r.direction, Direction::CounterClockwise);
        let r = Reading::parse("S    0T 0.00A").unwrap();
        assert_eq!((r.speed_rpm, r.direction), (0.0, Direction::Alarm));
        assert_eq!(Reading::parse("S99999T9999.R").unwrap().torque, 9999.0);
        assert_eq!(Reading::parse("S20994T-0.01R").unwrap().torque, -0.01);
        // DSP7000: six characters of speed.
        assert_eq!(
            Reading::parse("S123456T12.34R").unwrap().speed_rpm,
            123_456.0
        );
        // The direction sits at a fixed place: the 13th character.
        for (speed, torque) in [(20_994.0, -0.0001), (6729.0, 0.0895), (2.0, 0.49986)] {
            let line = Reading {
                speed_rpm: speed,
                torque,
                direction: Direction::Clockwise,
            }
            .encode(3);
            assert_eq!(line.len(), 15, "{line:?}");
            assert_eq!(&line[12..13], "R", "{line:?}");
            assert_eq!(&line[6..7], "T", "{line:?}");
        }
        let r = reading(2.0, 0.49986, Direction::Clockwise);
        assert_eq!(r.encode(3), "S    2T0.500R\r\n");
        let r = reading(20_994.4, -0.0001, Direction::CounterClockwise);
        assert_eq!(r.encode(3), "S20994T0.000L\r\n", "minus zero is zero");
        let r = reading(20_994.0, -0.004, Direction::Clockwise);
        assert_eq!(
            r.encode(3),
            "S20994T0.000R\r\n",
            "a sign's lost decimal is no reason to lose one"
        );
        let r = reading(150.0, -0.25, Direction::Clockwise);
        assert_eq!(r.encode(3), "S  150T-0.25R\r\n", "a sign costs a decimal");
        let big = reading(1e6, 123_456.0, Direction::Clockwise);
        assert_eq!(
            big.encode(1),
            "S99999T9999.R\r\n",
            "past the field: its largest value"
        );
    }

    #[test]
    fn garbage_readings_are_errors() {
        for bad in [
            "",
            "S",
            "S12T0.5",
            "S3450T0.7663R",
            "S   12T   5.R0",
            "S   12T    5R",
            "X   12T  0.5R",
            "S 1x2T  0.5R",
            "S   12T  0.5Z",
            "S     T    .R",
            "S   12T0.5.5R",
            "S0  12T  0.5R",
            "S   12T 0-.5R",
            "S   12T  0.5R ",
        ] {
            let e = Reading::parse(bad).expect_err(bad).to_string();
            assert!(e.contains("SxxxxxTxxxxxR"), "{e}");
        }
        assert!(DynoCommand::parse("Qabc").is_err());
        assert!(DynoCommand::parse("UR9").is_err());
        assert!(DynoCommand::parse("HELLO").is_err());
    }

    #[test]
    fn units_convert_to_newton_metres() {
        assert_eq!(TorqueUnit::from_name("n.mm"), Some(TorqueUnit::NMm));
        assert!((TorqueUnit::OzIn.newton_metres() - 0.00706155).abs() < 1e-8);
        assert_eq!(TorqueUnit::from_code(8), Some(TorqueUnit::NM));
        assert_eq!(TorqueUnit::from_code(9), None);
    }

    #[test]
    fn splitter_finds_lines_and_bounds_garbage() {
        let mut s = LineSplitter::default();
        assert!(s.feed(b"S1T0.1").is_empty());
        let lines = s.feed(b"R\r\nOD\n");
        assert_eq!(lines, vec![Ok("S1T0.1R".to_string()), Ok("OD".to_string())]);
        let long = vec![b'x'; 500];
        let out = s.feed(&[long.as_slice(), b"\r\n"].concat());
        assert_eq!(out, vec![Err(LineError::TooLong)]);
    }

    proptest! {
        #[test]
        fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
            let mut s = LineSplitter::default();
            for line in s.feed(&bytes).into_iter().flatten() {
                let _ = Reading::parse(&line);
                let _ = DynoCommand::parse(&line);
            }
        }
    }
}
