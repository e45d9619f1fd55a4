//! The plant role in lockstep: publishes state `k`, waits for control `k` (and, one
//! period ahead, for control `k + 1`), runs period `k`; then the final state and the
//! end-of-run marker.

use std::path::Path;

use feasible_ipc::{Control, PlantEndpoint, RunSpec, control_flags};
use feasible_scenario::Scenario;

use super::{ipc, is_robot, state_message, with_applied};
use crate::error::RunError;
use crate::plant::build_plant;
use crate::realtime::PlantReport;

/// The plant role: steps the scenario's plant, publishing each state and applying the
/// control stamped with its step (absolute torques for a robot). Ends the run with the
/// final state and the end-of-run marker, also when the plant itself fails.
pub fn run_plant_role(s: &Scenario, spec: &RunSpec) -> Result<(), RunError> {
    run_plant_lockstep(s, spec, &mut PlantReport::default())
}

/// The plant role, lockstep ([`run_plant_role`]) or real time
/// ([`crate::run_plant_role_realtime`]); writes its [`PlantReport`] to `report` (if
/// given) also when the run fails.
pub fn run_plant_role_reporting(
    s: &Scenario,
    spec: &RunSpec,
    realtime: bool,
    report: Option<&Path>,
) -> Result<PlantReport, RunError> {
    if realtime {
        return crate::realtime::run_plant_role_realtime(s, spec, report);
    }
    let mut rep = PlantReport {
        plant_rate_hz: 1.0 / s.plant.step_s,
        control_rate_hz: 1.0 / s.controller.dt,
        ..PlantReport::default()
    };
    let result = run_plant_lockstep(s, spec, &mut rep);
    if let Some(p) = report {
        rep.write(p)?;
    }
    result.map(|()| rep)
}

fn run_plant_lockstep(s: &Scenario, spec: &RunSpec, rep: &mut PlantReport) -> Result<(), RunError> {
    let mut plant = build_plant(s)?;
    let robot = is_robot(s);
    let dt = s.controller.dt;
    let mut ep = PlantEndpoint::create(spec).map_err(ipc("plant"))?;
    ep.wait_for_controller().map_err(ipc("plant"))?;
    ep.wait_for_recorder().map_err(ipc("plant"))?;
    let steps = s.steps as u64;
    let mut prev_u = vec![0.0; plant.input_dim()];
    // One period ahead: after state k the plant also waits for control k + 1, the proof
    // that the controller has planned from state k, before it runs period k. So every
    // state is answered (the controller answers only the newest it sees), as without.
    let lead = s.controller.compute_delay.lead();
    let mut next: Option<Control> = None;
    for k in 0..steps {
        let t = k as f64 * dt;
        let mut state = state_message(
            k,
            t,
            plant.state(),
            plant.applied_disturbance(),
            plant.parameter_values(),
            robot,
        )?;
        if robot && k > 0 {
            state = with_applied(state, &prev_u, k)?;
        }
        // Lockstep may wait for the recorder: the recording is then complete however
        // far the recorder falls behind the loop.
        ep.hold_for_recorder(k).map_err(ipc("plant"))?;
        let control = match next.take() {
            Some(c) => {
                ep.publish_state(&state).map_err(ipc("plant"))?;
                c
            }
            None => ep.exchange(&state).map_err(ipc("plant"))?,
        };
        if lead == 1 && k + 1 < steps && control.flags & control_flags::SHUTDOWN == 0 {
            let c = ep.wait_control(k + 1).map_err(ipc("plant"))?;
            next = Some(c);
        }
        for (p, &u) in prev_u.iter_mut().zip(control.u()) {
            *p = u;
        }
        // The end-of-run marker takes the next seq: the controller ignores a state
        // whose seq is not newer than the last one it handled.
        if control.flags & control_flags::SHUTDOWN != 0 {
            let _ = ep.finish(k + 1, t);
            return Err(RunError::ControllerShutdown { k });
        }
        if let Err(source) = plant.advance(control.u(), dt) {
            let _ = ep.finish(k + 1, t);
            return Err(RunError::PlantStep { k, source });
        }
        rep.steps = k + 1;
        rep.last_control_seq = Some(k);
    }
    let t = steps as f64 * dt;
    let mut last = state_message(
        steps,
        t,
        plant.state(),
        plant.applied_disturbance(),
        plant.parameter_values(),
        robot,
    )?;
    if robot && steps > 0 {
        last = with_applied(last, &prev_u, steps)?;
    }
    ep.hold_for_recorder(steps).map_err(ipc("plant"))?;
    ep.publish_state(&last).map_err(ipc("plant"))?;
    ep.hold_for_recorder(steps + 1).map_err(ipc("plant"))?;
    ep.finish(steps + 1, t).map_err(ipc("plant"))
}
