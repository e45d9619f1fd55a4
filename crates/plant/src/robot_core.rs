//! What the two robot plants share: the plant configuration, the resolved
//! disturbances (module `disturbance`) and parameter schedules (module `schedule`), the
//! model evaluations they need (link poses for external wrenches, mass matrices for the
//! momentum-consistent parameter change), and the per-period bookkeeping.
//!
//! Parameter changes follow the paper's model (eq. 1), which carries the term
//! `(dB/dt) qd` of time-varying parameters: across a change of `p` the
//! generalized momentum `B(q, p) qd` is continuous. Both plants therefore
//! map the velocity `qd+ = B(q, p+)^-1 B(q, p-) qd-` whenever the
//! scheduled parameters change between two plant steps (a payload picked up in
//! motion slows the arm, as an inelastic capture does).

use std::path::PathBuf;

use feasible_model::{DynamicsWorkspace, JointKind, Parameters, Robot, cholesky};
use nalgebra::{DMatrix, Isometry3, Matrix3, Vector3};

use crate::error::PlantError;
use crate::plant::check_advance;
use crate::spec::{DisturbanceSpec, NominalParameters, ScheduleSpec};

mod disturbance;
mod schedule;

use disturbance::ResolvedDisturbance;
use schedule::{ScheduleItem, Schedules};

/// Configuration shared by [`RapierPlant`](crate::RapierPlant) and
/// [`AnalyticPlant`](crate::AnalyticPlant).
#[derive(Debug, Clone, PartialEq)]
pub struct PlantConfig {
    /// The plant's own integration step (s); each controller period is split
    /// into `ceil(period / step_s)` equal substeps.
    pub step_s: f64,
    /// Gravity in the world frame (m/s^2).
    pub gravity: [f64; 3],
    /// Disturbance profiles `d(t)` (summed).
    pub disturbances: Vec<DisturbanceSpec>,
    /// Parameter schedules `p(t)` (superposed).
    pub schedules: Vec<ScheduleSpec>,
    /// Folder against which relative CSV paths are resolved.
    pub base_dir: PathBuf,
}

impl Default for PlantConfig {
    fn default() -> Self {
        PlantConfig {
            step_s: 1e-4,
            gravity: [0.0, 0.0, -9.81],
            disturbances: Vec::new(),
            schedules: Vec::new(),
            base_dir: PathBuf::from("."),
        }
    }
}

impl NominalParameters for Robot {
    fn link_names(&self) -> Vec<String> {
        self.links()
            .iter()
            .filter(|l| l.inertial.is_some())
            .map(|l| l.name.clone())
            .collect()
    }

    fn link_inertial(&self, link: &str) -> Option<(f64, [f64; 3], [f64; 6])> {
        let l = self.links().get(self.link_index(link)?)?;
        Some(match &l.inertial {
            Some(i) => {
                let c = i.com();
                let m = i.inertia_in_link_axes();
                (
                    i.mass,
                    [c.x, c.y, c.z],
                    [
                        m[(0, 0)],
                        m[(1, 1)],
                        m[(2, 2)],
                        m[(0, 1)],
                        m[(0, 2)],
                        m[(1, 2)],
                    ],
                )
            }
            None => (0.0, [0.0; 3], [0.0; 6]),
        })
    }

    fn joint_dynamics(&self, joint: &str) -> Option<(f64, f64)> {
        let j = self.joints().get(self.joint_index(joint)?)?;
        Some((j.damping, j.friction))
    }
}

/// Combines two bodies rigidly attached in one frame: `(mass, com, inertia about com)`.
pub(crate) fn combine_inertia(
    a: (f64, Vector3<f64>, Matrix3<f64>),
    b: (f64, Vector3<f64>, Matrix3<f64>),
) -> (f64, Vector3<f64>, Matrix3<f64>) {
    let m = a.0 + b.0;
    if m <= 0.0 {
        return (0.0, Vector3::zeros(), a.2 + b.2);
    }
    let c = (a.1 * a.0 + b.1 * b.0) / m;
    let shift = |mass: f64, d: Vector3<f64>| {
        (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * mass
    };
    let i = a.2 + shift(a.0, a.1 - c) + b.2 + shift(b.0, b.1 - c);
    (m, c, i)
}

/// What a parameter update changed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Change {
    /// Nothing.
    None,
    /// Only joint damping/friction (no velocity remap needed).
    Joints,
    /// Link masses or the payload (remap the velocity, update bodies).
    Inertia,
}

