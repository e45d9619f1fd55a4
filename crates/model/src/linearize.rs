//! The joint model around an equilibrium `(q*, 0)`: analytic linearization,
//! exact zero-order-hold discretization, and the nonlinear discrete map.
//!
//! With `x = (q - q*, qd)` and `u = tau - g(q*)`, the model
//! `M(q) qdd + C(q, qd) qd + g(q) + f(qd) = tau` linearizes at `x = 0, u = 0` to
//!
//! ```text
//! xdot = [ 0          I        ] x + [ 0    ] u
//!        [ -M^-1 K   -M^-1 D   ]     [ M^-1 ]
//! ```
//!
//! with `M = M(q*)`, `K = dg/dq (q*)` (analytic, [`Robot::gravity_jacobian`]),
//! `D = df/dqd (0)` (damping plus the slope `friction / v_f` of the smoothed
//! Coulomb friction). `C qd` is quadratic in `qd` and the `dM/dq` terms multiply
//! `tau - g = 0`, so neither appears.

use nalgebra::DMatrix;

use crate::cholesky;
use crate::dynamics::check_len;
use crate::error::ModelError;
use crate::expm::zoh;
use crate::parameters::Parameters;
use crate::rk4::Rk4;
use crate::robot::Robot;
use crate::workspace::DynamicsWorkspace;

/// The linearized and discretized model at `(q_target, 0)`.
#[derive(Clone, Debug, PartialEq)]
pub struct Linearization {
    /// The equilibrium configuration `q*`.
    pub q_target: Vec<f64>,
    /// `g(q*)`: the effort holding the robot at `q*` (`tau = u + tau_gravity`).
    pub tau_gravity: Vec<f64>,
    /// Sample time of the discretization (s).
    pub dt: f64,
    /// `M(q*)`.
    pub mass_matrix: DMatrix<f64>,
    /// `K = dg/dq (q*)`.
    pub gravity_jacobian: DMatrix<f64>,
    /// `D = df/dqd (0)`.
    pub damping: DMatrix<f64>,
    /// Continuous `A_c` (`2n x 2n`).
    pub ac: DMatrix<f64>,
    /// Continuous `B_c` (`2n x n`).
    pub bc: DMatrix<f64>,
    /// Discrete (ZOH) `A`.
    pub a: DMatrix<f64>,
    /// Discrete (ZOH) `B`.
    pub b: DMatrix<f64>,
}

impl Robot {
    /// Linearizes at `(q_target, 0)` and discretizes by zero-order hold over `dt`.
    pub fn linearize(
        &self,
        params: &Parameters,
        q_target: &[f64],
        dt: f64,
    ) -> Result<Linearization, ModelError> {
        let n = self.dof();
        check_len("q_target", n, q_target.len())?;
        if q_target.iter().any(|v| !v.is_finite()) {
            return Err(ModelError::Numerical {
                what: "linearize",
                fault: "q_target has a NaN or infinite entry".into(),
            });
        }
        let mut ws = DynamicsWorkspace::new(self);
        let mut tau_gravity = vec![0.0; n];
        self.gravity_torque(params, q_target, &mut ws, &mut tau_gravity)?;
        let mut mass = DMatrix::zeros(n, n);
        self.mass_matrix(params, q_target, &mut ws, &mut mass)?;
        let mut k = DMatrix::zeros(n, n);
        self.gravity_jacobian(params, q_target, &mut ws, &mut k)?;
        let damping = self.damping_matrix(params);
        // M^-1 K and M^-1 D column by column through the Cholesky factor.
        let mut l = mass.clone();
        cholesky::factor_in_place(&mut l, "mass matrix")?;
        let mut minv = DMatrix::identity(n, n);
        let mut col = vec![0.0; n];
        for j in 0..n {
            col.iter_mut()
                .enumerate()
                .for_each(|(i, c)| *c = minv[(i, j)]);
            cholesky::solve_in_place(&l, &mut col);
            col.iter().enumerate().for_each(|(i, c)| minv[(i, j)] = *c);
        }
        let minv_k = &minv * &k;
        let minv_d = &minv * &damping;
        let mut ac = DMatrix::zeros(2 * n, 2 * n);
        let mut bc = DMatrix::zeros(2 * n, n);
        for i in 0..n {
            ac[(i, n + i)] = 1.0;
            for j in 0..n {
                ac[(n + i, j)] = -minv_k[(i, j)];
                ac[(n + i, n + j)] = -minv_d[(i, j)];
                bc[(n + i, j)] = minv[(i, j)];
            }
        }
        let (a, b) = zoh(&ac, &bc, dt)?;
        Ok(Linearization {
            q_target: q_target.to_vec(),
            tau_gravity,
            dt,
            mass_matrix: mass,
            gravity_jacobian: k,
            damping,
            ac,
            bc,
            a,
            b,
        })
    }

    /// `D = G' diag(damping_j + friction_j / v_f) G`, the friction slope at rest.
    pub fn damping_matrix(&self, params: &Parameters) -> DMatrix<f64> {
        let nb = self.bodies.len();
        let mut full = DMatrix::zeros(nb, nb);
        for b in 0..nb {
            let d = params.damping.get(b).copied().unwrap_or(0.0);
            let f = params.friction.get(b).copied().unwrap_or(0.0);
            full[(b, b)] = d + f / params.friction_velocity;
        }
        let mut out = DMatrix::zeros(self.dof(), self.dof());
        self.reduce_matrix(&full, &mut out);
        out
    }
}

