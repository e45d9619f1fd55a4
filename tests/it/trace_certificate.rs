//! The suboptimal paper runs, checked from their traces with our own code, independently
//! of the controller's report: every plan, rolled out on the
//! prediction model from the state it was made at, reproduces its predicted states, meets
//! the constraints (7) and the stability constraint (12) or (13), and on every
//! `warm-start` / `recomputed` step the cost fell by at least `mu L`:
//! `phi(x_k, pi_k) <= phi(x_{k-1}, pi_{k-1}) - mu L(x_{k-1}, u_{k-1})`, with `phi` (8) and
//! `L = theta(x) (x'Qx + u'Ru)` (15), `theta = 0` inside `W` (16), recomputed here.
//!
//! Models and sets are the paper's (Scokaert, Mayne & Rawlings, Section V), hard-coded:
//! Example 1 `A = [[2, -0.96], [1, 0]]`, `B = [1, 0]'`, `|u| <= 0.5`, `||x||_inf <= 1`,
//! `Q = I`, `R = 1`, `W = {||x||_inf <= 0.225}` (dual mode) or `x_N = 0` (classical);
//! Example 2 `x+ = x^2 + u^3` (19), `|u| <= 2`, `|x| <= 2.5`, `W = {|x| <= 0.5}`, `Q = R = 1`.
//! `mu` is read from each scenario file (a line scan, not the project's parser).
//!
//! Tolerances: plan rollouts 1e-9 (relative to 1 + |x|); constraint and set membership
//! 1e-7 (the documented check tolerance of `feasible-mpc`, `CHECK_TOL`); `x_N = 0` to
//! 1e-6; the decrease to `1e-9 (1 + phi_{k-1})` (the controller's acceptance slack).

use crate::common::*;

/// One of the paper's prediction models with its sets.
struct Problem {
    n: usize,
    u_max: f64,
    x_max: f64,
    /// `Some(w)`: dual mode with `W = {||x||_inf <= w}`; `None`: classical, `x_N = 0`.
    w: Option<f64>,
    /// `x+ = f(x, u)`.
    f: fn(&[f64], &[f64]) -> Vec<f64>,
}

fn example1(x: &[f64], u: &[f64]) -> Vec<f64> {
    vec![2.0 * x[0] - 0.96 * x[1] + u[0], x[0]]
}

fn example2(x: &[f64], u: &[f64]) -> Vec<f64> {
    vec![x[0] * x[0] + u[0] * u[0] * u[0]]
}

const MEMBERSHIP_TOL: f64 = 1e-7;

