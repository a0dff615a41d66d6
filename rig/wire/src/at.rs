//! XBee AT command frames, local (0x08, 0x09 → 0x88) and remote (0x17 →
//! 0x97), as a host library asks its radio for its settings (shared
//! reference: robot-link.md, "Local AT commands"). Pure codecs over the
//! frame data of [`crate::xbee::Frame::Other`].

use crate::xbee::{Frame, api};

/// Status byte of an AT response.
pub mod status {
    /// The command was carried out.
    pub const OK: u8 = 0;
    /// It failed.
    pub const ERROR: u8 = 1;
    /// No such command.
    pub const INVALID_COMMAND: u8 = 2;
    /// The parameter is out of range.
    pub const INVALID_PARAMETER: u8 = 3;
    /// A remote command got no answer.
    pub const NO_RESPONSE: u8 = 4;
}

/// An AT command, local or remote, from the host.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AtCommand {
    /// Frame id; 0 asks for no answer.
    pub frame_id: u8,
    /// The two command characters, e.g. `*b"MY"`.
    pub command: [u8; 2],
    /// The parameter; empty reads the register.
    pub parameter: Vec<u8>,
    /// Queued (0x09): applied at the next `AC` or 0x08 command.
    pub queued: bool,
    /// For a remote command: the 64-bit and 16-bit destination.
    pub remote: Option<(u64, u16)>,
}

impl AtCommand {
    /// The AT command in `frame`, if it is one.
    pub fn from_frame(frame: &Frame) -> Option<AtCommand> {
        let Frame::Other { api_id, data } = frame else {
            return None;
        };
        match *api_id {
            api::AT_COMMAND | api::AT_COMMAND_QUEUED if data.len() >= 3 => Some(AtCommand {
                frame_id: data[0],
                command: [data[1], data[2]],
                parameter: data[3..].to_vec(),
                queued: *api_id == api::AT_COMMAND_QUEUED,
                remote: None,
            }),
            api::REMOTE_AT_COMMAND if data.len() >= 14 => {
                let long = u64::from_be_bytes(data[1..9].try_into().expect("8 bytes"));
                let short = u16::from_be_bytes([data[9], data[10]]);
                Some(AtCommand {
                    frame_id: data[0],
                    command: [data[12], data[13]],
                    parameter: data[14..].to_vec(),
                    queued: false,
                    remote: Some((long, short)),
                })
            }
            _ => None,
        }
    }

    /// The command as a frame (what a host library sends).
    pub fn to_frame(&self) -> Frame {
        let mut data = vec![self.frame_id];
        let api_id = match self.remote {
            None => {
                data.extend_from_slice(&self.command);
                if self.queued {
                    api::AT_COMMAND_QUEUED
                } else {
                    api::AT_COMMAND
                }
            }
            Some((long, short)) => {
                data.extend_from_slice(&long.to_be_bytes());
                data.extend_from_slice(&short.to_be_bytes());
                // Options: 0x02 applies the change at once.
                data.push(0x02);
                data.extend_from_slice(&self.command);
                api::REMOTE_AT_COMMAND
            }
        };
        data.extend_from_slice(&self.parameter);
        Frame::Other { api_id, data }
    }
}

/// The answer to an AT command.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AtResponse {
    /// The command's frame id.
    pub frame_id: u8,
    /// The command characters.
    pub command: [u8; 2],
    /// [`status`] byte.
    pub status: u8,
    /// The register's value, for a read.
    pub value: Vec<u8>,
    /// For a remote answer: the answering radio's 64-bit and 16-bit address.
    pub remote: Option<(u64, u16)>,
}

impl AtResponse {
    /// The response as a frame.
    pub fn to_frame(&self) -> Frame {
        let mut data = vec![self.frame_id];
        let api_id = match self.remote {
            None => api::AT_RESPONSE,
            Some((long, short)) => {
                data.extend_from_slice(&long.to_be_bytes());
                data.extend_from_slice(&short.to_be_bytes());
                api::REMOTE_AT_RESPONSE
            }
        };
        data.extend_from_slice(&self.command);
        data.push(self.status);
        data.extend_from_slice(&self.value);
        Frame::Other { api_id, data }
    }

    /// The AT response in `frame`, if it is one.
    pub fn from_frame(frame: &Frame) -> Option<AtResponse> {
        let Frame::Other { api_id, data } = frame else {
            return None;
        };
        match *api_id {
            api::AT_RESPONSE if data.len() >= 4 => Some(AtResponse {
                frame_id: data[0],
                command: [data[1], data[2]],
                status: data[3],
                value: data[4..].to_vec(),
                remote: None,
            }),
            api::REMOTE_AT_RESPONSE if data.len() >= 14 => Some(AtResponse {
                frame_id: data[0],
                remote: Some((
                    u64::from_be_bytes(data[1..9].try_into().expect("8 bytes")),
                    u16::from_be_bytes([data[9], data[10]]),
                )),
                command: [data[11], data[12]],
                status: data[13],
                value: data[14..].to_vec(),
            }),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::xbee::{ApiMode, FrameDecoder};

    fn through_the_line(frame: &Frame) -> Frame {
        let mut d = FrameDecoder::new(ApiMode::Escaped);
        d.feed(&frame.encode(ApiMode::Escaped).unwrap());
        d.next_frame().expect("a frame")
    }

    #[test]
    fn local_and_remote_commands_round_trip_through_the_decoder() {
        for command in [
            AtCommand {
                frame_id: 1,
                command: *b"AP",
                parameter: vec![],
                queued: false,
                remote: None,
            },
            AtCommand {
                frame_id: 2,
                command: *b"CH",
                parameter: vec![0x0C],
                queued: true,
                remote: None,
            },
            AtCommand {
                frame_id: 3,
                command: *b"MY",
                parameter: vec![],
                queued: false,
                remote: Some((0x0013_A200_4000_2052, 0x2052)),
            },
        ] {
            let back = AtCommand::from_frame(&through_the_line(&command.to_frame())).unwrap();
            assert_eq!(back.command, command.command);
            assert_eq!(back.parameter, command.parameter);
            assert_eq!(back.remote, command.remote);
            assert_eq!(back.queued, command.queued);
        }
    }

    #[test]
    fn a_local_response_has_the_reference_layout() {
        let r = AtResponse {
            frame_id: 0x52,
            command: *b"MY",
            status: status::OK,
            value: vec![0x00, 0x01],
            remote: None,
        };
        let Frame::Other { api_id, data } = r.to_frame() else {
            panic!()
        };
        assert_eq!(api_id, 0x88);
        assert_eq!(data, vec![0x52, b'M', b'Y', 0, 0x00, 0x01]);
        assert_eq!(
            AtResponse::from_frame(&through_the_line(&r.to_frame())),
            Some(r)
        );
    }
}
