//! The auto method: per gap, the take validates its own candidates. Gaps of the real
//! gap's length are simulated in observed frames of the same window, filled by linear
//! interpolation, the spline, the model, the model with matched ends and a blend of
//! spline and model, scored against the frames they hid, and the real gap is filled by
//! the candidate that scored best (or a simpler one within the noise). The sd of the
//! fill is the chosen candidate's error on those simulated gaps ([`sd`]); a gap with no
//! room for its own length that a model candidate fills takes the model's own sd, scaled
//! to the error the same candidate made on the longest shorter gaps that fit.

mod decide;
mod sd;
mod settings;
mod simulate;

use std::ops::Range;
use std::time::Instant;

use ndarray::{s, Array2, Axis};

use super::extra::ExtraFrames;
use super::model::{check_model_budget, whole_frame_extra};
use super::root::RootColumns;
use super::window::{groups, working_step, Group};
use super::{fill_columns, ChannelSelection, Filler, GapReport, Gaps, MethodUsed};
use super::{RootPath, Window};
use crate::eval::baselines::{LinearInterpolation, NaturalCubicSpline};
use crate::motion::Motion;
use crate::observer::{Observer, Progress, Stage};
use crate::{Idrppo, Result};
use decide::{decide, match_ends, means, write_from, Candidate, Sources};
use sd::{calibrate, empirical_sd};
pub use settings::{AutoFill, AutoFillBuilder};
use simulate::{fit_window, gap_rounds, measure_round, simulate, Simulated};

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
    /// The errors of each simulated gap (in [`AutoReport::simulated`] order): the
    /// evidence behind the means, for judging how clear the decision was.
    #[cfg_attr(feature = "serde", serde(default))]
    pub per_simulation: Vec<CandidateErrors>,
    /// True when no simulated gap fitted in the window and the method was chosen by the
    /// gap's length ([`AutoFill::long_gap_seconds`]).
    pub fallback: bool,
    /// Model fits of the window spent on validation (shared by its gaps), each from
    /// [`AutoFill::validation_restarts`] starts.
    pub validation_fits: usize,
    /// On a fallback gap a model candidate filled: the simulated gaps, shorter than the
    /// real one, that calibrated the model's sd (input frames; empty otherwise).
    #[cfg_attr(feature = "serde", serde(default))]
    pub sd_calibration: Vec<Range<usize>>,
    /// The factor the model's sd of that gap was scaled by (`None`: not calibrated, the
    /// model's own sd, or no model sd at all).
    #[cfg_attr(feature = "serde", serde(default))]
    pub sd_scale: Option<f64>,
}

/// What every window shares.
struct Ctx<'a> {
    filler: Filler,
    /// The model of the simulated gaps' fits ([`AutoFill::validation_restarts`] starts).
    config: &'a Idrppo,
    /// The training takes every model fit (real and simulated gaps) learns from.
    extra: Option<ExtraFrames>,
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

/// Outcome of the auto fill: the channels, the root path, the per-gap reports, the sd
/// of every entry ([`crate::fill::Filled::sd`]).
type AutoFilled = (ChannelSelection, Option<RootPath>, Vec<GapReport>, Array2<f64>);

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
        // Nothing was simulated: the sd is not estimated (0).
        return Ok((moving.clone(), None, reports, Array2::zeros(filled.dim())));
    }
    let extra = whole_frame_extra(filler, motion, gaps)?;
    check_model_budget(filler, &auto.model, &groups, motion.fps(), extra.as_ref())?;
    let mut linear = filled.clone();
    fill_columns(&mut linear, 0..n, moving.kept(), &mask, &LinearInterpolation)?;
    let observed: Vec<usize> = (0..n).filter(|&t| !mask[t]).collect();
    let obs = filled.select(Axis(0), &observed);
    let scale = moving.kept().iter().map(|&c| obs.column(c).std(0.0).max(1e-12)).collect();
    let ctx = Ctx {
        filler: Filler { window: Window::Whole, ..filler.clone() },
        config: &auto.validation_model,
        extra,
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
    let mut sd = Array2::zeros(out.dim());
    let mut reports = Vec::new();
    let mut model_ran = false;
    // Windows are disjoint and a window writes only its gaps' rows: each may start from
    // its own copy of the spline fill (see `parallel`).
    let fit = |i: usize, _: &mut dyn Observer| {
        let mut local = ctx.spline.clone();
        let (r, ran, rows_sd) = fill_window(&ctx, &groups[i], &mut local)?;
        Ok((local.slice_move(s![groups[i].frames.clone(), ..]), r, ran, rows_sd))
    };
    let then = |i: usize, (rows, r, ran, rows_sd): WindowOut, obs: &mut dyn Observer| {
        out.slice_mut(s![groups[i].frames.clone(), ..]).assign(&rows);
        sd.slice_mut(s![groups[i].frames.clone(), ..]).assign(&rows_sd);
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
        Ok((model_channels, Some(filler.root_path), reports, sd))
    } else {
        Ok((moving.clone(), None, reports, sd))
    }
}

