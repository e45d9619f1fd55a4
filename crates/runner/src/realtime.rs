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
//!
//! The loop is `RealtimeLoop`: `connect` (endpoint, liveness monitor, buffers), `period`
//! (its start's pacing, the state's publication, the wait for the control and the faults
//! it meets, the plant steps with the held control or the fallback), `end` (final state,
//! the loss of the controller as the role's error); the samples of the whole run
//! (`RunSamples`, allocated at set-up) become the report's percentiles at the end. A
//! period allocates nothing, but for the note of a controller lost or rejoined.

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
    let pacing = Pacing::of(s);
    let mut rep = PlantReport {
        realtime: true,
        plant_rate_hz: 1.0 / pacing.h,
        control_rate_hz: 1.0 / pacing.dt,
        fallback: s.realtime.fallback.as_str().to_owned(),
        max_stale_periods: pacing.max_stale,
        ..PlantReport::default()
    };
    let mut samples = RunSamples::with_capacity(s.steps, pacing.sub);
    let cpus = crate::os_sched::pinned_cores();
    let result = RealtimeLoop::connect(
        s,
        spec,
        pacing,
        (&mut law, plant.as_mut()),
        (&mut rep, &mut samples),
        cpus.as_deref(),
    )
    .and_then(RealtimeLoop::run);
    samples.report(&mut rep, cpus.as_deref());
    rep.scheduling = crate::os_sched::collect_role_scheduling(spec.run_id());
    if let Some(p) = report {
        rep.write(p)?;
    }
    result.map(|()| rep)
}

/// The periods and bounds of a real-time run, fixed by its scenario.
#[derive(Debug, Clone, Copy)]
struct Pacing {
    /// The control period, s.
    dt: f64,
    /// The plant step, s.
    h: f64,
    /// Plant steps per control period.
    sub: usize,
    /// Control periods of the run.
    steps: u64,
    /// The plant step.
    step: Duration,
    /// From a plant step's start to its control's deadline.
    deadline_after: Duration,
    /// Periods a stale control may be held.
    max_stale: u64,
    /// Control `k` answers state `k - lead` (`[controller] compute_delay`).
    lead: u64,
}

impl Pacing {
    /// Reads the pacing once, so that the loop does not recompute durations per period.
    fn of(s: &Scenario) -> Pacing {
        let h = s.plant.step_s;
        Pacing {
            dt: s.controller.dt,
            h,
            sub: s.plant.substeps.max(1),
            steps: s.steps as u64,
            step: Duration::from_secs_f64(h),
            deadline_after: Duration::from_secs_f64(h * s.realtime.deadline_fraction),
            max_stale: s.realtime.max_stale_periods as u64,
            lead: s.controller.compute_delay.lead(),
        }
    }
}

/// The samples of the whole run, allocated at set-up so that the periods do not.
struct RunSamples {
    /// Loop latency of each control received, us.
    latency: Vec<f64>,
    /// Lateness of each plant step's start, us.
    jitter: Vec<f64>,
    /// On each missed deadline, how long after it the wait for the control returned, us.
    past_deadline: Vec<f64>,
    stalls: StallSamples,
    /// The OS's figures when the clock started (at control 0).
    os_start: Option<OsSample>,
}

impl RunSamples {
    /// Room for every sample of a run of `steps` periods of `sub` plant steps (one
    /// latency per period, one jitter and stall figure per plant step, and one spare), so
    /// that pushing in the loop never reallocates.
    fn with_capacity(steps: usize, sub: usize) -> RunSamples {
        let plant_steps = steps.saturating_mul(sub) + 1;
        RunSamples {
            latency: Vec::with_capacity(steps + 1),
            jitter: Vec::with_capacity(plant_steps),
            past_deadline: Vec::with_capacity(steps + 1),
            stalls: StallSamples::with_capacity(plant_steps),
            os_start: None,
        }
    }

