//! Projection position optimisation of the missing frames' latent points
//! (the paper's eqs. 13-16, as restated in `docs/model.md` section 4).
//!
//! For one gap of M missing frames, A is the latent point of the last observed
//! frame before the gap and B that of the first observed frame after it;
//! `u = (B - A) / |B - A|`. For the missing frame i (1..=M) with latent point
//! `x_i`: `p_i = (x_i - A).u`, `r_i = (x_i - A) - p_i u`, `d_i = |r_i|`, and
//!
//! ```text
//! F = sum_i (p_i - i |AB| / (M + 1))^2 + sum_i (d_i - c / (M + 1))^2
//! dF/dx_i = 2 (p_i - i |AB| / (M + 1)) u + 2 (d_i - c / (M + 1)) r_i / d_i
//! ```
//!
//! with `r_i / d_i` taken as 0 at `d_i = 0`. Its minimisers put the points evenly
//! along AB (eq. 13) at distance `c / (M + 1)` from the line (eq. 14); `c = 0`
//! puts them evenly on the segment AB.
//!
//! # Zero-length chord (A = B)
//!
//! When `|AB| <= 1e-12 (1 + max(|A|, |B|))` the direction `u` is undefined. The
//! objective then drops the p term (its target `i |AB| / (M + 1)` is 0 anyway) and
//! measures the distance from A itself: `r_i = x_i - A`, `d_i = |x_i - A|`,
//! `F = sum_i (d_i - c / (M + 1))^2`. The points are pulled radially to the
//! sphere of radius `c / (M + 1)` around A, each keeping its direction from A
//! (for `c = 0`: all onto A). [`ProjectionObjective::is_degenerate`] reports this case.
//!
//! # Solver
//!
//! Plain gradient descent with a fixed step `eta` in (0, 0.5] (default 0.25).
//! The objective is a sum of squares of the p and d coordinates, whose Hessian
//! is at most 2 in every direction, so a fixed step `eta <= 0.5` never increases
//! F. In fact each step contracts both residuals exactly,
//! `p_i - target <- (1 - 2 eta)(p_i - target)` and
//! `d_i - c/(M+1) <- (1 - 2 eta)(d_i - c/(M+1))`, keeping each point's side of
//! the line (`eta = 0.5` reaches the minimiser in one step; the default halves
//! the residuals per iteration, so the iteration count S21 is a meaningful knob).
//! The solver runs at most `iterations` steps and stops earlier once the
//! gradient's Frobenius norm (over the gap) is below `tolerance`.
//!
//! One exception to the plain gradient: a point lying exactly on the line
//! (`d_i` below `1e-14 (1 + scale)`) while `c > 0` is a stationary point of F
//! with zero gradient (a local maximum of its d term). The solver then moves
//! it along a fixed direction perpendicular to `u` (the coordinate axis least
//! aligned with `u`, orthogonalised against `u`; in the degenerate case the
//! first coordinate axis), which is the steepest descent direction of that
//! cone point. With q = 1 there is no perpendicular direction and such a point
//! stays on the line.

use ndarray::{Array1, Array2, ArrayView1, ArrayView2, Axis};

use crate::error::{check_finite, Error, Result};
use crate::observer::{Observer, Progress, Silent, Stage};

/// Relative threshold for a zero-length chord.
const CHORD_TOL: f64 = 1e-12;
/// Relative threshold for a point on the line.
const ON_LINE_TOL: f64 = 1e-14;

/// One run of missing frames `start..end` (end exclusive), inside one segment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Gap {
    /// First missing frame.
    pub start: usize,
    /// One past the last missing frame.
    pub end: usize,
}

impl Gap {
    /// Number of missing frames M.
    pub fn len(&self) -> usize {
        self.end - self.start
    }

    /// Whether the gap has no frame (never true for gaps from [`find_gaps`]).
    pub fn is_empty(&self) -> bool {
        self.end <= self.start
    }
}

/// The gaps (maximal runs of missing frames within each segment), in frame order.
///
/// `missing[k]` is true for a missing frame; `segment_starts` lists the first
/// frame of each stacked sequence (strictly increasing, starting at 0; `&[0]` for
/// one sequence). Errors: [`Error::InvalidMask`] for a bad segment list,
/// [`Error::GapAtEdge`] for a gap touching the start or end of its segment (it has no
/// observed frame on one side).
pub fn find_gaps(missing: &[bool], segment_starts: &[usize]) -> Result<Vec<Gap>> {
    let segs = crate::gidrm::training::segment_ranges(missing.len(), segment_starts)?;
    let mut gaps = Vec::new();
    for (s, e) in segs {
        let mut k = s;
        while k < e {
            if !missing[k] {
                k += 1;
                continue;
            }
            let start = k;
            while k < e && missing[k] {
                k += 1;
            }
            if start == s || k == e {
                return Err(Error::GapAtEdge { start, end: k, seg_start: s, seg_end: e });
            }
            gaps.push(Gap { start, end: k });
        }
    }
    Ok(gaps)
}

