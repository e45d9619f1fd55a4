//! Legends and text drawn in pixel coordinates on the whole figure.
//!
//! plotters' own series legend places text a little above its swatch with the `ab_glyph`
//! backend (the glyphs are drawn from a baseline half a font size below the anchor), so
//! figures draw their legends here, with that offset corrected, and place a panel's legend
//! in the corner where it hides the fewest data points.

use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::style::{FAMILY, GRID, INK, Sizes};

/// Downward shift, in font sizes, that puts the visual centre of digits and lower-case
/// text on the anchor for plotters 0.3.7's `ab_glyph` text placement with DejaVu Sans
/// (baseline at `size/2 - size/2.48` below the anchor; cap height 0.63 size).
pub(crate) const CENTRE_DY: f64 = 0.22;

type Root<'a> = DrawingArea<BitMapBackend<'a>, Shift>;
/// The error of drawing on the bitmap backend.
pub(crate) type DrawErr =
    DrawingAreaErrorKind<<BitMapBackend<'static> as DrawingBackend>::ErrorType>;

/// How an entry is drawn in front of its text.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Swatch {
    /// A filled square.
    Fill(RGBColor),
    /// A solid line.
    Line(RGBColor),
    /// A dashed line.
    Dash(RGBColor),
}

/// One legend entry.
#[derive(Debug, Clone)]
pub(crate) struct Item {
    pub swatch: Swatch,
    pub text: String,
}

impl Item {
    pub(crate) fn new(swatch: Swatch, text: impl Into<String>) -> Self {
        Self {
            swatch,
            text: text.into(),
        }
    }
}

/// Text whose visual centre is at `(x, y)` vertically, aligned by `h`.
pub(crate) fn text(
    root: &Root<'_>,
    s: &str,
    (x, y): (i32, i32),
    size: f64,
    h: HPos,
) -> Result<(), DrawErr> {
    let style = TextStyle::from((FAMILY, size).into_font())
        .color(&INK)
        .pos(Pos::new(h, VPos::Center));
    root.draw(&Text::new(
        s.to_string(),
        (x, y + (size * CENTRE_DY).round() as i32),
        style,
    ))
}

/// Width of `s` in pixels at `size`.
pub(crate) fn text_width(root: &Root<'_>, s: &str, size: f64) -> i32 {
    let style = TextStyle::from((FAMILY, size).into_font());
    root.estimate_text_size(s, &style)
        .map(|(w, _)| w as i32)
        .unwrap_or((size * 0.6 * s.chars().count() as f64) as i32)
}

fn swatch(root: &Root<'_>, sw: Swatch, (x, y): (i32, i32), len: i32) -> Result<(), DrawErr> {
    match sw {
        Swatch::Fill(c) => {
            let half = (len as f64 * 0.32) as i32;
            root.draw(&Rectangle::new(
                [(x, y - half), (x + len, y + half)],
                c.filled(),
            ))
        }
        Swatch::Line(c) => root.draw(&PathElement::new(
            vec![(x, y), (x + len, y)],
            c.stroke_width(3),
        )),
        Swatch::Dash(c) => root.draw(&DashedPathElement::new(
            vec![(x, y), (x + len, y)],
            6,
            4,
            c.stroke_width(2),
        )),
    }
}

/// Pixel size of a legend box for `items`.
pub(crate) fn box_size(root: &Root<'_>, items: &[Item], s: Sizes) -> (i32, i32) {
    let pad = (s.legend * 0.6) as i32;
    let line = (s.legend * 1.45) as i32;
    let sw = (s.legend * 1.6) as i32;
    let tw = items
        .iter()
        .map(|i| text_width(root, &i.text, s.legend))
        .max()
        .unwrap_or(0);
    (
        pad * 2 + sw + pad + tw,
        pad * 2 + line * items.len() as i32 - (line - s.legend as i32),
    )
}

