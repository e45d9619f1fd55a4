//! What a run must show (`[expect]`), the run's summary, and checking one against the other.
//!
//! Definitions used throughout (the summary builder computes them the same way):
//! * step `k` happens at `t = k dt`; step 0 is the initial plan, which has no
//!   predecessor, so it is never a failure nor a certificate violation;
//! * a *failure* is a step `k >= 1` in mode `restarted` (no plan met the decrease,
//!   the paper's "the algorithm fails") or `failed` (no feasible plan at all);
//! * a failure is *recovered* at the first later step whose certificate holds
//!   again (mode `local`, `warm-start` or `recomputed`); the recovery time is
//!   the time from the first failure of an episode to that step;
//! * `max_state_violation` is over the states the loop produced, `x_1 .. x_K`
//!   (the initial state is the scenario's, not the controller's); inputs are
//!   checked at every step;
//! * the steps *after entry* are the steps `k` after the first step whose state is in `W`
//!   (the final state `x_K` counts as one more step for leaving `W`); a *certificate loss
//!   after entry* is a failure among them, and the *certificate-loss fraction after entry*
//!   is their number over the number of steps after entry (0 when there are none);
//! * waypoint `i` of a robot's reference is *active* on `[at_s_i, at_s_{i+1})` (the last
//!   one to the end of the run); it is *reached* at the first step time in that interval at
//!   which `max_j |q_j - q_wp_j| <= tolerance` and `max_j |qd_j| <= tolerance`, and its
//!   *final error* is `max_j |q_j - q_wp_j|` at the last step of the interval (`NaN` when no
//!   step fell in it). Steps before the first `at_s` track the first waypoint but do not
//!   reach it. Times compare with a relative slack of 1e-9 (step times are sums of `dt`);
//! * the *tracking error* is `q - target` with the target the runner says was active at
//!   the step (a waypoint, a trajectory sample, or a target sent online); its RMS is over
//!   every step and joint pushed;
//! * the *model error* is the runner's one-step prediction error
//!   `|x_{k+1} - f_model(x_k, u_k)|`, one sample per step; a NaN sample is counted (the
//!   maximum is then NaN).

use std::path::PathBuf;

use feasible_vocab::{StepMode, nearest_rank};
use serde::{Deserialize, Serialize};

use crate::spec::{ReferenceSpec, Scenario, has_started};
use crate::values::CountRange;

/// Number of steps in each mode (summary key `counts`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ModeCounts {
    /// Steps in mode `local`.
    pub local: u64,
    /// Steps in mode `warm-start`.
    #[serde(rename = "warm-start")]
    pub warm_start: u64,
    /// Steps in mode `recomputed`.
    pub recomputed: u64,
    /// Steps in mode `restarted`.
    pub restarted: u64,
    /// Steps in mode `failed`.
    pub failed: u64,
    /// Steps in mode `missing` (real time: no control came).
    #[serde(default)]
    pub missing: u64,
}

impl ModeCounts {
    /// The count of one mode.
    pub fn get(&self, mode: StepMode) -> u64 {
        match mode {
            StepMode::Local => self.local,
            StepMode::WarmStart => self.warm_start,
            StepMode::Recomputed => self.recomputed,
            StepMode::Restarted => self.restarted,
            StepMode::Failed => self.failed,
            StepMode::Missing => self.missing,
        }
    }

    fn bump(&mut self, mode: StepMode) {
        let slot = match mode {
            StepMode::Local => &mut self.local,
            StepMode::WarmStart => &mut self.warm_start,
            StepMode::Recomputed => &mut self.recomputed,
            StepMode::Restarted => &mut self.restarted,
            StepMode::Failed => &mut self.failed,
            StepMode::Missing => &mut self.missing,
        };
        *slot += 1;
    }
}

/// Optional per-mode limits (`min_counts` / `max_counts`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct ModeLimits {
    /// Limit on `local`.
    pub local: Option<u64>,
    /// Limit on `warm-start`.
    pub warm_start: Option<u64>,
    /// Limit on `recomputed`.
    pub recomputed: Option<u64>,
    /// Limit on `restarted`.
    pub restarted: Option<u64>,
    /// Limit on `failed`.
    pub failed: Option<u64>,
}

impl ModeLimits {
    /// The limit on one mode.
    pub fn get(&self, mode: StepMode) -> Option<u64> {
        match mode {
            StepMode::Local => self.local,
            StepMode::WarmStart => self.warm_start,
            StepMode::Recomputed => self.recomputed,
            StepMode::Restarted => self.restarted,
            StepMode::Failed => self.failed,
            // No `[expect]` limit names it (yet).
            StepMode::Missing => None,
        }
    }
}

