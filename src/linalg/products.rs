//! The matrix products of the linear-algebra seam: faer's, single-threaded, on zero-copy
//! views of ndarray buffers (row- or column-major), the general product, the same into a
//! view (a block of rows), and the symmetric `A A^T` of which only one triangle is
//! computed.

use ndarray::{Array2, ArrayView2, ArrayViewMut2};

use crate::error::{Error, Result};

/// `C = alpha A B + beta C` by faer's matrix product, single-threaded: at the likelihood's
/// sizes (130 x 50 x 130) it runs about twice as fast as ndarray's `general_mat_mul`.
/// Operands may be row- or column-major (a transposed view is column-major); other
/// layouts are copied first.
pub fn mat_mul(
    alpha: f64,
    a: ArrayView2<'_, f64>,
    b: ArrayView2<'_, f64>,
    beta: f64,
    c: &mut Array2<f64>,
) -> Result<()> {
    check_product_shape(&a, &b, c.dim())?;
    if !(c.is_standard_layout() || c.t().is_standard_layout()) {
        *c = c.as_standard_layout().into_owned();
    }
    mat_mul_view(alpha, a, b, beta, c.view_mut())
}

/// [`mat_mul`] into a view, such as a block of rows of a larger matrix: the sparse
/// bound forms dF/dK_nm a block at a time so that the kernel's chain rule reads each
/// block from cache. `c` must be row- or column-major contiguous ([`Error::Shape`]
/// otherwise); operands as for [`mat_mul`].
pub fn mat_mul_view(
    alpha: f64,
    a: ArrayView2<'_, f64>,
    b: ArrayView2<'_, f64>,
    beta: f64,
    mut c: ArrayViewMut2<'_, f64>,
) -> Result<()> {
    check_product_shape(&a, &b, c.dim())?;
    let (ac, bc);
    let a = match faer_view(&a) {
        Some(v) => v,
        None => {
            ac = a.as_standard_layout().into_owned();
            faer_view(&ac.view()).expect("standard layout")
        }
    };
    let b = match faer_view(&b) {
        Some(v) => v,
        None => {
            bc = b.as_standard_layout().into_owned();
            faer_view(&bc.view()).expect("standard layout")
        }
    };
    let accum = if beta == 0.0 {
        faer::Accum::Replace
    } else {
        if beta != 1.0 {
            c.mapv_inplace(|v| v * beta);
        }
        faer::Accum::Add
    };
    let dst = faer_view_mut(&mut c)?;
    faer::linalg::matmul::matmul(dst, accum, a, b, alpha, faer::Par::Seq);
    Ok(())
}

/// `C = alpha A A^T` (C symmetric, m x m, for A m x k): faer computes the lower triangle
/// only, half the flops of [`mat_mul`], and it is mirrored into the upper one. The
/// sparse bound's `Phi = A A^T` with k = N rows of data is its largest product.
pub fn sym_mat_mul_t(alpha: f64, a: ArrayView2<'_, f64>, c: &mut Array2<f64>) -> Result<()> {
    let m = a.nrows();
    check_product_shape(&a, &a.t(), c.dim())?;
    let ac;
    let a = match faer_view(&a) {
        Some(v) => v,
        None => {
            ac = a.as_standard_layout().into_owned();
            faer_view(&ac.view()).expect("standard layout")
        }
    };
    if !(c.is_standard_layout() || c.t().is_standard_layout()) {
        *c = c.as_standard_layout().into_owned();
    }
    {
        use faer::linalg::matmul::triangular::{matmul, BlockStructure};
        let mut cv = c.view_mut();
        let dst = faer_view_mut(&mut cv)?;
        let (rect, lower) = (BlockStructure::Rectangular, BlockStructure::TriangularLower);
        let accum = faer::Accum::Replace;
        matmul(dst, lower, accum, a, rect, a.transpose(), rect, alpha, faer::Par::Seq);
    }
    for i in 0..m {
        for j in (i + 1)..m {
            c[[i, j]] = c[[j, i]];
        }
    }
    Ok(())
}

/// [`Error::Shape`] unless `a` (r x k) times `b` (k x s) fits into an r x s `c`.
fn check_product_shape(
    a: &ArrayView2<'_, f64>,
    b: &ArrayView2<'_, f64>,
    c: (usize, usize),
) -> Result<()> {
    if a.ncols() == b.nrows() && c == (a.nrows(), b.ncols()) {
        return Ok(());
    }
    Err(Error::Shape {
        what: "matrix product",
        expected: format!(
            "{}x{} times {}x{} into {}x{}",
            a.nrows(),
            a.ncols(),
            a.ncols(),
            b.ncols(),
            a.nrows(),
            b.ncols()
        ),
        got: format!(
            "{}x{} times {}x{} into {}x{}",
            a.nrows(),
            a.ncols(),
            b.nrows(),
            b.ncols(),
            c.0,
            c.1
        ),
    })
}

