//! Figures of simulation runs: stacked time-series panels written as SVG and PNG.
//!
//! A [`Figure`] is a title, a common time axis and a vertical stack of [`Panel`]s; each
//! panel holds [`Trace`]s (curves), optional horizontal limit lines (e.g. the ±10 V
//! actuator limit) and an optional shaded region `t < value` (e.g. "H∞ off before
//! 2.5 s"). [`write_figure`] renders the same figure to `<stem>.svg` and `<stem>.png`.
//!
//! Rendering needs no system fonts: the embedded DejaVu Sans font is registered under
//! the family name `"sans-serif"`, which is also the family named in the SVG output.
//!
//! Data handling:
//! * non-finite samples (NaN, ±∞ in `t` or `y`) are skipped and break the line;
//! * long traces are decimated to at most about [`MAX_POINTS_PER_TRACE`] points, keeping
//!   the minimum and the maximum of every bucket so spikes and chattering stay visible;
//! * the y-range is taken from the data with 5 % padding (a constant trace is padded by
//!   5 % of its value, or ±1 around zero); a limit line is included in the range when the
//!   data reach at least 20 % of it, otherwise it is not drawn and the panel title says
//!   `(limit ±L off scale)`;
//! * the x-range is the union of the time ranges of all traces of the figure, shared by
//!   all panels.

use std::ffi::OsString;
use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{register_font, text_anchor, FontStyle, RGBAColor};

/// One curve: samples `y[i]` at times `t[i]` (extra samples of the longer slice are
/// ignored).
#[derive(Debug, Clone, Copy)]
pub struct Trace<'a> {
    /// Legend label of the curve.
    pub label: &'a str,
    /// Sample times.
    pub t: &'a [f64],
    /// Sample values; non-finite values are skipped and break the line.
    pub y: &'a [f64],
}

/// One panel (subplot) of a figure; panels are stacked vertically.
#[derive(Debug, Clone)]
pub struct Panel<'a> {
    /// Panel title, e.g. `"Link position error x1"`.
    pub title: &'a str,
    /// Y-axis label with units, e.g. `"x1 [rad]"`.
    pub y_label: &'a str,
    /// The curves of the panel, each drawn in its own palette colour.
    pub traces: Vec<Trace<'a>>,
    /// Horizontal dashed reference lines (e.g. `+10` and `-10` for a 10 V limit),
    /// labelled once in the legend (`"limit ±10"`).
    pub limits: Vec<f64>,
    /// Shades the region `t < value` lightly, with a legend entry.
    pub shade_before: Option<f64>,
    /// This panel's own time range (a zoom) instead of the figure's common one; samples
    /// outside it are not drawn.
    pub x_range: Option<(f64, f64)>,
    /// Take the y-range from the samples at `t ≥ value` only (e.g. past an initial
    /// spike); earlier samples beyond it are drawn clipped at the panel's edge, and the
    /// title says how far they reach.
    pub y_from: Option<f64>,
    /// The palette colour of the first trace (0 = blue, 1 = orange-red, …), so that a
    /// run keeps its colour in panels that show it alone.
    pub palette_from: usize,
}

/// A figure: a title, the common x-axis label and the stacked panels.
#[derive(Debug, Clone)]
pub struct Figure<'a> {
    /// Figure title, drawn above the first panel.
    pub title: &'a str,
    /// X-axis label with units, e.g. `"t [s]"`.
    pub x_label: &'a str,
    /// The panels, top to bottom.
    pub panels: Vec<Panel<'a>>,
}

/// Failure to write a figure; every variant names the file or folder concerned.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The folder of the output files could not be created.
    #[error("cannot create folder {}: {source}", path.display())]
    CreateDir {
        /// The folder.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// An output file could not be written.
    #[error("cannot write {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// Drawing or encoding the figure failed.
    #[error("cannot draw {}: {message}", path.display())]
    Draw {
        /// The file being drawn.
        path: PathBuf,
        /// The drawing backend's message.
        message: String,
    },
    /// The figure has no panels.
    #[error("cannot draw {}: the figure has no panels", path.display())]
    NoPanels {
        /// The file that would have been drawn.
        path: PathBuf,
    },
    /// The embedded font could not be registered.
    #[error("cannot draw {}: the embedded DejaVu Sans font could not be loaded", path.display())]
    Font {
        /// The file that would have been drawn.
        path: PathBuf,
    },
}

/// Width of the figure in pixels (PNG) or user units (SVG).
pub const WIDTH_PX: u32 = 1200;
/// Height of one panel in pixels.
pub const PANEL_HEIGHT_PX: u32 = 320;
/// Height of the figure title band in pixels.
const TITLE_HEIGHT_PX: u32 = 50;
/// Bottom margin of the figure in pixels.
const BOTTOM_MARGIN_PX: u32 = 10;
/// Upper bound (approximately) on the points drawn per trace.
pub const MAX_POINTS_PER_TRACE: usize = 4000;

/// Panel titles up to this many characters are drawn at full size (20 px).
const TITLE_CHARS: u32 = 95;
/// Requested number of x-axis ticks per panel.
const X_TICKS: usize = 12;
/// Requested number of y-axis ticks per panel.
const Y_TICKS: usize = 7;
/// Values of larger magnitude are treated like infinities (not plottable).
const MAX_MAGNITUDE: f64 = 1e300;

