//! The fit loop (`docs/model.md` section 2): the original code's schedule, `outer` times
//! { W in closed form; `inner` L-BFGS steps on `[X, ln beta, ln alpha]` }, stopping early
//! once the objective stops changing.

use std::time::Instant;

use ndarray::{Array1, Array2, Axis};

use super::init::{interpolate_missing_latent, start_with_entry_mask, whitened_pca};
use super::model::GidrmModel;
use super::params::{Approximation, Gidrm, LatentFreedom, Optimizer};
use super::training::TrainingSet;
use crate::error::{Error, Result};
use crate::likelihood::{
    Hyperparameters, Layout, MaskedData, MaskedObjective, Objective, ObjectiveSettings,
    SparseObjective,
};
use crate::observer::{Observer, Progress, Silent, Stage};
use crate::optim::{argmin_lbfgs, Lbfgs, LbfgsSettings, Stop};

/// Where a fit starts: latent points and hyperparameters (both optional).
#[derive(Debug, Clone, Default)]
pub struct Start {
    /// Initial latent points (N x q); `None` = whitened PCA of the observed rows, with
    /// missing frames' points interpolated linearly between the nearest observed ones.
    pub latent: Option<Array2<f64>>,
    /// Initial hyperparameters; `None` = the parameters' own.
    pub hyper: Option<Hyperparameters>,
    /// Initial inducing points of a sparse fit (M x q, 1 <= M <= N); `None` = k-means on
    /// the starting latent points with the configured M. Given, they replace that start
    /// and their count M replaces the configured one (a warm start keeps its Z); a dense
    /// fit ignores them.
    pub inducing: Option<Array2<f64>>,
}

impl Start {
    /// Warm start from a previous fit: its latent points, hyperparameters and, for a
    /// sparse model, its inducing points.
    pub fn warm(model: &GidrmModel) -> Self {
        Self {
            latent: Some(model.latent().to_owned()),
            hyper: Some(*model.hyperparameters()),
            inducing: model.inducing().map(|z| z.to_owned()),
        }
    }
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

/// What the fit loop needs of an objective, dense (masked) or sparse.
pub(crate) trait FitObjective {
    /// The closed-form channel scales at `theta`.
    fn closed_form_w(&self, theta: &[f64]) -> Result<Array1<f64>>;
    /// Set the channel scales.
    fn set_w(&mut self, w: Array1<f64>) -> Result<()>;
    /// The value at `theta` and, with `grad`, its gradient.
    fn evaluate(&self, theta: &[f64], grad: Option<&mut [f64]>) -> Result<f64>;
    /// Largest jitter any factorisation needed.
    fn max_jitter(&self) -> f64;
    /// The dense whole-frame objective, for the argmin optimiser (`None` otherwise).
    fn as_whole_frame(&self) -> Option<&Objective>;
}

impl FitObjective for MaskedObjective {
    fn closed_form_w(&self, theta: &[f64]) -> Result<Array1<f64>> {
        MaskedObjective::closed_form_w(self, theta)
    }
    fn set_w(&mut self, w: Array1<f64>) -> Result<()> {
        MaskedObjective::set_w(self, w)
    }
    fn evaluate(&self, theta: &[f64], grad: Option<&mut [f64]>) -> Result<f64> {
        MaskedObjective::evaluate(self, theta, grad)
    }
    fn max_jitter(&self) -> f64 {
        MaskedObjective::max_jitter(self)
    }
    fn as_whole_frame(&self) -> Option<&Objective> {
        MaskedObjective::as_whole_frame(self)
    }
}

impl FitObjective for SparseObjective {
    fn closed_form_w(&self, theta: &[f64]) -> Result<Array1<f64>> {
        SparseObjective::closed_form_w(self, theta)
    }
    fn set_w(&mut self, w: Array1<f64>) -> Result<()> {
        SparseObjective::set_w(self, w);
        Ok(())
    }
    fn evaluate(&self, theta: &[f64], grad: Option<&mut [f64]>) -> Result<f64> {
        SparseObjective::evaluate(self, theta, grad)
    }
    fn max_jitter(&self) -> f64 {
        SparseObjective::max_jitter(self)
    }
    fn as_whole_frame(&self) -> Option<&Objective> {
        None
    }
}

/// Everything the loop needs, prepared and checked from the data and the start.
struct Prepared {
    objective: MaskedObjective,
    theta: Vec<f64>,
    mean: Array1<f64>,
    y_observed: Array2<f64>,
    lambda: f64,
}

/// The checked start of a fit, before any objective is built.
pub(crate) struct StartPoint {
    pub(crate) latent: Array2<f64>,
    pub(crate) mean: Array1<f64>,
    pub(crate) y_observed: Array2<f64>,
    pub(crate) y_centred: Array2<f64>,
    pub(crate) hyper: Hyperparameters,
    pub(crate) free_rows: Vec<usize>,
    pub(crate) lambda: f64,
}

/// One inner run's outcome.
struct Inner {
    value: f64,
    iterations: usize,
    line_search_stop: bool,
}

impl Gidrm {
    /// Fit from whitened PCA and the configured hyperparameters, silently.
    pub fn fit(&self, data: &TrainingSet) -> Result<GidrmModel> {
        self.fit_with(data, Start::default(), &mut Silent)
    }

