//! The MPC problem data shared by all controllers, and the allocation-free plan check.

use crate::constraint::{BoxConstraints, CHECK_TOL, ORIGIN_TOL, Terminal, TerminalSet};
use crate::cost::QuadraticCost;
use crate::error::MpcError;
use crate::model::{PredictionModel, rollout};

/// The problem of Section III: model (9), cost (8)/(15), constraints (7), stability
/// constraint (12) or (13), horizon `N`.
#[derive(Debug, Clone)]
pub struct MpcProblem<M> {
    /// Prediction model.
    pub model: M,
    /// Stage cost weights (`L = x'Qx + u'Ru`, weighted by `theta` for dual-mode).
    pub cost: QuadraticCost,
    /// Input and state boxes (the state box applies to predicted states `x_1..x_N`).
    pub bounds: BoxConstraints,
    /// `x_N = 0` (classical) or `x_N in W` with `h_L = -Kx` (dual-mode).
    pub terminal: Terminal,
    /// Horizon `N >= 1`.
    pub horizon: usize,
}

/// Result of checking a plan on the model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanEval {
    /// Constraints (7) and the stability constraint hold (within tolerances).
    pub feasible: bool,
    /// Largest violation (input/state boxes, terminal).
    pub violation: f64,
    /// `phi` with `theta` (dual-mode) or full cost (classical).
    pub phi: f64,
    /// Full quadratic cost (upper bound of `phi`).
    pub full_cost: f64,
    /// Terminal level.
    pub terminal_level: f64,
}

/// Relative decrease of `x'Px` per local-law step that [`MpcProblem::local_plans_certified`]
/// requires (strict invariance, so that rounding in the rollout cannot leave `W`).
pub const LOCAL_INVARIANCE_MARGIN: f64 = 1e-9;

/// What a plan of the wrong size (or a failed rollout) evaluates to.
const INVALID_PLAN: PlanEval = PlanEval {
    feasible: false,
    violation: f64::INFINITY,
    phi: f64::NAN,
    full_cost: f64::NAN,
    terminal_level: f64::NAN,
};

impl<M: PredictionModel> MpcProblem<M> {
    /// Validate dimensions and the horizon.
    pub fn validate(&self) -> Result<(), MpcError> {
        let (n, m) = (self.model.nx(), self.model.nu());
        if self.horizon == 0 {
            return Err(MpcError::Invalid {
                what: "MpcProblem.horizon",
                why: "must be >= 1".into(),
            });
        }
        crate::error::check_len("MpcProblem.cost.Q", self.cost.q().nrows(), n)?;
        crate::error::check_len("MpcProblem.cost.R", self.cost.r().nrows(), m)?;
        self.bounds.validate(n, m)?;
        self.terminal.validate(n, m)
    }

    /// State dimension.
    pub fn nx(&self) -> usize {
        self.model.nx()
    }

    /// Input dimension.
    pub fn nu(&self) -> usize {
        self.model.nu()
    }

    /// Stage cost used in `phi`: `theta(x) L(x,u)` for dual-mode, `L(x,u)` for classical.
    pub fn stage_cost(&self, x: &[f64], u: &[f64]) -> f64 {
        self.cost.stage_dual(x, u, self.terminal.set())
    }

    /// Roll `plan` out from `x0` into `states` and check it (allocation-free).
    pub fn evaluate(&self, x0: &[f64], plan: &[f64], states: &mut [f64]) -> PlanEval {
        let m = self.nu();
        if plan.len() != self.horizon * m || !rollout(&self.model, x0, plan, states) {
            return INVALID_PLAN;
        }
        self.check_rolled(plan, states)
    }

    /// Check `plan` against `states` that are already its rollout on the model (as written
    /// by [`Self::local_law_plan`]); the same checks as [`Self::evaluate`] without the
    /// second rollout.
    pub fn check_rolled(&self, plan: &[f64], states: &[f64]) -> PlanEval {
        let (n, m) = (self.nx(), self.nu());
        let nh = self.horizon;
        if plan.len() != nh * m || states.len() != (nh + 1) * n {
            return INVALID_PLAN;
        }
        let mut violation: f64 = 0.0;
        let mut phi = 0.0;
        let mut full = 0.0;
        for j in 0..nh {
            let x = &states[j * n..(j + 1) * n];
            let u = &plan[j * m..(j + 1) * m];
            violation = violation.max(self.bounds.u_violation(u));
            if j >= 1 {
                violation = violation.max(self.bounds.x_violation(x));
            }
            // phi uses theta(x) L (15): L once, zero inside W (as `stage_cost`).
            let l = self.cost.stage(x, u);
            if !self.terminal.set().is_some_and(|w| w.contains(x)) {
                phi += l;
            }
            full += l;
        }
        let x_n = &states[nh * n..(nh + 1) * n];
        violation = violation.max(self.bounds.x_violation(x_n));
        let boxes_ok = violation <= CHECK_TOL;
        // One level evaluation decides both the report and the check (`satisfied` is
        // `level <= ORIGIN_TOL` for x_N = 0 and `level <= 1 + CHECK_TOL` for W).
        let level = self.terminal.level(x_n);
        let terminal_ok = x_n.iter().all(|v| v.is_finite())
            && match self.terminal {
                Terminal::Origin => level <= ORIGIN_TOL,
                Terminal::Set { .. } => level <= 1.0 + CHECK_TOL,
            };
        let terminal_violation = match self.terminal {
            Terminal::Origin => level,
            Terminal::Set { .. } => (level - 1.0).max(0.0),
        };
        violation = violation.max(terminal_violation);
        let finite = phi.is_finite() && violation.is_finite() && full.is_finite();
        PlanEval {
            feasible: finite && boxes_ok && terminal_ok,
            violation,
            phi,
            full_cost: full,
            terminal_level: level,
        }
    }

