//! The hot path does not allocate: after the workspace exists, dynamics calls
//! and the discrete map's step make zero heap allocations on this thread
//! (counted by a wrapping global allocator).

use crate::common::{Rng, load};
use feasible_model::{DiscreteMap, DynamicsWorkspace};
use feasible_testkit::allocations;
use nalgebra::{DMatrix, Isometry3};

#[test]
fn dynamics_and_discrete_map_do_not_allocate() {
    for file in ["../../robots/arm7.urdf", "tests/urdf/mobile_like.urdf"] {
        let robot = load(file);
        let n = robot.dof();
        let mut params = robot.nominal_parameters();
        let link = robot.links().last().map(|l| l.name.clone()).expect("links");
        params
            .set_payload(
                &robot,
                &link,
                0.3,
                [0.0; 3],
                [[1e-4, 0.0, 0.0], [0.0, 1e-4, 0.0], [0.0, 0.0, 1e-4]],
            )
            .expect("payload");
        let mut ws = DynamicsWorkspace::new(&robot);
        let mut rng = Rng(1);
        let q = rng.config(&robot);
        let qd = rng.vec(n, 1.0);
        let qdd = rng.vec(n, 1.0);
        let mut out = vec![0.0; n];
        let mut m = DMatrix::zeros(n, n);
        let mut k = DMatrix::zeros(n, n);
        let mut jac = DMatrix::<f64>::zeros(6, n);
        let last = robot.links().len() - 1;
        let mut poses = vec![Isometry3::identity(); robot.links().len()];
        let mut map = DiscreteMap::new(&robot, &params, &q, 0.01, 4).expect("map");
        let x = rng.vec(2 * n, 0.01);
        let u = rng.vec(n, 0.1);
        let mut x_next = vec![0.0; 2 * n];
        let before = allocations();
        for _ in 0..3 {
            robot
                .rnea(&params, &q, &qd, &qdd, &mut ws, &mut out)
                .expect("rnea");
            robot.mass_matrix(&params, &q, &mut ws, &mut m).expect("M");
            robot
                .gravity_torque(&params, &q, &mut ws, &mut out)
                .expect("g");
            robot
                .coriolis_torque(&params, &q, &qd, &mut ws, &mut out)
                .expect("C");
            robot
                .bias_torque(&params, &q, &qd, &mut ws, &mut out)
                .expect("bias");
            robot.friction_torque(&params, &qd, &mut out).expect("f");
            robot
                .forward_dynamics(&params, &q, &qd, &qdd, &mut ws, &mut out)
                .expect("fd");
            robot
                .gravity_jacobian(&params, &q, &mut ws, &mut k)
                .expect("dg");
            robot
                .coriolis_matrix(&params, &q, &qd, &mut ws, &mut k)
                .expect("C");
            robot
                .link_jacobian(&q, last, [0.0, 0.0, 0.1], &mut ws, &mut jac)
                .expect("J");
            robot.world_from_links(&q, &mut ws, &mut poses).expect("fk");
            map.step(&x, &u, &mut x_next).expect("step");
        }
        let made = allocations() - before;
        assert_eq!(made, 0, "{file}: {made} allocations on the hot path");
        // The counter does see allocations.
        let probe: Vec<u64> = Vec::with_capacity(4);
        assert!(allocations() > before && probe.capacity() >= 4);
    }
}
