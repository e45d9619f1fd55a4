//! Algorithms 1 and 2 of Section IV (suboptimal classical and dual-mode MPC).
//!
//! Each step, outside `W`:
//! 1. warm start `pi = {v_{k|k-1}, .., v_{k+N-2|k-1}, h_L(x_{k+N-1|k-1})}` (`h_L = 0` for
//!    Algorithm 1), accepted if it satisfies (7), the stability constraint and
//!    `phi(x_k, pi) <= phi_{k-1} - mu L(x_{k-1}, u_{k-1})` → `warm-start`;
//! 2. otherwise search for a plan meeting all of that → `recomputed`. With
//!    [`SuboptimalOptions::candidates`] (default, dual-mode only) two solver-free
//!    candidates are checked first: C1, the shifted plan with the local law acting on the
//!    deviation from the previous prediction (`u_j = v_{j+1|k-1} - K (x_j - x_{j+1|k-1})`,
//!    saturated), and C2, the local-law rollout from `x_k`, each one whose `x_N` ends
//!    outside an ellipsoid `W` moved back onto its level 0.99 by the minimum-norm input
//!    correction (linear model; see `repair_terminal`); then the solver (linear model:
//!    one conic problem, [`crate::qp::ConicMpc`], first at reduced accuracy on tightened
//!    constraints and, if that plan fails the check, at full accuracy
//!    ([`SuboptimalOptions::fast_solve`]); otherwise the SQP search of
//!    [`super::SqpOptions`]). The search is skipped when the bound is below `x_k'Qx_k`,
//!    a lower bound of `phi(x_k, pi)` for every plan (`x_k` is outside `W`);
//! 3. otherwise give the decrease up and search for any feasible plan → `restarted`
//!    (this is also what happens at time 0, where there is no decrease to meet). With
//!    candidates on, a feasible plan already checked this step is taken first: the guess
//!    (if feasible it is exactly what the proximity problem returns), else C1, else C2;
//!    only then the solver;
//! 4. otherwise apply the declared [`Fallback`] → `failed`.
//!
//! The candidates change how a plan is found, never what is accepted: every plan is rolled
//! out on the model and checked against (7), the stability constraint and (for
//! `recomputed`) the decrease before it is accepted. `StepReport::solver_iterations` is 0
//! when no solver ran.
//!
//! Inside `W` (Algorithm 2) the local law is applied → `local`. Its plan is rolled out for
//! the report; when [`MpcProblem::local_plans_certified`] holds (linear model, ellipsoid
//! `W` strictly invariant under `A - BK`, checked once at construction), the rollout runs on
//! the closed loop `x+ = (A - BK) x` and the per-stage membership and cost tests are
//! skipped (`phi = 0` by invariance; the box and terminal checks still run, and a stage
//! that reaches the input box falls back to the saturated rollout and the full check).
//! Every candidate outside `W`, whatever produced it, is rolled out on the model and
//! checked before it is accepted; with [`SuboptimalOptions::early_stop`] that includes the
//! early-stopped clarabel iterates.
//!
//! For `x_N = 0` with a linear model, plans are projected onto `x_N = 0` exactly
//! (minimum-norm correction `du = -Γ'(ΓΓ')^{-1} x_N`, `Γ = [A^{N-1}B .. B]`) before the
//! check, so rounding in `x_N` does not grow through the shifts of an unstable `A`. For the
//! warm start this is done only when `||x_N||_inf <= 1e-9` (rounding), never to absorb a
//! disturbance.

use std::time::Instant;

use feasible_vocab::{Fallback, StepMode};
use nalgebra::DMatrix;

use super::plan::{MpcProblem, PlanEval};
use super::riccati::{RICCATI_FAST_TOLERANCE, RICCATI_TOLERANCE, RiccatiPlanner};
use super::sqp::SqpPlanner;
use super::{Controller, StepReport, check_state};
use crate::constraint::{Terminal, TerminalSet};
use crate::cost::quad_form;
use crate::error::MpcError;
use crate::model::{LinearModel, PredictionModel};
use crate::qp::{Accuracy, ConicMpc, ConicSpec, Objective};
use feasible_ocp::Status;

/// Register block of the local law's `u = -K x` in the closed-loop rollout.
const LOCAL_LANES: usize = 8;

