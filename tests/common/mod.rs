//! Helpers the integration tests share: run the built binary from the
//! repository's root, make a scratch folder, find a run's directory and read
//! its journal, drive a daemon ([`daemon`]) and an emulated robot on a PTY
//! ([`emulator`]), find the Python of the interop environment. Each test
//! binary uses
//! some of them, hence the allow.
#![allow(dead_code)]

pub mod daemon;
pub mod emulator;

use rig_campaign::record::{Journal, RecordError};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// The repository's root (where the fixtures and protocols are).
pub const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// `rig ARGS` from the root: exit code, standard output, standard error.
pub fn rig(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_rig"))
        .args(args)
        .current_dir(ROOT)
        .output()
        .expect("the rig binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// The rig binary as a command to set up further, from the root.
pub fn rig_command() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_rig"));
    c.current_dir(ROOT);
    c
}

/// A fresh, empty scratch folder for this test process.
pub fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rig-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The single run directory under `out`.
pub fn only_dir(out: &Path) -> PathBuf {
    let dirs: Vec<PathBuf> = std::fs::read_dir(out)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(dirs.len(), 1, "{dirs:?}");
    dirs[0].clone()
}

/// A run's journal, read through the typed record (empty while the run
/// has not written one; a damaged journal fails the test).
pub fn journal(dir: &Path) -> Journal {
    match Journal::read(dir) {
        Ok(j) => j,
        Err(RecordError::NotARun(_)) => Journal {
            entries: Vec::new(),
            torn: None,
        },
        Err(e) => panic!("{e}"),
    }
}

/// The trial indices a run's journal holds, sorted.
pub fn trial_indices(dir: &Path) -> Vec<usize> {
    let mut t: Vec<usize> = journal(dir).trials().iter().map(|t| t.trial).collect();
    t.sort();
    t
}

/// The Python of the virtual environment `scripts/interop/setup.sh` makes
/// (`target/interop-venv`, or `RIG_INTEROP_PYTHON`) if it imports
/// `modules` (`"digi.xbee, serial"`), or why not.
pub fn interop_python(modules: &str) -> Result<PathBuf, String> {
    let python = std::env::var_os("RIG_INTEROP_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(ROOT).join("target/interop-venv/bin/python"));
    if !python.exists() {
        return Err(format!(
            "{} does not exist; run scripts/interop/setup.sh to install {modules}",
            python.display()
        ));
    }
    let imports = Command::new(&python)
        .args(["-c", &format!("import {modules}")])
        .stderr(Stdio::null())
        .status()
        .map_err(|e| format!("{} does not run: {e}", python.display()))?;
    if !imports.success() {
        return Err(format!(
            "{} cannot import {modules}; run scripts/interop/setup.sh",
            python.display()
        ));
    }
    Ok(python)
}

/// Whether `.ci/run` asked for the checks that need the interop
/// environment (`RIG_REQUIRE_INTEROP=1`): then a missing one fails.
pub fn interop_required() -> bool {
    std::env::var_os("RIG_REQUIRE_INTEROP").is_some_and(|v| v == "1")
}

/// Say on the terminal that `test` was skipped and why, or fail it when
/// `.ci/run` requires the interop checks ([`skip_or_fail_unless`]).
pub fn skip_or_fail(test: &str, why: &str) {
    skip_or_fail_unless("RIG_REQUIRE_INTEROP", test, why);
}

/// Say on the terminal that `test` was skipped and why, or fail it when
/// `.ci/run` requires the check by setting `required` to 1. Straight to
/// the terminal: the harness captures `eprintln!` of a passing test, and a
/// skip must be seen.
pub fn skip_or_fail_unless(required: &str, test: &str, why: &str) {
    if std::env::var_os(required).is_some_and(|v| v == "1") {
        panic!("{test}: {required}=1 but {why}");
    }
    let _ = writeln!(std::io::stderr(), "{test}: SKIPPED: {why}");
}

/// The Python to use for `test`, or `None` after saying it was skipped;
/// under `RIG_REQUIRE_INTEROP=1` (set by `.ci/run`) a missing one fails.
pub fn python_or_skip(test: &str, modules: &str) -> Option<PathBuf> {
    match interop_python(modules) {
        Ok(python) => Some(python),
        Err(why) => {
            skip_or_fail(test, &why);
            None
        }
    }
}

/// Every file under `dir` with its bytes, by its path relative to `dir`:
/// two folders' trees compared file for file.
pub fn files_under(dir: &Path) -> std::collections::BTreeMap<PathBuf, Vec<u8>> {
    let mut out = std::collections::BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else {
                let bytes = std::fs::read(&path).unwrap();
                out.insert(path.strip_prefix(dir).unwrap().to_path_buf(), bytes);
            }
        }
    }
    out
}

