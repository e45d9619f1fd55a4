//! Errors of the recorder and of the decoder.

use std::path::PathBuf;

/// What went wrong writing or reading a recording. Every message names the file.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The recording's folder could not be created.
    #[error("cannot create the folder {path} for the recording: {source}")]
    CreateDir {
        /// The folder.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },

    /// The recording file could not be created.
    #[error("cannot create the recording {path}: {source}")]
    Create {
        /// The file.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },

    /// The recording file could not be opened for reading.
    #[error("cannot open the recording {path}: {source}")]
    Open {
        /// The file.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },

    /// Encoding or writing a message failed (disk full, file removed, ...).
    #[error("cannot write to the recording {path} ({what}): {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// What was being written.
        what: String,
        /// The encoder's error.
        #[source]
        source: Box<re_log_encoding::EncodeError>,
    },

    /// Building the data of one entity failed (a bug in this crate's schema, or bad sizes).
    #[error("cannot build the data of entity {entity} for the recording {path}: {source}")]
    Chunk {
        /// The file.
        path: PathBuf,
        /// The entity path.
        entity: String,
        /// rerun's chunk error.
        #[source]
        source: Box<re_chunk::ChunkError>,
    },

    /// A per-step field has a length different from the names declared in [`crate::RunMeta`].
    #[error(
        "recording {path}, step {k}: field `{field}` has {got} values but RunMeta.{names} declares {expected}"
    )]
    Dimension {
        /// The file.
        path: PathBuf,
        /// Step index.
        k: u64,
        /// The offending field of the sample.
        field: &'static str,
        /// The `RunMeta` (or `RobotVisual`) field that gives the expected length.
        names: &'static str,
        /// Values received.
        got: usize,
        /// Values expected.
        expected: usize,
    },

    /// A name in [`crate::RunMeta`] or [`crate::RobotVisual`] is empty or repeated.
    #[error("recording {path}: {field} has a bad name {name:?}: {fault}")]
    BadName {
        /// The file.
        path: PathBuf,
        /// The field holding the names (e.g. `RunMeta.joint_names`).
        field: &'static str,
        /// The offending name.
        name: String,
        /// What is wrong with it.
        fault: &'static str,
    },

    /// A time or pose value is not finite.
    #[error("recording {path}: {field} = {value} is not finite{at}")]
    NotFinite {
        /// The file.
        path: PathBuf,
        /// The field.
        field: &'static str,
        /// The value.
        value: f64,
        /// Where (e.g. ` at step 3`), or empty.
        at: String,
    },

    /// `log_target` was called before `log_robot_model`.
    #[error("recording {path}: log_target needs the robot model; call log_robot_model first")]
    NoRobotModel {
        /// The file.
        path: PathBuf,
    },

    /// The recorder was used after `finish`, or after a write error closed it.
    #[error("recording {path}: the recorder is closed (finished or failed earlier)")]
    Closed {
        /// The file.
        path: PathBuf,
    },

    /// The file is not an rrd stream, or its first message cannot be decoded.
    #[error("{path} is not a readable rerun recording: {message}")]
    Decode {
        /// The file.
        path: PathBuf,
        /// The decoder's message.
        message: String,
    },
}
