//! The controller role's step one period ahead (`[controller] compute_delay =
//! "one-period"`: predict the next state with the controller's model, then step on the
//! prediction) does not allocate on the paths that need no solver. A counting global
//! allocator counts this thread's allocations inside each `LoopController::step_ahead`;
//! the plant is the scenario's real rapier robot, with its disturbances. Steps with a
//! clarabel solve would not be counted (none happen here); the solver is not examined.
#![allow(clippy::unwrap_used, missing_docs)]

use std::path::PathBuf;

use feasible_runner::{LoopController, build_controller, build_plant, split_state};
use feasible_scenario::{ComputeDelay, load};
use feasible_testkit::count;
use feasible_vocab::StepMode;

/// Control periods stepped: 10 s at the scenario's 100 Hz, past its 3 s.
const PERIODS: u64 = 1000;

#[test]
fn the_step_one_period_ahead_does_not_allocate_without_a_solve() {
    let (v, a) = count(|| vec![1u8; 16]);
    assert_eq!((v.len(), a), (16, 1), "the counter counts");

    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/arm7/realtime-1khz.toml");
    let s = load(&path).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.controller.compute_delay, ComputeDelay::OnePeriod);
    let setup = build_controller(&s).unwrap();
    let robot = setup.frame.coords.is_robot();
    assert!(robot);
    let m = setup.frame.coords.m;
    let mut ctrl = LoopController::new(setup);
    let mut plant = build_plant(&s).unwrap();
    let dt = s.controller.dt;

    // Control 0 from the measured state (the time-0 plan; not counted), as the roles do.
    let mut state = plant.state().to_vec();
    let mut input = vec![0.0; m];
    let mut next = vec![0.0; m];
    {
        let (q, qd) = split_state(&state, robot);
        let (_, out) = ctrl.step(0, q, qd).unwrap();
        input.copy_from_slice(&out.plant_input);
    }
    let (mut counted, mut warm, mut local, mut solved, mut allocs) = (0, 0, 0, 0, 0);
    for k in 0..PERIODS {
        // Measured state k: compute control k + 1 from it and control k (the lead), then
        // apply control k for the period.
        let (q, qd) = split_state(&state, robot);
        let ((mode, iterations), a) = count(|| {
            let (report, out) = ctrl.step_ahead(k + 1, q, qd).unwrap();
            next.copy_from_slice(&out.plant_input);
            (report.mode, report.solver_iterations)
        });
        assert_ne!(mode, StepMode::Failed, "period {k}");
        if iterations == 0 {
            counted += 1;
            allocs += a;
            match mode {
                StepMode::WarmStart => warm += 1,
                StepMode::Local => local += 1,
                _ => {}
            }
        } else {
            solved += 1;
        }
        plant.advance(&input, dt).unwrap();
        input.copy_from_slice(&next);
        state.copy_from_slice(plant.state());
    }
    // Most periods need no solver (the scenario's own 3 s lockstep run: 264 local, 24
    // warm-start, 11 recomputed, 1 restarted). Here, over 10 s: 1000 of 1000 solver-free,
    // 965 local, 24 warm-start, 11 by a solver-free candidate. Making
    // `step_ahead` allocate one small `Vec` fails the test (tried, reverted).
    assert!(
        counted >= 900,
        "only {counted} solver-free steps ({solved} solved)"
    );
    assert!(
        warm >= 10 && local >= 500,
        "warm-start {warm}, local {local}"
    );
    assert_eq!(allocs, 0, "allocations in {counted} steps one period ahead");
}
