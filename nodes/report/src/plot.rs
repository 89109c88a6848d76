//! Figures of the study report, rendered as SVG text.
//!
//! Each function takes plain numbers and returns the finished SVG document as a
//! `String`; nothing here touches files, so the report writer decides where a
//! figure goes. The figure kinds follow the robust-design study the project
//! reproduces:
//!
//! - [`dual_axis_runs`]: mean μ (left axis) and S/N ratio η (right axis) over the
//!   inner-array runs T1..Tn (the paper's Fig. 6), where for "smaller is better"
//!   η = −10 log₁₀((1/n) Σ W²).
//! - [`main_effects`]: level means of each controllable factor, one panel per factor
//!   on a shared y range, with the grand mean dashed.
//! - [`grouped_bars`]: W per running condition S1..S16, initial against optimized
//!   parameters (Fig. 7).
//! - [`time_history`]: floor-acceleration signals (Fig. 8), decimated by
//!   [`decimate_min_max`] so peaks survive.
//! - [`line_chart`]: W against speed, curve radius or load (Fig. 9).
//! - [`spectrum_with_weighting`]: amplitude spectra on a logarithmic frequency axis,
//!   with the Sperling frequency weighting on a secondary axis.
//! - [`scatter_predicted_actual`]: surrogate prediction against simulation, with
//!   the line y = x on equal axis ranges.
//!
//! Text is written as SVG `<text>` elements, so no font files are needed to
//! render; the viewer picks a sans-serif face. Colours come from one fixed,
//! colour-blind-safe palette (Okabe–Ito), assigned to series in order, so the
//! same series index has the same colour in every figure.
//!
//! Input is checked before anything is drawn: an empty series, a non-finite
//! value or x/y of different lengths is an error naming the series. A constant
//! series gets a padded range instead of a zero-height axis.

use plotters::coord::Shift;
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

/// Why a figure could not be drawn.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlotError {
    /// The figure was given no series (or no factors, no categories) at all.
    #[error("{figure}: nothing to draw ({reason})")]
    NoData {
        /// Figure function that was called.
        figure: &'static str,
        /// What was missing.
        reason: String,
    },
    /// A series has no points.
    #[error("series `{name}` is empty")]
    EmptySeries {
        /// Name of the series.
        name: String,
    },
    /// Two sequences that must pair up have different lengths.
    #[error("series `{name}`: {what} has {left} values but {other} has {right}")]
    LengthMismatch {
        /// Name of the series.
        name: String,
        /// The first sequence (e.g. `x`).
        what: &'static str,
        /// Its length.
        left: usize,
        /// The second sequence (e.g. `y`).
        other: &'static str,
        /// Its length.
        right: usize,
    },
    /// A value is NaN or infinite.
    #[error("series `{name}`: {axis}[{index}] = {value} is not finite")]
    NonFinite {
        /// Name of the series.
        name: String,
        /// Which sequence holds the value.
        axis: &'static str,
        /// Position of the value.
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// Values are finite but cannot be placed on the requested axis.
    #[error("series `{name}`: {reason}")]
    InvalidData {
        /// Name of the series.
        name: String,
        /// Why the values cannot be drawn.
        reason: String,
    },
    /// The chart description is unusable.
    #[error("chart {field} = {value}: {reason}")]
    InvalidChart {
        /// Field of [`Chart`] at fault.
        field: &'static str,
        /// Its value.
        value: String,
        /// Why it is rejected.
        reason: String,
    },
    /// The drawing library reported a failure.
    #[error("drawing failed: {reason}")]
    Drawing {
        /// The library's message.
        reason: String,
    },
}

/// One named sequence of points.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend text.
    pub name: String,
    /// Abscissae (ignored by [`grouped_bars`], which places y per category).
    pub x: Vec<f64>,
    /// Ordinates, one per abscissa.
    pub y: Vec<f64>,
}

impl Series {
    /// A series from its name and points.
    pub fn new(name: impl Into<String>, x: Vec<f64>, y: Vec<f64>) -> Self {
        Self {
            name: name.into(),
            x,
            y,
        }
    }
}

/// Title, axis labels (with units, drawn as given) and pixel size of a figure.
#[derive(Debug, Clone, PartialEq)]
pub struct Chart {
    /// Caption above the plot; empty for none.
    pub title: String,
    /// Label of the x axis.
    pub x_label: String,
    /// Label of the (left) y axis.
    pub y_label: String,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
}

impl Chart {
    /// A chart of the default size, 800 × 500 pixels.
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
    ) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            width: 800,
            height: 500,
        }
    }

    fn check(&self) -> Result<(), PlotError> {
        for (field, value) in [("width", self.width), ("height", self.height)] {
            if !(MIN_SIDE..=MAX_SIDE).contains(&value) {
                return Err(PlotError::InvalidChart {
                    field,
                    value: value.to_string(),
                    reason: format!("must be between {MIN_SIDE} and {MAX_SIDE} pixels"),
                });
            }
        }
        Ok(())
    }
}

/// Signals longer than this are decimated by [`time_history`] before drawing.
pub const MAX_DRAWN_POINTS: usize = 4000;

/// Smallest side that still leaves room for labels, and a sanity cap.
const MIN_SIDE: u32 = 200;
const MAX_SIDE: u32 = 8000;

/// Okabe–Ito colours (black and yellow left out: black is kept for reference
/// lines, yellow is unreadable on white).
const PALETTE: [RGBColor; 6] = [
    RGBColor(0, 114, 178),   // blue
    RGBColor(213, 94, 0),    // vermillion
    RGBColor(0, 158, 115),   // bluish green
    RGBColor(204, 121, 167), // reddish purple
    RGBColor(230, 159, 0),   // orange
    RGBColor(86, 180, 233),  // sky blue
];

/// Reference lines (y = x, grand mean, weighting curve).
const REFERENCE: RGBColor = RGBColor(64, 64, 64);

const FONT: &str = "sans-serif";
const TITLE_SIZE: u32 = 26;
const LABEL_SIZE: u32 = 20;
const TICK_SIZE: u32 = 17;
const X_TICKS: usize = 8;
const Y_TICKS: usize = 7;
/// Category axes label every category up to this many, then every k-th.
const MAX_CATEGORY_LABELS: usize = 20;

fn palette(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

fn drawing<E: std::fmt::Display>(e: E) -> PlotError {
    PlotError::Drawing {
        reason: e.to_string(),
    }
}

fn check_values(name: &str, axis: &'static str, values: &[f64]) -> Result<(), PlotError> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(PlotError::NonFinite {
            name: name.to_owned(),
            axis,
            index,
            value: values[index],
        }),
        None => Ok(()),
    }
}

fn check_pair(
    name: &str,
    (what, left): (&'static str, &[f64]),
    (other, right): (&'static str, &[f64]),
) -> Result<(), PlotError> {
    if left.is_empty() && right.is_empty() {
        return Err(PlotError::EmptySeries {
            name: name.to_owned(),
        });
    }
    if left.len() != right.len() {
        return Err(PlotError::LengthMismatch {
            name: name.to_owned(),
            what,
            left: left.len(),
            other,
            right: right.len(),
        });
    }
    check_values(name, what, left)?;
    check_values(name, other, right)
}

fn check_series(s: &Series) -> Result<(), PlotError> {
    check_pair(&s.name, ("x", &s.x), ("y", &s.y))
}

fn check_all(figure: &'static str, series: &[Series]) -> Result<(), PlotError> {
    if series.is_empty() {
        return Err(PlotError::NoData {
            figure,
            reason: "no series given".into(),
        });
    }
    series.iter().try_for_each(check_series)
}

/// Smallest and largest of finite values; `None` when there are none.
fn extent(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    values.into_iter().fold(None, |acc, v| match acc {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    })
}

/// Axis range around `[lo, hi]` with `frac` of the span added on each side.
///
/// A (nearly) constant range would give a zero-height axis, so it is opened to
/// ±10 % of the value, or ±1 around zero.
fn padded(name: &str, (lo, hi): (f64, f64), frac: f64) -> Result<(f64, f64), PlotError> {
    let span = hi - lo;
    let scale = lo.abs().max(hi.abs());
    let (a, b) = if span <= scale * 1e-12 || span == 0.0 {
        let pad = if scale > 0.0 { 0.1 * scale } else { 1.0 };
        (lo - pad, hi + pad)
    } else {
        (lo - frac * span, hi + frac * span)
    };
    if a.is_finite() && b.is_finite() && a < b {
        Ok((a, b))
    } else {
        Err(PlotError::InvalidData {
            name: name.to_owned(),
            reason: format!("values from {lo} to {hi} are too large to place on an axis"),
        })
    }
}

/// Range for bars or amplitudes: padded, but a side that the data keep at or
/// beyond zero stays exactly at zero so bar heights compare honestly.
fn zero_based(name: &str, (lo, hi): (f64, f64)) -> Result<(f64, f64), PlotError> {
    let (lo0, hi0) = (lo.min(0.0), hi.max(0.0));
    let (a, b) = padded(name, (lo0, hi0), 0.08)?;
    Ok((
        if lo >= 0.0 { 0.0 } else { a },
        if hi <= 0.0 { 0.0 } else { b },
    ))
}

/// Renders into a fresh SVG string; `draw` gets the white root area.
fn render<F>(width: u32, height: u32, draw: F) -> Result<String, PlotError>
where
    F: FnOnce(&DrawingArea<SVGBackend<'_>, Shift>) -> Result<(), PlotError>,
{
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(drawing)?;
        draw(&root)?;
        root.present().map_err(drawing)?;
    }
    Ok(buf)
}

fn builder<'a, 'b>(
    area: &'a DrawingArea<SVGBackend<'b>, Shift>,
    title: &str,
    left_area: u32,
    right_area: u32,
) -> ChartBuilder<'a, 'static, SVGBackend<'b>> {
    let mut b = ChartBuilder::on(area);
    b.margin(14)
        .x_label_area_size(52)
        .y_label_area_size(left_area)
        .right_y_label_area_size(right_area);
    if !title.is_empty() {
        b.caption(title, (FONT, TITLE_SIZE));
    }
    b
}

/// Labels category `i` (1-based position `v`) with `labels[i - 1]`; positions
/// between categories stay blank.
fn category_label(v: f64, labels: &[String]) -> String {
    let i = v.round();
    if (v - i).abs() < 1e-6 && i >= 1.0 && (i as usize) <= labels.len() {
        labels[i as usize - 1].clone()
    } else {
        String::new()
    }
}

/// Axis of `n` categories at positions 1..=n over [0.5, n + 0.5], ticked at
/// the categories (thinned to at most [`MAX_CATEGORY_LABELS`] labels).
///
/// Positions stay continuous so bars can sit beside a category's centre.
struct CategoryAxis {
    linear: RangedCoordf64,
    ticks: Vec<f64>,
}

impl CategoryAxis {
    fn new(n: usize) -> Self {
        let step = n.div_ceil(MAX_CATEGORY_LABELS).max(1);
        Self {
            linear: (0.5..n as f64 + 0.5).into(),
            ticks: (1..=n).step_by(step).map(|i| i as f64).collect(),
        }
    }
}

impl Ranged for CategoryAxis {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        self.linear.map(value, limit)
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        // Category axes have no minor grid.
        if hint.weight().allow_light_points() {
            Vec::new()
        } else {
            self.ticks.clone()
        }
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.linear.range()
    }
}

