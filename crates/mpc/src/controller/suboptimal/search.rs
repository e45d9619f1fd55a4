//! The plan search of a suboptimal step: the Riccati solve with its clarabel fallback, the
//! conic solves from the early stop to full accuracy, and the check every plan passes
//! before it is accepted (feasibility, the terminal set with its repair, the decrease).

use super::*;

/// Which conic solve [`SuboptimalMpc::search_checked`] runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Stage {
    /// The fast solve stopped at the first primal-feasible iterate.
    Early,
    /// The fast solve to its (reduced) tolerances.
    Fast,
    /// The full-accuracy solve.
    Exact,
}

/// The plan passes (7), the stability constraint and, when there is a bound, the decrease.
pub(super) fn meets(e: &PlanEval, bound: Option<f64>, tol: f64) -> bool {
    e.feasible && bound.is_none_or(|b| e.phi <= b + tol)
}

/// [`SuboptimalMpc::polish`] on borrowed parts (usable while the planner is borrowed).
pub(super) fn polish_plan<M: PredictionModel>(
    g: Option<&DMatrix<f64>>,
    problem: &MpcProblem<M>,
    x0: &[f64],
    plan: &mut [f64],
    states: &mut [f64],
    limit: f64,
) {
    let Some(g) = g else { return };
    let (n, nh) = (problem.nx(), problem.horizon);
    if !crate::model::rollout(&problem.model, x0, plan, states) {
        return;
    }
    let x_n = &states[nh * n..(nh + 1) * n];
    if x_n.iter().any(|v| v.abs() > limit) {
        return;
    }
    let rows = g.nrows();
    let gs = g.as_slice();
    for (r, v) in plan.iter_mut().enumerate().take(rows) {
        let mut s = 0.0;
        for (c, xc) in x_n.iter().enumerate() {
            s += gs[r + c * rows] * xc;
        }
        *v -= s;
    }
}

/// What the Riccati solve of one recompute came to.
pub(super) enum RiccatiVerdict {
    /// A plan in `work` that passed the check.
    Accepted(PlanEval),
    /// The bound is out of reach before any solve (below `x_0'Qx_0` once tightened).
    Unreachable,
    /// The solver declared the problem infeasible. clarabel is still asked: on a decrease
    /// bound at the edge of feasibility (arm7 `mass-error`, `random-noise`) the solver's
    /// diverging-duals test fired where clarabel found plans that passed the check.
    Infeasible,
    /// No plan that passes the check: clarabel is asked (the fallback).
    Failed,
}

impl<M: PredictionModel> SuboptimalMpc<M> {
    /// Project `plan` so that `x_N = 0` exactly (linear classical only; allocation-free),
    /// if `||x_N||_inf <= limit` (the warm start uses a rounding-level limit so that a
    /// disturbance is never silently absorbed into a "warm start").
    pub(super) fn polish(&self, x0: &[f64], plan: &mut [f64], states: &mut [f64], limit: f64) {
        polish_plan(self.polish.as_ref(), &self.problem, x0, plan, states, limit);
    }

    /// The Riccati solve of the recompute into `work`, each iterate offered to the plan
    /// check when [`SuboptimalOptions::early_stop`] is on. Returns the verdict, the Newton
    /// steps, the time, and whether the budget ran out.
    pub(super) fn riccati_search(
        &mut self,
        x: &[f64],
        bound: Option<f64>,
        tol: f64,
    ) -> (RiccatiVerdict, u32, f64, bool) {
        let early = self.opts.early_stop;
        let budget = self
            .deadline
            .map(|d| d.saturating_duration_since(Instant::now()));
        let Self {
            planner,
            problem,
            polish,
            work,
            work_states,
            guess,
            ..
        } = self;
        let Planner::Conic {
            riccati: Some(rp), ..
        } = planner
        else {
            return (RiccatiVerdict::Failed, 0, 0.0, false);
        };
        let mut accepted: Option<PlanEval> = None;
        let out = rp.solve(x, guess, bound, budget, |u| {
            if !early || u.len() != work.len() {
                return false;
            }
            work.copy_from_slice(u);
            polish_plan(
                polish.as_ref(),
                problem,
                x,
                work,
                work_states,
                f64::INFINITY,
            );
            let e = problem.evaluate(x, work, work_states);
            let ok = meets(&e, bound, tol);
            if ok {
                accepted = Some(e);
            }
            ok
        });
        let out_of_time = out.status == Some(Status::OverBudget);
        let verdict = match (out.status, accepted) {
            (Some(Status::Accepted), Some(e)) => RiccatiVerdict::Accepted(e),
            (None, _) if out.unreachable => RiccatiVerdict::Unreachable,
            (None, _) => RiccatiVerdict::Failed,
            (Some(Status::Infeasible), _) => RiccatiVerdict::Infeasible,
            (Some(_), _) => {
                let u = rp.inputs(bound.is_some());
                if u.len() == self.work.len() {
                    self.work.copy_from_slice(u);
                    match self.accept_work(x, bound, tol, f64::INFINITY) {
                        Some(e) => RiccatiVerdict::Accepted(e),
                        None => RiccatiVerdict::Failed,
                    }
                } else {
                    RiccatiVerdict::Failed
                }
            }
        };
        (verdict, out.iterations, out.time_s, out_of_time)
    }

