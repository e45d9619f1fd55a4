//! Joints as read from the URDF.

use nalgebra::{Isometry3, Vector3};

use crate::spatial::{Pose, axis_angle};

/// The URDF joint types this crate models.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis, within limits.
    Revolute,
    /// Rotation about the axis, unbounded.
    Continuous,
    /// Translation along the axis, within limits.
    Prismatic,
    /// Rigid connection.
    Fixed,
}

impl JointKind {
    /// The URDF `type` string.
    pub fn as_str(self) -> &'static str {
        match self {
            JointKind::Revolute => "revolute",
            JointKind::Continuous => "continuous",
            JointKind::Prismatic => "prismatic",
            JointKind::Fixed => "fixed",
        }
    }

    /// Whether the joint has a coordinate (not fixed).
    pub fn is_moving(self) -> bool {
        self != JointKind::Fixed
    }
}

/// Position, velocity and effort limits of one coordinate.
///
/// Units: rad, rad/s, N m for rotations; m, m/s, N for translations. Continuous
/// joints have infinite position limits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimits {
    /// Lower position limit.
    pub lower: f64,
    /// Upper position limit.
    pub upper: f64,
    /// Velocity limit (magnitude).
    pub velocity: f64,
    /// Effort limit (magnitude).
    pub effort: f64,
}

/// `<mimic>`: this joint's coordinate is `multiplier * q_leader + offset`.
#[derive(Clone, Debug, PartialEq)]
pub struct Mimic {
    /// The leader joint's name.
    pub leader: String,
    /// Multiplier (1 when absent).
    pub multiplier: f64,
    /// Offset (0 when absent).
    pub offset: f64,
}

/// A URDF joint.
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    /// Joint name.
    pub name: String,
    /// Type.
    pub kind: JointKind,
    /// Index of the parent link in [`crate::Robot::links`].
    pub parent: usize,
    /// Index of the child link in [`crate::Robot::links`].
    pub child: usize,
    /// `<origin>`: pose of the joint frame in the parent link frame.
    pub parent_from_joint: Isometry3<f64>,
    /// Unit axis in the joint frame (normalised from `<axis>`).
    pub axis: Vector3<f64>,
    /// Limits (`None` for fixed joints without `<limit>`; continuous joints have
    /// infinite position limits).
    pub limits: Option<JointLimits>,
    /// `<dynamics damping>` (N m s/rad or N s/m).
    pub damping: f64,
    /// `<dynamics friction>` (Coulomb, N m or N).
    pub friction: f64,
    /// `<mimic>`, if any.
    pub mimic: Option<Mimic>,
    /// The position this joint is locked at by [`crate::Robot::lock`], if locked.
    pub locked: Option<f64>,
    pub(crate) origin: Pose,
}

impl Joint {
    /// Joint motion `joint_from_child` at coordinate `q` (identity for fixed joints).
    pub(crate) fn motion(&self, q: f64) -> Pose {
        joint_motion(self.kind, &self.axis, q)
    }
}

/// `joint_from_child` for a joint of type `kind` about/along the unit `axis`.
#[inline]
pub(crate) fn joint_motion(kind: JointKind, axis: &Vector3<f64>, q: f64) -> Pose {
    match kind {
        JointKind::Revolute | JointKind::Continuous => Pose {
            rotation: axis_angle(axis, q),
            translation: Vector3::zeros(),
        },
        JointKind::Prismatic => Pose {
            rotation: Pose::IDENTITY.rotation,
            translation: axis * q,
        },
        JointKind::Fixed => Pose::IDENTITY,
    }
}
