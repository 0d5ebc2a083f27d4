//! The dense kernels under the likelihood at one size, in us and GFLOP/s: the crate's
//! Cholesky seam (`linalg::Cholesky::factor`: a transposing copy of the lower triangle
//! into the column-major buffer, then the factorisation; `refactor_symmetric`, the
//! likelihood's path: a plain copy into a reused buffer), which runs the crate's own
//! small-matrix kernels up to the sizes in `src/linalg/small.rs` on a processor with
//! AVX-512 or with AVX2 + FMA and faer elsewhere, against faer's factorisation alone
//! (after the same transposing copy, and after the seam's plain copy), the inverse from the factor both
//! ways (seam, faer), and an
//! n x n x n product by ndarray (matrixmultiply) and by faer; and faer on a row-major
//! buffer (slower: why the factor is column-major). The flop-count limits in
//! docs/performance.md come from here.
//!
//! `cargo run --release --example chol_kernels -- 130` (the size; default 130)
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt;
use faer::{MatMut, MatRef, Par};
use idrppo::kernel::ObservationKernel;
use idrppo::linalg::Cholesky;
use ndarray::{Array2, ShapeBuilder};
use std::time::Instant;
/// Time `f` (`flops` per call): the fastest of 30 batches of 20 calls, after a warm-up.
fn t<F: FnMut()>(name: &str, flops: f64, mut f: F) {
    for _ in 0..20 {
        f();
    }
    let mut us = f64::INFINITY;
    for _ in 0..30 {
        let s = Instant::now();
        for _ in 0..20 {
            f();
        }
        us = us.min(s.elapsed().as_secs_f64() * 1e6 / 20.0);
    }
    println!("{name:24} {us:8.1} us  {:6.1} GFLOP/s", flops / us * 1e-3);
}
/// faer's Cholesky factorisation of `m` in place, sequential, with scratch `buf`.
fn faer_factor(m: MatMut<'_, f64>, buf: &mut MemBuffer) {
    llt::factor::cholesky_in_place(
        m,
        Default::default(),
        Par::Seq,
        MemStack::new(buf),
        Default::default(),
    )
    .unwrap();
}
fn main() {
    let n: usize = std::env::args().nth(1).map(|s| s.parse().unwrap()).unwrap_or(130);
    let q = 3;
    let x = Array2::from_shape_fn((n, q), |(i, j)| ((i as f64) * 0.19 + j as f64).sin());
    let k = ObservationKernel::default().matrix(x.view());
    let nf = n as f64;
    let c3 = nf * nf * nf / 3.0;
    t("wrapper factor", c3, || drop(Cholesky::factor(k.view(), "k").unwrap()));
    let mut ws = Cholesky::empty();
    t("wrapper refactor_symmetric", c3, || ws.refactor_symmetric(k.view(), 0.0, "k").unwrap());
    let mut l = Array2::zeros((n, n).f());
    let req = llt::factor::cholesky_in_place_scratch::<f64>(n, Par::Seq, Default::default());
    let mut buf = MemBuffer::new(req);
    t("faer raw factor", c3, || {
        l.assign(&k);
        let s = l.as_slice_memory_order_mut().unwrap();
        faer_factor(MatMut::from_column_major_slice_mut(s, n, n), &mut buf);
    });
    t("assign only", c3, || l.assign(&k));
    // Like for like with `refactor_symmetric`: the same plain copy (k is symmetric), faer.
    let ks = k.as_slice().unwrap();
    t("faer, plain copy + factor", c3, || {
        let s = l.as_slice_memory_order_mut().unwrap();
        s.copy_from_slice(ks);
        faer_factor(MatMut::from_column_major_slice_mut(s, n, n), &mut buf);
    });
    let mut lr = Array2::zeros((n, n));
    t("faer raw, row-major", c3, || {
        lr.assign(&k);
        let s = lr.as_slice_mut().unwrap();
        faer_factor(MatMut::from_row_major_slice_mut(s, n, n), &mut buf);
    });
    t("memcpy only", c3, || lr.assign(&k));
    let c = Cholesky::factor(k.view(), "k").unwrap();
    let mut inv = Array2::zeros((n, n));
    t("wrapper inverse", 2.0 * c3, || c.inverse_into(&mut inv).unwrap());
    let mut ibuf = MemBuffer::new(llt::inverse::inverse_scratch::<f64>(n, Par::Seq));
    let lf = c.lower().to_owned();
    let lf = {
        let mut z = Array2::zeros((n, n).f());
        z.assign(&lf);
        z
    };
    t("faer raw inverse", 2.0 * c3, || {
        let s = inv.as_slice_memory_order_mut().unwrap();
        llt::inverse::inverse(
            MatMut::from_column_major_slice_mut(s, n, n),
            MatRef::from_column_major_slice(lf.as_slice_memory_order().unwrap(), n, n),
            Par::Seq,
            MemStack::new(&mut ibuf),
        );
    });
    let mut g = Array2::zeros((n, n));
    t("gemm n n n", 2.0 * nf * nf * nf, || {
        ndarray::linalg::general_mat_mul(1.0, &k, &k, 0.0, &mut g)
    });
    let mut m = Array2::<f64>::zeros((n, n).f());
    t("faer matmul n n n", 2.0 * nf * nf * nf, || {
        faer::linalg::matmul::matmul(
            MatMut::from_column_major_slice_mut(m.as_slice_memory_order_mut().unwrap(), n, n),
            faer::Accum::Replace,
            MatRef::from_column_major_slice(lf.as_slice_memory_order().unwrap(), n, n),
            MatRef::from_column_major_slice(lf.as_slice_memory_order().unwrap(), n, n),
            1.0,
            Par::Seq,
        )
    });
    // The likelihood's products: A A^T (n x 50 x n) and H X (n x n x 3).
    for (inner, name) in [(50usize, "n x 50 x n"), (3, "n x n x 3")] {
        let (a, b) = if inner == 3 {
            (k.clone(), Array2::from_shape_fn((n, 3), |(i, j)| (i + j) as f64 * 0.01))
        } else {
            let a = Array2::from_shape_fn((n, inner), |(i, j)| ((i * j) as f64 * 0.01).sin());
            let b = a.t().to_owned();
            (a, b)
        };
        let mut c = Array2::zeros((a.nrows(), b.ncols()));
        let fl = 2.0 * (a.nrows() * a.ncols() * b.ncols()) as f64;
        t(&format!("ndarray {name}"), fl, || {
            ndarray::linalg::general_mat_mul(1.0, &a, &b, 0.0, &mut c)
        });
        t(&format!("linalg::mat_mul {name}"), fl, || {
            idrppo::linalg::mat_mul(1.0, a.view(), b.view(), 0.0, &mut c).unwrap()
        });
        if inner == 50 {
            t(&format!("mat_mul A A^T view {name}"), fl, || {
                idrppo::linalg::mat_mul(1.0, a.view(), a.t(), 0.0, &mut c).unwrap()
            });
        }
    }
}
