//! The validated scenario: what the runner builds the closed loop from.
//!
//! Every value here has been checked (see `validate.rs`): dimensions agree,
//! weights are symmetric positive definite, ranges hold, files exist. The runner
//! can use them without re-checking.

use std::path::PathBuf;

use feasible_model::Robot;
use feasible_vocab::{Fallback, TerminalKind};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::expect::Expectations;

pub use feasible_plant::spec::{DisturbanceSpec, ScheduleSpec};

/// A validated scenario file.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// The file it was read from.
    pub path: PathBuf,
    /// Short name (used for recording file names).
    pub name: String,
    /// One-paragraph description.
    pub description: String,
    /// Simulated duration, seconds.
    pub duration_s: f64,
    /// Number of control steps: `round(duration_s / dt)`.
    pub steps: usize,
    /// The prediction model (and the plant's nominal model).
    pub model: ModelSpec,
    /// `true` when the initial state is declared to violate the state constraints (Example 2).
    pub starts_outside_constraints: bool,
    /// The controller.
    pub controller: ControllerSpec,
    /// The plant the controller is run against.
    pub plant: PlantSpec,
    /// What the run must show.
    pub expect: Expectations,
    /// Real-time policy (`[realtime]`; defaults when the section is absent).
    pub realtime: RealtimeSpec,
    /// What the robot is to follow (`[reference]`): `None` for non-robot models; for a
    /// robot without the section, one waypoint `model.target_q` at 0 (`declared = false`).
    pub reference: Option<ReferenceSpec>,
}

/// The default `[reference] tolerance` (rad or m, and rad/s or m/s).
pub const DEFAULT_REFERENCE_TOLERANCE: f64 = 0.01;

/// What a reference point outside the admissible set means (`[reference] outside_limits`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum OutsideLimits {
    /// A point outside the joint position limits, or one whose gravity torque exceeds the
    /// effort limits, is a validation error.
    #[default]
    Refuse,
    /// Such a point is accepted: the controller goes to the admissible steady state nearest
    /// to it.
    Nearest,
}

impl OutsideLimits {
    /// The word used in scenario files.
    pub fn as_str(self) -> &'static str {
        match self {
            OutsideLimits::Refuse => "refuse",
            OutsideLimits::Nearest => "nearest",
        }
    }
}

/// One waypoint: the target joint positions from `at_s` on.
#[derive(Debug, Clone, PartialEq)]
pub struct Waypoint {
    /// Joint positions, one per degree of freedom (after locking), in the model's order.
    pub q: Vec<f64>,
    /// The time it becomes the target, seconds (finite, >= 0, below the run's duration).
    pub at_s: f64,
}

/// A time-parametrized reference read from a CSV file (`kind = "trajectory"`).
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// The CSV file, resolved against the scenario file's folder.
    pub file: PathBuf,
    /// Row times, seconds: finite, >= 0, strictly increasing, at least one.
    pub t: Vec<f64>,
    /// Row joint positions, one row per time, one value per degree of freedom.
    pub q: Vec<Vec<f64>>,
}

impl Trajectory {
    /// Linear interpolation of the rows at `t`, held at the first row before it and at the
    /// last row after it; writes `min(out.len(), dof)` values.
    fn sample(&self, t: f64, out: &mut [f64]) {
        // Rows with t_i <= t; a NaN `t` counts none and gets the first row.
        let after = self.t.partition_point(|&ti| ti <= t);
        let copy = |row: Option<&Vec<f64>>, out: &mut [f64]| {
            for (o, v) in out.iter_mut().zip(row.into_iter().flatten()) {
                *o = *v;
            }
        };
        if after == 0 {
            return copy(self.q.first(), out);
        }
        if after >= self.t.len() {
            return copy(self.q.last(), out);
        }
        let i0 = after - 1;
        let (Some(&t0), Some(&t1), Some(q0), Some(q1)) = (
            self.t.get(i0),
            self.t.get(after),
            self.q.get(i0),
            self.q.get(after),
        ) else {
            return;
        };
        // t0 <= t < t1, and validation made t1 > t0.
        let s = (t - t0) / (t1 - t0);
        for (o, (a, b)) in out.iter_mut().zip(q0.iter().zip(q1)) {
            *o = a + s * (b - a);
        }
    }
}

