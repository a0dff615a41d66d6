//! The XBee module between the host's serial line and the firmware twin: it
//! decodes the host's TX requests, answers each one that has a frame id with
//! a TX status (as the host's own radio would), hands the payloads addressed
//! to the robot to the twin, and wraps the twin's payloads in RX packets.
//! Faults are applied here, where a real link loses and garbles things.

use crate::faults::FaultConfig;
use rand_chacha::ChaCha8Rng;
use rig_wire::payload::Payload;
use rig_wire::xbee::{ApiMode, Frame, FrameDecoder, TxOutcome};
use std::collections::VecDeque;

/// Broadcast address: every robot takes it.
pub const BROADCAST: u16 = 0xFFFF;

/// What the radio has counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RadioStats {
    /// TX requests decoded from the host.
    pub requests: u64,
    /// Requests lost in the air (answered "no ACK").
    pub requests_lost: u64,
    /// Frames to the host lost.
    pub replies_lost: u64,
    /// Bytes corrupted, both ways.
    pub bytes_corrupted: u64,
}

/// The emulated radio.
pub struct Radio {
    mode: ApiMode,
    address: u16,
    decoder: FrameDecoder,
    faults: FaultConfig,
    rng: ChaCha8Rng,
    /// Bytes for the host, in order, with the robot time (ms) they may go.
    outbox: VecDeque<(u64, Vec<u8>)>,
    stats: RadioStats,
}

impl Radio {
    /// A radio in `mode` in front of the robot at `address`.
    pub fn new(mode: ApiMode, address: u16, faults: FaultConfig, rng: ChaCha8Rng) -> Self {
        Radio {
            mode,
            address,
            decoder: FrameDecoder::new(mode),
            faults,
            rng,
            outbox: VecDeque::new(),
            stats: RadioStats::default(),
        }
    }

    /// What it has counted.
    pub fn stats(&self) -> RadioStats {
        self.stats
    }

    /// Bytes waiting to go to the host.
    pub fn backlog(&self) -> usize {
        self.outbox.iter().map(|(_, b)| b.len()).sum()
    }

    /// Take bytes from the host; returns the payloads for the robot.
    pub fn from_host(&mut self, bytes: &[u8], now_ms: u64) -> Vec<Payload> {
        if self.faults.silent {
            return Vec::new();
        }
        let mut bytes = bytes.to_vec();
        self.stats.bytes_corrupted += self.faults.corrupt(&mut self.rng, &mut bytes) as u64;
        self.decoder.feed(&bytes);
        let mut delivered = Vec::new();
        while let Some(frame) = self.decoder.next_frame() {
            let Frame::TxRequest16 {
                frame_id,
                destination,
                data,
                ..
            } = frame
            else {
                continue;
            };
            self.stats.requests += 1;
            let reaches = destination == self.address || destination == BROADCAST;
            let lost = reaches && self.faults.lose_frame(&mut self.rng);
            if lost {
                self.stats.requests_lost += 1;
            }
            let outcome = if reaches && !lost {
                TxOutcome::Success
            } else {
                TxOutcome::NoAck
            };
            if frame_id != 0 {
                // At once: it comes from the host's own radio, not the robot.
                self.queue(Frame::TxStatus { frame_id, outcome }, now_ms);
            }
            if outcome == TxOutcome::Success
                && let Ok(p) = Payload::decode(&data)
            {
                delivered.push(p);
            }
        }
        delivered
    }

    /// Send a payload from the robot to the host.
    pub fn to_host(&mut self, payload: &Payload, now_ms: u64) {
        if self.faults.silent {
            return;
        }
        if self.faults.lose_frame(&mut self.rng) {
            self.stats.replies_lost += 1;
            return;
        }
        let frame = Frame::RxPacket16 {
            source: self.address,
            rssi: 40,
            options: 0,
            data: payload.encode(),
        };
        let delay = self.faults.reply_delay.as_millis() as u64;
        self.queue(frame, now_ms + delay);
    }

    fn queue(&mut self, frame: Frame, at_ms: u64) {
        let Ok(mut bytes) = frame.encode(self.mode) else {
            return;
        };
        self.stats.bytes_corrupted += self.faults.corrupt(&mut self.rng, &mut bytes) as u64;
        self.outbox.push_back((at_ms, bytes));
    }

    /// Up to `budget` bytes that may go on the line at `now_ms`, in order.
    pub fn take_for_line(&mut self, budget: usize, now_ms: u64) -> Vec<u8> {
        let mut out = Vec::new();
        while out.len() < budget {
            let Some((at, bytes)) = self.outbox.front_mut() else {
                break;
            };
            if *at > now_ms {
                break;
            }
            let room = budget - out.len();
            if bytes.len() <= room {
                out.extend_from_slice(bytes);
                self.outbox.pop_front();
            } else {
                out.extend(bytes.drain(..room));
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn radio(faults: FaultConfig) -> Radio {
        Radio::new(
            ApiMode::Unescaped,
            0x2052,
            faults,
            ChaCha8Rng::seed_from_u64(1),
        )
    }

    fn request(frame_id: u8, destination: u16) -> Vec<u8> {
        Frame::TxRequest16 {
            frame_id,
            destination,
            options: 0,
            data: vec![0, 0x8E],
        }
        .encode(ApiMode::Unescaped)
        .unwrap()
    }

    fn frames(bytes: &[u8]) -> Vec<Frame> {
        let mut d = FrameDecoder::new(ApiMode::Unescaped);
        d.feed(bytes);
        std::iter::from_fn(|| d.next_frame()).collect()
    }

    #[test]
    fn request_gets_a_status_and_reaches_the_robot() {
        let mut r = radio(FaultConfig::default());
        let delivered = r.from_host(&request(7, 0x2052), 0);
        assert_eq!(delivered, vec![Payload::new(0x8E, vec![])]);
        let out = frames(&r.take_for_line(usize::MAX, 0));
        assert_eq!(
            out,
            vec![Frame::TxStatus {
                frame_id: 7,
                outcome: TxOutcome::Success
            }]
        );
    }

    #[test]
    fn other_address_is_not_acknowledged_and_frame_id_zero_gets_no_status() {
        let mut r = radio(FaultConfig::default());
        assert!(r.from_host(&request(9, 0x1234), 0).is_empty());
        assert!(r.from_host(&request(0, 0x2052), 0).len() == 1);
        let out = frames(&r.take_for_line(usize::MAX, 0));
        assert_eq!(
            out,
            vec![Frame::TxStatus {
                frame_id: 9,
                outcome: TxOutcome::NoAck
            }]
        );
    }

    #[test]
    fn line_budget_and_reply_delay_hold_bytes_back() {
        let faults = FaultConfig {
            reply_delay: std::time::Duration::from_millis(5),
            ..FaultConfig::default()
        };
        let mut r = radio(faults);
        r.to_host(&Payload::new(0x8E, b"hello".to_vec()), 10);
        assert!(r.take_for_line(usize::MAX, 14).is_empty());
        let first = r.take_for_line(4, 15);
        assert_eq!(first.len(), 4);
        let rest = r.take_for_line(usize::MAX, 15);
        assert_eq!(frames(&[first, rest].concat()).len(), 1);
    }

    #[test]
    fn silent_radio_says_nothing() {
        let mut r = radio(FaultConfig {
            silent: true,
            ..FaultConfig::default()
        });
        assert!(r.from_host(&request(1, 0x2052), 0).is_empty());
        r.to_host(&Payload::new(0x8E, vec![]), 0);
        assert_eq!(r.backlog(), 0);
    }
}
