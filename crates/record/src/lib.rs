//! Rerun recordings of closed-loop runs.
//!
//! The problem: a reviewer must be able to open one file and see what the controller did
//! at every step — the state against its constraints, the applied input, the disturbance
//! and plant parameters, the cost `phi` and whether the certificate
//! `phi(x_k, pi_k) <= phi(x_{k-1}, pi_{k-1}) - mu L(x_{k-1}, u_{k-1})` held (the decrease
//! against `mu L`), how far the state is from the terminal set `x' P x <= alpha`, which
//! mode each step took — and, for a robot, watch the arm move towards the target. The file
//! must stay readable when the run is stopped early (Ctrl-C, a killed process).
//!
//! [`Recorder`] writes such a file in rerun's `.rrd` format from plain samples
//! ([`RunMeta`], [`RobotVisual`], [`StepSample`]: slices and strings, no controller or
//! plant types). [`read_recording`] reads one back with rerun's own decoder and returns the
//! entity paths, row counts and the scalar and text series.
//!
//! The writer uses rerun's data crates directly (`re_chunk`, `re_sdk_types`,
//! `re_log_encoding`) instead of the `rerun` SDK: it builds one chunk per entity every
//! few steps and writes it synchronously, so there is no batcher thread, no gRPC stack
//! and what has been flushed is on disk.
//!
//! # Timelines
//!
//! * `step` (sequence): the control step index `k`.
//! * `sim_time` (duration): the simulated time `t`.
//!
//! # Entity paths
//!
//! `<joint>`, `<state>`, `<input>`, `<d>`, `<param>`, `<link>` are the names from
//! [`RunMeta`] / [`RobotVisual`] (escaped by rerun where needed; build lookup keys with
//! [`entity`]). One entity per quantity, one series (a `Scalars` instance) per name: the
//! viewer draws a quantity's joints in one plot, with or without the blueprint. Each such
//! entity carries a static legend (`SeriesLines` / `SeriesPoints` names with the unit, e.g.
//! `joint1 [rad]`) and the plain names ([`SERIES_KEYS_COMPONENT`]), by which
//! [`RecordingSummary::scalar_series`] finds series `<name>` of entity `<e>` at `<e>/<name>`.
//!
//! | path | series | when |
//! | --- | --- | --- |
//! | `/__properties` | `RecordingInfo` (name = scenario, start time) | static |
//! | `/run` | `TextDocument` (markdown: scenario, description, robot, `mu`, names) | static |
//! | `/state/q` | joint position per `<joint>` [rad or m] | per step (robot) |
//! | `/state/q/target` | the active target `q` per `<joint>` | per step, when given |
//! | `/state/q/steady_state` | the tracking controller's artificial steady state | per step, when given |
//! | `/state/q_err` | joint error `q - q*` per `<joint>` (the first half of `x`) | per step (robot) |
//! | `/state/qd` | joint velocity per `<joint>` [rad/s or m/s] (the second half of `x`) | per step (robot) |
//! | `/state/x` | controller state per `<state>`, drawn as points (discrete time) | per step (model) |
//! | `/control/u` | applied input per `<input>` [N m or N for a joint], held over the step | per step |
//! | `/disturbance` | disturbance actually applied per `<d>`, held over the step | per step |
//! | `/parameters` | plant parameter `p(t)` per `<param>` | per step |
//! | `<e>/lower`, `<e>/upper` | constant limit lines of `/state/q`, `/state/q_err`, `/state/qd`, `/state/x`, `/control/u`, one per finite bound, red and thin | first and last step, and at a flush every ≥100 steps |
//! | `/cost/phi` | plan cost | per step (when given) |
//! | `/cost/decrease` | achieved decrease | per step (when given) |
//! | `/cost/mu_l` | required decrease `mu L` | per step (when given) |
//! | `/terminal/level` | `x' P x / alpha` (inside when `<= 1`) | per step (when given) |
//! | `/terminal/boundary` | the constant 1 | like the limit lines |
//! | `/mode/code` | the caller's code, held; the legend names the codes ([`RunMeta::mode_names`]) | per step |
//! | `/mode/text` | `TextLog` mode word at the caller's level | when the mode changes |
//! | `/status/code` | step status bits, held | per step (when given) |
//! | `/status/text` | `TextLog` status words at the caller's level | when the status changes |
//! | `/solver/time_us` | solve time in µs | per step (when given) |
//! | `/events` | `TextLog` with level | [`Recorder::log_event`] |
//! | `/robot` | `ViewCoordinates` right-handed, z up | static |
//! | `/robot/links/<link>` | `Transform3D` `world_from_link` | per step |
//! | `/robot/links/<link>/visual/<i>` | `Transform3D` `link_from_visual` + `Boxes3D` / `Cylinders3D` / `Ellipsoids3D` / `Points3D` (mesh marker, labelled) | static |
//! | `/robot/skeleton` | `LineStrips3D` parent origin → child origin | per step |
//! | `/robot/disturbance` | `Arrows3D` where a disturbance acts (empty when none does) | per step, while one acts and once after |
//! | `/robot/trail/<i>` | `LineStrips3D` the end effector's path, 100 steps a segment | every 100 steps and at the end |
//! | `/robot/target/end_effector` | `Transform3D` + `Points3D` and axes at the target's deepest link | at step 0 and at each re-target |
//! | `/robot/target/<link>` (+ `/visual/<i>`) | `Transform3D` (at step 0 and each re-target) + translucent wireframe shapes (static) | [`Recorder::log_target`], [`Recorder::log_target_at`] |
//! | `/robot/target/skeleton` | `LineStrips3D` | like the target's links |
//!
//! [`RecordingSummary::modes`] gives the mode of every step back from `/mode/code` (the
//! steps) and `/mode/text` (the word in force).
//!
//! # Blueprint
//!
//! Every file also holds a blueprint store (same application id, made active and default,
//! time panel on `sim_time`, paused), so that the viewer opens every recording of a kind
//! ([`RunKind`]) on the same screen:
//!
//! * robot: the 3-D view with the event log and the scenario as tabs below it, beside a
//!   grid of time series: joint position (limits, target, steady state), joint error, joint
//!   velocity, input with its limits, `phi` with the decrease and `mu L`, the terminal level
//!   with its boundary, the mode, the disturbance, the parameters, the solve time;
//! * model (the paper's examples): the state and the input with their bounds, then the
//!   disturbance and the parameters; beside them `phi`, the terminal level, the mode, the
//!   solve time, the event log and the scenario.
//!
//! [`RecordingSummary::blueprint`] decodes it.
//!
//! # Durability
//!
//! Rows are buffered per entity and written every [`RecorderOptions::flush_every_steps`]
//! steps (default 200: chunks of a few hundred rows, as rerun's own batcher makes them) or
//! [`RecorderOptions::max_flush_interval`] (default 2 s of wall time), on every event, on [`Recorder::flush`] and on [`Recorder::finish`],
//! which also writes rerun's end-of-stream footer and syncs the file. A process killed
//! without `finish` leaves a file without footer that decodes (in the viewer and in
//! [`read_recording`]) up to the last flush; a message cut in the middle is dropped.
//! (Checked with rerun 0.36.3's own CLI: `rerun rrd verify` passes on a finished file; on
//! a killed one it reports the missing footer while `rerun rrd print` reads every
//! complete chunk, as for a killed rerun SDK process; `rerun rrd optimize` adds a footer.)
//!
//! [`read_recording`] checks the framing before rerun's decoder sees the bytes (a damaged
//! length made it reserve ~100 TB and abort) and catches the panics the arrow decoder
//! raises on damaged payloads, reporting both in [`RecordingSummary::decode_error`].
//!
//! # Example
//!
//! ```
//! # fn main() -> Result<(), feasible_record::RecordError> {
//! use feasible_record::{read_recording, entity, Recorder, RunMeta, StepSample};
//! let dir = std::env::temp_dir().join(format!("feasible-record-doc-{}", std::process::id()));
//! let path = dir.join("doc.rrd");
//! let meta = RunMeta {
//!     scenario: "doc".into(),
//!     state_names: vec!["x1".into()],
//!     input_names: vec!["u".into()],
//!     ..RunMeta::default()
//! };
//! let mut rec = Recorder::create(&path, &meta)?;
//! for k in 0..3u32 {
//!     let x = [0.5f64.powi(k as i32)];
//!     rec.log_step(&StepSample { k: k.into(), t: 0.1 * f64::from(k), x: &x, u: &[0.0],
//!                                mode: "local", ..StepSample::default() })?;
//! }
//! rec.finish()?;
//! let summary = read_recording(&path)?;
//! assert_eq!(summary.scalar_series(&entity(&["state", "x", "x1"])).map(|s| s.len()), Some(3));
//! assert!(summary.blueprint.is_some());
//! # std::fs::remove_dir_all(&dir).ok();
//! # Ok(())
//! # }
//! ```

mod error;
mod reader;
mod recorder;

mod sample;
mod schema;

pub use error::RecordError;
pub use reader::{
    BlueprintContainer, BlueprintSummary, BlueprintView, EntitySummary, RecordingSummary,
    read_recording,
};
pub use recorder::{Recorder, RecorderOptions};
pub use sample::{
    Arrow, EventLevel, Interval, LinkPose, LinkVisual, RobotVisual, RunKind, RunMeta, Shape,
    StepSample, Visual,
};
pub use schema::{
    BLUEPRINT_TIMELINE, DEFAULT_DIR, SERIES_KEYS_COMPONENT, TIMELINE_SIM_TIME, TIMELINE_STEP,
    default_path, entity, utc_timestamp,
};
