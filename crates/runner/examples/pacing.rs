//! How late the real-time plant's pacing wakes up, for several final-spin lengths: the
//! loop of `crates/runner/src/realtime.rs` (`wait_until(T0 + i h, spin)`, absolute
//! instants) at `h` = 1 ms with no work in between, and the lateness of each wake-up
//! against its instant (p50, p99, p99.9, max, µs).
//!
//! `cargo run --release -p feasible-runner --example pacing -- [SECONDS] [fifo] [CORE]`
//! (default 5 s per spin length, time-shared, not pinned; `fifo 0` takes SCHED_FIFO 80
//! on CPU 0 as the plant does with `[realtime] scheduling = "fifo"`). Figures in
//! BENCHMARKS.md; nothing is asserted.
#![allow(missing_docs)]

use std::time::{Duration, Instant};

use feasible_runner::os_sched::{RoleRequest, apply};
use feasible_runner::{LatencyUs, wait_until};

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
    println!("scheduling: {got}; {seconds} s per spin length, h = 1 ms");
    println!("spin_us   p50_us   p99_us  p999_us   max_us  samples");
    let h = Duration::from_millis(1);
    let steps = (seconds * 1e3) as u64;
    for spin_us in [0u64, 20, 50, 100, 150, 300] {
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
