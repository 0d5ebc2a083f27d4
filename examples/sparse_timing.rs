//! Time one sparse GIDRM objective + gradient (the variational DTC bound, M inducing
//! points by k-means on the PCA start) at N = 1000 and 10,000 frames, D = 50, q = 3, for
//! M = 50, 100, 200: the fastest of several batches, beside the dominant flop count
//! (8 N M^2 + 4 N M D: per term the solve A = L^-1 K_mn (N M^2), the lower triangle of
//! A A^T (N M^2) and A^T S L^-1 of the adjoints (2 N M^2), and f's A Y and Y E^T; the
//! O(N M q) dynamics products are left out).
//!
//! Times are the fastest batch's wall time and the same batches' mean CPU time of this
//! thread (from `/proc/thread-self/stat`), which a machine shared with other work
//! inflates less. With `--fit N [OUTER]`, a whole sparse fit instead (M = 100, OUTER x 10,
//! default 20) on N frames of the same motion, with `--term-threads 2` its two terms on
//! two threads (`Gidrm::builder().term_threads(2)`; CPU time then of the whole process). With `--compare N`, a dense and a sparse
//! (M = 100) fit, 20 x 10 each, on N frames with frames N/2 .. N/2 + 30 missing: time and
//! the RMS error of f's mean at the missing frames' fitted latent points.
//!
//! `cargo run --release --example sparse_timing [-- --fit 10000 100 [--term-threads 2] |
//! -- --compare 1000]`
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
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == "--compare") {
        let n = args.get(i + 1).and_then(|v| v.parse().ok()).unwrap_or(1000);
        compare(n);
        return;
    }
    if let Some(i) = args.iter().position(|a| a == "--fit") {
        let n = args.get(i + 1).and_then(|v| v.parse().ok()).unwrap_or(10_000);
        let outer = args.get(i + 2).and_then(|v| v.parse().ok()).unwrap_or(20);
        let threads = args.iter().position(|a| a == "--term-threads");
        let threads = threads.and_then(|j| args.get(j + 1)).and_then(|v| v.parse().ok());
        fit(n, outer, threads.unwrap_or(1));
        return;
    }
    let (d, q) = (50, 3);
    println!(
        "{:>6} {:>4} {:>12} {:>12} {:>12} {:>9} {:>10} {:>11}",
        "N", "M", "obj+grad ms", "CPU ms", "obj only ms", "GFLOP", "GFLOP/s (CPU)", "max jitter"
    );
    for n in [1000usize, 10_000] {
        let y = synthetic(n, d);
        let yc = &y - &y.mean_axis(Axis(0)).unwrap();
        let x = whitened_pca(yc.view(), q).unwrap();
        for m in [50usize, 100, 200] {
            let z = kmeans_inducing(x.view(), m).unwrap();
            let obj = SparseObjective::new(
                Layout::new(n, q, &vec![false; n], &[0]).unwrap(),
                ObjectiveSettings { lambda: 1.0, kappa: 1e3 },
                yc.clone(),
                x.clone(),
                (0..n).collect(),
                Array1::ones(d),
                m,
            )
            .unwrap();
            let theta = obj.pack(x.view(), &Hyperparameters::default(), z.view()).unwrap();
            let mut grad = vec![0.0; theta.len()];
            let (with_grad, cpu) = best_ms(|| {
                obj.evaluate(&theta, Some(&mut grad)).unwrap();
            });
            let (value_only, _) = best_ms(|| {
                obj.evaluate(&theta, None).unwrap();
            });
            let (nf, mf, df) = (n as f64, m as f64, d as f64);
            let gflop = (8.0 * nf * mf * mf + 4.0 * nf * mf * df) * 1e-9;
            println!(
                "{n:>6} {m:>4} {with_grad:>12.2} {cpu:>12.2} {value_only:>12.2} {gflop:>9.3} {:>10.1} \
                 {:>11.1e}",
                gflop / (cpu * 1e-3),
                obj.max_jitter()
            );
        }
    }
}

/// Fastest of 7 batches of 5 calls after 2 warm-up calls (wall ms per call), and the
/// mean CPU ms per call of this thread over the same batches.
fn best_ms(mut f: impl FnMut()) -> (f64, f64) {
    f();
    f();
    let mut best = f64::INFINITY;
    let cpu0 = thread_cpu_seconds();
    for _ in 0..7 {
        let s = Instant::now();
        for _ in 0..5 {
            f();
        }
        best = best.min(s.elapsed().as_secs_f64() * 1e3 / 5.0);
    }
    (best, (thread_cpu_seconds() - cpu0) * 1e3 / 35.0)
}

