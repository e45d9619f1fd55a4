//! The optimal-control QP: dynamics, stage-wise quadratic objective, boxes, terminal set
//! and the optional cost-decrease constraint, validated once.

use nalgebra::DMatrix;

use crate::dense::cholesky_in_place;
use crate::error::OcpError;

/// The terminal constraint on `x_N`.
#[derive(Debug, Clone, PartialEq)]
pub enum Terminal {
    /// No terminal constraint.
    None,
    /// `x_N = 0`.
    Equality,
    /// `x_N' P_f x_N <= alpha` with `P_f` positive definite and `alpha > 0`.
    Ellipsoid {
        /// `P_f`, `n x n`.
        p_f: DMatrix<f64>,
        /// The level `alpha`.
        alpha: f64,
    },
}

/// The cost-decrease constraint
/// `sum_{k<N} x_k'Q x_k + u_k'R u_k + x_N'P x_N <= c` over the whole horizon (`x_0` given,
/// so its term is a constant); the bound `c` is set per solve.
#[derive(Debug, Clone, PartialEq)]
pub struct Decrease {
    /// `Q`, `n x n`, positive semidefinite.
    pub q: DMatrix<f64>,
    /// `R`, `m x m`, positive semidefinite.
    pub r: DMatrix<f64>,
    /// `P`, `n x n`, positive semidefinite.
    pub p: DMatrix<f64>,
}

/// A time-invariant linear MPC problem with a stage-wise quadratic objective
///
/// `sum_{k<N} (x_k'Q_k x_k + q_k'x_k + u_k'R_k u_k + r_k'u_k) + x_N'Q_N x_N + q_N'x_N`
///
/// (note: no factor 1/2, as in the project's cost `x'Qx + u'Ru`). The linear terms are set
/// per solve on the solver (`Solver::linear_terms_mut`).
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    /// `A`, `n x n`.
    pub a: DMatrix<f64>,
    /// `B`, `n x m`.
    pub b: DMatrix<f64>,
    /// Horizon `N >= 1`.
    pub horizon: usize,
    /// `Q_k`, `k = 0..=N` (`Q_N` is the terminal weight `P`; `Q_0` only adds a constant).
    pub state_weight: Vec<DMatrix<f64>>,
    /// `R_k`, `k = 0..N`, positive definite.
    pub input_weight: Vec<DMatrix<f64>>,
    /// `u_min`, `m` entries, `-inf` allowed.
    pub u_min: Vec<f64>,
    /// `u_max`, `m` entries, `+inf` allowed.
    pub u_max: Vec<f64>,
    /// `x_min`, `n` entries, applied to `x_1..x_N`.
    pub x_min: Vec<f64>,
    /// `x_max`, `n` entries, applied to `x_1..x_N`.
    pub x_max: Vec<f64>,
    /// The terminal constraint.
    pub terminal: Terminal,
    /// The optional cost-decrease constraint.
    pub decrease: Option<Decrease>,
}

impl Problem {
    /// A problem with the time-invariant cost `sum x'Qx + u'Ru + x_N'Px_N`, no bounds and
    /// no terminal constraint.
    pub fn new(
        a: DMatrix<f64>,
        b: DMatrix<f64>,
        horizon: usize,
        q: &DMatrix<f64>,
        r: &DMatrix<f64>,
        p: &DMatrix<f64>,
    ) -> Self {
        let (n, m) = (a.nrows(), b.ncols());
        let mut state_weight = vec![q.clone(); horizon + 1];
        if let Some(last) = state_weight.last_mut() {
            *last = p.clone();
        }
        Self {
            a,
            b,
            horizon,
            state_weight,
            input_weight: vec![r.clone(); horizon],
            u_min: vec![f64::NEG_INFINITY; m],
            u_max: vec![f64::INFINITY; m],
            x_min: vec![f64::NEG_INFINITY; n],
            x_max: vec![f64::INFINITY; n],
            terminal: Terminal::None,
            decrease: None,
        }
    }

    /// State dimension `n`.
    pub fn n(&self) -> usize {
        self.a.nrows()
    }

    /// Input dimension `m`.
    pub fn m(&self) -> usize {
        self.b.ncols()
    }

