//! Helpers shared by the end-to-end tests: running the real binaries with a hard time
//! cap, scratch directories, scenario discovery, and reading the run outputs.
#![allow(dead_code)]

use std::io::Read;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The `sim-loop` binary built for these tests.
pub const SIM_LOOP: &str = env!("CARGO_BIN_EXE_sim-loop");
/// The `feasible` binary built for these tests.
pub const FEASIBLE: &str = env!("CARGO_BIN_EXE_feasible");

/// The repository root (the root package's manifest directory).
pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A fresh, empty scratch directory for one test (under cargo's per-target tmp dir).
pub fn scratch(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join("e2e")
        .join(format!("{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create scratch dir");
    dir
}

/// What a finished (or killed) process left.
#[derive(Debug)]
pub struct Outcome {
    /// Exit code; `None` when ended by a signal (including our own kill on overrun).
    pub code: Option<i32>,
    /// Whether the hard time cap was hit and the process group killed.
    pub timed_out: bool,
    /// Wall time until exit (reported, never asserted).
    pub elapsed: Duration,
    /// Captured stdout.
    pub stdout: String,
    /// Captured stderr.
    pub stderr: String,
}

impl Outcome {
    /// stderr without blank lines.
    pub fn stderr_lines(&self) -> Vec<&str> {
        self.stderr
            .lines()
            .filter(|l| !l.trim().is_empty())
            .collect()
    }

    /// A compact description for assertion messages.
    pub fn describe(&self) -> String {
        format!(
            "exit {:?} (timed out: {}) after {:.2?}\n--- stdout (tail) ---\n{}\n--- stderr ---\n{}",
            self.code,
            self.timed_out,
            self.elapsed,
            tail(&self.stdout, 40),
            tail(&self.stderr, 60)
        )
    }
}

fn tail(s: &str, lines: usize) -> String {
    let v: Vec<&str> = s.lines().collect();
    v[v.len().saturating_sub(lines)..].join("\n")
}

/// A started process in its own process group, with stdout/stderr drained by threads.
pub struct Running {
    /// The child (the group leader).
    pub child: Child,
    start: Instant,
    out: Option<std::thread::JoinHandle<String>>,
    err: Option<std::thread::JoinHandle<String>>,
}

fn drain<R: Read + Send + 'static>(r: Option<R>) -> Option<std::thread::JoinHandle<String>> {
    r.map(|mut r| {
        std::thread::spawn(move || {
            let mut buf = Vec::new();
            let _ = r.read_to_end(&mut buf);
            String::from_utf8_lossy(&buf).into_owned()
        })
    })
}

/// Starts `program args` in its own process group (so that the roles it spawns can be
/// killed with it on overrun) with piped output.
pub fn start(program: &str, args: &[&str], cwd: &Path) -> Running {
    let mut cmd = Command::new(program);
    cmd.args(args)
        .current_dir(cwd)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .env("RUST_BACKTRACE", "0")
        .process_group(0);
    let mut child = cmd
        .spawn()
        .unwrap_or_else(|e| panic!("spawn {program}: {e}"));
    let out = drain(child.stdout.take());
    let err = drain(child.stderr.take());
    Running {
        child,
        start: Instant::now(),
        out,
        err,
    }
}

impl Running {
    /// Process id of the group leader.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Wall time since start.
    pub fn elapsed(&self) -> Duration {
        self.start.elapsed()
    }

    /// Kills the whole process group (the binary and every role it started).
    pub fn kill_group(&mut self) {
        let _ = Command::new("kill")
            .args(["-KILL", "--", &format!("-{}", self.child.id())])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status();
        let _ = self.child.kill();
    }

    /// Waits at most `cap`; on overrun kills the process group. Never hangs.
    pub fn wait_capped(mut self, cap: Duration) -> Outcome {
        let mut timed_out = false;
        let status = loop {
            match self.child.try_wait() {
                Ok(Some(s)) => break Some(s),
                Ok(None) if self.start.elapsed() > cap => {
                    timed_out = true;
                    self.kill_group();
                    break self.child.wait().ok();
                }
                Ok(None) => std::thread::sleep(Duration::from_millis(10)),
                Err(_) => break None,
            }
        };
        let elapsed = self.start.elapsed();
        // Role processes left behind (if any) hold the pipes open: never wait for them.
        if timed_out {
            self.kill_group();
        }
        let join = |h: Option<std::thread::JoinHandle<String>>| {
            h.map(|h| {
                // Bounded: the readers end once every holder of the pipe is gone.
                let deadline = Instant::now() + Duration::from_secs(10);
                while !h.is_finished() && Instant::now() < deadline {
                    std::thread::sleep(Duration::from_millis(10));
                }
                if h.is_finished() {
                    h.join().unwrap_or_default()
                } else {
                    "<output pipe still held open by a leftover process>".to_owned()
                }
            })
            .unwrap_or_default()
        };
        let stdout = join(self.out.take());
        let stderr = join(self.err.take());
        Outcome {
            code: status.and_then(|s| s.code()),
            timed_out,
            elapsed,
            stdout,
            stderr,
        }
    }
}

/// Runs `program args` to completion with a hard cap.
pub fn run_capped(program: &str, args: &[&str], cwd: &Path, cap: Duration) -> Outcome {
    start(program, args, cwd).wait_capped(cap)
}

/// Every `*.toml` under `dir`, recursively, sorted.
pub fn tomls_under(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "toml") {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

/// Reads a JSON file.
pub fn read_json(path: &Path) -> serde_json::Value {
    let text =
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("read {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("parse {}: {e}", path.display()))
}

/// Reads a JSON-lines file (one object per non-empty line).
pub fn read_jsonl(path: &Path) -> Vec<serde_json::Value> {
    let text =
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("read {}: {e}", path.display()));
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .enumerate()
        .map(|(i, l)| {
            serde_json::from_str(l).unwrap_or_else(|e| panic!("{}:{}: {e}", path.display(), i + 1))
        })
        .collect()
}

/// A JSON number as f64 (panics with the key on anything else).
pub fn num(v: &serde_json::Value, what: &str) -> f64 {
    v.as_f64()
        .unwrap_or_else(|| panic!("{what}: expected a number, got {v}"))
}

/// A JSON array of numbers.
pub fn vec_f64(v: &serde_json::Value, what: &str) -> Vec<f64> {
    v.as_array()
        .unwrap_or_else(|| panic!("{what}: expected an array, got {v}"))
        .iter()
        .enumerate()
        .map(|(i, x)| num(x, &format!("{what}[{i}]")))
        .collect()
}

/// A JSON array of arrays of numbers (rows).
pub fn rows_f64(v: &serde_json::Value, what: &str) -> Vec<Vec<f64>> {
    v.as_array()
        .unwrap_or_else(|| panic!("{what}: expected an array of rows, got {v}"))
        .iter()
        .enumerate()
        .map(|(i, r)| vec_f64(r, &format!("{what}[{i}]")))
        .collect()
}

/// Output paths of one sim-loop run.
pub struct RunFiles {
    /// `--record`.
    pub rrd: PathBuf,
    /// `--summary-json`.
    pub summary: PathBuf,
    /// `--trace`.
    pub trace: PathBuf,
}

impl RunFiles {
    /// Paths `<dir>/<stem>.{rrd,summary.json,trace.jsonl}`.
    pub fn in_dir(dir: &Path, stem: &str) -> Self {
        Self {
            rrd: dir.join(format!("{stem}.rrd")),
            summary: dir.join(format!("{stem}.summary.json")),
            trace: dir.join(format!("{stem}.trace.jsonl")),
        }
    }
}

/// Runs `sim-loop SCENARIO --record --summary-json --trace` (separate processes) with a
/// hard cap, from the repository root.
pub fn sim_loop(scenario: &Path, files: &RunFiles, cap: Duration) -> Outcome {
    start_sim_loop(scenario, &[], files).wait_capped(cap)
}

/// The paper scenario file `scenarios/paper/<name>.toml`.
pub fn paper_scenario(name: &str) -> PathBuf {
    repo().join("scenarios/paper").join(format!("{name}.toml"))
}

/// Runs a paper scenario and returns its trace (asserting the run exited 0).
pub fn paper_trace(name: &str, dir: &Path) -> Vec<serde_json::Value> {
    let files = RunFiles::in_dir(dir, name);
    let out = sim_loop(&paper_scenario(name), &files, Duration::from_secs(60));
    assert_eq!(out.code, Some(0), "{name}: {}", out.describe());
    read_jsonl(&files.trace)
}

/// The first number assigned to `key` in the `[controller]` table of a scenario file
/// (a minimal line scan, so that the tests do not depend on the project's parser).
pub fn controller_number(scenario: &Path, key: &str) -> f64 {
    let text = std::fs::read_to_string(scenario).expect("read scenario");
    let mut in_controller = false;
    for line in text.lines() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.starts_with('[') {
            in_controller = line == "[controller]";
            continue;
        }
        if in_controller
            && let Some((k, v)) = line.split_once('=')
            && k.trim() == key
        {
            return v
                .trim()
                .parse()
                .unwrap_or_else(|e| panic!("{}: {key} = {v}: {e}", scenario.display()));
        }
    }
    panic!("{}: no {key} in [controller]", scenario.display())
}

/// `(pid, ppid, cmdline)` of every process we can read.
pub fn processes() -> Vec<(u32, u32, Vec<String>)> {
    let mut out = Vec::new();
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return out;
    };
    for e in entries.flatten() {
        let Some(pid) = e.file_name().to_str().and_then(|s| s.parse::<u32>().ok()) else {
            continue;
        };
        let Ok(cmd) = std::fs::read(e.path().join("cmdline")) else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(e.path().join("stat")) else {
            continue;
        };
        // stat: "pid (comm) state ppid ...": comm may contain spaces, so split after ')'.
        let ppid = stat
            .rsplit_once(')')
            .and_then(|(_, rest)| rest.split_whitespace().nth(1))
            .and_then(|s| s.parse().ok())
            .unwrap_or(0);
        let args = cmd
            .split(|b| *b == 0)
            .filter(|a| !a.is_empty())
            .map(|a| String::from_utf8_lossy(a).into_owned())
            .collect();
        out.push((pid, ppid, args));
    }
    out
}