/// Approximate size in pixels of the plotting area that [`builder`] leaves
/// inside a `width` × `height` figure.
fn plot_pixels(width: u32, height: u32, title: &str, left: u32, right: u32) -> (f64, f64) {
    let caption = if title.is_empty() { 0 } else { TITLE_SIZE + 8 };
    let w = width.saturating_sub(left + right + 28).max(1);
    let h = height.saturating_sub(52 + 28 + caption).max(1);
    (f64::from(w), f64::from(h))
}

/// Where the legend goes, and by what fraction of its span the top of the y
/// range must be raised so that the legend covers no data.
#[derive(Debug, Clone, Copy, PartialEq)]
struct LegendPlan {
    corner: Corner,
    grow: f64,
}

/// Corner of the plot for the legend, in order of preference.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Corner {
    UpperRight,
    UpperLeft,
    LowerRight,
    LowerLeft,
}

impl LegendPlan {
    fn pos(&self) -> SeriesLabelPosition {
        match self.corner {
            Corner::UpperRight => SeriesLabelPosition::UpperRight,
            Corner::UpperLeft => SeriesLabelPosition::UpperLeft,
            Corner::LowerRight => SeriesLabelPosition::LowerRight,
            Corner::LowerLeft => SeriesLabelPosition::LowerLeft,
        }
    }

    /// `(lo, hi)` raised at the top by `grow` of its span.
    fn raise(&self, (lo, hi): (f64, f64)) -> (f64, f64) {
        (lo, hi + self.grow * (hi - lo))
    }
}

/// Finds a corner of the plot that the legend can cover without hiding data.
///
/// `lines` are the drawn polylines in data units (joined points are
/// interpolated, so a steep segment through a corner counts too); `labels` are
/// the legend entries. The legend's footprint is estimated from the label
/// lengths and the font size. If every corner holds data, the y range is
/// raised so that the upper right is free.
fn plan_legend(
    lines: &[Vec<(f64, f64)>],
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
    labels: &[&str],
    (plot_w, plot_h): (f64, f64),
    upper_only: bool,
) -> LegendPlan {
    let font_px = f64::from(TICK_SIZE) / 1.24;
    let chars = labels.iter().map(|l| l.chars().count()).max().unwrap_or(0) as f64;
    // Margin, glyph, gap and text; entry height from plotters' label layout.
    let w_px = 10.0 + 14.0 + 36.0 + 0.62 * font_px * chars + 10.0;
    let h_px = 10.0 + 16.0 + labels.len() as f64 * 1.6 * font_px;
    let fw = (w_px / plot_w).min(1.0);
    let fh = (h_px / plot_h).min(0.9);
    let mut counts = [0usize; 4]; // UR, UL, LR, LL: the order of preference
    let mut visit = |x: f64, y: f64| {
        let u = (x - x0) / (x1 - x0);
        let v = (y - y0) / (y1 - y0);
        let (left, right) = (u <= fw, u >= 1.0 - fw);
        let (top, bottom) = (v >= 1.0 - fh, v <= fh);
        counts[0] += usize::from(right && top);
        counts[1] += usize::from(left && top);
        counts[2] += usize::from(right && bottom);
        counts[3] += usize::from(left && bottom);
    };
    for line in lines {
        // Dense lines need no interpolation; sparse ones do.
        let steps = if line.len() < 500 { 16 } else { 1 };
        if let Some(&(x, y)) = line.first() {
            visit(x, y);
        }
        for pair in line.windows(2) {
            let ((xa, ya), (xb, yb)) = (pair[0], pair[1]);
            for k in 1..=steps {
                let t = k as f64 / steps as f64;
                visit(xa + t * (xb - xa), ya + t * (yb - ya));
            }
        }
    }
    let candidates = if upper_only { 2 } else { 4 };
    let corners = [
        Corner::UpperRight,
        Corner::UpperLeft,
        Corner::LowerRight,
        Corner::LowerLeft,
    ];
    match (0..candidates).find(|&c| counts[c] == 0) {
        Some(c) => LegendPlan {
            corner: corners[c],
            grow: 0.0,
        },
        None => LegendPlan {
            corner: Corner::UpperRight,
            grow: fh / (1.0 - fh),
        },
    }
}

/// Step between the ticks plotters draws on a linear axis over `span` with at
/// most `max_ticks` labels: the smallest 1, 2 or 5 × 10^k that fits.
fn tick_step((lo, hi): (f64, f64), max_ticks: usize) -> f64 {
    let span = hi - lo;
    let mut best = 10f64.powf(span.log10().ceil());
    let mut k = span.log10().ceil() as i32;
    loop {
        for m in [5.0, 2.0, 1.0] {
            let step = m * 10f64.powi(k - 1);
            let count = (hi / step).floor() - (lo / step).ceil() + 1.0;
            if count > max_ticks as f64 || !step.is_normal() {
                return best;
            }
            best = step;
        }
        k -= 1;
    }
}

/// Tick text for a linear axis: as many decimals as the tick step needs, the
/// same for every tick, and more only where a value would otherwise print
/// wrongly.
fn tick_text(v: f64, step: f64) -> String {
    let big = v.abs().max(step);
    if !(1e-3..1e6).contains(&big) {
        let digits = ((big / step).log10().ceil().max(0.0)) as usize;
        return format!("{v:.digits$e}");
    }
    let mut d = (-step.log10().floor()).max(0.0) as usize;
    while d < 12 {
        let scale = 10f64.powi(d as i32);
        if ((v * scale).round() / scale - v).abs() <= step * 1e-6 {
            break;
        }
        d += 1;
    }
    // Ticks at zero come out of the arithmetic as ±tiny; print them as 0.
    let v = if v.abs() < step * 1e-6 { 0.0 } else { v };
    format!("{v:.d$}")
}

/// Formatter closure for a linear axis over `range` with `max_ticks` labels.
fn ticks(range: (f64, f64), max_ticks: usize) -> impl Fn(&f64) -> String {
    let step = tick_step(range, max_ticks);
    move |v: &f64| tick_text(*v, step)
}

/// Points of a series as pairs.
fn pairs(x: &[f64], y: &[f64]) -> Vec<(f64, f64)> {
    x.iter().copied().zip(y.iter().copied()).collect()
}

fn line_legend(color: RGBColor) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], color.stroke_width(3))
}

fn bar_legend(color: RGBColor) -> impl Fn((i32, i32)) -> Rectangle<(i32, i32)> {
    move |(x, y)| Rectangle::new([(x, y - 6), (x + 16, y + 6)], color.filled())
}

/// Padded axis range over `values` (see [`padded`]).
fn axis_range(
    name: &str,
    values: impl IntoIterator<Item = f64>,
    frac: f64,
) -> Result<(f64, f64), PlotError> {
    Ok(extent(values)
        .map(|e| padded(name, e, frac))
        .transpose()?
        .unwrap_or((0.0, 1.0)))
}

/// Starts a mesh in the house style: major grid only, faint, fonts set.
macro_rules! styled_mesh {
    ($ctx:expr) => {
        $ctx.configure_mesh()
            .max_light_lines(0)
            .bold_line_style(BLACK.mix(0.12))
            .label_style((FONT, TICK_SIZE))
            .axis_desc_style((FONT, LABEL_SIZE))
    };
}

macro_rules! draw_legend {
    ($ctx:expr, $pos:expr) => {
        $ctx.configure_series_labels()
            .position($pos)
            .margin(10)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.5))
            .label_font((FONT, TICK_SIZE))
            .draw()
            .map_err(drawing)
    };
}

/// Draws the mesh of a chart on linear axes: labels, ticks, faint grid.
macro_rules! linear_mesh {
    ($ctx:expr, $chart:expr, $fx:expr, $fy:expr) => {
        styled_mesh!($ctx)
            .x_desc($chart.x_label.as_str())
            .y_desc($chart.y_label.as_str())
            .x_labels(X_TICKS)
            .y_labels(Y_TICKS)
            .x_label_formatter($fx)
            .y_label_formatter($fy)
            .draw()
            .map_err(drawing)
    };
}

/// Where the legend of a chart on linear axes goes, its y range raised for
/// it, and the tick steps of both axes.
struct LinearFrame {
    plan: LegendPlan,
    xr: (f64, f64),
    yr: (f64, f64),
}

impl LinearFrame {
    /// The frame for `lines` and `labels` over `xr` × `yr`.
    fn new(
        chart: &Chart,
        lines: &[Vec<(f64, f64)>],
        labels: &[&str],
        xr: (f64, f64),
        yr: (f64, f64),
    ) -> Self {
        let px = plot_pixels(chart.width, chart.height, &chart.title, 72, 0);
        let plan = plan_legend(lines, xr, yr, labels, px, false);
        Self {
            plan,
            xr,
            yr: plan.raise(yr),
        }
    }

    fn x_ticks(&self) -> impl Fn(&f64) -> String {
        ticks(self.xr, X_TICKS)
    }

