//! Constraints: input/state boxes (7), terminal equality `x_N = 0` (12) and terminal
//! set `x_N in W` (13) with `W` an ellipsoid `{x'Px <= alpha}` or a polytope `{Hx <= h}`.

use nalgebra::{DMatrix, DVector};

use crate::cost::sym_quad_form;
use crate::error::{MpcError, check_len};

/// Default feasibility tolerance of every check on plans (absolute, in the constraint's
/// own units). The conic solver works on constraints tightened by [`SOLVER_MARGIN`] so that
/// its solutions pass checks at this tolerance.
pub const CHECK_TOL: f64 = 1e-7;
/// Tightening applied to box/terminal constraints handed to the numerical solvers. Zero:
/// Example 1's `x0 = (1, 1)` lies on the boundary of the classical feasible set (the
/// largest uniform slack of its constraints is 0, checked by LP), so any tightening makes
/// it infeasible; solver output is instead checked at [`CHECK_TOL`].
pub const SOLVER_MARGIN: f64 = 0.0;
/// Relative tightening of the cost-decrease bound handed to the solvers, so that their
/// plans meet the bound exactly when rolled out and checked.
pub const DECREASE_MARGIN: f64 = 1e-7;
/// Tolerance on the terminal equality `x_N = 0` (infinity norm).
pub const ORIGIN_TOL: f64 = 1e-7;

/// Box constraints `u_min <= u <= u_max`, `x_min <= x <= x_max` (entries may be infinite).
#[derive(Debug, Clone, PartialEq)]
pub struct BoxConstraints {
    /// Lower input bounds (length `m`).
    pub u_min: Vec<f64>,
    /// Upper input bounds (length `m`).
    pub u_max: Vec<f64>,
    /// Lower state bounds (length `n`).
    pub x_min: Vec<f64>,
    /// Upper state bounds (length `n`).
    pub x_max: Vec<f64>,
}

impl BoxConstraints {
    /// Symmetric boxes `|u_i| <= u_abs[i]`, `|x_i| <= x_abs[i]`.
    pub fn symmetric(u_abs: &[f64], x_abs: &[f64]) -> Self {
        Self {
            u_min: u_abs.iter().map(|v| -v).collect(),
            u_max: u_abs.to_vec(),
            x_min: x_abs.iter().map(|v| -v).collect(),
            x_max: x_abs.to_vec(),
        }
    }

    /// Validate against dimensions: lengths, `min <= 0 <= max` (the origin is admissible).
    pub fn validate(&self, n: usize, m: usize) -> Result<(), MpcError> {
        check_len("BoxConstraints.u_min", self.u_min.len(), m)?;
        check_len("BoxConstraints.u_max", self.u_max.len(), m)?;
        check_len("BoxConstraints.x_min", self.x_min.len(), n)?;
        check_len("BoxConstraints.x_max", self.x_max.len(), n)?;
        for (what, lo, hi) in [
            ("BoxConstraints.u", &self.u_min, &self.u_max),
            ("BoxConstraints.x", &self.x_min, &self.x_max),
        ] {
            for (i, (l, h)) in lo.iter().zip(hi.iter()).enumerate() {
                if l.is_nan() || h.is_nan() || *l > 0.0 || *h < 0.0 {
                    return Err(MpcError::Invalid {
                        what,
                        why: format!("component {i}: bounds [{l}, {h}] must contain 0"),
                    });
                }
            }
        }
        Ok(())
    }

    /// Largest violation of the input box by `u` (0 when inside).
    pub fn u_violation(&self, u: &[f64]) -> f64 {
        box_violation(u, &self.u_min, &self.u_max)
    }

    /// Largest violation of the state box by `x` (0 when inside).
    pub fn x_violation(&self, x: &[f64]) -> f64 {
        box_violation(x, &self.x_min, &self.x_max)
    }

    /// Whether some entry of `u` lies on (or beyond) its input bound, as after
    /// [`Self::saturate_u`] clamped it.
    pub fn saturates(&self, u: &[f64]) -> bool {
        u.iter()
            .zip(&self.u_min)
            .zip(&self.u_max)
            .any(|((v, lo), hi)| v <= lo || v >= hi)
    }

    /// Clamp `u` into the input box in place.
    pub fn saturate_u(&self, u: &mut [f64]) {
        for ((v, lo), hi) in u.iter_mut().zip(&self.u_min).zip(&self.u_max) {
            *v = v.clamp(*lo, *hi);
        }
    }
}

fn box_violation(v: &[f64], lo: &[f64], hi: &[f64]) -> f64 {
    // Four independent running maxima (the max of a set does not depend on the order).
    let k = v.len().min(lo.len()).min(hi.len());
    let (v, lo, hi) = (&v[..k], &lo[..k], &hi[..k]);
    let mut worst = [0.0_f64; 4];
    let (vc, lc, hc) = (v.chunks_exact(4), lo.chunks_exact(4), hi.chunks_exact(4));
    let (vr, lr, hr) = (vc.remainder(), lc.remainder(), hc.remainder());
    for ((x, l), h) in vc.zip(lc).zip(hc) {
        for (i, w) in worst.iter_mut().enumerate() {
            *w = w.max(l[i] - x[i]).max(x[i] - h[i]);
        }
    }
    for ((x, l), h) in vr.iter().zip(lr).zip(hr) {
        worst[0] = worst[0].max(l - x).max(x - h);
    }
    worst[0].max(worst[1]).max(worst[2].max(worst[3]))
}

