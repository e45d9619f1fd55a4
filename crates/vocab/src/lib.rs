//! `feasible-vocab`: the words the feasible crates share, defined once.
//!
//! Every crate that reports, sends, records, summarises or draws a control step names
//! its mode with [`StepMode`]; the scenario file and the controller name the fallback
//! with [`Fallback`] and the terminal set with [`TerminalKind`]; the trace line the runner writes is the [`TraceRecord`] the figures
//! read; the campaign document is [`Campaign`]; every percentile is [`nearest_rank`].
//! The crate depends on serde alone so that the lowest crates (`ipc`, `mpc`) can use it
//! without pulling in each other.

pub mod campaign;
mod fallback;
mod mode;
mod stats;
mod terminal;
pub mod trace;

pub use campaign::{Campaign, CampaignCounts, CampaignRun};
pub use fallback::Fallback;
pub use mode::{ParseStepModeError, StepMode};
pub use stats::nearest_rank;
pub use terminal::TerminalKind;
pub use trace::{TraceError, TraceRecord, parse_trace, read_trace, write_trace};
