//! XBee 802.15.4 API frames, as the robot's radio and the host's radio
//! exchange them over the serial line (shared reference: robot-link.md).
//!
//! A frame is `0x7E`, a big-endian length of the frame data, the frame data
//! (API identifier first), and a checksum `0xFF - sum(frame data)`. In API
//! mode 2 every byte after the start byte that is `0x7E 0x7D 0x11 0x13` is
//! sent as `0x7D` and the byte XOR `0x20`; length and checksum are computed on
//! the unescaped bytes. [`FrameDecoder`] takes bytes as they arrive, in any
//! split, and yields whole frames; it skips garbage, drops frames with a bad
//! checksum or a length their API identifier cannot have (counting each),
//! and on any bad frame drops only the start byte and scans on, so a frame
//! inside a broken one's false length is still found. A partial frame on a
//! quiet line is given up with [`FrameDecoder::expire`]: the caller owns the
//! clock. It never panics.

use thiserror::Error;

/// Start delimiter of every frame.
pub const START: u8 = 0x7E;
/// Escape byte of API mode 2.
pub const ESCAPE: u8 = 0x7D;
const XON: u8 = 0x11;
const XOFF: u8 = 0x13;

/// Most RF data one 802.15.4 frame carries, bytes.
pub const MAX_RF_DATA: usize = 100;
/// Longest frame data a valid frame can have: the longest header (API id,
/// frame id or source address, RSSI or destination, options) plus RF data.
pub const MAX_FRAME_DATA: usize = 11 + MAX_RF_DATA;

/// API identifiers of the 802.15.4 XBee's frames.
pub mod api {
    /// TX request with a 64-bit destination address.
    pub const TX_REQUEST_64: u8 = 0x00;
    /// TX request with a 16-bit destination address.
    pub const TX_REQUEST_16: u8 = 0x01;
    /// Local AT command, applied at once.
    pub const AT_COMMAND: u8 = 0x08;
    /// Local AT command, queued until `AC` or another 0x08.
    pub const AT_COMMAND_QUEUED: u8 = 0x09;
    /// Remote AT command request.
    pub const REMOTE_AT_COMMAND: u8 = 0x17;
    /// RX packet from a 64-bit source address.
    pub const RX_PACKET_64: u8 = 0x80;
    /// RX packet from a 16-bit source address.
    pub const RX_PACKET_16: u8 = 0x81;
    /// RX I/O sample, 64-bit source.
    pub const RX_IO_64: u8 = 0x82;
    /// RX I/O sample, 16-bit source.
    pub const RX_IO_16: u8 = 0x83;
    /// Answer to a local AT command.
    pub const AT_RESPONSE: u8 = 0x88;
    /// Transmit status of an earlier TX request.
    pub const TX_STATUS: u8 = 0x89;
    /// Modem status (reset, associated, …).
    pub const MODEM_STATUS: u8 = 0x8A;
    /// Answer to a remote AT command.
    pub const REMOTE_AT_RESPONSE: u8 = 0x97;
}

/// Longest AT command parameter or register value a frame carries, bytes
/// (`NI` is the longest register the rig reads: 20 characters).
pub const MAX_AT_VALUE: usize = 32;

/// The frame-data lengths (API identifier included) a frame with `api_id`
/// can have on an 802.15.4 XBee, or `None` for an identifier that module
/// never sends. A decoder that knows these does not wait for 68 bytes
/// because one bit of a TX status's length flipped.
pub fn frame_data_lengths(api_id: u8) -> Option<std::ops::RangeInclusive<usize>> {
    use api::*;
    Some(match api_id {
        TX_REQUEST_64 => 11..=11 + MAX_RF_DATA,
        TX_REQUEST_16 => 5..=5 + MAX_RF_DATA,
        AT_COMMAND | AT_COMMAND_QUEUED => 4..=4 + MAX_AT_VALUE,
        REMOTE_AT_COMMAND => 15..=15 + MAX_AT_VALUE,
        RX_PACKET_64 | RX_IO_64 => 11..=11 + MAX_RF_DATA,
        RX_PACKET_16 | RX_IO_16 => 5..=5 + MAX_RF_DATA,
        AT_RESPONSE => 5..=5 + MAX_AT_VALUE,
        TX_STATUS => 3..=3,
        MODEM_STATUS => 2..=2,
        REMOTE_AT_RESPONSE => 15..=15 + MAX_AT_VALUE,
        _ => return None,
    })
}

/// XBee API mode: 1 sends bytes as they are, 2 escapes the special ones.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ApiMode {
    /// API mode 1 (`ATAP1`).
    Unescaped,
    /// API mode 2 (`ATAP2`), escaped.
    Escaped,
}

