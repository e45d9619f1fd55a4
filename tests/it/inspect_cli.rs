//! `feasible inspect` end to end: the real binary's JSON against the
//! textbook closed form of the two-link arm, the zero-order-hold `A`, `B` against our own
//! matrix exponential, `--lock` on arm7, and bad inputs (exit 2, one line naming the fault).

use std::time::Duration;

use crate::common::*;
use nalgebra::{DMatrix, DVector};

const CAP: Duration = Duration::from_secs(60);

fn inspect(args: &[&str]) -> Outcome {
    let mut all = vec!["inspect"];
    all.extend_from_slice(args);
    run_capped(FEASIBLE, &all, &repo(), CAP)
}

fn inspect_json(args: &[&str]) -> serde_json::Value {
    let out = inspect(args);
    assert_eq!(out.code, Some(0), "{}", out.describe());
    serde_json::from_str(&out.stdout)
        .unwrap_or_else(|e| panic!("stdout is not JSON ({e}): {}", out.stdout))
}

fn matrix(v: &serde_json::Value, what: &str) -> DMatrix<f64> {
    let rows = rows_f64(v, what);
    let n = rows.len();
    let m = rows.first().map_or(0, Vec::len);
    assert!(rows.iter().all(|r| r.len() == m), "{what}: ragged {rows:?}");
    DMatrix::from_fn(n, m, |i, j| rows[i][j])
}

fn assert_close(got: &DMatrix<f64>, want: &DMatrix<f64>, tol: f64, what: &str) {
    assert_eq!(got.shape(), want.shape(), "{what}: shape");
    let err = (got - want).abs().max();
    let scale = want.abs().max().max(1.0);
    assert!(
        err <= tol * scale,
        "{what}: max error {err:e} > {tol:e} * {scale}\n got  {got}\n want {want}"
    );
}

/// planar2's parameters, hard-coded from robots/planar2.urdf (its header comment and the
/// `<inertial>` elements): l1 = 0.5 m, lc1 = 0.25 m, lc2 = 0.2 m, m1 = 2.0 kg,
/// m2 = 1.2 kg, I1 = 0.0420833333, I2 = 0.01625 kg m^2 about the joint axis (y), viscous
/// damping 0.05 N m s/rad per joint. `planar2_file_still_has_these_numbers` guards them.
struct Planar2 {
    l1: f64,
    lc1: f64,
    lc2: f64,
    m1: f64,
    m2: f64,
    i1: f64,
    i2: f64,
    damping: f64,
}

const P2: Planar2 = Planar2 {
    l1: 0.5,
    lc1: 0.25,
    lc2: 0.2,
    m1: 2.0,
    m2: 1.2,
    i1: 0.0420833333,
    i2: 0.01625,
    damping: 0.05,
};
const GRAVITY: f64 = 9.81;

impl Planar2 {
    /// Spong, Hutchinson & Vidyasagar (2006), sec. 7.4.1: the planar elbow manipulator.
    fn mass_matrix(&self, q: &[f64]) -> DMatrix<f64> {
        let c2 = q[1].cos();
        let d11 = self.m1 * self.lc1.powi(2)
            + self.m2 * (self.l1.powi(2) + self.lc2.powi(2) + 2.0 * self.l1 * self.lc2 * c2)
            + self.i1
            + self.i2;
        let d12 = self.m2 * (self.lc2.powi(2) + self.l1 * self.lc2 * c2) + self.i2;
        let d22 = self.m2 * self.lc2.powi(2) + self.i2;
        DMatrix::from_row_slice(2, 2, &[d11, d12, d12, d22])
    }

    /// `C(q, qd) qd` with `h = -m2 l1 lc2 sin q2`: `(h qd2 (2 qd1 + qd2), -h qd1^2)`.
    fn coriolis(&self, q: &[f64], qd: &[f64]) -> DVector<f64> {
        let h = -self.m2 * self.l1 * self.lc2 * q[1].sin();
        DVector::from_vec(vec![h * qd[1] * (2.0 * qd[0] + qd[1]), -h * qd[0] * qd[0]])
    }

