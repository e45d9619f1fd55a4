//! Seeded random data, random instances and the clarabel formulation of the same QP
//! (shared with `benches/riccati.rs`).
#![allow(dead_code)]

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use feasible_ocp::{Decrease, Problem, Terminal};
use nalgebra::DMatrix;

/// SplitMix64: a small, seedable, well-mixed generator (Vigna), enough for test data.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    pub fn int(&mut self, lo: usize, hi_incl: usize) -> usize {
        lo + (self.next_u64() % (hi_incl - lo + 1) as u64) as usize
    }

    /// Standard normal (Box-Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = self.uniform().max(1e-300);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }

    pub fn matrix(&mut self, r: usize, c: usize) -> DMatrix<f64> {
        DMatrix::from_fn(r, c, |_, _| self.normal())
    }

    /// `G G' / n + shift I`: positive definite for `shift > 0`.
    pub fn spd(&mut self, n: usize, shift: f64) -> DMatrix<f64> {
        let g = self.matrix(n, n);
        let mut s = &g * g.transpose() / n as f64;
        for i in 0..n {
            s[(i, i)] += shift;
        }
        s
    }
}

/// A test case: the problem, the initial state, optional linear terms and decrease bound.
pub struct Case {
    pub prob: Problem,
    pub x0: Vec<f64>,
    pub q_lin: Vec<f64>,
    pub r_lin: Vec<f64>,
    pub decrease_bound: f64,
}

/// Random dynamics and cost for `(n, m, N)`: `A` near a stable rotation-free contraction
/// with a random part, `B` Gaussian, `Q, R` positive definite, `P = 2 Q`.
pub fn random_problem(rng: &mut Rng, n: usize, m: usize, horizon: usize) -> Problem {
    let mut a = rng.matrix(n, n) * (0.4 / (n as f64).sqrt());
    for i in 0..n {
        a[(i, i)] += 0.95;
    }
    let b = rng.matrix(n, m);
    let q = rng.spd(n, 0.1);
    let r = rng.spd(m, 0.1);
    let p = &q * 2.0;
    Problem::new(a, b, horizon, &q, &r, &p)
}

pub fn plain_case(prob: Problem, x0: Vec<f64>) -> Case {
    let (n, m, nn) = (prob.n(), prob.m(), prob.horizon);
    Case {
        prob,
        x0,
        q_lin: vec![0.0; (nn + 1) * n],
        r_lin: vec![0.0; nn * m],
        decrease_bound: f64::INFINITY,
    }
}

/// How clarabel ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Verdict {
    Solved,
    Infeasible,
    Other,
}

/// Clarabel's answer: verdict, objective (with the constant), `u_0`, and the full `z`.
pub struct OracleAnswer {
    pub verdict: Verdict,
    pub objective: f64,
    pub z: Vec<f64>,
    /// clarabel's own solve time (excludes the set-up) and iterations.
    pub solve_time_s: f64,
    pub iterations: u32,
}

