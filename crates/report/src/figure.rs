//! A figure as data: panels, axes and series with their styles, independent of how it is
//! drawn. The figure builders fill these; [`crate::plot`] draws them; the same data is written
//! as the figure's CSV.

use std::fmt::Write as _;

/// An sRGB colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Colour(pub u8, pub u8, pub u8);

impl Colour {
    /// Green of the paper's dot-dashed curves.
    pub const GREEN: Colour = Colour(0x2c, 0xa0, 0x2c);
    /// Red of the paper's dashed curves.
    pub const RED: Colour = Colour(0xd6, 0x27, 0x28);
    /// Blue of the paper's solid curves.
    pub const BLUE: Colour = Colour(0x1f, 0x50, 0xb4);
    /// Dark blue (paper Fig. 3, omega = 1.5).
    pub const DARK_BLUE: Colour = Colour(0x08, 0x30, 0x80);
    /// Light blue (paper Fig. 3, omega = 5; Fig. 4, omega = 6.34).
    pub const LIGHT_BLUE: Colour = Colour(0x4a, 0x9c, 0xe8);
    /// Cyan (paper Fig. 3, omega = 7.5).
    pub const CYAN: Colour = Colour(0x00, 0xb8, 0xc8);
    /// Orange (paper Fig. 4, omega = 4.44; Fig. 7, the 2 omega harmonic).
    pub const ORANGE: Colour = Colour(0xff, 0x7f, 0x0e);
    /// Black, for reference values.
    pub const BLACK: Colour = Colour(0, 0, 0);
    /// Grey, for guides.
    pub const GREY: Colour = Colour(0x80, 0x80, 0x80);
    /// Purple, for a fourth frequency.
    pub const PURPLE: Colour = Colour(0x94, 0x67, 0xbd);
    /// Brown, for a fifth.
    pub const BROWN: Colour = Colour(0x8c, 0x56, 0x4b);

    /// `#rrggbb`.
    pub fn hex(self) -> String {
        format!("#{:02x}{:02x}{:02x}", self.0, self.1, self.2)
    }
}

/// A line's dash pattern (the paper names solid, dashed and dot-dashed lines).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dash {
    /// Solid.
    Solid,
    /// Dashed.
    Dashed,
    /// Dot-dashed.
    DotDashed,
    /// Dotted.
    Dotted,
}

impl Dash {
    /// On/off lengths in units of the line width's scale (pixels at scale 1); empty for solid.
    pub fn pattern(self) -> &'static [f64] {
        match self {
            Dash::Solid => &[],
            Dash::Dashed => &[9.0, 5.0],
            Dash::DotDashed => &[9.0, 4.0, 2.0, 4.0],
            Dash::Dotted => &[2.0, 4.0],
        }
    }

    /// The word used in captions.
    pub fn name(self) -> &'static str {
        match self {
            Dash::Solid => "solid",
            Dash::Dashed => "dashed",
            Dash::DotDashed => "dot-dashed",
            Dash::Dotted => "dotted",
        }
    }
}

/// A point marker.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Marker {
    /// Circle.
    Circle,
    /// Square.
    Square,
    /// Diamond.
    Diamond,
    /// Upward triangle.
    Triangle,
    /// Five-pointed star (reference values).
    Star,
}

impl Marker {
    /// The word used in captions.
    pub fn name(self) -> &'static str {
        match self {
            Marker::Circle => "circles",
            Marker::Square => "squares",
            Marker::Diamond => "diamonds",
            Marker::Triangle => "triangles",
            Marker::Star => "stars",
        }
    }
}

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Style {
    /// A line.
    Line {
        /// Dash pattern.
        dash: Dash,
        /// Width at scale 1 \[px\].
        width: u32,
    },
    /// Markers, with vertical error bars when the series has them.
    Points {
        /// Marker shape.
        marker: Marker,
    },
}

/// One curve or point set.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend text (empty: not in the legend).
    pub label: String,
    /// Colour.
    pub colour: Colour,
    /// Style.
    pub style: Style,
    /// Abscissae.
    pub x: Vec<f64>,
    /// Ordinates (non-finite values break a line and skip a point).
    pub y: Vec<f64>,
    /// Symmetric vertical error bars (one standard deviation or standard error; the caption says which).
    pub y_err: Option<Vec<f64>>,
    /// A horizontal offset for display only (side by side markers at one abscissa): drawn
    /// at `x + x_shift`, written to the figure's CSV at `x`, the true value.
    pub x_shift: f64,
}

impl Series {
    /// A line.
    pub fn line(label: impl Into<String>, colour: Colour, dash: Dash, x: Vec<f64>, y: Vec<f64>) -> Self {
        Self {
            label: label.into(),
            colour,
            style: Style::Line { dash, width: 2 },
            x,
            y,
            y_err: None,
            x_shift: 0.0,
        }
    }

