//! The primal-dual interior-point method (Mehrotra predictor-corrector) over the Riccati
//! step of [`crate::riccati`]. The method is written down in the crate docs.

use std::time::{Duration, Instant};

use nalgebra::DMatrix;

use crate::dense::{dot, lu_solve_in_place, mat_tr_vec_add, mat_vec, mat_vec_add, quad_form};
use crate::error::OcpError;
use crate::problem::{Problem, Terminal};
use crate::riccati::Riccati;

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
    /// predictor's (see `Riccati::refine`).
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
        }
        if status != Status::Solved && status != Status::Infeasible {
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
                for k in 0..nn {
                    let (lo, hi) = self.x.split_at_mut((k + 1) * n);
                    let xn = &mut hi[..n];
                    mat_vec(&self.prob.a, &lo[k * n..], xn);
                    mat_vec_add(&self.prob.b, 1.0, &self.u[k * m..(k + 1) * m], xn);
                }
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

    /// Residuals of the KKT conditions at the iterate; returns the primal and dual
    /// residual (max norms), `mu` and the dual residual's scale `1 + |grad f|_inf`.
    fn residuals(&mut self) -> (f64, f64, f64, f64) {
        let (n, m, nn) = (self.n, self.m, self.nn);
        let p = &self.prob;
        self.rdx[..n].fill(0.0);
        for k in 1..=nn {
            let r = &mut self.rdx[k * n..(k + 1) * n];
            mat_vec(&p.state_weight[k], &self.x[k * n..(k + 1) * n], r);
            for (ri, qi) in r.iter_mut().zip(&self.q_lin[k * n..(k + 1) * n]) {
                *ri = 2.0 * *ri + qi;
            }
        }
        for k in 0..nn {
            let r = &mut self.rdu[k * m..(k + 1) * m];
            mat_vec(&p.input_weight[k], &self.u[k * m..(k + 1) * m], r);
            for (ri, qi) in r.iter_mut().zip(&self.r_lin[k * m..(k + 1) * m]) {
                *ri = 2.0 * *ri + qi;
            }
        }
        let grad_scale = 1.0 + inf_norm(&self.rdx).max(inf_norm(&self.rdu));
        for k in 0..nn {
            let yk = &self.y[k * n..(k + 1) * n];
            mat_tr_vec_add(&p.b, -1.0, yk, &mut self.rdu[k * m..(k + 1) * m]);
            for (r, yi) in self.rdx[(k + 1) * n..(k + 2) * n].iter_mut().zip(yk) {
                *r += yi;
            }
            if k > 0 {
                mat_tr_vec_add(&p.a, -1.0, yk, &mut self.rdx[k * n..(k + 1) * n]);
            }
            let rp = &mut self.rp[k * n..(k + 1) * n];
            rp.copy_from_slice(&self.x[(k + 1) * n..(k + 2) * n]);
            mat_vec_add(&p.a, -1.0, &self.x[k * n..(k + 1) * n], rp);
            mat_vec_add(&p.b, -1.0, &self.u[k * m..(k + 1) * m], rp);
        }
        let mut res_p = inf_norm(&self.rp);
        for (i, row) in self.rows.iter().enumerate() {
            let v = if row.on_x {
                self.x[row.idx]
            } else {
                self.u[row.idx]
            };
            let c = row.sign * v - row.beta;
            self.rc[i] = c + self.s[i];
            res_p = res_p.max(c.max(0.0));
            let g = if row.on_x {
                &mut self.rdx[row.idx]
            } else {
                &mut self.rdu[row.idx]
            };
            *g += row.sign * self.lam[i];
        }
        let xn = &self.x[nn * n..];
        if let (Some(ie), Terminal::Ellipsoid { p_f, alpha }) = (self.ell, &p.terminal) {
            mat_vec(p_f, xn, &mut self.ge);
            self.ge.iter_mut().for_each(|g| *g *= 2.0);
            let c = 0.5 * dot(&self.ge, xn) - alpha;
            self.rc[ie] = c + self.s[ie];
            res_p = res_p.max(c.max(0.0));
            for (r, g) in self.rdx[nn * n..].iter_mut().zip(&self.ge) {
                *r += self.lam[ie] * g;
            }
        }
        if self.equality {
            res_p = res_p.max(inf_norm(xn));
            for (r, v) in self.rdx[nn * n..].iter_mut().zip(&self.nu) {
                *r += v;
            }
        }
        if let (Some(id), Some(d)) = (self.dec, &p.decrease) {
            let mut val = quad_form(&d.q, &self.x[..n]);
            for k in 1..=nn {
                let w = if k == nn { &d.p } else { &d.q };
                let g = &mut self.gdx[k * n..(k + 1) * n];
                mat_vec(w, &self.x[k * n..(k + 1) * n], g);
                val += dot(g, &self.x[k * n..(k + 1) * n]);
                g.iter_mut().for_each(|v| *v *= 2.0);
            }
            for k in 0..nn {
                let g = &mut self.gdu[k * m..(k + 1) * m];
                mat_vec(&d.r, &self.u[k * m..(k + 1) * m], g);
                val += dot(g, &self.u[k * m..(k + 1) * m]);
                g.iter_mut().for_each(|v| *v *= 2.0);
            }
            let c = val - self.decrease_bound;
            self.rc[id] = c + self.s[id];
            res_p = res_p.max(c.max(0.0));
            let l = self.lam[id];
            for (r, g) in self.rdx.iter_mut().zip(&self.gdx) {
                *r += l * g;
            }
            for (r, g) in self.rdu.iter_mut().zip(&self.gdu) {
                *r += l * g;
            }
        }
        // The rows' residual `c + s` also counts: an iterate whose slack disagrees with its
        // constraint value is not primal feasible in the interior-point sense.
        res_p = res_p.max(inf_norm(&self.rc));
        self.rdx[..n].fill(0.0);
        let res_d = inf_norm(&self.rdx).max(inf_norm(&self.rdu));
        let mu = if self.s.is_empty() {
            0.0
        } else {
            dot(&self.s, &self.lam) / self.s.len() as f64
        };
        (res_p, res_d, mu, grad_scale)
    }

    /// Objective at the iterate, including the constant stage-0 term.
    fn objective(&self) -> f64 {
        let (n, m, nn) = (self.n, self.m, self.nn);
        let p = &self.prob;
        let mut f = 0.0;
        for k in 0..=nn {
            let xk = &self.x[k * n..(k + 1) * n];
            f += quad_form(&p.state_weight[k], xk) + dot(&self.q_lin[k * n..(k + 1) * n], xk);
        }
        for k in 0..nn {
            let uk = &self.u[k * m..(k + 1) * m];
            f += quad_form(&p.input_weight[k], uk) + dot(&self.r_lin[k * m..(k + 1) * m], uk);
        }
        f
    }

    /// A Farkas-type test: with the duals normalised to unit max norm, the Lagrangian
    /// without the objective, `l(z) = y'(Cz - b) + nu'x_N + sum lam_i c_i(z)`, is convex;
    /// where its gradient vanishes its value is its infimum, and a positive infimum proves
    /// that no `z` satisfies the constraints. The objective's share of the dual residual
    /// shrinks as the duals diverge, which is what an infeasible problem makes them do.
    fn certifies_infeasibility(&mut self) -> bool {
        let big = inf_norm(&self.lam)
            .max(inf_norm(&self.y))
            .max(inf_norm(&self.nu));
        if big < 1e6 {
            return false;
        }
        // l(z) from the residuals: c_i(z) = rc_i - s_i, Cz - b = rp.
        let mut ell = dot(&self.y, &self.rp);
        for i in 0..self.s.len() {
            ell += self.lam[i] * (self.rc[i] - self.s[i]);
        }
        if self.equality {
            ell += dot(&self.nu, &self.x[self.nn * self.n..]);
        }
        let ell = ell / big;
        if ell <= 1e-8 {
            return false;
        }
        // Gradient of l: the dual residual minus the objective gradient.
        let (n, m, nn) = (self.n, self.m, self.nn);
        let p = &self.prob;
        let mut g_inf = 0.0f64;
        for k in 1..=nn {
            mat_vec(
                &p.state_weight[k],
                &self.x[k * n..(k + 1) * n],
                &mut self.scratch_x[..n],
            );
            for j in 0..n {
                let gf = 2.0 * self.scratch_x[j] + self.q_lin[k * n + j];
                g_inf = g_inf.max((self.rdx[k * n + j] - gf).abs());
            }
        }
        for k in 0..nn {
            mat_vec(
                &p.input_weight[k],
                &self.u[k * m..(k + 1) * m],
                &mut self.scratch_u[..m],
            );
            for j in 0..m {
                let gf = 2.0 * self.scratch_u[j] + self.r_lin[k * m + j];
                g_inf = g_inf.max((self.rdu[k * m + j] - gf).abs());
            }
        }
        let z_inf = 1.0 + inf_norm(&self.x).max(inf_norm(&self.u));
        let dim = (self.x.len() + self.u.len()) as f64;
        g_inf / big * z_inf * dim <= 0.1 * ell
    }

    /// The divergence test: multipliers beyond `1e9` times the objective's gradient scale
    /// while the primal residual stays above `1e-6` of its scale. A feasible problem's
    /// multipliers are bounded (by its Lagrange multipliers, large only within a relative
    /// distance ~1e-9 of infeasibility); an infeasible-start method on an infeasible
    /// problem drives them up geometrically while the residual stalls. This is a
    /// heuristic verdict, checked against clarabel's certificates in the tests; with the
    /// ellipsoid's curvature the dual residual grows with the duals, so the Farkas test
    /// above rarely fires on an infeasible ellipsoid.
    fn duals_diverge(&self, res_p: f64, scale_p: f64, grad_scale: f64) -> bool {
        let big = inf_norm(&self.lam)
            .max(inf_norm(&self.y))
            .max(inf_norm(&self.nu));
        big > 1e9 * grad_scale && res_p > 1e-6 * scale_p
    }

    /// Assembles the Newton blocks at the iterate and factors them; `false` if a block is
    /// not numerically positive definite.
    fn factor(&mut self) -> bool {
        let (n, m, nn) = (self.n, self.m, self.nn);
        let p = &self.prob;
        let lam_d = self.dec.map_or(0.0, |i| self.lam[i]);
        for k in 1..=nn {
            let h = &mut self.hx[k];
            h.copy_from(&p.state_weight[k]);
            *h *= 2.0;
            if let Some(d) = &p.decrease {
                let w = if k == nn { &d.p } else { &d.q };
                h.zip_apply(w, |a, b| *a += 2.0 * lam_d * b);
            }
        }
        for k in 0..nn {
            let h = &mut self.hu[k];
            h.copy_from(&p.input_weight[k]);
            *h *= 2.0;
            if let Some(d) = &p.decrease {
                h.zip_apply(&d.r, |a, b| *a += 2.0 * lam_d * b);
            }
        }
        for (i, row) in self.rows.iter().enumerate() {
            let w = self.lam[i] / self.s[i];
            if row.on_x {
                let (k, j) = (row.idx / n, row.idx % n);
                self.hx[k][(j, j)] += w;
            } else {
                let (k, j) = (row.idx / m, row.idx % m);
                self.hu[k][(j, j)] += w;
            }
        }
        if let (Some(ie), Terminal::Ellipsoid { p_f, .. }) = (self.ell, &p.terminal) {
            // The curvature 2 lam_e P_f goes into the block; the rank-one part
            // (lam_e / s_e) g_e g_e' is a low-rank term (see `low_rank_correction`).
            let l = self.lam[ie];
            self.hx[nn].zip_apply(p_f, |a, b| *a += 2.0 * l * b);
        }
        // Rounding in P_k can cost definiteness when barrier weights reach ~1e12 near
        // the solution; a diagonal shift at the rounding level of the largest block entry
        // restores it, and refinement against the shifted blocks keeps the step consistent.
        let mut shift = 0.0;
        let scale = self
            .hx
            .iter()
            .chain(&self.hu)
            .fold(1.0f64, |a, h| a.max(h.amax()));
        while self.ric.factor(&self.hx, &self.hu).is_err() {
            let next = if shift == 0.0 {
                1e-14 * scale
            } else {
                shift * 100.0
            };
            if !next.is_finite() || next > 1e-6 * scale {
                return false;
            }
            for h in self.hx.iter_mut().skip(1).chain(self.hu.iter_mut()) {
                for i in 0..h.nrows() {
                    h[(i, i)] += next - shift;
                }
            }
            shift = next;
        }
        // Responses of the factored step to the low-rank parts (crate docs, "Low-rank
        // terms"): the rank-one rows' gradients, and unit multipliers of x_N = 0.
        let nr = self.rank_rows.len();
        for r in 0..nr {
            if Some(self.rank_rows[r]) == self.ell {
                self.rg_x[r].fill(0.0);
                self.rg_x[r][nn * n..].copy_from_slice(&self.ge);
                self.rg_u[r].fill(0.0);
            } else {
                self.rg_x[r].copy_from_slice(&self.gdx);
                self.rg_u[r].copy_from_slice(&self.gdu);
            }
        }
        self.cv.fill(0.0);
        for r in 0..nr {
            self.ric.solve(
                &self.rg_x[r],
                &self.rg_u[r],
                &self.cv,
                &mut self.rv_x[r],
                &mut self.rv_u[r],
                &mut self.rv_y[r],
            );
            if self.settings.refinement {
                self.ric.refine(
                    &self.hx,
                    &self.hu,
                    &self.rg_x[r],
                    &self.rg_u[r],
                    &self.cv,
                    &mut self.rv_x[r],
                    &mut self.rv_u[r],
                    &mut self.rv_y[r],
                );
            }
        }
        for r in 0..nr {
            for c in 0..nr {
                self.g_v[(r, c)] =
                    dot(&self.rg_x[r], &self.rv_x[c]) + dot(&self.rg_u[r], &self.rv_u[c]);
            }
        }
        if self.equality {
            self.gu.fill(0.0);
            for i in 0..n {
                self.gx.fill(0.0);
                self.gx[nn * n + i] = 1.0;
                self.ric.solve(
                    &self.gx,
                    &self.gu,
                    &self.cv,
                    &mut self.ry_x[i],
                    &mut self.ry_u[i],
                    &mut self.ry_y[i],
                );
                if self.settings.refinement {
                    self.ric.refine(
                        &self.hx,
                        &self.hu,
                        &self.gx,
                        &self.gu,
                        &self.cv,
                        &mut self.ry_x[i],
                        &mut self.ry_u[i],
                        &mut self.ry_y[i],
                    );
                }
                for r in 0..n {
                    self.resp_xn[(r, i)] = self.ry_x[i][nn * n + r];
                }
                for r in 0..nr {
                    self.g_y[(r, i)] =
                        dot(&self.rg_x[r], &self.ry_x[i]) + dot(&self.rg_u[r], &self.ry_u[i]);
                }
            }
        }
        true
    }

    /// The predictor, the centring parameter, the corrector and the update.
    fn mehrotra_step(&mut self, mu: f64) {
        let ni = self.s.len();
        for i in 0..ni {
            self.rs[i] = self.s[i] * self.lam[i];
        }
        // The affine step only sets the centring and the second-order terms, so it is not
        // refined, unless there are no inequalities and it is the step.
        self.newton_direction(ni == 0 && self.settings.refinement);
        if ni > 0 {
            let a_aff = self.max_step();
            let mut mu_aff = 0.0;
            for i in 0..ni {
                mu_aff += (self.s[i] + a_aff * self.ds[i]) * (self.lam[i] + a_aff * self.dlam[i]);
            }
            mu_aff /= ni as f64;
            let sigma = (mu_aff / mu).clamp(0.0, 1.0).powi(3);
            self.ds_aff.copy_from_slice(&self.ds);
            self.dlam_aff.copy_from_slice(&self.dlam);
            self.curvature_correction();
            for i in 0..ni {
                self.rs[i] =
                    self.s[i] * self.lam[i] + self.ds_aff[i] * self.dlam_aff[i] - sigma * mu;
            }
            self.newton_direction(self.settings.refinement);
        }
        let alpha = if ni > 0 {
            (0.99 * self.max_step()).min(1.0)
        } else {
            1.0
        };
        axpy(alpha, &self.dx, &mut self.x);
        axpy(alpha, &self.du, &mut self.u);
        axpy(alpha, &self.dy, &mut self.y);
        axpy(alpha, &self.dnu, &mut self.nu);
        axpy(alpha, &self.ds, &mut self.s);
        axpy(alpha, &self.dlam, &mut self.lam);
    }

    /// Second-order correction of the quadratic rows for the corrector: the linearised
    /// row `c + J dz` misses `dz'(Hess c / 2) dz`, which along the affine step is known;
    /// adding it to `rc` makes the corrected step aim at the curved boundary (as
    /// Mehrotra's `ds_aff dlam_aff` does for complementarity). Without it the iteration
    /// can cycle with an active ellipsoid and active input bounds.
    fn curvature_correction(&mut self) {
        let (n, m, nn) = (self.n, self.m, self.nn);
        if let (Some(ie), Terminal::Ellipsoid { p_f, .. }) = (self.ell, &self.prob.terminal) {
            self.rc[ie] += quad_form(p_f, &self.dx[nn * n..]);
        }
        if let (Some(id), Some(d)) = (self.dec, &self.prob.decrease) {
            let mut q = 0.0;
            for k in 1..=nn {
                let w = if k == nn { &d.p } else { &d.q };
                q += quad_form(w, &self.dx[k * n..(k + 1) * n]);
            }
            for k in 0..nn {
                q += quad_form(&d.r, &self.du[k * m..(k + 1) * m]);
            }
            self.rc[id] += q;
        }
    }

    /// Largest step in `(0, 1]` keeping `s` and `lam` non-negative.
    fn max_step(&self) -> f64 {
        let mut a = 1.0f64;
        for i in 0..self.s.len() {
            if self.ds[i] < 0.0 {
                a = a.min(-self.s[i] / self.ds[i]);
            }
            if self.dlam[i] < 0.0 {
                a = a.min(-self.lam[i] / self.dlam[i]);
            }
        }
        a
    }

    /// The Newton direction for the current complementarity target `rs`.
    fn newton_direction(&mut self, refine: bool) {
        let (n, nn) = (self.n, self.nn);
        // Linear term of the step problem: rd + J' S^{-1} (Lam rc - rs).
        self.gx.copy_from_slice(&self.rdx);
        self.gu.copy_from_slice(&self.rdu);
        for (i, row) in self.rows.iter().enumerate() {
            let w = row.sign * (self.lam[i] * self.rc[i] - self.rs[i]) / self.s[i];
            if row.on_x {
                self.gx[row.idx] += w;
            } else {
                self.gu[row.idx] += w;
            }
        }
        if let Some(ie) = self.ell {
            let w = (self.lam[ie] * self.rc[ie] - self.rs[ie]) / self.s[ie];
            for (g, e) in self.gx[nn * n..].iter_mut().zip(&self.ge) {
                *g += w * e;
            }
        }
        if let Some(id) = self.dec {
            let w = (self.lam[id] * self.rc[id] - self.rs[id]) / self.s[id];
            axpy(w, &self.gdx, &mut self.gx);
            axpy(w, &self.gdu, &mut self.gu);
        }
        for (c, r) in self.cv.iter_mut().zip(&self.rp) {
            *c = -r;
        }
        self.gx[..n].fill(0.0);
        self.back_substitute(refine);
        self.dnu.fill(0.0);
        if !self.rank_rows.is_empty() || self.equality {
            self.low_rank_correction();
        }
        // Slack and multiplier steps: ds = -rc - J dz, dlam = (-rs - lam ds) / s.
        for (i, row) in self.rows.iter().enumerate() {
            let dv = if row.on_x {
                self.dx[row.idx]
            } else {
                self.du[row.idx]
            };
            self.ds[i] = -self.rc[i] - row.sign * dv;
        }
        if let Some(ie) = self.ell {
            self.ds[ie] = -self.rc[ie] - dot(&self.ge, &self.dx[nn * n..]);
        }
        if let Some(id) = self.dec {
            self.ds[id] = -self.rc[id] - dot(&self.gdx, &self.dx) - dot(&self.gdu, &self.du);
        }
        for i in 0..self.s.len() {
            self.dlam[i] = (-self.rs[i] - self.lam[i] * self.ds[i]) / self.s[i];
        }
        for (r, &i) in self.rank_rows.iter().enumerate() {
            // dlam_r = S^{-1}(Lam rc - rs) + rho g_r'dz, and rho g_r'dz is t_r: taking it
            // from the small system avoids forming rho (g_r'dz), whose rounding is amplified
            // by rho ~ 1e12 once the row is active and its slack small.
            self.dlam[i] = (self.lam[i] * self.rc[i] - self.rs[i]) / self.s[i] + self.t_rank[r];
        }
    }

    /// Adds the rank-one Hessian terms `rho_r g_r g_r'` of the quadratic rows
    /// (Sherman-Morrison) and the terminal equality's multiplier (a Schur complement on
    /// `nu`) to the step in `dx, du, dy`: the step is linear in a few scalars
    /// `(t_r, dnu)`, which a small dense system fixes, and is the uncorrected step plus
    /// the stored responses weighted by them.
    fn low_rank_correction(&mut self) {
        let (n, nn) = (self.n, self.nn);
        let nr = self.rank_rows.len();
        let size = nr + if self.equality { n } else { 0 };
        // Row r: t_r - rho_r (g_r'w + sum_s t_s g_r'V_s + sum_i dnu_i g_r'Y_i) = 0.
        for (r, &i) in self.rank_rows.iter().enumerate() {
            let rho = self.lam[i] / self.s[i];
            for c in 0..nr {
                self.small[(r, c)] = f64::from(u8::from(r == c)) - rho * self.g_v[(r, c)];
            }
            if self.equality {
                for c in 0..n {
                    self.small[(r, nr + c)] = -rho * self.g_y[(r, c)];
                }
            }
            self.small_rhs[r] = rho * (dot(&self.rg_x[r], &self.dx) + dot(&self.rg_u[r], &self.du));
        }
        // Rows of x_N = 0: w_xN + sum_s t_s V_s,xN + X dnu = -x_N.
        if self.equality {
            for r in 0..n {
                for c in 0..nr {
                    self.small[(nr + r, c)] = self.rv_x[c][nn * n + r];
                }
                for c in 0..n {
                    self.small[(nr + r, nr + c)] = self.resp_xn[(r, c)];
                }
                self.small_rhs[nr + r] = -self.x[nn * n + r] - self.dx[nn * n + r];
            }
        }
        self.t_rank.fill(0.0);
        if !lu_solve_in_place(&mut self.small, size, &mut self.small_rhs) {
            // A singular coupling (an uncontrollable terminal equality) leaves the
            // uncorrected step; the iteration then makes no progress and stops at its cap.
            return;
        }
        // The step is linear in (t, dnu): combine the stored responses rather than
        // back-substituting once more.
        for r in 0..nr {
            let t = self.small_rhs[r];
            self.t_rank[r] = t;
            axpy(t, &self.rv_x[r], &mut self.dx);
            axpy(t, &self.rv_u[r], &mut self.du);
            axpy(t, &self.rv_y[r], &mut self.dy);
        }
        if self.equality {
            for i in 0..n {
                let v = self.small_rhs[nr + i];
                self.dnu[i] = v;
                axpy(v, &self.ry_x[i], &mut self.dx);
                axpy(v, &self.ry_u[i], &mut self.du);
                axpy(v, &self.ry_y[i], &mut self.dy);
            }
        }
    }

    /// The step for the current `gx, gu, cv` into `dx, du, dy`, refined once if asked.
    fn back_substitute(&mut self, refine: bool) {
        self.ric.solve(
            &self.gx,
            &self.gu,
            &self.cv,
            &mut self.dx,
            &mut self.du,
            &mut self.dy,
        );
        if refine {
            self.ric.refine(
                &self.hx,
                &self.hu,
                &self.gx,
                &self.gu,
                &self.cv,
                &mut self.dx,
                &mut self.du,
                &mut self.dy,
            );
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

fn inf_norm(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |a, x| a.max(x.abs()))
}

fn axpy(a: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += a * xi;
    }
}
