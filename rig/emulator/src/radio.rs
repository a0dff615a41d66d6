//! The XBee modules between the host's serial line and the firmware twin:
//! the host's radio decodes the host's frames, answers each TX request that
//! has a frame id with a TX status (success, or "no ACK" when the robot's
//! radio did not acknowledge: lost in the air, or a robot that is off),
//! answers local AT commands from its registers and remote ones from the
//! robot's radio's, and hands the payloads addressed to the robot to the
//! twin; the twin's payloads come back as RX packets. Faults are applied
//! here, where a real link loses, garbles and delays things: a delay is
//! latency in the air, not a cap on throughput, and a read-back packet lost
//! in the air is sent again, as the firmware retries it until acknowledged.

use crate::faults::FaultConfig;
use crate::registers::Registers;
use rand_chacha::ChaCha8Rng;
use rig_wire::at::{AtCommand, AtResponse, status};
use rig_wire::payload::Payload;
use rig_wire::xbee::{ApiMode, Frame, FrameDecoder, TxOutcome};
use std::collections::VecDeque;

/// Broadcast address: every robot takes it.
pub const BROADCAST: u16 = 0xFFFF;

/// The 64-bit broadcast address.
pub const BROADCAST_64: u64 = 0xFFFF;

/// The host radio's own 16-bit address unless told otherwise.
pub const HOST_ADDRESS: u16 = 0x0001;

/// Who the two radios say they are, as a client reads them with AT commands
/// (`MY`, `NI`, `CH`, `ID`; docs/xbee-registers.md): `rig emulate robot`'s
/// options, with these defaults.
#[derive(Clone, Debug, PartialEq)]
pub struct RadioIdentity {
    /// The host radio's own 16-bit address (`MY`).
    pub host_address: u16,
    /// The host radio's node identifier (`NI`).
    pub host_node_id: String,
    /// The robot radio's node identifier (`NI`).
    pub robot_node_id: String,
    /// The channel both radios use (`CH`, 0x0B-0x1A).
    pub channel: u8,
    /// The PAN both radios are in (`ID`).
    pub pan_id: u16,
}

impl Default for RadioIdentity {
    fn default() -> Self {
        RadioIdentity {
            host_address: HOST_ADDRESS,
            host_node_id: "RIG HOST".into(),
            robot_node_id: "TAYLROACH".into(),
            channel: 0x0C,
            pan_id: 0x3332,
        }
    }
}

impl RadioIdentity {
    /// Whether a module would take these values beside a robot at
    /// `robot_address`: a message naming the first that it would not.
    pub fn validate(&self, robot_address: u16) -> Result<(), String> {
        for (name, id) in [
            ("host node id", &self.host_node_id),
            ("robot node id", &self.robot_node_id),
        ] {
            if !crate::registers::valid_node_id(id.as_bytes()) {
                return Err(format!(
                    "{name} {id:?}: give at most 20 printable ASCII characters, not starting with a space"
                ));
            }
        }
        if !(0x0B..=0x1A).contains(&self.channel) {
            return Err(format!(
                "channel 0x{:02X}: an 802.15.4 XBee takes 0x0B to 0x1A",
                self.channel
            ));
        }
        if self.host_address == robot_address {
            return Err(format!(
                "host address 0x{:04X} is the robot's too: give the two radios different addresses",
                self.host_address
            ));
        }
        if self.host_address >= 0xFFFE {
            return Err(format!(
                "host address 0x{:04X}: 0xFFFE and 0xFFFF are not addresses (64-bit addressing, broadcast)",
                self.host_address
            ));
        }
        Ok(())
    }
}

/// A frame whose bytes stop coming for this long is given up, ms.
pub const FRAME_GAP_MS: u64 = 50;

/// How often the robot's radio tries a packet the firmware retries before
/// the firmware gives up on it.
const RELIABLE_TRIES: u32 = 100;

