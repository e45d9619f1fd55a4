//! [`RapierWorld`]: the rapier side of [`RapierPlant`](crate::RapierPlant): the robot simulated as a reduced-coordinate multibody in
//! rapier (`rapier3d-f64`), built from the same parsed `Robot` as the controller.
//!
//! * One rigid body per link, the root fixed to the world, one multibody joint
//!   per URDF joint (revolute/continuous, prismatic, fixed) with the URDF
//!   origin as the parent-side frame and the joint axis mapped to rapier's
//!   joint `x` axis; link mass, centre of mass and inertia from the `Robot`
//!   (the inertia tensor diagonalised into principal moments and frame).
//! * Joint torques are applied each substep as equal and opposite couples on
//!   the child and parent bodies about the joint axis (forces at a common
//!   point for prismatic joints): the multibody's generalized force
//!   `J^T F` of such a pair is exactly the torque on that joint and zero on
//!   every other joint, because the pair's net wrench on anything upstream is zero.
//! * rapier's default joint damping (0.1 on angular joints) is replaced by the
//!   URDF damping (scheduled), friction by rapier's per-dof dry friction
//!   (MuJoCo's `frictionloss`) with the URDF/scheduled value; position limits
//!   are rapier joint limits (physical stops); gravity `-9.81 z`.
//! * One rapier step per plant substep, with one solver iteration (no
//!   contacts; the iterations only serve joint limits), no sleeping, no colliders.
//!
//! rapier integrates the multibody with semi-implicit (symplectic) Euler with
//! implicit damping and a linearly-implicit Coriolis term, a first-order
//! method: agreement with the RK4 [`AnalyticPlant`](crate::AnalyticPlant)
//! improves linearly with the substep.

use std::f64::consts::FRAC_PI_2;

use nalgebra::{Matrix3, SymmetricEigen, UnitQuaternion, Vector3};
use rapier3d_f64::math::{Pose, Rotation, Vector};
use rapier3d_f64::prelude::*;

use crate::error::PlantError;

/// Kind of a joint in a [`BodyDesc`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointDescKind {
    /// Rotation about the axis (limited or continuous).
    Revolute,
    /// Translation along the axis.
    Prismatic,
    /// Rigid attachment.
    Fixed,
}

/// The joint connecting a body to its parent.
#[derive(Debug, Clone, PartialEq)]
pub struct JointDesc {
    /// Joint name.
    pub name: String,
    /// Kind.
    pub kind: JointDescKind,
    /// Pose of the joint frame in the parent link frame (URDF `<origin>`).
    pub parent_from_joint: nalgebra::Isometry3<f64>,
    /// Unit axis in the joint frame.
    pub axis: Vector3<f64>,
    /// Position limits `(lower, upper)`, `None` for continuous/unlimited.
    pub limits: Option<(f64, f64)>,
    /// For a moving joint: `(state dof, multiplier, offset)` with
    /// `q_joint = multiplier * q[dof] + offset` (1, 0 for an independent joint).
    pub coord: Option<(usize, f64, f64)>,
    /// Whether this joint is an independent coordinate (torque input, state output).
    pub independent: bool,
    /// For a mimic follower: `(description index of the leader joint's child body, multiplier, offset)`.
    pub mimic_of: Option<(usize, f64, f64)>,
    /// Caller's key for this joint (the URDF joint index), passed back by
    /// [`RapierWorld::set_damping_friction`].
    pub key: usize,
}

/// One rigid body of a multibody description (a URDF link).
#[derive(Debug, Clone, PartialEq)]
pub struct BodyDesc {
    /// Link name.
    pub name: String,
    /// Index of the parent body in the description (`None` for the root, fixed to the world).
    pub parent: Option<usize>,
    /// Joint to the parent (ignored for the root).
    pub joint: Option<JointDesc>,
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass, link frame (m).
    pub com: Vector3<f64>,
    /// Inertia about the centre of mass, link axes (kg m^2).
    pub inertia: Matrix3<f64>,
}

/// Smallest principal moment given to rapier (kg m^2): rapier inverts the
/// inertia, and a zero moment would make it singular (a point-mass link).
pub const MIN_PRINCIPAL_INERTIA: f64 = 1e-12;

fn to_vec(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x, v.y, v.z)
}