/// The `[expect]` block: every field given must hold for the run to pass.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Expectations {
    /// The state is in `W` at some step `t <= this`.
    pub enters_terminal_set_within_s: Option<f64>,
    /// `max_state_violation <= this`.
    pub max_state_violation: Option<f64>,
    /// `max_input_violation <= this`.
    pub max_input_violation: Option<f64>,
    /// `final_state_norm < this`.
    pub final_state_norm_below: Option<f64>,
    /// The number of failures lies in this range.
    pub failures: Option<CountRange>,
    /// A failure happens at each of these times.
    pub fails_at_s: Vec<f64>,
    /// Every failure episode recovers within this many seconds.
    pub recovers_within_s: Option<f64>,
    /// At least this many steps in each mode.
    pub min_counts: ModeLimits,
    /// At most this many steps in each mode.
    pub max_counts: ModeLimits,
    /// At most this many certificate violations.
    pub certificate_violations: Option<u64>,
    /// `true`: `W` is entered and the state is in `W` at every later step (the invariance
    /// `h_L` gives under a disturbance within the margin). `false`: `W` is entered and left
    /// again at some later step.
    pub stays_in_terminal_set_after_entry: Option<bool>,
    /// `W` is entered, and at most this share of the steps after entry lose the certificate.
    pub max_certificate_loss_fraction_after_entry: Option<f64>,
    /// Every waypoint is reached at most this many seconds after its `at_s`.
    pub waypoints_reached_within_s: Option<f64>,
}

/// Nearest-rank percentiles of a sample: the controller's solve time (microseconds) and
/// the one-step model error (the state's units).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct SolveTimes {
    /// Median.
    #[serde(with = "crate::nonfinite")]
    pub p50: f64,
    /// 99th percentile (nearest rank).
    #[serde(with = "crate::nonfinite")]
    pub p99: f64,
    /// Maximum.
    #[serde(with = "crate::nonfinite")]
    pub max: f64,
}

/// What became of one waypoint of the reference (summary key `waypoints`; see the module
/// docs for the definitions).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct WaypointOutcome {
    /// The waypoint's joint positions.
    #[serde(with = "crate::nonfinite::vec")]
    pub q: Vec<f64>,
    /// When it became the target, seconds.
    #[serde(with = "crate::nonfinite")]
    pub at_s: f64,
    /// The first step time it was reached (`null` if never).
    #[serde(with = "crate::nonfinite::option")]
    pub reached_at_s: Option<f64>,
    /// `max_j |q_j - q_wp_j|` at the last step it was active (`"NaN"` if it never was).
    #[serde(with = "crate::nonfinite")]
    pub final_error: f64,
}

/// Result of checking a run against its expectations (summary key `expectations`).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ExpectOutcome {
    /// Every expectation held.
    pub passed: bool,
    /// One sentence per expectation that did not hold.
    pub failed: Vec<String>,
}

/// The summary of one closed-loop run (written as `summary.json`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// Scenario name.
    pub scenario: String,
    /// Control steps taken.
    pub steps: u64,
    /// Control steps the run was to take (`duration_s / dt` of the scenario). A summary
    /// with fewer `steps` does not cover the run, and its verdict cannot be a pass.
    #[serde(default)]
    pub steps_expected: u64,
    /// Steps the recorder never received (lost in the shared-memory rings in real time,
    /// or cut off by an abort); they are missing from the recording and the summary.
    #[serde(default)]
    pub recording_lost_steps: u64,
    /// Simulated time covered, seconds.
    #[serde(with = "crate::nonfinite")]
    pub duration_s: f64,
    /// First time the state was in `W` (`null` if never).
    #[serde(with = "crate::nonfinite::option")]
    pub entered_terminal_set_at_s: Option<f64>,
    /// Euclidean norm of the final state (controller coordinates; `"inf"` or `"NaN"`
    /// when the run diverged or the final state never came, see [`crate::nonfinite`]).
    #[serde(with = "crate::nonfinite")]
    pub final_state_norm: f64,
    /// Largest state-constraint violation over `x_1 .. x_K`.
    #[serde(with = "crate::nonfinite")]
    pub max_state_violation: f64,
    /// Largest input-constraint violation of the applied inputs.
    #[serde(with = "crate::nonfinite")]
    pub max_input_violation: f64,
    /// Steps per mode.
    pub counts: ModeCounts,
    /// Steps `k >= 1` outside `restarted`/`failed` whose decrease was below `mu L`.
    pub certificate_violations: u64,
    /// Controller solve time percentiles.
    pub solve_time_us: SolveTimes,
    /// Times of the failure steps (see the module docs).
    #[serde(with = "crate::nonfinite::vec")]
    pub failure_times_s: Vec<f64>,
    /// Longest failure-to-recovery time (`null` if no failure recovered).
    #[serde(with = "crate::nonfinite::option")]
    pub longest_recovery_s: Option<f64>,
    /// A failure episode was still open at the end of the run.
    pub unrecovered_failure: bool,
    /// The expectations' verdict (`null` until evaluated).
    pub expectations: Option<ExpectOutcome>,
    /// The recording's path (`null` if none was written).
    pub recording: Option<PathBuf>,
    /// The plant (`rapier`, `analytic`, `linear`, or the paper model's name).
    pub plant: String,
    /// The URDF's robot name (`null` for non-robot models).
    pub robot: Option<String>,
    /// Steps after the first entry into `W` (see the module docs; 0 if never entered).
    #[serde(default)]
    pub steps_after_entry: u64,
    /// Steps after entry whose state is outside `W` (`x_K` included).
    #[serde(default)]
    pub steps_outside_terminal_set_after_entry: u64,
    /// Failures (`restarted`/`failed`) among the steps after entry.
    #[serde(default)]
    pub certificate_losses_after_entry: u64,
    /// One outcome per waypoint of a robot's reference (empty for other models and for a
    /// trajectory).
    #[serde(default)]
    pub waypoints: Vec<WaypointOutcome>,
    /// RMS of `q - target` over every step and joint (`null` when none was pushed).
    #[serde(default, with = "crate::nonfinite::option")]
    pub tracking_error_rms: Option<f64>,
    /// Percentiles of the one-step model error (`null` when none was pushed).
    #[serde(default)]
    pub model_error: Option<SolveTimes>,
    /// Steps whose recompute ran out of its time budget (`[controller] budget_us`).
    #[serde(default)]
    pub over_budget: u64,
    /// Steps where the Riccati solver failed or its plan failed the check and clarabel was
    /// asked instead.
    #[serde(default)]
    pub fallback_solves: u64,
}

