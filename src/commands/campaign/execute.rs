//! Running a shard's runs on worker threads: each finished run is journaled at once, a
//! progress bar counts them, and SIGINT/SIGTERM stops the campaign between runs.
//!
//! Signals are latched by iceoryx2's handler, the one `sim-loop` and the IPC endpoints
//! use: it is installed before the first run, and the main thread polls it while it waits
//! for rows. On a signal the main thread stops handing out runs, keeps what finished and
//! returns; the runs still in flight are abandoned with the process (a lockstep run has no
//! state outside the process to clean up).

use std::io::IsTerminal;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::Duration;

use feasible_vocab::{CampaignCounts, CampaignRun};
use iceoryx2_bb_posix::signal::SignalHandler;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use super::output::Journal;
use super::plan::Plan;

/// Why a campaign stopped before its end: the signal, as `sim-loop`'s supervisor names it.
pub use crate::supervise::Interrupt as Stop;

/// Latches SIGINT/SIGTERM (iceoryx2's handler) from now on instead of dying of them.
pub fn catch_signals() {
    let _ = SignalHandler::last_signal();
}

fn signalled() -> Option<Stop> {
    crate::supervise::take_interrupt()
}

/// Runs the runs `todo` (indices into the plan) on `jobs` threads; every finished row goes
/// to `journal` and into `rows`. Returns the signal that stopped it, if one did.
pub fn run_shard(
    plan: &Arc<Plan>,
    todo: Vec<u64>,
    jobs: usize,
    journal: &mut Journal,
    rows: &mut Vec<CampaignRun>,
    shard_runs: u64,
) -> anyhow::Result<Option<Stop>> {
    let progress = progress_bar(shard_runs, rows);
    let todo = Arc::new(todo);
    let next = Arc::new(AtomicUsize::new(0));
    let stop = Arc::new(AtomicBool::new(false));
    let (tx, rx) = mpsc::channel::<CampaignRun>();
    for _ in 0..jobs.clamp(1, todo.len().max(1)) {
        let (plan, todo, next, stop, tx) = (
            Arc::clone(plan),
            Arc::clone(&todo),
            Arc::clone(&next),
            Arc::clone(&stop),
            tx.clone(),
        );
        // Detached, not scoped: on a signal the main thread returns without waiting for
        // the runs in flight.
        std::thread::spawn(move || {
            while !stop.load(Ordering::Relaxed) {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(&run) = todo.get(i) else { break };
                if tx.send(one_run(&plan, run)).is_err() {
                    break;
                }
            }
        });
    }
    drop(tx);
    let mut passed = rows.iter().filter(|r| r.passed).count();
    let outcome = loop {
        if let Some(sig) = signalled() {
            stop.store(true, Ordering::Relaxed);
            break Some(sig);
        }
        match rx.recv_timeout(Duration::from_millis(50)) {
            Ok(row) => {
                journal.append(&row)?;
                passed += usize::from(row.passed);
                rows.push(row);
                progress.inc(1);
                progress.set_message(format!("{passed} passed"));
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => break None,
        }
    };
    progress.finish_and_clear();
    Ok(outcome)
}

/// A bar on stderr when it is a terminal (runs done, passed, ETA); nothing otherwise, so
/// that logs and CI output get no control characters.
fn progress_bar(total: u64, done: &[CampaignRun]) -> ProgressBar {
    let bar = if std::io::stderr().is_terminal() {
        ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr())
    } else {
        ProgressBar::hidden()
    };
    if let Ok(style) = ProgressStyle::with_template(
        "campaign [{bar:30}] {pos}/{len} runs, {msg}, {elapsed} elapsed, ETA {eta}",
    ) {
        bar.set_style(style.progress_chars("=> "));
    }
    let passed = done.iter().filter(|r| r.passed).count();
    bar.set_message(format!("{passed} passed"));
    bar.set_position(done.len() as u64);
    // The ETA counts only runs of this attempt, not the ones a resume skipped.
    bar.reset_eta();
    bar
}

/// One closed loop, in process; an aborted run is a row with its error.
fn one_run(plan: &Plan, run: u64) -> CampaignRun {
    let (value, seed) = plan.at(run);
    let value = value.unwrap_or(seed as f64);
    let aborted = |text: &str| CampaignRun {
        run: Some(run),
        value,
        seed: Some(seed),
        passed: false,
        failures: vec![format!("the run aborted: {}", one_line(text))],
        error: Some(one_line(text)),
        ..CampaignRun::default()
    };
    let scenario = match plan.scenario(run) {
        Ok(s) => s,
        Err(e) => return aborted(&e),
    };
    let opts = feasible_runner::RunOptions::default();
    match feasible_runner::run_in_process(&scenario, &opts) {
        Ok(out) => {
            let s = &out.summary;
            let (passed, failures) = match &s.expectations {
                Some(e) => (e.passed, e.failed.clone()),
                None => (true, Vec::new()),
            };
            CampaignRun {
                run: Some(run),
                value,
                seed: Some(seed),
                passed,
                entered_w_s: s.entered_terminal_set_at_s,
                max_violation: Some(s.max_state_violation.max(s.max_input_violation)),
                counts: CampaignCounts {
                    local: s.counts.local,
                    warm_start: s.counts.warm_start,
                    recomputed: s.counts.recomputed,
                    restarted: s.counts.restarted,
                    failed: s.counts.failed,
                },
                failures,
                max_state_violation: Some(s.max_state_violation),
                max_input_violation: Some(s.max_input_violation),
                failure_count: Some(s.failures()),
                final_state_norm: Some(s.final_state_norm),
                error: None,
            }
        }
        Err(e) => aborted(&e.to_string()),
    }
}

fn one_line(s: &str) -> String {
    s.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join("; ")
}
