//! The three roles of a run over iceoryx2 (`feasible-ipc`), each in its own process.
//!
//! Lockstep: the plant publishes state `k` and waits for the control stamped `k`. After
//! the last control it publishes the final state `x_K` (`seq = steps`, which the
//! controller does not answer and the recorder uses for the summary's final state), then
//! the end-of-run marker.
//!
//! One period ahead (`[controller] compute_delay = "one-period"`): the controller answers
//! state `k` with control `k + 1`, planned from its prediction of `x_{k+1}` (and answers
//! the first state it handles with its own control too). In lockstep the plant, after
//! publishing state `k` and taking control `k`, also waits for control `k + 1` before it
//! runs period `k`: so the controller plans from every state, as it does without the
//! lead, and the run is reproducible.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

use feasible_ipc::{
    Control, ControllerEndpoint, Diagnostics, IpcError, MAX_JOINTS, PlantEndpoint, Record,
    RecorderEndpoint, RecorderStatus, RunSpec, State, StateEvent, TARGET_REASON_LEN, TargetRequest,
    Timeouts, control_flags, reason_text, step_status, target_status, write_reason,
};
use feasible_record::EventLevel;
use feasible_scenario::{ModelSpec, RunSummary, Scenario};
use feasible_vocab::{StepMode, TraceRecord};

use crate::error::RunError;
use crate::in_process::{RunOptions, status_bits, write_summary};
use crate::plant::{build_plant, split_state};
use crate::realtime::PlantReport;
use crate::setup::{LoopController, build_controller};
use crate::sink::{RunSink, SinkStep};
use crate::trace::{TraceWriter, report_record, with_joints};

/// Timeouts of a `sim-loop` run: 100 ms periods (a dead peer is noticed within ~0.1 s),
/// 300 silent periods (30 s: a long first solve), 60 s to connect (the roles design the
/// terminal set before connecting).
pub fn default_timeouts() -> Timeouts {
    Timeouts {
        period: Duration::from_millis(100),
        max_periods: 300,
        connect: Duration::from_secs(60),
    }
}

pub(crate) fn ipc(role: &'static str) -> impl Fn(IpcError) -> RunError {
    move |source| RunError::Ipc { role, source }
}

fn is_robot(s: &Scenario) -> bool {
    matches!(s.model, ModelSpec::Urdf(_))
}

pub(crate) fn state_message(
    k: u64,
    t: f64,
    plant_state: &[f64],
    disturbance: &[f64],
    params: &[f64],
    robot: bool,
) -> Result<State, RunError> {
    let msg = |source| RunError::Message {
        role: "plant",
        k,
        source,
    };
    let (q, qd) = split_state(plant_state, robot);
    let st = if robot {
        State::robot(k, t, q, qd)
    } else {
        State::model(k, t, q)
    }
    .map_err(msg)?;
    let d = &disturbance[..disturbance.len().min(MAX_JOINTS)];
    let p = &params[..params.len().min(MAX_JOINTS)];
    st.with_disturbance(d)
        .and_then(|st| st.with_params(p))
        .map_err(msg)
}

/// `state` with the input applied over the step before it (robots: `n` joints).
pub(crate) fn with_applied(state: State, u: &[f64], k: u64) -> Result<State, RunError> {
    state.with_applied(u).map_err(|source| RunError::Message {
        role: "plant",
        k,
        source,
    })
}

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

