//! Errors of the runner.

use std::path::PathBuf;

use feasible_ipc::{IpcError, MessageError};
use feasible_model::ModelError;
use feasible_mpc::MpcError;
use feasible_plant::PlantError;
use feasible_record::RecordError;

/// Everything that can stop a run from being built or completed.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The robot model could not be linearized (or its kinematics evaluated).
    #[error("{file}: model: {source}")]
    Model {
        /// Scenario file.
        file: PathBuf,
        /// The model's error.
        source: ModelError,
    },
    /// The controller could not be built (terminal set, weights, bounds).
    #[error("{file}: controller: {source}")]
    Controller {
        /// Scenario file.
        file: PathBuf,
        /// The controller crate's error.
        source: MpcError,
    },
    /// The plant could not be built.
    #[error("{file}: plant: {source}")]
    Plant {
        /// Scenario file.
        file: PathBuf,
        /// The plant crate's error.
        source: PlantError,
    },
    /// The scenario combines things the runner does not support.
    #[error("{file}: {field}: {reason}")]
    Unsupported {
        /// Scenario file.
        file: PathBuf,
        /// The field concerned.
        field: String,
        /// What is not supported.
        reason: String,
    },
    /// The controller rejected a step (ill-posed input, e.g. a non-finite state).
    #[error("step {k}: controller: {source}")]
    Step {
        /// Step index.
        k: u64,
        /// The controller's error.
        source: MpcError,
    },
    /// The controller refused a new target (it cannot track, or the target is ill-formed).
    #[error("re-target refused: {source}")]
    Retarget {
        /// The controller's error.
        source: MpcError,
    },
    /// The plant failed to advance (diverging integration, bad input).
    #[error("step {k}: plant: {source}")]
    PlantStep {
        /// Step index.
        k: u64,
        /// The plant's error.
        source: PlantError,
    },
    /// Shared-memory communication failed (peer lost, timeout, Ctrl-C).
    #[error("{role} role: {source}")]
    Ipc {
        /// The role reporting it.
        role: &'static str,
        /// The ipc crate's error.
        source: IpcError,
    },
    /// A message could not be built (dimension above the wire limit, non-finite value).
    #[error("{role} role: step {k}: message: {source}")]
    Message {
        /// The role reporting it.
        role: &'static str,
        /// Step index.
        k: u64,
        /// The ipc crate's error.
        source: MessageError,
    },
    /// The controller told the plant to stop.
    #[error("plant role: the controller shut the run down at step {k}")]
    ControllerShutdown {
        /// Step index.
        k: u64,
    },
    /// Real time: the controller was lost; the plant ran to the end on its fallback.
    #[error(
        "plant role: the controller was lost at step {k} ({loss}); last control received: {}; \
         the plant applied the {fallback} fallback from step {} to the end of the run ({steps} steps)",
        last_control.map_or_else(|| "none".to_owned(), |s| format!("step {s}")),
        first_fallback.map_or_else(|| "-".to_owned(), |s| s.to_string())
    )]
    ControllerLost {
        /// The period at whose deadline the loss was detected.
        k: u64,
        /// How the controller was lost.
        loss: feasible_ipc::PeerLoss,
        /// `seq` of the last control received.
        last_control: Option<u64>,
        /// First period with the fallback applied.
        first_fallback: Option<u64>,
        /// The fallback's name.
        fallback: &'static str,
        /// Periods run.
        steps: u64,
    },
    /// The safe fallback could not be evaluated (gravity of the nominal model).
    #[error("plant role: safe fallback: {source}")]
    Fallback {
        /// The model's error.
        source: ModelError,
    },
    /// The recording could not be written.
    #[error("recording: {source}")]
    Record {
        /// The record crate's error.
        source: RecordError,
    },
    /// A trace or summary file could not be written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A role process could not be started (the supervisor's `spawn`).
    #[error("cannot start the {role} role")]
    Spawn {
        /// The role.
        role: &'static str,
        /// Why the process did not start.
        source: std::io::Error,
    },
}

impl RunError {
    /// Whether the error comes from the scenario itself (bad input, exit code 2) rather
    /// than from the run (a fault, exit code 3).
    pub fn is_bad_input(&self) -> bool {
        matches!(
            self,
            RunError::Model { .. }
                | RunError::Controller { .. }
                | RunError::Plant { .. }
                | RunError::Unsupported { .. }
        )
    }

    /// Whether the run was stopped by SIGINT/SIGTERM.
    pub fn is_termination(&self) -> bool {
        matches!(
            self,
            RunError::Ipc {
                source: IpcError::TerminationRequested { .. },
                ..
            }
        )
    }
}

impl From<RecordError> for RunError {
    fn from(source: RecordError) -> Self {
        RunError::Record { source }
    }
}
