//! OS scheduling of the roles of a real-time run (`[realtime] scheduling`).
//!
//! Each role process calls [`apply_role_scheduling`] at start-up, before it starts any
//! thread (threads inherit the policy, the priority, the nice value and the CPU mask):
//!
//! * the plant: `SCHED_FIFO` at `plant_priority` (with `scheduling = "fifo"`), pinned to
//!   `plant_core`;
//! * the controller: `SCHED_FIFO` at `controller_priority`, pinned to `controller_core`;
//! * the recorder: time-shared, niced by `recorder_nice`, pinned to `recorder_core`
//!   (default: `controller_core`).
//!
//! A request the OS refuses (no `CAP_SYS_NICE`, a CPU this machine does not have) is not
//! an error: the role runs with what it has, and the description says what was asked
//! and refused, e.g. `normal (fifo:80 refused: EPERM) core 0`. The description is read
//! back from the OS after the calls ([`current_scheduling`]), so it states what the role
//! actually got. The roles write theirs to [`scheduling_report_path`]; the plant collects
//! the three into its [`crate::PlantReport`] (`scheduling`), which goes into the summary.
//!
//! Safety of `SCHED_FIFO`: a FIFO thread that never blocks would own its core. The plant
//! sleeps to every step (it spins only for the last [`crate::realtime`] spin of each
//! wait) and the controller blocks on its state stream; a plant that cannot keep up
//! demotes itself ([`demote_to_normal`]). Linux's RT throttling
//! (`/proc/sys/kernel/sched_rt_runtime_us`, 950000 by default) leaves the rest 5% anyway.
//!
//! All calls go through safe wrappers (`thread-priority` for the policy and the nice
//! value, `nix` for the CPU mask); `unsafe` stays denied in this workspace.

use std::collections::BTreeMap;
use std::path::PathBuf;

use feasible_ipc::Role;
use feasible_scenario::{SchedPolicy, SchedulingSpec};
use nix::sched::{CpuSet, sched_getaffinity, sched_setaffinity};
use nix::unistd::Pid;
use thread_priority::{
    NormalThreadSchedulePolicy, RealtimeThreadSchedulePolicy, ThreadPriority, ThreadPriorityValue,
    ThreadSchedulePolicy, set_thread_priority_and_policy, thread_native_id,
    thread_schedule_policy_param,
};

/// What one role asks of the OS.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RoleRequest {
    /// `SCHED_FIFO` at this priority (`None`: time-shared).
    pub fifo: Option<u8>,
    /// Nice value (`None`: unchanged).
    pub nice: Option<i32>,
    /// The CPU to pin to (`None`: not pinned).
    pub core: Option<usize>,
}

impl RoleRequest {
    /// What `spec` asks for `role` (see the module docs).
    pub fn of(spec: &SchedulingSpec, role: Role) -> RoleRequest {
        let fifo = |p: u8| (spec.policy == SchedPolicy::Fifo).then_some(p);
        match role {
            Role::Plant => RoleRequest {
                fifo: fifo(spec.plant_priority),
                nice: None,
                core: spec.plant_core,
            },
            Role::Controller => RoleRequest {
                fifo: fifo(spec.controller_priority),
                nice: None,
                core: spec.controller_core,
            },
            Role::Recorder => RoleRequest {
                fifo: None,
                nice: spec.recorder_nice,
                core: spec.recorder_core.or(spec.controller_core),
            },
        }
    }

    /// Whether it asks for anything (else nothing is changed).
    pub fn is_default(&self) -> bool {
        self.fifo.is_none() && self.nice.is_none() && self.core.is_none()
    }
}

/// The short name of an OS error code (`EPERM`), or the number.
fn errno_name(code: i32) -> String {
    format!("{:?}", nix::errno::Errno::from_raw(code))
}

fn thread_priority_error(e: &thread_priority::Error) -> String {
    match e {
        thread_priority::Error::OS(code) => errno_name(*code),
        other => other.to_string(),
    }
}