/// Font family used for all text, in the PNG (embedded DejaVu Sans) and the SVG.
const FONT: &str = "sans-serif";

/// Trace colours, in order (cycled when a panel has more traces).
const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),  // blue
    RGBColor(221, 72, 20),   // orange-red
    RGBColor(44, 160, 44),   // green
    RGBColor(148, 103, 189), // purple
    RGBColor(140, 86, 75),   // brown
    RGBColor(227, 119, 194), // pink
    RGBColor(23, 190, 207),  // cyan
    RGBColor(188, 189, 34),  // olive
];
/// Colour of the limit lines.
const LIMIT_COLOR: RGBColor = RGBColor(70, 70, 70);
/// Colour of the shaded region (drawn translucent).
const SHADE_COLOR: RGBColor = RGBColor(128, 128, 128);

/// Registers the embedded DejaVu Sans font once; `true` when it is available.
fn ensure_font() -> bool {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    *REGISTERED.get_or_init(|| {
        register_font(FONT, FontStyle::Normal, dejavu::sans::regular()).is_ok()
            && register_font(FONT, FontStyle::Bold, dejavu::sans::bold()).is_ok()
    })
}

/// Pixel size of a figure with `panels` panels.
fn figure_size(panels: usize) -> (u32, u32) {
    let n = u32::try_from(panels).unwrap_or(u32::MAX / PANEL_HEIGHT_PX);
    let h = TITLE_HEIGHT_PX
        .saturating_add(PANEL_HEIGHT_PX.saturating_mul(n))
        .saturating_add(BOTTOM_MARGIN_PX);
    (WIDTH_PX, h)
}

/// `<stem>.<ext>`, appending rather than replacing an extension of the stem.
fn with_suffix(stem: &Path, ext: &str) -> PathBuf {
    let mut s: OsString = stem.as_os_str().to_owned();
    s.push(".");
    s.push(ext);
    PathBuf::from(s)
}

/// Writes `<stem>.svg` and `<stem>.png` (PNG 1200 px wide, 320 px per panel plus 60 px
/// of title and margin) and returns both paths, SVG first. The folder of `stem` is
/// created if needed.
///
/// # Errors
/// [`PlotError::CreateDir`] / [`PlotError::Io`] when the folder or a file cannot be
/// created, [`PlotError::Draw`] when rendering or PNG encoding fails,
/// [`PlotError::NoPanels`] for a figure without panels, [`PlotError::Font`] if the
/// embedded font cannot be loaded.
pub fn write_figure(stem: &Path, figure: &Figure) -> Result<Vec<PathBuf>, PlotError> {
    let svg_path = with_suffix(stem, "svg");
    let png_path = with_suffix(stem, "png");
    if figure.panels.is_empty() {
        return Err(PlotError::NoPanels { path: svg_path });
    }
    if !ensure_font() {
        return Err(PlotError::Font { path: svg_path });
    }
    if let Some(dir) = stem.parent().filter(|d| !d.as_os_str().is_empty()) {
        fs::create_dir_all(dir).map_err(|source| PlotError::CreateDir {
            path: dir.to_path_buf(),
            source,
        })?;
    }

    let prepared = prepare(figure);
    let size = figure_size(figure.panels.len());

    // SVG: render to a string, then write it (so I/O errors keep their io::Error).
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        draw(&root, &prepared, false)
            .and_then(|()| root.present())
            .map_err(|e| PlotError::Draw {
                path: svg_path.clone(),
                message: e.to_string(),
            })?;
    }
    fs::write(&svg_path, svg.as_bytes()).map_err(|source| PlotError::Io {
        path: svg_path.clone(),
        source,
    })?;

    // PNG: prove the file creatable first for a clear I/O error, then render and encode.
    fs::File::create(&png_path).map_err(|source| PlotError::Io {
        path: png_path.clone(),
        source,
    })?;
    {
        let root = BitMapBackend::new(&png_path, size).into_drawing_area();
        draw(&root, &prepared, true)
            .and_then(|()| root.present())
            .map_err(|e| PlotError::Draw {
                path: png_path.clone(),
                message: e.to_string(),
            })?;
    }
    Ok(vec![svg_path, png_path])
}

// ---------------------------------------------------------------------------------------
// Preparation: cleaning, decimation, ranges (backend independent, done once).

/// A trace ready to draw: finite, decimated line segments.
struct PreparedTrace {
    label: String,
    color: RGBColor,
    segments: Vec<Vec<(f64, f64)>>,
}

/// A panel ready to draw.
struct PreparedPanel {
    title: String,
    y_label: String,
    traces: Vec<PreparedTrace>,
    /// Limit lines inside the y-range, and their legend label.
    limits: Vec<f64>,
    limit_label: String,
    /// End of the shaded region and its legend label.
    shade: Option<(f64, String)>,
    y_range: (f64, f64),
    /// The panel's own time range, if it has one.
    x_range: Option<(f64, f64)>,
    legend: SeriesLabelPosition,
}

/// A figure ready to draw.
struct PreparedFigure {
    title: String,
    x_label: String,
    x_range: (f64, f64),
    panels: Vec<PreparedPanel>,
}

/// A sample index and its point.
type IndexedPoint = (usize, (f64, f64));

