//! In-process comparison of suboptimal dual-mode MPC with optimal MPC (what `feasible bench`
//! prints).
//!
//! For each robot (`planar2`, `arm3`, `arm7`) and horizon, the ZOH linearisation at the
//! robot's target is the prediction model *and* the plant: `x_{k+1} = A x_k + B u_k + w_k`
//! with a bounded random disturbance `w_k` (seeded, deterministic), no rapier. The plant is
//! driven by suboptimal dual-mode MPC (Algorithm 2, Appendix ellipsoid, LQR local law);
//! at every step the optimal baselines (classical `x_N = 0`, and dual-mode with the full
//! quadratic cost and `x_N in W`, both solved by clarabel) are stepped on the *same state*,
//! side by side, so all controllers see one state sequence. Each call is timed with
//! [`std::time::Instant`]; step times are grouped by path:
//!
//! * `suboptimal-warm-start`: steps where the shifted plan passed every check;
//! * `suboptimal-local`: steps inside `W` (the local law; the plan is still rolled out
//!   and checked for the report);
//! * `suboptimal-candidate`: `recomputed` or `restarted` steps settled by a solver-free
//!   candidate (no clarabel call, `solver_iterations == 0`);
//! * `suboptimal-recompute`: steps that solved the conic problem (`recomputed` or
//!   `restarted` with clarabel iterations);
//! * `optimal-classical`, `optimal-dual-mode`: steps that solved their QP (local-law steps
//!   of the dual-mode baseline inside `W` are not counted in its row).
//!
//! The ratio is the mean controller time per step over the whole run (every step, local
//! ones included) of the optimal dual-mode baseline over that of suboptimal MPC. After the
//! run, each of the two is also replayed alone over the run's recorded states (the
//! suboptimal controller reset first, and checked to repeat its decisions), which gives the
//! same ratio without the other controllers' solves between two of its steps.
//!
//! The disturbance: a step `w_k = B d_k` with `|d_ki| <= noise * effort_i` every step, and
//! every `pulse_every` steps a kick `w = s B r` (`r` uniform in `[-1, 1]^m`, `s` such
//! that `w'Pw = pulse_level * alpha`), i.e. a push that leaves `W`. The run starts at
//! `x_0 = s0 (q_init - q*, 0)` with the largest `s0 in {1, 1/2, 1/4, ..}` from which the
//! suboptimal controller finds a feasible plan (reported).
//!
//! The module does no I/O: robots are handed in already loaded (`feasible bench` reads
//! them from `robots/`).

use std::time::Instant;

use feasible_model::Robot;
use feasible_vocab::{StepMode, TerminalKind, nearest_rank};
use nalgebra::DMatrix;

use crate::constraint::{BoxConstraints, Terminal, TerminalSet};
use crate::controller::SuboptimalOptions;
use crate::controller::{Controller, DualModeCost, MpcProblem, OptimalMpc, SuboptimalMpc};
use crate::cost::{QuadraticCost, quad_form};
use crate::design::design_terminal;
use crate::error::MpcError;
use crate::model::{LinearModel, PredictionModel};
use crate::robot_model::robot_linear_model;

/// Errors of the benchmark set-up.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// The robot model could not be locked or linearised.
    #[error("bench robot `{robot}`: {what}: {why}")]
    Model {
        /// Robot name.
        robot: String,
        /// What was being done.
        what: &'static str,
        /// The model's error.
        why: String,
    },
    /// The MPC problem could not be built.
    #[error("bench robot `{robot}`, horizon {horizon}: {source}")]
    Mpc {
        /// Robot name.
        robot: String,
        /// Horizon (0 for the terminal set).
        horizon: usize,
        /// The error.
        #[source]
        source: MpcError,
    },
    /// No initial state with a feasible plan was found.
    #[error(
        "bench robot `{robot}`, horizon {horizon}: no feasible initial state (x_N in W unreachable)"
    )]
    Infeasible {
        /// Robot name.
        robot: String,
        /// Horizon.
        horizon: usize,
    },
}

/// One benchmarked robot: URDF file name, locks, target, weights, sample time.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotCase {
    /// Short name (`planar2`, `arm3`, `arm7`).
    pub name: &'static str,
    /// File name inside `robots/`.
    pub urdf: &'static str,
    /// Joints locked before linearising.
    pub lock: &'static [(&'static str, f64)],
    /// Target configuration `q*`.
    pub q_target: &'static [f64],
    /// Initial configuration (the run starts at a fraction of `q_init - q*`).
    pub q_init: &'static [f64],
    /// Weight on `q - q*` in `Q`.
    pub q_weight: f64,
    /// Weight on `qd` in `Q`.
    pub qd_weight: f64,
    /// `R = r_weight I`.
    pub r_weight: f64,
    /// Controller sample time (s).
    pub dt: f64,
    /// Velocity limits overriding the URDF's (`None`: URDF).
    pub qd_max: Option<&'static [f64]>,
}

impl RobotCase {
    /// The case's robot with its joints locked.
    pub fn locked(&self, robot: &Robot) -> Result<Robot, BenchError> {
        if self.lock.is_empty() {
            return Ok(robot.clone());
        }
        robot.lock(self.lock).map_err(|e| BenchError::Model {
            robot: self.name.into(),
            what: "lock",
            why: e.to_string(),
        })
    }

