//! `sim-loop`: run one scenario closed loop.
//!
//! By default the three roles (plant, controller, recorder) run as separate OS processes
//! (this executable re-executed with the hidden `--role ROLE --run-id ID`), talking over
//! iceoryx2 shared memory; `--single-process` runs the same code in one process. Without a
//! scenario file the embedded default (the arm7 reach with a push on the rapier plant) is
//! written to a temporary folder and run.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use anyhow::{Context, anyhow};
use feasible_ipc::{Role, RunSpec};
use feasible_runner::{
    Handover, Launch, PlantReport, RunError, RunOptions, SupervisedRun, default_timeouts,
    supervise_run,
};
use feasible_scenario::{RunSummary, Scenario};

use crate::exit::{ABORTED, BAD_INPUT, EXPECTATIONS_FAILED, Failure, OK};
use crate::supervise;

/// The embedded default scenario (a copy of `scenarios/arm7-reach-push.toml`).
const DEFAULT_SCENARIO: &str = include_str!("../scenarios/arm7-reach-push.toml");
/// The robot it uses (`robots/arm7.urdf`).
const DEFAULT_URDF: &str = include_str!("../robots/arm7.urdf");

/// A role of a run (hidden argument of the re-executed processes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RoleArg {
    /// Steps the plant.
    Plant,
    /// Runs the controller.
    Controller,
    /// Writes the recording and the summary.
    Recorder,
}

/// Arguments of `sim-loop`.
#[derive(Debug, clap::Parser)]
#[command(
    name = "sim-loop",
    version,
    about = "Run a scenario closed loop: plant, controller and recorder over iceoryx2, recorded with rerun"
)]
pub struct SimLoopArgs {
    /// Scenario file (default: the embedded arm7 reach with a push at the elbow).
    pub scenario: Option<PathBuf>,
    /// Recording path (default: recordings/<scenario>-<UTC timestamp>.rrd).
    #[arg(long, value_name = "PATH.rrd")]
    pub record: Option<PathBuf>,
    /// Write the run's summary as JSON here.
    #[arg(long, value_name = "PATH")]
    pub summary_json: Option<PathBuf>,
    /// Write one JSON object per control step here.
    #[arg(long, value_name = "PATH.jsonl")]
    pub trace: Option<PathBuf>,
    /// Run plant, controller and recorder in this process (same code, no shared memory).
    #[arg(long, conflicts_with = "realtime")]
    pub single_process: bool,
    /// Real-time mode: the plant is paced by the wall clock at its step, each control
    /// has a deadline, a stale control is held for at most `[realtime] max_stale_periods`
    /// periods, then the plant applies the declared safe fallback (robots only).
    #[arg(long)]
    pub realtime: bool,
    /// Override the scenario's `duration_s` (seconds of simulated time).
    #[arg(long, value_name = "SECONDS", allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// Name the run: ID is its iceoryx2 service prefix `feasible/<ID>` and the name
    /// `feasible target --run-id ID` reaches it by (1 to 64 of `A-Z a-z 0-9 _ - .`;
    /// default: a fresh one). An ID another running run has is refused (exit 2); a run
    /// started with the id of a killed run first removes that run's leftover shared memory.
    #[arg(long, value_name = "ID", conflicts_with = "single_process")]
    pub run_id: Option<String>,
    /// Real time: restart the controller up to N times when it dies; a restarted
    /// controller joins the running run and plans afresh from the plant's newest state
    /// (the plant holds, then falls back, meanwhile). A run that survived its restarts
    /// exits 0 if its expectations hold; `controller_restarts` in the summary counts them.
    #[arg(long, value_name = "N", requires = "realtime")]
    pub restart_controller: Option<u32>,
    /// Internal: run one role of a run.
    #[arg(long, hide = true, value_enum, requires = "run_id")]
    pub role: Option<RoleArg>,
    /// Internal: where the plant role writes its report (JSON).
    #[arg(long, hide = true)]
    pub plant_report: Option<PathBuf>,
}

