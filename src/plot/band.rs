//! One channel of a gap fill with its uncertainty: the observed frames, the filled
//! values with their 68 % and 95 % bands (`Filled::sd`), and, in an evaluation, the
//! hidden truth, so a reader sees at a glance whether the band holds the truth.

use std::ops::Range;
use std::path::Path;

use plotters::prelude::*;

use super::{color, draw_legend, padded_range, plot_err, titled_chart};
use crate::error::{Error, Result};

/// One channel over a run of frames, for [`fill_band`]: every slice has one value per
/// frame.
#[derive(Debug, Clone, Copy)]
pub struct BandChannel<'a> {
    /// The frame number of the first value (the x axis counts from it).
    pub first_frame: usize,
    /// The true values: the observed ones, and inside the gap the hidden truth (drawn
    /// as a line there; pass the filled values again when there is no truth).
    pub truth: &'a [f64],
    /// The filled values (drawn on the missing frames only).
    pub filled: &'a [f64],
    /// The predictive standard deviation of each filled value (read on missing frames).
    pub sd: &'a [f64],
    /// `true` where the channel was missing.
    pub missing: &'a [bool],
}

impl BandChannel<'_> {
    /// Equal lengths (at least 2 frames), a missing frame, finite values, sd >= 0.
    fn check(&self) -> Result<()> {
        let n = self.missing.len();
        for (what, len) in [
            ("band truth", self.truth.len()),
            ("band filled", self.filled.len()),
            ("band sd", self.sd.len()),
        ] {
            if len != n || n < 2 {
                return Err(Error::Shape {
                    what,
                    expected: format!("{n} values (one per frame of the mask, at least 2)"),
                    got: len.to_string(),
                });
            }
        }
        if !self.missing.iter().any(|&m| m) {
            return Err(Error::InvalidParameter {
                name: "band missing",
                value: "no missing frame".into(),
                reason: "the band is drawn over missing frames: mark at least one",
            });
        }
        for (what, values) in [("band truth", self.truth), ("band filled", self.filled)] {
            if let Some(row) = values.iter().position(|v| !v.is_finite()) {
                return Err(Error::NonFinite { what, row, col: 0 });
            }
        }
        if let Some(row) = self.sd.iter().position(|v| !(v.is_finite() && *v >= 0.0)) {
            return Err(Error::NonFinite { what: "band sd (finite and >= 0)", row, col: 0 });
        }
        Ok(())
    }
}

/// The two-sided band `filled +- z sd` over `run`, as a closed polygon.
fn band_polygon(channel: &BandChannel<'_>, run: &Range<usize>, z: f64) -> Vec<(f64, f64)> {
    let x = |t: usize| (channel.first_frame + t) as f64;
    let upper = run.clone().map(|t| (x(t), channel.filled[t] + z * channel.sd[t]));
    let lower = run.clone().rev().map(|t| (x(t), channel.filled[t] - z * channel.sd[t]));
    upper.chain(lower).collect()
}

/// `col` at opacity `alpha` over white: the colour a band shows, for its legend swatch.
fn over_white(col: RGBColor, alpha: f64) -> RGBColor {
    let mix = |c: u8| (alpha * c as f64 + (1.0 - alpha) * 255.0).round() as u8;
    RGBColor(mix(col.0), mix(col.1), mix(col.2))
}

/// One channel of a fill (x: frame number): the observed values as dots, over each
/// missing run the 95 % band (filled +- 1.96 sd, light), the 68 % band (+- 1 sd,
/// darker), the filled values as a line and the truth as a dark line; a legend beside
/// the plot. An empty `title` draws none.
///
/// # Errors
/// [`Error::Shape`] unless every slice has one value per frame (at least 2),
/// [`Error::InvalidParameter`] without a missing frame, [`Error::NonFinite`] for a
/// non-finite value or a negative sd, [`Error::Plot`] when drawing or writing fails.
pub fn fill_band(
    path: impl AsRef<Path>,
    channel: BandChannel<'_>,
    title: &str,
    y_label: &str,
) -> Result<()> {
    let path = path.as_ref();
    channel.check()?;
    let n = channel.missing.len();
    let x = |t: usize| (channel.first_frame + t) as f64;
    let gaps = crate::fill::true_runs(channel.missing);
    let extremes = gaps.iter().flat_map(|r| band_polygon(&channel, r, 1.96)).map(|p| p.1);
    let (y0, y1) =
        padded_range(channel.truth.iter().copied().chain(extremes), 0.05).unwrap_or((-1.0, 1.0));
    let (mut chart, legend) =
        titled_chart(path, title, (x(0)..x(n - 1), y0..y1), ("frame", y_label))?;
    let (observed, filled) = (color(0, 4), color(1, 4));
    let truth = RGBColor(70, 70, 70);
    for run in &gaps {
        for (z, alpha) in [(1.96, 0.2), (1.0, 0.4)] {
            chart
                .draw_series(std::iter::once(Polygon::new(
                    band_polygon(&channel, run, z),
                    filled.mix(alpha).filled(),
                )))
                .map_err(|e| plot_err(path, e))?;
        }
        // the lines reach the observed frames on each side where there is one
        let lo = run.start.saturating_sub(1);
        let hi = (run.end + 1).min(n);
        for (values, col) in [(channel.truth, truth), (channel.filled, filled)] {
            let pts = (lo..hi).map(|t| (x(t), values[t]));
            chart
                .draw_series(LineSeries::new(pts, col.stroke_width(2)))
                .map_err(|e| plot_err(path, e))?;
        }
    }
    let dots = (0..n).filter(|&t| !channel.missing[t]);
    chart
        .draw_series(dots.map(|t| Circle::new((x(t), channel.truth[t]), 2, observed.filled())))
        .map_err(|e| plot_err(path, e))?;
    let entries = [
        ("observed".to_string(), observed, true),
        ("truth (hidden from the fill)".to_string(), truth, false),
        ("filled".to_string(), filled, false),
        ("68 % band (1 sd)".to_string(), over_white(filled, 0.4 + 0.2 * 0.6), false),
        ("95 % band (1.96 sd)".to_string(), over_white(filled, 0.2), false),
    ];
    draw_legend(&legend, path, &entries)?;
    // every area shares the one backend: presenting any of them writes the file
    legend.present().map_err(|e| plot_err(path, e))
}
