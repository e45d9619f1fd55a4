//! The controller restarted, through the real `sim-loop` binary and its
//! role processes in real-time mode:
//!
//! * the controller SIGKILLed mid-run and a new controller process started for the run
//!   (`sim-loop SCENARIO --role controller --run-id ID --realtime`): it joins the run
//!   through a new control ring generation, its first step is `restarted` (a full solve
//!   from the plant's newest state, with a feasible plan), the plant follows it and
//!   leaves its fallback, and the run completes (exit 0, complete recording, the restart
//!   counted in the summary);
//! * the same with the supervisor restarting the controller itself
//!   (`--restart-controller 1`).
//!
//! Every figure asserted is counted in control periods by the plant's own clock, never
//! wall time; the wall-clock caps only bound how long we wait.

use std::path::{Path, PathBuf};
use std::time::Duration;

use crate::common::*;

/// Cap for any single run (generous: a loaded 2-core machine).
const RUN_CAP: Duration = Duration::from_secs(240);
/// Cap for a run to get going.
const START_CAP: Duration = Duration::from_secs(120);
/// `step_status::FALLBACK`.
const FALLBACK_BIT: u32 = 1 << 3;
/// Periods a stale control is held (the scenario's `[realtime] max_stale_periods`).
const MAX_STALE: u64 = 2;
/// The scenario's joint velocity bounds `qd_max` (rad/s).
const QD_MAX: [f64; 2] = [2.0, 2.5];

/// planar2 reaching q* under suboptimal dual-mode MPC (as `scenarios/planar2-reach.toml`)
/// on the analytic plant at 200 Hz, control at 50 Hz, holding a stale control for
/// `MAX_STALE` periods, then braking.
fn planar2_mpc_realtime(dir: &Path, name: &str, duration_s: f64) -> PathBuf {
    let controller = format!(
        r#"algorithm = "suboptimal-dual"
dt = 0.02
horizon = 30
mu = 0.1
Q = [100.0, 100.0, 1.0, 1.0]
R = [1.0, 1.0]
qd_max = [{qd0}, {qd1}]

[controller.terminal]
kind = "ellipsoid"
local_law = "lqr"
"#,
        qd0 = QD_MAX[0],
        qd1 = QD_MAX[1],
    );
    let realtime = format!(
        r#"max_stale_periods = {MAX_STALE}
fallback = "brake"
damping = 2.0
deadline_fraction = 0.9
"#
    );
    planar2_analytic_scenario(
        dir,
        name,
        (
            "planar2 reach under suboptimal dual-mode MPC; controller restart tests (tests/restart_controller.rs).",
            duration_s,
        ),
        [0.3, -0.45],
        &controller,
        &realtime,
    )
}

/// Checks the first step of a restarted controller: mode `restarted` (no previous plan,
/// outside W: Algorithm 2 plans afresh), and the plan it computed is feasible for the
/// declared constraints: it starts at the current state, its predicted velocities
/// (steps 1..N) stay within `qd_max`, and it ends inside W (terminal level <= 1).
fn assert_restarted_with_feasible_plan(first: &serde_json::Value) {
    assert_eq!(first["mode"], "restarted", "first step: {first}");
    let x = vec_f64(&first["x"], "x");
    let plan_x = rows_f64(&first["plan_x"], "plan_x");
    assert_eq!(plan_x.len(), 31, "N + 1 = 31 predicted states");
    for (a, b) in x.iter().zip(&plan_x[0]) {
        assert!(
            (a - b).abs() <= 1e-9,
            "plan_x[0] = {:?} != x = {x:?}",
            plan_x[0]
        );
    }
    // The state constraints bind the predicted states x_1 .. x_N (x_0 is the measured
    // state, which a restart may find outside them: the arm was left moving).
    for (i, xi) in plan_x.iter().enumerate().skip(1) {
        // x = (q - q*, qd): entries 2, 3 are the joint velocities.
        for (j, &lim) in QD_MAX.iter().enumerate() {
            assert!(
                xi[2 + j].abs() <= lim + 1e-6,
                "plan_x[{i}]: qd[{j}] = {} beyond {lim}",
                xi[2 + j]
            );
        }
    }
    let level = num(&first["plan_terminal_level"], "plan_terminal_level");
    assert!(level <= 1.0 + 1e-6, "plan ends outside W: level {level}");
}

