//! Faults of a real run, through the real `sim-loop` binary and its three role processes:
//!
//! * the controller SIGKILLed mid-run in real-time mode: the plant applies its safe
//!   fallback within `max_stale_periods + 1` control periods of the last control it
//!   received, counted in steps by the plant's own clock, keeps its clock to the end,
//!   and the run ends with exit 3 and an error naming the controller; the recording is
//!   complete and decodes;
//! * the recorder SIGKILLed: control runs to the end, the loss is reported on stderr and
//!   in the summary (`recorder_lost`), exit 3;
//! * every role of a run SIGKILLed: the next run with the same run id removes the
//!   leftover shared memory and succeeds;
//! * not a fault, but only real processes in real time show it: a control computed one
//!   period ahead (`compute_delay = "one-period"`) is applied in its own period, not at
//!   once (a mutation of the plant endpoint that delivers it early fails this test with
//!   198 of 200 inputs wrong).
//!
//! Nothing here asserts a speed: rates are slow (plant 200 Hz, control 50 Hz) and every
//! wall-clock figure is a generous cap on how long we wait, never a pass criterion.

use std::path::{Path, PathBuf};
use std::time::Duration;

use crate::common::*;

/// Cap for any single run (generous: a loaded 2-core machine).
const RUN_CAP: Duration = Duration::from_secs(180);
/// Cap for a run to get going.
const START_CAP: Duration = Duration::from_secs(90);
/// `step_status::FALLBACK`.
const FALLBACK_BIT: u32 = 1 << 3;

/// planar2 on the analytic plant at 200 Hz, LQR at 50 Hz (cheap in debug builds), a
/// `[realtime]` section holding a stale control for one period, then braking.
fn planar2_realtime(dir: &Path, name: &str, duration_s: f64) -> PathBuf {
    planar2_analytic_scenario(
        dir,
        name,
        (
            "planar2 holding q* under LQR; real-time fault tests (tests/realtime_faults.rs).",
            duration_s,
        ),
        [0.55, -0.75],
        &lqr_controller(""),
        HOLD_THEN_BRAKE,
    )
}

/// The `[controller]` body of the LQR tests here (50 Hz), with `extra` lines.
fn lqr_controller(extra: &str) -> String {
    format!("algorithm = \"lqr\"\ndt = 0.02\n{extra}Q = [100.0, 100.0, 1.0, 1.0]\nR = [1.0, 1.0]\n")
}

/// The `[realtime]` body: a stale control held for one period, then the brake.
const HOLD_THEN_BRAKE: &str = r#"max_stale_periods = 1
fallback = "gravity-damping"
damping = 2.0
deadline_fraction = 0.5
"#;

