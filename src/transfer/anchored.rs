//! The anchored (difference) transfer: the type II training cycle at the input's phase
//! plus the model's *difference* between the input and the training type I cycles
//! there,
//!
//! jog_hat(t) = J(phi_t) + s [ f_2(g(y_t)) - W_f(phi_t) ],
//!
//! with J the (mean) type II training cycle, W_f the mean of f_2(g(.)) over the type I
//! training cycles frame by frame at the same phase, and s the residual scale (1 the
//! method). The mapping's bias, which depends mostly on the phase, is nearly the same
//! for two type I frames at one phase, so it cancels in the difference; the input's
//! pose still moves the output, and a training type I cycle returns J exactly.

use ndarray::{Array2, ArrayView2};

use super::pairing::{mean_cycle, Cycles};
use crate::fill::ChannelSelection;
use crate::{Error, Model, Result};

/// W_f: the mean over the type I training cycles of the model's mapping of each cycle,
/// frame by frame (every cycle found in the type I clips, fitted on or not).
///
/// # Errors
/// [`Error::TooFewFrames`] without a cycle, and the errors of the mapping.
pub(crate) fn mapped_mean(
    model: &Model,
    c1: &Cycles,
    ch1: &ChannelSelection,
) -> Result<Array2<f64>> {
    let mapped = c1
        .data
        .iter()
        .map(|c| super::map_poses(model, c.select(ndarray::Axis(1), ch1.kept()).view()))
        .collect::<Result<Vec<_>>>()?;
    let refs: Vec<&Array2<f64>> = mapped.iter().collect();
    mean_cycle(&refs, &[]).ok_or(Error::TooFewFrames { what: "type I cycles", needed: 1, got: 0 })
}

/// The residual scale is finite and within [0, 1] (0: the type II cycle alone, as
/// [`Poses::PhaseMean`](super::Poses::PhaseMean); 1: the full difference).
///
/// # Errors
/// [`Error::InvalidParameter`] naming `residual` otherwise.
pub(crate) fn check_residual(residual: f64) -> Result<()> {
    if (0.0..=1.0).contains(&residual) {
        return Ok(());
    }
    Err(Error::InvalidParameter {
        name: "residual",
        value: residual.to_string(),
        reason: "the anchored transfer's residual scale must be within [0, 1] (1: the method)",
    })
}

/// The anchor cycle J - s W_f (frames x channels, frame j of both at the same phase):
/// what is added to s times the input's mapping.
///
/// # Errors
/// [`Error::Shape`] when the two cycles differ in shape; as [`check_residual`].
pub(crate) fn anchor(
    type2: &Array2<f64>,
    mapped: &Array2<f64>,
    residual: f64,
) -> Result<Array2<f64>> {
    check_residual(residual)?;
    if type2.dim() != mapped.dim() {
        return Err(Error::Shape {
            what: "mapped type I training cycle",
            expected: format!("{:?} (the type II cycle's)", type2.dim()),
            got: format!("{:?}", mapped.dim()),
        });
    }
    Ok(type2 - &(mapped * residual))
}

/// The anchored poses: the anchor at each input frame's phase (`anchor_at`, one row per
/// input frame) plus s times the input's mapping.
///
/// # Errors
/// [`Error::Shape`] when the two differ in shape.
pub(crate) fn anchored(
    mut anchor_at: Array2<f64>,
    mapped: ArrayView2<'_, f64>,
    residual: f64,
) -> Result<Array2<f64>> {
    if anchor_at.dim() != mapped.dim() {
        return Err(Error::Shape {
            what: "mapped input poses",
            expected: format!("{:?} (the anchor at the input's phases)", anchor_at.dim()),
            got: format!("{:?}", mapped.dim()),
        });
    }
    anchor_at.scaled_add(residual, &mapped);
    Ok(anchor_at)
}