/// User + system CPU seconds of this thread (clock ticks of 10 ms; NaN off Linux).
fn thread_cpu_seconds() -> f64 {
    cpu_seconds("/proc/thread-self/stat")
}

/// CPU seconds (user + system) of the whole process: every thread's, for a fit with
/// `--term-threads 2`.
fn process_cpu_seconds() -> f64 {
    cpu_seconds("/proc/self/stat")
}

/// User + system seconds from a `/proc/.../stat` file (NaN where there is none).
fn cpu_seconds(path: &str) -> f64 {
    let Ok(stat) = std::fs::read_to_string(path) else { return f64::NAN };
    let after = stat.rsplit(')').next().unwrap_or("");
    let fields: Vec<&str> = after.split_whitespace().collect();
    let ticks = |i: usize| fields.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(f64::NAN);
    (ticks(11) + ticks(12)) / 100.0
}

/// A whole sparse fit on `n` frames: M = 100, `outer` x 10 iterations, one sparse
/// evaluation on `term_threads` threads (CPU time of the whole process).
fn fit(n: usize, outer: usize, term_threads: usize) {
    use idrppo::gidrm::{Approximation, Gidrm, TrainingSet};
    let y = synthetic(n, 50);
    let gidrm = Gidrm::builder()
        .approximation(Approximation::Sparse { inducing: 100 })
        .iterations(idrppo::Iterations::new(outer, 10))
        .term_threads(term_threads)
        .build()
        .unwrap();
    let cpu0 = process_cpu_seconds();
    let model = gidrm.fit(&TrainingSet::new(y.clone())).unwrap();
    let cpu = process_cpu_seconds() - cpu0;
    let r = model.report();
    let pred = model.predict(model.latent()).unwrap();
    let rms = ((&pred.mean - &y).mapv(|v| v * v).mean().unwrap()).sqrt();
    println!(
        "sparse fit N = {n}, M = 100, {outer} x 10, {term_threads} term thread(s): {:.1} s wall, {cpu:.1} s CPU, {} evaluations \
         ({:.1} ms CPU each), objective {:.1} -> {:.1}, reconstruction RMS {rms:.4}, \
         max jitter {:e}",
        r.seconds,
        r.evaluations,
        cpu * 1e3 / r.evaluations.max(1) as f64,
        r.initial_objective,
        r.final_objective,
        r.max_jitter
    );
}

/// Dense against sparse (M = 100) on `n` frames with a 30-frame gap, 20 x 10 each.
fn compare(n: usize) {
    use idrppo::gidrm::{Approximation, Gidrm, TrainingSet};
    let y = synthetic(n, 50);
    let gap: Vec<usize> = (n / 2..n / 2 + 30).collect();
    let mut missing = vec![false; n];
    gap.iter().for_each(|&t| missing[t] = true);
    let data = TrainingSet::new(y.clone()).with_missing(missing);
    let truth = y.select(Axis(0), &gap);
    let rms = |mean: &Array2<f64>| (mean - &truth).mapv(|v| v * v).mean().unwrap().sqrt();
    let schedule = idrppo::Iterations::new(20, 10);
    let dense = Gidrm::builder().iterations(schedule).build().unwrap();
    let cpu0 = thread_cpu_seconds();
    let model = dense.fit(&data).unwrap();
    let cpu = thread_cpu_seconds() - cpu0;
    let pred = model.predict(model.latent().select(Axis(0), &gap).view()).unwrap();
    println!(
        "dense  N = {n}: {:.1} s wall, {cpu:.1} s CPU, {} evaluations, gap RMS {:.4}",
        model.report().seconds,
        model.report().evaluations,
        rms(&pred.mean)
    );
    let sparse = Gidrm::builder()
        .iterations(schedule)
        .approximation(Approximation::Sparse { inducing: 100 })
        .build()
        .unwrap();
    let cpu0 = thread_cpu_seconds();
    let model = sparse.fit(&data).unwrap();
    let cpu = thread_cpu_seconds() - cpu0;
    let pred = model.predict(model.latent().select(Axis(0), &gap).view()).unwrap();
    println!(
        "sparse N = {n}, M = 100: {:.1} s wall, {cpu:.1} s CPU, {} evaluations, gap RMS {:.4}, \
         max jitter {:e}",
        model.report().seconds,
        model.report().evaluations,
        rms(&pred.mean),
        model.report().max_jitter
    );
}