/// The objective F of one gap (value and gradient), given A, B and the offset c.
#[derive(Debug, Clone, PartialEq)]
pub struct ProjectionObjective {
    a: Array1<f64>,
    /// Unit chord direction, `None` for a zero-length chord.
    u: Option<Array1<f64>>,
    len: f64,
    c: f64,
}

impl ProjectionObjective {
    /// The objective for a gap between latent points `a` (before) and `b`
    /// (after), with offset `c >= 0`.
    ///
    /// Errors: [`Error::Shape`] if the lengths differ or are zero,
    /// [`Error::NonFinite`], [`Error::InvalidParameter`] for a negative or
    /// non-finite `c`.
    pub fn new(a: ArrayView1<'_, f64>, b: ArrayView1<'_, f64>, c: f64) -> Result<Self> {
        if a.len() != b.len() || a.is_empty() {
            return Err(Error::Shape {
                what: "projection end points A, B",
                expected: "two non-empty vectors of the same length".into(),
                got: format!("{} and {}", a.len(), b.len()),
            });
        }
        check_finite("projection end point A", a.insert_axis(Axis(0)))?;
        check_finite("projection end point B", b.insert_axis(Axis(0)))?;
        if !(c.is_finite() && c >= 0.0) {
            return Err(Error::InvalidParameter {
                name: "offset c",
                value: format!("{c}"),
                reason: "must be finite and >= 0",
            });
        }
        let ab = &b - &a;
        let len = ab.dot(&ab).sqrt();
        let scale = 1.0 + norm(a).max(norm(b));
        let u = if len > CHORD_TOL * scale { Some(ab / len) } else { None };
        Ok(Self { a: a.to_owned(), u, len, c })
    }

    /// `|AB|`.
    pub fn chord_length(&self) -> f64 {
        self.len
    }

    /// Whether the chord has zero length (see the module documentation).
    pub fn is_degenerate(&self) -> bool {
        self.u.is_none()
    }

    /// The unit chord direction u, `None` for a zero-length chord.
    pub fn direction(&self) -> Option<ArrayView1<'_, f64>> {
        self.u.as_ref().map(|u| u.view())
    }

    /// The offset c.
    pub fn offset(&self) -> f64 {
        self.c
    }

    /// Target of `p_i` (eq. 13), for frame `i` in `1..=m`: `i |AB| / (m + 1)`
    /// (0 for a zero-length chord).
    pub fn target_projection(&self, i: usize, m: usize) -> f64 {
        if self.u.is_some() {
            i as f64 * self.len / (m + 1) as f64
        } else {
            0.0
        }
    }

    /// Target of `d_i` (eq. 14): `c / (m + 1)`.
    pub fn target_distance(&self, m: usize) -> f64 {
        self.c / (m + 1) as f64
    }

    fn check(&self, points: ArrayView2<'_, f64>) -> Result<()> {
        if points.ncols() != self.a.len() {
            return Err(Error::Shape {
                what: "gap latent points",
                expected: format!("M x {}", self.a.len()),
                got: format!("{}x{}", points.nrows(), points.ncols()),
            });
        }
        check_finite("gap latent points", points)
    }

    /// `(p_i, r_i)` of one point; `p = 0` and `r = x - A` for a zero-length chord.
    fn split(&self, x: ArrayView1<'_, f64>) -> (f64, Array1<f64>) {
        let mut r = &x - &self.a;
        match &self.u {
            Some(u) => {
                let p = r.dot(u);
                r.scaled_add(-p, u);
                (p, r)
            }
            None => (0.0, r),
        }
    }

    /// The projections `p_i` and distances `d_i` of the points (M x q), i.e. the
    /// quantities constrained by eqs. 13 and 14.
    pub fn decompose(&self, points: ArrayView2<'_, f64>) -> Result<(Array1<f64>, Array1<f64>)> {
        self.check(points)?;
        let m = points.nrows();
        let mut p = Array1::zeros(m);
        let mut d = Array1::zeros(m);
        for (i, x) in points.outer_iter().enumerate() {
            let (pi, r) = self.split(x);
            p[i] = pi;
            d[i] = norm(r.view());
        }
        Ok((p, d))
    }

    /// F for the gap's points (M x q, row i-1 for missing frame i).
    pub fn value(&self, points: ArrayView2<'_, f64>) -> Result<f64> {
        Ok(self.value_and_gradient(points)?.0)
    }

    /// dF/dx (M x q).
    pub fn gradient(&self, points: ArrayView2<'_, f64>) -> Result<Array2<f64>> {
        Ok(self.value_and_gradient(points)?.1)
    }

    /// F and dF/dx together.
    pub fn value_and_gradient(&self, points: ArrayView2<'_, f64>) -> Result<(f64, Array2<f64>)> {
        self.check(points)?;
        Ok(self.eval(points, None))
    }

    /// Value and (solver) gradient; with `fallback`, points on the line with c > 0
    /// use that direction in place of `r_i / d_i`.
    fn eval(
        &self,
        points: ArrayView2<'_, f64>,
        fallback: Option<&Array1<f64>>,
    ) -> (f64, Array2<f64>) {
        let m = points.nrows();
        let td = self.target_distance(m);
        let mut f = 0.0;
        let mut g = Array2::zeros(points.raw_dim());
        let on_line = ON_LINE_TOL * (1.0 + norm(self.a.view()) + self.len);
        for (i, (x, mut gi)) in points.outer_iter().zip(g.outer_iter_mut()).enumerate() {
            let (p, r) = self.split(x);
            if let Some(u) = &self.u {
                let ep = p - self.target_projection(i + 1, m);
                f += ep * ep;
                gi.scaled_add(2.0 * ep, u);
            }
            let d = norm(r.view());
            let ed = d - td;
            f += ed * ed;
            if d > 0.0 && !(d <= on_line && td > 0.0 && fallback.is_some()) {
                gi.scaled_add(2.0 * ed / d, &r);
            } else if let Some(n) = fallback {
                if td > 0.0 {
                    gi.scaled_add(2.0 * ed, n);
                }
            }
        }
        (f, g)
    }

    /// The solver's fallback direction for points on the line (see the module docs).
    fn fallback_direction(&self) -> Option<Array1<f64>> {
        let q = self.a.len();
        match &self.u {
            None => {
                let mut e = Array1::zeros(q);
                e[0] = 1.0;
                Some(e)
            }
            Some(u) => {
                if q < 2 {
                    return None;
                }
                let k = (0..q).min_by(|&i, &j| u[i].abs().total_cmp(&u[j].abs()))?;
                let mut v = u * -u[k];
                v[k] += 1.0;
                let nv = norm(v.view());
                Some(v / nv)
            }
        }
    }
}