    /// `Q = diag(q_weight I, qd_weight I)` for `dof` joints.
    pub fn state_weight(&self, dof: usize) -> DMatrix<f64> {
        DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(
            2 * dof,
            (0..2 * dof).map(|i| {
                if i < dof {
                    self.q_weight
                } else {
                    self.qd_weight
                }
            }),
        ))
    }
}

/// The three robots: planar2 and arm7 as in `scenarios/` (planar2-reach, arm7-reach-push),
/// arm3 with the arm7 weights and sample time.
pub fn robot_cases() -> [RobotCase; 3] {
    [
        RobotCase {
            name: "planar2",
            urdf: "planar2.urdf",
            lock: &[],
            q_target: &[0.6, -0.8],
            q_init: &[0.0, 0.0],
            q_weight: 100.0,
            qd_weight: 1.0,
            r_weight: 0.01,
            dt: 0.02,
            qd_max: Some(&[2.0, 2.5]),
        },
        RobotCase {
            name: "arm3",
            urdf: "arm3.urdf",
            lock: &[],
            q_target: &[0.3, 0.5, -0.9],
            q_init: &[0.0, 0.2, -0.4],
            q_weight: 100.0,
            qd_weight: 1.0,
            r_weight: 0.01,
            dt: 0.01,
            qd_max: None,
        },
        RobotCase {
            name: "arm7",
            urdf: "arm7.urdf",
            lock: &[("finger_left", 0.02)],
            q_target: &[0.0, 0.5, 0.0, -1.2, 0.0, 0.9, 0.0],
            q_init: &[0.0, 0.2, 0.0, -0.6, 0.0, 0.6, 0.0],
            q_weight: 100.0,
            qd_weight: 1.0,
            r_weight: 0.01,
            dt: 0.01,
            qd_max: None,
        },
    ]
}

/// A robot's linear MPC data (horizon-independent): model, cost, boxes, terminal set.
#[derive(Debug, Clone)]
pub struct RobotProblem {
    /// Robot name.
    pub name: String,
    /// ZOH model `(A, B)` at the target.
    pub model: LinearModel,
    /// Stage cost.
    pub cost: QuadraticCost,
    /// Boxes in controller coordinates.
    pub bounds: BoxConstraints,
    /// Appendix ellipsoid with the LQR law.
    pub terminal: Terminal,
    /// `q_init - q*` stacked with zero velocities.
    pub x_init: Vec<f64>,
    /// Time of the terminal-set computation (LQR, Lyapunov, Appendix level), microseconds.
    pub terminal_set_us: f64,
}

impl RobotProblem {
    /// Lock, linearise at the target and design the terminal set (timed).
    pub fn new(case: &RobotCase, robot: &Robot) -> Result<Self, BenchError> {
        let model_err = |what, e: &dyn std::fmt::Display| BenchError::Model {
            robot: case.name.into(),
            what,
            why: e.to_string(),
        };
        let robot = case.locked(robot)?;
        let params = robot.nominal_parameters();
        let lin = robot
            .linearize(&params, case.q_target, case.dt)
            .map_err(|e| model_err("linearize", &e))?;
        let mpc_err = |source| BenchError::Mpc {
            robot: case.name.into(),
            horizon: 0,
            source,
        };
        let dof = robot.dof();
        if case.q_init.len() != dof {
            return Err(model_err(
                "q_init",
                &format!("has {} entries for {dof} joints", case.q_init.len()),
            ));
        }
        let model = robot_linear_model(&lin).map_err(mpc_err)?;
        let (lo, hi) = (robot.position_lower(), robot.position_upper());
        let vel = case
            .qd_max
            .map(<[f64]>::to_vec)
            .unwrap_or_else(|| robot.velocity_limits());
        let effort = robot.effort_limits();
        let g = &lin.tau_gravity;
        let t = case.q_target;
        let bounds = BoxConstraints {
            u_min: (0..dof).map(|i| -effort[i] - g[i]).collect(),
            u_max: (0..dof).map(|i| effort[i] - g[i]).collect(),
            x_min: (0..dof)
                .map(|i| lo[i] - t[i])
                .chain(vel.iter().map(|v| -v))
                .collect(),
            x_max: (0..dof)
                .map(|i| hi[i] - t[i])
                .chain(vel.iter().copied())
                .collect(),
        };
        let q = case.state_weight(dof);
        let cost =
            QuadraticCost::new(q, DMatrix::identity(dof, dof) * case.r_weight).map_err(mpc_err)?;
        let t0 = Instant::now();
        let design = design_terminal(&model, &cost, &bounds, &TerminalKind::Ellipsoid, None, None)
            .map_err(mpc_err)?;
        let terminal_set_us = t0.elapsed().as_secs_f64() * 1e6;
        let x_init = (0..dof)
            .map(|i| case.q_init[i] - t[i])
            .chain(std::iter::repeat_n(0.0, dof))
            .collect();
        Ok(Self {
            name: case.name.into(),
            model,
            cost,
            bounds,
            terminal: design.terminal,
            x_init,
            terminal_set_us,
        })
    }

