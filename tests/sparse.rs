//! The sparse GIDRM objective (the variational DTC bound for f and for the dynamics) on
//! random small problems: its analytic gradient (latent points, hyperparameters and
//! inducing points) against central differences; with M = N inducing points at the
//! latent points it equals the dense objective within the jitter's bound; with M < N it
//! is never below the dense objective (it bounds the marginal likelihood from below).

use idrppo::likelihood::sparse::INDUCING_JITTER;
use idrppo::likelihood::{Hyperparameters, Layout, Objective, ObjectiveSettings, SparseObjective};
use ndarray::{Array1, Array2, Axis};
use proptest::prelude::*;

#[derive(Debug, Clone)]
struct Case {
    n: usize,
    d: usize,
    q: usize,
    m: usize,
    y: Vec<f64>,
    x: Vec<f64>,
    z: Vec<f64>,
    log_hyper: [f64; 6],
    w: Vec<f64>,
    missing: Vec<bool>,
    segments: Vec<usize>,
    free: bool,
    lambda: f64,
}

fn case() -> impl Strategy<Value = Case> {
    (6usize..14, 2usize..7, 1usize..4, 1usize..8).prop_flat_map(|(n, d, q, m)| {
        let q = q.min(d - 1).max(1);
        let m = m.min(n);
        (
            proptest::collection::vec(-2.0..2.0f64, n * d),
            proptest::collection::vec(-1.5..1.5f64, n * q),
            proptest::collection::vec(-1.5..1.5f64, m * q),
            proptest::array::uniform6(-1.0..1.0f64),
            proptest::collection::vec(0.3..3.0f64, d),
            proptest::collection::vec(proptest::bool::weighted(0.25), n),
            0usize..3,
            proptest::bool::ANY,
            prop_oneof![Just(1.0), 0.2..5.0f64],
        )
            .prop_map(move |(y, x, z, log_hyper, w, mut missing, nseg, free, lambda)| {
                for m in missing.iter_mut().take(3) {
                    *m = false;
                }
                let segments: Vec<usize> = (0..=nseg).map(|k| k * (n / (nseg + 1))).collect();
                let segments =
                    if segments.windows(2).all(|w| w[1] - w[0] >= 3) { segments } else { vec![0] };
                Case { n, d, q, m, y, x, z, log_hyper, w, missing, segments, free, lambda }
            })
    })
}

struct Built {
    dense: Objective,
    dense_theta: Vec<f64>,
    sparse: SparseObjective,
    sparse_theta: Vec<f64>,
}

/// The dense and the sparse objective of a case, the sparse one with inducing points `z`.
fn build(c: &Case, z: &Array2<f64>) -> Built {
    let y = Array2::from_shape_vec((c.n, c.d), c.y.clone()).unwrap();
    let x = Array2::from_shape_vec((c.n, c.q), c.x.clone()).unwrap();
    let layout = Layout::new(c.n, c.q, &c.missing, &c.segments).unwrap();
    let y_obs = y.select(Axis(0), &layout.observed);
    let free: Vec<usize> = if c.free { (0..c.n).collect() } else { Vec::new() };
    let h = Hyperparameters::from_array(c.log_hyper.map(f64::exp));
    let settings = ObjectiveSettings { lambda: c.lambda, kappa: 2.0 };
    let w = Array1::from(c.w.clone());
    let dense =
        Objective::new(layout.clone(), settings, y_obs.clone(), x.clone(), free.clone(), w.clone())
            .unwrap();
    let sparse =
        SparseObjective::new(layout, settings, y_obs, x.clone(), free, w, z.nrows()).unwrap();
    let dense_theta = dense.pack(x.view(), &h).unwrap();
    let sparse_theta = sparse.pack(x.view(), &h, z.view()).unwrap();
    Built { dense, dense_theta, sparse, sparse_theta }
}

/// Inducing points at least 0.35 apart (spread along the first latent dimension, the
/// others random), as k-means centres are: nearly coincident inducing points make K_mm
/// as ill-conditioned as its jitter allows, and central differences resolve nothing then.
fn random_inducing(c: &Case) -> Array2<f64> {
    let mut z = Array2::from_shape_vec((c.m, c.q), c.z.clone()).unwrap();
    for (j, mut row) in z.rows_mut().into_iter().enumerate() {
        row[0] = -1.5 + 0.45 * j as f64 + 0.05 * row[0];
    }
    z
}

