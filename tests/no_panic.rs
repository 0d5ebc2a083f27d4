//! "No panic on any public entry point": random shapes and values (NaN, huge, tiny,
//! negative) into the fits, the fitted models and the placement; every call returns Ok
//! with finite values or a typed error.

use idrppo::gidrm::LatentSearchCost;
use idrppo::projection::Projection;
use idrppo::rbf::Rbf;
use idrppo::{Gidrm, Idrppo, Iterations, TrainingSet};
use ndarray::Array2;
use proptest::prelude::*;

fn value() -> impl Strategy<Value = f64> {
    prop_oneof![
        200 => -3.0f64..3.0,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(1e300),
        1 => Just(-1e200),
        1 => Just(1e-300),
        1 => Just(0.0),
    ]
}

/// Mostly usable sizes (the small and empty ones too), mostly finite values.
fn matrix(max_rows: usize, max_cols: usize) -> impl Strategy<Value = Array2<f64>> {
    let rows = prop_oneof![1 => 0..=max_rows, 4 => (max_rows / 2)..=max_rows];
    let cols = prop_oneof![1 => 0..=max_cols, 4 => (max_cols / 2)..=max_cols];
    (rows, cols).prop_flat_map(|(r, c)| {
        proptest::collection::vec(value(), r * c)
            .prop_map(move |v| Array2::from_shape_vec((r, c), v).unwrap())
    })
}

/// A paired type I / type II motion (same frame count), usable sizes, mostly finite values.
fn pair() -> impl Strategy<Value = (Array2<f64>, Array2<f64>)> {
    (6usize..16, 3usize..7, 0usize..6).prop_flat_map(|(n, d1, d2)| {
        (
            proptest::collection::vec(value(), n * d1)
                .prop_map(move |v| Array2::from_shape_vec((n, d1), v).unwrap()),
            proptest::collection::vec(value(), n * d2)
                .prop_map(move |v| Array2::from_shape_vec((n, d2), v).unwrap()),
        )
    })
}

fn finite(a: &Array2<f64>) -> bool {
    a.iter().all(|v| v.is_finite())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn gidrm_fit_and_model_never_panic(y in matrix(16, 6), q in 0usize..4, mask_seed in any::<u64>(),
                                       probe in matrix(3, 6), n_roll in prop_oneof![Just(0usize), Just(3), Just(usize::MAX)]) {
        let missing: Vec<bool> = (0..y.nrows()).map(|t| (mask_seed >> (t % 64)) & 7 == 0).collect();
        let Ok(g) = Gidrm::builder().latent_dim(q).iterations(Iterations::new(1, 2)).build() else {
            prop_assert_eq!(q, 0);
            return Ok(());
        };
        let data = TrainingSet::new(y).with_missing(missing);
        if let Ok(model) = g.fit(&data) {
            prop_assert!(model.objective().is_finite());
            if let Ok(p) = model.predict(probe.view()) {
                prop_assert!(finite(&p.mean) && p.variance.iter().all(|v| v.is_finite()));
            }
            let x0 = model.latent().row(0).to_owned();
            if let Ok(r) = model.rollout(x0.view(), n_roll) {
                prop_assert!(finite(&r));
            }
            let start = Array2::zeros((probe.nrows(), model.latent_dim()));
            if let Ok(x) = model.latent_search(probe.view(), start.view(), 3, LatentSearchCost::Likelihood) {
                prop_assert!(finite(&x));
            }
        }
    }

    #[test]
    fn idrppo_fit_and_transfer_never_panic((y1, y2) in pair(), gap in 0usize..12,
                                           improved in any::<bool>(), probe in matrix(2, 6),
                                           long in matrix(40, 6)) {
        let n = y1.nrows();
        let missing: Vec<bool> = (0..n).map(|t| t == gap || t == gap + 1).collect();
        let builder = if improved { Idrppo::improved() } else { Idrppo::builder() };
        let config = builder
            .gidrm(Gidrm::builder().latent_dim(2).build().unwrap())
            .latent_learning(Iterations::new(1, 2))
            .refit(Iterations::new(1, 2))
            .type2_mapping(Iterations::new(1, 2))
            .build()
            .unwrap();
        // The training poses three times over: longer than twice the path, with its width.
        let tiled = ndarray::concatenate(ndarray::Axis(0), &[y1.view(); 3]).unwrap();
        let data = TrainingSet::new(y1).with_missing(missing);
        if let Ok(model) = config.fit(&data, Some(y2.view())) {
            prop_assert!(model.predict().iter().all(|v| v.is_finite()));
            if let Ok(out) = model.transfer(probe.view()) {
                prop_assert!(finite(&out));
            }
            for poses in [&probe, &long, &tiled] {
                for cyclic in [false, true] {
                    if let Ok(out) = model.transfer_aligned(poses.view(), cyclic) {
                        prop_assert!(finite(&out) && out.nrows() == poses.nrows());
                    }
                    if let Ok(frames) = model.aligned_frames(poses.view(), cyclic) {
                        prop_assert_eq!(frames.len(), poses.nrows());
                        prop_assert!(frames.iter().all(|&f| f < n), "{:?}", frames);
                    }
                }
            }
        }
    }

    #[test]
    fn placement_and_back_mapping_never_panic(x in matrix(12, 3), t in matrix(12, 2), gap in 0usize..12, c in value()) {
        let n = x.nrows();
        let missing: Vec<bool> = (0..n).map(|i| i == gap).collect();
        if let Ok(p) = Projection::builder().offset(c).build() {
            if let Ok((out, _)) = p.project_gaps(x.view(), &missing, &[0]) {
                prop_assert!(finite(&out));
            }
        }
        if let Ok(net) = Rbf::builder().build().unwrap().fit(x.view(), t.view()) {
            if let Ok(y) = net.predict(x.view()) {
                prop_assert!(finite(&y));
            }
        }
    }
}
