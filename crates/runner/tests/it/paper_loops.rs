//! The paper's six scenarios, run closed loop in process by the runner.
//!
//! * every `[expect]` block passes;
//! * Example 1, optimal classical: at every step the applied plan is the optimum of the
//!   same QP solved independently here (condensed by hand, dense KKT solve of the active
//!   set read off the plan, accepted only if primal feasible with nonnegative
//!   multipliers, the KKT conditions of this strictly convex QP), to 1e-6;
//! * suboptimal runs: the trace's plans, rolled out here on the prediction model written
//!   from the scenario's own data (not the controller's), meet the constraints, the
//!   terminal condition and the cost decrease on every `warm-start`/`recomputed` step.
#![allow(clippy::unwrap_used, missing_docs)]

use std::path::PathBuf;

use feasible_runner::{RunOptions, RunOutput, run_in_process};
use feasible_scenario::{ModelSpec, Scenario, load};
use feasible_vocab::{StepMode, TerminalKind, TraceRecord};
use nalgebra::{DMatrix, DVector};

fn scenario(name: &str) -> Scenario {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios/paper")
        .join(format!("{name}.toml"));
    load(&path).unwrap_or_else(|e| panic!("{e}"))
}

fn run(name: &str) -> (Scenario, RunOutput) {
    let s = scenario(name);
    let out = run_in_process(&s, &RunOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    (s, out)
}

fn check_expect(name: &str) -> RunOutput {
    let (_, out) = run(name);
    let e = out.summary.expectations.clone().unwrap();
    assert!(
        e.passed,
        "{name}: {:?}\n{}",
        e.failed,
        serde_json::to_string_pretty(&out.summary).unwrap()
    );
    let c = &out.summary.counts;
    eprintln!(
        "{name}: steps {}, local {} warm-start {} recomputed {} restarted {} failed {}, \
         entered W at {:?} s, failures at {:?}, final |x| {:.3e}, solve p50 {:.0} us p99 {:.0} us",
        out.summary.steps,
        c.local,
        c.warm_start,
        c.recomputed,
        c.restarted,
        c.failed,
        out.summary.entered_terminal_set_at_s,
        out.summary.failure_times_s,
        out.summary.final_state_norm,
        out.summary.solve_time_us.p50,
        out.summary.solve_time_us.p99,
    );
    out
}

#[test]
fn example1_classical_optimal_passes() {
    check_expect("example1-classical-optimal");
}

#[test]
fn example1_classical_suboptimal_passes() {
    let out = check_expect("example1-classical-suboptimal");
    // Nominal Algorithm 1: the initial plan, then the shifted plan every step.
    assert_eq!(out.summary.counts.warm_start, out.summary.steps - 1);
}

#[test]
fn example1_dual_optimal_passes() {
    check_expect("example1-dual-optimal");
}

#[test]
fn example1_dual_suboptimal_passes() {
    check_expect("example1-dual-suboptimal");
}

#[test]
fn example2_disturbance_passes() {
    check_expect("example2-disturbance");
}

#[test]
fn example2_mismatch_passes() {
    let out = check_expect("example2-mismatch");
    // The paper: the algorithm fails at time 10, and only then.
    assert_eq!(out.summary.failure_times_s, vec![10.0]);
}

// ---------------------------------------------------------------------------------------
// Independent QP solution for Example 1, classical (x_N = 0).

struct Qp {
    h: DMatrix<f64>,
    f: DVector<f64>,
    g: Vec<(DVector<f64>, f64)>, // g'u <= b
    e: Vec<(DVector<f64>, f64)>, // e'u = b
}

/// min sum_{j<N} x_j'Qx_j + u_j'Ru_j, s.t. |u| <= u_max, x_min <= x_j <= x_max (j = 1..N),
/// x_N = 0, condensed in u (m = 1) from the scenario's A, B, Q, R and boxes.
fn condense(s: &Scenario, x0: &[f64]) -> Qp {
    let ModelSpec::Linear(l) = &s.model else {
        panic!("linear")
    };
    let b_box = s.controller_bounds(&[]).unwrap();
    let (a, b) = (&l.a, &l.b);
    let n = a.nrows();
    let nh = s.controller.horizon;
    let q = &s.controller.q;
    let r = s.controller.r[(0, 0)];
    let x0 = DVector::from_column_slice(x0);
    let mut h = DMatrix::zeros(nh, nh);
    let mut f = DVector::zeros(nh);
    let mut g = Vec::new();
    let mut e = Vec::new();
    for j in 0..nh {
        let mut row = DVector::zeros(nh);
        row[j] = 1.0;
        g.push((row.clone(), b_box.u_max[0]));
        g.push((-row, -b_box.u_min[0]));
        h[(j, j)] += 2.0 * r;
    }
    let mut free = x0.clone();
    let mut gam = DMatrix::<f64>::zeros(n, nh);
    for j in 1..=nh {
        free = a * free;
        gam = a * gam;
        gam.column_mut(j - 1).copy_from(&b.column(0));
        if j < nh {
            h += 2.0 * gam.transpose() * q * &gam;
            f += 2.0 * gam.transpose() * q * &free;
        }
        for i in 0..n {
            let row: DVector<f64> = gam.row(i).transpose();
            g.push((row.clone(), b_box.x_max[i] - free[i]));
            g.push((-row.clone(), free[i] - b_box.x_min[i]));
            if j == nh {
                e.push((row, -free[i]));
            }
        }
    }
    Qp { h, f, g, e }
}

/// The KKT point of the active set read off `guess`; panics unless it is optimal.
fn kkt_solution(c: &Qp, guess: &[f64]) -> DVector<f64> {
    let u0 = DVector::from_column_slice(guess);
    let active: Vec<usize> = (0..c.g.len())
        .filter(|&i| (c.g[i].1 - c.g[i].0.dot(&u0)).abs() < 1e-6)
        .collect();
    let nu = c.h.nrows();
    let rows: Vec<&(DVector<f64>, f64)> =
        c.e.iter().chain(active.iter().map(|&i| &c.g[i])).collect();
    let k = rows.len();
    let mut kkt = DMatrix::zeros(nu + k, nu + k);
    let mut rhs = DVector::zeros(nu + k);
    kkt.view_mut((0, 0), (nu, nu)).copy_from(&c.h);
    for (r, (v, b)) in rows.iter().enumerate() {
        for j in 0..nu {
            kkt[(nu + r, j)] = v[j];
            kkt[(j, nu + r)] = v[j];
        }
        rhs[nu + r] = *b;
    }
    for j in 0..nu {
        rhs[j] = -c.f[j];
    }
    let sol = kkt.svd(true, true).solve(&rhs, 1e-12).unwrap();
    let u = sol.rows(0, nu).into_owned();
    for (v, b) in &c.g {
        assert!(v.dot(&u) <= b + 1e-9, "independent solution infeasible");
    }
    for (v, b) in &c.e {
        assert!((v.dot(&u) - b).abs() < 1e-9);
    }
    for r in c.e.len()..k {
        assert!(sol[nu + r] >= -1e-8, "negative multiplier {}", sol[nu + r]);
    }
    u
}

#[test]
fn example1_classical_optimal_closed_loop_matches_independent_qp_at_every_step() {
    let (s, out) = run("example1-classical-optimal");
    let ModelSpec::Linear(l) = &s.model else {
        panic!("linear")
    };
    assert_eq!(out.trace.len(), s.steps);
    let mut x = l.x0.clone();
    let mut worst: f64 = 0.0;
    let mut solved = 0;
    for r in &out.trace {
        // The loop's state is the plant's: x_{k+1} = A x_k + B u_k from x_0.
        let xs = DVector::from_column_slice(&r.x);
        assert!((&xs - &x).amax() < 1e-12, "k={}: state {xs} vs {x}", r.k);
        let plan: Vec<f64> = r.plan_u.iter().map(|v| v[0]).collect();
        // Once at the origin the optimum is u = 0 (nothing to solve).
        if x.amax() > 1e-9 {
            let u = kkt_solution(&condense(&s, &r.x), &plan);
            let d = (0..u.len())
                .map(|j| (u[j] - plan[j]).abs())
                .fold(0.0, f64::max);
            worst = worst.max(d);
            assert!(d < 1e-6, "k={}: |u_loop - u_kkt| = {d:e}", r.k);
            solved += 1;
        }
        assert_eq!(r.u[0], plan[0], "k={}: applied input is v_0", r.k);
        x = &l.a * &x + &l.b * r.u[0];
    }
    eprintln!("example1 classical optimal: {solved} steps vs KKT, worst |du| = {worst:.2e}");
    assert!(solved >= 5);
}

// ---------------------------------------------------------------------------------------
// Suboptimal plans checked from the trace.

/// One step of a prediction model: `(x, u) -> x+`.
type ModelStep = Box<dyn Fn(&[f64], &[f64]) -> Vec<f64>>;

/// The prediction model of a scenario, written here from its data.
fn model_step(s: &Scenario) -> ModelStep {
    match &s.model {
        ModelSpec::Linear(l) => {
            let (a, b) = (l.a.clone(), l.b.clone());
            Box::new(move |x, u| {
                let x = DVector::from_column_slice(x);
                let u = DVector::from_column_slice(u);
                (&a * x + &b * u).iter().copied().collect()
            })
        }
        // Example 2's model, eq. (19): x+ = x^2 + u^3.
        ModelSpec::Paper(_) => Box::new(|x, u| vec![x[0] * x[0] + u[0].powi(3)]),
        ModelSpec::Urdf(_) => panic!("not a paper scenario"),
    }
}

fn stage(s: &Scenario, x: &[f64], u: &[f64]) -> f64 {
    let x = DVector::from_column_slice(x);
    let u = DVector::from_column_slice(u);
    (x.transpose() * &s.controller.q * &x)[(0, 0)] + (u.transpose() * &s.controller.r * &u)[(0, 0)]
}

fn in_w(s: &Scenario, x: &[f64]) -> bool {
    match &s.controller.terminal.set {
        TerminalKind::Box(half_widths) => x
            .iter()
            .zip(half_widths.iter())
            .all(|(x, w)| x.abs() <= w + 1e-7),
        TerminalKind::Origin => x.iter().all(|v| v.abs() <= 1e-9),
        other => panic!("not used by the paper scenarios: {other:?}"),
    }
}

/// phi(x, pi) = sum_j theta(x_j) L(x_j, v_j), theta = 0 in W for dual-mode (eq. 15-16).
fn phi(s: &Scenario, xs: &[Vec<f64>], us: &[Vec<f64>]) -> f64 {
    let dual = s.controller.algorithm.is_dual();
    us.iter()
        .zip(xs)
        .filter(|(_, x)| !(dual && in_w(s, x)))
        .map(|(u, x)| stage(s, x, u))
        .sum()
}

fn check_plans(name: &str) -> usize {
    let (s, out) = run(name);
    let f = model_step(&s);
    let bounds = s.controller_bounds(&[]).unwrap();
    let tol = 1e-7;
    let mut checked = 0;
    let mut prev: Option<&TraceRecord> = None;
    for r in &out.trace {
        if r.mode == StepMode::WarmStart || r.mode == StepMode::Recomputed {
            let nh = s.controller.horizon;
            assert_eq!(r.plan_u.len(), nh, "k={}", r.k);
            // Roll the plan out from x_k on the model.
            let mut xs = vec![r.x.clone()];
            for u in &r.plan_u {
                assert!(bounds.input_violation(u) <= tol, "k={}: u = {u:?}", r.k);
                let next = f(xs.last().unwrap(), u);
                xs.push(next);
            }
            for (j, x) in xs.iter().enumerate().skip(1) {
                assert!(bounds.state_violation(x) <= tol, "k={}: x_{j} = {x:?}", r.k);
                let reported = &r.plan_x[j];
                let d = x
                    .iter()
                    .zip(reported)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                assert!(d < 1e-6, "k={}: predicted x_{j} differs by {d:e}", r.k);
            }
            assert!(
                in_w(&s, xs.last().unwrap()),
                "k={}: x_N = {:?}",
                r.k,
                xs.last()
            );
            // The decrease: phi_k <= phi_{k-1} - mu L(x_{k-1}, u_{k-1}).
            let p = prev.expect("a warm start has a predecessor");
            let prev_xs: Vec<Vec<f64>> = p.plan_x.clone();
            let phi_prev = phi(&s, &prev_xs, &p.plan_u);
            let phi_k = phi(&s, &xs, &r.plan_u);
            let dual = s.controller.algorithm.is_dual();
            let l_prev = if dual && in_w(&s, &p.x) {
                0.0
            } else {
                stage(&s, &p.x, &p.u)
            };
            let bound = phi_prev - s.controller.mu * l_prev;
            assert!(
                phi_k <= bound + 1e-9 * (1.0 + bound.abs()),
                "k={}: phi {phi_k} > phi_prev {phi_prev} - mu L {}",
                r.k,
                s.controller.mu * l_prev
            );
            if let Some(reported) = r.phi {
                assert!(
                    (reported - phi_k).abs() <= 1e-7 * (1.0 + phi_k),
                    "k={}: phi",
                    r.k
                );
            }
            checked += 1;
        }
        prev = Some(r);
    }
    eprintln!("{name}: {checked} warm-start/recomputed plans checked from the trace");
    checked
}

#[test]
fn example1_classical_suboptimal_plans_hold_from_the_trace() {
    assert!(check_plans("example1-classical-suboptimal") >= 10);
}

#[test]
fn example1_dual_suboptimal_plans_hold_from_the_trace() {
    assert!(check_plans("example1-dual-suboptimal") >= 1);
}

#[test]
fn example2_disturbance_plans_hold_from_the_trace() {
    assert!(check_plans("example2-disturbance") >= 1);
}

#[test]
fn example2_mismatch_plans_hold_from_the_trace() {
    assert!(check_plans("example2-mismatch") >= 1);
}
