//! Where the objective's time goes: each dense piece of one GIDRM objective + gradient
//! evaluation at N = 130 frames, D = 50 channels, q = 3, timed over 2000 repetitions.
//!
//! `cargo run --release --example objective_parts`
use idrppo::kernel::{DynamicsKernel, ObservationKernel};
use idrppo::linalg::Cholesky;
use idrppo::numeric::fill_sq_dists;
use ndarray::{linalg::general_mat_mul, Array2};
use std::time::Instant;
/// Time `f`: 50 warm-up calls, then the mean of 2000.
fn t<F: FnMut()>(name: &str, mut f: F) {
    for _ in 0..50 {
        f();
    }
    let n = 2000;
    let s = Instant::now();
    for _ in 0..n {
        f();
    }
    println!("{name:20} {:8.1} us", s.elapsed().as_secs_f64() * 1e6 / n as f64);
}
fn main() {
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
}
