//! The auto method's self-validation: simulated gaps placed in observed frames of a
//! window, filled by every candidate and scored against the frames they hid.

use std::ops::Range;

use ndarray::{s, Array2};

use super::decide::{match_ends, write_from, Candidate, Sources, N};
use super::Ctx;
use crate::eval::baselines::{LinearInterpolation, NaturalCubicSpline};
use crate::eval::metrics::per_frame_joint_error;
use crate::fill::model::fill_model;
use crate::fill::window::Group;
use crate::fill::{fill_columns, GapReport, Gaps};
use crate::motion::fk::joint_positions_mm;
use crate::motion::generate::SplitMix64;
use crate::observer::Silent;
use crate::{Idrppo, Result};

/// The model `config` fitted on window `g` with the real gaps and `extra` (simulated) gaps
/// hidden; `work` holds the observed-only data of the take with `extra` held too and
/// gets the model's fill in the window's rows. Returns the per-gap reports of the real
/// gaps (in `g.gaps` order) and the model's own sd of the window's rows
/// ([`crate::fill::Filled::sd`] of a model fill).
pub(super) fn fit_window(
    ctx: &Ctx,
    config: &Idrppo,
    g: &Group,
    extra: &[Range<usize>],
    work: &mut Array2<f64>,
) -> Result<(Vec<GapReport>, Option<Array2<f64>>)> {
    let a = g.frames.start;
    let rel: Vec<Range<usize>> =
        g.gaps.iter().chain(extra).map(|r| r.start - a..r.end - a).collect();
    let sub_gaps = Gaps::new(g.frames.len(), &rel)?;
    let slice = ctx.motion.frames(a, g.frames.end)?;
    let mut sub = work.slice(s![a..g.frames.end, ..]).to_owned();
    let (_, _, reports, sd) = fill_model(
        &ctx.filler,
        (config, ctx.extra.as_ref()),
        &slice,
        &sub_gaps,
        ctx.moving,
        &mut sub,
        &mut Silent,
    )?;
    work.slice_mut(s![a..g.frames.end, ..]).assign(&sub);
    let real: Vec<GapReport> = reports
        .into_iter()
        .filter(|r| g.gaps.iter().any(|gap| gap.start == r.gap.start + a))
        .collect();
    Ok((real, sd))
}

/// Seeded positions of the simulated gaps of window `g`: rounds of (real gap index,
/// frames), each round one model fit. A real gap takes part in
/// [`super::AutoFill::simulations`] rounds, or [`super::AutoFill::short_gap_simulations`]
/// for a gap no longer than [`super::AutoFill::short_gap_seconds`], with one simulated
/// gap each where one fits. (Several simulated gaps per round were tried: hiding that
/// much more of a 3-4 s take weakened the model in validation and sent gaps it wins to
/// the spline.) A simulated gap of `L` frames keeps max(L / 2, 0.1 s, 2 working frames)
/// observed frames from the window's edges, the real gaps and the round's other
/// simulated gaps, so both the spline and the model have context on each side, as at
/// the real gap (L / 4 let 30-frame gaps validate in short takes, on a model weakened
/// by two such gaps, and lost decisions the model should win). Where it goes among the
/// free positions: [`draw_rounds`] (round `j` from the `j`-th share of the free
/// positions, the default), or [`place_rounds`] with [`super::AutoFill::match_context`].
pub(super) fn simulate(ctx: &Ctx, g: &Group) -> Vec<Vec<(usize, Range<usize>)>> {
    let fps = ctx.motion.fps();
    let count = |len: usize| {
        if len as f64 <= ctx.auto.short_gap_seconds * fps {
            ctx.auto.short_gap_simulations
        } else {
            ctx.auto.simulations
        }
    };
    let plan: Vec<_> = g.gaps.iter().map(|gap| Some((gap.len(), count(gap.len())))).collect();
    let mut rng =
        SplitMix64::new(ctx.auto.seed ^ (g.frames.start as u64).wrapping_mul(0x9E37_79B9));
    if ctx.auto.match_context {
        place_rounds(g, base_margin(ctx, g), &plan, &mut rng)
    } else {
        draw_rounds(g, base_margin(ctx, g), &plan, &mut rng)
    }
}

/// Seeds the calibration's draws apart from the validation's (any fixed odd constant).
const CALIBRATION_SALT: u64 = 0xCA1B_5D00_0000_0001;

