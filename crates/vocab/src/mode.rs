//! The step mode: what one control step did, in the paper's vocabulary.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

/// What happened in one control step.
///
/// The first five are the controller's cases (Section IV of the paper); `Missing` is the
/// loop's: a controller never reports it. The words (`as_str`, serde, `Display`,
/// `FromStr`) are those of traces, summaries, recordings and legends. The numbers
/// ([`StepMode::code`]) are the shared-memory code of `feasible-ipc`'s messages and the
/// recording's mode series; they are part of those layouts and are never renumbered.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[repr(u8)]
pub enum StepMode {
    /// State inside `W`: the local law `h_L` was applied.
    Local = 0,
    /// The shifted previous plan passed every check.
    WarmStart = 1,
    /// A new plan meeting the cost decrease was found.
    Recomputed = 2,
    /// No plan met the decrease (or there was none to meet: time 0); it was given up and a
    /// feasible plan found.
    Restarted = 3,
    /// No feasible plan: the declared fallback was applied.
    Failed = 4,
    /// Real time: no control arrived for the step (the controller was lost, or it was
    /// late beyond the hold); the plant's hold or fallback applied. Not a controller
    /// failure: the controller never decided this step.
    Missing = 5,
}

impl StepMode {
    /// Every mode, in code order (the order of summaries and legends).
    pub const ALL: [StepMode; 6] = [
        StepMode::Local,
        StepMode::WarmStart,
        StepMode::Recomputed,
        StepMode::Restarted,
        StepMode::Failed,
        StepMode::Missing,
    ];

    /// The word: `local`, `warm-start`, `recomputed`, `restarted`, `failed`, `missing`.
    pub const fn as_str(self) -> &'static str {
        match self {
            StepMode::Local => "local",
            StepMode::WarmStart => "warm-start",
            StepMode::Recomputed => "recomputed",
            StepMode::Restarted => "restarted",
            StepMode::Failed => "failed",
            StepMode::Missing => "missing",
        }
    }

    /// The mode's number: its place in [`StepMode::ALL`] and its wire code.
    pub const fn code(self) -> u8 {
        self as u8
    }

    /// The mode numbered `code`, or `None` if no mode has it (a corrupt or newer message).
    pub const fn from_code(code: u8) -> Option<StepMode> {
        match code {
            0 => Some(StepMode::Local),
            1 => Some(StepMode::WarmStart),
            2 => Some(StepMode::Recomputed),
            3 => Some(StepMode::Restarted),
            4 => Some(StepMode::Failed),
            5 => Some(StepMode::Missing),
            _ => None,
        }
    }

    /// Index in [`StepMode::ALL`] (the code, as an index).
    pub const fn index(self) -> usize {
        self as usize
    }

    /// `restarted` or `failed`: the decrease certificate was lost.
    pub const fn is_failure(self) -> bool {
        matches!(self, StepMode::Restarted | StepMode::Failed)
    }
}

impl fmt::Display for StepMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A word that names no [`StepMode`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParseStepModeError {
    /// The word given.
    pub word: String,
}

impl fmt::Display for ParseStepModeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "unknown step mode `{}` (expected one of", self.word)?;
        for (i, m) in StepMode::ALL.iter().enumerate() {
            let sep = if i == 0 { " " } else { ", " };
            write!(f, "{sep}`{m}`")?;
        }
        f.write_str(")")
    }
}

impl std::error::Error for ParseStepModeError {}

impl FromStr for StepMode {
    type Err = ParseStepModeError;

    fn from_str(word: &str) -> Result<Self, Self::Err> {
        StepMode::ALL
            .into_iter()
            .find(|m| m.as_str() == word)
            .ok_or_else(|| ParseStepModeError {
                word: word.to_owned(),
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn words_codes_and_serde_agree() {
        for (i, m) in StepMode::ALL.into_iter().enumerate() {
            assert_eq!(m.index(), i);
            assert_eq!(StepMode::from_code(m.code()), Some(m));
            assert_eq!(m.as_str().parse::<StepMode>(), Ok(m));
            assert_eq!(m.to_string(), m.as_str());
            let json = serde_json::to_string(&m).unwrap_or_default();
            assert_eq!(json, format!("\"{}\"", m.as_str()));
        }
        assert_eq!(StepMode::Missing.code(), 5);
        assert_eq!(StepMode::from_code(6), None);
        assert!("lokal".parse::<StepMode>().is_err());
    }
}
