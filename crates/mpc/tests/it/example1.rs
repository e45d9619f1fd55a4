//! Example 1 of the paper (Section V): linear unstable plant, N = 5, |u| <= 0.5,
//! ||x||_inf <= 1, x0 = (1, 1), L = x'x + u'u.
#![allow(clippy::unwrap_used, missing_docs)]

use feasible_mpc::examples::{example1_model, example1_problem};
use feasible_mpc::lqr::{dlqr, norm_inf};
use feasible_mpc::{
    Controller, DualModeCost, OptimalMpc, PredictionModel, QuadraticCost, StepReport,
    SuboptimalMpc, SuboptimalOptions, TerminalSet,
};
use feasible_vocab::StepMode;

#[test]
fn lqr_gain_matches_paper_and_closed_loop_inf_norm_is_one() {
    // Paper, Example 1: h_L(x) = -Kx with K = [1.4216, -0.795] and ||A - BK||_inf = 1.
    let m = example1_model().unwrap();
    let c = QuadraticCost::identity(2, 1);
    let lqr = dlqr(m.a(), m.b(), c.q(), c.r()).unwrap();
    assert!((lqr.k[(0, 0)] - 1.4216).abs() < 5e-5, "K = {}", lqr.k);
    assert!((lqr.k[(0, 1)] + 0.795).abs() < 5e-4, "K = {}", lqr.k);
    let f = m.a() - m.b() * &lqr.k;
    // Row 2 of A - BK is [1, 0] whatever K is, so the norm is exactly 1 once row 1 sums below 1.
    assert!((norm_inf(&f) - 1.0).abs() < 1e-12);
}

fn simulate(ctrl: &mut dyn Controller, steps: usize) -> Vec<StepReport> {
    let model = example1_model().unwrap();
    let mut x = vec![1.0, 1.0];
    let mut out = Vec::new();
    for _ in 0..steps {
        let r = ctrl.step(&x).unwrap().clone();
        let mut next = vec![0.0; 2];
        model.step(&x, &r.control, &mut next);
        x = next;
        out.push(r);
    }
    out
}

fn states(reports: &[StepReport]) -> Vec<Vec<f64>> {
    reports.iter().map(|r| r.predicted[..2].to_vec()).collect()
}

fn check_run(name: &str, reports: &[StepReport], dual: bool) {
    let xs = states(reports);
    for (k, r) in reports.iter().enumerate() {
        assert!(r.mode != StepMode::Failed, "{name}: failed at {k}");
        assert!(
            r.control[0].abs() <= 0.5 + 1e-9,
            "{name}: |u_{k}| = {}",
            r.control[0]
        );
        if k > 0 {
            let xi = xs[k][0].abs().max(xs[k][1].abs());
            assert!(xi <= 1.0 + 1e-9, "{name}: ||x_{k}||_inf = {xi}");
        }
    }
    let last = xs.last().unwrap();
    assert!(
        last[0].abs() < 1e-6 && last[1].abs() < 1e-6,
        "{name}: x_end = {last:?}"
    );
    if dual {
        let w = TerminalSet::symmetric_box(&[0.225, 0.225]);
        // Paper: "x_3 in W in both versions".
        assert!(w.contains(&xs[3]), "{name}: x_3 = {:?} not in W", xs[3]);
    }
    let trace: Vec<String> = reports
        .iter()
        .take(8)
        .map(|r| {
            format!(
                "{}({:.3},{:.3};u={:.3})",
                r.mode.as_str(),
                r.predicted[0],
                r.predicted[1],
                r.control[0]
            )
        })
        .collect();
    eprintln!("{name}: {}", trace.join(" "));
}

