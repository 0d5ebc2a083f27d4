//! The sparse GIDRM fit ([`crate::gidrm::Approximation::Sparse`] in
//! [`Gidrm::fit_with`]): the dense schedule on the variational DTC objective
//! (`docs/model.md` section 2.2). The fitted model is a [`super::GidrmModel`] with
//! inducing points, predicting from the bound's optimal inducing distribution
//! (`super::predictor`), so that nothing N x N is formed.

use ndarray::{Array1, Array2};

use super::fit::{FitReport, Start, StartPoint};
use super::inducing::kmeans_inducing;
use super::model::Parts;
use super::params::{Gidrm, Optimizer};
use super::training::TrainingSet;
use crate::error::{check_input, Error, Result};
use crate::likelihood::{Layout, ObjectiveSettings, SparseObjective};
use crate::observer::{Observer, Stage};

impl Gidrm {
    /// The sparse fit with `inducing` points: they start at the start's own
    /// ([`Start::inducing`], a warm start) or by k-means on the starting latent points,
    /// and are optimised with them. Returns the model's parts and the fit's report (but
    /// for its seconds). Whole-frame masks and [`Optimizer::Lbfgs`] only.
    pub(crate) fn fit_sparse_parts(
        &self,
        data: &TrainingSet,
        mut start: Start,
        inducing: usize,
        stage: Stage,
        observer: &mut dyn Observer,
    ) -> Result<(Parts, FitReport)> {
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
        let warm_z = start.inducing.take();
        let StartPoint { latent, mean, y_observed, y_centred, hyper, free_rows, lambda } =
            self.start_point(data, start)?;
        let (n, d) = data.y().dim();
        let layout = Layout::new(n, self.latent_dim, data.missing(), data.segment_starts())?;
        let z = match warm_z {
            Some(z) => checked_start_inducing(z, n, self.latent_dim)?,
            None => kmeans_inducing(latent.view(), inducing)?,
        };
        let settings = ObjectiveSettings { lambda, kappa: self.kappa };
        let mut objective = SparseObjective::new(
            layout,
            settings,
            y_centred,
            latent.clone(),
            free_rows,
            Array1::ones(d),
            z.nrows(),
        )?;
        objective.set_parallel_terms(self.term_threads == 2);
        let mut theta = objective.pack(latent.view(), &hyper, z.view())?;
        let (report, w) = self.run_schedule(&mut objective, &mut theta, stage, observer)?;
        let (latent, hyper, z) = objective.unpack(&theta)?;
        let parts = Parts {
            latent,
            hyper,
            w,
            mean,
            y_observed,
            missing: data.missing().to_vec(),
            segment_starts: data.segment_starts().to_vec(),
            lambda,
            kappa: self.kappa,
            inducing: Some(z),
        };
        Ok((parts, report))
    }
}

/// A warm start's inducing points: q columns, 1..=N rows, finite.
fn checked_start_inducing(z: Array2<f64>, n: usize, q: usize) -> Result<Array2<f64>> {
    if z.ncols() != q || z.nrows() == 0 || z.nrows() > n {
        return Err(Error::Shape {
            what: "start inducing points",
            expected: format!("M x {q} with 1 <= M <= {n} (the frames)"),
            got: format!("{}x{}", z.nrows(), z.ncols()),
        });
    }
    check_input("start inducing points", z.view())?;
    Ok(z)
}

#[cfg(test)]
mod tests {
    use ndarray::{Array1, Array2, Axis};

    use crate::error::Error;
    use crate::gidrm::model::{GidrmModel, Parts};
    use crate::likelihood::sparse::INDUCING_JITTER;
    use crate::likelihood::Hyperparameters;
    use crate::linalg::Cholesky;

    fn parts(latent: &Array2<f64>, y: &Array2<f64>, inducing: Option<Array2<f64>>) -> Parts {
        let n = latent.nrows();
        Parts {
            latent: latent.clone(),
            hyper: Hyperparameters::default(),
            w: Array1::ones(y.ncols()),
            mean: y.mean_axis(Axis(0)).unwrap(),
            y_observed: y.clone(),
            missing: vec![false; n],
            segment_starts: vec![0],
            lambda: 1.0,
            kappa: 1e3,
            inducing,
        }
    }

