//! The sparse GIDRM objective: the dense negative log posterior with both GP terms (the
//! mapping f and the dynamics) replaced by their collapsed variational DTC bound on M
//! inducing points Z shared by the two terms (`docs/model.md` section 2.2).
//!
//! ```text
//! L_sparse = F(X_obs -> Y W; k_Y, 1/beta2) - No sum_d ln w_d + ln beta1 + ln beta2
//!          + sum_d w_d^2 / (2 kappa^2) - (D ln 2 - D/2 ln(2 pi kappa^2))
//!          + lambda [ F(X_in -> X_out; k_X, 1/alpha4) + S q/2 ln 2pi + 1/2 sum_s |x_first(s)|^2 ]
//!          + sum_j ln alpha_j
//! ```
//!
//! F is the bound of the private `bound` module: with M = N and Z = X it is the dense term up to the
//! inducing jitter; for any Z it is at least the dense term (the bound is a lower bound
//! on the marginal likelihood), so `L_sparse >= L` everywhere. The parameter vector is
//! the dense one followed by Z: `[X (free rows), ln beta1, ln beta2, ln alpha1..4,
//! Z (M x q, row-major)]`. One evaluation costs O(N M^2 + N M D) time and O(N M + N D)
//! memory.

use std::cell::RefCell;

use ndarray::{s, Array1, Array2, ArrayView2};

use super::{
    check_len, check_theta_and_grad, first_points_prior, pack_rows_and_hyper, row_slots,
    unpack_rows_and_hyper, w_terms, Hyperparameters, Layout, ObjectiveSettings, N_HYPER,
};
use crate::error::{Error, Result};
use crate::kernel::{fill_sq_dists_direct, DynamicsKernel, ObservationKernel};

mod bound;
mod workspace;
pub use bound::INDUCING_JITTER;
use bound::{sum_of_squares, Adjoints};
use workspace::SparseWorkspace;

/// Rows of dF/dK_nm formed at a time ([`bound::DtcBound::gradient_rows`]) before the
/// kernel's chain rule consumes them: 256 x M doubles (200 kB at M = 100) stay in L2
/// between the product that writes them and the pass that reads them.
const GRADIENT_BLOCK_ROWS: usize = 256;

/// `f(r0, b)` for consecutive blocks of at most [`GRADIENT_BLOCK_ROWS`] of `n` rows.
fn for_each_block(n: usize, mut f: impl FnMut(usize, usize) -> Result<()>) -> Result<()> {
    (0..n).step_by(GRADIENT_BLOCK_ROWS).try_for_each(|r0| f(r0, GRADIENT_BLOCK_ROWS.min(n - r0)))
}

/// The GIDRM negative log posterior with the variational DTC bound for f and for the
/// dynamics, for long takes where the dense O(N^3) objective does not fit: see the
/// module docs. Evaluated like [`super::Objective`], with Z at the end of the vector.
#[derive(Debug)]
pub struct SparseObjective {
    layout: Layout,
    settings: ObjectiveSettings,
    /// Centred observed rows (No x D).
    y_obs: Array2<f64>,
    /// Y W (No x D), updated with `w`.
    yw: Array2<f64>,
    /// `|Y W|^2`, updated with `w` (the bound needs it at every evaluation).
    yw_sq: f64,
    w: Array1<f64>,
    free_rows: Vec<usize>,
    row_slot: Vec<Option<usize>>,
    base_x: Array2<f64>,
    n_inducing: usize,
    ws: RefCell<SparseWorkspace>,
}

