//! Real separate processes over real iceoryx2 shared memory: the test binary re-executes
//! itself (`--exact processes::child_entry`) as the controller or the recorder; the test
//! is the plant.
#![allow(clippy::unwrap_used)]

use crate::common::*;
use feasible_bench::ipc::{RoundTripStats, echo_reply};
use feasible_ipc::{
    ControllerEndpoint, IpcError, PeerLoss, PlantEndpoint, Record, RecorderEndpoint,
    RecorderStatus, Role, RunSpec, State, StateEvent, cleanup_stale_resources, run_residue,
};

/// Not a test of its own: the body of the child processes. Does nothing unless the
/// role variable is set (so a plain `cargo test` just passes it).
#[test]
fn child_entry() {
    let Ok(role) = std::env::var(ROLE_VAR) else {
        return;
    };
    let spec = child_spec();
    let warmup: u64 = std::env::var(WARMUP_VAR).unwrap().parse().unwrap();
    match role.as_str() {
        "echo" => {
            let mut endpoint = ControllerEndpoint::create(&spec).unwrap();
            let mut steps = 0u64;
            let mut allocs_at_warmup = None;
            loop {
                let event = match endpoint.wait_state() {
                    Ok(event) => event,
                    Err(IpcError::TerminationRequested { .. }) => {
                        println!("CHILD terminated=1 steps={steps}");
                        return; // drops the endpoint: a clean exit
                    }
                    Err(e) => panic!("{e}"),
                };
                match event {
                    StateEvent::Step(state) => {
                        if state.seq == warmup {
                            allocs_at_warmup = Some(allocations());
                        }
                        let (control, diagnostics) = echo_reply(&state);
                        endpoint.publish(&control, &diagnostics).unwrap();
                        steps += 1;
                    }
                    StateEvent::Refused { .. } => panic!("unexpected refused state"),
                    StateEvent::EndOfRun(_) => break,
                }
            }
            // Counted from receiving state `warmup` to receiving the end-of-run marker.
            let allocs = allocs_at_warmup.map_or(u64::MAX, |a| allocations() - a);
            println!("CHILD steps={steps} allocs={allocs}");
        }
        "recorder" => {
            let mut endpoint = RecorderEndpoint::create(&spec).unwrap();
            let (mut states, mut controls, mut diagnostics, mut ends, mut bad) = (0, 0, 0, 0, 0);
            loop {
                let status = endpoint
                    .poll(|record| match record {
                        Record::State(s) if s.is_end_of_run() => ends += 1,
                        Record::State(s) => {
                            states += 1;
                            if s.q()[0] != s.seq as f64 {
                                bad += 1;
                            }
                        }
                        Record::Control(c) => {
                            controls += 1;
                            if c.u()[0] != -(c.seq as f64) {
                                bad += 1;
                            }
                        }
                        Record::Diagnostics(d) => {
                            diagnostics += 1;
                            if d.solve_time_ns != d.seq {
                                bad += 1;
                            }
                        }
                    })
                    .unwrap();
                if status == RecorderStatus::Finished {
                    break;
                }
            }
            let lost = endpoint.lost().total();
            println!(
                "CHILD states={states} controls={controls} diagnostics={diagnostics} \
                 ends={ends} lost={lost} bad={bad}"
            );
        }
        "crash" => {
            let plant = PlantEndpoint::create(&spec).unwrap();
            let controller = ControllerEndpoint::create(&spec).unwrap();
            println!("CHILD created=2");
            std::mem::forget((plant, controller));
            // Exit without unwinding: no destructor runs, as in a crash.
            std::process::exit(0);
        }
        other => panic!("unknown role {other}"),
    }
}

/// The plant's state of step `k` in these tests: `q_i = k + i/8`, `qd_i = -k`, n = 7
/// (the arm), so every step and entry is distinct.
fn state_of(k: u64) -> State {
    let q: Vec<f64> = (0..7).map(|i| k as f64 + i as f64 / 8.0).collect();
    let qd = vec![-(k as f64); 7];
    State::robot(k, k as f64 * 1e-3, &q, &qd).unwrap()
}

