//! The controller role: one controller step per state, diagnostics then control
//! published, the trace written; online target requests checked and answered.

use std::path::Path;

use feasible_ipc::{
    Control, ControllerEndpoint, Diagnostics, RunSpec, StateEvent, TARGET_REASON_LEN,
    TargetRequest, control_flags, reason_text, step_status, target_status, write_reason,
};
use feasible_scenario::Scenario;
use feasible_vocab::{StepMode, TraceRecord};

use super::ipc;
use crate::error::RunError;
use crate::in_process::status_bits;
use crate::setup::{LoopController, build_controller};
use crate::trace::{TraceWriter, report_record, with_joints};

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
