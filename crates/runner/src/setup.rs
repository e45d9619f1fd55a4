//! Building the controller of a scenario and the coordinates it works in.

use std::time::Instant;

use feasible_model::Linearization;
use feasible_mpc::tracking::{JointBox, RobotTracking, RobotTrackingOptions, TrackingOptions};
use feasible_mpc::{
    BoxConstraints, Controller, DualModeCost, LinearModel, LqrController, MpcProblem, OptimalMpc,
    PlantMargin, PredictionModel, QuadraticCost, ScalarPowerModel, StepReport, SuboptimalMpc,
    SuboptimalOptions, Terminal, TerminalSet as MpcSet, TerminalSetReport, design_terminal,
};
use feasible_scenario::{
    Algorithm, BoxBounds, ComputeDelay, Constraints, LocalLaw, ModelSpec, PaperModelName,
    PlantKind, RecomputeSolver, ReferenceSpec, Scenario, SolveMode, UrdfModel,
};
use feasible_vocab::{StepMode, TerminalKind};
use nalgebra::DMatrix;

use crate::error::RunError;

/// Below this `||x||_inf` the state counts as inside `W = {0}` (classical MPC).
pub const ORIGIN_TOLERANCE: f64 = 1e-9;

/// Relative slack on the level 1 of a terminal set (the controller's check tolerance).
pub const LEVEL_TOLERANCE: f64 = 1e-7;

/// How the plant's absolute coordinates map to the controller's.
///
/// Robot: plant state `[q, qd]`, controller state `x = (q - q*, qd)`, plant input the
/// torque `tau = u + g(q*)`. Linear and paper models: identical coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct Coordinates {
    /// `q*` (empty for non-robot models).
    pub q_target: Vec<f64>,
    /// `g(q*)` (empty for non-robot models).
    pub tau_gravity: Vec<f64>,
    /// Controller state dimension `n`.
    pub n: usize,
    /// Input dimension `m`.
    pub m: usize,
}

impl Coordinates {
    /// Whether this is a robot (`x = (q - q*, qd)`).
    pub fn is_robot(&self) -> bool {
        !self.q_target.is_empty()
    }

    /// Controller state from the plant state (`x.len() == n`).
    pub fn state_from_plant(&self, plant: &[f64], x: &mut [f64]) {
        let dof = self.q_target.len();
        for (i, xi) in x.iter_mut().enumerate() {
            let p = plant.get(i).copied().unwrap_or(f64::NAN);
            *xi = if i < dof {
                p - self.q_target.get(i).copied().unwrap_or(0.0)
            } else {
                p
            };
        }
    }

    /// Controller state from joint positions and velocities (robot) or `x` in `q` (models).
    pub fn state_from_q_qd(&self, q: &[f64], qd: &[f64], x: &mut [f64]) {
        let dof = self.q_target.len();
        if dof == 0 {
            for (i, xi) in x.iter_mut().enumerate() {
                *xi = q.get(i).copied().unwrap_or(f64::NAN);
            }
            return;
        }
        for (i, xi) in x.iter_mut().enumerate() {
            *xi = if i < dof {
                q.get(i).copied().unwrap_or(f64::NAN) - self.q_target.get(i).copied().unwrap_or(0.0)
            } else {
                qd.get(i - dof).copied().unwrap_or(f64::NAN)
            };
        }
    }

    /// Plant input (absolute torque for a robot) from the controller input.
    pub fn input_to_plant(&self, u: &[f64], tau: &mut [f64]) {
        for (i, t) in tau.iter_mut().enumerate() {
            *t = u.get(i).copied().unwrap_or(0.0) + self.tau_gravity.get(i).copied().unwrap_or(0.0);
        }
    }

    /// Controller input from the plant input.
    pub fn input_from_plant(&self, tau: &[f64], u: &mut [f64]) {
        for (i, ui) in u.iter_mut().enumerate() {
            *ui = tau.get(i).copied().unwrap_or(f64::NAN)
                - self.tau_gravity.get(i).copied().unwrap_or(0.0);
        }
    }
}

/// What every role needs to interpret a run: coordinates, bounds, and which terminal set.
#[derive(Debug, Clone)]
pub struct Frame {
    /// Plant <-> controller coordinates.
    pub coords: Coordinates,
    /// The controller's box bounds, controller coordinates.
    pub bounds: BoxBounds,
    /// `W = {0}` (classical algorithms): membership is `||x||_inf <= ORIGIN_TOLERANCE`.
    pub origin_terminal: bool,
    /// The robot's linearization at `(q*, 0)` with nominal parameters (robots only).
    pub linearization: Option<Linearization>,
}

