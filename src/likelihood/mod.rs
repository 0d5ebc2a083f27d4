//! The GIDRM negative log posterior and its analytic gradient (`docs/model.md` section 2).
//!
//! ```text
//! L = D No/2 ln 2pi + D/2 ln|K_Y| + 1/2 sum_d w_d^2 y_d^T K_Y^-1 y_d - No sum_d ln w_d
//!   + ln beta1 + ln beta2 + sum_d w_d^2 / (2 kappa^2) - (D ln 2 - D/2 ln(2 pi kappa^2))
//!   + lambda [ q Np/2 ln 2pi + q/2 ln|K_X| + 1/2 tr(K_X^-1 Xout Xout^T)
//!              + S q/2 ln 2pi + 1/2 sum_s |x_first(s)|^2 ]
//!   + sum_j ln alpha_j
//! ```
//! `K_Y` is built on the latent points of the *observed* rows only (No of them): that is
//! the exact marginal over missing rows, so missing frames' latent points are held by the
//! dynamics term alone. `K_X` is built on the rows that have a successor in their segment.
//!
//! The parameter vector is `[X (free rows, row-major), ln beta1, ln beta2, ln alpha1..4]`;
//! W is not in it: it is set in closed form between optimiser runs
//! ([`Objective::closed_form_w`]). The hot path ([`Objective::evaluate`]) reuses one
//! workspace of buffers, uses Cholesky solves and forms the inverse only because the
//! gradient's trace terms need every entry of it.

use std::cell::RefCell;
use std::f64::consts::PI;

use ndarray::{Array1, Array2, ArrayView2, Axis, ShapeBuilder};

use crate::error::{Error, Result};
use crate::kernel::{fill_sq_dists_direct_in, DynamicsKernel, ObservationKernel, Triangle};
use crate::linalg::Cholesky;

mod masked;
mod packing;
pub mod sparse;
mod workspace;
pub use masked::{MaskedData, MaskedObjective};
use packing::{
    check_len, check_theta_and_grad, pack_rows_and_hyper, row_slots, unpack_rows_and_hyper,
};
pub use sparse::SparseObjective;
use workspace::Workspace;

/// Number of hyperparameters in the parameter vector (2 observation + 4 dynamics).
pub const N_HYPER: usize = 6;

/// All kernel hyperparameters of a GIDRM.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Hyperparameters {
    /// beta: observation kernel.
    pub observation: ObservationKernel,
    /// alpha: dynamics kernel.
    pub dynamics: DynamicsKernel,
}

impl Hyperparameters {
    /// The six values [beta1, beta2, alpha1, alpha2, alpha3, alpha4].
    pub fn to_array(&self) -> [f64; N_HYPER] {
        let b = self.observation.to_array();
        let a = self.dynamics.to_array();
        [b[0], b[1], a[0], a[1], a[2], a[3]]
    }

    /// Build from [beta1, beta2, alpha1, alpha2, alpha3, alpha4].
    pub fn from_array(v: [f64; N_HYPER]) -> Self {
        Self {
            observation: ObservationKernel::from_array([v[0], v[1]]),
            dynamics: DynamicsKernel::from_array([v[2], v[3], v[4], v[5]]),
        }
    }

    /// Check that every value is finite and positive.
    pub fn validate(&self) -> Result<()> {
        const NAMES: [&str; N_HYPER] = [
            "beta1 (observation inverse width)",
            "beta2 (observation noise precision)",
            "alpha1 (dynamics rbf amplitude)",
            "alpha2 (dynamics rbf inverse width)",
            "alpha3 (dynamics linear weight)",
            "alpha4 (dynamics noise precision)",
        ];
        for (v, name) in self.to_array().iter().zip(NAMES) {
            if !(v.is_finite() && *v > 0.0) {
                return Err(Error::InvalidParameter {
                    name,
                    value: v.to_string(),
                    reason: "hyperparameters must be finite and positive",
                });
            }
        }
        Ok(())
    }
}

