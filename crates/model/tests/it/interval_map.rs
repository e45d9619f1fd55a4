//! Validated numerics: interval operations enclose sampled point evaluations, the interval
//! robot map agrees with `DiscreteMap::step` on degenerate intervals, and its dual-interval
//! Jacobian encloses the point Jacobians (central differences of `DiscreteMap::step`).

#![allow(clippy::needless_range_loop)]

use crate::common::{Rng, load};
use feasible_model::{DiscreteMap, Dual, GravityOffset, Interval, IntervalMap, Robot, Scalar};
use nalgebra::DMatrix;
use proptest::prelude::*;

fn iv(a: f64, b: f64) -> Interval {
    Interval::new(a.min(b), a.max(b)).unwrap_or_else(|e| panic!("{e}"))
}

fn member(i: &Interval, t: f64) -> f64 {
    i.lo() + t * (i.hi() - i.lo())
}

proptest! {
    // Inclusion property (the definition of an enclosure): for members x of X and y of Y,
    // the point result lies in the interval result.
    #[test]
    fn ops_enclose_point_results(
        a in -10.0f64..10.0, b in -10.0f64..10.0, c in -10.0f64..10.0, d in -10.0f64..10.0,
        s in 0.0f64..1.0, t in 0.0f64..1.0, k in -5.0f64..5.0,
    ) {
        let (x, y) = (iv(a, b), iv(c, d));
        let (px, py) = (member(&x, s), member(&y, t));
        prop_assert!((x + y).contains(px + py));
        prop_assert!((x - y).contains(px - py));
        prop_assert!((x * y).contains(px * py));
        prop_assert!((-x).contains(-px));
        prop_assert!(x.scale(k).contains(px * k));
        let (sx, cx) = x.sin_cos();
        prop_assert!(sx.contains(px.sin()) && cx.contains(px.cos()));
        match x.checked_div(y) {
            Ok(q) => prop_assert!(!y.contains(0.0) && q.contains(px / py)),
            Err(_) => prop_assert!(y.contains(0.0)),
        }
    }

    // Duals: the tangent of x*y, sin(x), x/y at a degenerate point is the calculus
    // derivative (product, chain and quotient rules).
    #[test]
    fn dual_tangents_are_derivatives(a in -3.0f64..3.0, b in 0.5f64..3.0) {
        let x = Dual::variable(Interval::point(a), 0, 2).unwrap_or_else(|e| panic!("{e}"));
        let y = Dual::variable(Interval::point(b), 1, 2).unwrap_or_else(|e| panic!("{e}"));
        let p = x * y;
        prop_assert!(p.tangent()[0].contains_near(b, 1e-14) && p.tangent()[1].contains_near(a, 1e-14));
        let (s, c) = x.sin_cos();
        prop_assert!(s.tangent()[0].contains(a.cos()) || s.tangent()[0].contains_near(a.cos(), 1e-15));
        prop_assert!(c.tangent()[0].contains_near(-a.sin(), 1e-15));
        let q = x.try_div(y).unwrap_or_else(|e| panic!("{e}"));
        prop_assert!(q.tangent()[0].contains_near(1.0 / b, 1e-14));
        prop_assert!(q.tangent()[1].contains_near(-a / (b * b), 1e-14));
    }
}

fn degenerate(v: &[f64]) -> Vec<Interval> {
    v.iter().map(|x| Interval::point(*x)).collect()
}

/// Central differences of the point map in x (with u fixed), `eps` step.
fn fd_jacobian(map: &mut DiscreteMap, x: &[f64], u: &[f64], eps: f64) -> DMatrix<f64> {
    let n = x.len();
    let mut jac = DMatrix::zeros(n, n);
    let (mut fp, mut fm) = (vec![0.0; n], vec![0.0; n]);
    for j in 0..n {
        let mut xp = x.to_vec();
        xp[j] += eps;
        map.step(&xp, u, &mut fp).unwrap_or_else(|e| panic!("{e}"));
        xp[j] = x[j] - eps;
        map.step(&xp, u, &mut fm).unwrap_or_else(|e| panic!("{e}"));
        for i in 0..n {
            jac[(i, j)] = (fp[i] - fm[i]) / (2.0 * eps);
        }
    }
    jac
}