impl RunSummary {
    /// Number of failures (`restarted` + `failed` steps after step 0).
    pub fn failures(&self) -> u64 {
        self.failure_times_s.len() as u64
    }

    /// Certificate losses after entry over steps after entry (0 with no such step).
    pub fn certificate_loss_fraction_after_entry(&self) -> f64 {
        if self.steps_after_entry == 0 {
            0.0
        } else {
            self.certificate_losses_after_entry as f64 / self.steps_after_entry as f64
        }
    }
}

/// Slack for comparing times that are sums of `dt` steps.
fn time_le(t: f64, bound: f64) -> bool {
    t <= bound + 1e-9 * bound.abs().max(1.0)
}

impl Expectations {
    /// Whether no expectation is declared.
    pub fn is_empty(&self) -> bool {
        *self == Expectations::default()
    }

    /// Check a run against these expectations.
    pub fn evaluate(&self, run: &RunSummary) -> ExpectOutcome {
        let mut failed = Vec::new();
        // A verdict is computed from complete data only: whatever the declared
        // expectations, a summary that misses steps cannot pass.
        if run.steps < run.steps_expected || run.recording_lost_steps > 0 {
            failed.push(format!(
                "complete data: the summary covers {} of {} steps ({} lost by the recorder)",
                run.steps, run.steps_expected, run.recording_lost_steps
            ));
        }
        if let Some(bound) = self.enters_terminal_set_within_s {
            match run.entered_terminal_set_at_s {
                Some(t) if time_le(t, bound) => {}
                Some(t) => failed.push(format!(
                    "enters_terminal_set_within_s: expected entry by {bound} s, entered at {t} s"
                )),
                None => failed.push(format!(
                    "enters_terminal_set_within_s: expected entry by {bound} s, never entered"
                )),
            }
        }
        if let Some(bound) = self.max_state_violation
            && !(run.max_state_violation <= bound)
        {
            failed.push(format!(
                "max_state_violation: expected <= {bound}, got {}",
                run.max_state_violation
            ));
        }
        if let Some(bound) = self.max_input_violation
            && !(run.max_input_violation <= bound)
        {
            failed.push(format!(
                "max_input_violation: expected <= {bound}, got {}",
                run.max_input_violation
            ));
        }
        if let Some(bound) = self.final_state_norm_below
            && !(run.final_state_norm < bound)
        {
            failed.push(format!(
                "final_state_norm_below: expected < {bound}, got {}",
                run.final_state_norm
            ));
        }
        if let Some(range) = self.failures
            && !range.contains(run.failures())
        {
            failed.push(format!(
                "failures: expected {range}, got {} (at t = {:?} s)",
                run.failures(),
                run.failure_times_s
            ));
        }
        for &t in &self.fails_at_s {
            if !run.failure_times_s.iter().any(|&f| (f - t).abs() <= 1e-6) {
                failed.push(format!(
                    "fails_at_s: expected a failure at t = {t} s, failures were at {:?} s",
                    run.failure_times_s
                ));
            }
        }
        if let Some(bound) = self.recovers_within_s {
            if run.unrecovered_failure {
                failed.push(format!(
                    "recovers_within_s: expected recovery within {bound} s, a failure never recovered"
                ));
            } else if let Some(r) = run.longest_recovery_s
                && !time_le(r, bound)
            {
                failed.push(format!(
                    "recovers_within_s: expected recovery within {bound} s, took {r} s"
                ));
            }
        }
        for mode in StepMode::ALL {
            let got = run.counts.get(mode);
            if let Some(min) = self.min_counts.get(mode)
                && got < min
            {
                failed.push(format!(
                    "min_counts.{}: expected at least {min}, got {got}",
                    mode.as_str()
                ));
            }
            if let Some(max) = self.max_counts.get(mode)
                && got > max
            {
                failed.push(format!(
                    "max_counts.{}: expected at most {max}, got {got}",
                    mode.as_str()
                ));
            }
        }
        if let Some(max) = self.certificate_violations
            && run.certificate_violations > max
        {
            failed.push(format!(
                "certificate_violations: expected at most {max}, got {}",
                run.certificate_violations
            ));
        }
        self.evaluate_after_entry(run, &mut failed);
        self.evaluate_waypoints(run, &mut failed);
        ExpectOutcome {
            passed: failed.is_empty(),
            failed,
        }
    }
}

