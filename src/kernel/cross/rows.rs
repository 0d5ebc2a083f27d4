//! The row loops of the cross matrices (data rows x inducing points): the kernel and its
//! chain rule each in one pass over the n x m matrix, a row at a time.
//!
//! The separate passes they replace (distances, the exponent's argument, `exp`, the
//! kernel, then `h = g o e`, its contractions with the distances, its row and column
//! sums and two products with inner size q) each streamed the whole n x m matrices
//! through memory; at N = 10,000 and M = 100 that was about half of an evaluation. Here
//! a row of m entries stays in L1 while every quantity that needs it is accumulated, and
//! the squared distances and inner products are recomputed from the q coordinates
//! (cheaper than storing and rereading them). The loops run over the inducing points
//! with q-major inducing coordinates (`zt`, q x m), so the compiler vectorises them;
//! they are dispatched at run time to an AVX-512 build (512-bit vectors, the AVX-512
//! `exp` of [`crate::numeric::exp_in_place_sparse`]) or an AVX2 + FMA build where the
//! processor has one, else run portably.

use crate::numeric::exp_in_place;

/// Whether the processor runs the AVX-512 builds (F for the 512-bit vectors and `exp`,
/// plus the AVX2 + FMA the narrower code inside them assumes).
#[cfg(target_arch = "x86_64")]
fn has_avx512() -> bool {
    std::is_x86_feature_detected!("avx512f") && has_avx2_fma()
}

#[cfg(target_arch = "x86_64")]
fn has_avx2_fma() -> bool {
    std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
}

/// The kernel of one row, written by [`fill_rows`]: the unit RBF factor `e` (m) from
/// the squared distances `r2`, the kernel `k` (m) from `e` and the inner products
/// `gram` (only computed when [`RowKernel::LINEAR`]).
pub(crate) trait RowKernel {
    /// Whether the kernel has a linear part (needs the inner products x . z).
    const LINEAR: bool;
    /// `-1/2` times the RBF's inverse squared width.
    fn half_neg_width(&self) -> f64;
    /// `k_j` from the unit RBF factor `e_j` and the inner product `gram_j`.
    fn value(&self, e: f64, gram: f64) -> f64;
}

/// Squared distances `r2[j] = |x - z_j|^2` and, with `gram`, inner products
/// `gram[j] = x . z_j` of one row `x` (q) against the inducing points `zt` (q x m,
/// row-major, coordinate k of every point in row k), summed over the q coordinates in
/// order.
#[inline(always)]
fn distances_row<const FMA: bool>(x: &[f64], zt: &[f64], r2: &mut [f64], gram: Option<&mut [f64]>) {
    // The first coordinate initialises the sums (`d * d` equals `madd(d, d, 0)`; `x0 * z`
    // may differ from `madd(x0, z, +0)` only in the sign of a zero): zeroing a row of m
    // first was a call to `memset` per row.
    let m = r2.len();
    let Some((&x0, rest)) = x.split_first() else {
        r2.fill(0.0);
        if let Some(gram) = gram {
            gram.fill(0.0);
        }
        return;
    };
    for (o, &zv) in r2.iter_mut().zip(&zt[..m]) {
        let d = x0 - zv;
        *o = d * d;
    }
    for (k, &xk) in rest.iter().enumerate() {
        for (o, &zv) in r2.iter_mut().zip(&zt[(k + 1) * m..(k + 2) * m]) {
            let d = xk - zv;
            *o = madd::<FMA>(d, d, *o);
        }
    }
    if let Some(gram) = gram {
        for (o, &zv) in gram.iter_mut().zip(&zt[..m]) {
            *o = x0 * zv;
        }
        for (k, &xk) in rest.iter().enumerate() {
            for (o, &zv) in gram.iter_mut().zip(&zt[(k + 1) * m..(k + 2) * m]) {
                *o = madd::<FMA>(xk, zv, *o);
            }
        }
    }
}

