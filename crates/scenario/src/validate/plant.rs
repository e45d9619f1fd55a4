//! `[plant]`: kind, integration step, mismatch, disturbances and schedules.

use feasible_plant::SpecError;
use feasible_plant::spec::{DisturbanceSpec, ScheduleSpec, TargetSpec, load_csv_sequence};

use super::*;
use crate::robot::RobotNominal;

pub(super) fn validate_plant(
    cx: &mut Ctx<'_>,
    raw: &Spanned<RawPlant>,
    model: &ModelOut,
    dt: Option<f64>,
    duration_s: Option<f64>,
    dir: &Path,
) -> Option<PlantSpec> {
    let p = raw.get_ref();
    let kind = *p.kind.get_ref();
    let kind_span = p.kind.span();
    let compatible = matches!(
        (&model.spec, kind),
        (ModelSpec::Urdf(_), PlantKind::Rapier | PlantKind::Analytic)
            | (ModelSpec::Linear(_), PlantKind::Linear)
            | (
                ModelSpec::Paper(_),
                PlantKind::Example2 | PlantKind::Example2Mismatch
            )
    );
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
                                format!(
                                    "expected {:?} like model.A, found {:?}",
                                    lm.a.shape(),
                                    a.shape()
                                ),
                            );
                            None
                        } else if b.shape() != lm.b.shape() {
                            cx.err(
                                Kind::Dim,
                                &b_raw.span(),
                                "plant.B",
                                format!(
                                    "expected {:?} like model.B, found {:?}",
                                    lm.b.shape(),
                                    b.shape()
                                ),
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
                    (
                        "plant.A",
                        b.as_ref().map_or(kind_span.clone(), Spanned::span),
                    )
                } else {
                    (
                        "plant.B",
                        a.as_ref().map_or(kind_span.clone(), Spanned::span),
                    )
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

    let disturbance = validate_disturbances(cx, p, model, dir);
    let (theta_m, schedule, peak) = validate_schedules(cx, raw, model, duration_s);

    Some(PlantSpec {
        kind,
        step_s,
        substeps,
        mass_scale: mass_scale?,
        linear: linear?,
        theta_m,
        disturbance: disturbance?,
        schedule: schedule?,
        peak_parameter_deviation: peak,
    })
}

/// Check each `[[plant.disturbance]]`: its own fields (the plant crate's
/// `validate`), its target against the model, and a CSV file's existence,
/// contents and bound. CSV paths are resolved against the scenario's folder.
fn validate_disturbances(
    cx: &mut Ctx<'_>,
    p: &RawPlant,
    model: &ModelOut,
    dir: &Path,
) -> Option<Vec<DisturbanceSpec>> {
    let mut out = Vec::with_capacity(p.disturbance.len());
    let mut ok = true;
    for (i, d) in p.disturbance.iter().enumerate() {
        let span = d.span();
        let prefix = format!("plant.disturbance[{i}]");
        let mut spec = d.get_ref().clone();
        if let Err(e) = spec.validate() {
            cx.spec_error(&span, &prefix, e);
            ok = false;
            continue;
        }
        match spec.target() {
            Ok(TargetSpec::Joint(joint)) => {
                let known = match &model.robot {
                    Some(r) => r.robot.joint_names().iter().any(|n| n == joint),
                    None => joint
                        .parse::<usize>()
                        .is_ok_and(|k| k < model.spec.state_dim()),
                };
                if !known {
                    let choices = match &model.robot {
                        Some(r) => format!(
                            "one of the controlled joints ({})",
                            r.robot.joint_names().join(", ")
                        ),
                        None => format!(
                            "a state index \"0\"..\"{}\"",
                            model.spec.state_dim().saturating_sub(1)
                        ),
                    };
                    cx.err_at_key(
                        Kind::Conflict,
                        &span,
                        &format!("{prefix}.joint"),
                        format!("no joint `{joint}` to disturb; expected {choices}"),
                    );
                    ok = false;
                }
            }
            Ok(TargetSpec::Link { link, .. }) => {
                let known = model
                    .robot
                    .as_ref()
                    .map(|r| r.robot.link_index(link).is_some());
                match known {
                    Some(true) => {}
                    Some(false) => {
                        cx.err_at_key(
                            Kind::Conflict,
                            &span,
                            &format!("{prefix}.link"),
                            format!("the robot has no link `{link}`"),
                        );
                        ok = false;
                    }
                    None => {
                        cx.err_at_key(
                            Kind::Conflict,
                            &span,
                            &format!("{prefix}.link"),
                            "a link wrench needs a robot plant; difference-equation plants take `joint = \"<state index>\"`",
                        );
                        ok = false;
                    }
                }
            }
            Err(e) => {
                cx.spec_error(&span, &prefix, e);
                ok = false;
            }
        }
        if let DisturbanceSpec::Csv(csv) = &mut spec {
            let resolved = dir.join(&csv.path);
            if !resolved.is_file() {
                let field = format!("{prefix}.path");
                let at = cx.locator.span_of(&field).unwrap_or(span);
                cx.missing_file(&at, &field, resolved);
                ok = false;
                continue;
            }
            match load_csv_sequence(&resolved) {
                Ok(seq) => {
                    // The first row of largest magnitude, named by its file line.
                    let (peak, line) =
                        seq.values
                            .iter()
                            .zip(&seq.lines)
                            .fold((0.0_f64, 0), |(m, l), (v, &vl)| {
                                if v.abs() > m { (v.abs(), vl) } else { (m, l) }
                            });
                    if peak > csv.bound * (1.0 + 1e-12) {
                        cx.err_at_key(
                            Kind::Perturbation,
                            &span,
                            &format!("{prefix}.bound"),
                            format!(
                                "{}:{line}: the sequence reaches {peak}, above the declared bound {}",
                                resolved.display(),
                                csv.bound
                            ),
                        );
                        ok = false;
                    }
                }
                Err(e) => {
                    cx.err_at_key(
                        Kind::Perturbation,
                        &span,
                        &format!("{prefix}.path"),
                        e.to_string(),
                    );
                    ok = false;
                }
            }
            csv.path = resolved;
        }
        out.push(spec);
    }
    ok.then_some(out)
}

/// Check `theta_m` and the `[[plant.schedule]]` list against the robot's nominal
/// parameters over `[0, duration_s]`. Returns `(theta_m, schedules, peak deviation)`.
fn validate_schedules(
    cx: &mut Ctx<'_>,
    raw: &Spanned<RawPlant>,
    model: &ModelOut,
    duration_s: Option<f64>,
) -> (Option<f64>, Option<Vec<ScheduleSpec>>, f64) {
    let p = raw.get_ref();
    let theta_m = p
        .theta_m
        .as_ref()
        .and_then(|t| cx.nonneg(t, "plant.theta_m"));
    let schedules: Vec<ScheduleSpec> = p.schedule.iter().map(|s| s.get_ref().clone()).collect();
    if schedules.is_empty() {
        return (theta_m, Some(schedules), 0.0);
    }
    let first_span = p.schedule.first().map_or(raw.span(), Spanned::span);
    let Some(robot) = &model.robot else {
        cx.err(
            Kind::Conflict,
            &first_span,
            "plant.schedule",
            "parameter schedules p(t) need a robot plant (rapier or analytic)",
        );
        return (theta_m, None, 0.0);
    };
    let Some(theta) = theta_m else {
        if p.theta_m.is_none() {
            cx.err(
                Kind::Missing,
                &raw.span(),
                "plant.theta_m",
                "parameter schedules are given but the ball radius theta_m is not",
            );
        }
        return (None, None, 0.0);
    };
    let Some(duration) = duration_s else {
        return (theta_m, None, 0.0);
    };
    let nominal = RobotNominal(&robot.robot);
    match feasible_plant::spec::validate_schedules(&schedules, theta, duration, &nominal) {
        Ok(peak) => (theta_m, Some(schedules), peak),
        Err(e) => {
            // Point at the schedule the error names, else at theta_m.
            let span = schedule_span(&e, p)
                .unwrap_or_else(|| p.theta_m.as_ref().map_or(first_span.clone(), Spanned::span));
            cx.spec_error(&span, "plant", e);
            (theta_m, None, 0.0)
        }
    }
}

/// The span of `plant.schedule[i]` named by a spec error, if any.
fn schedule_span(e: &SpecError, p: &RawPlant) -> Option<Span> {
    let SpecError::Field { field, .. } = e else {
        return None;
    };
    let rest = field.strip_prefix("plant.schedule[")?;
    let idx: usize = rest.split(']').next()?.parse().ok()?;
    p.schedule.get(idx).map(Spanned::span)
}
