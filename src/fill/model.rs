//! The model method: one fit per window at the working rate, the root path, and the
//! way back to the input rate.

use std::time::Instant;

use ndarray::{concatenate, s, Array2, Axis};

use super::extra::ExtraFrames;
use super::parallel::for_each_window;
use super::partial::spread_sd;
use super::root::{heading_velocity, integrate_gaps, RootColumns, RootPath};
use super::uncertainty::{latent_spread, loo_scale};
use super::window::{groups, working_step, Group};
use super::{fill_columns, ChannelSelection, Filler, GapReport, Gaps, MethodUsed};
use crate::eval::baselines::NaturalCubicSpline;
use crate::gidrm::{Approximation, GidrmModel};
use crate::motion::Motion;
use crate::observer::{Observer, Progress, Stage};
use crate::{Error, Idrppo, Result, TrainingSet};

/// What one window's fit returns: the completed matrix, the predictive sd of every entry
/// (0 on observed frames), the optimiser iterations and the final objective.
struct WindowFit {
    completed: Array2<f64>,
    sd: Array2<f64>,
    iterations: usize,
    objective: f64,
}

/// The one call into the IDRPPO pipeline for filling, and the sd of each missing frame's
/// entries: f_1's variance at the frame's latent point at its leave-one-out level, plus
/// the spread of the latent bridge through the gap (`docs/model.md` 2.1). `y` holds the
/// window's working frames, then (from `starts[1]` on, when given) the training takes'
/// frames as segments of their own, all observed; the completed matrix and the sd hold
/// the window's rows only.
fn fit_model(
    config: &Idrppo,
    y: Array2<f64>,
    missing: Vec<bool>,
    starts: Vec<usize>,
    observer: &mut dyn Observer,
) -> Result<WindowFit> {
    let (rows, d) = y.dim();
    let n = starts.get(1).copied().unwrap_or(rows);
    let set = TrainingSet::new(y).with_missing(missing.clone()).with_segments(starts.clone());
    let model = config.fit_with(&set, None, observer)?;
    // A model fitted here always carries its fit record (only loaded models lack one).
    let (iterations, objective) = model.report().map_or((0, 0.0), |r| {
        (r.step1.fit.inner_iterations + r.step3.fit.inner_iterations, r.step3.fit.final_objective)
    });
    // The sd only describes the fill: where it cannot be computed the fill stands, with
    // sd 0 (not estimated) rather than an error.
    let sd = window_sd(model.f1(), &missing, d, &starts)
        .ok()
        .map(|sd| sd.slice_move(s![..n, ..]))
        .filter(|sd| sd.iter().all(|v| v.is_finite()))
        .unwrap_or_else(|| Array2::zeros((n, d)));
    let completed = model.predict().slice(s![..n, ..]).to_owned();
    Ok(WindowFit { completed, sd, iterations, objective })
}

/// The sd of every entry of the `missing` frames of a fit by `f1` (`d` channels, its
/// segments starting at `starts`): f_1's variance at the frame's latent point at its
/// leave-one-out level, plus the latent bridge's spread; 0 on observed frames.
fn window_sd(f1: &GidrmModel, missing: &[bool], d: usize, starts: &[usize]) -> Result<Array2<f64>> {
    let n = missing.len();
    let rows: Vec<usize> = (0..n).filter(|&t| missing[t]).collect();
    let variance = f1.predict(f1.latent().select(Axis(0), &rows).view())?.variance;
    let wmask = Array2::from_shape_fn((n, d), |(t, _)| missing[t]);
    let spread = latent_spread(f1, &wmask, starts)?;
    let scale = loo_scale(f1)?;
    let w = f1.w();
    let mut sd = Array2::zeros((n, d));
    for (i, &t) in rows.iter().enumerate() {
        for k in 0..d {
            sd[[t, k]] = (scale[k] * variance[i] / (w[k] * w[k]) + spread[[t, k]]).sqrt();
        }
    }
    Ok(sd)
}