fn check_point_agreement(robot: &Robot, q_target: &[f64], seed: u64) {
    let mut params = robot.nominal_parameters();
    let damping = params.damping().to_vec();
    params.clear_damping_and_friction();
    for (name, d) in robot
        .joint_names()
        .iter()
        .zip(damping.iter().chain(std::iter::repeat(&0.1)))
    {
        params
            .set_damping(robot, name, d.max(0.05))
            .unwrap_or_else(|e| panic!("{e}"));
    }
    let dt = 0.01;
    let substeps = DiscreteMap::recommended_substeps(robot, &params, q_target, dt)
        .unwrap_or_else(|e| panic!("{e}"))
        .max(2);
    let mut map =
        DiscreteMap::new(robot, &params, q_target, dt, substeps).unwrap_or_else(|e| panic!("{e}"));
    let imap = IntervalMap::new(&map).unwrap_or_else(|e| panic!("{e}"));
    let (n, m) = (map.state_dim(), map.input_dim());
    let mut rng = Rng(seed);
    for _ in 0..3 {
        let x = rng.vec(n, 0.2);
        let u = rng.vec(m, 0.5);
        let mut point = vec![0.0; n];
        map.step(&x, &u, &mut point)
            .unwrap_or_else(|e| panic!("{e}"));
        let mut encl = vec![Interval::ZERO; n];
        imap.step_box(
            &degenerate(&x),
            &degenerate(&u),
            GravityOffset::Implementation,
            &mut encl,
        )
        .unwrap_or_else(|e| panic!("{e}"));
        for i in 0..n {
            // The point map's rounding differs from the exact map by ~1e-15; the
            // degenerate enclosure is narrow and within 1e-9 of the point value.
            assert!(encl[i].width() < 1e-9, "width {} at {i}", encl[i].width());
            assert!(
                encl[i].contains_near(point[i], 1e-9),
                "{:?} vs {}",
                encl[i],
                point[i]
            );
        }
        // Jacobian in x at the point (u held): duals vs central differences (step 1e-5:
        // truncation ~ eps^2 |f'''| ~ 1e-10, rounding ~ 1e-16 / 1e-5).
        let xd: Vec<Dual> = (0..n)
            .map(|j| Dual::variable(Interval::point(x[j]), j, n).unwrap_or_else(|e| panic!("{e}")))
            .collect();
        let ud: Vec<Dual> = u
            .iter()
            .map(|v| Dual::constant(Interval::point(*v)))
            .collect();
        let mut out = vec![Dual::constant(Interval::ZERO); n];
        imap.step_generic(&xd, &ud, GravityOffset::Implementation, &mut out)
            .unwrap_or_else(|e| panic!("{e}"));
        let fd = fd_jacobian(&mut map, &x, &u, 1e-5);
        for i in 0..n {
            for j in 0..n {
                let t = out[i].tangent_at(j);
                assert!(t.width() < 1e-8, "tangent width {}", t.width());
                assert!(
                    t.contains_near(fd[(i, j)], 1e-8 * (1.0 + fd[(i, j)].abs())),
                    "J[{i},{j}] {t:?} vs fd {}",
                    fd[(i, j)]
                );
            }
        }
    }
}

#[test]
fn degenerate_evaluation_matches_the_point_map_planar2() {
    check_point_agreement(&load("../../robots/planar2.urdf"), &[0.5, 0.3], 1);
}

#[test]
fn degenerate_evaluation_matches_the_point_map_arm3() {
    check_point_agreement(&load("../../robots/arm3.urdf"), &[0.3, 0.6, 0.9], 2);
}

