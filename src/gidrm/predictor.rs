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
//!
//! Sigma is never formed: at the noise precisions fits reach (1e5 to 1e7) its condition
//! number nears 1/machine epsilon. As in the objective's bound, everything goes through
//! the whitened factors `K_mm + eps I = L L^T`, `A = L^-1 K_mn` and
//! `B = I + beta A A^T = L_B L_B^T` (`Sigma = L B L^T`, B's condition number only
//! `1 + beta |A|^2`): `A_Y = L^-T B^-1 (beta A Y)` and
//! `k^T Sigma^-1 k = |L_B^-1 L^-1 k|^2`.

use ndarray::{Array1, Array2, ArrayView2, Axis, Zip};

use crate::error::{check_finite, Error, Result};
use crate::kernel::{fill_sq_dists_direct, CrossSums, DynamicsKernel, ObservationKernel};
use crate::likelihood::sparse::INDUCING_JITTER;
use crate::likelihood::Hyperparameters;
use crate::linalg::{mat_mul, Cholesky};

/// The factors f's predictive variance needs.
#[derive(Debug, Clone)]
pub(crate) enum Variance {
    /// The factor of K_Y on the observed latent rows (noise included).
    Dense { chol_y: Cholesky },
    /// The factors `L` of `K_mm + eps I` and `L_B` of `B = I + beta2 A A^T`,
    /// `A = L^-1 K_mn` (`Sigma = L B L^T`).
    Sparse { chol_mm: Cholesky, chol_b: Cholesky },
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
        let (kmm, knm) = observation_matrices(k, z, rows.latent_observed)?;
        let w = Whitened::new(&kmm, &knm, k.precision)?;
        let weights_y = w.weights(rows.y_centred)?;
        let weights_x = dynamics_weights(hyper.dynamics, z, rows.dyn_inputs, rows.dyn_outputs)?;
        let Whitened { chol_mm, chol_b, .. } = w;
        let p = Self {
            basis_y: z.to_owned(),
            weights_y,
            variance: Variance::Sparse { chol_mm, chol_b },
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
            Variance::Sparse { chol_mm, chol_b } => {
                // a = L^-1 k, b = L_B^-1 a: k^T (K_mm + eps I)^-1 k = |a|^2 and
                // k^T Sigma^-1 k = |b|^2.
                let mut a = kx.t().as_standard_layout().into_owned();
                chol_mm.solve_lower_in_place(&mut a)?;
                let mut b = a.clone();
                chol_b.solve_lower_in_place(&mut b)?;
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
            Variance::Sparse { chol_mm, chol_b } => {
                // (K_mm + eps I)^-1 k - Sigma^-1 k = L^-T (a - B^-1 a), a = L^-1 k.
                let mut a = k.view().insert_axis(Axis(1)).to_owned();
                chol_mm.solve_lower_in_place(&mut a)?;
                let mut v = &a - &chol_b.solve(a.view())?;
                chol_mm.solve_upper_in_place(&mut v)?;
                Ok(v.column(0).to_owned())
            }
        }
    }

