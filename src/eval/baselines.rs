//! Baselines to run side by side with the model on the same gaps and pairs.
//!
//! Gap filling ([`GapFiller`]): a motion matrix `frames x channels` with whole
//! frames missing (`missing[t] == true`). The values of missing frames are ignored
//! (they may be NaN); observed frames are returned unchanged. Angle channels are
//! assumed already unwrapped (no 360-degree jumps between frames): interpolation is
//! done channel by channel on the raw values.
//!
//! Gaps at the very start or end of the sequence (no observed frame on one side)
//! are filled by every interpolator with a hold of the nearest observed frame
//! (zero-velocity style), since nothing constrains them on that side.
//!
//! Pose transfer ([`PoseMap`]): map type I poses (e.g. walking) to type II poses
//! (e.g. running), fitted on training pairs of frames (row `i` of `train_i` is paired
//! with row `i` of `train_ii`).

use ndarray::{Array1, Array2, ArrayView2, Axis};

use crate::error::{check_finite, Error, Result};
use crate::linalg::{symmetric_eigen_descending, Cholesky};
use crate::numeric::{natural_spline_second_derivatives, pairwise_sq_dists, sq_dist};

// ---------------------------------------------------------------------------
// Gap filling
// ---------------------------------------------------------------------------

/// A gap-filling method, callable like the model: given the motion and its
/// missing-frame mask, return the full motion with the missing frames filled.
pub trait GapFiller {
    /// A short name for tables and plots.
    fn name(&self) -> &str;
    /// Fill the frames with `missing[t] == true`. The result has the shape of `y`;
    /// observed frames are copied unchanged; values in missing frames are ignored.
    ///
    /// # Errors
    /// [`Error::Shape`] when `missing.len() != y.nrows()`, [`Error::InvalidMask`]
    /// when no frame is observed, [`Error::NonFinite`] for a non-finite observed value.
    fn fill(&self, y: ArrayView2<'_, f64>, missing: &[bool]) -> Result<Array2<f64>>;
}

/// Validate the inputs and return the observed frame indices (increasing).
fn observed_frames(y: &ArrayView2<'_, f64>, missing: &[bool]) -> Result<Vec<usize>> {
    if missing.len() != y.nrows() {
        return Err(Error::Shape {
            what: "missing mask",
            expected: format!("{} entries (one per frame)", y.nrows()),
            got: missing.len().to_string(),
        });
    }
    let obs: Vec<usize> = (0..missing.len()).filter(|&t| !missing[t]).collect();
    if obs.is_empty() {
        return Err(Error::InvalidMask(format!(
            "all {} frames are missing: nothing to fill from",
            missing.len()
        )));
    }
    for &t in &obs {
        for (col, v) in y.row(t).iter().enumerate() {
            if !v.is_finite() {
                return Err(Error::NonFinite { what: "observed frame", row: t, col });
            }
        }
    }
    Ok(obs)
}

/// Shared skeleton of the interpolators: copies observed frames, holds the nearest
/// observed frame before the first / after the last observed frame, and calls
/// `interior(out, k, t)` for a missing frame `t` strictly between observed frames
/// `obs[k]` and `obs[k + 1]`.
fn fill_with<F>(y: ArrayView2<'_, f64>, missing: &[bool], mut interior: F) -> Result<Array2<f64>>
where
    F: FnMut(&mut Array2<f64>, &[usize], usize, usize),
{
    let obs = observed_frames(&y, missing)?;
    let n = y.nrows();
    let mut out = y.to_owned();
    let first = obs[0];
    let last = obs[obs.len() - 1];
    for t in 0..first {
        let r = y.row(first);
        out.row_mut(t).assign(&r);
    }
    for t in last + 1..n {
        let r = y.row(last);
        out.row_mut(t).assign(&r);
    }
    let mut k = 0;
    for (t, &is_missing) in missing.iter().enumerate().take(last).skip(first + 1) {
        while obs[k + 1] < t {
            k += 1;
        }
        if is_missing {
            interior(&mut out, &obs, k, t);
        }
    }
    Ok(out)
}

/// Zero velocity: every missing frame holds the last observed frame before it (the
/// first observed frame for a gap at the start).
#[derive(Debug, Clone, Copy, Default)]
pub struct ZeroVelocity;

impl GapFiller for ZeroVelocity {
    fn name(&self) -> &str {
        "zero-velocity"
    }
    fn fill(&self, y: ArrayView2<'_, f64>, missing: &[bool]) -> Result<Array2<f64>> {
        fill_with(y, missing, |out, obs, k, t| {
            let r = out.row(obs[k]).to_owned();
            out.row_mut(t).assign(&r);
        })
    }
}

/// Mean pose: every missing frame is the mean of the observed frames (the trivial
/// baseline).
#[derive(Debug, Clone, Copy, Default)]
pub struct MeanPose;

impl GapFiller for MeanPose {
    fn name(&self) -> &str {
        "mean pose"
    }
    fn fill(&self, y: ArrayView2<'_, f64>, missing: &[bool]) -> Result<Array2<f64>> {
        let obs = observed_frames(&y, missing)?;
        let mut mean = Array1::<f64>::zeros(y.ncols());
        for &t in &obs {
            mean += &y.row(t);
        }
        mean /= obs.len() as f64;
        let mut out = y.to_owned();
        for (t, &m) in missing.iter().enumerate() {
            if m {
                out.row_mut(t).assign(&mean);
            }
        }
        Ok(out)
    }
}

/// Linear interpolation, channel by channel, between the observed frames on each
/// side of a gap (hold at the sequence edges).
#[derive(Debug, Clone, Copy, Default)]
pub struct LinearInterpolation;

impl GapFiller for LinearInterpolation {
    fn name(&self) -> &str {
        "linear"
    }
    fn fill(&self, y: ArrayView2<'_, f64>, missing: &[bool]) -> Result<Array2<f64>> {
        fill_with(y, missing, |out, obs, k, t| {
            let (a, b) = (obs[k], obs[k + 1]);
            let w = (t - a) as f64 / (b - a) as f64;
            for c in 0..out.ncols() {
                out[[t, c]] = (1.0 - w) * out[[a, c]] + w * out[[b, c]];
            }
        })
    }
}

/// Natural cubic spline through all observed frames, channel by channel, with the
/// observed frame indices as (non-uniform) knots and zero second derivative at the
/// first and last observed frame. The result is C2 over the observed span; with two
/// observed frames it is linear interpolation. Hold at the sequence edges.
#[derive(Debug, Clone, Copy, Default)]
pub struct NaturalCubicSpline;

impl GapFiller for NaturalCubicSpline {
    fn name(&self) -> &str {
        "natural cubic spline"
    }
    fn fill(&self, y: ArrayView2<'_, f64>, missing: &[bool]) -> Result<Array2<f64>> {
        let obs = observed_frames(&y, missing)?;
        let x: Vec<f64> = obs.iter().map(|&t| t as f64).collect();
        let vals = y.select(Axis(0), &obs);
        let m2 = natural_spline_second_derivatives(&x, vals.view());
        fill_with(y, missing, |out, obs, k, t| {
            let (a, b) = (obs[k], obs[k + 1]);
            let h = (b - a) as f64;
            let u = (b - t) as f64; // distance to the right knot
            let v = (t - a) as f64; // distance to the left knot
            for c in 0..out.ncols() {
                let (ya, yb) = (vals[[k, c]], vals[[k + 1, c]]);
                let (ma, mb) = (m2[[k, c]], m2[[k + 1, c]]);
                out[[t, c]] = ma * u * u * u / (6.0 * h)
                    + mb * v * v * v / (6.0 * h)
                    + (ya / h - ma * h / 6.0) * u
                    + (yb / h - mb * h / 6.0) * v;
            }
        })
    }
}

/// Catmull-Rom spline (cardinal, tension 0) through the observed frames: cubic
/// Hermite pieces whose tangent at an observed frame is the derivative of the
/// parabola through it and its two observed neighbours (for evenly spaced frames the
/// classic central difference `(p[i+1] - p[i-1]) / 2`; for unevenly spaced frames
/// the Bessel tangent, so quadratics are reproduced exactly). At the first and last
/// observed frame the parabola through the three end frames is used (the secant
/// with only two observed frames: then the result is linear). Local: a missing
/// frame depends on at most four observed frames. Hold at the sequence edges.
#[derive(Debug, Clone, Copy, Default)]
pub struct CatmullRom;

/// Derivative at `x1` of the parabola through `(x0, y0), (x1, y1), (x2, y2)`,
/// evaluated at `at` (one of the three abscissae).
fn parabola_slope(x: [f64; 3], y: [f64; 3], at: f64) -> f64 {
    // Newton form: p(t) = y0 + d01 (t - x0) + d012 (t - x0)(t - x1)
    let d01 = (y[1] - y[0]) / (x[1] - x[0]);
    let d12 = (y[2] - y[1]) / (x[2] - x[1]);
    let d012 = (d12 - d01) / (x[2] - x[0]);
    d01 + d012 * ((at - x[0]) + (at - x[1]))
}

impl GapFiller for CatmullRom {
    fn name(&self) -> &str {
        "Catmull-Rom"
    }
    fn fill(&self, y: ArrayView2<'_, f64>, missing: &[bool]) -> Result<Array2<f64>> {
        let obs = observed_frames(&y, missing)?;
        let m = obs.len();
        let x: Vec<f64> = obs.iter().map(|&t| t as f64).collect();
        let d = y.ncols();
        // tangents at every observed frame, knot x channel
        let mut tan = Array2::<f64>::zeros((m, d));
        if m >= 2 {
            for i in 0..m {
                for c in 0..d {
                    tan[[i, c]] = if m == 2 {
                        (y[[obs[1], c]] - y[[obs[0], c]]) / (x[1] - x[0])
                    } else {
                        let j = i.clamp(1, m - 2);
                        parabola_slope(
                            [x[j - 1], x[j], x[j + 1]],
                            [y[[obs[j - 1], c]], y[[obs[j], c]], y[[obs[j + 1], c]]],
                            x[i],
                        )
                    };
                }
            }
        }
        fill_with(y, missing, |out, obs, k, t| {
            let (a, b) = (obs[k], obs[k + 1]);
            let h = (b - a) as f64;
            let s = (t - a) as f64 / h;
            let s2 = s * s;
            let s3 = s2 * s;
            let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
            let h10 = s3 - 2.0 * s2 + s;
            let h01 = -2.0 * s3 + 3.0 * s2;
            let h11 = s3 - s2;
            for c in 0..out.ncols() {
                out[[t, c]] = h00 * out[[a, c]]
                    + h10 * h * tan[[k, c]]
                    + h01 * out[[b, c]]
                    + h11 * h * tan[[k + 1, c]];
            }
        })
    }
}

// ---------------------------------------------------------------------------
// Pose transfer
// ---------------------------------------------------------------------------

/// A fitted map from type I poses to type II poses (rows = frames, columns =
/// channels), e.g. walking -> running at the same phase.
pub trait PoseMap {
    /// A short name for tables and plots.
    fn name(&self) -> &str;
    /// Map every row of `x` (type I channels, as many as in training) to a type II pose.
    ///
    /// # Errors
    /// [`Error::Shape`] when `x` has the wrong number of channels,
    /// [`Error::NonFinite`] for a non-finite input.
    fn predict(&self, x: ArrayView2<'_, f64>) -> Result<Array2<f64>>;
}

fn check_pairs(train_i: &ArrayView2<'_, f64>, train_ii: &ArrayView2<'_, f64>) -> Result<()> {
    if train_i.nrows() != train_ii.nrows() {
        return Err(Error::Shape {
            what: "train_ii (one row per train_i row)",
            expected: format!("{} rows", train_i.nrows()),
            got: format!("{} rows", train_ii.nrows()),
        });
    }
    if train_i.nrows() == 0 {
        return Err(Error::TooFewFrames { what: "pose map training pairs", needed: 1, got: 0 });
    }
    if train_i.ncols() == 0 || train_ii.ncols() == 0 {
        return Err(Error::Shape {
            what: "training channels",
            expected: "at least one channel".into(),
            got: format!("{} and {}", train_i.ncols(), train_ii.ncols()),
        });
    }
    check_finite("train_i", *train_i)?;
    check_finite("train_ii", *train_ii)
}

fn check_input(x: &ArrayView2<'_, f64>, channels: usize) -> Result<()> {
    if x.ncols() != channels {
        return Err(Error::Shape {
            what: "type I poses",
            expected: format!("frames x {channels}"),
            got: format!("{}x{}", x.nrows(), x.ncols()),
        });
    }
    check_finite("type I poses", *x)
}

fn check_lambda(lambda: f64) -> Result<()> {
    if !(lambda.is_finite() && lambda >= 0.0) {
        return Err(Error::InvalidParameter {
            name: "lambda",
            value: lambda.to_string(),
            reason: "ridge parameter must be finite and non-negative",
        });
    }
    Ok(())
}

fn column_means(a: &ArrayView2<'_, f64>) -> Array1<f64> {
    a.mean_axis(Axis(0)).unwrap_or_else(|| Array1::zeros(a.ncols()))
}

/// Nearest frame: the training type I frame nearest to the input (Euclidean
/// distance in channel space, optionally on channels standardised by the training
/// mean and standard deviation) gives its paired type II frame. Ties go to the
/// first training frame.
#[derive(Debug, Clone)]
pub struct NearestFrame {
    train_i: Array2<f64>,
    train_ii: Array2<f64>,
    mean: Array1<f64>,
    inv_scale: Array1<f64>,
}

impl NearestFrame {
    /// Fit on raw channels (no standardisation).
    ///
    /// # Errors
    /// [`Error::Shape`] when the row counts differ or a side has no channel,
    /// [`Error::TooFewFrames`] for no pairs, [`Error::NonFinite`].
    pub fn fit(train_i: ArrayView2<'_, f64>, train_ii: ArrayView2<'_, f64>) -> Result<Self> {
        Self::fit_with(train_i, train_ii, false)
    }

    /// Fit, with `standardize = true` measuring distances on channels divided by
    /// their training standard deviation (channels constant in training keep scale 1).
    ///
    /// # Errors
    /// As [`NearestFrame::fit`].
    pub fn fit_with(
        train_i: ArrayView2<'_, f64>,
        train_ii: ArrayView2<'_, f64>,
        standardize: bool,
    ) -> Result<Self> {
        check_pairs(&train_i, &train_ii)?;
        let d = train_i.ncols();
        let (mean, inv_scale) = if standardize {
            let mean = column_means(&train_i);
            let n = train_i.nrows() as f64;
            let inv = Array1::from_iter((0..d).map(|c| {
                let var = train_i.column(c).iter().map(|v| (v - mean[c]).powi(2)).sum::<f64>() / n;
                let sd = var.sqrt();
                if sd > 1e-12 * (1.0 + mean[c].abs()) {
                    1.0 / sd
                } else {
                    1.0
                }
            }));
            (mean, inv)
        } else {
            (Array1::zeros(d), Array1::ones(d))
        };
        let mut scaled = train_i.to_owned();
        for mut row in scaled.rows_mut() {
            row -= &mean;
            row *= &inv_scale;
        }
        Ok(Self { train_i: scaled, train_ii: train_ii.to_owned(), mean, inv_scale })
    }

    /// Index of the nearest training frame for each row of `x`.
    ///
    /// # Errors
    /// As [`PoseMap::predict`].
    pub fn nearest(&self, x: ArrayView2<'_, f64>) -> Result<Vec<usize>> {
        check_input(&x, self.train_i.ncols())?;
        let mut out = Vec::with_capacity(x.nrows());
        for row in x.rows() {
            let q = (&row - &self.mean) * &self.inv_scale;
            let mut best = (f64::INFINITY, 0usize);
            for (i, tr) in self.train_i.rows().into_iter().enumerate() {
                let d: f64 = tr.iter().zip(q.iter()).map(|(a, b)| (a - b).powi(2)).sum();
                if d < best.0 {
                    best = (d, i);
                }
            }
            out.push(best.1);
        }
        Ok(out)
    }
}

impl PoseMap for NearestFrame {
    fn name(&self) -> &str {
        "nearest frame"
    }
    fn predict(&self, x: ArrayView2<'_, f64>) -> Result<Array2<f64>> {
        let idx = self.nearest(x)?;
        Ok(self.train_ii.select(Axis(0), &idx))
    }
}

/// PCA ridge: type I poses are centred and projected onto their first `k`
/// principal components (from the training type I poses), then a ridge regression
/// with parameter `lambda` (on the projections, intercept unpenalised through
/// centring) maps them to the type II channels.
#[derive(Debug, Clone)]
pub struct PcaRidge {
    mean_i: Array1<f64>,
    mean_ii: Array1<f64>,
    /// `channels_i x channels_ii`: the combined linear map (components x ridge weights).
    map: Array2<f64>,
    k: usize,
    explained: Array1<f64>,
}

impl PcaRidge {
    /// Fit with `k` principal components and ridge parameter `lambda >= 0`.
    ///
    /// # Errors
    /// As [`NearestFrame::fit`]; [`Error::InvalidParameter`] unless
    /// `1 <= k <= channels_i` and `lambda` is finite and non-negative;
    /// [`Error::NotPositiveDefinite`] if the ridge system cannot be factorised.
    pub fn fit(
        train_i: ArrayView2<'_, f64>,
        train_ii: ArrayView2<'_, f64>,
        k: usize,
        lambda: f64,
    ) -> Result<Self> {
        check_pairs(&train_i, &train_ii)?;
        check_lambda(lambda)?;
        let d = train_i.ncols();
        if k == 0 || k > d {
            return Err(Error::InvalidParameter {
                name: "k",
                value: k.to_string(),
                reason: "number of components must be between 1 and the type I channel count",
            });
        }
        let mean_i = column_means(&train_i);
        let mean_ii = column_means(&train_ii);
        let xc = &train_i - &mean_i;
        let yc = &train_ii - &mean_ii;
        let cov = xc.t().dot(&xc);
        let (vals, vecs) = symmetric_eigen_descending(cov.view())?;
        let w = vecs.slice(ndarray::s![.., ..k]).to_owned(); // d x k
        let z = xc.dot(&w); // n x k
        let mut a = z.t().dot(&z);
        for i in 0..k {
            a[[i, i]] += lambda;
        }
        let l = Cholesky::factor(a.view(), "PCA ridge system")?;
        let b = l.solve(z.t().dot(&yc).view())?; // k x d_ii
        let total: f64 = vals.iter().map(|v| v.max(0.0)).sum();
        let explained =
            if total > 0.0 { vals.mapv(|v| v.max(0.0) / total) } else { Array1::zeros(vals.len()) };
        Ok(Self { mean_i, mean_ii, map: w.dot(&b), k, explained })
    }

    /// The number of principal components used.
    pub fn components(&self) -> usize {
        self.k
    }

    /// The share of type I training variance of every principal component, in
    /// decreasing order (all `channels_i` of them, not only the `k` used).
    pub fn explained_variance_ratio(&self) -> &Array1<f64> {
        &self.explained
    }
}

impl PoseMap for PcaRidge {
    fn name(&self) -> &str {
        "PCA ridge"
    }
    fn predict(&self, x: ArrayView2<'_, f64>) -> Result<Array2<f64>> {
        check_input(&x, self.mean_i.len())?;
        Ok((&x - &self.mean_i).dot(&self.map) + &self.mean_ii)
    }
}

/// Kernel ridge regression with an RBF kernel
/// `k(x, x') = exp(-|x - x'|^2 / (2 width^2))`, the width set by the median
/// heuristic (the median Euclidean distance between distinct training type I
/// frames, zero distances excluded) unless given. Type II targets are centred on
/// their training mean, so far from the training data the prediction returns to
/// the mean type II pose.
#[derive(Debug, Clone)]
pub struct KernelRidge {
    train_i: Array2<f64>,
    alpha: Array2<f64>,
    mean_ii: Array1<f64>,
    width: f64,
}

impl KernelRidge {
    /// Fit with the median-heuristic width and ridge parameter `lambda >= 0`.
    ///
    /// # Errors
    /// As [`NearestFrame::fit`]; [`Error::InvalidParameter`] for a bad `lambda` or
    /// when all training type I frames coincide (no median width);
    /// [`Error::NotPositiveDefinite`] if the kernel system cannot be factorised.
    pub fn fit(
        train_i: ArrayView2<'_, f64>,
        train_ii: ArrayView2<'_, f64>,
        lambda: f64,
    ) -> Result<Self> {
        check_pairs(&train_i, &train_ii)?;
        let width = Self::median_width(train_i)?;
        Self::fit_with_width(train_i, train_ii, width, lambda)
    }

    /// The median heuristic: the square root of the crate's median-distance rule
    /// ([`crate::numeric::median_pairwise_sq_dist`]) over the training frames.
    ///
    /// # Errors
    /// [`Error::NonFinite`]; [`Error::InvalidParameter`] when there is no nonzero
    /// distance (fewer than 2 distinct frames).
    pub fn median_width(train_i: ArrayView2<'_, f64>) -> Result<f64> {
        check_finite("train_i", train_i)?;
        let n = train_i.nrows();
        crate::numeric::median_pairwise_sq_dist(pairwise_sq_dists(train_i).view())
            .map(f64::sqrt)
            .ok_or(Error::InvalidParameter {
                name: "train_i",
                value: format!("{n} frames"),
                reason: "median-heuristic width needs at least two distinct frames",
            })
    }

    /// Fit with a given RBF `width > 0` and ridge parameter `lambda >= 0`.
    ///
    /// # Errors
    /// As [`KernelRidge::fit`]; [`Error::InvalidParameter`] for a bad `width`.
    pub fn fit_with_width(
        train_i: ArrayView2<'_, f64>,
        train_ii: ArrayView2<'_, f64>,
        width: f64,
        lambda: f64,
    ) -> Result<Self> {
        check_pairs(&train_i, &train_ii)?;
        check_lambda(lambda)?;
        if !(width.is_finite() && width > 0.0) {
            return Err(Error::InvalidParameter {
                name: "width",
                value: width.to_string(),
                reason: "RBF width must be finite and positive",
            });
        }
        let n = train_i.nrows();
        let g = -0.5 / (width * width);
        let mut k = Array2::<f64>::zeros((n, n));
        for i in 0..n {
            k[[i, i]] = 1.0 + lambda;
            for j in 0..i {
                let v = (g * sq_dist(train_i.row(i), train_i.row(j))).exp();
                k[[i, j]] = v;
                k[[j, i]] = v;
            }
        }
        let mean_ii = column_means(&train_ii);
        let yc = &train_ii - &mean_ii;
        let l = Cholesky::factor(k.view(), "kernel ridge system")?;
        let alpha = l.solve(yc.view())?;
        Ok(Self { train_i: train_i.to_owned(), alpha, mean_ii, width })
    }

    /// The RBF width used.
    pub fn width(&self) -> f64 {
        self.width
    }
}

impl PoseMap for KernelRidge {
    fn name(&self) -> &str {
        "kernel ridge"
    }
    fn predict(&self, x: ArrayView2<'_, f64>) -> Result<Array2<f64>> {
        check_input(&x, self.train_i.ncols())?;
        let g = -0.5 / (self.width * self.width);
        let n = self.train_i.nrows();
        let kx = Array2::from_shape_fn((x.nrows(), n), |(r, i)| {
            (g * sq_dist(x.row(r), self.train_i.row(i))).exp()
        });
        Ok(kx.dot(&self.alpha) + &self.mean_ii)
    }
}