    /// The dual-mode problem (`x_N in W`) at horizon `horizon`.
    pub fn dual_mode(&self, horizon: usize) -> MpcProblem<LinearModel> {
        MpcProblem {
            model: self.model.clone(),
            cost: self.cost.clone(),
            bounds: self.bounds.clone(),
            terminal: self.terminal.clone(),
            horizon,
        }
    }

    /// The classical problem (`x_N = 0`) at horizon `horizon`.
    pub fn classical(&self, horizon: usize) -> MpcProblem<LinearModel> {
        MpcProblem {
            terminal: Terminal::Origin,
            ..self.dual_mode(horizon)
        }
    }
}

/// Run-length and disturbance settings.
#[derive(Debug, Clone, PartialEq)]
pub struct BenchSettings {
    /// Closed-loop steps per (robot, horizon).
    pub steps: usize,
    /// Per-step torque noise bound as a fraction of the effort limit.
    pub noise: f64,
    /// Steps between kicks (0: none).
    pub pulse_every: usize,
    /// Kick size as a level of `W` (`w'Pw = pulse_level alpha`).
    pub pulse_level: f64,
    /// Seed of the disturbance generator.
    pub seed: u64,
    /// `mu` of the suboptimal controller.
    pub mu: f64,
    /// [`SuboptimalOptions::fast_solve`] of the suboptimal controller (`false`: every
    /// clarabel solve at full accuracy, as before the fast solve existed).
    pub fast_solve: bool,
    /// [`SuboptimalOptions::early_stop`] of the suboptimal controller (with `fast_solve`).
    pub early_stop: bool,
    /// Runs of the headline case (arm7, N = 20): the headline ratio is the median of their
    /// ratios (each run's ratio as defined in [`BenchReport::ratio_optimal_over_suboptimal`]);
    /// the first run gives the rows. 1: a single run.
    pub ratio_repeats: usize,
}

impl BenchSettings {
    /// The full run (what `feasible bench` uses).
    pub fn full() -> Self {
        Self {
            steps: 1000,
            noise: 0.002,
            pulse_every: 100,
            pulse_level: 4.0,
            seed: 7,
            mu: 0.1,
            fast_solve: true,
            early_stop: true,
            ratio_repeats: 5,
        }
    }

    /// A short run for tests (`--quick`).
    pub fn quick() -> Self {
        Self {
            steps: 60,
            pulse_every: 30,
            ratio_repeats: 1,
            ..Self::full()
        }
    }
}

/// One row of the table: a path's per-step times.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Row {
    /// Robot name.
    pub robot: String,
    /// Horizon `N`.
    pub horizon: usize,
    /// `suboptimal-warm-start`, `suboptimal-local`, `suboptimal-candidate`,
    /// `suboptimal-recompute`, `optimal-classical`, `optimal-dual-mode`.
    pub path: &'static str,
    /// Number of timed steps.
    pub samples: usize,
    /// Median (microseconds).
    pub median_us: f64,
    /// 99th percentile, nearest rank (microseconds).
    pub p99_us: f64,
    /// Maximum (microseconds).
    pub max_us: f64,
    /// Mean (microseconds).
    pub mean_us: f64,
}

/// The mean-time comparison of one (robot, horizon) run.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RatioRow {
    /// Robot name.
    pub robot: String,
    /// Horizon `N`.
    pub horizon: usize,
    /// Steps in the run.
    pub steps: usize,
    /// Scale `s0` of the initial state.
    pub initial_scale: f64,
    /// Mean suboptimal step time over the run (microseconds).
    pub suboptimal_mean_us: f64,
    /// Mean optimal dual-mode step time over the run (microseconds).
    pub optimal_dual_mode_mean_us: f64,
    /// Mean optimal classical step time over the run (microseconds).
    pub optimal_classical_mean_us: f64,
    /// `optimal_dual_mode_mean_us / suboptimal_mean_us`.
    pub ratio_dual_mode: f64,
    /// `optimal_classical_mean_us / suboptimal_mean_us`.
    pub ratio_classical: f64,
    /// Mean suboptimal step time when the controller is stepped alone over the run's
    /// states (no other controller between its steps; microseconds).
    pub replayed_suboptimal_mean_us: f64,
    /// Mean optimal dual-mode step time, stepped alone over the same states.
    pub replayed_optimal_dual_mode_mean_us: f64,
    /// `replayed_optimal_dual_mode_mean_us / replayed_suboptimal_mean_us`.
    pub ratio_dual_mode_replayed: f64,
    /// The suboptimal replay took the run's decisions: the same mode and a bit-identical
    /// control at every step.
    pub replay_identical: bool,
    /// Suboptimal step modes over the run: local, warm-start, recomputed, restarted, failed.
    pub modes: [usize; 5],
    /// Optimal classical steps that found no plan.
    pub classical_failed: usize,
    /// Early-stopped clarabel solves of the suboptimal controller whose plan was checked,
    /// and how many passed ([`SuboptimalMpc::early_stop_counts`]; set-up steps included).
    pub early_stop_checked_passed: [u64; 2],
}

/// Terminal-set computation time of one robot.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TerminalRow {
    /// Robot name.
    pub robot: String,
    /// States `n`.
    pub n: usize,
    /// Inputs `m`.
    pub m: usize,
    /// Appendix ellipsoid design time (microseconds, one run).
    pub terminal_set_us: f64,
}

