//! Stage costs: `L(x,u) = x'Qx + u'Ru` (eq. 8) and the dual-mode `theta(x) L(x,u)` (15–16).

use nalgebra::DMatrix;

use crate::constraint::TerminalSet;
use crate::error::{MpcError, check_len};

/// Quadratic stage cost `x'Qx + u'Ru` with `Q, R` symmetric positive definite.
#[derive(Debug, Clone, PartialEq)]
pub struct QuadraticCost {
    q: DMatrix<f64>,
    r: DMatrix<f64>,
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
        Ok(Self { q, r })
    }

    /// Identity weights `Q = I_n`, `R = I_m` (the paper's examples).
    pub fn identity(n: usize, m: usize) -> Self {
        Self {
            q: DMatrix::identity(n, n),
            r: DMatrix::identity(m, m),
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
        quad_form(&self.q, x)
    }

    /// Full stage cost `x'Qx + u'Ru` (allocation-free).
    pub fn stage(&self, x: &[f64], u: &[f64]) -> f64 {
        quad_form(&self.q, x) + quad_form(&self.r, u)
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
    let s = m.as_slice();
    let mut acc = 0.0;
    for j in 0..n.min(v.len()) {
        let mut col = 0.0;
        for i in 0..n.min(v.len()) {
            col += s[i + j * n] * v[i];
        }
        acc += col * v[j];
    }
    acc
}
