//! Robustness campaigns: many closed-loop runs of one scenario, sweeping one parameter
//! (a disturbance bound, a payload mass, an initial state) or only the seeds, and the
//! success-rate curve that answers "up to which value does this controller hold".
//!
//! The campaign document (`campaign.json`, written by `feasible campaign`, read by
//! `feasible plot --campaign`) is [`feasible_vocab::campaign`]'s.

use std::path::Path;

use feasible_vocab::{Campaign, CampaignRun, StepMode};
use plotters::prelude::*;
use plotters::style::text_anchor::HPos;

use feasible_vocab::trace::json_message;

use crate::error::PlotError;
use crate::image::Figure;
use crate::legend::{self, Item, Swatch};
use crate::style::{FAMILY, GRID, INK, Sizes, ensure_font, padded, rgb, tick_formatter};
use crate::trace_figure::check_size;

const FIG: &str = "campaign figure";

/// The runs at one value of the swept parameter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurvePoint {
    /// Parameter value.
    pub value: f64,
    /// Runs at this value.
    pub runs: usize,
    /// Runs that passed.
    pub passed: usize,
    /// Runs with at least one `failed` step.
    pub with_failed_steps: usize,
    /// `passed / runs`.
    pub pass_fraction: f64,
    /// 95 % Wilson score interval of the pass fraction, lower end.
    pub lower95: f64,
    /// 95 % Wilson score interval of the pass fraction, upper end.
    pub upper95: f64,
}

/// Reads a campaign document (see the module docs).
pub fn read_campaign(path: &Path) -> Result<Campaign, PlotError> {
    let text = std::fs::read_to_string(path).map_err(|error| PlotError::Read {
        path: path.to_path_buf(),
        error,
    })?;
    let campaign: Campaign = serde_json::from_str(&text).map_err(|e| PlotError::Parse {
        path: path.to_path_buf(),
        line: e.line(),
        message: json_message(&e),
    })?;
    if campaign.runs.is_empty() {
        return Err(PlotError::Empty {
            path: path.to_path_buf(),
            what: "the campaign has no runs".into(),
        });
    }
    if let Some(i) = campaign.runs.iter().position(|r| !r.value.is_finite()) {
        return Err(PlotError::invalid(
            format!("{}: runs[{i}].value", path.display()),
            "is not a finite number",
        ));
    }
    Ok(campaign)
}

/// The 95 % Wilson score interval of `k` successes in `n` trials.
pub fn wilson95(k: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let z = 1.959_963_984_540_054_f64;
    let (k, n) = (k as f64, n as f64);
    let p = k / n;
    let z2 = z * z;
    let centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
    let half = z / (1.0 + z2 / n) * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// Groups the runs by parameter value (ascending) and counts passes.
pub fn campaign_curve(campaign: &Campaign) -> Vec<CurvePoint> {
    let mut runs: Vec<&CampaignRun> = campaign
        .runs
        .iter()
        .filter(|r| r.value.is_finite())
        .collect();
    runs.sort_by(|a, b| a.value.total_cmp(&b.value));
    let mut out: Vec<CurvePoint> = Vec::new();
    for r in runs {
        let fresh = CurvePoint {
            value: r.value,
            runs: 0,
            passed: 0,
            with_failed_steps: 0,
            pass_fraction: 0.0,
            lower95: 0.0,
            upper95: 1.0,
        };
        let point = match out.last_mut() {
            Some(p) if p.value == r.value => p,
            _ => {
                out.push(fresh);
                match out.last_mut() {
                    Some(p) => p,
                    None => continue,
                }
            }
        };
        point.runs += 1;
        point.passed += usize::from(r.passed);
        point.with_failed_steps += usize::from(r.counts.failed > 0);
    }
    for p in &mut out {
        p.pass_fraction = p.passed as f64 / p.runs as f64;
        (p.lower95, p.upper95) = wilson95(p.passed, p.runs);
    }
    out
}

/// The largest swept value up to which every run passed (none if the first value fails).
pub fn holds_up_to(curve: &[CurvePoint]) -> Option<f64> {
    curve
        .iter()
        .take_while(|p| p.passed == p.runs)
        .last()
        .map(|p| p.value)
}

/// Draws the success-rate curve of `campaign` as a PNG at `out`.
pub fn plot_campaign(campaign: &Campaign, out: &Path, size: (u32, u32)) -> Result<(), PlotError> {
    render_campaign(campaign, size)?.write_png(out)
}

/// Draws the success-rate curve into an RGB buffer (what [`plot_campaign`] writes):
/// x the swept parameter, y the fraction of runs that passed, with its 95 % Wilson band,
/// the fraction of runs with a `failed` step dashed, and the last value at which all runs
/// passed marked. When the runs report them, two panels below show, against the same x,
/// the time each run entered `W` (mean per value) and its largest constraint violation
/// (largest per value): how the controller fails beyond where it holds.
pub fn render_campaign(campaign: &Campaign, size: (u32, u32)) -> Result<Figure, PlotError> {
    check_size(size)?;
    let curve = campaign_curve(campaign);
    if curve.is_empty() {
        return Err(PlotError::Empty {
            path: campaign.scenario.clone().into(),
            what: "the campaign has no runs with a finite parameter value".into(),
        });
    }
    ensure_font()?;
    let (w, h) = size;
    let mut buf = vec![255u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| PlotError::draw(FIG, e))?;
        draw_campaign(&root, campaign, &curve, size).map_err(|e| PlotError::draw(FIG, e))?;
        root.present().map_err(|e| PlotError::draw(FIG, e))?;
    }
    Ok(Figure {
        width: w,
        height: h,
        rgb: buf,
    })
}

