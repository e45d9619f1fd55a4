//! The recorder side of the loop, shared by the in-process runner and the recorder role:
//! per-step data in; the summary (via `feasible_scenario::SummaryBuilder`) and the rerun
//! recording (via `feasible_record`) out.

use std::path::{Path, PathBuf};

use feasible_ipc::{StepStatus, step_status};
use feasible_model::{DynamicsWorkspace, Geometry, JointKind, Robot};
use feasible_mpc::Terminal;
use feasible_record::{
    Arrow, EventLevel, Interval, LinkPose, LinkVisual, Recorder, RobotVisual, RunMeta, Shape,
    StepSample as RecSample, Visual,
};
use feasible_scenario::{FinalState, ModelSpec, RunSummary, Scenario, StepSample, SummaryBuilder};
use feasible_vocab::StepMode;
use nalgebra::{Isometry3, Vector3};

use crate::error::RunError;
use crate::setup::Frame;

/// One control step as the recorder sees it.
#[derive(Debug, Clone, Copy)]
pub struct SinkStep<'a> {
    /// Step index `k`.
    pub k: u64,
    /// Simulated time (s).
    pub t: f64,
    /// Joint positions (robot) or the plant state `x` (models).
    pub q: &'a [f64],
    /// Joint velocities (robot; empty for models).
    pub qd: &'a [f64],
    /// Controller state `x_k`.
    pub x: &'a [f64],
    /// Applied input, controller coordinates.
    pub u: &'a [f64],
    /// Disturbance the plant applied over the period that led to this state.
    pub disturbance: &'a [f64],
    /// Plant parameter values.
    pub parameters: &'a [f64],
    /// Mode of the step.
    pub mode: StepMode,
    /// `phi(x_k, pi_k)` (NaN if none).
    pub phi: f64,
    /// Achieved decrease (NaN if none).
    pub decrease: f64,
    /// Required decrease `mu L` (NaN if none).
    pub mu_l: f64,
    /// Terminal level of `x_k`.
    pub terminal_level: f64,
    /// Bit set of `feasible_ipc::step_status`.
    pub status: u32,
    /// Controller time of the step (microseconds).
    pub solve_time_us: f64,
    /// The active target joint position `q` (absolute; empty when the controller
    /// regulates to a fixed target).
    pub target: &'a [f64],
    /// The tracking controller's artificial steady state `q_s` (absolute; empty when none).
    pub steady_state: &'a [f64],
    /// One-step model error `max_i |x_k - f(x_{k-1}, u_{k-1})|_i` (NaN when there was no
    /// prediction of this state: step 0, after a failed step, one period ahead).
    pub model_error: f64,
}

/// A trajectory's moving target is drawn in 3-D every this many steps.
pub const TRAJECTORY_DRAW_STEPS: u64 = 50;

struct RobotDraw {
    robot: Robot,
    ws: DynamicsWorkspace,
    isos: Vec<Isometry3<f64>>,
    poses: Vec<LinkPose>,
    /// Per coordinate: the child link of its joint and the joint axis (child frame).
    dof_axes: Vec<Option<(usize, Vector3<f64>)>>,
    /// Per coordinate: the effort limit (the arrow of a disturbance this large is 0.3 m).
    effort: Vec<f64>,
    /// The disturbance arrows of the current step.
    arrows: Vec<Arrow>,
}

/// Arrow length per unit of a disturbance at its joint's effort limit.
const ARROW_AT_EFFORT_LIMIT_M: f64 = 0.3;

impl RobotDraw {
    fn new(robot: &Robot) -> Self {
        let nl = robot.links().len();
        let dof_axes = robot
            .joint_names()
            .iter()
            .map(|name| {
                let j = robot.joints().iter().find(|j| &j.name == name)?;
                Some((j.child, j.axis))
            })
            .collect();
        Self {
            ws: DynamicsWorkspace::new(robot),
            robot: robot.clone(),
            isos: vec![Isometry3::identity(); nl],
            poses: vec![LinkPose::IDENTITY; nl],
            dof_axes,
            effort: robot.effort_limits(),
            arrows: Vec::new(),
        }
    }

