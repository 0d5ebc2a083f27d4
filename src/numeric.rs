//! The crate's numeric helpers, one definition each: squared distances (one pair, all
//! pairs exactly, all pairs through the Gram matrix), the median-distance rule behind
//! every width heuristic, the vectorised `exp` of the kernels, and the natural cubic
//! spline.

use ndarray::{Array2, ArrayView1, ArrayView2};

/// Squared Euclidean distance between two rows, with four independent accumulators
/// when both are contiguous (the compiler vectorises it).
#[inline]
pub fn sq_dist(a: ArrayView1<'_, f64>, b: ArrayView1<'_, f64>) -> f64 {
    match (a.as_slice(), b.as_slice()) {
        (Some(a), Some(b)) => sq_dist_slices(a, b),
        _ => a.iter().zip(b.iter()).map(|(x, y)| (x - y) * (x - y)).sum(),
    }
}

fn sq_dist_slices(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let ca = a.chunks_exact(4);
    let cb = b.chunks_exact(4);
    let tail: f64 = ca.remainder().iter().zip(cb.remainder()).map(|(x, y)| (x - y) * (x - y)).sum();
    for (x, y) in ca.zip(cb) {
        for l in 0..4 {
            let d = x[l] - y[l];
            acc[l] += d * d;
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// All pairwise squared distances of the rows of `x`, N x N, each computed directly
/// (exact to rounding; what the RBF selection and the baselines use).
pub fn pairwise_sq_dists(x: ArrayView2<'_, f64>) -> Array2<f64> {
    let n = x.nrows();
    let x = x.as_standard_layout();
    let mut d = Array2::zeros((n, n));
    for i in 0..n {
        for j in (i + 1)..n {
            let v = sq_dist(x.row(i), x.row(j));
            d[[i, j]] = v;
            d[[j, i]] = v;
        }
    }
    d
}

/// Fill `r2` (n x n) with the pairwise squared distances of the rows of `x`, as
/// `|x_i|^2 + |x_j|^2 - 2 x_i.x_j` from one matrix product (clamped at 0; the
/// cancellation error, about 1e-16 |x|^2, is far below what the kernels resolve). The
/// kernels' fast path. `r2` must be n x n (a smaller or larger buffer is resized).
pub fn fill_sq_dists(x: ArrayView2<'_, f64>, r2: &mut Array2<f64>) {
    let n = x.nrows();
    if r2.dim() != (n, n) {
        *r2 = Array2::zeros((n, n));
    }
    ndarray::linalg::general_mat_mul(1.0, &x, &x.t(), 0.0, r2);
    let norms: Vec<f64> = r2.diag().to_vec();
    for (i, mut row) in r2.rows_mut().into_iter().enumerate() {
        let ni = norms[i];
        for (v, nj) in row.iter_mut().zip(&norms) {
            *v = (ni + nj - 2.0 * *v).max(0.0);
        }
        row[i] = 0.0;
    }
}

/// The median-distance rule behind every width heuristic: the median squared distance
/// over all N (N-1)/2 pairs of distinct rows (`dist` is their N x N matrix of squared
/// distances; for an even count the lower middle value). If that median is zero (more
/// than half of the pairs are duplicates) the mean of the non-zero squared distances is
/// used; `None` when every pair is zero or N < 2. Each caller derives its own
/// parameterisation: the RBF back-mapping uses `b = 1 / m`, the kernel-ridge baseline
/// the width `sqrt(m)`.
pub fn median_pairwise_sq_dist(dist: ArrayView2<'_, f64>) -> Option<f64> {
    let n = dist.nrows();
    if n < 2 {
        return None;
    }
    let mut d = Vec::with_capacity(n * (n - 1) / 2);
    for i in 0..n {
        for j in (i + 1)..n {
            d.push(dist[[i, j]]);
        }
    }
    let mid = (d.len() - 1) / 2;
    let (_, &mut med, _) = d.select_nth_unstable_by(mid, f64::total_cmp);
    if med > 0.0 && med.is_finite() {
        return Some(med);
    }
    let (sum, count) =
        d.iter().filter(|&&v| v > 0.0).fold((0.0, 0usize), |(s, c), &v| (s + v, c + 1));
    (count > 0 && sum.is_finite() && sum > 0.0).then(|| sum / count as f64)
}

/// The high part of ln 2 (its leading 32 bits: `n LN2_HI` is exact for |n| < 2^21) and
/// the rest, for the Cody-Waite range reduction of both `exp`s.
const LN2_HI: f64 = 0.693_147_180_369_123_8;
const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
/// 1/k! for k = 0..=13: the Taylor polynomial of both `exp`s.
const INV_FACT: [f64; 14] = [
    1.0,
    1.0,
    1.0 / 2.0,
    1.0 / 6.0,
    1.0 / 24.0,
    1.0 / 120.0,
    1.0 / 720.0,
    1.0 / 5040.0,
    1.0 / 40320.0,
    1.0 / 362880.0,
    1.0 / 3628800.0,
    1.0 / 39916800.0,
    1.0 / 479001600.0,
    1.0 / 6227020800.0,
];

/// `exp` of every entry of `v`, in place, by a branch-free routine the compiler
/// vectorises: x = n ln2 + r with |r| <= ln2/2 (Cody-Waite split of ln2), exp(r) by its
/// degree-13 Taylor polynomial (truncation below 2e-17 relative), times 2^n built from
/// the exponent bits. Accurate to a few ulp; arguments below -708 give 0 (the kernels'
/// arguments are <= 0, and such entries are far below what a covariance resolves).
/// Dispatched at run time to an AVX2 + FMA version where the processor has it: the
/// kernels' `exp` calls are a tenth of the objective's time.
pub fn exp_in_place(v: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            // SAFETY: the required CPU features were detected at run time.
            unsafe { exp_in_place_avx2(v) };
            return;
        }
    }
    exp_body::<false>(v);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn exp_in_place_avx2(v: &mut [f64]) {
    exp_body::<true>(v);
}

#[inline(always)]
fn exp_body<const FMA: bool>(v: &mut [f64]) {
    const LOG2E: f64 = std::f64::consts::LOG2_E;
    const ROUND: f64 = 6_755_399_441_055_744.0; // 1.5 x 2^52: adding it rounds to an integer
    let madd = |a: f64, b: f64, c: f64| if FMA { a.mul_add(b, c) } else { a * b + c };
    for x in v.iter_mut() {
        let xc = x.clamp(-708.0, 709.0);
        let t = xc * LOG2E + ROUND;
        let n = t - ROUND;
        let r = madd(-n, LN2_LO, madd(-n, LN2_HI, xc));
        let mut p = INV_FACT[13];
        for &c in INV_FACT[..13].iter().rev() {
            p = madd(p, r, c);
        }
        // n sits in the low mantissa bits of t: 2^n = (n + 1023) << 52, in integer lanes.
        let k = t.to_bits().wrapping_sub(ROUND.to_bits()).wrapping_add(1023);
        let y = p * f64::from_bits(k << 52);
        *x = if *x < -708.0 { 0.0 } else { y };
    }
}

/// `exp` of every entry of `v`, in place, for the sparse kernels: on a processor with
/// AVX-512 eight lanes at a time (`exp_in_place_avx512`: the same range reduction and
/// degree-13 Taylor polynomial as [`exp_in_place`], evaluated by Estrin's scheme, 2^n by
/// `vscalefpd`), elsewhere [`exp_in_place`]. Within 2 ulp of `f64::exp` on [-708, 709]
/// (the kernels' arguments are <= 0); arguments below -708 give 0, above 709 (and +Inf)
/// exp(709). Public for `examples/sparse_profile.rs`'s timing (the sparse kernels call
/// its AVX-512 body; the dense kernels the same body through [`exp_scaled_into`]).
pub fn exp_in_place_sparse(v: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx512f") {
            // SAFETY: the required CPU feature was detected at run time.
            unsafe { exp_in_place_avx512(v) };
            return;
        }
    }
    exp_in_place(v);
}

