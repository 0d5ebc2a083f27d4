//! The pose -> latent search: for a pose y, the latent point x whose mapping f(x)
//! explains it best, by L-BFGS with the analytic gradient. (Not the paper's
//! "projection", which is the placement of gap points on the chord AB, eqs. 13-16, in
//! [`crate::projection`].)

use ndarray::{Array1, Array2, ArrayView1, ArrayView2, Axis};

use super::model::GidrmModel;
use crate::error::{Error, Result};
use crate::optim::{Lbfgs, LbfgsSettings};

/// Weight of the prior `|x|^2 / 2` in [`GidrmModel::latent_search_cost`]: tiny, so it
/// only matters where the data term is flat (far from every training point).
pub const LATENT_SEARCH_PRIOR: f64 = 1e-6;

/// What [`GidrmModel::latent_search`] minimises for each pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum LatentSearchCost {
    /// `E(x) = 1/2 sum_d w_d^2 (f(x)_d - y_d)^2` (+ the tiny prior): the pose error alone,
    /// channels weighted by the model's own scales W. The default.
    #[default]
    Weighted,
    /// The negative log predictive density of the pose, `E(x) / s(x) + D/2 ln s(x)` (+ the
    /// tiny prior), with `s(x) = k(x, x) - k_x^T K_Y^-1 k_x` the predictive variance
    /// (noise included). The `ln s` term keeps x near the training points, where f is
    /// trustworthy. Costs a solve with K_Y per evaluation.
    Likelihood,
    /// `1/2 |f(x) - y|^2` (+ the tiny prior): every channel weighted alike, in the
    /// caller's units (W ~ 1 / channel scale lets barely-moving channels dominate the
    /// weighted cost; this one does not).
    Unweighted,
}

impl GidrmModel {
    /// The search cost of one pose `y` (D, caller units) at latent point `x` (q), and its
    /// gradient in x, for the chosen [`LatentSearchCost`]. The gradient is analytic:
    /// `df/dx = sum_i (K_Y^-1 Y)_i dk(x, x_i)/dx` with `dk/dx = -beta1 (x - x_i) k(x, x_i)`
    /// (a sparse model: the sum runs over the inducing points with their weights).
    pub fn latent_search_cost(
        &self,
        x: ArrayView1<'_, f64>,
        y: ArrayView1<'_, f64>,
        cost: LatentSearchCost,
    ) -> Result<(f64, Array1<f64>)> {
        self.check_latent(x.insert_axis(Axis(0)))?;
        self.check_pose(y.insert_axis(Axis(0)), "pose to search")?;
        let mut g = vec![0.0; x.len()];
        let yc = &y - self.mean();
        let v = self.search_eval(&x.to_vec(), yc.view(), &mut g, cost)?;
        Ok((v, Array1::from(g)))
    }

    /// The cost and its gradient (into `g`) for a centred pose `yc` = y - mean.
    fn search_eval(
        &self,
        x: &[f64],
        yc: ArrayView1<'_, f64>,
        g: &mut [f64],
        cost: LatentSearchCost,
    ) -> Result<f64> {
        let obs = self.hyperparameters().observation;
        let p = &self.predictor;
        let xo = &p.basis_y;
        let k = obs.cross_one(ArrayView1::from(x), xo.view());
        // f(x) - mean = sum_i k_i A_i, A = K_Y^-1 Y_centred (sparse: the weights on Z).
        let f = p.weights_y.t().dot(&k);
        let d = self.n_channels();
        let mut value = 0.0;
        let mut r = Array1::<f64>::zeros(d);
        for c in 0..d {
            let e = f[c] - yc[c];
            let w2 = if cost == LatentSearchCost::Unweighted { 1.0 } else { self.w()[c].powi(2) };
            value += 0.5 * w2 * e * e;
            r[c] = w2 * e;
        }
        // coef_i = A_i . r (the weighted residual seen by kernel i).
        let mut coef = p.weights_y.dot(&r);
        let prior = 0.5 * LATENT_SEARCH_PRIOR * x.iter().map(|v| v * v).sum::<f64>();
        let total = match cost {
            LatentSearchCost::Weighted | LatentSearchCost::Unweighted => value,
            LatentSearchCost::Likelihood => {
                // L = E / s + D/2 ln s; ds/dx = sum_i (-2 v_i) dk_i/dx with v = K_Y^-1 k
                // (sparse: v = K_mm^-1 k - Sigma^-1 k).
                let v = p.variance_weights(&k)?;
                let s = (obs.self_covariance() - k.dot(&v)).max(1e-300);
                let dl_ds = -value / (s * s) + 0.5 * d as f64 / s;
                coef.zip_mut_with(&v, |ci, &vi| *ci = *ci / s - 2.0 * dl_ds * vi);
                value / s + 0.5 * d as f64 * s.ln()
            }
        };
        for (j, gj) in g.iter_mut().enumerate() {
            *gj = LATENT_SEARCH_PRIOR * x[j];
        }
        // dE/dx = sum_i coef_i dk(x, x_i)/dx, the kernel's own gradient.
        let xv = ArrayView1::from(x);
        for (i, xi) in xo.rows().into_iter().enumerate() {
            obs.add_cross_gradient(xv, xi, coef[i], g);
        }
        Ok(total + prior)
    }