/// A terminal set `W` used both as the constraint `x_N in W` and for `theta`.
#[derive(Debug, Clone, PartialEq)]
pub enum TerminalSet {
    /// `{x : x'Px <= alpha}`.
    Ellipsoid {
        /// Shape matrix `P` (symmetric positive definite).
        p: DMatrix<f64>,
        /// Level `alpha > 0`.
        alpha: f64,
    },
    /// `{x : Hx <= h}` (a box is a polytope with rows `±e_i`).
    Polytope {
        /// Row normals `H` (`rows x n`).
        h: DMatrix<f64>,
        /// Offsets `h` (`rows`, all `> 0` so the origin is interior).
        b: DVector<f64>,
    },
}

impl TerminalSet {
    /// The box `{x : |x_i| <= w_i}` as a polytope.
    pub fn symmetric_box(w: &[f64]) -> Self {
        let n = w.len();
        let mut h = DMatrix::zeros(2 * n, n);
        let mut b = DVector::zeros(2 * n);
        for (i, wi) in w.iter().enumerate() {
            h[(2 * i, i)] = 1.0;
            h[(2 * i + 1, i)] = -1.0;
            b[2 * i] = *wi;
            b[2 * i + 1] = *wi;
        }
        Self::Polytope { h, b }
    }

    /// Validate dimension and that the origin is interior.
    pub fn validate(&self, n: usize) -> Result<(), MpcError> {
        match self {
            Self::Ellipsoid { p, alpha } => {
                check_len("TerminalSet.P rows", p.nrows(), n)?;
                check_len("TerminalSet.P columns", p.ncols(), n)?;
                if !(alpha.is_finite() && *alpha > 0.0) || p.clone().cholesky().is_none() {
                    return Err(MpcError::Invalid {
                        what: "TerminalSet.Ellipsoid",
                        why: format!("need P > 0 and finite alpha > 0, got alpha = {alpha}"),
                    });
                }
            }
            Self::Polytope { h, b } => {
                check_len("TerminalSet.H columns", h.ncols(), n)?;
                check_len("TerminalSet.h", b.len(), h.nrows())?;
                if b.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
                    return Err(MpcError::Invalid {
                        what: "TerminalSet.Polytope",
                        why: "offsets must be finite and > 0 (origin interior)".into(),
                    });
                }
            }
        }
        Ok(())
    }

    /// Normalised level: `x'Px/alpha` or `max_i (H x)_i / h_i`; `<= 1` means inside.
    pub fn level(&self, x: &[f64]) -> f64 {
        match self {
            Self::Ellipsoid { p, alpha } => sym_quad_form(p, x) / alpha,
            Self::Polytope { h, b } => {
                let rows = h.nrows();
                let hs = h.as_slice();
                let mut worst = f64::NEG_INFINITY;
                for r in 0..rows {
                    let mut s = 0.0;
                    for (j, xj) in x.iter().enumerate().take(h.ncols()) {
                        s += hs[r + j * rows] * xj;
                    }
                    worst = worst.max(s / b.get(r).copied().unwrap_or(f64::NAN));
                }
                worst.max(0.0)
            }
        }
    }

    /// Membership with the default tolerance [`CHECK_TOL`] (relative to the level 1).
    pub fn contains(&self, x: &[f64]) -> bool {
        self.level(x) <= 1.0 + CHECK_TOL
    }
}

/// The stability constraint of the MPC problem.
#[derive(Debug, Clone, PartialEq)]
pub enum Terminal {
    /// Classical MPC: `x_N = 0` (12); local law `h_L = 0`.
    Origin,
    /// Dual-mode MPC: `x_N in W` (13), `theta = 0` in `W`, local law `h_L(x) = -K x` in `W`.
    Set {
        /// The set `W`.
        set: TerminalSet,
        /// Local gain `K` (`m x n`), `h_L(x) = -K x`.
        k: DMatrix<f64>,
    },
}

impl Terminal {
    /// `W` when dual-mode.
    pub fn set(&self) -> Option<&TerminalSet> {
        match self {
            Self::Origin => None,
            Self::Set { set, .. } => Some(set),
        }
    }

    /// Does `x_N` satisfy the stability constraint?
    pub fn satisfied(&self, x_n: &[f64]) -> bool {
        match self {
            Self::Origin => x_n.iter().all(|v| v.abs() <= ORIGIN_TOL),
            Self::Set { set, .. } => set.contains(x_n),
        }
    }

    /// Terminal level for reports: `||x_N||_inf` (classical) or [`TerminalSet::level`].
    pub fn level(&self, x_n: &[f64]) -> f64 {
        match self {
            Self::Origin => x_n.iter().fold(0.0_f64, |a, v| a.max(v.abs())),
            Self::Set { set, .. } => set.level(x_n),
        }
    }

    /// Local law `u = h_L(x)` written into `u` (`-Kx`, or 0 for classical).
    pub fn local_law(&self, x: &[f64], u: &mut [f64]) {
        match self {
            Self::Origin => u.iter_mut().for_each(|v| *v = 0.0),
            Self::Set { k, .. } => {
                // Column by column: u_i = 0 - K_i0 x_0 - K_i1 x_1 - .. in the order of a
                // row-wise loop (bit-identical), with contiguous, vectorisable inner loops.
                let rows = k.nrows();
                let len = rows.min(u.len());
                let out = &mut u[..len];
                out.iter_mut().for_each(|v| *v = 0.0);
                for (col, xj) in k.as_slice().chunks_exact(rows.max(1)).zip(x) {
                    for (o, kij) in out.iter_mut().zip(col) {
                        *o -= kij * xj;
                    }
                }
            }
        }
    }

    /// Validate dimensions.
    pub fn validate(&self, n: usize, m: usize) -> Result<(), MpcError> {
        match self {
            Self::Origin => Ok(()),
            Self::Set { set, k } => {
                set.validate(n)?;
                check_len("Terminal.K rows", k.nrows(), m)?;
                check_len("Terminal.K columns", k.ncols(), n)
            }
        }
    }
}
