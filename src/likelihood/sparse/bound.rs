//! The collapsed variational DTC bound of one GP regression term, and its adjoints.
//!
//! For inputs X (n rows), outputs Y (n x p), a noise-free kernel k, noise variance
//! sigma^2 = 1/beta and m inducing points Z, with `K_mm = k(Z, Z) + eps I`,
//! `K_nm = k(X, Z)` and `Q = K_nm K_mm^-1 K_mn`, the negative log bound is
//!
//! ```text
//! F = p n/2 ln 2pi + p/2 ln|Q + sigma^2 I| + 1/2 tr(Y^T (Q + sigma^2 I)^-1 Y)
//!   + p/(2 sigma^2) (tr K_nn - tr Q)
//! ```
//!
//! It is computed in the whitened basis of `K_mm = L L^T`: with `A = L^-1 K_mn` (one
//! triangular solve with n right-hand sides), `Phi = A A^T`, `B = I + beta Phi =
//! L_B L_B^T` and `d = L_B^-1 A Y`,
//!
//! ```text
//! F = p n/2 ln 2pi - p n/2 ln beta + p/2 ln|B| + beta/2 |Y|^2 - beta^2/2 |d|^2
//!   + p beta/2 (tr K_nn - tr Phi)
//! ```
//!
//! Phi is formed from A, never from `K_mn K_nm` whitened on both sides: that squares
//! the conditioning of K_mm, and beta multiplies the error. The value costs a solve and
//! a product of n x m x m and one n x m x p product, the adjoints two more n x m x m
//! products, so O(n m^2 + n m p) time and O(n m + n p) memory. The gradient is left as adjoints (dF/dK_mm, dF/dK_nm,
//! dF/d tr K_nn, dF/d ln beta, dF/dY) for the kernel's chain rule to take over.

use std::f64::consts::PI;

use ndarray::{s, Array1, Array2, ArrayView2, ArrayViewMut2, Axis, ShapeBuilder, Zip};

use crate::error::Result;
use crate::linalg::{mat_mul, mat_mul_view, sym_mat_mul_t, Cholesky};

/// Jitter added to the inducing points' kernel matrix, a constant of the bound (so its
/// gradient is exact): with M = N inducing points at the data it bounds the distance to
/// the dense objective (`docs/model.md` section 2.2).
pub const INDUCING_JITTER: f64 = 1e-6;

/// Which adjoints an evaluation computes: none (the value only), those of the kernel
/// matrices, or those and dF/dY (when the outputs are parameters, as the dynamics'
/// latent points are).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Adjoints {
    /// The value only.
    None,
    /// dF/dK_mm, dF/dK_nm and the scalar adjoints.
    Kernel,
    /// Those and dF/dY.
    WithOutputs,
}

/// The scalar adjoints of one evaluation (the matrix ones stay in [`DtcBound`]).
#[derive(Debug, Clone, Copy)]
pub(crate) struct ScalarAdjoints {
    /// dF / d(sum_i k(x_i, x_i)), the noise-free diagonal.
    pub(crate) diagonal_sum: f64,
    /// dF / d ln beta (beta the noise precision).
    pub(crate) ln_precision: f64,
}

/// The buffers of one DTC bound for fixed sizes (n data rows, m inducing points,
/// p outputs), reused across evaluations. The caller fills [`DtcBound::kmm`] and, through
/// [`DtcBound::knm_mut`], K_nm with the noise-free kernel, then calls
/// [`DtcBound::evaluate`] and, for the gradient, [`DtcBound::gradient_rows`] block by block.
#[derive(Debug)]
pub(crate) struct DtcBound {
    /// k(Z, Z) without noise or jitter (m x m); the bound adds the jitter in place.
    pub(crate) kmm: Array2<f64>,
    /// dF/dK_mm after a gradient evaluation (m x m, symmetric).
    pub(crate) g_mm: Array2<f64>,
    /// dF/dY after a gradient evaluation and every block of [`DtcBound::gradient_rows`]
    /// (n x p).
    pub(crate) g_y: Array2<f64>,
    chol: Cholesky,
    chol_b: Cholesky,
    /// K_mn as filled, `A = L^-1 K_mn` after an evaluation (m x n, column-major: its
    /// transpose K_nm is row-major, the order the kernel fills it in, and the solve
    /// runs where the kernel wrote, with no transposed copy).
    a: Array2<f64>,
    /// Whether the last evaluation asked for dF/dY.
    outputs: bool,
    phi: Array2<f64>,
    t_mm: Array2<f64>,
    b_inv: Array2<f64>,
    c: Array2<f64>,
    d: Array2<f64>,
    u: Array2<f64>,
    e: Array2<f64>,
    pe: Array2<f64>,
    beta: f64,
    jitter: f64,
}