impl ApiMode {
    /// The mode of `ATAP` value 1 or 2.
    pub fn from_number(n: u8) -> Option<Self> {
        match n {
            1 => Some(ApiMode::Unescaped),
            2 => Some(ApiMode::Escaped),
            _ => None,
        }
    }

    /// The `ATAP` value of this mode.
    pub fn number(self) -> u8 {
        match self {
            ApiMode::Unescaped => 1,
            ApiMode::Escaped => 2,
        }
    }
}

/// Outcome of a transmission, from a TX status frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TxOutcome {
    /// 0: delivered and acknowledged.
    Success,
    /// 1: no acknowledgement from the destination.
    NoAck,
    /// 2: the channel was never clear.
    CcaFailure,
    /// 3: purged.
    Purged,
    /// Any other status byte.
    Other(u8),
}

impl TxOutcome {
    /// The outcome of a status byte.
    pub fn from_byte(b: u8) -> Self {
        match b {
            0 => TxOutcome::Success,
            1 => TxOutcome::NoAck,
            2 => TxOutcome::CcaFailure,
            3 => TxOutcome::Purged,
            other => TxOutcome::Other(other),
        }
    }

    /// The status byte of this outcome.
    pub fn byte(self) -> u8 {
        match self {
            TxOutcome::Success => 0,
            TxOutcome::NoAck => 1,
            TxOutcome::CcaFailure => 2,
            TxOutcome::Purged => 3,
            TxOutcome::Other(b) => b,
        }
    }

    /// A lower-case description for messages.
    pub fn describe(self) -> String {
        match self {
            TxOutcome::Success => "success".into(),
            TxOutcome::NoAck => "no ACK".into(),
            TxOutcome::CcaFailure => "CCA failure".into(),
            TxOutcome::Purged => "purged".into(),
            TxOutcome::Other(b) => format!("status 0x{b:02X}"),
        }
    }
}

/// One API frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Frame {
    /// Host to its radio: send `data` to `destination`.
    TxRequest16 {
        /// Frame id echoed in the TX status; 0 asks for none.
        frame_id: u8,
        /// 16-bit destination address.
        destination: u16,
        /// Transmit options (0: with MAC acknowledgement).
        options: u8,
        /// RF data, at most [`MAX_RF_DATA`] bytes.
        data: Vec<u8>,
    },
    /// Radio to host: `data` arrived from `source`.
    RxPacket16 {
        /// 16-bit source address.
        source: u16,
        /// Received signal strength, −dBm.
        rssi: u8,
        /// Receive options.
        options: u8,
        /// RF data.
        data: Vec<u8>,
    },
    /// Radio to host: how the TX request with `frame_id` went.
    TxStatus {
        /// The request's frame id.
        frame_id: u8,
        /// What happened.
        outcome: TxOutcome,
    },
    /// Any other valid API frame (modem status, AT responses, …).
    Other {
        /// Its API identifier.
        api_id: u8,
        /// The rest of its frame data.
        data: Vec<u8>,
    },
}

/// Why bytes are not a frame.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum FrameError {
    /// RF data over the module's limit.
    #[error("RF data of {0} bytes is over the 802.15.4 limit of {MAX_RF_DATA}")]
    TooLong(usize),
    /// Frame data too short for its API identifier.
    #[error("frame 0x{api_id:02X} needs at least {needed} bytes of frame data, got {got}")]
    TooShort {
        /// The API identifier.
        api_id: u8,
        /// Bytes it needs.
        needed: usize,
        /// Bytes there were.
        got: usize,
    },
    /// No frame data at all.
    #[error("empty frame data")]
    Empty,
}

/// `0xFF` minus the low byte of the sum of `frame_data`.
pub fn checksum(frame_data: &[u8]) -> u8 {
    0xFF - frame_data.iter().fold(0u8, |sum, b| sum.wrapping_add(*b))
}

fn needs_escape(b: u8) -> bool {
    matches!(b, START | ESCAPE | XON | XOFF)
}

fn push_byte(out: &mut Vec<u8>, b: u8, mode: ApiMode) {
    if mode == ApiMode::Escaped && needs_escape(b) {
        out.push(ESCAPE);
        out.push(b ^ 0x20);
    } else {
        out.push(b);
    }
}

/// Wrap `frame_data` into a frame: start byte, length, data, checksum, with
/// escaping in mode 2.
pub fn wrap(frame_data: &[u8], mode: ApiMode) -> Vec<u8> {
    let mut out = Vec::with_capacity(frame_data.len() + 8);
    out.push(START);
    let len = frame_data.len() as u16;
    for b in len
        .to_be_bytes()
        .into_iter()
        .chain(frame_data.iter().copied())
    {
        push_byte(&mut out, b, mode);
    }
    push_byte(&mut out, checksum(frame_data), mode);
    out
}