/// The checked settings of the projection position optimisation (eqs. 13-16). Build
/// with [`Projection::builder`]; run with [`Projection::project_gaps`].
///
/// Defaults: 100 iterations (the paper's S21), offset c = 0, tolerance 1e-10, step 0.25.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Projection {
    pub(crate) iterations: usize,
    pub(crate) offset: f64,
    pub(crate) tolerance: f64,
    pub(crate) step: f64,
}

impl Default for Projection {
    fn default() -> Self {
        Self { iterations: 100, offset: 0.0, tolerance: 1e-10, step: 0.25 }
    }
}

/// Unchecked, consuming builder for [`Projection`]; [`ProjectionBuilder::build`] checks.
#[derive(Debug, Clone, Default)]
pub struct ProjectionBuilder {
    p: Projection,
}

impl ProjectionBuilder {
    /// Most gradient steps per gap (the paper's S21; default 100; 0 leaves the points).
    pub fn iterations(mut self, s21: usize) -> Self {
        self.p.iterations = s21;
        self
    }
    /// The offset c >= 0 from the line AB (eq. 14; default 0).
    pub fn offset(mut self, c: f64) -> Self {
        self.p.offset = c;
        self
    }
    /// Stop a gap early once the gradient's Frobenius norm is below this (default 1e-10).
    pub fn tolerance(mut self, tolerance: f64) -> Self {
        self.p.tolerance = tolerance;
        self
    }
    /// Fixed gradient step, in (0, 0.5] (default 0.25).
    pub fn step(mut self, step: f64) -> Self {
        self.p.step = step;
        self
    }
    /// Check the settings. Errors: [`Error::InvalidParameter`] naming the bad value.
    pub fn build(self) -> Result<Projection> {
        let p = self.p;
        if !(p.offset.is_finite() && p.offset >= 0.0) {
            return Err(Error::InvalidParameter {
                name: "offset",
                value: format!("{}", p.offset),
                reason: "must be finite and >= 0",
            });
        }
        if !(p.tolerance.is_finite() && p.tolerance >= 0.0) {
            return Err(Error::InvalidParameter {
                name: "tolerance",
                value: format!("{}", p.tolerance),
                reason: "must be finite and >= 0",
            });
        }
        if !(p.step > 0.0 && p.step <= 0.5) {
            return Err(Error::InvalidParameter {
                name: "step",
                value: format!("{}", p.step),
                reason: "must be in (0, 0.5]",
            });
        }
        Ok(p)
    }
}

