//! Killing the controller process during a run: `sim-loop`
//! ends with exit 3 and a clear error naming the controller, the loss is detected within
//! the protocol's declared bound (the lost-period count times the period, at most 1 s),
//! no role process of the run survives, and no iceoryx2 node or service of the run is
//! left behind.
//!
//! The run: a copy of `example1-dual-suboptimal` with a long duration (written to a
//! scratch folder), so that the run is still going when the controller is killed. The
//! wall time from the kill to the exit is printed, never asserted.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use crate::common::*;

/// Hard cap from the kill to `sim-loop`'s exit (generous; the bound asserted is the
/// protocol's own figure from the message).
const EXIT_CAP: Duration = Duration::from_secs(10);
/// Hard cap for the run to get going.
const START_CAP: Duration = Duration::from_secs(60);

fn long_scenario(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(paper_scenario("example1-dual-suboptimal"))
        .expect("read the paper scenario");
    let mut out = String::new();
    for line in text.lines() {
        let t = line.trim_start();
        if t.starts_with("name =") {
            out.push_str("name = \"kill-controller\"\n");
        } else if t.starts_with("duration_s =") {
            // 200 000 steps of dt = 1 s: far longer than the test waits.
            out.push_str("duration_s = 200000.0\n");
        } else {
            out.push_str(line);
            out.push('\n');
        }
    }
    let path = dir.join("kill-controller.toml");
    std::fs::write(&path, out).expect("write scenario");
    path
}

/// `"... detected after P timeout period(s) of 100ms ..."` -> `P * period`.
fn declared_detection_bound(stderr: &str) -> Option<(u32, Duration)> {
    let i = stderr.find("detected after ")?;
    let rest = &stderr[i + "detected after ".len()..];
    let (periods, rest) = rest.split_once(' ')?;
    let periods: u32 = periods.parse().ok()?;
    let j = rest.find(" of ")?;
    let period = rest[j + 4..].split([')', ' ', ';', '\n']).next()?;
    let (number, unit): (String, String) = (
        period
            .chars()
            .take_while(|c| c.is_ascii_digit() || *c == '.')
            .collect(),
        period
            .chars()
            .skip_while(|c| c.is_ascii_digit() || *c == '.')
            .collect(),
    );
    let v: f64 = number.parse().ok()?;
    let secs = match unit.as_str() {
        "s" => v,
        "ms" => v * 1e-3,
        "µs" | "us" => v * 1e-6,
        "ns" => v * 1e-9,
        _ => return None,
    };
    Some((periods, Duration::from_secs_f64(secs)))
}

/// Files under `/tmp/iceoryx2` whose contents mention `needle` (node and service
/// descriptions carry the run's names), plus `/dev/shm` files named after them.
fn files_mentioning(needle: &str) -> Vec<PathBuf> {
    let mut hits = Vec::new();
    let mut stack = vec![PathBuf::from("/tmp/iceoryx2")];
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if std::fs::read(&p).is_ok_and(|b| String::from_utf8_lossy(&b).contains(needle))
            {
                hits.push(p);
            }
        }
    }
    // Shared-memory segments are named by the service/node hash that names the file.
    let hashes: Vec<String> = hits
        .iter()
        .filter_map(|p| p.file_stem().map(|s| s.to_string_lossy().into_owned()))
        .filter(|s| s.len() >= 16)
        .collect();
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.contains(needle) || hashes.iter().any(|h| name.contains(h.as_str())) {
                hits.push(e.path());
            }
        }
    }
    hits
}

