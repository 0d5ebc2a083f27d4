//! Criterion benches of the hot path: GIDRM objective + gradient at N = 130, 500, 1000
//! frames (D = 50, q = 3), objective only and with every latent row fixed (IDRPPO step 4)
//! at N = 130, and the whole 100 x 10 reference fit (on the shared reference
//! data when present, else on a generated motion of the same size).
//!
//! The sparse objective (variational DTC bound, inducing points started by k-means) +
//! gradient at N = 1000 with M = 100 and at N = 10,000 with M = 50, 100 and 200, and at
//! N = 10,000, M = 100 with its two terms on two threads (`M100_two_threads`):
//! `cargo bench --bench objective -- sparse`.
//!
//! `cargo bench --bench objective`

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use idrppo::gidrm::{kmeans_inducing, whitened_pca, Gidrm, Start, TrainingSet};
use idrppo::likelihood::{Hyperparameters, Layout, Objective, ObjectiveSettings, SparseObjective};
use idrppo::Iterations;
use ndarray::{Array1, Array2, Axis};

/// A smooth periodic motion: D channels of phase-shifted harmonics (about 33 frames a cycle).
fn synthetic(n: usize, d: usize) -> Array2<f64> {
    Array2::from_shape_fn((n, d), |(t, c)| {
        let ph = 2.0 * std::f64::consts::PI * t as f64 / 33.0;
        let a = 1.0 + (c % 7) as f64;
        a * (ph + 0.3 * c as f64).sin()
            + 0.3 * a * (2.0 * ph + 0.7 * c as f64).cos()
            + 0.01 * ((t * 31 + c * 17) % 13) as f64
    })
}

fn objective(y: &Array2<f64>, q: usize) -> (Objective, Vec<f64>) {
    let n = y.nrows();
    let mean = y.mean_axis(Axis(0)).unwrap();
    let yc = y - &mean;
    let x = whitened_pca(yc.view(), q).unwrap();
    let obj = Objective::new(
        Layout::new(n, q, &vec![false; n], &[0]).unwrap(),
        ObjectiveSettings { lambda: 1.0, kappa: 1e3 },
        yc,
        x.clone(),
        (0..n).collect(),
        Array1::ones(y.ncols()),
    )
    .unwrap();
    let theta = obj.pack(x.view(), &Hyperparameters::default()).unwrap();
    (obj, theta)
}

/// The objective of `y` with every latent row fixed at its PCA start.
fn fixed_objective(y: &Array2<f64>, q: usize) -> Objective {
    let n = y.nrows();
    let yc = y - &y.mean_axis(Axis(0)).unwrap();
    let x = whitened_pca(yc.view(), q).unwrap();
    let settings = ObjectiveSettings { lambda: 1.0, kappa: 1e3 };
    let layout = Layout::new(n, q, &vec![false; n], &[0]).unwrap();
    Objective::new(layout, settings, yc, x, Vec::new(), Array1::ones(y.ncols())).unwrap()
}

fn bench_objective(c: &mut Criterion) {
    let mut group = c.benchmark_group("objective_and_gradient");
    for n in [130usize, 500, 1000] {
        let y = synthetic(n, 50);
        let (obj, theta) = objective(&y, 3);
        let mut grad = vec![0.0; theta.len()];
        group.bench_with_input(BenchmarkId::new("N", n), &n, |b, _| {
            b.iter(|| black_box(obj.evaluate(black_box(&theta), Some(&mut grad)).unwrap()))
        });
    }
    let y = synthetic(130, 50);
    let (obj, theta) = objective(&y, 3);
    group.bench_function("objective_only/N/130", |b| {
        b.iter(|| black_box(obj.evaluate(black_box(&theta), None).unwrap()))
    });
    // IDRPPO step 4: every latent row fixed, only the hyperparameters move.
    let fixed = fixed_objective(&y, 3);
    let theta_fixed = fixed.pack(obj.unpack(&theta).unwrap().0.view(), &Hyperparameters::default());
    let theta_fixed = theta_fixed.unwrap();
    let mut grad_fixed = vec![0.0; theta_fixed.len()];
    group.bench_function("latent_fixed/N/130", |b| {
        b.iter(|| {
            black_box(fixed.evaluate(black_box(&theta_fixed), Some(&mut grad_fixed)).unwrap())
        })
    });
    group.finish();
}