impl Expectations {
    /// `waypoints_reached_within_s`: each waypoint reached within the bound of its `at_s`.
    fn evaluate_waypoints(&self, run: &RunSummary, failed: &mut Vec<String>) {
        let Some(within) = self.waypoints_reached_within_s else {
            return;
        };
        if run.waypoints.is_empty() {
            failed.push(
                "waypoints_reached_within_s: the summary has no waypoint outcomes".to_owned(),
            );
        }
        for (i, w) in run.waypoints.iter().enumerate() {
            match w.reached_at_s {
                Some(r) if time_le(r - w.at_s, within) => {}
                Some(r) => failed.push(format!(
                    "waypoints_reached_within_s: waypoint {i} (at_s = {} s) expected reached \
                     within {within} s, reached at {r} s ({} s after)",
                    w.at_s,
                    r - w.at_s
                )),
                None => failed.push(format!(
                    "waypoints_reached_within_s: waypoint {i} (at_s = {} s) expected reached \
                     within {within} s, never reached (final error {})",
                    w.at_s, w.final_error
                )),
            }
        }
    }

    /// The claims about the steps after the first entry into `W`.
    fn evaluate_after_entry(&self, run: &RunSummary, failed: &mut Vec<String>) {
        let entered = run.entered_terminal_set_at_s.is_some();
        if let Some(stays) = self.stays_in_terminal_set_after_entry {
            let outside = run.steps_outside_terminal_set_after_entry;
            match (entered, stays, outside) {
                (false, _, _) => {
                    failed.push("stays_in_terminal_set_after_entry: W was never entered".to_owned())
                }
                (true, true, n) if n > 0 => failed.push(format!(
                    "stays_in_terminal_set_after_entry: expected to stay in W, \
                     {n} of {} steps after entry were outside",
                    run.steps_after_entry
                )),
                (true, false, 0) => failed.push(
                    "stays_in_terminal_set_after_entry = false: expected to leave W after \
                     entry, never left"
                        .to_owned(),
                ),
                _ => {}
            }
        }
        if let Some(max) = self.max_certificate_loss_fraction_after_entry {
            let got = run.certificate_loss_fraction_after_entry();
            if !entered {
                failed.push(
                    "max_certificate_loss_fraction_after_entry: W was never entered".to_owned(),
                );
            } else if got > max {
                failed.push(format!(
                    "max_certificate_loss_fraction_after_entry: expected <= {max}, got {got} \
                     ({} of {} steps after entry)",
                    run.certificate_losses_after_entry, run.steps_after_entry
                ));
            }
        }
    }
}

/// What the runner knows about one control step, for [`SummaryBuilder::push`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepSample {
    /// Simulated time of the step, seconds (`k dt`).
    pub t_s: f64,
    /// What the controller did.
    pub mode: StepMode,
    /// The state `x_k` is in the terminal set `W` (for `W = {0}`: within the runner's tolerance).
    pub in_terminal_set: bool,
    /// `BoxBounds::state_violation(x_k)`.
    pub state_violation: f64,
    /// `BoxBounds::input_violation(u_k)` of the applied input.
    pub input_violation: f64,
    /// The decrease `phi_k <= phi_{k-1} - mu L_{k-1}` held (or was not required).
    pub certificate_ok: bool,
    /// Controller time for the step, microseconds.
    pub solve_time_us: f64,
    /// The step's recompute ran out of its time budget (`[controller] budget_us`).
    pub over_budget: bool,
    /// The fast (Riccati) solver failed or its plan failed the check, and clarabel ran.
    pub fallback_solve: bool,
}

/// The state after the last step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FinalState {
    /// Time of `x_K`, seconds.
    pub t_s: f64,
    /// Euclidean norm of `x_K`.
    pub norm: f64,
    /// `BoxBounds::state_violation(x_K)`.
    pub state_violation: f64,
    /// `x_K` is in `W`.
    pub in_terminal_set: bool,
}

/// Accumulates step samples into a [`RunSummary`] with the definitions of this module.
#[derive(Debug, Clone)]
pub struct SummaryBuilder {
    summary: RunSummary,
    solve_times: Vec<f64>,
    open_failure_at: Option<f64>,
    /// The waypoints' `tolerance`.
    tolerance: f64,
    /// Sum of squared tracking errors and their number.
    tracking_sq: f64,
    tracking_n: u64,
    model_errors: Vec<f64>,
}

impl SummaryBuilder {
    /// A builder for a run of `scenario` (reserves one slot per step), with the waypoints
    /// of its reference.
    pub fn new(scenario: &Scenario) -> Self {
        let robot = match &scenario.model {
            crate::spec::ModelSpec::Urdf(u) => Some(u.robot.name().to_owned()),
            _ => None,
        };
        let b = Self::with_names(
            &scenario.name,
            scenario.plant.kind.as_str(),
            robot,
            scenario.steps,
        );
        match &scenario.reference {
            Some(r) => b.with_reference(r),
            None => b,
        }
    }

    /// Track the waypoints of `reference` (a trajectory has none: nothing changes but the
    /// tolerance).
    pub fn with_reference(mut self, reference: &ReferenceSpec) -> Self {
        self.tolerance = reference.tolerance;
        self.summary.waypoints = reference
            .waypoints
            .iter()
            .map(|w| WaypointOutcome {
                q: w.q.clone(),
                at_s: w.at_s,
                reached_at_s: None,
                final_error: f64::NAN,
            })
            .collect();
        self
    }

