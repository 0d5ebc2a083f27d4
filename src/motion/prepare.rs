//! Preparing motion for learning, each step with its inverse where one exists.
//!
//! * [`drop_constant_channels`] / [`ChannelSelection::restore`]: remove channels that do
//!   not vary (CMU 35: clavicle `ry`/`rz`, fingers), and put them back.
//! * [`ChannelSelection::from_mask`], [`channels_of_bones`], [`cmu_general_channels`],
//!   [`cmu_right_leg_channels`], [`cmu_upper_body_channels`]: channel masks, including
//!   Lawrence's `generalInd` and the missing-data protocols of the GPmat demos.
//! * [`differentiate_channels`] / [`Differenced::integrate`]: the original GPDM choice of
//!   root translation as frame differences, and back by cumulative sum.
//! * [`unwrap_angles`] (±360° whenever a step exceeds 180°) and [`wrap_angles`].
//! * [`sample_at`], [`resample_to_frames`], [`resample_fps`]: linear or cubic
//!   (natural spline) interpolation at fractional frame times; [`resample_fps`] works on
//!   unwrapped angles.

use ndarray::{Array2, ArrayView2, Axis as NdAxis};

use super::{Motion, MAX_FRAMES};
use crate::error::check_finite;
use crate::{Error, Result};

/// Which channels were kept, and the values of the dropped ones, so data can be restored
/// to the full layout.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(try_from = "SelectionRepr"))]
pub struct ChannelSelection {
    kept: Vec<usize>,
    fill: Vec<f64>,
}

impl ChannelSelection {
    /// Keep the channels where `mask` is true; dropped channels restore to `fill`
    /// (one value per channel of the full layout).
    /// The fill values must be finite.
    pub fn from_mask(mask: &[bool], fill: Vec<f64>) -> Result<ChannelSelection> {
        if mask.len() != fill.len() {
            return Err(Error::Shape {
                what: "channel mask",
                expected: format!("{} entries (one per fill value)", fill.len()),
                got: mask.len().to_string(),
            });
        }
        if let Some(col) = fill.iter().position(|v| !v.is_finite()) {
            return Err(Error::NonFinite { what: "channel fill values", row: 0, col });
        }
        Ok(ChannelSelection { kept: (0..mask.len()).filter(|&i| mask[i]).collect(), fill })
    }
    /// Keep the listed columns (in increasing order); dropped ones restore to `fill`.
    pub fn from_indices(kept: &[usize], fill: Vec<f64>) -> Result<ChannelSelection> {
        let mut mask = vec![false; fill.len()];
        for &k in kept {
            if k >= mask.len() {
                return Err(Error::InvalidParameter {
                    name: "kept channel",
                    value: k.to_string(),
                    reason: "beyond the number of channels",
                });
            }
            mask[k] = true;
        }
        ChannelSelection::from_mask(&mask, fill)
    }
    /// Kept columns of the full layout, in increasing order.
    pub fn kept(&self) -> &[usize] {
        &self.kept
    }
    /// Dropped columns of the full layout.
    pub fn dropped(&self) -> Vec<usize> {
        let mut kept = vec![false; self.fill.len()];
        self.kept.iter().for_each(|&k| kept[k] = true);
        (0..self.fill.len()).filter(|&i| !kept[i]).collect()
    }
    /// Number of channels of the full layout.
    pub fn n_full(&self) -> usize {
        self.fill.len()
    }
    /// Keep only the selected columns of full-layout data.
    pub fn select(&self, full: ArrayView2<'_, f64>) -> Result<Array2<f64>> {
        if full.ncols() != self.fill.len() {
            return Err(Error::Shape {
                what: "full-layout data",
                expected: format!("{} columns", self.fill.len()),
                got: format!("{}x{}", full.nrows(), full.ncols()),
            });
        }
        Ok(full.select(NdAxis(1), &self.kept))
    }
    /// Back to the full layout: kept columns from `reduced`, dropped ones from the fill
    /// values. `reduced` must be finite.
    pub fn restore(&self, reduced: ArrayView2<'_, f64>) -> Result<Array2<f64>> {
        if reduced.ncols() != self.kept.len() {
            return Err(Error::Shape {
                what: "reduced data",
                expected: format!("{} columns", self.kept.len()),
                got: format!("{}x{}", reduced.nrows(), reduced.ncols()),
            });
        }
        check_finite("reduced data", reduced)?;
        let mut out =
            Array2::from_shape_fn((reduced.nrows(), self.fill.len()), |(_, c)| self.fill[c]);
        for (k, &c) in self.kept.iter().enumerate() {
            out.column_mut(c).assign(&reduced.column(k));
        }
        Ok(out)
    }
}

