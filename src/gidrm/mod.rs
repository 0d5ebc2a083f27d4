//! The GIDRM: a Gaussian-process dynamical model with per-channel scales W
//! (paper eqs. 1-4, `docs/model.md` sections 1-2), MAP-fitted with analytic gradients.
//!
//! - [`params`]: [`Gidrm`], the checked parameters, built by [`GidrmBuilder`].
//! - [`training`]: [`TrainingSet`], frames x channels with a missing-frame mask and
//!   segment starts.
//! - [`init`]: the start, whitened PCA with missing frames interpolated.
//! - [`inducing`]: the inducing points' start for a sparse fit (k-means).
//! - [`fit`]: [`Gidrm::fit`], the original code's schedule: `outer` times { W in closed
//!   form; `inner` L-BFGS steps on `[X, ln beta, ln alpha]` }.
//! - [`model`]: [`GidrmModel`], the mapping f (mean and variance), the dynamics, rollouts,
//!   dense or sparse.
//! - `predictor` (private): the model's predictive state, dense (exact conditionals) or
//!   sparse (on the inducing points).
//! - [`sparse`]: the sparse fit behind [`Approximation::Sparse`].
//! - [`search`]: the pose -> latent search ([`GidrmModel::latent_search`]).
//!
//! Missing frames: the observation term uses only the observed rows (the exact marginal
//! over the missing ones), the dynamics term covers every frame, so missing frames'
//! latent points are free and held by the dynamics alone.

pub mod fit;
pub mod inducing;
pub mod init;
pub mod model;
pub mod params;
mod predictor;
pub mod search;
pub mod sparse;
pub mod training;

pub use fit::{FitReport, Start};
pub use inducing::kmeans_inducing;
pub use init::{interpolate_missing_latent, start_with_entry_mask, whitened_pca};
pub use model::{GidrmModel, Prediction, MAX_ROLLOUT_ENTRIES};
pub use params::{
    Approximation, DynamicsWeight, Gidrm, GidrmBuilder, Iterations, LatentFreedom, Optimizer,
};
pub use search::{LatentSearchCost, LATENT_SEARCH_PRIOR};
pub use training::TrainingSet;
