//! # feasible-scenario: scenario files, their validation, and what a run must show
//!
//! A scenario is one closed-loop experiment of `feasible`: a model the controller
//! predicts with, the controller (the suboptimal MPC algorithms of Scokaert, Mayne
//! and Rawlings, *Suboptimal MPC — feasibility implies stability*, their optimal
//! baselines, or LQR), the plant it is run against with its disturbances `d(t)`
//! and parameter schedules `p(t)`, a duration, and an `[expect]` block saying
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
mod read;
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
    let at = |offset: usize| {
        let (line, column) = line_col(text, offset);
        Location {
            file: path.to_path_buf(),
            line,
            column,
        }
    };
    // Syntax first, so that syntax errors are told apart from schema errors.
    let document = match toml::de::DeTable::parse(text) {
        Ok(document) => document,
        Err(e) => {
            let offset = e.span().map_or(0, |s| s.start);
            return Err(ScenarioError::Syntax {
                at: at(offset),
                field: field_on_line(text, offset),
                message: e.message().trim().to_owned(),
            });
        }
    };
    let e = match serde_path_to_error::deserialize(read::Node::root(document)) {
        Ok(raw) => return Ok(raw),
        Err(e) => e,
    };
    let here = read::dotted(e.path());
    let read::Fault { kind, message } = e.into_inner();
    let locator = Locator::new(text);
    // Where a field is written: its key, or its value; for a field the file lacks (or
    // one inside a table serde buffered, as for `kind`-tagged tables), the nearest
    // enclosing entry that is written; the top of the file for the document itself.
    let place = |field: &str, key: bool| {
        let mut field = field;
        loop {
            let span = if key {
                locator.span_of(field)
            } else {
                locator.value_span_of(field)
            };
            if let Some(span) = span {
                return at(span.start);
            }
            match field.rfind(['.', '[']) {
                Some(i) => field = field.get(..i).unwrap_or(""),
                None => return at(0),
            }
        }
    };
    let join = |name: &str| {
        if here.is_empty() {
            name.to_owned()
        } else {
            format!("{here}.{name}")
        }
    };
    Err(match kind {
        read::FaultKind::UnknownField(name) => {
            // serde's path ends at the refused key when serde read it as a key of the
            // table; inside a buffered (`kind`-tagged) table it ends at the table. A
            // key that is not written as such (a datetime's private key) is at its value.
            let below = join(&name);
            let (field, on_key) = if locator.span_of(&below).is_some() {
                (below, true)
            } else {
                let on_key = here.rsplit('.').next() == Some(name.as_str());
                (here, on_key)
            };
            ScenarioError::UnknownField {
                at: place(&field, on_key),
                field,
                message,
            }
        }
        // Reported at the table that lacks the key (its header, or `{`).
        read::FaultKind::MissingField(name) => ScenarioError::MissingField {
            at: place(&here, false),
            field: join(&name),
        },
        // A variant written as a table (`kind = { name = ... }`) is its one key.
        read::FaultKind::UnknownVariant => match locator.sole_key(&here) {
            Some(key) => {
                let field = join(&key);
                ScenarioError::UnknownVariant {
                    at: place(&field, true),
                    field,
                    message,
                }
            }
            None => ScenarioError::UnknownVariant {
                at: place(&here, false),
                field: here,
                message,
            },
        },
        read::FaultKind::WrongType => ScenarioError::WrongType {
            at: place(&here, false),
            field: here,
            message,
        },
        read::FaultKind::BadValue => ScenarioError::BadValue {
            at: place(&here, false),
            field: here,
            message,
        },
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
