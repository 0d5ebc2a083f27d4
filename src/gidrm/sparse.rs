//! The sparse GIDRM fit ([`Gidrm::fit_sparse`]) and its model: the dense schedule on the
//! variational DTC objective (`docs/model.md` section 2.2), and the predictions of the
//! bound's optimal inducing distribution, so that nothing N x N is ever formed.

use std::time::Instant;

use ndarray::{Array1, Array2, ArrayView1, ArrayView2, Axis};

use super::fit::{FitReport, Start, StartPoint};
use super::inducing::kmeans_inducing;
use super::model::{check_latent_points, Prediction};
use super::params::{Approximation, Gidrm, Optimizer};
use super::training::TrainingSet;
use crate::error::{check_finite, Error, Result};
use crate::likelihood::sparse::INDUCING_JITTER;
use crate::likelihood::{Hyperparameters, Layout, ObjectiveSettings, SparseObjective};
use crate::linalg::{mat_mul, Cholesky};
use crate::observer::{Observer, Stage};

/// A GIDRM fitted with the sparse objective: latent points, hyperparameters, W and the
/// inducing points, with the DTC predictive mean and variance of f and the dynamics mean.
#[derive(Debug, Clone)]
pub struct SparseGidrmModel {
    latent: Array2<f64>,
    hyper: Hyperparameters,
    w: Array1<f64>,
    mean: Array1<f64>,
    inducing: Array2<f64>,
    report: FitReport,
    /// Factors of K_mm + eps I and of Sigma = K_mm + beta2 K_mn K_nm (f's kernel).
    chol_mm: Cholesky,
    chol_sigma: Cholesky,
    /// beta2 Sigma^-1 K_mn Y (M x D): f's mean is k(x, Z) times this.
    weights_y: Array2<f64>,
    /// The dynamics' alpha4 Sigma_X^-1 K_mn Xout (M x q).
    weights_x: Array2<f64>,
}

impl Gidrm {
    /// Fit with the sparse objective ([`Approximation::Sparse`]): the inducing points
    /// start by k-means on the starting latent points and are optimised with them; the
    /// schedule is [`Gidrm::fit_with`]'s. Whole-frame masks only.
    ///
    /// Errors: [`Error::InvalidParameter`] for a dense choice, an entry-wise mask, the
    /// argmin optimiser or M outside 1..=N; otherwise those of [`Gidrm::fit_with`].
    pub fn fit_sparse(
        &self,
        data: &TrainingSet,
        start: Start,
        observer: &mut dyn Observer,
    ) -> Result<SparseGidrmModel> {
        let clock = Instant::now();
        self.check()?;
        let Approximation::Sparse { inducing } = self.approximation else {
            return Err(Error::InvalidParameter {
                name: "approximation",
                value: "Dense".into(),
                reason: "fit_sparse needs Approximation::Sparse { inducing }; \
                         fit the dense model with Gidrm::fit",
            });
        };
        if data.entry_mask().is_some() {
            return Err(Error::InvalidParameter {
                name: "approximation",
                value: format!("Sparse {{ inducing: {inducing} }}"),
                reason: "the sparse objective takes whole-frame masks only; \
                         fit partly observed frames with the dense model",
            });
        }
        if self.optimizer == Optimizer::ArgminLbfgs {
            return Err(Error::InvalidParameter {
                name: "optimizer",
                value: "ArgminLbfgs".into(),
                reason: "the argmin optimiser takes the dense objective only; \
                         fit sparse models with Optimizer::Lbfgs",
            });
        }
        let StartPoint { latent, mean, y_centred, hyper, free_rows, lambda, .. } =
            self.start_point(data, start)?;
        let (n, d) = data.y().dim();
        let layout = Layout::new(n, self.latent_dim, data.missing(), data.segment_starts())?;
        let z = kmeans_inducing(latent.view(), inducing)?;
        let settings = ObjectiveSettings { lambda, kappa: self.kappa };
        let mut objective = SparseObjective::new(
            layout,
            settings,
            y_centred.clone(),
            latent.clone(),
            free_rows,
            Array1::ones(d),
            inducing,
        )?;
        let mut theta = objective.pack(latent.view(), &hyper, z.view())?;
        let (mut report, w) =
            self.run_schedule(&mut objective, &mut theta, Stage::Gidrm, observer)?;
        let (latent, hyper, inducing) = objective.unpack(&theta)?;
        let lay = objective.layout();
        let xo = latent.select(Axis(0), &lay.observed);
        let xin = latent.select(Axis(0), &lay.pairs_in);
        let xout = latent.select(Axis(0), &lay.pairs_out);
        let mut model =
            SparseGidrmModel::assemble(latent, hyper, w, mean, inducing, &xo, &y_centred)?;
        model.weights_x = dynamics_weights(&hyper, &model.inducing, &xin, &xout)?;
        report.seconds = clock.elapsed().as_secs_f64();
        model.report = report;
        Ok(model)
    }
}