/// `[reference]`, validated: the waypoints or the trajectory the robot is to follow.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceSpec {
    /// `false`: made from `model.target_q` (the file has no `[reference]`).
    pub declared: bool,
    /// A waypoint is reached when `max_j |q_j - q_wp_j| <= tolerance` and
    /// `max_j |qd_j| <= tolerance` (finite, > 0).
    pub tolerance: f64,
    /// Whether points outside the admissible set were refused or accepted.
    pub outside_limits: OutsideLimits,
    /// The waypoints, `at_s` strictly increasing (empty for a trajectory).
    pub waypoints: Vec<Waypoint>,
    /// The trajectory (`None` for waypoints).
    pub trajectory: Option<Trajectory>,
}

impl ReferenceSpec {
    /// One waypoint `q` at 0: what a robot scenario without `[reference]` follows.
    pub fn fixed(q: Vec<f64>) -> ReferenceSpec {
        ReferenceSpec {
            declared: false,
            tolerance: DEFAULT_REFERENCE_TOLERANCE,
            outside_limits: OutsideLimits::Refuse,
            waypoints: vec![Waypoint { q, at_s: 0.0 }],
            trajectory: None,
        }
    }

    /// The active target at time `t`, written into `out` (`len = dof`), with no allocation:
    /// for waypoints the last one with `at_s <= t` (the first one before its `at_s`); for a
    /// trajectory the linear interpolation of its rows in `t`, held at the ends.
    ///
    /// `at_s <= t` allows a relative slack of 1e-9, so that a step time `k dt` summed in
    /// floating point switches at the waypoint's own step. Only `min(out.len(), dof)`
    /// values are written.
    pub fn target_at(&self, t: f64, out: &mut [f64]) {
        if let Some(tr) = &self.trajectory {
            tr.sample(t, out);
            return;
        }
        let i = self.active_waypoint(t).unwrap_or(0);
        if let Some(w) = self.waypoints.get(i) {
            for (o, v) in out.iter_mut().zip(&w.q) {
                *o = *v;
            }
        }
    }

    /// Index of the waypoint active at `t`: the last with `at_s <= t` (with the slack of
    /// [`ReferenceSpec::target_at`]); `None` before the first `at_s` and for a trajectory.
    pub fn active_waypoint(&self, t: f64) -> Option<usize> {
        self.waypoints
            .partition_point(|w| has_started(w.at_s, t))
            .checked_sub(1)
    }

    /// The first target: the first waypoint's `q`, or the trajectory's first row.
    pub fn first_target(&self) -> Option<&[f64]> {
        match &self.trajectory {
            Some(tr) => tr.q.first().map(Vec::as_slice),
            None => self.waypoints.first().map(|w| w.q.as_slice()),
        }
    }
}

/// `at_s <= t` with a relative slack of 1e-9 (step times are sums of `dt`).
pub(crate) fn has_started(at_s: f64, t: f64) -> bool {
    at_s <= t + 1e-9 * at_s.abs().max(1.0)
}

/// The plant's safe fallback in real-time mode, applied once the last control is stale.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum SafeFallback {
    /// `tau = g(q) - Kd qd`: gravity of the nominal model at the current `q`, plus joint damping.
    #[default]
    GravityDamping,
    /// `tau = g(q) - 10 Kd qd`: the same law with ten times the damping (stops the joints).
    Brake,
}

impl SafeFallback {
    /// The word used in scenario files and summaries.
    pub fn as_str(self) -> &'static str {
        match self {
            SafeFallback::GravityDamping => "gravity-damping",
            SafeFallback::Brake => "brake",
        }
    }

    /// Factor applied to the declared damping (1 for `gravity-damping`, 10 for `brake`).
    pub fn damping_factor(self) -> f64 {
        match self {
            SafeFallback::GravityDamping => 1.0,
            SafeFallback::Brake => 10.0,
        }
    }
}

