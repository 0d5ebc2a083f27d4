//! The row loops of the dense (n x n) kernel matrices: the latent points' squared
//! distances and inner products, and the chain rule through the two kernels, each in one
//! pass over the rows.
//!
//! The chain rule once took one pass per quantity (`h = g o e` with the contraction
//! against the distances, the Gram contraction, the row sums, and products with inner
//! size q), each streaming the n x n matrices through memory. Here a row stays in L1
//! while every sum that needs it is taken, and the q products become q dot products
//! with the transposed points (eight partial sums each). The loops are dispatched at run
//! time to an AVX2 build where the processor has one.

use ndarray::{Array2, ArrayView2};

use super::Triangle;

/// Column m of the n x q points `x`, as `xt[m * n..(m + 1) * n]`.
fn transposed(x: ArrayView2<'_, f64>) -> Vec<f64> {
    let n = x.nrows();
    let mut xt = vec![0.0; x.len()];
    for ((i, m), &v) in x.indexed_iter() {
        xt[m * n + i] = v;
    }
    xt
}

/// Pairwise squared distances of the rows of `x` (n x q) into `r2` (n x n), and with
/// `gram` their inner products, each entry computed directly from the coordinates. For
/// the few latent dimensions of the likelihood this is several times faster than
/// deriving both from a matrix product with inner size q. Each output row is written
/// contiguously from a transposed copy of `x`. Every sum starts from `0.0 +` its first
/// term and adds the coordinates in order, as a scalar loop does (no FMA: the results
/// are the scalar ones bit for bit); entries (i, j) and (j, i) are the same sums, so both
/// matrices come out exactly symmetric and their memory order does not matter.
pub(crate) fn fill_sq_dists_direct(
    x: ArrayView2<'_, f64>,
    r2: &mut Array2<f64>,
    gram: Option<&mut Array2<f64>>,
) {
    fill_sq_dists_direct_in(Triangle::Full, x, r2, gram);
}

/// [`fill_sq_dists_direct`] of the entries `tri` names (the upper triangle alone only
/// where every buffer is row-major: else all of them).
pub(crate) fn fill_sq_dists_direct_in(
    tri: Triangle,
    x: ArrayView2<'_, f64>,
    r2: &mut Array2<f64>,
    mut gram: Option<&mut Array2<f64>>,
) {
    let n = x.nrows();
    let xt = transposed(x);
    let upper = tri == Triangle::Upper
        && r2.is_standard_layout()
        && gram.as_deref().is_none_or(|g| g.is_standard_layout());
    let r2s = r2.as_slice_memory_order_mut().expect("a contiguous distance buffer");
    let gs = gram.as_deref_mut().map(|g| g.as_slice_memory_order_mut().expect("contiguous Gram"));
    distance_rows_dispatched(&xt, n, r2s, gs, upper);
    // The Gram matrix's diagonal as `ArrayView1::dot` sums it (the kernels' other self
    // inner products are summed so).
    if let Some(g) = gram {
        for (i, xi) in x.rows().into_iter().enumerate() {
            g[[i, i]] = xi.dot(&xi);
        }
    }
}

/// [`distance_rows`] from its AVX2 build when the processor has one (the same code: the
/// build only widens the compiler's vectors).
fn distance_rows_dispatched(
    xt: &[f64],
    n: usize,
    r2: &mut [f64],
    gram: Option<&mut [f64]>,
    upper: bool,
) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        #[target_feature(enable = "avx2")]
        unsafe fn avx2(xt: &[f64], n: usize, r2: &mut [f64], g: Option<&mut [f64]>, up: bool) {
            distance_rows(xt, n, r2, g, up)
        }
        // SAFETY: the required CPU feature was detected at run time.
        return unsafe { avx2(xt, n, r2, gram, upper) };
    }
    distance_rows(xt, n, r2, gram, upper)
}

