//! A driver for profiling one sparse GIDRM objective + gradient (`perf record` on it, or
//! its own timing): N frames, M inducing points (k-means on the PCA start), D = 50,
//! q = 3, the generated motion of the `objective` bench, every latent row free. Prints
//! the fastest and the median of REPS single evaluations (ms), and the load average.
//!
//! With `--faer`, instead the faer operations of one bound term at N x M in isolation
//! (fastest of 15 runs each): the triangular solve `A = L^-1 K_mn` against its
//! alternatives (a product with the explicit inverse L^-1, full or triangular), `A A^T`
//! (lower triangle and full), `A Y` (D = 50), the gradient blocks' `A^T T`, and the
//! forward products fused per block of columns (each block solved and used while in L2).
//!
//! With `--exp`, the shared `exp` on N x M kernel exponents against `f64::exp`.
//!
//! With `--two-threads`, the evaluation's two terms on two threads
//! (`SparseObjective::set_parallel_terms`).
//!
//! `cargo run --release --example sparse_profile -- [N] [M] [REPS] [--two-threads]`
//! (default 10000 100 20), `cargo run --release --example sparse_profile -- --exp [N] [M]`,
//! `cargo run --release --example sparse_profile -- --faer [N] [M]`
use std::time::Instant;

use faer::linalg::matmul::matmul;
use faer::linalg::matmul::triangular::{matmul as tri_matmul, BlockStructure};
use faer::linalg::triangular_solve::solve_lower_triangular_in_place;
use faer::{Accum, Mat, Par};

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

/// The fastest of 15 runs of `f`, in ms.
fn fastest(mut f: impl FnMut()) -> f64 {
    (0..15)
        .map(|_| {
            let s = Instant::now();
            f();
            s.elapsed().as_secs_f64() * 1e3
        })
        .fold(f64::INFINITY, f64::min)
}

/// `--faer`: the bound's products and solve at N x M in isolation (see the module docs).
fn faer_pieces(n: usize, m: usize, d: usize) {
    use BlockStructure::{Rectangular as Rect, TriangularLower as Lower};
    let mut kmm = Mat::<f64>::from_fn(m, m, |i, j| {
        (-0.5 * ((i as f64 - j as f64) / (0.3 * m as f64)).powi(2)).exp()
    });
    for i in 0..m {
        kmm[(i, i)] += 1e-2;
    }
    let l = kmm.llt(faer::Side::Lower).expect("positive definite").L().to_owned();
    let mut linv = Mat::<f64>::identity(m, m);
    solve_lower_triangular_in_place(l.as_ref(), linv.as_mut(), Par::Seq);
    let k = Mat::<f64>::from_fn(m, n, |i, j| ((i * 7 + j * 3) as f64 * 0.001).sin());
    let y = Mat::<f64>::from_fn(n, d, |i, j| ((i + j) as f64 * 0.01).cos());
    let (mut a, mut phi, mut c) = (k.clone(), Mat::<f64>::zeros(m, m), Mat::<f64>::zeros(m, d));
    let copy = fastest(|| a.copy_from(&k));
    let solve = fastest(|| {
        a.copy_from(&k);
        solve_lower_triangular_in_place(l.as_ref(), a.as_mut(), Par::Seq);
    }) - copy;
    let gemm_inv =
        fastest(|| matmul(a.as_mut(), Accum::Replace, linv.as_ref(), k.as_ref(), 1.0, Par::Seq));
    let tri_inv = fastest(|| {
        tri_matmul(
            a.as_mut(),
            Rect,
            Accum::Replace,
            linv.as_ref(),
            Lower,
            k.as_ref(),
            Rect,
            1.0,
            Par::Seq,
        )
    });
    let phi_lower = fastest(|| {
        tri_matmul(
            phi.as_mut(),
            Lower,
            Accum::Replace,
            a.as_ref(),
            Rect,
            a.transpose(),
            Rect,
            1.0,
            Par::Seq,
        )
    });
    let phi_full =
        fastest(|| matmul(phi.as_mut(), Accum::Replace, a.as_ref(), a.transpose(), 1.0, Par::Seq));
    let ay = fastest(|| matmul(c.as_mut(), Accum::Replace, a.as_ref(), y.as_ref(), 1.0, Par::Seq));
    let (t, mut g) = (Mat::<f64>::zeros(m, m), Mat::<f64>::zeros(256, m));
    let blocks = fastest(|| {
        for r0 in (0..n).step_by(256) {
            let (b, at) = (256.min(n - r0), a.as_ref().subcols(r0, 256.min(n - r0)).transpose());
            matmul(g.as_mut().subrows_mut(0, b), Accum::Replace, at, t.as_ref(), 1.0, Par::Seq);
        }
    });
    let gf = |flops: f64, ms: f64| flops / ms * 1e-6;
    let (nm2, nmd) = ((n * m * m) as f64, (n * m * d) as f64);
    println!("faer at N {n}, M {m}, D {d} (ms, GFLOP/s counting the needed flops):");
    println!("  solve A = L^-1 K_mn        {solve:6.2}  {:5.1}", gf(nm2, solve));
    println!("  L^-1 K_mn, full product    {gemm_inv:6.2}  {:5.1}", gf(nm2, gemm_inv));
    println!("  L^-1 K_mn, triangular      {tri_inv:6.2}  {:5.1}", gf(nm2, tri_inv));
    println!("  A A^T lower triangle       {phi_lower:6.2}  {:5.1}", gf(nm2, phi_lower));
    println!("  A A^T full product         {phi_full:6.2}  {:5.1}", gf(nm2, phi_full));
    println!("  A Y                        {ay:6.2}  {:5.1}", gf(2.0 * nmd, ay));
    println!("  A^T T in blocks of 256     {blocks:6.2}  {:5.1}", gf(2.0 * nm2, blocks));
    for bsz in [256, 1024] {
        let mut scratch = Mat::<f64>::zeros(m, bsz);
        let fused = fastest(|| {
            for r0 in (0..n).step_by(bsz) {
                let b = bsz.min(n - r0);
                scratch.as_mut().subcols_mut(0, b).copy_from(k.as_ref().subcols(r0, b));
                solve_lower_triangular_in_place(
                    l.as_ref(),
                    scratch.as_mut().subcols_mut(0, b),
                    Par::Seq,
                );
                let ab = scratch.as_ref().subcols(0, b);
                let acc = if r0 == 0 { Accum::Replace } else { Accum::Add };
                tri_matmul(phi.as_mut(), Lower, acc, ab, Rect, ab.transpose(), Rect, 1.0, Par::Seq);
                matmul(c.as_mut(), acc, ab, y.as_ref().subrows(r0, b), 1.0, Par::Seq);
                a.as_mut().subcols_mut(r0, b).copy_from(ab);
            }
        });
        println!(
            "  fused per {bsz:4} columns: solve, A A^T, A Y {fused:6.2} (separately {:.2})",
            solve + phi_lower + ay
        );
    }
}

