//! A run of three processes: the supervisor starts the recorder, the controller and the
//! plant (the application's executable re-run once per role, [`RoleCommand`]), watches
//! them ([`watch`]), restarts a dead controller on request, and gathers what they left:
//! the plant's report and the recorder's summary, merged into a [`SupervisedSummary`].
//!
//! Who keeps going when a role fails: without the recorder, plant and controller run to
//! the end (the recorder is never on the control path); in real time, without the
//! controller, the plant runs to the end on its fallback. Otherwise the survivors get one
//! second to notice the lost peer themselves.
//!
//! The command lines and what the outcome means to a user (messages, exit codes) are the
//! application's.

mod summary;
pub mod watch;

pub use summary::{PlantFigures, PlantSide, SummaryBody, SupervisedSummary};

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use feasible_ipc::{Role, RunSpec};
use feasible_scenario::{RunSummary, Scenario};

use crate::error::RunError;
use crate::realtime::PlantReport;
use watch::{Interrupt, RoleOutcome};

/// What the supervisor needs to know of a run.
pub struct Launch<'a> {
    /// The run's name and services.
    pub spec: &'a RunSpec,
    /// The scenario (its duration bounds the run's wall-clock time).
    pub scenario: &'a Scenario,
    /// The run's private folder, for the roles' hand-over files (removed after reading).
    pub private: &'a Path,
    /// The recording's path (named in a summary written without the recorder).
    pub recording: &'a Path,
    /// A real-time run (a lost controller is survivable then).
    pub realtime: bool,
    /// How many times a dead controller may be restarted.
    pub restart_controller: u32,
}

/// The files a role hands over to the supervisor.
#[derive(Debug, Clone)]
pub struct Handover {
    /// Where the recorder writes its summary.
    pub summary: PathBuf,
    /// Where the plant writes its [`PlantReport`].
    pub plant_report: PathBuf,
}

/// The command that starts a role (the application's command line for it, which names
/// the hand-over file of the role).
pub type RoleCommand<'a> = dyn Fn(Role, &Handover) -> Command + 'a;

/// How a supervised run ended.
#[derive(Debug)]
pub struct SupervisedRun {
    /// The roles that failed, in launch order (a controller replaced by a restart, or
    /// lost and then followed by a restarted one to the end, is a survived fault, not a
    /// failure).
    pub failed: Vec<RoleOutcome>,
    /// The termination signal the supervisor received and forwarded.
    pub interrupt: Option<Interrupt>,
    /// The plant's report, if it wrote one.
    pub plant: Option<PlantReport>,
    /// The plant role exited with status 0.
    pub plant_ok: bool,
    /// The recorder role failed.
    pub recorder_lost: bool,
    /// The recorder wrote a summary (possibly of part of the run).
    pub summary_from_recorder: bool,
    /// The run's summary, or why there is none.
    pub summary: Result<SupervisedSummary, String>,
}

impl SupervisedRun {
    /// The recorder's summary, or why there is none.
    pub fn recorded(&self) -> Result<&RunSummary, String> {
        match &self.summary {
            Ok(s) => s.recorded().ok_or_else(no_recorded_summary),
            Err(e) => Err(e.clone()),
        }
    }
}

fn no_recorded_summary() -> String {
    "cannot read the recorder's summary: the recorder was lost before it wrote one".into()
}

/// Runs the three roles of `launch` to their end: starts them (recorder, controller,
/// plant, each by `command`), watches them (see [`watch::wait_all`]), and gathers their
/// outcome, the plant's report and the summary. Errs only when a role cannot be started.
pub fn supervise_run(launch: &Launch, command: &RoleCommand) -> Result<SupervisedRun, RunError> {
    // Ctrl-C is latched (iceoryx2's handler) instead of killing the supervisor: the roles
    // receive it too, stop cleanly, and the recorder finishes the file.
    let _ = iceoryx2_bb_posix::signal::SignalHandler::last_signal();
    clean_stale_shared_memory(launch.spec);
    let handover = Handover {
        summary: launch.private.join("summary.json"),
        plant_report: launch.private.join("plant.json"),
    };
    let mut roles = Vec::with_capacity(3);
    for role in [Role::Recorder, Role::Controller, Role::Plant] {
        let name = role.as_str();
        let process = watch::spawn(name, command(role, &handover))
            .map_err(|source| RunError::Spawn { role: name, source })?;
        roles.push(process);
    }
    // A generous wall-clock bound: the connect timeout plus 30x the simulated duration.
    let overall =
        Duration::from_secs(90) + Duration::from_secs_f64(30.0 * launch.scenario.duration_s);
    let realtime = launch.realtime;
    let grace = move |failed: &str| match failed {
        "recorder" => overall,
        "controller" if realtime => overall,
        _ => Duration::from_secs(1),
    };
    let mut restarts_left = launch.restart_controller;
    let mut restart = |failed: &str| {
        if failed != "controller" || restarts_left == 0 {
            return None;
        }
        restarts_left -= 1;
        eprintln!(
            "sim-loop: the controller died; starting it again ({restarts_left} restart(s) left)"
        );
        Some(command(Role::Controller, &handover))
    };
    let (outcomes, interrupt) = watch::wait_all(roles, overall, &grace, &mut restart);
    Ok(gather(launch, &handover, &outcomes, interrupt))
}