/// A temporary folder removed on drop.
struct TempDir(PathBuf);

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Writes the embedded default scenario and its URDF to a fresh temporary folder.
fn write_default() -> anyhow::Result<(TempDir, PathBuf)> {
    let dir = std::env::temp_dir().join(format!("feasible-sim-loop-{}", RunSpec::unique_id()));
    let guard = TempDir(dir.clone());
    std::fs::create_dir_all(dir.join("scenarios"))
        .and_then(|()| std::fs::create_dir_all(dir.join("robots")))
        .with_context(|| format!("cannot create {}", dir.display()))?;
    let scenario = dir.join("scenarios").join("arm7-reach-push.toml");
    std::fs::write(&scenario, DEFAULT_SCENARIO)
        .and_then(|()| std::fs::write(dir.join("robots").join("arm7.urdf"), DEFAULT_URDF))
        .with_context(|| format!("cannot write the default scenario to {}", dir.display()))?;
    Ok((guard, scenario))
}

fn load(path: &Path, duration: Option<f64>) -> Result<Scenario, Failure> {
    let mut s = feasible_scenario::load(path).map_err(Failure::bad_input)?;
    if let Some(d) = duration {
        if !(d.is_finite() && d >= s.controller.dt) {
            return Err(Failure::bad_input(anyhow!(
                "--duration {d}: must be a number of seconds of at least one control period \
                 (dt = {} s)",
                s.controller.dt
            )));
        }
        // The same limit as the file's `duration_s`.
        let ratio = d / s.controller.dt;
        if ratio > 1e7 {
            return Err(Failure::bad_input(anyhow!(
                "--duration {d}: at dt = {} s that is {ratio:.3e} steps; at most 1e7 are allowed",
                s.controller.dt
            )));
        }
        s.duration_s = d;
        s.steps = ((d / s.controller.dt) - 1e-9).ceil().max(1.0) as usize;
    }
    Ok(s)
}

fn run_failure(e: RunError) -> Failure {
    if e.is_bad_input() {
        Failure::bad_input(e)
    } else {
        Failure::aborted(e)
    }
}

/// Runs `sim-loop` (parent or role).
pub fn run(a: &SimLoopArgs) -> Result<u8, Failure> {
    if let Some(role) = a.role {
        return run_role(a, role);
    }
    // The run's name first, before anything is written: a bad id, or the id of a run
    // that is going on, is bad input, and the other run's files are left alone.
    let run = if a.single_process {
        None
    } else {
        let run_id = a.run_id.clone().unwrap_or_else(RunSpec::unique_id);
        let spec =
            RunSpec::new(&run_id).map_err(|e| Failure::bad_input(anyhow!("--run-id: {e}")))?;
        let private = claim_private_folder(&run_id)?;
        Some((spec, private))
    };
    let (_temp, scenario_path) = match &a.scenario {
        Some(p) => (None, p.clone()),
        None => {
            let (t, p) = write_default().map_err(Failure::aborted)?;
            (Some(t), p)
        }
    };
    let scenario = load(&scenario_path, a.duration)?;
    let recording = a
        .record
        .clone()
        .unwrap_or_else(|| feasible_record::default_path(&scenario.name));
    // Held (and locked) for the whole run: a second run writing the same recording is
    // refused at once instead of corrupting it.
    let _outputs = check_outputs(&recording, a).inspect_err(|_| {
        // The default name was claimed by creating an empty file: a refused run leaves none.
        if a.record.is_none() {
            let _ = std::fs::remove_file(&recording);
        }
    })?;
    let started = Instant::now();
    let summary = if let Some((spec, private)) = run {
        run_processes(a, (&spec, private), &scenario, &scenario_path, &recording)?
    } else {
        // --single-process (clap rejects it with --realtime and with --run-id)
        let opts = RunOptions {
            recording: Some(recording.clone()),
            trace: a.trace.clone(),
            summary_json: a.summary_json.clone(),
        };
        let summary = feasible_runner::run_in_process(&scenario, &opts)
            .map_err(run_failure)?
            .summary;
        Outcome {
            summary,
            plant: None,
        }
    };
    print_summary(&summary.summary, started.elapsed());
    print_plant(&summary.plant);
    let passed = summary
        .summary
        .expectations
        .as_ref()
        .is_none_or(|e| e.passed);
    Ok(if passed { OK } else { EXPECTATIONS_FAILED })
}