/// Which latent points and frames the objective sees: the structure of the data.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Layout {
    /// Number of frames N (latent rows).
    pub n_frames: usize,
    /// Latent dimension q.
    pub latent_dim: usize,
    /// Indices of observed frames (rows of `K_Y`), ascending.
    pub observed: Vec<usize>,
    /// Dynamics pairs: `pairs_in[k] -> pairs_out[k]` (consecutive frames of one segment).
    pub pairs_in: Vec<usize>,
    /// Successor of each `pairs_in` entry.
    pub pairs_out: Vec<usize>,
    /// First frame of each segment (gets the N(0, I) prior).
    pub firsts: Vec<usize>,
}

impl Layout {
    /// Build from N, q, a missing-frame mask (`true` = missing) and segment starts.
    /// Inputs are assumed validated (see `TrainingSet`).
    pub fn new(
        n_frames: usize,
        latent_dim: usize,
        missing: &[bool],
        segment_starts: &[usize],
    ) -> Result<Self> {
        if missing.len() != n_frames {
            return Err(Error::Shape {
                what: "missing-frame mask",
                expected: format!("{n_frames} entries"),
                got: missing.len().to_string(),
            });
        }
        if segment_starts.first() != Some(&0)
            || segment_starts.windows(2).any(|w| w[1] <= w[0])
            || segment_starts.iter().any(|&s| s >= n_frames)
        {
            return Err(Error::InvalidMask(format!(
                "segment starts {segment_starts:?} must begin at 0, increase and stay below {n_frames}"
            )));
        }
        let observed = (0..n_frames).filter(|&i| !missing[i]).collect();
        let mut pairs_in = Vec::new();
        let mut pairs_out = Vec::new();
        for (s, &start) in segment_starts.iter().enumerate() {
            let end = segment_starts.get(s + 1).copied().unwrap_or(n_frames);
            for t in start..end.saturating_sub(1) {
                pairs_in.push(t);
                pairs_out.push(t + 1);
            }
        }
        Ok(Self {
            n_frames,
            latent_dim,
            observed,
            pairs_in,
            pairs_out,
            firsts: segment_starts.to_vec(),
        })
    }
}

/// Settings of the objective that are not optimised.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObjectiveSettings {
    /// Weight of the dynamics term (1 = GPDM, D/q = balanced GPDM).
    pub lambda: f64,
    /// Scale of the half-normal prior on w (the original code: 1e3).
    pub kappa: f64,
}

/// The negative log posterior of a GIDRM for fixed data, W and settings, as a function
/// of the packed parameter vector. Cheap to evaluate repeatedly: see the module docs.
#[derive(Debug)]
pub struct Objective {
    layout: Layout,
    settings: ObjectiveSettings,
    /// Centred observed rows (No x D).
    y_obs: Array2<f64>,
    /// Y W (No x D, column-major like the solves' buffer `a`), updated with `w`.
    yw: Array2<f64>,
    w: Array1<f64>,
    /// Latent rows that are optimised (the others stay at `base_x`).
    free_rows: Vec<usize>,
    /// Position of each row in the parameter vector (None = fixed).
    row_slot: Vec<Option<usize>>,
    base_x: Array2<f64>,
    ws: RefCell<Workspace>,
}

/// `y W` (each channel times its scale), column-major: the layout of the workspace's
/// `a`, which the solves and the small-matrix kernels read column by column.
fn scaled_columns(y: &Array2<f64>, w: &Array1<f64>) -> Array2<f64> {
    let mut yw = Array2::zeros(y.dim().f());
    yw.assign(&(y * w));
    yw
}

