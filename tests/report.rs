//! `rig report` and the committed reference report (issue 6): the paper
//! campaign on the emulated station with its fixed seed regenerates
//! `reports/paper-emulated/` exactly (set RIG_UPDATE_REPORTS=1 to rewrite it
//! after a change that is meant to move a number); insta snapshots of the
//! Markdown report and of the run's summary; a run missing protocols marks
//! their rows "not measured"; a folder that is not a run is refused.

mod common;
use common::*;

use std::path::Path;

const REFERENCE: &str = "reports/paper-emulated";

/// The report's files, relative to the run directory.
fn report_files(dir: &Path) -> Vec<String> {
    let mut files = vec![
        "report.md".to_string(),
        "report.html".to_string(),
        "data-dictionary.csv".to_string(),
    ];
    for sub in ["figures", "tables"] {
        let mut names: Vec<String> = std::fs::read_dir(dir.join(sub))
            .map(|d| {
                d.map(|e| format!("{sub}/{}", e.unwrap().file_name().to_string_lossy()))
                    .collect()
            })
            .unwrap_or_default();
        names.sort();
        files.extend(names);
    }
    files
}

/// The report names the commit that built the rig; the reference, kept
/// across commits, names it `<commit>`.
fn masked(text: &str) -> String {
    text.replace(rig_campaign::runner::RIG_COMMIT, "<commit>")
}

#[test]
fn the_paper_report_regenerates_exactly() {
    let out = scratch("paper");
    let (code, stdout, stderr) = rig(&[
        "run",
        "protocols/paper.toml",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{stderr}");
    let dir = only_dir(&out);
    let reference = Path::new(ROOT).join(REFERENCE);
    let files = report_files(&dir);
    assert!(files.len() >= 2 + 5 + 5, "{files:?}");
    if std::env::var_os("RIG_UPDATE_REPORTS").is_some() {
        let _ = std::fs::remove_dir_all(&reference);
        for f in &files {
            let to = reference.join(f);
            std::fs::create_dir_all(to.parent().unwrap()).unwrap();
            std::fs::write(to, masked(&std::fs::read_to_string(dir.join(f)).unwrap())).unwrap();
        }
    }
    assert_eq!(
        report_files(&reference),
        files,
        "the same files as {REFERENCE}"
    );
    for f in &files {
        let now = masked(&std::fs::read_to_string(dir.join(f)).unwrap());
        let then = std::fs::read_to_string(reference.join(f)).unwrap();
        assert!(
            now == then,
            "{f} differs from {REFERENCE}/{f}: a change moved a number (RIG_UPDATE_REPORTS=1 rewrites the reference)"
        );
    }
    let md = masked(&std::fs::read_to_string(dir.join("report.md")).unwrap());
    insta::assert_snapshot!("paper_report_md", md);
    let summary: String = stdout
        .lines()
        .map(|l| match l.find(": ") {
            Some(i) if l.starts_with('/') || l.starts_with("run directory") => {
                format!("<run dir>{}", &l[i..]).replace(&*dir.to_string_lossy(), "<run dir>")
            }
            _ => l.to_string(),
        })
        .collect::<Vec<_>>()
        .join("\n");
    insta::assert_snapshot!("paper_run_summary", summary);
    std::fs::remove_dir_all(out).ok();
}

#[test]
fn a_run_without_some_protocols_reports_the_rest() {
    let out = scratch("partial");
    let (code, _, stderr) = rig(&[
        "run",
        "protocols/dyno-sweep.toml",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{stderr}");
    let dir = only_dir(&out);
    let (code, stdout, _) = rig(&["report", dir.to_str().unwrap()]);
    assert_eq!(code, 0);
    assert!(stdout.contains("report.md: lab report"), "{stdout}");
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(md.contains("## Tail motor (Fig. 5)") && md.contains("figures/fig05-torque-speed.svg"));
    let row = md
        .lines()
        .find(|l| l.contains("open-loop yaw rate at 10 Hz"))
        .unwrap();
    assert!(row.contains("| not measured |"), "{row}");
    let row = md
        .lines()
        .find(|l| l.contains("RMS heading error of 30°"))
        .unwrap();
    assert!(row.contains("| not measured |"), "{row}");
    // Model figures of the robot file are no measurement of this run: the
    // headline counts held-out measurements only, and a run that measured
    // none of them says so.
    let headline = md
        .lines()
        .find(|l| l.starts_with("Held-out predictions measured on the robot"))
        .unwrap();
    assert!(
        headline.starts_with("Held-out predictions measured on the robot: 0 of "),
        "{headline}"
    );
    assert!(
        headline.contains(" consistent, 0 inconsistent,"),
        "{headline}"
    );
    assert!(md.contains("Not measured: the run has no open-loop-battery."));
    std::fs::remove_dir_all(out).ok();
}

#[test]
fn a_folder_that_is_not_a_run_is_refused() {
    let (code, stdout, stderr) = rig(&["report", "fixtures"]);
    assert_eq!(code, 2);
    assert!(stdout.is_empty());
    assert_eq!(
        stderr.trim(),
        "error: fixtures: not a run directory (no journal.jsonl); give a folder that rig run made"
    );
}
