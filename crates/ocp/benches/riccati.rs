//! Speed of the Riccati factorisation (GFLOP/s from its analytic multiply-add count) and of
//! whole solves at the arm7 size (n = 14, m = 7, N = 20, boxes on u and x, terminal
//! ellipsoid), against clarabel on the same QPs.
#![allow(clippy::unwrap_used, missing_docs)]

#[path = "../tests/it/common.rs"]
mod common;

use std::hint::black_box;
use std::time::Instant;

use common::{Rng, Verdict, clarabel_solve, plain_case, random_problem};
use criterion::{Criterion, criterion_group, criterion_main};
use feasible_ocp::riccati::Riccati;
use feasible_ocp::{Problem, Settings, Solver, Start, Status, Terminal};
use nalgebra::DMatrix;

const N_X: usize = 14;
const N_U: usize = 7;
const HORIZON: usize = 20;

fn arm7_like(rng: &mut Rng) -> (Problem, Vec<f64>) {
    let mut prob = random_problem(rng, N_X, N_U, HORIZON);
    prob.u_min = vec![-1.0; N_U];
    prob.u_max = vec![1.0; N_U];
    prob.x_min = vec![-2.5; N_X];
    prob.x_max = vec![2.5; N_X];
    let p_f = prob.state_weight[HORIZON].clone();
    prob.terminal = Terminal::Ellipsoid { p_f, alpha: 2.0 };
    let x0: Vec<f64> = (0..N_X).map(|_| 0.5 * rng.normal()).collect();
    (prob, x0)
}

/// The project's nearest-rank percentile (the one the summaries and `feasible bench`
/// report), NaN without samples.
fn percentile(sorted: &[f64], q: f64) -> f64 {
    feasible_vocab::nearest_rank(sorted, q).unwrap_or(f64::NAN)
}

fn factorisation(c: &mut Criterion) {
    let mut rng = Rng::new(7);
    let (prob, _) = arm7_like(&mut rng);
    let mut ric = Riccati::new(&prob.a, &prob.b, HORIZON);
    let mut hx = vec![DMatrix::zeros(N_X, N_X)];
    hx.extend((0..HORIZON).map(|_| rng.spd(N_X, 1.0)));
    let hu: Vec<_> = (0..HORIZON).map(|_| rng.spd(N_U, 1.0)).collect();
    c.bench_function("riccati_factor_n14_m7_N20", |b| {
        b.iter(|| ric.factor(black_box(&hx), black_box(&hu)).unwrap())
    });
    // GFLOP/s: 2 flops per multiply-add of the analytic count, over the best of 20
    // batches of 200 factorisations (the best batch is the least disturbed by the
    // other work on the machine).
    let madds = Riccati::factor_multiply_adds(N_X, N_U, HORIZON);
    let mut best = f64::INFINITY;
    for _ in 0..20 {
        let t = Instant::now();
        for _ in 0..200 {
            ric.factor(&hx, &hu).unwrap();
        }
        best = best.min(t.elapsed().as_secs_f64() / 200.0);
    }
    println!(
        "riccati factorisation n {N_X} m {N_U} N {HORIZON}: {:.0} multiply-adds, {:.2} us, {:.2} GFLOP/s",
        madds,
        best * 1e6,
        2.0 * madds / best / 1e9
    );
}

fn solves(_c: &mut Criterion) {
    let samples: usize = std::env::var("FEASIBLE_OCP_BENCH_SOLVES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1000);
    let mut rng = Rng::new(14);
    let (prob, x_base) = arm7_like(&mut rng);
    let mut solver = Solver::new(prob.clone(), Settings::default()).unwrap();
    let mut ours = Vec::with_capacity(samples);
    let mut theirs = Vec::with_capacity(samples);
    let mut hist = [0usize; 61];
    let mut statuses = [0usize; 5];
    let mut clarabel_iters = 0u64;
    let mut clarabel_solved = 0usize;
    let mut worst_rel = 0.0f64;
    for _ in 0..samples {
        let x0: Vec<f64> = x_base.iter().map(|v| v + 0.1 * rng.normal()).collect();
        let t = Instant::now();
        let out = solver.solve(&x0, Start::Cold).unwrap();
        ours.push(t.elapsed().as_secs_f64() * 1e6);
        hist[out.iterations.min(60)] += 1;
        statuses[match out.status {
            Status::Solved => 0,
            Status::Infeasible => 1,
            Status::MaxIterations => 2,
            Status::OverBudget => 3,
            Status::NumericalFailure | Status::Accepted => 4,
        }] += 1;
        let ans = clarabel_solve(&plain_case(prob.clone(), x0));
        theirs.push(ans.solve_time_s * 1e6);
        clarabel_iters += u64::from(ans.iterations);
        clarabel_solved += usize::from(ans.verdict == Verdict::Solved);
        if ans.verdict == Verdict::Solved && out.status == Status::Solved {
            worst_rel =
                worst_rel.max((out.objective - ans.objective).abs() / ans.objective.abs().max(1.0));
        }
    }
    ours.sort_by(f64::total_cmp);
    theirs.sort_by(f64::total_cmp);
    let row = |name: &str, v: &[f64]| {
        println!(
            "{name}: p50 {:.0} us, p99 {:.0} us, p99.9 {:.0} us, max {:.0} us",
            percentile(v, 0.5),
            percentile(v, 0.99),
            percentile(v, 0.999),
            v[v.len() - 1]
        );
    };
    println!(
        "arm7-size solves ({samples} states): statuses solved/infeasible/max-iter/over-budget/numerical {statuses:?}"
    );
    row("feasible-ocp", &ours);
    row("clarabel", &theirs);
    // The same states without the refinement pass of each back-substitution.
    let mut plain = Solver::new(
        prob.clone(),
        Settings {
            refinement: false,
            ..Settings::default()
        },
    )
    .unwrap();
    let mut rng2 = Rng::new(15);
    let mut times = Vec::with_capacity(samples);
    let mut unsolved = 0;
    for _ in 0..samples {
        let x0: Vec<f64> = x_base.iter().map(|v| v + 0.1 * rng2.normal()).collect();
        let t = Instant::now();
        let out = plain.solve(&x0, Start::Cold).unwrap();
        times.push(t.elapsed().as_secs_f64() * 1e6);
        unsolved += usize::from(out.status != Status::Solved);
    }
    times.sort_by(f64::total_cmp);
    row("feasible-ocp without refinement", &times);
    println!("  (not solved: {unsolved})");
    println!("clarabel solved {clarabel_solved} of {samples}");
    println!(
        "speed-up clarabel p50 / ours p99 {:.2}, clarabel p50 / ours p50 {:.2}; clarabel mean iterations {:.1}; worst objective difference (relative) {worst_rel:.1e}",
        percentile(&theirs, 0.5) / percentile(&ours, 0.99),
        percentile(&theirs, 0.5) / percentile(&ours, 0.5),
        clarabel_iters as f64 / samples as f64
    );
    let hist: Vec<String> = hist
        .iter()
        .enumerate()
        .filter(|(_, c)| **c > 0)
        .map(|(i, c)| format!("{i}:{c}"))
        .collect();
    println!("iteration histogram (iterations:count): {}", hist.join(" "));
}

criterion_group!(benches, factorisation, solves);
criterion_main!(benches);
