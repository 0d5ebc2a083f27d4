//! The evaluation protocols of `docs/results.md` as library code.
//!
//! - [`gaps`]: seeded whole-frame gaps per length; a gap that does not fit its take
//!   is skipped and reported.
//! - [`fillers`]: the methods compared ([`GapMethod`]) as Motion-level fillers
//!   ([`MotionFiller`]): every channel, the root's horizontal path included, filled
//!   from the observed frames; [`hide_gaps`] keeps the truth away from them.
//! - [`gapfill`]: the gap-filling protocol and its report (absolute error with each
//!   method's own root path beside the root-relative error; mean, median, max, time).
//! - [`transfer`]: walk -> run cross-validation over folds; a fold that cannot be
//!   scored is reported and left out.
//! - [`limbs`]: the limb-occlusion protocol (channel gaps): the model (from the take
//!   alone, and with the subject's other takes as extra training segments) against PCA
//!   intercorrelation, spline and linear, with the calibration of the model's sd.
//! - [`parallel`]: the gap-filling protocol with its gaps on several threads.
//! - [`subjects`]: the CMU subjects of the shared data (35, 07, 16) at 30 fps.

pub mod experiment;
pub mod fillers;
pub mod gapfill;
pub mod gaps;
pub mod limbs;
pub mod parallel;
pub mod subjects;
pub mod transfer;

pub use experiment::{gapfill_experiment, transfer_experiment, GapfillExperiment};
pub use fillers::{
    gap_mask, hide_gaps, session_takes, GapMethod, MotionFiller, ProtocolFiller, PROTOCOL_RESTARTS,
};
pub use gapfill::{
    plan_for, protocol_fillers, run_gapfill, run_gapfill_with, score_gap, GapFailure, GapScore,
    GapfillOptions, GapfillReport, LengthSummary, Series, Take,
};
pub use gaps::{place_gaps, GapPlan, PlacedGap, SkippedGap, LONG_TAKE_MARGIN};
#[cfg(feature = "plot")]
pub use limbs::limb_band_figure;
pub use limbs::{
    run_limb_occlusion, run_limb_occlusion_with_long_takes, Limb, LimbBand, LimbOptions,
    LimbReport, LimbScore, LIMB_METHODS,
};
pub use parallel::run_gapfill_threads;
pub use subjects::Subject;
pub use transfer::{
    cross_validate, cut_take, CycleTake, PairScore, SkippedFold, TransferFold, TransferMethod,
    TransferOptions, TransferReport,
};