/// Seeded positions of the calibration gaps of window `g` ([`super::sd::calibration_factor`]):
/// for each real gap with `fallback[i]` set (no simulated gap of its own length fits),
/// [`super::AutoFill::simulations`] simulated gaps of the longest length shorter than it
/// that has a free position under [`simulate`]'s margins (at least two working frames;
/// none when even that does not fit), drawn by [`draw_rounds`] (the spread placement,
/// whatever `match_context`), as rounds of one model
/// fit each; a round drawn twice (few free positions) is kept once, since its fit would
/// repeat exactly.
pub(super) fn calibration_rounds(
    ctx: &Ctx,
    g: &Group,
    fallback: &[bool],
) -> Vec<Vec<(usize, Range<usize>)>> {
    let base = base_margin(ctx, g);
    let shortest = (2 * g.step).max(2);
    let plan: Vec<_> = g
        .gaps
        .iter()
        .zip(fallback)
        .map(|(gap, &f)| {
            if !f {
                return None;
            }
            let fits = |&len: &usize| !free_starts(g, len, base.max(len / 2), &g.gaps).is_empty();
            (shortest..gap.len()).rev().find(fits).map(|len| (len, ctx.auto.simulations))
        })
        .collect();
    let mut rng = SplitMix64::new(
        ctx.auto.seed ^ CALIBRATION_SALT ^ (g.frames.start as u64).wrapping_mul(0x9E37_79B9),
    );
    let mut rounds: Vec<Vec<(usize, Range<usize>)>> = Vec::new();
    for round in draw_rounds(g, base, &plan, &mut rng) {
        if !rounds.contains(&round) {
            rounds.push(round);
        }
    }
    rounds
}

/// The least observed frames a simulated gap keeps from the window's edges and from
/// other gaps, whatever its length: 0.1 s and two working frames.
fn base_margin(ctx: &Ctx, g: &Group) -> usize {
    (2 * g.step).max((0.1 * ctx.motion.fps()).ceil() as usize).max(2)
}

/// One simulated gap to place: real gap `i`'s, of `len` frames, in round `j` of its `k`,
/// with its `free` starts (the margins of [`build_rounds`]), the ranges already hidden in
/// the round (`blocked`: the real gaps, the round's earlier simulated gaps) and the
/// earlier rounds.
struct Slot<'a> {
    i: usize,
    len: usize,
    k: usize,
    j: usize,
    free: Vec<usize>,
    blocked: &'a [Range<usize>],
    rounds: &'a [Vec<(usize, Range<usize>)>],
}

