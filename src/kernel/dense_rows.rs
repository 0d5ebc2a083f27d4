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
    mut gram: Option<&mut Array2<f64>>,
) {
    let n = x.nrows();
    let xt = transposed(x);
    let r2s = r2.as_slice_memory_order_mut().expect("a contiguous distance buffer");
    let gs = gram.as_deref_mut().map(|g| g.as_slice_memory_order_mut().expect("contiguous Gram"));
    distance_rows_dispatched(&xt, n, r2s, gs);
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
fn distance_rows_dispatched(xt: &[f64], n: usize, r2: &mut [f64], gram: Option<&mut [f64]>) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        #[target_feature(enable = "avx2")]
        unsafe fn avx2(xt: &[f64], n: usize, r2: &mut [f64], gram: Option<&mut [f64]>) {
            distance_rows(xt, n, r2, gram)
        }
        // SAFETY: the required CPU feature was detected at run time.
        return unsafe { avx2(xt, n, r2, gram) };
    }
    distance_rows(xt, n, r2, gram)
}

/// The rows of [`fill_sq_dists_direct`] from the transposed points `xt` (q x n).
#[inline(always)]
fn distance_rows(xt: &[f64], n: usize, r2: &mut [f64], gram: Option<&mut [f64]>) {
    if xt.len() < n || n == 0 {
        // No coordinates (q = 0): every distance and inner product is zero.
        r2.fill(0.0);
        if let Some(g) = gram {
            g.fill(0.0);
        }
        return;
    }
    let (first, rest) = xt.split_at(n);
    sum_over_coordinates(first, rest, r2, |xi, xj| (xi - xj) * (xi - xj));
    for (i, row) in r2.chunks_exact_mut(n).enumerate() {
        row[i] = 0.0;
    }
    if let Some(gram) = gram {
        sum_over_coordinates(first, rest, gram, |xi, xj| xi * xj);
    }
}

/// `out[i][j] = 0.0 + term(x_i1, x_j1) + term(x_i2, x_j2) + ...` over the coordinates
/// (the first column of the transposed points in `first`, the others in `rest`).
#[inline(always)]
fn sum_over_coordinates(
    first: &[f64],
    rest: &[f64],
    out: &mut [f64],
    term: impl Fn(f64, f64) -> f64,
) {
    let n = first.len();
    for (i, row) in out.chunks_exact_mut(n).enumerate() {
        let xi = first[i];
        for (o, &xj) in row.iter_mut().zip(first) {
            *o = 0.0 + term(xi, xj);
        }
        for col in rest.chunks_exact(n) {
            let xi = col[i];
            for (o, &xj) in row.iter_mut().zip(col) {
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
/// was filled from (all n x n, symmetric), and the points.
pub(super) struct ChainInputs<'a> {
    /// dL/dK.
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
/// second buffer when given). Each row of `h` lives only in a row of scratch while its
/// sums are taken (no n x n buffer is written).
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
    let mut sums = ChainSums::default();
    let (gs, es, rs) = (slice(&g), slice(&e), slice(&r2));
    let gram = gram.as_ref().map(slice);
    // n ones (a row sum is the dot product with them), then the row of h.
    let mut scratch = vec![1.0; 2 * n];
    let (ones, hs) = scratch.split_at_mut(n);
    let rows = ChainRows { g: gs, e: es, r2: rs, gram, xt: xt.as_deref(), ones, n };
    #[cfg(target_arch = "x86_64")]
    if avx2 && has_avx2() {
        #[target_feature(enable = "avx2")]
        unsafe fn chain_body_avx2(
            rows: &ChainRows<'_>,
            hi: &mut [f64],
            dx: Option<(&mut Array2<f64>, Option<&mut Array2<f64>>)>,
            sums: &mut ChainSums,
        ) {
            chain_body::<true>(rows, hi, dx, sums)
        }
        // SAFETY: the required CPU feature was detected at run time.
        unsafe { chain_body_avx2(&rows, hs, dx, &mut sums) };
        return sums;
    }
    chain_body::<false>(&rows, hs, dx, &mut sums);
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

/// The loop of [`chain_rows`] (`AVX` only in its AVX2 build): row i of h into `hi` (n
/// entries of scratch), then its sums.
#[inline(always)]
fn chain_body<const AVX: bool>(
    m: &ChainRows<'_>,
    hi: &mut [f64],
    mut dx: Option<(&mut Array2<f64>, Option<&mut Array2<f64>>)>,
    sums: &mut ChainSums,
) {
    let n = m.n;
    for i in 0..n {
        let row = i * n..(i + 1) * n;
        let gi = &m.g[row.clone()];
        for ((h, &g), &e) in hi.iter_mut().zip(gi).zip(&m.e[row.clone()]) {
            *h = g * e;
        }
        sums.h_r2 += dot::<AVX>(hi, &m.r2[row.clone()]);
        let rowsum = dot::<AVX>(hi, m.ones);
        sums.h += rowsum;
        sums.trace_g += gi[i];
        if let Some(gm) = m.gram {
            sums.g_gram += dot::<AVX>(gi, &gm[row.clone()]);
        }
        let (Some((dxm, lin)), Some(xt)) = (dx.as_mut(), m.xt) else { continue };
        for (k, col) in xt.chunks_exact(n).enumerate() {
            dxm[[i, k]] = rowsum * col[i] - dot::<AVX>(hi, col);
            if let Some(lin) = lin.as_deref_mut() {
                lin[[i, k]] = dot::<AVX>(gi, col);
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
}
