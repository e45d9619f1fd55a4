//! criterion benchmarks of the controller paths (planar2 and arm7, ZOH linear models):
//! the suboptimal warm-start step, the suboptimal recompute (one clarabel solve with the
//! cost-decrease cone, fast and exact; and a step settled by a solver-free candidate), the
//! optimal dual-mode step, and the terminal-set computation.
//!
//! `cargo bench -p feasible-mpc --bench mpc_step` (release). Figures and the machine are in
//! BENCHMARKS.md; `feasible bench` prints the side-by-side comparison.
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use feasible_model::Robot;
use feasible_mpc::robot_problem::{RobotProblem, robot_cases};
use feasible_mpc::{
    Controller, DualModeCost, LinearModel, OptimalMpc, PredictionModel, SuboptimalMpc,
    SuboptimalOptions, design_terminal,
};
use feasible_vocab::{StepMode, TerminalKind};

/// (name, horizon) pairs benchmarked: the small planar arm and the 7-joint arm at N = 20.
const CASES: [(&str, usize); 2] = [("planar2", 10), ("arm7", 20)];

fn problem(name: &str) -> RobotProblem {
    let case = robot_cases()
        .into_iter()
        .find(|c| c.name == name)
        .expect("known robot");
    let path = format!("{}/../../robots/{}", env!("CARGO_MANIFEST_DIR"), case.urdf);
    let robot = Robot::from_urdf_file(&path).expect("robot URDF");
    RobotProblem::new(&case, &robot).expect("robot problem")
}

fn controller(p: &RobotProblem, horizon: usize) -> SuboptimalMpc<LinearModel> {
    with_options(p, horizon, true, true, false)
}

fn with_options(
    p: &RobotProblem,
    horizon: usize,
    candidates: bool,
    fast_solve: bool,
    early_stop: bool,
) -> SuboptimalMpc<LinearModel> {
    let opts = SuboptimalOptions {
        mu: 0.1,
        candidates,
        fast_solve,
        early_stop,
        ..SuboptimalOptions::default()
    };
    SuboptimalMpc::new_linear(p.dual_mode(horizon), opts).expect("controller")
}

/// An initial state with a feasible plan: the largest `2^-k (q_init - q*, 0)`.
fn feasible_start(p: &RobotProblem, c: &mut SuboptimalMpc<LinearModel>) -> Vec<f64> {
    let mut s = 1.0;
    loop {
        let x: Vec<f64> = p.x_init.iter().map(|v| s * v).collect();
        c.reset();
        if c.step(&x).expect("step").mode != StepMode::Failed || s < 1e-3 {
            c.reset();
            return x;
        }
        s *= 0.5;
    }
}

fn warm_start(crit: &mut Criterion) {
    for (name, horizon) in CASES {
        let p = problem(name);
        let mut c = controller(&p, horizon);
        let x0 = feasible_start(&p, &mut c);
        let n = p.model.nx();
        crit.bench_function(&format!("warm_start_step/{name}/N{horizon}"), |bch| {
            bch.iter_custom(|iters| {
                // Nominal closed loop on the model: every step after the first is a warm
                // start until the state enters W; then restart (untimed) from x0.
                let mut total = Duration::ZERO;
                let mut x = x0.clone();
                let mut next = vec![0.0; n];
                let mut timed = 0;
                c.reset();
                let u0 = c.step(&x).expect("step").control.clone();
                p.model.step(&x, &u0, &mut next);
                x.copy_from_slice(&next);
                while timed < iters {
                    let t0 = Instant::now();
                    let r = c.step(black_box(&x)).expect("step");
                    let dt = t0.elapsed();
                    if r.mode == StepMode::WarmStart {
                        total += dt;
                        timed += 1;
                        p.model.step(&x, &r.control, &mut next);
                        x.copy_from_slice(&next);
                    } else {
                        x.copy_from_slice(&x0);
                        c.reset();
                        let u0 = c.step(&x).expect("step").control.clone();
                        p.model.step(&x, &u0, &mut next);
                        x.copy_from_slice(&next);
                    }
                }
                total
            });
        });
    }
}

