//! The immutable [`Robot`]: a validated URDF reduced to a kinematic tree of
//! moving bodies (fixed and locked joints merged), with mimic joints mapped onto
//! their leaders' coordinates.

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Isometry3, Vector3};

use crate::error::{ModelError, UrdfError, UrdfErrorKind};
use crate::joint::{Joint, JointKind, JointLimits};
use crate::link::Link;
use crate::spatial::{Inertia, Pose};
use crate::urdf::{self, Description};

/// A moving body: the child link of one moving joint, with every link fixed to it.
#[derive(Clone, Debug)]
pub(crate) struct Body {
    /// Parent body, `None` for the fixed base.
    pub parent: Option<usize>,
    /// The joint that moves this body.
    pub joint: usize,
    /// Rotation (`true`) or translation along `axis`.
    pub revolute: bool,
    /// Unit axis in the joint (= body) frame.
    pub axis: Vector3<f64>,
    /// Pose of the joint frame at zero coordinate in the parent body frame.
    pub parent_from_joint: Pose,
    /// The independent coordinate this body's coordinate follows.
    pub dof: usize,
    /// `q_body = multiplier * q[dof] + offset`.
    pub multiplier: f64,
    /// See `multiplier`.
    pub offset: f64,
    /// Nominal viscous damping of the joint.
    pub damping: f64,
    /// Nominal Coulomb friction of the joint.
    pub friction: f64,
}

/// Where a link sits: on which body (None = base) and at what pose in it.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Placement {
    pub body: Option<usize>,
    pub body_from_link: Pose,
}

/// A link's nominal inertia expressed in its body's frame.
#[derive(Clone, Copy, Debug)]
pub(crate) struct BodyInertiaTerm {
    pub link: usize,
    pub body: usize,
    pub inertia: Inertia,
}

/// A robot loaded from URDF: immutable; dynamics run on a
/// [`crate::DynamicsWorkspace`] with [`crate::Parameters`].
///
/// Coordinates `q` are the independent joint positions in [`Robot::joint_names`]
/// order (depth-first over the tree, children in document order). Fixed and
/// locked joints have no coordinate; a mimic joint follows its leader's.
#[derive(Clone, Debug)]
pub struct Robot {
    pub(crate) desc: Description,
    pub(crate) bodies: Vec<Body>,
    pub(crate) placements: Vec<Placement>,
    pub(crate) inertia_terms: Vec<BodyInertiaTerm>,
    pub(crate) dof_names: Vec<String>,
    pub(crate) dof_joint: Vec<usize>,
    pub(crate) dof_limits: Vec<JointLimits>,
    /// Whether any body's coordinate is not simply `q[dof]` (a mimic follower).
    pub(crate) has_mimic: bool,
    /// Body index of each joint, if it moves.
    pub(crate) joint_body: Vec<Option<usize>>,
    pub(crate) link_by_name: HashMap<String, usize>,
    pub(crate) joint_by_name: HashMap<String, usize>,
}

/// What a joint contributes after locks and mimic resolution.
#[derive(Clone, Copy, Debug)]
enum Role {
    /// Rigid at this coordinate value (fixed: 0).
    Rigid(f64),
    /// Its own coordinate.
    Independent,
    /// `multiplier * q_leader + offset`, leader a joint index.
    Follower(usize, f64, f64),
}

