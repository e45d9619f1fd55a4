//! Prediction models `x+ = f(x, u)` with Jacobians, written into caller buffers.
//!
//! All methods are allocation-free: the caller owns every output slice. Matrices handed
//! out through slices are **column-major** (the nalgebra storage order), so a Jacobian
//! buffer `fx` of length `nx*nx` holds `df_i/dx_j` at `fx[i + j*nx]`.

use nalgebra::DMatrix;

use crate::error::{MpcError, check_len};

/// A discrete-time prediction model `x_{k+1} = f(x_k, u_k)` with `f(0, 0) = 0`.
pub trait PredictionModel {
    /// State dimension `n`.
    fn nx(&self) -> usize;
    /// Input dimension `m`.
    fn nu(&self) -> usize;
    /// `x_next = f(x, u)`. Slices have lengths `nx`, `nu`, `nx`.
    fn step(&self, x: &[f64], u: &[f64], x_next: &mut [f64]);
    /// Jacobians `fx = df/dx` (`nx*nx`) and `fu = df/du` (`nx*nu`), column-major.
    fn jacobians(&self, x: &[f64], u: &[f64], fx: &mut [f64], fu: &mut [f64]);
    /// A certified Lipschitz constant `c` of the Jacobian `f_z = [f_x, f_u]` (2-norm) on
    /// the ball `{z = (x, u) : ||z||_2 <= radius}` (the Appendix's constant `c`), or `None`
    /// when the model cannot certify one. Linear models return `Some(0.0)`.
    fn jacobian_lipschitz(&self, radius: f64) -> Option<f64>;
    /// A certifier of the Appendix decrease condition for this (nonlinear) model, used by
    /// [`crate::terminal_set::appendix_ellipsoid`] instead of [`Self::jacobian_lipschitz`].
    fn decrease_certifier(&self) -> Option<&dyn crate::terminal_set::DecreaseCertifier> {
        None
    }
    /// The model as `(A, B)` when it is linear (enables the one-shot conic recompute).
    fn as_linear(&self) -> Option<&LinearModel> {
        None
    }
    /// A short name for reports.
    fn name(&self) -> &str;
}

/// Linear model `x+ = A x + B u`.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearModel {
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    /// `[A B]` column-major with the column length padded to a multiple of [`LANES`]
    /// (zero rows below `n`), so the step runs on fixed-width register blocks.
    ab_padded: Vec<f64>,
}

/// Row-block width of the padded model step (one 512-bit or two 256-bit registers).
const LANES: usize = 8;

/// `acc += col[off..off + LANES] * v` on a fixed-width block (vectorises; no-op if short).
#[inline(always)]
fn accumulate(acc: &mut [f64; LANES], col: &[f64], off: usize, v: f64) {
    if let Some(c) = col
        .get(off..off + LANES)
        .and_then(|c| <&[f64; LANES]>::try_from(c).ok())
    {
        for k in 0..LANES {
            acc[k] += c[k] * v;
        }
    }
}

