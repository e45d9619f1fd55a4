//! The same QP solved by clarabel, a general conic interior-point solver: the oracle the
//! structure-exploiting solver is tested against, and `feasible qp --solver clarabel`.
//!
//! Decision `z = (u_0..u_{N-1}, x_1..x_N)`; a zero cone for the dynamics (and `x_N = 0`),
//! a non-negative cone for the finite bounds, second-order cones for the ellipsoid
//! `|U x_N| <= sqrt(alpha)` (`P_f = U'U`) and for the decrease
//! `|(2 S z, c' - 1)| <= c' + 1` (`S` the stage-wise Cholesky factors of its weights).

use std::time::Instant;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::DMatrix;

use crate::error::OcpError;
use crate::instance::{Instance, Report, ReportStatus};
use crate::problem::{Decrease, Problem, Terminal};

/// How clarabel ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Solved to its tolerance.
    Solved,
    /// Primal infeasible (a certificate).
    Infeasible,
    /// Anything else (iteration cap, numerical trouble, almost-solved).
    Other,
}

/// Clarabel's answer to one problem.
#[derive(Debug, Clone, PartialEq)]
pub struct OracleAnswer {
    /// The verdict.
    pub verdict: Verdict,
    /// clarabel's own status, for messages.
    pub status: SolverStatus,
    /// The objective including the constant `x_0'Q_0 x_0 + q_0'x_0`.
    pub objective: f64,
    /// `z = (u_0..u_{N-1}, x_1..x_N)`.
    pub z: Vec<f64>,
    /// clarabel's own solve time (excludes the set-up), seconds.
    pub solve_time_s: f64,
    /// Interior-point iterations.
    pub iterations: u32,
}

/// The linear terms and decrease bound of one solve, as [`crate::Solver`] takes them.
#[derive(Debug, Clone, Copy)]
pub struct Data<'a> {
    /// `x_0`, `n` entries.
    pub x0: &'a [f64],
    /// `q_0..q_N`, `(N + 1) n` entries.
    pub q_lin: &'a [f64],
    /// `r_0..r_{N-1}`, `N m` entries.
    pub r_lin: &'a [f64],
    /// The decrease bound `c` (ignored without a decrease constraint).
    pub decrease_bound: f64,
}

/// Solves `problem` with clarabel at tight tolerances (1e-9 on gap and feasibility).
///
/// # Errors
/// [`OcpError`] when the data do not fit the problem's sizes, a terminal or decrease
/// weight has no Cholesky factor, or clarabel refuses the assembled problem.
pub fn solve_problem(problem: &Problem, data: Data<'_>) -> Result<OracleAnswer, OcpError> {
    let (n, m, nn) = (problem.n(), problem.m(), problem.horizon);
    for (name, len, want) in [
        ("x0", data.x0.len(), n),
        ("q", data.q_lin.len(), (nn + 1) * n),
        ("r", data.r_lin.len(), nn * m),
    ] {
        if len != want {
            return Err(OcpError::field(
                name,
                format!("needs {want} entries, has {len}"),
            ));
        }
    }
    let conic = Conic::build(problem, data)?;
    let settings = DefaultSettings::<f64> {
        verbose: false,
        tol_gap_abs: 1e-9,
        tol_gap_rel: 1e-9,
        tol_feas: 1e-9,
        max_iter: 200,
        ..DefaultSettings::default()
    };
    let pm = csc(conic.nz, conic.nz, conic.p_trip);
    let am = csc(conic.rows, conic.nz, conic.a_trip);
    let mut solver = DefaultSolver::new(&pm, &conic.q, &am, &conic.b, &conic.cones, settings)
        .map_err(|e| OcpError::field("problem", format!("clarabel refuses it: {e}")))?;
    solver.solve();
    let sol = &solver.solution;
    let verdict = match sol.status {
        SolverStatus::Solved => Verdict::Solved,
        SolverStatus::PrimalInfeasible => Verdict::Infeasible,
        _ => Verdict::Other,
    };
    Ok(OracleAnswer {
        verdict,
        status: sol.status,
        objective: sol.obj_val + conic.constant,
        z: sol.x.clone(),
        solve_time_s: sol.solve_time,
        iterations: sol.iterations,
    })
}

