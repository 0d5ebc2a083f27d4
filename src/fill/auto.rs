//! The auto method: per gap, the take validates its own candidates. Gaps of the real
//! gap's length are simulated in observed frames of the same window, filled by the
//! spline, the model and a blend of the two, scored against the frames they hid, and
//! the real gap is filled by the candidate that scored best.

use std::ops::Range;
use std::time::Instant;

use ndarray::{s, Array2, Axis};

use super::model::{check_budget, fill_model};
use super::root::RootColumns;
use super::window::{groups, working_step, Group};
use super::{fill_columns, ChannelSelection, Filler, GapReport, Gaps, MethodUsed};
use super::{RootPath, Window};
use crate::eval::baselines::NaturalCubicSpline;
use crate::eval::metrics::per_frame_joint_error;
use crate::motion::fk::joint_positions_mm;
use crate::motion::generate::SplitMix64;
use crate::motion::Motion;
use crate::observer::{Observer, Progress, Silent, Stage};
use crate::{Error, Idrppo, Result};

/// Builder of [`AutoFill`]; [`AutoFillBuilder::build`] checks every value.
#[derive(Debug, Clone)]
pub struct AutoFillBuilder {
    model: Option<Idrppo>,
    simulations: usize,
    seed: u64,
    blend_seconds: f64,
    long_gap_seconds: f64,
}

impl Default for AutoFillBuilder {
    fn default() -> Self {
        AutoFillBuilder {
            model: None,
            simulations: 3,
            seed: 2026,
            blend_seconds: 0.2,
            long_gap_seconds: 0.5,
        }
    }
}

impl AutoFillBuilder {
    /// The model candidate (default [`Idrppo::improved`]).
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
    /// Check the values.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for zero simulations or a ramp or long-gap length
    /// that is not finite and positive (non-negative for the long-gap length), and the
    /// errors of building [`Idrppo::improved`] when no model was given.
    pub fn build(self) -> Result<AutoFill> {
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
            None => Idrppo::improved().build()?,
        };
        Ok(AutoFill {
            model,
            simulations: self.simulations,
            seed: self.seed,
            blend_seconds: self.blend_seconds,
            long_gap_seconds: self.long_gap_seconds,
        })
    }
}

/// Settings of [`super::FillMethod::Auto`]: per gap, choose among the spline, the model
/// and their blend by self-validation on the take.
///
/// For each real gap of `L` frames, [`AutoFill::simulations`] gaps of `L` frames are
/// placed at seeded, spread-out positions in observed frames of the window the model
/// fits on, with observed context on each side (half the gap's length, at least 0.1 s,
/// from the window's edges and the real gaps). Each round
/// of simulated gaps (one per real gap of the window) is hidden together with the real
/// gaps and filled by:
/// - the natural cubic spline (every moving channel, through the take's observed frames);
/// - the model, fitted on the window exactly as [`super::FillMethod::Model`] does
///   (one fit per round, its root path as the [`Filler`] says);
/// - the blend: spline + w (model - spline), with `w = smoothstep(min(d / r, 1))`, `d`
///   the frames to the nearest observed frame and `r` the ramp
///   ([`AutoFill::blend_seconds`]): the spline where it is reliable, next to the
///   observed frames, the model in the middle.
///
/// Each candidate is scored by its mean absolute joint-position error (mm, forward
/// kinematics of the skeleton, root included) over the hidden frames (without a
/// skeleton: the mean absolute channel error, each channel divided by its standard
/// deviation over the observed frames). The real gap takes the candidate with the lowest
/// score (ties: spline, then blend, then model); the model is fitted on the real window
/// only when a gap there needs it. The true values of the real gap are never read.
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
}

impl Default for AutoFill {
    fn default() -> Self {
        AutoFill {
            model: Idrppo::improved().build().unwrap_or_default(),
            simulations: 3,
            seed: 2026,
            blend_seconds: 0.2,
            long_gap_seconds: 0.5,
        }
    }
}

impl AutoFill {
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
    /// Natural cubic spline.
    pub spline: f64,
    /// The model.
    pub model: f64,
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

/// The three candidates, in the order ties are broken.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Candidate {
    Spline,
    Blend,
    Model,
}