fn draw_campaign(
    root: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    campaign: &Campaign,
    curve: &[CurvePoint],
    (w, h): (u32, u32),
) -> Result<(), Box<dyn std::error::Error>> {
    let s = Sizes::for_figure(w, h);
    let total_runs: usize = curve.iter().map(|p| p.runs).sum();
    let title = format!(
        "{}: success rate over {} runs{}",
        campaign.scenario,
        total_runs,
        if campaign.partial {
            " (partial: interrupted)"
        } else {
            ""
        }
    );
    let title_h = (s.title * 2.2) as u32;
    let legend_h = (s.legend * 2.4) as u32;
    let (title_area, rest) = root.split_vertically(title_h);
    let (body, legend_area) = rest.split_vertically(h.saturating_sub(title_h + legend_h));
    legend::text(
        &title_area,
        &title,
        ((w / 2) as i32, (title_h / 2) as i32),
        s.title,
        HPos::Center,
    )?;

    let lo = curve.first().map_or(0.0, |p| p.value);
    let hi = curve.last().map_or(1.0, |p| p.value);
    let (xlo, xhi) = padded(lo, hi, 0.04);
    let x_desc = match (&campaign.parameter, &campaign.unit) {
        (Some(p), Some(u)) => format!("{p} [{u}]"),
        (Some(p), None) => p.clone(),
        (None, _) => "seed".into(),
    };
    let right = (s.tick * 2.0) as u32;
    let y_label_w =
        (legend::text_width(root, "100 %", s.tick) as f64 + s.tick * 1.0 + s.label * 1.9) as u32;
    let has_detail = campaign
        .runs
        .iter()
        .any(|r| r.entered_w_s.is_some() || r.max_violation.is_some());
    let body_h = h.saturating_sub(title_h + legend_h);
    let (body, detail) = if has_detail {
        let (top, bottom) = body.split_vertically(body_h * 3 / 5);
        (top, Some(bottom))
    } else {
        (body, None)
    };
    let mut chart = ChartBuilder::on(&body)
        .margin_right(right)
        .margin_top((s.tick * 0.5) as u32)
        .x_label_area_size((s.tick * 1.6 + s.label * 1.6) as u32)
        .y_label_area_size(y_label_w)
        .build_cartesian_2d(xlo..xhi, -0.02..1.04)?;
    let xfmt = tick_formatter(xlo, xhi);
    chart
        .configure_mesh()
        .x_labels(((f64::from(w) / (s.tick * 7.0)) as usize).clamp(4, 14))
        .y_labels(6)
        .max_light_lines(0)
        .bold_line_style(GRID.stroke_width(1))
        .axis_style(INK.stroke_width(1))
        .x_desc(x_desc)
        .y_desc("runs passed")
        .x_label_formatter(&xfmt)
        .y_label_formatter(&|v: &f64| format!("{:.0} %", v * 100.0))
        .y_label_offset((s.tick * legend::CENTRE_DY).round() as i32)
        .label_style((FAMILY, s.tick).into_font().color(&INK))
        .axis_desc_style((FAMILY, s.label).into_font().color(&INK))
        .draw()?;

    let blue = RGBColor(0, 114, 178);
    let band = RGBColor(204, 226, 240);
    let red = RGBColor(213, 94, 0);
    let green = rgb(crate::style::mode_colour(StepMode::Local));
    let mut items = vec![Item::new(Swatch::Line(blue), "passed")];
    if curve.len() > 1 {
        let mut poly: Vec<(f64, f64)> = curve.iter().map(|p| (p.value, p.upper95)).collect();
        poly.extend(curve.iter().rev().map(|p| (p.value, p.lower95)));
        chart.draw_series(std::iter::once(Polygon::new(poly, band.filled())))?;
    } else if let Some(p) = curve.first() {
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(p.value, p.lower95), (p.value, p.upper95)],
            band.stroke_width(8),
        )))?;
    }
    items.push(Item::new(Swatch::Fill(band), "95 % interval (Wilson)"));
    chart.draw_series(DashedLineSeries::new(
        curve
            .iter()
            .map(|p| (p.value, p.with_failed_steps as f64 / p.runs as f64)),
        8,
        5,
        red.stroke_width(2),
    ))?;
    items.push(Item::new(Swatch::Dash(red), "runs with a failed step"));
    if let Some(v) = holds_up_to(curve) {
        chart.draw_series(DashedLineSeries::new(
            [(v, -0.02), (v, 1.04)],
            6,
            4,
            green.stroke_width(2),
        ))?;
        items.push(Item::new(
            Swatch::Dash(green),
            format!("all runs pass up to {}", crate::trace_figure::num(v)),
        ));
    }
    chart.draw_series(LineSeries::new(
        curve.iter().map(|p| (p.value, p.pass_fraction)),
        blue.stroke_width(3),
    ))?;
    let r = (s.tick * 0.3).max(3.0) as i32;
    chart.draw_series(
        curve
            .iter()
            .map(|p| Circle::new((p.value, p.pass_fraction), r, blue.filled())),
    )?;
    if let Some(detail) = detail {
        let (left, right_area) = detail.split_horizontally(w / 2);
        let mut entered: Vec<(f64, f64)> = Vec::new();
        let mut violation: Vec<(f64, f64)> = Vec::new();
        for r in &campaign.runs {
            if let Some(t) = r.entered_w_s.filter(|t| t.is_finite()) {
                entered.push((r.value, t));
            }
            if let Some(v) = r.max_violation.filter(|v| v.is_finite()) {
                violation.push((r.value, v));
            }
        }
        // Per value: the mean entry time over the runs that entered, the largest violation.
        let per_value = |pts: &[(f64, f64)], mean: bool| -> Vec<(f64, f64)> {
            curve
                .iter()
                .filter_map(|p| {
                    let ys: Vec<f64> = pts
                        .iter()
                        .filter(|(x, _)| *x == p.value)
                        .map(|(_, y)| *y)
                        .collect();
                    if ys.is_empty() {
                        None
                    } else if mean {
                        Some((p.value, ys.iter().sum::<f64>() / ys.len() as f64))
                    } else {
                        Some((p.value, ys.iter().copied().fold(f64::MIN, f64::max)))
                    }
                })
                .collect()
        };
        let purple = RGBColor(117, 112, 179);
        detail_chart(
            &left,
            (xlo, xhi),
            &entered,
            &per_value(&entered, true),
            "entered W at [s] (mean)",
            s,
            (y_label_w, right),
            green,
        )?;
        detail_chart(
            &right_area,
            (xlo, xhi),
            &violation,
            &per_value(&violation, false),
            "max violation of X, U (largest)",
            s,
            (y_label_w, right),
            purple,
        )?;
    }
    legend::legend_row(
        &legend_area,
        &items,
        (y_label_w as i32, w as i32 - right as i32),
        (legend_h / 2) as i32,
        s,
    )?;
    Ok(())
}