#[test]
fn lockstep_round_trips_across_three_processes_without_allocation() {
    const STEPS: u64 = WARMUP + 1000;
    let spec = alloc_spec("lock");
    let controller = spawn_child("echo", &spec);
    let recorder = spawn_child("recorder", &spec);
    let mut plant = PlantEndpoint::create(&spec).unwrap();
    plant.wait_for_controller().unwrap();
    plant.wait_for_recorder().unwrap();

    let mut states = Vec::with_capacity(STEPS as usize);
    for k in 0..STEPS {
        states.push(state_of(k));
    }
    let mut replies = Vec::with_capacity(STEPS as usize);
    let mut rtt_ns = vec![0u64; STEPS as usize];
    let mut allocs_at_warmup = 0;
    for (k, state) in states.iter().enumerate() {
        if k as u64 == WARMUP {
            allocs_at_warmup = allocations();
        }
        let start = std::time::Instant::now();
        let control = plant.exchange(state).unwrap();
        rtt_ns[k] = start.elapsed().as_nanos() as u64;
        replies.push(control);
    }
    let plant_allocs = allocations() - allocs_at_warmup;
    plant.finish(STEPS, STEPS as f64 * 1e-3).unwrap();

    // Every reply is exactly the echo of its own state (an independent computation of
    // what the child must have sent): same seq, u = -q entry by entry, bit for bit.
    for (state, control) in states.iter().zip(&replies) {
        assert_eq!(control.seq, state.seq);
        assert_eq!(control, &echo_reply(state).0);
        assert_eq!(control.mode(), Some(feasible_vocab::StepMode::WarmStart));
        let negated: Vec<f64> = state.q().iter().map(|q| -q).collect();
        assert_eq!(control.u(), &negated[..]);
    }
    let stats = plant.stats();
    assert_eq!(stats.controls_on_time, STEPS);
    assert_eq!(stats.late_controls + stats.future_controls, 0);

    let (ok, report) = child_report(controller);
    assert!(ok, "controller child failed");
    assert_eq!(get(&report, "steps"), STEPS);
    let (ok, rec) = child_report(recorder);
    assert!(ok, "recorder child failed");
    assert_eq!(
        (
            get(&rec, "states"),
            get(&rec, "controls"),
            get(&rec, "diagnostics"),
            get(&rec, "ends"),
            get(&rec, "lost"),
            get(&rec, "bad")
        ),
        (STEPS, STEPS, STEPS, 1, 0, 0)
    );

    // No heap allocation on either side of the exchange over 1000 round trips.
    assert_eq!(plant_allocs, 0, "plant allocated on the per-step path");
    assert_eq!(
        get(&report, "allocs"),
        0,
        "controller allocated on the per-step path"
    );

    let figures = RoundTripStats::from_samples(&mut rtt_ns[WARMUP as usize..]).unwrap();
    eprintln!("cross-process lockstep round trip (3 processes, dev profile): {figures:?}");
    drop(plant);
    assert!(run_residue(&spec).unwrap().is_empty());
}

#[test]
fn killed_controller_is_peer_lost_within_two_periods_and_leaves_no_residue() {
    let spec = test_spec("kill");
    let mut controller = spawn_child("echo", &spec);
    let mut plant = PlantEndpoint::create(&spec).unwrap();
    for k in 0..20 {
        let control = plant.exchange(&state_of(k)).unwrap();
        assert_eq!(control.seq, k);
    }
    // SIGKILL: no destructor runs in the child, its node and ports are left behind.
    controller.kill().unwrap();
    controller.wait().unwrap();

    let err = plant.exchange(&state_of(20)).unwrap_err();
    match &err {
        IpcError::PeerLost {
            role,
            seq,
            periods,
            loss,
            ..
        } => {
            assert_eq!(*role, Role::Controller);
            assert_eq!(*seq, 20);
            // The liveness check runs at the end of every period: the first one sees it.
            assert!(*periods <= 2, "detected after {periods} periods");
            assert!(matches!(loss, PeerLoss::Died | PeerLoss::Gone));
        }
        other => panic!("expected PeerLost, got {other}"),
    }
    let message = err.to_string();
    assert!(message.contains("controller was lost"), "{message}");

    drop(plant);
    cleanup_stale_resources(spec.config()).unwrap();
    let residue = run_residue(&spec).unwrap();
    assert!(residue.is_empty(), "residue: {residue:?}");
    let files = shm_residue(&spec);
    assert!(files.is_empty(), "files left: {files:?}");
}

#[test]
fn two_parallel_runs_never_see_each_other() {
    const STEPS: u64 = 200;
    let runs = [test_spec("parA"), test_spec("parB")];
    let children: Vec<_> = runs.iter().map(|s| spawn_child("echo", s)).collect();
    let threads: Vec<_> = runs
        .iter()
        .map(|run| RunSpec::clone(run))
        .enumerate()
        .map(|(run, spec)| {
            std::thread::spawn(move || {
                let mut plant = PlantEndpoint::create(&spec).unwrap();
                // Run 0 sends q = k + i/8, run 1 sends the negated values: a reply crossing
                // runs would show up as a wrong sign.
                let sign = if run == 0 { 1.0 } else { -1.0 };
                for k in 0..STEPS {
                    let mut s = state_of(k);
                    for q in s.q.iter_mut() {
                        *q *= sign;
                    }
                    let c = plant.exchange(&s).unwrap();
                    assert_eq!(c, echo_reply(&s).0, "run {run} step {k}");
                }
                plant.finish(STEPS, 0.0).unwrap();
            })
        })
        .collect();
    for t in threads {
        t.join().unwrap();
    }
    for child in children {
        let (ok, report) = child_report(child);
        assert!(ok);
        assert_eq!(get(&report, "steps"), STEPS);
    }
}