/// Splits a trace into runs of finite samples and decimates each run, keeping per-bucket
/// minimum and maximum (in time order) so that at most about `max_points` remain.
fn decimate(t: &[f64], y: &[f64], max_points: usize) -> Vec<Vec<(f64, f64)>> {
    let n = t.len().min(y.len());
    let buckets = (max_points / 2).max(1);
    let bucket = n.div_ceil(buckets).max(1);
    let mut segments = Vec::new();
    let mut current: Vec<(f64, f64)> = Vec::new();
    // State of the open bucket: (index of min, min point), (index of max, max point).
    let mut open: Option<(IndexedPoint, IndexedPoint)> = None;
    let flush = |open: &mut Option<(IndexedPoint, IndexedPoint)>, current: &mut Vec<(f64, f64)>| {
        if let Some(((i_lo, p_lo), (i_hi, p_hi))) = open.take() {
            match i_lo.cmp(&i_hi) {
                std::cmp::Ordering::Less => current.extend([p_lo, p_hi]),
                std::cmp::Ordering::Greater => current.extend([p_hi, p_lo]),
                std::cmp::Ordering::Equal => current.push(p_lo),
            }
        }
    };
    for (i, (&ti, &yi)) in t.iter().zip(y).enumerate().take(n) {
        if !(ti.abs() <= MAX_MAGNITUDE && yi.abs() <= MAX_MAGNITUDE) {
            flush(&mut open, &mut current);
            if !current.is_empty() {
                segments.push(std::mem::take(&mut current));
            }
            continue;
        }
        let p = (ti, yi);
        if bucket <= 1 {
            current.push(p);
            continue;
        }
        if i % bucket == 0 {
            flush(&mut open, &mut current);
        }
        open = Some(match open {
            None => ((i, p), (i, p)),
            Some((lo, hi)) => (
                if yi < lo.1 .1 { (i, p) } else { lo },
                if yi > hi.1 .1 { (i, p) } else { hi },
            ),
        });
    }
    flush(&mut open, &mut current);
    if !current.is_empty() {
        segments.push(current);
    }
    segments
}

/// The samples with t in `range` (all of them without one).
fn within<'a>(t: &'a [f64], y: &'a [f64], range: Option<(f64, f64)>) -> (&'a [f64], &'a [f64]) {
    let n = t.len().min(y.len());
    let (t, y) = (&t[..n], &y[..n]);
    match range {
        Some((lo, hi)) => {
            let a = t.partition_point(|v| *v < lo);
            let b = t.partition_point(|v| *v <= hi).max(a);
            (&t[a..b], &y[a..b])
        }
        None => (t, y),
    }
}

/// Four significant digits, for values quoted in a title.
fn short(v: f64) -> String {
    if v != 0.0 && (v.abs() >= 1e4 || v.abs() < 1e-3) {
        format!("{v:.3e}")
    } else {
        let decimals = (3.0 - v.abs().max(1e-300).log10().floor()).clamp(0.0, 6.0) as usize;
        trim_zeros(&format!("{v:.decimals$}")).to_string()
    }
}

/// Min and max of an iterator of finite values, if any.
fn min_max(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values.fold(None, |acc, v| match acc {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    })
}

/// Pads a data range by 5 % of its span; a degenerate range (constant data) is padded by
/// 5 % of its magnitude, or ±1 around zero. Without data, `fallback`.
fn padded(range: Option<(f64, f64)>, fallback: (f64, f64)) -> (f64, f64) {
    let Some((lo, hi)) = range else {
        return fallback;
    };
    let span = hi - lo;
    if !span.is_finite() {
        return (lo, hi);
    }
    if span > 0.0 {
        let pad = 0.05 * span;
        return (lo - pad, hi + pad);
    }
    let mag = lo.abs().max(hi.abs());
    let pad = if mag > 0.0 { 0.05 * mag } else { 1.0 };
    (lo - pad, hi + pad)
}

/// Shortest readable form of a number (`10`, `2.5`, `0.001`).
fn num(v: f64) -> String {
    if v == v.trunc() && v.abs() < 1e15 {
        // Integral: print without a decimal point; `as` is exact in this range.
        #[allow(clippy::cast_possible_truncation)]
        let i = v as i64;
        format!("{i}")
    } else {
        format!("{v}")
    }
}

/// Removes trailing zeros (and a trailing point) from a decimal mantissa.
fn trim_zeros(s: &str) -> &str {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.')
    } else {
        s
    }
}

/// Formats tick values of an axis over `range` with about `n` ticks: as many decimals as
/// the tick step needs, no trailing zeros, no `-0`, and scientific notation for very
/// large or very small magnitudes.
fn tick_format(range: (f64, f64), n: usize) -> impl Fn(&f64) -> String {
    let step = ((range.1 - range.0) / n.max(1) as f64).abs();
    let mag = range.0.abs().max(range.1.abs());
    let scientific = mag >= 1e6 || (mag > 0.0 && mag < 1e-3);
    let decimals = if step > 0.0 && step.is_finite() {
        // `as` saturates; the value is clamped to 0..=15 right after.
        #[allow(clippy::cast_possible_truncation)]
        let d = (-step.log10()).ceil() as i32 + 1;
        usize::try_from(d.clamp(0, 15)).unwrap_or(0)
    } else {
        3
    };
    move |&v: &f64| {
        let v = if v.abs() < step * 1e-6 { 0.0 } else { v };
        if scientific && v != 0.0 {
            let s = format!("{v:.3e}");
            match s.split_once('e') {
                Some((m, e)) => format!("{}e{e}", trim_zeros(m)),
                None => s,
            }
        } else {
            let s = format!("{v:.decimals$}");
            let t = trim_zeros(&s);
            if t == "-0" {
                "0".to_string()
            } else {
                t.to_string()
            }
        }
    }
}

