//! # idrppo
//!
//! Learn human motion from a few motion-capture samples, fill missing frames of an
//! incomplete motion, and turn one kind of motion into another (walking into running).
//! This crate implements the IDRPPO method (incremental dimension reduction and
//! projection position optimisation; Li, Zeng, Zhang, Wu & Chen, 2021) and goes beyond it.
//!
//! The pieces, one module each:
//! - [`kernel`]: the observation RBF + noise and the dynamics RBF + linear + noise kernels.
//! - [`likelihood`]: the GIDRM negative log posterior (a GPDM with per-channel scales W)
//!   and its analytic gradient, reproducing the original GPDM code's values.
//! - [`gidrm`]: the model: [`Gidrm`] (the checked parameters), [`Gidrm::fit`],
//!   [`GidrmModel`] with the mapping f (mean and variance), the latent dynamics, rollouts,
//!   and the pose -> latent search.
//! - [`rbf`]: the back-mapping g ([`rbf::Rbf`] -> [`rbf::RbfNetwork`]), an RBF network
//!   whose centres are chosen by orthogonal forward selection.
//! - [`projection`]: projection position optimisation of missing frames' latent points
//!   (eqs. 13-16).
//! - [`idrppo`]: the whole procedure: [`Idrppo`] (builder with every knob), [`Model`]
//!   with [`Model::predict`] (the completed motion), [`Model::transfer`] and
//!   [`Model::from_gidrm`] (a model from a GIDRM fitted on its own).
//! - [`observer`]: the progress of every fit ([`observer::Observer`], [`observer::Stage`]).
//! - [`motion`]: ASF/AMC and BVH readers and writers, forward kinematics in mm, data
//!   preparation, gait-cycle cutting, generated walking and running.
//! - [`eval`]: metrics (HumanEva-style joint errors, duplicate frames, jerk, foot skating,
//!   flight), gap-filling and transfer baselines; `plot` (feature `plot`): SVG figures.
//! - [`linalg`]: the one linear-algebra seam (faer by default, LAPACK as a feature);
//!   [`optim`]: the L-BFGS used by the fits and the adapter to argmin's;
//!   [`numeric`]: squared distances, the median-distance rule, the vectorised `exp`,
//!   the natural cubic spline.
//!
//! ## Quick start
//!
//! Fill a gap in a generated walk with [`fill::Filler`] (every channel filled from the
//! observed frames only, the root's path included), then learn walking -> running from
//! unpaired clips with [`transfer::Transfer`] and apply it to the walk:
//!
//! ```
//! use idrppo::fill::{FillMethod, Filler, Gaps};
//! use idrppo::motion::generate::{run, walk, GaitParams};
//! use idrppo::transfer::{Pairing, Transfer};
//! use idrppo::{Idrppo, Iterations};
//!
//! # fn main() -> idrppo::Result<()> {
//! let walking = walk(&GaitParams::walk())?;
//! // Frames 40..60 are missing.
//! let gaps = Gaps::single(walking.n_frames(), 40..60)?;
//! let quick = Idrppo::improved()
//!     .latent_learning(Iterations::new(10, 10))
//!     .refit(Iterations::new(5, 10))
//!     .build()?;
//! let filler = Filler::builder().method(FillMethod::Model(quick)).build()?;
//! let filled = filler.fill(&walking, &gaps)?;
//! assert_eq!(filled.motion.n_frames(), walking.n_frames());
//! assert_eq!(filled.motion.data().row(39), walking.data().row(39)); // observed: unchanged
//!
//! // Walking -> running.
//! let jog = run(&GaitParams::run())?;
//! let config = Idrppo::builder()
//!     .latent_learning(Iterations::new(5, 10))
//!     .refit(Iterations::new(2, 10))
//!     .type2_mapping(Iterations::new(5, 10))
//!     .build()?;
//! let transfer =
//!     Transfer::builder().config(config).frames_per_cycle(32).pairing(Pairing::Count(2)).build()?;
//! let running = transfer.learn(&[walking.clone()], &[jog])?.apply(&walking)?;
//! assert!(running.n_frames() < walking.n_frames()); // a run's cycles are shorter
//! # Ok(())
//! # }
//! ```
//!
//! ## Features
//! - `serde` (default): save and load fitted models as JSON ([`Model::save_json`]); a
//!   saved model holds only what defines it, is versioned and is checked completely on load.
//! - `plot` (default): SVG figures through plotters (pure Rust).
//! - `openblas-system` / `netlib-system`: use LAPACK through `ndarray-linalg` instead of
//!   faer (needs `libopenblas-dev` or `liblapack-dev` installed). The default build is
//!   pure Rust.
//!
//! The library prints nothing; fits report progress through an observer
//! ([`Gidrm::fit_with`], [`Idrppo::fit_with`]). Bad input returns an [`Error`], never a panic.
#![warn(missing_docs)]

pub mod error;
pub use error::{Error, Result};
pub mod eval;
pub mod fill;
pub mod gidrm;
pub mod idrppo;
pub mod kernel;
pub mod likelihood;
pub mod linalg;
pub mod motion;
pub mod numeric;
pub mod observer;
pub mod optim;
#[cfg(feature = "plot")]
pub mod plot;
pub mod projection;
pub mod rbf;
pub mod shared;
pub mod transfer;

pub use gidrm::{Gidrm, GidrmModel, Iterations, TrainingSet};
pub use idrppo::{Idrppo, Model};

/// The README's usage snippet, compiled and run as a doc test.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;
