//! The controller's recompute QP at the arm7 size (`tests/it/recompute_form.rs`: proximity
//! objective over the inputs, boxes, LQR ellipsoid, cost-decrease row, warm start from the
//! shifted plan), over `CASES` recomputes:
//!
//! * the iterations until an iterate's inputs (or its primal step's, see
//!   `Solver::solve_until`), rolled out on the model, pass the controller's test (boxes,
//!   ellipsoid, decrease), against those to full convergence;
//! * wall time of `solve_until` stopping at the first accepted iterate, and of `solve` to
//!   convergence: p50/p99/p99.9/max, with the host's steal (`/proc/stat`) and this
//!   thread's involuntary context switches over each loop, and the same percentiles over
//!   the solves that were not switched out;
//! * clarabel's solve time on the same QPs (`feasible_ocp::oracle`).
//!
//! ```sh
//! cargo run --release -p feasible-ocp --example recompute -- 1000
//! # instructions per solve, independent of the load (no clarabel with `--ours`):
//! # (`--only accept` or `--only full` runs one of the two timed loops)
//! valgrind --tool=callgrind --toggle-collect='*timed*' \
//!     target/release/examples/recompute 200 --ours --only accept
//! ```
#![allow(clippy::unwrap_used, clippy::print_stdout, missing_docs)]

#[path = "../tests/it/common.rs"]
mod common;
#[path = "../tests/it/recompute_form.rs"]
mod recompute_form;

use std::time::Instant;

use common::Rng;
use feasible_ocp::oracle::{Data, Verdict, solve_problem};
use feasible_ocp::{Settings, Solver, Start};
use recompute_form::{HORIZON, Model, N_U, N_X, Recompute, load};

/// The host's steal time so far, in clock ticks (`/proc/stat`, the `cpu` line's 8th value).
fn steal_ticks() -> u64 {
    std::fs::read_to_string("/proc/stat")
        .ok()
        .and_then(|s| {
            s.lines()
                .next()
                .and_then(|l| l.split_whitespace().nth(8).and_then(|v| v.parse().ok()))
        })
        .unwrap_or(0)
}

/// This thread's involuntary context switches so far.
fn switches() -> u64 {
    std::fs::read_to_string("/proc/thread-self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("nonvoluntary_ctxt_switches"))
                .and_then(|l| l.split_whitespace().nth(1).and_then(|v| v.parse().ok()))
        })
        .unwrap_or(0)
}

/// The project's nearest-rank percentile (the one the summaries and `feasible bench`
/// report), NaN without samples.
fn percentile(sorted: &[f64], q: f64) -> f64 {
    feasible_vocab::nearest_rank(sorted, q).unwrap_or(f64::NAN)
}

fn row(name: &str, v: &mut [f64]) {
    v.sort_by(f64::total_cmp);
    println!(
        "{name} ({} solves): p50 {:.0} us, p99 {:.0} us, p99.9 {:.0} us, max {:.0} us",
        v.len(),
        percentile(v, 0.5),
        percentile(v, 0.99),
        percentile(v, 0.999),
        v.last().copied().unwrap_or(f64::NAN)
    );
}

fn histogram(name: &str, counts: &[usize]) {
    let total: usize = counts.iter().sum();
    let mean = counts
        .iter()
        .enumerate()
        .map(|(i, c)| (i * c) as f64)
        .sum::<f64>()
        / total.max(1) as f64;
    let parts: Vec<String> = counts
        .iter()
        .enumerate()
        .filter(|(_, c)| **c > 0)
        .map(|(i, c)| format!("{i}:{c}"))
        .collect();
    println!(
        "{name} (iterations:count, mean {mean:.2}): {}",
        parts.join(" ")
    );
}

