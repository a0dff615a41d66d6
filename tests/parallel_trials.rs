//! Trials on every core (issue 18): a campaign run with `--jobs 1` and
//! with several jobs is the same run, file for file: every data file,
//! table and figure byte for byte, and the journal event for event (its
//! wall-clock stamps and the hash chain over them aside). Once for a
//! campaign of every protocol kind, once on a link that drops a third of
//! its frames, so trials fail attempts and retry in parallel too.

mod common;
use common::*;

use std::path::{Path, PathBuf};

/// The journal's events without what the wall clock decides: each line's
/// `utc`, and the chain's `prev` and `sum` that hash it.
fn events(journal: &[u8]) -> Vec<serde_json::Value> {
    String::from_utf8_lossy(journal)
        .lines()
        .map(|line| {
            let mut v: serde_json::Value = serde_json::from_str(line).unwrap();
            let o = v.as_object_mut().unwrap();
            for key in ["utc", "prev", "sum"] {
                o.remove(key);
            }
            v
        })
        .collect()
}

/// The files compared otherwise: the journal (by its events) and the lock.
fn is_stamped(path: &Path) -> bool {
    let name = path.to_string_lossy();
    name == "journal.jsonl" || name == "run.lock"
}

fn run(campaign: &str, jobs: &str, out: &Path) -> PathBuf {
    let (code, stdout, stderr) = rig(&[
        "run",
        campaign,
        "--quiet",
        "--jobs",
        jobs,
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "--jobs {jobs}:\n{stdout}\n{stderr}");
    only_dir(out)
}

fn same_for_any_jobs(campaign: &str, jobs: &str) {
    let scratch = scratch(&format!("jobs-{}", campaign.replace('/', "-")));
    let one = run(campaign, "1", &scratch.join("one"));
    let many = run(campaign, jobs, &scratch.join("many"));
    let (a, b) = (files_under(&one), files_under(&many));
    assert_eq!(
        a.keys().collect::<Vec<_>>(),
        b.keys().collect::<Vec<_>>(),
        "the same files"
    );
    let mut compared = 0;
    for (path, bytes) in &a {
        if is_stamped(path) {
            continue;
        }
        let other = &b[path];
        assert!(
            bytes == other,
            "{} differs between --jobs 1 and --jobs {jobs}",
            path.display()
        );
        compared += 1;
    }
    let (ea, eb) = (
        events(&a[Path::new("journal.jsonl")]),
        events(&b[Path::new("journal.jsonl")]),
    );
    assert_eq!(ea.len(), eb.len());
    for (x, y) in ea.iter().zip(&eb) {
        assert_eq!(x, y, "journal events differ");
    }
    assert!(compared > 10, "only {compared} files compared");
}

#[test]
fn every_protocol_kind_is_the_same_run_for_any_number_of_jobs() {
    same_for_any_jobs("tests/campaigns/every-kind.toml", "4");
}

#[test]
fn retries_on_a_lossy_link_are_the_same_run_for_any_number_of_jobs() {
    same_for_any_jobs("tests/campaigns/lossy/campaign.toml", "3");
}
