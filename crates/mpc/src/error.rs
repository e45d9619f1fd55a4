//! Errors for ill-posed input (dimension mismatches, bad weights, unsolvable set-ups).
//!
//! A controller step that cannot find a plan is *not* an error: it is reported as a
//! [`feasible_vocab::StepMode`] in the step report. `Err` is reserved for input that makes the problem
//! meaningless.

use thiserror::Error;

/// Everything that can be wrong with the data handed to this crate.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum MpcError {
    /// A matrix or vector has the wrong shape.
    #[error("feasible-mpc: `{what}` has dimension {got}, expected {expected}")]
    Dimension {
        /// Which argument/field.
        what: &'static str,
        /// Expected size (rows, length or rows*cols).
        expected: usize,
        /// Size received.
        got: usize,
    },
    /// A value is out of its admissible range (e.g. `mu` outside (0, 1]).
    #[error("feasible-mpc: `{what}` is invalid: {why}")]
    Invalid {
        /// Which argument/field.
        what: &'static str,
        /// Human-readable fault.
        why: String,
    },
    /// A numerical construction (DARE, Lyapunov, Cholesky, LP) did not succeed.
    #[error("feasible-mpc: {what} failed: {why}")]
    Numerical {
        /// Which construction.
        what: &'static str,
        /// Human-readable fault.
        why: String,
    },
}

/// Check a length, naming the argument in the error.
pub(crate) fn check_len(what: &'static str, got: usize, expected: usize) -> Result<(), MpcError> {
    if got == expected {
        Ok(())
    } else {
        Err(MpcError::Dimension {
            what,
            expected,
            got,
        })
    }
}
