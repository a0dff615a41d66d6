//! Round trips of every command through payload and XBee frame in both API
//! modes, and byte layouts checked against the reference table.

use super::*;
use crate::xbee::{ApiMode, Frame, FrameDecoder};

fn gains(base: i16) -> PidGains {
    PidGains {
        kp: base,
        ki: -base,
        kd: base + 1,
        kaw: 0x7D,
        kff: 0x7E,
    }
}

fn every_command() -> Vec<HostCommand> {
    vec![
        HostCommand::Echo(Echo(vec![0x7E, 0x7D, 0x11, 0x13, 0])),
        HostCommand::SetThrustClosedLoop(SetThrustClosedLoop {
            left: 1000,
            left_ms: 1150,
            right: -3,
            right_ms: 1150,
            telemetry_samples: 173,
        }),
        HostCommand::SetPidGains(SetPidGains {
            left: gains(200),
            right: gains(-7),
        }),
        HostCommand::SetCtrldTurnRate(SetCtrldTurnRate(-1294)),
        HostCommand::SetMoveQueue(SetMoveQueue(vec![
            MoveSegment {
                input_left: 1000,
                input_right: 1000,
                duration_ms: 1000,
                kind: MoveKind::Constant,
                params: [0, 0, 0],
                steering_type: 1,
                steering_rate: 0,
            },
            MoveSegment {
                input_left: 0,
                input_right: 0,
                duration_ms: 0,
                kind: MoveKind::QueueFlush,
                params: [1, 2, 3],
                steering_type: 0,
                steering_rate: -5,
            },
        ])),
        HostCommand::SetSteeringGains(SetSteeringGains {
            gains: gains(30),
            mode: 1,
        }),
        HostCommand::SoftwareReset(SoftwareReset),
        HostCommand::StartTelemetry(StartTelemetry(173)),
        HostCommand::EraseSectors(EraseSectors(20_000)),
        HostCommand::FlashReadback(FlashReadback(173)),
        HostCommand::WhoAmI(WhoAmI),
        HostCommand::SetTailQueue(SetTailQueue(vec![
            TailSegment {
                angle_deg: 120.0,
                duration_ms: 500,
                kind: TailKind::Constant,
                params: [0; 3],
            },
            TailSegment {
                angle_deg: 0.0,
                duration_ms: 330,
                kind: TailKind::GyroControl,
                params: [90, 0, 0],
            },
        ])),
        HostCommand::SetTailGains(SetTailGains(gains(12))),
    ]
}

fn payload_of(c: &HostCommand) -> Payload {
    match c {
        HostCommand::Echo(c) => c.payload(),
        HostCommand::SetThrustClosedLoop(c) => c.payload(),
        HostCommand::SetPidGains(c) => c.payload(),
        HostCommand::SetCtrldTurnRate(c) => c.payload(),
        HostCommand::SetMoveQueue(c) => c.payload(),
        HostCommand::SetSteeringGains(c) => c.payload(),
        HostCommand::SoftwareReset(c) => c.payload(),
        HostCommand::StartTelemetry(c) => c.payload(),
        HostCommand::EraseSectors(c) => c.payload(),
        HostCommand::FlashReadback(c) => c.payload(),
        HostCommand::WhoAmI(c) => c.payload(),
        HostCommand::SetTailQueue(c) => c.payload(),
        HostCommand::SetTailGains(c) => c.payload(),
    }
}

#[test]
fn every_command_round_trips_through_frames_in_both_modes() {
    for mode in [ApiMode::Unescaped, ApiMode::Escaped] {
        for command in every_command() {
            let frame = Frame::TxRequest16 {
                frame_id: 0x7E,
                destination: 0x2052,
                options: 0,
                data: payload_of(&command).encode(),
            };
            let mut decoder = FrameDecoder::new(mode);
            decoder.feed(&frame.encode(mode).unwrap());
            let Some(Frame::TxRequest16 { data, .. }) = decoder.next_frame() else {
                panic!("no frame for {command:?} in {mode:?}");
            };
            let decoded = HostCommand::decode(&Payload::decode(&data).unwrap()).unwrap();
            assert_eq!(decoded, command, "{mode:?}");
        }
    }
}

#[test]
fn thrust_layout_matches_the_reference() {
    // i16 chan1, u16 runtime1, i16 chan2, u16 runtime2, u16 telem_samples.
    let c = SetThrustClosedLoop {
        left: 0x0102,
        left_ms: 0x0304,
        right: -1,
        right_ms: 0x0506,
        telemetry_samples: 0x0708,
    };
    assert_eq!(
        c.payload().encode(),
        [
            0x00, 0x81, 0x02, 0x01, 0x04, 0x03, 0xFF, 0xFF, 0x06, 0x05, 0x08, 0x07
        ]
    );
}

#[test]
fn tail_queue_layout_matches_the_reference() {
    // u16 count, then {f32 angle, u32 duration, i16 type, 3 x i16 params}.
    let c = SetTailQueue(vec![TailSegment {
        angle_deg: 1.0,
        duration_ms: 330,
        kind: TailKind::GyroControl,
        params: [90, 0, -1],
    }]);
    assert_eq!(
        c.encode_data(),
        [
            0x01, 0x00, 0x00, 0x00, 0x80, 0x3F, 0x4A, 0x01, 0x00, 0x00, 0x06, 0x00, 0x5A, 0x00,
            0x00, 0x00, 0xFF, 0xFF
        ]
    );
}

#[test]
fn wrong_lengths_and_unknown_ids_are_errors() {
    assert!(matches!(
        SetTailGains::decode_data(&[1, 2, 3]),
        Err(PayloadError::WrongLength { .. })
    ));
    assert!(matches!(
        SetTailQueue::decode_data(&[2, 0, 1]),
        Err(PayloadError::WrongLength { .. })
    ));
    assert_eq!(
        HostCommand::decode(&Payload::new(0x42, vec![])),
        Err(PayloadError::UnknownCommand(0x42))
    );
}

#[test]
fn queues_fit_their_packets() {
    assert_eq!(SetMoveQueue::MAX_PER_PACKET, 4);
    assert_eq!(SetTailQueue::MAX_PER_PACKET, 6);
    let full = SetTailQueue(vec![every_tail_segment(); SetTailQueue::MAX_PER_PACKET]);
    assert!(full.payload().encode().len() <= crate::xbee::MAX_RF_DATA);
}

fn every_tail_segment() -> TailSegment {
    TailSegment {
        angle_deg: -115.0,
        duration_ms: 1,
        kind: TailKind::Idle,
        params: [0; 3],
    }
}
