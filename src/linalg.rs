//! The one linear-algebra seam of the crate.
//!
//! Everything dense and cubic goes through here: Cholesky factorisation (with a jitter
//! retry), solves against the factor, the inverse from the factor, and the symmetric
//! eigendecomposition used by PCA. The backend is chosen here and nowhere else:
//! pure-Rust [faer] by default, LAPACK through `ndarray-linalg` with the
//! `openblas-system` or `netlib-system` feature. Algorithms above this module never
//! know which one runs.

use ndarray::{Array1, Array2, ArrayView2, ShapeBuilder};

use crate::error::{Error, Result};

mod products;
#[cfg(not(any(feature = "openblas-system", feature = "netlib-system")))]
mod small;
pub use products::{mat_mul, mat_mul_view, sym_mat_mul_t};

/// First jitter tried, relative to the mean diagonal of the matrix.
const JITTER_START: f64 = 1e-8;
/// Largest jitter tried, relative to the mean diagonal, before giving up.
const JITTER_MAX: f64 = 1e-2;

/// A Cholesky factor `A + jitter I = L L^T` of a symmetric positive definite matrix.
#[derive(Debug, Clone)]
pub struct Cholesky {
    /// Lower-triangular factor, column-major (Fortran) layout, which faer works on
    /// natively. Only the lower triangle is the factor: the strict upper part holds
    /// leftovers of the input or scratch values (never used; [`Cholesky::lower`] returns a
    /// clean copy).
    l: Array2<f64>,
    /// Jitter added to the diagonal to make the factorisation succeed (0 when none).
    jitter: f64,
    /// The backend's scratch memory, kept so that refactoring allocates nothing.
    scratch: backend::Scratch,
}

impl Cholesky {
    /// Factor `a` (symmetric, only its lower triangle is read). When the plain
    /// factorisation fails, retry with jitter `1e-8 x mean diagonal`, growing x10 up to
    /// `1e-2 x mean diagonal`, then report [`Error::NotPositiveDefinite`].
    pub fn factor(a: ArrayView2<'_, f64>, what: &'static str) -> Result<Self> {
        let mut c = Self::empty();
        c.refactor(a, what)?;
        Ok(c)
    }

    /// A 0 x 0 factor whose buffer [`Cholesky::refactor`] grows once: workspaces hold
    /// one so that repeated factorisations of same-sized matrices never allocate.
    pub fn empty() -> Self {
        Self { l: Array2::zeros((0, 0).f()), jitter: 0.0, scratch: backend::Scratch::default() }
    }

    /// Factor `a` into this factor's own buffer (reused when the size matches), with
    /// the jitter retry of [`Cholesky::factor`]. On error the factor is empty (0 x 0)
    /// until the next successful call.
    pub fn refactor(&mut self, a: ArrayView2<'_, f64>, what: &'static str) -> Result<()> {
        self.refactor_impl(a, 0.0, false, what)
    }

    /// [`Cholesky::refactor`] of `a + shift I` for a symmetric `a` given by one triangle:
    /// the lower one of a contiguous column-major `a`, else the upper one (entries
    /// (i, j), j >= i),
    /// the other never read (the kernels fill only that triangle). A contiguous `a` is
    /// copied as its memory lies (a plain copy, where reading one triangle of a row-major
    /// matrix into the column-major factor is a transposing one); the shift (a kernel's
    /// noise variance) is added on the copy.
    pub fn refactor_symmetric(
        &mut self,
        a: ArrayView2<'_, f64>,
        shift: f64,
        what: &'static str,
    ) -> Result<()> {
        self.refactor_impl(a, shift, true, what)
    }

