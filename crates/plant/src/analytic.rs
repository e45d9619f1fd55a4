//! [`AnalyticPlant`]: the project's own rigid-body dynamics (`feasible-model`,
//! RNEA/CRBA forward dynamics) integrated with classical RK4 at the plant step,
//! under the same parameter schedules and disturbances as the rapier plant.
//!
//! Coulomb friction is dry friction, as in rapier: after each RK4 step a
//! joint-space impulse bounded by `friction * h` per joint opposes the joint's
//! velocity (projected Gauss-Seidel on `M^-1`), so a joint below its breakaway
//! torque stays still. (The model's smooth `friction tanh(qd / v_f)` is stiff
//! for explicit RK4 at small `v_f`; the prediction model keeps it.)
//!
//! Joint position limits act as inelastic stops: after a step that crosses a
//! limit the coordinate is put back on it and a joint-space impulse along that
//! coordinate removes the velocity into the stop, `qd+ = qd - M^-1 e_i lambda`
//! (so the impulse reaches the other joints through the coupled inertia, as a
//! physical stop does; rapier treats limits as unilateral constraints too).

use feasible_model::{Rk4, Robot};

use crate::error::PlantError;
use crate::plant::{Plant, check_state, robot_core_accessors, state_clock_accessors};
use crate::robot_core::{Change, PlantConfig, RobotCore};

const PLANT: &str = "analytic";

/// The robot integrated with RK4 on the project's own dynamics.
#[derive(Debug)]
pub struct AnalyticPlant {
    core: RobotCore,
    /// `[q..., qd...]`.
    x: Vec<f64>,
    x0: Vec<f64>,
    k: u64,
    t: f64,
    lower: Vec<f64>,
    upper: Vec<f64>,
    rk4: Rk4,
    tau: Vec<f64>,
    m: nalgebra::DMatrix<f64>,
    col: Vec<f64>,
    /// `(URDF joint, dof, multiplier, accumulated impulse)` of each moving joint.
    friction: Vec<(usize, usize, f64, f64)>,
}

impl AnalyticPlant {
    /// Builds the plant at `(q0, qd0)` (Robot joint order).
    pub fn new(
        robot: &Robot,
        config: &PlantConfig,
        q0: &[f64],
        qd0: &[f64],
    ) -> Result<Self, PlantError> {
        let core = RobotCore::new(PLANT, robot, config)?;
        let core_moving: Vec<(usize, usize, f64, f64)> = core
            .moving_joints()
            .map(|(ji, d, m)| (ji, d, m, 0.0))
            .collect();
        let n = robot.dof();
        check_state(PLANT, q0, n, 0.0)?;
        check_state(PLANT, qd0, n, 0.0)?;
        let mut x = Vec::with_capacity(2 * n);
        x.extend_from_slice(q0);
        x.extend_from_slice(qd0);
        Ok(AnalyticPlant {
            core,
            x0: x.clone(),
            x,
            k: 0,
            t: 0.0,
            lower: robot.position_lower(),
            upper: robot.position_upper(),
            rk4: Rk4::new(2 * n),
            tau: vec![0.0; n],
            m: nalgebra::DMatrix::zeros(n, n),
            col: vec![0.0; n],
            friction: core_moving,
        })
    }

    /// The robot this plant simulates.
    pub fn robot(&self) -> &Robot {
        &self.core.robot
    }

    /// The current parameters `p(t)` given to the model (Coulomb friction
    /// zeroed: it is applied as dry friction; see [`Plant::parameter_values`]).
    pub fn parameters(&self) -> &feasible_model::Parameters {
        self.core.params()
    }

    /// `dx/dt = (qd, qdd)` at `x` with torque `tau`, into `out`.
    fn rhs(
        core: &mut RobotCore,
        tau: &[f64],
        x: &[f64],
        out: &mut [f64],
    ) -> Result<(), PlantError> {
        let n = tau.len();
        let (q, qd) = x.split_at(n);
        let (dq, dqd) = out.split_at_mut(n);
        dq.copy_from_slice(qd);
        core.forward_dynamics(q, qd, tau, dqd)
    }

    /// One RK4 step of the state under the held `tau` (the model's RK4, as the
    /// prediction map steps).
    fn rk4(&mut self, h: f64) -> Result<(), PlantError> {
        let (core, tau) = (&mut self.core, &self.tau);
        self.rk4
            .step(&mut self.x, h, |x, dx| Self::rhs(core, tau, x, dx))
    }

