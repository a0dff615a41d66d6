//! A campaign on a link that loses frames (issue 14): a trial whose link
//! fails is stopped, journaled as a failed attempt and run again, and counted
//! once; when the station's attempts are spent the run stops, saying why,
//! with the robot stopped. A run over a PTY to a faulty emulator is captured
//! and replayed to the same journal, and committed captures
//! (`tests/captures/`) replay to theirs.

mod common;
use common::emulator::emulator;
use common::*;

use rig_campaign::record::Event;
use std::path::{Path, PathBuf};

const LOSSY: &str = "tests/campaigns/lossy/campaign.toml";

#[test]
fn a_retried_trial_is_journaled_once() {
    let out = scratch("lossy-retry");
    let (code, stdout, stderr) = rig(&["run", LOSSY, "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    let dir = only_dir(&out);
    let j = journal(&dir);
    let failed: Vec<_> = j
        .events()
        .filter_map(|e| match e {
            Event::TrialAttemptFailed(f) => Some(f.clone()),
            _ => None,
        })
        .collect();
    assert!(
        !failed.is_empty(),
        "this station's link (35 % of frames lost) fails some attempt at seed 3"
    );
    assert_eq!(
        trial_indices(&dir),
        vec![0, 1, 2, 3],
        "each trial done once"
    );
    for f in &failed {
        assert!(f.robot_stopped, "{f:?}");
        assert!(f.attempt < f.attempts);
        assert_eq!(f.retry_after_s, Some(0.5 * 2f64.powi(f.attempt as i32 - 1)));
        assert!(
            f.error.contains("not confirmed") || f.error.contains("misses"),
            "{f:?}"
        );
        // The attempt's failure comes before the trial's one result.
        let failed_at = j
            .events()
            .position(|e| matches!(e, Event::TrialAttemptFailed(g) if g == f))
            .unwrap();
        let done_at = j
            .events()
            .position(|e| matches!(e, Event::TrialDone(t) if t.trial == f.trial))
            .unwrap();
        assert!(failed_at < done_at);
    }
    let csv = std::fs::read_to_string(dir.join("results.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 4, "one row per trial:\n{csv}");
    assert!(stdout.contains("retried"), "the summary says so:\n{stdout}");
}

#[test]
fn a_trial_that_spends_its_attempts_stops_the_run_saying_why() {
    let out = scratch("lossy-spent");
    let station = out.join("station.toml");
    let text = std::fs::read_to_string("tests/campaigns/lossy/station.toml")
        .unwrap()
        .replace(
            "../../../fixtures",
            &format!("{}/fixtures", env!("CARGO_MANIFEST_DIR")),
        )
        .replace("trial_attempts = 8", "trial_attempts = 2")
        // Every attempt's twin resets itself mid-recording, so its
        // read-back always misses samples.
        .replace("drop_frames = 0.35", "reset_after_s = 1.0");
    std::fs::write(&station, text).unwrap();
    let (code, stdout, stderr) = rig(&[
        "run",
        LOSSY,
        "--station",
        station.to_str().unwrap(),
        "--out",
        out.join("runs").to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{stdout}\n{stderr}");
    assert!(
        stderr.contains("attempt 2 of 2; the robot is stopped"),
        "{stderr}"
    );
    let dir = only_dir(&out.join("runs"));
    let attempts: Vec<u32> = journal(&dir)
        .events()
        .filter_map(|e| match e {
            Event::TrialAttemptFailed(f) => Some(f.attempt),
            _ => None,
        })
        .collect();
    assert_eq!(attempts, vec![1, 2]);
}

/// A serial station in `dir` for the robot on `port`, in `api_mode`.
fn serial_station(dir: &Path, port: &str, api_mode: u8) -> PathBuf {
    let path = dir.join("station.toml");
    std::fs::write(
        &path,
        format!(
            "name = \"pty\"\n\n[robot]\nkind = \"serial\"\nport = \"{port}\"\nbaud = 57600\napi_mode = {api_mode}\nrobot = \"{ROOT}/fixtures/robots/taylroach.toml\"\nlayout = \"taylroach-v1\"\n"
        ),
    )
    .unwrap();
    path
}

/// Replay `capture` against the run `dir`; exit code and output.
fn replay(capture: &Path, dir: &Path, out: &Path) -> (i32, String, String) {
    rig(&[
        "replay",
        capture.to_str().unwrap(),
        "--run",
        dir.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ])
}

#[test]
fn a_replayed_capture_gives_the_captured_runs_journal() {
    // A run over a real PTY to a separate emulator that drops and garbles
    // frames, captured; then the capture played back without the emulator.
    let out = scratch("capture-replay");
    let emu = emulator(&["--api-mode", "2", "--drop", "0.03", "--corrupt", "0.002"]);
    let station = serial_station(&out, &emu.path, 2);
    let capture = out.join("link.jsonl");
    let (code, stdout, stderr) = rig(&[
        "run",
        "tests/campaigns/capture/campaign.toml",
        "--station",
        station.to_str().unwrap(),
        "--capture",
        capture.to_str().unwrap(),
        "--out",
        out.join("runs").to_str().unwrap(),
        "-q",
    ]);
    drop(emu);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    let dir = only_dir(&out.join("runs"));
    let (code, stdout, stderr) = replay(&capture, &dir, &out.join("replays"));
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    assert!(
        stdout.starts_with("replay matches the captured run's journal"),
        "{stdout}"
    );

    // A capture the host does not follow is caught: change one byte the host
    // sent (a TX request's frame id).
    let text = std::fs::read_to_string(&capture).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let at = lines.iter().position(|l| l.contains("\"h2d\"")).unwrap();
    let mut record: serde_json::Value = serde_json::from_str(&lines[at]).unwrap();
    let hex = record["x"].as_str().unwrap().to_string();
    let flipped = if &hex[8..10] == "00" { "01" } else { "00" };
    record["x"] = format!("{}{flipped}{}", &hex[..8], &hex[10..]).into();
    lines[at] = record.to_string();
    let edited = out.join("edited.jsonl");
    std::fs::write(&edited, lines.join("\n") + "\n").unwrap();
    let (code, stdout, stderr) = replay(&edited, &dir, &out.join("replays-edited"));
    assert_eq!(code, 1, "{stdout}\n{stderr}");
    assert!(stdout.contains("replay differs"), "{stdout}");
    assert!(
        stderr.contains("replay diverged at host byte 4"),
        "{stderr}"
    );
}

#[test]
fn committed_captures_of_faulty_links_replay_to_their_journals() {
    let root = Path::new(ROOT).join("tests/captures");
    let mut seen = 0;
    for entry in std::fs::read_dir(&root).unwrap() {
        let case = entry.unwrap().path();
        if !case.is_dir() {
            continue;
        }
        seen += 1;
        let out = scratch(&format!(
            "committed-capture-{}",
            case.file_name().unwrap().to_string_lossy()
        ));
        let (code, stdout, stderr) = replay(&case.join("link.jsonl"), &case.join("run"), &out);
        assert_eq!(code, 0, "{}: {stdout}\n{stderr}", case.display());
    }
    assert!(seen > 0, "no capture under {}", root.display());
}