/// OS scheduling of the roles of a real-time run (`[realtime] scheduling`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum SchedPolicy {
    /// The OS default time sharing (`SCHED_OTHER`): nothing is changed.
    #[default]
    Normal,
    /// `SCHED_FIFO` for the plant and the controller (the recorder stays time-shared,
    /// niced): they preempt every time-shared process on their cores.
    Fifo,
}

impl SchedPolicy {
    /// The word used in scenario files and summaries.
    pub fn as_str(self) -> &'static str {
        match self {
            SchedPolicy::Normal => "normal",
            SchedPolicy::Fifo => "fifo",
        }
    }
}

/// Default `SCHED_FIFO` priority of the plant.
pub const DEFAULT_PLANT_PRIORITY: u8 = 80;
/// Default `SCHED_FIFO` priority of the controller.
pub const DEFAULT_CONTROLLER_PRIORITY: u8 = 70;
/// Default nice value of the recorder with `scheduling = "fifo"`.
pub const DEFAULT_RECORDER_NICE: i32 = 10;

/// How the OS schedules the three roles of a real-time run (`[realtime]` keys
/// `scheduling`, `plant_core`, `controller_core`, `recorder_core`, `plant_priority`,
/// `controller_priority`, `recorder_nice`), validated. What the OS actually granted is
/// reported in the run's summary (`scheduling`), never a reason to fail the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SchedulingSpec {
    /// The policy of the plant and the controller.
    pub policy: SchedPolicy,
    /// The CPU the plant is pinned to (`None`: not pinned).
    pub plant_core: Option<usize>,
    /// The CPU the controller is pinned to (`None`: not pinned).
    pub controller_core: Option<usize>,
    /// The CPU the recorder is pinned to (`None`: `controller_core`).
    pub recorder_core: Option<usize>,
    /// `SCHED_FIFO` priority of the plant (1..=99; used with `Fifo` only).
    pub plant_priority: u8,
    /// `SCHED_FIFO` priority of the controller (1..=99; used with `Fifo` only).
    pub controller_priority: u8,
    /// Nice value of the recorder (`None`: unchanged).
    pub recorder_nice: Option<i32>,
}

impl Default for SchedulingSpec {
    /// The OS defaults: time sharing, no pinning, nothing niced.
    fn default() -> Self {
        SchedulingSpec {
            policy: SchedPolicy::Normal,
            plant_core: None,
            controller_core: None,
            recorder_core: None,
            plant_priority: DEFAULT_PLANT_PRIORITY,
            controller_priority: DEFAULT_CONTROLLER_PRIORITY,
            recorder_nice: None,
        }
    }
}

/// Default joint damping of the real-time fallback, N·m·s/rad.
pub const DEFAULT_FALLBACK_DAMPING: f64 = 1.0;
/// Default number of control periods a stale control is held.
pub const DEFAULT_MAX_STALE_PERIODS: usize = 2;
/// Default deadline of a control, as a fraction of the plant step.
pub const DEFAULT_DEADLINE_FRACTION: f64 = 0.5;

/// `[realtime]`, validated.
///
/// In real-time mode the plant publishes state `k` at the wall-clock instant of its
/// step `k S` (`S` = plant steps per control period) and waits at most
/// `deadline_fraction * step_s` for the control stamped `k`. Control `j` is *fresh* for
/// period `j` and may be *held* over periods `j+1 ..= j+max_stale_periods`; from period
/// `j + max_stale_periods + 1` on, without a newer control, the plant applies `fallback`.
#[derive(Debug, Clone, PartialEq)]
pub struct RealtimeSpec {
    /// Whether the file has a `[realtime]` section.
    pub declared: bool,
    /// Control periods a stale control may be held.
    pub max_stale_periods: usize,
    /// The safe fallback.
    pub fallback: SafeFallback,
    /// Joint damping `Kd` per joint (N·m·s/rad; one per joint of the robot, empty otherwise).
    pub damping: Vec<f64>,
    /// Deadline of the control after the state's publication, as a fraction of the plant step.
    pub deadline_fraction: f64,
    /// OS scheduling of the roles.
    pub scheduling: SchedulingSpec,
}