impl DtcBound {
    /// Buffers for `n` data rows, `m` inducing points and `p` outputs.
    pub(crate) fn new(n: usize, m: usize, p: usize) -> Self {
        let z = |r, c| Array2::<f64>::zeros((r, c));
        Self {
            kmm: z(m, m),
            g_mm: z(m, m),
            g_y: z(n, p),
            chol: Cholesky::empty(),
            chol_b: Cholesky::empty(),
            a: Array2::zeros((m, n).f()),
            outputs: false,
            phi: z(m, m),
            t_mm: z(m, m),
            b_inv: z(m, m),
            c: z(m, p),
            d: z(m, p),
            u: z(m, p),
            e: z(m, p),
            pe: z(m, p),
            beta: 1.0,
            jitter: 0.0,
        }
    }

    /// K_nm (n x m, row-major) for the kernel to fill before [`DtcBound::evaluate`],
    /// which overwrites it (with A^T).
    pub(crate) fn knm_mut(&mut self) -> ArrayViewMut2<'_, f64> {
        self.a.view_mut().reversed_axes()
    }

    /// Largest jitter the factorisations needed beyond [`INDUCING_JITTER`] (0 when none).
    pub(crate) fn extra_jitter(&self) -> f64 {
        self.jitter
    }

    /// The negative log bound F for outputs `y` (n x p) with `y2` = [`crate::likelihood::sum_of_squares`] of
    /// `y` (the caller keeps it while `y` is fixed: at N x D it is a pass of its own), the
    /// noise-free diagonal sum `diagonal_sum` and noise precision `beta`; with `grad` also
    /// the adjoints (the matrix ones in `g_mm`, `g_nm`, and `g_y` for
    /// [`Adjoints::WithOutputs`]). `kmm` gets the jitter added.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn evaluate(
        &mut self,
        y: ArrayView2<'_, f64>,
        y2: f64,
        diagonal_sum: f64,
        beta: f64,
        grad: Adjoints,
    ) -> Result<(f64, Option<ScalarAdjoints>)> {
        let (n, p) = (y.nrows() as f64, y.ncols() as f64);
        self.beta = beta;
        self.kmm.diag_mut().mapv_inplace(|v| v + INDUCING_JITTER);
        self.chol.refactor(self.kmm.view(), "K_mm (inducing points)")?;
        self.chol.solve_lower_in_place(&mut self.a)?;
        sym_mat_mul_t(1.0, self.a.view(), &mut self.phi)?;
        self.t_mm.assign(&self.phi);
        self.t_mm.mapv_inplace(|v| beta * v);
        self.t_mm.diag_mut().mapv_inplace(|v| v + 1.0);
        self.chol_b.refactor(self.t_mm.view(), "I + beta L^-1 K_mn K_nm L^-T")?;
        self.jitter = self.chol.jitter().max(self.chol_b.jitter());
        mat_mul(1.0, self.a.view(), y, 0.0, &mut self.c)?;
        self.d.assign(&self.c);
        self.chol_b.solve_lower_in_place(&mut self.d)?;
        let d2: f64 = self.d.iter().map(|v| v * v).sum();
        let tr_phi = self.phi.diag().sum();
        let value = 0.5 * p * n * (2.0 * PI).ln() - 0.5 * p * n * beta.ln()
            + 0.5 * p * self.chol_b.log_det()
            + 0.5 * beta * y2
            - 0.5 * beta * beta * d2
            + 0.5 * p * beta * (diagonal_sum - tr_phi);
        if grad == Adjoints::None {
            return Ok((value, None));
        }
        let g_beta = self.adjoints(y, diagonal_sum, y2, d2, tr_phi)?;
        self.outputs = grad == Adjoints::WithOutputs;
        Ok((value, Some(ScalarAdjoints { diagonal_sum: 0.5 * p * beta, ln_precision: g_beta })))
    }

    /// The adjoints, after the value's pass; returns dF/d ln beta. With
    /// `u = L_B^-T d` and `E = L^-T u = Sigma^-1 K_mn Y`, every product with K_nm goes
    /// through A (`K_nm L^-T = A^T`), so nothing is whitened twice.
    fn adjoints(
        &mut self,
        y: ArrayView2<'_, f64>,
        diagonal_sum: f64,
        y2: f64,
        d2: f64,
        tr_phi: f64,
    ) -> Result<f64> {
        let (n, p) = (y.nrows() as f64, y.ncols() as f64);
        let beta = self.beta;
        // u = L_B^-T d, E = Sigma^-1 K_mn Y = L^-T u.
        self.u.assign(&self.d);
        self.chol_b.solve_upper_in_place(&mut self.u)?;
        self.e.assign(&self.u);
        self.chol.solve_upper_in_place(&mut self.e)?;
        self.chol_b.inverse_into(&mut self.b_inv)?;
        let tr_binv_phi: f64 = Zip::from(&self.b_inv).and(&self.phi).fold(0.0, |s, a, b| s + a * b);
        // dF/d ln beta = beta dF/dbeta; E^T K_mn K_nm E = u^T Phi u.
        mat_mul(1.0, self.phi.view(), self.u.view(), 0.0, &mut self.pe)?;
        let e_p_e: f64 = Zip::from(&self.u).and(&self.pe).fold(0.0, |s, a, b| s + a * b);
        let g_beta = beta
            * (0.5 * p * tr_binv_phi - 0.5 * p * n / beta + 0.5 * y2 - beta * d2
                + 0.5 * beta * beta * e_p_e
                + 0.5 * p * (diagonal_sum - tr_phi));
        // dF/dK_mm = L^-T [p/2 (B^-1 + beta Phi - I)] L^-1 + beta^2/2 E E^T.
        Zip::from(&mut self.t_mm)
            .and(&self.b_inv)
            .and(&self.phi)
            .for_each(|t, &bi, &ph| *t = 0.5 * p * (bi + beta * ph));
        self.t_mm.diag_mut().mapv_inplace(|v| v - 0.5 * p);
        unwhiten_both_sides(&self.chol, &mut self.t_mm, &mut self.g_mm)?;
        mat_mul(0.5 * beta * beta, self.e.view(), self.e.t(), 1.0, &mut self.g_mm)?;
        // dF/dK_nm = 2 K_nm dF/dP - beta^2 Y E^T with P = K_mn K_nm and
        // dF/dP = L^-T [p beta/2 (B^-1 - I)] L^-1 + beta^3/2 E E^T, that is
        // A^T S L^-1 - beta^2 Y E^T with S = p beta (B^-1 - I) + beta^3 u u^T:
        // `gradient_rows` forms it, a block of rows at a time.
        Zip::from(&mut self.t_mm).and(&self.b_inv).for_each(|t, &bi| *t = p * beta * bi);
        self.t_mm.diag_mut().mapv_inplace(|v| v - p * beta);
        mat_mul(beta.powi(3), self.u.view(), self.u.t(), 1.0, &mut self.t_mm)?;
        // L^-T S, whose transpose is S L^-1 (S symmetric).
        self.chol.solve_upper_in_place(&mut self.t_mm)?;
        Ok(g_beta)
    }

    /// dF/dK_nm for the rows `r0 .. r0 + out.nrows()` into `out` (after an evaluation
    /// with adjoints): `A^T (L^-T S)^T - beta^2 Y E^T` for these rows. The n x m
    /// matrix is never formed whole: each block goes straight into the kernel's chain
    /// rule while it is in cache. With [`Adjoints::WithOutputs`] the same rows of
    /// dF/dY = beta Y - beta^2 A^T u go into `g_y` (complete once every row was asked for).
    pub(crate) fn gradient_rows(
        &mut self,
        y: ArrayView2<'_, f64>,
        r0: usize,
        mut out: ArrayViewMut2<'_, f64>,
    ) -> Result<()> {
        let rows = s![r0..r0 + out.nrows(), ..];
        let (a_t, y_rows) = (self.a.t(), y.slice(rows));
        let beta = self.beta;
        mat_mul_view(1.0, a_t.slice(rows), self.t_mm.t(), 0.0, out.view_mut())?;
        mat_mul_view(-beta * beta, y_rows, self.e.t(), 1.0, out)?;
        if self.outputs {
            let mut g_y = self.g_y.slice_mut(rows);
            Zip::from(&mut g_y).and(y_rows).for_each(|g, &v| *g = beta * v);
            mat_mul_view(-beta * beta, a_t.slice(rows), self.u.view(), 1.0, g_y)?;
        }
        Ok(())
    }

    /// `y_k^T (Q + sigma^2 I)^-1 y_k` for each output column k of the `y` of the last
    /// evaluation (the closed-form channel scales need them).
    pub(crate) fn column_quadratics(&self, y: ArrayView2<'_, f64>) -> Array1<f64> {
        let beta = self.beta;
        let y2 = y.map(|v| v * v).sum_axis(Axis(0));
        let d2 = self.d.map(|v| v * v).sum_axis(Axis(0));
        Zip::from(&y2).and(&d2).map_collect(|&a, &b| beta * a - beta * beta * b)
    }
}

