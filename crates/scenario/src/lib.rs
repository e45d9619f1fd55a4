//! # feasible-scenario: scenario files, their validation, and what a run must show
//!
//! A scenario is one closed-loop experiment of `feasible`: a model the controller
//! predicts with, the controller (the suboptimal MPC algorithms of Scokaert, Mayne
//! and Rawlings, *Suboptimal MPC — feasibility implies stability*, their optimal
//! baselines, or LQR), the plant it is run against with its disturbances `d(t)`
//! and parameter schedules `alpha(t)`, a duration, and an `[expect]` block saying
//! what the run must show (the terminal set `W` entered by some time, constraints
//! `x ∈ X`, `u ∈ U` kept, the decrease certificate
//! `phi(x_k, pi_k) <= phi(x_{k-1}, pi_{k-1}) - mu L(x_{k-1}, u_{k-1})` held, failures
//! detected and recovered from).
//!
//! Files are TOML, read into spanned serde structs that deny unknown fields
//! and then validated once into a [`Scenario`] ("parse, don't validate"):
//! dimensions agree with the model (for a URDF robot, with the robot itself,
//! loaded and locked during validation), weights are symmetric positive
//! definite, `N >= 1`, `mu ∈ (0, 1]`, `dt > 0`, the plant step divides `dt`,
//! the initial state satisfies the constraints unless the file says it starts
//! outside (the paper's Example 2), and referenced files exist. Every error
//! names the file, the line and column, the field and the fault
//! ([`ScenarioError`]); within one file all validation errors are reported.
//!
//! A robot follows a [`ReferenceSpec`]: the `[reference]` section's waypoints or
//! trajectory (a CSV file), or, without the section, `model.target_q` as one waypoint at
//! `t = 0`. [`ReferenceSpec::target_at`] gives the active target at any time, and the run
//! summary says when each waypoint was reached ([`WaypointOutcome`]).
//!
//! ```no_run
//! # fn main() -> Result<(), feasible_scenario::ScenarioError> {
//! let scenario = feasible_scenario::load("scenarios/paper/example1-dual-suboptimal.toml")?;
//! assert_eq!(scenario.model.state_dim(), 2);
//! # Ok(()) }
//! ```
//!
//! The schema, field by field, is documented in `scenarios/README.md`.

// Checks are written `!(a <= b)` on purpose: a NaN must fail them, and
// `a > b` would let it through.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod error;
mod expect;
mod locate;
pub mod nonfinite;

/// The most moving joints a run carries: the shared-memory messages between the roles are
/// fixed arrays of this many (`feasible_ipc::MAX_JOINTS`; the runner's tests check that the
/// two agree). Validation refuses a robot with more.
pub const MAX_JOINTS: usize = 16;
mod raw;
mod reference_csv;
mod robot;
mod spec;
mod validate;
mod values;

use std::path::{Path, PathBuf};

use serde::Serialize;

pub use error::{Location, ScenarioError};
pub use expect::{
    ExpectOutcome, Expectations, FinalState, ModeCounts, ModeLimits, RunSummary, SolveTimes,
    StepSample, SummaryBuilder, WaypointOutcome,
};
pub use spec::{
    Algorithm, BoxBounds, ComputeDelay, Constraints, ControllerSpec, DisturbanceSpec, JointLimits,
    LinearModel, LocalLaw, ModelSpec, OutsideLimits, PaperModelName, PaperModelSpec, PlantKind,
    PlantSpec, RealtimeSpec, RecomputeSolver, ReferenceSpec, SafeFallback, Scenario, SchedPolicy,
    ScheduleSpec, SolveMode, TerminalSpec, Trajectory, UrdfModel, Waypoint,
};
pub use spec::{
    DEFAULT_CONTROLLER_PRIORITY, DEFAULT_DEADLINE_FRACTION, DEFAULT_FALLBACK_DAMPING,
    DEFAULT_MAX_STALE_PERIODS, DEFAULT_PLANT_PRIORITY, DEFAULT_RECORDER_NICE,
    DEFAULT_REFERENCE_TOLERANCE, SchedulingSpec,
};
pub use values::CountRange;

use locate::{Locator, line_col};

/// Read, parse and validate a scenario file.
pub fn load(path: impl AsRef<Path>) -> Result<Scenario, ScenarioError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Read {
        file: path.to_path_buf(),
        source,
    })?;
    load_str(&text, path)
}

/// Parse and validate scenario text; `path` names it in errors and anchors
/// relative paths (URDF, CSV) at its folder.
pub fn load_str(text: &str, path: impl AsRef<Path>) -> Result<Scenario, ScenarioError> {
    let path = path.as_ref();
    let raw = parse(text, path)?;
    validate::validate(raw, path, text)
}

/// A short description of a valid scenario (what `feasible check` prints).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScenarioSummary {
    /// Scenario name.
    pub name: String,
    /// Model kind (`urdf`, `linear`, `paper`).
    pub model: String,
    /// The URDF's robot name, if any.
    pub robot: Option<String>,
    /// State dimension `n`.
    pub state_dim: usize,
    /// Input dimension `m`.
    pub input_dim: usize,
    /// Algorithm word.
    pub algorithm: String,
    /// Horizon `N`.
    pub horizon: usize,
    /// Sample time (s).
    pub dt: f64,
    /// Duration (s).
    pub duration_s: f64,
    /// Control steps.
    pub steps: usize,
    /// Plant kind word.
    pub plant: String,
    /// Number of declared disturbance profiles.
    pub disturbances: usize,
    /// Number of declared parameter schedules.
    pub schedules: usize,
    /// Whether the `[expect]` block declares anything.
    pub has_expectations: bool,
    /// The reference: `"target"` (one fixed `target_q`), `"waypoints"` or `"trajectory"`;
    /// `null` for non-robot models.
    pub reference: Option<String>,
    /// Waypoints of the reference (trajectory rows for a trajectory; 1 for a fixed target).
    pub reference_points: usize,
    /// Remarks on a valid file: reference points outside the admissible set that
    /// `outside_limits = "nearest"` accepted.
    pub notes: Vec<String>,
}

