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
