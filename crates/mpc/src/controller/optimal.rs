//! Optimal MPC baselines of Section III for linear models (clarabel).
//!
//! * Classical: `min sum_{j<N} L(x_j, u_j)` s.t. (7), (9), `x_N = 0` — one QP.
//! * Dual-mode with the discontinuous cost (15): [`DualModeCost::Exact`] solves it exactly
//!   by enumerating the first stage `m in 1..=N` at which the plan is in `W`:
//!   `QP_m = min sum_{j<m} L(x_j, u_j)` s.t. (7), (9), `x_j in W` for `m <= j <= N`.
//!   Every QP_m value bounds the `theta`-cost of its plan from above, and an optimal plan
//!   of (15) with first entry `m*` can be continued inside `W` at zero cost, so it is
//!   feasible for `QP_{m*}` with equal value: `min_m QP_m` is the optimum of (15).
//!   [`DualModeCost::FullQuadratic`] solves only `QP_N` (full cost, `x_N in W`), an upper
//!   bound that ignores `theta`.
//! * Inside `W` the local law is applied (`local`).

use feasible_vocab::StepMode;

use super::plan::{MpcProblem, PlanEval};
use super::{Controller, StepReport, check_state};
use crate::error::MpcError;
use crate::model::LinearModel;
use crate::qp::{Accuracy, ConicMpc, ConicSpec, Objective};

/// How the optimal dual-mode baseline treats the discontinuous cost (15).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum DualModeCost {
    /// Exact: minimum over the first stage inside `W` (N QPs per step).
    Exact,
    /// Full quadratic cost with `x_N in W` (one QP; an upper bound of (15)).
    FullQuadratic,
}

/// Optimal classical or dual-mode MPC (linear model).
pub struct OptimalMpc {
    problem: MpcProblem<LinearModel>,
    solvers: Vec<ConicMpc>,
    k: usize,
    has_prev: bool,
    prev_phi: f64,
    prev_l: f64,
    zeros: Vec<f64>,
    work: Vec<f64>,
    work_states: Vec<f64>,
    best: Vec<f64>,
    report: StepReport,
}

impl std::fmt::Debug for OptimalMpc {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OptimalMpc")
            .field("k", &self.k)
            .field("solvers", &self.solvers.len())
            .finish()
    }
}

impl OptimalMpc {
    /// Build the baseline; `dual` is ignored for classical (`Terminal::Origin`) problems.
    pub fn new(
        problem: MpcProblem<LinearModel>,
        dual: DualModeCost,
        max_iter: u32,
    ) -> Result<Self, MpcError> {
        problem.validate()?;
        let nh = problem.horizon;
        let stages: Vec<usize> = match (problem.terminal.set(), dual) {
            (None, _) | (Some(_), DualModeCost::FullQuadratic) => vec![nh],
            (Some(_), DualModeCost::Exact) => (1..=nh).collect(),
        };
        let mut solvers = Vec::with_capacity(stages.len());
        for m in stages {
            let spec = ConicSpec {
                objective: Objective::Cost { cost_stages: m },
                decrease: false,
                stay_in_set_from: problem.terminal.set().map(|_| m),
                max_iter,
                accuracy: Accuracy::Exact,
            };
            solvers.push(ConicMpc::new(
                &problem.model,
                &problem.cost,
                &problem.bounds,
                &problem.terminal,
                nh,
                spec,
            )?);
        }
        let (n, mu) = (problem.nx(), problem.nu());
        Ok(Self {
            solvers,
            k: 0,
            has_prev: false,
            prev_phi: f64::NAN,
            prev_l: f64::NAN,
            zeros: vec![0.0; nh * mu],
            work: vec![0.0; nh * mu],
            work_states: vec![0.0; (nh + 1) * n],
            best: vec![0.0; nh * mu],
            report: StepReport::new(n, mu, nh),
            problem,
        })
    }

    /// The problem this controller solves.
    pub fn problem(&self) -> &MpcProblem<LinearModel> {
        &self.problem
    }
}

impl Controller for OptimalMpc {
    fn step(&mut self, x: &[f64]) -> Result<&StepReport, MpcError> {
        let (n, m) = (self.problem.nx(), self.problem.nu());
        check_state(x, n)?;
        let k = self.k;
        self.k += 1;
        let mut iters = 0;
        let mut time = 0.0;
        let mode;
        let eval: PlanEval;
        if self.problem.terminal.set().is_some_and(|w| w.contains(x)) {
            self.problem
                .local_law_plan(x, &mut self.work, &mut self.work_states);
            eval = self.problem.evaluate(x, &self.work, &mut self.work_states);
            mode = StepMode::Local;
        } else {
            let mut best_phi = f64::INFINITY;
            for s in &mut self.solvers {
                let o = s.solve(x, &self.zeros, None, &mut self.work);
                iters += o.iterations;
                time += o.solve_time_s;
                if o.solved {
                    let e = self.problem.evaluate(x, &self.work, &mut self.work_states);
                    if e.feasible && e.phi < best_phi {
                        best_phi = e.phi;
                        self.best.copy_from_slice(&self.work);
                    }
                }
            }
            if best_phi.is_finite() {
                self.work.copy_from_slice(&self.best);
                mode = StepMode::Recomputed;
            } else {
                // Declared fallback: the local law, saturated.
                self.problem
                    .local_law_plan(x, &mut self.work, &mut self.work_states);
                mode = StepMode::Failed;
            }
            eval = self.problem.evaluate(x, &self.work, &mut self.work_states);
        }
        let r = &mut self.report;
        r.k = k;
        r.mode = mode;
        r.plan.copy_from_slice(&self.work);
        r.predicted.copy_from_slice(&self.work_states);
        r.control.copy_from_slice(&self.work[..m]);
        r.phi = eval.phi;
        r.terminal_level = eval.terminal_level;
        r.violation = eval.violation;
        r.solver_iterations = iters;
        r.solver_time_s = time;
        r.improved = false;
        let certificate = eval.phi <= self.prev_phi - self.prev_l + 1e-7 * (1.0 + self.prev_phi);
        r.set_decrease(
            eval.phi,
            self.has_prev.then_some((self.prev_phi, self.prev_l)),
            certificate,
        );
        self.has_prev = mode != StepMode::Failed;
        self.prev_phi = eval.phi;
        self.prev_l = self.problem.stage_cost(x, &self.work[..m]);
        Ok(&self.report)
    }

    fn reset(&mut self) {
        self.k = 0;
        self.has_prev = false;
    }
}
