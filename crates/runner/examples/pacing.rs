//! How late the real-time plant's pacing wakes up, for several final-spin lengths: the
//! loop of `crates/runner/src/realtime.rs` (`wait_until(T0 + i h, spin)`, absolute
//! instants) at `h` = 1 ms with no work in between, and the lateness of each wake-up
//! against its instant (p50, p99, p99.9, max, µs).
//!
//! `cargo run --release -p feasible-runner --example pacing -- [SECONDS] [fifo] [CORE]`
//! (default 5 s per spin length, time-shared, not pinned; `fifo 0` takes SCHED_FIFO 80
//! on CPU 0 as the plant does with `[realtime] scheduling = "fifo"`). Figures in
//! BENCHMARKS.md; nothing is asserted.
//!
//! `... -- SECONDS fifo 0 work US`: with the plant's spin (150 µs) only, after each
//! wake-up a fixed, deterministic block of arithmetic (no system call, no memory
//! traffic), calibrated to about `US` µs, and the wall-clock and thread CPU time
//! (`CLOCK_THREAD_CPUTIME_ID`) of each block. The block does the same work every time,
//! so a block that takes milliseconds was not running (preempted, interrupted, or its
//! vCPU descheduled), and a CPU time of milliseconds means the kernel counted as ours
//! time that the hypervisor did not report as steal. The thread's page faults over the
//! run are printed too; a trailing `mlock` locks all memory first (`mlockall`), and a
//! trailing `busy` starts a `SCHED_IDLE` thread on the same CPU that spins whenever nothing
//! else runs there, so that the vCPU never halts between wake-ups.
#![allow(missing_docs)]

use std::time::{Duration, Instant};

use feasible_runner::os_sched::{RoleRequest, apply};
use feasible_runner::{LatencyUs, SPIN, wait_until};

fn thread_cpu() -> Duration {
    nix::time::clock_gettime(nix::time::ClockId::CLOCK_THREAD_CPUTIME_ID)
        .map(Duration::from)
        .unwrap_or(Duration::ZERO)
}

/// `n` rounds of a dependent floating-point recurrence (kept by `black_box`).
fn block(n: u64) -> f64 {
    let mut x = 0.5f64;
    for _ in 0..n {
        x = std::hint::black_box(x * 3.7 * (1.0 - x));
    }
    x
}

/// Rounds of [`block`] that take about `us` µs (the fastest of 200 trials of 1000).
fn calibrate(us: f64) -> u64 {
    let mut best = f64::INFINITY;
    for _ in 0..200 {
        let t = Instant::now();
        std::hint::black_box(block(1000));
        best = best.min(t.elapsed().as_secs_f64() * 1e6);
    }
    ((us / best) * 1000.0).max(1.0) as u64
}

/// Minor and major page faults of the calling thread (`/proc/thread-self/stat` fields 10
/// and 12).
fn faults() -> (u64, u64) {
    let stat = std::fs::read_to_string("/proc/thread-self/stat").unwrap_or_default();
    let rest: Vec<&str> = stat
        .rsplit_once(')')
        .map_or(vec![], |(_, r)| r.split_whitespace().collect());
    let at = |i: usize| rest.get(i).and_then(|v| v.parse().ok()).unwrap_or(0);
    // `rest` starts at field 3.
    (at(7), at(9))
}