impl Frame {
    /// Build the frame of a scenario (for a robot this linearizes at `q*`).
    pub fn of(s: &Scenario) -> Result<Frame, RunError> {
        let (coords, linearization) = match &s.model {
            ModelSpec::Urdf(u) => {
                let params = u.robot.nominal_parameters();
                let lin = u
                    .robot
                    .linearize(&params, &u.target_q, s.controller.dt)
                    .map_err(|source| RunError::Model {
                        file: s.path.clone(),
                        source,
                    })?;
                let coords = Coordinates {
                    q_target: u.target_q.clone(),
                    tau_gravity: lin.tau_gravity.clone(),
                    n: 2 * u.target_q.len(),
                    m: u.target_q.len(),
                };
                (coords, Some(lin))
            }
            _ => (
                Coordinates {
                    q_target: Vec::new(),
                    tau_gravity: Vec::new(),
                    n: s.model.state_dim(),
                    m: s.model.input_dim(),
                },
                None,
            ),
        };
        let bounds =
            s.controller_bounds(&coords.tau_gravity)
                .ok_or_else(|| RunError::Unsupported {
                    file: s.path.clone(),
                    field: "controller.constraints".into(),
                    reason: "joint limits need a URDF model with one g(q*) entry per joint".into(),
                })?;
        Ok(Frame {
            coords,
            bounds,
            origin_terminal: matches!(s.controller.terminal.set, TerminalKind::Origin),
            linearization,
        })
    }

    /// Whether a state with terminal level `level` (see [`terminal_level`]) is in `W`.
    pub fn in_terminal_set(&self, level: f64) -> bool {
        if self.origin_terminal {
            level <= ORIGIN_TOLERANCE
        } else {
            level <= 1.0 + LEVEL_TOLERANCE
        }
    }
}

/// The terminal level of the current state `x`: `x'Px/alpha` (ellipsoid), the polytope
/// or box level, `||x||_inf` for `W = {0}`. At most 1 (plus tolerance) inside `W`.
pub fn terminal_level(terminal: &Terminal, x: &[f64]) -> f64 {
    terminal.level(x)
}

/// A controller ready to run, with everything the loop needs beside it.
pub struct ControllerSetup {
    /// The controller (Algorithm 1/2, an optimal baseline or LQR).
    pub controller: Box<dyn Controller + Send>,
    /// Coordinates, bounds, terminal kind.
    pub frame: Frame,
    /// The terminal constraint (the ellipsoid's `P`, `alpha`; the box; `{0}`).
    pub terminal: Terminal,
    /// What was built and verified.
    pub report: TerminalSetReport,
    /// The scenario's algorithm.
    pub algorithm: Algorithm,
    /// Horizon `N`.
    pub horizon: usize,
    /// The controller's own prediction model `x+ = f(x, u)`, controller coordinates (the
    /// one-period-ahead step predicts with it).
    pub predictor: Box<dyn PredictionModel + Send>,
    /// `[controller] compute_delay`.
    pub compute_delay: ComputeDelay,
    /// The reference a tracking controller follows (`None` for the regulators).
    pub tracking: Option<TrackingSchedule>,
    /// The braking law a robot regulator applies when it has no feasible plan (the tracking
    /// controller brakes within its own limits and uses it only to hold the arm when a state
    /// is refused); `None` for models.
    pub brake: Option<Brake>,
}

/// What a robot applies when its controller finds no feasible plan: the joint
/// accelerations that stop every joint within one period, `v = -qd / dt`, turned into torque
/// by the nominal model at the measured state, `tau = M(q) v + C(q, qd) qd + g(q) + f(qd)`,
/// and clamped to the torque limits. Whatever the saturated torque cannot stop in one
/// period it keeps braking in the next: the speed falls instead of running away, and a
/// joint moving towards a position limit is slowed as hard as its torque allows.
pub struct Brake {
    robot: feasible_model::Robot,
    params: feasible_model::Parameters,
    ws: feasible_model::DynamicsWorkspace,
    tau_max: Vec<f64>,
    dt: f64,
    v: Vec<f64>,
    fric: Vec<f64>,
    zero: Vec<f64>,
}