/// Describes a set of limits: `±10` when they are `+L` and `-L`, else `a, b, …`.
fn describe_limits(limits: &[f64]) -> String {
    let mut sorted: Vec<f64> = limits.to_vec();
    sorted.sort_by(f64::total_cmp);
    sorted.dedup();
    if let [a, b] = sorted[..] {
        if a < 0.0 && (a + b).abs() <= 1e-12 * b.abs() {
            return format!("±{}", num(b));
        }
    }
    let mut s = String::new();
    for (k, v) in sorted.iter().enumerate() {
        if k > 0 {
            s.push_str(", ");
        }
        let _ = write!(s, "{}", num(*v));
    }
    s
}

/// Picks the corner of the plot with the fewest data points under a legend box of the
/// given relative size (upper right preferred on ties).
fn legend_corner(
    traces: &[PreparedTrace],
    x_range: (f64, f64),
    y_range: (f64, f64),
    box_w: f64,
    box_h: f64,
) -> SeriesLabelPosition {
    let sx = x_range.1 - x_range.0;
    let sy = y_range.1 - y_range.0;
    // counts: [upper right, upper left, lower right, lower left]
    let mut counts = [0usize; 4];
    if sx > 0.0 && sy > 0.0 {
        for p in traces.iter().flat_map(|t| t.segments.iter().flatten()) {
            let u = (p.0 - x_range.0) / sx;
            let v = (p.1 - y_range.0) / sy;
            let (right, left) = (u >= 1.0 - box_w, u <= box_w);
            let (top, bottom) = (v >= 1.0 - box_h, v <= box_h);
            counts[0] += usize::from(top && right);
            counts[1] += usize::from(top && left);
            counts[2] += usize::from(bottom && right);
            counts[3] += usize::from(bottom && left);
        }
    }
    let best = (0..4).min_by_key(|&k| counts[k]).unwrap_or(0);
    match best {
        1 => SeriesLabelPosition::UpperLeft,
        2 => SeriesLabelPosition::LowerRight,
        3 => SeriesLabelPosition::LowerLeft,
        _ => SeriesLabelPosition::UpperRight,
    }
}

/// Cleans, decimates and lays out the figure.
fn prepare(figure: &Figure) -> PreparedFigure {
    let mut panels: Vec<(PreparedPanel, Option<(f64, f64)>)> = Vec::new();
    for panel in &figure.panels {
        let traces: Vec<PreparedTrace> = panel
            .traces
            .iter()
            .enumerate()
            .map(|(k, tr)| {
                let (t, y) = within(tr.t, tr.y, panel.x_range);
                let segments = decimate(t, y, MAX_POINTS_PER_TRACE);
                let label = if segments.is_empty() {
                    format!("{} (no data)", tr.label)
                } else {
                    tr.label.to_string()
                };
                PreparedTrace {
                    label,
                    color: PALETTE[(k + panel.palette_from) % PALETTE.len()],
                    segments,
                }
            })
            .collect();
        let points = || traces.iter().flat_map(|t| t.segments.iter().flatten());
        let t_range = min_max(points().map(|p| p.0));
        let y_from = panel.y_from.unwrap_or(f64::NEG_INFINITY);
        let y_data = min_max(points().filter(|p| p.0 >= y_from).map(|p| p.1))
            .or_else(|| min_max(points().map(|p| p.1)));
        let max_abs = y_data.map_or(0.0, |(lo, hi)| lo.abs().max(hi.abs()));

        let mut shown = Vec::new();
        let mut off_scale = Vec::new();
        for &l in panel.limits.iter().filter(|l| l.abs() <= MAX_MAGNITUDE) {
            if max_abs >= 0.2 * l.abs() {
                shown.push(l);
            } else {
                off_scale.push(l);
            }
        }
        let y_all = min_max(
            y_data
                .into_iter()
                .flat_map(|(lo, hi)| [lo, hi])
                .chain(shown.iter().copied()),
        );
        let y_range = padded(y_all, (-1.0, 1.0));
        let mut title = panel.title.to_string();
        // What the range leaves out before `y_from`: clipped, and said in the title.
        let early = min_max(points().filter(|p| p.0 < y_from).map(|p| p.1));
        if let Some((lo, hi)) = early {
            let beyond: Vec<f64> = [lo, hi]
                .into_iter()
                .filter(|v| *v < y_range.0 || *v > y_range.1)
                .collect();
            if let Some(extreme) = beyond
                .iter()
                .copied()
                .max_by(|a, b| a.abs().total_cmp(&b.abs()))
            {
                let _ = write!(
                    title,
                    " (t < {} s: to {}, off scale)",
                    num(y_from),
                    short(extreme)
                );
            }
        }
        if !off_scale.is_empty() {
            let _ = write!(title, " (limit {} off scale)", describe_limits(&off_scale));
        }
        let limit_label = format!("limit {}", describe_limits(&shown));
        let shade = panel
            .shade_before
            .filter(|v| v.abs() <= MAX_MAGNITUDE)
            .map(|v| (v, format!("shaded: t < {} s", num(v))));
        panels.push((
            PreparedPanel {
                title,
                y_label: panel.y_label.to_string(),
                traces,
                limits: shown,
                limit_label,
                shade,
                y_range,
                x_range: panel.x_range,
                legend: SeriesLabelPosition::UpperRight,
            },
            panel.x_range.or(t_range),
        ));
    }
    let t_all = min_max(
        panels
            .iter()
            .filter(|(p, _)| p.x_range.is_none())
            .filter_map(|(_, r)| *r)
            .flat_map(|(lo, hi)| [lo, hi]),
    )
    .or_else(|| {
        min_max(
            panels
                .iter()
                .filter_map(|(_, r)| *r)
                .flat_map(|(lo, hi)| [lo, hi]),
        )
    });
    let x_range = match t_all {
        Some((lo, hi)) if hi > lo => (lo, hi),
        other => padded(other, (0.0, 1.0)),
    };
    let panels = panels
        .into_iter()
        .map(|(mut p, _)| {
            // Legend box size relative to the plot area (about 1100 × 230 px).
            let mut labels: Vec<&str> = p.traces.iter().map(|t| t.label.as_str()).collect();
            if !p.limits.is_empty() {
                labels.push(&p.limit_label);
            }
            if let Some((_, l)) = &p.shade {
                labels.push(l);
            }
            let chars = labels.iter().map(|l| l.chars().count()).max().unwrap_or(0);
            let len = f64::from(u32::try_from(chars).unwrap_or(200));
            let rows = f64::from(u32::try_from(labels.len()).unwrap_or(20));
            let box_w = ((len * 8.5 + 50.0) / 1050.0).min(0.5);
            let box_h = ((rows * 20.0 + 20.0) / 230.0).min(0.9);
            p.legend = legend_corner(
                &p.traces,
                p.x_range.unwrap_or(x_range),
                p.y_range,
                box_w,
                box_h,
            );
            p
        })
        .collect();
    PreparedFigure {
        title: figure.title.to_string(),
        x_label: figure.x_label.to_string(),
        x_range,
        panels,
    }
}