/// Everything `feasible bench` prints.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct BenchReport {
    /// Per-path rows.
    pub rows: Vec<Row>,
    /// Headline ratio: `arm7`, `N = 20` if measured, else the last run; optimal dual-mode
    /// over suboptimal, mean (wall-clock) step time over the disturbed run, both measured
    /// side by side in that run. With [`BenchSettings::ratio_repeats`] `R > 1` the case is
    /// run `R` times (identical, deterministic runs: same states, same modes) and this is
    /// the median of the `R` ratios, listed in [`Self::ratio_repeats`]: preemption by other
    /// processes only adds time, and to one run more than another.
    pub ratio_optimal_over_suboptimal: f64,
    /// The headline case's ratio in each of its runs (the first is the one in `ratios`).
    pub ratio_repeats: Vec<f64>,
    /// The headline ratio with each controller stepped alone over the same states
    /// ([`RatioRow::ratio_dual_mode_replayed`]), median over the same runs.
    pub ratio_replayed_optimal_over_suboptimal: f64,
    /// The replayed ratio in each run.
    pub ratio_replayed_repeats: Vec<f64>,
    /// Which run the headline ratio comes from (`robot N=..`).
    pub ratio_case: String,
    /// Per-run mean-time comparisons.
    pub ratios: Vec<RatioRow>,
    /// Terminal-set computation times.
    pub terminal_sets: Vec<TerminalRow>,
    /// The tracking controller's step times beside the regulator's (one per robot).
    pub tracking: Vec<TrackingRow>,
    /// How the runs were made (plant, disturbance, build).
    pub method: String,
}

/// The tracking controller against the regulator, one robot, `N = 20` if measured.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TrackingRow {
    /// Robot name.
    pub robot: String,
    /// Horizon `N`.
    pub horizon: usize,
    /// Median warm-start step of the tracking controller (microseconds).
    pub tracking_warm_start_median_us: f64,
    /// Median warm-start step of the suboptimal regulator, same robot and horizon.
    pub regulator_warm_start_median_us: f64,
    /// `tracking_warm_start_median_us / regulator_warm_start_median_us`.
    pub warm_start_ratio: f64,
    /// Median recompute step of the tracking controller (microseconds).
    pub tracking_recompute_median_us: f64,
    /// Median recompute step of the suboptimal regulator.
    pub regulator_recompute_median_us: f64,
    /// Tracking step modes over its run: local, warm-start, recomputed, restarted, failed.
    pub modes: [usize; 5],
}

/// RK4 of the nominal rigid-body dynamics over `dt` (10 substeps), the torque held: the
/// plant of the tracking benchmark.
fn rk4_robot(
    robot: &Robot,
    params: &feasible_model::Parameters,
    ws: &mut feasible_model::DynamicsWorkspace,
    x: &mut [f64],
    tau: &[f64],
    dt: f64,
) -> Result<(), feasible_model::ModelError> {
    let m = robot.dof();
    let n = 2 * m;
    let sub = 10;
    let h = dt / sub as f64;
    let mut k = [vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]];
    let mut xs = vec![0.0; n];
    let mut qdd = vec![0.0; m];
    for _ in 0..sub {
        for stage in 0..4 {
            let c = [0.0, 0.5, 0.5, 1.0][stage];
            for i in 0..n {
                xs[i] = x[i]
                    + if stage == 0 {
                        0.0
                    } else {
                        c * h * k[stage - 1][i]
                    };
            }
            let (q, qd) = xs.split_at(m);
            robot.forward_dynamics(params, q, qd, tau, ws, &mut qdd)?;
            k[stage][..m].copy_from_slice(qd);
            k[stage][m..].copy_from_slice(&qdd);
        }
        for i in 0..n {
            x[i] += h / 6.0 * (k[0][i] + 2.0 * k[1][i] + 2.0 * k[2][i] + k[3][i]);
        }
    }
    Ok(())
}

