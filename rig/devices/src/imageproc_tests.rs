//! Tests of the imageproc driver against scripted robots over an in-process
//! pipe, in paused tokio time: confirmation by echo and by TX status,
//! resends, timeouts, and read-back that fills its holes.

use super::*;
use rig_wire::commands::{FlashReadback, PidGains, TELEMETRY_PACKET};
use std::sync::{Arc, Mutex};
use tokio::io::DuplexStream;

const ADDRESS: u16 = 0x2052;

fn link() -> RobotLink {
    RobotLink::new(ADDRESS, Layout::builtin("octoroach-v1").unwrap())
}

/// A scripted robot: for every TX request, `respond` returns the frames to
/// send back.
fn scripted(
    mut respond: impl FnMut(u8, Payload) -> Vec<Frame> + Send + 'static,
) -> ImageprocRobot<DuplexStream> {
    let (host, mut robot) = tokio::io::duplex(1 << 16);
    tokio::spawn(async move {
        let mut decoder = FrameDecoder::new(ApiMode::Unescaped);
        let mut buf = [0u8; 1024];
        loop {
            let Ok(n) = robot.read(&mut buf).await else {
                return;
            };
            if n == 0 {
                return;
            }
            decoder.feed(&buf[..n]);
            while let Some(frame) = decoder.next_frame() {
                if let Frame::TxRequest16 { frame_id, data, .. } = frame {
                    for reply in respond(frame_id, Payload::decode(&data).unwrap()) {
                        let bytes = reply.encode(ApiMode::Unescaped).unwrap();
                        if robot.write_all(&bytes).await.is_err() {
                            return;
                        }
                    }
                }
            }
        }
    });
    ImageprocRobot::new(host, link())
}

fn from_robot(p: &Payload) -> Frame {
    Frame::RxPacket16 {
        source: ADDRESS,
        rssi: 40,
        options: 0,
        data: p.encode(),
    }
}

fn status(frame_id: u8, outcome: TxOutcome) -> Frame {
    Frame::TxStatus { frame_id, outcome }
}

fn sample(index: u32) -> Payload {
    let layout = Layout::builtin("octoroach-v1").unwrap();
    let mut values = vec![0.0; layout.fields.len()];
    values[layout.index_field] = f64::from(index);
    // 150 Hz: a timestamp that increases with the index, as saved samples'.
    values[layout.time_field] = f64::from(index) * 0.0067;
    Payload::new(TELEMETRY_PACKET, layout.encode(&values))
}

#[tokio::test(start_paused = true)]
async fn echoed_gains_are_confirmed_after_a_lost_first_try() {
    let tries = Arc::new(Mutex::new(0));
    let seen = tries.clone();
    let mut robot = scripted(move |_, p| {
        *seen.lock().unwrap() += 1;
        // The first copy is lost; the second is echoed.
        if *seen.lock().unwrap() == 1 {
            vec![]
        } else {
            vec![from_robot(&p)]
        }
    });
    let started = Instant::now();
    robot
        .set_tail_gains(PidGains {
            kp: 200,
            ..PidGains::default()
        })
        .await
        .unwrap();
    assert_eq!(*tries.lock().unwrap(), 2);
    assert_eq!(
        started.elapsed(),
        Duration::from_millis(300),
        "one timeout, then the echo"
    );
}

#[tokio::test(start_paused = true)]
async fn a_wrong_echo_is_not_a_confirmation() {
    let mut robot = scripted(|_, mut p| {
        p.data[0] ^= 1;
        vec![from_robot(&p)]
    });
    let e = robot.set_tail_gains(PidGains::default()).await.unwrap_err();
    assert!(matches!(
        e,
        RobotError::NotConfirmed {
            command: "SET_TAIL_GAINS",
            ..
        }
    ));
}

#[tokio::test(start_paused = true)]
async fn a_silent_robot_fails_each_call_within_its_timeout_naming_it() {
    let mut robot = scripted(|_, _| vec![]);
    let started = Instant::now();
    let e = robot.who_am_i().await.unwrap_err().to_string();
    assert_eq!(started.elapsed(), Duration::from_millis(4 * 300));
    assert_eq!(
        e,
        "robot 0x2052: WHO_AM_I not confirmed after 4 tries of 300 ms each (no reply within 300 ms)"
    );
}

