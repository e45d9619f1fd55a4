//! Fixtures shared by the test modules.
#![allow(clippy::unwrap_used)]

use feasible_model::Robot;
use feasible_mpc::robot_problem::{RobotProblem, robot_cases};

/// The bench's arm7 regulator problem (`robots/arm7.urdf`, the bench case's weights and
/// start), loaded from the repository.
pub fn arm7() -> RobotProblem {
    let case = robot_cases()
        .into_iter()
        .find(|c| c.name == "arm7")
        .unwrap();
    let path = format!("{}/../../robots/{}", env!("CARGO_MANIFEST_DIR"), case.urdf);
    let robot = Robot::from_urdf_file(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    RobotProblem::new(&case, &robot).unwrap_or_else(|e| panic!("arm7 problem: {e}"))
}
