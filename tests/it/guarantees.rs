//! What a run promises, checked on the real binaries with real processes and real files
//! (README, "Guarantees"): nothing recorded is lost, a verdict needs complete data, a
//! signal stops the run cleanly, outputs are checked before the run starts.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use crate::common::*;

/// Two threads spinning for as long as the guard lives: the two cores of the CI machine
/// are loaded while the run goes on (the recorder then falls behind the loop more).
struct CpuLoad {
    stop: Arc<AtomicBool>,
    threads: Vec<std::thread::JoinHandle<u64>>,
}

impl CpuLoad {
    fn start(threads: usize) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let threads = (0..threads)
            .map(|_| {
                let stop = stop.clone();
                std::thread::spawn(move || {
                    let mut x = 0u64;
                    while !stop.load(Ordering::Relaxed) {
                        x = std::hint::black_box(
                            x.wrapping_mul(6364136223846793005).wrapping_add(1),
                        );
                    }
                    x
                })
            })
            .collect();
        CpuLoad { stop, threads }
    }
}

impl Drop for CpuLoad {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

/// A lockstep run of 60 s of simulated time (6000 control steps, far more than the
/// shared-memory rings hold) records every step: the plant holds back for the recorder.
/// Twice in a row, with both cores loaded.
#[test]
fn a_long_lockstep_run_records_every_step() {
    let dir = scratch("long-lockstep");
    let scenario = repo().join("scenarios/arm7/push-elbow.toml");
    let _load = CpuLoad::start(2);
    for round in 0..2 {
        let rrd = dir.join(format!("run{round}.rrd"));
        let summary = dir.join(format!("run{round}.json"));
        let out = run_capped(
            SIM_LOOP,
            &[
                utf8(&scenario),
                "--duration",
                "60",
                "--record",
                utf8(&rrd),
                "--summary-json",
                utf8(&summary),
            ],
            &repo(),
            Duration::from_secs(600),
        );
        assert_eq!(out.code, Some(0), "round {round}: {}", out.describe());
        // stderr is a pipe here, not a terminal: no progress line (`\r` redraws) in it.
        assert!(!out.stderr.contains('\r'), "{}", out.describe());
        let s = read_json(&summary);
        // 60 s at dt = 10 ms.
        assert_eq!(u64_of(&s, "steps"), 6000, "round {round}: {s}");
        assert_eq!(u64_of(&s, "steps_expected"), 6000, "round {round}: {s}");
        assert_eq!(u64_of(&s, "recording_lost_steps"), 0, "round {round}: {s}");
        let rec = feasible_record::read_recording(&rrd).expect("read the recording");
        assert!(rec.complete, "round {round}: {:?}", rec.decode_error);
        for path in ["/status/code", "/cost/phi", "/mode/code"] {
            let series = rec
                .scalar_series(path)
                .unwrap_or_else(|| panic!("no {path} in {:?}", rec.entities.keys()));
            let steps: Vec<i64> = series.iter().map(|(k, _)| *k).collect();
            let expected: Vec<i64> = (0..6000).collect();
            assert!(
                steps == expected,
                "round {round}: {path} holds {} rows, first gap at {:?}",
                steps.len(),
                steps.iter().zip(0..).find(|(k, i)| **k != *i)
            );
        }
    }
}

/// `sim-loop` sent SIGTERM (or SIGINT) to the top process only, as `kill`, `timeout`,
/// `docker stop` and systemd do: the roles are told, the run stops soon, the recording is
/// finished and valid, the summary is written and says so, nothing is left behind, and
/// the exit code is 128 + the signal.
#[test]
fn a_signal_to_the_supervisor_stops_the_run_cleanly() {
    for (signal, code) in [("TERM", 143), ("INT", 130)] {
        let dir = scratch(&format!("signal-{signal}"));
        let files = RunFiles::in_dir(&dir, "run");
        let run_id = unique_run_id(&format!("sig{signal}"));
        let scenario = repo().join("scenarios/arm7/push-elbow.toml");
        let mut run = start_sim_loop(
            &scenario,
            &["--duration", "600", "--run-id", &run_id],
            &files,
        );
        wait_role_running(
            &mut run,
            &run_id,
            "recorder",
            &files.trace,
            50,
            Duration::from_secs(120),
        );
        let sent = Instant::now();
        let status = std::process::Command::new("kill")
            .args([format!("-{signal}"), run.pid().to_string()])
            .status()
            .expect("run kill");
        assert!(status.success());
        let out = run.wait_capped(Duration::from_secs(60));
        let took = sent.elapsed();
        eprintln!("SIG{signal}: the run stopped {took:.2?} after the signal");
        assert!(!out.timed_out, "SIG{signal}: {}", out.describe());
        assert_eq!(out.code, Some(code), "SIG{signal}: {}", out.describe());
        assert!(
            out.stderr.contains(&format!("interrupted by SIG{signal}")),
            "{}",
            out.describe()
        );
        // The table is still printed.
        assert!(out.stdout.contains("expectations"), "{}", out.describe());
        let s = read_json(&files.summary);
        assert_eq!(s["interrupted"], format!("SIG{signal}"), "{s}");
        let steps = u64_of(&s, "steps");
        assert!((50..60_000).contains(&steps), "{s}");
        // Cut short, so it cannot pass.
        assert_eq!(s["expectations"]["passed"], false, "{s}");
        let rec = feasible_record::read_recording(&files.rrd).expect("read the recording");
        assert!(rec.complete, "SIG{signal}: {:?}", rec.decode_error);
        assert_eq!(
            rec.scalar_series("/status/code").map(<[_]>::len),
            Some(steps as usize)
        );
        let left = role_pids(&run_id, None);
        assert!(left.is_empty(), "roles left running: {left:?}");
        let private = std::env::temp_dir().join(format!("feasible-run-{run_id}"));
        assert!(!private.exists(), "{} left behind", private.display());
    }
}

/// SIGKILL to the supervisor cannot be caught, but the roles still die with it (the
/// kernel sends them SIGTERM) instead of running to the end as orphans.
#[test]
fn the_roles_die_with_a_killed_supervisor() {
    let dir = scratch("sigkill-supervisor");
    let files = RunFiles::in_dir(&dir, "run");
    let run_id = unique_run_id("sigkill");
    let scenario = repo().join("scenarios/arm7/push-elbow.toml");
    let mut run = start_sim_loop(
        &scenario,
        &["--duration", "600", "--run-id", &run_id],
        &files,
    );
    wait_role_running(
        &mut run,
        &run_id,
        "plant",
        &files.trace,
        50,
        Duration::from_secs(120),
    );
    kill9(run.pid());
    let _ = run.child.wait();
    let deadline = Instant::now() + Duration::from_secs(30);
    while !role_pids(&run_id, None).is_empty() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(20));
    }
    let left = role_pids(&run_id, None);
    if !left.is_empty() {
        for pid in &left {
            kill9(*pid);
        }
        panic!("roles outlived their supervisor by 30 s: {left:?}");
    }
    // The recorder finished the file on its way out.
    let rec = feasible_record::read_recording(&files.rrd).expect("read the recording");
    assert!(rec.complete, "{:?}", rec.decode_error);
    let private = std::env::temp_dir().join(format!("feasible-run-{run_id}"));
    assert!(!private.exists(), "{} left behind", private.display());
}

