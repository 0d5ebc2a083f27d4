//! The IDRPPO procedure (paper section 2.3, `docs/model.md` section 5): fill the gaps of
//! a type I motion and map new type I poses to type II poses, `y_II = f_2(g(y_I))`.
//!
//! - [`params`]: [`Idrppo`] and [`IdrppoBuilder`], composed of the GIDRM parameters,
//!   the steps' [`crate::Iterations`], the back-mapping's [`crate::rbf::Rbf`] and a
//!   [`GapPlacement`].
//! - [`steps`]: [`Idrppo::fit`], one function per step:
//!   1. the GIDRM on Y_I, missing frames included as free latent points (S11 x S12);
//!   2. the gap points' placement: projection position optimisation (S21), none (the
//!      paper's IDRNPPO ablation) or, beyond the paper, the observed bridge;
//!   3. the refit f_1 (S31 x S32); missing frames are `f_1(X_1[missing])`; the
//!      back-mapping g: Y_I -> X_1 by orthogonal forward selection;
//!   4. with a paired type II motion, f_2: X_1 -> Y_II with X_1 fixed (S41 x S42).
//! - [`bridge`]: the dynamics bridges of [`GapPlacement::ObservedBridge`].
//! - [`model`]: [`Model`] with [`Model::predict`], [`Model::transfer`] and
//!   [`Model::from_gidrm`]; beyond the paper [`Model::transfer_aligned`], the input's
//!   phase read by a monotone alignment of g(y) to the training latent path (`align`).
//! - `saved` (feature `serde`): the JSON format, validated on load.

pub(crate) mod align;
pub mod bridge;
pub mod model;
pub mod params;
#[cfg(feature = "serde")]
pub mod saved;
pub mod steps;

pub use bridge::{dynamics_bridge, optimise_bridge};
pub use model::{Model, SearchStart};
pub use params::{GapPlacement, Idrppo, IdrppoBuilder};
#[cfg(feature = "serde")]
pub use saved::FORMAT_VERSION;
pub use steps::{BackMappingReport, PipelineReport, PlacementReport, StepReport};