/// What the radio has counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RadioStats {
    /// TX requests decoded from the host.
    pub requests: u64,
    /// Requests lost in the air (answered "no ACK").
    pub requests_lost: u64,
    /// Frames to the host lost.
    pub replies_lost: u64,
    /// Read-back packets sent again after a loss in the air.
    pub resent: u64,
    /// Bytes corrupted, both ways.
    pub bytes_corrupted: u64,
    /// AT commands answered, local and remote.
    pub at_commands: u64,
    /// Length bytes with a bit flipped, both ways.
    pub lengths_flipped: u64,
}

/// The emulated pair of radios.
pub struct Radio {
    mode: ApiMode,
    address: u16,
    decoder: FrameDecoder,
    faults: FaultConfig,
    rng: ChaCha8Rng,
    host: Registers,
    robot: Registers,
    /// Frames in the air from the robot, with the robot time (ms) they
    /// reach the host's radio.
    air: VecDeque<(u64, Vec<u8>)>,
    /// Bytes at the host radio's serial output, in order.
    line: VecDeque<Vec<u8>>,
    backlog: usize,
    last_from_host_ms: u64,
    stats: RadioStats,
}

impl Radio {
    /// A radio pair in `mode` for the robot at `address`, on a host line of
    /// 57600 baud.
    pub fn new(mode: ApiMode, address: u16, faults: FaultConfig, rng: ChaCha8Rng) -> Self {
        Radio {
            mode,
            address,
            decoder: FrameDecoder::new(mode),
            faults,
            rng,
            host: Registers::new(HOST_ADDRESS, mode, 57600, "RIG HOST"),
            robot: Registers::new(address, mode, 57600, "TAYLROACH"),
            air: VecDeque::new(),
            line: VecDeque::new(),
            backlog: 0,
            last_from_host_ms: 0,
            stats: RadioStats::default(),
        }
    }

    /// The radios are who `identity` says (what `MY`, `NI`, `CH` and `ID`
    /// read); the host's serial number follows its address, as
    /// [`Registers::new`] makes it.
    pub fn with_identity(mut self, identity: &RadioIdentity) -> Self {
        let baud = self.host.get(*b"BD").map(<[u8]>::to_vec);
        self.host = Registers::new(
            identity.host_address,
            self.mode,
            57600,
            &identity.host_node_id,
        );
        if let Some(baud) = baud {
            self.host.handle(*b"BD", &baud, false);
        }
        self.robot = Registers::new(self.address, self.mode, 57600, &identity.robot_node_id);
        for registers in [&mut self.host, &mut self.robot] {
            registers.handle(*b"CH", &[identity.channel], false);
            registers.handle(*b"ID", &identity.pan_id.to_be_bytes(), false);
        }
        self
    }

    /// The host radio's line runs at `baud` (what `BD` reads).
    pub fn with_baud(mut self, baud: u32) -> Self {
        let value = crate::registers::baud_code(baud).to_be_bytes();
        self.host.handle(*b"BD", &value, false);
        self
    }

    /// What it has counted.
    pub fn stats(&self) -> RadioStats {
        self.stats
    }

    /// The host radio's registers.
    pub fn host_registers(&self) -> &Registers {
        &self.host
    }

    /// Bytes on their way to the host: in the air and at the serial output.
    pub fn backlog(&self) -> usize {
        self.backlog
    }

    /// Bytes at the host radio's serial output, ready for the line now
    /// (not those still in the air).
    pub fn ready(&self) -> usize {
        self.line.iter().map(Vec::len).sum()
    }

    /// The earliest robot time (ms) at which the radio has something to do
    /// without new bytes from the host: bytes waiting for the line (now),
    /// a frame in the air landing, a partial frame from the host given up.
    /// `None`: nothing until the host sends.
    pub fn next_due_ms(&self, now_ms: u64) -> Option<u64> {
        if !self.line.is_empty() {
            return Some(now_ms);
        }
        let landing = self.air.iter().map(|(at, _)| *at).min();
        let given_up = (self.decoder.pending() > 0).then(|| self.last_from_host_ms + FRAME_GAP_MS);
        landing.into_iter().chain(given_up).min()
    }

