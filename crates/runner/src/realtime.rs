//! The plant role in real-time mode (`sim-loop --realtime`).
//!
//! The plant is paced by the wall clock at its integration step `h = plant.step_s`:
//! plant step `i` starts at the absolute instant `T0 + i h` (sleep until shortly before
//! it, then spin; deadlines are absolute, so the loop does not drift). With
//! `S = dt / h` plant steps per control period, at plant step `k S` the plant publishes
//! state `k` and waits for the control stamped `k` until `T0 + k S h +
//! deadline_fraction h` (a blocking wait on the control stream's event). Then it
//! integrates the `S` plant steps of period `k`, one per tick, checking for newly
//! arrived controls before each (a control that arrives late is applied from the next
//! plant step on).
//!
//! One period ahead (`[controller] compute_delay = "one-period"`): control `k` is planned
//! from state `k - 1` and sent during period `k - 1`; the endpoint keeps it until period
//! `k`, and it is due at the same instant as above. It is a miss only if the plant first
//! read it after that deadline. Its latency is counted from the publication of state `k -
//! 1` to the plant's first read of it, which happens at a plant step: in this mode the
//! latency is quantized to plant steps (its median is about one plant step), and
//! the p99.9/median ratio says nothing about the controller's jitter.
//!
//! Staleness: control `j` is fresh in period `j` and may be held over periods
//! `j + 1 ..= j + max_stale_periods`; in a period `k > j + max_stale_periods` (or before
//! any control arrived) the plant applies the scenario's safe fallback, recomputed at
//! every plant step from the current state: `tau = g(q) - f Kd qd`, clamped to the
//! joint effort limits, with `g` the nominal model's gravity at the current `q`, `Kd`
//! `[realtime] damping` and `f` 1 (`gravity-damping`) or 10 (`brake`). The state that
//! ends a period in which the fallback was applied carries
//! [`feasible_ipc::state_flags::FALLBACK_APPLIED`].
//!
//! The clock starts when control 0 has arrived (step 0 is a lockstep exchange: the
//! controller's first plan may take long to compute; a real robot would stay braked).
//! A lost controller does not stop the plant: it keeps its clock to the end of the
//! scenario on the fallback, publishes the final state and the end-of-run marker, then
//! reports the loss as an error ([`RunError::ControllerLost`]).
//!
//! Pacing ([`wait_until`]): the plant sleeps until [`SPIN`] before each step instant, then
//! spins on the clock for the rest. Under `SCHED_FIFO` ([`crate::os_sched`]) a plant
//! that has been more than one plant step late for [`DEMOTE_AFTER`] consecutive steps
//! cannot keep up: it drops itself to time sharing (reported as `demoted_at_step`), so
//! that a FIFO process never holds its core for long.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};

use feasible_ipc::{Control, ControlPoll, PlantEndpoint, RunSpec, control_flags, state_flags};
use feasible_model::DynamicsWorkspace;
use feasible_scenario::{Constraints, ModelSpec, Scenario};
use feasible_vocab::nearest_rank;
use serde::{Deserialize, Serialize};

use crate::error::RunError;
use crate::os_stats::{OsSample, OsStats};
use crate::plant::build_plant;
use crate::roles::{ipc, state_message};

/// Spin (instead of sleeping) for the last part of every wait for a plant step.
pub const SPIN: Duration = Duration::from_micros(150);

/// Shortest time between two liveness checks of the controller by the plant's monitor
/// thread (a check lists the iceoryx2 nodes: milliseconds of CPU on a loaded machine).
pub const LIVENESS_MIN_INTERVAL: Duration = Duration::from_millis(5);

/// Consecutive plant steps, each more than one step late, after which a `SCHED_FIFO`
/// plant demotes itself to time sharing.
pub const DEMOTE_AFTER: u64 = 1000;

/// Percentiles of a latency, microseconds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct LatencyUs {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// 99.9th percentile.
    pub p999: f64,
    /// Largest.
    pub max: f64,
    /// Number of samples.
    pub samples: u64,
}

impl LatencyUs {
    /// Percentiles (nearest rank) of `v` (sorted in place); all zero when empty (the
    /// plant report of a run without samples has always read so).
    pub fn of(v: &mut [f64]) -> LatencyUs {
        v.sort_by(f64::total_cmp);
        let v = &*v;
        let at = |p: f64| nearest_rank(v, p).unwrap_or(0.0);
        LatencyUs {
            p50: at(0.5),
            p99: at(0.99),
            p999: at(0.999),
            max: v.last().copied().unwrap_or(0.0),
            samples: v.len() as u64,
        }
    }
}

