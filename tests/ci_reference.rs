//! The CI recipe of docs/ci.md, run here (issue 17): `protocols/ci.toml` on
//! the emulated station holds every one of its limits, and `rig compare
//! --fail-if-worse` against the reference run committed in `ci/reference/`
//! finds no significant difference. The reference was made at the
//! campaign's own seed, so on unchanged code every result is the same; a
//! change that moves the twin's results fails here, as it would fail a
//! lab's CI, and `RIG_UPDATE_REFERENCE=1 cargo test --test ci_reference`
//! makes the reference again, on purpose (commit it with the change).

mod common;
use common::*;

use std::path::PathBuf;

#[test]
fn ci_toml_holds_its_limits_and_matches_the_committed_reference_run() {
    let dir = scratch("ci-reference");
    let junit = dir.join("junit.xml");
    let (code, stdout, stderr) = rig(&[
        "run",
        "protocols/ci.toml",
        "--quiet",
        "--out",
        dir.join("runs").to_str().unwrap(),
        "--junit",
        junit.to_str().unwrap(),
    ]);
    assert_eq!(
        code, 0,
        "ci.toml falls outside a limit:\n{stdout}\n{stderr}"
    );
    let fresh = only_dir(&dir.join("runs"));
    let reference_dir = PathBuf::from(ROOT).join("ci/reference");
    if std::env::var_os("RIG_UPDATE_REFERENCE").is_some() {
        let _ = std::fs::remove_dir_all(&reference_dir);
        let (code, out, err) = rig(&[
            "run",
            "protocols/ci.toml",
            "--quiet",
            "--out",
            "ci/reference",
        ]);
        assert_eq!(code, 0, "{out}\n{err}");
    }
    let reference = only_dir(&reference_dir);
    let (code, stdout, stderr) = rig(&[
        "compare",
        reference.to_str().unwrap(),
        fresh.to_str().unwrap(),
        "--out",
        dir.join("compare").to_str().unwrap(),
        "--fail-if-worse",
    ]);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    let csv = std::fs::read_to_string(dir.join("compare/compare.csv")).unwrap();
    let mut reader = csv::Reader::from_reader(csv.as_bytes());
    let head = reader.headers().unwrap().clone();
    let at = |name: &str| head.iter().position(|h| h == name).unwrap();
    let (finding, difference) = (at("finding"), at("difference"));
    let rows: Vec<csv::StringRecord> = reader.records().map(Result::unwrap).collect();
    assert_eq!(
        rows.len(),
        6,
        "free fall, turns, paths and three fitted values: {csv}"
    );
    for r in &rows {
        assert_eq!(&r[finding], "no significant difference", "{csv}");
        assert_eq!(
            &r[difference], "0",
            "the same seed on the same code gives the same results; if the change was meant to move them, make the reference again (RIG_UPDATE_REFERENCE=1):\n{csv}"
        );
    }
    std::fs::remove_dir_all(dir).ok();
}
