//! A peer-liveness check on its own thread, so that the real-time plant never lists the
//! iceoryx2 nodes itself ([`crate::PlantEndpoint::start_liveness_monitor`]).
//!
//! The plant asks for a check on a missed deadline ([`LivenessMonitor::request`]: an
//! atomic increment and a thread unpark, no allocation, no wait) and reads the newest
//! verdict ([`LivenessMonitor::verdict`]: one atomic load). The monitor thread lists the
//! nodes (which allocates and takes milliseconds), stores the verdict, then waits at
//! least `min_interval` before it serves the next request. A verdict is tagged with the
//! epoch it was computed for; the plant starts a new epoch when it follows a restarted
//! controller, so a loss found before the restart is never reported after it.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use iceoryx2::config::Config;

use crate::error::{IpcError, PeerLoss};
use crate::run::{Presence, presence};

/// Verdict codes (the low two bits of the shared word; the epoch is above them).
const NONE: u64 = 0;
const ALIVE: u64 = 1;
const DIED: u64 = 2;
const GONE: u64 = 3;

#[derive(Debug)]
struct Shared {
    /// `epoch << 2 | code` of the newest completed check.
    verdict: AtomicU64,
    /// Checks asked for so far.
    requests: AtomicU64,
    /// Checks completed so far.
    checks: AtomicU64,
    /// Checks whose node listing failed (no verdict stored).
    failures: AtomicU64,
    /// The current epoch (see the module docs).
    epoch: AtomicU64,
    stop: AtomicBool,
}

/// The background liveness check of one peer node (see the module docs).
#[derive(Debug)]
pub(crate) struct LivenessMonitor {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
}

impl LivenessMonitor {
    /// Starts the monitor thread for the node `node_name`. `on_start` runs first on the
    /// new thread (the caller's OS settings, e.g. time sharing and other cores: the
    /// thread inherits the caller's real-time priority and CPU affinity otherwise).
    pub(crate) fn start(
        config: Config,
        node_name: String,
        min_interval: Duration,
        on_start: impl FnOnce() + Send + 'static,
    ) -> Result<LivenessMonitor, IpcError> {
        let shared = Arc::new(Shared {
            verdict: AtomicU64::new(NONE),
            requests: AtomicU64::new(0),
            checks: AtomicU64::new(0),
            failures: AtomicU64::new(0),
            epoch: AtomicU64::new(0),
            stop: AtomicBool::new(false),
        });
        let s = Arc::clone(&shared);
        let name = node_name.clone();
        let thread = std::thread::Builder::new()
            .name("feasible-liveness".into())
            .spawn(move || {
                on_start();
                monitor_loop(&s, &config, &name, min_interval);
            })
            .map_err(|e| IpcError::Iceoryx {
                what: "start the liveness monitor thread",
                service: node_name,
                detail: e.to_string(),
            })?;
        Ok(LivenessMonitor {
            shared,
            thread: Some(thread),
        })
    }

    /// Asks for a fresh check (returns at once; no allocation).
    pub(crate) fn request(&self) {
        self.shared.requests.fetch_add(1, Ordering::AcqRel);
        if let Some(t) = &self.thread {
            t.thread().unpark();
        }
    }

    /// The newest verdict of the current epoch: `None` before the first check of the
    /// epoch completed (one atomic load).
    pub(crate) fn verdict(&self) -> Option<Presence> {
        let v = self.shared.verdict.load(Ordering::Acquire);
        if v >> 2 != self.shared.epoch.load(Ordering::Acquire) {
            return None;
        }
        match v & 3 {
            ALIVE => Some(Presence::Alive),
            DIED => Some(Presence::Lost(PeerLoss::Died)),
            GONE => Some(Presence::Lost(PeerLoss::Gone)),
            _ => None,
        }
    }

    /// Starts a new epoch: earlier verdicts are ignored from now on (a new peer).
    pub(crate) fn new_epoch(&self) {
        self.shared.epoch.fetch_add(1, Ordering::AcqRel);
    }

    /// Checks completed and checks whose listing failed.
    pub(crate) fn counts(&self) -> (u64, u64) {
        (
            self.shared.checks.load(Ordering::Acquire),
            self.shared.failures.load(Ordering::Acquire),
        )
    }
}

impl Drop for LivenessMonitor {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            t.thread().unpark();
            let _ = t.join();
        }
    }
}

fn monitor_loop(s: &Shared, config: &Config, node_name: &str, min_interval: Duration) {
    let mut served = 0u64;
    let mut reported_failure = false;
    while !s.stop.load(Ordering::Acquire) {
        let asked = s.requests.load(Ordering::Acquire);
        if asked == served {
            // Parks until `request` or drop unparks it (spurious wake-ups loop back here).
            std::thread::park();
            continue;
        }
        served = asked;
        let epoch = s.epoch.load(Ordering::Acquire);
        match presence(config, node_name) {
            Ok(p) => {
                let code = match p {
                    Presence::Alive => ALIVE,
                    Presence::Lost(PeerLoss::Died) => DIED,
                    Presence::Lost(PeerLoss::Gone) => GONE,
                };
                s.verdict.store(epoch << 2 | code, Ordering::Release);
            }
            Err(e) => {
                s.failures.fetch_add(1, Ordering::AcqRel);
                if !reported_failure {
                    reported_failure = true;
                    // Through the `log` facade: the application decides where it goes
                    // (its binaries print it on stderr as it stands).
                    log::warn!("feasible-ipc: liveness check of {node_name:?} failed: {e}");
                }
            }
        }
        s.checks.fetch_add(1, Ordering::AcqRel);
        // At least `min_interval` before the next check; an unpark (a request, or the
        // drop) during this wait shortens it only when stopping.
        let checked = std::time::Instant::now();
        while !s.stop.load(Ordering::Acquire) {
            let left = min_interval.saturating_sub(checked.elapsed());
            if left.is_zero() {
                break;
            }
            std::thread::park_timeout(left);
        }
    }
}
