//! Rough timings of the dynamics calls on the project robots (figures for the
//! record, not asserted anywhere): `cargo run --release -p feasible-model
//! --example dynamics_timing`.

use std::time::Instant;

use feasible_model::{DiscreteMap, DynamicsWorkspace, Robot};
use nalgebra::DMatrix;

fn time<F: FnMut()>(mut f: F, reps: u32) -> f64 {
    for _ in 0..reps / 10 {
        f();
    }
    let t = Instant::now();
    for _ in 0..reps {
        f();
    }
    t.elapsed().as_secs_f64() / f64::from(reps) * 1e6
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../../robots");
    for name in ["planar2", "arm3", "arm7"] {
        let robot = Robot::from_urdf_file(format!("{root}/{name}.urdf"))?;
        let n = robot.dof();
        let params = robot.nominal_parameters();
        let mut ws = DynamicsWorkspace::new(&robot);
        let q: Vec<f64> = (0..n).map(|i| 0.1 * i as f64).collect();
        let qd = vec![0.3; n];
        let mut out = vec![0.0; n];
        let mut m = DMatrix::zeros(n, n);
        let reps = 20_000;
        let rnea = time(
            || {
                robot
                    .rnea(&params, &q, &qd, &qd, &mut ws, &mut out)
                    .unwrap_or(())
            },
            reps,
        );
        let crba = time(
            || {
                robot
                    .mass_matrix(&params, &q, &mut ws, &mut m)
                    .unwrap_or(())
            },
            reps,
        );
        let fd = time(
            || {
                robot
                    .forward_dynamics(&params, &q, &qd, &qd, &mut ws, &mut out)
                    .unwrap_or(())
            },
            reps,
        );
        let lin = time(|| drop(robot.linearize(&params, &q, 0.01)), reps / 10);
        let mut map = DiscreteMap::new(&robot, &params, &q, 0.01, 4)?;
        let x = vec![0.01; 2 * n];
        let u = vec![0.0; n];
        let mut xn = vec![0.0; 2 * n];
        let step = time(|| map.step(&x, &u, &mut xn).unwrap_or(()), reps / 10);
        println!(
            "{name:8} dof {n}: rnea {rnea:.2} us, crba {crba:.2} us, forward dynamics {fd:.2} us, \
             linearize+ZOH {lin:.1} us, RK4 map step (4 substeps) {step:.1} us"
        );
    }
    Ok(())
}
