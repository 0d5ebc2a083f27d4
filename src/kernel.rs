//! The two covariance functions of the GIDRM (paper eqs. 2-3, `docs/model.md` section 1).
//!
//! Kernels are small `Copy` values holding their hyperparameters; they fill matrices
//! into caller-owned buffers so the objective's hot path allocates nothing, and they
//! return the parts (the RBF factor, the squared distances) that the gradient reuses.
//!
//! - Observation: `k_Y(x, x') = exp(-beta1/2 |x - x'|^2) + delta(x, x') / beta2`.
//! - Dynamics: `k_X(x, x') = alpha1 exp(-alpha2/2 |x - x'|^2) + alpha3 x.x' + delta(x, x') / alpha4`.

use ndarray::{Array1, Array2, ArrayView1, ArrayView2, Zip};

use crate::numeric::{exp_in_place, exp_scaled_into, fill_sq_dists, sq_dist, EXP_BLOCK};

mod cross;
mod dense_rows;
pub(crate) use cross::CrossSums;
use dense_rows::{chain_rows, ChainInputs};
pub(crate) use dense_rows::{fill_sq_dists_direct, fill_sq_dists_direct_in};

/// Hyperparameters of the observation kernel (the paper's beta).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ObservationKernel {
    /// beta1: inverse squared width of the RBF.
    pub inv_width: f64,
    /// beta2: noise precision (the noise variance is 1 / beta2).
    pub precision: f64,
}

/// Hyperparameters of the dynamics kernel (the paper's alpha).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct DynamicsKernel {
    /// alpha1: amplitude of the RBF part.
    pub rbf_amplitude: f64,
    /// alpha2: inverse squared width of the RBF part.
    pub rbf_inv_width: f64,
    /// alpha3: weight of the linear part.
    pub linear: f64,
    /// alpha4: noise precision.
    pub precision: f64,
}

impl Default for ObservationKernel {
    /// The original GPDM start: beta = [1, e].
    fn default() -> Self {
        Self { inv_width: 1.0, precision: std::f64::consts::E }
    }
}

impl Default for DynamicsKernel {
    /// The original GPDM start: alpha = [0.1, 1, 0.9, e].
    fn default() -> Self {
        Self { rbf_amplitude: 0.1, rbf_inv_width: 1.0, linear: 0.9, precision: std::f64::consts::E }
    }
}

/// Which entries of a symmetric n x n kernel matrix a fill writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Triangle {
    /// Every entry.
    Full,
    /// At least the upper triangle (entries (i, j), j >= i; every entry of buffers that
    /// are not all row-major): all that the dense likelihood's factorisation and chain
    /// rule read.
    Upper,
}

/// The ranges of a contiguous buffer of `len` entries that a pass over `tri` of an
/// n x n matrix visits, in order: each row from its diagonal on for `upper` (with
/// `Triangle::Upper` on row-major buffers, as the caller decides), else blocks of
/// `EXP_BLOCK` entries (a block's products stay in L1 for the pass's next step).
fn segments(len: usize, n: usize, upper: bool) -> impl Iterator<Item = std::ops::Range<usize>> {
    let (count, step) = if upper { (n, n) } else { (len.div_ceil(EXP_BLOCK), EXP_BLOCK) };
    (0..count).map(
        move |s| if upper { s * n + s..(s + 1) * n } else { s * step..len.min((s + 1) * step) },
    )
}

/// `rbf = exp(-inv_width/2 r2)`, entrywise (the entries `tri` names), in one pass where
/// both buffers lie in the same order.
fn fill_unit_rbf(tri: Triangle, inv_width: f64, r2: &Array2<f64>, rbf: &mut Array2<f64>) {
    let half = -0.5 * inv_width;
    let same_order = r2.dim() == rbf.dim() && r2.strides() == rbf.strides();
    let upper = tri == Triangle::Upper && same_order && r2.is_standard_layout() && r2.is_square();
    match (same_order, r2.as_slice_memory_order(), rbf.as_slice_memory_order_mut()) {
        (true, Some(src), Some(dst)) => {
            for r in segments(src.len(), r2.nrows(), upper) {
                exp_scaled_into(half, &src[r.clone()], &mut dst[r]);
            }
        }
        (_, _, Some(_)) => {
            Zip::from(&mut *rbf).and(r2).for_each(|e, &d| *e = half * d);
            exp_in_place(rbf.as_slice_memory_order_mut().expect("contiguous"));
        }
        _ => Zip::from(&mut *rbf).and(r2).for_each(|e, &d| *e = (half * d).exp()),
    }
}

