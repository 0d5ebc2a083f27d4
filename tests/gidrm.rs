//! Integration tests of `Gidrm::fit`: every bad input gives its own error (never a
//! panic), fits on generated smooth periodic data behave (monotone objective, accurate
//! reconstruction, sensible variance, missing frames filled, fixed latent points kept,
//! warm starts, observer, segments, dynamics), and whitened PCA against the reference.

mod common;

use idrppo::gidrm::{
    interpolate_missing_latent, whitened_pca, DynamicsWeight, Iterations, LatentFreedom, Start,
};
use idrppo::kernel::{DynamicsKernel, ObservationKernel};
use idrppo::likelihood::Hyperparameters;
use idrppo::observer::{Progress, Silent, Stage};
use idrppo::shared::read_csv_matrix;
use idrppo::{Error, Gidrm, GidrmModel, TrainingSet};
use ndarray::{s, Array1, Array2, ArrayView2, Axis};

// ---------------------------------------------------------------------------------------
// Generated data
// ---------------------------------------------------------------------------------------

const D: usize = 8;
const PERIOD: usize = 30;
const CYCLES: usize = 3;
const N: usize = PERIOD * CYCLES;

/// Deterministic uniform noise in [-1, 1] (a 64-bit LCG; no extra dependency).
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

/// Clean periodic motion: D channels of phase-shifted sines with a second harmonic,
/// different amplitudes and offsets, `n` frames of period `PERIOD`.
fn clean_motion(n: usize) -> Array2<f64> {
    Array2::from_shape_fn((n, D), |(t, d)| {
        let phase = 2.0 * std::f64::consts::PI * t as f64 / PERIOD as f64;
        let shift = 0.7 * d as f64;
        let amp = 1.0 + 0.25 * d as f64;
        let harmonic = 0.3 * (d % 3) as f64;
        amp * (phase + shift).sin() + harmonic * (2.0 * phase + 0.5 * shift).cos() + 0.5 * d as f64
    })
}

/// The clean motion plus uniform noise of amplitude 0.01.
fn noisy_motion(n: usize, seed: u64) -> Array2<f64> {
    let mut rng = Lcg(seed);
    let mut y = clean_motion(n);
    y.mapv_inplace(|v| v + 0.01 * rng.next());
    y
}

fn config(q: usize, outer: usize, inner: usize) -> Gidrm {
    Gidrm::builder()
        .latent_dim(q)
        .iterations(Iterations::new(outer, inner))
        .build()
        .expect("valid configuration")
}

fn small() -> Gidrm {
    config(3, 3, 2)
}

fn frob(a: ArrayView2<'_, f64>) -> f64 {
    a.iter().map(|v| v * v).sum::<f64>().sqrt()
}

fn tiny(value: f64) -> f64 {
    1e-9 * (1.0 + value.abs())
}

fn assert_monotone(model: &GidrmModel) {
    let r = model.report();
    assert!(!r.objective_history.is_empty());
    assert_eq!(r.objective_history.len(), r.outer_iterations);
    assert!(r.initial_objective.is_finite() && r.final_objective.is_finite());
    let mut prev = r.initial_objective;
    for (k, &v) in r.objective_history.iter().enumerate() {
        assert!(v.is_finite(), "objective {k} is {v}");
        assert!(v <= prev + tiny(prev), "objective rose at outer iteration {k}: {prev} -> {v}");
        prev = v;
    }
    assert!(
        r.final_objective <= prev + tiny(prev),
        "final W update raised the objective: {prev} -> {}",
        r.final_objective
    );
    assert!(
        r.final_objective <= r.initial_objective,
        "final {} > initial {}",
        r.final_objective,
        r.initial_objective
    );
}

// ---------------------------------------------------------------------------------------
// Bad input: each gives its specific error, never a panic
// ---------------------------------------------------------------------------------------

#[test]
fn empty_motion_is_too_few_frames() {
    let err = small().fit(&TrainingSet::new(Array2::zeros((0, D)))).unwrap_err();
    assert!(matches!(err, Error::TooFewFrames { needed: 5, got: 0, .. }), "{err:?}");
    let err = small().fit(&TrainingSet::new(Array2::zeros((0, 0)))).unwrap_err();
    assert!(matches!(err, Error::Empty { .. }), "{err:?}");
}

