//! Drawing a [`Figure`] with plotters: SVG (scale 1) and PNG (scale 2, for print).
//!
//! Dashes are cut here rather than left to a backend: the paper's dot-dashed lines have no
//! plotters primitive, and cutting in pixel space keeps the pattern the same in SVG and PNG.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::error::ReportError;
use crate::figure::{Dash, Figure, LegendAt, Marker, Panel, Series, Style};
use crate::font::FAMILY;

/// Panel width at scale 1 [px].
const PANEL_W: f64 = 560.0;
/// Panel height at scale 1 [px].
const PANEL_H: f64 = 430.0;
/// Scale of the PNG files relative to the SVG.
pub const PNG_SCALE: f64 = 2.0;
/// plotters writes SVG text at 1/1.24 of the size its raster text gets; the SVG's sizes are
/// raised by that factor so that both files show the same text.
const SVG_TEXT: f64 = 1.24;

/// The figure's size in pixels at `scale`.
pub fn size(fig: &Figure, scale: f64) -> (u32, u32) {
    let n = fig.panels.len().max(1) as f64;
    ((PANEL_W * n * scale).round() as u32, (PANEL_H * scale).round() as u32)
}

fn plot_err(fig: &Figure) -> impl Fn(String) -> ReportError + '_ {
    move |message| ReportError::Plot {
        figure: fig.id.clone(),
        message,
    }
}

/// The figure as an SVG document.
pub fn render_svg(fig: &Figure) -> Result<String, ReportError> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size(fig, 1.0)).into_drawing_area();
        draw(&root, fig, Scale { px: 1.0, text: SVG_TEXT }).map_err(plot_err(fig))?;
        root.present().map_err(|e| plot_err(fig)(e.to_string()))?;
    }
    Ok(svg)
}

/// The figure as a PNG file at `path`.
pub fn render_png(fig: &Figure, path: &Path) -> Result<(), ReportError> {
    let root = BitMapBackend::new(path, size(fig, PNG_SCALE)).into_drawing_area();
    draw(
        &root,
        fig,
        Scale {
            px: PNG_SCALE,
            text: PNG_SCALE,
        },
    )
    .map_err(plot_err(fig))?;
    root.present().map_err(|e| plot_err(fig)(e.to_string()))
}

/// Sizes relative to the SVG's pixels: of lines and markers, and of text.
#[derive(Debug, Clone, Copy)]
struct Scale {
    px: f64,
    text: f64,
}

fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, fig: &Figure, scale: Scale) -> Result<(), String> {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let areas = root.split_evenly((1, fig.panels.len().max(1)));
    for (area, panel) in areas.iter().zip(&fig.panels) {
        draw_panel(area, panel, scale)?;
    }
    Ok(())
}

fn rgb(c: crate::figure::Colour) -> RGBColor {
    RGBColor(c.0, c.1, c.2)
}

fn font(size: f64) -> TextStyle<'static> {
    TextStyle::from((FAMILY, size))
}

/// Data range with a margin; `(0, 1)` when there is nothing finite.
fn auto_range(values: impl Iterator<Item = f64>, pad: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    if hi - lo <= f64::EPSILON * hi.abs().max(lo.abs()).max(1e-300) {
        let d = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
        return (lo - d, hi + d);
    }
    let d = pad * (hi - lo);
    (lo - d, hi + d)
}

fn ranges(panel: &Panel) -> ((f64, f64), (f64, f64)) {
    let x = panel.x_range.unwrap_or_else(|| auto_range(panel.series.iter().flat_map(Series::drawn_x), 0.03));
    let y = panel.y_range.unwrap_or_else(|| {
        let vals = panel.series.iter().flat_map(|s| {
            let err = s.y_err.clone().unwrap_or_default();
            s.y.iter().enumerate().flat_map(move |(i, y)| {
                let e = err.get(i).copied().filter(|e| e.is_finite()).unwrap_or(0.0);
                [y - e, y + e]
            })
        });
        let (lo, hi) = auto_range(vals, 0.06);
        if panel.zero_line { (lo.min(0.0), hi.max(0.0)) } else { (lo, hi) }
    });
    (x, y)
}

