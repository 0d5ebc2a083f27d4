//! The methods of the transfer protocol: their keys and labels, and the per-pair fits
//! (each returns the map from walk poses to jog poses).

use std::time::Instant;

use ndarray::{Array2, ArrayView2};

use crate::error::{Error, Result};
use crate::eval::baselines::{KernelRidge, NearestFrame, PcaRidge, PoseMap};
use crate::gidrm::{LatentSearchCost, TrainingSet};
use crate::idrppo::{Idrppo, Model, SearchStart};
use crate::transfer::{anchor, anchored};

/// A transfer method of the protocol.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum TransferMethod {
    /// The training jog cycle itself at the same phase (the floor: perfect phase).
    Oracle,
    /// The nearest training walk frame's paired jog frame.
    NearestFrame,
    /// Ridge regression in PCA space (8 components, lambda 1e-3).
    PcaRidge,
    /// Kernel ridge regression (median-heuristic width, lambda 1e-3).
    KernelRidge,
    /// The paper's IDRPPO transfer, f_2(g(y_I)) (`Idrppo::builder()`), fitted on one pair.
    Idrppo,
    /// The same fit, mapped through latent points searched on f_1 from the better of
    /// g(y_I) and the nearest training frame's point (`Model::transfer_searched`, 50
    /// iterations, [`SearchStart::Best`]): the pose-to-latent step does not inherit g's
    /// phase errors, and starts no worse than the nearest-frame baseline.
    IdrppoSearched,
    /// The anchored (difference) transfer on the same one-pair fit as
    /// [`TransferMethod::Idrppo`]: the training jog cycle plus the model's difference
    /// between the test walk cycle and the training walk cycle at the same frame (both
    /// resampled cycles, so the same index is the same phase), j(t) + f_2(g(x_t)) -
    /// f_2(g(w_t)), meant to cancel the mapping's phase-dependent bias; the training
    /// walk returns the training jog exactly. Fitted on one pair the model reproduces
    /// that pair (f_2(g(w)) is j up to its noise), so this is the paper's map again
    /// (`docs/results.md` 2.2).
    Anchored,
    /// [`TransferMethod::Anchored`] with the difference halved: a sensitivity row, not
    /// a selected setting.
    AnchoredHalf,
    /// The aligned transfer on the same one-pair fit as [`TransferMethod::Idrppo`]
    /// ([`Model::transfer_aligned`], cyclic: the training walk is one whole cycle): the
    /// test walk's g(y) aligned by dynamic programming to the training latent path,
    /// f_2 on that path.
    Aligned,
    /// The Motion-level transfer a user runs ([`crate::transfer::Transfer`] with its
    /// defaults): learned once per fold from the other folds' whole walk and jog takes
    /// (cycles found and paired inside), applied to each test walk take, its output cut
    /// into cycles at left-foot contacts and scored against the true jog cycles. One
    /// score per fold (no per-pair wins).
    Motion,
    /// The same Motion-level transfer stacked on every training cycle of the other folds
    /// ([`Pairing::EachCycle`](crate::transfer::Pairing::EachCycle): each walk cycle once, each jog cycle at least once), every
    /// GIDRM of the fit sparse on [`TransferOptions::inducing`](super::TransferOptions::inducing) points
    /// ([`Idrppo::with_approximation`]). One score per fold.
    MotionAll,
    /// [`TransferMethod::MotionAll`] with every training walk cycle paired with the mean
    /// training jog cycle ([`Pairing::MeanTypeII`](crate::transfer::Pairing::MeanTypeII)) instead of an arbitrary jog cycle.
    /// One score per fold.
    MotionMean,
    /// The model of [`TransferMethod::MotionAll`] (the same fit) applied with
    /// [`Poses::PhaseMean`](crate::transfer::Poses::PhaseMean): the mean training jog
    /// cycle at each test walk frame's phase, retimed and with the running root as the
    /// mapped output. One score per fold.
    MotionPhase,
    /// The model of [`TransferMethod::MotionAll`] (the same fit) applied with
    /// [`Poses::ANCHORED`](crate::transfer::Poses::ANCHORED): the mean training jog cycle at each test walk
    /// frame's phase plus the model's difference between the walk frame's mapping and
    /// the mean mapping of the training walk cycles there. One score per fold.
    MotionAnchored,
    /// [`TransferMethod::MotionAnchored`] with the difference halved (residual 0.5): a
    /// sensitivity row, not a selected setting. One score per fold.
    MotionAnchoredHalf,
    /// The model of [`TransferMethod::MotionAll`] (the same fit) applied with
    /// [`Poses::Aligned`](crate::transfer::Poses::Aligned): the test walk's g(y)
    /// aligned to each training walk cycle's latent path, the mean over those cycles of
    /// f_2 at the aligned points. One score per fold.
    MotionAligned,
    /// The model of [`TransferMethod::Motion`] (the same dense 8-pair fit, the builder's
    /// defaults) applied with [`Poses::ANCHORED`](crate::transfer::Poses::ANCHORED). One score per fold.
    MotionAnchored8,
    /// `Poses::PhaseMean` learned from one pair at a time: for each other fold, a
    /// `Transfer` on its first walk take with cycles and its jog take (`Pairing::Count(1)`,
    /// the paper's configuration, dense), applied to the fold's walks. One score per fold:
    /// the mean over the one-pair models and their predicted cycles.
    PhasePair,
    /// The Motion-level transfer on the default pairing (8 pairs), sparse as
    /// [`TransferMethod::MotionAll`]: with [`TransferMethod::Motion`] (8 pairs, dense) and
    /// [`TransferMethod::MotionAll`] (every cycle, sparse), it separates what the sparse
    /// fit and what the stacked cycles change. One score per fold.
    MotionSparse8,
    /// Not a transfer: the mean of the training jog cycles (the other folds'), compared
    /// with each test jog cycle at the same phase (both cut at contacts, as the oracle).
    /// It never reads the walk: the floor of any map that outputs one jog cycle for all
    /// walks, and the score of a transfer that gets only the phase right. One score per
    /// fold.
    MeanJog,
}

