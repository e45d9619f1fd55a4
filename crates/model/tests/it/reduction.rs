//! Fixed-joint merging, locking, mimic joints and parameters each reduce to an
//! independently built model: the same robot written differently.

use crate::common::{Rng, load, path};
use feasible_model::{DynamicsWorkspace, ModelError, Parameters, Robot};
use nalgebra::DMatrix;

/// M, g, C qd, and RNEA of a robot at (q, qd, qdd).
struct Eval {
    m: DMatrix<f64>,
    g: Vec<f64>,
    c: Vec<f64>,
    tau: Vec<f64>,
}

fn eval(robot: &Robot, params: &Parameters, q: &[f64], qd: &[f64], qdd: &[f64]) -> Eval {
    let n = robot.dof();
    let mut ws = DynamicsWorkspace::new(robot);
    let mut m = DMatrix::zeros(n, n);
    let (mut g, mut c, mut tau) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    robot.mass_matrix(params, q, &mut ws, &mut m).expect("M");
    robot.gravity_torque(params, q, &mut ws, &mut g).expect("g");
    robot
        .coriolis_torque(params, q, qd, &mut ws, &mut c)
        .expect("C");
    robot
        .rnea(params, q, qd, qdd, &mut ws, &mut tau)
        .expect("rnea");
    Eval { m, g, c, tau }
}

fn close(a: &[f64], b: &[f64], what: &str) {
    let scale = b.iter().map(|v| v.abs()).fold(1e-9, f64::max);
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!((x - y).abs() <= 1e-11 * scale, "{what}[{i}]: {x} vs {y}");
    }
}

fn text(rel: &str) -> String {
    std::fs::read_to_string(path(rel)).expect("read")
}