#[test]
fn stale_resources_of_a_crashed_run_are_cleaned_by_the_next_run() {
    // A run that crashed: a child creates plant and controller endpoints and exits without
    // running any destructor, leaving both nodes, their ports and the services behind.
    let crashed = test_spec("crash");
    let (ok, report) = child_report(spawn_child("crash", &crashed));
    assert!(ok);
    assert_eq!(get(&report, "created"), 2);
    let before = run_residue(&crashed).unwrap();
    assert_eq!(before.nodes.len(), 2, "{before:?}");
    assert!(before.nodes.iter().all(|(_, alive)| !alive), "{before:?}");
    // state, control, diagnostics: ring and event services each, and the event service of
    // the recorder's `recorded` stream, which the plant listens on.
    assert_eq!(before.services.len(), 7, "{before:?}");

    // The next run (new id, same iceoryx2 files) removes them when it starts.
    let next_id = format!("next-{}", crashed.run_id());
    let next = feasible_ipc::RunSpec::new(&next_id)
        .unwrap()
        .with_file_prefix(&file_prefix(crashed.run_id()))
        .unwrap()
        .with_timeouts(test_timeouts());
    let endpoint = ControllerEndpoint::create(&next).unwrap();
    // Cleanup removes every dead node iceoryx2 lists, not only this run's, so an endpoint
    // another test of this binary creates at the same moment may remove the two first (seen
    // in CI: 0 here). What must hold either way: at most those two, and none left after.
    let cleaned = endpoint.stale_cleaned().cleaned;
    assert!(cleaned <= 2, "cleaned {cleaned}");
    // A concurrent cleanup that took the nodes first may still be removing their services
    // when this endpoint is created (seen once locally: residue left at this line), so wait
    // for it, bounded at 10 s; the assertion is that nothing is left, not how fast.
    let until = std::time::Instant::now() + std::time::Duration::from_secs(10);
    let mut left = run_residue(&crashed).unwrap();
    while !left.is_empty() && std::time::Instant::now() < until {
        std::thread::sleep(std::time::Duration::from_millis(20));
        left = run_residue(&crashed).unwrap();
    }
    assert!(left.is_empty(), "{left:?}");
    drop(endpoint);
    assert!(run_residue(&next).unwrap().is_empty());
    let files = shm_residue(&crashed);
    assert!(files.is_empty(), "files left: {files:?}");
}