/// Opens every output file of the run before any work starts, so that a path that cannot
/// be written is bad input (exit 2) now rather than an abort after the run: the parent
/// folder must exist, the path must not be a folder or a special file (`/dev/full`), and
/// the file must open for writing. The recording is also locked (an advisory `flock`)
/// for as long as the returned handle lives; a recording locked by another run is refused.
fn check_outputs(recording: &Path, a: &SimLoopArgs) -> Result<std::fs::File, Failure> {
    fn open(path: &Path, flag: &str) -> Result<std::fs::File, Failure> {
        let bad = |why: String| Failure::bad_input(anyhow!("{flag} {}: {why}", path.display()));
        if let Ok(meta) = std::fs::metadata(path) {
            if meta.is_dir() {
                return Err(bad("is a folder, not a file".into()));
            }
            if !meta.is_file() {
                return Err(bad(
                    "is not a regular file (a device or a pipe cannot hold the output)".into(),
                ));
            }
        }
        let parent = path
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        if !parent.is_dir() {
            return Err(bad(format!(
                "the folder {} does not exist",
                parent.display()
            )));
        }
        std::fs::OpenOptions::new()
            .write(true)
            .create(true)
            .truncate(false)
            .open(path)
            .map_err(|e| bad(format!("cannot be opened for writing: {e}")))
    }
    let lock = open(recording, "--record")?;
    if let Err(e) = lock.try_lock() {
        return Err(Failure::bad_input(anyhow!(
            "--record {}: is being written by another run ({e}); give this run another path",
            recording.display()
        )));
    }
    if let Some(p) = &a.summary_json {
        open(p, "--summary-json")?;
    }
    if let Some(p) = &a.trace {
        open(p, "--trace")?;
    }
    Ok(lock)
}

/// The run's private folder, `$TMPDIR/feasible-run-<id>/` (it holds `supervisor.pid`).
pub fn private_folder(run_id: &str) -> PathBuf {
    std::env::temp_dir().join(format!("feasible-run-{run_id}"))
}

/// The pid written in a run's private folder, if readable.
fn run_owner(dir: &Path) -> Option<i32> {
    std::fs::read_to_string(dir.join("supervisor.pid"))
        .ok()
        .and_then(|t| t.trim().parse::<i32>().ok())
}

/// The pid of the supervisor of the run `run_id` if that run is going on (its private
/// folder names a live process).
pub fn running_supervisor(run_id: &str) -> Option<i32> {
    run_owner(&private_folder(run_id))
        .filter(|&pid| nix::sys::signal::kill(nix::unistd::Pid::from_raw(pid), None).is_ok())
}

/// Creates the run's private folder for the roles' hand-over files,
/// `$TMPDIR/feasible-run-<id>/`, holding the supervisor's pid. A folder left by a run whose
/// supervisor is gone (it was SIGKILLed) is taken over; one whose supervisor is alive means
/// a run with this id is going on: bad input, since the two would share its shared memory.
fn claim_private_folder(run_id: &str) -> Result<TempDir, Failure> {
    let dir = private_folder(run_id);
    let pid_file = dir.join("supervisor.pid");
    for _ in 0..2 {
        match std::fs::create_dir(&dir) {
            Ok(()) => {
                let guard = TempDir(dir.clone());
                std::fs::write(&pid_file, std::process::id().to_string())
                    .with_context(|| format!("cannot write {}", pid_file.display()))
                    .map_err(Failure::aborted)?;
                return Ok(guard);
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                // A supervisor that has just created the folder writes its pid a moment
                // later: an unreadable pid is read again before the folder counts as
                // left behind.
                let mut owner = None;
                for _ in 0..20 {
                    owner = run_owner(&dir);
                    if owner.is_some() {
                        break;
                    }
                    std::thread::sleep(Duration::from_millis(10));
                }
                let alive = owner.is_some_and(|pid| {
                    nix::sys::signal::kill(nix::unistd::Pid::from_raw(pid), None).is_ok()
                });
                if alive {
                    return Err(Failure::bad_input(anyhow!(
                        "--run-id {run_id}: a run with this id is going on (supervisor pid {}); \
                         give this run another id",
                        owner.unwrap_or_default()
                    )));
                }
                // Left by a killed run: its roles are gone too (they die with their parent).
                let _ = std::fs::remove_dir_all(&dir);
            }
            Err(e) => {
                return Err(Failure::aborted(anyhow!(
                    "cannot create the run's private folder {}: {e}",
                    dir.display()
                )));
            }
        }
    }
    Err(Failure::aborted(anyhow!(
        "cannot take over the run's private folder {}",
        dir.display()
    )))
}