impl RealtimeSpec {
    /// The defaults for `joints` joints (the section absent).
    pub fn defaults(joints: usize) -> RealtimeSpec {
        RealtimeSpec {
            declared: false,
            max_stale_periods: DEFAULT_MAX_STALE_PERIODS,
            fallback: SafeFallback::GravityDamping,
            damping: vec![DEFAULT_FALLBACK_DAMPING; joints],
            deadline_fraction: DEFAULT_DEADLINE_FRACTION,
            scheduling: SchedulingSpec::default(),
        }
    }
}

/// The name of one of the paper's nonlinear models, as a scenario gives it (`[model]
/// name`); the plant's difference equations are `feasible_plant::paper::PaperModel`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PaperModelName {
    /// Example 2: `x+ = x^2 + u^3` (n = m = 1).
    Example2,
}

impl PaperModelName {
    /// State and input dimensions `(n, m)`.
    pub fn dims(self) -> (usize, usize) {
        match self {
            PaperModelName::Example2 => (1, 1),
        }
    }
}

/// The model the controller predicts with.
// Built once per run; boxing the robot would only make matching clumsier.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum ModelSpec {
    /// A URDF robot linearized at `target_q`; state `x = (q - q*, qd)`, input `u = tau - g(q*)`.
    Urdf(UrdfModel),
    /// `x+ = A x + B u`.
    Linear(LinearModel),
    /// One of the paper's nonlinear models.
    Paper(PaperModelSpec),
}

/// A URDF robot model.
#[derive(Debug, Clone)]
pub struct UrdfModel {
    /// The URDF file, resolved against the scenario file's folder.
    pub urdf: PathBuf,
    /// Joints locked at a position (`robot.lock(&lock)`), in file order.
    pub lock: Vec<(String, f64)>,
    /// Target joint positions `q*` (one per remaining degree of freedom).
    pub target_q: Vec<f64>,
    /// Initial joint positions.
    pub initial_q: Vec<f64>,
    /// Initial joint velocities.
    pub initial_qd: Vec<f64>,
    /// The robot, loaded and locked during validation (`robot.joint_names()`,
    /// `robot.name()`, limits, dynamics).
    pub robot: Robot,
}

/// A linear model.
#[derive(Debug, Clone)]
pub struct LinearModel {
    /// `n x n`.
    pub a: DMatrix<f64>,
    /// `n x m`.
    pub b: DMatrix<f64>,
    /// Initial state.
    pub x0: DVector<f64>,
}

/// One of the paper's models with its initial state.
#[derive(Debug, Clone)]
pub struct PaperModelSpec {
    /// Which model.
    pub name: PaperModelName,
    /// Initial state.
    pub x0: DVector<f64>,
}

impl Scenario {
    /// The controller's box bounds in controller coordinates. For a robot this
    /// needs `g(q*)` (`tau_gravity`, from the linearization); for other models
    /// it is ignored. `None` if `tau_gravity` has the wrong length.
    pub fn controller_bounds(&self, tau_gravity: &[f64]) -> Option<BoxBounds> {
        match (&self.controller.constraints, &self.model) {
            (Constraints::Box(b), _) => Some(b.clone()),
            (Constraints::Joint(j), ModelSpec::Urdf(u)) => j.to_box(&u.target_q, tau_gravity),
            (Constraints::Joint(_), _) => None,
        }
    }
}

impl ModelSpec {
    /// State dimension `n`.
    pub fn state_dim(&self) -> usize {
        match self {
            ModelSpec::Urdf(u) => 2 * u.target_q.len(),
            ModelSpec::Linear(l) => l.a.nrows(),
            ModelSpec::Paper(p) => p.name.dims().0,
        }
    }

    /// Input dimension `m`.
    pub fn input_dim(&self) -> usize {
        match self {
            ModelSpec::Urdf(u) => u.target_q.len(),
            ModelSpec::Linear(l) => l.b.ncols(),
            ModelSpec::Paper(p) => p.name.dims().1,
        }
    }

