//! The crate's own Cholesky factorisation and inverse from the factor for small matrices
//! (n up to `AVX512_MAX` on a processor with AVX-512F, `AVX2_MAX` with AVX2 and FMA),
//! where faer's blocked code reaches only 15-18 GFLOP/s (at n = 130 the objective's two
//! factorisations and two inverses were two thirds of an evaluation).
//!
//! Both work on column-major n x n buffers in block columns of [`NB`] columns. Nearly all
//! flops are one product, `acc = A B^T` over a row tile of up to [`MR`] rows and the
//! block's columns, where A and B are row ranges of column-major buffers (each step of
//! the inner size is one column: contiguous rows of A, a few entries of B broadcast);
//! the tile then finishes its rows in registers ([`Epilogue`]): subtract, or subtract
//! and solve against the diagonal block, or multiply by an upper-triangular block. The
//! tile runs as an AVX-512 micro-kernel (24 x 8 accumulators in registers, masked loads
//! for a short last tile) where the processor has AVX-512F, as an AVX2 + FMA one (tiles
//! of 12 rows, each column block of 8 as two passes of 12 x 4 accumulators) where it has
//! those, else portably.
//!
//! - Factor (left-looking): for each block column J, `A[J.., J] -= L[J.., ..J] L[J, ..J]^T`,
//!   the nb x nb diagonal block factored by scalar code, the rows below solved against it.
//! - Inverse: `W^T = L^-T` block column by block column
//!   (`W^T[..J, J] = -W^T[..J, ..J] L[J, ..J]^T W^T[J, J]`), then `A^-1 = W^T W`, lower
//!   block columns, each upper block stored transposed from the same registers (no
//!   mirror pass). Triangular zeros are skipped per tile (the inner size of a
//!   tile starts at its first row), so each half costs n^3/3 flops, as faer's.

// Triangular loops over block indices (`t[j][d]` for d < j) read as the formulas do.
#![allow(clippy::needless_range_loop)]

use std::cell::RefCell;

/// The SIMD tiles' run loop: each tile of `$rows` rows (from `Job::tiles`) dispatched
/// to `$tile::<MV, NR>`, the micro-kernel of its shape (MV vectors of `$lanes` rows,
/// NR columns). One list of shapes for every SIMD tile.
#[cfg(target_arch = "x86_64")]
macro_rules! run_tiles {
    ($job:expr, $rows:expr, $lanes:expr, $tile:ident) => {{
        let job: &Job<'_> = $job;
        debug_assert!(job.nr >= 1 && job.nr <= NB);
        for (r0, rows, k0) in job.tiles($rows) {
            let mv = rows.div_ceil($lanes);
            shape_match!($tile, job, r0, rows, k0, mv;
                1 1, 1 2, 1 3, 1 4, 1 5, 1 6, 1 7, 1 8,
                2 1, 2 2, 2 3, 2 4, 2 5, 2 6, 2 7, 2 8,
                3 1, 3 2, 3 3, 3 4, 3 5, 3 6, 3 7, 3 8);
        }
    }};
}

/// `run_tiles`'s match from (vectors, columns) to the micro-kernel of that shape.
#[cfg(target_arch = "x86_64")]
macro_rules! shape_match {
    ($tile:ident, $job:ident, $r0:ident, $rows:ident, $k0:ident, $mv:ident;
     $($m:literal $n:literal),*) => {
        match ($mv, $job.nr) {
            // SAFETY: the caller's contract, with rows <= lanes MV and nr <= NB.
            $(($m, $n) => unsafe { $tile::<$m, $n>($job, $r0, $rows, $k0) },)*
            _ => unreachable!("tile of {} rows x {} columns", $rows, $job.nr),
        }
    };
}