/// The value of `--role` in a command line.
pub fn role_of(args: &[String]) -> Option<&str> {
    args.windows(2)
        .find(|w| w[0] == "--role")
        .map(|w| w[1].as_str())
}

/// The value of `--run-id` in a command line.
pub fn run_id_of(args: &[String]) -> Option<&str> {
    args.windows(2)
        .find(|w| w[0] == "--run-id")
        .map(|w| w[1].as_str())
}

/// Complete JSON lines written so far to a trace file (0 if it does not exist yet).
pub fn trace_lines(path: &Path) -> usize {
    std::fs::read_to_string(path)
        .map(|t| t.lines().filter(|l| l.ends_with('}')).count())
        .unwrap_or(0)
}

/// The role processes of `run_id` (those with `--run-id <id>` and a `--role`), only
/// `role` if given.
pub fn role_pids(run_id: &str, role: Option<&str>) -> Vec<u32> {
    processes()
        .into_iter()
        .filter(|(_, _, a)| run_id_of(a) == Some(run_id))
        .filter(|(_, _, a)| role_of(a).is_some_and(|r| role.is_none_or(|want| want == r)))
        .map(|(pid, _, _)| pid)
        .collect()
}

/// `kill -KILL pid` (asserting that `kill` succeeded).
pub fn kill9(pid: u32) {
    let status = Command::new("kill")
        .args(["-KILL", &pid.to_string()])
        .status()
        .unwrap_or_else(|e| panic!("run kill: {e}"));
    assert!(status.success(), "kill -KILL {pid}");
}

