//! The run record end to end (issue 12), on a small campaign with every
//! protocol kind (`tests/campaigns/every-kind.toml`): a run killed at every
//! journal event boundary (and torn mid-line at some) resumes to files
//! byte-identical to the uninterrupted run's, also through the daemon; a run
//! directory copied elsewhere reports and resumes from any folder; a second
//! writer is refused and a dead one's lock taken over; damage is refused
//! naming its line; a lost data file is rebuilt from the journal or refused;
//! an edited campaign is refused; a closed stdout ends quietly; and the
//! reports of unfinished runs say so first.

mod common;
use common::daemon::*;
use common::*;

use rig_campaign::record::Event;
use rig_campaign::record::lock::RunLock;
use rig_campaign::store::CRASH_AFTER_EVENTS;
use serde_json::json;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::Duration;

const CAMPAIGN: &str = "tests/campaigns/every-kind.toml";

/// Run the small campaign to its end into `out`; its run directory.
fn whole_run(out: &Path) -> PathBuf {
    let (code, _, stderr) = rig(&["run", CAMPAIGN, "--out", out.to_str().unwrap(), "-q"]);
    assert_eq!(code, 0, "{stderr}");
    only_dir(out)
}

/// Run the small campaign into `out`, dying after `after` journal events
/// (or, with `torn`, half-way through the next); its run directory.
fn crashed_run(out: &Path, after: usize, torn: bool) -> PathBuf {
    let spec = if torn {
        format!("{after}:torn")
    } else {
        after.to_string()
    };
    let status = rig_command()
        .args(["run", CAMPAIGN, "--out", out.to_str().unwrap(), "-q"])
        .env(CRASH_AFTER_EVENTS, spec)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .unwrap();
    assert!(!status.success(), "the run was to die after {after} events");
    only_dir(out)
}

fn resume(dir: &Path) -> (i32, String, String) {
    rig(&["run", "--resume", dir.to_str().unwrap(), "-q"])
}

/// Every data file of a run a resume must reproduce: results.csv, each
/// trial's telemetry, each sweep's readings (relative paths).
fn data_files(dir: &Path) -> Vec<String> {
    let mut files = vec!["results.csv".to_string()];
    for entry in std::fs::read_dir(dir).unwrap() {
        let sub = entry.unwrap().path();
        if !sub.is_dir() {
            continue;
        }
        for f in std::fs::read_dir(&sub).unwrap() {
            let name = f.unwrap().file_name().into_string().unwrap();
            if name.starts_with("trial-") || name == "dyno-readings.csv" {
                let folder = sub.file_name().unwrap().to_str().unwrap();
                files.push(format!("{folder}/{name}"));
            }
        }
    }
    files.sort();
    files
}

/// The data files of `dir` that differ from `whole`'s.
fn differences(whole: &Path, dir: &Path) -> Vec<String> {
    data_files(whole)
        .into_iter()
        .filter(|f| std::fs::read(whole.join(f)).ok() != std::fs::read(dir.join(f)).ok())
        .collect()
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        let target = to.join(entry.file_name());
        if entry.file_type().unwrap().is_dir() {
            copy_dir(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), target).unwrap();
        }
    }
}