    /// Dry friction over a step of length `h`: impulses `|lambda_j| <= F_j h`
    /// that bring each joint's velocity towards zero.
    fn apply_friction(&mut self, h: f64) -> Result<(), PlantError> {
        let core = &self.core;
        if !self
            .friction
            .iter()
            .any(|(ji, ..)| core.joint_damping_friction(*ji).1 > 0.0)
        {
            return Ok(());
        }
        let n = self.tau.len();
        let (q, qd) = self.x.split_at_mut(n);
        factor_mass_matrix(&mut self.core, q, &mut self.m)?;
        self.friction.iter_mut().for_each(|f| f.3 = 0.0);
        for _ in 0..8 {
            for k in 0..self.friction.len() {
                let (ji, dof, mult, acc) = self.friction[k];
                let bound = self.core.joint_damping_friction(ji).1 * h;
                if bound <= 0.0 {
                    continue;
                }
                inverse_mass_column(&self.m, dof, mult, &mut self.col)?;
                // Joint velocity mult * qd[dof]; effective inverse inertia mult^2 (M^-1)_dd.
                let w = mult * self.col.get(dof).copied().unwrap_or(0.0);
                if w <= 0.0 {
                    continue;
                }
                let v = mult * qd.get(dof).copied().unwrap_or(0.0);
                let new = (acc + v / w).clamp(-bound, bound);
                let delta = new - acc;
                for (x, c) in qd.iter_mut().zip(&self.col) {
                    *x -= delta * c;
                }
                self.friction[k].3 = new;
            }
        }
        Ok(())
    }

    fn apply_limits(&mut self) -> Result<(), PlantError> {
        let n = self.tau.len();
        let outside =
            |q: f64, qd: f64, lo: f64, hi: f64| (q <= lo && qd < 0.0) || (q >= hi && qd > 0.0);
        let mut any = false;
        for i in 0..n {
            let (lo, hi) = (self.lower[i], self.upper[i]);
            if self.x[i] < lo || self.x[i] > hi {
                self.x[i] = self.x[i].clamp(lo, hi);
                any = true;
            }
        }
        if !any {
            return Ok(());
        }
        let (q, qd) = self.x.split_at_mut(n);
        factor_mass_matrix(&mut self.core, q, &mut self.m)?;
        // Projected Gauss-Seidel over the active stops (a few sweeps suffice for
        // the handful of joints that can touch a stop at once).
        for _ in 0..8 {
            let mut active = false;
            for i in 0..n {
                if !outside(q[i], qd[i], self.lower[i], self.upper[i]) {
                    continue;
                }
                active = true;
                inverse_mass_column(&self.m, i, 1.0, &mut self.col)?;
                let minv_ii = self.col[i];
                if minv_ii > 0.0 {
                    let lambda = qd[i] / minv_ii;
                    for (v, c) in qd.iter_mut().zip(&self.col) {
                        *v -= lambda * c;
                    }
                    qd[i] = 0.0;
                }
            }
            if !active {
                break;
            }
        }
        Ok(())
    }
}

/// The mass matrix at `q` under the current parameters, factored in place into `m` for
/// [`inverse_mass_column`] (the impulse solves of friction and joint stops).
fn factor_mass_matrix(
    core: &mut RobotCore,
    q: &[f64],
    m: &mut nalgebra::DMatrix<f64>,
) -> Result<(), PlantError> {
    core.mass_matrix(q, m)?;
    crate::robot_core::cholesky_factor(m).map_err(|reason| PlantError::Dynamics {
        plant: PLANT,
        reason: reason.into(),
    })
}

/// `col = M^-1 (scale e_i)`, `M` factored by [`factor_mass_matrix`] into `m`.
fn inverse_mass_column(
    m: &nalgebra::DMatrix<f64>,
    i: usize,
    scale: f64,
    col: &mut [f64],
) -> Result<(), PlantError> {
    col.iter_mut().for_each(|c| *c = 0.0);
    if let Some(c) = col.get_mut(i) {
        *c = scale;
    }
    crate::robot_core::cholesky_solve_factored(m, col).map_err(|reason| PlantError::Dynamics {
        plant: PLANT,
        reason: reason.into(),
    })
}

impl Plant for AnalyticPlant {
    state_clock_accessors!();
    robot_core_accessors!(PLANT);

    fn advance(&mut self, u: &[f64], period_s: f64) -> Result<(), PlantError> {
        let n = self.tau.len();
        let t_start = self.t;
        for (t0, t1) in self.core.begin_period(PLANT, u, t_start, period_s)? {
            if self.core.update_parameters(t0)? == Change::Inertia {
                let (q, qd) = self.x.split_at_mut(n);
                self.core.remap_velocity(q, qd)?;
            }
            self.core.disturbance(self.k, t0, t1, &self.x[..n])?;
            for ((t, &ui), &d) in self.tau.iter_mut().zip(u).zip(&self.core.tau_d) {
                *t = ui + d;
            }
            self.rk4(t1 - t0)?;
            self.apply_friction(t1 - t0)?;
            self.apply_limits()?;
            self.core.accumulate((t1 - t0) / period_s);
            check_state(PLANT, &self.x, 2 * n, t1)?;
        }
        self.t = t_start + period_s;
        self.k += 1;
        Ok(())
    }

    fn reset(&mut self, x0: &[f64]) -> Result<(), PlantError> {
        check_state(PLANT, x0, self.x.len(), 0.0)?;
        self.x.copy_from_slice(x0);
        self.x0.copy_from_slice(x0);
        self.t = 0.0;
        self.k = 0;
        self.core.restart()
    }
}