    /// Checks shapes, finiteness, bound order and definiteness.
    ///
    /// # Errors
    /// [`OcpError`] naming the offending field.
    pub fn validate(&self) -> Result<(), OcpError> {
        let (n, m) = (self.a.nrows(), self.b.ncols());
        if n == 0 || self.a.ncols() != n {
            return Err(OcpError::field(
                "A",
                format!("must be square and non-empty, is {}x{}", n, self.a.ncols()),
            ));
        }
        if m == 0 || self.b.nrows() != n {
            return Err(OcpError::field(
                "B",
                format!("must be {n}xm with m >= 1, is {}x{}", self.b.nrows(), m),
            ));
        }
        if self.horizon == 0 {
            return Err(OcpError::field("N", "must be at least 1"));
        }
        finite_matrix("A", &self.a)?;
        finite_matrix("B", &self.b)?;
        if self.state_weight.len() != self.horizon + 1 {
            return Err(OcpError::field(
                "Q",
                format!("needs N + 1 = {} stage weights", self.horizon + 1),
            ));
        }
        if self.input_weight.len() != self.horizon {
            return Err(OcpError::field(
                "R",
                format!("needs N = {} stage weights", self.horizon),
            ));
        }
        for (k, q) in self.state_weight.iter().enumerate() {
            let name = if k == self.horizon { "P" } else { "Q" };
            square(name, q, n)?;
            semidefinite(name, q)?;
        }
        for r in &self.input_weight {
            square("R", r, m)?;
            definite("R", r)?;
        }
        bounds("u_min", "u_max", &self.u_min, &self.u_max, m)?;
        bounds("x_min", "x_max", &self.x_min, &self.x_max, n)?;
        if let Terminal::Ellipsoid { p_f, alpha } = &self.terminal {
            square("terminal.P", p_f, n)?;
            definite("terminal.P", p_f)?;
            if !(alpha.is_finite() && *alpha > 0.0) {
                return Err(OcpError::field(
                    "terminal.alpha",
                    format!("must be finite and positive, is {alpha}"),
                ));
            }
        }
        if let Some(d) = &self.decrease {
            square("decrease.Q", &d.q, n)?;
            semidefinite("decrease.Q", &d.q)?;
            square("decrease.R", &d.r, m)?;
            semidefinite("decrease.R", &d.r)?;
            square("decrease.P", &d.p, n)?;
            semidefinite("decrease.P", &d.p)?;
        }
        Ok(())
    }
}

fn finite_matrix(field: &str, a: &DMatrix<f64>) -> Result<(), OcpError> {
    if a.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(OcpError::field(field, "has a non-finite entry"))
    }
}

fn square(field: &str, a: &DMatrix<f64>, n: usize) -> Result<(), OcpError> {
    if a.nrows() != n || a.ncols() != n {
        return Err(OcpError::field(
            field,
            format!("must be {n}x{n}, is {}x{}", a.nrows(), a.ncols()),
        ));
    }
    finite_matrix(field, a)?;
    let asym = (a - a.transpose()).amax();
    if asym > 1e-9 * (1.0 + a.amax()) {
        return Err(OcpError::field(
            field,
            format!("must be symmetric (asymmetry {asym:e})"),
        ));
    }
    Ok(())
}

fn definite(field: &str, a: &DMatrix<f64>) -> Result<(), OcpError> {
    factors_with_shift(field, a, 0.0, "definite")
}

fn semidefinite(field: &str, a: &DMatrix<f64>) -> Result<(), OcpError> {
    // A PSD matrix plus a shift of its scale's rounding level factors; one with a
    // clearly negative eigenvalue does not.
    factors_with_shift(field, a, 1e-10 * (1.0 + a.amax()), "semidefinite")
}

/// Whether `a + shift I` has a Cholesky factor; else the error names `field` and `kind`.
fn factors_with_shift(
    field: &str,
    a: &DMatrix<f64>,
    shift: f64,
    kind: &'static str,
) -> Result<(), OcpError> {
    let mut c = a.clone();
    for i in 0..a.nrows() {
        c[(i, i)] += shift;
    }
    if cholesky_in_place(&mut c) {
        Ok(())
    } else {
        Err(OcpError::NotDefinite {
            field: field.into(),
            kind,
        })
    }
}

fn bounds(
    lo_name: &str,
    hi_name: &str,
    lo: &[f64],
    hi: &[f64],
    len: usize,
) -> Result<(), OcpError> {
    if lo.len() != len {
        return Err(OcpError::field(
            lo_name,
            format!("needs {len} entries, has {}", lo.len()),
        ));
    }
    if hi.len() != len {
        return Err(OcpError::field(
            hi_name,
            format!("needs {len} entries, has {}", hi.len()),
        ));
    }
    for (i, (l, h)) in lo.iter().zip(hi).enumerate() {
        if l.is_nan() || *l == f64::INFINITY {
            return Err(OcpError::field(lo_name, format!("entry {i} is {l}")));
        }
        if h.is_nan() || *h == f64::NEG_INFINITY {
            return Err(OcpError::field(hi_name, format!("entry {i} is {h}")));
        }
        if l > h {
            return Err(OcpError::field(
                lo_name,
                format!("entry {i} ({l}) exceeds {hi_name} ({h})"),
            ));
        }
    }
    Ok(())
}
