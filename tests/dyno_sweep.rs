//! The dynamometer sweep end to end (issue 4): `rig run protocols/dyno-sweep.toml`
//! on the emulated bench recovers the twin's true motor curve; an alarm and a
//! controller that goes quiet stop the sweep with the data kept and a message
//! naming the point; and the sweep runs through a PTY against
//! `rig emulate dyno --pty`.

mod common;
use common::*;
use rig_campaign::record::Event;

use rig_campaign::load_motor;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

fn station_with_faults(dir: &Path, faults: &str) -> PathBuf {
    let path = dir.join("station.toml");
    std::fs::write(
        &path,
        format!(
            "name = \"faulty-bench\"\n[dynamometer]\nkind = \"emulated\"\nmotor = \"{ROOT}/fixtures/motors/didel-superslicks-7mm.toml\"\nfaults = {{ {faults} }}\n"
        ),
    )
    .unwrap();
    path
}

#[test]
fn fit_recovers_the_twins_true_curve_within_one_percent() {
    let out = scratch("dyno-fit");
    let (code, stdout, stderr) = rig(&[
        "run",
        "protocols/dyno-sweep.toml",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("fitted motor: plateau"), "{stdout}");
    let dir = only_dir(&out);
    let fitted = load_motor(&dir.join("tail-motor/fitted-motor.toml"))
        .expect("the fit is a valid motor file");
    let truth = load_motor(&Path::new(ROOT).join("fixtures/motors/didel-superslicks-7mm.toml"))
        .unwrap()
        .electrical
        .unwrap()
        .true_curve();
    // Through the DSP6001's fixed-length OD (4 torque digits: 0.001 N.mm on
    // this brake's range) the fit stays within 1 % of the twin's curve
    // (issue 15; measured: plateau 0.22 %, knee 0.66 %, no-load 0.10 %).
    let off = |a: f64, b: f64| (a - b).abs() / b;
    let c = fitted.curve;
    assert!(
        off(c.plateau_torque, truth.plateau_torque) < 0.01,
        "{c:?} vs {truth:?}"
    );
    assert!(
        off(c.knee_speed, truth.knee_speed) < 0.01,
        "{c:?} vs {truth:?}"
    );
    assert!(
        off(c.no_load_speed, truth.no_load_speed) < 0.01,
        "{c:?} vs {truth:?}"
    );
    // The Fig. 5 data is there for the report: 20 points with the fitted curve.
    let data = std::fs::read_to_string(dir.join("tail-motor/torque-speed.csv")).unwrap();
    assert_eq!(data.lines().count(), 21);
    // Every reading, with the ramp rate, in the readings file and the journal.
    let readings = std::fs::read_to_string(dir.join("tail-motor/dyno-readings.csv")).unwrap();
    assert_eq!(readings.lines().count(), 201);
    assert!(readings.lines().next().unwrap().contains("ramp_rate_rpm_s"));
    assert_eq!(journal(&dir).dyno_points("tail-motor").len(), 20);
    std::fs::remove_dir_all(out).ok();
}

#[test]
fn an_alarm_stops_the_sweep_keeps_the_readings_and_names_the_point() {
    let out = scratch("dyno-alarm");
    let station = station_with_faults(&out, "alarm_after_s = 12.0");
    let runs = out.join("runs");
    let (code, _, stderr) = rig(&[
        "run",
        "protocols/dyno-sweep.toml",
        "--station",
        station.to_str().unwrap(),
        "--out",
        runs.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 2, "{stderr}");
    // 12 s in is the 7th speed point (1.5 s settle + 0.45 s of readings each).
    assert!(
        stderr.contains("speed point 7 of 20 (2100 rpm)"),
        "{stderr}"
    );
    assert!(
        stderr.contains("alarm flagged") && stderr.contains("brake released"),
        "{stderr}"
    );
    let dir = only_dir(&runs);
    let readings = std::fs::read_to_string(dir.join("tail-motor/dyno-readings.csv")).unwrap();
    let rows = readings.lines().count() - 1;
    assert!(
        (60..70).contains(&rows),
        "the readings before the alarm are kept: {rows}"
    );
    assert!(
        journal(&dir)
            .events()
            .any(|e| matches!(e, Event::ProtocolFailed(_)))
    );
    std::fs::remove_dir_all(out).ok();
}

#[test]
fn a_controller_that_stops_answering_times_out_naming_the_command() {
    let out = scratch("dyno-silent");
    let station = station_with_faults(&out, "silent_after_s = 5.0");
    let runs = out.join("runs");
    let (code, _, stderr) = rig(&[
        "run",
        "protocols/dyno-sweep.toml",
        "--station",
        station.to_str().unwrap(),
        "--out",
        runs.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 2, "{stderr}");
    assert!(
        stderr.contains("OD got no answer after 3 tries of 1000 ms each"),
        "{stderr}"
    );
    assert!(stderr.contains("speed point 3 of 20"), "{stderr}");
    std::fs::remove_dir_all(out).ok();
}

#[test]
fn the_sweep_runs_through_a_pty_against_the_emulated_dyno() {
    let out = scratch("dyno-pty");
    let mut child = Command::new(env!("CARGO_BIN_EXE_rig"))
        .args(["emulate", "dyno", "--pty", "--seed", "3"])
        .current_dir(ROOT)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut path = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut path)
        .unwrap();
    let path = path.trim();
    let station = out.join("bench.toml");
    std::fs::write(
        &station,
        format!("name = \"pty-bench\"\n[dynamometer]\nkind = \"serial\"\nport = \"{path}\"\nbaud = 19200\n"),
    )
    .unwrap();
    // A short sweep: real time runs at the wall clock.
    let campaign = out.join("short.toml");
    std::fs::write(
        &campaign,
        "name = \"short-sweep\"\n[[protocol]]\nkind = \"dyno-sweep\"\nname = \"tail-motor\"\ntorque_unit = \"N.mm\"\n\
         speed_points_rpm = [500, 1500, 2500]\ntorque_points = [0.6, 0.4, 0.2]\nsettle_s = 0.6\n\
         readings_per_point = 3\nreading_interval_s = 0.02\nramp_rate_rpm_s = 10000\n",
    )
    .unwrap();
    let runs = out.join("runs");
    let (code, stdout, stderr) = rig(&[
        "run",
        campaign.to_str().unwrap(),
        "--station",
        station.to_str().unwrap(),
        "--out",
        runs.to_str().unwrap(),
        "--quiet",
    ]);
    let _ = child.kill();
    let _ = child.wait();
    assert_eq!(code, 0, "{stderr}");
    assert!(
        !stderr.contains("virtual time"),
        "a serial station runs on the wall clock: {stderr}"
    );
    assert!(stdout.contains("18 readings at 6 points"), "{stdout}");
    let dir = only_dir(&runs);
    let fitted = load_motor(&dir.join("tail-motor/fitted-motor.toml")).unwrap();
    assert!(
        journal(&dir).sweeps_done()[0]
            .device
            .as_deref()
            .is_some_and(|d| d.contains("DSP6001 twin")),
        "the device identifies itself in the journal"
    );
    let truth = load_motor(&Path::new(ROOT).join("fixtures/motors/didel-superslicks-7mm.toml"))
        .unwrap()
        .curve;
    let off = (fitted.curve.plateau_torque - truth.plateau_torque).abs() / truth.plateau_torque;
    assert!(
        off < 0.05,
        "a short sweep still finds the plateau: {:?}",
        fitted.curve
    );
    std::fs::remove_dir_all(out).ok();
}
