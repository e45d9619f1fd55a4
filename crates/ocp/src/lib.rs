//! A structure-exploiting primal-dual interior-point solver for linear MPC QPs in
//! optimal-control form.
//!
//! # The problem
//!
//! Given `x_0`, choose `u_0..u_{N-1}` and `x_1..x_N` to minimise
//!
//! ```text
//! f(z) = sum_{k<N} (x_k'Q_k x_k + q_k'x_k + u_k'R_k u_k + r_k'u_k) + x_N'Q_N x_N + q_N'x_N
//! ```
//!
//! subject to
//!
//! * dynamics `x_{k+1} = A x_k + B u_k` (multipliers `y_k`);
//! * boxes `u_min <= u_k <= u_max`, `x_min <= x_k <= x_max` (`k = 1..N`; infinite entries
//!   are dropped), one row `sign * v - beta <= 0` per finite bound;
//! * a terminal constraint: none, `x_N = 0` (multiplier `nu`), or the ellipsoid
//!   `c_e = x_N'P_f x_N - alpha <= 0`;
//! * optionally the cost decrease `c_d = sum_{k<N} x_k'Q_d x_k + u_k'R_d u_k + x_N'P_d x_N
//!   - c <= 0`, one quadratic row over the whole horizon.
//!
//! The linear terms `q_k, r_k` make the proximity objective `1/2 |z - z_guess|^2` of the
//! suboptimal recompute expressible (`Q_k = R_k = I/2`, `q_k = -x_guess_k`,
//! `r_k = -u_guess_k`).
//!
//! # The method
//!
//! Each inequality row `c_i(z) <= 0` gets a slack `s_i = -c_i(z) >= 0` and a multiplier
//! `lam_i >= 0`. With `rd` the gradient of the Lagrangian
//! `f + y'(x_{k+1} - A x_k - B u_k) + nu'x_N + sum lam_i c_i`, `rp` the dynamics
//! residual, `rc_i = c_i(z) + s_i` and `rs_i = s_i lam_i` (or its Mehrotra target), the
//! Newton system of the perturbed KKT conditions is, after eliminating
//! `ds = -rc - J dz` and `dlam = S^{-1}(-rs - Lam ds)`,
//!
//! ```text
//! (Hess_z L + J' S^{-1} Lam J) dz + C' dy (+ E' dnu) = -(rd + J' S^{-1}(Lam rc - rs))
//! C dz = -rp,   (E dz = -x_N)
//! ```
//!
//! with `J` the Jacobian of the inequality rows. How each row enters `J' S^{-1} Lam J`:
//!
//! * a box row adds `lam_i / s_i` to one diagonal entry of a stage block;
//! * the ellipsoid adds `2 lam_e P_f` to the stage-`N` state block and the rank-one
//!   `rho_e g_e g_e'` (`g_e = 2 P_f x_N`, `rho_e = lam_e / s_e`);
//! * the decrease row adds `2 lam_d blockdiag(Q_d, R_d, P_d)` (a multiple of the cost
//!   Hessian, stage-wise) to the blocks and the rank-one `rho_d g_d g_d'` with `g_d` its
//!   gradient over *all* stages, which is not block diagonal.
//!
//! The block-diagonal part is a stage-wise LQ problem solved by the Riccati recursion of
//! [`riccati`] (`(n + m)`-sized dense blocks, one Cholesky of `Hu_k + B'P_{k+1}B` per
//! stage, then a forward substitution); `dy_k = -(P_{k+1} dx_{k+1} + p_{k+1})`.
//!
//! ## Low-rank terms
//!
//! The rank-one terms `rho_r g_r g_r'` are handled exactly by Sherman-Morrison with
//! back-substitutions on the same factorisation: with `t_r = rho_r g_r'dz` moved to the
//! right-hand side the system is block diagonal with linear term `g + sum_r t_r g_r`, so
//! `dz = w + sum_r t_r v_r` where `w` is the step for `t = 0` and `v_r` the response to
//! `g_r` alone (one extra back-substitution per row and factorisation). For one row,
//! `t = rho g'w / (1 - rho g'v)`, and `1 - rho g'v >= 1` because `v` solves a
//! positive-definite system with right-hand side `-g`. The terminal equality works the
//! same way with `n` unit responses to `nu`: `dx_N = a + X dnu`, and `dnu` solves
//! `X dnu = -x_N - a`. All of them together are one small dense system in `(t, dnu)`
//! (size at most `n + 2`, by LU with pivoting); a final back-substitution with the
//! corrected linear term gives the step.
//!
//! The ellipsoid's rank-one term could be folded into the dense stage-`N` block instead;
//! it is not, because the multiplier step of a quadratic row is
//! `dlam_r = S^{-1}(Lam rc - rs)_r + rho_r g_r'dz`, and once the row is active `rho_r`
//! reaches 1e12 and more: formed from `dz`, the rounding of `g_r'dz` is amplified by
//! `rho_r` and the dual residual stalls near 1e-6; taken as `t_r` from the small system
//! it is accurate.
//!
//! ## Iteration
//!
//! Mehrotra's predictor-corrector: an affine step (`rs = s lam`), the centring
//! `sigma = (mu_aff / mu)^3`, a corrected step (`rs = s lam + ds_aff dlam_aff - sigma mu`)
//! on the same factorisation, and a step of 0.99 of the largest one keeping `s, lam > 0`.
//! For the quadratic rows the corrector also adds the curvature the linearisation
//! misses along the affine step, `dz_aff' (Hess c_r / 2) dz_aff`, to `rc_r` (a
//! second-order correction; without it an active ellipsoid with active input bounds can
//! make the iteration cycle). Every back-substitution but the affine predictor's is
//! followed by one pass of iterative refinement against the unfactored blocks
//! (`Riccati::refine`), which keeps the step accurate with barrier weights 16 orders of
//! magnitude apart; the pass computes the step's residual and skips the correction when
//! the residual is at rounding level.
//!
//! # Kernels
//!
//! The dense products run in register tiles of 4 rows x 4 columns, with stored transposes
//! of the time-invariant `A`, `B`, `[B A]`; on a CPU with AVX2 the recursion and the
//! residuals run compiled for AVX2, chosen at run time, with results identical to the
//! baseline (SSE2) build.
//! It starts from zero inputs and states moved into their boxes (or the given inputs
//! rolled out), slacks `max(-c_i(z), 1)` and multipliers 1 (a warm start sets the primal
//! point only), and stops when the primal and dual
//! residuals and the gap `s'lam` are below the tolerance relative to `1 + |x_0|`,
//! `1 + |grad f|` and `1 + |f|`. A problem is declared infeasible when the normalised
//! duals certify it (the Lagrangian without the objective has a vanishing gradient and a
//! positive value), or, as a heuristic, when the multipliers exceed `1e9` times the
//! objective's gradient scale while the primal residual stays above `1e-6` of its scale
//! (an infeasible-start method drives the duals up geometrically on an infeasible
//! problem; a feasible one has bounded multipliers). The heuristic is what fires on an
//! infeasible ellipsoid, whose curvature keeps the normalised dual residual from
//! vanishing; it is validated against clarabel's certificates in the tests, not proved.
//! There is no homogeneous embedding and no dual-infeasibility test (the objective is
//! bounded below whenever `R_k` is positive definite and `Q_k` semidefinite).
//!
//! # How to use it for the recompute
//!
//! Build a [`Problem`] from the prediction model, the bounds and the terminal set once,
//! with `Q_k = R_k = I/2` for the proximity objective and [`Decrease`] holding the cost
//! weights; create a [`Solver`] (it allocates everything). Each step, write
//! `q_k = -x_guess_k`, `r_k = -u_guess_k` from the shifted plan into
//! [`Solver::linear_terms_mut`], set the bound with [`Solver::set_decrease_bound`] (the
//! decrease constraint's `c`, the `x_0` term is included by the solver), set a budget in
//! [`Settings::budget`], and call [`Solver::solve`] with [`Start::Inputs`] (the shifted
//! plan). Only a [`Status::Solved`] plan should be used as it is; any other status returns
//! the best iterate, which must pass the controller's certificate checks (feasibility on
//! the model, the decrease) before use, otherwise fall back to clarabel or the shifted
//! plan closed by the local law.

pub mod dense;
mod error;
mod instance;
mod kernel_dispatch;
pub mod oracle;
mod problem;
pub mod riccati;
mod solver;

pub use error::OcpError;
pub use instance::{Instance, Report, ReportStatus, TerminalSpec, solve_instance};
pub use problem::{Decrease, Problem, Terminal};
pub use solver::{Outcome, Settings, Solver, Start, Status};