    fn y_ticks(&self) -> impl Fn(&f64) -> String {
        ticks(self.yr, Y_TICKS)
    }
}

/// Lines of y against x, one per series, with a legend (Fig. 9: W against
/// speed, curve radius or load; also Fig. 7 drawn as lines).
///
/// Points are joined in the order given. With `markers`, every point also gets
/// a filled circle; a single-point series always gets one, since a line through
/// one point is invisible.
pub fn line_chart(chart: &Chart, series: &[Series], markers: bool) -> Result<String, PlotError> {
    chart.check()?;
    check_all("line_chart", series)?;
    let name = &series[0].name;
    let xr = axis_range(name, series.iter().flat_map(|s| s.x.iter().copied()), 0.03)?;
    let yr = axis_range(name, series.iter().flat_map(|s| s.y.iter().copied()), 0.08)?;
    let lines: Vec<Vec<(f64, f64)>> = series.iter().map(|s| pairs(&s.x, &s.y)).collect();
    let labels: Vec<&str> = series.iter().map(|s| s.name.as_str()).collect();
    let frame = LinearFrame::new(chart, &lines, &labels, xr, yr);
    let (plan, yr, fx, fy) = (frame.plan, frame.yr, frame.x_ticks(), frame.y_ticks());
    render(chart.width, chart.height, |root| {
        let mut ctx = builder(root, &chart.title, 72, 0)
            .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
            .map_err(drawing)?;
        linear_mesh!(ctx, chart, &fx, &fy)?;
        for (i, (s, line)) in series.iter().zip(&lines).enumerate() {
            let color = palette(i);
            ctx.draw_series(LineSeries::new(line.iter().copied(), color.stroke_width(2)))
                .map_err(drawing)?
                .label(s.name.as_str())
                .legend(line_legend(color));
            if markers || line.len() == 1 {
                ctx.draw_series(line.iter().map(|&p| Circle::new(p, 4, color.filled())))
                    .map_err(drawing)?;
            }
        }
        draw_legend!(ctx, plan.pos())
    })
}

/// Label of the secondary axis of [`dual_axis_runs`].
pub const SN_AXIS_LABEL: &str = "S/N ratio (dB)";

/// Mean (left axis) and S/N ratio (right axis, [`SN_AXIS_LABEL`]) over the
/// inner-array runs T1..Tn (Fig. 6).
///
/// `chart.y_label` labels the left axis; the right axis is always the S/N ratio
/// in decibels. Means are drawn with circles, S/N ratios with triangles, so the
/// two stay apart in greyscale print too.
pub fn dual_axis_runs(chart: &Chart, mean: &[f64], sn: &[f64]) -> Result<String, PlotError> {
    chart.check()?;
    check_pair("mean and S/N", ("mean", mean), ("sn", sn))?;
    let n = mean.len();
    let run_labels: Vec<String> = (1..=n).map(|i| format!("T{i}")).collect();
    let yr = axis_range("mean", mean.iter().copied(), 0.1)?;
    let sr = axis_range("sn", sn.iter().copied(), 0.1)?;
    let xr = (0.5, n as f64 + 0.5);
    let at_runs = |v: &[f64]| -> Vec<(f64, f64)> {
        v.iter()
            .enumerate()
            .map(|(i, &m)| (i as f64 + 1.0, m))
            .collect()
    };
    let (mean_pts, sn_pts) = (at_runs(mean), at_runs(sn));
    // Both series share one pixel frame: S/N in left-axis units for placing
    // the legend.
    let to_left = |s: f64| yr.0 + (s - sr.0) / (sr.1 - sr.0) * (yr.1 - yr.0);
    let lines = [
        mean_pts.clone(),
        sn_pts.iter().map(|&(x, s)| (x, to_left(s))).collect(),
    ];
    let (mean_label, sn_label) = ("mean (left axis)", "S/N (right axis)");
    let px = plot_pixels(chart.width, chart.height, &chart.title, 72, 72);
    let plan = plan_legend(&lines, xr, yr, &[mean_label, sn_label], px, false);
    let (yr, sr) = (plan.raise(yr), plan.raise(sr));
    let (fy, fs) = (ticks(yr, Y_TICKS), ticks(sr, Y_TICKS));
    render(chart.width, chart.height, |root| {
        let mut ctx = builder(root, &chart.title, 72, 72)
            .build_cartesian_2d(CategoryAxis::new(n), yr.0..yr.1)
            .map_err(drawing)?
            .set_secondary_coord(CategoryAxis::new(n), sr.0..sr.1);
        let fx = |v: &f64| category_label(*v, &run_labels);
        styled_mesh!(ctx)
            .x_desc(chart.x_label.as_str())
            .y_desc(chart.y_label.as_str())
            .x_label_formatter(&fx)
            .y_labels(Y_TICKS)
            .y_label_formatter(&fy)
            .draw()
            .map_err(drawing)?;
        ctx.configure_secondary_axes()
            .y_desc(SN_AXIS_LABEL)
            .y_labels(Y_TICKS)
            .y_label_formatter(&fs)
            .label_style((FONT, TICK_SIZE))
            .axis_desc_style((FONT, LABEL_SIZE))
            .draw()
            .map_err(drawing)?;
        let (c_mean, c_sn) = (palette(0), palette(1));
        ctx.draw_series(LineSeries::new(mean_pts.clone(), c_mean.stroke_width(2)))
            .map_err(drawing)?
            .label(mean_label)
            .legend(line_legend(c_mean));
        ctx.draw_series(mean_pts.iter().map(|&p| Circle::new(p, 4, c_mean.filled())))
            .map_err(drawing)?;
        ctx.draw_secondary_series(LineSeries::new(sn_pts.clone(), c_sn.stroke_width(2)))
            .map_err(drawing)?
            .label(sn_label)
            .legend(line_legend(c_sn));
        ctx.draw_secondary_series(
            sn_pts
                .iter()
                .map(|&p| TriangleMarker::new(p, 6, c_sn.filled())),
        )
        .map_err(drawing)?;
        draw_legend!(ctx, plan.pos())
    })
}

/// Legend text for the ungrouped points of [`scatter_predicted_actual`].
const UNGROUPED: &str = "samples";

/// Predicted against actual values with the line y = x (surrogate check).
///
/// Actual values go on the x axis, predictions on the y axis, both over the
/// same range, and the plot area is kept close to square so that distance
/// from the diagonal reads the same in both directions. With `groups` (one
/// label per point), points are coloured by group, legend entries in order of
/// first appearance; without, they are one series called "samples".
pub fn scatter_predicted_actual(
    chart: &Chart,
    predicted: &[f64],
    actual: &[f64],
    groups: Option<&[String]>,
) -> Result<String, PlotError> {
    chart.check()?;
    check_pair(
        "predicted vs actual",
        ("predicted", predicted),
        ("actual", actual),
    )?;
    if let Some(g) = groups
        && g.len() != predicted.len()
    {
        return Err(PlotError::LengthMismatch {
            name: "predicted vs actual".into(),
            what: "groups",
            left: g.len(),
            other: "predicted",
            right: predicted.len(),
        });
    }
    let r = axis_range(
        "predicted vs actual",
        predicted.iter().chain(actual).copied(),
        0.05,
    )?;
    let mut names: Vec<&str> = Vec::new();
    let member: Vec<usize> = match groups {
        Some(g) => g
            .iter()
            .map(|label| match names.iter().position(|n| n == label) {
                Some(k) => k,
                None => {
                    names.push(label);
                    names.len() - 1
                }
            })
            .collect(),
        None => {
            names.push(UNGROUPED);
            vec![0; predicted.len()]
        }
    };
    let side = square_width(chart.width, chart.height, &chart.title);
    let mut lines: Vec<Vec<(f64, f64)>> = vec![vec![(r.0, r.0), (r.1, r.1)]];
    lines.extend(actual.iter().zip(predicted).map(|(&a, &p)| vec![(a, p)]));
    let mut labels = vec!["y = x"];
    labels.extend(names.iter().copied());
    let px = plot_pixels(side, chart.height, &chart.title, 72, 0);
    let plan = plan_legend(&lines, r, r, &labels, px, false);
    // Raise both axes alike so that the ranges stay equal.
    let r = plan.raise(r);
    let f = ticks(r, Y_TICKS);
    render(chart.width, chart.height, |root| {
        let (w, h) = root.dim_in_pixel();
        let area = root.clone().shrink(((w - side) / 2, 0), (side, h));
        let mut ctx = builder(&area, &chart.title, 72, 0)
            .build_cartesian_2d(r.0..r.1, r.0..r.1)
            .map_err(drawing)?;
        styled_mesh!(ctx)
            .x_desc(chart.x_label.as_str())
            .y_desc(chart.y_label.as_str())
            .x_labels(Y_TICKS)
            .y_labels(Y_TICKS)
            .x_label_formatter(&f)
            .y_label_formatter(&f)
            .draw()
            .map_err(drawing)?;
        ctx.draw_series(LineSeries::new(
            [(r.0, r.0), (r.1, r.1)],
            REFERENCE.stroke_width(1),
        ))
        .map_err(drawing)?
        .label("y = x")
        .legend(line_legend(REFERENCE));
        for (k, name) in names.iter().enumerate() {
            let color = palette(k);
            let pts = actual
                .iter()
                .zip(predicted)
                .zip(&member)
                .filter(|&(_, &m)| m == k)
                .map(|((&a, &p), _)| Circle::new((a, p), 4, color.mix(0.85).filled()));
            ctx.draw_series(pts)
                .map_err(drawing)?
                .label(*name)
                .legend(move |(x, y)| Circle::new((x + 11, y), 4, color.filled()));
        }
        draw_legend!(ctx, plan.pos())
    })
}

/// A vertical reference line of [`trade_off`]: a limit, or the bound the
/// surrogate must keep below it.
#[derive(Debug, Clone, PartialEq)]
pub struct Marker {
    /// Legend text.
    pub name: String,
    /// Position on the x axis.
    pub x: f64,
}