/// What the plant role reports about its run (written as JSON by `sim-loop`'s plant role
/// and merged into the run's summary by the supervisor).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PlantReport {
    /// Whether the run was real-time.
    pub realtime: bool,
    /// Control periods the plant completed.
    pub steps: u64,
    /// Plant steps per second (`1 / step_s`).
    pub plant_rate_hz: f64,
    /// Control periods per second (`1 / dt`).
    pub control_rate_hz: f64,
    /// Control periods in which the safe fallback was applied (at least one plant step).
    pub fallback_steps: u64,
    /// First such period.
    pub first_fallback_step: Option<u64>,
    /// The fallback (`gravity-damping` or `brake`).
    pub fallback: String,
    /// Periods a stale control may be held.
    pub max_stale_periods: u64,
    /// `seq` of the newest control the plant received.
    pub last_control_seq: Option<u64>,
    /// Controls received after their deadline.
    pub late_controls: u64,
    /// Periods whose control had not arrived by its deadline, or was read only after it
    /// (including every period after the controller was lost).
    pub deadline_misses: u64,
    /// Of the deadline misses, those whose state the plant published only after the
    /// deadline had passed (the plant itself was late: no controller could have made
    /// it). The rest are controls that came too late for a state published in time.
    #[serde(default)]
    pub misses_published_late: u64,
    /// Plant steps that started more than one plant step after their scheduled instant.
    pub overruns: u64,
    /// From the start of the publication of state `k` to the plant's receipt of control
    /// `k` (a controller that preempts the plant while it publishes is inside it), for every
    /// control `k` received (a late one is noticed at the plant step boundary after it
    /// arrived).
    pub loop_latency_us: LatencyUs,
    /// Lateness of each plant step's start against its absolute schedule.
    pub step_jitter_us: LatencyUs,
    /// The period at whose deadline the controller was found lost (the first time).
    pub controller_lost_at_step: Option<u64>,
    /// Controllers restarted after a crash that the plant followed (new control ring
    /// generations it switched to).
    #[serde(default)]
    pub controller_restarts: u64,
    /// For each such restart, the period in which the plant first received a control
    /// of the new controller.
    #[serde(default)]
    pub controller_rejoined_at_steps: Vec<u64>,
    /// On each missed deadline, how long after the deadline the plant's wait for the
    /// control returned (the miss path: a liveness check of the controller at most once
    /// per timeout period).
    #[serde(default)]
    pub miss_return_us: LatencyUs,
    /// The OS scheduling each role got, by role (`plant`, `controller`, `recorder`):
    /// e.g. `fifo:80 core 0`, or `normal (fifo:80 refused: EPERM)`
    /// ([`crate::os_sched::apply_role_scheduling`]).
    #[serde(default)]
    pub scheduling: BTreeMap<String, String>,
    /// The control period in which a `SCHED_FIFO` plant that could not keep up dropped
    /// itself to time sharing (see the module docs).
    #[serde(default)]
    pub demoted_at_step: Option<u64>,
    /// Liveness checks of the controller that the plant's monitor thread made (on
    /// missed deadlines, at most one per [`LIVENESS_MIN_INTERVAL`]).
    #[serde(default)]
    pub liveness_checks: u64,
    /// What the OS and the hypervisor took over the timed run (from control 0 to the
    /// end): steal of the plant's CPUs, the plant thread's run-queue wait and context
    /// switches, the load ([`crate::os_stats`]). Flattened: `steal_ms`,
    /// `involuntary_switches`, ... are keys of the report and of the summary.
    #[serde(default, flatten)]
    pub os: OsStats,
    /// How late each of the plant's sleeps returned against the instant it asked for
    /// (the OS's and the hypervisor's part of a late step: none of our code runs then).
    #[serde(default)]
    pub sleep_overshoot_us: LatencyUs,
    /// Wall-clock time of the plant's own work in each plant step (integration,
    /// messages; not its sleeps nor its wait for the control).
    #[serde(default)]
    pub work_us: LatencyUs,
    /// CPU time of the same work (`CLOCK_THREAD_CPUTIME_ID`): our code and the kernel
    /// on its behalf.
    #[serde(default)]
    pub work_cpu_us: LatencyUs,
    /// Summed over the run, the work's wall-clock time minus its CPU time: the time the
    /// plant thread did not run in the middle of its work (preempted inside the guest,
    /// or its vCPU not running), ms.
    #[serde(default)]
    pub work_off_cpu_ms: f64,
}

