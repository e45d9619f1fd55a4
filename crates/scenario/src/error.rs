//! Errors of scenario loading: every one names the file, the line and column,
//! the field and what was wrong.

use std::fmt;
use std::path::{Path, PathBuf};

/// A position in a scenario file (`file:line:column`, 1-based).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Location {
    /// The scenario file.
    pub file: PathBuf,
    /// 1-based line.
    pub line: usize,
    /// 1-based column, counted in characters.
    pub column: usize,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}:{}", self.file.display(), self.line, self.column)
    }
}

/// Why a scenario file was rejected.
///
/// Parse-time variants (`Syntax`, `UnknownField`, `MissingField`, `UnknownVariant`,
/// `WrongType`, `BadValue`) come from reading the TOML into the schema; the others
/// from validating the parsed values. `field` is the dotted key path
/// (`controller.mu`, `model.A[1]`).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{}: cannot read the scenario file: {source}", file.display())]
    Read {
        /// The scenario file.
        file: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The text is not valid TOML.
    #[error("{at}: `{field}`: TOML syntax error: {message}")]
    Syntax {
        /// Where.
        at: Location,
        /// The key being parsed, if any (empty at top level).
        field: String,
        /// What the TOML parser expected.
        message: String,
    },
    /// A key that the schema does not have.
    #[error("{at}: `{field}`: unknown field: {message}")]
    UnknownField {
        /// Where.
        at: Location,
        /// The unknown key's path.
        field: String,
        /// The accepted keys.
        message: String,
    },
    /// A required key is absent.
    #[error("{at}: `{field}`: missing field")]
    MissingField {
        /// Where (the table that lacks the key).
        at: Location,
        /// The missing key's path.
        field: String,
    },
    /// A string that is not one of the accepted words (algorithm, plant kind, ...).
    #[error("{at}: `{field}`: {message}")]
    UnknownVariant {
        /// Where.
        at: Location,
        /// The key's path.
        field: String,
        /// The given word and the accepted ones.
        message: String,
    },
    /// A value of the wrong TOML type (a string where a number belongs, ...).
    #[error("{at}: `{field}`: wrong type: {message}")]
    WrongType {
        /// Where.
        at: Location,
        /// The key's path.
        field: String,
        /// What was found and what was expected.
        message: String,
    },
    /// A value the schema cannot accept in shape (ragged matrix, bad count range, ...).
    #[error("{at}: `{field}`: {message}")]
    BadValue {
        /// Where.
        at: Location,
        /// The key's path.
        field: String,
        /// The fault.
        message: String,
    },
    /// A number outside its allowed range (`mu` not in (0, 1], `dt <= 0`, `horizon < 1`, ...).
    #[error("{at}: `{field}`: {message}")]
    OutOfRange {
        /// Where.
        at: Location,
        /// The key's path.
        field: String,
        /// The range and the value.
        message: String,
    },
    /// Vector or matrix sizes that do not agree with the model.
    #[error("{at}: `{field}`: dimension mismatch: {message}")]
    Dimension {
        /// Where.
        at: Location,
        /// The key's path.
        field: String,
        /// Expected and found sizes.
        message: String,
    },
    /// A weight matrix that is not symmetric positive definite.
    #[error("{at}: `{field}`: not positive definite: {message}")]
    NotPositiveDefinite {
        /// Where.
        at: Location,
        /// The key's path.
        field: String,
        /// The fault.
        message: String,
    },
    /// An initial or target state outside the declared limits.
    #[error("{at}: `{field}`: outside the constraints: {message}")]
    OutsideConstraints {
        /// Where.
        at: Location,
        /// The key's path.
        field: String,
        /// Which component and which bound.
        message: String,
    },
    /// A referenced file (URDF, CSV) does not exist.
    #[error("{at}: `{field}`: file not found: {}", path.display())]
    MissingFile {
        /// Where.
        at: Location,
        /// The key's path.
        field: String,
        /// The resolved path that was looked for.
        path: PathBuf,
    },
    /// Settings that cannot go together (plant kind vs model kind, terminal set vs algorithm, ...).
    #[error("{at}: `{field}`: {message}")]
    Inconsistent {
        /// Where.
        at: Location,
        /// The key's path.
        field: String,
        /// The conflict.
        message: String,
    },
    /// The URDF robot could not be loaded, or the scenario refers to joints it lacks.
    #[error("{at}: `{field}`: robot: {message}")]
    Robot {
        /// Where.
        at: Location,
        /// The key's path.
        field: String,
        /// The model crate's message.
        message: String,
    },
    /// A disturbance profile or parameter schedule rejected (bad field, bound
    /// exceeded, schedule leaving its `theta_m` ball, bad CSV file).
    #[error("{at}: `{field}`: {message}")]
    Perturbation {
        /// Where (the `[[plant.disturbance]]` / `[[plant.schedule]]` entry).
        at: Location,
        /// The key's path.
        field: String,
        /// The plant crate's message.
        message: String,
    },
    /// More than one error in one file (each listed on its own line).
    #[error("{}: {} errors:\n{}", file.display(), errors.len(), list(errors))]
    Several {
        /// The scenario file.
        file: PathBuf,
        /// The individual errors, in the order validation found them (model, controller, plant, expect).
        errors: Vec<ScenarioError>,
    },
}

fn list(errors: &[ScenarioError]) -> String {
    let lines: Vec<String> = errors.iter().map(|e| format!("  {e}")).collect();
    lines.join("\n")
}

impl ScenarioError {
    /// Where the error is, if it has a position (all but `Read` and `Several`).
    pub fn location(&self) -> Option<&Location> {
        self.place().map(|(at, _)| at)
    }

    /// The dotted key path the error is about, if any.
    pub fn field(&self) -> Option<&str> {
        self.place().map(|(_, field)| field)
    }

    /// The position and the key path, which every variant but `Read` and `Several` has.
    fn place(&self) -> Option<(&Location, &str)> {
        use ScenarioError::*;
        match self {
            Read { .. } | Several { .. } => None,
            Syntax { at, field, .. }
            | UnknownField { at, field, .. }
            | MissingField { at, field, .. }
            | UnknownVariant { at, field, .. }
            | WrongType { at, field, .. }
            | BadValue { at, field, .. }
            | OutOfRange { at, field, .. }
            | Dimension { at, field, .. }
            | NotPositiveDefinite { at, field, .. }
            | OutsideConstraints { at, field, .. }
            | MissingFile { at, field, .. }
            | Inconsistent { at, field, .. }
            | Robot { at, field, .. }
            | Perturbation { at, field, .. } => Some((at, field.as_str())),
        }
    }

    /// The individual errors: the list of `Several`, else this one alone.
    pub fn errors(&self) -> Vec<&ScenarioError> {
        match self {
            ScenarioError::Several { errors, .. } => errors.iter().collect(),
            other => vec![other],
        }
    }

    /// Collapse a list of errors found in `file` into one error (`None` if empty).
    pub(crate) fn from_list(file: &Path, mut errors: Vec<ScenarioError>) -> Option<Self> {
        match errors.len() {
            0 => None,
            1 => errors.pop(),
            _ => Some(ScenarioError::Several {
                file: file.to_path_buf(),
                errors,
            }),
        }
    }
}