/// Largest `||x_N||_inf` of a shifted plan that is treated as rounding and projected away.
const WARM_POLISH_LIMIT: f64 = 1e-9;

mod options;
mod search;

use options::validate_opts;
pub use options::{
    EARLY_REPAIR_LEVEL, EARLY_REPAIR_MAX_LEVEL, EARLY_TOL_DECREASE, EARLY_TOL_FLOOR,
    EARLY_TOL_RESTART, RecomputeSolver, SuboptimalOptions,
};
use search::meets;

enum Planner {
    Conic {
        decrease: Box<ConicMpc>,
        restart: Box<ConicMpc>,
        /// Reduced-accuracy versions of `decrease` and `restart`, tried first.
        fast: Option<(Box<ConicMpc>, Box<ConicMpc>)>,
        improve: Option<Box<ConicMpc>>,
        /// The Riccati solver, tried before every clarabel solve
        /// ([`RecomputeSolver::Riccati`]).
        riccati: Option<Box<RiccatiPlanner>>,
    },
    Sqp(Box<SqpPlanner>),
}

/// Suboptimal MPC: Algorithm 1 (`Terminal::Origin`) or Algorithm 2 (`Terminal::Set`).
pub struct SuboptimalMpc<M> {
    problem: MpcProblem<M>,
    opts: SuboptimalOptions,
    planner: Planner,
    /// `Γ'(ΓΓ')^{-1}` for the `x_N = 0` projection (linear classical only).
    polish: Option<DMatrix<f64>>,
    /// `Γ'(ΓΓ')^{-1}` for moving the `x_N` of an early plan or a solver-free candidate into
    /// the ellipsoid `W` (linear dual-mode, with the early stop or the candidates).
    terminal_fix: Option<DMatrix<f64>>,
    has_prev: bool,
    k: usize,
    prev_phi: f64,
    prev_l: f64,
    guess: Vec<f64>,
    guess_states: Vec<f64>,
    work: Vec<f64>,
    work_states: Vec<f64>,
    ubuf: Vec<f64>,
    dx: Vec<f64>,
    /// A feasible plan seen this step that missed the decrease (restart candidate).
    spare: Vec<f64>,
    spare_states: Vec<f64>,
    report: StepReport,
    /// [`MpcProblem::local_plans_certified`], computed once: local steps skip the check.
    local_certified: bool,
    /// With `local_certified`: the closed loop `x+ = (A - BK) x` as a model (its one input
    /// column is zero), for the local-law rollout without the separate `Bu` product.
    local_cl: Option<LinearModel>,
    /// With `local_cl`: `-K` column-major, each column zero-padded to `LOCAL_LANES` rows
    /// (register-blocked `u = -K x`, bit-identical to [`Terminal::local_law`]).
    neg_k_padded: Vec<f64>,
    /// Early-stopped solves whose plan was checked, and those that passed.
    early_tried: u64,
    early_passed: u64,
    /// Current early-stop tolerances `[decrease, restart]`: start at the constants, and
    /// each early plan that fails the check divides its problem's tolerance by 10.
    early_tol: [f64; 2],
    /// End of the current step's recompute budget ([`SuboptimalOptions::budget`]).
    deadline: Option<Instant>,
}

impl<M> std::fmt::Debug for SuboptimalMpc<M> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SuboptimalMpc")
            .field("k", &self.k)
            .field("opts", &self.opts)
            .finish()
    }
}

/// `Γ'(ΓΓ')^{-1}` with `Γ = [A^{N-1}B, .., AB, B]` (stage-major columns).
fn origin_projection(model: &LinearModel, horizon: usize) -> Option<DMatrix<f64>> {
    let (n, m) = (model.nx(), model.nu());
    let mut gamma = DMatrix::zeros(n, horizon * m);
    let mut power = model.b().clone();
    for j in (0..horizon).rev() {
        gamma.view_mut((0, j * m), (n, m)).copy_from(&power);
        power = model.a() * power;
    }
    let gg = &gamma * gamma.transpose();
    let inv = gg.try_inverse()?;
    Some(gamma.transpose() * inv)
}