/// A window's filled rows, reports, whether the model filled a gap, and its rows' sd.
type WindowOut = (Array2<f64>, Vec<GapReport>, bool, Array2<f64>);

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
                per_simulation: vec![],
                fallback: true,
                validation_fits: 0,
                sd_calibration: vec![],
                sd_scale: None,
            }),
        })
        .collect()
}

/// The decision for each real gap of window `g` from the validation rounds: the
/// candidate, its measured errors (`None` on the fallback) and each simulation's, the
/// calibration of a fallback's model sd ([`calibrate`]); and per gap the calibration's
/// simulated gaps.
fn decisions(
    ctx: &Ctx,
    g: &Group,
    rounds: &[Vec<(usize, Range<usize>)>],
) -> Result<(Vec<Decision>, Vec<Ranges>)> {
    let mut per_gap: Vec<Vec<Simulated>> = (0..g.gaps.len()).map(|_| Vec::new()).collect();
    for round in rounds {
        for sim in measure_round(ctx, g, round)? {
            per_gap[sim.gap].push(sim);
        }
    }
    let metric = if ctx.motion.skeleton().is_some() {
        AutoMetric::JointMm
    } else {
        AutoMetric::ScaledChannels
    };
    let fps = ctx.motion.fps();
    let mut out: Vec<Decision> = g
        .gaps
        .iter()
        .zip(&per_gap)
        .map(|(gap, sims)| {
            if sims.is_empty() {
                let long = gap.len() as f64 / fps >= ctx.auto.long_gap_seconds;
                let choice = if long {
                    Candidate::of(ctx.auto.long_gap_fallback)
                } else {
                    Candidate::Spline
                };
                return Decision { choice, errors: None, each: vec![], sd: None, scale: None };
            }
            let errors: Vec<[f64; decide::N]> = sims.iter().map(|s| s.errors).collect();
            let each = errors.iter().map(|e| candidate_errors(e, metric)).collect();
            let errs = candidate_errors(&means(&errors), metric);
            let short = gap.len() as f64 <= ctx.auto.short_gap_seconds * fps;
            let tolerance =
                if short { ctx.auto.short_gap_tie_tolerance } else { ctx.auto.tie_tolerance };
            let choice = decide(&errors, tolerance);
            let chosen = Candidate::ALL.iter().position(|&c| c == choice);
            let sd = chosen.and_then(|c| {
                empirical_sd(&sims.iter().map(|s| &s.residuals[c]).collect::<Vec<_>>())
            });
            Decision { choice, errors: Some(errs), each, sd, scale: None }
        })
        .collect();
    let fallbacks: Vec<_> = out.iter().map(|d| d.errors.is_none().then_some(d.choice)).collect();
    let mut calibration = Vec::with_capacity(out.len());
    for (d, c) in out.iter_mut().zip(calibrate(ctx, g, &fallbacks)) {
        d.scale = c.factor;
        calibration.push(c.simulated);
    }
    Ok((out, calibration))
}

/// Simulated gaps (input frames).
type Ranges = Vec<Range<usize>>;

/// A gap's decision and what backs it.
struct Decision {
    /// The candidate that fills the gap.
    choice: Candidate,
    /// The mean errors on the simulated gaps (`None` on the fallback).
    errors: Option<CandidateErrors>,
    /// Each simulated gap's errors.
    each: Vec<CandidateErrors>,
    /// The chosen candidate's empirical sd of the gap's frames (gap frames x kept
    /// channels; `None` on the fallback).
    sd: Option<Array2<f64>>,
    /// The factor of the model's sd on a fallback gap ([`sd::calibration_factor`]).
    scale: Option<f64>,
}

