//! What the two robot plants share: the plant configuration, the resolved
//! disturbances and parameter schedules, the model evaluations they need
//! (link poses for external wrenches, mass matrices for the momentum-consistent
//! parameter change), and the per-period bookkeeping.
//!
//! Parameter changes follow the paper's model (eq. 1), which carries the term
//! `(dB/dt) qd` of time-varying parameters: across a change of `alpha` the
//! generalized momentum `B(q, alpha) qd` is continuous. Both plants therefore
//! map the velocity `qd+ = B(q, alpha+)^-1 B(q, alpha-) qd-` whenever the
//! scheduled parameters change between two plant steps (a payload picked up in
//! motion slows the arm, as an inelastic capture does).

use std::path::PathBuf;

use feasible_model::{DynamicsWorkspace, JointKind, Parameters, Robot};
use nalgebra::{DMatrix, Isometry3, Matrix3, Vector3};

use crate::error::{PlantError, SpecError};
use crate::signal::Signal;
use crate::spec::{
    DisturbanceSpec, Envelope, NominalParameters, ScheduleSpec, TargetSpec, standard_parameters,
};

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
    /// Parameter schedules `alpha(t)` (superposed).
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

fn inertia6_to_matrix(i: &[f64; 6]) -> Matrix3<f64> {
    let [xx, yy, zz, xy, xz, yz] = *i;
    Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz)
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

#[derive(Debug, Clone)]
enum Target {
    Joint(usize),
    Link {
        link: usize,
        force: Vector3<f64>,
        torque: Vector3<f64>,
        point: Vector3<f64>,
    },
}

#[derive(Debug, Clone)]
struct ResolvedDisturbance {
    signal: Signal,
    target: Target,
}