    /// Initial state in controller coordinates (`(q0 - q*, qd0)` for a robot).
    pub fn initial_state(&self) -> DVector<f64> {
        match self {
            ModelSpec::Urdf(u) => {
                let dof = u.target_q.len();
                DVector::from_iterator(
                    2 * dof,
                    u.initial_q
                        .iter()
                        .zip(&u.target_q)
                        .map(|(q, t)| q - t)
                        .chain(u.initial_qd.iter().copied()),
                )
            }
            ModelSpec::Linear(l) => l.x0.clone(),
            ModelSpec::Paper(p) => p.x0.clone(),
        }
    }

    /// Short word for the kind of model (`urdf`, `linear`, `paper`).
    pub fn kind_name(&self) -> &'static str {
        match self {
            ModelSpec::Urdf(_) => "urdf",
            ModelSpec::Linear(_) => "linear",
            ModelSpec::Paper(_) => "paper",
        }
    }
}

/// The controllers of the paper and the LQR reference.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Algorithm {
    /// Algorithm 2: suboptimal dual-mode MPC (`x_N ∈ W`, `h_L` inside `W`).
    SuboptimalDual,
    /// Algorithm 1: suboptimal classical MPC (`x_N = 0`).
    SuboptimalClassical,
    /// Optimal dual-mode MPC (baseline).
    OptimalDual,
    /// Optimal classical MPC (baseline, QP with `x_N = 0`).
    OptimalClassical,
    /// The unconstrained LQR law alone (reference).
    Lqr,
}

impl Algorithm {
    /// Dual-mode (terminal set `W` and local law) rather than classical.
    pub fn is_dual(self) -> bool {
        matches!(self, Algorithm::SuboptimalDual | Algorithm::OptimalDual)
    }
    /// Classical (`x_N = 0`).
    pub fn is_classical(self) -> bool {
        matches!(
            self,
            Algorithm::SuboptimalClassical | Algorithm::OptimalClassical
        )
    }
    /// One of the paper's suboptimal algorithms (uses `mu`).
    pub fn is_suboptimal(self) -> bool {
        matches!(
            self,
            Algorithm::SuboptimalDual | Algorithm::SuboptimalClassical
        )
    }
    /// The word used in scenario files.
    pub fn as_str(self) -> &'static str {
        match self {
            Algorithm::SuboptimalDual => "suboptimal-dual",
            Algorithm::SuboptimalClassical => "suboptimal-classical",
            Algorithm::OptimalDual => "optimal-dual",
            Algorithm::OptimalClassical => "optimal-classical",
            Algorithm::Lqr => "lqr",
        }
    }
}

/// The local law `h_L` used inside the terminal set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LocalLaw {
    /// The unconstrained discrete LQR law `u = K x` from `(A, B, Q, R)`.
    Lqr,
    /// `u = 0`.
    Zero,
}

/// Terminal set and local law.
#[derive(Debug, Clone, PartialEq)]
pub struct TerminalSpec {
    /// The set.
    pub set: TerminalKind,
    /// The law used inside it.
    pub local_law: LocalLaw,
}

/// How the suboptimal controller's conic recompute (clarabel) is solved, `[controller]
/// solve`; every plan, however found, is checked on the model before it is accepted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum SolveMode {
    /// Full accuracy only (the default; the scenarios' expectations were measured so).
    #[default]
    Exact,
    /// A reduced-accuracy solve on slightly tightened constraints first, the exact solve
    /// only if its plan fails the check (`feasible_mpc::SuboptimalOptions::fast_solve`).
    Fast,
    /// As `fast`, and the interior-point method stops at its first primal-feasible iterate
    /// (`feasible_mpc::SuboptimalOptions::early_stop`): the shortest solves, plans further
    /// from the optimum.
    Early,
}

/// Which solver runs the suboptimal controller's recompute, `[controller] solver`
/// (`feasible_mpc::RecomputeSolver`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum RecomputeSolver {
    /// The Riccati interior-point method of `feasible-ocp`, clarabel as its fallback (the
    /// default; a polytope `W` uses clarabel alone).
    #[default]
    Riccati,
    /// clarabel only.
    Clarabel,
}

/// Largest `[controller] budget_us` (one second: beyond it a budget caps nothing a
/// controller period could use).
pub const MAX_BUDGET_US: f64 = 1e6;

