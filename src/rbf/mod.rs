//! Gaussian radial-basis-function networks whose centres are chosen by orthogonal
//! forward selection (orthogonal least squares).
//!
//! This is the back-mapping `g` of IDRPPO (poses -> latent points, paper eqs. 5-12,
//! `docs/model.md` section 3), but it is a general regressor: any inputs (N x Din) to any
//! outputs (N x Dout). Settings: [`Rbf`] (built by [`RbfBuilder`]); fit: [`Rbf::fit`].
//!
//! # Model
//!
//! `y(x) = sum_j w_j exp(-b |x - c_j|^2) + w_0`, where the centres `c_j` are
//! training inputs and `w_0` is an optional bias (a constant column, on by default).
//!
//! # Selection (Chen, Cowan & Grant 1991; multi-output form Chen, Grant & Cowan 1992)
//!
//! The candidate columns are `Phi[:, j] = exp(-b |x_k - x_j|^2)` for every training
//! row `j`, plus the all-ones bias column. At each step every unused candidate is
//! orthogonalised against the columns already chosen by modified Gram-Schmidt
//! *deflation*: the deflated candidate matrix is kept and updated in place with
//! the newly chosen orthogonal column, so one step costs O(N x candidates x Dout)
//! and the whole selection O(N^2 Nk Dout) (no refit from scratch). For a deflated
//! candidate `w` the error reduction ratio is
//! `err = (sum_o g_o^2) (w^T w) / tr(T^T T)`, `g_o = w^T t_o / w^T w`;
//! the largest is taken. A candidate whose deflated squared norm falls below
//! [`RbfBuilder::dependence_tol`] times its original squared norm is numerically
//! dependent on the chosen ones and is never selected.
//!
//! Selection stops as soon as the mean squared training error
//! `||T - Phi W||^2 / (N Dout)` is strictly below `epsilon`, when
//! `max_centres` RBF centres have been chosen (the bias does not count as a
//! centre), or when no independent candidate is left. The weights solve the unit
//! upper-triangular system `A W = G` of the Gram-Schmidt coefficients by
//! back-substitution.
//!
//! # Width
//!
//! [`Width::Fixed`] uses the given `b > 0`. [`Width::MedianHeuristic`] (the
//! default) uses `b = 1 / median_{i<j} |x_i - x_j|^2`, the median over all
//! pairs of distinct training rows (N (N-1) / 2 pairs; for an even count the
//! lower middle value). If that median is zero (more than half of the pairs are
//! duplicates) the mean of the non-zero pairwise squared distances is used
//! instead, and if every pair is zero (or N = 1), `b = 1`.

use ndarray::{Array1, Array2, ArrayView1, ArrayView2, Axis};

use crate::error::{check_finite, Error, Result};
use crate::numeric::{pairwise_sq_dists, sq_dist};

mod select;
use select::select;

/// How the Gaussian width `b` in `exp(-b |x - c|^2)` is chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Width {
    /// A user value, `b > 0`.
    Fixed(f64),
    /// `b = 1 / median pairwise squared distance of the training inputs`
    /// (see the module documentation for the degenerate cases).
    MedianHeuristic,
}

/// The checked settings of the orthogonal-forward-selection RBF fit. Build with
/// [`Rbf::builder`]; fit with [`Rbf::fit`].
///
/// Defaults: `epsilon = 1e-6`, [`Width::MedianHeuristic`], `max_centres = N`
/// (all training rows), bias on, `dependence_tol = 1e-10`.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Rbf {
    pub(crate) epsilon: f64,
    pub(crate) width: Width,
    pub(crate) max_centres: Option<usize>,
    pub(crate) bias: bool,
    pub(crate) dependence_tol: f64,
}

impl Default for Rbf {
    fn default() -> Self {
        Self {
            epsilon: 1e-6,
            width: Width::MedianHeuristic,
            max_centres: None,
            bias: true,
            dependence_tol: 1e-10,
        }
    }
}

/// Unchecked, consuming builder for [`Rbf`]; [`RbfBuilder::build`] checks every value.
#[derive(Debug, Clone, Default)]
pub struct RbfBuilder {
    r: Rbf,
}

