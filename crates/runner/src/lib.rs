//! # feasible-runner: the closed loop of a scenario
//!
//! A scenario (`feasible-scenario`) declares a model, a controller, a plant and what the
//! run must show. This crate wires them: it builds the controller of the paper's
//! Algorithms 1–2 (Scokaert, Mayne, Rawlings, *Suboptimal MPC — feasibility implies
//! stability*), the optimal baselines or LQR on the scenario's prediction model
//! ([`build_controller`]; for a robot the joint dynamics linearized at `(q*, 0)` and
//! discretized by ZOH, `x = (q - q*, qd)`, `u = tau - g(q*)`), the plant
//! ([`build_plant`]: rapier or the analytic robot plant, the paper's difference
//! equations), and runs them closed loop:
//!
//! * in this process, lockstep ([`run_in_process`]; tests and campaigns);
//! * as three roles talking over iceoryx2 shared memory (`feasible-ipc`):
//!   [`run_plant_role`] (publishes `[q, qd]` and applies absolute torques
//!   `tau = u + g(q*)`), [`run_controller_role`] (refuses non-finite states, publishes
//!   diagnostics then control, and writes the trace itself because the plans are not on
//!   the wire) and [`run_recorder_role`] (rerun recording and summary).
//!
//! The three roles as processes: [`supervise_run`] ([`supervisor`]) starts them (the
//! application's command line for each), watches them, restarts a dead controller on
//! request and merges what they leave into one [`SupervisedSummary`].
//!
//! Both paths use the same [`LoopController`] (plant state in, plant input out) and
//! [`RunSink`] (summary via `SummaryBuilder`, recording via `feasible-record`), so a run
//! gives the same modes in either.
//!
//! Definitions: the terminal level of `x_k` is `x'Px/alpha` for the Appendix ellipsoid,
//! the polytope/box level for the other sets, `||x||_inf` for `W = {0}`; `x_k ∈ W` when
//! it is at most `1 + 1e-7` (`||x||_inf <= 1e-9` for `{0}`). The disturbance recorded at
//! step `k` is the one the plant applied over the period that led to `x_k`. Solve times
//! are the wall-clock time of the controller's step (data only, never asserted).
//!
//! Real-time mode (`sim-loop --realtime`): [`run_plant_role_realtime`] paces the
//! plant by the wall clock at its integration step, waits for each control until its
//! deadline, holds a stale control for at most `[realtime] max_stale_periods` periods and
//! then applies the declared safe fallback (gravity compensation plus damping, or brake),
//! flagged in the states it publishes and so in the recording
//! ([`run_recorder_role_with`]); its counters ([`PlantReport`]) go into the summary.
//! [`os_sched`] gives each role the OS scheduling of `[realtime] scheduling` (SCHED_FIFO,
//! pinned cores, a niced recorder) at start-up and reports what the OS granted;
//! [`os_stats`] what the OS and the hypervisor took from the plant during the run.

mod error;
mod in_process;
pub mod os_sched;
pub mod os_stats;
mod plant;
mod realtime;
mod roles;
mod setup;
mod sink;
pub mod supervisor;
mod trace;

pub use error::RunError;
pub use in_process::{RunOptions, RunOutput, run_in_process, status_bits, write_summary};
pub use os_sched::{apply_role_scheduling, collect_role_scheduling};
pub use os_stats::OsStats;
pub use plant::{build_plant, split_state};
pub use realtime::{
    LIVENESS_MIN_INTERVAL, LatencyUs, PlantReport, SPIN, run_plant_role_realtime, wait_until,
    wait_until_measured,
};
pub use roles::{
    default_timeouts, run_controller_role, run_plant_role, run_plant_role_reporting,
    run_recorder_role, run_recorder_role_with,
};
pub use setup::{
    ControlOutcome, ControllerSetup, Coordinates, Frame, LEVEL_TOLERANCE, LoopController,
    ORIGIN_TOLERANCE, build_controller, build_terminal, terminal_level,
};
pub use sink::{RunSink, SinkStep, robot_visual, run_meta};
pub use supervisor::{
    Handover, Launch, RoleCommand, SupervisedRun, SupervisedSummary, supervise_run,
};
pub use trace::{TraceWriter, report_record, with_joints};
