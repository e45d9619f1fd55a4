//! What every endpoint shares: its node, the peer-liveness check, termination requests.

use std::cell::Cell;
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use iceoryx2_bb_posix::signal::SignalHandler;

use crate::channel::{Inbox, Message, Wake};
use crate::error::IpcError;
use crate::run::{CleanupReport, Presence, Role, RunSpec, cleanup_stale_resources, presence};

/// The node of one role plus the bookkeeping common to all endpoints.
#[derive(Debug)]
pub(crate) struct Base {
    pub(crate) spec: RunSpec,
    pub(crate) role: Role,
    pub(crate) stale: CleanupReport,
    terminated: Cell<bool>,
    // Declared last: dropped after the ports that the owning endpoint declares first.
    pub(crate) node: Node<ipc::Service>,
}

impl Base {
    /// Cleans stale resources of dead nodes, then creates the node `feasible/<run>/<role>`.
    pub(crate) fn create(spec: &RunSpec, role: Role) -> Result<Base, IpcError> {
        let stale = cleanup_stale_resources(spec.config())?;
        let name = spec.node_name(role);
        let node_name = NodeName::new(&name).map_err(crate::error::iox("make node name", &name))?;
        let node = NodeBuilder::new()
            .name(&node_name)
            .config(spec.config())
            .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
            .create::<ipc::Service>()
            .map_err(crate::error::iox("create node", &name))?;
        // Installs iceoryx2's SIGINT/SIGTERM handler now (it is lazy), so that Ctrl-C is
        // latched for `termination_requested` instead of killing the process mid-write.
        let _ = SignalHandler::last_signal();
        Ok(Base {
            spec: spec.clone(),
            role,
            stale,
            terminated: Cell::new(false),
            node,
        })
    }

    /// Whether SIGINT/SIGTERM was received (latched; an atomic load, no allocation).
    pub(crate) fn termination_requested(&self) -> bool {
        if !self.terminated.get() && SignalHandler::termination_requested() {
            self.terminated.set(true);
        }
        self.terminated.get()
    }

    /// Error for a termination request.
    pub(crate) fn terminated_error(&self) -> IpcError {
        IpcError::TerminationRequested {
            run_id: self.spec.run_id().to_owned(),
            role: self.role,
        }
    }

    /// Liveness of `role` (allocates; only on timeout paths).
    pub(crate) fn presence_of(&self, role: Role) -> Result<Presence, IpcError> {
        presence(self.spec.config(), &self.spec.node_name(role))
    }

    /// Polls `ready` every millisecond until it holds or the connect timeout passes.
    /// Only used at start-up.
    pub(crate) fn wait_until(
        &self,
        role: Role,
        service: &str,
        mut ready: impl FnMut(&Node<ipc::Service>) -> Result<bool, IpcError>,
    ) -> Result<(), IpcError> {
        let timeout = self.spec.timeouts().connect;
        let start = Instant::now();
        loop {
            if ready(&self.node)? {
                return Ok(());
            }
            if self.termination_requested() {
                return Err(self.terminated_error());
            }
            if start.elapsed() >= timeout {
                return Err(IpcError::PeerNotConnected {
                    run_id: self.spec.run_id().to_owned(),
                    role,
                    service: service.to_owned(),
                    waited: timeout,
                });
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// Outcome of one elapsed timeout period while waiting for `peer` at step `seq`:
    /// `Ok(())` to keep waiting, or the error that ends the wait.
    pub(crate) fn on_period_elapsed(
        &self,
        peer: Role,
        seq: u64,
        periods: u32,
    ) -> Result<(), IpcError> {
        if self.termination_requested() {
            return Err(self.terminated_error());
        }
        let timeouts = *self.spec.timeouts();
        match self.presence_of(peer)? {
            Presence::Lost(loss) => Err(IpcError::PeerLost {
                run_id: self.spec.run_id().to_owned(),
                role: peer,
                loss,
                seq,
                periods,
                period: timeouts.period,
            }),
            Presence::Alive if periods >= timeouts.max_periods => Err(IpcError::Timeout {
                run_id: self.spec.run_id().to_owned(),
                role: peer,
                seq,
                periods,
                period: timeouts.period,
            }),
            Presence::Alive => Ok(()),
        }
    }
}

/// The clock of a blocking wait for a peer's message, bounded by the run's timeout
/// periods: the controller waiting for a state and the lockstep plant waiting for a
/// control count elapsed periods and judge the peer after each one the same way.
pub(crate) struct PeriodWait {
    period: Duration,
    periods: u32,
    period_end: Instant,
}

impl PeriodWait {
    /// Starts the first period now.
    pub(crate) fn start(base: &Base) -> PeriodWait {
        let period = base.spec.timeouts().period;
        PeriodWait {
            period,
            periods: 0,
            period_end: Instant::now() + period,
        }
    }

    /// One turn of the wait, for when nothing usable has arrived: blocks on `inbox` until
    /// the current period ends or a notification comes; if the period has already ended,
    /// counts it and asks [`Base::on_period_elapsed`] about `peer` (awaited at step
    /// `seq`) instead. `Ok(())`: look at the stream again. No allocation unless a period
    /// passes.
    pub(crate) fn wait<T: Message>(
        &mut self,
        base: &Base,
        inbox: &mut Inbox<T>,
        peer: Role,
        seq: u64,
    ) -> Result<(), IpcError> {
        let now = Instant::now();
        if now >= self.period_end {
            self.periods += 1;
            base.on_period_elapsed(peer, seq, self.periods)?;
            self.period_end = now + self.period;
            return Ok(());
        }
        if inbox.wait(self.period_end - now)? == Wake::Terminate {
            return Err(base.terminated_error());
        }
        Ok(())
    }
}