impl Brake {
    fn new(u: &UrdfModel, tau_max: Vec<f64>, dt: f64) -> Self {
        let m = u.robot.dof();
        Brake {
            ws: feasible_model::DynamicsWorkspace::new(&u.robot),
            params: u.robot.nominal_parameters(),
            robot: u.robot.clone(),
            tau_max,
            dt,
            v: vec![0.0; m],
            fric: vec![0.0; m],
            zero: vec![0.0; m],
        }
    }

    /// The torque that holds `q` at rest (its gravity torque, clamped) into `tau`; `false`
    /// when the model cannot be evaluated there.
    pub fn hold(&mut self, q: &[f64], tau: &mut [f64]) -> bool {
        let zero = std::mem::take(&mut self.zero);
        let ok = self.torque(q, &zero, tau);
        self.zero = zero;
        ok
    }

    /// The braking torque at `(q, qd)` into `tau`. `false` (and `tau` untouched) when the
    /// model cannot be evaluated there (a non-finite state).
    pub fn torque(&mut self, q: &[f64], qd: &[f64], tau: &mut [f64]) -> bool {
        for (v, w) in self.v.iter_mut().zip(qd) {
            *v = -w / self.dt;
        }
        if self
            .robot
            .rnea(&self.params, q, qd, &self.v, &mut self.ws, tau)
            .is_err()
            || self
                .robot
                .friction_torque(&self.params, qd, &mut self.fric)
                .is_err()
        {
            return false;
        }
        for ((t, f), lim) in tau.iter_mut().zip(&self.fric).zip(&self.tau_max) {
            *t = (*t + f).clamp(-lim, *lim);
        }
        true
    }
}

/// What a tracking loop needs beside its controller: the scenario's reference and how far
/// ahead a trajectory is previewed.
#[derive(Debug, Clone)]
pub struct TrackingSchedule {
    /// The scenario's `[reference]`.
    pub reference: ReferenceSpec,
    /// Control period (s).
    pub dt: f64,
    /// A trajectory's target is read this far ahead (the end of the horizon, `N dt`), so
    /// that the plan's steady state leads the motion instead of trailing it; waypoints are
    /// taken at their time.
    pub preview_s: f64,
}

fn to_mpc_bounds(b: &BoxBounds) -> BoxConstraints {
    BoxConstraints {
        u_min: b.u_min.iter().copied().collect(),
        u_max: b.u_max.iter().copied().collect(),
        x_min: b.x_min.iter().copied().collect(),
        x_max: b.x_max.iter().copied().collect(),
    }
}

/// Build the controller of a scenario.
///
/// * URDF robots: linearized at `q*` with nominal parameters and discretized by ZOH at
///   `dt`; `x = (q - q*, qd)`, `u = tau - g(q*)`; bounds from the joint limits.
/// * Linear models: `(A, B)` as given.
/// * The paper's Example 2: the nonlinear model `x+ = x^2 + u^3` (SQP recompute).
///
/// The terminal set is designed by `feasible_mpc::design_terminal` for the scenario's
/// kind (local law LQR, or zero).
pub fn build_controller(s: &Scenario) -> Result<ControllerSetup, RunError> {
    if let Some((u, r)) = tracking_of(s) {
        return build_tracking(s, u, r);
    }
    let d = design(s)?;
    let c = &s.controller;
    let ctrl_err = |source| RunError::Controller {
        file: s.path.clone(),
        source,
    };
    let Designed {
        frame,
        cost,
        bounds,
        opts,
        design,
        model,
    } = d;
    let model = match model {
        Modeled::Paper(model) => {
            let problem = MpcProblem {
                model,
                cost,
                bounds,
                terminal: design.terminal.clone(),
                horizon: c.horizon,
            };
            let ctrl = SuboptimalMpc::new_nonlinear(problem, opts).map_err(ctrl_err)?;
            return Ok(ControllerSetup {
                controller: Box::new(ctrl),
                frame,
                terminal: design.terminal,
                report: design.report,
                algorithm: c.algorithm,
                horizon: c.horizon,
                predictor: Box::new(model),
                compute_delay: c.compute_delay,
                tracking: None,
                brake: None,
            });
        }
        Modeled::Linear(model) => model,
    };
    let terminal = design.terminal.clone();
    let predictor: Box<dyn PredictionModel + Send> = Box::new(model.clone());
    let controller: Box<dyn Controller + Send> = match c.algorithm {
        Algorithm::Lqr => {
            let k = match &terminal {
                Terminal::Set { k, .. } => k.clone(),
                Terminal::Origin => {
                    feasible_mpc::lqr::dlqr(model.a(), model.b(), cost.q(), cost.r())
                        .map_err(ctrl_err)?
                        .k
                }
            };
            Box::new(LqrController::new(k, bounds).map_err(ctrl_err)?)
        }
        alg => {
            let problem = MpcProblem {
                model,
                cost,
                bounds,
                terminal: terminal.clone(),
                horizon: c.horizon,
            };
            if alg.is_suboptimal() {
                Box::new(SuboptimalMpc::new_linear(problem, opts).map_err(ctrl_err)?)
            } else {
                Box::new(
                    OptimalMpc::new(problem, DualModeCost::Exact, opts.max_solver_iterations)
                        .map_err(ctrl_err)?,
                )
            }
        }
    };
    Ok(ControllerSetup {
        controller,
        frame,
        terminal,
        report: design.report,
        algorithm: c.algorithm,
        horizon: c.horizon,
        predictor,
        compute_delay: c.compute_delay,
        tracking: None,
        brake: match (&s.model, &c.constraints) {
            (ModelSpec::Urdf(u), Constraints::Joint(j)) => {
                Some(Brake::new(u, j.tau_max.iter().copied().collect(), c.dt))
            }
            _ => None,
        },
    })
}