#[test]
fn huge_values_in_the_data_are_refused_naming_the_input() {
    let mut y = noisy_motion(40, 3);
    y[[7, 2]] = 1e300;
    let err = small().fit(&TrainingSet::new(y)).unwrap_err();
    match err {
        Error::InvalidParameter { name, value, .. } => {
            assert_eq!(name, "motion (observed frames)");
            assert!(value.contains("frame 7, channel 2"), "{value}");
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn rollout_of_a_huge_length_is_an_error_not_a_panic() {
    let model = small().fit(&TrainingSet::new(noisy_motion(40, 4))).unwrap();
    let x0 = model.latent().row(0).to_owned();
    for n in [usize::MAX / 16, usize::MAX, 1 << 40] {
        let err = model.rollout(x0.view(), n).unwrap_err();
        assert!(matches!(err, Error::InvalidParameter { name: "rollout steps", .. }), "{err:?}");
    }
    assert_eq!(model.rollout(x0.view(), 5).unwrap().dim(), (5, 3));
}

#[test]
fn fewer_than_q_plus_two_frames_is_too_few_frames() {
    for q in 1..4 {
        let g = config(q, 2, 2);
        let err = g.fit(&TrainingSet::new(noisy_motion(q + 1, 1))).unwrap_err();
        assert!(
            matches!(err, Error::TooFewFrames { needed, got, .. } if needed == q + 2 && got == q + 1),
            "{err:?}"
        );
    }
    // Exactly q + 2 frames is accepted by the validation.
    assert!(TrainingSet::new(noisy_motion(5, 1)).validate(3).is_ok());
}

#[test]
fn q_zero_is_rejected_by_the_builder() {
    let err = Gidrm::builder().latent_dim(0).build().unwrap_err();
    assert!(matches!(err, Error::InvalidParameter { name: "latent_dim", .. }), "{err:?}");
    // And by the data validation.
    let err = TrainingSet::new(noisy_motion(20, 1)).validate(0).unwrap_err();
    assert!(matches!(err, Error::InvalidParameter { name: "latent_dim", .. }), "{err:?}");
}

#[test]
fn q_at_least_d_is_invalid() {
    let y = noisy_motion(40, 1);
    for q in [D, D + 1] {
        let err = config(q, 2, 2).fit(&TrainingSet::new(y.clone())).unwrap_err();
        assert!(
            matches!(err, Error::InvalidParameter { name: "latent_dim", .. }),
            "q = {q}: {err:?}"
        );
    }
}

#[test]
fn non_finite_observed_values_are_rejected() {
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut y = noisy_motion(40, 1);
        y[[7, 3]] = bad;
        let err = small().fit(&TrainingSet::new(y)).unwrap_err();
        assert!(matches!(err, Error::NonFinite { row: 7, col: 3, .. }), "{bad}: {err:?}");
    }
}

#[test]
fn nan_in_a_missing_row_is_accepted() {
    let mut y = noisy_motion(40, 1);
    y.row_mut(7).fill(f64::NAN);
    y[[8, 0]] = f64::INFINITY;
    let mut missing = vec![false; 40];
    missing[7] = true;
    missing[8] = true;
    let model = small()
        .fit(&TrainingSet::new(y).with_missing(missing))
        .expect("NaN in missing rows is fine");
    assert!(model.latent().iter().all(|v| v.is_finite()));
    assert!(model.mean().iter().all(|v| v.is_finite()));
    assert!(model.objective().is_finite());
}

#[test]
fn mask_of_wrong_length_is_a_shape_error() {
    for len in [0, 39, 41] {
        let err = small()
            .fit(&TrainingSet::new(noisy_motion(40, 1)).with_missing(vec![false; len]))
            .unwrap_err();
        assert!(matches!(err, Error::Shape { what: "missing-frame mask", .. }), "{len}: {err:?}");
    }
}

#[test]
fn all_or_all_but_one_frame_missing_is_an_invalid_mask() {
    let y = noisy_motion(40, 1);
    let err = small().fit(&TrainingSet::new(y.clone()).with_missing(vec![true; 40])).unwrap_err();
    assert!(matches!(err, Error::InvalidMask(_)), "{err:?}");
    let mut one = vec![true; 40];
    one[10] = false;
    let err = small().fit(&TrainingSet::new(y.clone()).with_missing(one)).unwrap_err();
    assert!(matches!(err, Error::InvalidMask(_)), "{err:?}");
}

#[test]
fn bad_segment_starts_are_invalid_masks() {
    let y = noisy_motion(40, 1);
    let cases: [(&str, Vec<usize>); 8] = [
        ("empty list", vec![]),
        ("not starting at 0", vec![1, 20]),
        ("out of order", vec![0, 20, 10]),
        ("repeated", vec![0, 20, 20]),
        ("out of range", vec![0, 40]),
        ("far out of range", vec![0, 100]),
        ("a middle segment of 1 frame", vec![0, 10, 11]),
        ("a last segment of 1 frame", vec![0, 39]),
    ];
    for (label, starts) in cases {
        let err = small().fit(&TrainingSet::new(y.clone()).with_segments(starts)).unwrap_err();
        assert!(matches!(err, Error::InvalidMask(_)), "{label}: {err:?}");
    }
    // Two-frame segments are fine.
    assert!(TrainingSet::new(y).with_segments(vec![0, 2, 38]).validate(3).is_ok());
}

fn hyper_with(index: usize, value: f64) -> Hyperparameters {
    let mut v = Hyperparameters::default().to_array();
    v[index] = value;
    Hyperparameters::from_array(v)
}

#[test]
fn non_positive_or_non_finite_hyperparameters_are_invalid() {
    let data = TrainingSet::new(noisy_motion(40, 1));
    for index in 0..6 {
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let h = hyper_with(index, bad);
            let err = Gidrm::builder().hyperparameters(h).build().unwrap_err();
            assert!(
                matches!(err, Error::InvalidParameter { .. }),
                "builder {index} = {bad}: {err:?}"
            );
            // The same values given as a start.
            let err = small()
                .fit_with(
                    &data,
                    Start { latent: None, hyper: Some(h), inducing: None },
                    &mut Silent,
                )
                .unwrap_err();
            assert!(
                matches!(err, Error::InvalidParameter { .. }),
                "start {index} = {bad}: {err:?}"
            );
        }
    }
}

#[test]
fn bad_kappa_lambda_iterations_tolerance_memory_are_invalid() {
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let err = Gidrm::builder().kappa(bad).build().unwrap_err();
        assert!(
            matches!(err, Error::InvalidParameter { name: "kappa", .. }),
            "kappa {bad}: {err:?}"
        );
        let err =
            Gidrm::builder().dynamics_weight(DynamicsWeight::Custom(bad)).build().unwrap_err();
        assert!(
            matches!(err, Error::InvalidParameter { name: "dynamics_weight", .. }),
            "lambda {bad}: {err:?}"
        );
    }
    for (outer, inner) in [(0, 10), (10, 0), (0, 0)] {
        let err = Gidrm::builder().iterations(Iterations::new(outer, inner)).build().unwrap_err();
        assert!(
            matches!(err, Error::InvalidParameter { name: "iterations", .. }),
            "{outer} x {inner}: {err:?}"
        );
    }
    for bad in [-1e-3, f64::NAN, f64::INFINITY] {
        let err = Gidrm::builder().tolerance(bad).build().unwrap_err();
        assert!(
            matches!(err, Error::InvalidParameter { name: "tolerance", .. }),
            "tolerance {bad}: {err:?}"
        );
    }
    let err = Gidrm::builder().lbfgs_memory(0).build().unwrap_err();
    assert!(matches!(err, Error::InvalidParameter { name: "lbfgs_memory", .. }), "{err:?}");
}