    /// `g(q) = dV/dq`, `V = g (m1 lc1 sin q1 + m2 (l1 sin q1 + lc2 sin(q1 + q2)))`
    /// (both axes are -y, so positive q lifts the arm towards +z).
    fn gravity(&self, q: &[f64]) -> DVector<f64> {
        let c1 = q[0].cos();
        let c12 = (q[0] + q[1]).cos();
        DVector::from_vec(vec![
            (self.m1 * self.lc1 + self.m2 * self.l1) * GRAVITY * c1
                + self.m2 * self.lc2 * GRAVITY * c12,
            self.m2 * self.lc2 * GRAVITY * c12,
        ])
    }

    /// `dg/dq`, differentiated by hand from [`Self::gravity`].
    fn gravity_jacobian(&self, q: &[f64]) -> DMatrix<f64> {
        let s1 = q[0].sin();
        let s12 = (q[0] + q[1]).sin();
        let a = self.m2 * self.lc2 * GRAVITY * s12;
        let k11 = -(self.m1 * self.lc1 + self.m2 * self.l1) * GRAVITY * s1 - a;
        DMatrix::from_row_slice(2, 2, &[k11, -a, -a, -a])
    }
}

/// `exp(M)` by a scaled Taylor series (our own; `M` is small here: `||Ac dt|| ~ 1`).
fn expm_taylor(m: &DMatrix<f64>) -> DMatrix<f64> {
    let norm = m.abs().row_sum().max();
    let squarings = if norm > 0.5 {
        (norm / 0.5).log2().ceil() as i32
    } else {
        0
    };
    let scaled = m / 2f64.powi(squarings);
    let n = m.nrows();
    let mut sum = DMatrix::identity(n, n);
    let mut term = DMatrix::identity(n, n);
    for k in 1..30 {
        term = &term * &scaled / f64::from(k);
        sum += &term;
    }
    for _ in 0..squarings {
        sum = &sum * &sum;
    }
    sum
}

#[test]
fn planar2_file_still_has_these_numbers() {
    let text = std::fs::read_to_string(repo().join("robots/planar2.urdf")).expect("read");
    for needle in [
        r#"<origin xyz="0.25 0 0" rpy="0 0 0"/>"#,
        r#"<mass value="2.0"/>"#,
        r#"iyy="0.0420833333""#,
        r#"<origin xyz="0.5 0 0" rpy="0 0 0"/>"#,
        r#"<origin xyz="0.2 0 0" rpy="0 0 0"/>"#,
        r#"<mass value="1.2"/>"#,
        r#"iyy="0.01625""#,
        r#"<dynamics damping="0.05" friction="0.0"/>"#,
        r#"<axis xyz="0 -1 0"/>"#,
    ] {
        assert!(text.contains(needle), "robots/planar2.urdf lost {needle}");
    }
}

