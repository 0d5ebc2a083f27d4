//! The auto method: per gap, the take validates its own candidates. Gaps of the real
//! gap's length are simulated in observed frames of the same window, filled by linear
//! interpolation, the spline, the model, the model with matched ends and a blend of
//! spline and model, scored against the frames they hid, and the real gap is filled by
//! the candidate that scored best (or a simpler one within the noise).

mod decide;
mod simulate;

use std::ops::Range;
use std::time::Instant;

use ndarray::{s, Array2, Axis};

use super::model::check_budget;
use super::root::RootColumns;
use super::window::{groups, working_step, Group};
use super::{fill_columns, ChannelSelection, Filler, GapReport, Gaps, MethodUsed};
use super::{RootPath, Window};
use crate::eval::baselines::{LinearInterpolation, NaturalCubicSpline};
use crate::motion::Motion;
use crate::observer::{Observer, Progress, Stage};
use crate::{Error, Idrppo, Result};
use decide::{decide, match_ends, means, write_from, Candidate, Sources};
use simulate::{fit_window, measure_round, simulate};

/// Builder of [`AutoFill`]; [`AutoFillBuilder::build`] checks every value.
#[derive(Debug, Clone)]
pub struct AutoFillBuilder {
    model: Option<Idrppo>,
    simulations: usize,
    seed: u64,
    blend_seconds: f64,
    long_gap_seconds: f64,
    tie_tolerance: f64,
    short_gap_seconds: f64,
    short_gap_simulations: usize,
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
            short_gap_seconds: 0.34,
            short_gap_simulations: 6,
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
    /// When no simulated gap fits, a gap at least this long goes to the model, a shorter
    /// one to the spline (default 0.5 s).
    pub fn long_gap_seconds(mut self, seconds: f64) -> Self {
        self.long_gap_seconds = seconds;
        self
    }
    /// A simpler candidate (linear, spline, blend, model, matched model, in that order)
    /// whose measured error is above the best by at most this share of it (or by at
    /// most the standard error of the paired differences) is taken instead: within the
    /// noise of a few simulated gaps the simpler method is the safer bet (default 0.03).
    pub fn tie_tolerance(mut self, share: f64) -> Self {
        self.tie_tolerance = share;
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
    /// Check the values.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for zero simulations (or short-gap simulations), a
    /// ramp that is not finite and positive, a long- or short-gap length or a tie
    /// tolerance that is not finite and non-negative, and the errors of building
    /// [`AutoFill::default_model`] when no model was given.
    pub fn build(self) -> Result<AutoFill> {
        for (name, v) in
            [("tie_tolerance", self.tie_tolerance), ("short_gap_seconds", self.short_gap_seconds)]
        {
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
        Ok(AutoFill {
            model,
            simulations: self.simulations,
            seed: self.seed,
            blend_seconds: self.blend_seconds,
            long_gap_seconds: self.long_gap_seconds,
            tie_tolerance: self.tie_tolerance,
            short_gap_seconds: self.short_gap_seconds,
            short_gap_simulations: self.short_gap_simulations,
        })
    }
}

/// Settings of [`super::FillMethod::Auto`]: per gap, choose among linear
/// interpolation, the spline, the model, the model with matched ends and a blend of
/// spline and model by self-validation on the take.
///
/// For each real gap of `L` frames, [`AutoFill::simulations`] gaps of `L` frames
/// ([`AutoFill::short_gap_simulations`] for a gap of at most
/// [`AutoFill::short_gap_seconds`]) are placed at seeded, spread-out positions in
/// observed frames of the window the model fits on, with observed context on each side
/// (half the gap's length, at least 0.1 s, from the window's edges and the real gaps).
/// Each round of simulated gaps (at most one per real gap of the window) is hidden
/// together with the real gaps and filled by:
/// - linear interpolation and the natural cubic spline (every moving channel, through
///   the take's observed frames);
/// - the model, fitted on the window exactly as [`super::FillMethod::Model`] does
///   (one fit per round, its root path as the [`Filler`] says);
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
/// ([`AutoFillBuilder::tie_tolerance`]); the model is fitted on the real window only
/// when a gap there needs it. The true values of the real gap are never read.
/// When no simulated gap fits in the window, a gap of at least
/// [`AutoFill::long_gap_seconds`] goes to the model and a shorter one to the spline, and
/// the report says so ([`AutoReport::fallback`]).
#[derive(Debug, Clone, PartialEq)]
pub struct AutoFill {
    pub(crate) model: Idrppo,
    pub(crate) simulations: usize,
    pub(crate) seed: u64,
    pub(crate) blend_seconds: f64,
    pub(crate) long_gap_seconds: f64,
    pub(crate) tie_tolerance: f64,
    pub(crate) short_gap_seconds: f64,
    pub(crate) short_gap_simulations: usize,
}

impl Default for AutoFill {
    fn default() -> Self {
        let b = AutoFillBuilder::default();
        AutoFill {
            model: AutoFill::default_model().unwrap_or_default(),
            simulations: b.simulations,
            seed: b.seed,
            blend_seconds: b.blend_seconds,
            long_gap_seconds: b.long_gap_seconds,
            tie_tolerance: b.tie_tolerance,
            short_gap_seconds: b.short_gap_seconds,
            short_gap_simulations: b.short_gap_simulations,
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
    /// The model candidate.
    pub fn model(&self) -> &Idrppo {
        &self.model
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
    /// Gap length up to which a gap gets [`AutoFill::short_gap_simulations`] (seconds).
    pub fn short_gap_seconds(&self) -> f64 {
        self.short_gap_seconds
    }
    /// Simulated gaps per real short gap.
    pub fn short_gap_simulations(&self) -> usize {
        self.short_gap_simulations
    }
}

/// The unit of [`CandidateErrors`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum AutoMetric {
    /// Mean absolute joint-position error, mm (the motion has a skeleton).
    JointMm,
    /// Mean absolute channel error in units of each channel's standard deviation.
    ScaledChannels,
}

/// The candidates' errors measured on the simulated gaps.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct CandidateErrors {
    /// Linear interpolation.
    pub linear: f64,
    /// Natural cubic spline.
    pub spline: f64,
    /// The model.
    pub model: f64,
    /// The model joined to the observed frames with their position and velocity.
    pub model_ends: f64,
    /// The blend (spline at the ends, model in the middle).
    pub blend: f64,
    /// The unit.
    pub metric: AutoMetric,
}

/// What the auto method measured for one gap.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct AutoReport {
    /// The simulated gaps (input frames), all of the real gap's length.
    pub simulated: Vec<Range<usize>>,
    /// The measured errors (`None` on the fallback).
    pub errors: Option<CandidateErrors>,
    /// True when no simulated gap fitted in the window and the method was chosen by the
    /// gap's length ([`AutoFill::long_gap_seconds`]).
    pub fallback: bool,
    /// Model fits of the window spent on validation (shared by its gaps).
    pub validation_fits: usize,
}

/// What every window shares.
struct Ctx<'a> {
    filler: Filler,
    config: &'a Idrppo,
    auto: &'a AutoFill,
    motion: &'a Motion,
    moving: &'a ChannelSelection,
    /// Observed-only data (gaps hold the frame before), rotations unwrapped.
    free: &'a Array2<f64>,
    /// The real gaps filled by the spline over the whole take.
    spline: Array2<f64>,
    /// The real gaps filled by linear interpolation over the whole take.
    linear: Array2<f64>,
    mask: Vec<bool>,
    /// Per-channel scale of the channel metric (observed standard deviation).
    scale: Vec<f64>,
    /// The ramp of the blend and of the matched ends, input frames.
    ramp: usize,
}

/// Outcome of the auto fill: the channels, the root path, the per-gap reports.
type AutoFilled = (ChannelSelection, Option<RootPath>, Vec<GapReport>);

/// Fill the gaps of `filled` (the observed-only data) by `auto`, window by window.
pub(super) fn fill_auto(
    filler: &Filler,
    auto: &AutoFill,
    motion: &Motion,
    gaps: &Gaps,
    moving: &ChannelSelection,
    filled: &mut Array2<f64>,
    observer: &mut dyn Observer,
) -> Result<AutoFilled> {
    let n = motion.n_frames();
    let mask = gaps.mask();
    let mut spline = filled.clone();
    fill_columns(&mut spline, 0..n, moving.kept(), &mask, &NaturalCubicSpline)?;
    let root = RootColumns::of(motion).map(|r| [r.tx, r.tz]).unwrap_or_default();
    let model_channels = moving.clone().without(&root);
    let step = working_step(motion.fps(), filler.working_fps);
    let groups = groups(gaps, motion.fps(), filler.window, step);
    if model_channels.is_empty() {
        *filled = spline;
        let reports = groups.iter().flat_map(|g| spline_only(motion, g)).collect();
        return Ok((moving.clone(), None, reports));
    }
    check_budget(filler, &groups, motion.fps())?;
    let mut linear = filled.clone();
    fill_columns(&mut linear, 0..n, moving.kept(), &mask, &LinearInterpolation)?;
    let observed: Vec<usize> = (0..n).filter(|&t| !mask[t]).collect();
    let obs = filled.select(Axis(0), &observed);
    let scale = moving.kept().iter().map(|&c| obs.column(c).std(0.0).max(1e-12)).collect();
    let ctx = Ctx {
        filler: Filler { window: Window::Whole, ..filler.clone() },
        config: &auto.model,
        auto,
        motion,
        moving,
        free: filled,
        spline,
        linear,
        mask,
        scale,
        ramp: (auto.blend_seconds * motion.fps()).round() as usize,
    };
    let mut out = ctx.spline.clone();
    let mut reports = Vec::new();
    let mut model_ran = false;
    // Windows are disjoint and a window writes only its gaps' rows: each may start from
    // its own copy of the spline fill (see `parallel`).
    let fit = |i: usize, _: &mut dyn Observer| {
        let mut local = ctx.spline.clone();
        let (r, ran) = fill_window(&ctx, &groups[i], &mut local)?;
        Ok((local.slice_move(s![groups[i].frames.clone(), ..]), r, ran))
    };
    let then =
        |i: usize, (rows, r, ran): (Array2<f64>, Vec<GapReport>, bool), obs: &mut dyn Observer| {
            out.slice_mut(s![groups[i].frames.clone(), ..]).assign(&rows);
            model_ran |= ran;
            let objective = r.iter().find_map(|g| g.objective).unwrap_or(0.0);
            reports.extend(r);
            obs.observe(&Progress {
                stage: Stage::Window { index: i, of: groups.len() },
                iteration: i,
                max_iterations: groups.len(),
                objective,
            });
            Ok(())
        };
    super::parallel::for_each_window(filler.threads, groups.len(), observer, fit, then)?;
    *filled = out;
    if model_ran {
        Ok((model_channels, Some(filler.root_path), reports))
    } else {
        Ok((moving.clone(), None, reports))
    }
}

/// Reports of a window whose gaps the spline fills without validation.
fn spline_only(motion: &Motion, g: &Group) -> Vec<GapReport> {
    g.gaps
        .iter()
        .map(|gap| GapReport {
            gap: gap.clone(),
            method: MethodUsed::Spline,
            window: g.frames.clone(),
            working_fps: motion.fps() / g.step as f64,
            iterations: 0,
            objective: None,
            seconds: 0.0,
            auto: Some(AutoReport {
                simulated: vec![],
                errors: None,
                fallback: true,
                validation_fits: 0,
            }),
        })
        .collect()
}

/// The decision for each real gap of window `g` from the validation rounds: the
/// candidate and its measured errors (`None` on the fallback).
fn decisions(
    ctx: &Ctx,
    g: &Group,
    rounds: &[Vec<(usize, Range<usize>)>],
) -> Result<Vec<(Candidate, Option<CandidateErrors>)>> {
    let mut per_gap = vec![Vec::new(); g.gaps.len()];
    for round in rounds {
        for (k, e) in measure_round(ctx, g, round)? {
            per_gap[k].push(e);
        }
    }
    let metric = if ctx.motion.skeleton().is_some() {
        AutoMetric::JointMm
    } else {
        AutoMetric::ScaledChannels
    };
    let fps = ctx.motion.fps();
    Ok(g.gaps
        .iter()
        .zip(&per_gap)
        .map(|(gap, errors)| {
            if errors.is_empty() {
                let long = gap.len() as f64 / fps >= ctx.auto.long_gap_seconds;
                return (if long { Candidate::Model } else { Candidate::Spline }, None);
            }
            let [linear, spline, blend, model, model_ends] = means(errors);
            let errs = CandidateErrors { linear, spline, model, model_ends, blend, metric };
            (decide(errors, ctx.auto.tie_tolerance), Some(errs))
        })
        .collect())
}

/// One window: validate, decide, fill the real gaps into `out` (whole-take rows).
/// Returns the reports and whether the model filled any gap.
fn fill_window(ctx: &Ctx, g: &Group, out: &mut Array2<f64>) -> Result<(Vec<GapReport>, bool)> {
    let clock = Instant::now();
    let rounds = simulate(ctx, g);
    let decisions = decisions(ctx, g, &rounds)?;
    let needs_model = decisions.iter().any(|(c, _)| c.needs_model());
    let mut fit: Option<(Array2<f64>, Vec<GapReport>)> = None;
    if needs_model {
        let mut work = ctx.free.clone();
        let reports = fit_window(ctx, g, &[], &mut work)?;
        fit = Some((work, reports));
    }
    let model = fit.as_ref().map_or(&ctx.spline, |f| &f.0);
    let mut ends = model.clone();
    for gap in &g.gaps {
        match_ends(&mut ends, gap, ctx.moving.kept(), ctx.ramp);
    }
    let src = Sources { linear: &ctx.linear, spline: &ctx.spline, model, ends: &ends };
    for (gap, (choice, _)) in g.gaps.iter().zip(&decisions) {
        write_from(*choice, gap, ctx.moving.kept(), ctx.ramp, &src, out);
    }
    let seconds = clock.elapsed().as_secs_f64();
    let fps = ctx.motion.fps();
    let reports = g
        .gaps
        .iter()
        .enumerate()
        .map(|(k, gap)| {
            let fitted = fit.as_ref().filter(|_| decisions[k].0.needs_model());
            let fitted = fitted.and_then(|f| f.1.get(k));
            GapReport {
                gap: gap.clone(),
                method: decisions[k].0.used(),
                window: g.frames.clone(),
                working_fps: fps / g.step as f64,
                iterations: fitted.map_or(0, |r| r.iterations),
                objective: fitted.and_then(|r| r.objective),
                seconds,
                auto: Some(AutoReport {
                    simulated: rounds
                        .iter()
                        .flatten()
                        .filter(|s| s.0 == k)
                        .map(|s| s.1.clone())
                        .collect(),
                    errors: decisions[k].1,
                    fallback: decisions[k].1.is_none(),
                    validation_fits: rounds.len(),
                }),
            }
        })
        .collect();
    Ok((reports, needs_model))
}
