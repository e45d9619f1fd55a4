//! Spatial (6D) algebra on fixed-size nalgebra types, allocation-free.
//!
//! Conventions (as in Featherstone's *Rigid Body Dynamics Algorithms* and
//! Pinocchio): a motion vector is `(angular, linear)` with the linear part the
//! velocity of the point at the frame origin; a force vector is `(torque about
//! the origin, force)`. A [`Pose`] `parent_from_child` maps child coordinates to
//! parent coordinates: `p_parent = R p_child + t`.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// Skew-symmetric cross-product matrix: `skew(a) b = a × b`.
#[inline]
pub fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// Rotation about the unit axis `axis` by `angle` (Rodrigues).
#[inline]
pub fn axis_angle(axis: &Vector3<f64>, angle: f64) -> Matrix3<f64> {
    let k = skew(axis);
    let (s, c) = angle.sin_cos();
    Matrix3::identity() + k * s + (k * k) * (1.0 - c)
}

/// URDF roll-pitch-yaw: `R = Rz(yaw) Ry(pitch) Rx(roll)`.
pub fn rotation_from_rpy(rpy: [f64; 3]) -> Matrix3<f64> {
    Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]).into_inner()
}

/// A rigid transform `parent_from_child` with an explicit rotation matrix.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Rotation `R` (child axes expressed in the parent).
    pub rotation: Matrix3<f64>,
    /// Translation `t` (child origin in the parent).
    pub translation: Vector3<f64>,
}

impl Default for Pose {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Pose {
    /// The identity transform.
    pub const IDENTITY: Pose = Pose {
        rotation: Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        translation: Vector3::new(0.0, 0.0, 0.0),
    };

    /// From URDF `<origin xyz rpy>`.
    pub fn from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Self {
        Self {
            rotation: rotation_from_rpy(rpy),
            translation: Vector3::from(xyz),
        }
    }

    /// `self * other`: if `self` is `a_from_b` and `other` is `b_from_c`, the result is `a_from_c`.
    #[inline]
    pub fn compose(&self, other: &Pose) -> Pose {
        Pose {
            rotation: self.rotation * other.rotation,
            translation: self.rotation * other.translation + self.translation,
        }
    }

    /// The inverse transform (`child_from_parent`).
    #[inline]
    pub fn inverse(&self) -> Pose {
        let rt = self.rotation.transpose();
        Pose {
            rotation: rt,
            translation: -(rt * self.translation),
        }
    }

    /// Maps a point from child to parent coordinates.
    #[inline]
    pub fn transform_point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * p + self.translation
    }

    /// Motion vector in child coordinates to parent coordinates.
    #[inline]
    pub fn act_motion(&self, m: &Motion) -> Motion {
        let w = self.rotation * m.angular;
        Motion {
            angular: w,
            linear: self.rotation * m.linear + self.translation.cross(&w),
        }
    }

    /// Motion vector in parent coordinates to child coordinates.
    #[inline]
    pub fn inv_act_motion(&self, m: &Motion) -> Motion {
        let rt = self.rotation.transpose();
        Motion {
            angular: rt * m.angular,
            linear: rt * (m.linear - self.translation.cross(&m.angular)),
        }
    }

    /// Force vector in child coordinates to parent coordinates.
    #[inline]
    pub fn act_force(&self, f: &Force) -> Force {
        let lin = self.rotation * f.linear;
        Force {
            angular: self.rotation * f.angular + self.translation.cross(&lin),
            linear: lin,
        }
    }

    /// Spatial inertia in child coordinates to parent coordinates.
    #[inline]
    pub fn act_inertia(&self, i: &Inertia) -> Inertia {
        let rh = self.rotation * i.first_moment;
        let st = skew(&self.translation);
        let srh = skew(&rh);
        Inertia {
            mass: i.mass,
            first_moment: rh + self.translation * i.mass,
            rotational: self.rotation * i.rotational * self.rotation.transpose()
                - srh * st
                - st * srh
                - st * st * i.mass,
        }
    }