#[derive(Debug, Clone)]
enum ScheduleItem {
    Payload {
        mass: f64,
        com: Vector3<f64>,
        inertia: Matrix3<f64>,
        env: Envelope,
    },
    MassScale {
        /// `None`: every link.
        link: Option<usize>,
        scale: f64,
        env: Envelope,
    },
    Damping {
        joint: usize,
        value: f64,
        env: Envelope,
    },
    Friction {
        joint: usize,
        value: f64,
        env: Envelope,
    },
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
        let ndof = robot.dof();
        let nlinks = robot.links().len();
        let njoints = robot.joints().len();
        let mut nominal = robot.nominal_parameters();
        nominal
            .set_gravity(config.gravity)
            .map_err(|e| model_err(plant, e))?;
        // Coulomb friction is not part of the smooth dynamics the plants
        // integrate: rapier applies it as a dry-friction constraint and the
        // analytic plant as a bounded impulse per step (true stiction), so it
        // is zeroed in the model parameters and kept in this core.
        for j in robot.joints() {
            if j.kind != JointKind::Fixed && j.locked.is_none() && j.friction != 0.0 {
                nominal
                    .set_friction(&robot, &j.name, 0.0)
                    .map_err(|e| model_err(plant, e))?;
            }
        }
        let mut link_parent_joint = vec![None; nlinks];
        let mut joint_map = Vec::with_capacity(njoints);
        for (ji, j) in robot.joints().iter().enumerate() {
            if let Some(slot) = link_parent_joint.get_mut(j.child) {
                *slot = Some(ji);
            }
            let moving = j.kind != JointKind::Fixed && j.locked.is_none();
            let coord = if moving {
                resolve_coord(&robot, ji)
            } else {
                None
            };
            joint_map.push(JointMap {
                parent: j.parent,
                coord,
                revolute: j.kind != JointKind::Prismatic,
            });
        }
        // Disturbances.
        let mut disturbances = Vec::with_capacity(config.disturbances.len());
        for (i, d) in config.disturbances.iter().enumerate() {
            let field = format!("plant.disturbance[{i}]");
            let signal = Signal::from_spec(d, &config.base_dir).map_err(|e| e.within(&field))?;
            let target = match d.target().map_err(|e| e.within(&field))? {
                TargetSpec::Joint(name) => {
                    Target::Joint(robot.dof_index(name).ok_or_else(|| SpecError::Field {
                        field: format!("{field}.joint"),
                        reason: format!(
                            "`{name}` is not an independent joint of robot `{}` (joints: {})",
                            robot.name(),
                            robot.joint_names().join(", ")
                        ),
                    })?)
                }
                TargetSpec::Link {
                    link,
                    force,
                    torque,
                    point,
                } => Target::Link {
                    link: robot.link_index(link).ok_or_else(|| SpecError::Field {
                        field: format!("{field}.link"),
                        reason: format!("no link `{link}` in robot `{}`", robot.name()),
                    })?,
                    force: Vector3::from(force),
                    torque: Vector3::from(torque),
                    point: Vector3::from(point),
                },
            };
            disturbances.push(ResolvedDisturbance { signal, target });
        }
        // Schedules.
        let mut schedule = Vec::with_capacity(config.schedules.len());
        let mut payload_link = None;
        let mut scaled_links = Vec::new();
        let mut scheduled_joints = Vec::new();
        for (i, s) in config.schedules.iter().enumerate() {
            let field = format!("plant.schedule[{i}]");
            s.validate_fields().map_err(|e| e.within(&field))?;
            let link_idx = |name: &str| {
                robot.link_index(name).ok_or_else(|| SpecError::Field {
                    field: format!("{field}.link"),
                    reason: format!("no link `{name}` in robot `{}`", robot.name()),
                })
            };
            let joint_idx = |name: &str| -> Result<usize, SpecError> {
                let ji = robot.joint_index(name).ok_or_else(|| SpecError::Field {
                    field: format!("{field}.joint"),
                    reason: format!("no joint `{name}` in robot `{}`", robot.name()),
                })?;
                match joint_map.get(ji) {
                    Some(m) if m.coord.is_some() => Ok(ji),
                    _ => Err(SpecError::Field {
                        field: format!("{field}.joint"),
                        reason: format!("joint `{name}` is fixed or locked"),
                    }),
                }
            };
            let item = match s {
                ScheduleSpec::Payload {
                    link,
                    mass_kg,
                    com_m,
                    inertia,
                    profile,
                } => {
                    let l = link_idx(link)?;
                    if payload_link.is_some_and(|p| p != l) {
                        return Err(SpecError::Field {
                            field: format!("{field}.link"),
                            reason: "the model carries one payload link; all payload schedules must name the same link".into(),
                        }
                        .into());
                    }
                    payload_link = Some(l);
                    ScheduleItem::Payload {
                        mass: *mass_kg,
                        com: Vector3::from(*com_m),
                        inertia: inertia6_to_matrix(inertia),
                        env: profile.clone(),
                    }
                }
                ScheduleSpec::MassScale {
                    link,
                    scale,
                    profile,
                } => {
                    let l = if link == "*" {
                        for k in 0..nlinks {
                            if !scaled_links.contains(&k) {
                                scaled_links.push(k);
                            }
                        }
                        None
                    } else {
                        let k = link_idx(link)?;
                        if !scaled_links.contains(&k) {
                            scaled_links.push(k);
                        }
                        Some(k)
                    };
                    ScheduleItem::MassScale {
                        link: l,
                        scale: *scale,
                        env: profile.clone(),
                    }
                }
                ScheduleSpec::Damping {
                    joint,
                    value,
                    profile,
                } => {
                    let j = joint_idx(joint)?;
                    if !scheduled_joints.contains(&j) {
                        scheduled_joints.push(j);
                    }
                    ScheduleItem::Damping {
                        joint: j,
                        value: *value,
                        env: profile.clone(),
                    }
                }
                ScheduleSpec::Friction {
                    joint,
                    value,
                    profile,
                } => {
                    let j = joint_idx(joint)?;
                    if !scheduled_joints.contains(&j) {
                        scheduled_joints.push(j);
                    }
                    ScheduleItem::Friction {
                        joint: j,
                        value: *value,
                        env: profile.clone(),
                    }
                }
            };
            schedule.push(item);
        }
        scaled_links.sort_unstable();
        // Reported parameter names.
        let mut names = Vec::new();
        if !schedule.is_empty() {
            names.push("theta_norm".to_string());
        }
        if let Some(l) = payload_link {
            let ln = robot.links().get(l).map_or("?", |l| l.name.as_str());
            for s in ["mass_kg", "com_x_m", "com_y_m", "com_z_m"] {
                names.push(format!("payload.{ln}.{s}"));
            }
        }
        for &l in &scaled_links {
            if robot.links().get(l).is_some_and(|l| l.inertial.is_some()) {
                names.push(format!(
                    "mass_scale.{}",
                    robot.links().get(l).map_or("?", |l| l.name.as_str())
                ));
            }
        }
        for &j in &scheduled_joints {
            let jn = robot.joints().get(j).map_or("?", |j| j.name.as_str());
            names.push(format!("damping.{jn}"));
            names.push(format!("friction.{jn}"));
        }
        let values = vec![0.0; names.len()];
        let ws = DynamicsWorkspace::new(&robot);
        let mut core = RobotCore {
            params: [nominal.clone(), nominal],
            cur: 0,
            disturbances,
            schedule,
            payload_link,
            scaled_links,
            scheduled_joints,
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
        };
        core.restart()?;
        Ok(core)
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
        // Both buffers hold alpha(0), so the first step sees no change.
        self.write_params(0)?;
        self.write_params(1)?;
        self.applied.iter_mut().for_each(|a| *a = 0.0);
        Ok(())
    }

    /// Number of substeps and their length for a controller period.
    pub fn substeps(&self, period_s: f64) -> (usize, f64) {
        let n = ((period_s / self.step_s) * (1.0 - 1e-12)).ceil().max(1.0);
        let n = if n.is_finite() && n < 1e9 {
            n as usize
        } else {
            1
        };
        (n, period_s / n as f64)
    }

    fn evaluate_schedule(&mut self, t: f64) -> Result<bool, PlantError> {
        if self.schedule.is_empty() {
            return Ok(false);
        }
        self.scale_buf.iter_mut().for_each(|s| *s = 1.0);
        for (j, (d, f)) in self
            .damping_buf
            .iter_mut()
            .zip(self.friction_buf.iter_mut())
            .enumerate()
        {
            let joint = self.robot.joints().get(j);
            *d = joint.map_or(0.0, |j| j.damping);
            *f = joint.map_or(0.0, |j| j.friction);
        }
        let mut payload: (f64, Vector3<f64>, Matrix3<f64>) =
            (0.0, Vector3::zeros(), Matrix3::zeros());
        let mut theta_sq = 0.0;
        for item in &self.schedule {
            match item {
                ScheduleItem::Payload {
                    mass,
                    com,
                    inertia,
                    env,
                } => {
                    let e = env.at(t);
                    payload = combine_inertia(payload, (e * mass, *com, inertia * e));
                }
                ScheduleItem::MassScale { link, scale, env } => {
                    let dev = env.at(t) * (scale - 1.0);
                    match link {
                        Some(l) => {
                            if let Some(s) = self.scale_buf.get_mut(*l) {
                                *s += dev;
                            }
                        }
                        None => self.scale_buf.iter_mut().for_each(|s| *s += dev),
                    }
                }
                ScheduleItem::Damping { joint, value, env } => {
                    let nominal = self.robot.joints().get(*joint).map_or(0.0, |j| j.damping);
                    if let Some(d) = self.damping_buf.get_mut(*joint) {
                        *d += env.at(t) * (value - nominal);
                    }
                }
                ScheduleItem::Friction { joint, value, env } => {
                    let nominal = self.robot.joints().get(*joint).map_or(0.0, |j| j.friction);
                    if let Some(f) = self.friction_buf.get_mut(*joint) {
                        *f += env.at(t) * (value - nominal);
                    }
                }
            }
        }
        // theta: payload standard parameters, mass-scale deviations, joint deltas.
        if self.payload_link.is_some() {
            let p = &payload;
            let sp = standard_parameters(
                p.0,
                [p.1.x, p.1.y, p.1.z],
                [
                    p.2[(0, 0)],
                    p.2[(1, 1)],
                    p.2[(2, 2)],
                    p.2[(0, 1)],
                    p.2[(0, 2)],
                    p.2[(1, 2)],
                ],
            );
            theta_sq += sp.iter().map(|v| v * v).sum::<f64>();
        }
        for &l in &self.scaled_links {
            let s = self.scale_buf.get(l).copied().unwrap_or(1.0);
            if let Some(nom) = self
                .robot
                .links()
                .get(l)
                .and_then(|link| self.robot.link_inertial(&link.name))
            {
                let sp = standard_parameters(nom.0, nom.1, nom.2);
                theta_sq += (s - 1.0).powi(2) * sp.iter().map(|v| v * v).sum::<f64>();
            }
        }
        for &j in &self.scheduled_joints {
            if let Some(joint) = self.robot.joints().get(j) {
                let dd = self.damping_buf.get(j).copied().unwrap_or(0.0) - joint.damping;
                let df = self.friction_buf.get(j).copied().unwrap_or(0.0) - joint.friction;
                theta_sq += dd * dd + df * df;
            }
        }
        let inertia_changed = payload != self.payload_buf || self.scale_buf != self.prev_scale;
        let changed = inertia_changed
            || self.damping_buf != self.prev_damping
            || self.friction_buf != self.prev_friction;
        self.inertia_changed = inertia_changed;
        self.payload_buf = payload;
        self.prev_scale.copy_from_slice(&self.scale_buf);
        self.prev_damping.copy_from_slice(&self.damping_buf);
        self.prev_friction.copy_from_slice(&self.friction_buf);
        // Report.
        let mut slots = self.values.iter_mut();
        let mut put = |v: f64| {
            if let Some(slot) = slots.next() {
                *slot = v;
            }
        };
        put(theta_sq.sqrt());
        if self.payload_link.is_some() {
            put(payload.0);
            put(payload.1.x);
            put(payload.1.y);
            put(payload.1.z);
        }
        for &l in &self.scaled_links {
            if self
                .robot
                .links()
                .get(l)
                .is_some_and(|l| l.inertial.is_some())
            {
                put(self.scale_buf.get(l).copied().unwrap_or(1.0));
            }
        }
        for &j in &self.scheduled_joints {
            put(self.damping_buf.get(j).copied().unwrap_or(0.0));
            put(self.friction_buf.get(j).copied().unwrap_or(0.0));
        }
        Ok(changed)
    }

    /// Writes the evaluated schedule into `params[idx]` (scheduled items only).
    fn write_params(&mut self, idx: usize) -> Result<(), PlantError> {
        if self.schedule.is_empty() {
            return Ok(());
        }
        let plant = self.plant;
        let robot = &self.robot;
        let params = &mut self.params[idx & 1];
        if let Some(l) = self.payload_link {
            let name = robot.links().get(l).map_or("", |l| l.name.as_str());
            let (m, c, i) = &self.payload_buf;
            let inertia = [
                [i[(0, 0)], i[(0, 1)], i[(0, 2)]],
                [i[(1, 0)], i[(1, 1)], i[(1, 2)]],
                [i[(2, 0)], i[(2, 1)], i[(2, 2)]],
            ];
            params
                .set_payload(robot, name, *m, [c.x, c.y, c.z], inertia)
                .map_err(|e| model_err(plant, e))?;
        }
        for &l in &self.scaled_links {
            let name = robot.links().get(l).map_or("", |l| l.name.as_str());
            let s = self.scale_buf.get(l).copied().unwrap_or(1.0).max(0.0);
            params
                .set_link_mass_scale(robot, name, s)
                .map_err(|e| model_err(plant, e))?;
        }
        for &j in &self.scheduled_joints {
            let name = robot.joints().get(j).map_or("", |j| j.name.as_str());
            let d = self.damping_buf.get(j).copied().unwrap_or(0.0).max(0.0);
            // Coulomb friction stays out of the model's parameters: both plants
            // apply it as dry friction (see `joint_damping_friction`).
            params
                .set_damping(robot, name, d)
                .map_err(|e| model_err(plant, e))?;
        }
        Ok(())
    }

    /// Evaluates `alpha(t)`; if it changed, makes it current (the previous
    /// parameters stay available for [`Self::remap_velocity`]).
    pub fn update_parameters(&mut self, t: f64) -> Result<Change, PlantError> {
        if !self.evaluate_schedule(t)? {
            return Ok(Change::None);
        }
        let next = 1 - (self.cur & 1);
        self.write_params(next)?;
        self.cur = next;
        Ok(if self.inertia_changed {
            Change::Inertia
        } else {
            Change::Joints
        })
    }

    /// Momentum-consistent velocity across the last parameter change:
    /// solves `B(q, alpha+) qd+ = B(q, alpha-) qd-` in place.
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

    /// Evaluates the disturbances over the substep `[t0, t1)` of period `k` at
    /// configuration `q`: fills `tau_d` (generalized force, link wrenches mapped
    /// by `J^T`) and `wrenches` (for plants that apply them physically).
    pub fn disturbance(&mut self, k: u64, t0: f64, t1: f64, q: &[f64]) -> Result<(), PlantError> {
        self.tau_d.iter_mut().for_each(|v| *v = 0.0);
        self.tau_joint.iter_mut().for_each(|v| *v = 0.0);
        self.wrenches.clear();
        if self.disturbances.is_empty() {
            return Ok(());
        }
        let needs_poses = self
            .disturbances
            .iter()
            .any(|d| matches!(d.target, Target::Link { .. }));
        if needs_poses {
            self.robot
                .world_from_links(q, &mut self.ws, &mut self.link_poses)
                .map_err(|e| model_err(self.plant, e))?;
        }
        for d in &mut self.disturbances {
            let s = d.signal.mean(k, t0, t1);
            match &d.target {
                Target::Joint(i) => {
                    if let Some(t) = self.tau_d.get_mut(*i) {
                        *t += s;
                    }
                    if let Some(t) = self.tau_joint.get_mut(*i) {
                        *t += s;
                    }
                }
                Target::Link {
                    link,
                    force,
                    torque,
                    point,
                } => {
                    let pose = self
                        .link_poses
                        .get(*link)
                        .copied()
                        .unwrap_or_else(Isometry3::identity);
                    let w = LinkWrench {
                        link: *link,
                        force: force * s,
                        torque: torque * s,
                        point_world: (pose * nalgebra::Point3::from(*point)).coords,
                    };
                    self.wrenches.push(w);
                }
            }
        }
        for w in &self.wrenches {
            // Walk from the link to the root through the joints.
            let mut link = w.link;
            for _ in 0..self.joint_map.len() + 1 {
                let Some(ji) = self.link_parent_joint.get(link).copied().flatten() else {
                    break;
                };
                let (Some(jm), Some(joint)) = (self.joint_map.get(ji), self.robot.joints().get(ji))
                else {
                    break;
                };
                if let Some((dof, mult)) = jm.coord {
                    let parent_pose = self
                        .link_poses
                        .get(jm.parent)
                        .copied()
                        .unwrap_or_else(Isometry3::identity);
                    let frame = parent_pose * joint.parent_from_joint;
                    let axis = frame.rotation * joint.axis;
                    let gf = if jm.revolute {
                        let r = w.point_world - frame.translation.vector;
                        axis.dot(&(w.torque + r.cross(&w.force)))
                    } else {
                        axis.dot(&w.force)
                    };
                    if let Some(t) = self.tau_d.get_mut(dof) {
                        *t += mult * gf;
                    }
                }
                link = jm.parent;
            }
        }
        Ok(())
    }

    /// Starts a period's disturbance accounting.
    pub fn begin_period(&mut self) {
        self.applied.iter_mut().for_each(|a| *a = 0.0);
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
        resolve_coord_offset(&self.robot, ji)
    }
}