impl ScenarioSummary {
    /// Summarize a validated scenario.
    pub fn of(s: &Scenario) -> Self {
        Self {
            name: s.name.clone(),
            model: s.model.kind_name().to_owned(),
            robot: match &s.model {
                ModelSpec::Urdf(u) => Some(u.robot.name().to_owned()),
                _ => None,
            },
            state_dim: s.model.state_dim(),
            input_dim: s.model.input_dim(),
            algorithm: s.controller.algorithm.as_str().to_owned(),
            horizon: s.controller.horizon,
            dt: s.controller.dt,
            duration_s: s.duration_s,
            steps: s.steps,
            plant: s.plant.kind.as_str().to_owned(),
            disturbances: s.plant.disturbance.len(),
            schedules: s.plant.schedule.len(),
            has_expectations: !s.expect.is_empty(),
            reference: s.reference.as_ref().map(|r| {
                match (r.declared, &r.trajectory) {
                    (false, _) => "target",
                    (true, None) => "waypoints",
                    (true, Some(_)) => "trajectory",
                }
                .to_owned()
            }),
            reference_points: s.reference.as_ref().map_or(0, |r| match &r.trajectory {
                Some(t) => t.t.len(),
                None => r.waypoints.len(),
            }),
            notes: validate::nearest_notes(s),
        }
    }
}

/// Validate every file; one entry per path, in order, with every error found.
pub fn check(paths: &[PathBuf]) -> Vec<(PathBuf, Result<ScenarioSummary, ScenarioError>)> {
    paths
        .iter()
        .map(|p| (p.clone(), load(p).map(|s| ScenarioSummary::of(&s))))
        .collect()
}

/// TOML text -> the spanned raw schema, with errors located.
fn parse(text: &str, path: &Path) -> Result<raw::RawScenario, ScenarioError> {
    let locate = |span: Option<std::ops::Range<usize>>| -> (Location, usize) {
        let offset = span.map_or(0, |s| s.start);
        let (line, column) = line_col(text, offset);
        (
            Location {
                file: path.to_path_buf(),
                line,
                column,
            },
            offset,
        )
    };
    // Syntax first, so that syntax errors are told apart from schema errors.
    if let Err(e) = toml::de::DeTable::parse(text) {
        let (at, offset) = locate(e.span());
        let field = field_on_line(text, offset);
        return Err(ScenarioError::Syntax {
            at,
            field,
            message: e.message().trim().to_owned(),
        });
    }
    toml::from_str::<raw::RawScenario>(text).map_err(|e| {
        let (at, offset) = locate(e.span());
        let locator = Locator::new(text);
        // An error of the whole document (a missing top-level key) is at no key's path:
        // the first key's path would name the wrong field (`name.description`).
        let whole = e
            .span()
            .is_none_or(|s| s.start == 0 && s.end >= text.trim_end().len());
        let path_here = if whole {
            String::new()
        } else {
            locator.path_at(offset)
        };
        let mut err = classify(e.message().trim(), at, path_here);
        // Inside tagged tables (`[[plant.disturbance]]`) serde reports the table's
        // position; move an unknown key's error onto the key itself.
        if let ScenarioError::UnknownField { at, field, .. } = &mut err
            && let Some(span) = locator.span_of(field)
        {
            (at.line, at.column) = line_col(text, span.start);
        }
        err
    })
}

/// The key being defined on the line containing `offset` (best effort, for syntax errors).
fn field_on_line(text: &str, offset: usize) -> String {
    let (line, _) = line_col(text, offset);
    let Some(content) = text.lines().nth(line.saturating_sub(1)) else {
        return String::new();
    };
    let content = content.trim();
    if content.starts_with('[') {
        return content
            .trim_matches(|c| c == '[' || c == ']')
            .trim()
            .to_owned();
    }
    content
        .split_once('=')
        .map_or(String::new(), |(k, _)| k.trim().to_owned())
}

/// Text between the first pair of backticks.
fn backticked(message: &str) -> Option<&str> {
    let start = message.find('`')? + 1;
    let len = message.get(start..)?.find('`')?;
    message.get(start..start + len)
}

/// Map a serde/toml message to the matching variant.
fn classify(message: &str, at: Location, path_here: String) -> ScenarioError {
    let message = message.to_owned();
    if message.starts_with("unknown field") {
        let name = backticked(&message).unwrap_or("").to_owned();
        let field = if path_here.is_empty() {
            name
        } else if path_here.ends_with(&name) {
            path_here
        } else {
            format!("{path_here}.{name}")
        };
        return ScenarioError::UnknownField { at, field, message };
    }
    if message.starts_with("missing field") {
        let name = backticked(&message).unwrap_or("").to_owned();
        let field = if path_here.is_empty() {
            name
        } else {
            format!("{path_here}.{name}")
        };
        return ScenarioError::MissingField { at, field };
    }
    if message.starts_with("unknown variant") {
        return ScenarioError::UnknownVariant {
            at,
            field: path_here,
            message,
        };
    }
    if message.starts_with("invalid type") {
        return ScenarioError::WrongType {
            at,
            field: path_here,
            message,
        };
    }
    ScenarioError::BadValue {
        at,
        field: path_here,
        message,
    }
}