impl SparseObjective {
    /// A new sparse objective: the arguments of [`super::Objective::new`] and the number
    /// of inducing points `n_inducing` (their start values go into the vector by
    /// [`SparseObjective::pack`]). Errors: [`Error::Shape`] for mismatched sizes,
    /// [`Error::InvalidParameter`] for `n_inducing` outside 1..=N, [`Error::TooFewFrames`]
    /// without an observed frame or a dynamics pair.
    pub fn new(
        layout: Layout,
        settings: ObjectiveSettings,
        y_obs: Array2<f64>,
        base_x: Array2<f64>,
        free_rows: Vec<usize>,
        w: Array1<f64>,
        n_inducing: usize,
    ) -> Result<Self> {
        let (n, q) = (layout.n_frames, layout.latent_dim);
        let (no, np, d) = (layout.observed.len(), layout.pairs_in.len(), y_obs.ncols());
        check_inducing_count(n_inducing, n)?;
        if y_obs.nrows() != no || base_x.dim() != (n, q) || w.len() != d {
            return Err(Error::Shape {
                what: "sparse objective inputs (observed rows, latent points, w)",
                expected: format!("{no} x D rows, {n}x{q} latent points, D = {d} scales"),
                got: format!(
                    "{}x{} rows, {}x{} latent points, {} scales",
                    y_obs.nrows(),
                    d,
                    base_x.nrows(),
                    base_x.ncols(),
                    w.len()
                ),
            });
        }
        if np == 0 || no == 0 {
            return Err(Error::TooFewFrames {
                what: "sparse GIDRM objective (observed frames and dynamics pairs)",
                needed: 2,
                got: no.min(np + 1),
            });
        }
        let row_slot = row_slots(&free_rows, n)?;
        let ws = SparseWorkspace::new(&base_x, n_inducing, no, np, d);
        let yw = &y_obs * &w;
        let yw_sq = sum_of_squares(yw.view());
        Ok(Self {
            layout,
            settings,
            y_obs,
            yw,
            yw_sq,
            w,
            free_rows,
            row_slot,
            base_x,
            n_inducing,
            ws: RefCell::new(ws),
        })
    }

    /// Length of the parameter vector.
    pub fn n_params(&self) -> usize {
        (self.free_rows.len() + self.n_inducing) * self.layout.latent_dim + N_HYPER
    }

    /// Number of inducing points M.
    pub fn n_inducing(&self) -> usize {
        self.n_inducing
    }

    /// The data layout.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// Current channel scales w.
    pub fn w(&self) -> &Array1<f64> {
        &self.w
    }

    /// Set the channel scales w.
    pub fn set_w(&mut self, w: Array1<f64>) {
        self.yw = &self.y_obs * &w;
        self.yw_sq = sum_of_squares(self.yw.view());
        self.w = w;
    }

    /// Position of latent entry (row, dim) in the parameter vector, if that row is free.
    pub fn x_index(&self, row: usize, dim: usize) -> Option<usize> {
        let q = self.layout.latent_dim;
        (dim < q).then(|| self.row_slot.get(row).copied().flatten().map(|k| k * q + dim)).flatten()
    }

    /// Position of inducing entry (point, dim) in the parameter vector.
    pub fn z_index(&self, point: usize, dim: usize) -> Option<usize> {
        let q = self.layout.latent_dim;
        (point < self.n_inducing && dim < q)
            .then(|| self.free_rows.len() * q + N_HYPER + point * q + dim)
    }

    /// Pack latent points (N x q), hyperparameters and inducing points (M x q).
    /// Errors: [`Error::Shape`] for arrays of other shapes.
    pub fn pack(
        &self,
        x: ArrayView2<'_, f64>,
        hyper: &Hyperparameters,
        inducing: ArrayView2<'_, f64>,
    ) -> Result<Vec<f64>> {
        let (n, q, m) = (self.layout.n_frames, self.layout.latent_dim, self.n_inducing);
        if x.dim() != (n, q) || inducing.dim() != (m, q) {
            return Err(Error::Shape {
                what: "latent and inducing points to pack",
                expected: format!("{n}x{q} and {m}x{q}"),
                got: format!("{:?} and {:?}", x.dim(), inducing.dim()),
            });
        }
        let mut theta = Vec::with_capacity(self.n_params());
        pack_rows_and_hyper(&self.free_rows, x, hyper, &mut theta);
        theta.extend(inducing.iter());
        Ok(theta)
    }

    /// Unpack a parameter vector into latent points, hyperparameters, inducing points.
    /// Errors: [`Error::Shape`] for a vector of another length.
    pub fn unpack(&self, theta: &[f64]) -> Result<(Array2<f64>, Hyperparameters, Array2<f64>)> {
        check_len(self.n_params(), theta)?;
        let mut x = self.base_x.clone();
        let mut z = Array2::zeros((self.n_inducing, self.layout.latent_dim));
        let h = self.unpack_into(theta, &mut x, &mut z);
        Ok((x, h, z))
    }

