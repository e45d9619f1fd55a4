//! Endpoint behaviour with the roles on threads of one process (same shared-memory path
//! as between processes; quicker to set up and to script precisely).
#![allow(clippy::unwrap_used)]

use std::time::{Duration, Instant};

use crate::common::*;
use feasible_bench::ipc::{echo_reply, measure_round_trips, run_echo_controller};
use feasible_ipc::{
    Control, ControlPoll, ControllerEndpoint, IpcError, PeerLoss, PlantEndpoint, Record,
    RecorderEndpoint, RecorderStatus, Role, RunSpec, State, StateEvent, Timeouts, control_flags,
    run_residue,
};

fn spawn_echo(spec: &RunSpec) -> std::thread::JoinHandle<Result<u64, IpcError>> {
    let spec = spec.clone();
    std::thread::spawn(move || {
        let mut endpoint = ControllerEndpoint::create(&spec)?;
        run_echo_controller(&mut endpoint)
    })
}

#[test]
fn real_time_poll_counts_misses_and_late_controls() {
    let spec = test_spec("rt");
    // A controller one step behind: it answers step k-1 only after it has seen state k,
    // so by construction no control can be on time, whatever the timing.
    let c_spec = spec.clone();
    let controller = std::thread::spawn(move || {
        let mut endpoint = ControllerEndpoint::create(&c_spec).unwrap();
        loop {
            match endpoint.wait_state().unwrap() {
                StateEvent::Step(s) if s.seq >= 1 => {
                    let c =
                        Control::new(s.seq - 1, &[1.0], feasible_vocab::StepMode::Local).unwrap();
                    endpoint.publish_control(&c).unwrap();
                }
                StateEvent::Step(_) => {}
                StateEvent::Refused { .. } => panic!("refused"),
                StateEvent::EndOfRun(_) => return,
            }
        }
    });
    let mut plant = PlantEndpoint::create(&spec).unwrap();
    plant.wait_for_controller().unwrap();
    let step = Duration::from_millis(20);

    plant
        .publish_state(&State::model(0, 0.0, &[0.0]).unwrap())
        .unwrap();
    let first = plant.poll_control(0, Instant::now() + step).unwrap();
    assert_eq!(first, ControlPoll::Missed);

    plant
        .publish_state(&State::model(1, 0.02, &[0.0]).unwrap())
        .unwrap();
    // Waits until the deadline: the only control that can arrive is stamped 0, i.e. late.
    // The deadline is generous so that a loaded machine (CI runs tests in parallel) still
    // delivers the late answer before it (and well inside the controller's own 2 s wait
    // for the next state, common/mod.rs); the classification, not the timing, is tested.
    match plant
        .poll_control(1, Instant::now() + Duration::from_millis(1000))
        .unwrap()
    {
        ControlPoll::Late(c) => assert_eq!(c.seq, 0),
        other => panic!("expected Late, got {other:?}"),
    }
    let stats = plant.stats();
    assert_eq!((stats.deadline_misses, stats.late_controls), (2, 1));
    assert_eq!(stats.controls_on_time, 0);

    plant.finish(2, 0.04).unwrap();
    controller.join().unwrap();
    // The controller has left: a miss reports it as a status, not a hang. The liveness
    // check runs at most once per timeout period (plant_endpoint.rs), so the loss must be
    // reported within ceil(period / step) + 1 missed steps, each of them a plain miss.
    let period = spec.timeouts().period;
    let bound = period.as_nanos().div_ceil(step.as_nanos()) as u64 + 1;
    let mut reported_at = None;
    for k in 3..3 + bound {
        plant
            .publish_state(&State::model(k, k as f64 * 0.02, &[0.0]).unwrap())
            .unwrap();
        match plant.poll_control(k, Instant::now() + step).unwrap() {
            ControlPoll::PeerLost(PeerLoss::Gone) => {
                reported_at = Some(k - 3);
                break;
            }
            ControlPoll::Missed => {}
            other => panic!("step {k}: expected Missed or PeerLost(Gone), got {other:?}"),
        }
    }
    let misses = reported_at.unwrap_or_else(|| panic!("no PeerLost within {bound} steps"));
    eprintln!("controller loss reported after {misses} further missed step(s) (bound {bound})");
}