fn csc(rows: usize, cols: usize, trip: &mut [(usize, usize, f64)]) -> CscMatrix<f64> {
    trip.sort_by_key(|t| (t.1, t.0));
    let mut colptr = vec![0usize; cols + 1];
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    let mut last = None;
    for &(r, c, v) in trip.iter() {
        if last == Some((r, c)) {
            *nzval.last_mut().unwrap() += v;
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

/// Upper factor `U` with `M = U'U`.
fn upper_factor(m: &DMatrix<f64>) -> DMatrix<f64> {
    m.clone().cholesky().unwrap().l().transpose()
}

/// Solves the case with clarabel: decision `(u_0..u_{N-1}, x_1..x_N)`, zero cone for the
/// dynamics (and `x_N = 0`), non-negative cone for the boxes, second-order cones for the
/// ellipsoid `|U x_N| <= sqrt(alpha)` and the decrease `|(2 S z, c' - 1)| <= c' + 1`.
pub fn clarabel_solve(case: &Case) -> OracleAnswer {
    let p = &case.prob;
    let (n, m, nn) = (p.n(), p.m(), p.horizon);
    let nz = nn * (n + m);
    let ui = |k: usize, j: usize| k * m + j;
    let xi = |k: usize, j: usize| nn * m + (k - 1) * n + j;
    let mut ptrip = Vec::new();
    let mut q = vec![0.0; nz];
    for k in 0..nn {
        for i in 0..m {
            for j in i..m {
                ptrip.push((ui(k, i), ui(k, j), 2.0 * p.input_weight[k][(i, j)]));
            }
            q[ui(k, i)] = case.r_lin[k * m + i];
        }
    }
    for k in 1..=nn {
        for i in 0..n {
            for j in i..n {
                ptrip.push((xi(k, i), xi(k, j), 2.0 * p.state_weight[k][(i, j)]));
            }
            q[xi(k, i)] = case.q_lin[k * n + i];
        }
    }
    let x0 = &case.x0;
    let constant = (0..n)
        .map(|i| {
            (0..n)
                .map(|j| x0[i] * p.state_weight[0][(i, j)] * x0[j])
                .sum::<f64>()
                + case.q_lin[i] * x0[i]
        })
        .sum::<f64>();
    let mut trip = Vec::new();
    let mut b = Vec::new();
    let mut cones = Vec::new();
    let mut row = 0;
    for k in 0..nn {
        for i in 0..n {
            trip.push((row, xi(k + 1, i), 1.0));
            if k > 0 {
                for j in 0..n {
                    trip.push((row, xi(k, j), -p.a[(i, j)]));
                }
            }
            for j in 0..m {
                trip.push((row, ui(k, j), -p.b[(i, j)]));
            }
            b.push(if k == 0 {
                (0..n).map(|j| p.a[(i, j)] * x0[j]).sum()
            } else {
                0.0
            });
            row += 1;
        }
    }
    let mut nzero = nn * n;
    if p.terminal == Terminal::Equality {
        for i in 0..n {
            trip.push((row, xi(nn, i), 1.0));
            b.push(0.0);
            row += 1;
        }
        nzero += n;
    }
    cones.push(SupportedConeT::ZeroConeT(nzero));
    let mut nnn = 0;
    let mut boxes =
        |trip: &mut Vec<_>, b: &mut Vec<f64>, row: &mut usize, col: usize, lo: f64, hi: f64| {
            if lo.is_finite() {
                trip.push((*row, col, -1.0));
                b.push(-lo);
                *row += 1;
                nnn += 1;
            }
            if hi.is_finite() {
                trip.push((*row, col, 1.0));
                b.push(hi);
                *row += 1;
                nnn += 1;
            }
        };
    for k in 0..nn {
        for j in 0..m {
            boxes(
                &mut trip,
                &mut b,
                &mut row,
                ui(k, j),
                p.u_min[j],
                p.u_max[j],
            );
        }
    }
    for k in 1..=nn {
        for j in 0..n {
            boxes(
                &mut trip,
                &mut b,
                &mut row,
                xi(k, j),
                p.x_min[j],
                p.x_max[j],
            );
        }
    }
    if nnn > 0 {
        cones.push(SupportedConeT::NonnegativeConeT(nnn));
    }
    if let Terminal::Ellipsoid { p_f, alpha } = &p.terminal {
        let u = upper_factor(p_f);
        b.push(alpha.sqrt());
        row += 1;
        for i in 0..n {
            for j in 0..n {
                if u[(i, j)] != 0.0 {
                    trip.push((row, xi(nn, j), -u[(i, j)]));
                }
            }
            b.push(0.0);
            row += 1;
        }
        cones.push(SupportedConeT::SecondOrderConeT(n + 1));
    }
    if let Some(Decrease {
        q: qd,
        r: rd,
        p: pd,
    }) = &p.decrease
    {
        let c0: f64 = (0..n)
            .map(|i| (0..n).map(|j| x0[i] * qd[(i, j)] * x0[j]).sum::<f64>())
            .sum();
        let cp = case.decrease_bound - c0;
        b.push(cp + 1.0);
        b.push(cp - 1.0);
        row += 2;
        let (ur, uq, up) = (upper_factor(rd), upper_factor(qd), upper_factor(pd));
        for k in 0..nn {
            for i in 0..m {
                for j in 0..m {
                    trip.push((row, ui(k, j), -2.0 * ur[(i, j)]));
                }
                b.push(0.0);
                row += 1;
            }
        }
        for k in 1..=nn {
            let u = if k == nn { &up } else { &uq };
            for i in 0..n {
                for j in 0..n {
                    trip.push((row, xi(k, j), -2.0 * u[(i, j)]));
                }
                b.push(0.0);
                row += 1;
            }
        }
        cones.push(SupportedConeT::SecondOrderConeT(2 + nz));
    }
    trip.retain(|t| t.2 != 0.0);
    let pm = csc(nz, nz, &mut ptrip);
    let am = csc(row, nz, &mut trip);
    let settings = DefaultSettings::<f64> {
        verbose: false,
        tol_gap_abs: 1e-9,
        tol_gap_rel: 1e-9,
        tol_feas: 1e-9,
        max_iter: 200,
        ..DefaultSettings::default()
    };
    let mut solver = DefaultSolver::new(&pm, &q, &am, &b, &cones, settings).unwrap();
    solver.solve();
    let sol = &solver.solution;
    let verdict = match sol.status {
        SolverStatus::Solved => Verdict::Solved,
        SolverStatus::PrimalInfeasible => Verdict::Infeasible,
        _ => Verdict::Other,
    };
    if std::env::var("OCP_DEBUG_CLARABEL").is_ok() && verdict == Verdict::Other {
        eprintln!(
            "clarabel {:?} after {} iterations",
            sol.status, sol.iterations
        );
    }
    OracleAnswer {
        verdict,
        objective: sol.obj_val + constant,
        z: sol.x.clone(),
        solve_time_s: sol.solve_time,
        iterations: sol.iterations,
    }
}