    fn refactor_impl(
        &mut self,
        a: ArrayView2<'_, f64>,
        shift: f64,
        symmetric: bool,
        what: &'static str,
    ) -> Result<()> {
        let n = a.nrows();
        if a.ncols() != n {
            return Err(Error::Shape {
                what,
                expected: "a square matrix".into(),
                got: format!("{}x{}", a.nrows(), a.ncols()),
            });
        }
        if self.l.dim() != (n, n) {
            self.l = Array2::zeros((n, n).f());
        }
        self.jitter = 0.0;
        self.load(a, shift, 0.0, symmetric);
        if backend::cholesky_lower_in_place(&mut self.l, &mut self.scratch) {
            return Ok(());
        }
        // Only a failed factorisation pays for the finiteness pass: a non-finite entry of
        // the triangle read always reaches a pivot, so it cannot pass unseen.
        // A non-finite shift (a noise precision that under- or overflowed) makes every
        // diagonal entry of `a + shift I` non-finite: the first is reported.
        let finite = if !shift.is_finite() {
            Err(Error::NonFinite { what, row: 0, col: 0 })
        } else if symmetric {
            check_finite_triangle(what, a)
        } else {
            crate::error::check_finite(what, a)
        };
        if let Err(e) = finite {
            self.l = Array2::zeros((0, 0).f());
            return Err(e);
        }
        let mean_diag = (a.diag().sum() / n.max(1) as f64 + shift).abs().max(f64::MIN_POSITIVE);
        let mut rel = JITTER_START;
        while rel <= JITTER_MAX * (1.0 + 1e-12) {
            let jitter = rel * mean_diag;
            self.load(a, shift, jitter, symmetric);
            if backend::cholesky_lower_in_place(&mut self.l, &mut self.scratch) {
                self.jitter = jitter;
                return Ok(());
            }
            rel *= 10.0;
        }
        // No half-finished factor survives a failure: later solves see a size error.
        self.l = Array2::zeros((0, 0).f());
        Err(Error::NotPositiveDefinite { what, n, max_jitter: JITTER_MAX * mean_diag })
    }

    /// Copy `a + shift I + jitter I` (added in that order) into the factor's buffer: as
    /// its memory lies when `a` is column-major, or symmetric and contiguous; entry by
    /// entry otherwise (transposed when symmetric: its upper triangle is the one read).
    fn load(&mut self, a: ArrayView2<'_, f64>, shift: f64, jitter: f64, symmetric: bool) {
        let column_major = a.t().is_standard_layout();
        let same_memory = column_major || (symmetric && a.is_standard_layout());
        match (same_memory, a.as_slice_memory_order(), self.l.as_slice_memory_order_mut()) {
            (true, Some(src), Some(dst)) => dst.copy_from_slice(src),
            _ if symmetric => self.l.assign(&a.t()),
            _ => self.l.assign(&a),
        }
        for add in [shift, jitter] {
            if add != 0.0 {
                self.l.diag_mut().mapv_inplace(|v| v + add);
            }
        }
    }

    /// Matrix size.
    pub fn dim(&self) -> usize {
        self.l.nrows()
    }

    /// The jitter that was added to the diagonal (0 when the plain factorisation worked).
    pub fn jitter(&self) -> f64 {
        self.jitter
    }

    /// The lower-triangular factor L, as a copy with zeros above the diagonal (the
    /// factor's own buffer keeps leftovers there, which nothing reads).
    pub fn lower(&self) -> Array2<f64> {
        let mut l = self.l.clone();
        for (j, mut col) in l.columns_mut().into_iter().enumerate() {
            col.slice_mut(ndarray::s![..j]).fill(0.0);
        }
        l
    }

    /// ln |A| = 2 sum ln L_ii.
    pub fn log_det(&self) -> f64 {
        2.0 * self.l.diag().iter().map(|v| v.ln()).sum::<f64>()
    }

    fn check_rows(&self, what: &'static str, rows: usize, cols: usize) -> Result<()> {
        if rows != self.dim() {
            return Err(Error::Shape {
                what,
                expected: format!(
                    "{} rows (the factor is {}x{})",
                    self.dim(),
                    self.dim(),
                    self.dim()
                ),
                got: format!("{rows}x{cols}"),
            });
        }
        Ok(())
    }

