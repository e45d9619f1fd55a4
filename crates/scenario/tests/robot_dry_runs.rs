//! In-process dry runs of the robot scenarios (robot plant, linear suboptimal
//! controller on the model linearized at `q*`), printing the summary their
//! `[expect]` blocks are judged on and asserting that the blocks pass.
//! Both runs take well under a second in the test profile; run with
//! `-- --nocapture` to see the summaries when tuning the expectations. The real
//! runner (sim-loop over iceoryx2) is the reference; this is a development aid
//! that keeps the expectations honest.

use std::path::Path;

use feasible_mpc::{
    BoxConstraints, ControllerKind, Mode, SuboptimalOptions, TerminalKind, build_linear_controller,
};
use feasible_plant::{AnalyticPlant, Plant, PlantConfig, RapierPlant};
use feasible_scenario::{
    FinalState, ModelSpec, RunSummary, StepMode, StepSample, SummaryBuilder, TerminalSet, load,
};

fn mode(m: Mode) -> StepMode {
    match m {
        Mode::Local => StepMode::Local,
        Mode::WarmStart => StepMode::WarmStart,
        Mode::Recomputed => StepMode::Recomputed,
        Mode::Restarted => StepMode::Restarted,
        Mode::Failed => StepMode::Failed,
    }
}

/// Which plant to run against (the scenario's, or the analytic one where rapier
/// cannot build the robot yet).
#[derive(Clone, Copy)]
enum Engine {
    Rapier,
    Analytic,
}

fn dry_run(file: &str, engine: Engine) -> RunSummary {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios")
        .join(file);
    let s = load(&path).unwrap_or_else(|e| panic!("{e}"));
    let ModelSpec::Urdf(u) = &s.model else {
        panic!("{file}: robot scenario expected");
    };
    let dt = s.controller.dt;
    let lin = u
        .robot
        .linearize(&u.robot.nominal_parameters(), &u.target_q, dt)
        .unwrap_or_else(|e| panic!("{e}"));
    let b = s
        .controller_bounds(&lin.tau_gravity)
        .unwrap_or_else(|| panic!("bounds"));
    let bounds = BoxConstraints {
        u_min: b.u_min.iter().copied().collect(),
        u_max: b.u_max.iter().copied().collect(),
        x_min: b.x_min.iter().copied().collect(),
        x_max: b.x_max.iter().copied().collect(),
    };
    assert_eq!(s.controller.terminal.set, TerminalSet::Ellipsoid);
    let (mut ctrl, report) = build_linear_controller(
        lin.a.clone(),
        lin.b.clone(),
        s.controller.q.clone(),
        s.controller.r.clone(),
        s.controller.horizon,
        bounds,
        &TerminalKind::Ellipsoid,
        ControllerKind::Suboptimal,
        SuboptimalOptions {
            mu: s.controller.mu,
            ..SuboptimalOptions::default()
        },
    )
    .unwrap_or_else(|e| panic!("{e}"));
    eprintln!("{file}: terminal set {report:?}");
    let config = PlantConfig {
        step_s: s.plant.step_s,
        disturbances: s.plant.disturbance.clone(),
        schedules: s.plant.schedule.clone(),
        base_dir: path.parent().unwrap_or(Path::new(".")).to_path_buf(),
        ..PlantConfig::default()
    };
    let mut plant: Box<dyn Plant> = match engine {
        Engine::Rapier => Box::new(
            RapierPlant::new(&u.robot, &config, &u.initial_q, &u.initial_qd)
                .unwrap_or_else(|e| panic!("{e}")),
        ),
        Engine::Analytic => Box::new(
            AnalyticPlant::new(&u.robot, &config, &u.initial_q, &u.initial_qd)
                .unwrap_or_else(|e| panic!("{e}")),
        ),
    };
    let dof = u.target_q.len();
    let to_x = |state: &[f64]| -> Vec<f64> {
        (0..2 * dof)
            .map(|i| {
                if i < dof {
                    state[i] - u.target_q[i]
                } else {
                    state[i]
                }
            })
            .collect()
    };
    let mut builder = SummaryBuilder::new(&s);
    let mut tau = vec![0.0; dof];
    let mut x = to_x(plant.state());
    for k in 0..s.steps {
        let r = ctrl.step(&x).unwrap_or_else(|e| panic!("{k}: {e}")).clone();
        if k % 25 == 0 {
            eprintln!(
                "k={k:4} |x|={:.4} {} phi={:.4}",
                x.iter().map(|v| v * v).sum::<f64>().sqrt(),
                r.mode.word(),
                r.phi
            );
        }
        builder.push(&StepSample {
            t_s: k as f64 * dt,
            mode: mode(r.mode),
            // Dual mode: the controller applies h_L exactly when x is in W.
            in_terminal_set: r.mode == Mode::Local,
            state_violation: b.state_violation(&x),
            input_violation: b.input_violation(&r.control),
            certificate_ok: r.certificate,
            solve_time_us: r.solver_time_s * 1e6,
        });
        for ((t, u_i), g) in tau.iter_mut().zip(&r.control).zip(&lin.tau_gravity) {
            *t = u_i + g;
        }
        plant
            .advance(&tau, dt)
            .unwrap_or_else(|e| panic!("plant at {k}: {e}"));
        x = to_x(plant.state());
    }
    let summary = builder.finish(
        &FinalState {
            t_s: s.steps as f64 * dt,
            norm: x.iter().map(|v| v * v).sum::<f64>().sqrt(),
            state_violation: b.state_violation(&x),
            in_terminal_set: false,
        },
        None,
    );
    let outcome = s.expect.evaluate(&summary);
    eprintln!(
        "{file}: {}\nexpectations: {outcome:?}",
        serde_json::to_string_pretty(&summary).unwrap_or_default()
    );
    assert!(outcome.passed, "{file}: {:?}", outcome.failed);
    summary
}

#[test]
fn planar2_reach_dry_run() {
    dry_run("planar2-reach.toml", Engine::Rapier);
}

#[test]
fn arm7_reach_push_dry_run() {
    // The rapier plant rejects arm7 with the gripper locked ("joint `finger_right`: moving
    // joint without a coordinate": the mimic follower of a locked leader), so this runs
    // the analytic plant until that is fixed in feasible-plant.
    dry_run("arm7-reach-push.toml", Engine::Analytic);
}