/// The process id of the running `rig run --shard SHARD …` whose command
/// line names `out`, if there is one now.
fn shard_process(shard: &str, out: &Path) -> Option<i32> {
    let out = out.to_string_lossy();
    std::fs::read_dir("/proc").ok()?.find_map(|entry| {
        let entry = entry.ok()?;
        let pid: i32 = entry.file_name().to_str()?.parse().ok()?;
        let cmdline = std::fs::read(entry.path().join("cmdline")).ok()?;
        let args: Vec<String> = cmdline
            .split(|b| *b == 0)
            .map(|a| String::from_utf8_lossy(a).into_owned())
            .collect();
        let at = args.iter().position(|a| a == "--shard")?;
        (args.get(at + 1).is_some_and(|k| k == shard) && args.iter().any(|a| a.contains(&*out)))
            .then_some(pid)
    })
}

/// Stop (SIGSTOP) the shard process `rig run --shard SHARD` writing under
/// `out` part-way through the cell in `cell`: from the moment it appears it
/// is let run a millisecond at a time (SIGSTOP, SIGCONT) until that cell's
/// journal has begun, so it cannot finish before. Returns it, stopped.
/// Panics after `within` if the shard never appears or never reaches the
/// cell.
pub fn stop_shard_in_cell(
    shard: &str,
    out: &Path,
    cell: &Path,
    within: std::time::Duration,
) -> nix::unistd::Pid {
    use nix::sys::signal::{Signal, kill};
    use nix::unistd::Pid;
    let deadline = std::time::Instant::now() + within;
    let pid = loop {
        if let Some(pid) = shard_process(shard, out) {
            break Pid::from_raw(pid);
        }
        assert!(
            std::time::Instant::now() < deadline,
            "shard {shard} under {} never started",
            out.display()
        );
        std::thread::sleep(std::time::Duration::from_millis(1));
    };
    let began = || {
        std::fs::read_dir(cell)
            .into_iter()
            .flatten()
            .flatten()
            .any(|e| std::fs::metadata(e.path().join("journal.jsonl")).is_ok_and(|m| m.len() > 0))
    };
    loop {
        let _ = kill(pid, Signal::SIGSTOP);
        if began() {
            return pid;
        }
        assert!(
            std::time::Instant::now() < deadline,
            "shard {shard} never began {}",
            cell.display()
        );
        let _ = kill(pid, Signal::SIGCONT);
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
}

/// Kill the shard process `rig run --shard SHARD` writing under `out`
/// (SIGKILL, as a node failure or the OOM killer would), part-way through
/// the cell in `cell` ([`stop_shard_in_cell`]).
pub fn kill_shard_in_cell(shard: &str, out: &Path, cell: &Path, within: std::time::Duration) {
    use nix::sys::signal::{Signal, kill};
    let pid = stop_shard_in_cell(shard, out, cell, within);
    let _ = kill(pid, Signal::SIGKILL);
    let _ = kill(pid, Signal::SIGCONT);
}