impl ObservationKernel {
    /// The hyperparameters as the vector [beta1, beta2].
    pub fn to_array(&self) -> [f64; 2] {
        [self.inv_width, self.precision]
    }

    /// Build from [beta1, beta2].
    pub fn from_array(b: [f64; 2]) -> Self {
        Self { inv_width: b[0], precision: b[1] }
    }

    /// Fill the kernel matrix `k` and its RBF factor `rbf` from squared distances `r2`.
    pub(crate) fn fill_matrix(&self, r2: &Array2<f64>, k: &mut Array2<f64>, rbf: &mut Array2<f64>) {
        self.fill_rbf(Triangle::Full, r2, rbf);
        k.assign(rbf);
        let noise = self.noise_variance();
        k.diag_mut().mapv_inplace(|v| v + noise);
    }

    /// The RBF factor alone, `rbf = exp(-beta1/2 r2)`: the kernel matrix without its noise
    /// diagonal, for a consumer that adds [`ObservationKernel::noise_variance`] itself
    /// (the likelihood's factorisation, which saves a copy of the matrix), on the entries
    /// `tri` names.
    pub(crate) fn fill_rbf(&self, tri: Triangle, r2: &Array2<f64>, rbf: &mut Array2<f64>) {
        fill_unit_rbf(tri, self.inv_width, r2, rbf);
    }

    /// The noise variance 1 / beta2 on the kernel matrix's diagonal.
    pub(crate) fn noise_variance(&self) -> f64 {
        1.0 / self.precision
    }

    /// The kernel matrix of the rows of `x` (noise on the diagonal).
    pub fn matrix(&self, x: ArrayView2<'_, f64>) -> Array2<f64> {
        let n = x.nrows();
        let mut r2 = Array2::zeros((n, n));
        fill_sq_dists(x, &mut r2);
        let mut k = Array2::zeros((n, n));
        let mut rbf = Array2::zeros((n, n));
        self.fill_matrix(&r2, &mut k, &mut rbf);
        k
    }

    /// Cross-covariances k(a_i, b_j) between distinct points (no noise term).
    pub(crate) fn cross(&self, a: ArrayView2<'_, f64>, b: ArrayView2<'_, f64>) -> Array2<f64> {
        let half = -0.5 * self.inv_width;
        Array2::from_shape_fn((a.nrows(), b.nrows()), |(i, j)| {
            (half * sq_dist(a.row(i), b.row(j))).exp()
        })
    }

    /// Cross-covariances k(x, b_j) of one point against the rows of `b` (no noise term).
    pub(crate) fn cross_one(&self, x: ArrayView1<'_, f64>, b: ArrayView2<'_, f64>) -> Array1<f64> {
        let half = -0.5 * self.inv_width;
        Array1::from_iter(b.rows().into_iter().map(|bj| (half * sq_dist(x, bj)).exp()))
    }

    /// k(x, b) (no noise term), adding `scale` times its gradient in x,
    /// `-beta1 (x - b) k(x, b)`, into `out`.
    pub(crate) fn add_cross_gradient(
        &self,
        x: ArrayView1<'_, f64>,
        b: ArrayView1<'_, f64>,
        scale: f64,
        out: &mut [f64],
    ) -> f64 {
        let k = (-0.5 * self.inv_width * sq_dist(x, b)).exp();
        let c = -self.inv_width * k * scale;
        for ((o, xj), bj) in out.iter_mut().zip(x.iter()).zip(b.iter()) {
            *o += c * (xj - bj);
        }
        k
    }

    /// k(x, x) including the noise: 1 + 1/beta2.
    pub fn self_covariance(&self) -> f64 {
        1.0 + 1.0 / self.precision
    }

