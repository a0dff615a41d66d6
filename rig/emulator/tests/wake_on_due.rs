//! The serve loop wakes only when something is due on the link; this shows
//! that what goes on the link, and when, is what waking every millisecond
//! gives. The same trials (clean, lossy, delayed, paced to the baud rate,
//! on a twin that ran a while before it was served, with a reset fault, and
//! with the robot lifted mid-run by a hand that locks the twin) run both
//! ways in paused time; every byte each way, with the virtual
//! millisecond it crossed the pipe, must be the same, and so must the
//! samples read back and the twin's physics at the end.

mod common;
use common::twin_config;

use rig_devices::capture::{CaptureHeader, CaptureWriter, Direction, Tap, read_capture};
use rig_devices::{ImageprocRobot, Robot, RobotLink};
use rig_emulator::{Environment, FaultConfig, RobotTwin, ServeOptions, SharedTwin, serve_robot};
use rig_wire::Layout;
use rig_wire::commands::{PidGains, TailSegment};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

/// Every byte that crossed the host's end of the pipe, read back from the
/// run's capture (`rig_devices::capture`, tokio time): (µs since the
/// start, from the host?, byte).
type Log = Vec<(i64, bool, u8)>;

/// A fresh capture file for one run.
fn capture_path() -> PathBuf {
    static RUNS: AtomicU64 = AtomicU64::new(0);
    let n = RUNS.fetch_add(1, Ordering::Relaxed);
    std::env::temp_dir().join(format!("rig-wake-on-due-{}-{n}.jsonl", std::process::id()))
}

fn read_log(path: &Path) -> Log {
    let capture = read_capture(path).expect("the run's capture reads back");
    let _ = std::fs::remove_file(path);
    capture
        .records
        .iter()
        .flat_map(|r| {
            let us = (r.t * 1e6).round() as i64;
            let from_host = r.direction == Direction::HostToDevice;
            r.bytes.iter().map(move |b| (us, from_host, *b))
        })
        .collect()
}

/// What one run gave: the link's bytes with their times, the samples, the
/// twin's body at the end.
#[derive(Debug, PartialEq)]
struct Run {
    log: Log,
    samples: Vec<rig_wire::Sample>,
    end: rig_model::State,
    clock_ms: u64,
}

/// A free-fall style trial: lift the robot (locking the twin while the
/// serve loop sleeps), erase, a tail flick recorded, read back, put down.
async fn run(options: ServeOptions, seed: u64, ran_before_ms: u32) -> Run {
    let (host, robot_side) = tokio::io::duplex(1 << 16);
    let path = capture_path();
    let header = CaptureHeader::robot("pipe", 57600, 1, 0x2052, String::new());
    let tap = Tap::host(host, CaptureWriter::create(&path, &header).unwrap());
    let mut fresh = RobotTwin::new(twin_config(seed));
    for _ in 0..ran_before_ms {
        fresh.tick();
    }
    let twin = SharedTwin::new(fresh);
    tokio::spawn(serve_robot(robot_side, twin.clone(), options));
    let link = RobotLink::new(0x2052, Layout::builtin("taylroach-v1").unwrap());
    let mut robot = ImageprocRobot::new(tap, link);
    robot.who_am_i().await.unwrap();
    robot
        .set_tail_gains(PidGains {
            kp: 200,
            kd: 8,
            ..PidGains::default()
        })
        .await
        .unwrap();
    // A quiet stretch, then the robot lifted at an odd millisecond.
    tokio::time::sleep(Duration::from_millis(37)).await;
    lift(&twin, true);
    robot.erase(150).await.unwrap();
    robot
        .set_tail_queue(&[
            TailSegment::hold(125.0, 300),
            TailSegment::hold(-125.0, 150),
        ])
        .await
        .unwrap();
    robot.start_telemetry(150).await.unwrap();
    tokio::time::sleep(Duration::from_millis(613)).await;
    // Down on the floor again while the tail still swings.
    lift(&twin, false);
    tokio::time::sleep(Duration::from_millis(400)).await;
    // A reset fault may have cost the recording: then no samples, the same
    // way both times.
    let samples = robot.read_back(150, &mut |_| {}).await.unwrap_or_default();
    let _ = robot.stop().await;
    tokio::time::sleep(Duration::from_millis(20)).await;
    let t = twin.lock().unwrap();
    let end = *t.physics();
    let clock_ms = t.clock_ms();
    drop(t);
    drop(robot);
    let log = read_log(&path);
    Run {
        log,
        samples,
        end,
        clock_ms,
    }
}

fn lift(twin: &SharedTwin, airborne: bool) {
    let mut t = twin.lock().unwrap();
    let env = Environment {
        airborne,
        ..t.environment()
    };
    t.set_environment(env);
}

async fn same_both_ways(options: ServeOptions, seed: u64) {
    same_both_ways_after(options, seed, 0).await;
}

async fn same_both_ways_after(options: ServeOptions, seed: u64, ran_before_ms: u32) {
    let options_reset = options.faults.reset_after;
    let every = run(
        ServeOptions {
            every_tick: true,
            ..options.clone()
        },
        seed,
        ran_before_ms,
    )
    .await;
    let due = run(
        ServeOptions {
            every_tick: false,
            ..options
        },
        seed,
        ran_before_ms,
    )
    .await;
    assert!(
        every.log.len() > 1000,
        "a real exchange: {} bytes",
        every.log.len()
    );
    if options_reset.is_none() {
        assert_eq!(every.samples.len(), 150);
    }
    if let Some(i) = (0..every.log.len().min(due.log.len())).find(|&i| every.log[i] != due.log[i]) {
        panic!(
            "byte {i} differs: every tick {:?}, on due {:?}",
            every.log[i], due.log[i]
        );
    }
    assert_eq!(every, due);
}

#[tokio::test(start_paused = true)]
async fn a_clean_link_is_the_same_byte_for_byte() {
    same_both_ways(ServeOptions::default(), 3).await;
}

#[tokio::test(start_paused = true)]
async fn a_lossy_delayed_link_is_the_same_byte_for_byte() {
    let faults = FaultConfig {
        drop_frames: 0.05,
        corrupt_bytes: 0.002,
        reply_delay: Duration::from_millis(7),
        ..FaultConfig::default()
    };
    same_both_ways(
        ServeOptions {
            faults,
            ..ServeOptions::default()
        },
        5,
    )
    .await;
}

#[tokio::test(start_paused = true)]
async fn a_paced_link_is_the_same_byte_for_byte() {
    same_both_ways(
        ServeOptions {
            pace_baud: Some(57600),
            ..ServeOptions::default()
        },
        8,
    )
    .await;
}

#[tokio::test(start_paused = true)]
async fn a_twin_that_ran_before_it_was_served_is_the_same_byte_for_byte() {
    let faults = FaultConfig {
        reply_delay: Duration::from_millis(3),
        ..FaultConfig::default()
    };
    same_both_ways_after(
        ServeOptions {
            faults,
            ..ServeOptions::default()
        },
        4,
        1234,
    )
    .await;
}

#[tokio::test(start_paused = true)]
async fn a_reset_mid_trial_is_the_same_byte_for_byte() {
    let faults = FaultConfig {
        reset_after: Some(Duration::from_millis(700)),
        ..FaultConfig::default()
    };
    same_both_ways(
        ServeOptions {
            faults,
            ..ServeOptions::default()
        },
        6,
    )
    .await;
}