/// Solves one instance with clarabel and reports it as [`crate::solve_instance`] does
/// (`solve_us` is the wall time of set-up and solve).
///
/// # Errors
/// [`OcpError`] naming the field of an ill-posed instance.
pub fn solve_with_clarabel(instance: &Instance) -> Result<Report, OcpError> {
    let problem = instance.to_problem()?;
    let (n, m, nn) = (problem.n(), problem.m(), problem.horizon);
    let q_lin = vec![0.0; (nn + 1) * n];
    let r_lin = vec![0.0; nn * m];
    let data = Data {
        x0: &instance.x0,
        q_lin: &q_lin,
        r_lin: &r_lin,
        decrease_bound: f64::INFINITY,
    };
    let t0 = Instant::now();
    let ans = solve_problem(&problem, data)?;
    let solve_us = t0.elapsed().as_secs_f64() * 1e6;
    let status = match ans.verdict {
        Verdict::Solved => ReportStatus::Solved,
        Verdict::Infeasible => ReportStatus::Infeasible,
        Verdict::Other => ReportStatus::MaxIterations,
    };
    let (u_part, x_part) = ans.z.split_at(nn * m);
    let u = u_part.chunks(m).map(<[f64]>::to_vec).collect();
    let mut x = vec![instance.x0.clone()];
    x.extend(x_part.chunks(n).map(<[f64]>::to_vec));
    Ok(Report {
        status,
        objective: ans.objective,
        u,
        x,
        iterations: ans.iterations as usize,
        solve_us,
    })
}

/// The conic form `min z'Pz/2 + q'z + constant` s.t. `b - A z` in the cones.
struct Conic {
    nz: usize,
    rows: usize,
    p_trip: Vec<(usize, usize, f64)>,
    q: Vec<f64>,
    constant: f64,
    a_trip: Vec<(usize, usize, f64)>,
    b: Vec<f64>,
    cones: Vec<SupportedConeT<f64>>,
}

impl Conic {
    fn build(p: &Problem, data: Data<'_>) -> Result<Self, OcpError> {
        let (n, m, nn) = (p.n(), p.m(), p.horizon);
        let mut c = Self {
            nz: nn * (n + m),
            rows: 0,
            p_trip: Vec::new(),
            q: vec![0.0; nn * (n + m)],
            constant: quadratic(&p.state_weight[0], data.x0) + dot(&data.q_lin[..n], data.x0),
            a_trip: Vec::new(),
            b: Vec::new(),
            cones: Vec::new(),
        };
        c.objective(p, data);
        c.dynamics(p, data.x0);
        c.boxes(p);
        if let Terminal::Ellipsoid { p_f, alpha } = &p.terminal {
            c.ellipsoid(p, p_f, *alpha)?;
        }
        if let Some(d) = &p.decrease {
            c.decrease(p, d, data)?;
        }
        c.a_trip.retain(|t| t.2 != 0.0);
        Ok(c)
    }

    fn ui(p: &Problem, k: usize, j: usize) -> usize {
        k * p.m() + j
    }

    fn xi(p: &Problem, k: usize, j: usize) -> usize {
        p.horizon * p.m() + (k - 1) * p.n() + j
    }

    fn objective(&mut self, p: &Problem, data: Data<'_>) {
        let (n, m, nn) = (p.n(), p.m(), p.horizon);
        for k in 0..nn {
            for i in 0..m {
                for j in i..m {
                    let w = 2.0 * p.input_weight[k][(i, j)];
                    self.p_trip.push((Self::ui(p, k, i), Self::ui(p, k, j), w));
                }
                self.q[Self::ui(p, k, i)] = data.r_lin[k * m + i];
            }
        }
        for k in 1..=nn {
            for i in 0..n {
                for j in i..n {
                    let w = 2.0 * p.state_weight[k][(i, j)];
                    self.p_trip.push((Self::xi(p, k, i), Self::xi(p, k, j), w));
                }
                self.q[Self::xi(p, k, i)] = data.q_lin[k * n + i];
            }
        }
    }

    fn dynamics(&mut self, p: &Problem, x0: &[f64]) {
        let (n, m, nn) = (p.n(), p.m(), p.horizon);
        for k in 0..nn {
            for i in 0..n {
                let row = self.rows;
                self.a_trip.push((row, Self::xi(p, k + 1, i), 1.0));
                if k > 0 {
                    for j in 0..n {
                        self.a_trip.push((row, Self::xi(p, k, j), -p.a[(i, j)]));
                    }
                }
                for j in 0..m {
                    self.a_trip.push((row, Self::ui(p, k, j), -p.b[(i, j)]));
                }
                let rhs = if k == 0 {
                    (0..n).map(|j| p.a[(i, j)] * x0[j]).sum()
                } else {
                    0.0
                };
                self.b.push(rhs);
                self.rows += 1;
            }
        }
        let mut zero = nn * n;
        if p.terminal == Terminal::Equality {
            for i in 0..n {
                self.a_trip.push((self.rows, Self::xi(p, nn, i), 1.0));
                self.b.push(0.0);
                self.rows += 1;
            }
            zero += n;
        }
        self.cones.push(SupportedConeT::ZeroConeT(zero));
    }

