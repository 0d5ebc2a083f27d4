//! A driver for profiling one sparse GIDRM objective + gradient (`perf record` on it, or
//! its own timing): N frames, M inducing points (k-means on the PCA start), D = 50,
//! q = 3, the generated motion of the `objective` bench, every latent row free. Prints
//! the fastest and the median of REPS single evaluations (ms), and the load average.
//!
//! `cargo run --release --example sparse_profile -- [N] [M] [REPS]` (default 10000 100 20)
use std::time::Instant;

use idrppo::gidrm::{kmeans_inducing, whitened_pca};
use idrppo::likelihood::{Hyperparameters, Layout, ObjectiveSettings, SparseObjective};
use ndarray::{Array1, Array2, Axis};

/// The smooth periodic motion of the `objective` bench (about 33 frames a cycle).
fn synthetic(n: usize, d: usize) -> Array2<f64> {
    Array2::from_shape_fn((n, d), |(t, c)| {
        let ph = 2.0 * std::f64::consts::PI * t as f64 / 33.0;
        let a = 1.0 + (c % 7) as f64;
        a * (ph + 0.3 * c as f64).sin()
            + 0.3 * a * (2.0 * ph + 0.7 * c as f64).cos()
            + 0.01 * ((t * 31 + c * 17) % 13) as f64
    })
}

fn main() {
    let args: Vec<usize> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    let n = args.first().copied().unwrap_or(10_000);
    let m = args.get(1).copied().unwrap_or(100);
    let reps = args.get(2).copied().unwrap_or(20).max(1);
    let (d, q) = (50, 3);
    let y = synthetic(n, d);
    let yc = &y - &y.mean_axis(Axis(0)).unwrap();
    let x = whitened_pca(yc.view(), q).unwrap();
    let z = kmeans_inducing(x.view(), m).unwrap();
    let obj = SparseObjective::new(
        Layout::new(n, q, &vec![false; n], &[0]).unwrap(),
        ObjectiveSettings { lambda: 1.0, kappa: 1e3 },
        yc,
        x.clone(),
        (0..n).collect(),
        Array1::ones(d),
        m,
    )
    .unwrap();
    let theta = obj.pack(x.view(), &Hyperparameters::default(), z.view()).unwrap();
    let mut grad = vec![0.0; theta.len()];
    let mut value = obj.evaluate(&theta, Some(&mut grad)).unwrap();
    let mut times = Vec::with_capacity(reps);
    for _ in 0..reps {
        let s = Instant::now();
        value = obj.evaluate(&theta, Some(&mut grad)).unwrap();
        times.push(s.elapsed().as_secs_f64() * 1e3);
    }
    times.sort_by(f64::total_cmp);
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    let gnorm = grad.iter().map(|g| g * g).sum::<f64>().sqrt();
    println!(
        "N {n} M {m}: objective + gradient min {:.2} ms, median {:.2} ms over {reps} \
         (value {value:.10e}, |grad| {gnorm:.10e}); load {}",
        times[0],
        times[reps / 2],
        load.split_whitespace().take(3).collect::<Vec<_>>().join(" ")
    );
}