impl PlantReport {
    /// Writes the report as JSON.
    pub fn write(&self, path: &Path) -> Result<(), RunError> {
        let io = |source| RunError::Io {
            path: path.to_path_buf(),
            source,
        };
        let text = serde_json::to_string_pretty(self).map_err(|e| io(std::io::Error::other(e)))?;
        std::fs::write(path, text + "\n").map_err(io)
    }

    /// Reads a report written by [`PlantReport::write`].
    pub fn read(path: &Path) -> Result<PlantReport, RunError> {
        let io = |source| RunError::Io {
            path: path.to_path_buf(),
            source,
        };
        let text = std::fs::read_to_string(path).map_err(io)?;
        serde_json::from_str(&text).map_err(|e| io(std::io::Error::other(e)))
    }
}

/// Sleeps until `spin` before `t`, then spins on the clock until `t` (with `spin` zero:
/// sleeps only). Returns at once when `t` has passed.
pub fn wait_until(t: Instant, spin: Duration) {
    let _ = wait_until_measured(t, spin);
}

/// [`wait_until`], returning how late its last sleep returned against the instant it
/// slept to (`t - spin`), or `None` when it did not sleep: the OS's (and the
/// hypervisor's) share of a late plant step, since nothing of ours runs during a sleep.
pub fn wait_until_measured(t: Instant, spin: Duration) -> Option<Duration> {
    let mut overshoot = None;
    loop {
        let now = Instant::now();
        if now >= t {
            return overshoot;
        }
        let left = t - now;
        if left > spin {
            let until = now + (left - spin);
            std::thread::sleep(left - spin);
            overshoot = Some(Instant::now().saturating_duration_since(until));
        } else {
            std::hint::spin_loop();
        }
    }
}

/// The calling thread's CPU time (`CLOCK_THREAD_CPUTIME_ID`; zero if unreadable).
fn thread_cpu_time() -> Duration {
    nix::time::clock_gettime(nix::time::ClockId::CLOCK_THREAD_CPUTIME_ID)
        .map(Duration::from)
        .unwrap_or(Duration::ZERO)
}

/// Wall-clock and CPU time of the plant's own work in one plant step (everything but
/// its sleeps and its wait for the control), allocation-free.
#[derive(Debug, Default)]
struct WorkMeter {
    wall: Duration,
    cpu: Duration,
    since: Option<(Instant, Duration)>,
}

impl WorkMeter {
    fn resume(&mut self) {
        self.since = Some((Instant::now(), thread_cpu_time()));
    }

    fn pause(&mut self) {
        if let Some((w, c)) = self.since.take() {
            self.wall += w.elapsed();
            self.cpu += thread_cpu_time().saturating_sub(c);
        }
    }

    /// Ends the step: records its work's wall and CPU time, and adds the wall time in
    /// which the thread did not run (preempted, or its vCPU not running) to `off_cpu`.
    fn finish(&mut self, samples: &mut StallSamples) {
        self.pause();
        samples.work.push(self.wall.as_secs_f64() * 1e6);
        samples.work_cpu.push(self.cpu.as_secs_f64() * 1e6);
        samples.off_cpu += self.wall.saturating_sub(self.cpu);
        self.wall = Duration::ZERO;
        self.cpu = Duration::ZERO;
    }
}

/// The per-step figures that attribute late plant steps (see [`PlantReport`]).
#[derive(Debug, Default)]
struct StallSamples {
    sleep_overshoot: Vec<f64>,
    work: Vec<f64>,
    work_cpu: Vec<f64>,
    off_cpu: Duration,
}

impl StallSamples {
    fn with_capacity(n: usize) -> StallSamples {
        StallSamples {
            sleep_overshoot: Vec::with_capacity(n),
            work: Vec::with_capacity(n),
            work_cpu: Vec::with_capacity(n),
            off_cpu: Duration::ZERO,
        }
    }

