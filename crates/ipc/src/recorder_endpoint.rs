//! The recorder's side: a passive third subscriber to all three streams.

use std::time::Instant;

use crate::channel::{Inbox, Outbox, Wake};
use crate::endpoint::Base;
use crate::error::IpcError;
use crate::message::{Control, Diagnostics, Recorded, State};
use crate::run::{CleanupReport, Presence, Role, RunSpec, Stream};

/// One received message, handed to the recorder's callback.
// Variants differ in size (672, 528 and 152 bytes), but boxing the large one would allocate per
// message; a by-value copy into the callback is what we want.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Record {
    /// A plant state (also the end-of-run marker, see [`State::is_end_of_run`]).
    State(State),
    /// A control.
    Control(Control),
    /// Controller diagnostics.
    Diagnostics(Diagnostics),
}

/// Messages the recorder did not see, per stream: overwritten in the stream's ring
/// (of [`RunSpec::ring_size`] slots) before the recorder read them, because it
/// fell that far behind. The writers never wait for the recorder.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Lost {
    /// States missing.
    pub states: u64,
    /// Controls missing.
    pub controls: u64,
    /// Diagnostics missing.
    pub diagnostics: u64,
}

impl Lost {
    /// Total over the three streams.
    pub fn total(&self) -> u64 {
        self.states + self.controls + self.diagnostics
    }
}

/// What [`RecorderEndpoint::poll`] found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RecorderStatus {
    /// The run goes on; `received` messages were handed over in this call (0 when the
    /// period passed quietly while the plant is alive).
    Running {
        /// Messages delivered to the callback in this call.
        received: u64,
    },
    /// The end-of-run marker was seen and everything before it was delivered.
    Finished,
}

/// The recorder role's endpoint. In real time it never sits on the control path: the
/// plant and the controller never wait for it; if it falls more than a ring behind, the
/// oldest messages are overwritten (counted in [`RecorderEndpoint::lost`]). In lockstep
/// it reports its read position ([`Recorded`]) after each drain, and the plant holds
/// back on it ([`crate::PlantEndpoint::hold_for_recorder`]), so nothing is lost.
#[derive(Debug)]
pub struct RecorderEndpoint {
    state: Inbox<State>,
    control: Inbox<Control>,
    diagnostics: Inbox<Diagnostics>,
    finished: bool,
    started: bool,
    seen_states: u64,
    reported_states: u64,
    recorded: Outbox<Recorded>,
    controller_generation: u64,
    base: Base,
}

impl RecorderEndpoint {
    /// Cleans stale resources of dead nodes, creates the node `feasible/<run>/recorder`
    /// and attaches to the three streams.
    pub fn create(spec: &RunSpec) -> Result<RecorderEndpoint, IpcError> {
        let base = Base::create(spec, Role::Recorder)?;
        // The state listener is attached only once all three rings are open (`connect`):
        // the plant's `wait_for_recorder` takes that listener as the sign the recorder is
        // ready, so no ring can vanish (a short run's controller exiting) before it is open.
        let state = Inbox::create(&base.node, spec, Stream::State, Role::Recorder, false)?;
        let control = Inbox::create(&base.node, spec, Stream::Control, Role::Recorder, false)?;
        let diagnostics =
            Inbox::create(&base.node, spec, Stream::Diagnostics, Role::Recorder, false)?;
        let recorded = Outbox::create(&base.node, spec, Stream::Recorded, Role::Recorder)?;
        Ok(RecorderEndpoint {
            state,
            control,
            diagnostics,
            finished: false,
            started: false,
            seen_states: 0,
            reported_states: 0,
            recorded,
            controller_generation: 0,
            base,
        })
    }

    /// Dead nodes cleaned up when this endpoint was created.
    pub fn stale_cleaned(&self) -> CleanupReport {
        self.base.stale
    }

    /// Waits (bounded by the connect timeout) until the plant's and the controller's
    /// streams exist and attaches to all three; only then does the plant's
    /// [`crate::PlantEndpoint::wait_for_recorder`] see the recorder. [`RecorderEndpoint::poll`]
    /// calls it if it was not called.
    pub fn connect(&mut self) -> Result<(), IpcError> {
        if self.started {
            return Ok(());
        }
        let service = self.state.service().to_owned();
        let (state, control, diagnostics) =
            (&mut self.state, &mut self.control, &mut self.diagnostics);
        self.base.wait_until(Role::Plant, &service, |node| {
            Ok(state.has_writer(node, Role::Plant)?
                && control.has_writer(node, Role::Controller)?
                && diagnostics.has_writer(node, Role::Controller)?)
        })?;
        // The control stream's notifications carry the controller's ring generation: a
        // restarted controller is followed (drained without waiting in `drain`).
        self.control.listen()?;
        self.state.listen()?;
        self.started = true;
        Ok(())
    }