#[test]
fn planar2_matches_the_closed_form_and_zoh_of_the_continuous_model() {
    let (q, qd, dt) = ([0.3, -0.4], [0.1, 0.2], 0.01);
    let v = inspect_json(&[
        "robots/planar2.urdf",
        "--json",
        "--q",
        "0.3,-0.4",
        "--qd",
        "0.1,0.2",
        "--linearize",
        "--dt",
        "0.01",
    ]);
    let joints: Vec<&str> = v["joints"]
        .as_array()
        .expect("joints")
        .iter()
        .map(|j| j.as_str().expect("joint name"))
        .collect();
    assert_eq!(joints, ["shoulder", "elbow"]);

    let m_want = P2.mass_matrix(&q);
    let m_got = matrix(&v["mass_matrix"], "mass_matrix");
    assert_close(&m_got, &m_want, 1e-9, "M(q)");
    let c_got = DVector::from_vec(vec_f64(&v["coriolis"], "coriolis"));
    let c_want = P2.coriolis(&q, &qd);
    assert!(
        (&c_got - &c_want).amax() <= 1e-10,
        "C qd: got {c_got}, want {c_want}"
    );
    let g_got = DVector::from_vec(vec_f64(&v["gravity"], "gravity"));
    let g_want = P2.gravity(&q);
    assert!(
        (&g_got - &g_want).amax() <= 1e-8,
        "g: got {g_got}, want {g_want}"
    );

    // Continuous model at (q*, 0), x = (q - q*, qd), u = tau - g(q*):
    // Ac = [[0, I], [-M^-1 dg/dq, -M^-1 D]], Bc = [0; M^-1], D = 0.05 I (URDF damping).
    let minv = m_want.clone().try_inverse().expect("M invertible");
    let kq = P2.gravity_jacobian(&q);
    let mut ac = DMatrix::zeros(4, 4);
    ac.view_mut((0, 2), (2, 2))
        .copy_from(&DMatrix::identity(2, 2));
    ac.view_mut((2, 0), (2, 2)).copy_from(&(-&minv * &kq));
    ac.view_mut((2, 2), (2, 2))
        .copy_from(&(-&minv * P2.damping));
    let mut bc = DMatrix::zeros(4, 2);
    bc.view_mut((2, 0), (2, 2)).copy_from(&minv);
    // Exact ZOH (Van Loan): exp([[Ac, Bc], [0, 0]] dt) = [[A, B], [0, I]].
    let mut aug = DMatrix::zeros(6, 6);
    aug.view_mut((0, 0), (4, 4)).copy_from(&(&ac * dt));
    aug.view_mut((0, 4), (4, 2)).copy_from(&(&bc * dt));
    let e = expm_taylor(&aug);
    let a_want = e.view((0, 0), (4, 4)).into_owned();
    let b_want = e.view((0, 4), (4, 2)).into_owned();

    let a_got = matrix(&v["A"], "A");
    let b_got = matrix(&v["B"], "B");
    assert_close(&a_got, &a_want, 1e-9, "A = expm(Ac dt)");
    assert_close(&b_got, &b_want, 1e-9, "B = int_0^dt expm(Ac s) ds Bc");

    // Structure, to first/second order in dt (independent of the series above):
    // A = I + dt Ac + O(dt^2); B's position block = dt^2/2 M^-1 + O(dt^3),
    // its velocity block = dt M^-1 + O(dt^2).
    let first_order = DMatrix::identity(4, 4) + &ac * dt;
    assert!((&a_got - &first_order).abs().max() <= 10.0 * dt * dt * ac.abs().max().powi(2));
    let b_pos = b_got.view((0, 0), (2, 2)).into_owned();
    let b_vel = b_got.view((2, 0), (2, 2)).into_owned();
    let b_pos_err = (&b_pos - &minv * (dt * dt / 2.0)).abs().max();
    let b_vel_err = (&b_vel - &minv * dt).abs().max();
    let scale = ac.abs().max() * minv.abs().max();
    assert!(
        b_pos_err <= dt.powi(3) * scale,
        "B position block: {b_pos_err:e}"
    );
    assert!(
        b_vel_err <= dt.powi(2) * scale,
        "B velocity block: {b_vel_err:e}"
    );
    eprintln!(
        "planar2: |B_pos - dt^2/2 M^-1| = {b_pos_err:.3e}, |B_vel - dt M^-1| = {b_vel_err:.3e}"
    );
}

#[test]
fn default_q_and_qd_are_zero_and_text_output_works() {
    let v = inspect_json(&["robots/planar2.urdf", "--json"]);
    let g = vec_f64(&v["gravity"], "gravity");
    let want = P2.gravity(&[0.0, 0.0]);
    assert!(
        (g[0] - want[0]).abs() < 1e-8 && (g[1] - want[1]).abs() < 1e-8,
        "{g:?}"
    );
    // qd = 0: no Coriolis torque at all.
    assert!(
        vec_f64(&v["coriolis"], "coriolis")
            .iter()
            .all(|c| *c == 0.0)
    );
    assert!(v.get("A").is_none_or(serde_json::Value::is_null));

    let out = inspect(&["robots/planar2.urdf"]);
    assert_eq!(out.code, Some(0), "{}", out.describe());
    assert!(out.stdout.contains("shoulder") && out.stdout.contains("elbow"));
}

