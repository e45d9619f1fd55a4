//! Example 1, optimal classical MPC (Fig. 1), through the real `sim-loop`: at every step
//! the applied input and the whole plan equal an independent solution of the same QP to
//! 1e-6.
//!
//! The QP (Scokaert, Mayne & Rawlings, Section V, Example 1; eqs. 8, 9, 12): from the
//! controller's state `x`, minimise `phi = sum_{j<N} x_j'x_j + u_j^2` over `u_0..u_{N-1}`
//! subject to `x_{j+1} = A x_j + B u_j`, `x_0 = x`, `|u_j| <= 0.5`, `||x_j||_inf <= 1`
//! (`j = 1..N`) and `x_N = 0`, with `N = 5`, `A = [[2, -0.96], [1, 0]]`, `B = [1, 0]'`.
//!
//! Our solver (own code, nalgebra only): condense to `u` (`x_j = F_j x + G_j u`), then,
//! since the problem is tiny (5 unknowns, 2 equalities, 26 inequalities), enumerate the
//! active sets of at most 3 inequalities (`5 - 2` degrees of freedom: by Caratheodory a
//! KKT point has multipliers on at most 3 independent active rows), solve each
//! equality-constrained KKT system and keep the one that is primal feasible with
//! nonnegative multipliers. The problem is strictly convex, so that point is the unique
//! optimum; its KKT conditions are verified explicitly before it is used.

use crate::common::*;
use nalgebra::{DMatrix, DVector};

const N: usize = 5;
const U_MAX: f64 = 0.5;
const X_MAX: f64 = 1.0;

fn a() -> DMatrix<f64> {
    DMatrix::from_row_slice(2, 2, &[2.0, -0.96, 1.0, 0.0])
}

fn b() -> DMatrix<f64> {
    DMatrix::from_row_slice(2, 1, &[1.0, 0.0])
}

/// `x_j = F_j x + G_j u` for `j = 0..=N`.
fn condensed() -> (Vec<DMatrix<f64>>, Vec<DMatrix<f64>>) {
    let (a, b) = (a(), b());
    let mut f = vec![DMatrix::identity(2, 2)];
    let mut g = vec![DMatrix::zeros(2, N)];
    for j in 0..N {
        let fj = &a * &f[j];
        let mut gj = &a * &g[j];
        gj.view_mut((0, j), (2, 1)).copy_from(&b);
        f.push(fj);
        g.push(gj);
    }
    (f, g)
}

/// The QP data at state `x`: `min 1/2 u'Hu + c'u` s.t. `E u = e`, `C u <= d`.
struct Qp {
    h: DMatrix<f64>,
    c: DVector<f64>,
    e_mat: DMatrix<f64>,
    e_vec: DVector<f64>,
    c_mat: DMatrix<f64>,
    d_vec: DVector<f64>,
}

fn qp_at(x: &DVector<f64>) -> Qp {
    let (f, g) = condensed();
    // phi = x'x + sum_{j=1}^{N-1} |F_j x + G_j u|^2 + |u|^2 (x_0 = x is not a decision).
    let mut h = DMatrix::identity(N, N) * 2.0;
    let mut c = DVector::zeros(N);
    for j in 1..N {
        h += g[j].transpose() * &g[j] * 2.0;
        c += g[j].transpose() * (&f[j] * x) * 2.0;
    }
    let e_mat = g[N].clone();
    let e_vec = -(&f[N] * x);
    // Inequalities: +-u_i <= U_MAX; +-(x_j)_r <= X_MAX for j = 1..N-1 (x_N = 0 anyway).
    let rows = 2 * N + 2 * 2 * (N - 1);
    let mut c_mat = DMatrix::zeros(rows, N);
    let mut d_vec = DVector::zeros(rows);
    let mut r = 0;
    for i in 0..N {
        for s in [1.0, -1.0] {
            c_mat[(r, i)] = s;
            d_vec[r] = U_MAX;
            r += 1;
        }
    }
    for j in 1..N {
        let fx = &f[j] * x;
        for comp in 0..2 {
            for s in [1.0, -1.0] {
                c_mat.row_mut(r).copy_from(&(g[j].row(comp) * s));
                d_vec[r] = X_MAX - s * fx[comp];
                r += 1;
            }
        }
    }
    Qp {
        h,
        c,
        e_mat,
        e_vec,
        c_mat,
        d_vec,
    }
}

