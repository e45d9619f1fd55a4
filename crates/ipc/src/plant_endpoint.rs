//! The plant's side: publish `State` k, then take the `Control` stamped k.

use std::time::{Duration, Instant};

use crate::channel::{Inbox, Outbox, Wake};
use crate::endpoint::{Base, PeriodWait};
use crate::error::{IpcError, PeerLoss};
use crate::liveness::LivenessMonitor;
use crate::message::{Control, Recorded, State};
use crate::run::{CleanupReport, Presence, Role, RunSpec, Stream};

/// Counters kept by the plant endpoint.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PlantStats {
    /// States published (including the end-of-run marker).
    pub states_sent: u64,
    /// Controls received with the awaited `seq`, in time.
    pub controls_on_time: u64,
    /// Controls received after their step was over (stamped with an older `seq`).
    pub late_controls: u64,
    /// Real-time polls whose deadline passed without the awaited control.
    pub deadline_misses: u64,
    /// Controls read before their step (stamped with a future `seq`): a controller that
    /// computes one period ahead (`[controller] compute_delay = "one-period"`) sends
    /// control `k + 1` during period `k`. The newest is kept and delivered in its step.
    pub future_controls: u64,
    /// Times the plant switched to a restarted controller's new control ring.
    pub controller_switches: u64,
    /// Liveness checks of the controller completed by the monitor thread
    /// ([`PlantEndpoint::start_liveness_monitor`]; 0 without one).
    pub liveness_checks: u64,
    /// Of those, checks whose node listing failed (no verdict).
    pub liveness_check_failures: u64,
    /// Lockstep: states held back because the recorder was half a ring behind
    /// ([`PlantEndpoint::hold_for_recorder`]).
    pub recorder_holds: u64,
}

/// Outcome of a deadline-based poll ([`PlantEndpoint::poll_control`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ControlPoll {
    /// The control stamped with the awaited `seq` arrived before the deadline.
    OnTime(Control),
    /// The deadline passed; this is the newest control that arrived (stamped with an
    /// older `seq`, so it is late). The plant decides whether to hold it.
    Late(Control),
    /// The deadline passed and nothing arrived; the controller is (still) alive.
    Missed,
    /// The deadline passed, nothing arrived and the controller is not alive.
    PeerLost(PeerLoss),
}

/// The plant role's endpoint.
///
/// Lockstep: [`PlantEndpoint::exchange`] per step, [`PlantEndpoint::finish`] at the end.
/// Real time: [`PlantEndpoint::publish_state`] then [`PlantEndpoint::poll_control`] with
/// the step's deadline. No per-step call allocates (see the crate docs for what was
/// measured); only timeout paths (liveness check) and errors do. In real time the
/// liveness check can run on its own thread ([`PlantEndpoint::start_liveness_monitor`]),
/// and then no miss allocates or lists nodes either.
#[derive(Debug)]
pub struct PlantEndpoint {
    state: Outbox<State>,
    control: Inbox<Control>,
    recorded: Inbox<Recorded>,
    /// States the recorder has read, once it was seen ([`Self::wait_for_recorder`]);
    /// `None` without a recorder, or once it was lost.
    recorder_read: Option<u64>,
    stats: PlantStats,
    connected: bool,
    last_liveness_check: Option<Instant>,
    monitor: Option<LivenessMonitor>,
    /// A control read before its step, with the instant it was read.
    ahead: Option<(Control, Instant)>,
    /// When the awaited control last returned was first read from the stream.
    received_at: Option<Instant>,
    base: Base,
}

impl PlantEndpoint {
    /// Cleans stale resources of dead nodes, creates the node `feasible/<run>/plant` and
    /// opens the state (publish) and control (subscribe) streams.
    pub fn create(spec: &RunSpec) -> Result<PlantEndpoint, IpcError> {
        let base = Base::create(spec, Role::Plant)?;
        let state = Outbox::create(&base.node, spec, Stream::State, Role::Plant)?;
        let control = Inbox::create(&base.node, spec, Stream::Control, Role::Plant, true)?;
        let recorded = Inbox::create(&base.node, spec, Stream::Recorded, Role::Plant, true)?;
        Ok(PlantEndpoint {
            state,
            control,
            recorded,
            recorder_read: None,
            stats: PlantStats::default(),
            connected: false,
            last_liveness_check: None,
            monitor: None,
            ahead: None,
            received_at: None,
            base,
        })
    }