impl SuboptimalMpc<LinearModel> {
    /// Algorithm 1/2 for a linear model: the recompute is one conic problem (clarabel).
    pub fn new_linear(
        problem: MpcProblem<LinearModel>,
        opts: SuboptimalOptions,
    ) -> Result<Self, MpcError> {
        problem.validate()?;
        validate_opts(&opts)?;
        let spec = |objective, decrease| ConicSpec {
            objective,
            decrease,
            stay_in_set_from: None,
            max_iter: opts.max_solver_iterations,
            accuracy: Accuracy::Exact,
        };
        let (model, cost, bounds, term, nh) = (
            &problem.model,
            &problem.cost,
            &problem.bounds,
            &problem.terminal,
            problem.horizon,
        );
        let decrease = ConicMpc::new(
            model,
            cost,
            bounds,
            term,
            nh,
            spec(Objective::Proximity, true),
        )?;
        let restart = ConicMpc::new(
            model,
            cost,
            bounds,
            term,
            nh,
            spec(Objective::Proximity, false),
        )?;
        let fast = if opts.fast_solve {
            let f = |decrease| ConicSpec {
                accuracy: Accuracy::Fast,
                ..spec(Objective::Proximity, decrease)
            };
            let mut d = Box::new(ConicMpc::new(model, cost, bounds, term, nh, f(true))?);
            let mut r = Box::new(ConicMpc::new(model, cost, bounds, term, nh, f(false))?);
            if opts.early_stop {
                // Install the termination callbacks now (their one allocation at set-up),
                // off until a step turns them on.
                for (s, tol) in [(&mut d, EARLY_TOL_DECREASE), (&mut r, EARLY_TOL_RESTART)] {
                    s.set_early_stop(Some(tol));
                    s.set_early_stop(None);
                }
            }
            Some((d, r))
        } else {
            None
        };
        let improve = if opts.improve_iterations > 0 {
            let s = ConicSpec {
                max_iter: opts.improve_iterations,
                ..spec(Objective::Cost { cost_stages: nh }, true)
            };
            Some(Box::new(ConicMpc::new(model, cost, bounds, term, nh, s)?))
        } else {
            None
        };
        let polish = match problem.terminal {
            Terminal::Origin => origin_projection(&problem.model, nh),
            Terminal::Set { .. } => None,
        };
        let riccati = match opts.solver {
            RecomputeSolver::Riccati => {
                let tol = if opts.fast_solve {
                    RICCATI_FAST_TOLERANCE
                } else {
                    RICCATI_TOLERANCE
                };
                RiccatiPlanner::new(&problem, tol, opts.max_solver_iterations)?.map(Box::new)
            }
            RecomputeSolver::Clarabel => None,
        };
        let planner = Planner::Conic {
            decrease: Box::new(decrease),
            restart: Box::new(restart),
            fast,
            improve,
            riccati,
        };
        // The minimum-norm terminal correction: early plans (with the early stop) and the
        // solver-free candidates (with candidates) whose x_N ends outside the ellipsoid.
        let terminal_fix = match problem.terminal.set() {
            Some(TerminalSet::Ellipsoid { .. })
                if (opts.fast_solve && opts.early_stop) || opts.candidates =>
            {
                origin_projection(&problem.model, nh)
            }
            _ => None,
        };
        let mut c = Self::assemble(problem, opts, planner, polish);
        c.terminal_fix = terminal_fix;
        Ok(c)
    }
}

impl<M: PredictionModel> SuboptimalMpc<M> {
    /// Algorithm 1/2 for any model: the recompute is the SQP search (candidates are checked
    /// on the model before acceptance).
    pub fn new_nonlinear(
        problem: MpcProblem<M>,
        opts: SuboptimalOptions,
    ) -> Result<Self, MpcError> {
        problem.validate()?;
        validate_opts(&opts)?;
        let planner = Planner::Sqp(Box::new(SqpPlanner::new(
            problem.nx(),
            problem.nu(),
            problem.horizon,
            opts.sqp.clone(),
        )));
        Ok(Self::assemble(problem, opts, planner, None))
    }

