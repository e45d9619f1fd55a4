//! The scenario file as written: serde structs with spans, before validation.
//!
//! Tagged choices (`[model] kind = ...`, `[controller.terminal] kind = ...`) are
//! flat structs with a `kind` enum and optional fields rather than serde-tagged
//! enums: serde buffers tagged enums and loses toml's spans, and a flat struct
//! lets validation say "`A` is not used by `kind = \"urdf\"`" at the right line.

use feasible_plant::spec::{DisturbanceSpec, ScheduleSpec};
use feasible_vocab::Fallback;
use serde::Deserialize;
use toml::Spanned;

use crate::spec::{
    Algorithm, ComputeDelay, LocalLaw, OutsideLimits, PaperModelName, PlantKind, RecomputeSolver,
    SafeFallback, SchedPolicy, SolveMode,
};
use crate::values::{CountRange, FlexVec, Weight};

/// The top level.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawScenario {
    pub name: Spanned<String>,
    pub description: String,
    pub duration_s: Spanned<f64>,
    pub model: Spanned<RawModel>,
    pub controller: Spanned<RawController>,
    pub plant: Spanned<RawPlant>,
    pub expect: Spanned<RawExpect>,
    /// `[realtime]` (optional: used by `sim-loop --realtime`).
    pub realtime: Option<Spanned<RawRealtime>>,
    /// `[reference]` (optional, robots only: waypoints or a trajectory to follow).
    pub reference: Option<Spanned<RawReference>>,
}

/// What `[reference] kind` declares.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub(crate) enum ReferenceKind {
    Waypoints,
    Trajectory,
}

/// `[reference]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawReference {
    pub tolerance: Option<Spanned<f64>>,
    pub kind: Option<Spanned<ReferenceKind>>,
    pub outside_limits: Option<Spanned<OutsideLimits>>,
    // kind = "trajectory"
    pub file: Option<Spanned<String>>,
    // kind = "waypoints"
    pub waypoints: Option<Spanned<Vec<Spanned<RawWaypoint>>>>,
}

/// `[[reference.waypoints]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawWaypoint {
    pub q: Spanned<Vec<f64>>,
    pub at_s: Spanned<f64>,
}

/// `[realtime]`: the plant's deadline and fallback policy in real-time mode.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawRealtime {
    pub max_stale_periods: Option<Spanned<i64>>,
    pub fallback: Option<Spanned<SafeFallback>>,
    pub damping: Option<Spanned<FlexVec>>,
    pub deadline_fraction: Option<Spanned<f64>>,
    pub scheduling: Option<Spanned<SchedPolicy>>,
    pub plant_core: Option<Spanned<i64>>,
    pub controller_core: Option<Spanned<i64>>,
    pub recorder_core: Option<Spanned<i64>>,
    pub plant_priority: Option<Spanned<i64>>,
    pub controller_priority: Option<Spanned<i64>>,
    pub recorder_nice: Option<Spanned<i64>>,
}

/// Which kind of model `[model]` declares.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub(crate) enum ModelKind {
    Urdf,
    Linear,
    Paper,
}

/// `[model]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawModel {
    pub kind: Spanned<ModelKind>,
    // kind = "urdf"
    pub urdf: Option<Spanned<String>>,
    pub target_q: Option<Spanned<Vec<f64>>>,
    pub initial_q: Option<Spanned<Vec<f64>>>,
    pub initial_qd: Option<Spanned<Vec<f64>>>,
    pub lock: Option<Spanned<toml::Table>>,
    // kind = "linear"
    #[serde(rename = "A")]
    pub a: Option<Spanned<Vec<Vec<f64>>>>,
    #[serde(rename = "B")]
    pub b: Option<Spanned<Vec<Vec<f64>>>>,
    // kind = "linear" | "paper"
    pub x0: Option<Spanned<FlexVec>>,
    // kind = "paper"
    pub name: Option<Spanned<PaperModelName>>,
    pub starts_outside_constraints: Option<Spanned<bool>>,
}

