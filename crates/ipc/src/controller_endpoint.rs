//! The controller's side: take the newest `State`, reply with `Diagnostics` and `Control`.

use crate::channel::{Inbox, Outbox};
use crate::endpoint::{Base, PeriodWait};
use crate::error::{IpcError, MessageError};
use crate::message::{Control, Diagnostics, State, TargetRequest};
use crate::run::{CleanupReport, Presence, Role, RunSpec, Stream};
use crate::target::TargetInbox;

/// What [`ControllerEndpoint::wait_state`] returns.
#[derive(Debug, Clone, PartialEq)]
pub enum StateEvent {
    /// A valid state to compute the control of step `state.seq` from.
    Step(State),
    /// A state that failed validation (NaN, `n` out of range). The controller must not use
    /// it; it should reply to `state.seq` with its fallback and
    /// [`crate::control_flags::STATE_REFUSED`].
    Refused {
        /// The state as received.
        state: State,
        /// What was wrong.
        error: MessageError,
    },
    /// The plant ended the run; no reply is expected.
    EndOfRun(State),
}

/// Counters kept by the controller endpoint.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ControllerStats {
    /// States handed to the controller (steps and refused ones).
    pub states_received: u64,
    /// States skipped because a newer one was already waiting (real-time overload).
    pub states_skipped: u64,
    /// Controls published.
    pub controls_sent: u64,
}

/// The controller role's endpoint: [`ControllerEndpoint::wait_state`], compute,
/// [`ControllerEndpoint::publish`]; repeat until [`StateEvent::EndOfRun`].
#[derive(Debug)]
pub struct ControllerEndpoint {
    diagnostics: Outbox<Diagnostics>,
    control: Outbox<Control>,
    state: Inbox<State>,
    targets: Option<TargetInbox>,
    last_seq: Option<u64>,
    stats: ControllerStats,
    base: Base,
}

impl ControllerEndpoint {
    /// Cleans stale resources of dead nodes, creates the node `feasible/<run>/controller`,
    /// creates the control and diagnostics rings and attaches to the state stream.
    ///
    /// A controller started for a run that is going on (its predecessor crashed) joins
    /// it: it writes the next ring generation of control and diagnostics (or takes over
    /// the newest one if its predecessor exited), and the plant and the recorder follow
    /// it (see the crate docs, "Restarts"). [`IpcError::RoleAlive`] if another controller
    /// of the run is alive.
    pub fn create(spec: &RunSpec) -> Result<ControllerEndpoint, IpcError> {
        // Before our own node exists (it has the same name). Dead nodes are cleaned by
        // this check and again by `Base::create`.
        if crate::run::presence(spec.config(), &spec.node_name(Role::Controller))?
            == Presence::Alive
        {
            return Err(IpcError::RoleAlive {
                run_id: spec.run_id().to_owned(),
                role: Role::Controller,
            });
        }
        let base = Base::create(spec, Role::Controller)?;
        // Diagnostics first: when a reader hears of a new generation (from a control
        // notification), both of its rings exist.
        let diagnostics =
            Outbox::create_newest(&base.node, spec, Stream::Diagnostics, Role::Controller)?;
        let control = Outbox::create_at(
            &base.node,
            spec,
            Stream::Control,
            Role::Controller,
            diagnostics.generation(),
        )?;
        let state = Inbox::create(&base.node, spec, Stream::State, Role::Controller, true)?;
        Ok(ControllerEndpoint {
            diagnostics,
            control,
            state,
            targets: None,
            last_seq: None,
            stats: ControllerStats::default(),
            base,
        })
    }

    /// The ring generation of the control and diagnostics streams this controller writes:
    /// 0 for the run's first controller, higher for one restarted after a crash.
    pub fn generation(&self) -> u64 {
        self.control.generation()
    }

    /// Dead nodes cleaned up when this endpoint was created.
    pub fn stale_cleaned(&self) -> CleanupReport {
        self.base.stale
    }

    /// Blocks until a state newer than the last one arrives and returns it (the newest
    /// if several are waiting; the others are counted as skipped). Before the plant has
    /// connected, waits up to the connect timeout ([`IpcError::PeerNotConnected`]);
    /// afterwards each silent timeout period checks the plant's liveness
    /// ([`IpcError::PeerLost`]) and `max_periods` silent periods give [`IpcError::Timeout`].
    /// No allocation while states flow.
    pub fn wait_state(&mut self) -> Result<StateEvent, IpcError> {
        let expected = self.last_seq.map_or(0, |s| s + 1);
        if self.last_seq.is_none() {
            let state = &mut self.state;
            let service = state.service().to_owned();
            self.base.wait_until(Role::Plant, &service, |node| {
                state.has_writer(node, Role::Plant)
            })?;
        }
        let mut clock = PeriodWait::start(&self.base);
        loop {
            if self.base.termination_requested() {
                return Err(self.base.terminated_error());
            }
            let mut newest: Option<State> = None;
            while let Some(state) = self.state.try_receive() {
                if self.last_seq.is_some_and(|last| state.seq <= last) {
                    continue; // not newer than what was handled
                }
                if newest.is_some() {
                    self.stats.states_skipped += 1;
                }
                let end = state.is_end_of_run();
                newest = Some(state);
                if end {
                    break;
                }
            }
            if let Some(state) = newest {
                self.last_seq = Some(state.seq);
                if state.is_end_of_run() {
                    return Ok(StateEvent::EndOfRun(state));
                }
                self.stats.states_received += 1;
                return Ok(match state.validate() {
                    Ok(()) => StateEvent::Step(state),
                    Err(error) => StateEvent::Refused { state, error },
                });
            }
            clock.wait(&self.base, &mut self.state, Role::Plant, expected)?;
        }
    }

    /// Publishes the step's diagnostics, then its control (in that order, so that when the
    /// plant moves on every diagnostics of the previous steps is already out, which lets the
    /// recorder finish completely at the end-of-run marker). No allocation.
    pub fn publish(
        &mut self,
        control: &Control,
        diagnostics: &Diagnostics,
    ) -> Result<(), IpcError> {
        self.diagnostics.send(diagnostics)?;
        self.publish_control(control)
    }

    /// Publishes only a control (no diagnostics for this step). No allocation.
    pub fn publish_control(&mut self, control: &Control) -> Result<(), IpcError> {
        self.control.send(control)?;
        self.stats.controls_sent += 1;
        Ok(())
    }

    /// Creates the run's target board (`feasible/<run>/target`, see [`crate::TargetSender`])
    /// announcing `dof` joints (0: this controller takes no targets), so that
    /// [`ControllerEndpoint::poll_target`] sees requests. Start-up only (allocates).
    pub fn accept_targets(&mut self, dof: usize) -> Result<(), IpcError> {
        if self.targets.is_none() {
            self.targets = Some(TargetInbox::create(&self.base.node, &self.base.spec, dof)?);
        }
        Ok(())
    }

    /// The newest target request not yet taken (`None` without one, or before
    /// [`ControllerEndpoint::accept_targets`]). Reads one slot: no allocation, no wait;
    /// meant to be called once per control step, before the step.
    pub fn poll_target(&mut self) -> Option<TargetRequest> {
        self.targets.as_mut()?.poll()
    }

    /// The counters.
    pub fn stats(&self) -> ControllerStats {
        self.stats
    }

    /// The run this endpoint belongs to.
    pub fn spec(&self) -> &RunSpec {
        &self.base.spec
    }

    /// Whether SIGINT/SIGTERM was received (latched).
    pub fn termination_requested(&mut self) -> bool {
        self.base.termination_requested()
    }
}