/// The serialised form of a [`ChannelSelection`]; loading checks it like
/// [`ChannelSelection::from_indices`] (kept columns increasing and in range, fill finite).
#[cfg(feature = "serde")]
#[derive(serde::Deserialize)]
struct SelectionRepr {
    kept: Vec<usize>,
    fill: Vec<f64>,
}

#[cfg(feature = "serde")]
impl TryFrom<SelectionRepr> for ChannelSelection {
    type Error = Error;
    fn try_from(r: SelectionRepr) -> Result<ChannelSelection> {
        if r.kept.windows(2).any(|w| w[0] >= w[1]) {
            return Err(Error::InvalidParameter {
                name: "kept channel",
                value: format!("{:?}", r.kept),
                reason: "must be strictly increasing",
            });
        }
        ChannelSelection::from_indices(&r.kept, r.fill)
    }
}

/// Drop channels whose range (max − min) is at most `tolerance`. Returns the reduced data
/// and the selection that restores it (dropped channels come back as their first value).
/// `data` must be finite and `tolerance` finite and not negative.
pub fn drop_constant_channels(
    data: ArrayView2<'_, f64>,
    tolerance: f64,
) -> Result<(Array2<f64>, ChannelSelection)> {
    if data.nrows() == 0 {
        return Err(Error::TooFewFrames { what: "drop_constant_channels", needed: 1, got: 0 });
    }
    check_tolerance(tolerance)?;
    check_finite("drop_constant_channels data", data)?;
    let mut mask = Vec::with_capacity(data.ncols());
    let mut fill = Vec::with_capacity(data.ncols());
    for col in data.columns() {
        let (lo, hi) =
            col.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| (l.min(v), h.max(v)));
        mask.push(hi - lo > tolerance);
        fill.push(col[0]);
    }
    let sel = ChannelSelection::from_mask(&mask, fill)?;
    Ok((sel.select(data)?, sel))
}

/// Columns of the named bones (channel names `bone.dof`), in column order.
pub fn channels_of_bones(motion: &Motion, bones: &[&str]) -> Vec<usize> {
    motion
        .channel_names()
        .iter()
        .enumerate()
        .filter(|(_, n)| {
            let bone = n.rsplit_once('.').map(|(b, _)| b).unwrap_or(n);
            bones.contains(&bone)
        })
        .map(|(i, _)| i)
        .collect()
}

fn one_based_ranges(ranges: &[(usize, usize)]) -> Vec<usize> {
    ranges.iter().flat_map(|&(a, b)| (a - 1)..b).collect()
}

/// Lawrence's `generalInd = [7:38 41:47 49:50 53:59 61:62]` as 0-based columns of the
/// 62-channel CMU layout: everything but the root and the clavicle and finger channels.
pub fn cmu_general_channels() -> Vec<usize> {
    one_based_ranges(&[(7, 38), (41, 47), (49, 50), (53, 59), (61, 62)])
}

/// The right-leg channels (rfemur, rtibia, rfoot, rtoes), 0-based columns 13..=19 of the
/// 62-channel CMU layout (the GPmat missing-data protocol).
pub fn cmu_right_leg_channels() -> Vec<usize> {
    one_based_ranges(&[(14, 20)])
}

/// The upper-body channels (thorax, neck, head, both arms without clavicles and fingers),
/// 0-based, of the 62-channel CMU layout (the GPmat missing-data protocol).
pub fn cmu_upper_body_channels() -> Vec<usize> {
    one_based_ranges(&[(27, 38), (41, 47), (49, 50), (53, 59), (61, 62)])
}

/// Columns replaced by frame differences, with the first frame's values to undo it.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Differenced {
    /// The differenced columns.
    pub columns: Vec<usize>,
    /// Their values in frame 0.
    pub initial: Vec<f64>,
}

impl Differenced {
    /// Undo [`differentiate_channels`]: cumulative sums starting from the initial values.
    pub fn integrate(&self, data: ArrayView2<'_, f64>) -> Result<Array2<f64>> {
        check_columns(data, &self.columns)?;
        if self.initial.len() != self.columns.len() {
            return Err(Error::Shape {
                what: "Differenced::initial",
                expected: format!("{} values (one per column)", self.columns.len()),
                got: self.initial.len().to_string(),
            });
        }
        if let Some(col) = self.initial.iter().position(|v| !v.is_finite()) {
            return Err(Error::NonFinite { what: "Differenced::initial", row: 0, col });
        }
        let mut out = data.to_owned();
        for (&c, &x0) in self.columns.iter().zip(&self.initial) {
            let mut acc = x0;
            for t in 0..out.nrows() {
                if t > 0 {
                    acc += data[[t, c]];
                }
                out[[t, c]] = acc;
            }
        }
        check_finite("integrated differences (values too large)", out.view())?;
        Ok(out)
    }
}