    fn path(n: usize) -> (Array2<f64>, Array2<f64>) {
        let latent = Array2::from_shape_fn((n, 2), |(t, j)| {
            let ph = t as f64 * 0.4 + j as f64;
            (1.0 + 0.3 * j as f64) * ph.sin()
        });
        let y = Array2::from_shape_fn((n, 4), |(t, c)| (t as f64 * 0.3 + c as f64).cos() * 2.0);
        (latent, y)
    }

    /// With every latent point inducing (M = N, Z = X), the DTC predictions are the
    /// dense model's up to the inducing jitter.
    #[test]
    fn predictions_with_every_point_inducing_match_the_dense_model() {
        let n = 24;
        let (latent, y) = path(n);
        let dense = GidrmModel::assemble(parts(&latent, &y, None), None).unwrap();
        let sparse = GidrmModel::assemble(parts(&latent, &y, Some(latent.clone())), None).unwrap();
        assert_eq!(sparse.inducing().unwrap().dim(), (n, 2));
        assert!(dense.inducing().is_none());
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
        let (ld, ls) = (
            dense.loo_standardised_residuals().unwrap(),
            sparse.loo_standardised_residuals().unwrap(),
        );
        for (a, b) in ld.iter().zip(ls.iter()) {
            assert!((a - b).abs() < 1e-3 * (1.0 + a.abs()), "leave-one-out {a} vs {b}");
        }
    }

    /// With M < N the model's mean and variance are the DTC formulas written out with
    /// full solves (the old `SparseGidrmModel`'s): mean `k_*m Sigma^-1 beta K_mn Y`,
    /// variance `k_** + 1/beta - k^T K_mm^-1 k + k^T Sigma^-1 k`; the dynamics mean
    /// likewise with the dynamics kernel on Xin -> Xout.
    #[test]
    fn sparse_predictions_are_the_dtc_formulas() {
        let n = 30;
        let (latent, y) = path(n);
        let z = latent.select(Axis(0), &[1, 5, 9, 14, 20, 27]);
        let model = GidrmModel::assemble(parts(&latent, &y, Some(z.clone())), None).unwrap();
        let h = Hyperparameters::default();
        let k = h.observation;
        let jittered = |mut m: Array2<f64>| {
            m.diag_mut().mapv_inplace(|v| v + INDUCING_JITTER);
            m
        };
        let kmm = jittered(k.cross(z.view(), z.view()));
        let knm = k.cross(latent.view(), z.view());
        let sigma = &kmm + &(knm.t().dot(&knm) * k.precision);
        let yc = &y - &y.mean_axis(Axis(0)).unwrap();
        let cs = Cholesky::factor(sigma.view(), "Sigma").unwrap();
        let cm = Cholesky::factor(kmm.view(), "K_mm").unwrap();
        let wy = cs.solve((knm.t().dot(&yc) * k.precision).view()).unwrap();
        let probe = Array2::from_shape_fn((4, 2), |(i, j)| 0.5 * i as f64 - 0.9 + 0.3 * j as f64);
        let pred = model.predict(probe.view()).unwrap();
        for (i, x) in probe.rows().into_iter().enumerate() {
            let kx = k.cross(x.insert_axis(Axis(0)), z.view()).row(0).to_owned();
            let mean = kx.dot(&wy) + y.mean_axis(Axis(0)).unwrap();
            let var = k.self_covariance() - kx.dot(&cm.solve_vec(&kx).unwrap())
                + kx.dot(&cs.solve_vec(&kx).unwrap());
            for (a, b) in mean.iter().zip(pred.mean.row(i)) {
                assert!((a - b).abs() < 1e-9 * (1.0 + a.abs()), "mean {a} vs {b}");
            }
            assert!((var - pred.variance[i]).abs() < 1e-9, "{var} vs {}", pred.variance[i]);
        }
        let dk = h.dynamics;
        let dyn_cross = |a: &Array2<f64>| {
            Array2::from_shape_fn((a.nrows(), z.nrows()), |(i, j)| {
                dk.cross_one(a.row(i), z.view())[j]
            })
        };
        let (xin, xout) =
            (latent.slice(ndarray::s![..n - 1, ..]).to_owned(), latent.slice(ndarray::s![1.., ..]));
        let knm_x = dyn_cross(&xin);
        let sigma_x = jittered(dyn_cross(&z)) + knm_x.t().dot(&knm_x) * dk.precision;
        let wx = Cholesky::factor(sigma_x.view(), "Sigma_X")
            .unwrap()
            .solve((knm_x.t().dot(&xout) * dk.precision).view())
            .unwrap();
        // Leave-one-out under the Nystrom marginal C = Q + I / beta2, inverted directly.
        let q = knm.dot(&cm.solve(knm.t()).unwrap());
        let mut c = q.clone();
        c.diag_mut().mapv_inplace(|v| v + 1.0 / k.precision);
        let cinv = Cholesky::factor(c.view(), "C").unwrap().inverse();
        let a = cinv.dot(&yc);
        let loo = model.loo_standardised_residuals().unwrap();
        for d in 0..y.ncols() {
            let z2 = (0..n).map(|i| a[[i, d]].powi(2) / cinv[[i, i]]).sum::<f64>() / n as f64;
            assert!((z2 - loo[d]).abs() < 1e-6 * (1.0 + z2), "leave-one-out {z2} vs {}", loo[d]);
        }
        let x0 = probe.row(2);
        let expected = wx.t().dot(&dk.cross_one(x0, z.view()));
        let got = model.dynamics_mean(x0).unwrap();
        for (a, b) in expected.iter().zip(got.iter()) {
            assert!((a - b).abs() < 1e-9 * (1.0 + a.abs()), "dynamics {a} vs {b}");
        }
    }