/// `sum_ij y_ij^2`, in memory order where `y` is contiguous (the dense objective's
/// solves run on column-major buffers), else in logical order.
pub(crate) fn sum_of_squares(y: ArrayView2<'_, f64>) -> f64 {
    match y.as_slice_memory_order() {
        Some(v) => v.iter().map(|x| x * x).sum(),
        None => y.iter().map(|x| x * x).sum(),
    }
}

fn ln_2pi() -> f64 {
    (2.0 * PI).ln()
}

/// The channel scales' part of the observation term for `n_rows` rows: the Jacobian
/// `-n_rows sum_d ln w_d` and the half-normal prior `sum_d w_d^2 / (2 kappa^2) -
/// (D ln 2 - D/2 ln(2 pi kappa^2))` (shared by the dense, masked and sparse objectives).
fn w_terms(w: &Array1<f64>, n_rows: f64, kappa: f64) -> f64 {
    let d = w.len() as f64;
    let kappa2 = kappa * kappa;
    let sum_ln_w: f64 = w.iter().map(|v| v.ln()).sum();
    let sum_w2: f64 = w.iter().map(|v| v * v).sum();
    -n_rows * sum_ln_w + sum_w2 / (2.0 * kappa2)
        - (d * 2f64.ln() - 0.5 * d * (2.0 * PI * kappa2).ln())
}

/// The first points' prior `sum_s (q/2 ln 2pi + 1/2 |x_first(s)|^2)` of the dynamics
/// term (before lambda), for latent points `x`.
fn first_points_prior(lay: &Layout, x: &Array2<f64>) -> f64 {
    let first_sq: f64 = lay.firsts.iter().map(|&r| x.row(r).dot(&x.row(r))).sum();
    0.5 * lay.firsts.len() as f64 * lay.latent_dim as f64 * ln_2pi() + 0.5 * first_sq
}

impl Objective {
    /// A new objective. `y_obs` are the centred observed rows (in `layout.observed`
    /// order), `base_x` the N x q latent points (fixed rows keep these values),
    /// `free_rows` which latent rows are optimised, `w` the channel scales.
    pub fn new(
        layout: Layout,
        settings: ObjectiveSettings,
        y_obs: Array2<f64>,
        base_x: Array2<f64>,
        free_rows: Vec<usize>,
        w: Array1<f64>,
    ) -> Result<Self> {
        let (n, q) = (layout.n_frames, layout.latent_dim);
        let no = layout.observed.len();
        let np = layout.pairs_in.len();
        let d = y_obs.ncols();
        if y_obs.nrows() != no {
            return Err(Error::Shape {
                what: "observed rows",
                expected: format!("{no} rows"),
                got: format!("{}x{}", y_obs.nrows(), d),
            });
        }
        if base_x.dim() != (n, q) {
            return Err(Error::Shape {
                what: "latent points",
                expected: format!("{n}x{q}"),
                got: format!("{}x{}", base_x.nrows(), base_x.ncols()),
            });
        }
        if w.len() != d {
            return Err(Error::Shape {
                what: "w",
                expected: format!("{d}"),
                got: format!("{}", w.len()),
            });
        }
        if np == 0 || no == 0 {
            return Err(Error::TooFewFrames {
                what: "GIDRM objective (observed frames and dynamics pairs)",
                needed: 2,
                got: no.min(np + 1),
            });
        }
        let row_slot = row_slots(&free_rows, n)?;
        let ws = Workspace::new(&base_x, no, np, d);
        let yw = scaled_columns(&y_obs, &w);
        Ok(Self {
            layout,
            settings,
            y_obs,
            yw,
            w,
            free_rows,
            row_slot,
            base_x,
            ws: RefCell::new(ws),
        })
    }

    /// Length of the parameter vector.
    pub fn n_params(&self) -> usize {
        self.free_rows.len() * self.layout.latent_dim + N_HYPER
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
        self.yw = scaled_columns(&self.y_obs, &w);
        self.w = w;
    }

