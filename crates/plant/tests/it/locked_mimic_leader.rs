//! Regression: locking a mimic leader (arm7's `finger_left`) must make its follower
//! (`finger_right`) rigid for the rapier plant too. Before the fix the follower kept
//! `locked = None`, and `RapierPlant::new` refused arm7 with
//! "joint `finger_right`: moving joint without a coordinate".

use feasible_model::Robot;
use feasible_plant::{Plant, PlantConfig, RapierPlant};

#[test]
fn rapier_builds_arm7_with_the_gripper_locked() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../robots/arm7.urdf");
    let robot = Robot::from_urdf_file(path).unwrap_or_else(|e| panic!("{e}"));
    let robot = robot
        .lock(&[("finger_left", 0.02)])
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(robot.dof(), 7);
    // arm7.urdf: finger_right mimics finger_left with multiplier 1, offset 0.
    let follower = robot
        .joints()
        .iter()
        .find(|j| j.name == "finger_right")
        .unwrap_or_else(|| panic!("arm7 has finger_right"));
    assert_eq!(follower.locked, Some(0.02));
    let q0 = [0.0, 0.2, 0.0, -0.6, 0.0, 0.6, 0.0];
    let mut plant = RapierPlant::new(&robot, &PlantConfig::default(), &q0, &[0.0; 7])
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(plant.state_dim(), 14);
    // Hold the configuration with the model's gravity torque for one period: the
    // state must stay within what one 10 ms period of free fall could move it.
    let params = robot.nominal_parameters();
    let mut ws = feasible_model::DynamicsWorkspace::new(&robot);
    let mut g = vec![0.0; 7];
    robot
        .gravity_torque(&params, &q0, &mut ws, &mut g)
        .unwrap_or_else(|e| panic!("{e}"));
    plant.advance(&g, 0.01).unwrap_or_else(|e| panic!("{e}"));
    let drift = plant
        .state()
        .iter()
        .take(7)
        .zip(q0)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    // Gravity compensated by the same model: only the rapier/model integration
    // difference remains (conformance suite: ~1e-4 over 2 s), far below 1e-3.
    assert!(drift < 1e-3, "drift {drift}");
}
