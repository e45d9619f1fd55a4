//! Loading the scenario's URDF robot during validation, so that dimensions,
//! joint names and limits are checked against the robot itself.

use std::path::Path;

use feasible_model::Robot;

/// The loaded (and locked) robot with the facts validation needs.
pub(crate) struct RobotInfo {
    /// The robot after locking.
    pub robot: Robot,
    /// Lower position limits per degree of freedom.
    pub q_min: Vec<f64>,
    /// Upper position limits.
    pub q_max: Vec<f64>,
    /// Velocity limits.
    pub qd_max: Vec<f64>,
    /// Effort limits.
    pub tau_max: Vec<f64>,
}

impl RobotInfo {
    /// Degrees of freedom after locking.
    pub fn dof(&self) -> usize {
        self.robot.dof()
    }
}

/// Why the robot could not be prepared.
pub(crate) enum RobotFault {
    /// The URDF did not load.
    Urdf(String),
    /// A lock was rejected (unknown joint, bad value).
    Lock(String),
}

/// Load `path` and lock `lock` (joint name, position).
pub(crate) fn load_robot(path: &Path, lock: &[(String, f64)]) -> Result<RobotInfo, RobotFault> {
    let robot = Robot::from_urdf_file(path).map_err(|e| RobotFault::Urdf(e.to_string()))?;
    let robot = if lock.is_empty() {
        robot
    } else {
        let locks: Vec<(&str, f64)> = lock.iter().map(|(n, v)| (n.as_str(), *v)).collect();
        robot
            .lock(&locks)
            .map_err(|e| RobotFault::Lock(e.to_string()))?
    };
    Ok(RobotInfo {
        q_min: robot.position_lower(),
        q_max: robot.position_upper(),
        qd_max: robot.velocity_limits(),
        tau_max: robot.effort_limits(),
        robot,
    })
}

/// The robot's nominal parameters as the plant crate's schedule check reads them.
pub(crate) struct RobotNominal<'a>(pub &'a Robot);

impl feasible_plant::spec::NominalParameters for RobotNominal<'_> {
    fn link_names(&self) -> Vec<String> {
        self.0
            .links()
            .iter()
            .filter(|l| l.inertial.is_some())
            .map(|l| l.name.clone())
            .collect()
    }

    fn link_inertial(&self, link: &str) -> Option<(f64, [f64; 3], [f64; 6])> {
        let l = self.0.links().get(self.0.link_index(link)?)?;
        let inertial = l.inertial.as_ref()?;
        let c = inertial.com();
        let i = inertial.inertia_in_link_axes();
        Some((
            inertial.mass,
            [c.x, c.y, c.z],
            [
                i[(0, 0)],
                i[(1, 1)],
                i[(2, 2)],
                i[(0, 1)],
                i[(0, 2)],
                i[(1, 2)],
            ],
        ))
    }

    fn joint_dynamics(&self, joint: &str) -> Option<(f64, f64)> {
        let j = self.0.joints().get(self.0.joint_index(joint)?)?;
        Some((j.damping, j.friction))
    }
}
