//! The fitted GIDRM: the mapping f (mean and variance, eq. 4), the latent dynamics and
//! rollouts. [`GidrmModel`] holds what defines the model (latent points, hyperparameters,
//! W, the data) and rebuilds every cache (Cholesky factors, weight vectors) from it.

use ndarray::{Array1, Array2, ArrayView1, ArrayView2, Axis};

use super::fit::FitReport;
use super::params::Approximation;
use super::predictor::{Predictor, TrainingRows};
use crate::error::{check_finite, Error, Result};
use crate::kernel::DynamicsKernel;
use crate::likelihood::{Hyperparameters, Layout};

/// Most entries a rollout may allocate (n steps x q): beyond it [`GidrmModel::rollout`]
/// refuses the request instead of exhausting memory.
pub const MAX_ROLLOUT_ENTRIES: usize = 1 << 27;

/// What defines a fitted GIDRM: everything else is rebuilt from it.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub(crate) struct Parts {
    /// Latent points, N x q.
    pub(crate) latent: Array2<f64>,
    /// Kernel hyperparameters.
    pub(crate) hyper: Hyperparameters,
    /// Channel scales (D).
    pub(crate) w: Array1<f64>,
    /// Channel means of the observed frames (D).
    pub(crate) mean: Array1<f64>,
    /// The observed training frames, in the caller's units (No x D).
    pub(crate) y_observed: Array2<f64>,
    /// Missing-frame mask (N).
    pub(crate) missing: Vec<bool>,
    /// First frame of each segment.
    pub(crate) segment_starts: Vec<usize>,
    /// Dynamics weight lambda.
    pub(crate) lambda: f64,
    /// kappa of the prior on w.
    pub(crate) kappa: f64,
    /// The inducing points of a sparse model (M x q); `None` for the dense model (and in
    /// JSON written before the sparse model existed).
    #[cfg_attr(feature = "serde", serde(default, skip_serializing_if = "Option::is_none"))]
    pub(crate) inducing: Option<Array2<f64>>,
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

/// A fitted GIDRM, dense or sparse ([`GidrmModel::approximation`]): every method works on
/// both; a sparse model predicts from its inducing points ([`GidrmModel::inducing`]) and
/// holds nothing N x N (`docs/model.md` section 2.2).
#[derive(Debug, Clone)]
pub struct GidrmModel {
    pub(crate) parts: Parts,
    report: FitReport,
    layout: Layout,
    pub(crate) y_centred: Array2<f64>,
    pub(crate) latent_observed: Array2<f64>,
    /// f's and the dynamics' bases, weights and variance factors.
    pub(crate) predictor: Predictor,
}

fn invalid(what: &str, reason: impl Into<String>) -> Error {
    Error::InvalidModel { what: what.to_string(), reason: reason.into() }
}

fn finite_all<'a>(what: &str, mut v: impl Iterator<Item = &'a f64>) -> Result<()> {
    if v.any(|x| !x.is_finite() || x.abs() > crate::error::MAX_INPUT_MAGNITUDE) {
        return Err(invalid(what, "holds a non-finite or overflowing value"));
    }
    Ok(())
}

impl Parts {
    /// Every size against the others, every value finite, precisions positive.
    fn validate(&self, what: &str) -> Result<()> {
        let (n, q) = self.latent.dim();
        let d = self.mean.len();
        let name = |s: &str| format!("{what}: {s}");
        if q == 0 || n == 0 {
            return Err(invalid(
                &name("latent"),
                format!("{n}x{q}: needs frames and latent_dim > 0"),
            ));
        }
        if d == 0 {
            return Err(invalid(&name("mean"), "no channels"));
        }
        if self.w.len() != d {
            return Err(invalid(&name("w"), format!("{} entries for {d} channels", self.w.len())));
        }
        if self.missing.len() != n {
            return Err(invalid(
                &name("missing"),
                format!("{} entries for {n} frames", self.missing.len()),
            ));
        }
        let n_obs = self.missing.iter().filter(|m| !**m).count();
        if self.y_observed.dim() != (n_obs, d) {
            return Err(invalid(
                &name("y_observed"),
                format!(
                    "{:?}, expected {n_obs}x{d} (observed frames x channels)",
                    self.y_observed.dim()
                ),
            ));
        }
        finite_all(&name("latent"), self.latent.iter())?;
        finite_all(&name("w"), self.w.iter())?;
        finite_all(&name("mean"), self.mean.iter())?;
        finite_all(&name("y_observed"), self.y_observed.iter())?;
        if let Some(z) = &self.inducing {
            if z.nrows() == 0 || z.nrows() > n || z.ncols() != q {
                return Err(invalid(
                    &name("inducing"),
                    format!(
                        "{:?}, expected M x {q} with 1 <= M <= {n} (inducing points, at most \
                         one per frame)",
                        z.dim()
                    ),
                ));
            }
            finite_all(&name("inducing"), z.iter())?;
        }
        if self.w.iter().any(|v| *v <= 0.0) {
            return Err(invalid(&name("w"), "channel scales must be positive"));
        }
        for (v, s) in [(self.lambda, "lambda"), (self.kappa, "kappa")] {
            if !(v.is_finite() && v > 0.0) {
                return Err(invalid(&name(s), format!("{v} must be finite and positive")));
            }
        }
        self.hyper.validate().map_err(|e| invalid(&name("hyperparameters"), e.to_string()))
    }
}