/// Decimals for tick labels over a span: about three significant figures of the step.
fn decimals(span: f64) -> usize {
    if span.is_nan() || span <= 0.0 {
        return 2;
    }
    (2.0 - span.log10().floor()).clamp(0.0, 8.0) as usize
}

fn tick(v: f64, d: usize) -> String {
    let s = format!("{v:.d$}");
    // "-0.00" is zero.
    if s.trim_start_matches('-').chars().all(|c| c == '0' || c == '.') {
        s.trim_start_matches('-').to_owned()
    } else {
        s
    }
}

/// Cuts a polyline (in pixel units) into the "on" pieces of a dash pattern.
pub fn dash_polyline(points: &[(f64, f64)], pattern: &[f64]) -> Vec<Vec<(f64, f64)>> {
    if pattern.is_empty() || pattern.iter().sum::<f64>() <= 0.0 {
        return if points.len() >= 2 { vec![points.to_vec()] } else { Vec::new() };
    }
    let mut out = Vec::new();
    let mut k = 0usize;
    let mut left = pattern[0];
    let mut current: Vec<(f64, f64)> = points.first().map(|p| vec![*p]).unwrap_or_default();
    for w in points.windows(2) {
        let (a, b) = (w[0], w[1]);
        let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
        let mut t = 0.0;
        while len - t > left {
            t += left;
            let p = (a.0 + (b.0 - a.0) * t / len, a.1 + (b.1 - a.1) * t / len);
            if k.is_multiple_of(2) {
                current.push(p);
                if current.len() >= 2 {
                    out.push(std::mem::take(&mut current));
                }
                current.clear();
            } else {
                current = vec![p];
            }
            k = (k + 1) % pattern.len();
            left = pattern[k];
        }
        left -= len - t;
        if k.is_multiple_of(2) {
            current.push(b);
        }
    }
    if k.is_multiple_of(2) && current.len() >= 2 {
        out.push(current);
    }
    out
}

/// Runs of consecutive finite points.
fn finite_runs(s: &Series) -> Vec<Vec<(f64, f64)>> {
    let mut runs = Vec::new();
    let mut run = Vec::new();
    for (x, &y) in s.drawn_x().zip(&s.y) {
        if x.is_finite() && y.is_finite() {
            run.push((x, y));
        } else if !run.is_empty() {
            runs.push(std::mem::take(&mut run));
        }
    }
    if !run.is_empty() {
        runs.push(run);
    }
    runs
}

/// Marker outline relative to its centre [px]; every marker is a polygon so that points and
/// legend entries share one element type.
fn marker_shape(m: Marker, r: f64) -> Vec<(i32, i32)> {
    let p = |x: f64, y: f64| ((x * r).round() as i32, (y * r).round() as i32);
    match m {
        Marker::Circle => (0..16)
            .map(|k| {
                let a = k as f64 * std::f64::consts::TAU / 16.0;
                p(a.cos(), a.sin())
            })
            .collect(),
        Marker::Square => vec![p(-0.85, -0.85), p(0.85, -0.85), p(0.85, 0.85), p(-0.85, 0.85)],
        Marker::Diamond => vec![p(0.0, -1.2), p(1.0, 0.0), p(0.0, 1.2), p(-1.0, 0.0)],
        Marker::Triangle => vec![p(0.0, -1.15), p(1.05, 0.8), p(-1.05, 0.8)],
        Marker::Star => (0..10u32)
            .map(|k| {
                let a = -std::f64::consts::FRAC_PI_2 + k as f64 * std::f64::consts::PI / 5.0;
                let rr = if k.is_multiple_of(2) { 1.5 } else { 0.62 };
                p(rr * a.cos(), rr * a.sin())
            })
            .collect(),
    }
}

/// Three pieces of a legend line sample `[0, len]` in the dash's pattern.
fn legend_pieces(dash: Dash, len: i32) -> [(i32, i32); 3] {
    let f = |a: f64| (a * len as f64).round() as i32;
    match dash {
        Dash::Solid => [(0, f(0.4)), (f(0.4), f(0.7)), (f(0.7), len)],
        Dash::Dashed => [(0, f(0.38)), (f(0.62), len), (f(0.62), len)],
        Dash::DotDashed => [(0, f(0.36)), (f(0.5), f(0.58)), (f(0.72), len)],
        Dash::Dotted => [(0, f(0.1)), (f(0.45), f(0.55)), (f(0.9), len)],
    }
}