    /// Solve A X = B in place (B is n x k; it is overwritten with X).
    pub fn solve_in_place(&self, b: &mut Array2<f64>) -> Result<()> {
        self.check_rows("right-hand side", b.nrows(), b.ncols())?;
        if !b.is_standard_layout() {
            *b = b.as_standard_layout().into_owned();
        }
        backend::cholesky_solve_in_place(&self.l, b);
        Ok(())
    }

    /// Solve L Z = B in place (the first half of a solve): `|Z|^2 = tr(B^T A^-1 B)`,
    /// so a quadratic form needs only this half.
    /// A column-major `b` (say the transpose of a row-major n x m buffer) is solved where
    /// it lies; other non-contiguous layouts are copied first.
    pub fn solve_lower_in_place(&self, b: &mut Array2<f64>) -> Result<()> {
        self.check_rows("right-hand side", b.nrows(), b.ncols())?;
        if !(b.is_standard_layout() || b.t().is_standard_layout()) {
            *b = b.as_standard_layout().into_owned();
        }
        backend::solve_lower_in_place(&self.l, b);
        Ok(())
    }

    /// Solve L^T X = Z in place (the second half of a solve, after
    /// [`Cholesky::solve_lower_in_place`]).
    /// Row- or column-major `b` is solved where it lies, as in
    /// [`Cholesky::solve_lower_in_place`].
    pub fn solve_upper_in_place(&self, b: &mut Array2<f64>) -> Result<()> {
        self.check_rows("right-hand side", b.nrows(), b.ncols())?;
        if !(b.is_standard_layout() || b.t().is_standard_layout()) {
            *b = b.as_standard_layout().into_owned();
        }
        backend::solve_upper_in_place(&self.l, b);
        Ok(())
    }

    /// Solve A X = B, returning X.
    pub fn solve(&self, b: ArrayView2<'_, f64>) -> Result<Array2<f64>> {
        let mut x = b.as_standard_layout().into_owned();
        self.solve_in_place(&mut x)?;
        Ok(x)
    }

    /// Solve A x = b for one vector.
    pub fn solve_vec(&self, b: &Array1<f64>) -> Result<Array1<f64>> {
        let x = self.solve(b.view().insert_axis(ndarray::Axis(1)))?;
        Ok(x.column(0).to_owned())
    }

    /// A^-1 from the factor, written into `out` (n x n). Needed only where every entry of
    /// the inverse is used (the trace terms of the likelihood gradient).
    pub fn inverse_into(&self, out: &mut Array2<f64>) -> Result<()> {
        self.check_inverse_buffer(out)?;
        backend::cholesky_inverse(&self.l, out);
        Ok(())
    }

    /// `alpha A^-1 - beta B B^T` from the factor, written into `out` (n x n; `b` is
    /// n x k): the likelihood gradient's dL/dK, `D/2 K^-1 - 1/2 (K^-1 Y)(K^-1 Y)^T`, in
    /// one call, so that only the symmetric product's lower half is formed (faer build
    /// with a finite alpha and `beta/alpha`, else the general product: by the
    /// small-matrix kernels in the same pass as the inverse, above them by faer's
    /// triangular product; a column-major `b` is read where it lies, other layouts are
    /// copied first).
    pub fn inverse_minus_outer_into(
        &self,
        alpha: f64,
        b: ArrayView2<'_, f64>,
        beta: f64,
        out: &mut Array2<f64>,
    ) -> Result<()> {
        self.inverse_minus_outer_impl(alpha, b, beta, out, true)
    }

    /// [`Cholesky::inverse_minus_outer_into`] for a consumer that reads only the upper
    /// triangle (entries (i, j), j >= i) of the symmetric result, as the kernels' chain
    /// rule does: the strict lower triangle of `out` (row-major, else [`Error::Shape`])
    /// may be left as it was, which above the small-matrix kernels saves the pass that
    /// mirrors faer's triangle.
    pub(crate) fn inverse_minus_outer_upper_into(
        &self,
        alpha: f64,
        b: ArrayView2<'_, f64>,
        beta: f64,
        out: &mut Array2<f64>,
    ) -> Result<()> {
        if !out.is_standard_layout() {
            return Err(Error::Shape {
                what: "inverse buffer",
                expected: "a row-major matrix".into(),
                got: format!("strides {:?}", out.strides()),
            });
        }
        self.inverse_minus_outer_impl(alpha, b, beta, out, false)
    }

