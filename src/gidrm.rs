//! The GIDRM: a Gaussian-process dynamical model with per-channel scales W
//! (paper eqs. 1-4), MAP-fitted with analytic gradients.
//!
//! [`Gidrm`] is the validated configuration (built with [`Gidrm::builder`]);
//! [`Gidrm::fit`] takes a [`TrainingSet`] (frames x channels, optional missing-frame
//! mask and segment starts) and returns a [`GidrmModel`] with the latent points, the
//! hyperparameters, W, the mapping f (mean and variance) and the latent dynamics.
//!
//! The fit is the original code's schedule: `outer_iterations` times { set W in closed
//! form; run `inner_iterations` L-BFGS steps on `[X, ln beta, ln alpha]` }, stopping early
//! once the objective stops changing. The L-BFGS is the crate's own ([`crate::optim`],
//! default) or argmin's with a Moré-Thuente line search ([`Optimizer::ArgminLbfgs`]).
//!
//! Missing frames: the observation term uses only the observed rows (the exact marginal
//! over the missing ones), the dynamics term covers every frame, so missing frames'
//! latent points are free and held by the dynamics alone. This is the choice
//! `docs/findings.md` measured as removing the collapse of re-imputed frames.

use std::cell::{Cell, RefCell};
use std::time::{Duration, Instant};

use argmin::core::{CostFunction, Executor, Gradient, State};
use argmin::solver::linesearch::MoreThuenteLineSearch;
use argmin::solver::quasinewton::LBFGS;
use ndarray::{s, Array1, Array2, ArrayView1, ArrayView2, Axis};

use crate::error::{Error, Result};
use crate::kernel::{sq_dist, DynamicsKernel};
use crate::likelihood::{Hyperparameters, Layout, Objective, ObjectiveSettings};
use crate::linalg::{symmetric_eigen_descending, Cholesky};
use crate::optim::{Lbfgs, LbfgsSettings, Stop};

/// Weight lambda of the dynamics term.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum DynamicsWeight {
    /// lambda = 1: the plain GPDM (the paper, the reference values).
    Plain,
    /// lambda = D / q: the balanced GPDM, which keeps the latent trajectory smooth when D >> q.
    Balanced,
    /// Any positive value.
    Custom(f64),
}

impl DynamicsWeight {
    /// The value of lambda for `d` channels and latent dimension `q`.
    pub fn value(&self, d: usize, q: usize) -> f64 {
        match *self {
            DynamicsWeight::Plain => 1.0,
            DynamicsWeight::Balanced => d as f64 / q as f64,
            DynamicsWeight::Custom(v) => v,
        }
    }
}

/// The minimiser of the inner runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Optimizer {
    /// This crate's L-BFGS ([`crate::optim`]): curvature memory kept across the W
    /// updates, failed trial points shorten the step. The default: on the reference fit it
    /// reaches a lower objective in fewer evaluations (see `docs/performance.md`).
    #[default]
    Lbfgs,
    /// argmin's `LBFGS` with a Moré-Thuente line search, restarted every outer iteration.
    ArgminLbfgs,
}

/// Which latent points the optimiser may move.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum LatentFreedom {
    /// Every latent point is optimised.
    Free,
    /// X is held fixed: only the hyperparameters and W are fitted (the paper's f_2).
    Fixed,
    /// Rows marked `true` are held fixed; the others move.
    FixedRows(Vec<bool>),
}

/// Motion data for a fit: frames x channels, with an optional missing-frame mask and
/// segment starts (several sequences stacked in time order).
#[derive(Debug, Clone)]
pub struct TrainingSet {
    y: Array2<f64>,
    missing: Vec<bool>,
    segment_starts: Vec<usize>,
}

impl TrainingSet {
    /// One sequence, all frames observed. Rows are frames in time order.
    pub fn new(y: Array2<f64>) -> Self {
        let n = y.nrows();
        Self { y, missing: vec![false; n], segment_starts: vec![0] }
    }

    /// Mark missing frames (`true` = missing). Missing rows' values are ignored (they may be NaN).
    pub fn with_missing(mut self, missing: Vec<bool>) -> Self {
        self.missing = missing;
        self
    }

    /// Several sequences: the first frame of each, ascending, starting at 0.
    pub fn with_segments(mut self, segment_starts: Vec<usize>) -> Self {
        self.segment_starts = segment_starts;
        self
    }

    /// The motion matrix.
    pub fn y(&self) -> ArrayView2<'_, f64> {
        self.y.view()
    }

    /// The missing-frame mask.
    pub fn missing(&self) -> &[bool] {
        &self.missing
    }

    /// The segment starts.
    pub fn segment_starts(&self) -> &[usize] {
        &self.segment_starts
    }

    /// Indices of observed frames.
    pub fn observed(&self) -> Vec<usize> {
        (0..self.y.nrows()).filter(|&i| !self.missing[i]).collect()
    }

    /// Check the data against latent dimension q: sizes, mask, segments, finite values.
    pub fn validate(&self, q: usize) -> Result<()> {
        let (n, d) = self.y.dim();
        if n < q + 2 {
            return Err(Error::TooFewFrames {
                what: "GIDRM fit (q + 2 frames)",
                needed: q + 2,
                got: n,
            });
        }
        if q == 0 || q >= d {
            return Err(Error::InvalidParameter {
                name: "latent_dim",
                value: q.to_string(),
                reason: "the latent dimension q must satisfy 0 < q < D (number of channels)",
            });
        }
        if self.missing.len() != n {
            return Err(Error::Shape {
                what: "missing-frame mask",
                expected: format!("{n} entries (one per frame)"),
                got: format!("{}", self.missing.len()),
            });
        }
        let n_obs = self.missing.iter().filter(|m| !**m).count();
        if n_obs < 2 {
            return Err(Error::InvalidMask(format!(
                "{n_obs} of {n} frames observed; at least 2 are needed"
            )));
        }
        let s = &self.segment_starts;
        if s.first() != Some(&0) {
            return Err(Error::InvalidMask(format!("segment starts must begin with 0, got {s:?}")));
        }
        for k in 1..s.len() {
            if s[k] <= s[k - 1] || s[k] >= n {
                return Err(Error::InvalidMask(format!(
                    "segment starts must be strictly increasing and below {n} frames, got {s:?}"
                )));
            }
            if s[k] - s[k - 1] < 2 {
                return Err(Error::InvalidMask(format!(
                    "segment at frame {} has fewer than 2 frames",
                    s[k - 1]
                )));
            }
        }
        if n - s[s.len() - 1] < 2 {
            return Err(Error::InvalidMask(format!(
                "last segment (from frame {}) has fewer than 2 frames",
                s[s.len() - 1]
            )));
        }
        for (i, row) in self.y.rows().into_iter().enumerate() {
            if self.missing[i] {
                continue;
            }
            if let Some(j) = row.iter().position(|v| !v.is_finite()) {
                return Err(Error::NonFinite { what: "motion (observed frames)", row: i, col: j });
            }
        }
        Ok(())
    }
}

