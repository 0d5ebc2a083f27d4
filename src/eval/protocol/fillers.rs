//! The methods compared by the gap-filling protocol, each filling a whole [`Motion`]
//! (every channel, the root's horizontal path included) from its observed frames,
//! through the crate's Motion-level [`Filler`] (the path a user's fill takes).

use std::ops::Range;

use ndarray::Array2;

use super::gapfill::Take;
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

    /// [`Self::fill_with_sd`] of `motion`, the protocol's take number `take` with its gaps
    /// hidden: a method that learns from the session's other takes picks them by this
    /// number (never the take itself); by default the take is ignored.
    ///
    /// # Errors
    /// As [`Self::fill`].
    fn fill_take(
        &self,
        take: usize,
        motion: &Motion,
        gaps: &[Range<usize>],
    ) -> Result<(Motion, Option<Array2<f64>>)> {
        let _ = take;
        self.fill_with_sd(motion, gaps)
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
    /// [`GapMethod::Improved`] learning also from the subject's other takes
    /// (`FillerBuilder::training_takes`, [`session_takes`]).
    ImprovedTakes,
    /// [`GapMethod::Auto`] whose model candidates learn also from the subject's other
    /// takes, in the simulated gaps as in the real one.
    AutoTakes,
    /// [`GapMethod::ImprovedTakes`] from [`PROTOCOL_RESTARTS`] seeded starts, the lowest
    /// objective kept (`IdrppoBuilder::restarts`).
    ImprovedTakesRestarts,
    /// [`GapMethod::AutoTakes`] whose real gap's model fit runs from
    /// [`PROTOCOL_RESTARTS`] seeded starts, the lowest objective kept
    /// (`AutoFillBuilder::final_restarts`; the simulated gaps' fits keep one start).
    AutoTakesRestarts,
}

/// The starts of the protocol's restart methods ([`GapMethod::ImprovedTakesRestarts`],
/// [`GapMethod::AutoTakesRestarts`]).
pub const PROTOCOL_RESTARTS: usize = 3;
// The methods' labels say "3 starts".
const _: () = assert!(PROTOCOL_RESTARTS == 3);

impl GapMethod {
    /// Every method, in table order.
    pub const ALL: [GapMethod; 11] = [
        Self::Linear,
        Self::Spline,
        Self::Idrnppo,
        Self::Idrppo,
        Self::Improved,
        Self::Auto,
        Self::Landing,
        Self::ImprovedTakes,
        Self::AutoTakes,
        Self::ImprovedTakesRestarts,
        Self::AutoTakesRestarts,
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
            Self::ImprovedTakes => "improved-takes",
            Self::AutoTakes => "auto-takes",
            Self::ImprovedTakesRestarts => "improved-takes-restarts",
            Self::AutoTakesRestarts => "auto-takes-restarts",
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
            Self::ImprovedTakes => "improved + session takes",
            Self::AutoTakes => "auto + session takes",
            Self::ImprovedTakesRestarts => "improved + session takes, 3 starts",
            Self::AutoTakesRestarts => "auto + session takes, 3 starts of the real fit",
        }
    }

    /// The method without the session's other takes: itself, or the method a session
    /// method adds them to (the restart methods: the method without takes and restarts).
    pub fn alone(self) -> GapMethod {
        match self {
            Self::ImprovedTakes | Self::ImprovedTakesRestarts => Self::Improved,
            Self::AutoTakes | Self::AutoTakesRestarts => Self::Auto,
            m => m,
        }
    }

    /// Whether the method learns from the subject's other takes.
    pub fn learns_from_session(self) -> bool {
        self != self.alone()
    }

    /// The Motion-level [`Filler`] of this method, with the crate's defaults for
    /// everything else (root path, window, working rate); a session method's without
    /// its takes (those depend on the filled take: [`GapMethod::protocol_filler`]).
    ///
    /// # Errors
    /// As the IDRPPO and filler builders.
    pub fn filler(self) -> Result<Filler> {
        let method = match self {
            Self::ImprovedTakesRestarts => {
                FillMethod::Model(Idrppo::improved().restarts(PROTOCOL_RESTARTS).build()?)
            }
            Self::AutoTakesRestarts => {
                FillMethod::Auto(AutoFill::builder().final_restarts(PROTOCOL_RESTARTS).build()?)
            }
            _ => return self.alone().plain_filler(),
        };
        Filler::builder().method(method).build()
    }

    /// [`GapMethod::filler`] of a method without restarts (its takes aside).
    fn plain_filler(self) -> Result<Filler> {
        let method = match self.alone() {
            Self::Linear => FillMethod::Linear,
            Self::Spline => FillMethod::Spline,
            Self::Auto => FillMethod::Auto(AutoFill::default()),
            m => FillMethod::Model(idrppo_config(m)?),
        };
        Filler::builder().method(method).build()
    }

    /// The method's filler for the protocol on `takes`: [`GapMethod::filler`], or, for a
    /// session method, one filler per take learning from that take's
    /// [`session_takes`] (at most `session_frames` frames of other takes).
    ///
    /// # Errors
    /// As [`GapMethod::filler`].
    pub fn protocol_filler(self, takes: &[Take], session_frames: usize) -> Result<ProtocolFiller> {
        let filler = self.filler()?;
        if !self.learns_from_session() {
            return Ok(ProtocolFiller::One(Box::new(filler)));
        }
        let per_take = (0..takes.len())
            .map(|i| {
                let others = session_takes(takes, &takes[i], i + 1, session_frames);
                Filler { training_takes: others, ..filler.clone() }
            })
            .collect();
        Ok(ProtocolFiller::PerTake(per_take))
    }
}