    fn assemble(
        problem: MpcProblem<M>,
        opts: SuboptimalOptions,
        planner: Planner,
        polish: Option<DMatrix<f64>>,
    ) -> Self {
        let (n, m, nh) = (problem.nx(), problem.nu(), problem.horizon);
        let local_certified = problem.local_plans_certified();
        let local_cl = match (&problem.terminal, problem.model.as_linear()) {
            (Terminal::Set { k, .. }, Some(lin)) if local_certified => {
                LinearModel::new(lin.a() - lin.b() * k, DMatrix::zeros(n, 1)).ok()
            }
            _ => None,
        };
        let neg_k_padded = match &problem.terminal {
            Terminal::Set { k, .. } if local_cl.is_some() => {
                let ld = m.div_ceil(LOCAL_LANES) * LOCAL_LANES;
                let mut out = vec![0.0; ld * n];
                for c in 0..n.min(k.ncols()) {
                    for r in 0..m.min(k.nrows()) {
                        out[c * ld + r] = -k[(r, c)];
                    }
                }
                out
            }
            _ => Vec::new(),
        };
        Self {
            local_certified,
            local_cl,
            neg_k_padded,
            problem,
            opts,
            planner,
            polish,
            terminal_fix: None,
            has_prev: false,
            k: 0,
            prev_phi: f64::NAN,
            prev_l: f64::NAN,
            guess: vec![0.0; nh * m],
            guess_states: vec![0.0; (nh + 1) * n],
            work: vec![0.0; nh * m],
            work_states: vec![0.0; (nh + 1) * n],
            ubuf: vec![0.0; m],
            dx: vec![0.0; n],
            spare: vec![0.0; nh * m],
            spare_states: vec![0.0; (nh + 1) * n],
            report: StepReport::new(n, m, nh),
            early_tried: 0,
            early_passed: 0,
            early_tol: [EARLY_TOL_DECREASE, EARLY_TOL_RESTART],
            deadline: None,
        }
    }

    /// Whether local steps (state in `W`) skip the check of the local-law plan because
    /// [`MpcProblem::local_plans_certified`] holds (computed once at construction).
    pub fn local_check_skipped(&self) -> bool {
        self.local_certified
    }

    /// `(checked, passed)`: how many early-stopped solves ([`SuboptimalOptions::early_stop`])
    /// returned a plan that was checked on the model, and how many of those passed (the
    /// others fell back to the full fast solve). Counted since construction.
    pub fn early_stop_counts(&self) -> (u64, u64) {
        (self.early_tried, self.early_passed)
    }

    /// The problem this controller solves.
    pub fn problem(&self) -> &MpcProblem<M> {
        &self.problem
    }

    /// Candidate C1 into `work`: the shifted plan with the local law acting on the
    /// deviation from the previous prediction, `u_j = v_{j+1|k-1} - K (x_j - x_{j+1|k-1})`
    /// (the last stage becomes `h_L(x_{N-1})`), saturated into `U`, rolled out on the model.
    fn corrected_shift(&mut self, x: &[f64]) {
        let (n, m, nh) = (self.problem.nx(), self.problem.nu(), self.problem.horizon);
        self.work_states[..n].copy_from_slice(x);
        for j in 0..nh {
            let (done, rest) = self.work_states.split_at_mut((j + 1) * n);
            let xj = &done[j * n..];
            let predicted = &self.report.predicted[(j + 1) * n..(j + 2) * n];
            for ((d, a), p) in self.dx.iter_mut().zip(xj).zip(predicted) {
                *d = a - p;
            }
            self.problem.terminal.local_law(&self.dx, &mut self.ubuf);
            let uj = &mut self.work[j * m..(j + 1) * m];
            for ((u, g), c) in uj.iter_mut().zip(&self.guess[j * m..]).zip(&self.ubuf) {
                *u = g + c;
            }
            self.problem.bounds.saturate_u(uj);
            self.problem.model.step(xj, uj, &mut rest[..n]);
        }
    }

