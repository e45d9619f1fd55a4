//! Conic formulation of the linear MPC problem for `clarabel`.
//!
//! Decision vector `z = (u_0..u_{N-1}, x_1..x_N)`. Rows, in clarabel's `s = b - A z in K`:
//! * zero cone: dynamics `x_{j+1} = A x_j + B u_j` (the `A x_0` term sits in `b` and is the
//!   only data that changes with the state), and `x_N = 0` for classical MPC;
//! * non-negative cone: finite input/state bounds (7), polytope terminal rows `H x_N <= h`,
//!   optionally `x_j in W` for `j >= from` (the enumeration of the optimal dual-mode baseline);
//! * second-order cones: the ellipsoid `||L' x_N|| <= sqrt(alpha)` (`P = L L'`), and the cost
//!   decrease `sum_j x_j'Qx_j + u_j'Ru_j <= c` written as `||(c' - 1, 2 S z)|| <= c' + 1`
//!   with `S'S` the block-diagonal cost and `c' = c - x_0'Qx_0`.
//!
//! The solver object is built once; each step only `b` (and `q` for the proximity
//! objective) is overwritten with `update_b`/`update_q`, so clarabel keeps its KKT
//! structure, ordering and symbolic factorisation (presolve and zero-dropping are disabled
//! for that reason); each interior-point iteration refactors numerically only.
//!
//! The decrease row uses the *full* quadratic cost. Since `theta <= 1`, a plan whose full
//! cost meets the bound also meets it with the dual-mode cost (15); the true `phi` is
//! evaluated afterwards by the controller. This is conservative, never unsafe.
//!
//! Why the decrease cone is kept: with the *cost* objective the cone would be
//! redundant (the minimiser of the full cost `J` over the feasible plans meets `J <= c` iff
//! some feasible plan does, and `phi <= J`), but the suboptimal recompute minimises the
//! distance to the warm start, which the paper's examples rely on (Example 1: the
//! suboptimal plan is the one closest to the local-law rollout). The cone does not make the
//! KKT system dense either: clarabel expands a large second-order cone into two sparse
//! columns.
//!
//! Where a solve's time goes (clarabel's QDLDL factorisation and triangular solves, about
//! three quarters of it) is measured in `BENCHMARKS.md`, "Recompute (clarabel)".
//!
//! Fast solves ([`Accuracy::Fast`], `SuboptimalOptions::fast_solve`): the suboptimal
//! controller only needs *a* plan that
//! passes the exact check, so it first solves with tolerances 1e-4 (gap) and 1e-5
//! (feasibility), no iterative
//! refinement and no equilibration, on constraints tightened by [`FAST_MARGIN`] (box rows
//! by 1e-3 of their width, the ellipsoid radius and the decrease budget by 1e-3 of
//! themselves) so that the reduced-accuracy plan still passes the check at
//! [`CHECK_TOL`](crate::constraint::CHECK_TOL) once rolled out on the model; if it does not
//! (or the tightened problem is infeasible), the exact problem is solved.
//!
//! Early stop ([`ConicMpc::set_early_stop`], `SuboptimalOptions::early_stop`): a fast solve
//! may also stop at the first iterate whose relative primal residual (clarabel's
//! `res_primal`, through its termination callback) is below a tolerance, whatever the gap;
//! after `CallbackTerminated` clarabel returns that iterate, unscaled and divided by its
//! homogeneous `tau` (`DefaultSolution::post_process`). The slacks of an interior-point
//! iterate are strictly inside the cones, so with small residuals and the fast solve's
//! tightening the inputs, rolled out on the model, are feasible; the controller checks them
//! exactly like any plan (an `x_N` just outside an ellipsoid `W` is first moved inside by
//! a minimum-norm input correction) and falls back to the full fast solve, then the exact
//! one. What each saves is in `BENCHMARKS.md`, "Settings tried, and the fast solve".

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultInfo, DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::DMatrix;

use crate::constraint::{BoxConstraints, DECREASE_MARGIN, SOLVER_MARGIN, Terminal, TerminalSet};
use crate::cost::{QuadraticCost, quad_form};
use crate::error::MpcError;
use crate::model::{LinearModel, PredictionModel};

