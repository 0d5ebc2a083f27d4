//! The AVX2 + FMA tile of [`super::run`]: tiles of up to 12 rows (three vectors of 4).
//! With 16 registers a 12 x 4 block of accumulators, the three loads of A's column and
//! one broadcast of B fit, so a tile's up to 8 columns are two passes over the inner
//! size (the first pass's accumulators kept on the stack) and the epilogue, which mixes
//! columns, runs on all of them afterwards. A short last vector of rows uses masked
//! loads and stores.

// Triangular loops over block indices (`t[j][d]` for d < j) read as the formulas do.
#![allow(clippy::needless_range_loop)]

use std::arch::x86_64::*;

use super::{Epilogue, Job, NB};

/// Rows of a tile (three vectors). Half the job's [`super::MR`]: each tile's inner size
/// still starts at its own first row, which the zeros below the inverse's diagonal cover.
const ROWS: usize = 12;
/// Columns of accumulators in one pass over the inner size.
const PASS: usize = 4;

/// [`super::run`] on AVX2 + FMA: each tile of [`ROWS`] rows dispatched to the
/// micro-kernel of its shape.
///
/// # Safety
/// As [`super::run`], on a processor with AVX2 and FMA.
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn run(job: &Job<'_>) {
    run_tiles!(job, ROWS, 4, tile);
}

/// The lanes below `n` (0..=4) selected, as AVX2's masked loads and stores read a mask.
#[target_feature(enable = "avx2")]
#[inline]
fn lanes_below(n: usize) -> __m256i {
    _mm256_cmpgt_epi64(_mm256_set1_epi64x(n as i64), _mm256_setr_epi64x(0, 1, 2, 3))
}

/// One tile of `rows` (4 (MV - 1) < rows <= 4 MV) rows from row `r0` and NR columns,
/// the inner size from column `k0`.
///
/// # Safety
/// As [`super::run`], on a processor with AVX2 and FMA.
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn tile<const MV: usize, const NR: usize>(job: &Job<'_>, r0: usize, rows: usize, k0: usize) {
    const { assert!(MV * 4 <= ROWS && NR <= NB) };
    let ld = job.ld;
    let last = rows - 4 * (MV - 1);
    let tail = lanes_below(last);
    // SAFETY: the caller's contract (the masked lanes are the tile's rows only).
    let mut acc = unsafe {
        if last == 4 {
            product::<MV, NR, false>(job, r0, k0, tail)
        } else {
            product::<MV, NR, true>(job, r0, k0, tail)
        }
    };
    // SAFETY (every access): rows r0..r0 + rows of C's NR columns (the masks cover only
    // those) and, with `mirror`, rows ..NR of C's columns r0..r0 + rows lie inside the
    // job and are ours (the caller's contract); masked-off lanes are never touched.
    unsafe {
        let c = job.c.add(r0);
        for v in 0..MV {
            let short = v + 1 == MV && last < 4;
            let at = |j: usize| c.add(j * ld + 4 * v);
            let cv = |j: usize| {
                if short {
                    _mm256_maskload_pd(at(j), tail)
                } else {
                    _mm256_loadu_pd(at(j))
                }
            };
            let mut x: [__m256d; NR] = std::array::from_fn(|j| acc[j][v]);
            finish(job.epi, &mut x, cv);
            for (j, xj) in x.iter().enumerate() {
                if short {
                    _mm256_maskstore_pd(at(j), tail, *xj);
                } else {
                    _mm256_storeu_pd(at(j), *xj);
                }
                acc[j][v] = *xj;
            }
        }
        // Stored transposed only once every row of the tile has read C (a transposed
        // row of the diagonal block lands on a later row of the tile).
        if job.mirror {
            for v in 0..MV {
                let rows_here = if v + 1 == MV { last } else { 4 };
                for g in 0..NR.div_ceil(4) {
                    let cols = (NR - 4 * g).min(4);
                    let zero = _mm256_setzero_pd();
                    let t = transpose4(std::array::from_fn(|i| {
                        if 4 * g + i < NR {
                            acc[4 * g + i][v]
                        } else {
                            zero
                        }
                    }));
                    for (r, tr) in t.iter().enumerate().take(rows_here) {
                        let dst = job.c.add((r0 + 4 * v + r) * ld + 4 * g);
                        if cols == 4 {
                            _mm256_storeu_pd(dst, *tr);
                        } else {
                            _mm256_maskstore_pd(dst, lanes_below(cols), *tr);
                        }
                    }
                }
            }
        }
    }
}