#[test]
fn on_time_real_time_polls_return_the_matching_control() {
    let spec = test_spec("rtok");
    let controller = spawn_echo(&spec);
    let mut plant = PlantEndpoint::create(&spec).unwrap();
    for k in 0..50u64 {
        let s = State::model(k, k as f64, &[k as f64, 1.0]).unwrap();
        plant.publish_state(&s).unwrap();
        // A generous deadline: the echo answers well before it (a late answer would only
        // make this a Late/Missed status, which the assertion below would show).
        match plant
            .poll_control(k, Instant::now() + Duration::from_secs(5))
            .unwrap()
        {
            ControlPoll::OnTime(c) => assert_eq!(c, echo_reply(&s).0),
            other => panic!("step {k}: {other:?}"),
        }
    }
    assert_eq!(plant.stats().deadline_misses, 0);
    plant.finish(50, 50.0).unwrap();
    assert_eq!(controller.join().unwrap().unwrap(), 50);
}

#[test]
fn a_control_sent_a_period_ahead_is_kept_and_delivered_on_time_in_its_step() {
    let spec = test_spec("ahead");
    // A controller one period ahead: state k is answered with the control stamped k + 1
    // (and state 0 with control 0 too), the protocol of `compute_delay = "one-period"`.
    let c_spec = spec.clone();
    let controller = std::thread::spawn(move || {
        let mut endpoint = ControllerEndpoint::create(&c_spec).unwrap();
        loop {
            match endpoint.wait_state().unwrap() {
                StateEvent::Step(s) => {
                    if s.seq == 0 {
                        let c = Control::new(0, &[0.0], feasible_vocab::StepMode::Local).unwrap();
                        endpoint.publish_control(&c).unwrap();
                    }
                    let u = [(s.seq + 1) as f64];
                    let c = Control::new(s.seq + 1, &u, feasible_vocab::StepMode::Local).unwrap();
                    endpoint.publish_control(&c).unwrap();
                }
                StateEvent::Refused { .. } => panic!("refused"),
                StateEvent::EndOfRun(_) => return,
            }
        }
    });
    let mut plant = PlantEndpoint::create(&spec).unwrap();
    plant.wait_for_controller().unwrap();
    let c0 = plant
        .exchange(&State::model(0, 0.0, &[0.0]).unwrap())
        .unwrap();
    assert_eq!(c0.seq, 0);
    for k in 1..20u64 {
        // Mid-period: the control for step k is read ahead of its step (and kept); the
        // wait is bounded so that a loaded machine still delivers it (the protocol, not the
        // timing, is tested).
        let give_up = Instant::now() + Duration::from_secs(5);
        let early = loop {
            assert_eq!(plant.take_control(k - 1).unwrap(), None, "step {k}");
            if plant.stats().future_controls == k {
                break Instant::now();
            }
            assert!(Instant::now() < give_up, "control {k} never came");
            std::thread::sleep(Duration::from_millis(1));
        };
        std::thread::sleep(Duration::from_millis(2));
        plant
            .publish_state(&State::model(k, k as f64, &[0.0]).unwrap())
            .unwrap();
        match plant.poll_control(k, Instant::now()).unwrap() {
            ControlPoll::OnTime(c) => assert_eq!((c.seq, c.u()), (k, &[k as f64][..])),
            other => panic!("step {k}: {other:?}"),
        }
        // First read before the poll (at the take_control above), not when it returned.
        let seen = plant.received_at().unwrap();
        assert!(seen <= early, "step {k}: read at the poll, not ahead");
    }
    let stats = plant.stats();
    assert_eq!((stats.deadline_misses, stats.late_controls), (0, 0));
    // Control 0 (lockstep) plus the 19 kept ones; control 20 answers the final state.
    assert_eq!(stats.controls_on_time, 20);
    plant.finish(20, 20.0).unwrap();
    controller.join().unwrap();
}

