//! Sequential convex (SQP-style) plan search for nonlinear models.
//!
//! Around the current iterate `ubar` (rolled out to `xbar`), the dynamics are linearised
//! (`dx_{j+1} = f_x dx_j + f_u du_j`) and one convex conic problem is solved with clarabel:
//!
//! ```text
//! min 1/2 ||du||^2 + rho t
//! s.t. u_min <= ubar + du <= u_max,  |du| <= Delta          (hard; du = 0 is feasible)
//!      state box, terminal constraint, full-cost decrease     (linearised, softened by t >= 0)
//! ```
//!
//! The candidate `ubar + du` is rolled out on the *nonlinear model* and checked; it is
//! returned only if it passes every check. Otherwise it replaces `ubar` if it reduced the
//! largest violation (trust region grows), else the trust region shrinks. Several seeds
//! (the initial guess, then constant plans at fractions of the input bounds) are tried in
//! turn, because at `u = 0` the Jacobian `f_u` of Example 2 (`3u^2`) vanishes.
//! This path allocates (it builds a fresh conic problem per iteration); it only runs when
//! the warm start was rejected.

use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::DMatrix;

use super::plan::MpcProblem;
use crate::constraint::{DECREASE_MARGIN, SOLVER_MARGIN, Terminal, TerminalSet};
use crate::cost::quad_form;
use crate::model::PredictionModel;
use crate::qp::{ConicRows, csc_from_triplets};

/// Settings of the SQP search.
#[derive(Debug, Clone, PartialEq)]
pub struct SqpOptions {
    /// Convex subproblems per seed.
    pub max_iterations: usize,
    /// Seeds after the initial guess: constant plans `s * u_max` (or `s * |u_min|` for
    /// negative `s`), per input.
    pub seeds: Vec<f64>,
    /// Penalty on the constraint slack.
    pub penalty: f64,
    /// Initial trust-region radius as a fraction of the input range (1 when unbounded).
    pub trust_fraction: f64,
    /// Improvement budget: convex subproblems minimising the (linearised) full cost after a
    /// feasible plan was found; a candidate replaces the plan only if it passes every check
    /// on the model and lowers the full cost (0 = off).
    pub improve_iterations: usize,
}

impl Default for SqpOptions {
    fn default() -> Self {
        Self {
            max_iterations: 40,
            seeds: vec![-1.0, 1.0, -0.5, 0.5],
            penalty: 1e4,
            trust_fraction: 0.25,
            improve_iterations: 10,
        }
    }
}

/// The SQP search state (buffers reused across calls).
#[derive(Debug)]
pub(crate) struct SqpPlanner {
    opts: SqpOptions,
    n: usize,
    m: usize,
    horizon: usize,
    ubar: Vec<f64>,
    xbar: Vec<f64>,
    cand: Vec<f64>,
    cand_x: Vec<f64>,
    fx: Vec<f64>,
    fu: Vec<f64>,
}

impl SqpPlanner {
    pub(crate) fn new(n: usize, m: usize, horizon: usize, opts: SqpOptions) -> Self {
        Self {
            opts,
            n,
            m,
            horizon,
            ubar: vec![0.0; horizon * m],
            xbar: vec![0.0; (horizon + 1) * n],
            cand: vec![0.0; horizon * m],
            cand_x: vec![0.0; (horizon + 1) * n],
            fx: vec![0.0; n * n],
            fu: vec![0.0; n * m],
        }
    }

    /// Merit: largest violation of boxes, terminal and (full-cost) decrease.
    fn merit<M: PredictionModel>(
        p: &MpcProblem<M>,
        x0: &[f64],
        plan: &[f64],
        states: &mut [f64],
        bound: Option<f64>,
    ) -> (f64, bool) {
        let e = p.evaluate(x0, plan, states);
        let dec = bound.map_or(0.0, |b| (e.full_cost - b).max(0.0));
        let ok = e.feasible && bound.is_none_or(|b| e.phi <= b + 1e-9 * (1.0 + b.abs()));
        (e.violation.max(dec), ok)
    }