    /// The chain rule through this kernel: given `g` = dL/dK (n x n, symmetric; only
    /// its upper triangle, entries (i, j) with j >= i, is read, as of `rbf` and `r2`) for
    /// `K = k(x_i, x_j)` filled by [`ObservationKernel::fill_matrix`] from squared
    /// distances `r2` (its RBF factor in `rbf`), returns `[dL/d ln beta1, dL/d ln beta2]`
    /// (through `h = g o rbf`, formed a row at a time). With `dx`, also writes dL/dx (n x q) into it:
    /// `dL/dx_i = -2 beta1 (rowsum(h)_i x_i - (h X)_i)`.
    pub(crate) fn backprop(
        &self,
        g: &Array2<f64>,
        rbf: &Array2<f64>,
        r2: &Array2<f64>,
        x: ArrayView2<'_, f64>,
        dx: Option<&mut Array2<f64>>,
    ) -> [f64; 2] {
        let inputs = ChainInputs { g, e: rbf, r2, gram: None, x };
        let c = -2.0 * self.inv_width;
        let sums = match dx {
            Some(dx) => {
                let sums = chain_rows(&inputs, Some((&mut *dx, None)));
                dx.mapv_inplace(|v| c * v);
                sums
            }
            None => chain_rows(&inputs, None),
        };
        let (s_width, tr_g) = (sums.h_r2, sums.trace_g);
        [self.inv_width * (-0.5 * s_width), -tr_g / self.precision]
    }
}

impl DynamicsKernel {
    /// The hyperparameters as the vector [alpha1, alpha2, alpha3, alpha4].
    pub fn to_array(&self) -> [f64; 4] {
        [self.rbf_amplitude, self.rbf_inv_width, self.linear, self.precision]
    }

    /// Build from [alpha1, alpha2, alpha3, alpha4].
    pub fn from_array(a: [f64; 4]) -> Self {
        Self { rbf_amplitude: a[0], rbf_inv_width: a[1], linear: a[2], precision: a[3] }
    }

    /// Fill the kernel matrix `k`, the unit RBF factor `rbf` (exp(-alpha2/2 r^2)) and the
    /// Gram matrix `gram` (x_i . x_j) of the rows of `x`, given their squared distances.
    pub(crate) fn fill_matrix(
        &self,
        x: ArrayView2<'_, f64>,
        r2: &Array2<f64>,
        k: &mut Array2<f64>,
        rbf: &mut Array2<f64>,
        gram: &mut Array2<f64>,
    ) {
        ndarray::linalg::general_mat_mul(1.0, &x, &x.t(), 0.0, gram);
        self.fill_matrix_from_gram(r2, gram, k, rbf);
    }

    /// [`DynamicsKernel::fill_matrix`] with the Gram matrix already in `gram` (the
    /// likelihood derives the squared distances from the same product).
    pub(crate) fn fill_matrix_from_gram(
        &self,
        r2: &Array2<f64>,
        gram: &Array2<f64>,
        k: &mut Array2<f64>,
        rbf: &mut Array2<f64>,
    ) {
        self.fill_noise_free(r2, gram, k, rbf);
        let noise = self.noise_variance();
        k.diag_mut().mapv_inplace(|v| v + noise);
    }

    /// The noise variance 1 / alpha4 on the kernel matrix's diagonal.
    pub(crate) fn noise_variance(&self) -> f64 {
        1.0 / self.precision
    }

    /// The kernel matrix of the rows of `x` (noise on the diagonal).
    pub fn matrix(&self, x: ArrayView2<'_, f64>) -> Array2<f64> {
        let n = x.nrows();
        let mut r2 = Array2::zeros((n, n));
        fill_sq_dists(x, &mut r2);
        let (mut k, mut rbf, mut gram) =
            (Array2::zeros((n, n)), Array2::zeros((n, n)), Array2::zeros((n, n)));
        self.fill_matrix(x, &r2, &mut k, &mut rbf, &mut gram);
        k
    }

    /// Cross-covariances k(x, b_j) of one point against the rows of `b` (no noise term).
    pub(crate) fn cross_one(&self, x: ArrayView1<'_, f64>, b: ArrayView2<'_, f64>) -> Array1<f64> {
        let half = -0.5 * self.rbf_inv_width;
        Array1::from_iter(b.rows().into_iter().map(|bj| {
            self.rbf_amplitude * (half * sq_dist(x, bj)).exp() + self.linear * x.dot(&bj)
        }))
    }
}

