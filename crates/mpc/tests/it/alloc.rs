//! The warm-start (and local-law) step does not allocate: a counting global allocator
//! counts allocations made by this thread while stepping.
#![allow(clippy::unwrap_used, missing_docs)]

use feasible_model::Robot;
use feasible_mpc::examples::{example1_problem, example2_problem};
use feasible_mpc::robot_problem::{RobotProblem, robot_cases};
use feasible_mpc::{Controller, PredictionModel, SuboptimalMpc, SuboptimalOptions};
use feasible_testkit::count;
use feasible_vocab::StepMode;

fn run_counted<M: PredictionModel>(
    ctrl: &mut SuboptimalMpc<M>,
    model: &M,
    x0: &[f64],
    steps: usize,
) -> (usize, u64) {
    let n = x0.len();
    let mut x = [0.0f64; 4];
    let mut next = [0.0f64; 4];
    x[..n].copy_from_slice(x0);
    let mut u = [0.0f64; 4];
    // First step: finds the initial plan (allocates inside the solver).
    let r = ctrl.step(&x[..n]).unwrap();
    let m = r.control.len();
    u[..m].copy_from_slice(&r.control);
    model.step(&x[..n], &u[..m], &mut next[..n]);
    x[..n].copy_from_slice(&next[..n]);
    let mut warm = 0;
    let mut allocs = 0;
    for _ in 0..steps {
        let (mode, a) = count(|| {
            let r = ctrl.step(&x[..n]).unwrap();
            u[..m].copy_from_slice(&r.control);
            r.mode
        });
        assert!(
            matches!(mode, StepMode::WarmStart | StepMode::Local),
            "mode {mode:?}"
        );
        if mode == StepMode::WarmStart {
            warm += 1;
        }
        allocs += a;
        model.step(&x[..n], &u[..m], &mut next[..n]);
        x[..n].copy_from_slice(&next[..n]);
    }
    (warm, allocs)
}

#[test]
fn warm_start_steps_do_not_allocate() {
    // The counter itself works: a fresh Vec is one allocation.
    let (v, a) = count(|| vec![1u8; 16]);
    assert_eq!((v.len(), a), (16, 1));
    // Algorithm 1 (classical) on Example 1: every nominal step after the first is a warm start.
    let p = example1_problem(false).unwrap();
    let model = p.model.clone();
    let opts = SuboptimalOptions {
        mu: 1.0,
        ..SuboptimalOptions::default()
    };
    let mut c = SuboptimalMpc::new_linear(p, opts.clone()).unwrap();
    let (warm, allocs) = run_counted(&mut c, &model, &[1.0, 1.0], 200);
    assert_eq!(warm, 200);
    assert_eq!(allocs, 0, "allocations on the warm-start path");

    // Algorithm 2 (dual-mode) on Example 1: warm starts, then the local law.
    let p = example1_problem(true).unwrap();
    let mut c = SuboptimalMpc::new_linear(p, opts).unwrap();
    let (warm, allocs) = run_counted(&mut c, &model, &[1.0, 1.0], 200);
    assert!(warm >= 1);
    assert_eq!(allocs, 0, "allocations on the warm-start/local path");

    // Algorithm 2 with the nonlinear model of Example 2 (nominal, from x0 = 1).
    let p = example2_problem();
    let model2 = p.model;
    let mut c = SuboptimalMpc::new_nonlinear(
        p,
        SuboptimalOptions {
            mu: 0.1,
            ..SuboptimalOptions::default()
        },
    )
    .unwrap();
    let (_, allocs) = run_counted(&mut c, &model2, &[1.0], 100);
    assert_eq!(
        allocs, 0,
        "allocations on the nonlinear warm-start/local path"
    );
}