/// Where a fit starts: latent points and hyperparameters (both optional).
#[derive(Debug, Clone, Default)]
pub struct Start {
    /// Initial latent points (N x q); `None` = whitened PCA of the observed rows, with
    /// missing frames' points interpolated linearly between the nearest observed ones.
    pub latent: Option<Array2<f64>>,
    /// Initial hyperparameters; `None` = the configuration's.
    pub hyper: Option<Hyperparameters>,
}

impl Start {
    /// Warm start from a previous fit: its latent points and hyperparameters.
    pub fn warm(model: &GidrmModel) -> Self {
        Self { latent: Some(model.latent.clone()), hyper: Some(model.hyper) }
    }
}

/// What the caller's observer sees after each outer iteration.
#[derive(Debug, Clone, Copy)]
pub struct Progress {
    /// Outer iteration (0-based).
    pub outer: usize,
    /// Objective after this outer iteration's inner run.
    pub objective: f64,
    /// Norm of the gradient there.
    pub gradient_norm: f64,
    /// Objective and gradient evaluations so far.
    pub evaluations: usize,
    /// Wall time since the fit started.
    pub elapsed: Duration,
}

/// What a fit did.
#[derive(Debug, Clone, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct FitReport {
    /// Outer iterations run.
    pub outer_iterations: usize,
    /// Inner (L-BFGS) iterations run, in total.
    pub inner_iterations: usize,
    /// Objective + gradient evaluations.
    pub evaluations: usize,
    /// Objective at the start (with the first closed-form W).
    pub initial_objective: f64,
    /// Objective after each outer iteration.
    pub objective_history: Vec<f64>,
    /// Final objective (after a last closed-form W update).
    pub final_objective: f64,
    /// Whether the fit stopped early because the objective stopped changing.
    pub converged: bool,
    /// Inner runs that ended on a line-search failure (the best point found was kept).
    pub line_search_stops: usize,
    /// Largest diagonal jitter any factorisation needed (0 = none).
    pub max_jitter: f64,
    /// Wall time in seconds.
    pub seconds: f64,
}

/// A validated GIDRM configuration. Build it with [`Gidrm::builder`].
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Gidrm {
    latent_dim: usize,
    dynamics_weight: DynamicsWeight,
    kappa: f64,
    outer_iterations: usize,
    inner_iterations: usize,
    tolerance: f64,
    lbfgs_memory: usize,
    hyper: Hyperparameters,
    freedom: LatentFreedom,
    optimizer: Optimizer,
}

impl Default for Gidrm {
    /// q = 3, lambda = 1, kappa = 1e3, 100 x 10 iterations, the original code's start.
    fn default() -> Self {
        Self {
            latent_dim: 3,
            dynamics_weight: DynamicsWeight::Plain,
            kappa: 1e3,
            outer_iterations: 100,
            inner_iterations: 10,
            tolerance: 1e-10,
            lbfgs_memory: 10,
            hyper: Hyperparameters::default(),
            freedom: LatentFreedom::Free,
            optimizer: Optimizer::Lbfgs,
        }
    }
}

/// Consuming builder for [`Gidrm`]; [`GidrmBuilder::build`] checks every value.
#[derive(Debug, Clone, Default)]
pub struct GidrmBuilder(Gidrm);

