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

use ndarray::{Array1, Array2, ArrayView2};

use super::{
    check_len, check_theta_and_grad, pack_rows_and_hyper, row_slots, unpack_rows_and_hyper,
    Hyperparameters, Layout, ObjectiveSettings, N_HYPER,
};
use crate::error::{Error, Result};
use crate::kernel::fill_sq_dists_direct;

mod bound;
mod terms;
mod workspace;
use super::sum_of_squares;
use bound::Adjoints;
pub use bound::INDUCING_JITTER;
use terms::{
    apply_dynamics, apply_observation, dynamics_term, fill_observation_kernels, observation_term,
    ObservationInputs,
};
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
    /// Whether the two terms run on two threads ([`SparseObjective::set_parallel_terms`]).
    parallel_terms: bool,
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
            parallel_terms: false,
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
        let hyper = self.unpack_into(theta, &mut ws.geo.x, &mut ws.geo.z);
        self.fill_geometry(ws);
        let beta = hyper.observation;
        let ob = &mut ws.obs;
        fill_observation_kernels(&ws.geo, ob, beta)?;
        let diag = beta.noise_free_diagonal_sum(ob.xo.view());
        let y2 = sum_of_squares(self.y_obs.view());
        ob.bound.evaluate(self.y_obs.view(), y2, diag, beta.precision, Adjoints::None)?;
        ws.max_jitter = ws.max_jitter.max(ob.bound.extra_jitter());
        let quad = ob.bound.column_quadratics(self.y_obs.view());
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

    /// Whether one evaluation runs its two terms on two threads (default `false`): see
    /// [`SparseObjective::set_parallel_terms`].
    pub fn parallel_terms(&self) -> bool {
        self.parallel_terms
    }

    /// Run the observation and dynamics terms of each evaluation concurrently (`true`)
    /// or one after the other (`false`, the default). Value and gradient are bitwise
    /// the same either way (the terms' contributions are summed in one fixed order).
    /// Off by default because the usual use of a second core is another independent fit
    /// (another window or gap); it pays for one long fit on an otherwise idle core.
    pub fn set_parallel_terms(&mut self, on: bool) {
        self.parallel_terms = on;
    }

    /// The objective value at `theta`; when `grad` is given, also its gradient.
    pub fn evaluate(&self, theta: &[f64], grad: Option<&mut [f64]>) -> Result<f64> {
        check_theta_and_grad(self.n_params(), theta, grad.as_deref())?;
        let mut guard = self.ws.borrow_mut();
        let ws = &mut *guard;
        let hyper = self.unpack_into(theta, &mut ws.geo.x, &mut ws.geo.z);
        self.fill_geometry(ws);
        let need_grad = grad.is_some();
        let (lay, lambda) = (&self.layout, self.settings.lambda);
        let inputs = ObservationInputs {
            yw: self.yw.view(),
            yw_sq: self.yw_sq,
            w: &self.w,
            kappa: self.settings.kappa,
        };
        let SparseWorkspace { geo, obs, dynamics, .. } = ws;
        let geo = &*geo;
        let (obs_result, dyn_result) = both(
            self.parallel_terms,
            || observation_term(geo, obs, hyper.observation, &inputs, need_grad),
            || dynamics_term(geo, dynamics, hyper.dynamics, lay, lambda, need_grad),
        );
        let (obs_value, g_beta) = obs_result?;
        ws.max_jitter = ws.max_jitter.max(ws.obs.bound.extra_jitter());
        let (dyn_value, g_alpha) = dyn_result?;
        ws.max_jitter = ws.max_jitter.max(ws.dynamics.bound.extra_jitter());
        let value = obs_value + dyn_value;
        if !value.is_finite() {
            return Err(Error::NonFiniteResult {
                what: format!("sparse GIDRM objective is {value}"),
            });
        }
        let Some(grad) = grad else { return Ok(value) };
        ws.gradx.fill(0.0);
        ws.gradz.fill(0.0);
        apply_observation(&ws.obs, &lay.observed, &mut ws.gradx, &mut ws.gradz);
        apply_dynamics(&ws.dynamics, lay, lambda, &ws.geo.x, &mut ws.gradx, &mut ws.gradz);
        let q = lay.latent_dim;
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
        let geo = &mut ws.geo;
        for (i, &r) in lay.observed.iter().enumerate() {
            ws.obs.xo.row_mut(i).assign(&geo.x.row(r));
        }
        let dy = &mut ws.dynamics;
        for k in 0..lay.pairs_in.len() {
            dy.xin.row_mut(k).assign(&geo.x.row(lay.pairs_in[k]));
            dy.xout.row_mut(k).assign(&geo.x.row(lay.pairs_out[k]));
        }
        geo.zt.assign(&geo.z.t());
        fill_sq_dists_direct(geo.z.view(), &mut geo.r2_mm, Some(&mut geo.gram_mm));
    }
}

/// `(a(), b())`, on two threads when `parallel` (rayon's `join` with the `threads`
/// feature, else a scoped thread), one after the other otherwise. A panic in either
/// is resumed on the caller.
fn both<A, B, RA, RB>(parallel: bool, a: A, b: B) -> (RA, RB)
where
    A: FnOnce() -> RA + Send,
    B: FnOnce() -> RB + Send,
    RA: Send,
    RB: Send,
{
    if !parallel {
        let ra = a();
        return (ra, b());
    }
    #[cfg(feature = "threads")]
    {
        rayon::join(a, b)
    }
    #[cfg(not(feature = "threads"))]
    {
        std::thread::scope(|s| {
            let handle = s.spawn(b);
            let ra = a();
            (ra, handle.join().unwrap_or_else(|e| std::panic::resume_unwind(e)))
        })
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