    fn unpack_into(
        &self,
        theta: &[f64],
        x: &mut Array2<f64>,
        z: &mut Array2<f64>,
    ) -> Hyperparameters {
        let h = unpack_rows_and_hyper(&self.free_rows, theta, x);
        let off = self.free_rows.len() * self.layout.latent_dim + N_HYPER;
        for (v, t) in z.iter_mut().zip(&theta[off..]) {
            *v = *t;
        }
        h
    }

    /// Largest jitter any factorisation needed beyond the bound's constant
    /// [`INDUCING_JITTER`] (0 when none).
    pub fn max_jitter(&self) -> f64 {
        self.ws.borrow().max_jitter
    }

    /// Closed-form channel scales `w_d = sqrt(No / (y_d^T (Q + I/beta2)^-1 y_d + 1/kappa^2))`,
    /// the exact minimiser of the sparse objective in w (only the quadratic term of the
    /// bound depends on w).
    pub fn closed_form_w(&self, theta: &[f64]) -> Result<Array1<f64>> {
        check_len(self.n_params(), theta)?;
        let mut guard = self.ws.borrow_mut();
        let ws = &mut *guard;
        let hyper = self.unpack_into(theta, &mut ws.x, &mut ws.z);
        self.fill_geometry(ws);
        let beta = hyper.observation;
        self.fill_observation_kernels(ws, beta)?;
        let diag = beta.noise_free_diagonal_sum(ws.xo.view());
        let y2 = sum_of_squares(self.y_obs.view());
        ws.obs.evaluate(self.y_obs.view(), y2, diag, beta.precision, Adjoints::None)?;
        ws.max_jitter = ws.max_jitter.max(ws.obs.extra_jitter());
        let quad = ws.obs.column_quadratics(self.y_obs.view());
        let no = self.layout.observed.len() as f64;
        let inv_k2 = 1.0 / (self.settings.kappa * self.settings.kappa);
        // s = y_d^T (Q + I/beta2)^-1 y_d >= 0; a negative one (rounding) gives a NaN here
        // and the error below rather than a silently clamped scale.
        let w = quad.mapv(|s| (no / (s + inv_k2)).sqrt());
        match w.iter().position(|v| !v.is_finite()) {
            Some(i) => Err(Error::NonFiniteResult { what: format!("closed-form w entry {i}") }),
            None => Ok(w),
        }
    }

    /// The objective value at `theta`; when `grad` is given, also its gradient.
    pub fn evaluate(&self, theta: &[f64], grad: Option<&mut [f64]>) -> Result<f64> {
        check_theta_and_grad(self.n_params(), theta, grad.as_deref())?;
        let mut guard = self.ws.borrow_mut();
        let ws = &mut *guard;
        let hyper = self.unpack_into(theta, &mut ws.x, &mut ws.z);
        self.fill_geometry(ws);
        let need_grad = grad.is_some();
        ws.gradx.fill(0.0);
        ws.gradz.fill(0.0);
        let (obs_value, g_beta) = self.observation_term(ws, hyper.observation, need_grad)?;
        let (dyn_value, g_alpha) = self.dynamics_term(ws, hyper.dynamics, need_grad)?;
        let value = obs_value + dyn_value;
        if !value.is_finite() {
            return Err(Error::NonFiniteResult {
                what: format!("sparse GIDRM objective is {value}"),
            });
        }
        let Some(grad) = grad else { return Ok(value) };
        let q = self.layout.latent_dim;
        for (k, &r) in self.free_rows.iter().enumerate() {
            for (g, v) in grad[k * q..(k + 1) * q].iter_mut().zip(ws.gradx.row(r)) {
                *g = *v;
            }
        }
        let off = self.free_rows.len() * q;
        grad[off..off + 2].copy_from_slice(&g_beta);
        grad[off + 2..off + N_HYPER].copy_from_slice(&g_alpha);
        for (g, v) in grad[off + N_HYPER..].iter_mut().zip(ws.gradz.iter()) {
            *g = *v;
        }
        if let Some(i) = grad.iter().position(|v| !v.is_finite()) {
            return Err(Error::NonFiniteResult {
                what: format!("sparse GIDRM gradient entry {i}"),
            });
        }
        Ok(value)
    }

