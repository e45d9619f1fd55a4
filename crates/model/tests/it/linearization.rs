//! The linearized, discretized model against the nonlinear discrete map, and
//! the map's energy conservation.

use crate::common::{Rng, load};
use feasible_model::{DiscreteMap, DynamicsWorkspace, Robot};
use nalgebra::DMatrix;

/// Jacobians of the RK4 map at (0, 0) by central differences.
fn fd_jacobians(map: &mut DiscreteMap, eps: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let nx = map.state_dim();
    let nu = map.input_dim();
    let mut a = DMatrix::zeros(nx, nx);
    let mut b = DMatrix::zeros(nx, nu);
    let (mut xp, mut xm) = (vec![0.0; nx], vec![0.0; nx]);
    let u0 = vec![0.0; nu];
    let x0 = vec![0.0; nx];
    for j in 0..nx {
        let mut x = x0.clone();
        x[j] = eps;
        map.step(&x, &u0, &mut xp).expect("step");
        x[j] = -eps;
        map.step(&x, &u0, &mut xm).expect("step");
        for i in 0..nx {
            a[(i, j)] = (xp[i] - xm[i]) / (2.0 * eps);
        }
    }
    for j in 0..nu {
        let mut u = u0.clone();
        u[j] = eps;
        map.step(&x0, &u, &mut xp).expect("step");
        u[j] = -eps;
        map.step(&x0, &u, &mut xm).expect("step");
        for i in 0..nx {
            b[(i, j)] = (xp[i] - xm[i]) / (2.0 * eps);
        }
    }
    (a, b)
}

#[test]
fn zoh_linearization_equals_finite_differences_of_the_nonlinear_map() {
    // At the equilibrium, the Jacobian of the exact flow over dt is exp(A_c dt)
    // (and its input integral); RK4 with small substeps approximates the flow to
    // O(h^4), central differences to O(eps^2).
    let mut rng = Rng(3);
    for file in [
        "../../robots/planar2.urdf",
        "../../robots/arm3.urdf",
        "../../robots/arm7.urdf",
        "tests/urdf/mobile_like.urdf",
    ] {
        let robot = load(file);
        let mut params = robot.nominal_parameters();
        let link = robot.links().last().map(|l| l.name.clone()).expect("links");
        params
            .set_payload(
                &robot,
                &link,
                0.5,
                [0.0, 0.0, 0.05],
                [[1e-3, 0.0, 0.0], [0.0, 1e-3, 0.0], [0.0, 0.0, 1e-3]],
            )
            .expect("payload");
        // Joints with zero URDF damping get some, so D enters A_c.
        for name in robot.joint_names().to_vec() {
            params.set_damping(&robot, &name, 0.3).expect("damping");
        }
        let q_target = rng.config(&robot);
        let dt = 0.01;
        let lin = robot.linearize(&params, &q_target, dt).expect("linearize");
        let substeps = DiscreteMap::recommended_substeps(&robot, &params, &q_target, dt)
            .expect("substeps")
            .max(20);
        let mut map = DiscreteMap::new(&robot, &params, &q_target, dt, substeps).expect("map");
        let (a_fd, b_fd) = fd_jacobians(&mut map, 1e-6);
        let ea = (&lin.a - &a_fd).amax() / lin.a.amax();
        let eb = (&lin.b - &b_fd).amax() / lin.b.amax();
        println!("{file}: |A - A_fd| / |A| = {ea:.2e}, |B - B_fd| / |B| = {eb:.2e}");
        assert!(ea < 1e-6, "{file}: A relative error {ea:.2e}");
        assert!(eb < 1e-6, "{file}: B relative error {eb:.2e}");
        // The origin is an equilibrium of the map.
        let mut x = vec![0.0; map.state_dim()];
        map.step(
            &vec![0.0; map.state_dim()],
            &vec![0.0; map.input_dim()],
            &mut x,
        )
        .expect("step");
        assert!(
            x.iter().all(|v| v.abs() < 1e-12),
            "{file}: origin drifts {x:?}"
        );
        // tau_gravity is g(q*).
        let mut g = vec![0.0; robot.dof()];
        robot
            .gravity_torque(
                &params,
                &q_target,
                &mut DynamicsWorkspace::new(&robot),
                &mut g,
            )
            .expect("g");
        assert_eq!(g, lin.tau_gravity);
    }
}

