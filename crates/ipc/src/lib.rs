//! # feasible-ipc
//!
//! The plant and the controller of a `feasible` run are separate processes that talk
//! only through [iceoryx2](https://iceoryx.io) shared memory; a recorder listens in.
//! This crate holds the messages and one endpoint per role.
//!
//! ## Protocol
//!
//! Four streams per run. Each is a ring of [`RunSpec::ring_size`] slots in shared
//! memory (an iceoryx2 blackboard service with one slot per key, written by a single
//! writer) plus an iceoryx2 event service of the same name that wakes the readers:
//!
//! ```text
//! feasible/<run-id>/state        plant      -> controller, recorder   State
//! feasible/<run-id>/control      controller -> plant, recorder        Control
//! feasible/<run-id>/diagnostics  controller -> recorder               Diagnostics
//! feasible/<run-id>/recorded     recorder   -> plant                  Recorded
//! ```
//!
//! A fifth service takes targets while the run goes on (online re-targeting, see
//! [`TargetSender`]): `feasible/<run-id>/target`, a blackboard the controller creates
//! ([`ControllerEndpoint::accept_targets`]) holding the robot's joint count and the newest
//! [`TargetRequest`]; the controller reads it once per step
//! ([`ControllerEndpoint::poll_target`], no allocation) and answers in its
//! [`Diagnostics`] (`target_seq`, `target_status`, `target_reason`).
//!
//! * **Lockstep** (deterministic, default for tests): the plant publishes state `k`
//!   ([`PlantEndpoint::exchange`]) and blocks on the control stream's event (a socket
//!   receive, not a spin) until the control stamped `k` arrives. The controller
//!   ([`ControllerEndpoint::wait_state`]) replies with diagnostics, then control, for `k`
//!   ([`ControllerEndpoint::publish`]).
//! * **Back-pressure in lockstep**: the recorder reports how many states it has read
//!   ([`Recorded`]); a lockstep plant that has seen the recorder
//!   ([`PlantEndpoint::wait_for_recorder`]) calls [`PlantEndpoint::hold_for_recorder`]
//!   before each state and waits while the recorder is half a ring behind, so no message
//!   is overwritten before the recorder read it and a recording is complete however slow
//!   the recorder is. In real time the plant never waits for it; what the recorder
//!   misses is counted ([`RecorderEndpoint::lost`]).
//! * **Real time**: the plant publishes and polls with the step's deadline
//!   ([`PlantEndpoint::poll_control`]); late controls and missed deadlines are counted
//!   ([`PlantStats`]) and reported as a status ([`ControlPoll`]); the fallback policy
//!   (hold, then brake) is the plant's.
//! * **End of run**: the plant publishes [`State::end_of_run`] ([`PlantEndpoint::finish`]);
//!   the controller gets [`StateEvent::EndOfRun`], the recorder
//!   [`RecorderStatus::Finished`] (after everything before it). A controller that must
//!   stop sends a control flagged [`control_flags::SHUTDOWN`].
//! * **Bounded waits everywhere** ([`Timeouts`]): after each silent period an endpoint
//!   checks whether its peer's node is alive. A dead or vanished peer is
//!   [`IpcError::PeerLost`] (detected at the end of the first period after the death); an
//!   alive but silent one is [`IpcError::Timeout`] after `max_periods`; a peer that never
//!   comes is [`IpcError::PeerNotConnected`] after the connect timeout. Ctrl-C / SIGTERM is
//!   latched through iceoryx2's signal handler (installed when an endpoint is created) and
//!   ends every wait with [`IpcError::TerminationRequested`].
//! * **Isolation and cleanup**: every run has its own service prefix
//!   (`RunSpec::new(run_id)`), so parallel runs never collide. Creating an endpoint first
//!   removes the resources of every dead iceoryx2 node ([`cleanup_stale_resources`]), so
//!   shared memory left by a crashed run is reclaimed by the next one; [`run_residue`]
//!   lists what of a run remains.
//! * **The recorder is never on the control path**: writers never wait for readers; a
//!   recorder that falls more than a ring behind finds the oldest messages overwritten and
//!   counts them ([`RecorderEndpoint::lost`]).
//!
//! ## Allocation
//!
//! After setup, the per-step calls (`exchange`, `publish_state`, `wait_control`,
//! `poll_control` while controls are on time, `wait_state`, `publish`, `poll_target`, the
//! recorder's `poll` while data flows) use only blackboard slot writes/reads
//! (`EntryHandleMut::update_with_copy`, `EntryHandle::get`), `Notifier::notify` and
//! `Listener::timed_wait`; the test `tests/it/no_alloc.rs` counts zero allocations per call
//! over 1000 lockstep round trips, and `tests/it/processes.rs` zero on both sides across
//! real processes. iceoryx2 publish-subscribe is not used because in 0.10 every
//! `Publisher::loan_uninit` (hence `loan`, `send_copy`) allocates one reference-counted
//! block per sample; `WaitSet` is not used because its wait builds a `Vec` per call.
//! Liveness checks (timeout paths only), connecting, and errors do allocate; the real-time
//! plant can run its liveness check on a thread of its own
//! ([`PlantEndpoint::start_liveness_monitor`]), so that its misses do not.
//!
//! ## Restarts
//!
//! A writer started again after its predecessor *exited* (e.g. a controller restarted after
//! Ctrl-C) takes over the rings the readers still hold and continues their numbering. After
//! a *crash* it cannot: iceoryx2 0.10 keeps each blackboard entry's producer flag set when
//! the writer dies (`EntryHandleMut` releases it only on drop; dead-node cleanup does not),
//! so a new writer of the same ring gets `HandleAlreadyExists`. The controller's rings
//! therefore come in numbered **generations** (`feasible/<run-id>/control` is generation 0,
//! `feasible/<run-id>/control.g1` the next, [`RunSpec::ring_name`]; the same for
//! diagnostics):
//!
//! * a controller starting up ([`ControllerEndpoint::create`]) refuses to start while
//!   another controller of the run is alive ([`IpcError::RoleAlive`]), takes over the
//!   newest existing generation if its writer exited, and otherwise creates the next one
//!   (generations only grow, up to [`MAX_GENERATION`]);
//! * every notification carries the writer's generation as its iceoryx2 event id (the event
//!   services keep the generation-0 name and outlive the writers);
//! * a reader whose listener sees a higher generation (the plant in
//!   [`PlantEndpoint::poll_control`] and [`PlantEndpoint::wait_control`], the recorder in
//!   [`RecorderEndpoint::poll`]) opens that generation's ring, lets the old one go, and
//!   reads the new one from its first message ([`PlantStats::controller_switches`],
//!   [`PlantEndpoint::control_generation`], [`RecorderEndpoint::controller_generation`]).
//!
//! Noticing an announcement is a field test inside the wait that already runs (no
//! allocation); opening the new ring allocates, once per restart, on the path where the old
//! controller's controls have stopped coming. Only the controller's streams have
//! generations: a restarted plant or recorder is not supported.
//!
//! ## Limits
//!
//! * One writer per stream at a time.
//! * The ring has no back-pressure by design; lockstep runs never lose messages as long
//!   as the recorder is less than a ring behind.
//!
//! ## Messages
//!
//! [`State`], [`Control`], [`Diagnostics`], [`TargetRequest`] and [`TargetInfo`] are
//! `#[repr(C)]` plain data with fixed arrays of [`MAX_JOINTS`] = 16 entries and explicit
//! iceoryx2 type names. For the
//! paper's difference-equation models the state `x` is carried in `State::q` with
//! `n = dim x` ([`State::model`]). Values from another process are untrusted: check them
//! with `validate` (the endpoints do).