impl TransferMethod {
    /// Every method, in table order.
    pub const ALL: [TransferMethod; 20] = [
        Self::Oracle,
        Self::NearestFrame,
        Self::PcaRidge,
        Self::KernelRidge,
        Self::Idrppo,
        Self::IdrppoSearched,
        Self::Anchored,
        Self::AnchoredHalf,
        Self::Aligned,
        Self::Motion,
        Self::MotionAll,
        Self::MotionMean,
        Self::MotionPhase,
        Self::MotionAnchored,
        Self::MotionAnchoredHalf,
        Self::MotionAligned,
        Self::MotionAnchored8,
        Self::PhasePair,
        Self::MotionSparse8,
        Self::MeanJog,
    ];

    /// Short name for command lines.
    pub fn key(self) -> &'static str {
        match self {
            Self::Oracle => "oracle",
            Self::NearestFrame => "nearest",
            Self::PcaRidge => "pca",
            Self::KernelRidge => "kernel",
            Self::Idrppo => "idrppo",
            Self::IdrppoSearched => "searched",
            Self::Anchored => "anchored",
            Self::AnchoredHalf => "anchored-half",
            Self::Aligned => "aligned",
            Self::MotionAligned => "motion-aligned",
            Self::MotionAnchored => "motion-anchored",
            Self::MotionAnchoredHalf => "motion-anchored-half",
            Self::MotionAnchored8 => "motion-anchored8",
            Self::Motion => "motion",
            Self::MotionAll => "motion-all",
            Self::MotionMean => "motion-mean",
            Self::MotionPhase => "motion-phase",
            Self::PhasePair => "phase-pair",
            Self::MotionSparse8 => "motion-sparse8",
            Self::MeanJog => "mean-jog",
        }
    }

    /// The method whose [`key`](Self::key) is `key`.
    pub fn from_key(key: &str) -> Option<TransferMethod> {
        Self::ALL.into_iter().find(|m| m.key() == key)
    }

    /// Label for tables.
    pub fn label(self) -> &'static str {
        match self {
            Self::Oracle => "oracle phase",
            Self::NearestFrame => "nearest frame",
            Self::PcaRidge => "PCA ridge",
            Self::KernelRidge => "kernel ridge",
            Self::Idrppo => "IDRPPO (paper's g, f_2)",
            Self::IdrppoSearched => "IDRPPO, latent search (best of g, nearest)",
            Self::Anchored => "IDRPPO anchored: j + f_2(g(x)) - f_2(g(w)), one pair",
            Self::AnchoredHalf => "IDRPPO anchored, difference x 0.5 (sensitivity), one pair",
            Self::Aligned => "IDRPPO aligned: f_2 on the training path at g(y)'s phase, one pair",
            Self::MotionAligned => "Poses::Aligned, every cycle, sparse (motion-all's fit)",
            Self::MotionAnchored => "Poses::Anchored, every cycle, sparse (motion-all's fit)",
            Self::MotionAnchoredHalf => {
                "Poses::Anchored, residual 0.5 (sensitivity), every cycle, sparse"
            }
            Self::MotionAnchored8 => "Poses::Anchored, 8 pairs, dense (motion's fit)",
            Self::Motion => "Transfer::learn / apply (Motion level)",
            Self::MotionAll => "Transfer::learn / apply, every cycle, sparse",
            Self::MotionMean => {
                "Transfer::learn / apply, every walk cycle with the mean jog cycle, sparse"
            }
            Self::MotionSparse8 => "Transfer::learn / apply, 8 pairs, sparse",
            Self::MotionPhase => "Poses::PhaseMean: mean training jog cycle retimed to the walk",
            Self::PhasePair => "Poses::PhaseMean, one pair: its jog cycle retimed to the walk",
            Self::MeanJog => "mean training jog cycle (no walk input, true phase)",
        }
    }

    /// Scored once per fold (learned from whole takes, or the mean jog), not per pair.
    /// Exhaustive, so a new method must say which it is; the per-pair fit takes every
    /// method this says false of (tested).
    pub fn is_motion_level(self) -> bool {
        match self {
            Self::Oracle
            | Self::NearestFrame
            | Self::PcaRidge
            | Self::KernelRidge
            | Self::Idrppo
            | Self::IdrppoSearched
            | Self::Anchored
            | Self::AnchoredHalf
            | Self::Aligned => false,
            Self::Motion
            | Self::MotionAll
            | Self::MotionMean
            | Self::MotionPhase
            | Self::MotionAnchored
            | Self::MotionAnchoredHalf
            | Self::MotionAligned
            | Self::MotionAnchored8
            | Self::PhasePair
            | Self::MotionSparse8
            | Self::MeanJog => true,
        }
    }

    /// Fit on one (walk cycle, jog cycle) pair: the map from walk poses to jog poses
    /// and the fit's seconds. The IDRPPO methods share one fit per pair (`fitted`,
    /// empty for a new pair): each reports that fit's seconds as its own.
    pub(super) fn fit<'a>(
        self,
        walk: ArrayView2<'a, f64>,
        jog: ArrayView2<'a, f64>,
        config: &Idrppo,
        fitted: &mut Option<(Model, f64)>,
    ) -> Result<(Map<'a>, f64)> {
        let clock = Instant::now();
        let seconds = || clock.elapsed().as_secs_f64();
        let map: Map<'a> = match self {
            Self::Oracle => {
                let j = jog.to_owned();
                Box::new(move |_| Ok(j.clone()))
            }
            Self::NearestFrame => {
                let m = NearestFrame::fit(walk, jog)?;
                Box::new(move |w| m.predict(w))
            }
            Self::PcaRidge => {
                let m = PcaRidge::fit(walk, jog, 8, 1e-3)?;
                Box::new(move |w| m.predict(w))
            }
            Self::KernelRidge => {
                let m = KernelRidge::fit(walk, jog, 1e-3)?;
                Box::new(move |w| m.predict(w))
            }
            Self::Idrppo
            | Self::IdrppoSearched
            | Self::Anchored
            | Self::AnchoredHalf
            | Self::Aligned => {
                let (model, fit_seconds) = shared_fit(walk, jog, config, fitted)?;
                return Ok((self.idrppo_map(model, walk, jog)?, fit_seconds));
            }
            // The Motion-level methods (`is_motion_level`); the per-pair ones are all
            // above (a test fits each).
            _ => return Err(Error::NotAvailable("the Motion-level transfer is learned per fold")),
        };
        Ok((map, seconds()))
    }

    /// The map of an IDRPPO method from the pair's fitted model.
    fn idrppo_map<'a>(
        self,
        model: Model,
        walk: ArrayView2<'a, f64>,
        jog: ArrayView2<'a, f64>,
    ) -> Result<Map<'a>> {
        let residual = match self {
            Self::Idrppo => return Ok(Box::new(move |w| model.transfer(w))),
            Self::IdrppoSearched => {
                let cost = LatentSearchCost::Weighted;
                return Ok(Box::new(move |w| {
                    model.transfer_searched(w, 50, cost, SearchStart::Best)
                }));
            }
            Self::Aligned => return Ok(Box::new(move |w| model.transfer_aligned(w, true))),
            Self::AnchoredHalf => 0.5,
            _ => 1.0,
        };
        // The training walk cycle's mapping is W_f: one cycle, so frame t is phase t.
        let offset = anchor(&jog.to_owned(), &model.transfer(walk)?, residual)?;
        Ok(Box::new(move |w| anchored(offset.clone(), model.transfer(w)?.view(), residual)))
    }
}