/// The tile's product `acc = A B^T` (NR columns), as one pass of up to [`PASS`] columns
/// over the inner size and, for NR > 4, a second one; TAIL: the last vector of rows is
/// short (`tail` masks its rows).
///
/// # Safety
/// As [`super::run`], on a processor with AVX2 and FMA.
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn product<const MV: usize, const NR: usize, const TAIL: bool>(
    job: &Job<'_>,
    r0: usize,
    k0: usize,
    tail: __m256i,
) -> [[__m256d; MV]; NR] {
    let mut acc = [[_mm256_setzero_pd(); MV]; NR];
    let mut put = |col0: usize, part: &[[__m256d; MV]]| {
        acc[col0..col0 + part.len()].copy_from_slice(part);
    };
    // SAFETY: the caller's contract; each pass reads columns col0..col0 + W <= NR of B.
    unsafe {
        match NR {
            1 => put(0, &pass::<MV, 1, TAIL>(job, r0, k0, 0, tail)),
            2 => put(0, &pass::<MV, 2, TAIL>(job, r0, k0, 0, tail)),
            3 => put(0, &pass::<MV, 3, TAIL>(job, r0, k0, 0, tail)),
            _ => {
                put(0, &pass::<MV, PASS, TAIL>(job, r0, k0, 0, tail));
                match NR.saturating_sub(PASS) {
                    0 => {}
                    1 => put(PASS, &pass::<MV, 1, TAIL>(job, r0, k0, PASS, tail)),
                    2 => put(PASS, &pass::<MV, 2, TAIL>(job, r0, k0, PASS, tail)),
                    3 => put(PASS, &pass::<MV, 3, TAIL>(job, r0, k0, PASS, tail)),
                    _ => put(PASS, &pass::<MV, PASS, TAIL>(job, r0, k0, PASS, tail)),
                }
            }
        }
    }
    acc
}

/// `acc[j] = A[tile rows, k0..k_end] B[col0 + j, k0..k_end]^T` for W columns from `col0`:
/// MV x W vectors of accumulators (at most 12), in registers through the loop.
///
/// # Safety
/// As [`super::run`], with `col0 + W <= nr`, on a processor with AVX2 and FMA.
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn pass<const MV: usize, const W: usize, const TAIL: bool>(
    job: &Job<'_>,
    r0: usize,
    k0: usize,
    col0: usize,
    tail: __m256i,
) -> [[__m256d; MV]; W] {
    const { assert!(W <= PASS) };
    let ld = job.ld;
    let mut acc = [[_mm256_setzero_pd(); MV]; W];
    // SAFETY: rows r0..r0 + rows (the last vector masked when TAIL) of columns
    // k0..k_end of A and entries col0..col0 + W of those columns of B lie inside the job.
    unsafe {
        let a = job.a.add(r0 + k0 * ld);
        let b = job.b.add(col0 + k0 * ld);
        if MV == 3 && W == PASS {
            let full = pass_12x4(a, b, ld, job.k_end - k0, tail);
            for (j, accj) in acc.iter_mut().enumerate() {
                accj.copy_from_slice(&full[j]);
            }
            return acc;
        }
        for p in 0..job.k_end - k0 {
            let (ap, bp) = (a.add(p * ld), b.add(p * ld));
            let av: [__m256d; MV] = std::array::from_fn(|v| {
                if TAIL && v + 1 == MV {
                    _mm256_maskload_pd(ap.add(4 * v), tail)
                } else {
                    _mm256_loadu_pd(ap.add(4 * v))
                }
            });
            for (j, accj) in acc.iter_mut().enumerate() {
                let bj = _mm256_broadcast_sd(&*bp.add(j));
                for v in 0..MV {
                    accj[v] = _mm256_fmadd_pd(av[v], bj, accj[v]);
                }
            }
        }
    }
    acc
}

