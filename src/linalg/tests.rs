//! Tests of the Cholesky seam and the eigen-decomposition (`super`).

use super::*;
use ndarray::array;

#[test]
fn factor_solve_inverse_logdet() {
    let a = array![[4.0, 2.0, 0.6], [2.0, 5.0, 1.0], [0.6, 1.0, 3.0]];
    let c = Cholesky::factor(a.view(), "test").unwrap();
    assert_eq!(c.jitter(), 0.0);
    let l = c.lower();
    let rebuilt = l.dot(&l.t());
    assert!((&rebuilt - &a).iter().all(|v| v.abs() < 1e-12));
    let inv = c.inverse();
    let eye = a.dot(&inv);
    for i in 0..3 {
        for j in 0..3 {
            let want = if i == j { 1.0 } else { 0.0 };
            assert!((eye[[i, j]] - want).abs() < 1e-12);
        }
    }
    let det: f64 = 4.0 * (5.0 * 3.0 - 1.0) - 2.0 * (2.0 * 3.0 - 0.6) + 0.6 * (2.0 - 5.0 * 0.6);
    assert!((c.log_det() - det.ln()).abs() < 1e-12);
    let b = array![[1.0, 0.0], [2.0, 1.0], [3.0, -1.0]];
    let x = c.solve(b.view()).unwrap();
    assert!((a.dot(&x) - &b).iter().all(|v| v.abs() < 1e-12));
}

#[test]
fn jitter_rescues_a_singular_psd_matrix_and_is_reported() {
    let v = array![[1.0, 2.0, 3.0]];
    let a = v.t().dot(&v); // rank one
    let c = Cholesky::factor(a.view(), "rank one").unwrap();
    assert!(c.jitter() > 0.0);
}

#[test]
fn indefinite_matrix_is_an_error_not_a_panic() {
    let a = array![[1.0, 0.0], [0.0, -1.0]];
    let err = Cholesky::factor(a.view(), "indefinite").unwrap_err();
    assert!(matches!(err, Error::NotPositiveDefinite { n: 2, .. }));
    let nan = array![[1.0, f64::NAN], [f64::NAN, 1.0]];
    assert!(matches!(Cholesky::factor(nan.view(), "nan"), Err(Error::NonFinite { .. })));
}

#[test]
fn refactor_reuses_the_buffer_and_half_solves_compose() {
    let a = array![[4.0, 2.0, 0.6], [2.0, 5.0, 1.0], [0.6, 1.0, 3.0]];
    let mut c = Cholesky::empty();
    c.refactor(a.view(), "a").unwrap();
    let direct = Cholesky::factor(a.view(), "a").unwrap();
    assert_eq!(c.lower(), direct.lower());
    c.refactor((&a * 2.0).view(), "2a").unwrap();
    let b = array![[1.0], [2.0], [3.0]];
    let mut z = b.clone();
    c.solve_lower_in_place(&mut z).unwrap();
    c.solve_upper_in_place(&mut z).unwrap();
    assert!(((&a * 2.0).dot(&z) - &b).iter().all(|v| v.abs() < 1e-12));
    assert!(c.refactor(array![[1.0, 0.0]].view(), "wide").is_err());
}

/// A random-looking symmetric positive definite n x n matrix (row-major).
fn spd(n: usize, seed: f64) -> Array2<f64> {
    let b = Array2::from_shape_fn((n, n), |(i, j)| ((i * n + j) as f64 * 0.37 + seed).sin());
    let mut a = b.dot(&b.t()) / n as f64;
    a.diag_mut().mapv_inplace(|v| v + 0.1);
    a
}

#[test]
fn the_symmetric_path_with_a_shift_is_the_plain_path_exactly() {
    for n in [1, 7, 64, 130] {
        let a = spd(n, n as f64);
        let mut shifted = a.clone();
        shifted.diag_mut().mapv_inplace(|v| v + 0.25);
        let plain = Cholesky::factor(shifted.view(), "a + 0.25 I").unwrap();
        let mut sym = Cholesky::empty();
        sym.refactor_symmetric(a.view(), 0.25, "a").unwrap();
        assert_eq!(plain.lower(), sym.lower(), "n = {n}");
        assert_eq!(plain.log_det(), sym.log_det());
        let l = sym.lower();
        let err = (l.dot(&l.t()) - &shifted).iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(err < 1e-12, "n = {n}: |L L^T - A| = {err}");
    }
}

