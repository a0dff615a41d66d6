//! One type per imageproc command of the reference's table (robot-link.md):
//! its id, its data encoding both ways, and what the robot sends back. The
//! host driver encodes these; the firmware twin decodes them with
//! [`HostCommand::decode`].

use crate::payload::{MAX_DATA, Payload, PayloadError, Reader, Writer};
pub use crate::segments::{
    MOVE_SEGMENT_BYTES, MoveKind, MoveSegment, TAIL_SEGMENT_BYTES, TailKind, TailSegment,
};

/// What the robot sends back for a command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reply {
    /// Nothing: only the radio's TX status says it was delivered.
    Nothing,
    /// The same data, under the same command id.
    Echo,
    /// An ASCII string under the same command id.
    Text,
    /// One SPECIAL_TELEMETRY packet per sample.
    Telemetry,
}

/// An imageproc command.
pub trait Command: Sized {
    /// Command id (the payload's `type`).
    const ID: u8;
    /// Name as in the reference table.
    const NAME: &'static str;
    /// What the robot sends back.
    const REPLY: Reply;
    /// The command's data bytes.
    fn encode_data(&self) -> Vec<u8>;
    /// Parse the command's data bytes.
    fn decode_data(data: &[u8]) -> Result<Self, PayloadError>;
    /// The whole payload.
    fn payload(&self) -> Payload {
        Payload::new(Self::ID, self.encode_data())
    }
}

fn expect_len(command: &'static str, data: &[u8], n: usize) -> Result<(), PayloadError> {
    if data.len() == n {
        Ok(())
    } else {
        Err(PayloadError::WrongLength {
            command,
            expected: n.to_string(),
            got: data.len(),
        })
    }
}

/// PID gains in the firmware's integer units.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PidGains {
    /// Proportional.
    pub kp: i16,
    /// Integral.
    pub ki: i16,
    /// Derivative.
    pub kd: i16,
    /// Anti-windup.
    pub kaw: i16,
    /// Feed-forward.
    pub kff: i16,
}

impl PidGains {
    fn write(&self, w: &mut Writer) {
        w.i16(self.kp)
            .i16(self.ki)
            .i16(self.kd)
            .i16(self.kaw)
            .i16(self.kff);
    }
    fn read(r: &mut Reader) -> Self {
        PidGains {
            kp: r.i16(),
            ki: r.i16(),
            kd: r.i16(),
            kaw: r.i16(),
            kff: r.i16(),
        }
    }
}

/// 0x1F ECHO: any bytes, sent back as they are.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Echo(pub Vec<u8>);

impl Command for Echo {
    const ID: u8 = 0x1F;
    const NAME: &'static str = "ECHO";
    const REPLY: Reply = Reply::Echo;
    fn encode_data(&self) -> Vec<u8> {
        self.0.clone()
    }
    fn decode_data(data: &[u8]) -> Result<Self, PayloadError> {
        Ok(Echo(data.to_vec()))
    }
}

/// 0x81 SET_THRUST_CLOSED_LOOP: leg set points per side for a time, and how
/// many telemetry samples to save meanwhile.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SetThrustClosedLoop {
    /// Left set point (leg frequency in the robot's units).
    pub left: i16,
    /// How long, ms.
    pub left_ms: u16,
    /// Right set point.
    pub right: i16,
    /// How long, ms.
    pub right_ms: u16,
    /// Telemetry samples to save from now (0: none).
    pub telemetry_samples: u16,
}

impl Command for SetThrustClosedLoop {
    const ID: u8 = 0x81;
    const NAME: &'static str = "SET_THRUST_CLOSED_LOOP";
    const REPLY: Reply = Reply::Nothing;
    fn encode_data(&self) -> Vec<u8> {
        let mut w = Writer::default();
        w.i16(self.left)
            .u16(self.left_ms)
            .i16(self.right)
            .u16(self.right_ms)
            .u16(self.telemetry_samples);
        w.0
    }
    fn decode_data(data: &[u8]) -> Result<Self, PayloadError> {
        expect_len(Self::NAME, data, 10)?;
        let mut r = Reader::new(data);
        Ok(SetThrustClosedLoop {
            left: r.i16(),
            left_ms: r.u16(),
            right: r.i16(),
            right_ms: r.u16(),
            telemetry_samples: r.u16(),
        })
    }
}

