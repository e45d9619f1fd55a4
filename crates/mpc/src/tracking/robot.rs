//! The tracking controller on a robot: computed torque at the measured state makes the
//! joints a double integrator, so one linear model holds along the whole motion.
//!
//! At each step, with the measured `(q, qd)`: `M = M(q)`, `h = C(q, qd) qd + g(q) + f(qd)`
//! (RNEA with zero acceleration, friction of the nominal parameters), less `M d` for the
//! acceleration-disturbance estimate `d`. Every input of the plan is bounded by the torque
//! polytope `-tau_max <= M v_j + h <= tau_max` at this state: exact for the input applied
//! (`j = 0`), with `torque_margin` of each limit kept free for the later ones, which will
//! meet another `M` and `h`. The applied torque is `tau = M v_0 + h`. The acceleration box
//! only caps how fast a joint may ramp to its speed limit. A second, torque-sized box (sized
//! once, over sampled configurations and velocities, so that its accelerations are
//! realisable with the torque left after `h`) is the local law's budget inside the terminal
//! set and decides which steady states the robot can hold.
//!
//! The model error that remains is the variation of `M` and `h` within one period and
//! whatever the plant has that the nominal model does not; the velocity box is tightened
//! by `velocity_margin` of the limit to absorb it.

use feasible_model::{DynamicsWorkspace, Parameters, Robot};
use feasible_vocab::StepMode;
use nalgebra::DMatrix;

use super::{TrackingMpc, TrackingOptions, TrackingSpec};
use crate::controller::{Controller, StepReport};
use crate::error::{MpcError, check_len};

/// Tuning of the robot side (margins and the sizing of the acceleration box).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotTrackingOptions {
    /// The tracking controller's own options.
    pub tracking: TrackingOptions,
    /// Share of each velocity limit kept free for model error (the plan's velocity box is
    /// `(1 - velocity_margin) qd_max`).
    pub velocity_margin: f64,
    /// Share of each torque limit the acceleration box leaves free.
    pub torque_margin: f64,
    /// Configurations sampled to size the acceleration box.
    pub samples: usize,
    /// No joint is planned to reach its (tightened) speed limit in fewer periods than this:
    /// `a_i <= qd_max_i / (ramp_periods dt)`. Light distal joints would otherwise be given
    /// accelerations of hundreds of rad/s^2 by the torque sizing alone, and the one-step
    /// model error grows with the acceleration (arm7's wrist: 0.48 rad/s in one period at
    /// ~200 rad/s^2 on rapier).
    pub ramp_periods: f64,
    /// Gain `beta` of the acceleration-disturbance estimate `d <- d + beta (qd_k -
    /// qd_{k|k-1}) / dt` (0: none). The estimate is subtracted from the commanded
    /// acceleration, so an unmodelled load (a payload, a mass error) is cancelled instead of
    /// holding the joints at an offset where no plan meets the decrease.
    pub disturbance_gain: f64,
}

impl Default for RobotTrackingOptions {
    fn default() -> Self {
        RobotTrackingOptions {
            tracking: TrackingOptions::default(),
            velocity_margin: 0.1,
            torque_margin: 0.1,
            samples: 256,
            ramp_periods: 4.0,
            disturbance_gain: 0.2,
        }
    }
}

/// The joint limits the controller keeps (absolute): positions, speeds, efforts.
#[derive(Debug, Clone, PartialEq)]
pub struct JointBox {
    /// Lower position limits (`-inf` for a continuous joint).
    pub q_min: Vec<f64>,
    /// Upper position limits (`inf` for a continuous joint).
    pub q_max: Vec<f64>,
    /// Speed limits (positive).
    pub qd_max: Vec<f64>,
    /// Effort limits (positive).
    pub tau_max: Vec<f64>,
}

