//! Console output that never panics: results go to stdout, messages to stderr.
//!
//! `println!` and `eprintln!` panic when a write fails — a pipe closed early
//! (`raymap info … --json | head`), a full disk. Results written with [`outln!`] or
//! [`out!`] return a [`StdoutError`] instead, which `main` turns into an exit status;
//! messages written with [`errln!`] are dropped when stderr cannot take them, since there
//! is nowhere left to report that.

use std::fmt;
use std::io::{self, Write};

/// Writing a result to stdout failed.
#[derive(Debug)]
pub struct StdoutError(pub io::Error);

impl StdoutError {
    /// True when the reader of stdout went away (a closed pipe): not worth a message.
    #[must_use]
    pub fn is_broken_pipe(&self) -> bool {
        self.0.kind() == io::ErrorKind::BrokenPipe
    }
}

impl fmt::Display for StdoutError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "writing to stdout: {}", self.0)
    }
}

impl std::error::Error for StdoutError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(&self.0)
    }
}

/// Writes `args` to stdout and flushes it.
pub fn write_stdout(args: fmt::Arguments<'_>) -> Result<(), StdoutError> {
    let mut out = io::stdout().lock();
    out.write_fmt(args)
        .and_then(|()| out.flush())
        .map_err(StdoutError)
}

/// Writes `args` and a newline to stderr, ignoring a failure.
pub fn write_stderr(args: fmt::Arguments<'_>) {
    let _ = writeln!(io::stderr().lock(), "{args}");
}

/// `print!` to stdout, returning early with a [`StdoutError`] when the write fails.
macro_rules! out {
    ($($arg:tt)*) => {
        $crate::cli::console::write_stdout(format_args!($($arg)*))?
    };
}

/// `println!` to stdout, returning early with a [`StdoutError`] when the write fails.
macro_rules! outln {
    ($($arg:tt)*) => {
        $crate::cli::console::write_stdout(format_args!("{}\n", format_args!($($arg)*)))?
    };
}

/// `eprintln!` that ignores a failed write.
macro_rules! errln {
    ($($arg:tt)*) => {
        $crate::cli::console::write_stderr(format_args!($($arg)*))
    };
}