fn first_lines(path: &Path, n: usize) -> String {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .take(n)
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn a_crash_at_every_journal_event_resumes_to_the_uninterrupted_run() {
    let out = scratch("record-every-kill");
    let whole = whole_run(&out.join("whole"));
    let events = journal(&whole).entries.len();
    assert!(events > 30, "{events} events");
    let mut differing = Vec::new();
    // After the last event there is nothing left to resume.
    for after in 1..events {
        for torn in [false, true] {
            // Tearing every line would double the test's time; every fifth
            // boundary covers each protocol kind.
            if torn && after % 5 != 0 {
                continue;
            }
            let tag = format!("{after}{}", if torn { "-torn" } else { "" });
            let dir = crashed_run(&out.join(&tag), after, torn);
            let (code, _, stderr) = resume(&dir);
            assert_eq!(code, 0, "resume after {tag}: {stderr}");
            let resumed = journal(&dir);
            // The dead process's lock was recognised as stale and taken over.
            assert!(
                resumed
                    .events()
                    .any(|e| matches!(e, Event::StaleLockTakenOver(_))),
                "after {tag}: no stale lock taken over"
            );
            if torn {
                let set_aside = resumed.events().find_map(|e| match e {
                    Event::TornLineSetAside(t) => Some(t.clone()),
                    _ => None,
                });
                let t = set_aside.unwrap_or_else(|| panic!("after {tag}: torn line not noted"));
                assert_eq!(t.line as usize, after + 1);
                assert!(dir.join(&t.file).is_file());
            }
            for f in differences(&whole, &dir) {
                differing.push(format!("{tag}: {f}"));
            }
            assert!(
                !dir.read_dir().unwrap().any(|e| e
                    .unwrap()
                    .path()
                    .extension()
                    .is_some_and(|x| x == "partial")),
                "after {tag}: a .partial file survived"
            );
            std::fs::remove_dir_all(out.join(&tag)).ok();
        }
    }
    assert!(
        differing.is_empty(),
        "resumed files differ from the uninterrupted run's: {differing:?}"
    );
    std::fs::remove_dir_all(out).ok();
}

#[test]
fn a_daemon_killed_at_three_points_resumes_each_to_the_uninterrupted_run() {
    let out = scratch("record-daemon-kill");
    let whole = whole_run(&out.join("whole"));
    let campaign = Path::new(ROOT).join(CAMPAIGN);
    let allow = campaign.parent().unwrap().to_str().unwrap().to_string();
    // In the sweep, in the slope bisections, in a battery.
    for after in [4, 12, 27] {
        let runs = out.join(format!("runs-{after}"));
        let mut first = daemon_with_env(
            &runs,
            &["--allow", &allow],
            &[(CRASH_AFTER_EVENTS, &after.to_string())],
        );
        let (status, job) = post(
            &format!("{}/campaigns", first.url),
            json!({"campaign": campaign}),
        );
        assert_eq!(status, 201, "{job}");
        let id = job["id"].as_str().unwrap().to_string();
        let died = first.child.wait().unwrap();
        assert!(
            !died.success(),
            "the daemon was to die after {after} events"
        );
        let second = daemon(&runs, &["--allow", &allow]);
        let mut last = serde_json::Value::Null;
        wait_for("the resumed job", Duration::from_secs(120), || {
            last = get(&format!("{}/campaigns/{id}", second.url)).1;
            assert_ne!(last["state"], "failed", "{last}");
            last["state"] == "finished"
        });
        let dir = PathBuf::from(last["run_dir"].as_str().unwrap());
        assert!(
            journal(&dir)
                .events()
                .any(|e| matches!(e, Event::RunResumed(_))),
            "after {after}: the daemon resumed the run it had"
        );
        assert_eq!(
            differences(&whole, &dir),
            Vec::<String>::new(),
            "after {after}"
        );
    }
    std::fs::remove_dir_all(out).ok();
}

#[test]
fn a_copied_run_directory_reports_and_resumes_from_another_folder() {
    let out = scratch("record-copied");
    let whole = whole_run(&out.join("whole"));
    let elsewhere = out.join("elsewhere");
    std::fs::create_dir_all(&elsewhere).unwrap();
    // Reported in place and as a copy, from a folder with no fixtures.
    let copy = out.join("copy-of-whole");
    copy_dir(&whole, &copy);
    let report_from = |dir: &Path| {
        let r = rig_command()
            .args(["report", dir.to_str().unwrap()])
            .current_dir(&elsewhere)
            .output()
            .unwrap();
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    };
    report_from(&whole);
    report_from(&copy);
    for file in ["report.md", "tables/paper-comparison.csv", "results.csv"] {
        assert!(
            std::fs::read(whole.join(file)).unwrap() == std::fs::read(copy.join(file)).unwrap(),
            "{file}: a copy reports differently from the original"
        );
    }
    // A run that died, copied away and resumed from elsewhere.
    let crashed = crashed_run(&out.join("crashed"), 14, false);
    let moved = out.join("moved");
    copy_dir(&crashed, &moved);
    std::fs::remove_dir_all(out.join("crashed")).unwrap();
    let r = rig_command()
        .args(["run", "--resume", moved.to_str().unwrap(), "-q"])
        .current_dir(&elsewhere)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert_eq!(differences(&whole, &moved), Vec::<String>::new());
    // A campaign given by an absolute path from another folder finds the
    // default station beside it, not under the current folder.
    let fresh = out.join("fresh");
    let campaign = Path::new(ROOT).join(CAMPAIGN);
    let r = rig_command()
        .args(["run", campaign.to_str().unwrap(), "-q", "--out"])
        .arg(&fresh)
        .current_dir(&elsewhere)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert_eq!(differences(&whole, &only_dir(&fresh)), Vec::<String>::new());
    std::fs::remove_dir_all(out).ok();
}

#[test]
fn a_second_writer_is_refused_while_the_first_holds_the_run() {
    let out = scratch("record-second-writer");
    let dir = crashed_run(&out.join("runs"), 10, false);
    let held = RunLock::acquire(&dir).unwrap();
    assert!(
        held.taken_over.is_some(),
        "the crashed run's lock was stale"
    );
    let (code, _, stderr) = resume(&dir);
    assert_eq!(code, 2, "{stderr}");
    assert!(
        stderr.contains(&format!(
            "the run is being written by process {}",
            std::process::id()
        )),
        "{stderr}"
    );
    let (code, _, stderr) = rig(&["report", dir.to_str().unwrap()]);
    assert_eq!(code, 2, "a report waits for the writer too: {stderr}");
    drop(held);
    // A report in between leaves the dead writer's lock for the resume to
    // take over and journal.
    let crashed = crashed_run(&out.join("reported"), 10, false);
    let (code, _, stderr) = rig(&["report", crashed.to_str().unwrap()]);
    assert_eq!(code, 0, "{stderr}");
    let (code, _, stderr) = resume(&crashed);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        journal(&crashed)
            .events()
            .any(|e| matches!(e, Event::StaleLockTakenOver(_)))
    );
    let (code, _, stderr) = resume(&dir);
    assert_eq!(code, 0, "{stderr}");
    // A finished run has nothing to resume.
    let (code, _, stderr) = resume(&dir);
    assert_eq!(code, 2);
    assert!(stderr.contains("the run finished"), "{stderr}");
    std::fs::remove_dir_all(out).ok();
}