/// The nonlinear discrete map `x+ = f_h(x, u)` of a robot about `q*`:
/// `x = (q - q*, qd)`, `tau = u + g(q*)` held over `dt`, integrated by classical
/// RK4 with `substeps` fixed steps. Owns its robot copy and buffers: [`step`]
/// does not allocate.
///
/// [`step`]: DiscreteMap::step
#[derive(Clone, Debug)]
pub struct DiscreteMap {
    robot: Robot,
    params: Parameters,
    q_target: Vec<f64>,
    tau_gravity: Vec<f64>,
    dt: f64,
    substeps: usize,
    ws: DynamicsWorkspace,
    q: Vec<f64>,
    qd: Vec<f64>,
    tau: Vec<f64>,
    rk4: Rk4,
}

impl DiscreteMap {
    /// A map for `robot` with `params`, about `q_target`, sample time `dt`,
    /// `substeps >= 1` RK4 steps per sample.
    pub fn new(
        robot: &Robot,
        params: &Parameters,
        q_target: &[f64],
        dt: f64,
        substeps: usize,
    ) -> Result<Self, ModelError> {
        let n = robot.dof();
        check_len("q_target", n, q_target.len())?;
        if !(dt.is_finite() && dt > 0.0) {
            return Err(ModelError::InvalidParameter {
                field: "dt".into(),
                value: dt,
                fault: "must be finite and > 0",
            });
        }
        if substeps == 0 {
            return Err(ModelError::InvalidParameter {
                field: "substeps".into(),
                value: 0.0,
                fault: "must be >= 1",
            });
        }
        let mut ws = DynamicsWorkspace::new(robot);
        let mut tau_gravity = vec![0.0; n];
        robot.gravity_torque(params, q_target, &mut ws, &mut tau_gravity)?;
        Ok(DiscreteMap {
            robot: robot.clone(),
            params: params.clone(),
            q_target: q_target.to_vec(),
            tau_gravity,
            dt,
            substeps,
            ws,
            q: vec![0.0; n],
            qd: vec![0.0; n],
            tau: vec![0.0; n],
            rk4: Rk4::new(2 * n),
        })
    }

    /// The fewest RK4 substeps per sample for which `h = dt / substeps` keeps
    /// `h |lambda| <= 1/4` for every eigenvalue of the linearization `A_c` at
    /// `q_target` (classical RK4 is stable to `|h lambda| ~ 2.8`; at 1/4 its
    /// local error on the fastest mode is below `(1/4)^5 / 120 ~ 1e-5`). Stiff joints (light links with damping, or Coulomb friction
    /// with a small [`Parameters::friction_velocity`]) need more substeps.
    pub fn recommended_substeps(
        robot: &Robot,
        params: &Parameters,
        q_target: &[f64],
        dt: f64,
    ) -> Result<usize, ModelError> {
        let lin = robot.linearize(params, q_target, dt)?;
        let rho = lin
            .ac
            .complex_eigenvalues()
            .iter()
            .map(|l| l.norm())
            .fold(0.0, f64::max);
        let steps = (4.0 * rho * dt).ceil().max(1.0);
        if steps.is_finite() && steps < 1e7 {
            Ok(steps as usize)
        } else {
            Err(ModelError::Numerical {
                what: "recommended_substeps",
                fault: format!("spectral radius {rho} of A_c is too large"),
            })
        }
    }

    /// State dimension `2 * dof`.
    pub fn state_dim(&self) -> usize {
        2 * self.robot.dof()
    }

    /// Input dimension `dof`.
    pub fn input_dim(&self) -> usize {
        self.robot.dof()
    }

    /// Sample time.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// `g(q*)`.
    pub fn tau_gravity(&self) -> &[f64] {
        &self.tau_gravity
    }

    /// The target `q*`.
    pub fn q_target(&self) -> &[f64] {
        &self.q_target
    }

    /// The robot.
    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// The parameters the map integrates with.
    pub fn parameters(&self) -> &Parameters {
        &self.params
    }

    /// RK4 substeps per sample.
    pub fn substeps(&self) -> usize {
        self.substeps
    }

    /// Replaces the parameters the map integrates with (the input offset
    /// `g(q*)` stays that of the nominal model it was built with).
    pub fn set_parameters(&mut self, params: &Parameters) -> Result<(), ModelError> {
        params.check(&self.robot)?;
        self.params.clone_from(params);
        Ok(())
    }

    /// `x_next = f_h(x, u)`.
    pub fn step(&mut self, x: &[f64], u: &[f64], x_next: &mut [f64]) -> Result<(), ModelError> {
        let n = self.robot.dof();
        check_len("x", 2 * n, x.len())?;
        check_len("u", n, u.len())?;
        check_len("x_next", 2 * n, x_next.len())?;
        for ((t, &ui), &g) in self.tau.iter_mut().zip(u).zip(&self.tau_gravity) {
            *t = ui + g;
        }
        x_next.copy_from_slice(x);
        let h = self.dt / self.substeps as f64;
        for _ in 0..self.substeps {
            self.rk4_step(x_next, h)?;
        }
        Ok(())
    }

    /// One RK4 step of `x = (q - q*, qd)` under the held `tau`.
    fn rk4_step(&mut self, x: &mut [f64], h: f64) -> Result<(), ModelError> {
        let n = self.robot.dof();
        let DiscreteMap {
            robot,
            params,
            q_target,
            ws,
            q,
            qd,
            tau,
            rk4,
            ..
        } = self;
        rk4.step(x, h, |x, dx| {
            // `x` and `dx` have `2 n` entries (`step` checked `x`; the scratch is `2 n`).
            for i in 0..n {
                q[i] = x[i] + q_target[i];
                qd[i] = x[n + i];
            }
            dx[..n].copy_from_slice(qd);
            robot.forward_dynamics(params, q, qd, tau, ws, &mut dx[n..])
        })
    }
}
