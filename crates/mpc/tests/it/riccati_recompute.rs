//! The recompute on the Riccati interior-point solver (`SuboptimalOptions::solver`): the
//! same plan as clarabel's, the early acceptance, the budget and the clarabel fallback.
#![allow(clippy::unwrap_used, missing_docs)]

use crate::common::arm7;
use std::time::Duration;

use feasible_mpc::robot_problem::RobotProblem;
use feasible_mpc::{
    Controller, PredictionModel, RecomputeSolver, StepReport, SuboptimalMpc, SuboptimalOptions,
};
use feasible_vocab::StepMode;

fn opts(solver: RecomputeSolver) -> SuboptimalOptions {
    SuboptimalOptions {
        mu: 0.1,
        // Candidates off, so that every recompute reaches a solver.
        candidates: false,
        solver,
        ..SuboptimalOptions::default()
    }
}

/// The time-0 restart from a quarter of the bench's initial state, then a push of 1 on the
/// last joint velocity (a recompute with the decrease constraint); both reports.
fn restart_then_push(
    c: &mut SuboptimalMpc<feasible_mpc::LinearModel>,
    rp: &RobotProblem,
) -> [StepReport; 2] {
    let p = c.problem().clone();
    let x0: Vec<f64> = rp.x_init.iter().map(|v| 0.25 * v).collect();
    let r0 = c.step(&x0).unwrap().clone();
    let n = p.nx();
    let mut x1 = vec![0.0; n];
    p.model.step(&x0, &r0.control, &mut x1);
    x1[n - 1] += 1.0;
    let r1 = c.step(&x1).unwrap().clone();
    [r0, r1]
}

#[test]
fn riccati_and_clarabel_recompute_the_same_plan() {
    // Both minimise the same strictly convex proximity objective over the same feasible
    // set, so the minimiser is unique; the solvers stop at relative tolerances 1e-9
    // (Riccati) and 1e-8 (clarabel), so the plans agree to about the square root of that
    // times the plan's scale (interior-point iterates approach an active bound as sqrt(mu)).
    let rp = arm7();
    let p = rp.dual_mode(10);
    let mut ric = SuboptimalMpc::new_linear(p.clone(), opts(RecomputeSolver::Riccati)).unwrap();
    let mut cla = SuboptimalMpc::new_linear(p.clone(), opts(RecomputeSolver::Clarabel)).unwrap();
    let a = restart_then_push(&mut ric, &rp);
    let b = restart_then_push(&mut cla, &rp);
    for (ra, rb) in a.iter().zip(&b) {
        assert_eq!(ra.mode, rb.mode);
        assert!(
            matches!(ra.mode, StepMode::Restarted | StepMode::Recomputed),
            "{:?}",
            ra.mode
        );
        assert!(ra.solver_iterations > 0 && !ra.fallback_solve && !ra.over_budget);
        let scale = rb.plan.iter().fold(1.0f64, |s, v| s.max(v.abs()));
        let gap = ra
            .plan
            .iter()
            .zip(&rb.plan)
            .fold(0.0f64, |g, (x, y)| g.max((x - y).abs()));
        assert!(gap <= 1e-4 * scale, "plans differ by {gap} (scale {scale})");
        let e = p.evaluate(
            &ra.predicted[..p.nx()],
            &ra.plan,
            &mut vec![0.0; ra.predicted.len()],
        );
        assert!(e.feasible, "{e:?}");
    }
    // The push is recomputed with the decrease met (the certificate holds).
    assert_eq!(a[1].mode, StepMode::Recomputed);
    assert!(a[1].certificate);
}

#[test]
fn early_acceptance_stops_at_a_checked_plan_in_fewer_newton_steps() {
    let rp = arm7();
    let p = rp.dual_mode(10);
    let exact = restart_then_push(
        &mut SuboptimalMpc::new_linear(p.clone(), opts(RecomputeSolver::Riccati)).unwrap(),
        &rp,
    );
    let early_opts = SuboptimalOptions {
        fast_solve: true,
        early_stop: true,
        ..opts(RecomputeSolver::Riccati)
    };
    let mut c = SuboptimalMpc::new_linear(p.clone(), early_opts).unwrap();
    let early = restart_then_push(&mut c, &rp);
    for (e, x) in early.iter().zip(&exact) {
        assert_eq!(e.mode, x.mode);
        assert!(!e.fallback_solve);
        assert!(
            e.solver_iterations < x.solver_iterations,
            "early {} against {} Newton steps",
            e.solver_iterations,
            x.solver_iterations
        );
        // Accepted only after the plan check on the model, repeated here.
        let ev = p.evaluate(
            &e.predicted[..p.nx()],
            &e.plan,
            &mut vec![0.0; e.predicted.len()],
        );
        assert!(ev.feasible, "{ev:?}");
    }
    assert!(early[1].certificate);
}

#[test]
fn a_spent_budget_cuts_the_decrease_search_but_not_the_only_restart() {
    // A budget of 1 ns is spent before the first Newton step of any solve.
    let rp = arm7();
    let p = rp.dual_mode(10);
    let o = SuboptimalOptions {
        budget: Some(Duration::from_nanos(1)),
        ..opts(RecomputeSolver::Riccati)
    };
    let mut c = SuboptimalMpc::new_linear(p.clone(), o).unwrap();
    let [r0, r1] = restart_then_push(&mut c, &rp);
    // Time 0: no plan exists, so the restart is solved to its end (on the Riccati solver,
    // no clarabel fallback), past the budget, and flagged.
    assert_eq!(r0.mode, StepMode::Restarted);
    assert!(r0.over_budget && !r0.fallback_solve);
    assert!(r0.solver_iterations > 0);
    // After the push the shifted plan misses the decrease (candidates are off, so it is
    // not kept as a spare): the decrease search gets no Newton step and asks no clarabel
    // solve; the restart then runs to its end again, as the only way to a plan.
    assert_eq!(r1.mode, StepMode::Restarted);
    assert!(r1.over_budget && !r1.fallback_solve);
    assert!(r1.solver_iterations > 0);
    let n = p.nx();
    let mut x1 = vec![0.0; n];
    let x0: Vec<f64> = rp.x_init.iter().map(|v| 0.25 * v).collect();
    p.model.step(&x0, &r0.control, &mut x1);
    x1[n - 1] += 1.0;
    for (x, r) in [(&x0, &r0), (&x1, &r1)] {
        let e = p.evaluate(x, &r.plan, &mut vec![0.0; r.predicted.len()]);
        assert!(e.feasible, "{e:?}");
    }
}

#[test]
fn a_riccati_solve_stopped_by_its_cap_falls_back_to_clarabel() {
    // Two Newton steps do not reach a plan that passes the check at the time-0 restart
    // (the exact solve takes more, see the test above); clarabel is then asked, with the
    // same cap, and the report says so.
    let rp = arm7();
    let p = rp.dual_mode(10);
    let o = SuboptimalOptions {
        max_solver_iterations: 2,
        ..opts(RecomputeSolver::Riccati)
    };
    let mut c = SuboptimalMpc::new_linear(p.clone(), o).unwrap();
    let x0: Vec<f64> = rp.x_init.iter().map(|v| 0.25 * v).collect();
    let r = c.step(&x0).unwrap();
    assert!(r.fallback_solve && !r.over_budget);
    assert!(r.solver_iterations > 2, "{}", r.solver_iterations);
}
