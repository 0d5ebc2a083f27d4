//! Filling channel gaps (some channels of a frame missing, an occluded limb), with or
//! without whole missing frames among them.
//!
//! The model method fits one IDRPPO per window on the window's frames with the
//! entry-wise mask ([`TrainingSet::with_entry_mask`]): a partly observed frame's latent
//! point is fitted from its observed channels, a whole missing frame's is placed by the
//! dynamics as usual, and every missing entry is f's mean at its frame's latent point,
//! with its predictive standard deviation ([`Filled::sd`]): f's posterior variance at
//! the latent point, its level set by the error of the same prediction on occlusions
//! simulated in the window's complete frames, plus, for a whole missing frame, the
//! latent point's own spread mapped through f (see `uncertainty`). The root's horizontal
//! translation, where missing, is filled by a natural cubic spline
//! ([`RootPath::Interpolate`]) (the root-velocity channels of [`RootPath::ModelVelocity`]
//! are a whole-frame device). With training takes
//! ([`super::FillerBuilder::training_takes`]) each window's fit also learns from their
//! frames, stacked after its own as segments of their own (see `extra`). Spline and linear
//! fill each channel over its own missing frames. Observed entries come out
//! bit-identical.

use std::time::Instant;

use ndarray::{Array2, Axis};

use super::extra::ExtraFrames;
use super::model::{check_budget, model_channels};
use super::root::RootColumns;
use super::uncertainty::{latent_spread, variance_scale};
use super::window::{groups, working_step, Group};
use super::{
    fill_columns, rewrap, ChannelSelection, FillMethod, FillReport, Filled, Filler, GapReport,
    Gaps, MethodUsed, RootPath,
};
use crate::eval::baselines::{GapFiller, NaturalCubicSpline};
use crate::motion::prepare::unwrap_angles;
use crate::motion::Motion;
use crate::observer::{Observer, Progress, Stage};
use crate::{Error, Idrppo, Result, TrainingSet};

/// Fill `gaps` (with channel gaps) of `motion`: see the module docs.
pub(super) fn fill_partial(
    filler: &Filler,
    motion: &Motion,
    gaps: &Gaps,
    observer: &mut dyn Observer,
) -> Result<Filled> {
    let clock = Instant::now();
    let (n, d) = motion.data().dim();
    let mask = gaps.entry_mask(d)?;
    let incomplete = gaps.incomplete();
    let complete: Vec<usize> = (0..n).filter(|&t| !incomplete[t]).collect();
    let moving = ChannelSelection::moving_on(motion, &complete, filler.constant_tolerance)?;
    let mut data = held_and_unwrapped(motion, &mask)?;
    let union = Gaps::from_mask(&incomplete)?;
    let mut sd = None;
    let (channels, root_path, reports) = match &filler.method {
        FillMethod::Spline | FillMethod::Linear => {
            let (used, per_channel) = filler.method.per_channel();
            let t = Instant::now();
            fill_each_channel(&mut data, 0..n, moving.kept(), &mask, per_channel)?;
            let secs = t.elapsed().as_secs_f64();
            let reports = union
                .ranges()
                .iter()
                .map(|g| GapReport::simple(g.clone(), used, 0..n, motion.fps(), secs))
                .collect();
            (moving, None, reports)
        }
        FillMethod::Model(config) => {
            let run = fill_model_partial(filler, config, motion, &union, &mask, &moving, &mut data, observer)?;
            sd = Some(run.sd);
            (run.channels, run.root_path, run.reports)
        }
        FillMethod::Auto(_) => {
            return Err(Error::NotAvailable(
                "FillMethod::Auto fills whole-frame gaps only: use FillMethod::Model, Spline or Linear for channel gaps",
            ))
        }
    };
    let root: Vec<usize> = RootColumns::of(motion).map(|r| vec![r.tx, r.tz]).unwrap_or_default();
    let out = write_entries(motion, &mask, &data, channels.kept(), &root)?;
    Ok(Filled {
        motion: out,
        report: FillReport {
            gaps: reports,
            channels,
            root_path,
            seconds: clock.elapsed().as_secs_f64(),
        },
        sd,
    })
}

