//! The robot scenarios are initially feasible: from the declared initial state,
//! the controller they declare (linearized at `q*`, zero-order hold at `dt`,
//! the declared constraints and terminal set) finds a plan reaching `W` in `N`
//! steps at step 0. A scenario whose horizon is too short for its move would
//! otherwise fail at once.

use std::path::Path;

use feasible_mpc::{BoxConstraints, ControllerKind, SuboptimalOptions, build_linear_controller};
use feasible_scenario::{ModelSpec, load};
use feasible_vocab::{StepMode, TerminalKind};

fn first_step_mode(file: &str) -> (StepMode, String) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios")
        .join(file);
    let s = match load(&path) {
        Ok(s) => s,
        Err(e) => panic!("{e}"),
    };
    let ModelSpec::Urdf(u) = &s.model else {
        panic!("{file}: robot scenario expected");
    };
    let lin = match u
        .robot
        .linearize(&u.robot.nominal_parameters(), &u.target_q, s.controller.dt)
    {
        Ok(l) => l,
        Err(e) => panic!("{file}: {e}"),
    };
    let Some(b) = s.controller_bounds(&lin.tau_gravity) else {
        panic!("{file}: bounds");
    };
    let bounds = BoxConstraints {
        u_min: b.u_min.iter().copied().collect(),
        u_max: b.u_max.iter().copied().collect(),
        x_min: b.x_min.iter().copied().collect(),
        x_max: b.x_max.iter().copied().collect(),
    };
    let terminal = &s.controller.terminal.set;
    assert_eq!(
        *terminal,
        TerminalKind::Ellipsoid,
        "{file}: unexpected terminal set"
    );
    let opts = SuboptimalOptions {
        mu: s.controller.mu,
        ..SuboptimalOptions::default()
    };
    let (mut ctrl, report) = match build_linear_controller(
        lin.a.clone(),
        lin.b.clone(),
        s.controller.q.clone(),
        s.controller.r.clone(),
        s.controller.horizon,
        bounds,
        terminal,
        ControllerKind::Suboptimal,
        opts,
    ) {
        Ok(c) => c,
        Err(e) => panic!("{file}: {e}"),
    };
    let x0: Vec<f64> = s.model.initial_state().iter().copied().collect();
    let r = match ctrl.step(&x0) {
        Ok(r) => r.clone(),
        Err(e) => panic!("{file}: {e}"),
    };
    (r.mode, format!("{report:?}"))
}

#[test]
fn planar2_reach_is_initially_feasible() {
    let (mode, report) = first_step_mode("planar2-reach.toml");
    assert!(
        matches!(mode, StepMode::Restarted | StepMode::Local),
        "{mode:?}\n{report}"
    );
}

#[test]
fn arm7_reach_push_is_initially_feasible() {
    let (mode, report) = first_step_mode("arm7-reach-push.toml");
    assert!(
        matches!(mode, StepMode::Restarted | StepMode::Local),
        "{mode:?}\n{report}"
    );
}
