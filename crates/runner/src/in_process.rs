//! The in-process lockstep loop: the same controller, plant and recorder code as the
//! three roles, called directly (tests, campaigns).

use std::path::{Path, PathBuf};

use feasible_ipc::step_status;
use feasible_mpc::StepReport;
use feasible_plant::Plant;
use feasible_scenario::{BoxBounds, RunSummary, Scenario};
use feasible_vocab::{StepMode, TraceRecord};

use crate::error::RunError;
use crate::plant::{build_plant, split_state};
use crate::setup::{ControlOutcome, LoopController, build_controller};
use crate::sink::{RunSink, SinkStep};
use crate::trace::{TraceWriter, report_record, with_joints};

/// Where a run writes its outputs (each optional).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunOptions {
    /// The rerun recording (`.rrd`).
    pub recording: Option<PathBuf>,
    /// The trace (`.jsonl`), one object per control step.
    pub trace: Option<PathBuf>,
    /// The summary JSON.
    pub summary_json: Option<PathBuf>,
}

/// What an in-process run produced.
#[derive(Debug, Clone)]
pub struct RunOutput {
    /// The summary, expectations evaluated.
    pub summary: RunSummary,
    /// Every control step.
    pub trace: Vec<TraceRecord>,
    /// The recording's path, if one was written.
    pub recording: Option<PathBuf>,
}

/// The `step_status` bits of a controller step.
pub fn status_bits(report: &StepReport, bounds: &BoxBounds, x: &[f64]) -> u32 {
    let mut s = 0;
    if !report.certificate {
        s |= step_status::DECREASE_NOT_MET;
    }
    if report.mode == StepMode::Failed {
        s |= step_status::FALLBACK;
    }
    if bounds.state_violation(x) > 0.0 {
        s |= step_status::STATE_VIOLATION;
    }
    if report.over_budget {
        s |= step_status::SOLVER_LIMIT;
    }
    if report.fallback_solve {
        s |= step_status::SOLVER_FALLBACK;
    }
    s
}

/// Write a summary as pretty JSON (missing folders are created).
pub fn write_summary(path: &Path, summary: &RunSummary) -> Result<(), RunError> {
    let io = |source| RunError::Io {
        path: path.to_path_buf(),
        source,
    };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(io)?;
    }
    let text = serde_json::to_string_pretty(summary).map_err(|e| io(std::io::Error::other(e)))?;
    std::fs::write(path, text + "\n").map_err(io)
}

/// Run a scenario closed loop in this process (lockstep, deterministic up to solve times).
pub fn run_in_process(s: &Scenario, opts: &RunOptions) -> Result<RunOutput, RunError> {
    let setup = build_controller(s)?;
    let frame = setup.frame.clone();
    let terminal = setup.terminal.clone();
    let (n, m) = (frame.coords.n, frame.coords.m);
    let robot = frame.coords.is_robot();
    let mut ctrl = LoopController::new(setup);
    let mut plant = build_plant(s)?;
    let mut sink = RunSink::new(
        s,
        frame.clone(),
        terminal,
        plant.parameter_names(),
        opts.recording.as_deref(),
    )?;
    let mut writer = match &opts.trace {
        Some(p) => Some(TraceWriter::create(p)?),
        None => None,
    };
    let dt = s.controller.dt;
    let mut trace = Vec::with_capacity(s.steps);
    let mut state = plant.state().to_vec();
    let mut disturbance = vec![0.0; plant.applied_disturbance().len()];
    let mut params = plant.parameter_values().to_vec();
    let lead = ctrl.lead();
    // One period ahead: the control for the coming step, computed in the previous one.
    let mut ahead: Option<(StepReport, ControlOutcome)> = None;
    let mut x_measured = vec![0.0; n];
    for k in 0..s.steps as u64 {
        let t = k as f64 * dt;
        let (q, qd) = split_state(&state, robot);
        frame.coords.state_from_q_qd(q, qd, &mut x_measured);
        let mut period = Period {
            plant: plant.as_mut(),
            sink: &mut sink,
            writer: writer.as_mut(),
            trace: &mut trace,
            bounds: &frame.bounds,
            disturbance: &disturbance,
            parameters: &params,
            dims: (n, m),
            robot,
            k,
            t,
            dt,
        };
        if lead == 0 {
            let (report, out) = ctrl.step(k, q, qd)?;
            period.apply(q, qd, &x_measured, report, out)?;
        } else {
            let (report, out) = match ahead.take() {
                Some(a) => a,
                None => {
                    let (r, o) = ctrl.step(k, q, qd)?;
                    (r.clone(), o.clone())
                }
            };
            period.apply(q, qd, &x_measured, &report, &out)?;
            if k + 1 < s.steps as u64 {
                let (r, o) = ctrl.step_ahead(k + 1, q, qd)?;
                ahead = Some((r.clone(), o.clone()));
            }
        }
        state.copy_from_slice(plant.state());
        disturbance.copy_from_slice(plant.applied_disturbance());
        params.copy_from_slice(plant.parameter_values());
    }
    let mut x_final = vec![0.0; n];
    frame.coords.state_from_plant(&state, &mut x_final);
    let (summary, err) = sink.finish(s.steps as f64 * dt, Some(&x_final));
    if let Some(e) = err {
        return Err(e);
    }
    if let Some(p) = &opts.summary_json {
        write_summary(p, &summary)?;
    }
    Ok(RunOutput {
        recording: summary.recording.clone(),
        summary,
        trace,
    })
}

/// One control period of the in-process loop: record the step, apply its input.
struct Period<'a> {
    plant: &'a mut dyn Plant,
    sink: &'a mut RunSink,
    writer: Option<&'a mut TraceWriter>,
    trace: &'a mut Vec<TraceRecord>,
    bounds: &'a BoxBounds,
    disturbance: &'a [f64],
    parameters: &'a [f64],
    dims: (usize, usize),
    robot: bool,
    k: u64,
    t: f64,
    dt: f64,
}

impl Period<'_> {
    /// Records period `k` (the plant's measured `q`, `qd`, `x`; the controller step that
    /// produced its input, whose `out.x` is the state it planned from: `x` itself, or its
    /// one-period prediction) and applies the input for `dt`.
    fn apply(
        &mut self,
        q: &[f64],
        qd: &[f64],
        x: &[f64],
        report: &StepReport,
        out: &ControlOutcome,
    ) -> Result<(), RunError> {
        let (k, t, (n, m)) = (self.k, self.t, self.dims);
        let rec = with_joints(
            report_record(k, t, &out.x, report, out.terminal_level, n, m),
            out,
            self.robot,
        );
        self.sink.push(&SinkStep {
            k,
            t,
            q,
            qd,
            x,
            u: &out.u,
            disturbance: self.disturbance,
            parameters: self.parameters,
            mode: report.mode,
            phi: report.phi,
            decrease: report.decrease,
            mu_l: report.mu_l,
            terminal_level: out.terminal_level,
            status: status_bits(report, self.bounds, &out.x),
            solve_time_us: out.solve_time_us,
            target: &out.target,
            steady_state: &out.steady_state,
            model_error: out.model_error,
        })?;
        self.plant
            .advance(&out.plant_input, self.dt)
            .map_err(|source| RunError::PlantStep { k, source })?;
        if let Some(w) = self.writer.as_mut() {
            w.write(&rec)?;
        }
        self.trace.push(rec);
        Ok(())
    }
}
