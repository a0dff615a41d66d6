//! Tests of the XBee frame codec: round trips in both API modes, the
//! reference's own example bytes, garbage, bad checksums, split reads, and
//! escaped bytes in the length and checksum positions.

use super::*;
use proptest::prelude::*;

fn decode_all(mode: ApiMode, bytes: &[u8]) -> (Vec<Frame>, DecoderStats) {
    let mut d = FrameDecoder::new(mode);
    d.feed(bytes);
    let mut frames = Vec::new();
    while let Some(f) = d.next_frame() {
        frames.push(f);
    }
    (frames, d.stats())
}

fn sample_frames() -> Vec<Frame> {
    vec![
        Frame::TxRequest16 {
            frame_id: 0x11,
            destination: 0x2052,
            options: 0,
            data: vec![0x00, 0x8E],
        },
        Frame::RxPacket16 {
            source: 0x7E7D,
            rssi: 0x28,
            options: 0,
            data: (0..=99).collect(),
        },
        Frame::TxStatus {
            frame_id: 0x13,
            outcome: TxOutcome::NoAck,
        },
        Frame::Other {
            api_id: 0x8A,
            data: vec![0x00],
        },
    ]
}

#[test]
fn every_frame_round_trips_in_both_modes() {
    for mode in [ApiMode::Unescaped, ApiMode::Escaped] {
        for frame in sample_frames() {
            let bytes = frame.encode(mode).unwrap();
            let (frames, stats) = decode_all(mode, &bytes);
            assert_eq!(frames, vec![frame.clone()], "{mode:?}");
            assert_eq!(stats.frames, 1);
        }
    }
}

#[test]
fn tx_request_matches_bytes_composed_from_the_reference() {
    // 0x7E, length 0x0007, frame data 01 52 20 52 00 | 00 8E, checksum.
    let data = [0x01, 0x52, 0x20, 0x52, 0x00, 0x00, 0x8E];
    let sum: u32 = data.iter().map(|&b| u32::from(b)).sum();
    let expected_checksum = 0xFF - (sum & 0xFF) as u8;
    let mut expected = vec![0x7E, 0x00, 0x07];
    expected.extend_from_slice(&data);
    expected.push(expected_checksum);
    let frame = Frame::TxRequest16 {
        frame_id: 0x52,
        destination: 0x2052,
        options: 0,
        data: vec![0x00, 0x8E],
    };
    assert_eq!(frame.encode(ApiMode::Unescaped).unwrap(), expected);
    // A receiver's check: data plus checksum sum to 0xFF.
    let total: u32 = data.iter().map(|&b| u32::from(b)).sum::<u32>() + u32::from(expected_checksum);
    assert_eq!(total & 0xFF, 0xFF);
}

#[test]
fn mode_two_escapes_special_bytes_after_the_start() {
    let frame = Frame::RxPacket16 {
        source: 0x7E11,
        rssi: 0x13,
        options: 0x7D,
        data: vec![],
    };
    let bytes = frame.encode(ApiMode::Escaped).unwrap();
    assert_eq!(
        bytes[..10],
        [0x7E, 0x00, 0x05, 0x81, 0x7D, 0x5E, 0x7D, 0x31, 0x7D, 0x33]
    );
    assert_eq!(bytes.iter().filter(|&&b| b == START).count(), 1);
}

#[test]
fn escaped_length_byte_decodes() {
    // Frame data of 0x11 (17) bytes: in mode 2 the length's low byte, an
    // XON, is escaped as 7D 31.
    let frame = Frame::RxPacket16 {
        source: 0x2052,
        rssi: 40,
        options: 0,
        data: vec![0xAA; 12],
    };
    let bytes = frame.encode(ApiMode::Escaped).unwrap();
    assert_eq!(bytes[..4], [0x7E, 0x00, 0x7D, 0x31]);
    assert_eq!(decode_all(ApiMode::Escaped, &bytes).0, vec![frame]);
}