    /// A builder from plain names (`robot` is `None` for non-robot models).
    pub fn with_names(scenario: &str, plant: &str, robot: Option<String>, steps: usize) -> Self {
        Self {
            summary: RunSummary {
                scenario: scenario.to_owned(),
                plant: plant.to_owned(),
                robot,
                steps_expected: steps as u64,
                ..RunSummary::default()
            },
            solve_times: Vec::with_capacity(steps),
            open_failure_at: None,
            tolerance: crate::spec::DEFAULT_REFERENCE_TOLERANCE,
            tracking_sq: 0.0,
            tracking_n: 0,
            model_errors: Vec::with_capacity(steps),
        }
    }

    /// Record the measured joint positions `q` and velocities `qd` at step time `t_s` and
    /// the target that was active (steps in order, any number per run; lengths should be
    /// the robot's joints, extra entries of the longer slice are ignored). No allocation.
    pub fn push_tracking(&mut self, t_s: f64, q: &[f64], qd: &[f64], target: &[f64]) {
        for (x, r) in q.iter().zip(target) {
            let e = x - r;
            self.tracking_sq += e * e;
            self.tracking_n += 1;
        }
        let waypoints = &mut self.summary.waypoints;
        let Some(i) = waypoints
            .partition_point(|w| has_started(w.at_s, t_s))
            .checked_sub(1)
        else {
            return;
        };
        let Some(w) = waypoints.get_mut(i) else {
            return;
        };
        let error = max_abs(q.iter().zip(&w.q).map(|(x, r)| x - r));
        let speed = max_abs(qd.iter().copied());
        w.final_error = error;
        if w.reached_at_s.is_none() && error <= self.tolerance && speed <= self.tolerance {
            w.reached_at_s = Some(t_s);
        }
    }

    /// Record one one-step model error sample (NaN included: it makes the maximum NaN).
    pub fn push_model_error(&mut self, e: f64) {
        self.model_errors.push(e);
    }

    /// Record one control step (steps must be pushed in order, step 0 first).
    pub fn push(&mut self, s: &StepSample) {
        let s_ = &mut self.summary;
        let first = s_.steps == 0;
        s_.steps += 1;
        s_.counts.bump(s.mode);
        s_.over_budget += u64::from(s.over_budget);
        s_.fallback_solves += u64::from(s.fallback_solve);
        if s_.entered_terminal_set_at_s.is_some() {
            s_.steps_after_entry += 1;
            if !s.in_terminal_set {
                s_.steps_outside_terminal_set_after_entry += 1;
            }
            if s.mode.is_failure() {
                s_.certificate_losses_after_entry += 1;
            }
        } else if s.in_terminal_set {
            s_.entered_terminal_set_at_s = Some(s.t_s);
        }
        if !first {
            s_.max_state_violation = s_.max_state_violation.max(s.state_violation);
        }
        s_.max_input_violation = s_.max_input_violation.max(s.input_violation);
        self.solve_times.push(s.solve_time_us);
        if first {
            return;
        }
        if s.mode.is_failure() {
            s_.failure_times_s.push(s.t_s);
            if self.open_failure_at.is_none() {
                self.open_failure_at = Some(s.t_s);
            }
        } else {
            if !s.certificate_ok {
                s_.certificate_violations += 1;
            }
            if let Some(start) = self.open_failure_at.take() {
                let r = s.t_s - start;
                s_.longest_recovery_s = Some(s_.longest_recovery_s.map_or(r, |l| l.max(r)));
            }
        }
    }

    /// Close the run with the final state and the recording's path.
    pub fn finish(mut self, last: &FinalState, recording: Option<PathBuf>) -> RunSummary {
        let s = &mut self.summary;
        s.duration_s = last.t_s;
        s.final_state_norm = last.norm;
        if s.steps > 0 {
            s.max_state_violation = s.max_state_violation.max(last.state_violation);
        }
        if s.entered_terminal_set_at_s.is_some() {
            if !last.in_terminal_set {
                s.steps_outside_terminal_set_after_entry += 1;
            }
        } else if last.in_terminal_set {
            s.entered_terminal_set_at_s = Some(last.t_s);
        }
        s.unrecovered_failure = self.open_failure_at.is_some();
        s.recording = recording;
        self.solve_times.sort_by(f64::total_cmp);
        s.solve_time_us = percentiles(&self.solve_times);
        s.tracking_error_rms =
            (self.tracking_n > 0).then(|| (self.tracking_sq / self.tracking_n as f64).sqrt());
        if !self.model_errors.is_empty() {
            self.model_errors.sort_by(f64::total_cmp);
            let mut p = percentiles(&self.model_errors);
            // total_cmp puts a NaN with the sign bit set first: whatever its sign, a NaN
            // sample is the maximum.
            if self.model_errors.iter().any(|e| e.is_nan()) {
                p.max = f64::NAN;
            }
            s.model_error = Some(p);
        }
        self.summary
    }
}

/// The largest magnitude, 0 for none; NaN as soon as one value is NaN.
fn max_abs(values: impl Iterator<Item = f64>) -> f64 {
    values.fold(0.0, |m: f64, v| {
        if m.is_nan() || v.is_nan() {
            f64::NAN
        } else {
            m.max(v.abs())
        }
    })
}

