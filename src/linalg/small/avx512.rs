//! The AVX-512F tile of [`super::run`]: up to 24 rows (three vectors) x up to 8 columns
//! of accumulators in registers, one column of A (three loads, the last masked for a
//! short tile) and eight broadcasts of B per step of the inner size, then the epilogue
//! in registers.

// Triangular loops over block indices (`t[j][d]` for d < j) read as the formulas do.
#![allow(clippy::needless_range_loop)]

use std::arch::x86_64::*;

use super::{Epilogue, Job, MR, NB};

/// [`super::run`] on AVX-512F: each tile of [`MR`] rows dispatched to the micro-kernel
/// of its shape.
///
/// # Safety
/// As [`super::run`], on a processor with AVX-512F.
#[target_feature(enable = "avx512f")]
pub(super) unsafe fn run(job: &Job<'_>) {
    run_tiles!(job, MR, 8, tile);
}

/// One tile of `rows` (8 (MV - 1) < rows <= 8 MV) rows from row `r0` and NR columns,
/// the inner size from column `k0`.
///
/// # Safety
/// As [`super::run`], on a processor with AVX-512F.
#[target_feature(enable = "avx512f")]
#[inline]
unsafe fn tile<const MV: usize, const NR: usize>(job: &Job<'_>, r0: usize, rows: usize, k0: usize) {
    const { assert!(MV * 8 <= MR && NR <= NB) };
    let ld = job.ld;
    let last = rows - 8 * (MV - 1);
    let mask = |v: usize| if v + 1 == MV { ((1u16 << last) - 1) as u8 } else { 0xFF };
    let mut acc = [[_mm512_setzero_pd(); MV]; NR];
    // SAFETY (every access): rows r0..r0 + rows (the masks cover only those) of columns
    // k0..k_end of A, entries ..NR of those columns of B and of C's NR columns lie
    // inside the job (the caller's contract); masked-off lanes are never touched.
    unsafe {
        let a = job.a.add(r0 + k0 * ld);
        let b = job.b.add(k0 * ld);
        for p in 0..job.k_end - k0 {
            let (ap, bp) = (a.add(p * ld), b.add(p * ld));
            let av: [__m512d; MV] =
                std::array::from_fn(|v| _mm512_maskz_loadu_pd(mask(v), ap.add(8 * v)));
            for (j, accj) in acc.iter_mut().enumerate() {
                let bj = _mm512_set1_pd(*bp.add(j));
                for v in 0..MV {
                    accj[v] = _mm512_fmadd_pd(av[v], bj, accj[v]);
                }
            }
        }
        let c = job.c.add(r0);
        for v in 0..MV {
            let m = mask(v);
            let mut x: [__m512d; NR] = std::array::from_fn(|j| acc[j][v]);
            let cv = |j: usize| _mm512_maskz_loadu_pd(m, c.add(j * ld + 8 * v));
            finish(job.epi, &mut x, cv);
            for (j, xj) in x.iter().enumerate() {
                _mm512_mask_storeu_pd(c.add(j * ld + 8 * v), m, *xj);
            }
            if job.mirror {
                // Row t of the transpose: the NR entries of tile row 8 v + t.
                let rows_here = if v + 1 == MV { last } else { 8 };
                let t = transpose8(std::array::from_fn(|j| {
                    if j < NR {
                        x[j]
                    } else {
                        _mm512_setzero_pd()
                    }
                }));
                let cols = ((1u16 << NR) - 1) as u8;
                for (r, tr) in t.iter().enumerate().take(rows_here) {
                    _mm512_mask_storeu_pd(job.c.add((r0 + 8 * v + r) * ld), cols, *tr);
                }
            }
        }
    }
}

/// The transpose of the 8 x 8 block whose rows are `r` (three rounds of shuffles: pairs
/// within 128-bit lanes, then 128-bit lanes twice).
#[target_feature(enable = "avx512f")]
#[inline]
fn transpose8(r: [__m512d; 8]) -> [__m512d; 8] {
    let t: [__m512d; 8] = std::array::from_fn(|k| {
        let (a, b) = (r[k & !1], r[k | 1]);
        if k % 2 == 0 {
            _mm512_unpacklo_pd(a, b)
        } else {
            _mm512_unpackhi_pd(a, b)
        }
    });
    // u[4h + s]: rows 4h..4h + 4; s = 0: lanes of entries (0, 4), 1: (2, 6), 2: (1, 5),
    // 3: (3, 7).
    let u: [__m512d; 8] = std::array::from_fn(|k| {
        let (h, s) = (k / 4, k % 4);
        let (a, b) = (t[4 * h + s / 2], t[4 * h + 2 + s / 2]);
        if s % 2 == 0 {
            _mm512_shuffle_f64x2::<0x88>(a, b)
        } else {
            _mm512_shuffle_f64x2::<0xDD>(a, b)
        }
    });
    // Column c comes from u[s] and u[4 + s] with s = 2 (c % 2) + (c % 4) / 2.
    std::array::from_fn(|c| {
        let s = 2 * (c % 2) + (c % 4) / 2;
        if c < 4 {
            _mm512_shuffle_f64x2::<0x88>(u[s], u[4 + s])
        } else {
            _mm512_shuffle_f64x2::<0xDD>(u[s], u[4 + s])
        }
    })
}

simd_finish!(
    "avx512f",
    __m512d,
    _mm512_set1_pd,
    _mm512_setzero_pd,
    _mm512_sub_pd,
    _mm512_mul_pd,
    _mm512_fmadd_pd,
    _mm512_fnmadd_pd
);