mod channel;
mod controller_endpoint;
mod endpoint;
mod error;
mod liveness;
mod message;
mod plant_endpoint;
mod recorder_endpoint;
mod run;
mod target;

pub use controller_endpoint::{ControllerEndpoint, ControllerStats, StateEvent};
pub use error::{IpcError, MessageError, PeerLoss};
pub use message::{
    Control, Diagnostics, MAX_JOINTS, Recorded, State, StepStatus, TARGET_INFO_KEY,
    TARGET_REASON_LEN, TARGET_REQUEST_KEY, TargetInfo, TargetRequest, control_flags, reason_text,
    state_flags, step_status, target_status, write_reason,
};
pub use plant_endpoint::{ControlPoll, PlantEndpoint, PlantStats};
pub use recorder_endpoint::{Lost, Record, RecorderEndpoint, RecorderStatus};
pub use run::{
    CleanupReport, DEFAULT_RING_SIZE, MAX_GENERATION, MAX_RUN_ID_LEN, Residue, Role, RunSpec,
    Stream, Timeouts, cleanup_stale_resources, role_alive, run_residue,
};
pub use target::{TargetAnswer, TargetInbox, TargetSender, target_service_name};

/// Lets iceoryx2 print only errors (unless `IOX2_LOG_LEVEL` says otherwise), for a
/// command-line tool whose output is one line: iceoryx2 warns that it found no config
/// file whenever it cleans up a dead node it cannot read the details of, which says
/// nothing about the tool's work.
pub fn quiet_transport_logs() {
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
}