/// Puts the calling thread under `SCHED_FIFO` at `priority` (1..=99).
fn set_fifo(priority: u8) -> Result<(), String> {
    let value = ThreadPriorityValue::try_from(priority)?;
    set_thread_priority_and_policy(
        thread_native_id(),
        ThreadPriority::Crossplatform(value),
        ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
    )
    .map_err(|e| thread_priority_error(&e))
}

/// The `thread-priority` value that it maps to the nice value `nice` for a time-shared
/// thread (it maps `p` in 0..=99 to `trunc(39 (1 - p/99)) - 20`).
fn crossplatform_for_nice(nice: i32) -> Option<ThreadPriorityValue> {
    (0u8..=99)
        .find(|&p| ((39.0f32 * (1.0 - f32::from(p) / 99.0)) as i32) - 20 == nice)
        .and_then(|p| ThreadPriorityValue::try_from(p).ok())
}

/// Puts the calling thread back under `SCHED_OTHER`, at nice `nice`.
fn set_normal(nice: i32) -> Result<(), String> {
    let value =
        crossplatform_for_nice(nice).ok_or_else(|| format!("nice {nice} is outside -20..=19"))?;
    set_thread_priority_and_policy(
        thread_native_id(),
        ThreadPriority::Crossplatform(value),
        ThreadSchedulePolicy::Normal(NormalThreadSchedulePolicy::Other),
    )
    .map_err(|e| thread_priority_error(&e))
}

/// Pins the calling thread to CPU `core`.
fn pin(core: usize) -> Result<(), String> {
    let mut set = CpuSet::new();
    set.set(core).map_err(|e| format!("{e:?}"))?;
    sched_setaffinity(Pid::from_raw(0), &set).map_err(|e| format!("{e:?}"))
}

/// The nice value of the calling thread (`/proc/thread-self/stat`, field 19).
fn current_nice() -> Option<i32> {
    let stat = std::fs::read_to_string("/proc/thread-self/stat").ok()?;
    // Fields after the command name, which is in parentheses and may contain spaces.
    let rest = stat.rsplit_once(')')?.1;
    // `rest` starts at field 3 (state); nice is field 19.
    rest.split_whitespace().nth(16)?.parse().ok()
}

/// What the calling thread has now, read back from the OS: `fifo:P` or `normal`, then
/// `nice N` when it is not 0, then `core C` when pinned to one CPU (`cores A,B,..` when
/// pinned to several but not all).
pub fn current_scheduling() -> String {
    let mut out = match thread_schedule_policy_param(thread_native_id()) {
        Ok((ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo), p)) => {
            format!("fifo:{}", p.sched_priority)
        }
        Ok((ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::RoundRobin), p)) => {
            format!("rr:{}", p.sched_priority)
        }
        Ok((ThreadSchedulePolicy::Realtime(_), _)) => "realtime".to_owned(),
        Ok((ThreadSchedulePolicy::Normal(NormalThreadSchedulePolicy::Other), _)) => {
            "normal".to_owned()
        }
        Ok((ThreadSchedulePolicy::Normal(NormalThreadSchedulePolicy::Batch), _)) => {
            "batch".to_owned()
        }
        Ok((ThreadSchedulePolicy::Normal(NormalThreadSchedulePolicy::Idle), _)) => {
            "idle".to_owned()
        }
        Err(e) => format!("unknown ({})", thread_priority_error(&e)),
    };
    if out == "normal"
        && let Some(n) = current_nice().filter(|&n| n != 0)
    {
        out.push_str(&format!(" nice {n}"));
    }
    if let Some(cores) = pinned_cores() {
        match cores.as_slice() {
            [one] => out.push_str(&format!(" core {one}")),
            many => {
                let list: Vec<String> = many.iter().map(usize::to_string).collect();
                out.push_str(&format!(" cores {}", list.join(",")));
            }
        }
    }
    out
}