    /// Fit from a given start, reporting each outer iteration to `observer`
    /// (stage [`Stage::Gidrm`]). With [`Approximation::Sparse`], the sparse fit
    /// (`docs/model.md` section 2.2): the inducing points start at [`Start::inducing`] or
    /// by k-means on the starting latent points and are optimised with them; the model
    /// predicts from them ([`GidrmModel::inducing`]).
    ///
    /// Errors for a sparse choice: [`Error::InvalidParameter`] for M outside 1..=N, an
    /// entry-wise mask or [`Optimizer::ArgminLbfgs`] (dense objective only),
    /// [`Error::Shape`] for start inducing points that are not M x q.
    pub fn fit_with(
        &self,
        data: &TrainingSet,
        start: Start,
        observer: &mut dyn Observer,
    ) -> Result<GidrmModel> {
        self.fit_staged(data, start, Stage::Gidrm, observer)
    }

    /// [`Gidrm::fit_with`] reporting under `stage` (the IDRPPO steps).
    pub(crate) fn fit_staged(
        &self,
        data: &TrainingSet,
        start: Start,
        stage: Stage,
        observer: &mut dyn Observer,
    ) -> Result<GidrmModel> {
        let clock = Instant::now();
        // Parameters from a builder are checked already; deserialised ones are not.
        self.check()?;
        if let Approximation::Sparse { inducing } = self.approximation {
            let (parts, mut report) =
                self.fit_sparse_parts(data, start, inducing, stage, observer)?;
            report.seconds = clock.elapsed().as_secs_f64();
            return GidrmModel::assemble(parts, Some(report));
        }
        let mut p = self.prepare(data, start)?;
        let (mut report, w) = self.run_schedule(&mut p.objective, &mut p.theta, stage, observer)?;
        let (latent, hyper) = p.objective.unpack(&p.theta)?;
        report.seconds = clock.elapsed().as_secs_f64();
        // f is built on the completely observed frames; a partly observed frame enters
        // the model through its fitted latent point.
        let missing: Vec<bool> = data.incomplete();
        GidrmModel::assemble(
            super::model::Parts {
                latent,
                hyper,
                w,
                mean: p.mean,
                y_observed: p.y_observed,
                missing,
                segment_starts: data.segment_starts().to_vec(),
                lambda: p.lambda,
                kappa: self.kappa,
                inducing: None,
            },
            Some(report),
        )
    }

