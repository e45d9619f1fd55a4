//! What the loader makes of URDF constructs that urdf-rs defaults or drops,
//! and the `inspect` report's JSON shape.

use crate::common::load;
use feasible_model::{DynamicsWorkspace, Geometry, Robot, inspect};
use nalgebra::{Matrix3, Rotation3, Vector3};

const TWO: &str = r#"<robot name="t" version="1.1">
  <material name="steel"><color rgba="0.5 0.5 0.6 1"/></material>
  <link name="base"/>
  <joint name="spin" type="continuous">
    <origin xyz="0 0 0.1" quat_xyzw="0 0 0.3826834323650898 0.9238795325112867"/>
    <parent link="base"/><child link="rotor"/><axis xyz="0 0 1"/>
  </joint>
  <link name="rotor">
    <inertial><origin xyz="0.1 0 0" rpy="0 0.5 0"/><mass value="2"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.025"/></inertial>
    <visual><geometry><mesh filename="package://nowhere/rotor.stl" scale="0.001 0.001 0.001"/></geometry>
      <material name="steel"/></visual>
  </link>
  <joint name="slide" type="prismatic">
    <parent link="rotor"/><child link="carriage"/><axis xyz="1 0 0"/>
    <limit lower="-0.1" upper="0.1" effort="50" velocity="0.5"/>
  </joint>
  <link name="carriage"><inertial><mass value="0.5"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link>
  <joint name="follow" type="revolute">
    <parent link="carriage"/><child link="flap"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="5" velocity="1"/>
    <mimic joint="spin"/>
  </joint>
  <link name="flap"><inertial><mass value="0.1"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial></link>
</robot>"#;

#[test]
fn defaults_urdf_rs_would_hide() {
    let robot = Robot::from_urdf_str(TWO).expect("loads");
    assert_eq!(robot.joint_names(), ["spin", "slide"]);
    // Continuous without <limit>: unbounded position, speed and effort.
    let l = robot.limits()[0];
    assert!(l.lower == f64::NEG_INFINITY && l.upper == f64::INFINITY);
    assert!(l.velocity.is_infinite() && l.effort.is_infinite());
    assert!(robot.is_continuous(0) && !robot.is_revolute(1));
    // <mimic> without multiplier/offset: 1 and 0.
    let follow = &robot.joints()[robot.joint_index("follow").expect("j")];
    let m = follow.mimic.as_ref().expect("mimic");
    assert_eq!(
        (m.leader.as_str(), m.multiplier, m.offset),
        ("spin", 1.0, 0.0)
    );
    // Base link without <inertial> is massless, not an error.
    assert!(robot.links()[robot.root_link()].inertial.is_none());
    // Named material resolved; mesh kept with its scale though it does not exist.
    let rotor = &robot.links()[robot.link_index("rotor").expect("l")];
    assert_eq!(rotor.visuals[0].rgba, Some([0.5, 0.5, 0.6, 1.0]));
    assert_eq!(
        rotor.visuals[0].geometry,
        Geometry::Mesh {
            filename: "package://nowhere/rotor.stl".into(),
            scale: [0.001; 3]
        }
    );
    // Rotated inertial frame: tensor in link axes is R I R'.
    let inertial = rotor.inertial.as_ref().expect("inertial");
    let r = Rotation3::from_euler_angles(0.0, 0.5, 0.0).into_inner();
    let expected = r * Matrix3::from_diagonal(&Vector3::new(0.01, 0.02, 0.025)) * r.transpose();
    assert!((inertial.inertia_in_link_axes() - expected).norm() < 1e-15);
    assert!((inertial.com() - Vector3::new(0.1, 0.0, 0.0)).norm() < 1e-15);
}

#[test]
fn quaternion_origin_of_urdf_1_1() {
    // quat_xyzw (0, 0, sin(pi/8), cos(pi/8)) is a 45 deg yaw.
    let robot = Robot::from_urdf_str(TWO).expect("loads");
    let mut ws = DynamicsWorkspace::new(&robot);
    let rotor = robot.link_index("rotor").expect("l");
    let pose = robot
        .world_from_link(&[0.0, 0.0], rotor, &mut ws)
        .expect("fk");
    let yaw = pose.rotation.euler_angles().2;
    assert!(
        (yaw - std::f64::consts::FRAC_PI_4).abs() < 1e-12,
        "yaw {yaw}"
    );
    assert!((pose.translation.vector - Vector3::new(0.0, 0.0, 0.1)).norm() < 1e-15);
    // And the continuous joint adds to it.
    let pose = robot
        .world_from_link(&[0.5, 0.0], rotor, &mut ws)
        .expect("fk");
    assert!((pose.rotation.euler_angles().2 - (std::f64::consts::FRAC_PI_4 + 0.5)).abs() < 1e-12);
}