    /// The host went away: what was on its way to it is gone, and so is any
    /// partial frame from it.
    pub fn client_left(&mut self) {
        self.air.clear();
        self.line.clear();
        self.backlog = 0;
        self.decoder = FrameDecoder::new(self.mode);
    }

    /// Take bytes from the host; returns the payloads for the robot.
    pub fn from_host(&mut self, bytes: &[u8], now_ms: u64) -> Vec<Payload> {
        let mut bytes = bytes.to_vec();
        self.stats.bytes_corrupted += self.faults.corrupt(&mut self.rng, &mut bytes) as u64;
        self.stats.lengths_flipped += self.faults.flip_lengths(&mut self.rng, &mut bytes) as u64;
        self.decoder.feed(&bytes);
        self.last_from_host_ms = now_ms;
        self.drain_frames(now_ms)
    }

    /// Time passes: a partial frame from the host whose bytes stopped
    /// [`FRAME_GAP_MS`] ago is given up, and what follows it decoded.
    pub fn poll(&mut self, now_ms: u64) -> Vec<Payload> {
        if self.decoder.pending() == 0
            || now_ms.saturating_sub(self.last_from_host_ms) < FRAME_GAP_MS
        {
            return Vec::new();
        }
        let mut delivered = Vec::new();
        while self.decoder.expire() {
            delivered.extend(self.drain_frames(now_ms));
        }
        delivered
    }

