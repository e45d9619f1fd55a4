//! planar2 against the closed-form two-link equations (Spong, Hutchinson &
//! Vidyasagar, Robot Modeling and Control, sec. 7.4.1):
//!
//! M11 = m1 lc1^2 + m2 (l1^2 + lc2^2 + 2 l1 lc2 cos q2) + I1 + I2
//! M12 = m2 (lc2^2 + l1 lc2 cos q2) + I2,   M22 = m2 lc2^2 + I2
//! C qd = (-m2 l1 lc2 sin q2 (2 qd1 qd2 + qd2^2), m2 l1 lc2 sin q2 qd1^2)
//! g = ((m1 lc1 + m2 l1) g0 cos q1 + m2 lc2 g0 cos(q1 + q2), m2 lc2 g0 cos(q1 + q2))

use feasible_model::{DynamicsWorkspace, Robot};
use nalgebra::DMatrix;

const L1: f64 = 0.5;
const LC1: f64 = 0.25;
const LC2: f64 = 0.2;
const M1: f64 = 2.0;
const M2: f64 = 1.2;
const I1: f64 = 0.0420833333;
const I2: f64 = 0.01625;
const G0: f64 = 9.81;

fn robot() -> Robot {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../robots/planar2.urdf");
    Robot::from_urdf_file(path).expect("planar2 loads")
}

#[test]
fn planar2_matches_closed_form() {
    let robot = robot();
    assert_eq!(robot.dof(), 2);
    assert_eq!(robot.joint_names(), ["shoulder", "elbow"]);
    let params = robot.nominal_parameters();
    let mut ws = DynamicsWorkspace::new(&robot);
    let mut m = DMatrix::zeros(2, 2);
    let mut c = [0.0; 2];
    let mut g = [0.0; 2];
    for &(q1, q2, qd1, qd2) in &[
        (0.0, 0.0, 0.0, 0.0),
        (0.3, -0.7, 1.2, -0.4),
        (-1.1, 2.0, -2.0, 3.0),
        (2.5, 1.3, 0.5, 0.9),
    ] {
        let q = [q1, q2];
        let qd = [qd1, qd2];
        robot.mass_matrix(&params, &q, &mut ws, &mut m).expect("M");
        robot
            .coriolis_torque(&params, &q, &qd, &mut ws, &mut c)
            .expect("C");
        robot
            .gravity_torque(&params, &q, &mut ws, &mut g)
            .expect("g");
        let (s2, c2) = q2.sin_cos();
        let m11 = M1 * LC1 * LC1 + M2 * (L1 * L1 + LC2 * LC2 + 2.0 * L1 * LC2 * c2) + I1 + I2;
        let m12 = M2 * (LC2 * LC2 + L1 * LC2 * c2) + I2;
        let m22 = M2 * LC2 * LC2 + I2;
        let h = M2 * L1 * LC2 * s2;
        let c_expected = [-h * (2.0 * qd1 * qd2 + qd2 * qd2), h * qd1 * qd1];
        let g_expected = [
            (M1 * LC1 + M2 * L1) * G0 * q1.cos() + M2 * LC2 * G0 * (q1 + q2).cos(),
            M2 * LC2 * G0 * (q1 + q2).cos(),
        ];
        for (got, want) in [
            (m[(0, 0)], m11),
            (m[(0, 1)], m12),
            (m[(1, 0)], m12),
            (m[(1, 1)], m22),
        ] {
            assert!((got - want).abs() < 1e-12, "M: {got} vs {want}");
        }
        for i in 0..2 {
            assert!(
                (c[i] - c_expected[i]).abs() < 1e-12,
                "C qd[{i}]: {} vs {}",
                c[i],
                c_expected[i]
            );
            assert!(
                (g[i] - g_expected[i]).abs() < 1e-12,
                "g[{i}]: {} vs {}",
                g[i],
                g_expected[i]
            );
        }
    }
}
