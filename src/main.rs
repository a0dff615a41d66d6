//! The `rig` binary: a thin shell over `rig-cli`, which owns the commands.

fn main() -> std::process::ExitCode {
    rig_cli::main()
}
