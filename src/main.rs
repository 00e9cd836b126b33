//! The `raymap` command-line tool: inspect, render and compare scenes.
//!
//! Machine-readable output (`--json`) goes to stdout; progress and logs go to stderr.
//! Exit status: 0 on success, 1 when a file or path is the problem (an input missing or
//! malformed, an output that cannot be written as named), 2 when the flags are (an
//! unknown flag, a missing argument, a value out of range, flags that contradict each
//! other or the scene), 141 when stdout was closed before everything was written (a pipe
//! whose reader stopped early, as `| head` does; nothing is reported then).

mod cli;

use std::io::Write;
use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let args = match cli::Cli::try_parse() {
        Ok(a) => a,
        Err(e) => {
            // Help and version are not errors.
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    match cli::run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e)
            if e.downcast_ref::<cli::StdoutError>()
                .is_some_and(cli::StdoutError::is_broken_pipe) =>
        {
            ExitCode::from(141)
        }
        Err(e) => {
            // Nowhere to report a failure to write this.
            let _ = writeln!(std::io::stderr(), "raymap: error: {}", one_line(&e));
            ExitCode::from(if cli::is_usage_error(&e) { 2 } else { 1 })
        }
    }
}

/// The error and its causes on one line, leaving out causes whose text the message already
/// contains (the library's errors quote their source). Line breaks inside a message (some
/// decoders end theirs with one) become spaces.
fn one_line(e: &anyhow::Error) -> String {
    let mut msg = String::new();
    for cause in e.chain() {
        let text = cause
            .to_string()
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty())
            .collect::<Vec<_>>()
            .join(" ");
        if msg.contains(&text) {
            continue;
        }
        if !msg.is_empty() {
            msg.push_str(": ");
        }
        msg.push_str(&text);
    }
    msg
}
