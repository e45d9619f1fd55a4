//! Controllers behind one trait, and the per-step report.
//!
//! * [`SuboptimalMpc`]: Algorithm 1 (classical, `x_N = 0`) and Algorithm 2 (dual-mode,
//!   `x_N in W`) of Section IV, with a conic recompute for linear models and an SQP search
//!   for nonlinear ones.
//! * [`OptimalMpc`]: the optimal baselines of Section III (linear models, clarabel).
//! * [`LqrController`]: the local LQR law alone.

mod lqr_law;
mod optimal;
mod plan;
mod riccati;
mod sqp;
mod suboptimal;

pub use lqr_law::LqrController;
pub use optimal::{DualModeCost, OptimalMpc};
pub use plan::{LOCAL_INVARIANCE_MARGIN, MpcProblem, PlanEval};
pub use riccati::{RICCATI_FAST_TOLERANCE, RICCATI_TOLERANCE};
pub use sqp::SqpOptions;
pub use suboptimal::{
    EARLY_REPAIR_LEVEL, EARLY_REPAIR_MAX_LEVEL, EARLY_TOL_DECREASE, EARLY_TOL_FLOOR,
    EARLY_TOL_RESTART, RecomputeSolver, SuboptimalMpc, SuboptimalOptions,
};

use feasible_vocab::StepMode;

use crate::error::MpcError;

/// Everything one step decided, as data. Buffers are allocated once per controller.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct StepReport {
    /// Step counter (0 at the first call after construction/reset).
    pub k: usize,
    /// What happened.
    pub mode: StepMode,
    /// Control applied, `u_k` (length `m`).
    pub control: Vec<f64>,
    /// Plan `pi_k`, stage-major (`N*m`); the local-law rollout in `Local` mode.
    pub plan: Vec<f64>,
    /// Predicted states `x_{k..k+N|k}` on the model, stage-major (`(N+1)*n`).
    pub predicted: Vec<f64>,
    /// Cost `phi(x_k, pi_k)` with the dual-mode weighting `theta` (full cost for classical).
    pub phi: f64,
    /// Previous cost `phi_{k-1}` (NaN when there is none).
    pub phi_prev: f64,
    /// `mu L(x_{k-1}, u_{k-1})` (NaN when there is no previous plan).
    pub mu_l: f64,
    /// Achieved decrease `phi_{k-1} - phi_k` (NaN when there is no previous plan).
    pub decrease: f64,
    /// Whether `phi_k <= phi_{k-1} - mu L_{k-1}` holds (false when there is no previous plan).
    pub certificate: bool,
    /// Terminal level: `x_N'Px/alpha`, polytope level, or `||x_N||_inf` for `x_N = 0`.
    pub terminal_level: f64,
    /// Largest constraint violation of the returned plan on the model (0 = feasible).
    pub violation: f64,
    /// Solver iterations spent this step (interior-point or SQP iterations).
    pub solver_iterations: u32,
    /// Solver time reported by clarabel (seconds, summed; data only, never used inside).
    pub solver_time_s: f64,
    /// An improvement step replaced the plan by a cheaper one that passed every check.
    pub improved: bool,
    /// The step's recompute ran out of its time budget (`SuboptimalOptions::budget`).
    pub over_budget: bool,
    /// The Riccati solver failed or its plan failed the check, and clarabel was asked.
    pub fallback_solve: bool,
    /// Level of the current state in the terminal set of the (admissible) target, `<= 1`
    /// inside (tracking controllers; NaN for the regulators, whose loop computes it from
    /// the fixed `W`).
    pub state_level: f64,
    /// The active target joint position (absolute; empty for the regulators, whose target
    /// is fixed at design).
    pub target: Vec<f64>,
    /// The artificial steady state `q_s` of the tracking plan (absolute; empty for the
    /// regulators).
    pub steady_state: Vec<f64>,
}

