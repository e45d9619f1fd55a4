//! Recompute paths: a disturbance breaks the warm start, the controller recomputes (conic
//! problem for the linear model, SQP for the same model treated as nonlinear), and every
//! accepted plan passes the checks.
#![allow(clippy::unwrap_used, missing_docs)]

use feasible_mpc::examples::example1_bounds;
use feasible_mpc::examples::{example1_model, example1_problem};
use feasible_mpc::{
    Controller, PredictionModel, QuadraticCost, StepReport, SuboptimalMpc, SuboptimalOptions,
    design_terminal,
};
use feasible_vocab::{StepMode, TerminalKind};

fn run(
    ctrl: &mut dyn Controller,
    pulse_at: usize,
    pulse: [f64; 2],
    steps: usize,
) -> Vec<StepReport> {
    let model = example1_model().unwrap();
    let mut x = vec![1.0, 1.0];
    let mut out = Vec::new();
    for k in 0..steps {
        let r = ctrl.step(&x).unwrap().clone();
        let mut next = vec![0.0; 2];
        model.step(&x, &r.control, &mut next);
        if k + 1 == pulse_at {
            next[0] += pulse[0];
            next[1] += pulse[1];
        }
        x = next;
        out.push(r);
    }
    out
}

fn check(name: &str, rs: &[StepReport], pulse_at: usize) {
    let modes: Vec<&str> = rs.iter().map(|r| r.mode.as_str()).collect();
    eprintln!("{name}: {modes:?}");
    for r in rs {
        assert!(r.mode != StepMode::Failed, "{name}: failed at {}", r.k);
        assert!(
            r.violation <= 1e-7,
            "{name}: violation {} at {}",
            r.violation,
            r.k
        );
        if r.mode == StepMode::Recomputed || r.mode == StepMode::WarmStart {
            // A recomputed plan meets the decrease, like a warm start.
            assert!(r.certificate, "{name}: certificate at {}", r.k);
        }
    }
    // The pulse makes the warm start fail at that step.
    assert!(
        matches!(
            rs[pulse_at].mode,
            StepMode::Recomputed | StepMode::Restarted
        ),
        "{name}: mode at the pulse {:?}",
        rs[pulse_at].mode
    );
    let last = rs.last().unwrap();
    assert!(last.predicted[0].abs() < 1e-6 && last.predicted[1].abs() < 1e-6);
}

#[test]
fn pulse_triggers_conic_recompute() {
    // Candidates off: the plain algorithm goes from the failed warm start to clarabel.
    let opts = SuboptimalOptions {
        mu: 0.5,
        candidates: false,
        ..SuboptimalOptions::default()
    };
    for dual in [false, true] {
        let mut c =
            SuboptimalMpc::new_linear(example1_problem(dual).unwrap(), opts.clone()).unwrap();
        let rs = run(&mut c, 2, [-0.05, 0.03], 40);
        check(
            if dual {
                "conic dual"
            } else {
                "conic classical"
            },
            &rs,
            2,
        );
        // A small pulse leaves a plan meeting the decrease: recomputed, not restarted.
        assert_eq!(rs[2].mode, StepMode::Recomputed);
        assert!(rs[2].solver_iterations > 0, "clarabel ran");
    }
}

#[test]
fn pulse_is_absorbed_by_the_corrected_shift() {
    // Candidates on (the default), dual-mode: after the pulse the shifted plan fails, and
    // C1 (shifted plan plus the local law on the deviation from the previous prediction)
    // is tried before any solver. Where no input saturates, the deviation of C1's
    // prediction from the previous one obeys e_{j+1} = (A - BK) e_j (linear model, u_j =
    // v_j - K e_j): checked at stage 1 against the previous step's prediction.
    let opts = SuboptimalOptions {
        mu: 0.5,
        ..SuboptimalOptions::default()
    };
    let p = example1_problem(true).unwrap();
    let k_gain = match &p.terminal {
        feasible_mpc::Terminal::Set { k, .. } => k.clone(),
        feasible_mpc::Terminal::Origin => unreachable!("dual-mode problem"),
    };
    let (a, b) = (p.model.a().clone(), p.model.b().clone());
    let mut c = SuboptimalMpc::new_linear(p, opts).unwrap();
    let rs = run(&mut c, 2, [-0.05, 0.03], 40);
    check("candidates dual", &rs, 2);
    let r = &rs[2];
    assert_eq!(r.mode, StepMode::Recomputed);
    assert_eq!(r.solver_iterations, 0, "no solver ran");
    assert!(r.certificate);
    let prev = &rs[1].predicted;
    let e0 = nalgebra::DVector::from_iterator(2, (0..2).map(|i| r.predicted[i] - prev[2 + i]));
    let e1 = nalgebra::DVector::from_iterator(2, (0..2).map(|i| r.predicted[2 + i] - prev[4 + i]));
    let u_ok = r.plan[0].abs() < 0.5 - 1e-9;
    if u_ok {
        let expect = (&a - &b * &k_gain) * &e0;
        assert!((e1 - expect).amax() < 1e-12, "C1 deviation dynamics");
    }
}

#[test]
fn pulse_triggers_sqp_recompute_on_linear_model() {
    // The SQP path on a linear model (its linearisation is exact, so it must succeed too);
    // candidates off so that the SQP search itself is exercised at the pulse.
    let opts = SuboptimalOptions {
        mu: 0.5,
        candidates: false,
        ..SuboptimalOptions::default()
    };
    let mut c = SuboptimalMpc::new_nonlinear(example1_problem(true).unwrap(), opts).unwrap();
    let rs = run(&mut c, 2, [-0.05, 0.03], 40);
    check("sqp dual", &rs, 2);
    assert!(rs[2].solver_iterations > 0, "the SQP search ran");
}

#[test]
fn ellipsoid_terminal_set_closed_loop() {
    // Algorithm 2 with the Appendix ellipsoid instead of the paper's box, via SQP and conic.
    let model = example1_model().unwrap();
    let cost = QuadraticCost::identity(2, 1);
    let d = design_terminal(
        &model,
        &cost,
        &example1_bounds(),
        &TerminalKind::Ellipsoid,
        None,
        None,
    )
    .unwrap();
    let mut p = example1_problem(true).unwrap();
    p.terminal = d.terminal;
    let opts = SuboptimalOptions {
        mu: 0.5,
        ..SuboptimalOptions::default()
    };
    let mut conic = SuboptimalMpc::new_linear(p.clone(), opts.clone()).unwrap();
    let mut sqp = SuboptimalMpc::new_nonlinear(p, opts).unwrap();
    check("conic ellipsoid", &run(&mut conic, 2, [-0.05, 0.03], 40), 2);
    check("sqp ellipsoid", &run(&mut sqp, 2, [-0.05, 0.03], 40), 2);
}
