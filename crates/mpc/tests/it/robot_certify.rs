//! The Appendix ellipsoid certified for the robot's NONLINEAR RK4 map (interval mean-value
//! enclosure), with an independent sampled check of the decrease condition.
#![allow(clippy::unwrap_used, clippy::needless_range_loop, missing_docs)]

use feasible_model::{DiscreteMap, Robot};
use feasible_mpc::robot_certify::{CertifyOptions, RobotCertifier, robot_terminal_design};
use feasible_mpc::robot_model::{RobotModel, robot_linear_model};
use feasible_mpc::terminal_set::{LocalLaw, appendix_ellipsoid};
use feasible_mpc::{BoxConstraints, PredictionModel, QuadraticCost};
use nalgebra::{DMatrix, DVector};

fn robot(name: &str) -> Robot {
    Robot::from_urdf_file(format!(
        "{}/../../robots/{name}.urdf",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap()
}

/// Joint-limit boxes in controller coordinates (as the scenario crate builds them).
fn joint_bounds(r: &Robot, q_target: &[f64], tau_g: &[f64]) -> BoxConstraints {
    let lim = r.limits();
    let n = lim.len();
    let mut b = BoxConstraints {
        x_min: vec![0.0; 2 * n],
        x_max: vec![0.0; 2 * n],
        u_min: vec![0.0; n],
        u_max: vec![0.0; n],
    };
    for i in 0..n {
        b.x_min[i] = lim[i].lower - q_target[i];
        b.x_max[i] = lim[i].upper - q_target[i];
        b.x_min[n + i] = -lim[i].velocity;
        b.x_max[n + i] = lim[i].velocity;
        b.u_min[i] = -lim[i].effort - tau_g[i];
        b.u_max[i] = lim[i].effort - tau_g[i];
    }
    b
}

struct Setup {
    map: DiscreteMap,
    lin: feasible_mpc::LinearModel,
    cost: QuadraticCost,
    bounds: BoxConstraints,
}

fn setup(name: &str, q_target: &[f64], dt: f64, q_pos: f64) -> Setup {
    let r = robot(name);
    let params = r.nominal_parameters();
    let lin = r.linearize(&params, q_target, dt).unwrap();
    let substeps = DiscreteMap::recommended_substeps(&r, &params, q_target, dt).unwrap();
    let map = DiscreteMap::new(&r, &params, q_target, dt, substeps).unwrap();
    let n = q_target.len();
    let q: Vec<f64> = (0..2 * n)
        .map(|i| if i < n { q_pos } else { 1.0 })
        .collect();
    let cost = QuadraticCost::new(
        DMatrix::from_diagonal(&DVector::from_vec(q)),
        DMatrix::identity(n, n) * 0.01,
    )
    .unwrap();
    let bounds = joint_bounds(&r, q_target, &lin.tau_gravity);
    Setup {
        map,
        lin: robot_linear_model(&lin).unwrap(),
        cost,
        bounds,
    }
}

/// Independent necessary-condition check: at points on and inside the certified ellipsoid,
/// evaluate `DiscreteMap::step` (f64) and test `V(g(x)) - V(x) <= -x'Qx/4`, `V = x'Px/2`.
/// Returns the worst ratio `(V(g) - V(x)) / (-x'Qx/4)` (>= 1 when the condition holds).
fn sampled_worst_ratio(
    map: &DiscreteMap,
    k: &DMatrix<f64>,
    p: &DMatrix<f64>,
    q: &DMatrix<f64>,
    alpha: f64,
    samples: usize,
) -> f64 {
    let mut map = map.clone();
    let n = p.nrows();
    let l = p.clone().cholesky().unwrap().l();
    let lit = l.transpose().try_inverse().unwrap();
    let mut seed = 0x1234_5678_u64;
    let mut uniform = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((seed >> 11) as f64) / ((1u64 << 53) as f64)
    };
    let mut worst = f64::INFINITY;
    for s in 0..samples {
        // Direction uniform on the sphere (Box-Muller), radius: the surface for half the
        // samples, uniform in radius otherwise; x = L^-T y has x'Px = |y|^2.
        let mut y = DVector::zeros(n);
        for i in 0..n {
            let (u1, u2) = (uniform().max(1e-300), uniform());
            y[i] = (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos();
        }
        let radius = if s % 2 == 0 { 1.0 } else { uniform().max(1e-3) };
        y *= radius * alpha.sqrt() / y.norm();
        let x = &lit * &y;
        let u = -(k * &x);
        let mut gx = vec![0.0; n];
        map.step(x.as_slice(), u.as_slice(), &mut gx).unwrap();
        let gx = DVector::from_vec(gx);
        let dv = 0.5 * (gx.dot(&(p * &gx)) - x.dot(&(p * &x)));
        let need = -0.25 * x.dot(&(q * &x));
        worst = worst.min(dv / need);
    }
    worst
}

#[test]
fn planar2_nonlinear_level_is_positive_below_the_linear_one_and_samples_decrease() {
    let s = setup("planar2", &[0.5, 0.3], 0.01, 100.0);
    let model = RobotModel::new(s.map.clone());
    let cert = appendix_ellipsoid(&model, &s.cost, &s.bounds).unwrap_or_else(|e| panic!("{e}"));
    println!("planar2: {}", cert.verified);
    let alpha_22 = cert.alpha_state.min(cert.alpha_input);
    assert!(
        cert.alpha > 0.0 && cert.alpha <= alpha_22,
        "{} vs {alpha_22}",
        cert.alpha
    );
    assert!(cert.alpha == cert.alpha_decrease.min(alpha_22));
    assert!(
        cert.verified.contains("interval mean-value enclosure"),
        "{}",
        cert.verified
    );
    // The certificate is sufficient, so the condition must hold at every sample (and
    // with V(g) - V(x) ~ -x'Qx/2 near the origin, the ratio is about 2).
    let worst = sampled_worst_ratio(&s.map, &cert.k, &cert.p, s.cost.q(), cert.alpha, 400);
    assert!(worst >= 1.0, "sampled decrease fails: ratio {worst}");
    // How conservative (printed, not asserted): the sampled ratio at larger levels.
    for f in [10.0, 100.0, 1000.0, 6000.0] {
        let w = sampled_worst_ratio(&s.map, &cert.k, &cert.p, s.cost.q(), f * cert.alpha, 400);
        println!("planar2: sampled worst ratio at {f} x alpha: {w:.3}");
    }
}

#[test]
fn arm3_level_for_the_zoh_design_is_certified_for_the_rk4_map() {
    // As the arm3 scenarios: dt = 10 ms, Q = diag(100 I, I), R = 0.01 I, K and P on the ZOH
    // linear model, the level certified for the RK4 map.
    let s = setup("arm3", &[0.3, 0.6, 0.9], 0.01, 100.0);
    let certifier = RobotCertifier::new(&s.map, CertifyOptions::default()).unwrap();
    let design = robot_terminal_design(&s.lin, &certifier, &s.cost, &s.bounds)
        .unwrap_or_else(|e| panic!("{e}"));
    println!(
        "arm3: alpha {:?}; {}",
        design.report.alpha, design.report.verified
    );
    let alpha = design.report.alpha.unwrap();
    let lin_only = appendix_ellipsoid(&s.lin, &s.cost, &s.bounds).unwrap();
    assert!(
        alpha > 0.0 && alpha <= lin_only.alpha,
        "{alpha} vs {}",
        lin_only.alpha
    );
    let p = DMatrix::from_row_iterator(6, 6, design.report.p.iter().flatten().copied());
    let k = DMatrix::from_row_iterator(3, 6, design.report.k.iter().flatten().copied());
    let worst = sampled_worst_ratio(&s.map, &k, &p, s.cost.q(), alpha, 200);
    assert!(worst >= 1.0, "sampled decrease fails: ratio {worst}");
}

#[test]
fn friction_refuses_the_nonlinear_certificate_with_the_reason() {
    let r = robot("planar2");
    let mut params = r.nominal_parameters();
    let name = r.joint_names()[0].clone();
    params.set_friction(&r, &name, 0.3).unwrap();
    let map = DiscreteMap::new(&r, &params, &[0.5, 0.3], 0.01, 4).unwrap();
    let model = RobotModel::new(map);
    assert_eq!(model.nx(), 4);
    let s = setup("planar2", &[0.5, 0.3], 0.01, 100.0);
    let err = appendix_ellipsoid(&model, &s.cost, &s.bounds)
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains("friction") && err.contains("linear model only"),
        "{err}"
    );
}

/// arm7 as in scenarios/arm7-reach-push.toml (finger locked, dt = 10 ms, Q = diag(100 I, I),
/// R = 0.01 I). Slow in the dev profile: run with
/// `cargo test --release -p feasible-mpc --test robot_certify arm7 -- --ignored --nocapture`.
/// Prints the level and the wall time (reported in the session notes, not asserted); asserts
/// only what any outcome must satisfy.
#[test]
#[ignore = "minutes in the dev profile; run in release for the timing"]
fn arm7_nonlinear_level_report() {
    let r = robot("arm7").lock(&[("finger_left", 0.02)]).unwrap();
    let q_target = [0.0, 0.5, 0.0, -1.2, 0.0, 0.9, 0.0];
    let params = r.nominal_parameters();
    let dt = 0.01;
    let lin = r.linearize(&params, &q_target, dt).unwrap();
    let substeps = DiscreteMap::recommended_substeps(&r, &params, &q_target, dt).unwrap();
    let map = DiscreteMap::new(&r, &params, &q_target, dt, substeps).unwrap();
    let n = 7;
    let q: Vec<f64> = (0..14).map(|i| if i < n { 100.0 } else { 1.0 }).collect();
    let cost = QuadraticCost::new(
        DMatrix::from_diagonal(&DVector::from_vec(q)),
        DMatrix::identity(n, n) * 0.01,
    )
    .unwrap();
    let bounds = joint_bounds(&r, &q_target, &lin.tau_gravity);
    let model = robot_linear_model(&lin).unwrap();
    let boxes: usize = std::env::var("ARM7_BOXES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(32);
    let start = std::time::Instant::now();
    let certifier = RobotCertifier::new(
        &map,
        CertifyOptions {
            max_boxes: boxes,
            ..CertifyOptions::default()
        },
    )
    .unwrap();
    let outcome = robot_terminal_design(&model, &certifier, &cost, &bounds);
    let secs = start.elapsed().as_secs_f64();
    let lin_only = appendix_ellipsoid(&model, &cost, &bounds).unwrap();
    println!(
        "arm7: substeps {substeps}, budget {boxes}, {secs:.2} s, alpha_linear {:.6e}",
        lin_only.alpha
    );
    match outcome {
        Ok(d) => {
            let alpha = d.report.alpha.unwrap();
            println!("arm7 certified: alpha {alpha:.6e}; {}", d.report.verified);
            assert!(alpha > 0.0 && alpha <= lin_only.alpha);
            let p = DMatrix::from_row_iterator(14, 14, d.report.p.iter().flatten().copied());
            let k = DMatrix::from_row_iterator(7, 14, d.report.k.iter().flatten().copied());
            let worst = sampled_worst_ratio(&map, &k, &p, cost.q(), alpha, 200);
            println!("arm7 sampled worst ratio {worst}");
            assert!(worst >= 1.0);
        }
        Err(e) => println!("arm7 NOT certified: {e}"),
    }
}

/// The delta(alpha) curve (printed, not asserted) for the ZOH design and the RK4 design:
/// where the floor of the mean-value spread comes from. Run with
/// `cargo test --release -p feasible-mpc --test robot_certify delta_curve -- --ignored --nocapture`
/// (`CURVE_ROBOT=arm7` for arm7).
#[test]
#[ignore = "diagnostic printout; run in release"]
fn delta_curve_report() {
    use feasible_mpc::lqr::{dlqr, dlyap};
    use feasible_mpc::terminal_set::linearize_at_origin;
    let which = std::env::var("CURVE_ROBOT").unwrap_or_else(|_| "planar2".into());
    let s = if which == "arm7" {
        let r = robot("arm7").lock(&[("finger_left", 0.02)]).unwrap();
        let q_target = [0.0, 0.5, 0.0, -1.2, 0.0, 0.9, 0.0];
        let params = r.nominal_parameters();
        let lin = r.linearize(&params, &q_target, 0.01).unwrap();
        let sub = DiscreteMap::recommended_substeps(&r, &params, &q_target, 0.01).unwrap();
        let map = DiscreteMap::new(&r, &params, &q_target, 0.01, sub).unwrap();
        let q: Vec<f64> = (0..14).map(|i| if i < 7 { 100.0 } else { 1.0 }).collect();
        let cost = QuadraticCost::new(
            DMatrix::from_diagonal(&DVector::from_vec(q)),
            DMatrix::identity(7, 7) * 0.01,
        )
        .unwrap();
        let bounds = joint_bounds(&r, &q_target, &lin.tau_gravity);
        Setup {
            map,
            lin: robot_linear_model(&lin).unwrap(),
            cost,
            bounds,
        }
    } else {
        setup("planar2", &[0.5, 0.3], 0.01, 100.0)
    };
    let certifier = RobotCertifier::new(&s.map, CertifyOptions::default()).unwrap();
    let (a_rk4, b_rk4, rad) = certifier.jacobians_at_origin().unwrap();
    let (a_zoh, b_zoh) = linearize_at_origin(&s.lin);
    println!(
        "{which}: ||A_rk4 - A_zoh|| = {:.3e}, ||B_rk4 - B_zoh|| = {:.3e}, radius {rad:.1e}",
        (&a_rk4 - &a_zoh).norm(),
        (&b_rk4 - &b_zoh).norm()
    );
    let boxes: usize = std::env::var("CURVE_BOXES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1);
    for (name, a, b) in [("ZOH", &a_zoh, &b_zoh), ("RK4", &a_rk4, &b_rk4)] {
        let lqr = dlqr(a, b, s.cost.q(), s.cost.r()).unwrap();
        let p = dlyap(&lqr.f, s.cost.q()).unwrap();
        if name == "RK4" {
            for e in [-10, -8, -6, -4] {
                loss_breakdown(&certifier, &lqr.k, &p, 10f64.powi(e));
            }
        }
        for e in -10..=0 {
            let alpha = 10f64.powi(e);
            match certifier.level_check(
                &LocalLaw {
                    k: &lqr.k,
                    p: &p,
                    f: &lqr.f,
                    q: s.cost.q(),
                },
                alpha,
                boxes,
            ) {
                Ok((c, g)) => println!(
                    "{which} {name} alpha 1e{e}: delta {:.4e} allowed {:.4e} certified {} boxes {} \
                     sampled-delta {:.4e} ({g})",
                    c.delta,
                    c.delta_allowed,
                    c.certified,
                    c.boxes,
                    sampled_delta(&certifier, &lqr.k, &p, alpha, 40)
                ),
                Err(err) => println!("{which} {name} alpha 1e{e}: {err}"),
            }
        }
    }
}

/// A lower bound on the true mean-value spread `sup_W ||L'(J(x) - J(0))L^-T||_2`: the
/// largest over sampled points on the surface of `W_alpha` (Jacobians at points, enclosure
/// midpoints).
fn sampled_delta(
    certifier: &RobotCertifier,
    k: &DMatrix<f64>,
    p: &DMatrix<f64>,
    alpha: f64,
    samples: usize,
) -> f64 {
    let n = p.nrows();
    let l = p.clone().cholesky().unwrap().l();
    let lt = l.transpose();
    let lit = lt.clone().try_inverse().unwrap();
    let jac = |x: &[f64]| -> DMatrix<f64> {
        let e = certifier.map().closed_loop_enclosure(x, x, k).unwrap();
        DMatrix::from_fn(n, n, |i, j| e.jacobian[i + j * n].mid())
    };
    let j0 = jac(&vec![0.0; n]);
    let mut seed = 0x9e37_79b9_u64;
    let mut uniform = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((seed >> 11) as f64) / ((1u64 << 53) as f64)
    };
    let mut worst: f64 = 0.0;
    for _ in 0..samples {
        let mut y = DVector::zeros(n);
        for i in 0..n {
            let (u1, u2) = (uniform().max(1e-300), uniform());
            y[i] = (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos();
        }
        y *= alpha.sqrt() / y.norm();
        let x = &lit * &y;
        let d = &lt * (jac(x.as_slice()) - &j0) * &lit;
        worst = worst.max(d.svd(false, false).singular_values.max());
    }
    worst
}

/// Where the interval bound loses (printed, not asserted): the same magnitude-norm bound
/// `|| |L'| |J - J(0)| |L^-T| ||` of (i) the interval Jacobian enclosure over the box around
/// `W_alpha`, (ii) the hull of point Jacobians sampled in that box, (iii) the hull of point
/// Jacobians sampled on the ellipsoid's surface; and (iv) the per-point norm
/// `max ||L'(J(x) - J(0))L^-T||_2` on the surface.
fn loss_breakdown(certifier: &RobotCertifier, k: &DMatrix<f64>, p: &DMatrix<f64>, alpha: f64) {
    use feasible_mpc::robot_certify::magnitude_norm_bound;
    let n = p.nrows();
    let l = p.clone().cholesky().unwrap().l();
    let lt = l.transpose();
    let lit = lt.clone().try_inverse().unwrap();
    let pinv = &lit * lit.transpose();
    let half: Vec<f64> = (0..n).map(|i| (alpha * pinv[(i, i)]).sqrt()).collect();
    let jac = |lo: &[f64], hi: &[f64]| {
        certifier
            .map()
            .closed_loop_enclosure(lo, hi, k)
            .unwrap()
            .jacobian
    };
    let j0: Vec<f64> = jac(&vec![0.0; n], &vec![0.0; n])
        .iter()
        .map(|v| v.mid())
        .collect();
    let bound = |dev: &DMatrix<f64>| magnitude_norm_bound(&(lt.abs() * dev * lit.abs()));
    let neg: Vec<f64> = half.iter().map(|h| -h).collect();
    let ib = jac(&neg, &half);
    let i_dev = DMatrix::from_fn(n, n, |i, j| {
        (ib[i + j * n].hi() - j0[i + j * n])
            .abs()
            .max((ib[i + j * n].lo() - j0[i + j * n]).abs())
    });
    let mut seed = 0x51_7cc1_b727_u64;
    let mut uniform = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((seed >> 11) as f64) / ((1u64 << 53) as f64)
    };
    let mut box_dev = DMatrix::<f64>::zeros(n, n);
    let mut ell_dev = DMatrix::<f64>::zeros(n, n);
    let mut per_point: f64 = 0.0;
    for s in 0..60 {
        let xb: Vec<f64> = half
            .iter()
            .map(|h| if uniform() < 0.5 { -h } else { *h })
            .collect();
        let mut y = DVector::zeros(n);
        for i in 0..n {
            let (u1, u2) = (uniform().max(1e-300), uniform());
            y[i] = (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos();
        }
        y *= alpha.sqrt() / y.norm();
        let xe = &lit * &y;
        for (x, acc) in [(xb.as_slice(), &mut box_dev), (xe.as_slice(), &mut ell_dev)] {
            let j = jac(x, x);
            let d = DMatrix::from_fn(n, n, |i, c| j[i + c * n].mid() - j0[i + c * n]);
            for i in 0..n * n {
                acc[i] = acc[i].max(d[i].abs());
            }
            if s < 60 && std::ptr::eq(x.as_ptr(), xe.as_slice().as_ptr()) {
                per_point =
                    per_point.max((&lt * &d * &lit).svd(false, false).singular_values.max());
            }
        }
    }
    println!(
        "alpha {alpha:.1e}: (i) interval box {:.3e}, (ii) sampled box hull {:.3e}, \
         (iii) sampled ellipsoid hull {:.3e}, (iv) per-point {per_point:.3e}",
        bound(&i_dev),
        bound(&box_dev),
        bound(&ell_dev)
    );
}
