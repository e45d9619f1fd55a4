//! Local steps without the plan check (`MpcProblem::local_plans_certified`) and the early
//! stop of the fast clarabel solve (`SuboptimalOptions::early_stop`).
#![allow(clippy::unwrap_used, missing_docs)]

use crate::common::arm7;
use feasible_mpc::qp::{Accuracy, ConicMpc, ConicSpec, Objective};
use feasible_mpc::{Controller, SuboptimalMpc, SuboptimalOptions, Terminal, TerminalSet};
use feasible_vocab::StepMode;
use nalgebra::DMatrix;

#[test]
fn certification_follows_invariance() {
    let rp = arm7();
    // The design's LQR law: P - A_cl'PA_cl = Q + K'RK (Lyapunov / Riccati), positive
    // definite, so W is strictly invariant.
    assert!(rp.dual_mode(5).local_plans_certified());
    // K = 0 leaves the arm's A, which has eigenvalues at 1 (positions integrate
    // velocities), so P - A'PA cannot be positive definite: not invariant, not certified.
    let mut q = rp.dual_mode(5);
    if let Terminal::Set { k, .. } = &mut q.terminal {
        *k = DMatrix::zeros(k.nrows(), k.ncols());
    }
    assert!(!q.local_plans_certified());
    // Classical MPC has no local mode.
    assert!(!rp.classical(5).local_plans_certified());
}

#[test]
fn skipped_check_reports_what_the_full_check_computes() {
    let rp = arm7();
    let p = rp.dual_mode(10);
    let mut c = SuboptimalMpc::new_linear(p.clone(), SuboptimalOptions::default()).unwrap();
    assert!(c.local_check_skipped());
    let Some(TerminalSet::Ellipsoid { p: pm, alpha }) = p.terminal.set() else {
        panic!("ellipsoid expected")
    };
    let n = p.nx();
    // States on rays through W at levels up to 1 (the boundary included), deterministic.
    let mut seed = 12345u64;
    let mut next = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    for i in 0..40 {
        let mut x: Vec<f64> = (0..n).map(|_| next()).collect();
        let level = feasible_mpc::cost::quad_form(pm, &x) / alpha;
        let target = if i == 0 {
            1.0
        } else {
            (i as f64 / 40.0).max(1e-3)
        };
        x.iter_mut().for_each(|v| *v *= (target / level).sqrt());
        c.reset();
        let r = c.step(&x).unwrap().clone();
        assert_eq!(r.mode, StepMode::Local);
        // The independent computation: the full check of the reported plan.
        let e = p.check_rolled(&r.plan, &r.predicted);
        assert!(e.feasible, "state {i}: {e:?}");
        assert_eq!(r.phi, e.phi, "state {i}");
        assert_eq!(r.violation, e.violation, "state {i}");
        assert_eq!(r.terminal_level, e.terminal_level, "state {i}");
        // And the plan is the rollout of the local law on the model, up to the rounding of
        // (A - BK) x against A x + B (-K x); the applied control is -K x bit for bit.
        let mut plan = vec![0.0; r.plan.len()];
        let mut states = vec![0.0; r.predicted.len()];
        p.local_law_plan(&x, &mut plan, &mut states);
        assert_eq!(plan[..p.nu()], r.control[..]);
        let scale = plan
            .iter()
            .chain(&states)
            .fold(1e-300_f64, |a, v| a.max(v.abs()));
        for (a, b) in plan
            .iter()
            .zip(&r.plan)
            .chain(states.iter().zip(&r.predicted))
        {
            assert!((a - b).abs() <= 1e-12 * scale, "state {i}: {a} vs {b}");
        }
    }
}

#[test]
fn saturated_local_plan_gets_the_full_check() {
    // W scaled 1e6 times: from its boundary the local law saturates, the rollout leaves
    // the linear closed loop, and the certified evaluation must hand over to the full
    // check (the reported phi, violation and level are then the full check's).
    let rp = arm7();
    let mut p = rp.dual_mode(10);
    if let Terminal::Set {
        set: TerminalSet::Ellipsoid { alpha, .. },
        ..
    } = &mut p.terminal
    {
        *alpha *= 1e6;
    }
    let mut c = SuboptimalMpc::new_linear(p.clone(), SuboptimalOptions::default()).unwrap();
    assert!(c.local_check_skipped());
    let Some(TerminalSet::Ellipsoid { p: pm, alpha }) = p.terminal.set() else {
        panic!("ellipsoid expected")
    };
    let mut x = rp.x_init.clone();
    let level = feasible_mpc::cost::quad_form(pm, &x) / alpha;
    x.iter_mut().for_each(|v| *v *= (0.999 / level).sqrt());
    let r = c.step(&x).unwrap().clone();
    assert_eq!(r.mode, StepMode::Local);
    assert!(
        p.bounds.saturates(&r.plan[..p.nu()])
            || r.plan.chunks(p.nu()).any(|u| p.bounds.saturates(u))
    );
    let e = p.check_rolled(&r.plan, &r.predicted);
    assert_eq!(
        (r.phi, r.violation, r.terminal_level),
        (e.phi, e.violation, e.terminal_level)
    );
}