/// The KKT point of the QP with the inequalities `active` held as equalities, if the KKT
/// matrix is regular: `(u, nu, lambda)`.
fn solve_active(qp: &Qp, active: &[usize]) -> Option<(DVector<f64>, DVector<f64>, DVector<f64>)> {
    let ne = qp.e_mat.nrows();
    let na = active.len();
    let dim = N + ne + na;
    let mut k = DMatrix::zeros(dim, dim);
    let mut rhs = DVector::zeros(dim);
    k.view_mut((0, 0), (N, N)).copy_from(&qp.h);
    k.view_mut((N, 0), (ne, N)).copy_from(&qp.e_mat);
    k.view_mut((0, N), (N, ne)).copy_from(&qp.e_mat.transpose());
    rhs.rows_mut(0, N).copy_from(&(-&qp.c));
    rhs.rows_mut(N, ne).copy_from(&qp.e_vec);
    for (i, &row) in active.iter().enumerate() {
        let a_row = qp.c_mat.row(row);
        k.view_mut((N + ne + i, 0), (1, N)).copy_from(&a_row);
        k.view_mut((0, N + ne + i), (N, 1))
            .copy_from(&a_row.transpose());
        rhs[N + ne + i] = qp.d_vec[row];
    }
    let svd = k.clone().svd(false, false);
    let smax = svd.singular_values.max();
    let smin = svd.singular_values.min();
    if smin <= 1e-10 * smax {
        return None;
    }
    let sol = k.lu().solve(&rhs)?;
    Some((
        sol.rows(0, N).into_owned(),
        sol.rows(N, ne).into_owned(),
        sol.rows(N + ne, na).into_owned(),
    ))
}

/// Checks the KKT conditions of `(u, nu, lambda on active)`; returns the worst residual.
fn kkt_residual(
    qp: &Qp,
    u: &DVector<f64>,
    nu: &DVector<f64>,
    active: &[usize],
    lam: &DVector<f64>,
) -> f64 {
    // Stationarity: H u + c + E' nu + C_A' lambda = 0.
    let mut grad = &qp.h * u + &qp.c + qp.e_mat.transpose() * nu;
    for (i, &row) in active.iter().enumerate() {
        grad += qp.c_mat.row(row).transpose() * lam[i];
    }
    let stationarity = grad.amax();
    let equality = (&qp.e_mat * u - &qp.e_vec).amax();
    let slack = &qp.d_vec - &qp.c_mat * u;
    let primal = slack.iter().fold(0.0_f64, |w, s| w.max(-s));
    let dual = lam.iter().fold(0.0_f64, |w, l| w.max(-l));
    let complementarity = active
        .iter()
        .zip(lam.iter())
        .fold(0.0_f64, |w, (&row, l)| w.max((l * slack[row]).abs()));
    stationarity
        .max(equality)
        .max(primal)
        .max(dual)
        .max(complementarity)
}

/// The optimal plan at `x`, by active-set enumeration, KKT-verified.
fn solve_qp(x: &DVector<f64>) -> DVector<f64> {
    const FEAS: f64 = 1e-9;
    let qp = qp_at(x);
    let rows = qp.c_mat.nrows();
    let mut sets: Vec<Vec<usize>> = vec![vec![]];
    for i in 0..rows {
        sets.push(vec![i]);
        for j in i + 1..rows {
            sets.push(vec![i, j]);
            for k in j + 1..rows {
                sets.push(vec![i, j, k]);
            }
        }
    }
    for active in sets {
        let Some((u, nu, lam)) = solve_active(&qp, &active) else {
            continue;
        };
        let feasible = (&qp.d_vec - &qp.c_mat * &u).iter().all(|s| *s >= -FEAS);
        let dual_ok = lam.iter().all(|l| *l >= -FEAS);
        if feasible && dual_ok {
            let res = kkt_residual(&qp, &u, &nu, &active, &lam);
            assert!(
                res <= 1e-8,
                "x = {x}: KKT residual {res:e} at active set {active:?}"
            );
            return u;
        }
    }
    panic!("x = {x}: no KKT point found (QP infeasible?)")
}

fn rollout(x: &DVector<f64>, u: &DVector<f64>) -> Vec<DVector<f64>> {
    let (a, b) = (a(), b());
    let mut xs = vec![x.clone()];
    for j in 0..N {
        let next = &a * &xs[j] + &b * u[j];
        xs.push(next);
    }
    xs
}

