//! Sweeps (issue 20): a sweep file's cells run in one process or in shards
//! (in any order, each in its own folder as on separate machines, one of
//! them killed part-way and run again) merge into the same bytes; a merge
//! of some shards says which cells are missing; a finished shard run again
//! runs nothing; a sweep file's mistakes are refused before anything runs.

mod common;
use common::*;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

const SWEEP: &str = "tests/sweeps/small.toml";

fn shard(k: usize, n: usize, out: &Path) -> (i32, String, String) {
    rig(&[
        "run",
        "--shard",
        &format!("{k}/{n}"),
        SWEEP,
        "--out",
        out.to_str().unwrap(),
    ])
}

/// The sweep run in one process under `dir/whole` and merged into
/// `dir/merged-whole`, which is returned.
fn merged_in_one_process(dir: &Path) -> PathBuf {
    let whole = dir.join("whole");
    let (code, _, err) = shard(1, 1, &whole);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("4 design points") && err.contains("8 runs"),
        "the size is stated first: {err}"
    );
    let merged = dir.join("merged-whole");
    let (code, _, err) = merge(&[&whole], &merged);
    assert_eq!(code, 0, "{err}");
    merged
}

fn merge(dirs: &[&Path], out: &Path) -> (i32, String, String) {
    let mut args = vec!["merge".to_string()];
    args.extend(dirs.iter().map(|d| d.display().to_string()));
    args.extend(["--out".into(), out.display().to_string()]);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    rig(&args)
}

#[test]
fn shards_in_any_order_and_a_killed_shard_run_again_merge_to_the_bytes_of_one_process() {
    let dir = scratch("sweep-shards");
    // One process, every cell.
    merged_in_one_process(&dir);

    // Three shards, each in its own folder as on three machines, run last
    // first; the middle one killed part-way and run again.
    let parts: Vec<PathBuf> = (1..=3).map(|k| dir.join(format!("node{k}"))).collect();
    for k in [3, 1] {
        let (code, _, err) = shard(k, 3, &parts[k - 1]);
        assert_eq!(code, 0, "{err}");
    }
    let mut child = Command::new(env!("CARGO_BIN_EXE_rig"))
        .args(["run", "--shard", "2/3", SWEEP, "--out"])
        .arg(&parts[1])
        .current_dir(ROOT)
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let first_cell = parts[1].join("small/cells/cell-00002");
    wait_for_path(&first_cell.join("cell.json"));
    std::thread::sleep(Duration::from_millis(150));
    let _ = child.kill();
    let _ = child.wait();
    let (code, _, err) = shard(2, 3, &parts[1]);
    assert_eq!(code, 0, "{err}");

    let refs: Vec<&Path> = parts.iter().map(PathBuf::as_path).collect();
    let (code, _, err) = merge(&refs, &dir.join("merged-shards"));
    assert_eq!(code, 0, "{err}");
    let a = files_under(&dir.join("merged-whole"));
    let b = files_under(&dir.join("merged-shards"));
    assert_eq!(
        a.keys().collect::<Vec<_>>(),
        b.keys().collect::<Vec<_>>(),
        "the same files"
    );
    for (name, bytes) in &a {
        assert!(
            b[name] == *bytes,
            "{} differs between the merges",
            name.display()
        );
    }
    assert!(
        a.contains_key(Path::new("cells.csv"))
            && a.contains_key(Path::new("points/point-004/stability.md"))
    );
    let cells = String::from_utf8(a[Path::new("cells.csv")].clone()).unwrap();
    assert_eq!(
        cells.lines().count(),
        1 + 8 * 2,
        "a row per cell and protocol: {cells}"
    );
    assert!(cells.starts_with("cell,point,tail.end_mass_g,tail.length_cm,seed,"));
    // The design curves of a sweep over the tail: the twin's free fall with
    // its interval over the seeds, beside the model's.
    let design = String::from_utf8(a[Path::new("design.md")].clone()).unwrap();
    assert!(
        design.contains("## Tail end mass (tail.length_cm = 12)")
            && design.contains("## Tail length (tail.end_mass_g = 3)"),
        "{design}"
    );
    assert!(
        design.contains("| 1.000 [") && design.contains("(not in the campaign)"),
        "{design}"
    );
    assert!(
        a.contains_key(Path::new("design-end-mass.svg"))
            && a.contains_key(Path::new("design-length.svg"))
    );

    // The shards given in another order merge the same.
    let reversed: Vec<&Path> = refs.iter().rev().copied().collect();
    let (code, _, _) = merge(&reversed, &dir.join("merged-reversed"));
    assert_eq!(code, 0);
    assert!(files_under(&dir.join("merged-reversed")) == a);

    // A shard run again runs nothing.
    let (code, _, err) = shard(1, 3, &parts[0]);
    assert_eq!(code, 0, "{err}");
    assert!(!err.contains(" ran:"), "{err}");
    assert!(err.contains("finished before"), "{err}");

    // Some shards only: merged, and what is missing said, exit 2.
    let (code, _, err) = merge(&[&parts[0]], &dir.join("merged-part"));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("not finished"), "{err}");
    let md = std::fs::read_to_string(dir.join("merged-part/merge.md")).unwrap();
    assert!(
        md.contains("Not merged") && md.contains("cell-00002"),
        "{md}"
    );
    std::fs::remove_dir_all(dir).ok();
}

