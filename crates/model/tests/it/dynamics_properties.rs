//! Algebraic facts of rigid-body dynamics, checked on every test robot:
//! M(q) symmetric positive definite (proptest), inverse/forward dynamics round
//! trip, dM/dt - 2C skew-symmetric with C from the Christoffel symbols of
//! finite-differenced M (which must also reproduce our C(q, qd) qd), and the
//! analytic dg/dq equal to finite differences of g and symmetric.

use crate::common::{ROBOTS, Rng, config_from_unit, load};
use feasible_model::{DynamicsWorkspace, Robot};
use nalgebra::{DMatrix, SymmetricEigen};
use proptest::prelude::*;

fn mass(robot: &Robot, q: &[f64], ws: &mut DynamicsWorkspace) -> DMatrix<f64> {
    let params = robot.nominal_parameters();
    let mut m = DMatrix::zeros(robot.dof(), robot.dof());
    robot.mass_matrix(&params, q, ws, &mut m).expect("M");
    m
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    /// Kinetic energy is a positive definite form: M = M' and eig(M) > 0.
    #[test]
    fn mass_matrix_is_symmetric_positive_definite(
        which in 0usize..ROBOTS.len(),
        u in proptest::collection::vec(0.0f64..1.0, 12),
    ) {
        let robot = load(ROBOTS[which]);
        let q = config_from_unit(&robot, &u[..robot.dof()]);
        let mut ws = DynamicsWorkspace::new(&robot);
        let m = mass(&robot, &q, &mut ws);
        let asym = (&m - m.transpose()).norm() / m.norm();
        prop_assert!(asym < 1e-14, "asymmetry {asym}");
        let eig = SymmetricEigen::new(m.clone()).eigenvalues;
        let min = eig.iter().copied().fold(f64::INFINITY, f64::min);
        prop_assert!(min > 0.0, "min eigenvalue {min}");
    }

    /// forward_dynamics(q, qd, rnea(q, qd, qdd) + f(qd)) = qdd.
    #[test]
    fn inverse_forward_round_trip(
        which in 0usize..ROBOTS.len(),
        seed in any::<u64>(),
    ) {
        let robot = load(ROBOTS[which]);
        let mut rng = Rng(seed);
        let n = robot.dof();
        let q = rng.config(&robot);
        let qd = rng.vec(n, 2.0);
        let qdd = rng.vec(n, 5.0);
        let mut params = robot.nominal_parameters();
        params.set_all_mass_scales(1.3).expect("scale");
        let mut ws = DynamicsWorkspace::new(&robot);
        let mut tau = vec![0.0; n];
        let mut fric = vec![0.0; n];
        robot.rnea(&params, &q, &qd, &qdd, &mut ws, &mut tau).expect("rnea");
        robot.friction_torque(&params, &qd, &mut fric).expect("friction");
        for (t, f) in tau.iter_mut().zip(&fric) {
            *t += f;
        }
        let mut back = vec![0.0; n];
        robot.forward_dynamics(&params, &q, &qd, &tau, &mut ws, &mut back).expect("fd");
        let scale = qdd.iter().map(|v| v.abs()).fold(1.0, f64::max);
        for i in 0..n {
            prop_assert!((back[i] - qdd[i]).abs() <= 1e-10 * scale, "qdd[{i}] {} vs {}", back[i], qdd[i]);
        }
    }
}

/// Central-difference dM/dq_i (step `h`).
fn dmass(robot: &Robot, q: &[f64], ws: &mut DynamicsWorkspace, h: f64) -> Vec<DMatrix<f64>> {
    (0..robot.dof())
        .map(|i| {
            let mut qp = q.to_vec();
            let mut qm = q.to_vec();
            qp[i] += h;
            qm[i] -= h;
            (mass(robot, &qp, ws) - mass(robot, &qm, ws)) / (2.0 * h)
        })
        .collect()
}

#[test]
fn mdot_minus_two_c_is_skew_symmetric() {
    // C_kj = sum_i Gamma_kij qd_i with Christoffel symbols
    // Gamma_kij = (dM_kj/dq_i + dM_ki/dq_j - dM_ij/dq_k) / 2 (Siciliano et al.,
    // Robotics, eq. 7.45), so Mdot - 2C is skew and C qd is our Coriolis term.
    let mut rng = Rng(7);
    for file in ROBOTS {
        let robot = load(file);
        let n = robot.dof();
        let params = robot.nominal_parameters();
        let mut ws = DynamicsWorkspace::new(&robot);
        for _ in 0..3 {
            let q = rng.config(&robot);
            let qd = rng.vec(n, 1.5);
            let dm = dmass(&robot, &q, &mut ws, 1e-6);
            let mut mdot = DMatrix::zeros(n, n);
            for (i, d) in dm.iter().enumerate() {
                mdot += d * qd[i];
            }
            let mut c = DMatrix::zeros(n, n);
            for k in 0..n {
                for j in 0..n {
                    c[(k, j)] = (0..n)
                        .map(|i| 0.5 * (dm[i][(k, j)] + dm[j][(k, i)] - dm[k][(i, j)]) * qd[i])
                        .sum();
                }
            }
            // The library's exact Christoffel C (polarization of C qd) equals it.
            let mut c_lib = DMatrix::zeros(n, n);
            robot
                .coriolis_matrix(&params, &q, &qd, &mut ws, &mut c_lib)
                .expect("C matrix");
            let ec = (&c_lib - &c).amax() / c.amax().max(1e-9);
            assert!(
                ec < 1e-6,
                "{file}: C matrix vs Christoffel of FD M: {ec:.2e}"
            );
            let nlib = &mdot - &c_lib * 2.0;
            let skew_lib = (&nlib + nlib.transpose()).norm() / mdot.norm().max(1e-9);
            assert!(
                skew_lib < 1e-6,
                "{file}: library C: |N + N'| / |Mdot| = {skew_lib:.2e}"
            );
            let nmat = &mdot - &c * 2.0;
            let skew_err = (&nmat + nmat.transpose()).norm() / mdot.norm().max(1e-9);
            assert!(
                skew_err < 1e-6,
                "{file}: |N + N'| / |Mdot| = {skew_err:.2e}"
            );
            let cqd_lib = &c_lib * nalgebra::DVector::from_column_slice(&qd);
            let mut direct = vec![0.0; n];
            robot
                .coriolis_torque(&params, &q, &qd, &mut ws, &mut direct)
                .expect("C qd");
            for k in 0..n {
                assert!(
                    (cqd_lib[k] - direct[k]).abs() < 1e-12 * cqd_lib.amax().max(1.0),
                    "{file}: C(q,qd) qd"
                );
            }
            let cqd = &c * nalgebra::DVector::from_column_slice(&qd);
            let mut ours = vec![0.0; n];
            robot
                .coriolis_torque(&params, &q, &qd, &mut ws, &mut ours)
                .expect("C");
            let scale = cqd.amax().max(1e-9);
            for k in 0..n {
                assert!(
                    (ours[k] - cqd[k]).abs() < 1e-6 * scale,
                    "{file}: (C qd)[{k}] {} vs Christoffel {}",
                    ours[k],
                    cqd[k]
                );
            }
        }
    }
}