impl Candidate {
    const ALL: [Candidate; 3] = [Candidate::Spline, Candidate::Blend, Candidate::Model];
    fn used(self) -> MethodUsed {
        match self {
            Candidate::Spline => MethodUsed::Spline,
            Candidate::Blend => MethodUsed::Blend,
            Candidate::Model => MethodUsed::Model,
        }
    }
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
    mask: Vec<bool>,
    /// Per-channel scale of the channel metric (observed standard deviation).
    scale: Vec<f64>,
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
        mask,
        scale,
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

/// One window: validate, decide, fill the real gaps into `out` (whole-take rows).
/// Returns the reports and whether the model filled any gap.
fn fill_window(ctx: &Ctx, g: &Group, out: &mut Array2<f64>) -> Result<(Vec<GapReport>, bool)> {
    let clock = Instant::now();
    let rounds = simulate(ctx, g);
    let mut sums = vec![([0.0; 3], 0usize); g.gaps.len()];
    for round in &rounds {
        for (k, e, frames) in measure_round(ctx, g, round)? {
            (0..3).for_each(|c| sums[k].0[c] += e[c]);
            sums[k].1 += frames;
        }
    }
    let fps = ctx.motion.fps();
    let metric = if ctx.motion.skeleton().is_some() {
        AutoMetric::JointMm
    } else {
        AutoMetric::ScaledChannels
    };
    let decisions: Vec<(Candidate, Option<CandidateErrors>)> = g
        .gaps
        .iter()
        .zip(&sums)
        .map(|(gap, (e, frames))| match *frames {
            0 if gap.len() as f64 / fps >= ctx.auto.long_gap_seconds => (Candidate::Model, None),
            0 => (Candidate::Spline, None),
            f => {
                let [spline, blend, model] = e.map(|v| v / f as f64);
                let errors = CandidateErrors { spline, model, blend, metric };
                (best([spline, blend, model]), Some(errors))
            }
        })
        .collect();
    let needs_model = decisions.iter().any(|(c, _)| *c != Candidate::Spline);
    let mut fit: Option<(Array2<f64>, Vec<GapReport>)> = None;
    if needs_model {
        let mut work = ctx.free.clone();
        let reports = fit_window(ctx, g, &[], &mut work)?;
        fit = Some((work, reports));
    }
    for (gap, (choice, _)) in g.gaps.iter().zip(&decisions) {
        let model = fit.as_ref().map_or(&ctx.spline, |f| &f.0);
        write_from(ctx, *choice, gap, &ctx.spline, model, out);
    }
    let seconds = clock.elapsed().as_secs_f64();
    let reports = g
        .gaps
        .iter()
        .enumerate()
        .map(|(k, gap)| {
            let fitted = fit.as_ref().filter(|_| decisions[k].0 != Candidate::Spline);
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

/// The candidate with the lowest error (ties: the earlier of spline, blend, model).
fn best(errors: [f64; 3]) -> Candidate {
    let mut k = 0;
    for i in 1..3 {
        if errors[i] < errors[k] {
            k = i;
        }
    }
    Candidate::ALL[k]
}

/// The blend's weight of the model at frame `t` of `gap` with a ramp of `ramp` frames.
fn blend_weight(gap: &Range<usize>, t: usize, ramp: usize) -> f64 {
    let d = (t + 1 - gap.start).min(gap.end - t) as f64;
    let x = (d / ramp.max(1) as f64).min(1.0);
    x * x * (3.0 - 2.0 * x)
}

/// Write the `choice` fill of `gap` into `out` from the spline's and the model's data,
/// every moving channel.
fn write_from(
    ctx: &Ctx,
    choice: Candidate,
    gap: &Range<usize>,
    spline: &Array2<f64>,
    model: &Array2<f64>,
    out: &mut Array2<f64>,
) {
    let ramp = (ctx.auto.blend_seconds * ctx.motion.fps()).round() as usize;
    for t in gap.clone() {
        let w = match choice {
            Candidate::Spline => 0.0,
            Candidate::Model => 1.0,
            Candidate::Blend => blend_weight(gap, t, ramp),
        };
        for &c in ctx.moving.kept() {
            out[[t, c]] = spline[[t, c]] + w * (model[[t, c]] - spline[[t, c]]);
        }
    }
}

/// The model fitted on window `g` with the real gaps and `extra` (simulated) gaps
/// hidden; `work` holds the observed-only data of the take with `extra` held too and
/// gets the model's fill in the window's rows. Returns the per-gap reports of the real
/// gaps (in `g.gaps` order).
fn fit_window(
    ctx: &Ctx,
    g: &Group,
    extra: &[Range<usize>],
    work: &mut Array2<f64>,
) -> Result<Vec<GapReport>> {
    let a = g.frames.start;
    let rel: Vec<Range<usize>> =
        g.gaps.iter().chain(extra).map(|r| r.start - a..r.end - a).collect();
    let sub_gaps = Gaps::new(g.frames.len(), &rel)?;
    let slice = ctx.motion.frames(a, g.frames.end)?;
    let mut sub = work.slice(s![a..g.frames.end, ..]).to_owned();
    let (_, _, reports) =
        fill_model(&ctx.filler, ctx.config, &slice, &sub_gaps, ctx.moving, &mut sub, &mut Silent)?;
    work.slice_mut(s![a..g.frames.end, ..]).assign(&sub);
    let real: Vec<GapReport> = reports
        .into_iter()
        .filter(|r| g.gaps.iter().any(|gap| gap.start == r.gap.start + a))
        .collect();
    Ok(real)
}

/// Seeded positions of the simulated gaps of window `g`: rounds of (real gap index,
/// frames), one simulated gap per real gap and round where one fits, spread over the
/// window's free positions (round `j` draws from the `j`-th share of them). A simulated
/// gap of `L` frames keeps max(L / 2, 0.1 s, 2 working frames) observed frames from the
/// window's edges, the real gaps and the round's other simulated gaps, so both the
/// spline and the model have context on each side, as at the real gap.
fn simulate(ctx: &Ctx, g: &Group) -> Vec<Vec<(usize, Range<usize>)>> {
    let fps = ctx.motion.fps();
    let base = (2 * g.step).max((0.1 * fps).ceil() as usize).max(2);
    let k = ctx.auto.simulations;
    let mut rng =
        SplitMix64::new(ctx.auto.seed ^ (g.frames.start as u64).wrapping_mul(0x9E37_79B9));
    let mut rounds = Vec::new();
    for j in 0..k {
        let mut round: Vec<(usize, Range<usize>)> = Vec::new();
        for (i, gap) in g.gaps.iter().enumerate() {
            let len = gap.len();
            let margin = base.max(len / 2);
            let blocked: Vec<Range<usize>> =
                g.gaps.iter().cloned().chain(round.iter().map(|r| r.1.clone())).collect();
            let lo = g.frames.start + margin;
            let hi = g.frames.end.saturating_sub(margin + len);
            let free: Vec<usize> = (lo..=hi.max(lo))
                .filter(|&s| s + len + margin <= g.frames.end)
                .filter(|&s| {
                    blocked.iter().all(|b| s + len + margin <= b.start || s >= b.end + margin)
                })
                .collect();
            if free.is_empty() {
                continue;
            }
            let share = free.len() as f64 / k as f64;
            let from = (j as f64 * share).floor() as usize;
            let to = (((j + 1) as f64 * share).floor() as usize).clamp(from + 1, free.len());
            let s = free[from + (rng.next_u64() as usize) % (to - from)];
            round.push((i, s..s + len));
        }
        if !round.is_empty() {
            rounds.push(round);
        }
    }
    rounds
}

/// One validation round: hide its simulated gaps, fill them by the three candidates and
/// score them. Returns (real gap index, summed per-frame errors of spline, blend, model,
/// frames scored).
fn measure_round(
    ctx: &Ctx,
    g: &Group,
    round: &[(usize, Range<usize>)],
) -> Result<Vec<(usize, [f64; 3], usize)>> {
    let n = ctx.motion.n_frames();
    let sims: Vec<Range<usize>> = round.iter().map(|r| r.1.clone()).collect();
    let mut work = ctx.free.clone();
    let mut mask = ctx.mask.clone();
    for r in &sims {
        let before = work.row(r.start - 1).to_owned();
        for t in r.clone() {
            work.row_mut(t).assign(&before);
            mask[t] = true;
        }
    }
    let mut spline = work.clone();
    fill_columns(&mut spline, 0..n, ctx.moving.kept(), &mask, &NaturalCubicSpline)?;
    let mut model = work;
    fit_window(ctx, g, &sims, &mut model)?;
    let mut per_frame = Vec::with_capacity(3);
    for choice in Candidate::ALL {
        let mut cand = ctx.free.clone();
        for r in &sims {
            write_from(ctx, choice, r, &spline, &model, &mut cand);
        }
        per_frame.push(frame_errors(ctx, g, &cand)?);
    }
    let a = g.frames.start;
    Ok(round
        .iter()
        .map(|(k, r)| {
            let e = [0, 1, 2].map(|c| r.clone().map(|t| per_frame[c][t - a]).sum::<f64>());
            (*k, e, r.len())
        })
        .collect())
}

/// Per-frame error of `cand` against the observed data over the window's rows (only
/// the hidden frames differ).
fn frame_errors(ctx: &Ctx, g: &Group, cand: &Array2<f64>) -> Result<Vec<f64>> {
    let rows = s![g.frames.start..g.frames.end, ..];
    if ctx.motion.skeleton().is_some() {
        let pred = joint_positions_mm(&ctx.motion.with_data(cand.slice(rows).to_owned())?)?;
        let truth = joint_positions_mm(&ctx.motion.with_data(ctx.free.slice(rows).to_owned())?)?;
        Ok(per_frame_joint_error(pred.view(), truth.view())?.to_vec())
    } else {
        let kept = ctx.moving.kept();
        Ok(g.frames
            .clone()
            .map(|t| {
                let s: f64 = kept
                    .iter()
                    .zip(&ctx.scale)
                    .map(|(&c, sc)| (cand[[t, c]] - ctx.free[[t, c]]).abs() / sc)
                    .sum();
                s / kept.len() as f64
            })
            .collect())
    }
}