/// A link wrench applied over one substep (world frame).
#[derive(Debug, Clone, Copy)]
pub(crate) struct LinkWrench {
    pub link: usize,
    pub force: Vector3<f64>,
    pub torque: Vector3<f64>,
    pub point_world: Vector3<f64>,
}

/// Per-joint data for mapping wrenches to generalized forces.
#[derive(Debug, Clone, Copy)]
struct JointMap {
    parent: usize,
    /// `(dof, multiplier)` of the coordinate driving this joint, if it moves.
    coord: Option<(usize, f64)>,
    revolute: bool,
}

/// The shared part of the robot plants.
#[derive(Debug)]
pub(crate) struct RobotCore {
    pub robot: Robot,
    pub ws: DynamicsWorkspace,
    /// Current parameters (`params[cur]`) and the previous ones.
    params: [Parameters; 2],
    cur: usize,
    disturbances: Vec<ResolvedDisturbance>,
    schedule: Vec<ScheduleItem>,
    payload_link: Option<usize>,
    /// Links touched by a mass-scale schedule (for reporting and the rapier bodies).
    scaled_links: Vec<usize>,
    /// Joints touched by damping/friction schedules.
    scheduled_joints: Vec<usize>,
    link_parent_joint: Vec<Option<usize>>,
    joint_map: Vec<JointMap>,
    pub link_poses: Vec<Isometry3<f64>>,
    /// Scratch: link mass scale, joint damping, joint friction (by URDF index).
    scale_buf: Vec<f64>,
    damping_buf: Vec<f64>,
    friction_buf: Vec<f64>,
    prev_scale: Vec<f64>,
    prev_damping: Vec<f64>,
    prev_friction: Vec<f64>,
    inertia_changed: bool,
    payload_buf: (f64, Vector3<f64>, Matrix3<f64>),
    pub wrenches: Vec<LinkWrench>,
    /// Generalized disturbance of the substep (joint targets plus `J^T` of wrenches).
    pub tau_d: Vec<f64>,
    /// The joint-target part of `tau_d` only.
    pub tau_joint: Vec<f64>,
    pub applied: Vec<f64>,
    m_old: DMatrix<f64>,
    m_new: DMatrix<f64>,
    rhs: Vec<f64>,
    pub names: Vec<String>,
    pub values: Vec<f64>,
    pub step_s: f64,
    pub plant: &'static str,
}

fn model_err(plant: &'static str, e: impl std::fmt::Display) -> PlantError {
    PlantError::Dynamics {
        plant,
        reason: e.to_string(),
    }
}

impl RobotCore {
    pub fn new(
        plant: &'static str,
        robot: &Robot,
        config: &PlantConfig,
    ) -> Result<Self, PlantError> {
        if !(config.step_s.is_finite() && config.step_s > 0.0) {
            return Err(PlantError::Config {
                plant,
                field: "step_s".into(),
                reason: format!("must be finite and > 0, got {}", config.step_s),
            });
        }
        let robot = robot.clone();
        let nominal = plant_parameters(plant, &robot, config.gravity)?;
        let (link_parent_joint, joint_map) = joint_maps(&robot);
        let disturbances = disturbance::resolve(&robot, config)?;
        let schedules = schedule::resolve(&robot, &joint_map, config)?;
        let names = schedule::parameter_names(&robot, &schedules);
        let mut core = Self::with_scratch(
            plant,
            robot,
            config,
            nominal,
            (link_parent_joint, joint_map),
            disturbances,
            schedules,
            names,
        );
        core.restart()?;
        Ok(core)
    }

