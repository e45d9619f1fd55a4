//! The controller's recompute QP at the arm7 size: a random second-order model of the
//! arm's shape (`x = (q, qd)`, n = 14, m = 7, dt = 0.01), LQR terminal weight and
//! ellipsoid, the proximity objective `1/2 |u - u_guess|^2` over the inputs only, and the
//! cost-decrease row. Shared by `examples/recompute.rs` and the integration tests.
#![allow(dead_code)]

use feasible_ocp::{Decrease, Problem, Settings, Solver, Start, Status, Terminal};
use nalgebra::DMatrix;

use crate::common::Rng;

pub const N_Q: usize = 7;
pub const N_X: usize = 14;
pub const N_U: usize = 7;
pub const HORIZON: usize = 20;
pub const DT: f64 = 0.01;

/// The linearised model, its LQR data and the nominal MPC problem built on it.
pub struct Model {
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
    /// Stage weights of the controller's cost `x'Qx + u'Ru`.
    pub q: DMatrix<f64>,
    pub r: DMatrix<f64>,
    /// The LQR Riccati solution and gain `u = K x`.
    pub p: DMatrix<f64>,
    pub k: DMatrix<f64>,
    pub alpha: f64,
    pub u_max: f64,
    pub x_max: Vec<f64>,
}

/// One recompute: the state, the shifted plan and the decrease bound.
pub struct Recompute {
    pub x0: Vec<f64>,
    pub guess: Vec<f64>,
    pub bound: f64,
}

impl Model {
    /// `qdd = M^{-1}(u - G q - D qd)` with `M^{-1}` symmetric positive definite (eigenvalues
    /// in about [0.5, 5]), `G` symmetric with both signs (gravity about an upright pose
    /// makes some modes unstable), `D` a light damping; discretised with the exact
    /// double-integrator terms `dt^2/2` and `dt`.
    pub fn random(rng: &mut Rng) -> Self {
        let mi = rng.spd(N_Q, 0.5) * 1.5;
        let g = {
            let h = rng.matrix(N_Q, N_Q);
            (&h + h.transpose()) * 1.0
        };
        let d = DMatrix::identity(N_Q, N_Q) * 0.5;
        let kq = -(&mi * &g);
        let kd = -(&mi * &d);
        let mut a = DMatrix::identity(N_X, N_X);
        let h2 = 0.5 * DT * DT;
        a.view_mut((0, 0), (N_Q, N_Q))
            .copy_from(&(DMatrix::identity(N_Q, N_Q) + &kq * h2));
        a.view_mut((0, N_Q), (N_Q, N_Q))
            .copy_from(&(DMatrix::identity(N_Q, N_Q) * DT + &kd * h2));
        a.view_mut((N_Q, 0), (N_Q, N_Q)).copy_from(&(&kq * DT));
        a.view_mut((N_Q, N_Q), (N_Q, N_Q))
            .copy_from(&(DMatrix::identity(N_Q, N_Q) + &kd * DT));
        let mut b = DMatrix::zeros(N_X, N_U);
        b.view_mut((0, 0), (N_Q, N_U)).copy_from(&(&mi * h2));
        b.view_mut((N_Q, 0), (N_Q, N_U)).copy_from(&(&mi * DT));
        let mut q = DMatrix::identity(N_X, N_X);
        for i in 0..N_Q {
            q[(i, i)] = 100.0;
        }
        let r = DMatrix::identity(N_U, N_U) * 0.01;
        let (p, k) = dare(&a, &b, &q, &r);
        let u_max = 30.0;
        let mut x_max = vec![2.5; N_X];
        x_max[N_Q..].fill(4.0);
        // The largest level whose ellipsoid lies inside the boxes under u = K x: the
        // support function of {x'Px <= alpha} along a row c is sqrt(alpha c'P^{-1}c).
        let pinv = p
            .clone()
            .try_inverse()
            .unwrap_or_else(|| DMatrix::identity(N_X, N_X));
        let mut alpha = f64::INFINITY;
        for i in 0..N_X {
            alpha = alpha.min(x_max[i] * x_max[i] / pinv[(i, i)]);
        }
        for j in 0..N_U {
            let c = k.row(j).transpose();
            alpha = alpha.min(u_max * u_max / (c.transpose() * &pinv * &c)[(0, 0)]);
        }
        Self {
            a,
            b,
            q,
            r,
            p,
            k,
            alpha,
            u_max,
            x_max,
        }
    }

