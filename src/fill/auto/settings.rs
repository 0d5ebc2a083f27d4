//! The auto method's settings: how many gaps to simulate, the tie rule, the blend's
//! ramp and the fallback when no simulated gap fits.

use super::super::MethodUsed;
use crate::{Error, Idrppo, Result};

/// Builder of [`AutoFill`]; [`AutoFillBuilder::build`] checks every value.
#[derive(Debug, Clone)]
pub struct AutoFillBuilder {
    model: Option<Idrppo>,
    simulations: usize,
    seed: u64,
    blend_seconds: f64,
    long_gap_seconds: f64,
    tie_tolerance: f64,
    short_gap_tie_tolerance: f64,
    short_gap_seconds: f64,
    short_gap_simulations: usize,
    long_gap_fallback: MethodUsed,
    final_restarts: Option<usize>,
    validation_restarts: Option<usize>,
    match_context: bool,
}

impl Default for AutoFillBuilder {
    fn default() -> Self {
        AutoFillBuilder {
            model: None,
            simulations: 3,
            seed: 2026,
            blend_seconds: 0.2,
            long_gap_seconds: 0.5,
            tie_tolerance: 0.03,
            short_gap_tie_tolerance: 0.1,
            short_gap_seconds: 0.34,
            short_gap_simulations: 6,
            long_gap_fallback: MethodUsed::Blend,
            final_restarts: None,
            validation_restarts: None,
            match_context: false,
        }
    }
}