/// What a run produced: the recorder's summary and the plant's report.
struct Outcome {
    summary: RunSummary,
    plant: Option<PlantReport>,
}

/// Runs the three roles as processes of this executable (`feasible_runner::supervisor`
/// starts and watches them), writes the summary (`--summary-json`) and turns what
/// happened into an outcome or a failure with its exit code.
fn run_processes(
    a: &SimLoopArgs,
    (spec, private): (&RunSpec, TempDir),
    scenario: &Scenario,
    scenario_path: &Path,
    recording: &Path,
) -> Result<Outcome, Failure> {
    let exe = std::env::current_exe()
        .context("cannot find the sim-loop executable to start the roles")
        .map_err(Failure::aborted)?;
    let command = |role: Role, handover: &Handover| {
        role_command(a, (&exe, spec), scenario_path, recording, role, handover)
    };
    // The roles' hand-over files live in the run's own folder (claimed at the start),
    // removed with it.
    let launch = Launch {
        spec,
        scenario,
        private: &private.0,
        recording,
        realtime: a.realtime,
        restart_controller: a.restart_controller.unwrap_or(0),
    };
    let run = supervise_run(&launch, &command).map_err(|e| Failure::aborted(anyhow!(e)))?;
    let ctrl_c = run.interrupt.is_some();
    let mut write_failed: Option<anyhow::Error> = None;
    if let (Some(p), Ok(s)) = (&a.summary_json, &run.summary) {
        let written = s
            .to_json()
            .map_err(std::io::Error::other)
            .and_then(|text| std::fs::write(p, text + "\n"));
        if let Err(e) = written {
            write_failed = Some(anyhow!("cannot write the summary {}: {e}", p.display()));
        }
    }
    if let Some(e) = write_failed.filter(|_| run.failed.is_empty() && !ctrl_c) {
        if let Ok(s) = run.recorded() {
            print_summary(s, Duration::ZERO);
        }
        return Err(Failure::aborted(e));
    }
    if run.failed.is_empty() && !ctrl_c {
        let summary = run.recorded().map_err(|e| Failure::aborted(anyhow!(e)))?;
        return Ok(Outcome {
            summary: summary.clone(),
            plant: run.plant,
        });
    }
    if let Ok(s) = run.recorded() {
        print_summary(s, Duration::ZERO);
    }
    print_plant(&run.plant);
    Err(run_aborted(&run, scenario, scenario_path, recording))
}

/// The command line of one role: this executable with the scenario, `--role`, the run's
/// id, the options the roles share and the role's own outputs.
fn role_command(
    a: &SimLoopArgs,
    (exe, spec): (&Path, &RunSpec),
    scenario_path: &Path,
    recording: &Path,
    role: Role,
    handover: &Handover,
) -> Command {
    let mut c = Command::new(exe);
    c.arg(scenario_path)
        .args(["--role", role.as_str(), "--run-id", spec.run_id()]);
    if let Some(d) = a.duration {
        c.arg("--duration").arg(d.to_string());
    }
    if a.realtime {
        c.arg("--realtime");
    }
    match role {
        Role::Plant => {
            c.arg("--plant-report").arg(&handover.plant_report);
        }
        Role::Controller => {
            if let Some(t) = &a.trace {
                c.arg("--trace").arg(t);
            }
        }
        Role::Recorder => {
            c.arg("--record")
                .arg(recording)
                .arg("--summary-json")
                .arg(&handover.summary);
        }
    }
    c
}