/// Points of y against x, one colour per series, with vertical reference
/// lines (dashed, in the reference grey and then darker): the S/N of every
/// design against its worst case of a limit, with the limit drawn in, the
/// trade-off an engineer discusses.
pub fn trade_off(
    chart: &Chart,
    series: &[Series],
    markers: &[Marker],
) -> Result<String, PlotError> {
    chart.check()?;
    check_all("trade_off", series)?;
    check_values(
        "markers",
        "x",
        &markers.iter().map(|m| m.x).collect::<Vec<f64>>(),
    )?;
    let name = &series[0].name;
    let xr = axis_range(
        name,
        series
            .iter()
            .flat_map(|s| s.x.iter().copied())
            .chain(markers.iter().map(|m| m.x)),
        0.05,
    )?;
    let yr = axis_range(name, series.iter().flat_map(|s| s.y.iter().copied()), 0.08)?;
    let mut lines: Vec<Vec<(f64, f64)>> = series
        .iter()
        .flat_map(|s| pairs(&s.x, &s.y).into_iter().map(|p| vec![p]))
        .collect();
    lines.extend(markers.iter().map(|m| vec![(m.x, yr.0), (m.x, yr.1)]));
    let mut labels: Vec<&str> = series.iter().map(|s| s.name.as_str()).collect();
    labels.extend(markers.iter().map(|m| m.name.as_str()));
    let frame = LinearFrame::new(chart, &lines, &labels, xr, yr);
    let (plan, yr, fx, fy) = (frame.plan, frame.yr, frame.x_ticks(), frame.y_ticks());
    render(chart.width, chart.height, |root| {
        let mut ctx = builder(root, &chart.title, 72, 0)
            .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
            .map_err(drawing)?;
        linear_mesh!(ctx, chart, &fx, &fy)?;
        for (k, marker) in markers.iter().enumerate() {
            // The first marker (the limit) in black, the others grey.
            let color = if k == 0 { BLACK } else { REFERENCE };
            ctx.draw_series(DashedLineSeries::new(
                [(marker.x, yr.0), (marker.x, yr.1)],
                8,
                5,
                color.stroke_width(2),
            ))
            .map_err(drawing)?
            .label(marker.name.as_str())
            .legend(line_legend(color));
        }
        for (i, s) in series.iter().enumerate() {
            let color = palette(i);
            // Candidates (after the first series) get larger marks, so the
            // chosen designs stand out among the inner runs.
            let size = if i == 0 { 4 } else { 7 };
            ctx.draw_series(
                s.x.iter()
                    .zip(&s.y)
                    .map(|(&x, &y)| Circle::new((x, y), size, color.mix(0.85).filled())),
            )
            .map_err(drawing)?
            .label(s.name.as_str())
            .legend(move |(x, y)| Circle::new((x + 11, y), size, color.filled()));
        }
        draw_legend!(ctx, plan.pos())
    })
}

/// Width of the centred part of a `width` × `height` figure whose plot area,
/// after the caption, tick labels and axis labels that [`builder`] adds, is
/// about square.
fn square_width(width: u32, height: u32, title: &str) -> u32 {
    // Left label area 72 against bottom 52, plus the caption's height.
    let caption = if title.is_empty() { 0 } else { TITLE_SIZE + 8 };
    (height + 72).saturating_sub(52 + caption).clamp(1, width)
}

/// Main-effects plot: one panel per factor, side by side on a shared y range,
/// level means joined by a line, the grand mean dashed.
///
/// Each factor is `(name, level labels, level means)`. The grand mean is the
/// average of all plotted level means, which for a balanced orthogonal array
/// equals the overall mean of the runs (every factor's level means average to
/// it). The figure is 230 px wide per panel plus 90 px (at least 520 px) and
/// 400 px high.
pub fn main_effects(
    title: &str,
    factors: &[(String, Vec<String>, Vec<f64>)],
    y_label: &str,
) -> Result<String, PlotError> {
    if factors.is_empty() {
        return Err(PlotError::NoData {
            figure: "main_effects",
            reason: "no factors given".into(),
        });
    }
    for (name, labels, means) in factors {
        if means.is_empty() {
            return Err(PlotError::EmptySeries { name: name.clone() });
        }
        if labels.len() != means.len() {
            return Err(PlotError::LengthMismatch {
                name: name.clone(),
                what: "level labels",
                left: labels.len(),
                other: "level means",
                right: means.len(),
            });
        }
        check_values(name, "level means", means)?;
    }
    let all = || factors.iter().flat_map(|f| f.2.iter().copied());
    let grand = all().sum::<f64>() / all().count() as f64;
    let yr = axis_range(&factors[0].0, all(), 0.12)?;
    let k = factors.len();
    let height = 400;
    let width = u32::try_from(230 * k + 90)
        .unwrap_or(MAX_SIDE)
        .clamp(520, MAX_SIDE);
    // The first panel also carries the y tick and axis labels.
    let first_extra = 50;
    let panel_w = (width - first_extra) / k as u32;
    let at_levels = |means: &[f64]| -> Vec<(f64, f64)> {
        means
            .iter()
            .enumerate()
            .map(|(i, &m)| (i as f64 + 1.0, m))
            .collect()
    };
    let first = &factors[0].2;
    let first_xr = (0.5, first.len() as f64 + 0.5);
    let lines = [
        at_levels(first),
        vec![(first_xr.0, grand), (first_xr.1, grand)],
    ];
    let caption = if title.is_empty() { 0 } else { TITLE_SIZE + 8 };
    let px = (
        f64::from(panel_w.saturating_sub(22 + 20).max(1)),
        f64::from((height - caption - LABEL_SIZE - 8 - 44 - 20).max(1)),
    );
    let grand_label = "grand mean";
    let plan = plan_legend(&lines, first_xr, yr, &[grand_label], px, false);
    let yr = plan.raise(yr);
    let fy = ticks(yr, Y_TICKS);
    let no_label = |_: &f64| String::new();
    render(width, height, |root| {
        let body = if title.is_empty() {
            root.clone()
        } else {
            root.titled(title, (FONT, TITLE_SIZE)).map_err(drawing)?
        };
        let breaks: Vec<i32> = (1..k)
            .map(|j| i32::try_from(panel_w * j as u32 + first_extra).unwrap_or(i32::MAX))
            .collect();
        let panels = body.split_by_breakpoints(&breaks, [] as [i32; 0]);
        for (j, ((name, labels, means), panel)) in factors.iter().zip(&panels).enumerate() {
            let n = means.len();
            let xr = (0.5, n as f64 + 0.5);
            let mut ctx = ChartBuilder::on(panel)
                .margin(10)
                .caption(name, (FONT, LABEL_SIZE))
                .x_label_area_size(44)
                .y_label_area_size(if j == 0 { 22 + first_extra } else { 22 })
                .build_cartesian_2d(CategoryAxis::new(n), yr.0..yr.1)
                .map_err(drawing)?;
            let fx = |v: &f64| category_label(*v, labels);
            let (fy, y_desc): (&dyn Fn(&f64) -> String, &str) = if j == 0 {
                (&fy, y_label)
            } else {
                (&no_label, "")
            };
            styled_mesh!(ctx)
                .x_label_formatter(&fx)
                .disable_x_mesh()
                .y_labels(Y_TICKS)
                .y_label_formatter(fy)
                .x_desc("level")
                .y_desc(y_desc)
                .draw()
                .map_err(drawing)?;
            let grand_line = ctx
                .draw_series(DashedLineSeries::new(
                    [(xr.0, grand), (xr.1, grand)],
                    6,
                    4,
                    REFERENCE.stroke_width(1),
                ))
                .map_err(drawing)?;
            if j == 0 {
                grand_line.label(grand_label).legend(|(x, y)| {
                    let style = REFERENCE.stroke_width(2);
                    EmptyElement::at((x, y))
                        + PathElement::new(vec![(0, 0), (8, 0)], style)
                        + PathElement::new(vec![(13, 0), (21, 0)], style)
                });
            }
            let color = palette(0);
            let pts = at_levels(means);
            ctx.draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))
                .map_err(drawing)?;
            ctx.draw_series(pts.iter().map(|&p| Circle::new(p, 4, color.filled())))
                .map_err(drawing)?;
            if j == 0 {
                draw_legend!(ctx, plan.pos())?;
            }
        }
        Ok(())
    })
}

/// Long signals against time (Fig. 8), one line per series, with a legend.
///
/// A series longer than [`MAX_DRAWN_POINTS`] is drawn through
/// [`decimate_min_max`], which keeps the extremes of every bucket, so the
/// envelope and the peaks look as in the full signal.
pub fn time_history(chart: &Chart, series: &[Series]) -> Result<String, PlotError> {
    chart.check()?;
    check_all("time_history", series)?;
    let name = &series[0].name;
    let xr = axis_range(name, series.iter().flat_map(|s| s.x.iter().copied()), 0.0)?;
    let yr = axis_range(name, series.iter().flat_map(|s| s.y.iter().copied()), 0.06)?;
    let lines: Vec<Vec<(f64, f64)>> = series
        .iter()
        .map(|s| {
            let (x, y) = decimate_min_max(&s.x, &s.y, MAX_DRAWN_POINTS);
            pairs(&x, &y)
        })
        .collect();
    let labels: Vec<&str> = series.iter().map(|s| s.name.as_str()).collect();
    let frame = LinearFrame::new(chart, &lines, &labels, xr, yr);
    let (plan, yr, fx, fy) = (frame.plan, frame.yr, frame.x_ticks(), frame.y_ticks());
    render(chart.width, chart.height, |root| {
        let mut ctx = builder(root, &chart.title, 72, 0)
            .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
            .map_err(drawing)?;
        linear_mesh!(ctx, chart, &fx, &fy)?;
        for (i, (s, line)) in series.iter().zip(&lines).enumerate() {
            let color = palette(i);
            // Later series are drawn over earlier ones; a little transparency
            // keeps the earlier envelope visible.
            ctx.draw_series(LineSeries::new(
                line.iter().copied(),
                color.mix(0.8).stroke_width(1),
            ))
            .map_err(drawing)?
            .label(s.name.as_str())
            .legend(line_legend(color));
        }
        draw_legend!(ctx, plan.pos())
    })
}