/// Times `solve` over the cases (`accept`: stop at the first iterate the controller's
/// test takes), printing the percentiles over all and over the solves not switched out.
fn timed(model: &Model, cases: &[Recompute], settings: Settings, accept: bool, name: &str) {
    let mut solver = Solver::new(model.recompute(), settings).unwrap();
    let mut xs = vec![0.0; (HORIZON + 1) * N_X];
    let (mut all, mut quiet) = (Vec::new(), Vec::new());
    let mut statuses = std::collections::BTreeMap::<String, usize>::new();
    let mut iters = vec![0usize; settings.max_iterations + 1];
    let mut over = 0usize;
    let mut not_feasible = 0;
    let steal0 = steal_ticks();
    let t_loop = Instant::now();
    for case in cases {
        load(&mut solver, case);
        let sw = switches();
        let t = Instant::now();
        let out = solver
            .solve_until(&case.x0, Start::Inputs(&case.guess), |u| {
                accept && model.feasible(&case.x0, u, case.bound, &mut xs)
            })
            .unwrap();
        let us = t.elapsed().as_secs_f64() * 1e6;
        let switched = switches() != sw;
        over += usize::from(us > 400.0);
        all.push(us);
        if !switched {
            quiet.push(us);
        }
        *statuses.entry(format!("{:?}", out.status)).or_default() += 1;
        iters[out.iterations] += 1;
        not_feasible +=
            usize::from(!model.feasible(&case.x0, solver.inputs(), case.bound, &mut xs));
    }
    let wall = t_loop.elapsed().as_secs_f64();
    let steal = steal_ticks() - steal0;
    println!(
        "{name}: statuses {statuses:?}; returned inputs failing the test: {not_feasible}; \
         steal over the loop {steal} ticks (of {:.2} s wall, 2 CPUs)",
        wall
    );
    histogram(&format!("  {name} iterations"), &iters);
    row(&format!("  {name}"), &mut all);
    row(&format!("  {name}, not switched out"), &mut quiet);
    println!("  {name}: over 400 us: {over}");
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let count: usize = args.get(1).and_then(|v| v.parse().ok()).unwrap_or(1000);
    let ours_only = args.iter().any(|a| a == "--ours");
    let mut rng = Rng::new(2026);
    let model = Model::random(&mut rng);
    println!(
        "model n {N_X} m {N_U} N {HORIZON}: |A| {:.3}, alpha {:.3e}, |P| {:.3e}",
        model.a.amax(),
        model.alpha,
        model.p.amax()
    );
    let mut nominal = Solver::new(model.nominal(), Settings::default()).unwrap();
    let mut cases = Vec::with_capacity(count);
    let mut tries = 0;
    while cases.len() < count && tries < 20 * count {
        tries += 1;
        if let Some(c) = model.recompute_case(&mut rng, &mut nominal) {
            cases.push(c);
        }
    }
    println!("{} recomputes ({} states drawn)", cases.len(), tries);

    let settings = Settings::default();
    let mut xs = vec![0.0; (HORIZON + 1) * N_X];
    let start_feasible = cases
        .iter()
        .filter(|c| model.feasible(&c.x0, &c.guess, c.bound, &mut xs))
        .count();
    println!("shifted plans already passing the test: {start_feasible}");
    let only = args
        .iter()
        .position(|a| a == "--only")
        .and_then(|i| args.get(i + 1))
        .map(String::as_str);
    if only.is_none_or(|o| o == "accept") {
        timed(
            &model,
            &cases,
            settings,
            true,
            "solve_until(first accepted)",
        );
    }
    if only.is_none_or(|o| o == "full") {
        timed(&model, &cases, settings, false, "solve to convergence");
    }
    if ours_only {
        return;
    }
    let prob = model.recompute();
    let q_lin = vec![0.0; (HORIZON + 1) * N_X];
    let mut theirs = Vec::new();
    let mut verdicts = [0usize; 3];
    for case in &cases {
        let r_lin: Vec<f64> = case.guess.iter().map(|g| -g).collect();
        let ans = solve_problem(
            &prob,
            Data {
                x0: &case.x0,
                q_lin: &q_lin,
                r_lin: &r_lin,
                decrease_bound: case.bound,
            },
        )
        .unwrap();
        verdicts[match ans.verdict {
            Verdict::Solved => 0,
            Verdict::Infeasible => 1,
            Verdict::Other => 2,
        }] += 1;
        theirs.push(ans.solve_time_s * 1e6);
    }
    println!("clarabel verdicts solved/infeasible/other {verdicts:?}");
    row("  clarabel", &mut theirs);
}