/// Nearest-rank percentiles of sorted samples; zeros when empty (what summaries of runs
/// without a timed solve have always reported).
fn percentiles(sorted: &[f64]) -> SolveTimes {
    SolveTimes {
        p50: nearest_rank(sorted, 0.5).unwrap_or(0.0),
        p99: nearest_rank(sorted, 0.99).unwrap_or(0.0),
        max: sorted.last().copied().unwrap_or(0.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(k: u32, mode: StepMode, in_w: bool) -> StepSample {
        StepSample {
            t_s: f64::from(k),
            mode,
            in_terminal_set: in_w,
            state_violation: 0.0,
            input_violation: 0.0,
            certificate_ok: true,
            solve_time_us: f64::from(k + 1),
            over_budget: false,
            fallback_solve: false,
        }
    }

    /// The paper's Example 2 with the mismatched plant, as its text narrates it:
    /// initial plan at 0, recomputation at 1, W entered at 3, failure at 10,
    /// certificate regained at 11, W re-entered at 13.
    fn example2_mismatch_run() -> RunSummary {
        let mut b = SummaryBuilder::with_names("example2-mismatch", "example2-mismatch", None, 20);
        for k in 0..20u32 {
            let mode = match k {
                0 => StepMode::Restarted,
                1 => StepMode::Recomputed,
                2 | 11 | 12 => StepMode::WarmStart,
                10 => StepMode::Restarted,
                _ => StepMode::Local,
            };
            let in_w = !(k < 3 || (10..13).contains(&k));
            b.push(&sample(k, mode, in_w));
        }
        b.finish(
            &FinalState {
                t_s: 20.0,
                norm: 1e-9,
                state_violation: 0.0,
                in_terminal_set: true,
            },
            None,
        )
    }

    #[test]
    fn builder_counts_the_narrated_example2_mismatch_run() {
        let run = example2_mismatch_run();
        // 20 steps: 1 recomputed, 3 warm-start, 2 restarted (k = 0 and 10), 14 local.
        assert_eq!(run.steps, 20);
        assert_eq!(
            run.counts,
            ModeCounts {
                local: 14,
                warm_start: 3,
                recomputed: 1,
                restarted: 2,
                failed: 0,
                missing: 0
            }
        );
        // Step 0 is the initial plan, not a failure; the failure at 10 recovers at 11.
        assert_eq!(run.failure_times_s, vec![10.0]);
        assert_eq!(run.longest_recovery_s, Some(1.0));
        assert!(!run.unrecovered_failure);
        assert_eq!(run.entered_terminal_set_at_s, Some(3.0));
        // Solve times 1..=20 us: nearest-rank p50 = 10, p99 = 20, max = 20.
        assert_eq!(
            run.solve_time_us,
            SolveTimes {
                p50: 10.0,
                p99: 20.0,
                max: 20.0
            }
        );
    }

    #[test]
    fn evaluate_passes_and_fails_with_reasons() {
        let run = example2_mismatch_run();
        let good = Expectations {
            enters_terminal_set_within_s: Some(3.0),
            failures: Some(CountRange {
                min: 1,
                max: Some(1),
            }),
            fails_at_s: vec![10.0],
            recovers_within_s: Some(3.0),
            max_counts: ModeLimits {
                failed: Some(0),
                ..ModeLimits::default()
            },
            certificate_violations: Some(0),
            final_state_norm_below: Some(1e-6),
            ..Expectations::default()
        };
        assert_eq!(
            good.evaluate(&run),
            ExpectOutcome {
                passed: true,
                failed: vec![]
            }
        );
        let bad = Expectations {
            enters_terminal_set_within_s: Some(2.0),
            fails_at_s: vec![9.0],
            min_counts: ModeLimits {
                recomputed: Some(2),
                ..ModeLimits::default()
            },
            ..Expectations::default()
        };
        let out = bad.evaluate(&run);
        assert!(!out.passed);
        assert_eq!(out.failed.len(), 3, "{:?}", out.failed);
        assert!(
            out.failed
                .iter()
                .any(|f| f.starts_with("min_counts.recomputed"))
        );
    }

    #[test]
    fn after_entry_counts_follow_the_narrated_run() {
        let run = example2_mismatch_run();
        // Entry at k = 3; steps after it k = 4..=19 (16); outside W at k = 10, 11, 12; the
        // one certificate loss after entry is k = 10: fraction 1/16 = 0.0625.
        assert_eq!(run.steps_after_entry, 16);
        assert_eq!(run.steps_outside_terminal_set_after_entry, 3);
        assert_eq!(run.certificate_losses_after_entry, 1);
        assert_eq!(run.certificate_loss_fraction_after_entry(), 0.0625);
        let leaves = Expectations {
            stays_in_terminal_set_after_entry: Some(false),
            max_certificate_loss_fraction_after_entry: Some(0.0625),
            ..Expectations::default()
        };
        assert!(leaves.evaluate(&run).passed, "{:?}", leaves.evaluate(&run));
        let stays = Expectations {
            stays_in_terminal_set_after_entry: Some(true),
            max_certificate_loss_fraction_after_entry: Some(0.06),
            ..Expectations::default()
        };
        let out = stays.evaluate(&run);
        assert_eq!(out.failed.len(), 2, "{:?}", out.failed);
        assert!(out.failed[0].contains("3 of 16 steps after entry"));
        assert!(out.failed[1].contains("1 of 16 steps after entry"));
    }

    #[test]
    fn after_entry_claims_fail_when_w_is_never_entered() {
        let mut b = SummaryBuilder::with_names("s", "linear", None, 2);
        b.push(&sample(0, StepMode::Recomputed, false));
        b.push(&sample(1, StepMode::Restarted, false));
        let run = b.finish(
            &FinalState {
                t_s: 2.0,
                norm: 1.0,
                state_violation: 0.0,
                in_terminal_set: false,
            },
            None,
        );
        assert_eq!(run.steps_after_entry, 0);
        let e = Expectations {
            stays_in_terminal_set_after_entry: Some(true),
            max_certificate_loss_fraction_after_entry: Some(1.0),
            ..Expectations::default()
        };
        assert_eq!(e.evaluate(&run).failed.len(), 2);
    }

    #[test]
    fn unrecovered_failure_fails_recovery_expectation() {
        let mut b = SummaryBuilder::with_names("s", "linear", None, 3);
        b.push(&sample(0, StepMode::Recomputed, false));
        b.push(&sample(1, StepMode::Failed, false));
        b.push(&sample(2, StepMode::Failed, false));
        let run = b.finish(
            &FinalState {
                t_s: 3.0,
                norm: 1.0,
                state_violation: 0.5,
                in_terminal_set: false,
            },
            None,
        );
        assert!(run.unrecovered_failure);
        assert_eq!(run.failures(), 2);
        assert_eq!(run.max_state_violation, 0.5);
        let e = Expectations {
            recovers_within_s: Some(10.0),
            ..Expectations::default()
        };
        assert!(!e.evaluate(&run).passed);
    }

    #[test]
    fn summary_json_has_the_issue_keys() {
        let run = example2_mismatch_run();
        let v = serde_json::to_value(&run).unwrap_or_default();
        for key in [
            "scenario",
            "steps",
            "duration_s",
            "entered_terminal_set_at_s",
            "final_state_norm",
            "max_state_violation",
            "max_input_violation",
            "counts",
            "certificate_violations",
            "solve_time_us",
            "expectations",
            "recording",
            "plant",
            "robot",
        ] {
            assert!(v.get(key).is_some(), "missing key {key}");
        }
        for key in ["local", "warm-start", "recomputed", "restarted", "failed"] {
            assert!(v["counts"].get(key).is_some(), "missing counts.{key}");
        }
        for key in ["p50", "p99", "max"] {
            assert!(v["solve_time_us"].get(key).is_some());
        }
        assert!(v["recording"].is_null() && v["robot"].is_null());
    }

    /// Two joints, tolerance 0.25, waypoints (1, 0) at 0 s, (0, 1) at 2 s and (0, 0) at
    /// 10 s (never active: the run ends at 5 s), one step per second. Every value is a
    /// binary fraction, so the sums below are exact.
    fn tracking_run() -> RunSummary {
        let reference = ReferenceSpec {
            declared: true,
            tolerance: 0.25,
            outside_limits: crate::spec::OutsideLimits::Refuse,
            waypoints: vec![
                crate::spec::Waypoint {
                    q: vec![1.0, 0.0],
                    at_s: 0.0,
                },
                crate::spec::Waypoint {
                    q: vec![0.0, 1.0],
                    at_s: 2.0,
                },
                crate::spec::Waypoint {
                    q: vec![0.0, 0.0],
                    at_s: 10.0,
                },
            ],
            trajectory: None,
        };
        let mut b = SummaryBuilder::with_names("t", "rapier", Some("r".into()), 5)
            .with_reference(&reference);
        // (t, q, qd, target)
        type Step = (f64, [f64; 2], [f64; 2], [f64; 2]);
        let steps: [Step; 5] = [
            (0.0, [0.0, 0.0], [0.0, 0.0], [1.0, 0.0]),
            (1.0, [0.875, 0.125], [0.125, 0.0], [1.0, 0.0]),
            (2.0, [0.5, 0.5], [0.5, 0.0], [0.0, 1.0]),
            (3.0, [0.0, 1.0], [0.5, 0.0], [0.0, 1.0]),
            (4.0, [0.0, 1.0], [0.0, 0.0], [0.0, 1.0]),
        ];
        for (k, (t, q, qd, target)) in steps.iter().enumerate() {
            b.push(&sample(k as u32, StepMode::WarmStart, false));
            b.push_tracking(*t, q, qd, target);
        }
        for e in [3.0, 1.0, 2.0, 4.0] {
            b.push_model_error(e);
        }
        b.finish(
            &FinalState {
                t_s: 5.0,
                norm: 0.0,
                state_violation: 0.0,
                in_terminal_set: false,
            },
            None,
        )
    }

    #[test]
    fn waypoint_outcomes_follow_the_definitions() {
        let run = tracking_run();
        assert_eq!(run.waypoints.len(), 3);
        let w = &run.waypoints;
        // Waypoint 0 is active at 0 and 1 s: at 0 s its error is 1; at 1 s the error is
        // max(|0.875 - 1|, |0.125 - 0|) = 0.125 and the speed 0.125, both <= 0.25: reached
        // at 1 s, and 0.125 is its error at the last step of its interval.
        assert_eq!((w[0].reached_at_s, w[0].final_error), (Some(1.0), 0.125));
        // Waypoint 1 from 2 s: error 0.5 at 2 s; at 3 s the error is 0 but the speed 0.5 >
        // 0.25; reached at 4 s, final error 0.
        assert_eq!((w[1].reached_at_s, w[1].final_error), (Some(4.0), 0.0));
        assert_eq!((w[1].q.clone(), w[1].at_s), (vec![0.0, 1.0], 2.0));
        // Waypoint 2 (10 s) never became the target.
        assert_eq!(w[2].reached_at_s, None);
        assert!(w[2].final_error.is_nan());
    }

    #[test]
    fn tracking_rms_and_model_error_percentiles() {
        let run = tracking_run();
        // Squared errors against the pushed targets: step 0: 1 + 0; step 1: 0.015625 +
        // 0.015625; step 2: 0.25 + 0.25; steps 3 and 4: 0. Sum 1.53125 over 10 samples.
        assert_eq!(run.tracking_error_rms, Some((1.53125_f64 / 10.0).sqrt()));
        // Samples {1, 2, 3, 4}: nearest rank p50 = the 2nd = 2, p99 = the 4th = 4.
        assert_eq!(
            run.model_error,
            Some(SolveTimes {
                p50: 2.0,
                p99: 4.0,
                max: 4.0
            })
        );
        // Nothing pushed: no number at all.
        let empty = SummaryBuilder::with_names("e", "linear", None, 1).finish(
            &FinalState {
                t_s: 0.0,
                norm: 0.0,
                state_violation: 0.0,
                in_terminal_set: true,
            },
            None,
        );
        assert_eq!((empty.tracking_error_rms, empty.model_error), (None, None));
        assert!(empty.waypoints.is_empty());
        // A NaN model error is counted: the maximum is NaN, whatever the NaN's sign.
        let mut b = SummaryBuilder::with_names("n", "linear", None, 2);
        b.push_model_error(1.0);
        b.push_model_error(-f64::NAN);
        let run = b.finish(
            &FinalState {
                t_s: 0.0,
                norm: 0.0,
                state_violation: 0.0,
                in_terminal_set: true,
            },
            None,
        );
        assert!(run.model_error.is_some_and(|m| m.max.is_nan()));
    }

    #[test]
    fn waypoints_reached_within_s_names_the_late_and_the_missed() {
        let run = tracking_run();
        // Waypoint 0 was reached 1 s after its at_s, waypoint 1 2 s after, waypoint 2 never.
        let e = Expectations {
            waypoints_reached_within_s: Some(2.0),
            ..Expectations::default()
        };
        let out = e.evaluate(&run);
        assert_eq!(out.failed.len(), 1, "{:?}", out.failed);
        assert!(
            out.failed[0].starts_with(
                "waypoints_reached_within_s: waypoint 2 (at_s = 10 s) expected reached within 2 s, never reached"
            ),
            "{:?}",
            out.failed
        );
        let e = Expectations {
            waypoints_reached_within_s: Some(1.5),
            ..Expectations::default()
        };
        let out = e.evaluate(&run);
        assert_eq!(out.failed.len(), 2, "{:?}", out.failed);
        assert_eq!(
            out.failed[0],
            "waypoints_reached_within_s: waypoint 1 (at_s = 2 s) expected reached within 1.5 s, \
             reached at 4 s (2 s after)"
        );
        // Without waypoint 2 every waypoint is in time.
        let mut two = run.clone();
        two.waypoints.pop();
        let e = Expectations {
            waypoints_reached_within_s: Some(2.0),
            ..Expectations::default()
        };
        assert!(e.evaluate(&two).passed, "{:?}", e.evaluate(&two));
        // A summary without waypoint outcomes cannot pass the claim.
        two.waypoints.clear();
        assert!(!e.evaluate(&two).passed);
    }

    #[test]
    fn new_summary_fields_round_trip_and_default_when_absent() {
        let run = tracking_run();
        let text = serde_json::to_string(&run).unwrap_or_default();
        // The never-active waypoint's final error is written as the word "NaN".
        assert!(text.contains(r#""final_error":"NaN""#), "{text}");
        let back: RunSummary = match serde_json::from_str(&text) {
            Ok(b) => b,
            Err(e) => panic!("{e}: {text}"),
        };
        assert_eq!(back.waypoints.len(), 3);
        assert_eq!(back.waypoints[1], run.waypoints[1]);
        assert!(back.waypoints[2].final_error.is_nan());
        assert_eq!(back.tracking_error_rms, run.tracking_error_rms);
        assert_eq!(back.model_error, run.model_error);
        // A summary written before these fields existed reads with their defaults.
        let mut v = serde_json::to_value(&run).unwrap_or_default();
        if let Some(o) = v.as_object_mut() {
            for key in ["waypoints", "tracking_error_rms", "model_error"] {
                assert!(o.remove(key).is_some(), "no key {key}");
            }
        }
        let old: RunSummary = match serde_json::from_value(v) {
            Ok(o) => o,
            Err(e) => panic!("{e}"),
        };
        assert!(old.waypoints.is_empty());
        assert_eq!((old.tracking_error_rms, old.model_error), (None, None));
    }
}