fn early_spec(decrease: bool) -> ConicSpec {
    ConicSpec {
        objective: Objective::Proximity,
        decrease,
        stay_in_set_from: None,
        max_iter: 100,
        accuracy: Accuracy::Fast,
    }
}

#[test]
fn early_stop_returns_the_iterate_and_can_be_turned_off() {
    let rp = arm7();
    let p = rp.dual_mode(10);
    let n = p.nx();
    let m = p.nu();
    let mut q = ConicMpc::new(
        &p.model,
        &p.cost,
        &p.bounds,
        &p.terminal,
        10,
        early_spec(false),
    )
    .unwrap();
    let x0: Vec<f64> = rp.x_init.iter().map(|v| 0.25 * v).collect();
    let mut guess = vec![0.0; 10 * m];
    let mut states = vec![0.0; 11 * n];
    p.local_law_plan(&x0, &mut guess, &mut states);
    let mut full = vec![0.0; 10 * m];
    let o_full = q.solve(&x0, &guess, None, &mut full);
    assert!(o_full.solved && !o_full.early);
    // A tolerance no iterate misses stops at the first iteration allowed.
    q.set_early_stop(Some(1e30));
    let mut plan = vec![0.0; 10 * m];
    let o = q.solve(&x0, &guess, None, &mut plan);
    assert!(o.solved && o.early);
    assert_eq!(o.iterations, feasible_mpc::qp::EARLY_MIN_ITER);
    assert!(o.iterations < o_full.iterations);
    // Off again: the same solve as before, bit for bit.
    q.set_early_stop(None);
    let mut again = vec![0.0; 10 * m];
    let o2 = q.solve(&x0, &guess, None, &mut again);
    assert!(!o2.early);
    assert_eq!((o2.iterations, &again), (o_full.iterations, &full));
}

#[test]
fn early_stop_plans_are_checked_before_acceptance() {
    // Time-0 restart and a recompute after a push, arm7 N = 10, candidates off so clarabel
    // runs: with the early stop the accepted plans pass the full check (re-run here on the
    // report) and an early plan was checked at each solve.
    let rp = arm7();
    let p = rp.dual_mode(10);
    let opts = SuboptimalOptions {
        mu: 0.1,
        candidates: false,
        fast_solve: true,
        early_stop: true,
        solver: feasible_mpc::RecomputeSolver::Clarabel,
        ..SuboptimalOptions::default()
    };
    let mut c = SuboptimalMpc::new_linear(p.clone(), opts).unwrap();
    let x0: Vec<f64> = rp.x_init.iter().map(|v| 0.25 * v).collect();
    let r0 = c.step(&x0).unwrap().clone();
    assert_eq!(r0.mode, StepMode::Restarted);
    assert!(r0.solver_iterations > 0);
    let e0 = p.evaluate(&x0, &r0.plan, &mut vec![0.0; r0.predicted.len()]);
    assert!(e0.feasible, "{e0:?}");
    let (checked, passed) = c.early_stop_counts();
    assert!(checked >= 1 && passed <= checked);
    let n = p.nx();
    let mut x1 = vec![0.0; n];
    feasible_mpc::PredictionModel::step(&p.model, &x0, &r0.control, &mut x1);
    x1[n - 1] += 1.0;
    let r1 = c.step(&x1).unwrap().clone();
    assert_ne!(r1.mode, StepMode::Failed);
    let e1 = p.evaluate(&x1, &r1.plan, &mut vec![0.0; r1.predicted.len()]);
    assert!(e1.feasible, "{e1:?}");
    if r1.mode == StepMode::Recomputed {
        assert!(r1.certificate && r1.phi <= r0.phi - 0.1 * p.stage_cost(&x0, &r0.control) + 1e-6);
    }
    assert!(c.early_stop_counts().0 > checked);
}