/// The tracking controller on `case`'s robot moving between its target and the mirror of
/// its initial configuration about it (moves of twice `q_init - q*`), every quarter of the
/// run, on the nominal dynamics. Rows `tracking-local`, `tracking-warm-start` (solver-free),
/// `tracking-recompute` (every step that ran clarabel: recomputed, restarted, and warm
/// starts kept after a solve that was not cheaper), and the modes.
pub fn run_tracking_case(
    case: &RobotCase,
    robot: &Robot,
    horizon: usize,
    settings: &BenchSettings,
) -> Result<(Vec<Row>, [usize; 5]), BenchError> {
    use crate::tracking::{JointBox, RobotTracking, RobotTrackingOptions};
    let model_err = |what, e: &dyn std::fmt::Display| BenchError::Model {
        robot: case.name.into(),
        what,
        why: e.to_string(),
    };
    let mpc_err = |source| BenchError::Mpc {
        robot: case.name.into(),
        horizon,
        source,
    };
    let robot = case.locked(robot)?;
    let dof = robot.dof();
    let params = robot.nominal_parameters();
    let mut limits = JointBox::of(&robot);
    if let Some(v) = case.qd_max {
        limits.qd_max = v.to_vec();
    }
    let a: Vec<f64> = case.q_target.to_vec();
    let b: Vec<f64> = (0..dof)
        .map(|i| {
            let t = 2.0 * case.q_target[i] - case.q_init[i];
            t.clamp(limits.q_min[i] + 0.3, limits.q_max[i] - 0.3)
        })
        .collect();
    let q = case.state_weight(dof);
    let r = DMatrix::identity(dof, dof) * case.r_weight;
    let mut ctrl = RobotTracking::new(
        &robot,
        &params,
        case.dt,
        horizon,
        &limits,
        &q,
        &r,
        &a,
        &[a.clone(), b.clone()],
        RobotTrackingOptions {
            tracking: crate::tracking::TrackingOptions {
                mu: settings.mu,
                ..Default::default()
            },
            ..Default::default()
        },
    )
    .map_err(mpc_err)?;
    let mut ws = feasible_model::DynamicsWorkspace::new(&robot);
    let mut x = vec![0.0; 2 * dof];
    x[..dof].copy_from_slice(&a);
    let (mut t_local, mut t_warm, mut t_rec) = (Vec::new(), Vec::new(), Vec::new());
    let mut modes = [0usize; 5];
    let quarter = (settings.steps / 4).max(1);
    let mut tau = vec![0.0; dof];
    for k in 0..settings.steps {
        if k % quarter == 0 {
            let goal = if (k / quarter).is_multiple_of(2) {
                &b
            } else {
                &a
            };
            ctrl.set_target(goal).map_err(mpc_err)?;
        }
        let t0 = Instant::now();
        let rep = ctrl.step(&x).map_err(mpc_err)?;
        let t = t0.elapsed().as_secs_f64();
        modes[mode_index(rep.mode)] += 1;
        // A warm start kept after a solve that was not cheaper paid for the solve: it is
        // timed with the recomputes, so that the warm-start row is the solver-free path.
        match rep.mode {
            StepMode::Local => t_local.push(t),
            StepMode::WarmStart if rep.solver_iterations == 0 => t_warm.push(t),
            StepMode::WarmStart | StepMode::Recomputed | StepMode::Restarted => t_rec.push(t),
            StepMode::Failed | StepMode::Missing => {}
        }
        tau.copy_from_slice(&rep.control);
        rk4_robot(&robot, &params, &mut ws, &mut x, &tau, case.dt)
            .map_err(|e| model_err("plant", &e))?;
    }
    let name = case.name;
    Ok((
        vec![
            stats(name, horizon, "tracking-local", &mut t_local),
            stats(name, horizon, "tracking-warm-start", &mut t_warm),
            stats(name, horizon, "tracking-recompute", &mut t_rec),
        ],
        modes,
    ))
}

/// Median of `v` (NaN when empty).
fn median(v: &[f64]) -> f64 {
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    let at = |i: usize| v.get(i).copied().unwrap_or(f64::NAN);
    match v.len() {
        0 => f64::NAN,
        l if l % 2 == 1 => at(l / 2),
        l => 0.5 * (at(l / 2 - 1) + at(l / 2)),
    }
}

/// Per-path statistics of a list of durations in seconds (`None` when empty).
fn stats(robot: &str, horizon: usize, path: &'static str, times: &mut [f64]) -> Row {
    times.sort_by(f64::total_cmp);
    let us = |v: f64| v * 1e6;
    let n = times.len();
    // A path never taken reports NaN (written `null`).
    let pick = |q: f64| nearest_rank(times, q).map_or(f64::NAN, us);
    let mean = if n == 0 {
        f64::NAN
    } else {
        us(times.iter().sum::<f64>() / n as f64)
    };
    Row {
        robot: robot.into(),
        horizon,
        path,
        samples: n,
        median_us: pick(0.5),
        p99_us: pick(0.99),
        max_us: times.last().copied().map_or(f64::NAN, us),
        mean_us: mean,
    }
}

/// The disturbance generator.
use crate::rng::SplitMix64 as Rng;

fn mode_index(m: StepMode) -> usize {
    match m {
        StepMode::Local => 0,
        StepMode::WarmStart => 1,
        StepMode::Recomputed => 2,
        StepMode::Restarted => 3,
        // `missing` is the real-time loop's word, which no controller reports; a step
        // without a plan is counted as `failed`.
        StepMode::Failed | StepMode::Missing => 4,
    }
}

fn time<R>(f: impl FnOnce() -> R) -> (R, f64) {
    let t0 = Instant::now();
    let r = f();
    (r, t0.elapsed().as_secs_f64())
}

/// Measured rows and the ratio of one (robot, horizon) run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunResult {
    /// The six path rows.
    pub rows: Vec<Row>,
    /// The mean-time comparison.
    pub ratio: RatioRow,
}