/// `motion`'s data as the fills see it: each missing entry (`mask`, `true` = missing)
/// holds the value of the frame before (the first frame's as given), then the rotation
/// channels unwrapped at the full rate.
///
/// # Errors
/// From [`unwrap_angles`].
pub(crate) fn held_and_unwrapped(motion: &Motion, mask: &Array2<bool>) -> Result<Array2<f64>> {
    let mut data = motion.data().to_owned();
    for t in 1..data.nrows() {
        for c in (0..data.ncols()).filter(|&c| mask[[t, c]]) {
            data[[t, c]] = data[[t - 1, c]];
        }
    }
    unwrap_angles(&mut data, &motion.rotation_channels())?;
    Ok(data)
}

/// Fill each of `columns` over its own missing frames of `rows` by `filler`.
fn fill_each_channel(
    data: &mut Array2<f64>,
    rows: std::ops::Range<usize>,
    columns: &[usize],
    mask: &Array2<bool>,
    filler: &dyn GapFiller,
) -> Result<()> {
    for &c in columns {
        let missing: Vec<bool> = mask.column(c).to_vec();
        fill_columns(data, rows.clone(), &[c], &missing, filler)?;
    }
    Ok(())
}

/// What the model method did on channel gaps.
struct PartialRun {
    channels: ChannelSelection,
    root_path: Option<RootPath>,
    reports: Vec<GapReport>,
    sd: Array2<f64>,
}

/// The model method, window by window (`union`: the incomplete frames as gaps).
#[allow(clippy::too_many_arguments)]
fn fill_model_partial(
    filler: &Filler,
    config: &Idrppo,
    motion: &Motion,
    union: &Gaps,
    mask: &Array2<bool>,
    moving: &ChannelSelection,
    data: &mut Array2<f64>,
    observer: &mut dyn Observer,
) -> Result<PartialRun> {
    let (root, channels) = model_channels(motion, moving)?;
    let fps = motion.fps();
    let step = working_step(fps, filler.working_fps);
    let windows = groups(union, fps, filler.window, step);
    let extra = ExtraFrames::prepare(&filler.training_takes, motion, mask, step)?;
    check_budget(filler, &windows, fps, extra.as_ref())?;
    let mut sd = Array2::zeros(data.dim());
    let mut reports = Vec::new();
    for (i, g) in windows.iter().enumerate() {
        let clock = Instant::now();
        // A window whose working frames miss no model channel needs no fit.
        let modelled = g.working.iter().any(|&t| channels.kept().iter().any(|&c| mask[[t, c]]));
        let (iterations, objective) = if modelled {
            fill_window(
                (config, filler.sd_check, extra.as_ref()),
                g,
                mask,
                channels.kept(),
                data,
                &mut sd,
                observer,
            )?
        } else {
            (0, 0.0)
        };
        let mut rest = mask.clone();
        for &t in g.working.iter().filter(|_| modelled) {
            rest.row_mut(t).fill(false);
        }
        fill_each_channel(data, g.frames.clone(), channels.kept(), &rest, &NaturalCubicSpline)?;
        spread_sd(&mut sd, g, mask, channels.kept());
        if let Some(r) = root {
            fill_each_channel(data, g.frames.clone(), &[r.tx, r.tz], mask, &NaturalCubicSpline)?;
        }
        let seconds = clock.elapsed().as_secs_f64();
        observer.observe(&Progress {
            stage: Stage::Window { index: i, of: windows.len() },
            iteration: i,
            max_iterations: windows.len(),
            objective,
        });
        reports.extend(g.gaps.iter().map(|gap| GapReport {
            iterations,
            objective: modelled.then_some(objective),
            ..GapReport::simple(
                gap.clone(),
                if modelled { MethodUsed::Model } else { MethodUsed::Spline },
                g.frames.clone(),
                fps / g.step as f64,
                seconds,
            )
        }));
    }
    Ok(PartialRun { channels, root_path: root.map(|_| RootPath::Interpolate), reports, sd })
}

