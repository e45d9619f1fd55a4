//! Property (Section IV): in the nominal case (model = plant, no disturbance) the shifted
//! plan closed by h_L is feasible and gives phi_k = phi_{k-1} - L_{k-1}, so with any
//! mu in (0, 1] the warm start is accepted at every step after the first (or the state is
//! in W and the local law applies) and the certificate phi_k <= phi_{k-1} - mu L_{k-1} holds.
#![allow(clippy::unwrap_used, missing_docs)]

use feasible_mpc::lqr::dlqr;
use feasible_mpc::{
    BoxConstraints, Controller, LinearModel, MpcProblem, PredictionModel, QuadraticCost,
    SuboptimalMpc, SuboptimalOptions, design_terminal,
};
use feasible_vocab::{StepMode, TerminalKind};
use proptest::prelude::*;

fn system() -> impl Strategy<Value = (usize, Vec<f64>, Vec<f64>, Vec<f64>, f64, u8)> {
    (2usize..=3).prop_flat_map(|n| {
        (
            Just(n),
            proptest::collection::vec(-1.3f64..1.3, n * n),
            proptest::collection::vec(-1.0f64..1.0, n),
            proptest::collection::vec(-0.6f64..0.6, n),
            0.05f64..=1.0,
            0u8..3,
        )
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn nominal_warm_start_always_accepted((n, a, b, x0, mu, term) in system()) {
        let model = LinearModel::from_rows(n, 1, &a, &b).unwrap();
        let cost = QuadraticCost::identity(n, 1);
        prop_assume!(dlqr(model.a(), model.b(), cost.q(), cost.r()).is_ok());
        let bounds = BoxConstraints::symmetric(&[2.0], &vec![3.0; n]);
        let kind = match term {
            0 => TerminalKind::Origin,
            1 => TerminalKind::Ellipsoid,
            _ => TerminalKind::MaximalAdmissible,
        };
        let design = design_terminal(&model, &cost, &bounds, &kind, None, None);
        prop_assume!(design.is_ok());
        let problem = MpcProblem {
            model: model.clone(),
            cost,
            bounds,
            terminal: design.unwrap().terminal,
            horizon: 6,
        };
        let opts = SuboptimalOptions { mu, ..SuboptimalOptions::default() };
        let mut ctrl = SuboptimalMpc::new_linear(problem, opts).unwrap();
        let mut x = x0.clone();
        let first = ctrl.step(&x).unwrap();
        // x0 must lie in the region of attraction (random draws may not).
        prop_assume!(first.mode != StepMode::Failed);
        let mut u = first.control.clone();
        let mut next = vec![0.0; n];
        for _ in 0..15 {
            model.step(&x, &u, &mut next);
            x.copy_from_slice(&next);
            let r = ctrl.step(&x).unwrap();
            prop_assert!(matches!(r.mode, StepMode::WarmStart | StepMode::Local), "k={} mode {:?}", r.k, r.mode);
            prop_assert!(r.certificate, "k={}: phi {} > phi_prev {} - mu L {}", r.k, r.phi, r.phi_prev, r.mu_l);
            prop_assert!(r.phi <= r.phi_prev - r.mu_l + 1e-9 * (1.0 + r.phi_prev));
            u.copy_from_slice(&r.control);
        }
    }
}