    /// Run the configured planner from `guess` into `work`; returns (found, early, iters,
    /// time). `stage`: which conic solve (the fast ones fall back to the exact solver if
    /// there is none).
    pub(super) fn plan_search(
        &mut self,
        x: &[f64],
        bound: Option<f64>,
        stage: Stage,
    ) -> (bool, bool, u32, f64) {
        let fast = stage != Stage::Exact;
        match &mut self.planner {
            Planner::Conic {
                decrease,
                restart,
                fast: fast_solvers,
                ..
            } => {
                let solver = match (fast_solvers, bound.is_some()) {
                    (Some((d, _)), true) if fast => d,
                    (Some((_, r)), false) if fast => r,
                    (_, true) => decrease,
                    (_, false) => restart,
                };
                if fast {
                    let tol = self.early_tol[usize::from(bound.is_none())];
                    solver.set_early_stop((stage == Stage::Early).then_some(tol));
                }
                let o = solver.solve(x, &self.guess, bound, &mut self.work);
                (o.solved, o.early, o.iterations, o.solve_time_s)
            }
            Planner::Sqp(sqp) => {
                let o = sqp.find(&self.problem, x, &self.guess, bound, &mut self.work);
                (o.0, false, o.1, 0.0)
            }
        }
    }

    /// Search a plan meeting `bound` (or any feasible plan without one) and check it on the
    /// model: the fast conic solve first (if configured), then the full-accuracy one if the
    /// fast plan was not found or failed the check. Returns (accepted plan, iters, time).
    pub(super) fn search_checked(
        &mut self,
        x: &[f64],
        bound: Option<f64>,
        tol: f64,
    ) -> (Option<PlanEval>, u32, f64) {
        let has_fast = matches!(self.planner, Planner::Conic { fast: Some(_), .. });
        let early_on = has_fast && self.opts.early_stop;
        let (mut iters, mut time) = (0, 0.0);
        if matches!(
            self.planner,
            Planner::Conic {
                riccati: Some(_),
                ..
            }
        ) {
            let (verdict, it, t, out_of_time) = self.riccati_search(x, bound, tol);
            iters += it;
            time += t;
            let past = self.deadline.is_some_and(|d| Instant::now() >= d);
            if out_of_time || past {
                self.report.over_budget = true;
            }
            match verdict {
                RiccatiVerdict::Accepted(e) => return (Some(e), iters, time),
                RiccatiVerdict::Unreachable => return (None, iters, time),
                _ if out_of_time || past => return (None, iters, time),
                RiccatiVerdict::Infeasible | RiccatiVerdict::Failed => {
                    self.report.fallback_solve = true
                }
            }
        }
        // An early-stop solve that ran to clarabel's own termination (converged, infeasible
        // or failed) is exactly the fast solve: that is then not run again.
        let mut skip_fast = !has_fast;
        for stage in [Stage::Early, Stage::Fast, Stage::Exact] {
            if (stage == Stage::Fast && skip_fast) || (stage == Stage::Early && !early_on) {
                continue;
            }
            let (found, early, it, t) = self.plan_search(x, bound, stage);
            iters += it;
            time += t;
            let mut accepted = if found {
                self.accept_work(x, bound, tol, f64::INFINITY)
            } else {
                None
            };
            if accepted.is_none() && early && found {
                accepted = self.repair_terminal(x, bound, tol);
            }
            if early && found {
                self.early_tried += 1;
                self.early_passed += u64::from(accepted.is_some());
                if accepted.is_none() {
                    // Stop later next time on this problem (never below EARLY_TOL_FLOOR:
                    // the fast solve's own feasibility tolerance is 1e-5).
                    let t = &mut self.early_tol[usize::from(bound.is_none())];
                    *t = (*t * 0.1).max(EARLY_TOL_FLOOR);
                }
            }
            if self.deadline.is_some_and(|d| Instant::now() >= d) {
                self.report.over_budget = true;
            }
            if let Some(e) = accepted {
                return (Some(e), iters, time);
            }
            if self.report.over_budget {
                break;
            }
            if stage == Stage::Early && !early {
                skip_fast = true;
            }
        }
        (None, iters, time)
    }

