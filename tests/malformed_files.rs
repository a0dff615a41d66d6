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
        // The same file given to rig run fails the same way, here with its
        // address space limited to 1 GiB (bash's ulimit -v, in KiB): no
        // input may need more, and none may abort.
        let limited = std::process::Command::new("bash")
            .args([
                "-c",
                "ulimit -v 1048576 && exec \"$0\" run \"$1\" --out /tmp/rig-malformed-never",
                env!("CARGO_BIN_EXE_rig"),
                &path,
            ])
            .current_dir(ROOT)
            .output()
            .unwrap();
        let run_err = String::from_utf8_lossy(&limited.stderr);
        assert_eq!(limited.status.code(), Some(2), "{file}: {run_err}");
        assert!(!run_err.contains("memory allocation"), "{file}: {run_err}");
    }
    // Files as big as rig reads, made of what costs the parser most: a
    // third of a million empty tables or arrays.
    let dir = std::env::temp_dir().join(format!("rig-malformed-big-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let room = rig_campaign::fixtures::MAX_FILE_BYTES as usize - 64;
    for (name, head, item) in [
        ("tables.toml", "name = \"x\"\nprotocol = [", "{},"),
        ("arrays.toml", "name = \"x\"\nseed = [", "[],"),
    ] {
        let body = format!("{head}{}]\n", item.repeat((room - head.len()) / item.len()));
        let path = dir.join(name);
        std::fs::write(&path, body).unwrap();
        let limited = std::process::Command::new("bash")
            .args([
                "-c",
                "ulimit -v 1048576 && exec \"$0\" check \"$1\"",
                env!("CARGO_BIN_EXE_rig"),
                path.to_str().unwrap(),
            ])
            .output()
            .unwrap();
        assert_eq!(limited.status.code(), Some(2), "{name}");
    }
    std::fs::remove_dir_all(dir).ok();
    // The most any of these runs held in memory (the peak resident set of
    // every child this test waited for).
    let peak_kib = nix::sys::resource::getrusage(nix::sys::resource::UsageWho::RUSAGE_CHILDREN)
        .unwrap()
        .max_rss();
    eprintln!("peak resident memory of rig over the corpus: {peak_kib} KiB");
    assert!(
        peak_kib < 100 * 1024,
        "rig's resident memory reached {peak_kib} KiB on a malformed file (limit 100 MiB)"
    );
}

#[test]
fn special_files_are_refused_without_being_read() {
    let dir = std::env::temp_dir().join(format!("rig-special-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let fifo = dir.join("pipe.toml");
    let made = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap();
    assert!(made.success());
    for (what, file) in [
        ("/dev/zero", "/dev/zero".to_string()),
        ("a FIFO", fifo.display().to_string()),
        ("a folder", dir.display().to_string()),
    ] {
        // As a campaign, and as a station a campaign names.
        let campaign = dir.join("c.toml");
        std::fs::write(
            &campaign,
            format!("name = \"c\"\nstation = {file:?}\n[[protocol]]\nkind = \"free-fall\"\n"),
        )
        .unwrap();
        for target in [file.clone(), campaign.display().to_string()] {
            let mut child = rig_command()
                .args(["check", &target])
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .unwrap();
            // A FIFO nobody writes would block a reader forever.
            let deadline = std::time::Instant::now() + std::time::Duration::from_secs(20);
            let status = loop {
                if let Some(status) = child.try_wait().unwrap() {
                    break status;
                }
                if std::time::Instant::now() > deadline {
                    let _ = child.kill();
                    panic!("{what}: rig check {target} hung");
                }
                std::thread::sleep(std::time::Duration::from_millis(10));
            };
            let mut stderr = String::new();
            std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut stderr).unwrap();
            assert_eq!(status.code(), Some(2), "{what}: {stderr}");
            assert!(stderr.contains("not a regular file"), "{what}: {stderr}");
        }
    }
    std::fs::remove_dir_all(dir).ok();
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