    /// Search for a plan; returns (found, iterations). The plan is written to `out`.
    pub(crate) fn find<M: PredictionModel>(
        &mut self,
        p: &MpcProblem<M>,
        x0: &[f64],
        guess: &[f64],
        bound: Option<f64>,
        out: &mut [f64],
    ) -> (bool, u32) {
        let mut iters = 0u32;
        if let Some(b) = bound
            && b - quad_form(p.cost.q(), x0) < 0.0
            && p.terminal.set().is_none_or(|w| !w.contains(x0))
        {
            // Stage 0 alone (theta = 1 outside W) already exceeds the bound.
            return (false, 0);
        }
        let nseeds = 1 + self.opts.seeds.len();
        for s in 0..nseeds {
            if s == 0 {
                self.ubar.copy_from_slice(guess);
            } else {
                let f = self.opts.seeds[s - 1];
                for j in 0..self.horizon {
                    for i in 0..self.m {
                        let lim = if f >= 0.0 {
                            p.bounds.u_max[i]
                        } else {
                            -p.bounds.u_min[i]
                        };
                        let lim = if lim.is_finite() { lim } else { 1.0 };
                        self.ubar[j * self.m + i] = f * lim;
                    }
                }
            }
            for j in 0..self.horizon {
                p.bounds
                    .saturate_u(&mut self.ubar[j * self.m..(j + 1) * self.m]);
            }
            let (mut viol, ok) = Self::merit(p, x0, &self.ubar, &mut self.xbar, bound);
            if ok {
                iters += self.improve(p, x0, bound);
                out.copy_from_slice(&self.ubar);
                return (true, iters);
            }
            let mut delta = (0..self.m)
                .map(|i| {
                    let r = p.bounds.u_max[i] - p.bounds.u_min[i];
                    if r.is_finite() { r } else { 1.0 }
                })
                .fold(f64::INFINITY, f64::min)
                * self.opts.trust_fraction;
            let delta_max = delta * 8.0;
            for _ in 0..self.opts.max_iterations {
                iters += 1;
                let Some(step_norm) = self.subproblem(p, x0, bound, delta, false) else {
                    break;
                };
                let (cv, ok) = Self::merit(p, x0, &self.cand, &mut self.cand_x, bound);
                if ok {
                    self.ubar.copy_from_slice(&self.cand);
                    iters += self.improve(p, x0, bound);
                    out.copy_from_slice(&self.ubar);
                    return (true, iters);
                }
                if cv < viol - 1e-12 {
                    self.ubar.copy_from_slice(&self.cand);
                    self.xbar.copy_from_slice(&self.cand_x);
                    viol = cv;
                    delta = (delta * 2.0).min(delta_max);
                } else {
                    delta *= 0.25;
                }
                if step_norm < 1e-10 || delta < 1e-9 {
                    break;
                }
            }
        }
        (false, iters)
    }

    /// Improvement phase from the feasible `ubar`: returns the iterations spent; `ubar`
    /// holds the best plan found (always one that passed every check).
    fn improve<M: PredictionModel>(
        &mut self,
        p: &MpcProblem<M>,
        x0: &[f64],
        bound: Option<f64>,
    ) -> u32 {
        let mut iters = 0;
        let mut best = p.evaluate(x0, &self.ubar, &mut self.xbar).full_cost;
        let mut delta = (0..self.m)
            .map(|i| {
                let r = p.bounds.u_max[i] - p.bounds.u_min[i];
                if r.is_finite() { r } else { 1.0 }
            })
            .fold(f64::INFINITY, f64::min)
            * self.opts.trust_fraction;
        for _ in 0..self.opts.improve_iterations {
            iters += 1;
            let Some(step) = self.subproblem(p, x0, bound, delta, true) else {
                break;
            };
            let e = p.evaluate(x0, &self.cand, &mut self.cand_x);
            let (_, ok) = Self::merit(p, x0, &self.cand, &mut self.cand_x, bound);
            if ok && e.full_cost < best - 1e-12 {
                best = e.full_cost;
                self.ubar.copy_from_slice(&self.cand);
                delta *= 2.0;
            } else {
                delta *= 0.25;
            }
            if step < 1e-9 || delta < 1e-9 {
                break;
            }
        }
        iters
    }

