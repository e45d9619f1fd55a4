//! Colours, the embedded font and number formatting shared by the figures.

use std::sync::OnceLock;

use plotters::style::{FontStyle, RGBColor};

use crate::error::PlotError;
use feasible_vocab::StepMode;

/// DejaVu Sans (assets/fonts, DejaVu Fonts License), embedded so that no system font or
/// fontconfig is needed.
static FONT: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");

/// The family name the embedded font is registered under.
pub(crate) const FAMILY: &str = "sans-serif";

/// Registers the embedded font with plotters once per process.
pub(crate) fn ensure_font() -> Result<(), PlotError> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED
        .get_or_init(|| plotters::style::register_font(FAMILY, FontStyle::Normal, FONT).is_ok());
    if ok {
        Ok(())
    } else {
        Err(PlotError::Font {
            message: "ab_glyph could not parse the embedded TrueType data".into(),
        })
    }
}

/// The RGB colour that marks a step mode in figures (Okabe–Ito palette, readable with
/// colour-blindness): local green, warm-start blue, recomputed orange, restarted reddish
/// purple, failed vermilion, missing (no control came) grey.
pub fn mode_colour(mode: StepMode) -> [u8; 3] {
    match mode {
        StepMode::Local => [0, 158, 115],
        StepMode::WarmStart => [0, 114, 178],
        StepMode::Recomputed => [230, 159, 0],
        StepMode::Restarted => [204, 121, 167],
        StepMode::Failed => [213, 94, 0],
        StepMode::Missing => [153, 153, 153],
    }
}

pub(crate) fn rgb(c: [u8; 3]) -> RGBColor {
    RGBColor(c[0], c[1], c[2])
}

/// Line colours for series (distinct from one another; the mode colours live in their own
/// strip, so overlap in hue is not ambiguous).
const SERIES: [[u8; 3]; 8] = [
    [31, 119, 180],
    [214, 39, 40],
    [44, 160, 44],
    [148, 103, 189],
    [255, 127, 14],
    [23, 190, 207],
    [140, 86, 75],
    [127, 127, 127],
];

/// Colour of series `i` (cycles after eight).
pub(crate) fn series_colour(i: usize) -> RGBColor {
    rgb(SERIES[i % SERIES.len()])
}

pub(crate) const INK: RGBColor = RGBColor(34, 34, 34);
pub(crate) const GRID: RGBColor = RGBColor(225, 225, 225);
pub(crate) const BOUND: RGBColor = RGBColor(90, 90, 90);
/// Shading of the steps spent inside `W` (a pale tint of the `local` colour).
pub(crate) const W_SHADE: RGBColor = RGBColor(222, 242, 235);
/// The dashed line at the first entry into `W` (darker than the `local` colour, so that
/// the mode colours appear only in the mode strip and its legend).
pub(crate) const W_EDGE: RGBColor = RGBColor(0, 110, 80);

/// Font sizes in pixels for a figure of the given size.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Sizes {
    pub title: f64,
    pub label: f64,
    pub tick: f64,
    pub legend: f64,
}

impl Sizes {
    pub(crate) fn for_figure(width: u32, height: u32) -> Self {
        let base = f64::from(width.min(height * 3 / 2)) / 60.0;
        let base = base.clamp(10.0, 28.0);
        Self {
            title: base * 1.35,
            label: base * 1.05,
            tick: base * 0.95,
            legend: base * 0.95,
        }
    }
}

/// Formats a tick value with as many decimals as the tick spacing needs (no
/// `0.30000000000000004`).
pub(crate) fn tick_formatter(lo: f64, hi: f64) -> impl Fn(&f64) -> String {
    let span = (hi - lo).abs();
    let step = if span > 0.0 { span / 6.0 } else { 1.0 };
    let decimals = if step >= 1.0 {
        0
    } else {
        (-step.log10().floor()) as usize
    };
    let decimals = decimals.min(6);
    move |v: &f64| {
        let s = format!("{v:.decimals$}");
        // "-0.00" reads as a sign error.
        if s.trim_start_matches('-')
            .chars()
            .all(|c| c == '0' || c == '.')
        {
            s.trim_start_matches('-').to_string()
        } else {
            s
        }
    }
}

/// `[lo, hi]` padded by a fraction of its span; a degenerate range becomes `v +- 1`.
pub(crate) fn padded(lo: f64, hi: f64, frac: f64) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) {
        return (-1.0, 1.0);
    }
    let span = hi - lo;
    if span <= f64::EPSILON * (lo.abs() + hi.abs()).max(1.0) {
        let c = 0.5 * (lo + hi);
        let d = if c.abs() > 0.0 { c.abs() * 0.1 } else { 1.0 };
        return (c - d, c + d);
    }
    (lo - frac * span, hi + frac * span)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_have_the_decimals_the_spacing_needs() {
        let f = tick_formatter(-1.0, 1.0);
        assert_eq!(f(&0.30000000000000004), "0.3");
        assert_eq!(f(&-0.0), "0.0");
        let f = tick_formatter(0.0, 20.0);
        assert_eq!(f(&15.0), "15");
        let f = tick_formatter(0.0, 0.01);
        assert_eq!(f(&0.005), "0.005");
    }

    #[test]
    fn degenerate_ranges_are_widened() {
        assert_eq!(padded(0.0, 0.0, 0.1), (-1.0, 1.0));
        assert_eq!(padded(0.0, 10.0, 0.1), (-1.0, 11.0));
        let (lo, hi) = padded(2.0, 2.0, 0.1);
        assert!(lo < 2.0 && hi > 2.0);
    }

    #[test]
    fn embedded_font_registers() {
        assert!(ensure_font().is_ok());
    }
}