impl DynamicsKernel {
    /// The chain rule through this kernel: given `g` = dL/dK (n x n, symmetric; only
    /// its upper triangle, entries (i, j) with j >= i, is read, as of the other
    /// matrices) for the matrix filled by [`DynamicsKernel::fill_matrix`] (its unit RBF factor `rbf`, the
    /// squared distances `r2`, the Gram matrix `gram`), returns
    /// `[dL/d ln alpha1, dL/d ln alpha2, dL/d ln alpha3, dL/d ln alpha4]` (through
    /// `h = g o rbf`, formed a row at a time). With `dx` and
    /// its buffer `gx` (both n x q), also writes dL/dx into `dx`: the RBF part
    /// `-2 alpha1 alpha2 (rowsum(h)_i x_i - (h X)_i)` plus the linear part `2 alpha3 (g X)_i`.
    pub(crate) fn backprop(
        &self,
        g: &Array2<f64>,
        rbf: &Array2<f64>,
        r2: &Array2<f64>,
        gram: &Array2<f64>,
        x: ArrayView2<'_, f64>,
        dx: Option<(&mut Array2<f64>, &mut Array2<f64>)>,
    ) -> [f64; 4] {
        let inputs = ChainInputs { g, e: rbf, r2, gram: Some(gram), x };
        let sums = match dx {
            Some((dx, gx)) => {
                let sums = chain_rows(&inputs, Some((&mut *dx, Some(&mut *gx))));
                let c_rbf = -2.0 * self.rbf_amplitude * self.rbf_inv_width;
                let c_lin = 2.0 * self.linear;
                Zip::from(dx).and(&*gx).for_each(|v, &l| *v = c_rbf * *v + c_lin * l);
                sums
            }
            None => chain_rows(&inputs, None),
        };
        let (s_amp, s_wid, s_lin, tr_g) = (sums.h, sums.h_r2, sums.g_gram, sums.trace_g);
        [
            self.rbf_amplitude * s_amp,
            -0.5 * self.rbf_amplitude * self.rbf_inv_width * s_wid,
            self.linear * s_lin,
            -tr_g / self.precision,
        ]
    }

