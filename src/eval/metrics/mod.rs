//! Error metrics and plausibility measures on joint positions and channel matrices.
//!
//! Joint positions are `frames x joints x 3` arrays (millimetres, world
//! coordinates as produced by forward kinematics). Every function checks shapes
//! ([`Error::Shape`]), finiteness ([`Error::NonFinite`]) and parameters
//! ([`Error::InvalidParameter`]) and never panics on bad input.

use ndarray::{Array1, Array2, Array3, ArrayView1, ArrayView2, ArrayView3, Axis};

use crate::error::{check_finite, Error, Result};

mod band;
mod feet;
pub(crate) use band::band_counts;
#[cfg(feature = "plot")]
pub(crate) use band::z_score;
pub use feet::*;

// ---------------------------------------------------------------------------
// Input checks
// ---------------------------------------------------------------------------

fn shape3(a: &ArrayView3<'_, f64>) -> String {
    let (n, j, c) = a.dim();
    format!("{n}x{j}x{c}")
}

/// Check a `frames x joints x 3` array: last axis 3, all values finite.
fn check_joints(what: &'static str, a: &ArrayView3<'_, f64>) -> Result<()> {
    if a.dim().2 != 3 {
        return Err(Error::Shape { what, expected: "frames x joints x 3".into(), got: shape3(a) });
    }
    for ((row, col, _), v) in a.indexed_iter() {
        if !v.is_finite() {
            return Err(Error::NonFinite { what, row, col });
        }
    }
    Ok(())
}

fn check_same3(what: &'static str, a: &ArrayView3<'_, f64>, b: &ArrayView3<'_, f64>) -> Result<()> {
    if a.dim() != b.dim() {
        return Err(Error::Shape { what, expected: shape3(b), got: shape3(a) });
    }
    Ok(())
}

fn check_mask(what: &'static str, mask: Option<&[bool]>, frames: usize) -> Result<()> {
    if let Some(m) = mask {
        if m.len() != frames {
            return Err(Error::Shape {
                what,
                expected: format!("{frames} mask entries (one per frame)"),
                got: m.len().to_string(),
            });
        }
    }
    Ok(())
}

fn check_positive(name: &'static str, v: f64) -> Result<()> {
    if !(v.is_finite() && v > 0.0) {
        return Err(Error::InvalidParameter {
            name,
            value: v.to_string(),
            reason: "must be finite and positive",
        });
    }
    Ok(())
}

fn check_nonneg(name: &'static str, v: f64) -> Result<()> {
    if !(v.is_finite() && v >= 0.0) {
        return Err(Error::InvalidParameter {
            name,
            value: v.to_string(),
            reason: "must be finite and non-negative",
        });
    }
    Ok(())
}

fn check_joint_index(name: &'static str, idx: usize, joints: usize) -> Result<()> {
    if idx >= joints {
        return Err(Error::InvalidParameter {
            name,
            value: idx.to_string(),
            reason: "joint index out of range",
        });
    }
    Ok(())
}

fn check_axis(axis: usize) -> Result<()> {
    if axis > 2 {
        return Err(Error::InvalidParameter {
            name: "vertical_axis",
            value: axis.to_string(),
            reason: "must be 0, 1 or 2",
        });
    }
    Ok(())
}

/// Mean of the selected entries (all when `mask` is `None`).
fn masked_mean(v: &Array1<f64>, mask: Option<&[bool]>) -> Result<f64> {
    let (sum, n) = match mask {
        None => (v.sum(), v.len()),
        Some(m) => v
            .iter()
            .zip(m)
            .filter(|(_, &keep)| keep)
            .fold((0.0, 0usize), |(s, n), (x, _)| (s + x, n + 1)),
    };
    if n == 0 {
        return Err(Error::TooFewFrames { what: "mean over selected frames", needed: 1, got: 0 });
    }
    Ok(sum / n as f64)
}

fn dist3(a: ArrayView1<'_, f64>, b: ArrayView1<'_, f64>) -> f64 {
    let dx = a[0] - b[0];
    let dy = a[1] - b[1];
    let dz = a[2] - b[2];
    (dx * dx + dy * dy + dz * dz).sqrt()
}

// ---------------------------------------------------------------------------
// Joint-position error
// ---------------------------------------------------------------------------

