//! What a trace alone does not say: names, constraint bounds, the title, panel grouping.
//!
//! Everything here is optional. A trace plotted without it gets generic names (`x1`, `u1`)
//! and no bounds: nothing is drawn that the caller did not state.

use serde::{Deserialize, Serialize};

use crate::error::PlotError;
use crate::trace::TerminalMarks;

/// A closed interval `[lower, upper]`; an infinite end is unbounded and not drawn.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Bound {
    /// Lower end (may be `-inf`).
    pub lower: f64,
    /// Upper end (may be `+inf`).
    pub upper: f64,
}

impl Bound {
    /// `[lower, upper]`.
    pub const fn new(lower: f64, upper: f64) -> Self {
        Self { lower, upper }
    }

    /// `[-b, b]`.
    pub const fn symmetric(b: f64) -> Self {
        Self {
            lower: -b,
            upper: b,
        }
    }

    /// The finite ends, lower first.
    pub(crate) fn finite_ends(self) -> impl Iterator<Item = f64> {
        [self.lower, self.upper]
            .into_iter()
            .filter(|v| v.is_finite())
    }
}

/// A group of states drawn in one panel (e.g. joint positions and joint velocities of a
/// robot, which have different units).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PanelSpec {
    /// The panel's y-axis label, e.g. `q - q* [rad]`.
    pub label: String,
    /// Indices into the state vector, in legend order.
    pub states: Vec<usize>,
}

/// Labels and bounds for a trace figure.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlotMeta {
    /// Figure title (none: no title band).
    pub title: Option<String>,
    /// One name per state (empty: `x1`, `x2`, ..., or `x` for a single state).
    pub state_names: Vec<String>,
    /// One name per input (empty: `u1`, `u2`, ..., or `u` for a single input).
    pub input_names: Vec<String>,
    /// State constraints: empty (none drawn), one (the same for every state) or one per state.
    pub x_bounds: Vec<Bound>,
    /// Input constraints: empty, one for all inputs, or one per input.
    pub u_bounds: Vec<Bound>,
    /// State panels (empty: one panel with every state, labelled `state x`).
    pub state_panels: Vec<PanelSpec>,
    /// Label of the input panel's y axis (none: `input u`).
    pub input_label: Option<String>,
    /// Label of the time axis (none: `time t [s]`).
    pub time_label: Option<String>,
    /// How the terminal set is described in the legend, e.g. `W = {|x|_inf <= 0.225}`
    /// (none: `terminal set W`).
    pub terminal_set_label: Option<String>,
    /// Which steps count as inside `W` for the shading and the entry line.
    pub terminal_marks: TerminalMarks,
}

impl PlotMeta {
    /// The layout for a robot of `dof` joints, whose state is `x = (q - q*, qd)` and input
    /// `u = tau - g(q*)` (ARCHITECTURE.md, "The control step"): a panel of joint position errors, one of joint
    /// velocities, the torques below, every series named by its joint (`joint_names`, or
    /// `j1`, `j2`, ... when empty).
    pub fn robot(dof: usize, joint_names: &[String]) -> Self {
        let names: Vec<String> = (0..dof)
            .map(|i| {
                joint_names
                    .get(i)
                    .cloned()
                    .unwrap_or_else(|| format!("j{}", i + 1))
            })
            .collect();
        Self {
            state_names: names.iter().chain(&names).cloned().collect(),
            input_names: names,
            state_panels: vec![
                PanelSpec {
                    label: "q - q* [rad]".into(),
                    states: (0..dof).collect(),
                },
                PanelSpec {
                    label: "qd [rad/s]".into(),
                    states: (dof..2 * dof).collect(),
                },
            ],
            input_label: Some("τ - g(q*) [N m]".into()),
            ..Self::default()
        }
    }

    /// Name of state `i` of `n` (default `x1`, `x2`, ...; `x` when `n = 1`).
    pub fn state_name(&self, i: usize, n: usize) -> String {
        name_or_default(&self.state_names, "x", i, n)
    }

    /// Name of input `j` of `m` (default `u1`, `u2`, ...; `u` when `m = 1`).
    pub fn input_name(&self, j: usize, m: usize) -> String {
        name_or_default(&self.input_names, "u", j, m)
    }

    /// Bound of state `i`, if stated.
    pub fn x_bound(&self, i: usize) -> Option<Bound> {
        pick(&self.x_bounds, i)
    }

    /// Bound of input `j`, if stated.
    pub fn u_bound(&self, j: usize) -> Option<Bound> {
        pick(&self.u_bounds, j)
    }

    /// Checks the lists against the trace's dimensions `n` (states) and `m` (inputs).
    pub fn validate(&self, n: usize, m: usize) -> Result<(), PlotError> {
        check_len("meta: state_names", self.state_names.len(), n, false)?;
        check_len("meta: input_names", self.input_names.len(), m, false)?;
        check_len("meta: x_bounds", self.x_bounds.len(), n, true)?;
        check_len("meta: u_bounds", self.u_bounds.len(), m, true)?;
        for (what, bounds) in [("x_bounds", &self.x_bounds), ("u_bounds", &self.u_bounds)] {
            for (i, b) in bounds.iter().enumerate() {
                if b.lower.is_nan() || b.upper.is_nan() || b.lower > b.upper {
                    return Err(PlotError::invalid(
                        format!("meta: {what}[{i}]"),
                        format!(
                            "[{}, {}] is not an interval (lower must be <= upper, no NaN)",
                            b.lower, b.upper
                        ),
                    ));
                }
            }
        }
        for (p, panel) in self.state_panels.iter().enumerate() {
            if panel.states.is_empty() {
                return Err(PlotError::invalid(
                    format!("meta: state_panels[{p}] ({})", panel.label),
                    "lists no states",
                ));
            }
            if let Some(&bad) = panel.states.iter().find(|&&i| i >= n) {
                return Err(PlotError::invalid(
                    format!("meta: state_panels[{p}] ({})", panel.label),
                    format!("state index {bad} is out of range: the trace has {n} states"),
                ));
            }
        }
        Ok(())
    }
}

/// `names[i]`, else `{stem}{i + 1}` (`stem` alone when there is one component of `count`).
fn name_or_default(names: &[String], stem: &str, i: usize, count: usize) -> String {
    names.get(i).cloned().unwrap_or_else(|| {
        if count == 1 {
            stem.into()
        } else {
            format!("{stem}{}", i + 1)
        }
    })
}

fn pick(bounds: &[Bound], i: usize) -> Option<Bound> {
    match bounds {
        [] => None,
        [one] => Some(*one),
        many => many.get(i).copied(),
    }
}

fn check_len(place: &str, got: usize, want: usize, one_ok: bool) -> Result<(), PlotError> {
    if got == 0 || got == want || (one_ok && got == 1) {
        return Ok(());
    }
    let allowed = if one_ok {
        format!("0, 1 or {want}")
    } else {
        format!("0 or {want}")
    };
    Err(PlotError::invalid(
        place,
        format!("has {got} entries; the trace needs {allowed}"),
    ))
}
