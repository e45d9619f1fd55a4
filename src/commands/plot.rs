//! `feasible plot TRACE.jsonl|RECORDING.rrd -o FIG.png`: the paper's figure of a run
//! (states and inputs against time, bounds, terminal-set entry, step modes), and
//! `feasible plot --campaign CAMPAIGN.json -o FIG.png`: a campaign's success-rate curve.

use std::path::{Path, PathBuf};

use anyhow::Context;

use feasible_plot::{Bound, PlotError, PlotMeta, TerminalMarks};
use feasible_vocab::{StepMode, TraceRecord};

use crate::exit::{Failure, OK};

/// Arguments of `feasible plot`.
#[derive(Debug, clap::Args)]
pub struct PlotArgs {
    /// The run: a trace written by `sim-loop --trace` (JSON lines) or a recording (`.rrd`).
    #[arg(
        value_name = "TRACE.jsonl|RECORDING.rrd",
        required_unless_present = "campaign"
    )]
    pub input: Option<PathBuf>,
    /// Plot the success-rate curve of a campaign table (`feasible campaign`'s JSON) instead.
    #[arg(long, value_name = "CAMPAIGN.json", conflicts_with = "input")]
    pub campaign: Option<PathBuf>,
    /// The PNG to write.
    #[arg(short = 'o', long = "output", value_name = "FIG.png")]
    pub output: PathBuf,
    /// Figure title (default: none for a trace, the scenario for a recording).
    #[arg(long)]
    pub title: Option<String>,
    /// State constraint |x_i| <= B drawn dashed: one B for every state or one per state
    /// (`B1,B2,...`; `inf` for none).
    #[arg(long = "x-bound", value_name = "B|B1,B2,...", value_parser = bounds)]
    pub x_bound: Option<Bounds>,
    /// Input constraint |u_j| <= B: one B for every input or one per input.
    #[arg(long = "u-bound", value_name = "B|B1,B2,...", value_parser = bounds)]
    pub u_bound: Option<Bounds>,
    /// Labels, bounds and panels from a JSON file (`feasible_plot::PlotMeta`); the options
    /// below override it.
    #[arg(long, value_name = "META.json")]
    pub meta: Option<PathBuf>,
    /// A robot run (`x = (q - q*, qd)`, `u = tau - g(q*)`): panels for joint positions,
    /// velocities and torques, series named by these joints (`--joints ""` for j1, j2, ...).
    #[arg(long, value_name = "J1,J2,...", value_delimiter = ',')]
    pub joints: Option<Vec<String>>,
    /// State names for the legend, comma-separated (default x1, x2, ...).
    #[arg(long, value_name = "N1,N2,...", value_delimiter = ',')]
    pub state_names: Vec<String>,
    /// Input names for the legend, comma-separated (default u1, u2, ...).
    #[arg(long, value_name = "N1,N2,...", value_delimiter = ',')]
    pub input_names: Vec<String>,
    /// Which steps are shaded as inside the terminal set W: `mode` (steps in mode `local`),
    /// `level` (terminal level <= 1; not for classical MPC) or `off`.
    #[arg(long, value_name = "mode|level|off", default_value = "mode", value_parser = terminal_marks)]
    pub terminal_marks: TerminalMarks,
    /// Figure width in pixels.
    #[arg(long, default_value_t = feasible_plot::DEFAULT_SIZE.0)]
    pub width: u32,
    /// Figure height in pixels.
    #[arg(long, default_value_t = feasible_plot::DEFAULT_SIZE.1)]
    pub height: u32,
}

/// Symmetric bounds from `--x-bound` / `--u-bound`.
#[derive(Debug, Clone, PartialEq)]
pub struct Bounds(pub Vec<Bound>);

/// Parses `B` or `B1,B2,...` (each > 0, or `inf` for unbounded) into `[-B, B]` intervals.
pub fn bounds(s: &str) -> Result<Bounds, String> {
    s.split(',')
        .enumerate()
        .map(|(i, item)| {
            let item = item.trim();
            let v: f64 = item
                .parse()
                .map_err(|_| format!("entry {}: '{item}' is not a number", i + 1))?;
            if v > 0.0 {
                Ok(Bound::symmetric(v))
            } else {
                Err(format!(
                    "entry {}: a bound must be > 0 (or inf), got '{item}'",
                    i + 1
                ))
            }
        })
        .collect::<Result<Vec<_>, _>>()
        .map(Bounds)
}

/// Parses `--terminal-marks`.
pub fn terminal_marks(s: &str) -> Result<TerminalMarks, String> {
    match s {
        "mode" => Ok(TerminalMarks::Mode),
        "level" => Ok(TerminalMarks::Level),
        "off" => Ok(TerminalMarks::Off),
        other => Err(format!("expected mode, level or off, got '{other}'")),
    }
}

