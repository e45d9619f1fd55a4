//! The rows of a robustness campaign: many closed-loop runs of one scenario, sweeping one
//! parameter (a disturbance bound, a payload mass, an initial state) or only the seeds.
//! The application writes them, the campaign figure reads them.
//!
//! The campaign document (`campaign.json`, written by `feasible campaign`, read by
//! `feasible plot --campaign`):
//!
//! ```json
//! {
//!   "scenario": "arm7-reach-push",
//!   "parameter": "disturbance.push.force_n",
//!   "unit": "N",
//!   "runs": [
//!     {"value": 10.0, "seed": 1, "passed": true, "entered_w_s": 1.9,
//!      "max_violation": 0.0,
//!      "counts": {"local": 1800, "warm-start": 190, "recomputed": 9, "restarted": 1, "failed": 0},
//!      "failures": []},
//!     {"value": 40.0, "seed": 1, "passed": false, "entered_w_s": null,
//!      "max_violation": 0.02, "counts": {"failed": 3},
//!      "failures": ["max_state_violation: 0.02 > 1e-6"]}
//!   ]
//! }
//! ```
//!
//! `parameter` is the swept field (`null` when only seeds vary; `value` is then the seed).
//! `run` is the run's index in the campaign's run list (what shards are merged by), and
//! `"partial": true` marks a campaign that was interrupted before all its runs finished.
//! Per run, only `value` and `passed` are required; unknown keys are ignored so the
//! campaign runner may add columns.

use serde::{Deserialize, Serialize};

/// Steps per mode in one run (keys as in traces: `local`, `warm-start`, ...).
///
/// Not the run summary's counts: a campaign runs in process, where no step is `missing`,
/// and its document has never had that key.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(default, rename_all = "kebab-case")]
pub struct CampaignCounts {
    /// Steps with the local law.
    pub local: u64,
    /// Steps that kept the shifted plan.
    pub warm_start: u64,
    /// Steps that solved for a plan meeting the decrease.
    pub recomputed: u64,
    /// Steps that gave up the decrease.
    pub restarted: u64,
    /// Steps without a feasible plan.
    pub failed: u64,
}

/// One closed-loop run of a campaign.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct CampaignRun {
    /// Index of the run in the campaign's run list (values in order, the seeds of each
    /// value in order): what sharded campaigns are merged by.
    #[serde(default)]
    pub run: Option<u64>,
    /// Value of the swept parameter (the seed when only seeds vary).
    pub value: f64,
    /// Seed of the run's random disturbances.
    #[serde(default)]
    pub seed: Option<u64>,
    /// Whether every expectation of the scenario held.
    pub passed: bool,
    /// Time at which the state entered `W` (none: never).
    #[serde(default)]
    pub entered_w_s: Option<f64>,
    /// Largest constraint violation over the run.
    #[serde(default)]
    pub max_violation: Option<f64>,
    /// Steps per mode.
    #[serde(default)]
    pub counts: CampaignCounts,
    /// The expectations that failed, one message each.
    #[serde(default)]
    pub failures: Vec<String>,
    /// Largest violation of the state constraints `X` over the run.
    #[serde(default)]
    pub max_state_violation: Option<f64>,
    /// Largest violation of the input constraints `U` over the run.
    #[serde(default)]
    pub max_input_violation: Option<f64>,
    /// Failure steps (modes `restarted` and `failed` at `k >= 1`).
    #[serde(default)]
    pub failure_count: Option<u64>,
    /// `||x_K||` at the end of the run.
    #[serde(default)]
    pub final_state_norm: Option<f64>,
    /// Why the run stopped before its end (none: it ran to the end).
    #[serde(default)]
    pub error: Option<String>,
}

/// A campaign: the scenario, the swept parameter and the runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Campaign {
    /// Scenario name.
    pub scenario: String,
    /// The swept field (none: only the seeds vary).
    #[serde(default)]
    pub parameter: Option<String>,
    /// Unit of the swept field, for the axis label.
    #[serde(default)]
    pub unit: Option<String>,
    /// The runs, in any order.
    pub runs: Vec<CampaignRun>,
    /// The campaign was interrupted: `runs` holds the runs that finished, not all it planned.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub partial: bool,
}