impl Robot {
    /// Loads a URDF file. Mesh files it names are not opened.
    pub fn from_urdf_file(path: impl AsRef<Path>) -> Result<Robot, UrdfError> {
        let path = path.as_ref();
        let source = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| UrdfError {
            source_name: source.clone(),
            line: None,
            kind: Box::new(UrdfErrorKind::Io {
                message: e.to_string(),
            }),
        })?;
        Self::from_urdf_str_named(&text, &source)
    }

    /// Loads URDF text (errors name the source `<string>`).
    pub fn from_urdf_str(xml: &str) -> Result<Robot, UrdfError> {
        Self::from_urdf_str_named(xml, "<string>")
    }

    /// Loads URDF text, naming it `source_name` in errors.
    pub fn from_urdf_str_named(xml: &str, source_name: &str) -> Result<Robot, UrdfError> {
        let desc = urdf::parse(xml, source_name)?;
        Self::build(desc)
    }

    /// A copy of this robot with the named joints locked (made rigid) at the given
    /// positions, as one does with a gripper when controlling the arm. Locking a
    /// mimic leader locks its followers; a follower may be listed only together
    /// with (or after) its leader, at the consistent value.
    pub fn lock(&self, locks: &[(&str, f64)]) -> Result<Robot, ModelError> {
        let mut desc = self.desc.clone();
        for &(name, value) in locks {
            let j = self
                .joint_index(name)
                .ok_or_else(|| self.unknown_joint("lock", name))?;
            let joint = desc
                .joints
                .get(j)
                .ok_or_else(|| self.unknown_joint("lock", name))?;
            let bad = |fault: String| ModelError::InvalidLock {
                joint: name.to_owned(),
                fault,
            };
            if !value.is_finite() {
                return Err(bad(format!("value {value} is not finite")));
            }
            if joint.kind == JointKind::Fixed {
                return Err(bad("is a fixed joint".into()));
            }
            if let Some(l) = &joint.limits
                && (value < l.lower || value > l.upper)
            {
                return Err(bad(format!(
                    "value {value} is outside the limits [{}, {}]",
                    l.lower, l.upper
                )));
            }
            if let Some(prev) = joint.locked
                && prev != value
            {
                return Err(bad(format!("already locked at {prev}")));
            }
            if let Some(slot) = desc.joints.get_mut(j) {
                slot.locked = Some(value);
            }
        }
        // Followers listed explicitly must agree with their (locked) leaders.
        for &(name, value) in locks {
            let Some(j) = self.joint_index(name) else {
                continue;
            };
            if desc.joints.get(j).is_some_and(|jt| jt.mimic.is_some()) {
                match resolve(&desc, j, &self.joint_by_name) {
                    Some((leader, m, o)) => {
                        let leader_lock = desc.joints.get(leader).and_then(|l| l.locked);
                        let ok = leader_lock.is_some_and(|v| (m * v + o - value).abs() <= 1e-9);
                        if !ok {
                            let leader_name = desc
                                .joints
                                .get(leader)
                                .map(|l| l.name.clone())
                                .unwrap_or_default();
                            return Err(ModelError::InvalidLock {
                                joint: name.to_owned(),
                                fault: format!(
                                    "is a mimic of '{leader_name}'; lock '{leader_name}' (the follower then sits at multiplier * value + offset)"
                                ),
                            });
                        }
                    }
                    None => continue,
                }
            }
        }
        // A follower of a locked leader is locked too, at multiplier * value + offset,
        // so that every consumer of `joints()` (the rapier plant, drawing) sees it rigid.
        for j in 0..desc.joints.len() {
            let is_free_follower = desc
                .joints
                .get(j)
                .is_some_and(|jt| jt.mimic.is_some() && jt.locked.is_none());
            if !is_free_follower {
                continue;
            }
            if let Some((leader, m, o)) = resolve(&desc, j, &self.joint_by_name)
                && let Some(v) = desc.joints.get(leader).and_then(|l| l.locked)
                && let Some(slot) = desc.joints.get_mut(j)
            {
                slot.locked = Some(m * v + o);
            }
        }
        Ok(Self::build(desc)?)
    }

    fn unknown_joint(&self, context: &'static str, name: &str) -> ModelError {
        ModelError::UnknownJoint {
            context,
            name: name.to_owned(),
            known: self.desc.joints.iter().map(|j| j.name.clone()).collect(),
        }
    }

    fn build(desc: Description) -> Result<Robot, UrdfError> {
        let joint_by_name: HashMap<String, usize> = desc
            .joints
            .iter()
            .enumerate()
            .map(|(i, j)| (j.name.clone(), i))
            .collect();
        let link_by_name: HashMap<String, usize> = desc
            .links
            .iter()
            .enumerate()
            .map(|(i, l)| (l.name.clone(), i))
            .collect();
        let roles: Vec<Role> = (0..desc.joints.len())
            .map(|j| role_of(&desc, j, &joint_by_name))
            .collect();

        let mut bodies: Vec<Body> = Vec::new();
        let mut placements = vec![
            Placement {
                body: None,
                body_from_link: Pose::IDENTITY,
            };
            desc.links.len()
        ];
        let mut joint_body: Vec<Option<usize>> = vec![None; desc.joints.len()];
        let mut dof_joint: Vec<usize> = Vec::new();
        // Depth-first, pre-order, children in document order (explicit stack).
        let mut stack: Vec<usize> = Vec::new();
        push_children(&desc, desc.root, &mut stack);
        while let Some(j) = stack.pop() {
            let Some(joint) = desc.joints.get(j) else {
                continue;
            };
            let Some(parent) = placements.get(joint.parent).copied() else {
                continue;
            };
            let joint_in_body = parent.body_from_link.compose(&joint.origin);
            let placement = match roles.get(j).copied().unwrap_or(Role::Rigid(0.0)) {
                Role::Rigid(value) => Placement {
                    body: parent.body,
                    body_from_link: joint_in_body.compose(&joint.motion(value)),
                },
                role => {
                    let b = bodies.len();
                    let (dof, multiplier, offset) = match role {
                        Role::Follower(leader, m, o) => (leader, m, o),
                        _ => {
                            dof_joint.push(j);
                            (j, 1.0, 0.0)
                        }
                    };
                    bodies.push(Body {
                        parent: parent.body,
                        joint: j,
                        revolute: joint.kind != JointKind::Prismatic,
                        axis: joint.axis,
                        parent_from_joint: joint_in_body,
                        dof, // a joint index for now; remapped below
                        multiplier,
                        offset,
                        damping: joint.damping,
                        friction: joint.friction,
                    });
                    if let Some(slot) = joint_body.get_mut(j) {
                        *slot = Some(b);
                    }
                    Placement {
                        body: Some(b),
                        body_from_link: Pose::IDENTITY,
                    }
                }
            };
            if let Some(slot) = placements.get_mut(joint.child) {
                *slot = placement;
            }
            push_children(&desc, joint.child, &mut stack);
        }
        // Remap leader joint indices to coordinate indices.
        let dof_of_joint: HashMap<usize, usize> =
            dof_joint.iter().enumerate().map(|(d, &j)| (j, d)).collect();
        let mut has_mimic = false;
        for body in &mut bodies {
            has_mimic |= body.dof != body.joint;
            body.dof = dof_of_joint.get(&body.dof).copied().unwrap_or(0);
        }
        let mut inertia_terms = Vec::new();
        let mut body_mass = vec![0.0; bodies.len()];
        for (l, link) in desc.links.iter().enumerate() {
            let Some(p) = placements.get(l) else { continue };
            let Some(b) = p.body else { continue };
            if link.inertial.is_none() {
                continue;
            }
            if let Some(m) = body_mass.get_mut(b) {
                *m += link.mass();
            }
            inertia_terms.push(BodyInertiaTerm {
                link: l,
                body: b,
                inertia: p.body_from_link.act_inertia(&link.spatial_inertia()),
            });
        }
        for (b, body) in bodies.iter().enumerate() {
            let mass = body_mass.get(b).copied().unwrap_or(0.0);
            if mass <= 0.0 {
                let joint = desc.joints.get(body.joint);
                return Err(desc.error(
                    desc.joint_lines.get(body.joint).copied().flatten(),
                    UrdfErrorKind::MasslessMovingBody {
                        joint: joint.map(|j| j.name.clone()).unwrap_or_default(),
                        link: joint
                            .and_then(|j| desc.links.get(j.child))
                            .map(|l| l.name.clone())
                            .unwrap_or_default(),
                        mass,
                    },
                ));
            }
        }
        let dof_names = dof_joint
            .iter()
            .filter_map(|&j| desc.joints.get(j).map(|jt| jt.name.clone()))
            .collect();
        let dof_limits = dof_joint
            .iter()
            .filter_map(|&j| desc.joints.get(j).and_then(|jt| jt.limits))
            .collect();
        Ok(Robot {
            desc,
            bodies,
            placements,
            inertia_terms,
            dof_names,
            dof_joint,
            dof_limits,
            has_mimic,
            joint_body,
            link_by_name,
            joint_by_name,
        })
    }

    /// The robot's `name` attribute.
    pub fn name(&self) -> &str {
        &self.desc.name
    }

    /// Where it was loaded from (`<string>` for text).
    pub fn source_name(&self) -> &str {
        &self.desc.source_name
    }

    /// Number of independent coordinates.
    pub fn dof(&self) -> usize {
        self.dof_names.len()
    }

    /// Number of moving bodies (independent plus mimic-following joints).
    pub fn moving_bodies(&self) -> usize {
        self.bodies.len()
    }

    /// Names of the moving joints (independent and mimic followers) in body
    /// order, the order of [`crate::Parameters::damping`] and
    /// [`crate::Parameters::friction`].
    pub fn moving_joint_names(&self) -> Vec<&str> {
        self.bodies
            .iter()
            .filter_map(|b| self.desc.joints.get(b.joint).map(|j| j.name.as_str()))
            .collect()
    }

    /// Names of the independent joints, in coordinate order.
    pub fn joint_names(&self) -> &[String] {
        &self.dof_names
    }

    /// Limits of each coordinate (continuous joints: infinite position limits).
    pub fn limits(&self) -> &[JointLimits] {
        &self.dof_limits
    }

    /// Lower position limits per coordinate.
    pub fn position_lower(&self) -> Vec<f64> {
        self.dof_limits.iter().map(|l| l.lower).collect()
    }

    /// Upper position limits per coordinate.
    pub fn position_upper(&self) -> Vec<f64> {
        self.dof_limits.iter().map(|l| l.upper).collect()
    }

    /// Velocity limits per coordinate.
    pub fn velocity_limits(&self) -> Vec<f64> {
        self.dof_limits.iter().map(|l| l.velocity).collect()
    }

    /// Effort limits per coordinate.
    pub fn effort_limits(&self) -> Vec<f64> {
        self.dof_limits.iter().map(|l| l.effort).collect()
    }

    /// Whether coordinate `i` is a rotation (revolute or continuous).
    pub fn is_revolute(&self, i: usize) -> bool {
        self.dof_joint
            .get(i)
            .and_then(|&j| self.desc.joints.get(j))
            .is_some_and(|j| j.kind != JointKind::Prismatic)
    }

    /// Whether coordinate `i` is continuous (unbounded rotation).
    pub fn is_continuous(&self, i: usize) -> bool {
        self.dof_joint
            .get(i)
            .and_then(|&j| self.desc.joints.get(j))
            .is_some_and(|j| j.kind == JointKind::Continuous)
    }

    /// All links of the URDF, in document order.
    pub fn links(&self) -> &[Link] {
        &self.desc.links
    }

    /// All joints of the URDF (fixed, locked and mimic included), in document order.
    pub fn joints(&self) -> &[Joint] {
        &self.desc.joints
    }

    /// Index of the root link in [`Robot::links`] (fixed to the world at the origin).
    pub fn root_link(&self) -> usize {
        self.desc.root
    }

    /// Index of a link by name.
    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.link_by_name.get(name).copied()
    }

    /// Index of a joint (any type) in [`Robot::joints`] by name.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joint_by_name.get(name).copied()
    }

    /// Coordinate index of an independent joint by name.
    pub fn dof_index(&self, name: &str) -> Option<usize> {
        self.dof_names.iter().position(|n| n == name)
    }

    /// The coordinate that drives joint `ji` (an index into [`Robot::joints`]):
    /// `(dof, multiplier, offset)` with `q_joint = multiplier * q[dof] + offset`, following
    /// mimic chains. `None` for a joint with no coordinate (fixed, locked, or the follower
    /// of a locked leader) and for an index out of range.
    pub fn joint_coordinate(&self, ji: usize) -> Option<(usize, f64, f64)> {
        let joints = self.joints();
        let dof_of = |j: usize| joints.get(j).and_then(|jt| self.dof_index(&jt.name));
        let (driver, m, o) =
            follow_mimic_chain(joints, &self.joint_by_name, ji, |j| dof_of(j).is_some())?;
        Some((dof_of(driver)?, m, o))
    }

    /// Whether some moving joint is a mimic follower (then `q` has fewer entries
    /// than there are moving joints).
    pub fn has_mimic_joints(&self) -> bool {
        self.has_mimic
    }

    /// Total mass of the robot (all links), kg.
    pub fn total_mass(&self) -> f64 {
        self.desc.links.iter().map(Link::mass).sum()
    }

    /// Pose of link `link` in the frame of the body it is fixed to, and that body.
    pub(crate) fn placement(&self, link: usize) -> Option<Placement> {
        self.placements.get(link).copied()
    }

    /// Pose of a link relative to the moving body it rides on (identity for a
    /// body's own link), as an isometry.
    pub fn body_from_link(&self, link: usize) -> Option<Isometry3<f64>> {
        self.placements
            .get(link)
            .map(|p| p.body_from_link.to_isometry())
    }
}