// ---------------------------------------------------------------------------------------
// Drawing (generic over the backend).

type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// Draws the whole figure on `root`; `split_paths` draws thick polylines as separate
/// line pieces (needed by the bitmap backend).
fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    fig: &PreparedFigure,
    split_paths: bool,
) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let (w, _) = root.dim_in_pixel();
    let title_h = i32::try_from(TITLE_HEIGHT_PX).unwrap_or(50);
    let (top, body) = root.split_vertically(title_h);
    if !fig.title.is_empty() {
        let style = TextStyle::from((FONT, 26).into_font().style(FontStyle::Bold))
            .color(&BLACK)
            .pos(text_anchor::Pos::new(
                text_anchor::HPos::Center,
                text_anchor::VPos::Center,
            ));
        let cx = i32::try_from(w / 2).unwrap_or(600);
        top.draw_text(&fig.title, &style, (cx, title_h / 2 + 4))?;
    }
    let panel_h = i32::try_from(PANEL_HEIGHT_PX).unwrap_or(320);
    let mut rest = body;
    for panel in &fig.panels {
        let (area, below) = rest.split_vertically(panel_h);
        draw_panel(&area, panel, fig, split_paths)?;
        rest = below;
    }
    Ok(())
}

/// Draws one panel on `area`.
fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &PreparedPanel,
    fig: &PreparedFigure,
    split_paths: bool,
) -> DrawResult<DB> {
    let x_range = panel.x_range.unwrap_or(fig.x_range);
    let (x0, x1) = x_range;
    let (y0, y1) = panel.y_range;
    let x_fmt = tick_format(x_range, X_TICKS);
    let y_fmt = tick_format(panel.y_range, Y_TICKS);
    // Long titles get a smaller font so that they fit the width.
    let chars = u32::try_from(panel.title.chars().count()).unwrap_or(u32::MAX);
    let caption = if chars <= TITLE_CHARS {
        20
    } else {
        (20 * TITLE_CHARS / chars).max(12)
    };
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, (FONT, caption))
        .margin_left(10)
        .margin_right(25)
        .margin_top(5)
        .margin_bottom(5)
        .x_label_area_size(48)
        .y_label_area_size(85)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc(fig.x_label.as_str())
        .y_desc(panel.y_label.as_str())
        .x_labels(X_TICKS)
        .y_labels(Y_TICKS)
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&y_fmt)
        .label_style((FONT, 15))
        .axis_desc_style((FONT, 17))
        .bold_line_style(BLACK.mix(0.12))
        .light_line_style(BLACK.mix(0.04))
        .axis_style(BLACK.mix(0.8))
        .draw()?;

    let mut legend_entries = 0usize;
    // Shaded region first, so that everything else is drawn over it; its legend entry
    // is added after the traces.
    let shade: RGBAColor = SHADE_COLOR.mix(0.18);
    let shade_label = match &panel.shade {
        Some((end, label)) if end.min(x1) > x0 => {
            chart.draw_series(std::iter::once(Rectangle::new(
                [(x0, y0), (end.min(x1), y1)],
                shade.filled(),
            )))?;
            Some(label)
        }
        _ => None,
    };

    for trace in &panel.traces {
        let color = trace.color;
        let style = ShapeStyle::from(&color).stroke_width(2);
        let mut labelled = false;
        let clipped: Vec<Vec<(f64, f64)>> = trace
            .segments
            .iter()
            .map(|seg| seg.iter().map(|&(t, y)| (t, y.clamp(y0, y1))).collect())
            .collect();
        for seg in &clipped {
            let anno = if seg.len() == 1 {
                chart.draw_series(seg.iter().map(|&p| Circle::new(p, 2, color.filled())))?
            } else if split_paths {
                // The bitmap backend fills a thick polyline as one polygon, which leaves
                // spikes and holes on zig-zag data; separate line pieces draw cleanly.
                chart.draw_series(
                    seg.windows(2)
                        .map(|w| PathElement::new(vec![w[0], w[1]], style)),
                )?
            } else {
                chart.draw_series(std::iter::once(PathElement::new(seg.clone(), style)))?
            };
            if !labelled {
                anno.label(trace.label.as_str())
                    .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], style));
                labelled = true;
            }
        }
        if !labelled {
            // Empty trace: still list it in the legend.
            chart
                .draw_series(std::iter::empty::<PathElement<(f64, f64)>>())?
                .label(trace.label.as_str())
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], style));
        }
        legend_entries += 1;
    }

    if !panel.limits.is_empty() {
        let style = ShapeStyle::from(&LIMIT_COLOR).stroke_width(1);
        for (k, &l) in panel.limits.iter().enumerate() {
            let anno = chart.draw_series(DashedLineSeries::new([(x0, l), (x1, l)], 8, 5, style))?;
            if k == 0 {
                anno.label(panel.limit_label.as_str())
                    .legend(move |(x, y)| {
                        EmptyElement::at((x, y))
                            + PathElement::new([(0, 0), (8, 0)], style)
                            + PathElement::new([(12, 0), (20, 0)], style)
                    });
                legend_entries += 1;
            }
        }
    }

    if let Some(label) = shade_label {
        chart
            .draw_series(std::iter::empty::<Rectangle<(f64, f64)>>())?
            .label(label.as_str())
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 20, y + 6)], shade.filled()));
        legend_entries += 1;
    }

    if legend_entries > 0 {
        chart
            .configure_series_labels()
            .position(panel.legend.clone())
            .margin(8)
            .label_font((FONT, 15))
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK.mix(0.4))
            .draw()?;
    }
    Ok(())
}

