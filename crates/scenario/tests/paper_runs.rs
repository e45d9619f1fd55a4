//! The paper scenarios' `[expect]` blocks hold for the real controllers
//! (`feasible-mpc`) run against the real difference-equation plants
//! (`feasible-plant`), in process. This checks that the expectations are honest
//! (neither violated nor vacuous) independently of the IPC runner.

use std::path::Path;

use feasible_mpc::{
    BoxConstraints, Controller, ControllerKind, DualModeCost, Mode, MpcProblem, QuadraticCost,
    ScalarPowerModel, SuboptimalMpc, SuboptimalOptions, Terminal, TerminalKind, TerminalSet,
    build_linear_controller,
};
use feasible_plant::Plant;
use feasible_plant::paper::{PaperModel as PlantModel, PaperPlant};
use feasible_scenario::{
    Algorithm, Constraints, FinalState, LocalLaw, ModelSpec, PlantKind, RunSummary, Scenario,
    StepMode, StepSample, SummaryBuilder, TerminalSet as WSet, load,
};
use nalgebra::DMatrix;

fn mode(m: Mode) -> StepMode {
    match m {
        Mode::Local => StepMode::Local,
        Mode::WarmStart => StepMode::WarmStart,
        Mode::Recomputed => StepMode::Recomputed,
        Mode::Restarted => StepMode::Restarted,
        Mode::Failed => StepMode::Failed,
    }
}

fn controller(s: &Scenario) -> Box<dyn Controller> {
    let c = &s.controller;
    let Constraints::Box(b) = &c.constraints else {
        panic!("paper scenarios have box constraints");
    };
    let bounds = BoxConstraints {
        u_min: b.u_min.iter().copied().collect(),
        u_max: b.u_max.iter().copied().collect(),
        x_min: b.x_min.iter().copied().collect(),
        x_max: b.x_max.iter().copied().collect(),
    };
    let opts = SuboptimalOptions {
        mu: c.mu,
        ..SuboptimalOptions::default()
    };
    match &s.model {
        ModelSpec::Linear(m) => {
            let terminal = match &c.terminal.set {
                WSet::Origin => TerminalKind::Origin,
                WSet::Ellipsoid => TerminalKind::Ellipsoid,
                WSet::OutputAdmissible => TerminalKind::MaximalAdmissible,
                WSet::Box { half_widths } => {
                    TerminalKind::Box(half_widths.iter().copied().collect())
                }
            };
            let kind = match c.algorithm {
                Algorithm::SuboptimalDual | Algorithm::SuboptimalClassical => {
                    ControllerKind::Suboptimal
                }
                Algorithm::OptimalDual | Algorithm::OptimalClassical => {
                    ControllerKind::Optimal(DualModeCost::Exact)
                }
                Algorithm::Lqr => ControllerKind::Lqr,
            };
            match build_linear_controller(
                m.a.clone(),
                m.b.clone(),
                c.q.clone(),
                c.r.clone(),
                c.horizon,
                bounds,
                &terminal,
                kind,
                opts,
            ) {
                Ok((ctrl, _)) => ctrl,
                Err(e) => panic!("{}: {e}", s.name),
            }
        }
        ModelSpec::Paper(_) => {
            let WSet::Box { half_widths } = &c.terminal.set else {
                panic!("Example 2 uses a box W");
            };
            assert_eq!(c.terminal.local_law, LocalLaw::Zero);
            let cost = match QuadraticCost::new(c.q.clone(), c.r.clone()) {
                Ok(cost) => cost,
                Err(e) => panic!("{e}"),
            };
            let problem = MpcProblem {
                model: ScalarPowerModel::EXAMPLE2,
                cost,
                bounds,
                terminal: Terminal::Set {
                    set: TerminalSet::symmetric_box(half_widths.as_slice()),
                    k: DMatrix::zeros(1, 1),
                },
                horizon: c.horizon,
            };
            match SuboptimalMpc::new_nonlinear(problem, opts) {
                Ok(ctrl) => Box::new(ctrl),
                Err(e) => panic!("{e}"),
            }
        }
        ModelSpec::Urdf(_) => panic!("not a paper scenario"),
    }
}