    /// Per channel, the mean squared standardised leave-one-out residual of f on its
    /// observed frames (observed latent rows and centred frames given) (Rasmussen &
    /// Williams 2006, 5.4.2) under the model's marginal: `C = K_Y` (dense) or the
    /// Nystrom form `C = Q + I / beta2` (sparse, see [`Predictor::sparse_loo`]). With
    /// `a = C^-1 y_d`: residual `a_i / [C^-1]_ii`, variance `1 / ([C^-1]_ii w_d^2)`.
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
            Variance::Sparse { chol_mm, chol_b } => {
                self.sparse_loo(hyper, (latent_observed, y_centred), chol_mm, chol_b)?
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

    /// The sparse leave-one-out's `C^-1 Y` and diagonal of C^-1, `C = Q + I / beta`,
    /// `Q = A^T A`, by Woodbury in O(N M^2): `C^-1 = beta I - beta^2 A^T B^-1 A`, so
    /// `C^-1 Y = beta (Y - K_nm A_Y)` and `[C^-1]_ii = beta - beta^2 |L_B^-1 A_i|^2`.
    ///
    /// That difference cancels when a row is well explained (`beta |L_B^-1 A_i|^2`
    /// near 1, as at high precisions), and rounding can take it below its true value,
    /// even to zero or below. Each row is clamped to the exact lower bound
    /// `[C^-1]_ii >= 1 / C_ii = 1 / (|A_i|^2 + 1/beta)` (Cauchy-Schwarz for a positive
    /// definite C: `1 = (e_i^T e_i)^2 <= C_ii [C^-1]_ii`): the true value is at least the
    /// bound, so the clamp only ever moves a computed value towards it, and the result
    /// stays positive.
    fn sparse_loo(
        &self,
        hyper: &Hyperparameters,
        (latent_observed, y_centred): (ArrayView2<'_, f64>, ArrayView2<'_, f64>),
        chol_mm: &Cholesky,
        chol_b: &Cholesky,
    ) -> Result<(Array2<f64>, Array1<f64>)> {
        let k = hyper.observation;
        let beta = k.precision;
        let knm = observation_cross(k, latent_observed, self.basis_y.view())?;
        let mut a = knm.t().as_standard_layout().into_owned();
        chol_mm.solve_lower_in_place(&mut a)?;
        let q = a.map(|v| v * v).sum_axis(Axis(0));
        chol_b.solve_lower_in_place(&mut a)?;
        let s = a.map(|v| v * v).sum_axis(Axis(0));
        let diag = Zip::from(&s)
            .and(&q)
            .map_collect(|&s, &q| (beta - beta * beta * s).max(1.0 / (q + 1.0 / beta)));
        let resid = (&y_centred - &knm.dot(&self.weights_y)) * beta;
        Ok((resid, diag))
    }
}

/// The whitened factors of one sparse GP term from its noise-free K_mm and K_nm and
/// noise precision beta: `K_mm + eps I = L L^T`, `A = L^-1 K_mn`,
/// `B = I + beta A A^T = L_B L_B^T`, as the objective's bound factors them.
struct Whitened {
    chol_mm: Cholesky,
    chol_b: Cholesky,
    /// `A = L^-1 K_mn` (M x n).
    a: Array2<f64>,
    beta: f64,
}

impl Whitened {
    fn new(kmm: &Array2<f64>, knm: &Array2<f64>, beta: f64) -> Result<Self> {
        let mut kmm = kmm.clone();
        kmm.diag_mut().mapv_inplace(|v| v + INDUCING_JITTER);
        let chol_mm = Cholesky::factor(kmm.view(), "K_mm (inducing points)")?;
        let mut a = knm.t().as_standard_layout().into_owned();
        chol_mm.solve_lower_in_place(&mut a)?;
        let m = a.nrows();
        let mut b = Array2::<f64>::eye(m);
        mat_mul(beta, a.view(), a.t(), 1.0, &mut b)?;
        let chol_b = Cholesky::factor(b.view(), "I + beta L^-1 K_mn K_nm L^-T")?;
        Ok(Self { chol_mm, chol_b, a, beta })
    }

