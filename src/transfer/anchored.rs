//! The anchored (difference) transfer: the type II training cycle at the input's phase
//! plus the model's *difference* between the input and the training type I cycles
//! there,
//!
//! jog_hat(t) = J(phi_t) + s [ f_2(g(y_t)) - W_f(phi_t) ],
//!
//! with J the (mean) type II training cycle, W_f the mean of f_2(g(.)) over the type I
//! training cycles frame by frame at the same phase, and s the residual scale (1 the
//! method). The idea: the mapping's bias, which depends mostly on the phase, is nearly
//! the same for two type I frames at one phase, so it cancels in the difference; the
//! input's pose still moves the output. The training type I cycles return J on average
//! (exactly only when there is one). Measured, it does not beat the mean cycle alone
//! (`docs/results.md` 2.2).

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

#[cfg(test)]
mod tests {
    use super::super::phase::sample_periodic;
    use super::super::{max_abs, pairing, Pairing, Poses, Transfer};
    use super::*;
    use crate::motion::cycles::{ContactParams, Side};
    use crate::motion::generate::{run, walk, GaitParams};

    /// A cycle whose mapping is W_f, at its own phases, returns the type II cycle
    /// exactly, for any residual scale; another mapping moves the output by s times its
    /// difference; shapes that disagree are refused by name.
    #[test]
    fn a_cycle_mapped_to_w_f_returns_the_type2_cycle() {
        let n = 16;
        let j = Array2::from_shape_fn((n, 3), |(t, c)| (t as f64 * 0.7 + c as f64).sin() * 40.0);
        let w = Array2::from_shape_fn((n, 3), |(t, c)| (t as f64 * 0.3 - c as f64).cos() * 25.0);
        let phases: Vec<f64> = (0..n).map(|t| t as f64 / n as f64).collect();
        for s in [1.0, 0.5, 0.0] {
            let at = sample_periodic(&anchor(&j, &w, s).unwrap(), &phases);
            let out = anchored(at.clone(), w.view(), s).unwrap();
            let worst = max_abs(&(&out - &j));
            assert!(worst < 1e-9, "residual {s}: {worst}");
            let moved = anchored(at, (&w + 2.0).view(), s).unwrap();
            assert!((&moved - &j).iter().all(|v| (v - 2.0 * s).abs() < 1e-9), "residual {s}");
        }
        assert!(matches!(
            anchor(&j, &w.slice(ndarray::s![..4, ..]).to_owned(), 1.0),
            Err(Error::Shape { .. })
        ));
        assert!(matches!(
            anchored(j.clone(), w.slice(ndarray::s![..4, ..]), 1.0),
            Err(Error::Shape { .. })
        ));
        for bad in [-0.1, 1.5, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                anchor(&j, &w, bad),
                Err(Error::InvalidParameter { name: "residual", .. })
            ));
        }
    }

    /// On a learned transfer, W_f is the mean mapping of every type I training cycle:
    /// the residual f_2(g(y)) - W_f is zero-mean at each phase over them, so the
    /// anchored poses of the training cycles at their own phases average to the mean
    /// type II cycle J; and W_f is not J itself (the mapping has a bias to cancel).
    #[test]
    fn the_residual_is_zero_mean_over_the_training_cycles() {
        let config = super::super::quick_config();
        let frames = 32;
        let transfer = Transfer::builder()
            .config(config)
            .frames_per_cycle(frames)
            .pairing(Pairing::Count(2))
            .build()
            .unwrap();
        let walks = [
            walk(&GaitParams { noise_deg: 0.5, ..GaitParams::walk() }).unwrap(),
            walk(&GaitParams { noise_deg: 0.5, seed: 9, n_cycles: 3, ..GaitParams::walk() })
                .unwrap(),
        ];
        let jogs = [run(&GaitParams { noise_deg: 0.5, ..GaitParams::run() }).unwrap()];
        let model = transfer.learn(&walks, &jogs).unwrap();
        let c1 =
            pairing::cycles_of(&walks, "type I", frames, Side::Left, &ContactParams::default())
                .unwrap();
        assert!(c1.data.len() > model.report.pairs.len(), "every cycle, not only the fitted ones");
        let (j, w_f) =
            (model.type2_mean.clone().unwrap(), model.type1_mapped_mean.clone().unwrap());
        let phases: Vec<f64> = (0..frames).map(|t| t as f64 / frames as f64).collect();
        let at = sample_periodic(&anchor(&j, &w_f, 1.0).unwrap(), &phases);
        let mut residual = Array2::<f64>::zeros(j.raw_dim());
        let mut mean_out = Array2::<f64>::zeros(j.raw_dim());
        for c in &c1.data {
            let mapped = super::super::map_poses(
                &model.model,
                c.select(ndarray::Axis(1), model.type1_channels.kept()).view(),
            )
            .unwrap();
            residual += &(&mapped - &w_f);
            mean_out += &anchored(at.clone(), mapped.view(), 1.0).unwrap();
        }
        let k = c1.data.len() as f64;
        assert!(max_abs(&(residual / k)) < 1e-9);
        assert!(max_abs(&(mean_out / k - &j)) < 1e-9);
        assert!(max_abs(&(&w_f - &j)) > 1e-3, "W_f equals J: nothing to cancel");
        // What a load checks: a W_f with a NaN, or anchored poses without W_f, refused.
        let mut bad = model.clone().with_poses(Poses::ANCHORED);
        assert!(bad.check().is_ok());
        bad.type1_mapped_mean.as_mut().unwrap()[[1, 1]] = f64::NAN;
        assert!(matches!(bad.check(), Err(Error::InvalidModel { .. })));
        bad.type1_mapped_mean = None;
        assert!(
            matches!(bad.check(), Err(Error::InvalidModel { ref reason, .. }) if reason.contains("mapped type I"))
        );
        assert!(bad.with_poses(Poses::Mapped).check().is_ok());
    }
}
