//! The paper's figure of a run: states and inputs against time, constraint bounds, the
//! steps spent in the terminal set `W`, and the mode of every step.
//!
//! Layout, top to bottom: title; one panel per state group (`x_i` against `t`, markers at
//! the samples for short runs); the input panel (`u_j` as steps: the input is held over a
//! period); the mode strip (one coloured cell per step); the mode legend with counts.
//! All panels share the time axis, labelled once under the mode strip. Bounds are dashed;
//! the time spent inside `W` is shaded, and the first entry is a dashed vertical line.

use std::fmt::Display;
use std::path::Path;

use feasible_vocab::{StepMode, TraceRecord};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::HPos;

use crate::error::PlotError;
use crate::image::Figure;
use crate::legend::{self, Item, Swatch};
use crate::meta::{Bound, PlotMeta};
use crate::style::{
    BOUND, FAMILY, GRID, INK, Sizes, W_EDGE, W_SHADE, ensure_font, mode_colour, padded, rgb,
    series_colour, tick_formatter,
};
use crate::trace::{inside_w, mode_counts, terminal_entry};

const FIG: &str = "trace figure";

/// Smallest and largest accepted figure sides, in pixels.
pub const MIN_SIZE: (u32, u32) = (320, 240);
/// Largest accepted figure side, in pixels.
pub const MAX_SIDE: u32 = 8192;
/// Default figure size, in pixels (width, height).
pub const DEFAULT_SIZE: (u32, u32) = (1200, 800);
/// Runs with at most this many steps get a marker at every sample and gaps between the
/// cells of the mode strip.
const MARKER_STEPS: usize = 150;

/// How to draw a trace file: labels and bounds, and the image size.
#[derive(Debug, Clone, PartialEq)]
pub struct PlotOptions {
    /// Names, bounds, title.
    pub meta: PlotMeta,
    /// Width and height in pixels.
    pub size: (u32, u32),
}

impl Default for PlotOptions {
    fn default() -> Self {
        Self {
            meta: PlotMeta::default(),
            size: DEFAULT_SIZE,
        }
    }
}

/// Reads the trace at `path` (as written by `sim-loop --trace`) and draws it to the PNG
/// `out`. Returns the number of steps drawn.
pub fn plot_trace_file(path: &Path, out: &Path, opts: &PlotOptions) -> Result<usize, PlotError> {
    let trace = feasible_vocab::read_trace(path)?;
    check_trace(&trace, &path.display().to_string())?;
    plot_trace(&trace, &opts.meta, out, opts.size)?;
    Ok(trace.len())
}

/// Draws `trace` as a PNG at `out`, `size = (width, height)` pixels.
pub fn plot_trace(
    trace: &[TraceRecord],
    meta: &PlotMeta,
    out: &Path,
    size: (u32, u32),
) -> Result<(), PlotError> {
    render_trace(trace, meta, size)?.write_png(out)
}

/// Draws `trace` into an RGB buffer (what [`plot_trace`] writes).
pub fn render_trace(
    trace: &[TraceRecord],
    meta: &PlotMeta,
    size: (u32, u32),
) -> Result<Figure, PlotError> {
    check_size(size)?;
    let (n, m) = check_trace(trace, "trace")?;
    meta.validate(n, m)?;
    // A tracking run's trace is in absolute coordinates (x = (q, qd), u = tau): the robot
    // layout's error labels would misname it.
    let tracking = trace.iter().any(|r| !r.steady_state.is_empty());
    let relabelled;
    let meta = if tracking {
        let mut m2 = meta.clone();
        for p in &mut m2.state_panels {
            if p.label == "q - q* [rad]" {
                p.label = "q [rad]".into();
            }
        }
        if m2.input_label.as_deref() == Some("τ - g(q*) [N m]") {
            m2.input_label = Some("τ [N m]".into());
        }
        relabelled = m2;
        &relabelled
    } else {
        meta
    };
    ensure_font()?;
    let (w, h) = size;
    let mut rgb_buf = vec![255u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb_buf, size).into_drawing_area();
        root.fill(&WHITE).fig()?;
        draw(&root, trace, meta, n, m, size)?;
        root.present().fig()?;
    }
    Ok(Figure {
        width: w,
        height: h,
        rgb: rgb_buf,
    })
}

