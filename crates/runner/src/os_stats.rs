//! What the OS and the hypervisor took from the real-time plant: read at the
//! start and the end of the run, so that a stall can be told apart from our own code.
//!
//! * **Steal** (`/proc/stat`, the `steal` column of the plant's CPUs): time the
//!   hypervisor ran something else while this guest's vCPU wanted to run.
//! * **Run-queue wait** (`/proc/thread-self/schedstat`, second field): time the plant
//!   thread was runnable but another task of this guest had its CPU.
//! * **Context switches** (`/proc/thread-self/status`): involuntary ones are
//!   preemptions of the plant thread inside the guest; voluntary ones are its sleeps and
//!   blocking waits.
//! * **Load** (`/proc/loadavg`, 1 minute).
//!
//! Reading allocates and takes tens of microseconds: done twice per run, outside the
//! timed loop. Every figure is `None` where the file is missing or unreadable.

use serde::{Deserialize, Serialize};

/// One reading (see the module docs).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct OsSample {
    /// Steal of the selected CPUs, clock ticks.
    steal_ticks: Option<u64>,
    /// Steal of all CPUs, clock ticks.
    machine_steal_ticks: Option<u64>,
    /// Run-queue wait of the calling thread, ns.
    runqueue_ns: Option<u64>,
    /// On-CPU time of the calling thread, ns.
    oncpu_ns: Option<u64>,
    voluntary: Option<u64>,
    involuntary: Option<u64>,
    load_1min: Option<f64>,
}

/// The difference of two readings, as reported in the plant report and the summary.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct OsStats {
    /// CPUs whose steal is counted in `steal_ms`: the plant's (`"0"`, `"0,1"`) or `"all"`.
    pub steal_cpus: String,
    /// Steal time of those CPUs over the run, ms (summed over the CPUs).
    pub steal_ms: Option<f64>,
    /// Steal time of all CPUs over the run, ms (summed over the CPUs).
    pub machine_steal_ms: Option<f64>,
    /// Time the plant thread was runnable but waited for its CPU inside the guest, ms.
    pub runqueue_wait_ms: Option<f64>,
    /// CPU time of the plant thread over the run, ms.
    pub plant_cpu_ms: Option<f64>,
    /// Preemptions of the plant thread (involuntary context switches).
    pub involuntary_switches: Option<u64>,
    /// Sleeps and blocking waits of the plant thread (voluntary context switches).
    pub voluntary_switches: Option<u64>,
    /// 1-minute load average at the start and at the end of the run.
    pub load_1min: [Option<f64>; 2],
}

/// Clock ticks per second of `/proc/stat` (`USER_HZ`; 100 on every Linux ABI that
/// exposes it to user space).
const USER_HZ: f64 = 100.0;

impl OsSample {
    /// Reads the figures now, for the calling thread and the CPUs `cpus` (`None`: all).
    pub fn now(cpus: Option<&[usize]>) -> OsSample {
        let stat = std::fs::read_to_string("/proc/stat").ok();
        let sched = std::fs::read_to_string("/proc/thread-self/schedstat").ok();
        let status = std::fs::read_to_string("/proc/thread-self/status").ok();
        let load = std::fs::read_to_string("/proc/loadavg").ok();
        let field = |name: &str| {
            status.as_deref().and_then(|s| {
                s.lines()
                    .find_map(|l| l.strip_prefix(name))
                    .and_then(|v| v.trim().parse().ok())
            })
        };
        let sched_field = |i: usize| {
            sched
                .as_deref()
                .and_then(|s| s.split_whitespace().nth(i))
                .and_then(|v| v.parse().ok())
        };
        OsSample {
            steal_ticks: stat.as_deref().and_then(|s| steal_of(s, cpus)),
            machine_steal_ticks: stat.as_deref().and_then(|s| steal_of(s, None)),
            oncpu_ns: sched_field(0),
            runqueue_ns: sched_field(1),
            voluntary: field("voluntary_ctxt_switches:"),
            involuntary: field("nonvoluntary_ctxt_switches:"),
            load_1min: load
                .as_deref()
                .and_then(|s| s.split_whitespace().next())
                .and_then(|v| v.parse().ok()),
        }
    }