    /// The local-law rollout from `x` on the closed loop `x+ = (A - BK) x` into `work` /
    /// `work_states`; `false` (and nothing usable written) if there is no closed-loop model
    /// or some stage's input `-K x_j` reaches the input box (the saturation would act, and
    /// the closed loop is then not linear: the caller uses the saturated rollout instead).
    /// Equal to [`MpcProblem::local_law_plan`] up to rounding (`(A - BK) x` against
    /// `A x + B (-K x)`).
    fn local_closed_loop_plan(&mut self, x: &[f64]) -> bool {
        let Some(cl) = &self.local_cl else {
            return false;
        };
        let (n, m, nh) = (self.problem.nx(), self.problem.nu(), self.problem.horizon);
        let ld = m.div_ceil(LOCAL_LANES) * LOCAL_LANES;
        if self.neg_k_padded.len() != ld * n {
            return false;
        }
        self.work_states[..n].copy_from_slice(x);
        let zero = [0.0];
        for j in 0..nh {
            let (done, rest) = self.work_states.split_at_mut((j + 1) * n);
            let xj = &done[j * n..];
            let uj = &mut self.work[j * m..(j + 1) * m];
            // u_j = 0 + (-K_0) x_0 + (-K_1) x_1 + ..: the order of `local_law` (a + (-b) is
            // a - b exactly), in LOCAL_LANES registers per block of rows.
            for (blk, out) in uj.chunks_mut(LOCAL_LANES).enumerate() {
                let off = blk * LOCAL_LANES;
                let mut acc = [0.0_f64; LOCAL_LANES];
                for (col, v) in self.neg_k_padded.chunks_exact(ld).zip(xj) {
                    if let Some(c) = col
                        .get(off..off + LOCAL_LANES)
                        .and_then(|c| <&[f64; LOCAL_LANES]>::try_from(c).ok())
                    {
                        for (a, kv) in acc.iter_mut().zip(c) {
                            *a += kv * v;
                        }
                    }
                }
                out.copy_from_slice(&acc[..out.len()]);
            }
            if self.problem.bounds.saturates(uj) {
                return false;
            }
            cl.step(xj, &zero, &mut rest[..n]);
        }
        true
    }

    fn keep_spare(&mut self) {
        self.spare.copy_from_slice(&self.work);
        self.spare_states.copy_from_slice(&self.work_states);
    }

    fn finish(&mut self, x: &[f64], k: usize, mode: StepMode, eval: PlanEval, bound: Option<f64>) {
        let (n, m) = (self.problem.nx(), self.problem.nu());
        let r = &mut self.report;
        r.k = k;
        r.mode = mode;
        // The report's buffers become the previous plan and prediction (read by the next
        // step's shift and candidate C1); `work` takes the old ones as scratch. A swap, not a
        // copy: the local step is memory-bound when the caches are cold.
        std::mem::swap(&mut r.plan, &mut self.work);
        std::mem::swap(&mut r.predicted, &mut self.work_states);
        r.control.copy_from_slice(&r.plan[..m]);
        r.phi = eval.phi;
        r.terminal_level = eval.terminal_level;
        r.violation = eval.violation;
        let certificate = bound.is_some_and(|b| eval.phi <= b + 1e-9 * (1.0 + b.abs()));
        r.set_decrease(
            eval.phi,
            self.has_prev
                .then_some((self.prev_phi, self.opts.mu * self.prev_l)),
            certificate,
        );
        self.has_prev = mode != StepMode::Failed;
        self.prev_phi = eval.phi;
        self.prev_l = self.problem.stage_cost(&x[..n], &self.report.plan[..m]);
    }
}

impl<M: PredictionModel> SuboptimalMpc<M> {
    /// The initial guess into `guess`: the shifted plan closed by `h_L(x_{N|k-1})`, or at
    /// the first step (or after a reset) the local-law rollout from `x`.
    fn initial_guess(&mut self, x: &[f64]) {
        let (n, m, nh) = (self.problem.nx(), self.problem.nu(), self.problem.horizon);
        if self.has_prev {
            self.guess[..(nh - 1) * m].copy_from_slice(&self.report.plan[m..]);
            self.ubuf.iter_mut().for_each(|v| *v = 0.0);
            self.problem
                .terminal
                .local_law(&self.report.predicted[nh * n..(nh + 1) * n], &mut self.ubuf);
            self.guess[(nh - 1) * m..].copy_from_slice(&self.ubuf);
        } else {
            self.problem
                .local_law_plan(x, &mut self.guess, &mut self.guess_states);
        }
    }

    /// The plan applied when no feasible plan was found ([`SuboptimalOptions::fallback`]),
    /// into `work`, evaluated (it fails the check: the step reports `Failed`).
    fn fallback_plan(&mut self, x: &[f64]) -> PlanEval {
        let (m, nh) = (self.problem.nu(), self.problem.horizon);
        match self.opts.fallback {
            Fallback::SaturatedGuess => {
                self.work.copy_from_slice(&self.guess);
                for j in 0..nh {
                    self.problem
                        .bounds
                        .saturate_u(&mut self.work[j * m..(j + 1) * m]);
                }
            }
            Fallback::SaturatedLocalLaw => {
                self.problem
                    .local_law_plan(x, &mut self.work, &mut self.work_states)
            }
        }
        self.problem.evaluate(x, &self.work, &mut self.work_states)
    }

