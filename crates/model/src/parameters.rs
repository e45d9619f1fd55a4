//! [`Parameters`]: the time-varying dynamic parameters `p(t)` of the
//! manipulator model `B(q, p) qdd + C(q, qd, p) qd + h(q, p) +
//! f(q, qd, p) = u + d(t)`: a payload at a named link, per-link mass scaling,
//! per-joint damping and Coulomb friction, and gravity.

use nalgebra::{Matrix3, Vector3};

use crate::error::ModelError;
use crate::robot::Robot;
use crate::spatial::Inertia;

/// Default regularisation speed of Coulomb friction (rad/s or m/s): the friction
/// torque is `friction * tanh(qd / friction_velocity)`.
pub const DEFAULT_FRICTION_VELOCITY: f64 = 0.1;

/// Standard gravity along world `-z` (m/s²).
pub const STANDARD_GRAVITY: f64 = 9.81;

/// A rigid payload attached to a link.
#[derive(Clone, Debug, PartialEq)]
pub struct Payload {
    /// Index of the link in [`Robot::links`].
    pub link: usize,
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass in the link frame (m).
    pub com: Vector3<f64>,
    /// Inertia about the centre of mass, in the link axes (kg m²).
    pub inertia: Matrix3<f64>,
}

impl Payload {
    pub(crate) fn spatial(&self) -> Inertia {
        Inertia::from_mass_com(self.mass, self.com, self.inertia)
    }
}

/// The model parameters `p` passed to every dynamics call.
///
/// Start from [`Robot::nominal_parameters`] (the URDF values) and change what
/// varies. Setters validate and name the offending field.
#[derive(Clone, Debug, PartialEq)]
pub struct Parameters {
    pub(crate) payload: Option<Payload>,
    /// Per link (index of [`Robot::links`]): multiplies mass and inertia.
    pub(crate) link_mass_scale: Vec<f64>,
    /// Per moving body (joint), viscous damping.
    pub(crate) damping: Vec<f64>,
    /// Per moving body (joint), Coulomb friction.
    pub(crate) friction: Vec<f64>,
    pub(crate) friction_velocity: f64,
    pub(crate) gravity: Vector3<f64>,
}

impl Robot {
    /// The URDF's own parameters: no payload, unit mass scales, URDF damping and
    /// friction, gravity `-9.81` along world `z`.
    pub fn nominal_parameters(&self) -> Parameters {
        Parameters {
            payload: None,
            link_mass_scale: vec![1.0; self.desc.links.len()],
            damping: self.bodies.iter().map(|b| b.damping).collect(),
            friction: self.bodies.iter().map(|b| b.friction).collect(),
            friction_velocity: DEFAULT_FRICTION_VELOCITY,
            gravity: Vector3::new(0.0, 0.0, -STANDARD_GRAVITY),
        }
    }
}

fn invalid(field: String, value: f64, fault: &'static str) -> ModelError {
    ModelError::InvalidParameter {
        field,
        value,
        fault,
    }
}

/// Sets `values[b]`, the damping or friction (`what`) of `joint`, to `value` (>= 0).
fn set_loss(
    values: &mut [f64],
    b: usize,
    what: &str,
    joint: &str,
    value: f64,
) -> Result<(), ModelError> {
    if !(value.is_finite() && value >= 0.0) {
        return Err(invalid(
            format!("{what}.{joint}"),
            value,
            "must be finite and >= 0",
        ));
    }
    if let Some(v) = values.get_mut(b) {
        *v = value;
    }
    Ok(())
}

impl Parameters {
    /// Attaches a payload to `link` (replacing any previous one): mass (kg), centre
    /// of mass in the link frame, inertia about the centre of mass in link axes.
    pub fn set_payload(
        &mut self,
        robot: &Robot,
        link: &str,
        mass: f64,
        com: [f64; 3],
        inertia: [[f64; 3]; 3],
    ) -> Result<(), ModelError> {
        let index = robot
            .link_index(link)
            .ok_or_else(|| ModelError::UnknownLink {
                context: "payload",
                name: link.to_owned(),
            })?;
        if !(mass.is_finite() && mass >= 0.0) {
            return Err(invalid(
                "payload.mass".into(),
                mass,
                "must be finite and >= 0",
            ));
        }
        for (i, &c) in com.iter().enumerate() {
            if !c.is_finite() {
                return Err(invalid(format!("payload.com[{i}]"), c, "must be finite"));
            }
        }
        let m = Matrix3::from_fn(|r, c| {
            inertia
                .get(r)
                .and_then(|row| row.get(c))
                .copied()
                .unwrap_or(0.0)
        });
        for r in 0..3 {
            for c in 0..3 {
                let v = m[(r, c)];
                if !v.is_finite() {
                    return Err(invalid(
                        format!("payload.inertia[{r}][{c}]"),
                        v,
                        "must be finite",
                    ));
                }
                if (v - m[(c, r)]).abs() > 1e-12 * (1.0 + v.abs()) {
                    return Err(invalid(
                        format!("payload.inertia[{r}][{c}]"),
                        v,
                        "must be symmetric",
                    ));
                }
            }
        }
        self.payload = Some(Payload {
            link: index,
            mass,
            com: Vector3::from(com),
            inertia: m,
        });
        Ok(())
    }