/// The SIMD tiles' `Epilogue` on one vector of rows (`finish_row`'s arithmetic, with
/// fused multiply-adds), defined once for each vector type from its intrinsics: `x`
/// holds `acc` and becomes what is stored; `c(j)` loads C's column j.
#[cfg(target_arch = "x86_64")]
macro_rules! simd_finish {
    ($feature:literal, $v:ty, $set1:ident, $zero:ident, $sub:ident, $mul:ident,
     $fmadd:ident, $fnmadd:ident) => {
        #[target_feature(enable = $feature)]
        #[inline]
        fn finish<const NR: usize>(epi: Epilogue<'_>, x: &mut [$v; NR], c: impl Fn(usize) -> $v) {
            match epi {
                Epilogue::Sub => (0..NR).for_each(|j| x[j] = $sub(c(j), x[j])),
                Epilogue::SubSolve { t, inv } => {
                    for j in 0..NR {
                        let mut y = $sub(c(j), x[j]);
                        for d in 0..j {
                            y = $fnmadd(x[d], $set1(t[j][d]), y);
                        }
                        x[j] = $mul(y, $set1(inv[j]));
                    }
                }
                Epilogue::NegMulUpper { u } => {
                    for j in (0..NR).rev() {
                        let mut y = $mul(x[j], $set1(u[j][j]));
                        for d in 0..j {
                            y = $fmadd(x[d], $set1(u[d][j]), y);
                        }
                        x[j] = $sub($zero(), y);
                    }
                }
                Epilogue::Scale(s) => {
                    let s = $set1(s);
                    (0..NR).for_each(|j| x[j] = $mul(x[j], s));
                }
                Epilogue::SubScaled(s) => {
                    let s = $set1(s);
                    (0..NR).for_each(|j| x[j] = $fnmadd(x[j], s, c(j)));
                }
            }
        }
    };
}

#[cfg(target_arch = "x86_64")]
mod avx2;
#[cfg(target_arch = "x86_64")]
mod avx512;
#[cfg(test)]
mod tests;

/// Largest n factored and inverted here by the AVX-512 tile (faer above): measured with
/// `examples/chol_kernels.rs` (docs/performance.md, the dense section).
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))] // the tests read it everywhere
const AVX512_MAX: usize = 384;
/// Largest n for the AVX2 + FMA tile (faer above), measured likewise on an AMD EPYC
/// (Zen 3) (docs/performance.md, the AVX2 section).
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
const AVX2_MAX: usize = 352;
/// Largest n for the portable tile (0: faer is faster everywhere, measured likewise).
const PORTABLE_MAX: usize = 0;
/// Columns of a block column (and of a tile).
pub(super) const NB: usize = 8;
/// Rows of a tile (three AVX-512 vectors; the AVX2 tile runs 12-row halves), and so the
/// rows below W^T's diagonal that the inverse zeroes (MR - 1).
pub(super) const MR: usize = 24;

/// An nb x nb block, `b[row][col]`.
pub(super) type Block = [[f64; NB]; NB];

/// Which implementation of the tile runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Isa {
    /// Plain Rust (any processor; the reference of the SIMD tests).
    Portable,
    /// The AVX-512F micro-kernel (only detection makes the token, so the variant exists
    /// only where the processor has AVX-512F).
    #[cfg(target_arch = "x86_64")]
    Avx512(Avx512Detected),
    /// The AVX2 + FMA micro-kernel (only detection makes the token: chosen by
    /// [`Isa::detect`] where AVX-512F is missing; the tests also run it on AVX-512
    /// processors).
    #[cfg(target_arch = "x86_64")]
    Avx2(Avx2Detected),
}

/// Proof that AVX-512F was detected at run time (private field: made in this module
/// only, after detection). One token type per instruction set, so one cannot stand in
/// for the other.
#[cfg(target_arch = "x86_64")]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Avx512Detected(());

/// Proof that AVX2 and FMA were detected at run time (as [`Avx512Detected`]).
#[cfg(target_arch = "x86_64")]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Avx2Detected(());

#[cfg(target_arch = "x86_64")]
impl Avx2Detected {
    /// The token where the processor has AVX2 and FMA.
    fn detect() -> Option<Self> {
        (std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma"))
            .then_some(Avx2Detected(()))
    }
}

impl Isa {
    /// The fastest implementation this processor runs.
    pub(super) fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx512f") {
            return Isa::Avx512(Avx512Detected(()));
        }
        #[cfg(target_arch = "x86_64")]
        if let Some(token) = Avx2Detected::detect() {
            return Isa::Avx2(token);
        }
        Isa::Portable
    }

    /// Largest n this implementation factors and inverts (faer above).
    pub(super) fn max_size(self) -> usize {
        match self {
            Isa::Portable => PORTABLE_MAX,
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512(_) => AVX512_MAX,
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2(_) => AVX2_MAX,
        }
    }

    /// The implementation to use for an n x n matrix, or `None` where faer is faster.
    pub(super) fn for_size(n: usize) -> Option<Self> {
        let isa = Self::detect();
        (n <= isa.max_size()).then_some(isa)
    }
}

