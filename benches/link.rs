//! Benchmark of the robot link (issue 3): telemetry read-back through a
//! pseudo-terminal from a twin paced to the baud rate, as a fraction of the
//! line's capacity; and how many robot-seconds the twin runs per wall second
//! in virtual (paused tokio) time. `cargo bench --bench link`; a plain
//! `cargo test --benches` runs it small, as a smoke test.

use rig_campaign::load_robot;
use rig_devices::transport::{open_serial, pty_pair};
use rig_devices::{ImageprocRobot, Robot, RobotLink};
use rig_emulator::{RobotTwin, ServeOptions, TwinConfig, serve_robot};
use rig_wire::Layout;
use rig_wire::commands::{Command, StartTelemetry, TailSegment};
use rig_wire::payload::Payload;
use rig_wire::xbee::{ApiMode, Frame};
use std::path::Path;
use std::time::{Duration, Instant};

fn twin_config() -> TwinConfig {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let robot = load_robot(&root.join("fixtures/robots/taylroach.toml"), None).unwrap();
    TwinConfig::new(
        robot.params,
        robot.twin,
        Layout::builtin("taylroach-v1").unwrap(),
    )
}

/// A twin whose flash already holds `samples` samples.
fn twin_with_flash(samples: u32) -> RobotTwin {
    let mut twin = RobotTwin::new(twin_config());
    twin.handle(&StartTelemetry(samples).payload());
    while twin.flash_len() < samples as usize {
        twin.tick();
    }
    twin
}

/// Bytes one telemetry sample takes on the line in API mode 1.
fn frame_bytes_per_sample(layout: &Layout) -> usize {
    let payload = Payload::new(0x89, vec![0; layout.size()]);
    Frame::RxPacket16 {
        source: 0x2052,
        rssi: 40,
        options: 0,
        data: payload.encode(),
    }
    .encode(ApiMode::Unescaped)
    .unwrap()
    .len()
}

/// Seconds to read back `samples` through a PTY from a twin paced at `baud`.
fn readback_seconds(baud: u32, samples: u32) -> f64 {
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    runtime.block_on(async {
        let pty = pty_pair().unwrap();
        let twin = rig_emulator::SharedTwin::new(twin_with_flash(samples));
        let options = ServeOptions {
            pace_baud: Some(baud),
            ..ServeOptions::default()
        };
        let server = tokio::spawn(serve_robot(pty.master, twin, options));
        let port = open_serial(&pty.path, baud).unwrap();
        let mut robot = ImageprocRobot::new(
            port,
            RobotLink::new(0x2052, Layout::builtin("taylroach-v1").unwrap()),
        );
        let start = Instant::now();
        let got = robot.read_back(samples, &mut |_| {}).await.unwrap();
        let seconds = start.elapsed().as_secs_f64();
        assert_eq!(got.len(), samples as usize);
        server.abort();
        drop(pty.slave);
        seconds
    })
}

/// Robot-seconds per wall second of a busy twin served in paused time.
fn virtual_time_rate(robot_seconds: u64) -> f64 {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .start_paused(true)
        .build()
        .unwrap();
    runtime.block_on(async {
        let (host, robot_side) = tokio::io::duplex(1 << 16);
        let twin = rig_emulator::SharedTwin::new(RobotTwin::new(twin_config()));
        tokio::spawn(serve_robot(robot_side, twin, ServeOptions::default()));
        let mut robot = ImageprocRobot::new(
            host,
            RobotLink::new(0x2052, Layout::builtin("taylroach-v1").unwrap()),
        );
        let start = Instant::now();
        for _ in 0..robot_seconds {
            robot
                .set_thrust_closed_loop(10.0, Duration::from_millis(1000), 150)
                .await
                .unwrap();
            let wag = [
                TailSegment::hold(100.0, 500),
                TailSegment::gyro_turn(45, 500),
            ];
            robot.set_tail_queue(&wag).await.unwrap();
            tokio::time::sleep(Duration::from_millis(1000)).await;
        }
        robot_seconds as f64 / start.elapsed().as_secs_f64()
    })
}

fn median(mut v: Vec<f64>) -> (f64, f64, f64) {
    v.sort_by(f64::total_cmp);
    (v[v.len() / 2], v[0], v[v.len() - 1])
}

fn main() {
    let full = std::env::args().any(|a| a == "--bench");
    let (samples, repeats) = if full { (300, 3) } else { (20, 1) };
    let layout = Layout::builtin("taylroach-v1").unwrap();
    let per_sample = frame_bytes_per_sample(&layout);
    println!(
        "telemetry read-back through a PTY, twin paced to the baud rate ({samples} samples of {} bytes, {per_sample} bytes a frame)",
        layout.size()
    );
    println!("baud     line capacity   read-back   fraction of capacity: median  lowest  highest");
    let mut lowest_fraction = f64::INFINITY;
    for baud in [57600u32, 230400] {
        let capacity = f64::from(baud) / 10.0;
        let fractions: Vec<f64> = (0..repeats)
            .map(|_| {
                let seconds = readback_seconds(baud, samples);
                (samples as f64 * per_sample as f64 / seconds) / capacity
            })
            .collect();
        let (m, lo, hi) = median(fractions);
        lowest_fraction = lowest_fraction.min(m);
        println!(
            "{baud:<8} {:>10.0} B/s  {:>7.0} B/s  {m:>27.3} {lo:>7.3} {hi:>8.3}",
            capacity,
            m * capacity
        );
        println!(
            "         theory: {per_sample} bytes a sample frame = {:.1} samples/s at most ({:.1} measured); {:.0} % of the line is sample data",
            capacity / per_sample as f64,
            m * capacity / per_sample as f64,
            layout.size() as f64 / per_sample as f64 * 100.0
        );
    }
    let seconds = if full { 30 } else { 2 };
    let rates: Vec<f64> = (0..repeats).map(|_| virtual_time_rate(seconds)).collect();
    let (m, lo, hi) = median(rates);
    println!(
        "twin in virtual time: {m:.0} robot-seconds per wall second (lowest {lo:.0}, highest {hi:.0}; {seconds} s of running and tail moves)"
    );
    println!("SUMMARY readback_fraction_of_line={lowest_fraction:.3} target=0.9");
    println!("SUMMARY twin_robot_seconds_per_wall_second={m:.0}");
    if !full {
        println!("(small runs: a smoke test; `cargo bench --bench link` measures)");
    }
}
