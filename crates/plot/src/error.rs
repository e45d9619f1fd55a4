//! What can go wrong reading traces and campaigns and drawing figures.

use std::path::PathBuf;

/// An error of `feasible-plot`; every message names the file (or input), the place and the
/// fault, on one line, e.g. `trace.jsonl:17: missing field `x``.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// An input file could not be read.
    #[error("{}: cannot read: {error}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error (part of the message, not a separate cause).
        error: std::io::Error,
    },
    /// A line of a trace (or the campaign document) is not valid JSON of the expected shape.
    #[error("{}:{line}: {message}", path.display())]
    Parse {
        /// The file (or the name given to in-memory text).
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong (serde's message, without its own position).
        message: String,
    },
    /// The input parsed but holds nothing to draw.
    #[error("{}: {what}", path.display())]
    Empty {
        /// The file (or the name given to in-memory data).
        path: PathBuf,
        /// What is missing, e.g. `the trace has no control steps`.
        what: String,
    },
    /// The data parsed but is inconsistent (dimensions change, time goes back, a bound list
    /// has the wrong length, a size is zero).
    #[error("{place}: {fault}")]
    Invalid {
        /// Where: `trace.jsonl:5 (k = 4)`, `meta: x_bounds`, `campaign.json: runs[3]`.
        place: String,
        /// What is wrong.
        fault: String,
    },
    /// The output file could not be written.
    #[error("{}: cannot write: {error}", path.display())]
    Write {
        /// The output file.
        path: PathBuf,
        /// The I/O error (part of the message, not a separate cause).
        error: std::io::Error,
    },
    /// The PNG encoder or decoder refused the data.
    #[error("{}: PNG: {message}", path.display())]
    Png {
        /// The file being written or read.
        path: PathBuf,
        /// The encoder's or decoder's message.
        message: String,
    },
    /// plotters failed while drawing (a font or backend error; not expected with the
    /// embedded font).
    #[error("{figure}: drawing failed: {message}")]
    Draw {
        /// Which figure (`trace figure`, `campaign figure`).
        figure: &'static str,
        /// plotters' message.
        message: String,
    },
    /// The embedded font could not be registered with plotters.
    #[error("embedded font DejaVuSans.ttf: {message}")]
    Font {
        /// What went wrong.
        message: String,
    },
    /// A rerun recording could not be read or lacks the series a figure needs.
    #[cfg(feature = "rrd")]
    #[error("{}: {message}", path.display())]
    Recording {
        /// The `.rrd` file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

impl PlotError {
    /// An [`PlotError::Invalid`] from anything printable.
    pub(crate) fn invalid(place: impl Into<String>, fault: impl Into<String>) -> Self {
        Self::Invalid {
            place: place.into(),
            fault: fault.into(),
        }
    }

    /// A [`PlotError::Draw`] from a plotters error.
    pub(crate) fn draw(figure: &'static str, e: impl std::fmt::Display) -> Self {
        Self::Draw {
            figure,
            message: e.to_string(),
        }
    }
}

impl From<feasible_vocab::TraceError> for PlotError {
    fn from(e: feasible_vocab::TraceError) -> Self {
        use feasible_vocab::TraceError;
        match e {
            TraceError::Read { path, error } => PlotError::Read { path, error },
            TraceError::Parse {
                path,
                line,
                message,
            } => PlotError::Parse {
                path,
                line,
                message,
            },
            TraceError::Empty { path } => PlotError::Empty {
                path,
                what: "the trace has no control steps (no JSON lines)".into(),
            },
            TraceError::Write { path, error } => PlotError::Write { path, error },
        }
    }
}
