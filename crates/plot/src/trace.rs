//! Which steps of a trace a figure counts as inside the terminal set, and the steps per
//! mode. The trace itself (`sim-loop --trace PATH.jsonl`, one JSON object per control
//! step) is [`feasible_vocab::trace`]'s.

use feasible_vocab::{StepMode, TraceRecord};
use serde::{Deserialize, Serialize};

/// How a figure tells the steps at which the state is inside the terminal set `W`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TerminalMarks {
    /// Steps in mode `local`: Algorithm 2 (and the optimal dual-mode baseline) apply `h_L`
    /// exactly when `x_k in W`. A trace without `local` steps (classical MPC, whose
    /// "terminal set" is the origin) gets no marks.
    #[default]
    Mode,
    /// Steps whose `terminal_level` (the current state's `x_k' P x_k / alpha`) is `<= 1`.
    /// Not meaningful for classical MPC, where the runner reports `||x_k||_inf`.
    Level,
    /// No marks.
    Off,
}

/// Whether step `r` counts as inside `W` under `marks`.
pub fn inside_w(r: &TraceRecord, marks: TerminalMarks) -> bool {
    match marks {
        TerminalMarks::Mode => r.mode == StepMode::Local,
        TerminalMarks::Level => r.terminal_level.is_some_and(|l| l <= 1.0),
        TerminalMarks::Off => false,
    }
}

/// Index of the first step inside the terminal set `W` under `marks` (see
/// [`TerminalMarks`]; the default is the first step in mode `local`).
pub fn terminal_entry(trace: &[TraceRecord], marks: TerminalMarks) -> Option<usize> {
    trace.iter().position(|r| inside_w(r, marks))
}

/// Number of steps per mode, in [`StepMode::ALL`] order.
pub fn mode_counts(trace: &[TraceRecord]) -> [usize; 6] {
    let mut counts = [0; 6];
    for r in trace {
        if let Some(c) = counts.get_mut(r.mode.index()) {
            *c += 1;
        }
    }
    counts
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn terminal_entry_by_mode_or_level() {
        let mk = |k: u64, mode, level| {
            let mut r = TraceRecord::new(k, k as f64, vec![0.0], vec![0.0], mode);
            r.terminal_level = level;
            r
        };
        let tr = vec![
            mk(0, StepMode::Restarted, Some(0.5)),
            mk(1, StepMode::WarmStart, Some(0.5)),
            mk(2, StepMode::Local, Some(0.5)),
        ];
        assert_eq!(terminal_entry(&tr, TerminalMarks::Mode), Some(2));
        assert_eq!(terminal_entry(&tr, TerminalMarks::Level), Some(0));
        assert_eq!(terminal_entry(&tr, TerminalMarks::Off), None);
        let tr = vec![
            mk(0, StepMode::Restarted, Some(3.0)),
            mk(1, StepMode::WarmStart, Some(0.9)),
        ];
        assert_eq!(terminal_entry(&tr, TerminalMarks::Mode), None);
        assert_eq!(terminal_entry(&tr, TerminalMarks::Level), Some(1));
        assert_eq!(terminal_entry(&tr[..1], TerminalMarks::Level), None);
        assert_eq!(mode_counts(&tr), [0, 1, 0, 1, 0, 0]);
    }
}