/// What the conic problem minimises.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Objective {
    /// `1/2 ||pi - guess||^2`: the feasible plan closest to the initial guess (suboptimal MPC).
    Proximity,
    /// Full quadratic cost of stages `0..cost_stages` (optimal MPC, or an improvement step).
    Cost {
        /// Number of leading stages that are costed (`N` for the full cost).
        cost_stages: usize,
    },
}

/// Structure of one conic problem.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConicSpec {
    /// Objective.
    pub objective: Objective,
    /// Include the cost-decrease cone.
    pub decrease: bool,
    /// Require `x_j in W` for all `j >= from` (`None`: only the terminal constraint).
    pub stay_in_set_from: Option<usize>,
    /// Iteration cap for clarabel.
    pub max_iter: u32,
    /// Exact solve, or a fast reduced-accuracy solve on tightened constraints.
    pub accuracy: Accuracy,
}

/// How accurately clarabel solves, and how much the constraints are tightened for it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Accuracy {
    /// clarabel's tolerances (1e-8) on the constraints as given (tightened by
    /// [`SOLVER_MARGIN`] only), 2 passes of iterative refinement.
    Exact,
    /// Reduced accuracy on constraints tightened by [`FAST_MARGIN`] (relative), so that the
    /// plan still passes the exact check on the model; see the module docs.
    Fast,
}

/// Relative tightening of the constraints of an [`Accuracy::Fast`] solve: box rows by this
/// fraction of the box width, the ellipsoid radius `sqrt(alpha)` and the decrease budget
/// `c` by this fraction of themselves.
pub const FAST_MARGIN: f64 = 1e-3;

/// Fewest interior-point iterations before [`ConicMpc::set_early_stop`] may stop a solve
/// (clarabel's initial point, iteration 0, is not a plan of the tightened problem).
pub const EARLY_MIN_ITER: u32 = 1;

/// Outcome of one solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConicOutcome {
    /// Solver reported a (possibly reduced-accuracy) solution.
    pub solved: bool,
    /// Interior-point iterations.
    pub iterations: u32,
    /// Solve time reported by clarabel (seconds; data only).
    pub solve_time_s: f64,
    /// Objective value (without constants).
    pub objective: f64,
    /// The solve was stopped early by [`ConicMpc::set_early_stop`] (the plan is the
    /// interior-point iterate at that point, not an optimum; it must be checked).
    pub early: bool,
}

/// A linear-MPC conic problem with a reusable clarabel solver.
pub struct ConicMpc {
    solver: DefaultSolver<f64>,
    n: usize,
    m: usize,
    horizon: usize,
    a: DMatrix<f64>,
    q_cost: DMatrix<f64>,
    b: Vec<f64>,
    q: Vec<f64>,
    dec_row: Option<usize>,
    dec_margin: f64,
    objective: Objective,
    ax0: Vec<f64>,
    /// Early-stop tolerance on clarabel's relative primal residual, as `f64` bits (0 = off),
    /// shared with the termination callback (installed once, see [`Self::set_early_stop`]).
    early_tol: Option<Arc<AtomicU64>>,
    #[cfg(test)]
    a_csc: CscMatrix<f64>,
    #[cfg(test)]
    cones: Vec<SupportedConeT<f64>>,
}

impl std::fmt::Debug for ConicMpc {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ConicMpc")
            .field("n", &self.n)
            .field("m", &self.m)
            .field("horizon", &self.horizon)
            .field("objective", &self.objective)
            .finish()
    }
}

/// Constraint rows `A z + s = b` under assembly: `A`'s nonzero triplets and `b`.
#[derive(Default)]
pub(crate) struct ConicRows {
    pub(crate) trip: Vec<(usize, usize, f64)>,
    pub(crate) b: Vec<f64>,
}

impl ConicRows {
    /// Appends the row `sum_c v_c z_c + s = rhs` (zero coefficients are not stored).
    pub(crate) fn push_row(&mut self, entries: &[(usize, f64)], rhs: f64) {
        let r = self.b.len();
        for &(c, v) in entries {
            if v != 0.0 {
                self.trip.push((r, c, v));
            }
        }
        self.b.push(rhs);
    }
}

