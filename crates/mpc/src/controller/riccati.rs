//! The suboptimal recompute on the structure-exploiting interior-point solver
//! (`feasible-ocp`): the same proximity problem as [`crate::qp::ConicMpc`], solved in
//! optimal-control form by a Riccati recursion per Newton step.
//!
//! The problem, for a linear model: minimise `1/2 |pi - guess|^2` over the inputs subject to
//! the dynamics, the boxes (7) on `u_0..u_{N-1}` and `x_1..x_N`, the terminal constraint
//! (`x_N = 0`, or `x_N'Px <= alpha`) and, for the decrease problem, the cost bound
//! `sum_{j<N} x_j'Qx_j + u_j'Ru_j + x_N'Qx_N <= c`. In `feasible-ocp`'s form that is
//! `Q_k = 0`, `R_k = I/2`, `r_k = -guess_k` and the [`feasible_ocp::Decrease`] row with
//! `(Q, R, Q)`, so the decrease is one exact quadratic constraint, as in the conic form (the
//! same full-cost row, conservative against the dual-mode cost (15): `theta <= 1`).
//!
//! A polytope `W` has no counterpart in the solver (it has boxes, one ellipsoid and an
//! equality at stage `N`); such controllers keep clarabel only.
//!
//! The solver's iterates satisfy the dynamics only in the limit, so a plan is always taken
//! as its *inputs*, rolled out on the model and checked by the controller like every other
//! plan; with `early` the controller offers every iterate to that check and stops at the
//! first that passes ([`feasible_ocp::Solver::solve_until`]).

use std::time::{Duration, Instant};

use feasible_ocp::{Decrease, Problem, Settings, Solver, Start, Status, Terminal as OcpTerminal};
use nalgebra::DMatrix;

use super::plan::MpcProblem;
use crate::constraint::{DECREASE_MARGIN, Terminal, TerminalSet};
use crate::cost::quad_form;
use crate::error::MpcError;
use crate::model::LinearModel;

/// Relative tolerance of a converged solve (residuals and gap): below the plan check's
/// [`crate::constraint::CHECK_TOL`] with room, so a converged plan passes the check.
pub const RICCATI_TOLERANCE: f64 = 1e-9;

/// Relative tolerance of a fast solve (`SuboptimalOptions::fast_solve`).
pub const RICCATI_FAST_TOLERANCE: f64 = 1e-6;

/// How one solve ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct RiccatiSolve {
    /// The solver's status (`None`: not run, see `unreachable`).
    pub status: Option<Status>,
    /// Not run because the bound is below what any plan costs (`x_0'Qx_0`, tightened);
    /// `false` with no status: the solver refused its input.
    pub unreachable: bool,
    /// Newton steps taken.
    pub iterations: u32,
    /// Wall time of the solve, seconds.
    pub time_s: f64,
}

/// The decrease and the restart problem, each with its solver (allocated once).
#[derive(Debug)]
pub(crate) struct RiccatiPlanner {
    decrease: Solver,
    restart: Solver,
    q_cost: DMatrix<f64>,
    m: usize,
    horizon: usize,
}

impl RiccatiPlanner {
    /// Build both problems; `None` for a polytope `W`, which the solver cannot express.
    pub fn new(
        problem: &MpcProblem<LinearModel>,
        tolerance: f64,
        max_iterations: u32,
    ) -> Result<Option<Self>, MpcError> {
        let (n, m, nh) = (problem.nx(), problem.nu(), problem.horizon);
        let terminal = match &problem.terminal {
            Terminal::Origin => OcpTerminal::Equality,
            Terminal::Set {
                set: TerminalSet::Ellipsoid { p, alpha },
                ..
            } => OcpTerminal::Ellipsoid {
                p_f: p.clone(),
                alpha: *alpha,
            },
            Terminal::Set {
                set: TerminalSet::Polytope { .. },
                ..
            } => return Ok(None),
        };
        let b = &problem.bounds;
        let base = Problem {
            a: problem.model.a().clone(),
            b: problem.model.b().clone(),
            horizon: nh,
            state_weight: vec![DMatrix::zeros(n, n); nh + 1],
            input_weight: vec![DMatrix::identity(m, m) * 0.5; nh],
            u_min: b.u_min.clone(),
            u_max: b.u_max.clone(),
            x_min: b.x_min.clone(),
            x_max: b.x_max.clone(),
            terminal,
            decrease: None,
        };
        let q = problem.cost.q().clone();
        let with_decrease = Problem {
            decrease: Some(Decrease {
                q: q.clone(),
                r: problem.cost.r().clone(),
                p: q.clone(),
            }),
            ..base.clone()
        };
        let settings = Settings {
            max_iterations: max_iterations.max(1) as usize,
            tolerance,
            budget: None,
            refinement: true,
        };
        let numerical = |e: feasible_ocp::OcpError| MpcError::Numerical {
            what: "Riccati solver set-up",
            why: e.to_string(),
        };
        Ok(Some(Self {
            decrease: Solver::new(with_decrease, settings).map_err(numerical)?,
            restart: Solver::new(base, settings).map_err(numerical)?,
            q_cost: q,
            m,
            horizon: nh,
        }))
    }

    /// Solve from `x0` for the plan closest to `guess` (`N m`, stage-major) that meets the
    /// full-cost bound `bound` (`None`: the restart problem), within `budget`; `accept` is
    /// offered every iterate's inputs (see the module docs). The returned inputs, whatever
    /// the status, are in [`Self::inputs`].
    pub fn solve(
        &mut self,
        x0: &[f64],
        guess: &[f64],
        bound: Option<f64>,
        budget: Option<Duration>,
        accept: impl FnMut(&[f64]) -> bool,
    ) -> RiccatiSolve {
        let t0 = Instant::now();
        let not_run = RiccatiSolve {
            status: None,
            unreachable: false,
            iterations: 0,
            time_s: 0.0,
        };
        if guess.len() != self.horizon * self.m {
            return not_run;
        }
        let solver = match bound {
            Some(c) => {
                // The conic form's tightening of the bound (relative to what the plan may
                // spend beyond the fixed `x_0'Qx_0`), so both solvers pose one problem.
                let x0_term = quad_form(&self.q_cost, x0);
                let spend = c - x0_term;
                let spend = spend - DECREASE_MARGIN * (1.0 + spend.abs());
                if spend.is_nan() || spend < 0.0 {
                    return RiccatiSolve {
                        unreachable: true,
                        ..not_run
                    };
                }
                self.decrease.set_decrease_bound(x0_term + spend);
                &mut self.decrease
            }
            None => &mut self.restart,
        };
        let (_, r_lin) = solver.linear_terms_mut();
        for (r, g) in r_lin.iter_mut().zip(guess) {
            *r = -g;
        }
        solver.settings_mut().budget = budget;
        let out = solver.solve_until(x0, Start::Inputs(guess), accept);
        match out {
            Ok(o) => RiccatiSolve {
                status: Some(o.status),
                unreachable: false,
                iterations: u32::try_from(o.iterations).unwrap_or(u32::MAX),
                time_s: t0.elapsed().as_secs_f64(),
            },
            Err(_) => not_run,
        }
    }

    /// The inputs of the last solve of the problem with (`decrease`) or without the bound.
    pub fn inputs(&self, decrease: bool) -> &[f64] {
        if decrease {
            self.decrease.inputs()
        } else {
            self.restart.inputs()
        }
    }
}