#[test]
fn a_damaged_journal_line_is_refused_naming_the_line() {
    let out = scratch("record-damage");
    let whole = whole_run(&out.join("whole"));
    let path = whole.join("journal.jsonl");
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    lines[9] = lines[9].replacen("\"seq\":10", "\"seq\":10 ", 1);
    std::fs::write(&path, lines.join("\n") + "\n").unwrap();
    let (code, _, stderr) = rig(&["report", whole.to_str().unwrap()]);
    assert_eq!(code, 2, "{stderr}");
    assert!(
        stderr.contains("journal.jsonl: line 10 is damaged: its checksum does not match its text"),
        "{stderr}"
    );
    // A line taken out breaks the chain at the line after it.
    lines.remove(9);
    std::fs::write(&path, lines.join("\n") + "\n").unwrap();
    let (code, _, stderr) = rig(&["report", whole.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(stderr.contains("line 10 is damaged"), "{stderr}");
    // Lines cut from the end: the lock file's tip says how far it went.
    let whole = whole_run(&out.join("whole-2"));
    let path = whole.join("journal.jsonl");
    let text = std::fs::read_to_string(&path).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let n = lines.len();
    std::fs::write(&path, lines[..n - 2].join("\n") + "\n").unwrap();
    let (code, _, stderr) = rig(&["report", whole.to_str().unwrap()]);
    assert_eq!(code, 2, "{stderr}");
    assert!(
        stderr.contains(&format!(
            "the journal ends at line {}, but line {n} was written",
            n - 2
        )),
        "{stderr}"
    );
    // The last line edited and its newline taken away is no torn line.
    let edited = lines[n - 1].replacen("\"protocols\":6", "\"protocols\":7", 1);
    assert_ne!(edited, lines[n - 1]);
    std::fs::write(&path, lines[..n - 1].join("\n") + "\n" + &edited).unwrap();
    let (code, _, stderr) = rig(&["report", whole.to_str().unwrap()]);
    assert_eq!(code, 2, "{stderr}");
    assert!(
        stderr.contains(&format!("line {n} is damaged: its checksum")),
        "{stderr}"
    );
    // And a resume refuses a damaged journal the same way.
    let crashed = crashed_run(&out.join("crashed"), 20, false);
    let path = crashed.join("journal.jsonl");
    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::write(&path, text.replacen("\"seq\":5,", "\"seq\":5 ,", 1)).unwrap();
    let (code, _, stderr) = resume(&crashed);
    assert_eq!(code, 2);
    assert!(stderr.contains("line 5 is damaged"), "{stderr}");
    std::fs::remove_dir_all(out).ok();
}

#[test]
fn a_lost_data_file_is_rebuilt_from_the_journal_or_refused() {
    let out = scratch("record-lost-file");
    let whole = whole_run(&out.join("whole"));
    let copy = out.join("copy");
    copy_dir(&whole, &copy);
    std::fs::remove_file(copy.join("results.csv")).unwrap();
    std::fs::remove_file(copy.join("tail-motor/dyno-readings.csv")).unwrap();
    let (code, stdout, stderr) = rig(&["report", copy.to_str().unwrap()]);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stdout.contains("results.csv is missing; it was rebuilt from the journal"),
        "{stdout}"
    );
    assert!(
        stdout.contains("tail-motor/dyno-readings.csv is missing; it was rebuilt"),
        "{stdout}"
    );
    assert_eq!(differences(&whole, &copy), Vec::<String>::new());
    std::fs::remove_file(copy.join("open-loop/trial-0001.csv")).unwrap();
    let (code, _, stderr) = rig(&["report", copy.to_str().unwrap()]);
    assert_eq!(code, 2, "{stderr}");
    assert!(
        stderr.contains("open-loop/trial-0001.csv is missing")
            && stderr.contains("cannot be rebuilt"),
        "{stderr}"
    );
    std::fs::write(copy.join("open-loop/trial-0001.csv"), "edited\n").unwrap();
    let (code, _, stderr) = rig(&["report", copy.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(
        stderr.contains("open-loop/trial-0001.csv has changed since it was written"),
        "{stderr}"
    );
    std::fs::remove_dir_all(out).ok();
}

#[test]
fn an_edited_campaign_is_refused_on_resume_by_the_cli_and_the_daemon() {
    let out = scratch("record-edited");
    let dir = crashed_run(&out.join("runs"), 12, false);
    let copy = dir.join("campaign.toml");
    let text = std::fs::read_to_string(&copy).unwrap();
    std::fs::write(
        &copy,
        text.replace("leg_hz = [0, 10]", "leg_hz = [0, 10, 14]"),
    )
    .unwrap();
    let (code, _, stderr) = resume(&dir);
    assert_eq!(code, 2, "{stderr}");
    assert!(
        stderr.contains("campaign.toml has changed since the run started"),
        "{stderr}"
    );

    // The daemon: a job whose run died is resumed only as it was planned.
    let whole = whole_run(&out.join("whole"));
    let source = out.join("every-kind.toml");
    std::fs::copy(Path::new(ROOT).join(CAMPAIGN), &source).unwrap();
    let allow = out.to_str().unwrap().to_string();
    let submit_and_die = |runs: &Path| {
        let mut first = daemon_with_env(runs, &["--allow", &allow], &[(CRASH_AFTER_EVENTS, "12")]);
        let (status, job) = post(
            &format!("{}/campaigns", first.url),
            json!({"campaign": source}),
        );
        assert_eq!(status, 201, "{job}");
        assert!(!first.child.wait().unwrap().success());
        job["id"].as_str().unwrap().to_string()
    };
    let settle = |runs: &Path, id: &str| {
        let d = daemon(runs, &["--allow", &allow]);
        let mut last = serde_json::Value::Null;
        wait_for("the job to end", Duration::from_secs(120), || {
            last = get(&format!("{}/campaigns/{id}", d.url)).1;
            last["state"] == "finished" || last["state"] == "failed"
        });
        last
    };
    // Its own copy edited: refused.
    let runs = out.join("daemon-a");
    let id = submit_and_die(&runs);
    let job_dir = std::fs::read_dir(&runs)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.join("journal.jsonl").is_file())
        .expect("the job's run directory");
    let copy = job_dir.join("campaign.toml");
    let text = std::fs::read_to_string(&copy).unwrap();
    std::fs::write(
        &copy,
        text.replace("leg_hz = [0, 10]", "leg_hz = [0, 10, 14]"),
    )
    .unwrap();
    let last = settle(&runs, &id);
    assert_eq!(last["state"], "failed", "{last}");
    assert!(
        last["message"]
            .as_str()
            .unwrap()
            .contains("campaign.toml has changed since the run started"),
        "{last}"
    );
    // The source edited after the job started: the run keeps to its copy
    // (no 14 Hz trials appear that the run never planned).
    let runs = out.join("daemon-b");
    let id = submit_and_die(&runs);
    let text = std::fs::read_to_string(&source).unwrap();
    std::fs::write(
        &source,
        text.replace("leg_hz = [0, 10]", "leg_hz = [0, 10, 14]"),
    )
    .unwrap();
    let last = settle(&runs, &id);
    assert_eq!(last["state"], "finished", "{last}");
    let dir = PathBuf::from(last["run_dir"].as_str().unwrap());
    assert_eq!(differences(&whole, &dir), Vec::<String>::new());
    std::fs::remove_dir_all(out).ok();
}

#[test]
fn printing_to_a_closed_stdout_ends_quietly() {
    let out = scratch("record-closed-stdout");
    for args in [
        vec!["run", CAMPAIGN, "--out", out.to_str().unwrap(), "-q"],
        vec!["model", "freefall"],
    ] {
        let mut child = rig_command()
            .args(&args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // Like `| head -0`: the reader is gone before anything is printed.
        drop(child.stdout.take());
        let output = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
        assert_eq!(output.status.code(), Some(0), "{args:?}: {stderr}");
    }
    // The run's data is whole although nobody read its summary.
    let dir = only_dir(&out);
    assert!(dir.join("report.md").is_file());
    std::fs::remove_dir_all(out).ok();
}

#[test]
fn the_reports_of_failed_and_incomplete_runs_say_so_first() {
    let out = scratch("record-unfinished");
    // Failed: the robot never answers.
    let station = out.join("silent.toml");
    std::fs::write(
        &station,
        format!(
            "name = \"silent\"\n[robot]\nkind = \"emulated\"\nrobot = \"{ROOT}/fixtures/robots/taylroach.toml\"\n[robot.faults]\nsilent = true\n[dynamometer]\nkind = \"emulated\"\nmotor = \"{ROOT}/fixtures/motors/didel-superslicks-7mm.toml\"\n"
        ),
    )
    .unwrap();
    let runs = out.join("failed");
    let (code, _, stderr) = rig(&[
        "run",
        CAMPAIGN,
        "--station",
        station.to_str().unwrap(),
        "--out",
        runs.to_str().unwrap(),
        "-q",
    ]);
    assert_eq!(code, 2, "{stderr}");
    assert!(
        stderr.contains("the run is FAILED; missing: slope-friction (not started)"),
        "{stderr}"
    );
    let opening = first_lines(&only_dir(&runs).join("report.md"), 3);
    assert!(
        opening.contains("**This run FAILED and is incomplete**"),
        "{opening}"
    );
    assert!(
        opening.contains("Missing: slope-friction (not started); free-fall (not started)"),
        "{opening}"
    );
    // Incomplete: the process died part-way.
    let dir = crashed_run(&out.join("crashed"), 20, false);
    let (code, stdout, stderr) = rig(&["report", dir.to_str().unwrap()]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("RUN INCOMPLETE"), "{stdout}");
    let opening = first_lines(&dir.join("report.md"), 3);
    assert!(opening.contains("**This run is INCOMPLETE**"), "{opening}");
    assert!(opening.contains("Missing: "), "{opening}");
    std::fs::remove_dir_all(out).ok();
}

#[test]
fn reporting_again_changes_no_file() {
    let out = scratch("record-report-twice");
    let whole = whole_run(&out.join("whole"));
    fn snapshot(dir: &Path, base: &Path, into: &mut Vec<(PathBuf, Vec<u8>)>) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                snapshot(&path, base, into);
            } else {
                into.push((
                    path.strip_prefix(base).unwrap().to_path_buf(),
                    std::fs::read(&path).unwrap(),
                ));
            }
        }
        into.sort();
    }
    let mut before = Vec::new();
    snapshot(&whole, &whole, &mut before);
    let (code, _, stderr) = rig(&["report", whole.to_str().unwrap()]);
    assert_eq!(code, 0, "{stderr}");
    let mut after = Vec::new();
    snapshot(&whole, &whole, &mut after);
    let changed: Vec<_> = before
        .iter()
        .zip(&after)
        .filter(|(a, b)| a != b)
        .map(|(a, _)| a.0.display().to_string())
        .collect();
    assert_eq!(before.len(), after.len());
    assert!(
        changed.is_empty(),
        "rewritten with new content: {changed:?}"
    );
    std::fs::remove_dir_all(out).ok();
}
