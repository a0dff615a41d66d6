//! Malformed campaign and station files (issue 5): each in
//! `tests/malformed/` gives one clear line naming the file, line and column,
//! exit code 2, and no panic; `expected.json` holds what each message must
//! say. A station naming a port that does not exist fails the same way when
//! the run opens it.

mod common;
use common::*;

use std::collections::BTreeMap;

#[test]
fn every_malformed_file_gets_one_located_line_and_exit_2() {
    let expected: BTreeMap<String, String> = serde_json::from_str(
        &std::fs::read_to_string(format!("{ROOT}/tests/malformed/expected.json")).unwrap(),
    )
    .unwrap();
    assert!(expected.len() >= 20, "{} files", expected.len());
    for (file, needle) in &expected {
        let path = format!("tests/malformed/{file}");
        let (code, stdout, stderr) = rig(&["check", &path]);
        let line = stderr.trim_end();
        assert_eq!(code, 2, "{file}: {stderr}");
        assert!(stdout.is_empty(), "{file}: {stdout}");
        assert_eq!(line.lines().count(), 1, "{file}: one line: {stderr}");
        assert!(!stderr.contains("panicked"), "{file}: {stderr}");
        assert!(
            line.contains(needle.as_str()),
            "{file}: wanted {needle:?} in {line}"
        );
        // file:line:column, unless the file itself could not be read.
        let located = regex_like_location(line);
        assert!(
            located || line.contains("cannot read"),
            "{file}: no location in {line}"
        );
        // The same file given to rig run fails the same way.
        let (run_code, _, run_err) = rig(&["run", &path, "--out", "/tmp/rig-malformed-never"]);
        assert_eq!(run_code, 2, "{file}: {run_err}");
    }
}

/// Whether the line holds `something.toml:<line>:<column>:`.
fn regex_like_location(line: &str) -> bool {
    line.split(".toml:").skip(1).any(|rest| {
        let mut parts = rest.splitn(3, ':');
        let (l, c) = (parts.next().unwrap_or(""), parts.next().unwrap_or(""));
        !l.is_empty()
            && l.chars().all(|ch| ch.is_ascii_digit())
            && !c.is_empty()
            && c.chars().all(|ch| ch.is_ascii_digit())
    })
}

#[test]
fn a_port_that_does_not_exist_is_named_with_a_hint() {
    let dir = std::env::temp_dir().join(format!("rig-noport-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let station = dir.join("station.toml");
    std::fs::write(
        &station,
        format!("name = \"lab\"\n[robot]\nkind = \"serial\"\nport = \"/dev/rig-no-such-radio\"\nrobot = \"{ROOT}/fixtures/robots/taylroach.toml\"\n"),
    )
    .unwrap();
    let (code, _, stderr) = rig(&[
        "run",
        "tests/malformed/../../protocols/paper.toml",
        "--station",
        station.to_str().unwrap(),
        "--out",
        dir.join("runs").to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{stderr}");
    assert!(
        stderr.contains("dynamometer"),
        "the paper campaign needs a dynamometer the station lacks: {stderr}"
    );
    let campaign = dir.join("turns.toml");
    std::fs::write(
        &campaign,
        "name = \"turns\"\n[[protocol]]\nkind = \"free-fall\"\ntrials = 2\n",
    )
    .unwrap();
    let (code, _, stderr) = rig(&[
        "run",
        campaign.to_str().unwrap(),
        "--station",
        station.to_str().unwrap(),
        "--out",
        dir.join("runs").to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{stderr}");
    assert!(
        stderr.contains("serial port /dev/rig-no-such-radio: no such device"),
        "{stderr}"
    );
    assert!(stderr.contains("plugged in"), "{stderr}");
    assert!(
        stderr.contains("the robot's radio"),
        "names the device: {stderr}"
    );
    assert!(!stderr.contains("panicked"));
    std::fs::remove_dir_all(dir).ok();
}