#[test]
fn killed_controller_in_real_time_brings_the_fallback_within_two_periods() {
    let _turn = crate::turn(module_path!());
    let dir = scratch("rt-kill-controller");
    // 6 s of simulated time = 300 control periods of 20 ms, 4 plant steps each.
    let scenario = planar2_realtime(&dir, "rt-kill-controller", 6.0);
    let files = RunFiles::in_dir(&dir, "run");
    let run_id = unique_run_id("rtkc");
    let mut run = start_sim_loop(&scenario, &["--realtime", "--run-id", &run_id], &files);
    let controller =
        wait_role_running(&mut run, &run_id, "controller", &files.trace, 10, START_CAP);
    kill9(controller);
    let out = run.wait_capped(RUN_CAP);
    eprintln!("{}", out.describe());

    assert!(!out.timed_out, "{}", out.describe());
    assert_eq!(out.code, Some(3), "{}", out.describe());
    assert!(!out.stderr.contains("panicked"), "{}", out.describe());
    let last = out
        .stderr_lines()
        .last()
        .map(|l| (*l).to_owned())
        .unwrap_or_default();
    assert!(
        last.starts_with("sim-loop: ") && last.contains("controller"),
        "final line does not name the controller: {last}"
    );
    assert!(
        out.stderr.contains("the controller was lost"),
        "the plant does not report the lost controller:\n{}",
        out.stderr
    );

    // The plant's own counts (its clock: control periods).
    let summary = read_json(&files.summary);
    let steps = u64_of(&summary, "steps");
    // 6 s / 20 ms: the plant kept its clock to the end of the scenario.
    assert_eq!(steps, 300, "{summary}");
    let max_stale = u64_of(&summary, "max_stale_periods");
    assert_eq!(max_stale, 1);
    let last_control = u64_of(&summary, "last_control_seq");
    assert!(last_control < steps, "{summary}");
    let fallback_steps = u64_of(&summary, "fallback_steps");
    // From period last_control + max_stale + 1 on, every period is on the fallback:
    // at least that many fallback periods (more if the controller was ever late before).
    let bound = last_control + max_stale + 1;
    assert!(
        bound - last_control <= 2,
        "the declared bound is two periods"
    );
    assert!(
        fallback_steps >= steps - bound,
        "fallback in {fallback_steps} periods, expected every period from {bound} to {steps}: {summary}"
    );
    assert!(
        summary["controller_lost_at_step"].as_u64().is_some(),
        "{summary}"
    );

    // The recording is complete, decodes, and flags the fallback in every step from the
    // bound to the end (status bit FALLBACK).
    let rec = feasible_record::read_recording(&files.rrd).expect("read the recording");
    assert!(rec.complete, "recording incomplete: {:?}", rec.decode_error);
    let status = rec
        .scalar_series("/status/code")
        .unwrap_or_else(|| panic!("no /status/code in {:?}", rec.entities.keys()));
    assert_eq!(status.len() as u64, steps, "one status per step");
    let flagged: Vec<u64> = status
        .iter()
        .enumerate()
        .filter(|(_, (_, c))| (*c as u32) & FALLBACK_BIT != 0)
        .map(|(k, _)| k as u64)
        .collect();
    assert_eq!(flagged.len() as u64, fallback_steps, "recording vs summary");
    for k in bound..steps {
        assert!(
            flagged.binary_search(&k).is_ok(),
            "step {k} (>= {bound}) is not flagged fallback; flagged: {flagged:?}"
        );
    }
    // No controller decided the steps after its last control: they are recorded with the
    // mode `missing`, not `failed` (the controller's "no feasible plan"). From
    // last_control + 2 on (the controller publishes diagnostics k + 1 before control
    // k + 1, so step last_control + 1 may have its diagnostics).
    let modes = rec
        .modes()
        .unwrap_or_else(|| panic!("no /mode/code, /mode/text in {:?}", rec.entities.keys()));
    for k in last_control + 2..steps {
        let mode = modes
            .iter()
            .find(|(s, _)| *s == k as i64)
            .map(|(_, m)| m.as_str());
        assert_eq!(mode, Some("missing"), "step {k}");
    }
    assert_eq!(
        u64_of(&summary["counts"], "failed"),
        0,
        "LQR never fails; uncontrolled steps are `missing`: {summary}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn killed_recorder_lets_control_finish_and_reports_the_loss() {
    let _turn = crate::turn(module_path!());
    let dir = scratch("rt-kill-recorder");
    // Lockstep: the recorder is off the control path in either mode; lockstep keeps
    // this test independent of the machine's load.
    let scenario = planar2_realtime(&dir, "rt-kill-recorder", 20.0);
    let files = RunFiles::in_dir(&dir, "run");
    let run_id = unique_run_id("rtkr");
    let mut run = start_sim_loop(&scenario, &["--run-id", &run_id], &files);
    let recorder = wait_role_running(&mut run, &run_id, "recorder", &files.trace, 5, START_CAP);
    kill9(recorder);
    let out = run.wait_capped(RUN_CAP);
    eprintln!("{}", out.describe());
    assert!(!out.timed_out, "{}", out.describe());
    assert_eq!(out.code, Some(3), "{}", out.describe());
    assert!(
        out.stderr.contains("the recorder was lost") && out.stderr.contains("ran to the end"),
        "{}",
        out.describe()
    );
    // 20 s / 20 ms = 1000 steps: the controller answered every one (its trace).
    assert_eq!(trace_lines(&files.trace), 1000, "{}", out.describe());
    let summary = read_json(&files.summary);
    assert_eq!(
        summary["recorder_lost"],
        serde_json::Value::Bool(true),
        "{summary}"
    );
    assert_eq!(u64_of(&summary, "steps"), 1000, "{summary}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn leftover_shared_memory_of_a_killed_run_is_cleaned_by_the_next() {
    let _turn = crate::turn(module_path!());
    let dir = scratch("rt-leftover");
    let long = planar2_realtime(&dir, "rt-leftover", 2000.0);
    let short = planar2_realtime(&dir, "rt-leftover-next", 0.4);
    let files = RunFiles::in_dir(&dir, "killed");
    let run_id = unique_run_id("rtlo");
    let args = [
        long.to_str().expect("utf-8"),
        "--run-id",
        &run_id,
        "--record",
        files.rrd.to_str().expect("utf-8"),
        "--trace",
        files.trace.to_str().expect("utf-8"),
    ];
    let mut run = start(SIM_LOOP, &args, &repo());
    wait_role_running(&mut run, &run_id, "plant", &files.trace, 5, START_CAP);
    // Stop the supervisor (so it cannot react), SIGKILL every role, then the supervisor. Killing
    // the supervisor first would let the roles' parent-death signal (SIGTERM) reach them
    // before their SIGKILL, and a role that gets it cleans up after itself.
    let stopped = std::process::Command::new("kill")
        .args(["-STOP", &run.pid().to_string()])
        .status()
        .expect("run kill -STOP");
    assert!(stopped.success());
    for pid in role_pids(&run_id, None) {
        kill9(pid);
    }
    kill9(run.pid());
    let _ = run.wait_capped(Duration::from_secs(10));
    let spec = feasible_ipc::RunSpec::new(&run_id).expect("run id");
    let before = feasible_ipc::run_residue(&spec).expect("residue");
    assert!(
        !before.nodes.is_empty(),
        "the killed run left no node behind (nothing to clean): {before:?}"
    );
    assert!(before.nodes.iter().all(|(_, alive)| !alive), "{before:?}");

    let next = RunFiles::in_dir(&dir, "next");
    let args = [
        short.to_str().expect("utf-8"),
        "--run-id",
        &run_id,
        "--record",
        next.rrd.to_str().expect("utf-8"),
        "--summary-json",
        next.summary.to_str().expect("utf-8"),
    ];
    let out = run_capped(SIM_LOOP, &args, &repo(), RUN_CAP);
    eprintln!("{}", out.describe());
    assert_eq!(out.code, Some(0), "{}", out.describe());
    // The message "removed the shared memory of N dead iceoryx2 node(s)" is usually on
    // stderr, but not asserted: a sim-loop started at the same moment by another test of
    // this binary cleans every dead node it lists and may remove these first. The residue
    // check below is what must hold either way.
    // 0.4 s / 20 ms.
    assert_eq!(u64_of(&read_json(&next.summary), "steps"), 20);
    let after = feasible_ipc::run_residue(&spec).expect("residue");
    assert!(after.is_empty(), "residue after the second run: {after:?}");
    std::fs::remove_dir_all(&dir).ok();
}

/// `[controller] compute_delay = "one-period"` in real time, three real processes: the
/// controller sends control `k + 1` while period `k` runs, and the plant must keep it and
/// apply it in period `k + 1`, not at once. The recording's applied input of each period
/// (what the plant says it applied, read back from its next state) is compared with the
/// control the controller planned for that period (the trace). LQR from a displaced start,
/// so successive controls differ: a control applied a period early would show in every
/// period of the transient. Periods whose control never came in time (held or fallback,
/// `deadline_misses - late_controls` of them, timing-dependent) may differ; no others.
#[test]
fn a_control_computed_a_period_ahead_is_applied_in_its_own_period() {
    let _turn = crate::turn(module_path!());
    let dir = scratch("rt-one-period");
    let scenario = planar2_analytic_scenario(
        &dir,
        "rt-one-period",
        (
            "planar2 under LQR one period ahead, real time (tests/realtime_faults.rs).",
            2.0,
        ),
        [0.45, -0.6],
        &lqr_controller("compute_delay = \"one-period\"\n"),
        HOLD_THEN_BRAKE,
    );
    let files = RunFiles::in_dir(&dir, "run");
    let run_id = unique_run_id("rt1p");
    let out = start_sim_loop(&scenario, &["--realtime", "--run-id", &run_id], &files)
        .wait_capped(RUN_CAP);
    assert!(!out.timed_out, "{}", out.describe());
    assert_eq!(out.code, Some(0), "{}", out.describe());

    let summary = read_json(&files.summary);
    // 2 s / 20 ms.
    let steps = u64_of(&summary, "steps");
    assert_eq!(steps, 100, "{summary}");
    let unanswered = u64_of(&summary, "deadline_misses") - u64_of(&summary, "late_controls");
    // The trace by period. In real time the controller answers the newest state it sees:
    // if it wakes late and skips a state, that period's control is never made, and the
    // period is a deadline miss (seen once in CI: control 54 of 100 absent, 1 miss).
    let mut trace: Vec<Option<serde_json::Value>> = vec![None; steps as usize];
    for row in read_jsonl(&files.trace) {
        let k = row["k"].as_u64().expect("trace k") as usize;
        trace[k] = Some(row);
    }
    let absent = trace.iter().filter(|r| r.is_none()).count() as u64;
    assert!(
        absent <= unanswered,
        "{absent} periods have no trace record, more than the {unanswered} periods without a \
         control in time: {summary}"
    );

    let rec = feasible_record::read_recording(&files.rrd).expect("read the recording");
    assert!(rec.complete, "recording incomplete: {:?}", rec.decode_error);
    let mut differ = 0;
    let mut moved = 0;
    for (j, joint) in ["shoulder", "elbow"].iter().enumerate() {
        let path = format!("/control/u/{joint}");
        let applied = rec
            .scalar_series(&path)
            .unwrap_or_else(|| panic!("no {path} in {:?}", rec.entities.keys()));
        assert_eq!(applied.len() as u64, steps, "{path}");
        let planned_u = |k: usize| trace[k].as_ref().map(|r| num(&r["u"][j], "u"));
        for &(k, v) in applied {
            let Some(planned) = planned_u(k as usize) else {
                continue; // no control was made for this period (counted above)
            };
            if (v - planned).abs() > 1e-9 * (1.0 + planned.abs()) {
                differ += 1;
            }
            // How much the control changes from period to period (so that applying the
            // next one early would be seen).
            if let Some(before) = (k > 0).then(|| planned_u(k as usize - 1)).flatten()
                && (planned - before).abs() > 1e-6 * (1.0 + planned.abs())
            {
                moved += 1;
            }
        }
    }
    assert!(
        moved >= 20,
        "the controls barely change ({moved} changes): the test would not see an early one"
    );
    assert!(
        differ <= 2 * unanswered,
        "{differ} applied inputs differ from the control planned for their period \
         ({unanswered} periods without a control in time): {summary}"
    );
}