/// `Sigma = K_mm + eps I + beta K_mn K_nm` and its factor, with the factor of
/// `K_mm + eps I`, from the noise-free K_mm and K_nm.
fn factor_sigma(kmm: &Array2<f64>, knm: &Array2<f64>, beta: f64) -> Result<(Cholesky, Cholesky)> {
    let mut kmm = kmm.clone();
    kmm.diag_mut().mapv_inplace(|v| v + INDUCING_JITTER);
    let chol_mm = Cholesky::factor(kmm.view(), "K_mm (inducing points)")?;
    mat_mul(beta, knm.t(), knm.view(), 1.0, &mut kmm)?;
    let chol_sigma = Cholesky::factor(kmm.view(), "K_mm + beta K_mn K_nm")?;
    Ok((chol_mm, chol_sigma))
}

/// The dynamics mean's weights `alpha4 Sigma_X^-1 K_mn Xout` on the inducing points.
fn dynamics_weights(
    hyper: &Hyperparameters,
    z: &Array2<f64>,
    xin: &Array2<f64>,
    xout: &Array2<f64>,
) -> Result<Array2<f64>> {
    let k = hyper.dynamics;
    let cross = |a: &Array2<f64>| {
        let mut m = Array2::zeros((a.nrows(), z.nrows()));
        for (i, ai) in a.rows().into_iter().enumerate() {
            m.row_mut(i).assign(&k.cross_one(ai, z.view()));
        }
        m
    };
    let (kmm, knm) = (cross(z), cross(xin));
    let (_, chol_sigma) = factor_sigma(&kmm, &knm, k.precision)?;
    let rhs = knm.t().dot(xout) * k.precision;
    chol_sigma.solve(rhs.view())
}

impl SparseGidrmModel {
    /// The model from its fitted values and f's training data (observed latent rows and
    /// centred frames); the dynamics weights are set by the caller.
    fn assemble(
        latent: Array2<f64>,
        hyper: Hyperparameters,
        w: Array1<f64>,
        mean: Array1<f64>,
        inducing: Array2<f64>,
        xo: &Array2<f64>,
        y_centred: &Array2<f64>,
    ) -> Result<Self> {
        let k = hyper.observation;
        let kmm = k.cross(inducing.view(), inducing.view());
        let knm = k.cross(xo.view(), inducing.view());
        let (chol_mm, chol_sigma) = factor_sigma(&kmm, &knm, k.precision)?;
        let rhs = knm.t().dot(y_centred) * k.precision;
        let weights_y = chol_sigma.solve(rhs.view())?;
        check_finite("sparse GIDRM weights", weights_y.view())?;
        let q = latent.ncols();
        Ok(Self {
            latent,
            hyper,
            w,
            mean,
            weights_x: Array2::zeros((inducing.nrows(), q)),
            inducing,
            report: FitReport::default(),
            chol_mm,
            chol_sigma,
            weights_y,
        })
    }

