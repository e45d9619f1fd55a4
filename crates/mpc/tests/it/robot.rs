//! The robot adapters: the nonlinear RK4 map of `feasible-model` as a prediction model,
//! and Algorithm 2 on its ZOH linearisation controlling the nonlinear map.
#![allow(clippy::unwrap_used, missing_docs)]

use feasible_model::{DiscreteMap, Robot};
use feasible_mpc::robot_model::{RobotModel, robot_linear_model};
use feasible_mpc::{
    BoxConstraints, Controller, MpcProblem, PredictionModel, QuadraticCost, SuboptimalMpc,
    SuboptimalOptions, design_terminal,
};
use feasible_vocab::{StepMode, TerminalKind};
use nalgebra::DMatrix;

fn planar2() -> Robot {
    Robot::from_urdf_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../robots/planar2.urdf"
    ))
    .unwrap()
}

#[test]
fn finite_difference_jacobians_match_the_zoh_linearisation() {
    // Independent computation: model's analytic linearisation + matrix-exponential ZOH.
    // RK4 (10 substeps of 2 ms) and central differences agree with it to ~1e-6.
    let robot = planar2();
    let params = robot.nominal_parameters();
    let q_target = [0.5, 0.3];
    let lin = robot.linearize(&params, &q_target, 0.02).unwrap();
    let model = RobotModel::new(DiscreteMap::new(&robot, &params, &q_target, 0.02, 10).unwrap());
    let (n, m) = (model.nx(), model.nu());
    let mut fx = vec![0.0; n * n];
    let mut fu = vec![0.0; n * m];
    model.jacobians(&vec![0.0; n], &vec![0.0; m], &mut fx, &mut fu);
    let a = DMatrix::from_column_slice(n, n, &fx);
    let b = DMatrix::from_column_slice(n, m, &fu);
    assert!(
        (&a - &lin.a).amax() < 1e-5 * (1.0 + lin.a.amax()),
        "A: {a} vs {}",
        lin.a
    );
    assert!(
        (&b - &lin.b).amax() < 1e-5 * (1.0 + lin.b.amax()),
        "B: {b} vs {}",
        lin.b
    );
    // f_h(0, 0) = 0: the origin is the equilibrium (u = tau - g(q*)).
    let mut x1 = vec![0.0; n];
    model.step(&vec![0.0; n], &vec![0.0; m], &mut x1);
    assert!(x1.iter().all(|v| v.abs() < 1e-12), "{x1:?}");
}

#[test]
fn dual_mode_on_linearisation_stabilises_the_nonlinear_arm() {
    let robot = planar2();
    let params = robot.nominal_parameters();
    let q_target = [0.5, 0.3];
    let dt = 0.02;
    let lin = robot.linearize(&params, &q_target, dt).unwrap();
    let model = robot_linear_model(&lin).unwrap();
    let plant = RobotModel::new(DiscreteMap::new(&robot, &params, &q_target, dt, 10).unwrap());
    let effort = robot.effort_limits();
    let vel = robot.velocity_limits();
    let bounds = BoxConstraints {
        u_min: (0..2).map(|i| -effort[i] - lin.tau_gravity[i]).collect(),
        u_max: (0..2).map(|i| effort[i] - lin.tau_gravity[i]).collect(),
        x_min: vec![-1.0, -1.0, -vel[0], -vel[1]],
        x_max: vec![1.0, 1.0, vel[0], vel[1]],
    };
    let q = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![100.0, 100.0, 1.0, 1.0]));
    let cost = QuadraticCost::new(q, DMatrix::identity(2, 2) * 0.01).unwrap();
    let design =
        design_terminal(&model, &cost, &bounds, &TerminalKind::Ellipsoid, None, None).unwrap();
    let problem = MpcProblem {
        model,
        cost,
        bounds: bounds.clone(),
        terminal: design.terminal,
        horizon: 10,
    };
    let mut ctrl = SuboptimalMpc::new_linear(
        problem,
        SuboptimalOptions {
            mu: 0.5,
            ..Default::default()
        },
    )
    .unwrap();
    let mut x = vec![0.3, -0.3, 0.0, 0.0];
    let mut next = vec![0.0; 4];
    let mut modes = std::collections::BTreeMap::new();
    for _ in 0..150 {
        let r = ctrl.step(&x).unwrap();
        assert!(r.mode != StepMode::Failed, "k={}", r.k);
        *modes.entry(r.mode.as_str()).or_insert(0) += 1;
        assert!(bounds.u_violation(&r.control) <= 1e-7);
        plant.step(&x, &r.control, &mut next);
        x.copy_from_slice(&next);
        assert!(bounds.x_violation(&x) <= 1e-7, "x = {x:?}");
    }
    eprintln!("modes: {modes:?}, final x = {x:?}");
    assert!(x.iter().all(|v| v.abs() < 1e-4), "x = {x:?}");
}
