//! The primal-dual interior-point method (Mehrotra predictor-corrector) over the Riccati
//! step of [`crate::riccati`]. The method is written down in the crate docs.

use std::time::{Duration, Instant};

use nalgebra::DMatrix;

use crate::dense::{mat_vec, mat_vec_add};
use crate::error::OcpError;
use crate::problem::{Problem, Terminal};
use crate::riccati::Riccati;

mod residual;
mod step;

/// Solver settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Iteration cap; reaching it returns [`Status::MaxIterations`].
    pub max_iterations: usize,
    /// Relative tolerance on the primal residual, the dual residual and the duality gap.
    pub tolerance: f64,
    /// Optional time budget per solve, measured from the call.
    pub budget: Option<Duration>,
    /// One pass of iterative refinement per back-substitution except the affine
    /// predictor's, skipped where the step's residual is at rounding level (see
    /// `Riccati::refine`).
    pub refinement: bool,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            max_iterations: 60,
            tolerance: 1e-10,
            budget: None,
            refinement: true,
        }
    }
}

/// How a solve ended. Every status comes with an iterate (the best one seen, by the
/// largest of its relative residuals and gap, unless [`Status::Solved`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// Residuals and gap below the tolerance.
    Solved,
    /// The duals diverge along a certificate of primal infeasibility.
    Infeasible,
    /// The iteration cap was reached.
    MaxIterations,
    /// The time budget ran out.
    OverBudget,
    /// A Newton matrix lost definiteness in rounding; the best iterate is returned.
    NumericalFailure,
    /// The caller's test of [`Solver::solve_until`] accepted the current iterate's inputs
    /// (which are returned as they are, not the best iterate).
    Accepted,
}

/// Summary of a solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    /// How the solve ended.
    pub status: Status,
    /// Interior-point iterations (Newton factorisations).
    pub iterations: usize,
    /// Objective at the returned iterate, including the constant `x_0'Q_0 x_0`.
    pub objective: f64,
    /// Largest violation of the dynamics, bounds and terminal set (absolute).
    pub primal_residual: f64,
    /// Largest entry of the Lagrangian gradient (absolute).
    pub dual_residual: f64,
    /// Mean complementarity `s'lambda / n_ineq`.
    pub mu: f64,
}

/// The primal starting point.
#[derive(Debug, Clone, Copy)]
pub enum Start<'a> {
    /// Zero inputs (projected on the bounds) rolled out from `x_0`.
    Cold,
    /// The given inputs `u_0..u_{N-1}` (`N m`, for example the shifted plan) rolled out.
    Inputs(&'a [f64]),
}

/// One box row `sign * v - beta <= 0` on entry `idx` of `x` (flat, stage-major, stage 0
/// included) or of `u`.
#[derive(Debug, Clone, Copy)]
struct BoxRow {
    on_x: bool,
    idx: usize,
    sign: f64,
    beta: f64,
}

/// Interior-point workspace for one problem; [`Solver::solve`] allocates nothing.
#[derive(Debug, Clone)]
pub struct Solver {
    prob: Problem,
    settings: Settings,
    n: usize,
    m: usize,
    nn: usize,
    ric: Riccati,
    rows: Vec<BoxRow>,
    /// Index in `s`/`lam` of the ellipsoid and the decrease row.
    ell: Option<usize>,
    dec: Option<usize>,
    equality: bool,
    q_lin: Vec<f64>,
    r_lin: Vec<f64>,
    decrease_bound: f64,
    // Iterate.
    x: Vec<f64>,
    u: Vec<f64>,
    y: Vec<f64>,
    nu: Vec<f64>,
    s: Vec<f64>,
    lam: Vec<f64>,
    // Residuals.
    rdx: Vec<f64>,
    rdu: Vec<f64>,
    rp: Vec<f64>,
    rc: Vec<f64>,
    rs: Vec<f64>,
    // Step and its affine predecessor.
    dx: Vec<f64>,
    du: Vec<f64>,
    dy: Vec<f64>,
    dnu: Vec<f64>,
    ds: Vec<f64>,
    dlam: Vec<f64>,
    ds_aff: Vec<f64>,
    dlam_aff: Vec<f64>,
    // Newton blocks and right-hand sides.
    hx: Vec<DMatrix<f64>>,
    hu: Vec<DMatrix<f64>>,
    gx: Vec<f64>,
    gu: Vec<f64>,
    cv: Vec<f64>,
    // Gradients of the quadratic rows.
    ge: Vec<f64>,
    gdx: Vec<f64>,
    gdu: Vec<f64>,
    // Low-rank corrections (crate docs, "Low-rank terms"): the rank-one rows (ellipsoid,
    // decrease) with their gradients over the horizon and the factored step's responses
    // to them, the responses to unit terminal multipliers, and the small system.
    rank_rows: Vec<usize>,
    rg_x: Vec<Vec<f64>>,
    rg_u: Vec<Vec<f64>>,
    rv_x: Vec<Vec<f64>>,
    rv_u: Vec<Vec<f64>>,
    rv_y: Vec<Vec<f64>>,
    /// Full responses `Y_i` to unit terminal multipliers (with the equality only).
    ry_x: Vec<Vec<f64>>,
    ry_u: Vec<Vec<f64>>,
    ry_y: Vec<Vec<f64>>,
    /// `g_r'V_s` over the rank-one rows.
    g_v: DMatrix<f64>,
    /// `g_r'Y_i` over the rank-one rows and unit terminal multipliers.
    g_y: DMatrix<f64>,
    /// The scalars `t_r = rho_r g_r'dz` of the last step.
    t_rank: Vec<f64>,
    resp_xn: DMatrix<f64>,
    small: DMatrix<f64>,
    small_rhs: Vec<f64>,
    scratch_x: Vec<f64>,
    scratch_u: Vec<f64>,
    best_x: Vec<f64>,
    best_u: Vec<f64>,
    /// The inputs of the last direction's primal step, when it is longer than the
    /// iterate's (see `mehrotra_step`); offered to the caller's test before the iterate.
    trial_u: Vec<f64>,
    trial: bool,
}