    /// Gather the observed rows and the dynamics pairs' rows of X, the inducing points
    /// transposed (for the cross matrices' row loops), their squared distances and Gram
    /// matrix.
    fn fill_geometry(&self, ws: &mut SparseWorkspace) {
        let lay = &self.layout;
        for (i, &r) in lay.observed.iter().enumerate() {
            ws.xo.row_mut(i).assign(&ws.x.row(r));
        }
        for k in 0..lay.pairs_in.len() {
            ws.xin.row_mut(k).assign(&ws.x.row(lay.pairs_in[k]));
            ws.xout.row_mut(k).assign(&ws.x.row(lay.pairs_out[k]));
        }
        ws.zt.assign(&ws.z.t());
        fill_sq_dists_direct(ws.z.view(), &mut ws.r2_mm, Some(&mut ws.gram_mm));
    }

    /// The observation kernel's cross and inducing matrices into the bound's buffers.
    fn fill_observation_kernels(
        &self,
        ws: &mut SparseWorkspace,
        beta: ObservationKernel,
    ) -> Result<()> {
        beta.fill_cross(ws.xo.view(), ws.zt.view(), ws.obs.knm_mut(), &mut ws.e_o, &mut ws.sums)?;
        beta.fill_noise_free(&ws.r2_mm, &mut ws.rbf_mm);
        ws.obs.kmm.assign(&ws.rbf_mm);
        Ok(())
    }

    /// The observation term and, with `need_grad`, its dL/dX and dL/dZ (added into the
    /// workspace) and dL/d ln beta (priors included).
    fn observation_term(
        &self,
        ws: &mut SparseWorkspace,
        beta: ObservationKernel,
        need_grad: bool,
    ) -> Result<(f64, [f64; 2])> {
        let no = self.layout.observed.len() as f64;
        self.fill_observation_kernels(ws, beta)?;
        let diag = beta.noise_free_diagonal_sum(ws.xo.view());
        let wanted = if need_grad { Adjoints::Kernel } else { Adjoints::None };
        let (bound, adjoints) =
            ws.obs.evaluate(self.yw.view(), self.yw_sq, diag, beta.precision, wanted)?;
        ws.max_jitter = ws.max_jitter.max(ws.obs.extra_jitter());
        let value = bound
            + beta.inv_width.ln()
            + beta.precision.ln()
            + w_terms(&self.w, no, self.settings.kappa);
        let Some(adjoints) = adjoints else { return Ok((value, [0.0; 2])) };
        ws.sums.reset();
        for_each_block(ws.xo.nrows(), |r0, b| {
            let rows = s![r0..r0 + b, ..];
            let mut g = ws.g_block.slice_mut(s![..b, ..]);
            ws.obs.gradient_rows(self.yw.view(), r0, g.view_mut())?;
            let (e, x, dx) = (ws.e_o.slice(rows), ws.xo.slice(rows), ws.dx_o.slice_mut(rows));
            beta.backprop_cross_rows(g.view(), e, x, ws.zt.view(), &mut ws.sums, dx)
        })?;
        let [g_cross, _] = beta.finish_cross(&ws.sums, ws.z.view(), &mut ws.dz);
        ws.gradz += &ws.dz;
        let [g_inducing, _] = beta.backprop(
            &ws.obs.g_mm,
            &ws.rbf_mm,
            &ws.r2_mm,
            ws.z.view(),
            &mut ws.h_mm,
            Some(&mut ws.dz),
        );
        ws.gradz += &ws.dz;
        for (i, &r) in self.layout.observed.iter().enumerate() {
            let mut row = ws.gradx.row_mut(r);
            row += &ws.dx_o.row(i);
        }
        Ok((value, [g_cross + g_inducing + 1.0, adjoints.ln_precision + 1.0]))
    }