    fn inverse_minus_outer_impl(
        &self,
        alpha: f64,
        b: ArrayView2<'_, f64>,
        beta: f64,
        out: &mut Array2<f64>,
        both_triangles: bool,
    ) -> Result<()> {
        self.check_rows("outer product operand", b.nrows(), b.ncols())?;
        self.check_inverse_buffer(out)?;
        if !backend::cholesky_inverse_minus_outer(&self.l, alpha, b, beta, out, both_triangles) {
            backend::cholesky_inverse(&self.l, out);
            mat_mul(-beta, b, b.t(), alpha, out)?;
        }
        Ok(())
    }

    /// [`Error::Shape`] unless `out` is a contiguous n x n matrix.
    fn check_inverse_buffer(&self, out: &Array2<f64>) -> Result<()> {
        self.check_rows("inverse buffer", out.nrows(), out.ncols())?;
        if out.ncols() != self.dim() || !(out.is_standard_layout() || out.t().is_standard_layout())
        {
            return Err(Error::Shape {
                what: "inverse buffer",
                expected: format!("a contiguous {}x{} matrix", self.dim(), self.dim()),
                got: format!("{}x{}", out.nrows(), out.ncols()),
            });
        }
        Ok(())
    }

    /// A^-1 from the factor.
    pub fn inverse(&self) -> Array2<f64> {
        let n = self.dim();
        let mut out = Array2::zeros((n, n));
        backend::cholesky_inverse(&self.l, &mut out);
        out
    }
}

/// [`Error::NonFinite`] at the first non-finite entry of the triangle that
/// [`Cholesky::refactor_symmetric`] reads (the lower one of a column-major `a`, else the
/// upper one).
fn check_finite_triangle(what: &'static str, a: ArrayView2<'_, f64>) -> Result<()> {
    let lower = a.t().is_standard_layout();
    for ((row, col), v) in a.indexed_iter() {
        let read = if lower { col <= row } else { col >= row };
        if read && !v.is_finite() {
            return Err(Error::NonFinite { what, row, col });
        }
    }
    Ok(())
}

/// Eigendecomposition of a symmetric matrix: eigenvalues in descending order and the
/// matching eigenvectors as columns.
pub fn symmetric_eigen_descending(a: ArrayView2<'_, f64>) -> Result<(Array1<f64>, Array2<f64>)> {
    let n = a.nrows();
    if a.ncols() != n {
        return Err(Error::Shape {
            what: "symmetric matrix",
            expected: "square".into(),
            got: format!("{}x{}", a.nrows(), a.ncols()),
        });
    }
    crate::error::check_finite("symmetric matrix", a)?;
    let (vals, vecs) = backend::symmetric_eigen_ascending(&a.as_standard_layout().into_owned())?;
    let mut order: Vec<usize> = (0..n).collect();
    order.reverse();
    let vals_desc = Array1::from_iter(order.iter().map(|&i| vals[i]));
    let mut vecs_desc = Array2::zeros((n, n));
    for (j, &i) in order.iter().enumerate() {
        vecs_desc.column_mut(j).assign(&vecs.column(i));
    }
    Ok((vals_desc, vecs_desc))
}

/// The name of the backend compiled in, for reports.
pub fn backend_name() -> &'static str {
    backend::NAME
}

#[cfg(not(any(feature = "openblas-system", feature = "netlib-system")))]
mod backend {
    //! Pure-Rust backend: faer, single-threaded (`Par::Seq`), zero-copy views of ndarray buffers.
    use faer::dyn_stack::{MemStack, StackReq};
    use faer::linalg::cholesky::llt;
    use faer::{MatMut, MatRef, Par, Side};
    use ndarray::{Array1, Array2, ArrayView2};
    use std::cell::RefCell;
    use std::mem::MaybeUninit;