#[tokio::test(start_paused = true)]
async fn unanswered_commands_are_confirmed_by_tx_status_and_resent_on_no_ack() {
    let statuses = Arc::new(Mutex::new(vec![TxOutcome::NoAck, TxOutcome::Success]));
    let left = statuses.clone();
    let mut robot = scripted(move |id, _| vec![status(id, left.lock().unwrap().remove(0))]);
    robot
        .set_thrust_closed_loop(10.0, Duration::from_millis(1150), 173)
        .await
        .unwrap();
    assert!(statuses.lock().unwrap().is_empty(), "sent twice");

    let mut robot = scripted(|id, _| vec![status(id, TxOutcome::NoAck)]);
    let e = robot.start_telemetry(10).await.unwrap_err().to_string();
    assert!(e.ends_with("(radio reported no ACK)"), "{e}");
}

#[tokio::test(start_paused = true)]
async fn out_of_range_thrust_is_refused_before_sending() {
    let mut robot = scripted(|_, _| panic!("nothing should be sent"));
    let e = robot
        .set_thrust_closed_loop(10.0, Duration::from_secs(70), 0)
        .await
        .unwrap_err()
        .to_string();
    assert!(e.contains("at most 65535 ms"), "{e}");
}

#[tokio::test(start_paused = true)]
async fn read_back_asks_again_for_what_went_missing() {
    let requests = Arc::new(Mutex::new(Vec::new()));
    let log = requests.clone();
    let mut pass = 0;
    let mut robot = scripted(move |_, p| {
        assert_eq!(p.command, FlashReadback(0).payload().command);
        let n = u32::from_le_bytes(p.data[..4].try_into().unwrap());
        log.lock().unwrap().push(n);
        pass += 1;
        // First pass loses 3, 7 and the last; the second loses 7 again.
        (0..n)
            .filter(|&i| match pass {
                1 => ![3, 7, 9].contains(&i),
                2 => i != 7,
                _ => true,
            })
            .map(|i| from_robot(&sample(i)))
            .collect()
    });
    let mut seen = Vec::new();
    let samples = robot.read_back(10, &mut |p| seen.push(p)).await.unwrap();
    let layout = Layout::builtin("octoroach-v1").unwrap();
    let indices: Vec<u32> = samples.iter().map(|s| layout.index_of(s)).collect();
    assert_eq!(indices, (0..10).collect::<Vec<_>>());
    assert_eq!(*requests.lock().unwrap(), vec![10, 10, 8]);
    assert_eq!(seen.last().unwrap().received, 10);
    assert_eq!(seen.last().unwrap().pass, 3);
}

#[tokio::test(start_paused = true)]
async fn read_back_lists_samples_that_never_come() {
    let mut robot = scripted(|_, p| {
        let n = u32::from_le_bytes(p.data[..4].try_into().unwrap());
        (0..n)
            .filter(|i| ![4, 5, 6, 11].contains(i))
            .map(|i| from_robot(&sample(i)))
            .collect()
    });
    let e = robot
        .read_back(12, &mut |_| {})
        .await
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "robot 0x2052: FLASH_READBACK of 12 samples still misses 4 after 4 requests: indices 4-6, 11"
    );
}

#[tokio::test(start_paused = true)]
async fn stop_sends_zero_thrust_flush_and_tail_idle() {
    let commands = Arc::new(Mutex::new(Vec::new()));
    let log = commands.clone();
    let mut robot = scripted(move |id, p| {
        log.lock().unwrap().push(p);
        vec![status(id, TxOutcome::Success)]
    });
    robot.stop().await.unwrap();
    let sent = commands.lock().unwrap();
    let kinds: Vec<u8> = sent.iter().map(|p| p.command).collect();
    assert_eq!(kinds, vec![0x81, 0x86, 0x92]);
    assert_eq!(
        sent[0].data,
        vec![0; 10],
        "zero thrust, zero time, no telemetry"
    );
}

/// Octoroach sample `i` with its battery voltage set to `volts`.
fn sample_with_battery(i: u32, volts: f64) -> Payload {
    let layout = Layout::builtin("octoroach-v1").unwrap();
    let mut values = vec![0.0; layout.fields.len()];
    values[layout.index_field] = f64::from(i);
    values[layout.time_field] = f64::from(i) * 0.0067;
    values[layout.position("Vbatt").unwrap()] = volts;
    Payload::new(TELEMETRY_PACKET, layout.encode(&values))
}

