//! Error types: one for message construction, one for the transport.

use std::time::Duration;

use crate::run::Role;

/// A message could not be built from (or a received message failed) the checks.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MessageError {
    /// A slice longer than the fixed array.
    #[error("{message}.{field}: {len} entries given, at most {max} fit in the message")]
    TooLong {
        /// Message type.
        message: &'static str,
        /// Field name.
        field: &'static str,
        /// Given length.
        len: usize,
        /// Capacity ([`crate::MAX_JOINTS`]).
        max: usize,
    },
    /// A NaN or infinite value.
    #[error("{message}.{field}[{index}] is {value}, expected a finite number")]
    NotFinite {
        /// Message type.
        message: &'static str,
        /// Field name.
        field: &'static str,
        /// Offending entry.
        index: usize,
        /// Offending value.
        value: f64,
    },
    /// Two slices that must have equal length do not.
    #[error("{message}.{field}: {len} entries given, expected {expected}")]
    LengthMismatch {
        /// Message type.
        message: &'static str,
        /// Field name.
        field: &'static str,
        /// Given length.
        len: usize,
        /// Required length.
        expected: usize,
    },
    /// An enumeration code that is not defined.
    #[error("{message}.{field}: unknown code {code}")]
    BadCode {
        /// Message type.
        message: &'static str,
        /// Field name.
        field: &'static str,
        /// The code received.
        code: u32,
    },
}

/// Whether a peer that stopped answering is dead or gone.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PeerLoss {
    /// Its node exists but its process died (crash, `kill -9`).
    Died,
    /// No node of that role exists any more (it exited, or its remains were already cleaned).
    Gone,
}

impl std::fmt::Display for PeerLoss {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            PeerLoss::Died => "its process died",
            PeerLoss::Gone => "it is no longer running",
        })
    }
}

/// Transport failure of an endpoint.
#[derive(Debug, thiserror::Error)]
pub enum IpcError {
    /// The run id is not usable in a service name.
    #[error("run id {run_id:?}: {reason}")]
    BadRunId {
        /// The run id given.
        run_id: String,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// An iceoryx2 call failed while setting up or using a port.
    #[error("iceoryx2 {what} for service {service:?} failed: {detail}")]
    Iceoryx {
        /// What was being done (`create node`, `open publish-subscribe service`, `send`, ...).
        what: &'static str,
        /// The service (or node) name concerned.
        service: String,
        /// iceoryx2's error, as text.
        detail: String,
    },
    /// A peer did not connect within the start-up timeout.
    #[error("run {run_id:?}: the {role} did not connect to service {service:?} within {waited:?}")]
    PeerNotConnected {
        /// Run id.
        run_id: String,
        /// The role waited for.
        role: Role,
        /// The service it should have connected to.
        service: String,
        /// How long we waited.
        waited: Duration,
    },
    /// A peer stopped answering and is not alive.
    #[error(
        "run {run_id:?}: the {role} was lost while waiting for step {seq}: {loss} \
         (detected after {periods} timeout period(s) of {period:?})"
    )]
    PeerLost {
        /// Run id.
        run_id: String,
        /// The role that was lost.
        role: Role,
        /// Dead or gone.
        loss: PeerLoss,
        /// The step being waited for.
        seq: u64,
        /// Timeout periods elapsed before the loss was detected.
        periods: u32,
        /// Length of one timeout period.
        period: Duration,
    },
    /// A peer is alive but did not answer within the bounded wait.
    #[error(
        "run {run_id:?}: the {role} is alive but sent nothing for step {seq} within \
         {periods} period(s) of {period:?}"
    )]
    Timeout {
        /// Run id.
        run_id: String,
        /// The role that did not answer.
        role: Role,
        /// The step being waited for.
        seq: u64,
        /// Timeout periods elapsed.
        periods: u32,
        /// Length of one timeout period.
        period: Duration,
    },
    /// A peer sent a message that failed validation.
    #[error("run {run_id:?}: invalid message from the {role}: {source}")]
    BadMessage {
        /// Run id.
        run_id: String,
        /// The sender.
        role: Role,
        /// What was wrong.
        source: MessageError,
    },
    /// A role's writer is started while another process of that role is still alive in
    /// the run (two controllers would both claim the control stream).
    #[error(
        "run {run_id:?}: a {role} of this run is still alive; a restarted {role} joins only \
         after its predecessor has died or exited"
    )]
    RoleAlive {
        /// Run id.
        run_id: String,
        /// The role.
        role: Role,
    },
    /// Every ring generation of a stream is taken (too many restarts of its writer).
    #[error(
        "service {service:?}: no free ring generation up to {max} (too many restarts of its \
         writer in one run)"
    )]
    NoFreeGeneration {
        /// The stream's base service name.
        service: String,
        /// The largest generation number.
        max: u64,
    },
    /// SIGINT/SIGTERM was received while waiting.
    #[error(
        "run {run_id:?}: the {role} endpoint received a termination request (Ctrl-C / SIGTERM)"
    )]
    TerminationRequested {
        /// Run id.
        run_id: String,
        /// This endpoint's role.
        role: Role,
    },
}

/// Wraps an iceoryx2 error (any `Debug`) into [`IpcError::Iceoryx`].
pub(crate) fn iox<'a, E: std::fmt::Debug>(
    what: &'static str,
    service: &'a str,
) -> impl FnOnce(E) -> IpcError + 'a {
    move |e| IpcError::Iceoryx {
        what,
        service: service.to_owned(),
        detail: format!("{e:?}"),
    }
}