/// The corner whose legend box would cover the least data (ties: the first of upper right,
/// upper left, lower right, lower left). The box's size is estimated from the labels at
/// scale 1 (13 px text, a plotting area of about 450 × 340 px).
pub fn auto_corner(panel: &Panel, x: (f64, f64), y: (f64, f64)) -> LegendAt {
    let labels: Vec<&str> = panel
        .series
        .iter()
        .filter(|s| !s.label.is_empty() && (s.has_data() || s.is_key()))
        .map(|s| s.label.as_str())
        .collect();
    let chars = labels.iter().map(|l| l.chars().count()).max().unwrap_or(0) as f64;
    let (bw, bh) = (
        ((chars * 7.2 + 64.0) / 450.0).min(0.95),
        ((labels.len() as f64 * 19.0 + 22.0) / 340.0).min(0.95),
    );
    // Markers weigh more than the samples of a line: a covered point hides data, a covered
    // stretch of line does not.
    let mut pts: Vec<(f64, f64, usize)> = Vec::new();
    for s in &panel.series {
        let weight = if matches!(s.style, Style::Points { .. }) { 8 } else { 1 };
        for (px, &py) in s.drawn_x().zip(&s.y) {
            if px.is_finite() && py.is_finite() {
                pts.push(((px - x.0) / (x.1 - x.0), (py - y.0) / (y.1 - y.0), weight));
            }
        }
    }
    let corners = [
        (LegendAt::UpperRight, (1.0 - bw, 1.0 - bh)),
        (LegendAt::UpperLeft, (0.0, 1.0 - bh)),
        (LegendAt::LowerRight, (1.0 - bw, 0.0)),
        (LegendAt::LowerLeft, (0.0, 0.0)),
    ];
    let covered = |(x0, y0): (f64, f64)| {
        pts.iter()
            .filter(|(u, v, _)| *u >= x0 && *u <= x0 + bw && *v >= y0 && *v <= y0 + bh)
            .map(|p| p.2)
            .sum::<usize>()
    };
    corners
        .iter()
        .min_by_key(|(_, c)| covered(*c))
        .map(|(at, _)| *at)
        .unwrap_or(LegendAt::UpperRight)
}

fn legend_pos(at: LegendAt) -> SeriesLabelPosition {
    match at {
        LegendAt::LowerRight => SeriesLabelPosition::LowerRight,
        LegendAt::UpperLeft => SeriesLabelPosition::UpperLeft,
        LegendAt::LowerLeft => SeriesLabelPosition::LowerLeft,
        LegendAt::UpperRight | LegendAt::Auto | LegendAt::Hidden => SeriesLabelPosition::UpperRight,
    }
}

/// Superscript digits for a power of ten.
fn superscript(n: i32) -> String {
    let digits = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let mut s = if n < 0 { String::from("⁻") } else { String::new() };
    for c in n.unsigned_abs().to_string().chars() {
        s.push(digits[c.to_digit(10).unwrap_or(0) as usize]);
    }
    s
}

/// The power of ten that brings an axis of small values into [1, 10) (0 when none is needed).
fn axis_power(lo: f64, hi: f64) -> i32 {
    let m = lo.abs().max(hi.abs());
    if m > 0.0 && m < 0.01 { m.log10().floor() as i32 } else { 0 }
}

