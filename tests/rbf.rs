//! Tests of the orthogonal-forward-selection RBF network.

use idrppo::rbf::{Rbf, StopReason, Width};
use idrppo::Error;
use ndarray::{array, Array1, Array2};
use proptest::prelude::*;

/// Smooth synthetic data: N rows on a 1-D curve embedded in `din` dimensions,
/// targets a smooth function of the phase.
fn curve(n: usize, din: usize, dout: usize) -> (Array2<f64>, Array2<f64>) {
    let x = Array2::from_shape_fn((n, din), |(k, d)| {
        let t = k as f64 / n as f64 * std::f64::consts::TAU;
        (t * (1.0 + d as f64 * 0.3) + d as f64).sin()
    });
    let y = Array2::from_shape_fn((n, dout), |(k, o)| {
        let t = k as f64 / n as f64 * std::f64::consts::TAU;
        (t + o as f64).cos() + 0.5 * (2.0 * t).sin() + o as f64
    });
    (x, y)
}

fn mse(a: &Array2<f64>, b: &Array2<f64>) -> f64 {
    (a - b).mapv(|v| v * v).sum() / a.len() as f64
}

/// Solve a small dense system by Gaussian elimination with partial pivoting.
fn solve(mut a: Array2<f64>, mut b: Array2<f64>) -> Array2<f64> {
    let n = a.nrows();
    for c in 0..n {
        let piv = (c..n).max_by(|&i, &j| a[[i, c]].abs().total_cmp(&a[[j, c]].abs())).unwrap();
        for k in 0..n {
            a.swap([c, k], [piv, k]);
        }
        for k in 0..b.ncols() {
            b.swap([c, k], [piv, k]);
        }
        for r in (c + 1)..n {
            let f = a[[r, c]] / a[[c, c]];
            for k in c..n {
                a[[r, k]] -= f * a[[c, k]];
            }
            for k in 0..b.ncols() {
                b[[r, k]] -= f * b[[c, k]];
            }
        }
    }
    for r in (0..n).rev() {
        for k in 0..b.ncols() {
            let mut v = b[[r, k]];
            for j in (r + 1)..n {
                v -= a[[r, j]] * b[[j, k]];
            }
            b[[r, k]] = v / a[[r, r]];
        }
    }
    b
}

#[test]
fn interpolates_with_all_centres() {
    let (x, y) = curve(25, 4, 3);
    let net = Rbf::builder()
        .epsilon(0.0)
        .width(Width::Fixed(2.0))
        .bias(false)
        .build()
        .unwrap()
        .fit(x.view(), y.view())
        .unwrap();
    assert_eq!(net.n_centres(), 25);
    let pred = net.predict(x.view()).unwrap();
    let err = (&pred - &y).mapv(f64::abs).fold(0.0f64, |m, &v| m.max(v));
    assert!(err < 1e-7, "max interpolation error {err}");
}

#[test]
fn interpolates_with_bias_and_median_width() {
    let (x, y) = curve(30, 6, 2);
    let net = Rbf::builder().epsilon(0.0).build().unwrap().fit(x.view(), y.view()).unwrap();
    assert!(net.width() > 0.0);
    let pred = net.predict(x.view()).unwrap();
    let err = (&pred - &y).mapv(f64::abs).fold(0.0f64, |m, &v| m.max(v));
    // Near-dependent columns may be skipped, so allow a small residual.
    assert!(err < 1e-4, "max interpolation error {err}");
    assert!(net.selection().unwrap().training_mse < 1e-9);
}

#[test]
fn matches_direct_least_squares() {
    let (x, y) = curve(20, 3, 2);
    let net = Rbf::builder()
        .epsilon(0.0)
        .max_centres(6)
        .width(Width::Fixed(1.0))
        .build()
        .unwrap()
        .fit(x.view(), y.view())
        .unwrap();
    assert_eq!(net.n_centres(), 6);
    let order = net.selection().unwrap().selection_order.to_vec();
    let b = net.width();
    // Design matrix with the selected columns in selection order.
    let phi = Array2::from_shape_fn((20, order.len()), |(k, j)| match order[j] {
        Some(c) => {
            let d: f64 = x.row(k).iter().zip(x.row(c)).map(|(a, b)| (a - b) * (a - b)).sum();
            (-b * d).exp()
        }
        None => 1.0,
    });
    let w_ls = solve(phi.t().dot(&phi), phi.t().dot(&y));
    // Rearrange the network weights into selection order.
    let mut w_net = Array2::<f64>::zeros(w_ls.dim());
    let mut ci = 0;
    for (j, o) in order.iter().enumerate() {
        match o {
            Some(_) => {
                w_net.row_mut(j).assign(&net.weights().row(ci));
                ci += 1;
            }
            None => w_net.row_mut(j).assign(net.bias().unwrap()),
        }
    }
    let diff = (&w_net - &w_ls).mapv(f64::abs).fold(0.0f64, |m, &v| m.max(v));
    let scale = w_ls.mapv(f64::abs).fold(0.0f64, |m, &v| m.max(v));
    assert!(diff < 1e-6 * (1.0 + scale), "weights differ by {diff}");
    let fitted = phi.dot(&w_ls);
    assert!((mse(&fitted, &y) - net.selection().unwrap().training_mse).abs() < 1e-10);
}