/// The rows of [`fill_sq_dists_direct`] from the transposed points `xt` (q x n), each
/// from its diagonal on with `upper`.
#[inline(always)]
fn distance_rows(xt: &[f64], n: usize, r2: &mut [f64], gram: Option<&mut [f64]>, upper: bool) {
    if xt.len() < n || n == 0 {
        // No coordinates (q = 0): every distance and inner product is zero.
        r2.fill(0.0);
        if let Some(g) = gram {
            g.fill(0.0);
        }
        return;
    }
    let (first, rest) = xt.split_at(n);
    sum_over_coordinates(first, rest, r2, upper, |xi, xj| (xi - xj) * (xi - xj));
    for (i, row) in r2.chunks_exact_mut(n).enumerate() {
        row[i] = 0.0;
    }
    if let Some(gram) = gram {
        sum_over_coordinates(first, rest, gram, upper, |xi, xj| xi * xj);
    }
}

/// `out[i][j] = 0.0 + term(x_i1, x_j1) + term(x_i2, x_j2) + ...` over the coordinates
/// (the first column of the transposed points in `first`, the others in `rest`), for
/// j >= i only with `upper`.
#[inline(always)]
fn sum_over_coordinates(
    first: &[f64],
    rest: &[f64],
    out: &mut [f64],
    upper: bool,
    term: impl Fn(f64, f64) -> f64,
) {
    let n = first.len();
    for (i, row) in out.chunks_exact_mut(n).enumerate() {
        let j0 = if upper { i } else { 0 };
        let row = &mut row[j0..];
        let xi = first[i];
        for (o, &xj) in row.iter_mut().zip(&first[j0..]) {
            *o = 0.0 + term(xi, xj);
        }
        for col in rest.chunks_exact(n) {
            let xi = col[i];
            for (o, &xj) in row.iter_mut().zip(&col[j0..]) {
                *o += term(xi, xj);
            }
        }
    }
}

/// `sum_j a_j b_j` in eight partial sums (two vectors of four with `AVX`, which only an
/// AVX2 build may instantiate), added pairwise: it differs from a sequential sum only
/// by rounding.
#[inline(always)]
fn dot<const AVX: bool>(a: &[f64], b: &[f64]) -> f64 {
    debug_assert!(!AVX || has_avx2(), "the AVX2 build of a pass ran without AVX2");
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let tail: f64 = ca.remainder().iter().zip(cb.remainder()).map(|(x, y)| x * y).sum();
    #[cfg(target_arch = "x86_64")]
    if AVX {
        use std::arch::x86_64::*;
        // SAFETY: `AVX` is true only in builds with AVX2 enabled (see `chain_rows`); every
        // load reads 4 values inside a chunk of 8.
        unsafe {
            let (mut s0, mut s1) = (_mm256_setzero_pd(), _mm256_setzero_pd());
            for (x, y) in ca.zip(cb) {
                let (px, py) = (x.as_ptr(), y.as_ptr());
                s0 = _mm256_add_pd(s0, _mm256_mul_pd(_mm256_loadu_pd(px), _mm256_loadu_pd(py)));
                s1 = _mm256_add_pd(
                    s1,
                    _mm256_mul_pd(_mm256_loadu_pd(px.add(4)), _mm256_loadu_pd(py.add(4))),
                );
            }
            let mut v = [0.0; 4];
            _mm256_storeu_pd(v.as_mut_ptr(), _mm256_add_pd(s0, s1));
            return ((v[0] + v[1]) + (v[2] + v[3])) + tail;
        }
    }
    let mut acc = [0.0; 8];
    for (x, y) in ca.zip(cb) {
        for k in 0..8 {
            acc[k] += x[k] * y[k];
        }
    }
    let v: [f64; 4] = std::array::from_fn(|k| acc[k] + acc[k + 4]);
    ((v[0] + v[1]) + (v[2] + v[3])) + tail
}

/// The sums of the chain rule through a dense kernel matrix, from one pass over the rows
/// of `g` = dL/dK (n x n) and the matrices the kernel was filled from.
#[derive(Debug, Default)]
pub(super) struct ChainSums {
    /// `sum_ij h_ij r2_ij` with `h = g o e`.
    pub(super) h_r2: f64,
    /// `sum_ij h_ij`.
    pub(super) h: f64,
    /// `sum_ij g_ij gram_ij` (with a Gram matrix only).
    pub(super) g_gram: f64,
    /// `sum_i g_ii`.
    pub(super) trace_g: f64,
}

