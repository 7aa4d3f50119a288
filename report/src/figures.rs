//! Learning-curve figures (SVG and PNG) drawn with plotters.
//!
//! Text is laid out and rasterised with `ab_glyph` from a TrueType font read
//! at run time (`HORDE_REPORT_FONT`, else DejaVu Sans or Liberation Sans from
//! the usual system folders): no fontconfig or freetype library is needed.
//! Without a font the figures are written as SVG only, without text, and
//! [`font_status`] says why.

use crate::data::Series;
use crate::stats::{ci_half_width, mean_sd};
use anyhow::{anyhow, Result};
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Where a font is looked for, in order (after `HORDE_REPORT_FONT`).
pub const FONT_CANDIDATES: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/liberation/LiberationSans-Regular.ttf",
];

static FONT: OnceLock<std::result::Result<PathBuf, String>> = OnceLock::new();

/// Loads and registers the font once: `Ok(path)` or `Err(reason)`.
pub fn font_status() -> &'static std::result::Result<PathBuf, String> {
    FONT.get_or_init(|| {
        let mut tried = Vec::new();
        let env = std::env::var("HORDE_REPORT_FONT").ok();
        for path in env.iter().map(String::as_str).chain(FONT_CANDIDATES.iter().copied()) {
            tried.push(path.to_string());
            let Ok(bytes) = std::fs::read(path) else {
                continue;
            };
            // plotters keeps a reference to the font for the whole process
            let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
            if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                return Ok(PathBuf::from(path));
            }
        }
        Err(format!(
            "no TrueType font found (tried {}; set HORDE_REPORT_FONT to a .ttf file): figures are written as SVG only, without text",
            tried.join(", ")
        ))
    })
}

/// How a curve is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LineStyle {
    /// Solid, with its 95% confidence band.
    Band,
    /// Solid and thin, no band.
    Thin,
    /// Dashed, no band (the per-shaping mean curves).
    Dashed,
}

/// One curve: a label, the series and a style.
#[derive(Clone, Debug)]
pub struct Curve<'a> {
    /// Legend label.
    pub label: String,
    /// The data.
    pub series: &'a Series,
    /// Style.
    pub style: LineStyle,
    /// Colour index (into the palette); curves sharing an index share a colour.
    pub colour: usize,
}

/// A figure to draw.
#[derive(Clone, Debug)]
pub struct Figure<'a> {
    /// File stem (`stem.svg`, `stem.png`).
    pub stem: String,
    /// Title.
    pub title: String,
    /// Y axis label.
    pub y_label: String,
    /// Curves.
    pub curves: Vec<Curve<'a>>,
}

const PALETTE: [RGBColor; 10] = [
    RGBColor(0, 0, 0),
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(23, 190, 207),
];

/// Mean curve and 95% band of a series: `(episode, mean, low, high)`.
pub fn curve_points(s: &Series) -> Vec<(f64, f64, f64, f64)> {
    s.episodes
        .iter()
        .enumerate()
        .map(|(k, &ep)| {
            let v = s.at(k);
            let (m, sd) = mean_sd(&v);
            let h = ci_half_width(sd, v.len(), 0.95);
            (ep as f64, m, m - h, m + h)
        })
        .collect()
}

/// Draws `fig` into `dir` as SVG and (with a font) PNG; returns the files
/// written.
pub fn draw(fig: &Figure<'_>, dir: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir)?;
    let text = font_status().is_ok();
    let svg = dir.join(format!("{}.svg", fig.stem));
    {
        let backend = SVGBackend::new(&svg, (900, 560));
        plot(fig, backend.into_drawing_area(), text)?;
    }
    let mut out = vec![svg];
    if text {
        let png = dir.join(format!("{}.png", fig.stem));
        {
            let backend = BitMapBackend::new(&png, (900, 560));
            plot(fig, backend.into_drawing_area(), text)?;
        }
        out.push(png);
    }
    Ok(out)
}

fn plot<DB: DrawingBackend>(
    fig: &Figure<'_>,
    root: DrawingArea<DB, plotters::coord::Shift>,
    text: bool,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("drawing {}: {x:?}", fig.stem);
    root.fill(&WHITE).map_err(e)?;
    let points: Vec<Vec<(f64, f64, f64, f64)>> =
        fig.curves.iter().map(|c| curve_points(c.series)).collect();
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for (c, pts) in fig.curves.iter().zip(&points) {
        for &(x, m, lo, hi) in pts {
            if !m.is_finite() {
                continue;
            }
            x0 = x0.min(x);
            x1 = x1.max(x);
            let (a, b) = if c.style == LineStyle::Band {
                (lo, hi)
            } else {
                (m, m)
            };
            y0 = y0.min(a);
            y1 = y1.max(b);
        }
    }
    if x0 > x1 {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    if x0 == x1 {
        x1 = x0 + 1.0;
    }
    let pad = ((y1 - y0) * 0.05).max(1.0);
    let (y0, y1) = (y0 - pad, y1 + pad);
    let mut builder = ChartBuilder::on(&root);
    builder.margin(15);
    if text {
        builder
            .caption(&fig.title, ("sans-serif", 22))
            .x_label_area_size(45)
            .y_label_area_size(70);
    }
    let mut chart = builder.build_cartesian_2d(x0..x1, y0..y1).map_err(e)?;
    if text {
        chart
            .configure_mesh()
            .x_desc("learning episodes")
            .y_desc(fig.y_label.as_str())
            .label_style(("sans-serif", 15))
            .x_label_formatter(&|x| format!("{x:.0}"))
            .y_label_formatter(&|y| format!("{y:.0}"))
            .axis_desc_style(("sans-serif", 17))
            .light_line_style(RGBColor(246, 246, 246))
            .draw()
            .map_err(e)?;
    } else {
        chart
            .configure_mesh()
            .x_labels(0)
            .y_labels(0)
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(e)?;
    }
    for (c, pts) in fig.curves.iter().zip(&points) {
        let colour = PALETTE[c.colour % PALETTE.len()];
        let pts: Vec<_> = pts.iter().copied().filter(|p| p.1.is_finite()).collect();
        if c.style == LineStyle::Band && pts.len() > 1 {
            let mut poly: Vec<(f64, f64)> = pts.iter().map(|p| (p.0, p.3)).collect();
            poly.extend(pts.iter().rev().map(|p| (p.0, p.2)));
            chart
                .draw_series(std::iter::once(Polygon::new(
                    poly,
                    colour.mix(0.15).filled(),
                )))
                .map_err(e)?;
        }
        let line: Vec<(f64, f64)> = pts.iter().map(|p| (p.0, p.1)).collect();
        let series = match c.style {
            LineStyle::Band => chart
                .draw_series(LineSeries::new(line, colour.stroke_width(2)))
                .map_err(e)?,
            LineStyle::Thin => chart
                .draw_series(LineSeries::new(line, colour.stroke_width(1)))
                .map_err(e)?,
            LineStyle::Dashed => chart
                .draw_series(DashedLineSeries::new(line, 8, 5, colour.stroke_width(2)))
                .map_err(e)?,
        };
        if text {
            let style = c.style;
            series.label(c.label.clone()).legend(move |(x, y)| {
                let w = if style == LineStyle::Thin { 1 } else { 2 };
                if style == LineStyle::Dashed {
                    PathElement::new(vec![(x, y), (x + 7, y)], colour.stroke_width(w))
                } else {
                    PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(w))
                }
            });
        }
    }
    if text {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(180, 180, 180))
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(e)?;
    }
    root.present().map_err(e)?;
    Ok(())
}
