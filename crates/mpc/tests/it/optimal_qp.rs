//! The optimal baselines agree with an independent solution of the same QP.
//!
//! Independent solution: the QP is condensed by hand (`x_j = A^j x0 + sum A^{j-1-i} B u_i`),
//! the active set is read off clarabel's plan, and the equality-constrained KKT system
//! `[H E'; E 0] [u; l] = [-f; e]` is solved densely (SVD). The result is accepted as the
//! optimum only if it is primal feasible and the inequality multipliers are >= 0 (KKT
//! conditions of a convex QP, checked here, independent of clarabel); then the two plans
//! must agree to 1e-6.
#![allow(clippy::unwrap_used, missing_docs)]

use feasible_mpc::examples::example1_problem;
use feasible_mpc::{Controller, DualModeCost, OptimalMpc, TerminalSet};
use feasible_vocab::StepMode;
use nalgebra::{DMatrix, DVector};

struct Condensed {
    h: DMatrix<f64>,
    f: DVector<f64>,
    g: Vec<(DVector<f64>, f64)>, // g'u <= b
    e: Vec<(DVector<f64>, f64)>, // e'u = b
}

fn condense(dual: bool, x0: &[f64]) -> Condensed {
    let p = example1_problem(dual).unwrap();
    let (a, b) = (p.model.a().clone(), p.model.b().clone());
    let nh = p.horizon;
    let x0 = DVector::from_column_slice(x0);
    let mut h = DMatrix::zeros(nh, nh);
    let mut f = DVector::zeros(nh);
    let mut g = Vec::new();
    let mut e = Vec::new();
    for j in 0..nh {
        let mut row = DVector::zeros(nh);
        row[j] = 1.0;
        g.push((row.clone(), 0.5));
        g.push((-row, 0.5));
        h[(j, j)] += 2.0; // R = 1
    }
    let mut free = x0.clone();
    let mut gam = DMatrix::<f64>::zeros(2, nh);
    for j in 1..=nh {
        free = &a * free;
        gam = &a * gam;
        gam.column_mut(j - 1).copy_from(&b.column(0));
        if j < nh {
            // cost x_j'x_j = (free + gam u)'(free + gam u)
            h += 2.0 * gam.transpose() * &gam;
            f += 2.0 * gam.transpose() * &free;
        }
        for i in 0..2 {
            let r: DVector<f64> = gam.row(i).transpose();
            g.push((r.clone(), 1.0 - free[i]));
            g.push((-r, 1.0 + free[i]));
        }
        if j == nh {
            for i in 0..2 {
                let r: DVector<f64> = gam.row(i).transpose();
                if dual {
                    g.push((r.clone(), 0.225 - free[i]));
                    g.push((-r, 0.225 + free[i]));
                } else {
                    e.push((r, -free[i]));
                }
            }
        }
    }
    Condensed { h, f, g, e }
}

fn kkt_solution(c: &Condensed, guess: &[f64]) -> DVector<f64> {
    let u0 = DVector::from_column_slice(guess);
    let active: Vec<usize> = (0..c.g.len())
        .filter(|&i| (c.g[i].1 - c.g[i].0.dot(&u0)).abs() < 1e-6)
        .collect();
    let nu = c.h.nrows();
    let rows: Vec<&(DVector<f64>, f64)> =
        c.e.iter().chain(active.iter().map(|&i| &c.g[i])).collect();
    let k = rows.len();
    let mut kkt = DMatrix::zeros(nu + k, nu + k);
    let mut rhs = DVector::zeros(nu + k);
    kkt.view_mut((0, 0), (nu, nu)).copy_from(&c.h);
    for (r, (v, b)) in rows.iter().enumerate() {
        for j in 0..nu {
            kkt[(nu + r, j)] = v[j];
            kkt[(j, nu + r)] = v[j];
        }
        rhs[nu + r] = *b;
    }
    for j in 0..nu {
        rhs[j] = -c.f[j];
    }
    let sol = kkt.svd(true, true).solve(&rhs, 1e-12).unwrap();
    let u = sol.rows(0, nu).into_owned();
    // KKT checks: primal feasibility and dual feasibility (inequality multipliers >= 0).
    for (v, b) in &c.g {
        assert!(v.dot(&u) <= b + 1e-9, "independent solution infeasible");
    }
    for (v, b) in &c.e {
        assert!((v.dot(&u) - b).abs() < 1e-9);
    }
    for r in c.e.len()..k {
        assert!(
            sol[nu + r] >= -1e-8,
            "negative multiplier {}: active set not optimal",
            sol[nu + r]
        );
    }
    u
}

#[test]
fn optimal_baselines_match_independent_kkt_solution() {
    let states = [[0.5, 0.5], [0.54, 1.0], [-0.5, -0.5], [0.3, -0.2]];
    for dual in [false, true] {
        let cost = if dual {
            DualModeCost::FullQuadratic
        } else {
            DualModeCost::Exact
        };
        let mut ctrl = OptimalMpc::new(example1_problem(dual).unwrap(), cost, 200).unwrap();
        for x in states {
            ctrl.reset();
            let r = ctrl.step(&x).unwrap();
            assert_eq!(r.mode, StepMode::Recomputed, "dual={dual} x={x:?}");
            let c = condense(dual, &x);
            let u = kkt_solution(&c, &r.plan);
            let diff = (0..u.len())
                .map(|j| (u[j] - r.plan[j]).abs())
                .fold(0.0, f64::max);
            assert!(
                diff < 1e-6,
                "dual={dual} x={x:?}: |u_clarabel - u_kkt| = {diff:e}"
            );
        }
    }
}

#[test]
fn exact_dual_mode_cost_is_not_above_full_quadratic() {
    // The enumeration minimises the discontinuous cost (15) exactly, so its theta-cost is
    // at most that of the full-quadratic plan (which is feasible for the same constraints).
    let w = TerminalSet::symmetric_box(&[0.225, 0.225]);
    for x in [[0.5, 0.5], [1.0, 1.0], [0.54, 1.0]] {
        assert!(!w.contains(&x));
        let mut ex =
            OptimalMpc::new(example1_problem(true).unwrap(), DualModeCost::Exact, 200).unwrap();
        let mut fq = OptimalMpc::new(
            example1_problem(true).unwrap(),
            DualModeCost::FullQuadratic,
            200,
        )
        .unwrap();
        let a = ex.step(&x).unwrap().phi;
        let b = fq.step(&x).unwrap().phi;
        assert!(a <= b + 1e-9, "x={x:?}: exact {a} > full {b}");
    }
}
