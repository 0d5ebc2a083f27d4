//! The orthogonal forward selection of the RBF centres (Chen, Cowan & Grant 1991): modified
//! Gram-Schmidt deflation, the error reduction ratio, back-substitution of the weights.

use ndarray::{Array2, ArrayView2};

use super::StopReason;

pub(super) struct Selection {
    /// Selected candidate indices in order (n = bias).
    pub(super) columns: Vec<usize>,
    /// Solved weights, one row per selected column.
    pub(super) weights: Array2<f64>,
    /// Mean squared training error after each selection.
    pub(super) history: Vec<f64>,
    /// Mean squared training error before any selection.
    pub(super) initial_mse: f64,
    /// Why the selection stopped.
    pub(super) stop_reason: StopReason,
}

/// The state of the forward selection: the deflated candidate columns (column-major:
/// candidate j occupies `p[j*n..(j+1)*n]`), their original and current squared norms,
/// the deflated residual targets (column-major) and which candidates are still usable.
struct Ofs {
    n: usize,
    dout: usize,
    p: Vec<f64>,
    orig_norm: Vec<f64>,
    norm: Vec<f64>,
    res: Vec<f64>,
    available: Vec<bool>,
}

impl Ofs {
    /// Candidates 0..n are the Gaussian columns centred on the training rows,
    /// candidate n (if `bias`) the constant column.
    fn new(dist: ArrayView2<'_, f64>, t: ArrayView2<'_, f64>, b: f64, bias: bool) -> Self {
        let n = dist.nrows();
        let dout = t.ncols();
        let ncand = n + usize::from(bias);
        let mut p = vec![0.0; ncand * n];
        for j in 0..n {
            p[j * n + j] = 1.0;
            for k in (j + 1)..n {
                let v = (-b * dist[[k, j]]).exp();
                p[j * n + k] = v;
                p[k * n + j] = v;
            }
        }
        if bias {
            p[n * n..].fill(1.0);
        }
        let orig_norm: Vec<f64> =
            (0..ncand).map(|j| dot(&p[j * n..(j + 1) * n], &p[j * n..(j + 1) * n])).collect();
        let norm = orig_norm.clone();
        let mut res = vec![0.0; dout * n];
        for o in 0..dout {
            for k in 0..n {
                res[o * n + k] = t[[k, o]];
            }
        }
        Self { n, dout, p, orig_norm, norm, res, available: vec![true; ncand] }
    }

    /// Mean squared residual `||T - Phi W||^2 / (N Dout)`.
    fn mse(&self) -> f64 {
        self.res.iter().map(|v| v * v).sum::<f64>() / (self.n * self.dout) as f64
    }

    /// The usable candidate with the largest error reduction ratio (centres only while
    /// fewer than `cap` are chosen); numerically dependent ones are retired.
    fn best(&mut self, centres_full: bool, dep_tol: f64) -> Option<usize> {
        let n = self.n;
        let mut best: Option<(usize, f64)> = None;
        for j in 0..self.available.len() {
            if !self.available[j] || (j < n && centres_full) {
                continue;
            }
            let wn = self.norm[j];
            if wn <= dep_tol * self.orig_norm[j] || wn <= 0.0 || wn.is_nan() {
                self.available[j] = false;
                continue;
            }
            let pj = &self.p[j * n..(j + 1) * n];
            let mut num = 0.0;
            for o in 0..self.dout {
                let s = dot(pj, &self.res[o * n..(o + 1) * n]);
                num += s * s;
            }
            // (sum_o g_o^2) (w^T w) = sum_o (w^T t_o)^2 / (w^T w); the common
            // factor 1 / tr(T^T T) does not change the arg max.
            let err = num / wn;
            if best.is_none_or(|(_, e)| err > e) {
                best = Some((j, err));
            }
        }
        best.map(|(j, _)| j)
    }

    /// Choose candidate k: deflate the residual targets (returning the Gram-Schmidt
    /// weights g) and the remaining candidates (returning their coefficients a_kj).
    fn take(&mut self, k: usize) -> (Vec<f64>, Vec<f64>) {
        let n = self.n;
        self.available[k] = false;
        let wk: Vec<f64> = self.p[k * n..(k + 1) * n].to_vec();
        let wkn = self.norm[k];
        let mut g_row = vec![0.0; self.dout];
        for (o, g_o) in g_row.iter_mut().enumerate() {
            let r = &mut self.res[o * n..(o + 1) * n];
            let g = dot(&wk, r) / wkn;
            *g_o = g;
            axpy(-g, &wk, r);
        }
        let mut a_row = vec![0.0; self.available.len()];
        for (j, a_j) in a_row.iter_mut().enumerate() {
            if !self.available[j] {
                continue;
            }
            let pj = &mut self.p[j * n..(j + 1) * n];
            let a = dot(&wk, pj) / wkn;
            *a_j = a;
            axpy(-a, &wk, pj);
            self.norm[j] = dot(pj, pj);
        }
        (g_row, a_row)
    }
}

/// Back-substitution of `A W = G`, A unit upper triangular with
/// `A[i, m] = coef[i][columns[m]]` for i < m.
fn back_substitute(
    columns: &[usize],
    coef: &[Vec<f64>],
    g_rows: &[Vec<f64>],
    dout: usize,
) -> Array2<f64> {
    let m = columns.len();
    let mut w = Array2::<f64>::zeros((m, dout));
    for i in (0..m).rev() {
        for o in 0..dout {
            let mut v = g_rows[i][o];
            for l in (i + 1)..m {
                v -= coef[i][columns[l]] * w[[l, o]];
            }
            w[[i, o]] = v;
        }
    }
    w
}

/// Orthogonal forward selection with modified Gram-Schmidt deflation (see the module
/// documentation for the rule and the stopping criteria).
pub(super) fn select(
    dist: ArrayView2<'_, f64>,
    t: ArrayView2<'_, f64>,
    b: f64,
    cap: usize,
    bias: bool,
    epsilon: f64,
    dep_tol: f64,
) -> Selection {
    let n = dist.nrows();
    let mut ofs = Ofs::new(dist, t, b, bias);
    let initial_mse = ofs.mse();
    let mut columns: Vec<usize> = Vec::new();
    // coef[k][j] = a_{k j}: coefficient of chosen orthogonal column k in candidate j.
    let mut coef: Vec<Vec<f64>> = Vec::new();
    let mut g_rows: Vec<Vec<f64>> = Vec::new();
    let mut history = Vec::new();
    let mut n_centres = 0usize;
    let mut mse = initial_mse;
    let stop_reason = loop {
        if mse < epsilon {
            break StopReason::Epsilon;
        }
        let Some(k) = ofs.best(n_centres >= cap, dep_tol) else {
            break if n_centres >= cap { StopReason::MaxCentres } else { StopReason::NoCandidates };
        };
        if k < n {
            n_centres += 1;
        }
        let (g_row, a_row) = ofs.take(k);
        g_rows.push(g_row);
        coef.push(a_row);
        columns.push(k);
        mse = ofs.mse();
        history.push(mse);
    };
    let weights = back_substitute(&columns, &coef, &g_rows, t.ncols());
    Selection { columns, weights, history, initial_mse, stop_reason }
}

#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let ca = a.chunks_exact(4);
    let cb = b.chunks_exact(4);
    let tail: f64 = ca.remainder().iter().zip(cb.remainder()).map(|(x, y)| x * y).sum();
    for (x, y) in ca.zip(cb) {
        for l in 0..4 {
            acc[l] += x[l] * y[l];
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

#[inline]
fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += alpha * xi;
    }
}
