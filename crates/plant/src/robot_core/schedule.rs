//! The plant's parameter schedules (payload, link mass scale, joint damping and friction
//! over time) resolved against the robot, their evaluation `p(t)` with the reported
//! parameter values, and the write into the model parameters.

use feasible_model::Robot;
use nalgebra::{Matrix3, Vector3};

use super::{Change, JointMap, RobotCore, combine_inertia, model_err};
use crate::error::{PlantError, SpecError};
use crate::robot_core::PlantConfig;
use crate::spec::{Envelope, NominalParameters, ScheduleSpec, standard_parameters};

fn inertia6_to_matrix(i: &[f64; 6]) -> Matrix3<f64> {
    let [xx, yy, zz, xy, xz, yz] = *i;
    Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz)
}

#[derive(Debug, Clone)]
pub(super) enum ScheduleItem {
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

/// The resolved schedules, with the links and joints they touch.
pub(super) struct Schedules {
    pub items: Vec<ScheduleItem>,
    /// The one payload link all payload schedules name.
    pub payload_link: Option<usize>,
    /// Links touched by a mass-scale schedule, ascending.
    pub scaled_links: Vec<usize>,
    /// Joints touched by damping/friction schedules, in order of appearance.
    pub scheduled_joints: Vec<usize>,
}

/// Appends `index` to `set` unless it is there already, so that a link or joint named by
/// several schedules is reported once (in the order it first appeared).
fn insert_once(set: &mut Vec<usize>, index: usize) {
    if !set.contains(&index) {
        set.push(index);
    }
}

/// Resolves the configuration's schedules on `robot` (`joint_map` tells which joints move).
pub(super) fn resolve(
    robot: &Robot,
    joint_map: &[JointMap],
    config: &PlantConfig,
) -> Result<Schedules, PlantError> {
    let nlinks = robot.links().len();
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
                    (0..nlinks).for_each(|k| insert_once(&mut scaled_links, k));
                    None
                } else {
                    let k = link_idx(link)?;
                    insert_once(&mut scaled_links, k);
                    Some(k)
                };
                ScheduleItem::MassScale {
                    link: l,
                    scale: *scale,
                    env: profile.clone(),
                }
            }
            // Damping and friction resolve alike; only the item they become differs.
            ScheduleSpec::Damping {
                joint,
                value,
                profile,
            }
            | ScheduleSpec::Friction {
                joint,
                value,
                profile,
            } => {
                let joint = joint_idx(joint)?;
                insert_once(&mut scheduled_joints, joint);
                let (value, env) = (*value, profile.clone());
                if matches!(s, ScheduleSpec::Damping { .. }) {
                    ScheduleItem::Damping { joint, value, env }
                } else {
                    ScheduleItem::Friction { joint, value, env }
                }
            }
        };
        schedule.push(item);
    }
    scaled_links.sort_unstable();
    Ok(Schedules {
        items: schedule,
        payload_link,
        scaled_links,
        scheduled_joints,
    })
}

/// The names of the reported parameter values: `theta_norm` when anything is scheduled,
/// then the payload, the mass scales and the joint damping and friction, in the order
/// [`RobotCore::evaluate_schedule`] writes them.
pub(super) fn parameter_names(robot: &Robot, sched: &Schedules) -> Vec<String> {
    let mut names = Vec::new();
    if !sched.items.is_empty() {
        names.push("theta_norm".to_string());
    }
    if let Some(l) = sched.payload_link {
        let ln = robot.links().get(l).map_or("?", |l| l.name.as_str());
        for s in ["mass_kg", "com_x_m", "com_y_m", "com_z_m"] {
            names.push(format!("payload.{ln}.{s}"));
        }
    }
    for &l in &sched.scaled_links {
        if robot.links().get(l).is_some_and(|l| l.inertial.is_some()) {
            names.push(format!(
                "mass_scale.{}",
                robot.links().get(l).map_or("?", |l| l.name.as_str())
            ));
        }
    }
    for &j in &sched.scheduled_joints {
        let jn = robot.joints().get(j).map_or("?", |j| j.name.as_str());
        names.push(format!("damping.{jn}"));
        names.push(format!("friction.{jn}"));
    }
    names
}

impl RobotCore {
    pub(super) fn evaluate_schedule(&mut self, t: f64) -> Result<bool, PlantError> {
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
    pub(super) fn write_params(&mut self, idx: usize) -> Result<(), PlantError> {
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

    /// Evaluates `p(t)`; if it changed, makes it current (the previous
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
}