    /// Removes the payload.
    pub fn clear_payload(&mut self) {
        self.payload = None;
    }

    /// The payload, if any.
    pub fn payload(&self) -> Option<&Payload> {
        self.payload.as_ref()
    }

    /// Scales the mass and inertia of one link (density scaling), `scale >= 0`.
    pub fn set_link_mass_scale(
        &mut self,
        robot: &Robot,
        link: &str,
        scale: f64,
    ) -> Result<(), ModelError> {
        let index = robot
            .link_index(link)
            .ok_or_else(|| ModelError::UnknownLink {
                context: "link_mass_scale",
                name: link.to_owned(),
            })?;
        if !(scale.is_finite() && scale >= 0.0) {
            return Err(invalid(
                format!("link_mass_scale.{link}"),
                scale,
                "must be finite and >= 0",
            ));
        }
        if let Some(s) = self.link_mass_scale.get_mut(index) {
            *s = scale;
        }
        Ok(())
    }

    /// Scales every link's mass and inertia by `scale >= 0`.
    pub fn set_all_mass_scales(&mut self, scale: f64) -> Result<(), ModelError> {
        if !(scale.is_finite() && scale >= 0.0) {
            return Err(invalid(
                "link_mass_scale.*".into(),
                scale,
                "must be finite and >= 0",
            ));
        }
        self.link_mass_scale.iter_mut().for_each(|s| *s = scale);
        Ok(())
    }

    /// The mass scale of link `index` (1 if out of range).
    pub fn link_mass_scale(&self, index: usize) -> f64 {
        self.link_mass_scale.get(index).copied().unwrap_or(1.0)
    }

    fn body_of(robot: &Robot, joint: &str, field: &str) -> Result<usize, ModelError> {
        let j = robot
            .joint_index(joint)
            .ok_or_else(|| ModelError::UnknownJoint {
                context: "parameters",
                name: joint.to_owned(),
                known: robot.joints().iter().map(|j| j.name.clone()).collect(),
            })?;
        robot
            .joint_body
            .get(j)
            .copied()
            .flatten()
            .ok_or_else(|| invalid(format!("{field}.{joint}"), 0.0, "joint is fixed or locked"))
    }

    /// Overrides the viscous damping of a moving joint (>= 0).
    pub fn set_damping(
        &mut self,
        robot: &Robot,
        joint: &str,
        damping: f64,
    ) -> Result<(), ModelError> {
        let b = Self::body_of(robot, joint, "damping")?;
        set_loss(&mut self.damping, b, "damping", joint, damping)
    }

    /// Overrides the Coulomb friction of a moving joint (>= 0).
    pub fn set_friction(
        &mut self,
        robot: &Robot,
        joint: &str,
        friction: f64,
    ) -> Result<(), ModelError> {
        let b = Self::body_of(robot, joint, "friction")?;
        set_loss(&mut self.friction, b, "friction", joint, friction)
    }

    /// Sets every joint's damping and friction to zero (an ideal, lossless robot).
    pub fn clear_damping_and_friction(&mut self) {
        self.damping.iter_mut().for_each(|d| *d = 0.0);
        self.friction.iter_mut().for_each(|f| *f = 0.0);
    }

    /// Sets the regularisation speed of Coulomb friction (> 0).
    pub fn set_friction_velocity(&mut self, v: f64) -> Result<(), ModelError> {
        if !(v.is_finite() && v > 0.0) {
            return Err(invalid(
                "friction_velocity".into(),
                v,
                "must be finite and > 0",
            ));
        }
        self.friction_velocity = v;
        Ok(())
    }

    /// Regularisation speed of Coulomb friction.
    pub fn friction_velocity(&self) -> f64 {
        self.friction_velocity
    }

    /// Sets the gravity vector in the world frame (m/s²).
    pub fn set_gravity(&mut self, gravity: [f64; 3]) -> Result<(), ModelError> {
        for (i, &g) in gravity.iter().enumerate() {
            if !g.is_finite() {
                return Err(invalid(format!("gravity[{i}]"), g, "must be finite"));
            }
        }
        self.gravity = Vector3::from(gravity);
        Ok(())
    }

    /// The gravity vector in the world frame.
    pub fn gravity(&self) -> Vector3<f64> {
        self.gravity
    }

    /// Damping per moving body (joint) in body order.
    pub fn damping(&self) -> &[f64] {
        &self.damping
    }

    /// Friction per moving body (joint) in body order.
    pub fn friction(&self) -> &[f64] {
        &self.friction
    }

    /// Checks these parameters were made for `robot`.
    pub(crate) fn check(&self, robot: &Robot) -> Result<(), ModelError> {
        let dims = [
            (
                "parameters.link_mass_scale",
                robot.desc.links.len(),
                self.link_mass_scale.len(),
            ),
            ("parameters.damping", robot.bodies.len(), self.damping.len()),
            (
                "parameters.friction",
                robot.bodies.len(),
                self.friction.len(),
            ),
        ];
        for (what, expected, got) in dims {
            if expected != got {
                return Err(ModelError::Dimension {
                    what,
                    expected,
                    got,
                });
            }
        }
        if let Some(p) = &self.payload
            && p.link >= robot.desc.links.len()
        {
            return Err(ModelError::UnknownLink {
                context: "payload",
                name: format!("#{}", p.link),
            });
        }
        Ok(())
    }
}