/// Shared memory left by a killed run (every role SIGKILLed) belongs to dead nodes: it is
/// removed before the roles start (each role's endpoint does it again).
fn clean_stale_shared_memory(spec: &RunSpec) {
    match feasible_ipc::cleanup_stale_resources(spec.config()) {
        Ok(r) if r.cleaned > 0 || r.failed > 0 => eprintln!(
            "sim-loop: removed the shared memory of {} dead iceoryx2 node(s) left by a killed \
             run{}",
            r.cleaned,
            if r.failed > 0 {
                format!(" ({} could not be removed)", r.failed)
            } else {
                String::new()
            }
        ),
        Ok(_) => {}
        Err(e) => eprintln!("sim-loop: cannot clean stale iceoryx2 resources: {e}"),
    }
}

/// Reads the hand-over files (and removes them) and judges the outcomes.
fn gather(
    launch: &Launch,
    handover: &Handover,
    outcomes: &[RoleOutcome],
    interrupt: Option<Interrupt>,
) -> SupervisedRun {
    let plant = PlantReport::read(&handover.plant_report).ok();
    let _ = std::fs::remove_file(&handover.plant_report);
    // A controller that died is a survived fault, not a failure, when a restarted
    // controller joined and the plant finished with it (the plant's report counts the
    // restart; a controller still lost at the end makes the plant role fail).
    let plant_ok = outcomes.iter().any(|o| o.name == "plant" && o.success());
    let survived = plant_ok && plant.as_ref().is_some_and(|r| r.controller_restarts > 0);
    let failed: Vec<RoleOutcome> = outcomes
        .iter()
        .filter(|o| {
            let survived_fault = o.replaced || (survived && o.name == "controller");
            !o.success() && !survived_fault
        })
        .cloned()
        .collect();
    let recorder_lost = failed.iter().any(|o| o.name == "recorder");
    let recorded = read_recorded(&handover.summary);
    let _ = std::fs::remove_file(&handover.summary);
    let summary_from_recorder = recorded.is_ok();
    let body = match recorded {
        Ok(s) => Ok(SummaryBody::Recorded(Box::new(s))),
        // What is known without the recorder: the plant's side.
        Err(_) if recorder_lost => Ok(SummaryBody::PlantSide(plant_side(launch, &plant))),
        Err(e) => Err(e),
    };
    let summary = body.map(|body| SupervisedSummary {
        body,
        interrupted: interrupt.map(Interrupt::name),
        recorder_lost,
        plant: plant.clone().filter(|r| r.realtime).map(PlantFigures::from),
    });
    SupervisedRun {
        failed,
        interrupt,
        plant,
        plant_ok,
        recorder_lost,
        summary_from_recorder,
        summary,
    }
}

/// The summary the recorder wrote at `path`, or why there is none.
fn read_recorded(path: &Path) -> Result<RunSummary, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("the recorder wrote no summary {}: {e}", path.display()))?;
    serde_json::from_str(&text)
        .map_err(|e| format!("cannot read the summary {}: {e}", path.display()))
}

fn plant_side(launch: &Launch, plant: &Option<PlantReport>) -> PlantSide {
    let steps = plant.as_ref().map_or(0, |r| r.steps);
    PlantSide {
        scenario: launch.scenario.name.clone(),
        steps,
        duration_s: steps as f64 * launch.scenario.controller.dt,
        plant: launch.scenario.plant.kind.as_str().to_owned(),
        recording: launch.recording.to_path_buf(),
    }
}
