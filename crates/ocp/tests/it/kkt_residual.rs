//! The KKT conditions of the original (unscaled) problem, evaluated from the problem data
//! with nalgebra arithmetic independently of the solver's residual code, hold at a solved
//! point to 1e-8.
// Stage and component indices are the problem's own notation here.
#![allow(clippy::needless_range_loop)]

use feasible_ocp::{Decrease, Settings, Solver, Start, Status, Terminal};
use nalgebra::{DMatrix, DVector};

use crate::common::{Case, Rng, plain_case, random_problem};

/// Largest violation of stationarity, primal feasibility, dual feasibility and
/// complementarity (`lam_i c_i(z)`).
fn kkt_violation(case: &Case, s: &Solver) -> f64 {
    let p = &case.prob;
    let (n, m, nn) = (p.n(), p.m(), p.horizon);
    let x = |k: usize| DVector::from_column_slice(&s.states()[k * n..(k + 1) * n]);
    let u = |k: usize| DVector::from_column_slice(&s.inputs()[k * m..(k + 1) * m]);
    let y = |k: usize| DVector::from_column_slice(&s.dynamics_multipliers()[k * n..(k + 1) * n]);
    let lam = s.inequality_multipliers();
    let mut worst = 0.0f64;
    // Gradients of the Lagrangian: objective and dynamics first.
    let mut gx: Vec<DVector<f64>> = (0..=nn)
        .map(|k| {
            2.0 * &p.state_weight[k] * x(k)
                + DVector::from_column_slice(&case.q_lin[k * n..(k + 1) * n])
        })
        .collect();
    let mut gu: Vec<DVector<f64>> = (0..nn)
        .map(|k| {
            2.0 * &p.input_weight[k] * u(k)
                + DVector::from_column_slice(&case.r_lin[k * m..(k + 1) * m])
        })
        .collect();
    for k in 0..nn {
        gu[k] -= p.b.transpose() * y(k);
        gx[k + 1] += y(k);
        gx[k] -= p.a.transpose() * y(k);
        let dyn_res = x(k + 1) - &p.a * x(k) - &p.b * u(k);
        worst = worst.max(dyn_res.amax());
    }
    // Inequality rows in the solver's documented multiplier order.
    let mut i = 0;
    let mut row = |value: f64, bound: f64, sign: f64, grad: &mut f64, worst: &mut f64| {
        let c = sign * (value - bound);
        *grad += sign * lam[i];
        *worst = worst
            .max(c.max(0.0))
            .max((-lam[i]).max(0.0))
            .max((lam[i] * c).abs());
        i += 1;
    };
    for k in 0..nn {
        for j in 0..m {
            let v = u(k)[j];
            if p.u_min[j].is_finite() {
                row(v, p.u_min[j], -1.0, &mut gu[k][j], &mut worst);
            }
            if p.u_max[j].is_finite() {
                row(v, p.u_max[j], 1.0, &mut gu[k][j], &mut worst);
            }
        }
    }
    for k in 1..=nn {
        for j in 0..n {
            let v = x(k)[j];
            if p.x_min[j].is_finite() {
                row(v, p.x_min[j], -1.0, &mut gx[k][j], &mut worst);
            }
            if p.x_max[j].is_finite() {
                row(v, p.x_max[j], 1.0, &mut gx[k][j], &mut worst);
            }
        }
    }
    let xn = x(nn);
    match &p.terminal {
        Terminal::None => {}
        Terminal::Equality => {
            gx[nn] += DVector::from_column_slice(s.terminal_multiplier());
            worst = worst.max(xn.amax());
        }
        Terminal::Ellipsoid { p_f, alpha } => {
            let l = lam[i];
            let c = (xn.transpose() * p_f * &xn)[0] - alpha;
            gx[nn] += 2.0 * l * p_f * &xn;
            worst = worst.max(c.max(0.0)).max((-l).max(0.0)).max((l * c).abs());
            i += 1;
        }
    }
    if let Some(Decrease { q, r, p: pd }) = &p.decrease {
        let l = lam[i];
        let mut val = 0.0;
        for k in 0..=nn {
            let w = if k == nn { pd } else { q };
            val += (x(k).transpose() * w * x(k))[0];
            if k > 0 {
                gx[k] += 2.0 * l * w * x(k);
            }
        }
        for k in 0..nn {
            val += (u(k).transpose() * r * u(k))[0];
            gu[k] += 2.0 * l * r * u(k);
        }
        let c = val - case.decrease_bound;
        worst = worst.max(c.max(0.0)).max((-l).max(0.0)).max((l * c).abs());
    }
    for g in gx.iter().skip(1).chain(&gu) {
        worst = worst.max(g.amax());
    }
    worst
}

#[test]
fn kkt_conditions_hold_on_unscaled_data_at_solved_points() {
    let mut rng = Rng::new(0xcafe);
    let mut checked = 0;
    for t in 0..60 {
        let (n, m, nn) = if t % 10 == 0 {
            (14, 7, 20)
        } else {
            (rng.int(2, 6), rng.int(1, 3), rng.int(3, 10))
        };
        let mut prob = random_problem(&mut rng, n, m, nn);
        let x0: Vec<f64> = (0..n).map(|_| rng.normal()).collect();
        prob.u_min = vec![-0.5; m];
        prob.u_max = vec![0.5; m];
        prob.x_min = vec![-3.0; n];
        prob.x_max = vec![3.0; n];
        let p_n = prob.state_weight[nn].clone();
        let level: f64 = (0..n)
            .map(|i| (0..n).map(|j| x0[i] * p_n[(i, j)] * x0[j]).sum::<f64>())
            .sum();
        let mut case = match t % 3 {
            0 => {
                prob.terminal = Terminal::Ellipsoid {
                    p_f: p_n,
                    alpha: 0.2 * level,
                };
                plain_case(prob, x0)
            }
            1 => {
                // Proximity objective with the decrease row and the terminal equality.
                prob.u_min = vec![-20.0; m];
                prob.u_max = vec![20.0; m];
                prob.terminal = Terminal::Equality;
                prob.decrease = Some(Decrease {
                    q: prob.state_weight[0].clone(),
                    r: prob.input_weight[0].clone(),
                    p: p_n,
                });
                for w in prob.state_weight.iter_mut() {
                    *w = DMatrix::identity(n, n) * 0.5;
                }
                for w in prob.input_weight.iter_mut() {
                    *w = DMatrix::identity(m, m) * 0.5;
                }
                let mut c = plain_case(prob, x0);
                c.r_lin = (0..nn * m).map(|_| rng.normal()).collect();
                c.decrease_bound = 3.0 * level + 10.0;
                c
            }
            _ => plain_case(prob, x0),
        };
        if t % 3 == 1 {
            case.q_lin = (0..(nn + 1) * n).map(|_| rng.normal()).collect();
        }
        let mut s = Solver::new(case.prob.clone(), Settings::default()).unwrap();
        let (q, r) = s.linear_terms_mut();
        q.copy_from_slice(&case.q_lin);
        r.copy_from_slice(&case.r_lin);
        s.set_decrease_bound(case.decrease_bound);
        let out = s.solve(&case.x0, Start::Cold).unwrap();
        if out.status != Status::Solved {
            continue;
        }
        let v = kkt_violation(&case, &s);
        assert!(
            v < 1e-8,
            "case {t} (n {n}, m {m}, N {nn}): KKT violation {v:e}"
        );
        checked += 1;
    }
    assert!(checked >= 40, "only {checked} solved");
}