    /// The core from its resolved parts, with every per-step buffer sized (nothing
    /// evaluated yet: [`Self::restart`] does that).
    #[allow(clippy::too_many_arguments)]
    fn with_scratch(
        plant: &'static str,
        robot: Robot,
        config: &PlantConfig,
        nominal: Parameters,
        (link_parent_joint, joint_map): (Vec<Option<usize>>, Vec<JointMap>),
        disturbances: Vec<ResolvedDisturbance>,
        schedules: Schedules,
        names: Vec<String>,
    ) -> Self {
        let ndof = robot.dof();
        let nlinks = robot.links().len();
        let njoints = robot.joints().len();
        let values = vec![0.0; names.len()];
        let ws = DynamicsWorkspace::new(&robot);
        RobotCore {
            params: [nominal.clone(), nominal],
            cur: 0,
            disturbances,
            schedule: schedules.items,
            payload_link: schedules.payload_link,
            scaled_links: schedules.scaled_links,
            scheduled_joints: schedules.scheduled_joints,
            link_parent_joint,
            joint_map,
            link_poses: vec![Isometry3::identity(); nlinks],
            scale_buf: vec![1.0; nlinks],
            damping_buf: vec![0.0; njoints],
            friction_buf: vec![0.0; njoints],
            prev_scale: vec![1.0; nlinks],
            prev_damping: robot.joints().iter().map(|j| j.damping).collect(),
            prev_friction: robot.joints().iter().map(|j| j.friction).collect(),
            inertia_changed: false,
            payload_buf: (0.0, Vector3::zeros(), Matrix3::zeros()),
            wrenches: Vec::with_capacity(config.disturbances.len()),
            tau_d: vec![0.0; ndof],
            tau_joint: vec![0.0; ndof],
            applied: vec![0.0; ndof],
            m_old: DMatrix::zeros(ndof, ndof),
            m_new: DMatrix::zeros(ndof, ndof),
            rhs: vec![0.0; ndof],
            names,
            values,
            step_s: config.step_s,
            plant,
            ws,
            robot,
        }
    }

    /// Mass matrix under the current parameters into `m`.
    pub fn mass_matrix(&mut self, q: &[f64], m: &mut DMatrix<f64>) -> Result<(), PlantError> {
        let params = &self.params[self.cur & 1];
        self.robot
            .mass_matrix(params, q, &mut self.ws, m)
            .map_err(|e| model_err(self.plant, e))
    }

    /// Forward dynamics under the current parameters.
    pub fn forward_dynamics(
        &mut self,
        q: &[f64],
        qd: &[f64],
        tau: &[f64],
        qdd: &mut [f64],
    ) -> Result<(), PlantError> {
        let params = &self.params[self.cur & 1];
        self.robot
            .forward_dynamics(params, q, qd, tau, &mut self.ws, qdd)
            .map_err(|e| model_err(self.plant, e))
    }

    /// The current parameters.
    pub fn params(&self) -> &Parameters {
        // `cur` is always 0 or 1.
        &self.params[self.cur & 1]
    }

    /// Restarts schedules (evaluated at t = 0) and disturbance generators.
    pub fn restart(&mut self) -> Result<(), PlantError> {
        for d in &mut self.disturbances {
            d.signal.restart();
        }
        self.evaluate_schedule(0.0)?;
        // Both buffers hold p(0), so the first step sees no change.
        self.write_params(0)?;
        self.write_params(1)?;
        self.applied.iter_mut().for_each(|a| *a = 0.0);
        Ok(())
    }

    /// Number of substeps and their length for a controller period.
    fn substeps(&self, period_s: f64) -> (usize, f64) {
        let n = ((period_s / self.step_s) * (1.0 - 1e-12)).ceil().max(1.0);
        let n = if n.is_finite() && n < 1e9 {
            n as usize
        } else {
            1
        };
        (n, period_s / n as f64)
    }