impl GidrmModel {
    /// Build the model from its defining parts, checking them and rebuilding the caches.
    pub(crate) fn assemble(parts: Parts, report: Option<FitReport>) -> Result<Self> {
        parts.validate("GIDRM")?;
        let (n, q) = parts.latent.dim();
        let layout = Layout::new(n, q, &parts.missing, &parts.segment_starts)
            .map_err(|e| invalid("GIDRM: segments", e.to_string()))?;
        if layout.pairs_in.is_empty() || layout.observed.len() < 2 {
            return Err(invalid("GIDRM: layout", "needs 2 observed frames and a dynamics pair"));
        }
        let y_centred = &parts.y_observed - &parts.mean;
        let latent_observed = parts.latent.select(Axis(0), &layout.observed);
        let dyn_inputs = parts.latent.select(Axis(0), &layout.pairs_in);
        let dyn_outputs = parts.latent.select(Axis(0), &layout.pairs_out);
        let rows = TrainingRows {
            latent_observed: latent_observed.view(),
            y_centred: y_centred.view(),
            dyn_inputs: dyn_inputs.view(),
            dyn_outputs: dyn_outputs.view(),
        };
        let predictor = match &parts.inducing {
            None => Predictor::dense(&parts.hyper, &rows)?,
            Some(z) => Predictor::sparse(&parts.hyper, z.view(), &rows)?,
        };
        Ok(Self {
            parts,
            report: report.unwrap_or_default(),
            layout,
            y_centred,
            latent_observed,
            predictor,
        })
    }