/// A fit's training rows: the window's working frames `y` (`cols` of the motion, then
/// the root velocity `v` when given) with its missing frames `wmask`, then, with
/// training takes, their frames (the same columns, their own root velocity) as segments
/// of their own, all observed. Returns the rows, the missing frames and the segment
/// starts.
fn training_rows(
    y: Array2<f64>,
    v: Option<(Array2<f64>, RootColumns)>,
    wmask: &[bool],
    cols: &[usize],
    extra: Option<&ExtraFrames>,
) -> Result<(Array2<f64>, Vec<bool>, Vec<usize>)> {
    let Some(e) = extra else {
        let y = match v {
            Some((v, _)) => concatenate![Axis(1), y, v],
            None => y,
        };
        return Ok((y, wmask.to_vec(), vec![0]));
    };
    let mask = Array2::from_shape_fn(y.dim(), |(t, _)| wmask[t]);
    let (mut data, _, starts) = e.stack(&y, &mask, cols);
    if let Some((v, r)) = v {
        let velocity = concatenate![Axis(0), v, e.heading_velocity(r)?];
        data = concatenate![Axis(1), data, velocity];
    }
    let mut missing = wmask.to_vec();
    missing.resize(data.nrows(), false);
    Ok((data, missing, starts))
}

/// The training takes of a whole-frame model fill of `gaps` of `motion`, prepared and
/// checked once for every window ([`ExtraFrames::prepare`]); `None` without takes.
pub(super) fn whole_frame_extra(
    filler: &Filler,
    motion: &Motion,
    gaps: &Gaps,
) -> Result<Option<ExtraFrames>> {
    if filler.training_takes.is_empty() {
        return Ok(None);
    }
    let mask = gaps.entry_mask(motion.n_channels())?;
    let step = working_step(motion.fps(), filler.working_fps);
    ExtraFrames::prepare(&filler.training_takes, motion, &mask, step)
}

/// Outcome of filling the model's channels: the channels, the root path, the reports and,
/// for a model fill, the sd of every entry (input frames x channels).
pub(super) type ModelFill =
    (ChannelSelection, Option<RootPath>, Vec<GapReport>, Option<Array2<f64>>);

/// The moving root's horizontal columns (filled apart from the model) and the channels
/// the model fits: the moving ones without them.
pub(super) fn model_channels(
    motion: &Motion,
    moving: &ChannelSelection,
) -> Result<(Option<RootColumns>, ChannelSelection)> {
    let root = RootColumns::of(motion)
        .filter(|r| moving.kept().contains(&r.tx) || moving.kept().contains(&r.tz));
    let channels = match root {
        Some(r) => moving.clone().without(&[r.tx, r.tz]),
        None => moving.clone(),
    };
    if channels.is_empty() {
        return Err(Error::NotAvailable(
            "no moving channel for the model to fit: use FillMethod::Spline or FillMethod::Linear",
        ));
    }
    Ok((root, channels))
}