/// One window's fit at the working frames (with the training takes' frames stacked
/// after them as segments of their own, when given): every missing entry of `cols`
/// there is f's mean, its sd f's predictive standard deviation (its level from the
/// held-out check when `sd_check`, else from f's leave-one-out calibration). Returns
/// iterations and objective.
fn fill_window(
    (config, sd_check, extra): (&Idrppo, bool, Option<&ExtraFrames>),
    g: &Group,
    mask: &Array2<bool>,
    cols: &[usize],
    data: &mut Array2<f64>,
    sd: &mut Array2<f64>,
    observer: &mut dyn Observer,
) -> Result<(usize, f64)> {
    let y = data.select(Axis(0), &g.working).select(Axis(1), cols);
    let wmask = mask.select(Axis(0), &g.working).select(Axis(1), cols);
    let (y, wmask, starts) = match extra {
        Some(e) => e.at_step(g.step).stack(&y, &wmask, cols),
        None => (y, wmask, vec![0]),
    };
    let set = TrainingSet::new(y).with_entry_mask(wmask.clone()).with_segments(starts.clone());
    let model = config.fit_with(&set, None, observer)?;
    let f1 = model.f1();
    let pred = f1.predict(f1.latent())?;
    let spread = latent_spread(f1, &wmask, &starts)?;
    let scale = variance_scale(f1, &wmask, &pred.variance, sd_check, &starts)?;
    let w = f1.w();
    for (j, &t) in g.working.iter().enumerate() {
        for (k, &c) in cols.iter().enumerate() {
            if wmask[[j, k]] {
                data[[t, c]] = pred.mean[[j, k]];
                let var_f = scale[k] * pred.variance[j] / (w[k] * w[k]);
                sd[[t, c]] = (var_f + spread[[j, k]]).sqrt();
            }
        }
    }
    Ok(model.report().map_or((0, 0.0), |r| {
        (r.step1.fit.inner_iterations + r.step3.fit.inner_iterations, r.step3.fit.final_objective)
    }))
}

/// Missing entries between working frames (a decimated window) take the sd of the
/// nearest working frame in the same run of missing frames of their channel; an entry
/// whose run holds no working frame (a gap shorter than the working step, filled by the
/// spline alone) keeps sd 0.
pub(super) fn spread_sd(sd: &mut Array2<f64>, g: &Group, mask: &Array2<bool>, cols: &[usize]) {
    if g.step == 1 {
        return;
    }
    let working: std::collections::HashSet<usize> = g.working.iter().copied().collect();
    for &c in cols {
        let mut t = g.frames.start;
        while t < g.frames.end {
            if !mask[[t, c]] {
                t += 1;
                continue;
            }
            let run = t..(t..g.frames.end).find(|&u| !mask[[u, c]]).unwrap_or(g.frames.end);
            let inside: Vec<usize> =
                g.working.iter().copied().filter(|w| run.contains(w)).collect();
            for u in run.clone().filter(|u| !working.contains(u)) {
                if let Some(&w) = inside.iter().min_by_key(|w| w.abs_diff(u)) {
                    sd[[u, c]] = sd[[w, c]];
                }
            }
            t = run.end;
        }
    }
}

/// The output: the input with every missing entry of the filled channels (`kept` and
/// the root translation) from `filled` (rotations brought next to the previous frame),
/// other missing entries holding the previous frame's value.
fn write_entries(
    motion: &Motion,
    mask: &Array2<bool>,
    filled: &Array2<f64>,
    kept: &[usize],
    root: &[usize],
) -> Result<Motion> {
    let mut out = motion.data().to_owned();
    let rotations = motion.rotation_channels();
    for c in 0..out.ncols() {
        let is_filled = kept.contains(&c) || root.contains(&c);
        let is_rotation = rotations.contains(&c);
        let wrapped = is_rotation
            && motion
                .data()
                .column(c)
                .iter()
                .zip(mask.column(c))
                .all(|(v, &m)| m || v.abs() <= 180.0);
        for t in (1..out.nrows()).filter(|&t| mask[[t, c]]) {
            out[[t, c]] = if !is_filled {
                out[[t - 1, c]]
            } else if is_rotation {
                rewrap(filled[[t, c]], out[[t - 1, c]], wrapped)
            } else {
                filled[[t, c]]
            };
        }
    }
    motion.with_data(out)
}