    use super::products::faer_view;
    use super::small;
    use crate::error::{Error, Result};

    pub const NAME: &str = "faer (pure Rust)";

    /// A faer view of an owned (so contiguous, row- or column-major) matrix.
    fn view(a: &Array2<f64>) -> MatRef<'_, f64> {
        faer_view(&a.view()).expect("an owned 2-d array is row- or column-major")
    }

    fn view_mut(a: &mut Array2<f64>) -> MatMut<'_, f64> {
        let (r, c) = a.dim();
        if a.is_standard_layout() {
            MatMut::from_row_major_slice_mut(a.as_slice_mut().expect("standard layout"), r, c)
        } else {
            MatMut::from_column_major_slice_mut(
                a.as_slice_memory_order_mut().expect("contiguous"),
                r,
                c,
            )
        }
    }

    /// faer's scratch memory for the factorisation, grown to the largest size seen.
    #[derive(Debug, Clone, Default)]
    pub struct Scratch(Vec<MaybeUninit<u8>>);

    thread_local! {
        /// faer's scratch for the inverse (about n^2 values), grown to the largest size
        /// seen on the thread up to [`KEPT_INVERSE_SCRATCH`]: allocated per call (as
        /// `inverse_into` takes `&self`), its pages were faulted in anew at every
        /// evaluation (2 % of one at N = 1000).
        static INVERSE_SCRATCH: RefCell<Vec<MaybeUninit<u8>>> = const { RefCell::new(Vec::new()) };
    }

    /// Largest inverse scratch a thread keeps between calls (64 MiB: n of about 2900);
    /// a larger one is allocated for the call and freed, where the page faults cost
    /// little against the n^3 flops, so a thread does not hold a huge buffer for life.
    const KEPT_INVERSE_SCRATCH: usize = 64 << 20;

    /// `buf` grown to `req` (never shrunk), as faer's stack.
    fn grown(buf: &mut Vec<MaybeUninit<u8>>, req: StackReq) -> &mut MemStack {
        let bytes = req.unaligned_bytes_required();
        if buf.len() < bytes {
            buf.resize(bytes, MaybeUninit::new(0));
        }
        MemStack::new(buf)
    }

    /// Overwrite the lower triangle of `a` with its Cholesky factor (the strict upper
    /// part gets scratch values and is never used); false if not PD.
    pub fn cholesky_lower_in_place(a: &mut Array2<f64>, scratch: &mut Scratch) -> bool {
        let n = a.nrows();
        if let Some(isa) = small::Isa::for_size(n) {
            // The kernel reads its buffer as column-major: a row-major one would be read
            // through its upper triangle (O(1) check, release builds too).
            assert!(n < 2 || a.strides()[0] == 1, "the factor is column-major");
            // `small::factor` returns true only with every pivot positive and finite.
            return small::factor(isa, a.as_slice_memory_order_mut().expect("contiguous"), n);
        }
        let req = llt::factor::cholesky_in_place_scratch::<f64>(n, Par::Seq, Default::default());
        let ok = llt::factor::cholesky_in_place(
            view_mut(a),
            Default::default(),
            Par::Seq,
            grown(&mut scratch.0, req),
            Default::default(),
        )
        .is_ok();
        ok && a.diag().iter().all(|v| v.is_finite() && *v > 0.0)
    }

    pub fn solve_lower_in_place(l: &Array2<f64>, b: &mut Array2<f64>) {
        faer::linalg::triangular_solve::solve_lower_triangular_in_place(
            view(l),
            view_mut(b),
            Par::Seq,
        );
    }

    pub fn solve_upper_in_place(l: &Array2<f64>, b: &mut Array2<f64>) {
        faer::linalg::triangular_solve::solve_upper_triangular_in_place(
            view(l).transpose(),
            view_mut(b),
            Par::Seq,
        );
    }

    pub fn cholesky_solve_in_place(l: &Array2<f64>, b: &mut Array2<f64>) {
        solve_lower_in_place(l, b);
        solve_upper_in_place(l, b);
    }

    pub fn cholesky_inverse(l: &Array2<f64>, out: &mut Array2<f64>) {
        let n = l.nrows();
        let (lf, slice) = (view(l), out.as_slice_memory_order_mut().expect("contiguous"));
        if let Some(isa) = small::Isa::for_size(n) {
            let lc = l.as_slice_memory_order().expect("contiguous");
            assert!(n < 2 || lf.row_stride() == 1, "the factor is column-major");
            return small::inverse(isa, lc, n, slice);
        }
        faer_inverse_lower(lf, slice);
        small::mirror_lower(slice, n, 1.0);
    }

    /// faer's inverse from the factor `lf` into the lower triangle of a column-major
    /// view of `out` (the upper triangle of a row-major buffer: the inverse is
    /// symmetric); the strict other triangle is left as it was.
    fn faer_inverse_lower(lf: MatRef<'_, f64>, out: &mut [f64]) {
        let n = lf.nrows();
        let req = llt::inverse::inverse_scratch::<f64>(n, Par::Seq);
        let dst = MatMut::from_column_major_slice_mut(out, n, n);
        if req.unaligned_bytes_required() > KEPT_INVERSE_SCRATCH {
            llt::inverse::inverse(dst, lf, Par::Seq, grown(&mut Vec::new(), req));
            return;
        }
        INVERSE_SCRATCH.with(|buf| {
            llt::inverse::inverse(dst, lf, Par::Seq, grown(&mut buf.borrow_mut(), req));
        });
    }

    /// `alpha A^-1 - beta B B^T`: by the small-matrix kernels where they run; above
    /// them one triangle of faer's inverse, `-beta/alpha B B^T` added to it by faer's
    /// triangular product (half a general product's flops), then scaled by alpha in the
    /// pass that mirrors it (without `both_triangles`, only the upper triangle of a
    /// row-major `out` is written: no mirror). False for an alpha that is zero or not
    /// finite, or a ratio `-beta/alpha` that is not (the caller forms it from the
    /// inverse and a product). The ratio form rounds once more than the plain one and
    /// could overflow only for `|beta/alpha|` near the largest double (the likelihood's
    /// are D/2 and 1/2).
    pub fn cholesky_inverse_minus_outer(
        l: &Array2<f64>,
        alpha: f64,
        b: ArrayView2<'_, f64>,
        beta: f64,
        out: &mut Array2<f64>,
        both_triangles: bool,
    ) -> bool {
        let n = l.nrows();
        let Some(isa) = small::Isa::for_size(n) else {
            let ratio = -beta / alpha;
            if !(ratio.is_finite() && alpha.is_finite()) {
                return false;
            }
            let slice = out.as_slice_memory_order_mut().expect("contiguous");
            faer_inverse_lower(view(l), slice);
            add_lower_outer(ratio, b, slice);
            if both_triangles {
                small::mirror_lower(slice, n, alpha);
            } else {
                small::scale_lower(slice, n, alpha);
            }
            return true;
        };
        assert!(n < 2 || l.strides()[0] == 1, "the factor is column-major");
        let k = b.ncols();
        let owned;
        let bs = match (b.t().is_standard_layout(), b.to_slice_memory_order()) {
            (true, Some(s)) => s,
            _ => {
                owned = b.t().as_standard_layout().into_owned();
                owned.as_slice().expect("standard layout")
            }
        };
        let (lc, slice) = (
            l.as_slice_memory_order().expect("contiguous"),
            out.as_slice_memory_order_mut().expect("contiguous"),
        );
        small::inverse_minus_outer(isa, lc, n, alpha, Some((bs, k, beta)), slice);
        true
    }

    /// `out += c B B^T` on the lower triangle of the column-major n x n `out` (B n x k,
    /// row- or column-major; other layouts copied first), by faer's triangular product.
    fn add_lower_outer(c: f64, b: ArrayView2<'_, f64>, out: &mut [f64]) {
        use faer::linalg::matmul::triangular::{matmul, BlockStructure};
        let n = b.nrows();
        let owned;
        let bf = match faer_view(&b) {
            Some(v) => v,
            None => {
                owned = b.as_standard_layout().into_owned();
                view(&owned)
            }
        };
        let dst = MatMut::from_column_major_slice_mut(out, n, n);
        let (rect, lower) = (BlockStructure::Rectangular, BlockStructure::TriangularLower);
        matmul(dst, lower, faer::Accum::Add, bf, rect, bf.transpose(), rect, c, Par::Seq);
    }

    pub fn symmetric_eigen_ascending(a: &Array2<f64>) -> Result<(Array1<f64>, Array2<f64>)> {
        let n = a.nrows();
        let evd = view(a)
            .self_adjoint_eigen(Side::Lower)
            .map_err(|_| Error::NoConvergence { what: "symmetric eigendecomposition" })?;
        let s = evd.S();
        let u = evd.U();
        let vals = Array1::from_iter((0..n).map(|i| s[i]));
        let vecs = Array2::from_shape_fn((n, n), |(i, j)| u[(i, j)]);
        Ok((vals, vecs))
    }
}