    /// Moves [`Self::poll_control`]'s liveness check of the controller to a thread of its
    /// own: on a missed deadline the plant then only asks for a check (an atomic and a
    /// thread unpark: no allocation, no node listing, no wait) and reports the newest
    /// verdict, so a loss is reported at the first miss after the monitor found it
    /// (typically the miss after the one that asked). The monitor checks at most once
    /// per `min_interval`. `on_start` runs first on the new thread: it inherits the
    /// caller's scheduling policy and CPU affinity, so a real-time caller passes code that
    /// drops it to time sharing and off the caller's core. A second call replaces the
    /// monitor.
    pub fn start_liveness_monitor(
        &mut self,
        min_interval: Duration,
        on_start: impl FnOnce() + Send + 'static,
    ) -> Result<(), IpcError> {
        self.monitor = None;
        self.monitor = Some(LivenessMonitor::start(
            self.base.spec.config().clone(),
            self.base.spec.node_name(Role::Controller),
            min_interval,
            on_start,
        )?);
        Ok(())
    }

    /// Dead nodes cleaned up when this endpoint was created.
    pub fn stale_cleaned(&self) -> CleanupReport {
        self.base.stale
    }

    /// Waits (bounded by the connect timeout) until the controller subscribes to the
    /// state stream and publishes on the control stream. Called by the first exchange if
    /// not called before.
    pub fn wait_for_controller(&mut self) -> Result<(), IpcError> {
        let (state, control) = (&self.state, &mut self.control);
        let service = state.service().to_owned();
        self.base.wait_until(Role::Controller, &service, |node| {
            Ok(state.has_reader(Role::Controller) && control.has_writer(node, Role::Controller)?)
        })?;
        self.connected = true;
        Ok(())
    }

    /// Waits (bounded by the connect timeout) until the recorder has attached to all three
    /// streams ([`crate::RecorderEndpoint::connect`], which needs the controller to be up),
    /// so it sees step 0 and no stream can vanish before it opened it. After this the
    /// plant waits for the recorder only in [`Self::hold_for_recorder`].
    pub fn wait_for_recorder(&mut self) -> Result<(), IpcError> {
        let (state, recorded) = (&self.state, &mut self.recorded);
        let service = state.service().to_owned();
        self.base.wait_until(Role::Recorder, &service, |node| {
            Ok(state.has_reader(Role::Recorder) && recorded.try_open(node)?)
        })?;
        self.recorder_read = Some(0);
        Ok(())
    }

    /// Lockstep back-pressure: returns once the recorder has read far enough that
    /// publishing state `seq` cannot overwrite a message it has not read (it is less than
    /// half a ring behind; every stream carries at most one message per step). Waits on the
    /// recorder's [`Recorded`] stream, bounded like every wait: after each silent period
    /// the recorder's liveness is checked, and a lost recorder ends the holding (the run
    /// goes on without it, and the supervisor reports the loss). A no-op without a recorder
    /// ([`Self::wait_for_recorder`] not called). Real-time plants never call it. No
    /// allocation unless a period passes.
    pub fn hold_for_recorder(&mut self, seq: u64) -> Result<(), IpcError> {
        let Some(mut read) = self.recorder_read else {
            return Ok(());
        };
        let window = (self.base.spec.ring_size() as u64 / 2).max(1);
        let period = self.base.spec.timeouts().period;
        let mut period_end: Option<Instant> = None;
        loop {
            while let Some(r) = self.recorded.try_receive() {
                read = read.max(r.states);
            }
            self.recorder_read = Some(read);
            if seq < read + window {
                return Ok(());
            }
            if self.base.termination_requested() {
                return Err(self.base.terminated_error());
            }
            let now = Instant::now();
            let end = *period_end.get_or_insert_with(|| {
                self.stats.recorder_holds += 1;
                now + period
            });
            if now >= end {
                if let Presence::Lost(_) = self.base.presence_of(Role::Recorder)? {
                    self.recorder_read = None;
                    return Ok(());
                }
                period_end = Some(now + period);
                continue;
            }
            if self.recorded.wait(end - now)? == Wake::Terminate {
                return Err(self.base.terminated_error());
            }
        }
    }

    /// Publishes `state` (its `seq` is the step number). No allocation.
    pub fn publish_state(&mut self, state: &State) -> Result<(), IpcError> {
        if !self.connected {
            self.wait_for_controller()?;
        }
        self.state.send(state)?;
        self.stats.states_sent += 1;
        Ok(())
    }

