//! `rig emulate robot --pty` (or `dyno`) as a child process for tests:
//! started from the repository's root with extra options, its PTY path read
//! from the first line of its output, killed when dropped.

use super::ROOT;
use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};

/// The emulator as a child process, killed when dropped.
pub struct Emulator {
    child: Child,
    /// The PTY a client opens.
    pub path: String,
}

impl Drop for Emulator {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// `rig emulate robot --pty --seed 5 EXTRA…`.
pub fn emulator(extra: &[&str]) -> Emulator {
    emulate("robot", extra)
}

/// `rig emulate DEVICE --pty --seed 5 EXTRA…`.
pub fn emulate(device: &str, extra: &[&str]) -> Emulator {
    let mut child = Command::new(env!("CARGO_BIN_EXE_rig"))
        .args(["emulate", device, "--pty", "--seed", "5"])
        .args(extra)
        .current_dir(ROOT)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("rig runs");
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .expect("the PTY path on the first line");
    let path = line.trim().to_string();
    assert!(path.starts_with("/dev/"), "{path:?}");
    Emulator { child, path }
}
