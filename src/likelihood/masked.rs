//! The GIDRM objective with an entry-wise missing mask (`docs/model.md` section 2.1).
//!
//! With some channels of a frame missing, the observation term is the exact marginal
//! per channel: channel d's GP marginal over the rows where d is observed. Channels that
//! share a missing pattern (the same set of observed rows R_g) share one kernel matrix
//! `K_g = K_Y(X_{R_g})` and one factorisation:
//!
//! ```text
//! L = sum_g [ D_g N_g/2 ln 2pi + D_g/2 ln|K_g| + 1/2 sum_{d in g} w_d^2 y_d^T K_g^-1 y_d
//!             - N_g sum_{d in g} ln w_d ]
//!   + sum_d [ w_d^2 / (2 kappa^2) - ln 2 + 1/2 ln(2 pi kappa^2) ]
//!   + ln beta1 + ln beta2 + (the dynamics term and its priors, as in `Objective`)
//! ```
//!
//! [`MaskedObjective`] holds one group, the one with most channels, as an ordinary
//! [`Objective`] (which also carries the dynamics term and every prior), and adds the
//! other groups' observation terms. A whole-frame mask has one group and so is exactly
//! the ordinary objective: the fast path is the same code.

use std::cell::Cell;
use std::collections::BTreeMap;
use std::f64::consts::PI;

use ndarray::linalg::general_mat_mul;
use ndarray::{Array1, Array2, ArrayView2, Axis};

use super::{w_terms, Hyperparameters, Layout, Objective, ObjectiveSettings, N_HYPER};
use crate::error::{Error, Result};
use crate::kernel::ObservationKernel;
use crate::linalg::Cholesky;
use crate::numeric::fill_sq_dists;

/// A group of channels observed on the same rows, beyond the main group.
#[derive(Debug)]
struct Group {
    /// Observed rows R_g, ascending.
    rows: Vec<usize>,
    /// The group's channels (indices into the D channels).
    channels: Vec<usize>,
    /// Centred values on the observed rows (N_g x D_g).
    y: Array2<f64>,
    /// `y` scaled by the channel scales.
    yw: Array2<f64>,
    /// The group's channel scales.
    w: Array1<f64>,
}

/// The structure of an entry-wise fit: frames, latent dimension, segments, the data
/// (centred, N x D) and its mask (`true` = missing), all checked by the caller.
#[derive(Debug, Clone, Copy)]
pub struct MaskedData<'a> {
    /// Latent dimension q.
    pub latent_dim: usize,
    /// First frame of each segment.
    pub segment_starts: &'a [usize],
    /// Centred data, N x D; missing entries are never read.
    pub y: ArrayView2<'a, f64>,
    /// Missing entries (`true` = missing), N x D.
    pub mask: ArrayView2<'a, bool>,
}

/// The GIDRM negative log posterior for data with missing entries (any pattern of
/// frames x channels): see the module docs. Same parameter vector as [`Objective`].
#[derive(Debug)]
pub struct MaskedObjective {
    main: Objective,
    main_channels: Vec<usize>,
    extra: Vec<Group>,
    n_channels: usize,
    kappa: f64,
    max_jitter: Cell<f64>,
}

/// Channels grouped by their observed rows, in order of first appearance.
fn group_channels(mask: ArrayView2<'_, bool>) -> Vec<(Vec<usize>, Vec<usize>)> {
    let mut by_pattern: BTreeMap<Vec<usize>, usize> = BTreeMap::new();
    let mut groups: Vec<(Vec<usize>, Vec<usize>)> = Vec::new();
    for (d, col) in mask.axis_iter(Axis(1)).enumerate() {
        let rows: Vec<usize> = (0..col.len()).filter(|&i| !col[i]).collect();
        match by_pattern.get(&rows) {
            Some(&g) => groups[g].1.push(d),
            None => {
                by_pattern.insert(rows.clone(), groups.len());
                groups.push((rows, vec![d]));
            }
        }
    }
    groups
}

impl MaskedObjective {
    /// The whole-frame objective, unchanged: one group of every channel.
    pub fn from_objective(objective: Objective, n_channels: usize, kappa: f64) -> Self {
        Self {
            main: objective,
            main_channels: (0..n_channels).collect(),
            extra: Vec::new(),
            n_channels,
            kappa,
            max_jitter: Cell::new(0.0),
        }
    }