    /// Lockstep: publishes `state` and blocks until the control stamped `state.seq`
    /// arrives. Bounded: after each timeout period without it the controller's liveness is
    /// checked ([`IpcError::PeerLost`] when it died or left), and after `max_periods`
    /// periods of an alive but silent controller the result is [`IpcError::Timeout`].
    pub fn exchange(&mut self, state: &State) -> Result<Control, IpcError> {
        self.publish_state(state)?;
        self.wait_control(state.seq)
    }

    /// Lockstep: blocks until the control stamped `seq` arrives (see [`Self::exchange`]).
    pub fn wait_control(&mut self, seq: u64) -> Result<Control, IpcError> {
        let mut clock = PeriodWait::start(&self.base);
        loop {
            if self.base.termination_requested() {
                return Err(self.base.terminated_error());
            }
            while let Some((control, read_at)) = self.read(seq) {
                if let Some(found) = self.classify(control, read_at, seq)? {
                    return Ok(found);
                }
            }
            if self.follow_restart()? {
                continue;
            }
            clock.wait(&self.base, &mut self.control, Role::Controller, seq)?;
        }
    }

    /// Real time: waits until the control stamped `seq` arrives or `deadline` passes,
    /// whichever is first (a blocking wait on the event service, not a spin). Late
    /// controls (older `seq`) are counted in [`PlantStats::late_controls`]; a passed
    /// deadline in [`PlantStats::deadline_misses`]. When nothing arrived, the controller's
    /// liveness is checked at most once per timeout period (that check allocates), or,
    /// with a monitor thread ([`Self::start_liveness_monitor`]), asked for and its newest
    /// verdict read (no allocation).
    pub fn poll_control(&mut self, seq: u64, deadline: Instant) -> Result<ControlPoll, IpcError> {
        let mut newest_late: Option<Control> = None;
        loop {
            if self.base.termination_requested() {
                return Err(self.base.terminated_error());
            }
            if let Some(found) = self.drain(seq, &mut newest_late)? {
                return Ok(ControlPoll::OnTime(found));
            }
            if self.follow_restart()? {
                continue;
            }
            let now = Instant::now();
            if now >= deadline {
                break;
            }
            if self.control.wait(deadline - now)? == Wake::Terminate {
                return Err(self.base.terminated_error());
            }
        }
        self.stats.deadline_misses += 1;
        if let Some(late) = newest_late {
            return Ok(ControlPoll::Late(late));
        }
        // Nothing came: collect pending notifications (a restarted controller announces
        // its ring generation) without waiting, and follow it.
        if self.control.wait(Duration::ZERO)? == Wake::Terminate {
            return Err(self.base.terminated_error());
        }
        if self.follow_restart()? {
            // The awaited control arrived before this call returned, though after the deadline.
            if let Some(late) = self.drain(seq, &mut newest_late)?.or(newest_late) {
                return Ok(ControlPoll::Late(late));
            }
        }
        if let Some(monitor) = &self.monitor {
            monitor.request();
            if let Some(Presence::Lost(loss)) = monitor.verdict() {
                return Ok(ControlPoll::PeerLost(loss));
            }
            return Ok(ControlPoll::Missed);
        }
        let period = self.base.spec.timeouts().period;
        let now = Instant::now();
        if self
            .last_liveness_check
            .is_none_or(|t| now.duration_since(t) >= period)
        {
            self.last_liveness_check = Some(now);
            if let Presence::Lost(loss) = self.base.presence_of(Role::Controller)? {
                return Ok(ControlPoll::PeerLost(loss));
            }
        }
        Ok(ControlPoll::Missed)
    }

    /// Drains the control stream: returns the control stamped `seq` as soon as it is read,
    /// and keeps the newest older one in `newest_late`. No allocation.
    fn drain(
        &mut self,
        seq: u64,
        newest_late: &mut Option<Control>,
    ) -> Result<Option<Control>, IpcError> {
        while let Some((control, read_at)) = self.read(seq) {
            if let Some(found) = self.classify(control, read_at, seq)? {
                return Ok(Some(found));
            }
            if control.seq < seq && newest_late.is_none_or(|n| n.seq < control.seq) {
                *newest_late = Some(control);
            }
        }
        Ok(None)
    }