#[test]
fn arm7_warm_start_steps_do_not_allocate() {
    // The arm7 problem of scenarios/arm7-reach-push.toml: n = 14, m = 7, N = 20, Appendix
    // ellipsoid. 1000 counted steps on the nominal linear model; whenever the state has
    // settled in W (5 local steps in a row) it is sent back to a start outside W with an
    // uncounted restart (a clarabel solve), so that most counted steps are warm starts.
    let case = robot_cases()
        .into_iter()
        .find(|c| c.name == "arm7")
        .unwrap();
    let path = format!("{}/../../robots/{}", env!("CARGO_MANIFEST_DIR"), case.urdf);
    let p = RobotProblem::new(&case, &Robot::from_urdf_file(path).unwrap()).unwrap();
    let horizon = 20;
    let model = p.model.clone();
    let (n, m) = (model.nx(), model.nu());
    assert_eq!((n, m), (14, 7));
    let opts = SuboptimalOptions {
        mu: 0.1,
        ..SuboptimalOptions::default()
    };
    let mut c = SuboptimalMpc::new_linear(p.dual_mode(horizon), opts).unwrap();
    // A start from which x_N in W is reachable in N steps (a quarter of the scenario's
    // initial offset).
    let x0: Vec<f64> = p.x_init.iter().map(|v| 0.25 * v).collect();
    assert_ne!(c.step(&x0).unwrap().mode, StepMode::Failed);
    let mut x = x0.clone();
    let mut next = vec![0.0; n];
    let mut u = vec![0.0; m];
    let (mut warm, mut allocs, mut local_run, mut counted) = (0, 0, 0, 0);
    u.copy_from_slice(&c.step(&x).unwrap().control);
    while counted < 1000 {
        model.step(&x, &u, &mut next);
        x.copy_from_slice(&next);
        if local_run >= 5 {
            // Uncounted restart from x0.
            c.reset();
            x.copy_from_slice(&x0);
            u.copy_from_slice(&c.step(&x).unwrap().control);
            local_run = 0;
            continue;
        }
        let (mode, a) = count(|| {
            let r = c.step(&x).unwrap();
            u.copy_from_slice(&r.control);
            r.mode
        });
        counted += 1;
        assert!(
            matches!(mode, StepMode::WarmStart | StepMode::Local),
            "mode {mode:?}"
        );
        if mode == StepMode::WarmStart {
            warm += 1;
            local_run = 0;
        } else {
            local_run += 1;
        }
        allocs += a;
    }
    assert!(warm >= 500, "only {warm} warm-start steps");
    assert_eq!(allocs, 0, "allocations on the arm7 warm-start/local path");
}

#[test]
fn solver_free_candidate_steps_do_not_allocate() {
    // Example 1, dual-mode, a pulse after step 1 breaks the shifted plan (as in
    // tests/disturbed.rs); the candidates C1/C2 are tried before clarabel. Every step
    // that settles without a solver (solver_iterations == 0) is counted: none allocates.
    let p = example1_problem(true).unwrap();
    let model = p.model.clone();
    let opts = SuboptimalOptions {
        mu: 0.5,
        ..SuboptimalOptions::default()
    };
    let mut c = SuboptimalMpc::new_linear(p, opts).unwrap();
    let mut x = [1.0, 1.0];
    let mut next = [0.0; 2];
    let (mut candidate_steps, mut allocs) = (0, 0);
    for k in 0..30 {
        let ((mode, iters, u0), a) = count(|| {
            let r = c.step(&x).unwrap();
            (r.mode, r.solver_iterations, r.control[0])
        });
        if k > 0 && iters == 0 {
            allocs += a;
            if matches!(mode, StepMode::Recomputed | StepMode::Restarted) {
                candidate_steps += 1;
            }
        }
        model.step(&x, &[u0], &mut next);
        x = next;
        if k == 1 {
            x[0] -= 0.05;
            x[1] += 0.03;
        }
    }
    assert!(candidate_steps >= 1, "the pulse was settled by a candidate");
    assert_eq!(allocs, 0, "allocations on solver-free steps");
}

#[test]
fn repaired_candidate_at_time_zero_does_not_allocate() {
    // feasible bench's arm7 start (N = 20, s0 = 1/2): the local-law rollout ends outside W
    // and its terminal repair is the plan (tests/candidate_repair.rs), so the time-0
    // restart settles without clarabel. That step, after a reset, allocates nothing.
    let case = robot_cases()
        .into_iter()
        .find(|c| c.name == "arm7")
        .unwrap();
    let path = format!("{}/../../robots/{}", env!("CARGO_MANIFEST_DIR"), case.urdf);
    let p = RobotProblem::new(&case, &Robot::from_urdf_file(path).unwrap()).unwrap();
    let mut c = SuboptimalMpc::new_linear(p.dual_mode(20), SuboptimalOptions::default()).unwrap();
    let x0: Vec<f64> = p.x_init.iter().map(|v| 0.5 * v).collect();
    let _ = c.step(&x0).unwrap();
    for _ in 0..10 {
        c.reset();
        let ((mode, iters), a) = count(|| {
            let r = c.step(&x0).unwrap();
            (r.mode, r.solver_iterations)
        });
        assert_eq!((mode, iters), (StepMode::Restarted, 0));
        assert_eq!(a, 0, "allocations on the repaired time-0 step");
    }
}