/// Joint positions relative to a root joint: every joint minus joint `root` of the
/// same frame (so the root itself becomes the origin).
///
/// # Errors
/// [`Error::Shape`] unless `joints` is `frames x joints x 3`, [`Error::NonFinite`],
/// [`Error::InvalidParameter`] when `root` is out of range.
pub fn root_relative(joints: ArrayView3<'_, f64>, root: usize) -> Result<Array3<f64>> {
    check_joints("joints", &joints)?;
    check_joint_index("root", root, joints.dim().1)?;
    Ok(subtract_root(joints, root))
}

/// Every joint minus joint `root` of the same frame, unchecked (`root` must be in
/// range): the arithmetic behind [`root_relative`] and `motion::fk::root_relative`.
pub(crate) fn subtract_root(joints: ArrayView3<'_, f64>, root: usize) -> Array3<f64> {
    let mut out = joints.to_owned();
    for mut frame in out.axis_iter_mut(Axis(0)) {
        let r = frame.row(root).to_owned();
        for mut j in frame.axis_iter_mut(Axis(0)) {
            j -= &r;
        }
    }
    out
}

/// Per-frame joint-position error (HumanEva style): for each frame, the mean over
/// joints of the Euclidean distance between predicted and true positions (the
/// units of the input, normally mm). World coordinates, no alignment.
///
/// # Errors
/// [`Error::Shape`] when the arrays are not `frames x joints x 3` of the same size,
/// [`Error::TooFewFrames`] when there are no joints, [`Error::NonFinite`].
pub fn per_frame_joint_error(
    pred: ArrayView3<'_, f64>,
    truth: ArrayView3<'_, f64>,
) -> Result<Array1<f64>> {
    check_joints("pred", &pred)?;
    check_joints("truth", &truth)?;
    check_same3("pred (same shape as truth)", &pred, &truth)?;
    let (n, j, _) = pred.dim();
    if j == 0 {
        return Err(Error::TooFewFrames {
            what: "joint-position error (joints)",
            needed: 1,
            got: 0,
        });
    }
    let mut out = Array1::zeros(n);
    for (t, e) in out.iter_mut().enumerate() {
        let p = pred.index_axis(Axis(0), t);
        let q = truth.index_axis(Axis(0), t);
        let s: f64 = (0..j).map(|k| dist3(p.row(k), q.row(k))).sum();
        *e = s / j as f64;
    }
    Ok(out)
}

/// Sequence joint-position error: the mean of [`per_frame_joint_error`] over the
/// frames selected by `frames` (`true` = include; `None` = all frames). For gap
/// filling pass the missing-frame mask to score the filled frames only.
///
/// # Errors
/// As [`per_frame_joint_error`]; [`Error::Shape`] when the mask length differs from
/// the frame count, [`Error::TooFewFrames`] when no frame is selected.
pub fn mean_joint_error(
    pred: ArrayView3<'_, f64>,
    truth: ArrayView3<'_, f64>,
    frames: Option<&[bool]>,
) -> Result<f64> {
    check_mask("frames mask", frames, pred.dim().0)?;
    let e = per_frame_joint_error(pred, truth)?;
    masked_mean(&e, frames)
}

/// Per-frame root-relative joint-position error (MPJPE, Human3.6M protocol 1):
/// [`per_frame_joint_error`] after subtracting joint `root` (normally 0) of each
/// frame from every joint of that frame, in both prediction and truth.
///
/// # Errors
/// As [`per_frame_joint_error`]; [`Error::InvalidParameter`] when `root` is out of range.
pub fn per_frame_joint_error_root_relative(
    pred: ArrayView3<'_, f64>,
    truth: ArrayView3<'_, f64>,
    root: usize,
) -> Result<Array1<f64>> {
    check_joints("pred", &pred)?;
    check_joints("truth", &truth)?;
    check_same3("pred (same shape as truth)", &pred, &truth)?;
    let p = root_relative(pred, root)?;
    let q = root_relative(truth, root)?;
    per_frame_joint_error(p.view(), q.view())
}

