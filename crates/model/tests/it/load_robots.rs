//! Every URDF the project ships or tests against loads, with the expected
//! degrees of freedom (counted by hand from each file).

use feasible_model::{Geometry, JointKind, Robot};

fn path(rel: &str) -> String {
    format!("{}/{rel}", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn project_robots_load() {
    for (file, dof, names) in [
        ("../../robots/planar2.urdf", 2, vec!["shoulder", "elbow"]),
        (
            "../../robots/arm3.urdf",
            3,
            vec!["base_yaw", "shoulder_pitch", "elbow_pitch"],
        ),
        (
            "../../robots/arm7.urdf",
            8,
            vec![
                "joint1",
                "joint2",
                "joint3",
                "joint4",
                "joint5",
                "joint6",
                "joint7",
                "finger_left",
            ],
        ),
    ] {
        let robot = Robot::from_urdf_file(path(file)).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(robot.dof(), dof, "{file}");
        assert_eq!(robot.joint_names(), names.as_slice(), "{file}");
    }
}

#[test]
fn vendor_style_files_load() {
    // panda_like: 7 arm joints + finger_joint1 (finger_joint2 mimics it).
    // ur_like: 6 joints, 3 of them continuous.
    // mobile_like: 2 wheels + torso + 2 head + 5 arm + l_finger (r_finger mimics).
    for (file, dof, bodies) in [
        ("tests/urdf/panda_like.urdf", 8, 9),
        ("tests/urdf/ur_like.urdf", 6, 6),
        ("tests/urdf/mobile_like.urdf", 11, 12),
    ] {
        let robot = Robot::from_urdf_file(path(file)).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(robot.dof(), dof, "{file}");
        assert_eq!(robot.moving_bodies(), bodies, "{file}");
        // Meshes are kept by name although the files do not exist.
        let meshes = robot
            .links()
            .iter()
            .flat_map(|l| l.visuals.iter().chain(&l.collisions))
            .filter(|s| matches!(&s.geometry, Geometry::Mesh { filename, .. } if filename.starts_with("package://")))
            .count();
        assert!(meshes > 0, "{file}");
    }
    let ur = Robot::from_urdf_file(path("tests/urdf/ur_like.urdf")).expect("ur");
    let continuous = (0..ur.dof()).filter(|&i| ur.is_continuous(i)).count();
    assert_eq!(continuous, 3);
    assert!(ur.limits()[3].lower.is_infinite());
    // Non-unit axis "0 0 2" normalised.
    let j = &ur.joints()[ur.joint_index("shoulder_lift_joint").expect("joint")];
    assert_eq!(j.kind, JointKind::Revolute);
    assert!((j.axis.norm() - 1.0).abs() < 1e-15 && (j.axis.z - 1.0).abs() < 1e-15);
}

#[test]
fn joint_coordinates_follow_mimic_chains() {
    let robot = Robot::from_urdf_file(path("tests/urdf/panda_like.urdf")).expect("panda_like");
    let joint = |name: &str| robot.joint_index(name).expect("joint");
    let finger1 = robot
        .dof_index("panda_finger_joint1")
        .expect("finger 1 is a coordinate");
    // An independent joint drives itself; the mimic follows its leader (the URDF's default
    // multiplier 1 and offset 0).
    assert_eq!(
        robot.joint_coordinate(joint("panda_finger_joint1")),
        Some((finger1, 1.0, 0.0))
    );
    assert_eq!(
        robot.joint_coordinate(joint("panda_finger_joint2")),
        Some((finger1, 1.0, 0.0))
    );
    // mobile_like's right finger: q = -1 * q_left + 0.02.
    let mobile = Robot::from_urdf_file(path("tests/urdf/mobile_like.urdf")).expect("mobile_like");
    let left = mobile.dof_index("l_finger_joint").expect("left finger");
    let right = mobile.joint_index("r_finger_joint").expect("right finger");
    assert_eq!(mobile.joint_coordinate(right), Some((left, -1.0, 0.02)));
    // A locked leader takes its follower's coordinate with it; an index past the joints
    // has none.
    let locked = robot
        .lock(&[("panda_finger_joint1", 0.02)])
        .expect("lock the leader");
    let j2 = locked.joint_index("panda_finger_joint2").expect("joint");
    assert_eq!(locked.joint_coordinate(j2), None);
    assert_eq!(robot.joint_coordinate(robot.joints().len()), None);
    // A fixed joint has no coordinate.
    let fixed = robot
        .joints()
        .iter()
        .position(|j| j.kind == JointKind::Fixed)
        .expect("a fixed joint");
    assert_eq!(robot.joint_coordinate(fixed), None);
}