/// The sparse objective of `y` with `m` inducing points by k-means on the PCA start.
fn sparse_objective(y: &Array2<f64>, q: usize, m: usize) -> (SparseObjective, Vec<f64>) {
    let n = y.nrows();
    let yc = y - &y.mean_axis(Axis(0)).unwrap();
    let x = whitened_pca(yc.view(), q).unwrap();
    let z = kmeans_inducing(x.view(), m).unwrap();
    let obj = SparseObjective::new(
        Layout::new(n, q, &vec![false; n], &[0]).unwrap(),
        ObjectiveSettings { lambda: 1.0, kappa: 1e3 },
        yc,
        x.clone(),
        (0..n).collect(),
        Array1::ones(y.ncols()),
        m,
    )
    .unwrap();
    let theta = obj.pack(x.view(), &Hyperparameters::default(), z.view()).unwrap();
    (obj, theta)
}

fn bench_sparse(c: &mut Criterion) {
    let mut group = c.benchmark_group("sparse_objective_and_gradient");
    group.sample_size(10);
    for (n, m) in [(1000usize, 100usize), (10_000, 100), (10_000, 50), (10_000, 200)] {
        let y = synthetic(n, 50);
        let (obj, theta) = sparse_objective(&y, 3, m);
        let mut grad = vec![0.0; theta.len()];
        group.bench_function(BenchmarkId::new(format!("M{m}/N"), n), |b| {
            b.iter(|| black_box(obj.evaluate(black_box(&theta), Some(&mut grad)).unwrap()))
        });
    }
    // The same evaluation with its two terms on two threads (`set_parallel_terms`).
    let y = synthetic(10_000, 50);
    let (mut obj, theta) = sparse_objective(&y, 3, 100);
    obj.set_parallel_terms(true);
    let mut grad = vec![0.0; theta.len()];
    group.bench_function(BenchmarkId::new("M100_two_threads/N", 10_000), |b| {
        b.iter(|| black_box(obj.evaluate(black_box(&theta), Some(&mut grad)).unwrap()))
    });
    group.finish();
}

fn reference_data() -> (Array2<f64>, Option<Array2<f64>>) {
    if let Some(dir) = idrppo::shared::shared_path("reference/gpdm-07_01") {
        let y = idrppo::shared::read_csv_matrix(&dir.join("Y_centered.csv")).unwrap();
        let x0 = idrppo::shared::read_csv_matrix(&dir.join("X0_pca.csv")).unwrap();
        (y, Some(x0))
    } else {
        eprintln!(
            "reference data not found: benching the fit on generated motion of the same size"
        );
        (synthetic(130, 50), None)
    }
}

fn bench_fit(c: &mut Criterion) {
    let (y, x0) = reference_data();
    let data = TrainingSet::new(y);
    let gidrm =
        Gidrm::builder().iterations(Iterations::new(100, 10)).tolerance(0.0).build().unwrap();
    let mut group = c.benchmark_group("reference_fit");
    group.sample_size(10);
    group.bench_function("100x10/N130_D50_q3", |b| {
        b.iter(|| {
            let m = gidrm
                .fit_with(
                    &data,
                    Start { latent: x0.clone(), hyper: None, inducing: None },
                    &mut idrppo::observer::Silent,
                )
                .unwrap();
            black_box(m.objective())
        })
    });
    group.finish();
}

criterion_group!(benches, bench_objective, bench_sparse, bench_fit);
criterion_main!(benches);
