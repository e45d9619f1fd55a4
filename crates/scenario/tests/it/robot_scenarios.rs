//! Robot scenarios: every file under `scenarios/` validates, joint limits come
//! from the URDF (narrowed by the scenario) and convert to controller
//! coordinates, and parameter schedules are checked against their ball.

use std::path::{Path, PathBuf};

use feasible_scenario::{
    Constraints, ModelSpec, PlantKind, Scenario, ScenarioError, load, load_str,
};

fn scenarios_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios")
}

fn load_ok(path: &Path) -> Scenario {
    match load(path) {
        Ok(s) => s,
        Err(e) => panic!("{e}"),
    }
}

fn toml_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in rd.filter_map(|e| e.ok()) {
        let p = entry.path();
        if p.is_dir() {
            toml_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "toml") {
            out.push(p);
        }
    }
}

#[test]
fn every_file_in_scenarios_validates() {
    let mut files = Vec::new();
    toml_files(&scenarios_dir(), &mut files);
    files.sort();
    assert!(files.len() >= 8, "found only {files:?}");
    let failures: Vec<String> = feasible_scenario::check(&files)
        .into_iter()
        .filter_map(|(_, r)| r.err().map(|e| e.to_string()))
        .collect();
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

#[test]
// planar2.urdf writes the rounded 3.14159265; the test compares against that text.
#[allow(clippy::approx_constant)]
fn planar2_limits_come_from_the_urdf_and_convert_to_controller_coordinates() {
    let s = load_ok(&scenarios_dir().join("planar2-reach.toml"));
    let ModelSpec::Urdf(u) = &s.model else {
        panic!("urdf model expected");
    };
    assert_eq!(u.robot.joint_names(), ["shoulder", "elbow"]);
    assert_eq!(u.robot.name(), "planar2");
    assert_eq!((s.model.state_dim(), s.model.input_dim()), (4, 2));
    let Constraints::Joint(limits) = &s.controller.constraints else {
        panic!("joint limits expected");
    };
    // robots/planar2.urdf: positions [-3.14159265, 3.14159265], [-2.8, 2.8];
    // efforts 50, 25 N m; velocities 3, 4 rad/s narrowed by the scenario to 2, 2.5.
    assert_eq!(limits.q_min.as_slice(), &[-3.14159265, -2.8]);
    assert_eq!(limits.q_max.as_slice(), &[3.14159265, 2.8]);
    assert_eq!(limits.tau_max.as_slice(), &[50.0, 25.0]);
    assert_eq!(limits.qd_max.as_slice(), &[2.0, 2.5]);

    // Gravity at q* = (0.6, -0.8) from the textbook closed form (Spong et al. 7.4.1,
    // axes -y so positive q lifts): g2 = m2 lc2 g cos(q1 + q2),
    // g1 = (m1 lc1 + m2 l1) g cos(q1) + g2, with m1 = 2, m2 = 1.2, l1 = 0.5,
    // lc1 = 0.25, lc2 = 0.2, g = 9.81.
    let (q1, q2) = (0.6_f64, -0.8_f64);
    let g2 = 1.2 * 0.2 * 9.81 * (q1 + q2).cos();
    let g1 = (2.0 * 0.25 + 1.2 * 0.5) * 9.81 * q1.cos() + g2;
    let b = limits.to_box(&u.target_q, &[g1, g2]);
    let Some(b) = b else {
        panic!("to_box rejected matching lengths");
    };
    // x = (q - q*, qd), u = tau - g(q*).
    let close = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-12);
    assert!(close(
        b.x_min.as_slice(),
        &[-3.14159265 - 0.6, -2.8 + 0.8, -2.0, -2.5]
    ));
    assert!(close(
        b.x_max.as_slice(),
        &[3.14159265 - 0.6, 2.8 + 0.8, 2.0, 2.5]
    ));
    assert!(close(b.u_min.as_slice(), &[-50.0 - g1, -25.0 - g2]));
    assert!(close(b.u_max.as_slice(), &[50.0 - g1, 25.0 - g2]));
    assert!(limits.to_box(&u.target_q, &[g1]).is_none());
    // The initial state in controller coordinates: (q0 - q*, qd0) with q0 = (0.3, -0.45).
    assert!(close(
        s.model.initial_state().as_slice(),
        &[0.3 - 0.6, -0.45 + 0.8, 0.0, 0.0]
    ));
    assert_eq!((s.plant.kind, s.plant.substeps), (PlantKind::Rapier, 20));
}