    /// Arrows at the joints whose disturbance is not zero, from the poses of the last
    /// [`RobotDraw::update`]: along the joint axis, signed, 0.3 m at the effort limit.
    fn disturbance_arrows(&mut self, d: &[f64]) {
        self.arrows.clear();
        for (i, &v) in d.iter().enumerate() {
            if v == 0.0 || !v.is_finite() {
                continue;
            }
            let Some(Some((child, axis))) = self.dof_axes.get(i) else {
                continue;
            };
            let Some(iso) = self.isos.get(*child) else {
                continue;
            };
            let limit = self
                .effort
                .get(i)
                .copied()
                .filter(|e| e.is_finite() && *e > 0.0);
            let scale = limit.map_or(0.01, |e| ARROW_AT_EFFORT_LIMIT_M / e);
            let dir = iso.rotation * axis * (v * scale);
            let o = iso.translation.vector;
            let unit = if self.robot.is_revolute(i) {
                "N m"
            } else {
                "N"
            };
            let name = self.robot.joint_names().get(i).map_or("", String::as_str);
            self.arrows.push(Arrow {
                origin: [o.x, o.y, o.z],
                vector: [dir.x, dir.y, dir.z],
                label: format!("d {name} {v:.3} {unit}"),
            });
        }
    }

    fn update(&mut self, q: &[f64]) -> bool {
        if self
            .robot
            .world_from_links(q, &mut self.ws, &mut self.isos)
            .is_err()
        {
            return false;
        }
        for (p, iso) in self.poses.iter_mut().zip(&self.isos) {
            *p = pose(iso);
        }
        true
    }
}

fn pose(iso: &Isometry3<f64>) -> LinkPose {
    let t = iso.translation.vector;
    let r = iso.rotation.coords;
    LinkPose {
        translation: [t.x, t.y, t.z],
        rotation_xyzw: [r.x, r.y, r.z, r.w],
    }
}

/// The end of the actuated chain: the link moved by the last coordinate, then down its fixed
/// joints to the deepest link they reach (a flange, a hand, a tool point).
fn end_effector(robot: &Robot) -> Option<usize> {
    let last = robot.joint_names().last()?;
    let link = robot.joints().iter().find(|j| &j.name == last)?.child;
    let mut best = (0usize, link);
    let mut stack = vec![(0usize, link)];
    while let Some((depth, l)) = stack.pop() {
        if depth > best.0 {
            best = (depth, l);
        }
        for j in robot.joints() {
            if j.parent == l && j.kind == JointKind::Fixed && depth < robot.joints().len() {
                stack.push((depth + 1, j.child));
            }
        }
    }
    Some(best.1)
}

/// The drawable geometry of a robot for the recording (capsules drawn as cylinders).
pub fn robot_visual(robot: &Robot) -> RobotVisual {
    let links = robot
        .links()
        .iter()
        .enumerate()
        .map(|(i, l)| {
            let parent = robot
                .joints()
                .iter()
                .find(|j| j.child == i)
                .and_then(|j| robot.links().get(j.parent))
                .map(|p| p.name.clone());
            let visuals = l
                .visuals
                .iter()
                .map(|v| Visual {
                    shape: match &v.geometry {
                        Geometry::Box { size } => Shape::Box { size: *size },
                        Geometry::Cylinder { radius, length } => Shape::Cylinder {
                            radius: *radius,
                            length: *length,
                        },
                        Geometry::Capsule { radius, length } => Shape::Cylinder {
                            radius: *radius,
                            length: length + 2.0 * radius,
                        },
                        Geometry::Sphere { radius } => Shape::Sphere { radius: *radius },
                        Geometry::Mesh { filename, scale } => Shape::Mesh {
                            name: filename.clone(),
                            scale: *scale,
                        },
                    },
                    link_from_visual: pose(&v.link_from_shape),
                })
                .collect();
            LinkVisual {
                name: l.name.clone(),
                parent,
                visuals,
            }
        })
        .collect();
    RobotVisual {
        name: robot.name().to_owned(),
        links,
        end_effector: end_effector(robot).map(|l| robot.links()[l].name.clone()),
    }
}

