//! `RawScenario` -> `Scenario`: every check, once, collecting every error.
//!
//! Each part of the file has its own module; they share [`Ctx`], which turns
//! spans into `file:line:col` and collects the errors so that one run of
//! `feasible check` reports all of them.

mod controller;
mod expect;
mod model;
mod plant;
mod realtime;
mod reference;

use controller::validate_controller;
use expect::validate_expect;
use model::validate_model;
use plant::validate_plant;
use realtime::validate_realtime;
pub(crate) use reference::nearest_notes;
use reference::{RefOut, check_reference_limits, validate_reference};

use std::ops::Range;
use std::path::{Path, PathBuf};

use feasible_vocab::{Fallback, TerminalKind};
use nalgebra::{DMatrix, DVector};
use toml::Spanned;

use crate::error::{Location, ScenarioError};
use crate::expect::{Expectations, ModeLimits};
use crate::locate::{Locator, line_col};
use crate::raw::{
    ModelKind, RawController, RawExpect, RawModeCounts, RawModel, RawPlant, RawReference,
    RawScenario, RawTerminal, RawTerminalKind,
};
use crate::robot::{RobotFault, RobotInfo, load_robot};
use crate::spec::{
    Algorithm, BoxBounds, ComputeDelay, Constraints, ControllerSpec, JointLimits, LinearModel,
    LocalLaw, MAX_BUDGET_US, ModelSpec, OutsideLimits, PaperModelSpec, PlantKind, PlantSpec,
    RecomputeSolver, ReferenceSpec, Scenario, SolveMode, TerminalSpec, UrdfModel,
};
use crate::values::{FlexVec, Weight};

type Span = Range<usize>;

/// Which error variant to build.
#[derive(Clone, Copy)]
enum Kind {
    Missing,
    Bad,
    Range,
    Dim,
    NotPd,
    Outside,
    Conflict,
    Robot,
    Perturbation,
}

/// Collects errors with positions.
struct Ctx<'a> {
    file: &'a Path,
    src: &'a str,
    locator: Locator<'a>,
    errors: Vec<ScenarioError>,
}

