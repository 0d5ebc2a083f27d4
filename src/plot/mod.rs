//! SVG figures (feature `plot`, pure Rust through `plotters`): latent trajectories
//! with the missing frames marked (the paper's Fig. 5), stick-figure strips of
//! generated beside true frames (Figs. 3-4), per-frame error curves (Fig. 6) and
//! error against gap length, and one filled channel with its uncertainty band
//! ([`fill_band`]).
//!
//! Every function writes one SVG file and returns [`Error::Plot`] (with the path)
//! when drawing or writing fails, [`Error::Shape`] / [`Error::InvalidParameter`] /
//! [`Error::NonFinite`] for unusable input. Text is laid out with plotters' built-in
//! size estimate (no font files are read); SVG viewers render it with their own
//! sans-serif font.

mod band;

pub use band::{fill_band, BandChannel};

use std::path::Path;

use ndarray::{ArrayView2, ArrayView3};
use plotters::prelude::*;

use crate::error::{check_finite, Error, Result};

fn plot_err<E: std::fmt::Display>(path: &Path, e: E) -> Error {
    Error::Plot { path: path.to_path_buf(), message: e.to_string() }
}

/// The canvas every single-chart figure uses: an 800 x 500 plot area and the legend
/// column beside it.
type Area<'p> = DrawingArea<SVGBackend<'p>, plotters::coord::Shift>;

/// A plain chart with its legend column: the canvas, the caption (none when `title` is
/// empty), the axes and their labels.
fn titled_chart<'p>(
    path: &'p Path,
    title: &str,
    (x, y): (std::ops::Range<f64>, std::ops::Range<f64>),
    (x_label, y_label): (&str, &str),
) -> Result<(Chart2d<'p>, Area<'p>)> {
    let root = SVGBackend::new(path, (800 + LEGEND_WIDTH, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
    let (plot_area, legend) = root.split_horizontally(800);
    let mut builder = ChartBuilder::on(&plot_area);
    builder.margin(15).x_label_area_size(40).y_label_area_size(60);
    if !title.is_empty() {
        builder.caption(title, ("sans-serif", 22));
    }
    let mut chart = builder.build_cartesian_2d(x, y).map_err(|e| plot_err(path, e))?;
    chart.configure_mesh().x_desc(x_label).y_desc(y_label).draw().map_err(|e| plot_err(path, e))?;
    Ok((chart, legend))
}

/// The chart type of [`titled_chart`].
type Chart2d<'p> = ChartContext<
    'p,
    SVGBackend<'p>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// A padded `[lo, hi]` range of the finite values, widened when degenerate.
fn padded_range(values: impl Iterator<Item = f64>, pad: f64) -> Option<(f64, f64)> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
    if lo > hi {
        return None;
    }
    let span = hi - lo;
    if span <= 1e-12 * (1.0 + lo.abs().max(hi.abs())) {
        let w = if lo.abs() > 0.0 { 0.05 * lo.abs() } else { 1.0 };
        return Some((lo - w, hi + w));
    }
    Some((lo - pad * span, hi + pad * span))
}

/// Colour `i` of `n` series: the Tableau 10 cycle for up to 10 series, evenly spaced
/// hues beyond, so no two series of one figure share a colour.
fn color(i: usize, n: usize) -> RGBColor {
    const C: [(u8, u8, u8); 10] = [
        (31, 119, 180),
        (255, 127, 14),
        (44, 160, 44),
        (214, 39, 40),
        (148, 103, 189),
        (140, 86, 75),
        (227, 119, 194),
        (127, 127, 127),
        (188, 189, 34),
        (23, 190, 207),
    ];
    if n <= C.len() {
        let (r, g, b) = C[i % C.len()];
        return RGBColor(r, g, b);
    }
    let (r, g, b) = HSLColor(i as f64 / n as f64, 0.7, 0.45).rgb();
    RGBColor(r, g, b)
}

/// Width in pixels of the legend column drawn right of a line chart.
pub const LEGEND_WIDTH: u32 = 340;

/// A legend in its own area (beside the plot, never over data): one entry a line,
/// a coloured swatch (a line, or a dot when `dot`) and the label.
fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    path: &Path,
    entries: &[(String, RGBColor, bool)],
) -> Result<()> {
    let style = ("sans-serif", 14).into_font().color(&BLACK);
    for (k, (label, col, dot)) in entries.iter().enumerate() {
        let y = 40 + 24 * k as i32;
        if *dot {
            area.draw(&Circle::new((22, y), 4, col.filled())).map_err(|e| plot_err(path, e))?;
        } else {
            area.draw(&Rectangle::new([(10, y - 2), (34, y + 2)], col.filled()))
                .map_err(|e| plot_err(path, e))?;
        }
        area.draw(&Text::new(label.clone(), (42, y - 8), style.clone()))
            .map_err(|e| plot_err(path, e))?;
    }
    Ok(())
}

