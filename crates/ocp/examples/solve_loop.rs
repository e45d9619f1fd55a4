//! Solves the arm7-size instance of `benches/riccati.rs` (n = 14, m = 7, N = 20, boxes,
//! terminal ellipsoid) from `REPS` seeded initial states and prints the iterations: a
//! small, deterministic driver for instruction counts that do not depend on the load,
//!
//! ```sh
//! cargo build --release -p feasible-ocp --example solve_loop
//! valgrind --tool=callgrind target/release/examples/solve_loop 50
//! ```
#![allow(clippy::unwrap_used, missing_docs)]

#[path = "../tests/it/common.rs"]
mod common;

use common::{Rng, random_problem};
use feasible_ocp::{Settings, Solver, Start, Status, Terminal};

fn main() {
    let reps: usize = std::env::args()
        .nth(1)
        .and_then(|v| v.parse().ok())
        .unwrap_or(50);
    // The same seed and construction as the bench's `arm7_like`.
    let mut rng = Rng::new(14);
    let mut prob = random_problem(&mut rng, 14, 7, 20);
    prob.u_min = vec![-1.0; 7];
    prob.u_max = vec![1.0; 7];
    prob.x_min = vec![-2.5; 14];
    prob.x_max = vec![2.5; 14];
    let p_f = prob.state_weight[20].clone();
    prob.terminal = Terminal::Ellipsoid { p_f, alpha: 2.0 };
    let x_base: Vec<f64> = (0..14).map(|_| 0.5 * rng.normal()).collect();
    let mut solver = Solver::new(prob, Settings::default()).unwrap();
    let (mut iterations, mut solved) = (0, 0);
    let t = std::time::Instant::now();
    for _ in 0..reps {
        let x0: Vec<f64> = x_base.iter().map(|v| v + 0.1 * rng.normal()).collect();
        let out = solver.solve(&x0, Start::Cold).unwrap();
        iterations += out.iterations;
        solved += usize::from(out.status == Status::Solved);
    }
    println!(
        "{reps} solves, {solved} solved, {iterations} iterations, {:.1} us per solve",
        t.elapsed().as_secs_f64() * 1e6 / reps.max(1) as f64
    );
}