/// The online CPUs (`/sys/devices/system/cpu/online`, e.g. `0-1` or `0,2-3`).
fn online_cpus() -> Option<Vec<usize>> {
    let text = std::fs::read_to_string("/sys/devices/system/cpu/online").ok()?;
    let mut out = Vec::new();
    for part in text.trim().split(',').filter(|p| !p.is_empty()) {
        match part.split_once('-') {
            Some((a, b)) => out.extend(a.parse::<usize>().ok()?..=b.parse::<usize>().ok()?),
            None => out.push(part.parse().ok()?),
        }
    }
    Some(out)
}

/// The CPUs of the calling thread's mask, when it excludes some online CPU.
pub(crate) fn pinned_cores() -> Option<Vec<usize>> {
    let set = sched_getaffinity(Pid::from_raw(0)).ok()?;
    let cores: Vec<usize> = (0..CpuSet::count())
        .filter(|&c| set.is_set(c).unwrap_or(false))
        .collect();
    let online = online_cpus()?;
    online.iter().any(|c| !cores.contains(c)).then_some(cores)
}

/// Whether the calling thread runs under `SCHED_FIFO`.
pub fn is_fifo() -> bool {
    matches!(
        thread_schedule_policy_param(thread_native_id()),
        Ok((
            ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
            _
        ))
    )
}

/// Applies `request` to the calling thread (call it before starting threads) and
/// describes the outcome: [`current_scheduling`] read back afterwards, followed by
/// `(… refused: ERRNO)` for each part the OS refused. Never fails: a refused part leaves
/// the thread as it was in that respect.
pub fn apply(request: &RoleRequest) -> String {
    let mut refused: Vec<String> = Vec::new();
    if let Some(p) = request.fifo
        && let Err(e) = set_fifo(p)
    {
        refused.push(format!("fifo:{p} refused: {e}"));
    }
    if let Some(n) = request.nice
        && let Err(e) = set_normal(n)
    {
        refused.push(format!("nice {n} refused: {e}"));
    }
    if let Some(c) = request.core
        && let Err(e) = pin(c)
    {
        refused.push(format!("core {c} refused: {e}"));
    }
    let mut out = current_scheduling();
    for r in refused {
        out.push_str(&format!(" ({r})"));
    }
    out
}

/// Drops the calling thread from `SCHED_FIFO` to time sharing (nice 0), keeping its CPU
/// mask: what the plant does when it cannot keep up, so that a FIFO thread never holds
/// its core for long.
pub fn demote_to_normal() -> Result<(), String> {
    set_normal(0)
}

/// Makes the calling thread a background helper of a real-time role: time-shared at
/// nice 10 and allowed on every online CPU except `avoid` (the role's own; all online
/// CPUs when that would leave none). Best effort: a refused call leaves that part as it
/// was.
pub fn background_thread(avoid: Option<&[usize]>) {
    let _ = set_normal(10);
    let Some(online) = online_cpus() else {
        return;
    };
    let mut allowed: Vec<usize> = online
        .iter()
        .copied()
        .filter(|c| avoid.is_none_or(|a| !a.contains(c)))
        .collect();
    if allowed.is_empty() {
        allowed = online;
    }
    let mut set = CpuSet::new();
    for c in allowed {
        let _ = set.set(c);
    }
    let _ = sched_setaffinity(Pid::from_raw(0), &set);
}

/// Where role `role` of run `run_id` writes its scheduling description (temp folder).
pub fn scheduling_report_path(run_id: &str, role: Role) -> PathBuf {
    std::env::temp_dir().join(format!("feasible-sched-{run_id}-{}.txt", role.as_str()))
}