/// `dst = exp(scale src)` entrywise (the kernels' `exp(-width/2 r2)`), in one pass: on a
/// processor with AVX-512 by the eight-lane body of [`exp_in_place_sparse`] (within 2 ulp
/// of `f64::exp`), elsewhere the product then [`exp_in_place`], a block of
/// `EXP_BLOCK` (512) entries at a time (so the `exp` reads the products from L1, not an
/// N x N matrix back from memory). Both multiply before the `exp`, so the argument is
/// the same rounded product either way.
pub fn exp_scaled_into(scale: f64, src: &[f64], dst: &mut [f64]) {
    assert_eq!(src.len(), dst.len(), "exp_scaled_into: buffers of different lengths");
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx512f") {
            // SAFETY: the required CPU feature was detected at run time.
            unsafe { exp_scaled_avx512(scale, src, dst) };
            return;
        }
    }
    for (d, s) in dst.chunks_mut(EXP_BLOCK).zip(src.chunks(EXP_BLOCK)) {
        d.iter_mut().zip(s).for_each(|(d, &s)| *d = scale * s);
        exp_in_place(d);
    }
}

/// Entries per block of the blocked passes over kernel matrices ([`exp_scaled_into`]
/// and the dynamics kernel's fill): 4 KiB of each buffer, well inside L1.
pub(crate) const EXP_BLOCK: usize = 512;

