//! Evaluation building blocks: error metrics, plausibility measures and baselines.
//!
//! - [`metrics`]: joint-position errors (absolute and root-relative, HumanEva /
//!   MPJPE protocol 1), channel RMS error, duplicate-frame rate, jerk, bone-length
//!   drift, foot skating, flight share and cadence.
//! - [`baselines`]: gap-filling baselines behind the [`GapFiller`] trait (zero
//!   velocity, mean pose, linear interpolation, natural cubic spline, Catmull-Rom)
//!   and pose-transfer baselines behind the [`PoseMap`] trait (nearest frame,
//!   PCA ridge, kernel ridge).
//!
//! - [`pca_intercorrelation`]: the PCA intercorrelation reconstruction of missing
//!   channels (Gløersen & Federolf 2016), the baseline of channel gaps.
//! - [`protocol`]: the gap-filling and transfer protocols (seeded gaps, scoring,
//!   cross-validation) and the CMU subjects; [`table`]: markdown tables.
//!
//! Joint positions are `frames x joints x 3` arrays in millimetres; channel
//! matrices are `frames x channels` (angles in degrees, already unwrapped).

pub mod baselines;
pub mod metrics;
pub mod pca_intercorrelation;
pub mod protocol;
pub mod table;

pub use baselines::{
    CatmullRom, GapFiller, KernelRidge, LinearInterpolation, MeanPose, NaturalCubicSpline,
    NearestFrame, PcaRidge, PoseMap, ZeroVelocity,
};
pub use metrics::*;