/// Fill the gaps of `filled` (the observed-only data) by `config`, window by window,
/// each window's fit learning from the training takes `extra` too (when given).
pub(super) fn fill_model(
    filler: &Filler,
    (config, extra): (&Idrppo, Option<&ExtraFrames>),
    motion: &Motion,
    gaps: &Gaps,
    moving: &ChannelSelection,
    filled: &mut Array2<f64>,
    observer: &mut dyn Observer,
) -> Result<ModelFill> {
    let (root, channels) = model_channels(motion, moving)?;
    let fps = motion.fps();
    let step = working_step(fps, filler.working_fps);
    let groups = groups(gaps, fps, filler.window, step);
    check_model_budget(filler, config, &groups, fps, extra)?;
    let velocity_root = root.filter(|_| filler.root_path == RootPath::ModelVelocity);
    let mask = gaps.mask();
    let mut reports = Vec::new();
    let cols = channels.kept();
    let base = filled.clone();
    // Windows are disjoint: each fit works on its own rows only (see `parallel`).
    let fit = |i: usize, obs: &mut dyn Observer| {
        let g = &groups[i];
        let clock = Instant::now();
        let (mut local, lg, lmask) = local_window(&base, g, &mask);
        let mut sd = Array2::zeros(local.dim());
        let run = fill_group(
            (config, extra),
            &lg,
            &lmask,
            cols,
            velocity_root,
            (&mut local, &mut sd),
            obs,
        )?;
        if let (Some(r), None) = (root, velocity_root) {
            fill_columns(
                &mut local,
                lg.frames.clone(),
                &[r.tx, r.tz],
                &lmask,
                &NaturalCubicSpline,
            )?;
        }
        Ok((local, sd, run, clock.elapsed().as_secs_f64()))
    };
    let mut sd = Array2::zeros(filled.dim());
    let then = |i: usize, (rows, rows_sd, run, seconds): WindowRun, obs: &mut dyn Observer| {
        let g = &groups[i];
        filled.slice_mut(s![g.frames.clone(), ..]).assign(&rows);
        sd.slice_mut(s![g.frames.clone(), ..]).assign(&rows_sd);
        obs.observe(&Progress {
            stage: Stage::Window { index: i, of: groups.len() },
            iteration: i,
            max_iterations: groups.len(),
            objective: run.map_or(0.0, |r| r.1),
        });
        reports.extend(g.gaps.iter().map(|gap| GapReport {
            gap: gap.clone(),
            // A gap shorter than the working step may hold no working frame: the
            // spline alone filled it even when the window's model ran.
            method: if run.is_some() && g.working.iter().any(|t| gap.contains(t)) {
                MethodUsed::Model
            } else {
                MethodUsed::Spline
            },
            window: g.frames.clone(),
            working_fps: fps / g.step as f64,
            iterations: run.map_or(0, |r| r.0),
            objective: run.map(|r| r.1),
            seconds,
            auto: None,
        }));
        Ok(())
    };
    for_each_window(filler.threads, groups.len(), observer, fit, then)?;
    Ok((channels, root.map(|_| filler.root_path), reports, Some(sd)))
}

/// A window's filled rows, their sd, its fit's iterations and objective, and its seconds.
type WindowRun = (Array2<f64>, Array2<f64>, Option<(usize, f64)>, f64);

/// Window `g` on its own: its rows of `data`, the group with frames counted from the
/// window's start, and its part of the mask. Every step of a window's fill reads and
/// writes only its own rows, so working on this copy gives the same numbers.
fn local_window(data: &Array2<f64>, g: &Group, mask: &[bool]) -> (Array2<f64>, Group, Vec<bool>) {
    let off = g.frames.start;
    let local = Group {
        frames: 0..g.frames.len(),
        gaps: g.gaps.iter().map(|r| r.start - off..r.end - off).collect(),
        step: g.step,
        working: g.working.iter().map(|t| t - off).collect(),
    };
    (data.slice(s![g.frames.clone(), ..]).to_owned(), local, mask[g.frames.clone()].to_vec())
}

/// [`Error::TooLarge`] when a window's dense fit (its working frames and `extra` frames
/// of training takes) exceeds the filler's frame budget (unless forced): the guard for
/// windows that are fitted dense whatever the configuration (partly observed frames).
pub(super) fn check_budget(
    filler: &Filler,
    groups: &[Group],
    fps: f64,
    extra: Option<&ExtraFrames>,
) -> Result<()> {
    check_window_budgets(filler, None, groups, fps, extra)
}