    /// k(x, b) (no noise term), adding `scale` times its gradient in x,
    /// `-alpha2 alpha1 e (x - b) + alpha3 b` with `e = exp(-alpha2/2 |x - b|^2)`, into `out`.
    pub(crate) fn add_cross_gradient(
        &self,
        x: ArrayView1<'_, f64>,
        b: ArrayView1<'_, f64>,
        scale: f64,
        out: &mut [f64],
    ) -> f64 {
        let e = self.rbf_amplitude * (-0.5 * self.rbf_inv_width * sq_dist(x, b)).exp();
        let c = -self.rbf_inv_width * e;
        for ((o, xj), bj) in out.iter_mut().zip(x.iter()).zip(b.iter()) {
            *o += scale * (c * (xj - bj) + self.linear * bj);
        }
        e + self.linear * x.dot(&b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::{array, ShapeBuilder};

    /// Central differences of `f` at `x`, one coordinate at a time.
    fn central(f: impl Fn(ArrayView1<'_, f64>) -> f64, x: &Array1<f64>) -> Array1<f64> {
        let h = 1e-6;
        Array1::from_iter((0..x.len()).map(|j| {
            let (mut a, mut b) = (x.clone(), x.clone());
            a[j] += h;
            b[j] -= h;
            (f(a.view()) - f(b.view())) / (2.0 * h)
        }))
    }

    #[test]
    fn observation_cross_gradient_matches_central_differences() {
        let k = ObservationKernel { inv_width: 1.7, precision: 30.0 };
        let b = array![0.3, -0.8, 1.1];
        let x = array![0.1, -0.2, 0.7];
        let mut g = Array1::zeros(3);
        let v = k.add_cross_gradient(x.view(), b.view(), 1.0, g.as_slice_mut().unwrap());
        let bm = b.clone().insert_axis(ndarray::Axis(0));
        assert!((v - k.cross_one(x.view(), bm.view())[0]).abs() < 1e-15);
        let fd = central(|p| k.add_cross_gradient(p, b.view(), 0.0, &mut [0.0; 3]), &x);
        for (a, e) in g.iter().zip(fd.iter()) {
            assert!((a - e).abs() < 1e-8 * (1.0 + e.abs()), "{a} vs {e}");
        }
    }

    #[test]
    fn dynamics_cross_gradient_matches_central_differences() {
        let k =
            DynamicsKernel { rbf_amplitude: 0.7, rbf_inv_width: 2.3, linear: 0.4, precision: 50.0 };
        let b = array![0.5, 0.2, -1.0];
        let x = array![-0.3, 0.9, 0.4];
        let mut g = Array1::zeros(3);
        let v = k.add_cross_gradient(x.view(), b.view(), 1.0, g.as_slice_mut().unwrap());
        let bm = b.clone().insert_axis(ndarray::Axis(0));
        assert!((v - k.cross_one(x.view(), bm.view())[0]).abs() < 1e-15);
        let fd = central(|p| k.add_cross_gradient(p, b.view(), 0.0, &mut [0.0; 3]), &x);
        for (a, e) in g.iter().zip(fd.iter()) {
            assert!((a - e).abs() < 1e-8 * (1.0 + e.abs()), "{a} vs {e}");
        }
    }

    #[test]
    fn direct_distances_are_the_scalar_sums_and_exactly_symmetric() {
        for (n, q) in [(1, 3), (9, 1), (37, 3), (130, 5)] {
            let x = Array2::from_shape_fn((n, q), |(i, m)| ((i * q + m) as f64 * 0.61).sin() * 3.0);
            let (mut r2, mut gram) = (Array2::zeros((n, n)), Array2::from_elem((n, n), 7.0));
            fill_sq_dists_direct(x.view(), &mut r2, Some(&mut gram));
            for i in 0..n {
                for j in 0..n {
                    let (mut d2, mut dot) = (0.0, 0.0);
                    for m in 0..q {
                        d2 += (x[[i, m]] - x[[j, m]]) * (x[[i, m]] - x[[j, m]]);
                        dot += x[[i, m]] * x[[j, m]];
                    }
                    let want = if i == j { 0.0 } else { d2 };
                    assert_eq!(r2[[i, j]], want, "r2[{i}][{j}], n = {n}, q = {q}");
                    assert_eq!(gram[[i, j]], dot, "gram[{i}][{j}], n = {n}, q = {q}");
                }
            }
        }
        let mut r2 = Array2::from_elem((4, 4), 1.0);
        fill_sq_dists_direct(Array2::<f64>::zeros((4, 0)).view(), &mut r2, None);
        assert!(r2.iter().all(|v| *v == 0.0));
    }

    /// The upper-triangle fills write the full fills' values on and above the diagonal,
    /// bit for bit, and nothing below it (row-major buffers); other layouts get every entry.
    #[test]
    fn upper_triangle_fills_are_the_full_ones_above_the_diagonal() {
        let (n, q) = (37, 3);
        let x = Array2::from_shape_fn((n, q), |(i, m)| ((i * q + m) as f64 * 0.43).cos() * 2.0);
        let (mut r2, mut gram) = (Array2::zeros((n, n)), Array2::zeros((n, n)));
        fill_sq_dists_direct(x.view(), &mut r2, Some(&mut gram));
        let dk = DynamicsKernel::default();
        let ok = ObservationKernel { inv_width: 1.4, precision: 20.0 };
        let (mut k, mut rbf, mut e) =
            (Array2::zeros((n, n)), Array2::zeros((n, n)), Array2::zeros((n, n)));
        dk.fill_noise_free(&r2, &gram, &mut k, &mut rbf);
        ok.fill_rbf(Triangle::Full, &r2, &mut e);
        let nan = || Array2::from_elem((n, n), f64::NAN);
        let (mut r2u, mut gu, mut ku, mut rbfu, mut eu) = (nan(), nan(), nan(), nan(), nan());
        fill_sq_dists_direct_in(Triangle::Upper, x.view(), &mut r2u, Some(&mut gu));
        dk.fill_noise_free_in(Triangle::Upper, &r2u, &gu, &mut ku, &mut rbfu);
        ok.fill_rbf(Triangle::Upper, &r2u, &mut eu);
        for (full, upper) in [(&r2, &r2u), (&gram, &gu), (&k, &ku), (&rbf, &rbfu), (&e, &eu)] {
            for ((i, j), v) in full.indexed_iter() {
                let u = upper[[i, j]];
                assert!(if j >= i { u.to_bits() == v.to_bits() } else { u.is_nan() }, "({i}, {j})");
            }
        }
        let mut column_major = Array2::from_elem((n, n).f(), f64::NAN);
        ok.fill_rbf(Triangle::Upper, &r2, &mut column_major);
        assert_eq!(column_major, e);
    }

    /// A symmetric "dL/dK" and points for the backprop tests.
    fn backprop_case() -> (Array2<f64>, Array2<f64>) {
        let x = Array2::from_shape_fn((5, 2), |(i, j)| ((i * 3 + j) as f64 * 0.7).sin());
        let g = Array2::from_shape_fn((5, 5), |(i, j)| (((i + j) * 7 % 5) as f64 - 2.0) * 0.3);
        (x, g)
    }

    fn frobenius(a: &Array2<f64>, b: &Array2<f64>) -> f64 {
        a.iter().zip(b.iter()).map(|(u, v)| u * v).sum()
    }

    #[test]
    fn observation_backprop_matches_central_differences() {
        let (x, g) = backprop_case();
        let k = ObservationKernel { inv_width: 1.3, precision: 20.0 };
        let l = |k: ObservationKernel, x: &Array2<f64>| frobenius(&g, &k.matrix(x.view()));
        let n = x.nrows();
        let mut r2 = Array2::zeros((n, n));
        fill_sq_dists(x.view(), &mut r2);
        let (mut km, mut rbf) = (Array2::zeros((n, n)), Array2::zeros((n, n)));
        k.fill_matrix(&r2, &mut km, &mut rbf);
        let mut dx = Array2::zeros(x.dim());
        let d = k.backprop(&g, &rbf, &r2, x.view(), Some(&mut dx));
        let e: f64 = 1e-6;
        for (i, want) in d.iter().enumerate() {
            let mut a = k.to_array();
            let mut b = k.to_array();
            a[i] *= e.exp();
            b[i] *= (-e).exp();
            let fd = (l(ObservationKernel::from_array(a), &x)
                - l(ObservationKernel::from_array(b), &x))
                / (2.0 * e);
            assert!(
                (fd - want).abs() < 1e-6 * (1.0 + fd.abs()),
                "ln beta{}: {want} vs {fd}",
                i + 1
            );
        }
        for ((i, m), want) in dx.indexed_iter() {
            let (mut a, mut b) = (x.clone(), x.clone());
            a[[i, m]] += e;
            b[[i, m]] -= e;
            let fd = (l(k, &a) - l(k, &b)) / (2.0 * e);
            assert!((fd - want).abs() < 1e-6 * (1.0 + fd.abs()), "x[{i}][{m}]: {want} vs {fd}");
        }
    }

    #[test]
    fn dynamics_backprop_matches_central_differences() {
        let (x, g) = backprop_case();
        let k =
            DynamicsKernel { rbf_amplitude: 0.6, rbf_inv_width: 1.7, linear: 0.8, precision: 40.0 };
        let l = |k: DynamicsKernel, x: &Array2<f64>| frobenius(&g, &k.matrix(x.view()));
        let n = x.nrows();
        let mut r2 = Array2::zeros((n, n));
        fill_sq_dists(x.view(), &mut r2);
        let (mut km, mut rbf, mut gram) =
            (Array2::zeros((n, n)), Array2::zeros((n, n)), Array2::zeros((n, n)));
        k.fill_matrix(x.view(), &r2, &mut km, &mut rbf, &mut gram);
        let (mut dx, mut gx) = (Array2::zeros(x.dim()), Array2::zeros(x.dim()));
        let d = k.backprop(&g, &rbf, &r2, &gram, x.view(), Some((&mut dx, &mut gx)));
        let e: f64 = 1e-6;
        for (i, want) in d.iter().enumerate() {
            let mut a = k.to_array();
            let mut b = k.to_array();
            a[i] *= e.exp();
            b[i] *= (-e).exp();
            let fd = (l(DynamicsKernel::from_array(a), &x) - l(DynamicsKernel::from_array(b), &x))
                / (2.0 * e);
            assert!(
                (fd - want).abs() < 1e-6 * (1.0 + fd.abs()),
                "ln alpha{}: {want} vs {fd}",
                i + 1
            );
        }
        for ((i, m), want) in dx.indexed_iter() {
            let (mut a, mut b) = (x.clone(), x.clone());
            a[[i, m]] += e;
            b[[i, m]] -= e;
            let fd = (l(k, &a) - l(k, &b)) / (2.0 * e);
            assert!((fd - want).abs() < 1e-6 * (1.0 + fd.abs()), "x[{i}][{m}]: {want} vs {fd}");
        }
    }
}