/// Rounds of simulated gaps in window `g`, the skeleton of both placements: `plan[i]` is
/// real gap `i`'s (length, number of rounds), `None` for none; in round `j` every gap with
/// more rounds gets one simulated gap at the start `pick` chooses among its free starts
/// (margin max(`base`, length / 2) from the window's edges, the real gaps and the round's
/// earlier simulated gaps), none where it returns `None`.
fn build_rounds(
    g: &Group,
    base: usize,
    plan: &[Option<(usize, usize)>],
    mut pick: impl FnMut(Slot<'_>) -> Option<usize>,
) -> Vec<Vec<(usize, Range<usize>)>> {
    let total = plan.iter().flatten().map(|p| p.1).max().unwrap_or(0);
    let mut rounds: Vec<Vec<(usize, Range<usize>)>> = Vec::new();
    for j in 0..total {
        let mut round: Vec<(usize, Range<usize>)> = Vec::new();
        for (i, p) in plan.iter().enumerate() {
            let Some((len, k)) = *p else { continue };
            if j >= k {
                continue;
            }
            let blocked: Vec<Range<usize>> =
                g.gaps.iter().cloned().chain(round.iter().map(|r| r.1.clone())).collect();
            let free = free_starts(g, len, base.max(len / 2), &blocked);
            let slot = Slot { i, len, k, j, free, blocked: &blocked, rounds: &rounds };
            if let Some(s) = pick(slot) {
                round.push((i, s..s + len));
            }
        }
        if !round.is_empty() {
            rounds.push(round);
        }
    }
    rounds
}

/// The spread placement (the default): round `j` draws from the `j`-th share of the free
/// starts.
fn draw_rounds(
    g: &Group,
    base: usize,
    plan: &[Option<(usize, usize)>],
    rng: &mut SplitMix64,
) -> Vec<Vec<(usize, Range<usize>)>> {
    build_rounds(g, base, plan, |slot| {
        let free = &slot.free;
        if free.is_empty() {
            return None;
        }
        let share = free.len() as f64 / slot.k as f64;
        let from = ((slot.j as f64 * share).floor() as usize).min(free.len() - 1);
        let to = (((slot.j + 1) as f64 * share).floor() as usize).clamp(from + 1, free.len());
        Some(free[from + (rng.next_u64() as usize) % (to - from)])
    })
}

/// The matched-context placement ([`super::AutoFill::match_context`]): among the free
/// starts never used by the gap's earlier rounds, those whose observed context
/// ([`context`]) is nearest the real gap's (the sum of both sides' differences), then
/// those not overlapping its earlier simulated gaps; one drawn among the ties. With fewer
/// free starts than rounds a gap gets fewer simulated gaps. Why, and what it measured:
/// `docs/model.md` 2.1.2.
fn place_rounds(
    g: &Group,
    base: usize,
    plan: &[Option<(usize, usize)>],
    rng: &mut SplitMix64,
) -> Vec<Vec<(usize, Range<usize>)>> {
    build_rounds(g, base, plan, |slot| {
        let len = slot.len;
        let earlier = gap_rounds(slot.rounds, slot.i);
        let target = context(g, &g.gaps[slot.i], &g.gaps, len);
        let key = |&s: &usize| {
            let c = context(g, &(s..s + len), slot.blocked, len);
            let mismatch = c[0].abs_diff(target[0]) + c[1].abs_diff(target[1]);
            let overlaps = earlier.iter().any(|e| s < e.end && e.start < s + len);
            (mismatch, overlaps)
        };
        let free: Vec<usize> =
            slot.free.iter().copied().filter(|s| earlier.iter().all(|e| e.start != *s)).collect();
        let best = free.iter().map(key).min()?;
        let ties: Vec<usize> = free.into_iter().filter(|s| key(s) == best).collect();
        Some(ties[(rng.next_u64() % ties.len() as u64) as usize])
    })
}

/// The observed context of `r` in window `g`: the frames from it to the nearest
/// `blocked` range (ranges overlapping `r`, itself included, are ignored) or window
/// edge on each side, each at most `cap`, the shorter side first.
fn context(g: &Group, r: &Range<usize>, blocked: &[Range<usize>], cap: usize) -> [usize; 2] {
    let left = blocked.iter().filter(|b| b.end <= r.start).map(|b| b.end).max();
    let right = blocked.iter().filter(|b| b.start >= r.end).map(|b| b.start).min();
    let before = (r.start - left.unwrap_or(g.frames.start).max(g.frames.start)).min(cap);
    let after = (right.unwrap_or(g.frames.end).min(g.frames.end) - r.end).min(cap);
    [before.min(after), before.max(after)]
}

/// The starts of a gap of `len` frames in window `g` that keep `margin` frames from the
/// window's edges and from every `blocked` range.
fn free_starts(g: &Group, len: usize, margin: usize, blocked: &[Range<usize>]) -> Vec<usize> {
    let lo = g.frames.start + margin;
    let hi = g.frames.end.saturating_sub(margin + len);
    (lo..=hi.max(lo))
        .filter(|&s| s + len + margin <= g.frames.end)
        .filter(|&s| blocked.iter().all(|b| s + len + margin <= b.start || s >= b.end + margin))
        .collect()
}

/// The simulated gaps of real gap `k` in `rounds`, in round order.
pub(super) fn gap_rounds(rounds: &[Vec<(usize, Range<usize>)>], k: usize) -> Vec<Range<usize>> {
    rounds.iter().flatten().filter(|s| s.0 == k).map(|s| s.1.clone()).collect()
}

/// What one simulated gap measured.
pub(super) struct Simulated {
    /// The index of its real gap in the window.
    pub gap: usize,
    /// The mean error per frame of each candidate (in [`Candidate::ALL`] order).
    pub errors: [f64; N],
    /// Each candidate's fill minus the hidden truth (frames x [`Ctx::moving`]'s kept
    /// channels, channel units; in [`Candidate::ALL`] order): the evidence of the sd.
    pub residuals: Vec<Array2<f64>>,
    /// The model fit's own sd of the simulated gap ([`crate::fill::Filled::sd`] of a
    /// model fill; frames x kept channels, as `residuals`), `None` when the fit gave none.
    pub model_sd: Option<Array2<f64>>,
}

/// One validation round: hide its simulated gaps, fill them by every candidate and
/// score them: per simulated gap, what it measured.
pub(super) fn measure_round(
    ctx: &Ctx,
    g: &Group,
    round: &[(usize, Range<usize>)],
) -> Result<Vec<Simulated>> {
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
    let kept = ctx.moving.kept();
    let mut spline = work.clone();
    fill_columns(&mut spline, 0..n, kept, &mask, &NaturalCubicSpline)?;
    let mut linear = work.clone();
    fill_columns(&mut linear, 0..n, kept, &mask, &LinearInterpolation)?;
    let mut model = work;
    let (_, window_sd) = fit_window(ctx, ctx.config, g, &sims, &mut model)?;
    let mut ends = model.clone();
    for r in &sims {
        match_ends(&mut ends, r, kept, ctx.ramp);
    }
    let src = Sources { linear: &linear, spline: &spline, model: &model, ends: &ends };
    let mut per_frame = Vec::with_capacity(N);
    let mut residuals = vec![Vec::with_capacity(N); sims.len()];
    for choice in Candidate::ALL {
        let mut cand = ctx.free.clone();
        for r in &sims {
            write_from(choice, r, kept, ctx.ramp, &src, &mut cand);
        }
        per_frame.push(frame_errors(ctx, g, &cand)?);
        for (res, r) in residuals.iter_mut().zip(&sims) {
            res.push(Array2::from_shape_fn((r.len(), kept.len()), |(i, k)| {
                cand[[r.start + i, kept[k]]] - ctx.free[[r.start + i, kept[k]]]
            }));
        }
    }
    let a = g.frames.start;
    Ok(round
        .iter()
        .zip(residuals)
        .map(|((k, r), residuals)| {
            let errors = std::array::from_fn(|c| {
                r.clone().map(|t| per_frame[c][t - a]).sum::<f64>() / r.len().max(1) as f64
            });
            let model_sd = window_sd.as_ref().map(|sd| {
                Array2::from_shape_fn((r.len(), kept.len()), |(i, k)| {
                    sd[[r.start - a + i, kept[k]]]
                })
            });
            Simulated { gap: *k, errors, residuals, model_sd }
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
