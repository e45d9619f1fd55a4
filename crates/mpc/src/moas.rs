//! Maximal output admissible set (Gilbert & Tan) of `x+ = F x`, `F = A - BK`, for the
//! constraints `x in X`, `-Kx in U` (boxes), as a polytope `{H x <= h}`.
//!
//! `O_t = {x : C F^s x <= d, s = 0..t}`; the first `t` for which every row of
//! `C F^{t+1} x <= d` is redundant on `O_t` (checked by LPs, solved with clarabel) gives
//! `O_inf = O_t` (finite determination holds for Schur-stable `F`, compact constraints).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::{DMatrix, DVector};

use crate::constraint::{BoxConstraints, TerminalSet};
use crate::error::MpcError;

/// Outcome of an LP `max c'x s.t. G x <= h`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LpResult {
    /// Optimal value.
    Optimal(f64),
    /// Unbounded above.
    Unbounded,
    /// Infeasible.
    Infeasible,
    /// Solver did not conclude.
    Failed,
}

fn dense_csc(m: &DMatrix<f64>) -> CscMatrix<f64> {
    let (rows, cols) = m.shape();
    let mut colptr = vec![0usize; cols + 1];
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    for c in 0..cols {
        for r in 0..rows {
            let v = m[(r, c)];
            if v != 0.0 {
                rowval.push(r);
                nzval.push(v);
            }
        }
        colptr[c + 1] = rowval.len();
    }
    CscMatrix::new(rows, cols, colptr, rowval, nzval)
}

/// `max c'x s.t. G x <= h` with clarabel (as an LP: zero quadratic term, non-negative cone).
pub fn lp_max(c: &[f64], g: &DMatrix<f64>, h: &[f64]) -> LpResult {
    let n = g.ncols();
    let p = CscMatrix::new(n, n, vec![0; n + 1], vec![], vec![]);
    let q: Vec<f64> = c.iter().map(|v| -v).collect();
    let a = dense_csc(g);
    let cones = [SupportedConeT::NonnegativeConeT(g.nrows())];
    let settings = DefaultSettings::<f64> {
        verbose: false,
        ..DefaultSettings::default()
    };
    let Ok(mut s) = DefaultSolver::new(&p, &q, &a, h, &cones, settings) else {
        return LpResult::Failed;
    };
    s.solve();
    match s.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => LpResult::Optimal(-s.solution.obj_val),
        SolverStatus::DualInfeasible | SolverStatus::AlmostDualInfeasible => LpResult::Unbounded,
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            LpResult::Infeasible
        }
        _ => LpResult::Failed,
    }
}

/// The maximal output admissible set and how it was determined.
#[derive(Debug, Clone, PartialEq)]
pub struct Moas {
    /// `O_inf` as `{Hx <= h}`.
    pub set: TerminalSet,
    /// Determination index `t*`.
    pub t_star: usize,
    /// LPs solved.
    pub lps: usize,
    /// Per-state disturbance margin (a disturbance in one component at a time):
    /// `min_i (h_i - max_{O_inf} H_i F x) / |H_ij|`.
    pub disturbance_margin: Vec<f64>,
}

