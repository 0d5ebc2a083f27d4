//! Tests of the row loops: the grouped chain rule against row by row, and each
//! vectorised build (AVX2 + FMA, AVX-512) against the portable one.

use super::*;

/// The chain rule of `n` rows by [`backprop_rows`], called on `blocks` of rows at a
/// time: `(dx, col_h, col_hr2, col_ggram, htx, gtx)`.
fn chain_rule(
    (g, e, x, zt): (&[f64], &[f64], &[f64], &[f64]),
    (m, q): (usize, usize),
    blocks: usize,
) -> Vec<Vec<f64>> {
    let n = x.len() / q;
    let mut sums = CrossSums::new(m, q);
    let mut dx = vec![0.0; n * q];
    let mut r0 = 0;
    while r0 < n {
        let r1 = (r0 + blocks).min(n);
        let (gb, eb) = (&g[r0 * m..r1 * m], &e[r0 * m..r1 * m]);
        let (xb, dxb) = (&x[r0 * q..r1 * q], &mut dx[r0 * q..r1 * q]);
        backprop_rows(gb, eb, xb, zt, true, (-0.7, 0.4), &mut sums, dxb);
        r0 = r1;
    }
    let CrossSums { col_h, col_hr2, col_ggram, htx, gtx, .. } = sums;
    vec![dx, col_h, col_hr2, col_ggram, htx, gtx]
}

#[test]
fn grouped_rows_are_bitwise_the_row_by_row_chain_rule() {
    // 11 rows: two groups of four and three single rows; m = 13 covers the eight-wide
    // loops and their remainder.
    let (n, m, q) = (11, 13, 3);
    let f = |len: usize, a: f64| (0..len).map(|i| (i as f64 * a).sin()).collect::<Vec<_>>();
    let (g, e, x, zt) = (f(n * m, 0.37), f(n * m, 0.91), f(n * q, 0.61), f(q * m, 1.3));
    let args = (&g[..], &e[..], &x[..], &zt[..]);
    let one_by_one = chain_rule(args, (m, q), 1);
    let grouped = chain_rule(args, (m, q), n);
    assert_eq!(grouped, one_by_one);
    assert!(grouped.iter().all(|v| v.iter().all(|x| x.is_finite() && *x != 0.0)));
}

/// The portable body (what a machine without AVX2 and FMA runs) against the
/// dispatched path, on sizes with row and column remainders.
#[test]
fn the_portable_chain_rule_agrees_with_the_dispatched_one() {
    for (n, m, q) in [(11, 13, 3), (9, 5, 2), (7, 16, 1), (4, 8, 3)] {
        let f = |len: usize, a: f64| (0..len).map(|i| (i as f64 * a).sin()).collect::<Vec<_>>();
        let (g, e, x, zt) = (f(n * m, 0.37), f(n * m, 0.91), f(n * q, 0.61), f(q * m, 1.3));
        let run = |portable: bool| {
            let mut sums = CrossSums::new(m, q);
            let mut dx = vec![0.0; n * q];
            let c = (-0.7, 0.4);
            if portable {
                backprop_rows_body::<false, false>(&g, &e, &x, &zt, true, c, &mut sums, &mut dx);
            } else {
                backprop_rows(&g, &e, &x, &zt, true, c, &mut sums, &mut dx);
            }
            let CrossSums { col_h, col_hr2, col_ggram, htx, gtx, .. } = sums;
            [dx, col_h, col_hr2, col_ggram, htx, gtx].concat()
        };
        let (a, b) = (run(true), run(false));
        for (u, v) in a.iter().zip(&b) {
            assert!((u - v).abs() <= 1e-12 * (1.0 + v.abs()), "({n}, {m}, {q}): {u} vs {v}");
        }
    }
}

/// `n` values of a smooth, sign-changing sequence (no two rows alike).
fn seq(len: usize, a: f64) -> Vec<f64> {
    (0..len).map(|i| (i as f64 * a).sin()).collect()
}

/// A kernel with a linear part (what the dynamics kernel is) and one without.
struct Lin;
impl RowKernel for Lin {
    const LINEAR: bool = true;
    fn half_neg_width(&self) -> f64 {
        -0.35
    }
    fn value(&self, e: f64, gram: f64) -> f64 {
        1.3 * e + 0.2 * gram
    }
}
struct Rbf;
impl RowKernel for Rbf {
    const LINEAR: bool = false;
    fn half_neg_width(&self) -> f64 {
        -0.8
    }
    fn value(&self, e: f64, _gram: f64) -> f64 {
        e
    }
}

/// `|u - v| <= tol (1 + |v|)` entry by entry (the values here are of order 1).
fn assert_close(a: &[f64], b: &[f64], tol: f64, what: &str) {
    assert_eq!(a.len(), b.len(), "{what}");
    for (u, v) in a.iter().zip(b) {
        assert!((u - v).abs() <= tol * (1.0 + v.abs()), "{what}: {u} vs {v}");
    }
}

/// `(k, e)` of n x m rows by the portable, AVX2 and AVX-512 fills.
fn fills<K: RowKernel>(kernel: &K, (n, m, q): (usize, usize, usize)) -> [Vec<f64>; 3] {
    let (x, zt) = (seq(n * q, 0.61), seq(q * m, 1.3));
    let run = |level: u8| {
        let (mut k, mut e, mut scratch) = (vec![0.0; n * m], vec![0.0; n * m], vec![0.0; 2 * m]);
        let args = (&x[..], &zt[..]);
        match level {
            0 => fill_rows_body::<K, false, false>(
                kernel,
                args.0,
                args.1,
                &mut k,
                &mut e,
                &mut scratch,
            ),
            // SAFETY: called only after the features were detected (below).
            1 => unsafe { fill_rows_avx2(kernel, args.0, args.1, &mut k, &mut e, &mut scratch) },
            _ => unsafe { fill_rows_avx512(kernel, args.0, args.1, &mut k, &mut e, &mut scratch) },
        }
        [k, e].concat()
    };
    let wide = has_avx512();
    [run(0), if wide { run(1) } else { run(0) }, if wide { run(2) } else { run(0) }]
}

