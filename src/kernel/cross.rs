//! The kernels between two sets of points (data rows x inducing points) and without the
//! white noise, with their chain rules: what the sparse bound (`likelihood::sparse`)
//! needs beside the symmetric, noisy matrices of the dense objective.
//!
//! The inducing points' own matrix `K_mm` is filled here without noise too; its chain
//! rule is the symmetric one of [`ObservationKernel::backprop`] and
//! [`DynamicsKernel::backprop`] (their noise derivative does not apply to it).

use ndarray::{Array2, ArrayView2, Zip};

use super::{fill_unit_rbf, mat_mul_or_fallback, DynamicsKernel, ObservationKernel};

/// Squared distances between the rows of `x` (n x q) and of `z` (m x q) into `r2`
/// (n x m), and with `gram` their inner products, each entry computed directly (q is a
/// few latent dimensions, where this beats a product with inner size q).
pub(crate) fn fill_cross_sq_dists(
    x: ArrayView2<'_, f64>,
    z: ArrayView2<'_, f64>,
    r2: &mut Array2<f64>,
    mut gram: Option<&mut Array2<f64>>,
) {
    // One latent dimension at a time over a whole row of z's column: the inner loop runs
    // over the m inducing points and vectorises.
    let zt = z.t().as_standard_layout().into_owned();
    r2.fill(0.0);
    if let Some(g) = gram.as_deref_mut() {
        g.fill(0.0);
    }
    for (i, xi) in x.rows().into_iter().enumerate() {
        let mut row = r2.row_mut(i);
        let mut grow = gram.as_deref_mut().map(|g| g.row_mut(i));
        for (xik, zk) in xi.iter().zip(zt.rows()) {
            Zip::from(&mut row).and(&zk).for_each(|o, &zv| *o += (xik - zv) * (xik - zv));
            if let Some(g) = grow.as_mut() {
                Zip::from(g).and(&zk).for_each(|o, &zv| *o += xik * zv);
            }
        }
    }
}

/// The RBF part's contribution to dL/dx and dL/dz of a cross matrix: with `h = g o e`
/// (e the unit RBF factor) and `c` the factor of `(x_i - z_j)` in dK_ij/dx_i,
/// `dx_i = c (rowsum(h)_i x_i - (h Z)_i)` and `dz_j = c (colsum(h)_j z_j - (h^T X)_j)`
/// (the distance is symmetric in the two points).
fn rbf_cross_position_gradient(
    c: f64,
    h: &Array2<f64>,
    x: ArrayView2<'_, f64>,
    z: ArrayView2<'_, f64>,
    dx: &mut Array2<f64>,
    dz: &mut Array2<f64>,
) {
    mat_mul_or_fallback(1.0, h.view(), z, 0.0, dx);
    for (i, mut row) in dx.rows_mut().into_iter().enumerate() {
        let rowsum: f64 = h.row(i).sum();
        for (m, v) in row.iter_mut().enumerate() {
            *v = c * (rowsum * x[[i, m]] - *v);
        }
    }
    mat_mul_or_fallback(1.0, h.t(), x, 0.0, dz);
    let colsums = h.sum_axis(ndarray::Axis(0));
    for (j, mut row) in dz.rows_mut().into_iter().enumerate() {
        for (m, v) in row.iter_mut().enumerate() {
            *v = c * (colsums[j] * z[[j, m]] - *v);
        }
    }
}

impl ObservationKernel {
    /// The noise-free kernel `exp(-beta1/2 r2)` of squared distances `r2` into `k`: the
    /// cross matrix K_nm and the inducing matrix K_mm alike (the RBF is its own factor).
    pub(crate) fn fill_noise_free(&self, r2: &Array2<f64>, k: &mut Array2<f64>) {
        fill_unit_rbf(self.inv_width, r2, k);
    }