    /// The mean's weights `beta Sigma^-1 K_mn Y = L^-T B^-1 (beta A Y)` for outputs `y`
    /// (n x p).
    fn weights(&self, y: ArrayView2<'_, f64>) -> Result<Array2<f64>> {
        let mut u = Array2::zeros((self.a.nrows(), y.ncols()));
        mat_mul(self.beta, self.a.view(), y, 0.0, &mut u)?;
        self.chol_b.solve_in_place(&mut u)?;
        self.chol_mm.solve_upper_in_place(&mut u)?;
        Ok(u)
    }
}

/// The squared distances and inner products of the inducing points (M x M each), as
/// the sparse objective computes them for its K_mm.
fn inducing_geometry(z: ArrayView2<'_, f64>) -> (Array2<f64>, Array2<f64>) {
    let m = z.nrows();
    let (mut r2, mut gram) = (Array2::zeros((m, m)), Array2::zeros((m, m)));
    fill_sq_dists_direct(z, &mut r2, Some(&mut gram));
    (r2, gram)
}

/// The observation kernel's noise-free K_mm and K_nm (rows of `x` against `z`).
fn observation_matrices(
    k: ObservationKernel,
    z: ArrayView2<'_, f64>,
    x: ArrayView2<'_, f64>,
) -> Result<(Array2<f64>, Array2<f64>)> {
    let (r2, _) = inducing_geometry(z);
    let mut kmm = Array2::zeros(r2.dim());
    k.fill_noise_free(&r2, &mut kmm);
    Ok((kmm, observation_cross(k, x, z)?))
}

/// The observation kernel's noise-free cross matrix k(x_i, z_j), filled by the sparse
/// objective's own row filler (so the predictor and the bound agree to the last bit).
fn observation_cross(
    k: ObservationKernel,
    x: ArrayView2<'_, f64>,
    z: ArrayView2<'_, f64>,
) -> Result<Array2<f64>> {
    cross_matrix(x, z, |x, zt, knm, e, sums| k.fill_cross(x, zt, knm, e, sums))
}

/// The dynamics kernel's noise-free cross matrix k(x_i, z_j), as [`observation_cross`].
fn dynamics_cross(
    k: DynamicsKernel,
    x: ArrayView2<'_, f64>,
    z: ArrayView2<'_, f64>,
) -> Result<Array2<f64>> {
    cross_matrix(x, z, |x, zt, knm, e, sums| k.fill_cross(x, zt, knm, e, sums))
}

/// The buffers and layouts a kernel's `fill_cross` takes: `x` in standard layout, Z
/// transposed, the n x m matrix and its RBF factor.
fn cross_matrix(
    x: ArrayView2<'_, f64>,
    z: ArrayView2<'_, f64>,
    fill: impl FnOnce(
        ArrayView2<'_, f64>,
        ArrayView2<'_, f64>,
        ndarray::ArrayViewMut2<'_, f64>,
        &mut Array2<f64>,
        &mut CrossSums,
    ) -> Result<()>,
) -> Result<Array2<f64>> {
    let (n, m) = (x.nrows(), z.nrows());
    let x = x.as_standard_layout();
    let zt = z.t().as_standard_layout().into_owned();
    let (mut knm, mut e) = (Array2::zeros((n, m)), Array2::zeros((n, m)));
    let mut sums = CrossSums::new(m, z.ncols());
    fill(x.view(), zt.view(), knm.view_mut(), &mut e, &mut sums)?;
    Ok(knm)
}

/// The dynamics kernel's noise-free K_mm from the inducing points' squared distances
/// `r2` and inner products `gram`, as the sparse objective fills it.
fn dynamics_fill(k: DynamicsKernel, r2: &Array2<f64>, gram: &Array2<f64>) -> Array2<f64> {
    let (mut km, mut rbf) = (Array2::zeros(r2.dim()), Array2::zeros(r2.dim()));
    k.fill_noise_free(r2, gram, &mut km, &mut rbf);
    km
}

/// The dynamics mean's weights `alpha4 Sigma_X^-1 K_mn Xout` on the inducing points.
fn dynamics_weights(
    k: DynamicsKernel,
    z: ArrayView2<'_, f64>,
    xin: ArrayView2<'_, f64>,
    xout: ArrayView2<'_, f64>,
) -> Result<Array2<f64>> {
    let (r2_mm, gram_mm) = inducing_geometry(z);
    let (kmm, knm) = (dynamics_fill(k, &r2_mm, &gram_mm), dynamics_cross(k, xin, z)?);
    Whitened::new(&kmm, &knm, k.precision)?.weights(xout)
}