/// The AVX-512 fill against the portable and AVX2 ones: the squared distances are summed
/// in the same order but with FMA (not in the portable build), and the AVX-512 `exp`
/// evaluates the same polynomial by another scheme, so they agree to rounding (a few
/// ulp of the kernel values, far inside 1e-13), not bitwise.
#[test]
fn the_avx512_fill_agrees_with_the_portable_and_avx2_ones() {
    if !has_avx512() {
        eprintln!("no AVX-512 on this processor: the AVX-512 fill is not exercised");
        return;
    }
    for dims in [(5, 13, 3), (3, 8, 2), (4, 16, 1), (2, 101, 3), (3, 7, 0)] {
        let [portable, avx2, avx512] = fills(&Lin, dims);
        assert_close(&avx512, &portable, 1e-13, &format!("linear {dims:?} vs portable"));
        assert_close(&avx512, &avx2, 1e-13, &format!("linear {dims:?} vs AVX2"));
        let [portable, _, avx512] = fills(&Rbf, dims);
        assert_close(&avx512, &portable, 1e-13, &format!("RBF {dims:?}"));
        assert!(dims.2 == 0 || avx512.iter().any(|&v| v != 0.0 && v != 1.0));
    }
}

/// The chain rule by one build: `[dx, col_h, col_hr2, col_ggram, htx, gtx]`.
fn chain_rule_by(level: u8, linear: bool, (n, m, q): (usize, usize, usize)) -> Vec<Vec<f64>> {
    let (g, e, x, zt) = (seq(n * m, 0.37), seq(n * m, 0.91), seq(n * q, 0.61), seq(q * m, 1.3));
    let mut sums = CrossSums::new(m, q);
    let mut dx = vec![0.0; n * q];
    let c = (-0.7, 0.4);
    let (s, d) = (&mut sums, &mut dx[..]);
    match level {
        0 => backprop_rows_body::<false, false>(&g, &e, &x, &zt, linear, c, s, d),
        // SAFETY: called only after the features were detected (by the caller).
        1 => unsafe { backprop_rows_avx2(&g, &e, &x, &zt, linear, c, s, d) },
        _ => unsafe { backprop_rows_avx512(&g, &e, &x, &zt, linear, c, s, d) },
    }
    let CrossSums { col_h, col_hr2, col_ggram, htx, gtx, .. } = sums;
    vec![dx, col_h, col_hr2, col_ggram, htx, gtx]
}

/// The AVX-512 chain rule against the AVX2 one: the column sums and `htx`, `gtx` take
/// the same operations in the same order (bitwise equal); `dx` holds dot products of m
/// terms summed in sixteen partial sums instead of eight (rounding only: about m eps
/// times the sum of the terms' magnitudes, below 1e-13 here). Against the portable build
/// (no FMA) every output agrees to rounding.
#[test]
fn the_avx512_chain_rule_agrees_with_the_avx2_and_portable_ones() {
    if !has_avx512() {
        eprintln!("no AVX-512 on this processor: the AVX-512 chain rule is not exercised");
        return;
    }
    for linear in [true, false] {
        for dims in [(11, 13, 3), (9, 5, 2), (7, 16, 1), (4, 8, 3), (6, 100, 3), (5, 33, 2)] {
            let wide = chain_rule_by(2, linear, dims);
            let avx2 = chain_rule_by(1, linear, dims);
            let portable = chain_rule_by(0, linear, dims);
            assert_eq!(wide[1..], avx2[1..], "{dims:?} linear {linear}: column sums");
            assert_close(&wide[0], &avx2[0], 1e-13, &format!("{dims:?} {linear}: dx vs AVX2"));
            assert_close(&wide.concat(), &portable.concat(), 1e-13, &format!("{dims:?} {linear}"));
            assert!(wide[0].iter().all(|v| v.is_finite() && *v != 0.0));
        }
    }
}

/// The eight-wide dot-axpy against a scalar loop of the same FMAs, for every length
/// 0..=40 (the 16-wide loop, the eight-wide step, the masked tail): `out` bitwise, the
/// dot products to rounding.
#[test]
fn the_avx512_dot_axpy_matches_a_scalar_loop() {
    if !has_avx512() {
        eprintln!("no AVX-512 on this processor: the AVX-512 dot-axpy is not exercised");
        return;
    }
    for n in 0..=40 {
        let (a0, a1, b, o) = (seq(n, 0.37), seq(n, 0.53), seq(n, 0.91), seq(n, 0.29));
        let s = [0.7, -1.1];
        let (mut want, mut out) = (o.clone(), o.clone());
        let mut acc = [0.0; 2];
        for j in 0..n {
            for (r, a) in [&a0, &a1].into_iter().enumerate() {
                acc[r] = a[j].mul_add(b[j], acc[r]);
                want[j] = a[j].mul_add(s[r], want[j]);
            }
        }
        // SAFETY: avx512f was detected; every slice has length n.
        let got = unsafe { dot_axpy_rows_avx512([&a0[..], &a1[..]], &b, s, &mut out) };
        assert_eq!(out, want, "length {n}");
        let mags: f64 = (0..n).map(|j| (a0[j] * b[j]).abs() + (a1[j] * b[j]).abs()).sum();
        for r in 0..2 {
            assert!((got[r] - acc[r]).abs() <= 1e-15 * (1.0 + mags), "length {n}: {got:?} {acc:?}");
        }
    }
}