/// Mean root-relative joint-position error (MPJPE protocol 1) over the selected
/// frames (`true` = include; `None` = all).
///
/// # Errors
/// As [`per_frame_joint_error_root_relative`] and [`mean_joint_error`].
pub fn mean_joint_error_root_relative(
    pred: ArrayView3<'_, f64>,
    truth: ArrayView3<'_, f64>,
    root: usize,
    frames: Option<&[bool]>,
) -> Result<f64> {
    check_mask("frames mask", frames, pred.dim().0)?;
    let e = per_frame_joint_error_root_relative(pred, truth, root)?;
    masked_mean(&e, frames)
}

/// Summary statistics of a set of errors (per frame, per gap, per pair...).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorSummary {
    /// Number of values.
    pub n: usize,
    /// Arithmetic mean.
    pub mean: f64,
    /// Median (mean of the two middle values for an even count).
    pub median: f64,
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
    /// Sample standard deviation (n - 1 in the denominator; 0 for one value).
    pub std: f64,
}

/// Mean, median, min, max and standard deviation of `values`.
///
/// # Errors
/// [`Error::TooFewFrames`] for an empty slice, [`Error::NonFinite`] for NaN or
/// infinite values (reported at row = index, column 0).
pub fn summarize(values: &[f64]) -> Result<ErrorSummary> {
    if values.is_empty() {
        return Err(Error::TooFewFrames { what: "summary statistics", needed: 1, got: 0 });
    }
    if let Some(row) = values.iter().position(|v| !v.is_finite()) {
        return Err(Error::NonFinite { what: "values", row, col: 0 });
    }
    let n = values.len();
    let mean = values.iter().sum::<f64>() / n as f64;
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let median = if n % 2 == 1 { sorted[n / 2] } else { 0.5 * (sorted[n / 2 - 1] + sorted[n / 2]) };
    let std = if n > 1 {
        (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
    } else {
        0.0
    };
    Ok(ErrorSummary { n, mean, median, min: sorted[0], max: sorted[n - 1], std })
}

// ---------------------------------------------------------------------------
// Channel RMS error
// ---------------------------------------------------------------------------

/// Root-mean-square channel error: `sqrt(mean over selected frames and all
/// channels of (pred - truth)^2)`, in the channels' units (degrees for angle
/// channels, which must be unwrapped consistently: no 360-degree wrapping is done).
/// `frames` selects the frames (`true` = include; `None` = all), e.g. the
/// missing-frame mask of a gap-filling run.
///
/// # Errors
/// [`Error::Shape`] when the matrices differ in shape or the mask length differs
/// from the frame count, [`Error::TooFewFrames`] when no frame or no channel is
/// selected, [`Error::NonFinite`].
pub fn channel_rms(
    pred: ArrayView2<'_, f64>,
    truth: ArrayView2<'_, f64>,
    frames: Option<&[bool]>,
) -> Result<f64> {
    if pred.dim() != truth.dim() {
        return Err(Error::Shape {
            what: "pred (same shape as truth)",
            expected: format!("{}x{}", truth.nrows(), truth.ncols()),
            got: format!("{}x{}", pred.nrows(), pred.ncols()),
        });
    }
    check_finite("pred", pred)?;
    check_finite("truth", truth)?;
    check_mask("frames mask", frames, pred.nrows())?;
    let mut sum = 0.0;
    let mut count = 0usize;
    for (t, (p, q)) in pred.outer_iter().zip(truth.outer_iter()).enumerate() {
        if frames.is_some_and(|m| !m[t]) {
            continue;
        }
        sum += p.iter().zip(q.iter()).map(|(a, b)| (a - b).powi(2)).sum::<f64>();
        count += p.len();
    }
    if count == 0 {
        return Err(Error::TooFewFrames {
            what: "channel RMS (selected frames x channels)",
            needed: 1,
            got: 0,
        });
    }
    Ok((sum / count as f64).sqrt())
}

// ---------------------------------------------------------------------------
// Duplicate frames
// ---------------------------------------------------------------------------

/// How the movement between two consecutive frames is measured for
/// [`duplicate_frames`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Displacement {
    /// The largest displacement over joints (channels): a frame counts as a
    /// duplicate only if no joint moved more than epsilon. The default; the
    /// stricter test of a freeze.
    #[default]
    MaxJoint,
    /// The mean displacement over joints (channels).
    MeanJoint,
}