    /// Polish (classical, linear) and check the plan in `work` on the model.
    pub(super) fn check_work(&mut self, x: &[f64], polish_limit: f64) -> PlanEval {
        let mut work = std::mem::take(&mut self.work);
        let mut ws = std::mem::take(&mut self.work_states);
        self.polish(x, &mut work, &mut ws, polish_limit);
        let e = self.problem.evaluate(x, &work, &mut ws);
        self.work = work;
        self.work_states = ws;
        e
    }

    /// An early plan in `work` (rolled out in `work_states`) whose `x_N` ended just outside
    /// the ellipsoid `W` (level in `(1, EARLY_REPAIR_MAX_LEVEL)`): move `x_N` onto the level
    /// [`EARLY_REPAIR_LEVEL`] along its ray with the minimum-norm input correction
    /// `du = -Γ'(ΓΓ')^{-1} (1 - s) x_N`, `s = sqrt(level* / level)` (the model is linear, so
    /// the new rollout's `x_N` is exactly `s x_N`), and check the result like any plan.
    pub(super) fn repair_terminal(
        &mut self,
        x: &[f64],
        bound: Option<f64>,
        tol: f64,
    ) -> Option<PlanEval> {
        self.repair_terminal_below(x, EARLY_REPAIR_MAX_LEVEL)
            .filter(|e| meets(e, bound, tol))
    }

    /// The terminal correction of [`Self::repair_terminal`] for a plan in `work` (rolled
    /// out in `work_states`) whose `x_N` has a level in `(1, max_level)`; returns the check
    /// of the corrected plan (`None`: no correction applies, `work` is unchanged).
    pub(super) fn repair_terminal_below(&mut self, x: &[f64], max_level: f64) -> Option<PlanEval> {
        let g = self.terminal_fix.as_ref()?;
        let (n, nh) = (self.problem.nx(), self.problem.horizon);
        let x_n = self.work_states.get(nh * n..(nh + 1) * n)?;
        let level = self.problem.terminal.level(x_n);
        if !(level > 1.0 && level < max_level) {
            return None;
        }
        let shrink = 1.0 - (EARLY_REPAIR_LEVEL / level).sqrt();
        for (c, xc) in x_n.iter().enumerate() {
            self.dx[c] = shrink * xc;
        }
        let rows = g.nrows();
        let gs = g.as_slice();
        for (r, v) in self.work.iter_mut().enumerate().take(rows) {
            let mut s = 0.0;
            for (c, d) in self.dx.iter().enumerate() {
                s += gs[r + c * rows] * d;
            }
            *v -= s;
        }
        Some(self.check_work(x, f64::INFINITY))
    }

    pub(super) fn accept_work(
        &mut self,
        x: &[f64],
        bound: Option<f64>,
        tol: f64,
        polish_limit: f64,
    ) -> Option<PlanEval> {
        let e = self.check_work(x, polish_limit);
        meets(&e, bound, tol).then_some(e)
    }

    /// The solver-free candidates into `work`: C1, the corrected shift (needs the previous
    /// prediction), then C2, the local-law rollout from `x`, each with the terminal repair
    /// when its `x_N` ends outside `W`. Returns the first that meets the decrease (only
    /// when the bound is `reachable`); the first feasible one is kept as the `spare` for
    /// the restart.
    pub(super) fn candidate_search(
        &mut self,
        x: &[f64],
        bound: Option<f64>,
        tol: f64,
        reachable: bool,
        spare: &mut Option<PlanEval>,
    ) -> Option<PlanEval> {
        for c in 0..2 {
            if c == 0 && !self.has_prev {
                continue;
            }
            if c == 0 {
                self.corrected_shift(x);
            } else {
                let (work, ws) = (&mut self.work, &mut self.work_states);
                self.problem.local_law_plan(x, work, ws);
            }
            // Both candidates wrote their own rollout on the model (dual-mode: no
            // x_N = 0 projection applies).
            let mut e = self.problem.check_rolled(&self.work, &self.work_states);
            if !e.feasible
                && let Some(r) = self.repair_terminal_below(x, f64::INFINITY)
            {
                // x_N ended outside the ellipsoid W: the minimum-norm input correction
                // onto level EARLY_REPAIR_LEVEL, rolled out and checked like any plan
                // (arm7 N = 20 at time 0: the local-law rollout ends at level 9.0 with
                // every other constraint met, and the corrected plan is feasible).
                e = r;
            }
            if reachable && meets(&e, bound, tol) {
                return Some(e);
            }
            if e.feasible && spare.is_none() {
                self.keep_spare();
                *spare = Some(e);
            }
        }
        None
    }
}