/// Thins a signal to at most `max_points` points for drawing, keeping the
/// smallest and the largest sample of each of `max_points / 2` equal index
/// buckets, in their original order.
///
/// The global minimum and maximum always survive (each lies in some bucket and
/// is that bucket's extreme). A signal of at most `max_points` points is
/// returned unchanged. Pairs are formed up to the shorter of `x` and `y`;
/// `max_points` below 2 is taken as 2.
pub fn decimate_min_max(x: &[f64], y: &[f64], max_points: usize) -> (Vec<f64>, Vec<f64>) {
    let n = x.len().min(y.len());
    let max_points = max_points.max(2);
    if n <= max_points {
        return (x[..n].to_vec(), y[..n].to_vec());
    }
    let buckets = max_points / 2;
    let mut xs = Vec::with_capacity(2 * buckets);
    let mut ys = Vec::with_capacity(2 * buckets);
    for b in 0..buckets {
        // Integer bucket edges tile 0..n exactly.
        let (start, end) = (b * n / buckets, (b + 1) * n / buckets);
        let chunk = &y[start..end];
        let (mut imin, mut imax) = (0, 0);
        for (i, &v) in chunk.iter().enumerate() {
            if v < chunk[imin] {
                imin = i;
            }
            if v > chunk[imax] {
                imax = i;
            }
        }
        let (first, second) = (imin.min(imax), imin.max(imax));
        xs.push(x[start + first]);
        ys.push(y[start + first]);
        if second != first {
            xs.push(x[start + second]);
            ys.push(y[start + second]);
        }
    }
    (xs, ys)
}

/// Amplitude spectra on a logarithmic frequency axis (left axis, linear), with
/// a weighting curve such as Sperling's B(f) on a secondary right axis labelled
/// with the weighting's name.
///
/// A logarithmic axis cannot show f ≤ 0, so such points (the DC bin of an FFT)
/// are left out; a series with no positive abscissa is an error. The left axis
/// starts at zero for non-negative amplitudes, as does the right one for a
/// non-negative weighting.
pub fn spectrum_with_weighting(
    chart: &Chart,
    series: &[Series],
    weighting: &Series,
) -> Result<String, PlotError> {
    chart.check()?;
    check_all("spectrum_with_weighting", series)?;
    check_series(weighting)?;
    let positive = |s: &Series| -> Result<Vec<(f64, f64)>, PlotError> {
        let pts: Vec<(f64, f64)> = pairs(&s.x, &s.y)
            .into_iter()
            .filter(|&(f, _)| f > 0.0)
            .collect();
        if pts.is_empty() {
            Err(PlotError::InvalidData {
                name: s.name.clone(),
                reason: "no positive abscissa to place on a logarithmic axis".into(),
            })
        } else {
            Ok(pts)
        }
    };
    let spectra = series.iter().map(positive).collect::<Result<Vec<_>, _>>()?;
    let weight = positive(weighting)?;
    let fr = extent(spectra.iter().flatten().chain(&weight).map(|p| p.0)).unwrap_or((1.0, 10.0));
    // A single frequency is opened to an octave each way; log axes need lo < hi.
    let fr = if fr.1 > fr.0 {
        fr
    } else {
        (fr.0 / 2.0, fr.1 * 2.0)
    };
    let name = &series[0].name;
    let yr = extent(spectra.iter().flatten().map(|p| p.1))
        .map(|e| zero_based(name, e))
        .transpose()?
        .unwrap_or((0.0, 1.0));
    let wr = extent(weight.iter().map(|p| p.1))
        .map(|e| zero_based(&weighting.name, e))
        .transpose()?
        .unwrap_or((0.0, 1.0));
    // Legend placement works in (ln f, left-axis units).
    let lf = (fr.0.ln(), fr.1.ln());
    let to_left = |w: f64| yr.0 + (w - wr.0) / (wr.1 - wr.0) * (yr.1 - yr.0);
    let mut lines: Vec<Vec<(f64, f64)>> = spectra
        .iter()
        .map(|pts| pts.iter().map(|&(f, a)| (f.ln(), a)).collect())
        .collect();
    lines.push(weight.iter().map(|&(f, w)| (f.ln(), to_left(w))).collect());
    let weight_label = format!("{} (right axis)", weighting.name);
    let mut labels: Vec<&str> = series.iter().map(|s| s.name.as_str()).collect();
    labels.push(&weight_label);
    let px = plot_pixels(chart.width, chart.height, &chart.title, 72, 72);
    let plan = plan_legend(&lines, lf, yr, &labels, px, false);
    let (yr, wr) = (plan.raise(yr), plan.raise(wr));
    let (fy, fw) = (ticks(yr, Y_TICKS), ticks(wr, Y_TICKS));
    render(chart.width, chart.height, |root| {
        let mut ctx = builder(root, &chart.title, 72, 72)
            .build_cartesian_2d((fr.0..fr.1).log_scale(), yr.0..yr.1)
            .map_err(drawing)?
            .set_secondary_coord((fr.0..fr.1).log_scale(), wr.0..wr.1);
        styled_mesh!(ctx)
            .x_desc(chart.x_label.as_str())
            .y_desc(chart.y_label.as_str())
            .x_labels(X_TICKS)
            .y_labels(Y_TICKS)
            .x_label_formatter(&|v| log_tick(*v))
            .y_label_formatter(&fy)
            .draw()
            .map_err(drawing)?;
        ctx.configure_secondary_axes()
            .y_desc(weighting.name.as_str())
            .y_labels(Y_TICKS)
            .y_label_formatter(&fw)
            .label_style((FONT, TICK_SIZE))
            .axis_desc_style((FONT, LABEL_SIZE))
            .draw()
            .map_err(drawing)?;
        for (i, (s, pts)) in series.iter().zip(&spectra).enumerate() {
            let color = palette(i);
            ctx.draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(2)))
                .map_err(drawing)?
                .label(s.name.as_str())
                .legend(line_legend(color));
        }
        ctx.draw_secondary_series(LineSeries::new(
            weight.iter().copied(),
            REFERENCE.stroke_width(2),
        ))
        .map_err(drawing)?
        .label(weight_label.as_str())
        .legend(line_legend(REFERENCE));
        draw_legend!(ctx, plan.pos())
    })
}

/// Tick text on a logarithmic axis: plain decimals without trailing zeros.
fn log_tick(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        return "0".into();
    }
    if !(1e-3..1e5).contains(&a) {
        return format!("{v:e}");
    }
    let decimals = (-(a.log10().floor()) as i32).max(0) as usize + 1;
    let s = format!("{v:.decimals$}");
    s.trim_end_matches('0').trim_end_matches('.').to_owned()
}