/// The bound on |L_sparse - L_dense| at M = N, Z = X: per GP term with n rows, p
/// outputs Y and noise variance s2, the jitter eps moves every eigenvalue of Q by at most
/// eps, so the log-determinant, the trace term and the quadratic term move by at most
/// p n eps / (2 s2), p n eps / (2 s2) and |Y|^2 eps / (2 s2^2); the dynamics term is
/// weighted by lambda.
fn jitter_tolerance(c: &Case) -> f64 {
    let layout = Layout::new(c.n, c.q, &c.missing, &c.segments).unwrap();
    let y = Array2::from_shape_vec((c.n, c.d), c.y.clone()).unwrap();
    let x = Array2::from_shape_vec((c.n, c.q), c.x.clone()).unwrap();
    let yw = &y.select(Axis(0), &layout.observed) * &Array1::from(c.w.clone());
    let xout = x.select(Axis(0), &layout.pairs_out);
    let h = c.log_hyper.map(f64::exp);
    let term = |n: usize, p: usize, y2: f64, s2: f64| {
        INDUCING_JITTER * ((n * p) as f64 / s2 + y2 / (2.0 * s2 * s2))
    };
    let sq = |a: &Array2<f64>| a.iter().map(|v| v * v).sum::<f64>();
    term(layout.observed.len(), c.d, sq(&yw), 1.0 / h[1])
        + c.lambda * term(layout.pairs_in.len(), c.q, sq(&xout), 1.0 / h[5])
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn sparse_gradient_matches_central_differences(c in case()) {
        let b = build(&c, &random_inducing(&c));
        let (obj, theta) = (&b.sparse, &b.sparse_theta);
        let mut grad = vec![0.0; theta.len()];
        let f0 = obj.evaluate(theta, Some(&mut grad)).unwrap();
        prop_assert!(f0.is_finite());
        prop_assert!(obj.z_index(0, 0).is_some() && obj.z_index(c.m, 0).is_none());
        let scale = grad.iter().fold(1.0f64, |m, g| m.max(g.abs()));
        for i in 0..theta.len() {
            let h = 1e-5 * (1.0 + theta[i].abs());
            let mut tp = theta.clone();
            tp[i] += h;
            let mut tm = theta.clone();
            tm[i] -= h;
            let fd = (obj.evaluate(&tp, None).unwrap() - obj.evaluate(&tm, None).unwrap()) / (2.0 * h);
            prop_assert!(
                (fd - grad[i]).abs() <= 1e-6 * scale + 1e-5 * grad[i].abs(),
                "entry {i} of {}: analytic {} vs central difference {fd} (scale {scale})",
                theta.len(), grad[i]
            );
        }
    }

    #[test]
    fn sparse_two_term_threads_give_bitwise_the_one_thread_result(c in case()) {
        let mut b = build(&c, &random_inducing(&c));
        prop_assert_eq!(two_thread_mismatch(&mut b.sparse, &b.sparse_theta), None);
    }

    #[test]
    fn sparse_equals_dense_with_every_latent_point_inducing(c in case()) {
        let x = Array2::from_shape_vec((c.n, c.q), c.x.clone()).unwrap();
        let b = build(&c, &x);
        let dense = b.dense.evaluate(&b.dense_theta, None).unwrap();
        let sparse = b.sparse.evaluate(&b.sparse_theta, None).unwrap();
        let tol = jitter_tolerance(&c) + 1e-9 * (1.0 + dense.abs());
        prop_assert!(
            sparse >= dense - 1e-9 * (1.0 + dense.abs()) && sparse - dense <= tol,
            "sparse {sparse} vs dense {dense}: difference {} beyond [0, {tol}]", sparse - dense
        );
    }

    #[test]
    fn sparse_bound_never_below_dense(c in case()) {
        let b = build(&c, &random_inducing(&c));
        let dense = b.dense.evaluate(&b.dense_theta, None).unwrap();
        let sparse = b.sparse.evaluate(&b.sparse_theta, None).unwrap();
        prop_assert!(
            sparse >= dense - 1e-9 * (1.0 + dense.abs()),
            "sparse {sparse} below dense {dense}"
        );
    }

    #[test]
    fn sparse_closed_form_w_minimises_in_w(c in case()) {
        let mut b = build(&c, &random_inducing(&c));
        let w = b.sparse.closed_form_w(&b.sparse_theta).unwrap();
        b.sparse.set_w(w.clone());
        let best = b.sparse.evaluate(&b.sparse_theta, None).unwrap();
        for k in 0..w.len() {
            for factor in [0.9, 1.1] {
                let mut w2 = w.clone();
                w2[k] *= factor;
                b.sparse.set_w(w2);
                let v = b.sparse.evaluate(&b.sparse_theta, None).unwrap();
                prop_assert!(v >= best - 1e-9 * best.abs().max(1.0));
            }
        }
    }
}

