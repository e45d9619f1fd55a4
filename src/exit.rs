//! Exit codes shared by both binaries (README, "Guarantees").

use std::process::ExitCode;

/// Success.
pub const OK: u8 = 0;
/// The run finished but its expectations failed.
pub const EXPECTATIONS_FAILED: u8 = 1;
/// Bad input: the message names the file, the field and what was wrong.
pub const BAD_INPUT: u8 = 2;
/// The run was aborted by a fault (a role died, a peer was lost).
pub const ABORTED: u8 = 3;
/// The run was stopped by SIGINT (128 + 2, the shell's convention).
pub const INTERRUPTED_SIGINT: u8 = 130;
/// The run was stopped by SIGTERM (128 + 15).
pub const INTERRUPTED_SIGTERM: u8 = 143;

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
            eprintln!("{program}: {}", one_line(&chain));
            ExitCode::from(failure.code)
        }
    }
}

/// Joins an error chain with ": ", leaving out a cause that the text before it already
/// holds: most errors print their source in their own message and also return it as
/// `source()`, and the reader should see each fault once.
fn one_line(chain: &[String]) -> String {
    let mut text = String::new();
    for cause in chain {
        if cause.is_empty() || text.contains(cause.as_str()) {
            continue;
        }
        if !text.is_empty() {
            text.push_str(": ");
        }
        text.push_str(cause);
    }
    text
}

#[cfg(test)]
mod tests {
    use super::one_line;

    #[test]
    fn a_cause_already_in_its_context_is_said_once() {
        let chain = [
            "plant role: step 5: plant: x became inf".to_owned(),
            "step 5: plant: x became inf".to_owned(),
            "x became inf".to_owned(),
        ];
        assert_eq!(one_line(&chain), "plant role: step 5: plant: x became inf");
        let distinct = [
            "cannot start the plant role".to_owned(),
            "No such file".to_owned(),
        ];
        assert_eq!(
            one_line(&distinct),
            "cannot start the plant role: No such file"
        );
    }
}