/// Bars of y per category, one bar per series side by side in each category
/// (Fig. 7: W per running condition, initial against optimized), with a legend.
///
/// Each series' `y` holds one value per category, in category order; its `x`
/// is ignored. Bars start at zero, so their heights compare in proportion.
pub fn grouped_bars(
    chart: &Chart,
    categories: &[String],
    series: &[Series],
) -> Result<String, PlotError> {
    chart.check()?;
    if categories.is_empty() {
        return Err(PlotError::NoData {
            figure: "grouped_bars",
            reason: "no categories given".into(),
        });
    }
    if series.is_empty() {
        return Err(PlotError::NoData {
            figure: "grouped_bars",
            reason: "no series given".into(),
        });
    }
    for s in series {
        if s.y.is_empty() {
            return Err(PlotError::EmptySeries {
                name: s.name.clone(),
            });
        }
        if s.y.len() != categories.len() {
            return Err(PlotError::LengthMismatch {
                name: s.name.clone(),
                what: "y",
                left: s.y.len(),
                other: "categories",
                right: categories.len(),
            });
        }
        check_values(&s.name, "y", &s.y)?;
    }
    let (n, m) = (categories.len(), series.len());
    let yr = extent(series.iter().flat_map(|s| s.y.iter().copied()))
        .map(|e| zero_based(&series[0].name, e))
        .transpose()?
        .unwrap_or((0.0, 1.0));
    let xr = (0.5, n as f64 + 0.5);
    let group = 0.8;
    let bar = group / m as f64;
    let bar_x = |i: usize, j: usize| {
        let left = i as f64 + 1.0 - group / 2.0 + j as f64 * bar;
        // A small gap between neighbouring bars of one category.
        (left, left + 0.92 * bar)
    };
    let outlines: Vec<Vec<(f64, f64)>> = series
        .iter()
        .enumerate()
        .flat_map(|(j, s)| {
            s.y.iter().enumerate().map(move |(i, &v)| {
                let (a, b) = bar_x(i, j);
                vec![(a, 0.0), (a, v), (b, v), (b, 0.0)]
            })
        })
        .collect();
    let labels: Vec<&str> = series.iter().map(|s| s.name.as_str()).collect();
    let px = plot_pixels(chart.width, chart.height, &chart.title, 72, 0);
    let plan = plan_legend(&outlines, xr, yr, &labels, px, false);
    let yr = plan.raise(yr);
    let fy = ticks(yr, Y_TICKS);
    render(chart.width, chart.height, |root| {
        let mut ctx = builder(root, &chart.title, 72, 0)
            .build_cartesian_2d(CategoryAxis::new(n), yr.0..yr.1)
            .map_err(drawing)?;
        let fx = |v: &f64| category_label(*v, categories);
        styled_mesh!(ctx)
            .x_desc(chart.x_label.as_str())
            .y_desc(chart.y_label.as_str())
            .x_label_formatter(&fx)
            .disable_x_mesh()
            .y_labels(Y_TICKS)
            .y_label_formatter(&fy)
            .draw()
            .map_err(drawing)?;
        for (j, s) in series.iter().enumerate() {
            let color = palette(j);
            let bars = s.y.iter().enumerate().map(|(i, &v)| {
                let (a, b) = bar_x(i, j);
                Rectangle::new([(a, 0.0), (b, v)], color.filled())
            });
            ctx.draw_series(bars)
                .map_err(drawing)?
                .label(s.name.as_str())
                .legend(bar_legend(color));
        }
        draw_legend!(ctx, plan.pos())
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    /// One SVG element: tag name and attributes (values unescaped for `&` only
    /// where needed by the checks).
    #[derive(Debug)]
    struct El {
        tag: String,
        attrs: HashMap<String, String>,
        text: String,
    }

    /// Parses the SVG as XML, enough to prove it well formed: every opened
    /// element is closed in order, attribute values are quoted, text holds no
    /// raw `<` or stray `&`. Returns the elements in document order.
    fn parse(svg: &str) -> Vec<El> {
        assert!(svg.starts_with("<svg"), "does not start with <svg");
        assert!(
            svg.trim_end().ends_with("</svg>"),
            "does not end with </svg>"
        );
        let mut out: Vec<El> = Vec::new();
        let mut stack: Vec<(String, usize)> = Vec::new();
        let mut rest = svg;
        while let Some(lt) = rest.find('<') {
            let text = &rest[..lt];
            check_text(text);
            if let Some(&(_, idx)) = stack.last() {
                out[idx].text.push_str(text.trim());
            }
            let gt = rest[lt..].find('>').expect("unterminated tag") + lt;
            let inner = &rest[lt + 1..gt];
            rest = &rest[gt + 1..];
            if let Some(name) = inner.strip_prefix('/') {
                let (open, _) = stack.pop().expect("closing tag without opening");
                assert_eq!(open, name.trim(), "mismatched closing tag");
                continue;
            }
            let self_closing = inner.ends_with('/');
            let inner = inner.trim_end_matches('/');
            let (tag, mut a) = inner.split_once(' ').unwrap_or((inner, ""));
            let mut attrs = HashMap::new();
            loop {
                a = a.trim_start();
                if a.is_empty() {
                    break;
                }
                let eq = a.find("=\"").expect("attribute without quoted value");
                let key = a[..eq].to_owned();
                let end = a[eq + 2..].find('"').expect("unterminated value") + eq + 2;
                let value = &a[eq + 2..end];
                check_text(value);
                assert!(
                    attrs.insert(key, value.to_owned()).is_none(),
                    "duplicate attribute"
                );
                a = &a[end + 1..];
            }
            out.push(El {
                tag: tag.to_owned(),
                attrs,
                text: String::new(),
            });
            if !self_closing {
                stack.push((tag.to_owned(), out.len() - 1));
            }
        }
        assert!(rest.trim().is_empty(), "text after the root element");
        assert!(stack.is_empty(), "unclosed elements: {stack:?}");
        assert_eq!(out[0].tag, "svg");
        out
    }

    fn check_text(t: &str) {
        assert!(!t.contains('<'), "raw < in text");
        for (i, _) in t.match_indices('&') {
            let ent = &t[i..];
            assert!(
                ["&lt;", "&gt;", "&amp;", "&quot;", "&apos;"]
                    .iter()
                    .any(|e| ent.starts_with(e)),
                "stray & in {t:?}"
            );
        }
    }

    fn hex(c: RGBColor) -> String {
        format!("#{:02X}{:02X}{:02X}", c.0, c.1, c.2)
    }

    fn with<'a>(els: &'a [El], tag: &str, attr: &str, value: &str) -> Vec<&'a El> {
        els.iter()
            .filter(|e| e.tag == tag && e.attrs.get(attr).map(String::as_str) == Some(value))
            .collect()
    }

    fn texts(els: &[El]) -> Vec<&str> {
        els.iter()
            .filter(|e| e.tag == "text")
            .map(|e| e.text.as_str())
            .collect()
    }

    fn points(e: &El) -> Vec<(i32, i32)> {
        e.attrs["points"]
            .split_whitespace()
            .map(|p| {
                let (x, y) = p.split_once(',').expect("point");
                (x.parse().expect("x"), y.parse().expect("y"))
            })
            .collect()
    }

    fn num(e: &El, attr: &str) -> f64 {
        e.attrs[attr].parse().expect("numeric attribute")
    }

    fn chart() -> Chart {
        Chart::new("Ride <quality> & speed", "speed (km/h)", "Sperling W (-)")
    }

    fn sweep(name: &str, y: &[f64]) -> Series {
        Series::new(
            name,
            (0..y.len()).map(|i| 200.0 + 20.0 * i as f64).collect(),
            y.to_vec(),
        )
    }

    #[test]
    fn line_chart_draws_one_line_and_one_marker_per_point() {
        let a = sweep("initial", &[2.0, 2.1, 2.3]);
        let b = sweep("optimized", &[1.9, 1.95, 2.0, 2.1, 2.05]);
        let svg = line_chart(&chart(), &[a, b], true).expect("chart");
        let els = parse(&svg);
        let t = texts(&els);
        // The title's markup characters are escaped, not dropped.
        assert!(svg.contains("Ride &lt;quality&gt; &amp; speed"));
        for want in ["initial", "optimized", "speed (km/h)", "Sperling W (-)"] {
            assert!(t.contains(&want), "missing text {want}");
        }
        for (i, n) in [(0, 3), (1, 5)] {
            let c = hex(palette(i));
            assert_eq!(
                with(&els, "circle", "fill", &c).len(),
                n,
                "markers of series {i}"
            );
            let lines = with(&els, "polyline", "stroke", &c);
            // The data line and the legend glyph.
            assert_eq!(lines.len(), 2);
            assert_eq!(points(lines[0]).len(), n);
        }
        // Higher W is drawn higher (smaller pixel y), later x further right.
        let p = points(with(&els, "polyline", "stroke", &hex(palette(0)))[0]);
        assert!(p.windows(2).all(|w| w[1].0 > w[0].0 && w[1].1 < w[0].1));
        // Equal steps in y map to equal pixel steps (linear axis): 0.1 and 0.2.
        let (d1, d2) = ((p[0].1 - p[1].1) as f64, (p[1].1 - p[2].1) as f64);
        assert!((d2 / d1 - 2.0).abs() < 0.05, "{d1} {d2}");

        let plain = line_chart(&chart(), &[sweep("only", &[1.0, 2.0])], false).expect("chart");
        assert_eq!(plain.matches("<circle").count(), 0);
    }

    #[test]
    fn single_point_series_gets_a_marker() {
        let svg = line_chart(&chart(), &[sweep("one", &[2.0])], false).expect("chart");
        let els = parse(&svg);
        assert_eq!(with(&els, "circle", "fill", &hex(palette(0))).len(), 1);
    }

    #[test]
    fn constant_series_gets_a_padded_range() {
        let svg = line_chart(&chart(), &[sweep("flat", &[2.5; 4])], false).expect("chart");
        let els = parse(&svg);
        let p = points(with(&els, "polyline", "stroke", &hex(palette(0)))[0]);
        assert!(p.iter().all(|q| q.1 == p[0].1));
        // Several distinct y ticks around 2.5, not one.
        let ticks: Vec<f64> = texts(&els).iter().filter_map(|t| t.parse().ok()).collect();
        assert!(ticks.iter().any(|&v| v < 2.5) && ticks.iter().any(|&v| v > 2.5));
    }

    #[test]
    fn degenerate_input_is_rejected_with_the_series_name() {
        let c = chart();
        let empty = Series::new("empty one", vec![], vec![]);
        assert_eq!(
            line_chart(&c, &[empty], true),
            Err(PlotError::EmptySeries {
                name: "empty one".into()
            })
        );
        assert!(matches!(
            line_chart(&c, &[], true),
            Err(PlotError::NoData {
                figure: "line_chart",
                ..
            })
        ));
        let short = Series::new("short", vec![1.0, 2.0, 3.0], vec![1.0, 2.0]);
        assert_eq!(
            time_history(&c, &[short]),
            Err(PlotError::LengthMismatch {
                name: "short".into(),
                what: "x",
                left: 3,
                other: "y",
                right: 2
            })
        );
        let nan = Series::new("nan", vec![1.0, 2.0, 3.0], vec![1.0, f64::NAN, 2.0]);
        assert!(matches!(
            line_chart(&c, &[nan], false),
            Err(PlotError::NonFinite { ref name, axis: "y", index: 1, .. }) if name == "nan"
        ));
        let inf = Series::new("inf", vec![1.0, f64::INFINITY], vec![1.0, 2.0]);
        assert!(matches!(
            spectrum_with_weighting(&c, &[inf], &sweep("B", &[1.0, 2.0])),
            Err(PlotError::NonFinite {
                axis: "x",
                index: 1,
                ..
            })
        ));
        let huge = sweep("huge", &[-f64::MAX, f64::MAX]);
        assert!(matches!(
            line_chart(&c, &[huge], false),
            Err(PlotError::InvalidData { .. })
        ));
        let tiny = Chart {
            width: 0,
            ..chart()
        };
        assert!(matches!(
            line_chart(&tiny, &[sweep("a", &[1.0])], false),
            Err(PlotError::InvalidChart { field: "width", .. })
        ));
    }

    #[test]
    fn dual_axis_runs_marks_every_run_on_both_axes() {
        // A permutation of 16 distinct means, so the best run is unique.
        let mean: Vec<f64> = (0..16)
            .map(|i| 2.0 + 0.02 * ((i * 5 % 16) as f64))
            .collect();
        let sn: Vec<f64> = mean.iter().map(|m: &f64| -20.0 * m.log10()).collect();
        let svg = dual_axis_runs(&Chart::new("Fig 6", "inner run", "mean W (-)"), &mean, &sn)
            .expect("chart");
        let els = parse(&svg);
        let t = texts(&els);
        for i in 1..=16 {
            assert!(t.contains(&format!("T{i}").as_str()), "tick T{i}");
        }
        assert!(t.contains(&SN_AXIS_LABEL) && t.contains(&"mean W (-)"));
        let circles = with(&els, "circle", "fill", &hex(palette(0)));
        let triangles = with(&els, "polygon", "fill", &hex(palette(1)));
        assert_eq!((circles.len(), triangles.len()), (16, 16));
        // S/N = -20 log10(mean) falls as the mean rises: the run with the
        // highest S/N has the lowest mean, and its triangle is the topmost.
        let best = (0..16)
            .max_by(|&a, &b| sn[a].total_cmp(&sn[b]))
            .expect("runs");
        let top = triangles
            .iter()
            .map(|e| points(e))
            .min_by_key(|p| p.iter().map(|q| q.1).sum::<i32>())
            .expect("triangles");
        let top_x = top.iter().map(|q| q.0).sum::<i32>() as f64 / 3.0;
        assert!((top_x - num(circles[best], "cx")).abs() <= 1.0);
        let lowest = circles
            .iter()
            .max_by(|a, b| num(a, "cy").total_cmp(&num(b, "cy")))
            .expect("circles");
        assert_eq!(num(lowest, "cx"), num(circles[best], "cx"));

        assert!(matches!(
            dual_axis_runs(&chart(), &mean, &sn[..15]),
            Err(PlotError::LengthMismatch {
                left: 16,
                right: 15,
                ..
            })
        ));
        assert!(matches!(
            dual_axis_runs(&chart(), &[], &[]),
            Err(PlotError::EmptySeries { .. })
        ));
    }

    #[test]
    fn scatter_has_equal_ranges_and_a_diagonal_through_the_corners() {
        let actual: Vec<f64> = (0..30).map(|i| 1.5 + 0.03 * i as f64).collect();
        let predicted: Vec<f64> = actual
            .iter()
            .enumerate()
            .map(|(i, a)| a + 0.02 * ((i % 5) as f64 - 2.0))
            .collect();
        let groups: Vec<String> = (0..30)
            .map(|i| if i % 3 == 0 { "hold-out" } else { "training" }.to_string())
            .collect();
        let svg = scatter_predicted_actual(
            &Chart::new("RBF check", "simulated W (-)", "predicted W (-)"),
            &predicted,
            &actual,
            Some(&groups),
        )
        .expect("chart");
        let els = parse(&svg);
        let t = texts(&els);
        for want in ["hold-out", "training", "y = x", "RBF check"] {
            assert!(t.contains(&want), "missing {want}");
        }
        // First-appearance order: "hold-out" (i = 0) gets the first colour.
        // Points plus one legend marker per group.
        assert_eq!(with(&els, "circle", "fill", &hex(palette(0))).len(), 10 + 1);
        assert_eq!(with(&els, "circle", "fill", &hex(palette(1))).len(), 20 + 1);
        let diag = points(with(&els, "polyline", "stroke", &hex(REFERENCE))[0]);
        let ((x0, y0), (x1, y1)) = (diag[0], diag[1]);
        // Equal data ranges on both axes: the line from (lo, lo) to (hi, hi)
        // runs corner to corner, i.e. it ends where the axis lines end.
        let axes: Vec<Vec<(i32, i32)>> = with(&els, "polyline", "stroke", "#000000")
            .iter()
            .map(|e| points(e))
            .filter(|p| p.len() == 2 && (p[0].0 == p[1].0 || p[0].1 == p[1].1))
            .filter(|p| (p[0].0 - p[1].0).abs() > 100 || (p[0].1 - p[1].1).abs() > 100)
            .collect();
        assert_eq!(axes.len(), 2, "one x and one y axis line");
        let xs: Vec<i32> = axes.iter().flatten().map(|q| q.0).collect();
        let ys: Vec<i32> = axes.iter().flatten().map(|q| q.1).collect();
        let (left, right) = (*xs.iter().min().expect("x"), *xs.iter().max().expect("x"));
        let (top, bottom) = (*ys.iter().min().expect("y"), *ys.iter().max().expect("y"));
        assert!(
            (x0 - left).abs() <= 2 && (x1 - right).abs() <= 2,
            "{diag:?} {left} {right}"
        );
        assert!(
            (y0 - bottom).abs() <= 2 && (y1 - top).abs() <= 2,
            "{diag:?} {top} {bottom}"
        );
        // And the plot area is close to square, so the diagonal is at 45°.
        let ratio = f64::from(x1 - x0) / f64::from(y0 - y1);
        assert!((ratio - 1.0).abs() < 0.1, "aspect {ratio}");

        let ungrouped =
            scatter_predicted_actual(&chart(), &predicted, &actual, None).expect("chart");
        assert!(texts(&parse(&ungrouped)).contains(&UNGROUPED));
        assert!(matches!(
            scatter_predicted_actual(&chart(), &predicted, &actual, Some(&groups[..29])),
            Err(PlotError::LengthMismatch {
                what: "groups",
                left: 29,
                right: 30,
                ..
            })
        ));
        assert!(matches!(
            scatter_predicted_actual(&chart(), &predicted[..29], &actual, None),
            Err(PlotError::LengthMismatch {
                left: 29,
                right: 30,
                ..
            })
        ));
    }

    #[test]
    fn trade_off_draws_every_design_and_a_vertical_line_per_marker() {
        let runs = Series::new(
            "inner runs",
            vec![31.0, 36.0, 44.0, 52.0],
            vec![-8.4, -8.1, -7.7, -7.3],
        );
        let chosen = Series::new("best-run", vec![36.0], vec![-8.1]);
        let markers = [
            Marker {
                name: "limit 40 mm".into(),
                x: 40.0,
            },
            Marker {
                name: "surrogate bound 38 mm".into(),
                x: 38.0,
            },
        ];
        let svg = trade_off(
            &Chart::new("S/N against the travel", "worst travel (mm)", "S/N (dB)"),
            &[runs.clone(), chosen],
            &markers,
        )
        .expect("chart");
        let els = parse(&svg);
        let t = texts(&els);
        for want in [
            "inner runs",
            "best-run",
            "limit 40 mm",
            "surrogate bound 38 mm",
        ] {
            assert!(t.contains(&want), "missing {want}");
        }
        // Every point plus one legend mark per series.
        assert_eq!(with(&els, "circle", "fill", &hex(palette(0))).len(), 4 + 1);
        assert_eq!(with(&els, "circle", "fill", &hex(palette(1))).len(), 1 + 1);
        // Each marker is a column of short vertical dashes at one x (the
        // axis lines are long), the limit right of the bound.
        let dashes = |color: &str| -> Vec<i32> {
            with(&els, "polyline", "stroke", color)
                .iter()
                .map(|e| points(e))
                .filter(|p| {
                    p.len() == 2 && p[0].0 == p[1].0 && (1..=10).contains(&(p[0].1 - p[1].1).abs())
                })
                .map(|p| p[0].0)
                .collect()
        };
        // Black tick marks are short vertical lines too, one per tick: the
        // marker is the x that holds a whole column of dashes.
        let column = |xs: Vec<i32>| -> (i32, usize) {
            let mut counts: HashMap<i32, usize> = HashMap::new();
            for x in xs {
                *counts.entry(x).or_default() += 1;
            }
            counts
                .into_iter()
                .max_by_key(|&(x, n)| (n, x))
                .expect("some dashes")
        };
        let (limit_x, limit_dashes) = column(dashes("#000000"));
        let (bound_x, bound_dashes) = column(dashes(&hex(REFERENCE)));
        assert!(
            limit_dashes > 10 && bound_dashes > 10,
            "{limit_dashes} {bound_dashes}"
        );
        assert!(limit_x > bound_x, "{limit_x} {bound_x}");
        assert!(matches!(
            trade_off(
                &chart(),
                &[runs],
                &[Marker {
                    name: "x".into(),
                    x: f64::NAN
                }]
            ),
            Err(PlotError::NonFinite { .. })
        ));
    }

    fn factor(name: &str, means: &[f64]) -> (String, Vec<String>, Vec<f64>) {
        let labels = (1..=means.len()).map(|i| format!("{name}{i}")).collect();
        (name.to_owned(), labels, means.to_vec())
    }

    #[test]
    fn main_effects_share_the_y_range_and_the_grand_mean() {
        // A's third level and B's second level have the same mean.
        let factors = [
            factor("A", &[1.0, 2.0, 3.0, 2.0]),
            factor("B", &[2.5, 3.0, 1.5, 1.0]),
            factor("C", &[2.0, 2.0, 2.0, 2.0]),
        ];
        let svg = main_effects("Main effects", &factors, "S/N ratio (dB)").expect("chart");
        let els = parse(&svg);
        let t = texts(&els);
        for want in [
            "A",
            "B",
            "C",
            "A1",
            "B4",
            "C3",
            "Main effects",
            "grand mean",
        ] {
            assert!(t.contains(&want), "missing {want}");
        }
        let circles = with(&els, "circle", "fill", &hex(palette(0)));
        assert_eq!(circles.len(), 12);
        assert_eq!(with(&els, "polyline", "stroke", &hex(palette(0))).len(), 3);
        let cy: Vec<f64> = circles.iter().map(|c| num(c, "cy")).collect();
        // Same value, same height, though in different panels.
        assert_eq!(cy[2], cy[5]);
        // The largest mean (3.0, twice) is highest, the smallest (1.0) lowest.
        let top = cy.iter().copied().fold(f64::INFINITY, f64::min);
        let bottom = cy.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        assert_eq!((cy[2], cy[0]), (top, bottom));
        // Grand mean = 2.0 for all three factors: every dashed segment is at the
        // height of factor C's (constant 2.0) circles.
        // (The legend glyph is drawn 2 px wide, the dashes 1 px.)
        let dashes: Vec<&El> = with(&els, "polyline", "stroke", &hex(REFERENCE))
            .into_iter()
            .filter(|e| e.attrs["stroke-width"] == "1")
            .collect();
        assert!(dashes.len() >= 6, "dashed lines in three panels");
        let mean_y = cy[8];
        for q in dashes.iter().flat_map(|d| points(d)) {
            assert!((f64::from(q.1) - mean_y).abs() <= 1.0, "dash at {q:?}");
        }

        assert!(matches!(
            main_effects("", &[], "y"),
            Err(PlotError::NoData { .. })
        ));
        let mut bad = factor("D", &[1.0, 2.0]);
        bad.1.pop();
        assert!(matches!(
            main_effects("", &[bad], "y"),
            Err(PlotError::LengthMismatch { ref name, left: 1, right: 2, .. }) if name == "D"
        ));
        assert!(matches!(
            main_effects("", &[factor("E", &[1.0, f64::NAN])], "y"),
            Err(PlotError::NonFinite { index: 1, .. })
        ));
    }

    /// A 20 000-sample signal with one spike up and one down.
    fn spiky() -> (Vec<f64>, Vec<f64>, usize, usize) {
        let n = 20_000;
        let (up, down) = (12_345, 777);
        let t: Vec<f64> = (0..n).map(|i| i as f64 * 0.005).collect();
        let mut y: Vec<f64> = t.iter().map(|&t| 0.3 * (2.0 * 3.0 * t).sin()).collect();
        y[up] = 1.7;
        y[down] = -1.1;
        (t, y, up, down)
    }

    #[test]
    fn decimation_keeps_the_extremes_and_the_order() {
        let (t, y, up, down) = spiky();
        let (dt, dy) = decimate_min_max(&t, &y, 4000);
        assert!(dt.len() <= 4000 && dt.len() > 3000, "{}", dt.len());
        assert_eq!(dt.len(), dy.len());
        assert!(dt.windows(2).all(|w| w[1] > w[0]));
        let max = dy.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let min = dy.iter().copied().fold(f64::INFINITY, f64::min);
        assert_eq!((max, min), (1.7, -1.1));
        let at = |v: f64| dt[dy.iter().position(|&w| w == v).expect("kept")];
        assert_eq!((at(1.7), at(-1.1)), (t[up], t[down]));
        // Every kept point is a sample of the signal.
        assert!(
            dt.iter()
                .zip(&dy)
                .all(|(&a, &b)| y[(a / 0.005).round() as usize] == b)
        );
        // Short signals pass through unchanged.
        let (st, sy) = decimate_min_max(&t[..100], &y[..100], 4000);
        assert_eq!((st.as_slice(), sy.as_slice()), (&t[..100], &y[..100]));
    }

    #[test]
    fn time_history_draws_decimated_signals_with_their_peaks() {
        let (t, y, up, _) = spiky();
        let calm: Vec<f64> = y.iter().map(|v| 0.5 * v).collect();
        let svg = time_history(
            &Chart::new("Fig 8", "time (s)", "acceleration (m/s²)"),
            &[
                Series::new("initial", t.clone(), y),
                Series::new("optimized", t.clone(), calm),
            ],
        )
        .expect("chart");
        let els = parse(&svg);
        assert!(texts(&els).contains(&"acceleration (m/s²)"));
        let line = points(with(&els, "polyline", "stroke", &hex(palette(0)))[0]);
        assert!(line.len() <= MAX_DRAWN_POINTS && line.len() > MAX_DRAWN_POINTS / 2);
        // The topmost drawn point is the spike, at its time.
        let (left, right) = (line[0].0, line[line.len() - 1].0);
        let topmost = line.iter().min_by_key(|q| q.1).expect("points");
        let frac = f64::from(topmost.0 - left) / f64::from(right - left);
        assert!((frac - t[up] / t[t.len() - 1]).abs() < 0.005, "{frac}");
        // The second signal's peak is half as far from zero as the first's.
        let second = points(with(&els, "polyline", "stroke", &hex(palette(1)))[0]);
        let zero = {
            // Pixel y of 0 from the two peaks: p = z - k v for v = 1.7 and 0.85.
            let (p1, p2) = (
                f64::from(topmost.1),
                f64::from(second.iter().map(|q| q.1).min().expect("pts")),
            );
            2.0 * p2 - p1
        };
        let ticks = with(&els, "text", "text-anchor", "end");
        let zero_tick = ticks.iter().find(|e| e.text == "0.0").expect("0.0 tick");
        assert!((num(zero_tick, "y") - zero).abs() <= 2.0, "{zero}");
    }

    #[test]
    fn spectrum_uses_a_log_axis_and_drops_dc() {
        let f: Vec<f64> = (0..=100).map(|i| i as f64 * 0.5).collect();
        let a: Vec<f64> = f.iter().map(|&f| 1.0 / (1.0 + (f - 5.0).powi(2))).collect();
        let fw = vec![1.0, 10.0, 100.0, 3.0, 30.0];
        let bw = vec![0.2, 0.8, 0.1, 0.5, 0.4];
        let svg = spectrum_with_weighting(
            &Chart::new("PSD", "frequency (Hz)", "amplitude (m/s²)"),
            &[Series::new("initial", f.clone(), a)],
            &Series::new("Sperling B(f)", fw, bw),
        )
        .expect("chart");
        let els = parse(&svg);
        let t = texts(&els);
        assert!(t.contains(&"Sperling B(f)") && t.contains(&"Sperling B(f) (right axis)"));
        let spectrum = points(with(&els, "polyline", "stroke", &hex(palette(0)))[0]);
        assert_eq!(spectrum.len(), 100, "DC bin left out");
        let weight = points(with(&els, "polyline", "stroke", &hex(REFERENCE))[0]);
        assert_eq!(weight.len(), 5);
        // Decades are equally long on a logarithmic axis: 1→10 and 10→100,
        // and 1→3 is log10(3) of a decade.
        let decade = f64::from(weight[1].0 - weight[0].0);
        assert!((f64::from(weight[2].0 - weight[1].0) - decade).abs() <= 1.0);
        assert!((f64::from(weight[3].0 - weight[0].0) - decade * 3f64.log10()).abs() <= 1.0);

        let dc_only = Series::new("dc", vec![0.0], vec![1.0]);
        assert!(matches!(
            spectrum_with_weighting(&chart(), &[dc_only], &sweep("B", &[1.0])),
            Err(PlotError::InvalidData { ref name, .. }) if name == "dc"
        ));
    }

    #[test]
    fn grouped_bars_are_proportional_and_labelled() {
        let cats: Vec<String> = (1..=16).map(|i| format!("S{i}")).collect();
        let initial: Vec<f64> = (0..16).map(|i| 2.0 + 0.05 * i as f64).collect();
        let optimized: Vec<f64> = initial.iter().map(|v| 0.9 * v).collect();
        let svg = grouped_bars(
            &Chart::new("Fig 7", "running condition", "Sperling W (-)"),
            &cats,
            &[
                Series::new("initial", vec![], initial.clone()),
                Series::new("optimized", vec![], optimized.clone()),
            ],
        )
        .expect("chart");
        let els = parse(&svg);
        let t = texts(&els);
        for c in &cats {
            assert!(t.contains(&c.as_str()), "missing {c}");
        }
        for (j, values) in [(0, &initial), (1, &optimized)] {
            let bars = with(&els, "rect", "fill", &hex(palette(j)));
            // 16 bars and the legend swatch (drawn last).
            assert_eq!(bars.len(), 17);
            let bars = &bars[..16];
            // Bars start at zero: heights proportional to values (±1 px).
            let h: Vec<f64> = bars.iter().map(|b| num(b, "height")).collect();
            let k = h[15] / values[15];
            for (hi, vi) in h.iter().zip(values.iter()) {
                assert!((hi - k * vi).abs() <= 1.5, "{hi} vs {}", k * vi);
            }
            // All bars stand on the same baseline.
            let base: Vec<f64> = bars
                .iter()
                .map(|b| num(b, "y") + num(b, "height"))
                .collect();
            assert!(base.iter().all(|&b| (b - base[0]).abs() <= 1.0));
        }
        // Optimized bar of S1 sits right of the initial one.
        let x0 = num(with(&els, "rect", "fill", &hex(palette(0)))[0], "x");
        let x1 = num(with(&els, "rect", "fill", &hex(palette(1)))[0], "x");
        assert!(x1 > x0);

        assert!(matches!(
            grouped_bars(
                &chart(),
                &cats,
                &[Series::new("few", vec![], vec![1.0; 15])]
            ),
            Err(PlotError::LengthMismatch {
                left: 15,
                right: 16,
                ..
            })
        ));
        assert!(matches!(
            grouped_bars(&chart(), &[], &[Series::new("a", vec![], vec![1.0])]),
            Err(PlotError::NoData { .. })
        ));
    }

    #[test]
    fn a_figure_that_cannot_be_drawn_is_a_report_error_naming_its_file() {
        let e = PlotError::EmptySeries {
            name: "initial".into(),
        };
        let mut section = crate::Section::default();
        let error = section
            .figure("fig7_validation.svg", "W per condition", Err(e.clone()))
            .expect_err("no figure without its SVG");
        assert_eq!(
            error,
            crate::ReportError::Figure {
                file: "fig7_validation.svg".into(),
                source: e
            }
        );
        assert!(error.to_string().contains("series `initial` is empty"));
        assert!(section.blocks.is_empty() && section.files.is_empty());
    }

    #[test]
    fn tick_text_uses_the_step_precision_and_never_misprints() {
        let step = tick_step((1.8, 2.4), Y_TICKS);
        assert_eq!(step, 0.1);
        assert_eq!(tick_text(2.0, step), "2.0");
        assert_eq!(tick_text(2.3000000000000003, step), "2.3");
        assert_eq!(tick_text(-1e-17, step), "0.0");
        // A value off the step grid gets the digits it needs.
        assert_eq!(tick_text(2.35, step), "2.35");
        assert_eq!(tick_text(200.0, tick_step((200.0, 280.0), X_TICKS)), "200");
        assert_eq!(log_tick(0.5), "0.5");
        assert_eq!(log_tick(100.0), "100");
    }

    #[test]
    fn legend_goes_to_a_free_corner_or_gets_headroom() {
        let px = (700.0, 400.0);
        // A line rising left to right leaves the upper left free.
        let rising = vec![vec![(0.0, 0.0), (1.0, 1.0)]];
        let plan = plan_legend(&rising, (0.0, 1.0), (0.0, 1.0), &["a"], px, false);
        assert_eq!((plan.corner, plan.grow), (Corner::UpperLeft, 0.0));
        // A dense band over the whole plot forces headroom above it.
        let band: Vec<(f64, f64)> = (0..=1000)
            .map(|i| (i as f64 / 1000.0, if i % 2 == 0 { 0.0 } else { 1.0 }))
            .collect();
        let plan = plan_legend(&[band], (0.0, 1.0), (0.0, 1.0), &["a", "b"], px, false);
        assert_eq!(plan.corner, Corner::UpperRight);
        assert!(plan.grow > 0.0);
        let (lo, hi) = plan.raise((0.0, 1.0));
        assert_eq!(lo, 0.0);
        assert!(hi > 1.0);
    }
}
