//! The regulator problem of a robot, from its URDF to the linear MPC data: lock joints,
//! linearise at the target (ZOH), box the inputs and states in controller coordinates and
//! design the Appendix ellipsoid with the LQR law. [`robot_cases`] are the three robots of
//! `robots/` with the weights and sample times of the scenarios; the benchmarks
//! (`feasible-bench`) and the tests of this crate build their problems from them.

use std::time::Instant;

use feasible_model::Robot;
use nalgebra::DMatrix;

use crate::constraint::{BoxConstraints, Terminal};
use crate::controller::MpcProblem;
use crate::cost::QuadraticCost;
use crate::design::design_terminal;
use crate::error::MpcError;
use crate::model::LinearModel;
use crate::robot_model::robot_linear_model;
use feasible_vocab::TerminalKind;

/// Errors of building (and of running) a robot's problem.
#[derive(Debug, thiserror::Error)]
pub enum ProblemError {
    /// The robot model could not be locked or linearised.
    #[error("robot `{robot}`: {what}: {why}")]
    Model {
        /// Robot name.
        robot: String,
        /// What was being done.
        what: &'static str,
        /// The model's error.
        why: String,
    },
    /// The MPC problem could not be built.
    #[error("robot `{robot}`, horizon {horizon}: {source}")]
    Mpc {
        /// Robot name.
        robot: String,
        /// Horizon (0 for the terminal set).
        horizon: usize,
        /// The error.
        #[source]
        source: MpcError,
    },
    /// No initial state with a feasible plan was found.
    #[error("robot `{robot}`, horizon {horizon}: no feasible initial state (x_N in W unreachable)")]
    Infeasible {
        /// Robot name.
        robot: String,
        /// Horizon.
        horizon: usize,
    },
}

/// One benchmarked robot: URDF file name, locks, target, weights, sample time.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotCase {
    /// Short name (`planar2`, `arm3`, `arm7`).
    pub name: &'static str,
    /// File name inside `robots/`.
    pub urdf: &'static str,
    /// Joints locked before linearising.
    pub lock: &'static [(&'static str, f64)],
    /// Target configuration `q*`.
    pub q_target: &'static [f64],
    /// Initial configuration (the run starts at a fraction of `q_init - q*`).
    pub q_init: &'static [f64],
    /// Weight on `q - q*` in `Q`.
    pub q_weight: f64,
    /// Weight on `qd` in `Q`.
    pub qd_weight: f64,
    /// `R = r_weight I`.
    pub r_weight: f64,
    /// Controller sample time (s).
    pub dt: f64,
    /// Velocity limits overriding the URDF's (`None`: URDF).
    pub qd_max: Option<&'static [f64]>,
}

impl RobotCase {
    /// The case's robot with its joints locked.
    pub fn locked(&self, robot: &Robot) -> Result<Robot, ProblemError> {
        if self.lock.is_empty() {
            return Ok(robot.clone());
        }
        robot.lock(self.lock).map_err(|e| ProblemError::Model {
            robot: self.name.into(),
            what: "lock",
            why: e.to_string(),
        })
    }

    /// `Q = diag(q_weight I, qd_weight I)` for `dof` joints.
    pub fn state_weight(&self, dof: usize) -> DMatrix<f64> {
        DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(
            2 * dof,
            (0..2 * dof).map(|i| {
                if i < dof {
                    self.q_weight
                } else {
                    self.qd_weight
                }
            }),
        ))
    }
}

/// The three robots: planar2 and arm7 as in `scenarios/` (planar2-reach, arm7-reach-push),
/// arm3 with the arm7 weights and sample time.
pub fn robot_cases() -> [RobotCase; 3] {
    [
        RobotCase {
            name: "planar2",
            urdf: "planar2.urdf",
            lock: &[],
            q_target: &[0.6, -0.8],
            q_init: &[0.0, 0.0],
            q_weight: 100.0,
            qd_weight: 1.0,
            r_weight: 0.01,
            dt: 0.02,
            qd_max: Some(&[2.0, 2.5]),
        },
        RobotCase {
            name: "arm3",
            urdf: "arm3.urdf",
            lock: &[],
            q_target: &[0.3, 0.5, -0.9],
            q_init: &[0.0, 0.2, -0.4],
            q_weight: 100.0,
            qd_weight: 1.0,
            r_weight: 0.01,
            dt: 0.01,
            qd_max: None,
        },
        RobotCase {
            name: "arm7",
            urdf: "arm7.urdf",
            lock: &[("finger_left", 0.02)],
            q_target: &[0.0, 0.5, 0.0, -1.2, 0.0, 0.9, 0.0],
            q_init: &[0.0, 0.2, 0.0, -0.6, 0.0, 0.6, 0.0],
            q_weight: 100.0,
            qd_weight: 1.0,
            r_weight: 0.01,
            dt: 0.01,
            qd_max: None,
        },
    ]
}

