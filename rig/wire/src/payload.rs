//! The imageproc payload inside an XBee frame's RF data:
//! `[status: u8][type: u8][data…]`, `type` being the command id. Multi-byte
//! fields inside `data` are little-endian (the robot's dsPIC); the readers
//! and writers here are what every command's encoding is built from.

use thiserror::Error;

/// One imageproc packet.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Payload {
    /// Status byte (0 from the host).
    pub status: u8,
    /// Command id.
    pub command: u8,
    /// Command data.
    pub data: Vec<u8>,
}

/// Why bytes are not a payload or not a command's data.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum PayloadError {
    /// Fewer than the two header bytes.
    #[error("payload of {0} bytes is shorter than its 2-byte header")]
    TooShort(usize),
    /// Data of the wrong length for its command.
    #[error("{command}: data of {got} bytes, expected {expected}")]
    WrongLength {
        /// The command's name.
        command: &'static str,
        /// What it needs.
        expected: String,
        /// What there was.
        got: usize,
    },
    /// The data would not fit in one packet.
    #[error("{command}: {got} bytes of data do not fit in one packet (at most {max})")]
    TooLong {
        /// The command's name.
        command: &'static str,
        /// What it needs.
        got: usize,
        /// The most there is room for.
        max: usize,
    },
    /// An unknown command id.
    #[error("unknown command id 0x{0:02X}")]
    UnknownCommand(u8),
}

/// Most command data one packet carries: the XBee RF data less the header.
pub const MAX_DATA: usize = crate::xbee::MAX_RF_DATA - 2;

impl Payload {
    /// A host packet (status 0).
    pub fn new(command: u8, data: Vec<u8>) -> Self {
        Payload {
            status: 0,
            command,
            data,
        }
    }

    /// The RF data bytes.
    pub fn encode(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.data.len() + 2);
        out.push(self.status);
        out.push(self.command);
        out.extend_from_slice(&self.data);
        out
    }

    /// Parse RF data.
    pub fn decode(rf_data: &[u8]) -> Result<Payload, PayloadError> {
        match rf_data {
            [status, command, data @ ..] => Ok(Payload {
                status: *status,
                command: *command,
                data: data.to_vec(),
            }),
            _ => Err(PayloadError::TooShort(rf_data.len())),
        }
    }
}

/// Little-endian writer for command data.
#[derive(Debug, Default)]
pub struct Writer(pub Vec<u8>);

impl Writer {
    /// Append an `i16`.
    pub fn i16(&mut self, v: i16) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    /// Append a `u16`.
    pub fn u16(&mut self, v: u16) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    /// Append a `u32`.
    pub fn u32(&mut self, v: u32) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    /// Append an `f32`.
    pub fn f32(&mut self, v: f32) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
}

/// Little-endian reader over command data whose length was checked first.
#[derive(Debug)]
pub struct Reader<'a> {
    data: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    /// Read from `data`.
    pub fn new(data: &'a [u8]) -> Self {
        Reader { data, at: 0 }
    }

    fn take<const N: usize>(&mut self) -> [u8; N] {
        // Callers check lengths first; a short read yields zeros, not a panic.
        let mut out = [0u8; N];
        let end = (self.at + N).min(self.data.len());
        let n = end.saturating_sub(self.at);
        out[..n].copy_from_slice(&self.data[self.at..end]);
        self.at += N;
        out
    }
    /// Next `i16`.
    pub fn i16(&mut self) -> i16 {
        i16::from_le_bytes(self.take())
    }
    /// Next `u16`.
    pub fn u16(&mut self) -> u16 {
        u16::from_le_bytes(self.take())
    }
    /// Next `u32`.
    pub fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take())
    }
    /// Next `f32`.
    pub fn f32(&mut self) -> f32 {
        f32::from_le_bytes(self.take())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_then_data() {
        let p = Payload::new(0x8E, vec![]);
        assert_eq!(p.encode(), vec![0x00, 0x8E]);
        assert_eq!(
            Payload::decode(&[0x03, 0x1F, 1, 2]).unwrap().data,
            vec![1, 2]
        );
        assert_eq!(Payload::decode(&[0x03]), Err(PayloadError::TooShort(1)));
    }

    #[test]
    fn fields_are_little_endian() {
        let mut w = Writer::default();
        w.i16(-2).u16(0x1234).u32(0xA1B2C3D4).f32(1.0);
        assert_eq!(
            w.0,
            [
                0xFE, 0xFF, 0x34, 0x12, 0xD4, 0xC3, 0xB2, 0xA1, 0x00, 0x00, 0x80, 0x3F
            ]
        );
        let mut r = Reader::new(&w.0);
        assert_eq!(
            (r.i16(), r.u16(), r.u32(), r.f32()),
            (-2, 0x1234, 0xA1B2C3D4, 1.0)
        );
        assert_eq!(r.u16(), 0, "reading past the end gives zeros, not a panic");
    }
}
