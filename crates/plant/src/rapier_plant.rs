//! [`RapierPlant`]: the [`Plant`] over a [`RapierWorld`] built from a `Robot`.
//!
//! One rapier body per URDF link (fixed joints become rapier fixed multibody
//! joints, locked joints fixed joints at their locked value, mimic joints
//! rapier dof couplings `q_follower = multiplier q_leader + offset`), masses
//! from the `Robot` under the current parameters. Differences from the
//! analytic plant, by design of the two engines:
//!
//! * Coulomb friction: rapier applies dry friction as a constraint (true
//!   stiction up to the friction value); the analytic plant applies the same
//!   set-valued law as a bounded impulse per step. (The controller's model
//!   smooths it as `friction tanh(qd / v_f)`.)
//! * Joint limits: rapier solves them as unilateral constraints (with its
//!   usual stabilisation); the analytic plant applies an inelastic impulse.
//! * Integration: rapier's semi-implicit Euler is first order; at the default
//!   100 us step the two plants agree to about 1e-4 over 2 s on `arm7`.

use std::collections::VecDeque;

use feasible_model::{JointKind, Robot};
use nalgebra::{Isometry3, Translation3, UnitQuaternion};

use crate::error::PlantError;
use crate::plant::{Plant, check_state, robot_core_accessors, state_clock_accessors};
use crate::rapier_world::{BodyDesc, JointDesc, JointDescKind, RapierConfig, RapierWorld};
use crate::robot_core::{Change, PlantConfig, RobotCore};

const PLANT: &str = "rapier";

/// The robot simulated by rapier's reduced-coordinate multibody.
#[derive(Debug)]
pub struct RapierPlant {
    core: RobotCore,
    world: RapierWorld,
    /// Description index of each URDF link's body (every link has one).
    body_of_link: Vec<usize>,
    x: Vec<f64>,
    k: u64,
    t: f64,
    tau: Vec<f64>,
    q_buf: Vec<f64>,
    qd_buf: Vec<f64>,
}

fn config_err(field: impl Into<String>, reason: impl Into<String>) -> PlantError {
    PlantError::Config {
        plant: PLANT,
        field: field.into(),
        reason: reason.into(),
    }
}

/// A multibody description with the body index of every URDF link and the
/// URDF link of every body.
type Description = (Vec<BodyDesc>, Vec<usize>, Vec<usize>);

