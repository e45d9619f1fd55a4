//! The tracking problem as one conic program for clarabel.
//!
//! Decision vector `z = (v_0..v_{N-1}, x_1..x_N, q_s)`: the joint accelerations of the plan,
//! the predicted states and the artificial steady state `x_s = (q_s, 0)`. Objective (the
//! plan's cost `phi`, up to the constant `x_0'Qx_0 + q_t'Tq_t`):
//!
//! ```text
//! sum_{j<N} (x_j - S q_s)'Q(x_j - S q_s) + v_j'R v_j + (x_N - S q_s)'P(x_N - S q_s) + (q_s - q_t)'T(q_s - q_t)
//! ```
//!
//! with `S = [I; 0]`. Rows, in clarabel's `s = b - A z in K`:
//! * zero cone: the dynamics `x_{j+1} = A x_j + B v_j` (`A x_0` sits in `b`);
//! * non-negative cone: the state box of `x_1..x_N`, the acceleration box, the box of
//!   admissible steady states, and the torque polytope of every input
//!   `lo_j <= M v_j <= hi_j`, `M` the mass matrix at the measured state (its blocks are
//!   rewritten in place at every solve): exact for the input applied, an estimate with a
//!   margin for the later ones;
//! * one second-order cone: the terminal ellipsoid `||L'(x_N - S q_s)|| <= sqrt(alpha)`
//!   around the steady state (`P = L L'`).
//!
//! The solver is built once with every structural entry present (the `M` block with
//! placeholders); a solve rewrites `b`, `q` and the `M` block (`update_b`, `update_q`,
//! `update_A`), so clarabel keeps its KKT pattern and symbolic factorisation.
//!
//! Box rows are tightened by [`ROW_MARGIN`] of their width so that the interior-point
//! solution, rolled out again on the model by the controller, passes the exact check.

use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::DMatrix;

use crate::error::MpcError;
use crate::qp::csc_from_triplets;

/// Relative tightening of the solver's box rows and ellipsoid radius (the exact check is
/// at `CHECK_TOL`; an interior-point solution at tolerance 1e-8 is inside by far more).
pub const ROW_MARGIN: f64 = 1e-6;

/// The tightening of a fast solve (tolerances 1e-5 instead of 1e-8, no iterative
/// refinement): 1e-3 of each row's width, so that its less accurate solution still passes
/// the exact check once rolled out; one that does not is solved again exactly.
pub const FAST_MARGIN: f64 = 1e-3;

/// The data the conic program is built from (all absolute coordinates).
pub(crate) struct QpData<'a> {
    pub dof: usize,
    pub horizon: usize,
    pub a: &'a DMatrix<f64>,
    pub b: &'a DMatrix<f64>,
    pub q: &'a DMatrix<f64>,
    pub r: &'a DMatrix<f64>,
    pub p: &'a DMatrix<f64>,
    pub t: &'a DMatrix<f64>,
    /// Cholesky factor of `P` (lower), for the terminal cone.
    pub l: &'a DMatrix<f64>,
    pub alpha: f64,
    pub x_min: &'a [f64],
    pub x_max: &'a [f64],
    pub v_max: &'a [f64],
    pub qs_min: &'a [f64],
    pub qs_max: &'a [f64],
    pub max_iter: u32,
}

/// The torque polytopes of a solve: `lo0 <= m v_0 <= hi0`, `lo <= m v_j <= hi` (`j >= 1`).
#[derive(Clone, Copy)]
pub(crate) struct PolyRef<'a> {
    pub m: &'a DMatrix<f64>,
    pub lo0: &'a [f64],
    pub hi0: &'a [f64],
    pub lo: &'a [f64],
    pub hi: &'a [f64],
}

/// What a solve produced.
#[derive(Debug, Clone, Copy)]
pub(crate) struct QpOutcome {
    pub solved: bool,
    pub iterations: u32,
    pub solve_time_s: f64,
}