#[test]
fn stops_at_epsilon() {
    let (x, y) = curve(40, 3, 2);
    let eps = 1e-3;
    let net = Rbf::builder().epsilon(eps).build().unwrap().fit(x.view(), y.view()).unwrap();
    let h = &net.selection().unwrap().error_history;
    assert!(net.selection().unwrap().training_mse < eps);
    // All steps but the last were at or above epsilon.
    for &e in &h[..h.len() - 1] {
        assert!(e >= eps);
    }
    assert!(net.n_centres() < 40);
}

#[test]
fn predict_one_matches_predict() {
    let (x, y) = curve(15, 3, 2);
    let net = Rbf::builder().epsilon(1e-4).build().unwrap().fit(x.view(), y.view()).unwrap();
    let all = net.predict(x.view()).unwrap();
    for k in 0..15 {
        let one = net.predict_one(x.row(k)).unwrap();
        for o in 0..2 {
            assert!((one[o] - all[[k, o]]).abs() < 1e-14);
        }
    }
}

#[test]
fn single_row() {
    let x = array![[1.0, 2.0]];
    let y = array![[3.0]];
    let net = Rbf::builder().epsilon(0.0).build().unwrap().fit(x.view(), y.view()).unwrap();
    assert!(net.selection().unwrap().training_mse < 1e-20);
    let p = net.predict(x.view()).unwrap();
    assert!((p[[0, 0]] - 3.0).abs() < 1e-12);
}

#[test]
fn duplicate_rows_are_skipped() {
    let x = array![[0.0], [0.0], [1.0], [1.0], [2.0]];
    let y = array![[1.0], [1.0], [2.0], [2.0], [0.0]];
    let net = Rbf::builder()
        .epsilon(0.0)
        .bias(false)
        .width(Width::Fixed(1.0))
        .build()
        .unwrap()
        .fit(x.view(), y.view())
        .unwrap();
    assert_eq!(net.n_centres(), 3);
    assert!(net.selection().unwrap().training_mse < 1e-20);
    assert!(net.selection().unwrap().error_history.iter().all(|v| v.is_finite()));
}

#[test]
fn bad_inputs_give_errors() {
    let (x, y) = curve(10, 2, 2);
    let p = Rbf::builder().build().unwrap();
    assert!(matches!(p.fit(x.view(), y.slice(ndarray::s![..9, ..])), Err(Error::Shape { .. })));
    let empty = Array2::<f64>::zeros((0, 2));
    assert!(matches!(p.fit(empty.view(), empty.view()), Err(Error::TooFewFrames { .. })));
    let mut xn = x.clone();
    xn[[3, 1]] = f64::NAN;
    assert!(matches!(p.fit(xn.view(), y.view()), Err(Error::NonFinite { row: 3, col: 1, .. })));
    let mut yn = y.clone();
    yn[[2, 0]] = f64::INFINITY;
    assert!(matches!(p.fit(x.view(), yn.view()), Err(Error::NonFinite { .. })));
    for bad in [
        Rbf::builder().epsilon(-1.0),
        Rbf::builder().epsilon(f64::NAN),
        Rbf::builder().width(Width::Fixed(0.0)),
        Rbf::builder().width(Width::Fixed(-2.0)),
        Rbf::builder().max_centres(0),
        Rbf::builder().dependence_tol(1.0),
    ] {
        assert!(matches!(bad.build(), Err(Error::InvalidParameter { .. })));
    }
    let net = p.fit(x.view(), y.view()).unwrap();
    let wrong = Array2::<f64>::zeros((3, 5));
    assert!(matches!(net.predict(wrong.view()), Err(Error::Shape { .. })));
    assert!(matches!(net.predict_one(Array1::zeros(1).view()), Err(Error::Shape { .. })));
    let nan = Array1::from(vec![f64::NAN, 0.0]);
    assert!(matches!(net.predict_one(nan.view()), Err(Error::NonFinite { .. })));
}

