//! idrppo (crate docs are written at the end)
#![warn(missing_docs)]

pub mod error;
pub use error::{Error, Result};
pub mod shared;
pub mod kernel;
pub mod likelihood;
pub mod linalg;
pub mod optim;
pub mod gidrm;
pub use gidrm::{Gidrm, GidrmModel, TrainingSet};
pub mod rbf;
pub mod idrppo;
pub use idrppo::{Idrppo, Model};
pub mod projection;
pub mod eval;
pub mod motion;
#[cfg(feature = "plot")]
pub mod plot;
