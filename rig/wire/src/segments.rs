//! The segments of the firmware's two motion queues: leg set points over
//! time (SET_MOVE_QUEUE) and tail targets over time (SET_TAIL_QUEUE), with
//! their kinds as the reference lists them. Their byte layout is written by
//! the commands that carry them, in `commands`.

/// Kind of a move-queue segment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MoveKind {
    /// 0: constant set points.
    Constant,
    /// 1: ramp.
    Ramp,
    /// 2: sine.
    Sin,
    /// 3: triangle.
    Tri,
    /// 4: sawtooth.
    Saw,
    /// 5: idle, legs off.
    Idle,
    /// 6: loop declare.
    LoopDeclare,
    /// 7: loop clear.
    LoopClear,
    /// 8: flush the queue.
    QueueFlush,
    /// Anything else.
    Other(i16),
}

impl MoveKind {
    /// From the wire value.
    pub fn from_i16(v: i16) -> Self {
        use MoveKind::*;
        match v {
            0 => Constant,
            1 => Ramp,
            2 => Sin,
            3 => Tri,
            4 => Saw,
            5 => Idle,
            6 => LoopDeclare,
            7 => LoopClear,
            8 => QueueFlush,
            other => Other(other),
        }
    }
    /// The wire value.
    pub fn to_i16(self) -> i16 {
        use MoveKind::*;
        match self {
            Constant => 0,
            Ramp => 1,
            Sin => 2,
            Tri => 3,
            Saw => 4,
            Idle => 5,
            LoopDeclare => 6,
            LoopClear => 7,
            QueueFlush => 8,
            Other(v) => v,
        }
    }
}

/// One move-queue segment (20 bytes on the wire).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MoveSegment {
    /// Left set point.
    pub input_left: i16,
    /// Right set point.
    pub input_right: i16,
    /// Duration, ms.
    pub duration_ms: u32,
    /// Segment kind.
    pub kind: MoveKind,
    /// Kind-specific parameters.
    pub params: [i16; 3],
    /// Steering: 0 off, otherwise the steering loop's mode.
    pub steering_type: u16,
    /// Steering loop's turn rate, gyro counts (0 holds the heading).
    pub steering_rate: i16,
}

/// Bytes of one move segment.
pub const MOVE_SEGMENT_BYTES: usize = 20;
/// Bytes of one tail segment.
pub const TAIL_SEGMENT_BYTES: usize = 16;

/// Kind of a tail-queue segment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TailKind {
    /// 0: hold `angle` with the tail position PID.
    Constant,
    /// 1: ramp.
    Ramp,
    /// 2: sine.
    Sin,
    /// 3: triangle.
    Tri,
    /// 4: sawtooth.
    Saw,
    /// 5: idle, tail motor off.
    Idle,
    /// 6: gyro control: bang-bang on body yaw to `params[0]` degrees.
    GyroControl,
    /// Anything else.
    Other(i16),
}

impl TailKind {
    /// From the wire value.
    pub fn from_i16(v: i16) -> Self {
        use TailKind::*;
        match v {
            0 => Constant,
            1 => Ramp,
            2 => Sin,
            3 => Tri,
            4 => Saw,
            5 => Idle,
            6 => GyroControl,
            other => Other(other),
        }
    }
    /// The wire value.
    pub fn to_i16(self) -> i16 {
        use TailKind::*;
        match self {
            Constant => 0,
            Ramp => 1,
            Sin => 2,
            Tri => 3,
            Saw => 4,
            Idle => 5,
            GyroControl => 6,
            Other(v) => v,
        }
    }
}

/// One tail-queue segment (16 bytes on the wire).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TailSegment {
    /// Target angle, degrees (encoder frame).
    pub angle_deg: f32,
    /// Duration, ms.
    pub duration_ms: u32,
    /// Segment kind.
    pub kind: TailKind,
    /// Kind-specific parameters.
    pub params: [i16; 3],
}

impl TailSegment {
    /// Hold `angle_deg` with the position loop for `ms`.
    pub fn hold(angle_deg: f32, ms: u32) -> Self {
        TailSegment {
            angle_deg,
            duration_ms: ms,
            kind: TailKind::Constant,
            params: [0; 3],
        }
    }

    /// Turn the body by `reference_deg` under gyro control for `ms`.
    pub fn gyro_turn(reference_deg: i16, ms: u32) -> Self {
        TailSegment {
            angle_deg: 0.0,
            duration_ms: ms,
            kind: TailKind::GyroControl,
            params: [reference_deg, 0, 0],
        }
    }

    /// Tail motor off for `ms`; 0 ms flushes the queue (the twin's stop).
    pub fn idle(ms: u32) -> Self {
        TailSegment {
            angle_deg: 0.0,
            duration_ms: ms,
            kind: TailKind::Idle,
            params: [0; 3],
        }
    }
}