/// A tolerance: finite and not negative.
pub(crate) fn check_tolerance(tolerance: f64) -> Result<()> {
    if tolerance.is_finite() && tolerance >= 0.0 {
        return Ok(());
    }
    Err(Error::InvalidParameter {
        name: "tolerance",
        value: tolerance.to_string(),
        reason: "must be finite and not negative",
    })
}

/// Columns in range, and the data finite.
fn check_columns(data: ArrayView2<'_, f64>, cols: &[usize]) -> Result<()> {
    check_finite("motion data", data)?;
    if let Some(&c) = cols.iter().find(|&&c| c >= data.ncols()) {
        return Err(Error::InvalidParameter {
            name: "column",
            value: c.to_string(),
            reason: "beyond the number of channels",
        });
    }
    Ok(())
}

/// Replace columns by frame differences: row t holds `x[t] − x[t−1]`, row 0 holds 0. The
/// original GPDM preparation uses this for the root's horizontal translation (CMU: TX,
/// TZ, columns 0 and 2).
pub fn differentiate_channels(
    data: ArrayView2<'_, f64>,
    columns: &[usize],
) -> Result<(Array2<f64>, Differenced)> {
    check_columns(data, columns)?;
    let mut out = data.to_owned();
    let mut initial = Vec::with_capacity(columns.len());
    for &c in columns {
        initial.push(if data.nrows() > 0 { data[[0, c]] } else { 0.0 });
        for t in 0..data.nrows() {
            out[[t, c]] = if t == 0 { 0.0 } else { data[[t, c]] - data[[t - 1, c]] };
        }
    }
    check_finite("frame differences (values too large)", out.view())?;
    Ok((out, Differenced { columns: columns.to_vec(), initial }))
}

/// Unwrap angle columns in place (degrees): add or subtract 360° whenever a column jumps
/// by more than 180° between frames (GPmat `smoothAngleChannels`).
pub fn unwrap_angles(data: &mut Array2<f64>, columns: &[usize]) -> Result<()> {
    check_columns(data.view(), columns)?;
    let mut out = data.clone();
    for &c in columns {
        let mut offset = 0.0;
        let mut prev_raw = None;
        for t in 0..data.nrows() {
            let raw = data[[t, c]];
            if let Some(p) = prev_raw {
                let step: f64 = raw - p;
                if step.abs() > 180.0 {
                    offset -= 360.0 * (step / 360.0).round();
                }
            }
            prev_raw = Some(raw);
            out[[t, c]] = raw + offset;
        }
    }
    check_finite("unwrapped angles (values too large)", out.view())?;
    *data = out;
    Ok(())
}

/// Wrap angle columns into (−180°, 180°].
pub fn wrap_angles(data: &mut Array2<f64>, columns: &[usize]) -> Result<()> {
    check_columns(data.view(), columns)?;
    for &c in columns {
        for t in 0..data.nrows() {
            let v = data[[t, c]];
            let mut w = v - 360.0 * (v / 360.0).round();
            if w <= -180.0 {
                w += 360.0;
            }
            data[[t, c]] = w;
        }
    }
    Ok(())
}

/// Interpolation between frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Interp {
    /// Piecewise linear.
    Linear,
    /// Natural cubic spline through every frame.
    #[default]
    Cubic,
}

/// Values of every column at fractional frame times (0 = first frame). Times must lie in
/// `[0, n_frames − 1]`, at most [`MAX_FRAMES`] of them; `data` must be finite.
pub fn sample_at(data: ArrayView2<'_, f64>, times: &[f64], interp: Interp) -> Result<Array2<f64>> {
    let n = data.nrows();
    if n == 0 {
        return Err(Error::TooFewFrames { what: "sample_at", needed: 1, got: 0 });
    }
    if times.len() > MAX_FRAMES || times.len().checked_mul(data.ncols()).is_none() {
        return Err(Error::InvalidParameter {
            name: "sample times",
            value: times.len().to_string(),
            reason: "more than motion::MAX_FRAMES (10 million) times",
        });
    }
    check_finite("sample_at data", data)?;
    let last = (n - 1) as f64;
    if let Some(&t) = times.iter().find(|t| !(**t >= -1e-9 && **t <= last + 1e-9)) {
        return Err(Error::InvalidParameter {
            name: "sample time",
            value: t.to_string(),
            reason: "must lie between 0 and the last frame",
        });
    }
    let mut out = Array2::<f64>::zeros((times.len(), data.ncols()));
    let knots: Vec<f64> = (0..n).map(|t| t as f64).collect();
    let m2 = match interp {
        Interp::Cubic => crate::numeric::natural_spline_second_derivatives(&knots, data),
        Interp::Linear => Array2::zeros(data.dim()),
    };
    for (c, col) in data.columns().into_iter().enumerate() {
        let y: Vec<f64> = col.to_vec();
        let m: Vec<f64> = m2.column(c).to_vec();
        for (k, &t) in times.iter().enumerate() {
            let t = t.clamp(0.0, last);
            let i = (t.floor() as usize).min(n.saturating_sub(2));
            if n == 1 {
                out[[k, c]] = y[0];
                continue;
            }
            let u = t - i as f64;
            let v = 1.0 - u;
            let lin = v * y[i] + u * y[i + 1];
            out[[k, c]] = lin + ((v * v * v - v) * m[i] + (u * u * u - u) * m[i + 1]) / 6.0;
        }
    }
    check_finite("interpolated values (input values too large)", out.view())?;
    Ok(out)
}

