//! The kernels between two sets of points (data rows x inducing points) and without the
//! white noise, with their chain rules: what the sparse bound (`likelihood::sparse`)
//! needs beside the symmetric, noisy matrices of the dense objective.
//!
//! A cross matrix K_nm and its chain rule are each one pass over the rows (`rows`):
//! distances, `exp` and kernel in one, `h = g o e` and every contraction the gradient
//! needs in the other, so no n x m matrix of distances, inner products or `h` exists.
//! The inducing points' own matrix `K_mm` is filled here without noise too; its chain
//! rule is the symmetric one of [`ObservationKernel::backprop`] and
//! [`DynamicsKernel::backprop`] (their noise derivative does not apply to it).

use ndarray::{Array2, ArrayView2, ArrayViewMut2, Zip};

use super::{fill_unit_rbf, segments, DynamicsKernel, ObservationKernel, Triangle};
use crate::error::{Error, Result};
use crate::numeric::exp_scaled_into;

mod rows;
pub(crate) use rows::CrossSums;
use rows::RowKernel;

/// The contiguous row-major entries of `a` ([`Error::Shape`] for another layout: the
/// row loops index rows by offset).
fn entries<'a>(what: &'static str, a: &'a ArrayView2<'_, f64>) -> Result<&'a [f64]> {
    a.as_slice().ok_or_else(|| layout_error(what, a.dim()))
}

fn entries_mut<'a>(what: &'static str, a: &'a mut ArrayViewMut2<'_, f64>) -> Result<&'a mut [f64]> {
    let dim = a.dim();
    a.as_slice_mut().ok_or_else(|| layout_error(what, dim))
}

fn layout_error(what: &'static str, (r, c): (usize, usize)) -> Error {
    Error::Shape {
        what,
        expected: "a contiguous row-major matrix".into(),
        got: format!("a {r}x{c} view with other strides"),
    }
}

/// [`Error::Shape`] unless `x` is n x q, `zt` q x m and `k` (and `e`) n x m.
fn check_cross_shapes(x: (usize, usize), zt: (usize, usize), k: (usize, usize)) -> Result<()> {
    if x.1 == zt.0 && k == (x.0, zt.1) {
        return Ok(());
    }
    Err(Error::Shape {
        what: "cross matrix (rows x inducing points)",
        expected: format!(
            "{}x{} rows, {}x{} inducing coordinates, {}x{} matrix",
            x.0, x.1, x.1, zt.1, x.0, zt.1
        ),
        got: format!("{}x{} inducing coordinates, {}x{} matrix", zt.0, zt.1, k.0, k.1),
    })
}

/// The kernel and its unit RBF factor of the rows of `x` (n x q) against the inducing
/// points `zt` (transposed: q x m) into `k` and `e` (n x m, row-major), one row at a time.
fn fill_cross_rows<K: RowKernel>(
    kernel: &K,
    x: ArrayView2<'_, f64>,
    zt: ArrayView2<'_, f64>,
    mut k: ArrayViewMut2<'_, f64>,
    e: &mut Array2<f64>,
    sums: &mut CrossSums,
) -> Result<()> {
    check_cross_shapes(x.dim(), zt.dim(), k.dim())?;
    check_cross_shapes(x.dim(), zt.dim(), e.dim())?;
    let (xs, zs) = (entries("cross rows", &x)?, entries("inducing coordinates", &zt)?);
    let ks = entries_mut("cross matrix", &mut k)?;
    let mut ev = e.view_mut();
    let es = entries_mut("cross RBF factor", &mut ev)?;
    rows::fill_rows(kernel, xs, zs, ks, es, sums.scratch_rows(2));
    Ok(())
}

