//! Example 2 of the paper (Section V): nonlinear scalar model x+ = x^2 + u^3, N = 2,
//! |u| <= 2, |x| <= 2.5, W = {|x| <= 0.5}, h_L = 0, mu = 0.1, SQP recompute.
#![allow(clippy::unwrap_used, missing_docs)]

use feasible_mpc::examples::example2_problem;
use feasible_mpc::{
    Controller, PredictionModel, ScalarPowerModel, StepReport, SuboptimalMpc, SuboptimalOptions,
};
use feasible_vocab::StepMode;

fn run(
    plant: ScalarPowerModel,
    x0: f64,
    p: impl Fn(usize) -> f64,
    steps: usize,
) -> (Vec<f64>, Vec<StepReport>) {
    let opts = SuboptimalOptions {
        mu: 0.1,
        ..SuboptimalOptions::default()
    };
    let mut c = SuboptimalMpc::new_nonlinear(example2_problem(), opts).unwrap();
    let mut xs = vec![x0];
    let mut reps = Vec::new();
    let mut x = x0;
    for k in 0..steps {
        let Ok(r) = c.step(&[x]).cloned() else {
            eprintln!("{}", trace(&xs, &reps));
            panic!("x = {x}")
        };
        let mut next = [0.0];
        plant.step(&[x], &r.control, &mut next);
        // x_{k+1} = f(x_k, u_k) + p_{k+1}  (eqs. 20 and 21)
        x = next[0] + p(k + 1);
        xs.push(x);
        reps.push(r);
    }
    (xs, reps)
}

fn trace(xs: &[f64], reps: &[StepReport]) -> String {
    reps.iter()
        .zip(xs)
        .map(|(r, x)| {
            format!(
                "k={} x={:.4} {} u={:.4} phi={:.4}",
                r.k,
                x,
                r.mode.as_str(),
                r.control[0],
                r.phi
            )
        })
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn decaying_disturbance_reaches_w_and_stays() {
    // (20): x_{k+1} = x_k^2 + u_k^3 + 1/(k+1), x0 = 3 (outside X, inside the region of attraction).
    let (xs, reps) = run(ScalarPowerModel::EXAMPLE2, 3.0, |k| 1.0 / k as f64, 25);
    eprintln!("{}", trace(&xs, &reps));
    assert!(reps.iter().all(|r| r.mode != StepMode::Failed));
    for r in &reps {
        assert!(r.control[0].abs() <= 2.0 + 1e-9);
    }
    let entry = xs.iter().position(|x| x.abs() <= 0.5).unwrap();
    // Event times obtained: 0 restarted (time 0), 1 recomputed, 2 warm start, 3 restarted
    // (the k=2 plan had u_2 = 0 with x_3 predicted at 0.5097, just outside W; the
    // disturbance 1/3 left no plan meeting the decrease), 4 recomputed, 5-7 warm starts,
    // entry into W at 8. The paper reports recomputation at 1 and 2 and entry at 5: its
    // plans (found by a different search) differ. Once in W the local law keeps the state
    // there: the disturbance 1/k <= 1/8 is below the margin 0.25.
    assert!(entry <= 10, "entry at {entry}");
    assert!(xs[entry..].iter().all(|x| x.abs() <= 0.5), "{xs:?}");
    assert!(reps[entry..].iter().all(|r| r.mode == StepMode::Local));
    assert!(xs.last().unwrap().abs() < 0.1);
}

#[test]
fn mismatch_and_pulse_fail_at_ten_and_recover() {
    // (21): plant x^3 + 0.5u^3 + p_{k+1}, p_10 = 1 only. Initial state x0 = 1: the paper
    // states x_10 = x_0 and x_10 = x_9^3 + 1 with x_9 ~ 0, so x_0 = 1 (not stated explicitly).
    let (xs, reps) = run(
        ScalarPowerModel::EXAMPLE2_MISMATCH,
        1.0,
        |k| if k == 10 { 1.0 } else { 0.0 },
        25,
    );
    eprintln!("{}", trace(&xs, &reps));
    assert!(reps.iter().all(|r| r.mode != StepMode::Failed));
    // Before the pulse the state has entered W and is under the local law. Obtained: time 0
    // restarted, 1 warm start (the paper needs a recomputation at 1), entry into W at 2
    // (paper: 3); pulse: restarted at 10 with pi_10 = pi_0 (our search is deterministic
    // and x_10 = x_0; the paper's differs), re-entry at 12 (paper: 13).
    let entry = xs.iter().position(|x| x.abs() <= 0.5).unwrap();
    assert!(entry <= 5, "entry at {entry}");
    assert!(reps[entry..10].iter().all(|r| r.mode == StepMode::Local));
    // At time 10 the pulse makes the cost decrease impossible: the controller gives it up
    // and finds a feasible plan (the paper: "the algorithm then fails ... we continue
    // control by temporarily abandoning cost reduction").
    assert!((xs[10] - 1.0).abs() < 1e-3, "x_10 = {}", xs[10]);
    assert_eq!(reps[10].mode, StepMode::Restarted);
    assert!(!reps[10].certificate);
    // It re-enters W and stays there.
    let reentry = 11 + xs[11..].iter().position(|x| x.abs() <= 0.5).unwrap();
    assert!(xs[reentry..].iter().all(|x| x.abs() <= 0.5));
    assert!(xs.last().unwrap().abs() < 0.1);
}
