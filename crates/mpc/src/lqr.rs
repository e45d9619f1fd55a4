//! Discrete LQR (DARE by the structure-preserving doubling algorithm) and the discrete
//! Lyapunov equation `P = F'PF + Q` of the Appendix.
//!
//! Sign convention: the LQR law is `u = -K x`, so the closed loop is `F = A - B K`.
//! (The Appendix writes `h_L(x) = K x` with `A + B K` stable; its `K` is our `-K`.)

use nalgebra::DMatrix;

use crate::error::{MpcError, check_len};

/// Result of the discrete LQR design.
#[derive(Debug, Clone, PartialEq)]
pub struct Lqr {
    /// Gain `K` (`m x n`), law `u = -K x`.
    pub k: DMatrix<f64>,
    /// Stabilising DARE solution `P_dare`.
    pub p_dare: DMatrix<f64>,
    /// Closed loop `F = A - B K`.
    pub f: DMatrix<f64>,
    /// Spectral radius of `F`.
    pub spectral_radius: f64,
}

/// Solve the DARE `P = A'PA - A'PB (R + B'PB)^{-1} B'PA + Q` and return the LQR gain.
pub fn dlqr(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<Lqr, MpcError> {
    let n = a.nrows();
    let m = b.ncols();
    check_len("dlqr A columns", a.ncols(), n)?;
    check_len("dlqr B rows", b.nrows(), n)?;
    check_len("dlqr Q rows", q.nrows(), n)?;
    check_len("dlqr R rows", r.nrows(), m)?;
    let num = |why: &str| MpcError::Numerical {
        what: "DARE (doubling algorithm)",
        why: why.to_string(),
    };
    let r_inv = r
        .clone()
        .try_inverse()
        .ok_or_else(|| num("R is singular"))?;
    // Structure-preserving doubling: A_k, G_k, H_k with H_k -> P (quadratic convergence).
    let mut ak = a.clone();
    let mut gk = b * &r_inv * b.transpose();
    let mut hk = q.clone();
    let eye = DMatrix::<f64>::identity(n, n);
    let mut converged = false;
    for _ in 0..200 {
        let w = (&eye + &gk * &hk)
            .try_inverse()
            .ok_or_else(|| num("I + G H singular (system not stabilisable?)"))?;
        let a_next = &ak * &w * &ak;
        let g_next = &gk + &ak * &w * &gk * ak.transpose();
        let h_next = &hk + ak.transpose() * &hk * &w * &ak;
        let delta = (&h_next - &hk).amax() / (1.0 + h_next.amax());
        ak = a_next;
        gk = g_next;
        hk = h_next;
        if !hk.iter().all(|v| v.is_finite()) {
            return Err(num("diverged (system not stabilisable/detectable?)"));
        }
        if delta < 1e-14 {
            converged = true;
            break;
        }
    }
    if !converged {
        return Err(num("no convergence in 200 doublings"));
    }
    let p = (&hk + hk.transpose()) * 0.5;
    let s = r + b.transpose() * &p * b;
    let k = s
        .lu()
        .solve(&(b.transpose() * &p * a))
        .ok_or_else(|| num("R + B'PB singular"))?;
    let f = a - b * &k;
    let spectral_radius = spectral_radius(&f);
    if spectral_radius >= 1.0 {
        return Err(num("closed loop A - BK is not Schur stable"));
    }
    Ok(Lqr {
        k,
        p_dare: p,
        f,
        spectral_radius,
    })
}

/// Solve the discrete Lyapunov equation `P = F'PF + Q` (Kronecker form, exact up to LU).
pub fn dlyap(f: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<DMatrix<f64>, MpcError> {
    let n = f.nrows();
    check_len("dlyap F columns", f.ncols(), n)?;
    check_len("dlyap Q rows", q.nrows(), n)?;
    // vec(F'PF) = (F' ⊗ F') vec(P)  (column-major vec).
    let ft = f.transpose();
    let kron = ft.kronecker(&ft);
    let lhs = DMatrix::<f64>::identity(n * n, n * n) - kron;
    let rhs = nalgebra::DVector::from_column_slice(q.as_slice());
    let sol = lhs.lu().solve(&rhs).ok_or_else(|| MpcError::Numerical {
        what: "Lyapunov equation P = F'PF + Q",
        why: "F has an eigenvalue pair with product 1 (not stable)".into(),
    })?;
    let p = DMatrix::from_column_slice(n, n, sol.as_slice());
    Ok((&p + p.transpose()) * 0.5)
}

/// Spectral radius of a square matrix.
pub fn spectral_radius(m: &DMatrix<f64>) -> f64 {
    m.complex_eigenvalues()
        .iter()
        .fold(0.0_f64, |acc, z| acc.max(z.norm()))
}

/// Induced infinity norm (max absolute row sum).
pub fn norm_inf(m: &DMatrix<f64>) -> f64 {
    m.row_iter()
        .map(|r| r.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// Induced 2-norm (largest singular value).
pub fn norm_2(m: &DMatrix<f64>) -> f64 {
    if m.is_empty() {
        return 0.0;
    }
    m.clone()
        .singular_values()
        .iter()
        .fold(0.0, |a, v| a.max(*v))
}

/// Extreme eigenvalues `(min, max)` of a symmetric matrix.
pub fn sym_eig_range(m: &DMatrix<f64>) -> (f64, f64) {
    let e = m.clone().symmetric_eigenvalues();
    let lo = e.iter().fold(f64::INFINITY, |a, v| a.min(*v));
    let hi = e.iter().fold(f64::NEG_INFINITY, |a, v| a.max(*v));
    (lo, hi)
}