/// [`check_budget`] for whole-frame windows fitted by `config`: a window the pipeline fits
/// sparse (M inducing points, M < its N working frames) is exempt from the dense frame
/// budget B and has its own: `N M <= B^2` (the sparse GIDRMs' memory, that of the largest
/// dense window) and `N <= 4 B` (the back-mapping g's N x N matrices); the others keep
/// the dense guard. The frames of the training takes `extra`, at each window's rate, count
/// in every window.
pub(super) fn check_model_budget(
    filler: &Filler,
    config: &Idrppo,
    groups: &[Group],
    fps: f64,
    extra: Option<&ExtraFrames>,
) -> Result<()> {
    let inducing = match config.gidrm().approximation() {
        Approximation::Sparse { inducing } => Some(inducing),
        Approximation::Dense => None,
    };
    check_window_budgets(filler, inducing, groups, fps, extra)
}

/// How many times the dense frame budget a sparse window may have: its GIDRMs cost
/// O(N M), but the back-mapping g's centre selection still holds N x N matrices.
const SPARSE_WINDOW_FACTOR: usize = 4;

/// The budgets of [`check_model_budget`], with `inducing` the configured M (None: dense)
/// and the frames of the training takes `extra` (at each window's rate) added to every
/// window.
fn check_window_budgets(
    filler: &Filler,
    inducing: Option<usize>,
    groups: &[Group],
    fps: f64,
    extra: Option<&ExtraFrames>,
) -> Result<()> {
    if filler.force {
        return Ok(());
    }
    let dense_budget = filler.max_frames;
    for g in groups {
        let n = g.working.len() + extra.map_or(0, |e| e.n_frames_at(g.step));
        let (budget, fix) = match inducing {
            Some(m) if m < n => (
                (dense_budget.saturating_mul(dense_budget) / m.max(1))
                    .min(dense_budget.saturating_mul(SPARSE_WINDOW_FACTOR)),
                "use fewer inducing points (--inducing M, Idrppo::with_approximation), a local \
                 window (Window::Seconds), a lower working rate, fewer or shorter training \
                 takes, or force it",
            ),
            _ => (
                dense_budget,
                "fit it sparse (--inducing M, Idrppo::with_approximation; whole-frame gaps \
                 only), use a local window (Window::Seconds), a lower working rate, fewer or \
                 shorter training takes, or force it",
            ),
        };
        if n > budget {
            return Err(Error::TooLarge {
                what: format!(
                    "gap filling of frames {}..{} at {:.1} fps",
                    g.frames.start,
                    g.frames.end,
                    fps / g.step as f64
                ),
                frames: n,
                budget,
                fix,
            });
        }
    }
    Ok(())
}

/// Headings (degrees) of the working frames from the filled data (0 without a yaw).
fn headings(filled: &Array2<f64>, working: &[usize], root: RootColumns) -> Vec<f64> {
    working.iter().map(|&t| root.yaw.map_or(0.0, |c| filled[[t, c]])).collect()
}