/// The failure of a run whose roles did not all succeed, or that was interrupted: bad
/// input when a role rejected the scenario, else an abort (or the signal's exit code)
/// naming what happened, the role that failed first, and the recording.
fn run_aborted(
    run: &SupervisedRun,
    scenario: &Scenario,
    scenario_path: &Path,
    recording: &Path,
) -> Failure {
    let failed = &run.failed;
    if failed.iter().any(|o| o.code == Some(i32::from(BAD_INPUT))) {
        return Failure::bad_input(anyhow!(
            "{}: rejected by the {} role (see its message above)",
            scenario_path.display(),
            failed
                .iter()
                .map(|o| o.name)
                .collect::<Vec<_>>()
                .join(" and ")
        ));
    }
    let mut why: Vec<String> = failed
        .iter()
        .map(|o| match (o.killed, o.code) {
            (true, _) => format!("the {} role was stopped by the supervisor", o.name),
            (false, Some(c)) => format!("the {} role exited with status {c}", o.name),
            (false, None) => format!("the {} role was killed by a signal", o.name),
        })
        .collect();
    if run.recorder_lost {
        let steps = run.plant.as_ref().map_or(0, |r| r.steps);
        eprintln!(
            "sim-loop: the recorder was lost: the recording {} is cut short{}; control {} \
             ({steps} of {} steps)",
            recording.display(),
            if run.summary_from_recorder {
                ", and the summary covers only the steps it recorded"
            } else {
                " and the summary has no step data"
            },
            if run.plant_ok {
                "ran to the end"
            } else {
                "did not finish"
            },
            scenario.steps
        );
        why.push(format!(
            "recorder lost, control ran {steps} of {} steps",
            scenario.steps
        ));
    }
    // The role that died on a signal (killed from outside) is the cause; otherwise the
    // first that failed in launch order.
    let first = failed
        .iter()
        .find(|o| o.code.is_none() && !o.killed)
        .or(failed.first())
        .map_or("run", |o| o.name);
    let reason = match run.interrupt {
        Some(signal) if why.is_empty() => format!("interrupted by {}", signal.name()),
        Some(signal) => format!("interrupted by {}: {}", signal.name(), why.join("; ")),
        None => why.join("; "),
    };
    Failure {
        code: run
            .interrupt
            .map_or(ABORTED, supervise::Interrupt::exit_code),
        error: anyhow!(
            "run aborted ({first} first): {reason}; recording: {}",
            recording.display()
        ),
    }
}

/// Prints the plant's real-time figures (nothing for lockstep runs).
fn print_plant(r: &Option<PlantReport>) {
    let Some(r) = r.as_ref().filter(|r| r.realtime) else {
        return;
    };
    println!(
        "  real time              plant {:.0} Hz, control {:.0} Hz, {} fallback after {} stale period(s)",
        r.plant_rate_hz, r.control_rate_hz, r.fallback, r.max_stale_periods
    );
    println!(
        "  deadlines              {} missed ({} with the state published after the deadline), {} late controls, {} overruns",
        r.deadline_misses, r.misses_published_late, r.late_controls, r.overruns
    );
    if r.controller_restarts > 0 || r.controller_lost_at_step.is_some() {
        println!(
            "  controller             lost at step {}, {} restart(s) joined at step(s) {:?}",
            r.controller_lost_at_step
                .map_or_else(|| "-".to_owned(), |k| k.to_string()),
            r.controller_restarts,
            r.controller_rejoined_at_steps
        );
    }
    println!(
        "  fallback steps         {}{}",
        r.fallback_steps,
        r.first_fallback_step
            .map_or_else(String::new, |k| format!(" (from step {k})"))
    );
    let l = &r.loop_latency_us;
    println!(
        "  loop latency (us)      p50 {:.1}, p99 {:.1}, p99.9 {:.1}, max {:.1} ({} controls)",
        l.p50, l.p99, l.p999, l.max, l.samples
    );
    let j = &r.step_jitter_us;
    println!(
        "  step jitter (us)       p50 {:.1}, p99 {:.1}, p99.9 {:.1}, max {:.1}",
        j.p50, j.p99, j.p999, j.max
    );
    let o = &r.os;
    let ms = |v: Option<f64>| v.map_or_else(|| "-".to_owned(), |v| format!("{v:.0}"));
    let n = |v: Option<u64>| v.map_or_else(|| "-".to_owned(), |v| v.to_string());
    println!(
        "  os                     steal {} ms (cpus {}; machine {} ms), plant run-queue wait {} ms, \
         {} involuntary switches, load {}",
        ms(o.steal_ms),
        o.steal_cpus,
        ms(o.machine_steal_ms),
        ms(o.runqueue_wait_ms),
        n(o.involuntary_switches),
        o.load_1min
            .map(|l| l.map_or_else(|| "-".to_owned(), |l| format!("{l:.2}")))
            .join(" -> ")
    );
    let (so, w, wc) = (&r.sleep_overshoot_us, &r.work_us, &r.work_cpu_us);
    println!(
        "  stalls (us)            sleep overshoot p50 {:.1} p99 {:.1} max {:.1}; work p99 {:.1} max {:.1} \
         (cpu p99 {:.1} max {:.1}); off-cpu while working {:.0} ms",
        so.p50, so.p99, so.max, w.p99, w.max, wc.p99, wc.max, r.work_off_cpu_ms
    );
    for (role, got) in &r.scheduling {
        println!("  scheduling {role:<11} {got}");
    }
}

