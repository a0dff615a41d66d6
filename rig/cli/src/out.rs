//! Where the command line's text goes: standard output and standard error,
//! written so that a reader who went away (a closed pipe, a closed
//! terminal) costs nothing but the text. The `println!`, `print!` and
//! `eprintln!` of this crate (in `lib.rs`) come here.

use std::io::Write;

/// Write to standard output; a failed write is dropped.
pub(crate) fn stdout(args: std::fmt::Arguments) {
    let _ = std::io::stdout().lock().write_fmt(args);
}

/// Write to standard error; a failed write is dropped.
pub(crate) fn stderr(args: std::fmt::Arguments) {
    let _ = std::io::stderr().lock().write_fmt(args);
}
