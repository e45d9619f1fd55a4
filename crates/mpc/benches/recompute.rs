//! The clarabel recompute in isolation (arm7 N = 20 by default): the time-0 restart
//! (proximity objective, no decrease cone) and a recompute with the decrease cone after a
//! push, both with the solver-free candidates off so that clarabel runs. Prints the
//! fastest, median, p99 and max of each over the repeats, with the iteration counts.
//!
//! `cargo bench -p feasible-mpc --bench recompute -- [ROBOT] [N] [--reps R] [--only restart|decrease] [--exact]`
//! (`--exact`: full-accuracy solves only, `SuboptimalOptions::fast_solve = false`;
//! `--no-early`: the fast solve without `SuboptimalOptions::early_stop`)
//! (`--only` loops one kind, for `perf record`).
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]

use std::hint::black_box;
use std::time::Instant;

use feasible_model::Robot;
use feasible_mpc::robot_problem::{RobotProblem, robot_cases};
use feasible_mpc::{Controller, LinearModel, PredictionModel, SuboptimalMpc, SuboptimalOptions};
use feasible_vocab::{StepMode, nearest_rank};

fn controller(
    p: &RobotProblem,
    horizon: usize,
    fast: bool,
    early: bool,
) -> SuboptimalMpc<LinearModel> {
    let opts = SuboptimalOptions {
        mu: 0.1,
        candidates: false,
        fast_solve: fast,
        early_stop: fast && early,
        ..SuboptimalOptions::default()
    };
    SuboptimalMpc::new_linear(p.dual_mode(horizon), opts).expect("controller")
}

fn summary(name: &str, t: &mut [f64], iters: &[u32]) {
    if t.is_empty() {
        println!("{name:<10} no samples");
        return;
    }
    t.sort_by(f64::total_cmp);
    let q = |f: f64| nearest_rank(t, f).unwrap_or(f64::NAN);
    let (imin, imax) = (iters.iter().min().unwrap(), iters.iter().max().unwrap());
    println!(
        "{name:<10} samples {:>5}  min {:>9.1} us  median {:>9.1} us  p99 {:>9.1} us  max {:>9.1} us  iterations {imin}-{imax}",
        t.len(),
        t[0],
        q(0.5),
        q(0.99),
        t[t.len() - 1]
    );
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut name = "arm7".to_string();
    let mut horizon = 20usize;
    let mut reps = 200usize;
    let mut only: Option<String> = None;
    let fast = !args.iter().any(|a| a == "--exact");
    let early = !args.iter().any(|a| a == "--no-early");
    let mut i = 0;
    while i < args.len() {
        match args[i].as_str() {
            "--reps" => {
                reps = args[i + 1].parse().expect("--reps R");
                i += 1;
            }
            "--only" => {
                only = Some(args[i + 1].clone());
                i += 1;
            }
            "--bench" => {}
            a if a.parse::<usize>().is_ok() => horizon = a.parse().unwrap(),
            a if !a.starts_with('-') => name = a.to_string(),
            _ => {}
        }
        i += 1;
    }
    let case = robot_cases()
        .into_iter()
        .find(|c| c.name == name)
        .expect("known robot");
    let path = format!("{}/../../robots/{}", env!("CARGO_MANIFEST_DIR"), case.urdf);
    let robot = Robot::from_urdf_file(&path).expect("robot URDF");
    let p = RobotProblem::new(&case, &robot).expect("robot problem");
    let mut c = controller(&p, horizon, fast, early);
    let n = p.model.nx();
    // x0: the largest 2^-k (q_init - q*, 0) with a feasible plan (as feasible bench).
    let mut s = 1.0;
    let x0 = loop {
        let x: Vec<f64> = p.x_init.iter().map(|v| s * v).collect();
        c.reset();
        let r = c.step(&x).expect("step");
        if r.mode != StepMode::Failed || s < 1e-3 {
            break x;
        }
        s *= 0.5;
    };
    // x1: a push on the last joint velocity after the first step, the smallest of a list
    // for which the shifted plan is rejected and the decrease problem is solved.
    c.reset();
    let u0 = c.step(&x0).expect("step").control.clone();
    let mut x1 = vec![0.0; n];
    p.model.step(&x0, &u0, &mut x1);
    let base = x1.clone();
    for k in [0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0] {
        x1.copy_from_slice(&base);
        x1[n - 1] += k;
        c.reset();
        c.step(&x0).expect("step");
        let r = c.step(&x1).expect("step");
        if r.solver_iterations > 0 {
            println!(
                "{name} N = {horizon}: s0 = {s}; push {k} on the last velocity -> {:?}",
                r.mode
            );
            break;
        }
    }
    let (mut t_restart, mut t_decrease) = (Vec::new(), Vec::new());
    let (mut i_restart, mut i_decrease) = (Vec::new(), Vec::new());
    let mut modes = std::collections::BTreeMap::new();
    for _ in 0..reps {
        c.reset();
        if only.as_deref() != Some("decrease") || t_restart.is_empty() {
            let t0 = Instant::now();
            let r = c.step(black_box(&x0)).expect("step");
            let dt = t0.elapsed().as_secs_f64() * 1e6;
            if only.as_deref() != Some("decrease") {
                t_restart.push(dt);
                i_restart.push(r.solver_iterations);
            }
        } else {
            c.step(black_box(&x0)).expect("step");
        }
        if only.as_deref() == Some("restart") {
            continue;
        }
        let t0 = Instant::now();
        let r = c.step(black_box(&x1)).expect("step");
        let dt = t0.elapsed().as_secs_f64() * 1e6;
        *modes.entry(format!("{:?}", r.mode)).or_insert(0usize) += 1;
        t_decrease.push(dt);
        i_decrease.push(r.solver_iterations);
    }
    summary("restart", &mut t_restart, &i_restart);
    summary("decrease", &mut t_decrease, &i_decrease);
    println!("decrease-step modes: {modes:?}");
    let (tried, passed) = c.early_stop_counts();
    println!(
        "settings: fast_solve {fast}, early_stop {}; early-stopped plans checked {tried}, passed {passed} (set-up steps included)",
        fast && early
    );
}
