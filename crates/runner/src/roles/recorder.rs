//! The recorder role: reads the state, control and diagnostics streams, assembles each
//! step, and writes the recording and the summary.

use std::collections::BTreeMap;

use feasible_ipc::{
    Control, Diagnostics, MAX_JOINTS, Record, RecorderEndpoint, RecorderStatus, RunSpec, State,
    step_status, target_status,
};
use feasible_record::EventLevel;
use feasible_scenario::{RunSummary, Scenario};
use feasible_vocab::StepMode;

use super::ipc;
use crate::error::RunError;
use crate::in_process::{RunOptions, write_summary};
use crate::plant::build_plant;
use crate::sink::{RunSink, SinkStep};

/// [`step_status::FALLBACK`], and the first such step an error event.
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
