//! MPC for tracking on a robot: large motions through waypoints on the nominal rigid-body
//! dynamics (RK4 at 1 ms, torque held over each 10 ms period), the suboptimal scheme's
//! modes and certificates, and the double integrator's closed-form pieces.
#![allow(clippy::unwrap_used, missing_docs)]

use feasible_model::{DynamicsWorkspace, Robot};
use feasible_mpc::Controller;
use feasible_mpc::tracking::{
    JointBox, RobotTracking, RobotTrackingOptions, TrackingMpc, TrackingOptions, TrackingSpec,
    double_integrator,
};
use feasible_vocab::StepMode;
use nalgebra::DMatrix;

fn arm7() -> Robot {
    let r = Robot::from_urdf_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../robots/arm7.urdf"
    ))
    .unwrap();
    r.lock(&[("finger_left", 0.02)]).unwrap()
}

/// RK4 of the nominal dynamics over `dt` in `sub` steps with the torque held.
fn rk4(robot: &Robot, ws: &mut DynamicsWorkspace, x: &mut [f64], tau: &[f64], dt: f64, sub: usize) {
    let m = robot.dof();
    let p = robot.nominal_parameters();
    let h = dt / sub as f64;
    let mut f = |x: &[f64], out: &mut [f64]| {
        let (q, qd) = x.split_at(m);
        let mut qdd = vec![0.0; m];
        robot
            .forward_dynamics(&p, q, qd, tau, ws, &mut qdd)
            .unwrap();
        out[..m].copy_from_slice(qd);
        out[m..].copy_from_slice(&qdd);
    };
    let n = 2 * m;
    for _ in 0..sub {
        let (mut k1, mut k2, mut k3, mut k4) =
            (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        f(x, &mut k1);
        let x2: Vec<f64> = (0..n).map(|i| x[i] + 0.5 * h * k1[i]).collect();
        f(&x2, &mut k2);
        let x3: Vec<f64> = (0..n).map(|i| x[i] + 0.5 * h * k2[i]).collect();
        f(&x3, &mut k3);
        let x4: Vec<f64> = (0..n).map(|i| x[i] + h * k3[i]).collect();
        f(&x4, &mut k4);
        for i in 0..n {
            x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
}

/// Moves of 1.0-1.5 rad on every joint at once, 3 s apart (the acceptance motion on
/// the nominal model: the rapier plant is the runner's test).
#[test]
fn arm7_three_large_waypoints_on_the_nominal_dynamics() {
    let robot = arm7();
    let m = robot.dof();
    let params = robot.nominal_parameters();
    let mut qw = DMatrix::zeros(2 * m, 2 * m);
    for i in 0..m {
        qw[(i, i)] = 100.0;
        qw[(m + i, m + i)] = 1.0;
    }
    let r = DMatrix::identity(m, m) * 0.01;
    let wps = [
        vec![0.0, 0.5, 0.0, -1.2, 0.0, 0.9, 0.0],
        vec![1.2, -0.7, 1.2, -1.9, 1.2, 1.9, 1.2],
        vec![-0.3, 0.5, -0.3, -0.7, -0.3, 0.7, -0.3],
    ];
    let mut ctrl = RobotTracking::new(
        &robot,
        &params,
        0.01,
        20,
        &JointBox::of(&robot),
        &qw,
        &r,
        &wps[0],
        &wps,
        RobotTrackingOptions::default(),
    )
    .unwrap();
    let d = ctrl.inner().design().clone();
    eprintln!(
        "a_max {:?} alpha {} binding {}",
        ctrl.inner().spec().a_max,
        d.alpha,
        d.binding
    );
    let mut x = vec![0.0; 2 * m];
    x[..m].copy_from_slice(&wps[0]);
    let mut ws = DynamicsWorkspace::new(&robot);
    let mut counts = std::collections::BTreeMap::new();
    let lower = robot.position_lower();
    let upper = robot.position_upper();
    let vel = robot.velocity_limits();
    let mut worst_v = 0.0f64;
    let mut reached = [None; 3];
    for k in 0..900 {
        let t = k as f64 * 0.01;
        let w = (k / 300).min(2);
        if k % 300 == 0 {
            ctrl.set_target(&wps[w]).unwrap();
        }
        let rep = ctrl.step(&x).unwrap();
        *counts.entry(rep.mode.as_str()).or_insert(0) += 1;

        let tau = rep.control.clone();
        rk4(&robot, &mut ws, &mut x, &tau, 0.01, 10);
        for i in 0..m {
            worst_v = worst_v
                .max(x[i] - upper[i])
                .max(lower[i] - x[i])
                .max(x[m + i].abs() - vel[i]);
        }
        let err = (0..m).map(|i| (x[i] - wps[w][i]).abs()).fold(0.0, f64::max);
        let verr = (0..m).map(|i| x[m + i].abs()).fold(0.0, f64::max);
        if reached[w].is_none() && err <= 0.01 && verr <= 0.01 {
            reached[w] = Some(t + 0.01 - w as f64 * 3.0);
        }
    }
    eprintln!("counts {counts:?} worst violation {worst_v} reached {reached:?}");
    assert_eq!(counts.get("failed"), None);
    assert!(worst_v <= 1e-3);
    assert!(reached.iter().all(|r| r.is_some_and(|t| t <= 3.0)));
}

fn di_spec(dof: usize, x_lim: f64, v_lim: f64, a_lim: f64) -> TrackingSpec {
    let n = 2 * dof;
    let mut q = DMatrix::zeros(n, n);
    for i in 0..dof {
        q[(i, i)] = 100.0;
        q[(dof + i, dof + i)] = 1.0;
    }
    TrackingSpec {
        dof,
        dt: 0.01,
        horizon: 20,
        q,
        r: DMatrix::identity(dof, dof) * 1e-3,
        x_min: [vec![-x_lim; dof], vec![-v_lim; dof]].concat(),
        x_max: [vec![x_lim; dof], vec![v_lim; dof]].concat(),
        a_max: vec![a_lim; dof],
        a_local: vec![0.5 * a_lim; dof],
    }
}

#[test]
fn double_integrator_is_the_exact_zoh_of_qdd_equals_v() {
    // q+ = q + dt qd + dt^2/2 v, qd+ = qd + dt v (constant acceleration over dt).
    let (a, b) = double_integrator(2, 0.1);
    assert_eq!(a[(0, 2)], 0.1);
    assert_eq!(a[(1, 3)], 0.1);
    assert_eq!(a[(0, 0)], 1.0);
    assert!((b[(0, 0)] - 0.005).abs() < 1e-15);
    assert_eq!(b[(2, 0)], 0.1);
    assert_eq!(b[(0, 1)], 0.0);
}

#[test]
fn terminal_level_is_the_largest_that_keeps_every_box() {
    // Independent check of the closed form alpha = min r^2 / c'P^-1 c: the ellipsoid's
    // support function in direction c is sqrt(alpha c'P^-1 c), which must be <= r for
    // every row and = r for the binding one.
    let spec = di_spec(2, 2.0, 1.5, 20.0);
    let opts = TrackingOptions::default();
    let c = TrackingMpc::new(spec.clone(), opts, &[0.0, 0.0]).unwrap();
    let d = c.design();
    let pinv = d.p.clone().try_inverse().unwrap();
    let mut tight = 0.0f64;
    for i in 0..2 {
        let sup_q = (d.alpha * pinv[(i, i)]).sqrt();
        let sup_v = (d.alpha * pinv[(2 + i, 2 + i)]).sqrt();
        let k = d.k.row(i).into_owned();
        let sup_a = (d.alpha * (&k * &pinv * k.transpose())[(0, 0)]).sqrt();
        assert!(sup_q <= 0.1 + 1e-12 && sup_v <= 1.5 + 1e-12 && sup_a <= 10.0 + 1e-12);
        tight = tight.max(sup_q / 0.1).max(sup_v / 1.5).max(sup_a / 10.0);
        // Admissible steady states keep the ellipsoid's own half-width from the limits.
        assert!((d.qs_max[i] - (2.0 - sup_q)).abs() < 1e-12);
    }
    assert!((tight - 1.0).abs() < 1e-9, "binding ratio {tight}");
}

/// The plant is the prediction model itself: after time 0 every step keeps its
/// certificate (the shifted plan meets the decrease by the LQR terminal cost, and a target
/// change only moves the offset term, which `phi_prev` is re-evaluated with); the state
/// converges to the target, and a target beyond the limits ends at the nearest admissible
/// steady state (the box's corner, `qs_max`).
#[test]
fn nominal_double_integrator_keeps_every_certificate_through_target_jumps() {
    let spec = di_spec(2, 2.0, 1.5, 20.0);
    let (a, b) = double_integrator(2, 0.01);
    let mut c = TrackingMpc::new(spec, TrackingOptions::default(), &[0.0, 0.0]).unwrap();
    let mut x = vec![0.0; 4];
    let targets = [[1.5, -1.0], [-1.0, 0.5], [5.0, -5.0]];
    let mut modes = std::collections::BTreeMap::new();
    for (w, tgt) in targets.iter().enumerate() {
        c.set_target_projected(tgt, tgt).unwrap();
        for k in 0..300 {
            let rep = c.step(&x).unwrap();
            *modes.entry(rep.mode.as_str()).or_insert(0) += 1;
            assert_ne!(rep.mode, StepMode::Failed);
            if w > 0 || k > 0 {
                assert!(rep.certificate, "waypoint {w} step {k}: {:?}", rep.mode);
            }
            let v = rep.control.clone();
            let xn: Vec<f64> = (0..4)
                .map(|i| {
                    (0..4).map(|j| a[(i, j)] * x[j]).sum::<f64>()
                        + (0..2).map(|j| b[(i, j)] * v[j]).sum::<f64>()
                })
                .collect();
            x = xn;
        }
        let goal = c.target().1.to_vec();
        let err = (0..2).map(|i| (x[i] - goal[i]).abs()).fold(0.0, f64::max);
        assert!(err < 1e-4, "waypoint {w}: error {err}");
    }
    let d = c.design();
    assert!((x[0] - d.qs_max[0]).abs() < 1e-4 && (x[1] - d.qs_min[1]).abs() < 1e-4);
    assert!(modes.get("local").copied().unwrap_or(0) > 0, "{modes:?}");
}

/// A target whose gravity torque exceeds what the shoulder can give: arm3 with its shoulder
/// limited to 8 N m (the URDF allows 80). With the elbow straight its gravity torque at `q2`
/// is `9.81 (2.2 * 0.175 + 1.3 * 0.5 + 0.6 * 0.69) sin(q2) = 14.21 sin(q2)` N m (upper arm,
/// forearm and tool: the URDF's masses and centres of mass; a hand computation), so
/// `q2 = 1.5` needs 14.2 N m: out of reach. The
/// target is accepted, moved back towards the current one to a steady state the shoulder can
/// hold (checked with the model's own gravity torque), and the arm goes there on the
/// nominal dynamics with no failed step and every torque inside its limit.
#[test]
fn a_target_beyond_the_torque_limits_goes_to_a_holdable_steady_state() {
    let robot = Robot::from_urdf_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../robots/arm3.urdf"
    ))
    .unwrap();
    let m = robot.dof();
    let params = robot.nominal_parameters();
    let mut limits = JointBox::of(&robot);
    limits.tau_max[1] = 8.0;
    let mut qw = DMatrix::zeros(2 * m, 2 * m);
    for i in 0..m {
        qw[(i, i)] = 100.0;
        qw[(m + i, m + i)] = 1.0;
    }
    let r = DMatrix::identity(m, m) * 0.01;
    let start = [0.0, 0.0, 0.0];
    let mut ctrl = RobotTracking::new(
        &robot,
        &params,
        0.01,
        20,
        &limits,
        &qw,
        &r,
        &start,
        &[],
        RobotTrackingOptions::default(),
    )
    .unwrap();
    let wanted = [0.0, 1.5, 0.0];
    ctrl.set_target(&wanted).unwrap();
    let goal = ctrl.inner().target().1.to_vec();
    assert!(goal[1] > 0.05 && goal[1] < 1.5, "projected {goal:?}");
    assert!(
        goal[0].abs() < 1e-12 && goal[2].abs() < 1e-12,
        "projected {goal:?}"
    );
    let mut ws = DynamicsWorkspace::new(&robot);
    let mut g = vec![0.0; m];
    robot
        .gravity_torque(&params, &goal, &mut ws, &mut g)
        .unwrap();
    assert!(g[1].abs() <= 0.9 * 8.0, "gravity {g:?} at {goal:?}");
    // The hand computation of the same torque (sign by the URDF's axis).
    assert!(
        (g[1].abs() - 14.21 * goal[1].sin()).abs() < 0.05,
        "gravity {g:?}"
    );
    // The elbow's: 9.81 (1.3 * 0.15 + 0.6 * 0.34) sin(q2) = 3.914 sin(q2).
    assert!(
        (g[2].abs() - 3.914 * goal[1].sin()).abs() < 0.05,
        "gravity {g:?}"
    );
    let mut x = vec![0.0; 2 * m];
    for _ in 0..600 {
        let rep = ctrl.step(&x).unwrap();
        assert_ne!(rep.mode, StepMode::Failed);
        let tau = rep.control.clone();
        assert!(tau[1].abs() <= 8.0 + 1e-9, "torque {tau:?}");
        rk4(&robot, &mut ws, &mut x, &tau, 0.01, 10);
    }
    // Reached in the reference's default sense (0.01 rad and rad/s): the shoulder has
    // ~1 N m left beyond gravity there, so the last approach is slow.
    for i in 0..m {
        assert!(
            (x[i] - goal[i]).abs() < 0.01 && x[m + i].abs() < 0.01,
            "x {x:?} goal {goal:?}"
        );
    }
}