impl StepReport {
    /// Fills the decrease fields (`phi_prev`, `mu_l`, `decrease`, `certificate`) of a plan of
    /// cost `phi`: against the previous plan `(phi_prev, mu_l)` when there is one, with the
    /// certificate as the controller judged it; NaN and `false` on the first step, when
    /// there is nothing to decrease from.
    pub fn set_decrease(&mut self, phi: f64, previous: Option<(f64, f64)>, certificate: bool) {
        match previous {
            Some((phi_prev, mu_l)) => {
                self.phi_prev = phi_prev;
                self.mu_l = mu_l;
                self.decrease = phi_prev - phi;
                self.certificate = certificate;
            }
            None => {
                self.phi_prev = f64::NAN;
                self.mu_l = f64::NAN;
                self.decrease = f64::NAN;
                self.certificate = false;
            }
        }
    }

    /// Overwrite this report with `other` without allocating when the buffers already have
    /// `other`'s lengths (the derived `clone_from` replaces every buffer).
    pub fn copy_from(&mut self, other: &StepReport) {
        fn copy(dst: &mut Vec<f64>, src: &[f64]) {
            if dst.len() == src.len() {
                dst.copy_from_slice(src);
            } else {
                dst.clear();
                dst.extend_from_slice(src);
            }
        }
        self.k = other.k;
        self.mode = other.mode;
        copy(&mut self.control, &other.control);
        copy(&mut self.plan, &other.plan);
        copy(&mut self.predicted, &other.predicted);
        self.phi = other.phi;
        self.phi_prev = other.phi_prev;
        self.mu_l = other.mu_l;
        self.decrease = other.decrease;
        self.certificate = other.certificate;
        self.terminal_level = other.terminal_level;
        self.violation = other.violation;
        self.solver_iterations = other.solver_iterations;
        self.solver_time_s = other.solver_time_s;
        self.improved = other.improved;
        self.over_budget = other.over_budget;
        self.fallback_solve = other.fallback_solve;
        self.state_level = other.state_level;
        copy(&mut self.target, &other.target);
        copy(&mut self.steady_state, &other.steady_state);
    }

    /// A report with buffers sized for `n` states, `m` inputs, horizon `horizon`.
    pub fn new(n: usize, m: usize, horizon: usize) -> Self {
        Self {
            k: 0,
            mode: StepMode::Failed,
            control: vec![0.0; m],
            plan: vec![0.0; horizon * m],
            predicted: vec![0.0; (horizon + 1) * n],
            phi: f64::NAN,
            phi_prev: f64::NAN,
            mu_l: f64::NAN,
            decrease: f64::NAN,
            certificate: false,
            terminal_level: f64::NAN,
            violation: f64::NAN,
            solver_iterations: 0,
            solver_time_s: 0.0,
            improved: false,
            over_budget: false,
            fallback_solve: false,
            state_level: f64::NAN,
            target: Vec::new(),
            steady_state: Vec::new(),
        }
    }
}

/// A receding-horizon controller: one call per sample.
pub trait Controller {
    /// Compute the control for state `x` (length `n`). The report is owned by the
    /// controller and overwritten at the next call (so the step need not allocate);
    /// clone it to keep it. `Err` only for ill-posed input (wrong length, non-finite).
    fn step(&mut self, x: &[f64]) -> Result<&StepReport, MpcError>;
    /// Forget the previous plan, the step counter and anything adapted along the way, so
    /// that the next step decides as a new controller's first step would.
    fn reset(&mut self);
    /// Take a new target joint position `q` (absolute, the model's joint order). Only a
    /// tracking controller can; the regulators were designed around one fixed target and
    /// refuse. A target outside what the robot can hold is accepted by a tracking
    /// controller, which then goes to the nearest admissible steady state.
    fn set_target(&mut self, q: &[f64]) -> Result<(), MpcError> {
        let _ = q;
        Err(MpcError::Invalid {
            what: "Controller::set_target",
            why: "this controller regulates to the fixed target it was designed for; \
                  declare a [reference] in the scenario to track targets"
                .into(),
        })
    }
}

/// Validate a state handed to `step`.
pub(crate) fn check_state(x: &[f64], n: usize) -> Result<(), MpcError> {
    crate::error::check_len("Controller::step x", x.len(), n)?;
    if x.iter().any(|v| !v.is_finite()) {
        return Err(MpcError::Invalid {
            what: "Controller::step x",
            why: "non-finite entry".into(),
        });
    }
    Ok(())
}
