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
//! The crate does no I/O: robots are handed in already loaded (`feasible bench` reads
//! them from `robots/`).

pub mod ipc;

use std::time::Instant;

use feasible_model::Robot;
use feasible_mpc::constraint::TerminalSet;
use feasible_mpc::controller::{
    Controller, DualModeCost, OptimalMpc, RecomputeSolver, SuboptimalMpc, SuboptimalOptions,
};
use feasible_mpc::cost::quad_form;
use feasible_mpc::model::PredictionModel;
use feasible_mpc::rng::SplitMix64 as Rng;
pub use feasible_mpc::robot_problem::{
    ProblemError as BenchError, RobotCase, RobotProblem, robot_cases,
};
use feasible_vocab::{StepMode, nearest_rank};
use nalgebra::DMatrix;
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
    /// States of the recompute comparison per (robot, horizon) (see
    /// [`run_recompute_case`]; 0: none).
    pub recompute_states: usize,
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
            recompute_states: 1000,
        }
    }

    /// A short run for tests (`--quick`).
    pub fn quick() -> Self {
        Self {
            steps: 60,
            pulse_every: 30,
            ratio_repeats: 1,
            recompute_states: 12,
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
    /// `suboptimal-recompute`, `optimal-classical`, `optimal-dual-mode`, `recompute-fast`,
    /// `recompute-clarabel` ([`run_recompute_case`]), `tracking-*`.
    pub path: &'static str,
    /// Number of timed steps.
    pub samples: usize,
    /// Median (microseconds).
    pub median_us: f64,
    /// 99th percentile, nearest rank (microseconds).
    pub p99_us: f64,
    /// 99.9th percentile, nearest rank (microseconds): with 1000 samples the second
    /// largest, the tail a kilohertz loop meets once a second.
    pub p999_us: f64,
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
    /// The recompute on the Riccati solver against clarabel, per (robot, horizon).
    pub recompute: Vec<RecomputeRow>,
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
    use feasible_mpc::tracking::{JointBox, RobotTracking, RobotTrackingOptions};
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
            tracking: feasible_mpc::tracking::TrackingOptions {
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

/// `iterations:count` pairs of the non-empty bins (the last bin is "or more").
fn histogram_text(h: &[usize]) -> String {
    let last = h.len().saturating_sub(1);
    let parts: Vec<String> = h
        .iter()
        .enumerate()
        .filter(|(_, c)| **c > 0)
        .map(|(i, c)| {
            if i == last {
                format!("{i}+:{c}")
            } else {
                format!("{i}:{c}")
            }
        })
        .collect();
    if parts.is_empty() {
        "-".into()
    } else {
        parts.join(" ")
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
        p999_us: pick(0.999),
        max_us: times.last().copied().map_or(f64::NAN, us),
        mean_us: mean,
    }
}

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
    /// The run's states `x_0..x_{K-1}`, stage-major (the recompute comparison starts
    /// from them).
    pub states: Vec<f64>,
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
    let mut rng = Rng::new(settings.seed);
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
    Ok(RunResult {
        rows,
        ratio,
        states: xs,
    })
}

/// The recompute of one (robot, horizon) on the Riccati solver against clarabel.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RecomputeRow {
    /// Robot name.
    pub robot: String,
    /// Horizon `N`.
    pub horizon: usize,
    /// States offered (each a kick away from a state of the disturbed run).
    pub states: usize,
    /// Steps both controllers settled with a solve (the timed samples of the two rows).
    pub samples: usize,
    /// Median step of the Riccati controller over clarabel's median (the speed-up).
    pub speedup_median: f64,
    /// Riccati steps that asked clarabel (its plan failed the check or it failed).
    pub fallback_solves: usize,
    /// Newton steps of the Riccati steps that did not fall back: `histogram[i]` steps took
    /// `i` (the last bin: that many or more).
    pub iteration_histogram: Vec<usize>,
    /// Steps whose mode differed between the two controllers.
    pub mode_mismatches: usize,
}

/// Largest bin of [`RecomputeRow::iteration_histogram`].
const MAX_ITER_BIN: usize = 30;

/// Time the recompute on the same states with the Riccati solver (`recompute-fast`) and
/// with clarabel alone (`recompute-clarabel`): for state `i` (cycling through `run_states`,
/// the states of the disturbed run) each controller is reset, steps once there (its time-0
/// plan) and is then stepped, timed, at the model's successor under that plan plus a kick
/// `w = s B r` with `w'Pw = pulse_level alpha` (`r` seeded), so that the shifted plan
/// misses the decrease and the step recomputes. Candidates are off so that every such step
/// reaches a solver; both follow the settings' `fast_solve` and `early_stop`. A step is a
/// sample when both controllers ran a solver on it (the successor state comes from the
/// Riccati controller's plan, and both see it).
pub fn run_recompute_case(
    problem: &RobotProblem,
    horizon: usize,
    settings: &BenchSettings,
    run_states: &[f64],
) -> Result<(RecomputeRow, [Row; 2]), BenchError> {
    let name = problem.name.as_str();
    let mpc_err = |source| BenchError::Mpc {
        robot: name.into(),
        horizon,
        source,
    };
    let opts = |solver| SuboptimalOptions {
        mu: settings.mu,
        fast_solve: settings.fast_solve,
        early_stop: settings.fast_solve && settings.early_stop,
        candidates: false,
        solver,
        ..SuboptimalOptions::default()
    };
    let mut fast =
        SuboptimalMpc::new_linear(problem.dual_mode(horizon), opts(RecomputeSolver::Riccati))
            .map_err(mpc_err)?;
    let mut reference =
        SuboptimalMpc::new_linear(problem.dual_mode(horizon), opts(RecomputeSolver::Clarabel))
            .map_err(mpc_err)?;
    let (n, m) = (problem.model.nx(), problem.model.nu());
    let (a, b) = (problem.model.a(), problem.model.b());
    let (p_mat, alpha) = match problem.terminal.set() {
        Some(TerminalSet::Ellipsoid { p, alpha }) => (Some(p), *alpha),
        _ => (None, 1.0),
    };
    let mut rng = Rng::new(settings.seed ^ 0x5eed);
    let (mut t_fast, mut t_ref) = (Vec::new(), Vec::new());
    let mut hist = vec![0usize; MAX_ITER_BIN + 1];
    let (mut fallbacks, mut mismatches) = (0, 0);
    let mut next = vec![0.0; n];
    let mut w = vec![0.0; n];
    let count = run_states.len() / n.max(1);
    for i in 0..settings.recompute_states {
        if count == 0 {
            break;
        }
        let x = &run_states[(i % count) * n..(i % count + 1) * n];
        fast.reset();
        reference.reset();
        let u0 = fast.step(x).map_err(mpc_err)?.control.clone();
        reference.step(x).map_err(mpc_err)?;
        for (j, wj) in w.iter_mut().enumerate() {
            *wj = 0.0;
            for l in 0..m {
                *wj += b[(j, l)] * rng.sym();
            }
        }
        if let Some(p) = p_mat {
            let level = quad_form(p, &w);
            if level > 0.0 {
                let s = (settings.pulse_level * alpha / level).sqrt();
                w.iter_mut().for_each(|v| *v *= s);
            }
        }
        for (j, xn) in next.iter_mut().enumerate() {
            *xn = (0..n).map(|l| a[(j, l)] * x[l]).sum::<f64>()
                + (0..m).map(|l| b[(j, l)] * u0[l]).sum::<f64>()
                + w[j];
        }
        let (rf, tf) = time(|| {
            fast.step(&next)
                .map(|r| (r.mode, r.solver_iterations, r.fallback_solve))
        });
        let (mode_f, iters_f, fell_back) = rf.map_err(mpc_err)?;
        let (rr, tr) = time(|| reference.step(&next).map(|r| (r.mode, r.solver_iterations)));
        let (mode_r, iters_r) = rr.map_err(mpc_err)?;
        if iters_f == 0 || iters_r == 0 {
            continue;
        }
        t_fast.push(tf);
        t_ref.push(tr);
        mismatches += usize::from(mode_f != mode_r);
        if fell_back {
            fallbacks += 1;
        } else {
            hist[(iters_f as usize).min(MAX_ITER_BIN)] += 1;
        }
    }
    let rows = [
        stats(name, horizon, "recompute-fast", &mut t_fast),
        stats(name, horizon, "recompute-clarabel", &mut t_ref),
    ];
    let row = RecomputeRow {
        robot: name.into(),
        horizon,
        states: settings.recompute_states,
        samples: rows[0].samples,
        speedup_median: rows[1].median_us / rows[0].median_us,
        fallback_solves: fallbacks,
        iteration_histogram: hist,
        mode_mismatches: mismatches,
    };
    Ok((row, rows))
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
    let mut recompute = Vec::new();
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
            if settings.recompute_states > 0 {
                let (rec, rec_rows) = run_recompute_case(&problem, h, settings, &r.states)?;
                rows.extend(rec_rows);
                recompute.push(rec);
            }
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
        recompute,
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
            "{:<8} {:>3}  {:<22} {:>7} {:>11} {:>11} {:>11} {:>11}",
            "robot", "N", "path", "samples", "median_us", "p99_us", "p999_us", "max_us"
        );
        for r in &self.rows {
            let _ = writeln!(
                s,
                "{:<8} {:>3}  {:<22} {:>7} {:>11.2} {:>11.2} {:>11.2} {:>11.2}",
                r.robot, r.horizon, r.path, r.samples, r.median_us, r.p99_us, r.p999_us, r.max_us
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
        let ratios = [
            (
                "ratio optimal/suboptimal",
                self.ratio_optimal_over_suboptimal,
                &self.ratio_repeats,
            ),
            (
                "ratio, each controller replayed alone over the same states",
                self.ratio_replayed_optimal_over_suboptimal,
                &self.ratio_replayed_repeats,
            ),
        ];
        for (what, median, repeats) in ratios {
            let runs: Vec<String> = repeats.iter().map(|r| format!("{r:.1}")).collect();
            let _ = writeln!(
                s,
                "{what} ({}): {median:.1} (median of {} runs: {})",
                self.ratio_case,
                repeats.len(),
                runs.join(", ")
            );
        }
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
        for r in &self.recompute {
            let _ = writeln!(
                s,
                "recompute {:<8} N={}: Riccati x{:.1} faster than clarabel (median, {} of {} states recomputed by both), {} clarabel fallbacks, {} mode mismatches, Newton steps {}",
                r.robot,
                r.horizon,
                r.speedup_median,
                r.samples,
                r.states,
                r.fallback_solves,
                r.mode_mismatches,
                histogram_text(&r.iteration_histogram)
            );
        }
        let _ = writeln!(s, "method: {}", self.method);
        s
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    //! The quick run (`feasible bench --quick`) on planar2 at N = 10: the JSON has the
    //! documented keys (and the replayed ratio) and every figure is finite and positive.
    //! Speed is never asserted.
    use super::*;

    #[test]
    fn quick_bench_on_planar2_has_the_documented_json() {
        let case = robot_cases()
            .into_iter()
            .find(|c| c.name == "planar2")
            .unwrap();
        let path = format!("{}/../../robots/{}", env!("CARGO_MANIFEST_DIR"), case.urdf);
        let robot = Robot::from_urdf_file(path).unwrap();
        let report = run(&[(case, robot)], &[10], &BenchSettings::quick()).unwrap();
        let json = serde_json::to_value(&report).unwrap();
        let rows = json["rows"].as_array().unwrap();
        let paths: Vec<&str> = rows.iter().map(|r| r["path"].as_str().unwrap()).collect();
        assert_eq!(
            paths,
            [
                "suboptimal-warm-start",
                "suboptimal-local",
                "suboptimal-candidate",
                "suboptimal-recompute",
                "optimal-classical",
                "optimal-dual-mode",
                "recompute-fast",
                "recompute-clarabel",
                "tracking-local",
                "tracking-warm-start",
                "tracking-recompute"
            ]
        );
        let mut timed = 0;
        for r in rows {
            assert_eq!(r["robot"], "planar2");
            assert_eq!(r["horizon"], 10);
            let samples = r["samples"].as_u64().unwrap();
            timed += samples;
            if samples == 0 {
                // A path that did not occur has no figures (NaN, serialised as null).
                for key in ["median_us", "p99_us", "p999_us", "max_us"] {
                    assert!(r[key].is_null(), "{key} in {r}");
                }
                continue;
            }
            for key in ["median_us", "p99_us", "p999_us", "max_us"] {
                let v = r[key].as_f64().unwrap();
                assert!(v.is_finite() && v > 0.0, "{key} = {v} in {r}");
            }
            // Order statistics: median <= p99 <= p99.9 <= max.
            let (med, p99, p999, max) = (
                r["median_us"].as_f64().unwrap(),
                r["p99_us"].as_f64().unwrap(),
                r["p999_us"].as_f64().unwrap(),
                r["max_us"].as_f64().unwrap(),
            );
            assert!(med <= p99 && p99 <= p999 && p999 <= max, "{r}");
        }
        // The classical baseline solves at every step; the suboptimal rows (all but failed
        // steps) plus both baselines are at least that.
        assert!(rows[4]["samples"].as_u64().unwrap() == BenchSettings::quick().steps as u64);
        assert!(timed >= BenchSettings::quick().steps as u64);
        let ratio = json["ratio_optimal_over_suboptimal"].as_f64().unwrap();
        assert!(ratio.is_finite() && ratio > 0.0, "ratio {ratio}");
        assert_eq!(json["ratio_case"], "planar2 N=10");
        // The replay (each controller alone over the run's states) is finite and positive, and
        // the suboptimal controller, being deterministic, took the same decisions again.
        let replayed = json["ratio_replayed_optimal_over_suboptimal"]
            .as_f64()
            .unwrap();
        assert!(
            replayed.is_finite() && replayed > 0.0,
            "replayed {replayed}"
        );
        assert_eq!(json["ratios"][0]["replay_identical"], true);
        let t = json["terminal_sets"][0]["terminal_set_us"]
            .as_f64()
            .unwrap();
        assert!(t.is_finite() && t > 0.0);
        // Every step of the run is accounted for by one of the five modes.
        let modes: u64 = json["ratios"][0]["modes"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap())
            .sum();
        assert_eq!(modes, BenchSettings::quick().steps as u64);
        // The tracking controller's run: every step in one of the five modes, none failed, and
        // its warm-start figure beside the regulator's.
        let tr = &json["tracking"][0];
        assert_eq!(tr["robot"], "planar2");
        let tmodes: Vec<u64> = tr["modes"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap())
            .collect();
        assert_eq!(
            tmodes.iter().sum::<u64>(),
            BenchSettings::quick().steps as u64
        );
        assert_eq!(tmodes[4], 0, "failed tracking steps: {tr}");
        // The recompute comparison: every state offered, the two rows time the same steps, and
        // each Riccati step either fell back to clarabel or has its Newton steps counted.
        let rc = &json["recompute"][0];
        let states = BenchSettings::quick().recompute_states as u64;
        assert_eq!(rc["states"].as_u64(), Some(states));
        let samples = rc["samples"].as_u64().unwrap();
        assert!(samples <= states);
        assert_eq!(rows[6]["samples"].as_u64(), Some(samples));
        assert_eq!(rows[7]["samples"].as_u64(), Some(samples));
        let binned: u64 = rc["iteration_histogram"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap())
            .sum();
        assert_eq!(binned + rc["fallback_solves"].as_u64().unwrap(), samples);
    }
}