impl Solver {
    /// Validates `problem` and allocates the workspace.
    ///
    /// # Errors
    /// [`OcpError`] if the problem is ill-posed (see [`Problem::validate`]).
    pub fn new(problem: Problem, settings: Settings) -> Result<Self, OcpError> {
        problem.validate()?;
        let (n, m, nn) = (problem.n(), problem.m(), problem.horizon);
        let mut rows = Vec::new();
        for k in 0..nn {
            for j in 0..m {
                push_box(
                    &mut rows,
                    false,
                    k * m + j,
                    problem.u_min[j],
                    problem.u_max[j],
                );
            }
        }
        for k in 1..=nn {
            for j in 0..n {
                push_box(
                    &mut rows,
                    true,
                    k * n + j,
                    problem.x_min[j],
                    problem.x_max[j],
                );
            }
        }
        let mut ni = rows.len();
        let ell = matches!(problem.terminal, Terminal::Ellipsoid { .. }).then(|| {
            ni += 1;
            ni - 1
        });
        let dec = problem.decrease.is_some().then(|| {
            ni += 1;
            ni - 1
        });
        let equality = problem.terminal == Terminal::Equality;
        let rank_rows: Vec<usize> = ell.iter().chain(dec.iter()).copied().collect();
        let nr = rank_rows.len();
        let ric = Riccati::new(&problem.a, &problem.b, nn);
        let xs = (nn + 1) * n;
        Ok(Self {
            settings,
            n,
            m,
            nn,
            ric,
            rows,
            ell,
            dec,
            equality,
            q_lin: vec![0.0; xs],
            r_lin: vec![0.0; nn * m],
            decrease_bound: f64::INFINITY,
            x: vec![0.0; xs],
            u: vec![0.0; nn * m],
            y: vec![0.0; nn * n],
            nu: vec![0.0; n],
            s: vec![0.0; ni],
            lam: vec![0.0; ni],
            rdx: vec![0.0; xs],
            rdu: vec![0.0; nn * m],
            rp: vec![0.0; nn * n],
            rc: vec![0.0; ni],
            rs: vec![0.0; ni],
            dx: vec![0.0; xs],
            du: vec![0.0; nn * m],
            dy: vec![0.0; nn * n],
            dnu: vec![0.0; n],
            ds: vec![0.0; ni],
            dlam: vec![0.0; ni],
            ds_aff: vec![0.0; ni],
            dlam_aff: vec![0.0; ni],
            hx: vec![DMatrix::zeros(n, n); nn + 1],
            hu: vec![DMatrix::zeros(m, m); nn],
            gx: vec![0.0; xs],
            gu: vec![0.0; nn * m],
            cv: vec![0.0; nn * n],
            ge: vec![0.0; n],
            gdx: vec![0.0; xs],
            gdu: vec![0.0; nn * m],
            rank_rows,
            rg_x: vec![vec![0.0; xs]; nr],
            rg_u: vec![vec![0.0; nn * m]; nr],
            rv_x: vec![vec![0.0; xs]; nr],
            rv_u: vec![vec![0.0; nn * m]; nr],
            rv_y: vec![vec![0.0; nn * n]; nr],
            ry_x: vec![vec![0.0; xs]; if equality { n } else { 0 }],
            ry_u: vec![vec![0.0; nn * m]; if equality { n } else { 0 }],
            ry_y: vec![vec![0.0; nn * n]; if equality { n } else { 0 }],
            g_v: DMatrix::zeros(nr, nr),
            g_y: DMatrix::zeros(nr, n),
            t_rank: vec![0.0; nr],
            resp_xn: DMatrix::zeros(n, n),
            small: DMatrix::zeros(n + 2, n + 2),
            small_rhs: vec![0.0; n + 2],
            scratch_x: vec![0.0; xs],
            scratch_u: vec![0.0; nn * m],
            best_x: vec![0.0; xs],
            best_u: vec![0.0; nn * m],
            trial_u: vec![0.0; nn * m],
            trial: false,
            prob: problem,
        })
    }