/// What both tests check once the run is over: the plant followed the restarted
/// controller (counted once), left the fallback within the hold window after the new
/// controller's first control, and the recording is complete.
fn check_rejoined_run(summary: &serde_json::Value, files: &RunFiles, k0: u64, steps: u64) {
    assert_eq!(u64_of(summary, "steps"), steps, "{summary}");
    assert_eq!(u64_of(summary, "controller_restarts"), 1, "{summary}");
    let rejoined = summary["controller_rejoined_at_steps"][0]
        .as_u64()
        .unwrap_or_else(|| panic!("no controller_rejoined_at_steps: {summary}"));
    // Causality: the plant cannot receive control k0 before publishing state k0; if it
    // found the controller lost (a quick restart may be alive before it looks), that was
    // before the new one answered.
    assert!(k0 <= rejoined, "k0 {k0}, rejoined {rejoined}");
    if let Some(lost_at) = summary["controller_lost_at_step"].as_u64() {
        assert!(lost_at <= k0, "lost {lost_at}, k0 {k0}");
    }
    // The declared bound: control k0 may be held for MAX_STALE periods, so the plant,
    // which switches to the new ring in the period the new controller's first
    // notification arrives, must have it by k0 + MAX_STALE to leave the fallback.
    assert!(
        rejoined <= k0 + MAX_STALE,
        "the plant followed the restarted controller at step {rejoined}, more than \
         {MAX_STALE} periods after its first control {k0}: {summary}"
    );

    let rec = feasible_record::read_recording(&files.rrd)
        .unwrap_or_else(|e| panic!("read {}: {e}", files.rrd.display()));
    assert!(rec.complete, "recording incomplete: {:?}", rec.decode_error);
    let status = rec
        .scalar_series("/status/code")
        .unwrap_or_else(|| panic!("no /status/code in {:?}", rec.entities.keys()));
    assert_eq!(status.len() as u64, steps, "one status per step");
    let fallback = |k: u64| {
        status
            .get(k as usize)
            .is_some_and(|(_, c)| (*c as u32) & FALLBACK_BIT != 0)
    };
    let flagged = (0..steps).filter(|&k| fallback(k)).count() as u64;
    assert_eq!(
        flagged,
        u64_of(summary, "fallback_steps"),
        "recording vs summary"
    );
    // From `rejoined` to k0 + MAX_STALE the plant holds a control of the new controller
    // that is at most MAX_STALE periods old: no fallback.
    for k in rejoined..=k0 + MAX_STALE {
        assert!(
            !fallback(k),
            "step {k} is on the fallback after the rejoin at {rejoined}"
        );
    }
    let modes = rec
        .modes()
        .unwrap_or_else(|| panic!("no /mode/code, /mode/text in {:?}", rec.entities.keys()));
    let mode_at = |k: u64| {
        modes
            .iter()
            .find(|(s, _)| *s == k as i64)
            .map(|(_, m)| m.as_str())
    };
    assert_eq!(mode_at(k0), Some("restarted"), "recorded mode of step {k0}");
}