    /// The report's percentiles and OS figures (sorts the samples).
    fn report(&mut self, rep: &mut PlantReport, cpus: Option<&[usize]>) {
        let stalls = &mut self.stalls;
        rep.sleep_overshoot_us = LatencyUs::of(&mut stalls.sleep_overshoot);
        rep.work_us = LatencyUs::of(&mut stalls.work);
        rep.work_cpu_us = LatencyUs::of(&mut stalls.work_cpu);
        rep.work_off_cpu_ms = stalls.off_cpu.as_secs_f64() * 1e3;
        if let Some(start) = &self.os_start {
            let described = cpus.map_or_else(
                || "all".to_owned(),
                |c| c.iter().map(usize::to_string).collect::<Vec<_>>().join(","),
            );
            rep.os = OsSample::now(cpus).since(start, described);
        }
        rep.miss_return_us = LatencyUs::of(&mut self.past_deadline);
        rep.loop_latency_us = LatencyUs::of(&mut self.latency);
        rep.step_jitter_us = LatencyUs::of(&mut self.jitter);
    }
}

/// Notes the demotion of a plant that could not keep up.
fn demoted(rep: &mut PlantReport, k: u64) {
    rep.demoted_at_step = Some(k);
    eprintln!(
        "sim-loop[plant]: step {k}: {DEMOTE_AFTER} plant steps in a row more than one step \
         late: the plant cannot keep up under SCHED_FIFO and drops to time sharing"
    );
}

/// One control period as it goes.
#[derive(Debug, Clone, Copy)]
struct Period {
    k: u64,
    t: f64,
    /// The period's first plant step (counted from the start of the clock).
    tick0: u64,
    /// The publication of the state that control `k` answers (its latency counts from
    /// there).
    answers: Instant,
    /// Control `k` is in (on time, or late but applied from then on).
    fresh: bool,
}

/// The real-time plant loop: its endpoint, the loop's state from period to period, and
/// buffers allocated at set-up (so that a period need not allocate).
struct RealtimeLoop<'a> {
    s: &'a Scenario,
    spec: &'a RunSpec,
    pacing: Pacing,
    law: &'a mut SafeLaw,
    plant: &'a mut dyn feasible_plant::Plant,
    rep: &'a mut PlantReport,
    samples: &'a mut RunSamples,
    cpus: Option<&'a [usize]>,
    ep: PlantEndpoint,
    work: WorkMeter,
    guard: OverrunGuard,
    /// The input of the current plant step.
    tau: Vec<f64>,
    /// The mean input and disturbance of the period before (published with its state).
    applied: Vec<f64>,
    disturbance: Vec<f64>,
    /// The newest control received.
    held: Option<Control>,
    /// The controller's loss, until a restarted one joins.
    lost: Option<feasible_ipc::PeerLoss>,
    /// The control ring generation followed.
    generation: u64,
    fallback_prev: bool,
    /// The start of the clock (control 0 received).
    t0: Instant,
    /// When the previous state was published.
    published_prev: Instant,
}