    /// A new objective for `data` (see [`MaskedData`]); `base_x`, `free_rows` and `w` (D)
    /// as in [`Objective::new`]. Errors: [`Error::Shape`] for mismatched sizes,
    /// [`Error::InvalidMask`] for a channel with no observed row.
    pub fn new(
        data: MaskedData<'_>,
        settings: ObjectiveSettings,
        base_x: Array2<f64>,
        free_rows: Vec<usize>,
        w: Array1<f64>,
    ) -> Result<Self> {
        let (n, d) = data.y.dim();
        if data.mask.dim() != (n, d) || w.len() != d {
            return Err(Error::Shape {
                what: "entry mask and w",
                expected: format!("a {n}x{d} mask and {d} channel scales"),
                got: format!("a {:?} mask and {} scales", data.mask.dim(), w.len()),
            });
        }
        let mut groups = group_channels(data.mask);
        if let Some((_, chans)) = groups.iter().find(|(rows, _)| rows.is_empty()) {
            return Err(Error::InvalidMask(format!(
                "channel {} has no observed frame; drop it or observe it somewhere",
                chans[0]
            )));
        }
        let main_at = (0..groups.len()).max_by_key(|&g| (groups[g].1.len(), usize::MAX - g));
        let (main_rows, main_channels) = groups.swap_remove(main_at.unwrap_or(0));
        let mut row_missing = vec![true; n];
        for &r in &main_rows {
            row_missing[r] = false;
        }
        let layout = Layout::new(n, data.latent_dim, &row_missing, data.segment_starts)?;
        let pick =
            |rows: &[usize], chans: &[usize]| data.y.select(Axis(0), rows).select(Axis(1), chans);
        let main = Objective::new(
            layout,
            settings,
            pick(&main_rows, &main_channels),
            base_x,
            free_rows,
            w.select(Axis(0), &main_channels),
        )?;
        let extra = groups
            .into_iter()
            .map(|(rows, channels)| {
                let y = pick(&rows, &channels);
                let w = w.select(Axis(0), &channels);
                Group { yw: &y * &w, y, w, rows, channels }
            })
            .collect();
        Ok(Self {
            main,
            main_channels,
            extra,
            n_channels: d,
            kappa: settings.kappa,
            max_jitter: Cell::new(0.0),
        })
    }

    /// The ordinary objective when the mask is whole-frame (one group), else `None`.
    pub fn as_whole_frame(&self) -> Option<&Objective> {
        self.extra.is_empty().then_some(&self.main)
    }

    /// Number of distinct missing patterns (kernel factorisations per evaluation).
    pub fn n_groups(&self) -> usize {
        1 + self.extra.len()
    }

    /// Length of the parameter vector.
    pub fn n_params(&self) -> usize {
        self.main.n_params()
    }

    /// Position of latent entry (row, dim) in the parameter vector (see [`Objective::x_index`]).
    pub fn x_index(&self, row: usize, dim: usize) -> Option<usize> {
        self.main.x_index(row, dim)
    }

    /// Pack latent points and hyperparameters (see [`Objective::pack`]).
    pub fn pack(&self, x: ArrayView2<'_, f64>, hyper: &Hyperparameters) -> Result<Vec<f64>> {
        self.main.pack(x, hyper)
    }

    /// Unpack a parameter vector (see [`Objective::unpack`]).
    pub fn unpack(&self, theta: &[f64]) -> Result<(Array2<f64>, Hyperparameters)> {
        self.main.unpack(theta)
    }

    /// Largest jitter any factorisation needed so far (0 when none).
    pub fn max_jitter(&self) -> f64 {
        self.main.max_jitter().max(self.max_jitter.get())
    }

    /// Current channel scales w (D).
    pub fn w(&self) -> Array1<f64> {
        let mut w = Array1::zeros(self.n_channels);
        for (k, &c) in self.main_channels.iter().enumerate() {
            w[c] = self.main.w()[k];
        }
        for g in &self.extra {
            for (k, &c) in g.channels.iter().enumerate() {
                w[c] = g.w[k];
            }
        }
        w
    }

    /// Set the channel scales w (D entries). Errors: [`Error::Shape`].
    pub fn set_w(&mut self, w: Array1<f64>) -> Result<()> {
        if w.len() != self.n_channels {
            return Err(Error::Shape {
                what: "w",
                expected: self.n_channels.to_string(),
                got: w.len().to_string(),
            });
        }
        self.main.set_w(w.select(Axis(0), &self.main_channels));
        for g in &mut self.extra {
            g.w = w.select(Axis(0), &g.channels);
            g.yw = &g.y * &g.w;
        }
        Ok(())
    }