#[test]
fn a_controller_started_for_a_running_run_joins_it_and_the_plant_leaves_the_fallback() {
    let _turn = crate::turn(module_path!());
    let dir = scratch("restart-controller-manual");
    // 5 s = 250 control periods of 20 ms.
    let scenario = planar2_mpc_realtime(&dir, "restart-manual", 5.0);
    let files = RunFiles::in_dir(&dir, "run");
    let second_trace = dir.join("second.trace.jsonl");
    let run_id = unique_run_id("rsm");
    let mut run = start_sim_loop(&scenario, &["--realtime", "--run-id", &run_id], &files);
    let controller = wait_role_running(&mut run, &run_id, "controller", &files.trace, 3, START_CAP);
    kill9(controller);
    // Let the plant hold and fall back: 1 s of wall clock is 50 periods at most, the
    // fallback starts MAX_STALE + 1 = 3 periods after the last control. (A pause, not
    // an assertion: the fallback is checked below from the plant's own counts.)
    std::thread::sleep(Duration::from_secs(1));
    let second = start(
        SIM_LOOP,
        &[
            scenario.to_str().expect("utf-8"),
            "--role",
            "controller",
            "--run-id",
            &run_id,
            "--realtime",
            "--trace",
            second_trace.to_str().expect("utf-8"),
        ],
        &repo(),
    );
    let out = run.wait_capped(RUN_CAP);
    let out2 = second.wait_capped(Duration::from_secs(30));
    eprintln!(
        "{}\n--- restarted controller ---\n{}",
        out.describe(),
        out2.describe()
    );
    assert!(!out.timed_out, "{}", out.describe());
    assert_eq!(out.code, Some(0), "{}", out.describe());
    assert_eq!(
        out2.code,
        Some(0),
        "restarted controller: {}",
        out2.describe()
    );
    assert!(
        out2.stderr.contains("joined run") && out.stderr.contains("a restarted controller joined"),
        "{}\n{}",
        out.stderr,
        out2.stderr
    );

    let first_trace = read_jsonl(&files.trace);
    let new_trace = read_jsonl(&second_trace);
    let last_old = first_trace
        .last()
        .map(|r| num(&r["k"], "k") as u64)
        .unwrap_or_else(|| panic!("empty first trace"));
    let first = new_trace
        .first()
        .unwrap_or_else(|| panic!("the restarted controller traced nothing"));
    let k0 = num(&first["k"], "k") as u64;
    assert!(
        k0 > last_old,
        "restarted controller's first step {k0} <= {last_old}"
    );
    assert_restarted_with_feasible_plan(first);

    let summary = read_json(&files.summary);
    eprintln!("{summary:#}");
    // The pause of 50 periods at most against a hold of MAX_STALE: the plant fell back.
    assert!(u64_of(&summary, "fallback_steps") > 0, "{summary}");
    check_rejoined_run(&summary, &files, k0, 250);

    // The periods nobody controlled are recorded `missing`, not `failed` (the
    // controller's "no feasible plan"): at least every step after the last one the
    // killed controller may have answered (its last traced step + 1: it publishes, then
    // traces) and before the new controller's first.
    let rec = feasible_record::read_recording(&files.rrd)
        .unwrap_or_else(|e| panic!("read {}: {e}", files.rrd.display()));
    let modes = rec
        .modes()
        .unwrap_or_else(|| panic!("no /mode/code, /mode/text in {:?}", rec.entities.keys()));
    let missing: Vec<u64> = modes
        .iter()
        .filter(|(_, m)| m == "missing")
        .map(|(k, _)| *k as u64)
        .collect();
    for k in last_old + 2..k0 {
        assert!(
            missing.contains(&k),
            "step {k} not recorded `missing`: {missing:?}"
        );
    }
    assert_eq!(
        missing.len() as u64,
        u64_of(&summary["counts"], "missing"),
        "recording vs summary"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_supervisor_restarts_a_killed_controller_and_the_run_completes() {
    let _turn = crate::turn(module_path!());
    let dir = scratch("restart-controller-supervised");
    let scenario = planar2_mpc_realtime(&dir, "restart-supervised", 5.0);
    let files = RunFiles::in_dir(&dir, "run");
    let run_id = unique_run_id("rss");
    let flags = [
        "--realtime",
        "--restart-controller",
        "1",
        "--run-id",
        &run_id,
    ];
    let mut run = start_sim_loop(&scenario, &flags, &files);
    let controller = wait_role_running(&mut run, &run_id, "controller", &files.trace, 3, START_CAP);
    kill9(controller);
    // Complete lines of the killed controller (it writes no more; a half-written line
    // is cut off by its successor, which appends to the same trace).
    let traced_before = trace_lines(&files.trace);
    let out = run.wait_capped(RUN_CAP);
    eprintln!("{}", out.describe());
    assert!(!out.timed_out, "{}", out.describe());
    assert_eq!(out.code, Some(0), "{}", out.describe());
    assert!(out.stderr.contains("starting it again"), "{}", out.stderr);

    // One trace: the restarted controller appended to it, with steps increasing.
    let trace = read_jsonl(&files.trace);
    let ks: Vec<u64> = trace.iter().map(|r| num(&r["k"], "k") as u64).collect();
    assert!(
        ks.windows(2).all(|w| w[0] < w[1]),
        "trace steps not increasing: {ks:?}"
    );
    let first = trace
        .get(traced_before)
        .unwrap_or_else(|| panic!("the restarted controller traced nothing: {ks:?}"));
    assert_restarted_with_feasible_plan(first);
    let k0 = ks[traced_before];

    let summary = read_json(&files.summary);
    eprintln!("{summary:#}");
    check_rejoined_run(&summary, &files, k0, 250);
    std::fs::remove_dir_all(&dir).ok();
}