/// A mutable faer view of a row- or column-major contiguous ndarray view
/// ([`Error::Shape`] for any other layout).
fn faer_view_mut<'a>(c: &'a mut ArrayViewMut2<'_, f64>) -> Result<faer::MatMut<'a, f64>> {
    let (r, k) = c.dim();
    if c.is_standard_layout() {
        let s = c.as_slice_mut().expect("standard layout");
        Ok(faer::MatMut::from_row_major_slice_mut(s, r, k))
    } else if c.t().is_standard_layout() {
        let s = c.as_slice_memory_order_mut().expect("contiguous");
        Ok(faer::MatMut::from_column_major_slice_mut(s, r, k))
    } else {
        Err(Error::Shape {
            what: "matrix product output",
            expected: "a row- or column-major contiguous matrix".into(),
            got: format!("{r}x{k} with strides {:?}", c.strides()),
        })
    }
}

/// A faer view of a row- or column-major contiguous ndarray view.
pub(super) fn faer_view<'a>(a: &ArrayView2<'a, f64>) -> Option<faer::MatRef<'a, f64>> {
    let (r, c) = a.dim();
    if a.is_standard_layout() {
        a.to_slice().map(|s| faer::MatRef::from_row_major_slice(s, r, c))
    } else if a.t().is_standard_layout() {
        a.to_slice_memory_order().map(|s| faer::MatRef::from_column_major_slice(s, r, c))
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mat_mul_matches_ndarray_for_every_layout_and_beta() {
        let a = Array2::from_shape_fn((5, 3), |(i, j)| (i as f64 * 0.7 - j as f64).sin());
        let b = Array2::from_shape_fn((3, 4), |(i, j)| (i as f64 + 0.3 * j as f64).cos());
        let c0 = Array2::from_shape_fn((5, 4), |(i, j)| i as f64 - 0.5 * j as f64);
        let want = |beta: f64| 1.5 * a.dot(&b) + beta * &c0;
        for beta in [0.0, 1.0, -0.25] {
            let mut c = c0.clone();
            mat_mul(1.5, a.view(), b.view(), beta, &mut c).unwrap();
            assert!((&c - &want(beta)).iter().all(|v| v.abs() < 1e-12));
            // transposed (column-major) and strided operands
            let at = a.t().to_owned();
            let bs = Array2::from_shape_fn(
                (3, 8),
                |(i, j)| if j % 2 == 0 { b[[i, j / 2]] } else { 9.0 },
            );
            let bv = bs.slice(ndarray::s![.., ..;2]);
            let mut c = c0.clone();
            mat_mul(1.5, at.t(), bv, beta, &mut c).unwrap();
            assert!((&c - &want(beta)).iter().all(|v| v.abs() < 1e-12));
        }
        let mut wrong = Array2::zeros((4, 4));
        assert!(matches!(
            mat_mul(1.0, a.view(), b.view(), 0.0, &mut wrong),
            Err(Error::Shape { .. })
        ));
    }

    #[test]
    fn symmetric_product_and_product_into_a_view() {
        let a = Array2::from_shape_fn((4, 9), |(i, j)| ((i * 9 + j) as f64 * 0.37).sin());
        let want = a.dot(&a.t()) * 0.5;
        for av in [a.clone(), a.t().as_standard_layout().t().to_owned()] {
            let mut c = Array2::from_elem((4, 4), 7.0);
            sym_mat_mul_t(0.5, av.view(), &mut c).unwrap();
            assert!((&c - &want).iter().all(|v| v.abs() < 1e-12));
        }
        let b = Array2::from_shape_fn((9, 3), |(i, j)| (i as f64 - j as f64 * 0.4).cos());
        let mut big = Array2::from_elem((6, 3), 1.0);
        mat_mul_view(2.0, a.view(), b.view(), 1.0, big.slice_mut(ndarray::s![1..5, ..])).unwrap();
        let want = a.dot(&b) * 2.0 + 1.0;
        assert!((&big.slice(ndarray::s![1..5, ..]) - &want).iter().all(|v| v.abs() < 1e-12));
        assert!(big.row(0).iter().chain(big.row(5).iter()).all(|&v| v == 1.0));
        let mut wide = Array2::zeros((4, 6));
        let strided = wide.slice_mut(ndarray::s![.., ..;2]);
        assert!(matches!(
            mat_mul_view(1.0, a.view(), b.view(), 0.0, strided),
            Err(Error::Shape { .. })
        ));
    }
}