    /// Delivers every waiting message to `sink` (states first, then diagnostics, then
    /// controls), or, if none is waiting, blocks on the state stream's event for at most
    /// one timeout period first. Returns [`RecorderStatus::Finished`] once the end-of-run
    /// marker was delivered. Before the first message, waits for the plant up to the
    /// connect timeout; afterwards a quiet period checks the plant's liveness
    /// ([`IpcError::PeerLost`]; everything received before was delivered).
    pub fn poll(&mut self, mut sink: impl FnMut(Record)) -> Result<RecorderStatus, IpcError> {
        if self.finished {
            return Ok(RecorderStatus::Finished);
        }
        self.connect()?;
        let mut received = self.drain(&mut sink)?;
        if received == 0 && !self.finished {
            if self.base.termination_requested() {
                return Err(self.base.terminated_error());
            }
            let start = Instant::now();
            let period = self.base.spec.timeouts().period;
            if self.state.wait(period)? == Wake::Terminate {
                return Err(self.base.terminated_error());
            }
            received = self.drain(&mut sink)?;
            if received == 0 && !self.finished && start.elapsed() >= period {
                let expected = self.seen_states;
                if let Presence::Lost(loss) = self.base.presence_of(Role::Plant)? {
                    return Err(IpcError::PeerLost {
                        run_id: self.base.spec.run_id().to_owned(),
                        role: Role::Plant,
                        loss,
                        seq: expected,
                        periods: 1,
                        period,
                    });
                }
            }
        }
        Ok(if self.finished {
            RecorderStatus::Finished
        } else {
            RecorderStatus::Running { received }
        })
    }

    fn drain(&mut self, sink: &mut impl FnMut(Record)) -> Result<u64, IpcError> {
        let mut n = 0;
        let mut end = false;
        while let Some(s) = self.state.try_receive() {
            if s.is_end_of_run() {
                end = true;
            } else {
                self.seen_states = s.seq + 1;
            }
            sink(Record::State(s));
            n += 1;
        }
        n += self.drain_controller_streams(sink);
        // A restarted controller writes a new ring generation of both of its streams;
        // its control notifications announce it. Whatever the old rings still held was
        // delivered above; the new ones are read from their first message.
        if self.control.wait(std::time::Duration::ZERO)? == Wake::Terminate {
            return Err(self.base.terminated_error());
        }
        if self.control.restart_announced()
            && let Some(generation) = self.control.follow(&self.base.node)?
        {
            self.diagnostics.announce(generation);
        }
        // The diagnostics ring is created before the control ring, so this normally
        // succeeds at once; otherwise it is tried again at the next drain.
        if self.diagnostics.restart_announced()
            && let Some(generation) = self.diagnostics.follow(&self.base.node)?
        {
            self.controller_generation = generation;
            n += self.drain_controller_streams(sink);
        }
        if end {
            self.finished = true;
        }
        // The read position goes out after the controls and diagnostics were drained too:
        // a lockstep plant publishes state k only after control k - 1 was written, so
        // every control and diagnostics message before the newest state read is read.
        if self.seen_states > self.reported_states {
            self.reported_states = self.seen_states;
            self.recorded.send(&Recorded {
                states: self.seen_states,
            })?;
        }
        Ok(n)
    }

    /// Hands every diagnostics message, then every control, waiting in the controller's
    /// streams to `sink`; returns how many. Both the regular drain and the drain after a
    /// switch to a restarted controller's new rings read them in that order.
    fn drain_controller_streams(&mut self, sink: &mut impl FnMut(Record)) -> u64 {
        let mut n = 0;
        while let Some(d) = self.diagnostics.try_receive() {
            sink(Record::Diagnostics(d));
            n += 1;
        }
        while let Some(c) = self.control.try_receive() {
            sink(Record::Control(c));
            n += 1;
        }
        n
    }

    /// Messages missed so far: overwritten in the ring before the recorder read them.
    pub fn lost(&self) -> Lost {
        Lost {
            states: self.state.lost(),
            controls: self.control.lost(),
            diagnostics: self.diagnostics.lost(),
        }
    }

    /// The ring generation of the controller's streams being recorded: 0 until a
    /// controller was restarted (each restart after a crash adds one).
    pub fn controller_generation(&self) -> u64 {
        self.controller_generation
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