impl AutoFillBuilder {
    /// The model candidate (default [`AutoFill::default_model`]: the improved preset with the
    /// landing bridge).
    pub fn model(mut self, model: Idrppo) -> Self {
        self.model = Some(model);
        self
    }
    /// Simulated gaps per real gap (default 3); each costs at most one model fit, shared
    /// by the gaps of one window.
    pub fn simulations(mut self, n: usize) -> Self {
        self.simulations = n;
        self
    }
    /// Seed of the simulated gaps' positions (default 2026).
    pub fn seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }
    /// Length of the blend's ramp from spline to model at each end of a gap (default
    /// 0.2 s).
    pub fn blend_seconds(mut self, seconds: f64) -> Self {
        self.blend_seconds = seconds;
        self
    }
    /// When no simulated gap fits, a gap at least this long goes to
    /// [`AutoFillBuilder::long_gap_fallback`], a shorter one to the spline (default 0.5 s).
    pub fn long_gap_seconds(mut self, seconds: f64) -> Self {
        self.long_gap_seconds = seconds;
        self
    }
    /// A simpler candidate (linear, spline, blend, model, matched model, in that order)
    /// whose measured error is above the best by at most this share of it is taken
    /// instead: within the noise of a few simulated gaps the simpler method is the safer
    /// bet (default 0.03; gaps of at most [`AutoFillBuilder::short_gap_seconds`] use
    /// [`AutoFillBuilder::short_gap_tie_tolerance`]).
    pub fn tie_tolerance(mut self, share: f64) -> Self {
        self.tie_tolerance = share;
        self
    }
    /// The tie tolerance of gaps of at most [`AutoFillBuilder::short_gap_seconds`]
    /// (default 0.1): there the candidates differ by a few millimetres, within the noise
    /// of six simulated gaps, and the spline, the best method in expectation at those
    /// lengths, is the safer bet unless another measures clearly better (with 0.03 one
    /// gap of twenty on subject 16 went to the blend at a 7 % measured gain and lost,
    /// docs/results.md section 1.4).
    pub fn short_gap_tie_tolerance(mut self, share: f64) -> Self {
        self.short_gap_tie_tolerance = share;
        self
    }
    /// Gaps at most this long are validated on [`AutoFillBuilder::short_gap_simulations`]
    /// simulated gaps (default 0.34 s): short gaps leave room for them, and their
    /// candidates differ by little, so the decision needs more evidence.
    pub fn short_gap_seconds(mut self, seconds: f64) -> Self {
        self.short_gap_seconds = seconds;
        self
    }
    /// Simulated gaps per real short gap (default 6), each one model fit as for the
    /// others.
    pub fn short_gap_simulations(mut self, n: usize) -> Self {
        self.short_gap_simulations = n;
        self
    }
    /// The candidate of a gap of at least [`AutoFillBuilder::long_gap_seconds`] that no
    /// simulated gap validates (default [`MethodUsed::Blend`]: the spline next to the
    /// observed frames, where it is reliable, the model in the middle; it measured
    /// below the model alone at 30, 45 and 60 frames on subjects 35 and 07, and below
    /// linear interpolation on 07's 45-60 frame gaps, where the model alone is above it,
    /// docs/results.md section 1.4).
    pub fn long_gap_fallback(mut self, method: MethodUsed) -> Self {
        self.long_gap_fallback = method;
        self
    }
    /// Starts of the real gap's model fit, the lowest objective kept
    /// ([`crate::idrppo::IdrppoBuilder::restarts`]; default: the model's own, 1 in
    /// [`AutoFill::default_model`]). The simulated gaps' fits keep
    /// [`AutoFillBuilder::validation_restarts`] (by default the model's own starts): a
    /// bad optimum of the real fit is what loses a gap the model won in validation
    /// (docs/results.md 1.9). From 1 to 16.
    pub fn final_restarts(mut self, n: usize) -> Self {
        self.final_restarts = Some(n);
        self
    }
    /// Starts of every simulated gap's model fit (the validation's and the fallback sd's
    /// calibration), the lowest objective kept, as
    /// [`AutoFillBuilder::final_restarts`] does for the real gap (default: the model's
    /// own, 1 in [`AutoFill::default_model`]). Set both to the same number and the
    /// validation measures the method the real gap gets: a single-start fit ends in a
    /// poor optimum at some positions that more starts avoid, and with one start there
    /// the validation counts failures the real fit's several starts mostly escape
    /// (`docs/model.md` 2.1.2). Costs that many times the validation's fits. From 1 to
    /// 16.
    pub fn validation_restarts(mut self, n: usize) -> Self {
        self.validation_restarts = Some(n);
        self
    }
    /// Place each simulated gap where its observed context (frames to the nearest hidden
    /// frame or the window's edge on each side, counted up to the gap's length) is
    /// nearest the real gap's, instead of spreading them over the window's free
    /// positions (default false: measured mixed, better on subject 16 at 10-15 frames
    /// and 07 at 5, worse on 35 and 07 at 10-15 frames and on 16 at 30; `docs/model.md`
    /// 2.1.2, `docs/results.md` 1.11). A gap with fewer free positions than
    /// [`AutoFill::simulations`] then gets fewer simulated gaps (a position is never
    /// used twice).
    pub fn match_context(mut self, on: bool) -> Self {
        self.match_context = on;
        self
    }
    /// Check the values.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for zero simulations (or short-gap simulations), a
    /// ramp that is not finite and positive, a long- or short-gap length or a tie
    /// tolerance that is not finite and non-negative, and the errors of building
    /// [`AutoFill::default_model`] when no model was given.
    pub fn build(self) -> Result<AutoFill> {
        for (name, v) in [
            ("tie_tolerance", self.tie_tolerance),
            ("short_gap_tie_tolerance", self.short_gap_tie_tolerance),
            ("short_gap_seconds", self.short_gap_seconds),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::InvalidParameter {
                    name,
                    value: v.to_string(),
                    reason: "must be finite and non-negative",
                });
            }
        }
        if self.short_gap_simulations == 0 {
            return Err(Error::InvalidParameter {
                name: "short_gap_simulations",
                value: "0".into(),
                reason: "must be at least 1",
            });
        }
        if self.simulations == 0 {
            return Err(Error::InvalidParameter {
                name: "simulations",
                value: "0".into(),
                reason: "must be at least 1 (use FillMethod::Model or Spline to skip validation)",
            });
        }
        if !(self.blend_seconds.is_finite() && self.blend_seconds > 0.0) {
            return Err(Error::InvalidParameter {
                name: "blend_seconds",
                value: self.blend_seconds.to_string(),
                reason: "must be finite and positive",
            });
        }
        if !(self.long_gap_seconds.is_finite() && self.long_gap_seconds >= 0.0) {
            return Err(Error::InvalidParameter {
                name: "long_gap_seconds",
                value: self.long_gap_seconds.to_string(),
                reason: "must be finite and non-negative",
            });
        }
        let model = match self.model {
            Some(m) => m,
            None => AutoFill::default_model()?,
        };
        // The error names the option that was set, not the model's own `restarts`.
        let with_starts = |n: Option<usize>, name: &'static str| {
            let mut m = model.clone();
            m.restarts = n.unwrap_or(model.restarts);
            m.check().map(|()| m).map_err(|e| match e {
                Error::InvalidParameter { name: "restarts", value, reason } if n.is_some() => {
                    Error::InvalidParameter { name, value, reason }
                }
                e => e,
            })
        };
        let final_model = with_starts(self.final_restarts, "final_restarts")?;
        let validation_model = with_starts(self.validation_restarts, "validation_restarts")?;
        Ok(AutoFill {
            validation_model,
            model,
            simulations: self.simulations,
            seed: self.seed,
            blend_seconds: self.blend_seconds,
            long_gap_seconds: self.long_gap_seconds,
            tie_tolerance: self.tie_tolerance,
            short_gap_tie_tolerance: self.short_gap_tie_tolerance,
            short_gap_seconds: self.short_gap_seconds,
            short_gap_simulations: self.short_gap_simulations,
            long_gap_fallback: self.long_gap_fallback,
            final_model,
            match_context: self.match_context,
        })
    }
}