/// Embeds `xml` as a robot (panics with the error).
fn robot_from(xml: &str) -> Robot {
    Robot::from_urdf_str(xml).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
#[allow(clippy::approx_constant)] // -0.785398163397 is the file's own rounded -pi/4
fn fixed_joint_merging_equals_the_unmerged_tree_held_still() {
    // panda_like's hand hangs on a fixed joint rotated -45 deg with a rotated
    // inertial frame. Making that joint revolute gives the unmerged tree; held
    // at 0 with zero velocity and acceleration, its dynamics restricted to the
    // other coordinates must equal the merged model's.
    let merged = load("tests/urdf/panda_like.urdf");
    let xml = text("tests/urdf/panda_like.urdf").replace(
        "<joint name=\"panda_hand_joint\" type=\"fixed\">",
        "<joint name=\"panda_hand_joint\" type=\"revolute\"><axis xyz=\"0 0 1\"/><limit lower=\"-1\" upper=\"1\" effort=\"1\" velocity=\"1\"/>",
    );
    let unmerged = robot_from(&xml);
    assert_eq!(unmerged.dof(), merged.dof() + 1);
    let idx: Vec<usize> = merged
        .joint_names()
        .iter()
        .map(|n| unmerged.dof_index(n).expect("joint"))
        .collect();
    let mut rng = Rng(21);
    for _ in 0..4 {
        let q = rng.config(&merged);
        let qd = rng.vec(merged.dof(), 1.0);
        let qdd = rng.vec(merged.dof(), 2.0);
        let lift = |v: &[f64]| {
            let mut out = vec![0.0; unmerged.dof()];
            for (k, &i) in idx.iter().enumerate() {
                out[i] = v[k];
            }
            out
        };
        let a = eval(&merged, &merged.nominal_parameters(), &q, &qd, &qdd);
        let b = eval(
            &unmerged,
            &unmerged.nominal_parameters(),
            &lift(&q),
            &lift(&qd),
            &lift(&qdd),
        );
        let pick = |v: &[f64]| idx.iter().map(|&i| v[i]).collect::<Vec<_>>();
        close(&a.g, &pick(&b.g), "g");
        close(&a.c, &pick(&b.c), "C qd");
        close(&a.tau, &pick(&b.tau), "rnea");
        let bm: Vec<f64> = idx
            .iter()
            .flat_map(|&i| idx.iter().map(move |&j| (i, j)))
            .map(|(i, j)| b.m[(i, j)])
            .collect();
        let am: Vec<f64> = a.m.transpose().iter().copied().collect();
        close(&am, &bm, "M");
        // Locking the revolute hand joint at 0.4 equals a fixed joint rotated by
        // 0.4 more about z.
        let locked = unmerged.lock(&[("panda_hand_joint", 0.4)]).expect("lock");
        let turned = robot_from(&text("tests/urdf/panda_like.urdf").replace(
            "<origin rpy=\"0 0 -0.785398163397\" xyz=\"0 0 0\"/>",
            &format!(
                "<origin rpy=\"0 0 {}\" xyz=\"0 0 0\"/>",
                -0.785398163397 + 0.4
            ),
        ));
        let la = eval(&locked, &locked.nominal_parameters(), &q, &qd, &qdd);
        let lb = eval(&turned, &turned.nominal_parameters(), &q, &qd, &qdd);
        close(&la.g, &lb.g, "locked g");
        close(&la.tau, &lb.tau, "locked rnea");
        assert_eq!(locked.dof(), merged.dof());
    }
}

/// `q_full` of the robot without `<mimic>`, given its names and the follower map.
fn mimic_reduction(file: &str, follower: &str, leader: &str, mult: f64, offset: f64) {
    let with = load(file);
    let xml = text(file);
    let start = xml.find("<mimic").expect("has mimic");
    let end = start + xml[start..].find("/>").expect("closed") + 2;
    let without = robot_from(&format!("{}{}", &xml[..start], &xml[end..]));
    assert_eq!(
        without.dof(),
        with.dof() + 1,
        "{file}: the follower is a coordinate once freed"
    );
    assert_eq!(with.moving_bodies(), without.moving_bodies());
    let n = with.dof();
    let nf = without.dof();
    // G: full from reduced.
    let mut gmat = DMatrix::zeros(nf, n);
    for (k, name) in with.joint_names().iter().enumerate() {
        gmat[(without.dof_index(name).expect("joint"), k)] = 1.0;
    }
    let fi = without.dof_index(follower).expect("follower");
    let li = with.dof_index(leader).expect("leader");
    gmat[(fi, li)] = mult;
    let mut rng = Rng(33);
    let mut params_with = with.nominal_parameters();
    params_with.clear_damping_and_friction();
    let mut params_without = without.nominal_parameters();
    params_without.clear_damping_and_friction();
    for _ in 0..4 {
        let q = rng.config(&with);
        let qd = rng.vec(n, 1.0);
        let qdd = rng.vec(n, 2.0);
        let full = |v: &[f64], off: f64| {
            let r = &gmat * nalgebra::DVector::from_column_slice(v);
            let mut out: Vec<f64> = r.iter().copied().collect();
            out[fi] += off;
            out
        };
        let a = eval(&with, &params_with, &q, &qd, &qdd);
        let b = eval(
            &without,
            &params_without,
            &full(&q, offset),
            &full(&qd, 0.0),
            &full(&qdd, 0.0),
        );
        let reduce = |v: &[f64]| {
            (gmat.transpose() * nalgebra::DVector::from_column_slice(v))
                .iter()
                .copied()
                .collect::<Vec<_>>()
        };
        close(&a.g, &reduce(&b.g), "g");
        close(&a.c, &reduce(&b.c), "C qd");
        close(&a.tau, &reduce(&b.tau), "rnea");
        let mr = gmat.transpose() * &b.m * &gmat;
        close(a.m.as_slice(), mr.as_slice(), "M");
    }
}

#[test]
fn mimic_joints_reduce_by_their_jacobian() {
    // M = G' M_full G etc. with q_follower = multiplier * q_leader + offset.
    mimic_reduction(
        "../../robots/arm7.urdf",
        "finger_right",
        "finger_left",
        1.0,
        0.0,
    );
    mimic_reduction(
        "tests/urdf/mobile_like.urdf",
        "r_finger_joint",
        "l_finger_joint",
        -1.0,
        0.02,
    );
}

#[test]
fn locking_and_mimic_reduce_degrees_of_freedom() {
    let arm7 = load("../../robots/arm7.urdf");
    assert_eq!((arm7.dof(), arm7.moving_bodies()), (8, 9));
    assert_eq!(arm7.moving_joint_names().last(), Some(&"finger_right"));
    assert!(arm7.has_mimic_joints());
    // Locking the leader locks its follower too: a plain 7-joint arm.
    let locked = arm7.lock(&[("finger_left", 0.02)]).expect("lock");
    assert_eq!((locked.dof(), locked.moving_bodies()), (7, 7));
    assert!(!locked.has_mimic_joints());
    assert_eq!(
        locked.joints()[locked.joint_index("finger_left").expect("j")].locked,
        Some(0.02)
    );
    // Both, consistently, is fine; the follower alone or inconsistently is not.
    let both = arm7
        .lock(&[("finger_left", 0.02), ("finger_right", 0.02)])
        .expect("lock both");
    assert_eq!(both.dof(), 7);
    assert!(matches!(
        arm7.lock(&[("finger_right", 0.02)]),
        Err(ModelError::InvalidLock { .. })
    ));
    assert!(matches!(
        arm7.lock(&[("finger_left", 0.02), ("finger_right", 0.03)]),
        Err(ModelError::InvalidLock { .. })
    ));
    assert!(matches!(
        arm7.lock(&[("finger_left", 0.5)]),
        Err(ModelError::InvalidLock { .. })
    ));
    assert!(matches!(
        arm7.lock(&[("tcp", 0.0)]),
        Err(ModelError::InvalidLock { .. })
    ));
    assert!(matches!(
        arm7.lock(&[("nope", 0.0)]),
        Err(ModelError::UnknownJoint { .. })
    ));
    // Locking arm joints too, then more on the locked robot.
    let five = locked
        .lock(&[("joint7", 0.3), ("joint6", -0.2)])
        .expect("lock more");
    assert_eq!(five.dof(), 5);
    assert_eq!(
        five.joint_names(),
        ["joint1", "joint2", "joint3", "joint4", "joint5"]
    );
}

#[test]
fn payload_equals_an_extra_fixed_link() {
    // A payload at `tool` equals a URDF with that body attached by a fixed joint.
    let arm3 = load("../../robots/arm3.urdf");
    let mut params = arm3.nominal_parameters();
    let inertia = [
        [0.004, 0.0005, 0.0],
        [0.0005, 0.003, 0.0002],
        [0.0, 0.0002, 0.002],
    ];
    params
        .set_payload(&arm3, "tool", 1.5, [0.01, -0.02, 0.09], inertia)
        .expect("payload");
    let extra = r#"<joint name="payload_joint" type="fixed"><origin xyz="0.01 -0.02 0.09"/><parent link="tool"/><child link="payload"/></joint>
  <link name="payload"><inertial><mass value="1.5"/><inertia ixx="0.004" ixy="0.0005" ixz="0" iyy="0.003" iyz="0.0002" izz="0.002"/></inertial></link>
</robot>"#;
    let with_link = robot_from(&text("../../robots/arm3.urdf").replace("</robot>", extra));
    let mut rng = Rng(4);
    for _ in 0..4 {
        let q = rng.config(&arm3);
        let qd = rng.vec(3, 1.0);
        let qdd = rng.vec(3, 2.0);
        let a = eval(&arm3, &params, &q, &qd, &qdd);
        let b = eval(&with_link, &with_link.nominal_parameters(), &q, &qd, &qdd);
        close(&a.tau, &b.tau, "rnea");
        close(&a.g, &b.g, "g");
        close(a.m.as_slice(), b.m.as_slice(), "M");
    }
}

#[test]
fn mass_scale_equals_scaled_urdf() {
    // Scaling a link by s multiplies its mass and inertia tensor by s.
    let make = |m: f64| {
        format!(
            r#"<robot name="r"><link name="base"/>
  <joint name="j1" type="revolute"><origin xyz="0 0 0.2"/><parent link="base"/><child link="a"/><axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="10" velocity="2"/></joint>
  <link name="a"><inertial><origin xyz="0.1 0 0.02" rpy="0.1 0.2 0.3"/><mass value="{}"/><inertia ixx="{}" ixy="{}" ixz="0" iyy="{}" iyz="0" izz="{}"/></inertial></link>
  <joint name="j2" type="revolute"><origin xyz="0.3 0 0"/><parent link="a"/><child link="b"/><axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="10" velocity="2"/></joint>
  <link name="b"><inertial><origin xyz="0.1 0 0"/><mass value="0.7"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.002"/></inertial></link>
</robot>"#,
            m,
            0.01 * m,
            0.001 * m,
            0.012 * m,
            0.015 * m
        )
    };
    let nominal = robot_from(&make(1.0));
    let doubled = robot_from(&make(2.5));
    let mut params = nominal.nominal_parameters();
    params
        .set_link_mass_scale(&nominal, "a", 2.5)
        .expect("scale");
    let (q, qd, qdd) = ([0.4, -1.0], [0.7, 0.3], [1.0, -2.0]);
    let a = eval(&nominal, &params, &q, &qd, &qdd);
    let b = eval(&doubled, &doubled.nominal_parameters(), &q, &qd, &qdd);
    close(&a.tau, &b.tau, "rnea");
    close(a.m.as_slice(), b.m.as_slice(), "M");
    assert!(matches!(
        params.set_link_mass_scale(&nominal, "zz", 1.0),
        Err(ModelError::UnknownLink { .. })
    ));
    assert!(matches!(
        params.set_link_mass_scale(&nominal, "a", -1.0),
        Err(ModelError::InvalidParameter { .. })
    ));
}

#[test]
fn damping_and_friction_overrides() {
    // f = damping qd + friction tanh(qd / v_f), v_f = 0.1 by default.
    let arm3 = load("../../robots/arm3.urdf");
    let mut params = arm3.nominal_parameters();
    params
        .set_damping(&arm3, "elbow_pitch", 2.0)
        .expect("damping");
    params
        .set_friction(&arm3, "elbow_pitch", 0.5)
        .expect("friction");
    let mut f = [0.0; 3];
    arm3.friction_torque(&params, &[1.0, -1.0, 0.05], &mut f)
        .expect("f");
    assert!((f[0] - 0.2).abs() < 1e-15 && (f[1] + 0.2).abs() < 1e-15);
    assert!((f[2] - (2.0 * 0.05 + 0.5 * (0.5f64).tanh())).abs() < 1e-15);
    assert!(matches!(
        params.set_damping(&arm3, "wrist_mount", 1.0),
        Err(ModelError::InvalidParameter { .. })
    ));
    // Parameters of another robot are refused, not misread.
    let other = load("../../robots/planar2.urdf").nominal_parameters();
    assert!(matches!(
        arm3.friction_torque(&other, &[0.0; 3], &mut f),
        Err(ModelError::Dimension { .. })
    ));
}