/// A diverging run (Example 2's mismatched process from x0 = 3: x+ >= x^3 - 4) has an
/// infinite or undefined final norm; the summary still holds it and the table is printed.
#[test]
fn a_diverging_run_still_reports() {
    let dir = scratch("diverging");
    let text = std::fs::read_to_string(paper_scenario("example2-mismatch"))
        .expect("read example2-mismatch")
        .replace("x0 = 1.0", "x0 = 3.0")
        .replace("x_max = 2.5", "x_max = 5.0")
        .replace("duration_s = 30.0", "duration_s = 12.0");
    let scenario = dir.join("diverging.toml");
    std::fs::write(&scenario, text).expect("write the scenario");
    let files = RunFiles::in_dir(&dir, "run");
    let out = sim_loop(&scenario, &files, Duration::from_secs(120));
    // The plant stops the run at the first infinite state (a fault: exit 3), and the
    // table of what happened until then is printed.
    assert_eq!(out.code, Some(3), "{}", out.describe());
    assert!(out.stderr.contains("became inf"), "{}", out.describe());
    assert!(
        out.stdout.contains("expectations           FAILED"),
        "{}",
        out.describe()
    );
    let s = read_json(&files.summary);
    let norm = &s["final_state_norm"];
    assert!(
        norm == "inf" || norm == "NaN",
        "x_1 = 23, x_2 >= 12163, ... overflows within 6 steps: final norm {norm}"
    );
}