/// The rows with their cones, in order.
struct Builder {
    rows: ConicRows,
    cones: Vec<SupportedConeT<f64>>,
}

impl Builder {
    fn row(&mut self) -> usize {
        self.rows.b.len()
    }
    fn push_row(&mut self, entries: &[(usize, f64)], rhs: f64) {
        self.rows.push_row(entries, rhs);
    }
    /// The finite sides of `lo <= z_col <= hi`, each tightened by the solver margin plus
    /// `fast` of the box's width.
    fn push_box(&mut self, col: usize, lo: f64, hi: f64, fast: f64) {
        let t = SOLVER_MARGIN + fast * box_width(lo, hi);
        if hi.is_finite() {
            self.push_row(&[(col, 1.0)], hi - t);
        }
        if lo.is_finite() {
            self.push_row(&[(col, -1.0)], -lo - t);
        }
    }
    fn cone(&mut self, c: SupportedConeT<f64>) {
        self.cones.push(c);
    }
}

/// The matrix of `(row, column, value)` triplets, repeated positions summed (clarabel's
/// own assembly, which sorts by column and row).
pub(crate) fn csc_from_triplets(
    rows: usize,
    cols: usize,
    trip: &[(usize, usize, f64)],
) -> CscMatrix<f64> {
    let (mut ri, mut ci, mut v) = (
        Vec::with_capacity(trip.len()),
        Vec::with_capacity(trip.len()),
        Vec::with_capacity(trip.len()),
    );
    for &(r, c, x) in trip {
        ri.push(r);
        ci.push(c);
        v.push(x);
    }
    CscMatrix::new_from_triplets(rows, cols, ri, ci, v)
}

/// Upper Cholesky factor `U` with `M = U'U` (for writing `v'Mv = ||U v||^2`).
fn upper_factor(m: &DMatrix<f64>, what: &'static str) -> Result<DMatrix<f64>, MpcError> {
    m.clone()
        .cholesky()
        .map(|c| c.l().transpose())
        .ok_or_else(|| MpcError::Numerical {
            what,
            why: "matrix not positive definite".into(),
        })
}

/// The relative tightening for `accuracy`.
fn fast_margin(accuracy: Accuracy) -> f64 {
    match accuracy {
        Accuracy::Exact => 0.0,
        Accuracy::Fast => FAST_MARGIN,
    }
}

/// Scale of a box row's tightening: its width, or `1 + |bound|` for a half-infinite box.
fn box_width(lo: f64, hi: f64) -> f64 {
    if lo.is_finite() && hi.is_finite() {
        hi - lo
    } else if hi.is_finite() {
        1.0 + hi.abs()
    } else if lo.is_finite() {
        1.0 + lo.abs()
    } else {
        0.0
    }
}

