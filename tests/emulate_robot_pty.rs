//! `rig emulate robot --pty` end to end: the built binary serves the twin on
//! a pseudo-terminal; a client opens that path with tokio-serial, as it
//! would the lab's radio, and drives a whole trial through rig's driver. A
//! second test writes frames composed byte by byte from the reference (not
//! with rig's encoder) and checks the raw bytes that come back.

mod common;
use common::emulator::emulator;
use rig_devices::transport::open_serial;
use rig_devices::{ImageprocRobot, Robot, RobotLink};
use rig_wire::Layout;
use rig_wire::commands::{PidGains, SetPidGains, SetSteeringGains, TailSegment};
use std::time::Duration;
use tokio::io::{AsyncReadExt, AsyncWriteExt};

#[tokio::test]
async fn a_trial_through_the_pty_with_tokio_serial() {
    let emu = emulator(&[]);
    let port = open_serial(&emu.path, 57600).expect("the PTY opens as a serial port");
    let link = RobotLink::new(0x2052, Layout::builtin("taylroach-v1").unwrap());
    let mut robot = ImageprocRobot::new(port, link);

    let version = robot.who_am_i().await.unwrap();
    assert!(version.contains("TAYLRoACH"), "{version}");
    let gains = PidGains {
        kp: 100,
        ki: 5,
        kd: 1,
        kaw: 0,
        kff: 0,
    };
    robot
        .set_pid_gains(SetPidGains {
            left: gains,
            right: gains,
        })
        .await
        .unwrap();
    robot
        .set_steering_gains(SetSteeringGains {
            gains: PidGains { kp: 50, ..gains },
            mode: 1,
        })
        .await
        .unwrap();
    robot
        .set_tail_gains(PidGains {
            kp: 200,
            kd: 8,
            ..PidGains::default()
        })
        .await
        .unwrap();
    robot.erase(150).await.unwrap();
    robot
        .set_tail_queue(&[
            TailSegment::hold(125.0, 600),
            TailSegment::gyro_turn(30, 330),
        ])
        .await
        .unwrap();
    robot
        .set_thrust_closed_loop(10.0, Duration::from_millis(930), 0)
        .await
        .unwrap();
    robot.start_telemetry(150).await.unwrap();
    tokio::time::sleep(Duration::from_millis(1200)).await;
    let samples = robot.read_back(150, &mut |_| {}).await.unwrap();
    assert_eq!(samples.len(), 150);
    let layout = robot.link().layout.clone();
    for (i, s) in samples.iter().enumerate() {
        assert_eq!(layout.index_of(s), i as u32);
    }
    let yaw = |i: usize| samples[i].get(&layout, "yawAngle").unwrap();
    // Gyro control starts 600 ms in (sample 90): the turn shows after it.
    let turned = yaw(149) - yaw(92);
    assert!(
        turned > 10.0,
        "the gyro turn shows in the telemetry: {turned}°"
    );
    robot.stop().await.unwrap();
}

/// `0xFF` minus the low byte of the sum, written out here on purpose rather
/// than taken from rig-wire.
fn checksum(frame_data: &[u8]) -> u8 {
    let sum: u32 = frame_data.iter().map(|&b| u32::from(b)).sum();
    0xFF - (sum & 0xFF) as u8
}

async fn read_for(port: &mut (impl AsyncReadExt + Unpin), wait: Duration) -> Vec<u8> {
    let mut got = Vec::new();
    let mut buf = [0u8; 256];
    let deadline = tokio::time::Instant::now() + wait;
    while let Ok(Ok(n)) = tokio::time::timeout_at(deadline, port.read(&mut buf)).await {
        if n == 0 {
            break;
        }
        got.extend_from_slice(&buf[..n]);
    }
    got
}

