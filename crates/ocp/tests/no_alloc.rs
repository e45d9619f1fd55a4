//! A solve allocates nothing: a counting global allocator counts this thread's
//! allocations during `Solver::solve` on arm7-sized random instances.
#![allow(clippy::unwrap_used, missing_docs)]

use crate::common::{Rng, random_problem};
use feasible_ocp::{Decrease, Settings, Solver, Start, Status, Terminal};
use feasible_testkit::{CountingAllocator, count};

#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

#[test]
fn solves_do_not_allocate() {
    // The counter itself works: a fresh Vec is one allocation.
    let (v, a) = count(|| vec![1u8; 16]);
    assert_eq!((v.len(), a), (16, 1));

    let (n, m, nn) = (14, 7, 20);
    let mut rng = Rng::new(77);
    // Boxes on u and x with the terminal ellipsoid (the recompute's shape).
    let mut prob = random_problem(&mut rng, n, m, nn);
    prob.u_min = vec![-1.0; m];
    prob.u_max = vec![1.0; m];
    prob.x_min = vec![-2.5; n];
    prob.x_max = vec![2.5; n];
    let p_f = prob.state_weight[nn].clone();
    prob.terminal = Terminal::Ellipsoid { p_f, alpha: 2.0 };
    // The same with the decrease row and the terminal equality (the low-rank paths).
    let mut low_rank = prob.clone();
    low_rank.terminal = Terminal::Equality;
    low_rank.u_min = vec![-20.0; m];
    low_rank.u_max = vec![20.0; m];
    low_rank.x_min = vec![f64::NEG_INFINITY; n];
    low_rank.x_max = vec![f64::INFINITY; n];
    low_rank.decrease = Some(Decrease {
        q: prob.state_weight[0].clone(),
        r: prob.input_weight[0].clone(),
        p: prob.state_weight[nn].clone(),
    });
    let guess = vec![0.1; nn * m];
    for (prob, bound) in [(prob, f64::INFINITY), (low_rank, 1e4)] {
        let mut solver = Solver::new(prob, Settings::default()).unwrap();
        solver.set_decrease_bound(bound);
        for trial in 0..5 {
            let x0: Vec<f64> = (0..n).map(|_| 0.5 * rng.normal()).collect();
            let start = if trial % 2 == 0 {
                Start::Cold
            } else {
                Start::Inputs(&guess)
            };
            let (out, allocs) = count(|| solver.solve(&x0, start).unwrap());
            assert_eq!(out.status, Status::Solved, "{out:?}");
            assert!(out.iterations > 3, "a real interior-point solve: {out:?}");
            assert_eq!(allocs, 0, "trial {trial}: {allocs} allocations");
        }
    }
}