/// What happened in one gap.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct GapReport {
    /// The gap.
    pub gap: Gap,
    /// F at the starting positions.
    pub objective_before: f64,
    /// F at the final positions.
    pub objective_after: f64,
    /// Gradient steps taken.
    pub iterations: usize,
    /// Frobenius norm of the (solver) gradient at the final positions.
    pub gradient_norm: f64,
    /// F before the first step and after each step (`iterations + 1` values).
    pub objective_history: Vec<f64>,
    /// Whether the chord AB had zero length.
    pub degenerate: bool,
}

/// What happened in every gap, in frame order.
#[derive(Debug, Clone, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ProjectionReport {
    /// One entry per gap.
    pub gaps: Vec<GapReport>,
}

impl Projection {
    /// A builder with the defaults (see the type documentation).
    pub fn builder() -> ProjectionBuilder {
        ProjectionBuilder::default()
    }
    /// Most gradient steps per gap (S21).
    pub fn iterations(&self) -> usize {
        self.iterations
    }
    /// The offset c.
    pub fn offset(&self) -> f64 {
        self.offset
    }
    /// The early-stop gradient tolerance.
    pub fn tolerance(&self) -> f64 {
        self.tolerance
    }
    /// The fixed gradient step.
    pub fn step(&self) -> f64 {
        self.step
    }

    /// Move the missing frames' latent points of every gap towards the positions of
    /// eqs. 13-14, starting from their given positions (see the module docs).
    ///
    /// `latent` holds every frame's latent point (N x q); only rows with
    /// `missing[k] == true` change. `segment_starts` as in [`find_gaps`].
    /// Returns the new latent matrix and a per-gap report.
    ///
    /// Errors: [`Error::InvalidMask`] if `missing` does not have N entries or the
    /// segments are bad, [`Error::GapAtEdge`], [`Error::Shape`] for q = 0,
    /// [`Error::NonFinite`].
    pub fn project_gaps(
        &self,
        latent: ArrayView2<'_, f64>,
        missing: &[bool],
        segment_starts: &[usize],
    ) -> Result<(Array2<f64>, ProjectionReport)> {
        self.project_gaps_with(latent, missing, segment_starts, &mut Silent)
    }

    /// [`Projection::project_gaps`], reporting each gradient step to `observer`
    /// (stage [`Stage::Placement`]).
    pub fn project_gaps_with(
        &self,
        latent: ArrayView2<'_, f64>,
        missing: &[bool],
        segment_starts: &[usize],
        observer: &mut dyn Observer,
    ) -> Result<(Array2<f64>, ProjectionReport)> {
        let params = self;
        let (n, q) = latent.dim();
        if missing.len() != n {
            return Err(Error::InvalidMask(format!(
                "the mask has {} entries for {n} frames",
                missing.len()
            )));
        }
        if q == 0 && n > 0 {
            return Err(Error::Shape {
                what: "latent points",
                expected: "at least one column".into(),
                got: format!("{n}x0"),
            });
        }
        check_finite("latent points", latent)?;
        let gaps = find_gaps(missing, segment_starts)?;
        let mut out = latent.to_owned();
        let mut report = ProjectionReport::default();
        for gap in gaps {
            let obj = ProjectionObjective::new(
                latent.row(gap.start - 1),
                latent.row(gap.end),
                params.offset,
            )?;
            let fallback = obj.fallback_direction();
            let mut x = latent.slice(ndarray::s![gap.start..gap.end, ..]).to_owned();
            let (mut f, mut g) = obj.eval(x.view(), fallback.as_ref());
            let mut history = vec![f];
            let mut gnorm = norm_all(&g);
            let mut it = 0;
            while it < params.iterations && gnorm >= params.tolerance {
                x.scaled_add(-params.step, &g);
                (f, g) = obj.eval(x.view(), fallback.as_ref());
                gnorm = norm_all(&g);
                history.push(f);
                observer.observe(&Progress {
                    stage: Stage::Placement,
                    iteration: it,
                    max_iterations: params.iterations,
                    objective: f,
                });
                it += 1;
            }
            if !f.is_finite() {
                return Err(Error::NonFiniteResult {
                    what: format!("projection objective of gap {}..{}", gap.start, gap.end),
                });
            }
            out.slice_mut(ndarray::s![gap.start..gap.end, ..]).assign(&x);
            report.gaps.push(GapReport {
                gap,
                objective_before: history[0],
                objective_after: f,
                iterations: it,
                gradient_norm: gnorm,
                objective_history: history,
                degenerate: obj.is_degenerate(),
            });
        }
        Ok((out, report))
    }
}

fn norm(v: ArrayView1<'_, f64>) -> f64 {
    v.dot(&v).sqrt()
}

fn norm_all(a: &Array2<f64>) -> f64 {
    a.iter().map(|v| v * v).sum::<f64>().sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gap_len() {
        let g = Gap { start: 3, end: 7 };
        assert_eq!(g.len(), 4);
        assert!(!g.is_empty());
    }
}
