//! The declared fallback of the suboptimal controllers.

use serde::{Deserialize, Serialize};

/// What the controller applies when no feasible plan exists (mode `failed`): the
/// scenario's `[controller] fallback` and the controller's option are this one type, so
/// a new choice needs no converter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Fallback {
    /// The initial guess (shifted previous plan, or local-law rollout) saturated into `U`.
    #[default]
    SaturatedGuess,
    /// The local law `h_L(x)` saturated into `U` (0 for classical MPC).
    SaturatedLocalLaw,
}