/// The frame and the terminal set of a scenario, designed exactly as [`build_controller`]
/// designs them, without building the controller (and its horizon-sized solver): the
/// recorder decides `x in W` with these.
pub fn build_terminal(s: &Scenario) -> Result<(Frame, Terminal), RunError> {
    if tracking_of(s).is_some() {
        // The tracking terminal set moves with the target; the controller reports the
        // state's level in it with every step, and the recorder uses that.
        let setup = build_tracking_frame(s)?;
        return Ok(setup);
    }
    let d = design(s)?;
    Ok((d.frame, d.design.terminal))
}

/// The prediction model a scenario's controller uses.
enum Modeled {
    /// The paper's Example 2, `x+ = x^2 + u^3`.
    Paper(ScalarPowerModel),
    /// A linear model (a robot's linearization, or the file's `A`, `B`).
    Linear(LinearModel),
}

/// Everything of a controller but the controller.
struct Designed {
    frame: Frame,
    cost: QuadraticCost,
    bounds: BoxConstraints,
    opts: SuboptimalOptions,
    design: feasible_mpc::TerminalDesign,
    model: Modeled,
}

fn design(s: &Scenario) -> Result<Designed, RunError> {
    let frame = Frame::of(s)?;
    let c = &s.controller;
    let ctrl_err = |source| RunError::Controller {
        file: s.path.clone(),
        source,
    };
    let bounds = to_mpc_bounds(&frame.bounds);
    let opts = SuboptimalOptions {
        mu: c.mu,
        fallback: c.fallback,
        candidates: c.candidates,
        fast_solve: c.solve != SolveMode::Exact,
        early_stop: c.solve == SolveMode::Early,
        solver: match c.solver {
            RecomputeSolver::Riccati => feasible_mpc::RecomputeSolver::Riccati,
            RecomputeSolver::Clarabel => feasible_mpc::RecomputeSolver::Clarabel,
        },
        budget: c
            .budget_us
            .map(|us| std::time::Duration::from_secs_f64(us * 1e-6)),
        ..SuboptimalOptions::default()
    };
    let cost = QuadraticCost::new(c.q.clone(), c.r.clone()).map_err(ctrl_err)?;
    let kind = &c.terminal.set;
    let zero_gain = DMatrix::zeros(frame.coords.m, frame.coords.n);
    let gain = match c.terminal.local_law {
        LocalLaw::Lqr => None,
        LocalLaw::Zero => Some(&zero_gain),
    };
    let (a, b) = match (&s.model, &frame.linearization) {
        (ModelSpec::Urdf(_), Some(lin)) => (lin.a.clone(), lin.b.clone()),
        (ModelSpec::Linear(l), _) => (l.a.clone(), l.b.clone()),
        (ModelSpec::Paper(p), _) => {
            let PaperModelName::Example2 = p.name;
            let model = ScalarPowerModel::EXAMPLE2;
            let mut design =
                design_terminal(&model, &cost, &bounds, kind, gain, None).map_err(ctrl_err)?;
            // The mismatched process is known in closed form: its own margin is what the
            // run's disturbances are to be compared with.
            if s.plant.kind == PlantKind::Example2Mismatch {
                let process = ScalarPowerModel::EXAMPLE2_MISMATCH;
                let with_plant =
                    design_terminal(&model, &cost, &bounds, kind, gain, Some(&process))
                        .map_err(ctrl_err)?;
                design.report.plant_disturbance_margin = Some(PlantMargin {
                    plant: "example2-mismatch: x+ = x^3 + 0.5u^3".into(),
                    margin: with_plant.report.disturbance_margin,
                });
            }
            if !c.algorithm.is_suboptimal() {
                return Err(RunError::Unsupported {
                    file: s.path.clone(),
                    field: "controller.algorithm".into(),
                    reason: format!(
                        "`{}` needs a linear prediction model; the paper's Example 2 runs \
                         suboptimal-dual or suboptimal-classical",
                        c.algorithm.as_str()
                    ),
                });
            }
            return Ok(Designed {
                frame,
                cost,
                bounds,
                opts,
                design,
                model: Modeled::Paper(model),
            });
        }
        (ModelSpec::Urdf(_), None) => {
            return Err(RunError::Unsupported {
                file: s.path.clone(),
                field: "model".into(),
                reason: "internal: robot without linearization".into(),
            });
        }
    };
    let model = LinearModel::new(a, b).map_err(ctrl_err)?;
    let design = design_terminal(&model, &cost, &bounds, kind, gain, None).map_err(ctrl_err)?;
    Ok(Designed {
        frame,
        cost,
        bounds,
        opts,
        design,
        model: Modeled::Linear(model),
    })
}