    /// For each pose (rows of `y`, M x D, caller units), the latent point of the observed
    /// training frame nearest to it in the distance of `cost`: `sum_d w_d^2 (y_d - y_id)^2`,
    /// or plain Euclidean for [`LatentSearchCost::Unweighted`]. A global start for
    /// [`GidrmModel::latent_search`].
    pub fn nearest_training_latent(
        &self,
        y: ArrayView2<'_, f64>,
        cost: LatentSearchCost,
    ) -> Result<Array2<f64>> {
        self.check_pose(y, "poses")?;
        let w2 = if cost == LatentSearchCost::Unweighted {
            Array1::ones(self.n_channels())
        } else {
            self.w().mapv(|v| v * v)
        };
        let mut out = Array2::zeros((y.nrows(), self.latent_dim()));
        for (k, yk) in y.rows().into_iter().enumerate() {
            let yc = &yk - self.mean();
            let mut best = (f64::INFINITY, 0);
            for (i, yi) in self.y_centred.rows().into_iter().enumerate() {
                let dist: f64 = yi
                    .iter()
                    .zip(yc.iter())
                    .zip(w2.iter())
                    .map(|((a, b), w)| w * (a - b) * (a - b))
                    .sum();
                if dist < best.0 {
                    best = (dist, i);
                }
            }
            out.row_mut(k).assign(&self.latent_observed.row(best.1));
        }
        Ok(out)
    }

    /// The pose -> latent search: for each row y_k of `y` (M x D, caller units), the
    /// latent point x minimising [`GidrmModel::latent_search_cost`], found by the crate's
    /// L-BFGS with the analytic gradient, at most `iterations` steps from row k of
    /// `start` (M x q). A local search: the start decides which branch of the latent
    /// path it lands on (the IDRPPO back-mapping g is a good start, see
    /// [`crate::Model::transfer_searched`]). The result never has a higher cost than its
    /// start; `iterations = 0` returns `start`.
    pub fn latent_search(
        &self,
        y: ArrayView2<'_, f64>,
        start: ArrayView2<'_, f64>,
        iterations: usize,
        cost: LatentSearchCost,
    ) -> Result<Array2<f64>> {
        self.check_pose(y, "poses to search")?;
        let q = self.latent_dim();
        if start.dim() != (y.nrows(), q) {
            return Err(Error::Shape {
                what: "latent search start",
                expected: format!("{}x{q} (one latent point per pose)", y.nrows()),
                got: format!("{}x{}", start.nrows(), start.ncols()),
            });
        }
        crate::error::check_input("latent search start", start)?;
        let mut out = start.to_owned();
        if iterations == 0 {
            return Ok(out);
        }
        let mut grad = vec![0.0; q];
        for (k, yk) in y.rows().into_iter().enumerate() {
            let yc = &yk - self.mean();
            let mut x = start.row(k).to_vec();
            let mut lbfgs = Lbfgs::new(q, LbfgsSettings::default());
            lbfgs.minimize(&mut x, &mut grad, iterations, |p, g| {
                self.search_eval(p, yc.view(), g, cost)
            })?;
            if let Some(j) = x.iter().position(|v| !v.is_finite()) {
                return Err(Error::NonFinite { what: "searched latent points", row: k, col: j });
            }
            out.row_mut(k).assign(&Array1::from(x));
        }
        Ok(out)
    }
}