impl RbfBuilder {
    /// Stop once the mean squared training error `||T - Phi W||^2 / (N Dout)` is
    /// strictly below `epsilon` (the paper's epsilon_1, eq. 12). Must be `>= 0`;
    /// `0` selects up to the cap.
    pub fn epsilon(mut self, epsilon: f64) -> Self {
        self.r.epsilon = epsilon;
        self
    }

    /// The Gaussian width rule.
    pub fn width(mut self, width: Width) -> Self {
        self.r.width = width;
        self
    }

    /// At most this many RBF centres (the bias is not counted). Must be `>= 1`;
    /// values above N are clamped to N.
    pub fn max_centres(mut self, max_centres: usize) -> Self {
        self.r.max_centres = Some(max_centres);
        self
    }

    /// Whether a constant (bias) column is a candidate too (default `true`).
    pub fn bias(mut self, bias: bool) -> Self {
        self.r.bias = bias;
        self
    }

    /// A deflated candidate with `w^T w < tol * p^T p` (p = its original column)
    /// is treated as linearly dependent on the chosen columns and skipped.
    /// Must be in `[0, 1)`; default `1e-10`.
    pub fn dependence_tol(mut self, tol: f64) -> Self {
        self.r.dependence_tol = tol;
        self
    }

    /// Check the settings. Errors: [`Error::InvalidParameter`] naming the bad value.
    pub fn build(self) -> Result<Rbf> {
        let r = self.r;
        if !(r.epsilon.is_finite() && r.epsilon >= 0.0) {
            return Err(Error::InvalidParameter {
                name: "epsilon",
                value: format!("{}", r.epsilon),
                reason: "must be finite and >= 0",
            });
        }
        if let Width::Fixed(b) = r.width {
            if !(b.is_finite() && b > 0.0) {
                return Err(Error::InvalidParameter {
                    name: "width",
                    value: format!("{b}"),
                    reason: "must be finite and > 0",
                });
            }
        }
        if r.max_centres == Some(0) {
            return Err(Error::InvalidParameter {
                name: "max_centres",
                value: "0".into(),
                reason: "must be at least 1",
            });
        }
        if !(r.dependence_tol.is_finite() && r.dependence_tol >= 0.0 && r.dependence_tol < 1.0) {
            return Err(Error::InvalidParameter {
                name: "dependence_tol",
                value: format!("{}", r.dependence_tol),
                reason: "must be in [0, 1)",
            });
        }
        Ok(r)
    }
}

impl Rbf {
    /// A builder with the defaults (see the type documentation).
    pub fn builder() -> RbfBuilder {
        RbfBuilder::default()
    }

    /// The configured `epsilon`.
    pub fn epsilon(&self) -> f64 {
        self.epsilon
    }

    /// The configured width rule.
    pub fn width(&self) -> Width {
        self.width
    }

    /// The configured cap on the number of centres (`None` = N).
    pub fn max_centres(&self) -> Option<usize> {
        self.max_centres
    }

    /// Whether the bias column is a candidate.
    pub fn bias(&self) -> bool {
        self.bias
    }

    /// The numerical-dependence tolerance.
    pub fn dependence_tol(&self) -> f64 {
        self.dependence_tol
    }

