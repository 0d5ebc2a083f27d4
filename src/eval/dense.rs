//! Tiny private dense linear algebra for the baselines (ridge systems, PCA).
//! Not the hot path: plain loops, row-major `ndarray` matrices.

use ndarray::{Array1, Array2, ArrayView2};

use crate::error::{Error, Result};

/// Lower Cholesky factor of a symmetric positive (semi-)definite matrix, adding
/// jitter `j * I` (starting at 1e-12 x mean diagonal, x10 each try up to 1e-2 x
/// mean diagonal) when plain factorisation fails.
pub(crate) fn cholesky_jitter(a: ArrayView2<'_, f64>, what: &'static str) -> Result<Array2<f64>> {
    let n = a.nrows();
    let mean_diag =
        if n > 0 { (0..n).map(|i| a[[i, i]].abs()).sum::<f64>() / n as f64 } else { 0.0 };
    let scale = if mean_diag > 0.0 && mean_diag.is_finite() { mean_diag } else { 1.0 };
    if let Some(l) = cholesky(a, 0.0) {
        return Ok(l);
    }
    let mut jitter = 1e-12 * scale;
    let max_jitter = 1e-2 * scale;
    while jitter <= max_jitter * (1.0 + 1e-9) {
        if let Some(l) = cholesky(a, jitter) {
            return Ok(l);
        }
        jitter *= 10.0;
    }
    Err(Error::NotPositiveDefinite { what, n, max_jitter })
}

fn cholesky(a: ArrayView2<'_, f64>, jitter: f64) -> Option<Array2<f64>> {
    let n = a.nrows();
    // Row-major factor: row i holds L[i, 0..=i], so inner products are over
    // contiguous slices.
    let mut l = vec![0.0f64; n * n];
    for j in 0..n {
        let (row_j, below) = l[j * n..].split_at_mut(n);
        let dot_jj: f64 = row_j[..j].iter().map(|v| v * v).sum();
        let d = a[[j, j]] + jitter - dot_jj;
        if !(d > 0.0 && d.is_finite()) {
            return None;
        }
        let d = d.sqrt();
        row_j[j] = d;
        let row_j = &row_j[..j];
        for (r, row_i) in below.chunks_exact_mut(n).enumerate() {
            let i = j + 1 + r;
            let dot: f64 = row_i[..j].iter().zip(row_j).map(|(p, q)| p * q).sum();
            row_i[j] = (a[[i, j]] - dot) / d;
        }
    }
    Array2::from_shape_vec((n, n), l).ok()
}

/// Solve `L L^T X = B` for `X` (B: n x m), given the lower factor `L`.
pub(crate) fn cholesky_solve(l: &Array2<f64>, b: ArrayView2<'_, f64>) -> Array2<f64> {
    let n = l.nrows();
    let mut x = b.to_owned();
    let mut z = vec![0.0f64; n];
    for c in 0..x.ncols() {
        for (zi, bi) in z.iter_mut().zip(x.column(c)) {
            *zi = *bi;
        }
        // forward: L w = b, row by row
        for i in 0..n {
            let row = l.row(i);
            let dot: f64 = row.iter().take(i).zip(&z[..i]).map(|(p, q)| p * q).sum();
            z[i] = (z[i] - dot) / l[[i, i]];
        }
        // backward: L^T x = w, column-oriented so that rows of L are read
        for i in (0..n).rev() {
            z[i] /= l[[i, i]];
            let zi = z[i];
            for (zk, lik) in z[..i].iter_mut().zip(l.row(i).iter()) {
                *zk -= lik * zi;
            }
        }
        for (xi, zi) in x.column_mut(c).iter_mut().zip(&z) {
            *xi = *zi;
        }
    }
    x
}

/// Eigen-decomposition of a symmetric matrix by cyclic Jacobi rotations.
/// Returns eigenvalues in decreasing order and the eigenvectors as columns.
pub(crate) fn symmetric_eigen(a: ArrayView2<'_, f64>) -> (Array1<f64>, Array2<f64>) {
    let n = a.nrows();
    let mut m = a.to_owned();
    let mut v = Array2::<f64>::eye(n);
    let total: f64 = m.iter().map(|x| x * x).sum::<f64>().max(f64::MIN_POSITIVE);
    for _sweep in 0..100 {
        let off: f64 = (0..n)
            .flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| m[[i, j]] * m[[i, j]])
            .sum();
        if off <= 1e-30 * total {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = m[[p, q]];
                if apq.abs() <= f64::MIN_POSITIVE {
                    continue;
                }
                let theta = (m[[q, q]] - m[[p, p]]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..n {
                    let mkp = m[[k, p]];
                    let mkq = m[[k, q]];
                    m[[k, p]] = c * mkp - s * mkq;
                    m[[k, q]] = s * mkp + c * mkq;
                }
                for k in 0..n {
                    let mpk = m[[p, k]];
                    let mqk = m[[q, k]];
                    m[[p, k]] = c * mpk - s * mqk;
                    m[[q, k]] = s * mpk + c * mqk;
                }
                for k in 0..n {
                    let vkp = v[[k, p]];
                    let vkq = v[[k, q]];
                    v[[k, p]] = c * vkp - s * vkq;
                    v[[k, q]] = s * vkp + c * vkq;
                }
            }
        }
    }
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&i, &j| m[[j, j]].total_cmp(&m[[i, i]]));
    let vals = Array1::from_iter(order.iter().map(|&i| m[[i, i]]));
    let mut vecs = Array2::zeros((n, n));
    for (c, &i) in order.iter().enumerate() {
        vecs.column_mut(c).assign(&v.column(i));
    }
    (vals, vecs)
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::array;

    #[test]
    fn eval_dense_cholesky_and_eigen() {
        let a = array![[4.0, 1.0, 0.5], [1.0, 3.0, 0.2], [0.5, 0.2, 2.0]];
        let l = cholesky_jitter(a.view(), "a").unwrap();
        let b = array![[1.0], [2.0], [3.0]];
        let x = cholesky_solve(&l, b.view());
        let r = a.dot(&x) - &b;
        assert!(r.iter().all(|v| v.abs() < 1e-12));
        let (vals, vecs) = symmetric_eigen(a.view());
        let recon = vecs.dot(&Array2::from_diag(&vals)).dot(&vecs.t());
        assert!((recon - &a).iter().all(|v| v.abs() < 1e-10));
        assert!(vals[0] >= vals[1] && vals[1] >= vals[2]);
    }
}
