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
pub use products::{mat_mul, mat_mul_view, sym_mat_mul_t};

/// First jitter tried, relative to the mean diagonal of the matrix.
const JITTER_START: f64 = 1e-8;
/// Largest jitter tried, relative to the mean diagonal, before giving up.
const JITTER_MAX: f64 = 1e-2;

/// A Cholesky factor `A + jitter I = L L^T` of a symmetric positive definite matrix.
#[derive(Debug, Clone)]
pub struct Cholesky {
    /// Lower-triangular factor, column-major (Fortran) layout, which faer works on
    /// natively; the strict upper part is zero.
    l: Array2<f64>,
    /// Jitter added to the diagonal to make the factorisation succeed (0 when none).
    jitter: f64,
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
        Self { l: Array2::zeros((0, 0).f()), jitter: 0.0 }
    }

    /// Factor `a` into this factor's own buffer (reused when the size matches), with
    /// the jitter retry of [`Cholesky::factor`]. On error the factor is empty (0 x 0)
    /// until the next successful call.
    pub fn refactor(&mut self, a: ArrayView2<'_, f64>, what: &'static str) -> Result<()> {
        let n = a.nrows();
        if a.ncols() != n {
            return Err(Error::Shape {
                what,
                expected: "a square matrix".into(),
                got: format!("{}x{}", a.nrows(), a.ncols()),
            });
        }
        crate::error::check_finite(what, a)?;
        if self.l.dim() != (n, n) {
            self.l = Array2::zeros((n, n).f());
        }
        self.jitter = 0.0;
        self.l.assign(&a);
        if backend::cholesky_lower_in_place(&mut self.l) {
            return Ok(());
        }
        let mean_diag = (a.diag().sum() / n.max(1) as f64).abs().max(f64::MIN_POSITIVE);
        let mut rel = JITTER_START;
        while rel <= JITTER_MAX * (1.0 + 1e-12) {
            let jitter = rel * mean_diag;
            self.l.assign(&a);
            self.l.diag_mut().mapv_inplace(|v| v + jitter);
            if backend::cholesky_lower_in_place(&mut self.l) {
                self.jitter = jitter;
                return Ok(());
            }
            rel *= 10.0;
        }
        // No half-finished factor survives a failure: later solves see a size error.
        self.l = Array2::zeros((0, 0).f());
        Err(Error::NotPositiveDefinite { what, n, max_jitter: JITTER_MAX * mean_diag })
    }

    /// Matrix size.
    pub fn dim(&self) -> usize {
        self.l.nrows()
    }

    /// The jitter that was added to the diagonal (0 when the plain factorisation worked).
    pub fn jitter(&self) -> f64 {
        self.jitter
    }

    /// The lower-triangular factor L.
    pub fn lower(&self) -> ArrayView2<'_, f64> {
        self.l.view()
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
        self.check_rows("inverse buffer", out.nrows(), out.ncols())?;
        if out.ncols() != self.dim() || !(out.is_standard_layout() || out.t().is_standard_layout())
        {
            return Err(Error::Shape {
                what: "inverse buffer",
                expected: format!("a contiguous {}x{} matrix", self.dim(), self.dim()),
                got: format!("{}x{}", out.nrows(), out.ncols()),
            });
        }
        backend::cholesky_inverse(&self.l, out);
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
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::linalg::cholesky::llt;
    use faer::{MatMut, MatRef, Par, Side};
    use ndarray::{Array1, Array2};

    use crate::error::{Error, Result};

    pub const NAME: &str = "faer (pure Rust)";

    /// A faer view of a contiguous ndarray matrix, row- or column-major.
    fn view(a: &Array2<f64>) -> MatRef<'_, f64> {
        let (r, c) = a.dim();
        if a.is_standard_layout() {
            MatRef::from_row_major_slice(a.as_slice().expect("standard layout"), r, c)
        } else {
            MatRef::from_column_major_slice(a.as_slice_memory_order().expect("contiguous"), r, c)
        }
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

    /// Overwrite `a` with its lower Cholesky factor (upper part zeroed); false if not PD.
    pub fn cholesky_lower_in_place(a: &mut Array2<f64>) -> bool {
        let n = a.nrows();
        let req = llt::factor::cholesky_in_place_scratch::<f64>(n, Par::Seq, Default::default());
        let mut buf = MemBuffer::new(req);
        let ok = llt::factor::cholesky_in_place(
            view_mut(a),
            Default::default(),
            Par::Seq,
            MemStack::new(&mut buf),
            Default::default(),
        )
        .is_ok();
        if !ok {
            return false;
        }
        zero_strict_upper(a);
        a.diag().iter().all(|v| v.is_finite() && *v > 0.0)
    }

    /// Zero the strict upper triangle, in memory order.
    fn zero_strict_upper(a: &mut Array2<f64>) {
        if a.is_standard_layout() {
            for (i, mut row) in a.rows_mut().into_iter().enumerate() {
                row.slice_mut(ndarray::s![i + 1..]).fill(0.0);
            }
        } else {
            for j in 0..a.ncols() {
                a.column_mut(j).slice_mut(ndarray::s![..j]).fill(0.0);
            }
        }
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
        let mut buf = MemBuffer::new(llt::inverse::inverse_scratch::<f64>(n, Par::Seq));
        // The inverse is symmetric: let faer fill the lower triangle of a column-major view
        // of `out` (the upper triangle of a row-major buffer), then mirror it.
        let slice = out.as_slice_memory_order_mut().expect("contiguous");
        llt::inverse::inverse(
            MatMut::from_column_major_slice_mut(slice, n, n),
            view(l),
            Par::Seq,
            MemStack::new(&mut buf),
        );
        let upper_filled = out.is_standard_layout();
        for i in 0..n {
            for j in (i + 1)..n {
                if upper_filled {
                    out[[j, i]] = out[[i, j]];
                } else {
                    out[[i, j]] = out[[j, i]];
                }
            }
        }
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
    use ndarray::{Array1, Array2};
    use ndarray_linalg::{Cholesky as _, Diag, Eigh, SolveTriangularInplace, UPLO};

    use crate::error::{Error, Result};

    pub const NAME: &str = "LAPACK (ndarray-linalg)";

    pub fn cholesky_lower_in_place(a: &mut Array2<f64>) -> bool {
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

    pub fn symmetric_eigen_ascending(a: &Array2<f64>) -> Result<(Array1<f64>, Array2<f64>)> {
        a.eigh(UPLO::Lower)
            .map_err(|_| Error::NoConvergence { what: "symmetric eigendecomposition" })
    }
}

#[cfg(test)]
mod tests {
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

    #[test]
    fn eigen_descending() {
        let a = array![[2.0, 1.0], [1.0, 2.0]];
        let (vals, vecs) = symmetric_eigen_descending(a.view()).unwrap();
        assert!((vals[0] - 3.0).abs() < 1e-12 && (vals[1] - 1.0).abs() < 1e-12);
        let v0 = vecs.column(0);
        assert!((a.dot(&v0) - &(&v0 * 3.0)).iter().all(|x| x.abs() < 1e-12));
    }
}