#[test]
fn four_controllers_keep_constraints_and_reach_origin() {
    let opts = SuboptimalOptions {
        mu: 1.0,
        ..SuboptimalOptions::default()
    };
    let mut oc =
        OptimalMpc::new(example1_problem(false).unwrap(), DualModeCost::Exact, 100).unwrap();
    let mut od =
        OptimalMpc::new(example1_problem(true).unwrap(), DualModeCost::Exact, 100).unwrap();
    let mut sc = SuboptimalMpc::new_linear(example1_problem(false).unwrap(), opts.clone()).unwrap();
    let mut sd = SuboptimalMpc::new_linear(example1_problem(true).unwrap(), opts).unwrap();
    let steps = 40;
    let r_oc = simulate(&mut oc, steps);
    let r_od = simulate(&mut od, steps);
    let r_sc = simulate(&mut sc, steps);
    let r_sd = simulate(&mut sd, steps);
    check_run("optimal classical", &r_oc, false);
    check_run("optimal dual-mode", &r_od, true);
    check_run("suboptimal classical", &r_sc, false);
    check_run("suboptimal dual-mode", &r_sd, true);
    // Paper: "||x_3||_2 is considerably less for the suboptimal version than the optimal
    // version which does not cost x in W". (Our exact optimal dual-mode baseline does not
    // cost x in W either; the suboptimal plan is the one found at time 0, closest to the
    // local-law rollout.)
    let n3 = |r: &[StepReport]| r[3].predicted[0].hypot(r[3].predicted[1]);
    eprintln!(
        "||x_3||: optimal dual {:.4}, suboptimal dual {:.4}",
        n3(&r_od),
        n3(&r_sd)
    );
    assert!(n3(&r_sd) < n3(&r_od));
    for (name, rs) in [("oc", &r_oc), ("od", &r_od), ("sc", &r_sc), ("sd", &r_sd)] {
        let total: f64 = rs
            .iter()
            .map(|r| r.predicted[0].powi(2) + r.predicted[1].powi(2) + r.control[0].powi(2))
            .sum();
        eprintln!("{name}: closed-loop sum x'x + u'u over {steps} steps = {total:.4}");
    }
    // Nominal suboptimal runs: after the first step, the warm start is always accepted
    // (or the local law inside W), and the certificate holds (Section IV).
    for (name, rs) in [
        ("suboptimal classical", &r_sc),
        ("suboptimal dual-mode", &r_sd),
    ] {
        assert_eq!(rs[0].mode, StepMode::Restarted, "{name}");
        for r in &rs[1..] {
            assert!(
                matches!(r.mode, StepMode::WarmStart | StepMode::Local),
                "{name}: {:?} at {}",
                r.mode,
                r.k
            );
            assert!(r.certificate, "{name}: certificate at {}", r.k);
        }
    }
}

#[test]
fn improvement_step_lowers_cost_and_keeps_every_check() {
    // With an iteration budget the improvement step may replace the plan only by a cheaper
    // one that passes every check; the closed loop keeps the certificate at every step.
    let plain = SuboptimalOptions {
        mu: 1.0,
        ..SuboptimalOptions::default()
    };
    let improving = SuboptimalOptions {
        improve_iterations: 50,
        ..plain.clone()
    };
    for dual in [false, true] {
        let mut a =
            SuboptimalMpc::new_linear(example1_problem(dual).unwrap(), plain.clone()).unwrap();
        let mut b =
            SuboptimalMpc::new_linear(example1_problem(dual).unwrap(), improving.clone()).unwrap();
        let ra = simulate(&mut a, 30);
        let rb = simulate(&mut b, 30);
        check_run(
            if dual {
                "improved dual-mode"
            } else {
                "improved classical"
            },
            &rb,
            dual,
        );
        assert!(
            rb[0].phi <= ra[0].phi + 1e-9,
            "improved {} vs plain {}",
            rb[0].phi,
            ra[0].phi
        );
        assert!(rb.iter().any(|r| r.improved));
        for r in &rb[1..] {
            assert!(r.certificate && r.violation <= 1e-7, "k={}", r.k);
        }
    }
}

#[test]
fn infeasible_state_fails_with_the_declared_saturated_fallback() {
    // x0 = (5, 5) violates ||x||_inf <= 1 after one step whatever |u| <= 0.5 does
    // (x_1 = (2*5 - 0.96*5 + u, 5)): no feasible plan, so the step reports `failed` and
    // applies the saturated fallback.
    let mut c = SuboptimalMpc::new_linear(
        example1_problem(true).unwrap(),
        SuboptimalOptions::default(),
    )
    .unwrap();
    let r = c.step(&[5.0, 5.0]).unwrap();
    assert_eq!(r.mode, StepMode::Failed);
    assert!(r.control[0].abs() <= 0.5);
    assert!(r.violation > 1.0);
    // Wrong dimension is an error, not a status.
    assert!(c.step(&[1.0]).is_err());
}
