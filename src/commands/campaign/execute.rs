//! Running a shard's runs on a pool of worker threads (rayon): each finished run is
//! journaled at once, a progress bar counts them, and SIGINT/SIGTERM stops the campaign
//! between runs.
//!
//! Signals are latched by iceoryx2's handler, the one `sim-loop` and the IPC endpoints
//! use: it is installed before the first run, and the main thread polls it while it waits
//! for rows. On a signal the main thread stops handing out runs, keeps what finished and
//! returns; the runs still in flight are abandoned with the process (a lockstep run has no
//! state outside the process to clean up).

use std::io::IsTerminal;
use std::panic::AssertUnwindSafe;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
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

/// Runs the runs `todo` (indices into the plan) on a pool of `jobs` threads; every
/// finished row goes to `journal` and into `rows`. Returns the signal that stopped it, if
/// one did.
///
/// Each run is one task of the pool, queued in run order (first in, first out), so the
/// runs start in run order whatever the number of threads; rows arrive in the order the
/// runs finish, and the caller sorts them by run. A run that panics is a row with its
/// error like a run that aborts: every run handed out comes back as a row.
pub fn run_shard(
    plan: &Arc<Plan>,
    todo: Vec<u64>,
    jobs: usize,
    journal: &mut Journal,
    rows: &mut Vec<CampaignRun>,
    shard_runs: u64,
) -> anyhow::Result<Option<Stop>> {
    let progress = progress_bar(shard_runs, rows);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.clamp(1, todo.len().max(1)))
        .thread_name(|i| format!("campaign-{i}"))
        .build()?;
    let stop = Arc::new(AtomicBool::new(false));
    let (tx, rx) = mpsc::channel::<CampaignRun>();
    for run in todo {
        let (plan, stop, tx) = (Arc::clone(plan), Arc::clone(&stop), tx.clone());
        pool.spawn_fifo(move || {
            if !stop.load(Ordering::Relaxed) {
                let _ = tx.send(guarded_run(&plan, run));
            }
        });
    }
    drop(tx);
    // On a signal the pool is dropped without waiting: the runs in flight are abandoned
    // with the process, and the queued ones see `stop` and return at once.
    let mut passed = rows.iter().filter(|r| r.passed).count();
    let outcome = loop {
        if let Some(sig) = signalled() {
            break Ok(Some(sig));
        }
        match rx.recv_timeout(Duration::from_millis(50)) {
            Ok(row) => {
                if let Err(e) = journal.append(&row) {
                    break Err(e);
                }
                passed += usize::from(row.passed);
                rows.push(row);
                progress.inc(1);
                progress.set_message(format!("{passed} passed"));
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => break Ok(None),
        }
    };
    stop.store(true, Ordering::Relaxed);
    progress.finish_and_clear();
    outcome
}

/// A bar on stderr when it is a terminal (runs done, passed, ETA); nothing otherwise, so
/// that logs and CI output get no control characters.
fn progress_bar(total: u64, done: &[CampaignRun]) -> ProgressBar {
    bar_on(std::io::stderr().is_terminal(), total, done)
}

/// The bar, drawn on stderr only when `terminal`; hidden bars draw nothing at all.
fn bar_on(terminal: bool, total: u64, done: &[CampaignRun]) -> ProgressBar {
    let bar = if terminal {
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

/// [`one_run`], with a panic in it made an aborted row: a panic is a fault of this
/// program, but the campaign still accounts for the run (and the pool's thread lives on).
fn guarded_run(plan: &Plan, run: u64) -> CampaignRun {
    std::panic::catch_unwind(AssertUnwindSafe(|| one_run(plan, run))).unwrap_or_else(|panic| {
        let what = panic
            .downcast_ref::<&str>()
            .map(|s| (*s).to_owned())
            .or_else(|| panic.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "no message".to_owned());
        aborted(plan, run, &format!("panicked: {what}"))
    })
}

/// The row of a run that aborted with `text`.
fn aborted(plan: &Plan, run: u64, text: &str) -> CampaignRun {
    let (value, seed) = plan.at(run);
    CampaignRun {
        run: Some(run),
        value: value.unwrap_or(seed as f64),
        seed: Some(seed),
        passed: false,
        failures: vec![format!("the run aborted: {}", one_line(text))],
        error: Some(one_line(text)),
        ..CampaignRun::default()
    }
}

/// One closed loop, in process; an aborted run is a row with its error.
fn one_run(plan: &Plan, run: u64) -> CampaignRun {
    let (value, seed) = plan.at(run);
    let value = value.unwrap_or(seed as f64);
    let aborted = |text: &str| aborted(plan, run, text);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn without_a_terminal_the_bar_is_hidden() {
        let done = [CampaignRun {
            passed: true,
            ..CampaignRun::default()
        }];
        let bar = bar_on(false, 4, &done);
        assert!(bar.is_hidden());
        // Hidden, it still counts (the count is not drawn, but kept).
        bar.inc(1);
        assert_eq!(bar.position(), 2);
    }
}