fn wait_for_path(path: &Path) {
    let deadline = std::time::Instant::now() + Duration::from_secs(60);
    while !path.exists() {
        assert!(
            std::time::Instant::now() < deadline,
            "{} never appeared",
            path.display()
        );
        std::thread::sleep(Duration::from_millis(2));
    }
}

#[test]
fn a_sweep_file_s_mistakes_are_refused_before_anything_runs() {
    let dir = scratch("sweep-bad");
    let write = |name: &str, body: &str| {
        let path = dir.join(name);
        std::fs::write(
            &path,
            format!(
                "name = \"bad\"\ncampaign = \"{ROOT}/tests/sweeps/tiny.toml\"\nseeds = [1, 2]\n{body}"
            ),
        )
        .unwrap();
        path.display().to_string()
    };
    let cases = [
        (
            write(
                "key.toml",
                "[[axis]]\nkey = \"tail.colour\"\nvalues = [1]\n",
            ),
            "tail.colour: no such key",
        ),
        (
            write(
                "value.toml",
                "[[axis]]\nkey = \"tail.end_mass_g\"\nvalues = [4, -1]\n",
            ),
            "axis tail.end_mass_g = -1: the robot file refuses it",
        ),
        (
            write(
                "twice.toml",
                "[[axis]]\nkey = \"tail.length_cm\"\nvalues = [8]\n[[axis]]\nkey = \"tail.length_cm\"\nvalues = [9]\n",
            ),
            "is given twice",
        ),
        (
            write(
                "empty.toml",
                "[[axis]]\nkey = \"tail.length_cm\"\nvalues = []\n",
            ),
            "give 1 to 1000 finite values",
        ),
        (
            write("unknown.toml", "colour = \"red\"\n"),
            "unknown field `colour`",
        ),
    ];
    for (file, needle) in &cases {
        let out = dir.join("never");
        let (code, _, err) = rig(&[
            "run",
            "--shard",
            "1/1",
            file,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(code, 2, "{file}: {err}");
        assert!(err.contains(needle), "{file}: wanted {needle:?} in {err}");
        assert!(
            err.contains(file.as_str()),
            "{file}: the file is named: {err}"
        );
        assert!(!out.exists(), "{file}: nothing ran");
    }
    // A grid whose size would overflow (7 axes of 1000 values) is refused
    // at once, by its size, before any value is checked (it had panicked
    // after 26 s of checks).
    let wide = dir.join("wide.toml");
    let mut text =
        format!("name = \"wide\"\ncampaign = \"{ROOT}/tests/sweeps/tiny.toml\"\nseeds = [1]\n");
    for key in [
        "tail.end_mass_g",
        "tail.length_cm",
        "body.mass_g",
        "body.length_cm",
        "body.width_cm",
        "body.yaw_inertia_g_cm2",
        "tail.spar_mass_g",
    ] {
        let values: Vec<String> = (0..1000)
            .map(|i| format!("{}", 1.0 + f64::from(i) * 1e-3))
            .collect();
        text.push_str(&format!(
            "[[axis]]\nkey = \"{key}\"\nvalues = [{}]\n",
            values.join(",")
        ));
    }
    std::fs::write(&wide, text).unwrap();
    let (code, _, err) = rig(&[
        "sweep",
        "plan",
        wide.to_str().unwrap(),
        "--out",
        dir.join("p").to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("more than 100000 cells"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    // Seeds: duplicates and an upside-down range.
    for (seeds, needle) in [
        ("[1, 1]", "distinct seeds"),
        ("{ first = 5, last = 1 }", "first <= last"),
    ] {
        let path = dir.join("seeds.toml");
        std::fs::write(
            &path,
            format!(
                "name = \"bad\"\ncampaign = \"{ROOT}/tests/sweeps/tiny.toml\"\nseeds = {seeds}\n"
            ),
        )
        .unwrap();
        let (code, _, err) = rig(&[
            "sweep",
            "plan",
            path.to_str().unwrap(),
            "--out",
            dir.join("p").to_str().unwrap(),
        ]);
        assert_eq!(code, 2, "{err}");
        assert!(err.contains(needle), "{seeds}: {err}");
    }
    std::fs::remove_dir_all(dir).ok();
}

/// The sweeps committed under reports/sweeps/ are what the code gives now:
/// a sample of their cells (one shard of each, cells spread over the grid)
/// is run again and its rows of the committed cells.csv must be the same,
/// byte for byte. Regenerate with `rig sweep run sweeps/<name>.toml` and copy
/// its merged/ folder over reports/sweeps/<name>/.
#[test]
fn the_committed_sweeps_are_current_for_a_sample_of_their_cells() {
    let dir = scratch("sweep-committed");
    for (name, shard) in [("tail-design", "1/36"), ("paper-seeds", "7/20")] {
        let out = dir.join(name);
        let (code, _, err) = rig(&[
            "run",
            "--shard",
            shard,
            &format!("sweeps/{name}.toml"),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{err}");
        let merged = dir.join(format!("{name}-merged"));
        let (code, _, err) = merge(&[&out], &merged);
        assert_eq!(code, 2, "only a sample: {err}");
        let fresh = std::fs::read_to_string(merged.join("cells.csv")).unwrap();
        let committed = std::fs::read_to_string(
            Path::new(ROOT).join(format!("reports/sweeps/{name}/cells.csv")),
        )
        .unwrap();
        let rows: Vec<&str> = fresh.lines().skip(1).collect();
        assert!(!rows.is_empty());
        for row in rows {
            assert!(
                committed.lines().any(|c| c == row),
                "reports/sweeps/{name}/cells.csv lacks the row the code gives now: {row}"
            );
        }
    }
    std::fs::remove_dir_all(dir).ok();
}

/// Regression: a shard killed after a cell's run folder was made but
/// before its journal began could never be run again ("the journal does
/// not begin with run_started"); such a folder is now set aside, kept, and
/// the cell run anew.
#[test]
fn a_cell_killed_before_its_journal_began_is_run_anew() {
    let dir = scratch("sweep-unbegun");
    let stillborn = dir.join("small/cells/cell-00001/tiny-20261217T000000Z-dead");
    std::fs::create_dir_all(&stillborn).unwrap();
    std::fs::write(stillborn.join("journal.jsonl"), "").unwrap();
    let (code, _, err) = shard(1, 8, &dir);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("cell-00001 (1 of 1) ran"), "{err}");
    assert!(
        dir.join("small/cells/cell-00001/abandoned-tiny-20261217T000000Z-dead/journal.jsonl")
            .is_file(),
        "the dead folder is kept, set aside"
    );
    std::fs::remove_dir_all(dir).ok();
}

/// The one run folder (not set aside) in a cell's folder.
fn only_run(cell: &Path) -> PathBuf {
    let runs: Vec<PathBuf> = std::fs::read_dir(cell)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_dir() && !p.is_symlink())
        .filter(|p| {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            !name.starts_with("damaged-") && !name.starts_with("abandoned-")
        })
        .collect();
    assert_eq!(runs.len(), 1, "{runs:?}");
    runs[0].clone()
}

#[test]
fn cells_left_as_a_power_cut_could_leave_them_are_checked_and_run_again() {
    // A cell's run is synced once, at its end, and then marked done: what a
    // power cut before the mark can leave is a run whole but unmarked, a
    // data file missing, a journal garbled or cut short. Each is found
    // when the shard runs again, and the merge is that of a clean run.
    let dir = scratch("sweep-power-cut");
    let clean = merged_in_one_process(&dir);

    let cut = dir.join("cut");
    let (code, _, err) = shard(1, 1, &cut);
    assert_eq!(code, 0, "{err}");
    let cell = |n: usize| cut.join(format!("small/cells/cell-{n:05}"));
    for n in 1..=6 {
        std::fs::remove_file(cell(n).join("done.json")).unwrap();
    }
    // 1: whole, only the mark lost. 2: a trial's telemetry lost.
    let whole = only_run(&cell(1));
    let run2 = only_run(&cell(2));
    let trial = files_under(&run2)
        .into_keys()
        .find(|p| {
            p.to_string_lossy().contains("trial-") && p.extension().is_some_and(|e| e == "csv")
        })
        .expect("a trial file");
    std::fs::remove_file(run2.join(trial)).unwrap();
    // 3: a journal line in the middle garbled. 4: the journal cut short.
    let journal3 = only_run(&cell(3)).join("journal.jsonl");
    let text = std::fs::read_to_string(&journal3).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let mut garbled: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    garbled[lines.len() / 2] = "\0".repeat(40);
    std::fs::write(&journal3, garbled.join("\n") + "\n").unwrap();
    let journal4 = only_run(&cell(4)).join("journal.jsonl");
    let text = std::fs::read(&journal4).unwrap();
    std::fs::write(&journal4, &text[..text.len() / 3]).unwrap();

    // 5: its mark names a link to another cell's run. 6: a FIFO where a
    // trial's telemetry was (reading it would never end).
    let run5 = only_run(&cell(5));
    std::os::unix::fs::symlink(only_run(&cell(7)), cell(5).join("elsewhere")).unwrap();
    std::fs::write(cell(5).join("done.json"), r#"{"run": "elsewhere"}"#).unwrap();
    let run6 = only_run(&cell(6));
    let trial6 = files_under(&run6)
        .into_keys()
        .find(|p| {
            p.to_string_lossy().contains("trial-") && p.extension().is_some_and(|e| e == "csv")
        })
        .unwrap();
    std::fs::remove_file(run6.join(&trial6)).unwrap();
    let made = Command::new("mkfifo")
        .arg(run6.join(&trial6))
        .status()
        .unwrap();
    assert!(made.success());

    let (code, _, err) = shard(1, 1, &cut);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("cell-00001 (1 of 8) finished before"), "{err}");
    assert!(err.contains("cell-00005 (5 of 8) finished before"), "{err}");
    assert_eq!(only_run(&cell(5)), run5, "its own whole run, marked");
    assert!(err.contains("cell-00006 (6 of 8) ran"), "{err}");
    assert_eq!(
        only_run(&cell(1)),
        whole,
        "the whole run is kept and marked"
    );
    for n in [2, 3] {
        assert!(
            err.contains(&format!("cell-{n:05} ({n} of 8) ran")),
            "{err}"
        );
        let kept = std::fs::read_dir(cell(n)).unwrap().any(|e| {
            e.unwrap()
                .file_name()
                .to_string_lossy()
                .starts_with("damaged-")
        });
        assert!(
            kept,
            "cell {n}: the damaged run is kept, set aside: {err} {:?}",
            std::fs::read_dir(cell(n))
                .unwrap()
                .map(|e| e.unwrap().file_name())
                .collect::<Vec<_>>()
        );
    }
    for n in 1..=6 {
        assert!(cell(n).join("done.json").is_file(), "cell {n} marked");
    }
    let (code, _, err) = merge(&[&cut], &dir.join("merged-cut"));
    assert_eq!(code, 0, "{err}");
    assert!(
        files_under(&dir.join("merged-cut")) == files_under(&clean),
        "the merge of the mended cells is that of a clean run"
    );
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn a_shard_killed_in_a_local_sweep_is_run_once_more_and_merges_as_one_process() {
    // Shard 2 of 4 (cells 2 and 6) is killed part-way through its second
    // cell, as a node failure would; `rig sweep run` runs it once more
    // (cell 2 finished before, cell 6 goes on from its journal), and the
    // merge is byte for byte that of the sweep in one process.
    let dir = scratch("sweep-local-retry");
    let whole = merged_in_one_process(&dir);

    let out = dir.join("local");
    let killer = {
        let out = out.clone();
        std::thread::spawn(move || {
            let cell = out.join("small/cells/cell-00006");
            kill_shard_in_cell("2/4", &out, &cell, Duration::from_secs(300));
        })
    };
    let (code, _, err) = rig(&[
        "sweep",
        "run",
        SWEEP,
        "--shards",
        "4",
        "--max-running",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    killer.join().expect("the shard was killed in its cell");
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("shards [2] failed: running them once more"),
        "{err}"
    );
    let log = std::fs::read_to_string(out.join("small/logs/shard-2-of-4.log")).unwrap();
    let (first, second) = log
        .split_once("shard 2 of 4 failed; running it once more")
        .expect("both goes in the shard's log");
    assert!(
        first.contains("cell-00002 (1 of 2) ran") && !first.contains("cell-00006 (2 of 2) ran"),
        "the first go was killed in cell 6: {log}"
    );
    assert!(
        second.contains("cell-00002 (1 of 2) finished before")
            && second.contains("cell-00006 (2 of 2) ran"),
        "the second go did only what was left: {log}"
    );
    assert!(
        files_under(&out.join("small/merged")) == files_under(&whole),
        "the merge after the retry is that of one process"
    );
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn the_same_shard_started_twice_is_refused_without_touching_the_first() {
    // The first process is stopped part-way through its cell; the second,
    // the same shard in the same folder, is refused at that cell and sets
    // nothing aside; the first, let go on, finishes and merges as one
    // process.
    let dir = scratch("sweep-twice");
    let whole = merged_in_one_process(&dir);
    let out = dir.join("twice");
    let mut first = Command::new(env!("CARGO_BIN_EXE_rig"))
        .args(["run", "--shard", "1/4", SWEEP, "--out"])
        .arg(&out)
        .current_dir(ROOT)
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let cell = out.join("small/cells/cell-00001");
    let pid = stop_shard_in_cell("1/4", &out, &cell, Duration::from_secs(300));
    let (code, _, err) = shard(1, 4, &out);
    let _ = nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGCONT);
    assert_ne!(code, 0, "{err}");
    assert!(
        err.contains("another process is working on this cell"),
        "{err}"
    );
    let set_aside = std::fs::read_dir(&cell).unwrap().any(|e| {
        let name = e.unwrap().file_name().to_string_lossy().into_owned();
        name.starts_with("damaged-") || name.starts_with("abandoned-")
    });
    assert!(!set_aside, "nothing of the first process's set aside");
    assert!(first.wait().unwrap().success());
    for k in 2..=4 {
        let (code, _, err) = shard(k, 4, &out);
        assert_eq!(code, 0, "{err}");
    }
    let (code, _, err) = merge(&[&out], &dir.join("merged-twice"));
    assert_eq!(code, 0, "{err}");
    assert!(files_under(&dir.join("merged-twice")) == files_under(&whole));
    std::fs::remove_dir_all(dir).ok();
}
