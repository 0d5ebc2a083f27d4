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
//! - [`gidrm`]: the model: [`Gidrm`] (a validated configuration), [`Gidrm::fit`],
//!   [`GidrmModel`] with the mapping f (mean and variance), the latent dynamics, rollouts.
//! - [`rbf`]: the back-mapping g, an RBF network whose centres are chosen by orthogonal
//!   forward selection.
//! - [`projection`]: projection position optimisation of missing frames' latent points.
//! - [`idrppo`]: the whole procedure: [`Idrppo`] (builder with every knob), [`Model`]
//!   with [`Model::predict`] (the completed motion) and [`Model::transfer`].
//! - [`motion`]: ASF/AMC and BVH readers and writers, forward kinematics in mm, data
//!   preparation, gait-cycle cutting, generated walking and running.
//! - [`eval`]: metrics (HumanEva-style joint errors, duplicate frames, jerk, foot skating,
//!   flight), gap-filling and transfer baselines; `plot` (feature `plot`): SVG figures.
//! - [`linalg`]: the one linear-algebra seam (faer by default, LAPACK as a feature);
//!   [`optim`]: the L-BFGS used by the fits.
//!
//! ## Quick start
//!
//! Fill a gap in a generated walk and map walking poses to running poses:
//!
//! ```
//! use idrppo::eval::ModelChannels;
//! use idrppo::motion::generate::{walk_run_pair, GaitParams};
//! use idrppo::{Idrppo, TrainingSet};
//!
//! # fn main() -> idrppo::Result<()> {
//! let mut walk_params = GaitParams::walk();
//! walk_params.n_cycles = 2;
//! let (walk, run) = walk_run_pair(&walk_params, &GaitParams::run())?;
//! // The moving channels, without the root's drifting horizontal translation.
//! let y_walk = ModelChannels::of(&walk, None, 1e-9, true).select(&walk);
//! let y_run = ModelChannels::of(&run, None, 1e-9, true).select(&run);
//!
//! // Frames 20..30 are missing.
//! let missing: Vec<bool> = (0..walk.n_frames()).map(|t| (20..30).contains(&t)).collect();
//! let data = TrainingSet::new(y_walk.clone()).with_missing(missing);
//!
//! let model = Idrppo::builder()
//!     .step1_iterations(10, 10)
//!     .step3_iterations(5, 10)
//!     .step4_iterations(5, 10)
//!     .build()?
//!     .fit(&data, Some(y_run.view()))?;
//! let completed = model.predict();           // observed frames unchanged, gap filled
//! let running = model.transfer(y_walk.view())?; // y_II = f_2(g(y_I))
//! assert_eq!(completed.dim(), y_walk.dim());
//! assert_eq!(running.dim(), y_run.dim());
//! # Ok(())
//! # }
//! ```
//!
//! ## Features
//! - `serde` (default): save and load fitted models as JSON ([`Model::save_json`]).
//! - `plot` (default): SVG figures through plotters (pure Rust).
//! - `openblas-system` / `netlib-system`: use LAPACK through `ndarray-linalg` instead of
//!   faer (needs `libopenblas-dev` or `liblapack-dev` installed). The default build is
//!   pure Rust.
//!
//! The library prints nothing; fits report progress through an observer callback
//! ([`Gidrm::fit_with`]). Bad input returns an [`Error`], never a panic.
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
pub mod optim;
#[cfg(feature = "plot")]
pub mod plot;
pub mod projection;
pub mod rbf;
pub mod shared;
pub mod transfer;

pub use gidrm::{Gidrm, GidrmModel, TrainingSet};
pub use idrppo::{Idrppo, Model};

/// The README's usage snippet, compiled and run as a doc test.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;