#[test]
fn continuous_model_structure() {
    // A_c = [[0, I], [-M^-1 K, -M^-1 D]], B_c = [[0], [M^-1]].
    let robot = load("../../robots/arm3.urdf");
    let params = robot.nominal_parameters();
    let q = [0.2, 0.4, -0.9];
    let lin = robot.linearize(&params, &q, 0.02).expect("linearize");
    let n = 3;
    let minv = lin.mass_matrix.clone().try_inverse().expect("invertible");
    let top = lin.ac.view((0, n), (n, n)).into_owned();
    assert!((top - DMatrix::identity(n, n)).amax() < 1e-15);
    assert!(lin.ac.view((0, 0), (n, n)).amax() == 0.0);
    let lower_k = lin.ac.view((n, 0), (n, n)).into_owned();
    assert!((lower_k + &minv * &lin.gravity_jacobian).amax() < 1e-10);
    let lower_d = lin.ac.view((n, n), (n, n)).into_owned();
    assert!((lower_d + &minv * &lin.damping).amax() < 1e-10);
    assert!((lin.bc.view((n, 0), (n, n)).into_owned() - &minv).amax() < 1e-10);
    // Damping from the URDF: 0.2, 0.2, 0.1 on the diagonal.
    assert!((lin.damping[(0, 0)] - 0.2).abs() < 1e-15 && (lin.damping[(2, 2)] - 0.1).abs() < 1e-15);
}

fn energy(
    robot: &Robot,
    params: &feasible_model::Parameters,
    q: &[f64],
    qd: &[f64],
    ws: &mut DynamicsWorkspace,
) -> (f64, f64) {
    let t = robot.kinetic_energy(params, q, qd, ws).expect("T");
    let v = robot.potential_energy(params, q, ws).expect("V");
    (t, v)
}

#[test]
fn rk4_map_conserves_energy_of_the_unforced_undamped_robot() {
    // Without damping, friction or input, T + V is constant along solutions; the
    // RK4 map (dt = 10 ms, 4 substeps) must keep it to 1e-6 relative to the
    // kinetic energy scale over 1 s.
    let mut rng = Rng(5);
    for file in [
        "../../robots/planar2.urdf",
        "../../robots/arm3.urdf",
        "../../robots/arm7.urdf",
        "tests/urdf/ur_like.urdf",
    ] {
        let robot = load(file);
        let n = robot.dof();
        let mut params = robot.nominal_parameters();
        params.clear_damping_and_friction();
        let q_target = rng.config(&robot);
        let mut map = DiscreteMap::new(&robot, &params, &q_target, 0.01, 4).expect("map");
        // tau = u + g(q*) = 0: the robot moves under gravity alone.
        let u: Vec<f64> = map.tau_gravity().iter().map(|g| -g).collect();
        let mut x = vec![0.0; 2 * n];
        // Velocities up to half the joint speed limits.
        for (i, l) in robot.limits().iter().enumerate() {
            x[n + i] = rng.symmetric(0.5 * l.velocity.min(3.0));
        }
        let mut ws = DynamicsWorkspace::new(&robot);
        let q_of =
            |x: &[f64]| -> Vec<f64> { x[..n].iter().zip(&q_target).map(|(a, b)| a + b).collect() };
        let (t0, v0) = energy(&robot, &params, &q_of(&x), &x[n..], &mut ws);
        let e0 = t0 + v0;
        let mut t_max = t0;
        let mut drift: f64 = 0.0;
        let mut next = vec![0.0; 2 * n];
        for _ in 0..100 {
            map.step(&x, &u, &mut next).expect("step");
            x.copy_from_slice(&next);
            let (t, v) = energy(&robot, &params, &q_of(&x), &x[n..], &mut ws);
            t_max = t_max.max(t);
            drift = drift.max((t + v - e0).abs());
        }
        let rel = drift / t_max;
        println!(
            "{file}: energy drift over 1 s {drift:.3e} J, relative {rel:.3e} (T_max {t_max:.3} J)"
        );
        assert!(rel < 1e-6, "{file}: relative energy drift {rel:.2e}");
    }
}