/// The step after a push that rejects the shifted plan: `clarabel/..` with the candidates
/// off (the conic recompute with the decrease cone: fast solve, exact solve only if its plan
/// fails the check), `clarabel_exact/..` the same at full accuracy only (as before the fast
/// solve), `clarabel_early/..` the fast solve with the early stop
/// (`SuboptimalOptions::early_stop`), `candidate/..` with the default options (a solver-free
/// candidate settles it).
fn recompute(crit: &mut Criterion) {
    let mut g = crit.benchmark_group("recompute");
    g.sample_size(20);
    for (name, horizon) in CASES {
        let p = problem(name);
        for (variant, candidates, fast, early) in [
            ("clarabel", false, true, false),
            ("clarabel_early", false, true, true),
            ("clarabel_exact", false, false, false),
            ("candidate", true, true, false),
        ] {
            let mut c = with_options(&p, horizon, candidates, fast, early);
            let x0 = feasible_start(&p, &mut c);
            let n = p.model.nx();
            // x1 = A x0 + B u0 + w, with w a push on the last joint velocity, the smallest
            // of a list for which the shifted plan is rejected (recomputed or restarted).
            let u0 = c.step(&x0).expect("step").control.clone();
            let mut x1 = vec![0.0; n];
            p.model.step(&x0, &u0, &mut x1);
            let mut chosen = x1.clone();
            for k in [0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0] {
                let mut x = x1.clone();
                x[n - 1] += k;
                c.reset();
                c.step(&x0).expect("step");
                chosen.copy_from_slice(&x);
                let r = c.step(&x).expect("step");
                if matches!(r.mode, StepMode::Recomputed | StepMode::Restarted)
                    && (candidates || r.solver_iterations > 0)
                {
                    eprintln!(
                        "recompute/{variant}/{name}/N{horizon}: push {k} on the last velocity -> {:?}, {} solver iterations",
                        r.mode, r.solver_iterations
                    );
                    break;
                }
            }
            let x1 = chosen;
            g.bench_function(format!("{variant}/{name}/N{horizon}"), |bch| {
                bch.iter_custom(|iters| {
                    let mut total = Duration::ZERO;
                    for _ in 0..iters {
                        c.reset();
                        c.step(&x0).expect("step");
                        let t0 = Instant::now();
                        black_box(c.step(black_box(&x1)).expect("step").mode);
                        total += t0.elapsed();
                    }
                    total
                });
            });
        }
    }
    g.finish();
}

fn optimal(crit: &mut Criterion) {
    let mut g = crit.benchmark_group("optimal_dual_mode_step");
    g.sample_size(20);
    for (name, horizon) in CASES {
        let p = problem(name);
        let mut c = controller(&p, horizon);
        let x0 = feasible_start(&p, &mut c);
        let mut o = OptimalMpc::new(p.dual_mode(horizon), DualModeCost::FullQuadratic, 100)
            .expect("optimal");
        g.bench_function(format!("{name}/N{horizon}"), |bch| {
            bch.iter(|| black_box(o.step(black_box(&x0)).expect("step").phi));
        });
    }
    g.finish();
}

fn terminal_set(crit: &mut Criterion) {
    let mut g = crit.benchmark_group("terminal_set");
    g.sample_size(20);
    for (name, _) in CASES {
        let p = problem(name);
        g.bench_function(name, |bch| {
            bch.iter(|| {
                design_terminal(
                    black_box(&p.model),
                    &p.cost,
                    &p.bounds,
                    &TerminalKind::Ellipsoid,
                    None,
                    None,
                )
                .expect("terminal set")
            });
        });
    }
    g.finish();
}

criterion_group!(benches, warm_start, recompute, optimal, terminal_set);
criterion_main!(benches);