    /// Whether the stage costs of every local-law plan from a state in `W` are provably
    /// weighted by `theta = 0`, so that [`Self::certified_local_eval`] may skip the
    /// per-stage membership tests and cost evaluations of [`Self::check_rolled`]. True only
    /// for a linear model and an ellipsoid `W = {x : x'Px <= alpha}` with local law
    /// `u = -Kx` that is strictly invariant, checked here once: `P - A_cl' P A_cl - rho P`
    /// is positive definite (a Cholesky factorisation), `A_cl = A - BK`, `rho =`
    /// [`LOCAL_INVARIANCE_MARGIN`]. Then `x_{j+1}'Px_{j+1} <= (1 - rho) x_j'Px_j` along the
    /// unsaturated rollout, so from `x_0` accepted by [`TerminalSet::contains`] every
    /// predicted state is accepted too (`rho` is far above the rounding of the rollout) and
    /// `phi = 0` (15)-(16). This is the positive invariance of `W` under `h_L` that the
    /// dual-mode design requires (Section III), verified numerically instead of assumed. A
    /// saturated stage leaves the linear closed loop; the certified evaluation then falls
    /// back to the full check. Nonlinear models, polytopes and sets that fail the test keep
    /// the full check.
    pub fn local_plans_certified(&self) -> bool {
        let n = self.nx();
        let Some(lin) = self.model.as_linear() else {
            return false;
        };
        let Terminal::Set {
            set: TerminalSet::Ellipsoid { p, alpha },
            k,
        } = &self.terminal
        else {
            return false;
        };
        if !(alpha.is_finite() && *alpha > 0.0) || k.nrows() != self.nu() || k.ncols() != n {
            return false;
        }
        let acl = lin.a() - lin.b() * k;
        let d = p - acl.transpose() * p * &acl - p * LOCAL_INVARIANCE_MARGIN;
        let d = (&d + d.transpose()) * 0.5;
        d.cholesky().is_some()
    }

    /// [`Self::check_rolled`] for a local-law plan from a state in `W` when
    /// [`Self::local_plans_certified`] holds: the same box and terminal checks on the
    /// rolled-out plan, but `phi = 0` by invariance instead of a membership test and a stage
    /// cost per stage (bit for bit what the full check returns, see the tests);
    /// `full_cost` is not computed (NaN). If a stage of `plan` is not `-K x_j` (the
    /// saturation acted), the full check runs instead.
    pub fn certified_local_eval(&self, plan: &[f64], states: &[f64]) -> PlanEval {
        let (n, m, nh) = (self.nx(), self.nu(), self.horizon);
        if plan.len() != nh * m || states.len() != (nh + 1) * n {
            return INVALID_PLAN;
        }
        let mut violation: f64 = 0.0;
        for j in 0..nh {
            // An input on or beyond its bound: the saturation may have acted, not the
            // linear closed loop. Otherwise every input is strictly inside its box and
            // its violation is 0, as `u_violation` would compute.
            if self.bounds.saturates(&plan[j * m..(j + 1) * m]) {
                return self.check_rolled(plan, states);
            }
            if j >= 1 {
                violation = violation.max(self.bounds.x_violation(&states[j * n..(j + 1) * n]));
            }
        }
        let x_n = &states[nh * n..(nh + 1) * n];
        violation = violation.max(self.bounds.x_violation(x_n));
        let boxes_ok = violation <= CHECK_TOL;
        let level = self.terminal.level(x_n);
        let terminal_ok = x_n.iter().all(|v| v.is_finite()) && level <= 1.0 + CHECK_TOL;
        violation = violation.max((level - 1.0).max(0.0));
        PlanEval {
            feasible: violation.is_finite() && boxes_ok && terminal_ok,
            violation,
            phi: 0.0,
            full_cost: f64::NAN,
            terminal_level: level,
        }
    }

    /// Closed-loop rollout of the local law `h_L` from `x0` on the model, saturated into the
    /// input box: writes the plan and the states (allocation-free).
    pub fn local_law_plan(&self, x0: &[f64], plan: &mut [f64], states: &mut [f64]) {
        let (n, m) = (self.nx(), self.nu());
        if x0.len() != n || plan.len() != self.horizon * m || states.len() != (self.horizon + 1) * n
        {
            plan.iter_mut()
                .chain(states.iter_mut())
                .for_each(|v| *v = f64::NAN);
            return;
        }
        states[..n].copy_from_slice(x0);
        for j in 0..self.horizon {
            let (done, rest) = states.split_at_mut((j + 1) * n);
            let xj = &done[j * n..];
            let uj = &mut plan[j * m..(j + 1) * m];
            self.terminal.local_law(xj, uj);
            self.bounds.saturate_u(uj);
            self.model.step(xj, uj, &mut rest[..n]);
        }
    }
}