/// The robot and reference of a scenario that tracks (a declared `[reference]`).
fn tracking_of(s: &Scenario) -> Option<(&UrdfModel, &ReferenceSpec)> {
    match (&s.model, s.reference.as_ref()) {
        (ModelSpec::Urdf(u), Some(r)) if r.declared => Some((u, r)),
        _ => None,
    }
}

/// The absolute joint limits of a tracking scenario.
fn tracking_limits(s: &Scenario) -> Result<JointBox, RunError> {
    match &s.controller.constraints {
        Constraints::Joint(j) => Ok(JointBox {
            q_min: j.q_min.iter().copied().collect(),
            q_max: j.q_max.iter().copied().collect(),
            qd_max: j.qd_max.iter().copied().collect(),
            tau_max: j.tau_max.iter().copied().collect(),
        }),
        Constraints::Box(_) => Err(RunError::Unsupported {
            file: s.path.clone(),
            field: "controller.constraints".into(),
            reason: "a tracking controller keeps the joint limits (absolute); boxes in \
                     controller coordinates have no meaning once the target moves"
                .into(),
        }),
    }
}

/// Coordinates of a tracking loop: absolute (`x = (q, qd)`, `u = tau`), with the frame's
/// bounds the absolute joint limits.
fn tracking_frame(s: &Scenario, u: &UrdfModel) -> Result<Frame, RunError> {
    let dof = u.target_q.len();
    let zeros = vec![0.0; dof];
    let limits = match &s.controller.constraints {
        Constraints::Joint(j) => j.to_box(&zeros, &zeros),
        Constraints::Box(_) => None,
    };
    let bounds = limits.ok_or_else(|| RunError::Unsupported {
        file: s.path.clone(),
        field: "controller.constraints".into(),
        reason: "a tracking controller needs the joint limits, one per free joint".into(),
    })?;
    // The regulator's frame (its linearization at the first target is what
    // `feasible terminal-set` reports), in absolute coordinates.
    let mut frame = Frame::of(s)?;
    frame.coords = Coordinates {
        q_target: zeros.clone(),
        tau_gravity: zeros,
        n: 2 * dof,
        m: dof,
    };
    frame.bounds = bounds;
    frame.origin_terminal = false;
    Ok(frame)
}

fn tracking_options(s: &Scenario) -> RobotTrackingOptions {
    RobotTrackingOptions {
        tracking: TrackingOptions {
            mu: s.controller.mu,
            ..TrackingOptions::default()
        },
        ..RobotTrackingOptions::default()
    }
}