/// A framed legend box with its top-left corner at `(x, y)`.
pub(crate) fn legend_box(
    root: &Root<'_>,
    items: &[Item],
    (x, y): (i32, i32),
    s: Sizes,
) -> Result<(), DrawErr> {
    if items.is_empty() {
        return Ok(());
    }
    let (w, h) = box_size(root, items, s);
    root.draw(&Rectangle::new(
        [(x, y), (x + w, y + h)],
        WHITE.mix(0.9).filled(),
    ))?;
    root.draw(&Rectangle::new(
        [(x, y), (x + w, y + h)],
        GRID.stroke_width(1),
    ))?;
    let pad = (s.legend * 0.6) as i32;
    let line = (s.legend * 1.45) as i32;
    let sw = (s.legend * 1.6) as i32;
    for (i, item) in items.iter().enumerate() {
        let cy = y + pad + (s.legend / 2.0) as i32 + line * i as i32;
        swatch(root, item.swatch, (x + pad, cy), sw)?;
        text(
            root,
            &item.text,
            (x + pad + sw + pad, cy),
            s.legend,
            HPos::Left,
        )?;
    }
    Ok(())
}

/// A one-line legend centred between `left` and `right` at height `y`.
pub(crate) fn legend_row(
    root: &Root<'_>,
    items: &[Item],
    (left, right): (i32, i32),
    y: i32,
    s: Sizes,
) -> Result<(), DrawErr> {
    let sw = match items.first().map(|i| i.swatch) {
        Some(Swatch::Fill(_)) => (s.legend * 1.0) as i32,
        _ => (s.legend * 1.6) as i32,
    };
    let pad = (s.legend * 0.45) as i32;
    let spacing = (s.legend * 1.6) as i32;
    let widths: Vec<i32> = items
        .iter()
        .map(|i| text_width(root, &i.text, s.legend))
        .collect();
    let total: i32 = widths.iter().map(|tw| sw + pad + tw).sum::<i32>()
        + spacing * (items.len() as i32 - 1).max(0);
    let mut x = left + ((right - left - total) / 2).max(0);
    for (item, tw) in items.iter().zip(widths) {
        swatch(root, item.swatch, (x, y), sw)?;
        text(root, &item.text, (x + sw + pad, y), s.legend, HPos::Left)?;
        x += sw + pad + tw + spacing;
    }
    Ok(())
}

/// Top-left corner for a legend box of `size` inside the plot rectangle `plot`
/// (`x0..x1`, `y0..y1` in pixels): the corner covering the fewest of `points` (pixels),
/// upper right first on ties.
pub(crate) fn best_corner(
    plot: (std::ops::Range<i32>, std::ops::Range<i32>),
    (w, h): (i32, i32),
    points: &[(i32, i32)],
    margin: i32,
) -> (i32, i32) {
    let (xr, yr) = plot;
    let corners = [
        (xr.end - margin - w, yr.start + margin),
        (xr.end - margin - w, yr.end - margin - h),
        (xr.start + margin, yr.start + margin),
        (xr.start + margin, yr.end - margin - h),
    ];
    let covered = |(cx, cy): (i32, i32)| {
        points
            .iter()
            .filter(|&&(px, py)| px >= cx && px <= cx + w && py >= cy && py <= cy + h)
            .count()
    };
    corners
        .into_iter()
        .min_by_key(|&c| covered(c))
        .unwrap_or((xr.start + margin, yr.start + margin))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn legend_goes_where_it_hides_least() {
        let plot = (0..100, 0..100);
        // Points crowd the upper right: the legend moves to the lower right.
        let pts: Vec<(i32, i32)> = (0..10).map(|i| (90 - i, 5 + i)).collect();
        assert_eq!(best_corner(plot.clone(), (30, 20), &pts, 2), (68, 78));
        // No points: upper right.
        assert_eq!(best_corner(plot, (30, 20), &[], 2), (68, 2));
    }
}