fn intervals(lo: impl Iterator<Item = f64>, hi: impl Iterator<Item = f64>) -> Vec<Interval> {
    lo.zip(hi)
        .map(|(lower, upper)| Interval { lower, upper })
        .collect()
}

/// The recording's metadata for a scenario.
pub fn run_meta(s: &Scenario, frame: &Frame, parameter_names: &[String]) -> RunMeta {
    let b = &frame.bounds;
    let x_bounds = intervals(b.x_min.iter().copied(), b.x_max.iter().copied());
    let u_bounds = intervals(b.u_min.iter().copied(), b.u_max.iter().copied());
    let mu = s
        .controller
        .algorithm
        .is_suboptimal()
        .then_some(s.controller.mu);
    // `ALL` is in code order: name `c` is the word of `/mode/code` c.
    let mode_names: Vec<String> = StepMode::ALL
        .iter()
        .map(|m| m.as_str().to_string())
        .collect();
    match &s.model {
        ModelSpec::Urdf(u) => {
            let joints: Vec<String> = u.robot.joint_names().to_vec();
            let n = joints.len();
            // x = (q - q*, qd): its two halves are recorded as the joint error and the joint
            // velocity, each with its half of the controller's state constraint.
            let (q_err_bounds, qd_bounds) = if x_bounds.len() == 2 * n {
                (x_bounds[..n].to_vec(), x_bounds[n..].to_vec())
            } else {
                (Vec::new(), Vec::new())
            };
            RunMeta {
                scenario: s.name.clone(),
                description: s.description.clone(),
                robot: Some(u.robot.name().to_owned()),
                mu,
                joint_units: (0..n)
                    .map(|i| if u.robot.is_revolute(i) { "rad" } else { "m" }.to_string())
                    .collect(),
                joint_names: joints.clone(),
                state_names: Vec::new(),
                input_names: joints.clone(),
                disturbance_names: joints,
                parameter_names: parameter_names.to_vec(),
                q_bounds: intervals(
                    u.robot.position_lower().into_iter(),
                    u.robot.position_upper().into_iter(),
                ),
                q_err_bounds,
                qd_bounds,
                x_bounds: Vec::new(),
                u_bounds,
                mode_names,
            }
        }
        _ => {
            let n = s.model.state_dim();
            let m = s.model.input_dim();
            let xs: Vec<String> = (1..=n).map(|i| format!("x{i}")).collect();
            RunMeta {
                scenario: s.name.clone(),
                description: s.description.clone(),
                robot: None,
                mu,
                joint_names: Vec::new(),
                state_names: xs.clone(),
                input_names: (1..=m).map(|i| format!("u{i}")).collect(),
                disturbance_names: xs,
                parameter_names: parameter_names.to_vec(),
                q_bounds: Vec::new(),
                qd_bounds: Vec::new(),
                x_bounds,
                u_bounds,
                mode_names,
                ..RunMeta::default()
            }
        }
    }
}

fn rec_k_t(st: &SinkStep<'_>) -> (u64, f64) {
    (st.k, st.t)
}

/// Summary and recording of one run, fed step by step.
pub struct RunSink {
    expect: feasible_scenario::Expectations,
    frame: Frame,
    builder: SummaryBuilder,
    recorder: Option<Recorder>,
    robot: Option<RobotDraw>,
    status_text: String,
    /// The target last drawn (absolute `q`); a step whose target differs is a re-target.
    last_target: Vec<f64>,
    /// The reference is a trajectory: its target moves every step, which is drawn at most
    /// every [`TRAJECTORY_DRAW_STEPS`] steps and is not an event.
    trajectory: bool,
    last_drawn_k: u64,
    steps: u64,
    terminal: Terminal,
    /// `compute_delay = "one-period"`: the controller's terminal level is its prediction's,
    /// so the sink takes the level of the measured state itself.
    level_of_measured: bool,
}