    /// Position of latent entry (row, dim) in the parameter vector, if that row is free.
    /// `None` for a fixed row or an entry out of range.
    pub fn x_index(&self, row: usize, dim: usize) -> Option<usize> {
        if dim >= self.layout.latent_dim {
            return None;
        }
        self.row_slot.get(row).copied().flatten().map(|k| k * self.layout.latent_dim + dim)
    }

    /// Pack latent points (N x q) and hyperparameters into a parameter vector.
    /// Errors: [`Error::Shape`] for latent points of another shape.
    pub fn pack(&self, x: ArrayView2<'_, f64>, hyper: &Hyperparameters) -> Result<Vec<f64>> {
        let (n, q) = (self.layout.n_frames, self.layout.latent_dim);
        if x.dim() != (n, q) {
            return Err(Error::Shape {
                what: "latent points to pack",
                expected: format!("{n}x{q}"),
                got: format!("{}x{}", x.nrows(), x.ncols()),
            });
        }
        let mut theta = Vec::with_capacity(self.n_params());
        pack_rows_and_hyper(&self.free_rows, x, hyper, &mut theta);
        Ok(theta)
    }

    fn check_len(&self, theta: &[f64]) -> Result<()> {
        check_len(self.n_params(), theta)
    }

    /// Unpack a parameter vector into latent points (N x q) and hyperparameters.
    /// Errors: [`Error::Shape`] for a vector of another length.
    pub fn unpack(&self, theta: &[f64]) -> Result<(Array2<f64>, Hyperparameters)> {
        self.check_len(theta)?;
        let mut x = self.base_x.clone();
        let h = self.unpack_into(theta, &mut x);
        Ok((x, h))
    }

    fn unpack_into(&self, theta: &[f64], x: &mut Array2<f64>) -> Hyperparameters {
        unpack_rows_and_hyper(&self.free_rows, theta, x)
    }

    /// Largest jitter any factorisation needed so far (0 when none).
    pub fn max_jitter(&self) -> f64 {
        self.ws.borrow().max_jitter
    }

    /// Closed-form channel scales for the latent points and hyperparameters in `theta`:
    /// `w_d = sqrt(No / (y_d^T K_Y^-1 y_d + 1/kappa^2))`, the exact minimiser of L in w.
    pub fn closed_form_w(&self, theta: &[f64]) -> Result<Array1<f64>> {
        let (x, h) = self.unpack(theta)?;
        let xo = x.select(Axis(0), &self.layout.observed);
        let k = h.observation.matrix(xo.view());
        let chol = Cholesky::factor(k.view(), "K_Y")?;
        let a = chol.solve(self.y_obs.view())?;
        let no = self.layout.observed.len() as f64;
        let inv_k2 = 1.0 / (self.settings.kappa * self.settings.kappa);
        let quad = (&self.y_obs * &a).sum_axis(Axis(0));
        Ok(quad.mapv(|s| (no / (s + inv_k2)).sqrt()))
    }

    /// The objective value at `theta`; when `grad` is given, also its gradient.
    pub fn evaluate(&self, theta: &[f64], grad: Option<&mut [f64]>) -> Result<f64> {
        check_theta_and_grad(self.n_params(), theta, grad.as_deref())?;
        let mut guard = self.ws.borrow_mut();
        let ws = &mut *guard;
        let hyper = self.unpack_into(theta, &mut ws.x);
        if !(ws.geometry_ready && self.free_rows.is_empty()) {
            self.fill_geometry(ws);
        }
        let need_grad = grad.is_some();
        let obs_value = self.observation_term(ws, hyper.observation, need_grad)?;
        let dyn_value = self.dynamics_term(ws, hyper.dynamics, need_grad)?;
        let value = obs_value + dyn_value;
        if !value.is_finite() {
            return Err(Error::NonFiniteResult { what: format!("GIDRM objective is {value}") });
        }
        let Some(grad) = grad else { return Ok(value) };
        ws.gradx.fill(0.0);
        let [g_ln_beta1, g_ln_beta2] = self.observation_gradient(ws, hyper.observation)?;
        let g_ln_alpha = self.dynamics_gradient(ws, hyper.dynamics)?;
        let q = self.layout.latent_dim;
        // ---- pack ----
        for (k, &r) in self.free_rows.iter().enumerate() {
            for m in 0..q {
                grad[k * q + m] = ws.gradx[[r, m]];
            }
        }
        let off = self.free_rows.len() * q;
        grad[off] = g_ln_beta1;
        grad[off + 1] = g_ln_beta2;
        grad[off + 2..off + N_HYPER].copy_from_slice(&g_ln_alpha);
        if let Some(i) = grad.iter().position(|v| !v.is_finite()) {
            return Err(Error::NonFiniteResult { what: format!("GIDRM gradient entry {i}") });
        }
        Ok(value)
    }