impl GidrmBuilder {
    /// Latent dimension q (default 3).
    pub fn latent_dim(mut self, q: usize) -> Self {
        self.0.latent_dim = q;
        self
    }
    /// Dynamics weight lambda (default [`DynamicsWeight::Plain`]).
    pub fn dynamics_weight(mut self, w: DynamicsWeight) -> Self {
        self.0.dynamics_weight = w;
        self
    }
    /// Scale kappa of the half-normal prior on w (default 1e3, as the original code).
    pub fn kappa(mut self, kappa: f64) -> Self {
        self.0.kappa = kappa;
        self
    }
    /// Outer x inner iterations (the paper's S11 x S12; default 100 x 10).
    pub fn iterations(mut self, outer: usize, inner: usize) -> Self {
        self.0.outer_iterations = outer;
        self.0.inner_iterations = inner;
        self
    }
    /// Early stop when an outer iteration lowers the objective by less than
    /// `tolerance x (1 + |L|)` twice in a row (default 1e-10; 0 disables).
    pub fn tolerance(mut self, tolerance: f64) -> Self {
        self.0.tolerance = tolerance;
        self
    }
    /// L-BFGS memory (default 10).
    pub fn lbfgs_memory(mut self, m: usize) -> Self {
        self.0.lbfgs_memory = m;
        self
    }
    /// Initial hyperparameters (default beta = [1, e], alpha = [0.1, 1, 0.9, e]).
    pub fn hyperparameters(mut self, h: Hyperparameters) -> Self {
        self.0.hyper = h;
        self
    }
    /// Which latent points may move (default all).
    pub fn latent_freedom(mut self, f: LatentFreedom) -> Self {
        self.0.freedom = f;
        self
    }
    /// The inner minimiser (default [`Optimizer::Lbfgs`]).
    pub fn optimizer(mut self, o: Optimizer) -> Self {
        self.0.optimizer = o;
        self
    }
    /// Check the configuration.
    pub fn build(self) -> Result<Gidrm> {
        let g = self.0;
        if g.latent_dim == 0 {
            return Err(Error::InvalidParameter {
                name: "latent_dim",
                value: "0".into(),
                reason: "q must be at least 1",
            });
        }
        if let DynamicsWeight::Custom(v) = g.dynamics_weight {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::InvalidParameter {
                    name: "dynamics_weight",
                    value: v.to_string(),
                    reason: "lambda must be finite and positive",
                });
            }
        }
        if !(g.kappa.is_finite() && g.kappa > 0.0) {
            return Err(Error::InvalidParameter {
                name: "kappa",
                value: g.kappa.to_string(),
                reason: "kappa must be finite and positive",
            });
        }
        if g.outer_iterations == 0 || g.inner_iterations == 0 {
            return Err(Error::InvalidParameter {
                name: "iterations",
                value: format!("{} x {}", g.outer_iterations, g.inner_iterations),
                reason: "outer and inner iteration counts must be at least 1",
            });
        }
        if !(g.tolerance.is_finite() && g.tolerance >= 0.0) {
            return Err(Error::InvalidParameter {
                name: "tolerance",
                value: g.tolerance.to_string(),
                reason: "must be finite and >= 0",
            });
        }
        if g.lbfgs_memory == 0 {
            return Err(Error::InvalidParameter {
                name: "lbfgs_memory",
                value: "0".into(),
                reason: "must be at least 1",
            });
        }
        g.hyper.validate()?;
        Ok(g)
    }
}

/// The argmin problem: one objective, cost and gradient computed together and cached,
/// the best point seen kept (a failed line search then falls back to it).
/// A remembered evaluation: (objective, parameters, gradient).
type Evaluated = (f64, Vec<f64>, Vec<f64>);

struct Problem<'a> {
    objective: &'a Objective,
    last: RefCell<Option<Evaluated>>,
    best: RefCell<Option<Evaluated>>,
    failure: RefCell<Option<Error>>,
    evaluations: Cell<usize>,
}

impl<'a> Problem<'a> {
    fn new(objective: &'a Objective) -> Self {
        Self {
            objective,
            last: RefCell::new(None),
            best: RefCell::new(None),
            failure: RefCell::new(None),
            evaluations: Cell::new(0),
        }
    }

    fn eval(&self, p: &[f64]) -> std::result::Result<(f64, Vec<f64>), argmin::core::Error> {
        if let Some((v, lp, g)) = self.last.borrow().as_ref() {
            if lp.as_slice() == p {
                return Ok((*v, g.clone()));
            }
        }
        let mut grad = vec![0.0; p.len()];
        let value = match self.objective.evaluate(p, Some(&mut grad)) {
            Ok(v) => v,
            Err(e) => {
                let msg = e.to_string();
                *self.failure.borrow_mut() = Some(e);
                return Err(argmin::core::Error::msg(msg));
            }
        };
        self.evaluations.set(self.evaluations.get() + 1);
        let better = self.best.borrow().as_ref().is_none_or(|(b, _, _)| value < *b);
        if better {
            *self.best.borrow_mut() = Some((value, p.to_vec(), grad.clone()));
        }
        *self.last.borrow_mut() = Some((value, p.to_vec(), grad.clone()));
        Ok((value, grad))
    }
}

/// argmin owns its problem; this borrows ours so its state survives the run.
struct Borrowed<'p, 'a>(&'p Problem<'a>);

impl CostFunction for Borrowed<'_, '_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, p: &Self::Param) -> std::result::Result<f64, argmin::core::Error> {
        self.0.eval(p).map(|(v, _)| v)
    }
}

impl Gradient for Borrowed<'_, '_> {
    type Param = Vec<f64>;
    type Gradient = Vec<f64>;
    fn gradient(&self, p: &Self::Param) -> std::result::Result<Vec<f64>, argmin::core::Error> {
        self.0.eval(p).map(|(_, g)| g)
    }
}

/// Whitened PCA of the rows of `yc` (already centred): q columns of unit variance
/// (sample variance, divisor N - 1, as the original code's `cov`).
pub fn whitened_pca(yc: ArrayView2<'_, f64>, q: usize) -> Result<Array2<f64>> {
    let n = yc.nrows();
    if n < 2 {
        return Err(Error::TooFewFrames { what: "PCA", needed: 2, got: n });
    }
    if q > yc.ncols() {
        return Err(Error::InvalidParameter {
            name: "latent_dim",
            value: q.to_string(),
            reason: "PCA cannot give more components than there are channels",
        });
    }
    let cov = yc.t().dot(&yc) / (n as f64 - 1.0);
    let (vals, vecs) = symmetric_eigen_descending(cov.view())?;
    let mut x = yc.dot(&vecs.slice(s![.., ..q]));
    for j in 0..q {
        let v = vals[j].max(1e-12 * vals[0].abs().max(1e-300));
        x.column_mut(j).mapv_inplace(|e| e / v.sqrt());
    }
    Ok(x)
}