#[inline(always)]
fn madd<const FMA: bool>(a: f64, b: f64, c: f64) -> f64 {
    if FMA {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

/// `sum_j a_j b_j`, adding `a_j s` into `out_j` on the way (the chain rule needs both
/// of every (h or g, coordinate) pair: one load of each operand serves the two). The
/// FMA build uses AVX2 intrinsics with two four-wide partial sums: written portably the
/// compiler left this loop scalar (a single running sum is a dependency chain it may
/// not reorder).
#[inline(always)]
fn dot_axpy<const FMA: bool>(a: &[f64], b: &[f64], s: f64, out: &mut [f64]) -> f64 {
    let n = a.len().min(b.len()).min(out.len());
    let (a, b, out) = (&a[..n], &b[..n], &mut out[..n]);
    #[cfg(target_arch = "x86_64")]
    if FMA {
        // SAFETY: FMA builds run only inside `#[target_feature(enable = "avx2,fma")]`
        // functions, called after the features were detected; the slices have length n.
        return unsafe { dot_axpy_rows_avx2([a], b, [s], out)[0] };
    }
    let mut acc = 0.0;
    for ((u, v), o) in a.iter().zip(b).zip(out.iter_mut()) {
        acc = madd::<FMA>(*u, *v, acc);
        *o = madd::<FMA>(*u, s, *o);
    }
    acc
}

/// Fill the n rows of a cross matrix: `k` (n x m, row-major) with the kernel and `e`
/// (n x m) with its unit RBF factor, for the rows of `x` (n x q, row-major) against
/// `zt` (q x m). `scratch` holds two rows of m.
pub(crate) fn fill_rows<K: RowKernel>(
    kernel: &K,
    x: &[f64],
    zt: &[f64],
    k: &mut [f64],
    e: &mut [f64],
    scratch: &mut [f64],
) {
    #[cfg(target_arch = "x86_64")]
    {
        if has_avx512() {
            // SAFETY: the required CPU features were detected at run time.
            unsafe { fill_rows_avx512(kernel, x, zt, k, e, scratch) };
            return;
        }
        if has_avx2_fma() {
            // SAFETY: the required CPU features were detected at run time.
            unsafe { fill_rows_avx2(kernel, x, zt, k, e, scratch) };
            return;
        }
    }
    fill_rows_body::<K, false, false>(kernel, x, zt, k, e, scratch);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
unsafe fn fill_rows_avx512<K: RowKernel>(
    kernel: &K,
    x: &[f64],
    zt: &[f64],
    k: &mut [f64],
    e: &mut [f64],
    scratch: &mut [f64],
) {
    fill_rows_body::<K, true, true>(kernel, x, zt, k, e, scratch);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn fill_rows_avx2<K: RowKernel>(
    kernel: &K,
    x: &[f64],
    zt: &[f64],
    k: &mut [f64],
    e: &mut [f64],
    scratch: &mut [f64],
) {
    fill_rows_body::<K, true, false>(kernel, x, zt, k, e, scratch);
}

#[inline(always)]
fn fill_rows_body<K: RowKernel, const FMA: bool, const W512: bool>(
    kernel: &K,
    x: &[f64],
    zt: &[f64],
    k: &mut [f64],
    e: &mut [f64],
    scratch: &mut [f64],
) {
    let m = scratch.len() / 2;
    if m == 0 {
        return;
    }
    let q = zt.len() / m;
    let (r2, gram) = scratch.split_at_mut(m);
    let half = kernel.half_neg_width();
    let rows = k.chunks_exact_mut(m).zip(e.chunks_exact_mut(m));
    for ((krow, erow), xi) in rows.zip(x.chunks_exact(q.max(1))) {
        distances_row::<FMA>(&xi[..q], zt, r2, K::LINEAR.then_some(&mut *gram));
        for (o, &d) in erow.iter_mut().zip(r2.iter()) {
            *o = half * d;
        }
        #[cfg(target_arch = "x86_64")]
        if W512 {
            // SAFETY: W512 builds run only inside `fill_rows_avx512`, called after
            // `avx512f` was detected.
            unsafe { crate::numeric::exp_in_place_avx512(erow) };
        } else {
            exp_in_place(erow);
        }
        #[cfg(not(target_arch = "x86_64"))]
        exp_in_place(erow);
        if K::LINEAR {
            for ((o, &ev), &gv) in krow.iter_mut().zip(erow.iter()).zip(gram.iter()) {
                *o = kernel.value(ev, gv);
            }
        } else {
            for (o, &ev) in krow.iter_mut().zip(erow.iter()) {
                *o = kernel.value(ev, 0.0);
            }
        }
    }
}

/// What the chain rule through a cross matrix accumulates over its rows, per inducing
/// point j (each m long; `htx` and `gtx` q x m): `col_h = sum_i h_ij`,
/// `col_hr2 = sum_i h_ij r2_ij`, `col_ggram = sum_i g_ij x_i.z_j`,
/// `htx[k] = sum_i h_ij x_ik`, `gtx[k] = sum_i g_ij x_ik`, with `g` = dL/dK and
/// `h = g o e`. The last two and `col_ggram` only for a kernel with a linear part.
#[derive(Debug, Clone)]
pub(crate) struct CrossSums {
    pub(crate) col_h: Vec<f64>,
    pub(crate) col_hr2: Vec<f64>,
    pub(crate) col_ggram: Vec<f64>,
    pub(crate) htx: Vec<f64>,
    pub(crate) gtx: Vec<f64>,
    /// Three blocks of [`GROUP`] rows of scratch (squared distances, inner products, h).
    scratch: Vec<f64>,
}

impl CrossSums {
    /// Zeroed sums for m inducing points in q dimensions.
    pub(crate) fn new(m: usize, q: usize) -> Self {
        Self {
            col_h: vec![0.0; m],
            col_hr2: vec![0.0; m],
            col_ggram: vec![0.0; m],
            htx: vec![0.0; q * m],
            gtx: vec![0.0; q * m],
            scratch: vec![0.0; 3 * GROUP * m],
        }
    }

    /// The first `rows` rows (of m) of the scratch, for the kernel's fill.
    pub(crate) fn scratch_rows(&mut self, rows: usize) -> &mut [f64] {
        let m = self.col_h.len();
        &mut self.scratch[..rows.min(3) * m]
    }

    /// Zero the sums before the first block of rows.
    pub(crate) fn reset(&mut self) {
        for v in [&mut self.col_h, &mut self.col_hr2, &mut self.col_ggram, &mut self.htx] {
            v.fill(0.0);
        }
        self.gtx.fill(0.0);
    }
}

/// One block of rows of the chain rule: for `g` (b x m) = dL/dK of these rows, `e`
/// (b x m) their unit RBF factors and `x` (b x q) their points, adds the rows' terms
/// into `sums` and writes into `dx` (b x q) the position part of dL/dx_i,
/// `c_rbf (rowsum(h)_i x_i - (h Z)_i) + c_lin (g Z)_i` (`c_lin` only with `linear`).
#[allow(clippy::too_many_arguments)]
pub(crate) fn backprop_rows(
    g: &[f64],
    e: &[f64],
    x: &[f64],
    zt: &[f64],
    linear: bool,
    (c_rbf, c_lin): (f64, f64),
    sums: &mut CrossSums,
    dx: &mut [f64],
) {
    let c = (c_rbf, c_lin);
    #[cfg(target_arch = "x86_64")]
    {
        if has_avx512() {
            // SAFETY: the required CPU features were detected at run time.
            unsafe { backprop_rows_avx512(g, e, x, zt, linear, c, sums, dx) };
            return;
        }
        if has_avx2_fma() {
            // SAFETY: the required CPU features were detected at run time.
            unsafe { backprop_rows_avx2(g, e, x, zt, linear, c, sums, dx) };
            return;
        }
    }
    backprop_rows_body::<false, false>(g, e, x, zt, linear, c, sums, dx);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
#[allow(clippy::too_many_arguments)]
unsafe fn backprop_rows_avx512(
    g: &[f64],
    e: &[f64],
    x: &[f64],
    zt: &[f64],
    linear: bool,
    c: (f64, f64),
    sums: &mut CrossSums,
    dx: &mut [f64],
) {
    backprop_rows_body::<true, true>(g, e, x, zt, linear, c, sums, dx);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[allow(clippy::too_many_arguments)]
unsafe fn backprop_rows_avx2(
    g: &[f64],
    e: &[f64],
    x: &[f64],
    zt: &[f64],
    linear: bool,
    c: (f64, f64),
    sums: &mut CrossSums,
    dx: &mut [f64],
) {
    backprop_rows_body::<true, false>(g, e, x, zt, linear, c, sums, dx);
}

/// Rows of the chain rule of a kernel with a linear part handled together: each load
/// and store of the m-long column sums (`col_h`, `col_hr2`, `htx`, `gtx`) and of the
/// inducing coordinates then serves [`GROUP`] rows instead of one. The sums are
/// accumulated in the same order as row by row, so the result is the same to the last bit.
const GROUP: usize = 4;

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn backprop_rows_body<const FMA: bool, const W512: bool>(
    g: &[f64],
    e: &[f64],
    x: &[f64],
    zt: &[f64],
    linear: bool,
    c: (f64, f64),
    sums: &mut CrossSums,
    dx: &mut [f64],
) {
    let m = sums.col_h.len();
    if m == 0 {
        return;
    }
    let q = zt.len() / m;
    let qs = q.max(1);
    let n = (g.len() / m).min(e.len() / m).min(x.len() / qs).min(dx.len() / qs);
    let mut i = 0;
    // Grouped only with the linear part (two contractions per coordinate): for the RBF
    // alone the group measured slightly slower than row by row (docs/performance.md).
    while linear && i + GROUP <= n {
        let (rm, rq) = (i * m..(i + GROUP) * m, i * qs..(i + GROUP) * qs);
        let (gb, eb, xb, dxb) = (&g[rm.clone()], &e[rm], &x[rq.clone()], &mut dx[rq]);
        backprop_group::<GROUP, FMA, W512>(gb, eb, xb, zt, linear, c, sums, dxb);
        i += GROUP;
    }
    for i in i..n {
        let (rm, rq) = (i * m..(i + 1) * m, i * qs..(i + 1) * qs);
        let (gb, eb, xb, dxb) = (&g[rm.clone()], &e[rm], &x[rq.clone()], &mut dx[rq]);
        backprop_group::<1, FMA, W512>(gb, eb, xb, zt, linear, c, sums, dxb);
    }
}

/// The chain rule of `R` consecutive rows (`g`, `e`: R x m; `x`, `dx`: R x q).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn backprop_group<const R: usize, const FMA: bool, const W512: bool>(
    g: &[f64],
    e: &[f64],
    x: &[f64],
    zt: &[f64],
    linear: bool,
    (c_rbf, c_lin): (f64, f64),
    sums: &mut CrossSums,
    dx: &mut [f64],
) {
    let m = sums.col_h.len();
    let q = zt.len() / m;
    let (r2s, rest) = sums.scratch.split_at_mut(R * m);
    let (grams, hs) = rest.split_at_mut(R * m);
    for r in 0..R {
        let gram = linear.then_some(&mut grams[r * m..][..m]);
        distances_row::<FMA>(&x[r * q..][..q], zt, &mut r2s[r * m..][..m], gram);
    }
    let gr: [&[f64]; R] = std::array::from_fn(|r| &g[r * m..][..m]);
    let er: [&[f64]; R] = std::array::from_fn(|r| &e[r * m..][..m]);
    let d2: [&[f64]; R] = std::array::from_fn(|r| &r2s[r * m..][..m]);
    {
        let (ch, chr) = (&mut sums.col_h[..m], &mut sums.col_hr2[..m]);
        let hr: [&mut [f64]; R] = {
            let mut it = hs.chunks_exact_mut(m);
            std::array::from_fn(|_| it.next().expect("R rows of scratch"))
        };
        for j in 0..m {
            let (mut c, mut cr) = (ch[j], chr[j]);
            for r in 0..R {
                let hv = gr[r][j] * er[r][j];
                hr[r][j] = hv;
                c += hv;
                cr = madd::<FMA>(hv, d2[r][j], cr);
            }
            ch[j] = c;
            chr[j] = cr;
        }
    }
    if linear {
        let cg = &mut sums.col_ggram[..m];
        for r in 0..R {
            for ((o, &gv), &kv) in cg.iter_mut().zip(gr[r]).zip(&grams[r * m..][..m]) {
                *o = madd::<FMA>(gv, kv, *o);
            }
        }
    }
    let hr: [&[f64]; R] = std::array::from_fn(|r| &hs[r * m..][..m]);
    let rowsum: [f64; R] = std::array::from_fn(|r| sum(hr[r]));
    for k in 0..q {
        let zk = &zt[k * m..(k + 1) * m];
        let xk: [f64; R] = std::array::from_fn(|r| x[r * q + k]);
        let hz = dot_axpy_rows::<R, FMA, W512>(hr, zk, xk, &mut sums.htx[k * m..(k + 1) * m]);
        let gz = if linear {
            dot_axpy_rows::<R, FMA, W512>(gr, zk, xk, &mut sums.gtx[k * m..(k + 1) * m])
        } else {
            [0.0; R]
        };
        for r in 0..R {
            let mut v = c_rbf * (rowsum[r] * xk[r] - hz[r]);
            if linear {
                v += c_lin * gz[r];
            }
            dx[r * q + k] = v;
        }
    }
}

/// [`dot_axpy`] for `R` rows `a` against one `b`, adding `a_r s_r` into `out` row after
/// row: the FMA build loads `b` and `out` once for all rows.
#[inline(always)]
fn dot_axpy_rows<const R: usize, const FMA: bool, const W512: bool>(
    a: [&[f64]; R],
    b: &[f64],
    s: [f64; R],
    out: &mut [f64],
) -> [f64; R] {
    #[cfg(target_arch = "x86_64")]
    if W512 && a.iter().all(|a| a.len() == out.len()) && b.len() == out.len() {
        // SAFETY: W512 builds run only inside `#[target_feature(enable = "avx512f,...")]`
        // functions, called after the features were detected; every slice has out's length.
        return unsafe { dot_axpy_rows_avx512(a, b, s, out) };
    }
    #[cfg(target_arch = "x86_64")]
    if FMA && a.iter().all(|a| a.len() == out.len()) && b.len() == out.len() {
        // SAFETY: FMA builds run only inside `#[target_feature(enable = "avx2,fma")]`
        // functions, called after the features were detected; every slice has out's length.
        return unsafe { dot_axpy_rows_avx2(a, b, s, out) };
    }
    std::array::from_fn(|r| dot_axpy::<FMA>(a[r], b, s[r], out))
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn dot_axpy_rows_avx2<const R: usize>(
    a: [&[f64]; R],
    b: &[f64],
    s: [f64; R],
    out: &mut [f64],
) -> [f64; R] {
    use std::arch::x86_64::{
        _mm256_add_pd, _mm256_fmadd_pd, _mm256_loadu_pd, _mm256_set1_pd, _mm256_setzero_pd,
        _mm256_storeu_pd,
    };
    let n = out.len();
    let (pb, po) = (b.as_ptr(), out.as_mut_ptr());
    let pa: [*const f64; R] = std::array::from_fn(|r| a[r].as_ptr());
    let mut lo = [_mm256_setzero_pd(); R];
    let mut hi = [_mm256_setzero_pd(); R];
    let mut i = 0;
    // SAFETY (every pointer below): i + 8 <= n bounds each four-wide access, and every
    // slice has length n (checked by the caller).
    while i + 8 <= n {
        let (b0, b1) = (_mm256_loadu_pd(pb.add(i)), _mm256_loadu_pd(pb.add(i + 4)));
        let (mut o0, mut o1) = (_mm256_loadu_pd(po.add(i)), _mm256_loadu_pd(po.add(i + 4)));
        for r in 0..R {
            let (a0, a1) = (_mm256_loadu_pd(pa[r].add(i)), _mm256_loadu_pd(pa[r].add(i + 4)));
            lo[r] = _mm256_fmadd_pd(a0, b0, lo[r]);
            hi[r] = _mm256_fmadd_pd(a1, b1, hi[r]);
            let sv = _mm256_set1_pd(s[r]);
            o0 = _mm256_fmadd_pd(a0, sv, o0);
            o1 = _mm256_fmadd_pd(a1, sv, o1);
        }
        _mm256_storeu_pd(po.add(i), o0);
        _mm256_storeu_pd(po.add(i + 4), o1);
        i += 8;
    }
    let mut acc = [0.0; R];
    for r in 0..R {
        let mut lanes = [0.0; 4];
        _mm256_storeu_pd(lanes.as_mut_ptr(), _mm256_add_pd(lo[r], hi[r]));
        acc[r] = (lanes[0] + lanes[1]) + (lanes[2] + lanes[3]);
    }
    for j in i..n {
        for r in 0..R {
            acc[r] = a[r][j].mul_add(b[j], acc[r]);
            out[j] = a[r][j].mul_add(s[r], out[j]);
        }
    }
    acc
}

/// [`dot_axpy_rows_avx2`] eight lanes wide: two eight-wide partial sums per row over 16
/// entries at a time, then one eight-wide step and a masked one for the rest. `out`
/// gets the same operations in the same order as the portable loop (bitwise equal to
/// it with FMA); the dot products are summed in another order (rounding only).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn dot_axpy_rows_avx512<const R: usize>(
    a: [&[f64]; R],
    b: &[f64],
    s: [f64; R],
    out: &mut [f64],
) -> [f64; R] {
    use std::arch::x86_64::{
        __m512d, _mm512_add_pd, _mm512_fmadd_pd, _mm512_loadu_pd, _mm512_mask_storeu_pd,
        _mm512_maskz_loadu_pd, _mm512_reduce_add_pd, _mm512_set1_pd, _mm512_setzero_pd,
        _mm512_storeu_pd,
    };
    let n = out.len();
    let (pb, po) = (b.as_ptr(), out.as_mut_ptr());
    let pa: [*const f64; R] = std::array::from_fn(|r| a[r].as_ptr());
    let sv: [__m512d; R] = std::array::from_fn(|r| _mm512_set1_pd(s[r]));
    let mut lo = [_mm512_setzero_pd(); R];
    let mut hi = [_mm512_setzero_pd(); R];
    let mut i = 0;
    // SAFETY (every pointer below): i + 16 <= n (i + 8 <= n) bounds each eight-wide
    // access, the tail's mask covers only the n - i < 8 entries left, and every slice
    // has length n (checked by the caller).
    while i + 16 <= n {
        let (b0, b1) = (_mm512_loadu_pd(pb.add(i)), _mm512_loadu_pd(pb.add(i + 8)));
        let (mut o0, mut o1) = (_mm512_loadu_pd(po.add(i)), _mm512_loadu_pd(po.add(i + 8)));
        for r in 0..R {
            let (a0, a1) = (_mm512_loadu_pd(pa[r].add(i)), _mm512_loadu_pd(pa[r].add(i + 8)));
            lo[r] = _mm512_fmadd_pd(a0, b0, lo[r]);
            hi[r] = _mm512_fmadd_pd(a1, b1, hi[r]);
            o0 = _mm512_fmadd_pd(a0, sv[r], o0);
            o1 = _mm512_fmadd_pd(a1, sv[r], o1);
        }
        _mm512_storeu_pd(po.add(i), o0);
        _mm512_storeu_pd(po.add(i + 8), o1);
        i += 16;
    }
    while i < n {
        let mask = if i + 8 <= n { 0xff } else { (1u8 << (n - i)) - 1 };
        let b0 = _mm512_maskz_loadu_pd(mask, pb.add(i));
        let mut o0 = _mm512_maskz_loadu_pd(mask, po.add(i));
        for r in 0..R {
            let a0 = _mm512_maskz_loadu_pd(mask, pa[r].add(i));
            lo[r] = _mm512_fmadd_pd(a0, b0, lo[r]);
            o0 = _mm512_fmadd_pd(a0, sv[r], o0);
        }
        _mm512_mask_storeu_pd(po.add(i), mask, o0);
        i += 8;
    }
    std::array::from_fn(|r| _mm512_reduce_add_pd(_mm512_add_pd(lo[r], hi[r])))
}

/// `sum_j a_j` with two four-wide partial sums, as [`dot_axpy`].
#[inline(always)]
fn sum(a: &[f64]) -> f64 {
    let (mut lo, mut hi) = ([0.0; 4], [0.0; 4]);
    let mut i = 0;
    while i + 8 <= a.len() {
        for l in 0..4 {
            lo[l] += a[i + l];
            hi[l] += a[i + 4 + l];
        }
        i += 8;
    }
    let mut acc = ((lo[0] + hi[0]) + (lo[1] + hi[1])) + ((lo[2] + hi[2]) + (lo[3] + hi[3]));
    for v in &a[i..] {
        acc += *v;
    }
    acc
}

#[cfg(test)]
#[path = "rows_tests.rs"]
mod tests;
