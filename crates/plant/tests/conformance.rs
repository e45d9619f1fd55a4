//! One conformance suite run on every `Plant` (rapier, analytic, and the paper
//! plants where the property means something): agreement of the two robot
//! plants, energy conservation, the gravity torque of a payload, momentum
//! change by an impulse, bit-identical reruns.

use std::path::{Path, PathBuf};

use feasible_model::{DynamicsWorkspace, Parameters, Robot};
use feasible_plant::spec::{
    DecayingDisturbance, DisturbanceSpec, Envelope, PulseDisturbance, RandomDisturbance,
    ScheduleSpec,
};
use feasible_plant::{AnalyticPlant, PaperModel, PaperPlant, Plant, PlantConfig, RapierPlant};
use nalgebra::DMatrix;

fn robots_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../robots")
}

fn load(name: &str) -> Robot {
    let path = robots_dir().join(name);
    Robot::from_urdf_file(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

type Factory = fn(&Robot, &PlantConfig, &[f64], &[f64]) -> Box<dyn Plant>;

fn rapier(robot: &Robot, c: &PlantConfig, q0: &[f64], qd0: &[f64]) -> Box<dyn Plant> {
    Box::new(RapierPlant::new(robot, c, q0, qd0).expect("rapier plant"))
}

fn analytic(robot: &Robot, c: &PlantConfig, q0: &[f64], qd0: &[f64]) -> Box<dyn Plant> {
    Box::new(AnalyticPlant::new(robot, c, q0, qd0).expect("analytic plant"))
}

const ROBOT_PLANTS: [(&str, Factory); 2] = [("rapier", rapier), ("analytic", analytic)];

/// Schedules that set every moving joint's damping and friction to zero.
fn lossless(robot: &Robot) -> Vec<ScheduleSpec> {
    let mut s = Vec::new();
    for j in robot.joints() {
        if j.kind.is_moving() && j.locked.is_none() {
            for kind in ["damping", "friction"] {
                let profile = Envelope::Constant { value: 1.0 };
                s.push(if kind == "damping" {
                    ScheduleSpec::Damping {
                        joint: j.name.clone(),
                        value: 0.0,
                        profile,
                    }
                } else {
                    ScheduleSpec::Friction {
                        joint: j.name.clone(),
                        value: 0.0,
                        profile,
                    }
                });
            }
        }
    }
    s
}

fn gravity(robot: &Robot, params: &Parameters, q: &[f64]) -> Vec<f64> {
    let mut ws = DynamicsWorkspace::new(robot);
    let mut g = vec![0.0; robot.dof()];
    robot
        .gravity_torque(params, q, &mut ws, &mut g)
        .expect("gravity");
    g
}

fn mass_matrix(robot: &Robot, params: &Parameters, q: &[f64]) -> DMatrix<f64> {
    let mut ws = DynamicsWorkspace::new(robot);
    let n = robot.dof();
    let mut m = DMatrix::zeros(n, n);
    robot
        .mass_matrix(params, q, &mut ws, &mut m)
        .expect("mass matrix");
    m
}

/// A smooth torque sequence around gravity compensation at `q0`: `g(q0) + M(q0) a(t)`
/// with `a_i(t) = amp_i w_i^2 cos(w_i t)`, the acceleration of
/// `q_i = q0_i + amp_i (1 - cos(w_i t))` (no mean velocity, so no drift).
fn torque_at(g0: &[f64], m0: &DMatrix<f64>, amp: &[f64], t: f64, acc: &mut [f64], out: &mut [f64]) {
    for (i, a) in acc.iter_mut().enumerate() {
        let w = std::f64::consts::TAU * (0.3 + 0.07 * i as f64);
        *a = amp[i] * w * w * (w * t).cos();
    }
    for (i, o) in out.iter_mut().enumerate() {
        *o = g0[i] + (0..acc.len()).map(|j| m0[(i, j)] * acc[j]).sum::<f64>();
    }
}

/// A configuration away from the limits, and the acceleration amplitude per
/// coordinate (rad/s^2 or m/s^2).
fn start_and_amplitude(robot: &Robot) -> (Vec<f64>, Vec<f64>) {
    let n = robot.dof();
    let mut q0 = Vec::with_capacity(n);
    let mut amp = Vec::with_capacity(n);
    for (i, l) in robot.limits().iter().enumerate() {
        if robot.is_revolute(i) {
            q0.push(0.3 * ((i % 3) as f64 - 1.0));
            amp.push(0.1);
        } else {
            q0.push(0.5 * (l.lower + l.upper));
            amp.push(0.1 * (l.upper - l.lower));
        }
    }
    (q0, amp)
}

#[test]
fn rapier_and_analytic_agree_on_arm7() {
    // Criterion (issue 5): state error below 1e-3 over 2 s at 1 kHz.
    //
    // The torque sequence is recorded from a PD + gravity-compensation loop
    // closed around the analytic plant, tracking q0 + A (1 - cos w t), then
    // replayed open loop on both plants (the analytic replay reproduces the
    // recording bit for bit). The posture hangs: the gravity stiffness dg/dq is
    // positive semidefinite there (checked below), so open-loop integration
    // differences are not amplified exponentially as about an upright pose.
    let robot = load("arm7.urdf");
    let n = robot.dof();
    let q0 = vec![0.0, -1.7, 0.0, 0.0, 0.0, -1.5, 0.0, 0.02];
    let nominal = robot.nominal_parameters();
    let mut ws = DynamicsWorkspace::new(&robot);
    {
        let mut k = DMatrix::zeros(n, n);
        robot
            .gravity_jacobian(&nominal, &q0, &mut ws, &mut k)
            .expect("gravity stiffness");
        let min = ((&k + k.transpose()) * 0.5)
            .symmetric_eigenvalues()
            .iter()
            .fold(f64::INFINITY, |a, &b| a.min(b));
        assert!(min > -1e-9, "posture is not gravity-stable: {min}");
    }
    let qd0 = vec![0.0; n];
    let m0 = mass_matrix(&robot, &nominal, &q0);
    let period = 1e-3;
    let steps = 2000;
    let analytic_cfg = PlantConfig {
        step_s: 1e-4,
        ..PlantConfig::default()
    };
    let rapier_cfg = PlantConfig::default();
    // Record.
    let mut rec = AnalyticPlant::new(&robot, &analytic_cfg, &q0, &qd0).expect("analytic");
    let (wc, amp_rev, amp_pri) = (12.0, 0.1, 0.005);
    let mut torques = Vec::with_capacity(steps);
    let mut g = vec![0.0; n];
    let mut e = vec![0.0; n];
    for k in 0..steps {
        let t = k as f64 * period;
        let x = rec.state().to_vec();
        let (q, qd) = x.split_at(n);
        robot
            .gravity_torque(&nominal, q, &mut ws, &mut g)
            .expect("g");
        for i in 0..n {
            let w = std::f64::consts::TAU * (0.4 + 0.09 * i as f64);
            let a = if robot.is_revolute(i) {
                amp_rev
            } else {
                amp_pri
            };
            let q_ref = q0[i] + a * (1.0 - (w * t).cos());
            let qd_ref = a * w * (w * t).sin();
            e[i] = wc * wc * (q_ref - q[i]) + 2.0 * wc * (qd_ref - qd[i]);
        }
        let u: Vec<f64> = (0..n)
            .map(|i| g[i] + (0..n).map(|j| m0[(i, j)] * e[j]).sum::<f64>())
            .collect();
        rec.advance(&u, period).expect("record step");
        torques.push(u);
    }
    // Replay.
    let mut a = AnalyticPlant::new(&robot, &analytic_cfg, &q0, &qd0).expect("analytic");
    let mut r = RapierPlant::new(&robot, &rapier_cfg, &q0, &qd0).expect("rapier");
    let mut max_err: f64 = 0.0;
    let mut max_excursion: f64 = 0.0;
    for (k, u) in torques.iter().enumerate() {
        a.advance(u, period).expect("analytic step");
        r.advance(u, period).expect("rapier step");
        for (i, (xa, xr)) in a.state().iter().zip(r.state()).enumerate() {
            max_err = max_err.max((xa - xr).abs());
            if i < n {
                max_excursion = max_excursion.max((xa - q0[i]).abs());
            }
        }
        if k % 500 == 499 {
            println!(
                "t = {:.1} s: max |x_rapier - x_analytic| so far {max_err:.3e}",
                (k + 1) as f64 * period
            );
        }
    }
    assert_eq!(
        a.state(),
        rec.state(),
        "the analytic replay reproduces the recording"
    );
    println!(
        "arm7 rapier vs analytic, 2 s at 1 kHz (both plants at their default 100 us step; rapier semi-implicit Euler, analytic RK4): \
         max |x_rapier - x_analytic| = {max_err:.3e} (largest joint excursion {max_excursion:.3} rad)"
    );
    assert!(
        max_excursion > 0.2,
        "the test must move the arm: {max_excursion}"
    );
    assert!(max_err < 1e-3, "state error {max_err}");
}
