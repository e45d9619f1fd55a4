//! The suboptimal controllers' options: the decrease factor `mu`, the candidates, the
//! solver of the recompute and its budget, the early-stop tolerances, and their checks.

use std::time::Duration;

use feasible_vocab::Fallback;

use crate::controller::sqp::SqpOptions;
use crate::error::MpcError;

/// Which solver runs the recompute of a linear model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub enum RecomputeSolver {
    /// The structure-exploiting interior-point method of `feasible-ocp` (a Riccati
    /// recursion per Newton step), with clarabel as the fallback when it fails or its plan
    /// fails the check; a polytope `W`, which it cannot express, uses clarabel alone.
    #[default]
    Riccati,
    /// clarabel only (the conic form of [`crate::qp`]).
    Clarabel,
}
/// Tuning of the suboptimal controllers.
#[derive(Debug, Clone, PartialEq)]
pub struct SuboptimalOptions {
    /// `mu in (0, 1]` of the decrease condition.
    pub mu: f64,
    /// Iteration cap of each clarabel solve.
    pub max_solver_iterations: u32,
    /// Iteration budget of the optional improvement step (0 = off). Linear models only.
    pub improve_iterations: u32,
    /// SQP settings (nonlinear models).
    pub sqp: SqpOptions,
    /// Declared fallback when no feasible plan exists.
    pub fallback: Fallback,
    /// Try the solver-free candidates before the solver when the shifted plan fails (see
    /// the module docs); `false` gives the plain algorithm (solver straight away). With a
    /// linear model and an ellipsoid `W`, a candidate whose `x_N` ends outside `W` is first
    /// corrected onto level [`EARLY_REPAIR_LEVEL`] (minimum-norm input correction) and
    /// checked again: in `feasible bench` (arm7, N = 20) this settles the time-0 restart,
    /// which otherwise is the run's one clarabel solve.
    pub candidates: bool,
    /// Linear models: solve the conic problem first at reduced accuracy on constraints
    /// tightened by [`crate::qp::FAST_MARGIN`] ([`crate::qp::Accuracy::Fast`]), and only if
    /// that plan fails the check on the model, at full accuracy. `false` (the default):
    /// full accuracy only. What is accepted is checked the same way either way, but the
    /// tightening changes which plan is found, and so the trajectory: with it on, the arm7
    /// `random-noise` scenario restarts once at t = 0.30 s (its plans differ from the first
    /// solve on; at 0.30 s, near `W` (level 1.16) with `phi = 1.79`, the noise leaves no
    /// plan meeting the bound `phi - mu L = 1.731`, the exact solve included, and the
    /// restart finds 1.745), which its `failures = 0` expectation (measured on the exact
    /// path) counts; the closed-loop cost is the same (330.19 against 330.40) and `W` is
    /// entered at 0.33 s either way. Under a persistent disturbance (arm3 `payload-drop`)
    /// the decrease sits at its limit, the tightened problem is infeasible and most fast
    /// solves fall back to the exact one.
    /// `feasible bench` turns it on (`feasible_bench::BenchSettings::fast_solve`).
    pub fast_solve: bool,
    /// With [`Self::fast_solve`]: stop the fast solve early, as soon as clarabel's iterate
    /// is primal feasible to [`EARLY_TOL_DECREASE`] (decrease problem) or
    /// [`EARLY_TOL_RESTART`] (restart problem), whatever its duality gap
    /// ([`ConicMpc::set_early_stop`]); the iterate's inputs are rolled out and checked on the
    /// model like every plan, and if they fail, the fast solve runs to its tolerances, then
    /// the exact one. `false` (the default): no early stop. Counts in
    /// [`SuboptimalMpc::early_stop_counts`]. Each early plan that fails the check divides
    /// its problem's tolerance by 10 for the rest of the controller's life (down to
    /// [`EARLY_TOL_FLOOR`]), so a problem on which the constants are too loose (arm7 N = 10
    /// restart, arm7 N = 40 decrease) pays the wasted early solve a few times, not every
    /// time. An early plan whose `x_N` ends just outside an ellipsoid `W` is first repaired
    /// (`EARLY_REPAIR_LEVEL`). Off by default: the early iterate is further from the
    /// proximity optimum than the converged plan, so the cost falls more slowly along the
    /// closed loop. In `scenarios/arm7/random-noise.toml` (with `fast_solve`) it entered `W`
    /// at 0.36 s instead of 0.33 s, and the closed-loop cost `sum x'Qx + u'Ru` over the 3 s
    /// was 354.3 instead of 330.4 (+7 %); its expectations still pass. With both options on
    /// by default, 16 of the 17 scenarios pass. The exception is `arm7/mass-error`, whose
    /// restarts move from 0.35 s to 0.34 s and 0.36 s, so `fails_at_s = 0.35` fails.
    pub early_stop: bool,
    /// The recompute's solver (linear models; nonlinear models use the SQP search).
    /// [`RecomputeSolver::Riccati`] solves to [`RICCATI_TOLERANCE`]
    /// ([`RICCATI_FAST_TOLERANCE`] with [`Self::fast_solve`]); with [`Self::early_stop`] it
    /// offers every iterate to the plan check and stops at the first that passes. When it
    /// fails, its plan fails the check, or it declares the problem infeasible, the clarabel
    /// stages above run ([`StepReport::fallback_solve`]): at a decrease bound on the edge
    /// of feasibility its diverging-duals test can fire where clarabel still finds a plan
    /// that passes. Without a fallback it skips only a bound below what any plan costs
    /// (`x_0'Qx_0`), and a step whose budget ran out.
    pub solver: RecomputeSolver,
    /// Time the recompute of one step may take, from the start of the step (`None`: no
    /// limit). The Riccati solve stops when it runs out and its best iterate is checked like
    /// any plan; no clarabel solve starts after it. A step whose search ends after the
    /// budget is flagged ([`StepReport::over_budget`]); the step then takes what the
    /// algorithm allows without a solve: a feasible plan already checked (`restarted`).
    /// When it has none (the first step, after a failed step, or when the shifted plan is
    /// infeasible and no candidate is), the restart problem is solved to its end past the
    /// budget: without a feasible plan the step could only apply the declared [`Fallback`]
    /// (`failed`), and every later step would start without a plan as well. A clarabel
    /// solve is not interrupted, so a step that falls back to it can end past its budget;
    /// it is flagged the same way.
    pub budget: Option<Duration>,
}

