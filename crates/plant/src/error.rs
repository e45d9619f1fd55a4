//! Errors of the plant crate: one enum per concern.

use std::path::PathBuf;

/// A scenario's perturbation data is ill-formed (names the field or file/line/column).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SpecError {
    /// A field has a bad value.
    #[error("{field}: {reason}")]
    Field {
        /// Dotted path of the field, e.g. `plant.schedule[1].mass_kg`.
        field: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A CSV sequence file could not be parsed.
    #[error("{}:{line}:{column}: {reason}", file.display())]
    Csv {
        /// The file.
        file: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column (character) where the bad field starts.
        column: usize,
        /// What is wrong.
        reason: String,
    },
    /// A file could not be read.
    #[error("{}: cannot read: {reason}", file.display())]
    Io {
        /// The file.
        file: PathBuf,
        /// The operating system's message.
        reason: String,
    },
}

impl SpecError {
    /// Prefixes a field path with its container (`plant.disturbance[2]`).
    pub fn within(self, prefix: &str) -> SpecError {
        match self {
            SpecError::Field { field, reason } if !field.starts_with("plant.") => {
                SpecError::Field {
                    field: format!("{prefix}.{field}"),
                    reason,
                }
            }
            other => other,
        }
    }
}

/// A plant cannot be built or stepped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlantError {
    /// The control vector has the wrong length.
    #[error("plant `{plant}`: control has {got} entries, expected {expected}")]
    InputDimension {
        /// Plant name.
        plant: &'static str,
        /// Received length.
        got: usize,
        /// Expected length.
        expected: usize,
    },
    /// The state vector has the wrong length.
    #[error("plant `{plant}`: state has {got} entries, expected {expected}")]
    StateDimension {
        /// Plant name.
        plant: &'static str,
        /// Received length.
        got: usize,
        /// Expected length.
        expected: usize,
    },
    /// A control entry is NaN or infinite.
    #[error("plant `{plant}`: control u[{index}] = {value} is not finite")]
    NonFiniteInput {
        /// Plant name.
        plant: &'static str,
        /// Index of the entry.
        index: usize,
        /// The value.
        value: f64,
    },
    /// The state became NaN or infinite (the integration diverged).
    #[error("plant `{plant}`: state x[{index}] became {value} at t = {t} s (diverged)")]
    NonFiniteState {
        /// Plant name.
        plant: &'static str,
        /// Index of the entry.
        index: usize,
        /// The value.
        value: f64,
        /// Simulated time.
        t: f64,
    },
    /// The controller period is not a positive finite number.
    #[error("plant `{plant}`: period {period_s} s must be finite and > 0")]
    BadPeriod {
        /// Plant name.
        plant: &'static str,
        /// The period.
        period_s: f64,
    },
    /// A configuration value is wrong.
    #[error("plant `{plant}`: {field}: {reason}")]
    Config {
        /// Plant name.
        plant: &'static str,
        /// Field at fault.
        field: String,
        /// What is wrong.
        reason: String,
    },
    /// A perturbation spec is wrong.
    #[error(transparent)]
    Spec(#[from] SpecError),
    /// The dynamics model failed.
    #[error("plant `{plant}`: dynamics: {reason}")]
    Dynamics {
        /// Plant name.
        plant: &'static str,
        /// The model's message.
        reason: String,
    },
}