    /// A kernel matrix between the rows of two point sets.
    type KernelMatrix<'a> = dyn Fn(&Array2<f64>, &Array2<f64>) -> Array2<f64> + 'a;

    /// The DTC predictions from N x N algebra on the Nystrom marginal
    /// `C = Q + I / beta`, `Q = K_nm (K_mm + eps I)^-1 K_mn`: for a kernel matrix
    /// function `cross`, inputs `x` -> centred outputs `y` and probes, the means
    /// `k_*^T G C^-1 y` and the quadratic forms `v^T C^-1 v` (`G = (K_mm + eps I)^-1 K_mn`,
    /// `v = G k_*`, the variance being `k_** - v^T C^-1 v`), and `C^-1`.
    fn nystrom_reference(
        cross: &KernelMatrix<'_>,
        (x, z, y, probe): (&Array2<f64>, &Array2<f64>, &Array2<f64>, &Array2<f64>),
        beta: f64,
    ) -> (Array2<f64>, Array1<f64>, Array2<f64>) {
        let mut kmm = cross(z, z);
        kmm.diag_mut().mapv_inplace(|v| v + INDUCING_JITTER);
        let knm = cross(x, z);
        let g = Cholesky::factor(kmm.view(), "K_mm").unwrap().solve(knm.t()).unwrap();
        let mut c = knm.dot(&g);
        c.diag_mut().mapv_inplace(|v| v + 1.0 / beta);
        let chol_c = Cholesky::factor(c.view(), "C").unwrap();
        let v = g.t().dot(&cross(z, probe)); // N x probes
        let mean = v.t().dot(&chol_c.solve(y.view()).unwrap());
        let quad = (&v * &chol_c.solve(v.view()).unwrap()).sum_axis(Axis(0));
        (mean, quad, chol_c.inverse())
    }