/// Waits until `role` of `run_id` runs and the controller traced `min_steps` steps (in
/// `trace`); returns the role's pid. Panics (killing the run) after `cap`, or if the run
/// ended first.
pub fn wait_role_running(
    run: &mut Running,
    run_id: &str,
    role: &str,
    trace: &Path,
    min_steps: usize,
    cap: Duration,
) -> u32 {
    let started = Instant::now();
    loop {
        if let Some(&pid) = role_pids(run_id, Some(role)).first()
            && trace_lines(trace) >= min_steps
        {
            return pid;
        }
        if let Ok(Some(status)) = run.child.try_wait() {
            panic!("sim-loop ended ({status}) before the {role} could be killed");
        }
        if started.elapsed() > cap {
            run.kill_group();
            panic!("the run did not get going within {cap:?}");
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// A run id unique to this test process and moment: `<tag>-<pid>-<nanoseconds, hex>`.
pub fn unique_run_id(tag: &str) -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    format!("{tag}-{}-{nanos:x}", std::process::id())
}

/// An integer field of a JSON object (panics naming the key otherwise).
pub fn u64_of(v: &serde_json::Value, key: &str) -> u64 {
    v[key]
        .as_u64()
        .unwrap_or_else(|| panic!("`{key}`: expected an integer, got {}", v[key]))
}

/// `path` as UTF-8 (panics naming it otherwise: the tests' scratch paths are ASCII).
pub fn utf8(path: &Path) -> &str {
    path.to_str()
        .unwrap_or_else(|| panic!("not UTF-8: {}", path.display()))
}

impl RunFiles {
    /// `--record RRD --summary-json SUMMARY --trace TRACE`.
    pub fn flags(&self) -> Vec<&str> {
        vec![
            "--record",
            utf8(&self.rrd),
            "--summary-json",
            utf8(&self.summary),
            "--trace",
            utf8(&self.trace),
        ]
    }
}

/// Starts `sim-loop SCENARIO FLAGS.. --record .. --summary-json .. --trace ..` (the
/// outputs in `files`) from the repository root.
pub fn start_sim_loop(scenario: &Path, flags: &[&str], files: &RunFiles) -> Running {
    let mut args = vec![utf8(scenario)];
    args.extend_from_slice(flags);
    args.extend(files.flags());
    start(SIM_LOOP, &args, &repo())
}

/// Writes `<dir>/<name>.toml`: planar2 (`robots/planar2.urdf`, q* = (0.6, -0.8), at rest
/// at `initial_q`) on the analytic plant at 200 Hz, with the given `[controller]` body
/// (its sub-tables included), `[realtime]` body and an empty `[expect]`.
pub fn planar2_analytic_scenario(
    dir: &Path,
    name: &str,
    (description, duration_s): (&str, f64),
    initial_q: [f64; 2],
    controller: &str,
    realtime: &str,
) -> PathBuf {
    let urdf = repo().join("robots/planar2.urdf");
    let text = format!(
        r#"name = "{name}"
description = "{description}"
duration_s = {duration_s}

[model]
kind = "urdf"
urdf = "{urdf}"
target_q = [0.6, -0.8]
initial_q = [{q0}, {q1}]
initial_qd = [0.0, 0.0]

[controller]
{controller}
[plant]
kind = "analytic"
step_s = 0.005

[realtime]
{realtime}
[expect]
"#,
        urdf = urdf.display(),
        q0 = initial_q[0],
        q1 = initial_q[1],
    );
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap_or_else(|e| panic!("write {}: {e}", path.display()));
    path
}