/// The controller role: for each state, `x = (q - q*, qd)` (robot), one controller step,
/// diagnostics then control `tau = u + g(q*)` published; states the endpoint refuses
/// (non-finite, out of range) are answered with `u = 0` flagged `STATE_REFUSED` and mode
/// `failed`, never passed to the controller.
///
/// The plans are not part of the wire messages, so this role writes the trace (`trace`,
/// JSON lines, flushed per step) itself after publishing each control.
///
/// Online re-targeting: the role creates the run's target board (`feasible/<run>/target`,
/// announcing the robot's joint count) and, at every state, before the step, takes the
/// newest request written there (`feasible target`): checked (length, finite) and handed
/// to [`LoopController::set_target`]. The answer (accepted, or refused and why) travels in
/// every diagnostics message from then on, with the active target and steady state.
pub fn run_controller_role(
    s: &Scenario,
    spec: &RunSpec,
    trace: Option<&Path>,
) -> Result<(), RunError> {
    let setup = build_controller(s)?;
    let (n, m) = (setup.frame.coords.n, setup.frame.coords.m);
    // The joint count of a robot (the length of a target); 0 for the paper's models,
    // which have no joints to send a target for.
    let dof = setup.frame.coords.q_target.len();
    let bounds = setup.frame.bounds.clone();
    let mut ctrl = LoopController::new(setup);
    let mut ep = ControllerEndpoint::create(spec).map_err(ipc("controller"))?;
    ep.accept_targets(dof).map_err(ipc("controller"))?;
    let mut ack = TargetAck::none();
    let restarted = ep.generation() > 0;
    if restarted {
        eprintln!(
            "sim-loop[controller]: joined run {:?} as a restarted controller (control ring \
             generation {}); its first step plans afresh from the plant's newest state",
            spec.run_id(),
            ep.generation()
        );
    }
    // A restarted controller continues its predecessor's trace.
    let mut writer = match trace {
        Some(p) if restarted => Some(TraceWriter::append(p)?),
        Some(p) => Some(TraceWriter::create(p)?),
        None => None,
    };
    let steps = s.steps as u64;
    let dt = s.controller.dt;
    let lead = ctrl.lead();
    // The first state this controller handles is answered for its own step too (the
    // plant waits for control 0 in lockstep; a restarted controller's first control).
    let mut first = true;
    let mut x_refused = vec![f64::NAN; n];
    loop {
        let event = ep.wait_state().map_err(ipc("controller"))?;
        match event {
            StateEvent::Step(state) => {
                let k = state.seq;
                if k >= steps {
                    continue; // the final state x_K: recorded, not controlled
                }
                if let Some(request) = ep.poll_target() {
                    ack.take(&mut ctrl, &request, dof, k);
                }
                let mut out = Answer {
                    ep: &mut ep,
                    writer: writer.as_mut(),
                    bounds: &bounds,
                    dt,
                    dims: (n, m),
                    ack: &ack,
                };
                if lead == 0 || first {
                    out.answer(k, ctrl.step(k, state.q(), state.qd()))?;
                }
                // One period ahead: control k + 1 from x_k and the control sent for k.
                if lead == 1 && k + 1 < steps {
                    out.answer(k + 1, ctrl.step_ahead(k + 1, state.q(), state.qd()))?;
                }
                first = false;
            }
            StateEvent::Refused { state, error } => {
                let k = state.seq;
                eprintln!("sim-loop[controller]: step {k}: state refused: {error}");
                if let Some(request) = ep.poll_target() {
                    ack.take(&mut ctrl, &request, dof, k);
                }
                let tau = ctrl.refused_input().to_vec();
                let stamps = match (lead, first) {
                    (0, _) => k..k + 1,
                    (_, true) => k..(k + 2).min(steps),
                    _ => k + 1..(k + 2).min(steps),
                };
                first = false;
                for j in stamps {
                    let msg = |source| RunError::Message {
                        role: "controller",
                        k: j,
                        source,
                    };
                    let mut control = Control::new(j, &tau, StepMode::Failed).map_err(msg)?;
                    control.flags |= control_flags::STATE_REFUSED | control_flags::FALLBACK;
                    let diagnostics = ack.stamp(Diagnostics {
                        status: step_status::STATE_REFUSED
                            | step_status::FALLBACK
                            | step_status::DECREASE_NOT_MET,
                        mode: StepMode::Failed.code(),
                        ..Diagnostics::empty(j)
                    });
                    ep.publish(&control, &diagnostics)
                        .map_err(ipc("controller"))?;
                    if let Some(w) = writer.as_mut() {
                        let u = vec![0.0; m];
                        w.write(&TraceRecord::new(
                            j,
                            j as f64 * dt,
                            x_refused.clone(),
                            u,
                            StepMode::Failed,
                        ))?;
                    }
                }
                x_refused.iter_mut().for_each(|v| *v = f64::NAN);
            }
            StateEvent::EndOfRun(_) => return Ok(()),
        }
    }
}