/// A robot's linear MPC data (horizon-independent): model, cost, boxes, terminal set.
#[derive(Debug, Clone)]
pub struct RobotProblem {
    /// Robot name.
    pub name: String,
    /// ZOH model `(A, B)` at the target.
    pub model: LinearModel,
    /// Stage cost.
    pub cost: QuadraticCost,
    /// Boxes in controller coordinates.
    pub bounds: BoxConstraints,
    /// Appendix ellipsoid with the LQR law.
    pub terminal: Terminal,
    /// `q_init - q*` stacked with zero velocities.
    pub x_init: Vec<f64>,
    /// Time of the terminal-set computation (LQR, Lyapunov, Appendix level), microseconds.
    pub terminal_set_us: f64,
}

impl RobotProblem {
    /// Lock, linearise at the target and design the terminal set (timed).
    pub fn new(case: &RobotCase, robot: &Robot) -> Result<Self, ProblemError> {
        let model_err = |what, e: &dyn std::fmt::Display| ProblemError::Model {
            robot: case.name.into(),
            what,
            why: e.to_string(),
        };
        let robot = case.locked(robot)?;
        let params = robot.nominal_parameters();
        let lin = robot
            .linearize(&params, case.q_target, case.dt)
            .map_err(|e| model_err("linearize", &e))?;
        let mpc_err = |source| ProblemError::Mpc {
            robot: case.name.into(),
            horizon: 0,
            source,
        };
        let dof = robot.dof();
        if case.q_init.len() != dof {
            return Err(model_err(
                "q_init",
                &format!("has {} entries for {dof} joints", case.q_init.len()),
            ));
        }
        let model = robot_linear_model(&lin).map_err(mpc_err)?;
        let (lo, hi) = (robot.position_lower(), robot.position_upper());
        let vel = case
            .qd_max
            .map(<[f64]>::to_vec)
            .unwrap_or_else(|| robot.velocity_limits());
        let effort = robot.effort_limits();
        let g = &lin.tau_gravity;
        let t = case.q_target;
        let bounds = BoxConstraints {
            u_min: (0..dof).map(|i| -effort[i] - g[i]).collect(),
            u_max: (0..dof).map(|i| effort[i] - g[i]).collect(),
            x_min: (0..dof)
                .map(|i| lo[i] - t[i])
                .chain(vel.iter().map(|v| -v))
                .collect(),
            x_max: (0..dof)
                .map(|i| hi[i] - t[i])
                .chain(vel.iter().copied())
                .collect(),
        };
        let q = case.state_weight(dof);
        let cost =
            QuadraticCost::new(q, DMatrix::identity(dof, dof) * case.r_weight).map_err(mpc_err)?;
        let t0 = Instant::now();
        let design = design_terminal(&model, &cost, &bounds, &TerminalKind::Ellipsoid, None, None)
            .map_err(mpc_err)?;
        let terminal_set_us = t0.elapsed().as_secs_f64() * 1e6;
        let x_init = (0..dof)
            .map(|i| case.q_init[i] - t[i])
            .chain(std::iter::repeat_n(0.0, dof))
            .collect();
        Ok(Self {
            name: case.name.into(),
            model,
            cost,
            bounds,
            terminal: design.terminal,
            x_init,
            terminal_set_us,
        })
    }

    /// The dual-mode problem (`x_N in W`) at horizon `horizon`.
    pub fn dual_mode(&self, horizon: usize) -> MpcProblem<LinearModel> {
        MpcProblem {
            model: self.model.clone(),
            cost: self.cost.clone(),
            bounds: self.bounds.clone(),
            terminal: self.terminal.clone(),
            horizon,
        }
    }

    /// The classical problem (`x_N = 0`) at horizon `horizon`.
    pub fn classical(&self, horizon: usize) -> MpcProblem<LinearModel> {
        MpcProblem {
            terminal: Terminal::Origin,
            ..self.dual_mode(horizon)
        }
    }
}