    /// The dynamics term (weighted by lambda) and, with `need_grad`, its dL/dX and dL/dZ
    /// (added into the workspace) and dL/d ln alpha (priors included).
    fn dynamics_term(
        &self,
        ws: &mut SparseWorkspace,
        alpha: DynamicsKernel,
        need_grad: bool,
    ) -> Result<(f64, [f64; 4])> {
        let lay = &self.layout;
        let lambda = self.settings.lambda;
        alpha.fill_cross(
            ws.xin.view(),
            ws.zt.view(),
            ws.dynb.knm_mut(),
            &mut ws.e_x,
            &mut ws.sums,
        )?;
        alpha.fill_noise_free(&ws.r2_mm, &ws.gram_mm, &mut ws.dynb.kmm, &mut ws.rbf_mm);
        let diag = alpha.noise_free_diagonal_sum(ws.xin.view());
        let wanted = if need_grad { Adjoints::WithOutputs } else { Adjoints::None };
        let y2 = sum_of_squares(ws.xout.view());
        let (bound, adjoints) =
            ws.dynb.evaluate(ws.xout.view(), y2, diag, alpha.precision, wanted)?;
        ws.max_jitter = ws.max_jitter.max(ws.dynb.extra_jitter());
        let value = lambda * (bound + first_points_prior(lay, &ws.x))
            + alpha.to_array().iter().map(|v| v.ln()).sum::<f64>();
        let Some(adjoints) = adjoints else { return Ok((value, [0.0; 4])) };
        ws.sums.reset();
        for_each_block(ws.xin.nrows(), |r0, b| {
            let rows = s![r0..r0 + b, ..];
            let mut g = ws.g_block.slice_mut(s![..b, ..]);
            ws.dynb.gradient_rows(ws.xout.view(), r0, g.view_mut())?;
            let (e, x, dx) = (ws.e_x.slice(rows), ws.xin.slice(rows), ws.dx_in.slice_mut(rows));
            alpha.backprop_cross_rows(g.view(), e, x, ws.zt.view(), &mut ws.sums, dx)
        })?;
        let g_cross = alpha.finish_cross(&ws.sums, ws.z.view(), &mut ws.dz);
        ws.gradz.scaled_add(lambda, &ws.dz);
        let g_inducing = alpha.backprop(
            &ws.dynb.g_mm,
            &ws.rbf_mm,
            &ws.r2_mm,
            &ws.gram_mm,
            ws.z.view(),
            &mut ws.h_mm,
            Some((&mut ws.dz, &mut ws.gz)),
        );
        ws.gradz.scaled_add(lambda, &ws.dz);
        let g_diag =
            alpha.backprop_diagonal_sum(adjoints.diagonal_sum, ws.xin.view(), &mut ws.dx_in);
        for (k, &r) in lay.pairs_in.iter().enumerate() {
            ws.gradx.row_mut(r).scaled_add(lambda, &ws.dx_in.row(k));
        }
        for (k, &r) in lay.pairs_out.iter().enumerate() {
            ws.gradx.row_mut(r).scaled_add(lambda, &ws.dynb.g_y.row(k));
        }
        for &r in &lay.firsts {
            let x_first = ws.x.row(r).to_owned();
            ws.gradx.row_mut(r).scaled_add(lambda, &x_first);
        }
        let mut g = [0.0; 4];
        for (j, v) in g.iter_mut().enumerate() {
            // K_mm carries no noise: its chain rule's noise entry does not apply.
            let inducing = if j == 3 { 0.0 } else { g_inducing[j] };
            *v = lambda * (g_cross[j] + inducing + g_diag[j]) + 1.0;
        }
        g[3] += lambda * adjoints.ln_precision;
        Ok((value, g))
    }
}

/// [`Error::InvalidParameter`] unless 1 <= M <= N: more inducing points than frames
/// only costs time, none leaves no approximation.
pub(crate) fn check_inducing_count(m: usize, n: usize) -> Result<()> {
    if m == 0 || m > n {
        return Err(Error::InvalidParameter {
            name: "inducing (number of inducing points M)",
            value: format!("{m} for {n} frames"),
            reason: "M must be between 1 and the number of frames N",
        });
    }
    Ok(())
}