#[test]
fn degenerate_evaluation_matches_the_point_map_with_mimic_joints() {
    // panda_like has a mimic finger: exercises the G'(.)G reduction.
    // Coulomb friction cleared (not enclosed), damping kept on every joint.
    let robot = load("tests/urdf/panda_like.urdf");
    let q: Vec<f64> = (0..robot.dof()).map(|i| 0.1 * i as f64).collect();
    check_point_agreement(&robot, &q, 3);
}

#[test]
fn box_enclosure_contains_point_values_and_jacobians() {
    // Inclusion: at random points of the box, DiscreteMap::step's value and the central-
    // difference closed-loop Jacobian (u = -Kx) lie in the enclosures (to fd accuracy).
    let robot = load("../../robots/planar2.urdf");
    let params = robot.nominal_parameters();
    let q_target = [0.5, 0.3];
    let mut map =
        DiscreteMap::new(&robot, &params, &q_target, 0.02, 10).unwrap_or_else(|e| panic!("{e}"));
    let imap = IntervalMap::new(&map).unwrap_or_else(|e| panic!("{e}"));
    let n = 4;
    let k = DMatrix::from_row_slice(2, 4, &[30.0, 5.0, 8.0, 1.0, 4.0, 20.0, 1.0, 6.0]);
    let half = [0.05, 0.04, 0.3, 0.2];
    let lo: Vec<f64> = half.iter().map(|h| -h).collect();
    let encl = imap
        .closed_loop_enclosure(&lo, &half, &k)
        .unwrap_or_else(|e| panic!("{e}"));
    let mut rng = Rng(7);
    let g = |map: &mut DiscreteMap, x: &[f64]| {
        let u: Vec<f64> = (0..2)
            .map(|r| -(0..n).map(|j| k[(r, j)] * x[j]).sum::<f64>())
            .collect();
        let mut out = vec![0.0; n];
        map.step(x, &u, &mut out).unwrap_or_else(|e| panic!("{e}"));
        out
    };
    for _ in 0..20 {
        let x: Vec<f64> = half.iter().map(|h| rng.symmetric(*h)).collect();
        let gx = g(&mut map, &x);
        for i in 0..n {
            assert!(
                encl.value[i].contains_near(gx[i], 1e-12),
                "{:?} {}",
                encl.value[i],
                gx[i]
            );
        }
        let eps = 1e-6;
        for j in 0..n {
            let mut xp = x.clone();
            xp[j] += eps;
            let gp = g(&mut map, &xp);
            xp[j] = x[j] - eps;
            let gm = g(&mut map, &xp);
            for i in 0..n {
                let d = (gp[i] - gm[i]) / (2.0 * eps);
                assert!(encl.jacobian[i + j * n].contains_near(d, 1e-7), "J{i}{j}");
            }
        }
    }
    // The enclosure is not vacuous: the excess of an interval (mean-value) evaluation is
    // first order in the box width (theory), so a box 10x smaller gives Jacobian widths
    // about 10x smaller (at most 0.2x here).
    let small: Vec<f64> = half.iter().map(|h| 0.1 * h).collect();
    let lo_s: Vec<f64> = small.iter().map(|h| -h).collect();
    let encl_s = imap
        .closed_loop_enclosure(&lo_s, &small, &k)
        .unwrap_or_else(|e| panic!("{e}"));
    for (big, sm) in encl.jacobian.iter().zip(&encl_s.jacobian) {
        assert!(sm.width() <= 0.2 * big.width() + 1e-12, "{sm:?} vs {big:?}");
    }
}

#[test]
fn nonzero_friction_is_refused() {
    let robot = load("../../robots/planar2.urdf");
    let mut params = robot.nominal_parameters();
    let name = robot.joint_names()[0].clone();
    params
        .set_friction(&robot, &name, 0.5)
        .unwrap_or_else(|e| panic!("{e}"));
    let map =
        DiscreteMap::new(&robot, &params, &[0.5, 0.3], 0.02, 10).unwrap_or_else(|e| panic!("{e}"));
    let err = IntervalMap::new(&map).map(|_| ()).err();
    assert!(err.is_some_and(|e| e.to_string().contains("friction")));
}
