//! A recorder process killed with SIGKILL leaves a file that decodes up to its last flush.
//!
//! The parent test re-runs this test binary as a child that records, says READY and
//! waits; the parent kills it (no destructor, no `finish`) and decodes the file.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};

use feasible_record::{Recorder, RecorderOptions, RunMeta, StepSample, entity, read_recording};

const ENV: &str = "FEASIBLE_RECORD_KILL_CHILD_PATH";
const STEPS: u64 = 25;

#[test]
#[ignore = "child half of killed_recorder_file_decodes; runs only when the parent sets the env var"]
fn child_records_then_waits() {
    let Ok(path) = std::env::var(ENV) else {
        return;
    };
    let meta = RunMeta {
        scenario: "killed".into(),
        state_names: vec!["x".into()],
        input_names: vec!["u".into()],
        ..RunMeta::default()
    };
    let Ok(mut rec) = Recorder::create_with(
        path.as_ref(),
        &meta,
        RecorderOptions {
            flush_every_steps: 1,
            max_flush_interval: None,
        },
    ) else {
        println!("FAILED");
        return;
    };
    for k in 0..STEPS {
        let x = [k as f64 * 0.5];
        let ok = rec.log_step(&StepSample {
            k,
            t: k as f64 * 0.1,
            x: &x,
            u: &[-(k as f64)],
            mode: "local",
            ..StepSample::default()
        });
        if ok.is_err() {
            println!("FAILED");
            return;
        }
    }
    println!("READY");
    // Wait to be killed (bounded, in case the parent died).
    std::thread::sleep(std::time::Duration::from_secs(30));
}

#[test]
fn killed_recorder_file_decodes() {
    let dir = std::env::temp_dir().join(format!("feasible-record-kill-{}", std::process::id()));
    std::fs::create_dir_all(&dir).ok();
    let path = dir.join("killed.rrd");
    let exe = std::env::current_exe().ok();
    let mut child = match exe.and_then(|exe| {
        Command::new(exe)
            .args([
                "killed_process::child_records_then_waits",
                "--exact",
                "--ignored",
                "--nocapture",
            ])
            .env(ENV, &path)
            .stdout(Stdio::piped())
            .spawn()
            .ok()
    }) {
        Some(c) => c,
        None => panic!("cannot re-run the test binary as a child"),
    };
    let mut ready = false;
    if let Some(out) = child.stdout.take() {
        for line in BufReader::new(out).lines().map_while(Result::ok) {
            if line.contains("READY") {
                ready = true;
                break;
            }
            if line.contains("FAILED") {
                break;
            }
        }
    }
    child.kill().ok(); // SIGKILL: no unwinding, no Drop, no finish.
    child.wait().ok();
    assert!(ready, "child did not finish recording");

    let s = match read_recording(&path) {
        Ok(s) => s,
        Err(e) => panic!("{e}"),
    };
    assert!(!s.complete, "a killed recorder writes no footer");
    assert_eq!(s.decode_error, None);
    // flush_every_steps = 1: every step logged before READY is on disk.
    let x = s
        .scalar_series(&entity(&["state", "x", "x"]))
        .unwrap_or_default();
    assert_eq!(x.len() as u64, STEPS);
    assert_eq!(x.last(), Some(&(24, 12.0)));
    let u = s
        .scalar_series(&entity(&["control", "u", "u"]))
        .unwrap_or_default();
    assert_eq!(u.get(3), Some(&(3, -3.0)));
    std::fs::remove_dir_all(&dir).ok();
}