    fn waited(&mut self, overshoot: Option<Duration>) {
        if let Some(o) = overshoot {
            self.sleep_overshoot.push(o.as_secs_f64() * 1e6);
        }
    }
}

/// Counts consecutive late plant steps and demotes a `SCHED_FIFO` plant that stays late.
#[derive(Debug, Default)]
struct OverrunGuard {
    consecutive: u64,
}

impl OverrunGuard {
    /// Records one plant step's lateness; `true` when the plant was demoted just now.
    fn record(&mut self, overran: bool) -> bool {
        if !overran {
            self.consecutive = 0;
            return false;
        }
        self.consecutive += 1;
        self.consecutive == DEMOTE_AFTER
            && crate::os_sched::is_fifo()
            && crate::os_sched::demote_to_normal().is_ok()
    }
}

/// The safe fallback law, allocation-free after construction.
struct SafeLaw {
    robot: feasible_model::Robot,
    params: feasible_model::Parameters,
    ws: DynamicsWorkspace,
    gains: Vec<f64>,
    tau_max: Vec<f64>,
    g: Vec<f64>,
}

impl SafeLaw {
    fn of(s: &Scenario) -> Result<SafeLaw, RunError> {
        let unsupported = |reason: &str| RunError::Unsupported {
            file: s.path.clone(),
            field: "realtime".into(),
            reason: reason.to_owned(),
        };
        let ModelSpec::Urdf(u) = &s.model else {
            return Err(unsupported(
                "real-time mode needs a robot (`[model] kind = \"urdf\"`): its fallback is \
                 gravity compensation plus joint damping",
            ));
        };
        let dof = u.robot.dof();
        let tau_max = match &s.controller.constraints {
            Constraints::Joint(j) => j.tau_max.iter().copied().collect(),
            Constraints::Box(_) => vec![f64::INFINITY; dof],
        };
        let f = s.realtime.fallback.damping_factor();
        let gains: Vec<f64> = (0..dof)
            .map(|i| {
                f * s
                    .realtime
                    .damping
                    .get(i)
                    .copied()
                    .unwrap_or(feasible_scenario::DEFAULT_FALLBACK_DAMPING)
            })
            .collect();
        Ok(SafeLaw {
            params: u.robot.nominal_parameters(),
            ws: DynamicsWorkspace::new(&u.robot),
            robot: u.robot.clone(),
            gains,
            tau_max,
            g: vec![0.0; dof],
        })
    }

    /// `tau = clamp(g(q) - f Kd qd, ±tau_max)`.
    fn torque(&mut self, q: &[f64], qd: &[f64], tau: &mut [f64]) -> Result<(), RunError> {
        self.robot
            .gravity_torque(&self.params, q, &mut self.ws, &mut self.g)
            .map_err(|source| RunError::Fallback { source })?;
        for (i, t) in tau.iter_mut().enumerate() {
            let g = self.g.get(i).copied().unwrap_or(0.0);
            let v = qd.get(i).copied().unwrap_or(0.0);
            let k = self.gains.get(i).copied().unwrap_or(0.0);
            let lim = self.tau_max.get(i).copied().unwrap_or(f64::INFINITY);
            *t = (g - k * v).clamp(-lim, lim);
        }
        Ok(())
    }
}