#[test]
fn inducing_count_outside_one_to_n_is_a_typed_error() {
    let layout = Layout::new(5, 1, &[false; 5], &[0]).unwrap();
    let settings = ObjectiveSettings { lambda: 1.0, kappa: 2.0 };
    for m in [0, 6] {
        let err = SparseObjective::new(
            layout.clone(),
            settings,
            Array2::zeros((5, 2)),
            Array2::zeros((5, 1)),
            (0..5).collect(),
            Array1::ones(2),
            m,
        )
        .unwrap_err();
        assert!(err.to_string().contains("inducing"), "{err}");
    }
}

/// Evaluate `obj` at `theta` (value with gradient, and value only) on one thread and
/// on two: `None` when every result is bitwise equal, else what differs.
fn two_thread_mismatch(obj: &mut SparseObjective, theta: &[f64]) -> Option<String> {
    let mut run = |parallel: bool| {
        obj.set_parallel_terms(parallel);
        assert_eq!(obj.parallel_terms(), parallel);
        let mut grad = vec![0.0; theta.len()];
        let value = obj.evaluate(theta, Some(&mut grad)).unwrap();
        let value_only = obj.evaluate(theta, None).unwrap();
        let bits: Vec<u64> = grad.iter().map(|g| g.to_bits()).collect();
        (value.to_bits(), value_only.to_bits(), bits)
    };
    let (one, two) = (run(false), run(true));
    if one.0 != two.0 || one.1 != two.1 {
        return Some(format!("values {:?} vs {:?}", (one.0, one.1), (two.0, two.1)));
    }
    let differ = one.2.iter().zip(&two.2).position(|(a, b)| a != b);
    differ
        .map(|i| format!("gradient entry {i} of {}: {:x} vs {:x}", one.2.len(), one.2[i], two.2[i]))
}

#[test]
fn two_term_threads_are_bitwise_one_thread_over_several_gradient_blocks() {
    // 700 frames: the chain rule's blocks of 256 rows, three segments, missing frames.
    let (mut c, _) = stiff_case_sized(7, 50.0, 700, 30);
    c.segments = vec![0, 250, 480];
    c.missing = (0..700).map(|t| t % 9 == 4).collect();
    c.lambda = 2.5;
    let z = Array2::from_shape_fn((30, c.q), |(j, k)| -1.4 + 0.1 * j as f64 + 0.2 * k as f64);
    let mut b = build(&c, &z);
    assert_eq!(two_thread_mismatch(&mut b.sparse, &b.sparse_theta), None);
}

#[test]
fn a_sparse_fit_with_two_term_threads_is_the_one_thread_fit() {
    use idrppo::gidrm::{Approximation, Gidrm, TrainingSet};
    use idrppo::Iterations;
    let data = TrainingSet::new(walk(300));
    let fit = |threads: usize| {
        let gidrm = Gidrm::builder()
            .approximation(Approximation::Sparse { inducing: 20 })
            .iterations(Iterations::new(3, 10))
            .term_threads(threads)
            .build()
            .unwrap();
        assert_eq!(gidrm.term_threads(), threads);
        gidrm.fit(&data).unwrap()
    };
    let (one, two) = (fit(1), fit(2));
    assert_eq!(one.report().evaluations, two.report().evaluations);
    assert_eq!(one.report().final_objective.to_bits(), two.report().final_objective.to_bits());
    assert_eq!(one.latent(), two.latent());
    assert_eq!(one.inducing(), two.inducing());
    assert_eq!(Gidrm::default().term_threads(), 1);
    for bad in [0, 3] {
        let err = Gidrm::builder().term_threads(bad).build().unwrap_err().to_string();
        assert!(err.contains("term_threads"), "{err}");
    }
}