impl JointBox {
    /// The URDF's limits of `robot`.
    pub fn of(robot: &Robot) -> Self {
        JointBox {
            q_min: robot.position_lower(),
            q_max: robot.position_upper(),
            qd_max: robot.velocity_limits(),
            tau_max: robot.effort_limits(),
        }
    }
}

/// Finite stand-in for the position range of a continuous joint (rad).
const CONTINUOUS_RANGE: f64 = 2.0 * std::f64::consts::PI;

/// MPC for tracking on a robot (absolute coordinates `x = (q, qd)`; the report's `control`
/// is the joint torque, its `plan` the planned accelerations).
pub struct RobotTracking {
    robot: Robot,
    params: Parameters,
    ws: DynamicsWorkspace,
    inner: TrackingMpc,
    tau_max: Vec<f64>,
    /// The local law's acceleration budget (for the gravity test of a target).
    a_local: Vec<f64>,
    torque_margin: f64,
    mass: DMatrix<f64>,
    h: Vec<f64>,
    fric: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    lo_later: Vec<f64>,
    hi_later: Vec<f64>,
    g: Vec<f64>,
    zero: Vec<f64>,
    probe: Vec<f64>,
    /// Acceleration-disturbance estimate, its bound, and the previous step's predicted
    /// velocity (valid when `have_prediction`).
    dist: Vec<f64>,
    dist_bound: Vec<f64>,
    pred_qd: Vec<f64>,
    have_prediction: bool,
    disturbance_gain: f64,
    dt: f64,
    report: StepReport,
}