#[tokio::test]
async fn raw_frames_from_the_reference_get_raw_replies() {
    let emu = emulator(&[]);
    let mut port = open_serial(&emu.path, 57600).unwrap();

    // WHO_AM_I (0x8E) in a TX request (0x01) with frame id 0x01 to 0x2052,
    // options 0: RF data = status 0, type 0x8E.
    let data = [0x01, 0x01, 0x20, 0x52, 0x00, 0x00, 0x8E];
    let mut frame = vec![0x7E, 0x00, 0x07];
    frame.extend_from_slice(&data);
    frame.push(checksum(&data));
    port.write_all(&frame).await.unwrap();
    let reply = read_for(&mut port, Duration::from_millis(500)).await;

    // First the radio's TX status: 7E 00 03 89 01 00 and its checksum.
    let status = [0x89, 0x01, 0x00];
    let mut expected = vec![0x7E, 0x00, 0x03];
    expected.extend_from_slice(&status);
    expected.push(checksum(&status));
    assert_eq!(reply[..7], expected[..], "{reply:02X?}");

    // Then an RX packet (0x81) from 0x2052 with RSSI and options, carrying
    // status 0, type 0x8E and the version string.
    let rx = &reply[7..];
    assert_eq!(rx[0], 0x7E);
    let length = usize::from(u16::from_be_bytes([rx[1], rx[2]]));
    assert_eq!(rx.len(), 3 + length + 1, "one whole frame: {rx:02X?}");
    let frame_data = &rx[3..3 + length];
    assert_eq!(frame_data[..3], [0x81, 0x20, 0x52]);
    assert_eq!(frame_data[5..7], [0x00, 0x8E]);
    assert!(String::from_utf8_lossy(&frame_data[7..]).contains("TAYLRoACH"));
    assert_eq!(rx[3 + length], checksum(frame_data));

    // ECHO (0x1F) of bytes that need escaping, in API mode 1: sent as they
    // are, echoed as they are; frame id 0 asks for no TX status.
    let data = [
        0x01, 0x00, 0x20, 0x52, 0x00, 0x00, 0x1F, 0x7E, 0x7D, 0x11, 0x13,
    ];
    let mut frame = vec![0x7E, 0x00, 0x0B];
    frame.extend_from_slice(&data);
    frame.push(checksum(&data));
    port.write_all(&frame).await.unwrap();
    let reply = read_for(&mut port, Duration::from_millis(500)).await;
    let rx_data = [
        0x81, 0x20, 0x52, 40, 0x00, 0x00, 0x1F, 0x7E, 0x7D, 0x11, 0x13,
    ];
    let mut expected = vec![0x7E, 0x00, 0x0B];
    expected.extend_from_slice(&rx_data);
    expected.push(checksum(&rx_data));
    assert_eq!(reply, expected, "{reply:02X?}");
}

#[tokio::test]
async fn api_mode_two_escapes_what_it_sends() {
    let emu = emulator(&["--api-mode", "2"]);
    let mut port = open_serial(&emu.path, 57600).unwrap();
    // ECHO of 0x7E in mode 2: the host escapes it as 7D 5E.
    let data = [0x01, 0x00, 0x20, 0x52, 0x00, 0x00, 0x1F, 0x7E];
    let mut frame = vec![
        0x7E, 0x00, 0x08, 0x01, 0x00, 0x20, 0x52, 0x00, 0x00, 0x1F, 0x7D, 0x5E,
    ];
    let sum = checksum(&data);
    assert!(![0x7E, 0x7D, 0x11, 0x13].contains(&sum));
    frame.push(sum);
    port.write_all(&frame).await.unwrap();
    let reply = read_for(&mut port, Duration::from_millis(500)).await;
    let rx_data = [0x81, 0x20, 0x52, 40, 0x00, 0x00, 0x1F, 0x7E];
    let sum = checksum(&rx_data);
    let mut expected = vec![
        0x7E, 0x00, 0x08, 0x81, 0x20, 0x52, 40, 0x00, 0x00, 0x1F, 0x7D, 0x5E,
    ];
    if [0x7E, 0x7D, 0x11, 0x13].contains(&sum) {
        expected.extend([0x7D, sum ^ 0x20]);
    } else {
        expected.push(sum);
    }
    assert_eq!(reply, expected, "{reply:02X?}");
}

#[tokio::test]
async fn a_new_client_does_not_read_what_was_meant_for_the_last() {
    // Regression: bytes the twin sent after a client closed the PTY (here a
    // read-back it asked for and never read) reached the next client.
    let emu = emulator(&[]);
    let link = RobotLink::new(0x2052, Layout::builtin("taylroach-v1").unwrap());
    {
        let port = open_serial(&emu.path, 57600).unwrap();
        let mut robot = ImageprocRobot::new(port, link.clone());
        robot.start_telemetry(150).await.unwrap();
        tokio::time::sleep(Duration::from_millis(1100)).await;
    }
    {
        let mut port = open_serial(&emu.path, 57600).unwrap();
        // FLASH_READBACK of 150 samples, then gone without reading a byte.
        let request = rig_wire::Frame::TxRequest16 {
            frame_id: 0,
            destination: 0x2052,
            options: 0,
            data: rig_wire::Payload::new(0x8B, 150u32.to_le_bytes().to_vec()).encode(),
        };
        port.write_all(&request.encode(rig_wire::ApiMode::Unescaped).unwrap())
            .await
            .unwrap();
        tokio::time::sleep(Duration::from_millis(300)).await;
    }
    // A person (or script) opens the port again some time later; a client
    // that opens it within milliseconds of the last one closing races the
    // emulator's clean-up (docs in README).
    tokio::time::sleep(Duration::from_millis(200)).await;
    let mut port = open_serial(&emu.path, 57600).unwrap();
    let mut stale = Vec::new();
    let mut buf = [0u8; 4096];
    while let Ok(Ok(n)) =
        tokio::time::timeout(Duration::from_millis(300), port.read(&mut buf)).await
    {
        if n == 0 {
            break;
        }
        stale.extend_from_slice(&buf[..n]);
    }
    assert!(
        stale.is_empty(),
        "{} bytes meant for the last client reached this one",
        stale.len()
    );
    let mut robot = ImageprocRobot::new(port, link);
    assert!(robot.who_am_i().await.unwrap().contains("TAYLRoACH"));
}