    /// At the noise precisions fits reach (beta2, alpha4 ~ 1e6) and M = N, Z = X, where
    /// `K_mm + eps I + beta K_mn K_nm` has a condition number near 1e15, the predictor
    /// (whitened: `B = I + beta L^-1 K_mn K_nm L^-T`) still gives the DTC mean, variance,
    /// dynamics mean and leave-one-out residuals of the N x N Nystrom form.
    #[test]
    fn predictions_at_a_high_noise_precision_match_the_nystrom_form() {
        let n = 40;
        let (latent, y) = path(n);
        let mut p = parts(&latent, &y, Some(latent.clone()));
        let beta = 1e6;
        p.hyper.observation.precision = beta;
        p.hyper.dynamics.precision = beta;
        let (k, dk) = (p.hyper.observation, p.hyper.dynamics);
        let model = GidrmModel::assemble(p, None).unwrap();
        let mean_y = y.mean_axis(Axis(0)).unwrap();
        let yc = &y - &mean_y;
        let probe = Array2::from_shape_fn((6, 2), |(i, j)| 0.31 * i as f64 - 0.9 + 0.2 * j as f64);
        let obs = |a: &Array2<f64>, b: &Array2<f64>| k.cross(a.view(), b.view());
        let (mean, quad, cinv) = nystrom_reference(&obs, (&latent, &latent, &yc, &probe), beta);
        let pred = model.predict(probe.view()).unwrap();
        for (i, row) in mean.rows().into_iter().enumerate() {
            for (a, b) in (&row + &mean_y).iter().zip(pred.mean.row(i)) {
                assert!((a - b).abs() < 1e-7 * (1.0 + a.abs()), "mean {a} vs {b}");
            }
            let var = k.self_covariance() - quad[i];
            assert!(
                (var - pred.variance[i]).abs() < 1e-9,
                "variance {var} vs {}",
                pred.variance[i]
            );
        }
        let dyn_k = |a: &Array2<f64>, b: &Array2<f64>| {
            Array2::from_shape_fn((a.nrows(), b.nrows()), |(i, j)| {
                dk.cross_one(a.row(i), b.view())[j]
            })
        };
        let (xin, xout) =
            (latent.slice(ndarray::s![..n - 1, ..]).to_owned(), latent.slice(ndarray::s![1.., ..]));
        let (dyn_mean, _, _) =
            nystrom_reference(&dyn_k, (&xin, &latent, &xout.to_owned(), &probe), beta);
        for (i, x) in probe.rows().into_iter().enumerate() {
            for (a, b) in dyn_mean.row(i).iter().zip(model.dynamics_mean(x).unwrap().iter()) {
                assert!((a - b).abs() < 1e-7 * (1.0 + a.abs()), "dynamics {a} vs {b}");
            }
        }
        let a = cinv.dot(&yc);
        let loo = model.loo_standardised_residuals().unwrap();
        for d in 0..y.ncols() {
            let z2 = (0..n).map(|i| a[[i, d]].powi(2) / cinv[[i, i]]).sum::<f64>() / n as f64;
            assert!((z2 - loo[d]).abs() < 1e-6 * (1.0 + z2), "leave-one-out {z2} vs {}", loo[d]);
        }
    }

    /// Inducing points of the wrong width, none, or a non-finite one: a typed error
    /// naming them, never a panic.
    #[test]
    fn inconsistent_inducing_points_are_an_invalid_model() {
        let (latent, y) = path(10);
        let mut nan = latent.slice(ndarray::s![..3, ..]).to_owned();
        nan[[1, 0]] = f64::NAN;
        let too_many = Array2::zeros((11, 2));
        for z in [Array2::zeros((3, 3)), Array2::zeros((0, 2)), nan, too_many] {
            match GidrmModel::assemble(parts(&latent, &y, Some(z)), None) {
                Err(Error::InvalidModel { what, .. }) => {
                    assert!(what.contains("inducing"), "{what}")
                }
                other => panic!("expected InvalidModel naming inducing, got {other:?}"),
            }
        }
    }

    /// A latent input of the wrong length is a typed error naming its shape, not a panic.
    #[test]
    fn wrong_latent_length_is_a_shape_error() {
        let latent = Array2::from_shape_fn((8, 2), |(t, j)| (t as f64 * 0.5 + j as f64).sin());
        let y = Array2::from_shape_fn((8, 3), |(t, c)| (t as f64 * 0.3 + c as f64).cos());
        let z = latent.slice(ndarray::s![..4, ..]).to_owned();
        let model = GidrmModel::assemble(parts(&latent, &y, Some(z)), None).unwrap();
        for bad in [Array1::zeros(3), Array1::zeros(1), Array1::zeros(0)] {
            let err = model.dynamics_mean(bad.view()).unwrap_err();
            assert!(matches!(err, Error::Shape { .. }), "{err}");
            assert!(err.to_string().contains("rows x 2"), "{err}");
        }
        let err = model.predict(Array2::zeros((2, 3)).view()).unwrap_err();
        assert!(err.to_string().contains("rows x 2"), "{err}");
    }
}