/// What one chain-rule pass ([`chain_rows`]) reads: dL/dK and the matrices the kernel
/// was filled from (all n x n, symmetric; only their upper triangles, entries (i, j) with
/// j >= i, are read), and the points.
pub(super) struct ChainInputs<'a> {
    /// dL/dK (row-major: a column-major one is copied first).
    pub(super) g: &'a Array2<f64>,
    /// The unit RBF factor exp(-width/2 r2).
    pub(super) e: &'a Array2<f64>,
    /// The squared distances.
    pub(super) r2: &'a Array2<f64>,
    /// The Gram matrix, for a kernel with a linear part.
    pub(super) gram: Option<&'a Array2<f64>>,
    /// The points (n x q).
    pub(super) x: ArrayView2<'a, f64>,
}

/// The chain-rule pass described at [`ChainInputs`]: the sums of `h = g o e`, and with
/// `dx` the latent contractions `rowsum(h)_i x_i - (h X)_i` (and `(g X)_i` into the
/// second buffer when given). The matrices being symmetric, each row is read from its
/// diagonal on (half the memory traffic of whole rows): its entries serve row i's sums
/// and, through column accumulators of n entries, the rows below (entry (i, j) is also
/// (j, i)). Each row of `h` lives only in a row of scratch while its sums are taken (no
/// n x n buffer is written).
pub(super) fn chain_rows(
    inp: &ChainInputs<'_>,
    dx: Option<(&mut Array2<f64>, Option<&mut Array2<f64>>)>,
) -> ChainSums {
    chain_rows_on(inp, dx, true)
}

/// Whether this processor runs the AVX2 builds of the passes.
fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    return std::is_x86_feature_detected!("avx2");
    #[cfg(not(target_arch = "x86_64"))]
    false
}

/// [`chain_rows`], on its AVX2 build only when `avx2` and the processor has one (the
/// tests compare both builds).
fn chain_rows_on(
    inp: &ChainInputs<'_>,
    dx: Option<(&mut Array2<f64>, Option<&mut Array2<f64>>)>,
    avx2: bool,
) -> ChainSums {
    let n = inp.g.nrows();
    let (g, e, r2) =
        (inp.g.as_standard_layout(), inp.e.as_standard_layout(), inp.r2.as_standard_layout());
    let gram = inp.gram.map(|m| m.as_standard_layout());
    let xt = dx.is_some().then(|| transposed(inp.x));
    let q = inp.x.ncols();
    let mut sums = ChainSums::default();
    let (gs, es, rs) = (slice(&g), slice(&e), slice(&r2));
    let gram = gram.as_ref().map(slice);
    // n ones (a row sum is the dot product with them), the row of h, and the column
    // accumulators (n each: the row sums, q of `h X`, q of `g X`), zeroed.
    let mut scratch = vec![0.0; (3 + 2 * q) * n];
    let (ones, rest) = scratch.split_at_mut(n);
    ones.fill(1.0);
    let (hs, acc) = rest.split_at_mut(n);
    let rows = ChainRows { g: gs, e: es, r2: rs, gram, xt: xt.as_deref(), ones, n };
    #[cfg(target_arch = "x86_64")]
    if avx2 && has_avx2() {
        #[target_feature(enable = "avx2")]
        unsafe fn chain_body_avx2(
            rows: &ChainRows<'_>,
            hi: &mut [f64],
            acc: &mut [f64],
            dx: Option<(&mut Array2<f64>, Option<&mut Array2<f64>>)>,
            sums: &mut ChainSums,
        ) {
            chain_body::<true>(rows, hi, acc, dx, sums)
        }
        // SAFETY: the required CPU feature was detected at run time.
        unsafe { chain_body_avx2(&rows, hs, acc, dx, &mut sums) };
        return sums;
    }
    chain_body::<false>(&rows, hs, acc, dx, &mut sums);
    sums
}

/// The row-major slices [`chain_rows`] passes to its loop.
struct ChainRows<'a> {
    g: &'a [f64],
    e: &'a [f64],
    r2: &'a [f64],
    gram: Option<&'a [f64]>,
    /// The transposed points (q x n), when the latent contractions are wanted.
    xt: Option<&'a [f64]>,
    /// n ones: a row sum is the dot product with them (`1.0 * h` is exact).
    ones: &'a [f64],
    n: usize,
}