/// When the control computed from state `k` is applied, `[controller] compute_delay`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ComputeDelay {
    /// The control stamped `k` is computed from the measured state `x_k` and applied in
    /// period `k` (the default; the paper's loop). In real time it is due
    /// `deadline_fraction` plant steps after state `k` is published.
    #[default]
    None,
    /// The controller gets one control period to compute: from the measured `x_k` and the
    /// control it already sent for period `k` it predicts `x_{k+1}` with its own model and
    /// sends the control stamped `k + 1`, applied in period `k + 1`. The first control (`k
    /// = 0`) is computed from `x_0` itself. The one-period prediction error acts as one
    /// more model error, which the decrease check already absorbs. In real time a control
    /// is then due at the start of its own period (plus `deadline_fraction` plant steps),
    /// one whole control period after the state it was computed from.
    OnePeriod,
}

impl ComputeDelay {
    /// Control periods between the state a control is computed from and its period.
    pub fn lead(self) -> u64 {
        match self {
            ComputeDelay::None => 0,
            ComputeDelay::OnePeriod => 1,
        }
    }

    /// The scenario-file spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            ComputeDelay::None => "none",
            ComputeDelay::OnePeriod => "one-period",
        }
    }
}

/// Box bounds in controller coordinates (`x`, `u`); infinite where unbounded.
#[derive(Debug, Clone, PartialEq)]
pub struct BoxBounds {
    /// Lower state bound.
    pub x_min: DVector<f64>,
    /// Upper state bound.
    pub x_max: DVector<f64>,
    /// Lower input bound.
    pub u_min: DVector<f64>,
    /// Upper input bound.
    pub u_max: DVector<f64>,
}

/// How far `v` lies outside `[lo, hi]` (max over components; 0 inside).
fn violation(v: &[f64], lo: &DVector<f64>, hi: &DVector<f64>) -> f64 {
    v.iter()
        .zip(lo.iter().zip(hi.iter()))
        .map(|(x, (l, h))| (l - x).max(x - h).max(0.0))
        .fold(0.0, f64::max)
}

impl BoxBounds {
    /// Largest amount by which `x` violates the state bounds (0 when inside).
    pub fn state_violation(&self, x: &[f64]) -> f64 {
        violation(x, &self.x_min, &self.x_max)
    }
    /// Largest amount by which `u` violates the input bounds (0 when inside).
    pub fn input_violation(&self, u: &[f64]) -> f64 {
        violation(u, &self.u_min, &self.u_max)
    }
}

/// Joint-space limits of a robot, absolute (radians or metres, rad/s, N·m).
///
/// Defaults come from the URDF; a scenario may only narrow them.
#[derive(Debug, Clone, PartialEq)]
pub struct JointLimits {
    /// Lower position limit per degree of freedom (`-inf` for continuous joints).
    pub q_min: DVector<f64>,
    /// Upper position limit.
    pub q_max: DVector<f64>,
    /// Velocity limit (symmetric).
    pub qd_max: DVector<f64>,
    /// Effort limit (symmetric), on the total torque `tau`.
    pub tau_max: DVector<f64>,
}

impl JointLimits {
    /// The limits in controller coordinates `x = (q - q*, qd)`, `u = tau - g(q*)`.
    ///
    /// `tau_gravity` is `g(q*)` (from the model's linearization). Returns `None`
    /// if the slices do not have one entry per degree of freedom.
    pub fn to_box(&self, q_target: &[f64], tau_gravity: &[f64]) -> Option<BoxBounds> {
        let dof = self.q_min.len();
        if q_target.len() != dof || tau_gravity.len() != dof {
            return None;
        }
        let x_min = DVector::from_iterator(
            2 * dof,
            self.q_min
                .iter()
                .zip(q_target)
                .map(|(l, t)| l - t)
                .chain(self.qd_max.iter().map(|v| -v)),
        );
        let x_max = DVector::from_iterator(
            2 * dof,
            self.q_max
                .iter()
                .zip(q_target)
                .map(|(h, t)| h - t)
                .chain(self.qd_max.iter().copied()),
        );
        let u_min = DVector::from_iterator(
            dof,
            self.tau_max.iter().zip(tau_gravity).map(|(e, g)| -e - g),
        );
        let u_max = DVector::from_iterator(
            dof,
            self.tau_max.iter().zip(tau_gravity).map(|(e, g)| e - g),
        );
        Some(BoxBounds {
            x_min,
            x_max,
            u_min,
            u_max,
        })
    }
}