    /// The problem being solved.
    pub fn problem(&self) -> &Problem {
        &self.prob
    }

    /// The linear objective terms `(q, r)`: `q` is `(N + 1) n` (`q_0..q_N`, `q_0` only
    /// adds a constant), `r` is `N m`. Zero unless set; kept between solves.
    pub fn linear_terms_mut(&mut self) -> (&mut [f64], &mut [f64]) {
        (&mut self.q_lin, &mut self.r_lin)
    }

    /// Sets the bound `c` of the cost-decrease constraint (ignored without one).
    pub fn set_decrease_bound(&mut self, c: f64) {
        self.decrease_bound = c;
    }

    /// Mutable settings (iteration cap, tolerance, budget).
    pub fn settings_mut(&mut self) -> &mut Settings {
        &mut self.settings
    }

    /// Inputs of the returned iterate, `u_0..u_{N-1}` (`N m`).
    pub fn inputs(&self) -> &[f64] {
        &self.u
    }

    /// States of the returned iterate, `x_0..x_N` (`(N + 1) n`).
    pub fn states(&self) -> &[f64] {
        &self.x
    }

    /// Multipliers of the dynamics rows `x_{k+1} - A x_k - B u_k = 0` (`N n`).
    pub fn dynamics_multipliers(&self) -> &[f64] {
        &self.y
    }

    /// Multipliers of the inequality rows, in the order boxes on `u` (stage-major, finite
    /// bounds only, lower before upper), boxes on `x_1..x_N`, ellipsoid, decrease.
    pub fn inequality_multipliers(&self) -> &[f64] {
        &self.lam
    }

    /// Multiplier of `x_N = 0` (zero without the terminal equality).
    pub fn terminal_multiplier(&self) -> &[f64] {
        &self.nu
    }

    /// Solves from `x0` and the given start.
    ///
    /// # Errors
    /// [`OcpError::Field`] if `x0` or the start has the wrong length or a non-finite entry.
    pub fn solve(&mut self, x0: &[f64], start: Start<'_>) -> Result<Outcome, OcpError> {
        self.solve_until(x0, start, |_| false)
    }

    /// [`Self::solve`], offering the inputs `u_0..u_{N-1}` of every iterate after the
    /// first Newton step to `accept`; the solve stops with [`Status::Accepted`] at the
    /// first one it takes. A suboptimal controller needs a plan that passes its own checks
    /// (rolled out on its model), not the optimum, so it stops as soon as one does; the
    /// solver cannot decide that itself, since its iterates satisfy the dynamics only in
    /// the limit.
    pub fn solve_until(
        &mut self,
        x0: &[f64],
        start: Start<'_>,
        mut accept: impl FnMut(&[f64]) -> bool,
    ) -> Result<Outcome, OcpError> {
        let t0 = Instant::now();
        let deadline = self.settings.budget.map(|b| t0 + b);
        let (n, m, nn) = (self.n, self.m, self.nn);
        if x0.len() != n || x0.iter().any(|v| !v.is_finite()) {
            return Err(OcpError::field("x0", format!("needs {n} finite entries")));
        }
        if let Start::Inputs(u) = start
            && (u.len() != nn * m || u.iter().any(|v| !v.is_finite()))
        {
            return Err(OcpError::field(
                "start",
                format!("needs N m = {} finite inputs", nn * m),
            ));
        }
        if self.q_lin.iter().chain(&self.r_lin).any(|v| !v.is_finite()) {
            return Err(OcpError::field("linear terms", "have a non-finite entry"));
        }
        if self.dec.is_some() && self.decrease_bound.is_nan() {
            return Err(OcpError::field("decrease bound", "is NaN"));
        }
        self.initialise(x0, start);
        let tol = self.settings.tolerance;
        let scale_p = 1.0 + x0.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let mut best_merit = f64::INFINITY;
        let mut status = Status::MaxIterations;
        let mut iterations = 0;
        loop {
            let (res_p, res_d, mu, grad_scale) = self.residuals();
            let obj = self.objective();
            let gap = mu * self.s.len() as f64;
            let merit = (res_p / scale_p)
                .max(res_d / grad_scale)
                .max(gap / (1.0 + obj.abs()));
            if merit < best_merit {
                best_merit = merit;
                self.best_x.copy_from_slice(&self.x);
                self.best_u.copy_from_slice(&self.u);
            }
            if res_p <= tol * scale_p && res_d <= tol * grad_scale && gap <= tol * (1.0 + obj.abs())
            {
                status = Status::Solved;
                break;
            }
            if iterations > 0 && accept(&self.u) {
                status = Status::Accepted;
                break;
            }
            if iterations > 0
                && (self.certifies_infeasibility()
                    || self.duals_diverge(res_p, scale_p, grad_scale))
            {
                status = Status::Infeasible;
                break;
            }
            if iterations >= self.settings.max_iterations {
                break;
            }
            if deadline.is_some_and(|d| Instant::now() >= d) {
                status = Status::OverBudget;
                break;
            }
            if !self.factor() {
                status = Status::NumericalFailure;
                break;
            }
            iterations += 1;
            self.mehrotra_step(mu);
            if self.trial && accept(&self.trial_u) {
                self.u.copy_from_slice(&self.trial_u);
                self.rollout();
                status = Status::Accepted;
                break;
            }
        }
        if !matches!(
            status,
            Status::Solved | Status::Infeasible | Status::Accepted
        ) {
            self.x.copy_from_slice(&self.best_x);
            self.u.copy_from_slice(&self.best_u);
        }
        let (res_p, res_d, mu, _) = self.residuals();
        Ok(Outcome {
            status,
            iterations,
            objective: self.objective(),
            primal_residual: res_p,
            dual_residual: res_d,
            mu,
        })
    }