/// A smooth two-harmonic motion of `n` frames and 6 channels.
fn walk(n: usize) -> Array2<f64> {
    Array2::from_shape_fn((n, 6), |(t, c)| {
        let ph = 2.0 * std::f64::consts::PI * t as f64 / 20.0;
        (1.0 + c as f64 * 0.3) * (ph + 0.5 * c as f64).sin() + 0.2 * (2.0 * ph).cos()
    })
}

#[test]
fn sparse_fit_lowers_its_objective_and_reconstructs_the_frames() {
    use idrppo::gidrm::{Approximation, Gidrm, Start, TrainingSet};
    use idrppo::Iterations;
    let y = walk(60);
    let gidrm = Gidrm::builder()
        .approximation(Approximation::Sparse { inducing: 12 })
        .iterations(Iterations::new(10, 10))
        .build()
        .unwrap();
    let data = TrainingSet::new(y.clone());
    let model = gidrm.fit_with(&data, Start::default(), &mut idrppo::observer::Silent).unwrap();
    assert_eq!(model.approximation(), Approximation::Sparse { inducing: 12 });
    let report = model.report();
    assert!(report.final_objective < report.initial_objective, "{report:?}");
    assert_eq!(model.inducing().unwrap().dim(), (12, 3));
    let pred = model.predict(model.latent()).unwrap();
    let err = (&pred.mean - &y).mapv(|v| v * v).mean().unwrap();
    let var = (&y - &y.mean_axis(Axis(0)).unwrap()).mapv(|v| v * v).mean().unwrap();
    assert!(err < 0.05 * var, "mean squared error {err} against the data's variance {var}");
    assert!(pred.variance.iter().all(|v| v.is_finite() && *v > 0.0));
    let next = model.dynamics_mean(model.latent().row(10)).unwrap();
    let step = (&next - &model.latent().row(11)).mapv(|v| v * v).sum().sqrt();
    let spread = model.latent().row(10).mapv(|v| v * v).sum().sqrt();
    assert!(step < spread, "dynamics step error {step} against the point's norm {spread}");
}

#[test]
fn sparse_choice_is_checked_and_the_default_stays_dense() {
    use idrppo::gidrm::{Approximation, Gidrm, Start, TrainingSet};
    assert_eq!(Gidrm::default().approximation(), Approximation::Dense);
    assert_eq!(Gidrm::builder().build().unwrap().approximation(), Approximation::Dense);
    let err = Gidrm::builder().approximation(Approximation::Sparse { inducing: 0 }).build();
    assert!(err.unwrap_err().to_string().contains("inducing"));
    let data = TrainingSet::new(walk(20));
    let silent = &mut idrppo::observer::Silent;
    let too_many =
        Gidrm::builder().approximation(Approximation::Sparse { inducing: 21 }).build().unwrap();
    let err = too_many.fit_with(&data, Start::default(), silent).unwrap_err();
    assert!(err.to_string().contains("inducing"), "{err}");
    let err = too_many.fit(&data).unwrap_err();
    assert!(err.to_string().contains("inducing"), "{err}");
    let model = Gidrm::default().fit(&data).unwrap();
    assert_eq!(model.approximation(), Approximation::Dense);
    assert!(model.inducing().is_none());
}

/// A deterministic case with noise precisions beta2 = alpha4 = `precision` and M = 12
/// inducing points in four tight clusters of three (0.02 apart), as k-means gives on a
/// slow take: K_mm is then as ill-conditioned as its jitter allows.
fn stiff_case(seed: u64, precision: f64) -> (Case, Array2<f64>) {
    stiff_case_sized(seed, precision, 24, 12)
}