/// Runs `feasible plot`.
pub fn run(a: &PlotArgs) -> Result<u8, Failure> {
    let size = (a.width, a.height);
    if let Some(path) = &a.campaign {
        let campaign = feasible_plot::read_campaign(path).map_err(failure)?;
        let mut campaign = campaign;
        if let Some(t) = &a.title {
            campaign.scenario.clone_from(t);
        }
        feasible_plot::plot_campaign(&campaign, &a.output, size).map_err(failure)?;
        let curve = feasible_plot::campaign_curve(&campaign);
        let holds = feasible_plot::holds_up_to(&curve).map_or_else(
            || "fails at the first value".into(),
            |v| format!("all pass up to {v}"),
        );
        println!(
            "wrote {} ({}x{}): {} runs at {} values, {holds}",
            a.output.display(),
            a.width,
            a.height,
            campaign.runs.len(),
            curve.len()
        );
        return Ok(OK);
    }
    let Some(input) = &a.input else {
        return Err(Failure::bad_input(anyhow::anyhow!(
            "give a trace or recording, or --campaign CAMPAIGN.json"
        )));
    };
    let (trace, mut meta) = load(input)?;
    if let Some(path) = &a.meta {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("{}: cannot read", path.display()))
            .map_err(Failure::bad_input)?;
        meta = serde_json::from_str(&text)
            .with_context(|| format!("{}", path.display()))
            .map_err(Failure::bad_input)?;
    }
    if let Some(joints) = &a.joints {
        let n = trace.first().map_or(0, |r| r.x.len());
        let names: Vec<String> = joints.iter().filter(|j| !j.is_empty()).cloned().collect();
        let dof = if names.is_empty() { n / 2 } else { names.len() };
        if n != 2 * dof {
            return Err(Failure::bad_input(anyhow::anyhow!(
                "{}: --joints: the trace has {n} states, a robot of {dof} joints has {}",
                input.display(),
                2 * dof
            )));
        }
        let robot = PlotMeta::robot(dof, &names);
        meta.state_names = robot.state_names;
        meta.input_names = robot.input_names;
        meta.state_panels = robot.state_panels;
        meta.input_label = robot.input_label;
    }
    if let Some(t) = &a.title {
        meta.title = Some(t.clone());
    }
    meta.terminal_marks = a.terminal_marks;
    if let Some(Bounds(b)) = &a.x_bound {
        meta.x_bounds.clone_from(b);
    }
    if let Some(Bounds(b)) = &a.u_bound {
        meta.u_bounds.clone_from(b);
    }
    if !a.state_names.is_empty() {
        meta.state_names.clone_from(&a.state_names);
    }
    if !a.input_names.is_empty() {
        meta.input_names.clone_from(&a.input_names);
    }
    let place = |e: PlotError| match e {
        // Meta errors come from the command line here.
        PlotError::Invalid { place, fault } if place.starts_with("meta: ") => {
            let opt = match place.trim_start_matches("meta: ") {
                "x_bounds" => "--x-bound",
                "u_bounds" => "--u-bound",
                "state_names" => "--state-names",
                "input_names" => "--input-names",
                other => {
                    return failure(PlotError::Invalid {
                        place: other.into(),
                        fault,
                    });
                }
            };
            Failure::bad_input(anyhow::anyhow!("{}: {opt}: {fault}", input.display()))
        }
        PlotError::Invalid { place, fault } if place == "figure size" => {
            Failure::bad_input(anyhow::anyhow!("--width/--height: {fault}"))
        }
        other => failure(other),
    };
    feasible_plot::plot_trace(&trace, &meta, &a.output, size).map_err(place)?;
    let counts = feasible_plot::mode_counts(&trace);
    let modes: Vec<String> = StepMode::ALL
        .iter()
        .zip(counts)
        .filter(|(_, c)| *c > 0)
        .map(|(m, c)| format!("{} {c}", m.as_str()))
        .collect();
    println!(
        "wrote {} ({}x{}): {} steps ({})",
        a.output.display(),
        a.width,
        a.height,
        trace.len(),
        modes.join(", ")
    );
    Ok(OK)
}

/// A trace file, or a recording when the name ends in `.rrd`.
fn load(path: &Path) -> Result<(Vec<TraceRecord>, PlotMeta), Failure> {
    if path.extension().is_some_and(|e| e == "rrd") {
        return feasible_plot::trace_from_recording(path).map_err(failure);
    }
    let trace = feasible_vocab::read_trace(path).map_err(|e| failure(PlotError::from(e)))?;
    Ok((trace, PlotMeta::default()))
}

/// Exit code 2 for bad input and unwritable output; 3 for a drawing fault of our own.
fn failure(e: PlotError) -> Failure {
    match e {
        PlotError::Draw { .. } | PlotError::Font { .. } => Failure::aborted(e),
        other => Failure::bad_input(other),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounds_parse_one_or_many() {
        assert_eq!(bounds("0.5"), Ok(Bounds(vec![Bound::symmetric(0.5)])));
        let Ok(Bounds(b)) = bounds("1, inf") else {
            panic!("two bounds")
        };
        assert_eq!(b.len(), 2);
        assert!(b[1].upper.is_infinite());
        assert!(bounds("0").is_err());
        assert!(bounds("-1").is_err());
        assert!(bounds("x").is_err());
    }
}