fn build_tracking_controller(
    s: &Scenario,
    u: &UrdfModel,
    r: &ReferenceSpec,
) -> Result<RobotTracking, RunError> {
    let c = &s.controller;
    let unsupported = |field: &str, reason: String| RunError::Unsupported {
        file: s.path.clone(),
        field: field.into(),
        reason,
    };
    if c.algorithm != Algorithm::SuboptimalDual {
        return Err(unsupported(
            "controller.algorithm",
            format!(
                "a [reference] is tracked by MPC for tracking under the suboptimal dual-mode \
                 scheme: algorithm must be `suboptimal-dual`, not `{}`",
                c.algorithm.as_str()
            ),
        ));
    }
    if c.compute_delay != ComputeDelay::None {
        return Err(unsupported(
            "controller.compute_delay",
            "a tracking controller computes from the measured state (compute_delay = \
             \"none\"); its one-period prediction would need the torque-to-state map of the \
             nonlinear robot"
                .into(),
        ));
    }
    let limits = tracking_limits(s)?;
    let mut configurations: Vec<Vec<f64>> = r.waypoints.iter().map(|w| w.q.clone()).collect();
    if let Some(t) = &r.trajectory {
        configurations.extend(t.q.iter().cloned());
    }
    configurations.push(u.initial_q.clone());
    let params = u.robot.nominal_parameters();
    RobotTracking::new(
        &u.robot,
        &params,
        c.dt,
        c.horizon,
        &limits,
        &c.q,
        &c.r,
        &u.target_q,
        &configurations,
        tracking_options(s),
    )
    .map_err(|source| RunError::Controller {
        file: s.path.clone(),
        source,
    })
}

fn tracking_terminal(ctrl: &RobotTracking) -> Terminal {
    let d = ctrl.inner().design();
    Terminal::Set {
        set: MpcSet::Ellipsoid {
            p: d.p.clone(),
            alpha: d.alpha,
        },
        k: d.k.clone(),
    }
}

fn build_tracking_frame(s: &Scenario) -> Result<(Frame, Terminal), RunError> {
    let Some((u, r)) = tracking_of(s) else {
        return Err(RunError::Unsupported {
            file: s.path.clone(),
            field: "reference".into(),
            reason: "internal: not a tracking scenario".into(),
        });
    };
    let ctrl = build_tracking_controller(s, u, r)?;
    Ok((tracking_frame(s, u)?, tracking_terminal(&ctrl)))
}

/// MPC for tracking on a robot (`feasible_mpc::tracking`): absolute coordinates, the
/// controller's input is the joint torque.
fn build_tracking(
    s: &Scenario,
    u: &UrdfModel,
    r: &ReferenceSpec,
) -> Result<ControllerSetup, RunError> {
    let c = &s.controller;
    let ctrl = build_tracking_controller(s, u, r)?;
    let frame = tracking_frame(s, u)?;
    let terminal = tracking_terminal(&ctrl);
    let d = ctrl.inner().design();
    let rows = |m: &DMatrix<f64>| -> Vec<Vec<f64>> {
        m.row_iter()
            .map(|row| row.iter().copied().collect())
            .collect()
    };
    let report = TerminalSetReport {
        kind: "ellipsoid".into(),
        k: rows(&d.k),
        p: rows(&d.p),
        alpha: Some(d.alpha),
        disturbance_margin: Vec::new(),
        plant_disturbance_margin: None,
        verified: format!(
            "W(x_s) = {{(x - x_s)'P(x - x_s) <= alpha}} about every admissible steady state of \
             the joint double integrator (computed torque); alpha is the largest level inside \
             the velocity box, the local law's acceleration share and the steady-state \
             position half-width (binding: {})",
            d.binding
        ),
    };
    let (a, b) = feasible_mpc::tracking::double_integrator(u.target_q.len(), c.dt);
    let predictor = LinearModel::new(a, b).map_err(|source| RunError::Controller {
        file: s.path.clone(),
        source,
    })?;
    Ok(ControllerSetup {
        controller: Box::new(ctrl),
        frame,
        terminal,
        report,
        algorithm: c.algorithm,
        horizon: c.horizon,
        predictor: Box::new(predictor),
        compute_delay: c.compute_delay,
        tracking: Some(TrackingSchedule {
            reference: r.clone(),
            dt: c.dt,
            preview_s: c.horizon as f64 * c.dt,
        }),
        // The controller brakes within its own limits; this one holds the arm when a state
        // is refused.
        brake: Some(Brake::new(u, tracking_limits(s)?.tau_max, c.dt)),
    })
}

