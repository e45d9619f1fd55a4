//! The solver against clarabel on seeded random instances in eight classes.

use feasible_ocp::{Decrease, Settings, Solver, Start, Status, Terminal};
use nalgebra::DMatrix;

use crate::common::{Case, Rng, Verdict, clarabel_solve, plain_case, random_problem};

#[derive(Debug, Clone, Copy, PartialEq)]
enum Class {
    Unconstrained,
    InputBounds,
    StateBounds,
    EllipsoidActive,
    NearInfeasible,
    Infeasible,
    TerminalEquality,
    DecreaseActive,
}

const CLASSES: [Class; 8] = [
    Class::Unconstrained,
    Class::InputBounds,
    Class::StateBounds,
    Class::EllipsoidActive,
    Class::NearInfeasible,
    Class::Infeasible,
    Class::TerminalEquality,
    Class::DecreaseActive,
];

fn gaussian(rng: &mut Rng, len: usize, scale: f64) -> Vec<f64> {
    (0..len).map(|_| scale * rng.normal()).collect()
}

/// `min_{u in box} x_N'P x_N`, the smallest ellipsoid level reachable, by clarabel.
fn smallest_level(case: &Case) -> Option<f64> {
    let p = &case.prob;
    let (n, m, nn) = (p.n(), p.m(), p.horizon);
    let mut probe = p.clone();
    probe.terminal = Terminal::None;
    for k in 0..nn {
        probe.state_weight[k] = DMatrix::zeros(n, n);
        probe.input_weight[k] = DMatrix::identity(m, m) * 1e-12;
    }
    probe.state_weight[nn] = p.state_weight[nn].clone();
    let ans = clarabel_solve(&plain_case(probe, case.x0.clone()));
    (ans.verdict == Verdict::Solved).then_some(ans.objective)
}

fn make_case(rng: &mut Rng, class: Class, n: usize, m: usize, nn: usize) -> Option<Case> {
    let mut prob = random_problem(rng, n, m, nn);
    let x0 = gaussian(rng, n, 2.0);
    let p_n = prob.state_weight[nn].clone();
    let level = |x: &[f64]| -> f64 {
        (0..n)
            .map(|i| (0..n).map(|j| x[i] * p_n[(i, j)] * x[j]).sum::<f64>())
            .sum()
    };
    match class {
        Class::Unconstrained => {}
        Class::InputBounds => {
            let b = rng.range(0.05, 0.5);
            prob.u_min = vec![-b; m];
            prob.u_max = (0..m).map(|_| rng.range(0.0, 2.0 * b)).collect();
        }
        Class::StateBounds => {
            let b = rng.range(0.5, 2.0);
            prob.x_min = vec![-b; n];
            prob.x_max = vec![b; n];
            prob.u_min = vec![-5.0; m];
            prob.u_max = vec![5.0; m];
        }
        Class::EllipsoidActive => {
            let alpha = level(&x0) * rng.range(0.001, 0.1);
            prob.terminal = Terminal::Ellipsoid {
                p_f: p_n.clone(),
                alpha: alpha.max(1e-6),
            };
            prob.u_min = vec![-3.0; m];
            prob.u_max = vec![3.0; m];
        }
        Class::NearInfeasible | Class::Infeasible => {
            let b = rng.range(0.05, 0.3);
            prob.u_min = vec![-b; m];
            prob.u_max = vec![b; m];
            let x0 = gaussian(rng, n, 3.0);
            if class == Class::Infeasible && rng.uniform() < 0.5 {
                // x_1 cannot satisfy x_1[0] <= bound: its smallest value over the input
                // box is (A x0)_0 + sum_j min(B_0j u_min_j, B_0j u_max_j).
                let reach: f64 = (0..n).map(|j| prob.a[(0, j)] * x0[j]).sum::<f64>()
                    + (0..m)
                        .map(|j| (prob.b[(0, j)] * -b).min(prob.b[(0, j)] * b))
                        .sum::<f64>();
                prob.x_max[0] = reach - rng.range(0.01, 0.5) * (1.0 + reach.abs());
                return Some(plain_case(prob, x0));
            }
            let probe = plain_case(prob.clone(), x0.clone());
            let lmin = smallest_level(&probe)?;
            if lmin < 1e-3 {
                return None;
            }
            let alpha = if class == Class::NearInfeasible {
                lmin * (1.0 + 10f64.powf(rng.range(-3.0, -1.0)))
            } else {
                lmin * rng.range(0.5, 0.95)
            };
            prob.terminal = Terminal::Ellipsoid { p_f: p_n, alpha };
            return Some(plain_case(prob, x0));
        }
        Class::TerminalEquality => {
            prob.terminal = Terminal::Equality;
            let b = rng.range(1.0, 10.0);
            prob.u_min = vec![-b; m];
            prob.u_max = vec![b; m];
        }
        Class::DecreaseActive => {
            // The proximity objective 1/2 |z - z_guess|^2 (Q = R = I/2, linear terms
            // -guess) under the cost bound c = J* (1 + margin), with J* the optimal cost,
            // so that the bound is feasible and, the guess being random, active.
            prob.u_min = vec![-3.0; m];
            prob.u_max = vec![3.0; m];
            let cost = clarabel_solve(&plain_case(prob.clone(), x0.clone()));
            if cost.verdict != Verdict::Solved {
                return None;
            }
            let d = Decrease {
                q: prob.state_weight[0].clone(),
                r: prob.input_weight[0].clone(),
                p: p_n,
            };
            prob.decrease = Some(d);
            for k in 0..=nn {
                prob.state_weight[k] = DMatrix::identity(n, n) * 0.5;
            }
            for k in 0..nn {
                prob.input_weight[k] = DMatrix::identity(m, m) * 0.5;
            }
            let mut case = plain_case(prob, x0);
            case.q_lin = gaussian(rng, (nn + 1) * n, 1.0);
            case.r_lin = gaussian(rng, nn * m, 1.0);
            case.decrease_bound = cost.objective * (1.0 + rng.range(0.01, 0.3));
            return Some(case);
        }
    }
    Some(plain_case(prob, x0))
}