#[cfg(any(feature = "openblas-system", feature = "netlib-system"))]
mod backend {
    //! LAPACK backend through ndarray-linalg.
    use ndarray::{Array1, Array2, ArrayView2};
    use ndarray_linalg::{Cholesky as _, Diag, Eigh, SolveTriangularInplace, UPLO};

    use crate::error::{Error, Result};

    pub const NAME: &str = "LAPACK (ndarray-linalg)";

    /// LAPACK needs no scratch from the caller.
    #[derive(Debug, Clone, Default)]
    pub struct Scratch;

    pub fn cholesky_lower_in_place(a: &mut Array2<f64>, _scratch: &mut Scratch) -> bool {
        match a.cholesky(UPLO::Lower) {
            Ok(l) if l.diag().iter().all(|v| v.is_finite() && *v > 0.0) => {
                a.assign(&l);
                true
            }
            _ => false,
        }
    }

    pub fn solve_lower_in_place(l: &Array2<f64>, b: &mut Array2<f64>) {
        l.solve_triangular_inplace(UPLO::Lower, Diag::NonUnit, b)
            .expect("triangular solve with a valid factor");
    }

    pub fn solve_upper_in_place(l: &Array2<f64>, b: &mut Array2<f64>) {
        l.t()
            .solve_triangular_inplace(UPLO::Upper, Diag::NonUnit, b)
            .expect("triangular solve with a valid factor");
    }