fn run_role(a: &SimLoopArgs, role: RoleArg) -> Result<u8, Failure> {
    // Latch Ctrl-C from the start (before the endpoints exist, e.g. while the terminal set
    // is designed), so that every role stops through its own bounded waits.
    let _ = iceoryx2_bb_posix::signal::SignalHandler::last_signal();
    supervise::die_with_parent();
    let name = match role {
        RoleArg::Plant => "plant",
        RoleArg::Controller => "controller",
        RoleArg::Recorder => "recorder",
    };
    let path = a
        .scenario
        .clone()
        .ok_or_else(|| Failure::bad_input(anyhow!("--role needs the scenario file")))?;
    let scenario = load(&path, a.duration)?;
    let run_id = a.run_id.as_deref().unwrap_or_default();
    let spec = RunSpec::new(run_id)
        .map_err(Failure::bad_input)?
        .with_timeouts(default_timeouts());
    if a.realtime {
        // `[realtime] scheduling` (SCHED_FIFO, cores), before this role starts a thread;
        // refused parts are reported in the summary, never fatal.
        let ipc_role = match role {
            RoleArg::Plant => feasible_ipc::Role::Plant,
            RoleArg::Controller => feasible_ipc::Role::Controller,
            RoleArg::Recorder => feasible_ipc::Role::Recorder,
        };
        feasible_runner::apply_role_scheduling(&scenario.realtime.scheduling, run_id, ipc_role);
    }
    let result = match role {
        RoleArg::Plant => feasible_runner::run_plant_role_reporting(
            &scenario,
            &spec,
            a.realtime,
            a.plant_report.as_deref(),
        )
        .map(|_| ()),
        RoleArg::Controller => {
            feasible_runner::run_controller_role(&scenario, &spec, a.trace.as_deref())
        }
        RoleArg::Recorder => {
            let opts = RunOptions {
                recording: a.record.clone(),
                trace: None,
                summary_json: a.summary_json.clone(),
            };
            let mut progress = Progress::new();
            let r = feasible_runner::run_recorder_role_with(
                &scenario,
                &spec,
                &opts,
                a.realtime,
                &mut |k, n| progress.show(k, n),
            );
            progress.done();
            r.map(|_| ())
        }
    };
    if supervise::supervisor_gone() {
        // Nobody will read the hand-over files in the run's private folder: remove them,
        // and the folder once it is empty (the last role out removes it).
        let handover = [a.plant_report.as_ref(), a.summary_json.as_ref()];
        for p in handover.into_iter().flatten() {
            let private = p.parent().filter(|d| {
                d.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| n.starts_with("feasible-run-"))
            });
            if let Some(d) = private {
                let _ = std::fs::remove_file(p);
                let _ = std::fs::remove_file(d.join("supervisor.pid"));
                let _ = std::fs::remove_dir(d);
            }
        }
    }
    match result {
        Ok(()) => Ok(OK),
        Err(e) => Err(Failure {
            code: if e.is_bad_input() { BAD_INPUT } else { ABORTED },
            error: anyhow!(e).context(format!("{name} role")),
        }),
    }
}