/// The controller's answer to the newest target request it took, repeated in every
/// diagnostics message (fixed size: copied into each without allocation).
#[derive(Clone, Copy)]
struct TargetAck {
    seq: u64,
    status: u8,
    reason: [u8; TARGET_REASON_LEN],
}

impl TargetAck {
    fn none() -> TargetAck {
        TargetAck {
            seq: 0,
            status: target_status::NONE,
            reason: [0; TARGET_REASON_LEN],
        }
    }

    /// Takes `request` at step `k`: checks it against the robot's `dof` joints (a request
    /// on the board is untrusted: anything may have written it), hands it to the
    /// controller and keeps the answer. Only on the step a request arrives; the
    /// controller's refusal may allocate (its error's text), the rest does not.
    fn take(&mut self, ctrl: &mut LoopController, request: &TargetRequest, dof: usize, k: u64) {
        self.seq = request.seq;
        let q = request.q();
        let (status, reason) = (&mut self.status, &mut self.reason);
        let mut refuse = |code, text: std::fmt::Arguments<'_>| {
            *status = code;
            write_reason(reason, text);
        };
        if dof == 0 {
            refuse(
                target_status::REFUSED,
                format_args!("this run's model is not a robot: it takes no joint targets"),
            );
        } else if request.dof as usize != dof {
            refuse(
                target_status::WRONG_LENGTH,
                format_args!(
                    "{} joint positions given, the robot has {dof} joints",
                    request.dof
                ),
            );
        } else if let Some(i) = q.iter().position(|v| !v.is_finite()) {
            refuse(
                target_status::NOT_FINITE,
                format_args!(
                    "entry {} is {}, expected a finite number",
                    i + 1,
                    q.get(i).copied().unwrap_or(f64::NAN)
                ),
            );
        } else {
            match ctrl.set_target(q) {
                Ok(()) => {
                    *status = target_status::ACCEPTED;
                    reason.fill(0);
                }
                Err(RunError::Retarget { source }) => {
                    refuse(target_status::REFUSED, format_args!("{source}"));
                }
                Err(e) => refuse(target_status::REFUSED, format_args!("{e}")),
            }
        }
        if self.status == target_status::ACCEPTED {
            eprintln!(
                "sim-loop[controller]: step {k}: took target request {} q = {q:?}",
                self.seq
            );
        } else {
            eprintln!(
                "sim-loop[controller]: step {k}: refused target request {}: {}",
                self.seq,
                reason_text(&self.reason)
            );
        }
    }

    /// `d` with this answer.
    fn stamp(&self, d: Diagnostics) -> Diagnostics {
        Diagnostics {
            target_seq: self.seq,
            target_status: self.status,
            target_reason: self.reason,
            ..d
        }
    }
}

/// Publishes a controller step's control and diagnostics, then writes its trace record.
struct Answer<'a> {
    ep: &'a mut ControllerEndpoint,
    writer: Option<&'a mut TraceWriter>,
    bounds: &'a feasible_scenario::BoxBounds,
    dt: f64,
    dims: (usize, usize),
    ack: &'a TargetAck,
}