/// One window: the model at the working rate (with the root's heading-relative velocity
/// as two more channels when `root` is given), then a spline through the observed and
/// the model's frames for the input frames between working frames; the model channels'
/// sd at the working frames, an input frame between them taking the nearest working
/// frame's. `None` when no working frame falls in a gap (the spline alone fills them,
/// sd 0). The fit learns from the training takes `extra` too (when given).
fn fill_group(
    (config, extra): (&Idrppo, Option<&ExtraFrames>),
    g: &Group,
    mask: &[bool],
    cols: &[usize],
    root: Option<RootColumns>,
    (filled, sd): (&mut Array2<f64>, &mut Array2<f64>),
    observer: &mut dyn Observer,
) -> Result<Option<(usize, f64)>> {
    let wmask: Vec<bool> = g.working.iter().map(|&t| mask[t]).collect();
    let mut knot_cols = cols.to_vec();
    if let Some(r) = root {
        knot_cols.extend([r.tx, r.tz]);
    }
    let mut run = None;
    if wmask.iter().any(|&m| m) {
        let y = filled.select(Axis(0), &g.working).select(Axis(1), cols);
        let mut v = None;
        if let Some(r) = root {
            let pos = filled.select(Axis(0), &g.working).select(Axis(1), &[r.tx, r.tz]);
            v = Some((heading_velocity(pos.view(), &headings(filled, &g.working, r), &wmask)?, r));
        }
        let extra = extra.map(|e| e.at_step(g.step));
        let (y, missing, starts) = training_rows(y, v, &wmask, cols, extra.as_deref())?;
        let fit = fit_model(config, y, missing, starts, observer)?;
        let pred = &fit.completed;
        for (j, &t) in g.working.iter().enumerate().filter(|(j, _)| wmask[*j]) {
            for (k, &c) in cols.iter().enumerate() {
                filled[[t, c]] = pred[[j, k]];
                sd[[t, c]] = fit.sd[[j, k]];
            }
        }
        let mask2 = Array2::from_shape_fn(sd.dim(), |(t, _)| mask[t]);
        spread_sd(sd, g, &mask2, cols);
        if let Some(r) = root {
            let mut pos = filled.select(Axis(0), &g.working).select(Axis(1), &[r.tx, r.tz]);
            let heading = headings(filled, &g.working, r);
            integrate_gaps(&mut pos, pred.slice(s![.., cols.len()..]), &heading, &wmask);
            for (j, &t) in g.working.iter().enumerate().filter(|(j, _)| wmask[*j]) {
                filled[[t, r.tx]] = pos[[j, 0]];
                filled[[t, r.tz]] = pos[[j, 1]];
            }
        }
        run = Some((fit.iterations, fit.objective));
    }
    let mut rest = mask.to_vec();
    for &t in &g.working {
        rest[t] = false;
    }
    fill_columns(filled, g.frames.clone(), &knot_cols, &rest, &NaturalCubicSpline)?;
    Ok(run)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn window(n: usize) -> Group {
        Group {
            frames: 0..n,
            gaps: std::iter::once(10..20).collect(),
            step: 1,
            working: (0..n).collect(),
        }
    }

    /// A window the pipeline fits sparse (M < N) is exempt from the dense frame budget B
    /// and held to `N M <= B^2`; a dense window, a sparse choice with M >= N (fitted
    /// dense) and the partly observed windows' guard keep the dense budget, whose error
    /// names the sparse fix.
    #[test]
    fn sparse_windows_have_their_own_budget_and_dense_ones_keep_the_guard() {
        let filler = Filler::builder().max_frames(30).build().unwrap();
        let dense = Idrppo::builder().build().unwrap();
        let sparse = |m| dense.with_approximation(Approximation::Sparse { inducing: m }).unwrap();
        let groups = [window(60)];
        check_model_budget(&filler, &sparse(10), &groups, 120.0, None).unwrap();
        // g's N x N matrices bound a sparse window to 4 B whatever M
        match check_model_budget(&filler, &sparse(2), &[window(121)], 120.0, None) {
            Err(Error::TooLarge { frames: 121, budget: 120, .. }) => {}
            other => panic!("expected TooLarge with budget 120, got {other:?}"),
        }
        for (config, budget) in [(dense.clone(), 30), (sparse(60), 30), (sparse(20), 45)] {
            match check_model_budget(&filler, &config, &groups, 120.0, None) {
                Err(Error::TooLarge { frames: 60, budget: b, fix, .. }) => {
                    assert_eq!(b, budget);
                    assert!(fix.contains("--inducing"), "{fix}");
                    assert!(fix.contains("Idrppo::with_approximation"), "{fix}");
                }
                other => panic!("expected TooLarge with budget {budget}, got {other:?}"),
            }
        }
        assert!(matches!(check_budget(&filler, &groups, 120.0, None), Err(Error::TooLarge { .. })));
        let forced = Filler::builder().max_frames(30).force(true).build().unwrap();
        check_model_budget(&forced, &dense, &groups, 120.0, None).unwrap();
    }
}