/// The constraints of the controller.
#[derive(Debug, Clone, PartialEq)]
pub enum Constraints {
    /// Bounds already in controller coordinates (linear and paper models).
    Box(BoxBounds),
    /// Joint limits of a robot; convert with [`JointLimits::to_box`] once `g(q*)` is known.
    Joint(JointLimits),
}

/// The controller.
#[derive(Debug, Clone)]
pub struct ControllerSpec {
    /// Which algorithm.
    pub algorithm: Algorithm,
    /// Sample time, seconds (1 for the paper's discrete examples).
    pub dt: f64,
    /// Horizon `N` (>= 1; 1 for `lqr`, where it is unused).
    pub horizon: usize,
    /// Decrease factor `mu ∈ (0, 1]` (1 where the algorithm does not use it).
    pub mu: f64,
    /// State weight, `n x n`, symmetric positive definite.
    pub q: DMatrix<f64>,
    /// Input weight, `m x m`, symmetric positive definite.
    pub r: DMatrix<f64>,
    /// Constraints.
    pub constraints: Constraints,
    /// Terminal set and local law (`Origin`/`Zero` for classical algorithms and `lqr`).
    pub terminal: TerminalSpec,
    /// What to apply when no feasible plan exists.
    pub fallback: Fallback,
    /// Try the solver-free candidate plans (corrected shift, local-law rollout) before the
    /// solver when the shifted plan fails (`feasible_mpc::SuboptimalOptions::candidates`).
    /// Off by default: the paper's algorithms as written.
    pub candidates: bool,
    /// How the recompute is solved (`exact` by default).
    pub solve: SolveMode,
    /// Which solver runs the recompute (`riccati` by default).
    pub solver: RecomputeSolver,
    /// Time the recompute of one step may take, microseconds (`None`: no limit).
    pub budget_us: Option<f64>,
    /// Whether the controller computes one period ahead (`none` by default).
    pub compute_delay: ComputeDelay,
}

/// The plant implementations.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlantKind {
    /// rapier3d multibody simulation of the URDF robot.
    Rapier,
    /// The project's own rigid-body dynamics integrated with RK4.
    Analytic,
    /// `x+ = A x + B u + d` (the model's or the plant's own `A`, `B`).
    Linear,
    /// Example 2's process `x+ = x^2 + u^3 + p`.
    Example2,
    /// Example 2's mismatched process `x+ = x^3 + 0.5 u^3 + p`.
    Example2Mismatch,
}

impl PlantKind {
    /// The word used in scenario files and summaries (`plant` key).
    pub fn as_str(self) -> &'static str {
        match self {
            PlantKind::Rapier => "rapier",
            PlantKind::Analytic => "analytic",
            PlantKind::Linear => "linear",
            PlantKind::Example2 => "example2",
            PlantKind::Example2Mismatch => "example2-mismatch",
        }
    }
}

/// The plant.
#[derive(Debug, Clone)]
pub struct PlantSpec {
    /// Which implementation.
    pub kind: PlantKind,
    /// Integration step, seconds (equal to `dt` for difference-equation plants).
    pub step_s: f64,
    /// Plant steps per control period (`dt / step_s`, an integer >= 1).
    pub substeps: usize,
    /// Uniform scale of every link mass in the plant (model mismatch; 1 = nominal).
    pub mass_scale: f64,
    /// A mismatched linear plant `(A, B)`; `None` = the model's.
    pub linear: Option<(DMatrix<f64>, DMatrix<f64>)>,
    /// Radius `theta_M` of the ball the parameters `p(t)` stay in (required with schedules).
    pub theta_m: Option<f64>,
    /// Disturbance profiles `d(t)`, validated; CSV paths resolved to the scenario's folder.
    pub disturbance: Vec<DisturbanceSpec>,
    /// Parameter schedules `p(t)`, validated against `theta_m` over the run.
    pub schedule: Vec<ScheduleSpec>,
    /// Largest `||p(t) - p_N||` the schedules reach over the run (0 without schedules).
    pub peak_parameter_deviation: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn waypoints() -> ReferenceSpec {
        ReferenceSpec {
            declared: true,
            tolerance: DEFAULT_REFERENCE_TOLERANCE,
            outside_limits: OutsideLimits::Refuse,
            waypoints: vec![
                Waypoint {
                    q: vec![0.6, -0.6],
                    at_s: 1.0,
                },
                Waypoint {
                    q: vec![-0.6, 0.6],
                    at_s: 3.0,
                },
            ],
            trajectory: None,
        }
    }