impl Answer<'_> {
    /// Answers step `k` (the control applied in period `k`) with a step's result; on a
    /// controller error the plant is told to shut down and the error is returned.
    fn answer(
        &mut self,
        k: u64,
        stepped: Result<(&feasible_mpc::StepReport, &crate::setup::ControlOutcome), RunError>,
    ) -> Result<(), RunError> {
        let (report, out) = match stepped {
            Ok(r) => r,
            Err(e) => {
                if let Ok(mut c) = Control::new(k, &[], StepMode::Failed) {
                    c.flags |= control_flags::SHUTDOWN;
                    let _ = self.ep.publish_control(&c);
                }
                return Err(e);
            }
        };
        let mode = report.mode;
        let msg = |source| RunError::Message {
            role: "controller",
            k,
            source,
        };
        let mut control = Control::new(k, &out.plant_input, mode).map_err(msg)?;
        if report.mode == StepMode::Failed {
            control.flags |= control_flags::FALLBACK;
        }
        let diagnostics = self
            .ack
            .stamp(Diagnostics {
                phi: report.phi,
                decrease: report.decrease,
                mu_l: report.mu_l,
                terminal_level: out.terminal_level,
                solve_time_ns: (out.solve_time_us * 1e3) as u64,
                model_error: out.model_error,
                status: status_bits(report, self.bounds, &out.x),
                mode: mode.code(),
                ..Diagnostics::empty(k)
            })
            .with_target(&out.target, &out.steady_state)
            .map_err(msg)?;
        self.ep
            .publish(&control, &diagnostics)
            .map_err(ipc("controller"))?;
        // The trace (it allocates) only after the control is out.
        if let Some(w) = self.writer.as_mut() {
            let (n, m) = self.dims;
            let rec = report_record(
                k,
                k as f64 * self.dt,
                &out.x,
                report,
                out.terminal_level,
                n,
                m,
            );
            let rec = with_joints(rec, out, !out.qd.is_empty());
            w.write(&rec)?;
        }
        Ok(())
    }
}

#[derive(Default)]
struct Partial {
    state: Option<State>,
    control: Option<Control>,
    diagnostics: Option<Diagnostics>,
}