/// One block of rows of the chain rule through a cross matrix ([`rows::backprop_rows`]):
/// `g` = dL/dK and `e` the RBF factors of these rows (b x m), `x` their points (b x q).
#[allow(clippy::too_many_arguments)]
fn backprop_cross_block(
    g: ArrayView2<'_, f64>,
    e: ArrayView2<'_, f64>,
    x: ArrayView2<'_, f64>,
    zt: ArrayView2<'_, f64>,
    linear: bool,
    c: (f64, f64),
    sums: &mut CrossSums,
    mut dx: ArrayViewMut2<'_, f64>,
) -> Result<()> {
    check_cross_shapes(x.dim(), zt.dim(), g.dim())?;
    check_cross_shapes(x.dim(), zt.dim(), e.dim())?;
    check_cross_shapes(dx.dim(), zt.dim(), g.dim())?;
    let (gs, es) = (entries("dL/dK block", &g)?, entries("cross RBF factor block", &e)?);
    let (xs, zs) = (entries("cross rows", &x)?, entries("inducing coordinates", &zt)?);
    let dxs = entries_mut("dL/dx block", &mut dx)?;
    rows::backprop_rows(gs, es, xs, zs, linear, c, sums, dxs);
    Ok(())
}

/// dL/dz from the sums over every row:
/// `dz_j = c_rbf (colsum(h)_j z_j - (h^T X)_j) + c_lin (g^T X)_j` (the distance is
/// symmetric in the two points; the linear part's dK_ij/dz_j is x_i).
fn inducing_gradient(
    (c_rbf, c_lin): (f64, f64),
    sums: &CrossSums,
    z: ArrayView2<'_, f64>,
    dz: &mut Array2<f64>,
) {
    let m = z.nrows();
    for (j, mut row) in dz.rows_mut().into_iter().enumerate() {
        for (k, v) in row.iter_mut().enumerate() {
            let mut d = c_rbf * (sums.col_h[j] * z[[j, k]] - sums.htx[k * m + j]);
            if c_lin != 0.0 {
                d += c_lin * sums.gtx[k * m + j];
            }
            *v = d;
        }
    }
}

impl RowKernel for ObservationKernel {
    const LINEAR: bool = false;
    fn half_neg_width(&self) -> f64 {
        -0.5 * self.inv_width
    }
    fn value(&self, e: f64, _gram: f64) -> f64 {
        e
    }
}

impl RowKernel for DynamicsKernel {
    const LINEAR: bool = true;
    fn half_neg_width(&self) -> f64 {
        -0.5 * self.rbf_inv_width
    }
    fn value(&self, e: f64, gram: f64) -> f64 {
        self.rbf_amplitude * e + self.linear * gram
    }
}

impl ObservationKernel {
    /// The noise-free kernel `exp(-beta1/2 r2)` of squared distances `r2` into `k`: the
    /// cross matrix K_nm and the inducing matrix K_mm alike (the RBF is its own factor).
    pub(crate) fn fill_noise_free(&self, r2: &Array2<f64>, k: &mut Array2<f64>) {
        fill_unit_rbf(Triangle::Full, self.inv_width, r2, k);
    }

    /// The cross matrix K_nm of the rows of `x` (n x q) against the inducing points `zt`
    /// (transposed, q x m) into `k` (n x m, row-major) and the same RBF factor into `e`
    /// (the chain rule reads it there, once `k` has been overwritten by the bound).
    /// `sums` lends its row scratch. Errors: [`Error::Shape`] for other shapes or layouts.
    pub(crate) fn fill_cross(
        &self,
        x: ArrayView2<'_, f64>,
        zt: ArrayView2<'_, f64>,
        k: ArrayViewMut2<'_, f64>,
        e: &mut Array2<f64>,
        sums: &mut CrossSums,
    ) -> Result<()> {
        fill_cross_rows(self, x, zt, k, e, sums)
    }