/// Checks the figure size against [`MIN_SIZE`] and [`MAX_SIDE`].
pub(crate) fn check_size((w, h): (u32, u32)) -> Result<(), PlotError> {
    if w < MIN_SIZE.0 || h < MIN_SIZE.1 || w > MAX_SIDE || h > MAX_SIDE {
        return Err(PlotError::invalid(
            "figure size",
            format!(
                "{w}x{h} pixels is outside {}x{} ..= {MAX_SIDE}x{MAX_SIDE}",
                MIN_SIZE.0, MIN_SIZE.1
            ),
        ));
    }
    Ok(())
}

/// Checks that the trace is drawable; returns `(n, m)`, the state and input dimensions.
fn check_trace(trace: &[TraceRecord], source: &str) -> Result<(usize, usize), PlotError> {
    let Some(first) = trace.first() else {
        return Err(PlotError::Empty {
            path: source.into(),
            what: "the trace has no control steps".into(),
        });
    };
    let (n, m) = (first.x.len(), first.u.len());
    if n == 0 {
        return Err(PlotError::invalid(
            format!("{source}: step 0 (k = {})", first.k),
            "x is empty",
        ));
    }
    let mut t_prev = f64::NEG_INFINITY;
    for (i, r) in trace.iter().enumerate() {
        let place = || format!("{source}: step {i} (k = {})", r.k);
        if r.x.len() != n {
            return Err(PlotError::invalid(
                place(),
                format!("x has {} entries, step 0 has {n}", r.x.len()),
            ));
        }
        if r.u.len() != m {
            return Err(PlotError::invalid(
                place(),
                format!("u has {} entries, step 0 has {m}", r.u.len()),
            ));
        }
        if !r.t.is_finite() {
            return Err(PlotError::invalid(place(), "t is not a finite number"));
        }
        if r.t < t_prev {
            return Err(PlotError::invalid(
                place(),
                format!("t = {} goes back (the step before is at {t_prev})", r.t),
            ));
        }
        t_prev = r.t;
    }
    Ok((n, m))
}

/// Turns plotters' errors into [`PlotError::Draw`].
trait Fig<T> {
    fn fig(self) -> Result<T, PlotError>;
}

impl<T, E: Display> Fig<T> for Result<T, E> {
    fn fig(self) -> Result<T, PlotError> {
        self.map_err(|e| PlotError::draw(FIG, e))
    }
}

/// Pixel geometry shared by the panels, so that their plotting areas line up.
struct Frame {
    sizes: Sizes,
    y_label_w: u32,
    right: u32,
    x_ticks: usize,
    t0: f64,
    t_end: f64,
    /// Edge times: `edges[k]` is `t_k`, `edges[len]` the end of the last period.
    edges: Vec<f64>,
    /// Runs of consecutive steps inside `W`, as `[first, last]` step indices.
    w_runs: Vec<(usize, usize)>,
    entry: Option<usize>,
    steps: usize,
}

/// A reference line drawn in a series' colour: a target (dashed) or a steady state (dotted).
struct Overlay {
    colour: RGBColor,
    /// Dash length and gap (pixels).
    dash: (u32, u32),
    points: Vec<(f64, f64)>,
}

/// One panel's content.
struct PanelData {
    label: String,
    series: Vec<Series>,
    overlays: Vec<Overlay>,
    /// Inputs: drawn as steps held over each period.
    held: bool,
    /// Legend text of the `W` shading (first panel only).
    w_label: Option<String>,
    y: (f64, f64),
}

type Root<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