/// Latent points for every frame from the points of the observed ones: missing frames
/// are interpolated linearly between the nearest observed frames of their segment (held
/// at the nearest one at a segment's edge). `observed_latent` has one row per observed
/// frame, in order.
pub fn interpolate_missing_latent(
    observed_latent: ArrayView2<'_, f64>,
    missing: &[bool],
    segment_starts: &[usize],
) -> Result<Array2<f64>> {
    let n = missing.len();
    let q = observed_latent.ncols();
    let n_obs = missing.iter().filter(|m| !**m).count();
    if observed_latent.nrows() != n_obs {
        return Err(Error::Shape {
            what: "latent points of the observed frames",
            expected: format!("{n_obs} rows (one per observed frame)"),
            got: format!("{}x{}", observed_latent.nrows(), q),
        });
    }
    if segment_starts.iter().any(|&s| s >= n.max(1))
        || segment_starts.windows(2).any(|w| w[1] <= w[0])
    {
        return Err(Error::InvalidMask(format!(
            "segment starts {segment_starts:?} for {n} frames"
        )));
    }
    let mut x = Array2::zeros((n, q));
    let mut k = 0;
    for (i, &is_missing) in missing.iter().enumerate() {
        if !is_missing {
            x.row_mut(i).assign(&observed_latent.row(k));
            k += 1;
        }
    }
    for (s, &start) in segment_starts.iter().enumerate() {
        let end = segment_starts.get(s + 1).copied().unwrap_or(n);
        let mut t = start;
        while t < end {
            if !missing[t] {
                t += 1;
                continue;
            }
            let gap_start = t;
            while t < end && missing[t] {
                t += 1;
            }
            let before = (gap_start > start).then(|| gap_start - 1);
            let after = (t < end).then_some(t);
            for i in gap_start..t {
                let row = match (before, after) {
                    (Some(a), Some(b)) => {
                        let f = (i - a) as f64 / (b - a) as f64;
                        &x.row(a) * (1.0 - f) + &x.row(b) * f
                    }
                    (Some(a), None) => x.row(a).to_owned(),
                    (None, Some(b)) => x.row(b).to_owned(),
                    (None, None) => Array1::zeros(q),
                };
                x.row_mut(i).assign(&row);
            }
        }
    }
    Ok(x)
}

impl Gidrm {
    /// A builder with the defaults of [`Gidrm::default`].
    pub fn builder() -> GidrmBuilder {
        GidrmBuilder::default()
    }

    /// Latent dimension q.
    pub fn latent_dim(&self) -> usize {
        self.latent_dim
    }

    /// Outer x inner iteration counts.
    pub fn iterations(&self) -> (usize, usize) {
        (self.outer_iterations, self.inner_iterations)
    }

    /// Fit from whitened PCA and the configured hyperparameters.
    pub fn fit(&self, data: &TrainingSet) -> Result<GidrmModel> {
        self.fit_with(data, Start::default(), &mut |_| {})
    }

    /// Fit from a given start, reporting each outer iteration to `observer`.
    pub fn fit_with(
        &self,
        data: &TrainingSet,
        start: Start,
        observer: &mut dyn FnMut(&Progress),
    ) -> Result<GidrmModel> {
        let clock = Instant::now();
        let q = self.latent_dim;
        data.validate(q)?;
        let (n, d) = data.y.dim();
        let observed = data.observed();
        let y_obs = data.y.select(Axis(0), &observed);
        let mean = y_obs.mean_axis(Axis(0)).expect("at least two observed rows");
        let y_centred = &y_obs - &mean;

        let latent = match start.latent {
            Some(x) => {
                if x.dim() != (n, q) {
                    return Err(Error::Shape {
                        what: "initial latent points",
                        expected: format!("{n}x{q}"),
                        got: format!("{}x{}", x.nrows(), x.ncols()),
                    });
                }
                crate::error::check_finite("initial latent points", x.view())?;
                x
            }
            None => {
                let xo = whitened_pca(y_centred.view(), q)?;
                interpolate_missing_latent(xo.view(), &data.missing, &data.segment_starts)?
            }
        };
        let hyper = start.hyper.unwrap_or(self.hyper);
        hyper.validate()?;
        let free_rows: Vec<usize> = match &self.freedom {
            LatentFreedom::Free => (0..n).collect(),
            LatentFreedom::Fixed => Vec::new(),
            LatentFreedom::FixedRows(mask) => {
                if mask.len() != n {
                    return Err(Error::Shape {
                        what: "fixed-rows mask",
                        expected: format!("{n} entries"),
                        got: mask.len().to_string(),
                    });
                }
                (0..n).filter(|&i| !mask[i]).collect()
            }
        };
        let lambda = self.dynamics_weight.value(d, q);
        let layout = Layout::new(n, q, &data.missing, &data.segment_starts)?;
        let settings = ObjectiveSettings { lambda, kappa: self.kappa };
        let mut objective = Objective::new(
            layout.clone(),
            settings,
            y_centred.clone(),
            latent.clone(),
            free_rows,
            Array1::ones(d),
        )?;
        let mut theta = objective.pack(latent.view(), &hyper);

        let mut report = FitReport::default();
        let mut lbfgs = Lbfgs::new(
            theta.len(),
            LbfgsSettings { memory: self.lbfgs_memory, ..LbfgsSettings::default() },
        );
        let mut grad = vec![0.0; theta.len()];
        let mut evaluations = 0;
        let mut small_steps = 0;
        let mut previous = f64::INFINITY;
        for outer in 0..self.outer_iterations {
            let w = objective.closed_form_w(&theta).map_err(|e| at_outer(e, outer))?;
            objective.set_w(w);
            if outer == 0 {
                report.initial_objective =
                    objective.evaluate(&theta, None).map_err(|e| at_outer(e, outer))?;
            }
            let (next, value, grad_norm, iters, stopped) = match self.optimizer {
                Optimizer::Lbfgs => {
                    let (value, iters, stop) = lbfgs
                        .minimize(&mut theta, &mut grad, self.inner_iterations, |p, g| {
                            objective.evaluate(p, Some(g))
                        })
                        .map_err(|e| at_outer(e, outer))?;
                    let norm = grad.iter().map(|v| v * v).sum::<f64>().sqrt();
                    evaluations = lbfgs.evaluations;
                    (theta.clone(), value, norm, iters, stop == Stop::LineSearch)
                }
                Optimizer::ArgminLbfgs => {
                    self.inner_run(&objective, theta.clone(), outer, &mut evaluations)?
                }
            };
            theta = next;
            report.inner_iterations += iters;
            report.line_search_stops += usize::from(stopped);
            report.outer_iterations = outer + 1;
            report.objective_history.push(value);
            observer(&Progress {
                outer,
                objective: value,
                gradient_norm: grad_norm,
                evaluations,
                elapsed: clock.elapsed(),
            });
            // A line search that finds no decrease even along steepest descent means the
            // objective is flat to rounding: count it like a negligible step.
            if stopped || previous - value <= self.tolerance * (1.0 + value.abs()) {
                small_steps += 1;
                if small_steps >= 2 {
                    report.converged = true;
                    break;
                }
            } else {
                small_steps = 0;
            }
            previous = value;
        }
        let w = objective.closed_form_w(&theta)?;
        objective.set_w(w.clone());
        let final_objective = objective.evaluate(&theta, None)?;
        report.final_objective = final_objective;
        report.evaluations = evaluations;
        report.max_jitter = objective.max_jitter();
        let (latent, hyper) = objective.unpack(&theta);
        report.seconds = clock.elapsed().as_secs_f64();
        GidrmModel::assemble(latent, hyper, w, mean, y_centred, layout, lambda, self.kappa, report)
    }

