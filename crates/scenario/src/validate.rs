//! `RawScenario` -> `Scenario`: every check, once, collecting every error.

use std::ops::Range;
use std::path::{Path, PathBuf};

use nalgebra::{DMatrix, DVector};
use toml::Spanned;

use crate::error::{Location, ScenarioError};
use crate::expect::{Expectations, ModeLimits};
use crate::locate::line_col;
use crate::raw::{
    ModelKind, RawController, RawExpect, RawModeCounts, RawModel, RawPlant, RawScenario,
    RawTerminal, TerminalKind,
};
use crate::robot::{RobotFault, RobotInfo, load_robot};
use crate::spec::{
    Algorithm, BoxBounds, Constraints, ControllerSpec, Fallback, JointLimits, LinearModel,
    LocalLaw, ModelSpec, PaperModelSpec, PlantKind, PlantSpec, Scenario, TerminalSet,
    TerminalSpec, UrdfModel,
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
}

/// Collects errors with positions.
struct Ctx<'a> {
    file: &'a Path,
    src: &'a str,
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
        };
        self.errors.push(e);
    }

    fn missing_file(&mut self, span: &Span, field: &str, path: PathBuf) {
        let at = self.at(span);
        self.errors.push(ScenarioError::MissingFile {
            at,
            field: field.to_owned(),
            path,
        });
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
        let x = *v.get_ref();
        if x.is_finite() && x > 0.0 {
            Some(x)
        } else {
            self.err(
                Kind::Range,
                &v.span(),
                field,
                format!("must be a finite number > 0, got {x}"),
            );
            None
        }
    }

    /// A finite number >= 0.
    fn nonneg(&mut self, v: &Spanned<f64>, field: &str) -> Option<f64> {
        let x = *v.get_ref();
        if x.is_finite() && x >= 0.0 {
            Some(x)
        } else {
            self.err(
                Kind::Range,
                &v.span(),
                field,
                format!("must be a finite number >= 0, got {x}"),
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
        self.finite(values, &v.span(), field).then(|| values.clone())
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
        let flat: Vec<f64> = rows.iter().flatten().copied().collect();
        if !self.finite(&flat, &span, field) {
            return None;
        }
        Some(DMatrix::from_row_slice(rows.len(), cols, &flat))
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
                if let Some((i, x)) = d.iter().enumerate().find(|(_, x)| !(x.is_finite() && **x > 0.0)) {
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
                        format!("expected {n}x{n}, found {} rows of lengths {shape:?}", rows.len()),
                    );
                    return None;
                }
                let flat: Vec<f64> = rows.iter().flatten().copied().collect();
                if !self.finite(&flat, &span, field) {
                    return None;
                }
                let m = DMatrix::from_row_slice(n, n, &flat);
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
            self.err(Kind::Range, &v.span(), field, format!("component {i} is NaN"));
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
pub(crate) fn validate(raw: RawScenario, file: &Path, src: &str) -> Result<Scenario, ScenarioError> {
    let mut cx = Ctx {
        file,
        src,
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

    let model = validate_model(&mut cx, &raw.model, dir);
    let controller = model
        .as_ref()
        .and_then(|m| validate_controller(&mut cx, &raw.controller, m));
    let plant = model.as_ref().and_then(|m| {
        let dt = controller.as_ref().map(|c| c.dt);
        validate_plant(&mut cx, &raw.plant, m, dt)
    });
    let expect = validate_expect(&mut cx, &raw.expect, duration_s);

    let mut steps = 0;
    if let (Some(d), Some(c)) = (duration_s, controller.as_ref()) {
        let ratio = d / c.dt;
        if ratio > 1e7 {
            cx.err(
                Kind::Range,
                &raw.duration_s.span(),
                "duration_s",
                format!("{d} s at dt = {} s is {ratio:.0} steps; at most 1e7 are allowed", c.dt),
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
    match (model, controller, plant, expect, duration_s) {
        (Some(m), Some(c), Some(p), Some(e), Some(d)) => Ok(Scenario {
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
struct ModelOut {
    spec: ModelSpec,
    starts_outside: bool,
    /// The robot's limits and names, when it was loaded.
    robot: Option<RobotInfo>,
    /// Span of `x0` / `initial_q` for "outside the constraints" errors.
    x0_span: Span,
    x0_field: &'static str,
    /// Span of `target_q` (robots).
    target_span: Option<Span>,
    starts_outside_span: Option<Span>,
}

fn validate_model(cx: &mut Ctx<'_>, raw: &Spanned<RawModel>, dir: &Path) -> Option<ModelOut> {
    let table = raw.span();
    let m = raw.get_ref();
    let starts_outside = m
        .starts_outside_constraints
        .as_ref()
        .is_some_and(|s| *s.get_ref());
    let starts_outside_span = m.starts_outside_constraints.as_ref().map(Spanned::span);
    match m.kind.get_ref() {
        ModelKind::Urdf => {
            let why = "by kind = \"urdf\"";
            cx.forbid(&m.a, "model.A", why);
            cx.forbid(&m.b, "model.B", why);
            cx.forbid(&m.x0, "model.x0", why);
            cx.forbid(&m.name, "model.name", why);
            let urdf = cx.require(&m.urdf, &table, "model.urdf");
            let target = cx.require(&m.target_q, &table, "model.target_q");
            let initial = cx.require(&m.initial_q, &table, "model.initial_q");
            let (urdf, target, initial) = (urdf?, target?, initial?);

            let path = dir.join(urdf.get_ref());
            let mut file_ok = true;
            if !path.is_file() {
                cx.missing_file(&urdf.span(), "model.urdf", path.clone());
                file_ok = false;
            }
            let mut lock = Vec::new();
            if let Some(l) = &m.lock {
                for (joint, value) in l.get_ref() {
                    match value.as_float().or(value.as_integer().map(|i| i as f64)) {
                        Some(x) if x.is_finite() => lock.push((joint.clone(), x)),
                        _ => cx.err(
                            Kind::Bad,
                            &l.span(),
                            &format!("model.lock.{joint}"),
                            format!("a locked joint's position must be a finite number, got {value}"),
                        ),
                    }
                }
            }
            if !file_ok {
                return None;
            }
            let info = match load_robot(&path, &lock) {
                Ok(r) => r,
                Err(RobotFault::Urdf(message)) => {
                    cx.err(Kind::Robot, &urdf.span(), "model.urdf", message);
                    return None;
                }
                Err(RobotFault::Lock(message)) => {
                    let span = m.lock.as_ref().map_or(urdf.span(), Spanned::span);
                    cx.err(Kind::Robot, &span, "model.lock", message);
                    return None;
                }
            };
            let dof = info.dof();
            if dof == 0 {
                cx.err(
                    Kind::Robot,
                    &urdf.span(),
                    "model.urdf",
                    "the robot has no moving joints left to control",
                );
                return None;
            }
            let names = info.robot.joint_names().join(", ");
            let check = |cx: &mut Ctx<'_>, v: &Spanned<Vec<f64>>, field: &str| {
                if v.get_ref().len() != dof {
                    cx.err(
                        Kind::Dim,
                        &v.span(),
                        field,
                        format!(
                            "expected {dof} values, one per joint after locking ({names}), found {}",
                            v.get_ref().len()
                        ),
                    );
                    None
                } else {
                    cx.vector(v, dof, field)
                }
            };
            let target_q = check(cx, target, "model.target_q");
            let initial_q = check(cx, initial, "model.initial_q");
            let initial_qd = match &m.initial_qd {
                Some(v) => check(cx, v, "model.initial_qd"),
                None => Some(vec![0.0; dof]),
            };
            let spec = ModelSpec::Urdf(UrdfModel {
                urdf: path,
                lock,
                target_q: target_q?,
                initial_q: initial_q?,
                initial_qd: initial_qd?,
                robot: info.robot.clone(),
            });
            Some(ModelOut {
                spec,
                starts_outside,
                robot: Some(info),
                x0_span: initial.span(),
                x0_field: "model.initial_q",
                target_span: Some(target.span()),
                starts_outside_span,
            })
        }
        ModelKind::Linear => {
            let why = "by kind = \"linear\"";
            forbid_urdf_fields(cx, m, why);
            cx.forbid(&m.name, "model.name", why);
            let a = cx.require(&m.a, &table, "model.A");
            let b = cx.require(&m.b, &table, "model.B");
            let x0 = cx.require(&m.x0, &table, "model.x0");
            let (a_raw, b_raw, x0_raw) = (a?, b?, x0?);
            let a = cx.matrix(a_raw, "model.A");
            let b = cx.matrix(b_raw, "model.B");
            let (a, b) = (a?, b?);
            let n = a.nrows();
            if a.ncols() != n {
                cx.err(
                    Kind::Dim,
                    &a_raw.span(),
                    "model.A",
                    format!("A must be square, found {}x{}", a.nrows(), a.ncols()),
                );
                return None;
            }
            if b.nrows() != n {
                cx.err(
                    Kind::Dim,
                    &b_raw.span(),
                    "model.B",
                    format!(
                        "B must have n = {n} rows (A is {n}x{n}), found {}x{}",
                        b.nrows(),
                        b.ncols()
                    ),
                );
                return None;
            }
            let x0 = flex_state(cx, x0_raw, n, "model.x0")?;
            Some(ModelOut {
                spec: ModelSpec::Linear(LinearModel { a, b, x0 }),
                starts_outside,
                robot: None,
                x0_span: x0_raw.span(),
                x0_field: "model.x0",
                target_span: None,
                starts_outside_span,
            })
        }
        ModelKind::Paper => {
            let why = "by kind = \"paper\"";
            forbid_urdf_fields(cx, m, why);
            cx.forbid(&m.a, "model.A", why);
            cx.forbid(&m.b, "model.B", why);
            let name = cx.require(&m.name, &table, "model.name");
            let x0 = cx.require(&m.x0, &table, "model.x0");
            let (name, x0_raw) = (name?, x0?);
            let n = name.get_ref().dims().0;
            let x0 = flex_state(cx, x0_raw, n, "model.x0")?;
            Some(ModelOut {
                spec: ModelSpec::Paper(PaperModelSpec {
                    name: *name.get_ref(),
                    x0,
                }),
                starts_outside,
                robot: None,
                x0_span: x0_raw.span(),
                x0_field: "model.x0",
                target_span: None,
                starts_outside_span,
            })
        }
    }
}

fn forbid_urdf_fields(cx: &mut Ctx<'_>, m: &RawModel, why: &str) {
    cx.forbid(&m.urdf, "model.urdf", why);
    cx.forbid(&m.target_q, "model.target_q", why);
    cx.forbid(&m.initial_q, "model.initial_q", why);
    cx.forbid(&m.initial_qd, "model.initial_qd", why);
    cx.forbid(&m.lock, "model.lock", why);
}

/// An initial state of `n` finite components (a number is a 1-vector).
fn flex_state(cx: &mut Ctx<'_>, v: &Spanned<FlexVec>, n: usize, field: &str) -> Option<DVector<f64>> {
    let values = v.get_ref().to_vec();
    if values.len() != n {
        cx.err(
            Kind::Dim,
            &v.span(),
            field,
            format!("expected {n} values (the model's state dimension), found {}", values.len()),
        );
        return None;
    }
    cx.finite(&values, &v.span(), field)
        .then(|| DVector::from_vec(values))
}

fn validate_controller(
    cx: &mut Ctx<'_>,
    raw: &Spanned<RawController>,
    model: &ModelOut,
) -> Option<ControllerSpec> {
    let table = raw.span();
    let c = raw.get_ref();
    let algorithm = *c.algorithm.get_ref();
    let n = model.spec.state_dim();
    let m = model.spec.input_dim();

    let dt = cx.positive(&c.dt, "controller.dt");
    let horizon = match (&c.horizon, algorithm) {
        (None, Algorithm::Lqr) => Some(1),
        (None, _) => {
            cx.err(Kind::Missing, &table, "controller.horizon", "");
            None
        }
        (Some(h), _) => {
            let v = *h.get_ref();
            if (1..=100_000).contains(&v) {
                usize::try_from(v).ok()
            } else {
                cx.err(
                    Kind::Range,
                    &h.span(),
                    "controller.horizon",
                    format!("the horizon N must be an integer in [1, 100000], got {v}"),
                );
                None
            }
        }
    };
    let mu = match &c.mu {
        Some(mu) => {
            let v = *mu.get_ref();
            if v > 0.0 && v <= 1.0 {
                Some(v)
            } else {
                cx.err(
                    Kind::Range,
                    &mu.span(),
                    "controller.mu",
                    format!("mu must lie in (0, 1], got {v}"),
                );
                None
            }
        }
        None if algorithm.is_suboptimal() => {
            cx.err(Kind::Missing, &table, "controller.mu", "");
            None
        }
        None => Some(1.0),
    };
    let q = cx.weight(&c.q, n, "controller.Q");
    let r = cx.weight(&c.r, m, "controller.R");

    let constraints = match &model.spec {
        ModelSpec::Urdf(u) => {
            let why = "by URDF models (use q_min, q_max, qd_max, tau_max)";
            cx.forbid(&c.x_min, "controller.x_min", why);
            cx.forbid(&c.x_max, "controller.x_max", why);
            cx.forbid(&c.u_min, "controller.u_min", why);
            cx.forbid(&c.u_max, "controller.u_max", why);
            joint_limits(cx, c, u, model)
        }
        _ => {
            let why = "by linear and paper models (use x_min, x_max, u_min, u_max)";
            cx.forbid(&c.q_min, "controller.q_min", why);
            cx.forbid(&c.q_max, "controller.q_max", why);
            cx.forbid(&c.qd_max, "controller.qd_max", why);
            cx.forbid(&c.tau_max, "controller.tau_max", why);
            let x = cx.bound_pair(&c.x_min, &c.x_max, n, "controller.x_min", "controller.x_max");
            let u = cx.bound_pair(&c.u_min, &c.u_max, m, "controller.u_min", "controller.u_max");
            let ((x_min, x_max), (u_min, u_max)) = (x?, u?);
            let b = BoxBounds {
                x_min: DVector::from_vec(x_min),
                x_max: DVector::from_vec(x_max),
                u_min: DVector::from_vec(u_min),
                u_max: DVector::from_vec(u_max),
            };
            check_initial_box(cx, model, &b);
            Some(Constraints::Box(b))
        }
    };

    let terminal = validate_terminal(cx, c, algorithm, model, constraints.as_ref());
    let fallback = c
        .fallback
        .as_ref()
        .map_or(Fallback::default(), |f| *f.get_ref());

    Some(ControllerSpec {
        algorithm,
        dt: dt?,
        horizon: horizon?,
        mu: mu?,
        q: q?,
        r: r?,
        constraints: constraints?,
        terminal: terminal?,
        fallback,
    })
}

/// The initial state of a linear/paper model inside the box, unless declared outside.
fn check_initial_box(cx: &mut Ctx<'_>, model: &ModelOut, b: &BoxBounds) {
    let x0 = model.spec.initial_state();
    let outside = (0..x0.len()).find(|&i| !(b.x_min[i] <= x0[i] && x0[i] <= b.x_max[i]));
    match (outside, model.starts_outside) {
        (Some(i), false) => cx.err(
            Kind::Outside,
            &model.x0_span,
            model.x0_field,
            format!(
                "component {i} = {} is outside [{}, {}]; set `starts_outside_constraints = true` in [model] if that is intended",
                x0[i], b.x_min[i], b.x_max[i]
            ),
        ),
        (None, true) => cx.err(
            Kind::Conflict,
            &model.starts_outside_span.clone().unwrap_or(model.x0_span.clone()),
            "model.starts_outside_constraints",
            "declared true, but the initial state satisfies the state constraints",
        ),
        _ => {}
    }
}

fn joint_limits(
    cx: &mut Ctx<'_>,
    c: &RawController,
    u: &UrdfModel,
    model: &ModelOut,
) -> Option<Constraints> {
    let dof = u.target_q.len();
    // Defaults: the URDF's limits when the robot was loaded, else unbounded.
    let (mut q_min, mut q_max, mut qd_max, mut tau_max) = match &model.robot {
        Some(r) => (
            r.q_min.clone(),
            r.q_max.clone(),
            r.qd_max.clone(),
            r.tau_max.clone(),
        ),
        None => (
            vec![f64::NEG_INFINITY; dof],
            vec![f64::INFINITY; dof],
            vec![f64::INFINITY; dof],
            vec![f64::INFINITY; dof],
        ),
    };
    let mut ok = true;
    let mut narrow = |cx: &mut Ctx<'_>,
                      given: &Option<Spanned<FlexVec>>,
                      field: &str,
                      dst: &mut Vec<f64>,
                      lower: bool| {
        let Some(g) = given else { return };
        let Some(v) = cx.bound(g, dof, field) else {
            ok = false;
            return;
        };
        for (i, (new, urdf)) in v.iter().zip(dst.iter()).enumerate() {
            let widens = if lower { new < urdf } else { new > urdf };
            if widens {
                cx.err(
                    Kind::Range,
                    &g.span(),
                    field,
                    format!(
                        "component {i} = {new} is beyond the URDF's limit {urdf}; a scenario may only narrow the limits"
                    ),
                );
                ok = false;
                return;
            }
            if !lower && *new <= 0.0 && (field.ends_with("qd_max") || field.ends_with("tau_max")) {
                cx.err(
                    Kind::Range,
                    &g.span(),
                    field,
                    format!("component {i} = {new}; a symmetric limit must be > 0"),
                );
                ok = false;
                return;
            }
        }
        *dst = v;
    };
    narrow(cx, &c.q_min, "controller.q_min", &mut q_min, true);
    narrow(cx, &c.q_max, "controller.q_max", &mut q_max, false);
    narrow(cx, &c.qd_max, "controller.qd_max", &mut qd_max, false);
    narrow(cx, &c.tau_max, "controller.tau_max", &mut tau_max, false);
    if !ok {
        return None;
    }
    if let Some(i) = (0..dof).find(|&i| !(q_min[i] < q_max[i])) {
        let span = c.q_max.as_ref().or(c.q_min.as_ref()).map_or(0..0, Spanned::span);
        cx.err(
            Kind::Range,
            &span,
            "controller.q_max",
            format!("joint {i}: q_min = {} is not below q_max = {}", q_min[i], q_max[i]),
        );
        return None;
    }
    let names = u.robot.joint_names();
    let joint = |i: usize| names.get(i).map_or(format!("joint {i}"), |n| format!("joint {i} ({n})"));
    // The target must lie inside the limits; the initial state too unless declared outside.
    if let Some(i) = (0..dof).find(|&i| !(q_min[i] <= u.target_q[i] && u.target_q[i] <= q_max[i])) {
        cx.err(
            Kind::Outside,
            model.target_span.as_ref().unwrap_or(&model.x0_span),
            "model.target_q",
            format!(
                "{}: target {} is outside [{}, {}]",
                joint(i),
                u.target_q[i],
                q_min[i],
                q_max[i]
            ),
        );
    }
    let q_out = (0..dof).find(|&i| !(q_min[i] <= u.initial_q[i] && u.initial_q[i] <= q_max[i]));
    let qd_out = (0..dof).find(|&i| !(u.initial_qd[i].abs() <= qd_max[i]));
    match (q_out, qd_out, model.starts_outside) {
        (Some(i), _, false) => cx.err(
            Kind::Outside,
            &model.x0_span,
            "model.initial_q",
            format!(
                "{}: {} is outside [{}, {}]; set `starts_outside_constraints = true` in [model] if that is intended",
                joint(i),
                u.initial_q[i],
                q_min[i],
                q_max[i]
            ),
        ),
        (None, Some(i), false) => cx.err(
            Kind::Outside,
            &model.x0_span,
            "model.initial_qd",
            format!("{}: |{}| exceeds qd_max = {}", joint(i), u.initial_qd[i], qd_max[i]),
        ),
        (None, None, true) => cx.err(
            Kind::Conflict,
            &model.starts_outside_span.clone().unwrap_or(model.x0_span.clone()),
            "model.starts_outside_constraints",
            "declared true, but the initial state satisfies the joint limits",
        ),
        _ => {}
    }
    Some(Constraints::Joint(JointLimits {
        q_min: DVector::from_vec(q_min),
        q_max: DVector::from_vec(q_max),
        qd_max: DVector::from_vec(qd_max),
        tau_max: DVector::from_vec(tau_max),
    }))
}

fn validate_terminal(
    cx: &mut Ctx<'_>,
    c: &RawController,
    algorithm: Algorithm,
    model: &ModelOut,
    constraints: Option<&Constraints>,
) -> Option<TerminalSpec> {
    let n = model.spec.state_dim();
    let Some(t) = &c.terminal else {
        return Some(if algorithm.is_dual() {
            TerminalSpec {
                set: TerminalSet::Ellipsoid,
                local_law: LocalLaw::Lqr,
            }
        } else {
            TerminalSpec {
                set: TerminalSet::Origin,
                local_law: LocalLaw::Zero,
            }
        });
    };
    let t: &RawTerminal = t.get_ref();
    let kind = *t.kind.get_ref();
    let kind_span = t.kind.span();
    let local_law = t.local_law.as_ref().map(|l| *l.get_ref());
    let law_span = t.local_law.as_ref().map_or(kind_span.clone(), Spanned::span);
    if algorithm == Algorithm::Lqr {
        cx.err(
            Kind::Conflict,
            &kind_span,
            "controller.terminal.kind",
            "the lqr algorithm uses no terminal set; remove [controller.terminal]",
        );
        return None;
    }
    if algorithm.is_classical() && kind != TerminalKind::Origin {
        cx.err(
            Kind::Conflict,
            &kind_span,
            "controller.terminal.kind",
            format!(
                "algorithm = \"{}\" uses the terminal equality x_N = 0: kind must be \"origin\"",
                algorithm.as_str()
            ),
        );
        return None;
    }
    if algorithm.is_dual() && kind == TerminalKind::Origin {
        cx.err(
            Kind::Conflict,
            &kind_span,
            "controller.terminal.kind",
            format!(
                "algorithm = \"{}\" needs a terminal set with an interior (ellipsoid, output-admissible or box), not \"origin\"",
                algorithm.as_str()
            ),
        );
        return None;
    }
    if kind != TerminalKind::Box {
        cx.forbid(&t.half_widths, "controller.terminal.half_widths", "unless kind = \"box\"");
    }
    let set = match kind {
        TerminalKind::Origin => {
            if local_law == Some(LocalLaw::Lqr) {
                cx.err(
                    Kind::Conflict,
                    &law_span,
                    "controller.terminal.local_law",
                    "W = {0} is invariant only under h_L = 0: local_law must be \"zero\"",
                );
                return None;
            }
            return Some(TerminalSpec {
                set: TerminalSet::Origin,
                local_law: LocalLaw::Zero,
            });
        }
        TerminalKind::Ellipsoid => {
            if local_law == Some(LocalLaw::Zero) {
                cx.err(
                    Kind::Conflict,
                    &law_span,
                    "controller.terminal.local_law",
                    "the Appendix ellipsoid is built from the LQR gain: local_law must be \"lqr\"",
                );
                return None;
            }
            TerminalSet::Ellipsoid
        }
        TerminalKind::OutputAdmissible => {
            if !matches!(model.spec, ModelSpec::Linear(_)) {
                cx.err(
                    Kind::Conflict,
                    &kind_span,
                    "controller.terminal.kind",
                    "the output admissible set is computed for linear models only (kind = \"linear\")",
                );
                return None;
            }
            TerminalSet::OutputAdmissible
        }
        TerminalKind::Box => {
            let Some(hw) = &t.half_widths else {
                cx.err(
                    Kind::Missing,
                    &kind_span,
                    "controller.terminal.half_widths",
                    "",
                );
                return None;
            };
            let field = "controller.terminal.half_widths";
            let v = cx.bound(hw, n, field)?;
            if let Some(i) = v.iter().position(|x| !(x.is_finite() && *x > 0.0)) {
                cx.err(
                    Kind::Range,
                    &hw.span(),
                    field,
                    format!("component {i} = {}; half-widths must be finite and > 0", v[i]),
                );
                return None;
            }
            // W must lie inside X (the paper's requirement W ⊂ X).
            if let Some(Constraints::Box(b)) = constraints
                && let Some(i) = (0..n).find(|&i| !(-v[i] >= b.x_min[i] && v[i] <= b.x_max[i]))
            {
                cx.err(
                    Kind::Outside,
                    &hw.span(),
                    field,
                    format!(
                        "component {i}: the box [-{0}, {0}] is not inside the state constraints [{1}, {2}] (W must lie in X)",
                        v[i], b.x_min[i], b.x_max[i]
                    ),
                );
                return None;
            }
            TerminalSet::Box {
                half_widths: DVector::from_vec(v),
            }
        }
    };
    Some(TerminalSpec {
        set,
        local_law: local_law.unwrap_or(LocalLaw::Lqr),
    })
}

fn validate_plant(
    cx: &mut Ctx<'_>,
    raw: &Spanned<RawPlant>,
    model: &ModelOut,
    dt: Option<f64>,
) -> Option<PlantSpec> {
    let p = raw.get_ref();
    let kind = *p.kind.get_ref();
    let kind_span = p.kind.span();
    let compatible = match (&model.spec, kind) {
        (ModelSpec::Urdf(_), PlantKind::Rapier | PlantKind::Analytic) => true,
        (ModelSpec::Linear(_), PlantKind::Linear) => true,
        (ModelSpec::Paper(_), PlantKind::Example2 | PlantKind::Example2Mismatch) => true,
        _ => false,
    };
    if !compatible {
        let allowed = match &model.spec {
            ModelSpec::Urdf(_) => "\"rapier\" or \"analytic\"",
            ModelSpec::Linear(_) => "\"linear\"",
            ModelSpec::Paper(_) => "\"example2\" or \"example2-mismatch\"",
        };
        cx.err(
            Kind::Conflict,
            &kind_span,
            "plant.kind",
            format!(
                "plant kind \"{}\" cannot run a model of kind \"{}\"; use {allowed}",
                kind.as_str(),
                model.spec.kind_name()
            ),
        );
        return None;
    }
    let robot_plant = matches!(kind, PlantKind::Rapier | PlantKind::Analytic);

    // Integration step: free for robots (default 1 ms, rounded to divide dt);
    // one step per period for difference equations.
    let (step_s, substeps) = match (dt, &p.step_s, robot_plant) {
        (None, _, _) => (f64::NAN, 0),
        (Some(dt), None, true) => {
            let k = (dt / 1e-3 - 1e-9).ceil().max(1.0);
            (dt / k, k as usize)
        }
        (Some(dt), None, false) => (dt, 1),
        (Some(dt), Some(s), robot) => {
            let step = cx.positive(s, "plant.step_s")?;
            let ratio = dt / step;
            let k = ratio.round();
            if !robot && (ratio - 1.0).abs() > 1e-9 {
                cx.err(
                    Kind::Conflict,
                    &s.span(),
                    "plant.step_s",
                    format!(
                        "a difference-equation plant advances once per control period: step_s must equal dt = {dt}, got {step}"
                    ),
                );
                return None;
            }
            if k < 1.0 || (ratio - k).abs() > 1e-6 * k.max(1.0) || k > 1e6 {
                cx.err(
                    Kind::Range,
                    &s.span(),
                    "plant.step_s",
                    format!(
                        "step_s = {step} must divide the control period dt = {dt} into a whole number (1..1e6) of steps; dt/step_s = {ratio}"
                    ),
                );
                return None;
            }
            (dt / k, k as usize)
        }
    };

    let mass_scale = match &p.mass_scale {
        Some(s) if !robot_plant => {
            cx.err(
                Kind::Conflict,
                &s.span(),
                "plant.mass_scale",
                "mass_scale applies to robot plants (rapier, analytic) only",
            );
            None
        }
        Some(s) => cx.positive(s, "plant.mass_scale"),
        None => Some(1.0),
    };

    let linear = if kind == PlantKind::Linear {
        match (&p.a, &p.b, &model.spec) {
            (None, None, _) => Some(None),
            (Some(a_raw), Some(b_raw), ModelSpec::Linear(lm)) => {
                let a = cx.matrix(a_raw, "plant.A");
                let b = cx.matrix(b_raw, "plant.B");
                match (a, b) {
                    (Some(a), Some(b)) => {
                        if a.shape() != lm.a.shape() {
                            cx.err(
                                Kind::Dim,
                                &a_raw.span(),
                                "plant.A",
                                format!("expected {:?} like model.A, found {:?}", lm.a.shape(), a.shape()),
                            );
                            None
                        } else if b.shape() != lm.b.shape() {
                            cx.err(
                                Kind::Dim,
                                &b_raw.span(),
                                "plant.B",
                                format!("expected {:?} like model.B, found {:?}", lm.b.shape(), b.shape()),
                            );
                            None
                        } else {
                            Some(Some((a, b)))
                        }
                    }
                    _ => None,
                }
            }
            (a, b, _) => {
                let (field, span) = if a.is_none() {
                    ("plant.A", b.as_ref().map_or(kind_span.clone(), Spanned::span))
                } else {
                    ("plant.B", a.as_ref().map_or(kind_span.clone(), Spanned::span))
                };
                cx.err(
                    Kind::Missing,
                    &span,
                    field,
                    "a mismatched linear plant needs both A and B",
                );
                None
            }
        }
    } else {
        let why = "unless kind = \"linear\"";
        cx.forbid(&p.a, "plant.A", why);
        cx.forbid(&p.b, "plant.B", why);
        Some(None)
    };

    let disturbance = p.disturbance.iter().map(|d| d.get_ref().clone()).collect();
    let schedule = p.schedule.iter().map(|d| d.get_ref().clone()).collect();

    Some(PlantSpec {
        kind,
        step_s,
        substeps,
        mass_scale: mass_scale?,
        linear: linear?,
        disturbance,
        schedule,
    })
}

fn validate_expect(
    cx: &mut Ctx<'_>,
    raw: &Spanned<RawExpect>,
    duration_s: Option<f64>,
) -> Option<Expectations> {
    let e = raw.get_ref();
    let mut ok = true;
    let mut opt_nonneg = |cx: &mut Ctx<'_>, v: &Option<Spanned<f64>>, field: &str| match v {
        None => None,
        Some(s) => {
            let r = cx.nonneg(s, field);
            ok &= r.is_some();
            r
        }
    };
    let enters = opt_nonneg(cx, &e.enters_terminal_set_within_s, "expect.enters_terminal_set_within_s");
    let msv = opt_nonneg(cx, &e.max_state_violation, "expect.max_state_violation");
    let miv = opt_nonneg(cx, &e.max_input_violation, "expect.max_input_violation");
    let recovers = opt_nonneg(cx, &e.recovers_within_s, "expect.recovers_within_s");
    let final_norm = match &e.final_state_norm_below {
        None => None,
        Some(s) => {
            let r = cx.positive(s, "expect.final_state_norm_below");
            ok &= r.is_some();
            r
        }
    };
    if let (Some(t), Some(d), Some(s)) = (enters, duration_s, &e.enters_terminal_set_within_s)
        && t > d
    {
        cx.err(
            Kind::Conflict,
            &s.span(),
            "expect.enters_terminal_set_within_s",
            format!("{t} s is after the end of the run (duration_s = {d})"),
        );
        ok = false;
    }
    let mut fails_at_s = Vec::new();
    if let Some(f) = &e.fails_at_s {
        for &t in f.get_ref() {
            let inside = t.is_finite() && t >= 0.0 && duration_s.is_none_or(|d| t <= d);
            if !inside {
                cx.err(
                    Kind::Range,
                    &f.span(),
                    "expect.fails_at_s",
                    format!("{t} s is not a time within the run [0, {}]", duration_s.unwrap_or(f64::NAN)),
                );
                ok = false;
            }
            fails_at_s.push(t);
        }
    }
    let min_counts = e
        .min_counts
        .as_ref()
        .map(|c| mode_limits(cx, c.get_ref(), "expect.min_counts"));
    let max_counts = e
        .max_counts
        .as_ref()
        .map(|c| mode_limits(cx, c.get_ref(), "expect.max_counts"));
    let certificate_violations = match &e.certificate_violations {
        None => None,
        Some(v) => match u64::try_from(*v.get_ref()) {
            Ok(x) => Some(x),
            Err(_) => {
                cx.err(
                    Kind::Range,
                    &v.span(),
                    "expect.certificate_violations",
                    format!("a count must be >= 0, got {}", v.get_ref()),
                );
                ok = false;
                None
            }
        },
    };
    let min_counts = match min_counts {
        Some(None) => return None,
        Some(Some(l)) => l,
        None => ModeLimits::default(),
    };
    let max_counts = match max_counts {
        Some(None) => return None,
        Some(Some(l)) => l,
        None => ModeLimits::default(),
    };
    ok.then_some(Expectations {
        enters_terminal_set_within_s: enters,
        max_state_violation: msv,
        max_input_violation: miv,
        final_state_norm_below: final_norm,
        failures: e.failures.as_ref().map(|f| *f.get_ref()),
        fails_at_s,
        recovers_within_s: recovers,
        min_counts,
        max_counts,
        certificate_violations,
    })
}

fn mode_limits(cx: &mut Ctx<'_>, c: &RawModeCounts, prefix: &str) -> Option<ModeLimits> {
    let mut ok = true;
    let mut one = |cx: &mut Ctx<'_>, v: &Option<Spanned<i64>>, key: &str| -> Option<u64> {
        let v = v.as_ref()?;
        match u64::try_from(*v.get_ref()) {
            Ok(x) => Some(x),
            Err(_) => {
                cx.err(
                    Kind::Range,
                    &v.span(),
                    &format!("{prefix}.{key}"),
                    format!("a count must be >= 0, got {}", v.get_ref()),
                );
                ok = false;
                None
            }
        }
    };
    let limits = ModeLimits {
        local: one(cx, &c.local, "local"),
        warm_start: one(cx, &c.warm_start, "warm-start"),
        recomputed: one(cx, &c.recomputed, "recomputed"),
        restarted: one(cx, &c.restarted, "restarted"),
        failed: one(cx, &c.failed, "failed"),
    };
    ok.then_some(limits)
}