impl From<PlotError> for ismh_scenario::CliError {
    fn from(e: PlotError) -> Self {
        ismh_scenario::CliError::Figure(Box::new(e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A zoom keeps only its time range, and a range taken past a spike leaves the spike
    /// out of the axis and quotes it in the title.
    #[test]
    fn zoom_and_range_past_a_spike() {
        let t: Vec<f64> = (0..=1000).map(|i| f64::from(i) * 1e-3).collect();
        let y: Vec<f64> = t.iter().map(|&t| if t < 0.01 { 50.0 } else { t }).collect();
        let panel = |x_range, y_from| Panel {
            title: "v",
            y_label: "v [V]",
            traces: vec![Trace {
                label: "run",
                t: &t,
                y: &y,
            }],
            limits: Vec::new(),
            shade_before: None,
            x_range,
            y_from,
            palette_from: 0,
        };
        let fig = prepare(&Figure {
            title: "",
            x_label: "t [s]",
            panels: vec![panel(None, Some(0.05)), panel(Some((0.5, 1.0)), None)],
        });
        let (spiked, zoomed) = (&fig.panels[0], &fig.panels[1]);
        // The range of t ≥ 0.05 s: 0.05…1 padded by 5 %.
        assert!(
            spiked.y_range.1 < 1.1 && spiked.y_range.0 > 0.0,
            "{:?}",
            spiked.y_range
        );
        assert!(
            spiked.title.contains("t < 0.05 s: to 50, off scale"),
            "{}",
            spiked.title
        );
        assert_eq!(fig.x_range, (0.0, 1.0));
        assert_eq!(zoomed.x_range, Some((0.5, 1.0)));
        let first = zoomed.traces[0].segments[0][0];
        assert!(
            first.0 >= 0.5 && zoomed.y_range.0 > 0.4,
            "{first:?} {:?}",
            zoomed.y_range
        );
    }

    fn temp_dir(name: &str) -> PathBuf {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0);
        let dir =
            std::env::temp_dir().join(format!("ismh-plot-{name}-{}-{nanos}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        dir
    }

    /// Deterministic pseudo-random noise in [-1, 1).
    fn noise(n: usize) -> Vec<f64> {
        let mut s: u64 = 0x9E37_79B9_7F4A_7C15;
        (0..n)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                (s >> 11) as f64 / (1u64 << 52) as f64 - 1.0
            })
            .collect()
    }

    struct Data {
        t: Vec<f64>,
        sine: Vec<f64>,
        square: Vec<f64>,
        t_long: Vec<f64>,
        noisy: Vec<f64>,
        with_nan: Vec<f64>,
    }

    fn data() -> Data {
        let t: Vec<f64> = (0..2001).map(|i| f64::from(i) * 0.005).collect();
        let sine = t
            .iter()
            .map(|&t| (2.0 * std::f64::consts::PI * t).sin())
            .collect();
        let square = t
            .iter()
            .map(|&t| {
                if (t * 2.0).floor() as i64 % 2 == 0 {
                    9.0
                } else {
                    -9.0
                }
            })
            .collect();
        let n = 1_000_000;
        let t_long: Vec<f64> = (0..n).map(|i| i as f64 * 1e-5).collect();
        let noisy = noise(n)
            .iter()
            .zip(&t_long)
            .map(|(e, &t)| 0.1 * (3.0 * t).sin() + 0.01 * e)
            .collect();
        let with_nan = t
            .iter()
            .enumerate()
            .map(|(i, &t)| {
                if (800..900).contains(&i) {
                    f64::NAN
                } else {
                    0.05 * t
                }
            })
            .collect();
        Data {
            t,
            sine,
            square,
            t_long,
            noisy,
            with_nan,
        }
    }

    fn figure(d: &Data) -> Figure<'_> {
        Figure {
            title: "FJR tracking, ISMC + nonlinear H∞",
            x_label: "t [s]",
            panels: vec![
                Panel {
                    title: "Link position error x1",
                    y_label: "x1 [rad]",
                    traces: vec![
                        Trace {
                            label: "sine reference",
                            t: &d.t,
                            y: &d.sine,
                        },
                        Trace {
                            label: "ramp with gap",
                            t: &d.t,
                            y: &d.with_nan,
                        },
                    ],
                    limits: vec![],
                    shade_before: None,
                    x_range: None,
                    y_from: None,
                    palette_from: 0,
                },
                Panel {
                    title: "Control voltage u",
                    y_label: "u [V]",
                    traces: vec![Trace {
                        label: "square wave",
                        t: &d.t,
                        y: &d.square,
                    }],
                    limits: vec![10.0, -10.0],
                    shade_before: Some(2.5),
                    x_range: None,
                    y_from: None,
                    palette_from: 0,
                },
                Panel {
                    title: "Sliding variable s",
                    y_label: "s [rad/s]",
                    traces: vec![
                        Trace {
                            label: "noisy long trace",
                            t: &d.t_long,
                            y: &d.noisy,
                        },
                        Trace {
                            label: "empty",
                            t: &[],
                            y: &[],
                        },
                    ],
                    limits: vec![10.0, -10.0],
                    shade_before: None,
                    x_range: None,
                    y_from: None,
                    palette_from: 0,
                },
            ],
        }
    }

    #[test]
    fn writes_svg_and_png() {
        let d = data();
        let fig = figure(&d);
        let dir = temp_dir("full");
        let paths = write_figure(&dir.join("fig"), &fig).unwrap();
        assert_eq!(paths, vec![dir.join("fig.svg"), dir.join("fig.png")]);
        for p in &paths {
            assert!(p.is_file(), "{} missing", p.display());
        }
        let png = fs::read(&paths[1]).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        assert_eq!(&png[12..16], b"IHDR");
        let w = u32::from_be_bytes([png[16], png[17], png[18], png[19]]);
        let h = u32::from_be_bytes([png[20], png[21], png[22], png[23]]);
        assert_eq!(w, WIDTH_PX);
        assert_eq!(h, figure_size(3).1);
        let svg = fs::read_to_string(&paths[0]).unwrap();
        for text in [
            "Link position error x1",
            "Control voltage u",
            "Sliding variable s (limit ±10 off scale)",
            "sine reference",
            "ramp with gap",
            "square wave",
            "noisy long trace",
            "empty (no data)",
            "limit ±10",
            "shaded: t &lt; 2.5 s",
            "x1 [rad]",
            "t [s]",
        ] {
            assert!(svg.contains(text), "SVG lacks {text:?}");
        }
        assert!(svg.contains("font-family=\"sans-serif\""));
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn unwritable_path_is_an_error() {
        let d = data();
        let fig = figure(&d);
        let dir = temp_dir("unwritable");
        let file = dir.join("regular-file");
        fs::write(&file, b"x").unwrap();
        let err = write_figure(&file.join("sub").join("fig"), &fig).unwrap_err();
        assert!(err.to_string().contains("regular-file"), "{err}");
        let err = write_figure(&file.join("fig"), &fig).unwrap_err();
        assert!(err.to_string().contains("regular-file"), "{err}");
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn no_panels_is_an_error() {
        let fig = Figure {
            title: "t",
            x_label: "t [s]",
            panels: vec![],
        };
        let dir = temp_dir("empty");
        assert!(matches!(
            write_figure(&dir.join("fig"), &fig),
            Err(PlotError::NoPanels { .. })
        ));
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn decimation_keeps_extremes_and_breaks_at_nan() {
        let n = 1_000_000;
        let t: Vec<f64> = (0..n).map(|i| i as f64).collect();
        let mut y = vec![0.0; n];
        y[123_457] = 5.0; // single spike
        y[700_001] = -3.0;
        y[500_000] = f64::NAN;
        let segs = decimate(&t, &y, MAX_POINTS_PER_TRACE);
        assert_eq!(segs.len(), 2);
        let total: usize = segs.iter().map(Vec::len).sum();
        assert!(total <= MAX_POINTS_PER_TRACE + 4, "{total}");
        let ys: Vec<f64> = segs.iter().flatten().map(|p| p.1).collect();
        assert!(ys.contains(&5.0) && ys.contains(&-3.0));
        // Points stay in time order.
        for s in &segs {
            assert!(s.windows(2).all(|w| w[0].0 < w[1].0));
        }
        // Short traces are untouched; non-finite t is skipped too.
        let segs = decimate(&[0.0, 1.0, f64::INFINITY, 3.0], &[1.0, 2.0, 3.0, 4.0], 4000);
        assert_eq!(segs, vec![vec![(0.0, 1.0), (1.0, 2.0)], vec![(3.0, 4.0)]]);
    }

    #[test]
    fn ranges_and_limits() {
        assert_eq!(padded(None, (-1.0, 1.0)), (-1.0, 1.0));
        assert_eq!(padded(Some((0.0, 0.0)), (0.0, 1.0)), (-1.0, 1.0));
        let (lo, hi) = padded(Some((2.0, 2.0)), (0.0, 1.0));
        assert!((lo - 1.9).abs() < 1e-12 && (hi - 2.1).abs() < 1e-12);
        let (lo, hi) = padded(Some((0.0, 10.0)), (0.0, 1.0));
        assert!((lo + 0.5).abs() < 1e-12 && (hi - 10.5).abs() < 1e-12);
        assert_eq!(describe_limits(&[10.0, -10.0]), "±10");
        assert_eq!(describe_limits(&[2.5]), "2.5");
        assert_eq!(describe_limits(&[3.0, -1.0]), "-1, 3");
        assert_eq!(
            with_suffix(Path::new("a/fig.7"), "svg"),
            PathBuf::from("a/fig.7.svg")
        );
    }

    #[test]
    fn constant_and_empty_panels_render() {
        let t = [0.0, 1.0, 2.0];
        let c = [3.0, 3.0, 3.0];
        let fig = Figure {
            title: "",
            x_label: "t [s]",
            panels: vec![
                Panel {
                    title: "constant",
                    y_label: "y [-]",
                    traces: vec![Trace {
                        label: "c",
                        t: &t,
                        y: &c,
                    }],
                    limits: vec![],
                    shade_before: Some(-5.0),
                    x_range: None,
                    y_from: None,
                    palette_from: 0,
                },
                Panel {
                    title: "nothing",
                    y_label: "y [-]",
                    traces: vec![],
                    limits: vec![1.0],
                    shade_before: None,
                    x_range: None,
                    y_from: None,
                    palette_from: 0,
                },
            ],
        };
        let dir = temp_dir("const");
        let paths = write_figure(&dir.join("c"), &fig).unwrap();
        assert_eq!(paths.len(), 2);
        let _ = fs::remove_dir_all(&dir);
    }

    /// Renders a demonstration figure to `/tmp/plot_demo.{svg,png}` and the test figure
    /// to `/tmp/plot_demo_test.{svg,png}`
    /// (`cargo test --lib plot::tests::demo -- --ignored`).
    #[test]
    #[ignore = "writes /tmp/plot_demo.*"]
    fn demo() {
        let n = 200_001;
        let t: Vec<f64> = (0..n).map(|i| i as f64 * 5e-5).collect();
        let e = noise(n);
        let x1: Vec<f64> = t
            .iter()
            .map(|&t| {
                0.05 * (-1.5 * t).exp() * (6.0 * t).cos()
                    + if t > 2.5 {
                        0.0
                    } else {
                        0.004 * (9.0 * t).sin()
                    }
            })
            .collect();
        let x3: Vec<f64> = x1.iter().map(|v| 1.3 * v).collect();
        let u: Vec<f64> = t
            .iter()
            .zip(&e)
            .map(|(&t, e)| (12.0 * (-t).exp() * (4.0 * t).cos() + 2.0 * e).clamp(-10.0, 10.0))
            .collect();
        let s: Vec<f64> = t
            .iter()
            .zip(&e)
            .map(|(&t, e)| 0.2 * (-2.0 * t).exp() + 0.002 * e)
            .collect();
        let fig = Figure {
            title: "Figure 7 — ISMC + nonlinear H∞ (H∞ off before 2.5 s)",
            x_label: "t [s]",
            panels: vec![
                Panel {
                    title: "Link position error x1 and joint error x3",
                    y_label: "error [rad]",
                    traces: vec![
                        Trace {
                            label: "x1 link",
                            t: &t,
                            y: &x1,
                        },
                        Trace {
                            label: "x3 joint",
                            t: &t,
                            y: &x3,
                        },
                    ],
                    limits: vec![],
                    shade_before: Some(2.5),
                    x_range: None,
                    y_from: None,
                    palette_from: 0,
                },
                Panel {
                    title: "Control voltage",
                    y_label: "u [V]",
                    traces: vec![Trace {
                        label: "u",
                        t: &t,
                        y: &u,
                    }],
                    limits: vec![10.0, -10.0],
                    shade_before: Some(2.5),
                    x_range: None,
                    y_from: None,
                    palette_from: 0,
                },
                Panel {
                    title: "Sliding variable",
                    y_label: "s [rad/s]",
                    traces: vec![Trace {
                        label: "s",
                        t: &t,
                        y: &s,
                    }],
                    limits: vec![10.0, -10.0],
                    shade_before: Some(2.5),
                    x_range: None,
                    y_from: None,
                    palette_from: 0,
                },
            ],
        };
        let paths = write_figure(Path::new("/tmp/plot_demo"), &fig).unwrap();
        assert!(paths.iter().all(|p| p.is_file()));
        let d = data();
        let paths = write_figure(Path::new("/tmp/plot_demo_test"), &figure(&d)).unwrap();
        assert!(paths.iter().all(|p| p.is_file()));
    }
}