fn to_rot(q: &UnitQuaternion<f64>) -> Rotation {
    Rotation::from_xyzw(q.i, q.j, q.k, q.w)
}

fn to_pose(iso: &nalgebra::Isometry3<f64>) -> Pose {
    Pose::from_parts(to_vec(&iso.translation.vector), to_rot(&iso.rotation))
}

/// A rotation taking the unit `x` axis to `axis`.
fn x_to_axis(axis: &Vector3<f64>) -> UnitQuaternion<f64> {
    let x = Vector3::x();
    match UnitQuaternion::rotation_between(&x, axis) {
        Some(r) => r,
        // Antiparallel: half turn about any axis orthogonal to x.
        None => UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 2.0 * FRAC_PI_2),
    }
}

/// rapier mass properties of a body: principal moments and frame from the
/// symmetric eigen-decomposition, a right-handed frame, moments clamped to
/// [`MIN_PRINCIPAL_INERTIA`].
pub fn mass_properties(mass: f64, com: &Vector3<f64>, inertia: &Matrix3<f64>) -> MassProperties {
    let sym = (inertia + inertia.transpose()) * 0.5;
    let eig = SymmetricEigen::new(sym);
    let mut frame = eig.eigenvectors;
    let mut moments = eig.eigenvalues;
    if frame.determinant() < 0.0 {
        frame.swap_columns(1, 2);
        moments.swap_rows(1, 2);
    }
    let rot = UnitQuaternion::from_matrix(&frame);
    let principal = Vector::new(
        moments.x.max(MIN_PRINCIPAL_INERTIA),
        moments.y.max(MIN_PRINCIPAL_INERTIA),
        moments.z.max(MIN_PRINCIPAL_INERTIA),
    );
    MassProperties::with_principal_inertia_frame(to_vec(com), mass, principal, to_rot(&rot))
}

/// Configuration of the rapier world.
#[derive(Debug, Clone, PartialEq)]
pub struct RapierConfig {
    /// Integration step (s): one rapier step per substep.
    pub step_s: f64,
    /// Gravity in the world frame (m/s^2).
    pub gravity: [f64; 3],
}