/// `out = L^-T a L^-1` for a symmetric `a` given in `t` (overwritten), L the factor
/// `chol`: two triangular solves of m x m.
fn unwhiten_both_sides(chol: &Cholesky, t: &mut Array2<f64>, out: &mut Array2<f64>) -> Result<()> {
    chol.solve_upper_in_place(t)?;
    out.assign(&t.t());
    chol.solve_upper_in_place(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::likelihood::sum_of_squares;
    use ndarray::Array2;

    /// F from its definition (`docs/model.md` section 2.2), with Q built explicitly.
    fn brute_force(kmm: &Array2<f64>, knm: &Array2<f64>, y: &Array2<f64>, beta: f64) -> f64 {
        let (n, p) = (y.nrows() as f64, y.ncols() as f64);
        let mut kmm = kmm.clone();
        kmm.diag_mut().mapv_inplace(|v| v + INDUCING_JITTER);
        let kmm_inv_kmn = Cholesky::factor(kmm.view(), "K_mm").unwrap().solve(knm.t()).unwrap();
        let q = knm.dot(&kmm_inv_kmn);
        let mut c = q.clone();
        c.diag_mut().mapv_inplace(|v| v + 1.0 / beta);
        let chol_c = Cholesky::factor(c.view(), "Q + sigma^2 I").unwrap();
        let quad: f64 = (y * &chol_c.solve(y.view()).unwrap()).sum();
        let tr_knn = n; // unit-amplitude RBF
        0.5 * p * n * (2.0 * PI).ln()
            + 0.5 * p * chol_c.log_det()
            + 0.5 * quad
            + 0.5 * p * beta * (tr_knn - q.diag().sum())
    }

    fn rbf(a: &Array2<f64>, b: &Array2<f64>) -> Array2<f64> {
        Array2::from_shape_fn((a.nrows(), b.nrows()), |(i, j)| {
            let d = &a.row(i) - &b.row(j);
            (-0.5 * d.dot(&d)).exp()
        })
    }

    #[test]
    fn value_matches_the_definition_at_fewer_inducing_points() {
        for (n, m, p, beta) in [(5, 2, 1, 3.0), (9, 4, 3, 20.0), (13, 6, 2, 0.7)] {
            let x = Array2::from_shape_fn((n, 2), |(i, k)| ((i * 7 + k * 3) as f64 * 0.61).sin());
            let z = Array2::from_shape_fn((m, 2), |(j, k)| ((j * 5 + k) as f64 * 1.3).cos());
            let y = Array2::from_shape_fn((n, p), |(i, k)| ((i + 2 * k) as f64 * 0.9).sin());
            let mut bound = DtcBound::new(n, m, p);
            bound.kmm.assign(&rbf(&z, &z));
            bound.knm_mut().assign(&rbf(&x, &z));
            let expected = brute_force(&rbf(&z, &z), &rbf(&x, &z), &y, beta);
            let (value, _) = bound
                .evaluate(y.view(), sum_of_squares(y.view()), n as f64, beta, Adjoints::None)
                .unwrap();
            assert!(
                (value - expected).abs() <= 1e-9 * (1.0 + expected.abs()),
                "n {n}, m {m}: bound {value} vs definition {expected}"
            );
        }
    }
}