/// The tracking controller on arm7 (computed torque, RNEA and CRBA at every step): its
/// warm-start and local steps do not allocate. The plant is the controller's own double
/// integrator driven by the planned acceleration, so that after the first solves every
/// step is a warm start or local (the nominal case).
#[test]
fn arm7_tracking_warm_start_and_local_steps_do_not_allocate() {
    use feasible_mpc::tracking::{JointBox, RobotTracking, RobotTrackingOptions};
    let robot = Robot::from_urdf_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../robots/arm7.urdf"
    ))
    .unwrap()
    .lock(&[("finger_left", 0.02)])
    .unwrap();
    let m = robot.dof();
    let params = robot.nominal_parameters();
    let mut qw = nalgebra::DMatrix::zeros(2 * m, 2 * m);
    for i in 0..m {
        qw[(i, i)] = 100.0;
        qw[(m + i, m + i)] = 1.0;
    }
    let r = nalgebra::DMatrix::identity(m, m) * 0.01;
    let target = [0.0, 0.5, 0.0, -1.2, 0.0, 0.9, 0.0];
    let opts = RobotTrackingOptions {
        // The estimate would chase the difference between the robot and its double
        // integrator here, where the "plant" is the double integrator itself.
        disturbance_gain: 0.0,
        ..RobotTrackingOptions::default()
    };
    let mut ctrl = RobotTracking::new(
        &robot,
        &params,
        0.01,
        20,
        &JointBox::of(&robot),
        &qw,
        &r,
        &target,
        &[],
        opts,
    )
    .unwrap();
    let dt = 0.01;
    let mut x = [0.0f64; 14];
    x[..m].copy_from_slice(&target);
    x[1] -= 0.05;
    let mut counted = 0;
    let mut allocs = 0;
    for k in 0..200 {
        let (out, a) = count(|| {
            let rep = ctrl.step(&x).unwrap();
            let mut v = [0.0f64; 7];
            v.copy_from_slice(&rep.plan[..7]);
            (rep.mode, rep.solver_iterations, v)
        });
        let (mode, iterations, v) = out;
        // A warm start kept after a solve that was not cheaper ran clarabel (which
        // allocates): only the solver-free steps are counted.
        if k >= 5 && iterations == 0 && matches!(mode, StepMode::WarmStart | StepMode::Local) {
            counted += 1;
            allocs += a;
        }
        for i in 0..m {
            x[i] += dt * x[m + i] + 0.5 * dt * dt * v[i];
            x[m + i] += dt * v[i];
        }
    }
    assert!(counted >= 150, "only {counted} warm-start/local steps");
    assert_eq!(allocs, 0, "{allocs} allocations in {counted} steps");
}

#[test]
fn riccati_recompute_steps_do_not_allocate() {
    // arm7, N = 10, candidates off: the time-0 restart and a recompute after a kick on the
    // last joint velocity, each settled by the Riccati solver without the clarabel fallback
    // (checked). Three runs, every one counted: the Riccati solver's buffers are all
    // allocated at construction, so even the first solve allocates nothing.
    let case = robot_cases()
        .into_iter()
        .find(|c| c.name == "arm7")
        .unwrap();
    let path = format!("{}/../../robots/{}", env!("CARGO_MANIFEST_DIR"), case.urdf);
    let p = RobotProblem::new(&case, &Robot::from_urdf_file(path).unwrap()).unwrap();
    let model = p.model.clone();
    let n = model.nx();
    for early in [false, true] {
        let opts = SuboptimalOptions {
            mu: 0.1,
            candidates: false,
            fast_solve: early,
            early_stop: early,
            ..SuboptimalOptions::default()
        };
        let mut c = SuboptimalMpc::new_linear(p.dual_mode(10), opts).unwrap();
        let x0: Vec<f64> = p.x_init.iter().map(|v| 0.25 * v).collect();
        let mut x1 = vec![0.0; n];
        for _ in 0..3 {
            c.reset();
            let ((mode0, fb0, u0), a0) = count(|| {
                let r = c.step(&x0).unwrap();
                (r.mode, r.fallback_solve, r.control.clone())
            });
            model.step(&x0, &u0, &mut x1);
            x1[n - 1] += 1.0;
            let ((mode1, fb1, it1), a1) = count(|| {
                let r = c.step(&x1).unwrap();
                (r.mode, r.fallback_solve, r.solver_iterations)
            });
            assert_eq!((mode0, mode1), (StepMode::Restarted, StepMode::Recomputed));
            assert!(!fb0 && !fb1 && it1 > 0);
            // The clone of the control is the one allocation of the first closure.
            assert_eq!((a0, a1), (1, 0), "allocations (early = {early})");
        }
    }
}