fn plant(s: &Scenario) -> PaperPlant {
    let model = match (&s.model, s.plant.kind) {
        (ModelSpec::Linear(m), PlantKind::Linear) => match &s.plant.linear {
            Some((a, b)) => PlantModel::Linear {
                a: a.clone(),
                b: b.clone(),
            },
            None => PlantModel::Linear {
                a: m.a.clone(),
                b: m.b.clone(),
            },
        },
        (_, PlantKind::Example2) => PlantModel::Example2,
        (_, PlantKind::Example2Mismatch) => PlantModel::Example2Mismatch,
        _ => panic!("not a paper plant"),
    };
    let x0: Vec<f64> = s.model.initial_state().iter().copied().collect();
    let dir = s.path.parent().unwrap_or(Path::new("."));
    match PaperPlant::new(model, &x0, &s.plant.disturbance, dir) {
        Ok(p) => p,
        Err(e) => panic!("{e}"),
    }
}

fn in_w(s: &Scenario, x: &[f64]) -> bool {
    match &s.controller.terminal.set {
        WSet::Box { half_widths } => x.iter().zip(half_widths.iter()).all(|(x, w)| x.abs() <= *w),
        // W = {0}: "reached" within rounding.
        WSet::Origin => x.iter().all(|x| x.abs() <= 1e-9),
        _ => false,
    }
}

fn run(name: &str) -> (Scenario, RunSummary, Vec<String>) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios/paper")
        .join(format!("{name}.toml"));
    let s = match load(&path) {
        Ok(s) => s,
        Err(e) => panic!("{e}"),
    };
    let Some(bounds) = s.controller_bounds(&[]) else {
        panic!("box bounds");
    };
    let mut ctrl = controller(&s);
    let mut plant = plant(&s);
    let mut builder = SummaryBuilder::new(&s);
    let mut trace = Vec::new();
    for k in 0..s.steps {
        let x = plant.state().to_vec();
        let r = match ctrl.step(&x) {
            Ok(r) => r.clone(),
            Err(e) => panic!("{name}: step {k}: {e}"),
        };
        trace.push(format!(
            "k={k} x={x:.4?} {} u={:.4?}",
            r.mode.word(),
            r.control
        ));
        builder.push(&StepSample {
            t_s: k as f64 * s.controller.dt,
            mode: mode(r.mode),
            in_terminal_set: in_w(&s, &x),
            state_violation: bounds.state_violation(&x),
            input_violation: bounds.input_violation(&r.control),
            certificate_ok: r.certificate,
            solve_time_us: r.solver_time_s * 1e6,
        });
        if let Err(e) = plant.advance(&r.control, s.controller.dt) {
            panic!("{name}: plant at {k}: {e}");
        }
    }
    let x = plant.state().to_vec();
    let summary = builder.finish(
        &FinalState {
            t_s: s.steps as f64 * s.controller.dt,
            norm: x.iter().map(|v| v * v).sum::<f64>().sqrt(),
            state_violation: bounds.state_violation(&x),
            in_terminal_set: in_w(&s, &x),
        },
        None,
    );
    (s, summary, trace)
}

fn check(name: &str) -> RunSummary {
    let (s, summary, trace) = run(name);
    let outcome = s.expect.evaluate(&summary);
    assert!(
        outcome.passed,
        "{name}: {:?}\n{}\n{}",
        outcome.failed,
        serde_json::to_string_pretty(&summary).unwrap_or_default(),
        trace.join("\n")
    );
    eprintln!(
        "{name}: entered W at {:?} s, failures at {:?}, counts {:?}, final |x| = {:.3e}",
        summary.entered_terminal_set_at_s,
        summary.failure_times_s,
        summary.counts,
        summary.final_state_norm
    );
    summary
}

#[test]
fn example1_classical_optimal_meets_its_expectations() {
    check("example1-classical-optimal");
}

#[test]
fn example1_classical_suboptimal_meets_its_expectations() {
    let s = check("example1-classical-suboptimal");
    // Nominal Algorithm 1: the initial plan (k = 0) then the warm start every step.
    assert_eq!(s.counts.warm_start, 19);
}

#[test]
fn example1_dual_optimal_meets_its_expectations() {
    let s = check("example1-dual-optimal");
    assert!(s.entered_terminal_set_at_s.is_some_and(|t| t <= 3.0));
}

#[test]
fn example1_dual_suboptimal_meets_its_expectations() {
    let s = check("example1-dual-suboptimal");
    assert!(s.entered_terminal_set_at_s.is_some_and(|t| t <= 3.0));
}

#[test]
fn example2_disturbance_meets_its_expectations() {
    check("example2-disturbance");
}

#[test]
fn example2_mismatch_meets_its_expectations() {
    let s = check("example2-mismatch");
    // The paper: the algorithm fails at time 10 (and only then) and recovers.
    assert_eq!(s.failure_times_s, vec![10.0]);
}