/// The recorder role: subscribes to state, control and diagnostics, writes the rerun
/// recording (`opts.recording`) and the summary (`opts.summary_json`), and returns the
/// summary. On any error (a peer lost, Ctrl-C) the recording is still finished (footer
/// written) and the summary of the steps seen so far is written before the error is
/// returned. `progress(steps_done, steps_total)` is called after each poll.
pub fn run_recorder_role(
    s: &Scenario,
    spec: &RunSpec,
    opts: &RunOptions,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<RunSummary, RunError> {
    run_recorder_role_with(s, spec, opts, false, progress)
}

/// [`run_recorder_role`], for a lockstep (`realtime = false`) or a real-time run.
///
/// Real time: step `k` is recorded once state `k + 1` is in (its applied input is what
/// the plant applied over period `k`: the fresh, held or fallback input, so `u` is the
/// plant's, not the controller's), together with control and diagnostics `k` if they
/// arrived; a step whose control never came (the controller lost, or late beyond the
/// recorder's wait) is recorded with mode `missing` (not `failed`, the controller's "no
/// feasible plan"). A step whose period had the plant's fallback carries
/// [`step_status::FALLBACK`], and the first such step an error event.
pub fn run_recorder_role_with(
    s: &Scenario,
    spec: &RunSpec,
    opts: &RunOptions,
    realtime: bool,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<RunSummary, RunError> {
    // The controller role's frame and terminal set, designed the same way (so that x_K's
    // membership of W is decided the same way), without the controller's solver.
    let (frame, terminal) = crate::setup::build_terminal(s)?;
    let plant = build_plant(s)?;
    let names: Vec<String> = plant
        .parameter_names()
        .iter()
        .take(MAX_JOINTS)
        .cloned()
        .collect();
    drop(plant);
    let (n, m) = (frame.coords.n, frame.coords.m);
    let mut sink = RunSink::new(
        s,
        frame.clone(),
        terminal,
        &names,
        opts.recording.as_deref(),
    )?;
    let steps = s.steps as u64;
    let dt = s.controller.dt;
    let lag = realtime.then_some(s.realtime.max_stale_periods as u64 + 2);
    let result = record_loop(spec, &frame, &mut sink, steps, (n, m), (lag, dt), progress);
    // Every step not recorded is counted: the verdict needs complete data.
    let lost_steps = steps.saturating_sub(sink.steps());
    if lost_steps > 0 && result.is_ok() {
        let k = sink.steps();
        sink.event(
            k,
            k as f64 * dt,
            EventLevel::Error,
            &format!(
                "{lost_steps} of {steps} steps were lost by the recorder: the recording and \
                 the summary do not cover the run, so it cannot pass"
            ),
        );
    }
    let (x_final, abort) = match result {
        Ok(x) => (x, None),
        Err(e) => {
            let k = sink.steps();
            sink.event(
                k,
                k as f64 * dt,
                EventLevel::Error,
                &format!("run aborted: {e}"),
            );
            (None, Some(e))
        }
    };
    let t_end = if x_final.is_some() {
        steps as f64 * dt
    } else {
        sink.steps() as f64 * dt
    };
    let (mut summary, rec_err) = sink.finish(t_end, x_final.as_deref());
    summary.recording_lost_steps = lost_steps;
    if lost_steps > 0 {
        // `finish` judged before the count was in; the completeness rule is re-applied.
        summary.expectations = Some(s.expect.evaluate(&summary));
    }
    if let Some(p) = &opts.summary_json {
        write_summary(p, &summary)?;
    }
    if let Some(e) = abort.or(rec_err) {
        return Err(e);
    }
    Ok(summary)
}

/// Returns the final state `x_K` (controller coordinates) if it was received.
///
/// `lag`: `None` in lockstep (a step is recorded when its state, diagnostics and control
/// are in); `Some(L)` in real time (see [`run_recorder_role_with`]; a step still waiting
/// for its control when state `k + L` is in is recorded without it).
fn record_loop(
    spec: &RunSpec,
    frame: &crate::setup::Frame,
    sink: &mut RunSink,
    steps: u64,
    (n, m): (usize, usize),
    (lag, dt): (Option<u64>, f64),
    progress: &mut dyn FnMut(u64, u64),
) -> Result<Option<Vec<f64>>, RunError> {
    let mut ep = RecorderEndpoint::create(spec).map_err(ipc("recorder"))?;
    ep.connect().map_err(ipc("recorder"))?;
    let mut pending: BTreeMap<u64, Partial> = BTreeMap::new();
    let mut inbox: Vec<Record> = Vec::with_capacity(64);
    let mut next = 0u64;
    let mut x_final: Option<Vec<f64>> = None;
    let mut final_state: Option<State> = None;
    let mut newest_state: Option<u64> = None;
    let mut fallback_reported = false;
    let mut last_valid: Option<State> = None;
    let frame_dt = dt;
    let mut x = vec![0.0; n];
    let mut u = vec![0.0; m];
    let mut generation = 0u64;
    let mut prev_lost = false;
    // The newest target request whose answer was recorded as an event.
    let mut target_seq = 0u64;
    loop {
        let status = ep.poll(|r| inbox.push(r));
        // Anything overwritten in a ring before it was read (real time only: a lockstep
        // plant holds back for the recorder) means some step may never be complete.
        let lost_any = ep.lost().total() > 0;
        let finished = matches!(status, Ok(RecorderStatus::Finished));
        if ep.controller_generation() != generation {
            generation = ep.controller_generation();
            let k = newest_state.map_or(0, |s| s + 1);
            sink.event(
                k,
                k as f64 * dt,
                EventLevel::Warn,
                &format!(
                    "a restarted controller joined the run (control ring generation \
                     {generation}); it plans afresh from the plant's newest state"
                ),
            );
        }
        for r in inbox.drain(..) {
            match r {
                // The end-of-run marker carries no state: it must not replace x_K.
                Record::State(st) if st.is_end_of_run() => {}
                Record::State(st) if st.seq >= steps => {
                    let mut xf = vec![0.0; n];
                    frame.coords.state_from_q_qd(st.q(), st.qd(), &mut xf);
                    x_final = Some(xf);
                    final_state = Some(st);
                    newest_state = Some(st.seq);
                }
                Record::State(st) => {
                    newest_state = Some(newest_state.map_or(st.seq, |s| s.max(st.seq)));
                    pending.entry(st.seq).or_default().state = Some(st);
                }
                Record::Control(c) => pending.entry(c.seq).or_default().control = Some(c),
                Record::Diagnostics(d) => pending.entry(d.seq).or_default().diagnostics = Some(d),
            }
        }
        // Emit complete steps in order; a step lost to ring overwrite is skipped once a
        // later one is complete.
        while let Some((&k, p)) = pending.first_key_value() {
            let (st, c, d) = (p.state, p.control, p.diagnostics);
            let next_state = pending
                .get(&(k + 1))
                .and_then(|q| q.state)
                .or(final_state.filter(|f| f.seq == k + 1));
            let step = match lag {
                None => match (st, c, d) {
                    (Some(st), Some(c), Some(d)) => Some((st, Some(c), Some(d))),
                    // A message of this step was lost and a later step is in: it will
                    // never be complete; waiting for it would stall the recording.
                    _ if lost_any && (finished || newest_state.is_some_and(|s| s > k + 1)) => None,
                    _ => break,
                },
                Some(lag) => {
                    let overdue = finished || newest_state.is_some_and(|s| s >= k + lag);
                    let complete = c.is_some() && d.is_some() && next_state.is_some();
                    if !(complete || overdue) {
                        break;
                    }
                    st.map(|st| (st, c, d))
                }
            };
            pending.pop_first();
            let Some((st, c, d)) = step else {
                // Lost (its state, or in lockstep any of its messages): counted at the end
                // against the steps recorded; the start of each gap is an event.
                if !prev_lost {
                    sink.event(
                        k,
                        k as f64 * dt,
                        EventLevel::Error,
                        &format!(
                            "step {k} was lost by the recorder (overwritten in the shared-memory \
                             ring before it was read)"
                        ),
                    );
                }
                prev_lost = true;
                continue;
            };
            prev_lost = false;
            if k < next {
                continue;
            }
            next = k + 1;
            // A state the controller refused (non-finite) is recorded with the last valid
            // state's values (the recording accepts only finite numbers) and its status
            // says `state-refused`; the event names the step.
            let st = if st.validate().is_err() {
                sink.event(
                    k,
                    k as f64 * frame_dt,
                    EventLevel::Error,
                    "the plant published a non-finite state; the controller refused it \
                     (recorded with the last valid state's values)",
                );
                let mut held = last_valid.unwrap_or(State::zeroed(k, 0.0));
                held.seq = k;
                held.t = if st.t.is_finite() {
                    st.t
                } else {
                    k as f64 * frame_dt
                };
                held.n = if held.n == 0 {
                    st.n.min(MAX_JOINTS as u32)
                } else {
                    held.n
                };
                held
            } else {
                last_valid = Some(st);
                st
            };
            frame.coords.state_from_q_qd(st.q(), st.qd(), &mut x);
            let fallback = lag.is_some() && next_state.is_some_and(|s| s.fallback_applied());
            match (lag, next_state, c) {
                (Some(_), Some(ns), _) => frame.coords.input_from_plant(ns.applied(), &mut u),
                (_, _, Some(c)) => frame.coords.input_from_plant(c.u(), &mut u),
                _ => u.iter_mut().for_each(|v| *v = f64::NAN),
            }
            if let Some(d) = d.filter(|d| d.target_seq > target_seq) {
                target_seq = d.target_seq;
                let (level, text) = match d.target_status {
                    target_status::ACCEPTED => (
                        EventLevel::Info,
                        format!("target request {target_seq} taken: target {:?}", d.target()),
                    ),
                    _ => (
                        EventLevel::Warn,
                        format!("target request {target_seq} refused: {}", d.target_reason()),
                    ),
                };
                sink.event(k, st.t, level, &text);
            }
            let mode = d
                .and_then(|d| StepMode::from_code(d.mode))
                // Real time: no diagnostics came for this step, so no controller
                // decided it (lost, or late beyond the hold).
                .unwrap_or(StepMode::Missing);
            let mut status = d.map_or(0, |d| d.status);
            if fallback {
                status |= step_status::FALLBACK;
                if !fallback_reported {
                    fallback_reported = true;
                    sink.event(
                        k,
                        st.t,
                        EventLevel::Error,
                        "the plant applied its safe fallback (no fresh control)",
                    );
                }
            }
            let nan = f64::NAN;
            sink.push(&SinkStep {
                k,
                t: st.t,
                q: st.q(),
                qd: st.qd(),
                x: &x,
                u: &u,
                disturbance: st.disturbance(),
                parameters: st.params(),
                mode,
                phi: d.map_or(nan, |d| d.phi),
                decrease: d.map_or(nan, |d| d.decrease),
                mu_l: d.map_or(nan, |d| d.mu_l),
                terminal_level: d.map_or(nan, |d| d.terminal_level),
                status,
                solve_time_us: d.map_or(0.0, |d| d.solve_time_ns as f64 / 1e3),
                target: d.as_ref().map_or(&[], |d| d.target()),
                steady_state: d.as_ref().map_or(&[], |d| d.steady_state()),
                model_error: d.as_ref().map_or(f64::NAN, |d| d.model_error),
            })?;
        }
        progress(sink.steps(), steps);
        match status {
            Ok(RecorderStatus::Finished) => return Ok(x_final),
            Ok(RecorderStatus::Running { .. }) => {}
            Err(e) => return Err(ipc("recorder")(e)),
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn arm3() -> LoopController {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../scenarios/arm3/reach.toml");
        let s = feasible_scenario::load(&path).unwrap_or_else(|e| panic!("{e}"));
        LoopController::new(build_controller(&s).unwrap())
    }

    fn request(seq: u64, q: &[f64]) -> TargetRequest {
        let mut r = TargetRequest::none();
        r.seq = seq;
        r.dof = q.len() as u32;
        for (d, &v) in r.q.iter_mut().zip(q) {
            *d = v;
        }
        r
    }

    #[test]
    fn a_request_on_the_board_is_checked_before_the_controller_sees_it() {
        let mut ctrl = arm3();
        let mut ack = TargetAck::none();
        // Written by anything but `feasible target`: the role checks it again.
        ack.take(&mut ctrl, &request(1, &[0.1, 0.2]), 3, 0);
        assert_eq!((ack.seq, ack.status), (1, target_status::WRONG_LENGTH));
        assert!(reason_text(&ack.reason).contains("2 joint positions given"));
        ack.take(&mut ctrl, &request(2, &[0.1, f64::NAN, 0.3]), 3, 1);
        assert_eq!((ack.seq, ack.status), (2, target_status::NOT_FINITE));
        assert!(reason_text(&ack.reason).contains("entry 2 is NaN"));
        // A well-formed target reaches the controller, and the regulator refuses it.
        ack.take(&mut ctrl, &request(3, &[0.1, 0.2, 0.3]), 3, 2);
        assert_eq!((ack.seq, ack.status), (3, target_status::REFUSED));
        assert!(reason_text(&ack.reason).contains("fixed target"));
        // Every diagnostics message from then on carries the answer.
        let d = ack.stamp(Diagnostics::empty(5));
        assert_eq!(
            (d.seq, d.target_seq, d.target_status),
            (5, 3, target_status::REFUSED)
        );
        assert_eq!(d.target_reason(), reason_text(&ack.reason));
        // A model that is not a robot takes no targets.
        ack.take(&mut ctrl, &request(4, &[0.1]), 0, 3);
        assert_eq!(ack.status, target_status::REFUSED);
        assert!(reason_text(&ack.reason).contains("not a robot"));
    }
}