/// A number of output frames: 1 to [`MAX_FRAMES`].
pub(crate) fn check_frame_count(name: &'static str, n: usize) -> Result<()> {
    if (1..=MAX_FRAMES).contains(&n) {
        return Ok(());
    }
    Err(Error::InvalidParameter {
        name,
        value: n.to_string(),
        reason: "must be between 1 and motion::MAX_FRAMES (10 million)",
    })
}

/// Resample to exactly `n` frames (1 to [`MAX_FRAMES`]) spanning the same first and last
/// frame. `data` must be finite.
pub fn resample_to_frames(
    data: ArrayView2<'_, f64>,
    n: usize,
    interp: Interp,
) -> Result<Array2<f64>> {
    check_frame_count("n", n)?;
    let last = data.nrows().saturating_sub(1) as f64;
    let times: Vec<f64> =
        if n == 1 { vec![0.0] } else { (0..n).map(|i| last * i as f64 / (n - 1) as f64).collect() };
    sample_at(data, &times, interp)
}

/// Resample a motion to another frame rate over the same duration (the last sample is at
/// or before the original last frame). Rotation channels are unwrapped first, so the
/// result may hold angles outside ±180°.
pub fn resample_fps(motion: &Motion, fps: f64, interp: Interp) -> Result<Motion> {
    if !(fps.is_finite() && fps > 0.0) {
        return Err(Error::InvalidParameter {
            name: "fps",
            value: fps.to_string(),
            reason: "must be finite and positive",
        });
    }
    let n = motion.n_frames();
    if n == 0 {
        return Err(Error::TooFewFrames { what: "resample_fps", needed: 1, got: 0 });
    }
    let step = motion.fps() / fps;
    let last = (n - 1) as f64;
    let m = (last / step + 1e-9).floor();
    if m.is_nan() || m >= MAX_FRAMES as f64 {
        return Err(Error::InvalidParameter {
            name: "fps",
            value: fps.to_string(),
            reason: "would give more than motion::MAX_FRAMES frames",
        });
    }
    let m = m as usize + 1;
    let times: Vec<f64> = (0..m).map(|i| (i as f64 * step).min(last)).collect();
    let mut data = motion.data().to_owned();
    unwrap_angles(&mut data, &motion.rotation_channels())?;
    let out = sample_at(data.view(), &times, interp)?;
    motion.with_data(out)?.with_fps(fps)
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::array;

    #[test]
    fn selection_round_trip() {
        let d = array![[1.0, 5.0, 2.0], [1.0, 6.0, 2.0], [1.0, 7.0, 2.0]];
        let (r, sel) = drop_constant_channels(d.view(), 1e-12).unwrap();
        assert_eq!(r.ncols(), 1);
        assert_eq!(sel.dropped(), vec![0, 2]);
        assert_eq!(sel.restore(r.view()).unwrap(), d);
    }

    #[test]
    fn differences_round_trip_and_unwrap() {
        let d = array![[1.0, 170.0], [3.0, -175.0], [6.0, -160.0]];
        let (x, info) = differentiate_channels(d.view(), &[0]).unwrap();
        assert_eq!(x.column(0).to_vec(), vec![0.0, 2.0, 3.0]);
        assert_eq!(info.integrate(x.view()).unwrap(), d);
        let mut u = d.clone();
        unwrap_angles(&mut u, &[1]).unwrap();
        assert_eq!(u.column(1).to_vec(), vec![170.0, 185.0, 200.0]);
        wrap_angles(&mut u, &[1]).unwrap();
        assert_eq!(u, d);
    }

    #[test]
    fn cubic_interpolates_knots_and_is_accurate() {
        let y = Array2::from_shape_fn((41, 1), |(i, _)| (i as f64 * 0.2).sin());
        // Away from the ends, where the natural end condition does not hold for a sine.
        let t: Vec<f64> = (40..360).map(|k| k as f64 * 0.1).collect();
        let s = sample_at(y.view(), &t, Interp::Cubic).unwrap();
        for (k, &tk) in t.iter().enumerate() {
            assert!((s[[k, 0]] - (tk * 0.2).sin()).abs() < 2e-4, "t={tk}");
        }
        assert_eq!(cmu_general_channels().len(), 32 + 7 + 2 + 7 + 2);
    }
}