impl RunSink {
    /// A sink for a run of `s`; writes a recording at `recording` if given.
    pub fn new(
        s: &Scenario,
        frame: Frame,
        terminal: Terminal,
        parameter_names: &[String],
        recording: Option<&Path>,
    ) -> Result<Self, RunError> {
        let robot = match &s.model {
            ModelSpec::Urdf(u) => Some(RobotDraw::new(&u.robot)),
            _ => None,
        };
        let mut sink = RunSink {
            expect: s.expect.clone(),
            builder: SummaryBuilder::new(s),
            recorder: None,
            robot,
            status_text: String::with_capacity(64),
            last_target: match &s.model {
                ModelSpec::Urdf(u) => u.target_q.clone(),
                _ => Vec::new(),
            },
            trajectory: s.reference.as_ref().is_some_and(|r| r.trajectory.is_some()),
            last_drawn_k: 0,
            steps: 0,
            frame,
            terminal,
            level_of_measured: s.controller.compute_delay.lead() > 0,
        };
        if let Some(path) = recording {
            let meta = run_meta(s, &sink.frame, parameter_names);
            let mut rec = Recorder::create(path, &meta)?;
            if let (Some(draw), ModelSpec::Urdf(u)) = (sink.robot.as_mut(), &s.model) {
                rec.log_robot_model(&robot_visual(&draw.robot))?;
                if draw.update(&u.target_q) {
                    rec.log_target(&draw.poses)?;
                }
            }
            sink.recorder = Some(rec);
        }
        Ok(sink)
    }