/// [`stiff_case`] with `n` frames and `m` inducing points (m a multiple of 3).
fn stiff_case_sized(seed: u64, precision: f64, n: usize, m: usize) -> (Case, Array2<f64>) {
    let mut state = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    let mut uniform = move || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let (d, q) = (4, 2);
    let x: Vec<f64> = (0..n * q).map(|_| 3.0 * uniform() - 1.5).collect();
    let y: Vec<f64> = (0..n * d).map(|_| 4.0 * uniform() - 2.0).collect();
    let z = Array2::from_shape_fn((m, q), |(j, k)| {
        let centre = -1.2 + 2.4 * (j / 3) as f64 / (m / 3) as f64 + 0.3 * k as f64;
        centre + 0.02 * (j % 3) as f64
    });
    let ln_p = precision.ln();
    let c = Case {
        n,
        d,
        q,
        m,
        y,
        x,
        z: z.iter().copied().collect(),
        log_hyper: [0.0, ln_p, 0.0, 0.0, -1.0, ln_p],
        w: vec![1.0; d],
        missing: vec![false; n],
        segments: vec![0],
        free: true,
        lambda: 1.0,
    };
    (c, z)
}

#[test]
fn stiff_bound_stays_above_dense_without_extra_jitter() {
    for (seed, precision, n, m) in [
        (1, 1e3, 24, 12),
        (2, 1e4, 24, 12),
        (3, 1e5, 24, 12),
        (8, 1e4, 150, 120),
        (9, 1e5, 150, 120),
    ] {
        let (c, z) = stiff_case_sized(seed, precision, n, m);
        let b = build(&c, &z);
        let dense = b.dense.evaluate(&b.dense_theta, None).unwrap();
        let sparse = b.sparse.evaluate(&b.sparse_theta, None).unwrap();
        assert!(
            sparse >= dense - 1e-9 * (1.0 + dense.abs()),
            "precision {precision}: sparse {sparse} below dense {dense}"
        );
        assert_eq!(b.sparse.max_jitter(), 0.0, "precision {precision}");
    }
}

#[test]
fn stiff_gradient_matches_central_differences() {
    for (seed, precision) in [(4, 1e3), (5, 1e4), (6, 1e5)] {
        let (c, z) = stiff_case(seed, precision);
        let b = build(&c, &z);
        let (obj, theta) = (&b.sparse, &b.sparse_theta);
        let mut grad = vec![0.0; theta.len()];
        obj.evaluate(theta, Some(&mut grad)).unwrap();
        let scale = grad.iter().fold(1.0f64, |m, g| m.max(g.abs()));
        for i in 0..theta.len() {
            // Clustered inducing points and a high precision make the objective stiff in
            // Z (its gradient reaches 1e7): a step small enough for the central
            // difference's truncation error, which rounding does not yet swamp.
            let h = 3e-6 / precision.sqrt() * (1.0 + theta[i].abs());
            let mut tp = theta.clone();
            tp[i] += h;
            let mut tm = theta.clone();
            tm[i] -= h;
            let fd =
                (obj.evaluate(&tp, None).unwrap() - obj.evaluate(&tm, None).unwrap()) / (2.0 * h);
            assert!(
                (fd - grad[i]).abs() <= 1e-5 * scale + 1e-4 * grad[i].abs(),
                "precision {precision}, entry {i} of {}: analytic {} vs central difference {fd} \
                 (scale {scale})",
                theta.len(),
                grad[i]
            );
        }
        assert_eq!(obj.max_jitter(), 0.0, "precision {precision}");
    }
}

#[test]
fn duplicated_inducing_points_give_a_finite_value_and_gradient() {
    let (mut c, _) = stiff_case(7, 10.0);
    c.m = 6;
    let mut z = Array2::from_shape_fn((6, 2), |(j, k)| -1.0 + 0.4 * j as f64 + 0.1 * k as f64);
    let first = z.row(1).to_owned();
    z.row_mut(2).assign(&first);
    z.row_mut(4).assign(&first);
    let b = build(&c, &z);
    let mut grad = vec![0.0; b.sparse_theta.len()];
    let value = b.sparse.evaluate(&b.sparse_theta, Some(&mut grad)).unwrap();
    assert!(value.is_finite() && grad.iter().all(|g| g.is_finite()), "{value} {grad:?}");
    let dense = b.dense.evaluate(&b.dense_theta, None).unwrap();
    assert!(value >= dense - 1e-9 * (1.0 + dense.abs()), "sparse {value} below dense {dense}");
}