/// The takes of `pool` from index `first` on (cycling, without `filled` or any take of
/// its name or data), whole, while their frames add up to at most `budget`: the other
/// takes a session method learns from (other recordings, never the filled one).
pub fn session_takes(pool: &[Take], filled: &Take, first: usize, budget: usize) -> Vec<Motion> {
    let mut out = Vec::new();
    let mut frames = 0;
    for k in 0..pool.len() {
        let other = &pool[(first + k) % pool.len()];
        // the filled take under another entry (same name or data) would leak its truth
        if other.name == filled.name || other.motion.data() == filled.motion.data() {
            continue;
        }
        let m = &other.motion;
        if frames + m.n_frames() > budget {
            break;
        }
        frames += m.n_frames();
        out.push(m.clone());
    }
    out
}

/// A method's filler in the protocol: one for every take, or one per take (a session
/// method, whose training takes depend on the filled take).
#[derive(Debug, Clone)]
pub enum ProtocolFiller {
    /// The same filler for every take.
    One(Box<Filler>),
    /// Take `i`'s filler at index `i`.
    PerTake(Vec<Filler>),
}

impl MotionFiller for ProtocolFiller {
    /// The filler of every take; a per-take filler needs the take's number
    /// ([`MotionFiller::fill_take`]).
    fn fill(&self, motion: &Motion, gaps: &[Range<usize>]) -> Result<Motion> {
        match self {
            Self::One(f) => MotionFiller::fill(f.as_ref(), motion, gaps),
            Self::PerTake(_) => Err(Error::NotAvailable(
                "a session method's filler depends on the filled take: call fill_take with the take's number",
            )),
        }
    }

    fn fill_take(
        &self,
        take: usize,
        motion: &Motion,
        gaps: &[Range<usize>],
    ) -> Result<(Motion, Option<Array2<f64>>)> {
        match self {
            Self::One(f) => f.fill_with_sd(motion, gaps),
            Self::PerTake(fs) => fs
                .get(take)
                .ok_or(Error::InvalidParameter {
                    name: "take",
                    value: take.to_string(),
                    reason:
                        "no filler for this take: build the session filler on the protocol's takes",
                })?
                .fill_with_sd(motion, gaps),
        }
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

#[cfg(test)]
mod tests {
    use super::{session_takes, Take};
    use crate::motion::Motion;
    use ndarray::Array2;

    #[test]
    fn the_session_takes_never_hold_the_filled_one() {
        let motion =
            |v: f64| Motion::new(Array2::from_elem((5, 1), v), vec!["a.rx".into()], 30.0).unwrap();
        let take = |name: &str, v: f64| Take { name: name.into(), motion: motion(v) };
        // the filled take again under its name, its data under another name, another
        let takes = [take("x", 1.0), take("x", 2.0), take("copy", 1.0), take("y", 3.0)];
        let others = session_takes(&takes, &takes[0], 1, 100);
        assert_eq!(others.len(), 1);
        assert_eq!(others[0].data()[[0, 0]], 3.0);
        // the budget still counts whole takes
        assert!(session_takes(&takes, &takes[0], 1, 4).is_empty());
    }
}