#[test]
fn nothing_reads_the_factors_upper_part() {
    let n = 40;
    let a = spd(n, 0.5);
    let mut c = Cholesky::factor(a.view(), "a").unwrap();
    let (inv, b) = (c.inverse(), Array2::from_shape_fn((n, 3), |(i, j)| (i + j) as f64));
    let x = c.solve(b.view()).unwrap();
    for j in 0..n {
        c.l.column_mut(j).slice_mut(ndarray::s![..j]).fill(f64::NAN);
    }
    assert_eq!(c.inverse(), inv);
    assert_eq!(c.solve(b.view()).unwrap(), x);
    assert!(c.lower().iter().all(|v| v.is_finite()));
    let eye = a.dot(&inv);
    assert!(eye.indexed_iter().all(|((i, j), v)| (v - f64::from(i == j)).abs() < 1e-9));
}

#[test]
fn a_nan_in_the_triangle_read_is_a_non_finite_error() {
    let mut a = spd(5, 1.0);
    a[[3, 1]] = f64::NAN;
    let mut c = Cholesky::empty();
    assert!(matches!(c.refactor(a.view(), "a"), Err(Error::NonFinite { .. })));
    assert_eq!(c.dim(), 0);
    a[[3, 1]] = a[[1, 3]];
    a[[4, 4]] = f64::INFINITY;
    assert!(matches!(c.refactor(a.view(), "a"), Err(Error::NonFinite { .. })));
}

/// The symmetric path reports a NaN in either triangle of its (row-major) input and a
/// non-finite shift (a noise variance that overflowed) as non-finite, not as a matrix
/// that is not positive definite.
#[test]
fn the_symmetric_path_refuses_a_nan_and_a_non_finite_shift() {
    let mut c = Cholesky::empty();
    for (i, j) in [(3, 1), (1, 3)] {
        let mut a = spd(5, 1.0);
        a[[i, j]] = f64::NAN;
        a[[j, i]] = f64::NAN;
        assert!(matches!(c.refactor_symmetric(a.view(), 0.1, "a"), Err(Error::NonFinite { .. })));
        assert_eq!(c.dim(), 0);
    }
    for shift in [f64::INFINITY, f64::NAN] {
        let r = c.refactor_symmetric(spd(5, 1.0).view(), shift, "a");
        assert!(matches!(r, Err(Error::NonFinite { what: "a", .. })), "shift {shift}: {r:?}");
    }
}

#[test]
fn eigen_descending() {
    let a = array![[2.0, 1.0], [1.0, 2.0]];
    let (vals, vecs) = symmetric_eigen_descending(a.view()).unwrap();
    assert!((vals[0] - 3.0).abs() < 1e-12 && (vals[1] - 1.0).abs() < 1e-12);
    let v0 = vecs.column(0);
    assert!((a.dot(&v0) - &(&v0 * 3.0)).iter().all(|x| x.abs() < 1e-12));
}

/// The small-matrix kernels' size limit on this processor (at least 1).
#[cfg(not(any(feature = "openblas-system", feature = "netlib-system")))]
fn small_limit() -> usize {
    small::Isa::detect().max_size().max(1)
}

/// With a LAPACK backend there are no small-matrix kernels: the sizes an AVX-512
/// processor's limit gives.
#[cfg(any(feature = "openblas-system", feature = "netlib-system"))]
fn small_limit() -> usize {
    384
}

/// Either side of the small-matrix kernels' threshold (this processor's: faer above):
/// the seam's factor inverts, and its jitter rescues a singular matrix, on both paths.
#[test]
fn the_seam_either_side_of_the_small_kernels_threshold() {
    let lim = small_limit();
    for n in [lim, lim + 1] {
        let a = spd(n, 2.0);
        let c = Cholesky::factor(a.view(), "a").unwrap();
        assert_eq!(c.jitter(), 0.0);
        let eye = a.dot(&c.inverse());
        let worst = eye.indexed_iter().map(|((i, j), v)| (v - f64::from(i == j)).abs());
        assert!(worst.fold(0.0, f64::max) < 1e-8, "n = {n}");
        let v = Array2::from_shape_fn((n, 1), |(i, _)| 1.0 + i as f64 / n as f64);
        let rank_one = v.dot(&v.t());
        let c = Cholesky::factor(rank_one.view(), "rank one").unwrap();
        assert!(c.jitter() > 0.0, "n = {n}");
    }
}