#[test]
fn sparse_fit_refuses_the_argmin_optimiser_up_front() {
    use idrppo::gidrm::{Approximation, Gidrm, Optimizer, Start, TrainingSet};
    let gidrm = Gidrm::builder()
        .approximation(Approximation::Sparse { inducing: 5 })
        .optimizer(Optimizer::ArgminLbfgs)
        .build()
        .unwrap();
    let data = TrainingSet::new(walk(20));
    let err = gidrm.fit_with(&data, Start::default(), &mut idrppo::observer::Silent).unwrap_err();
    assert!(err.to_string().contains("Optimizer::Lbfgs"), "{err}");
}

/// The bound depends on Z as a set: reversing the inducing points' order changes only
/// rounding. Forming Phi by whitening K_mn K_nm on both sides moved the value by 0.02-7
/// here (relative 2e-8 to 1e-7); forming it from A = L^-1 K_mn, by under 1e-12 relative.
#[test]
fn stiff_bound_is_invariant_to_the_order_of_inducing_points() {
    for (seed, precision, n, m) in [(2, 1e4, 24, 12), (8, 1e4, 150, 120), (9, 1e5, 150, 120)] {
        let (c, z) = stiff_case_sized(seed, precision, n, m);
        let b = build(&c, &z);
        let value = b.sparse.evaluate(&b.sparse_theta, None).unwrap();
        let reversed: Vec<usize> = (0..m).rev().collect();
        let b2 = build(&c, &z.select(Axis(0), &reversed));
        let value2 = b2.sparse.evaluate(&b2.sparse_theta, None).unwrap();
        assert!(
            (value - value2).abs() <= 1e-11 * value.abs(),
            "precision {precision}, M = {m}: {value} against {value2} with Z reversed"
        );
        assert_eq!(b.sparse.max_jitter().max(b2.sparse.max_jitter()), 0.0);
    }
}

/// A sparse model fitted on [`walk`] frames (M = 12, 10 x 10 iterations).
fn fitted_sparse(n: usize) -> idrppo::GidrmModel {
    use idrppo::gidrm::{Approximation, Gidrm, TrainingSet};
    Gidrm::builder()
        .approximation(Approximation::Sparse { inducing: 12 })
        .iterations(idrppo::Iterations::new(10, 10))
        .build()
        .unwrap()
        .fit(&TrainingSet::new(walk(n)))
        .unwrap()
}

#[test]
fn a_warm_start_keeps_the_inducing_points_and_their_count() {
    use idrppo::gidrm::{Approximation, Gidrm, LatentFreedom, Start, TrainingSet};
    let model = fitted_sparse(40);
    let start = Start::warm(&model);
    assert_eq!(start.inducing.as_ref().map(|z| z.view()), model.inducing());
    // A warm Z replaces the configured count (5 here) and the k-means start.
    let again = Gidrm::builder()
        .approximation(Approximation::Sparse { inducing: 5 })
        .iterations(idrppo::Iterations::new(1, 1))
        .latent_freedom(LatentFreedom::Fixed)
        .build()
        .unwrap()
        .fit_with(&TrainingSet::new(walk(40)), start, &mut idrppo::observer::Silent)
        .unwrap();
    assert_eq!(again.approximation(), Approximation::Sparse { inducing: 12 });
    // A dense model's warm start has none; a wrong-width Z is a shape error.
    let bad = Start { inducing: Some(Array2::zeros((4, 2))), ..Start::warm(&model) };
    let err = Gidrm::builder()
        .approximation(Approximation::Sparse { inducing: 4 })
        .build()
        .unwrap()
        .fit_with(&TrainingSet::new(walk(40)), bad, &mut idrppo::observer::Silent)
        .unwrap_err();
    assert!(err.to_string().contains("inducing"), "{err}");
}