/// Environment variable that overrides the policy of `[realtime] scheduling` for one
/// run (`normal` or `fifo`; cores, priorities and nice value stay as declared), so that
/// the same scenario can be measured both ways. The description then ends with
/// `(FEASIBLE_SCHEDULING=…)`.
pub const SCHEDULING_ENV: &str = "FEASIBLE_SCHEDULING";

/// `spec` with the policy named by [`SCHEDULING_ENV`], if set; an unknown value is ignored
/// with a message.
fn with_env_override(spec: &SchedulingSpec) -> (SchedulingSpec, Option<String>) {
    let Ok(value) = std::env::var(SCHEDULING_ENV) else {
        return (*spec, None);
    };
    let policy = match value.as_str() {
        "normal" => SchedPolicy::Normal,
        "fifo" => SchedPolicy::Fifo,
        other => {
            eprintln!("sim-loop: {SCHEDULING_ENV}={other} ignored (it takes `normal` or `fifo`)");
            return (*spec, None);
        }
    };
    let mut out = *spec;
    out.policy = policy;
    (out, Some(value))
}

/// The role start-up call of a real-time run: applies the scenario's request for `role`
/// (policy overridden by [`SCHEDULING_ENV`] if set) to the calling thread ([`apply`]),
/// writes the description to [`scheduling_report_path`] (best effort) and returns it.
/// With nothing requested it changes nothing and only describes.
pub fn apply_role_scheduling(spec: &SchedulingSpec, run_id: &str, role: Role) -> String {
    let (spec, overridden) = with_env_override(spec);
    let request = RoleRequest::of(&spec, role);
    let mut text = if request.is_default() {
        current_scheduling()
    } else {
        apply(&request)
    };
    if let Some(v) = overridden {
        text.push_str(&format!(" ({SCHEDULING_ENV}={v})"));
    }
    let _ = std::fs::write(scheduling_report_path(run_id, role), &text);
    text
}

