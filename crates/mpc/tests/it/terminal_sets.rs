//! Terminal sets and disturbance margins against the paper's statements and closed forms.
#![allow(clippy::unwrap_used, missing_docs)]

use feasible_mpc::examples::{example1_bounds, example1_model};
use feasible_mpc::terminal_set::appendix_ellipsoid;
use feasible_mpc::{
    BoxConstraints, PaperExample, QuadraticCost, ScalarPowerModel, TerminalSet, design_terminal,
    terminal_set_report,
};
use feasible_vocab::TerminalKind;

#[test]
fn example1_box_is_invariant_and_admissible() {
    // Paper: W = {||x||_inf <= 0.225} invariant since ||A - BK||_inf = 1; K W ⊂ U because
    // 0.225 (1.4216 + 0.795) = 0.4987 <= 0.5.
    let r = terminal_set_report(PaperExample::Example1).unwrap();
    assert_eq!(r.kind, "box");
    assert!((r.k[0][0] - 1.4216).abs() < 5e-5 && (r.k[0][1] + 0.795).abs() < 5e-4);
    // Exact margins: row 1 of A-BK is [0.5784, -0.165]: 0.225 - 0.225*(|0.5784|+|0.165|);
    // row 2 is [1, 0]: margin 0.
    let f11 = 2.0 - r.k[0][0];
    let f12 = -0.96 - r.k[0][1];
    let m0 = 0.225 - 0.225 * (f11.abs() + f12.abs());
    assert!((r.disturbance_margin[0] - m0).abs() < 1e-12);
    assert!(r.disturbance_margin[1].abs() < 1e-12);
    assert!(
        r.verified.contains("||A-BK||_inf = 1.000000"),
        "{}",
        r.verified
    );
    let json = serde_json::to_value(&r).unwrap();
    for key in ["kind", "K", "P", "alpha", "disturbance_margin", "verified"] {
        assert!(json.get(key).is_some(), "missing {key}");
    }
}

#[test]
fn example2_margins_are_quarter_and_three_eighths() {
    // Paper: h_L = 0 keeps W = {|x| <= 0.5} invariant under disturbances up to 0.25 for
    // x^2 (0.5 - 0.5^2) and 0.375 for the mismatched plant x^3 (0.5 - 0.5^3).
    let nominal = terminal_set_report(PaperExample::Example2).unwrap();
    let mismatch = terminal_set_report(PaperExample::Example2Mismatch).unwrap();
    assert!(
        (nominal.disturbance_margin[0] - 0.25).abs() < 1e-8,
        "{nominal:?}"
    );
    assert!(
        (mismatch.disturbance_margin[0] - 0.375).abs() < 1e-8,
        "{mismatch:?}"
    );
    assert!(nominal.disturbance_margin[0] <= 0.25 && mismatch.disturbance_margin[0] <= 0.375);
    assert!(nominal.verified.contains("branch and bound"));
}

#[test]
fn appendix_alpha_for_example2_follows_the_remainder_bound() {
    // Model x+ = x^2 + u^3: A = B = 0, so K = 0, F = 0, P = Q = 1. The Lipschitz constant of
    // f_z on ||z|| <= r is c(r) = max(2, 6r); the bound requires (c/2)^2 r^2 / 2 <= 1/4, i.e.
    // c(r) r <= sqrt(2): 6 r^2 = sqrt 2, r = (sqrt(2)/6)^(1/2), alpha = r^2 = sqrt(2)/6.
    // (The exact condition x^4/2 - x^2/2 <= -x^2/4 gives alpha = 0.5: the bound is conservative.)
    let c = appendix_ellipsoid(
        &ScalarPowerModel::EXAMPLE2,
        &QuadraticCost::identity(1, 1),
        &BoxConstraints::symmetric(&[2.0], &[2.5]),
    )
    .unwrap();
    assert!(c.k[(0, 0)].abs() < 1e-15 && (c.p[(0, 0)] - 1.0).abs() < 1e-12);
    assert!(
        (c.alpha - 2f64.sqrt() / 6.0).abs() < 1e-9,
        "alpha = {}",
        c.alpha
    );
    assert!(c.alpha <= 0.5);
}

