//! `rig compare RUN_A RUN_B` end to end (issue 17): a run and its repeat at
//! the same seed compare without a difference anywhere; two seeds compare
//! with findings that agree with their own intervals and Holm p values and
//! only the seed different in their provenance; weaker tail gains are found worse,
//! which `--fail-if-worse` turns into exit 1 (and the other way round is
//! found better); runs that differ in more than one thing are warned of;
//! a folder that is not a run is refused. How often two seeds compare as
//! "no difference" over many pairs is measured in `benches/ci.rs`, not
//! here: this test's seeds are fixed, so its outcome is too.

mod common;
use common::*;

use std::path::{Path, PathBuf};

/// Ten 60° gyro turns and five tail steps, at the protocols' gains unless
/// `tail_gains` replaces the turns' tail gains.
fn campaign(dir: &Path, name: &str, tail_gains: Option<&str>) -> PathBuf {
    let gains = tail_gains.map_or(String::new(), |g| format!("tail_gains = {g}\n"));
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(
        &path,
        format!(
            "name = \"{name}\"\n\
             [[protocol]]\nkind = \"closed-loop-battery\"\nname = \"turns\"\ncommands_deg = [60]\ntrials = 10\nleg_hz = [10]\nrun_s = 1.0\ncontrol_s = 0.33\ntail_reset_deg = 125\n{gains}\
             [[protocol]]\nkind = \"tail-step\"\nname = \"step\"\ntrials = 5\nstep_from_deg = 0\nstep_deg = 90\nhold_s = 1.5\n"
        ),
    )
    .unwrap();
    path
}

