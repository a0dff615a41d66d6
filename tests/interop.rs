//! Interop with the clients labs already use (issue 15), not written for rig:
//! Digi's own digi-xbee library drives `rig emulate robot --pty` in API modes
//! 1 and 2 (`scripts/interop/digi_robot.py`), and a plain pyserial client
//! reads the dynamometer twin's fixed-length `OD` by position
//! (`scripts/interop/dyno_od.py`).
//!
//! The clients live in the virtual environment `scripts/interop/setup.sh`
//! makes (`target/interop-venv`, or `RIG_INTEROP_PYTHON`). Without it the
//! tests say they were skipped and why; `.ci/run` installs it and sets
//! `RIG_REQUIRE_INTEROP=1`, under which a missing client fails the test. Each
//! client's output is kept in `target/interop/NAME.log` and printed, so the
//! CI log shows the device information Digi's library read.

mod common;

use common::emulator::{Emulator, emulate};
use common::{ROOT, python_or_skip};
use std::path::PathBuf;
use std::process::Command;
use std::time::{Duration, Instant};

/// Longest a client may take: the slowest passes in about 5 s, and every
/// wait inside it has its own timeout; this only stops a hung one.
const CLIENT_LIMIT: Duration = Duration::from_secs(120);

/// Runs `python SCRIPT ARGS…` against the twin `_emulator` serves, keeps and
/// prints its output, and fails with that output if the client failed.
fn run_client(python: &PathBuf, name: &str, script: &str, args: &[&str], _emulator: &Emulator) {
    let log_dir = PathBuf::from(ROOT).join("target/interop");
    std::fs::create_dir_all(&log_dir).expect("target/interop can be made");
    let log_path = log_dir.join(format!("{name}.log"));
    let log = std::fs::File::create(&log_path).expect("the log can be made");
    let mut child = Command::new(python)
        .arg(script)
        .args(args)
        .current_dir(ROOT)
        .stdout(log.try_clone().expect("log handle"))
        .stderr(log)
        .spawn()
        .expect("the client starts");
    let started = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().expect("the client can be waited on") {
            break Some(status);
        }
        if started.elapsed() > CLIENT_LIMIT {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let output = std::fs::read_to_string(&log_path).unwrap_or_default();
    println!(
        "--- {name} ({:.1} s) ---\n{output}",
        started.elapsed().as_secs_f64()
    );
    match status {
        Some(status) => assert!(status.success(), "{name} failed ({status}):\n{output}"),
        None => panic!("{name} did not finish within {CLIENT_LIMIT:?}:\n{output}"),
    }
}

/// Digi's library against the robot twin in `mode`, whose radios are
/// called `host_node_id` and `robot_node_id` (`None`: rig's defaults).
fn digi_xbee_in_api_mode(mode: &str, node_ids: Option<(&str, &str)>) {
    let name = format!("digi-xbee-api-mode-{mode}");
    let Some(python) = python_or_skip(&name, "digi.xbee, serial") else {
        return;
    };
    let mut options = vec!["--api-mode", mode, "--pace"];
    if let Some((host, robot)) = node_ids {
        options.extend(["--host-node-id", host, "--node-id", robot]);
    }
    let twin = emulate("robot", &options);
    let mut args = vec![twin.path.as_str(), mode];
    if let Some((host, robot)) = node_ids {
        args.extend([host, robot]);
    }
    run_client(
        &python,
        &name,
        "scripts/interop/digi_robot.py",
        &args,
        &twin,
    );
}

#[test]
fn digi_xbee_opens_the_robot_twin_and_reads_back_telemetry_in_api_mode_1() {
    digi_xbee_in_api_mode("1", None);
}

#[test]
fn digi_xbee_opens_the_robot_twin_and_reads_back_telemetry_in_api_mode_2() {
    // Named by the emulator's options, which the library must read back.
    digi_xbee_in_api_mode("2", Some(("LAB BENCH 2", "ROACH-2")));
}

#[test]
fn pyserial_reads_the_dyno_twins_od_at_fixed_positions() {
    let name = "pyserial-dyno-od";
    let Some(python) = python_or_skip(name, "digi.xbee, serial") else {
        return;
    };
    let twin = emulate("dyno", &[]);
    run_client(
        &python,
        name,
        "scripts/interop/dyno_od.py",
        &[&twin.path],
        &twin,
    );
}