    /// One inner L-BFGS run from `theta`: returns the new parameters, their objective and
    /// gradient norm, the iterations used and whether the line search stopped it.
    fn inner_run(
        &self,
        objective: &Objective,
        theta: Vec<f64>,
        outer: usize,
        evaluations: &mut usize,
    ) -> Result<(Vec<f64>, f64, f64, usize, bool)> {
        let problem = Problem::new(objective);
        // Evaluate the start first: a failure here is a genuine error of the model.
        let (v0, g0) = problem.eval(&theta).map_err(|_| {
            at_outer(
                problem
                    .failure
                    .borrow_mut()
                    .take()
                    .unwrap_or(Error::Optimizer { outer, message: "evaluation failed".into() }),
                outer,
            )
        })?;
        let _ = v0;
        // The first L-BFGS step is steepest descent with unit length; scale it so it moves
        // the parameters by at most 1 (the gradient norm is in the thousands on real data).
        let g0_norm = g0.iter().map(|g| g * g).sum::<f64>().sqrt();
        let linesearch = MoreThuenteLineSearch::new()
            .with_bounds(1e-20, 1e20)
            .map_err(|e| Error::Optimizer { outer, message: e.to_string() })?;
        let mut linesearch = linesearch;
        argmin::solver::linesearch::LineSearch::initial_step_length(
            &mut linesearch,
            (1.0 / g0_norm).min(1.0),
        )
        .map_err(|e| Error::Optimizer { outer, message: e.to_string() })?;
        let solver = LBFGS::new(linesearch, self.lbfgs_memory)
            .with_tolerance_grad(1e-12)
            .and_then(|s| s.with_tolerance_cost(1e-15))
            .map_err(|e| Error::Optimizer { outer, message: e.to_string() })?;
        let result = Executor::new(Borrowed(&problem), solver)
            .configure(|state| state.param(theta).max_iters(self.inner_iterations as u64))
            .run();
        let (iters, stopped) = match &result {
            Ok(r) => (r.state().get_iter() as usize, false),
            Err(_) => (self.inner_iterations, true),
        };
        *evaluations += problem.evaluations.get();
        if let Some(e) = problem.failure.borrow_mut().take() {
            if matches!(e, Error::Diverged { .. } | Error::NonFinite { .. })
                && problem.best.borrow().is_none()
            {
                return Err(at_outer(e, outer));
            }
        }
        let (value, best, grad) = problem
            .best
            .borrow_mut()
            .take()
            .ok_or(Error::Optimizer { outer, message: "no successful evaluation".into() })?;
        let grad_norm = grad.iter().map(|g| g * g).sum::<f64>().sqrt();
        if !value.is_finite() || best.iter().any(|v| !v.is_finite()) {
            return Err(Error::Diverged {
                outer,
                reason: "non-finite objective or parameters".into(),
            });
        }
        Ok((best, value, grad_norm, iters, stopped))
    }
}

fn at_outer(e: Error, outer: usize) -> Error {
    match e {
        Error::Diverged { reason, .. } => Error::Diverged { outer, reason },
        Error::Optimizer { message, .. } => Error::Optimizer { outer, message },
        other => other,
    }
}

/// Weight of the prior `|x|^2 / 2` in [`GidrmModel::project_objective`]: tiny, so it
/// only matters where the data term is flat (far from every training point).
pub const PROJECT_PRIOR: f64 = 1e-6;

/// What [`GidrmModel::project_with`] minimises for each pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum ProjectionCost {
    /// `E(x) = 1/2 sum_d w_d^2 (f(x)_d - y_d)^2` (+ the tiny prior): the pose error alone.
    /// The default, [`GidrmModel::project`].
    #[default]
    Weighted,
    /// The negative log predictive density of the pose, `E(x) / s(x) + D/2 ln s(x)` (+ the
    /// tiny prior), with `s(x) = k(x, x) - k_x^T K_Y^-1 k_x` the predictive variance
    /// (noise included; channel d's is `s / w_d^2`). The `ln s` term keeps x near the
    /// training points, where f is trustworthy, instead of wherever an off-path
    /// combination of kernels happens to match the pose (what the GP-LVM does to map a
    /// pose back). Costs a solve with K_Y per evaluation.
    Likelihood,
    /// `1/2 |f(x) - y|^2` (+ the tiny prior): the pose error with every channel weighted
    /// alike, in the caller's units. W is ~ 1 / (channel scale), so the weighted cost lets
    /// channels that barely move (and their noise) dominate; this one does not.
    Unweighted,
}