    /// Latent points (N x q), one per frame (missing frames included).
    pub fn latent(&self) -> ArrayView2<'_, f64> {
        self.parts.latent.view()
    }
    /// Kernel hyperparameters.
    pub fn hyperparameters(&self) -> &Hyperparameters {
        &self.parts.hyper
    }
    /// Channel scales W (D).
    pub fn w(&self) -> &Array1<f64> {
        &self.parts.w
    }
    /// Channel means of the observed frames (added back on output).
    pub fn mean(&self) -> &Array1<f64> {
        &self.parts.mean
    }
    /// The observed training frames (No x D), in the caller's units.
    pub fn observed_frames(&self) -> ArrayView2<'_, f64> {
        self.parts.y_observed.view()
    }
    /// The missing-frame mask of the training data.
    pub fn missing(&self) -> &[bool] {
        &self.parts.missing
    }
    /// The segment starts of the training data.
    pub fn segment_starts(&self) -> &[usize] {
        &self.parts.segment_starts
    }
    /// Dynamics weight lambda used.
    pub fn lambda(&self) -> f64 {
        self.parts.lambda
    }
    /// kappa used.
    pub fn kappa(&self) -> f64 {
        self.parts.kappa
    }
    /// The data layout (observed frames, dynamics pairs, segments).
    pub fn layout(&self) -> &Layout {
        &self.layout
    }
    /// What the fit did (objectives, iterations, evaluations, jitter, time); all zero
    /// for a model loaded from JSON (the fit record is not saved).
    pub fn report(&self) -> &FitReport {
        &self.report
    }
    /// Final objective value of the fit (0 for a loaded model).
    pub fn objective(&self) -> f64 {
        self.report.final_objective
    }
    /// Number of channels D.
    pub fn n_channels(&self) -> usize {
        self.parts.mean.len()
    }
    /// Latent dimension q.
    pub fn latent_dim(&self) -> usize {
        self.parts.latent.ncols()
    }
    /// Dense or sparse, and for a sparse model the number of inducing points it holds
    /// (which a pipeline window shorter than the requested M lowers to its N).
    pub fn approximation(&self) -> Approximation {
        match self.predictor.inducing() {
            None => Approximation::Dense,
            Some(z) => Approximation::Sparse { inducing: z.nrows() },
        }
    }
    /// The inducing points Z (M x q) of a sparse model; `None` for the dense model.
    pub fn inducing(&self) -> Option<ArrayView2<'_, f64>> {
        self.predictor.inducing()
    }
    /// The dynamics kernel (for callers who build on the latent dynamics).
    pub fn dynamics_kernel(&self) -> DynamicsKernel {
        self.parts.hyper.dynamics
    }

    pub(crate) fn check_latent(&self, x: ArrayView2<'_, f64>) -> Result<()> {
        check_latent_points(x, self.latent_dim())
    }

    pub(crate) fn check_pose(&self, y: ArrayView2<'_, f64>, what: &'static str) -> Result<()> {
        if y.ncols() != self.n_channels() {
            return Err(Error::Shape {
                what,
                expected: format!("M x {} (the model's channels)", self.n_channels()),
                got: format!("{}x{}", y.nrows(), y.ncols()),
            });
        }
        crate::error::check_input(what, y)
    }

    /// The mapping f (eq. 4) at latent points `x` (M x q): mean poses and variance. For
    /// a sparse model, the variational DTC predictions (`docs/model.md` section 2.2).
    pub fn predict(&self, x: ArrayView2<'_, f64>) -> Result<Prediction> {
        self.check_latent(x)?;
        let (mean, variance) = self.predictor.predict(&self.parts.hyper, x, &self.parts.mean)?;
        Ok(Prediction { mean, variance })
    }

    /// Mean poses f(x) at latent points `x` (M x q), in the caller's units.
    pub fn predict_mean(&self, x: ArrayView2<'_, f64>) -> Result<Array2<f64>> {
        self.check_latent(x)?;
        let mean = self.predictor.mean(&self.parts.hyper, x) + &self.parts.mean;
        check_finite("predicted poses", mean.view())?;
        Ok(mean)
    }

    /// Mean pose f(x) at one latent point.
    pub fn predict_one(&self, x: ArrayView1<'_, f64>) -> Result<Array1<f64>> {
        let m = self.predict_mean(x.insert_axis(Axis(0)))?;
        Ok(m.row(0).to_owned())
    }

    /// Dynamics mean: x_{t+1} = Xout^T K_X^-1 k_X(x_t) (sparse: `A_X^T k_X(x_t, Z)` with
    /// the bound's optimal weights A_X).
    pub fn dynamics_mean(&self, x: ArrayView1<'_, f64>) -> Result<Array1<f64>> {
        self.check_latent(x.insert_axis(Axis(0)))?;
        self.dynamics_step(x)
    }

    /// Dynamics mean at `x` and its Jacobian `J[a][b] = d mean_a / d x_b` (q x q), for
    /// callers that optimise latent paths under the learned dynamics.
    pub fn dynamics_mean_jacobian(
        &self,
        x: ArrayView1<'_, f64>,
    ) -> Result<(Array1<f64>, Array2<f64>)> {
        self.check_latent(x.insert_axis(Axis(0)))?;
        let dk = self.parts.hyper.dynamics;
        let q = self.latent_dim();
        let mut mean = Array1::zeros(q);
        let mut jac = Array2::zeros((q, q));
        let mut dk_dx = vec![0.0; q];
        let p = &self.predictor;
        for (j, xj) in p.basis_x.rows().into_iter().enumerate() {
            dk_dx.fill(0.0);
            let k = dk.add_cross_gradient(x, xj, 1.0, &mut dk_dx);
            let wj = p.weights_x.row(j);
            mean.scaled_add(k, &wj);
            for (b, dkb) in dk_dx.iter().enumerate() {
                for a in 0..q {
                    jac[[a, b]] += wj[a] * dkb;
                }
            }
        }
        if mean.iter().chain(jac.iter()).any(|v| !v.is_finite()) {
            return Err(Error::NonFiniteResult { what: "dynamics mean or its Jacobian".into() });
        }
        Ok((mean, jac))
    }

    fn dynamics_step(&self, x: ArrayView1<'_, f64>) -> Result<Array1<f64>> {
        let k = self.parts.hyper.dynamics.cross_one(x, self.predictor.basis_x.view());
        let next = self.predictor.weights_x.t().dot(&k);
        if next.iter().any(|v| !v.is_finite() || v.abs() > crate::error::MAX_INPUT_MAGNITUDE) {
            return Err(Error::NonFiniteResult {
                what: "dynamics mean (the latent path overflowed)".into(),
            });
        }
        Ok(next)
    }

    /// Roll the dynamics mean forward `n` steps from `x0`: returns n x q (x_1 .. x_n).
    ///
    /// Errors: [`Error::Shape`] / [`Error::NonFinite`] for a bad `x0`,
    /// [`Error::InvalidParameter`] when n x q exceeds [`MAX_ROLLOUT_ENTRIES`],
    /// [`Error::NonFiniteResult`] if the path overflows.
    pub fn rollout(&self, x0: ArrayView1<'_, f64>, n: usize) -> Result<Array2<f64>> {
        self.check_latent(x0.insert_axis(Axis(0)))?;
        let q = self.latent_dim();
        if n.checked_mul(q).is_none_or(|e| e > MAX_ROLLOUT_ENTRIES) {
            return Err(Error::InvalidParameter {
                name: "rollout steps",
                value: n.to_string(),
                reason: "n x q exceeds MAX_ROLLOUT_ENTRIES; roll out in pieces from the last point",
            });
        }
        let mut out = Array2::zeros((n, q));
        let mut x = x0.to_owned();
        for t in 0..n {
            x = self.dynamics_step(x.view())?;
            out.row_mut(t).assign(&x);
        }
        Ok(out)
    }
}