/// What a tile does with its product `acc = A B^T` before storing it in C.
#[derive(Debug, Clone, Copy)]
pub(super) enum Epilogue<'a> {
    /// `C -= acc`.
    Sub,
    /// `C = (C - acc) T^-T` for the lower-triangular diagonal block `t` (`t[c][d]`,
    /// d <= c), given with the reciprocals of its diagonal `inv`.
    SubSolve { t: &'a Block, inv: &'a [f64; NB] },
    /// `C = -acc U` for the upper-triangular block `u` (`u[d][c]`, d <= c).
    NegMulUpper { u: &'a Block },
    /// `C = s acc` (`s = 1`: a plain store, exact).
    Scale(f64),
    /// `C -= s acc` (one fused multiply-add in the SIMD tiles).
    SubScaled(f64),
}

/// One tiled product over column-major buffers that share the leading dimension `ld`:
/// `C (m x nr) <- epi(A (m x k) B (nr x k)^T)`, the inner size running over columns
/// `k0..k_end`, where `k0` is 0, or with `k_from_row = Some(base)` `base + r0` for the
/// tile whose first row is `r0` (A is zero left of that column in every row of the tile).
#[derive(Debug, Clone, Copy)]
pub(super) struct Job<'a> {
    /// Rows of A and C.
    m: usize,
    /// Columns of C (rows of B), at most [`NB`].
    nr: usize,
    /// End of the inner size (columns of A and B).
    k_end: usize,
    /// `Some(base)`: a tile's inner size starts at `base + r0` (A is zero left of it).
    k_from_row: Option<usize>,
    /// First entry of A.
    a: *const f64,
    /// First entry of B.
    b: *const f64,
    /// First entry of C.
    c: *mut f64,
    /// The buffers' leading dimension (column stride).
    ld: usize,
    /// What the tile does with its product.
    epi: Epilogue<'a>,
    /// Also store the finished tile's transpose (entry (i, j) of C at `c + j + i ld` as
    /// well): the symmetric inverse's upper blocks, written while the tile is in
    /// registers instead of by a mirror pass over the whole matrix.
    mirror: bool,
}

impl Job<'_> {
    /// The tiles of `mr` rows (at most [`MR`]: the zeros below the inverse's diagonal
    /// are written for MR), as (first row, rows, first column of the inner size).
    pub(super) fn tiles(&self, mr: usize) -> impl Iterator<Item = (usize, usize, usize)> + '_ {
        debug_assert!(mr <= MR);
        (0..self.m).step_by(mr).map(move |r0| {
            let k0 = self.k_from_row.map_or(0, |base| (base + r0).min(self.k_end));
            (r0, mr.min(self.m - r0), k0)
        })
    }
}

/// Run `job` on `isa`.
///
/// # Safety
/// Every entry of A, B and C the job names (rows `..m`, inner columns `k0..k_end`, C's
/// `nr` columns; with `mirror`, also C's transposed region, rows `..nr` of columns `..m`)
/// lies in a live allocation, C's entries overlap neither A's nor B's, and nothing else
/// accesses C meanwhile.
unsafe fn run(isa: Isa, job: &Job<'_>) {
    match isa {
        // SAFETY: the caller's contract; the variant exists only where it was detected.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512(_) => unsafe { avx512::run(job) },
        // SAFETY: the caller's contract; the variant exists only where it was detected.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2(_) => unsafe { avx2::run(job) },
        // SAFETY: the caller's contract.
        Isa::Portable => unsafe { run_portable(job) },
    }
}