    fn initialise(&mut self, x0: &[f64], start: Start<'_>) {
        let (n, m, nn) = (self.n, self.m, self.nn);
        self.x[..n].copy_from_slice(x0);
        match start {
            Start::Cold => {
                // Zero inputs and states, moved into their boxes, not the rollout: with an
                // unstable A the rollout of zero inputs grows like |eig|^N, and its huge
                // terminal level makes the first steps tiny. The infeasible-start method
                // closes the dynamics residual (only `x_1 - A x_0` is nonzero) in its
                // first full step.
                for k in 0..nn {
                    for j in 0..m {
                        self.u[k * m + j] = inside(self.prob.u_min[j], self.prob.u_max[j]);
                    }
                    for j in 0..n {
                        self.x[(k + 1) * n + j] = inside(self.prob.x_min[j], self.prob.x_max[j]);
                    }
                }
            }
            Start::Inputs(u) => {
                self.u.copy_from_slice(u);
                self.rollout();
            }
        }
        self.y.fill(0.0);
        self.nu.fill(0.0);
        // Slacks from the constraint values, kept away from zero so that the first
        // Newton steps are well scaled; the primal residual absorbs the difference.
        self.s.fill(0.0);
        self.lam.fill(1.0);
        self.residuals();
        for i in 0..self.s.len() {
            // rc = c(z) + s with s = 0 here, so -rc is the slack of the row.
            self.s[i] = (-self.rc[i]).max(1.0);
        }
    }
}

impl Solver {
    /// States `x_1..x_N` from `x_0` and the inputs.
    fn rollout(&mut self) {
        let (n, m, nn) = (self.n, self.m, self.nn);
        for k in 0..nn {
            let (lo, hi) = self.x.split_at_mut((k + 1) * n);
            let xn = &mut hi[..n];
            mat_vec(&self.prob.a, &lo[k * n..], xn);
            mat_vec_add(&self.prob.b, 1.0, &self.u[k * m..(k + 1) * m], xn);
        }
    }
}

fn push_box(rows: &mut Vec<BoxRow>, on_x: bool, idx: usize, lo: f64, hi: f64) {
    if lo.is_finite() {
        rows.push(BoxRow {
            on_x,
            idx,
            sign: -1.0,
            beta: -lo,
        });
    }
    if hi.is_finite() {
        rows.push(BoxRow {
            on_x,
            idx,
            sign: 1.0,
            beta: hi,
        });
    }
}

/// The point of `[lo, hi]` nearest zero (the midpoint when both bounds are finite and
/// exclude zero).
fn inside(lo: f64, hi: f64) -> f64 {
    if lo <= 0.0 && 0.0 <= hi {
        0.0
    } else if lo.is_finite() && hi.is_finite() {
        0.5 * (lo + hi)
    } else if lo.is_finite() {
        lo
    } else {
        hi
    }
}

#[inline(always)]
fn inf_norm(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |a, x| a.max(x.abs()))
}

#[inline(always)]
fn axpy(a: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += a * xi;
    }
}