impl Ctx<'_> {
    fn at(&self, span: &Span) -> Location {
        let (line, column) = line_col(self.src, span.start);
        Location {
            file: self.file.to_path_buf(),
            line,
            column,
        }
    }

    fn err(&mut self, kind: Kind, span: &Span, field: &str, message: impl Into<String>) {
        let at = self.at(span);
        let field = field.to_owned();
        let message = message.into();
        let e = match kind {
            Kind::Missing => ScenarioError::MissingField { at, field },
            Kind::Bad => ScenarioError::BadValue { at, field, message },
            Kind::Range => ScenarioError::OutOfRange { at, field, message },
            Kind::Dim => ScenarioError::Dimension { at, field, message },
            Kind::NotPd => ScenarioError::NotPositiveDefinite { at, field, message },
            Kind::Outside => ScenarioError::OutsideConstraints { at, field, message },
            Kind::Conflict => ScenarioError::Inconsistent { at, field, message },
            Kind::Robot => ScenarioError::Robot { at, field, message },
            Kind::Perturbation => ScenarioError::Perturbation { at, field, message },
        };
        self.errors.push(e);
    }

    /// Like [`Ctx::err`], at the key `field` names when the document has it, else at `span`.
    fn err_at_key(&mut self, kind: Kind, span: &Span, field: &str, message: impl Into<String>) {
        let span = self.locator.span_of(field).unwrap_or_else(|| span.clone());
        self.err(kind, &span, field, message);
    }

    fn missing_file(&mut self, span: &Span, field: &str, path: PathBuf) {
        let at = self.at(span);
        self.errors.push(ScenarioError::MissingFile {
            at,
            field: field.to_owned(),
            path,
        });
    }

    /// A plant-spec error at `span`; its field is made absolute under `prefix`.
    fn spec_error(&mut self, span: &Span, prefix: &str, e: feasible_plant::SpecError) {
        let (field, message) = match e {
            feasible_plant::SpecError::Field { field, reason } => {
                let field = if field.starts_with("plant.") {
                    field
                } else {
                    format!("{prefix}.{field}")
                };
                (field, reason)
            }
            other => (prefix.to_owned(), other.to_string()),
        };
        self.err_at_key(Kind::Perturbation, span, &field, message);
    }

    /// A required optional field: report it missing at the table's span.
    fn require<'v, T>(
        &mut self,
        value: &'v Option<Spanned<T>>,
        table: &Span,
        field: &str,
    ) -> Option<&'v Spanned<T>> {
        if value.is_none() {
            self.err(Kind::Missing, table, field, "");
        }
        value.as_ref()
    }

    /// A field that this kind does not use.
    fn forbid<T>(&mut self, value: &Option<Spanned<T>>, field: &str, why: &str) {
        if let Some(v) = value {
            self.err(Kind::Conflict, &v.span(), field, format!("not used {why}"));
        }
    }

    /// A finite number > 0.
    fn positive(&mut self, v: &Spanned<f64>, field: &str) -> Option<f64> {
        self.finite_number(v, field, |x| x > 0.0, "> 0")
    }

    /// A finite number >= 0.
    fn nonneg(&mut self, v: &Spanned<f64>, field: &str) -> Option<f64> {
        self.finite_number(v, field, |x| x >= 0.0, ">= 0")
    }

    /// A finite number for which `holds`, else a range error saying it must be a finite
    /// number `bound` (`positive` and `nonneg` differ only in the bound).
    fn finite_number(
        &mut self,
        v: &Spanned<f64>,
        field: &str,
        holds: impl Fn(f64) -> bool,
        bound: &str,
    ) -> Option<f64> {
        let x = *v.get_ref();
        if x.is_finite() && holds(x) {
            Some(x)
        } else {
            self.err(
                Kind::Range,
                &v.span(),
                field,
                format!("must be a finite number {bound}, got {x}"),
            );
            None
        }
    }

    /// All components finite.
    fn finite(&mut self, values: &[f64], span: &Span, field: &str) -> bool {
        match values.iter().position(|x| !x.is_finite()) {
            None => true,
            Some(i) => {
                let x = values.get(i).copied().unwrap_or(f64::NAN);
                self.err(
                    Kind::Range,
                    span,
                    field,
                    format!("component {i} is {x}; values must be finite"),
                );
                false
            }
        }
    }

    /// A finite vector of exactly `n` components.
    fn vector(&mut self, v: &Spanned<Vec<f64>>, n: usize, field: &str) -> Option<Vec<f64>> {
        let values = v.get_ref();
        if values.len() != n {
            self.err(
                Kind::Dim,
                &v.span(),
                field,
                format!("expected {n} values, found {}", values.len()),
            );
            return None;
        }
        self.finite(values, &v.span(), field)
            .then(|| values.clone())
    }

    /// A finite, rectangular, non-empty matrix.
    fn matrix(&mut self, v: &Spanned<Vec<Vec<f64>>>, field: &str) -> Option<DMatrix<f64>> {
        let rows = v.get_ref();
        let span = v.span();
        let Some(first) = rows.first() else {
            self.err(Kind::Dim, &span, field, "the matrix is empty");
            return None;
        };
        let cols = first.len();
        if cols == 0 {
            self.err(Kind::Dim, &span, field, "row 0 is empty");
            return None;
        }
        if let Some((i, r)) = rows.iter().enumerate().find(|(_, r)| r.len() != cols) {
            self.err(
                Kind::Dim,
                &span,
                field,
                format!(
                    "row {i} has {} entries but row 0 has {cols}; rows must have equal length",
                    r.len()
                ),
            );
            return None;
        }
        self.finite_rows(rows, cols, &span, field)
    }

    /// The matrix of `rows`, each already checked to have `cols` entries, if every entry
    /// is finite (the shape checks and their messages differ between a general matrix and
    /// a square weight; the entries are checked alike).
    fn finite_rows(
        &mut self,
        rows: &[Vec<f64>],
        cols: usize,
        span: &Span,
        field: &str,
    ) -> Option<DMatrix<f64>> {
        let flat: Vec<f64> = rows.iter().flatten().copied().collect();
        self.finite(&flat, span, field)
            .then(|| DMatrix::from_row_slice(rows.len(), cols, &flat))
    }

    /// A symmetric positive definite `n x n` weight.
    fn weight(&mut self, w: &Spanned<Weight>, n: usize, field: &str) -> Option<DMatrix<f64>> {
        let span = w.span();
        match w.get_ref() {
            Weight::Scalar(x) => {
                if x.is_finite() && *x > 0.0 {
                    Some(DMatrix::identity(n, n) * *x)
                } else {
                    self.err(
                        Kind::NotPd,
                        &span,
                        field,
                        format!("the weight {x} times the identity must have a finite value > 0"),
                    );
                    None
                }
            }
            Weight::Diagonal(d) => {
                if d.len() != n {
                    self.err(
                        Kind::Dim,
                        &span,
                        field,
                        format!("expected a diagonal of {n} entries, found {}", d.len()),
                    );
                    return None;
                }
                if let Some((i, x)) = d
                    .iter()
                    .enumerate()
                    .find(|(_, x)| !(x.is_finite() && **x > 0.0))
                {
                    self.err(
                        Kind::NotPd,
                        &span,
                        field,
                        format!("diagonal entry {i} is {x}; every entry must be finite and > 0"),
                    );
                    return None;
                }
                Some(DMatrix::from_diagonal(&DVector::from_column_slice(d)))
            }
            Weight::Full(rows) => {
                if rows.len() != n || rows.iter().any(|r| r.len() != n) {
                    let shape: Vec<usize> = rows.iter().map(Vec::len).collect();
                    self.err(
                        Kind::Dim,
                        &span,
                        field,
                        format!(
                            "expected {n}x{n}, found {} rows of lengths {shape:?}",
                            rows.len()
                        ),
                    );
                    return None;
                }
                let m = self.finite_rows(rows, n, &span, field)?;
                let scale = m.amax().max(1.0);
                for i in 0..n {
                    for j in (i + 1)..n {
                        if (m[(i, j)] - m[(j, i)]).abs() > 1e-9 * scale {
                            self.err(
                                Kind::NotPd,
                                &span,
                                field,
                                format!(
                                    "not symmetric: entry ({i},{j}) = {} but ({j},{i}) = {}",
                                    m[(i, j)],
                                    m[(j, i)]
                                ),
                            );
                            return None;
                        }
                    }
                }
                if nalgebra::linalg::Cholesky::new(m.clone()).is_none() {
                    let min_eig = m.clone().symmetric_eigenvalues().min();
                    self.err(
                        Kind::NotPd,
                        &span,
                        field,
                        format!("smallest eigenvalue is {min_eig:.6}; it must be > 0"),
                    );
                    return None;
                }
                Some(m)
            }
        }
    }

    /// A bound broadcast to `n` components (NaN rejected, infinities allowed).
    fn bound(&mut self, v: &Spanned<FlexVec>, n: usize, field: &str) -> Option<Vec<f64>> {
        let Some(values) = v.get_ref().broadcast(n) else {
            self.err(
                Kind::Dim,
                &v.span(),
                field,
                format!(
                    "expected one number or {n} values, found {}",
                    v.get_ref().given_len()
                ),
            );
            return None;
        };
        if let Some(i) = values.iter().position(|x| x.is_nan()) {
            self.err(
                Kind::Range,
                &v.span(),
                field,
                format!("component {i} is NaN"),
            );
            return None;
        }
        Some(values)
    }

    /// A lower/upper bound pair; a lone upper bound `b` means `[-b, b]`, a lone lower `a` means `[a, -a]`.
    #[allow(clippy::too_many_arguments)]
    fn bound_pair(
        &mut self,
        lo: &Option<Spanned<FlexVec>>,
        hi: &Option<Spanned<FlexVec>>,
        n: usize,
        lo_field: &str,
        hi_field: &str,
    ) -> Option<(Vec<f64>, Vec<f64>)> {
        let lo_v = match lo {
            Some(v) => Some(self.bound(v, n, lo_field)?),
            None => None,
        };
        let hi_v = match hi {
            Some(v) => Some(self.bound(v, n, hi_field)?),
            None => None,
        };
        let (l, h) = match (lo_v, hi_v) {
            (Some(l), Some(h)) => (l, h),
            (None, Some(h)) => (h.iter().map(|x| -x).collect(), h),
            (Some(l), None) => (l.clone(), l.iter().map(|x| -x).collect()),
            (None, None) => (vec![f64::NEG_INFINITY; n], vec![f64::INFINITY; n]),
        };
        let span = hi
            .as_ref()
            .or(lo.as_ref())
            .map(Spanned::span)
            .unwrap_or(0..0);
        let field = if hi.is_some() { hi_field } else { lo_field };
        if let Some(i) = (0..n).find(|&i| !(l.get(i) < h.get(i))) {
            self.err(
                Kind::Range,
                &span,
                field,
                format!(
                    "component {i}: lower bound {} is not below upper bound {}",
                    l.get(i).copied().unwrap_or(f64::NAN),
                    h.get(i).copied().unwrap_or(f64::NAN)
                ),
            );
            return None;
        }
        Some((l, h))
    }
}

