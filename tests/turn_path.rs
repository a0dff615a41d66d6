//! Turning paths end to end (issue 16): the turn-path protocol on the
//! emulated station, its tracks written in the documented format and read
//! back through a `kind = "files"` tracker to the same metrics, a committed
//! twin export (tests/tracks/twin-export) read back to its committed
//! metrics, and the committed bad tracker files refused naming the line.

mod common;
use common::*;

use rig_campaign::record::TrialDone;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The committed twin export: its campaign, station, tracks and metrics.
fn export_dir() -> PathBuf {
    Path::new(ROOT).join("tests/tracks/twin-export")
}

/// Run `campaign` on `station` into `scratch/OUT`; the run's directory.
fn run(scratch: &Path, campaign: &Path, station: &str, out: &str) -> PathBuf {
    let out = scratch.join(out);
    let run = rig_command()
        .args([
            "run",
            campaign.to_str().unwrap(),
            "--station",
            station,
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(0), "{stderr}");
    only_dir(&out)
}

fn trials(dir: &Path) -> Vec<TrialDone> {
    journal(dir).trials().into_iter().cloned().collect()
}

/// Each trial's metrics, one `trial,method,field,value` row per result and
/// extra, values in Rust's shortest exact form (so they compare bit for bit).
fn metrics_csv(done: &[TrialDone]) -> String {
    let mut csv = String::from("trial,method,field,value\n");
    for t in done {
        let method = t.method.as_deref().unwrap_or("");
        let mut row = |field: &str, value: f64| {
            writeln!(csv, "{},{method},{field},{value:?}", t.trial).unwrap();
        };
        if let Some(result) = t.result {
            row("result", result);
        }
        for (field, value) in &t.extra {
            row(field, *value);
        }
    }
    csv
}

/// With RIG_UPDATE_TRACKS=1, replace the committed twin export by this run's.
fn update_committed_export(run_dir: &Path, done: &[TrialDone]) {
    if std::env::var_os("RIG_UPDATE_TRACKS").is_none() {
        return;
    }
    let tracks = export_dir().join("exports/turn-path");
    let _ = std::fs::remove_dir_all(&tracks);
    std::fs::create_dir_all(&tracks).unwrap();
    for t in done {
        std::fs::copy(
            run_dir.join(t.track_file.as_ref().unwrap()),
            tracks.join(format!("trial-{:04}.csv", t.trial)),
        )
        .unwrap();
    }
    std::fs::write(export_dir().join("metrics.csv"), metrics_csv(done)).unwrap();
}

#[test]
fn each_way_of_turning_is_measured_and_its_exported_track_reads_back_the_same() {
    let scratch = scratch("turn-path");
    let campaign = export_dir().join("paths.toml");
    let emulated = Path::new(ROOT).join("fixtures/stations/emulated.toml");
    let first = run(&scratch, &campaign, emulated.to_str().unwrap(), "emulated");
    let done = trials(&first);
    assert_eq!(done.len(), 6);
    update_committed_export(&first, &done);
    for t in &done {
        let method = t.method.as_deref().unwrap();
        let turned = t.extra["turn_deg"];
        let radius = t.extra.get("radius_cm").copied();
        let before = t.extra["speed_before_m_s"];
        // At 10 Hz the twin runs 0.32 m/s (stride 3.2 cm); every way of
        // turning turns left; a finite radius. (The legs' turn is the
        // slowest, limited by their differential drive's top.)
        assert!((before - 0.32).abs() < 0.03, "{method}: {before} m/s");
        let least = if method == "legs" { 10.0 } else { 30.0 };
        assert!(turned > least, "{method}: turned {turned}°");
        assert!(
            radius.is_some_and(|r| r > 0.5 && r < 200.0),
            "{method}: {radius:?}"
        );
        assert!(t.result.unwrap() > 0.0, "{method}: turn time");
        let track = first.join(t.track_file.as_ref().unwrap());
        assert!(track.is_file(), "{}", track.display());
    }
    let closed: Vec<&TrialDone> = done
        .iter()
        .filter(|t| t.method.as_deref() == Some("tail-closed-loop"))
        .collect();
    for t in &closed {
        assert!(t.extra["heading_error_deg"].abs() < 20.0, "{:?}", t.extra);
    }
    let report = std::fs::read_to_string(first.join("report.md")).unwrap();
    assert!(
        report.contains("Turning paths (V-C, Figs. 14–15)"),
        "{report}"
    );
    assert!(first.join("figures/fig14-turn-paths.svg").is_file());

    // The same campaign on a station whose tracker reads files: the first
    // run's exports, in trial order. The robot is the same twin with the
    // same seeds, so the telemetry is too; the metrics must match exactly.
    let bench = scratch.join("bench");
    let tracks = bench.join("tracks/turn-path");
    std::fs::create_dir_all(&tracks).unwrap();
    for t in &done {
        std::fs::copy(
            first.join(t.track_file.as_ref().unwrap()),
            tracks.join(format!("trial-{:04}.csv", t.trial)),
        )
        .unwrap();
    }
    let station = std::fs::read_to_string(&emulated)
        .unwrap()
        .replace("../robots/", &format!("{}/fixtures/robots/", ROOT))
        .replace("../motors/", &format!("{}/fixtures/motors/", ROOT))
        + "\n[tracker]\nkind = \"files\"\ndir = \"tracks\"\n";
    std::fs::write(bench.join("station.toml"), station).unwrap();
    let second = run(
        &scratch,
        &campaign,
        bench.join("station.toml").to_str().unwrap(),
        "files",
    );
    let again = trials(&second);
    assert_eq!(again.len(), done.len());
    for (a, b) in done.iter().zip(&again) {
        assert_eq!(a.extra, b.extra, "trial {}", a.trial);
        assert_eq!(a.result, b.result);
    }
}

#[test]
fn the_committed_twin_export_reads_back_to_its_committed_metrics() {
    // A twin run's tracks as committed files, in the documented format, read
    // by a station whose tracker is `kind = "files"`: every metric is the
    // one the twin run wrote. The telemetry that times the command comes
    // from the same twin and seed, so a change to the twin changes these
    // metrics too: re-make the export as tests/tracks/twin-export/paths.toml says.
    if std::env::var_os("RIG_UPDATE_TRACKS").is_some() {
        eprintln!("RIG_UPDATE_TRACKS is set: the export is being re-made, not read back");
        return;
    }
    let scratch = scratch("turn-path-committed");
    let dir = export_dir();
    let station = dir.join("station.toml");
    let run_dir = run(
        &scratch,
        &dir.join("paths.toml"),
        station.to_str().unwrap(),
        "files",
    );
    let done = trials(&run_dir);
    assert_eq!(done.len(), 6);
    let committed = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    let measured = metrics_csv(&done);
    assert!(
        committed.lines().count() > 6 * 8,
        "metrics.csv has too few rows:\n{committed}"
    );
    assert_eq!(
        measured, committed,
        "re-imported metrics differ from tests/tracks/twin-export/metrics.csv \
         (if the twin changed on purpose: RIG_UPDATE_TRACKS=1 cargo test --test turn_path)"
    );
}

#[test]
fn committed_bad_tracker_files_are_refused_naming_the_line() {
    let dir = Path::new(ROOT).join("tests/tracks");
    let error = |name: &str| {
        rig_devices::tracker::read_track_file(&dir.join(name))
            .unwrap_err()
            .to_string()
    };
    let e = error("missing-column.csv");
    assert!(
        e.ends_with("line 2: missing column: y (_m, _cm or _mm)"),
        "{e}"
    );
    let e = error("units-out-of-range.csv");
    assert!(
        e.contains("line 5, column x_m: 320.0 is out of range"),
        "{e}"
    );
    let e = error("no-sync-mark.csv");
    assert!(e.contains("no-sync-mark.csv: no sync mark"), "{e}");
}