#[test]
fn initial_latent_of_wrong_shape_or_non_finite_is_rejected() {
    let data = TrainingSet::new(noisy_motion(40, 1));
    for shape in [(40, 2), (40, 4), (39, 3), (41, 3), (0, 3)] {
        let start = Start { latent: Some(Array2::zeros(shape)), hyper: None, inducing: None };
        let err = small().fit_with(&data, start, &mut Silent).unwrap_err();
        assert!(
            matches!(err, Error::Shape { what: "initial latent points", .. }),
            "{shape:?}: {err:?}"
        );
    }
    let mut x = Array2::from_shape_fn((40, 3), |(i, j)| (i as f64 * 0.1 + j as f64).sin());
    x[[5, 1]] = f64::NAN;
    let err = small()
        .fit_with(&data, Start { latent: Some(x), hyper: None, inducing: None }, &mut Silent)
        .unwrap_err();
    assert!(matches!(err, Error::NonFinite { row: 5, col: 1, .. }), "{err:?}");
}

#[test]
fn fixed_rows_mask_of_wrong_length_is_a_shape_error() {
    let data = TrainingSet::new(noisy_motion(40, 1));
    for len in [0, 39, 41] {
        let g = Gidrm::builder()
            .iterations(Iterations::new(2, 2))
            .latent_freedom(LatentFreedom::FixedRows(vec![true; len]))
            .build()
            .unwrap();
        let err = g.fit(&data).unwrap_err();
        assert!(matches!(err, Error::Shape { what: "fixed-rows mask", .. }), "{len}: {err:?}");
    }
}

