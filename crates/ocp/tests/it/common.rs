//! Seeded random data, random instances and the clarabel oracle on the same QP
//! (shared with `benches/riccati.rs`).
#![allow(dead_code)]

use feasible_ocp::Problem;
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

pub use feasible_ocp::oracle::{OracleAnswer, Verdict};

/// Solves the case with clarabel (`feasible_ocp::oracle`, the conic form of the same QP).
pub fn clarabel_solve(case: &Case) -> OracleAnswer {
    let data = feasible_ocp::oracle::Data {
        x0: &case.x0,
        q_lin: &case.q_lin,
        r_lin: &case.r_lin,
        decrease_bound: case.decrease_bound,
    };
    let ans = feasible_ocp::oracle::solve_problem(&case.prob, data).unwrap();
    if std::env::var("OCP_DEBUG_CLARABEL").is_ok() && ans.verdict == Verdict::Other {
        eprintln!(
            "clarabel {:?} after {} iterations",
            ans.status, ans.iterations
        );
    }
    ans
}
