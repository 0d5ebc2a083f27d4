//! Back-mapping fit: RBF network by orthogonal forward selection, poses (D = 50)
//! to latent points (q = 3), with N training rows (= N candidate centres).

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use idrppo::rbf::{Rbf, Width};
use ndarray::Array2;

/// Smooth gait-like synthetic data: N frames of a D-channel sinusoid mixture and
/// a 3-D latent loop.
fn data(n: usize, d: usize, q: usize) -> (Array2<f64>, Array2<f64>) {
    let tau = std::f64::consts::TAU;
    let y = Array2::from_shape_fn((n, d), |(k, j)| {
        let t = k as f64 / n as f64 * 3.0 * tau;
        (t + 0.37 * j as f64).sin() + 0.3 * (2.0 * t + 0.11 * j as f64).cos()
    });
    let x = Array2::from_shape_fn((n, q), |(k, j)| {
        let t = k as f64 / n as f64 * 3.0 * tau;
        (t + j as f64).sin() * (1.0 + 0.1 * j as f64)
    });
    (y, x)
}

fn bench_fit(c: &mut Criterion) {
    let mut group = c.benchmark_group("rbf_fit_ofs");
    for &n in &[130usize, 500] {
        let (y, x) = data(n, 50, 3);
        // epsilon = 0: select up to the cap (all N candidates), the worst case.
        let params_all = Rbf::builder().epsilon(0.0).build().unwrap();
        // A realistic tolerance.
        let params_eps = Rbf::builder().epsilon(1e-6).build().unwrap();
        // A narrow width (b = 0.5, about 1/30 of the median rule): Phi is well
        // conditioned, so all N centres are selected: the full O(N^2 Nk) loop.
        let params_narrow = Rbf::builder().epsilon(0.0).width(Width::Fixed(0.5)).build().unwrap();
        for (name, p) in [
            ("all_centres", &params_all),
            ("eps_1e-6", &params_eps),
            ("narrow_all", &params_narrow),
        ] {
            let net = p.fit(y.view(), x.view()).unwrap();
            eprintln!(
                "N = {n}, {name}: {} centres, bias {}, width {:.4}, training MSE {:.3e}, stop {:?}",
                net.n_centres(),
                net.bias().is_some(),
                net.width(),
                net.selection().unwrap().training_mse,
                net.selection().unwrap().stop_reason
            );
        }
        group.bench_with_input(BenchmarkId::new("all_centres", n), &n, |b, _| {
            b.iter(|| params_all.fit(black_box(y.view()), black_box(x.view())).unwrap())
        });
        group.bench_with_input(BenchmarkId::new("eps_1e-6", n), &n, |b, _| {
            b.iter(|| params_eps.fit(black_box(y.view()), black_box(x.view())).unwrap())
        });
        group.bench_with_input(BenchmarkId::new("narrow_all", n), &n, |b, _| {
            b.iter(|| params_narrow.fit(black_box(y.view()), black_box(x.view())).unwrap())
        });
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = bench_fit
}
criterion_main!(benches);
