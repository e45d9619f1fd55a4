//! The IPC round trip: a minimal controller (echo) and a round-trip timer over real
//! iceoryx2 services, for the `ipc_round_trip` benchmark and `feasible-ipc`'s tests, which
//! compare what came back against [`echo_reply`]. Kept out of `feasible-ipc` so that
//! the library holds only what the three roles run.

use std::time::Instant;

use feasible_ipc::{
    Control, ControllerEndpoint, Diagnostics, IpcError, MAX_JOINTS, PlantEndpoint, RunSpec, State,
    StateEvent, control_flags,
};
use feasible_vocab::{StepMode, nearest_rank};

/// The control the echo controller answers `state` with: `u_i = -q_i` for the valid
/// entries, mode `WarmStart`, and diagnostics with `phi = t`, `solve_time_ns = seq`.
/// Tests compare what came back against this function.
pub fn echo_reply(state: &State) -> (Control, Diagnostics) {
    let mut control = Control::zeroed(state.seq);
    let n = (state.n as usize).min(MAX_JOINTS);
    control.n = n as u32;
    for (u, q) in control.u.iter_mut().zip(&state.q).take(n) {
        *u = -q;
    }
    control.mode = StepMode::WarmStart.code();
    let mut diagnostics = Diagnostics::empty(state.seq);
    diagnostics.phi = state.t;
    diagnostics.solve_time_ns = state.seq;
    diagnostics.mode = StepMode::WarmStart.code();
    (control, diagnostics)
}

/// Runs an echo controller on `endpoint` until the end-of-run marker: each state is
/// answered with [`echo_reply`]; refused states with a zero control flagged
/// `STATE_REFUSED`. Returns the number of steps answered. No allocation per step.
pub fn run_echo_controller(endpoint: &mut ControllerEndpoint) -> Result<u64, IpcError> {
    let mut steps = 0;
    loop {
        match endpoint.wait_state()? {
            StateEvent::Step(state) => {
                let (control, diagnostics) = echo_reply(&state);
                endpoint.publish(&control, &diagnostics)?;
                steps += 1;
            }
            StateEvent::Refused { state, .. } => {
                let control = Control::zeroed(state.seq).with_flags(control_flags::STATE_REFUSED);
                endpoint.publish_control(&control)?;
                steps += 1;
            }
            StateEvent::EndOfRun(_) => return Ok(steps),
        }
    }
}

/// Round-trip figures in nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RoundTripStats {
    /// Round trips timed.
    pub count: usize,
    /// Fastest.
    pub min_ns: u64,
    /// Median.
    pub median_ns: u64,
    /// 99th percentile.
    pub p99_ns: u64,
    /// 99.9th percentile.
    pub p999_ns: u64,
    /// Slowest.
    pub max_ns: u64,
}

impl RoundTripStats {
    /// Figures of `samples_ns` (sorted in place); `None` when empty.
    pub fn from_samples(samples_ns: &mut [u64]) -> Option<RoundTripStats> {
        samples_ns.sort_unstable();
        let sorted = &*samples_ns;
        Some(RoundTripStats {
            count: sorted.len(),
            min_ns: *sorted.first()?,
            median_ns: nearest_rank(sorted, 0.5)?,
            p99_ns: nearest_rank(sorted, 0.99)?,
            p999_ns: nearest_rank(sorted, 0.999)?,
            max_ns: *sorted.last()?,
        })
    }
}

/// Times `samples_ns.len()` lockstep round trips (publish state, receive the reply) of
/// an `n`-entry state against whatever controller serves `plant`'s run, starting at step
/// `first_seq`. Each round trip's time goes into `samples_ns`; no allocation inside the
/// loop. Returns the next free `seq`.
pub fn time_round_trips(
    plant: &mut PlantEndpoint,
    first_seq: u64,
    n: usize,
    samples_ns: &mut [u64],
) -> Result<u64, IpcError> {
    let mut state = State::zeroed(first_seq, 0.0);
    state.n = n.min(MAX_JOINTS) as u32;
    let mut seq = first_seq;
    for slot in samples_ns.iter_mut() {
        state.seq = seq;
        state.t = seq as f64 * 1e-3;
        for (i, q) in state.q.iter_mut().enumerate().take(n.min(MAX_JOINTS)) {
            *q = seq as f64 + i as f64;
        }
        let start = Instant::now();
        let control = plant.exchange(&state)?;
        *slot = start.elapsed().as_nanos() as u64;
        debug_assert_eq!(control.seq, seq);
        seq += 1;
    }
    Ok(seq)
}

/// Measures `count` round trips with the echo controller on a second thread of this
/// process (same shared-memory path as between processes). For benchmarks and quick
/// figures; the integration tests also measure across real processes.
pub fn measure_round_trips(
    spec: &RunSpec,
    n: usize,
    warmup: usize,
    count: usize,
) -> Result<RoundTripStats, IpcError> {
    let controller_spec = spec.clone();
    let controller = std::thread::spawn(move || -> Result<u64, IpcError> {
        let mut endpoint = ControllerEndpoint::create(&controller_spec)?;
        run_echo_controller(&mut endpoint)
    });
    let result = (|| {
        let mut plant = PlantEndpoint::create(spec)?;
        let mut warm = vec![0u64; warmup];
        let seq = time_round_trips(&mut plant, 0, n, &mut warm)?;
        let mut samples = vec![0u64; count];
        let seq = time_round_trips(&mut plant, seq, n, &mut samples)?;
        plant.finish(seq, seq as f64 * 1e-3)?;
        Ok(samples)
    })();
    let joined = controller.join();
    let mut samples = result?;
    match joined {
        Ok(r) => {
            r?;
        }
        Err(_) => {
            return Err(IpcError::Iceoryx {
                what: "join echo controller thread",
                service: spec.prefix().to_owned(),
                detail: "the thread panicked".to_owned(),
            });
        }
    }
    RoundTripStats::from_samples(&mut samples).ok_or(IpcError::Iceoryx {
        what: "measure round trips",
        service: spec.prefix().to_owned(),
        detail: "count was 0".to_owned(),
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_use_nearest_rank() {
        // 1..=100: nearest-rank median is the 50th value, p99 the 99th.
        let mut v: Vec<u64> = (1..=100).rev().collect();
        let s = RoundTripStats::from_samples(&mut v).unwrap();
        assert_eq!(
            (s.min_ns, s.median_ns, s.p99_ns, s.p999_ns, s.max_ns),
            (1, 50, 99, 100, 100)
        );
        assert!(RoundTripStats::from_samples(&mut []).is_none());
    }

    #[test]
    fn echo_negates_the_valid_entries() {
        let s = State::model(7, 0.5, &[1.0, -2.0]).unwrap();
        let (c, d) = echo_reply(&s);
        assert_eq!(
            (c.seq, c.u(), c.mode()),
            (7, &[-1.0, 2.0][..], Some(StepMode::WarmStart))
        );
        assert_eq!((d.seq, d.phi, d.solve_time_ns), (7, 0.5, 7));
    }
}
