//! The recorder's side: a passive third subscriber to all three streams.

use std::time::Instant;

use crate::channel::{Inbox, Wake};
use crate::endpoint::Base;
use crate::error::IpcError;
use crate::message::{Control, Diagnostics, State};
use crate::run::{CleanupReport, Presence, Role, RunSpec, Stream};

/// One received message, handed to the recorder's callback.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Record {
    /// A plant state (also the end-of-run marker, see [`State::is_end_of_run`]).
    State(State),
    /// A control.
    Control(Control),
    /// Controller diagnostics.
    Diagnostics(Diagnostics),
}

/// Samples the recorder did not see, per stream, from gaps in `seq`.
///
/// In lockstep every step carries one message on each stream, so a gap is a sample lost
/// because the recorder's buffer overflowed (the oldest sample is dropped so the
/// publisher never waits). In real-time mode control and diagnostics gaps may also be
/// steps the controller skipped.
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

/// Per-stream gap counter. Runs start at step 0, so anything before the first sample
/// the recorder sees is lost too (a recorder that joined late).
#[derive(Debug, Clone, Copy)]
struct Gaps {
    next: Option<u64>,
}

impl Default for Gaps {
    fn default() -> Self {
        Gaps { next: Some(0) }
    }
}

impl Gaps {
    fn observe(&mut self, seq: u64, lost: &mut u64) {
        if let Some(next) = self.next
            && seq > next
        {
            *lost += seq - next;
        }
        if self.next.is_none_or(|n| seq >= n) {
            self.next = Some(seq + 1);
        }
    }
}

/// The recorder role's endpoint. It never sits on the control path: the plant and the
/// controller never wait for it, and a full recorder buffer drops its oldest sample
/// (counted in [`RecorderEndpoint::lost`]) instead of blocking them.
#[derive(Debug)]
pub struct RecorderEndpoint {
    state: Inbox<State>,
    control: Inbox<Control>,
    diagnostics: Inbox<Diagnostics>,
    gaps: [Gaps; 3],
    lost: Lost,
    finished: bool,
    started: bool,
    base: Base,
}

impl RecorderEndpoint {
    /// Cleans stale resources of dead nodes, creates the node `feasible/<run>/recorder`
    /// and subscribes to the three streams with [`RunSpec::recorder_buffer`] samples each.
    pub fn create(spec: &RunSpec) -> Result<RecorderEndpoint, IpcError> {
        let base = Base::create(spec, Role::Recorder)?;
        let buffer = spec.recorder_buffer();
        let state = Inbox::create(&base.node, spec, Stream::State, Role::Recorder, buffer, 0)?;
        let control = Inbox::create(&base.node, spec, Stream::Control, Role::Recorder, buffer, 0)?;
        let diagnostics = Inbox::create(
            &base.node,
            spec,
            Stream::Diagnostics,
            Role::Recorder,
            buffer,
            0,
        )?;
        Ok(RecorderEndpoint {
            state,
            control,
            diagnostics,
            gaps: [Gaps::default(); 3],
            lost: Lost::default(),
            finished: false,
            started: false,
            base,
        })
    }

    /// Dead nodes cleaned up when this endpoint was created.
    pub fn stale_cleaned(&self) -> CleanupReport {
        self.base.stale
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
        if !self.started {
            let state = &self.state;
            let service = state.service().to_owned();
            self.base
                .wait_until(Role::Plant, &service, || state.has_publisher(Role::Plant))?;
            self.started = true;
        }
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
                let expected = self.gaps[0].next.unwrap_or(0);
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
        while let Some(s) = self.state.try_receive()? {
            if s.is_end_of_run() {
                end = true;
            } else {
                self.gaps[0].observe(s.seq, &mut self.lost.states);
            }
            sink(Record::State(s));
            n += 1;
        }
        while let Some(d) = self.diagnostics.try_receive()? {
            self.gaps[2].observe(d.seq, &mut self.lost.diagnostics);
            sink(Record::Diagnostics(d));
            n += 1;
        }
        while let Some(c) = self.control.try_receive()? {
            self.gaps[1].observe(c.seq, &mut self.lost.controls);
            sink(Record::Control(c));
            n += 1;
        }
        if end {
            self.finished = true;
        }
        Ok(n)
    }

    /// Samples missed so far (gaps in `seq`).
    pub fn lost(&self) -> Lost {
        self.lost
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
