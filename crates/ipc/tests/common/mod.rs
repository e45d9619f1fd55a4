//! Shared helpers of the integration tests: the per-thread allocation counter (from
//! `feasible-testkit`), child-process roles (the test binary re-executed with
//! `--exact processes::child_entry`), run specs with private iceoryx2 file prefixes, and
//! residue checks.
#![allow(clippy::unwrap_used)]
#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use feasible_bench::ipc::echo_reply;
use feasible_ipc::{ControllerEndpoint, RunSpec, StateEvent, Timeouts};

pub use feasible_testkit::allocations;

/// An echo controller on a thread of its own that counts its allocations per call, from
/// state [`WARMUP`] on: the thread returns `(wait_state, publish)` allocations when the
/// end-of-run marker comes. With `answer = false` it never publishes (every poll of the
/// plant misses its deadline) and returns `(wait_state, 0)`.
pub fn spawn_counting_echo(spec: &RunSpec, answer: bool) -> std::thread::JoinHandle<(u64, u64)> {
    let spec = spec.clone();
    std::thread::spawn(move || {
        let mut endpoint = ControllerEndpoint::create(&spec).unwrap();
        let (mut wait, mut publish) = (0u64, 0u64);
        loop {
            let a = allocations();
            let event = endpoint.wait_state().unwrap();
            let b = allocations();
            match event {
                StateEvent::Step(s) => {
                    if answer {
                        let (c, d) = echo_reply(&s);
                        endpoint.publish(&c, &d).unwrap();
                    }
                    if s.seq >= WARMUP {
                        wait += b - a;
                        publish += allocations() - b;
                    }
                }
                StateEvent::EndOfRun(_) => return (wait, publish),
                StateEvent::Refused { .. } => panic!("refused"),
            }
        }
    })
}

/// Environment variables that select a child role.
pub const ROLE_VAR: &str = "FEASIBLE_IPC_TEST_ROLE";
/// Run id passed to the child.
pub const RUN_VAR: &str = "FEASIBLE_IPC_TEST_RUN";
/// Private iceoryx2 file prefix passed to the child.
pub const PREFIX_VAR: &str = "FEASIBLE_IPC_TEST_PREFIX";
/// Step from which the child counts allocations.
pub const WARMUP_VAR: &str = "FEASIBLE_IPC_TEST_WARMUP";
/// The run's timeouts passed to the child, `period_ms,max_periods,connect_ms`: every
/// process of a run uses the same.
pub const TIMEOUTS_VAR: &str = "FEASIBLE_IPC_TEST_TIMEOUTS";

/// Steps excluded from allocation counting (connections are established on the first ones).
pub const WARMUP: u64 = 10;

/// Short bounded timeouts for tests: 50 ms periods, 40 silent periods, 20 s to connect
/// (a loaded CI machine may be slow to start the child).
pub fn test_timeouts() -> Timeouts {
    Timeouts {
        period: Duration::from_millis(50),
        max_periods: 40,
        connect: Duration::from_secs(20),
    }
}

/// A test's run: a unique run id and a private iceoryx2 file prefix, so tests never see
/// each other. Dereferences to the [`RunSpec`]. On drop it removes the one file iceoryx2
/// keeps per file prefix on purpose (see [`shm_residue`]), so private prefixes do not
/// pile up in /dev/shm.
pub struct TestRun {
    spec: RunSpec,
}

impl std::ops::Deref for TestRun {
    type Target = RunSpec;
    fn deref(&self) -> &RunSpec {
        &self.spec
    }
}

impl TestRun {
    /// Replaces the spec (builder methods consume it).
    pub fn map(mut self, f: impl FnOnce(RunSpec) -> RunSpec) -> TestRun {
        self.spec = f(self.spec.clone());
        self
    }
}

impl Drop for TestRun {
    fn drop(&mut self) {
        let prefix = file_prefix(self.spec.run_id());
        for file in files_with_prefix(Path::new("/dev/shm"), &prefix) {
            if file.ends_with(".global_mgmt") {
                let _ = std::fs::remove_file(file);
            }
        }
    }
}

/// A fresh test run tagged `tag`.
pub fn test_spec(tag: &str) -> TestRun {
    spec_with(tag, test_timeouts())
}

/// A fresh test run for the no-allocation tests: a 2 s timeout period (10 of them before a
/// silent peer is a timeout). When a period passes without the awaited message, the
/// waiting side checks its peer's liveness, and that check allocates (it lists the run's
/// nodes; documented on the endpoints). With 50 ms periods a loaded machine that
/// deschedules one side that long made a correct exchange count allocations; what these
/// tests count is the exchange while both sides keep pace.
pub fn alloc_spec(tag: &str) -> TestRun {
    spec_with(
        tag,
        Timeouts {
            period: Duration::from_secs(2),
            max_periods: 10,
            connect: Duration::from_secs(20),
        },
    )
}