    /// The chain rule through a cross matrix `K = k(x_i, z_j)` (n x m) filled by
    /// [`ObservationKernel::fill_noise_free`]: given `g` = dL/dK, writes `h = g o K`,
    /// dL/dx into `dx` (n x q) and dL/dz into `dz` (m x q), and returns
    /// `[dL/d ln beta1, dL/d ln beta2]` (the second is 0: no noise here).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn backprop_cross(
        &self,
        g: &Array2<f64>,
        k: &Array2<f64>,
        r2: &Array2<f64>,
        x: ArrayView2<'_, f64>,
        z: ArrayView2<'_, f64>,
        h: &mut Array2<f64>,
        dx: &mut Array2<f64>,
        dz: &mut Array2<f64>,
    ) -> [f64; 2] {
        let mut s_width = 0.0;
        Zip::from(&mut *h).and(g).and(k).and(r2).for_each(|h, &g, &e, &r2| {
            *h = g * e;
            s_width += *h * r2;
        });
        rbf_cross_position_gradient(-self.inv_width, h, x, z, dx, dz);
        [-0.5 * self.inv_width * s_width, 0.0]
    }

    /// sum_i k(x_i, x_i) without the noise: n (the RBF is 1 at distance 0).
    pub(crate) fn noise_free_diagonal_sum(&self, x: ArrayView2<'_, f64>) -> f64 {
        x.nrows() as f64
    }
}

impl DynamicsKernel {
    /// The noise-free kernel `alpha1 e + alpha3 x.z` (e = exp(-alpha2/2 r2), written into
    /// `rbf`) from squared distances `r2` and inner products `gram`: the cross matrix K_nm
    /// and the inducing matrix K_mm alike.
    pub(crate) fn fill_noise_free(
        &self,
        r2: &Array2<f64>,
        gram: &Array2<f64>,
        k: &mut Array2<f64>,
        rbf: &mut Array2<f64>,
    ) {
        fill_unit_rbf(self.rbf_inv_width, r2, rbf);
        let (amp, lin) = (self.rbf_amplitude, self.linear);
        Zip::from(&mut *k).and(&*rbf).and(gram).for_each(|k, &e, &g| *k = amp * e + lin * g);
    }

    /// The chain rule through a cross matrix (n x m) filled by
    /// [`DynamicsKernel::fill_noise_free`]: given `g` = dL/dK, writes `h = g o rbf`,
    /// dL/dx into `dx` (n x q), dL/dz into `dz` (m x q), and returns
    /// `[dL/d ln alpha1 .. dL/d ln alpha4]` (the last is 0: no noise here).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn backprop_cross(
        &self,
        g: &Array2<f64>,
        rbf: &Array2<f64>,
        r2: &Array2<f64>,
        gram: &Array2<f64>,
        x: ArrayView2<'_, f64>,
        z: ArrayView2<'_, f64>,
        h: &mut Array2<f64>,
        dx: &mut Array2<f64>,
        dz: &mut Array2<f64>,
    ) -> [f64; 4] {
        let (mut s_amp, mut s_wid, mut s_lin) = (0.0, 0.0, 0.0);
        Zip::from(&mut *h).and(g).and(rbf).and(r2).for_each(|h, &g, &e, &r2| {
            *h = g * e;
            s_amp += *h;
            s_wid += *h * r2;
        });
        Zip::from(g).and(gram).for_each(|&g, &k| s_lin += g * k);
        let (a1, a2, a3) = (self.rbf_amplitude, self.rbf_inv_width, self.linear);
        rbf_cross_position_gradient(-a1 * a2, h, x, z, dx, dz);
        // The linear part: dK_ij/dx_i = alpha3 z_j, dK_ij/dz_j = alpha3 x_i.
        mat_mul_or_fallback(a3, g.view(), z, 1.0, dx);
        mat_mul_or_fallback(a3, g.t(), x, 1.0, dz);
        [a1 * s_amp, -0.5 * a1 * a2 * s_wid, a3 * s_lin, 0.0]
    }

    /// sum_i k(x_i, x_i) without the noise: `n alpha1 + alpha3 sum_i |x_i|^2`.
    pub(crate) fn noise_free_diagonal_sum(&self, x: ArrayView2<'_, f64>) -> f64 {
        let sq: f64 = x.iter().map(|v| v * v).sum();
        x.nrows() as f64 * self.rbf_amplitude + self.linear * sq
    }

    /// The chain rule through [`DynamicsKernel::noise_free_diagonal_sum`] with
    /// `g` = dL/d(sum): adds dL/dx into `dx` and returns `[dL/d ln alpha1 .. 4]`.
    pub(crate) fn backprop_diagonal_sum(
        &self,
        g: f64,
        x: ArrayView2<'_, f64>,
        dx: &mut Array2<f64>,
    ) -> [f64; 4] {
        let sq: f64 = x.iter().map(|v| v * v).sum();
        dx.scaled_add(2.0 * g * self.linear, &x);
        [g * x.nrows() as f64 * self.rbf_amplitude, 0.0, g * self.linear * sq, 0.0]
    }
}