fn draw_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, panel: &Panel, sc: Scale) -> Result<(), String> {
    let scale = sc.px;
    let text = |size: f64| font(size * sc.text);
    let px = |v: f64| (v * scale).round() as i32;
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let ((x0, x1), (y0, y1)) = ranges(panel);
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, text(17.0))
        .margin(px(10.0))
        .margin_right(px(18.0))
        .x_label_area_size(px(50.0))
        .y_label_area_size(px(78.0))
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(e)?;
    // Small values are shown as multiples of a power of ten named in the axis label.
    let py = axis_power(y0, y1);
    let unit = 10f64.powi(py);
    let y_desc = if py == 0 {
        panel.y_label.clone()
    } else {
        format!("{} / 10{}", panel.y_label, superscript(py))
    };
    let (dx, dy) = (decimals((x1 - x0) / 5.0), decimals((y1 - y0) / unit / 5.0));
    let xf = move |v: &f64| tick(*v, dx.saturating_sub(1));
    let yf = move |v: &f64| tick(*v / unit, dy.saturating_sub(1));
    chart
        .configure_mesh()
        .x_desc(panel.x_label.as_str())
        .y_desc(y_desc.as_str())
        .axis_desc_style(text(16.0))
        .label_style(text(13.0))
        .x_labels(7)
        .y_labels(7)
        .x_label_formatter(&xf)
        .y_label_formatter(&yf)
        .bold_line_style(RGBColor(222, 222, 222).stroke_width(px(1.0).max(1) as u32))
        .light_line_style(RGBColor(245, 245, 245))
        .axis_style(BLACK.stroke_width(px(1.0).max(1) as u32))
        .set_all_tick_mark_size(px(5.0))
        .draw()
        .map_err(e)?;
    if panel.zero_line && y0 < 0.0 && y1 > 0.0 {
        chart
            .draw_series(LineSeries::new(
                [(x0, 0.0), (x1, 0.0)],
                RGBColor(150, 150, 150).stroke_width(px(1.0).max(1) as u32),
            ))
            .map_err(e)?;
    }
    let (w, h) = chart.plotting_area().dim_in_pixel();
    let (sx, sy) = (w as f64 / (x1 - x0), h as f64 / (y1 - y0));
    let mut labelled = 0usize;
    let show_legend = panel.legend != LegendAt::Hidden;
    for s in &panel.series {
        let colour = rgb(s.colour);
        match s.style {
            Style::Line { dash, width } => {
                let stroke = (width as f64 * scale).round().max(1.0) as u32;
                let style = colour.stroke_width(stroke);
                let pattern: Vec<f64> = dash.pattern().iter().map(|v| v * scale).collect();
                let mut pieces = Vec::new();
                for run in finite_runs(s) {
                    let pix: Vec<(f64, f64)> = run.iter().map(|(x, y)| ((x - x0) * sx, (y - y0) * sy)).collect();
                    for piece in dash_polyline(&pix, &pattern) {
                        pieces.push(piece.into_iter().map(|(u, v)| (x0 + u / sx, y0 + v / sy)).collect::<Vec<_>>());
                    }
                }
                // A line without data still gets its legend entry (a legend-only key, e.g.
                // "solid: exact fit" in a figure whose lines take their points' colours).
                if pieces.is_empty() && s.x.is_empty() {
                    pieces.push(Vec::new());
                }
                for (i, piece) in pieces.into_iter().enumerate() {
                    let anno = chart.draw_series(LineSeries::new(piece, style)).map_err(e)?;
                    if i == 0 && show_legend && !s.label.is_empty() {
                        let len = px(30.0);
                        let segs = legend_pieces(dash, len);
                        anno.label(s.label.as_str()).legend(move |(x, y)| {
                            EmptyElement::at((x, y))
                                + PathElement::new(vec![(segs[0].0, 0), (segs[0].1, 0)], style)
                                + PathElement::new(vec![(segs[1].0, 0), (segs[1].1, 0)], style)
                                + PathElement::new(vec![(segs[2].0, 0), (segs[2].1, 0)], style)
                        });
                        labelled += 1;
                    }
                }
            }
            Style::Points { marker } => {
                let points: Vec<(f64, f64, f64)> = s
                    .drawn_x()
                    .zip(&s.y)
                    .enumerate()
                    .filter(|(_, (x, y))| x.is_finite() && y.is_finite())
                    .map(|(i, (x, y))| {
                        (
                            x,
                            *y,
                            s.y_err
                                .as_ref()
                                .and_then(|e| e.get(i))
                                .copied()
                                .filter(|e| e.is_finite() && *e > 0.0)
                                .unwrap_or(0.0),
                        )
                    })
                    .collect();
                if points.is_empty() {
                    continue;
                }
                let bar = colour.stroke_width(px(1.2).max(1) as u32);
                let cap = px(4.0);
                let with_err: Vec<&(f64, f64, f64)> = points.iter().filter(|p| p.2 > 0.0).collect();
                chart
                    .draw_series(with_err.iter().map(|&&(x, y, err)| PathElement::new(vec![(x, y - err), (x, y + err)], bar)))
                    .map_err(e)?;
                chart
                    .draw_series(
                        with_err.iter().flat_map(|&&(x, y, err)| {
                            [y - err, y + err].map(|yy| EmptyElement::at((x, yy)) + PathElement::new(vec![(-cap, 0), (cap, 0)], bar))
                        }),
                    )
                    .map_err(e)?;
                let shape = marker_shape(marker, 4.2 * scale);
                let fill = colour.filled();
                let edge = BLACK.mix(0.55).stroke_width(px(0.8).max(1) as u32);
                let outline: Vec<(i32, i32)> = shape.iter().copied().chain(shape.first().copied()).collect();
                let anno = chart
                    .draw_series(
                        points
                            .iter()
                            .map(|&(x, y, _)| EmptyElement::at((x, y)) + Polygon::new(shape.clone(), fill) + PathElement::new(outline.clone(), edge)),
                    )
                    .map_err(e)?;
                if show_legend && !s.label.is_empty() {
                    let (shape, outline, mid) = (shape.clone(), outline.clone(), px(15.0));
                    anno.label(s.label.as_str())
                        .legend(move |(x, y)| EmptyElement::at((x + mid, y)) + Polygon::new(shape.clone(), fill) + PathElement::new(outline.clone(), edge));
                    labelled += 1;
                }
            }
        }
    }
    if labelled > 0 {
        let at = if panel.legend == LegendAt::Auto {
            auto_corner(panel, (x0, x1), (y0, y1))
        } else {
            panel.legend
        };
        chart
            .configure_series_labels()
            .position(legend_pos(at))
            .background_style(WHITE.mix(0.88))
            .border_style(RGBColor(170, 170, 170))
            .label_font(text(13.0))
            .legend_area_size(px(38.0))
            .margin(px(10.0))
            .draw()
            .map_err(e)?;
    }
    if !panel.has_data() {
        let (aw, ah) = area.dim_in_pixel();
        let style = text(16.0).color(&RGBColor(120, 120, 120)).pos(plotters::style::text_anchor::Pos::new(
            plotters::style::text_anchor::HPos::Center,
            plotters::style::text_anchor::VPos::Center,
        ));
        area.draw_text("no data (yet)", &style, (aw as i32 / 2, ah as i32 / 2)).map_err(e)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dashes_cover_the_on_fraction_of_a_line() {
        let line = [(0.0, 0.0), (100.0, 0.0)];
        let pieces = dash_polyline(&line, &[10.0, 10.0]);
        assert_eq!(pieces.len(), 5);
        let on: f64 = pieces.iter().map(|p| p.last().unwrap().0 - p[0].0).sum();
        assert!((on - 50.0).abs() < 1e-9, "{on}");
        assert_eq!(dash_polyline(&line, &[]).len(), 1);
    }

    #[test]
    fn dashes_follow_corners() {
        let line = [(0.0, 0.0), (6.0, 0.0), (6.0, 6.0)];
        let pieces = dash_polyline(&line, &[10.0, 2.0]);
        assert_eq!(pieces[0], vec![(0.0, 0.0), (6.0, 0.0), (6.0, 4.0)]);
    }

    #[test]
    fn small_axes_get_a_power_of_ten() {
        assert_eq!(axis_power(-0.0017, 0.0001), -3);
        assert_eq!(axis_power(0.0, 0.0009), -4);
        assert_eq!(axis_power(-0.3, 0.9), 0);
        assert_eq!(superscript(-4), "⁻⁴");
    }

    #[test]
    fn ticks_drop_the_sign_of_zero() {
        assert_eq!(tick(-0.0001, 2), "0.00");
        assert_eq!(tick(-0.25, 2), "-0.25");
    }
}