/// The tracking conic program, built once.
pub(crate) struct TrackingQp {
    solver: DefaultSolver<f64>,
    dof: usize,
    horizon: usize,
    /// `A` of the dynamics (for `A x_0` in `b`).
    a: DMatrix<f64>,
    /// `2 S'Q` (`m x n`): the linear term of `q_s` from the stage `j = 0`.
    sq2: DMatrix<f64>,
    /// `2 T`.
    t2: DMatrix<f64>,
    b: Vec<f64>,
    q_lin: Vec<f64>,
    a_nz: Vec<f64>,
    /// Where the `M` block's entries sit in `a_nz`: `(+M rows, -M rows)`, row-major `m x m`.
    m_index: Vec<(usize, usize)>,
    /// First row of the polytope (upper rows; the lower ones follow).
    poly_row: usize,
    /// Box rows: `(row, bound, width)`, written as `bound - margin * width`.
    box_rows: Vec<(usize, f64, f64)>,
    /// The terminal cone's radius row and `sqrt(alpha)`.
    radius: (usize, f64),
    /// Whether the solver's settings are the fast ones.
    fast: bool,
    exact_settings: DefaultSettings<f64>,
}

impl TrackingQp {
    pub(crate) fn new(d: &QpData<'_>) -> Result<Self, MpcError> {
        let (m, nn) = (d.dof, 2 * d.dof);
        let h = d.horizon;
        let iv = |j: usize, i: usize| j * m + i;
        let ix = |j: usize, i: usize| h * m + (j - 1) * nn + i; // j = 1..=N
        let iqs = |i: usize| h * m + h * nn + i;
        let nz = h * m + h * nn + m;

        // Objective, upper triangle, 2x the quadratic form.
        let mut pt: Vec<(usize, usize, f64)> = Vec::new();
        let add_block = |r0: &dyn Fn(usize) -> usize,
                         c0: &dyn Fn(usize) -> usize,
                         w: &DMatrix<f64>,
                         scale: f64,
                         pt: &mut Vec<(usize, usize, f64)>| {
            for i in 0..w.nrows() {
                for k in 0..w.ncols() {
                    let (r, c) = (r0(i), c0(k));
                    let v = scale * w[(i, k)];
                    if r <= c && v != 0.0 {
                        pt.push((r, c, v));
                    }
                }
            }
        };
        for j in 0..h {
            add_block(&|i| iv(j, i), &|k| iv(j, k), d.r, 2.0, &mut pt);
        }
        let qs_cols = |w: &DMatrix<f64>| w.columns(0, m).into_owned();
        for j in 1..=h {
            let w = if j == h { d.p } else { d.q };
            add_block(&|i| ix(j, i), &|k| ix(j, k), w, 2.0, &mut pt);
            // Cross term x_j - q_s: -2 W S.
            add_block(&|i| ix(j, i), &iqs, &qs_cols(w), -2.0, &mut pt);
        }
        let sqs = d.q.view((0, 0), (m, m)).into_owned();
        let sps = d.p.view((0, 0), (m, m)).into_owned();
        let hqs = &sqs * (h as f64) + &sps + d.t;
        add_block(&iqs, &iqs, &hqs, 2.0, &mut pt);
        let pm = csc_from_triplets(nz, nz, &pt);

        // Constraints.
        let mut at: Vec<(usize, usize, f64)> = Vec::new();
        let mut b: Vec<f64> = Vec::new();
        let mut cones: Vec<SupportedConeT<f64>> = Vec::new();
        let mut row = 0usize;
        // Dynamics.
        for j in 0..h {
            for i in 0..nn {
                let r = row + j * nn + i;
                at.push((r, ix(j + 1, i), 1.0));
                if j >= 1 {
                    for k in 0..nn {
                        let v = d.a[(i, k)];
                        if v != 0.0 {
                            at.push((r, ix(j, k), -v));
                        }
                    }
                }
                for k in 0..m {
                    let v = d.b[(i, k)];
                    if v != 0.0 {
                        at.push((r, iv(j, k), -v));
                    }
                }
                b.push(0.0);
            }
        }
        row += h * nn;
        cones.push(SupportedConeT::ZeroConeT(h * nn));
        let nonneg_start = row;
        let mut box_rows = Vec::new();
        // State box.
        for j in 1..=h {
            for i in 0..nn {
                let width = (d.x_max[i] - d.x_min[i]).abs().min(1e6);
                at.push((row, ix(j, i), 1.0));
                box_rows.push((row, d.x_max[i], width));
                b.push(0.0);
                row += 1;
                at.push((row, ix(j, i), -1.0));
                box_rows.push((row, -d.x_min[i], width));
                b.push(0.0);
                row += 1;
            }
        }
        // Acceleration box.
        for j in 0..h {
            for i in 0..m {
                let width = 2.0 * d.v_max[i];
                at.push((row, iv(j, i), 1.0));
                box_rows.push((row, d.v_max[i], width));
                b.push(0.0);
                row += 1;
                at.push((row, iv(j, i), -1.0));
                box_rows.push((row, d.v_max[i], width));
                b.push(0.0);
                row += 1;
            }
        }
        // Admissible steady states.
        for i in 0..m {
            at.push((row, iqs(i), 1.0));
            b.push(d.qs_max[i]);
            row += 1;
            at.push((row, iqs(i), -1.0));
            b.push(-d.qs_min[i]);
            row += 1;
        }
        // Torque polytope of every input, 2m rows per stage: placeholders 1.0 (the mass
        // matrix at the measured state is written at each solve).
        let poly_row = row;
        for j in 0..h {
            let r0 = poly_row + 2 * m * j;
            for i in 0..m {
                for k in 0..m {
                    at.push((r0 + i, iv(j, k), 1.0));
                    at.push((r0 + m + i, iv(j, k), -1.0));
                }
            }
        }
        b.extend(std::iter::repeat_n(0.0, 2 * m * h));
        row += 2 * m * h;
        cones.push(SupportedConeT::NonnegativeConeT(row - nonneg_start));
        // Terminal ellipsoid: s = (sqrt(alpha), L'(x_N - S q_s)).
        let radius = (row, d.alpha.sqrt());
        b.push(0.0);
        row += 1;
        let lt = d.l.transpose();
        for i in 0..nn {
            for k in 0..nn {
                let v = lt[(i, k)];
                if v != 0.0 {
                    at.push((row + i, ix(h, k), -v));
                }
            }
            for k in 0..m {
                let v = lt[(i, k)];
                if v != 0.0 {
                    at.push((row + i, iqs(k), v));
                }
            }
            b.push(0.0);
        }
        row += nn;
        cones.push(SupportedConeT::SecondOrderConeT(nn + 1));
        let am = csc_from_triplets(row, nz, &at);
        let mut m_index = vec![(0usize, 0usize); h * m * m];
        for j in 0..h {
            let r0 = poly_row + 2 * m * j;
            for i in 0..m {
                for k in 0..m {
                    let col = iv(j, k);
                    let find = |r: usize| {
                        (am.colptr[col]..am.colptr[col + 1]).find(|&idx| am.rowval[idx] == r)
                    };
                    match (find(r0 + i), find(r0 + m + i)) {
                        (Some(p), Some(n)) => m_index[(j * m + i) * m + k] = (p, n),
                        _ => {
                            return Err(MpcError::Numerical {
                                what: "tracking QP set-up",
                                why: "torque polytope entry missing from the constraint matrix"
                                    .into(),
                            });
                        }
                    }
                }
            }
        }
        let settings = DefaultSettings::<f64> {
            verbose: false,
            presolve_enable: false,
            input_sparse_dropzeros: false,
            max_iter: d.max_iter.max(1),
            iterative_refinement_max_iter: 2,
            ..DefaultSettings::default()
        };
        let q_lin = vec![0.0; nz];
        let exact_settings = settings.clone();
        let solver = DefaultSolver::new(&pm, &q_lin, &am, &b, &cones, settings).map_err(|e| {
            MpcError::Numerical {
                what: "clarabel set-up (tracking)",
                why: format!("{e:?}"),
            }
        })?;
        let a_nz = am.nzval.clone();
        Ok(TrackingQp {
            solver,
            dof: m,
            horizon: h,
            a: d.a.clone(),
            sq2: d.q.rows(0, m).into_owned() * 2.0,
            t2: d.t * 2.0,
            b,
            q_lin,
            a_nz,
            m_index,
            poly_row,
            box_rows,
            radius,
            fast: false,
            exact_settings,
        })
    }