    /// Gather the observed rows and the dynamics pairs' rows of X, and fill their
    /// squared distances (and the Gram matrix of the dynamics inputs, from which its
    /// distances come).
    fn fill_geometry(&self, ws: &mut Workspace) {
        let lay = &self.layout;
        for (i, &r) in lay.observed.iter().enumerate() {
            ws.xo.row_mut(i).assign(&ws.x.row(r));
        }
        fill_sq_dists_direct_in(Triangle::Upper, ws.xo.view(), &mut ws.r2, None);
        for k in 0..lay.pairs_in.len() {
            ws.xin.row_mut(k).assign(&ws.x.row(lay.pairs_in[k]));
            ws.xout.row_mut(k).assign(&ws.x.row(lay.pairs_out[k]));
        }
        fill_sq_dists_direct_in(Triangle::Upper, ws.xin.view(), &mut ws.r2x, Some(&mut ws.gram));
        ws.geometry_ready = true;
    }

    /// The observation term of L (eq. 4 with W): K_Y on the observed frames and its
    /// factor left in the workspace, and with `need_grad` also `A = K_Y^-1 Y W` (the
    /// value needs only the half solve `L^-1 Y W`).
    fn observation_term(
        &self,
        ws: &mut Workspace,
        beta: ObservationKernel,
        need_grad: bool,
    ) -> Result<f64> {
        let lay = &self.layout;
        let d = self.y_obs.ncols() as f64;
        let no = lay.observed.len();
        beta.fill_rbf(Triangle::Upper, &ws.r2, &mut ws.rbf);
        ws.chol.refactor_symmetric(ws.rbf.view(), beta.noise_variance(), "K_Y")?;
        ws.max_jitter = ws.max_jitter.max(ws.chol.jitter());
        ws.a.assign(&self.yw);
        ws.chol.solve_lower_in_place(&mut ws.a)?;
        let quad = sum_of_squares(ws.a.view());
        if need_grad {
            ws.chol.solve_upper_in_place(&mut ws.a)?;
        }
        let obs_value = 0.5 * d * no as f64 * ln_2pi()
            + 0.5 * d * ws.chol.log_det()
            + 0.5 * quad
            + beta.inv_width.ln()
            + beta.precision.ln()
            + w_terms(&self.w, no as f64, self.settings.kappa);
        Ok(obs_value)
    }

