//! The three roles of a run over iceoryx2 (`feasible-ipc`), each in its own process.
//!
//! Lockstep: the plant publishes state `k` and waits for the control stamped `k`. After
//! the last control it publishes the final state `x_K` (`seq = steps`, which the
//! controller does not answer and the recorder uses for the summary's final state), then
//! the end-of-run marker.
//!
//! One period ahead (`[controller] compute_delay = "one-period"`): the controller answers
//! state `k` with control `k + 1`, planned from its prediction of `x_{k+1}` (and answers
//! the first state it handles with its own control too). In lockstep the plant, after
//! publishing state `k` and taking control `k`, also waits for control `k + 1` before it
//! runs period `k`: so the controller plans from every state, as it does without the
//! lead, and the run is reproducible.
//!
//! One file per process: [`plant`] (lockstep; real time is [`crate::realtime`]),
//! [`controller`] and [`recorder`]. This module holds what they share: the default
//! timeouts, the mapping of IPC errors to the role that met them, and the state message
//! the plant publishes.

mod controller;
mod plant;
mod recorder;

pub use controller::run_controller_role;
pub use plant::{run_plant_role, run_plant_role_reporting};
pub use recorder::{run_recorder_role, run_recorder_role_with};

use std::time::Duration;

use feasible_ipc::{IpcError, MAX_JOINTS, State, Timeouts};
use feasible_scenario::{ModelSpec, Scenario};

use crate::error::RunError;
use crate::plant::split_state;

/// Timeouts of a `sim-loop` run: 100 ms periods (a dead peer is noticed within ~0.1 s),
/// 300 silent periods (30 s: a long first solve), 60 s to connect (the roles design the
/// terminal set before connecting).
pub fn default_timeouts() -> Timeouts {
    Timeouts {
        period: Duration::from_millis(100),
        max_periods: 300,
        connect: Duration::from_secs(60),
    }
}

pub(crate) fn ipc(role: &'static str) -> impl Fn(IpcError) -> RunError {
    move |source| RunError::Ipc { role, source }
}

fn is_robot(s: &Scenario) -> bool {
    matches!(s.model, ModelSpec::Urdf(_))
}

pub(crate) fn state_message(
    k: u64,
    t: f64,
    plant_state: &[f64],
    disturbance: &[f64],
    params: &[f64],
    robot: bool,
) -> Result<State, RunError> {
    let msg = |source| RunError::Message {
        role: "plant",
        k,
        source,
    };
    let (q, qd) = split_state(plant_state, robot);
    let st = if robot {
        State::robot(k, t, q, qd)
    } else {
        State::model(k, t, q)
    }
    .map_err(msg)?;
    let d = &disturbance[..disturbance.len().min(MAX_JOINTS)];
    let p = &params[..params.len().min(MAX_JOINTS)];
    st.with_disturbance(d)
        .and_then(|st| st.with_params(p))
        .map_err(msg)
}

/// `state` with the input applied over the step before it (robots: `n` joints).
pub(crate) fn with_applied(state: State, u: &[f64], k: u64) -> Result<State, RunError> {
    state.with_applied(u).map_err(|source| RunError::Message {
        role: "plant",
        k,
        source,
    })
}