    /// As an nalgebra isometry (the rotation re-orthonormalised into a quaternion).
    pub fn to_isometry(&self) -> Isometry3<f64> {
        let rot = Rotation3::from_matrix_unchecked(self.rotation);
        Isometry3::from_parts(
            Translation3::from(self.translation),
            UnitQuaternion::from_rotation_matrix(&rot),
        )
    }
}

/// A spatial motion vector (angular velocity, linear velocity of the origin).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Motion {
    /// Angular part.
    pub angular: Vector3<f64>,
    /// Linear part.
    pub linear: Vector3<f64>,
}

impl Motion {
    /// The zero motion.
    pub const ZERO: Motion = Motion {
        angular: Vector3::new(0.0, 0.0, 0.0),
        linear: Vector3::new(0.0, 0.0, 0.0),
    };

    /// `self × m` (motion cross motion).
    #[inline]
    pub fn cross_motion(&self, m: &Motion) -> Motion {
        Motion {
            angular: self.angular.cross(&m.angular),
            linear: self.angular.cross(&m.linear) + self.linear.cross(&m.angular),
        }
    }

    /// `self ×* f` (motion cross force).
    #[inline]
    pub fn cross_force(&self, f: &Force) -> Force {
        Force {
            angular: self.angular.cross(&f.angular) + self.linear.cross(&f.linear),
            linear: self.angular.cross(&f.linear),
        }
    }

    /// Power pairing `m · f`.
    #[inline]
    pub fn dot(&self, f: &Force) -> f64 {
        self.angular.dot(&f.angular) + self.linear.dot(&f.linear)
    }

    /// `self * s`.
    #[inline]
    pub fn scale(&self, s: f64) -> Motion {
        Motion {
            angular: self.angular * s,
            linear: self.linear * s,
        }
    }

    /// `self + m`.
    #[inline]
    pub fn add(&self, m: &Motion) -> Motion {
        Motion {
            angular: self.angular + m.angular,
            linear: self.linear + m.linear,
        }
    }
}

/// A spatial force vector (torque about the origin, force).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Force {
    /// Torque about the frame origin.
    pub angular: Vector3<f64>,
    /// Force.
    pub linear: Vector3<f64>,
}

impl Force {
    /// The zero force.
    pub const ZERO: Force = Force {
        angular: Vector3::new(0.0, 0.0, 0.0),
        linear: Vector3::new(0.0, 0.0, 0.0),
    };

    /// `self + f`.
    #[inline]
    pub fn add(&self, f: &Force) -> Force {
        Force {
            angular: self.angular + f.angular,
            linear: self.linear + f.linear,
        }
    }

    /// `self - f`.
    #[inline]
    pub fn sub(&self, f: &Force) -> Force {
        Force {
            angular: self.angular - f.angular,
            linear: self.linear - f.linear,
        }
    }
}

/// A spatial inertia about the frame origin, stored linearly so that inertias add
/// and scale exactly: mass `m`, first moment `h = m c`, rotational inertia about
/// the origin `I_O = I_c - m [c]×²`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inertia {
    /// Mass.
    pub mass: f64,
    /// First moment of mass `m c`.
    pub first_moment: Vector3<f64>,
    /// Rotational inertia about the frame origin.
    pub rotational: Matrix3<f64>,
}

impl Default for Inertia {
    fn default() -> Self {
        Self::ZERO
    }
}

impl Inertia {
    /// The massless inertia.
    pub const ZERO: Inertia = Inertia {
        mass: 0.0,
        first_moment: Vector3::new(0.0, 0.0, 0.0),
        rotational: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };

    /// From mass, centre of mass and the rotational inertia about the centre of mass,
    /// all in the same frame.
    pub fn from_mass_com(mass: f64, com: Vector3<f64>, inertia_about_com: Matrix3<f64>) -> Self {
        let sc = skew(&com);
        Inertia {
            mass,
            first_moment: com * mass,
            rotational: inertia_about_com - sc * sc * mass,
        }
    }