fn work_mode(seconds: f64, us: f64) {
    let rounds = calibrate(us);
    let f0 = faults();
    let h = Duration::from_millis(1);
    let steps = (seconds * 1e3) as u64;
    let (mut late, mut wall, mut cpu) = (
        Vec::with_capacity(steps as usize),
        Vec::with_capacity(steps as usize),
        Vec::with_capacity(steps as usize),
    );
    let t0 = Instant::now() + h;
    for i in 0..steps {
        let at = t0 + h.mul_f64(i as f64);
        wait_until(at, SPIN);
        late.push(Instant::now().saturating_duration_since(at).as_secs_f64() * 1e6);
        let (w, c) = (Instant::now(), thread_cpu());
        std::hint::black_box(block(rounds));
        cpu.push(thread_cpu().saturating_sub(c).as_secs_f64() * 1e6);
        wall.push(w.elapsed().as_secs_f64() * 1e6);
    }
    let f1 = faults();
    println!(
        "fixed block of {rounds} rounds (~{us} us), spin {} us; page faults minor {} major {}",
        SPIN.as_micros(),
        f1.0 - f0.0,
        f1.1 - f0.1
    );
    println!("what          p50_us   p99_us  p999_us   max_us  samples");
    for (name, v) in [
        ("wake-up", &mut late),
        ("block wall", &mut wall),
        ("block cpu", &mut cpu),
    ] {
        let l = LatencyUs::of(v);
        println!(
            "{name:<11} {:>8.1} {:>8.1} {:>8.1} {:>8.1} {:>8}",
            l.p50, l.p99, l.p999, l.max, l.samples
        );
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let seconds: f64 = args.first().and_then(|s| s.parse().ok()).unwrap_or(5.0);
    let fifo = args.get(1).is_some_and(|s| s == "fifo");
    let core: Option<usize> = args.get(2).and_then(|s| s.parse().ok());
    let got = apply(&RoleRequest {
        fifo: fifo.then_some(80),
        nice: None,
        core,
    });
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    if args.iter().any(|a| a == "busy") {
        let flag = std::sync::Arc::clone(&stop);
        let on = core;
        std::thread::spawn(move || {
            use thread_priority::{
                NormalThreadSchedulePolicy, ThreadPriority, ThreadSchedulePolicy,
                set_thread_priority_and_policy, thread_native_id,
            };
            let r = set_thread_priority_and_policy(
                thread_native_id(),
                ThreadPriority::Min,
                ThreadSchedulePolicy::Normal(NormalThreadSchedulePolicy::Idle),
            );
            if let Some(c) = on {
                let mut set = nix::sched::CpuSet::new();
                let _ = set.set(c);
                let _ = nix::sched::sched_setaffinity(nix::unistd::Pid::from_raw(0), &set);
            }
            println!("busy thread: SCHED_IDLE {r:?}");
            while !flag.load(std::sync::atomic::Ordering::Relaxed) {
                std::hint::spin_loop();
            }
        });
    }
    if args.iter().any(|a| a == "mlock") {
        use nix::sys::mman::{MlockAllFlags, mlockall};
        let r = mlockall(MlockAllFlags::MCL_CURRENT | MlockAllFlags::MCL_FUTURE);
        println!("mlockall: {r:?}");
    }
    if args.get(3).is_some_and(|s| s == "work") {
        let us: f64 = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(50.0);
        println!("scheduling: {got}; {seconds} s, h = 1 ms");
        work_mode(seconds, us);
        return;
    }
    println!("scheduling: {got}; {seconds} s per spin length, h = 1 ms");
    println!("spin_us   p50_us   p99_us  p999_us   max_us  samples");
    let h = Duration::from_millis(1);
    let steps = (seconds * 1e3) as u64;
    for spin_us in [0u64, 20, 50, 100, 150, 300, 600, 900] {
        let spin = Duration::from_micros(spin_us);
        let mut late = Vec::with_capacity(steps as usize);
        let t0 = Instant::now() + h;
        for i in 0..steps {
            let at = t0 + h.mul_f64(i as f64);
            wait_until(at, spin);
            late.push(Instant::now().saturating_duration_since(at).as_secs_f64() * 1e6);
        }
        let l = LatencyUs::of(&mut late);
        println!(
            "{spin_us:>7} {:>8.1} {:>8.1} {:>8.1} {:>8.1} {:>8}",
            l.p50, l.p99, l.p999, l.max, l.samples
        );
    }
}