/// Duplicate (frozen) frames of a motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DuplicateStats {
    /// Number of consecutive-frame pairs (transitions) whose movement is below epsilon.
    pub duplicates: usize,
    /// `duplicates / (frames - 1)`: the share of transitions that are frozen.
    pub rate: f64,
    /// Length, in frames, of the longest run of frames with (nearly) the same pose:
    /// `k + 1` for `k` consecutive frozen transitions, 0 when there is none.
    pub longest_run: usize,
}

fn duplicate_stats(moves: &[f64], eps: f64) -> DuplicateStats {
    let mut duplicates = 0;
    let mut run = 0;
    let mut longest = 0;
    for &m in moves {
        if m < eps {
            duplicates += 1;
            run += 1;
            longest = longest.max(run);
        } else {
            run = 0;
        }
    }
    DuplicateStats {
        duplicates,
        rate: duplicates as f64 / moves.len() as f64,
        longest_run: if longest > 0 { longest + 1 } else { 0 },
    }
}

fn aggregate(values: impl Iterator<Item = f64>, how: Displacement) -> f64 {
    match how {
        Displacement::MaxJoint => values.fold(0.0, f64::max),
        Displacement::MeanJoint => {
            let (s, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
            if n == 0 {
                0.0
            } else {
                s / n as f64
            }
        }
    }
}

/// Duplicate-frame rate of joint positions: a transition `t -> t+1` is frozen when
/// the Euclidean displacement of the joints (their maximum or mean, see
/// [`Displacement`]) is below `eps` (same units as the positions, e.g. 1e-3 mm or
/// 0.1 mm). Exposes generated motion that stalls on one pose.
///
/// # Errors
/// [`Error::Shape`], [`Error::NonFinite`], [`Error::TooFewFrames`] for fewer than 2
/// frames, [`Error::InvalidParameter`] unless `eps` is finite and positive.
pub fn duplicate_frames(
    joints: ArrayView3<'_, f64>,
    eps: f64,
    how: Displacement,
) -> Result<DuplicateStats> {
    check_joints("joints", &joints)?;
    check_positive("eps", eps)?;
    let (n, j, _) = joints.dim();
    if n < 2 {
        return Err(Error::TooFewFrames { what: "duplicate-frame rate", needed: 2, got: n });
    }
    let moves: Vec<f64> = (0..n - 1)
        .map(|t| {
            let a = joints.index_axis(Axis(0), t);
            let b = joints.index_axis(Axis(0), t + 1);
            aggregate((0..j).map(|k| dist3(a.row(k), b.row(k))), how)
        })
        .collect();
    Ok(duplicate_stats(&moves, eps))
}

/// Duplicate-frame rate on a channel matrix (`frames x channels`): as
/// [`duplicate_frames`], with the displacement of a channel being the absolute
/// change of its value (maximum or mean over channels).
///
/// # Errors
/// As [`duplicate_frames`].
pub fn duplicate_frames_channels(
    y: ArrayView2<'_, f64>,
    eps: f64,
    how: Displacement,
) -> Result<DuplicateStats> {
    check_finite("y", y)?;
    check_positive("eps", eps)?;
    let n = y.nrows();
    if n < 2 {
        return Err(Error::TooFewFrames { what: "duplicate-frame rate", needed: 2, got: n });
    }
    let moves: Vec<f64> = (0..n - 1)
        .map(|t| {
            let a = y.row(t);
            let b = y.row(t + 1);
            aggregate(a.iter().zip(b.iter()).map(|(p, q)| (p - q).abs()), how)
        })
        .collect();
    Ok(duplicate_stats(&moves, eps))
}

// ---------------------------------------------------------------------------
// Jerk
// ---------------------------------------------------------------------------

/// Per-frame jerk magnitude: for `t = 0..frames-3`, the mean over joints of
/// `|p[t+3] - 3 p[t+2] + 3 p[t+1] - p[t]| * fps^3` (third finite difference; units
/// of the positions per s^3, e.g. mm/s^3). Returns `frames - 3` values.
///
/// # Errors
/// [`Error::Shape`], [`Error::NonFinite`], [`Error::TooFewFrames`] for fewer than 4
/// frames, [`Error::InvalidParameter`] unless `fps` is finite and positive.
pub fn jerk_per_frame(joints: ArrayView3<'_, f64>, fps: f64) -> Result<Array1<f64>> {
    check_joints("joints", &joints)?;
    check_positive("fps", fps)?;
    let (n, j, _) = joints.dim();
    if n < 4 {
        return Err(Error::TooFewFrames { what: "jerk (third difference)", needed: 4, got: n });
    }
    if j == 0 {
        return Err(Error::TooFewFrames { what: "jerk (joints)", needed: 1, got: 0 });
    }
    let f3 = fps * fps * fps;
    let mut out = Array1::zeros(n - 3);
    for (t, o) in out.iter_mut().enumerate() {
        let mut s = 0.0;
        for k in 0..j {
            let mut sq = 0.0;
            for c in 0..3 {
                let d = joints[[t + 3, k, c]] - 3.0 * joints[[t + 2, k, c]]
                    + 3.0 * joints[[t + 1, k, c]]
                    - joints[[t, k, c]];
                sq += d * d;
            }
            s += sq.sqrt();
        }
        *o = s / j as f64 * f3;
    }
    Ok(out)
}

/// Mean jerk magnitude over frames and joints (see [`jerk_per_frame`]).
///
/// # Errors
/// As [`jerk_per_frame`].
pub fn mean_jerk(joints: ArrayView3<'_, f64>, fps: f64) -> Result<f64> {
    let j = jerk_per_frame(joints, fps)?;
    Ok(j.sum() / j.len() as f64)
}

/// Jerk ratio: `mean_jerk(motion, fps) / mean_jerk(reference, reference_fps)`,
/// the reference being real motion of the same kind (1 = as smooth as real
/// motion; much above 1 = jittery; much below 1 = oversmoothed or frozen).
///
/// # Errors
/// As [`jerk_per_frame`]; [`Error::InvalidParameter`] when the reference has zero
/// jerk (the ratio is undefined).
pub fn jerk_ratio(
    motion: ArrayView3<'_, f64>,
    fps: f64,
    reference: ArrayView3<'_, f64>,
    reference_fps: f64,
) -> Result<f64> {
    let a = mean_jerk(motion, fps)?;
    let b = mean_jerk(reference, reference_fps)?;
    if b <= 0.0 {
        return Err(Error::InvalidParameter {
            name: "reference",
            value: b.to_string(),
            reason: "reference motion has zero jerk; the ratio is undefined",
        });
    }
    Ok(a / b)
}

// ---------------------------------------------------------------------------
// Bone lengths
// ---------------------------------------------------------------------------

fn check_bones(bones: &[(usize, usize)], joints: usize) -> Result<()> {
    for &(a, b) in bones {
        check_joint_index("bone joint", a, joints)?;
        check_joint_index("bone joint", b, joints)?;
    }
    Ok(())
}

/// Bone lengths per frame: `frames x bones`, bone `(a, b)` being the distance
/// between joints `a` and `b`.
///
/// # Errors
/// [`Error::Shape`], [`Error::NonFinite`], [`Error::InvalidParameter`] for a joint
/// index out of range.
pub fn bone_lengths(joints: ArrayView3<'_, f64>, bones: &[(usize, usize)]) -> Result<Array2<f64>> {
    check_joints("joints", &joints)?;
    check_bones(bones, joints.dim().1)?;
    let n = joints.dim().0;
    let mut out = Array2::zeros((n, bones.len()));
    for t in 0..n {
        let f = joints.index_axis(Axis(0), t);
        for (i, &(a, b)) in bones.iter().enumerate() {
            out[[t, i]] = dist3(f.row(a), f.row(b));
        }
    }
    Ok(out)
}

/// Bone-length drift: the largest, over bones, of (longest - shortest) length over
/// the frames. Exactly 0 (up to rounding) for forward kinematics from angles: a
/// check that positions come from a rigid skeleton. 0 for no bones or no frames.
///
/// # Errors
/// As [`bone_lengths`].
pub fn bone_length_drift(joints: ArrayView3<'_, f64>, bones: &[(usize, usize)]) -> Result<f64> {
    let l = bone_lengths(joints, bones)?;
    let mut drift: f64 = 0.0;
    for col in l.columns() {
        let lo = col.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = col.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if hi >= lo {
            drift = drift.max(hi - lo);
        }
    }
    Ok(drift)
}