impl ConicMpc {
    /// Build the problem and its clarabel solver (allocates; done once per controller).
    pub fn new(
        model: &LinearModel,
        cost: &QuadraticCost,
        bounds: &BoxConstraints,
        terminal: &Terminal,
        horizon: usize,
        spec: ConicSpec,
    ) -> Result<Self, MpcError> {
        let (n, m) = (model.nx(), model.nu());
        if horizon == 0 {
            return Err(MpcError::Invalid {
                what: "ConicMpc horizon",
                why: "must be >= 1".into(),
            });
        }
        crate::error::check_len("ConicMpc cost Q", cost.q().nrows(), n)?;
        crate::error::check_len("ConicMpc cost R", cost.r().nrows(), m)?;
        bounds.validate(n, m)?;
        terminal.validate(n, m)?;
        let nz = horizon * (m + n);
        let ui = |j: usize, i: usize| j * m + i;
        let xi = |j: usize, i: usize| horizon * m + (j - 1) * n + i; // j >= 1
        let a = model.a();
        let bm = model.b();
        let mut bl = Builder {
            rows: ConicRows::default(),
            cones: Vec::new(),
        };
        // Zero cone: dynamics.
        let zero_start = bl.row();
        for j in 0..horizon {
            for i in 0..n {
                let mut e: Vec<(usize, f64)> = vec![(xi(j + 1, i), 1.0)];
                if j > 0 {
                    for l in 0..n {
                        e.push((xi(j, l), -a[(i, l)]));
                    }
                }
                for l in 0..m {
                    e.push((ui(j, l), -bm[(i, l)]));
                }
                bl.push_row(&e, 0.0);
            }
        }
        if matches!(terminal, Terminal::Origin) {
            for i in 0..n {
                bl.push_row(&[(xi(horizon, i), 1.0)], 0.0);
            }
        }
        let nzero = bl.row() - zero_start;
        bl.cone(SupportedConeT::ZeroConeT(nzero));
        // Non-negative cone.
        let fast = fast_margin(spec.accuracy);
        let nn_start = bl.row();
        for j in 0..horizon {
            for i in 0..m {
                bl.push_box(ui(j, i), bounds.u_min[i], bounds.u_max[i], fast);
            }
        }
        for j in 1..=horizon {
            for i in 0..n {
                bl.push_box(xi(j, i), bounds.x_min[i], bounds.x_max[i], fast);
            }
        }
        let set_stages: Vec<usize> = match (terminal.set(), spec.stay_in_set_from) {
            (None, _) => Vec::new(),
            (Some(_), None) => vec![horizon],
            (Some(_), Some(from)) => (from.clamp(1, horizon)..=horizon).collect(),
        };
        if let Some(TerminalSet::Polytope { h, b }) = terminal.set() {
            for &j in &set_stages {
                for r in 0..h.nrows() {
                    let e: Vec<(usize, f64)> = (0..n).map(|l| (xi(j, l), h[(r, l)])).collect();
                    bl.push_row(&e, b[r] * (1.0 - SOLVER_MARGIN - fast) - SOLVER_MARGIN);
                }
            }
        }
        let nnn = bl.row() - nn_start;
        if nnn > 0 {
            bl.cone(SupportedConeT::NonnegativeConeT(nnn));
        }
        // Ellipsoid cones.
        if let Some(TerminalSet::Ellipsoid { p, alpha }) = terminal.set() {
            let u = upper_factor(p, "terminal ellipsoid factor")?;
            for &j in &set_stages {
                bl.push_row(&[], alpha.sqrt() * (1.0 - SOLVER_MARGIN - fast));
                for r in 0..n {
                    let e: Vec<(usize, f64)> = (0..n).map(|l| (xi(j, l), -u[(r, l)])).collect();
                    bl.push_row(&e, 0.0);
                }
                bl.cone(SupportedConeT::SecondOrderConeT(n + 1));
            }
        }
        // Decrease cone.
        let uq = upper_factor(cost.q(), "cost Q factor")?;
        let ur = upper_factor(cost.r(), "cost R factor")?;
        let dec_row = if spec.decrease {
            let r0 = bl.row();
            bl.push_row(&[], 1.0);
            bl.push_row(&[], -1.0);
            for j in 0..horizon {
                for r in 0..m {
                    let e: Vec<(usize, f64)> =
                        (0..m).map(|l| (ui(j, l), -2.0 * ur[(r, l)])).collect();
                    bl.push_row(&e, 0.0);
                }
                if j >= 1 {
                    for r in 0..n {
                        let e: Vec<(usize, f64)> =
                            (0..n).map(|l| (xi(j, l), -2.0 * uq[(r, l)])).collect();
                        bl.push_row(&e, 0.0);
                    }
                }
            }
            let size = bl.row() - r0;
            bl.cone(SupportedConeT::SecondOrderConeT(size));
            Some(r0)
        } else {
            None
        };
        // Objective (upper triangle of P).
        let mut ptrip: Vec<(usize, usize, f64)> = Vec::new();
        match spec.objective {
            Objective::Proximity => {
                for c in 0..horizon * m {
                    ptrip.push((c, c, 1.0));
                }
            }
            Objective::Cost { cost_stages } => {
                for j in 0..cost_stages.min(horizon) {
                    for r in 0..m {
                        for l in r..m {
                            ptrip.push((ui(j, r), ui(j, l), 2.0 * cost.r()[(r, l)]));
                        }
                    }
                    if j >= 1 {
                        for r in 0..n {
                            for l in r..n {
                                ptrip.push((xi(j, r), xi(j, l), 2.0 * cost.q()[(r, l)]));
                            }
                        }
                    }
                }
            }
        }
        ptrip.retain(|t| t.2 != 0.0);
        let pm = csc_from_triplets(nz, nz, &ptrip);
        let rows = bl.row();
        let am = csc_from_triplets(rows, nz, &bl.rows.trip);
        let q = vec![0.0; nz];
        let mut settings = DefaultSettings::<f64> {
            verbose: false,
            presolve_enable: false,
            input_sparse_dropzeros: false,
            max_iter: spec.max_iter.max(1),
            // Iterative refinement of each KKT solve: clarabel's default (10 passes at
            // reltol 1e-13) stagnates on the robot problems and took ~60% of a solve (arm7,
            // N = 20: 1555 x 1555 KKT, nnz(L) ~ 11k); 2 passes keep the IPM at its 1e-8
            // tolerances (every plan is re-checked on the model anyway) at ~0.65 the time.
            // Small problems stop refining after 1-2 passes by the tolerance, as before.
            iterative_refinement_max_iter: 2,
            ..DefaultSettings::default()
        };
        if spec.accuracy == Accuracy::Fast {
            // Reduced accuracy (module docs, "Fast solves"): gap tolerances 1e-4 and
            // feasibility 1e-5 instead of 1e-8, no iterative refinement, no equilibration:
            // fewer and cheaper iterations (`BENCHMARKS.md`, "Settings tried").
            settings.tol_gap_abs = 1e-4;
            settings.tol_gap_rel = 1e-4;
            settings.tol_feas = 1e-5;
            settings.iterative_refinement_enable = false;
            settings.equilibrate_enable = false;
        }
        let solver =
            DefaultSolver::new(&pm, &q, &am, &bl.rows.b, &bl.cones, settings).map_err(|e| {
                MpcError::Numerical {
                    what: "clarabel set-up",
                    why: format!("{e:?}"),
                }
            })?;
        Ok(Self {
            solver,
            n,
            m,
            horizon,
            a: a.clone(),
            q_cost: cost.q().clone(),
            b: bl.rows.b,
            q,
            dec_row,
            dec_margin: DECREASE_MARGIN + fast,
            objective: spec.objective,
            ax0: vec![0.0; n],
            early_tol: None,
            #[cfg(test)]
            a_csc: am.clone(),
            #[cfg(test)]
            cones: bl.cones.clone(),
        })
    }