/// 0x82 SET_PID_GAINS: the leg motors' gains, left then right.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SetPidGains {
    /// Left legs.
    pub left: PidGains,
    /// Right legs.
    pub right: PidGains,
}

impl Command for SetPidGains {
    const ID: u8 = 0x82;
    const NAME: &'static str = "SET_PID_GAINS";
    const REPLY: Reply = Reply::Echo;
    fn encode_data(&self) -> Vec<u8> {
        let mut w = Writer::default();
        self.left.write(&mut w);
        self.right.write(&mut w);
        w.0
    }
    fn decode_data(data: &[u8]) -> Result<Self, PayloadError> {
        expect_len(Self::NAME, data, 20)?;
        let mut r = Reader::new(data);
        Ok(SetPidGains {
            left: PidGains::read(&mut r),
            right: PidGains::read(&mut r),
        })
    }
}

/// 0x84 SET_CTRLD_TURN_RATE: the steering loop's turn rate, gyro counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SetCtrldTurnRate(pub i16);

impl Command for SetCtrldTurnRate {
    const ID: u8 = 0x84;
    const NAME: &'static str = "SET_CTRLD_TURN_RATE";
    const REPLY: Reply = Reply::Echo;
    fn encode_data(&self) -> Vec<u8> {
        self.0.to_le_bytes().to_vec()
    }
    fn decode_data(data: &[u8]) -> Result<Self, PayloadError> {
        expect_len(Self::NAME, data, 2)?;
        Ok(SetCtrldTurnRate(Reader::new(data).i16()))
    }
}

/// 0x86 SET_MOVE_QUEUE: segments appended to the leg motion queue.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SetMoveQueue(pub Vec<MoveSegment>);

impl SetMoveQueue {
    /// Most segments in one packet.
    pub const MAX_PER_PACKET: usize = (MAX_DATA - 2) / MOVE_SEGMENT_BYTES;
}

impl Command for SetMoveQueue {
    const ID: u8 = 0x86;
    const NAME: &'static str = "SET_MOVE_QUEUE";
    const REPLY: Reply = Reply::Nothing;
    fn encode_data(&self) -> Vec<u8> {
        let mut w = Writer::default();
        w.u16(self.0.len() as u16);
        for s in &self.0 {
            w.i16(s.input_left)
                .i16(s.input_right)
                .u32(s.duration_ms)
                .i16(s.kind.to_i16());
            for p in s.params {
                w.i16(p);
            }
            w.u16(s.steering_type).i16(s.steering_rate);
        }
        w.0
    }
    fn decode_data(data: &[u8]) -> Result<Self, PayloadError> {
        let count = counted(Self::NAME, data, MOVE_SEGMENT_BYTES)?;
        let mut r = Reader::new(&data[2..]);
        Ok(SetMoveQueue(
            (0..count)
                .map(|_| MoveSegment {
                    input_left: r.i16(),
                    input_right: r.i16(),
                    duration_ms: r.u32(),
                    kind: MoveKind::from_i16(r.i16()),
                    params: [r.i16(), r.i16(), r.i16()],
                    steering_type: r.u16(),
                    steering_rate: r.i16(),
                })
                .collect(),
        ))
    }
}

/// Check a `u16 count` then `count` records of `size` bytes.
fn counted(command: &'static str, data: &[u8], size: usize) -> Result<usize, PayloadError> {
    if data.len() < 2 {
        return Err(PayloadError::WrongLength {
            command,
            expected: "at least 2".into(),
            got: data.len(),
        });
    }
    let count = usize::from(Reader::new(data).u16());
    if data.len() != 2 + count * size {
        return Err(PayloadError::WrongLength {
            command,
            expected: format!("2 + {count} x {size}"),
            got: data.len(),
        });
    }
    Ok(count)
}

/// 0x87 SET_STEERING_GAINS: the legged steering loop's gains and mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SetSteeringGains {
    /// Gains.
    pub gains: PidGains,
    /// Steering mode.
    pub mode: i16,
}