/// Run `file` with `seed` into its own folder; the run directory.
fn run(dir: &Path, file: &Path, seed: u64) -> PathBuf {
    let out = dir.join(format!(
        "runs-{}-{seed}",
        file.file_stem().unwrap().to_string_lossy()
    ));
    let (code, stdout, stderr) = rig(&[
        "run",
        file.to_str().unwrap(),
        "--seed",
        &seed.to_string(),
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    only_dir(&out)
}

/// `rig compare A B --out OUT EXTRA…`.
fn compare(a: &Path, b: &Path, out: &Path, extra: &[&str]) -> (i32, String, String) {
    let mut args = vec![
        "compare",
        a.to_str().unwrap(),
        b.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    rig(&args)
}

/// The findings column of compare.csv, by protocol.
fn findings(out: &Path) -> Vec<(String, String)> {
    let text = std::fs::read_to_string(out.join("compare.csv")).unwrap();
    let mut reader = csv::Reader::from_reader(text.as_bytes());
    let head = reader.headers().unwrap().clone();
    let col = |name: &str| head.iter().position(|h| h == name).unwrap();
    let (protocol, finding) = (col("protocol"), col("finding"));
    reader
        .records()
        .map(|r| {
            let r = r.unwrap();
            (r[protocol].to_string(), r[finding].to_string())
        })
        .collect()
}

#[test]
fn a_repeat_shows_no_difference_and_two_seeds_agree_with_their_own_numbers() {
    let dir = scratch("compare-seeds");
    let file = campaign(&dir, "ctl", None);
    let (a, b) = (run(&dir, &file, 1), run(&dir, &file, 2));
    // The same seed again: the same results, so nothing may differ.
    let again = {
        let out = dir.join("runs-again");
        let (code, stdout, stderr) = rig(&[
            "run",
            file.to_str().unwrap(),
            "--seed",
            "1",
            "--quiet",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{stdout}\n{stderr}");
        only_dir(&out)
    };
    let same = dir.join("cmp-same");
    let (code, stdout, stderr) = compare(&a, &again, &same, &["--fail-if-worse"]);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    assert_eq!(
        findings(&same),
        vec![
            ("turns".into(), "no significant difference".into()),
            ("step".into(), "no significant difference".into()),
        ],
        "{stdout}"
    );
    // Two seeds: each finding is what its own numbers say (a 5 % test
    // flags about one condition in twenty between seeds; how often over many
    // pairs is measured in benches/ci.rs).
    let out = dir.join("cmp");
    let (code, stdout, stderr) = compare(&a, &b, &out, &["--fail-if-worse"]);
    let text = std::fs::read_to_string(out.join("compare.csv")).unwrap();
    let mut reader = csv::Reader::from_reader(text.as_bytes());
    let head = reader.headers().unwrap().clone();
    let col = |name: &str| head.iter().position(|h| h == name).unwrap();
    let mut worse = false;
    for r in reader.records() {
        let r = r.unwrap();
        let p: f64 = r[col("p_holm")].parse().unwrap();
        let difference: f64 = r[col("difference")].parse().unwrap();
        let finding = &r[col("finding")];
        if p >= 0.05 {
            assert_eq!(finding, "no significant difference", "{stdout}");
        } else {
            // Both statistics here are errors or times: lower is better.
            let expected = if difference < 0.0 {
                "better in b"
            } else {
                "worse in b"
            };
            assert_eq!(finding, expected, "{stdout}");
            worse |= finding == "worse in b";
        }
    }
    assert_eq!(
        code,
        i32::from(worse),
        "--fail-if-worse: {stdout}\n{stderr}"
    );
    assert!(
        !stderr.contains("warning"),
        "only the seed differs: {stderr}"
    );
    let md = std::fs::read_to_string(out.join("compare.md")).unwrap();
    assert!(md.contains("| seed | 1 | 2 | no |"), "{md}");
    assert!(md.contains("Hedges' g"), "{md}");
    let html = std::fs::read_to_string(out.join("compare.html")).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>"), "{html}");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn weaker_tail_gains_are_found_worse_and_fail_if_asked() {
    let dir = scratch("compare-gains");
    let strong = campaign(&dir, "strong", None);
    // A proportional gain of 1 instead of 200: on the twin such turns stop
    // about 13° short of 60° (measured), against 5° (the deadband's edge)
    // at the default gains.
    let weak = campaign(&dir, "weak", Some("[1, 0, 8, 0, 0]"));
    let (a, b) = (run(&dir, &strong, 1), run(&dir, &weak, 1));
    let out = dir.join("cmp");
    let (code, stdout, stderr) = compare(&a, &b, &out, &[]);
    assert_eq!(
        code, 0,
        "without --fail-if-worse a regression is reported, not failed: {stderr}"
    );
    let found = findings(&out);
    assert!(
        found.contains(&("turns".into(), "worse in b".into())),
        "{found:?}\n{stdout}"
    );
    assert!(
        stderr.contains("rig compare: worse in B: turns at 10 Hz, 60°"),
        "{stderr}"
    );
    // Only the campaign differs (the gains): one thing, no warning.
    assert!(!stderr.contains("warning"), "{stderr}");

    let (code, _, stderr) = compare(&a, &b, &dir.join("cmp2"), &["--fail-if-worse"]);
    assert_eq!(code, 1, "{stderr}");

    let (code, _, stderr) = compare(&b, &a, &dir.join("cmp3"), &["--fail-if-worse"]);
    assert_eq!(code, 0, "{stderr}");
    assert!(findings(&dir.join("cmp3")).contains(&("turns".into(), "better in b".into())));
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn runs_that_differ_in_more_than_one_thing_are_warned_of() {
    let dir = scratch("compare-warn");
    let strong = campaign(&dir, "strong", None);
    let weak = campaign(&dir, "weak", Some("[1, 0, 8, 0, 0]"));
    let (a, b) = (run(&dir, &strong, 1), run(&dir, &weak, 2));
    let out = dir.join("cmp");
    let (code, _, stderr) = compare(&a, &b, &out, &[]);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stderr.contains("the runs differ in more than one thing (seed, campaign)"),
        "{stderr}"
    );
    let md = std::fs::read_to_string(out.join("compare.md")).unwrap();
    assert!(
        md.contains("Warning: the runs differ in more than one thing"),
        "{md}"
    );
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn a_comparison_never_writes_into_a_run_nor_passes_on_nothing() {
    let dir = scratch("compare-hostile");
    let turns = campaign(&dir, "ctl", None);
    let a = run(&dir, &turns, 1);
    let steps_only = dir.join("other.toml");
    std::fs::write(
        &steps_only,
        "name = \"other\"\n[[protocol]]\nkind = \"free-fall\"\ntrials = 2\n",
    )
    .unwrap();
    let b = run(&dir, &steps_only, 1);
    // Nothing in common: an error, not an empty pass.
    let (code, _, stderr) = compare(&a, &b, &dir.join("cmp"), &["--fail-if-worse"]);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("nothing to compare"), "{stderr}");
    // --out inside either run is refused before anything is written.
    let inside_a = a.join("tables/cmp");
    let (code, _, stderr) = compare(&a, &a, &inside_a, &[]);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("inside the run"), "{stderr}");
    assert!(!inside_a.exists());
    // A data file changed since it was written is named, not compared.
    let damaged = dir.join("damaged");
    copy_dir(&a, &damaged);
    let results = damaged.join("results.csv");
    let text = std::fs::read_to_string(&results).unwrap();
    std::fs::write(&results, text.replacen('4', "5", 1)).unwrap();
    let (code, _, stderr) = compare(&a, &damaged, &dir.join("cmp2"), &[]);
    assert_eq!(code, 2, "{stderr}");
    assert!(
        stderr.contains("results.csv has changed since it was written"),
        "{stderr}"
    );
    std::fs::remove_dir_all(dir).ok();
}

/// Copy a run directory (files and folders) to `to`.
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

#[test]
fn a_folder_that_is_not_a_run_is_refused_by_name() {
    let dir = scratch("compare-not-a-run");
    let (code, _, stderr) = compare(&dir, &dir, &dir.join("cmp"), &[]);
    assert_eq!(code, 2, "{stderr}");
    assert!(
        stderr.contains(&format!("{}: not a run directory", dir.display())),
        "{stderr}"
    );
    assert!(
        !dir.join("cmp").exists(),
        "nothing written for a refused comparison"
    );
    std::fs::remove_dir_all(dir).ok();
}