/// Run one (robot, horizon) comparison.
pub fn run_case(
    problem: &RobotProblem,
    horizon: usize,
    settings: &BenchSettings,
) -> Result<RunResult, BenchError> {
    let name = problem.name.as_str();
    let mpc_err = |source| BenchError::Mpc {
        robot: name.into(),
        horizon,
        source,
    };
    let opts = SuboptimalOptions {
        mu: settings.mu,
        fast_solve: settings.fast_solve,
        early_stop: settings.fast_solve && settings.early_stop,
        ..SuboptimalOptions::default()
    };
    let mut sub =
        SuboptimalMpc::new_linear(problem.dual_mode(horizon), opts.clone()).map_err(mpc_err)?;
    let mut opt_c = OptimalMpc::new(
        problem.classical(horizon),
        DualModeCost::FullQuadratic,
        opts.max_solver_iterations,
    )
    .map_err(mpc_err)?;
    let mut opt_d = OptimalMpc::new(
        problem.dual_mode(horizon),
        DualModeCost::FullQuadratic,
        opts.max_solver_iterations,
    )
    .map_err(mpc_err)?;
    let (n, m) = (problem.model.nx(), problem.model.nu());
    let (a, b) = (problem.model.a(), problem.model.b());
    // Largest initial scale with a feasible plan.
    let mut scale = 1.0;
    let mut x = vec![0.0; n];
    loop {
        x.iter_mut()
            .zip(&problem.x_init)
            .for_each(|(xi, x0)| *xi = scale * x0);
        sub.reset();
        let mode = sub.step(&x).map_err(mpc_err)?.mode;
        sub.reset();
        if mode != StepMode::Failed {
            break;
        }
        scale *= 0.5;
        if scale < 1e-3 {
            return Err(BenchError::Infeasible {
                robot: name.into(),
                horizon,
            });
        }
    }
    let (p_mat, alpha) = match problem.terminal.set() {
        Some(TerminalSet::Ellipsoid { p, alpha }) => (Some(p), *alpha),
        _ => (None, 1.0),
    };
    let effort: Vec<f64> = (0..m)
        .map(|i| 0.5 * (problem.bounds.u_max[i] - problem.bounds.u_min[i]))
        .collect();
    let mut rng = Rng(settings.seed);
    let mut d = vec![0.0; m];
    let mut w = vec![0.0; n];
    let mut next = vec![0.0; n];
    let mut u = vec![0.0; m];
    let mut t_warm = Vec::with_capacity(settings.steps);
    let mut t_rec = Vec::with_capacity(settings.steps);
    let mut t_cand = Vec::with_capacity(settings.steps);
    let mut t_local = Vec::with_capacity(settings.steps);
    let mut t_oc = Vec::with_capacity(settings.steps);
    let mut t_od = Vec::with_capacity(settings.steps);
    let (mut sum_sub, mut sum_oc, mut sum_od) = (0.0, 0.0, 0.0);
    let mut modes = [0usize; 5];
    let mut classical_failed = 0;
    // The run's states, modes and controls, for the replay below.
    let mut xs: Vec<f64> = Vec::with_capacity(settings.steps * n);
    let mut run_modes: Vec<StepMode> = Vec::with_capacity(settings.steps);
    let mut run_controls: Vec<f64> = Vec::with_capacity(settings.steps * m);
    for k in 0..settings.steps {
        xs.extend_from_slice(&x);
        let t0 = Instant::now();
        let r = sub.step(&x);
        let t = t0.elapsed().as_secs_f64();
        let r = r.map_err(mpc_err)?;
        let mode = r.mode;
        u.copy_from_slice(&r.control);
        run_modes.push(mode);
        run_controls.extend_from_slice(&r.control);
        sum_sub += t;
        modes[mode_index(mode)] += 1;
        match mode {
            StepMode::WarmStart => t_warm.push(t),
            StepMode::Recomputed | StepMode::Restarted if r.solver_iterations > 0 => t_rec.push(t),
            StepMode::Recomputed | StepMode::Restarted => t_cand.push(t),
            StepMode::Local => t_local.push(t),
            StepMode::Failed | StepMode::Missing => {}
        }
        let (r, t) = time(|| opt_c.step(&x).map(|r| r.mode));
        let mode_c = r.map_err(mpc_err)?;
        sum_oc += t;
        t_oc.push(t);
        if mode_c == StepMode::Failed {
            classical_failed += 1;
        }
        let (r, t) = time(|| opt_d.step(&x).map(|r| r.mode));
        let mode_d = r.map_err(mpc_err)?;
        sum_od += t;
        if mode_d != StepMode::Local {
            t_od.push(t);
        }
        // Plant: the model plus a bounded disturbance w = B d.
        let kick = settings.pulse_every > 0 && k % settings.pulse_every == settings.pulse_every / 2;
        let bound = if kick { 1.0 } else { settings.noise };
        d.iter_mut()
            .zip(&effort)
            .for_each(|(di, e)| *di = bound * e * rng.sym());
        for (i, wi) in w.iter_mut().enumerate() {
            *wi = (0..m).map(|j| b[(i, j)] * d[j]).sum();
        }
        if kick && let Some(p) = p_mat {
            let level = quad_form(p, &w);
            if level > 0.0 {
                let s = (settings.pulse_level * alpha / level).sqrt();
                w.iter_mut().for_each(|v| *v *= s);
            }
        }
        for (i, xn) in next.iter_mut().enumerate() {
            *xn = (0..n).map(|j| a[(i, j)] * x[j]).sum::<f64>()
                + (0..m).map(|j| b[(i, j)] * u[j]).sum::<f64>()
                + w[i];
        }
        x.copy_from_slice(&next);
    }
    // Replay: each controller alone over the same states, so that no other controller runs
    // between two of its steps. Interleaved, every suboptimal step follows the classical
    // baseline's clarabel solve (~4 ms on arm7 N = 20), which leaves the caches and branch
    // predictors cold for it: a local step takes ~1.7-2.5 us back to back and ~3-5 us
    // after such a solve (BENCHMARKS.md). The controllers are deterministic, so the
    // suboptimal replay (after a reset, which also restores its adapted early-stop
    // tolerances) repeats the run's decisions; `replay_identical` says whether it did.
    let early_counts = sub.early_stop_counts();
    sub.reset();
    let mut sum_sub_replay = 0.0;
    let mut replay_identical = true;
    for (k, xk) in xs.chunks_exact(n).enumerate() {
        let t0 = Instant::now();
        let r = sub.step(xk);
        let t = t0.elapsed().as_secs_f64();
        let r = r.map_err(mpc_err)?;
        // Same mode and bit-identical control at every step.
        replay_identical &= run_modes.get(k) == Some(&r.mode)
            && run_controls.get(k * m..(k + 1) * m).is_some_and(|c| {
                c.iter()
                    .zip(&r.control)
                    .all(|(a, b)| a.to_bits() == b.to_bits())
            });
        sum_sub_replay += t;
    }
    opt_d.reset();
    let mut sum_od_replay = 0.0;
    for xk in xs.chunks_exact(n) {
        let (r, t) = time(|| opt_d.step(xk).map(|r| r.mode));
        r.map_err(mpc_err)?;
        sum_od_replay += t;
    }
    let steps = settings.steps.max(1) as f64;
    let us = |s: f64| s / steps * 1e6;
    let rows = vec![
        stats(name, horizon, "suboptimal-warm-start", &mut t_warm),
        stats(name, horizon, "suboptimal-local", &mut t_local),
        stats(name, horizon, "suboptimal-candidate", &mut t_cand),
        stats(name, horizon, "suboptimal-recompute", &mut t_rec),
        stats(name, horizon, "optimal-classical", &mut t_oc),
        stats(name, horizon, "optimal-dual-mode", &mut t_od),
    ];
    let ratio = RatioRow {
        robot: name.into(),
        horizon,
        steps: settings.steps,
        initial_scale: scale,
        suboptimal_mean_us: us(sum_sub),
        optimal_dual_mode_mean_us: us(sum_od),
        optimal_classical_mean_us: us(sum_oc),
        ratio_dual_mode: sum_od / sum_sub,
        ratio_classical: sum_oc / sum_sub,
        replayed_suboptimal_mean_us: us(sum_sub_replay),
        replayed_optimal_dual_mode_mean_us: us(sum_od_replay),
        ratio_dual_mode_replayed: sum_od_replay / sum_sub_replay,
        replay_identical,
        modes,
        classical_failed,
        early_stop_checked_passed: [early_counts.0, early_counts.1],
    };
    Ok(RunResult { rows, ratio })
}