    /// The optional improvement of an accepted plan in `work` under an iteration budget
    /// (`SuboptimalOptions::improve_iterations`): kept only if it passes the check with
    /// the same bound and lowers `phi`, so a failing plan is never accepted. Returns the
    /// solver's iterations and time.
    fn improve(
        &mut self,
        x: &[f64],
        bound: Option<f64>,
        tol: f64,
        eval: &mut PlanEval,
    ) -> (u32, f64) {
        let Planner::Conic {
            improve: Some(imp), ..
        } = &mut self.planner
        else {
            return (0, 0.0);
        };
        self.guess.copy_from_slice(&self.work);
        self.guess_states.copy_from_slice(&self.work_states);
        let o = imp.solve(x, &self.guess, bound, &mut self.work);
        let better = o.solved
            && self
                .accept_work(x, bound, tol, f64::INFINITY)
                .filter(|e| e.phi < eval.phi)
                .map(|e| *eval = e)
                .is_some();
        if better {
            self.report.improved = true;
        } else {
            self.work.copy_from_slice(&self.guess);
            self.work_states.copy_from_slice(&self.guess_states);
        }
        (o.iterations, o.solve_time_s)
    }
}

impl<M: PredictionModel> Controller for SuboptimalMpc<M> {
    fn step(&mut self, x: &[f64]) -> Result<&StepReport, MpcError> {
        let n = self.problem.nx();
        check_state(x, n)?;
        let k = self.k;
        self.k += 1;
        self.report.improved = false;
        self.report.solver_iterations = 0;
        self.report.solver_time_s = 0.0;
        self.report.over_budget = false;
        self.report.fallback_solve = false;
        self.deadline = self.opts.budget.map(|b| Instant::now() + b);
        // Algorithm 2, inside W: the local law.
        if self.problem.terminal.set().is_some_and(|w| w.contains(x)) {
            // The plan is still rolled out for the report (plan, predicted states); its
            // per-stage membership and cost tests are skipped when the theory makes them
            // pass (`local_plans_certified`), and it is then rolled out on the closed loop.
            let eval = if self.local_closed_loop_plan(x) {
                self.problem
                    .certified_local_eval(&self.work, &self.work_states)
            } else {
                self.problem
                    .local_law_plan(x, &mut self.work, &mut self.work_states);
                self.problem.check_rolled(&self.work, &self.work_states)
            };
            let bound = self
                .has_prev
                .then_some(self.prev_phi - self.opts.mu * self.prev_l);
            self.finish(x, k, StepMode::Local, eval, bound);
            return Ok(&self.report);
        }
        let bound = self
            .has_prev
            .then_some(self.prev_phi - self.opts.mu * self.prev_l);
        let tol = 1e-9 * (1.0 + self.prev_phi.abs());
        self.initial_guess(x);
        let mut iters = 0u32;
        let mut time = 0.0;
        let mut outcome: Option<(StepMode, PlanEval)> = None;
        // A feasible plan that missed the decrease, kept for the restart (`spare`).
        let mut spare: Option<PlanEval> = None;
        let candidates = self.opts.candidates;
        if self.has_prev {
            self.work.copy_from_slice(&self.guess);
            let e = self.check_work(x, WARM_POLISH_LIMIT);
            if meets(&e, bound, tol) {
                outcome = Some((StepMode::WarmStart, e));
            } else if candidates && e.feasible {
                // The guess is feasible: it is its own closest feasible plan, i.e. exactly
                // what the proximity restart would return.
                self.keep_spare();
                spare = Some(e);
            }
        }
        // phi(x, pi) >= theta(x) L(x, u_0) >= x'Qx (x is outside W here): a bound below
        // that cannot be met by any plan, so the decrease search is skipped.
        let reachable = outcome.is_none()
            && bound.is_some_and(|b| b + tol >= quad_form(self.problem.cost.q(), x));
        let has_law = self.problem.terminal.set().is_some();
        if candidates && has_law && outcome.is_none() {
            outcome = self
                .candidate_search(x, bound, tol, reachable, &mut spare)
                .map(|e| (StepMode::Recomputed, e));
        }
        if outcome.is_none() && reachable {
            let (found, it, t) = self.search_checked(x, bound, tol);
            iters += it;
            time += t;
            outcome = found.map(|e| (StepMode::Recomputed, e));
        }
        if outcome.is_none()
            && let Some(e) = spare
        {
            self.work.copy_from_slice(&self.spare);
            self.work_states.copy_from_slice(&self.spare_states);
            outcome = Some((StepMode::Restarted, e));
        }
        if outcome.is_none() {
            // No plan at all (no feasible shifted plan, no candidate, no decrease): the
            // restart is the only way to a feasible plan, and without one the step applies
            // the declared fallback, from which the next step starts with no plan either.
            // So the budget caps the search for a decrease, not this search: it runs to
            // its end, and a step that ends past its budget is counted as over budget.
            let deadline = self.deadline.take();
            let (found, it, t) = self.search_checked(x, None, tol);
            self.deadline = deadline;
            if deadline.is_some_and(|d| Instant::now() >= d) {
                self.report.over_budget = true;
            }
            iters += it;
            time += t;
            outcome = found.map(|e| (StepMode::Restarted, e));
        }
        let (mode, mut eval) = match outcome {
            Some(o) => o,
            None => (StepMode::Failed, self.fallback_plan(x)),
        };
        if mode != StepMode::Failed && !self.report.over_budget {
            let b = if mode == StepMode::Restarted {
                None
            } else {
                bound
            };
            let (it, t) = self.improve(x, b, tol, &mut eval);
            iters += it;
            time += t;
        }
        self.report.solver_iterations = iters;
        self.report.solver_time_s = time;
        self.finish(x, k, mode, eval, bound);
        Ok(&self.report)
    }