/// `sum_{j >= 0} 2 s_j` of a row's products from its diagonal on, as the whole symmetric
/// row and column would give: twice the sum less the diagonal's product once.
#[inline(always)]
fn both_halves(from_diagonal: f64, diagonal: f64) -> f64 {
    2.0 * from_diagonal - diagonal
}

/// `acc[j] += a v[j]` (the column accumulators of the rows below).
#[inline(always)]
fn axpy(a: f64, v: &[f64], acc: &mut [f64]) {
    acc.iter_mut().zip(v).for_each(|(c, &v)| *c += a * v);
}

/// The loop of [`chain_rows`] (`AVX` only in its AVX2 build): row i of h from its
/// diagonal on into `hi`, its sums, and its contributions (as column i) to the rows
/// below in `acc` (zeroed, (1 + 2q) n entries: the row sums, `h X` and `g X`).
#[inline(always)]
fn chain_body<const AVX: bool>(
    m: &ChainRows<'_>,
    hi: &mut [f64],
    acc: &mut [f64],
    mut dx: Option<(&mut Array2<f64>, Option<&mut Array2<f64>>)>,
    sums: &mut ChainSums,
) {
    let n = m.n;
    let (acc_rowsum, acc) = acc.split_at_mut(n);
    let (acc_hx, acc_gx) = acc.split_at_mut(acc.len() / 2);
    for i in 0..n {
        let row = i * n + i..(i + 1) * n;
        let gi = &m.g[row.clone()];
        let hi = &mut hi[i..];
        for ((h, &g), &e) in hi.iter_mut().zip(gi).zip(&m.e[row.clone()]) {
            *h = g * e;
        }
        let r2 = &m.r2[row.clone()];
        sums.h_r2 += both_halves(dot::<AVX>(hi, r2), hi[0] * r2[0]);
        let upper_sum = dot::<AVX>(hi, &m.ones[i..]);
        sums.h += both_halves(upper_sum, hi[0]);
        sums.trace_g += gi[0];
        if let Some(gm) = m.gram {
            let gm = &gm[row.clone()];
            sums.g_gram += both_halves(dot::<AVX>(gi, gm), gi[0] * gm[0]);
        }
        let (Some((dxm, lin)), Some(xt)) = (dx.as_mut(), m.xt) else { continue };
        // Row i's sum over the whole row: its part from the diagonal on, and columns
        // j < i from rows j above (entry (j, i)).
        let rowsum = upper_sum + acc_rowsum[i];
        axpy(1.0, &hi[1..], &mut acc_rowsum[i + 1..]);
        for (k, col) in xt.chunks_exact(n).enumerate() {
            let (xik, col) = (col[i], &col[i..]);
            let hx = dot::<AVX>(hi, col) + acc_hx[k * n + i];
            dxm[[i, k]] = rowsum * xik - hx;
            axpy(xik, &hi[1..], &mut acc_hx[k * n + i + 1..(k + 1) * n]);
            if let Some(lin) = lin.as_deref_mut() {
                lin[[i, k]] = dot::<AVX>(gi, col) + acc_gx[k * n + i];
                axpy(xik, &gi[1..], &mut acc_gx[k * n + i + 1..(k + 1) * n]);
            }
        }
    }
}

