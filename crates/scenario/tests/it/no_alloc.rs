//! What the runner calls at every control step allocates nothing: the active target
//! (`ReferenceSpec::target_at`, waypoints and trajectory) and the summary's pushes
//! (`SummaryBuilder::push`, `push_tracking`, `push_model_error`, their buffers reserved
//! for the scenario's steps).

use std::path::PathBuf;

use feasible_scenario::{
    OutsideLimits, ReferenceSpec, StepSample, SummaryBuilder, Trajectory, Waypoint,
};
use feasible_testkit::count;
use feasible_vocab::StepMode;

fn waypoints() -> ReferenceSpec {
    ReferenceSpec {
        declared: true,
        tolerance: 0.01,
        outside_limits: OutsideLimits::Refuse,
        waypoints: vec![
            Waypoint {
                q: vec![0.6, -0.6],
                at_s: 0.0,
            },
            Waypoint {
                q: vec![-0.6, 0.6],
                at_s: 1.0,
            },
        ],
        trajectory: None,
    }
}

#[test]
fn target_at_does_not_allocate() {
    let trajectory = ReferenceSpec {
        waypoints: Vec::new(),
        trajectory: Some(Trajectory {
            file: PathBuf::from("t.csv"),
            t: vec![0.0, 1.0, 2.0],
            q: vec![vec![0.0, 0.0], vec![1.0, 1.0], vec![0.0, 2.0]],
        }),
        ..waypoints()
    };
    let mut out = [0.0; 2];
    for r in [waypoints(), trajectory] {
        let ((), made) = count(|| {
            for k in 0..300 {
                r.target_at(f64::from(k) * 0.01, &mut out);
            }
        });
        assert_eq!(made, 0);
    }
}

#[test]
fn the_summary_pushes_do_not_allocate_within_the_reserved_steps() {
    let steps = 200;
    let mut b = SummaryBuilder::with_names("s", "rapier", None, steps).with_reference(&waypoints());
    let q = [0.5, -0.5];
    let qd = [0.0, 0.0];
    let target = [0.6, -0.6];
    let ((), made) = count(|| {
        for k in 0..steps {
            let t_s = k as f64 * 0.01;
            b.push(&StepSample {
                t_s,
                mode: StepMode::WarmStart,
                in_terminal_set: false,
                state_violation: 0.0,
                input_violation: 0.0,
                certificate_ok: true,
                solve_time_us: 10.0,
                over_budget: false,
                fallback_solve: false,
            });
            b.push_tracking(t_s, &q, &qd, &target);
            b.push_model_error(1e-3);
        }
    });
    assert_eq!(made, 0);
}
