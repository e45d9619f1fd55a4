//! criterion benchmark of the IPC round trip over real iceoryx2 services: the plant
//! publishes an arm7-sized `State` (7 joints: q, qd), an echo controller answers with
//! diagnostics then a `Control` ([`feasible_bench::ipc::echo_reply`]), and the plant takes it
//! ([`PlantEndpoint::exchange`], the lockstep path; the real-time path is the same
//! publish plus a deadline-bounded wait). Variants:
//!
//! * `threads`: the echo controller on a second thread of this process;
//! * `processes`: the echo controller in a child process (this bench binary re-executed);
//! * `processes_fifo_pinned`: the same with both sides under `SCHED_FIFO` and pinned to
//!   different CPUs (plant CPU 0, controller CPU 1); when the OS refuses (no
//!   `CAP_SYS_NICE`, one CPU) it runs as it can and says so on stderr;
//! * `processes_fifo_same_core`: both under `SCHED_FIFO` on CPU 0 (the layout of
//!   `scenarios/arm7/realtime-1khz.toml`: the plant at the higher priority).
//!
//! `cargo bench -p feasible-bench --bench ipc_round_trip` (release). A wake-up of a blocked
//! process is most of the time, so the figures depend on the machine and its load; they
//! are reported in BENCHMARKS.md, never asserted.
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]

use std::process::{Child, Command};
use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group};
use feasible_bench::ipc::run_echo_controller;
use feasible_ipc::{ControllerEndpoint, PlantEndpoint, RunSpec, State, Timeouts};

/// Set in the child: the run id it serves as echo controller.
const CHILD_RUN_VAR: &str = "FEASIBLE_IPC_BENCH_CHILD_RUN";
/// Set in the child: the CPU on which to take SCHED_FIFO.
const CHILD_SCHED_VAR: &str = "FEASIBLE_IPC_BENCH_CHILD_FIFO_CORE";
/// Joints of the state (arm7).
const JOINTS: usize = 7;
/// SCHED_FIFO priorities of the plant side and the controller side (as the `[realtime]`
/// defaults).
const PLANT_PRIORITY: u8 = 80;
const CONTROLLER_PRIORITY: u8 = 70;

fn timeouts() -> Timeouts {
    Timeouts {
        period: Duration::from_millis(100),
        max_periods: 100,
        connect: Duration::from_secs(30),
    }
}

fn spec(tag: &str) -> RunSpec {
    RunSpec::new(&format!("bench-{tag}-{}", RunSpec::unique_id()))
        .unwrap()
        .with_timeouts(timeouts())
}

/// The plant's side of one benchmark: exchanges arm7 states with whichever controller
/// serves `spec`, timed by criterion; then ends the run.
struct Plant {
    endpoint: PlantEndpoint,
    state: State,
    seq: u64,
}

impl Plant {
    fn connect(spec: &RunSpec) -> Plant {
        let mut endpoint = PlantEndpoint::create(spec).unwrap();
        endpoint.wait_for_controller().unwrap();
        let q: Vec<f64> = (0..JOINTS).map(|i| 0.1 * i as f64).collect();
        let qd = vec![0.0; JOINTS];
        let state = State::robot(0, 0.0, &q, &qd).unwrap();
        Plant {
            endpoint,
            state,
            seq: 0,
        }
    }

    /// `iters` round trips; their total time.
    fn run(&mut self, iters: u64) -> Duration {
        let start = Instant::now();
        for _ in 0..iters {
            self.state.seq = self.seq;
            self.state.t = self.seq as f64 * 1e-3;
            let c = self.endpoint.exchange(&self.state).unwrap();
            debug_assert_eq!(c.seq, self.seq);
            self.seq += 1;
        }
        start.elapsed()
    }

    fn finish(mut self) {
        self.endpoint
            .finish(self.seq, self.seq as f64 * 1e-3)
            .unwrap();
    }
}

/// Pins the calling thread to `core` and, if `fifo`, puts it under SCHED_FIFO at
/// `priority`. Returns what was refused (empty when all was granted).
fn realtime_thread(core: usize, priority: u8) -> Vec<String> {
    use thread_priority::{
        RealtimeThreadSchedulePolicy, ThreadPriority, ThreadSchedulePolicy,
        set_thread_priority_and_policy, thread_native_id,
    };
    let mut refused = Vec::new();
    let mut set = nix::sched::CpuSet::new();
    let pinned = set
        .set(core)
        .and_then(|()| nix::sched::sched_setaffinity(nix::unistd::Pid::from_raw(0), &set));
    if let Err(e) = pinned {
        refused.push(format!("core {core}: {e:?}"));
    }
    let fifo = ThreadPriority::Crossplatform(priority.try_into().unwrap());
    if let Err(e) = set_thread_priority_and_policy(
        thread_native_id(),
        fifo,
        ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
    ) {
        refused.push(format!("fifo:{priority}: {e}"));
    }
    refused
}