/// Every public model method on a sparse model: the latent search's cost gradient
/// against central differences (all three costs), the search lowering its cost, the
/// dynamics Jacobian against central differences, rollouts and predictions finite. The
/// leave-one-out and `without_frames` are crate-private: `gidrm::sparse`'s unit tests
/// check the sparse leave-one-out against the Nystrom form.
#[test]
fn every_model_method_works_on_a_sparse_model() {
    use idrppo::gidrm::LatentSearchCost;
    let model = fitted_sparse(50);
    let y = walk(50);
    let x = model.latent().row(7).to_owned() + 0.05;
    let pose = y.row(9);
    for cost in
        [LatentSearchCost::Weighted, LatentSearchCost::Likelihood, LatentSearchCost::Unweighted]
    {
        let (v, g) = model.latent_search_cost(x.view(), pose, cost).unwrap();
        for j in 0..x.len() {
            let h = 1e-6 * (1.0 + x[j].abs());
            let (mut xp, mut xm) = (x.clone(), x.clone());
            xp[j] += h;
            xm[j] -= h;
            let fd = (model.latent_search_cost(xp.view(), pose, cost).unwrap().0
                - model.latent_search_cost(xm.view(), pose, cost).unwrap().0)
                / (2.0 * h);
            assert!(
                (fd - g[j]).abs() <= 1e-5 * (1.0 + g[j].abs()),
                "{cost:?} {j}: {fd} vs {}",
                g[j]
            );
        }
        let poses = y.slice(ndarray::s![9..12, ..]);
        let start = model.nearest_training_latent(poses, cost).unwrap();
        let found = model.latent_search(poses, start.view(), 30, cost).unwrap();
        for k in 0..3 {
            let c0 = model.latent_search_cost(start.row(k), poses.row(k), cost).unwrap().0;
            let c1 = model.latent_search_cost(found.row(k), poses.row(k), cost).unwrap().0;
            assert!(c1 <= c0 && v.is_finite(), "{cost:?}: search raised the cost {c0} -> {c1}");
        }
    }
    let (mean, jac) = model.dynamics_mean_jacobian(x.view()).unwrap();
    assert_eq!(mean, model.dynamics_mean(x.view()).unwrap());
    for b in 0..x.len() {
        let h = 1e-6;
        let (mut xp, mut xm) = (x.clone(), x.clone());
        xp[b] += h;
        xm[b] -= h;
        let d = (model.dynamics_mean(xp.view()).unwrap() - model.dynamics_mean(xm.view()).unwrap())
            / (2.0 * h);
        for a in 0..x.len() {
            assert!((d[a] - jac[[a, b]]).abs() < 1e-5 * (1.0 + d[a].abs()), "J[{a}][{b}]");
        }
    }
    let path = model.rollout(x.view(), 20).unwrap();
    assert!(path.iter().all(|v| v.is_finite()) && path.dim() == (20, 3));
    assert!(model.predict_one(x.view()).unwrap().iter().all(|v| v.is_finite()));
}

/// The IDRPPO pipeline with a sparse choice: every GIDRM sparse, a window no longer than
/// M fitted dense, and zero inducing points is refused naming them.
#[test]
fn the_pipeline_fits_sparse_and_a_window_within_m_dense() {
    use idrppo::gidrm::{Approximation, TrainingSet};
    use idrppo::{Idrppo, Iterations};
    let config = Idrppo::builder()
        .latent_learning(Iterations::new(5, 10))
        .refit(Iterations::new(3, 10))
        .type2_mapping(Iterations::new(3, 10))
        .build()
        .unwrap();
    let n = 60;
    let missing: Vec<bool> = (0..n).map(|t| (25..33).contains(&t)).collect();
    let data = TrainingSet::new(walk(n)).with_missing(missing);
    let y2 = walk(n).mapv(|v| 2.0 * v + 0.1 * v * v);
    let sparse = config.with_approximation(Approximation::Sparse { inducing: 15 }).unwrap();
    let model = sparse.fit(&data, Some(y2.view())).unwrap();
    assert_eq!(model.f1().approximation(), Approximation::Sparse { inducing: 15 });
    assert_eq!(model.f2().unwrap().approximation(), Approximation::Sparse { inducing: 15 });
    assert!(model.predict().iter().all(|v| v.is_finite()));
    assert!(model.transfer(walk(n).view()).unwrap().iter().all(|v| v.is_finite()));
    let many = config.with_approximation(Approximation::Sparse { inducing: 500 }).unwrap();
    let model = many.fit(&data, None).unwrap();
    assert_eq!(model.f1().approximation(), Approximation::Dense);
    let exact = config.with_approximation(Approximation::Sparse { inducing: n }).unwrap();
    assert_eq!(exact.fit(&data, None).unwrap().f1().approximation(), Approximation::Dense);
    assert_eq!(many.gidrm().approximation(), Approximation::Sparse { inducing: 500 });
    let err = config.with_approximation(Approximation::Sparse { inducing: 0 }).unwrap_err();
    assert!(err.to_string().contains("inducing"), "{err}");
    assert_eq!(Idrppo::builder().build().unwrap().gidrm().approximation(), Approximation::Dense);
}