fn expect_bad_output(flags: &[&str], what: &str) {
    let scenario = paper_scenario("example1-dual-suboptimal");
    let mut args = vec![utf8(&scenario)];
    args.extend_from_slice(flags);
    let out = run_capped(SIM_LOOP, &args, &repo(), Duration::from_secs(60));
    assert_eq!(out.code, Some(2), "{what}: {}", out.describe());
    assert!(
        out.stderr.contains(what),
        "{what}: the message names the fault: {}",
        out.describe()
    );
    // Refused before any work: no table.
    assert!(!out.stdout.contains("expectations"), "{}", out.describe());
}

/// Every output path is checked before the run starts: exit 2 at once, naming it.
#[test]
fn bad_output_paths_are_refused_before_the_run() {
    let dir = scratch("bad-outputs");
    let folder = utf8(&dir);
    expect_bad_output(&["--record", folder], "is a folder");
    expect_bad_output(&["--record", "/dev/full"], "is not a regular file");
    expect_bad_output(
        &["--summary-json", "/nonexistent-feasible/s.json"],
        "does not exist",
    );
    // Run from a folder of its own, the default recording name the refused run claimed (an
    // empty file under ./recordings) is given back.
    let cwd = dir.join("cwd");
    std::fs::create_dir_all(&cwd).expect("mkdir");
    let scenario = paper_scenario("example1-dual-suboptimal");
    let out = run_capped(
        SIM_LOOP,
        &[
            utf8(&scenario),
            "--summary-json",
            "/nonexistent-feasible/s.json",
        ],
        &cwd,
        Duration::from_secs(60),
    );
    assert_eq!(out.code, Some(2), "{}", out.describe());
    let left: Vec<_> = std::fs::read_dir(cwd.join("recordings"))
        .map(|d| d.flatten().map(|e| e.path()).collect())
        .unwrap_or_default();
    assert!(left.is_empty(), "a refused run left {left:?}");
    let trace_dir = dir.join("sub");
    std::fs::create_dir_all(&trace_dir).expect("mkdir");
    expect_bad_output(&["--trace", utf8(&trace_dir)], "is a folder");
}