impl Frame {
    /// The frame data (API identifier first), unescaped.
    pub fn frame_data(&self) -> Result<Vec<u8>, FrameError> {
        let mut out = Vec::new();
        match self {
            Frame::TxRequest16 {
                frame_id,
                destination,
                options,
                data,
            } => {
                if data.len() > MAX_RF_DATA {
                    return Err(FrameError::TooLong(data.len()));
                }
                out.push(api::TX_REQUEST_16);
                out.push(*frame_id);
                out.extend_from_slice(&destination.to_be_bytes());
                out.push(*options);
                out.extend_from_slice(data);
            }
            Frame::RxPacket16 {
                source,
                rssi,
                options,
                data,
            } => {
                if data.len() > MAX_RF_DATA {
                    return Err(FrameError::TooLong(data.len()));
                }
                out.push(api::RX_PACKET_16);
                out.extend_from_slice(&source.to_be_bytes());
                out.push(*rssi);
                out.push(*options);
                out.extend_from_slice(data);
            }
            Frame::TxStatus { frame_id, outcome } => {
                out.extend_from_slice(&[api::TX_STATUS, *frame_id, outcome.byte()]);
            }
            Frame::Other { api_id, data } => {
                if data.len() + 1 > MAX_FRAME_DATA {
                    return Err(FrameError::TooLong(data.len()));
                }
                out.push(*api_id);
                out.extend_from_slice(data);
            }
        }
        Ok(out)
    }

    /// The frame on the wire in `mode`.
    pub fn encode(&self, mode: ApiMode) -> Result<Vec<u8>, FrameError> {
        Ok(wrap(&self.frame_data()?, mode))
    }

    /// Parse unescaped frame data (API identifier first).
    pub fn parse(frame_data: &[u8]) -> Result<Frame, FrameError> {
        let (&api_id, rest) = frame_data.split_first().ok_or(FrameError::Empty)?;
        let need = |needed: usize| {
            if frame_data.len() < needed {
                Err(FrameError::TooShort {
                    api_id,
                    needed,
                    got: frame_data.len(),
                })
            } else {
                Ok(())
            }
        };
        Ok(match api_id {
            api::TX_REQUEST_16 => {
                need(5)?;
                Frame::TxRequest16 {
                    frame_id: rest[0],
                    destination: u16::from_be_bytes([rest[1], rest[2]]),
                    options: rest[3],
                    data: rest[4..].to_vec(),
                }
            }
            api::RX_PACKET_16 => {
                need(5)?;
                Frame::RxPacket16 {
                    source: u16::from_be_bytes([rest[0], rest[1]]),
                    rssi: rest[2],
                    options: rest[3],
                    data: rest[4..].to_vec(),
                }
            }
            api::TX_STATUS => {
                need(3)?;
                Frame::TxStatus {
                    frame_id: rest[0],
                    outcome: TxOutcome::from_byte(rest[1]),
                }
            }
            _ => Frame::Other {
                api_id,
                data: rest.to_vec(),
            },
        })
    }
}

/// What a [`FrameDecoder`] has seen.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DecoderStats {
    /// Good frames returned.
    pub frames: u64,
    /// Frames dropped for a checksum that did not add up.
    pub bad_checksum: u64,
    /// Start bytes dropped for a length its API identifier cannot have
    /// ([`frame_data_lengths`]), or an identifier the module never sends.
    pub bad_length: u64,
    /// Start bytes dropped because the rest of their frame never came
    /// ([`FrameDecoder::expire`], called after a quiet gap on the line).
    pub timed_out: u64,
    /// Frames cut short by the next start byte (mode 2), or whose frame data
    /// did not parse.
    pub malformed: u64,
    /// Bytes skipped while looking for a start byte.
    pub skipped_bytes: u64,
}

/// Why a candidate frame at the head of the buffer is unusable, or not yet
/// complete.
enum Attempt {
    /// A frame and the raw bytes it took.
    Frame(Vec<u8>, usize),
    /// More bytes are needed.
    Incomplete,
    /// Drop the start byte and look again.
    BadLength,
    /// Drop the start byte and look again.
    BadChecksum,
    /// A start byte arrived inside the frame (mode 2): drop up to it.
    Truncated(usize),
}

/// Streaming frame decoder: feed it bytes as they arrive, take frames out.
#[derive(Debug, Clone)]
pub struct FrameDecoder {
    mode: ApiMode,
    buffer: Vec<u8>,
    stats: DecoderStats,
}