/// The Motion-level fill with a sparse model (M = 40) on a generated walk: observed frames
/// bit-identical, filled frames finite, the gap's error within 1.5 times the dense fit's
/// (plus 2 mm); a channel gap (partly observed frames, fitted dense) still gets its sd.
#[test]
fn the_motion_fill_works_sparse_near_the_dense_fit() {
    use idrppo::fill::{FillMethod, Filler, Gaps};
    use idrppo::gidrm::Approximation;
    use idrppo::motion::generate::{walk as gait, GaitParams};
    use idrppo::{Idrppo, Iterations};
    let mut p = GaitParams::walk();
    p.n_cycles = 4;
    p.noise_deg = 0.2;
    let m = gait(&p).unwrap();
    let n = m.n_frames();
    let dense = Idrppo::improved()
        .latent_learning(Iterations::new(10, 10))
        .refit(Iterations::new(5, 10))
        .build()
        .unwrap();
    let sparse = dense.with_approximation(Approximation::Sparse { inducing: 40 }).unwrap();
    let gaps = Gaps::single(n, 50..72).unwrap();
    let fill = |c: &Idrppo, g: &Gaps| {
        Filler::builder().method(FillMethod::Model(c.clone())).build().unwrap().fill(&m, g).unwrap()
    };
    let (d, s) = (fill(&dense, &gaps), fill(&sparse, &gaps));
    let mask = gaps.mask();
    for (t, &missing) in mask.iter().enumerate() {
        if missing {
            assert!(s.motion.data().row(t).iter().all(|v| v.is_finite()), "frame {t}");
        } else {
            assert!(s.motion.data().row(t) == m.data().row(t), "observed frame {t} changed");
        }
    }
    let err = |f: &idrppo::fill::Filled| {
        let (a, b) = (
            idrppo::motion::fk::joint_positions_mm(&f.motion).unwrap(),
            idrppo::motion::fk::joint_positions_mm(&m).unwrap(),
        );
        idrppo::eval::metrics::mean_joint_error(a.view(), b.view(), Some(&mask)).unwrap()
    };
    // the sparse whole-frame fill carries an sd too: finite, positive in the gap, 0 outside
    let sd = s.sd.as_ref().expect("a sparse model fill carries an sd");
    for (t, &missing) in mask.iter().enumerate() {
        assert!(sd.row(t).iter().all(|v| v.is_finite() && *v >= 0.0), "frame {t}");
        assert_eq!(sd.row(t).iter().any(|v| *v > 0.0), missing, "sd on frame {t}");
    }
    let (ed, es) = (err(&d), err(&s));
    eprintln!("gap error: dense {ed:.2} mm, sparse (M = 40) {es:.2} mm");
    assert!(es <= 1.5 * ed + 2.0, "sparse {es:.2} mm against dense {ed:.2} mm");
    let arm = ["lhumerus", "lradius", "lwrist", "lhand"];
    let channel = Gaps::single(n, 60..64).unwrap().with_joints(50..80, &arm, &m).unwrap();
    let sd = fill(&sparse, &channel).sd.expect("a channel gap's sd");
    assert!(sd.iter().all(|v| v.is_finite() && *v >= 0.0) && sd.iter().any(|v| *v > 0.0));
}