    /// Also restores the early-stop tolerances to their constants (what the controller
    /// adapted after failed early plans), so that a reset controller decides as a new one;
    /// the counts of [`SuboptimalMpc::early_stop_counts`] are kept.
    fn reset(&mut self) {
        self.has_prev = false;
        self.k = 0;
        self.early_tol = [EARLY_TOL_DECREASE, EARLY_TOL_RESTART];
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::robot_problem::{RobotProblem, robot_cases};

    #[test]
    fn terminal_repair_puts_x_n_on_the_repair_level() {
        // For a linear model the rollout is affine in the plan: x_N(pi + du) = x_N(pi) +
        // Γ du, and du = -Γ'(ΓΓ')^{-1} (1 - s) x_N gives x_N' = s x_N exactly, so the
        // repaired level is s^2 level = EARLY_REPAIR_LEVEL (up to rounding).
        let case = robot_cases()
            .into_iter()
            .find(|c| c.name == "arm7")
            .unwrap();
        let path = format!("{}/../../robots/{}", env!("CARGO_MANIFEST_DIR"), case.urdf);
        let robot = feasible_model::Robot::from_urdf_file(&path).unwrap();
        let rp = RobotProblem::new(&case, &robot).unwrap();
        let p = rp.dual_mode(10);
        let opts = SuboptimalOptions {
            fast_solve: true,
            early_stop: true,
            ..SuboptimalOptions::default()
        };
        let mut c = SuboptimalMpc::new_linear(p.clone(), opts).unwrap();
        let (n, m) = (p.nx(), p.nu());
        // Zero inputs from a velocity state scaled so that x_N has level 2 (the level is
        // quadratic in the state).
        let mut x = vec![0.0; n];
        x[n - 1] = 1.0;
        let mut states = vec![0.0; 11 * n];
        let zero = vec![0.0; 10 * m];
        let level1 = p.evaluate(&x, &zero, &mut states).terminal_level;
        x[n - 1] = (2.0 / level1).sqrt();
        c.work.copy_from_slice(&zero);
        let e = p.evaluate(&x, &c.work, &mut c.work_states);
        assert!((e.terminal_level - 2.0).abs() < 1e-9, "{e:?}");
        let _ = c.repair_terminal(&x, None, 1e-9);
        let repaired = p.evaluate(&x, &c.work.clone(), &mut states);
        assert!(
            (repaired.terminal_level - EARLY_REPAIR_LEVEL).abs() < 1e-8,
            "{repaired:?}"
        );
    }
}