/// The errors in [`Candidate::ALL`] order as [`CandidateErrors`].
fn candidate_errors(e: &[f64; decide::N], metric: AutoMetric) -> CandidateErrors {
    let [linear, spline, blend, model, model_ends] = *e;
    CandidateErrors { linear, spline, model, model_ends, blend, metric }
}

/// One window: validate, decide, fill the real gaps into `out` (whole-take rows).
/// Returns the reports, whether the model filled any gap, and the sd of the window's
/// rows ([`gap_sd`]).
fn fill_window(
    ctx: &Ctx,
    g: &Group,
    out: &mut Array2<f64>,
) -> Result<(Vec<GapReport>, bool, Array2<f64>)> {
    let clock = Instant::now();
    let rounds = simulate(ctx, g);
    let (decisions, calibration) = decisions(ctx, g, &rounds)?;
    let needs_model = decisions.iter().any(|d| d.choice.needs_model());
    let mut fit: Option<WindowFit> = None;
    if needs_model {
        let mut work = ctx.free.clone();
        let (reports, sd) = fit_window(ctx, &ctx.auto.final_model, g, &[], &mut work)?;
        fit = Some((work, reports, sd));
    }
    let model = fit.as_ref().map_or(&ctx.spline, |f| &f.0);
    let mut ends = model.clone();
    for gap in &g.gaps {
        match_ends(&mut ends, gap, ctx.moving.kept(), ctx.ramp);
    }
    let src = Sources { linear: &ctx.linear, spline: &ctx.spline, model, ends: &ends };
    for (gap, d) in g.gaps.iter().zip(&decisions) {
        write_from(d.choice, gap, ctx.moving.kept(), ctx.ramp, &src, out);
    }
    let model_sd = fit.as_ref().and_then(|f| f.2.as_ref());
    let sd = gap_sd(ctx, g, &decisions, model_sd);
    let seconds = clock.elapsed().as_secs_f64();
    let fps = ctx.motion.fps();
    let reports = g
        .gaps
        .iter()
        .enumerate()
        .map(|(k, gap)| {
            let d = &decisions[k];
            let fitted = fit.as_ref().filter(|_| d.choice.needs_model());
            let fitted = fitted.and_then(|f| f.1.get(k));
            GapReport {
                gap: gap.clone(),
                method: d.choice.used(),
                window: g.frames.clone(),
                working_fps: fps / g.step as f64,
                iterations: fitted.map_or(0, |r| r.iterations),
                objective: fitted.and_then(|r| r.objective),
                seconds,
                auto: Some(AutoReport {
                    simulated: gap_rounds(&rounds, k),
                    errors: d.errors,
                    per_simulation: d.each.clone(),
                    fallback: d.errors.is_none(),
                    validation_fits: rounds.len(),
                    sd_calibration: calibration[k].clone(),
                    sd_scale: d.scale,
                }),
            }
        })
        .collect();
    Ok((reports, needs_model, sd))
}

/// The window's model fit: the filled take, the real gaps' reports, the model's sd of
/// the window's rows.
type WindowFit = (Array2<f64>, Vec<GapReport>, Option<Array2<f64>>);

/// The sd of window `g`'s rows (window rows x all channels): in a gap with simulations
/// the chosen candidate's empirical sd ([`empirical_sd`]); in a gap without (the
/// fallback) filled by a model candidate, the window's model fit's own sd `model_sd`
/// (its window rows; 0 on the root's horizontal path) times the gap's calibration factor
/// (none when it could not be measured); 0 (not estimated) elsewhere:
/// observed frames, constant channels, and a fallback gap the spline filled.
fn gap_sd(
    ctx: &Ctx,
    g: &Group,
    decisions: &[Decision],
    model_sd: Option<&Array2<f64>>,
) -> Array2<f64> {
    let a = g.frames.start;
    let mut sd = Array2::zeros((g.frames.len(), ctx.free.ncols()));
    let kept = ctx.moving.kept();
    for (gap, d) in g.gaps.iter().zip(decisions) {
        let rows = gap.start - a..gap.end - a;
        if let Some(e) = &d.sd {
            for (i, t) in rows.enumerate() {
                for (k, &c) in kept.iter().enumerate() {
                    sd[[t, c]] = e[[i, k]];
                }
            }
        } else if let Some(m) = model_sd.filter(|_| d.choice.needs_model()) {
            let scale = d.scale.unwrap_or(1.0);
            sd.slice_mut(s![rows.clone(), ..]).assign(&(&m.slice(s![rows, ..]) * scale));
        }
    }
    sd
}
