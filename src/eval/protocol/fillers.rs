//! The methods compared by the gap-filling protocol, each filling a whole [`Motion`]
//! (every channel, the root's horizontal path included) from its observed frames,
//! through the crate's Motion-level [`Filler`] (the path a user's fill takes).

use std::ops::Range;

use ndarray::Array2;

use crate::error::{Error, Result};
use crate::fill::{AutoFill, FillMethod, Filler, Gaps};
use crate::idrppo::{GapPlacement, Idrppo};
use crate::motion::Motion;

/// Fills whole-frame gaps of a motion from its observed frames. The protocol hands a
/// filler a motion whose gap frames hold no truth (see [`hide_gaps`]); the filler
/// returns the completed motion of the same shape.
pub trait MotionFiller {
    /// The completed motion.
    ///
    /// # Errors
    /// Whatever the method returns for an unusable motion or gap.
    fn fill(&self, motion: &Motion, gaps: &[Range<usize>]) -> Result<Motion>;

    /// The completed motion and, for a method that says how sure it is, the predictive
    /// sd of every entry ([`crate::fill::Filled::sd`]); by default [`Self::fill`] and none.
    ///
    /// # Errors
    /// As [`Self::fill`].
    fn fill_with_sd(
        &self,
        motion: &Motion,
        gaps: &[Range<usize>],
    ) -> Result<(Motion, Option<Array2<f64>>)> {
        Ok((self.fill(motion, gaps)?, None))
    }
}

impl<F: Fn(&Motion, &[Range<usize>]) -> Result<Motion>> MotionFiller for F {
    fn fill(&self, motion: &Motion, gaps: &[Range<usize>]) -> Result<Motion> {
        self(motion, gaps)
    }
}

/// A gap-filling method of the protocol (typed, no labels matched by prefix).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum GapMethod {
    /// Linear interpolation of every channel (root included) between the gap's ends.
    Linear,
    /// Natural cubic spline of every channel (root included) through the observed frames.
    Spline,
    /// The paper's ablation IDRNPPO: IDRPPO without the projection step.
    Idrnppo,
    /// The paper's IDRPPO as published (`Idrppo::builder()`).
    Idrppo,
    /// The improved preset (`Idrppo::improved()`).
    Improved,
    /// The self-validated choice per gap of linear, spline, blend, model or model with matched ends
    /// (`FillMethod::Auto`).
    Auto,
    /// The improved preset whose bridge chooses among rollout durations by landing
    /// (`Idrppo::improved().bridge_candidates(Idrppo::LANDING_BRIDGES)`).
    Landing,
}

impl GapMethod {
    /// Every method, in table order.
    pub const ALL: [GapMethod; 7] = [
        Self::Linear,
        Self::Spline,
        Self::Idrnppo,
        Self::Idrppo,
        Self::Improved,
        Self::Auto,
        Self::Landing,
    ];

    /// Short name for command lines and file names.
    pub fn key(self) -> &'static str {
        match self {
            Self::Linear => "linear",
            Self::Spline => "spline",
            Self::Idrnppo => "idrnppo",
            Self::Idrppo => "idrppo",
            Self::Improved => "improved",
            Self::Auto => "auto",
            Self::Landing => "landing",
        }
    }

    /// The method whose [`key`](Self::key) is `key` (exact match).
    pub fn from_key(key: &str) -> Option<GapMethod> {
        Self::ALL.into_iter().find(|m| m.key() == key)
    }

    /// Label for tables and legends.
    pub fn label(self) -> &'static str {
        match self {
            Self::Linear => "linear",
            Self::Spline => "natural spline",
            Self::Idrnppo => "IDRNPPO (ablation, no projection)",
            Self::Idrppo => "IDRPPO (paper)",
            Self::Improved => "Idrppo::improved()",
            Self::Auto => "auto (self-validated)",
            Self::Landing => "improved, landing bridge",
        }
    }

    /// The Motion-level [`Filler`] of this method, with the crate's defaults for
    /// everything else (root path, window, working rate).
    ///
    /// # Errors
    /// As the IDRPPO and filler builders.
    pub fn filler(self) -> Result<Filler> {
        let method = match self {
            Self::Linear => FillMethod::Linear,
            Self::Spline => FillMethod::Spline,
            Self::Auto => FillMethod::Auto(AutoFill::default()),
            Self::Idrnppo | Self::Idrppo | Self::Improved | Self::Landing => {
                FillMethod::Model(idrppo_config(self)?)
            }
        };
        Filler::builder().method(method).build()
    }
}

impl MotionFiller for Filler {
    fn fill(&self, motion: &Motion, gaps: &[Range<usize>]) -> Result<Motion> {
        Ok(self.fill_with_sd(motion, gaps)?.0)
    }

    fn fill_with_sd(
        &self,
        motion: &Motion,
        gaps: &[Range<usize>],
    ) -> Result<(Motion, Option<Array2<f64>>)> {
        let gaps = Gaps::new(motion.n_frames(), gaps)?;
        let filled = Filler::fill(self, motion, &gaps)?;
        Ok((filled.motion, filled.sd))
    }
}

/// The one place the protocol configures IDRPPO.
fn idrppo_config(method: GapMethod) -> Result<Idrppo> {
    match method {
        GapMethod::Idrppo => Idrppo::builder().build(),
        GapMethod::Idrnppo => Idrppo::builder().gap_placement(GapPlacement::None).build(),
        GapMethod::Landing => Idrppo::improved().bridge_candidates(Idrppo::LANDING_BRIDGES).build(),
        _ => Idrppo::improved().build(),
    }
}

/// The frame mask of `gaps` (`true` = missing).
///
/// # Errors
/// [`Error::InvalidParameter`] for an empty gap or one outside `0..n_frames`.
pub fn gap_mask(n_frames: usize, gaps: &[Range<usize>]) -> Result<Vec<bool>> {
    let mut mask = vec![false; n_frames];
    for g in gaps {
        if g.is_empty() || g.end > n_frames {
            return Err(Error::InvalidParameter {
                name: "gaps",
                value: format!("{g:?}"),
                reason: "each gap must be non-empty and inside the motion's frames",
            });
        }
        mask[g.clone()].iter_mut().for_each(|m| *m = true);
    }
    Ok(mask)
}

/// The motion with every gap frame replaced by the last observed frame before its gap
/// (or the first after it for a gap at the start): nothing of the truth inside a gap
/// reaches a filler.
///
/// # Errors
/// As [`gap_mask`]; [`Error::InvalidMask`] when no frame is observed.
pub fn hide_gaps(motion: &Motion, gaps: &[Range<usize>]) -> Result<Motion> {
    let mask = gap_mask(motion.n_frames(), gaps)?;
    let first_observed = mask
        .iter()
        .position(|&m| !m)
        .ok_or_else(|| Error::InvalidMask("every frame is missing".into()))?;
    let mut data = motion.data().to_owned();
    let mut last = first_observed;
    for (t, &missing) in mask.iter().enumerate() {
        if missing {
            let row = data.row(last).to_owned();
            data.row_mut(t).assign(&row);
        } else {
            last = t;
        }
    }
    motion.with_data(data)
}