/// One controller step in the loop: what the controller decided, in both coordinates.
#[derive(Debug, Clone)]
pub struct ControlOutcome {
    /// The controller's state `x_k`.
    pub x: Vec<f64>,
    /// Input in controller coordinates `u_k`.
    pub u: Vec<f64>,
    /// Input to the plant (absolute torque for a robot).
    pub plant_input: Vec<f64>,
    /// Terminal level of `x_k`.
    pub terminal_level: f64,
    /// Wall-clock time of the controller step (microseconds; data only).
    pub solve_time_us: f64,
    /// The measured joint positions (robot; the plant state for models).
    pub q: Vec<f64>,
    /// The measured joint velocities (robot; empty for models).
    pub qd: Vec<f64>,
    /// The active target joint position (absolute; the fixed `q*` of a regulator; empty
    /// for models).
    pub target: Vec<f64>,
    /// The tracking plan's artificial steady state (absolute; empty for the regulators).
    pub steady_state: Vec<f64>,
    /// `max_i |x_k - f(x_{k-1}, u_{k-1})|_i`: how far the state landed from the controller's
    /// own one-step prediction (NaN at the first step, after a failed step, and when the
    /// control is computed one period ahead).
    pub model_error: f64,
}

/// The controller side of the loop, shared by the in-process runner and the controller
/// role: plant state in, plant input out. Buffers are allocated once.
pub struct LoopController {
    /// The setup.
    pub setup: ControllerSetup,
    out: ControlOutcome,
    /// The measured state of a one-period-ahead step (its prediction goes to `out.x`).
    measured: Vec<f64>,
    /// The previous step's prediction of this step's state, when there is one.
    predicted_next: Option<Vec<f64>>,
    predicted_buf: Vec<f64>,
    /// The target the reference schedule last handed the controller, and a scratch buffer.
    scheduled: Option<Vec<f64>>,
    schedule_buf: Vec<f64>,
}

impl LoopController {
    /// Wrap a built controller.
    pub fn new(setup: ControllerSetup) -> Self {
        let (n, m) = (setup.frame.coords.n, setup.frame.coords.m);
        LoopController {
            setup,
            out: ControlOutcome {
                x: vec![0.0; n],
                u: vec![0.0; m],
                plant_input: vec![0.0; m],
                terminal_level: f64::NAN,
                solve_time_us: 0.0,
                q: Vec::with_capacity(n),
                qd: Vec::with_capacity(n),
                target: Vec::with_capacity(m),
                steady_state: Vec::with_capacity(m),
                model_error: f64::NAN,
            },
            measured: vec![0.0; n],
            predicted_next: None,
            predicted_buf: vec![0.0; n],
            scheduled: None,
            schedule_buf: vec![0.0; m],
        }
    }

    /// Control periods between the state a control is computed from and the period it is
    /// applied in (`[controller] compute_delay`: 0 or 1).
    pub fn lead(&self) -> u64 {
        self.setup.compute_delay.lead()
    }

    /// One step from the plant's joint positions/velocities (robot) or state (models, in `q`).
    /// Returns the controller's report and the outcome.
    pub fn step(
        &mut self,
        k: u64,
        q: &[f64],
        qd: &[f64],
    ) -> Result<(&StepReport, &ControlOutcome), RunError> {
        let coords = &self.setup.frame.coords;
        coords.state_from_q_qd(q, qd, &mut self.out.x);
        self.keep_measured(q, qd);
        self.out.model_error = match &self.predicted_next {
            Some(p) => p
                .iter()
                .zip(&self.out.x)
                .fold(0.0_f64, |a, (p, x)| a.max((p - x).abs())),
            None => f64::NAN,
        };
        self.follow_schedule(k)?;
        self.step_on_x(k, true)
    }

    fn keep_measured(&mut self, q: &[f64], qd: &[f64]) {
        self.out.q.clear();
        self.out.q.extend_from_slice(q);
        self.out.qd.clear();
        self.out.qd.extend_from_slice(qd);
    }

    /// Hand the controller the reference's target for step `k` when it changed (a waypoint
    /// became active, or a trajectory moved on). An online target set in between stays
    /// until the schedule changes again.
    fn follow_schedule(&mut self, k: u64) -> Result<(), RunError> {
        let Some(sched) = &self.setup.tracking else {
            return Ok(());
        };
        let t = k as f64 * sched.dt;
        let t_read = if sched.reference.trajectory.is_some() {
            t + sched.preview_s
        } else {
            t
        };
        sched.reference.target_at(t_read, &mut self.schedule_buf);
        let changed = match &self.scheduled {
            Some(prev) => prev != &self.schedule_buf,
            None => true,
        };
        if changed {
            self.setup
                .controller
                .set_target(&self.schedule_buf)
                .map_err(|source| RunError::Step { k, source })?;
            let mut prev = self.scheduled.take().unwrap_or_default();
            prev.clear();
            prev.extend_from_slice(&self.schedule_buf);
            self.scheduled = Some(prev);
        }
        Ok(())
    }