impl FrameDecoder {
    /// A decoder for `mode`.
    pub fn new(mode: ApiMode) -> Self {
        FrameDecoder {
            mode,
            buffer: Vec::new(),
            stats: DecoderStats::default(),
        }
    }

    /// What it has seen so far.
    pub fn stats(&self) -> DecoderStats {
        self.stats
    }

    /// Bytes waiting for the rest of their frame.
    pub fn pending(&self) -> usize {
        self.buffer.len()
    }

    /// Take the bytes still waiting for the rest of their frame (to read
    /// them in another mode).
    pub fn take_pending(&mut self) -> Vec<u8> {
        std::mem::take(&mut self.buffer)
    }

    /// Append received bytes.
    pub fn feed(&mut self, bytes: &[u8]) {
        self.buffer.extend_from_slice(bytes);
    }

    /// Give up on the partial frame at the head of the buffer: the line went
    /// quiet before the rest of it came, so its length was false. Drops its
    /// start byte only (the bytes after it may hold whole frames; take them
    /// with [`FrameDecoder::next_frame`]). Returns whether there was one.
    pub fn expire(&mut self) -> bool {
        if self.buffer.first() != Some(&START) {
            return false;
        }
        self.stats.timed_out += 1;
        self.buffer.drain(..1);
        true
    }

    /// The next complete, valid frame, if the bytes fed so far hold one.
    pub fn next_frame(&mut self) -> Option<Frame> {
        loop {
            match self.buffer.iter().position(|&b| b == START) {
                None => {
                    self.stats.skipped_bytes += self.buffer.len() as u64;
                    self.buffer.clear();
                    return None;
                }
                Some(0) => {}
                Some(i) => {
                    self.stats.skipped_bytes += i as u64;
                    self.buffer.drain(..i);
                }
            }
            match self.attempt() {
                Attempt::Incomplete => return None,
                Attempt::BadLength => {
                    self.stats.bad_length += 1;
                    self.buffer.drain(..1);
                }
                Attempt::BadChecksum => {
                    self.stats.bad_checksum += 1;
                    self.buffer.drain(..1);
                }
                Attempt::Truncated(at) => {
                    self.stats.malformed += 1;
                    self.buffer.drain(..at);
                }
                Attempt::Frame(data, used) => {
                    self.buffer.drain(..used);
                    match Frame::parse(&data) {
                        Ok(frame) => {
                            self.stats.frames += 1;
                            return Some(frame);
                        }
                        Err(_) => self.stats.malformed += 1,
                    }
                }
            }
        }
    }

    /// Try to read one frame starting at the start byte at `buffer[0]`.
    fn attempt(&self) -> Attempt {
        let mut reader = Unescaper {
            raw: &self.buffer,
            at: 1,
            mode: self.mode,
        };
        let mut length = [0u8; 2];
        for b in &mut length {
            match reader.next() {
                Ok(v) => *b = v,
                Err(e) => return e,
            }
        }
        let length = usize::from(u16::from_be_bytes(length));
        if length == 0 || length > MAX_FRAME_DATA {
            return Attempt::BadLength;
        }
        let api_id = match reader.next() {
            Ok(v) => v,
            Err(e) => return e,
        };
        if !frame_data_lengths(api_id).is_some_and(|ok| ok.contains(&length)) {
            return Attempt::BadLength;
        }
        let mut data = Vec::with_capacity(length);
        data.push(api_id);
        for _ in 1..length {
            match reader.next() {
                Ok(v) => data.push(v),
                Err(e) => return e,
            }
        }
        let sum = match reader.next() {
            Ok(v) => v,
            Err(e) => return e,
        };
        if checksum(&data) != sum {
            return Attempt::BadChecksum;
        }
        Attempt::Frame(data, reader.at)
    }
}

/// Reads unescaped bytes from a raw buffer.
struct Unescaper<'a> {
    raw: &'a [u8],
    at: usize,
    mode: ApiMode,
}

impl Unescaper<'_> {
    fn next(&mut self) -> Result<u8, Attempt> {
        let b = *self.raw.get(self.at).ok_or(Attempt::Incomplete)?;
        if self.mode == ApiMode::Unescaped {
            self.at += 1;
            return Ok(b);
        }
        match b {
            START => Err(Attempt::Truncated(self.at)),
            ESCAPE => {
                let next = *self.raw.get(self.at + 1).ok_or(Attempt::Incomplete)?;
                if next == START {
                    return Err(Attempt::Truncated(self.at + 1));
                }
                self.at += 2;
                Ok(next ^ 0x20)
            }
            _ => {
                self.at += 1;
                Ok(b)
            }
        }
    }
}

#[cfg(test)]
#[path = "xbee_tests.rs"]
mod tests;