// ---------------------------------------------------------------------------
// Latent trajectories
// ---------------------------------------------------------------------------

/// How a latent trajectory is drawn in the plane.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LatentProjection {
    /// The first two latent dimensions (default).
    #[default]
    First2,
    /// For 3 or more dimensions, an oblique (cabinet) view of the first three:
    /// `(x1 + 0.5 x3 cos 30deg, x2 + 0.5 x3 sin 30deg)`; the first two otherwise.
    Oblique,
}

fn project(latent: &ArrayView2<'_, f64>, projection: LatentProjection) -> Vec<(f64, f64)> {
    let q = latent.ncols();
    latent
        .rows()
        .into_iter()
        .map(|r| {
            let x = r[0];
            let y = if q > 1 { r[1] } else { 0.0 };
            match projection {
                LatentProjection::Oblique if q >= 3 => {
                    let c = 0.5 * std::f64::consts::FRAC_PI_6.cos();
                    let s = 0.5 * std::f64::consts::FRAC_PI_6.sin();
                    (x + c * r[2], y + s * r[2])
                }
                _ => (x, y),
            }
        })
        .collect()
}

fn check_latent(latent: &ArrayView2<'_, f64>, missing: &[bool]) -> Result<()> {
    if latent.ncols() == 0 || latent.nrows() == 0 {
        return Err(Error::Shape {
            what: "latent",
            expected: "N x q with N >= 1, q >= 1".into(),
            got: format!("{}x{}", latent.nrows(), latent.ncols()),
        });
    }
    if missing.len() != latent.nrows() {
        return Err(Error::Shape {
            what: "missing mask",
            expected: format!("{} entries (one per latent point)", latent.nrows()),
            got: missing.len().to_string(),
        });
    }
    check_finite("latent", *latent)
}

fn draw_latent_panel<DB: DrawingBackend>(
    panel: &DrawingArea<DB, plotters::coord::Shift>,
    path: &Path,
    title: &str,
    latent: &ArrayView2<'_, f64>,
    missing: &[bool],
    projection: LatentProjection,
) -> Result<()> {
    let (area, legend) = panel.split_horizontally(panel.dim_in_pixel().0 as i32 - 130);
    let area = &area;
    let legend = &legend;
    let pts = project(latent, projection);
    let (x0, x1) = padded_range(pts.iter().map(|p| p.0), 0.05).unwrap_or((-1.0, 1.0));
    let (y0, y1) = padded_range(pts.iter().map(|p| p.1), 0.05).unwrap_or((-1.0, 1.0));
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(45)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| plot_err(path, e))?;
    let (xd, yd) = match projection {
        LatentProjection::Oblique if latent.ncols() >= 3 => ("x1 (+ x3 oblique)", "x2"),
        _ => ("x1", "x2"),
    };
    chart
        .configure_mesh()
        .x_desc(xd)
        .y_desc(yd)
        .light_line_style(WHITE)
        .draw()
        .map_err(|e| plot_err(path, e))?;
    let line = RGBColor(150, 150, 150);
    chart
        .draw_series(LineSeries::new(pts.iter().copied(), line.stroke_width(1)))
        .map_err(|e| plot_err(path, e))?;
    let obs = color(0, 2);
    chart
        .draw_series(
            pts.iter()
                .zip(missing)
                .filter(|(_, &m)| !m)
                .map(|(p, _)| Circle::new(*p, 2, obs.filled())),
        )
        .map_err(|e| plot_err(path, e))?;
    let mis = color(3, 4);
    chart
        .draw_series(
            pts.iter()
                .zip(missing)
                .filter(|(_, &m)| m)
                .map(|(p, _)| Circle::new(*p, 4, mis.filled())),
        )
        .map_err(|e| plot_err(path, e))?;
    let entries = [("observed".to_string(), obs, true), ("missing".to_string(), mis, true)];
    draw_legend(legend, path, &entries)?;
    Ok(())
}

