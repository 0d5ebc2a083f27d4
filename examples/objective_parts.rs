//! Where the objective's time goes: each dense piece of one GIDRM objective + gradient
//! evaluation at N = 130 frames, D = 50 channels, q = 3, timed as the fastest of 40 batches of 50 calls.
//!
//! `dL/dK (one call)` is the likelihood's form of `inverse` + `A A^T` + `scaled_add`
//! (`Cholesky::inverse_minus_outer_into`). The last lines time whole evaluations (objective + gradient, objective only, and with
//! every latent row fixed) as the criterion bench `objective` sets them up.
//!
//! `cargo run --release --example objective_parts` (all of it), or
//! `cargo run --release --example objective_parts -- 130 2000` (only 2000 objective +
//! gradient evaluations at N = 130, every latent row free: the form for `perf record`,
//! and for `perf stat -e cycles:u`, whose cycle count a busy machine inflates far less
//! than it does wall time).
use idrppo::gidrm::whitened_pca;
use idrppo::kernel::{DynamicsKernel, ObservationKernel};
use idrppo::likelihood::{Hyperparameters, Layout, Objective, ObjectiveSettings};
use idrppo::linalg::Cholesky;
use idrppo::numeric::fill_sq_dists;
use ndarray::{linalg::general_mat_mul, Array1, Array2, Axis, ShapeBuilder};
use std::alloc::{GlobalAlloc, Layout as AllocLayout, System};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// The system allocator, counting allocations (the loop mode reports them per evaluation).
struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator unchanged.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: AllocLayout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: AllocLayout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;
/// Time `f`: 50 warm-up calls, then the fastest of 40 batches of 50 calls (the minimum
/// is what survives a machine shared with other work).
fn t<F: FnMut()>(name: &str, mut f: F) {
    for _ in 0..50 {
        f();
    }
    println!("{name:20} {:8.1} us", best_of(40, 50, &mut f));
}

/// Fastest mean time per call (us) over `batches` batches of `per` calls.
fn best_of<F: FnMut()>(batches: usize, per: usize, f: &mut F) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..batches {
        let s = Instant::now();
        for _ in 0..per {
            f();
        }
        best = best.min(s.elapsed().as_secs_f64() * 1e6 / per as f64);
    }
    best
}
fn main() {
    let args: Vec<usize> = std::env::args().skip(1).map(|s| s.parse().expect("N count")).collect();
    if let [n, count] = args[..] {
        let (obj, theta) = case(n, 50, 3, true);
        let mut g = vec![0.0; theta.len()];
        obj.evaluate(&theta, Some(&mut g)).unwrap();
        let before = ALLOCATIONS.load(Ordering::Relaxed);
        let s = Instant::now();
        for _ in 0..count {
            std::hint::black_box(obj.evaluate(&theta, Some(&mut g)).unwrap());
        }
        let us = s.elapsed().as_secs_f64() * 1e6 / count as f64;
        let allocs = (ALLOCATIONS.load(Ordering::Relaxed) - before) as f64 / count as f64;
        println!("obj+grad N={n} {count} evaluations, {us:.1} us each (wall), {allocs:.1} allocations each");
        return;
    }
    let n = 130;
    let d = 50;
    let q = 3;
    let x = Array2::from_shape_fn((n, q), |(i, j)| ((i as f64) * 0.19 + j as f64).sin());
    let y =
        Array2::from_shape_fn((n, d), |(i, j)| ((i as f64) * 0.19 * (1.0 + j as f64 * 0.1)).cos());
    let mut r2 = Array2::zeros((n, n));
    t("sqdist", || fill_sq_dists(x.view(), &mut r2));
    let ok = ObservationKernel::default();
    t("obs matrix", || drop(ok.matrix(x.view())));
    let dk = DynamicsKernel::default();
    t("dyn matrix", || drop(dk.matrix(x.view())));
    let k = ok.matrix(x.view());
    let e = k.clone();
    t("chol", || {
        let _ = Cholesky::factor(k.view(), "k").unwrap();
    });
    let c = Cholesky::factor(k.view(), "k").unwrap();
    let mut a = y.clone();
    t("solve 130x50", || {
        a.assign(&y);
        c.solve_in_place(&mut a).unwrap();
    });
    let mut inv = Array2::zeros((n, n));
    t("inverse", || c.inverse_into(&mut inv).unwrap());
    let mut g = Array2::zeros((n, n));
    t("A A^T", || general_mat_mul(-0.5, &a, &a.t(), 0.0, &mut g));
    t("scaled_add", || g.scaled_add(0.5, &inv));
    // What the likelihood runs instead of the three lines above: D/2 K^-1 - 1/2 A A^T in
    // one call (A column-major, as the likelihood keeps it).
    let mut af = Array2::zeros(a.dim().f());
    af.assign(&a);
    t("dL/dK (one call)", || c.inverse_minus_outer_into(25.0, af.view(), 0.5, &mut g).unwrap());
    let mut h = Array2::zeros((n, n));
    t("zip4", || {
        let mut s = 0.0;
        ndarray::Zip::from(&mut h).and(&g).and(&e).and(&r2).for_each(|h, &g, &e, &r| {
            *h = g * e;
            s += *h * r;
        });
        std::hint::black_box(s);
    });
    let mut hx = Array2::zeros((n, q));
    t("H X", || general_mat_mul(1.0, &h, &x, 0.0, &mut hx));
    t("exp only", || {
        let mut s = 0.0;
        for v in r2.iter() {
            s += (-0.5 * v).exp();
        }
        std::hint::black_box(s);
    });
    for n in [130, 500, 1000] {
        whole(n, d, q);
    }
}

/// The objective of the whole-evaluation timings at N = `n` frames on a smooth D-channel
/// motion (every latent row free, or none) and its parameter vector at the PCA start.
fn case(n: usize, d: usize, q: usize, free: bool) -> (Objective, Vec<f64>) {
    let y = Array2::from_shape_fn((n, d), |(t, c)| {
        let ph = 2.0 * std::f64::consts::PI * t as f64 / 33.0;
        let a = 1.0 + (c % 7) as f64;
        a * (ph + 0.3 * c as f64).sin() + 0.3 * a * (2.0 * ph + 0.7 * c as f64).cos()
    });
    let yc = &y - &y.mean_axis(Axis(0)).unwrap();
    let x = whitened_pca(yc.view(), q).unwrap();
    let rows = if free { (0..n).collect() } else { Vec::new() };
    let obj = Objective::new(
        Layout::new(n, q, &vec![false; n], &[0]).unwrap(),
        ObjectiveSettings { lambda: 1.0, kappa: 1e3 },
        yc,
        x.clone(),
        rows,
        Array1::ones(d),
    )
    .unwrap();
    let theta = obj.pack(x.view(), &Hyperparameters::default()).unwrap();
    (obj, theta)
}

/// Whole evaluations at N = `n` frames on a smooth D-channel motion.
fn whole(n: usize, d: usize, q: usize) {
    let (batches, per) = if n > 200 { (5, 2) } else { (40, 20) };
    let time = |name: &str, (obj, theta): (Objective, Vec<f64>), with_grad: bool| {
        let mut g = vec![0.0; theta.len()];
        let mut f = || {
            let grad = with_grad.then_some(&mut g[..]);
            std::hint::black_box(obj.evaluate(&theta, grad).unwrap());
        };
        f();
        let us = best_of(batches, per, &mut f);
        println!("{name:20} N={n:5} {us:10.1} us");
    };
    time("obj+grad", case(n, d, q, true), true);
    time("obj only", case(n, d, q, true), false);
    time("obj+grad, X fixed", case(n, d, q, false), true);
}