    /// Centre of mass (the origin if massless).
    pub fn com(&self) -> Vector3<f64> {
        if self.mass > 0.0 {
            self.first_moment / self.mass
        } else {
            Vector3::zeros()
        }
    }

    /// Rotational inertia about the centre of mass.
    pub fn inertia_about_com(&self) -> Matrix3<f64> {
        let c = self.com();
        let sc = skew(&c);
        self.rotational + sc * sc * self.mass
    }

    /// `self + other` (both in the same frame).
    #[inline]
    pub fn add(&self, o: &Inertia) -> Inertia {
        Inertia {
            mass: self.mass + o.mass,
            first_moment: self.first_moment + o.first_moment,
            rotational: self.rotational + o.rotational,
        }
    }

    /// `self * s` (density scaling).
    #[inline]
    pub fn scale(&self, s: f64) -> Inertia {
        Inertia {
            mass: self.mass * s,
            first_moment: self.first_moment * s,
            rotational: self.rotational * s,
        }
    }

    /// Momentum `I v`.
    #[inline]
    pub fn mul_motion(&self, v: &Motion) -> Force {
        Force {
            angular: self.rotational * v.angular + self.first_moment.cross(&v.linear),
            linear: v.linear * self.mass - self.first_moment.cross(&v.angular),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_pose() -> Pose {
        Pose::from_xyz_rpy([0.3, -0.2, 0.5], [0.4, -0.7, 1.1])
    }

    #[test]
    fn inertia_transform_matches_parallel_axis() {
        // Independent computation: transform the com and the com-inertia directly.
        let x = sample_pose();
        let ic = Matrix3::new(0.2, 0.01, -0.02, 0.01, 0.3, 0.03, -0.02, 0.03, 0.25);
        let c = Vector3::new(0.1, 0.05, -0.2);
        let a = Inertia::from_mass_com(2.5, c, ic);
        let b = x.act_inertia(&a);
        let expected = Inertia::from_mass_com(
            2.5,
            x.transform_point(&c),
            x.rotation * ic * x.rotation.transpose(),
        );
        assert!((b.mass - expected.mass).abs() < 1e-14);
        assert!((b.first_moment - expected.first_moment).norm() < 1e-13);
        assert!((b.rotational - expected.rotational).norm() < 1e-13);
        assert!((b.inertia_about_com() - expected.inertia_about_com()).norm() < 1e-12);
    }

    #[test]
    fn power_is_frame_invariant() {
        // (X v) . (X* f) = v . f for any transform X.
        let x = sample_pose();
        let v = Motion {
            angular: Vector3::new(0.3, -1.0, 2.0),
            linear: Vector3::new(-0.5, 0.2, 0.7),
        };
        let f = Force {
            angular: Vector3::new(1.0, 2.0, -3.0),
            linear: Vector3::new(0.1, -0.4, 0.9),
        };
        let p0 = v.dot(&f);
        let p1 = x.act_motion(&v).dot(&x.act_force(&f));
        assert!((p0 - p1).abs() < 1e-12);
        let back = x.inv_act_motion(&x.act_motion(&v));
        assert!((back.angular - v.angular).norm() < 1e-14);
        assert!((back.linear - v.linear).norm() < 1e-14);
    }

    #[test]
    fn rpy_convention() {
        // URDF: R = Rz(y) Ry(p) Rx(r).
        let (r, p, y) = (0.1, 0.2, 0.3);
        let rx = axis_angle(&Vector3::x(), r);
        let ry = axis_angle(&Vector3::y(), p);
        let rz = axis_angle(&Vector3::z(), y);
        assert!((rotation_from_rpy([r, p, y]) - rz * ry * rx).norm() < 1e-14);
    }
}
