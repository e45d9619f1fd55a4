//! No heap allocation on the per-step exchange after setup, counted by a per-thread
//! counting global allocator over 1000 lockstep round trips, call by call.
#![allow(clippy::unwrap_used)]

use crate::common::*;
use feasible_ipc::{ControllerEndpoint, PlantEndpoint, State, TargetSender};

#[test]
fn per_step_calls_do_not_allocate() {
    const STEPS: u64 = WARMUP + 1000;
    let spec = alloc_spec("alloc");
    let controller = spawn_counting_echo(&spec, true);
    let mut plant = PlantEndpoint::create(&spec).unwrap();
    let (mut publish, mut wait) = (0u64, 0u64);
    for k in 0..STEPS {
        let s = State::model(k, k as f64, &[k as f64, 2.0, 3.0]).unwrap();
        let a = allocations();
        plant.publish_state(&s).unwrap();
        let b = allocations();
        let c = plant.wait_control(k).unwrap();
        if k >= WARMUP {
            publish += b - a;
            wait += allocations() - b;
        }
        assert_eq!(c.seq, k);
    }
    plant.finish(STEPS, 0.0).unwrap();
    let (c_wait, c_publish) = controller.join().unwrap();
    eprintln!(
        "allocations over 1000 steps: plant publish {publish}, plant wait {wait}, \
         controller wait {c_wait}, controller publish {c_publish}"
    );
    assert_eq!((publish, wait, c_wait, c_publish), (0, 0, 0, 0));
}

#[test]
fn polling_the_target_board_does_not_allocate() {
    let spec = alloc_spec("alloc-target");
    let mut ctrl = ControllerEndpoint::create(&spec).unwrap();
    ctrl.accept_targets(2).unwrap();
    let mut sender = TargetSender::connect(&spec).unwrap().expect("board open");
    let (mut polls, mut taken) = (0u64, 0u64);
    for k in 0..1000u64 {
        // A new request every 100 polls: the poll that takes it is counted too.
        if k % 100 == 0 {
            sender.send(&[k as f64, -(k as f64)]).unwrap();
        }
        let a = allocations();
        let request = ctrl.poll_target();
        polls += allocations() - a;
        if let Some(r) = request {
            assert_eq!(r.q(), &[k as f64, -(k as f64)]);
            taken += 1;
        }
    }
    assert_eq!(taken, 10);
    assert_eq!(polls, 0, "allocations over 1000 polls");
}