    fn drain_frames(&mut self, now_ms: u64) -> Vec<Payload> {
        let mut delivered = Vec::new();
        while let Some(frame) = self.decoder.next_frame() {
            if let Some(command) = AtCommand::from_frame(&frame) {
                self.at_command(command, now_ms);
                continue;
            }
            // A TX request to the robot's 16-bit address, or to its 64-bit
            // serial number (0x00, as Digi's library sends once it knows it).
            let (frame_id, addressed, data) = match frame {
                Frame::TxRequest16 {
                    frame_id,
                    destination,
                    data,
                    ..
                } => (
                    frame_id,
                    destination == self.address || destination == BROADCAST,
                    data,
                ),
                Frame::Other { api_id, data }
                    if api_id == rig_wire::xbee::api::TX_REQUEST_64 && data.len() >= 10 =>
                {
                    let long = u64::from_be_bytes(data[1..9].try_into().expect("8 bytes"));
                    (
                        data[0],
                        long == self.robot.serial() || long == BROADCAST_64,
                        data[10..].to_vec(),
                    )
                }
                _ => continue,
            };
            self.stats.requests += 1;
            let reaches = !self.faults.silent && addressed;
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
                // From the host's own radio, which a robot that is off
                // leaves answering "no ACK".
                self.queue_local(&Frame::TxStatus { frame_id, outcome });
            }
            if outcome == TxOutcome::Success
                && let Ok(p) = Payload::decode(&data)
            {
                delivered.push(p);
            }
        }
        delivered
    }

    fn at_command(&mut self, c: AtCommand, now_ms: u64) {
        self.stats.at_commands += 1;
        match c.remote {
            None => {
                let (status, value) = self.host.handle(c.command, &c.parameter, c.queued);
                if c.frame_id != 0 {
                    self.queue_local(
                        &AtResponse {
                            frame_id: c.frame_id,
                            command: c.command,
                            status,
                            value,
                            remote: None,
                        }
                        .to_frame(),
                    );
                }
                // A new API mode holds from the next frame on: bytes already
                // here after this frame are read in it.
                if let Some(mode) = self.host.api_mode()
                    && mode != self.mode
                {
                    self.mode = mode;
                    let rest = self.decoder.take_pending();
                    self.decoder = FrameDecoder::new(mode);
                    self.decoder.feed(&rest);
                }
            }
            Some((long, short)) => {
                let ours =
                    short == self.address || (short == 0xFFFE && long == self.robot.serial());
                // An answer names the radio that gave it.
                let source = if ours {
                    (self.robot.serial(), self.robot.my())
                } else {
                    (long, short)
                };
                let answered =
                    ours && !self.faults.silent && !self.faults.lose_frame(&mut self.rng);
                let (status, value) = if answered {
                    self.robot.handle(c.command, &c.parameter, false)
                } else {
                    (status::NO_RESPONSE, Vec::new())
                };
                if c.frame_id == 0 {
                    return;
                }
                let response = AtResponse {
                    frame_id: c.frame_id,
                    command: c.command,
                    status,
                    value,
                    remote: Some(source),
                }
                .to_frame();
                if answered {
                    self.queue_air(&response, now_ms);
                } else {
                    self.queue_local(&response);
                }
            }
        }
    }

    fn rx_packet(&self, payload: &Payload) -> Frame {
        Frame::RxPacket16 {
            source: self.address,
            rssi: 40,
            options: 0,
            data: payload.encode(),
        }
    }

    /// Send a payload from the robot to the host; lost in the air, it is
    /// gone.
    pub fn to_host(&mut self, payload: &Payload, now_ms: u64) {
        if self.faults.silent {
            return;
        }
        if self.faults.lose_frame(&mut self.rng) {
            self.stats.replies_lost += 1;
            return;
        }
        let frame = self.rx_packet(payload);
        self.queue_air(&frame, now_ms);
    }

    /// Send a payload the firmware retries until its radio reports it
    /// acknowledged (read-back packets): a loss in the air costs a resend.
    pub fn to_host_acknowledged(&mut self, payload: &Payload, now_ms: u64) {
        if self.faults.silent {
            return;
        }
        for _ in 0..RELIABLE_TRIES {
            if !self.faults.lose_frame(&mut self.rng) {
                let frame = self.rx_packet(payload);
                self.queue_air(&frame, now_ms);
                return;
            }
            self.stats.resent += 1;
        }
        self.stats.replies_lost += 1;
    }

    fn encode(&mut self, frame: &Frame) -> Option<Vec<u8>> {
        let mut bytes = frame.encode(self.mode).ok()?;
        self.stats.bytes_corrupted += self.faults.corrupt(&mut self.rng, &mut bytes) as u64;
        self.stats.lengths_flipped += self.faults.flip_lengths(&mut self.rng, &mut bytes) as u64;
        Some(bytes)
    }

    fn queue_air(&mut self, frame: &Frame, now_ms: u64) {
        let Some(bytes) = self.encode(frame) else {
            return;
        };
        let at = now_ms + self.faults.reply_delay.as_millis() as u64;
        self.backlog += bytes.len();
        self.air.push_back((at, bytes));
    }

    fn queue_local(&mut self, frame: &Frame) {
        let Some(bytes) = self.encode(frame) else {
            return;
        };
        self.backlog += bytes.len();
        self.line.push_back(bytes);
    }

    /// Up to `budget` bytes that may go on the line at `now_ms`, in order.
    pub fn take_for_line(&mut self, budget: usize, now_ms: u64) -> Vec<u8> {
        while self.air.front().is_some_and(|(at, _)| *at <= now_ms) {
            let (_, bytes) = self.air.pop_front().expect("checked");
            self.line.push_back(bytes);
        }
        let mut out = Vec::new();
        while out.len() < budget {
            let Some(bytes) = self.line.front_mut() else {
                break;
            };
            let room = budget - out.len();
            if bytes.len() <= room {
                out.extend_from_slice(bytes);
                self.line.pop_front();
            } else {
                out.extend(bytes.drain(..room));
            }
        }
        self.backlog -= out.len();
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rig_wire::at::{AtCommand, AtResponse};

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
    fn a_silent_robot_leaves_the_host_radio_answering_no_ack() {
        let mut r = radio(FaultConfig {
            silent: true,
            ..FaultConfig::default()
        });
        assert!(r.from_host(&request(1, 0x2052), 0).is_empty());
        assert_eq!(
            frames(&r.take_for_line(usize::MAX, 0)),
            vec![Frame::TxStatus {
                frame_id: 1,
                outcome: TxOutcome::NoAck
            }],
            "a real host XBee reports status 1 for a robot that is off"
        );
        r.to_host(&Payload::new(0x8E, vec![]), 0);
        r.to_host_acknowledged(&Payload::new(0x89, vec![]), 0);
        assert_eq!(r.backlog(), 0, "the robot says nothing");
    }

    fn at(
        frame_id: u8,
        command: &[u8; 2],
        parameter: &[u8],
        remote: Option<(u64, u16)>,
    ) -> Vec<u8> {
        AtCommand {
            frame_id,
            command: *command,
            parameter: parameter.to_vec(),
            queued: false,
            remote,
        }
        .to_frame()
        .encode(ApiMode::Unescaped)
        .unwrap()
    }

    fn answers(r: &mut Radio, now: u64) -> Vec<AtResponse> {
        frames(&r.take_for_line(usize::MAX, now))
            .iter()
            .filter_map(AtResponse::from_frame)
            .collect()
    }

    #[test]
    fn at_commands_are_answered_as_an_802_15_4_xbee_does() {
        let mut r = radio(FaultConfig::default()).with_baud(230_400);
        for (i, c) in [b"MY", b"CH", b"ID", b"BD", b"AP"].into_iter().enumerate() {
            assert!(r.from_host(&at(i as u8 + 1, c, &[], None), 0).is_empty());
        }
        let got: Vec<(u8, [u8; 2], u8, Vec<u8>)> = answers(&mut r, 0)
            .into_iter()
            .map(|a| (a.frame_id, a.command, a.status, a.value))
            .collect();
        assert_eq!(
            got,
            vec![
                (1, *b"MY", 0, vec![0x00, 0x01]),
                (2, *b"CH", 0, vec![0x0C]),
                (3, *b"ID", 0, vec![0x33, 0x32]),
                (4, *b"BD", 0, 230_400u32.to_be_bytes().to_vec()),
                (5, *b"AP", 0, vec![1]),
            ]
        );
        r.from_host(&at(6, b"CH", &[0x0F], None), 0);
        r.from_host(&at(7, b"CH", &[], None), 0);
        r.from_host(&at(8, b"Q!", &[], None), 0);
        r.from_host(&at(0, b"CH", &[], None), 0);
        let got: Vec<(u8, u8, Vec<u8>)> = answers(&mut r, 0)
            .into_iter()
            .map(|a| (a.frame_id, a.status, a.value))
            .collect();
        assert_eq!(
            got,
            vec![(6, 0, vec![]), (7, 0, vec![0x0F]), (8, 2, vec![])],
            "a write is kept, an unknown command is status 2, frame id 0 gets no answer"
        );
    }

    #[test]
    fn remote_at_reaches_the_robot_radio_and_an_unknown_one_gets_no_response() {
        let mut r = radio(FaultConfig::default());
        r.from_host(&at(1, b"MY", &[], Some((0xFFFF, 0x2052))), 0);
        r.from_host(&at(2, b"MY", &[], Some((0xFFFF, 0x1234))), 0);
        let got = answers(&mut r, 0);
        assert_eq!(got.len(), 2);
        assert_eq!((got[0].frame_id, got[0].status), (2, status::NO_RESPONSE));
        assert_eq!(got[1].value, vec![0x20, 0x52]);
        assert_eq!(got[1].remote.unwrap().1, 0x2052);
    }

    #[test]
    fn the_radios_are_who_the_identity_says_locally_and_over_the_air() {
        let identity = RadioIdentity {
            host_address: 0x0042,
            host_node_id: "BENCH 3".into(),
            robot_node_id: "ROACH-7".into(),
            channel: 0x15,
            pan_id: 0xBEEF,
        };
        assert_eq!(identity.validate(0x2052), Ok(()));
        let mut r = radio(FaultConfig::default()).with_identity(&identity);
        for (i, c) in [b"MY", b"NI", b"CH", b"ID", b"SL"].into_iter().enumerate() {
            r.from_host(&at(i as u8 + 1, c, &[], None), 0);
        }
        r.from_host(&at(9, b"NI", &[], Some((0xFFFF, 0x2052))), 0);
        r.from_host(&at(10, b"CH", &[], Some((0xFFFF, 0x2052))), 0);
        let got: Vec<(u8, Vec<u8>)> = answers(&mut r, 0)
            .into_iter()
            .map(|a| (a.frame_id, a.value))
            .collect();
        assert_eq!(
            got,
            vec![
                (1, vec![0x00, 0x42]),
                (2, b"BENCH 3".to_vec()),
                (3, vec![0x15]),
                (4, vec![0xBE, 0xEF]),
                (5, vec![0x40, 0x00, 0x00, 0x42]),
                (9, b"ROACH-7".to_vec()),
                (10, vec![0x15]),
            ]
        );
    }

    #[test]
    fn an_identity_a_module_would_refuse_is_named() {
        let robot = 0x2052;
        let with = |change: fn(&mut RadioIdentity)| {
            let mut identity = RadioIdentity::default();
            change(&mut identity);
            identity.validate(robot).unwrap_err()
        };
        assert!(with(|i| i.host_address = 0x2052).contains("robot's too"));
        assert!(with(|i| i.host_address = 0xFFFF).contains("broadcast"));
        assert!(with(|i| i.channel = 0x1B).contains("0x0B to 0x1A"));
        assert!(with(|i| i.robot_node_id = " LEADING".into()).contains("robot node id"));
        assert!(with(|i| i.host_node_id = "X".repeat(21)).contains("at most 20"));
        assert!(with(|i| i.host_node_id = "tab\there".into()).contains("printable"));
    }

    #[test]
    fn a_request_with_a_false_length_leaves_the_radio_deaf_for_one_gap_only() {
        // Regression: one flipped length bit (0x07 → 0x47: 71, a length a TX
        // request can have) left the twin deaf until 71 bytes came.
        let mut r = radio(FaultConfig::default());
        let mut broken = request(1, 0x2052);
        assert_eq!(broken[2], 0x07);
        broken[2] ^= 0x40;
        assert!(r.from_host(&broken, 0).is_empty());
        assert!(r.poll(FRAME_GAP_MS - 1).is_empty());
        assert!(
            r.poll(FRAME_GAP_MS).is_empty(),
            "given up: nothing after it"
        );
        assert_eq!(
            r.from_host(&request(2, 0x2052), 300),
            vec![Payload::new(0x8E, vec![])],
            "the next request is heard at once, and once"
        );
    }

    #[test]
    fn delay_is_latency_not_a_cap_on_throughput() {
        let mut r = radio(FaultConfig {
            reply_delay: std::time::Duration::from_millis(20),
            ..FaultConfig::default()
        });
        for t in 0..40 {
            r.to_host(&Payload::new(0x8E, vec![0; 50]), t);
        }
        assert!(r.take_for_line(usize::MAX, 19).is_empty());
        let mut got = 0;
        for t in 20..60 {
            got += frames(&r.take_for_line(usize::MAX, t)).len();
            assert_eq!(
                got as u64,
                (t - 19).min(40),
                "one a millisecond, 20 ms late"
            );
        }
    }

    #[test]
    fn a_read_back_packet_lost_in_the_air_is_sent_again() {
        let mut r = radio(FaultConfig {
            drop_frames: 0.5,
            ..FaultConfig::default()
        });
        for _ in 0..50 {
            r.to_host_acknowledged(&Payload::new(0x89, vec![1]), 0);
        }
        assert_eq!(frames(&r.take_for_line(usize::MAX, 0)).len(), 50);
        assert!(r.stats().resent > 10, "{:?}", r.stats());
    }
}