impl Default for RapierConfig {
    fn default() -> Self {
        RapierConfig {
            step_s: 1e-4,
            gravity: [0.0, 0.0, -9.81],
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct DofSlot {
    kind: JointDescKind,
    child: RigidBodyHandle,
    parent: RigidBodyHandle,
    /// Axis in the child link frame.
    axis_child: Vector,
    coord: (usize, f64, f64),
    key: usize,
}

/// The rapier world of a multibody description, stepped one substep at a time.
pub struct RapierWorld {
    world: PhysicsWorld,
    bodies: Vec<RigidBodyHandle>,
    /// Every moving joint (independent and mimic followers), description order.
    moving: Vec<DofSlot>,
    /// Index into `moving` of each state dof.
    dofs: Vec<usize>,
    /// Multibody joint handle of any moving joint (all links share one multibody).
    any_joint: Option<MultibodyJointHandle>,
    q: Vec<f64>,
    qd: Vec<f64>,
    /// `(link id, assembly id)` of each moving joint.
    assembly: Vec<(usize, usize)>,
    disp: Vec<f64>,
}

impl std::fmt::Debug for RapierWorld {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RapierWorld")
            .field("bodies", &self.bodies.len())
            .field("dofs", &self.dofs.len())
            .field("moving", &self.moving.len())
            .finish()
    }
}

const PLANT: &str = "rapier";

fn config_err(field: impl Into<String>, reason: impl Into<String>) -> PlantError {
    PlantError::Config {
        plant: PLANT,
        field: field.into(),
        reason: reason.into(),
    }
}

impl RapierWorld {
    /// Builds the world: bodies in description order (parents before children),
    /// `ndof` state coordinates, initial joint positions `q0` and velocities `qd0`.
    pub fn new(
        desc: &[BodyDesc],
        ndof: usize,
        config: &RapierConfig,
        q0: &[f64],
        qd0: &[f64],
    ) -> Result<Self, PlantError> {
        if !(config.step_s.is_finite() && config.step_s > 0.0) {
            return Err(config_err(
                "step_s",
                format!("must be finite and > 0, got {}", config.step_s),
            ));
        }
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(config.gravity[0], config.gravity[1], config.gravity[2]);
        world.integration_parameters.dt = config.step_s;
        world.integration_parameters.num_solver_iterations = 1;
        let mut bodies = Vec::with_capacity(desc.len());
        let mut moving = Vec::new();
        let mut dofs: Vec<Option<usize>> = vec![None; ndof];
        let mut any_joint = None;
        let mut couplings = Vec::new();
        // World poses at q = 0 (the multibody is then moved to q0 through its coordinates).
        let mut world_from_link: Vec<nalgebra::Isometry3<f64>> = Vec::with_capacity(desc.len());
        for (i, b) in desc.iter().enumerate() {
            let pose = match (b.parent, &b.joint) {
                (None, _) => nalgebra::Isometry3::identity(),
                (Some(p), Some(j)) if p < i => {
                    let parent_pose = world_from_link
                        .get(p)
                        .copied()
                        .ok_or_else(|| config_err(&b.name, "parent out of order"))?;
                    parent_pose * j.parent_from_joint
                }
                (Some(_), _) => {
                    return Err(config_err(
                        &b.name,
                        "a non-root body needs a joint and a parent listed before it",
                    ));
                }
            };
            world_from_link.push(pose);
            let builder = if b.parent.is_none() {
                RigidBodyBuilder::fixed()
            } else {
                RigidBodyBuilder::dynamic()
            };
            let rb = builder
                .pose(to_pose(&pose))
                .can_sleep(false)
                .additional_mass_properties(mass_properties(b.mass, &b.com, &b.inertia))
                .build();
            let handle = world.bodies.insert(rb);
            bodies.push(handle);
            let (Some(p), Some(j)) = (b.parent, &b.joint) else {
                continue;
            };
            let parent = bodies
                .get(p)
                .copied()
                .ok_or_else(|| config_err(&b.name, "parent out of order"))?;
            let axis = j.axis.try_normalize(1e-12).ok_or_else(|| {
                config_err(format!("joint `{}`.axis", j.name), "axis must be nonzero")
            })?;
            let r_axis = x_to_axis(&axis);
            let frame1 = j.parent_from_joint
                * nalgebra::Isometry3::from_parts(nalgebra::Translation3::identity(), r_axis);
            let frame2 =
                nalgebra::Isometry3::from_parts(nalgebra::Translation3::identity(), r_axis);
            let (mask, limit_axis) = match j.kind {
                JointDescKind::Revolute => (JointAxesMask::LOCKED_REVOLUTE_AXES, JointAxis::AngX),
                JointDescKind::Prismatic => (JointAxesMask::LOCKED_PRISMATIC_AXES, JointAxis::LinX),
                JointDescKind::Fixed => (JointAxesMask::LOCKED_FIXED_AXES, JointAxis::LinX),
            };
            let mut jb = GenericJointBuilder::new(mask)
                .local_frame1(to_pose(&frame1))
                .local_frame2(to_pose(&frame2))
                .contacts_enabled(false);
            if let (Some((lo, hi)), true) = (j.limits, j.kind != JointDescKind::Fixed)
                && lo.is_finite()
                && hi.is_finite()
            {
                jb = jb.limits(limit_axis, [lo, hi]);
            }
            let jh = world
                .multibody_joints
                .insert(parent, handle, jb.build(), true)
                .ok_or_else(|| {
                    config_err(
                        format!("joint `{}`", j.name),
                        "rapier refused the multibody joint (loop or second parent)",
                    )
                })?;
            if j.kind == JointDescKind::Fixed {
                continue;
            }
            let coord = j.coord.ok_or_else(|| {
                config_err(
                    format!("joint `{}`", j.name),
                    "a moving joint needs a coordinate",
                )
            })?;
            if coord.0 >= ndof {
                return Err(config_err(
                    format!("joint `{}`", j.name),
                    format!("dof {} >= {ndof}", coord.0),
                ));
            }
            if j.independent {
                let slot = dofs
                    .get_mut(coord.0)
                    .ok_or_else(|| config_err(format!("joint `{}`", j.name), "dof out of range"))?;
                *slot = Some(moving.len());
            }
            if let Some((leader, mult, offset)) = j.mimic_of {
                couplings.push((leader, handle, j.kind, mult, offset));
            }
            moving.push(DofSlot {
                kind: j.kind,
                child: handle,
                parent,
                axis_child: to_vec(&axis),
                coord,
                key: j.key,
            });
            any_joint = Some(jh);
        }
        let dofs = dofs
            .into_iter()
            .enumerate()
            .map(|(i, s)| s.ok_or_else(|| config_err("dofs", format!("no joint for dof {i}"))))
            .collect::<Result<Vec<_>, _>>()?;
        // Mimic couplings, now that link ids are final.
        for (leader_index, follower, fk, mult, offset) in couplings {
            let axis = |k: JointDescKind| if k == JointDescKind::Revolute { 3 } else { 0 };
            let lk = desc
                .get(leader_index)
                .and_then(|b| b.joint.as_ref())
                .map_or(JointDescKind::Fixed, |j| j.kind);
            let leader = bodies
                .get(leader_index)
                .copied()
                .ok_or_else(|| config_err("mimic", "leader body out of range"))?;
            if lk == JointDescKind::Fixed {
                return Err(config_err("mimic", "the leader of a mimic joint must move"));
            }
            let (Some(l1), Some(l2)) = (
                world.multibody_joints.rigid_body_link(leader).copied(),
                world.multibody_joints.rigid_body_link(follower).copied(),
            ) else {
                return Err(config_err(
                    "mimic",
                    "coupled joints are not in the multibody",
                ));
            };
            if let Some(mb) = world.multibody_joints.get_multibody_mut(l1.multibody) {
                mb.add_dof_coupling(MultibodyDofCoupling {
                    link1: l1.id,
                    dof1: 0,
                    axis1: axis(lk),
                    link2: l2.id,
                    dof2: 0,
                    axis2: axis(fk),
                    coeff: mult,
                    offset,
                });
            }
        }
        let mut w = RapierWorld {
            world,
            bodies,
            moving,
            dofs,
            any_joint,
            q: vec![0.0; ndof],
            qd: vec![0.0; ndof],
            assembly: Vec::new(),
            disp: Vec::new(),
        };
        // Resolve the root type (fixed base: no root dofs) so assembly ids are final.
        if let Some((mb, _)) = w
            .any_joint
            .and_then(|jh| w.world.multibody_joints.get_mut(jh))
        {
            mb.forward_kinematics(&w.world.bodies, true);
        }
        w.refresh_assembly()?;
        w.set_damping_friction(|_| (0.0, 0.0));
        w.set_state(q0, qd0)?;
        Ok(w)
    }

    fn refresh_assembly(&mut self) -> Result<(), PlantError> {
        self.assembly.clear();
        for slot in &self.moving {
            let loc = (|| {
                let link = self.world.multibody_joints.rigid_body_link(slot.child)?;
                let mb = self.world.multibody_joints.get_multibody(link.multibody)?;
                let l = mb.link(link.id)?;
                Some((link.id, l.assembly_id()))
            })()
            .ok_or_else(|| config_err("multibody", "a moving joint lost its multibody link"))?;
            self.assembly.push(loc);
        }
        let n = self
            .any_joint
            .and_then(|jh| self.world.multibody_joints.get(jh))
            .map_or(0, |(mb, _)| mb.ndofs());
        self.disp = vec![0.0; n];
        Ok(())
    }

    /// Sets joint positions and velocities (state dof order); mimic followers follow.
    pub fn set_state(&mut self, q: &[f64], qd: &[f64]) -> Result<(), PlantError> {
        let n = self.dofs.len();
        if q.len() != n || qd.len() != n {
            return Err(PlantError::StateDimension {
                plant: PLANT,
                got: q.len() + qd.len(),
                expected: 2 * n,
            });
        }
        let Some(jh) = self.any_joint else {
            return Ok(());
        };
        let Some((mb, _)) = self.world.multibody_joints.get_mut(jh) else {
            return Err(config_err("multibody", "missing"));
        };
        self.disp.iter_mut().for_each(|d| *d = 0.0);
        for (slot, &(link_id, a)) in self.moving.iter().zip(&self.assembly) {
            let (dof, mult, offset) = slot.coord;
            let target = mult * q.get(dof).copied().unwrap_or(0.0) + offset;
            let now = mb.link(link_id).map_or(0.0, |l| {
                let c = l.joint().coords();
                if slot.kind == JointDescKind::Revolute {
                    c[3]
                } else {
                    c[0]
                }
            });
            if let Some(d) = self.disp.get_mut(a) {
                *d = target - now;
            }
        }
        mb.apply_displacements(&self.disp);
        let mut v = mb.generalized_velocity_mut();
        v.fill(0.0);
        for (slot, &(_, a)) in self.moving.iter().zip(&self.assembly) {
            let (dof, mult, _) = slot.coord;
            if let Some(vel) = v.get_mut(a) {
                *vel = mult * qd.get(dof).copied().unwrap_or(0.0);
            }
        }
        mb.forward_kinematics(&self.world.bodies, false);
        mb.update_rigid_bodies(&mut self.world.bodies, true);
        self.read_state();
        Ok(())
    }

    /// Sets viscous damping and dry friction of every moving joint from its key.
    pub fn set_damping_friction(&mut self, mut of_key: impl FnMut(usize) -> (f64, f64)) {
        let Some(jh) = self.any_joint else { return };
        let Some((mb, _)) = self.world.multibody_joints.get_mut(jh) else {
            return;
        };
        mb.damping_mut().fill(0.0);
        mb.frictions_mut().fill(0.0);
        for (slot, &(_, a)) in self.moving.iter().zip(&self.assembly) {
            let (d, f) = of_key(slot.key);
            if let Some(x) = mb.damping_mut().get_mut(a) {
                *x = d;
            }
            if let Some(x) = mb.frictions_mut().get_mut(a) {
                *x = f;
            }
        }
    }

    /// Sets the integration step (s) of the next rapier steps.
    pub fn set_step(&mut self, step_s: f64) {
        self.world.integration_parameters.dt = step_s;
    }

    /// Replaces the mass properties of body `index` (description order).
    pub fn set_body_mass(
        &mut self,
        index: usize,
        mass: f64,
        com: &Vector3<f64>,
        inertia: &Matrix3<f64>,
    ) {
        if let Some(rb) = self
            .bodies
            .get(index)
            .and_then(|h| self.world.bodies.get_mut(*h))
        {
            rb.set_additional_mass_properties(mass_properties(mass, com, inertia), true);
        }
    }

    /// One rapier step of `step_s` holding joint forces `tau` (state dof order)
    /// and external wrenches `(body, force, torque, world point)` (world frame).
    pub fn substep(
        &mut self,
        tau: &[f64],
        wrenches: impl Iterator<Item = (usize, Vector3<f64>, Vector3<f64>, Vector3<f64>)>,
    ) {
        for h in &self.bodies {
            if let Some(rb) = self.world.bodies.get_mut(*h) {
                rb.reset_forces(false);
                rb.reset_torques(false);
            }
        }
        for (&m, &t) in self.dofs.iter().zip(tau) {
            let Some(slot) = self.moving.get(m) else {
                continue;
            };
            let (axis_w, point) = match self.world.bodies.get(slot.child) {
                Some(child) => (
                    child.position().rotation * slot.axis_child,
                    child.center_of_mass(),
                ),
                None => continue,
            };
            match slot.kind {
                JointDescKind::Revolute => {
                    if let Some(c) = self.world.bodies.get_mut(slot.child) {
                        c.add_torque(axis_w * t, false);
                    }
                    if let Some(p) = self.world.bodies.get_mut(slot.parent) {
                        p.add_torque(axis_w * -t, false);
                    }
                }
                JointDescKind::Prismatic => {
                    if let Some(c) = self.world.bodies.get_mut(slot.child) {
                        c.add_force_at_point(axis_w * t, point, false);
                    }
                    if let Some(p) = self.world.bodies.get_mut(slot.parent) {
                        p.add_force_at_point(axis_w * -t, point, false);
                    }
                }
                JointDescKind::Fixed => {}
            }
        }
        for (body, f, t, p) in wrenches {
            if let Some(rb) = self
                .bodies
                .get(body)
                .and_then(|h| self.world.bodies.get_mut(*h))
            {
                rb.add_force_at_point(to_vec(&f), to_vec(&p), false);
                rb.add_torque(to_vec(&t), false);
            }
        }
        self.world.step();
        self.read_state();
    }

    fn read_state(&mut self) {
        let Some(jh) = self.any_joint else { return };
        let Some((mb, _)) = self.world.multibody_joints.get(jh) else {
            return;
        };
        for (i, &m) in self.dofs.iter().enumerate() {
            let (Some(slot), Some(&(link_id, a))) = (self.moving.get(m), self.assembly.get(m))
            else {
                continue;
            };
            let Some(link) = mb.link(link_id) else {
                continue;
            };
            let coords = link.joint().coords();
            let qi = if slot.kind == JointDescKind::Revolute {
                coords[3]
            } else {
                coords[0]
            };
            if let Some(q) = self.q.get_mut(i) {
                *q = qi;
            }
            if let (Some(qd), Some(&v)) = (self.qd.get_mut(i), mb.generalized_velocity().get(a)) {
                *qd = v;
            }
        }
    }

    /// Joint positions (state dof order).
    pub fn q(&self) -> &[f64] {
        &self.q
    }

    /// Joint velocities (state dof order).
    pub fn qd(&self) -> &[f64] {
        &self.qd
    }

    /// World pose of body `index` (description order).
    pub fn world_from_body(&self, index: usize) -> Option<nalgebra::Isometry3<f64>> {
        let rb = self.world.bodies.get(*self.bodies.get(index)?)?;
        let p = rb.position();
        let t = p.translation;
        let r = p.rotation;
        Some(nalgebra::Isometry3::from_parts(
            nalgebra::Translation3::new(t.x, t.y, t.z),
            UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(r.w, r.x, r.y, r.z)),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Planar two-link arm rotating about world `y` (links along `x` at q = 0,
    /// gravity `-z`): link i has length l_i, mass m_i at lc_i, inertia I_i about
    /// its com (about y). Textbook closed form (Spong, Hutchinson, Vidyasagar,
    /// sec. 7.3), with heights z_1 = -lc1 sin q1, z_2 = -(l1 sin q1 + lc2 sin(q1 + q2)).
    struct TwoLink {
        l1: f64,
        lc1: f64,
        lc2: f64,
        m1: f64,
        m2: f64,
        i1: f64,
        i2: f64,
        g: f64,
    }

    impl TwoLink {
        fn qdd(&self, q: [f64; 2], qd: [f64; 2], tau: [f64; 2]) -> [f64; 2] {
            let (c2, s2) = (q[1].cos(), q[1].sin());
            let m11 = self.i1
                + self.i2
                + self.m1 * self.lc1 * self.lc1
                + self.m2
                    * (self.l1 * self.l1 + self.lc2 * self.lc2 + 2.0 * self.l1 * self.lc2 * c2);
            let m12 = self.i2 + self.m2 * (self.lc2 * self.lc2 + self.l1 * self.lc2 * c2);
            let m22 = self.i2 + self.m2 * self.lc2 * self.lc2;
            let h = -self.m2 * self.l1 * self.lc2 * s2;
            let c = [
                h * (2.0 * qd[0] * qd[1] + qd[1] * qd[1]),
                -h * qd[0] * qd[0],
            ];
            let g1 = -self.g
                * ((self.m1 * self.lc1 + self.m2 * self.l1) * q[0].cos()
                    + self.m2 * self.lc2 * (q[0] + q[1]).cos());
            let g2 = -self.g * self.m2 * self.lc2 * (q[0] + q[1]).cos();
            let r = [tau[0] - c[0] - g1, tau[1] - c[1] - g2];
            let det = m11 * m22 - m12 * m12;
            [
                (m22 * r[0] - m12 * r[1]) / det,
                (m11 * r[1] - m12 * r[0]) / det,
            ]
        }

        fn desc(&self) -> Vec<BodyDesc> {
            let inertia = |i: f64| Matrix3::from_diagonal(&Vector3::new(i * 0.5, i, i * 0.7));
            let joint = |name: &str, x: f64, dof: usize| JointDesc {
                name: name.into(),
                kind: JointDescKind::Revolute,
                parent_from_joint: nalgebra::Isometry3::translation(x, 0.0, 0.0),
                axis: Vector3::y(),
                limits: None,
                coord: Some((dof, 1.0, 0.0)),
                independent: true,
                mimic_of: None,
                key: dof,
            };
            vec![
                BodyDesc {
                    name: "base".into(),
                    parent: None,
                    joint: None,
                    mass: 0.0,
                    com: Vector3::zeros(),
                    inertia: Matrix3::zeros(),
                },
                BodyDesc {
                    name: "upper".into(),
                    parent: Some(0),
                    joint: Some(joint("shoulder", 0.0, 0)),
                    mass: self.m1,
                    com: Vector3::new(self.lc1, 0.0, 0.0),
                    inertia: inertia(self.i1),
                },
                BodyDesc {
                    name: "fore".into(),
                    parent: Some(1),
                    joint: Some(joint("elbow", self.l1, 1)),
                    mass: self.m2,
                    com: Vector3::new(self.lc2, 0.0, 0.0),
                    inertia: inertia(self.i2),
                },
            ]
        }
    }

    const ARM: TwoLink = TwoLink {
        l1: 0.5,
        lc1: 0.25,
        lc2: 0.2,
        m1: 2.0,
        m2: 1.0,
        i1: 0.05,
        i2: 0.02,
        g: 9.81,
    };

    fn rk4(
        arm: &TwoLink,
        mut q: [f64; 2],
        mut qd: [f64; 2],
        tau: [f64; 2],
        h: f64,
        n: usize,
    ) -> ([f64; 2], [f64; 2]) {
        for _ in 0..n {
            let f = |q: [f64; 2], qd: [f64; 2]| (qd, arm.qdd(q, qd, tau));
            let add = |a: [f64; 2], b: [f64; 2], s: f64| [a[0] + s * b[0], a[1] + s * b[1]];
            let (k1q, k1v) = f(q, qd);
            let (k2q, k2v) = f(add(q, k1q, h / 2.0), add(qd, k1v, h / 2.0));
            let (k3q, k3v) = f(add(q, k2q, h / 2.0), add(qd, k2v, h / 2.0));
            let (k4q, k4v) = f(add(q, k3q, h), add(qd, k3v, h));
            for i in 0..2 {
                q[i] += h / 6.0 * (k1q[i] + 2.0 * k2q[i] + 2.0 * k3q[i] + k4q[i]);
                qd[i] += h / 6.0 * (k1v[i] + 2.0 * k2v[i] + 2.0 * k3v[i] + k4v[i]);
            }
        }
        (q, qd)
    }

    #[test]
    fn two_link_first_step_matches_closed_form_acceleration() {
        let q0 = [0.3, -0.7];
        let qd0 = [0.5, -1.0];
        let tau = [4.0, -1.5];
        let h = 1e-6;
        let cfg = RapierConfig {
            step_s: h,
            ..RapierConfig::default()
        };
        let mut w = RapierWorld::new(&ARM.desc(), 2, &cfg, &q0, &qd0).expect("world");
        assert!(
            (w.q()[0] - q0[0]).abs() < 1e-12 && (w.q()[1] - q0[1]).abs() < 1e-12,
            "{:?}",
            w.q()
        );
        assert!((w.qd()[0] - qd0[0]).abs() < 1e-12, "{:?}", w.qd());
        w.substep(&tau, std::iter::empty());
        let a = ARM.qdd(q0, qd0, tau);
        let got = [(w.qd()[0] - qd0[0]) / h, (w.qd()[1] - qd0[1]) / h];
        println!("closed form qdd {a:?}, rapier {got:?}");
        for i in 0..2 {
            assert!(
                (got[i] - a[i]).abs() < 1e-3 * (1.0 + a[i].abs()),
                "{got:?} vs {a:?}"
            );
        }
    }

    #[test]
    fn two_link_trajectory_converges_to_closed_form() {
        let q0 = [0.3, -0.7];
        let qd0 = [0.0, 0.0];
        let tau = [2.0, 0.5];
        let (qr, qdr) = rk4(&ARM, q0, qd0, tau, 1e-4, 5000);
        let mut errs = Vec::new();
        for h in [1e-3, 1e-4] {
            let cfg = RapierConfig {
                step_s: h,
                ..RapierConfig::default()
            };
            let mut w = RapierWorld::new(&ARM.desc(), 2, &cfg, &q0, &qd0).expect("world");
            let n = (0.5 / h).round() as usize;
            for _ in 0..n {
                w.substep(&tau, std::iter::empty());
            }
            let e = (0..2)
                .map(|i| (w.q()[i] - qr[i]).abs().max((w.qd()[i] - qdr[i]).abs()))
                .fold(0.0, f64::max);
            println!("step {h}: max state error after 0.5 s = {e:.3e}");
            errs.push(e);
        }
        // First-order method: ten times smaller step, about ten times smaller error.
        assert!(errs[1] < errs[0] / 5.0, "{errs:?}");
        assert!(errs[1] < 5e-3, "{errs:?}");
    }
}