/// `[A B]` with each column padded with zeros to `ceil(n / LANES) * LANES` rows.
fn pad_columns(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Vec<f64> {
    let n = a.nrows();
    let ld = n.div_ceil(LANES) * LANES;
    let mut out = vec![0.0; ld * (a.ncols() + b.ncols())];
    for (c, col) in a
        .as_slice()
        .chunks_exact(n)
        .chain(b.as_slice().chunks_exact(n))
        .enumerate()
    {
        out[c * ld..c * ld + n].copy_from_slice(col);
    }
    out
}

impl LinearModel {
    /// Build from `A` (`n x n`) and `B` (`n x m`).
    pub fn new(a: DMatrix<f64>, b: DMatrix<f64>) -> Result<Self, MpcError> {
        let n = a.nrows();
        if n == 0 {
            return Err(MpcError::Invalid {
                what: "LinearModel.A",
                why: "empty matrix".into(),
            });
        }
        check_len("LinearModel.A columns", a.ncols(), n)?;
        check_len("LinearModel.B rows", b.nrows(), n)?;
        if b.ncols() == 0 {
            return Err(MpcError::Invalid {
                what: "LinearModel.B",
                why: "no inputs".into(),
            });
        }
        if a.iter().chain(b.iter()).any(|v| !v.is_finite()) {
            return Err(MpcError::Invalid {
                what: "LinearModel",
                why: "A or B has a non-finite entry".into(),
            });
        }
        let ab_padded = pad_columns(&a, &b);
        Ok(Self { a, b, ab_padded })
    }

    /// Build from row-major slices (convenient for literals).
    pub fn from_rows(n: usize, m: usize, a: &[f64], b: &[f64]) -> Result<Self, MpcError> {
        check_len("LinearModel.A entries", a.len(), n * n)?;
        check_len("LinearModel.B entries", b.len(), n * m)?;
        Self::new(
            DMatrix::from_row_slice(n, n, a),
            DMatrix::from_row_slice(n, m, b),
        )
    }

    /// The matrix `A`.
    pub fn a(&self) -> &DMatrix<f64> {
        &self.a
    }

    /// The matrix `B`.
    pub fn b(&self) -> &DMatrix<f64> {
        &self.b
    }
}

impl PredictionModel for LinearModel {
    fn nx(&self) -> usize {
        self.a.nrows()
    }
    fn nu(&self) -> usize {
        self.b.ncols()
    }
    fn step(&self, x: &[f64], u: &[f64], x_next: &mut [f64]) {
        let (n, m) = (self.a.nrows(), self.b.ncols());
        debug_assert!(x.len() == n && u.len() == m && x_next.len() == n);
        // Blocks of LANES rows accumulated in registers over the columns of [A B]: each
        // x_next[i] sums a[i,0] x_0 + .. + a[i,n-1] x_{n-1} + b[i,0] u_0 + .. in that order
        // (the order of a row-wise dot product), so results are bit-identical to it; the
        // padded rows are zeros and are not written out.
        let ld = n.div_ceil(LANES) * LANES;
        let (a_cols, b_cols) = self.ab_padded.split_at(ld * n);
        let len = n.min(x_next.len());
        for (blk, out) in x_next[..len].chunks_mut(LANES).enumerate() {
            let off = blk * LANES;
            let mut acc = [0.0_f64; LANES];
            for (col, v) in a_cols.chunks_exact(ld).zip(x) {
                accumulate(&mut acc, col, off, *v);
            }
            for (col, v) in b_cols.chunks_exact(ld).zip(u) {
                accumulate(&mut acc, col, off, *v);
            }
            out.copy_from_slice(&acc[..out.len()]);
        }
    }
    fn jacobians(&self, _x: &[f64], _u: &[f64], fx: &mut [f64], fu: &mut [f64]) {
        fx.copy_from_slice(self.a.as_slice());
        fu.copy_from_slice(self.b.as_slice());
    }
    fn jacobian_lipschitz(&self, _radius: f64) -> Option<f64> {
        Some(0.0)
    }
    fn as_linear(&self) -> Option<&LinearModel> {
        Some(self)
    }
    fn name(&self) -> &str {
        "linear"
    }
}

/// Scalar polynomial model `x+ = cx * x^px + cu * u^pu` (one state, one input).
///
/// The paper's Example 2 model (19) is `cx = 1, px = 2, cu = 1, pu = 3`; its mismatched
/// plant (21) is `cx = 1, px = 3, cu = 0.5, pu = 3`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScalarPowerModel {
    /// Coefficient of the state term.
    pub cx: f64,
    /// Exponent of the state term (`>= 1`).
    pub px: i32,
    /// Coefficient of the input term.
    pub cu: f64,
    /// Exponent of the input term (`>= 1`).
    pub pu: i32,
}