impl<'a> RealtimeLoop<'a> {
    /// Connects to the controller and the recorder and starts the liveness monitor.
    fn connect(
        s: &'a Scenario,
        spec: &'a RunSpec,
        pacing: Pacing,
        (law, plant): (&'a mut SafeLaw, &'a mut dyn feasible_plant::Plant),
        (rep, samples): (&'a mut PlantReport, &'a mut RunSamples),
        cpus: Option<&'a [usize]>,
    ) -> Result<RealtimeLoop<'a>, RunError> {
        let mut ep = PlantEndpoint::create(spec).map_err(ipc("plant"))?;
        ep.wait_for_controller().map_err(ipc("plant"))?;
        ep.wait_for_recorder().map_err(ipc("plant"))?;
        // The liveness check of the controller runs on a time-shared thread off the
        // plant's core, so that a missed deadline costs the plant an atomic and an unpark.
        let plant_cpus = cpus.map(<[usize]>::to_vec);
        ep.start_liveness_monitor(LIVENESS_MIN_INTERVAL, move || {
            crate::os_sched::background_thread(plant_cpus.as_deref());
        })
        .map_err(ipc("plant"))?;
        let n = plant.input_dim();
        let now = Instant::now();
        Ok(RealtimeLoop {
            s,
            spec,
            pacing,
            law,
            disturbance: vec![0.0; plant.applied_disturbance().len()],
            plant,
            rep,
            samples,
            cpus,
            generation: ep.control_generation(),
            ep,
            work: WorkMeter::default(),
            guard: OverrunGuard::default(),
            tau: vec![0.0; n],
            applied: vec![0.0; n],
            held: None,
            lost: None,
            fallback_prev: false,
            t0: now,
            published_prev: now,
        })
    }

    /// Runs every period, then publishes the final state and the end-of-run marker.
    fn run(mut self) -> Result<(), RunError> {
        for k in 0..self.pacing.steps {
            self.period(k)?;
        }
        self.end()
    }

    /// One control period: waits for its start, publishes state `k`, takes control `k`
    /// (period 0: waits for it; then: until its deadline), runs the plant steps.
    fn period(&mut self, k: u64) -> Result<(), RunError> {
        let t = k as f64 * self.pacing.dt;
        let tick0 = k.saturating_mul(self.pacing.sub as u64);
        let scheduled = self.t0 + self.pacing.step.mul_f64(tick0 as f64);
        if k > 0 {
            self.pace(scheduled, k);
        }
        if self.ep.termination_requested() {
            let _ = self.ep.finish(k, t);
            return Err(ipc("plant")(feasible_ipc::IpcError::TerminationRequested {
                run_id: self.spec.run_id().to_owned(),
                role: feasible_ipc::Role::Plant,
            }));
        }
        let published = self.publish(k, t)?;
        self.work.pause();
        // One period ahead (`[controller] compute_delay = "one-period"`), control k
        // answers state k - 1: its latency counts from that state's publication.
        let answers = if self.pacing.lead == 0 || k == 0 {
            published
        } else {
            self.published_prev
        };
        self.published_prev = published;
        let mut p = Period {
            k,
            t,
            tick0,
            answers,
            fresh: true,
        };
        if k == 0 {
            self.start_clock(published)?;
        } else {
            p.fresh = self.await_control(&p, scheduled, published)?;
        }
        self.stop_on_shutdown(&p)?;
        let fallback_now = self.plant_steps(&mut p)?;
        self.close_period(k, fallback_now);
        Ok(())
    }

    /// Period 0 is a lockstep exchange (the controller's first plan may take long to
    /// compute): waits for control 0 without a deadline, then starts the clock and the
    /// OS figures of the timed run.
    fn start_clock(&mut self, published: Instant) -> Result<(), RunError> {
        let c = self.ep.wait_control(0).map_err(ipc("plant"))?;
        self.samples
            .latency
            .push(published.elapsed().as_secs_f64() * 1e6);
        self.held = Some(c);
        self.samples.os_start = Some(OsSample::now(self.cpus));
        self.t0 = Instant::now();
        Ok(())
    }

    /// Ends period `k`: its last plant step's work is measured, and the fallback, if it
    /// was applied, is counted and flagged in the next state.
    fn close_period(&mut self, k: u64, fallback_now: bool) {
        if k > 0 {
            self.work.finish(&mut self.samples.stalls);
        } else {
            // Period 0 runs before the clock starts: not measured.
            self.work = WorkMeter::default();
        }
        if fallback_now {
            self.rep.fallback_steps += 1;
            self.rep.first_fallback_step.get_or_insert(k);
        }
        self.fallback_prev = fallback_now;
        self.rep.steps = k + 1;
    }

    /// Waits for the plant step scheduled `at` and counts how late it starts.
    fn pace(&mut self, at: Instant, k: u64) {
        self.samples.stalls.waited(wait_until_measured(at, SPIN));
        self.work.resume();
        let late = Instant::now().saturating_duration_since(at);
        self.samples.jitter.push(late.as_secs_f64() * 1e6);
        if late > self.pacing.step {
            self.rep.overruns += 1;
        }
        if self.guard.record(late > self.pacing.step) {
            demoted(self.rep, k);
        }
    }

    /// Publishes state `k` (with the mean input of the period before, and the fallback
    /// flag if it was the fallback's); returns when the publication started.
    fn publish(&mut self, k: u64, t: f64) -> Result<Instant, RunError> {
        let mut state = state_message(
            k,
            t,
            self.plant.state(),
            &self.disturbance,
            self.plant.parameter_values(),
            true,
        )?;
        if k > 0 {
            state = state
                .with_applied(&self.applied)
                .map_err(|source| RunError::Message {
                    role: "plant",
                    k,
                    source,
                })?;
        }
        if self.fallback_prev {
            state.flags |= state_flags::FALLBACK_APPLIED;
        }
        // Latencies count from the start of the publication: a controller that preempts
        // the plant inside it (a higher priority on the same core) is inside the figure.
        let published = Instant::now();
        self.ep.publish_state(&state).map_err(ipc("plant"))?;
        Ok(published)
    }

    /// Waits for control `k` until its deadline and counts a miss; `true` when it came
    /// in time (or was read late, which is a miss and a late control, and applied).
    fn await_control(
        &mut self,
        p: &Period,
        scheduled: Instant,
        published: Instant,
    ) -> Result<bool, RunError> {
        let k = p.k;
        // Also after the controller was lost: a restarted one is followed (its first
        // controls arrive here) and the fallback is left once they are fresh.
        let deadline = scheduled + self.pacing.deadline_after;
        let mut polled = self.ep.poll_control(k, deadline).map_err(ipc("plant"))?;
        let returned = Instant::now();
        // When the plant first read the control: a control sent a period ahead was read
        // (and kept) at an earlier plant step; otherwise during this poll.
        let seen = self.ep.received_at().unwrap_or(returned);
        let mut fresh = false;
        if let ControlPoll::OnTime(c) = polled
            && seen > deadline
        {
            // The awaited control, but read only after the deadline (the plant was late
            // to publish, or was preempted while publishing): a miss and a late control,
            // though the endpoint found it at its first look.
            let latency = seen.saturating_duration_since(p.answers);
            self.samples.latency.push(latency.as_secs_f64() * 1e6);
            self.rep.deadline_misses += 1;
            self.rep.late_controls += 1;
            fresh = true;
            polled = ControlPoll::Late(c);
        }
        if !matches!(polled, ControlPoll::OnTime(_)) {
            if published >= deadline {
                self.rep.misses_published_late += 1;
            }
            let past = returned.saturating_duration_since(deadline);
            self.samples.past_deadline.push(past.as_secs_f64() * 1e6);
        }
        self.work.resume();
        self.rejoin(k);
        Ok(self.take_polled(k, polled, seen, p.answers) || fresh)
    }

    /// Takes what the poll for control `k` found; `true` when it is control `k` in time.
    /// A controller found lost is noted (once, until a restarted one joins).
    fn take_polled(
        &mut self,
        k: u64,
        polled: ControlPoll,
        seen: Instant,
        answers: Instant,
    ) -> bool {
        match polled {
            ControlPoll::OnTime(c) => {
                let latency = seen.saturating_duration_since(answers);
                self.samples.latency.push(latency.as_secs_f64() * 1e6);
                self.held = Some(c);
                return true;
            }
            ControlPoll::Late(c) => {
                if self.held.is_none_or(|hc| hc.seq < c.seq) {
                    self.held = Some(c);
                }
            }
            ControlPoll::Missed => {}
            ControlPoll::PeerLost(_) if self.lost.is_some() => {}
            ControlPoll::PeerLost(loss) => {
                self.lost = Some(loss);
                self.rep.controller_lost_at_step.get_or_insert(k);
                eprintln!(
                    "sim-loop[plant]: step {k}: the controller was lost ({loss}); the plant \
                     holds its last control for at most {} period(s), then applies the {} \
                     fallback until a restarted controller joins",
                    self.pacing.max_stale,
                    self.s.realtime.fallback.as_str()
                );
            }
        }
        false
    }

    /// After a poll: if the plant switched to a restarted controller's control ring, the
    /// controller is back (counted in the report).
    fn rejoin(&mut self, k: u64) {
        let now = self.ep.control_generation();
        if now == self.generation {
            return;
        }
        self.generation = now;
        self.lost = None;
        self.rep.controller_restarts += 1;
        self.rep.controller_rejoined_at_steps.push(k);
        eprintln!(
            "sim-loop[plant]: step {k}: a restarted controller joined (control ring \
             generation {now}); its controls are applied from here on"
        );
    }

    /// A control that asks the plant to shut down ends the run.
    fn stop_on_shutdown(&mut self, p: &Period) -> Result<(), RunError> {
        if self
            .held
            .is_some_and(|c| c.flags & control_flags::SHUTDOWN != 0)
        {
            let _ = self.ep.finish(p.k + 1, p.t);
            return Err(RunError::ControllerShutdown { k: p.k });
        }
        Ok(())
    }

    /// The plant steps of period `k`, each with the newest control if it is at most
    /// `max_stale` periods old, else the safe fallback; `true` when the fallback was
    /// applied in any of them.
    fn plant_steps(&mut self, p: &mut Period) -> Result<bool, RunError> {
        let (k, sub) = (p.k, self.pacing.sub);
        self.applied.iter_mut().for_each(|v| *v = 0.0);
        self.disturbance.iter_mut().for_each(|v| *v = 0.0);
        let mut fallback_now = false;
        for j in 0..sub {
            if j > 0 {
                let at = self.t0 + self.pacing.step.mul_f64((p.tick0 + j as u64) as f64);
                if k > 0 {
                    self.work.finish(&mut self.samples.stalls);
                }
                self.pace(at, k);
                self.take_late_control(p)?;
            }
            let usable = self
                .held
                .filter(|c| k.saturating_sub(c.seq) <= self.pacing.max_stale);
            match usable {
                Some(c) => {
                    for (d, &u) in self.tau.iter_mut().zip(c.u()) {
                        *d = u;
                    }
                }
                None => {
                    let (q, qd) = self.plant.state().split_at(self.tau.len());
                    self.law.torque(q, qd, &mut self.tau)?;
                    fallback_now = true;
                }
            }
            if let Err(source) = self.plant.advance(&self.tau, self.pacing.h) {
                let _ = self.ep.finish(k + 1, p.t);
                return Err(RunError::PlantStep { k, source });
            }
            let w = 1.0 / sub as f64;
            for (a, &u) in self.applied.iter_mut().zip(&self.tau) {
                *a += w * u;
            }
            for (a, &d) in self
                .disturbance
                .iter_mut()
                .zip(self.plant.applied_disturbance())
            {
                *a += w * d;
            }
        }
        Ok(fallback_now)
    }

    /// Between the plant steps of a period: a control that came after its deadline is
    /// taken (control `k` late: counted, and applied from here on).
    fn take_late_control(&mut self, p: &mut Period) -> Result<(), RunError> {
        let k = p.k;
        if let Some(c) = self.ep.take_control(k).map_err(ipc("plant"))?
            && self.held.is_none_or(|hc| hc.seq < c.seq)
        {
            if c.seq == k && !p.fresh {
                self.samples
                    .latency
                    .push(p.answers.elapsed().as_secs_f64() * 1e6);
                self.rep.late_controls += 1;
                p.fresh = true;
            }
            self.held = Some(c);
        }
        self.stop_on_shutdown(p)
    }

    /// Publishes the final state `x_K` and the end-of-run marker, and completes the
    /// report; a controller still lost at the end fails the role.
    fn end(mut self) -> Result<(), RunError> {
        let steps = self.pacing.steps;
        let t_end = steps as f64 * self.pacing.dt;
        let mut last = state_message(
            steps,
            t_end,
            self.plant.state(),
            &self.disturbance,
            self.plant.parameter_values(),
            true,
        )?
        .with_applied(&self.applied)
        .map_err(|source| RunError::Message {
            role: "plant",
            k: steps,
            source,
        })?;
        if self.fallback_prev {
            last.flags |= state_flags::FALLBACK_APPLIED;
        }
        self.ep.publish_state(&last).map_err(ipc("plant"))?;
        self.ep.finish(steps + 1, t_end).map_err(ipc("plant"))?;
        let stats = self.ep.stats();
        let rep = &mut *self.rep;
        rep.liveness_checks = stats.liveness_checks;
        rep.late_controls += stats.late_controls;
        rep.deadline_misses += stats.deadline_misses;
        rep.last_control_seq = self.held.map(|c| c.seq);
        if let Some(loss) = self.lost {
            return Err(RunError::ControllerLost {
                k: rep.controller_lost_at_step.unwrap_or(0),
                loss,
                last_control: rep.last_control_seq,
                first_fallback: rep.first_fallback_step,
                fallback: self.s.realtime.fallback.as_str(),
                steps,
            });
        }
        Ok(())
    }
}