/// The AVX-512 body of [`exp_scaled_into`]; the last `len % 8` entries by masked loads
/// and stores.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn exp_scaled_avx512(scale: f64, src: &[f64], dst: &mut [f64]) {
    use std::arch::x86_64::*;
    let n = src.len().min(dst.len());
    let (s, d) = (src.as_ptr(), dst.as_mut_ptr());
    let k = _mm512_set1_pd(scale);
    let mut i = 0;
    // SAFETY (every pointer below): i + 8 <= n bounds each full access; the tail's mask
    // covers only the n - i < 8 entries that remain.
    while i + 8 <= n {
        let x = _mm512_mul_pd(k, _mm512_loadu_pd(s.add(i)));
        _mm512_storeu_pd(d.add(i), exp_pd512(x));
        i += 8;
    }
    if i < n {
        let mask = (1u8 << (n - i)) - 1;
        let x = _mm512_mul_pd(k, _mm512_maskz_loadu_pd(mask, s.add(i)));
        _mm512_mask_storeu_pd(d.add(i), mask, exp_pd512(x));
    }
}

/// The AVX-512 body of [`exp_in_place_sparse`] (callers detect `avx512f` first); the
/// last `len % 8` entries by masked loads and stores.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
pub(crate) unsafe fn exp_in_place_avx512(v: &mut [f64]) {
    use std::arch::x86_64::_mm512_storeu_pd;
    use std::arch::x86_64::{_mm512_loadu_pd, _mm512_mask_storeu_pd, _mm512_maskz_loadu_pd};
    let n = v.len();
    let p = v.as_mut_ptr();
    let mut i = 0;
    // SAFETY (every pointer below): i + 8 <= n bounds each full access; the tail's mask
    // covers only the n - i < 8 entries that remain.
    while i + 8 <= n {
        _mm512_storeu_pd(p.add(i), exp_pd512(_mm512_loadu_pd(p.add(i))));
        i += 8;
    }
    if i < n {
        let mask = (1u8 << (n - i)) - 1;
        let x = _mm512_maskz_loadu_pd(mask, p.add(i));
        _mm512_mask_storeu_pd(p.add(i), mask, exp_pd512(x));
    }
}

/// `exp` of eight lanes ([`exp_in_place_sparse`]); NaN stays NaN.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[inline]
fn exp_pd512(x: std::arch::x86_64::__m512d) -> std::arch::x86_64::__m512d {
    use std::arch::x86_64::*;
    let c: [__m512d; 14] = std::array::from_fn(|k| _mm512_set1_pd(INV_FACT[k]));
    // max/min return their second operand for a NaN: x second keeps NaN.
    let xc = _mm512_min_pd(_mm512_set1_pd(709.0), _mm512_max_pd(_mm512_set1_pd(-708.0), x));
    let t = _mm512_mul_pd(xc, _mm512_set1_pd(std::f64::consts::LOG2_E));
    let n = _mm512_roundscale_pd::<{ _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC }>(t);
    let r = _mm512_fnmadd_pd(n, _mm512_set1_pd(LN2_HI), xc);
    let r = _mm512_fnmadd_pd(n, _mm512_set1_pd(LN2_LO), r);
    let r2 = _mm512_mul_pd(r, r);
    let r4 = _mm512_mul_pd(r2, r2);
    let r8 = _mm512_mul_pd(r4, r4);
    // Estrin: pairs c_2j + c_2j+1 r, then by r^2, r^4, r^8 (a chain of 4 instead of 13).
    let q: [__m512d; 7] = std::array::from_fn(|j| _mm512_fmadd_pd(c[2 * j + 1], r, c[2 * j]));
    let s0 = _mm512_fmadd_pd(q[1], r2, q[0]);
    let s1 = _mm512_fmadd_pd(q[3], r2, q[2]);
    let s2 = _mm512_fmadd_pd(q[5], r2, q[4]);
    let t0 = _mm512_fmadd_pd(s1, r4, s0);
    let t1 = _mm512_fmadd_pd(q[6], r4, s2);
    let y = _mm512_scalef_pd(_mm512_fmadd_pd(t1, r8, t0), n);
    let under = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(x, _mm512_set1_pd(-708.0));
    _mm512_mask_blend_pd(under, y, _mm512_setzero_pd())
}