#[tokio::test(start_paused = true)]
async fn read_back_settles_a_suspect_sample_by_agreeing_copies() {
    // Pass 1 brings sample 5 with a flipped bit that its checksum did not
    // catch (a plausible battery voltage) and sample 2 with an impossible one;
    // the link is then known to damage samples, so every sample needs two
    // agreeing copies, and 5 a third to break the tie.
    let requests = Arc::new(Mutex::new(Vec::new()));
    let log = requests.clone();
    let mut pass = 0;
    let mut robot = scripted(move |id, p| {
        let n = u32::from_le_bytes(p.data[..4].try_into().unwrap());
        log.lock().unwrap().push(n);
        pass += 1;
        let mut out = vec![status(id, TxOutcome::Success)];
        out.extend((0..n).map(|i| {
            let volts = match (pass, i) {
                (1, 5) => 3.9,
                (1, 2) => 12.0,
                _ => 3.7,
            };
            from_robot(&sample_with_battery(i, volts))
        }));
        out
    });
    let samples = robot.read_back(10, &mut |_| {}).await.unwrap();
    let layout = Layout::builtin("octoroach-v1").unwrap();
    for s in &samples {
        assert_eq!(s.get(&layout, "Vbatt"), Some(3.7), "{s:?}");
    }
    assert_eq!(*requests.lock().unwrap(), vec![10, 10, 6]);
    let report = robot.last_readback().unwrap();
    assert!(report.confirmed_by_copies);
    assert_eq!(report.implausible, 1);
    assert_eq!(report.conflicting, 1);
    assert_eq!(report.delivered, 3);
}

#[tokio::test(start_paused = true)]
async fn read_back_sends_a_request_again_when_the_radio_reports_no_ack() {
    let mut first = true;
    let mut robot = scripted(move |id, p| {
        if std::mem::take(&mut first) {
            return vec![status(id, TxOutcome::NoAck)];
        }
        let n = u32::from_le_bytes(p.data[..4].try_into().unwrap());
        let mut out = vec![status(id, TxOutcome::Success)];
        out.extend((0..n).map(|i| from_robot(&sample(i))));
        out
    });
    let samples = robot.read_back(6, &mut |_| {}).await.unwrap();
    assert_eq!(samples.len(), 6);
    let report = robot.last_readback().unwrap();
    assert_eq!((report.requests, report.delivered), (2, 1));
    assert!(!report.confirmed_by_copies, "a clean link takes one copy");
}

#[tokio::test(start_paused = true)]
async fn read_back_discards_indices_outside_the_request() {
    let mut robot = scripted(move |_, p| {
        let n = u32::from_le_bytes(p.data[..4].try_into().unwrap());
        let mut out = vec![from_robot(&sample(536_871_001))];
        out.extend((0..n).map(|i| from_robot(&sample(i))));
        out
    });
    let samples = robot.read_back(4, &mut |_| {}).await.unwrap();
    assert_eq!(samples.len(), 4);
    let report = robot.last_readback().unwrap();
    assert_eq!(report.out_of_range, 2, "one per request");
    assert_eq!(report.requests, 2, "the damage asked for a second copy");
}

#[tokio::test(start_paused = true)]
async fn a_false_length_in_an_echo_is_given_up_after_the_frame_gap() {
    // Regression: a flipped length bit (0x11 → 0x51, still a length an RX
    // packet can have) left the driver waiting for 64 more bytes, which only
    // resends could bring. After the 50 ms gap it is dropped, and the
    // command's second try is confirmed.
    let sends = Arc::new(Mutex::new(0));
    let count = sends.clone();
    let (host, mut robot_end) = tokio::io::duplex(1 << 16);
    tokio::spawn(async move {
        let mut decoder = FrameDecoder::new(ApiMode::Unescaped);
        let mut buf = [0u8; 1024];
        while let Ok(n) = robot_end.read(&mut buf).await {
            if n == 0 {
                return;
            }
            decoder.feed(&buf[..n]);
            while let Some(Frame::TxRequest16 { data, .. }) = decoder.next_frame() {
                *count.lock().unwrap() += 1;
                let mut echo = from_robot(&Payload::decode(&data).unwrap())
                    .encode(ApiMode::Unescaped)
                    .unwrap();
                if *count.lock().unwrap() == 1 {
                    assert_eq!(echo[2], 0x11);
                    echo[2] ^= 0x40;
                }
                robot_end.write_all(&echo).await.unwrap();
            }
        }
    });
    let mut robot = ImageprocRobot::new(host, link());
    robot.set_tail_gains(PidGains::default()).await.unwrap();
    assert_eq!(*sends.lock().unwrap(), 2, "confirmed on the second try");
    assert_eq!(robot.decoder_stats().timed_out, 1);
}
