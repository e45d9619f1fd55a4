//! `feasible-plot`: figures an engineer can read from closed-loop runs of suboptimal MPC.
//!
//! The problem: the paper (Scokaert, Mayne, Rawlings, *Suboptimal MPC — feasibility implies
//! stability*) argues with pictures of states and inputs against time (its Figs. 1–6): the
//! state must stay in `X`, the input in `U`, the state must reach the terminal set `W` in
//! finite time, after which the local law `h_L` holds it there, and each step either keeps
//! the shifted plan (`warm-start`), computes one that meets the decrease
//! `phi(x_k, pi_k) <= phi(x_{k-1}, pi_{k-1}) - mu L(x_{k-1}, u_{k-1})` (`recomputed`),
//! gives the decrease up (`restarted`) or finds no feasible plan at all (`failed`).
//! A figure of a run has to show all of that at a glance; a figure of a campaign has to
//! show up to which disturbance the controller holds.
//!
//! * [`plot_trace`] / [`plot_trace_file`]: one panel of states `x_i(t)` (or several, see
//!   [`PanelSpec`]), one of inputs `u_j(t)` drawn as steps (the input is held over a
//!   period), dashed constraint bounds from [`PlotMeta`], the steps spent in `W` shaded and
//!   the first entry marked, and a strip with the mode of every step, coloured by
//!   [`mode_colour`], with a legend counting each mode.
//! * [`plot_campaign`]: the fraction of runs that passed against the swept parameter, with
//!   a 95 % Wilson band, the fraction of runs with a failed step, and where it stops holding.
//! * Inputs: the trace JSONL of `sim-loop --trace` ([`feasible_vocab::read_trace`], format
//!   in [`feasible_vocab::trace`]), the campaign JSON ([`read_campaign`], format in
//!   [`feasible_vocab::campaign`]) and, with the `rrd`
//!   feature, a rerun recording ([`trace_from_recording`]).
//!
//! Text is drawn with DejaVu Sans embedded in the library (plotters' `ab_glyph` backend),
//! so no system font or fontconfig is needed. PNGs are written with the `png` crate.
//!
//! ```no_run
//! # fn main() -> Result<(), feasible_plot::PlotError> {
//! use std::path::Path;
//! use feasible_plot::{plot_trace_file, Bound, PlotMeta, PlotOptions};
//! let opts = PlotOptions {
//!     meta: PlotMeta {
//!         title: Some("Example 1: suboptimal dual-mode MPC".into()),
//!         x_bounds: vec![Bound::symmetric(1.0)],
//!         u_bounds: vec![Bound::symmetric(0.5)],
//!         ..PlotMeta::default()
//!     },
//!     ..PlotOptions::default()
//! };
//! plot_trace_file(Path::new("trace.jsonl"), Path::new("fig.png"), &opts)?;
//! # Ok(())
//! # }
//! ```

pub mod campaign;
mod error;
mod image;
mod legend;
mod meta;
#[cfg(feature = "rrd")]
mod recording;
mod style;
pub mod trace;
mod trace_figure;

pub use campaign::{
    CurvePoint, campaign_curve, holds_up_to, plot_campaign, read_campaign, render_campaign,
    wilson95,
};
pub use error::PlotError;
pub use image::{Figure, png_size, read_png};
pub use meta::{Bound, PanelSpec, PlotMeta};
#[cfg(feature = "rrd")]
pub use recording::trace_from_recording;
pub use style::mode_colour;
pub use trace::{TerminalMarks, inside_w, mode_counts, terminal_entry};
pub use trace_figure::{
    DEFAULT_SIZE, MAX_SIDE, MIN_SIZE, PlotOptions, plot_trace, plot_trace_file, render_trace,
};