/// Settings of [`FillMethod::Auto`](crate::fill::FillMethod::Auto): per gap, choose among linear
/// interpolation, the spline, the model, the model with matched ends and a blend of
/// spline and model by self-validation on the take.
///
/// For each real gap of `L` frames, [`AutoFill::simulations`] gaps of `L` frames
/// ([`AutoFill::short_gap_simulations`] for a gap of at most
/// [`AutoFill::short_gap_seconds`]) are placed at seeded positions in observed frames of
/// the window the model fits on, spread over its free positions (or where their context
/// is most like the real gap's, [`AutoFillBuilder::match_context`]), with observed
/// context on each side (half the gap's length, at least 0.1 s, from the window's edges
/// and the real gaps).
/// Each round of simulated gaps (at most one per real gap of the window) is hidden
/// together with the real gaps and filled by:
/// - linear interpolation and the natural cubic spline (every moving channel, through
///   the take's observed frames);
/// - the model, fitted on the window exactly as [`FillMethod::Model`](crate::fill::FillMethod::Model) does
///   (one fit per round from [`AutoFill::validation_restarts`] starts, its root path as
///   the [`Filler`](super::super::Filler) says);
/// - the model with matched ends: a cubic Hermite correction, fading out within the
///   ramp ([`AutoFill::blend_seconds`]), that joins the model's fill to the observed
///   neighbours with their position and velocity, as a spline joins them;
/// - the blend: spline + w (model - spline), with `w = smoothstep(min(d / r, 1))`, `d`
///   the frames to the nearest observed frame and `r` the ramp: the spline where it is
///   reliable, next to the observed frames, the model in the middle.
///
/// Each candidate is scored by its mean absolute joint-position error (mm, forward
/// kinematics of the skeleton, root included) over the hidden frames (without a
/// skeleton: the mean absolute channel error, each channel divided by its standard
/// deviation over the observed frames). The real gap takes the candidate with the lowest
/// mean score, unless a simpler one (in the order above) is within the noise
/// ([`AutoFillBuilder::tie_tolerance`], [`AutoFillBuilder::short_gap_tie_tolerance`] for
/// short gaps); the model is fitted on the real window only when a gap there needs it.
/// The true values of the real gap are never read. When no simulated gap fits in the
/// window, a gap of at least [`AutoFill::long_gap_seconds`] goes to
/// [`AutoFill::long_gap_fallback`] (the blend) and a shorter one to the spline, and the
/// report says so ([`AutoReport::fallback`](super::AutoReport::fallback)).
#[derive(Debug, Clone, PartialEq)]
pub struct AutoFill {
    pub(crate) model: Idrppo,
    pub(crate) simulations: usize,
    pub(crate) seed: u64,
    pub(crate) blend_seconds: f64,
    pub(crate) long_gap_seconds: f64,
    pub(crate) tie_tolerance: f64,
    pub(crate) short_gap_tie_tolerance: f64,
    pub(crate) short_gap_seconds: f64,
    pub(crate) short_gap_simulations: usize,
    pub(crate) long_gap_fallback: MethodUsed,
    /// The model of the real gap's fit: [`AutoFill::model`] with
    /// [`AutoFillBuilder::final_restarts`] starts.
    pub(crate) final_model: Idrppo,
    /// The model of the simulated gaps' fits: [`AutoFill::model`] with
    /// [`AutoFillBuilder::validation_restarts`] starts.
    pub(crate) validation_model: Idrppo,
    pub(crate) match_context: bool,
}