/// The pair's IDRPPO model and its fit's seconds: fitted on the first call for a pair,
/// then shared (the fit is deterministic, so sharing it changes no number).
fn shared_fit(
    walk: ArrayView2<'_, f64>,
    jog: ArrayView2<'_, f64>,
    config: &Idrppo,
    fitted: &mut Option<(Model, f64)>,
) -> Result<(Model, f64)> {
    if let Some(done) = fitted {
        return Ok(done.clone());
    }
    let clock = Instant::now();
    let model = config.fit(&TrainingSet::new(walk.to_owned()), Some(jog))?;
    let done = (model, clock.elapsed().as_secs_f64());
    *fitted = Some(done.clone());
    Ok(done)
}

/// A fitted per-pair map from walk poses to jog poses.
pub(super) type Map<'a> = Box<dyn Fn(ArrayView2<'_, f64>) -> Result<Array2<f64>> + 'a>;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::protocol::cut_take;
    use crate::motion::generate::{run, walk, GaitParams};

    /// The anchored per-pair map returns the training jog cycle exactly for the training
    /// walk cycle (full and halved difference), and for another walk cycle the jog plus
    /// the paper's map's difference (the shared fit is the paper's: one fit per pair).
    #[test]
    fn the_anchored_map_of_the_training_walk_is_the_training_jog() {
        let config = crate::transfer::quick_config();
        let w = cut_take(
            "walk",
            &walk(&GaitParams { noise_deg: 0.5, ..GaitParams::walk() }).unwrap(),
            32,
        )
        .unwrap();
        let r =
            cut_take("run", &run(&GaitParams { noise_deg: 0.5, ..GaitParams::run() }).unwrap(), 32)
                .unwrap();
        assert!(w.cycles.len() >= 2);
        let (train, test, jog) = (&w.cycles[0].data, &w.cycles[1].data, &r.cycles[0].data);
        let mut fitted = None;
        let (paper, s0) =
            TransferMethod::Idrppo.fit(train.view(), jog.view(), &config, &mut fitted).unwrap();
        let worst = |m: Array2<f64>| crate::transfer::max_abs(&m);
        for method in [TransferMethod::Anchored, TransferMethod::AnchoredHalf] {
            let (map, s) = method.fit(train.view(), jog.view(), &config, &mut fitted).unwrap();
            assert_eq!(s, s0, "{method:?} reports the shared fit's seconds");
            assert!(worst(map(train.view()).unwrap() - jog) < 1e-9, "{method:?}");
        }
        let (map, _) =
            TransferMethod::Anchored.fit(train.view(), jog.view(), &config, &mut fitted).unwrap();
        let want = jog + &paper(test.view()).unwrap() - paper(train.view()).unwrap();
        assert!(worst(map(test.view()).unwrap() - want) < 1e-9);
        assert!(worst(map(test.view()).unwrap() - jog) > 1e-6, "a new walk moves the output");
        // A new pair fits again: the cache is the caller's, emptied per pair.
        let mut fresh = None;
        let (again, _) =
            TransferMethod::Idrppo.fit(train.view(), jog.view(), &config, &mut fresh).unwrap();
        assert!(
            worst(again(test.view()).unwrap() - paper(test.view()).unwrap()) < 1e-12,
            "the fit is deterministic"
        );
        // Every per-pair method fits (none falls through to the Motion-level arm), and
        // every Motion-level one is refused there.
        for m in TransferMethod::ALL {
            let r = m.fit(train.view(), jog.view(), &config, &mut fitted);
            assert_eq!(r.is_err(), m.is_motion_level(), "{m:?}");
        }
    }
}
