//! `rig calibrate` end to end: a small run on the emulated station, then a
//! calibration of one unknown on that run's means, written as a robot file
//! that `rig` reads back; and its refusals, each naming what is wrong.

mod common;
use common::*;

const CAMPAIGN: &str = r#"
name = "cal-cli"
seed = 3
[[protocol]]
kind = "free-fall"
trials = 4
[[protocol]]
kind = "open-loop-battery"
leg_hz = [10]
trials = 4
ttest = false
"#;

/// The prior robot file with its motor path made absolute and only
/// `unknowns` left declared (none: no [[unknown]] at all).
fn robot_file(unknowns: &[&str]) -> String {
    let text = std::fs::read_to_string(format!("{ROOT}/fixtures/robots/taylroach-prior.toml"))
        .unwrap()
        .replace("../motors/", &format!("{ROOT}/fixtures/motors/"));
    let head = &text[..text.find("\n[[unknown]]").unwrap()];
    let mut out = head.to_string();
    for key in unknowns {
        out.push_str(&format!(
            "\n[[unknown]]\nkey = \"{key}\"\nbounds = [0.1, 0.6]\nwhy = \"test\"\n"
        ));
    }
    out
}

#[test]
fn calibrates_one_unknown_on_a_run_and_writes_a_robot_file_rig_reads() {
    let dir = scratch("calibrate");
    let campaign = dir.join("cal.toml");
    std::fs::write(&campaign, CAMPAIGN).unwrap();
    let runs = dir.join("runs");
    let (code, _, stderr) = rig(&[
        "run",
        campaign.to_str().unwrap(),
        "--out",
        runs.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{stderr}");
    let run = only_dir(&runs);
    let robot = dir.join("robot.toml");
    std::fs::write(&robot, robot_file(&["drivetrain.efficiency"])).unwrap();
    let fitted = dir.join("fitted.toml");
    let (code, stdout, stderr) = rig(&[
        "calibrate",
        run.to_str().unwrap(),
        "--robot",
        robot.to_str().unwrap(),
        "--trials",
        "4",
        "--out",
        fitted.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    assert!(stdout.contains("drivetrain.efficiency"), "{stdout}");
    assert!(
        stdout.contains("free_fall_mean") && stdout.contains("open_loop_mean@10"),
        "{stdout}"
    );
    let text = std::fs::read_to_string(&fitted).unwrap();
    assert!(text.contains("[calibration]"), "{text}");
    assert!(
        text.contains(&format!("run {}", run.display())),
        "the run is named as a source"
    );
    let efficiency: f64 = text
        .lines()
        .find_map(|l| l.strip_prefix("efficiency = "))
        .and_then(|v| v.split_whitespace().next()?.parse().ok())
        .unwrap();
    assert!(
        (0.1..=0.6).contains(&efficiency) && efficiency != 0.25,
        "fitted {efficiency}"
    );
    // The written file is a robot file rig reads.
    let (code, _, stderr) = rig(&["model", "freefall", "--robot", fitted.to_str().unwrap()]);
    assert_eq!(code, 0, "{stderr}");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn refusals_name_what_is_wrong() {
    let (code, _, stderr) = rig(&["calibrate"]);
    assert_eq!(code, 2);
    assert!(stderr.contains("nothing to calibrate on"), "{stderr}");
    let (code, _, stderr) = rig(&["calibrate", "fixtures"]);
    assert_eq!(code, 2);
    assert!(stderr.contains("fixtures: not a run directory"), "{stderr}");
    // A device that never ends is refused before it is read, not read until
    // memory runs out (the first calibrate read its files unbounded).
    let (code, _, stderr) = rig(&["calibrate", "--claims", "/dev/zero"]);
    assert_eq!(code, 2);
    assert!(
        stderr.contains("/dev/zero: cannot read: not a regular file"),
        "{stderr}"
    );
    let dir = scratch("calibrate-refusals");
    let robot = dir.join("known.toml");
    std::fs::write(&robot, robot_file(&[])).unwrap();
    let (code, _, stderr) = rig(&[
        "calibrate",
        "--claims",
        "fixtures/paper.toml",
        "--robot",
        robot.to_str().unwrap(),
    ]);
    assert_eq!(code, 2);
    assert!(stderr.contains("declares no [[unknown]]"), "{stderr}");
    let (code, _, stderr) = rig(&[
        "calibrate",
        "--claims",
        "fixtures/paper.toml",
        "--only",
        "table1-30",
    ]);
    assert_eq!(code, 2);
    assert!(
        stderr.contains("no calibration claim with id table1-30"),
        "{stderr}"
    );
    std::fs::remove_dir_all(dir).ok();
}