    pub fn cholesky_solve_in_place(l: &Array2<f64>, b: &mut Array2<f64>) {
        solve_lower_in_place(l, b);
        solve_upper_in_place(l, b);
    }

    pub fn cholesky_inverse(l: &Array2<f64>, out: &mut Array2<f64>) {
        out.fill(0.0);
        out.diag_mut().fill(1.0);
        cholesky_solve_in_place(l, out);
        let n = l.nrows();
        for i in 0..n {
            for j in (i + 1)..n {
                let m = 0.5 * (out[[i, j]] + out[[j, i]]);
                out[[i, j]] = m;
                out[[j, i]] = m;
            }
        }
    }

    /// LAPACK has no fused form: the caller forms it from the inverse and a product.
    pub fn cholesky_inverse_minus_outer(
        _l: &Array2<f64>,
        _alpha: f64,
        _b: ArrayView2<'_, f64>,
        _beta: f64,
        _out: &mut Array2<f64>,
        _both_triangles: bool,
    ) -> bool {
        false
    }

    pub fn symmetric_eigen_ascending(a: &Array2<f64>) -> Result<(Array1<f64>, Array2<f64>)> {
        a.eigh(UPLO::Lower)
            .map_err(|_| Error::NoConvergence { what: "symmetric eigendecomposition" })
    }
}

#[cfg(test)]
mod tests;