/// The descriptions the roles of `run_id` wrote, by role name, removing the files.
/// A role that wrote none is absent.
pub fn collect_role_scheduling(run_id: &str) -> BTreeMap<String, String> {
    let mut out = BTreeMap::new();
    for role in [Role::Plant, Role::Controller, Role::Recorder] {
        let path = scheduling_report_path(run_id, role);
        if let Ok(text) = std::fs::read_to_string(&path) {
            out.insert(role.as_str().to_owned(), text.trim().to_owned());
            let _ = std::fs::remove_file(&path);
        }
    }
    out
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    /// Runs `f` on a fresh thread, so the test harness's threads keep their scheduling.
    fn on_thread<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> T {
        std::thread::spawn(f).join().unwrap()
    }

    #[test]
    fn the_nice_mapping_inverts_thread_priority_s_formula() {
        // thread-priority maps p to trunc(39 (1 - p/99)) - 20: p = 0 is nice 19, p = 99
        // is nice -20; every nice value in between has a p.
        for nice in -20..=19 {
            let p = crossplatform_for_nice(nice).unwrap();
            let back = ((39.0f32 * (1.0 - f32::from(*p) / 99.0)) as i32) - 20;
            assert_eq!(back, nice);
        }
        assert!(crossplatform_for_nice(20).is_none());
        assert!(crossplatform_for_nice(-21).is_none());
    }

    #[test]
    fn requests_follow_the_roles() {
        let spec = SchedulingSpec {
            policy: SchedPolicy::Fifo,
            plant_core: Some(0),
            controller_core: Some(1),
            plant_priority: 80,
            controller_priority: 70,
            recorder_nice: Some(10),
            recorder_core: None,
        };
        assert_eq!(
            RoleRequest::of(&spec, Role::Plant),
            RoleRequest {
                fifo: Some(80),
                nice: None,
                core: Some(0)
            }
        );
        assert_eq!(
            RoleRequest::of(&spec, Role::Controller),
            RoleRequest {
                fifo: Some(70),
                nice: None,
                core: Some(1)
            }
        );
        // The recorder is never FIFO and shares the controller's core unless it has one.
        assert_eq!(
            RoleRequest::of(&spec, Role::Recorder),
            RoleRequest {
                fifo: None,
                nice: Some(10),
                core: Some(1)
            }
        );
        let own = SchedulingSpec {
            recorder_core: Some(0),
            ..spec
        };
        assert_eq!(RoleRequest::of(&own, Role::Recorder).core, Some(0));
        let normal = SchedulingSpec {
            policy: SchedPolicy::Normal,
            ..spec
        };
        assert_eq!(RoleRequest::of(&normal, Role::Plant).fifo, None);
        assert!(RoleRequest::of(&SchedulingSpec::default(), Role::Plant).is_default());
    }

    #[test]
    fn a_cpu_the_machine_lacks_is_refused_and_the_mask_kept() {
        // CPU 1023 is the last one a CpuSet can name; no 2-core test machine has it, so
        // the kernel answers EINVAL (no allowed CPU in the mask) and nothing changes.
        let (text, before, after) = on_thread(|| {
            let before = pinned_cores();
            let text = apply(&RoleRequest {
                fifo: None,
                nice: None,
                core: Some(1023),
            });
            (text, before, pinned_cores())
        });
        assert_eq!(before, after);
        assert!(text.contains("(core 1023 refused: EINVAL)"), "{text}");
    }

    #[test]
    fn pinning_to_an_allowed_cpu_is_read_back() {
        let (text, cores) = on_thread(|| {
            let set = sched_getaffinity(Pid::from_raw(0)).unwrap();
            let first = (0..CpuSet::count())
                .find(|&c| set.is_set(c).unwrap_or(false))
                .unwrap();
            let text = apply(&RoleRequest {
                fifo: None,
                nice: None,
                core: Some(first),
            });
            (text, (first, pinned_cores()))
        });
        let (first, pinned) = cores;
        // On a 1-CPU machine a mask of that CPU is "all CPUs" and is not shown.
        if online_cpus().is_some_and(|c| c.len() > 1) {
            assert_eq!(pinned, Some(vec![first]));
            assert!(text.ends_with(&format!("core {first}")), "{text}");
        }
        assert!(!text.contains("refused"), "{text}");
    }

    #[test]
    fn fifo_is_granted_or_refused_and_the_text_says_which() {
        // Root (or CAP_SYS_NICE) gets FIFO; others EPERM. Either way the description
        // must match what the OS reports for the thread. The thread only sleeps.
        let (text, fifo) = on_thread(|| {
            let text = apply(&RoleRequest {
                fifo: Some(10),
                nice: None,
                core: None,
            });
            let fifo = is_fifo();
            // Back to time sharing before the thread ends (also tests the demotion).
            if fifo {
                demote_to_normal().unwrap();
                assert!(!is_fifo());
            }
            (text, fifo)
        });
        if fifo {
            assert!(text.starts_with("fifo:10"), "{text}");
        } else {
            assert!(
                text.starts_with("normal") && text.contains("(fifo:10 refused: "),
                "{text}"
            );
        }
    }

    #[test]
    fn nice_is_applied_and_read_back() {
        // Raising the nice value to the top needs no privilege.
        let text = on_thread(|| {
            apply(&RoleRequest {
                fifo: None,
                nice: Some(19),
                core: None,
            })
        });
        assert!(text.starts_with("normal nice 19"), "{text}");
    }

    #[test]
    fn reports_round_trip_through_their_files() {
        let run = format!("sched-test-{}", std::process::id());
        let spec = SchedulingSpec::default();
        let r = run.clone();
        let text = on_thread(move || apply_role_scheduling(&spec, &r, Role::Controller));
        let got = collect_role_scheduling(&run);
        assert_eq!(got.get("controller"), Some(&text));
        assert_eq!(got.len(), 1);
        assert!(!scheduling_report_path(&run, Role::Controller).exists());
    }
}