/// A small panel under the success-rate curve: one dot per run, a line through the
/// per-value summary.
#[allow(clippy::too_many_arguments)]
fn detail_chart(
    area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    (xlo, xhi): (f64, f64),
    points: &[(f64, f64)],
    line: &[(f64, f64)],
    y_desc: &str,
    s: Sizes,
    (y_label_w, right): (u32, u32),
    colour: RGBColor,
) -> Result<(), Box<dyn std::error::Error>> {
    let lo = points.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
    let hi = points.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
    let (ylo, yhi) = if points.is_empty() {
        (0.0, 1.0)
    } else {
        padded(lo.min(0.0), hi, 0.08)
    };
    let mut chart = ChartBuilder::on(area)
        .margin_right(right)
        .margin_top((s.tick * 1.2) as u32)
        .x_label_area_size((s.tick * 1.6) as u32)
        .y_label_area_size(y_label_w)
        .caption(y_desc, (FAMILY, s.label).into_font().color(&INK))
        .build_cartesian_2d(xlo..xhi, ylo..yhi)?;
    let xfmt = tick_formatter(xlo, xhi);
    let yfmt = |v: &f64| {
        if *v != 0.0 && (v.abs() < 1e-2 || v.abs() >= 1e4) {
            format!("{v:.0e}")
        } else {
            tick_formatter(ylo, yhi)(v)
        }
    };
    chart
        .configure_mesh()
        .x_labels(4)
        .y_labels(4)
        .max_light_lines(0)
        .bold_line_style(GRID.stroke_width(1))
        .axis_style(INK.stroke_width(1))
        .x_label_formatter(&xfmt)
        .y_label_formatter(&yfmt)
        .label_style((FAMILY, s.tick).into_font().color(&INK))
        .draw()?;
    if points.is_empty() {
        return Ok(());
    }
    chart.draw_series(LineSeries::new(
        line.iter().copied(),
        colour.stroke_width(2),
    ))?;
    let r = (s.tick * 0.22).max(2.0) as i32;
    chart.draw_series(
        points
            .iter()
            .map(|p| Circle::new(*p, r, colour.mix(0.6).filled())),
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(value: f64, passed: bool, failed: u64) -> CampaignRun {
        CampaignRun {
            value,
            seed: None,
            passed,
            entered_w_s: None,
            max_violation: None,
            counts: feasible_vocab::CampaignCounts {
                failed,
                ..feasible_vocab::CampaignCounts::default()
            },
            failures: Vec::new(),
            ..CampaignRun::default()
        }
    }

    #[test]
    fn wilson_interval_matches_closed_form() {
        // 0 of n: [0, z^2 / (n + z^2)]; z = 1.96 gives 3.8415/13.8415 = 0.27753 for n = 10.
        let (lo, hi) = wilson95(0, 10);
        assert_eq!(lo, 0.0);
        assert!((hi - 0.277_53).abs() < 1e-4, "{hi}");
        // Symmetry: k of n and n-k of n mirror about 1/2.
        let (a, b) = wilson95(3, 10);
        let (c, d) = wilson95(7, 10);
        assert!((a - (1.0 - d)).abs() < 1e-12 && (b - (1.0 - c)).abs() < 1e-12);
        // Textbook value (Newcombe 1998, 81 of 263): [0.2553, 0.3662].
        let (lo, hi) = wilson95(81, 263);
        assert!(
            (lo - 0.2553).abs() < 1e-4 && (hi - 0.3662).abs() < 1e-4,
            "{lo} {hi}"
        );
    }

    #[test]
    fn curve_groups_by_value_and_finds_where_it_stops_holding() {
        let c = Campaign {
            scenario: "s".into(),
            parameter: Some("d".into()),
            unit: None,
            runs: vec![
                run(2.0, true, 0),
                run(1.0, true, 0),
                run(2.0, true, 0),
                run(3.0, false, 2),
                run(3.0, true, 0),
                run(4.0, false, 1),
            ],
            partial: false,
        };
        let curve = campaign_curve(&c);
        let values: Vec<f64> = curve.iter().map(|p| p.value).collect();
        assert_eq!(values, vec![1.0, 2.0, 3.0, 4.0]);
        assert_eq!(curve[1].runs, 2);
        assert_eq!(curve[2].pass_fraction, 0.5);
        assert_eq!(curve[2].with_failed_steps, 1);
        assert_eq!(holds_up_to(&curve), Some(2.0));
    }

    #[test]
    fn campaign_json_tolerates_extra_keys_and_names_faults() {
        let text = r#"{"scenario":"s","parameter":"d","runs":[{"value":1,"passed":true,"extra":3,
            "counts":{"warm-start":5}}]}"#;
        let c: Campaign = serde_json::from_str(text).expect("valid");
        assert_eq!(c.runs[0].counts.warm_start, 5);
        let dir = std::env::temp_dir().join(format!("feasible-plot-c-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("tmp");
        let p = dir.join("campaign.json");
        std::fs::write(&p, "{\"scenario\":\"s\",\n\"runs\":[{\"value\":1}]}").expect("write");
        let e = read_campaign(&p).expect_err("passed missing");
        let msg = e.to_string();
        assert!(
            msg.ends_with("campaign.json:2: missing field `passed`"),
            "{msg}"
        );
        std::fs::remove_dir_all(&dir).ok();
    }
}