    /// One block of rows of the chain rule through a cross matrix filled by
    /// [`ObservationKernel::fill_cross`]: `g` = dL/dK of these rows (b x m), `e` their
    /// RBF factors, `x` their points (b x q); writes dL/dx of the rows into `dx` (b x q),
    /// `-beta1 (rowsum(h)_i x_i - (h Z)_i)` with `h = g o e`, and accumulates what dL/dz
    /// and dL/d ln beta1 need into `sums` (zeroed by [`CrossSums::reset`] before the first
    /// block). Errors: [`Error::Shape`].
    pub(crate) fn backprop_cross_rows(
        &self,
        g: ArrayView2<'_, f64>,
        e: ArrayView2<'_, f64>,
        x: ArrayView2<'_, f64>,
        zt: ArrayView2<'_, f64>,
        sums: &mut CrossSums,
        dx: ArrayViewMut2<'_, f64>,
    ) -> Result<()> {
        backprop_cross_block(g, e, x, zt, false, (-self.inv_width, 0.0), sums, dx)
    }

    /// After every block: dL/dz into `dz` (m x q) and `[dL/d ln beta1, dL/d ln beta2]`
    /// (the second is 0: no noise here).
    pub(crate) fn finish_cross(
        &self,
        sums: &CrossSums,
        z: ArrayView2<'_, f64>,
        dz: &mut Array2<f64>,
    ) -> [f64; 2] {
        inducing_gradient((-self.inv_width, 0.0), sums, z, dz);
        let s_width: f64 = sums.col_hr2.iter().sum();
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
        self.fill_noise_free_in(Triangle::Full, r2, gram, k, rbf);
    }

    /// [`DynamicsKernel::fill_noise_free`] of the entries `tri` names.
    pub(crate) fn fill_noise_free_in(
        &self,
        tri: Triangle,
        r2: &Array2<f64>,
        gram: &Array2<f64>,
        k: &mut Array2<f64>,
        rbf: &mut Array2<f64>,
    ) {
        let (amp, lin) = (self.rbf_amplitude, self.linear);
        let same_order =
            [rbf.strides(), gram.strides(), k.strides()].iter().all(|s| *s == r2.strides())
                && [rbf.dim(), gram.dim(), k.dim()].iter().all(|d| *d == r2.dim());
        let upper =
            tri == Triangle::Upper && same_order && r2.is_standard_layout() && r2.is_square();
        let n = r2.nrows();
        let slices = (
            r2.as_slice_memory_order(),
            gram.as_slice_memory_order(),
            rbf.as_slice_memory_order_mut(),
            k.as_slice_memory_order_mut(),
        );
        if let (true, (Some(r2), Some(gram), Some(rbf), Some(k))) = (same_order, slices) {
            // A segment at a time, so `k` reads the part of `rbf` just written from L1.
            let half = -0.5 * self.rbf_inv_width;
            for r in segments(r2.len(), n, upper) {
                let (e, g) = (&mut rbf[r.clone()], &gram[r.clone()]);
                exp_scaled_into(half, &r2[r.clone()], e);
                k[r].iter_mut().zip(&*e).zip(g).for_each(|((k, &e), &g)| *k = amp * e + lin * g);
            }
            return;
        }
        fill_unit_rbf(Triangle::Full, self.rbf_inv_width, r2, rbf);
        Zip::from(&mut *k).and(&*rbf).and(gram).for_each(|k, &e, &g| *k = amp * e + lin * g);
    }

    /// The cross matrix K_nm = alpha1 e + alpha3 x_i.z_j of the rows of `x` against the
    /// inducing points `zt` (transposed, q x m) into `k` (n x m, row-major) and its unit
    /// RBF factor e into `e`, as [`ObservationKernel::fill_cross`].
    pub(crate) fn fill_cross(
        &self,
        x: ArrayView2<'_, f64>,
        zt: ArrayView2<'_, f64>,
        k: ArrayViewMut2<'_, f64>,
        e: &mut Array2<f64>,
        sums: &mut CrossSums,
    ) -> Result<()> {
        fill_cross_rows(self, x, zt, k, e, sums)
    }