#[test]
fn escaped_checksum_byte_decodes() {
    // Find RF data whose checksum is 0x7E, so mode 2 must escape it.
    let frame = (0..=255u8)
        .map(|b| Frame::RxPacket16 {
            source: 0x2052,
            rssi: 40,
            options: 0,
            data: vec![0x00, 0x8E, b],
        })
        .find(|f| checksum(&f.frame_data().unwrap()) == START)
        .unwrap();
    let bytes = frame.encode(ApiMode::Escaped).unwrap();
    assert_eq!(bytes[bytes.len() - 2..], [0x7D, 0x5E]);
    assert_eq!(decode_all(ApiMode::Escaped, &bytes).0, vec![frame]);
}

#[test]
fn garbage_around_frames_is_skipped() {
    for mode in [ApiMode::Unescaped, ApiMode::Escaped] {
        let mut bytes = vec![0x00, 0xFF, 0x12, 0x7D];
        for f in sample_frames() {
            bytes.extend(f.encode(mode).unwrap());
            bytes.extend([0x55, 0x44]);
        }
        let (frames, stats) = decode_all(mode, &bytes);
        assert_eq!(frames, sample_frames(), "{mode:?}");
        assert!(stats.skipped_bytes >= 4 + 8);
    }
}

#[test]
fn bad_checksum_is_dropped_and_counted_and_the_next_frame_survives() {
    for mode in [ApiMode::Unescaped, ApiMode::Escaped] {
        let mut first = sample_frames()[0].encode(mode).unwrap();
        let last = first.len() - 1;
        first[last] ^= 0x01;
        let second = sample_frames()[2].encode(mode).unwrap();
        let (frames, stats) = decode_all(mode, &[first, second].concat());
        assert_eq!(frames, vec![sample_frames()[2].clone()]);
        assert_eq!(stats.bad_checksum, 1);
    }
}

#[test]
fn impossible_length_is_dropped_and_counted() {
    let good = sample_frames()[2].encode(ApiMode::Unescaped).unwrap();
    let mut bytes = vec![0x7E, 0x00, 0x00, 0x7E, 0xFF, 0xFF, 0x01];
    bytes.extend(&good);
    let (frames, stats) = decode_all(ApiMode::Unescaped, &bytes);
    assert_eq!(frames, vec![sample_frames()[2].clone()]);
    assert_eq!(stats.bad_length, 2);
}

#[test]
fn truncated_frame_in_mode_two_gives_way_to_the_next_start() {
    let whole = sample_frames()[1].encode(ApiMode::Escaped).unwrap();
    let next = sample_frames()[0].encode(ApiMode::Escaped).unwrap();
    let bytes = [&whole[..20], &next[..]].concat();
    let (frames, stats) = decode_all(ApiMode::Escaped, &bytes);
    assert_eq!(frames, vec![sample_frames()[0].clone()]);
    assert_eq!(stats.malformed, 1);
}

#[test]
fn split_reads_give_the_same_frames() {
    for mode in [ApiMode::Unescaped, ApiMode::Escaped] {
        let bytes: Vec<u8> = sample_frames()
            .iter()
            .flat_map(|f| f.encode(mode).unwrap())
            .collect();
        for chunk in [1, 2, 3, 7, 64] {
            let mut d = FrameDecoder::new(mode);
            let mut frames = Vec::new();
            for piece in bytes.chunks(chunk) {
                d.feed(piece);
                while let Some(f) = d.next_frame() {
                    frames.push(f);
                }
            }
            assert_eq!(frames, sample_frames(), "{mode:?}, chunks of {chunk}");
            assert_eq!(d.pending(), 0);
        }
    }
}

#[test]
fn too_much_rf_data_is_refused() {
    let f = Frame::TxRequest16 {
        frame_id: 1,
        destination: 1,
        options: 0,
        data: vec![0; 101],
    };
    assert_eq!(f.encode(ApiMode::Unescaped), Err(FrameError::TooLong(101)));
}