/// Run every (robot, horizon) pair and assemble the report. `robots` are the loaded URDFs
/// paired with their cases.
pub fn run(
    robots: &[(RobotCase, Robot)],
    horizons: &[usize],
    settings: &BenchSettings,
) -> Result<BenchReport, BenchError> {
    let mut rows = Vec::new();
    let mut ratios = Vec::new();
    let mut terminal_sets = Vec::new();
    let mut problems = Vec::new();
    for (case, robot) in robots {
        let problem = RobotProblem::new(case, robot)?;
        terminal_sets.push(TerminalRow {
            robot: case.name.into(),
            n: problem.model.nx(),
            m: problem.model.nu(),
            terminal_set_us: problem.terminal_set_us,
        });
        for &h in horizons {
            let r = run_case(&problem, h, settings)?;
            rows.extend(r.rows);
            ratios.push(r.ratio);
        }
        problems.push(problem);
    }
    let head = ratios
        .iter()
        .find(|r| r.robot == "arm7" && r.horizon == 20)
        .or(ratios.last());
    let mut ratio_repeats: Vec<f64> = head.map(|r| r.ratio_dual_mode).into_iter().collect();
    let mut replayed_repeats: Vec<f64> = head
        .map(|r| r.ratio_dual_mode_replayed)
        .into_iter()
        .collect();
    let ratio_case = head.map_or(String::new(), |r| format!("{} N={}", r.robot, r.horizon));
    if let Some(h) = head
        && let Some(problem) = problems.iter().find(|p| p.name == h.robot)
    {
        for _ in 1..settings.ratio_repeats {
            let r = run_case(problem, h.horizon, settings)?.ratio;
            ratio_repeats.push(r.ratio_dual_mode);
            replayed_repeats.push(r.ratio_dual_mode_replayed);
        }
    }
    let ratio = median(&ratio_repeats);
    let ratio_replayed = median(&replayed_repeats);
    let mut tracking = Vec::new();
    for (case, robot) in robots {
        let h = if horizons.contains(&20) {
            20
        } else {
            horizons.first().copied().unwrap_or(20)
        };
        let (trows, modes) = run_tracking_case(case, robot, h, settings)?;
        let find = |rows: &[Row], path: &str| {
            rows.iter()
                .find(|r| r.robot == case.name && r.horizon == h && r.path == path)
                .map_or(f64::NAN, |r| r.median_us)
        };
        let tw = find(&trows, "tracking-warm-start");
        let rw = find(&rows, "suboptimal-warm-start");
        tracking.push(TrackingRow {
            robot: case.name.into(),
            horizon: h,
            tracking_warm_start_median_us: tw,
            regulator_warm_start_median_us: rw,
            warm_start_ratio: tw / rw,
            tracking_recompute_median_us: find(&trows, "tracking-recompute"),
            regulator_recompute_median_us: find(&rows, "suboptimal-recompute"),
            modes,
        });
        rows.extend(trows);
    }
    let method = format!(
        "in-process, one thread; plant = the ZOH linear model x+ = Ax + Bu + w (no rapier), \
         w = B d with |d_i| <= {} * effort_i every step and a kick to x'Px = {} alpha every {} \
         steps (seed {}); {} steps per run; suboptimal dual-mode MPC (mu = {}) drives the \
         plant, optimal classical (x_N = 0) and optimal dual-mode (full quadratic cost, x_N in W) \
         are stepped on the same states, interleaved step by step; replayed: each controller \
         stepped alone over the run's recorded states; tracking: MPC for tracking on the \
         nominal rigid-body dynamics (RK4, 10 substeps), moving between q* and its mirror \
         about q_init every quarter of the run; clarabel {}",
        settings.noise,
        settings.pulse_level,
        settings.pulse_every,
        settings.seed,
        settings.steps,
        settings.mu,
        "0.11",
    );
    Ok(BenchReport {
        rows,
        ratio_optimal_over_suboptimal: ratio,
        ratio_repeats,
        ratio_replayed_optimal_over_suboptimal: ratio_replayed,
        ratio_replayed_repeats: replayed_repeats,
        ratio_case,
        ratios,
        terminal_sets,
        tracking,
        method,
    })
}