    /// Momentum-consistent velocity across the last parameter change:
    /// solves `B(q, p+) qd+ = B(q, p-) qd-` in place.
    pub fn remap_velocity(&mut self, q: &[f64], qd: &mut [f64]) -> Result<(), PlantError> {
        let plant = self.plant;
        let cur = self.cur & 1;
        let (a, b) = self.params.split_at(1);
        let (new, old) = if cur == 0 {
            (&a[0], &b[0])
        } else {
            (&b[0], &a[0])
        };
        self.robot
            .mass_matrix(old, q, &mut self.ws, &mut self.m_old)
            .map_err(|e| model_err(plant, e))?;
        self.robot
            .mass_matrix(new, q, &mut self.ws, &mut self.m_new)
            .map_err(|e| model_err(plant, e))?;
        for (i, r) in self.rhs.iter_mut().enumerate() {
            *r = (0..qd.len()).map(|j| self.m_old[(i, j)] * qd[j]).sum();
        }
        cholesky_solve(&mut self.m_new, &mut self.rhs).map_err(|reason| PlantError::Dynamics {
            plant,
            reason: reason.into(),
        })?;
        qd.copy_from_slice(&self.rhs);
        Ok(())
    }

    /// Mass properties `(mass, com, inertia about com)` of link `l` under the
    /// current parameters (mass scale and payload included), link frame.
    pub fn link_mass(&self, l: usize) -> (f64, Vector3<f64>, Matrix3<f64>) {
        let link = self.robot.links().get(l);
        let s = self.params().link_mass_scale(l);
        let base = match link.and_then(|k| k.inertial.as_ref()) {
            Some(i) => (i.mass * s, i.com(), i.inertia_in_link_axes() * s),
            None => (0.0, Vector3::zeros(), Matrix3::zeros()),
        };
        match self.params().payload() {
            Some(p) if p.link == l => combine_inertia(base, (p.mass, p.com, p.inertia)),
            _ => base,
        }
    }

    /// Links whose mass properties are scheduled (payload link and scaled links).
    pub fn scheduled_links(&self) -> impl Iterator<Item = usize> + '_ {
        self.payload_link.into_iter().chain(
            self.scaled_links
                .iter()
                .copied()
                .filter(move |l| Some(*l) != self.payload_link),
        )
    }

    /// Damping and Coulomb friction of joint `j` (URDF index) under the current
    /// schedule (the friction here, not in [`Self::params`], is the one applied).
    pub fn joint_damping_friction(&self, j: usize) -> (f64, f64) {
        if self.scheduled_joints.contains(&j) {
            (
                self.prev_damping.get(j).copied().unwrap_or(0.0).max(0.0),
                self.prev_friction.get(j).copied().unwrap_or(0.0).max(0.0),
            )
        } else {
            self.robot
                .joints()
                .get(j)
                .map_or((0.0, 0.0), |j| (j.damping, j.friction))
        }
    }

    /// Starts the controller period `[t_start, t_start + period_s)` of plant `plant` under
    /// the joint forces `u`: checks `u` (one finite entry per joint) and the period,
    /// resets the period's disturbance accounting and returns its substeps.
    pub fn begin_period(
        &mut self,
        plant: &'static str,
        u: &[f64],
        t_start: f64,
        period_s: f64,
    ) -> Result<Substeps, PlantError> {
        check_advance(plant, u, self.applied.len(), period_s)?;
        self.applied.iter_mut().for_each(|a| *a = 0.0);
        let (count, h) = self.substeps(period_s);
        Ok(Substeps {
            t_start,
            h,
            next: 0,
            count,
        })
    }

    /// Accumulates the substep's generalized disturbance (weight `h / period`).
    pub fn accumulate(&mut self, weight: f64) {
        for (a, t) in self.applied.iter_mut().zip(&self.tau_d) {
            *a += weight * t;
        }
    }

    /// Moving joints with their coordinate: `(URDF joint index, dof, multiplier)`.
    pub fn moving_joints(&self) -> impl Iterator<Item = (usize, usize, f64)> + '_ {
        self.joint_map
            .iter()
            .enumerate()
            .filter_map(|(ji, m)| m.coord.map(|(d, mult)| (ji, d, mult)))
    }

    /// `(dof, multiplier, offset)` of the coordinate driving joint `ji`, if it moves.
    pub fn joint_coord(&self, ji: usize) -> Option<(usize, f64, f64)> {
        self.joint_map.get(ji)?.coord?;
        self.robot.joint_coordinate(ji)
    }
}