/// The child process: serves one run as the echo controller, then exits.
fn child_main(run_id: &str) {
    if let Some(core) = std::env::var(CHILD_SCHED_VAR)
        .ok()
        .and_then(|v| v.parse::<usize>().ok())
    {
        for r in realtime_thread(core, CONTROLLER_PRIORITY) {
            eprintln!("round_trip bench (controller process): refused {r}");
        }
    }
    let spec = RunSpec::new(run_id).unwrap().with_timeouts(timeouts());
    let mut endpoint = ControllerEndpoint::create(&spec).unwrap();
    run_echo_controller(&mut endpoint).unwrap();
}

fn spawn_child(spec: &RunSpec, fifo_core: Option<usize>) -> Child {
    let mut cmd = Command::new(std::env::current_exe().unwrap());
    cmd.env(CHILD_RUN_VAR, spec.run_id());
    if let Some(core) = fifo_core {
        cmd.env(CHILD_SCHED_VAR, core.to_string());
    }
    cmd.spawn().unwrap()
}

fn configure(group: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>) {
    group
        .sample_size(30)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3));
}

fn threads(crit: &mut Criterion) {
    let spec = spec("threads");
    let controller_spec = spec.clone();
    let controller = std::thread::spawn(move || {
        let mut endpoint = ControllerEndpoint::create(&controller_spec).unwrap();
        run_echo_controller(&mut endpoint).unwrap()
    });
    let mut plant = Plant::connect(&spec);
    let mut group = crit.benchmark_group("ipc_round_trip");
    configure(&mut group);
    group.bench_function("threads", |b| b.iter_custom(|iters| plant.run(iters)));
    group.finish();
    plant.finish();
    controller.join().unwrap();
}

/// `controller_core`: `None` for time sharing, else both sides FIFO, the plant on CPU 0
/// and the controller on that CPU.
fn processes_with(crit: &mut Criterion, name: &str, controller_core: Option<usize>) {
    let fifo = controller_core.is_some();
    let spec = spec(name);
    let mut child = spawn_child(&spec, controller_core);
    let mut plant = Plant::connect(&spec);
    let mut group = crit.benchmark_group("ipc_round_trip");
    configure(&mut group);
    if fifo {
        let refused = realtime_thread(0, PLANT_PRIORITY);
        for r in &refused {
            eprintln!("round_trip bench (plant side): refused {r}");
        }
    }
    group.bench_function(name, |b| b.iter_custom(|iters| plant.run(iters)));
    group.finish();
    if fifo {
        // Back to time sharing (thread-priority maps 47 to nice 0), unpinned, for
        // whatever runs after.
        use thread_priority::{
            NormalThreadSchedulePolicy, ThreadPriority, ThreadSchedulePolicy,
            set_thread_priority_and_policy, thread_native_id,
        };
        let _ = set_thread_priority_and_policy(
            thread_native_id(),
            ThreadPriority::Crossplatform(47u8.try_into().unwrap()),
            ThreadSchedulePolicy::Normal(NormalThreadSchedulePolicy::Other),
        );
        let mut all = nix::sched::CpuSet::new();
        for c in 0..std::thread::available_parallelism().map_or(1, usize::from) {
            let _ = all.set(c);
        }
        let _ = nix::sched::sched_setaffinity(nix::unistd::Pid::from_raw(0), &all);
    }
    plant.finish();
    let status = child.wait().unwrap();
    assert!(status.success(), "echo controller process: {status}");
}

fn processes(crit: &mut Criterion) {
    processes_with(crit, "processes", None);
}

fn processes_fifo_pinned(crit: &mut Criterion) {
    processes_with(crit, "processes_fifo_pinned", Some(1));
}

fn processes_fifo_same_core(crit: &mut Criterion) {
    processes_with(crit, "processes_fifo_same_core", Some(0));
}

criterion_group!(
    benches,
    threads,
    processes,
    processes_fifo_pinned,
    processes_fifo_same_core
);

fn main() {
    if let Ok(run_id) = std::env::var(CHILD_RUN_VAR) {
        child_main(&run_id);
        return;
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