/// The contiguous row-major memory of a standard-layout matrix.
fn slice<'a>(a: &'a ndarray::CowArray<'_, f64, ndarray::Ix2>) -> &'a [f64] {
    a.as_slice().expect("standard layout")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The AVX2 build of the chain-rule pass gives the portable build's results bit for
    /// bit (the same products and sums in the same order), on a size with full chunks of
    /// eight and a remainder.
    #[test]
    fn the_avx2_chain_pass_is_the_portable_one_exactly() {
        let (n, q) = (37, 3);
        let sym = |f: fn(usize, usize) -> f64| {
            Array2::from_shape_fn((n, n), |(i, j)| f(i.min(j), i.max(j)))
        };
        let g = sym(|i, j| ((i * 7 + j * 3) as f64 * 0.37).sin());
        let e = sym(|i, j| (-((i as f64) - (j as f64)).powi(2) * 0.01).exp());
        let r2 = sym(|i, j| ((i as f64) - (j as f64)).powi(2) * 0.02);
        let gram = sym(|i, j| ((i + j) as f64 * 0.11).cos());
        let x = Array2::from_shape_fn((n, q), |(i, k)| ((i * (k + 2)) as f64 * 0.29).sin());
        let inp = ChainInputs { g: &g, e: &e, r2: &r2, gram: Some(&gram), x: x.view() };
        let run = |avx2| {
            let (mut dx, mut lin) = (Array2::zeros((n, q)), Array2::zeros((n, q)));
            let s = chain_rows_on(&inp, Some((&mut dx, Some(&mut lin))), avx2);
            ([s.h_r2, s.h, s.g_gram, s.trace_g], dx, lin)
        };
        let (portable, fast) = (run(false), run(true));
        assert_eq!(portable.0.map(f64::to_bits), fast.0.map(f64::to_bits));
        assert_eq!((&portable.1, &portable.2), (&fast.1, &fast.2));
        // and the sums are those of the formula (to rounding)
        let h = &g * &e;
        assert!((portable.0[0] - (&h * &r2).sum()).abs() < 1e-10 * (&h * &r2).sum().abs().max(1.0));
        assert!((portable.0[1] - h.sum()).abs() < 1e-10 * h.sum().abs().max(1.0));
    }

    /// The pass reads only the upper triangles (NaN below the diagonals changes nothing,
    /// bit for bit), and gives the sums and contractions of the whole symmetric matrices.
    #[test]
    fn the_chain_pass_reads_one_triangle_and_gives_the_whole_sums() {
        let (n, q) = (45, 3);
        let sym = |f: fn(usize, usize) -> f64| {
            Array2::from_shape_fn((n, n), |(i, j)| f(i.min(j), i.max(j)))
        };
        let g = sym(|i, j| ((i * 5 + j * 3) as f64 * 0.41).cos());
        let e = sym(|i, j| (-((i as f64) - (j as f64)).powi(2) * 0.02).exp());
        let r2 = sym(|i, j| ((i as f64) - (j as f64)).powi(2) * 0.03);
        let gram = sym(|i, j| ((i * j) as f64 * 0.07).sin());
        let x = Array2::from_shape_fn((n, q), |(i, k)| ((i * (k + 3)) as f64 * 0.23).cos());
        let run = |g: &Array2<f64>, e: &Array2<f64>, r2: &Array2<f64>, gram: &Array2<f64>| {
            let inp = ChainInputs { g, e, r2, gram: Some(gram), x: x.view() };
            let (mut dx, mut lin) = (Array2::zeros((n, q)), Array2::zeros((n, q)));
            let s = chain_rows(&inp, Some((&mut dx, Some(&mut lin))));
            ([s.h_r2, s.h, s.g_gram, s.trace_g], dx, lin)
        };
        let full = run(&g, &e, &r2, &gram);
        let lower_nan = |a: &Array2<f64>| {
            let mut a = a.clone();
            a.indexed_iter_mut().filter(|((i, j), _)| j < i).for_each(|(_, v)| *v = f64::NAN);
            a
        };
        let upper = run(&lower_nan(&g), &lower_nan(&e), &lower_nan(&r2), &lower_nan(&gram));
        assert_eq!(full.0.map(f64::to_bits), upper.0.map(f64::to_bits));
        assert_eq!((&full.1, &full.2), (&upper.1, &upper.2));
        let h = &g * &e;
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs().max(1.0);
        let want = [(&h * &r2).sum(), h.sum(), (&g * &gram).sum(), g.diag().sum()];
        for (a, b) in full.0.iter().zip(want) {
            assert!(close(*a, b), "{a} vs {b}");
        }
        for i in 0..n {
            for k in 0..q {
                let dx: f64 = (0..n).map(|j| h[[i, j]] * (x[[i, k]] - x[[j, k]])).sum();
                let lin: f64 = (0..n).map(|j| g[[i, j]] * x[[j, k]]).sum();
                assert!(close(full.1[[i, k]], dx), "dx[{i}][{k}]: {} vs {dx}", full.1[[i, k]]);
                assert!(close(full.2[[i, k]], lin), "gx[{i}][{k}]: {} vs {lin}", full.2[[i, k]]);
            }
        }
    }
}