/// The portable tile loop: [`run`]'s arithmetic in the same order, without fused
/// multiply-adds.
///
/// # Safety
/// As [`run`].
unsafe fn run_portable(job: &Job<'_>) {
    let ld = job.ld;
    for (r0, rows, k0) in job.tiles(MR) {
        let mut acc = [[0.0f64; MR]; NB];
        for p in k0..job.k_end {
            // SAFETY: rows r0..r0 + rows of column p of A and entries ..nr of column p of
            // B are inside the job (the caller's contract).
            let (ap, bp) = unsafe { (job.a.add(r0 + p * ld), job.b.add(p * ld)) };
            for (j, accj) in acc.iter_mut().enumerate().take(job.nr) {
                let bj = unsafe { *bp.add(j) };
                for (i, v) in accj.iter_mut().enumerate().take(rows) {
                    *v += unsafe { *ap.add(i) } * bj;
                }
            }
        }
        // The finished rows, stored transposed only once every row of the tile has read
        // C (a transposed row of the diagonal block lands on a later row).
        let mut done = [[0.0f64; NB]; MR];
        for (i, x) in done.iter_mut().enumerate().take(rows) {
            // SAFETY: row r0 + i of C's columns ..nr is inside the job and C is ours.
            let cp = unsafe { job.c.add(r0 + i) };
            for (j, xj) in x.iter_mut().enumerate().take(job.nr) {
                *xj = acc[j][i];
            }
            let mut y = [0.0f64; NB];
            if matches!(job.epi, Epilogue::Sub | Epilogue::SubSolve { .. } | Epilogue::SubScaled(_))
            {
                for (j, yj) in y.iter_mut().enumerate().take(job.nr) {
                    *yj = unsafe { *cp.add(j * ld) };
                }
            }
            finish_row(job.epi, job.nr, x, &y);
            for (j, xj) in x.iter().enumerate().take(job.nr) {
                unsafe { *cp.add(j * ld) = *xj };
            }
        }
        if job.mirror {
            for (i, x) in done.iter().enumerate().take(rows) {
                // SAFETY: the transposed entries are inside the job (the caller's contract).
                let tp = unsafe { job.c.add((r0 + i) * ld) };
                for (j, xj) in x.iter().enumerate().take(job.nr) {
                    unsafe { *tp.add(j) = *xj };
                }
            }
        }
    }
}

/// [`Epilogue`] on one row: `x` holds the row of `acc` and becomes the row stored, `c`
/// the row of C as it was (read only by the subtracting epilogues).
fn finish_row(epi: Epilogue<'_>, nr: usize, x: &mut [f64; NB], c: &[f64; NB]) {
    match epi {
        Epilogue::Sub => (0..nr).for_each(|j| x[j] = c[j] - x[j]),
        Epilogue::SubSolve { t, inv } => {
            for j in 0..nr {
                let mut y = c[j] - x[j];
                for d in 0..j {
                    y -= x[d] * t[j][d];
                }
                x[j] = y * inv[j];
            }
        }
        Epilogue::NegMulUpper { u } => {
            for j in (0..nr).rev() {
                let mut y = x[j] * u[j][j];
                for d in 0..j {
                    y += x[d] * u[d][j];
                }
                x[j] = -y;
            }
        }
        Epilogue::Scale(s) => (0..nr).for_each(|j| x[j] *= s),
        Epilogue::SubScaled(s) => (0..nr).for_each(|j| x[j] = c[j] - s * x[j]),
    }
}

/// Overwrite the lower triangle of the column-major n x n matrix in `a` with its
/// Cholesky factor (the strict upper part of the diagonal blocks is read and overwritten
/// with scratch values, the rest of it is left as it was; no lower-triangle result
/// depends on it). False at the first pivot that is not positive and finite.
pub(super) fn factor(isa: Isa, a: &mut [f64], n: usize) -> bool {
    assert_eq!(a.len(), n * n, "factor buffer");
    for j0 in (0..n).step_by(NB) {
        let nb = NB.min(n - j0);
        let p = a.as_mut_ptr();
        // SAFETY (both jobs): A and B are rows j0.. of columns ..j0, C rows j0.. of
        // columns j0..j0 + nb, all inside the n x n buffer; C's columns are not A's or B's.
        let diag = Job {
            m: nb,
            nr: nb,
            k_end: j0,
            k_from_row: None,
            a: unsafe { p.add(j0) },
            b: unsafe { p.add(j0) },
            c: unsafe { p.add(j0 + j0 * n) },
            ld: n,
            epi: Epilogue::Sub,
            mirror: false,
        };
        unsafe { run(isa, &diag) };
        let Some((t, inv)) = factor_diagonal(a, n, j0, nb) else {
            return false;
        };
        if j0 + nb < n {
            let p = a.as_mut_ptr();
            let below = Job {
                m: n - j0 - nb,
                a: unsafe { p.add(j0 + nb) },
                c: unsafe { p.add(j0 + nb + j0 * n) },
                epi: Epilogue::SubSolve { t: &t, inv: &inv },
                b: unsafe { p.add(j0) },
                ..diag
            };
            unsafe { run(isa, &below) };
        }
    }
    true
}