/// [`pass`] for a 12 x 4 block (the third vector of rows masked by `tail`): 12
/// accumulators, three loads of A and one broadcast of B are exactly the 16 registers,
/// and the compiler's own schedule keeps a second broadcast live and spills an
/// accumulator (a store and reload on its chain every step: 1.4-1.7x slower at n = 130-200
/// in `chol_kernels`), so the loop is written out. The mask is reloaded into the
/// broadcast's register each step (no register is left for it).
///
/// # Safety
/// Rows ..12 (the third vector's lanes as `tail` selects) of columns ..steps of A (from
/// `a`) and entries ..4 of those columns of B (from `b`), stride `ld`, are readable; the
/// processor has AVX2 and FMA.
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn pass_12x4(
    a: *const f64,
    b: *const f64,
    ld: usize,
    steps: usize,
    tail: __m256i,
) -> [[__m256d; 3]; 4] {
    let mut c = [[_mm256_setzero_pd(); 3]; 4];
    if steps == 0 {
        return c;
    }
    let mask = tail;
    let [[c00, c01, c02], [c10, c11, c12], [c20, c21, c22], [c30, c31, c32]] = &mut c;
    // SAFETY: the loop reads A's 12 rows (the third vector masked) and B's 4 entries of
    // each of the `steps` columns (the caller's contract) and the mask; it writes only
    // the accumulators and its scratch registers.
    unsafe {
        std::arch::asm!(
            "2:",
            "vmovupd {a0}, ymmword ptr [{a}]",
            "vmovupd {a1}, ymmword ptr [{a} + 32]",
            "vmovupd {bj}, ymmword ptr [{m}]",
            "vmaskmovpd {a2}, {bj}, ymmword ptr [{a} + 64]",
            "vbroadcastsd {bj}, qword ptr [{b}]",
            "vfmadd231pd {c00}, {a0}, {bj}",
            "vfmadd231pd {c01}, {a1}, {bj}",
            "vfmadd231pd {c02}, {a2}, {bj}",
            "vbroadcastsd {bj}, qword ptr [{b} + 8]",
            "vfmadd231pd {c10}, {a0}, {bj}",
            "vfmadd231pd {c11}, {a1}, {bj}",
            "vfmadd231pd {c12}, {a2}, {bj}",
            "vbroadcastsd {bj}, qword ptr [{b} + 16]",
            "vfmadd231pd {c20}, {a0}, {bj}",
            "vfmadd231pd {c21}, {a1}, {bj}",
            "vfmadd231pd {c22}, {a2}, {bj}",
            "vbroadcastsd {bj}, qword ptr [{b} + 24]",
            "vfmadd231pd {c30}, {a0}, {bj}",
            "vfmadd231pd {c31}, {a1}, {bj}",
            "vfmadd231pd {c32}, {a2}, {bj}",
            "add {a}, {stride}",
            "add {b}, {stride}",
            "dec {k}",
            "jnz 2b",
            a = inout(reg) a => _,
            b = inout(reg) b => _,
            k = inout(reg) steps => _,
            stride = in(reg) ld * 8,
            m = in(reg) &mask,
            a0 = out(ymm_reg) _,
            a1 = out(ymm_reg) _,
            a2 = out(ymm_reg) _,
            bj = out(ymm_reg) _,
            c00 = inout(ymm_reg) *c00,
            c01 = inout(ymm_reg) *c01,
            c02 = inout(ymm_reg) *c02,
            c10 = inout(ymm_reg) *c10,
            c11 = inout(ymm_reg) *c11,
            c12 = inout(ymm_reg) *c12,
            c20 = inout(ymm_reg) *c20,
            c21 = inout(ymm_reg) *c21,
            c22 = inout(ymm_reg) *c22,
            c30 = inout(ymm_reg) *c30,
            c31 = inout(ymm_reg) *c31,
            c32 = inout(ymm_reg) *c32,
            options(nostack, readonly),
        );
    }
    c
}

/// The transpose of the 4 x 4 block whose rows are `r` (pairs within 128-bit lanes, then
/// the lanes).
#[target_feature(enable = "avx2")]
#[inline]
fn transpose4(r: [__m256d; 4]) -> [__m256d; 4] {
    let t0 = _mm256_unpacklo_pd(r[0], r[1]);
    let t1 = _mm256_unpackhi_pd(r[0], r[1]);
    let t2 = _mm256_unpacklo_pd(r[2], r[3]);
    let t3 = _mm256_unpackhi_pd(r[2], r[3]);
    [
        _mm256_permute2f128_pd::<0x20>(t0, t2),
        _mm256_permute2f128_pd::<0x20>(t1, t3),
        _mm256_permute2f128_pd::<0x31>(t0, t2),
        _mm256_permute2f128_pd::<0x31>(t1, t3),
    ]
}

simd_finish!(
    "avx2,fma",
    __m256d,
    _mm256_set1_pd,
    _mm256_setzero_pd,
    _mm256_sub_pd,
    _mm256_mul_pd,
    _mm256_fmadd_pd,
    _mm256_fnmadd_pd
);