#[test]
fn bad_prediction_inputs_are_errors() {
    let model = small().fit(&TrainingSet::new(noisy_motion(40, 1))).unwrap();
    let err = model.predict(Array2::zeros((4, 2)).view()).unwrap_err();
    assert!(matches!(err, Error::Shape { .. }), "{err:?}");
    let err = model.predict_mean(Array2::zeros((4, 4)).view()).unwrap_err();
    assert!(matches!(err, Error::Shape { .. }), "{err:?}");
    let err = model.predict_one(Array1::zeros(2).view()).unwrap_err();
    assert!(matches!(err, Error::Shape { .. }), "{err:?}");
    let err = model.dynamics_mean(Array1::zeros(5).view()).unwrap_err();
    assert!(matches!(err, Error::Shape { .. }), "{err:?}");
    let err = model.rollout(Array1::zeros(1).view(), 3).unwrap_err();
    assert!(matches!(err, Error::Shape { .. }), "{err:?}");
    let mut x = Array2::zeros((2, 3));
    x[[1, 2]] = f64::NAN;
    assert!(matches!(model.predict(x.view()), Err(Error::NonFinite { .. })));
    assert!(matches!(model.dynamics_mean(x.row(1)), Err(Error::NonFinite { .. })));
    // No points at all is a valid (empty) query.
    let empty = model.predict(Array2::zeros((0, 3)).view()).unwrap();
    assert_eq!(empty.mean.dim(), (0, D));
    assert_eq!(model.rollout(model.latent().row(0), 0).unwrap().dim(), (0, 3));
}

// ---------------------------------------------------------------------------------------
// Fits on generated smooth periodic data
// ---------------------------------------------------------------------------------------

#[test]
fn fit_is_monotone_and_reconstructs_the_training_frames() {
    let y = noisy_motion(N, 11);
    let data = TrainingSet::new(y.clone());
    let model = config(3, 40, 10).fit(&data).unwrap();
    assert_monotone(&model);
    assert_eq!(model.latent().dim(), (N, 3));
    assert_eq!(model.n_channels(), D);
    assert_eq!(model.latent_dim(), 3);
    assert!(model.w().iter().all(|w| w.is_finite() && *w > 0.0));
    assert!(model.hyperparameters().validate().is_ok());
    assert_eq!(model.lambda(), 1.0);
    assert_eq!(model.kappa(), 1e3);

    let pred = model.predict(model.latent()).unwrap();
    let mean_only = model.predict_mean(model.latent()).unwrap();
    assert!((&pred.mean - &mean_only).iter().all(|v| v.abs() < 1e-10));
    let yc = &y - &y.mean_axis(Axis(0)).unwrap();
    let rel = frob((&pred.mean - &y).view()) / frob(yc.view());
    assert!(rel < 0.02, "relative reconstruction error {rel}");
    let one = model.predict_one(model.latent().row(17)).unwrap();
    assert!((&one - &pred.mean.row(17)).iter().all(|v| v.abs() < 1e-10));

    // Variance: non-negative, at most the prior variance, smaller at training points.
    let prior = 1.0 + 1.0 / model.hyperparameters().observation.precision;
    assert!(pred.variance.iter().all(|v| v.is_finite() && *v >= 0.0 && *v <= prior + 1e-12));
    let spread = model.latent().iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let far = Array2::from_elem((3, 3), 10.0 * spread + 10.0);
    let far_pred = model.predict(far.view()).unwrap();
    assert!(far_pred.variance.iter().all(|v| *v >= 0.0 && *v <= prior + 1e-12));
    let max_train = pred.variance.iter().fold(0.0f64, |m, v| m.max(*v));
    let min_far = far_pred.variance.iter().fold(f64::INFINITY, |m, v| m.min(*v));
    assert!(max_train < 0.5 * min_far, "training variance {max_train} vs far {min_far}");
    // Far from the data the mean falls back to the data mean.
    for (a, b) in far_pred.mean.row(0).iter().zip(model.mean().iter()) {
        assert!((a - b).abs() < 1e-6, "far mean {a} vs data mean {b}");
    }
}