/// The mean and variance of the mapping f at some latent points.
#[derive(Debug, Clone)]
pub struct Prediction {
    /// Mean poses (M x D), in the caller's units (the data mean added back).
    pub mean: Array2<f64>,
    /// Predictive variance per point before the channel scales (M): channel d's variance
    /// is `variance / w_d^2`. It includes the noise 1/beta2.
    pub variance: Array1<f64>,
}

/// A fitted GIDRM.
#[derive(Debug, Clone)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct GidrmModel {
    latent: Array2<f64>,
    hyper: Hyperparameters,
    w: Array1<f64>,
    mean: Array1<f64>,
    y_centred: Array2<f64>,
    layout: Layout,
    lambda: f64,
    kappa: f64,
    report: FitReport,
    // Caches for prediction, computed once at the end of the fit.
    latent_observed: Array2<f64>,
    chol_y: Cholesky,
    /// K_Y^-1 Y (No x D).
    weights_y: Array2<f64>,
    dyn_inputs: Array2<f64>,
    /// K_X^-1 Xout (Np x q).
    weights_x: Array2<f64>,
}

impl GidrmModel {
    #[allow(clippy::too_many_arguments)]
    fn assemble(
        latent: Array2<f64>,
        hyper: Hyperparameters,
        w: Array1<f64>,
        mean: Array1<f64>,
        y_centred: Array2<f64>,
        layout: Layout,
        lambda: f64,
        kappa: f64,
        report: FitReport,
    ) -> Result<Self> {
        let latent_observed = latent.select(Axis(0), &layout.observed);
        let chol_y =
            Cholesky::factor(hyper.observation.matrix(latent_observed.view()).view(), "K_Y")?;
        let weights_y = chol_y.solve(y_centred.view())?;
        let dyn_inputs = latent.select(Axis(0), &layout.pairs_in);
        let dyn_outputs = latent.select(Axis(0), &layout.pairs_out);
        let chol_x = Cholesky::factor(hyper.dynamics.matrix(dyn_inputs.view()).view(), "K_X")?;
        let weights_x = chol_x.solve(dyn_outputs.view())?;
        Ok(Self {
            latent,
            hyper,
            w,
            mean,
            y_centred,
            layout,
            lambda,
            kappa,
            report,
            latent_observed,
            chol_y,
            weights_y,
            dyn_inputs,
            weights_x,
        })
    }