/// Our verdict, objective and `u_0` on a case.
fn ours(case: &Case) -> (Status, f64, Vec<f64>, usize) {
    let mut s = Solver::new(case.prob.clone(), Settings::default()).unwrap();
    let (q, r) = s.linear_terms_mut();
    q.copy_from_slice(&case.q_lin);
    r.copy_from_slice(&case.r_lin);
    s.set_decrease_bound(case.decrease_bound);
    let out = s.solve(&case.x0, Start::Cold).unwrap();
    (
        out.status,
        out.objective,
        s.inputs()[..case.prob.m()].to_vec(),
        out.iterations,
    )
}

/// Instances to compare, `FEASIBLE_OCP_ORACLE_CASES` (default 2000, ~5 s in the dev
/// profile here; 10,000 take ~24 s). With 10,000 the same seed reaches two known
/// disagreements: an input-bound instance (#9409) where Mehrotra's iteration stalls with a
/// constant gap until the iteration cap, and a decrease instance (#6111) whose `u_0`
/// differs from clarabel's by 2e-5 with objectives equal to 2e-10.
fn cases_wanted() -> usize {
    std::env::var("FEASIBLE_OCP_ORACLE_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2000)
}

#[test]
fn agrees_with_clarabel_on_seeded_random_instances() {
    let total = cases_wanted();
    let mut rng = Rng::new(0x0c9_2026);
    let mut done = [0usize; 8];
    let mut skipped_oracle = 0;
    let mut failures = Vec::new();
    let mut iters_max = 0;
    for i in 0..total {
        let ci = i % CLASSES.len();
        let class = CLASSES[ci];
        // A few hundred at the robot's size class, the bulk small.
        let (n, m, nn) = if i % 40 == 39 {
            (rng.int(8, 14), rng.int(3, 7), rng.int(10, 20))
        } else {
            (rng.int(2, 6), rng.int(1, 3), rng.int(3, 10))
        };
        let Some(case) = make_case(&mut rng, class, n, m, nn) else {
            continue;
        };
        let oracle = clarabel_solve(&case);
        let (status, obj, u0, iters) = ours(&case);
        iters_max = iters_max.max(iters);
        let ok = match oracle.verdict {
            Verdict::Other => {
                skipped_oracle += 1;
                continue;
            }
            Verdict::Infeasible => status == Status::Infeasible,
            Verdict::Solved => {
                let scale_u = u0.iter().fold(1.0f64, |a, v| a.max(v.abs()));
                let du = u0
                    .iter()
                    .zip(&oracle.z)
                    .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
                status == Status::Solved
                    && (obj - oracle.objective).abs() <= 1e-6 * oracle.objective.abs().max(1.0)
                    && du <= 1e-5 * scale_u
            }
        };
        done[ci] += 1;
        if !ok {
            failures.push(format!(
                "#{i} {class:?} n {n} m {m} N {nn}: clarabel {:?} {:.9e} u0 {:?}; ours {status:?} {obj:.9e} u0 {u0:?}",
                oracle.verdict,
                oracle.objective,
                &oracle.z[..m]
            ));
        }
    }
    let compared: usize = done.iter().sum();
    eprintln!(
        "compared {compared} ({done:?} per class), clarabel inconclusive {skipped_oracle}, max iterations {iters_max}"
    );
    assert!(
        failures.is_empty(),
        "{} disagreements:\n{}",
        failures.len(),
        failures
            .iter()
            .take(30)
            .cloned()
            .collect::<Vec<_>>()
            .join("\n")
    );
    assert!(
        compared >= total * 85 / 100,
        "only {compared} of {total} compared"
    );
}