    /// Fit an RBF network mapping `inputs` (N x Din) to `targets` (N x Dout).
    ///
    /// Errors: [`Error::TooFewFrames`] if N = 0, [`Error::Shape`] if the row
    /// counts differ or a dimension is zero, [`Error::NonFinite`] for NaN or
    /// infinite values, [`Error::InvalidParameter`] for invalid settings.
    pub fn fit(
        &self,
        inputs: ArrayView2<'_, f64>,
        targets: ArrayView2<'_, f64>,
    ) -> Result<RbfNetwork> {
        let (n, din) = inputs.dim();
        let dout = targets.ncols();
        if n == 0 {
            return Err(Error::TooFewFrames { what: "RBF fit", needed: 1, got: 0 });
        }
        if targets.nrows() != n {
            return Err(Error::Shape {
                what: "RBF targets",
                expected: format!("{n} rows (one per input row)"),
                got: format!("{}x{}", targets.nrows(), dout),
            });
        }
        if din == 0 {
            return Err(Error::Shape {
                what: "RBF inputs",
                expected: "at least one column".into(),
                got: format!("{n}x0"),
            });
        }
        if dout == 0 {
            return Err(Error::Shape {
                what: "RBF targets",
                expected: "at least one column".into(),
                got: format!("{n}x0"),
            });
        }
        check_finite("RBF inputs", inputs)?;
        check_finite("RBF targets", targets)?;

        let x = inputs.as_standard_layout().into_owned();
        let dist = pairwise_sq_dists(x.view());
        let b = match self.width {
            Width::Fixed(b) => b,
            Width::MedianHeuristic => median_heuristic(dist.view()),
        };
        let cap = self.max_centres.unwrap_or(n).min(n);
        let sel =
            select(dist.view(), targets, b, cap, self.bias, self.epsilon, self.dependence_tol);

        // Split the solved weights into centre weights and bias.
        let mut centre_rows = Vec::new();
        let mut centre_w = Vec::new();
        let mut bias = None;
        for (k, &col) in sel.columns.iter().enumerate() {
            if col == n {
                bias = Some(sel.weights.row(k).to_owned());
            } else {
                centre_rows.push(col);
                centre_w.push(k);
            }
        }
        let centres = x.select(Axis(0), &centre_rows);
        let weights = sel.weights.select(Axis(0), &centre_w);
        let training_mse = sel.history.last().copied().unwrap_or(sel.initial_mse);
        Ok(RbfNetwork {
            centres,
            weights,
            bias,
            width: b,
            selection: Some(SelectionRecord {
                selected: centre_rows,
                selection_order: sel
                    .columns
                    .iter()
                    .map(|&c| if c == n { None } else { Some(c) })
                    .collect(),
                error_history: sel.history,
                initial_mse: sel.initial_mse,
                training_mse,
                stop_reason: sel.stop_reason,
            }),
        })
    }
}

/// Why the forward selection stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum StopReason {
    /// The mean squared training error fell below `epsilon`.
    Epsilon,
    /// `max_centres` centres were chosen (and the bias, if enabled, was chosen or
    /// was numerically dependent).
    MaxCentres,
    /// Every remaining candidate was numerically dependent on the chosen columns.
    NoCandidates,
}

/// What the forward selection did (kept by a fitted network, not by one rebuilt from
/// its parts).
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct SelectionRecord {
    /// Training-row indices of the centres, in selection order.
    pub selected: Vec<usize>,
    /// Every selected column in order: `Some(row)` for a centre, `None` for the bias.
    pub selection_order: Vec<Option<usize>>,
    /// The mean squared training error `||T - Phi W||^2 / (N Dout)` after each
    /// selection step (one entry per selected column, the bias included).
    pub error_history: Vec<f64>,
    /// The mean squared training error before any column was selected, `||T||^2 / (N Dout)`.
    pub initial_mse: f64,
    /// The final mean squared training error.
    pub training_mse: f64,
    /// Why the selection stopped.
    pub stop_reason: StopReason,
}

/// A fitted Gaussian RBF network.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct RbfNetwork {
    centres: Array2<f64>,
    weights: Array2<f64>,
    bias: Option<Array1<f64>>,
    width: f64,
    selection: Option<SelectionRecord>,
}

impl RbfNetwork {
    /// Predict the outputs (M x Dout) for new inputs (M x Din).
    ///
    /// Errors: [`Error::Shape`] if the column count is not Din,
    /// [`Error::NonFinite`] for NaN or infinite inputs.
    pub fn predict(&self, inputs: ArrayView2<'_, f64>) -> Result<Array2<f64>> {
        if inputs.ncols() != self.input_dim() {
            return Err(Error::Shape {
                what: "RBF prediction inputs",
                expected: format!("{} columns", self.input_dim()),
                got: format!("{}x{}", inputs.nrows(), inputs.ncols()),
            });
        }
        check_finite("RBF prediction inputs", inputs)?;
        let m = inputs.nrows();
        let nc = self.n_centres();
        let mut phi = Array2::<f64>::zeros((m, nc));
        for (i, xi) in inputs.outer_iter().enumerate() {
            for (j, cj) in self.centres.outer_iter().enumerate() {
                phi[[i, j]] = (-self.width * sq_dist(xi, cj)).exp();
            }
        }
        let mut out = phi.dot(&self.weights);
        if let Some(b) = &self.bias {
            out += b;
        }
        Ok(out)
    }

