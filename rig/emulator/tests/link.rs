//! The host driver against the firmware twin through the radio's bytes, over
//! an in-process pipe in paused tokio time: a whole trial, the same under
//! lost frames and corrupted bytes, and a robot that says nothing.

mod common;
use common::twin_config;

use rig_devices::{ImageprocRobot, Robot, RobotLink};
use rig_emulator::{FaultConfig, RobotTwin, ServeOptions, SharedTwin, serve_robot};
use rig_wire::Layout;
use rig_wire::commands::{
    MoveKind, MoveSegment, PidGains, SetPidGains, SetSteeringGains, TailSegment,
};
use std::time::Duration;
use tokio::io::DuplexStream;

type Shared = SharedTwin;

fn connect(faults: FaultConfig, seed: u64) -> (ImageprocRobot<DuplexStream>, Shared) {
    let (host, robot_side) = tokio::io::duplex(1 << 16);
    let twin = SharedTwin::new(RobotTwin::new(twin_config(seed)));
    let options = ServeOptions {
        faults,
        ..ServeOptions::default()
    };
    tokio::spawn(serve_robot(robot_side, twin.clone(), options));
    let link = RobotLink::new(0x2052, Layout::builtin("taylroach-v1").unwrap());
    (ImageprocRobot::new(host, link), twin)
}

/// One closed-loop trial: run straight 1 s with steering, then a 30° gyro
/// turn, with 1.33 s of telemetry (200 samples).
async fn trial(robot: &mut ImageprocRobot<DuplexStream>) -> Vec<rig_wire::Sample> {
    robot
        .set_pid_gains(SetPidGains {
            left: PidGains {
                kp: 100,
                ..PidGains::default()
            },
            right: PidGains {
                kp: 100,
                ..PidGains::default()
            },
        })
        .await
        .unwrap();
    robot
        .set_steering_gains(SetSteeringGains {
            gains: PidGains {
                kp: 50,
                kd: 2,
                ..PidGains::default()
            },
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
    robot.erase(200).await.unwrap();
    robot
        .set_tail_queue(&[
            TailSegment::hold(125.0, 1000),
            TailSegment::gyro_turn(30, 330),
        ])
        .await
        .unwrap();
    robot
        .set_thrust_closed_loop(10.0, Duration::from_millis(1330), 200)
        .await
        .unwrap();
    tokio::time::sleep(Duration::from_millis(1500)).await;
    let mut last = None;
    let samples = robot.read_back(200, &mut |p| last = Some(p)).await.unwrap();
    assert_eq!(last.unwrap().received, 200);
    samples
}

#[tokio::test(start_paused = true)]
async fn a_whole_trial_through_the_radio() {
    let (mut robot, twin) = connect(FaultConfig::default(), 7);
    let version = robot.who_am_i().await.unwrap();
    assert!(version.contains("TAYLRoACH"), "{version}");
    let samples = trial(&mut robot).await;
    let layout = Layout::builtin("taylroach-v1").unwrap();
    for (i, s) in samples.iter().enumerate() {
        assert_eq!(layout.index_of(s), i as u32);
    }
    // The turn shows in the telemetry: the yaw at the end is about 30° past
    // where it was when gyro control began (sample 150 = 1 s).
    let yaw = |i: usize| samples[i].get(&layout, "yawAngle").unwrap();
    let turned = yaw(199) - yaw(150);
    assert!((turned - 30.0).abs() < 10.0, "turned {turned}°");
    let tail_start = samples[149].get(&layout, "tailAngle").unwrap();
    assert!(
        (tail_start - 125.0).abs() < 6.0,
        "tail parked at {tail_start}"
    );
    robot.stop().await.unwrap();
    assert!(twin.lock().unwrap().motors_off());
    assert_eq!(twin.lock().unwrap().pid_gains().left.kp, 100);
}

#[tokio::test(start_paused = true)]
async fn lost_frames_and_corrupted_bytes_lose_no_sample() {
    let faults = FaultConfig {
        drop_frames: 0.02,
        corrupt_bytes: 0.005,
        ..FaultConfig::default()
    };
    for seed in [1, 2, 3] {
        let (mut robot, _twin) = connect(faults, seed);
        let samples = trial(&mut robot).await;
        assert_eq!(samples.len(), 200);
        let stats = robot.decoder_stats();
        assert!(
            stats.bad_checksum + stats.bad_length + stats.malformed > 0,
            "faults happened: {stats:?}"
        );
    }
}

#[tokio::test(start_paused = true)]
async fn a_silent_robot_fails_every_call_within_its_timeout() {
    let faults = FaultConfig {
        silent: true,
        ..FaultConfig::default()
    };
    let (mut robot, _twin) = connect(faults, 1);
    let link = robot.link().clone();
    let per_call = link.reply_timeout * link.tries;
    macro_rules! fails_within {
        ($call:expr, $limit:expr, $name:expr) => {{
            let start = tokio::time::Instant::now();
            let e = $call.await.unwrap_err().to_string();
            assert!(
                start.elapsed() <= $limit,
                "{} took {:?}",
                $name,
                start.elapsed()
            );
            assert!(e.starts_with("robot 0x2052: "), "{e}");
            assert!(e.contains($name), "{e}");
        }};
    }
    fails_within!(robot.who_am_i(), per_call, "WHO_AM_I");
    fails_within!(robot.reset(), per_call, "SOFTWARE_RESET");
    fails_within!(
        robot.set_pid_gains(SetPidGains::default()),
        per_call,
        "SET_PID_GAINS"
    );
    fails_within!(
        robot.set_steering_gains(SetSteeringGains::default()),
        per_call,
        "SET_STEERING_GAINS"
    );
    fails_within!(
        robot.set_tail_gains(PidGains::default()),
        per_call,
        "SET_TAIL_GAINS"
    );
    fails_within!(
        robot.set_thrust_closed_loop(5.0, Duration::from_secs(1), 0),
        per_call,
        "SET_THRUST_CLOSED_LOOP"
    );
    let still = MoveSegment {
        input_left: 0,
        input_right: 0,
        duration_ms: 10,
        kind: MoveKind::Idle,
        params: [0; 3],
        steering_type: 0,
        steering_rate: 0,
    };
    fails_within!(robot.set_move_queue(&[still]), per_call, "SET_MOVE_QUEUE");
    let idle = TailSegment::idle(10);
    fails_within!(robot.set_tail_queue(&[idle]), per_call, "SET_TAIL_QUEUE");
    fails_within!(
        robot.erase(100),
        link.erase_timeout * link.tries,
        "ERASE_SECTORS"
    );
    fails_within!(robot.start_telemetry(100), per_call, "SPECIAL_TELEMETRY");
    fails_within!(
        robot.read_back(100, &mut |_| {}),
        link.reply_timeout * 3,
        "FLASH_READBACK"
    );
    fails_within!(robot.stop(), per_call * 3, "SET_THRUST_CLOSED_LOOP");
}