/// The multibody description of a `Robot` (one body per URDF link, parents
/// first), with link masses under the core's current parameters.
fn describe(robot: &Robot, core: &RobotCore) -> Result<Description, PlantError> {
    let nlinks = robot.links().len();
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); nlinks];
    for (ji, j) in robot.joints().iter().enumerate() {
        children
            .get_mut(j.parent)
            .ok_or_else(|| config_err(format!("joint `{}`", j.name), "parent link out of range"))?
            .push(ji);
    }
    let mut body_of_link = vec![usize::MAX; nlinks];
    let mut link_of_body = Vec::with_capacity(nlinks);
    let mut desc = Vec::with_capacity(nlinks);
    let root = robot.root_link();
    let (m, c, i) = core.link_mass(root);
    desc.push(BodyDesc {
        name: robot
            .links()
            .get(root)
            .map_or_else(String::new, |l| l.name.clone()),
        parent: None,
        joint: None,
        mass: m,
        com: c,
        inertia: i,
    });
    *body_of_link
        .get_mut(root)
        .ok_or_else(|| config_err("root", "root link out of range"))? = 0;
    link_of_body.push(root);
    let mut queue = VecDeque::from([root]);
    // Mimic leaders are resolved after every body exists.
    let mut pending_mimic: Vec<(usize, usize)> = Vec::new();
    while let Some(l) = queue.pop_front() {
        for &ji in children.get(l).map(Vec::as_slice).unwrap_or(&[]) {
            let Some(j) = robot.joints().get(ji) else {
                continue;
            };
            let parent_body = body_of_link.get(j.parent).copied().unwrap_or(usize::MAX);
            let (kind, origin) = match (j.kind, j.locked) {
                (JointKind::Fixed, _) => (JointDescKind::Fixed, j.parent_from_joint),
                (k, Some(v)) => {
                    let motion = match k {
                        JointKind::Prismatic => Isometry3::from_parts(
                            Translation3::from(j.axis * v),
                            UnitQuaternion::identity(),
                        ),
                        _ => Isometry3::from_parts(
                            Translation3::identity(),
                            UnitQuaternion::from_scaled_axis(j.axis * v),
                        ),
                    };
                    (JointDescKind::Fixed, j.parent_from_joint * motion)
                }
                (JointKind::Prismatic, None) => (JointDescKind::Prismatic, j.parent_from_joint),
                (_, None) => (JointDescKind::Revolute, j.parent_from_joint),
            };
            let moving = kind != JointDescKind::Fixed;
            let coord = if moving { core.joint_coord(ji) } else { None };
            if moving && coord.is_none() {
                return Err(config_err(
                    format!("joint `{}`", j.name),
                    "moving joint without a coordinate",
                ));
            }
            let independent = moving && robot.dof_index(&j.name).is_some();
            let limits = match (&j.limits, j.kind) {
                (Some(lim), JointKind::Revolute | JointKind::Prismatic)
                    if lim.lower.is_finite() && lim.upper.is_finite() =>
                {
                    Some((lim.lower, lim.upper))
                }
                _ => None,
            };
            let index = desc.len();
            if moving && !independent {
                pending_mimic.push((index, ji));
            }
            let (m, c, i) = core.link_mass(j.child);
            desc.push(BodyDesc {
                name: robot
                    .links()
                    .get(j.child)
                    .map_or_else(String::new, |l| l.name.clone()),
                parent: Some(parent_body),
                joint: Some(JointDesc {
                    name: j.name.clone(),
                    kind,
                    parent_from_joint: origin,
                    axis: j.axis,
                    limits,
                    coord,
                    independent,
                    mimic_of: None,
                    key: ji,
                }),
                mass: m,
                com: c,
                inertia: i,
            });
            if let Some(slot) = body_of_link.get_mut(j.child) {
                *slot = index;
            }
            link_of_body.push(j.child);
            queue.push_back(j.child);
        }
    }
    for (index, ji) in pending_mimic {
        let Some(mimic) = robot.joints().get(ji).and_then(|j| j.mimic.as_ref()) else {
            continue;
        };
        let leader = robot
            .joint_index(&mimic.leader)
            .and_then(|lj| robot.joints().get(lj))
            .and_then(|lj| body_of_link.get(lj.child).copied())
            .filter(|&b| b != usize::MAX)
            .ok_or_else(|| config_err("mimic", format!("leader `{}` not found", mimic.leader)))?;
        if let Some(j) = desc.get_mut(index).and_then(|b| b.joint.as_mut()) {
            j.mimic_of = Some((leader, mimic.multiplier, mimic.offset));
        }
    }
    if body_of_link.contains(&usize::MAX) {
        return Err(config_err("links", "a link is not connected to the root"));
    }
    Ok((desc, body_of_link, link_of_body))
}

impl RapierPlant {
    /// Builds the multibody of `robot` at `(q0, qd0)` (Robot joint order).
    pub fn new(
        robot: &Robot,
        config: &PlantConfig,
        q0: &[f64],
        qd0: &[f64],
    ) -> Result<Self, PlantError> {
        let core = RobotCore::new(PLANT, robot, config)?;
        let n = robot.dof();
        check_state(PLANT, q0, n, 0.0)?;
        check_state(PLANT, qd0, n, 0.0)?;
        let (desc, body_of_link, _link_of_body) = describe(robot, &core)?;
        let rapier_config = RapierConfig {
            step_s: config.step_s,
            gravity: config.gravity,
        };
        let world = RapierWorld::new(&desc, n, &rapier_config, q0, qd0)?;
        let mut plant = RapierPlant {
            core,
            world,
            body_of_link,
            x: vec![0.0; 2 * n],
            k: 0,
            t: 0.0,
            tau: vec![0.0; n],
            q_buf: vec![0.0; n],
            qd_buf: vec![0.0; n],
        };
        plant.apply_parameters();
        plant.sync_state();
        Ok(plant)
    }

