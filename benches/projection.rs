//! Projection position optimisation of one gap (M missing frames, q = 3).

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use idrppo::projection::Projection;
use ndarray::Array2;

fn bench_projection(c: &mut Criterion) {
    let mut group = c.benchmark_group("projection");
    for &m in &[30usize, 300] {
        let n = m + 20;
        let latent = Array2::from_shape_fn((n, 3), |(k, j)| {
            let t = k as f64 / n as f64 * std::f64::consts::TAU;
            (t + j as f64).sin() + 0.2 * (3.0 * t).cos()
        });
        let mut missing = vec![false; n];
        for v in missing.iter_mut().skip(10).take(m) {
            *v = true;
        }
        // tolerance 0: always run all S21 = 100 iterations.
        let params = Projection::builder()
            .iterations(100)
            .offset(0.5)
            .tolerance(0.0)
            .step(0.25)
            .build()
            .unwrap();
        group.bench_with_input(BenchmarkId::new("s21_100", m), &m, |b, _| {
            b.iter(|| {
                params.project_gaps(black_box(latent.view()), black_box(&missing), &[0]).unwrap()
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench_projection);
criterion_main!(benches);