/// Two runs writing the same `--record` at the same time: the second is refused at once,
/// and so is one with the same `--run-id`; the first's recording stays valid.
#[test]
fn a_recording_in_use_is_refused() {
    let dir = scratch("record-in-use");
    let files = RunFiles::in_dir(&dir, "run");
    let run_id = unique_run_id("inuse");
    let scenario = repo().join("scenarios/arm7/push-elbow.toml");
    let mut first = start_sim_loop(
        &scenario,
        &["--duration", "20", "--run-id", &run_id],
        &files,
    );
    wait_role_running(
        &mut first,
        &run_id,
        "recorder",
        &files.trace,
        10,
        Duration::from_secs(120),
    );
    let second = run_capped(
        SIM_LOOP,
        &[
            utf8(&paper_scenario("example1-dual-suboptimal")),
            "--record",
            utf8(&files.rrd),
        ],
        &repo(),
        Duration::from_secs(60),
    );
    assert_eq!(second.code, Some(2), "{}", second.describe());
    assert!(
        second.stderr.contains("is being written by another run"),
        "{}",
        second.describe()
    );
    // A second run under the first's run id would share its shared memory: refused.
    let same_id = run_capped(
        SIM_LOOP,
        &[
            utf8(&paper_scenario("example1-dual-suboptimal")),
            "--run-id",
            &run_id,
            "--record",
            utf8(&dir.join("other.rrd")),
        ],
        &repo(),
        Duration::from_secs(60),
    );
    assert_eq!(same_id.code, Some(2), "{}", same_id.describe());
    assert!(
        same_id.stderr.contains("going on"),
        "{}",
        same_id.describe()
    );
    let out = first.wait_capped(Duration::from_secs(300));
    assert_eq!(out.code, Some(0), "{}", out.describe());
    let rec = feasible_record::read_recording(&files.rrd).expect("read the recording");
    assert!(rec.complete, "{:?}", rec.decode_error);
    assert_eq!(
        rec.scalar_series("/status/code").map(<[_]>::len),
        Some(2000)
    );
}

/// `--duration` is validated like the file's `duration_s`: no panic, no run.
#[test]
fn absurd_durations_are_bad_input() {
    let scenario = paper_scenario("example1-dual-suboptimal");
    for (d, why) in [
        ("1e300", "at most 1e7 are allowed"),
        // Example 1 has dt = 1 s: 1e8 s is 1e8 steps.
        ("1e8", "at most 1e7 are allowed"),
        ("NaN", "must be a number of seconds"),
        ("-1", "must be a number of seconds"),
    ] {
        let out = run_capped(
            SIM_LOOP,
            &[utf8(&scenario), "--duration", d],
            &repo(),
            Duration::from_secs(60),
        );
        assert_eq!(out.code, Some(2), "--duration {d}: {}", out.describe());
        assert!(
            out.stderr.contains(why),
            "--duration {d}: {}",
            out.describe()
        );
        assert!(!out.stderr.contains("panicked"), "{}", out.describe());
    }
}

/// `feasible terminal-set` of a scenario whose process is known in closed form reports the
/// margin of `W` for that process, with the model's beside it. Example 2: W = [-1/2, 1/2],
/// h_L = 0; the model x+ = x^2 keeps W under |p| <= 1/2 - (1/2)^2 = 0.25, the mismatched
/// process x+ = x^3 under |p| <= 1/2 - (1/2)^3 = 0.375 (the paper's figure).
#[test]
fn the_terminal_set_margin_is_given_for_the_process_that_runs() {
    let scenario = paper_scenario("example2-mismatch");
    let out = run_capped(
        FEASIBLE,
        &["terminal-set", utf8(&scenario), "--json"],
        &repo(),
        Duration::from_secs(60),
    );
    assert_eq!(out.code, Some(0), "{}", out.describe());
    let report: serde_json::Value =
        serde_json::from_str(&out.stdout).unwrap_or_else(|e| panic!("{e}: {}", out.stdout));
    let model = num(&report["disturbance_margin"][0], "model margin");
    let process = num(
        &report["plant_disturbance_margin"]["margin"][0],
        "process margin",
    );
    assert!((model - 0.25).abs() < 1e-9, "{report}");
    assert!((process - 0.375).abs() < 1e-9, "{report}");
    let text = run_capped(
        FEASIBLE,
        &["terminal-set", utf8(&scenario)],
        &repo(),
        Duration::from_secs(60),
    );
    assert!(
        text.stdout.contains("0.37500") && text.stdout.contains("(process"),
        "{}",
        text.describe()
    );
}
