//! Agreement with Pinocchio (an independent, well-established rigid-body
//! library): M, g, dg/dq, C(q, qd) qd, RNEA, forward dynamics and link poses at fixed
//! pseudo-random configurations, from fixtures written by
//! tools/pinocchio/generate.py (see that script for the conventions matched).
//! Required: relative error <= 1e-8 (norm-wise per quantity).

use std::collections::HashMap;

use feasible_model::{DynamicsWorkspace, Robot};
use nalgebra::{DMatrix, Matrix3, Vector3};
use serde::Deserialize;

#[derive(Deserialize)]
struct Pose {
    translation: [f64; 3],
    rotation: [[f64; 3]; 3],
}

#[derive(Deserialize)]
struct Sample {
    q: Vec<f64>,
    qd: Vec<f64>,
    qdd: Vec<f64>,
    tau: Vec<f64>,
    mass_matrix: Vec<Vec<f64>>,
    gravity: Vec<f64>,
    gravity_jacobian: Vec<Vec<f64>>,
    coriolis: Vec<f64>,
    rnea: Vec<f64>,
    aba: Vec<f64>,
    link_poses: HashMap<String, Pose>,
}

#[derive(Deserialize)]
struct Fixture {
    urdf: String,
    joint_names: Vec<String>,
    lock: HashMap<String, f64>,
    samples: Vec<Sample>,
}

const TOL: f64 = 1e-8;

fn rel(got: &[f64], want: &[f64]) -> f64 {
    let diff = got
        .iter()
        .zip(want)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let scale = want.iter().map(|b| b.abs()).fold(0.0, f64::max);
    diff / scale.max(1e-12)
}

/// Checks one fixture; returns the largest relative error seen.
fn check(name: &str) -> f64 {
    let dir = env!("CARGO_MANIFEST_DIR");
    let text =
        std::fs::read_to_string(format!("{dir}/tests/fixtures/{name}.json")).expect("fixture");
    let fx: Fixture = serde_json::from_str(&text).expect("fixture json");
    let mut robot = Robot::from_urdf_file(format!("{dir}/../../{}", fx.urdf)).expect("urdf loads");
    if !fx.lock.is_empty() {
        // Lock the independent joints only (followers follow); Pinocchio locked both.
        let locks: Vec<(&str, f64)> = fx
            .lock
            .iter()
            .filter(|(j, _)| robot.dof_index(j).is_some())
            .map(|(j, v)| (j.as_str(), *v))
            .collect();
        robot = robot.lock(&locks).expect("lock");
    }
    let n = robot.dof();
    assert_eq!(n, fx.joint_names.len(), "{name}: dof");
    // perm[k] = our index of the fixture's k-th joint.
    let perm: Vec<usize> = fx
        .joint_names
        .iter()
        .map(|j| {
            robot
                .dof_index(j)
                .unwrap_or_else(|| panic!("{name}: joint {j}"))
        })
        .collect();
    let to_ours = |v: &[f64]| {
        let mut out = vec![0.0; n];
        for (k, &i) in perm.iter().enumerate() {
            out[i] = v[k];
        }
        out
    };
    let mut params = robot.nominal_parameters();
    // Pinocchio's rnea/aba carry no joint friction or damping.
    params.clear_damping_and_friction();
    let mut ws = DynamicsWorkspace::new(&robot);
    let mut worst: f64 = 0.0;
    let mut m = DMatrix::zeros(n, n);
    let mut v = vec![0.0; n];
    let mut poses = vec![nalgebra::Isometry3::identity(); robot.links().len()];
    for (s, sample) in fx.samples.iter().enumerate() {
        let q = to_ours(&sample.q);
        let qd = to_ours(&sample.qd);
        let qdd = to_ours(&sample.qdd);
        let tau = to_ours(&sample.tau);
        let mut record = |what: &str, got: &[f64], want: &[f64]| {
            let e = rel(got, want);
            assert!(
                e <= TOL,
                "{name} sample {s} {what}: relative error {e:.3e}\n got {got:?}\nwant {want:?}"
            );
            worst = worst.max(e);
        };
        robot.mass_matrix(&params, &q, &mut ws, &mut m).expect("M");
        let mut got = Vec::new();
        let mut want = Vec::new();
        for (a, &i) in perm.iter().enumerate() {
            for (b, &j) in perm.iter().enumerate() {
                got.push(m[(i, j)]);
                want.push(sample.mass_matrix[a][b]);
            }
        }
        record("mass matrix", &got, &want);
        robot
            .gravity_jacobian(&params, &q, &mut ws, &mut m)
            .expect("dg/dq");
        let (mut got, mut want) = (Vec::new(), Vec::new());
        for (a, &i) in perm.iter().enumerate() {
            for (b, &j) in perm.iter().enumerate() {
                got.push(m[(i, j)]);
                want.push(sample.gravity_jacobian[a][b]);
            }
        }
        record("gravity jacobian", &got, &want);
        robot
            .gravity_torque(&params, &q, &mut ws, &mut v)
            .expect("g");
        record("gravity", &v, &to_ours(&sample.gravity));
        robot
            .coriolis_torque(&params, &q, &qd, &mut ws, &mut v)
            .expect("C");
        record("coriolis", &v, &to_ours(&sample.coriolis));
        robot
            .rnea(&params, &q, &qd, &qdd, &mut ws, &mut v)
            .expect("rnea");
        record("rnea", &v, &to_ours(&sample.rnea));
        robot
            .forward_dynamics(&params, &q, &qd, &tau, &mut ws, &mut v)
            .expect("fd");
        record("forward dynamics", &v, &to_ours(&sample.aba));
        robot.world_from_links(&q, &mut ws, &mut poses).expect("fk");
        for (link, pose) in &sample.link_poses {
            let l = robot
                .link_index(link)
                .unwrap_or_else(|| panic!("{name}: link {link}"));
            let t = poses[l].translation.vector;
            let r = poses[l].rotation.to_rotation_matrix().into_inner();
            let want_r = Matrix3::from_fn(|i, j| pose.rotation[i][j]);
            let dt = (t - Vector3::from(pose.translation)).norm();
            let dr = (r - want_r).norm();
            assert!(
                dt < 1e-12 && dr < 1e-12,
                "{name} sample {s} link {link}: pose off by {dt:.2e} m, {dr:.2e}"
            );
        }
    }
    println!("{name}: max relative error vs pinocchio {worst:.3e}");
    worst
}

#[test]
fn panda_like_agrees_with_pinocchio() {
    check("panda_like");
}

#[test]
fn ur_like_agrees_with_pinocchio() {
    check("ur_like");
}

#[test]
fn mobile_like_agrees_with_pinocchio() {
    check("mobile_like");
}

#[test]
fn project_robots_agree_with_pinocchio() {
    for name in ["planar2", "arm3", "arm7", "arm7_locked"] {
        check(name);
    }
}