#[test]
fn gravity_jacobian_matches_finite_differences_and_is_symmetric() {
    // dg/dq is the Hessian of the potential energy: symmetric, and equal to
    // central differences of g (error O(h^2) ~ 1e-9 here).
    let mut rng = Rng(11);
    for file in ROBOTS {
        let robot = load(file);
        let n = robot.dof();
        let mut params = robot.nominal_parameters();
        let last = robot.links().len() - 1;
        let link = robot.links()[last].name.clone();
        params
            .set_payload(
                &robot,
                &link,
                0.8,
                [0.01, -0.02, 0.05],
                [[1e-3, 0.0, 0.0], [0.0, 2e-3, 0.0], [0.0, 0.0, 1.5e-3]],
            )
            .expect("payload");
        let mut ws = DynamicsWorkspace::new(&robot);
        for _ in 0..4 {
            let q = rng.config(&robot);
            let mut k = DMatrix::zeros(n, n);
            robot
                .gravity_jacobian(&params, &q, &mut ws, &mut k)
                .expect("dg/dq");
            let h = 1e-6;
            let mut fd = DMatrix::zeros(n, n);
            let (mut gp, mut gm) = (vec![0.0; n], vec![0.0; n]);
            for j in 0..n {
                let mut qp = q.clone();
                let mut qm = q.clone();
                qp[j] += h;
                qm[j] -= h;
                robot
                    .gravity_torque(&params, &qp, &mut ws, &mut gp)
                    .expect("g");
                robot
                    .gravity_torque(&params, &qm, &mut ws, &mut gm)
                    .expect("g");
                for i in 0..n {
                    fd[(i, j)] = (gp[i] - gm[i]) / (2.0 * h);
                }
            }
            let scale = fd.amax().max(1e-9);
            let err = (&k - &fd).amax() / scale;
            assert!(err < 1e-7, "{file}: dg/dq vs finite differences {err:.2e}");
            let asym = (&k - k.transpose()).amax() / scale;
            assert!(asym < 1e-12, "{file}: dg/dq asymmetry {asym:.2e}");
        }
    }
}

#[test]
fn link_jacobian_matches_finite_differences_of_forward_kinematics() {
    // J qd is the world velocity of the point: compare with central differences
    // of its position and of the link rotation (omega = vee(dR/dt R')).
    let mut rng = Rng(17);
    for file in ROBOTS {
        let robot = load(file);
        let n = robot.dof();
        let mut ws = DynamicsWorkspace::new(&robot);
        let link = robot.links().len() - 1;
        let point = [0.03, -0.02, 0.05];
        for _ in 0..3 {
            let q = rng.config(&robot);
            let qd = rng.vec(n, 1.0);
            let mut jac = DMatrix::zeros(6, n);
            robot
                .link_jacobian(&q, link, point, &mut ws, &mut jac)
                .expect("J");
            let twist = &jac * nalgebra::DVector::from_column_slice(&qd);
            let h = 1e-6;
            let at = |s: f64, ws: &mut DynamicsWorkspace| {
                let qs: Vec<f64> = q.iter().zip(&qd).map(|(a, b)| a + s * b).collect();
                robot.world_from_link(&qs, link, ws).expect("fk")
            };
            let (pp, pm) = (at(h, &mut ws), at(-h, &mut ws));
            let p = nalgebra::Point3::from(point);
            let v = ((pp * p) - (pm * p)) / (2.0 * h);
            let rdot = (pp.rotation.to_rotation_matrix().into_inner()
                - pm.rotation.to_rotation_matrix().into_inner())
                / (2.0 * h);
            let r = at(0.0, &mut ws).rotation.to_rotation_matrix().into_inner();
            let w = rdot * r.transpose();
            let omega = nalgebra::Vector3::new(w[(2, 1)], w[(0, 2)], w[(1, 0)]);
            let scale = twist.amax().max(1e-6);
            for k in 0..3 {
                assert!(
                    (twist[k] - omega[k]).abs() < 1e-7 * scale,
                    "{file}: omega[{k}] {} vs {}",
                    twist[k],
                    omega[k]
                );
                assert!(
                    (twist[3 + k] - v[k]).abs() < 1e-7 * scale,
                    "{file}: v[{k}] {} vs {}",
                    twist[3 + k],
                    v[k]
                );
            }
        }
    }
}