    /// One block of rows of the chain rule through a cross matrix filled by
    /// [`DynamicsKernel::fill_cross`], as [`ObservationKernel::backprop_cross_rows`]:
    /// dL/dx_i = `-alpha1 alpha2 (rowsum(h)_i x_i - (h Z)_i) + alpha3 (g Z)_i`.
    pub(crate) fn backprop_cross_rows(
        &self,
        g: ArrayView2<'_, f64>,
        e: ArrayView2<'_, f64>,
        x: ArrayView2<'_, f64>,
        zt: ArrayView2<'_, f64>,
        sums: &mut CrossSums,
        dx: ArrayViewMut2<'_, f64>,
    ) -> Result<()> {
        backprop_cross_block(g, e, x, zt, true, self.cross_factors(), sums, dx)
    }

    /// After every block: dL/dz into `dz` (m x q) and `[dL/d ln alpha1 .. 4]` (the last
    /// is 0: no noise here).
    pub(crate) fn finish_cross(
        &self,
        sums: &CrossSums,
        z: ArrayView2<'_, f64>,
        dz: &mut Array2<f64>,
    ) -> [f64; 4] {
        inducing_gradient(self.cross_factors(), sums, z, dz);
        let total = |v: &[f64]| v.iter().sum::<f64>();
        let (a1, a2, a3) = (self.rbf_amplitude, self.rbf_inv_width, self.linear);
        let (s_amp, s_wid, s_lin) =
            (total(&sums.col_h), total(&sums.col_hr2), total(&sums.col_ggram));
        [a1 * s_amp, -0.5 * a1 * a2 * s_wid, a3 * s_lin, 0.0]
    }