/// Second derivatives of the natural cubic spline through the knots `x` (strictly
/// increasing) of every column of `vals` (knot x channel), zero at the first and last
/// knot: the tridiagonal system
/// `h_{i-1} M_{i-1} + 2 (h_{i-1} + h_i) M_i + h_i M_{i+1} = 6 (s_i - s_{i-1})` solved by
/// the Thomas algorithm. With fewer than 3 knots every second derivative is 0 (linear).
pub fn natural_spline_second_derivatives(x: &[f64], vals: ArrayView2<'_, f64>) -> Array2<f64> {
    let m = x.len();
    let d = vals.ncols();
    let mut mm = Array2::<f64>::zeros((m, d));
    if m < 3 || vals.nrows() != m {
        return mm;
    }
    let h: Vec<f64> = x.windows(2).map(|w| w[1] - w[0]).collect();
    let k = m - 2;
    let mut diag: Vec<f64> = (1..=k).map(|i| 2.0 * (h[i - 1] + h[i])).collect();
    let mut rhs = Array2::<f64>::zeros((k, d));
    for i in 1..=k {
        for c in 0..d {
            let s1 = (vals[[i + 1, c]] - vals[[i, c]]) / h[i];
            let s0 = (vals[[i, c]] - vals[[i - 1, c]]) / h[i - 1];
            rhs[[i - 1, c]] = 6.0 * (s1 - s0);
        }
    }
    // Forward elimination: the sub-diagonal of row r (r >= 1) is h[r], its super h[r + 1].
    for r in 1..k {
        let w = h[r] / diag[r - 1];
        diag[r] -= w * h[r];
        for c in 0..d {
            let prev = rhs[[r - 1, c]];
            rhs[[r, c]] -= w * prev;
        }
    }
    for c in 0..d {
        let mut next = 0.0;
        for r in (0..k).rev() {
            let sup = if r + 1 < k { h[r + 1] } else { 0.0 };
            let v = (rhs[[r, c]] - sup * next) / diag[r];
            mm[[r + 1, c]] = v;
            next = v;
        }
    }
    mm
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::array;

    #[test]
    fn vectorised_exp_matches_std_exp() {
        let mut xs: Vec<f64> = (0..20001).map(|i| -750.0 + 0.0375 * i as f64).collect();
        xs.extend([0.0, -1e-300, -1e-12, -0.3465735902799726, 0.3465735902799726, 1.0, 5.0]);
        let mut ys = xs.clone();
        exp_in_place(&mut ys);
        for (&x, &y) in xs.iter().zip(&ys) {
            let want = x.exp();
            if x < -708.0 {
                assert_eq!(y, 0.0, "exp({x}) flushes to 0");
            } else {
                assert!(((y - want) / want).abs() < 5e-16, "exp({x}) = {y}, want {want}");
            }
        }
    }

    /// Distance in units in the last place between two finite positive doubles.
    fn ulps(a: f64, b: f64) -> u64 {
        (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs()
    }

    /// `exp(scale src)` into another buffer: within 2 ulp of `f64::exp` of the same
    /// rounded product, every tail length, the flush below -708, and the entry after the
    /// destination left alone.
    #[test]
    fn scaled_exp_into_a_buffer_matches_std_exp() {
        // Products from 0 down to -720: past -708, where the flush to 0 starts.
        let src: Vec<f64> = (0..4001).map(|i| 2.0 * 720.0 * i as f64 / 4000.0).collect();
        for len in (0..=17).chain([4001]) {
            let mut dst = vec![7.0; len + 1];
            exp_scaled_into(-0.5, &src[..len], &mut dst[..len]);
            assert_eq!(dst[len], 7.0, "length {len}: the entry after the slice is left alone");
            for (&r, &y) in src.iter().zip(&dst[..len]) {
                let x = -0.5 * r;
                if x < -708.0 {
                    assert_eq!(y, 0.0, "exp({x}) flushes to 0");
                } else {
                    assert!(ulps(y, x.exp()) <= 2, "length {len}: exp({x}) = {y:e}");
                }
            }
        }
    }

    #[test]
    fn sparse_exp_is_within_two_ulp_of_std_exp() {
        // The kernels' arguments are -r2 / (2 w^2) <= 0; a dense sweep of [-708, 0], the
        // reduction's boundaries |r| = ln2 / 2, a few positive values, and odd lengths for
        // the masked tail (every length 0..=17).
        let mut xs: Vec<f64> = (0..200_001).map(|i| -708.0 * i as f64 / 200_000.0).collect();
        xs.extend((0..2000).map(|i| -0.35 + 0.7 * i as f64 / 1999.0));
        xs.extend([0.0, -0.0, -1e-300, -1e-12, -0.3465735902799726, 0.3465735902799726]);
        xs.extend([-707.9999, -708.0, 1.0, 5.0, 700.0, 709.0]);
        let mut worst = 0;
        for len in 0..=17 {
            let mut ys = xs[1000..1000 + len + 1].to_vec();
            exp_in_place_sparse(&mut ys[..len]);
            assert_eq!(ys[len], xs[1000 + len], "the entry after the slice is left alone");
            for (&x, &y) in xs[1000..].iter().zip(&ys[..len]) {
                assert!(ulps(y, x.exp()) <= 2, "length {len}: exp({x}) = {y:e}");
            }
        }
        let mut ys = xs.clone();
        exp_in_place_sparse(&mut ys);
        for (&x, &y) in xs.iter().zip(&ys) {
            let d = ulps(y, x.exp());
            assert!(d <= 2, "exp({x}) = {y:e}, want {:e} ({d} ulp)", x.exp());
            worst = worst.max(d);
        }
        assert!(worst >= 1, "the ulp measure distinguishes values");
        let mut edge = [0.0, -708.5, -709.0, -1e4, f64::NEG_INFINITY, f64::NAN, -3.0, 0.0, -0.5];
        exp_in_place_sparse(&mut edge);
        assert_eq!(edge[0], 1.0);
        assert!(edge[1..5].iter().all(|&v| v == 0.0), "{edge:?}");
        assert!(edge[5].is_nan());
        assert_eq!((edge[6], edge[7]), ((-3.0f64).exp(), 1.0));
    }

    #[test]
    fn median_rule_and_its_degenerate_cases() {
        // Points 0, 1, 3 on a line: squared distances 1, 9, 4 -> median 4.
        let x = array![[0.0], [1.0], [3.0]];
        assert_eq!(median_pairwise_sq_dist(pairwise_sq_dists(x.view()).view()), Some(4.0));
        let single = array![[2.0, 3.0]];
        assert_eq!(median_pairwise_sq_dist(pairwise_sq_dists(single.view()).view()), None);
        let dup = array![[1.0], [1.0], [1.0]];
        assert_eq!(median_pairwise_sq_dist(pairwise_sq_dists(dup.view()).view()), None);
        // Mostly duplicates: the mean of the non-zero distances.
        let most = array![[0.0], [0.0], [0.0], [2.0]];
        assert_eq!(median_pairwise_sq_dist(pairwise_sq_dists(most.view()).view()), Some(4.0));
    }

    #[test]
    fn both_pairwise_distances_agree() {
        let x = Array2::from_shape_fn((7, 5), |(i, j)| ((i * 5 + j) as f64 * 0.37).cos());
        let exact = pairwise_sq_dists(x.view());
        let mut fast = Array2::zeros((7, 7));
        fill_sq_dists(x.view(), &mut fast);
        assert!(exact.iter().zip(fast.iter()).all(|(a, b)| (a - b).abs() < 1e-12));
    }

    #[test]
    fn natural_spline_reproduces_a_line_and_a_known_curve() {
        let x = [0.0, 1.0, 2.5, 4.0, 5.0];
        let line = Array2::from_shape_fn((5, 1), |(i, _)| 2.0 * x[i] - 1.0);
        let m = natural_spline_second_derivatives(&x, line.view());
        assert!(m.iter().all(|v| v.abs() < 1e-12));
        // Equally spaced y = [0, 1, 0]: M_1 = 6 (-1 - 1) / 4 = -3.
        let y = array![[0.0], [1.0], [0.0]];
        let m = natural_spline_second_derivatives(&[0.0, 1.0, 2.0], y.view());
        assert!((m[[1, 0]] + 3.0).abs() < 1e-12 && m[[0, 0]] == 0.0 && m[[2, 0]] == 0.0);
    }
}
