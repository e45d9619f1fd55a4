//! Stage costs: `L(x,u) = x'Qx + u'Ru` (eq. 8) and the dual-mode `theta(x) L(x,u)` (15–16).

use nalgebra::DMatrix;

use crate::constraint::TerminalSet;
use crate::error::{MpcError, check_len};

/// Quadratic stage cost `x'Qx + u'Ru` with `Q, R` symmetric positive definite.
#[derive(Debug, Clone, PartialEq)]
pub struct QuadraticCost {
    q: DMatrix<f64>,
    r: DMatrix<f64>,
    /// Diagonals of `Q` and `R` when both are diagonal (the fast path of [`Self::stage`]).
    diag: Option<(Vec<f64>, Vec<f64>)>,
}

fn diagonal(m: &DMatrix<f64>) -> Option<Vec<f64>> {
    let n = m.nrows();
    let off_zero = (0..n).all(|j| (0..n).all(|i| i == j || m[(i, j)] == 0.0));
    off_zero.then(|| (0..n).map(|i| m[(i, i)]).collect())
}

impl QuadraticCost {
    /// Build and validate (`Q` `n x n`, `R` `m x m`, both symmetric positive definite).
    pub fn new(q: DMatrix<f64>, r: DMatrix<f64>) -> Result<Self, MpcError> {
        for (what, m) in [("QuadraticCost.Q", &q), ("QuadraticCost.R", &r)] {
            check_len(what, m.ncols(), m.nrows())?;
            if m.nrows() == 0 || m.iter().any(|v| !v.is_finite()) {
                return Err(MpcError::Invalid {
                    what,
                    why: "empty or non-finite".into(),
                });
            }
            if (m - m.transpose()).amax() > 1e-12 * (1.0 + m.amax()) {
                return Err(MpcError::Invalid {
                    what,
                    why: "not symmetric".into(),
                });
            }
            if m.clone().cholesky().is_none() {
                return Err(MpcError::Invalid {
                    what,
                    why: "not positive definite".into(),
                });
            }
        }
        let diag = diagonal(&q).zip(diagonal(&r));
        Ok(Self { q, r, diag })
    }

    /// Identity weights `Q = I_n`, `R = I_m` (the paper's examples).
    pub fn identity(n: usize, m: usize) -> Self {
        Self {
            q: DMatrix::identity(n, n),
            r: DMatrix::identity(m, m),
            diag: Some((vec![1.0; n], vec![1.0; m])),
        }
    }

    /// `Q`.
    pub fn q(&self) -> &DMatrix<f64> {
        &self.q
    }

    /// `R`.
    pub fn r(&self) -> &DMatrix<f64> {
        &self.r
    }

    /// `x'Qx` (allocation-free).
    pub fn state_term(&self, x: &[f64]) -> f64 {
        match &self.diag {
            Some((dq, _)) => diag_form(dq, x),
            None => quad_form(&self.q, x),
        }
    }

    /// Full stage cost `x'Qx + u'Ru` (allocation-free).
    pub fn stage(&self, x: &[f64], u: &[f64]) -> f64 {
        match &self.diag {
            Some((dq, dr)) => diag_form(dq, x) + diag_form(dr, u),
            None => quad_form(&self.q, x) + quad_form(&self.r, u),
        }
    }

    /// Dual-mode stage cost (15): `theta(x) (x'Qx + u'Ru)` with `theta = 0` in `W` (16).
    pub fn stage_dual(&self, x: &[f64], u: &[f64], w: Option<&TerminalSet>) -> f64 {
        match w {
            Some(set) if set.contains(x) => 0.0,
            _ => self.stage(x, u),
        }
    }
}

/// `v' M v` for a column-major square `M` (allocation-free).
pub fn quad_form(m: &DMatrix<f64>, v: &[f64]) -> f64 {
    let n = m.nrows();
    let k = n.min(v.len());
    let v = &v[..k];
    let mut acc = 0.0;
    // Same order as `sum_j (sum_i M_ij v_i) v_j`, without per-element bounds checks.
    for (col, vj) in m.as_slice().chunks_exact(n.max(1)).zip(v) {
        let mut c = 0.0;
        for (mij, vi) in col.iter().zip(v) {
            c += mij * vi;
        }
        acc += c * vj;
    }
    acc
}

/// `v' M v` from the upper triangle of a column-major square `M`:
/// `sum_j v_j (M_jj v_j + 2 sum_{i<j} M_ij v_i)` (allocation-free). Equal to [`quad_form`]
/// up to rounding when `M` is symmetric, at about half the work (the terminal-set level is
/// evaluated once per predicted stage on the warm-start path).
pub fn sym_quad_form(m: &DMatrix<f64>, v: &[f64]) -> f64 {
    let n = m.nrows();
    let k = n.min(v.len());
    let v = &v[..k];
    let mut acc = 0.0;
    for (j, (col, vj)) in m.as_slice().chunks_exact(n.max(1)).zip(v).enumerate() {
        let (upper, diag) = col.split_at(j.min(col.len()));
        let mut c = 0.0;
        for (mij, vi) in upper.iter().zip(v) {
            c += mij * vi;
        }
        let d = diag.first().copied().unwrap_or(0.0);
        acc += vj * (d * vj + 2.0 * c);
    }
    acc
}

/// `v' diag(d) v` summed in the order of [`quad_form`] (equal to it for a diagonal matrix
/// with diagonal `d`: the skipped products are exact zeros).
fn diag_form(d: &[f64], v: &[f64]) -> f64 {
    d.iter()
        .zip(v)
        .fold(0.0, |acc, (di, vi)| acc + di * vi * vi)
}