impl Default for AutoFill {
    fn default() -> Self {
        let b = AutoFillBuilder::default();
        let model = AutoFill::default_model().unwrap_or_default();
        AutoFill {
            final_model: model.clone(),
            validation_model: model.clone(),
            model,
            simulations: b.simulations,
            seed: b.seed,
            blend_seconds: b.blend_seconds,
            long_gap_seconds: b.long_gap_seconds,
            tie_tolerance: b.tie_tolerance,
            short_gap_tie_tolerance: b.short_gap_tie_tolerance,
            short_gap_seconds: b.short_gap_seconds,
            short_gap_simulations: b.short_gap_simulations,
            long_gap_fallback: b.long_gap_fallback,
            match_context: b.match_context,
        }
    }
}

impl AutoFill {
    /// The default model candidate: [`Idrppo::improved`] with the landing bridge
    /// ([`Idrppo::LANDING_BRIDGES`] rollout durations), which lands long gaps in the
    /// right phase more often (docs/results.md section 1.4).
    ///
    /// # Errors
    /// As [`crate::idrppo::IdrppoBuilder::build`].
    pub fn default_model() -> Result<Idrppo> {
        Idrppo::improved().bridge_candidates(Idrppo::LANDING_BRIDGES).build()
    }
    /// A builder with the defaults.
    pub fn builder() -> AutoFillBuilder {
        AutoFillBuilder::default()
    }
    /// A builder with the defaults and [`AutoFill::THOROUGH_RESTARTS`] starts for the real
    /// gap's fit and for every simulated gap's ([`AutoFillBuilder::final_restarts`],
    /// [`AutoFillBuilder::validation_restarts`]): about three times the default's cost,
    /// and, with the session's other takes where the subject has them, the one setting
    /// measured to meet every whole-frame gap target on all three shared subjects
    /// (docs/results.md 1.13). Not the default: it costs about three times plain auto,
    /// and against the real fit's starts alone it was worse in three measured cells, one by
    /// 3.4 mm (1.12).
    pub fn thorough() -> AutoFillBuilder {
        AutoFillBuilder::default()
            .final_restarts(Self::THOROUGH_RESTARTS)
            .validation_restarts(Self::THOROUGH_RESTARTS)
    }
    /// The starts of [`AutoFill::thorough`] (3, the number measured in docs/results.md 1.9
    /// and 1.12).
    pub const THOROUGH_RESTARTS: usize = 3;
    /// The model candidate.
    pub fn model(&self) -> &Idrppo {
        &self.model
    }
    /// Starts of the real gap's model fit ([`AutoFillBuilder::final_restarts`]).
    pub fn final_restarts(&self) -> usize {
        self.final_model.restarts
    }
    /// Starts of the simulated gaps' model fits ([`AutoFillBuilder::validation_restarts`]).
    pub fn validation_restarts(&self) -> usize {
        self.validation_model.restarts
    }
    /// Simulated gaps per real gap.
    pub fn simulations(&self) -> usize {
        self.simulations
    }
    /// Seed of the simulated gaps' positions.
    pub fn seed(&self) -> u64 {
        self.seed
    }
    /// Ramp of the blend at each end of a gap (seconds).
    pub fn blend_seconds(&self) -> f64 {
        self.blend_seconds
    }
    /// Gap length from which the fallback (no room to simulate) is the model (seconds).
    pub fn long_gap_seconds(&self) -> f64 {
        self.long_gap_seconds
    }
    /// Share of the best error within which a simpler candidate is preferred.
    pub fn tie_tolerance(&self) -> f64 {
        self.tie_tolerance
    }
    /// Share of the best error within which a simpler candidate is preferred for a gap of
    /// at most [`AutoFill::short_gap_seconds`].
    pub fn short_gap_tie_tolerance(&self) -> f64 {
        self.short_gap_tie_tolerance
    }
    /// Gap length up to which a gap gets [`AutoFill::short_gap_simulations`] (seconds).
    pub fn short_gap_seconds(&self) -> f64 {
        self.short_gap_seconds
    }
    /// Simulated gaps per real short gap.
    pub fn short_gap_simulations(&self) -> usize {
        self.short_gap_simulations
    }
    /// The candidate of a long gap that no simulated gap validates.
    pub fn long_gap_fallback(&self) -> MethodUsed {
        self.long_gap_fallback
    }
    /// True when simulated gaps are placed to match the real gap's observed context
    /// ([`AutoFillBuilder::match_context`]).
    pub fn match_context(&self) -> bool {
        self.match_context
    }
}