    fn boxed(&self, mut prob: Problem) -> Problem {
        prob.u_min = vec![-self.u_max; N_U];
        prob.u_max = vec![self.u_max; N_U];
        prob.x_min = self.x_max.iter().map(|v| -v).collect();
        prob.x_max.clone_from(&self.x_max);
        prob.terminal = Terminal::Ellipsoid {
            p_f: self.p.clone(),
            alpha: self.alpha,
        };
        prob
    }

    /// The nominal MPC problem `min sum x'Qx + u'Ru + x_N'P x_N` under the same constraints.
    pub fn nominal(&self) -> Problem {
        let prob = Problem::new(
            self.a.clone(),
            self.b.clone(),
            HORIZON,
            &self.q,
            &self.r,
            &self.p,
        );
        self.boxed(prob)
    }

    /// The recompute problem: `1/2 |u - u_guess|^2` (`R_k = I/2`, `Q_k = 0`; the linear
    /// terms `r_k = -u_guess_k` are set per solve) under the boxes, the ellipsoid and the
    /// decrease row with the controller's weights.
    pub fn recompute(&self) -> Problem {
        let z = DMatrix::zeros(N_X, N_X);
        let half = DMatrix::identity(N_U, N_U) * 0.5;
        let mut prob = Problem::new(self.a.clone(), self.b.clone(), HORIZON, &z, &half, &z);
        prob.decrease = Some(Decrease {
            q: self.q.clone(),
            r: self.r.clone(),
            p: self.p.clone(),
        });
        self.boxed(prob)
    }

    /// `x_1..x_N` of the inputs rolled out from `x0` (flat, stage-major, `x0` first).
    pub fn rollout(&self, x0: &[f64], u: &[f64], x: &mut [f64]) {
        x[..N_X].copy_from_slice(x0);
        for k in 0..HORIZON {
            for i in 0..N_X {
                let mut v = 0.0;
                for j in 0..N_X {
                    v += self.a[(i, j)] * x[k * N_X + j];
                }
                for j in 0..N_U {
                    v += self.b[(i, j)] * u[k * N_U + j];
                }
                x[(k + 1) * N_X + i] = v;
            }
        }
    }

    /// The controller's cost of the rolled-out states and inputs (`x_0` term included).
    pub fn cost(&self, x: &[f64], u: &[f64]) -> f64 {
        let quad = |m: &DMatrix<f64>, v: &[f64]| -> f64 {
            let d = m.nrows();
            (0..d)
                .map(|i| (0..d).map(|j| v[i] * m[(i, j)] * v[j]).sum::<f64>())
                .sum()
        };
        let mut c = 0.0;
        for k in 0..HORIZON {
            c += quad(&self.q, &x[k * N_X..(k + 1) * N_X])
                + quad(&self.r, &u[k * N_U..(k + 1) * N_U]);
        }
        c + quad(&self.p, &x[HORIZON * N_X..])
    }