#[cfg(feature = "serde")]
#[test]
fn serde_round_trip() {
    let (x, y) = curve(12, 2, 2);
    let net = Rbf::builder().epsilon(1e-5).build().unwrap().fit(x.view(), y.view()).unwrap();
    let s = serde_json::to_string(&net).unwrap();
    let back: idrppo::rbf::RbfNetwork = serde_json::from_str(&s).unwrap();
    let a = net.predict(x.view()).unwrap();
    let b = back.predict(x.view()).unwrap();
    assert!((&a - &b).mapv(f64::abs).sum() < 1e-10);
    assert_eq!(net.selection().unwrap().selection_order, back.selection().unwrap().selection_order);
}

fn data_strategy() -> impl Strategy<Value = (Array2<f64>, Array2<f64>, f64)> {
    (2usize..25, 1usize..5, 1usize..4, 0.05f64..5.0).prop_flat_map(|(n, din, dout, b)| {
        (
            proptest::collection::vec(-2.0f64..2.0, n * din),
            proptest::collection::vec(-3.0f64..3.0, n * dout),
        )
            .prop_map(move |(xs, ys)| {
                (
                    Array2::from_shape_vec((n, din), xs).unwrap(),
                    Array2::from_shape_vec((n, dout), ys).unwrap(),
                    b,
                )
            })
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The selection error never rises; it ends below epsilon or at the cap (or with
    /// no independent candidate left); predict on the training inputs reproduces
    /// the final training error.
    #[test]
    fn selection_properties(
        (x, y, b) in data_strategy(),
        eps in prop_oneof![Just(0.0), 1e-4f64..0.5],
        cap in 1usize..30,
        bias in any::<bool>(),
    ) {
        let n = x.nrows();
        let net = Rbf::builder()
            .epsilon(eps)
            .width(Width::Fixed(b))
            .max_centres(cap)
            .bias(bias)
            .build().unwrap().fit(x.view(), y.view())
            .unwrap();
        let h = &net.selection().unwrap().error_history;
        let mut prev = net.selection().unwrap().initial_mse;
        for &e in h {
            prop_assert!(e <= prev * (1.0 + 1e-12) + 1e-15, "error rose: {} -> {}", prev, e);
            prev = e;
        }
        prop_assert!(net.n_centres() <= cap.min(n));
        prop_assert_eq!(h.len(), net.n_centres() + usize::from(net.bias().is_some()));
        match net.selection().unwrap().stop_reason {
            StopReason::Epsilon => prop_assert!(net.selection().unwrap().training_mse < eps),
            StopReason::MaxCentres => {
                prop_assert!(net.selection().unwrap().training_mse >= eps);
                prop_assert_eq!(net.n_centres(), cap.min(n));
            }
            StopReason::NoCandidates => {
                prop_assert!(net.selection().unwrap().training_mse >= eps);
                prop_assert!(net.n_centres() < cap.min(n));
            }
        }
        let pred = net.predict(x.view()).unwrap();
        let m = mse(&pred, &y);
        prop_assert!((m - net.selection().unwrap().training_mse).abs() <= 1e-8 * (1.0 + net.selection().unwrap().initial_mse),
            "predicted mse {} vs recorded {}", m, net.selection().unwrap().training_mse);
    }

    /// With all centres on distinct, well-separated points the fit interpolates.
    #[test]
    fn interpolation_property(n in 2usize..20, dout in 1usize..4, seed in 0u64..1000) {
        // Points on a line with spacing 1 and width b = 1: Phi is well conditioned.
        let x = Array2::from_shape_fn((n, 1), |(k, _)| k as f64);
        let y = Array2::from_shape_fn((n, dout), |(k, o)| {
            (((k * 31 + o * 17) as u64 + seed) % 13) as f64 / 13.0 - 0.5
        });
        let net = Rbf::builder()
            .epsilon(0.0)
            .width(Width::Fixed(1.0))
            .bias(false)
            .build().unwrap().fit(x.view(), y.view())
            .unwrap();
        prop_assert_eq!(net.n_centres(), n);
        let pred = net.predict(x.view()).unwrap();
        let err = (&pred - &y).mapv(f64::abs).fold(0.0f64, |m, &v| m.max(v));
        prop_assert!(err < 1e-9, "max error {}", err);
    }
}