#[test]
fn killed_controller_ends_the_run_with_exit_3_and_no_residue() {
    let _turn = crate::turn(module_path!());
    let dir = scratch("kill-controller");
    let scenario = long_scenario(&dir);
    let files = RunFiles::in_dir(&dir, "kill");
    let mut run = start_sim_loop(&scenario, &[], &files);
    let sim_pid = run.pid();

    // Find the controller role (a child of this sim-loop, `--role controller`) and wait
    // until the loop is running (the controller writes and flushes a trace line per step).
    let started = Instant::now();
    let (controller, run_id) = loop {
        let procs = processes();
        let found = procs
            .iter()
            .find(|(_, ppid, a)| *ppid == sim_pid && role_of(a) == Some("controller"));
        if let Some((pid, _, a)) = found
            && trace_lines(&files.trace) >= 3
        {
            break (*pid, run_id_of(a).unwrap_or_default().to_owned());
        }
        if let Ok(Some(status)) = run.child.try_wait() {
            let out = run.wait_capped(EXIT_CAP);
            panic!(
                "sim-loop ended ({status}) before the controller could be killed: {}",
                out.describe()
            );
        }
        if started.elapsed() > START_CAP {
            run.kill_group();
            let out = run.wait_capped(EXIT_CAP);
            panic!(
                "the run did not get going within {START_CAP:?}: {}",
                out.describe()
            );
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    assert!(!run_id.is_empty(), "the controller has no --run-id");
    let roles_of_run: Vec<u32> = processes()
        .into_iter()
        .filter(|(_, _, a)| run_id_of(a) == Some(run_id.as_str()))
        .map(|(pid, _, _)| pid)
        .collect();
    assert_eq!(
        roles_of_run.len(),
        3,
        "plant, controller, recorder: {roles_of_run:?}"
    );

    let status = std::process::Command::new("kill")
        .args(["-KILL", &controller.to_string()])
        .status()
        .expect("run kill");
    assert!(status.success(), "kill -KILL {controller}");
    let killed_at = Instant::now();
    let steps_before = trace_lines(&files.trace);
    let out = run.wait_capped(EXIT_CAP);
    let to_exit = killed_at.elapsed();
    eprintln!(
        "kill-controller: killed pid {controller} (run {run_id}) after {steps_before} traced \
         steps; sim-loop exited {:?} {to_exit:.2?} after the kill\n{}",
        out.code, out.stderr
    );

    assert!(
        !out.timed_out,
        "sim-loop still running {EXIT_CAP:?} after the kill"
    );
    assert_eq!(out.code, Some(3), "{}", out.describe());
    assert!(!out.stderr.contains("panicked"), "{}", out.describe());
    let last = out
        .stderr_lines()
        .last()
        .map(|l| (*l).to_owned())
        .unwrap_or_default();
    assert!(last.starts_with("sim-loop: "), "final line: {last}");
    assert!(
        last.contains("controller"),
        "final line does not name the controller: {last}"
    );
    // The peer that noticed names the controller as lost and says after how many periods.
    assert!(
        out.stderr.contains("controller was lost"),
        "no role reports the lost controller:\n{}",
        out.stderr
    );
    let (periods, period) = declared_detection_bound(&out.stderr).unwrap_or_else(|| {
        panic!(
            "no `detected after P timeout period(s) of T`:\n{}",
            out.stderr
        )
    });
    let bound = period * periods;
    eprintln!("kill-controller: declared detection bound {periods} x {period:?} = {bound:?}");
    assert!(periods >= 1, "detected after {periods} periods");
    assert!(
        bound <= Duration::from_secs(1),
        "detection bound {bound:?} > 1 s"
    );

    // No role of the run survives the supervisor.
    let survivors: Vec<(u32, Vec<String>)> = processes()
        .into_iter()
        .filter(|(_, _, a)| run_id_of(a) == Some(run_id.as_str()))
        .map(|(pid, _, a)| (pid, a))
        .collect();
    assert!(survivors.is_empty(), "role processes left: {survivors:?}");

    // No iceoryx2 node or service of the run remains (dead or alive)...
    let spec = feasible_ipc::RunSpec::new(&run_id).expect("run id");
    let residue = feasible_ipc::run_residue(&spec).expect("list residue");
    // ...and no file of iceoryx2's that names the run.
    let files_left = files_mentioning(&run_id);
    if !residue.is_empty() {
        // Do not leave the killed controller's remains to other runs on this machine.
        let _ = feasible_ipc::cleanup_stale_resources(spec.config());
    }
    assert!(
        residue.is_empty(),
        "iceoryx2 residue of run {run_id}: {residue:?}"
    );
    assert!(
        files_left.is_empty(),
        "files of run {run_id} left: {files_left:?}"
    );

    // The recording written so far is readable (cut short, but decodable).
    let rec = feasible_record::read_recording(&files.rrd).expect("read the partial recording");
    assert!(rec.messages > 0, "{rec:?}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn detection_bound_parser_reads_the_ipc_message() {
    // The message format of feasible_ipc::IpcError::PeerLost.
    let m = "plant role: run \"r1\": the controller was lost while waiting for step 20: its \
             process died (detected after 1 timeout period(s) of 100ms)";
    assert_eq!(
        declared_detection_bound(m),
        Some((1, Duration::from_millis(100)))
    );
}