    /// Predict the output (Dout) for one input (Din).
    pub fn predict_one(&self, input: ArrayView1<'_, f64>) -> Result<Array1<f64>> {
        let x = input.insert_axis(Axis(0));
        Ok(self.predict(x)?.row(0).to_owned())
    }

    /// The chosen centres (Nk x Din), in selection order.
    pub fn centres(&self) -> &Array2<f64> {
        &self.centres
    }

    /// The centre weights (Nk x Dout), row j for centre j.
    pub fn weights(&self) -> &Array2<f64> {
        &self.weights
    }

    /// The bias (Dout), if the bias column was selected.
    pub fn bias(&self) -> Option<&Array1<f64>> {
        self.bias.as_ref()
    }

    /// The Gaussian width `b` in `exp(-b |x - c|^2)`.
    pub fn width(&self) -> f64 {
        self.width
    }

    /// The number of RBF centres Nk (the bias not counted).
    pub fn n_centres(&self) -> usize {
        self.centres.nrows()
    }

    /// Input dimension Din.
    pub fn input_dim(&self) -> usize {
        self.centres.ncols()
    }

    /// Output dimension Dout.
    pub fn output_dim(&self) -> usize {
        self.weights.ncols()
    }

    /// What the forward selection did; `None` for a network rebuilt from its parts.
    pub fn selection(&self) -> Option<&SelectionRecord> {
        self.selection.as_ref()
    }

    /// A network from its defining parts: centres (Nk x Din), weights (Nk x Dout), an
    /// optional bias (Dout) and the width b, all checked: sizes against each other,
    /// every value finite, `b > 0`, Din and Dout at least 1. Errors:
    /// [`Error::InvalidModel`] naming the part.
    pub fn from_parts(
        centres: Array2<f64>,
        weights: Array2<f64>,
        bias: Option<Array1<f64>>,
        width: f64,
    ) -> Result<Self> {
        let bad = |what: &str, reason: String| Error::InvalidModel {
            what: format!("RBF network {what}"),
            reason,
        };
        let (nk, din) = centres.dim();
        let dout = weights.ncols();
        if weights.nrows() != nk {
            return Err(bad("weights", format!("{} rows for {nk} centres", weights.nrows())));
        }
        if din == 0 || dout == 0 {
            return Err(bad("centres", format!("input dimension {din}, output dimension {dout}")));
        }
        if let Some(b) = &bias {
            if b.len() != dout {
                return Err(bad("bias", format!("{} entries for {dout} outputs", b.len())));
            }
        }
        if !(width.is_finite() && width > 0.0) {
            return Err(bad("width", format!("{width} must be finite and positive")));
        }
        let values = centres.iter().chain(weights.iter()).chain(bias.iter().flatten());
        if values.clone().any(|v| !v.is_finite() || v.abs() > crate::error::MAX_INPUT_MAGNITUDE) {
            return Err(bad(
                "values",
                "a centre, weight or bias is not finite or overflows".into(),
            ));
        }
        Ok(Self { centres, weights, bias, width, selection: None })
    }
}

/// `b = 1 / median pairwise squared distance` (see the module documentation), from the
/// one median-distance rule of [`crate::numeric::median_pairwise_sq_dist`].
fn median_heuristic(dist: ArrayView2<'_, f64>) -> f64 {
    match crate::numeric::median_pairwise_sq_dist(dist) {
        Some(m) => 1.0 / m,
        None => 1.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::array;

    #[test]
    fn bias_only_fits_constant() {
        let x = array![[0.0], [1.0], [2.0], [3.0]];
        let t = array![[5.0], [5.0], [5.0], [5.0]];
        let net = Rbf::builder().epsilon(1e-12).build().unwrap().fit(x.view(), t.view()).unwrap();
        let record = net.selection().unwrap();
        assert_eq!(record.selection_order[0], None);
        assert_eq!(net.n_centres(), 0);
        assert!(record.training_mse < 1e-20);
    }
}