/// Compute `O_inf` for `F` with constraints `X` (state box) and `-Kx in U` (input box).
pub fn maximal_output_admissible_set(
    f: &DMatrix<f64>,
    k: &DMatrix<f64>,
    bounds: &BoxConstraints,
    max_t: usize,
) -> Result<Moas, MpcError> {
    let n = f.nrows();
    let m = k.nrows();
    crate::error::check_len("maximal_output_admissible_set F columns", f.ncols(), n)?;
    crate::error::check_len("maximal_output_admissible_set K columns", k.ncols(), n)?;
    bounds.validate(n, m)?;
    let mut c_rows: Vec<Vec<f64>> = Vec::new();
    let mut d: Vec<f64> = Vec::new();
    for i in 0..n {
        let mut e = vec![0.0; n];
        e[i] = 1.0;
        if bounds.x_max[i].is_finite() {
            c_rows.push(e.clone());
            d.push(bounds.x_max[i]);
        }
        if bounds.x_min[i].is_finite() {
            c_rows.push(e.iter().map(|v| -v).collect());
            d.push(-bounds.x_min[i]);
        }
    }
    for r in 0..m {
        let kr: Vec<f64> = (0..n).map(|j| k[(r, j)]).collect();
        if bounds.u_max[r].is_finite() {
            c_rows.push(kr.iter().map(|v| -v).collect()); // -K_r x <= u_max
            d.push(bounds.u_max[r]);
        }
        if bounds.u_min[r].is_finite() {
            c_rows.push(kr.clone()); // K_r x <= -u_min
            d.push(-bounds.u_min[r]);
        }
    }
    if c_rows.is_empty() {
        return Err(MpcError::Invalid {
            what: "maximal_output_admissible_set bounds",
            why: "no finite constraint".into(),
        });
    }
    let c = DMatrix::from_fn(c_rows.len(), n, |i, j| c_rows[i][j]);
    let mut h_rows: Vec<Vec<f64>> = c_rows.clone();
    let mut h_b: Vec<f64> = d.clone();
    let mut cf = c.clone();
    let mut lps = 0;
    for t in 0..max_t {
        cf = &cf * f; // C F^{t+1}
        let g = DMatrix::from_fn(h_rows.len(), n, |i, j| h_rows[i][j]);
        let mut redundant = true;
        let mut new_rows = Vec::new();
        for i in 0..cf.nrows() {
            let row: Vec<f64> = (0..n).map(|j| cf[(i, j)]).collect();
            lps += 1;
            let red = match lp_max(&row, &g, &h_b) {
                LpResult::Optimal(v) => v <= d[i] + 1e-9,
                _ => false,
            };
            if !red {
                redundant = false;
                new_rows.push((row, d[i]));
            }
        }
        if redundant {
            let (h_rows, h_b) = remove_redundant(h_rows, h_b, &mut lps);
            let h = DMatrix::from_fn(h_rows.len(), n, |i, j| h_rows[i][j]);
            let hb = DVector::from_vec(h_b);
            let margin = moas_margin(f, &h, &hb, &mut lps);
            return Ok(Moas {
                set: TerminalSet::Polytope { h, b: hb },
                t_star: t,
                lps,
                disturbance_margin: margin,
            });
        }
        for (row, di) in new_rows {
            h_rows.push(row);
            h_b.push(di);
        }
    }
    Err(MpcError::Numerical {
        what: "maximal output admissible set",
        why: format!("not finitely determined within t = {max_t}"),
    })
}

/// Drop rows implied by the others (one LP per row; a row is kept when its LP does not
/// prove it redundant).
fn remove_redundant(
    mut rows: Vec<Vec<f64>>,
    mut b: Vec<f64>,
    lps: &mut usize,
) -> (Vec<Vec<f64>>, Vec<f64>) {
    let mut i = 0;
    while i < rows.len() && rows.len() > 1 {
        let n = rows[i].len();
        let others: Vec<usize> = (0..rows.len()).filter(|&r| r != i).collect();
        let g = DMatrix::from_fn(others.len(), n, |r, j| rows[others[r]][j]);
        let h: Vec<f64> = others.iter().map(|&r| b[r]).collect();
        *lps += 1;
        let redundant =
            matches!(lp_max(&rows[i], &g, &h), LpResult::Optimal(v) if v <= b[i] + 1e-9);
        if redundant {
            rows.remove(i);
            b.remove(i);
        } else {
            i += 1;
        }
    }
    (rows, b)
}

fn moas_margin(f: &DMatrix<f64>, h: &DMatrix<f64>, hb: &DVector<f64>, lps: &mut usize) -> Vec<f64> {
    let n = f.nrows();
    let hf = h * f;
    let hbs: Vec<f64> = hb.iter().copied().collect();
    let slack: Vec<f64> = (0..h.nrows())
        .map(|i| {
            *lps += 1;
            let row: Vec<f64> = (0..n).map(|j| hf[(i, j)]).collect();
            match lp_max(&row, h, &hbs) {
                LpResult::Optimal(v) => (hb[i] - v).max(0.0),
                _ => 0.0,
            }
        })
        .collect();
    (0..n)
        .map(|j| {
            (0..h.nrows())
                .filter(|&i| h[(i, j)].abs() > 1e-12)
                .map(|i| slack[i] / h[(i, j)].abs())
                .fold(f64::INFINITY, f64::min)
        })
        .collect()
}