/// A progress line on stderr once a run takes longer than 2 s.
struct Progress {
    start: Instant,
    last: Option<Instant>,
}

impl Progress {
    fn new() -> Self {
        Progress {
            start: Instant::now(),
            last: None,
        }
    }

    fn show(&mut self, k: u64, n: u64) {
        // A progress line is for a person at a terminal; in a log file it is noise.
        if !std::io::IsTerminal::is_terminal(&std::io::stderr()) {
            return;
        }
        let now = Instant::now();
        if now.duration_since(self.start) < Duration::from_secs(2)
            || self
                .last
                .is_some_and(|l| now.duration_since(l) < Duration::from_millis(500))
        {
            return;
        }
        self.last = Some(now);
        let pct = if n == 0 {
            100.0
        } else {
            100.0 * k as f64 / n as f64
        };
        eprint!(
            "\rsim-loop: step {k}/{n} ({pct:.0}%), {:.1} s elapsed   ",
            now.duration_since(self.start).as_secs_f64()
        );
    }

    fn done(&self) {
        if self.last.is_some() {
            eprintln!();
        }
    }
}

fn fmt_opt(v: Option<f64>) -> String {
    v.map_or_else(|| "never".to_owned(), |t| format!("{t:.3} s"))
}

/// Prints the human summary table.
pub fn print_summary(s: &RunSummary, wall: Duration) {
    let c = &s.counts;
    println!();
    println!("  scenario               {}", s.scenario);
    println!(
        "  plant / robot          {} / {}",
        s.plant,
        s.robot.as_deref().unwrap_or("-")
    );
    if wall > Duration::ZERO {
        println!(
            "  steps                  {} ({:.3} s simulated, {:.1} s wall)",
            s.steps,
            s.duration_s,
            wall.as_secs_f64()
        );
    } else {
        println!(
            "  steps                  {} ({:.3} s simulated)",
            s.steps, s.duration_s
        );
    }
    if s.steps < s.steps_expected || s.recording_lost_steps > 0 {
        println!(
            "  INCOMPLETE             {} of {} steps recorded ({} lost by the recorder)",
            s.steps, s.steps_expected, s.recording_lost_steps
        );
    }
    println!(
        "  entered W at           {}",
        fmt_opt(s.entered_terminal_set_at_s)
    );
    println!("  final |x|              {:.3e}", s.final_state_norm);
    println!(
        "  max violation          state {:.3e}, input {:.3e}",
        s.max_state_violation, s.max_input_violation
    );
    println!(
        "  modes                  local {}, warm-start {}, recomputed {}, restarted {}, failed {}{}",
        c.local,
        c.warm_start,
        c.recomputed,
        c.restarted,
        c.failed,
        if c.missing > 0 {
            format!(", missing {}", c.missing)
        } else {
            String::new()
        }
    );
    println!(
        "  failures               {} at {:?} s",
        s.failure_times_s.len(),
        s.failure_times_s
    );
    println!("  certificate violations {}", s.certificate_violations);
    println!(
        "  solve time (us)        p50 {:.0}, p99 {:.0}, max {:.0}",
        s.solve_time_us.p50, s.solve_time_us.p99, s.solve_time_us.max
    );
    match &s.expectations {
        Some(e) if e.passed => println!("  expectations           passed"),
        Some(e) => {
            println!("  expectations           FAILED");
            for f in &e.failed {
                println!("    - {f}");
            }
        }
        None => println!("  expectations           (none)"),
    }
    match &s.recording {
        Some(p) => println!("  recording              {}", p.display()),
        None => println!("  recording              (none)"),
    }
}