    /// Latent points (N x q), one per frame (missing frames included).
    pub fn latent(&self) -> ArrayView2<'_, f64> {
        self.latent.view()
    }
    /// Kernel hyperparameters.
    pub fn hyperparameters(&self) -> &Hyperparameters {
        &self.hyper
    }
    /// Channel scales W (D).
    pub fn w(&self) -> &Array1<f64> {
        &self.w
    }
    /// Channel means of the observed frames (added back on output).
    pub fn mean(&self) -> &Array1<f64> {
        &self.mean
    }
    /// Dynamics weight lambda used.
    pub fn lambda(&self) -> f64 {
        self.lambda
    }
    /// kappa used.
    pub fn kappa(&self) -> f64 {
        self.kappa
    }
    /// The data layout (observed frames, dynamics pairs, segments).
    pub fn layout(&self) -> &Layout {
        &self.layout
    }
    /// What the fit did (objectives, iterations, evaluations, jitter, time).
    pub fn report(&self) -> &FitReport {
        &self.report
    }
    /// Final objective value.
    pub fn objective(&self) -> f64 {
        self.report.final_objective
    }
    /// Number of channels D.
    pub fn n_channels(&self) -> usize {
        self.mean.len()
    }
    /// Latent dimension q.
    pub fn latent_dim(&self) -> usize {
        self.latent.ncols()
    }

    fn check_latent(&self, x: ArrayView2<'_, f64>) -> Result<()> {
        if x.ncols() != self.latent_dim() {
            return Err(Error::Shape {
                what: "latent points",
                expected: format!("M x {}", self.latent_dim()),
                got: format!("{}x{}", x.nrows(), x.ncols()),
            });
        }
        crate::error::check_finite("latent points", x)
    }

    /// The mapping f (eq. 4) at latent points `x` (M x q): mean poses and variance.
    pub fn predict(&self, x: ArrayView2<'_, f64>) -> Result<Prediction> {
        self.check_latent(x)?;
        let kx = self.hyper.observation.cross(x, self.latent_observed.view()); // M x No
        let mean = kx.dot(&self.weights_y) + &self.mean;
        let v = self.chol_y.solve(kx.t())?;
        let quad = (&kx * &v.t()).sum_axis(Axis(1));
        let kss = self.hyper.observation.self_covariance();
        let variance = quad.mapv(|s| (kss - s).max(0.0));
        Ok(Prediction { mean, variance })
    }

    /// Mean poses f(x) at latent points `x` (M x q), in the caller's units.
    pub fn predict_mean(&self, x: ArrayView2<'_, f64>) -> Result<Array2<f64>> {
        self.check_latent(x)?;
        let kx = self.hyper.observation.cross(x, self.latent_observed.view());
        Ok(kx.dot(&self.weights_y) + &self.mean)
    }

    /// The projection objective of one pose `y` (D, caller units) at latent point `x`
    /// (q), and its gradient in x:
    ///
    /// `E(x) = 1/2 sum_d w_d^2 (f(x)_d - y_d)^2 + PROJECT_PRIOR/2 |x|^2`,
    ///
    /// with f the mean mapping ([`GidrmModel::predict_mean`]) and w the channel scales
    /// (the GIDRM's per-channel precisions are proportional to w_d^2, so this is the
    /// model's own weighting of the channels). The gradient is analytic:
    /// `df/dx = sum_i (K_Y^-1 Y)_i dk(x, x_i)/dx` with `dk/dx = -beta1 (x - x_i) k(x, x_i)`.
    /// The tiny prior ([`PROJECT_PRIOR`]) only keeps x from drifting where f is flat
    /// (far from the training points, where f is the mean pose); it is negligible
    /// near the data. Exposed for tests and for callers building their own search.
    pub fn project_objective(
        &self,
        x: ArrayView1<'_, f64>,
        y: ArrayView1<'_, f64>,
    ) -> Result<(f64, Array1<f64>)> {
        self.project_objective_with(x, y, ProjectionCost::Weighted)
    }

    /// [`GidrmModel::project_objective`] for either [`ProjectionCost`].
    pub fn project_objective_with(
        &self,
        x: ArrayView1<'_, f64>,
        y: ArrayView1<'_, f64>,
        cost: ProjectionCost,
    ) -> Result<(f64, Array1<f64>)> {
        self.check_latent(x.insert_axis(Axis(0)))?;
        self.check_pose(y.insert_axis(Axis(0)), "pose to project")?;
        let mut g = vec![0.0; x.len()];
        let yc = &y - &self.mean;
        let v = self.project_eval(&x.to_vec(), yc.view(), &mut g, cost)?;
        Ok((v, Array1::from(g)))
    }

    fn check_pose(&self, y: ArrayView2<'_, f64>, what: &'static str) -> Result<()> {
        if y.ncols() != self.n_channels() {
            return Err(Error::Shape {
                what,
                expected: format!("M x {} (the model's channels)", self.n_channels()),
                got: format!("{}x{}", y.nrows(), y.ncols()),
            });
        }
        crate::error::check_finite(what, y)
    }

    /// The cost and its gradient (into `g`) for a centred pose `yc` = y - mean.
    fn project_eval(
        &self,
        x: &[f64],
        yc: ArrayView1<'_, f64>,
        g: &mut [f64],
        cost: ProjectionCost,
    ) -> Result<f64> {
        let beta1 = self.hyper.observation.inv_width;
        let xo = &self.latent_observed;
        let k: Vec<f64> = xo
            .rows()
            .into_iter()
            .map(|xi| {
                (-0.5 * beta1 * xi.iter().zip(x).map(|(a, b)| (a - b) * (a - b)).sum::<f64>()).exp()
            })
            .collect();
        // f(x) - mean = sum_i k_i A_i, A = K_Y^-1 Y_centred.
        let mut f = Array1::<f64>::zeros(self.n_channels());
        for (ki, ai) in k.iter().zip(self.weights_y.rows()) {
            f.scaled_add(*ki, &ai);
        }
        let mut value = 0.0;
        let mut r = Array1::<f64>::zeros(self.n_channels());
        for d in 0..r.len() {
            let e = f[d] - yc[d];
            let w2 = if cost == ProjectionCost::Unweighted { 1.0 } else { self.w[d] * self.w[d] };
            value += 0.5 * w2 * e * e;
            r[d] = w2 * e;
        }
        // dE/dx = sum_i (A_i . r) (-beta1) k_i (x - x_i).
        let mut c = self.weights_y.dot(&r);
        let prior = 0.5 * PROJECT_PRIOR * x.iter().map(|v| v * v).sum::<f64>();
        let total = match cost {
            ProjectionCost::Weighted | ProjectionCost::Unweighted => value,
            ProjectionCost::Likelihood => {
                // L = E / s + D/2 ln s; ds/dx = sum_i (-2 v_i) dk_i/dx with v = K_Y^-1 k.
                let kv = Array1::from(k.clone());
                let v = self.chol_y.solve_vec(&kv)?;
                let s = (self.hyper.observation.self_covariance() - kv.dot(&v)).max(1e-300);
                let dl_ds = -value / (s * s) + 0.5 * self.n_channels() as f64 / s;
                // dL/dx = sum_i [c_i / s - 2 dl_ds v_i] dk_i/dx.
                c.zip_mut_with(&v, |ci, &vi| *ci = *ci / s - 2.0 * dl_ds * vi);
                value / s + 0.5 * self.n_channels() as f64 * s.ln()
            }
        };
        for (j, gj) in g.iter_mut().enumerate() {
            *gj = PROJECT_PRIOR * x[j];
        }
        for (i, xi) in xo.rows().into_iter().enumerate() {
            let s = -beta1 * c[i] * k[i];
            for (j, gj) in g.iter_mut().enumerate() {
                *gj += s * (x[j] - xi[j]);
            }
        }
        Ok(total + prior)
    }

    /// Project poses onto the model: for each row y_k of `y` (M x D, caller units), the
    /// latent point x minimising [`GidrmModel::project_objective`] (the channel-weighted
    /// squared error between f(x) and y_k, plus a negligible prior), found by the crate's
    /// L-BFGS with the analytic gradient, at most `iterations` steps from row k of
    /// `start` (M x q). A local search: the start decides which branch of the latent
    /// path it lands on (the IDRPPO back-mapping g is a good start, see
    /// [`crate::Model::transfer_projected`]). The result never has a higher objective
    /// than its start; `iterations = 0` returns `start`.
    pub fn project(
        &self,
        y: ArrayView2<'_, f64>,
        start: ArrayView2<'_, f64>,
        iterations: usize,
    ) -> Result<Array2<f64>> {
        self.project_with(y, start, iterations, ProjectionCost::Weighted)
    }

    /// For each pose (rows of `y`, M x D, caller units), the latent point of the observed
    /// training frame nearest to it in the distance of `cost`: `sum_d w_d^2 (y_d - y_id)^2`,
    /// or plain Euclidean for [`ProjectionCost::Unweighted`]. A global (nearest-frame)
    /// start for [`GidrmModel::project_with`].
    pub fn nearest_training_latent(
        &self,
        y: ArrayView2<'_, f64>,
        cost: ProjectionCost,
    ) -> Result<Array2<f64>> {
        self.check_pose(y, "poses")?;
        let w2 = if cost == ProjectionCost::Unweighted {
            Array1::ones(self.n_channels())
        } else {
            self.w.mapv(|v| v * v)
        };
        let mut out = Array2::zeros((y.nrows(), self.latent_dim()));
        for (k, yk) in y.rows().into_iter().enumerate() {
            let yc = &yk - &self.mean;
            let mut best = (f64::INFINITY, 0);
            for (i, yi) in self.y_centred.rows().into_iter().enumerate() {
                let d: f64 = yi
                    .iter()
                    .zip(yc.iter())
                    .zip(w2.iter())
                    .map(|((a, b), w)| w * (a - b) * (a - b))
                    .sum();
                if d < best.0 {
                    best = (d, i);
                }
            }
            out.row_mut(k).assign(&self.latent_observed.row(best.1));
        }
        Ok(out)
    }

    /// [`GidrmModel::project`] with a choice of [`ProjectionCost`].
    pub fn project_with(
        &self,
        y: ArrayView2<'_, f64>,
        start: ArrayView2<'_, f64>,
        iterations: usize,
        cost: ProjectionCost,
    ) -> Result<Array2<f64>> {
        self.check_pose(y, "poses to project")?;
        let q = self.latent_dim();
        if start.dim() != (y.nrows(), q) {
            return Err(Error::Shape {
                what: "projection start",
                expected: format!("{}x{q} (one latent point per pose)", y.nrows()),
                got: format!("{}x{}", start.nrows(), start.ncols()),
            });
        }
        crate::error::check_finite("projection start", start)?;
        let mut out = start.to_owned();
        if iterations == 0 {
            return Ok(out);
        }
        let mut grad = vec![0.0; q];
        for (k, yk) in y.rows().into_iter().enumerate() {
            let yc = &yk - &self.mean;
            let mut x = start.row(k).to_vec();
            let mut lbfgs = Lbfgs::new(q, LbfgsSettings::default());
            lbfgs.minimize(&mut x, &mut grad, iterations, |p, g| {
                self.project_eval(p, yc.view(), g, cost)
            })?;
            if let Some(j) = x.iter().position(|v| !v.is_finite()) {
                return Err(Error::NonFinite { what: "projected latent points", row: k, col: j });
            }
            out.row_mut(k).assign(&Array1::from(x));
        }
        Ok(out)
    }

    /// Mean pose f(x) at one latent point.
    pub fn predict_one(&self, x: ArrayView1<'_, f64>) -> Result<Array1<f64>> {
        let m = self.predict_mean(x.insert_axis(Axis(0)))?;
        Ok(m.row(0).to_owned())
    }

    /// Dynamics mean: x_{t+1} = Xout^T K_X^-1 k_X(x_t).
    pub fn dynamics_mean(&self, x: ArrayView1<'_, f64>) -> Result<Array1<f64>> {
        self.check_latent(x.insert_axis(Axis(0)))?;
        Ok(self.dynamics_step(x))
    }

    /// Dynamics mean at `x` and its Jacobian `J[a][b] = d mean_a / d x_b` (q x q), for
    /// callers that optimise latent paths under the learned dynamics.
    pub fn dynamics_mean_jacobian(
        &self,
        x: ArrayView1<'_, f64>,
    ) -> Result<(Array1<f64>, Array2<f64>)> {
        self.check_latent(x.insert_axis(Axis(0)))?;
        let dk = self.hyper.dynamics;
        let q = self.latent_dim();
        let mut mean = Array1::zeros(q);
        let mut jac = Array2::zeros((q, q));
        for (j, xj) in self.dyn_inputs.rows().into_iter().enumerate() {
            let e = dk.rbf_amplitude * (-0.5 * dk.rbf_inv_width * sq_dist(x, xj)).exp();
            let k = e + dk.linear * x.dot(&xj);
            let wj = self.weights_x.row(j);
            mean.scaled_add(k, &wj);
            // d k_j / d x = -alpha2 e (x - x_j) + alpha3 x_j
            for b in 0..q {
                let dkb = -dk.rbf_inv_width * e * (x[b] - xj[b]) + dk.linear * xj[b];
                for a in 0..q {
                    jac[[a, b]] += wj[a] * dkb;
                }
            }
        }
        Ok((mean, jac))
    }

    fn dynamics_step(&self, x: ArrayView1<'_, f64>) -> Array1<f64> {
        let k = self.hyper.dynamics.cross_one(x, self.dyn_inputs.view());
        self.weights_x.t().dot(&k)
    }

    /// Roll the dynamics mean forward `n` steps from `x0`: returns n x q (x_1 .. x_n).
    pub fn rollout(&self, x0: ArrayView1<'_, f64>, n: usize) -> Result<Array2<f64>> {
        self.check_latent(x0.insert_axis(Axis(0)))?;
        let q = self.latent_dim();
        let mut out = Array2::zeros((n, q));
        let mut x = x0.to_owned();
        for t in 0..n {
            x = self.dynamics_step(x.view());
            if x.iter().any(|v| !v.is_finite()) {
                return Err(Error::Diverged {
                    outer: t,
                    reason: "dynamics rollout became non-finite".into(),
                });
            }
            out.row_mut(t).assign(&x);
        }
        Ok(out)
    }

    /// The dynamics kernel (for callers who build on the latent dynamics).
    pub fn dynamics_kernel(&self) -> DynamicsKernel {
        self.hyper.dynamics
    }

    /// The latent point of the training frame nearest to `x`, and its index.
    pub fn nearest_frame(&self, x: ArrayView1<'_, f64>) -> usize {
        let mut best = (f64::INFINITY, 0);
        for (i, row) in self.latent.rows().into_iter().enumerate() {
            let d = sq_dist(x, row);
            if d < best.0 {
                best = (d, i);
            }
        }
        best.1
    }
}