    /// The factors of `(x_i - z_j)` (RBF part) and of z_j (linear part) in dK_ij/dx_i.
    fn cross_factors(&self) -> (f64, f64) {
        (-self.rbf_amplitude * self.rbf_inv_width, self.linear)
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

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::{s, Array2};

    /// The plain formulas of a cross matrix and its chain rule, entry by entry:
    /// `(K, e, dx, dz, scalars)` for the kernel `amp e + lin x.z` with
    /// `e = exp(-w/2 r2)`, g = dL/dK, `h = g o e`.
    #[allow(clippy::type_complexity)]
    fn plain(
        (amp, w, lin): (f64, f64, f64),
        x: &Array2<f64>,
        z: &Array2<f64>,
        g: &Array2<f64>,
    ) -> (Array2<f64>, Array2<f64>, Array2<f64>, Array2<f64>, [f64; 3]) {
        let (n, m) = (x.nrows(), z.nrows());
        let r2 = Array2::from_shape_fn((n, m), |(i, j)| {
            let d = &x.row(i) - &z.row(j);
            d.dot(&d)
        });
        let gram = x.dot(&z.t());
        let e = r2.mapv(|v| (-0.5 * w * v).exp());
        let k = &e * amp + &gram * lin;
        let h = g * &e;
        let c = -amp * w;
        let mut dx = h.dot(z) * -c + g.dot(z) * lin;
        let mut dz = h.t().dot(x) * -c + g.t().dot(x) * lin;
        for i in 0..n {
            let rs = h.row(i).sum();
            dx.row_mut(i).scaled_add(c * rs, &x.row(i));
        }
        for j in 0..m {
            let cs = h.column(j).sum();
            dz.row_mut(j).scaled_add(c * cs, &z.row(j));
        }
        let sums = [h.sum(), (&h * &r2).sum(), (g * &gram).sum()];
        (k, e, dx, dz, sums)
    }

    fn close(a: &Array2<f64>, b: &Array2<f64>) -> bool {
        a.dim() == b.dim() && a.iter().zip(b).all(|(u, v)| (u - v).abs() <= 1e-12 * (1.0 + v.abs()))
    }

    #[test]
    fn fused_rows_match_the_plain_formulas() {
        // m = 13 covers the eight-wide partial sums and their remainder; two blocks of rows.
        let (n, m, q) = (11, 13, 3);
        let x = Array2::from_shape_fn((n, q), |(i, k)| ((i * 7 + k * 3) as f64 * 0.61).sin());
        let z = Array2::from_shape_fn((m, q), |(j, k)| ((j * 5 + k) as f64 * 1.3).cos());
        let g = Array2::from_shape_fn((n, m), |(i, j)| ((i * 3 + j * 11) as f64 * 0.37).sin());
        let zt = z.t().as_standard_layout().into_owned();
        let obs = ObservationKernel { inv_width: 1.7, precision: 5.0 };
        let dynk =
            DynamicsKernel { rbf_amplitude: 0.4, rbf_inv_width: 0.8, linear: 0.9, precision: 3.0 };
        let mut sums = CrossSums::new(m, q);
        let (mut k, mut e) = (Array2::zeros((n, m)), Array2::zeros((n, m)));
        let (mut dx, mut dz) = (Array2::zeros((n, q)), Array2::zeros((m, q)));
        let run = |sums: &mut CrossSums, dx: &mut Array2<f64>, e: &Array2<f64>, linear: bool| {
            sums.reset();
            for (r0, r1) in [(0, 4), (4, n)] {
                let rows = s![r0..r1, ..];
                let (gb, eb, xb) = (g.slice(rows), e.slice(rows), x.slice(rows));
                let dxb = dx.slice_mut(rows);
                if linear {
                    dynk.backprop_cross_rows(gb, eb, xb, zt.view(), sums, dxb).unwrap();
                } else {
                    obs.backprop_cross_rows(gb, eb, xb, zt.view(), sums, dxb).unwrap();
                }
            }
        };

        obs.fill_cross(x.view(), zt.view(), k.view_mut(), &mut e, &mut sums).unwrap();
        let (k0, e0, dx0, dz0, s0) = plain((1.0, obs.inv_width, 0.0), &x, &z, &g);
        assert!(close(&k, &k0) && close(&e, &e0));
        run(&mut sums, &mut dx, &e, false);
        let [g_width, g_noise] = obs.finish_cross(&sums, z.view(), &mut dz);
        assert!(close(&dx, &dx0) && close(&dz, &dz0));
        assert!((g_width - -0.5 * obs.inv_width * s0[1]).abs() < 1e-12 && g_noise == 0.0);

        dynk.fill_cross(x.view(), zt.view(), k.view_mut(), &mut e, &mut sums).unwrap();
        let (a1, a2, a3) = (dynk.rbf_amplitude, dynk.rbf_inv_width, dynk.linear);
        let (k0, e0, dx0, dz0, s0) = plain((a1, a2, a3), &x, &z, &g);
        assert!(close(&k, &k0) && close(&e, &e0));
        run(&mut sums, &mut dx, &e, true);
        let ga = dynk.finish_cross(&sums, z.view(), &mut dz);
        assert!(close(&dx, &dx0) && close(&dz, &dz0));
        let want = [a1 * s0[0], -0.5 * a1 * a2 * s0[1], a3 * s0[2], 0.0];
        assert!(ga.iter().zip(want).all(|(u, v)| (u - v).abs() <= 1e-12 * (1.0 + v.abs())));
    }

    #[test]
    fn strided_or_misshaped_buffers_are_typed_errors() {
        let (x, zt) = (Array2::<f64>::zeros((4, 2)), Array2::<f64>::zeros((2, 3)));
        let obs = ObservationKernel::default();
        let mut sums = CrossSums::new(3, 2);
        let mut e = Array2::zeros((4, 3));
        let mut wide = Array2::zeros((4, 6));
        let strided = wide.slice_mut(s![.., ..;2]);
        let err = obs.fill_cross(x.view(), zt.view(), strided, &mut e, &mut sums);
        assert!(matches!(err, Err(Error::Shape { .. })));
        let mut k = Array2::zeros((3, 3));
        let err = obs.fill_cross(x.view(), zt.view(), k.view_mut(), &mut e, &mut sums);
        assert!(matches!(err, Err(Error::Shape { .. })));
    }
}