/// Factor the (already updated) nb x nb diagonal block at (j0, j0) in place; returns it
/// and the reciprocals of its diagonal, or `None` at a pivot that is not positive and
/// finite.
fn factor_diagonal(a: &mut [f64], n: usize, j0: usize, nb: usize) -> Option<(Block, [f64; NB])> {
    let mut t = [[0.0f64; NB]; NB];
    let mut inv = [0.0f64; NB];
    let at = |r: usize, c: usize| j0 + r + (j0 + c) * n;
    for c in 0..nb {
        let mut d = a[at(c, c)];
        for p in 0..c {
            d -= t[c][p] * t[c][p];
        }
        if !(d > 0.0 && d.is_finite()) {
            return None;
        }
        let s = d.sqrt();
        (t[c][c], inv[c], a[at(c, c)]) = (s, 1.0 / s, s);
        for r in c + 1..nb {
            let mut v = a[at(r, c)];
            for p in 0..c {
                v -= t[r][p] * t[c][p];
            }
            t[r][c] = v * inv[c];
            a[at(r, c)] = t[r][c];
        }
    }
    Some((t, inv))
}

thread_local! {
    /// The inverse's n x n scratch (`W^T`), grown to the largest size seen on the thread.
    static SCRATCH: RefCell<Vec<f64>> = const { RefCell::new(Vec::new()) };
}

/// `A^-1` from the factor `l` (column-major n x n, lower triangle read) into `out`
/// (n x n, contiguous, either order: it is symmetric).
pub(super) fn inverse(isa: Isa, l: &[f64], n: usize, out: &mut [f64]) {
    inverse_minus_outer(isa, l, n, 1.0, None, out);
}

/// `alpha A^-1 - beta B B^T` from the factor `l` (column-major n x n) into `out` (n x n,
/// contiguous, either order: it is symmetric), with `outer = Some((b, k, beta))` for a
/// column-major n x k `b`, else `alpha A^-1`: the likelihood gradient's dL/dK. The
/// product's lower blocks are subtracted from the inverse's before their transposed
/// store, so `B B^T` costs half the flops of a general product and no pass of its own.
pub(super) fn inverse_minus_outer(
    isa: Isa,
    l: &[f64],
    n: usize,
    alpha: f64,
    outer: Option<(&[f64], usize, f64)>,
    out: &mut [f64],
) {
    assert!(l.len() == n * n && out.len() == n * n, "inverse buffers");
    if let Some((b, k, _)) = outer {
        assert_eq!(b.len(), n * k, "outer product operand");
    }
    // B with no columns adds nothing (and has no entry to point at).
    let outer = outer.filter(|o| o.1 > 0);
    SCRATCH.with(|s| {
        let mut wt = s.borrow_mut();
        if wt.len() < n * n {
            wt.resize(n * n, 0.0);
        }
        let wt = &mut wt[..n * n];
        upper_inverse(isa, l, n, wt);
        let (w, o) = (wt.as_ptr(), out.as_mut_ptr());
        for j0 in (0..n).step_by(NB) {
            // SAFETY: A and B are rows j0.. of W^T (then of `b`, n x k with the same
            // leading dimension), C rows j0.. of columns j0..j0 + nb of `out` (and, in
            // the last job, its transpose: rows j0..j0 + nb of columns j0..), a
            // different buffer. The diagonal block is stored both ways with the same
            // values (its entries (i, j) and (j, i) are the same sums in the same order).
            let job = Job {
                m: n - j0,
                nr: NB.min(n - j0),
                k_end: n,
                k_from_row: Some(j0),
                a: unsafe { w.add(j0) },
                b: unsafe { w.add(j0) },
                c: unsafe { o.add(j0 + j0 * n) },
                ld: n,
                epi: Epilogue::Scale(alpha),
                mirror: outer.is_none(),
            };
            unsafe { run(isa, &job) };
            if let Some((b, k, beta)) = outer {
                let bp = unsafe { b.as_ptr().add(j0) };
                let sub = Job {
                    k_end: k,
                    k_from_row: None,
                    a: bp,
                    b: bp,
                    epi: Epilogue::SubScaled(beta),
                    mirror: true,
                    ..job
                };
                unsafe { run(isa, &sub) };
            }
        }
    });
}

