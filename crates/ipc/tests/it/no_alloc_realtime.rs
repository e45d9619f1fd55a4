//! No heap allocation on the plant's real-time exchange after setup: `publish_state`,
//! `poll_control` answered on time and `take_control` (the calls of
//! `feasible-runner`'s real-time plant loop), and the controller's `wait_state` and
//! `publish`, counted by a per-thread counting global allocator over 1000 steps, call by
//! call; and a missed deadline with the liveness check on its monitor thread.
//! (`no_alloc.rs` counts the lockstep calls.)
#![allow(clippy::unwrap_used)]

use std::time::{Duration, Instant};

use crate::common::*;
use feasible_ipc::{ControlPoll, PlantEndpoint, State};

/// How long the plant waits for each control: a deadline that a loaded CI machine meets
/// (the test is about allocations, not speed; a miss fails it with its own message).
const DEADLINE: Duration = Duration::from_secs(10);

#[test]
fn real_time_calls_do_not_allocate() {
    const STEPS: u64 = WARMUP + 1000;
    let spec = alloc_spec("alloc-rt");
    let controller = spawn_counting_echo(&spec, true);
    let mut plant = PlantEndpoint::create(&spec).unwrap();
    plant.wait_for_controller().unwrap();
    let q = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7];
    let qd = [0.0; 7];
    let (mut publish, mut poll, mut take) = (0u64, 0u64, 0u64);
    for k in 0..STEPS {
        let s = State::robot(k, k as f64 * 1e-3, &q, &qd).unwrap();
        let a = allocations();
        plant.publish_state(&s).unwrap();
        let b = allocations();
        let polled = plant.poll_control(k, Instant::now() + DEADLINE).unwrap();
        let c = allocations();
        // Nothing newer is there: the plant's per-plant-step check between controls.
        let taken = plant.take_control(k).unwrap();
        let d = allocations();
        match polled {
            ControlPoll::OnTime(control) => assert_eq!(control.seq, k),
            other => panic!("step {k}: control not in within {DEADLINE:?}: {other:?}"),
        }
        assert!(taken.is_none(), "step {k}: a second control for one state");
        if k >= WARMUP {
            publish += b - a;
            poll += c - b;
            take += d - c;
        }
    }
    plant.finish(STEPS, 0.0).unwrap();
    let (c_wait, c_publish) = controller.join().unwrap();
    eprintln!(
        "allocations over 1000 real-time steps: plant publish {publish}, poll {poll}, \
         take {take}, controller wait {c_wait}, controller publish {c_publish}"
    );
    assert_eq!((publish, poll, take, c_wait, c_publish), (0, 0, 0, 0, 0));
    assert_eq!(plant.stats().controls_on_time, STEPS);
}

#[test]
fn a_missed_deadline_does_not_allocate_with_the_liveness_monitor() {
    const STEPS: u64 = WARMUP + 200;
    let spec = alloc_spec("alloc-miss");
    // A controller that reads every state and never answers: every poll misses.
    let controller = spawn_counting_echo(&spec, false);
    let mut plant = PlantEndpoint::create(&spec).unwrap();
    plant.wait_for_controller().unwrap();
    plant
        .start_liveness_monitor(Duration::from_millis(1), || {})
        .unwrap();
    let q = [0.1; 7];
    let qd = [0.0; 7];
    let mut poll = 0u64;
    for k in 0..STEPS {
        let s = State::robot(k, k as f64 * 1e-3, &q, &qd).unwrap();
        plant.publish_state(&s).unwrap();
        let a = allocations();
        let polled = plant
            .poll_control(k, Instant::now() + Duration::from_millis(1))
            .unwrap();
        let b = allocations();
        // The controller is alive: a miss, never a loss.
        assert_eq!(polled, ControlPoll::Missed, "step {k}");
        if k >= WARMUP {
            poll += b - a;
        }
    }
    // The monitor runs at normal priority: on a loaded machine its first check may come
    // late, so wait for it, bounded below one timeout period of the controller
    // (common/mod.rs, alloc_spec: 2 s), after which it would check the plant's liveness.
    let until = Instant::now() + Duration::from_millis(1500);
    while plant.stats().liveness_checks == 0 && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(10));
    }
    plant.finish(STEPS, 0.0).unwrap();
    let (c_wait, _) = controller.join().unwrap();
    let stats = plant.stats();
    eprintln!(
        "allocations over 200 missed deadlines: plant poll {poll}, controller wait {c_wait}; \
         {} liveness checks on the monitor thread",
        stats.liveness_checks
    );
    assert_eq!(stats.deadline_misses, STEPS);
    // The monitor did check (its listing allocates, on its own thread, not counted here).
    assert!(stats.liveness_checks >= 1, "{stats:?}");
    assert_eq!((poll, c_wait), (0, 0));
}