/// `[controller]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawController {
    pub algorithm: Spanned<Algorithm>,
    pub dt: Spanned<f64>,
    pub horizon: Option<Spanned<i64>>,
    pub mu: Option<Spanned<f64>>,
    #[serde(rename = "Q")]
    pub q: Spanned<Weight>,
    #[serde(rename = "R")]
    pub r: Spanned<Weight>,
    // linear and paper models: bounds in controller coordinates
    pub u_min: Option<Spanned<FlexVec>>,
    pub u_max: Option<Spanned<FlexVec>>,
    pub x_min: Option<Spanned<FlexVec>>,
    pub x_max: Option<Spanned<FlexVec>>,
    // URDF models: joint limits, absolute, narrowing the URDF's
    pub q_min: Option<Spanned<FlexVec>>,
    pub q_max: Option<Spanned<FlexVec>>,
    pub qd_max: Option<Spanned<FlexVec>>,
    pub tau_max: Option<Spanned<FlexVec>>,
    pub terminal: Option<Spanned<RawTerminal>>,
    pub fallback: Option<Spanned<Fallback>>,
    pub candidates: Option<Spanned<bool>>,
    pub solve: Option<Spanned<SolveMode>>,
    pub solver: Option<Spanned<RecomputeSolver>>,
    pub budget_us: Option<Spanned<f64>>,
    pub compute_delay: Option<Spanned<ComputeDelay>>,
}

/// Which terminal set `[controller.terminal]` declares.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub(crate) enum RawTerminalKind {
    Ellipsoid,
    OutputAdmissible,
    Box,
    Origin,
}

/// `[controller.terminal]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawTerminal {
    pub kind: Spanned<RawTerminalKind>,
    pub half_widths: Option<Spanned<FlexVec>>,
    pub local_law: Option<Spanned<LocalLaw>>,
}

/// `[plant]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawPlant {
    pub kind: Spanned<PlantKind>,
    pub step_s: Option<Spanned<f64>>,
    pub mass_scale: Option<Spanned<f64>>,
    #[serde(rename = "A")]
    pub a: Option<Spanned<Vec<Vec<f64>>>>,
    #[serde(rename = "B")]
    pub b: Option<Spanned<Vec<Vec<f64>>>>,
    pub theta_m: Option<Spanned<f64>>,
    #[serde(default)]
    pub disturbance: Vec<Spanned<DisturbanceSpec>>,
    #[serde(default)]
    pub schedule: Vec<Spanned<ScheduleSpec>>,
}

/// Per-mode counts as written (`min_counts = { local = 1, warm-start = 3 }`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawModeCounts {
    pub local: Option<Spanned<i64>>,
    #[serde(rename = "warm-start")]
    pub warm_start: Option<Spanned<i64>>,
    pub recomputed: Option<Spanned<i64>>,
    pub restarted: Option<Spanned<i64>>,
    pub failed: Option<Spanned<i64>>,
}

/// `[expect]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawExpect {
    pub enters_terminal_set_within_s: Option<Spanned<f64>>,
    pub max_state_violation: Option<Spanned<f64>>,
    pub max_input_violation: Option<Spanned<f64>>,
    pub final_state_norm_below: Option<Spanned<f64>>,
    pub failures: Option<Spanned<CountRange>>,
    pub fails_at_s: Option<Spanned<Vec<f64>>>,
    pub recovers_within_s: Option<Spanned<f64>>,
    pub min_counts: Option<Spanned<RawModeCounts>>,
    pub max_counts: Option<Spanned<RawModeCounts>>,
    pub certificate_violations: Option<Spanned<i64>>,
    pub stays_in_terminal_set_after_entry: Option<Spanned<bool>>,
    pub max_certificate_loss_fraction_after_entry: Option<Spanned<f64>>,
    pub waypoints_reached_within_s: Option<Spanned<f64>>,
}