/// `W^T = L^-T` (upper triangular, zeros in the MR - 1 rows below the diagonal, the rest
/// below it left as it was) into `wt`, block column by
/// block column: the diagonal block by [`upper_inverse_diagonal`], the rows above it
/// `-W^T[..J, ..J] L[J, ..J]^T W^T[J, J]` by one tiled job.
fn upper_inverse(isa: Isa, l: &[f64], n: usize, wt: &mut [f64]) {
    for j0 in (0..n).step_by(NB) {
        let nb = NB.min(n - j0);
        let u = upper_inverse_diagonal(l, n, j0, nb);
        for c in 0..nb {
            let col = &mut wt[(j0 + c) * n..(j0 + c + 1) * n];
            for r in 0..nb {
                col[j0 + r] = if r <= c { u[r][c] } else { 0.0 };
            }
            // A tile reads at most MR - 1 rows below the diagonal of a column (its inner
            // size starts at its first row): only those zeros are ever read.
            col[j0 + nb..n.min(j0 + c + MR)].fill(0.0);
        }
        if j0 > 0 {
            let w = wt.as_mut_ptr();
            // SAFETY: A is rows ..j0 of columns ..j0 of W^T, C the same rows of columns
            // j0..j0 + nb (disjoint), B rows j0..j0 + nb of columns ..j0 of `l`.
            let job = Job {
                m: j0,
                nr: nb,
                k_end: j0,
                k_from_row: Some(0),
                a: w,
                b: unsafe { l.as_ptr().add(j0) },
                c: unsafe { w.add(j0 * n) },
                ld: n,
                epi: Epilogue::NegMulUpper { u: &u },
                mirror: false,
            };
            unsafe { run(isa, &job) };
        }
    }
}

/// `L[J, J]^-T` of the nb x nb diagonal block at (j0, j0) of the factor `l`, as `u[d][c]`
/// (d <= c; zero below the diagonal).
fn upper_inverse_diagonal(l: &[f64], n: usize, j0: usize, nb: usize) -> Block {
    let at = |r: usize, c: usize| l[j0 + r + (j0 + c) * n];
    // w = L[J, J]^-1, lower, column by column; u is its transpose.
    let mut w = [[0.0f64; NB]; NB];
    for c in 0..nb {
        w[c][c] = 1.0 / at(c, c);
        for r in c + 1..nb {
            let mut s = 0.0;
            for p in c..r {
                s += at(r, p) * w[p][c];
            }
            w[r][c] = -s / at(r, r);
        }
    }
    let mut u = [[0.0f64; NB]; NB];
    for c in 0..nb {
        for d in 0..=c {
            u[d][c] = w[c][d];
        }
    }
    u
}

/// Scale the lower triangle of the column-major n x n matrix in `m` by `scale`, column
/// by column (the other triangle left as it was).
pub(super) fn scale_lower(m: &mut [f64], n: usize, scale: f64) {
    for (j, col) in m.chunks_exact_mut(n).enumerate() {
        col[j..].iter_mut().for_each(|v| *v *= scale);
    }
}

/// Scale the lower triangle of the column-major n x n matrix in `m` by `scale` (not at
/// all for a scale of one) and copy it onto its upper triangle, in 32 x 32 tiles (a
/// row-by-row mirror strides through the whole buffer; the scaling rides on that pass).
pub(super) fn mirror_lower(m: &mut [f64], n: usize, scale: f64) {
    const T: usize = 32;
    for jb in (0..n).step_by(T) {
        for ib in (jb..n).step_by(T) {
            for j in jb..(jb + T).min(n) {
                let rows = ib.max(j)..(ib + T).min(n);
                if scale != 1.0 {
                    m[j * n + rows.start..j * n + rows.end].iter_mut().for_each(|v| *v *= scale);
                }
                for i in rows.start.max(j + 1)..rows.end {
                    m[i * n + j] = m[j * n + i];
                }
            }
        }
    }
}