#[test]
fn argmin_optimizer_is_monotone_too() {
    let data = TrainingSet::new(noisy_motion(N, 12));
    let g = Gidrm::builder()
        .iterations(Iterations::new(10, 10))
        .optimizer(idrppo::gidrm::Optimizer::ArgminLbfgs)
        .build()
        .unwrap();
    let model = g.fit(&data).unwrap();
    assert_monotone(&model);
}

/// Fit with a gap of 8 frames in the middle (NaN rows) and return the RMS error of the
/// gap's predicted poses against the clean truth, relative to the signal's RMS.
fn gap_fill_relative_error(q: usize) -> f64 {
    let clean = clean_motion(N);
    let mut y = noisy_motion(N, 13);
    let gap = 41..49; // 8 frames in the middle of the second cycle
    let mut missing = vec![false; N];
    for t in gap.clone() {
        missing[t] = true;
        y.row_mut(t).fill(f64::NAN);
    }
    let data = TrainingSet::new(y).with_missing(missing);
    let model = config(q, 40, 10).fit(&data).unwrap();
    assert_monotone(&model);
    assert_eq!(model.latent().nrows(), N);
    assert_eq!(model.layout().observed.len(), N - 8);
    // The dynamics cover every frame, missing ones included.
    assert_eq!(model.layout().pairs_in.len(), N - 1);

    let x_gap = model.latent().slice(s![gap.clone(), ..]).to_owned();
    assert!(x_gap.iter().all(|v| v.is_finite()));
    // Not collapsed: consecutive gap points are distinct.
    for t in 1..x_gap.nrows() {
        let step = frob((&x_gap.row(t) - &x_gap.row(t - 1)).insert_axis(Axis(0)).view());
        assert!(step > 1e-6, "gap points {t} and {} coincide", t - 1);
    }
    let pred = model.predict(x_gap.view()).unwrap();
    assert!(pred.mean.iter().all(|v| v.is_finite()));
    assert!(pred.variance.iter().all(|v| v.is_finite() && *v >= 0.0));
    let truth = clean.slice(s![gap.clone(), ..]);
    let cc = &clean - &clean.mean_axis(Axis(0)).unwrap();
    let rms_signal = frob(cc.view()) / ((N * D) as f64).sqrt();
    let rms_err = frob((&pred.mean - &truth).view()) / ((8 * D) as f64).sqrt();
    rms_err / rms_signal
}

#[test]
fn missing_gap_is_filled_accurately_with_a_two_dimensional_latent_loop() {
    // The data is one closed loop: q = 2 is its natural latent dimension.
    let rel = gap_fill_relative_error(2);
    assert!(rel < 0.05, "gap RMS error {rel} of the signal RMS");
}

#[test]
fn missing_gap_gets_latent_points_and_bounded_predictions_with_q3() {
    // With q = 3 the third latent direction is unconstrained by the data and the gap
    // is filled less well (measured: 0.25 of the signal RMS at 40 x 10); keep it bounded.
    let rel = gap_fill_relative_error(3);
    assert!(rel < 0.5, "gap RMS error {rel} of the signal RMS");
}

#[test]
fn fixed_latent_keeps_x_exactly() {
    let y = noisy_motion(N, 14);
    let data = TrainingSet::new(y.clone());
    let x0 = Array2::from_shape_fn((N, 2), |(t, j)| {
        let p = 2.0 * std::f64::consts::PI * t as f64 / PERIOD as f64;
        if j == 0 {
            p.cos()
        } else {
            p.sin()
        }
    });
    let g = Gidrm::builder()
        .latent_dim(2)
        .iterations(Iterations::new(10, 5))
        .latent_freedom(LatentFreedom::Fixed)
        .build()
        .unwrap();
    let model = g
        .fit_with(
            &data,
            Start { latent: Some(x0.clone()), hyper: None, inducing: None },
            &mut Silent,
        )
        .unwrap();
    assert_eq!(model.latent(), x0.view());
    assert_monotone(&model);
    // The hyperparameters did move.
    assert_ne!(*model.hyperparameters(), Hyperparameters::default());

    // From the default start, X is the whitened PCA of the centred data.
    let g3 = Gidrm::builder()
        .iterations(Iterations::new(3, 3))
        .latent_freedom(LatentFreedom::Fixed)
        .build()
        .unwrap();
    let model = g3.fit(&data).unwrap();
    let yc = &y - &y.mean_axis(Axis(0)).unwrap();
    let pca = whitened_pca(yc.view(), 3).unwrap();
    assert_eq!(model.latent(), pca.view());
}