/// One latent trajectory (`N x q`, drawn in the plane by `projection`) as a line in
/// frame order, observed points small and blue, missing frames' points (mask
/// `true`) large and red: the paper's Fig. 5.
///
/// # Errors
/// [`Error::Shape`] for an empty latent or a mask of the wrong length,
/// [`Error::NonFinite`], [`Error::Plot`] when drawing or writing fails.
pub fn latent_trajectory(
    path: impl AsRef<Path>,
    latent: ArrayView2<'_, f64>,
    missing: &[bool],
    title: &str,
    projection: LatentProjection,
) -> Result<()> {
    latent_trajectories_side_by_side(path, &[(title, latent, missing)], projection)
}

/// Several latent trajectories in panels side by side (e.g. IDRPPO beside
/// IDRNPPO), each `(title, latent N x q, missing mask)`; see [`latent_trajectory`].
///
/// # Errors
/// As [`latent_trajectory`]; [`Error::InvalidParameter`] for no panel.
pub fn latent_trajectories_side_by_side(
    path: impl AsRef<Path>,
    panels: &[(&str, ArrayView2<'_, f64>, &[bool])],
    projection: LatentProjection,
) -> Result<()> {
    let path = path.as_ref();
    if panels.is_empty() {
        return Err(Error::InvalidParameter {
            name: "panels",
            value: "[]".into(),
            reason: "at least one panel is needed",
        });
    }
    for (_, latent, missing) in panels {
        check_latent(latent, missing)?;
    }
    let w = 650 * panels.len() as u32;
    let root = SVGBackend::new(path, (w, 480)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
    let areas = root.split_evenly((1, panels.len()));
    for (area, (title, latent, missing)) in areas.iter().zip(panels) {
        draw_latent_panel(area, path, title, latent, missing, projection)?;
    }
    root.present().map_err(|e| plot_err(path, e))
}

// ---------------------------------------------------------------------------
// Stick figures
// ---------------------------------------------------------------------------

/// The plane in which stick figures are drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StickView {
    /// Axis drawn horizontally (0 = x, 2 = z). Default 0.
    pub horizontal: usize,
    /// Axis drawn vertically. Default 1 (Y up, as in CMU data).
    pub vertical: usize,
    /// If set, each frame is shifted horizontally so this joint (normally the root,
    /// 0) sits at the centre of its cell, so that frames line up whatever the
    /// travel; if `None`, the frames keep their horizontal coordinates relative to
    /// the first frame of their row. Default `Some(0)`.
    pub center_joint: Option<usize>,
}

impl Default for StickView {
    fn default() -> Self {
        Self { horizontal: 0, vertical: 1, center_joint: Some(0) }
    }
}

/// The checks of [`stick_figure_strip`]'s inputs.
fn check_stick_rows(
    rows: &[(&str, ArrayView3<'_, f64>)],
    bones: &[(usize, usize)],
    view: StickView,
) -> Result<()> {
    if rows.is_empty() {
        return Err(Error::InvalidParameter {
            name: "rows",
            value: "[]".into(),
            reason: "at least one row of frames is needed",
        });
    }
    let (h, v) = (view.horizontal, view.vertical);
    if h > 2 || v > 2 || h == v {
        return Err(Error::InvalidParameter {
            name: "view",
            value: format!("horizontal {h}, vertical {v}"),
            reason: "axes must be two different indices among 0, 1, 2",
        });
    }
    let joints = rows[0].1.dim().1;
    for (_, fr) in rows {
        let (n, j, c) = fr.dim();
        if c != 3 || n == 0 || j != joints || j == 0 {
            return Err(Error::Shape {
                what: "stick figure row",
                expected: format!("frames x {joints} x 3 with at least one frame and joint"),
                got: format!("{n}x{j}x{c}"),
            });
        }
        for ((row, col, _), x) in fr.indexed_iter() {
            if !x.is_finite() {
                return Err(Error::NonFinite { what: "stick figure frames", row, col });
            }
        }
    }
    for &(a, b) in bones {
        if a >= joints || b >= joints {
            return Err(Error::InvalidParameter {
                name: "bones",
                value: format!("({a}, {b})"),
                reason: "joint index out of range",
            });
        }
    }
    if let Some(cj) = view.center_joint {
        if cj >= joints {
            return Err(Error::InvalidParameter {
                name: "center_joint",
                value: cj.to_string(),
                reason: "joint index out of range",
            });
        }
    }
    Ok(())
}

/// Stick figures in rows (Figs. 3-4: generated frames beside true ones): each row
/// is `(label, frames x joints x 3)`, its frames drawn left to right in the side
/// view `view`, bones `(a, b)` as lines between joints, all rows at one common
/// scale. Pass a strided view (e.g. every 5th frame) to choose the frames shown.
///
/// # Errors
/// [`Error::Shape`] unless each row is `frames x joints x 3` with the same joint
/// count and at least one frame; [`Error::InvalidParameter`] for no rows, a bad
/// axis or joint index; [`Error::NonFinite`]; [`Error::Plot`].
pub fn stick_figure_strip(
    path: impl AsRef<Path>,
    rows: &[(&str, ArrayView3<'_, f64>)],
    bones: &[(usize, usize)],
    view: StickView,
) -> Result<()> {
    let path = path.as_ref();
    check_stick_rows(rows, bones, view)?;
    let (h, v) = (view.horizontal, view.vertical);
    let joints = rows[0].1.dim().1;
    // Horizontal reference of each frame and the common extents.
    let offset = |fr: &ArrayView3<'_, f64>, t: usize| match view.center_joint {
        Some(cj) => fr[[t, cj, h]],
        None => fr[[0, 0, h]],
    };
    let mut hlo = f64::INFINITY;
    let mut hhi = f64::NEG_INFINITY;
    let mut vlo = f64::INFINITY;
    let mut vhi = f64::NEG_INFINITY;
    for (_, fr) in rows {
        for t in 0..fr.dim().0 {
            let o = offset(fr, t);
            for k in 0..joints {
                hlo = hlo.min(fr[[t, k, h]] - o);
                hhi = hhi.max(fr[[t, k, h]] - o);
                vlo = vlo.min(fr[[t, k, v]]);
                vhi = vhi.max(fr[[t, k, v]]);
            }
        }
    }
    let vspan = (vhi - vlo).max(1e-9);
    let hspan = (hhi - hlo).max(1e-9);
    let spacing = (1.15 * hspan).max(0.45 * vspan);
    let (vlo, vhi) = (vlo - 0.05 * vspan, vhi + 0.05 * vspan);
    let cols = rows.iter().map(|(_, f)| f.dim().0).max().unwrap_or(1);
    let cell_px = 90.0_f64;
    let px_per_unit = cell_px / spacing;
    let plot_h = ((vhi - vlo) * px_per_unit).clamp(60.0, 400.0);
    let row_h = plot_h as u32 + 40;
    let width = (cols as f64 * cell_px) as u32 + 40;
    let root =
        SVGBackend::new(path, (width.max(200), row_h * rows.len() as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
    let areas = root.split_evenly((rows.len(), 1));
    for (ri, (area, (label, fr))) in areas.iter().zip(rows).enumerate() {
        let x_lo = hlo.min(-0.5 * spacing);
        let x_hi = (cols as f64 - 1.0) * spacing + hhi.max(0.5 * spacing);
        let mut chart = ChartBuilder::on(area)
            .caption(*label, ("sans-serif", 16))
            .margin(5)
            .build_cartesian_2d(x_lo..x_hi, vlo..vhi)
            .map_err(|e| plot_err(path, e))?;
        let col = color(ri, rows.len());
        for t in 0..fr.dim().0 {
            let dx = t as f64 * spacing - offset(fr, t);
            let p = |k: usize| (fr[[t, k, h]] + dx, fr[[t, k, v]]);
            chart
                .draw_series(
                    bones
                        .iter()
                        .map(|&(a, b)| PathElement::new(vec![p(a), p(b)], col.stroke_width(2))),
                )
                .map_err(|e| plot_err(path, e))?;
            chart
                .draw_series((0..joints).map(|k| Circle::new(p(k), 2, BLACK.filled())))
                .map_err(|e| plot_err(path, e))?;
        }
    }
    root.present().map_err(|e| plot_err(path, e))
}

// ---------------------------------------------------------------------------
// Error curves
// ---------------------------------------------------------------------------

/// Split a series into runs of finite values (a non-finite value leaves a gap).
fn finite_runs(values: &[f64], x: impl Fn(usize) -> f64) -> Vec<Vec<(f64, f64)>> {
    let mut runs = Vec::new();
    let mut cur = Vec::new();
    for (i, &v) in values.iter().enumerate() {
        if v.is_finite() {
            cur.push((x(i), v));
        } else if !cur.is_empty() {
            runs.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        runs.push(cur);
    }
    runs
}

#[allow(clippy::too_many_arguments)]
fn draw_lines<S: AsRef<str>, V: AsRef<[f64]>>(
    path: &Path,
    series: &[(S, V)],
    xs: &dyn Fn(usize) -> f64,
    x_range: (f64, f64),
    title: &str,
    x_label: &str,
    y_label: &str,
    markers: bool,
) -> Result<()> {
    let (y0, y1) = padded_range(series.iter().flat_map(|(_, v)| v.as_ref().iter().copied()), 0.05)
        .ok_or(Error::InvalidParameter {
            name: "series",
            value: "no finite value".into(),
            reason: "nothing to plot",
        })?;
    let y0 = if y0 < 0.0
        && y1 > 0.0
        && series.iter().all(|(_, v)| v.as_ref().iter().all(|x| !x.is_finite() || *x >= 0.0))
    {
        0.0
    } else {
        y0
    };
    let (mut chart, legend) =
        titled_chart(path, title, (x_range.0..x_range.1, y0..y1), (x_label, y_label))?;
    let mut entries = Vec::new();
    for (i, (label, values)) in series.iter().enumerate() {
        let col = color(i, series.len());
        entries.push((label.as_ref().to_string(), col, false));
        for run in finite_runs(values.as_ref(), xs) {
            chart
                .draw_series(LineSeries::new(run.iter().copied(), col.stroke_width(2)))
                .map_err(|e| plot_err(path, e))?;
            if markers {
                chart
                    .draw_series(run.iter().map(|p| Circle::new(*p, 3, col.filled())))
                    .map_err(|e| plot_err(path, e))?;
            }
        }
    }
    draw_legend(&legend, path, &entries)?;
    // every area shares the one backend: presenting any of them writes the file
    legend.present().map_err(|e| plot_err(path, e))
}

/// Per-frame error curves (Fig. 6): one line per `(label, values)`, value `i` at
/// `x = i` (frame index); a non-finite value leaves a gap in its line (e.g. NaN on
/// observed frames to show only the filled ones). An empty `title` draws none.
///
/// # Errors
/// [`Error::InvalidParameter`] when there is no series or no finite value;
/// [`Error::Plot`] when drawing or writing fails.
pub fn error_curves<S: AsRef<str>, V: AsRef<[f64]>>(
    path: impl AsRef<Path>,
    series: &[(S, V)],
    title: &str,
    x_label: &str,
    y_label: &str,
) -> Result<()> {
    let path = path.as_ref();
    if series.is_empty() {
        return Err(Error::InvalidParameter {
            name: "series",
            value: "[]".into(),
            reason: "at least one series is needed",
        });
    }
    let n = series.iter().map(|(_, v)| v.as_ref().len()).max().unwrap_or(0);
    let x_hi = (n.max(2) - 1) as f64;
    draw_lines(path, series, &|i| i as f64, (0.0, x_hi), title, x_label, y_label, false)
}

/// Error against gap length: one line with markers per `(method label, values)`,
/// value `i` plotted at `lengths[i]` (each method needs one value per length; a
/// non-finite value leaves a gap). The x axis is "gap length (frames)".
///
/// # Errors
/// [`Error::Shape`] when a method's value count differs from `lengths.len()`;
/// [`Error::InvalidParameter`] when there is no length, no method or no finite
/// value; [`Error::Plot`] when drawing or writing fails.
pub fn error_vs_length<S: AsRef<str>, V: AsRef<[f64]>>(
    path: impl AsRef<Path>,
    lengths: &[usize],
    methods: &[(S, V)],
    title: &str,
    y_label: &str,
) -> Result<()> {
    let path = path.as_ref();
    if lengths.is_empty() || methods.is_empty() {
        return Err(Error::InvalidParameter {
            name: if lengths.is_empty() { "lengths" } else { "methods" },
            value: "[]".into(),
            reason: "at least one gap length and one method are needed",
        });
    }
    for (_, v) in methods {
        if v.as_ref().len() != lengths.len() {
            return Err(Error::Shape {
                what: "method values (one per gap length)",
                expected: lengths.len().to_string(),
                got: v.as_ref().len().to_string(),
            });
        }
    }
    let (x0, x1) = padded_range(lengths.iter().map(|&l| l as f64), 0.05).unwrap_or((0.0, 1.0));
    draw_lines(
        path,
        methods,
        &|i| lengths[i] as f64,
        (x0, x1),
        title,
        "gap length (frames)",
        y_label,
        true,
    )
}
