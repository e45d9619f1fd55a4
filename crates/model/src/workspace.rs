//! [`DynamicsWorkspace`]: every buffer the dynamics algorithms need, allocated
//! once per robot and reused, so that the control step does not allocate.

use nalgebra::{DMatrix, Vector3};

use crate::error::ModelError;
use crate::robot::Robot;
use crate::spatial::{Force, Inertia, Motion, Pose};

/// Scratch space for the dynamics of one [`Robot`] (create with
/// [`DynamicsWorkspace::new`]; reuse across calls).
#[derive(Clone, Debug)]
pub struct DynamicsWorkspace {
    pub(crate) bodies: usize,
    pub(crate) dof: usize,
    /// Full (per moving body) coordinates, velocities, accelerations, efforts.
    pub(crate) q_full: Vec<f64>,
    pub(crate) qd_full: Vec<f64>,
    pub(crate) qdd_full: Vec<f64>,
    pub(crate) tau_full: Vec<f64>,
    pub(crate) parent_from_body: Vec<Pose>,
    pub(crate) world_from_body: Vec<Pose>,
    /// Effective inertia of each body under the current parameters (body frame).
    pub(crate) inertia: Vec<Inertia>,
    pub(crate) composite: Vec<Inertia>,
    pub(crate) v: Vec<Motion>,
    pub(crate) a: Vec<Motion>,
    pub(crate) f: Vec<Force>,
    pub(crate) m_full: DMatrix<f64>,
    /// Reduced mass matrix, factored in place by forward dynamics.
    pub(crate) m_red: DMatrix<f64>,
    pub(crate) dg_full: DMatrix<f64>,
    pub(crate) tmp: Vec<f64>,
    pub(crate) tmp_b: Vec<f64>,
    pub(crate) tmp_c: Vec<f64>,
    /// Gravity derivative: joint axes and origins in the world, subtree mass and
    /// first moment (world).
    pub(crate) axis_world: Vec<Vector3<f64>>,
    pub(crate) origin_world: Vec<Vector3<f64>>,
    pub(crate) sub_mass: Vec<f64>,
    pub(crate) sub_moment: Vec<Vector3<f64>>,
}

impl DynamicsWorkspace {
    /// Buffers sized for `robot`.
    pub fn new(robot: &Robot) -> Self {
        let nb = robot.bodies.len();
        let n = robot.dof();
        DynamicsWorkspace {
            bodies: nb,
            dof: n,
            q_full: vec![0.0; nb],
            qd_full: vec![0.0; nb],
            qdd_full: vec![0.0; nb],
            tau_full: vec![0.0; nb],
            parent_from_body: vec![Pose::IDENTITY; nb],
            world_from_body: vec![Pose::IDENTITY; nb],
            inertia: vec![Inertia::ZERO; nb],
            composite: vec![Inertia::ZERO; nb],
            v: vec![Motion::ZERO; nb],
            a: vec![Motion::ZERO; nb],
            f: vec![Force::ZERO; nb],
            m_full: DMatrix::zeros(nb, nb),
            m_red: DMatrix::zeros(n, n),
            dg_full: DMatrix::zeros(nb, nb),
            tmp: vec![0.0; n],
            tmp_b: vec![0.0; n],
            tmp_c: vec![0.0; n],
            axis_world: vec![Vector3::zeros(); nb],
            origin_world: vec![Vector3::zeros(); nb],
            sub_mass: vec![0.0; nb],
            sub_moment: vec![Vector3::zeros(); nb],
        }
    }

    /// Checks the workspace was made for `robot`.
    pub(crate) fn check(&self, robot: &Robot) -> Result<(), ModelError> {
        if self.bodies != robot.bodies.len() {
            return Err(ModelError::Dimension {
                what: "workspace (moving bodies)",
                expected: robot.bodies.len(),
                got: self.bodies,
            });
        }
        if self.dof != robot.dof() {
            return Err(ModelError::Dimension {
                what: "workspace (dof)",
                expected: robot.dof(),
                got: self.dof,
            });
        }
        Ok(())
    }
}