    /// Stop the interior-point method as soon as its iterate is primal feasible to
    /// `primal_tol` (clarabel's relative primal residual `res_primal`, checked after at least
    /// [`EARLY_MIN_ITER`] iterations), whatever the duality gap; `None` turns it off.
    ///
    /// The suboptimal controller needs a feasible plan, not the optimum ("feasibility
    /// implies stability"): an interior-point iterate keeps its slacks strictly inside the
    /// cones, so once the equality and inequality residuals are small against the
    /// tightening of an [`Accuracy::Fast`] problem the inputs, rolled out on the model, meet
    /// the untightened constraints. That is not assumed: the caller checks the plan exactly
    /// as any other. The first call installs clarabel's termination callback (one `Box`
    /// and one `Arc`, at set-up); later calls only store the tolerance (no allocation).
    pub fn set_early_stop(&mut self, primal_tol: Option<f64>) {
        let bits = primal_tol.filter(|t| *t > 0.0).map_or(0, f64::to_bits);
        if let Some(t) = &self.early_tol {
            t.store(bits, Ordering::Relaxed);
            return;
        }
        if bits == 0 {
            return;
        }
        let tol = Arc::new(AtomicU64::new(bits));
        let seen = Arc::clone(&tol);
        self.solver
            .set_termination_callback(move |info: &DefaultInfo<f64>| {
                let bits = seen.load(Ordering::Relaxed);
                bits != 0
                    && info.iterations >= EARLY_MIN_ITER
                    && info.res_primal <= f64::from_bits(bits)
            });
        self.early_tol = Some(tol);
    }