#[test]
fn lock_on_arm7_removes_the_gripper_coordinate_and_keeps_the_arm_dynamics() {
    // Unlocked: 7 arm joints + finger_left (finger_right mimics it, so it is no coordinate).
    let q_arm = "0.1,0.5,-0.2,-1.2,0.3,0.9,0.4";
    let free = inspect_json(&[
        "robots/arm7.urdf",
        "--json",
        "--q",
        &format!("{q_arm},0.02"),
    ]);
    let free_joints: Vec<String> = serde_json::from_value(free["joints"].clone()).expect("joints");
    assert_eq!(free_joints.len(), 8, "{free_joints:?}");
    assert!(free_joints.contains(&"finger_left".to_owned()));
    assert!(!free_joints.contains(&"finger_right".to_owned()));

    let locked = inspect_json(&[
        "robots/arm7.urdf",
        "--lock",
        "finger_left=0.02",
        "--json",
        "--q",
        q_arm,
    ]);
    let locked_joints: Vec<String> =
        serde_json::from_value(locked["joints"].clone()).expect("joints");
    assert_eq!(
        locked_joints,
        (1..=7).map(|i| format!("joint{i}")).collect::<Vec<_>>()
    );
    // Locking a joint at the position it has in the free robot (at rest) removes its row
    // and column and nothing else: M_locked = M_free[arm, arm], g_locked = g_free[arm].
    let arm: Vec<usize> = locked_joints
        .iter()
        .map(|j| free_joints.iter().position(|f| f == j).expect("arm joint"))
        .collect();
    let m_free = matrix(&free["mass_matrix"], "mass_matrix");
    let m_locked = matrix(&locked["mass_matrix"], "mass_matrix");
    let m_sub = DMatrix::from_fn(7, 7, |i, j| m_free[(arm[i], arm[j])]);
    assert_close(&m_locked, &m_sub, 1e-10, "M locked vs free submatrix");
    let g_free = vec_f64(&free["gravity"], "gravity");
    let g_locked = vec_f64(&locked["gravity"], "gravity");
    for (i, &a) in arm.iter().enumerate() {
        assert!(
            (g_locked[i] - g_free[a]).abs() <= 1e-10 * (1.0 + g_free[a].abs()),
            "g[{}]: locked {} vs free {}",
            locked_joints[i],
            g_locked[i],
            g_free[a]
        );
    }
}

/// The bad-input contract: exit 2, exactly one non-empty line on stderr, which contains
/// every `needle`, and no panic.
fn assert_bad_input(out: &Outcome, needles: &[&str]) {
    assert_eq!(out.code, Some(2), "{}", out.describe());
    assert!(!out.stderr.contains("panicked"), "{}", out.describe());
    let lines = out.stderr_lines();
    assert_eq!(
        lines.len(),
        1,
        "want one line on stderr, got:\n{}",
        out.stderr
    );
    for n in needles {
        assert!(
            lines[0].contains(n),
            "stderr does not name {n:?}: {}",
            lines[0]
        );
    }
}

#[test]
fn missing_file_is_bad_input_naming_the_file() {
    let out = inspect(&["robots/no_such_robot.urdf", "--json"]);
    assert_bad_input(&out, &["no_such_robot.urdf"]);
}

#[test]
fn malformed_xml_is_bad_input_naming_the_file() {
    let dir = scratch("inspect-malformed");
    let path = dir.join("broken_robot.urdf");
    std::fs::write(
        &path,
        "<?xml version=\"1.0\"?>\n<robot name=\"broken\">\n  <link name=\"a\">\n</robot>\n",
    )
    .expect("write");
    let out = inspect(&[path.to_str().expect("utf-8"), "--json"]);
    assert_bad_input(&out, &["broken_robot.urdf"]);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn q_of_wrong_length_is_bad_input_naming_file_and_dimension() {
    let out = inspect(&["robots/planar2.urdf", "--q", "0.1,0.2,0.3"]);
    assert_bad_input(&out, &["planar2.urdf", "q"]);
    let line = out.stderr_lines()[0].to_owned();
    assert!(
        line.contains('2') && line.contains('3'),
        "names neither the expected 2 nor the given 3 entries: {line}"
    );
}

#[test]
fn q_with_nan_is_bad_input_naming_the_argument() {
    let out = inspect(&["robots/planar2.urdf", "--q", "0.1,NaN"]);
    // The value is rejected while parsing the arguments (before the file is read): the
    // message must name the option and the fault.
    assert_bad_input(&out, &["--q"]);
    let line = out.stderr_lines()[0].to_lowercase();
    assert!(
        line.contains("nan") || line.contains("finite"),
        "does not say what is wrong: {line}"
    );
}

#[test]
fn unknown_lock_joint_is_bad_input_naming_file_and_joint() {
    let out = inspect(&["robots/arm7.urdf", "--lock", "no_such_joint=0.1"]);
    assert_bad_input(&out, &["arm7.urdf", "no_such_joint"]);
}