    /// What happened between `start` and `self` (`cpus` describes the selection).
    pub fn since(&self, start: &OsSample, cpus: String) -> OsStats {
        let diff = |a: Option<u64>, b: Option<u64>| a?.checked_sub(b?);
        let ticks_ms = |t: Option<u64>| t.map(|t| t as f64 * 1e3 / USER_HZ);
        let ns_ms = |t: Option<u64>| t.map(|t| t as f64 / 1e6);
        OsStats {
            steal_cpus: cpus,
            steal_ms: ticks_ms(diff(self.steal_ticks, start.steal_ticks)),
            machine_steal_ms: ticks_ms(diff(self.machine_steal_ticks, start.machine_steal_ticks)),
            runqueue_wait_ms: ns_ms(diff(self.runqueue_ns, start.runqueue_ns)),
            plant_cpu_ms: ns_ms(diff(self.oncpu_ns, start.oncpu_ns)),
            involuntary_switches: diff(self.involuntary, start.involuntary),
            voluntary_switches: diff(self.voluntary, start.voluntary),
            load_1min: [start.load_1min, self.load_1min],
        }
    }
}

/// The summed `steal` column (the 8th value) of the `cpuN` lines of `/proc/stat` for
/// `cpus` (`None`: the aggregate `cpu` line).
fn steal_of(stat: &str, cpus: Option<&[usize]>) -> Option<u64> {
    let steal = |line: &str| line.split_whitespace().nth(8)?.parse::<u64>().ok();
    match cpus {
        None => stat
            .lines()
            .find(|l| l.split_whitespace().next() == Some("cpu"))
            .and_then(steal),
        Some(cpus) => {
            let mut sum = 0u64;
            for &c in cpus {
                let name = format!("cpu{c}");
                let line = stat
                    .lines()
                    .find(|l| l.split_whitespace().next() == Some(name.as_str()))?;
                sum += steal(line)?;
            }
            Some(sum)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const STAT: &str = "cpu  3175120 1897673 375840 692200 13486 0 27746 31588 0 0\n\
                        cpu0 1592673 945494 175144 360506 4454 0 12031 15586 0 0\n\
                        cpu1 1582446 952179 200696 331694 9032 0 15715 16001 0 0\n\
                        intr 1 2 3\n";

    #[test]
    fn steal_is_the_eighth_value_of_the_selected_cpu_lines() {
        // The column order of proc(5): user nice system idle iowait irq softirq steal.
        assert_eq!(steal_of(STAT, None), Some(31588));
        assert_eq!(steal_of(STAT, Some(&[0])), Some(15586));
        assert_eq!(steal_of(STAT, Some(&[0, 1])), Some(15586 + 16001));
        // A CPU that is not listed: no figure rather than a wrong one.
        assert_eq!(steal_of(STAT, Some(&[2])), None);
    }

    #[test]
    fn differences_are_converted_to_milliseconds() {
        let start = OsSample {
            steal_ticks: Some(100),
            machine_steal_ticks: Some(300),
            runqueue_ns: Some(1_000_000),
            oncpu_ns: Some(0),
            voluntary: Some(5),
            involuntary: Some(2),
            load_1min: Some(0.5),
        };
        let end = OsSample {
            steal_ticks: Some(180),
            machine_steal_ticks: Some(500),
            runqueue_ns: Some(3_500_000),
            oncpu_ns: Some(7_000_000),
            voluntary: Some(65),
            involuntary: Some(2),
            load_1min: Some(1.5),
        };
        let d = end.since(&start, "0".into());
        // 80 ticks at USER_HZ = 100 are 800 ms; 200 ticks 2000 ms.
        assert_eq!(d.steal_ms, Some(800.0));
        assert_eq!(d.machine_steal_ms, Some(2000.0));
        assert_eq!(d.runqueue_wait_ms, Some(2.5));
        assert_eq!(d.plant_cpu_ms, Some(7.0));
        assert_eq!(d.voluntary_switches, Some(60));
        assert_eq!(d.involuntary_switches, Some(0));
        assert_eq!(d.load_1min, [Some(0.5), Some(1.5)]);
        // A counter that went backwards (a reset) gives no figure.
        let back = start.since(&end, "0".into());
        assert_eq!(back.steal_ms, None);
    }

    #[test]
    fn the_calling_thread_s_counters_are_read_on_linux() {
        let a = OsSample::now(None);
        std::thread::sleep(std::time::Duration::from_millis(2));
        let b = OsSample::now(None);
        let d = b.since(&a, "all".into());
        if std::path::Path::new("/proc/thread-self/status").exists() {
            // The sleep is a voluntary switch of this thread: at least one.
            assert!(d.voluntary_switches.is_some_and(|v| v >= 1), "{d:?}");
        }
    }
}