/// In-place Cholesky solve of `m x = b` (`m` overwritten, `b` becomes `x`). No allocation.
pub(crate) fn cholesky_solve(m: &mut DMatrix<f64>, b: &mut [f64]) -> Result<(), &'static str> {
    cholesky_factor(m)?;
    cholesky_solve_factored(m, b)
}

/// In-place Cholesky factorisation `m = L L'` (lower triangle of `m` becomes `L`).
pub(crate) fn cholesky_factor(m: &mut DMatrix<f64>) -> Result<(), &'static str> {
    let n = m.nrows();
    if m.ncols() != n {
        return Err("mass matrix is not square");
    }
    for j in 0..n {
        let mut d = m[(j, j)];
        for k in 0..j {
            d -= m[(j, k)] * m[(j, k)];
        }
        if !(d > 0.0 && d.is_finite()) {
            return Err("mass matrix is not positive definite");
        }
        let d = d.sqrt();
        m[(j, j)] = d;
        for i in j + 1..n {
            let mut s = m[(i, j)];
            for k in 0..j {
                s -= m[(i, k)] * m[(j, k)];
            }
            m[(i, j)] = s / d;
        }
    }
    Ok(())
}

/// Solves `L L' x = b` with the factor from [`cholesky_factor`], in place.
pub(crate) fn cholesky_solve_factored(l: &DMatrix<f64>, b: &mut [f64]) -> Result<(), &'static str> {
    let n = b.len();
    if l.nrows() != n || l.ncols() != n {
        return Err("mass matrix has the wrong size");
    }
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[(i, k)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l[(k, i)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
    Ok(())
}

/// `(dof, multiplier, offset)`: `q_joint = multiplier * q[dof] + offset` (following mimic chains).
fn resolve_coord_offset(robot: &Robot, ji: usize) -> Option<(usize, f64, f64)> {
    let mut j = robot.joints().get(ji)?;
    let (mut mult, mut offset) = (1.0, 0.0);
    for _ in 0..32 {
        if let Some(d) = robot.dof_index(&j.name) {
            return Some((d, mult, offset));
        }
        let m = j.mimic.as_ref()?;
        // q_j = m q_l + o, q_l = mult_l q + off_l  =>  compose.
        offset += mult * m.offset;
        mult *= m.multiplier;
        j = robot.joints().get(robot.joint_index(&m.leader)?)?;
    }
    None
}

/// `(dof, multiplier)` of the coordinate that drives joint `ji` (following mimic chains).
fn resolve_coord(robot: &Robot, ji: usize) -> Option<(usize, f64)> {
    let mut j = robot.joints().get(ji)?;
    let mut mult = 1.0;
    for _ in 0..32 {
        if let Some(d) = robot.dof_index(&j.name) {
            return Some((d, mult));
        }
        let m = j.mimic.as_ref()?;
        mult *= m.multiplier;
        j = robot.joints().get(robot.joint_index(&m.leader)?)?;
    }
    None
}