#[test]
fn fixed_rows_keep_exactly_those_rows() {
    let data = TrainingSet::new(noisy_motion(N, 15));
    let fixed: Vec<bool> = (0..N).map(|t| t % 3 == 0 || t < 5).collect();
    let x0 = {
        let y = data.y().to_owned();
        let yc = &y - &y.mean_axis(Axis(0)).unwrap();
        whitened_pca(yc.view(), 3).unwrap()
    };
    let g = Gidrm::builder()
        .iterations(Iterations::new(10, 10))
        .latent_freedom(LatentFreedom::FixedRows(fixed.clone()))
        .build()
        .unwrap();
    let model = g
        .fit_with(
            &data,
            Start { latent: Some(x0.clone()), hyper: None, inducing: None },
            &mut Silent,
        )
        .unwrap();
    assert_monotone(&model);
    let mut moved = 0;
    for (t, &is_fixed) in fixed.iter().enumerate() {
        if is_fixed {
            assert_eq!(model.latent().row(t), x0.row(t), "fixed row {t} moved");
        } else if model.latent().row(t) != x0.row(t) {
            moved += 1;
        }
    }
    let free = fixed.iter().filter(|f| !**f).count();
    assert!(moved > free / 2, "only {moved} of {free} free rows moved");
}

#[test]
fn warm_start_from_a_converged_model_does_not_increase_the_objective() {
    let data = TrainingSet::new(noisy_motion(N, 16));
    let model = config(3, 60, 10).fit(&data).unwrap();
    assert_monotone(&model);
    let again = config(3, 5, 10).fit_with(&data, Start::warm(&model), &mut Silent).unwrap();
    let l = model.objective();
    assert!(
        (again.report().initial_objective - l).abs() < 1e-7 * (1.0 + l.abs()),
        "warm start begins at {} instead of {l}",
        again.report().initial_objective
    );
    assert!(
        again.objective() <= l + tiny(l),
        "warm start raised the objective: {l} -> {}",
        again.objective()
    );
    assert_monotone(&again);
}

#[test]
fn observer_sees_each_outer_iteration_once() {
    let data = TrainingSet::new(noisy_motion(N, 17));
    let g = Gidrm::builder().iterations(Iterations::new(8, 5)).tolerance(0.0).build().unwrap();
    let mut seen: Vec<Progress> = Vec::new();
    let model = g.fit_with(&data, Start::default(), &mut |p: &Progress| seen.push(*p)).unwrap();
    let r = model.report();
    assert_eq!(r.outer_iterations, 8, "tolerance 0 must not stop early");
    assert!(!r.converged);
    assert_eq!(seen.len(), r.outer_iterations);
    for (k, p) in seen.iter().enumerate() {
        assert_eq!(p.iteration, k);
        assert_eq!(p.stage, Stage::Gidrm);
        assert_eq!(p.max_iterations, 8);
        assert!(p.objective.is_finite());
        assert_eq!(p.objective, r.objective_history[k]);
    }
    assert!(r.evaluations > 0);
    assert!(r.inner_iterations > 0 && r.inner_iterations <= 8 * 5);
}

#[test]
fn balanced_and_custom_weights_are_reported() {
    let data = TrainingSet::new(noisy_motion(N, 18));
    let g = Gidrm::builder()
        .iterations(Iterations::new(5, 5))
        .dynamics_weight(DynamicsWeight::Balanced)
        .build()
        .unwrap();
    let model = g.fit(&data).unwrap();
    assert_eq!(model.lambda(), D as f64 / 3.0);
    assert_monotone(&model);
    let g = Gidrm::builder()
        .latent_dim(2)
        .iterations(Iterations::new(5, 5))
        .dynamics_weight(DynamicsWeight::Custom(2.5))
        .kappa(50.0)
        .build()
        .unwrap();
    let model = g.fit(&data).unwrap();
    assert_eq!(model.lambda(), 2.5);
    assert_eq!(model.kappa(), 50.0);
    assert_eq!(DynamicsWeight::Balanced.value(50, 3), 50.0 / 3.0);
    assert_eq!(DynamicsWeight::Plain.value(50, 3), 1.0);
}