/// The substeps `(t0, t1)` of one controller period, from [`RobotCore::begin_period`].
/// Both robot plants integrate a period over exactly these intervals, so that their
/// substep times, and the disturbance means taken over them, agree.
#[derive(Debug, Clone, Copy)]
pub struct Substeps {
    t_start: f64,
    h: f64,
    next: usize,
    count: usize,
}

impl Substeps {
    /// The length of every substep (s).
    pub fn step(&self) -> f64 {
        self.h
    }
}

impl Iterator for Substeps {
    type Item = (f64, f64);

    fn next(&mut self) -> Option<(f64, f64)> {
        if self.next >= self.count {
            return None;
        }
        let s = self.next;
        self.next += 1;
        // From `t_start` each time rather than summed, so no rounding accumulates.
        let t0 = self.t_start + s as f64 * self.h;
        let t1 = self.t_start + (s + 1) as f64 * self.h;
        Some((t0, t1))
    }
}

/// The robot's nominal parameters under `gravity`, as the plants integrate them.
fn plant_parameters(
    plant: &'static str,
    robot: &Robot,
    gravity: [f64; 3],
) -> Result<Parameters, PlantError> {
    let mut nominal = robot.nominal_parameters();
    nominal
        .set_gravity(gravity)
        .map_err(|e| model_err(plant, e))?;
    // Coulomb friction is not part of the smooth dynamics the plants
    // integrate: rapier applies it as a dry-friction constraint and the
    // analytic plant as a bounded impulse per step (true stiction), so it
    // is zeroed in the model parameters and kept in this core.
    for j in robot.joints() {
        if j.kind != JointKind::Fixed && j.locked.is_none() && j.friction != 0.0 {
            nominal
                .set_friction(robot, &j.name, 0.0)
                .map_err(|e| model_err(plant, e))?;
        }
    }
    Ok(nominal)
}

/// For each link the joint it hangs from, and for each joint its parent link, the
/// coordinate that drives it (if it moves) and its kind: the walk from a link to the
/// root that maps link wrenches to generalized forces.
fn joint_maps(robot: &Robot) -> (Vec<Option<usize>>, Vec<JointMap>) {
    let mut link_parent_joint = vec![None; robot.links().len()];
    let mut joint_map = Vec::with_capacity(robot.joints().len());
    for (ji, j) in robot.joints().iter().enumerate() {
        if let Some(slot) = link_parent_joint.get_mut(j.child) {
            *slot = Some(ji);
        }
        let moving = j.kind != JointKind::Fixed && j.locked.is_none();
        let coord = if moving {
            robot.joint_coordinate(ji).map(|(dof, m, _)| (dof, m))
        } else {
            None
        };
        joint_map.push(JointMap {
            parent: j.parent,
            coord,
            revolute: j.kind != JointKind::Prismatic,
        });
    }
    (link_parent_joint, joint_map)
}

/// In-place Cholesky solve of `m x = b` (`m` overwritten, `b` becomes `x`). No allocation.
pub(crate) fn cholesky_solve(m: &mut DMatrix<f64>, b: &mut [f64]) -> Result<(), &'static str> {
    cholesky_factor(m)?;
    cholesky_solve_factored(m, b)
}

/// In-place Cholesky factorisation `m = L L'` (lower triangle of `m` becomes `L`), by
/// the model's factorisation; the plants report its failure as a reason string.
pub(crate) fn cholesky_factor(m: &mut DMatrix<f64>) -> Result<(), &'static str> {
    if m.ncols() != m.nrows() {
        return Err("mass matrix is not square");
    }
    cholesky::factor_in_place(m, "mass matrix").map_err(|_| "mass matrix is not positive definite")
}

/// Solves `L L' x = b` with the factor from [`cholesky_factor`], in place.
pub(crate) fn cholesky_solve_factored(l: &DMatrix<f64>, b: &mut [f64]) -> Result<(), &'static str> {
    let n = b.len();
    if l.nrows() != n || l.ncols() != n {
        return Err("mass matrix has the wrong size");
    }
    cholesky::solve_in_place(l, b);
    Ok(())
}