    /// The robot this plant simulates.
    pub fn robot(&self) -> &Robot {
        &self.core.robot
    }

    /// The current parameters `p(t)` given to the model (Coulomb friction
    /// zeroed: rapier applies it as dry friction; see [`Plant::parameter_values`]).
    pub fn parameters(&self) -> &feasible_model::Parameters {
        self.core.params()
    }

    /// World pose of a URDF link (index into `Robot::links`) as rapier has it.
    pub fn world_from_link(&self, link: usize) -> Option<Isometry3<f64>> {
        self.world.world_from_body(*self.body_of_link.get(link)?)
    }

    /// Pushes the current parameters into rapier: scheduled link masses, joint damping and friction.
    fn apply_parameters(&mut self) {
        let core = &self.core;
        for l in core.scheduled_links() {
            if let Some(&b) = self.body_of_link.get(l) {
                let (m, c, i) = core.link_mass(l);
                self.world.set_body_mass(b, m, &c, &i);
            }
        }
        self.world
            .set_damping_friction(|ji| core.joint_damping_friction(ji));
    }

    fn sync_state(&mut self) {
        let n = self.tau.len();
        let (q, qd) = self.x.split_at_mut(n);
        q.copy_from_slice(self.world.q());
        qd.copy_from_slice(self.world.qd());
    }
}

impl Plant for RapierPlant {
    state_clock_accessors!();
    robot_core_accessors!(PLANT);

    fn advance(&mut self, u: &[f64], period_s: f64) -> Result<(), PlantError> {
        let n = self.tau.len();
        let t_start = self.t;
        let substeps = self.core.begin_period(PLANT, u, t_start, period_s)?;
        self.world.set_step(substeps.step());
        for (t0, t1) in substeps {
            match self.core.update_parameters(t0)? {
                Change::None => {}
                Change::Joints => self.apply_parameters(),
                Change::Inertia => {
                    self.q_buf.copy_from_slice(self.world.q());
                    self.qd_buf.copy_from_slice(self.world.qd());
                    self.core.remap_velocity(&self.q_buf, &mut self.qd_buf)?;
                    self.apply_parameters();
                    self.world.set_state(&self.q_buf, &self.qd_buf)?;
                }
            }
            self.q_buf.copy_from_slice(self.world.q());
            self.core.disturbance(self.k, t0, t1, &self.q_buf)?;
            for ((t, &ui), &d) in self.tau.iter_mut().zip(u).zip(&self.core.tau_joint) {
                *t = ui + d;
            }
            let body_of_link = &self.body_of_link;
            let wrenches = self.core.wrenches.iter().filter_map(|w| {
                body_of_link
                    .get(w.link)
                    .map(|&b| (b, w.force, w.torque, w.point_world))
            });
            self.world.substep(&self.tau, wrenches);
            self.core.accumulate((t1 - t0) / period_s);
            self.sync_state();
            check_state(PLANT, &self.x, 2 * n, t1)?;
        }
        self.t = t_start + period_s;
        self.k += 1;
        Ok(())
    }

    fn reset(&mut self, x0: &[f64]) -> Result<(), PlantError> {
        let n = self.tau.len();
        check_state(PLANT, x0, 2 * n, 0.0)?;
        self.core.restart()?;
        self.apply_parameters();
        let (q, qd) = x0.split_at(n);
        self.world.set_state(q, qd)?;
        self.sync_state();
        self.t = 0.0;
        self.k = 0;
        Ok(())
    }
}