    /// Closed-form channel scales, per channel over its own observed rows:
    /// `w_d = sqrt(N_g / (y_d^T K_g^-1 y_d + 1/kappa^2))`, the exact minimiser in w.
    pub fn closed_form_w(&self, theta: &[f64]) -> Result<Array1<f64>> {
        let main_w = self.main.closed_form_w(theta)?;
        let mut w = Array1::zeros(self.n_channels);
        for (k, &c) in self.main_channels.iter().enumerate() {
            w[c] = main_w[k];
        }
        if self.extra.is_empty() {
            return Ok(w);
        }
        let (x, h) = self.main.unpack(theta)?;
        let inv_k2 = 1.0 / (self.kappa * self.kappa);
        for g in &self.extra {
            let k = h.observation.matrix(x.select(Axis(0), &g.rows).view());
            let a = Cholesky::factor(k.view(), "K_Y of a channel group")?.solve(g.y.view())?;
            let quad = (&g.y * &a).sum_axis(Axis(0));
            let ng = g.rows.len() as f64;
            for (k, &c) in g.channels.iter().enumerate() {
                w[c] = (ng / (quad[k] + inv_k2)).sqrt();
            }
        }
        Ok(w)
    }

    /// The objective value at `theta`; when `grad` is given, also its gradient.
    pub fn evaluate(&self, theta: &[f64], mut grad: Option<&mut [f64]>) -> Result<f64> {
        let mut value = self.main.evaluate(theta, grad.as_deref_mut())?;
        if self.extra.is_empty() {
            return Ok(value);
        }
        let (x, h) = self.main.unpack(theta)?;
        for g in &self.extra {
            value += self.group_term(g, &x, h.observation, grad.as_deref_mut())?;
        }
        if !value.is_finite() {
            return Err(Error::NonFiniteResult {
                what: format!("masked GIDRM objective is {value}"),
            });
        }
        if let Some(i) = grad.and_then(|g| g.iter().position(|v| !v.is_finite())) {
            return Err(Error::NonFiniteResult {
                what: format!("masked GIDRM gradient entry {i}"),
            });
        }
        Ok(value)
    }

    /// One extra group's observation term (its w priors included); with `grad`, adds its
    /// gradient in the free latent rows and ln beta.
    fn group_term(
        &self,
        g: &Group,
        x: &Array2<f64>,
        beta: ObservationKernel,
        grad: Option<&mut [f64]>,
    ) -> Result<f64> {
        let (ng, dg) = g.y.dim();
        let xo = x.select(Axis(0), &g.rows);
        let mut r2 = Array2::zeros((ng, ng));
        fill_sq_dists(xo.view(), &mut r2);
        let mut k = Array2::zeros((ng, ng));
        let mut rbf = Array2::zeros((ng, ng));
        beta.fill_matrix(&r2, &mut k, &mut rbf);
        let chol = Cholesky::factor(k.view(), "K_Y of a channel group")?;
        self.max_jitter.set(self.max_jitter.get().max(chol.jitter()));
        let mut a = g.yw.clone();
        chol.solve_in_place(&mut a)?;
        let quad: f64 = g.yw.iter().zip(a.iter()).map(|(u, v)| u * v).sum();
        let (ngf, dgf) = (ng as f64, dg as f64);
        let value = 0.5 * dgf * ngf * (2.0 * PI).ln()
            + 0.5 * dgf * chol.log_det()
            + 0.5 * quad
            + w_terms(&g.w, ngf, self.kappa);
        let Some(grad) = grad else { return Ok(value) };
        let mut gk = Array2::zeros((ng, ng));
        chol.inverse_into(&mut gk)?;
        general_mat_mul(-0.5, &a, &a.t(), 0.5 * dgf, &mut gk);
        let mut hx = Array2::zeros(xo.dim());
        let [d_beta1, d_beta2] = beta.backprop(&gk, &rbf, &r2, xo.view(), Some(&mut hx));
        let off = self.main.n_params() - N_HYPER;
        grad[off] += d_beta1;
        grad[off + 1] += d_beta2;
        for (i, &r) in g.rows.iter().enumerate() {
            for m in 0..xo.ncols() {
                if let Some(idx) = self.main.x_index(r, m) {
                    grad[idx] += hx[[i, m]];
                }
            }
        }
        Ok(value)
    }
}