/// Early-stop tolerance (clarabel's relative primal residual) of the decrease problem.
/// arm7 N = 20 after a push: the iterate passes the exact check from 1e-2 on (4 of the 9
/// iterations of the fast solve); 1e-3 keeps a factor 10 (same 4 iterations there).
pub const EARLY_TOL_DECREASE: f64 = 1e-3;

/// Early-stop tolerance of the restart problem (no decrease cone). arm7 N = 20 at time 0:
/// the proximity target (the local-law rollout) ends outside `W`, the terminal ellipsoid is
/// active at the solution, and the rolled-out iterate at 1e-3 (6 of 9 iterations) leaves
/// `W` (level 1.19); the terminal repair (`EARLY_REPAIR_LEVEL`) moves its `x_N` back inside
/// and the plan passes. Without the repair it would need 1e-5 (8 iterations).
pub const EARLY_TOL_RESTART: f64 = 1e-3;

/// Terminal level an early plan's `x_N` is moved onto when it ended just outside `W`.
pub const EARLY_REPAIR_LEVEL: f64 = 0.99;

/// Largest terminal level of an early plan that is repaired (beyond it, the full solve).
pub const EARLY_REPAIR_MAX_LEVEL: f64 = 4.0;

/// Smallest early-stop tolerance after failed early plans (see
/// [`SuboptimalOptions::early_stop`]).
pub const EARLY_TOL_FLOOR: f64 = 1e-8;

impl Default for SuboptimalOptions {
    fn default() -> Self {
        Self {
            mu: 0.5,
            max_solver_iterations: 100,
            improve_iterations: 0,
            sqp: SqpOptions::default(),
            fallback: Fallback::SaturatedGuess,
            candidates: true,
            fast_solve: false,
            early_stop: false,
            solver: RecomputeSolver::Riccati,
            budget: None,
        }
    }
}

pub(super) fn validate_opts(opts: &SuboptimalOptions) -> Result<(), MpcError> {
    if !(opts.mu > 0.0 && opts.mu <= 1.0) {
        return Err(MpcError::Invalid {
            what: "SuboptimalOptions.mu",
            why: format!("must lie in (0, 1], got {}", opts.mu),
        });
    }
    Ok(())
}