    /// Solve for the state `x0`. `guess` (stage-major `N*m`) is the proximity target;
    /// `bound` the cost-decrease bound on the full cost (ignored without a decrease cone).
    /// On success the plan is written to `plan_out`.
    pub fn solve(
        &mut self,
        x0: &[f64],
        guess: &[f64],
        bound: Option<f64>,
        plan_out: &mut [f64],
    ) -> ConicOutcome {
        let (n, m) = (self.n, self.m);
        let fail = ConicOutcome {
            solved: false,
            iterations: 0,
            solve_time_s: 0.0,
            objective: f64::INFINITY,
            early: false,
        };
        if x0.len() != n || guess.len() != self.horizon * m || plan_out.len() != self.horizon * m {
            return fail;
        }
        for (i, out) in self.ax0.iter_mut().enumerate() {
            *out = x0
                .iter()
                .enumerate()
                .map(|(l, xl)| self.a[(i, l)] * xl)
                .sum();
        }
        self.b[..n].copy_from_slice(&self.ax0);
        if let Some(r0) = self.dec_row {
            let c = match bound {
                Some(c) => c - quad_form(&self.q_cost, x0),
                None => 1e12,
            };
            let c = c - self.dec_margin * (1.0 + c.abs());
            if c.is_nan() || c < 0.0 {
                return fail;
            }
            self.b[r0] = c + 1.0;
            self.b[r0 + 1] = c - 1.0;
        }
        if self.solver.update_b(&self.b).is_err() {
            return fail;
        }
        if matches!(self.objective, Objective::Proximity) {
            for (qi, g) in self.q.iter_mut().zip(guess.iter()) {
                *qi = -g;
            }
            if self.solver.update_q(&self.q).is_err() {
                return fail;
            }
        }
        self.solver.solve();
        let sol = &self.solver.solution;
        let early = sol.status == SolverStatus::CallbackTerminated;
        let solved = early
            || matches!(
                sol.status,
                SolverStatus::Solved | SolverStatus::AlmostSolved
            );
        if solved {
            plan_out[..self.horizon * m].copy_from_slice(&sol.x[..self.horizon * m]);
        }
        ConicOutcome {
            solved,
            iterations: sol.iterations,
            solve_time_s: sol.solve_time,
            objective: sol.obj_val,
            early,
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::examples::example1_problem;

    #[test]
    fn hand_computed_feasible_plan_satisfies_every_row() {
        // Example 1, classical, x0 = (1, 1): with a_k the first state, a_{k+1} = 2a_k -
        // 0.96a_{k-1} + u_k, the plan u = (-0.5, -0.2, 0.5, u3, u4) with u3, u4 solving
        // a_4 = a_5 = 0 by hand is feasible; its slack s = b - Az must lie in the cones.
        let p = example1_problem(false).unwrap();
        let spec = ConicSpec {
            objective: Objective::Cost { cost_stages: 5 },
            decrease: false,
            stay_in_set_from: None,
            max_iter: 100,
            accuracy: Accuracy::Exact,
        };
        let mut s = ConicMpc::new(&p.model, &p.cost, &p.bounds, &p.terminal, 5, spec).unwrap();
        let mut plan = vec![0.0; 5];
        let _ = s.solve(&[1.0, 1.0], &[0.0; 5], None, &mut plan);
        let a1 = 1.04 - 0.5;
        let a2 = 2.0 * a1 - 0.96 - 0.2;
        let a3 = 2.0 * a2 - 0.96 * a1 + 0.5;
        let u = [-0.5, -0.2, 0.5, -(2.0 * a3 - 0.96 * a2), 0.96 * a3];
        let mut st = vec![0.0; 12];
        assert!(p.evaluate(&[1.0, 1.0], &u, &mut st).feasible);
        let mut z: Vec<f64> = u.to_vec();
        z.extend_from_slice(&st[2..]);
        let mut r = s.b.clone();
        let a = &s.a_csc;
        for (c, zc) in z.iter().enumerate().take(a.n) {
            for idx in a.colptr[c]..a.colptr[c + 1] {
                r[a.rowval[idx]] -= a.nzval[idx] * zc;
            }
        }
        assert_eq!(s.cones.len(), 2);
        assert!(r[..12].iter().all(|v| v.abs() < 1e-12), "zero cone {r:?}");
        assert!(
            r[12..].iter().all(|v| *v >= -1e-12),
            "non-negative cone {r:?}"
        );
    }
}