/// Validate a parsed scenario. `file` is the scenario's path (relative paths in it
/// are resolved against its folder), `src` its text (for positions).
pub(crate) fn validate(
    raw: RawScenario,
    file: &Path,
    src: &str,
) -> Result<Scenario, ScenarioError> {
    let mut cx = Ctx {
        file,
        src,
        locator: Locator::new(src),
        errors: Vec::new(),
    };
    let dir = file.parent().unwrap_or(Path::new("."));

    let name = raw.name.get_ref().clone();
    if name.is_empty()
        || !name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'))
    {
        cx.err(
            Kind::Bad,
            &raw.name.span(),
            "name",
            format!(
                "{name:?}: a name must be non-empty and use only letters, digits, '-', '_' and '.' (it names recording files)"
            ),
        );
    }
    let duration_s = cx.positive(&raw.duration_s, "duration_s");

    let mut model = validate_model(&mut cx, &raw.model, raw.reference.as_ref(), dir, duration_s);
    if let (Some(r), Some(m)) = (&raw.reference, &model)
        && !matches!(m.spec, ModelSpec::Urdf(_))
    {
        cx.err_at_key(
            Kind::Conflict,
            &r.span(),
            "reference",
            format!(
                "a [reference] gives joint positions to follow: it needs a robot model \
                 (kind = \"urdf\"), not kind = \"{}\"",
                m.spec.kind_name()
            ),
        );
    }
    let controller = model
        .as_ref()
        .and_then(|m| validate_controller(&mut cx, &raw.controller, m));
    if let (
        Some(m),
        Some(ControllerSpec {
            constraints: Constraints::Joint(limits),
            ..
        }),
    ) = (model.as_mut(), controller.as_ref())
    {
        check_reference_limits(&mut cx, raw.reference.as_ref(), m, limits);
    }
    // What `[expect] waypoints_reached_within_s` can be about: `None` when the model or
    // its reference could not be read (their errors are reported already).
    let waypoints = model.as_ref().and_then(|m| match (&m.spec, &m.reference) {
        (ModelSpec::Urdf(_), None) => None,
        (ModelSpec::Urdf(_), Some(r)) if r.spec.trajectory.is_some() => Some(Err(
            "the [reference] is a trajectory, which has no waypoints",
        )),
        (ModelSpec::Urdf(_), Some(_)) => Some(Ok(())),
        _ => Some(Err("only robot models (kind = \"urdf\") have waypoints")),
    });
    let plant = model.as_ref().and_then(|m| {
        let dt = controller.as_ref().map(|c| c.dt);
        validate_plant(&mut cx, &raw.plant, m, dt, duration_s, dir)
    });
    let expect = validate_expect(&mut cx, &raw.expect, duration_s, waypoints);
    let realtime = model
        .as_ref()
        .and_then(|m| validate_realtime(&mut cx, raw.realtime.as_ref(), m));

    let mut steps = 0;
    if let (Some(d), Some(c)) = (duration_s, controller.as_ref()) {
        let ratio = d / c.dt;
        if ratio > 1e7 {
            cx.err(
                Kind::Range,
                &raw.duration_s.span(),
                "duration_s",
                format!(
                    "{d} s at dt = {} s is {ratio:.0} steps; at most 1e7 are allowed",
                    c.dt
                ),
            );
        } else if ratio < 1.0 - 1e-9 {
            cx.err(
                Kind::Range,
                &raw.duration_s.span(),
                "duration_s",
                format!("{d} s is shorter than one control period dt = {} s", c.dt),
            );
        } else {
            steps = (ratio - 1e-9).ceil().max(1.0) as usize;
        }
    }

    if let Some(e) = ScenarioError::from_list(file, cx.errors) {
        return Err(e);
    }
    match (model, controller, plant, expect, duration_s, realtime) {
        (Some(m), Some(c), Some(p), Some(e), Some(d), Some(rt)) => Ok(Scenario {
            path: file.to_path_buf(),
            name,
            description: raw.description,
            duration_s: d,
            steps,
            starts_outside_constraints: m.starts_outside,
            model: m.spec,
            controller: c,
            plant: p,
            expect: e,
            realtime: rt,
            reference: m.reference.map(|r| r.spec),
        }),
        // Every `None` above pushed an error, so this is unreachable in practice;
        // report it rather than panic.
        _ => Err(ScenarioError::BadValue {
            at: Location {
                file: file.to_path_buf(),
                line: 1,
                column: 1,
            },
            field: String::new(),
            message: "validation failed without a specific error (please report)".into(),
        }),
    }
}

/// The model with what validation learned about it.
pub(super) struct ModelOut {
    pub spec: ModelSpec,
    pub starts_outside: bool,
    /// The robot's limits and names, when it was loaded.
    pub robot: Option<RobotInfo>,
    /// Span of `x0` / `initial_q` for "outside the constraints" errors.
    pub x0_span: Span,
    pub x0_field: &'static str,
    /// Span of `target_q` (robots), or of the reference's first point when the target
    /// comes from `[reference]`.
    pub target_span: Option<Span>,
    /// The field `target_span` is the span of (`model.target_q`, `reference.waypoints[0].q`,
    /// `reference.file`).
    pub target_field: String,
    /// The target is the reference's first point (no `model.target_q` in the file); the
    /// reference's own checks then cover it.
    pub target_derived: bool,
    /// The robot's reference (`None` for other models, or after an error in it).
    pub reference: Option<RefOut>,
    pub starts_outside_span: Option<Span>,
}