#[test]
fn slow_recorder_loses_samples_but_never_blocks_the_plant() {
    const STEPS: u64 = 100;
    let spec = test_spec("slowrec").map(|s| s.with_ring_size(8));
    let controller = spawn_echo(&spec);
    let mut recorder = RecorderEndpoint::create(&spec).unwrap();
    let mut plant = PlantEndpoint::create(&spec).unwrap();
    recorder.connect().unwrap();
    plant.wait_for_recorder().unwrap();
    // The recorder does not read at all while the plant runs: the plant must finish anyway.
    for k in 0..STEPS {
        let s = State::model(k, 0.0, &[k as f64]).unwrap();
        assert_eq!(plant.exchange(&s).unwrap().seq, k);
    }
    plant.finish(STEPS, 0.0).unwrap();
    assert_eq!(controller.join().unwrap().unwrap(), STEPS);

    let (mut states, mut controls, mut diagnostics) = (0u64, 0u64, 0u64);
    let mut end = false;
    while recorder
        .poll(|r| match r {
            Record::State(s) if s.is_end_of_run() => end = true,
            Record::State(_) => states += 1,
            Record::Control(_) => controls += 1,
            Record::Diagnostics(_) => diagnostics += 1,
        })
        .unwrap()
        != RecorderStatus::Finished
    {}
    assert!(end);
    let lost = recorder.lost();
    // What was seen plus what was counted lost is every step, on every stream.
    assert_eq!(states + lost.states, STEPS);
    assert_eq!(controls + lost.controls, STEPS);
    assert_eq!(diagnostics + lost.diagnostics, STEPS);
    // A ring of 8 holds the last 8 messages: states 93..=99 and the end marker, so the
    // recorder sees 7 states and has lost 93; controls and diagnostics 92..=99, lost 92.
    assert_eq!((states, controls, diagnostics), (7, 8, 8));
    assert_eq!((lost.states, lost.controls, lost.diagnostics), (93, 92, 92));
}

#[test]
fn a_nan_state_is_refused_not_propagated() {
    let spec = test_spec("nan");
    let controller = spawn_echo(&spec);
    let mut plant = PlantEndpoint::create(&spec).unwrap();
    let mut s = State::model(0, 0.0, &[1.0, 2.0]).unwrap();
    s.q[1] = f64::NAN; // written around the checked constructor, as a faulty plant would
    let c = plant.exchange(&s).unwrap();
    assert_eq!(
        c.flags & control_flags::STATE_REFUSED,
        control_flags::STATE_REFUSED
    );
    assert_eq!(c.u(), &[] as &[f64]);
    plant.finish(1, 0.0).unwrap();
    controller.join().unwrap().unwrap();
}

#[test]
fn missing_peers_are_errors_within_the_connect_timeout() {
    let quick = Timeouts {
        period: Duration::from_millis(20),
        max_periods: 5,
        connect: Duration::from_millis(100),
    };
    let spec = test_spec("alone").map(|s| s.with_timeouts(quick));
    let mut plant = PlantEndpoint::create(&spec).unwrap();
    let err = plant
        .exchange(&State::model(0, 0.0, &[0.0]).unwrap())
        .unwrap_err();
    assert!(
        matches!(
            err,
            IpcError::PeerNotConnected {
                role: Role::Controller,
                ..
            }
        ),
        "{err}"
    );
    drop(plant);
    let mut controller = ControllerEndpoint::create(&spec).unwrap();
    let err = controller.wait_state().unwrap_err();
    assert!(
        matches!(
            err,
            IpcError::PeerNotConnected {
                role: Role::Plant,
                ..
            }
        ),
        "{err}"
    );
}

#[test]
fn alive_but_silent_controller_times_out_after_max_periods() {
    let quick = Timeouts {
        period: Duration::from_millis(20),
        max_periods: 3,
        connect: Duration::from_secs(20),
    };
    let spec = test_spec("silent").map(|s| s.with_timeouts(quick));
    // Connected and alive, but never answers.
    let c_spec = spec.clone();
    let (tx, rx) = std::sync::mpsc::channel::<()>();
    let controller = std::thread::spawn(move || {
        let endpoint = ControllerEndpoint::create(&c_spec).unwrap();
        rx.recv().unwrap();
        drop(endpoint);
    });
    let mut plant = PlantEndpoint::create(&spec).unwrap();
    let err = plant
        .exchange(&State::model(0, 0.0, &[0.0]).unwrap())
        .unwrap_err();
    match err {
        IpcError::Timeout { periods, role, .. } => {
            assert_eq!((periods, role), (3, Role::Controller));
        }
        other => panic!("expected Timeout, got {other}"),
    }
    tx.send(()).unwrap();
    controller.join().unwrap();
}

#[test]
fn measure_round_trips_reports_ordered_figures() {
    let spec = test_spec("measure");
    let stats = measure_round_trips(&spec, 7, 10, 200).unwrap();
    assert_eq!(stats.count, 200);
    assert!(stats.min_ns <= stats.median_ns && stats.median_ns <= stats.p99_ns);
    assert!(stats.p99_ns <= stats.max_ns);
    eprintln!("in-process lockstep round trip (dev profile): {stats:?}");
    assert!(run_residue(&spec).unwrap().is_empty());
}