    /// Switch between the exact and the fast settings (tolerances and refinement only, which
    /// clarabel allows to change on a built solver).
    fn use_fast(&mut self, fast: bool) -> bool {
        if fast == self.fast {
            return true;
        }
        let mut s = self.exact_settings.clone();
        if fast {
            s.tol_gap_abs = 1e-5;
            s.tol_gap_rel = 1e-5;
            s.tol_feas = 1e-6;
            s.iterative_refinement_enable = false;
        }
        let ok = self.solver.update_settings(s).is_ok();
        if ok {
            self.fast = fast;
        }
        ok
    }

    /// Solve from `x0` towards target `q_t` with the torque polytopes `lo0 <= M v_0 <= hi0`
    /// (the first input) and `lo <= M v_j <= hi` (the later ones), fast (tolerances 1e-5, rows tightened by [`FAST_MARGIN`]) or
    /// exact. On success `plan` (`N m`) and `qs` (`m`) hold the solution.
    pub(crate) fn solve(
        &mut self,
        x0: &[f64],
        q_t: &[f64],
        poly: PolyRef<'_>,
        fast: bool,
        plan: &mut [f64],
        qs: &mut [f64],
    ) -> QpOutcome {
        let (m, h) = (self.dof, self.horizon);
        let nn = 2 * m;
        let fail = QpOutcome {
            solved: false,
            iterations: 0,
            solve_time_s: 0.0,
        };
        // b: A x_0 in the first dynamics rows.
        for i in 0..nn {
            let mut s = 0.0;
            for k in 0..nn {
                s += self.a[(i, k)] * x0[k];
            }
            self.b[i] = s;
        }
        if !self.use_fast(fast) {
            return fail;
        }
        let margin = if fast { FAST_MARGIN } else { ROW_MARGIN };
        for &(r, bound, width) in &self.box_rows {
            self.b[r] = bound - margin * width;
        }
        self.b[self.radius.0] = self.radius.1 * (1.0 - margin);
        for j in 0..h {
            let (lo, hi) = if j == 0 {
                (poly.lo0, poly.hi0)
            } else {
                (poly.lo, poly.hi)
            };
            let r0 = self.poly_row + 2 * m * j;
            for i in 0..m {
                let width = (hi[i] - lo[i]).abs();
                let mg = margin * width.min(1e6);
                self.b[r0 + i] = hi[i] - mg;
                self.b[r0 + m + i] = -lo[i] - mg;
                for k in 0..m {
                    let (p, n) = self.m_index[(j * m + i) * m + k];
                    self.a_nz[p] = poly.m[(i, k)];
                    self.a_nz[n] = -poly.m[(i, k)];
                }
            }
        }
        // q: the linear terms of q_s, -2 S'Q x_0 - 2 T q_t.
        let off = h * m + h * nn;
        for i in 0..m {
            let mut s = 0.0;
            for k in 0..nn {
                s += self.sq2[(i, k)] * x0[k];
            }
            for k in 0..m {
                s += self.t2[(i, k)] * q_t[k];
            }
            self.q_lin[off + i] = -s;
        }
        if self.solver.update_b(&self.b).is_err()
            || self.solver.update_q(&self.q_lin).is_err()
            || self.solver.update_A(&self.a_nz).is_err()
        {
            return fail;
        }
        self.solver.solve();
        let sol = &self.solver.solution;
        let solved = matches!(
            sol.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        );
        if solved {
            plan[..h * m].copy_from_slice(&sol.x[..h * m]);
            qs[..m].copy_from_slice(&sol.x[off..off + m]);
        }
        QpOutcome {
            solved,
            iterations: sol.iterations,
            solve_time_s: sol.solve_time,
        }
    }
}
