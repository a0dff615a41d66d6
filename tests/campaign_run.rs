//! `rig run` end to end (issue 5): the paper campaign on the emulated
//! station gives results of the paper's size; a run killed mid-battery and
//! resumed loses and repeats nothing and ends equal to an uninterrupted run;
//! Ctrl-C mid-trial stops the robot first.

mod common;
use common::*;

use rig_campaign::record::{Event, Journal, TrialDone};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Mean result of a protocol's trials matching `keep`.
fn mean(journal: &Journal, protocol: &str, keep: impl Fn(&TrialDone) -> bool) -> (f64, usize) {
    let v: Vec<f64> = journal
        .trials()
        .into_iter()
        .filter(|e| e.protocol == protocol && keep(e))
        .map(|e| e.result.unwrap())
        .collect();
    (v.iter().sum::<f64>() / v.len() as f64, v.len())
}

#[test]
fn the_paper_campaign_gives_results_of_the_papers_size() {
    let out = scratch("paper");
    let run = rig_command()
        .args([
            "run",
            "protocols/paper.toml",
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(0), "{stderr}");
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(stdout.contains("run directory: "), "{stdout}");
    let dir = only_dir(&out);
    let events = journal(&dir);
    let at = |hz: f64| mean(&events, "open-loop", |e| e.leg_hz == Some(hz));
    let (standing, n) = at(0.0);
    assert_eq!(n, 10);
    let (slow, _) = at(3.3);
    let (ten, _) = at(10.0);
    let (fastest, _) = at(13.3);
    // Rising from about 300 °/s standing to about 400 °/s at 10 Hz, then level.
    assert!((250.0..=350.0).contains(&standing), "0 Hz: {standing}");
    assert!(slow > standing && ten > slow, "{standing} {slow} {ten}");
    assert!((350.0..=460.0).contains(&ten), "10 Hz: {ten}");
    assert!(
        (fastest - ten).abs() / ten < 0.05,
        "levels off: {ten} vs {fastest}"
    );
    // Closed loop: a few degrees at 30° and 60°, worse at 90°, where the
    // tail's range runs short. (Whether a battery of ten has a trial whose
    // tail hits the stop is chance at the paper's 1 in 10: the stability
    // sweep pools twenty batteries for that.)
    let rms = |deg: f64| {
        let v: Vec<f64> = events
            .trials()
            .into_iter()
            .filter(|e| e.protocol == "closed-loop" && e.command_deg == Some(deg))
            .map(|e| e.result.unwrap())
            .collect();
        assert_eq!(v.len(), 10);
        (v.iter().map(|x| x * x).sum::<f64>() / 10.0).sqrt()
    };
    let (r30, r60, r90) = (rms(30.0), rms(60.0), rms(90.0));
    assert!(r30 < 6.0 && r60 < 6.0, "RMS {r30} at 30°, {r60} at 60°");
    assert!(r90 > r30.max(r60), "RMS {r90} at 90°");
    // Every trial has its telemetry with units in the header, and a row.
    let trial = std::fs::read_to_string(dir.join("open-loop/trial-0000.csv")).unwrap();
    assert!(trial.lines().next().unwrap().contains(",gyro_z_deg_s,"));
    let results = std::fs::read_to_string(dir.join("results.csv")).unwrap();
    // Slope bisections, free fall, open loop, closed loop, turn paths, steps,
    // the flat-out turn paths.
    assert_eq!(results.lines().count(), 1 + 24 + 10 + 80 + 30 + 30 + 10 + 5);
    // Each turn-path trial keeps its track in the documented format.
    let track = std::fs::read_to_string(dir.join("turn-path/trial-0000-track.csv")).unwrap();
    assert!(track.starts_with("time_s,x_m,y_m,heading_deg,sync\n"));
    // Provenance: version, seed, station, the devices' identities.
    let Event::RunStarted(start) = &events.entries[0].event else {
        panic!("the journal opens with run_started");
    };
    assert_eq!(start.seed, 2013);
    assert!(!start.rig_version.is_empty() && start.station == "emulated");
    assert!(
        events
            .events()
            .any(|e| matches!(e, Event::Device(d) if d.id.contains("TAYLRoACH")))
    );
    std::fs::remove_dir_all(out).ok();
}

const BATTERY: &str = "name = \"kill-test\"\nseed = 9\n[[protocol]]\nkind = \"open-loop-battery\"\nname = \"open-loop\"\nleg_hz = [0, 5, 10, 13.3]\ntrials = 10\n";

#[test]
fn a_killed_run_resumes_without_losing_or_repeating_a_trial() {
    let out = scratch("kill");
    let campaign = out.join("battery.toml");
    std::fs::write(&campaign, BATTERY).unwrap();
    let runs = out.join("runs");
    let mut child = rig_command()
        .args([
            "run",
            campaign.to_str().unwrap(),
            "--out",
            runs.to_str().unwrap(),
            "--quiet",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Kill it (SIGKILL) once a few trials are in the journal.
    let deadline = Instant::now() + Duration::from_secs(60);
    let dir = loop {
        assert!(Instant::now() < deadline, "the run never got going");
        if let Ok(mut entries) = std::fs::read_dir(&runs)
            && let Some(Ok(entry)) = entries.next()
            && trial_indices(&entry.path()).len() >= 5
        {
            break entry.path();
        }
        std::thread::sleep(Duration::from_millis(1));
    };
    child.kill().unwrap();
    child.wait().unwrap();
    let before = trial_indices(&dir);
    assert!(
        before.len() < 40,
        "killed mid-battery: {} trials done",
        before.len()
    );

    let resumed = rig_command()
        .args(["run", "--resume", dir.to_str().unwrap(), "--quiet"])
        .output()
        .unwrap();
    assert_eq!(
        resumed.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&resumed.stderr)
    );
    let after = trial_indices(&dir);
    assert_eq!(
        after,
        (0..40).collect::<Vec<usize>>(),
        "every trial once, none twice"
    );

    let whole = out.join("whole");
    let uninterrupted = rig_command()
        .args([
            "run",
            campaign.to_str().unwrap(),
            "--out",
            whole.to_str().unwrap(),
            "--quiet",
        ])
        .output()
        .unwrap();
    assert_eq!(uninterrupted.status.code(), Some(0));
    let a = std::fs::read_to_string(dir.join("results.csv")).unwrap();
    let b = std::fs::read_to_string(only_dir(&whole).join("results.csv")).unwrap();
    assert_eq!(a, b, "resumed results equal an uninterrupted run's");
    std::fs::remove_dir_all(out).ok();
}

/// Wait (up to a minute) until the run under `runs` has a journal that
/// `ready` accepts, `after` longer, then send the child SIGINT and collect it.
fn interrupt_when(
    child: std::process::Child,
    runs: &std::path::Path,
    after: Duration,
    ready: impl Fn(&Journal) -> bool,
) -> std::process::Output {
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        assert!(Instant::now() < deadline, "the run never got that far");
        if let Ok(mut entries) = std::fs::read_dir(runs)
            && let Some(Ok(entry)) = entries.next()
            && ready(&journal(&entry.path()))
        {
            break;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    std::thread::sleep(after);
    let sent = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    child.wait_with_output().unwrap()
}

#[test]
fn ctrl_c_mid_trial_stops_the_robot_first() {
    let out = scratch("sigint");
    let station = out.join("station.toml");
    std::fs::write(
        &station,
        format!("name = \"wall\"\nclock = \"wall\"\n[robot]\nkind = \"emulated\"\nrobot = \"{ROOT}/fixtures/robots/taylroach.toml\"\n"),
    )
    .unwrap();
    let campaign = out.join("turn.toml");
    std::fs::write(&campaign, "name = \"turn\"\n[[protocol]]\nkind = \"closed-loop-battery\"\ncommands_deg = [30]\ntrials = 1\nrun_s = 3.0\n").unwrap();
    let runs = out.join("runs");
    let child = rig_command()
        .args([
            "run",
            campaign.to_str().unwrap(),
            "--station",
            station.to_str().unwrap(),
            "--out",
            runs.to_str().unwrap(),
            "--quiet",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Once the robot is running its trial (the tail is parked in 0.8 s,
    // then the legs run for 3 s), interrupt.
    let output = interrupt_when(child, &runs, Duration::from_millis(1500), |j| {
        j.events().any(|e| matches!(e, Event::Device(_)))
    });
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("interrupted during turn")
            || stderr.contains("interrupted during closed-loop"),
        "{stderr}"
    );
    assert!(
        stderr.contains("sent stop to robot 0x2052; its motors are off"),
        "{stderr}"
    );
    assert!(stderr.contains("rig run --resume"), "{stderr}");
    let dir = only_dir(&runs);
    let events = journal(&dir);
    let stop = events
        .events()
        .find_map(|e| match e {
            Event::Interrupted(i) => Some(i),
            _ => None,
        })
        .expect("the journal says so");
    assert_eq!(stop.robot_stopped, Some(true));
    assert_eq!(stop.motors_off, Some(true));
    // The report of an interrupted run says so first.
    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    let opening: String = report.lines().take(3).collect::<Vec<_>>().join("\n");
    assert!(
        opening.contains("This run was INTERRUPTED and is incomplete"),
        "{opening}"
    );
    std::fs::remove_dir_all(out).ok();
}

/// Ctrl-C while a battery's trials run in parallel (virtual time, two
/// jobs): the run stops within the battery, journals the interruption and
/// keeps the trials already journaled, rather than finishing the battery
/// first (the runtime's one thread is busy taking the trials in order, so
/// the signal must not need it).
#[test]
fn ctrl_c_stops_trials_running_in_parallel() {
    let out = scratch("sigint-parallel");
    let campaign = out.join("many.toml");
    std::fs::write(
        &campaign,
        "name = \"many\"\n[[protocol]]\nkind = \"open-loop-battery\"\nname = \"many\"\nleg_hz = [10, 11, 12, 13]\ntrials = 1000\n",
    )
    .unwrap();
    let runs = out.join("runs");
    let child = rig_command()
        .args([
            "run",
            campaign.to_str().unwrap(),
            "--jobs",
            "2",
            "--out",
            runs.to_str().unwrap(),
            "--quiet",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Once the first trials are journaled, interrupt.
    let output = interrupt_when(child, &runs, Duration::ZERO, |j| j.trials().len() >= 3);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("interrupted during many"), "{stderr}");
    let events = journal(&only_dir(&runs));
    let done = events.trials().len();
    assert!(
        done < 4000,
        "the battery ran to its end ({done} trials) before the interruption"
    );
    assert!(
        events.events().any(|e| matches!(e, Event::Interrupted(_))),
        "the journal says so"
    );
    std::fs::remove_dir_all(out).ok();
}
