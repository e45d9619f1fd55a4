//! A NaN state through the real roles over iceoryx2: the controller role
//! refuses it and reports it (control flagged `STATE_REFUSED`, finite input, mode
//! `failed`), never passes it to the controller (the next valid state is controlled as
//! usual), and the recorder role records the refusal. The plant here is a stand-in built
//! on `PlantEndpoint` so that it can publish a state no real plant would produce; the
//! controller and the recorder are the production role functions, each on its own thread
//! with its own iceoryx2 node.
#![allow(clippy::unwrap_used, missing_docs)]

use std::path::PathBuf;

use feasible_ipc::{PlantEndpoint, RunSpec, State, control_flags, step_status};
use feasible_runner::{RunOptions, run_controller_role, run_recorder_role};

const STEPS: u64 = 6;
const BAD: u64 = 2;

fn scenario(dir: &std::path::Path) -> feasible_scenario::Scenario {
    let urdf = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../robots/planar2.urdf");
    let text = format!(
        r#"name = "refused-state"
description = "planar2 under LQR, one NaN state injected (crates/runner/tests/refused_state_roles.rs)."
duration_s = 0.12

[model]
kind = "urdf"
urdf = "{}"
target_q = [0.6, -0.8]
initial_q = [0.55, -0.75]
initial_qd = [0.0, 0.0]

[controller]
algorithm = "lqr"
dt = 0.02
Q = [100.0, 100.0, 1.0, 1.0]
R = [1.0, 1.0]

[plant]
kind = "analytic"
step_s = 0.005

[expect]
"#,
        urdf.display()
    );
    let path = dir.join("refused-state.toml");
    std::fs::write(&path, text).unwrap();
    feasible_scenario::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn a_nan_state_is_refused_by_the_controller_role_and_recorded() {
    let dir = std::env::temp_dir().join(format!("feasible-refused-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let s = scenario(&dir);
    assert_eq!(s.steps as u64, STEPS);
    let spec = RunSpec::new(&RunSpec::unique_id())
        .unwrap()
        .with_timeouts(feasible_runner::default_timeouts());
    let rrd = dir.join("run.rrd");

    let (s1, spec1) = (s.clone(), spec.clone());
    let controller = std::thread::spawn(move || run_controller_role(&s1, &spec1, None));
    let (s2, spec2, rrd2) = (s.clone(), spec.clone(), rrd.clone());
    let recorder = std::thread::spawn(move || {
        let opts = RunOptions {
            recording: Some(rrd2),
            ..RunOptions::default()
        };
        run_recorder_role(&s2, &spec2, &opts, &mut |_, _| {})
    });

    let mut ep = PlantEndpoint::create(&spec).unwrap();
    ep.wait_for_controller().unwrap();
    ep.wait_for_recorder().unwrap();
    let (q, qd) = ([0.55, -0.75], [0.0, 0.0]);
    let mut flags = Vec::new();
    for k in 0..STEPS {
        let mut st = State::robot(k, k as f64 * 0.02, &q, &qd).unwrap();
        if k == BAD {
            // What no constructor allows: a corrupt value from another process.
            st.q[0] = f64::NAN;
        }
        let c = ep.exchange(&st).unwrap();
        assert_eq!(c.seq, k);
        assert!(
            c.u().iter().all(|u| u.is_finite()),
            "step {k}: non-finite input {:?}",
            c.u()
        );
        flags.push(c.flags);
    }
    let last = State::robot(STEPS, STEPS as f64 * 0.02, &q, &qd).unwrap();
    ep.publish_state(&last).unwrap();
    ep.finish(STEPS + 1, STEPS as f64 * 0.02).unwrap();

    controller.join().unwrap().unwrap_or_else(|e| panic!("{e}"));
    let summary = recorder.join().unwrap().unwrap_or_else(|e| panic!("{e}"));

    // Only the NaN state is refused; the one after it is controlled normally (the
    // refusal did not reach the controller's state).
    for (k, f) in flags.iter().enumerate() {
        let refused = f & control_flags::STATE_REFUSED != 0;
        assert_eq!(refused, k as u64 == BAD, "step {k}: flags {f:#b}");
    }
    // The recorder saw every step, one of them `failed` (the refused one).
    assert_eq!(summary.steps, STEPS);
    assert_eq!(summary.counts.failed, 1, "{:?}", summary.counts);
    let rec = feasible_record::read_recording(&rrd).unwrap();
    let status = rec.scalar_series("/status/code").unwrap();
    assert_eq!(status.len() as u64, STEPS);
    for (k, (_, code)) in status.iter().enumerate() {
        let refused = (*code as u32) & step_status::STATE_REFUSED != 0;
        assert_eq!(refused, k as u64 == BAD, "step {k}: status {code}");
    }
    std::fs::remove_dir_all(&dir).ok();
}