/// The plant role in real-time mode (see the module docs). Writes `report` (if given)
/// at the end, also when the run ends with an error.
pub fn run_plant_role_realtime(
    s: &Scenario,
    spec: &RunSpec,
    report: Option<&Path>,
) -> Result<PlantReport, RunError> {
    let mut law = SafeLaw::of(s)?;
    let mut plant = build_plant(s)?;
    let dt = s.controller.dt;
    let h = s.plant.step_s;
    let sub = s.plant.substeps.max(1);
    let steps = s.steps as u64;
    let mut rep = PlantReport {
        realtime: true,
        plant_rate_hz: 1.0 / h,
        control_rate_hz: 1.0 / dt,
        fallback: s.realtime.fallback.as_str().to_owned(),
        max_stale_periods: s.realtime.max_stale_periods as u64,
        ..PlantReport::default()
    };
    // Set-up allocations: the latency samples of the whole run.
    let mut latency: Vec<f64> = Vec::with_capacity(s.steps + 1);
    let mut jitter: Vec<f64> = Vec::with_capacity(s.steps.saturating_mul(sub) + 1);
    let mut past_deadline: Vec<f64> = Vec::with_capacity(s.steps + 1);
    let mut stalls = StallSamples::with_capacity(s.steps.saturating_mul(sub) + 1);
    let cpus = crate::os_sched::pinned_cores();
    let mut os_start: Option<OsSample> = None;
    let result = realtime_loop(
        s,
        spec,
        &mut law,
        plant.as_mut(),
        &mut rep,
        (
            &mut latency,
            &mut jitter,
            &mut past_deadline,
            &mut stalls,
            &mut os_start,
        ),
        (dt, h, sub, steps, cpus.as_deref()),
    );
    rep.sleep_overshoot_us = LatencyUs::of(&mut stalls.sleep_overshoot);
    rep.work_us = LatencyUs::of(&mut stalls.work);
    rep.work_cpu_us = LatencyUs::of(&mut stalls.work_cpu);
    rep.work_off_cpu_ms = stalls.off_cpu.as_secs_f64() * 1e3;
    if let Some(start) = os_start {
        let described = cpus.as_deref().map_or_else(
            || "all".to_owned(),
            |c| c.iter().map(usize::to_string).collect::<Vec<_>>().join(","),
        );
        rep.os = OsSample::now(cpus.as_deref()).since(&start, described);
    }
    rep.miss_return_us = LatencyUs::of(&mut past_deadline);
    rep.loop_latency_us = LatencyUs::of(&mut latency);
    rep.step_jitter_us = LatencyUs::of(&mut jitter);
    rep.scheduling = crate::os_sched::collect_role_scheduling(spec.run_id());
    if let Some(p) = report {
        rep.write(p)?;
    }
    result.map(|()| rep)
}

/// Notes the demotion of a plant that could not keep up.
fn demoted(rep: &mut PlantReport, k: u64) {
    rep.demoted_at_step = Some(k);
    eprintln!(
        "sim-loop[plant]: step {k}: {DEMOTE_AFTER} plant steps in a row more than one step \
         late: the plant cannot keep up under SCHED_FIFO and drops to time sharing"
    );
}

/// After a poll: if the plant switched to a restarted controller's control ring, the
/// controller is back (counted in `rep`).
fn rejoin(
    ep: &mut PlantEndpoint,
    lost: &mut Option<feasible_ipc::PeerLoss>,
    rep: &mut PlantReport,
    k: u64,
    generation: &mut u64,
) {
    let now = ep.control_generation();
    if now == *generation {
        return;
    }
    *generation = now;
    *lost = None;
    rep.controller_restarts += 1;
    rep.controller_rejoined_at_steps.push(k);
    eprintln!(
        "sim-loop[plant]: step {k}: a restarted controller joined (control ring generation \
         {now}); its controls are applied from here on"
    );
}