#[test]
fn ctrl_c_ends_the_controller_cleanly_and_the_plant_sees_it_gone() {
    let spec = test_spec("sigint");
    let controller = spawn_child("echo", &spec);
    let pid = controller.id();
    let mut plant = PlantEndpoint::create(&spec).unwrap();
    for k in 0..10 {
        assert_eq!(plant.exchange(&state_of(k)).unwrap().seq, k);
    }
    // What Ctrl-C sends. The child is blocked waiting for state 10.
    let status = std::process::Command::new("kill")
        .args(["-INT", &pid.to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let (ok, report) = child_report(controller);
    assert!(ok, "the controller should exit normally on SIGINT");
    assert_eq!((get(&report, "terminated"), get(&report, "steps")), (1, 10));
    // It dropped its node on the way out: the plant finds it gone, within a period.
    match plant.exchange(&state_of(10)).unwrap_err() {
        IpcError::PeerLost { loss, periods, .. } => {
            assert_eq!(loss, PeerLoss::Gone);
            assert!(periods <= 2);
        }
        other => panic!("expected PeerLost, got {other}"),
    }
}

#[test]
fn a_controller_restarted_after_a_clean_exit_picks_up_the_current_step() {
    let spec = test_spec("restart");
    let first = spawn_child("echo", &spec);
    let pid = first.id();
    let mut plant = PlantEndpoint::create(&spec).unwrap();
    for k in 0..10 {
        assert_eq!(plant.exchange(&state_of(k)).unwrap().seq, k);
    }
    // Ctrl-C: the first controller exits cleanly, releasing its rings' writer slots.
    let status = std::process::Command::new("kill")
        .args(["-INT", &pid.to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    assert!(child_report(first).0);
    assert!(matches!(
        plant.exchange(&state_of(10)).unwrap_err(),
        IpcError::PeerLost { .. }
    ));
    // A new controller process takes over the control rings (the plant still holds them),
    // continues their numbering and answers the state that is waiting (step 10).
    let second = spawn_child("echo", &spec);
    plant.wait_for_controller().unwrap();
    let c = plant.wait_control(10).unwrap();
    assert_eq!(c, echo_reply(&state_of(10)).0);
    for k in 11..20 {
        assert_eq!(
            plant.exchange(&state_of(k)).unwrap(),
            echo_reply(&state_of(k)).0
        );
    }
    plant.finish(20, 0.02).unwrap();
    let (ok, report) = child_report(second);
    assert!(ok);
    assert_eq!(get(&report, "steps"), 10);
}

/// Steps `0..steps` of a real-time exchange with the echo controller, each answered on
/// time (a generous deadline: only the status matters here, not the timing).
fn echo_on_time(plant: &mut PlantEndpoint, steps: u64) {
    for k in 0..steps {
        plant.publish_state(&state_of(k)).unwrap();
        let poll = plant
            .poll_control(
                k,
                std::time::Instant::now() + std::time::Duration::from_secs(5),
            )
            .unwrap();
        assert_eq!(
            poll,
            feasible_ipc::ControlPoll::OnTime(echo_reply(&state_of(k)).0)
        );
    }
}

#[test]
fn real_time_plant_sees_a_killed_controller_as_a_status_on_the_next_miss() {
    let spec = test_spec("rtkill");
    let mut controller = spawn_child("echo", &spec);
    let mut plant = PlantEndpoint::create(&spec).unwrap();
    let step = std::time::Duration::from_millis(20);
    echo_on_time(&mut plant, 10);
    controller.kill().unwrap();
    controller.wait().unwrap();
    plant.publish_state(&state_of(10)).unwrap();
    // The first missed deadline checks liveness (none was checked before): a status, so
    // the plant can apply its fallback and keep its own clock.
    match plant
        .poll_control(10, std::time::Instant::now() + step)
        .unwrap()
    {
        feasible_ipc::ControlPoll::PeerLost(loss) => {
            assert!(matches!(loss, PeerLoss::Died | PeerLoss::Gone));
        }
        other => panic!("expected PeerLost, got {other:?}"),
    }
    assert_eq!(plant.stats().deadline_misses, 1);
}

#[test]
fn real_time_plant_with_a_liveness_monitor_sees_a_killed_controller_without_listing_nodes() {
    let spec = test_spec("rtmon");
    let mut controller = spawn_child("echo", &spec);
    let mut plant = PlantEndpoint::create(&spec).unwrap();
    let started = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let flag = std::sync::Arc::clone(&started);
    plant
        .start_liveness_monitor(std::time::Duration::from_millis(5), move || {
            flag.store(true, std::sync::atomic::Ordering::Release);
        })
        .unwrap();
    echo_on_time(&mut plant, 10);
    // No miss yet: no check was asked for.
    assert_eq!(plant.stats().liveness_checks, 0);
    assert!(started.load(std::sync::atomic::Ordering::Acquire));
    controller.kill().unwrap();
    controller.wait().unwrap();
    // Each miss asks the monitor for a check and reports its newest verdict, so the loss
    // shows at a miss after the first one; every earlier miss is a plain `Missed`. 500
    // misses of 20 ms (10 s) bound it on a loaded machine: the classification is tested,
    // not the time (one check lists the nodes, milliseconds).
    let step = std::time::Duration::from_millis(20);
    let mut lost_at = None;
    for k in 10..510 {
        plant.publish_state(&state_of(k)).unwrap();
        match plant
            .poll_control(k, std::time::Instant::now() + step)
            .unwrap()
        {
            feasible_ipc::ControlPoll::PeerLost(loss) => {
                assert!(matches!(loss, PeerLoss::Died | PeerLoss::Gone));
                lost_at = Some(k);
                break;
            }
            feasible_ipc::ControlPoll::Missed => {}
            other => panic!("step {k}: expected Missed or PeerLost, got {other:?}"),
        }
    }
    let lost_at = lost_at.unwrap_or_else(|| panic!("no PeerLost within 500 misses"));
    let stats = plant.stats();
    assert_eq!(stats.deadline_misses, lost_at - 9);
    assert!(stats.liveness_checks >= 1, "{stats:?}");
    assert_eq!(stats.liveness_check_failures, 0);
    eprintln!(
        "loss reported at miss {} after the kill, {} checks",
        lost_at - 9,
        stats.liveness_checks
    );
}