impl RobotTracking {
    /// Build for `robot` (nominal `params`), period `dt`, horizon `horizon`, joint limits
    /// `limits`, stage weights
    /// `q_weight` on `x - x_s` (`n x n`) and `r_torque` on the torque (`m x m`; it becomes
    /// `M0' R M0` on the acceleration, `M0 = M(target)`), initial target `target`.
    /// `configurations` are added to the samples that size the acceleration box (the
    /// waypoints of a task).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        robot: &Robot,
        params: &Parameters,
        dt: f64,
        horizon: usize,
        limits: &JointBox,
        q_weight: &DMatrix<f64>,
        r_torque: &DMatrix<f64>,
        target: &[f64],
        configurations: &[Vec<f64>],
        opts: RobotTrackingOptions,
    ) -> Result<Self, MpcError> {
        let m = robot.dof();
        let n = 2 * m;
        check_len("RobotTracking target", target.len(), m)?;
        check_len(
            "RobotTracking Q",
            q_weight.nrows() * q_weight.ncols(),
            n * n,
        )?;
        check_len(
            "RobotTracking R",
            r_torque.nrows() * r_torque.ncols(),
            m * m,
        )?;
        let model = model_error("RobotTracking model");
        let mut ws = DynamicsWorkspace::new(robot);
        check_len("RobotTracking limits q_min", limits.q_min.len(), m)?;
        check_len("RobotTracking limits q_max", limits.q_max.len(), m)?;
        check_len("RobotTracking limits qd_max", limits.qd_max.len(), m)?;
        check_len("RobotTracking limits tau_max", limits.tau_max.len(), m)?;
        let (lower, upper) = (&limits.q_min, &limits.q_max);
        let vel = limits.qd_max.clone();
        let tau_max = limits.tau_max.clone();
        let mut q_min = vec![0.0; m];
        let mut q_max = vec![0.0; m];
        for i in 0..m {
            let (lo, hi) = (lower[i], upper[i]);
            if lo.is_finite() && hi.is_finite() {
                q_min[i] = lo;
                q_max[i] = hi;
            } else {
                let c = target[i];
                q_min[i] = c - CONTINUOUS_RANGE;
                q_max[i] = c + CONTINUOUS_RANGE;
            }
        }
        if tau_max
            .iter()
            .chain(&vel)
            .any(|v| !(v.is_finite() && *v > 0.0))
        {
            return Err(MpcError::Invalid {
                what: "RobotTracking limits",
                why: "every joint needs a finite positive effort and velocity limit".into(),
            });
        }
        let mut mass = DMatrix::zeros(m, m);
        robot
            .mass_matrix(params, target, &mut ws, &mut mass)
            .map_err(model)?;
        let r_acc = mass.transpose() * r_torque * &mass;
        let r_acc = (&r_acc + r_acc.transpose()) * 0.5;

        // Size the acceleration box: a = s w, w_k = tau_max_k / M0_kk, s the largest scale
        // whose worst row keeps |M a| + |h| within (1 - margin) tau_max over the samples
        // whose bias torque leaves any torque at all.
        let w: Vec<f64> = (0..m)
            .map(|k| tau_max[k] / mass[(k, k)].max(1e-9))
            .collect();
        let margin = opts.torque_margin.clamp(0.0, 0.9);
        let vbar: Vec<f64> = vel
            .iter()
            .map(|v| v * (1.0 - opts.velocity_margin))
            .collect();
        let mut sampler = crate::rng::SplitMix64::new(0x005E_ED0F_7AC4);
        let mut q = vec![0.0; m];
        let mut qd = vec![0.0; m];
        let zero = vec![0.0; m];
        let mut h = vec![0.0; m];
        let mut fric = vec![0.0; m];
        let mut scale = f64::INFINITY;
        let mut admissible = 0usize;
        let extra = configurations.len() + 1;
        for s in 0..opts.samples + 2 * extra {
            if s < 2 * extra {
                let c = if s / 2 < configurations.len() {
                    &configurations[s / 2]
                } else {
                    target
                };
                if c.len() != m {
                    continue;
                }
                q.copy_from_slice(c);
            } else {
                for i in 0..m {
                    q[i] = q_min[i] + sampler.unit() * (q_max[i] - q_min[i]);
                }
            }
            for i in 0..m {
                qd[i] = if s < 2 * extra && s % 2 == 0 {
                    0.0
                } else {
                    (2.0 * sampler.unit() - 1.0) * vbar[i]
                };
            }
            robot
                .mass_matrix(params, &q, &mut ws, &mut mass)
                .map_err(model)?;
            robot
                .rnea(params, &q, &qd, &zero, &mut ws, &mut h)
                .map_err(model)?;
            robot
                .friction_torque(params, &qd, &mut fric)
                .map_err(model)?;
            let mut s_here = f64::INFINITY;
            let mut ok = true;
            for i in 0..m {
                let room = (1.0 - margin) * tau_max[i] - (h[i] + fric[i]).abs();
                if room <= 0.0 {
                    ok = false;
                    break;
                }
                let need: f64 = (0..m).map(|k| mass[(i, k)].abs() * w[k]).sum();
                s_here = s_here.min(room / need);
            }
            if ok {
                admissible += 1;
                scale = scale.min(s_here);
            }
        }
        if admissible == 0 || !(scale.is_finite() && scale > 0.0) {
            return Err(MpcError::Invalid {
                what: "RobotTracking torque limits",
                why: format!(
                    "no sampled configuration leaves torque for acceleration beyond gravity, \
                     Coriolis and friction ({} of {} admissible)",
                    admissible,
                    opts.samples + 2 * extra
                ),
            });
        }
        // The plan's inputs are bounded by the torque polytopes at the measured state; the
        // box only caps the ramp. The torque-sized box is what the local law may use inside
        // W, which must hold wherever a steady state can be.
        let ramp = opts.ramp_periods.max(1.0) * dt;
        let a_max: Vec<f64> = vbar.iter().map(|v| v / ramp).collect();
        let a_local: Vec<f64> = w
            .iter()
            .zip(&a_max)
            .map(|(wk, a)| (wk * scale).min(*a) * opts.tracking.local_accel_fraction)
            .collect();
        let mut x_min = q_min.clone();
        let mut x_max = q_max.clone();
        x_min.extend(vbar.iter().map(|v| -v));
        x_max.extend(vbar.iter().copied());
        let spec = TrackingSpec {
            dof: m,
            dt,
            horizon,
            q: q_weight.clone(),
            r: r_acc,
            x_min,
            x_max,
            a_max: a_max.clone(),
            a_local: a_local.clone(),
        };
        let inner = TrackingMpc::new(spec, opts.tracking, target)?;
        let mut report = StepReport::new(n, m, horizon);
        report.target = vec![0.0; m];
        report.steady_state = vec![0.0; m];
        let mut s = RobotTracking {
            robot: robot.clone(),
            params: params.clone(),
            ws,
            inner,
            tau_max,
            a_local,
            torque_margin: margin,
            mass,
            h,
            fric,
            lo: vec![0.0; m],
            hi: vec![0.0; m],
            lo_later: vec![0.0; m],
            hi_later: vec![0.0; m],
            g: vec![0.0; m],
            zero,
            probe: vec![0.0; m],
            dist: vec![0.0; m],
            dist_bound: a_max.iter().map(|a| 0.5 * a).collect(),
            pred_qd: vec![0.0; m],
            have_prediction: false,
            disturbance_gain: opts.disturbance_gain.clamp(0.0, 1.0),
            dt,
            report,
        };
        s.set_target(target)?;
        Ok(s)
    }

    /// The underlying double-integrator controller (its design and spec).
    pub fn inner(&self) -> &TrackingMpc {
        &self.inner
    }

    /// Whether `q` is a steady state the robot can hold with the local law's torque
    /// budget to spare: `|g_i(q)| + sum_k |M_ik(q)| a_local_k <= (1 - margin) tau_max_i`.
    fn holdable(&mut self, q: &[f64]) -> Result<bool, MpcError> {
        let model = model_error("RobotTracking model");
        self.robot
            .gravity_torque(&self.params, q, &mut self.ws, &mut self.g)
            .map_err(model)?;
        self.robot
            .mass_matrix(&self.params, q, &mut self.ws, &mut self.mass)
            .map_err(model)?;
        let m = self.g.len();
        for i in 0..m {
            let need: f64 = (0..m)
                .map(|k| self.mass[(i, k)].abs() * self.a_local[k])
                .sum();
            if self.g[i].abs() + need > (1.0 - self.torque_margin) * self.tau_max[i] {
                return Ok(false);
            }
        }
        Ok(true)
    }

    /// Take a new target: clamped into the admissible steady-state box, then, if the robot
    /// cannot hold it, moved back along the segment from the current steady state to the
    /// furthest point it can hold (bisection): the nearest admissible steady state along
    /// that segment.
    fn project(&mut self, target: &[f64]) -> Result<(), MpcError> {
        let m = self.tau_max.len();
        check_len("target", target.len(), m)?;
        if target.iter().any(|v| !v.is_finite()) {
            return Err(MpcError::Invalid {
                what: "target",
                why: "non-finite entry".into(),
            });
        }
        let d = self.inner.design();
        let mut clamped = [0.0f64; super::MAX_DOF];
        let clamped = &mut clamped[..m.min(super::MAX_DOF)];
        for i in 0..m {
            clamped[i] = target[i].clamp(d.qs_min[i], d.qs_max[i]);
        }
        let mut anchor = [0.0f64; super::MAX_DOF];
        let anchor = &mut anchor[..m.min(super::MAX_DOF)];
        anchor.copy_from_slice(self.inner.target().1);
        let mut probe = std::mem::take(&mut self.probe);
        probe.copy_from_slice(clamped);
        let result = if self.holdable(&probe)? {
            Ok(())
        } else if !self.holdable(anchor)? {
            // Nothing to fall back on: track the clamped target; the plan's torque
            // constraints decide what is reached.
            Ok(())
        } else {
            let (mut ok, mut bad) = (0.0f64, 1.0f64);
            for _ in 0..40 {
                let mid = 0.5 * (ok + bad);
                for i in 0..m {
                    probe[i] = anchor[i] + mid * (clamped[i] - anchor[i]);
                }
                if self.holdable(&probe)? {
                    ok = mid;
                } else {
                    bad = mid;
                }
            }
            for i in 0..m {
                clamped[i] = anchor[i] + ok * (clamped[i] - anchor[i]);
            }
            Ok(())
        };
        self.probe = probe;
        result?;
        self.inner.set_target_projected(target, clamped)
    }

    fn compute_bias(&mut self, q: &[f64], qd: &[f64]) -> Result<(), MpcError> {
        let model = model_error("RobotTracking step");
        self.robot
            .mass_matrix(&self.params, q, &mut self.ws, &mut self.mass)
            .map_err(model)?;
        self.robot
            .rnea(&self.params, q, qd, &self.zero, &mut self.ws, &mut self.h)
            .map_err(model)?;
        self.robot
            .friction_torque(&self.params, qd, &mut self.fric)
            .map_err(model)?;
        for (h, f) in self.h.iter_mut().zip(&self.fric) {
            *h += f;
        }
        Ok(())
    }
}