#[test]
fn several_segments() {
    // Two sequences of different phase and length, stacked.
    let a = noisy_motion(50, 19);
    let b = noisy_motion(PERIOD + 15, 20).slice(s![5.., ..]).to_owned();
    let y = ndarray::concatenate(Axis(0), &[a.view(), b.view()]).unwrap();
    let n = y.nrows();
    let mut missing = vec![false; n];
    for m in missing.iter_mut().skip(60).take(4) {
        *m = true;
    }
    let data = TrainingSet::new(y.clone()).with_segments(vec![0, 50]).with_missing(missing);
    let model = config(3, 20, 10).fit(&data).unwrap();
    assert_monotone(&model);
    let layout = model.layout();
    assert_eq!(layout.firsts, vec![0, 50]);
    assert_eq!(layout.pairs_in.len(), n - 2);
    assert!(!layout.pairs_in.contains(&49), "no dynamics pair across the segment boundary");
    assert!(layout.pairs_in.iter().zip(&layout.pairs_out).all(|(i, o)| o == &(i + 1)));
    assert!(model.latent().iter().all(|v| v.is_finite()));
    let pred = model.predict_mean(model.latent()).unwrap();
    let obs = &layout.observed;
    let err = frob((&pred.select(Axis(0), obs) - &y.select(Axis(0), obs)).view());
    let yo = y.select(Axis(0), obs);
    let scale = frob((&yo - &yo.mean_axis(Axis(0)).unwrap()).view());
    assert!(err / scale < 0.05, "relative error {}", err / scale);
}

#[test]
fn rollout_and_dynamics_mean_follow_the_training_trajectory() {
    let data = TrainingSet::new(noisy_motion(N, 21));
    let model = config(3, 40, 10).fit(&data).unwrap();
    let x = model.latent();

    let steps = 2 * N;
    let roll = model.rollout(x.row(0), steps).unwrap();
    assert_eq!(roll.dim(), (steps, 3));
    assert!(roll.iter().all(|v| v.is_finite()));
    let first = model.dynamics_mean(x.row(0)).unwrap();
    assert!((&roll.row(0) - &first).iter().all(|v| v.abs() < 1e-12));

    // One-step prediction at training points: close to the successor, compared with
    // the typical step length of the trajectory.
    let mut err = 0.0;
    let mut step = 0.0;
    for t in 0..N - 1 {
        let next = model.dynamics_mean(x.row(t)).unwrap();
        err += (&next - &x.row(t + 1)).mapv(|v| v * v).sum().sqrt();
        step += (&x.row(t + 1) - &x.row(t)).mapv(|v| v * v).sum().sqrt();
    }
    assert!(step > 0.0);
    assert!(
        err < 0.3 * step,
        "mean one-step error {} vs mean step {}",
        err / (N - 1) as f64,
        step / (N - 1) as f64
    );

    // The rolled-out trajectory stays within the region of the data.
    let spread = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(roll.iter().all(|v| v.abs() <= 3.0 * spread), "rollout left the data region");
}

// ---------------------------------------------------------------------------------------
// Whitened PCA and the latent interpolation
// ---------------------------------------------------------------------------------------

fn sample_covariance(x: ArrayView2<'_, f64>) -> Array2<f64> {
    let xc = &x - &x.mean_axis(Axis(0)).unwrap();
    xc.t().dot(&xc) / (x.nrows() as f64 - 1.0)
}

#[test]
fn whitened_pca_is_white() {
    let y = noisy_motion(N, 22);
    let yc = &y - &y.mean_axis(Axis(0)).unwrap();
    for q in 1..=4 {
        let x = whitened_pca(yc.view(), q).unwrap();
        assert_eq!(x.dim(), (N, q));
        let c = sample_covariance(x.view());
        for i in 0..q {
            for j in 0..q {
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((c[[i, j]] - want).abs() < 1e-10, "q = {q}: cov[{i},{j}] = {}", c[[i, j]]);
            }
        }
    }
    assert!(matches!(whitened_pca(yc.slice(s![..1, ..]), 2), Err(Error::TooFewFrames { .. })));
}

#[test]
fn whitened_pca_matches_the_reference_up_to_sign() {
    let Some(dir) = common::shared_or_skip("reference/gpdm-07_01") else {
        return;
    };
    let y = read_csv_matrix(&dir.join("Y_centered.csv")).unwrap();
    let x0 = read_csv_matrix(&dir.join("X0_pca.csv")).unwrap();
    let x = whitened_pca(y.view(), 3).unwrap();
    assert_eq!(x.dim(), x0.dim());
    for j in 0..3 {
        let (a, b) = (x.column(j), x0.column(j));
        let sign = if a.dot(&b) < 0.0 { -1.0 } else { 1.0 };
        let worst =
            a.iter().zip(b.iter()).map(|(u, v)| (sign * u - v).abs()).fold(0.0f64, f64::max);
        assert!(worst < 1e-8, "column {j}: max difference {worst:e}");
    }
}

