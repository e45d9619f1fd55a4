//! Statuses that are not errors (iteration cap, time budget) and the warm start.

use std::time::Duration;

use feasible_ocp::{Settings, Solver, Start, Status, Terminal};

use crate::common::{Rng, random_problem};

fn boxed_ellipsoid(rng: &mut Rng) -> (feasible_ocp::Problem, Vec<f64>) {
    let (n, m, nn) = (6, 3, 10);
    let mut prob = random_problem(rng, n, m, nn);
    prob.u_min = vec![-0.5; m];
    prob.u_max = vec![0.5; m];
    prob.x_min = vec![-3.0; n];
    prob.x_max = vec![3.0; n];
    let p_f = prob.state_weight[nn].clone();
    prob.terminal = Terminal::Ellipsoid { p_f, alpha: 1.0 };
    let x0 = (0..n).map(|_| 0.5 * rng.normal()).collect();
    (prob, x0)
}

#[test]
fn iteration_cap_is_a_status_with_the_best_iterate() {
    let mut rng = Rng::new(3);
    let (prob, x0) = boxed_ellipsoid(&mut rng);
    let settings = Settings {
        max_iterations: 2,
        ..Settings::default()
    };
    let mut s = Solver::new(prob, settings).unwrap();
    let out = s.solve(&x0, Start::Cold).unwrap();
    assert_eq!((out.status, out.iterations), (Status::MaxIterations, 2));
    assert!(out.objective.is_finite());
}

#[test]
fn exhausted_budget_returns_over_budget_before_any_iteration() {
    let mut rng = Rng::new(4);
    let (prob, x0) = boxed_ellipsoid(&mut rng);
    let settings = Settings {
        budget: Some(Duration::ZERO),
        ..Settings::default()
    };
    let mut s = Solver::new(prob.clone(), settings).unwrap();
    let out = s.solve(&x0, Start::Cold).unwrap();
    assert_eq!((out.status, out.iterations), (Status::OverBudget, 0));
    // The iterate is the cold start: zero inputs and states (inside their bounds).
    assert!(s.inputs().iter().all(|&u| u == 0.0));
    assert!(s.states()[prob.n()..].iter().all(|&x| x == 0.0));
    assert_eq!(&s.states()[..prob.n()], &x0[..]);
}

#[test]
fn warm_start_from_the_solution_reaches_the_same_optimum() {
    let mut rng = Rng::new(5);
    let (prob, x0) = boxed_ellipsoid(&mut rng);
    let mut s = Solver::new(prob, Settings::default()).unwrap();
    let cold = s.solve(&x0, Start::Cold).unwrap();
    assert_eq!(cold.status, Status::Solved);
    let plan = s.inputs().to_vec();
    // The shifted plan of the next step: drop u_0, repeat the last input.
    let m = 3;
    let mut shifted = plan[m..].to_vec();
    shifted.extend_from_slice(&plan[plan.len() - m..]);
    let warm = s.solve(&x0, Start::Inputs(&plan)).unwrap();
    assert_eq!(warm.status, Status::Solved);
    // A strictly convex QP has one optimum, whatever the start.
    assert!((warm.objective - cold.objective).abs() <= 1e-8 * cold.objective.abs().max(1.0));
    let again = s.solve(&x0, Start::Inputs(&shifted)).unwrap();
    assert_eq!(again.status, Status::Solved);
    assert!((again.objective - cold.objective).abs() <= 1e-8 * cold.objective.abs().max(1.0));
}

#[test]
fn ill_posed_inputs_are_errors() {
    let mut rng = Rng::new(6);
    let (mut prob, x0) = boxed_ellipsoid(&mut rng);
    let mut s = Solver::new(prob.clone(), Settings::default()).unwrap();
    assert!(s.solve(&x0[..2], Start::Cold).is_err());
    assert!(s.solve(&[f64::NAN; 6], Start::Cold).is_err());
    assert!(s.solve(&x0, Start::Inputs(&[0.0; 3])).is_err());
    prob.u_min[0] = 1.0;
    prob.u_max[0] = 0.0;
    let e = Solver::new(prob.clone(), Settings::default()).unwrap_err();
    assert!(e.to_string().contains("u_min"), "{e}");
    prob.u_max[0] = 2.0;
    prob.input_weight[3][(0, 0)] = -1.0;
    let e = Solver::new(prob, Settings::default()).unwrap_err();
    assert!(e.to_string().contains("`R`"), "{e}");
}