    /// The dynamics term of L (eq. 3): K_X on the dynamics pairs and its factor left in
    /// the workspace, and with `need_grad` also `B = K_X^-1 Xout`.
    fn dynamics_term(
        &self,
        ws: &mut Workspace,
        alpha: DynamicsKernel,
        need_grad: bool,
    ) -> Result<f64> {
        let lay = &self.layout;
        let q = lay.latent_dim;
        let np = lay.pairs_in.len();
        alpha.fill_noise_free_in(Triangle::Upper, &ws.r2x, &ws.gram, &mut ws.kx, &mut ws.rbfx);
        ws.cholx.refactor_symmetric(ws.kx.view(), alpha.noise_variance(), "K_X")?;
        ws.max_jitter = ws.max_jitter.max(ws.cholx.jitter());
        ws.b.assign(&ws.xout);
        ws.cholx.solve_lower_in_place(&mut ws.b)?;
        let tr = sum_of_squares(ws.b.view());
        if need_grad {
            ws.cholx.solve_upper_in_place(&mut ws.b)?;
        }
        let lambda = self.settings.lambda;
        let qf = q as f64;
        let dyn_value = lambda
            * (0.5 * qf * np as f64 * ln_2pi()
                + 0.5 * qf * ws.cholx.log_det()
                + 0.5 * tr
                + first_points_prior(lay, &ws.x))
            + alpha.to_array().iter().map(|v| v.ln()).sum::<f64>();
        Ok(dyn_value)
    }

    /// The observation term's gradient: G = dL/dK_Y = 1/2 (D K^-1 - A A^T), through the
    /// kernel ([`ObservationKernel::backprop`]); adds dL/dX into the workspace and
    /// returns dL/d ln beta (priors included).
    fn observation_gradient(
        &self,
        ws: &mut Workspace,
        beta: ObservationKernel,
    ) -> Result<[f64; 2]> {
        let lay = &self.layout;
        let q = lay.latent_dim;
        let d = self.y_obs.ncols() as f64;
        let x_free = !self.free_rows.is_empty();
        ws.chol.inverse_minus_outer_upper_into(0.5 * d, ws.a.view(), 0.5, &mut ws.g)?;
        let [d_beta1, d_beta2] =
            beta.backprop(&ws.g, &ws.rbf, &ws.r2, ws.xo.view(), x_free.then_some(&mut ws.hx_o));
        let g_ln_beta1 = d_beta1 + 1.0;
        let g_ln_beta2 = d_beta2 + 1.0;
        if x_free {
            for (i, &r) in lay.observed.iter().enumerate() {
                for m in 0..q {
                    ws.gradx[[r, m]] += ws.hx_o[[i, m]];
                }
            }
        }
        Ok([g_ln_beta1, g_ln_beta2])
    }

    /// The dynamics term's gradient: Gx = lambda/2 (q Kx^-1 - B B^T), through the kernel
    /// ([`DynamicsKernel::backprop`]); adds dL/dX into the workspace and returns
    /// dL/d ln alpha (priors included).
    fn dynamics_gradient(&self, ws: &mut Workspace, alpha: DynamicsKernel) -> Result<[f64; 4]> {
        let lay = &self.layout;
        let q = lay.latent_dim;
        let qf = q as f64;
        let lambda = self.settings.lambda;
        let x_free = !self.free_rows.is_empty();
        ws.cholx.inverse_minus_outer_upper_into(
            0.5 * lambda * qf,
            ws.b.view(),
            0.5 * lambda,
            &mut ws.gx,
        )?;
        let d_alpha = alpha.backprop(
            &ws.gx,
            &ws.rbfx,
            &ws.r2x,
            &ws.gram,
            ws.xin.view(),
            x_free.then_some((&mut ws.hx_in, &mut ws.gx_in)),
        );
        let g_ln_alpha = d_alpha.map(|v| v + 1.0);
        if x_free {
            for (k, &r) in lay.pairs_in.iter().enumerate() {
                for m in 0..q {
                    ws.gradx[[r, m]] += ws.hx_in[[k, m]];
                }
            }
            for (k, &ro) in lay.pairs_out.iter().enumerate() {
                for m in 0..q {
                    ws.gradx[[ro, m]] += lambda * ws.b[[k, m]];
                }
            }
            for &r in &lay.firsts {
                for m in 0..q {
                    ws.gradx[[r, m]] += lambda * ws.x[[r, m]];
                }
            }
        }
        Ok(g_ln_alpha)
    }
}

#[cfg(test)]
mod tests;
