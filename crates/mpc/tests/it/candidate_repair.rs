//! The solver-free candidates with the terminal repair (`SuboptimalOptions::candidates`):
//! at `feasible bench`'s arm7 starting state the local-law rollout ends outside `W` with
//! every other constraint met, and the minimum-norm input correction of its `x_N` gives a
//! feasible plan without clarabel. Checked here with the test's own rollout of `(A, B)`.
#![allow(clippy::unwrap_used, missing_docs)]

use crate::common::arm7;
use feasible_mpc::controller::{EARLY_REPAIR_LEVEL, EARLY_REPAIR_MAX_LEVEL};
use feasible_mpc::robot_problem::RobotProblem;
use feasible_mpc::{Controller, SuboptimalMpc, SuboptimalOptions, Terminal, TerminalSet};
use feasible_vocab::StepMode;
use nalgebra::{DMatrix, DVector};

const N: usize = 20;

/// `x' P x / alpha`.
fn level(p: &DMatrix<f64>, alpha: f64, x: &DVector<f64>) -> f64 {
    (x.transpose() * p * x)[(0, 0)] / alpha
}

/// The test's own rollout of `plan` (stage-major) on `x+ = A x + B u`: every state.
fn rollout(rp: &RobotProblem, x0: &DVector<f64>, plan: &[f64]) -> Vec<DVector<f64>> {
    let (a, b) = (rp.model.a(), rp.model.b());
    let m = b.ncols();
    let mut xs = vec![x0.clone()];
    for u in plan.chunks(m) {
        let next = a * xs.last().unwrap() + b * DVector::from_column_slice(u);
        xs.push(next);
    }
    xs
}

#[test]
fn time_zero_plan_of_the_bench_start_needs_no_solver() {
    let rp = arm7();
    let problem = rp.dual_mode(N);
    let Terminal::Set {
        set: TerminalSet::Ellipsoid { p, alpha },
        k,
    } = &problem.terminal
    else {
        panic!("arm7 dual mode has an ellipsoid W")
    };
    let bounds = &problem.bounds;
    // feasible bench's start for arm7 N = 20: s0 = 1/2 of (q_init - q*, 0).
    let x0 = DVector::from_iterator(rp.x_init.len(), rp.x_init.iter().map(|v| 0.5 * v));

    // The unsaturated local law -K x from x0, rolled out by the test: no input reaches its
    // box, but x_N is outside W (level > 1), so the plain candidate fails the terminal
    // constraint and, without the repair, the step would need clarabel. Its level is
    // beyond EARLY_REPAIR_MAX_LEVEL, the limit of the early-plan repair: the candidate
    // repair has no such limit (the check decides).
    let (a, b) = (rp.model.a(), rp.model.b());
    let mut x = x0.clone();
    for _ in 0..N {
        let u = -(k * &x);
        for (i, ui) in u.iter().enumerate() {
            assert!(
                *ui < bounds.u_max[i] && *ui > bounds.u_min[i],
                "u_{i} = {ui}"
            );
        }
        x = a * &x + b * u;
    }
    let law_level = level(p, *alpha, &x);
    assert!(
        law_level > EARLY_REPAIR_MAX_LEVEL,
        "local-law x_N level {law_level}"
    );

    let mut c = SuboptimalMpc::new_linear(problem.clone(), SuboptimalOptions::default()).unwrap();
    let r = c.step(x0.as_slice()).unwrap();
    assert_eq!(r.mode, StepMode::Restarted);
    assert_eq!(r.solver_iterations, 0, "no clarabel solve");
    let plan = r.plan.clone();

    // The test's own check of the accepted plan: inputs and states in their boxes, x_N in W.
    let xs = rollout(&rp, &x0, &plan);
    for (j, u) in plan.chunks(bounds.u_max.len()).enumerate() {
        for (i, ui) in u.iter().enumerate() {
            assert!(
                *ui <= bounds.u_max[i] + 1e-9 && *ui >= bounds.u_min[i] - 1e-9,
                "u_{j},{i} = {ui}"
            );
        }
    }
    for (j, xj) in xs.iter().enumerate().skip(1) {
        for (i, v) in xj.iter().enumerate() {
            assert!(
                *v <= bounds.x_max[i] + 1e-9 && *v >= bounds.x_min[i] - 1e-9,
                "x_{j},{i} = {v}"
            );
        }
    }
    // Linear model: the correction du = -Γ'(ΓΓ')^{-1} (1 - s) x_N moves x_N to s x_N
    // exactly, so the level is s^2 * level = EARLY_REPAIR_LEVEL up to rounding.
    let end = level(p, *alpha, &xs[N]);
    assert!((end - EARLY_REPAIR_LEVEL).abs() < 1e-7, "x_N level {end}");
    // The controller's own report says the same.
    assert!((r.terminal_level - end).abs() < 1e-9);

    // Without the candidates the same step is clarabel's (the plain algorithm).
    let plain = SuboptimalOptions {
        candidates: false,
        ..SuboptimalOptions::default()
    };
    let mut c = SuboptimalMpc::new_linear(problem, plain).unwrap();
    let r = c.step(x0.as_slice()).unwrap();
    assert_eq!(r.mode, StepMode::Restarted);
    assert!(r.solver_iterations > 0);
}