#[test]
fn arm7_locks_the_gripper_and_targets_the_elbow() {
    let s = load_ok(&scenarios_dir().join("arm7-reach-push.toml"));
    let ModelSpec::Urdf(u) = &s.model else {
        panic!("urdf model expected");
    };
    // Locking finger_left (finger_right mimics it) leaves the 7 arm joints.
    let names: Vec<String> = (1..=7).map(|i| format!("joint{i}")).collect();
    assert_eq!(u.robot.joint_names(), names.as_slice());
    assert_eq!(u.lock, vec![("finger_left".to_owned(), 0.02)]);
    assert_eq!((s.model.state_dim(), s.model.input_dim()), (14, 7));
    assert_eq!(s.controller.q.nrows(), 14);
    assert_eq!(s.controller.r, nalgebra::DMatrix::identity(7, 7) * 0.01);
    assert_eq!(s.plant.disturbance.len(), 1);
    assert_eq!(s.steps, 400);
}

const SCHEDULED: &str = r#"
name = "arm7-payload"
description = "payload pick-up"
duration_s = 2.0

[model]
kind = "urdf"
urdf = "../robots/arm7.urdf"
lock = { finger_left = 0.02 }
target_q = [0.0, 0.5, 0.0, -1.2, 0.0, 0.9, 0.0]
initial_q = [0.0, 0.5, 0.0, -1.2, 0.0, 0.9, 0.0]

[controller]
algorithm = "suboptimal-dual"
dt = 0.01
horizon = 10
mu = 0.1
Q = 1.0
R = 0.01

[plant]
kind = "analytic"
theta_m = THETA

[[plant.schedule]]
kind = "payload"
link = "hand"
mass_kg = 1.5
com_m = [0.0, 0.0, 0.05]
profile = { kind = "step", at_s = 1.0 }

[expect]
"#;

#[test]
fn schedules_are_checked_against_their_ball() {
    let path = scenarios_dir().join("inline-payload.toml");
    // The payload's standard parameters (m, m c, I_o) by the parallel-axis theorem:
    // m = 1.5, m c = (0, 0, 0.075), I_o = diag(1.5 * 0.05^2, 1.5 * 0.05^2, 0);
    // ||theta|| = sqrt(1.5^2 + 0.075^2 + 2 * 0.00375^2) = 1.5018832...
    let expected = (1.5f64.powi(2) + 0.075f64.powi(2) + 2.0 * 0.00375f64.powi(2)).sqrt();
    match load_str(&SCHEDULED.replace("THETA", "2.0"), &path) {
        Ok(s) => {
            assert!((s.plant.peak_parameter_deviation - expected).abs() < 1e-12);
            assert_eq!(s.plant.theta_m, Some(2.0));
            assert_eq!(s.plant.schedule.len(), 1);
        }
        Err(e) => panic!("{e}"),
    }
    match load_str(&SCHEDULED.replace("THETA", "1.0"), &path) {
        Err(e @ ScenarioError::Perturbation { .. }) => {
            let msg = e.to_string();
            assert_eq!(e.field(), Some("plant.theta_m"), "{msg}");
            // Points at `theta_m = 1.0` (line 23 of the text, column 1).
            assert_eq!(
                e.location().map(|l| (l.line, l.column)),
                Some((23, 1)),
                "{msg}"
            );
        }
        other => panic!("expected a Perturbation error, got {other:?}"),
    }
}