#[test]
fn interpolation_of_missing_latent_points() {
    let xo = ndarray::array![[0.0, 0.0], [4.0, 8.0], [10.0, 10.0]];
    // frames: 0 obs, 1-3 missing, 4 obs | segment 2: 5 missing, 6 obs, 7 missing
    let missing = [false, true, true, true, false, true, false, true];
    let x = interpolate_missing_latent(xo.view(), &missing, &[0, 5]).unwrap();
    assert!(matches!(
        interpolate_missing_latent(xo.slice(ndarray::s![..1, ..]), &missing, &[0, 5]),
        Err(Error::Shape { .. })
    ));
    assert_eq!(x.dim(), (8, 2));
    assert_eq!(x.row(0), xo.row(0));
    assert_eq!(x.row(2), ndarray::array![2.0, 4.0].view());
    assert_eq!(x.row(3), ndarray::array![3.0, 6.0].view());
    assert_eq!(x.row(4), xo.row(1));
    // A gap at the edge of a segment holds the nearest observed point of that segment.
    assert_eq!(x.row(5), xo.row(2));
    assert_eq!(x.row(7), xo.row(2));
}

#[test]
fn custom_start_hyperparameters_are_used() {
    let data = TrainingSet::new(noisy_motion(N, 23));
    let h = Hyperparameters {
        observation: ObservationKernel { inv_width: 0.5, precision: 100.0 },
        dynamics: DynamicsKernel {
            rbf_amplitude: 0.2,
            rbf_inv_width: 0.5,
            linear: 0.5,
            precision: 100.0,
        },
    };
    let g = Gidrm::builder().iterations(Iterations::new(1, 1)).build().unwrap();
    let a = g
        .fit_with(&data, Start { latent: None, hyper: Some(h), inducing: None }, &mut Silent)
        .unwrap();
    let b = g.fit(&data).unwrap();
    assert_ne!(a.report().initial_objective, b.report().initial_objective);
    let gh = Gidrm::builder().iterations(Iterations::new(1, 1)).hyperparameters(h).build().unwrap();
    let c = gh.fit(&data).unwrap();
    assert_eq!(a.report().initial_objective, c.report().initial_objective);
}

#[test]
fn degenerate_data_gives_a_model_or_an_error_never_a_panic() {
    let g = config(3, 5, 5);
    // A constant channel (common in motion capture) must fit normally.
    let mut y = noisy_motion(N, 24);
    y.column_mut(2).fill(1.5);
    let model = g.fit(&TrainingSet::new(y)).expect("a constant channel is fine");
    assert!(model.objective().is_finite());
    assert!(model.w().iter().all(|w| w.is_finite() && *w > 0.0));
    // Constant motion, duplicated frames, rank-one motion: each fits to a usable model.
    let constant = Array2::from_elem((20, D), 0.25);
    let repeated =
        ndarray::concatenate(Axis(0), &[clean_motion(10).view(), clean_motion(10).view()]).unwrap();
    let rank_one = Array2::from_shape_fn((30, D), |(t, d)| (t as f64 * 0.3).sin() * (d + 1) as f64);
    for (label, y) in [("constant", constant), ("repeated", repeated), ("rank one", rank_one)] {
        match g.fit(&TrainingSet::new(y)) {
            Ok(m) => {
                assert!(m.objective().is_finite(), "{label}: objective {}", m.objective());
                assert!(m.latent().iter().all(|v| v.is_finite()), "{label}: non-finite latent");
                assert!(
                    m.predict(m.latent()).unwrap().mean.iter().all(|v| v.is_finite()),
                    "{label}"
                );
            }
            Err(e) => panic!("{label}: {e:?}"),
        }
    }
}

#[test]
fn whitened_pca_with_more_components_than_channels_is_an_error() {
    let y = noisy_motion(20, 25);
    let yc = &y - &y.mean_axis(Axis(0)).unwrap();
    assert_eq!(whitened_pca(yc.view(), D).unwrap().dim(), (20, D));
    let err = whitened_pca(yc.view(), D + 1).unwrap_err();
    assert!(matches!(err, Error::InvalidParameter { name: "latent_dim", .. }), "{err:?}");
    let err = whitened_pca(Array2::<f64>::zeros((5, 0)).view(), 1).unwrap_err();
    assert!(matches!(err, Error::InvalidParameter { name: "latent_dim", .. }), "{err:?}");
}