fn spec_with(tag: &str, timeouts: Timeouts) -> TestRun {
    let id = format!("{tag}-{}", RunSpec::unique_id());
    let prefix = file_prefix(&id);
    TestRun {
        spec: RunSpec::new(&id)
            .unwrap()
            .with_file_prefix(&prefix)
            .unwrap()
            .with_timeouts(timeouts),
    }
}

/// The private iceoryx2 file prefix of a run id.
pub fn file_prefix(run_id: &str) -> String {
    // iceoryx2 file names: keep it short and plain.
    let short: String = run_id
        .chars()
        .filter(|c| c.is_ascii_alphanumeric())
        .collect();
    format!("fsbt{short}_")
}

/// The spec a child rebuilds from its environment (same id, prefix and timeouts).
pub fn child_spec() -> RunSpec {
    let id = std::env::var(RUN_VAR).unwrap();
    let prefix = std::env::var(PREFIX_VAR).unwrap();
    let t: Vec<u64> = std::env::var(TIMEOUTS_VAR)
        .unwrap()
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    RunSpec::new(&id)
        .unwrap()
        .with_file_prefix(&prefix)
        .unwrap()
        .with_timeouts(Timeouts {
            period: Duration::from_millis(t[0]),
            max_periods: u32::try_from(t[1]).unwrap(),
            connect: Duration::from_millis(t[2]),
        })
}

/// Re-executes this test binary as `role` for `spec`'s run (it runs only `processes::child_entry`).
pub fn spawn_child(role: &str, spec: &RunSpec) -> Child {
    let exe = std::env::current_exe().unwrap();
    Command::new(exe)
        .args([
            "--exact",
            "processes::child_entry",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(ROLE_VAR, role)
        .env(RUN_VAR, spec.run_id())
        .env(PREFIX_VAR, file_prefix(spec.run_id()))
        .env(WARMUP_VAR, WARMUP.to_string())
        .env(TIMEOUTS_VAR, {
            let t = spec.timeouts();
            format!(
                "{},{},{}",
                t.period.as_millis(),
                t.max_periods,
                t.connect.as_millis()
            )
        })
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap()
}

/// Waits for the child and returns the `key=value` pairs of its `CHILD` report line.
pub fn child_report(mut child: Child) -> (bool, Vec<(String, u64)>) {
    let stdout = child.stdout.take().unwrap();
    let mut pairs = Vec::new();
    for line in BufReader::new(stdout).lines() {
        let line = line.unwrap();
        // libtest prints `test processes::child_entry ... ` before the output on the same line.
        if let Some((_, rest)) = line.split_once("CHILD ") {
            for kv in rest.split_whitespace() {
                if let Some((k, v)) = kv.split_once('=') {
                    pairs.push((k.to_owned(), v.parse().unwrap()));
                }
            }
        }
    }
    let ok = child.wait().unwrap().success();
    (ok, pairs)
}

/// Looks a value up in a child report.
pub fn get(pairs: &[(String, u64)], key: &str) -> u64 {
    pairs
        .iter()
        .find(|(k, _)| k == key)
        .map(|(_, v)| *v)
        .unwrap_or_else(|| panic!("child report has no {key}: {pairs:?}"))
}

/// Files under `dir` (recursively) whose name starts with `prefix`.
pub fn files_with_prefix(dir: &Path, prefix: &str) -> Vec<String> {
    let mut found = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return found;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        let name = entry.file_name().to_string_lossy().into_owned();
        if name.starts_with(prefix) {
            found.push(path.display().to_string());
        }
        if path.is_dir() {
            found.extend(files_with_prefix(&path, prefix));
        }
    }
    found
}

/// Every file of the run's private prefix in /dev/shm and /tmp/iceoryx2, except the one
/// iceoryx2 keeps per domain (file prefix) on purpose: `<prefix>..._node.<version>.global_mgmt`,
/// a persistent 4-byte node counter shared by every node of the domain (not owned by
/// any node, so never removed by node cleanup; with the default prefix it is one file
/// for the whole machine, not one per run).
pub fn shm_residue(spec: &RunSpec) -> Vec<String> {
    let prefix = file_prefix(spec.run_id());
    let mut files = files_with_prefix(Path::new("/dev/shm"), &prefix);
    files.extend(files_with_prefix(Path::new("/tmp/iceoryx2"), &prefix));
    files.retain(|f| !f.ends_with(".global_mgmt"));
    files
}