impl Command for SetSteeringGains {
    const ID: u8 = 0x87;
    const NAME: &'static str = "SET_STEERING_GAINS";
    const REPLY: Reply = Reply::Echo;
    fn encode_data(&self) -> Vec<u8> {
        let mut w = Writer::default();
        self.gains.write(&mut w);
        w.i16(self.mode);
        w.0
    }
    fn decode_data(data: &[u8]) -> Result<Self, PayloadError> {
        expect_len(Self::NAME, data, 12)?;
        let mut r = Reader::new(data);
        Ok(SetSteeringGains {
            gains: PidGains::read(&mut r),
            mode: r.i16(),
        })
    }
}

/// Defines a command that carries no data.
macro_rules! no_data_command {
    ($(#[$doc:meta])* $name:ident, $id:expr, $wire:expr, $reply:expr) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        pub struct $name;

        impl Command for $name {
            const ID: u8 = $id;
            const NAME: &'static str = $wire;
            const REPLY: Reply = $reply;
            fn encode_data(&self) -> Vec<u8> {
                Vec::new()
            }
            fn decode_data(data: &[u8]) -> Result<Self, PayloadError> {
                expect_len(Self::NAME, data, 0)?;
                Ok($name)
            }
        }
    };
}

/// Defines a command whose data is one `u32` sample count.
macro_rules! sample_count_command {
    ($(#[$doc:meta])* $name:ident, $id:expr, $wire:expr, $reply:expr) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        pub struct $name(pub u32);

        impl Command for $name {
            const ID: u8 = $id;
            const NAME: &'static str = $wire;
            const REPLY: Reply = $reply;
            fn encode_data(&self) -> Vec<u8> {
                self.0.to_le_bytes().to_vec()
            }
            fn decode_data(data: &[u8]) -> Result<Self, PayloadError> {
                expect_len(Self::NAME, data, 4)?;
                Ok($name(Reader::new(data).u32()))
            }
        }
    };
}

no_data_command!(
    /// 0x88 SOFTWARE_RESET: the robot answers "RESET", then resets.
    SoftwareReset,
    0x88,
    "SOFTWARE_RESET",
    Reply::Text
);
no_data_command!(
    /// 0x8E WHO_AM_I: the robot answers with its version string.
    WhoAmI,
    0x8E,
    "WHO_AM_I",
    Reply::Text
);
sample_count_command!(
    /// 0x89 SPECIAL_TELEMETRY: start saving this many samples now.
    StartTelemetry,
    0x89,
    "SPECIAL_TELEMETRY",
    Reply::Nothing
);
sample_count_command!(
    /// 0x8A ERASE_SECTORS: erase flash room for this many samples; echoed
    /// when done (slow).
    EraseSectors,
    0x8A,
    "ERASE_SECTORS",
    Reply::Echo
);
sample_count_command!(
    /// 0x8B FLASH_READBACK: send back the first this-many saved samples,
    /// one SPECIAL_TELEMETRY packet each.
    FlashReadback,
    0x8B,
    "FLASH_READBACK",
    Reply::Telemetry
);

/// Command id of the telemetry packets the robot sends during readback.
pub const TELEMETRY_PACKET: u8 = StartTelemetry::ID;

/// 0x92 SET_TAIL_QUEUE: segments appended to the tail's queue.
#[derive(Debug, Clone, PartialEq)]
pub struct SetTailQueue(pub Vec<TailSegment>);

impl SetTailQueue {
    /// Most segments in one packet.
    pub const MAX_PER_PACKET: usize = (MAX_DATA - 2) / TAIL_SEGMENT_BYTES;
}

impl Command for SetTailQueue {
    const ID: u8 = 0x92;
    const NAME: &'static str = "SET_TAIL_QUEUE";
    const REPLY: Reply = Reply::Nothing;
    fn encode_data(&self) -> Vec<u8> {
        let mut w = Writer::default();
        w.u16(self.0.len() as u16);
        for s in &self.0 {
            w.f32(s.angle_deg).u32(s.duration_ms).i16(s.kind.to_i16());
            for p in s.params {
                w.i16(p);
            }
        }
        w.0
    }
    fn decode_data(data: &[u8]) -> Result<Self, PayloadError> {
        let count = counted(Self::NAME, data, TAIL_SEGMENT_BYTES)?;
        let mut r = Reader::new(&data[2..]);
        Ok(SetTailQueue(
            (0..count)
                .map(|_| TailSegment {
                    angle_deg: r.f32(),
                    duration_ms: r.u32(),
                    kind: TailKind::from_i16(r.i16()),
                    params: [r.i16(), r.i16(), r.i16()],
                })
                .collect(),
        ))
    }
}

/// 0x93 SET_TAIL_GAINS: the tail position PID's gains.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SetTailGains(pub PidGains);

impl Command for SetTailGains {
    const ID: u8 = 0x93;
    const NAME: &'static str = "SET_TAIL_GAINS";
    const REPLY: Reply = Reply::Echo;
    fn encode_data(&self) -> Vec<u8> {
        let mut w = Writer::default();
        self.0.write(&mut w);
        w.0
    }
    fn decode_data(data: &[u8]) -> Result<Self, PayloadError> {
        expect_len(Self::NAME, data, 10)?;
        Ok(SetTailGains(PidGains::read(&mut Reader::new(data))))
    }
}

/// Any command the host sends, as the robot decodes it.
#[derive(Debug, Clone, PartialEq)]
pub enum HostCommand {
    /// ECHO.
    Echo(Echo),
    /// SET_THRUST_CLOSED_LOOP.
    SetThrustClosedLoop(SetThrustClosedLoop),
    /// SET_PID_GAINS.
    SetPidGains(SetPidGains),
    /// SET_CTRLD_TURN_RATE.
    SetCtrldTurnRate(SetCtrldTurnRate),
    /// SET_MOVE_QUEUE.
    SetMoveQueue(SetMoveQueue),
    /// SET_STEERING_GAINS.
    SetSteeringGains(SetSteeringGains),
    /// SOFTWARE_RESET.
    SoftwareReset(SoftwareReset),
    /// SPECIAL_TELEMETRY.
    StartTelemetry(StartTelemetry),
    /// ERASE_SECTORS.
    EraseSectors(EraseSectors),
    /// FLASH_READBACK.
    FlashReadback(FlashReadback),
    /// WHO_AM_I.
    WhoAmI(WhoAmI),
    /// SET_TAIL_QUEUE.
    SetTailQueue(SetTailQueue),
    /// SET_TAIL_GAINS.
    SetTailGains(SetTailGains),
}

impl HostCommand {
    /// Decode a payload from the host.
    pub fn decode(p: &Payload) -> Result<HostCommand, PayloadError> {
        let d = &p.data;
        Ok(match p.command {
            Echo::ID => HostCommand::Echo(Echo::decode_data(d)?),
            SetThrustClosedLoop::ID => {
                HostCommand::SetThrustClosedLoop(SetThrustClosedLoop::decode_data(d)?)
            }
            SetPidGains::ID => HostCommand::SetPidGains(SetPidGains::decode_data(d)?),
            SetCtrldTurnRate::ID => {
                HostCommand::SetCtrldTurnRate(SetCtrldTurnRate::decode_data(d)?)
            }
            SetMoveQueue::ID => HostCommand::SetMoveQueue(SetMoveQueue::decode_data(d)?),
            SetSteeringGains::ID => {
                HostCommand::SetSteeringGains(SetSteeringGains::decode_data(d)?)
            }
            SoftwareReset::ID => HostCommand::SoftwareReset(SoftwareReset::decode_data(d)?),
            StartTelemetry::ID => HostCommand::StartTelemetry(StartTelemetry::decode_data(d)?),
            EraseSectors::ID => HostCommand::EraseSectors(EraseSectors::decode_data(d)?),
            FlashReadback::ID => HostCommand::FlashReadback(FlashReadback::decode_data(d)?),
            WhoAmI::ID => HostCommand::WhoAmI(WhoAmI::decode_data(d)?),
            SetTailQueue::ID => HostCommand::SetTailQueue(SetTailQueue::decode_data(d)?),
            SetTailGains::ID => HostCommand::SetTailGains(SetTailGains::decode_data(d)?),
            other => return Err(PayloadError::UnknownCommand(other)),
        })
    }
}

#[cfg(test)]
#[path = "commands_tests.rs"]
mod tests;
