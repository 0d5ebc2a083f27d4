//! The model method: one fit per window at the working rate, the root path, and the
//! way back to the input rate.

use std::time::Instant;

use ndarray::{concatenate, s, Array2, Axis};

use super::root::{heading_velocity, integrate_gaps, RootColumns, RootPath};
use super::window::{groups, working_step, Group};
use super::{fill_columns, ChannelSelection, Filler, GapReport, Gaps, MethodUsed};
use crate::eval::baselines::NaturalCubicSpline;
use crate::motion::Motion;
use crate::observer::{Observer, Progress, Stage};
use crate::{Error, Idrppo, Result, TrainingSet};

/// The one call into the IDRPPO pipeline for filling: the completed matrix, the
/// optimiser iterations and the final objective.
fn fit_model(
    config: &Idrppo,
    y: Array2<f64>,
    missing: Vec<bool>,
    observer: &mut dyn Observer,
) -> Result<(Array2<f64>, usize, f64)> {
    let model = config.fit_with(&TrainingSet::new(y).with_missing(missing), None, observer)?;
    // A model fitted here always carries its fit record (only loaded models lack one).
    let (iterations, objective) = model.report().map_or((0, f64::NAN), |r| {
        (r.step1.fit.inner_iterations + r.step3.fit.inner_iterations, r.step3.fit.final_objective)
    });
    Ok((model.predict().to_owned(), iterations, objective))
}

/// Outcome of filling the model's channels.
pub(super) type ModelFill = (ChannelSelection, Option<RootPath>, Vec<GapReport>);

/// Fill the gaps of `filled` (the observed-only data) by `config`, window by window.
pub(super) fn fill_model(
    filler: &Filler,
    config: &Idrppo,
    motion: &Motion,
    gaps: &Gaps,
    moving: &ChannelSelection,
    filled: &mut Array2<f64>,
    observer: &mut dyn Observer,
) -> Result<ModelFill> {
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
    let fps = motion.fps();
    let step = working_step(fps, filler.working_fps);
    let groups = groups(gaps, fps, filler.window, step);
    check_budget(filler, &groups, fps)?;
    let velocity_root = root.filter(|_| filler.root_path == RootPath::ModelVelocity);
    let mask = gaps.mask();
    let mut reports = Vec::new();
    for (i, g) in groups.iter().enumerate() {
        let clock = Instant::now();
        let run = fill_group(config, g, &mask, channels.kept(), velocity_root, filled, observer)?;
        if let (Some(r), None) = (root, velocity_root) {
            fill_columns(filled, g.frames.clone(), &[r.tx, r.tz], &mask, &NaturalCubicSpline)?;
        }
        let seconds = clock.elapsed().as_secs_f64();
        observer.observe(&Progress {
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
    }
    Ok((channels, root.map(|_| filler.root_path), reports))
}

/// [`Error::TooLarge`] when a window's fit exceeds the filler's frame budget (unless
/// forced).
pub(super) fn check_budget(filler: &Filler, groups: &[Group], fps: f64) -> Result<()> {
    if !filler.force {
        if let Some(g) = groups.iter().find(|g| g.working.len() > filler.max_frames) {
            return Err(Error::TooLarge {
                what: format!(
                    "gap filling of frames {}..{} at {:.1} fps",
                    g.frames.start,
                    g.frames.end,
                    fps / g.step as f64
                ),
                frames: g.working.len(),
                budget: filler.max_frames,
                fix: "use a local window (Window::Seconds), a lower working rate, or force it",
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
/// the model's frames for the input frames between working frames. `None` when no
/// working frame falls in a gap (the spline alone fills them).
fn fill_group(
    config: &Idrppo,
    g: &Group,
    mask: &[bool],
    cols: &[usize],
    root: Option<RootColumns>,
    filled: &mut Array2<f64>,
    observer: &mut dyn Observer,
) -> Result<Option<(usize, f64)>> {
    let wmask: Vec<bool> = g.working.iter().map(|&t| mask[t]).collect();
    let mut knot_cols = cols.to_vec();
    if let Some(r) = root {
        knot_cols.extend([r.tx, r.tz]);
    }
    let mut run = None;
    if wmask.iter().any(|&m| m) {
        let mut y = filled.select(Axis(0), &g.working).select(Axis(1), cols);
        if let Some(r) = root {
            let pos = filled.select(Axis(0), &g.working).select(Axis(1), &[r.tx, r.tz]);
            let v = heading_velocity(pos.view(), &headings(filled, &g.working, r), &wmask)?;
            y = concatenate![Axis(1), y, v];
        }
        let (pred, iterations, objective) = fit_model(config, y, wmask.clone(), observer)?;
        for (j, &t) in g.working.iter().enumerate().filter(|(j, _)| wmask[*j]) {
            for (k, &c) in cols.iter().enumerate() {
                filled[[t, c]] = pred[[j, k]];
            }
        }
        if let Some(r) = root {
            let mut pos = filled.select(Axis(0), &g.working).select(Axis(1), &[r.tx, r.tz]);
            let heading = headings(filled, &g.working, r);
            integrate_gaps(&mut pos, pred.slice(s![.., cols.len()..]), &heading, &wmask);
            for (j, &t) in g.working.iter().enumerate().filter(|(j, _)| wmask[*j]) {
                filled[[t, r.tx]] = pos[[j, 0]];
                filled[[t, r.tz]] = pos[[j, 1]];
            }
        }
        run = Some((iterations, objective));
    }
    let mut rest = mask.to_vec();
    for &t in &g.working {
        rest[t] = false;
    }
    fill_columns(filled, g.frames.clone(), &knot_cols, &rest, &NaturalCubicSpline)?;
    Ok(run)
}