fn realtime_loop(
    s: &Scenario,
    spec: &RunSpec,
    law: &mut SafeLaw,
    plant: &mut dyn feasible_plant::Plant,
    rep: &mut PlantReport,
    (latency, jitter, past_deadline, stalls, os_start): (
        &mut Vec<f64>,
        &mut Vec<f64>,
        &mut Vec<f64>,
        &mut StallSamples,
        &mut Option<OsSample>,
    ),
    (dt, h, sub, steps, cpus): (f64, f64, usize, u64, Option<&[usize]>),
) -> Result<(), RunError> {
    let mut work = WorkMeter::default();
    let n = plant.input_dim();
    let max_stale = s.realtime.max_stale_periods as u64;
    let step = Duration::from_secs_f64(h);
    let deadline_after = Duration::from_secs_f64(h * s.realtime.deadline_fraction);
    let mut ep = PlantEndpoint::create(spec).map_err(ipc("plant"))?;
    ep.wait_for_controller().map_err(ipc("plant"))?;
    ep.wait_for_recorder().map_err(ipc("plant"))?;
    // The liveness check of the controller runs on a time-shared thread off the plant's
    // core, so that a missed deadline costs the plant an atomic and an unpark.
    let plant_cpus = cpus.map(<[usize]>::to_vec);
    ep.start_liveness_monitor(LIVENESS_MIN_INTERVAL, move || {
        crate::os_sched::background_thread(plant_cpus.as_deref());
    })
    .map_err(ipc("plant"))?;
    let mut tau = vec![0.0; n];
    let mut applied = vec![0.0; n];
    let mut disturbance = vec![0.0; plant.applied_disturbance().len()];
    let mut held: Option<Control> = None;
    let mut lost: Option<feasible_ipc::PeerLoss> = None;
    let mut fallback_prev = false;
    let mut guard = OverrunGuard::default();
    let mut generation = ep.control_generation();
    let mut t0 = Instant::now();
    // One period ahead (`[controller] compute_delay = "one-period"`), control k answers
    // state k - 1: its latency counts from that state's publication.
    let lead = s.controller.compute_delay.lead();
    let mut published_prev = t0;
    for k in 0..steps {
        let t = k as f64 * dt;
        let tick0 = k.saturating_mul(sub as u64);
        let scheduled = t0 + step.mul_f64(tick0 as f64);
        if k > 0 {
            stalls.waited(wait_until_measured(scheduled, SPIN));
            work.resume();
            let late = Instant::now().saturating_duration_since(scheduled);
            jitter.push(late.as_secs_f64() * 1e6);
            if late > step {
                rep.overruns += 1;
            }
            if guard.record(late > step) {
                demoted(rep, k);
            }
        }
        if ep.termination_requested() {
            let _ = ep.finish(k, t);
            return Err(ipc("plant")(feasible_ipc::IpcError::TerminationRequested {
                run_id: spec.run_id().to_owned(),
                role: feasible_ipc::Role::Plant,
            }));
        }
        let mut state = state_message(
            k,
            t,
            plant.state(),
            &disturbance,
            plant.parameter_values(),
            true,
        )?;
        if k > 0 {
            state = state
                .with_applied(&applied)
                .map_err(|source| RunError::Message {
                    role: "plant",
                    k,
                    source,
                })?;
        }
        if fallback_prev {
            state.flags |= state_flags::FALLBACK_APPLIED;
        }
        // Latencies count from the start of the publication: a controller that preempts
        // the plant inside it (a higher priority on the same core) is inside the figure.
        let published = Instant::now();
        ep.publish_state(&state).map_err(ipc("plant"))?;
        work.pause();
        let answers = if lead == 0 || k == 0 {
            published
        } else {
            published_prev
        };
        published_prev = published;
        let mut fresh = false;
        if k == 0 {
            // Lockstep for step 0; the clock starts when its control is in.
            let c = ep.wait_control(0).map_err(ipc("plant"))?;
            latency.push(published.elapsed().as_secs_f64() * 1e6);
            held = Some(c);
            fresh = true;
            *os_start = Some(OsSample::now(cpus));
            t0 = Instant::now();
        } else {
            // Also after the controller was lost: a restarted one is followed (its first
            // controls arrive here) and the fallback is left once they are fresh.
            let deadline = scheduled + deadline_after;
            let mut polled = ep.poll_control(k, deadline).map_err(ipc("plant"))?;
            let returned = Instant::now();
            // When the plant first read the control: a control sent a period ahead was
            // read (and kept) at an earlier plant step; otherwise during this poll.
            let seen = ep.received_at().unwrap_or(returned);
            if let ControlPoll::OnTime(c) = polled
                && seen > deadline
            {
                // The awaited control, but read only after the deadline (the plant was
                // late to publish, or was preempted while publishing): a miss and a late
                // control, though the endpoint found it at its first look.
                latency.push(seen.saturating_duration_since(answers).as_secs_f64() * 1e6);
                rep.deadline_misses += 1;
                rep.late_controls += 1;
                fresh = true;
                polled = ControlPoll::Late(c);
            }
            if !matches!(polled, ControlPoll::OnTime(_)) {
                if published >= deadline {
                    rep.misses_published_late += 1;
                }
                past_deadline
                    .push(returned.saturating_duration_since(deadline).as_secs_f64() * 1e6);
            }
            work.resume();
            rejoin(&mut ep, &mut lost, rep, k, &mut generation);
            match polled {
                ControlPoll::OnTime(c) => {
                    latency.push(seen.saturating_duration_since(answers).as_secs_f64() * 1e6);
                    held = Some(c);
                    fresh = true;
                }
                ControlPoll::Late(c) => {
                    if held.is_none_or(|hc| hc.seq < c.seq) {
                        held = Some(c);
                    }
                }
                ControlPoll::Missed => {}
                ControlPoll::PeerLost(_) if lost.is_some() => {}
                ControlPoll::PeerLost(loss) => {
                    lost = Some(loss);
                    rep.controller_lost_at_step.get_or_insert(k);
                    eprintln!(
                        "sim-loop[plant]: step {k}: the controller was lost ({loss}); \
                         the plant holds its last control for at most {max_stale} period(s), \
                         then applies the {} fallback until a restarted controller joins",
                        s.realtime.fallback.as_str()
                    );
                }
            }
        }
        if let Some(c) = held
            && c.flags & control_flags::SHUTDOWN != 0
        {
            let _ = ep.finish(k + 1, t);
            return Err(RunError::ControllerShutdown { k });
        }
        applied.iter_mut().for_each(|v| *v = 0.0);
        disturbance.iter_mut().for_each(|v| *v = 0.0);
        let mut fallback_now = false;
        for j in 0..sub {
            if j > 0 {
                let at = t0 + step.mul_f64((tick0 + j as u64) as f64);
                if k > 0 {
                    work.finish(stalls);
                }
                stalls.waited(wait_until_measured(at, SPIN));
                work.resume();
                let late = Instant::now().saturating_duration_since(at);
                jitter.push(late.as_secs_f64() * 1e6);
                if late > step {
                    rep.overruns += 1;
                }
                if guard.record(late > step) {
                    demoted(rep, k);
                }
                if let Some(c) = ep.take_control(k).map_err(ipc("plant"))?
                    && held.is_none_or(|hc| hc.seq < c.seq)
                {
                    if c.seq == k && !fresh {
                        // Control k after its deadline: late, applied from here on.
                        latency.push(answers.elapsed().as_secs_f64() * 1e6);
                        rep.late_controls += 1;
                        fresh = true;
                    }
                    held = Some(c);
                }
                if held.is_some_and(|c| c.flags & control_flags::SHUTDOWN != 0) {
                    let _ = ep.finish(k + 1, t);
                    return Err(RunError::ControllerShutdown { k });
                }
            }
            let usable = held.filter(|c| k.saturating_sub(c.seq) <= max_stale);
            match usable {
                Some(c) => {
                    for (d, &u) in tau.iter_mut().zip(c.u()) {
                        *d = u;
                    }
                }
                None => {
                    let (q, qd) = plant.state().split_at(n);
                    law.torque(q, qd, &mut tau)?;
                    fallback_now = true;
                }
            }
            if let Err(source) = plant.advance(&tau, h) {
                let _ = ep.finish(k + 1, t);
                return Err(RunError::PlantStep { k, source });
            }
            let w = 1.0 / sub as f64;
            for (a, &u) in applied.iter_mut().zip(&tau) {
                *a += w * u;
            }
            for (a, &d) in disturbance.iter_mut().zip(plant.applied_disturbance()) {
                *a += w * d;
            }
        }
        if k > 0 {
            work.finish(stalls);
        } else {
            // Period 0 runs before the clock starts: not measured.
            work = WorkMeter::default();
        }
        if fallback_now {
            rep.fallback_steps += 1;
            rep.first_fallback_step.get_or_insert(k);
        }
        fallback_prev = fallback_now;
        rep.steps = k + 1;
    }
    let t_end = steps as f64 * dt;
    let mut last = state_message(
        steps,
        t_end,
        plant.state(),
        &disturbance,
        plant.parameter_values(),
        true,
    )?
    .with_applied(&applied)
    .map_err(|source| RunError::Message {
        role: "plant",
        k: steps,
        source,
    })?;
    if fallback_prev {
        last.flags |= state_flags::FALLBACK_APPLIED;
    }
    ep.publish_state(&last).map_err(ipc("plant"))?;
    ep.finish(steps + 1, t_end).map_err(ipc("plant"))?;
    let stats = ep.stats();
    rep.liveness_checks = stats.liveness_checks;
    rep.late_controls += stats.late_controls;
    rep.deadline_misses += stats.deadline_misses;
    rep.last_control_seq = held.map(|c| c.seq);
    if let Some(loss) = lost {
        return Err(RunError::ControllerLost {
            k: rep.controller_lost_at_step.unwrap_or(0),
            loss,
            last_control: rep.last_control_seq,
            first_fallback: rep.first_fallback_step,
            fallback: s.realtime.fallback.as_str(),
            steps,
        });
    }
    Ok(())
}