    /// Latent points (N x q), one per frame.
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
    /// The fitted inducing points (M x q).
    pub fn inducing(&self) -> ArrayView2<'_, f64> {
        self.inducing.view()
    }
    /// What the fit did.
    pub fn report(&self) -> &FitReport {
        &self.report
    }

    /// The mapping f at latent points `x` (M* x q): the DTC predictive mean
    /// `k(x, Z) beta2 Sigma^-1 K_mn Y` (the data mean added back) and variance
    /// `k(x, x) + 1/beta2 - k^T K_mm^-1 k + k^T Sigma^-1 k`, before the channel scales.
    pub fn predict(&self, x: ArrayView2<'_, f64>) -> Result<Prediction> {
        check_latent_points(x, self.latent.ncols())?;
        let k = self.hyper.observation;
        let kx = k.cross(x, self.inducing.view());
        let mean = kx.dot(&self.weights_y) + &self.mean;
        let mut a = kx.t().as_standard_layout().into_owned();
        let mut b = a.clone();
        self.chol_mm.solve_lower_in_place(&mut a)?;
        self.chol_sigma.solve_lower_in_place(&mut b)?;
        let explained = a.map(|v| v * v).sum_axis(Axis(0));
        let kept = b.map(|v| v * v).sum_axis(Axis(0));
        let kss = k.self_covariance();
        let variance = (kss - &explained + &kept).mapv(|v| v.max(0.0));
        check_finite("predicted poses", mean.view())?;
        Ok(Prediction { mean, variance })
    }

    /// Dynamics mean: `x_{t+1} = W_x^T k_X(x_t, Z)` with the bound's optimal weights.
    pub fn dynamics_mean(&self, x: ArrayView1<'_, f64>) -> Result<Array1<f64>> {
        check_latent_points(x.insert_axis(Axis(0)), self.latent.ncols())?;
        let k = self.hyper.dynamics.cross_one(x, self.inducing.view());
        let next = self.weights_x.t().dot(&k);
        if next.iter().any(|v| !v.is_finite()) {
            return Err(Error::NonFiniteResult { what: "sparse dynamics mean".into() });
        }
        Ok(next)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gidrm::model::{GidrmModel, Parts};

    /// With every latent point inducing (M = N, Z = X), the DTC predictions are the
    /// dense model's up to the inducing jitter.
    #[test]
    fn predictions_with_every_point_inducing_match_the_dense_model() {
        let n = 24;
        let latent = Array2::from_shape_fn((n, 2), |(t, j)| {
            let ph = t as f64 * 0.4 + j as f64;
            (1.0 + 0.3 * j as f64) * ph.sin()
        });
        let y = Array2::from_shape_fn((n, 4), |(t, c)| (t as f64 * 0.3 + c as f64).cos() * 2.0);
        let mean = y.mean_axis(Axis(0)).unwrap();
        let yc = &y - &mean;
        let hyper = Hyperparameters::default();
        let w = Array1::ones(4);
        let dense = GidrmModel::assemble(
            Parts {
                latent: latent.clone(),
                hyper,
                w: w.clone(),
                mean: mean.clone(),
                y_observed: y.clone(),
                missing: vec![false; n],
                segment_starts: vec![0],
                lambda: 1.0,
                kappa: 1e3,
            },
            None,
        )
        .unwrap();
        let z = latent.clone();
        let mut sparse =
            SparseGidrmModel::assemble(latent.clone(), hyper, w, mean, z.clone(), &latent, &yc)
                .unwrap();
        let (xin, xout) =
            (latent.slice(ndarray::s![..n - 1, ..]), latent.slice(ndarray::s![1.., ..]));
        sparse.weights_x = dynamics_weights(&hyper, &z, &xin.to_owned(), &xout.to_owned()).unwrap();
        let probe = Array2::from_shape_fn((5, 2), |(i, j)| 0.37 * i as f64 - 0.8 + 0.2 * j as f64);
        let (d, s) = (dense.predict(probe.view()).unwrap(), sparse.predict(probe.view()).unwrap());
        for (a, b) in d.mean.iter().zip(s.mean.iter()) {
            assert!((a - b).abs() < 1e-4 * (1.0 + a.abs()), "mean {a} vs {b}");
        }
        for (a, b) in d.variance.iter().zip(s.variance.iter()) {
            assert!((a - b).abs() < 1e-4, "variance {a} vs {b}");
        }
        for row in probe.rows() {
            let (a, b) = (dense.dynamics_mean(row).unwrap(), sparse.dynamics_mean(row).unwrap());
            for (u, v) in a.iter().zip(b.iter()) {
                assert!((u - v).abs() < 1e-4 * (1.0 + u.abs()), "dynamics {u} vs {v}");
            }
        }
    }

    /// A latent input of the wrong length is a typed error naming its shape, not a panic.
    #[test]
    fn wrong_latent_length_is_a_shape_error() {
        let latent = Array2::from_shape_fn((8, 2), |(t, j)| (t as f64 * 0.5 + j as f64).sin());
        let y = Array2::from_shape_fn((8, 3), |(t, c)| (t as f64 * 0.3 + c as f64).cos());
        let mean = y.mean_axis(Axis(0)).unwrap();
        let yc = &y - &mean;
        let z = latent.slice(ndarray::s![..4, ..]).to_owned();
        let hyper = Hyperparameters::default();
        let model = SparseGidrmModel::assemble(
            latent.clone(),
            hyper,
            Array1::ones(3),
            mean,
            z,
            &latent,
            &yc,
        )
        .unwrap();
        for bad in [Array1::zeros(3), Array1::zeros(1), Array1::zeros(0)] {
            let err = model.dynamics_mean(bad.view()).unwrap_err();
            assert!(matches!(err, Error::Shape { .. }), "{err}");
            assert!(err.to_string().contains("rows x 2"), "{err}");
        }
        let err = model.predict(Array2::zeros((2, 3)).view()).unwrap_err();
        assert!(err.to_string().contains("rows x 2"), "{err}");
    }
}