/// The seam's `alpha A^-1 - beta B B^T` is the inverse and the product formed apart (to
/// rounding), either side of the small kernels' threshold and for row- and column-major B.
#[test]
fn the_inverse_minus_outer_product_at_the_seam() {
    use ndarray::ShapeBuilder;
    for n in [40, 130, small_limit(), small_limit() + 1] {
        let a = spd(n, 0.3);
        let c = Cholesky::factor(a.view(), "a").unwrap();
        let b = Array2::from_shape_fn((n, 7), |(i, j)| ((i * 7 + j) as f64 * 0.21).cos());
        let mut bf = Array2::zeros((n, 7).f());
        bf.assign(&b);
        // alpha = 0: the kernels' path, and above them the fallback (no ratio beta / alpha)
        for alpha in [3.0, 0.0] {
            let want = c.inverse() * alpha - b.dot(&b.t()) * 0.75;
            for bv in [b.view(), bf.view()] {
                let mut out = Array2::from_elem((n, n), f64::NAN);
                c.inverse_minus_outer_into(alpha, bv, 0.75, &mut out).unwrap();
                let scale = want.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                let err = (&out - &want).iter().fold(0.0f64, |m, v| m.max(v.abs())) / scale;
                assert!(err < 1e-12, "n = {n}, alpha = {alpha}: {err:e}");
            }
        }
        let mut wrong = Array2::zeros((n, n));
        let short = Array2::zeros((n - 1, 2));
        assert!(matches!(
            c.inverse_minus_outer_into(1.0, short.view(), 1.0, &mut wrong),
            Err(Error::Shape { .. })
        ));
    }
}

/// The upper-triangle form of `alpha A^-1 - beta B B^T` writes what the full form does
/// on and above the diagonal (to rounding; exactly below the kernels' limit), either
/// side of the threshold, and refuses a column-major buffer.
#[test]
fn the_upper_triangle_of_the_inverse_minus_outer_product() {
    use ndarray::ShapeBuilder;
    for n in [40, small_limit(), small_limit() + 1] {
        let a = spd(n, 0.7);
        let c = Cholesky::factor(a.view(), "a").unwrap();
        let b = Array2::from_shape_fn((n, 5), |(i, j)| ((i * 5 + j) as f64 * 0.13).sin());
        let mut full = Array2::zeros((n, n));
        c.inverse_minus_outer_into(2.0, b.view(), 0.5, &mut full).unwrap();
        let mut upper = Array2::from_elem((n, n), f64::NAN);
        c.inverse_minus_outer_upper_into(2.0, b.view(), 0.5, &mut upper).unwrap();
        let scale = full.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let err = full
            .indexed_iter()
            .filter(|((i, j), _)| j >= i)
            .map(|((i, j), v)| (upper[[i, j]] - v).abs() / scale)
            .fold(0.0f64, |m, e| if e.is_nan() { f64::INFINITY } else { m.max(e) });
        assert!(err < 1e-14, "n = {n}: {err:e}");
        let mut column_major = Array2::zeros((n, n).f());
        assert!(matches!(
            c.inverse_minus_outer_upper_into(2.0, b.view(), 0.5, &mut column_major),
            Err(Error::Shape { .. })
        ));
    }
}

/// The symmetric path reads one triangle: the upper one of a row-major matrix, the lower
/// one of a column-major one; NaN in the other changes nothing.
#[test]
fn the_symmetric_path_reads_one_triangle() {
    use ndarray::ShapeBuilder;
    for n in [6, 130, small_limit() + 1] {
        let a = spd(n, 0.9);
        let want = Cholesky::factor(a.view(), "a").unwrap().lower();
        let mut row_major = a.clone();
        let mut col_major = Array2::zeros((n, n).f());
        col_major.assign(&a);
        for i in 0..n {
            for j in 0..i {
                row_major[[i, j]] = f64::NAN;
                col_major[[j, i]] = f64::NAN;
            }
        }
        for m in [&row_major, &col_major] {
            let mut c = Cholesky::empty();
            c.refactor_symmetric(m.view(), 0.0, "a").unwrap();
            assert_eq!(c.lower(), want, "n = {n}");
        }
        // a strided view of a row-major matrix reads its upper triangle too
        let wide = Array2::from_shape_fn((n, 2 * n), |(i, j)| {
            if j % 2 == 0 {
                row_major[[i, j / 2]]
            } else {
                f64::NAN
            }
        });
        let mut c = Cholesky::empty();
        c.refactor_symmetric(wide.slice(ndarray::s![.., ..;2]), 0.0, "a").unwrap();
        assert_eq!(c.lower(), want, "n = {n}, strided");
    }
}