    /// One step one period ahead (`[controller] compute_delay = "one-period"`): from the
    /// measured state of step `k - 1` (`q`, `qd`) and the input this controller produced
    /// last (the control sent for period `k - 1`), predict `x_k = f(x_{k-1}, u_{k-1})` with
    /// the controller's own model and step on the prediction: the outcome's `x` is the
    /// prediction, and its input is the control for period `k`. No allocation.
    pub fn step_ahead(
        &mut self,
        k: u64,
        q: &[f64],
        qd: &[f64],
    ) -> Result<(&StepReport, &ControlOutcome), RunError> {
        self.setup
            .frame
            .coords
            .state_from_q_qd(q, qd, &mut self.measured);
        self.setup
            .predictor
            .step(&self.measured, &self.out.u, &mut self.out.x);
        self.keep_measured(q, qd);
        self.out.model_error = f64::NAN;
        self.step_on_x(k, false)
    }

    /// Step on `out.x`; `measured`: `out.x` is the measured state (its prediction for the
    /// next step is kept for the model error).
    fn step_on_x(
        &mut self,
        k: u64,
        measured: bool,
    ) -> Result<(&StepReport, &ControlOutcome), RunError> {
        let coords = &self.setup.frame.coords;
        let start = Instant::now();
        let report = self
            .setup
            .controller
            .step(&self.out.x)
            .map_err(|source| RunError::Step { k, source })?;
        self.out.solve_time_us = start.elapsed().as_secs_f64() * 1e6;
        self.out.u.copy_from_slice(&report.control);
        coords.input_to_plant(&report.control, &mut self.out.plant_input);
        if report.mode == StepMode::Failed
            && self.setup.tracking.is_none()
            && let Some(brake) = self.setup.brake.as_mut()
            && brake.torque(&self.out.q, &self.out.qd, &mut self.out.plant_input)
        {
            coords.input_from_plant(&self.out.plant_input, &mut self.out.u);
        }
        self.out.terminal_level = if report.state_level.is_finite() {
            report.state_level
        } else {
            terminal_level(&self.setup.terminal, &self.out.x)
        };
        self.out.target.clear();
        if report.target.is_empty() {
            self.out.target.extend_from_slice(&coords.q_target);
        } else {
            self.out.target.extend_from_slice(&report.target);
        }
        self.out.steady_state.clear();
        self.out
            .steady_state
            .extend_from_slice(&report.steady_state);
        let n = self.out.x.len();
        let next = report.predicted.get(n..2 * n).filter(|p| {
            measured && report.mode != StepMode::Failed && p.iter().all(|v| v.is_finite())
        });
        match next {
            Some(p) => {
                // One buffer moves between `predicted_buf` and `predicted_next`.
                let mut buf = match self.predicted_next.take() {
                    Some(b) => b,
                    None => std::mem::take(&mut self.predicted_buf),
                };
                buf.copy_from_slice(p);
                self.predicted_next = Some(buf);
            }
            None => {
                if let Some(buf) = self.predicted_next.take() {
                    self.predicted_buf = buf;
                }
            }
        }
        Ok((report, &self.out))
    }

    /// Hand a new target joint position (absolute) to the controller (online re-targeting).
    /// `Err` when the controller cannot track (a regulator) or `q` is ill-formed.
    pub fn set_target(&mut self, q: &[f64]) -> Result<(), RunError> {
        self.setup
            .controller
            .set_target(q)
            .map_err(|source| RunError::Retarget { source })
    }

    /// The fallback for a refused state: `u = 0` (for a robot, `tau = g(q*)`).
    pub fn refused_input(&mut self) -> &[f64] {
        self.out.u.iter_mut().for_each(|v| *v = 0.0);
        self.setup
            .frame
            .coords
            .input_to_plant(&self.out.u, &mut self.out.plant_input);
        // A tracking loop's coordinates are absolute (`u = 0` is no torque at all): it holds
        // the last measured configuration against gravity instead.
        if self.setup.tracking.is_some()
            && let Some(brake) = self.setup.brake.as_mut()
            && brake.hold(&self.out.q, &mut self.out.plant_input)
        {
            self.setup
                .frame
                .coords
                .input_from_plant(&self.out.plant_input, &mut self.out.u);
        }
        &self.out.plant_input
    }

    /// `W`'s set, when dual-mode.
    pub fn terminal_set(&self) -> Option<&MpcSet> {
        self.setup.terminal.set()
    }
}
