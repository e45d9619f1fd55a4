//! Errors for ill-posed problems; a solve that does not converge is a status, not an error.

use thiserror::Error;

/// What is wrong with a problem, an instance or a solve's input.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum OcpError {
    /// A field has the wrong shape or an invalid value.
    #[error("field `{field}`: {reason}")]
    Field {
        /// The field, as named in the problem or the JSON instance (`B`, `u_min`, ...).
        field: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A weight that must be positive (semi)definite is not, found by a failed Cholesky.
    #[error("field `{field}`: not positive {kind} (Cholesky fails)")]
    NotDefinite {
        /// The matrix.
        field: String,
        /// `definite` or `semidefinite`.
        kind: &'static str,
    },
}

impl OcpError {
    pub(crate) fn field(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::Field {
            field: field.into(),
            reason: reason.into(),
        }
    }
}