    /// The schedule on any objective: `outer` times { closed-form W; an inner run },
    /// stopping early, then a last W update. Returns the report (but for its seconds)
    /// and the final W; `theta` ends at the fitted parameters.
    pub(crate) fn run_schedule<O: FitObjective>(
        &self,
        objective: &mut O,
        theta: &mut Vec<f64>,
        stage: Stage,
        observer: &mut dyn Observer,
    ) -> Result<(FitReport, Array1<f64>)> {
        let mut report = FitReport::default();
        let mut lbfgs = Lbfgs::new(
            theta.len(),
            LbfgsSettings { memory: self.lbfgs_memory, ..LbfgsSettings::default() },
        );
        let mut grad = vec![0.0; theta.len()];
        let mut small_steps = 0;
        let mut previous = f64::INFINITY;
        let max = self.iterations.outer;
        for outer in 0..max {
            let w = objective.closed_form_w(theta).map_err(|e| at_outer(e, outer))?;
            objective.set_w(w)?;
            if outer == 0 {
                report.initial_objective =
                    objective.evaluate(theta, None).map_err(|e| at_outer(e, outer))?;
            }
            let inner = self
                .inner_run(&*objective, theta, &mut grad, &mut lbfgs, &mut report)
                .map_err(|e| at_outer(e, outer))?;
            let value = inner.value;
            report.inner_iterations += inner.iterations;
            report.line_search_stops += usize::from(inner.line_search_stop);
            report.outer_iterations = outer + 1;
            report.objective_history.push(value);
            observer.observe(&Progress {
                stage,
                iteration: outer,
                max_iterations: max,
                objective: value,
            });
            // A line search that finds no decrease even along steepest descent means the
            // objective is flat to rounding: count it like a negligible step.
            if inner.line_search_stop || previous - value <= self.tolerance * (1.0 + value.abs()) {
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
        let w = objective.closed_form_w(theta)?;
        objective.set_w(w.clone())?;
        report.final_objective = objective.evaluate(theta, None)?;
        report.max_jitter = objective.max_jitter();
        Ok((report, w))
    }

    /// Check the data and the start, and build the objective and the first parameters.
    fn prepare(&self, data: &TrainingSet, start: Start) -> Result<Prepared> {
        let StartPoint { latent, mean, y_observed, y_centred, hyper, free_rows, lambda } =
            self.start_point(data, start)?;
        let q = self.latent_dim;
        let (n, d) = data.y().dim();
        let settings = ObjectiveSettings { lambda, kappa: self.kappa };
        let objective = match data.entry_mask() {
            Some(mask) => {
                let all_centred = &data.y() - &mean;
                let masked = MaskedData {
                    latent_dim: q,
                    segment_starts: data.segment_starts(),
                    y: all_centred.view(),
                    mask,
                };
                MaskedObjective::new(masked, settings, latent.clone(), free_rows, Array1::ones(d))?
            }
            None => {
                let layout = Layout::new(n, q, data.missing(), data.segment_starts())?;
                let objective = Objective::new(
                    layout,
                    settings,
                    y_centred,
                    latent.clone(),
                    free_rows,
                    Array1::ones(d),
                )?;
                MaskedObjective::from_objective(objective, d, self.kappa)
            }
        };
        let theta = objective.pack(latent.view(), &hyper)?;
        Ok(Prepared { objective, theta, mean, y_observed, lambda })
    }

    /// Check the data and the start: the latent start, the channel means, the observed
    /// rows (raw and centred), the hyperparameters, the free rows and lambda.
    pub(crate) fn start_point(&self, data: &TrainingSet, start: Start) -> Result<StartPoint> {
        let q = self.latent_dim;
        data.validate(q)?;
        let (n, d) = data.y().dim();
        let observed = data.observed();
        let y_observed = data.y().select(Axis(0), &observed);
        let mean = match data.entry_mask() {
            Some(mask) => observed_entry_mean(data.y(), mask),
            None => y_observed.mean_axis(Axis(0)).ok_or(Error::TooFewFrames {
                what: "GIDRM fit (observed frames)",
                needed: 2,
                got: 0,
            })?,
        };
        let y_centred = &y_observed - &mean;
        let latent = match start.latent {
            Some(x) => {
                if x.dim() != (n, q) {
                    return Err(Error::Shape {
                        what: "initial latent points",
                        expected: format!("{n}x{q}"),
                        got: format!("{}x{}", x.nrows(), x.ncols()),
                    });
                }
                crate::error::check_input("initial latent points", x.view())?;
                x
            }
            None => {
                let xo = whitened_pca(y_centred.view(), q)?;
                match data.entry_mask() {
                    Some(mask) => {
                        start_with_entry_mask(xo.view(), data.y(), mask, data.segment_starts())?
                    }
                    None => interpolate_missing_latent(
                        xo.view(),
                        data.missing(),
                        data.segment_starts(),
                    )?,
                }
            }
        };
        let hyper = start.hyper.unwrap_or(self.hyper);
        hyper.validate()?;
        let free_rows = self.free_rows(n)?;
        let lambda = self.dynamics_weight.value(d, q);
        Ok(StartPoint { latent, mean, y_observed, y_centred, hyper, free_rows, lambda })
    }

    /// The latent rows the optimiser moves, from the latent freedom.
    fn free_rows(&self, n: usize) -> Result<Vec<usize>> {
        Ok(match &self.freedom {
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
        })
    }

    /// One inner run of the configured optimiser, updating `theta` in place.
    fn inner_run<O: FitObjective>(
        &self,
        objective: &O,
        theta: &mut Vec<f64>,
        grad: &mut [f64],
        lbfgs: &mut Lbfgs,
        report: &mut FitReport,
    ) -> Result<Inner> {
        let inner = self.iterations.inner;
        match self.optimizer {
            Optimizer::Lbfgs => {
                let (value, iterations, stop) =
                    lbfgs.minimize(theta, grad, inner, |p, g| objective.evaluate(p, Some(g)))?;
                report.evaluations = lbfgs.evaluations;
                Ok(Inner { value, iterations, line_search_stop: stop == Stop::LineSearch })
            }
            Optimizer::ArgminLbfgs => {
                let objective = objective.as_whole_frame().ok_or(Error::InvalidParameter {
                    name: "optimizer",
                    value: "ArgminLbfgs".to_string(),
                    reason: "the argmin optimiser takes the dense objective of whole-frame \
                             masks only; use Optimizer::Lbfgs for partly observed frames \
                             and sparse fits",
                })?;
                let run = argmin_lbfgs(objective, theta.clone(), self.lbfgs_memory, inner)?;
                *theta = run.theta;
                report.evaluations += run.evaluations;
                Ok(Inner {
                    value: run.value,
                    iterations: run.iterations,
                    line_search_stop: run.line_search_stop,
                })
            }
        }
    }
}

/// Each channel's mean over the frames where it is observed (`mask`: `true` = missing).
fn observed_entry_mean(
    y: ndarray::ArrayView2<'_, f64>,
    mask: ndarray::ArrayView2<'_, bool>,
) -> Array1<f64> {
    Array1::from_shape_fn(y.ncols(), |d| {
        let (sum, count) = y
            .column(d)
            .iter()
            .zip(mask.column(d))
            .filter(|(_, m)| !**m)
            .fold((0.0, 0usize), |(s, c), (v, _)| (s + v, c + 1));
        sum / count.max(1) as f64
    })
}

/// Errors from inside the loop, tagged with the outer iteration they happened at.
fn at_outer(e: Error, outer: usize) -> Error {
    match e {
        Error::Diverged { reason, .. } => Error::Diverged { outer, reason },
        Error::NonFiniteResult { what } => Error::Diverged { outer, reason: what },
        Error::Optimizer { message, .. } => Error::Optimizer { outer, message },
        other => other,
    }
}
