//! `[model]`.

use super::*;

pub(super) fn validate_model(
    cx: &mut Ctx<'_>,
    raw: &Spanned<RawModel>,
    reference: Option<&Spanned<RawReference>>,
    dir: &Path,
    duration_s: Option<f64>,
) -> Option<ModelOut> {
    let table = raw.span();
    let m = raw.get_ref();
    let starts_outside = m
        .starts_outside_constraints
        .as_ref()
        .is_some_and(|s| *s.get_ref());
    let starts_outside_span = m.starts_outside_constraints.as_ref().map(Spanned::span);
    forbid_other_kinds(cx, m);
    match m.kind.get_ref() {
        ModelKind::Urdf => {
            let urdf = cx.require(&m.urdf, &table, "model.urdf");
            // The target is `model.target_q` or the reference's first point, never both.
            let target = match (&m.target_q, reference) {
                (Some(t), Some(_)) => {
                    cx.err(
                        Kind::Conflict,
                        &t.span(),
                        "model.target_q",
                        "the file has a [reference] too: give the target either as model.target_q \
                         or as the [reference]'s first point, not both",
                    );
                    None
                }
                (None, Some(_)) => Some(None),
                (_, None) => cx.require(&m.target_q, &table, "model.target_q").map(Some),
            };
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
                            format!(
                                "a locked joint's position must be a finite number, got {value}"
                            ),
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
            if dof > crate::MAX_JOINTS {
                cx.err(
                    Kind::Robot,
                    &urdf.span(),
                    "model.urdf",
                    format!(
                        "the robot has {dof} moving joints after locking; a run carries at most \
                         {} (its shared-memory messages are fixed arrays of that many): lock \
                         joints with model.lock",
                        crate::MAX_JOINTS
                    ),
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
            let (target_q, reference, target_span, target_field) = match (target, reference) {
                (Some(t), _) => {
                    let q = check(cx, t, "model.target_q");
                    let fixed = q.clone().map(|q| RefOut {
                        spec: ReferenceSpec::fixed(q),
                        lines: Vec::new(),
                        columns: Vec::new(),
                    });
                    (q, fixed, t.span(), "model.target_q".to_owned())
                }
                (None, Some(r)) => {
                    let (out, first) = validate_reference(cx, r, &info, dir, duration_s);
                    // Under "nearest" the first point may lie outside the limits: the
                    // prediction model is built at it clamped into them (the URDF's here,
                    // the controller's narrowed ones once they are known).
                    let nearest = out
                        .as_ref()
                        .is_some_and(|o| o.spec.outside_limits == OutsideLimits::Nearest);
                    let first = first.map(|mut q| {
                        if nearest {
                            for (x, (lo, hi)) in
                                q.iter_mut().zip(info.q_min.iter().zip(&info.q_max))
                            {
                                // max-then-min, not `clamp`: that panics on limits out of order.
                                *x = x.max(*lo).min(*hi);
                            }
                        }
                        q
                    });
                    let (span, field) = reference_first_span(r);
                    (first, out, span, field)
                }
                // `target` is `None` only when a reference is given.
                (None, None) => return None,
            };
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
                target_span: Some(target_span),
                target_field,
                target_derived: m.target_q.is_none(),
                reference,
                starts_outside_span,
            })
        }
        ModelKind::Linear => {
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
            Some(difference_equation_out(
                ModelSpec::Linear(LinearModel { a, b, x0 }),
                x0_raw,
                starts_outside,
                starts_outside_span,
            ))
        }
        ModelKind::Paper => {
            let name = cx.require(&m.name, &table, "model.name");
            let x0 = cx.require(&m.x0, &table, "model.x0");
            let (name, x0_raw) = (name?, x0?);
            let n = name.get_ref().dims().0;
            let x0 = flex_state(cx, x0_raw, n, "model.x0")?;
            Some(difference_equation_out(
                ModelSpec::Paper(PaperModelSpec {
                    name: *name.get_ref(),
                    x0,
                }),
                x0_raw,
                starts_outside,
                starts_outside_span,
            ))
        }
    }
}

/// What validation learned about a difference-equation model (`linear` or `paper`): its
/// state is `model.x0`, and it has no robot, target or reference; both kinds report the
/// same.
fn difference_equation_out(
    spec: ModelSpec,
    x0: &Spanned<FlexVec>,
    starts_outside: bool,
    starts_outside_span: Option<Span>,
) -> ModelOut {
    ModelOut {
        spec,
        starts_outside,
        robot: None,
        x0_span: x0.span(),
        x0_field: "model.x0",
        target_span: None,
        target_field: String::new(),
        target_derived: false,
        reference: None,
        starts_outside_span,
    }
}

/// Where the reference's first point is written: `reference.waypoints[0].q`, or the
/// trajectory's `reference.file`, else the section itself.
fn reference_first_span(r: &Spanned<RawReference>) -> (Span, String) {
    let raw = r.get_ref();
    if let Some(file) = &raw.file
        && raw.waypoints.is_none()
    {
        return (file.span(), "reference.file".to_owned());
    }
    match raw.waypoints.as_ref().and_then(|l| l.get_ref().first()) {
        Some(w) => (w.get_ref().q.span(), "reference.waypoints[0].q".to_owned()),
        None => (r.span(), "reference".to_owned()),
    }
}

/// Each field of `[model]` belongs to some kinds; one given for another kind is a
/// conflict, reported at the field.
fn forbid_other_kinds(cx: &mut Ctx<'_>, m: &RawModel) {
    use ModelKind::{Linear, Paper, Urdf};
    let kind = *m.kind.get_ref();
    let why = match kind {
        Urdf => "by kind = \"urdf\"",
        Linear => "by kind = \"linear\"",
        Paper => "by kind = \"paper\"",
    };
    let uses = |kinds: &[ModelKind]| kinds.contains(&kind);
    if !uses(&[Urdf]) {
        cx.forbid(&m.urdf, "model.urdf", why);
        cx.forbid(&m.target_q, "model.target_q", why);
        cx.forbid(&m.initial_q, "model.initial_q", why);
        cx.forbid(&m.initial_qd, "model.initial_qd", why);
        cx.forbid(&m.lock, "model.lock", why);
    }
    if !uses(&[Linear]) {
        cx.forbid(&m.a, "model.A", why);
        cx.forbid(&m.b, "model.B", why);
    }
    if !uses(&[Linear, Paper]) {
        cx.forbid(&m.x0, "model.x0", why);
    }
    if !uses(&[Paper]) {
        cx.forbid(&m.name, "model.name", why);
    }
}

/// An initial state of `n` finite components (a number is a 1-vector).
fn flex_state(
    cx: &mut Ctx<'_>,
    v: &Spanned<FlexVec>,
    n: usize,
    field: &str,
) -> Option<DVector<f64>> {
    let values = v.get_ref().to_vec();
    if values.len() != n {
        cx.err(
            Kind::Dim,
            &v.span(),
            field,
            format!(
                "expected {n} values (the model's state dimension), found {}",
                values.len()
            ),
        );
        return None;
    }
    cx.finite(&values, &v.span(), field)
        .then(|| DVector::from_vec(values))
}
