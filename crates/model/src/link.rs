//! Links as read from the URDF: inertial data and geometry kept for drawing.

use nalgebra::{Isometry3, Matrix3, Vector3};

use crate::spatial::{Inertia, Pose};

/// `<inertial>` of a link, in the link frame.
#[derive(Clone, Debug, PartialEq)]
pub struct LinkInertial {
    /// Mass (kg).
    pub mass: f64,
    /// Pose of the inertial frame in the link frame (`<inertial><origin>`).
    pub link_from_inertial: Isometry3<f64>,
    /// Inertia tensor about the centre of mass, in the inertial frame (kg m²).
    pub inertia: Matrix3<f64>,
    pub(crate) link_from_inertial_pose: Pose,
}

impl LinkInertial {
    /// Centre of mass in the link frame (m).
    pub fn com(&self) -> Vector3<f64> {
        self.link_from_inertial_pose.translation
    }

    /// Inertia tensor about the centre of mass, expressed in the link axes.
    pub fn inertia_in_link_axes(&self) -> Matrix3<f64> {
        let r = self.link_from_inertial_pose.rotation;
        r * self.inertia * r.transpose()
    }

    /// The spatial inertia about the link origin, in the link frame.
    pub(crate) fn spatial(&self) -> Inertia {
        Inertia::from_mass_com(self.mass, self.com(), self.inertia_in_link_axes())
    }
}

/// A drawable shape (URDF `<geometry>`).
#[derive(Clone, Debug, PartialEq)]
pub enum Geometry {
    /// Axis-aligned box with full side lengths (m).
    Box {
        /// Side lengths x, y, z.
        size: [f64; 3],
    },
    /// Cylinder along local z.
    Cylinder {
        /// Radius (m).
        radius: f64,
        /// Length (m).
        length: f64,
    },
    /// Capsule along local z (URDF 1.2 extension).
    Capsule {
        /// Radius (m).
        radius: f64,
        /// Length of the cylindrical part (m).
        length: f64,
    },
    /// Sphere.
    Sphere {
        /// Radius (m).
        radius: f64,
    },
    /// A mesh file; the file need not exist (dynamics never reads it).
    Mesh {
        /// The filename as written, e.g. `package://arm/meshes/link1.stl`.
        filename: String,
        /// Per-axis scale (1 1 1 when absent).
        scale: [f64; 3],
    },
}

/// A `<visual>` or `<collision>` element.
#[derive(Clone, Debug, PartialEq)]
pub struct Shape {
    /// Optional `name` attribute.
    pub name: Option<String>,
    /// Pose of the shape in the link frame.
    pub link_from_shape: Isometry3<f64>,
    /// The shape.
    pub geometry: Geometry,
    /// Material colour RGBA, when given inline.
    pub rgba: Option<[f64; 4]>,
}

/// A URDF link.
#[derive(Clone, Debug, PartialEq)]
pub struct Link {
    /// Link name.
    pub name: String,
    /// `<inertial>`, or `None` for a massless link.
    pub inertial: Option<LinkInertial>,
    /// `<visual>` elements.
    pub visuals: Vec<Shape>,
    /// `<collision>` elements.
    pub collisions: Vec<Shape>,
}

impl Link {
    /// Mass (0 for a link without `<inertial>`).
    pub fn mass(&self) -> f64 {
        self.inertial.as_ref().map_or(0.0, |i| i.mass)
    }

    pub(crate) fn spatial_inertia(&self) -> Inertia {
        self.inertial
            .as_ref()
            .map_or(Inertia::ZERO, LinkInertial::spatial)
    }
}
