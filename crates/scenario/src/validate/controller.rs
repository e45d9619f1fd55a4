//! `[controller]` and `[controller.terminal]`.

use super::*;

const GIB: f64 = 1024.0 * 1024.0 * 1024.0;

/// The most memory a scenario's controller may ask for (its conic problem and clarabel's
/// KKT factorisation grow linearly with the horizon): a file that asks for more is refused
/// when it is checked, not after the roles have run out of memory.
const SOLVER_MEMORY_LIMIT: u64 = 4 * 1024 * 1024 * 1024;

/// Peak memory of the controller's solver for `n` states, `m` inputs and horizon `N`,
/// bytes: `N * (3400 (n + m) + 130 (n + m)^2)`. Fitted to the peak resident size of
/// single-process runs on the 2-core AMD VM: arm7 (n + m = 21) grew by 126 KiB per stage
/// from N = 200 to 1000, planar2 (n + m = 6) by 24.5 KiB per stage from N = 200 to 2000.
fn solver_memory_estimate(n: usize, m: usize, horizon: u64) -> u64 {
    let w = (n + m) as u64;
    horizon.saturating_mul(3400 * w + 130 * w * w)
}

pub(super) fn validate_controller(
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
            let solver_bytes = solver_memory_estimate(n, m, v.max(0) as u64);
            if (1..=100_000).contains(&v) && solver_bytes > SOLVER_MEMORY_LIMIT {
                cx.err(
                    Kind::Range,
                    &h.span(),
                    "controller.horizon",
                    format!(
                        "N = {v} with n = {n} states and m = {m} inputs needs about {:.1} GiB \
                         for the controller's solver (about {:.0} KiB per stage); at most {:.0} \
                         GiB are allowed",
                        solver_bytes as f64 / GIB,
                        solver_bytes as f64 / v as f64 / 1024.0,
                        SOLVER_MEMORY_LIMIT as f64 / GIB
                    ),
                );
                None
            } else if (1..=100_000).contains(&v) {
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
            let x = cx.bound_pair(
                &c.x_min,
                &c.x_max,
                n,
                "controller.x_min",
                "controller.x_max",
            );
            let u = cx.bound_pair(
                &c.u_min,
                &c.u_max,
                m,
                "controller.u_min",
                "controller.u_max",
            );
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
    let candidates = c.candidates.as_ref().is_some_and(|b| *b.get_ref());
    let solve = match &c.solve {
        Some(sm) if !algorithm.is_suboptimal() && *sm.get_ref() != SolveMode::Exact => {
            cx.err(
                Kind::Conflict,
                &sm.span(),
                "controller.solve",
                "only the suboptimal algorithms have a recompute to shorten \
                 (the optimal baselines always solve to full accuracy)",
            );
            SolveMode::Exact
        }
        Some(sm) => *sm.get_ref(),
        None => SolveMode::default(),
    };
    let solver = match &c.solver {
        Some(sv) if !algorithm.is_suboptimal() && *sv.get_ref() != RecomputeSolver::default() => {
            cx.err(
                Kind::Conflict,
                &sv.span(),
                "controller.solver",
                "only the suboptimal algorithms have a recompute (the optimal baselines \
                 solve with clarabel)",
            );
            RecomputeSolver::default()
        }
        Some(sv) => *sv.get_ref(),
        None => RecomputeSolver::default(),
    };
    let budget_us = match &c.budget_us {
        Some(b) if !algorithm.is_suboptimal() => {
            cx.err(
                Kind::Conflict,
                &b.span(),
                "controller.budget_us",
                "only the suboptimal algorithms have a recompute to budget",
            );
            None
        }
        Some(b) => {
            let v = *b.get_ref();
            if v.is_finite() && v > 0.0 && v <= MAX_BUDGET_US {
                Some(v)
            } else {
                cx.err(
                    Kind::Range,
                    &b.span(),
                    "controller.budget_us",
                    format!("must be a time in (0, {MAX_BUDGET_US}] microseconds, got {v}"),
                );
                None
            }
        }
        None => None,
    };
    let compute_delay = c
        .compute_delay
        .as_ref()
        .map_or(ComputeDelay::default(), |d| *d.get_ref());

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
        candidates,
        solve,
        solver,
        budget_us,
        compute_delay,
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
        let span = c
            .q_max
            .as_ref()
            .or(c.q_min.as_ref())
            .map_or(0..0, Spanned::span);
        cx.err(
            Kind::Range,
            &span,
            "controller.q_max",
            format!(
                "joint {i}: q_min = {} is not below q_max = {}",
                q_min[i], q_max[i]
            ),
        );
        return None;
    }
    let names = u.robot.joint_names();
    let joint = |i: usize| {
        names
            .get(i)
            .map_or(format!("joint {i}"), |n| format!("joint {i} ({n})"))
    };
    // The target must lie inside the limits; the initial state too unless declared outside.
    // A target taken from [reference] is checked there, with every other point.
    if !model.target_derived
        && let Some(i) =
            (0..dof).find(|&i| !(q_min[i] <= u.target_q[i] && u.target_q[i] <= q_max[i]))
    {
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
    // The input is u = tau - g(q*): the target can be held only if gravity there is within
    // the effort limits (else the input box excludes 0 and no controller can be built).
    let tau_span = c.tau_max.as_ref().map_or(
        model.target_span.clone().unwrap_or(model.x0_span.clone()),
        Spanned::span,
    );
    let tau_field = if c.tau_max.is_some() {
        "controller.tau_max"
    } else {
        model.target_field.as_str()
    };
    if let Some(i) = (0..dof).find(|&i| !(tau_max[i] > 0.0)) {
        cx.err(
            Kind::Range,
            &tau_span,
            tau_field,
            format!(
                "{}: effort limit {} N m; a joint with no torque cannot be controlled (lock it \
                 with model.lock)",
                joint(i),
                tau_max[i]
            ),
        );
    } else if !model.target_derived {
        let mut ws = feasible_model::DynamicsWorkspace::new(&u.robot);
        let mut g = vec![0.0; dof];
        let held =
            u.robot
                .gravity_torque(&u.robot.nominal_parameters(), &u.target_q, &mut ws, &mut g);
        if held.is_ok()
            && let Some(i) = (0..dof).find(|&i| !(g[i].abs() <= tau_max[i]))
        {
            cx.err(
                Kind::Range,
                &tau_span,
                tau_field,
                format!(
                    "{}: gravity needs {:.4} N m to hold target_q, beyond the effort limit {} N m",
                    joint(i),
                    g[i],
                    tau_max[i]
                ),
            );
        }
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
                set: TerminalKind::Ellipsoid,
                local_law: LocalLaw::Lqr,
            }
        } else {
            TerminalSpec {
                set: TerminalKind::Origin,
                local_law: LocalLaw::Zero,
            }
        });
    };
    let t: &RawTerminal = t.get_ref();
    let kind = *t.kind.get_ref();
    let kind_span = t.kind.span();
    let local_law = t.local_law.as_ref().map(|l| *l.get_ref());
    let law_span = t
        .local_law
        .as_ref()
        .map_or(kind_span.clone(), Spanned::span);
    if algorithm == Algorithm::Lqr {
        cx.err(
            Kind::Conflict,
            &kind_span,
            "controller.terminal.kind",
            "the lqr algorithm uses no terminal set; remove [controller.terminal]",
        );
        return None;
    }
    if algorithm.is_classical() && kind != RawTerminalKind::Origin {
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
    if algorithm.is_dual() && kind == RawTerminalKind::Origin {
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
    if kind != RawTerminalKind::Box {
        cx.forbid(
            &t.half_widths,
            "controller.terminal.half_widths",
            "unless kind = \"box\"",
        );
    }
    let set = match kind {
        RawTerminalKind::Origin => {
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
                set: TerminalKind::Origin,
                local_law: LocalLaw::Zero,
            });
        }
        RawTerminalKind::Ellipsoid => {
            if local_law == Some(LocalLaw::Zero) {
                cx.err(
                    Kind::Conflict,
                    &law_span,
                    "controller.terminal.local_law",
                    "the Appendix ellipsoid is built from the LQR gain: local_law must be \"lqr\"",
                );
                return None;
            }
            TerminalKind::Ellipsoid
        }
        RawTerminalKind::OutputAdmissible => {
            if !matches!(model.spec, ModelSpec::Linear(_)) {
                cx.err(
                    Kind::Conflict,
                    &kind_span,
                    "controller.terminal.kind",
                    "the output admissible set is computed for linear models only (kind = \"linear\")",
                );
                return None;
            }
            TerminalKind::MaximalAdmissible
        }
        RawTerminalKind::Box => {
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
                    format!(
                        "component {i} = {}; half-widths must be finite and > 0",
                        v[i]
                    ),
                );
                return None;
            }
            // W must lie inside X (the paper's requirement W ⊂ X); for a robot X
            // is the joint limits around the target, x = (q - q*, qd).
            let state_box = match (constraints, &model.spec) {
                (Some(Constraints::Box(b)), _) => Some(b.clone()),
                (Some(Constraints::Joint(j)), ModelSpec::Urdf(u)) => {
                    j.to_box(&u.target_q, &vec![0.0; u.target_q.len()])
                }
                _ => None,
            };
            if let Some(b) = &state_box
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
            TerminalKind::Box(v)
        }
    };
    Some(TerminalSpec {
        set,
        local_law: local_law.unwrap_or(LocalLaw::Lqr),
    })
}