fn inf_norm(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

impl Problem {
    fn in_w(&self, x: &[f64]) -> bool {
        self.w
            .is_some_and(|w| inf_norm(x) <= w * (1.0 + MEMBERSHIP_TOL))
    }

    /// `L(x, u) = theta(x) (x'x + u'u)` (Q = I, R = 1 in both examples).
    fn stage(&self, x: &[f64], u: &[f64]) -> f64 {
        if self.in_w(x) {
            0.0
        } else {
            x.iter().chain(u).map(|v| v * v).sum()
        }
    }
}

/// Per-scenario figures, printed at the end.
#[derive(Debug, Default)]
struct Tally {
    steps: usize,
    plans_checked: usize,
    decreases_checked: usize,
    min_slack: f64,
}

fn check_trace(name: &str, p: &Problem) -> Tally {
    let dir = scratch(&format!("cert-{name}"));
    let scenario = paper_scenario(name);
    let mu = controller_number(&scenario, "mu");
    let horizon = controller_number(&scenario, "horizon") as usize;
    let trace = paper_trace(name, &dir);
    assert!(!trace.is_empty(), "{name}: empty trace");
    let mut tally = Tally {
        steps: trace.len(),
        min_slack: f64::INFINITY,
        ..Tally::default()
    };
    // (x_{k-1}, u_{k-1}, phi_{k-1}) of the previous step, when it left a plan.
    let mut prev: Option<(Vec<f64>, Vec<f64>, f64)> = None;
    for (i, row) in trace.iter().enumerate() {
        let k = num(&row["k"], "k") as usize;
        assert_eq!(k, i, "{name}: trace steps in order");
        let at = format!("{name} k = {k}");
        let x = vec_f64(&row["x"], "x");
        let u = vec_f64(&row["u"], "u");
        assert_eq!(x.len(), p.n, "{at}: x");
        let mode = row["mode"].as_str().unwrap_or_else(|| panic!("{at}: mode"));
        assert!(
            ["local", "warm-start", "recomputed", "restarted", "failed"].contains(&mode),
            "{at}: mode {mode:?}"
        );
        // The scenarios expect no failed step; a failed step's plan is a fallback.
        assert_ne!(mode, "failed", "{at}");
        let plan_u = rows_f64(&row["plan_u"], "plan_u");
        let plan_x = rows_f64(&row["plan_x"], "plan_x");
        assert_eq!(plan_u.len(), horizon, "{at}: plan_u is N x m");
        assert_eq!(plan_x.len(), horizon + 1, "{at}: plan_x is (N+1) x n");
        assert_eq!(u, plan_u[0], "{at}: the applied input is the plan's first");

        // Roll the plan out on the prediction model from x.
        let mut xs = vec![x.clone()];
        for uj in &plan_u {
            assert_eq!(uj.len(), 1, "{at}: m = 1");
            let next = (p.f)(xs.last().expect("nonempty"), uj);
            xs.push(next);
        }
        for (j, (own, traced)) in xs.iter().zip(&plan_x).enumerate() {
            for (a, b) in own.iter().zip(traced) {
                assert!(
                    (a - b).abs() <= 1e-9 * (1.0 + a.abs()),
                    "{at}: plan_x[{j}] = {traced:?}, our rollout {own:?}"
                );
            }
        }
        // Constraints (7): inputs, and the predicted states x_1..x_N (x_0 is the measured
        // state and may lie outside X: Example 2 starts at 3 > 2.5, disturbances push).
        for (j, uj) in plan_u.iter().enumerate() {
            assert!(
                inf_norm(uj) <= p.u_max + MEMBERSHIP_TOL,
                "{at}: |u_{j}| = {} > {}",
                inf_norm(uj),
                p.u_max
            );
        }
        for (j, xj) in xs.iter().enumerate().skip(1) {
            assert!(
                inf_norm(xj) <= p.x_max + MEMBERSHIP_TOL,
                "{at}: ||x_{j}||_inf = {} > {}",
                inf_norm(xj),
                p.x_max
            );
        }
        // Stability constraint: (12) x_N = 0 or (13) x_N in W.
        let x_n = xs.last().expect("nonempty");
        match p.w {
            None => assert!(inf_norm(x_n) <= 1e-6, "{at}: x_N = {x_n:?} != 0"),
            Some(w) => assert!(p.in_w(x_n), "{at}: x_N = {x_n:?} not in |x| <= {w}"),
        }
        // Local mode exactly when x is in W (Algorithm 2), never for classical MPC.
        assert_eq!(
            mode == "local",
            p.in_w(&x),
            "{at}: mode {mode} with x = {x:?}"
        );
        tally.plans_checked += 1;

        // phi(x_k, pi_k) = sum_{j<N} L(x_j, v_j), from our rollout.
        let phi: f64 = (0..horizon).map(|j| p.stage(&xs[j], &plan_u[j])).sum();
        // The trace's phi, where given (`null` in mode `local`), is the same number.
        if let Some(phi_traced) = row["phi"].as_f64() {
            assert!(
                (phi - phi_traced).abs() <= 1e-9 * (1.0 + phi.abs()),
                "{at}: traced phi = {phi_traced}, ours {phi}"
            );
        } else {
            assert_eq!(mode, "local", "{at}: phi missing outside mode local");
        }
        if mode == "warm-start" || mode == "recomputed" {
            let (xp, up, phi_p) = prev
                .as_ref()
                .unwrap_or_else(|| panic!("{at}: {mode} without a previous plan"));
            let mu_l = mu * p.stage(xp, up);
            let slack = (phi_p - mu_l) - phi;
            tally.min_slack = tally.min_slack.min(slack);
            assert!(
                slack >= -1e-9 * (1.0 + phi_p.abs()),
                "{at} ({mode}): phi = {phi} > phi_prev - mu L = {phi_p} - {mu_l}"
            );
            tally.decreases_checked += 1;
        }
        prev = Some((x, u, phi));
    }
    std::fs::remove_dir_all(&dir).ok();
    eprintln!("{name}: {tally:?}");
    tally
}

fn ex1(w: Option<f64>) -> Problem {
    Problem {
        n: 2,
        u_max: 0.5,
        x_max: 1.0,
        w,
        f: example1,
    }
}

fn ex2() -> Problem {
    Problem {
        n: 1,
        u_max: 2.0,
        x_max: 2.5,
        w: Some(0.5),
        f: example2,
    }
}

#[test]
fn example1_classical_suboptimal_certificate_from_the_trace() {
    let t = check_trace("example1-classical-suboptimal", &ex1(None));
    // Nominal case (Section IV): the shifted plan closed by 0 is accepted after step 0.
    assert_eq!(t.decreases_checked, t.steps - 1, "{t:?}");
}

#[test]
fn example1_dual_suboptimal_certificate_from_the_trace() {
    let t = check_trace("example1-dual-suboptimal", &ex1(Some(0.225)));
    // The paper: x_3 in W, so steps 1 and 2 at least are outside W and must decrease.
    assert!(t.decreases_checked >= 2, "{t:?}");
}

#[test]
fn example2_disturbance_certificate_from_the_trace() {
    let t = check_trace("example2-disturbance", &ex2());
    assert!(t.decreases_checked >= 1, "{t:?}");
}

#[test]
fn example2_mismatch_certificate_from_the_trace() {
    let t = check_trace("example2-mismatch", &ex2());
    assert!(t.decreases_checked >= 1, "{t:?}");
}