#[test]
fn short_frame_data_does_not_parse() {
    assert!(matches!(
        Frame::parse(&[api::RX_PACKET_16, 0x20]),
        Err(FrameError::TooShort { .. })
    ));
    assert_eq!(Frame::parse(&[]), Err(FrameError::Empty));
}

fn any_mode() -> impl Strategy<Value = ApiMode> {
    prop_oneof![Just(ApiMode::Unescaped), Just(ApiMode::Escaped)]
}

proptest! {
    #[test]
    fn random_bytes_never_panic(mode in any_mode(), bytes in proptest::collection::vec(any::<u8>(), 0..2000), chunk in 1usize..64) {
        let mut d = FrameDecoder::new(mode);
        for piece in bytes.chunks(chunk) {
            d.feed(piece);
            while d.next_frame().is_some() {}
        }
        prop_assert!(d.pending() <= bytes.len());
    }

    #[test]
    fn frames_survive_garbage_between_them(
        mode in any_mode(),
        payloads in proptest::collection::vec(proptest::collection::vec(any::<u8>(), 0..100), 1..8),
        garbage in proptest::collection::vec(proptest::collection::vec(any::<u8>().prop_filter("no start byte", |b| *b != START), 0..20), 8),
    ) {
        let frames: Vec<Frame> = payloads.into_iter().enumerate().map(|(i, data)| Frame::RxPacket16 {
            source: 0x2052, rssi: i as u8, options: 0, data,
        }).collect();
        let mut bytes = Vec::new();
        for (f, g) in frames.iter().zip(garbage.iter()) {
            bytes.extend(g);
            bytes.extend(f.encode(mode).unwrap());
        }
        let (decoded, _) = decode_all(mode, &bytes);
        prop_assert_eq!(decoded, frames);
    }
}

/// Decode `bytes` fed in `chunk`-sized pieces; after the last, the line goes
/// quiet, so partial frames are given up as a driver's gap timer would.
fn decode_with_quiet_end(mode: ApiMode, bytes: &[u8], chunk: usize) -> (Vec<Frame>, DecoderStats) {
    let mut d = FrameDecoder::new(mode);
    let mut frames = Vec::new();
    for piece in bytes.chunks(chunk.max(1)) {
        d.feed(piece);
        while let Some(f) = d.next_frame() {
            frames.push(f);
        }
    }
    loop {
        while let Some(f) = d.next_frame() {
            frames.push(f);
        }
        if !d.expire() {
            break;
        }
    }
    (frames, d.stats())
}

#[test]
fn one_bit_in_a_tx_status_length_does_not_stall_the_decoder() {
    // Regression: 0x03 → 0x43 made the decoder wait for 68 bytes on a quiet
    // line. A TX status is always 3 bytes of frame data.
    let status = sample_frames()[2].clone();
    for mode in [ApiMode::Unescaped, ApiMode::Escaped] {
        let mut broken = status.encode(mode).unwrap();
        broken[2] ^= 0x40;
        let mut d = FrameDecoder::new(mode);
        d.feed(&broken);
        assert_eq!(d.next_frame(), None);
        assert_eq!(d.stats().bad_length, 1, "{mode:?}");
        assert_eq!(d.pending(), 0, "nothing left waiting: {mode:?}");
        d.feed(&status.encode(mode).unwrap());
        assert_eq!(d.next_frame(), Some(status.clone()), "{mode:?}");
    }
}

