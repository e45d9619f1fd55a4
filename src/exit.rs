//! Exit codes shared by both binaries (see DESIGN.md, "Interfaces").

use std::process::ExitCode;

/// Success.
pub const OK: u8 = 0;
/// The run finished but its expectations failed.
pub const EXPECTATIONS_FAILED: u8 = 1;
/// Bad input: the message names the file, the field and what was wrong.
pub const BAD_INPUT: u8 = 2;
/// The run was aborted by a fault (a role died, a peer was lost, Ctrl-C).
pub const ABORTED: u8 = 3;

/// An error that knows its exit code.
#[derive(Debug)]
pub struct Failure {
    /// Exit code to return.
    pub code: u8,
    /// The error, printed on one line.
    pub error: anyhow::Error,
}

impl Failure {
    /// Bad input (exit code 2).
    pub fn bad_input(error: impl Into<anyhow::Error>) -> Self {
        Self {
            code: BAD_INPUT,
            error: error.into(),
        }
    }

    /// A run aborted by a fault (exit code 3).
    pub fn aborted(error: impl Into<anyhow::Error>) -> Self {
        Self {
            code: ABORTED,
            error: error.into(),
        }
    }
}

/// Prints a failure as one line on stderr (`<program>: <error: cause: cause>`)
/// and returns its exit code.
pub fn report(program: &str, result: Result<u8, Failure>) -> ExitCode {
    match result {
        Ok(code) => ExitCode::from(code),
        Err(failure) => {
            // One line, whatever the error: causes joined by ": ", the lines of one
            // cause (several errors of one file) by "; ".
            let chain: Vec<String> = failure
                .error
                .chain()
                .map(|e| {
                    let text = e.to_string();
                    let lines: Vec<&str> = text
                        .lines()
                        .map(str::trim)
                        .filter(|l| !l.is_empty())
                        .collect();
                    lines.join("; ")
                })
                .collect();
            let text = chain.join(": ");
            eprintln!("{program}: {text}");
            ExitCode::from(failure.code)
        }
    }
}