#[test]
fn a_second_live_controller_is_refused_and_an_exited_ones_rings_are_taken_over() {
    let spec = test_spec("two-ctrl");
    let first = ControllerEndpoint::create(&spec).unwrap();
    assert_eq!(first.generation(), 0);
    // Two live controllers would both claim the control stream: the second is refused.
    match ControllerEndpoint::create(&spec) {
        Err(IpcError::RoleAlive { role, .. }) => assert_eq!(role, Role::Controller),
        other => panic!("expected RoleAlive, got {other:?}"),
    }
    // Keep the rings alive through a reader (the plant), then let the first controller
    // exit cleanly: its entry handles are released on drop, so the next controller takes
    // over generation 0 instead of opening a new one.
    let mut plant = PlantEndpoint::create(&spec).unwrap();
    // The plant opens generation 0 of the control ring here and keeps it open.
    plant.wait_for_controller().unwrap();
    drop(first);
    let second = ControllerEndpoint::create(&spec).unwrap();
    assert_eq!(
        second.generation(),
        0,
        "an exited writer's ring is taken over"
    );
    assert_eq!(plant.control_generation(), 0);
}

#[test]
fn targets_go_from_a_sender_to_the_controller_and_its_answer_comes_back() {
    use feasible_ipc::{Diagnostics, TargetAnswer, TargetSender, target_status, write_reason};
    let spec = test_spec("target");
    // No board before a controller opens one: the sender finds nothing.
    assert!(TargetSender::connect(&spec).unwrap().is_none());
    let mut ctrl = ControllerEndpoint::create(&spec).unwrap();
    assert!(ctrl.poll_target().is_none(), "no board, no request");
    ctrl.accept_targets(3).unwrap();
    assert!(
        ctrl.poll_target().is_none(),
        "the board's initial value is no request"
    );

    let mut sender = TargetSender::connect(&spec).unwrap().expect("board open");
    assert_eq!(sender.dof(), 3);
    let seq = sender.send(&[0.1, -0.2, 0.3]).unwrap();
    assert_eq!(seq, 1);
    assert_eq!(sender.answer(seq).unwrap(), None, "no diagnostics yet");
    let request = ctrl.poll_target().expect("the request");
    assert_eq!((request.seq, request.q()), (1, &[0.1, -0.2, 0.3][..]));
    assert!(ctrl.poll_target().is_none(), "a request is handed out once");

    // The controller's answer rides on its diagnostics, with the active target.
    let taken = Diagnostics {
        target_seq: 1,
        target_status: target_status::ACCEPTED,
        ..Diagnostics::empty(7)
    }
    .with_target(&[0.1, -0.2, 0.3], &[0.1, -0.2, 0.25])
    .unwrap();
    ctrl.publish(&Control::zeroed(7), &taken).unwrap();
    ctrl.publish(&Control::zeroed(8), &Diagnostics { seq: 8, ..taken })
        .unwrap();
    match sender.answer(seq).unwrap() {
        Some(TargetAnswer::Taken {
            status,
            step,
            target,
            steady_state,
            ..
        }) => {
            assert_eq!(status, target_status::ACCEPTED);
            assert_eq!(step, 7, "the first step that carries the answer");
            assert_eq!(target, vec![0.1, -0.2, 0.3]);
            assert_eq!(steady_state, vec![0.1, -0.2, 0.25]);
        }
        other => panic!("expected the answer, got {other:?}"),
    }

    // Two requests before the controller looks: it takes the newer, and the older one's
    // sender learns that it was replaced.
    let older = sender.send(&[0.0, 0.0, 0.0]).unwrap();
    let newer = sender.send(&[0.5, 0.5, 0.5]).unwrap();
    assert_eq!((older, newer), (2, 3));
    assert_eq!(ctrl.poll_target().map(|r| r.seq), Some(3));
    let mut refused = Diagnostics {
        target_seq: 3,
        target_status: target_status::REFUSED,
        ..Diagnostics::empty(9)
    };
    write_reason(&mut refused.target_reason, format_args!("cannot track"));
    ctrl.publish(&Control::zeroed(9), &refused).unwrap();
    assert_eq!(
        sender.answer(older).unwrap(),
        Some(TargetAnswer::Superseded { by: 3 })
    );
    match sender.answer(newer).unwrap() {
        Some(TargetAnswer::Taken { status, reason, .. }) => {
            assert_eq!(status, target_status::REFUSED);
            assert_eq!(reason, "cannot track");
        }
        other => panic!("expected the refusal, got {other:?}"),
    }
    drop(sender);
    drop(ctrl);
    // The controller gone, its board is gone with it.
    assert!(TargetSender::connect(&spec).unwrap().is_none());
}