/// `--exp`: the shared vectorised `exp` (and the sparse kernels' own) on N rows of M kernel exponents (in [-8, 0],
/// where the RBF of the sparse kernels lands), fastest of 15, against `f64::exp`: what
/// the 2 N M `exp` of one evaluation cost.
fn exp_pieces(n: usize, m: usize) {
    let args: Vec<f64> = (0..n * m).map(|i| -8.0 * ((i * 7919) % 1000) as f64 / 999.0).collect();
    let mut v = args.clone();
    let copy = fastest(|| v.copy_from_slice(&args));
    let shared = fastest(|| {
        v.copy_from_slice(&args);
        v.chunks_exact_mut(m).for_each(idrppo::numeric::exp_in_place);
    }) - copy;
    let sparse = fastest(|| {
        v.copy_from_slice(&args);
        v.chunks_exact_mut(m).for_each(idrppo::numeric::exp_in_place_sparse);
    }) - copy;
    let std_exp = fastest(|| {
        v.copy_from_slice(&args);
        v.iter_mut().for_each(|x| *x = x.exp());
    }) - copy;
    let per = |ms: f64| ms * 1e6 / (n * m) as f64;
    println!("exp of {n} x {m} in rows of {m} (ms, ns per exp; one evaluation needs two such):");
    println!("  numeric::exp_in_place  {shared:6.2}  {:5.2}", per(shared));
    println!("  numeric::exp_in_place_sparse  {sparse:6.2}  {:5.2}", per(sparse));
    println!("  f64::exp               {std_exp:6.2}  {:5.2}", per(std_exp));
}

fn main() {
    let faer_mode = std::env::args().any(|a| a == "--faer");
    let exp_mode = std::env::args().any(|a| a == "--exp");
    let two_threads = std::env::args().any(|a| a == "--two-threads");
    let args: Vec<usize> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    let n = args.first().copied().unwrap_or(10_000);
    let m = args.get(1).copied().unwrap_or(100);
    if faer_mode {
        faer_pieces(n, m, 50);
        return;
    }
    if exp_mode {
        exp_pieces(n, m);
        return;
    }
    let reps = args.get(2).copied().unwrap_or(20).max(1);
    let (d, q) = (50, 3);
    let y = synthetic(n, d);
    let yc = &y - &y.mean_axis(Axis(0)).unwrap();
    let x = whitened_pca(yc.view(), q).unwrap();
    let z = kmeans_inducing(x.view(), m).unwrap();
    let mut obj = SparseObjective::new(
        Layout::new(n, q, &vec![false; n], &[0]).unwrap(),
        ObjectiveSettings { lambda: 1.0, kappa: 1e3 },
        yc,
        x.clone(),
        (0..n).collect(),
        Array1::ones(d),
        m,
    )
    .unwrap();
    obj.set_parallel_terms(two_threads);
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
    // Bit patterns, to see at a glance that two builds or settings agree exactly.
    let bits = grad.iter().fold(value.to_bits(), |h, g| h.rotate_left(5) ^ g.to_bits());
    println!(
        "N {n} M {m}, {} term thread(s): objective + gradient min {:.2} ms, median {:.2} ms over {reps} \
         (value {value:.10e}, |grad| {gnorm:.10e}, bits {bits:016x}); load {}",
        1 + usize::from(two_threads),
        times[0],
        times[reps / 2],
        load.split_whitespace().take(3).collect::<Vec<_>>().join(" ")
    );
}