    fn boxes(&mut self, p: &Problem) {
        let mut count = 0;
        let mut bound = |c: &mut Self, col: usize, lo: f64, hi: f64| {
            if lo.is_finite() {
                c.a_trip.push((c.rows, col, -1.0));
                c.b.push(-lo);
                c.rows += 1;
                count += 1;
            }
            if hi.is_finite() {
                c.a_trip.push((c.rows, col, 1.0));
                c.b.push(hi);
                c.rows += 1;
                count += 1;
            }
        };
        for k in 0..p.horizon {
            for j in 0..p.m() {
                bound(self, Self::ui(p, k, j), p.u_min[j], p.u_max[j]);
            }
        }
        for k in 1..=p.horizon {
            for j in 0..p.n() {
                bound(self, Self::xi(p, k, j), p.x_min[j], p.x_max[j]);
            }
        }
        if count > 0 {
            self.cones.push(SupportedConeT::NonnegativeConeT(count));
        }
    }

    fn ellipsoid(&mut self, p: &Problem, p_f: &DMatrix<f64>, alpha: f64) -> Result<(), OcpError> {
        let n = p.n();
        let u = upper_factor(p_f, "terminal.P")?;
        self.b.push(alpha.sqrt());
        self.rows += 1;
        for i in 0..n {
            for j in 0..n {
                self.a_trip
                    .push((self.rows, Self::xi(p, p.horizon, j), -u[(i, j)]));
            }
            self.b.push(0.0);
            self.rows += 1;
        }
        self.cones.push(SupportedConeT::SecondOrderConeT(n + 1));
        Ok(())
    }

    fn decrease(&mut self, p: &Problem, d: &Decrease, data: Data<'_>) -> Result<(), OcpError> {
        let (n, m, nn) = (p.n(), p.m(), p.horizon);
        let cp = data.decrease_bound - quadratic(&d.q, data.x0);
        self.b.push(cp + 1.0);
        self.b.push(cp - 1.0);
        self.rows += 2;
        let ur = upper_factor(&d.r, "decrease.R")?;
        let uq = upper_factor(&d.q, "decrease.Q")?;
        let up = upper_factor(&d.p, "decrease.P")?;
        for k in 0..nn {
            for i in 0..m {
                for j in 0..m {
                    self.a_trip
                        .push((self.rows, Self::ui(p, k, j), -2.0 * ur[(i, j)]));
                }
                self.b.push(0.0);
                self.rows += 1;
            }
        }
        for k in 1..=nn {
            let u = if k == nn { &up } else { &uq };
            for i in 0..n {
                for j in 0..n {
                    self.a_trip
                        .push((self.rows, Self::xi(p, k, j), -2.0 * u[(i, j)]));
                }
                self.b.push(0.0);
                self.rows += 1;
            }
        }
        self.cones
            .push(SupportedConeT::SecondOrderConeT(2 + self.nz));
        Ok(())
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn quadratic(w: &DMatrix<f64>, x: &[f64]) -> f64 {
    let n = x.len();
    (0..n)
        .map(|i| (0..n).map(|j| x[i] * w[(i, j)] * x[j]).sum::<f64>())
        .sum()
}

/// Upper factor `U` with `M = U'U`.
fn upper_factor(m: &DMatrix<f64>, field: &str) -> Result<DMatrix<f64>, OcpError> {
    m.clone()
        .cholesky()
        .map(|c| c.l().transpose())
        .ok_or_else(|| OcpError::NotDefinite {
            field: field.into(),
            kind: "definite",
        })
}

/// Compressed sparse columns from triplets; duplicates are summed.
fn csc(rows: usize, cols: usize, mut trip: Vec<(usize, usize, f64)>) -> CscMatrix<f64> {
    trip.sort_by_key(|t| (t.1, t.0));
    let mut colptr = vec![0usize; cols + 1];
    let mut rowval = Vec::with_capacity(trip.len());
    let mut nzval: Vec<f64> = Vec::with_capacity(trip.len());
    let mut last = None;
    for (r, c, v) in trip {
        if last == Some((r, c)) {
            if let Some(z) = nzval.last_mut() {
                *z += v;
            }
            continue;
        }
        last = Some((r, c));
        colptr[c + 1] += 1;
        rowval.push(r);
        nzval.push(v);
    }
    for c in 0..cols {
        colptr[c + 1] += colptr[c];
    }
    CscMatrix::new(rows, cols, colptr, rowval, nzval)
}