impl Controller for RobotTracking {
    fn step(&mut self, x: &[f64]) -> Result<&StepReport, MpcError> {
        let m = self.tau_max.len();
        crate::controller::check_state(x, 2 * m)?;
        let (q, qd) = x.split_at(m);
        self.compute_bias(q, qd)?;
        if self.have_prediction && self.disturbance_gain > 0.0 {
            for i in 0..m {
                let innovation = (qd[i] - self.pred_qd[i]) / self.dt;
                let b = self.dist_bound[i];
                self.dist[i] = (self.dist[i] + self.disturbance_gain * innovation).clamp(-b, b);
            }
        }
        // The applied torque is M (v - d) + h: fold -M d into the bias.
        for i in 0..m {
            let mut md = 0.0;
            for k in 0..m {
                md += self.mass[(i, k)] * self.dist[k];
            }
            self.h[i] -= md;
            self.lo[i] = -self.tau_max[i] - self.h[i];
            self.hi[i] = self.tau_max[i] - self.h[i];
            // The later inputs will meet another M and h: they keep a margin of the limit.
            let t = (1.0 - self.torque_margin) * self.tau_max[i];
            self.lo_later[i] = -t - self.h[i];
            self.hi_later[i] = t - self.h[i];
        }
        self.inner.set_input_polytope(
            &self.mass,
            (&self.lo, &self.hi),
            (&self.lo_later, &self.hi_later),
        );
        let rep = self.inner.step(x)?;
        self.report.copy_from(rep);
        self.have_prediction = rep.mode != StepMode::Failed;
        if self.have_prediction {
            self.pred_qd.copy_from_slice(&rep.predicted[3 * m..4 * m]);
        }
        for i in 0..m {
            let mut t = self.h[i];
            for k in 0..m {
                t += self.mass[(i, k)] * rep.control[k];
            }
            // The polytope holds v_0 to the limits up to the solver's tolerance; the brake
            // of a failed step is not constrained by it.
            self.report.control[i] = t.clamp(-self.tau_max[i], self.tau_max[i]);
        }
        Ok(&self.report)
    }

    fn reset(&mut self) {
        self.inner.reset();
        self.have_prediction = false;
        self.dist.iter_mut().for_each(|d| *d = 0.0);
    }

    fn set_target(&mut self, q: &[f64]) -> Result<(), MpcError> {
        self.project(q)
    }
}

/// The [`MpcError`] a robot-model failure becomes, with what was being computed.
fn model_error(what: &'static str) -> impl Fn(feasible_model::ModelError) -> MpcError + Copy {
    move |e| MpcError::Invalid {
        what,
        why: e.to_string(),
    }
}
