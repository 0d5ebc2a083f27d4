//! The predictive state of a fitted GIDRM, dense or sparse: f's mean is
//! `k_Y(x, B) A_Y` and the dynamics mean `k_X(x, B_X) A_X` for a basis B and weights A
//! that the approximation decides (`docs/model.md` sections 1 and 2.2).
//!
//! - Dense: B = the observed latent rows, `A_Y = K_Y^-1 Y`; B_X = the dynamics inputs,
//!   `A_X = K_X^-1 Xout`; f's variance `k(x, x) - k^T K_Y^-1 k`.
//! - Sparse (variational DTC on the inducing points Z): B = B_X = Z,
//!   `A_Y = beta2 Sigma^-1 K_mn Y` with `Sigma = K_mm + eps I + beta2 K_mn K_nm`, the
//!   dynamics' `A_X = alpha4 Sigma_X^-1 K_mn Xout`; f's variance
//!   `k(x, x) - k^T (K_mm + eps I)^-1 k + k^T Sigma^-1 k`. Nothing N x N is formed.

use ndarray::{Array1, Array2, ArrayView2, Axis};

use crate::error::{check_finite, Error, Result};
use crate::likelihood::sparse::INDUCING_JITTER;
use crate::likelihood::Hyperparameters;
use crate::linalg::{mat_mul, Cholesky};

/// The factors f's predictive variance needs.
#[derive(Debug, Clone)]
pub(crate) enum Variance {
    /// The factor of K_Y on the observed latent rows (noise included).
    Dense { chol_y: Cholesky },
    /// The factors of `K_mm + eps I` and of `Sigma = K_mm + eps I + beta2 K_mn K_nm`.
    Sparse { chol_mm: Cholesky, chol_sigma: Cholesky },
}

/// f's and the dynamics' bases and weights, and f's variance factors.
#[derive(Debug, Clone)]
pub(crate) struct Predictor {
    /// The points f's kernel vector is taken against (observed latent rows, or Z).
    pub(crate) basis_y: Array2<f64>,
    /// f's weights on `basis_y` (rows of `basis_y` x D).
    pub(crate) weights_y: Array2<f64>,
    /// f's variance factors.
    pub(crate) variance: Variance,
    /// The points the dynamics kernel vector is taken against (dynamics inputs, or Z).
    pub(crate) basis_x: Array2<f64>,
    /// The dynamics weights on `basis_x` (rows of `basis_x` x q).
    pub(crate) weights_x: Array2<f64>,
}

/// f's training data and the dynamics pairs, as the predictor is built from them.
pub(crate) struct TrainingRows<'a> {
    /// Observed latent rows (No x q).
    pub(crate) latent_observed: ArrayView2<'a, f64>,
    /// Observed frames, centred (No x D).
    pub(crate) y_centred: ArrayView2<'a, f64>,
    /// Dynamics inputs and outputs (Np x q each).
    pub(crate) dyn_inputs: ArrayView2<'a, f64>,
    pub(crate) dyn_outputs: ArrayView2<'a, f64>,
}

impl Predictor {
    /// The dense predictor: exact GP conditionals on the training rows.
    pub(crate) fn dense(hyper: &Hyperparameters, rows: &TrainingRows<'_>) -> Result<Self> {
        let k_y = hyper.observation.matrix(rows.latent_observed);
        let chol_y = Cholesky::factor(k_y.view(), "K_Y")?;
        let weights_y = chol_y.solve(rows.y_centred)?;
        let chol_x = Cholesky::factor(hyper.dynamics.matrix(rows.dyn_inputs).view(), "K_X")?;
        let weights_x = chol_x.solve(rows.dyn_outputs)?;
        let p = Self {
            basis_y: rows.latent_observed.to_owned(),
            weights_y,
            variance: Variance::Dense { chol_y },
            basis_x: rows.dyn_inputs.to_owned(),
            weights_x,
        };
        p.check_weights()
    }

    /// The sparse predictor on inducing points `z` (M x q): the predictions of the
    /// variational bound's optimal inducing distribution, for f and for the dynamics.
    pub(crate) fn sparse(
        hyper: &Hyperparameters,
        z: ArrayView2<'_, f64>,
        rows: &TrainingRows<'_>,
    ) -> Result<Self> {
        let k = hyper.observation;
        let kmm = k.cross(z, z);
        let knm = k.cross(rows.latent_observed, z);
        let (chol_mm, chol_sigma) = factor_sigma(&kmm, &knm, k.precision)?;
        let rhs = knm.t().dot(&rows.y_centred) * k.precision;
        let weights_y = chol_sigma.solve(rhs.view())?;
        let weights_x = dynamics_weights(hyper, z, rows.dyn_inputs, rows.dyn_outputs)?;
        let p = Self {
            basis_y: z.to_owned(),
            weights_y,
            variance: Variance::Sparse { chol_mm, chol_sigma },
            basis_x: z.to_owned(),
            weights_x,
        };
        p.check_weights()
    }

    fn check_weights(self) -> Result<Self> {
        if self.weights_y.iter().chain(self.weights_x.iter()).any(|v| !v.is_finite()) {
            return Err(Error::NonFiniteResult { what: "GIDRM kernel weights".into() });
        }
        Ok(self)
    }