    fn at(r: &ReferenceSpec, t: f64) -> [f64; 2] {
        let mut out = [f64::INFINITY; 2];
        r.target_at(t, &mut out);
        out
    }

    #[test]
    fn waypoints_hold_from_their_time_and_the_first_holds_before_it() {
        let r = waypoints();
        let (w0, w1) = ([0.6, -0.6], [-0.6, 0.6]);
        // Before the first at_s (1 s) the first waypoint is the target anyway.
        assert_eq!(at(&r, 0.0), w0);
        assert_eq!(at(&r, 1.0), w0);
        assert_eq!(at(&r, 2.99), w0);
        assert_eq!(at(&r, 3.0), w1);
        assert_eq!(at(&r, 100.0), w1);
        // 300 steps of 0.01 s summed in floating point give 2.99999999999998, 2e-14 short of
        // 3 s: within the slack, the switch happens at step 300.
        let t300 = (0..300).fold(0.0, |t, _| t + 0.01);
        assert!(t300 < 3.0);
        assert_eq!(at(&r, t300), w1);
        // A NaN time gets the first waypoint; nothing is written past `dof`.
        assert_eq!(at(&r, f64::NAN), w0);
        let mut short = [0.0; 1];
        r.target_at(5.0, &mut short);
        assert_eq!(short, [-0.6]);
        assert_eq!(r.active_waypoint(0.5), None);
        assert_eq!(r.active_waypoint(1.5), Some(0));
        assert_eq!(r.first_target(), Some(&[0.6, -0.6][..]));
    }

    #[test]
    fn a_trajectory_interpolates_linearly_and_holds_at_the_ends() {
        let r = ReferenceSpec {
            waypoints: Vec::new(),
            trajectory: Some(Trajectory {
                file: PathBuf::from("t.csv"),
                t: vec![0.5, 1.5, 3.5],
                q: vec![vec![0.0, 1.0], vec![1.0, -1.0], vec![2.0, -1.0]],
            }),
            ..waypoints()
        };
        // Held at the first row before 0.5 s and at the last after 3.5 s.
        assert_eq!(at(&r, 0.0), [0.0, 1.0]);
        assert_eq!(at(&r, f64::NAN), [0.0, 1.0]);
        assert_eq!(at(&r, 9.0), [2.0, -1.0]);
        // 1.0 s is halfway from 0.5 to 1.5: (0 + 0.5 * 1, 1 + 0.5 * (-2)) = (0.5, 0).
        assert_eq!(at(&r, 1.0), [0.5, 0.0]);
        // At a row, the row itself.
        assert_eq!(at(&r, 1.5), [1.0, -1.0]);
        // 2.0 s is a quarter of the way from 1.5 to 3.5: (1 + 0.25 * 1, -1) = (1.25, -1).
        assert_eq!(at(&r, 2.0), [1.25, -1.0]);
        assert_eq!(r.first_target(), Some(&[0.0, 1.0][..]));
        assert_eq!(r.active_waypoint(2.0), None);
    }

    #[test]
    fn a_fixed_target_is_one_waypoint_at_zero() {
        let r = ReferenceSpec::fixed(vec![0.1, 0.2]);
        assert!(!r.declared);
        assert_eq!(
            r.waypoints,
            vec![Waypoint {
                q: vec![0.1, 0.2],
                at_s: 0.0
            }]
        );
        assert_eq!(at(&r, 0.0), [0.1, 0.2]);
    }
}