#[test]
fn own_qp_solver_solves_a_known_unconstrained_case() {
    // At a state this small no inequality is active, so the optimum is the
    // equality-constrained minimiser; compute it a second way (null-space method:
    // u = u_p + Z w with E u_p = e, E Z = 0, w minimising the reduced quadratic).
    let x = DVector::from_vec(vec![0.01, -0.02]);
    let qp = qp_at(&x);
    let u = solve_qp(&x);
    let svd = qp.e_mat.clone().svd(true, true);
    let u_p = svd.solve(&qp.e_vec, 1e-12).expect("pseudo-inverse");
    let v_t = svd.v_t.expect("V'");
    let full = DMatrix::identity(N, N) - v_t.transpose() * &v_t;
    let z_svd = full.svd(true, false);
    let z = z_svd.u.expect("U").columns(0, N - 2).into_owned();
    let hz = z.transpose() * &qp.h * &z;
    let w = -hz
        .lu()
        .solve(&(z.transpose() * (&qp.h * &u_p + &qp.c)))
        .expect("reduced Hessian regular");
    let u_ns = &u_p + &z * w;
    assert!(
        (&u - &u_ns).amax() <= 1e-12,
        "active set {u} vs null space {u_ns}"
    );
    assert!(u.amax() < U_MAX);
}

#[test]
fn example1_classical_optimal_matches_an_independent_qp_at_every_step() {
    let dir = scratch("example1-qp");
    let trace = paper_trace("example1-classical-optimal", &dir);
    // 20 s at dt = 1 s.
    assert_eq!(trace.len(), 20, "trace steps");
    let (a, b) = (a(), b());
    let mut x_own = DVector::from_vec(vec![1.0, 1.0]); // x0 = (1, 1)
    let mut worst_u: f64 = 0.0;
    let mut worst_x: f64 = 0.0;
    for (i, row) in trace.iter().enumerate() {
        let k = num(&row["k"], "k") as usize;
        assert_eq!(k, i, "trace steps in order");
        let x = DVector::from_vec(vec_f64(&row["x"], "x"));
        // The closed loop itself: the plant is the model, so x_k follows our own loop.
        let dx = (&x - &x_own).amax();
        worst_x = worst_x.max(dx);
        assert!(dx <= 1e-6, "k = {k}: x = {x} vs our closed loop {x_own}");

        let u_star = solve_qp(&x);
        let xs = rollout(&x, &u_star);
        let u = vec_f64(&row["u"], "u");
        assert_eq!(u.len(), 1);
        let du = (u[0] - u_star[0]).abs();
        worst_u = worst_u.max(du);
        assert!(
            du <= 1e-6,
            "k = {k}: applied u = {} vs QP {}",
            u[0],
            u_star[0]
        );

        let plan_u = rows_f64(&row["plan_u"], "plan_u");
        assert_eq!(plan_u.len(), N, "k = {k}: plan_u is N x m");
        for (j, uj) in plan_u.iter().enumerate() {
            assert_eq!(uj.len(), 1);
            assert!(
                (uj[0] - u_star[j]).abs() <= 1e-6,
                "k = {k}: plan_u[{j}] = {} vs QP {}",
                uj[0],
                u_star[j]
            );
        }
        let plan_x = rows_f64(&row["plan_x"], "plan_x");
        assert_eq!(plan_x.len(), N + 1, "k = {k}: plan_x is (N+1) x n");
        for (j, xj) in plan_x.iter().enumerate() {
            for c in 0..2 {
                assert!(
                    (xj[c] - xs[j][c]).abs() <= 1e-6,
                    "k = {k}: plan_x[{j}][{c}] = {} vs QP {}",
                    xj[c],
                    xs[j][c]
                );
            }
        }
        // The optimal cost phi(x) = sum_{j<N} x_j'x_j + u_j^2.
        let phi_star: f64 = (0..N)
            .map(|j| xs[j].norm_squared() + u_star[j].powi(2))
            .sum();
        let phi = num(&row["phi"], "phi (outside W it is always given)");
        assert!(
            (phi - phi_star).abs() <= 1e-6 * (1.0 + phi_star),
            "k = {k}: phi = {phi} vs QP {phi_star}"
        );
        let mode = row["mode"].as_str().unwrap_or("?");
        assert_ne!(mode, "failed", "k = {k}");
        x_own = &a * &x_own + &b * u_star[0];
    }
    eprintln!(
        "example1-classical-optimal: {} steps, max |u - u_QP| = {worst_u:.2e}, \
         max |x - x_own| = {worst_x:.2e}",
        trace.len()
    );
    std::fs::remove_dir_all(&dir).ok();
}