    /// The inducing points of a sparse predictor.
    pub(crate) fn inducing(&self) -> Option<ArrayView2<'_, f64>> {
        match self.variance {
            Variance::Dense { .. } => None,
            Variance::Sparse { .. } => Some(self.basis_y.view()),
        }
    }

    /// f's centred mean at `x` (M* x q).
    pub(crate) fn mean(&self, hyper: &Hyperparameters, x: ArrayView2<'_, f64>) -> Array2<f64> {
        hyper.observation.cross(x, self.basis_y.view()).dot(&self.weights_y)
    }

    /// f's mean (data mean added) and variance at `x` (M* x q), before the channel scales.
    pub(crate) fn predict(
        &self,
        hyper: &Hyperparameters,
        x: ArrayView2<'_, f64>,
        data_mean: &Array1<f64>,
    ) -> Result<(Array2<f64>, Array1<f64>)> {
        let k = hyper.observation;
        let kx = k.cross(x, self.basis_y.view());
        let mean = kx.dot(&self.weights_y) + data_mean;
        let kss = k.self_covariance();
        let variance = match &self.variance {
            Variance::Dense { chol_y } => {
                let v = chol_y.solve(kx.t())?;
                let quad = (&kx * &v.t()).sum_axis(Axis(1));
                quad.mapv(|s| (kss - s).max(0.0))
            }
            Variance::Sparse { chol_mm, chol_sigma } => {
                let mut a = kx.t().as_standard_layout().into_owned();
                let mut b = a.clone();
                chol_mm.solve_lower_in_place(&mut a)?;
                chol_sigma.solve_lower_in_place(&mut b)?;
                let explained = a.map(|v| v * v).sum_axis(Axis(0));
                let kept = b.map(|v| v * v).sum_axis(Axis(0));
                (kss - &explained + &kept).mapv(|v| v.max(0.0))
            }
        };
        check_finite("predicted poses", mean.view())?;
        Ok((mean, variance))
    }

    /// For a kernel vector `k` on `basis_y`, the vector `v` with f's variance
    /// `k(x, x) - k . v` (the variance's gradient in k is `-2 v`).
    pub(crate) fn variance_weights(&self, k: &Array1<f64>) -> Result<Array1<f64>> {
        match &self.variance {
            Variance::Dense { chol_y } => chol_y.solve_vec(k),
            Variance::Sparse { chol_mm, chol_sigma } => {
                Ok(chol_mm.solve_vec(k)? - chol_sigma.solve_vec(k)?)
            }
        }
    }

    /// Per channel, the mean squared standardised leave-one-out residual of f on its
    /// observed frames (observed latent rows and centred frames given) (Rasmussen & Williams 2006, 5.4.2) under the model's marginal:
    /// `C = K_Y` (dense) or the Nystrom form `C = Q + I / beta2` (sparse, its inverse by
    /// Woodbury: `beta2 I - beta2^2 K_nm Sigma^-1 K_mn`, whose diagonal and
    /// `C^-1 y = beta2 (y - K_nm A_Y)` need O(N M^2)). With `a = C^-1 y_d`: residual
    /// `a_i / [C^-1]_ii`, variance `1 / ([C^-1]_ii w_d^2)`.
    pub(crate) fn loo_standardised_residuals(
        &self,
        hyper: &Hyperparameters,
        (latent_observed, y_centred): (ArrayView2<'_, f64>, ArrayView2<'_, f64>),
        w: &Array1<f64>,
    ) -> Result<Array1<f64>> {
        let (a, diag) = match &self.variance {
            Variance::Dense { chol_y } => {
                (self.weights_y.clone(), chol_y.inverse().diag().to_owned())
            }
            Variance::Sparse { chol_sigma, .. } => {
                let k = hyper.observation;
                let beta = k.precision;
                let knm = k.cross(latent_observed, self.basis_y.view());
                let mut s = knm.t().as_standard_layout().into_owned();
                chol_sigma.solve_lower_in_place(&mut s)?;
                let diag = s.map(|v| v * v).sum_axis(Axis(0)).mapv(|q| beta - beta * beta * q);
                let a = (&y_centred - &knm.dot(&self.weights_y)) * beta;
                (a, diag)
            }
        };
        if diag.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
            return Err(Error::NonFiniteResult {
                what: "leave-one-out precision of f (a diagonal of C^-1 not positive)".into(),
            });
        }
        let n = diag.len().max(1) as f64;
        Ok(Array1::from_shape_fn(w.len(), |d| {
            let z2: f64 = (0..diag.len()).map(|i| a[[i, d]].powi(2) * w[d] * w[d] / diag[i]).sum();
            z2 / n
        }))
    }
}

/// `Sigma = K_mm + eps I + beta K_mn K_nm` and its factor, with the factor of
/// `K_mm + eps I`, from the noise-free K_mm and K_nm.
pub(crate) fn factor_sigma(
    kmm: &Array2<f64>,
    knm: &Array2<f64>,
    beta: f64,
) -> Result<(Cholesky, Cholesky)> {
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
    z: ArrayView2<'_, f64>,
    xin: ArrayView2<'_, f64>,
    xout: ArrayView2<'_, f64>,
) -> Result<Array2<f64>> {
    let k = hyper.dynamics;
    let cross = |a: ArrayView2<'_, f64>| {
        let mut m = Array2::zeros((a.nrows(), z.nrows()));
        for (i, ai) in a.rows().into_iter().enumerate() {
            m.row_mut(i).assign(&k.cross_one(ai, z));
        }
        m
    };
    let (kmm, knm) = (cross(z), cross(xin));
    let (_, chol_sigma) = factor_sigma(&kmm, &knm, k.precision)?;
    let rhs = knm.t().dot(&xout) * k.precision;
    chol_sigma.solve(rhs.view())
}