    /// The controller's acceptance test of inputs `u` from `x0`: rolled out on the model,
    /// within the boxes (absolute tolerance `1e-9` of the bound), inside the ellipsoid and
    /// under the decrease bound (relative `1e-9`). `x` is scratch, `(N + 1) n`.
    pub fn feasible(&self, x0: &[f64], u: &[f64], bound: f64, x: &mut [f64]) -> bool {
        let tol = 1e-9;
        if u.iter().any(|v| v.abs() > self.u_max * (1.0 + tol)) {
            return false;
        }
        self.rollout(x0, u, x);
        for k in 1..=HORIZON {
            for i in 0..N_X {
                if x[k * N_X + i].abs() > self.x_max[i] * (1.0 + tol) {
                    return false;
                }
            }
        }
        let xn = &x[HORIZON * N_X..];
        let lvl: f64 = (0..N_X)
            .map(|i| {
                (0..N_X)
                    .map(|j| xn[i] * self.p[(i, j)] * xn[j])
                    .sum::<f64>()
            })
            .sum();
        lvl <= self.alpha * (1.0 + tol) && self.cost(x, u) <= bound + tol * (1.0 + bound.abs())
    }

    /// A recompute as the controller poses it: the previous optimal plan from a random
    /// state, one step on the model with a small disturbance, the plan shifted and closed
    /// by the local law, and the bound `c` a tenth of the way from the shifted plan's cost
    /// down to the optimum at the new state (so the shifted plan violates it slightly and
    /// a feasible plan exists). `None` when a nominal solve fails (a state outside the
    /// feasible set).
    pub fn recompute_case(&self, rng: &mut Rng, nominal: &mut Solver) -> Option<Recompute> {
        let mut x_prev = vec![0.0; N_X];
        for (i, v) in x_prev.iter_mut().enumerate() {
            *v = if i < N_Q { 0.4 } else { 0.8 } * rng.normal();
        }
        let out = nominal.solve(&x_prev, Start::Cold).ok()?;
        if out.status != Status::Solved {
            return None;
        }
        let plan = nominal.inputs().to_vec();
        let mut xs = vec![0.0; (HORIZON + 1) * N_X];
        self.rollout(&x_prev, &plan, &mut xs);
        let mut x0 = xs[N_X..2 * N_X].to_vec();
        for v in &mut x0 {
            *v += 1e-3 * rng.normal();
        }
        let mut guess = plan[N_U..].to_vec();
        let xn = &xs[HORIZON * N_X..];
        for j in 0..N_U {
            guess.push((0..N_X).map(|i| self.k[(j, i)] * xn[i]).sum());
        }
        self.rollout(&x0, &guess, &mut xs);
        let shifted = self.cost(&xs, &guess);
        let best = nominal.solve(&x0, Start::Cold).ok()?;
        if best.status != Status::Solved || best.objective >= shifted {
            return None;
        }
        let bound = shifted - 0.1 * (shifted - best.objective);
        Some(Recompute { x0, guess, bound })
    }
}

/// A solver for [`Model::recompute`] with the guess and bound of `case` written in.
pub fn load(solver: &mut Solver, case: &Recompute) {
    let (q, r) = solver.linear_terms_mut();
    q.fill(0.0);
    for (ri, g) in r.iter_mut().zip(&case.guess) {
        *ri = -g;
    }
    solver.set_decrease_bound(case.bound);
}

/// A recompute solver with default settings.
pub fn recompute_solver(model: &Model) -> Solver {
    Solver::new(model.recompute(), Settings::default()).unwrap_or_else(|e| panic!("{e}"))
}

/// The discrete algebraic Riccati equation by fixed-point iteration of the Riccati map
/// (converges from `P = Q` for a stabilisable pair), and the gain `K = -(R + B'PB)^{-1}B'PA`.
fn dare(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> (DMatrix<f64>, DMatrix<f64>) {
    let mut p = q.clone();
    let mut k = DMatrix::zeros(b.ncols(), a.nrows());
    for _ in 0..200_000 {
        let s = r + b.transpose() * &p * b;
        let Some(si) = s.try_inverse() else { break };
        k = -(si * b.transpose() * &p * a);
        let acl = a + b * &k;
        let next = q + k.transpose() * r * &k + acl.transpose() * &p * &acl;
        let change = (&next - &p).amax();
        p = (&next + next.transpose()) * 0.5;
        if change <= 1e-12 * p.amax() {
            break;
        }
    }
    (p, k)
}