fn push_children(desc: &Description, link: usize, stack: &mut Vec<usize>) {
    if let Some(children) = desc.child_joints.get(link) {
        stack.extend(children.iter().rev().copied());
    }
}

/// Follows a mimic chain to its root leader: `(leader joint, multiplier, offset)`;
/// `None` for a joint that mimics nothing.
fn resolve(
    desc: &Description,
    j: usize,
    by_name: &HashMap<String, usize>,
) -> Option<(usize, f64, f64)> {
    follow_mimic_chain(&desc.joints, by_name, j, |_| false).filter(|&(leader, _, _)| leader != j)
}

/// Walks joint `j`'s mimic chain towards its root and returns `(joint, multiplier,
/// offset)`, `q_j = multiplier * q_joint + offset`, for the first joint on the chain (`j`
/// included) that `stop` accepts or that mimics nothing. `None` if a leader is missing or
/// the chain is longer than the joint count (a loop). The one mimic walk of the
/// workspace: the reduction here (on the description, before the robot exists) and
/// [`Robot::joint_coordinate`] (on the built robot) both use it.
fn follow_mimic_chain(
    joints: &[Joint],
    by_name: &HashMap<String, usize>,
    j: usize,
    stop: impl Fn(usize) -> bool,
) -> Option<(usize, f64, f64)> {
    let (mut m, mut o) = (1.0, 0.0);
    let mut current = j;
    // The loader rejected mimic loops; the bound keeps this total anyway.
    for _ in 0..=joints.len() {
        let joint = joints.get(current)?;
        if stop(current) {
            return Some((current, m, o));
        }
        match &joint.mimic {
            Some(mimic) => {
                // q_current = mult * q_next + off, composed onto q_j = m * q_current + o.
                o += m * mimic.offset;
                m *= mimic.multiplier;
                current = *by_name.get(&mimic.leader)?;
            }
            None => return Some((current, m, o)),
        }
    }
    None
}

fn role_of(desc: &Description, j: usize, by_name: &HashMap<String, usize>) -> Role {
    let Some(joint) = desc.joints.get(j) else {
        return Role::Rigid(0.0);
    };
    if joint.kind == JointKind::Fixed {
        return Role::Rigid(0.0);
    }
    if let Some(v) = joint.locked
        && joint.mimic.is_none()
    {
        return Role::Rigid(v);
    }
    if joint.mimic.is_some()
        && let Some((leader, m, o)) = resolve(desc, j, by_name)
    {
        return match desc.joints.get(leader).and_then(|l| l.locked) {
            Some(v) => Role::Rigid(m * v + o),
            None => Role::Follower(leader, m, o),
        };
    }
    Role::Independent
}