fn draw(
    root: &Root<'_>,
    trace: &[TraceRecord],
    meta: &PlotMeta,
    n: usize,
    m: usize,
    (w, h): (u32, u32),
) -> Result<(), PlotError> {
    let sizes = Sizes::for_figure(w, h);
    let edges = edges(trace);
    let t0 = edges.first().copied().unwrap_or(0.0);
    let t_end = edges.last().copied().unwrap_or(1.0);
    let marks = meta.terminal_marks;
    let mut w_runs = Vec::new();
    let mut run_start = None;
    for (i, r) in trace.iter().enumerate() {
        match (inside_w(r, marks), run_start) {
            (true, None) => run_start = Some(i),
            (false, Some(s)) => {
                w_runs.push((s, i - 1));
                run_start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = run_start {
        w_runs.push((s, trace.len() - 1));
    }
    let entry = terminal_entry(trace, marks);

    // Panels: state groups and the input panel. Colours follow the position within a
    // panel, so that joint i has the same colour in the q, qd and tau panels of a robot.
    let groups: Vec<(String, Vec<usize>)> = if meta.state_panels.is_empty() {
        vec![("state x".into(), (0..n).collect())]
    } else {
        meta.state_panels
            .iter()
            .map(|p| (p.label.clone(), p.states.clone()))
            .collect()
    };
    let mut panels: Vec<PanelData> = groups
        .iter()
        .enumerate()
        .map(|(p, (label, states))| {
            let series: Vec<Series> = states
                .iter()
                .enumerate()
                .map(|(c, &i)| Series {
                    name: meta.state_name(i, n),
                    colour: series_colour(c),
                    bound: meta.x_bound(i),
                    points: trace
                        .iter()
                        .map(|r| (r.t, r.x.get(i).copied().unwrap_or(f64::NAN)))
                        .collect(),
                })
                .collect();
            // A tracking run's target and steady state, beside the joint positions they
            // are for (state i < dof of a robot's x = (q, qd)).
            let mut overlays = Vec::new();
            for (c, &i) in states.iter().enumerate() {
                for (pick, dash) in [(0usize, (9u32, 5u32)), (1, (2, 4))] {
                    let value = |r: &TraceRecord| {
                        let v = if pick == 0 {
                            &r.target
                        } else {
                            &r.steady_state
                        };
                        v.get(i).copied()
                    };
                    if trace.iter().any(|r| value(r).is_some()) {
                        overlays.push(Overlay {
                            colour: series_colour(c),
                            dash,
                            points: trace
                                .iter()
                                .map(|r| (r.t, value(r).unwrap_or(f64::NAN)))
                                .collect(),
                        });
                    }
                }
            }
            PanelData {
                label: label.clone(),
                y: y_range(&series),
                series,
                overlays,
                held: false,
                w_label: (p == 0 && entry.is_some()).then(|| terminal_legend(meta, trace, entry)),
            }
        })
        .collect();
    if m > 0 {
        let series: Vec<Series> = (0..m)
            .map(|j| Series {
                name: meta.input_name(j, m),
                colour: series_colour(j),
                bound: meta.u_bound(j),
                points: trace
                    .iter()
                    .map(|r| (r.t, r.u.get(j).copied().unwrap_or(f64::NAN)))
                    .collect(),
            })
            .collect();
        panels.push(PanelData {
            label: meta.input_label.clone().unwrap_or_else(|| "input u".into()),
            y: y_range(&series),
            series,
            overlays: Vec::new(),
            held: true,
            w_label: None,
        });
    }

    // Room for the widest tick label of any panel, so that the plot areas line up.
    let widest = panels
        .iter()
        .map(|p| {
            let f = tick_formatter(p.y.0, p.y.1);
            [p.y.0, p.y.1, 0.5 * (p.y.0 + p.y.1)]
                .iter()
                .map(|v| legend::text_width(root, &f(v), sizes.tick))
                .max()
                .unwrap_or(0)
        })
        .max()
        .unwrap_or(0);
    let frame = Frame {
        sizes,
        y_label_w: (f64::from(widest.max(0) as u32) + sizes.tick * 1.0 + sizes.label * 1.9) as u32,
        right: (sizes.tick * 1.5) as u32,
        x_ticks: ((f64::from(w) / (sizes.tick * 7.0)) as usize).clamp(4, 16),
        t0,
        t_end,
        edges,
        w_runs,
        entry,
        steps: trace.len(),
    };

    // Vertical budget.
    let title_h = if meta.title.is_some() {
        (sizes.title * 2.2) as u32
    } else {
        (sizes.tick * 0.8) as u32
    };
    let legend_h = (sizes.legend * 2.4) as u32;
    let strip_plot_h = (sizes.label * 1.6).max(f64::from(h) * 0.045) as u32;
    let strip_h = strip_plot_h + x_axis_h(sizes);
    let body_h = h.saturating_sub(title_h + legend_h + strip_h);

    let (title_area, rest) = root.split_vertically(title_h);
    let (body, rest) = rest.split_vertically(body_h);
    let (strip_area, legend_area) = rest.split_vertically(strip_h);

    if let Some(title) = &meta.title {
        legend::text(
            &title_area,
            title,
            ((w / 2) as i32, (title_h / 2) as i32),
            sizes.title,
            HPos::Center,
        )
        .fig()?;
    }

    // State panels weigh 1.25, the input panel 1.
    let weights: Vec<f64> = panels
        .iter()
        .map(|p| if p.held { 1.0 } else { 1.25 })
        .collect();
    let total: f64 = weights.iter().sum();
    let mut rest = body;
    for (i, (p, wgt)) in panels.iter().zip(&weights).enumerate() {
        let area = if i + 1 == weights.len() {
            rest.clone()
        } else {
            let ph = (f64::from(body_h) * wgt / total) as u32;
            let (a, r) = rest.split_vertically(ph);
            rest = r;
            a
        };
        panel(root, &area, &frame, p)?;
    }

    mode_strip(&strip_area, &frame, trace, meta)?;
    let counts = mode_counts(trace);
    let items: Vec<Item> = StepMode::ALL
        .iter()
        .zip(counts)
        .map(|(&mode, c)| {
            Item::new(
                Swatch::Fill(rgb(mode_colour(mode))),
                format!("{} ({c})", mode.as_str()),
            )
        })
        .collect();
    let left = frame.y_label_w as i32 + (sizes.tick * 0.5) as i32;
    legend::legend_row(
        &legend_area,
        &items,
        (left, w as i32 - frame.right as i32),
        (legend_h / 2) as i32,
        sizes,
    )
    .fig()?;
    Ok(())
}

/// Height of the time axis under the mode strip (ticks and the axis label).
fn x_axis_h(s: Sizes) -> u32 {
    (s.tick * 1.3 + s.label * 1.5) as u32
}

/// The legend text for the shading and the entry line.
fn terminal_legend(meta: &PlotMeta, trace: &[TraceRecord], entry: Option<usize>) -> String {
    let set = meta
        .terminal_set_label
        .clone()
        .unwrap_or_else(|| "W".into());
    match entry.and_then(|i| trace.get(i)) {
        Some(r) => format!("in {set} (enters at k = {})", r.k),
        None => format!("{set} not entered"),
    }
}

struct Series {
    name: String,
    colour: RGBColor,
    bound: Option<Bound>,
    points: Vec<(f64, f64)>,
}

/// Edge times `t_0 .. t_{K-1}, t_end`: the last period is as long as the one before it
/// (1 s for a one-step trace).
fn edges(trace: &[TraceRecord]) -> Vec<f64> {
    let mut e: Vec<f64> = trace.iter().map(|r| r.t).collect();
    let last = e.last().copied().unwrap_or(0.0);
    let dt = match e.len() {
        0 | 1 => 1.0,
        len => {
            let prev = e.get(len - 2).copied().unwrap_or(last - 1.0);
            if last > prev { last - prev } else { 1.0 }
        }
    };
    e.push(last + dt);
    e
}

/// Splits a polyline at non-finite values.
fn segments(points: impl IntoIterator<Item = (f64, f64)>) -> Vec<Vec<(f64, f64)>> {
    let mut out = vec![Vec::new()];
    for (x, y) in points {
        if y.is_finite() {
            if let Some(seg) = out.last_mut() {
                seg.push((x, y));
            }
        } else if out.last().is_some_and(|s| !s.is_empty()) {
            out.push(Vec::new());
        }
    }
    out.retain(|s| !s.is_empty());
    out
}

/// The held-input polyline of `points` over `edges`.
fn step_points(points: &[(f64, f64)], edges: &[f64]) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(points.len() * 2);
    for (k, &(t, v)) in points.iter().enumerate() {
        let t_next = edges.get(k + 1).copied().unwrap_or(t);
        out.push((t, v));
        out.push((t_next, v));
    }
    out
}

fn y_range(series: &[Series]) -> (f64, f64) {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for s in series {
        for &(_, v) in &s.points {
            if v.is_finite() {
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
        if let Some(b) = s.bound {
            for v in b.finite_ends() {
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
    }
    padded(lo, hi, 0.08)
}

fn panel(root: &Root<'_>, area: &Root<'_>, frame: &Frame, p: &PanelData) -> Result<(), PlotError> {
    let s = frame.sizes;
    let (ylo, yhi) = p.y;
    // The rotated y label must fit the panel's height: shrink it if it does not.
    let room = f64::from(area.dim_in_pixel().1) - s.tick * 1.2;
    let label_w = f64::from(legend::text_width(root, &p.label, s.label).max(1) as u32);
    let label_size = if label_w > room * 0.92 {
        (s.label * room * 0.92 / label_w).max(8.0)
    } else {
        s.label
    };
    let mut chart = ChartBuilder::on(area)
        .margin_top((s.tick * 0.6) as u32)
        .margin_bottom((s.tick * 0.6) as u32)
        .margin_right(frame.right)
        .margin_left((frame.sizes.tick * 0.5) as u32)
        .x_label_area_size(0)
        .y_label_area_size(frame.y_label_w)
        .build_cartesian_2d(frame.t0..frame.t_end, ylo..yhi)
        .fig()?;
    let mut items: Vec<Item> = Vec::new();

    // Time inside W, under everything else.
    for &(a, b) in &frame.w_runs {
        let (ta, tb) = (
            frame.edges.get(a).copied().unwrap_or(frame.t0),
            frame.edges.get(b + 1).copied().unwrap_or(frame.t_end),
        );
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(ta, ylo), (tb, yhi)],
                W_SHADE.filled(),
            )))
            .fig()?;
    }
    if let Some(text) = &p.w_label {
        let swatch = if frame.w_runs.is_empty() {
            Swatch::Dash(GRID)
        } else {
            Swatch::Fill(W_SHADE)
        };
        items.push(Item::new(swatch, text.clone()));
    }

    let fmt = tick_formatter(ylo, yhi);
    chart
        .configure_mesh()
        .x_labels(frame.x_ticks)
        .y_labels(6)
        .max_light_lines(0)
        .bold_line_style(GRID.stroke_width(1))
        .axis_style(INK.stroke_width(1))
        .y_desc(p.label.clone())
        .y_label_formatter(&fmt)
        .y_label_offset((s.tick * legend::CENTRE_DY).round() as i32)
        .label_style((FAMILY, s.tick).into_font().color(&INK))
        .axis_desc_style((FAMILY, label_size).into_font().color(&INK))
        .draw()
        .fig()?;

    // The first entry into W.
    if let Some(entry) = frame.entry
        && let Some(&te) = frame.edges.get(entry)
    {
        chart
            .draw_series(DashedLineSeries::new(
                [(te, ylo), (te, yhi)],
                6,
                4,
                W_EDGE.stroke_width(2),
            ))
            .fig()?;
    }

    // Bounds: one grey dashed pair when every series has the same bound, else dashed in
    // each series' colour (the colour says whose).
    let bounds: Vec<Bound> = p.series.iter().filter_map(|s| s.bound).collect();
    let shared = bounds.len() == p.series.len() && bounds.windows(2).all(|w| w.first() == w.get(1));
    for sr in &p.series {
        let Some(b) = sr.bound else { continue };
        let colour = if shared { BOUND } else { sr.colour };
        for v in b.finite_ends() {
            chart
                .draw_series(DashedLineSeries::new(
                    [(frame.t0, v), (frame.t_end, v)],
                    8,
                    5,
                    colour.stroke_width(2),
                ))
                .fig()?;
        }
        if shared {
            if b.finite_ends().next().is_some() {
                items.push(Item::new(Swatch::Dash(BOUND), bound_text(b)));
            }
            break;
        }
    }
    if !shared && !bounds.is_empty() {
        items.push(Item::new(Swatch::Dash(BOUND), "bounds (series colour)"));
    }

    let mut pixels: Vec<(i32, i32)> = Vec::new();
    for sr in &p.series {
        let style = sr.colour.stroke_width(2);
        let pts = if p.held {
            step_points(&sr.points, &frame.edges)
        } else {
            sr.points.clone()
        };
        pixels.extend(
            pts.iter()
                .filter(|q| q.1.is_finite())
                .map(|q| chart.backend_coord(q)),
        );
        for seg in segments(pts) {
            chart.draw_series(LineSeries::new(seg, style)).fig()?;
        }
        if !p.held && frame.steps <= MARKER_STEPS {
            let r = (s.tick * 0.22).max(2.0) as i32;
            chart
                .draw_series(
                    sr.points
                        .iter()
                        .filter(|q| q.1.is_finite())
                        .map(|&q| Circle::new(q, r, sr.colour.filled())),
                )
                .fig()?;
        }
        items.push(Item::new(Swatch::Line(sr.colour), sr.name.clone()));
    }

    for o in &p.overlays {
        for seg in segments(o.points.clone()) {
            chart
                .draw_series(DashedLineSeries::new(
                    seg,
                    o.dash.0,
                    o.dash.1,
                    o.colour.stroke_width(2),
                ))
                .fig()?;
        }
    }
    if p.overlays.iter().any(|o| o.dash.0 > 4) {
        items.push(Item::new(Swatch::Dash(INK), "target (dashed)"));
    }
    if p.overlays.iter().any(|o| o.dash.0 <= 4) {
        items.push(Item::new(Swatch::Dash(INK), "steady state (dotted)"));
    }

    // The legend, in the corner where it hides the fewest samples.
    let size = legend::box_size(root, &items, s);
    let corner = legend::best_corner(
        chart.plotting_area().get_pixel_range(),
        size,
        &pixels,
        (s.tick * 0.5) as i32,
    );
    legend::legend_box(root, &items, corner, s).fig()?;
    Ok(())
}

fn bound_text(b: Bound) -> String {
    if b.lower.is_finite() && b.upper.is_finite() && (b.lower + b.upper).abs() <= 1e-12 {
        format!("bound ±{}", num(b.upper))
    } else {
        let lo = if b.lower.is_finite() {
            num(b.lower)
        } else {
            "-∞".into()
        };
        let hi = if b.upper.is_finite() {
            num(b.upper)
        } else {
            "∞".into()
        };
        format!("bounds [{lo}, {hi}]")
    }
}

/// A number as an engineer writes it: shortest form, at most 4 decimals.
pub(crate) fn num(v: f64) -> String {
    let s = format!("{v}");
    if s.len() > 8 {
        let t = format!("{v:.4}");
        let t = t.trim_end_matches('0').trim_end_matches('.');
        t.to_string()
    } else {
        s
    }
}

fn mode_strip(
    area: &Root<'_>,
    frame: &Frame,
    trace: &[TraceRecord],
    meta: &PlotMeta,
) -> Result<(), PlotError> {
    let s = frame.sizes;
    let top = (s.tick * 0.3) as u32;
    let mut chart = ChartBuilder::on(area)
        .margin_top(top)
        .margin_right(frame.right)
        .margin_left((frame.sizes.tick * 0.5) as u32)
        .x_label_area_size(x_axis_h(s))
        .y_label_area_size(frame.y_label_w)
        .build_cartesian_2d(frame.t0..frame.t_end, 0.0..1.0)
        .fig()?;
    let time_label = meta
        .time_label
        .clone()
        .unwrap_or_else(|| "time t [s]".into());
    let fmt = tick_formatter(frame.t0, frame.t_end);
    chart
        .configure_mesh()
        .x_labels(frame.x_ticks)
        .y_labels(0)
        .max_light_lines(0)
        .bold_line_style(GRID.stroke_width(1))
        .axis_style(INK.stroke_width(1))
        .x_desc(time_label)
        .x_label_formatter(&fmt)
        .label_style((FAMILY, s.tick).into_font().color(&INK))
        .axis_desc_style((FAMILY, s.label).into_font().color(&INK))
        .draw()
        .fig()?;
    let gaps = trace.len() <= MARKER_STEPS;
    chart
        .draw_series(trace.iter().enumerate().map(|(k, r)| {
            let ta = frame.edges.get(k).copied().unwrap_or(frame.t0);
            let tb = frame.edges.get(k + 1).copied().unwrap_or(frame.t_end);
            let gap = if gaps { 0.06 * (tb - ta) } else { 0.0 };
            Rectangle::new(
                [(ta + gap, 0.12), (tb - gap, 0.88)],
                rgb(mode_colour(r.mode)).filled(),
            )
        }))
        .fig()?;
    // "mode" where the other panels have their y label, vertically centred on the strip.
    let (_, yr) = chart.plotting_area().get_pixel_range();
    let (_, y0) = area.get_base_pixel();
    legend::text(
        area,
        "mode",
        (
            frame.y_label_w as i32 + (s.tick * 0.5) as i32 - (s.tick * 0.6) as i32,
            (yr.start + yr.end) / 2 - y0,
        ),
        s.label,
        HPos::Right,
    )
    .fig()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn held_inputs_step_over_each_period() {
        let pts = [(0.0, 1.0), (1.0, 2.0)];
        let e = [0.0, 1.0, 2.0];
        assert_eq!(
            step_points(&pts, &e),
            vec![(0.0, 1.0), (1.0, 1.0), (1.0, 2.0), (2.0, 2.0)]
        );
    }

    #[test]
    fn nan_breaks_lines() {
        let segs = segments([(0.0, 1.0), (1.0, f64::NAN), (2.0, 3.0), (3.0, 4.0)]);
        assert_eq!(segs, vec![vec![(0.0, 1.0)], vec![(2.0, 3.0), (3.0, 4.0)]]);
    }

    #[test]
    fn bounds_read_as_engineers_write_them() {
        assert_eq!(bound_text(Bound::symmetric(0.5)), "bound ±0.5");
        assert_eq!(
            bound_text(Bound::new(f64::NEG_INFINITY, 2.0)),
            "bounds [-∞, 2]"
        );
    }
}