#[test]
fn linear_ellipsoid_is_bounded_by_22_only() {
    // Linear model: the decrease condition holds for all alpha; alpha = min over the
    // closed forms x_max^2/(P^-1)_ii and u_max^2/(K P^-1 K').
    let m = example1_model().unwrap();
    let cost = QuadraticCost::identity(2, 1);
    let c = appendix_ellipsoid(&m, &cost, &example1_bounds()).unwrap();
    assert!(c.alpha_decrease.is_infinite());
    let pinv = c.p.clone().try_inverse().unwrap();
    let ax = (1.0 / pinv[(0, 0)]).min(1.0 / pinv[(1, 1)]);
    let kpk = (&c.k * &pinv * c.k.transpose())[(0, 0)];
    let au = 0.25 / kpk;
    assert!((c.alpha - ax.min(au)).abs() < 1e-12);
}

#[test]
fn maximal_admissible_set_contains_the_invariant_box_and_is_invariant() {
    // O_inf is the largest admissible invariant set, so it contains the paper's box W
    // (itself admissible and invariant): every vertex of W satisfies H x <= h.
    let m = example1_model().unwrap();
    let cost = QuadraticCost::identity(2, 1);
    let d = design_terminal(
        &m,
        &cost,
        &example1_bounds(),
        &TerminalKind::MaximalAdmissible,
        None,
        None,
    )
    .unwrap();
    eprintln!("{}", d.report.verified);
    let set = d.terminal.set().unwrap().clone();
    for v in [
        [0.225, 0.225],
        [0.225, -0.225],
        [-0.225, 0.225],
        [-0.225, -0.225],
    ] {
        assert!(set.contains(&v), "vertex {v:?}");
    }
    let TerminalSet::Polytope { h, b } = &set else {
        panic!("polytope expected")
    };
    // Invariance: for each row i, max over O_inf of H_i F x <= h_i (LP) — margins >= 0.
    assert!(d.report.disturbance_margin.iter().all(|v| *v >= 0.0));
    assert!(h.nrows() >= 4 && b.len() == h.nrows());
}

#[test]
fn controllers_can_move_to_another_thread() {
    // The controller role may run on its own thread: the types are Send.
    fn is_send<T: Send>() {}
    is_send::<feasible_mpc::SuboptimalMpc<feasible_mpc::LinearModel>>();
    is_send::<feasible_mpc::SuboptimalMpc<ScalarPowerModel>>();
    is_send::<feasible_mpc::OptimalMpc>();
    is_send::<feasible_mpc::LqrController>();
}

#[test]
fn print_paper_reports() {
    // Not an assertion of numbers beyond the other tests: prints the CLI JSON (--nocapture).
    for e in [
        PaperExample::Example1,
        PaperExample::Example2,
        PaperExample::Example2Mismatch,
    ] {
        let r = terminal_set_report(e).unwrap();
        let s = serde_json::to_string(&r).unwrap();
        assert!(s.starts_with('{'));
        eprintln!("{s}");
    }
    assert!(PaperExample::from_name("example3").is_err());
}

#[test]
fn maximal_admissible_set_of_a_stable_scalar_loop_is_the_tightest_interval() {
    // x+ = 0.5 x + u, K = 0.25 (u = -Kx), F = 0.25; X = [-1, 1], U = [-0.1, 0.1]:
    // |Kx| <= 0.1 gives |x| <= 0.4, X gives |x| <= 1, and F^t shrinks both, so
    // O_inf = {|x| <= 0.4}: two rows after redundancy removal.
    use feasible_mpc::moas::maximal_output_admissible_set;
    use nalgebra::DMatrix;
    let f = DMatrix::from_element(1, 1, 0.25);
    let k = DMatrix::from_element(1, 1, 0.25);
    let b = BoxConstraints::symmetric(&[0.1], &[1.0]);
    let m = maximal_output_admissible_set(&f, &k, &b, 50).unwrap();
    let TerminalSet::Polytope { h, b: hb } = &m.set else {
        panic!()
    };
    assert_eq!(h.nrows(), 2);
    for r in 0..2 {
        assert!((hb[r] / h[(r, 0)].abs() - 0.4).abs() < 1e-12);
    }
    // Margin: max over O_inf of |F x| = 0.1, so a disturbance up to 0.3 keeps it invariant.
    assert!(
        (m.disturbance_margin[0] - 0.3).abs() < 1e-6,
        "{:?}",
        m.disturbance_margin
    );
}