    /// Points with optional error bars.
    pub fn points(label: impl Into<String>, colour: Colour, marker: Marker, x: Vec<f64>, y: Vec<f64>, y_err: Option<Vec<f64>>) -> Self {
        Self {
            label: label.into(),
            colour,
            style: Style::Points { marker },
            x,
            y,
            y_err,
            x_shift: 0.0,
        }
    }

    /// The same series drawn `dx` to the right (see [`Series::x_shift`]).
    pub fn shifted(self, dx: f64) -> Self {
        Self { x_shift: dx, ..self }
    }

    /// The abscissae as drawn.
    pub fn drawn_x(&self) -> impl Iterator<Item = f64> + '_ {
        self.x.iter().map(move |x| x + self.x_shift)
    }

    /// A legend entry without data: explains a line style used by other, unlabelled series.
    pub fn key(label: impl Into<String>, colour: Colour, dash: Dash) -> Self {
        Self::line(label, colour, dash, Vec::new(), Vec::new())
    }

    /// Whether any point can be drawn.
    pub fn has_data(&self) -> bool {
        self.x.iter().zip(&self.y).any(|(x, y)| x.is_finite() && y.is_finite())
    }

    /// Whether it is a legend-only key.
    pub fn is_key(&self) -> bool {
        self.x.is_empty() && matches!(self.style, Style::Line { .. }) && !self.label.is_empty()
    }
}

/// Where a panel's legend goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LegendAt {
    /// The corner with the fewest data points under it.
    Auto,
    /// No legend (another panel of the figure carries it).
    Hidden,
    /// Upper right.
    UpperRight,
    /// Lower right.
    LowerRight,
    /// Upper left.
    UpperLeft,
    /// Lower left.
    LowerLeft,
}

/// One set of axes.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    /// Title above the axes, e.g. `(a) g_ω(χ)`.
    pub title: String,
    /// Abscissa label, with its symbol.
    pub x_label: String,
    /// Ordinate label, with its symbol.
    pub y_label: String,
    /// Fixed abscissa range; automatic (data with a margin) when `None`.
    pub x_range: Option<(f64, f64)>,
    /// Fixed ordinate range.
    pub y_range: Option<(f64, f64)>,
    /// Draw the line `y = 0`.
    pub zero_line: bool,
    /// Legend position.
    pub legend: LegendAt,
    /// The series, drawn in order.
    pub series: Vec<Series>,
}

impl Panel {
    /// A panel with automatic ranges, a zero line and the legend placed automatically.
    pub fn new(title: impl Into<String>, x_label: impl Into<String>, y_label: impl Into<String>) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            x_range: None,
            y_range: None,
            zero_line: true,
            legend: LegendAt::Auto,
            series: Vec::new(),
        }
    }

    /// Whether any series has data (legend keys do not count).
    pub fn has_data(&self) -> bool {
        self.series.iter().any(Series::has_data)
    }
}

/// A figure: one or more panels side by side, with its caption.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// File stem, e.g. `fig1_elastic`.
    pub id: String,
    /// Number as shown, e.g. `1` or `3b`.
    pub number: String,
    /// One-line title.
    pub title: String,
    /// Caption (plain text; says what the markers, lines and error bars are).
    pub caption: String,
    /// Panels, left to right.
    pub panels: Vec<Panel>,
}

impl Figure {
    /// The figure's data as CSV: `panel,series,x,y,y_err`, one row per point.
    pub fn to_csv(&self) -> String {
        let mut out = String::from("panel,series,x,y,y_err\n");
        for p in &self.panels {
            for s in &p.series {
                for (i, (x, y)) in s.x.iter().zip(&s.y).enumerate() {
                    let e = s.y_err.as_ref().and_then(|e| e.get(i)).map(|e| num(*e)).unwrap_or_default();
                    let _ = writeln!(out, "{},{},{},{},{}", csv_field(&p.title), csv_field(&s.label), num(*x), num(*y), e);
                }
            }
        }
        out
    }
}

/// A number for CSV: 10 significant digits, empty for NaN.
pub fn num(v: f64) -> String {
    if v.is_nan() { String::new() } else { format!("{v:.9e}") }
}

/// A CSV field, quoted when needed.
pub fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_owned()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_shifted_series_is_drawn_apart_but_written_to_csv_at_its_true_abscissa() {
        let s = Series::points("m", Colour::BLUE, Marker::Circle, vec![1.9, 4.44], vec![1.0, 2.0], None).shifted(0.076);
        assert_eq!(s.drawn_x().collect::<Vec<_>>(), vec![1.9 + 0.076, 4.44 + 0.076]);
        let mut p = Panel::new("(a)", "ω", "κ");
        p.series.push(s);
        let fig = Figure {
            id: "f".into(),
            number: "1".into(),
            title: "t".into(),
            caption: String::new(),
            panels: vec![p],
        };
        let xs: Vec<String> = fig.to_csv().lines().skip(1).map(|l| l.split(',').nth(2).unwrap().to_owned()).collect();
        assert_eq!(xs, vec![num(1.9), num(4.44)]);
    }
}