impl ScalarPowerModel {
    /// Example 2 model (19): `x+ = x^2 + u^3`.
    pub const EXAMPLE2: Self = Self {
        cx: 1.0,
        px: 2,
        cu: 1.0,
        pu: 3,
    };
    /// Example 2 mismatched plant (21) without the disturbance: `x+ = x^3 + 0.5 u^3`.
    pub const EXAMPLE2_MISMATCH: Self = Self {
        cx: 1.0,
        px: 3,
        cu: 0.5,
        pu: 3,
    };

    /// Validated constructor (exponents at least 1 so that `f(0,0) = 0`).
    pub fn new(cx: f64, px: i32, cu: f64, pu: i32) -> Result<Self, MpcError> {
        if px < 1 || pu < 1 || !cx.is_finite() || !cu.is_finite() {
            return Err(MpcError::Invalid {
                what: "ScalarPowerModel",
                why: format!(
                    "need finite coefficients and exponents >= 1, got ({cx}, {px}, {cu}, {pu})"
                ),
            });
        }
        Ok(Self { cx, px, cu, pu })
    }

    fn second_derivative_bound(c: f64, p: i32, r: f64) -> f64 {
        if p < 2 {
            0.0
        } else {
            (c * f64::from(p) * f64::from(p - 1)).abs() * r.powi(p - 2)
        }
    }
}

impl PredictionModel for ScalarPowerModel {
    fn nx(&self) -> usize {
        1
    }
    fn nu(&self) -> usize {
        1
    }
    fn step(&self, x: &[f64], u: &[f64], x_next: &mut [f64]) {
        debug_assert!(x.len() == 1 && u.len() == 1 && x_next.len() == 1);
        if let (Some(&x0), Some(&u0), Some(out)) = (x.first(), u.first(), x_next.first_mut()) {
            *out = self.cx * x0.powi(self.px) + self.cu * u0.powi(self.pu);
        }
    }
    fn jacobians(&self, x: &[f64], u: &[f64], fx: &mut [f64], fu: &mut [f64]) {
        if let (Some(&x0), Some(&u0), Some(a), Some(b)) =
            (x.first(), u.first(), fx.first_mut(), fu.first_mut())
        {
            *a = self.cx * f64::from(self.px) * x0.powi(self.px - 1);
            *b = self.cu * f64::from(self.pu) * u0.powi(self.pu - 1);
        }
    }
    fn jacobian_lipschitz(&self, radius: f64) -> Option<f64> {
        // The Hessian of f is diag(f_xx, f_uu); its 2-norm is max(|f_xx|, |f_uu|), and on
        // |x|, |u| <= radius each is bounded by |c p (p-1)| radius^(p-2).
        if !(radius.is_finite() && radius >= 0.0) {
            return None;
        }
        Some(
            Self::second_derivative_bound(self.cx, self.px, radius)
                .max(Self::second_derivative_bound(self.cu, self.pu, radius)),
        )
    }
    fn name(&self) -> &str {
        "scalar-power"
    }
}

/// Roll a plan out on a model: `states[0] = x0`, `states[j+1] = f(states[j], plan[j])`.
/// `plan` is stage-major (`N*nu`), `states` is `(N+1)*nx`. Allocation-free. Returns
/// `false` (and fills `states` with NaN) when the lengths do not fit.
pub fn rollout<M: PredictionModel + ?Sized>(
    model: &M,
    x0: &[f64],
    plan: &[f64],
    states: &mut [f64],
) -> bool {
    let (n, m) = (model.nx(), model.nu());
    let horizon = plan.len() / m.max(1);
    if x0.len() != n || plan.len() != horizon * m || states.len() != (horizon + 1) * n {
        states.iter_mut().for_each(|v| *v = f64::NAN);
        return false;
    }
    states[..n].copy_from_slice(x0);
    for j in 0..horizon {
        let (done, rest) = states.split_at_mut((j + 1) * n);
        model.step(&done[j * n..], &plan[j * m..(j + 1) * m], &mut rest[..n]);
    }
    true
}