    /// Record one step (steps in order, step 0 first).
    pub fn push<'a>(&mut self, st: &SinkStep<'a>) -> Result<(), RunError> {
        let bounds = &self.frame.bounds;
        // "In W" is a property of the measured state. Without the lead the controller's
        // level is that state's; with it, the level of the prediction it planned from.
        let level = if self.level_of_measured {
            self.terminal.level(st.x)
        } else {
            st.terminal_level
        };
        self.builder.push(&StepSample {
            t_s: st.t,
            mode: st.mode,
            in_terminal_set: self.frame.in_terminal_set(level),
            state_violation: bounds.state_violation(st.x),
            input_violation: bounds.input_violation(st.u),
            certificate_ok: st.status & feasible_ipc::step_status::DECREASE_NOT_MET == 0,
            solve_time_us: st.solve_time_us,
            over_budget: st.status & step_status::SOLVER_LIMIT != 0,
            fallback_solve: st.status & step_status::SOLVER_FALLBACK != 0,
        });
        if self.robot.is_some() && !st.target.is_empty() {
            self.builder.push_tracking(st.t, st.q, st.qd, st.target);
        }
        // A step with no prediction of its state has no model error to report (not a
        // zero one).
        if st.model_error.is_finite() {
            self.builder.push_model_error(st.model_error);
        }
        self.steps += 1;
        if self.recorder.is_none() {
            return Ok(());
        }
        self.status_text.clear();
        for s in StepStatus::ALL {
            if st.status & s.bit() != 0 {
                if !self.status_text.is_empty() {
                    self.status_text.push(',');
                }
                self.status_text.push_str(s.as_str());
            }
        }
        if self.status_text.is_empty() {
            self.status_text.push_str("ok");
        }
        if !st.target.is_empty()
            && st.target != self.last_target.as_slice()
            && (!self.trajectory || st.k >= self.last_drawn_k + TRAJECTORY_DRAW_STEPS)
        {
            self.retarget(rec_k_t(st), st.target)?;
        }
        let Some(rec) = self.recorder.as_mut() else {
            return Ok(());
        };
        let drawn = self.robot.as_mut().is_some_and(|d| {
            let ok = d.update(st.q);
            if ok {
                d.disturbance_arrows(st.disturbance);
            }
            ok
        });
        let (poses, arrows): (&[LinkPose], &[Arrow]) = match &self.robot {
            Some(d) if drawn => (&d.poses, &d.arrows),
            _ => (&[], &[]),
        };
        let finite = |v: f64| v.is_finite().then_some(v);
        let is_robot = self.frame.coords.is_robot();
        let n = st.q.len();
        let status_level =
            if st.status & (step_status::STATE_REFUSED | step_status::STATE_VIOLATION) != 0 {
                EventLevel::Error
            } else if st.status != 0 {
                EventLevel::Warn
            } else {
                EventLevel::Info
            };
        let mode_level = match st.mode {
            StepMode::Failed | StepMode::Missing => EventLevel::Error,
            StepMode::Restarted => EventLevel::Warn,
            StepMode::Local | StepMode::WarmStart | StepMode::Recomputed => EventLevel::Info,
        };
        // The joint-space series of a robot; a target of another length is not a joint
        // target and is not drawn as one.
        let joint = |v: &'a [f64]| if is_robot && v.len() == n { v } else { &[] };
        rec.log_step(&RecSample {
            k: st.k,
            t: st.t,
            q: joint(st.q),
            q_err: if is_robot {
                st.x.get(..n).unwrap_or(&[])
            } else {
                &[]
            },
            qd: joint(st.qd),
            target: joint(st.target),
            steady_state: joint(st.steady_state),
            x: if is_robot { &[] } else { st.x },
            u: st.u,
            disturbance: st.disturbance,
            parameters: st.parameters,
            phi: finite(st.phi),
            decrease: finite(st.decrease),
            mu_l: finite(st.mu_l),
            terminal_level: finite(level),
            mode: st.mode.as_str(),
            mode_level,
            mode_code: i64::from(st.mode.code()),
            status: &self.status_text,
            status_level,
            status_code: i64::from(st.status),
            solve_time_us: Some(st.solve_time_us),
            link_poses: poses,
            disturbance_arrows: arrows,
        })?;
        Ok(())
    }

    /// A new target from step `k` on: drawn in 3-D and logged as an event.
    fn retarget(&mut self, (k, t): (u64, f64), target: &[f64]) -> Result<(), RunError> {
        self.last_target.clear();
        self.last_target.extend_from_slice(target);
        self.last_drawn_k = k;
        let Some(rec) = self.recorder.as_mut() else {
            return Ok(());
        };
        if let Some(d) = self.robot.as_mut()
            && d.update(target)
        {
            rec.log_target_at(k, t, &d.poses)?;
        }
        if self.trajectory {
            return Ok(());
        }
        let q: Vec<String> = target.iter().map(|v| format!("{v:.4}")).collect();
        rec.log_event(
            k,
            t,
            &format!("re-target: q* = [{}]", q.join(", ")),
            EventLevel::Warn,
        )?;
        Ok(())
    }

    /// Log a text event in the recording at step `k`, time `t` (no-op without one).
    pub fn event(&mut self, k: u64, t: f64, level: EventLevel, text: &str) {
        if let Some(rec) = self.recorder.as_mut() {
            let _ = rec.log_event(k, t, text, level);
        }
    }

    /// Steps pushed so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Close the run with the final state `x_K` at time `t` (`None` if it is unknown, e.g.
    /// an aborted run: the last pushed state is used), evaluate the expectations, finish the
    /// recording (footer, sync) and return the summary.
    pub fn finish(mut self, t: f64, x_final: Option<&[f64]>) -> (RunSummary, Option<RunError>) {
        let (norm, violation, level) = match x_final {
            Some(x) => (
                x.iter().map(|v| v * v).sum::<f64>().sqrt(),
                self.frame.bounds.state_violation(x),
                self.final_level(x),
            ),
            None => (f64::NAN, 0.0, f64::INFINITY),
        };
        let last = FinalState {
            t_s: t,
            norm,
            state_violation: violation,
            in_terminal_set: self.frame.in_terminal_set(level),
        };
        let mut error = None;
        let path: Option<PathBuf> = match self.recorder.take() {
            Some(rec) => match rec.finish() {
                Ok(p) => Some(p),
                Err(e) => {
                    error = Some(RunError::from(e));
                    None
                }
            },
            None => None,
        };
        let mut summary = self.builder.finish(&last, path);
        summary.expectations = Some(self.expect.evaluate(&summary));
        (summary, error)
    }

    fn final_level(&self, x: &[f64]) -> f64 {
        self.terminal.level(x)
    }
}