#[test]
fn forward_kinematics_of_planar2() {
    // Tool at (l1 cos q1 + l2 cos(q1 + q2), 0, 0.3 + l1 sin q1 + l2 sin(q1 + q2)).
    let robot = load("../../robots/planar2.urdf");
    let mut ws = DynamicsWorkspace::new(&robot);
    let (q1, q2) = (0.4, -1.1);
    let tool = robot.link_index("tool_link").expect("tool");
    let p = robot
        .world_from_link(&[q1, q2], tool, &mut ws)
        .expect("fk")
        .translation
        .vector;
    let x = 0.5 * q1.cos() + 0.4 * (q1 + q2).cos();
    let z = 0.3 + 0.5 * q1.sin() + 0.4 * (q1 + q2).sin();
    assert!((p - Vector3::new(x, 0.0, z)).norm() < 1e-14, "{p:?}");
}

#[test]
fn inspect_report_json_has_the_cli_keys() {
    let robot = load("../../robots/planar2.urdf");
    let report =
        inspect(&robot, Some(&[0.1, 0.2]), Some(&[0.3, -0.4]), Some(0.01)).expect("inspect");
    let json = serde_json::to_value(&report).expect("json");
    for key in ["joints", "mass_matrix", "coriolis", "gravity", "A", "B"] {
        assert!(json.get(key).is_some(), "missing {key}");
    }
    assert_eq!(json["joints"], serde_json::json!(["shoulder", "elbow"]));
    assert_eq!(json["A"].as_array().map(Vec::len), Some(4));
    assert_eq!(json["B"][0].as_array().map(Vec::len), Some(2));
    let plain = inspect(&robot, None, None, None).expect("inspect");
    let json = serde_json::to_value(&plain).expect("json");
    assert!(json.get("A").is_none() && json.get("B").is_none());
    assert_eq!(json["coriolis"], serde_json::json!([0.0, 0.0]));
    assert!(plain.to_text().contains("M(q) ="));
    assert!(inspect(&robot, Some(&[0.1]), None, None).is_err());
}

#[test]
fn a_robot_without_moving_joints_has_zero_dof() {
    let xml = r#"<robot name="rigid"><link name="a"/><joint name="f" type="fixed"><parent link="a"/><child link="b"/></joint>
      <link name="b"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link></robot>"#;
    let robot = Robot::from_urdf_str(xml).expect("loads");
    assert_eq!((robot.dof(), robot.moving_bodies()), (0, 0));
    let params = robot.nominal_parameters();
    let lin = robot.linearize(&params, &[], 0.01).expect("linearize");
    assert_eq!((lin.a.nrows(), lin.b.ncols()), (0, 0));
    let mut ws = DynamicsWorkspace::new(&robot);
    robot
        .forward_dynamics(&params, &[], &[], &[], &mut ws, &mut [])
        .expect("fd");
    // Every link of the arm7 can be locked away too.
    let arm7 = load("../../robots/arm7.urdf");
    let names: Vec<String> = arm7.joint_names().to_vec();
    let locks: Vec<(&str, f64)> = names.iter().map(|n| (n.as_str(), 0.0)).collect();
    assert_eq!(arm7.lock(&locks).expect("lock all").dof(), 0);
}

/// A tool frame attached by a fixed joint with a tiny mass and a zero inertia tensor, as
/// widely used vendor descriptions have: a point mass is physical (Pinocchio and KDL load
/// it), so the robot loads and the frame's mass adds to its parent.
#[test]
fn a_point_mass_tool_frame_on_a_fixed_joint_loads() {
    let text = r#"<robot name="t">
  <link name="base"/>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="10" velocity="1"/>
  </joint>
  <link name="l1"><inertial><origin xyz="0.1 0 0"/><mass value="1"/>
    <inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/></inertial></link>
  <joint name="tool_fixed" type="fixed"><parent link="l1"/><child link="tool0"/>
    <origin xyz="0.2 0 0"/></joint>
  <link name="tool0"><inertial><mass value="1e-9"/>
    <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
</robot>"#;
    let robot = Robot::from_urdf_str(text).expect("a PSD (zero) inertia loads");
    assert_eq!(robot.joint_names(), ["j1"]);
    // M about the z axis: 1e-3 + 1 * 0.1^2 for l1, plus 1e-9 * 0.2^2 for the point mass
    // (parallel-axis theorem).
    let mut ws = DynamicsWorkspace::new(&robot);
    let mut m = nalgebra::DMatrix::zeros(1, 1);
    robot
        .mass_matrix(&robot.nominal_parameters(), &[0.0], &mut ws, &mut m)
        .expect("mass matrix");
    let expected = 1e-3 + 0.01 + 1e-9 * 0.04;
    assert!((m[(0, 0)] - expected).abs() <= 1e-12 * expected, "M = {m}");
}

/// A negative principal moment is still refused, naming the link.
#[test]
fn a_negative_principal_moment_is_refused() {
    let text = r#"<robot name="t">
  <link name="base"/>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="bad_link"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="10" velocity="1"/>
  </joint>
  <link name="bad_link"><inertial><mass value="1"/>
    <inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="-1e-6"/></inertial></link>
</robot>"#;
    let err = Robot::from_urdf_str(text)
        .expect_err("negative moment")
        .to_string();
    assert!(
        err.contains("bad_link") && err.contains("negative principal moment"),
        "{err}"
    );
}