impl BenchReport {
    /// The report as a plain-text table.
    pub fn table(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{:<8} {:>3}  {:<22} {:>7} {:>11} {:>11} {:>11}",
            "robot", "N", "path", "samples", "median_us", "p99_us", "max_us"
        );
        for r in &self.rows {
            let _ = writeln!(
                s,
                "{:<8} {:>3}  {:<22} {:>7} {:>11.2} {:>11.2} {:>11.2}",
                r.robot, r.horizon, r.path, r.samples, r.median_us, r.p99_us, r.max_us
            );
        }
        let _ = writeln!(s);
        let _ = writeln!(
            s,
            "{:<8} {:>3}  {:>6} {:>12} {:>12} {:>12} {:>9} {:>9}  modes l/w/rc/rs/f  early checked/passed",
            "robot",
            "N",
            "s0",
            "sub_mean_us",
            "optD_mean_us",
            "optC_mean_us",
            "optD/sub",
            "optC/sub"
        );
        for r in &self.ratios {
            let _ = writeln!(
                s,
                "{:<8} {:>3}  {:>6.3} {:>12.2} {:>12.2} {:>12.2} {:>9.1} {:>9.1}  {:?}  {:?}",
                r.robot,
                r.horizon,
                r.initial_scale,
                r.suboptimal_mean_us,
                r.optimal_dual_mode_mean_us,
                r.optimal_classical_mean_us,
                r.ratio_dual_mode,
                r.ratio_classical,
                r.modes,
                r.early_stop_checked_passed
            );
        }
        let _ = writeln!(s);
        for t in &self.terminal_sets {
            let _ = writeln!(
                s,
                "terminal set {:<8} (n = {}, m = {}): {:.1} us",
                t.robot, t.n, t.m, t.terminal_set_us
            );
        }
        let runs: Vec<String> = self
            .ratio_repeats
            .iter()
            .map(|r| format!("{r:.1}"))
            .collect();
        let _ = writeln!(
            s,
            "ratio optimal/suboptimal ({}): {:.1} (median of {} runs: {})",
            self.ratio_case,
            self.ratio_optimal_over_suboptimal,
            self.ratio_repeats.len(),
            runs.join(", ")
        );
        let replayed: Vec<String> = self
            .ratio_replayed_repeats
            .iter()
            .map(|r| format!("{r:.1}"))
            .collect();
        let _ = writeln!(
            s,
            "ratio, each controller replayed alone over the same states ({}): {:.1} (median of {} runs: {})",
            self.ratio_case,
            self.ratio_replayed_optimal_over_suboptimal,
            self.ratio_replayed_repeats.len(),
            replayed.join(", ")
        );
        for r in self.ratios.iter().filter(|r| !r.replay_identical) {
            let _ = writeln!(
                s,
                "warning: the replay of {} N={} did not repeat the run's decisions",
                r.robot, r.horizon
            );
        }
        for t in &self.tracking {
            let _ = writeln!(
                s,
                "tracking {:<8} N={}: warm start {:.1} us (regulator {:.1} us, x{:.2}), recompute {:.1} us (regulator {:.1} us), modes l/w/rc/rs/f {:?}",
                t.robot,
                t.horizon,
                t.tracking_warm_start_median_us,
                t.regulator_warm_start_median_us,
                t.warm_start_ratio,
                t.tracking_recompute_median_us,
                t.regulator_recompute_median_us,
                t.modes
            );
        }
        let _ = writeln!(s, "method: {}", self.method);
        s
    }
}
