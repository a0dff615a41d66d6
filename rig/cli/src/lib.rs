//! `rig-cli`: the top of the flow. Parses the command line with clap, calls
//! the library crates, prints tables or JSON, and turns errors into one-line
//! messages and the exit codes of DESIGN.md (0 all passed, 1 a campaign ran
//! but something fell outside its limits, 2 usage or runtime error).

// The command line's own printing macros, ahead of every module: like the
// standard ones, but a closed pipe (`rig run ... | head`) or a closed
// terminal ends the output quietly instead of panicking, and the command
// goes on to its end (a run's data is never cut short by its printing).
macro_rules! println {
    () => { $crate::out::stdout(format_args!("\n")) };
    ($($arg:tt)*) => { $crate::out::stdout(format_args!("{}\n", format_args!($($arg)*))) };
}
macro_rules! print {
    ($($arg:tt)*) => { $crate::out::stdout(format_args!($($arg)*)) };
}
macro_rules! eprintln {
    ($($arg:tt)*) => { $crate::out::stderr(format_args!("{}\n", format_args!($($arg)*))) };
}

mod calibrate_cmd;
mod compare_cmd;
mod daemon_cmd;
mod emulate_cmd;
mod model_cmd;
mod out;
mod replay_cmd;
mod run_cmd;
mod signals;
mod sweep_cmd;
mod sweep_local;
mod sweep_slurm;
mod table;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Hardware-in-the-loop test rig and dynamometer harness for small tailed
/// legged robots.
#[derive(Debug, Parser)]
#[command(
    name = "rig",
    version,
    about = "Hardware-in-the-loop test rig and dynamometer harness for small tailed legged robots",
    long_about = None,
    after_help = "Exit codes: 0 everything ran and held its limits; 1 a campaign ran but its data fell outside a limit (or `rig compare --fail-if-worse` found a regression); 2 a usage, input or runtime error (the message names the file, line and key).\nThe run directory, its files and columns: docs/run-directory.md."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run a study of the tail–body model (the paper's section III).
    #[command(subcommand)]
    Model(model_cmd::ModelCommand),
    /// Run a campaign of protocols on a station.
    Run(run_cmd::RunArgs),
    /// Check a campaign or station file without running it.
    Check(run_cmd::CheckArgs),
    /// Fit a robot file's declared unknowns on the twin to measured means.
    Calibrate(calibrate_cmd::CalibrateArgs),
    /// Write the lab report of a run directory (report.md, report.html).
    Report(run_cmd::ReportArgs),
    /// Compare two runs' results: difference, 95 % interval, Welch, Holm.
    Compare(compare_cmd::CompareArgs),
    /// Play a capture of the robot link back and compare the journals.
    Replay(replay_cmd::ReplayArgs),
    /// Queue campaigns behind a local HTTP API.
    Daemon(daemon_cmd::DaemonArgs),
    /// Submit a campaign to the daemon.
    Submit(daemon_cmd::SubmitArgs),
    /// Show the daemon's campaigns, or one.
    Status(daemon_cmd::JobArgs),
    /// Cancel a campaign (the robot is stopped first).
    Cancel(daemon_cmd::OneJobArgs),
    /// Follow a campaign's progress in the terminal.
    Watch(daemon_cmd::OneJobArgs),
    /// Serve an emulated device that speaks the real one's bytes.
    #[command(subcommand)]
    Emulate(emulate_cmd::EmulateCommand),
    /// Plan a sweep of a campaign over seeds and robot parameters.
    #[command(subcommand)]
    Sweep(sweep_cmd::SweepCommand),
    /// Merge the finished cells of a sweep's shards into one table and report.
    Merge(sweep_cmd::MergeArgs),
}

/// Run the command line and return the process exit code.
pub fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            // clap prints help and version to stdout with success, and usage
            // errors to stderr; usage errors exit 2 like every other error.
            let _ = e.print();
            return if e.use_stderr() {
                ExitCode::from(2)
            } else {
                ExitCode::SUCCESS
            };
        }
    };
    let result = match cli.command {
        Command::Model(cmd) => model_cmd::run(cmd),
        Command::Emulate(cmd) => emulate_cmd::run(cmd),
        Command::Run(args) => run_cmd::run(args),
        Command::Check(args) => run_cmd::check(args),
        Command::Report(args) => run_cmd::report(args),
        Command::Compare(args) => compare_cmd::run(args),
        Command::Replay(args) => replay_cmd::run(args),
        Command::Calibrate(args) => calibrate_cmd::run(args),
        Command::Daemon(args) => daemon_cmd::daemon(args),
        Command::Submit(args) => daemon_cmd::submit(args),
        Command::Status(args) => daemon_cmd::status(args),
        Command::Cancel(args) => daemon_cmd::cancel(args),
        Command::Watch(args) => daemon_cmd::watch(args),
        Command::Sweep(cmd) => sweep_cmd::run(cmd),
        Command::Merge(args) => sweep_cmd::merge(args),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {}", one_line(&e));
            ExitCode::from(2)
        }
    }
}

/// An error and its causes on one line, outermost first.
fn one_line(e: &anyhow::Error) -> String {
    // A cause an outer message already quotes (an error that prints its
    // source) is said once, not twice.
    let mut parts: Vec<String> = Vec::new();
    for cause in e.chain().map(|c| c.to_string()) {
        if !parts.iter().any(|p| p.contains(&cause)) {
            parts.push(cause);
        }
    }
    parts.join(": ")
}

#[cfg(test)]
mod tests {
    use super::one_line;

    #[test]
    fn a_cause_already_quoted_is_said_once() {
        let io = std::io::Error::from(std::io::ErrorKind::AlreadyExists);
        let text = io.to_string();
        let e = anyhow::Error::new(io).context(format!("creating runs/x: {text}"));
        assert_eq!(one_line(&e), format!("creating runs/x: {text}"));
        let e = anyhow::anyhow!("inner").context("outer");
        assert_eq!(one_line(&e), "outer: inner");
    }
}