    /// Real time, never blocking: drains the control stream and returns the newest valid
    /// control stamped at most `seq` that arrived since the last call (`None` if none).
    /// Counted like [`Self::poll_control`]'s receipts (on time when stamped `seq`, late
    /// when older); no deadline is counted. No allocation.
    pub fn take_control(&mut self, seq: u64) -> Result<Option<Control>, IpcError> {
        let mut newest: Option<Control> = None;
        while let Some((control, read_at)) = self.read(seq) {
            let awaited = self.classify(control, read_at, seq)?;
            let c = awaited.or((control.seq < seq).then_some(control));
            if let Some(c) = c
                && newest.is_none_or(|n| n.seq < c.seq)
            {
                newest = Some(c);
            }
        }
        Ok(newest)
    }

    /// Switches the control stream to a restarted controller's ring generation if one
    /// was announced (see the crate docs, "Restarts"). Allocates only when it switches
    /// (once per restart); otherwise a field test.
    fn follow_restart(&mut self) -> Result<bool, IpcError> {
        if !self.control.restart_announced() {
            return Ok(false);
        }
        let switched = self.control.follow(&self.base.node)?.is_some();
        if switched {
            self.stats.controller_switches += 1;
            // A new controller: check its liveness afresh when it goes silent.
            self.last_liveness_check = None;
            if let Some(monitor) = &self.monitor {
                monitor.new_epoch();
            }
        }
        Ok(switched)
    }

    /// The ring generation of the control stream being read: 0 until a controller was
    /// restarted, then the restarted controller's.
    pub fn control_generation(&self) -> u64 {
        self.control.generation()
    }

    /// Whether the controller's node is lost (dead or gone). Allocates (it lists the
    /// nodes): call it only when controls stop arriving.
    pub fn controller_lost(&self) -> Result<Option<PeerLoss>, IpcError> {
        Ok(match self.base.presence_of(Role::Controller)? {
            Presence::Lost(loss) => Some(loss),
            Presence::Alive => None,
        })
    }

    /// Sorts a received control: `Some` if it is the awaited one.
    /// The next control to look at while `seq` is awaited: the one kept from an earlier
    /// read once its step has come, else the stream's next, with the instant it was read.
    fn read(&mut self, seq: u64) -> Option<(Control, Instant)> {
        if let Some((c, at)) = self.ahead
            && c.seq <= seq
        {
            self.ahead = None;
            return Some((c, at));
        }
        self.control.try_receive().map(|c| (c, Instant::now()))
    }

    fn classify(
        &mut self,
        control: Control,
        read_at: Instant,
        seq: u64,
    ) -> Result<Option<Control>, IpcError> {
        control.validate().map_err(|source| IpcError::BadMessage {
            run_id: self.base.spec.run_id().to_owned(),
            role: Role::Controller,
            source,
        })?;
        if control.seq == seq {
            self.stats.controls_on_time += 1;
            self.received_at = Some(read_at);
            Ok(Some(control))
        } else if control.seq < seq {
            self.stats.late_controls += 1;
            Ok(None)
        } else {
            self.stats.future_controls += 1;
            if self.ahead.is_none_or(|(c, _)| c.seq < control.seq) {
                self.ahead = Some((control, read_at));
            }
            Ok(None)
        }
    }

    /// When the awaited control most recently returned by [`Self::wait_control`],
    /// [`Self::poll_control`] or [`Self::take_control`] was first read from the stream: for
    /// a control sent ahead of its step (and kept, see [`PlantStats::future_controls`])
    /// that is earlier than the call that returned it. `None` before the first.
    pub fn received_at(&self) -> Option<Instant> {
        self.received_at
    }

    /// Ends the run: publishes the end-of-run marker (`seq` = number of steps run, `t` =
    /// final time). The controller and the recorder exit when they see it.
    pub fn finish(&mut self, seq: u64, t: f64) -> Result<(), IpcError> {
        self.state.send(&State::end_of_run(seq, t))?;
        self.stats.states_sent += 1;
        Ok(())
    }

    /// The counters.
    pub fn stats(&self) -> PlantStats {
        let mut stats = self.stats;
        if let Some(monitor) = &self.monitor {
            (stats.liveness_checks, stats.liveness_check_failures) = monitor.counts();
        }
        stats
    }

    /// The run this endpoint belongs to.
    pub fn spec(&self) -> &RunSpec {
        &self.base.spec
    }

    /// One timeout period (how long a single wait blocks before a liveness check).
    pub fn period(&self) -> Duration {
        self.base.spec.timeouts().period
    }

    /// Whether SIGINT/SIGTERM was received (latched).
    pub fn termination_requested(&mut self) -> bool {
        self.base.termination_requested()
    }
}