/// [`Error::Shape`] unless the latent points `x` have `q` columns (any number of rows),
/// [`Error::NonFinite`] for a non-finite entry: the check of every model's latent input.
pub(crate) fn check_latent_points(x: ArrayView2<'_, f64>, q: usize) -> Result<()> {
    if x.ncols() != q {
        return Err(Error::Shape {
            what: "latent points",
            expected: format!("rows x {q} (the model's latent dimension)"),
            got: format!("{}x{}", x.nrows(), x.ncols()),
        });
    }
    crate::error::check_input("latent points", x)
}

/// What the fill's uncertainty check asks of a fitted model, kept here so that only the
/// model reads its own caches.
impl GidrmModel {
    /// The model with the same latent points, hyperparameters and W but without the
    /// observed frames `held` (frame indices): over every channel, over the `shown`
    /// channels only, and the held frames' data (caller units, held x D).
    pub(crate) fn without_frames(
        &self,
        held: &[usize],
        shown: &[usize],
    ) -> Result<(GidrmModel, GidrmModel, Array2<f64>)> {
        let mut parts = self.parts.clone();
        let observed: Vec<usize> =
            (0..parts.missing.len()).filter(|&t| !parts.missing[t]).collect();
        let (kept, taken): (Vec<usize>, Vec<usize>) =
            (0..observed.len()).partition(|&k| !held.contains(&observed[k]));
        let y_held = parts.y_observed.select(Axis(0), &taken);
        parts.y_observed = parts.y_observed.select(Axis(0), &kept);
        for &t in held {
            parts.missing[t] = true;
        }
        let mut sub = parts.clone();
        sub.w = sub.w.select(Axis(0), shown);
        sub.mean = sub.mean.select(Axis(0), shown);
        sub.y_observed = sub.y_observed.select(Axis(1), shown);
        Ok((GidrmModel::assemble(parts, None)?, GidrmModel::assemble(sub, None)?, y_held))
    }

    /// Per channel, the mean squared leave-one-out residual of f on its observed frames
    /// in units of its leave-one-out variance (Rasmussen & Williams 2006, 5.4.2), under
    /// the model's marginal (the dense K_Y, or the sparse model's Nystrom form): with
    /// `a = C^-1 y_d`, residual `a_i / [C^-1]_ii`, variance `1 / ([C^-1]_ii w_d^2)`.
    pub(crate) fn loo_standardised_residuals(&self) -> Result<Array1<f64>> {
        self.predictor.loo_standardised_residuals(
            &self.parts.hyper,
            (self.latent_observed.view(), self.y_centred.view()),
            self.w(),
        )
    }
}