    /// Build and solve the convex subproblem around `ubar`; writes `cand`. Returns `||du||_inf`.
    /// `cost_objective`: minimise the linearised full cost instead of `||du||^2`.
    fn subproblem<M: PredictionModel>(
        &mut self,
        p: &MpcProblem<M>,
        x0: &[f64],
        bound: Option<f64>,
        delta: f64,
        cost_objective: bool,
    ) -> Option<f64> {
        let (n, m, nh) = (self.n, self.m, self.horizon);
        let nd = nh * m;
        let t = nd; // slack column
        let cols = nd + 1;
        if !crate::model::rollout(&p.model, x0, &self.ubar, &mut self.xbar) {
            return None;
        }
        // Sensitivities T_j (n x nd): dx_j = T_j du.
        let mut tj: Vec<DMatrix<f64>> = vec![DMatrix::zeros(n, nd); nh + 1];
        for j in 0..nh {
            p.model.jacobians(
                &self.xbar[j * n..(j + 1) * n],
                &self.ubar[j * m..(j + 1) * m],
                &mut self.fx,
                &mut self.fu,
            );
            let fx = DMatrix::from_column_slice(n, n, &self.fx);
            let fu = DMatrix::from_column_slice(n, m, &self.fu);
            let mut next = &fx * &tj[j];
            next.view_mut((0, j * m), (n, m)).copy_from(&fu);
            tj[j + 1] = next;
        }
        let mut rows = ConicRows::default();
        // Hard input box and trust region.
        for j in 0..nh {
            for i in 0..m {
                let c = j * m + i;
                let u = self.ubar[c];
                rows.push_row(
                    &[(c, 1.0)],
                    (p.bounds.u_max[i] - SOLVER_MARGIN - u).min(delta).max(0.0),
                );
                rows.push_row(
                    &[(c, -1.0)],
                    (u - p.bounds.u_min[i] - SOLVER_MARGIN).min(delta).max(0.0),
                );
            }
        }
        rows.push_row(&[(t, -1.0)], 0.0);
        let lin = |j: usize, i: usize| -> Vec<(usize, f64)> {
            (0..nd).map(|c| (c, tj[j][(i, c)])).collect()
        };
        let with_slack = |mut v: Vec<(usize, f64)>, sign: f64| {
            v.iter_mut().for_each(|e| e.1 *= sign);
            v.push((t, -1.0));
            v
        };
        for j in 1..=nh {
            for i in 0..n {
                let xb = self.xbar[j * n + i];
                if p.bounds.x_max[i].is_finite() {
                    rows.push_row(
                        &with_slack(lin(j, i), 1.0),
                        p.bounds.x_max[i] - SOLVER_MARGIN - xb,
                    );
                }
                if p.bounds.x_min[i].is_finite() {
                    rows.push_row(
                        &with_slack(lin(j, i), -1.0),
                        xb - p.bounds.x_min[i] - SOLVER_MARGIN,
                    );
                }
            }
        }
        let xn: Vec<f64> = self.xbar[nh * n..(nh + 1) * n].to_vec();
        match &p.terminal {
            Terminal::Origin => {
                for (i, xi) in xn.iter().enumerate() {
                    rows.push_row(&with_slack(lin(nh, i), 1.0), -xi);
                    rows.push_row(&with_slack(lin(nh, i), -1.0), *xi);
                }
            }
            Terminal::Set {
                set: TerminalSet::Polytope { h, b },
                ..
            } => {
                for r in 0..h.nrows() {
                    let hr = h.row(r);
                    let coeffs: Vec<(usize, f64)> = (0..nd)
                        .map(|c| (c, (0..n).map(|i| hr[i] * tj[nh][(i, c)]).sum()))
                        .collect();
                    let hx: f64 = (0..n).map(|i| hr[i] * xn[i]).sum();
                    rows.push_row(&with_slack(coeffs, 1.0), b[r] * (1.0 - SOLVER_MARGIN) - hx);
                }
            }
            Terminal::Set { .. } => {}
        }
        let nonneg = rows.b.len();
        let mut cones = vec![SupportedConeT::NonnegativeConeT(nonneg)];
        if let Some(TerminalSet::Ellipsoid { p: pm, alpha }) = p.terminal.set() {
            let u = pm.clone().cholesky()?.l().transpose();
            let ut = &u * &tj[nh];
            let xnv = nalgebra::DVector::from_column_slice(&xn);
            let ux = &u * xnv;
            rows.push_row(&[(t, -1.0)], alpha.sqrt() * (1.0 - SOLVER_MARGIN));
            for r in 0..n {
                let coeffs: Vec<(usize, f64)> = (0..nd).map(|c| (c, -ut[(r, c)])).collect();
                rows.push_row(&coeffs, ux[r]);
            }
            cones.push(SupportedConeT::SecondOrderConeT(n + 1));
        }
        if let Some(bnd) = bound {
            let c = bnd - quad_form(p.cost.q(), x0);
            let c = c - DECREASE_MARGIN * (1.0 + c.abs());
            let uq = p.cost.q().clone().cholesky()?.l().transpose();
            let ur = p.cost.r().clone().cholesky()?.l().transpose();
            let r0 = rows.b.len();
            rows.push_row(&[(t, -1.0)], c + 1.0);
            rows.push_row(&[(t, -1.0)], c - 1.0);
            for (j, tjj) in tj.iter().enumerate().take(nh) {
                for r in 0..m {
                    let coeffs: Vec<(usize, f64)> =
                        (0..m).map(|l| (j * m + l, -2.0 * ur[(r, l)])).collect();
                    let v: f64 = (0..m).map(|l| ur[(r, l)] * self.ubar[j * m + l]).sum();
                    rows.push_row(&coeffs, 2.0 * v);
                }
                if j >= 1 {
                    let ut = &uq * tjj;
                    for r in 0..n {
                        let coeffs: Vec<(usize, f64)> =
                            (0..nd).map(|c| (c, -2.0 * ut[(r, c)])).collect();
                        let v: f64 = (0..n).map(|l| uq[(r, l)] * self.xbar[j * n + l]).sum();
                        rows.push_row(&coeffs, 2.0 * v);
                    }
                }
            }
            cones.push(SupportedConeT::SecondOrderConeT(rows.b.len() - r0));
        }
        let nrows = rows.b.len();
        let a = csc_from_triplets(nrows, cols, &rows.trip);
        let mut q = vec![0.0; cols];
        let mut ptrip: Vec<(usize, usize, f64)>;
        if cost_objective {
            // Full cost of (ubar + du, xbar + T du): Hessian 2 (R_j + sum T_j'Q T_j),
            // gradient 2 (R ubar_j + sum T_j'Q xbar_j); a small proximal term keeps it strict.
            let mut h = DMatrix::<f64>::identity(nd, nd) * 1e-6;
            let mut g = nalgebra::DVector::<f64>::zeros(nd);
            for j in 0..nh {
                for r in 0..m {
                    for l in 0..m {
                        h[(j * m + r, j * m + l)] += 2.0 * p.cost.r()[(r, l)];
                        g[j * m + r] += 2.0 * p.cost.r()[(r, l)] * self.ubar[j * m + l];
                    }
                }
                if j >= 1 {
                    let qt = p.cost.q() * &tj[j];
                    h += 2.0 * tj[j].transpose() * &qt;
                    let xj = nalgebra::DVector::from_column_slice(&self.xbar[j * n..(j + 1) * n]);
                    g += 2.0 * tj[j].transpose() * (p.cost.q() * xj);
                }
            }
            ptrip = Vec::new();
            for c in 0..nd {
                for r in 0..=c {
                    ptrip.push((r, c, 0.5 * (h[(r, c)] + h[(c, r)])));
                }
                q[c] = g[c];
            }
        } else {
            ptrip = (0..nd).map(|c| (c, c, 1.0)).collect();
        }
        let pmat = csc_from_triplets(cols, cols, &ptrip);
        q[t] = self.opts.penalty;
        let settings = DefaultSettings::<f64> {
            verbose: false,
            max_iter: 100,
            ..DefaultSettings::default()
        };
        let mut solver = DefaultSolver::new(&pmat, &q, &a, &rows.b, &cones, settings).ok()?;
        solver.solve();
        if !matches!(
            solver.solution.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        ) {
            return None;
        }
        let mut step: f64 = 0.0;
        for c in 0..nd {
            let du = solver.solution.x[c];
            step = step.max(du.abs());
            self.cand[c] = self.ubar[c] + du;
        }
        for j in 0..nh {
            p.bounds.saturate_u(&mut self.cand[j * m..(j + 1) * m]);
        }
        Some(step)
    }
}