#[test]
fn a_plausible_false_length_is_given_up_after_a_quiet_gap() {
    // An RX packet's length 0x2A → 0x2E is still a length an RX packet can
    // have: only the quiet line says the frame is broken.
    let packet = Frame::RxPacket16 {
        source: 0x2052,
        rssi: 40,
        options: 0,
        data: vec![0x11; 37],
    };
    let mut broken = packet.encode(ApiMode::Unescaped).unwrap();
    assert_eq!(broken[2], 0x2A);
    broken[2] ^= 0x04;
    let mut d = FrameDecoder::new(ApiMode::Unescaped);
    d.feed(&broken);
    assert_eq!(d.next_frame(), None, "it waits for 4 more bytes");
    assert!(d.expire(), "the caller's gap timer gives it up");
    assert_eq!(d.next_frame(), None);
    assert_eq!(d.stats().timed_out, 1);
    d.feed(&packet.encode(ApiMode::Unescaped).unwrap());
    assert_eq!(d.next_frame(), Some(packet));
    assert!(!d.expire(), "nothing partial is left");
}

#[test]
fn an_api_identifier_the_module_never_sends_is_not_a_frame() {
    let mut bytes = wrap(&[0x42, 1, 2, 3], ApiMode::Unescaped);
    bytes.extend(sample_frames()[2].encode(ApiMode::Unescaped).unwrap());
    let (frames, stats) = decode_all(ApiMode::Unescaped, &bytes);
    assert_eq!(frames, vec![sample_frames()[2].clone()]);
    assert_eq!(stats.bad_length, 1);
}

/// A frame on the line, maybe with bits flipped in it.
#[derive(Debug, Clone)]
struct Sent {
    data: Vec<u8>,
    flips: Vec<(usize, u8)>,
}

fn any_sent() -> impl Strategy<Value = Sent> {
    (
        proptest::collection::vec(any::<u8>(), 0..100),
        prop_oneof![
            3 => Just(Vec::new()),
            1 => proptest::collection::vec((any::<usize>(), 0u8..8), 1..4),
        ],
    )
        .prop_map(|(data, flips)| Sent { data, flips })
}

proptest! {
    /// Every intact frame is recovered, in order, whatever garbage and
    /// damaged frames lie between them. In API mode 2 the start byte cannot
    /// occur inside a frame, so this holds outright. In mode 1 a damaged
    /// frame's false length can swallow the next frame, and its 8-bit
    /// checksum then agrees by chance once in 256: the only way an intact
    /// frame may go missing is that a frame nobody sent was accepted (which
    /// read-back's copy cross-check is there to catch).
    #[test]
    fn intact_frames_survive_garbage_and_bit_flips(
        mode in any_mode(),
        sent in proptest::collection::vec(any_sent(), 1..10),
        garbage in proptest::collection::vec(proptest::collection::vec(any::<u8>(), 0..12), 10),
        chunk in 1usize..80,
    ) {
        let frames: Vec<Frame> = sent.iter().enumerate().map(|(i, s)| Frame::RxPacket16 {
            source: 0x2052, rssi: i as u8, options: 0, data: s.data.clone(),
        }).collect();
        let mut bytes = Vec::new();
        for ((f, s), g) in frames.iter().zip(&sent).zip(&garbage) {
            if mode == ApiMode::Escaped {
                bytes.extend(g);
            } else {
                bytes.extend(g.iter().filter(|b| **b != START));
            }
            let mut encoded = f.encode(mode).unwrap();
            let len = encoded.len();
            for (at, bit) in &s.flips {
                encoded[at % len] ^= 1 << bit;
            }
            bytes.extend(encoded);
        }
        let (decoded, _) = decode_with_quiet_end(mode, &bytes, chunk);
        let intact: Vec<&Frame> = frames.iter().zip(&sent)
            .filter(|(_, s)| s.flips.is_empty()).map(|(f, _)| f).collect();
        let recovered: Vec<&Frame> = decoded.iter().filter(|f| intact.contains(f)).collect();
        let unsent = decoded.iter().filter(|f| !frames.contains(f)).count();
        if mode == ApiMode::Escaped || unsent == 0 {
            prop_assert_eq!(recovered, intact);
        } else {
            // Still in order, none twice: an ordered subsequence.
            let mut rest = intact.iter();
            prop_assert!(recovered.iter().all(|r| rest.any(|i| i == r)));
        }
    }
}
